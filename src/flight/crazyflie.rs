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
/// First-order time constant of motor thrust, s: an estimate for the coreless brushed motors
/// (the order of the values Crazyflie simulators use); not a measured figure.
pub const MOTOR_TIME_CONSTANT: f64 = 0.03;
/// Linear rotor drag per unit mass, 1/s, horizontal and vertical: K_aero ≈ −9.1785e-7 (xy) and
/// −10.311e-7 (z) kg/rad per unit of summed rotor speed (Förster 2015, §4.3) × 4 rotors ×
/// ≈1520 rad/s at hover, over the 27 g of the identified vehicle.
pub const DRAG_PER_MASS: [f64; 3] = [0.21, 0.21, 0.23];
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
}
