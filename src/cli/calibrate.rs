//! `wespr calibrate-fan`: fit a fan inlet to anemometer readings along its jet.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result, anyhow};
use clap::builder::{PossibleValuesParser, TypedValueParser};

use crate::lbm::calibration::{CalibrationSetup, DOMAIN_WIDTH_M, MARGIN_M, calibrate, default_field_params, measured_probes, parse_probes};
use crate::lbm::field::{FieldParams, Turbulence};
use crate::scene::FanSetting;

#[derive(Debug, clap::Args)]
pub struct CalibrateArgs {
    /// Measured fan setting whose embedded WESPR readings (SPEC §3) are fitted.
    #[arg(long, default_value = "high", value_parser = PossibleValuesParser::new(FanSetting::NAMES)
        .map(|s| FanSetting::parse(&s).expect("a possible value")))]
    setting: FanSetting,
    /// Fit these readings instead: a CSV with header `distance_m,speed_mps`, one probe per row.
    #[arg(long, value_name = "FILE.csv", conflicts_with = "setting")]
    table: Option<PathBuf>,
    /// Fan outlet width, metres (the scenes' fans are 0.30 m).
    #[arg(long, value_name = "W", default_value_t = 0.3)]
    width_m: f64,
    /// Also try outlet widths of 0.25–1.5 × --width-m (one simulation each).
    #[arg(long)]
    fit_width: bool,
    /// Reynolds number of the jet simulation, on the [field] reference length (0.4 m)
    /// [default: 15.625, or with --turbulence smagorinsky the fan's physical Re in air].
    #[arg(long)]
    re: Option<f64>,
    /// Subgrid turbulence model of the jet simulation, as `[field] turbulence` (smagorinsky
    /// runs BGK at C_s 0.1 with batch-mean statistics after a spin-up).
    #[arg(long, value_enum, default_value = "none")]
    turbulence: Turbulence,
    /// Also try Re of 1/64–2 × --re, an octave apart (one simulation each; a candidate that
    /// diverges is reported and skipped). Low Re stands in for the real jet's turbulent mixing.
    #[arg(long)]
    fit_re: bool,
    /// Lattice cell edge, metres (the pipelines' grids are 0.01 m; at 0.02 m Re 250 is refused as
    /// under-resolved, more than 10 per cell of the 0.4 m reference length).
    #[arg(long, value_name = "R", default_value_t = 0.01)]
    resolution_m: f64,
    /// Lattice steps per simulation at most (each stops early once its mean field converges).
    #[arg(long, value_name = "N", default_value_t = default_field_params().max_steps)]
    max_steps: u64,
    /// Width of the room across the jet, metres: a fit should not depend on it (try another).
    #[arg(long, value_name = "W", default_value_t = DOMAIN_WIDTH_M)]
    room_width_m: f64,
    /// Free air past the farthest probe before the room's open far edge, metres.
    #[arg(long, value_name = "M", default_value_t = MARGIN_M)]
    margin_m: f64,
}

pub fn calibrate_fan(args: &CalibrateArgs) -> Result<()> {
    let started = Instant::now();
    let (probes, source) = match &args.table {
        Some(path) => {
            let text = std::fs::read_to_string(path).with_context(|| format!("cannot read the probe table {}", path.display()))?;
            (parse_probes(&text, &path.display().to_string()).map_err(anyhow::Error::msg)?, path.display().to_string())
        }
        None => (measured_probes(args.setting), format!("WESPR anemometer readings, {} setting", args.setting.name())),
    };
    let field = FieldParams { re: args.re, max_steps: args.max_steps, ..default_field_params() }.with_turbulence(args.turbulence);
    let setup = CalibrationSetup {
        room_width_m: args.room_width_m,
        margin_m: args.margin_m,
        ..CalibrationSetup::new(probes, args.resolution_m, args.width_m, field, args.fit_width, args.fit_re)
    };
    let bar = crate::logging::progress_bar(setup.max_total_steps(), &format!("{} jet simulations", setup.candidates().len()));
    let result = calibrate(&setup, &|done| bar.set_position(done));
    bar.finish_and_clear();
    let fit = result.map_err(|m| anyhow!("calibrate-fan: {m}"))?;

    let f = &setup.field;
    println!("fitting {} probes ({source})", fit.rows.len());
    println!(
        "free jet: {} × {} cells at {} m, u_lb {}, {:?}, Re on L = {} m",
        fit.cells.0, fit.cells.1, setup.resolution_m, f.u_lb, f.collision, f.reference_length_m
    );
    if fit.candidates.len() > 1 {
        println!("\n{:>9} {:>7} {:>12} {:>12}  steps", "width_m", "Re", "inlet_mps", "rms_mps");
        for c in &fit.candidates {
            match &c.fit {
                Ok(r) => println!(
                    "{:>9.3} {:>7} {:>12.3} {:>12.3}  {}{}",
                    c.outlet_width_m,
                    c.re,
                    r.inlet_speed_mps,
                    r.rms_error_mps,
                    r.steps,
                    if r.converged { "" } else { " (not converged)" }
                ),
                Err(e) => println!("{:>9.3} {:>7} failed: {e}", c.outlet_width_m, c.re),
            }
        }
    }
    println!("\n{:>10} {:>12} {:>13} {:>9}", "distance_m", "measured_mps", "simulated_mps", "error_mps");
    for r in &fit.rows {
        println!("{:>10.2} {:>12.2} {:>13.2} {:>+9.2}", r.distance_m, r.measured_mps, r.simulated_mps, r.error_mps());
    }
    println!("\nRMS error {:.3} m/s over {} probes (the original simulation: within ±0.5 m/s)", fit.rms_error_mps, fit.rows.len());
    // The physical Re of a turbulent jet is ~10⁵: whole numbers say it.
    let re = if fit.re >= 1000.0 { format!("{:.0}", fit.re) } else { fit.re.to_string() };
    println!(
        "fitted: inlet speed {:.3} m/s, outlet width {:.3} m, Re {re}  ({} steps{}, {:.1} s)",
        fit.inlet_speed_mps,
        fit.outlet_width_m,
        fit.steps,
        match (fit.converged, args.turbulence) {
            (true, _) => ", converged",
            (false, Turbulence::None) => ", not converged: the mean is over the last window",
            (false, Turbulence::Smagorinsky) => ", not converged: the mean is over every window after the spin-up",
        },
        started.elapsed().as_secs_f64()
    );
    let field = match args.turbulence {
        Turbulence::None => format!("[field] re = {re}"),
        Turbulence::Smagorinsky => "[field] turbulence = \"smagorinsky\", collision = \"bgk\" (Re follows from the fan speed)".into(),
    };
    println!("use: fan speed = {:.2} and outlet_width = {:.3} in the scene; {field}", fit.inlet_speed_mps, fit.outlet_width_m);
    Ok(())
}
