//! `wespr validate`: the solver against analytic solutions and published benchmarks.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result};

use crate::artifact::{Artifact, Lineage};
use crate::lbm::Collision;
use crate::lbm::d3q19::Storage;
use crate::lbm::field::FieldParams;
use crate::lbm::validation::{CaseResult, cavity, cylinder, plane_jet, poiseuille, square_cylinder};

#[derive(Debug, clap::Args)]
pub struct ValidateArgs {
    /// Cases to run [default: all].
    #[arg(value_enum)]
    cases: Vec<Case>,
    /// Reynolds numbers for the cavity and cylinders [default: cavity 100 and 400, cylinder 20 and 100, square cylinder 150 and 1000].
    #[arg(long, num_args = 1..)]
    re: Vec<f64>,
    /// Cavity side in cells.
    #[arg(long, default_value_t = 128)]
    cavity_cells: usize,
    /// Cylinder diameter in cells.
    #[arg(long, default_value_t = 20)]
    cylinder_cells: usize,
    /// Square cylinder side in cells.
    #[arg(long, default_value_t = 10)]
    square_cells: usize,
    /// Plane-jet slot width in cells (the run is 5000 steps per cell of slot).
    #[arg(long, default_value_t = 8)]
    slot_cells: usize,
    /// Step limit per case.
    #[arg(long, default_value_t = 200_000)]
    max_steps: u64,
    /// Run the laminar cases with the Smagorinsky subgrid model at this C_s (it must vanish
    /// there: the bands stay the same).
    #[arg(long, value_name = "CS")]
    smagorinsky_cs: Option<f64>,
    /// Cell edge of the 3-D fan table's rooms, metres.
    #[arg(long, default_value_t = 0.04)]
    fan_resolution_m: f64,
    /// Cell edge of the round jet's room, metres (the 0.3 m disc is 4 cells across at 0.075).
    #[arg(long, default_value_t = 0.075)]
    jet_resolution_m: f64,
    /// How the 3-D cases store their populations (f16: Lehmann et al. 2022's FP16S).
    #[arg(long, value_enum, default_value_t = Storage::F32)]
    storage: Storage,
    /// Cube side in cells for the surface-mounted cube (the channel is 2 sides high; 16 takes
    /// about 10 minutes on 2 cores, 10 under one).
    #[arg(long, default_value_t = 16)]
    cube_cells: usize,
    /// Write each case's mean field as a wespr.field artifact into DIR.
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
}

#[derive(Debug, Clone, Copy, PartialEq, clap::ValueEnum)]
enum Case {
    Poiseuille,
    Cavity,
    Cylinder,
    /// Square cylinder shedding (Strouhal number), Re 150 and 1000, with the subgrid model.
    SquareCylinder,
    /// Turbulent plane jet from a slot at Re 30 000 with the subgrid model.
    PlaneJet,
    /// 3-D: Taylor–Green vortex decay at Re 0.5 against the Stokes rate (D3Q19).
    TaylorGreen,
    /// 3-D: Poiseuille flow in a square duct against its series solution (D3Q19).
    Duct,
    /// 3-D: the measured fan table, one outlet speed fitted per setting in a 4 m × 2 m room,
    /// the fit flown in two rooms of other sizes (D3Q19 LES; minutes).
    FanTable,
    /// 3-D: the fan's round free jet in a room 40 diameters long: centreline decay constant,
    /// spreading rate and centreline intensity against Hussein et al. 1994 and Panchapakesan &
    /// Lumley 1993 (D3Q19 LES; minutes).
    RoundJet,
    /// 3-D: a cube on the floor of a channel at Re_H 40 000: separation ahead of it and
    /// reattachment behind it against Martinuzzi & Tropea 1993 (D3Q19 LES; minutes).
    Cube,
    All,
}

/// A case to run, returning its result and its cell size.
type CaseRun = Box<dyn Fn() -> Result<(CaseResult, f64)>>;

