//! The channel that couples a translation with a rotation: surge with pitch (Section 6.1) and
//! sway with roll (Section 6.2). Both are the same equations; only the sign of tilt coordination
//! differs (f_L = fx1/g for pitch, eq. 6.6; f_L = -fy1/g for roll, eq. 6.23), and with it the
//! sign of g θ_L in the low-pass fidelity term (eq. 6.11 against eq. 6.28). See
//! [`super::surge_pitch`] and [`super::sway_roll`] for the inputs of each.

use crate::constants::{F_THRES_MPS2, GRAVITY_MPS2, W_THRES_RADPS};
use crate::filters::{RotationalHighPass, TiltLowPass, TranslationalHighPass};
use crate::tuning::CoupledTuning;

/// Positions of P1, P2, P4, P5, P7, P8 in the parameter arrays.
pub const P1: usize = 0;
pub const P2: usize = 1;
pub const P4: usize = 2;
pub const P5: usize = 3;
pub const P7: usize = 4;
pub const P8: usize = 5;

/// The filter states of one channel.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct CoupledState {
    /// Translational high-pass `[I(S), S, S']`, eq. 6.1.
    pub hp: [f64; 3],
    /// Rotational high-pass `[I(β_H), β_H]`, eq. 6.3.
    pub rot: [f64; 2],
    /// Tilt coordination `[β_L'', β_L', β_L]`, eq. 6.5.
    pub tilt: [f64; 3],
}

impl CoupledState {
    /// β_S = β_SH + (β_SL)_LIM (eqs. 6.7, 6.24).
    #[inline]
    pub fn angle(&self) -> f64 {
        self.rot[1] + self.tilt[2]
    }
}

/// What the channel receives each tick, already in the inertial frame.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct CoupledInput {
    /// a_I along the axis (eq. 6.2 or 6.19).
    pub accel: f64,
    /// β_C', the commanded Euler rate (eq. 6.4 or 6.21).
    pub euler_rate: f64,
    /// f_L, the specific force due to tilt coordination (eq. 6.6 or 6.23).
    pub tilt_force: f64,
}

/// The motion variables the cost functions look at.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct CoupledMotion {
    pub accel_in: f64,
    pub s_acc: f64,
    pub s_vel: f64,
    pub s_pos: f64,
    pub rate_cmd: f64,
    pub rate: f64,
    pub angle: f64,
    pub tilt: f64,
}

/// The normalisations of the cost terms: the platform's single-degree-of-freedom capabilities.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CoupledLimits {
    pub v_max: f64,
    pub d_max: f64,
    pub rate_max: f64,
    pub angle_max: f64,
}

/// Which cost function of the thesis a parameter is judged by.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CostKind {
    /// i = 1, 2: eqs. 6.9, 6.26.
    Translational,
    /// i = 4, 5: eqs. 6.10, 6.27.
    Rotational,
    /// i = 7, 8: eqs. 6.11, 6.28.
    TiltCoordination,
}

