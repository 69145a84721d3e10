//! Hard cases that must stay numerically stable (issue 4): the roll-up to 2π and 4π, tiny
//! strains, rotations of several turns, and the orthogonality and determinant defects of
//! `R_ek` order by order. Each test measures an error and asserts it against a bound
//! from theory (THEORY.md, or the standard rounding analysis stated next to the bound),
//! and prints the measured margin (`error / bound`); run with `--nocapture`.
//!
//! References:
//! - the *exact truncated sum* `S_m`: the recursion of THEORY.md on exact ξ-polynomials
//!   with the `f64` input taken as an exact rational (`ritz_tests::exact_terms`), so
//!   `|computed − S_m|` is the rounding error alone;
//! - the *closed circle*: constant curvature `λ` bends the beam into a circular arc,
//!   `R = rot_z(λ)`, `u = (sin λ/λ − 1, (1 − cos λ)/λ, 0)` at the tip;
//! - the *exact kinematics* `ritz::reference::exact` (Magnus on SE(3), about `1e-14`) for
//!   other fields.
//!
//! Rounding bounds are `n ε Σ_j |t_j|` with `ε = f64::EPSILON = 2^−52` (twice the unit
//! roundoff) and `Σ_j |t_j| = Σ_{j=0..m} (max |R_j| + max |u_j|)`; `n` is stated with each
//! strategy below.

use std::f64::consts::PI;

use ritz::nalgebra::{Matrix3, Vector3};
use ritz::reference::generic::GenericEvaluator;
use ritz::reference::truncation::series_bound;
use ritz::{ModelInfo, Path, Pose};
use ritz_codegen::series::{self, CoordinateSpec};
use ritz_tests::{
    EPSILON, exact_pose, exact_terms, pose_difference, random_direction, rng, scaled,
    total_rotation,
};

/// `n` of the rounding bound of the expanded strategy at order `m`: each output is
/// `Σ_α c_α q^α` over at most `m + 1` monomials of degree `≤ m`; a monomial costs
/// `≤ m − 1` multiplications, its coefficient one rounding and one multiplication, and the
/// sum `≤ m` additions: `γ_(2m+1)` of `Σ |c_α q^α|`, so `n = 2m + 2` covers it (with `ε = 2u`
/// the bound is twice the classical one). At a general `ξ` the `m` powers of `ξ` add
/// `m` more multiplications: `n = 3m + 3`.
fn n_expanded(m: usize, tip: bool) -> f64 {
    if tip {
        (2 * m + 2) as f64
    } else {
        (3 * m + 3) as f64
    }
}

/// `n` of the rounding bound of the recursion (generic evaluator, recursive strategy) at
/// order `m`. Each order multiplies by `K` and integrates in shifted-Chebyshev form; the
/// integral `∫ T_k = (T_(k+1)/(k+1) − T_(k−1)/(k−1))/4` and the constant that makes it vanish
/// at `ξ = 0` (an alternating sum of all coefficients) cancel, so order `j` can multiply the
/// relative error of the previous term by up to `O(j)`: after `m` orders, `O(m²)`.
/// `n = m²` (with `ε = 2u`).
fn n_recursion(m: usize) -> f64 {
    (m * m).max(4) as f64
}

/// `Σ_{l=0..k} θ^l/l!`.
fn exp_partial(theta: f64, k: usize) -> f64 {
    let mut term = 1.0;
    let mut sum = 1.0;
    for l in 1..=k {
        term *= theta / l as f64;
        sum += term;
    }
    sum
}

/// How much an error `δ(ξ)` made at order `i` can grow through the remaining `k = m − i`
/// orders of the recursion. It is carried by the truncated Picard series of
/// `E = δ + ∫_0^ξ E K̃`: at most `Σ_{l≤k} θ^l/l!` times `‖δ‖` (majorant), and at most
/// `(1 + θ) ‖δ‖` for the untruncated solution (variation of constants with an orthogonal
/// propagator) plus the truncation tail `Σ_{l>k} θ^l/l! ‖δ‖`, with a factor 3 for
/// entrywise norms of 3 × 3 products. `≈ 1` for `k = 0`; `≈ 3 (1 + θ)` when `k ≫ θ`;
/// huge when `k < θ`: where the series is not converged, its rounding errors are not
/// damped either.
fn propagation_weight(theta: f64, k: usize) -> f64 {
    exp_partial(theta, k).min(3.0 * (1.0 + theta + series_bound(theta, k)))
}

/// The recursion's rounding bound: `n ε Σ_{i=0..m} |t_i| w(θ, m − i)` with `n = m²`
/// ([`n_recursion`]) and `w` the [`propagation_weight`]; `terms[i] = |t_i|`.
fn recursion_bound(terms: &[f64], theta: f64) -> f64 {
    let m = terms.len() - 1;
    n_recursion(m)
        * EPSILON
        * terms
            .iter()
            .enumerate()
            .map(|(i, t)| t * propagation_weight(theta, m - i))
            .sum::<f64>()
}

/// `|t_0| = 1, |t_j| = max |R_j| + max |u_j|` from a generic evaluator after a pose call.
fn runtime_terms(g: &GenericEvaluator) -> Vec<f64> {
    std::iter::once(1.0)
        .chain(g.terms().iter().map(|(r, u)| r.abs().max() + u.abs().max()))
        .collect()
}

/// The roll-up closed form at the tip: constant curvature `λ` about `e3`.
fn circle(lambda: f64) -> Pose {
    let (s, c) = lambda.sin_cos();
    Pose {
        rotation: Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0),
        displacement: Vector3::new(s / lambda - 1.0, (1.0 - c) / lambda, 0.0),
    }
}

/// The closed form at `ξ`: the arc of curvature `λ` over length `ξ`.
fn circle_at(lambda: f64, xi: f64) -> Pose {
    let (s, c) = (lambda * xi).sin_cos();
    Pose {
        rotation: Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0),
        displacement: Vector3::new(s / lambda - xi, (1.0 - c) / lambda, 0.0),
    }
}

