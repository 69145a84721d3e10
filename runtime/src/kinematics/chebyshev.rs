//! Polynomials on `ξ ∈ [0, 1]` in the shifted Chebyshev basis `T_k(2ξ − 1)`.
//!
//! Floating-point code in ritz keeps `ξ`-polynomials in this basis: products and
//! integrals stay cheap, and evaluation is stable (`|T_k| ≤ 1` on `[0, 1]`), where the
//! power form of, say, `P_11(2ξ − 1)` would lose about eight digits.
//!
//! A polynomial is a slice `c` of coefficients, `p(ξ) = Σ_k c[k] T_k(2ξ − 1)`.

/// Evaluates `Σ_k c[k] T_k(2ξ − 1)` by Clenshaw's recurrence.
pub fn evaluate(c: &[f64], xi: f64) -> f64 {
    let x = 2.0 * xi - 1.0;
    let mut b1 = 0.0;
    let mut b2 = 0.0;
    for &ck in c.iter().skip(1).rev() {
        let b0 = ck + 2.0 * x * b1 - b2;
        b2 = b1;
        b1 = b0;
    }
    match c.first() {
        Some(&c0) => c0 + x * b1 - b2,
        None => 0.0,
    }
}

/// Value at the tip, `ξ = 1`, where every `T_k` is 1.
pub fn evaluate_at_tip(c: &[f64]) -> f64 {
    c.iter().sum()
}

/// Values `T_k(2ξ − 1)` for `k = 0..out.len()`, by the three-term recurrence
/// `T_{k+1} = 2x T_k − T_{k−1}` (stable on `[−1, 1]`).
pub fn basis_values(xi: f64, out: &mut [f64]) {
    let x = 2.0 * xi - 1.0;
    for k in 0..out.len() {
        let value = match k {
            0 => 1.0,
            1 => x,
            _ => 2.0 * x * out[k - 1] - out[k - 2],
        };
        out[k] = value;
    }
}

/// Accumulates the product `a · b` into `out` (`out += a b`), using
/// `T_i T_j = (T_{i+j} + T_{|i−j|}) / 2`. `out` needs `a.len() + b.len() − 1` entries.
pub fn add_product(a: &[f64], b: &[f64], out: &mut [f64]) {
    for (i, &ai) in a.iter().enumerate() {
        if ai == 0.0 {
            continue;
        }
        for (j, &bj) in b.iter().enumerate() {
            let half = 0.5 * ai * bj;
            out[i + j] += half;
            out[i.abs_diff(j)] += half;
        }
    }
}

/// Writes the integral `∫_0^ξ p(s) ds` of `c` into `out` (`c.len() + 1` entries).
///
/// With `x = 2ξ − 1`, `dξ = dx/2`: `b_1 = c_0/2 − c_2/4`, `b_k = (c_{k−1} − c_{k+1})/(4k)`
/// for `k ≥ 2`, and `b_0` chosen so that the integral vanishes at `ξ = 0`
/// (`T_k(−1) = (−1)^k`).
pub fn integrate(c: &[f64], out: &mut [f64]) {
    let n = c.len();
    assert!(
        out.len() > n,
        "integral of degree {} needs {} coefficients",
        n,
        n + 1
    );
    let coef = |k: usize| if k < n { c[k] } else { 0.0 };
    let mut at_root = 0.0;
    for (k, slot) in out.iter_mut().enumerate().take(n + 1).skip(1) {
        let b = if k == 1 {
            0.5 * coef(0) - 0.25 * coef(2)
        } else {
            (coef(k - 1) - coef(k + 1)) / (4.0 * k as f64)
        };
        *slot = b;
        at_root += if k % 2 == 0 { b } else { -b };
    }
    out[0] = -at_root;
    for o in out.iter_mut().skip(n + 1) {
        *o = 0.0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn power_value(xi: f64) -> f64 {
        // p(ξ) = 3 − 2ξ + 5ξ², whose shifted-Chebyshev form follows from
        // ξ = (T0 + T1)/2 and ξ² = (3 T0 + 4 T1 + T2)/8.
        3.0 - 2.0 * xi + 5.0 * xi * xi
    }
    const P: [f64; 3] = [3.0 - 1.0 + 15.0 / 8.0, -1.0 + 20.0 / 8.0, 5.0 / 8.0];

    #[test]
    fn evaluation_matches_power_form() {
        for i in 0..=10 {
            let xi = i as f64 / 10.0;
            assert!((evaluate(&P, xi) - power_value(xi)).abs() < 1e-14);
            let mut t = [0.0; 3];
            basis_values(xi, &mut t);
            let dot: f64 = t.iter().zip(P).map(|(t, c)| t * c).sum();
            assert!((dot - power_value(xi)).abs() < 1e-14);
        }
        assert!((evaluate_at_tip(&P) - power_value(1.0)).abs() < 1e-14);
    }

    #[test]
    fn product_and_integral_match_power_form() {
        let mut square = [0.0; 5];
        add_product(&P, &P, &mut square);
        let mut integral = [0.0; 4];
        integrate(&P, &mut integral);
        for i in 0..=10 {
            let xi = i as f64 / 10.0;
            let p = power_value(xi);
            assert!((evaluate(&square, xi) - p * p).abs() < 1e-13);
            let exact = 3.0 * xi - xi * xi + 5.0 * xi.powi(3) / 3.0;
            assert!((evaluate(&integral, xi) - exact).abs() < 1e-14);
        }
    }
}
