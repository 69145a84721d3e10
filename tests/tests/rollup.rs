//! The beam rolled into a closed circle (total rotation 2π): the hard case where partial
//! sums carry terms far larger than the result.

use ritz::nalgebra::{Matrix3, Vector3};
use ritz::{Path, Pose};
use ritz_tests::{exact_pose, pose_difference};
use std::f64::consts::PI;

/// Roll-up closed form (THEORY.md): constant curvature `λ`, tip
/// `u1 = sin λ/λ − 1`, `u2 = (1 − cos λ)/λ`, rotation `λ` about `e3`.
fn closed_form(lambda: f64) -> Pose {
    let (s, c) = lambda.sin_cos();
    Pose {
        rotation: Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0),
        displacement: Vector3::new(s / lambda - 1.0, (1.0 - c) / lambda, 0.0),
    }
}

#[test]
fn order_32_closes_the_circle_within_1e_10() {
    let model = ritz_catalogue::model("rollup").expect("rollup is in the catalogue");
    let variant = model.preferred_variant(32).expect("order 32 is compiled");
    // One Legendre mode: ψ_0 = 1, so K3 = q0 is constant and θ(1) = q0.
    let q = [2.0 * PI];
    let pose = variant.kinematics.tip(&q);
    let circle = closed_form(2.0 * PI);
    let error = pose_difference(&pose, &circle);
    let reference_error = pose_difference(&exact_pose(model.coordinates, &q, 1.0), &circle);
    println!(
        "rollup order 32 at 2π ({}): error {error:.3e} (exact reference {reference_error:.1e})",
        variant.path
    );
    assert!(error < 1e-10, "error {error:e}");
    assert!(reference_error < 1e-13);
    // And the truncation is visible at order 16: the test can fail.
    let low = model.preferred_variant(16).expect("order 16 is compiled");
    assert!(pose_difference(&low.kinematics.tip(&q), &circle) > 1e-4);
    assert_eq!(model.variant(Path::Expanded, 32).map(|v| v.order), Some(32));
}
