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
/// Largest thrust of one motor, N: about 60 g of total thrust for the 7 × 16 mm motors with
/// 47 mm propellers (Bitcraze: "max recommended payload 15 g" on 27 g; Förster's thrust map at full PWM).
pub const MAX_MOTOR_THRUST: f64 = 0.147;
/// First-order time constant of motor thrust, s: an estimate for the coreless brushed motors
/// (the order of the values Crazyflie simulators use); not a measured figure.
pub const MOTOR_TIME_CONSTANT: f64 = 0.03;
/// Linear rotor drag per unit mass, 1/s, horizontal and vertical: K_aero ≈ −9.1785e-7 (xy) and
/// −10.311e-7 (z) kg/rad per unit of summed rotor speed (Förster 2015, §4.3) × 4 rotors ×
/// ≈1520 rad/s at hover, over the 27 g of the identified vehicle.
pub const DRAG_PER_MASS: [f64; 3] = [0.21, 0.21, 0.23];
pub const GRAVITY: f64 = 9.81;
