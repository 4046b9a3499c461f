//! The washout MDA of Figures 3.1, 5.1 and 6.1: scale and limit, the frame transforms, the four
//! channels, and (for the adaptive MDA) the parameter adaptation of Chapter 6.
//!
//! One tick, in the order of the figures:
//! 1. f1, ω1 (Section 3.3);
//! 2. the simulator angles at t give a_I = L_IS f1 + g and β_C' = T_S ω1 (eqs. 6.2, 6.4, 6.19,
//!    6.21, 6.36, 6.41), or, for the revised MDA, the body-frame filters do (Chapter 5);
//! 3. every channel's filters advance t → t + Δt with those inputs held;
//! 4. the adaptive MDA then judges each parameter by a one-step finite difference of its cost
//!    (see [`super::adaptation`]) and moves it by steepest descent for the next tick.
//!
//! The pose written out is the one at t + Δt: the platform reaches it by the next tick.

use nalgebra::Vector3;

use super::adaptation;
use super::body_frame::BodyFrameFilters;
use super::coupled::{CoupledChannel, CoupledInput, CoupledLimits, CoupledState, P1, P2, P4, P5};
use super::heave::HeaveChannel;
use super::scale::{scale_limit_force, scale_limit_rate};
use super::yaw::YawChannel;
use super::{surge_pitch, sway_roll, MdaOutput};
use crate::config::Capabilities;
use crate::frames::{gravity_inertial, EulerAngles, Pose, Trig};
use crate::tuning::{Algorithm, Gradient, Tuning};

/// The inputs of the four channels for one set of simulator angles.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ChannelInputs {
    pub surge: CoupledInput,
    pub sway: CoupledInput,
    /// a_zI (eq. 6.36).
    pub heave: f64,
    /// ψ_C' (eq. 6.41).
    pub yaw: f64,
}

impl ChannelInputs {
    /// Split the inertial acceleration and the commanded Euler rates among the channels.
    #[inline]
    pub fn from_frames(accel_inertial: &Vector3<f64>, euler_rates: &EulerAngles, f1: &Vector3<f64>) -> Self {
        Self {
            surge: surge_pitch::input(accel_inertial, euler_rates, f1),
            sway: sway_roll::input(accel_inertial, euler_rates, f1),
            heave: accel_inertial.z,
            yaw: euler_rates.yaw,
        }
    }

    /// The inputs of the inertial-frame MDA at simulator angles `beta`, for the held f1 and ω1:
    /// a_I = L_IS(β) f1 + g (eqs. 6.2, 6.19, 6.36), β_C' = T_S(β) ω1 (eqs. 6.4, 6.21, 6.41).
    #[inline]
    pub fn at_angles(beta: EulerAngles, f1: &Vector3<f64>, w1: &Vector3<f64>) -> Self {
        let trig = Trig::of(beta);
        let accel = trig.l_is() * f1 + gravity_inertial();
        let rates = trig.body_to_euler_rates(*w1);
        Self::from_frames(&accel, &rates, f1)
    }
}

/// Every filter state of the MDA at one instant.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct WashoutState {
    pub surge: CoupledState,
    pub sway: CoupledState,
    pub heave: [f64; 3],
    pub yaw: [f64; 2],
}

impl WashoutState {
    /// β_S: φ_S = φ_SH + φ_SL, θ_S = θ_SH + θ_SL, ψ_S = ψ_SH (eqs. 6.7, 6.24, 6.40).
    #[inline]
    pub fn angles(&self) -> EulerAngles {
        EulerAngles::new(self.sway.angle(), self.surge.angle(), self.yaw[1])
    }
}

/// The classical, revised (body-frame) and new adaptive MDA: one structure, since the classical
/// MDA is the adaptive one whose parameters do not move.
#[derive(Debug, Clone)]
pub struct Washout {
    pub dt: f64,
    pub kf: Vector3<f64>,
    pub kw: Vector3<f64>,
    pub surge: CoupledChannel,
    pub sway: CoupledChannel,
    pub heave: HeaveChannel,
    pub yaw: YawChannel,
    pub body: Option<BodyFrameFilters>,
    pub gradient: Gradient,
    /// Sensitivity states of the analytical gradient, surge, sway, heave (Section 3.4.2).
    pub sensitivity: [[f64; 3]; 3],
    adapting: bool,
}

