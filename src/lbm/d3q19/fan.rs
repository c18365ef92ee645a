//! The measured fan table in 3-D (issue 33's test of the 3-D field): a fan on the west wall
//! of an empty room at half its height (a free jet, as an anemometer table along a fan's axis
//! is taken), its jet solved with the Smagorinsky LES at the fan's physical Reynolds
//! number, one number fitted per setting (the outlet speed, in closed form as the 2-D
//! calibration does, `crate::lbm::calibration::fit_speed`), and that fit flown unchanged in
//! rooms of other sizes.
//!
//! One simulation serves both settings and every speed: at the air's Reynolds number the jet is
//! self-similar (Re ≳ 10⁴, Pope 2000 §5.2), so the lattice flow per unit outlet speed does not
//! depend on the speed; the lattice runs at the fastest reading's Re.

use nalgebra::{Point2, Point3, Vector2};

use super::from_scene::wind_problem3;
use super::solver::solve3;
use crate::lbm::calibration::{fit_speed, rms_error};
use crate::lbm::field::{FieldParams, Turbulence};
use crate::scene::{Fan, FanSetting, MEASURED_FAN_SPEEDS, Room, Scene, Side, Top};
use crate::wind::{FieldInfo, WindVolume};

/// An empty room, metres: the fan sits on its west wall at mid-width and mid-height.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EmptyRoom {
    pub length_m: f64,
    pub width_m: f64,
    pub height_m: f64,
}

/// The room of the 2-D failure (a 4 m × 2 m room), 2 m high.
pub const CALIBRATION_ROOM: EmptyRoom = EmptyRoom { length_m: 4.0, width_m: 2.0, height_m: 2.0 };
/// Two rooms of other sizes the fit must hold in: the 2-D model's failed transfer room (3.6 m
/// long, the default room's width) and a larger one.
pub const TRANSFER_ROOMS: [EmptyRoom; 2] =
    [EmptyRoom { length_m: 3.6, width_m: 1.6, height_m: 1.6 }, EmptyRoom { length_m: 5.0, width_m: 3.2, height_m: 2.4 }];

/// The fan as env1–3 have it: a 0.3 m outlet (their `outlet_width`, the disc's diameter).
pub const FAN_DIAMETER_M: f64 = 0.30;

/// The centreline speed per unit outlet speed at each of the table's distances, in one room.
#[derive(Debug, Clone, PartialEq)]
pub struct Centreline {
    pub room: EmptyRoom,
    pub per_unit: Vec<f64>,
    pub steps: u64,
    pub converged: bool,
    pub cells: [usize; 3],
}

/// Solves the room's jet at 1 m/s outlet speed on `field` (LES at the air's Re for the fastest
/// reading) and reads the mean speed on the fan's axis at the table's distances.
pub fn centreline(room: EmptyRoom, resolution: f64, field: &FieldParams, on_step: &(dyn Fn(u64) + Sync)) -> Result<Centreline, String> {
    let volume = room_jet(room, FAN_DIAMETER_M, resolution, field, on_step)?;
    let per_unit = MEASURED_FAN_SPEEDS
        .iter()
        .map(|&(distance, _, _)| volume.wind_at(Point3::new(distance, room.width_m / 2.0, room.height_m / 2.0)).norm())
        .collect();
    Ok(Centreline { room, per_unit, steps: volume.info.steps, converged: volume.info.converged, cells: [volume.nx, volume.ny, volume.nz] })
}

