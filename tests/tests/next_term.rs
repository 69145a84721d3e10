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

/// The tip tables of `specs` at order `m` as the uncompiled path can form them: from the
/// exact series (`tabulate_tip`, the path above `SAMPLED_MAX_ORDER`) and from the series
/// in `f64` on Gauss nodes (`tabulate_tip_in::<Nodal>`, the path up to it), with the bound
/// each is held to, in units of ε of the magnitude: 2 (coefficients rounded once, largest
/// errors seen 0.22 ε for the next term and 0.67 ε for the pose) and 8 (largest seen
/// 1.18 ε and 1.03 ε).
fn tip_tables(
    specs: &[series::CoordinateSpec],
    m: usize,
    next_term: bool,
) -> [(&'static str, ritz::TabulatedTip, f64); 2] {
    let translation = ritz_codegen::projection::Inertia {
        rotary: false,
        payload: false,
    };
    let nodes = ritz_codegen::projection::sampled_nodes(specs, m, translation);
    [
        (
            "exact",
            ritz_codegen::builder::tabulate_tip(specs, m, next_term),
            2.0,
        ),
        (
            "sampled",
            ritz_codegen::builder::tabulate_tip_in::<ritz_codegen::ring::Nodal>(
                nodes, specs, m, next_term,
            ),
            8.0,
        ),
    ]
}

/// Checks the tip tables of every catalogue model's fields at orders 1 to 4, both kinds
/// ([`tip_tables`]), at three amplitudes of a random direction (seeded by `seed` and the
/// order): `error(tables, specs, q, m)` gives the error and the magnitude it is measured
/// against. Returns the largest error seen of each kind, in ε of the magnitude.
fn check_tip_tables(
    next_term: bool,
    seed: u64,
    error: impl Fn(&ritz::TabulatedTip, &[series::CoordinateSpec], &[f64], usize) -> (f64, f64),
) -> [f64; 2] {
    let mut checked = 0;
    let mut worst = [0.0f64; 2];
    for model in ritz_catalogue::catalogue() {
        let specs = series::coordinates(model.fields);
        for m in 1..=4 {
            for (k, (kind, tip, units)) in tip_tables(&specs, m, next_term).into_iter().enumerate()
            {
                assert_eq!(tip.next_term.is_some(), next_term);
                let mut random = rng(m as u64 + seed);
                for amplitude in [0.3, 1.0, 2.0] {
                    let q = scaled(&random_direction(&mut random, model.coordinates), amplitude);
                    let (error, magnitude) = error(&tip, &specs, &q, m);
                    worst[k] = worst[k].max(error / (EPSILON * magnitude));
                    assert!(
                        error <= units * EPSILON * magnitude,
                        "{} ({kind}) order {m} at ∫|K| = {amplitude}: error {error:e}",
                        model.name
                    );
                    checked += 1;
                }
            }
        }
    }
    assert_eq!(
        checked,
        2 * 3 * 4 * 3,
        "kinds × models × orders × amplitudes checked"
    );
    worst
}

/// The uncompiled path's tables of the next term (the series expanded to `m + 1` and its
/// last term taken at the tip) against the same exact evaluation, for the fields of every
/// catalogue model at orders 1 to 4.
#[test]
fn tabulated_next_term_is_the_first_omitted_series_term() {
    let worst = check_tip_tables(true, 29, |tip, specs, q, m| {
        let table = tip.next_term.as_ref().expect("asked for");
        let exact = exact_terms(specs, q, 1.0, m + 1);
        (
            next_term_error(&table.at(q), &exact, m),
            exact.magnitude(m + 1),
        )
    });
    eprintln!(
        "next term: largest error {:.2} ε (exact), {:.2} ε (sampled)",
        worst[0], worst[1]
    );
}

/// The uncompiled path's tables of the tip pose (the truncated series at `ξ = 1`) against
/// the exact partial sum, for the fields of every catalogue model at orders 1 to 4.
#[test]
fn tabulated_tip_pose_is_the_truncated_series() {
    let worst = check_tip_tables(false, 31, |tip, specs, q, m| {
        let exact = exact_terms(specs, q, 1.0, m);
        (exact.rounding_error(m, &tip.pose.at(q)), exact.magnitude(m))
    });
    eprintln!(
        "tip pose: largest error {:.2} ε (exact), {:.2} ε (sampled)",
        worst[0], worst[1]
    );
}
