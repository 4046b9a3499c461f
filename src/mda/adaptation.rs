//! Parameter adaptation of the new adaptive MDA (eqs. 6.8, 6.25, 6.37, 6.42) and of the
//! original analytical one (Section 3.4).
//!
//! The numerical gradient, per tick:
//! 1. the nominal states have been advanced t → t + Δt with the current parameters;
//! 2. for each adaptive P_i, the filter it belongs to is advanced again from the same states at t
//!    with P_i + ΔP_i, all else nominal: the "perturbed" motion variables (eqs. 6.13, 6.14, 6.17,
//!    6.30, 6.31, 6.34, 6.39, 6.44);
//! 3. J_i is evaluated on the nominal and on the perturbed variables at t + Δt, each through the
//!    same function, with the aircraft input held and a_I, β_C' recomputed at the angles of
//!    that variant; dJ_i/dP_i ≈ (J_i(P_i + ΔP_i) - J_i(P_i)) / ΔP_i (eq. 6.8).
//!
//! The perturbed inertial accelerations and Euler rates mix the perturbations of the same index
//! across channels, literally as eqs. 6.15, 6.16, 6.32, 6.33 and 6.45 write them: P_x4 with P_y4
//! and P_ψ1, P_x5 with P_y5 and P_ψ2, P_x7 with P_y7, P_x8 with P_y8 (yaw nominal). Those
//! perturbations are therefore computed together, whenever any one of them adapts.
//!
//! Integrating P' = -G dJ/dP. The steepest-descent law is a continuous ODE (Section 3.4.1).
//! Integrated by an explicit Euler step at 180 Hz it is only stable while G Δt d²J/dP² < 2, and
//! the thesis's own surge step (Table A.5, W0 = 0.10) has G Δt d²J/dP² = 2.2: the explicit step
//! diverges where the thesis's (continuous, Simulink) law converges. We therefore take a linearly
//! implicit Euler step, ΔP = -G Δt g / (1 + G Δt h), with g the thesis's difference quotient and
//! h ≥ 0 the curvature from one more perturbation (P + 2ΔP). It equals the explicit step whenever
//! G Δt h ≪ 1, and is stable for any step size on a convex cost (it is the proximal step of the
//! gradient flow).

use nalgebra::Vector3;

use super::coupled::{CoupledChannel, CoupledInput, CoupledMotion, CoupledState, P1, P2, P4, P5, P7, P8};
use super::washout::{ChannelInputs, Washout, WashoutState};
use crate::constants::F_THRES_MPS2;
use crate::frames::EulerAngles;

/// One linearly implicit Euler step of P' = -G dJ/dP (eqs. 6.8, 6.25, 6.37, 6.42), from the
/// costs at P, P + ΔP and P + 2ΔP.
///
/// A gain or break frequency below zero has no meaning (and a negative break makes a filter
/// unstable), so the parameter is kept at or above zero.
#[inline]
pub fn descend(p: f64, step: f64, delta: f64, dt: f64, j: [f64; 3]) -> f64 {
    let gradient = (j[1] - j[0]) / delta;
    let curvature = ((j[2] - 2.0 * j[1] + j[0]) / (delta * delta)).max(0.0);
    implicit_step(p, step, gradient, curvature, dt)
}

/// ΔP = -G Δt g / (1 + G Δt h), floored at zero.
#[inline]
pub fn implicit_step(p: f64, step: f64, gradient: f64, curvature: f64, dt: f64) -> f64 {
    let next = p - step * dt * gradient / (1.0 + step * dt * curvature);
    if next.is_finite() {
        next.max(0.0)
    } else {
        p
    }
}

const MULTIPLES: [f64; 2] = [1.0, 2.0];

