//! `replay`: recorded flight logs (any importer's format, or wespr flight files) as the
//! experiment's flights, in place of the simulator.

use std::path::Path;

use anyhow::{Context, Result, bail};
use serde_json::{Value, json};

use crate::dag::{Stage, StageContext};
use crate::flight::{FlightId, FlightLog};
use crate::logs::replay::ReplaySource;
use crate::logs::{Format, file_stem, group_by_stem, import_labelled};

pub struct ReplayStage {
    pub source: ReplaySource,
}

impl Stage for ReplayStage {
    fn name(&self) -> &'static str {
        "replay"
    }

    fn version(&self) -> &'static str {
        // 1.1: flight files are protobuf (wespr.flight 2.0). 1.2: CSV logs of cflib scripts and
        // mapped columns; Motive and Vicon headers of more versions.
        "1.2.0"
    }

    fn inputs(&self) -> &'static [&'static str] {
        &[]
    }

    fn params(&self) -> Value {
        let files: Vec<Value> = self
            .source
            .files
            .iter()
            .map(|(path, hash)| json!({"file": path.file_name().map(|n| n.to_string_lossy()).unwrap_or_default(), "blake3": hash}))
            .collect();
        let mut params = json!({"logs": self.source.pattern, "format": self.source.format.map(Format::name), "files": files});
        // Only when set, so the keys of existing replays stay what they were.
        let options = &self.source.options;
        if options.strict {
            params["strict"] = json!(true);
        }
        if let Some(body) = &options.body {
            params["body"] = json!(body);
        }
        if !options.log_vars.is_empty() {
            params["log_vars"] = json!(options.log_vars);
        }
        if let Some(columns) = &options.columns {
            params["columns"] = json!(columns.to_string());
        }
        params
    }

    fn run(&self, ctx: &StageContext) -> Result<()> {
        let mut names = std::collections::BTreeSet::new();
        let bar = ctx.progress(self.source.files.len() as u64, "logs");
        for group in group_by_stem(&self.source.files, |(path, _)| path) {
            let mut read = Vec::with_capacity(group.len());
            for (path, hash) in &group {
                let bytes = std::fs::read(path).with_context(|| format!("replay: cannot read {}", path.display()))?;
                if blake3::hash(&bytes).to_hex().as_str() != hash {
                    bail!("replay: {} changed since the pipeline was loaded; run again", path.display());
                }
                read.push((path.as_path(), bytes));
            }
            let files: Vec<(&Path, &[u8])> = read.iter().map(|(p, b)| (*p, b.as_slice())).collect();
            let path = files[0].0;
            let (flight, notes) = import_labelled(&files, self.source.format, &self.source.options, None, None, None)?;
            for note in notes {
                tracing::info!("replay: {}: {note}", path.display());
            }
            if let crate::flight::Source::Imported { damage: Some(damage), .. } = &flight.meta.source {
                tracing::warn!(
                    "replay: {} is damaged ({damage}); replaying what could be read, `strict = true` in [replay] refuses it",
                    path.display()
                );
            }
            if flight.pose.is_empty() {
                bail!("replay: {}", without_position(path, &flight));
            }
            let name = match (flight.meta.planner, flight.meta.condition, flight.meta.trial) {
                (Some(planner), Some(condition), Some(trial)) => FlightId { planner, condition, trial }.to_string(),
                _ => file_stem(path).to_owned(),
            };
            if !names.insert(name.clone()) {
                bail!("replay: two logs are both flight {name}; name each file <planner>-<condition>-<trial> once");
            }
            ctx.write_named(&flight, &name)?;
            bar.inc(group.len() as u64);
        }
        bar.finish_and_clear();
        Ok(())
    }
}

/// Why a log with no position samples cannot be replayed, with what it does hold, so the user
/// can tell a wrong file from a wrong logging config.
fn without_position(path: &Path, flight: &FlightLog) -> String {
    let streams = [
        ("velocities", flight.velocity.len()),
        ("setpoints", flight.setpoint.len()),
        ("motor samples", flight.motors.len()),
        ("events", flight.events.len()),
    ];
    let mut has: Vec<String> = streams.iter().filter(|(_, n)| *n > 0).map(|(what, n)| format!("{n} {what}")).collect();
    const SHOWN: usize = 8;
    let names: Vec<&str> = flight.extra.iter().map(|(name, _)| name.as_str()).collect();
    if !names.is_empty() {
        let more = names.len().saturating_sub(SHOWN);
        let listed = names[..names.len().min(SHOWN)].join(", ");
        has.push(if more > 0 { format!("variables {listed} and {more} more") } else { format!("variables {listed}") });
    }
    format!(
        "{} has no position samples, which the metrics measure; it lacks {} (or a pose topic); it has {}. \
         Log the position (the config.txt `wespr export trajectory` writes does), or leave this file out of [replay] logs",
        path.display(),
        crate::logs::variables::POSITION.join("/"),
        if has.is_empty() { "nothing else".to_owned() } else { has.join(", ") }
    )
}