/// A few ulps of the libm `sin`/`cos` behind the closed form, and of its arithmetic.
const CLOSED_FORM_SLACK: f64 = 8.0 * EPSILON;

/// The compiled variants of the truncated series (expanded and recursive strategies).
fn series_variants(model: &'static ModelInfo) -> impl Iterator<Item = &'static ritz::Variant> {
    model
        .variants
        .iter()
        .filter(|v| matches!(v.path, ritz::Path::Expanded | ritz::Path::Recursive))
}

fn model(name: &str) -> &'static ModelInfo {
    ritz_catalogue::model(name).expect("catalogue model")
}

fn specs(model: &ModelInfo) -> Vec<CoordinateSpec> {
    series::coordinates(model.fields)
}

/// `‖RᵀR − I‖_F`.
fn frobenius_defect(r: &Matrix3<f64>) -> f64 {
    (r.transpose() * r - Matrix3::identity()).norm()
}

/// `det R − 1`.
fn det_defect(r: &Matrix3<f64>) -> f64 {
    r.determinant() - 1.0
}

/// Bounds on the two defects when `R = R_exact − E` with `‖E‖_F ≤ e`
/// (`R_exact` a rotation): `RᵀR − I = −R_exᵀE − EᵀR_ex + EᵀE`, so `‖·‖_F ≤ 2e + e²`,
/// and `|det R − 1| ≤ (1 + e)³ − 1`; plus the rounding of forming `RᵀR` and `det`
/// (`≤ 8 ε (1 + e)²` entrywise, 9 entries).
fn defect_bounds(e: f64) -> (f64, f64) {
    let forming = 24.0 * EPSILON * (1.0 + e).powi(3);
    (2.0 * e + e * e + forming, (1.0 + e).powi(3) - 1.0 + forming)
}

#[test]
fn rollup_to_2pi_compiled_order_32() {
    let rollup = model("rollup");
    let coordinates = specs(rollup);
    let m = 32;
    let variant = rollup.variant(Path::Expanded, m).expect("expanded 32");
    let q = [2.0 * PI];
    let theta = q[0];
    let mut generic = GenericEvaluator::new(rollup.coordinates, m).unwrap();
    for xi in [1.0, 0.5, 0.8125] {
        let tip = xi == 1.0;
        let pose = if tip {
            variant.kinematics.tip(&q)
        } else {
            variant.kinematics.at(xi, &q)
        };
        let exact = exact_terms(&coordinates, &q, xi, m);
        let magnitude = exact.magnitude(m);
        // The runtime's estimate of Σ|t_j| agrees with the exact one.
        generic.pose(xi, &q);
        let runtime_magnitude = generic.term_magnitude();
        assert!(
            (runtime_magnitude - magnitude).abs()
                <= n_recursion(m) * EPSILON * magnitude * exp_partial(theta * xi, m),
            "term_magnitude {runtime_magnitude} vs exact {magnitude}"
        );
        let rounding = exact.rounding_error(m, &pose);
        let n = n_expanded(m, tip);
        let rounding_bound = n * EPSILON * magnitude;
        // Against the closed circle: truncation (THEORY.md) plus rounding.
        let theta_xi = theta * xi;
        let truncation = pose_difference(&exact.partial_sum_f64(m), &circle_at(theta, xi));
        let tail = series_bound(theta_xi, m);
        let total = pose_difference(&pose, &circle_at(theta, xi));
        let total_bound = tail + rounding_bound + CLOSED_FORM_SLACK;
        println!(
            "rollup 2π, expanded {m}, ξ = {xi}: Σ|t_j| = {magnitude:.4e}; rounding |R − S_m| = \
             {rounding:.3e} ≤ n ε Σ|t_j| = {rounding_bound:.3e} (n = {n}), margin {:.3e}; \
             truncation |S_m − circle| = {truncation:.3e} ≤ Σ_(j>m) θ^j/j! = {tail:.3e}, margin \
             {:.3}; total |R − circle| = {total:.3e} ≤ {total_bound:.3e}, margin {:.3}",
            rounding / rounding_bound,
            truncation / (tail + CLOSED_FORM_SLACK),
            total / total_bound
        );
        assert!(rounding <= rounding_bound, "rounding {rounding:e}");
        assert!(
            truncation <= tail + CLOSED_FORM_SLACK,
            "truncation {truncation:e}"
        );
        assert!(total <= total_bound, "total {total:e}");
    }
}

