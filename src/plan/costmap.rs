//! The wind-aware and wind-agnostic cost maps on the planning grid: SPEC §4's original formula
//! and the drag-offset model (derived in ARCHITECTURE.md).

use nalgebra::{Point2, Vector2};
use serde::{Deserialize, Serialize};

use crate::crazyflie;
use crate::distance::{distance_transform, gaussian_smooth};
use crate::flight::controller::LeeGains;
use crate::grid::{GridFrame, OccupancyGrid, cells_along};
use crate::scene::Scene;
use crate::wind::WindField;

/// `[costmap]` in a pipeline. The `original` model's weights and thresholds follow SPEC §4.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CostParams {
    /// Planning grid cell edge, metres; must divide the arena.
    pub resolution_m: f64,
    /// Safety margin added to the drone radius when obstacles are dilated, metres.
    pub buffer_m: f64,
    /// What the wind-aware cost measures.
    pub model: CostModel,
    /// λ of the `drag_offset` model: the extra cost per metre, in metres of calm air, of air
    /// whose mean-square drag offset equals the square of the safety margin.
    pub w_offset: f64,
    /// Quasi-static offset of the drone per m/s of wind, s: κ / k_p, the linear rotor drag per
    /// unit mass over the position gain of the controller that flies the plan.
    pub offset_per_wind_s: f64,
    /// original: w_s, weight of the speed term s / max s.
    pub w_speed: f64,
    /// original: w_d, weight of the headwind term 1 − (α+1)/2.
    pub w_headwind: f64,
    /// original: w_a, weight of the crosswind term 1 − |α|.
    pub w_crosswind: f64,
    /// original: w_t, weight of RMS / max RMS, the unsteadiness term (not in the original; off by default).
    pub w_turbulence: f64,
    /// Cost recorded on obstacle cells (they are never entered) and blurred into their halo.
    pub wall_penalty: f64,
    /// σ of the Gaussian smoothing of the wind-aware map, metres (0 = none).
    pub smoothing_sigma_m: f64,
    /// original: goal alignment of the flow below which the against-flow variant runs.
    pub against_flow_threshold: f64,
    /// original: factor on the speed term in the against-flow variant.
    pub against_flow_factor: f64,
    /// Cost of every free cell for the Base planner.
    pub base_cost: f64,
}

impl Default for CostParams {
    fn default() -> Self {
        CostParams {
            resolution_m: 0.02,
            buffer_m: 0.05,
            model: CostModel::DragOffset,
            w_offset: 4.0,
            offset_per_wind_s: crazyflie::DRAG_PER_MASS[0] / LeeGains::default().kp.x,
            w_speed: 1.0,
            w_headwind: 2.0,
            w_crosswind: 1.0,
            w_turbulence: 0.0,
            wall_penalty: COST_MAX,
            smoothing_sigma_m: 0.04,
            against_flow_threshold: -0.3,
            against_flow_factor: 2.5,
            base_cost: 0.5,
        }
    }
}

/// The wind-aware cost's formula.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CostModel {
    /// SPEC §4 as the original wrote it: speed relative to the arena's fastest cell, and the
    /// flow's direction against the start → goal line. Kept for the reproduction tables.
    Original,
    /// 1 + λ·e²/d²: e² the mean-square quasi-static offset the wind forces on the drone, d the
    /// safety margin (buffer + drone radius). Calm air is the cheapest; ARCHITECTURE.md derives it.
    DragOffset,
}

impl CostModel {
    pub const ALL: [CostModel; 2] = [CostModel::Original, CostModel::DragOffset];

    /// The name `[costmap] model` takes.
    pub fn name(self) -> &'static str {
        match self {
            CostModel::Original => "original",
            CostModel::DragOffset => "drag_offset",
        }
    }
}

/// SPEC §4: free-cell costs are clamped to this range before smoothing.
pub const COST_MIN: f64 = 0.1;
pub const COST_MAX: f64 = 20.0;
/// Below this fraction of the peak speed the flow direction is scaled down towards α = 0, so
/// α stays continuous where the velocity vanishes (still air, walls).
const DIRECTION_FLOOR: f64 = 0.05;

