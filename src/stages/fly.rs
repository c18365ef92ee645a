//! `fly`: each planner's path flown in the simulator, N trials with the fans off and on; with the
//! fans on through the field's time-resolved frames when it has them, else its mean with
//! Dryden gusts. With `[fly] compensation`, each path again as its compensated label, the wind
//! flights through the reference shifted against the field's mean wind.

use anyhow::{Context, Result};
use rayon::prelude::*;
use serde_json::Value;

use super::{FIELD, FIELD_BASE_STAR, FIELD_BASE_STAR_FRAMES, FIELD_FRAMES, PLAN, SCENE};
use crate::artifact::flight::Surroundings;
use crate::dag::{Slot, Stage, StageContext};
use crate::flight::compensation::{Compensation, Response, compensate};
use crate::flight::controller::LeeGains;
use crate::flight::sim::{BaseStar, FlyParams, fly, fly_in_still_air, fly_through_frames};
use crate::flight::{Condition, FlightId, FlightLog};
use crate::plan::{PlannedPath, Planner};
use crate::scene::Scene;
use crate::wind::{WindField, WindFrames};

pub struct FlyStage {
    pub params: FlyParams,
}

impl Stage for FlyStage {
    fn name(&self) -> &'static str {
        "fly"
    }

    fn version(&self) -> &'static str {
        // 2.1: flight files are protobuf (wespr.flight 2.0) with the flight's surroundings.
        // `compensation` (which adds flights) keys by its parameter alone: without it, the
        // stage's output is what it was.
        "2.1.0"
    }

    fn inputs(&self) -> &'static [&'static str] {
        match self.params.base_star {
            BaseStar::ObstaclesRemoved => &[SCENE.stage, FIELD.stage, PLAN.stage, FIELD_BASE_STAR.stage],
            BaseStar::Off | BaseStar::FansOff => &[SCENE.stage, FIELD.stage, PLAN.stage],
        }
    }

    fn params(&self) -> Value {
        serde_json::to_value(&self.params).expect("fly parameters serialise")
    }

    fn run(&self, ctx: &StageContext) -> Result<()> {
        let scene = ctx.input(SCENE)?;
        let wind_of = |(field, frames): (Slot<WindField>, Slot<WindFrames>)| -> Result<Wind> {
            Ok(Wind { field: ctx.input(field)?, frames: ctx.input_if_written(frames)? })
        };
        let plans = ctx.input(PLAN)?;
        let star = match self.params.base_star {
            BaseStar::Off => None,
            BaseStar::ObstaclesRemoved => Some(Environment {
                scene: Scene { obstacles: vec![], ..scene.clone() },
                wind: Some(wind_of((FIELD_BASE_STAR, FIELD_BASE_STAR_FRAMES))?),
            }),
            BaseStar::FansOff => Some(Environment { scene: scene.clone(), wind: None }),
        };
        let full = Environment { scene, wind: Some(wind_of((FIELD, FIELD_FRAMES))?) };
        // Base*: Base's path, relabelled, so its flights carry their own label and seeds.
        let star_path = star.as_ref().and_then(|_| plans.get(Planner::Base)).map(|p| PlannedPath { planner: Planner::BaseStar, ..p.clone() });
        let compensated = match self.params.compensation {
            Compensation::None => Vec::new(),
            Compensation::PredictedWind => self.compensated(&plans.paths, &full)?,
        };
        let flown = plans.paths.iter().map(|p| (p, &full)).chain(star_path.iter().zip(star.iter()));
        let mut runs: Vec<(&PlannedPath, &Environment, Condition, u32)> = flown
            .flat_map(|(path, env)| Condition::ALL.into_iter().flat_map(move |c| (0..self.params.trials).map(move |k| (path, env, c, k))))
            .collect();
        // A compensated label flies its reference with the fans on and its path in still air.
        for (reference, path) in &compensated {
            for trial in 0..self.params.trials {
                runs.extend([(reference, &full, Condition::Wind, trial), (path, &full, Condition::NoWind, trial)]);
            }
        }
        let bar = ctx.progress(runs.len() as u64, "flights");
        let flights: Vec<FlightLog> = runs
            .par_iter()
            .map(|&(path, env, condition, trial)| {
                let flight = env.fly(path, condition, &self.params, trial);
                bar.inc(1);
                flight
            })
            .collect();
        bar.finish_and_clear();
        for (flight, &(path, env, condition, trial)) in flights.iter().zip(&runs) {
            if let Some(hit) = flight.events.iter().find(|e| e.kind == crate::flight::EventKind::Collision) {
                tracing::warn!("fly: {} {} trial {trial} collided at t = {:.2} s with {}", path.planner.name(), condition.name(), hit.t, hit.detail);
            }
            // What this flight flew through: its environment, the wind only with the fans on.
            let wind = env.wind.as_ref().filter(|_| condition == Condition::Wind).map(|w| &w.field);
            let surroundings = Surroundings { scene: &env.scene, path: Some(path), wind };
            flight.write_with(
                &ctx.named_path::<FlightLog>(&FlightId { planner: path.planner, condition, trial }.to_string()),
                ctx.lineage(),
                Some(&surroundings),
            )?;
        }
        Ok(())
    }
}

impl FlyStage {
    /// Per planned path, its compensated label's reference (shifted against `env`'s mean wind)
    /// and its path, both under that label.
    fn compensated(&self, paths: &[PlannedPath], env: &Environment) -> Result<Vec<(PlannedPath, PlannedPath)>> {
        let field = &env.wind.as_ref().expect("the full environment has its fans").field;
        paths
            .iter()
            .map(|path| {
                let c = compensate(path, field, &env.scene, &LeeGains::default(), Response::ClosedLoop)
                    .with_context(|| format!("fly: compensating the {} path", path.planner.name()))?;
                tracing::info!(
                    "fly: {} compensated: largest shift {:.3} m (predicted deviation {:.3} m), {} samples clipped at obstacles, setpoint peaks {:.2} m/s, {:.2} m/s²",
                    path.planner.name(),
                    c.largest_shift_m,
                    c.predicted_deviation_m,
                    c.clipped_samples,
                    c.max_speed,
                    c.max_acceleration
                );
                let label = path.planner.compensated();
                Ok((PlannedPath { planner: label, ..c.path }, PlannedPath { planner: label, ..path.clone() }))
            })
            .collect()
    }
}

/// Where a flight flies: the scene it can collide with and, if its fans run, the wind it meets
/// with them on.
struct Environment {
    scene: Scene,
    /// None: the fans stay off in both conditions (Base* with `fans_off`).
    wind: Option<Wind>,
}

/// A field's mean and, when it recorded them, its time-resolved frames.
struct Wind {
    field: WindField,
    frames: Option<WindFrames>,
}

impl Environment {
    /// One flight: with the fans on through the field's frames when it has them, else its mean
    /// with Dryden gusts.
    fn fly(&self, path: &PlannedPath, condition: Condition, params: &FlyParams, trial: u32) -> FlightLog {
        match (condition, &self.wind) {
            (Condition::Wind, Some(Wind { field, frames: Some(frames) })) => fly_through_frames(&self.scene, path, field, frames, params, trial),
            (Condition::Wind, Some(Wind { field, frames: None })) => fly(&self.scene, path, Some(field), params, trial),
            _ => fly_in_still_air(&self.scene, path, condition, params, trial),
        }
    }
}
