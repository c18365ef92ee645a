//! `wespr validate`: the solver against analytic solutions and published benchmarks.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result};

use crate::artifact::{Artifact, Lineage};
use crate::lbm::Collision;
use crate::lbm::validation::{CaseResult, cavity, cylinder, poiseuille};

#[derive(Debug, clap::Args)]
pub struct ValidateArgs {
    /// Cases to run [default: all].
    #[arg(value_enum)]
    cases: Vec<Case>,
    /// Reynolds numbers for the cavity and cylinder [default: cavity 100 and 400, cylinder 20 and 100].
    #[arg(long, num_args = 1..)]
    re: Vec<f64>,
    /// Cavity side in cells.
    #[arg(long, default_value_t = 128)]
    cavity_cells: usize,
    /// Cylinder diameter in cells.
    #[arg(long, default_value_t = 20)]
    cylinder_cells: usize,
    /// Step limit per case.
    #[arg(long, default_value_t = 200_000)]
    max_steps: u64,
    /// Write each case's mean field as a wespr.field artifact into DIR.
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
}

#[derive(Debug, Clone, Copy, PartialEq, clap::ValueEnum)]
enum Case {
    Poiseuille,
    Cavity,
    Cylinder,
    All,
}

/// A case to run, returning its result and its cell size.
type CaseRun = Box<dyn Fn() -> Result<(CaseResult, f64)>>;

pub fn validate(args: &ValidateArgs) -> Result<()> {
    let wants = |c: Case| args.cases.is_empty() || args.cases.contains(&Case::All) || args.cases.contains(&c);
    let res = |defaults: &[f64]| if args.re.is_empty() { defaults.to_vec() } else { args.re.clone() };
    let mut runs: Vec<(String, CaseRun)> = Vec::new();
    if wants(Case::Poiseuille) {
        for (collision, tau) in [(Collision::Trt, 0.6), (Collision::Trt, 1.5), (Collision::Bgk, 0.6), (Collision::Bgk, 1.5)] {
            runs.push((format!("Poiseuille {collision:?} τ={tau}"), Box::new(move || Ok((poiseuille(collision, tau, 24)?, 1.0 / 24.0)))));
        }
    }
    if wants(Case::Cavity) {
        for re in res(&[100.0, 400.0]) {
            let (n, max_steps) = (args.cavity_cells, args.max_steps);
            runs.push((format!("cavity Re {re} ({n}²)"), Box::new(move || Ok((cavity(re, n, max_steps)?, 1.0 / n as f64)))));
        }
    }
    if wants(Case::Cylinder) {
        for re in res(&[20.0, 100.0]) {
            let (d, max_steps) = (args.cylinder_cells, args.max_steps.min(100_000));
            runs.push((format!("cylinder Re {re} (D = {d})"), Box::new(move || Ok((cylinder(re, d, max_steps)?, 0.1 / d as f64)))));
        }
    }
    if let Some(dir) = &args.out {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    }
    println!("{:<30} {:<32} {:>12} {:>22}  source", "case", "quantity", "measured", "reference");
    for (label, run) in runs {
        let t = Instant::now();
        let (result, resolution) = run().with_context(|| label.clone())?;
        for c in &result.checks {
            let reference = match c.reference {
                Some((lo, hi)) if lo == hi => format!("{lo:.5}"),
                Some((lo, hi)) => format!("{lo:.4} – {hi:.4}"),
                None => "–".into(),
            };
            let measured = if c.measured != 0.0 && c.measured.abs() < 1e-3 { format!("{:.2e}", c.measured) } else { format!("{:.5}", c.measured) };
            println!("{label:<30} {:<32} {measured:>12} {reference:>22}  {}", c.quantity, c.source);
        }
        let s = &result.solution;
        println!("{label:<30} {:<32} {:>12}  {}", "steps", s.steps, if s.converged { "converged" } else { "ran to its step limit" });
        println!("{label:<30} {:<32} {:>12.1}", "wall time (s)", t.elapsed().as_secs_f64());
        if let Some(dir) = &args.out {
            let path = dir.join(format!("{}.parquet", result.name));
            let mut field = result.field(resolution);
            field.info.wall_s = t.elapsed().as_secs_f64();
            field.write(&path, &Lineage::standalone("validate"))?;
            println!("{label:<30} wrote {}", path.display());
        }
    }
    Ok(())
}
