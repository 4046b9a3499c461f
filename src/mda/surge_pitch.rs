//! Surge/pitch (Section 6.1, eqs. 6.1-6.17): the longitudinal translation and the pitch rotation
//! with its tilt coordination. The equations are in [`super::coupled`]; this file says what the
//! channel takes from the aircraft.

use nalgebra::Vector3;

use super::coupled::CoupledInput;
use crate::constants::GRAVITY_MPS2;
use crate::frames::EulerAngles;

/// Tilt coordination pitches the nose up for a forward specific force: f_L = +fx1/g (eq. 6.6),
/// felt as S_x'' + g θ_L (eq. 6.11).
pub const TILT_SIGN: f64 = 1.0;

/// The channel's input: a_xI (eq. 6.2), θ_C' (eq. 6.4) and f_xL (eq. 6.6).
#[inline]
pub fn input(accel_inertial: &Vector3<f64>, euler_rates: &EulerAngles, f1: &Vector3<f64>) -> CoupledInput {
    CoupledInput {
        accel: accel_inertial.x,
        euler_rate: euler_rates.pitch,
        tilt_force: TILT_SIGN * f1.x / GRAVITY_MPS2,
    }
}
