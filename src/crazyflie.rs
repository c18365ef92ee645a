//! Crazyflie 2.1 physical parameters, with where each comes from. The simulator and the
//! planner's drag model read them from here.

/// Take-off mass, kg: 27 g for the Crazyflie 2.1 (Bitcraze datasheet) plus 1.6 g for the Flow deck v2.
pub const MASS: f64 = 0.0286;
/// Principal moments of inertia, kg·m² (Förster 2015, "System Identification of the Crazyflie 2.0
/// Nano Quadrocopter", ETH Zürich, Table 3.2).
pub const INERTIA: [f64; 3] = [1.395e-5, 1.436e-5, 2.173e-5];
/// Centre-to-motor distance, m (92 mm motor-to-motor diagonal; Bitcraze datasheet).
pub const ARM_LENGTH: f64 = 0.046;
/// Yaw torque per newton of thrust, m: the ratio of the torque and thrust coefficients
/// (Förster 2015, c = 0.005964552).
pub const TORQUE_PER_THRUST: f64 = 0.005964552;
/// Thrust of one motor, N, from its PWM command (0–65535): Förster 2015's static thrust map
/// f = 2.130295e-11·pwm² + 1.032633e-6·pwm + 5.484560e-4 (§3.2), zero at zero command.
pub fn thrust_from_pwm(pwm: f64) -> f64 {
    if pwm <= 0.0 { 0.0 } else { 2.130295e-11 * pwm * pwm + 1.032633e-6 * pwm + 5.484560e-4 }
}

/// The PWM command that gives `thrust` newtons (the positive root of the thrust map), 0 below
/// the map's offset.
pub fn pwm_from_thrust(thrust: f64) -> f64 {
    let (a, b, c) = (2.130295e-11, 1.032633e-6, 5.484560e-4 - thrust);
    if c >= 0.0 { 0.0 } else { (-b + (b * b - 4.0 * a * c).sqrt()) / (2.0 * a) }
}

/// Largest thrust of one motor, N: the thrust map at full command (≈ 0.16 N; 65 g in all).
pub const MAX_MOTOR_THRUST: f64 = 2.130295e-11 * 65535.0 * 65535.0 + 1.032633e-6 * 65535.0 + 5.484560e-4;
/// First-order time constant from commanded to actual rotor speed, s: identified for a
/// Crazyflie by Eschmann, Albani & Loianno 2024, "Data-Driven System Identification of
/// Quadrotors Subject to Motor Delays" (arXiv 2404.07837; T_m = 0.072 s in the authors'
/// `sysid.ipynb`, model "crazyflie"). Consistent with Bitcraze's 2015 step test ("zero to 25k rpm
/// in about 180 ms", ≈ 2.5 τ; bitcraze.io, "Measuring propeller RPM part 3").
pub const MOTOR_TIME_CONSTANT: f64 = 0.072;
/// Linear rotor drag per unit mass, 1/s, horizontal and vertical: K_aero ≈ −9.1785e-7 (xy) and
/// −10.311e-7 (z) kg/rad per unit of summed rotor speed (Förster 2015, §4.3) × 4 rotors ×
/// ≈1520 rad/s at hover, over the 27 g of the identified vehicle.
pub const DRAG_PER_MASS: [f64; 3] = [0.21, 0.21, 0.23];
/// Air density, kg/m³: dry air at a room's 20 °C and 101.325 kPa by the ideal-gas law,
/// p/(R T) = 101325 / (287.05 · 293.15) (R of dry air: ISO 2533, the ICAO standard atmosphere,
/// whose own sea-level 1.225 is at 15 °C).
pub const AIR_DENSITY: f64 = 1.204;
/// Parasitic (body) drag area C_D·A, m², horizontal and vertical. No measurement of the
/// Crazyflie's parasitic drag is published; this is C_D = 1.0, a short bluff cylinder normal to
/// the flow at Re ~ 10³–10⁴ (Hoerner 1965, "Fluid-Dynamic Drag", ch. 3), on the frontal areas the
/// datasheet's dimensions give (92 × 92 × 29 mm). From the side: the 30 mm body 15 mm high
/// (4.5e-4 m²) plus four 7 mm motors on their 29 mm mounts (8.1e-4 m²) ≈ 1.3e-3 m². From above:
/// the 30 × 30 mm body (9.0e-4 m²), four 3 mm arms 31 mm long (3.7e-4 m²) and four 9 mm motor
/// mounts (2.5e-4 m²) ≈ 1.5e-3 m² (propeller disks excluded: their drag is the rotor drag).
pub const BODY_DRAG_AREA: [f64; 3] = [1.3e-3, 1.3e-3, 1.5e-3];