#[test]
fn rollup_to_4pi_generic_order_64() {
    let rollup = model("rollup");
    let coordinates = specs(rollup);
    let m = 64;
    let q = [4.0 * PI];
    let mut generic = GenericEvaluator::new(rollup.coordinates, m).unwrap();
    for xi in [1.0, 0.5, 0.8125] {
        let pose = generic.pose(xi, &q);
        let exact = exact_terms(&coordinates, &q, xi, m);
        let magnitude = exact.magnitude(m);
        let runtime_magnitude = generic.term_magnitude();
        let terms: Vec<f64> = (0..=m).map(|j| exact.term_norm(j)).collect();
        let theta = q[0] * xi;
        // The terms themselves carry the propagated errors (no cancellation between
        // orders): Σ_j |Δt_j| ≤ n ε Σ_i |t_i| Σ_{l≤m−i} θ^l/l!.
        let magnitude_bound = n_recursion(m)
            * EPSILON
            * terms
                .iter()
                .enumerate()
                .map(|(i, t)| t * exp_partial(theta, m - i))
                .sum::<f64>();
        let magnitude_error = (runtime_magnitude - magnitude).abs();
        assert!(magnitude_error <= magnitude_bound);
        let rounding = exact.rounding_error(m, &pose);
        let n = n_recursion(m);
        let rounding_bound = recursion_bound(&terms, theta);
        let tail = series_bound(q[0] * xi, m);
        let truncation = pose_difference(&exact.partial_sum_f64(m), &circle_at(q[0], xi));
        let total = pose_difference(&pose, &circle_at(q[0], xi));
        let total_bound = tail + rounding_bound + CLOSED_FORM_SLACK;
        // The same rounding relative to the classical recursive-summation constant:
        // how much of n = m² the recursion actually uses.
        let used = rounding / (EPSILON * magnitude);
        println!(
            "rollup 4π, generic {m}, ξ = {xi}: Σ|t_j| = {magnitude:.4e} (runtime's off by \
             {magnitude_error:.2e} ≤ {magnitude_bound:.2e}); rounding = {rounding:.3e} ≤ n ε \
             Σ|t_i| w(θ, m − i) = {rounding_bound:.3e} (n = {n}), margin {:.3e} (rounding / \
             (ε Σ|t_j|) = {used:.1}); truncation {truncation:.3e} ≤ tail + slack = {:.3e}; total |R − \
             circle| = {total:.3e} ≤ {total_bound:.3e}, margin {:.3e}",
            rounding / rounding_bound,
            tail + CLOSED_FORM_SLACK,
            total / total_bound
        );
        assert!(rounding <= rounding_bound, "rounding {rounding:e}");
        assert!(truncation <= tail + CLOSED_FORM_SLACK);
        assert!(total <= total_bound, "total {total:e}");
        // The bound above is loose where m ≫ θ (n = m², w ≈ 3(1 + θ)): the recursion's
        // measured constant stays within the classical recursive-summation constant of
        // m + 1 terms, n = m. A tripwire for a regression of the evaluator, tighter than
        // the theory guarantees.
        assert!(used <= m as f64, "rounding / (ε Σ|t_j|) = {used}");
    }
    // The compiled order 32 at 4π: truncation is visible and within its bound.
    let variant = rollup.preferred_variant(32).unwrap();
    let error = pose_difference(&variant.kinematics.tip(&q), &circle(q[0]));
    let tail = series_bound(q[0], 32);
    println!(
        "rollup 4π, compiled order 32 (truncation-limited): |R − circle| = {error:.3e} ≤ \
         Σ_(j>32) θ^j/j! = {tail:.3e}, margin {:.3}",
        error / tail
    );
    assert!(error <= tail && error > 1e-6);
}

/// Strain `1e-150`: second-order terms are `~1e-300` (still normal), third-order terms
/// underflow to exactly zero. The result must be the identity plus the first-order term,
/// correctly rounded, with no NaN and no subnormal values.
#[test]
fn tiny_strain_is_identity_plus_first_order() {
    let rollup = model("rollup");
    let amplitude = 1e-150;
    let q = [amplitude];
    let mut paths: Vec<(String, Pose)> = series_variants(rollup)
        .map(|v| (format!("{} {}", v.path, v.order), v.kinematics.tip(&q)))
        .collect();
    for m in [1, 2, 8, 64] {
        let mut g = GenericEvaluator::new(rollup.coordinates, m).unwrap();
        paths.push((format!("generic {m}"), g.pose(1.0, &q)));
    }
    for (name, pose) in &paths {
        assert!(pose.is_finite(), "{name}");
        let r = &pose.rotation;
        // Identity + first order: R = [[1, −q, 0], [q, 1, 0], [0, 0, 1]] exactly
        // (1 − q²/2 rounds to 1).
        let expected = Matrix3::new(1.0, -amplitude, 0.0, amplitude, 1.0, 0.0, 0.0, 0.0, 1.0);
        assert_eq!(*r, expected, "{name}");
        // u = (sin q/q − 1, (1 − cos q)/q, 0): u2 = q/2 exactly; u1 = −q²/6 from order 2 on
        // (normal: 1.7e-301), correctly rounded; 0 at order 1.
        assert_eq!(pose.displacement.y, amplitude / 2.0, "{name}");
        assert_eq!(pose.displacement.z, 0.0);
        let order_one = name.ends_with(" 1");
        let u1 = if order_one {
            0.0
        } else {
            ritz_codegen::rational::to_f64(
                &(-ritz_tests::rational(amplitude) * ritz_tests::rational(amplitude)
                    / ritz_codegen::rational::int(6)),
            )
        };
        assert!(
            (pose.displacement.x - u1).abs() <= u1.abs() * 4.0 * EPSILON,
            "{name}: u1 = {:e}, expected {u1:e}",
            pose.displacement.x
        );
        for v in pose.rotation.iter().chain(pose.displacement.iter()) {
            assert!(*v == 0.0 || v.is_normal(), "{name}: subnormal {v:e}");
        }
    }
    println!(
        "tiny strain 1e-150, rollup: {} paths (compiled orders 1..=32, generic 1, 2, 8, 64) give \
         I + R_1 exactly, u2 = q/2 exactly, u1 = −q²/6 to 4ε, no subnormals",
        paths.len()
    );

    // Planar and spatial, random directions at 1e-150: against the exact truncated sum
    // (rationals), error within the rounding bound plus the underflow bound (each of the
    // `N` operations loses at most 2^−1075 absolute to gradual underflow), and no NaN.
    for name in ["planar", "spatial"] {
        let model = model(name);
        let coordinates = specs(model);
        let mut rng = rng(150);
        for case in 0..3 {
            let direction = random_direction(&mut rng, model.coordinates);
            let q = scaled(&direction, amplitude);
            for variant in series_variants(model) {
                let m = variant.order;
                let pose = variant.kinematics.tip(&q);
                assert!(pose.is_finite());
                let exact = exact_terms(&coordinates, &q, 1.0, m.min(3));
                // Terms of order ≥ 3 are below 1e-440: zero in f64, and their exact
                // values are far below the underflow allowance.
                let error = exact.rounding_error(m.min(3), &pose);
                let underflow = variant.operations.tip as f64 * f64::from_bits(1);
                let n = n_recursion(m).max(n_expanded(m, true));
                let bound = n * EPSILON * exact.magnitude(m.min(3)) + underflow;
                assert!(
                    error <= bound,
                    "{name} {} {m} case {case}: error {error:e} bound {bound:e}",
                    variant.path
                );
                // First order: R − (I + R_1) is the second-order term (≤ θ²/2 ≈ 5e-301)
                // plus the rounding of R_1, relative to the magnitude of its contributions
                // `M_1 = Σ_i |q_i| Σ_k |b_k(ψ_i)|`.
                let (r1, _) = exact.partial_sum(1);
                let m1: f64 = model
                    .coordinates
                    .iter()
                    .zip(&q)
                    .map(|(c, v)| v.abs() * c.chebyshev.iter().map(|b| b.abs()).sum::<f64>())
                    .sum();
                for (a, row) in r1.iter().enumerate() {
                    for (b, entry) in row.iter().enumerate() {
                        let first = ritz_codegen::rational::to_f64(entry);
                        let d = (pose.rotation[(a, b)] - first).abs();
                        assert!(
                            d <= 16.0 * EPSILON * m1 + 1e-299,
                            "{name} {} {m}: R[{a}][{b}] − (I + R_1) = {d:e}",
                            variant.path
                        );
                    }
                }
                for v in pose.rotation.iter().chain(pose.displacement.iter()) {
                    assert!(*v == 0.0 || v.is_normal(), "{name}: subnormal {v:e}");
                }
            }
        }
    }
    println!(
        "tiny strain 1e-150, planar and spatial (every compiled variant, 3 random directions): \
         within n ε Σ|t_j| + N·2^−1074 of the exact truncated sum; R = I + R_1 to 16 ε M_1 + \
         1e-299; no subnormals"
    );
}