/// Solves the jet of a `diameter` disc on the room's west wall at mid-width and mid-height,
/// blowing 1 m/s along x into the room (open on its other sides and above, a floor below), on
/// `field` with the Smagorinsky LES at the air's Re for the fan table's fastest reading: the
/// mean field per m/s of outlet speed.
pub fn room_jet(room: EmptyRoom, diameter: f64, resolution: f64, field: &FieldParams, on_step: &(dyn Fn(u64) + Sync)) -> Result<WindVolume, String> {
    let field = FieldParams { re: None, smagorinsky_cs: None, ..field.clone() }.with_turbulence(Turbulence::Smagorinsky);
    let fastest = MEASURED_FAN_SPEEDS.iter().map(|r| r.2.max(r.1)).fold(0.0, f64::max);
    let lattice = field.lattice_at(field.reynolds(fastest), resolution)?;
    let scene = Scene {
        name: "empty room".into(),
        arena: Vector2::new(room.length_m, room.width_m),
        walls: vec![Side::West],
        h_min: room.height_m / 2.0,
        drone_radius: 0.0,
        start: Point2::origin(),
        goal: Point2::origin(),
        obstacles: vec![],
        fans: vec![Fan {
            name: "fan".into(),
            position: Point2::new(0.0, room.width_m / 2.0),
            direction: Vector2::x(),
            outlet_width: diameter,
            speed_mps: 1.0,
            setting: None,
            diameter: Some(diameter),
            centre_height: Some(room.height_m / 2.0),
            tilt: None,
        }],
        room: Some(Room { height: room.height_m, top: Top::Open }),
    };
    let mut problem = wind_problem3(&scene, resolution, field.u_lb)?;
    problem.domain.sponge_cells = crate::lbm::field::OPEN_EDGE_SPONGE_CELLS;
    problem.domain.storage = field.storage;
    let d = &problem.domain;
    let control = field.control(d.nx.max(d.ny).max(d.nz));
    let s = solve3(d, &lattice, &control, on_step).map_err(|e| e.to_string())?;
    let scale = problem.metres_per_second_per_lattice;
    let physical = |v: &[f32]| v.iter().map(|&u| (u as f64 * scale) as f32).collect::<Vec<_>>();
    let volume = WindVolume {
        nx: d.nx,
        ny: d.ny,
        nz: d.nz,
        resolution,
        origin: Point2::origin(),
        solid: vec![false; s.rms.len()],
        ux: physical(&s.mean_u[0]),
        uy: physical(&s.mean_u[1]),
        uz: physical(&s.mean_u[2]),
        rms: physical(&s.rms),
        density: s.mean_rho.clone(),
        info: FieldInfo {
            solver: "cpu (d3q19)".into(),
            solver_params: serde_json::Value::Null,
            metres_per_second_per_lattice: scale,
            steps: s.steps,
            residual: s.residual,
            converged: s.converged,
            wall_s: 0.0,
        },
    };
    Ok(volume)
}

/// One setting's fit in the calibration room and its errors there and in the other rooms.
#[derive(Debug, Clone, PartialEq)]
pub struct SettingFit {
    pub setting: FanSetting,
    pub outlet_speed_mps: f64,
    /// (room, simulated speeds at the table's distances, RMS error m/s), the calibration
    /// room first.
    pub rooms: Vec<(EmptyRoom, Vec<f64>, f64)>,
}

/// Fits each setting on `calibration` and applies the fit in every room of `others`.
pub fn fit_settings(calibration: &Centreline, others: &[Centreline]) -> Result<Vec<SettingFit>, String> {
    [FanSetting::Low, FanSetting::High]
        .into_iter()
        .map(|setting| {
            let measured: Vec<f64> = MEASURED_FAN_SPEEDS.iter().map(|r| if setting == FanSetting::Low { r.1 } else { r.2 }).collect();
            let speed = fit_speed(&calibration.per_unit, &measured)?;
            let rooms = std::iter::once(calibration)
                .chain(others)
                .map(|c| {
                    let simulated: Vec<f64> = c.per_unit.iter().map(|p| p * speed).collect();
                    let error = rms_error(&simulated, &measured);
                    (c.room, simulated, error)
                })
                .collect();
            Ok(SettingFit { setting, outlet_speed_mps: speed, rooms })
        })
        .collect()
}