impl CostParams {
    pub fn validate(&self, scene: &Scene) -> Result<(), String> {
        crate::checks::non_negative(&[
            ("resolution_m", self.resolution_m),
            ("buffer_m", self.buffer_m),
            ("w_speed", self.w_speed),
            ("w_headwind", self.w_headwind),
            ("w_crosswind", self.w_crosswind),
            ("w_turbulence", self.w_turbulence),
            ("w_offset", self.w_offset),
            ("offset_per_wind_s", self.offset_per_wind_s),
            ("smoothing_sigma_m", self.smoothing_sigma_m),
            ("against_flow_factor", self.against_flow_factor),
        ])?;
        if self.resolution_m <= 0.0
            || cells_along(scene.arena.x, self.resolution_m).is_none()
            || cells_along(scene.arena.y, self.resolution_m).is_none()
        {
            return Err(format!(
                "resolution_m = {} must be > 0 and divide the {} m × {} m arena (e.g. 0.02)",
                self.resolution_m, scene.arena.x, scene.arena.y
            ));
        }
        for (name, value) in [("wall_penalty", self.wall_penalty), ("base_cost", self.base_cost)] {
            if !(COST_MIN..=COST_MAX).contains(&value) {
                return Err(format!("{name} = {value} must lie in the cost range [{COST_MIN}, {COST_MAX}]"));
            }
        }
        if !(-1.0..=1.0).contains(&self.against_flow_threshold) {
            return Err(format!("against_flow_threshold = {} must lie in [-1, 1] (it is a cosine)", self.against_flow_threshold));
        }
        Ok(())
    }
}

/// Which form of the wind-aware cost ran.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Variant {
    Normal,
    /// The flow opposes the start → goal direction overall: the speed term is amplified.
    AgainstFlow,
}

/// What the cost map was built from, stored with it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CostInfo {
    pub params: CostParams,
    /// Obstacles are grown by this much (buffer + drone radius), metres.
    pub dilation_m: f64,
    pub start: [f64; 2],
    pub goal: [f64; 2],
    /// Unit vector start → goal.
    pub goal_direction: [f64; 2],
    /// Speed-weighted mean cosine between the flow and the goal direction over free cells:
    /// Σ u·g / Σ |u|.
    pub alignment: f64,
    pub variant: Variant,
    pub max_speed: f64,
    pub max_rms: f64,
}

#[cfg(test)]
impl CostInfo {
    /// The info of a cost map a test builds by hand: a goal due east, no wind.
    pub(crate) fn for_tests() -> CostInfo {
        CostInfo {
            params: CostParams::default(),
            dilation_m: 0.1,
            start: [0.0; 2],
            goal: [1.0, 0.0],
            goal_direction: [1.0, 0.0],
            alignment: 0.0,
            variant: Variant::Normal,
            max_speed: 0.0,
            max_rms: 0.0,
        }
    }
}

/// Both cost maps on the planning grid, with the interpolated field they came from.
#[derive(Debug, Clone, PartialEq)]
pub struct CostMap {
    pub frame: GridFrame,
    /// Dilated obstacles and the arena margin: cells the planner never enters.
    pub obstacle: Vec<bool>,
    /// Distance from the cell centre to the undilated obstacles or the arena edge, metres.
    pub clearance: Vec<f32>,
    pub ux: Vec<f32>,
    pub uy: Vec<f32>,
    pub speed: Vec<f32>,
    pub rms: Vec<f32>,
    /// WESPR: wind-aware cost.
    pub wespr: Vec<f32>,
    /// Base: uniform cost on free cells.
    pub base: Vec<f32>,
    pub info: CostInfo,
}

impl CostMap {
    /// Clearance at `p` (bilinear) and its gradient (central differences over one cell).
    pub fn clearance_at(&self, p: Point2<f64>) -> (f64, Vector2<f64>) {
        let h = self.frame.resolution;
        let c = |dx: f64, dy: f64| self.frame.bilinear(&self.clearance, p + Vector2::new(dx, dy));
        (c(0.0, 0.0), Vector2::new(c(h, 0.0) - c(-h, 0.0), c(0.0, h) - c(0.0, -h)) / (2.0 * h))
    }
}