/// One hard case of the several-turn study.
struct Turns {
    label: String,
    model: &'static ModelInfo,
    q: Vec<f64>,
    /// `∫|K|`, for the truncation bound (1 % margin over the midpoint rule).
    theta: f64,
    reference: Pose,
}

fn several_turn_cases() -> Vec<Turns> {
    let mut cases = Vec::new();
    let rollup = model("rollup");
    let planar = model("planar");
    let spatial = model("spatial");
    let mut rng = rng(4004);
    let planar_direction = random_direction(&mut rng, planar.coordinates);
    let spatial_direction = random_direction(&mut rng, spatial.coordinates);
    for theta in [10.0, 20.0, 40.0] {
        cases.push(Turns {
            label: format!("rollup θ = {theta}"),
            model: rollup,
            q: vec![theta],
            theta,
            reference: circle(theta),
        });
        for (model, direction) in [(planar, &planar_direction), (spatial, &spatial_direction)] {
            let q = scaled(direction, theta);
            let measured = total_rotation(model.coordinates, &q);
            cases.push(Turns {
                label: format!("{} θ = {theta}", model.name),
                model,
                reference: exact_pose(model.coordinates, &q, 1.0),
                q,
                theta: 1.01 * measured,
            });
        }
    }
    cases
}

/// Rotations of several turns: where the series stops being useful, and that the
/// a-posteriori estimate (the next term, plus `ε Σ|t_j|`) flags it.
#[test]
fn several_turns_no_nan_and_the_next_term_flags_the_error() {
    println!(
        "| case | path | order | error vs exact | next-term estimate | ε Σ|t_j| | bound (tail + rounding) | useful (< 1e-6) |"
    );
    println!("|---|---|---:|---:|---:|---:|---:|---|");
    let mut worst_reliability = 0.0f64;
    for case in several_turn_cases() {
        let compiled_order = series_variants(case.model).map(|v| v.order).max().unwrap();
        let compiled = case.model.preferred_variant(compiled_order).unwrap();
        let mut rows: Vec<(String, usize, Pose)> = vec![(
            compiled.path.to_string(),
            compiled.order,
            compiled.kinematics.tip(&case.q),
        )];
        for m in [16, 32, 64] {
            let mut g = GenericEvaluator::new(case.model.coordinates, m).unwrap();
            rows.push(("generic".to_string(), m, g.pose(1.0, &case.q)));
        }
        for (path, m, pose) in rows {
            assert!(pose.is_finite(), "{} {path} {m}: not finite", case.label);
            let error = pose_difference(&pose, &case.reference);
            // The estimate: the first omitted term from the generic evaluator at order
            // m + 1 (at m = 64, the maximum, the last term kept), plus ε Σ|t_j|.
            let next_order = (m + 1).min(ritz::reference::generic::MAX_ORDER);
            let mut g = GenericEvaluator::new(case.model.coordinates, next_order).unwrap();
            g.pose(1.0, &case.q);
            let (r, u) = g.terms()[next_order - 1];
            let next = r.abs().max() + u.abs().max();
            let scale = EPSILON * g.term_magnitude();
            let estimate = next + scale;
            let rounding_bound = if path == "generic" || path == "recursive" {
                let mut g = GenericEvaluator::new(case.model.coordinates, m).unwrap();
                g.pose(1.0, &case.q);
                recursion_bound(&runtime_terms(&g), case.theta)
            } else {
                n_expanded(m, true) * scale
            };
            let bound = series_bound(case.theta, m) + rounding_bound + 1e-13;
            println!(
                "| {} | {path} | {m} | {error:.2e} | {next:.2e} | {scale:.2e} | {bound:.2e} | {} |",
                case.label,
                if error < 1e-6 { "yes" } else { "no" }
            );
            assert!(
                error <= bound,
                "{} {path} {m}: {error:e} > {bound:e}",
                case.label
            );
            if error > 1e-3 {
                assert!(
                    estimate > 1e-3,
                    "{} {path} {m}: error {error:e} not flagged ({estimate:e})",
                    case.label
                );
            }
            // And the estimate is not a false alarm where it is tiny.
            if estimate < 1e-9 {
                assert!(error < 1e-6, "{} {path} {m}", case.label);
            }
            // Where the terms decay at least geometrically (θ ≤ (m + 2)/2, so the tail is at
            // most twice the first omitted term for the majorant), the estimate with the
            // rounding scaled by the propagation weight `1 + θ` bounds the error.
            if case.theta <= (m + 2) as f64 / 2.0 {
                let reliable = 2.0 * next + (1.0 + case.theta) * scale;
                assert!(
                    error <= reliable,
                    "{} {path} {m}: error {error:e} > 2 |t_(m+1)| + (1 + θ) ε Σ|t_j| = {reliable:e}",
                    case.label
                );
                worst_reliability = worst_reliability.max(error / reliable);
            }
        }
    }
    println!(
        "where θ ≤ (m + 2)/2: error / (2 |t_(m+1)| + (1 + θ) ε Σ|t_j|) ≤ {worst_reliability:.3}"
    );
}

