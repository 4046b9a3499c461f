//! The motion drive algorithms (MDA) of the thesis.
//!
//! - [`Algorithm::Classical`]: the UTIAS classical MDA, Figure 3.1 (Tables A.1, A.3);
//! - [`Algorithm::BodyFrame`]: the revised MDA with body-frame filters, Chapter 5 (Tables A.2, A.4);
//! - [`Algorithm::Adaptive`]: the new UTIAS adaptive MDA, Chapter 6 (Tables A.5, A.7-A.24), with
//!   the original analytical gradient of Section 3.4 as an option for the translational gains;
//! - [`Algorithm::None`]: case N of Section 7.1.3, a neutral platform.
//!
//! The channels live in [`surge_pitch`], [`sway_roll`] (both through [`coupled`]), [`heave`] and
//! [`yaw`]; the tick in [`washout`]; the adaptation in [`adaptation`].

pub mod adaptation;
pub mod body_frame;
pub mod coupled;
pub mod heave;
pub mod scale;
pub mod surge_pitch;
pub mod sway_roll;
pub mod washout;
pub mod yaw;

use nalgebra::Vector3;

use crate::config::Capabilities;
use crate::frames::{EulerAngles, Pose};
use crate::tuning::{Algorithm, Tuning};
use washout::Washout;

/// What the MDA commands for the next tick.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct MdaOutput {
    /// Pose of the platform frame in the inertial frame.
    pub pose: Pose,
    /// S'': inertial acceleration of the platform, m/s^2.
    pub accel: Vector3<f64>,
    /// S': inertial velocity, m/s.
    pub velocity: Vector3<f64>,
    /// β_S': Euler-angle rates, rad/s.
    pub euler_rates: EulerAngles,
    /// Roll and pitch of tilt coordination alone (φ_SL, θ_SL), rad.
    pub tilt: [f64; 2],
    /// Their rates, rad/s.
    pub tilt_rate: [f64; 2],
}

impl MdaOutput {
    pub fn is_finite(&self) -> bool {
        self.pose.is_finite()
            && self.accel.iter().all(|v| v.is_finite())
            && self.velocity.iter().all(|v| v.is_finite())
            && self.euler_rates.is_finite()
    }
}

/// The sixteen adaptive parameters, in the order of `motion.csv`.
pub const PARAM_NAMES: [&str; 16] = [
    "px1", "px2", "px4", "px5", "px7", "px8", "py1", "py2", "py4", "py5", "py7", "py8", "pz1", "pz2", "ppsi1", "ppsi2",
];

/// A motion drive algorithm built from a tuning, ready to tick.
#[derive(Debug, Clone)]
pub struct Mda {
    pub algorithm: Algorithm,
    washout: Option<Washout>,
}

impl Mda {
    pub fn new(tuning: &Tuning, caps: &Capabilities, dt: f64) -> Self {
        let washout = (tuning.algorithm != Algorithm::None).then(|| Washout::new(tuning, caps, dt));
        Self {
            algorithm: tuning.algorithm,
            washout,
        }
    }

    /// One tick: aircraft specific force (m/s^2, body axes) and body rates (rad/s) in.
    #[inline]
    pub fn tick(&mut self, specific_force: &Vector3<f64>, body_rates: &Vector3<f64>) -> MdaOutput {
        match &mut self.washout {
            Some(w) => w.tick(specific_force, body_rates),
            None => MdaOutput::default(),
        }
    }

    /// Back to neutral with the baseline parameters.
    pub fn reset(&mut self) {
        if let Some(w) = &mut self.washout {
            w.reset();
        }
    }

    /// The current adaptive parameters (baselines for a classical MDA, zeros for case N).
    pub fn params(&self) -> [f64; 16] {
        match &self.washout {
            None => [0.0; 16],
            Some(w) => {
                let (s, y, h, p) = (&w.surge.p, &w.sway.p, &w.heave.p, &w.yaw.p);
                [
                    s[0], s[1], s[2], s[3], s[4], s[5], y[0], y[1], y[2], y[3], y[4], y[5], h[0], h[1], p[0], p[1],
                ]
            }
        }
    }

    pub fn washout(&self) -> Option<&Washout> {
        self.washout.as_ref()
    }
}
