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
