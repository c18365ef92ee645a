//! `report`: one environment's tables, figures and Rerun recording, from everything upstream.
//! The files live in the stage's store entry, indexed by a `wespr.report` artifact; after a run,
//! [`publish`] mirrors them into `reports/<pipeline>/`, so the directory changes exactly when an
//! input of the report does.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use serde_json::{Value, json};

use crate::artifact::Artifact;
use crate::artifact::metrics::{FlightMetrics, MetricsSummary};
use crate::artifact::report::{IndexedFile, ReportIndex};
use crate::dag::{Stage, StageContext};
use crate::export::trajectory::{self, Format};
use crate::flight::FlightLog;
use crate::metrics::align::align_to_plan;
use crate::output_dir::{Existing, Kept, OutputDir, Overwrite, Put};
use crate::plan::PlanSet;
use crate::report::scene_checks::SceneChecks;
use crate::report::table::Table;
use crate::report::{EnvData, ReportFile, figures, recording, tables};
use crate::scene::Scene;
use crate::store::Store;

pub struct ReportStage {
    pub pipeline: String,
    /// The stage whose flights are reported: "fly" or "replay".
    pub flights_from: &'static str,
    /// `[report] trajectory`: each planner's path as a Crazyflie trajectory beside the tables.
    pub trajectory: Option<Format>,
}

impl Stage for ReportStage {
    fn name(&self) -> &'static str {
        "report"
    }

    fn version(&self) -> &'static str {
        // 1.1: the penalty table, figure and findings use the original's definition.
        // 1.2: the goal hover's table. 1.3: the scene checks. 1.4: the replay check's alignment,
        // a reason under every table without flown figures, the recording's RMS on the speed scale.
        // 1.5: the recording's camera and legend corners.
        "1.5.0"
    }

    fn inputs(&self) -> &'static [&'static str] {
        match self.flights_from {
            "replay" => &["scene", "grid", "field", "costmap", "plan", "replay", "metrics"],
            _ => &["scene", "grid", "field", "costmap", "plan", "fly", "metrics"],
        }
    }

    fn params(&self) -> Value {
        let mut params = json!({"pipeline": self.pipeline, "flights_from": self.flights_from});
        if let Some(format) = self.trajectory {
            params["trajectory"] = Value::from(format.name());
        }
        params
    }

    fn run(&self, ctx: &StageContext) -> Result<()> {
        let (scene, plans): (Scene, PlanSet) = (ctx.input("scene")?, ctx.input("plan")?);
        // Recorded logs as the metrics measured them: on their path's clock, in the arena.
        let (flights, alignments) = ctx
            .inputs_named::<FlightLog>(self.flights_from)?
            .into_iter()
            .map(|(name, flight)| {
                let (flight, alignment) = align_to_plan(flight, &plans, scene.h_min);
                ((name, flight), alignment)
            })
            .unzip();
        let env = EnvData {
            pipeline: self.pipeline.clone(),
            scene,
            grid: ctx.input("grid")?,
            field: ctx.input("field")?,
            costmap: ctx.input("costmap")?,
            plans,
            flights,
            alignments,
            metrics: ctx.input::<FlightMetrics>("metrics")?.0,
            summary: ctx.input::<MetricsSummary>("metrics")?.0,
        };
        let files = render(&env, self.flights_from == "replay", self.trajectory)?;
        write_report(ctx, &self.pipeline, &files)
    }
}

/// Every file of one environment's report, in a fixed order; with `trajectory`, each planner's
/// path as a Crazyflie trajectory too.
pub fn render(env: &EnvData, replayed: bool, trajectory: Option<Format>) -> Result<Vec<ReportFile>> {
    let ((tables, figures), rrd) = rayon::join(
        || {
            rayon::join(
                || -> Result<Vec<Table>> {
                    let mut t = tables::tables(&[env.results()])?;
                    t.push(SceneChecks::of(&env.scene, &env.field, env.costmap.info.dilation_m).table(&env.scene));
                    if replayed {
                        t.push(tables::setpoint_check(&env.flights, &env.alignments, &env.plans));
                    }
                    Ok(t)
                },
                || figures::environment_figures(env),
            )
        },
        || recording::recording(env),
    );
    let (tables, figures, rrd) = (tables.context("report: tables")?, figures.context("report: figures")?, rrd.context("report: recording")?);
    let mut intro = String::from(if replayed { "Flights: replayed from recorded logs (the pipeline's `[replay]` source).\n" } else { "" });
    let flyable = trajectory.map(|format| trajectories(env, format)).transpose()?.unwrap_or_default();
    if let Some(format) = trajectory {
        let planners: Vec<&str> = env.plans.paths.iter().map(|p| p.planner.name()).collect();
        intro += &format!(
            "Trajectories for a real Crazyflie (`[report] trajectory`): {}, each with its `.json`; fly one with `python fly_trajectory.py URI --planner {}` after putting `config.txt` on the uSD deck (`wespr export trajectory --help`).\n",
            planners.iter().map(|p| format!("[{p}.{f}]({p}.{f})", f = format.name())).collect::<Vec<_>>().join(", "),
            planners.last().copied().unwrap_or("wespr"),
        );
    }
    let mut files = vec![ReportFile::new("README.md", readme(&env.pipeline, &intro, &tables, &figures, Some(&env.pipeline)))];
    files.extend(tables.iter().flat_map(Table::files));
    files.extend(figures);
    files.extend(flyable);
    files.push(ReportFile::new(format!("{}.rrd", env.pipeline), rrd));
    Ok(files)
}

