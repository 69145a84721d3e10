//! The generated a-posteriori estimate: every truncated-series variant of the catalogue
//! returns the first omitted terms `R_ek(m+1)(1)`, `u_k(m+1)(1)` from `next_term`, checked
//! against the series evaluated exactly in rationals at the same `q` (`exact_terms`, an
//! implementation of its own); Magnus variants return `None`. The uncompiled path's
//! table of the same terms (`ritz_codegen::builder::tabulate_tip`) is checked the
//! same way.

use ritz::Path;
use ritz_codegen::rational::to_f64;
use ritz_codegen::series;
use ritz_tests::{EPSILON, ExactTerms, exact_terms, random_direction, rng, scaled};

/// Largest entrywise `|computed − (R_ek(m+1)(1), u_k(m+1)(1))|`, the exact term rounded.
fn next_term_error(computed: &ritz::Pose, exact: &ExactTerms, m: usize) -> f64 {
    let mut error = 0.0f64;
    for r in 0..3 {
        for c in 0..3 {
            let e = computed.rotation[(r, c)] - to_f64(&exact.rotation[m + 1][r][c]);
            error = error.max(e.abs());
        }
        let e = computed.displacement[r] - to_f64(&exact.displacement[m + 1][r]);
        error = error.max(e.abs());
    }
    error
}

#[test]
fn next_term_is_the_first_omitted_series_term() {
    let mut checked = 0;
    for model in ritz_catalogue::catalogue() {
        let specs = series::coordinates(model.fields);
        for variant in model.variants {
            let m = variant.order;
            let mut random = rng(m as u64 + 17);
            for amplitude in [0.3, 1.0, 2.0] {
                let q = scaled(&random_direction(&mut random, model.coordinates), amplitude);
                let computed = variant.kinematics.next_term(&q).unwrap_or_else(|| {
                    panic!("{} {:?} {m}: no next_term", model.name, variant.path)
                });
                let exact = exact_terms(&specs, &q, 1.0, m + 1);
                // Rounding: the recursion to m + 1 rounds each of its terms, each at most
                // its magnitude; 64·(m + 1)·ε times their sum bounds it generously.
                let magnitude = exact.magnitude(m + 1);
                let bound = 64.0 * (m + 1) as f64 * EPSILON * magnitude;
                let error = next_term_error(&computed, &exact, m);
                assert!(
                    error <= bound,
                    "{} {:?} order {m} at ∫|K| = {amplitude}: |next_term − exact| = {error:e} > {bound:e}",
                    model.name,
                    variant.path
                );
                checked += 1;
            }
        }
        for variant in model.magnus {
            let q = vec![0.1; model.coordinates.len()];
            assert_eq!(variant.path, Path::Magnus);
            assert!(variant.kinematics.next_term(&q).is_none());
        }
    }
    // Every series variant at three amplitudes: planar 7 recursive + 4 expanded, spatial
    // 5 + 3, rollup 6 + 6 (docs/ARCHITECTURE.md, "The catalogue").
    assert_eq!(checked, 3 * (11 + 8 + 12), "variants × amplitudes checked");
}

/// The uncompiled path's table of the next term (`tabulate_tip`, the series
/// expanded to `m + 1` and its last term taken at the tip) against the same exact
/// evaluation, for the fields of every catalogue model at orders 1 to 4.
#[test]
fn tabulated_next_term_is_the_first_omitted_series_term() {
    let mut checked = 0;
    for model in ritz_catalogue::catalogue() {
        let specs = series::coordinates(model.fields);
        for m in 1..=4 {
            let tip = ritz_codegen::builder::tabulate_tip(&specs, m, true);
            let table = tip.next_term.expect("asked for");
            let mut random = rng(m as u64 + 29);
            for amplitude in [0.3, 1.0, 2.0] {
                let q = scaled(&random_direction(&mut random, model.coordinates), amplitude);
                let computed = table.at(&q);
                let exact = exact_terms(&specs, &q, 1.0, m + 1);
                // Each entry sums the term's monomials once, from coefficients rounded
                // once: the largest error seen is 0.22 ε of the term's magnitude
                // (planar, order 1), so 2 ε bounds it.
                let magnitude = exact.magnitude(m + 1);
                let bound = 2.0 * EPSILON * magnitude;
                let error = next_term_error(&computed, &exact, m);
                assert!(
                    error <= bound,
                    "{} order {m} at ∫|K| = {amplitude}: |table − exact| = {error:e} > {bound:e}",
                    model.name
                );
                checked += 1;
            }
        }
    }
    assert_eq!(checked, 3 * 4 * 3, "models × orders × amplitudes checked");
}

/// The uncompiled path's table of the tip pose (`tabulate_tip`: the truncated series at
/// `ξ = 1`) against the exact partial sum, for the fields of every catalogue model at
/// orders 1 to 4.
#[test]
fn tabulated_tip_pose_is_the_truncated_series() {
    let mut checked = 0;
    for model in ritz_catalogue::catalogue() {
        let specs = series::coordinates(model.fields);
        for m in 1..=4 {
            let tip = ritz_codegen::builder::tabulate_tip(&specs, m, false);
            assert!(tip.next_term.is_none());
            let mut random = rng(m as u64 + 31);
            for amplitude in [0.3, 1.0, 2.0] {
                let q = scaled(&random_direction(&mut random, model.coordinates), amplitude);
                let exact = exact_terms(&specs, &q, 1.0, m);
                let error = exact.rounding_error(m, &tip.pose.at(&q));
                // Each entry sums its monomials once from coefficients rounded once: the
                // largest error seen is 0.67 ε of the partial sums' magnitude (2 ε bounds it).
                let magnitude = exact.magnitude(m);
                assert!(
                    error <= 2.0 * EPSILON * magnitude,
                    "{} order {m} at ∫|K| = {amplitude}: |table − S_m| = {error:e}",
                    model.name
                );
                checked += 1;
            }
        }
    }
    assert_eq!(checked, 3 * 4 * 3, "models × orders × amplitudes checked");
}