/// Adapt one parameter of a coupled channel whose perturbation does not leave the channel.
#[allow(clippy::too_many_arguments)]
fn own_channel(
    c: &CoupledChannel,
    param: usize,
    x_t: &CoupledState,
    next: &CoupledState,
    held: &CoupledInput,
    at_next: &CoupledInput,
    nominal: &CoupledMotion,
    f1: f64,
    dt: f64,
) -> f64 {
    let mut j = [c.cost(param, nominal, f1, nominal.s_acc, c.p[param]), 0.0, 0.0];
    for (k, m) in MULTIPLES.into_iter().enumerate() {
        let x_p = c.perturbed_step(param, m, x_t, next, held, dt);
        let p_p = c.perturbed(param, m);
        j[k + 1] = c.cost(param, &c.motion(&x_p, at_next, &p_p), f1, nominal.s_acc, p_p[param]);
    }
    descend(c.p[param], c.step_size[param], c.delta[param], dt, j)
}

/// The new numerical adaptation of Chapter 6.
pub fn numerical(w: &mut Washout, now: &WashoutState, next: &WashoutState, held: &ChannelInputs, f1: &Vector3<f64>, w1: &Vector3<f64>) {
    let dt = w.dt;
    let at_next = ChannelInputs::at_angles(next.angles(), f1, w1);
    let m_surge = w.surge.motion(&next.surge, &at_next.surge, &w.surge.p);
    let m_sway = w.sway.motion(&next.sway, &at_next.sway, &w.sway.p);
    let m_heave = w.heave.motion(&next.heave, at_next.heave, &w.heave.p);
    let m_yaw = w.yaw.motion(&next.yaw, at_next.yaw, &w.yaw.p);

    let mut p_surge = w.surge.p;
    let mut p_sway = w.sway.p;
    let mut p_heave = w.heave.p;
    let mut p_yaw = w.yaw.p;

    // Translational high-pass parameters: their perturbation stays in the channel (6.17a-b,
    // 6.34a-b, 6.39).
    for param in [P1, P2] {
        if w.surge.step_size[param] != 0.0 {
            p_surge[param] = own_channel(
                &w.surge,
                param,
                &now.surge,
                &next.surge,
                &held.surge,
                &at_next.surge,
                &m_surge,
                f1.x,
                dt,
            );
        }
        if w.sway.step_size[param] != 0.0 {
            p_sway[param] = own_channel(&w.sway, param, &now.sway, &next.sway, &held.sway, &at_next.sway, &m_sway, f1.y, dt);
        }
    }
    for i in 0..2 {
        let h = &w.heave;
        if h.step_size[i] != 0.0 {
            let mut j = [h.cost(i, &m_heave, h.p[i]), 0.0, 0.0];
            for (k, m) in MULTIPLES.into_iter().enumerate() {
                let p_p = h.perturbed(i, m);
                let x_p = h.step(&now.heave, held.heave, &p_p, dt);
                j[k + 1] = h.cost(i, &h.motion(&x_p, at_next.heave, &p_p), p_p[i]);
            }
            p_heave[i] = descend(h.p[i], h.step_size[i], h.delta[i], dt, j);
        }
    }

    // Rotational and tilt parameters: perturbed angles of the same index are mixed across
    // channels (eqs. 6.15, 6.16, 6.32, 6.33, 6.45).
    for (param, yaw_param) in [(P4, Some(0)), (P5, Some(1)), (P7, None), (P8, None)] {
        let surge_adapts = w.surge.step_size[param] != 0.0;
        let sway_adapts = w.sway.step_size[param] != 0.0;
        let yaw_adapts = yaw_param.is_some_and(|k| w.yaw.step_size[k] != 0.0);
        if !surge_adapts && !sway_adapts && !yaw_adapts {
            continue;
        }
        let mut j_surge = [w.surge.cost(param, &m_surge, f1.x, m_surge.s_acc, w.surge.p[param]), 0.0, 0.0];
        let mut j_sway = [w.sway.cost(param, &m_sway, f1.y, m_sway.s_acc, w.sway.p[param]), 0.0, 0.0];
        let mut j_yaw = [yaw_param.map_or(0.0, |k| w.yaw.cost(k, &m_yaw, w.yaw.p[k])), 0.0, 0.0];
        for (k, m) in MULTIPLES.into_iter().enumerate() {
            let x_surge = w.surge.perturbed_step(param, m, &now.surge, &next.surge, &held.surge, dt);
            let x_sway = w.sway.perturbed_step(param, m, &now.sway, &next.sway, &held.sway, dt);
            let (x_yaw, pp_yaw) = match yaw_param {
                Some(i) => {
                    let pp = w.yaw.perturbed(i, m);
                    (w.yaw.step(&now.yaw, held.yaw, &pp, dt), pp)
                }
                None => (next.yaw, w.yaw.p),
            };
            let beta = EulerAngles::new(x_sway.angle(), x_surge.angle(), x_yaw[1]);
            let inputs = ChannelInputs::at_angles(beta, f1, w1);
            if surge_adapts {
                let pp = w.surge.perturbed(param, m);
                let m_p = w.surge.motion(&x_surge, &inputs.surge, &pp);
                j_surge[k + 1] = w.surge.cost(param, &m_p, f1.x, m_surge.s_acc, pp[param]);
            }
            if sway_adapts {
                let pp = w.sway.perturbed(param, m);
                let m_p = w.sway.motion(&x_sway, &inputs.sway, &pp);
                j_sway[k + 1] = w.sway.cost(param, &m_p, f1.y, m_sway.s_acc, pp[param]);
            }
            if let (Some(i), true) = (yaw_param, yaw_adapts) {
                let m_p = w.yaw.motion(&x_yaw, inputs.yaw, &pp_yaw);
                j_yaw[k + 1] = w.yaw.cost(i, &m_p, pp_yaw[i]);
            }
        }
        if surge_adapts {
            let c = &w.surge;
            p_surge[param] = descend(c.p[param], c.step_size[param], c.delta[param], dt, j_surge);
        }
        if sway_adapts {
            let c = &w.sway;
            p_sway[param] = descend(c.p[param], c.step_size[param], c.delta[param], dt, j_sway);
        }
        if let (Some(i), true) = (yaw_param, yaw_adapts) {
            let y = &w.yaw;
            p_yaw[i] = descend(y.p[i], y.step_size[i], y.delta[i], dt, j_yaw);
        }
    }

    w.surge.p = p_surge;
    w.sway.p = p_sway;
    w.heave.p = p_heave;
    w.yaw.p = p_yaw;
}