/// Each planned path as a Crazyflie trajectory (`wespr export trajectory`), with the script that
/// flies them and the uSD config that logs what replay reads.
fn trajectories(env: &EnvData, format: Format) -> Result<Vec<ReportFile>> {
    let mut files = Vec::new();
    for path in &env.plans.paths {
        let plan = format!("{}:plan", env.pipeline);
        let exported =
            trajectory::export(path, env.scene.h_min, format, &plan).with_context(|| format!("[report] trajectory: {}", path.planner.label()))?;
        files.extend(exported.files.into_iter().map(|(name, bytes)| ReportFile::new(name, bytes)));
    }
    files.extend([trajectory::FLY_SCRIPT, trajectory::USD_CONFIG].map(|(name, text)| ReportFile::new(name, text)));
    Ok(files)
}

/// The report's front page: `intro`, every table in Markdown, every figure linked, and where
/// the Rerun recording is (when there is one).
pub fn readme(title: &str, intro: &str, tables: &[Table], figures: &[ReportFile], recording: Option<&str>) -> String {
    let mut out = format!("# {title}\n\nGenerated by `wespr`; do not edit: every file here is rebuilt when an input changes.\n");
    if !intro.is_empty() {
        out += "\n";
        out += intro;
    }
    for t in tables {
        out += "\n";
        out += &t.markdown();
        out += &format!("\nAlso as [{n}.csv]({n}.csv) and [{n}.tex]({n}.tex).\n", n = t.name);
    }
    let pngs: Vec<&str> = figures.iter().filter_map(|f| f.name.strip_suffix(".png")).collect();
    if !pngs.is_empty() {
        out += "\n## Figures\n\n";
        for name in pngs {
            out += &format!("![{name}]({name}.png)\n\n([SVG]({name}.svg))\n\n");
        }
    }
    if let Some(name) = recording {
        out += &format!("\nRerun recording: `{name}.rrd` (`wespr view`; not committed, it changes with every run).\n");
    }
    out
}

/// Writes the files and their index into the stage's entry.
pub fn write_report(ctx: &StageContext, pipeline: &str, files: &[ReportFile]) -> Result<()> {
    let mut index = Vec::with_capacity(files.len());
    for f in files {
        ctx.write_file(&f.name, &f.bytes)?;
        index.push(IndexedFile { name: f.name.clone(), bytes: f.bytes.len() as u64, blake3: blake3::hash(&f.bytes).to_hex().to_string() });
    }
    ctx.write(&ReportIndex { pipeline: pipeline.to_owned(), files: index })
}

/// What [`publish`] did.
#[derive(Debug, Default, PartialEq, Eq)]
pub struct Published {
    pub dir: PathBuf,
    pub written: usize,
    pub unchanged: usize,
    pub removed: usize,
    /// Files left alone: edited since wespr wrote them, or never wespr's.
    pub kept: Vec<Kept>,
}

/// How far [`publish`] may go in a directory that holds files it did not write.
#[derive(Debug, Clone, Copy, Default)]
pub struct PublishOptions {
    /// Publish into a non-empty directory wespr never wrote (`--reports-into-existing`).
    pub into_existing: bool,
    /// Replace or remove report files even where they were edited or are not wespr's (`--overwrite`).
    pub overwrite: bool,
}

impl PublishOptions {
    pub const INTO_EXISTING_FLAG: &str = "--reports-into-existing";

    pub fn overwrite(self) -> Overwrite {
        Overwrite { allowed: self.overwrite, flag: "--overwrite" }
    }

    /// Refuses a directory wespr never wrote unless `ours` accepts everything in it (or the
    /// options say to go ahead).
    pub fn check_dir(self, dir: &OutputDir, ours: impl Fn(&str, &Existing) -> bool) -> Result<()> {
        if self.into_existing || self.overwrite {
            return Ok(());
        }
        dir.refuse_foreign(ours, Self::INTO_EXISTING_FLAG)
    }
}

/// Mirrors the report in store entry `key` into `dir`: writes what differs (atomically, each file
/// checked against the index) and removes the report files it published there before that the
/// index no longer lists. It never touches a file it did not write or one edited since
/// ([`OutputDir`]), and a directory it never wrote must hold nothing but the report's own bytes.
pub fn publish(store: &Store, key: &str, dir: &Path, options: PublishOptions) -> Result<Published> {
    let (index, _) = ReportIndex::read(&store.file(key, ReportIndex::FILE_NAME))?;
    let mut out = OutputDir::open(dir).context("the report directory")?;
    let overwrite = options.overwrite();
    options
        .check_dir(&out, |name, existing| index.files.iter().any(|f| f.name == name && *existing == Existing::File { blake3: f.blake3.clone() }))?;
    let mut done = Published { dir: dir.to_owned(), ..Published::default() };
    for f in &index.files {
        let from_store = || {
            let bytes = std::fs::read(store.file(key, &f.name)).with_context(|| format!("report file {} is missing from the store", f.name))?;
            if blake3::hash(&bytes).to_hex().as_str() != f.blake3 {
                anyhow::bail!("report file {} in the store does not match its index; run `wespr run --force --only report`", f.name);
            }
            Ok(bytes)
        };
        match out.put_hashed(&f.name, &f.blake3, from_store, overwrite)? {
            Put::Written => done.written += 1,
            Put::Unchanged => done.unchanged += 1,
            Put::Kept(k) => done.kept.push(k),
        }
    }
    let (removed, kept) = out.remove_stale(|name| index.files.iter().any(|f| f.name == name), overwrite)?;
    done.removed = removed;
    done.kept.extend(kept);
    out.save()?;
    Ok(done)
}