/// The aerodynamic force on the airframe, N, for air moving at `relative` (wind − velocity,
/// world frame): linear rotor drag (Förster 2015) plus quadratic body drag ½ρ C_D A |u|u per axis.
/// The simulator flies it; the planner's thrust term takes its horizontal coefficients
/// (`plan::refine::CRAZYFLIE_BODY_DRAG_PER_MASS`).
pub fn aero_force(relative: [f64; 3]) -> [f64; 3] {
    let speed = relative.iter().map(|u| u * u).sum::<f64>().sqrt();
    std::array::from_fn(|k| MASS * DRAG_PER_MASS[k] * relative[k] + 0.5 * AIR_DENSITY * BODY_DRAG_AREA[k] * speed * relative[k])
}

pub const GRAVITY: f64 = 9.81;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pwm_and_thrust_maps_invert_each_other() {
        for pwm in [1000.0, 20000.0, 43000.0, 65535.0] {
            assert!((pwm_from_thrust(thrust_from_pwm(pwm)) - pwm).abs() < 1e-6, "{pwm}");
        }
        // Hover: a quarter of the weight per motor needs about 38 000 of 65 535 (the firmware's
        // take-off base thrust is of that order, ~36 000).
        let hover = pwm_from_thrust(MASS * GRAVITY / 4.0);
        assert!((35_000.0..41_000.0).contains(&hover), "{hover}");
    }

    /// Förster's thrust map against Bitcraze's independent 2015 thrust-stand table
    /// ("PWM to thrust", crazyflie-firmware docs): 57.9 g for the four motors at 93.75 % PWM.
    #[test]
    fn the_thrust_map_matches_bitcrazes_measured_thrust_near_full_command() {
        let grams = 4.0 * thrust_from_pwm(0.9375 * 65535.0) / GRAVITY * 1000.0;
        assert!((grams - 57.9).abs() < 0.03 * 57.9, "{grams} g");
        // Full command lifts 2.3 × the take-off mass: the margin a controller can use in wind.
        let ratio = 4.0 * MAX_MOTOR_THRUST / (MASS * GRAVITY);
        assert!((2.2..2.4).contains(&ratio), "{ratio}");
    }

    /// Body drag is quadratic and adds to the linear rotor drag: at 1 m/s rotor drag dominates
    /// (6.0 mN vs 0.8 mN), by 6 m/s the two are of one order (36 mN vs 28 mN).
    #[test]
    fn aero_force_is_rotor_drag_plus_quadratic_body_drag() {
        for u in [1.0, 6.0] {
            let f = aero_force([u, 0.0, 0.0]);
            let rotor = MASS * DRAG_PER_MASS[0] * u;
            let body = 0.5 * AIR_DENSITY * BODY_DRAG_AREA[0] * u * u;
            assert!((f[0] - rotor - body).abs() < 1e-15 && f[1] == 0.0 && f[2] == 0.0, "{f:?}");
        }
        let (slow, fast) = (aero_force([1.0, 0.0, 0.0])[0], aero_force([6.0, 0.0, 0.0])[0]);
        assert!(fast > 6.0 * slow, "grows faster than linearly: {slow} {fast}");
        assert_eq!(aero_force([-2.0, 0.0, 0.0])[0], -aero_force([2.0, 0.0, 0.0])[0]);
    }
}