pub fn validate(args: &ValidateArgs) -> Result<()> {
    let wants = |c: Case| args.cases.is_empty() || args.cases.contains(&Case::All) || args.cases.contains(&c);
    let res = |defaults: &[f64]| if args.re.is_empty() { defaults.to_vec() } else { args.re.clone() };
    let mut runs: Vec<(String, CaseRun)> = Vec::new();
    let les = args.smagorinsky_cs;
    let model = les.map_or(String::new(), |cs| format!(", LES C_s {cs}"));
    if wants(Case::Poiseuille) {
        // The subgrid model runs with BGK only; 0.933 is BGK's exact τ (Λ = 3/16).
        let cases: &[(Collision, f64)] = if les.is_some() {
            &[(Collision::Bgk, 0.6), (Collision::Bgk, 0.933), (Collision::Bgk, 1.5)]
        } else {
            &[(Collision::Trt, 0.6), (Collision::Trt, 1.5), (Collision::Bgk, 0.6), (Collision::Bgk, 1.5)]
        };
        for &(collision, tau) in cases {
            runs.push((format!("Poiseuille {collision:?} τ={tau}{model}"), Box::new(move || Ok((poiseuille(collision, tau, 24, les)?, 1.0 / 24.0)))));
        }
    }
    if wants(Case::Cavity) {
        for re in res(&[100.0, 400.0]) {
            let (n, max_steps) = (args.cavity_cells, args.max_steps);
            runs.push((format!("cavity Re {re} ({n}²){model}"), Box::new(move || Ok((cavity(re, n, max_steps, les)?, 1.0 / n as f64)))));
        }
    }
    if wants(Case::Cylinder) {
        for re in res(&[20.0, 100.0]) {
            let (d, max_steps) = (args.cylinder_cells, args.max_steps.min(100_000));
            runs.push((format!("cylinder Re {re} (D = {d}){model}"), Box::new(move || Ok((cylinder(re, d, max_steps, les)?, 0.1 / d as f64)))));
        }
    }
    if wants(Case::SquareCylinder) {
        let d = args.square_cells;
        let cs = les.unwrap_or(crate::lbm::field::DEFAULT_SMAGORINSKY_CS);
        for re in res(&[150.0, 1000.0]) {
            let label = format!("square cylinder Re {re} (D = {d}), LES C_s {cs}");
            runs.push((label, Box::new(move || Ok((square_cylinder(re, d, 30_000, Some(cs))?, 1.0 / d as f64)))));
        }
    }
    if wants(Case::PlaneJet) {
        let (b, cs) = (args.slot_cells, les.unwrap_or(crate::lbm::field::DEFAULT_SMAGORINSKY_CS));
        runs.push((
            format!("plane jet Re 30000 (slot {b}), LES C_s {cs}"),
            Box::new(move || Ok((plane_jet(3e4, b, 5_000 * b as u64, Some(cs))?, 1.0 / b as f64))),
        ));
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
    validate_3d(args, &wants)
}

/// The D3Q19 cases: analytic solutions, then the fan table and its transfer.
fn validate_3d(args: &ValidateArgs, wants: &dyn Fn(Case) -> bool) -> Result<()> {
    use crate::lbm::d3q19::{fan, validation};
    let row = |label: &str, quantity: &str, measured: String, reference: String, source: &str| {
        println!("{label:<30} {quantity:<32} {measured:>12} {reference:>22}  {source}");
    };
    let bits = if args.storage.is_f32() { "" } else { " f16" };
    if wants(Case::TaylorGreen) {
        let t = Instant::now();
        let v = validation::taylor_green(32, args.storage);
        let label = format!("Taylor–Green 3-D Re {} (32³){bits}", v.reynolds);
        row(
            &label,
            "energy decay rate (1/step)",
            format!("{:.6}", v.measured_rate),
            format!("{:.6}", v.analytic_rate),
            "Stokes limit 6νk² (Taylor & Green 1937)",
        );
        row(&label, "relative error", format!("{:.4}", v.relative_error()), "≤ 0.0200".into(), "tolerance: O((kΔx)²) lattice viscosity error");
        row(&label, "wall time (s)", format!("{:.1}", t.elapsed().as_secs_f64()), String::new(), "");
    }
    if wants(Case::Duct) {
        let t = Instant::now();
        let d = validation::square_duct(24, args.storage);
        let label = &format!("square duct (24², TRT Λ = 3/16){bits}");
        row(label, "centreline u (lattice)", format!("{:.6}", d.centre), format!("{:.6}", d.analytic_centre), "series, White 2006 eq. 3-48");
        row(label, "relative L2 error", format!("{:.2e}", d.l2_error), "≤ 1.00e-2".into(), "tolerance: second-order bounce-back");
        row(label, "wall time (s)", format!("{:.1}", t.elapsed().as_secs_f64()), String::new(), "");
    }
    if wants(Case::FanTable) {
        let t = Instant::now();
        let field =
            FieldParams { max_steps: 8_000, window_steps: 500, sample_every: 10, tolerance: 0.01, storage: args.storage, ..FieldParams::default() };
        let res = args.fan_resolution_m;
        let solve = |room| fan::centreline(room, res, &field, &|_| ()).map_err(anyhow::Error::msg);
        let calibration = solve(fan::CALIBRATION_ROOM)?;
        let others = fan::TRANSFER_ROOMS.iter().map(|&r| solve(r)).collect::<Result<Vec<_>>>()?;
        for fit in fan::fit_settings(&calibration, &others).map_err(anyhow::Error::msg)? {
            for (room, simulated, error) in &fit.rooms {
                let label = format!("fan {} {}×{}×{} m ({res} m){bits}", fit.setting.name(), room.length_m, room.width_m, room.height_m);
                let measured = crate::scene::MEASURED_FAN_SPEEDS.iter().map(|r| if fit.setting == crate::scene::FanSetting::Low { r.1 } else { r.2 });
                let pairs: Vec<String> = simulated.iter().zip(measured).map(|(s, m)| format!("{s:.2}/{m:.1}")).collect();
                row(&label, "outlet speed fitted (m/s)", format!("{:.3}", fit.outlet_speed_mps), String::new(), "fitted in the 4×2×2 m room");
                row(&label, "0.5/1/1.5/3 m: sim/measured", pairs.join(" "), String::new(), "WESPR fan table (SPEC §3)");
                row(&label, "RMS error (m/s)", format!("{error:.3}"), "≤ 0.300".into(), "issue 33's band");
            }
        }
        for c in std::iter::once(&calibration).chain(&others) {
            let label = format!("fan room {}×{}×{} m", c.room.length_m, c.room.width_m, c.room.height_m);
            row(
                &label,
                "cells, steps",
                format!("{}×{}×{}", c.cells[0], c.cells[1], c.cells[2]),
                format!("{} {}", c.steps, if c.converged { "converged" } else { "step limit" }),
                "",
            );
        }
        row("fan table", "wall time (s)", format!("{:.1}", t.elapsed().as_secs_f64()), String::new(), "");
    }
    if wants(Case::RoundJet) {
        use crate::lbm::d3q19::round_jet::{FIT_FROM_D, FIT_TO_D, round_jet};
        let t = Instant::now();
        // A spin-up of several transits of the decaying jet to the far end (∝ L²/(D u₀)),
        // then batch means.
        let field = FieldParams {
            max_steps: 20_000,
            window_steps: 1_000,
            sample_every: 10,
            tolerance: 0.01,
            spin_up_steps: Some(8_000),
            storage: args.storage,
            ..FieldParams::default()
        };
        let res = args.jet_resolution_m;
        let jet = round_jet(res, &field, &|_| ()).map_err(anyhow::Error::msg)?;
        let label = format!("round jet ({}×{}×{}, D = {:.0} cells){bits}", jet.cells[0], jet.cells[1], jet.cells[2], fan::FAN_DIAMETER_M / res);
        let range = format!("x/D {FIT_FROM_D}–{FIT_TO_D}");
        row(
            &label,
            &format!("decay constant B ({range})"),
            format!("{:.2}", jet.decay_constant),
            "5.8–6.1".into(),
            "Hussein et al. 1994; Panchapakesan & Lumley 1993; Pope 2000 Table 5.1",
        );
        row(&label, "virtual origin x₀/D", format!("{:.1}", jet.virtual_origin_d), String::new(), "");
        row(
            &label,
            &format!("spreading rate dr½/dx ({range})"),
            format!("{:.3}", jet.spreading_rate),
            "0.094–0.100".into(),
            "Hussein et al. 1994; Panchapakesan & Lumley 1993",
        );
        row(
            &label,
            "centreline √(u′²+v′²+w′²)/U_c",
            format!("{:.3}", jet.intensity),
            "0.25–0.43".into(),
            "axial 0.25 (Hussein et al.) to isotropic √3·0.25",
        );
        let profile: Vec<String> = jet
            .stations
            .iter()
            .filter(|s| (s.x_d as usize).is_multiple_of(4))
            .map(|s| format!("{:.0}:{:.3}/{:.2}", s.x_d, s.centre, s.half_width_d))
            .collect();
        row(&label, "x/D: U_c/U₀ / r½/D", profile.join(" "), String::new(), "");
        row(&label, "steps", format!("{} {}", jet.steps, if jet.converged { "converged" } else { "step limit" }), String::new(), "");
        row(&label, "wall time (s)", format!("{:.1}", t.elapsed().as_secs_f64()), String::new(), "");
    }
    if wants(Case::Cube) {
        use crate::lbm::d3q19::cube::{REATTACHMENT_H, REYNOLDS, SEPARATION_H, cube};
        let t = Instant::now();
        let flow = cube(args.cube_cells, args.smagorinsky_cs.unwrap_or(crate::lbm::field::DEFAULT_SMAGORINSKY_CS), args.storage, &|_| ())
            .map_err(anyhow::Error::msg)?;
        let label = format!("cube Re_H {REYNOLDS} ({}×{}×{}){bits}", flow.cells[0], flow.cells[1], flow.cells[2]);
        let source = "Martinuzzi & Tropea 1993 (oil film)";
        row(&label, "separation ahead X_F/H", format!("{:.2}", flow.separation_h), format!("{SEPARATION_H:.2}"), source);
        row(&label, "reattachment behind X_R/H", format!("{:.2}", flow.reattachment_h), format!("{REATTACHMENT_H:.2}"), source);
        row(&label, "steps", format!("{} {}", flow.steps, if flow.converged { "converged" } else { "step limit" }), String::new(), "");
        row(&label, "wall time (s)", format!("{:.1}", t.elapsed().as_secs_f64()), String::new(), "");
    }
    Ok(())
}
