//! Conditioning of the trial-function bases at 12 modes per field (issue 4): shifted
//! Legendre against monomials `ξ^i`. Coefficient magnitudes of the trial functions,
//! evaluation error of the generic evaluator against the exact truncated series at random
//! inputs, and the condition numbers of the stiffness matrix (`K ∝ ∫ ψ_i ψ_k`, DYNAMICS.md)
//! and of the linearised mass matrix (`M_ik = ∫ w_i w_k`, `w_i = ∫_0^ξ ∫_0^s ψ_i` the
//! transverse displacement per unit `q_i` of a `K3` coordinate at `q = 0`). Run with
//! `--nocapture` for the figures.

use ritz::nalgebra::{DMatrix, DVector};
use ritz::reference::generic::GenericEvaluator;
use ritz::{Basis, Field, FieldSpec};
use ritz_codegen::basis::trial_function;
use ritz_codegen::rational::{Rational, int, ratio, to_f64};
use ritz_codegen::series;
use ritz_codegen::xipoly::XiPoly;
use ritz_tests::{EPSILON, abs_f64, exact_terms, random_direction, rational, rng, scaled};

use rand::RngExt;

const MODES: usize = 12;

fn fields(basis: Basis) -> Vec<FieldSpec> {
    [Field::K3, Field::Phi12]
        .map(|field| FieldSpec {
            field,
            basis,
            modes: MODES,
        })
        .to_vec()
}

/// The Gram matrix `∫_0^1 a_i a_k`, exact.
fn gram(functions: &[XiPoly]) -> Vec<Vec<Rational>> {
    functions
        .iter()
        .map(|a| {
            functions
                .iter()
                .map(|b| (a * b).integral().at_tip())
                .collect()
        })
        .collect()
}

/// The exact inverse by Gauss–Jordan elimination on rationals.
fn inverse(a: &[Vec<Rational>]) -> Vec<Vec<Rational>> {
    let n = a.len();
    let mut m: Vec<Vec<Rational>> = a
        .iter()
        .enumerate()
        .map(|(i, row)| {
            let mut r = row.clone();
            r.extend((0..n).map(|k| int(i64::from(i == k))));
            r
        })
        .collect();
    for col in 0..n {
        let pivot = (col..n)
            .find(|&r| m[r][col] != int(0))
            .expect("nonsingular");
        m.swap(col, pivot);
        let p = m[col][col].clone();
        for v in m[col].iter_mut() {
            *v = &*v / &p;
        }
        for r in 0..n {
            if r != col && m[r][col] != int(0) {
                let f = m[r][col].clone();
                let pivot_row = m[col].clone();
                for (v, pv) in m[r].iter_mut().zip(&pivot_row) {
                    *v -= &f * pv;
                }
            }
        }
    }
    m.into_iter().map(|row| row[n..].to_vec()).collect()
}

fn to_matrix(a: &[Vec<Rational>]) -> DMatrix<f64> {
    let n = a.len();
    DMatrix::from_fn(n, n, |i, k| to_f64(&a[i][k]))
}

fn largest_singular_value(a: &DMatrix<f64>) -> f64 {
    a.clone()
        .svd(false, false)
        .singular_values
        .iter()
        .fold(0.0, |m, &s| m.max(s))
}

/// `cond_2(A) = σ_max(A) σ_max(A⁻¹)`, with `A⁻¹` exact (rounded once): the largest
/// singular value of each is computed accurately by the SVD even when `A` is nearly
/// singular in `f64`. Also returns the SVD's own `σ_max/σ_min` of `fl(A)`.
fn condition(a: &[Vec<Rational>]) -> (f64, f64) {
    let m = to_matrix(a);
    let inv = to_matrix(&inverse(a));
    let s = m.clone().svd(false, false).singular_values;
    let naive = s.max() / s.min();
    (
        largest_singular_value(&m) * largest_singular_value(&inv),
        naive,
    )
}

/// `ψ(ξ)` from the rounded power form by Horner's rule (what the Chebyshev form avoids).
fn power_form(power: &[f64], xi: f64) -> f64 {
    power.iter().rev().fold(0.0, |acc, c| acc * xi + c)
}

