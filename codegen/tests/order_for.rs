//! `Model::order_for`: the order from a tolerance and the largest expected `∫|K|`.

use ritz_codegen::choice::{CALL_COST, LATENCY};
use ritz_codegen::{Candidate, CodegenError, Field, GeneratedModel, Model, Path, Strategy};

/// The cost of `candidate` recomputed from scratch: its configuration generated on its
/// own from `base` (one order and strategy, or one Magnus order and segment count), and
/// the cost model of `ritz_codegen::choice` written out on that variant's `tip`:
/// `max(operations, LATENCY · critical path) + CALL_COST · se3 calls`.
fn independent_cost(base: &Model, candidate: &Candidate) -> usize {
    let single = match (candidate.path, candidate.segments) {
        (Path::Magnus, Some(n)) => base.clone().orders([]).magnus([candidate.order], [n]),
        (Path::Expanded, None) => base
            .clone()
            .order(candidate.order)
            .strategy(Strategy::Expanded),
        (Path::Recursive, None) => base
            .clone()
            .order(candidate.order)
            .strategy(Strategy::Recursive),
        other => panic!("unexpected candidate {other:?}"),
    };
    let generated = single
        .generate()
        .expect("the candidate generates on its own");
    let [v] = &generated.variants[..] else {
        panic!("one variant expected: {:?}", generated.variants.len());
    };
    assert_eq!(
        (v.path, v.order, v.segments),
        (candidate.path, candidate.order, candidate.segments)
    );
    v.operations.tip.max(LATENCY * v.tip_depth) + CALL_COST * v.tip_calls
}

/// Every candidate's cost is the cost of its configuration generated on its own, the
/// first (the chosen one, the variant the model holds) is the cheapest of those, and
/// every candidate's error is within `tolerance`.
fn check_choice(base: &Model, model: &GeneratedModel, tolerance: f64) {
    let costs: Vec<usize> = model
        .choice
        .iter()
        .map(|c| independent_cost(base, c))
        .collect();
    for (c, &cost) in model.choice.iter().zip(&costs) {
        eprintln!("{c:?}: recomputed cost {cost}");
        assert_eq!(c.cost, cost, "{c:?}");
        assert!(c.error <= tolerance, "{c:?}");
    }
    let cheapest = *costs.iter().min().expect("candidates");
    assert_eq!(costs[0], cheapest, "{:?}", model.choice);
    let chosen = &model.choice[0];
    let [v] = &model.variants[..] else {
        panic!("auto_for keeps one variant");
    };
    assert_eq!(
        (v.path, v.order, v.segments),
        (chosen.path, chosen.order, chosen.segments)
    );
}

/// At θ = 1 the bound after m = 8 is e − Σ_{j≤8} 1/j! = 3.06e-6 and after m = 9 it is
/// 3.03e-7 (computed independently: the tail of e), so 1e-6 needs order 9.
#[test]
fn order_for_picks_the_smallest_order_meeting_the_bound() {
    let model = Model::new("tolerance")
        .fields([Field::K3])
        .modes(1)
        .order_for(1e-6, 1.0)
        .generate()
        .expect("generates");
    let orders: Vec<usize> = model.variants.iter().map(|v| v.order).collect();
    assert_eq!(orders, [9]);
    assert_eq!(model.preferred.len(), 1);
    assert_eq!(model.preferred[0].0, 9);
}

#[test]
fn order_for_reports_an_unreachable_tolerance() {
    let Err(error) = Model::new("tolerance")
        .fields([Field::K3])
        .order_for(1e-12, 80.0)
        .generate()
    else {
        panic!("no order meets 1e-12 at 80 rad");
    };
    assert!(matches!(error, CodegenError::Tolerance(_)));
    let message = error.to_string();
    assert!(
        message.contains("no order up to 64 meets the tolerance 1e-12"),
        "{message}"
    );
    let Err(error) = Model::new("tolerance")
        .fields([Field::K3])
        .order_for(-1.0, 1.0)
        .generate()
    else {
        panic!("a negative tolerance is rejected");
    };
    assert!(error.to_string().contains("must be > 0"), "{error}");
}

/// `auto_for` at a small amplitude: the truncated series is cheapest (a low order
/// suffices); the choice lists every candidate, cheapest first.
#[test]
fn auto_for_takes_the_series_where_it_is_cheap() {
    let base = Model::new("auto_small")
        .fields([Field::K3, Field::Phi12])
        .modes(3);
    let model = base
        .clone()
        .auto_for(1e-6, 0.1)
        .generate()
        .expect("generates");
    let chosen = &model.choice[0];
    assert_ne!(
        chosen.path,
        ritz_codegen::Path::Magnus,
        "{:?}",
        model.choice
    );
    assert_eq!(
        chosen.order, 4,
        "Σ_(j>4) 0.1^j/j! = 8.5e-8 ≤ 1e-6 < 4.3e-6 (m = 3)"
    );
    // The series candidates are the two strategies at order 4, with the bound
    // 0.1^5/5! + 0.1^6/6! + 0.1^7/7! + … = 8.4742e-8 (summed by hand).
    let series: Vec<&Candidate> = model
        .choice
        .iter()
        .filter(|c| c.path != Path::Magnus)
        .collect();
    let mut paths: Vec<(Path, usize)> = series.iter().map(|c| (c.path, c.order)).collect();
    paths.sort();
    assert_eq!(paths, [(Path::Expanded, 4), (Path::Recursive, 4)]);
    for c in series {
        assert!((c.error / 8.4742e-8 - 1.0).abs() < 1e-4, "{c:?}");
    }
    check_choice(&base, &model, 1e-6);
}

/// At 2 rad and 1e-3 the series needs order 9 (the tail of e² after order 9 is 3.4e-4,
/// after order 8 1.8e-3), while Magnus meets the tolerance on a few segments: both are
/// candidates, the cheaper by the cost model wins, and its estimate meets the tolerance.
#[test]
fn auto_for_weighs_magnus_against_the_series() {
    let base = Model::new("auto_large")
        .fields([Field::K3, Field::Phi12])
        .modes(3);
    let model = base
        .clone()
        .auto_for(1e-3, 2.0)
        .generate()
        .expect("generates");
    for c in &model.choice {
        eprintln!("{c:?}");
    }
    let paths: Vec<_> = model.choice.iter().map(|c| c.path).collect();
    assert!(
        paths.contains(&ritz_codegen::Path::Magnus),
        "{:?}",
        model.choice
    );
    let series = model
        .choice
        .iter()
        .find(|c| c.path != ritz_codegen::Path::Magnus)
        .expect("a series candidate");
    // e² − Σ_(j≤9) 2^j/j! = 3.4358e-4 ≤ 1e-3 < e² − Σ_(j≤8) 2^j/j! = 1.7545e-3 (by hand).
    assert_eq!(series.order, 9, "{series:?}");
    assert!((series.error / 3.4358e-4 - 1.0).abs() < 1e-4, "{series:?}");
    check_choice(&base, &model, 1e-3);
}

/// With dynamics only the recursive series has the directional stage: Magnus is not a
/// candidate.
#[test]
fn auto_for_with_dynamics_stays_with_the_series() {
    let model = Model::new("auto_dynamics")
        .fields([Field::K3])
        .modes(2)
        .dynamics(true)
        .auto_for(1e-3, 2.0)
        .generate()
        .expect("generates");
    assert!(
        model
            .choice
            .iter()
            .all(|c| c.path == ritz_codegen::Path::Recursive)
    );
}
