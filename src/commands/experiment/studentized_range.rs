//! The studentized range for infinite degrees of freedom: the range of `t` independent standard
//! normal variables (the W_{t_c, alpha} of eq. 7.10), for any number of conditions `t >= 2`
//! (computed, not a table: a plan may compare two to five conditions).
//!
//! P(W <= q) = t * integral over z of phi(z) * (Phi(z) - Phi(z - q))^(t - 1) dz, integrated by
//! composite Simpson's rule over |z| <= 9 (phi is below 1e-17 outside), and the quantile found
//! by bisection on that distribution function.

use statrs::function::erf::erfc;

fn phi(z: f64) -> f64 {
    (-0.5 * z * z).exp() / (2.0 * std::f64::consts::PI).sqrt()
}

fn big_phi(z: f64) -> f64 {
    0.5 * erfc(-z / std::f64::consts::SQRT_2)
}

/// P(W <= q) for the range W of `t` standard normals (`t >= 2`).
pub fn cdf(q: f64, t: usize) -> f64 {
    assert!(t >= 2, "the range needs at least two means");
    if q <= 0.0 {
        return 0.0;
    }
    const HALF_WIDTH: f64 = 9.0;
    const STEPS: usize = 3600; // even
    let h = 2.0 * HALF_WIDTH / STEPS as f64;
    let f = |z: f64| phi(z) * (big_phi(z) - big_phi(z - q)).max(0.0).powi(t as i32 - 1);
    let mut sum = f(-HALF_WIDTH) + f(HALF_WIDTH);
    for k in 1..STEPS {
        let z = -HALF_WIDTH + k as f64 * h;
        sum += if k % 2 == 1 { 4.0 } else { 2.0 } * f(z);
    }
    (t as f64 * sum * h / 3.0).clamp(0.0, 1.0)
}

/// P(W >= q).
pub fn sf(q: f64, t: usize) -> f64 {
    1.0 - cdf(q, t)
}

/// The upper `alpha` point W_{t, alpha}: P(W >= W_{t, alpha}) = alpha.
pub fn upper_quantile(alpha: f64, t: usize) -> f64 {
    assert!(alpha > 0.0 && alpha < 1.0, "alpha must be in (0, 1)");
    let target = 1.0 - alpha;
    let (mut lo, mut hi) = (0.0_f64, 1.0_f64);
    while cdf(hi, t) < target {
        hi *= 2.0;
    }
    for _ in 0..64 {
        let mid = 0.5 * (lo + hi);
        if cdf(mid, t) < target {
            lo = mid;
        } else {
            hi = mid;
        }
        if hi - lo < 1e-12 {
            break;
        }
    }
    0.5 * (lo + hi)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_the_thesis_and_the_tables() {
        // The thesis (via design/mda.md): t_c = 4, 3.633 at 5 %, 3.240 at 10 %.
        assert!((upper_quantile(0.05, 4) - 3.633).abs() < 5e-4);
        assert!((upper_quantile(0.10, 4) - 3.240).abs() < 5e-4);
        // Two means: the range is sqrt(2) |Z|, so W_{2, 0.05} = 1.95996 sqrt(2).
        assert!((upper_quantile(0.05, 2) - 1.959_964 * std::f64::consts::SQRT_2).abs() < 1e-5);
        // Published tables for infinite df: 3.314 (t = 3, 5 %), 4.474 (t = 10, 5 %),
        // 4.403 (t = 4, 1 %).
        assert!((upper_quantile(0.05, 3) - 3.314).abs() < 1e-3);
        assert!((upper_quantile(0.05, 10) - 4.474).abs() < 1e-3);
        assert!((upper_quantile(0.01, 4) - 4.403).abs() < 1e-3);
        // The t_c of plans with three or five conditions (the MPC beside C and N, or beside all
        // four): 2.902 and 3.478 at 10 %, 3.858 at 5 % (published tables, infinite df).
        assert!((upper_quantile(0.10, 3) - 2.902).abs() < 1e-3);
        assert!((upper_quantile(0.05, 5) - 3.858).abs() < 1e-3);
        assert!((upper_quantile(0.10, 5) - 3.478).abs() < 1e-3);
    }

    #[test]
    fn is_a_distribution() {
        assert_eq!(cdf(0.0, 4), 0.0);
        assert!(cdf(12.0, 4) > 1.0 - 1e-9);
        let mut last = 0.0;
        for k in 1..100 {
            let c = cdf(k as f64 * 0.08, 5);
            assert!(c >= last);
            last = c;
        }
    }
}
