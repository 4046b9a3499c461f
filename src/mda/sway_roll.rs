//! Sway/roll (Section 6.2, eqs. 6.18-6.34): the lateral translation and the roll rotation with
//! its tilt coordination. The equations are in [`super::coupled`]; this file says what the
//! channel takes from the aircraft.

use nalgebra::Vector3;

use super::coupled::CoupledInput;
use crate::constants::GRAVITY_MPS2;
use crate::frames::EulerAngles;

/// A right-wing-down roll gives a negative lateral specific force: f_L = -fy1/g (eq. 6.23), felt
/// as S_y'' - g φ_L (eq. 6.28).
pub const TILT_SIGN: f64 = -1.0;

/// The channel's input: a_yI (eq. 6.19), φ_C' (eq. 6.21) and f_yL (eq. 6.23).
#[inline]
pub fn input(accel_inertial: &Vector3<f64>, euler_rates: &EulerAngles, f1: &Vector3<f64>) -> CoupledInput {
    CoupledInput {
        accel: accel_inertial.y,
        euler_rate: euler_rates.roll,
        tilt_force: TILT_SIGN * f1.y / GRAVITY_MPS2,
    }
}
