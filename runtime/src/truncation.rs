//! The truncation bound of the series (THEORY.md, "The series") and the order it implies.
//!
//! With `θ = ∫_0^1 |K| dξ` (total curvature, rad), the order-`m` truncation of
//! `R_ek = Σ_j R_ekj` errs by at most `Σ_{j>m} θ^j / j!` (each term is bounded by
//! `θ^j / j!`), the tail of `e^θ`. `order = "auto"` in a scene and
//! `ritz_codegen::Model::order_for` choose the smallest order whose bound meets a
//! tolerance; simulations check the actual next term along the run
//! (`FlexibleLink::truncation_estimate`).

/// Highest order the bound is evaluated for (the generator's limit).
pub const MAX_ORDER: usize = 64;

/// `Σ_{j>m} θ^j / j!` for `θ ≥ 0`: the tail of the exponential series after the term of
/// degree `m`, summed until the terms no longer change it (they decrease geometrically
/// once `j > θ`). `∞` when it overflows.
pub fn series_bound(theta: f64, order: usize) -> f64 {
    assert!(theta >= 0.0, "θ = ∫|K| must be ≥ 0, got {theta}");
    // θ^(m+1)/(m+1)! as a running product (no overflow of θ^j or j! separately).
    let mut term = 1.0;
    for j in 1..=order + 1 {
        term *= theta / j as f64;
    }
    let mut sum = 0.0;
    let mut j = order + 1;
    loop {
        sum += term;
        j += 1;
        term *= theta / j as f64;
        if !sum.is_finite() || term <= sum * f64::EPSILON * 0.25 {
            return sum;
        }
    }
}

/// The smallest order `m` in `1..=64` with `series_bound(θ, m) ≤ tolerance`.
///
/// # Errors
/// A message (naming the bound at order 64) when no order up to 64 meets the tolerance.
pub fn order_for(tolerance: f64, theta: f64) -> Result<usize, String> {
    for order in 1..=MAX_ORDER {
        if series_bound(theta, order) <= tolerance {
            return Ok(order);
        }
    }
    Err(format!(
        "no order up to {MAX_ORDER} meets the tolerance {tolerance:e} at ∫|K| = {theta} rad (the \
         bound at order {MAX_ORDER} is {:.3e})",
        series_bound(theta, MAX_ORDER)
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Against the closed form `e^θ − Σ_{j≤m} θ^j/j!` where it is well conditioned.
    #[test]
    fn bound_is_the_tail_of_the_exponential() {
        for &theta in &[0.1, 0.5, 1.0, 2.0, 5.0] {
            for order in 1..=8 {
                let mut partial = 0.0;
                let mut term = 1.0;
                for j in 0..=order {
                    if j > 0 {
                        term *= theta / j as f64;
                    }
                    partial += term;
                }
                let closed = f64::exp(theta) - partial;
                let bound = series_bound(theta, order);
                assert!(
                    (bound - closed).abs() <= 1e-13 * f64::exp(theta),
                    "θ = {theta}, m = {order}: {bound} vs {closed}"
                );
            }
        }
        // Leading term for small θ: θ^(m+1)/(m+1)!.
        let bound = series_bound(1e-3, 3);
        assert!((bound / (1e-12 / 24.0) - 1.0).abs() < 1e-3);
        assert_eq!(series_bound(0.0, 4), 0.0);
    }

    #[test]
    fn order_for_is_the_smallest_meeting_the_tolerance() {
        for &(tolerance, theta) in &[(1e-3, 0.5), (1e-6, 1.0), (1e-9, 2.0), (1e-12, 6.3)] {
            let m = order_for(tolerance, theta).unwrap();
            assert!(series_bound(theta, m) <= tolerance);
            assert!(m == 1 || series_bound(theta, m - 1) > tolerance);
        }
        // θ = 1: the tail after m = 8 is e − Σ_{j≤8} 1/j! = 3.06e-6, after m = 9 3.03e-7.
        assert_eq!(order_for(1e-6, 1.0), Ok(9));
        assert!(order_for(1e-12, 80.0).is_err());
    }
}
