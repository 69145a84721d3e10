//! `Model::order_for`: the order from a tolerance and the largest expected `∫|K|`.

use ritz_codegen::{CodegenError, Field, Model};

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
    let model = Model::new("auto_small")
        .fields([Field::K3, Field::Phi12])
        .modes(3)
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
        "Σ_(j>4) 0.1^j/j! = 8.5e-8 ≤ 1e-6 < 2.5e-6 (m = 3)"
    );
    assert!(model.choice.windows(2).all(|w| w[0].cost <= w[1].cost));
    assert!(model.choice.iter().all(|c| c.error <= 1e-6));
    assert_eq!(model.variants.len(), 1);
}

/// At 2 rad and 1e-3 the series needs order 9 (the tail of e² after order 9 is 3.4e-4,
/// after order 8 1.8e-3), while Magnus meets the tolerance on a few segments: both are
/// candidates, the cheaper by the cost model wins, and its estimate meets the tolerance.
#[test]
fn auto_for_weighs_magnus_against_the_series() {
    let model = Model::new("auto_large")
        .fields([Field::K3, Field::Phi12])
        .modes(3)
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
    assert_eq!(
        series.order,
        ritz::reference::truncation::order_for(1e-3, 2.0).unwrap()
    );
    let chosen = &model.choice[0];
    assert!(chosen.error <= 1e-3);
    assert!(model.choice.iter().all(|c| chosen.cost <= c.cost));
    let v = &model.variants[0];
    assert_eq!(
        (v.path, v.order, v.segments),
        (chosen.path, chosen.order, chosen.segments)
    );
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
