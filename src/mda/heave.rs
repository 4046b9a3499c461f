//! The heave channel (Section 6.3): a third-order adaptive high-pass (eq. 6.35) driven by the
//! inertial vertical acceleration of eq. 6.36.

use crate::constants::F_THRES_MPS2;
use crate::filters::TranslationalHighPass;
use crate::tuning::HeaveTuning;

/// Motion variables of eq. 6.38.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct HeaveMotion {
    pub accel_in: f64,
    pub s_acc: f64,
    pub s_vel: f64,
    pub s_pos: f64,
}

#[derive(Debug, Clone, PartialEq)]
pub struct HeaveChannel {
    pub hp: TranslationalHighPass,
    pub v_max: f64,
    pub d_max: f64,
    /// W0..W4: fidelity, velocity, displacement, deviation of Pz1 and Pz2.
    pub weights: [f64; 5],
    pub baseline: [f64; 2],
    pub step_size: [f64; 2],
    pub delta: [f64; 2],
    /// Pz1 (gain), Pz2 (break frequency).
    pub p: [f64; 2],
    /// `[I(S), S, S']`.
    pub x: [f64; 3],
}

impl HeaveChannel {
    pub fn new(t: &HeaveTuning, v_max: f64, d_max: f64) -> Self {
        let baseline = t.params.map(|p| p.baseline);
        Self {
            hp: TranslationalHighPass::new(t.zeta_hp, t.omega_hpb),
            v_max,
            d_max,
            weights: t.weights,
            baseline,
            step_size: t.params.map(|p| p.step),
            delta: t.params.map(|p| p.delta),
            p: baseline,
            x: [0.0; 3],
        }
    }

    /// A heave channel that never moves.
    pub fn still(v_max: f64, d_max: f64) -> Self {
        Self {
            hp: TranslationalHighPass::new(1.0, 0.0),
            v_max,
            d_max,
            weights: [0.0; 5],
            baseline: [0.0, 1.0],
            step_size: [0.0; 2],
            delta: [0.0; 2],
            p: [0.0, 1.0],
            x: [0.0; 3],
        }
    }

    pub fn adapts(&self) -> bool {
        self.step_size.iter().any(|&g| g != 0.0)
    }

    pub fn reset(&mut self) {
        self.x = [0.0; 3];
        self.p = self.baseline;
    }

    #[inline]
    pub fn step(&self, x: &[f64; 3], a: f64, p: &[f64; 2], dt: f64) -> [f64; 3] {
        self.hp.step(x, a, p[0], p[1], dt)
    }

    #[inline]
    pub fn perturbed(&self, i: usize, m: f64) -> [f64; 2] {
        let mut p = self.p;
        p[i] += m * self.delta[i];
        p
    }

    #[inline]
    pub fn motion(&self, x: &[f64; 3], a: f64, p: &[f64; 2]) -> HeaveMotion {
        HeaveMotion {
            accel_in: a,
            s_acc: self.hp.accel(x, a, p[0], p[1]),
            s_vel: x[2],
            s_pos: x[1],
        }
    }

    /// J_zi of eq. 6.38 for parameter `i` (0: Pz1, 1: Pz2) at value `p_value`.
    pub fn cost(&self, i: usize, m: &HeaveMotion, p_value: f64) -> f64 {
        let w = &self.weights;
        let sq = |v: f64| v * v;
        0.5 * (w[0] * sq((m.accel_in - m.s_acc) / F_THRES_MPS2)
            + w[1] * sq(m.s_vel / self.v_max)
            + w[2] * sq(m.s_pos / self.d_max)
            + w[i + 3] * sq(p_value - self.baseline[i]))
    }
}