impl Washout {
    pub fn new(t: &Tuning, caps: &Capabilities, dt: f64) -> Self {
        let surge_limits = CoupledLimits {
            v_max: caps.surge_mps,
            d_max: caps.surge_m,
            rate_max: caps.pitch_radps,
            angle_max: caps.pitch_rad,
        };
        let sway_limits = CoupledLimits {
            v_max: caps.sway_mps,
            d_max: caps.sway_m,
            rate_max: caps.roll_radps,
            angle_max: caps.roll_rad,
        };
        let surge = match &t.surge {
            Some(c) => CoupledChannel::new(c, surge_pitch::TILT_SIGN, surge_limits),
            None => CoupledChannel::still(surge_pitch::TILT_SIGN, surge_limits),
        };
        let sway = match &t.sway {
            Some(c) => CoupledChannel::new(c, sway_roll::TILT_SIGN, sway_limits),
            None => CoupledChannel::still(sway_roll::TILT_SIGN, sway_limits),
        };
        let heave = match &t.heave {
            Some(h) => HeaveChannel::new(h, caps.heave_mps, caps.heave_m),
            None => HeaveChannel::still(caps.heave_mps, caps.heave_m),
        };
        let yaw = match &t.yaw {
            Some(y) => YawChannel::new(y, caps.yaw_radps, caps.yaw_rad),
            None => YawChannel::still(caps.yaw_radps, caps.yaw_rad),
        };
        let (kf, kw) = (t.force_scales(), t.rate_scales());
        let body = (t.algorithm == Algorithm::BodyFrame).then(|| BodyFrameFilters::new(t));
        let adapting = t.algorithm == Algorithm::Adaptive && (surge.adapts() || sway.adapts() || heave.adapts() || yaw.adapts());
        Self {
            dt,
            kf,
            kw,
            surge,
            sway,
            heave,
            yaw,
            body,
            gradient: t.gradient,
            sensitivity: [[0.0; 3]; 3],
            adapting,
        }
    }

    pub fn reset(&mut self) {
        self.surge.reset();
        self.sway.reset();
        self.heave.reset();
        self.yaw.reset();
        if let Some(b) = &mut self.body {
            b.reset();
        }
        self.sensitivity = [[0.0; 3]; 3];
    }

    pub fn state(&self) -> WashoutState {
        WashoutState {
            surge: self.surge.x,
            sway: self.sway.x,
            heave: self.heave.x,
            yaw: self.yaw.x,
        }
    }

    /// One tick: aircraft specific force (m/s^2) and body rates (rad/s) in, motion out.
    pub fn tick(&mut self, f_aa: &Vector3<f64>, w_aa: &Vector3<f64>) -> MdaOutput {
        let dt = self.dt;
        let f1 = scale_limit_force(*f_aa, self.kf);
        let w1 = scale_limit_rate(*w_aa, self.kw);
        let now = self.state();
        // The inputs held over the step, and their value at its end (they differ only when the
        // body-frame filters make them vary within the step).
        let (inputs, at_end) = match &mut self.body {
            None => {
                let i = ChannelInputs::at_angles(now.angles(), &f1, &w1);
                (i, i)
            }
            Some(body) => {
                let b = body.filter(&Trig::of(now.angles()), &f1, &w1, dt);
                (
                    ChannelInputs::from_frames(&b.mean_accel, &b.mean_rates, &f1),
                    ChannelInputs::from_frames(&b.end_accel, &b.end_rates, &f1),
                )
            }
        };
        let next = WashoutState {
            surge: self.surge.step(&now.surge, &inputs.surge, &self.surge.p, dt),
            sway: self.sway.step(&now.sway, &inputs.sway, &self.sway.p, dt),
            heave: self.heave.step(&now.heave, inputs.heave, &self.heave.p, dt),
            yaw: self.yaw.step(&now.yaw, inputs.yaw, &self.yaw.p, dt),
        };
        let out = self.output(&next, &at_end);
        if self.adapting {
            match self.gradient {
                Gradient::Numerical => adaptation::numerical(self, &now, &next, &inputs, &f1, &w1),
                Gradient::Analytical => adaptation::analytical(self, &next, &inputs, &f1, &w1),
            }
        }
        self.surge.x = next.surge;
        self.sway.x = next.sway;
        self.heave.x = next.heave;
        self.yaw.x = next.yaw;
        out
    }

    /// The pose at t + Δt and its derivatives, for the input as it stands at the end of the step:
    /// the freshest command, one the platform reaches by the next tick.
    fn output(&self, state: &WashoutState, inputs: &ChannelInputs) -> MdaOutput {
        let (s, w, h, y) = (&self.surge, &self.sway, &self.heave, &self.yaw);
        let angles = state.angles();
        let accel = Vector3::new(
            s.hp.accel(&state.surge.hp, inputs.surge.accel, s.p[P1], s.p[P2]),
            w.hp.accel(&state.sway.hp, inputs.sway.accel, w.p[P1], w.p[P2]),
            h.hp.accel(&state.heave, inputs.heave, h.p[0], h.p[1]),
        );
        let euler_rates = EulerAngles::new(
            w.rot.rate(&state.sway.rot, inputs.sway.euler_rate, w.p[P4], w.p[P5]) + state.sway.tilt[1],
            s.rot.rate(&state.surge.rot, inputs.surge.euler_rate, s.p[P4], s.p[P5]) + state.surge.tilt[1],
            y.hp.rate(&state.yaw, inputs.yaw, y.p[0], y.p[1]),
        );
        MdaOutput {
            pose: Pose::new(
                state.surge.hp[1],
                state.sway.hp[1],
                state.heave[1],
                angles.roll,
                angles.pitch,
                angles.yaw,
            ),
            accel,
            velocity: Vector3::new(state.surge.hp[2], state.sway.hp[2], state.heave[2]),
            euler_rates,
            tilt: [state.sway.tilt[2], state.surge.tilt[2]],
            tilt_rate: [state.sway.tilt[1], state.surge.tilt[1]],
        }
    }
}
