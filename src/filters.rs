//! The washout filters of every channel, as state equations, and their transfer functions.
//!
//! Each filter is written exactly as the thesis writes it: the highest derivative as an algebraic
//! function of the integrator states and the input (eqs. 6.1, 6.3, 6.5). States are integrated
//! with the classical fourth-order Runge-Kutta method, the input held over the step. O'Toole
//! showed that a coarse integrator adds spurious oscillation (Section 3.4.2); RK4 at 180 Hz keeps
//! the step response within a fraction of a percent of the exact one (tests/mda_numerics.rs).
//! The same integrator advances nominal and perturbed states, so the finite differences of the
//! adaptation see only the perturbation.

use nalgebra::Complex;

/// One classical RK4 step of `x' = f(x)` over `dt` (the input is inside `f`, held).
#[inline(always)]
pub fn rk4<const N: usize>(x: &[f64; N], dt: f64, f: impl Fn(&[f64; N]) -> [f64; N]) -> [f64; N] {
    let add = |a: &[f64; N], k: &[f64; N], h: f64| -> [f64; N] {
        let mut out = *a;
        for i in 0..N {
            out[i] += h * k[i];
        }
        out
    };
    let k1 = f(x);
    let k2 = f(&add(x, &k1, 0.5 * dt));
    let k3 = f(&add(x, &k2, 0.5 * dt));
    let k4 = f(&add(x, &k3, dt));
    let mut out = *x;
    for i in 0..N {
        out[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    }
    out
}

/// Third-order translational high-pass, eqs. 3.2-3.4 / 6.1, 6.18, 6.35:
///
/// S'' = P1 a - (k1 P2 + k3) S' - (k1 k3 P2 + k2 P2²) S - (k2 k3 P2²) I(S),  k2 = 1.
///
/// States `[I(S), S, S']`. With k3 = 0 the filter is second order (tilt coordination adds the
/// missing order for surge and sway, Section 3.3).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TranslationalHighPass {
    /// k1 = 2 ζ_hp.
    pub k1: f64,
    /// k3 = ω_hpb, the first-order break.
    pub k3: f64,
}

impl TranslationalHighPass {
    pub fn new(zeta: f64, omega_b: f64) -> Self {
        Self {
            k1: 2.0 * zeta,
            k3: omega_b,
        }
    }

    /// S'' from the states, the input `a`, the gain `p1` and the break frequency `p2` (eq. 6.1).
    #[inline(always)]
    pub fn accel(&self, x: &[f64; 3], a: f64, p1: f64, p2: f64) -> f64 {
        let (k1, k3) = (self.k1, self.k3);
        p1 * a - (k1 * p2 + k3) * x[2] - (k1 * k3 * p2 + p2 * p2) * x[1] - (k3 * p2 * p2) * x[0]
    }

    /// Advance `[I(S), S, S']` one step with `a` held.
    #[inline(always)]
    pub fn step(&self, x: &[f64; 3], a: f64, p1: f64, p2: f64, dt: f64) -> [f64; 3] {
        rk4(x, dt, |s| [s[1], s[2], self.accel(s, a, p1, p2)])
    }

    /// S''/a at `s`: P1 s³ / ((s² + 2ζωs + ω²)(s + ω_b)).
    pub fn response(&self, s: Complex<f64>, p1: f64, p2: f64) -> Complex<f64> {
        p1 * s * s * s / ((s * s + self.k1 * p2 * s + p2 * p2) * (s + self.k3))
    }
}

/// Rotational high-pass of the Euler-angle rate, eqs. 3.9-3.11 / 6.3, 6.20, 6.40:
///
/// order 2: β_H' = P4 β_C' - k4 P5 β_H - k5 P5² I(β_H),  k5 = 1;
/// order 1: β_H' = P4 β_C' - P5 β_H  (i.e. P4 s/(s + ω) on the rate).
///
/// States `[I(β_H), β_H]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RotationalHighPass {
    pub order: u8,
    /// k4 = 2 ζ_hp (order 2).
    pub k4: f64,
}

impl RotationalHighPass {
    pub fn new(order: u8, zeta: f64) -> Self {
        Self { order, k4: 2.0 * zeta }
    }

    /// β_H' from the states, the commanded Euler rate `u`, gain `p4` and break `p5`.
    #[inline(always)]
    pub fn rate(&self, x: &[f64; 2], u: f64, p4: f64, p5: f64) -> f64 {
        if self.order == 1 {
            p4 * u - p5 * x[1]
        } else {
            p4 * u - self.k4 * p5 * x[1] - p5 * p5 * x[0]
        }
    }

