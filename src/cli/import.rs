//! `wespr import`: recorded flight logs (uSD, cfclient CSV, rosbag2 MCAP, motion-capture exports)
//! into wespr flight files.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::Args;

use crate::artifact::{Artifact, Lineage};
use crate::flight::{Condition, FlightLog};
use crate::logs::{Columns, Format, ImportOptions, file_stem, group_by_stem, import_labelled};
use crate::output_dir::{OutputDir, Overwrite, Put};
use crate::plan::Planner;
use crate::store::TMP_PREFIX;

#[derive(Debug, Args)]
#[command(after_help = "Examples:\n  \
    wespr import log00 --out flights/                      a uSD-deck log (format guessed from its magic byte)\n  \
    wespr import run.csv --format cfclient-csv --planner wespr --condition wind --trial 2\n  \
    wespr import bag.mcap --out flights/                   a Crazyswarm2 rosbag2 bag\n  \
    wespr import take.csv --body cf231                     an OptiTrack Motive export, one rigid body\n  \
    wespr import wespr-wind-00.pose.csv wespr-wind-00.target.csv   two cfclient log blocks, one flight\n  \
    wespr import run.csv --columns t=time_ms,x=pos_x,y=pos_y,z=pos_z   a CSV with its own column names\n\n\
    Each FILE becomes OUT/<file stem>.flight.mcap (a wespr.flight artifact: Foxglove opens it).\n\
    A stem of the form <planner>-<condition>-<trial> (e.g. base-wind-03) fills those fields\n\
    when the flags do not. cfclient CSV files of one session, one per log block, that share a\n\
    stem (base-wind-03.pose.csv, base-wind-03.setpoint.csv) are merged into one flight.")]
pub struct ImportArgs {
    /// Log files to import.
    #[arg(required = true, value_name = "FILE")]
    files: Vec<PathBuf>,
    #[arg(long, help = format!("Log format: {} (default: guessed from the content)", crate::logs::names()))]
    format: Option<Format>,
    /// The rigid body (Motive, Qualisys) or segment (Vicon) to import from a motion-capture
    /// export that has several (a Vicon `Subject:Segment` matches its segment name too); for a
    /// bag, the Crazyflie's name: its /tf child frame and its motion-capture body.
    #[arg(long, value_name = "NAME")]
    body: Option<String>,
    /// The variable names of a bag's LogDataGeneric topic, in the order of its values, e.g.
    /// `--log-vars est=stateEstimate.x,stateEstimate.y,stateEstimate.z` (repeatable; the topic
    /// by its last segment or in full). Without it, a crazyflies.yaml beside the bag names them.
    #[arg(long, value_name = "TOPIC=VARS", value_parser = parse_log_vars)]
    log_vars: Vec<(String, Vec<String>)>,
    /// Which columns of a CSV log hold time, position and orientation, for a header wespr does
    /// not read by itself: QUANTITY=COLUMN[:UNIT],…, e.g.
    /// `--columns t=time_ms,x=pos_x:mm,y=pos_y:mm,z=pos_z:mm`.
    ///
    /// Without it a CSV log needs a time column `Timestamp`, `timestamp` (milliseconds, as cflib
    /// hands its log callback), `time` or `t` (seconds), or one with a unit suffix (`time_us`),
    /// and Crazyflie variable names (`stateEstimate.x`, any case). Quantities: t; x, y, z; vx,
    /// vy, vz; qx, qy, qz, qw or roll, pitch, yaw (as the Crazyflie logs them). Units: t in s,
    /// ms or us, stated unless the column's name says it (`time_ms`, `timestamp` = ms, `time` =
    /// s); x, y, z in m (default) or mm; vx, vy, vz in m/s (default) or mm/s; angles in deg
    /// (default) or rad. Columns it does not name are read as without it.
    #[arg(long, value_name = "QUANTITY=COLUMN[:UNIT],…")]
    columns: Option<Columns>,
    /// Directory for the flight files (created if missing).
    #[arg(long, default_value = ".")]
    out: PathBuf,
    /// Replace flight files in OUT that wespr did not write there or that were edited since
    /// (without it such a file is kept and its import fails).
    #[arg(long)]
    force: bool,
    /// The planner whose path was flown: base or wespr.
    #[arg(long, value_parser = parse_planner)]
    planner: Option<Planner>,
    /// no_wind or wind.
    #[arg(long, value_parser = parse_condition)]
    condition: Option<Condition>,
    #[arg(long)]
    trial: Option<u32>,
    /// Refuse a damaged log (a uSD log with a corrupt record or a CRC that does not match).
    /// Without it every complete record is kept, the damage is reported with its byte offset,
    /// and the flight file is marked damaged.
    #[arg(long)]
    strict: bool,
}