/// `‖R_ekᵀ R_ek − I‖_F` and `det R_ek − 1` order by order for the hard cases, against the
/// bounds implied by the truncation and rounding bounds (see [`defect_bounds`]).
#[test]
fn orthogonality_and_determinant_defects_by_order() {
    struct Case {
        label: &'static str,
        model: &'static ModelInfo,
        q: Vec<f64>,
        theta: f64,
        compiled: bool,
    }
    let rollup = model("rollup");
    let planar = model("planar");
    let spatial = model("spatial");
    let mut rng = rng(5005);
    let pd = random_direction(&mut rng, planar.coordinates);
    let sd = random_direction(&mut rng, spatial.coordinates);
    let planar_case = |label, theta: f64| {
        let q = scaled(&pd, theta);
        let t = 1.01 * total_rotation(planar.coordinates, &q);
        Case {
            label,
            model: planar,
            q,
            theta: t,
            compiled: false,
        }
    };
    let sq = scaled(&sd, 10.0);
    let cases = vec![
        Case {
            label: "rollup 2π (compiled expanded)",
            model: rollup,
            q: vec![2.0 * PI],
            theta: 2.0 * PI,
            compiled: true,
        },
        Case {
            label: "rollup 4π (generic)",
            model: rollup,
            q: vec![4.0 * PI],
            theta: 4.0 * PI,
            compiled: false,
        },
        planar_case("planar θ = 10 (generic)", 10.0),
        planar_case("planar θ = 20 (generic)", 20.0),
        planar_case("planar θ = 40 (generic)", 40.0),
        Case {
            label: "spatial θ = 10 (generic)",
            model: spatial,
            theta: 1.01 * total_rotation(spatial.coordinates, &sq),
            q: sq,
            compiled: false,
        },
        planar_case("planar 1e-150 (generic)", 1e-150),
    ];
    let orders = [1, 2, 4, 8, 12, 16, 24, 32, 40, 48, 56, 64];
    let mut table = String::from(
        "| case | order | ‖RᵀR − I‖_F | det R − 1 | bound ‖RᵀR − I‖_F |\n|---|---:|---:|---:|---:|\n",
    );
    for case in &cases {
        for &m in &orders {
            let (rotation, rounding) = if case.compiled {
                let Some(v) = case.model.variant(Path::Expanded, m) else {
                    continue;
                };
                let mut g = GenericEvaluator::new(case.model.coordinates, m).unwrap();
                g.pose(1.0, &case.q);
                (
                    v.kinematics.tip(&case.q).rotation,
                    n_expanded(m, true) * EPSILON * g.term_magnitude(),
                )
            } else {
                let mut g = GenericEvaluator::new(case.model.coordinates, m).unwrap();
                let r = g.pose(1.0, &case.q).rotation;
                (r, recursion_bound(&runtime_terms(&g), case.theta))
            };
            let frob = frobenius_defect(&rotation);
            let det = det_defect(&rotation);
            // ‖E‖_F ≤ 3 × (entrywise truncation + rounding bound).
            let e = 3.0 * (series_bound(case.theta, m) + rounding);
            let (frob_bound, det_bound) = defect_bounds(e);
            table += &format!(
                "| {} | {m} | {frob:.2e} | {det:+.2e} | {frob_bound:.2e} |\n",
                case.label
            );
            assert!(frob.is_finite() && det.is_finite(), "{} {m}", case.label);
            assert!(
                frob <= frob_bound,
                "{} {m}: {frob:e} > {frob_bound:e}",
                case.label
            );
            assert!(
                det.abs() <= det_bound,
                "{} {m}: {det:e} > {det_bound:e}",
                case.label
            );
        }
    }
    println!("{table}");
}

/// Every exact constant of a program is rounded correctly to `f64` (checked against the
/// neighbours in rationals, independently of `to_f64`); returns (constants, largest
/// numerator or denominator in bits).
fn check_constants(program: &ritz_codegen::program::Program) -> (usize, u64) {
    use ritz_codegen::program::{Node, NodeId};
    let mut count = 0;
    let mut bits = 0;
    for i in 0..program.len() {
        if let Node::Const(c) = program.node(NodeId(i as u32)) {
            let x = ritz_codegen::rational::to_f64(c);
            assert!(ritz_tests::correctly_rounded(c, x), "{c} → {x:e}");
            count += 1;
            bits = bits.max(c.numer().bits()).max(c.denom().bits());
        }
    }
    (count, bits)
}