/// Builds both cost maps for `scene` from `field` (which must cover the arena); the obstacles'
/// clearance comes from `occupancy`, which may be finer than the field.
pub fn build_cost_map(scene: &Scene, occupancy: &OccupancyGrid, field: &WindField, params: &CostParams) -> CostMap {
    let res = params.resolution_m;
    let frame = GridFrame {
        nx: cells_along(scene.arena.x, res).expect("validated resolution"),
        ny: cells_along(scene.arena.y, res).expect("validated resolution"),
        resolution: res,
        origin: Point2::origin(),
    };
    let field_frame = field.frame();
    let occupancy_frame = occupancy.frame();
    // Distance to solid cells: centre-to-centre minus half a cell, the solid cell's extent.
    let half = occupancy.resolution / 2.0;
    let wall_distance: Vec<f32> = distance_transform(occupancy.nx, occupancy.ny, &occupancy.solid)
        .iter()
        .map(|&d| (d as f64 * occupancy.resolution - half).max(0.0) as f32)
        .collect();

    let cells = frame.cells();
    let centres: Vec<Point2<f64>> = (0..cells).map(|k| frame.centre(k % frame.nx, k / frame.nx)).collect();
    let sample = |values: &[f32]| centres.iter().map(|&p| field_frame.bilinear(values, p) as f32).collect::<Vec<f32>>();
    let (ux, uy, speed, rms) = (sample(&field.ux), sample(&field.uy), sample(&field.speed), sample(&field.rms));
    let clearance: Vec<f32> = centres
        .iter()
        .map(|&p| {
            let edge = p.x.min(scene.arena.x - p.x).min(p.y).min(scene.arena.y - p.y);
            (occupancy_frame.bilinear(&wall_distance, p)).min(edge) as f32
        })
        .collect();
    let dilation = params.buffer_m + scene.drone_radius;
    let obstacle: Vec<bool> = clearance.iter().map(|&c| (c as f64) < dilation).collect();

    let g = (scene.goal - scene.start).try_normalize(0.0).unwrap_or(Vector2::x());
    let free = || (0..cells).filter(|&k| !obstacle[k]);
    let max_speed = free().map(|k| speed[k] as f64).fold(0.0, f64::max);
    let max_rms = free().map(|k| rms[k] as f64).fold(0.0, f64::max);
    let (along, total): (f64, f64) =
        free().map(|k| (ux[k] as f64 * g.x + uy[k] as f64 * g.y, speed[k] as f64)).fold((0.0, 0.0), |a, b| (a.0 + b.0, a.1 + b.1));
    let alignment = if total > 0.0 { along / total } else { 0.0 };
    let against_flow = params.model == CostModel::Original && alignment < params.against_flow_threshold;
    let variant = if against_flow { Variant::AgainstFlow } else { Variant::Normal };
    let w_speed = params.w_speed * if against_flow { params.against_flow_factor } else { 1.0 };
    // drag_offset: e² / d² = (κ/k_p)² (|ū|² + u'²) / d², per (m/s)².
    let offset_scale = (params.offset_per_wind_s / dilation).powi(2);

    let wall = params.wall_penalty as f32;
    let raw: Vec<f32> = (0..cells)
        .map(|k| {
            if obstacle[k] {
                return wall;
            }
            let u = Vector2::new(ux[k] as f64, uy[k] as f64);
            let s = speed[k] as f64;
            let c = match params.model {
                CostModel::Original => {
                    let (c_s, alpha) =
                        if max_speed > 0.0 { (s / max_speed, u.dot(&g) / u.norm().max(DIRECTION_FLOOR * max_speed)) } else { (0.0, 0.0) };
                    let c_d = 1.0 - (alpha + 1.0) / 2.0;
                    let c_a = 1.0 - alpha.abs();
                    let c_t = if max_rms > 0.0 { rms[k] as f64 / max_rms } else { 0.0 };
                    w_speed * c_s + params.w_headwind * c_d + params.w_crosswind * c_a + params.w_turbulence * c_t
                }
                CostModel::DragOffset => 1.0 + params.w_offset * offset_scale * (s * s + (rms[k] as f64).powi(2)),
            };
            c.clamp(COST_MIN, COST_MAX) as f32
        })
        .collect();
    let sigma = params.smoothing_sigma_m / res;
    let smoothed = match params.model {
        // SPEC §4 smooths the wall cost into the free cells beside it (a halo).
        CostModel::Original => gaussian_smooth(frame.nx, frame.ny, &raw, sigma),
        // The dilation already keeps the margin and the refinement's J_wall the clearance, so
        // here only the wind is smoothed: a Gaussian over free cells, normalised by the free
        // weight it covered.
        CostModel::DragOffset => {
            let free: Vec<f32> = obstacle.iter().map(|&o| if o { 0.0 } else { 1.0 }).collect();
            let masked: Vec<f32> = raw.iter().zip(&free).map(|(c, f)| c * f).collect();
            let (num, den) = (gaussian_smooth(frame.nx, frame.ny, &masked, sigma), gaussian_smooth(frame.nx, frame.ny, &free, sigma));
            num.iter().zip(&den).map(|(n, d)| if *d > 1e-6 { n / d } else { COST_MIN as f32 }).collect()
        }
    };
    let wespr = smoothed.iter().zip(&obstacle).map(|(&c, &o)| if o { wall } else { c.clamp(COST_MIN as f32, COST_MAX as f32) }).collect();
    let base = obstacle.iter().map(|&o| if o { wall } else { params.base_cost as f32 }).collect();
    CostMap {
        frame,
        obstacle,
        clearance,
        ux,
        uy,
        speed,
        rms,
        wespr,
        base,
        info: CostInfo {
            params: params.clone(),
            dilation_m: dilation,
            start: [scene.start.x, scene.start.y],
            goal: [scene.goal.x, scene.goal.y],
            goal_direction: [g.x, g.y],
            alignment,
            variant,
            max_speed,
            max_rms,
        },
    }
}