    #[inline(always)]
    pub fn step(&self, x: &[f64; 2], u: f64, p4: f64, p5: f64, dt: f64) -> [f64; 2] {
        rk4(x, dt, |s| [s[1], self.rate(s, u, p4, p5)])
    }

    /// β_H'/β_C' (equivalently β_H/β_A for the angle) at `s`.
    pub fn response(&self, s: Complex<f64>, p4: f64, p5: f64) -> Complex<f64> {
        if self.order == 1 {
            p4 * s / (s + p5)
        } else {
            p4 * s * s / (s * s + self.k4 * p5 * s + p5 * p5)
        }
    }
}

/// Tilt coordination: third-order low-pass with the tilt-rate and tilt-acceleration limits acting
/// on its integrator states, eqs. 3.6-3.7 / 6.5, 6.22:
///
/// θ_L''' = k8 P7 P8² f_L - (k6 P8 + k8) θ_L'' - (k6 k8 P8 + k7 P8²) θ_L' - (k7 k8 P8²) θ_L, k7 = 1,
/// θ_L'' = LIM(∫θ_L''', ±accel_limit), θ_L' = LIM(∫θ_L'', ±rate_limit), θ_L = ∫θ_L'.
///
/// States `[θ_L'', θ_L', θ_L]`. The limits act on the states themselves, so the feedback sees the
/// limited values and the correct steady tilt is still reached (Section 3.3, item 2).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TiltLowPass {
    /// k6 = 2 ζ_lp.
    pub k6: f64,
    /// k8 = ω_lpb, the first-order break.
    pub k8: f64,
    pub rate_limit: f64,
    pub accel_limit: f64,
}

/// LIM(c, ±d) of the footnote to eq. 6.5.
#[inline(always)]
pub fn lim(c: f64, d: f64) -> f64 {
    c.clamp(-d, d)
}

impl TiltLowPass {
    pub fn new(zeta: f64, omega_b: f64, rate_limit: f64, accel_limit: f64) -> Self {
        Self {
            k6: 2.0 * zeta,
            k8: omega_b,
            rate_limit,
            accel_limit,
        }
    }

    #[inline(always)]
    fn jerk(&self, x: &[f64; 3], f_l: f64, p7: f64, p8: f64) -> f64 {
        let (k6, k8) = (self.k6, self.k8);
        k8 * p7 * p8 * p8 * f_l - (k6 * p8 + k8) * x[0] - (k6 * k8 * p8 + p8 * p8) * x[1] - (k8 * p8 * p8) * x[2]
    }

    /// Advance `[θ_L'', θ_L', θ_L]` one step with `f_l` held; the limited integrators saturate.
    #[inline(always)]
    pub fn step(&self, x: &[f64; 3], f_l: f64, p7: f64, p8: f64, dt: f64) -> [f64; 3] {
        let (al, rl) = (self.accel_limit, self.rate_limit);
        let next = rk4(x, dt, |s| {
            let acc = lim(s[0], al);
            let rate = lim(s[1], rl);
            [self.jerk(&[acc, rate, s[2]], f_l, p7, p8), acc, rate]
        });
        [lim(next[0], al), lim(next[1], rl), next[2]]
    }

    /// θ_L/f_L at `s` without the limits: k8 P7 P8² / ((s² + k6 P8 s + P8²)(s + k8)).
    pub fn response(&self, s: Complex<f64>, p7: f64, p8: f64) -> Complex<f64> {
        self.k8 * p7 * p8 * p8 / ((s * s + self.k6 * p8 * s + p8 * p8) * (s + self.k8))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rk4_integrates_exponential() {
        let mut x = [1.0];
        for _ in 0..100 {
            x = rk4(&x, 0.01, |s| [-s[0]]);
        }
        assert!((x[0] - (-1.0f64).exp()).abs() < 1e-9);
    }

    #[test]
    fn tilt_states_never_exceed_limits() {
        let lp = TiltLowPass::new(1.0, 100.0, 0.0698, 100.0);
        let mut x = [0.0; 3];
        for _ in 0..4000 {
            x = lp.step(&x, 0.5, 1.0, 3.0, 0.005556);
            assert!(x[0].abs() <= 100.0 && x[1].abs() <= 0.0698);
        }
        // Steady tilt equals the DC gain P7 f_L despite the limits.
        assert!((x[2] - 0.5).abs() < 1e-3, "{}", x[2]);
    }
}
