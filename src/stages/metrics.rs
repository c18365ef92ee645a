//! `metrics`: one row of metrics per flight and the experiment's aggregate table (SPEC §7).

use anyhow::{Context, Result};
use rayon::prelude::*;
use serde_json::{Value, json};

use super::{FLOWN, FlightSource, PLAN, REPLAYED, SCENE};
use crate::artifact::metrics::{FlightMetrics, MetricsSummary};
use crate::dag::{Stage, StageContext};
use crate::flight::FlightLog;
use crate::metrics::Track;
use crate::metrics::align::align_to_plan;
use crate::metrics::experiment::{Flown, measure, path_end, setpoint_track, summarise};
use crate::plan::{PlanSet, Planner};

pub struct MetricsStage {
    pub source: FlightSource,
}

impl Stage for MetricsStage {
    fn name(&self) -> &'static str {
        "metrics"
    }

    fn version(&self) -> &'static str {
        // 1.1: the summary adds penalty_displacement (Δ_p / M_nowind).
        // 1.2: metrics up to the path's end, the goal hover apart; jerk of the true positions.
        // 1.3: recorded logs aligned to their path (its start on the log's clock, the arena's origin).
        "1.3.0"
    }

    fn inputs(&self) -> &'static [&'static str] {
        match self.source {
            FlightSource::Replay => &[SCENE.stage, PLAN.stage, REPLAYED.stage],
            FlightSource::Fly => &[SCENE.stage, PLAN.stage, FLOWN.stage],
        }
    }

    fn params(&self) -> Value {
        json!({"flights_from": self.source.stage()})
    }

    fn run(&self, ctx: &StageContext) -> Result<()> {
        let (scene, plans) = (ctx.input(SCENE)?, ctx.input(PLAN)?);
        let flights = ctx.inputs_named(self.source.flights())?;
        let flown: Vec<Flown> = flights
            .into_par_iter()
            .map(|(name, flight)| {
                // A recorded log on the path's clock and in the arena's frame.
                let (flight, _) = align_to_plan(flight, &plans, scene.h_min);
                let (name, flight) = (&name, &flight);
                // A log without setpoints is compared with its planner's planned path at the flight
                // altitude, and so is a compensated flight, whose setpoints are shifted off the path
                // on purpose.
                let compensated = flight.meta.planner.is_some_and(Planner::is_compensated);
                let reference = match setpoint_track(flight).filter(|_| !compensated) {
                    Some(track) => track,
                    None => planned_track(&plans, flight, scene.h_min)
                        .with_context(|| format!("metrics: flight {name} has no setpoints and no planner to compare with"))?,
                };
                measure(name, flight, &reference, path_end(&plans, flight)).with_context(|| format!("metrics: flight {name}"))
            })
            .collect::<Result<_>>()?;
        let summary = summarise(&flown);
        ctx.write(&FlightMetrics(flown.into_iter().map(|f| f.row).collect()))?;
        ctx.write(&MetricsSummary(summary))
    }
}

fn planned_track(plans: &PlanSet, flight: &FlightLog, altitude: f64) -> Option<Track> {
    let path = plans.get(flight.meta.planner?)?;
    let (t, p) = path.samples.iter().map(|s| (s.t, nalgebra::Vector3::new(s.position.x, s.position.y, altitude))).unzip();
    Track::new(t, p).ok()
}
