//! Property tests of the exact algebra and of the compiled kinematics (issue 4):
//! identities of `ξ`-polynomials and `q`-polynomials (calculus, ring laws, evaluation),
//! the exact Chebyshev conversion and the correct rounding of rationals; the exact series
//! of `ritz_codegen::series` against the independent exact recursion of `ritz_tests`;
//! compiled Jacobians against finite differences and compiled poses against the generic
//! evaluator at random inputs.

use num_bigint::BigInt;
use proptest::prelude::*;
use ritz::ModelInfo;
use ritz::nalgebra::{Matrix3, Vector3};
use ritz::reference::generic::GenericEvaluator;
use ritz_codegen::qpoly::{Monomial, QPoly};
use ritz_codegen::rational::{Rational, int, ratio, to_f64};
use ritz_codegen::series;
use ritz_codegen::xipoly::XiPoly;
use ritz_tests::{EPSILON, correctly_rounded, exact_terms, pose_difference, rational};

/// `dp/dξ`, from the power form.
fn derivative(p: &XiPoly) -> XiPoly {
    XiPoly::from_coeffs(
        p.coeffs()
            .iter()
            .enumerate()
            .skip(1)
            .map(|(k, c)| c * int(k as i64))
            .collect(),
    )
}

fn small_rational() -> impl Strategy<Value = Rational> {
    (-60i64..60, 1i64..24).prop_map(|(n, d)| ratio(n, d))
}

fn xipoly() -> impl Strategy<Value = XiPoly> {
    prop::collection::vec(small_rational(), 0..7).prop_map(XiPoly::from_coeffs)
}

const N: usize = 3;

fn qpoly() -> impl Strategy<Value = QPoly> {
    prop::collection::vec((prop::array::uniform3(0u8..3), xipoly()), 0..5).prop_map(|terms| {
        let mut p = QPoly::zero(N);
        for (e, c) in terms {
            p.add_term(Monomial(e.to_vec()), c);
        }
        p
    })
}

/// `P(q, ξ)` exactly.
fn eval_q(p: &QPoly, q: &[Rational], xi: &Rational) -> Rational {
    p.terms().fold(int(0), |acc, (m, c)| {
        let mut value = c.eval(xi);
        for (e, v) in m.0.iter().zip(q) {
            for _ in 0..*e {
                value *= v;
            }
        }
        acc + value
    })
}

proptest! {
    #![proptest_config(ProptestConfig {
        failure_persistence: None,
        ..ProptestConfig::with_cases(96)
    })]

    #[test]
    fn xi_calculus(p in xipoly(), q in xipoly()) {
        // d/dξ ∫_0^ξ p = p, ∫_0^ξ p' = p − p(0), (∫p)(0) = 0.
        prop_assert_eq!(derivative(&p.integral()), p.clone());
        let p0 = XiPoly::constant(p.eval(&int(0)));
        prop_assert_eq!(derivative(&p).integral(), &p - &p0);
        prop_assert_eq!(p.integral().eval(&int(0)), int(0));
        // (pq)' = p'q + pq'.
        prop_assert_eq!(derivative(&(&p * &q)), &(&derivative(&p) * &q) + &(&p * &derivative(&q)));
    }

    #[test]
    fn xi_ring_and_evaluation(p in xipoly(), q in xipoly(), r in xipoly(), x in small_rational()) {
        prop_assert_eq!(&p * &q, &q * &p);
        prop_assert_eq!(&(&p * &q) * &r, &p * &(&q * &r));
        prop_assert_eq!(&p * &(&q + &r), &(&p * &q) + &(&p * &r));
        prop_assert_eq!((&p * &q).eval(&x), p.eval(&x) * q.eval(&x));
        prop_assert_eq!(p.at_tip(), p.eval(&int(1)));
        if !p.is_zero() && !q.is_zero() {
            prop_assert_eq!((&p * &q).degree(), p.degree() + q.degree());
        }
    }

    #[test]
    fn chebyshev_conversion_is_exact(p in xipoly(), x in small_rational()) {
        // Σ a_k T_k(2x − 1) = p(x), with T_k by the three-term recurrence in rationals.
        let a = p.to_chebyshev();
        let t1 = &x * int(2) - int(1);
        let (mut t_prev, mut t) = (int(1), t1.clone());
        let mut sum = int(0);
        for (k, c) in a.iter().enumerate() {
            let tk = if k == 0 { int(1) } else { t.clone() };
            sum += c * &tk;
            if k >= 1 {
                let next = int(2) * &t1 * &t - &t_prev;
                t_prev = std::mem::replace(&mut t, next);
            }
        }
        prop_assert_eq!(sum, p.eval(&x));
    }

    #[test]
    fn q_ring_and_product_rule(
        a in qpoly(),
        b in qpoly(),
        c in qpoly(),
        q in prop::array::uniform3(small_rational()),
        x in small_rational(),
        i in 0usize..N,
    ) {
        prop_assert_eq!(a.mul(&b), b.mul(&a));
        prop_assert_eq!(a.mul(&b).mul(&c), a.mul(&b.mul(&c)));
        prop_assert_eq!(a.mul(&b.add(&c)), a.mul(&b).add(&a.mul(&c)));
        // ∂/∂q_i (ab) = (∂a) b + a (∂b); ∂ commutes with ∫ dξ.
        prop_assert_eq!(
            a.mul(&b).derivative(i),
            a.derivative(i).mul(&b).add(&a.mul(&b.derivative(i)))
        );
        prop_assert_eq!(a.integral().derivative(i), a.derivative(i).integral());
        // Evaluation is a ring homomorphism.
        prop_assert_eq!(eval_q(&a.mul(&b), &q, &x), eval_q(&a, &q, &x) * eval_q(&b, &q, &x));
        prop_assert_eq!(eval_q(&a.sub(&b), &q, &x), eval_q(&a, &q, &x) - eval_q(&b, &q, &x));
        // Truncation keeps exactly the low-degree monomials.
        let t = a.mul(&b).truncated(2);
        prop_assert!(t.terms().all(|(m, _)| m.degree() <= 2));
        prop_assert_eq!(a.mul(&b).sub(&t).truncated(2), QPoly::zero(N));
    }

    #[test]
    fn rationals_round_correctly(
        n in any::<i64>(),
        d in 1i64..i64::MAX,
        shift in -1100i32..1100,
    ) {
        // n/d · 2^shift spans subnormals, normals and overflow.
        let pow2 = BigInt::from(1) << shift.unsigned_abs();
        let scale = if shift >= 0 {
            Rational::from_integer(pow2)
        } else {
            Rational::new(BigInt::from(1), pow2)
        };
        let r = ratio(n, d) * scale;
        let x = to_f64(&r);
        if x.is_finite() {
            prop_assert!(correctly_rounded(&r, x), "{} → {:e}", r, x);
        } else {
            // Overflow only beyond the largest finite value (plus half an ulp).
            prop_assert!(r.clone() * r.clone() > rational(f64::MAX) * rational(f64::MAX));
        }
    }
}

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

