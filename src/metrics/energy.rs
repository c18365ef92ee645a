//! Modelled rotor energy from per-motor thrust, by ideal momentum (actuator-disk) theory.
//!
//! The Crazyflie logs no electrical power we trust, but per-motor thrust can be estimated; momentum theory
//! turns it into the induced (minimum aerodynamic) power P = T^{3/2}/√(2ρA). It ignores profile drag and
//! motor/ESC losses, so absolute joules are an underestimate; it is meant for comparing planners and
//! conditions on the same airframe, where those losses scale similarly.

use serde::{Deserialize, Serialize};

use super::track::{MetricsError, check_times};

/// One sample: time (s) and the thrust (N) of each of the four motors.
pub type ThrustSample = (f64, [f64; 4]);

/// Air density and rotor radius for the actuator-disk model.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RotorModel {
    /// ρ (kg/m³).
    pub air_density: f64,
    /// r (m); disk area A = π r².
    pub rotor_radius: f64,
}

impl RotorModel {
    /// Crazyflie 2.x: stock 47 mm propellers (r = 0.0235 m) in ISA sea-level air (ρ = 1.225 kg/m³).
    pub const CRAZYFLIE_2: Self = Self { air_density: 1.225, rotor_radius: 0.0235 };

    pub fn disk_area(&self) -> f64 {
        std::f64::consts::PI * self.rotor_radius * self.rotor_radius
    }
}

impl Default for RotorModel {
    fn default() -> Self {
        Self::CRAZYFLIE_2
    }
}

/// Induced power (W) of one rotor at thrust `thrust` (N): T^{3/2}/√(2ρA). Negative thrust estimates (a
/// calibration offset near idle) are clamped to 0: a fixed-pitch rotor produces no reverse thrust.
pub fn induced_power(thrust: f64, model: &RotorModel) -> f64 {
    let t = thrust.max(0.0);
    t * t.sqrt() / (2.0 * model.air_density * model.disk_area()).sqrt()
}

/// Trapezoid rule ∫ f dt over the samples, after validating time stamps and values.
fn integrate(samples: &[ThrustSample], f: impl Fn(&[f64; 4]) -> f64) -> Result<f64, MetricsError> {
    if samples.is_empty() {
        return Err(MetricsError::Empty);
    }
    let t: Vec<f64> = samples.iter().map(|s| s.0).collect();
    check_times(&t)?;
    if let Some(index) = samples.iter().position(|s| !s.1.iter().all(|x| x.is_finite())) {
        return Err(MetricsError::NonFinite { index });
    }
    Ok(samples.windows(2).map(|w| 0.5 * (f(&w[0].1) + f(&w[1].1)) * (w[1].0 - w[0].0)).sum())
}

/// Modelled rotor energy (J): trapezoid-rule integral of Σ_motors [`induced_power`]. 0 for one sample.
pub fn rotor_energy(samples: &[ThrustSample], model: &RotorModel) -> Result<f64, MetricsError> {
    integrate(samples, |th| th.iter().map(|&x| induced_power(x, model)).sum())
}

/// Thrust impulse ∫ Σ T dt (N·s), trapezoid rule: the model-free companion to [`rotor_energy`]
/// (hovering costs m·g·duration whatever the rotor model). Thrusts are taken as logged, not clamped.
pub fn thrust_impulse(samples: &[ThrustSample]) -> Result<f64, MetricsError> {
    integrate(samples, |th| th.iter().sum())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Hover of a 0.030 kg Crazyflie, g = 9.81 m/s²: total thrust 0.2943 N, 0.073575 N per motor.
    const T_HOVER: f64 = 0.030 * 9.81 / 4.0;

    #[test]
    fn hover_power_by_hand() {
        // A = π·0.0235² = 1.734945e-3 m²; 2ρA = 4.250614e-3; √ = 0.0651967.
        // T^{3/2} = 0.073575·√0.073575 = 0.073575·0.271247 = 0.0199570 → P = 0.306104 W per rotor,
        // 1.224418 W for four.
        let m = RotorModel::default();
        assert!((m.disk_area() - 1.734_945e-3).abs() < 1e-9);
        assert!((induced_power(T_HOVER, &m) - 0.306_104).abs() < 1e-6);
        let samples: Vec<ThrustSample> = (0..=10).map(|i| (i as f64, [T_HOVER; 4])).collect();
        // Constant over 10 s: 12.24418 J and 0.2943·10 = 2.943 N·s.
        assert!((rotor_energy(&samples, &m).unwrap() - 12.244_18).abs() < 1e-4);
        assert!((thrust_impulse(&samples).unwrap() - 2.943).abs() < 1e-12);
    }

    #[test]
    fn trapezoid_on_uneven_ramp() {
        // Each motor ramps linearly 0 → 0.1 N over 2 s, sampled unevenly; trapezoid is exact for a line:
        // 4 motors × ½·0.1·2 = 0.4 N·s.
        let s: Vec<ThrustSample> = [0.0, 0.3, 1.5, 2.0].iter().map(|&t| (t, [0.05 * t; 4])).collect();
        assert!((thrust_impulse(&s).unwrap() - 0.4).abs() < 1e-12);
        // Energy with one segment: ½(P(0) + P(T))·Δt; with T = 0 then T_HOVER over 1 s: 4·0.306104/2.
        let s = [(0.0, [0.0; 4]), (1.0, [T_HOVER; 4])];
        assert!((rotor_energy(&s, &RotorModel::default()).unwrap() - 0.612_209).abs() < 1e-5);
    }

    #[test]
    fn clamps_negative_and_validates() {
        assert_eq!(induced_power(-0.01, &RotorModel::default()), 0.0);
        assert_eq!(thrust_impulse(&[(0.0, [0.1; 4])]), Ok(0.0));
        assert_eq!(thrust_impulse(&[]), Err(MetricsError::Empty));
        assert_eq!(thrust_impulse(&[(1.0, [0.0; 4]), (0.5, [0.0; 4])]), Err(MetricsError::NonIncreasingTime { index: 1 }));
        assert_eq!(thrust_impulse(&[(0.0, [0.0; 4]), (1.0, [f64::NAN, 0.0, 0.0, 0.0])]), Err(MetricsError::NonFinite { index: 1 }));
    }
}