/// `Σ_α |c_α(ξ)| |q^α|` of each entry, largest over the entries, with `|c_α(ξ)|` the
/// magnitude of what the expanded strategy evaluates (at the tip the constant `c_α(1)`;
/// at `ξ` the power form, `Σ|a_k| ξ^k`, when `Σ|a_k| ≤ Σ|b_k|`, else the Chebyshev form,
/// `Σ|b_k|`); and the most terms of an entry.
fn expanded_magnitude(entries: &[&ritz_codegen::qpoly::QPoly], q: &[f64], xi: f64) -> (f64, usize) {
    let mut magnitude = 0.0f64;
    let mut most = 0;
    for e in entries {
        let mut sum = 0.0;
        for (monomial, c) in e.terms() {
            let power: f64 = c
                .coeffs()
                .iter()
                .enumerate()
                .map(|(k, a)| ritz_tests::abs_f64(a) * xi.powi(k as i32))
                .sum();
            let power_sum: f64 = c.coeffs().iter().map(ritz_tests::abs_f64).sum();
            let cheb_sum: f64 = c.to_chebyshev().iter().map(ritz_tests::abs_f64).sum();
            let coefficient = if xi == 1.0 {
                ritz_tests::abs_f64(&c.at_tip())
            } else if power_sum <= cheb_sum {
                power
            } else {
                cheb_sum
            };
            let qa: f64 = monomial
                .0
                .iter()
                .zip(q)
                .map(|(&e, v)| v.abs().powi(i32::from(e)))
                .product();
            sum += coefficient * qa;
        }
        magnitude = magnitude.max(sum);
        most = most.max(e.len());
    }
    (magnitude, most)
}