/// The analytical gradient of one translational gain and its curvature (Section 3.4.2).
struct Sensitivity {
    gradient: f64,
    curvature: f64,
}

/// dJ/dP1 for J = 0.5 [W0 ((a - S'')/f_thres)² + Wv (S'/v_max)² + Wd (S/d_max)² + Wp (P1 - P10)²]
/// with the sensitivities σ = ∂S/∂P1 of assumption 3.19.
#[allow(clippy::too_many_arguments)]
fn sensitivity_gradient(
    weights: [f64; 4],
    a: f64,
    s_acc: f64,
    x: &[f64; 3],
    sigma: &[f64; 3],
    sigma_acc: f64,
    v_max: f64,
    d_max: f64,
    deviation: f64,
) -> Sensitivity {
    let [w0, wv, wd, wp] = weights;
    let f2 = F_THRES_MPS2 * F_THRES_MPS2;
    Sensitivity {
        gradient: -w0 * (a - s_acc) / f2 * sigma_acc
            + wv * x[2] * sigma[2] / (v_max * v_max)
            + wd * x[1] * sigma[1] / (d_max * d_max)
            + wp * deviation,
        curvature: w0 * sigma_acc * sigma_acc / f2
            + wv * sigma[2] * sigma[2] / (v_max * v_max)
            + wd * sigma[1] * sigma[1] / (d_max * d_max)
            + wp,
    }
}

