//! The yaw channel (Section 6.4): a second-order adaptive high-pass of the commanded yaw rate
//! (eq. 6.40), the rate from eq. 6.41.

use crate::constants::W_THRES_RADPS;
use crate::filters::RotationalHighPass;
use crate::tuning::YawTuning;

/// Motion variables of eq. 6.43.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct YawMotion {
    pub rate_cmd: f64,
    pub rate: f64,
    pub angle: f64,
}

#[derive(Debug, Clone, PartialEq)]
pub struct YawChannel {
    pub hp: RotationalHighPass,
    pub rate_max: f64,
    pub angle_max: f64,
    /// W0..W4: fidelity, rate, angle, deviation of Pψ1 and Pψ2.
    pub weights: [f64; 5],
    pub baseline: [f64; 2],
    pub step_size: [f64; 2],
    pub delta: [f64; 2],
    /// Pψ1 (gain), Pψ2 (break frequency).
    pub p: [f64; 2],
    /// `[I(ψ_H), ψ_H]`.
    pub x: [f64; 2],
}

impl YawChannel {
    pub fn new(t: &YawTuning, rate_max: f64, angle_max: f64) -> Self {
        let baseline = t.params.map(|p| p.baseline);
        Self {
            hp: RotationalHighPass::new(t.order, t.zeta_hp),
            rate_max,
            angle_max,
            weights: t.weights,
            baseline,
            step_size: t.params.map(|p| p.step),
            delta: t.params.map(|p| p.delta),
            p: baseline,
            x: [0.0; 2],
        }
    }

    /// A yaw channel that never moves.
    pub fn still(rate_max: f64, angle_max: f64) -> Self {
        Self {
            hp: RotationalHighPass::new(2, 1.0),
            rate_max,
            angle_max,
            weights: [0.0; 5],
            baseline: [0.0, 1.0],
            step_size: [0.0; 2],
            delta: [0.0; 2],
            p: [0.0, 1.0],
            x: [0.0; 2],
        }
    }

    pub fn adapts(&self) -> bool {
        self.step_size.iter().any(|&g| g != 0.0)
    }

    pub fn reset(&mut self) {
        self.x = [0.0; 2];
        self.p = self.baseline;
    }

    #[inline]
    pub fn step(&self, x: &[f64; 2], u: f64, p: &[f64; 2], dt: f64) -> [f64; 2] {
        self.hp.step(x, u, p[0], p[1], dt)
    }

    #[inline]
    pub fn perturbed(&self, i: usize, m: f64) -> [f64; 2] {
        let mut p = self.p;
        p[i] += m * self.delta[i];
        p
    }

    #[inline]
    pub fn motion(&self, x: &[f64; 2], u: f64, p: &[f64; 2]) -> YawMotion {
        YawMotion {
            rate_cmd: u,
            rate: self.hp.rate(x, u, p[0], p[1]),
            angle: x[1],
        }
    }

    /// J_ψi of eq. 6.43 for parameter `i` (0: Pψ1, 1: Pψ2) at value `p_value`.
    pub fn cost(&self, i: usize, m: &YawMotion, p_value: f64) -> f64 {
        let w = &self.weights;
        let sq = |v: f64| v * v;
        0.5 * (w[0] * sq((m.rate_cmd - m.rate) / W_THRES_RADPS)
            + w[1] * sq(m.rate / self.rate_max)
            + w[2] * sq(m.angle / self.angle_max)
            + w[i + 3] * sq(p_value - self.baseline[i]))
    }
}