impl CostKind {
    pub fn of(param: usize) -> CostKind {
        match param {
            P1 | P2 => CostKind::Translational,
            P4 | P5 => CostKind::Rotational,
            _ => CostKind::TiltCoordination,
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct CoupledChannel {
    pub hp: TranslationalHighPass,
    pub rot: RotationalHighPass,
    pub tilt: TiltLowPass,
    /// +1 for surge/pitch, -1 for sway/roll.
    pub tilt_sign: f64,
    pub limits: CoupledLimits,
    pub weights: [f64; 14],
    pub baseline: [f64; 6],
    pub step_size: [f64; 6],
    pub delta: [f64; 6],
    /// The current adaptive parameters P1, P2, P4, P5, P7, P8.
    pub p: [f64; 6],
    pub x: CoupledState,
}

impl CoupledChannel {
    pub fn new(t: &CoupledTuning, tilt_sign: f64, limits: CoupledLimits) -> Self {
        let baseline = t.params.map(|p| p.baseline);
        Self {
            hp: TranslationalHighPass::new(t.zeta_hp, t.omega_hpb),
            rot: RotationalHighPass::new(t.rot_order, t.zeta_hp_rot),
            tilt: TiltLowPass::new(t.zeta_lp, t.omega_lpb, t.tilt_rate_limit, t.tilt_accel_limit),
            tilt_sign,
            limits,
            weights: t.weights,
            baseline,
            step_size: t.params.map(|p| p.step),
            delta: t.params.map(|p| p.delta),
            p: baseline,
            x: CoupledState::default(),
        }
    }

    /// A channel that never moves: the tuning has no table for it.
    pub fn still(tilt_sign: f64, limits: CoupledLimits) -> Self {
        // Zero gains, stable breaks: whatever reaches it, nothing comes out.
        let baseline = [0.0, 1.0, 0.0, 1.0, 0.0, 0.0];
        Self {
            hp: TranslationalHighPass::new(1.0, 0.0),
            rot: RotationalHighPass::new(2, 1.0),
            tilt: TiltLowPass::new(1.0, 1.0, 1.0, 1.0),
            tilt_sign,
            limits,
            weights: [0.0; 14],
            baseline,
            step_size: [0.0; 6],
            delta: [0.0; 6],
            p: baseline,
            x: CoupledState::default(),
        }
    }

    pub fn adapts(&self) -> bool {
        self.step_size.iter().any(|&g| g != 0.0)
    }

    pub fn reset(&mut self) {
        self.x = CoupledState::default();
        self.p = self.baseline;
    }

    /// Advance every filter of the channel one step from `x` with parameters `p`.
    #[inline]
    pub fn step(&self, x: &CoupledState, input: &CoupledInput, p: &[f64; 6], dt: f64) -> CoupledState {
        CoupledState {
            hp: self.hp.step(&x.hp, input.accel, p[P1], p[P2], dt),
            rot: self.rot.step(&x.rot, input.euler_rate, p[P4], p[P5], dt),
            tilt: self.tilt.step(&x.tilt, input.tilt_force, p[P7], p[P8], dt),
        }
    }

    /// The state one step ahead with parameter `param` perturbed by `m` ΔP (eqs. 6.13, 6.14,
    /// 6.17): only the filter that parameter belongs to is advanced again; the others are nominal.
    #[inline]
    pub fn perturbed_step(
        &self,
        param: usize,
        m: f64,
        x: &CoupledState,
        nominal_next: &CoupledState,
        input: &CoupledInput,
        dt: f64,
    ) -> CoupledState {
        let p = self.perturbed(param, m);
        let mut next = *nominal_next;
        match param {
            P1 | P2 => next.hp = self.hp.step(&x.hp, input.accel, p[P1], p[P2], dt),
            P4 | P5 => next.rot = self.rot.step(&x.rot, input.euler_rate, p[P4], p[P5], dt),
            _ => next.tilt = self.tilt.step(&x.tilt, input.tilt_force, p[P7], p[P8], dt),
        }
        next
    }

    /// The parameters with `param` perturbed by `m` times its ΔP.
    #[inline]
    pub fn perturbed(&self, param: usize, m: f64) -> [f64; 6] {
        let mut p = self.p;
        p[param] += m * self.delta[param];
        p
    }

    /// The motion variables of state `x` under input `input` and parameters `p`.
    #[inline]
    pub fn motion(&self, x: &CoupledState, input: &CoupledInput, p: &[f64; 6]) -> CoupledMotion {
        let rot_rate = self.rot.rate(&x.rot, input.euler_rate, p[P4], p[P5]);
        CoupledMotion {
            accel_in: input.accel,
            s_acc: self.hp.accel(&x.hp, input.accel, p[P1], p[P2]),
            s_vel: x.hp[2],
            s_pos: x.hp[1],
            rate_cmd: input.euler_rate,
            rate: rot_rate + x.tilt[1],
            angle: x.angle(),
            tilt: x.tilt[2],
        }
    }

    /// J_xi (or J_yi) of eqs. 6.9-6.11 (6.26-6.28) for parameter `param` at value `p_value`.
    ///
    /// `f1` is the scaled and limited specific force along the axis; `s_acc_nominal` the nominal
    /// S'' used by the low-pass fidelity term (the thesis uses S, not S_P7,8, there: after 6.17e).
    pub fn cost(&self, param: usize, m: &CoupledMotion, f1: f64, s_acc_nominal: f64, p_value: f64) -> f64 {
        let w = &self.weights;
        let l = &self.limits;
        let sq = |v: f64| v * v;
        let common = w[2] * sq(m.s_vel / l.v_max) + w[3] * sq(m.s_pos / l.d_max);
        // Deviation from baseline, weight W(i+5) (index of P_i plus 5).
        let deviation = w[crate::tuning::COUPLED_PARAM_INDEX[param] + 5] * sq(p_value - self.baseline[param]);
        let rotation =
            || w[1] * sq((m.rate_cmd - m.rate) / W_THRES_RADPS) + w[4] * sq(m.rate / l.rate_max) + w[5] * sq(m.angle / l.angle_max);
        let j = match CostKind::of(param) {
            CostKind::Translational => w[0] * sq((m.accel_in - m.s_acc) / F_THRES_MPS2) + common,
            CostKind::Rotational => w[0] * sq((m.accel_in - m.s_acc) / F_THRES_MPS2) + rotation() + common,
            CostKind::TiltCoordination => {
                let felt = s_acc_nominal + self.tilt_sign * GRAVITY_MPS2 * m.tilt;
                w[0] * sq((f1 - felt) / F_THRES_MPS2) + rotation() + common
            }
        };
        0.5 * (j + deviation)
    }
}