/// The original analytical adaptation of the translational gains (Section 3.4.2).
///
/// Under assumption 3.19 the sensitivity ∂S/∂P1 obeys the same filter with unit gain driven by
/// a, so ∂S''/∂P1 = a - ∂(feedback)/∂P1 (eq. 3.18) is that filter's output. For a sustained input
/// it tends to zero, and with it the adaptation rate (eq. 3.17): Figure 6.2.
pub fn analytical(w: &mut Washout, next: &WashoutState, held: &ChannelInputs, f1: &Vector3<f64>, w1: &Vector3<f64>) {
    let dt = w.dt;
    let at_next = ChannelInputs::at_angles(next.angles(), f1, w1);
    let channels: [(&mut CoupledChannel, &[f64; 3], f64, f64); 2] = [
        (&mut w.surge, &next.surge.hp, held.surge.accel, at_next.surge.accel),
        (&mut w.sway, &next.sway.hp, held.sway.accel, at_next.sway.accel),
    ];
    for (k, (c, x, a_held, a_next)) in channels.into_iter().enumerate() {
        if c.step_size[P1] == 0.0 {
            continue;
        }
        let sigma = c.hp.step(&w.sensitivity[k], a_held, 1.0, c.p[P2], dt);
        w.sensitivity[k] = sigma;
        let s_acc = c.hp.accel(x, a_next, c.p[P1], c.p[P2]);
        let sigma_acc = c.hp.accel(&sigma, a_next, 1.0, c.p[P2]);
        let wt = &c.weights;
        let s = sensitivity_gradient(
            [wt[0], wt[2], wt[3], wt[6]],
            a_next,
            s_acc,
            x,
            &sigma,
            sigma_acc,
            c.limits.v_max,
            c.limits.d_max,
            c.p[P1] - c.baseline[P1],
        );
        c.p[P1] = implicit_step(c.p[P1], c.step_size[P1], s.gradient, s.curvature, dt);
    }
    let h = &mut w.heave;
    if h.step_size[0] != 0.0 {
        let sigma = h.hp.step(&w.sensitivity[2], held.heave, 1.0, h.p[1], dt);
        w.sensitivity[2] = sigma;
        let x = &next.heave;
        let s_acc = h.hp.accel(x, at_next.heave, h.p[0], h.p[1]);
        let sigma_acc = h.hp.accel(&sigma, at_next.heave, 1.0, h.p[1]);
        let wt = &h.weights;
        let s = sensitivity_gradient(
            [wt[0], wt[1], wt[2], wt[3]],
            at_next.heave,
            s_acc,
            x,
            &sigma,
            sigma_acc,
            h.v_max,
            h.d_max,
            h.p[0] - h.baseline[0],
        );
        h.p[0] = implicit_step(h.p[0], h.step_size[0], s.gradient, s.curvature, dt);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn implicit_step_matches_explicit_for_small_steps() {
        // G Δt h = 1e-6: the same as P - G Δt g to 1e-6 relative.
        let p = implicit_step(1.0, 1e-3, 2.0, 1.0, 1e-3);
        assert!((p - (1.0 - 1e-3 * 1e-3 * 2.0)).abs() < 1e-11);
    }

    #[test]
    fn implicit_step_is_stable_on_a_stiff_quadratic() {
        // J = 0.5 h (P - 3)^2 with G Δt h = 50: explicit Euler would overshoot by 49x.
        let (h, g_step, dt) = (5000.0, 10.0, 0.001);
        let mut p = 0.0f64;
        for _ in 0..200 {
            let j = |q: f64| 0.5 * h * (q - 3.0) * (q - 3.0);
            let d = 0.01;
            p = descend(p, g_step, d, dt, [j(p), j(p + d), j(p + 2.0 * d)]);
            assert!(p <= 3.0 + 1e-9, "{p}");
        }
        assert!((p - 3.0).abs() < 0.02, "{p}");
    }
}
