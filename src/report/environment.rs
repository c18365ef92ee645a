//! One environment's report: every file, in a fixed order, from the artifacts upstream.

use anyhow::{Context, Result};

use super::scene_checks::SceneChecks;
use super::table::Table;
use super::{EnvData, ReportFile, figures, readme, recording, tables};
use crate::export::trajectory::{self, Format};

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
