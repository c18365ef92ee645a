//! The Slurm executor: a sweep's unfinished points as job arrays, one task a point. Each base's
//! first point computes its field, so those are one array and the other points a second array
//! that waits for the first (`afterany`: a failed field fails only its own points); a last job
//! collects the results into the table and page (for an ego sweep with settings left, it
//! proposes the next round and submits that in turn). Every task runs `wespr sweep SWEEP --point K`
//! on the shared store and leaves its point's result or failure file, which is all
//! `wespr sweep status` reads; resubmitting submits only what has no result.

use std::path::{Path, PathBuf};
use std::process::Command;

use anyhow::{Context, Result, bail};
use serde::{Deserialize, Serialize};

use super::Plan;
use crate::store::write_atomic;

#[derive(Debug, Clone)]
pub struct SlurmOptions {
    /// Tasks of one array running at once (`--array=…%K`).
    pub max_concurrent: usize,
    /// Passed to every `sbatch` as given (partition, account, time limit, …).
    pub sbatch_args: Vec<String>,
    /// The wespr the tasks run: this one, by its absolute path (the cluster must see it there).
    pub wespr: PathBuf,
    /// The store, by its absolute path, on a filesystem every node shares.
    pub store: PathBuf,
}

/// One submitted job.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Job {
    pub id: String,
    /// "fields", "points" or "collect".
    pub role: String,
    pub points: Vec<usize>,
}

fn dir(plan: &Plan) -> PathBuf {
    plan.sweep.out_dir.join("slurm")
}

fn jobs_file(plan: &Plan) -> PathBuf {
    dir(plan).join("jobs.json")
}

/// Submits `todo` (point indices) and the collect job; the jobs, as recorded in `slurm/jobs.json`.
pub fn submit(plan: &Plan, todo: &[usize], options: &SlurmOptions) -> Result<Vec<Job>> {
    if todo.is_empty() {
        bail!("every point of sweep {:?} has a result; nothing to submit", plan.sweep.name);
    }
    let dir = dir(plan);
    let sweep = std::path::absolute(&plan.sweep.path)?;
    let wespr = |args: &str| format!("{:?} --quiet --store {:?} sweep {:?} {args}", options.wespr, options.store, sweep);
    // The task reads its point from the array's list: line SLURM_ARRAY_TASK_ID + 1.
    let script = format!(
        "#!/bin/bash\n# Written by `wespr sweep --executor slurm`: one point of sweep {name:?} per array task.\nset -euo pipefail\n\
         point=$(sed -n \"$((SLURM_ARRAY_TASK_ID + 1))p\" \"$1\")\nexec {run}\n",
        name = plan.sweep.name,
        run = wespr("--point \"$point\""),
    );
    write_atomic(&dir.join("point.sh"), script.as_bytes())?;
    let mut jobs: Vec<Job> = Vec::new();
    for (level, (role, points)) in ["fields", "points"].into_iter().zip(plan.levels(todo)).enumerate() {
        if points.is_empty() {
            continue;
        }
        let list = dir.join(format!("level{level}.points"));
        write_atomic(&list, points.iter().map(|p| format!("{p}\n")).collect::<String>().as_bytes())?;
        let mut args = vec![format!("--array=0-{}%{}", points.len() - 1, options.max_concurrent.max(1))];
        args.extend(jobs.last().map(|j| format!("--dependency=afterany:{}", j.id)));
        args.extend([dir.join("point.sh").display().to_string(), list.display().to_string()]);
        let id = sbatch(plan, &dir, role, &args, options)?;
        jobs.push(Job { id, role: role.into(), points });
    }
    let after = format!("--dependency=afterany:{}", jobs.last().expect("todo is not empty").id);
    // The collect job of an ego sweep with settings left submits the next round, with these options.
    let collect = std::iter::once(format!("--collect --executor slurm --max-concurrent {}", options.max_concurrent))
        .chain(options.sbatch_args.iter().map(|a| format!("--sbatch-arg={a:?}")))
        .collect::<Vec<_>>()
        .join(" ");
    let id = sbatch(plan, &dir, "collect", &[after, format!("--wrap=exec {}", wespr(&collect))], options)?;
    jobs.push(Job { id, role: "collect".into(), points: vec![] });
    write_atomic(&jobs_file(plan), &serde_json::to_vec_pretty(&jobs)?)?;
    Ok(jobs)
}

fn sbatch(plan: &Plan, dir: &Path, role: &str, args: &[String], options: &SlurmOptions) -> Result<String> {
    let output = Command::new("sbatch")
        .arg("--parsable")
        .arg(format!("--job-name=wespr-{}-{role}", plan.sweep.name))
        .arg(format!("--output={}", dir.join(if role == "collect" { "%x-%j.out" } else { "%x-%A_%a.out" }).display()))
        .args(&options.sbatch_args)
        .args(args)
        .output()
        .context("cannot run sbatch: is Slurm installed and on PATH here?")?;
    if !output.status.success() {
        bail!("sbatch refused the {role} job: {}", String::from_utf8_lossy(&output.stderr).trim());
    }
    let text = String::from_utf8_lossy(&output.stdout);
    // --parsable prints "id" or "id;cluster".
    let id = text.trim().split(';').next().unwrap_or_default().to_owned();
    if id.is_empty() || !id.chars().all(|c| c.is_ascii_digit()) {
        bail!("sbatch answered {text:?}, not a job id");
    }
    Ok(id)
}

/// The jobs last submitted for this sweep, if any.
pub fn submitted(plan: &Plan) -> Result<Vec<Job>> {
    match std::fs::read(jobs_file(plan)) {
        Ok(bytes) => serde_json::from_slice(&bytes).with_context(|| format!("{}: unreadable", jobs_file(plan).display())),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(vec![]),
        Err(e) => Err(e).with_context(|| format!("cannot read {}", jobs_file(plan).display())),
    }
}

/// What Slurm's queue holds of `jobs`: (job or task id, state), e.g. ("41_[3-9%2]", "PENDING").
pub fn queue(jobs: &[Job]) -> Result<Vec<(String, String)>> {
    if jobs.is_empty() {
        return Ok(vec![]);
    }
    let ids = jobs.iter().map(|j| j.id.as_str()).collect::<Vec<_>>().join(",");
    let output = Command::new("squeue").args(["-h", "-o", "%i %T", "-j", &ids]).output().context("cannot run squeue")?;
    // squeue fails for ids it no longer knows: all finished.
    let text = if output.status.success() { String::from_utf8_lossy(&output.stdout).into_owned() } else { String::new() };
    Ok(text.lines().filter_map(|l| l.split_once(' ')).map(|(id, state)| (id.to_owned(), state.to_owned())).collect())
}
