//! Whether a scene can show what the experiment measures: start and goal in calm air (a drone
//! held in a jet at either end is displaced by the hover, not by the route), and every passage
//! the planner may take wide enough to fly (issue 17's limits: mean wind < 1 m/s at both ends,
//! open passages ≥ 0.3 m after dilation).

use super::table::{Cell, Column, Table};
use crate::scene::{Passage, Scene};
use crate::wind::WindField;

/// Largest mean wind speed at the start and the goal, m/s.
pub const CALM_LIMIT_MPS: f64 = 1.0;
/// Narrowest open passage, after dilation, metres.
pub const PASSAGE_LIMIT_M: f64 = 0.3;

/// What the checks found for one scene.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneChecks {
    pub start_wind_mps: f64,
    pub goal_wind_mps: f64,
    /// The narrowest passage that is open after dilation, if any is.
    pub narrowest: Option<Passage>,
}

impl SceneChecks {
    /// `field`: the fans-on mean wind; `dilation`: the cost map's obstacle growth.
    pub fn of(scene: &Scene, field: &WindField, dilation: f64) -> SceneChecks {
        let speed = |p| field.wind_at(p).norm();
        SceneChecks {
            start_wind_mps: speed(scene.start),
            goal_wind_mps: speed(scene.goal),
            narrowest: scene.passages(dilation).into_iter().find(Passage::is_open),
        }
    }

    pub fn hold(&self) -> bool {
        self.start_wind_mps < CALM_LIMIT_MPS
            && self.goal_wind_mps < CALM_LIMIT_MPS
            && self.narrowest.as_ref().is_none_or(|p| p.width_m >= PASSAGE_LIMIT_M)
    }

    pub fn table(&self, scene: &Scene) -> Table {
        let row = |check: &str, place: String, value: Option<f64>, limit: String, holds: bool| {
            vec![
                Cell::Text(check.into()),
                Cell::Text(place),
                Cell::Value(value),
                Cell::Text(limit),
                Cell::Text(if holds { "yes" } else { "no" }.into()),
            ]
        };
        let calm = |check: &str, p: nalgebra::Point2<f64>, wind: f64| {
            row(check, format!("({:.2}, {:.2})", p.x, p.y), Some(wind), format!("< {CALM_LIMIT_MPS}"), wind < CALM_LIMIT_MPS)
        };
        let passage = "narrowest open passage after dilation (m)";
        let limit = format!("≥ {PASSAGE_LIMIT_M}");
        let rows = vec![
            calm("mean wind at the start (m/s)", scene.start, self.start_wind_mps),
            calm("mean wind at the goal (m/s)", scene.goal, self.goal_wind_mps),
            match &self.narrowest {
                Some(p) => row(passage, format!("{} – {}", p.between[0], p.between[1]), Some(p.width_m), limit, p.width_m >= PASSAGE_LIMIT_M),
                None => row(passage, "none is open".into(), None, limit, true),
            },
        ];
        Table {
            name: "scene_checks".into(),
            title: "Scene checks: calm ends, flyable passages".into(),
            columns: [("check", 0), ("where", 0), ("value", 2), ("limit", 0), ("holds", 0)].map(|(h, d)| Column::new(h, d)).to_vec(),
            rows,
            notes: vec![
                "Mean wind: the fans-on field's mean speed at the point. A drone that starts or hovers in a jet is displaced there whatever route it flew, which hides the route's effect.".into(),
                "Passages: the gaps between blocking obstacles and between an obstacle and an arena edge, less the cost map's dilation (drone radius + buffer) on both sides; a gap with nothing left is closed to the planner and not counted.".into(),
            ],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report::sample_env;

    /// The sample's constructed jet (1 m/s peak, northward along x = 1.5) is calm at env2's ends;
    /// doubled to 2 m/s, with the goal moved into its core, the check fails.
    #[test]
    fn checks_read_the_wind_at_the_ends_and_the_passages() {
        let env = sample_env();
        let dilation = env.costmap.info.dilation_m;
        let checks = SceneChecks::of(&env.scene, &env.field, dilation);
        assert!(checks.start_wind_mps < 0.01, "{checks:?}");
        assert_eq!(checks.narrowest, env.scene.passages(dilation).into_iter().find(Passage::is_open));
        let mut scene = env.scene.clone();
        scene.goal = nalgebra::Point2::new(1.5, 0.3);
        let mut field = env.field.clone();
        field.ux.iter_mut().chain(field.uy.iter_mut()).for_each(|u| *u *= 2.0);
        let inside = SceneChecks::of(&scene, &field, dilation);
        assert!((inside.goal_wind_mps - 2.0).abs() < 0.02 && !inside.hold(), "{inside:?}");
        let table = inside.table(&scene);
        assert_eq!(table.rows[1][4], Cell::Text("no".into()));
    }
}