fn q_strategy(n: usize, amplitude: f64) -> impl Strategy<Value = Vec<f64>> {
    prop::collection::vec(-amplitude..amplitude, n)
}

proptest! {
    #![proptest_config(ProptestConfig {
        failure_persistence: None,
        ..ProptestConfig::with_cases(24)
    })]

    /// `ritz_codegen::series::expand` (on `q`-polynomials) and the exact recursion of
    /// `ritz_tests::exact_terms` (on the fields at the input) are two exact computations of
    /// the same terms: equal as rationals, term by term.
    #[test]
    fn series_matches_the_independent_exact_recursion(
        q in q_strategy(5, 1.5),
        xi in 0.0f64..1.0,
    ) {
        let spatial1 = series::coordinates(&ritz::Field::ALL.map(|field| ritz::FieldSpec {
            field,
            basis: ritz::Basis::Legendre,
            modes: 1,
        }));
        let m = 3;
        let s = series::expand(&spatial1, m);
        let exact = exact_terms(&spatial1, &q, xi, m);
        let qr: Vec<Rational> = q.iter().map(|&v| rational(v)).collect();
        let x = rational(xi);
        for j in 1..=m {
            for a in 0..3 {
                for b in 0..3 {
                    prop_assert_eq!(eval_q(&s.rotation[j - 1][a][b], &qr, &x), exact.rotation[j][a][b].clone());
                }
                prop_assert_eq!(eval_q(&s.displacement[j - 1][a], &qr, &x), exact.displacement[j][a].clone());
            }
        }
    }
}

/// Richardson-extrapolated central differences of the pose along `e_i`:
/// `(4 D(h/2) − D(h))/3`, error `O(h⁴)` plus rounding `O(ε/h)`.
fn finite_difference(
    pose: impl Fn(&[f64]) -> ritz::Pose,
    q: &[f64],
    i: usize,
    h: f64,
) -> (Matrix3<f64>, Vector3<f64>) {
    let central = |h: f64| {
        let mut plus = q.to_vec();
        let mut minus = q.to_vec();
        plus[i] += h;
        minus[i] -= h;
        let (p, m) = (pose(&plus), pose(&minus));
        (
            (p.rotation - m.rotation) / (2.0 * h),
            (p.displacement - m.displacement) / (2.0 * h),
        )
    };
    let (r1, u1) = central(h);
    let (r2, u2) = central(h / 2.0);
    ((4.0 * r2 - r1) / 3.0, (4.0 * u2 - u1) / 3.0)
}