/// Order 16, expanded, one field (`K3`) × 3 Legendre modes; recursive and generic at order
/// 16 with 6 modes per field (`K3`, `φ12`). Programs are the generator's own
/// (`strategy::expanded`, `strategy::recursive` + `evaluate_coefficients`), evaluated by
/// `ritz_tests::interpret` — the emitted functions' arithmetic node for node (checked bit
/// for bit against the compiled `rollup` order 32 first).
#[test]
fn high_order_programs_stay_exact_and_correctly_rounded() {
    use ritz_codegen::program::Program;
    use ritz_codegen::qpoly::QPoly;
    use ritz_codegen::rational::int;
    use ritz_codegen::strategy::{self, Station};
    use ritz_tests::{interpret, pose_of};

    // The interpreter is the emitted code: rollup expanded 32 at the tip, bit for bit.
    let rollup = model("rollup");
    let series32 = series::expand(&specs(rollup), 32);
    let mut p = Program::new();
    let out = strategy::expanded(&mut p, &series32, Station::Tip, false);
    for q in [2.0 * PI, 0.3, -7.5] {
        let interpreted = pose_of(&interpret(&p, &[q], 1.0), &out.pose);
        let compiled = rollup
            .variant(Path::Expanded, 32)
            .unwrap()
            .kinematics
            .tip(&[q]);
        assert_eq!(interpreted, compiled, "q = {q}");
    }

    // Expanded, order 16, K3 × 3 modes.
    let m = 16;
    let fields3 = [ritz::FieldSpec {
        field: ritz::Field::K3,
        basis: ritz::Basis::Legendre,
        modes: 3,
    }];
    let specs3 = series::coordinates(&fields3);
    let n3 = specs3.len();
    let started = std::time::Instant::now();
    let s = series::expand(&specs3, m);
    // Exact against theory: with K3 alone R = rot_z(θ(ξ)), θ = Σ q_i ∫_0^ξ ψ_i, so
    // R_j[0][0] = (−1)^(j/2) θ^j/j! (j even), R_j[1][0] = (−1)^((j−1)/2) θ^j/j! (j odd),
    // R_j[0][1] = −R_j[1][0], and u_j = ∫ R_j e1.
    let theta = specs3
        .iter()
        .enumerate()
        .fold(QPoly::zero(n3), |acc, (i, c)| {
            acc.add(&QPoly::linear(n3, i, c.trial.integral()))
        });
    let mut power = QPoly::constant(n3, ritz_codegen::xipoly::XiPoly::one());
    let mut factorial = int(1);
    let mut bits = 0u64;
    for j in 1..=m {
        power = power.mul(&theta);
        factorial *= int(j as i64);
        let sign = if (j / 2) % 2 == 0 { int(1) } else { int(-1) };
        let expected = power.map(|c| c.scale(&(sign.clone() / factorial.clone())));
        let zero = QPoly::zero(n3);
        let (cos_entry, sin_entry) = if j % 2 == 0 {
            (expected.clone(), zero.clone())
        } else {
            (zero.clone(), expected.clone())
        };
        let r = &s.rotation[j - 1];
        assert_eq!(r[0][0], cos_entry, "R_{j}[0][0]");
        assert_eq!(r[1][1], cos_entry, "R_{j}[1][1]");
        assert_eq!(r[1][0], sin_entry, "R_{j}[1][0]");
        assert_eq!(r[0][1], sin_entry.neg(), "R_{j}[0][1]");
        assert_eq!(s.displacement[j - 1][0], cos_entry.integral());
        assert_eq!(s.displacement[j - 1][1], sin_entry.integral());
        for (_, c) in r[0][0].terms().chain(r[1][0].terms()) {
            for a in c.coeffs() {
                bits = bits.max(a.numer().bits()).max(a.denom().bits());
            }
        }
    }
    println!(
        "expanded 16, K3 × 3 modes: series exact and equal to rot_z(θ(ξ)) term by term \
         (largest numerator/denominator {bits} bits), {:.1} s",
        started.elapsed().as_secs_f64()
    );

    let rotation = s.total_rotation();
    let displacement = s.total_displacement();
    let entries: Vec<&QPoly> = rotation
        .iter()
        .flatten()
        .chain(displacement.iter())
        .collect();
    let coordinates3 = series::runtime_coordinates(&fields3);
    let mut generic3 = GenericEvaluator::new(&coordinates3, m).unwrap();
    let mut rng = rng(1616);
    for station in [Station::Tip, Station::General] {
        let mut p = Program::new();
        let out = strategy::expanded(&mut p, &s, station, false);
        let (constants, const_bits) = check_constants(&p);
        let mut worst = (0.0f64, 0.0f64, 0.0f64);
        for case in 0..6 {
            let direction = random_direction(&mut rng, &coordinates3);
            let q = scaled(&direction, [0.5, 1.0, 3.0][case % 3]);
            let xi = if station == Station::Tip {
                1.0
            } else {
                rand::RngExt::random_range(&mut rng, 0.0..1.0)
            };
            let pose = pose_of(&interpret(&p, &q, xi), &out.pose);
            let exact = exact_terms(&specs3, &q, xi, m);
            let error = exact.rounding_error(m, &pose);
            let (magnitude, terms) = expanded_magnitude(&entries, &q, xi);
            let degree = 2 * m + 2;
            // Sum of `terms` products (γ_(terms−1)), each `2m + 2` roundings as in
            // `n_expanded`, plus the coefficient's own evaluation: `2 d²` for the
            // Chebyshev recurrence of `T_k` of degree `d` (or `d` for the power form).
            let n = if station == Station::Tip {
                (terms + 2 * m + 2) as f64
            } else {
                (terms + 3 * m + 3 + 2 * degree * degree) as f64
            };
            let bound = n * EPSILON * magnitude;
            let against_generic = pose_difference(&pose, &generic3.pose(xi, &q));
            let generic_bound = bound + n_recursion(m) * EPSILON * generic3.term_magnitude();
            assert!(
                error <= bound,
                "expanded {station:?}: {error:e} > {bound:e}"
            );
            assert!(against_generic <= generic_bound);
            if error / bound >= worst.1 {
                worst = (error, error / bound, against_generic);
            }
        }
        println!(
            "expanded 16 ({station:?}): {} operations, {constants} constants all correctly \
             rounded (largest {const_bits} bits); worst rounding error vs exact rationals \
             {:.2e}, margin {:.3e}; vs generic {:.2e}",
            p.operation_count(&out.pose.all()),
            worst.0,
            worst.1,
            worst.2
        );
    }

    // Recursive and generic, order 16, 6 modes per field (K3, φ12).
    let fields6 = [ritz::Field::K3, ritz::Field::Phi12].map(|field| ritz::FieldSpec {
        field,
        basis: ritz::Basis::Legendre,
        modes: 6,
    });
    let specs6 = series::coordinates(&fields6);
    let coordinates6 = series::runtime_coordinates(&fields6);
    let mut first = Program::new();
    let sets = strategy::recursive(&mut first, &specs6, m, false);
    let mut slots = std::collections::HashMap::new();
    let mut slot_nodes = Vec::new();
    for set in &sets {
        for poly in set {
            for &id in poly {
                if !matches!(first.node(id), ritz_codegen::program::Node::Const(_))
                    && !slots.contains_key(&id)
                {
                    slots.insert(id, slot_nodes.len());
                    slot_nodes.push(id);
                }
            }
        }
    }
    let (first_constants, first_bits) = check_constants(&first);
    let mut generic6 = GenericEvaluator::new(&coordinates6, m).unwrap();
    for station in [Station::Tip, Station::General] {
        let mut second = Program::new();
        let out = strategy::evaluate_coefficients(&mut second, &first, &sets, &slots, station);
        let (constants, _) = check_constants(&second);
        let mut worst = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
        for case in 0..4 {
            let direction = random_direction(&mut rng, &coordinates6);
            let q = scaled(&direction, [1.0, 3.0][case % 2]);
            let xi = if station == Station::Tip {
                1.0
            } else {
                rand::RngExt::random_range(&mut rng, 0.0..1.0)
            };
            let values = interpret(&first, &q, 0.0);
            let stage: Vec<f64> = slot_nodes.iter().map(|id| values[id.0 as usize]).collect();
            let pose = pose_of(&interpret(&second, &stage, xi), &out.pose);
            let reference = generic6.pose(xi, &q);
            let exact = exact_terms(&specs6, &q, xi, m);
            let magnitude = exact.magnitude(m);
            // The recursion's n = m², times the products' length (d + 1 = 6 pairs).
            let bound = n_recursion(m) * 6.0 * EPSILON * magnitude;
            let error = exact.rounding_error(m, &pose);
            let generic_error = exact.rounding_error(m, &reference);
            let between = pose_difference(&pose, &reference);
            assert!(
                error <= bound,
                "recursive {station:?}: {error:e} > {bound:e}"
            );
            assert!(
                generic_error <= bound,
                "generic: {generic_error:e} > {bound:e}"
            );
            assert!(between <= 2.0 * bound);
            if error / bound >= worst.1 {
                worst = (error, error / bound, generic_error, between);
            }
        }
        println!(
            "recursive 16, (K3, φ12) × 6 modes ({station:?}): {} + {} nodes, {} constants \
             correctly rounded (largest {first_bits} bits); worst rounding error vs exact \
             rationals {:.2e}, margin {:.3e}; generic {:.2e}; recursive vs generic {:.2e}",
            first.len(),
            second.len(),
            first_constants + constants,
            worst.0,
            worst.1,
            worst.2,
            worst.3
        );
    }
}

