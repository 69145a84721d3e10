//! The model that `ritz-tests`' build script generates with the builder (a clamped–free
//! basis for K3, Legendre for phi12) agrees with the generic evaluator.

use ritz::reference::generic::GenericEvaluator;
use ritz::{Basis, Field};
use ritz_tests::{EPSILON, pose_difference, random_direction, rng};

#[test]
fn build_script_model_matches_the_generic_evaluator() {
    let model = &ritz_tests::built::demo_arm::MODEL;
    assert_eq!(
        model
            .fields
            .iter()
            .map(|f| (f.field, f.basis, f.modes))
            .collect::<Vec<_>>(),
        vec![
            (Field::K3, Basis::ClampedFree, 3),
            (Field::Phi12, Basis::Legendre, 2)
        ]
    );
    assert_eq!(model.all_orders(), vec![2, 3]);
    // The clamped–free trial functions vanish at the free end.
    for c in model.coordinates.iter().filter(|c| c.field == Field::K3) {
        assert!(c.trial(1.0).abs() < 1e-15);
    }
    for order in model.all_orders() {
        let variant = model.preferred_variant(order).expect("compiled");
        let mut generic = GenericEvaluator::new(model.coordinates, order).expect("in range");
        let q = random_direction(&mut rng(3), model.coordinates);
        let difference = pose_difference(&variant.kinematics.at(0.4, &q), &generic.pose(0.4, &q));
        assert!(
            difference < 32.0 * EPSILON * generic.term_magnitude(),
            "order {order}: {difference:e}"
        );
    }
}

/// `OrderN` names the builder's preferred variant at order `N`, whichever strategy won
/// (README.md: `arm::Order3::tip(&q)`); `Chosen` exists only with `auto_for`.
#[test]
fn order_aliases_name_the_preferred_variants() {
    use ritz::Kinematics;
    use ritz_tests::built::demo_arm;
    let aliases: [(usize, &dyn Kinematics); 2] = [
        (2, &demo_arm::Order2::default()),
        (3, &demo_arm::Order3::default()),
    ];
    for (order, kinematics) in aliases {
        let preferred = demo_arm::MODEL.preferred_variant(order).expect("compiled");
        assert_eq!(kinematics.order(), order);
        assert_eq!(kinematics.path(), preferred.kinematics.path());
    }
    let q = [0.01; demo_arm::N];
    let direct = demo_arm::Order3::tip(&q);
    let dynamic = demo_arm::MODEL
        .preferred_variant(3)
        .expect("compiled")
        .kinematics
        .tip(&q);
    assert_eq!(direct.rotation, dynamic.rotation);
    assert_eq!(direct.displacement, dynamic.displacement);
}
