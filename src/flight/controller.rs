//! The Lee geometric tracking controller on SE(3) (Lee, Leok & McClamroch 2010, "Geometric tracking
//! control of a quadrotor UAV on SE(3)"), as the Crazyflie firmware runs it from position,
//! velocity and acceleration setpoints.

use nalgebra::{Matrix3, UnitQuaternion, Vector3};

use crate::crazyflie::{GRAVITY, INERTIA};

/// Gains, with the mass folded into the position gains as the firmware does
/// (F = m·(a_d + K_p e_p + K_d e_v + g)).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LeeGains {
    pub kp: Vector3<f64>,
    pub kd: Vector3<f64>,
    pub kr: Vector3<f64>,
    pub kw: Vector3<f64>,
}

impl Default for LeeGains {
    /// The crazyflie-firmware `controller_lee.c` defaults: Kpos_P 7, Kpos_D 4, KR 0.007/0.007/0.008,
    /// Komega 0.00115/0.00115/0.002.
    fn default() -> Self {
        LeeGains {
            kp: Vector3::repeat(7.0),
            kd: Vector3::repeat(4.0),
            kr: Vector3::new(0.007, 0.007, 0.008),
            kw: Vector3::new(0.00115, 0.00115, 0.002),
        }
    }
}

/// What the controller is asked to follow.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Setpoint {
    pub position: Vector3<f64>,
    pub velocity: Vector3<f64>,
    pub acceleration: Vector3<f64>,
    pub yaw: f64,
}

/// What the controller believes the state is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    pub position: Vector3<f64>,
    pub velocity: Vector3<f64>,
    pub attitude: UnitQuaternion<f64>,
    pub rate: Vector3<f64>,
}

/// Collective thrust (N) and body moments (N·m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Command {
    pub thrust: f64,
    pub moment: Vector3<f64>,
}

fn vee(m: &Matrix3<f64>) -> Vector3<f64> {
    Vector3::new(m[(2, 1)], m[(0, 2)], m[(1, 0)])
}

/// One control step. The desired body z axis is the direction of the desired force; the
/// desired heading fixes body x; attitude and rate errors are taken on SO(3).
pub fn lee(estimate: &Estimate, setpoint: &Setpoint, gains: &LeeGains, mass: f64) -> Command {
    let e_p = setpoint.position - estimate.position;
    let e_v = setpoint.velocity - estimate.velocity;
    let force = (setpoint.acceleration + gains.kp.component_mul(&e_p) + gains.kd.component_mul(&e_v) + Vector3::z() * GRAVITY) * mass;
    let r = estimate.attitude.to_rotation_matrix().into_inner();
    let thrust = force.dot(&(r * Vector3::z())).max(0.0);
    let b3 = force.try_normalize(1e-9).unwrap_or(Vector3::z());
    let heading = Vector3::new(setpoint.yaw.cos(), setpoint.yaw.sin(), 0.0);
    let b2 = b3.cross(&heading).try_normalize(1e-9).unwrap_or(Vector3::y());
    let b1 = b2.cross(&b3);
    let rd = Matrix3::from_columns(&[b1, b2, b3]);
    let e_r = vee(&(rd.transpose() * r - r.transpose() * rd)) * 0.5;
    let e_w = estimate.rate; // desired body rate taken as zero: the setpoints carry no jerk
    let j = Vector3::from(INERTIA);
    let gyroscopic = estimate.rate.cross(&j.component_mul(&estimate.rate));
    Command { thrust, moment: -gains.kr.component_mul(&e_r) - gains.kw.component_mul(&e_w) + gyroscopic }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::crazyflie::MASS;

    fn hover_at(p: Vector3<f64>) -> Estimate {
        Estimate { position: p, velocity: Vector3::zeros(), attitude: UnitQuaternion::identity(), rate: Vector3::zeros() }
    }

    #[test]
    fn hovering_on_the_setpoint_needs_weight_and_no_moment() {
        let sp = Setpoint { position: Vector3::new(1.0, 2.0, 0.2), velocity: Vector3::zeros(), acceleration: Vector3::zeros(), yaw: 0.0 };
        let c = lee(&hover_at(sp.position), &sp, &LeeGains::default(), MASS);
        assert!((c.thrust - MASS * GRAVITY).abs() < 1e-12);
        assert!(c.moment.norm() < 1e-15);
    }

    /// Setpoint 0.1 m along +x: the desired force tilts towards +x, so the moment about body y
    /// is positive (nose down towards +x) and about x zero.
    #[test]
    fn an_offset_setpoint_tilts_towards_it() {
        let sp = Setpoint { position: Vector3::new(0.1, 0.0, 0.0), velocity: Vector3::zeros(), acceleration: Vector3::zeros(), yaw: 0.0 };
        let c = lee(&hover_at(Vector3::zeros()), &sp, &LeeGains::default(), MASS);
        assert!(c.moment.y > 0.0 && c.moment.x.abs() < 1e-15, "{:?}", c.moment);
        // e_R for a small tilt θ about y is −sin θ… the thrust stays the vertical component.
        let tilt = (7.0f64 * 0.1 / GRAVITY).atan();
        assert!((c.moment.y - 0.007 * tilt.sin()).abs() < 1e-9, "{} vs {}", c.moment.y, 0.007 * tilt.sin());
        assert!((c.thrust - MASS * GRAVITY).abs() < 1e-12);
    }
}