proptest! {
    #![proptest_config(ProptestConfig {
        failure_persistence: None,
        ..ProptestConfig::with_cases(16)
    })]

    /// Every compiled variant's Jacobians (tip and at `ξ`) against finite differences.
    /// With `h = 1e-3` the extrapolated difference has truncation error
    /// `≤ h⁴/80 · max|∂⁵|` and rounding `≲ 3 ε max|pose| / h`; for `|q| ≤ 1` (θ ≲ 3 here)
    /// both are below `1e-9` — the tolerance.
    #[test]
    fn compiled_jacobians_match_finite_differences(
        seed in 0u64..1_000_000,
        xi in 0.05f64..1.0,
    ) {
        for name in ["planar", "spatial", "rollup"] {
            let model = model(name);
            let n = model.coordinates.len();
            let mut rng = ritz_tests::rng(seed);
            let q = ritz_tests::random_direction(&mut rng, model.coordinates);
            for variant in series_variants(model).filter(|v| v.order <= 8) {
                let k = variant.kinematics;
                let mut dr = vec![Matrix3::zeros(); n];
                let mut du = vec![Vector3::zeros(); n];
                for (tip, station) in [(true, 1.0), (false, xi)] {
                    let pose = if tip {
                        k.tip_jacobian(&q, &mut dr, &mut du)
                    } else {
                        k.jacobian_at(station, &q, &mut dr, &mut du)
                    };
                    let plain = if tip { k.tip(&q) } else { k.at(station, &q) };
                    prop_assert!(pose_difference(&pose, &plain) <= 1e-15);
                    for i in 0..n {
                        let f = |x: &[f64]| if tip { k.tip(x) } else { k.at(station, x) };
                        let (fr, fu) = finite_difference(f, &q, i, 1e-3);
                        let e = (dr[i] - fr).abs().max().max((du[i] - fu).abs().max());
                        prop_assert!(e <= 1e-9, "{} {} {} ξ = {}: column {}: {:e}", name, variant.path, variant.order, station, i, e);
                    }
                }
            }
        }
    }

    /// Every compiled variant against the generic evaluator at random inputs, within the
    /// sum of their rounding bounds: `n ε Σ|t_j|` with the recursion's `n = m²` times the
    /// products' length `d + 1` for each path (hard_cases.rs measures the margins of each
    /// alone).
    #[test]
    fn compiled_matches_generic(seed in 0u64..1_000_000, xi in 0.0f64..1.0, theta in 0.1f64..3.0) {
        for name in ["planar", "spatial", "rollup"] {
            let model = model(name);
            let mut rng = ritz_tests::rng(seed);
            let q = ritz_tests::scaled(&ritz_tests::random_direction(&mut rng, model.coordinates), theta);
            let d1 = model.coordinates.iter().map(|c| c.chebyshev.len()).max().unwrap() as f64;
            for variant in series_variants(model) {
                let m = variant.order;
                let mut g = GenericEvaluator::new(model.coordinates, m).unwrap();
                for station in [1.0, xi] {
                    let compiled = if station == 1.0 { variant.kinematics.tip(&q) } else { variant.kinematics.at(station, &q) };
                    let generic = g.pose(station, &q);
                    let bound = 2.0 * (m * m).max(4) as f64 * d1 * EPSILON * g.term_magnitude();
                    let e = pose_difference(&compiled, &generic);
                    prop_assert!(compiled.is_finite());
                    prop_assert!(e <= bound, "{} {} {} ξ = {}: {:e} > {:e}", name, variant.path, m, station, e, bound);
                }
            }
        }
    }
}

/// The margins behind the last two properties, on fixed seeds (printed with
/// `--nocapture`): the worst `error / tolerance` per model.
#[test]
fn margins_of_jacobians_and_compiled_vs_generic() {
    for name in ["planar", "spatial", "rollup"] {
        let model = model(name);
        let n = model.coordinates.len();
        let d1 = model
            .coordinates
            .iter()
            .map(|c| c.chebyshev.len())
            .max()
            .unwrap() as f64;
        let (mut jac, mut gen_margin) = (0.0f64, 0.0f64);
        for seed in 0..8u64 {
            let mut rng = ritz_tests::rng(9000 + seed);
            let q = ritz_tests::random_direction(&mut rng, model.coordinates);
            let xi = 0.1 + 0.1 * seed as f64;
            for variant in series_variants(model) {
                let k = variant.kinematics;
                let mut dr = vec![Matrix3::zeros(); n];
                let mut du = vec![Vector3::zeros(); n];
                k.jacobian_at(xi, &q, &mut dr, &mut du);
                if variant.order <= 8 {
                    for i in 0..n {
                        let (fr, fu) = finite_difference(|x| k.at(xi, x), &q, i, 1e-3);
                        let e = (dr[i] - fr).abs().max().max((du[i] - fu).abs().max());
                        jac = jac.max(e / 1e-9);
                    }
                }
                let mut g = GenericEvaluator::new(model.coordinates, variant.order).unwrap();
                let generic = g.pose(xi, &q);
                let m = variant.order;
                let bound = 2.0 * (m * m).max(4) as f64 * d1 * EPSILON * g.term_magnitude();
                let e = pose_difference(&k.at(xi, &q), &generic);
                assert!(e <= bound);
                gen_margin = gen_margin.max(e / bound);
            }
        }
        assert!(jac <= 1.0);
        println!(
            "{name}: Jacobian vs finite differences, worst error / 1e-9 = {jac:.3e}; compiled vs \
             generic, worst error / bound = {gen_margin:.3e}"
        );
    }
}