/// The individual terms of the generic evaluator at high order: an error `δ` made at
/// order `i` (spread over `[0, 1]`, like any rounding error) is integrated `j − i` more
/// times into `δ θ^(j−i)/(j−i)!`, while the exact term is `θ^j ξ^j/j!`, concentrated at
/// the tip. Relative to the term, the error is amplified by up to `C(j, i)`: the terms
/// lose relative accuracy like `2^j ε` although their sum does not (the propagated errors
/// sum to an orthogonal propagator). The absolute bound is
/// `|Δt_j| ≤ n ε Σ_{i≤j} |t_i| θ^(j−i)/(j−i)!`. What matters for the a-posteriori estimate
/// `|t_m|`: it is accurate to `~ε Σ|t_j|` absolutely, not relatively.
#[test]
fn high_order_terms_lose_relative_but_not_absolute_accuracy() {
    let rollup = model("rollup");
    let coordinates = specs(rollup);
    let m = 64;
    for theta in [4.0 * PI, 20.0] {
        let q = [theta];
        let mut g = GenericEvaluator::new(rollup.coordinates, m).unwrap();
        g.pose(1.0, &q);
        let exact = exact_terms(&coordinates, &q, 1.0, m);
        let terms: Vec<f64> = (0..=m).map(|j| exact.term_norm(j)).collect();
        let mut line = format!("rollup θ = {theta:.3}, generic 64, relative error of t_j:");
        for j in 1..=m {
            let (r, u) = g.terms()[j - 1];
            let pose = Pose {
                rotation: r,
                displacement: u,
            };
            let mut error = 0.0f64;
            for a in 0..3 {
                for b in 0..3 {
                    error = error.max(ritz_tests::distance(
                        pose.rotation[(a, b)],
                        &exact.rotation[j][a][b],
                    ));
                }
                error = error.max(ritz_tests::distance(
                    pose.displacement[a],
                    &exact.displacement[j][a],
                ));
            }
            let propagated: f64 = (0..=j)
                .map(|i| terms[i] * theta.powi((j - i) as i32) / factorial(j - i))
                .sum();
            let bound = n_recursion(j) * EPSILON * propagated;
            assert!(
                error <= bound,
                "θ = {theta}, j = {j}: {error:e} > {bound:e}"
            );
            if [8, 16, 24, 32, 48, 64].contains(&j) {
                line += &format!(
                    " j = {j}: {:.1e} (abs {error:.1e} ≤ {bound:.1e});",
                    error / terms[j]
                );
            }
        }
        println!("{line}");
    }
}

fn factorial(k: usize) -> f64 {
    (1..=k).map(|i| i as f64).product()
}

/// The power form of the recursion (`ritz_codegen::power`, the compiled `spatial`
/// recursive variants: linear trial functions) against the exact truncated sum `S_m`.
///
/// Bound: with `M(t) = Σ_k ‖K_k‖₁ t^k` the power-form majorant of the curvature, every
/// coefficient `C_{n,d}` is bounded entrywise (row sums) by the coefficient of `t^n` in
/// `(∫_0^t M)^d / d!`, so `Σ_n |C_{n,d}| ≤ Θ^d/d!` with `Θ = Σ_k ‖K_k‖₁/(k+1)`. A level
/// of the recursion adds at most `p + 3 ≤ 5` roundings relative to that majorant (two
/// products and a difference per entry, `p` terms, the rounded `1/n`), and the sums over
/// `n` and `d` at most `2m·p + 2` more, so the error is within
/// `(5Θ + 4m + 8) ε e^Θ (1 + Γ)`, `Γ = Σ_k ‖γ_k‖₁/(k+1)` the same for the shear (the
/// displacement's integrand is `R (e1 + γ)`). `Θ` exceeds `θ = ∫|K|` by up to `5√3`
/// (for linear fields `θ ≥ max(‖K(½)‖, ‖K_1‖/4)`): this is the accuracy the power form
/// gives up against the shifted-Chebyshev recursion, whose bound grows like `e^θ`.
#[test]
fn power_form_rounding_stays_within_its_majorant_bound() {
    let spatial = model("spatial");
    let coordinates = specs(spatial);
    assert!(ritz_codegen::power::applies(&coordinates, 6));
    let mut rng = rng(4242);
    let power_majorant = |q: &[f64], fields: &[ritz::Field]| -> f64 {
        (0..2)
            .map(|k| {
                let norm: f64 = fields
                    .iter()
                    .map(|&f| {
                        coordinates
                            .iter()
                            .zip(q)
                            .filter(|(c, _)| c.field == f)
                            .map(|(c, v)| {
                                c.trial
                                    .coeffs()
                                    .get(k)
                                    .map_or(0.0, |a| ritz_codegen::rational::to_f64(a) * v)
                            })
                            .sum::<f64>()
                            .abs()
                    })
                    .sum();
                norm / (k + 1) as f64
            })
            .sum()
    };
    use ritz::Field;
    let mut worst_margin = 0.0f64;
    for theta in [0.25, 1.0, 2.0, 4.0] {
        let (mut worst_error, mut largest_big_theta) = (0.0f64, 0.0f64);
        for _ in 0..6 {
            let q = scaled(&random_direction(&mut rng, spatial.coordinates), theta);
            let big_theta = power_majorant(&q, &[Field::K1, Field::K2, Field::K3]);
            let gamma = power_majorant(&q, &[Field::Phi12, Field::Phi13]);
            for xi in [1.0, 0.7] {
                let exact = exact_terms(&coordinates, &q, xi, 6);
                for variant in spatial
                    .variants
                    .iter()
                    .filter(|v| v.path == Path::Recursive)
                {
                    let m = variant.order;
                    let pose = if xi == 1.0 {
                        variant.kinematics.tip(&q)
                    } else {
                        variant.kinematics.at(xi, &q)
                    };
                    let error = exact.rounding_error(m, &pose);
                    let bound = (5.0 * big_theta + 4.0 * m as f64 + 8.0)
                        * EPSILON
                        * big_theta.exp()
                        * (1.0 + gamma);
                    assert!(
                        error <= bound,
                        "θ = {theta} (Θ = {big_theta:.2}), ξ = {xi}, order {m}: {error:e} > {bound:e}"
                    );
                    worst_margin = worst_margin.max(error / bound);
                    worst_error = worst_error.max(error);
                    largest_big_theta = largest_big_theta.max(big_theta);
                }
            }
        }
        println!(
            "power form, θ = {theta}: worst rounding error {worst_error:.1e} (Θ ≤ {largest_big_theta:.2})"
        );
    }
    println!("power form (spatial recursive 1–6, θ ≤ 4): worst error / bound = {worst_margin:.1e}");
}
