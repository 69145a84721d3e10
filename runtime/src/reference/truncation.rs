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

/// Strain fields the a-priori estimate of a method without a bound (Magnus) samples.
pub const ESTIMATE_FIELDS: usize = 24;

/// Stations the estimate samples (the tip, and inside the beam).
pub const ESTIMATE_STATIONS: [f64; 3] = [1.0, 0.625, 0.3125];

/// Shear-angle entries of the sampled directions, relative to the curvature entries.
pub const ESTIMATE_SHEAR_RATIO: f64 = 0.1;

/// The factor between the worst sampled error and the estimate (the sample's worst is
/// not the supremum over all fields of the amplitude).
pub const ESTIMATE_SAFETY: f64 = 4.0;

/// The a-priori error estimate of a method that has no closed-form bound (the Magnus
/// integrators): `ESTIMATE_SAFETY` times the worst entrywise error of `pose_at(ξ, q)`
/// against the exact reference ([`crate::reference::exact::pose`]) over [`ESTIMATE_FIELDS`] fixed
/// pseudo-random fields of the model's coordinates, each scaled to `∫_0^1 |K| dξ = θ`
/// (shear angles [`ESTIMATE_SHEAR_RATIO`] as large), at the [`ESTIMATE_STATIONS`].
/// Deterministic: the same coordinates, `θ` and method give the same number. Unlike
/// [`series_bound`] it is an estimate, not a bound.
pub fn sampled_estimate(
    coordinates: &[crate::Coordinate],
    theta: f64,
    mut pose_at: impl FnMut(f64, &[f64]) -> crate::Pose,
) -> f64 {
    let mut worst = 0.0f64;
    for q in sample_fields(coordinates, theta) {
        let field = crate::reference::exact::RitzField { coordinates, q: &q };
        for xi in ESTIMATE_STATIONS {
            let reference = crate::reference::exact::pose(&field, xi).pose;
            let pose = pose_at(xi, &q);
            let r = (pose.rotation - reference.rotation).amax();
            let u = (pose.displacement - reference.displacement).amax();
            let e = r.max(u);
            if !e.is_finite() {
                return f64::INFINITY;
            }
            worst = worst.max(e);
        }
    }
    ESTIMATE_SAFETY * worst
}

/// The sampled fields of [`sampled_estimate`]: directions from SplitMix64 (fixed seed),
/// entries uniform in `[−1, 1]`, shear entries times [`ESTIMATE_SHEAR_RATIO`], scaled to
/// `∫|K| = θ` (or, without curvature, to a largest entry `θ`).
pub fn sample_fields(coordinates: &[crate::Coordinate], theta: f64) -> Vec<Vec<f64>> {
    let mut state = 0x0005_eed0_fe57_1a7e_u64;
    let mut uniform = || {
        state = state.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = state;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^= z >> 31;
        2.0 * ((z >> 11) as f64 / (1u64 << 53) as f64) - 1.0
    };
    (0..ESTIMATE_FIELDS)
        .map(|_| {
            let direction: Vec<f64> = coordinates
                .iter()
                .map(|c| {
                    let v = uniform();
                    if c.field.is_curvature() {
                        v
                    } else {
                        ESTIMATE_SHEAR_RATIO * v
                    }
                })
                .collect();
            let field = crate::reference::exact::RitzField {
                coordinates,
                q: &direction,
            };
            let size = match total_curvature(&field) {
                t if t > 0.0 => t,
                _ => direction.iter().fold(0.0f64, |m, v| m.max(v.abs())),
            };
            let scale = if size > 0.0 { theta / size } else { 0.0 };
            direction.iter().map(|v| v * scale).collect()
        })
        .collect()
}

/// `∫_0^1 |K(ξ)| dξ` of a field: 3-point Gauss–Legendre on 64 panels.
pub fn total_curvature(field: &impl crate::reference::exact::StrainField) -> f64 {
    const PANELS: usize = 64;
    const OFFSET: f64 = 0.387_298_334_620_741_7; // √(3/5) / 2
    let nodes = [0.5 - OFFSET, 0.5, 0.5 + OFFSET];
    let weights = [5.0 / 18.0, 8.0 / 18.0, 5.0 / 18.0];
    let h = 1.0 / PANELS as f64;
    let mut total = 0.0;
    for p in 0..PANELS {
        for (c, w) in nodes.iter().zip(weights) {
            total += w * h * field.strain((p as f64 + c) * h).curvature.norm();
        }
    }
    total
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

    /// The sampled fields have the stated total curvature; the estimate of the exact
    /// reference itself is 0, that of the undeformed pose is the safety factor times the
    /// largest deviation (for constant curvature θ about e3 at the tip: |1 − cos θ| vs
    /// |sin θ| and the displacement `(sin θ/θ − 1, (1 − cos θ)/θ)`).
    #[test]
    fn sampled_estimate_measures_against_the_exact_reference() {
        use std::borrow::Cow;
        let coordinates = [crate::Coordinate {
            field: crate::Field::K3,
            mode: 0,
            power: Cow::Owned(vec![1.0]),
            power_exact: Cow::Borrowed(&["1"]),
            chebyshev: Cow::Owned(vec![1.0]),
        }];
        let theta = 0.5;
        for q in sample_fields(&coordinates, theta) {
            assert!((q[0].abs() - theta).abs() < 1e-14, "{q:?}");
        }
        let exact = |xi: f64, q: &[f64]| {
            let field = crate::reference::exact::RitzField {
                coordinates: &coordinates,
                q,
            };
            crate::reference::exact::pose(&field, xi).pose
        };
        assert_eq!(sampled_estimate(&coordinates, theta, exact), 0.0);
        let undeformed = sampled_estimate(&coordinates, theta, |_, _| crate::Pose::identity());
        let expected = ESTIMATE_SAFETY * theta.sin().max(1.0 - theta.sin() / theta);
        assert!(
            (undeformed - expected).abs() < 1e-12 * expected,
            "{undeformed} vs {expected}"
        );
    }
}
