//! The scalar coefficients of the closed-form SE(3) exponential, for generated Magnus
//! code (`ritz-codegen`'s `magnus` strategy), each a function of `s = θ² = |ω|²`:
//!
//! `exp [[ω̃, v], [0, 0]] = [[I + a ω̃ + b ω̃², (I + b ω̃ + c ω̃²) v], [0, 1]]` with
//! `a = sin θ/θ`, `b = (1 − cos θ)/θ²`, `c = (θ − sin θ)/θ³` (Rodrigues' formula and the
//! `V` matrix; Murray, Li & Sastry 1994, §2.3), and their derivatives with respect to `s`
//! (for Jacobians by forward differentiation). Below `s = 1` each is its Taylor series
//! (no cancellation, exact at `s = 0`: `a(0) = 1`, `b(0) = 1/2`, `c(0) = 1/6`); above,
//! the closed form. Both are accurate to a few units in the last place.

/// Terms of the series: the first neglected one is below `1e-18` relative for `s < 1`.
const TERMS: usize = 11;

/// Below this `s = θ²` the series is used.
const SERIES_BELOW: f64 = 1.0;

/// `Σ_{k<TERMS} (−s)^k f!/(2k + f)!`, nested (Horner), for `f = 1, 2, 3`.
#[inline]
fn series(s: f64, f: u32) -> f64 {
    let mut sum = 1.0;
    for k in (1..TERMS).rev() {
        let m = (2 * k) as f64 + f as f64;
        sum = 1.0 - s * sum / ((m - 1.0) * m);
    }
    sum
}

/// `d/ds Σ_k (−s)^k f!/(2k + f)! = Σ_{k≥1} k (−s)^(k−1) (−1) f!/(2k + f)!`, divided by its
/// first term `−f!/(f + 2)!`: `Σ_{k≥1} k (−s)^(k−1) (f + 2)!/(2k + f)!`, nested.
#[inline]
fn series_derivative(s: f64, f: u32) -> f64 {
    // Term ratio t_{k+1}/t_k = −s (k + 1) / (k (2k + f + 1)(2k + f + 2)).
    let mut sum = 1.0;
    for k in (1..TERMS).rev() {
        let kf = k as f64;
        let m = 2.0 * kf + f as f64;
        sum = 1.0 - s * sum * (kf + 1.0) / (kf * (m + 1.0) * (m + 2.0));
    }
    sum
}

/// `a(s) = sin θ/θ`, `θ = √s`.
#[inline]
pub fn exp_a(s: f64) -> f64 {
    if s < SERIES_BELOW {
        series(s, 1)
    } else {
        let t = s.sqrt();
        t.sin() / t
    }
}

/// `b(s) = (1 − cos θ)/θ²`.
#[inline]
pub fn exp_b(s: f64) -> f64 {
    if s < SERIES_BELOW {
        0.5 * series(s, 2)
    } else {
        (1.0 - s.sqrt().cos()) / s
    }
}

/// `c(s) = (θ − sin θ)/θ³`.
#[inline]
pub fn exp_c(s: f64) -> f64 {
    if s < SERIES_BELOW {
        series(s, 3) / 6.0
    } else {
        let t = s.sqrt();
        (t - t.sin()) / (s * t)
    }
}

/// `a'(s) = (cos θ − a)/(2s)`.
#[inline]
pub fn exp_da(s: f64) -> f64 {
    if s < SERIES_BELOW {
        -series_derivative(s, 1) / 6.0
    } else {
        (s.sqrt().cos() - exp_a(s)) / (2.0 * s)
    }
}

/// `b'(s) = (a/2 − b)/s`.
#[inline]
pub fn exp_db(s: f64) -> f64 {
    if s < SERIES_BELOW {
        -series_derivative(s, 2) / 24.0
    } else {
        (0.5 * exp_a(s) - exp_b(s)) / s
    }
}

/// `c'(s) = (b − 3c)/(2s)`.
#[inline]
pub fn exp_dc(s: f64) -> f64 {
    if s < SERIES_BELOW {
        -series_derivative(s, 3) / 120.0
    } else {
        (exp_b(s) - 3.0 * exp_c(s)) / (2.0 * s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The closed forms `a, b, c, a', b', c'` (accurate where `s` is not small).
    fn reference(s: f64) -> [f64; 6] {
        let t = s.sqrt();
        let (sn, cs) = t.sin_cos();
        let a = sn / t;
        let b = (1.0 - cs) / s;
        let c = (t - sn) / (s * t);
        [
            a,
            b,
            c,
            (cs - a) / (2.0 * s),
            (a / 2.0 - b) / s,
            (b - 3.0 * c) / (2.0 * s),
        ]
    }

    #[test]
    fn exact_at_zero() {
        assert_eq!(exp_a(0.0), 1.0);
        assert_eq!(exp_b(0.0), 0.5);
        assert!((exp_c(0.0) - 1.0 / 6.0).abs() < 1e-17);
        assert!((exp_da(0.0) + 1.0 / 6.0).abs() < 1e-17);
        assert!((exp_db(0.0) + 1.0 / 24.0).abs() < 1e-18);
        assert!((exp_dc(0.0) + 1.0 / 120.0).abs() < 1e-19);
    }

    #[test]
    fn series_and_closed_form_agree_near_the_switch() {
        // Just above and below s = 1 the two forms must agree to rounding.
        for s in [0.999_999, 1.0, 1.000_001, 0.8, 1.3] {
            let series_side = [
                series(s, 1),
                0.5 * series(s, 2),
                series(s, 3) / 6.0,
                -series_derivative(s, 1) / 6.0,
                -series_derivative(s, 2) / 24.0,
                -series_derivative(s, 3) / 120.0,
            ];
            for (x, y) in series_side.iter().zip(reference(s)) {
                assert!((x - y).abs() < 1e-12 * y.abs(), "s = {s}: {x} vs {y}");
            }
        }
    }

    #[test]
    fn derivatives_match_differences() {
        let fs: [fn(f64) -> f64; 3] = [exp_a, exp_b, exp_c];
        let ds: [fn(f64) -> f64; 3] = [exp_da, exp_db, exp_dc];
        for s in [0.01f64, 0.3, 0.99, 1.01, 4.0, 40.0] {
            for (f, d) in fs.iter().zip(ds) {
                let h = 1e-5 * s.max(1.0);
                let fd = (f(s + h) - f(s - h)) / (2.0 * h);
                assert!((fd - d(s)).abs() < 1e-8, "s = {s}: {fd} vs {}", d(s));
            }
        }
    }
}