#[test]
fn legendre_stays_accurate_where_monomials_are_ill_conditioned() {
    let mut conditions = Vec::new();
    for basis in [Basis::Legendre, Basis::Monomial] {
        let trials: Vec<XiPoly> = (0..MODES).map(|i| trial_function(basis, i)).collect();

        // Coefficient magnitudes of the trial functions.
        let power_max = trials
            .iter()
            .flat_map(|p| p.coeffs().iter().map(abs_f64))
            .fold(0.0, f64::max);
        let power_sum_last: f64 = trials[MODES - 1].coeffs().iter().map(abs_f64).sum();
        let cheb_last: Vec<Rational> = trials[MODES - 1].to_chebyshev();
        let cheb_max = trials
            .iter()
            .flat_map(|p| p.to_chebyshev().into_iter().map(|c| abs_f64(&c)))
            .fold(0.0, f64::max);
        let cheb_sum_last: f64 = cheb_last.iter().map(abs_f64).sum();

        // Evaluating ψ_11 at random ξ: the rounded power form against the Chebyshev form
        // the code uses, both against the exact value.
        let coordinates = series::runtime_coordinates(&fields(basis));
        let last = &coordinates[MODES - 1];
        let mut rng = rng(12);
        let (mut power_error, mut cheb_error) = (0.0f64, 0.0f64);
        for _ in 0..200 {
            let xi: f64 = rng.random_range(0.0..1.0);
            let exact = trials[MODES - 1].eval(&rational(xi));
            power_error =
                power_error.max(abs_f64(&(rational(power_form(&last.power, xi)) - &exact)));
            cheb_error = cheb_error.max(abs_f64(&(rational(last.trial(xi)) - &exact)));
        }
        // Clenshaw on degree d: error ≤ (4d + 2) ε Σ|b_k| (rounded coefficients included).
        let clenshaw_bound = (4 * (MODES - 1) + 2) as f64 * EPSILON * cheb_sum_last;
        println!(
            "{basis}: max |power coeff| = {power_max:.3e}, Σ|a_k| of ψ_11 = {power_sum_last:.3e}; \
             max |Chebyshev coeff| = {cheb_max:.3e}, Σ|b_k| of ψ_11 = {cheb_sum_last:.3e}; \
             ψ_11 evaluation error: power form {power_error:.2e}, Chebyshev form {cheb_error:.2e} \
             (bound {clenshaw_bound:.2e}, margin {:.3})",
            cheb_error / clenshaw_bound
        );
        assert!(cheb_error <= clenshaw_bound);

        // Stiffness (Gram) and linearised mass matrices, one field's block.
        let g = gram(&trials);
        let w: Vec<XiPoly> = trials.iter().map(|p| p.integral().integral()).collect();
        let mass = gram(&w);
        let (g_cond, g_naive) = condition(&g);
        let (m_cond, m_naive) = condition(&mass);
        println!(
            "{basis}: cond_2(∫ψ_iψ_k) = {g_cond:.3e} (f64 SVD of the rounded matrix: {g_naive:.3e}); \
             cond_2(∫w_i w_k) = {m_cond:.3e} (f64 SVD: {m_naive:.3e})"
        );
        conditions.push((basis, g_cond, m_cond));

        // Solving with the stiffness matrix (a projection onto the basis): recover exact
        // coefficients c* from b = G c* rounded to f64. Perturbation theory: relative
        // error ≲ cond · ε.
        let c_star: Vec<Rational> = (0..MODES)
            .map(|i| ratio((i as i64 * 7 + 3) % 11 - 5, (i as i64 % 4) + 1))
            .collect();
        let b: Vec<f64> = (0..MODES)
            .map(|i| to_f64(&(0..MODES).map(|k| &g[i][k] * &c_star[k]).sum::<Rational>()))
            .collect();
        let x = to_matrix(&g)
            .lu()
            .solve(&DVector::from_vec(b))
            .expect("nonsingular in f64");
        let c_f: DVector<f64> = DVector::from_fn(MODES, |i, _| to_f64(&c_star[i]));
        let solve_error = (&x - &c_f).norm() / c_f.norm();
        println!(
            "{basis}: solving ∫ψ_iψ_k c = b in f64: relative coefficient error {solve_error:.2e} \
             (cond · ε = {:.2e})",
            g_cond * EPSILON
        );
        if basis == Basis::Legendre {
            assert!(solve_error <= 4.0 * MODES as f64 * g_cond * EPSILON);
        }

        // Evaluation error of the generic evaluator at random inputs against the exact
        // truncated series (`R_j` in rationals, input taken exactly).
        let specs = series::coordinates(&fields(basis));
        let m = 4;
        let mut generic = GenericEvaluator::new(&coordinates, m).unwrap();
        let mut worst = (0.0f64, 0.0f64);
        for case in 0..6 {
            let direction = random_direction(&mut rng, &coordinates);
            let theta = if case % 2 == 0 { 1.0 } else { 3.0 };
            let q = scaled(&direction, theta);
            let xi = if case < 2 {
                1.0
            } else {
                rng.random_range(0.0..1.0)
            };
            let pose = generic.pose(xi, &q);
            let exact = exact_terms(&specs, &q, xi, m);
            let error = exact.rounding_error(m, &pose);
            let magnitude = exact.magnitude(m);
            // The recursion's bound (hard_cases.rs: n = m²), times the degree of the
            // products (each Chebyshev product sums up to d + 1 pairs).
            let bound = (m * m * MODES) as f64 * EPSILON * magnitude;
            if error / bound > worst.1 {
                worst = (error, error / bound);
            }
            assert!(
                error <= bound,
                "{basis} case {case}: error {error:e} > {bound:e}"
            );
        }
        println!(
            "{basis}: generic order {m} vs exact rationals at 6 random inputs (θ = 1, 3): worst \
             error {:.2e}, margin {:.3e}",
            worst.0, worst.1
        );
        if basis == Basis::Legendre {
            assert!(worst.0 < 1e-13, "Legendre evaluation error {:e}", worst.0);
        }
    }
    let (_, lg, lm) = conditions[0];
    let (_, mg, mm) = conditions[1];
    // Theory: ∫ P_i P_k = δ_ik/(2i + 1) on [0, 1], so cond = 2·11 + 1 = 23; the monomial
    // Gram matrix is the Hilbert matrix H_12, cond_2 ≈ 1.7e16.
    assert!((lg - 23.0).abs() <= 23.0 * 1e-12, "Legendre Gram cond {lg}");
    assert!(mg > 1e15 && mg > 1e13 * lg, "monomial Gram cond {mg}");
    assert!(mm > 1e6 * lm, "mass: monomial {mm:e}, Legendre {lm:e}");
    println!(
        "ratio monomial/Legendre: stiffness {:.2e}, mass {:.2e}",
        mg / lg,
        mm / lm
    );
}