pub(super) fn parse_log_vars(s: &str) -> Result<(String, Vec<String>), String> {
    let (topic, vars) = s.split_once('=').ok_or_else(|| format!("{s:?}: expected TOPIC=VAR,VAR,… (e.g. est=stateEstimate.x,stateEstimate.y)"))?;
    let vars: Vec<String> = vars.split(',').map(|v| v.trim().to_owned()).collect();
    if topic.is_empty() || vars.iter().any(String::is_empty) {
        return Err(format!("{s:?}: a topic and one or more variable names, none empty"));
    }
    Ok((topic.to_owned(), vars))
}

fn parse_planner(s: &str) -> Result<Planner, String> {
    Planner::parse(s).ok_or_else(|| format!("unknown planner {s:?}: expected base, base_star or wespr"))
}

fn parse_condition(s: &str) -> Result<Condition, String> {
    Condition::parse(s).ok_or_else(|| format!("unknown condition {s:?}: expected no_wind or wind"))
}

pub fn import(args: &ImportArgs, quiet: bool) -> Result<()> {
    let mut out_dir = OutputDir::open(&args.out)?;
    let overwrite = Overwrite { allowed: args.force, flag: "--force" };
    let mut failures = 0;
    let groups = group_by_stem(&args.files, |p| p);
    for group in &groups {
        let shown = group.iter().map(|p| p.display().to_string()).collect::<Vec<_>>().join(" + ");
        let imported = group
            .iter()
            .map(|path| std::fs::read(path).map(|bytes| (path.as_path(), bytes)).with_context(|| format!("{}: cannot read the file", path.display())))
            .collect::<Result<Vec<_>>>()
            .and_then(|read| {
                let files: Vec<(&Path, &[u8])> = read.iter().map(|(p, b)| (*p, b.as_slice())).collect();
                let options = ImportOptions {
                    strict: args.strict,
                    body: args.body.clone(),
                    log_vars: args.log_vars.iter().cloned().collect(),
                    columns: args.columns.clone(),
                };
                import_labelled(&files, args.format, &options, args.planner, args.condition, args.trial)
            });
        match imported {
            Ok((flight, notes)) => {
                let stem = match file_stem(group[0]) {
                    "" => "flight",
                    stem => stem,
                };
                let name = format!("{stem}.{}", FlightLog::FILE_NAME);
                let out = args.out.join(&name);
                let tmp = args.out.join(format!("{TMP_PREFIX}{name}"));
                flight.write(&tmp, &Lineage::standalone("import"))?;
                if let Put::Kept(kept) = out_dir.put_file(&name, &tmp, overwrite)? {
                    failures += 1;
                    eprintln!("error: {shown}: not imported, {kept}");
                    continue;
                }
                out_dir.save()?;
                if let crate::flight::Source::Imported { damage: Some(damage), .. } = &flight.meta.source {
                    eprintln!("warning: {shown} is damaged ({damage}); imported what could be read, --strict refuses it");
                }
                if !quiet {
                    println!(
                        "{shown} → {} ({} poses, {} setpoints, {} events)",
                        out.display(),
                        flight.pose.len(),
                        flight.setpoint.len(),
                        flight.events.len()
                    );
                    for note in notes {
                        println!("  note: {note}");
                    }
                }
            }
            Err(e) => {
                failures += 1;
                eprintln!("error: {e:#}");
            }
        }
    }
    if failures > 0 {
        bail!("{failures} of {} flights could not be imported", groups.len());
    }
    Ok(())
}
