//! The `magnus` strategy (docs/MAGNUS.md) of every catalogue model against the exact
//! reference: the error falls like `N^−4` and `N^−6` in the number of segments, the
//! Jacobians match central differences, `q = 0` is exactly the undeformed pose, and a
//! field of several turns stays finite and accurate on 8 segments.

use ritz::nalgebra::{Matrix3, Vector3};
use ritz::{Kinematics, ModelInfo, Path, Pose};
use ritz_tests::{
    exact_pose, log_log_slope, orthogonality_defect, pose_difference, random_direction, rng,
    scaled, total_rotation,
};

/// The segments of the catalogue's Magnus variants (spatial: 1 only).
const SEGMENTS: [usize; 2] = [1, 8];

/// The segments of `magnus_fixture`, for the convergence slope.
const CONVERGENCE: [usize; 4] = [1, 2, 4, 8];

fn pose_at(kinematics: &dyn Kinematics, xi: f64, q: &[f64]) -> Pose {
    if xi == 1.0 {
        kinematics.tip(q)
    } else {
        kinematics.at(xi, q)
    }
}

fn magnus(model: &ModelInfo, order: usize, segments: usize) -> &'static dyn Kinematics {
    let variant = model
        .magnus(order, segments)
        .unwrap_or_else(|| panic!("{}: no Magnus {order} on {segments}", model.name));
    assert_eq!(variant.path, Path::Magnus);
    assert_eq!(variant.segments, Some(segments));
    assert_eq!(variant.kinematics.path(), Path::Magnus);
    assert_eq!(variant.kinematics.order(), order);
    variant.kinematics
}

#[test]
fn every_model_compiles_orders_4_and_6_on_1_and_8_segments() {
    for model in ritz_catalogue::catalogue() {
        assert_eq!(model.orders(Path::Magnus), vec![4, 6], "{}", model.name);
        // spatial keeps one segment: on eight its Jacobians alone take 3 MB.
        let segments = if model.name == "spatial" {
            &[1][..]
        } else {
            &SEGMENTS
        };
        for order in [4, 6] {
            assert_eq!(model.segments(order), segments, "{}", model.name);
        }
        // The series variants are unchanged: no Magnus variant among them.
        assert!(model.variants.iter().all(|v| v.path != Path::Magnus));
        assert!(model.magnus.iter().all(|v| v.operations.tip > 0));
    }
}

/// Error against the exact reference on `N = 1, 2, 4, 8` segments (`CONVERGENCE`); the slope of the last
/// three (the asymptotic range) and the errors.
fn convergence(model: &ModelInfo, order: usize, q: &[f64], xi: f64) -> (f64, Vec<f64>) {
    let reference = exact_pose(model.coordinates, q, xi);
    let errors: Vec<f64> = CONVERGENCE
        .iter()
        .map(|&n| pose_difference(&pose_at(magnus(model, order, n), xi, q), &reference))
        .collect();
    let points: Vec<(f64, f64)> = CONVERGENCE[1..]
        .iter()
        .zip(&errors[1..])
        .map(|(&n, &e)| (n as f64, e))
        .collect();
    (-log_log_slope(&points), errors)
}

#[test]
fn error_falls_like_n_to_the_minus_order() {
    // Moderate amplitude: ∫|K| = 2 rad, errors well above rounding at N = 8. On the test
    // fixture with 1, 2, 4 and 8 segments (the catalogue keeps 1 and 8); the roll-up's
    // one field is constant, where Magnus is exact at any N (tested below).
    let mut failures = Vec::new();
    for model in [&ritz_tests::built::magnus_fixture::MODEL] {
        for order in [4, 6] {
            for (case, xi) in [(0u64, 1.0), (1, 0.7)] {
                let mut rng = rng(4000 + 10 * order as u64 + case);
                let direction = random_direction(&mut rng, model.coordinates);
                let q = scaled(&direction, 2.0);
                let (slope, errors) = convergence(model, order, &q, xi);
                eprintln!(
                    "{} magnus {order} ξ = {xi}: errors {:?}, slope {slope:.2}",
                    model.name,
                    errors
                        .iter()
                        .map(|e| format!("{e:.2e}"))
                        .collect::<Vec<_>>()
                );
                let expected = order as f64;
                if (slope - expected).abs() > 0.5 || errors.windows(2).any(|w| w[1] >= w[0]) {
                    failures.push(format!(
                        "{} order {order} ξ = {xi}: slope {slope:.2}",
                        model.name
                    ));
                }
            }
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}

#[test]
fn zero_strain_is_exactly_the_undeformed_pose() {
    for model in ritz_catalogue::catalogue() {
        let n = model.coordinates.len();
        let q = vec![0.0; n];
        for variant in model.magnus {
            let k = variant.kinematics;
            let mut dr = vec![Matrix3::zeros(); n];
            let mut du = vec![Vector3::zeros(); n];
            for xi in [1.0, 0.37, 0.0] {
                let poses = [
                    pose_at(k, xi, &q),
                    if xi == 1.0 {
                        k.tip_jacobian(&q, &mut dr, &mut du)
                    } else {
                        k.jacobian_at(xi, &q, &mut dr, &mut du)
                    },
                ];
                for pose in poses {
                    assert_eq!(pose.rotation, Matrix3::identity(), "{}", model.name);
                    assert_eq!(pose.displacement, Vector3::zeros(), "{}", model.name);
                }
                assert!(
                    dr.iter()
                        .chain(&dr)
                        .all(|m| m.iter().all(|v| v.is_finite()))
                );
                assert!(du.iter().all(|v| v.iter().all(|x| x.is_finite())));
            }
        }
    }
}

#[test]
fn jacobians_match_central_differences() {
    let mut worst: f64 = 0.0;
    for model in ritz_catalogue::catalogue() {
        let n = model.coordinates.len();
        for variant in model.magnus {
            let k = variant.kinematics;
            let mut rng = rng(5000 + 100 * variant.order as u64 + variant.segments.unwrap() as u64);
            // Moderate strains, and one small enough for the series branch of exp.
            for amplitude in [1.5, 1e-3] {
                let q = scaled(&random_direction(&mut rng, model.coordinates), amplitude);
                for xi in [1.0, 0.6] {
                    let mut dr = vec![Matrix3::zeros(); n];
                    let mut du = vec![Vector3::zeros(); n];
                    let pose = if xi == 1.0 {
                        k.tip_jacobian(&q, &mut dr, &mut du)
                    } else {
                        k.jacobian_at(xi, &q, &mut dr, &mut du)
                    };
                    let plain = pose_at(k, xi, &q);
                    assert!(pose_difference(&pose, &plain) < 1e-15, "{}", model.name);
                    for i in 0..n {
                        let h = 1e-6;
                        let mut plus = q.clone();
                        let mut minus = q.clone();
                        plus[i] += h;
                        minus[i] -= h;
                        let (p, m) = (pose_at(k, xi, &plus), pose_at(k, xi, &minus));
                        let fd_r = (p.rotation - m.rotation) / (2.0 * h);
                        let fd_u = (p.displacement - m.displacement) / (2.0 * h);
                        let error = (fd_r - dr[i]).amax().max((fd_u - du[i]).amax());
                        worst = worst.max(error);
                        assert!(
                            error < 1e-8,
                            "{} magnus {} on {}, ξ = {xi}, amplitude {amplitude}: column {i} \
                             differs from central differences by {error:e}",
                            model.name,
                            variant.order,
                            variant.segments.unwrap()
                        );
                    }
                }
            }
        }
    }
    eprintln!("Jacobians: worst difference from central differences {worst:.1e}");
}

#[test]
fn several_turns_stay_finite_and_accurate_on_8_segments() {
    // ∫|K| = 2π and 4π (one and two turns) along a random direction, on 8 segments. The
    // rotation and the displacement are checked apart, each against about 3 times its
    // measured error (docs/MAGNUS.md): entries of R are at most 1 while |u| is 3 to 9
    // here, so a common tolerance sized for u would not see R. The planar rotation is
    // about e3 alone: its exponents commute and Gauss quadrature of the polynomial K3 is
    // exact, so R is exact to rounding (measured ≤ 5e-15; tolerance 5e-14, 225 ε) at
    // any amplitude, while u carries the method's error. The planar direction
    // concentrates its curvature (peaks of several times the mean), so it is the harder
    // case for u: at 4π on 8 segments Magnus is at the edge of its range (u off by 0.19
    // and 0.12 of |u| = 8.8). The series strategies are outside their range here: the
    // highest compiled order is far worse. R stays orthogonal to rounding throughout.
    use std::f64::consts::PI;
    // (model, ∫|K|, [(R, u) tolerance of order 4, of order 6]); measured (R, u):
    // planar 2π (3.8e-15, 9.8e-3), (3.3e-15, 2.8e-3); 4π (2.0e-15, 0.188), (3.0e-15, 0.120);
    // (spatial keeps one segment in the catalogue: its 8-segment cases went with it.)
    type Tolerances = [(f64, f64); 2];
    let tolerances: [(&str, f64, Tolerances); 2] = [
        ("planar", 2.0 * PI, [(5e-14, 3e-2), (5e-14, 9e-3)]),
        ("planar", 4.0 * PI, [(5e-14, 0.6), (5e-14, 0.36)]),
    ];
    for (name, theta, [tolerance4, tolerance6]) in tolerances {
        let model = ritz_catalogue::model(name).expect("catalogue model");
        let mut rng = rng(6000);
        let direction = random_direction(&mut rng, model.coordinates);
        let q = scaled(&direction, theta);
        assert!((total_rotation(model.coordinates, &q) - theta).abs() < 1e-6 * theta);
        let reference = exact_pose(model.coordinates, &q, 1.0);
        let series = model.variants.last().expect("a series variant");
        let series_error = pose_difference(&series.kinematics.tip(&q), &reference);
        for (order, (r_tolerance, u_tolerance)) in [(4, tolerance4), (6, tolerance6)] {
            let pose = magnus(model, order, 8).tip(&q);
            assert!(pose.is_finite(), "{name}");
            let r_error = (pose.rotation - reference.rotation).abs().max();
            let u_error = (pose.displacement - reference.displacement).abs().max();
            let error = pose_difference(&pose, &reference);
            let defect = orthogonality_defect(&pose.rotation);
            eprintln!(
                "{name} ∫|K| = {theta:.2}: magnus {order} on 8 error R {r_error:.2e}, u \
                 {u_error:.2e} (|u| = {:.2}), |RᵀR − I| {defect:.1e}; {} {} error \
                 {series_error:.2e}",
                reference.displacement.norm(),
                series.path,
                series.order
            );
            assert!(
                r_error < r_tolerance,
                "{name} θ = {theta}, magnus {order}: R error {r_error:e}"
            );
            assert!(
                u_error < u_tolerance,
                "{name} θ = {theta}, magnus {order}: u error {u_error:e}"
            );
            assert!(error < series_error / 10.0, "{name} θ = {theta}: {error:e}");
            assert!(defect < 1e-13, "{name}: |RᵀR − I| {defect:e}");
        }
    }
    // The roll-up (constant curvature) is exact at any amplitude.
    let rollup = ritz_catalogue::model("rollup").expect("rollup");
    let q = [4.0 * PI];
    let reference = exact_pose(rollup.coordinates, &q, 1.0);
    for variant in rollup.magnus {
        let error = pose_difference(&variant.kinematics.tip(&q), &reference);
        assert!(error < 1e-13, "rollup: error {error:e}");
    }
}

#[test]
fn roll_up_is_exact_for_constant_curvature() {
    // Constant K3 = λ: every Gauss point sees the same twist, the commutators vanish and
    // one exponential is exact, at any N.
    let rollup = ritz_catalogue::model("rollup").expect("rollup");
    for lambda in [0.0, 1e-9, 0.5, 2.0 * std::f64::consts::PI] {
        let l2 = lambda * lambda;
        let expected_u = if lambda < 1e-3 {
            // sin λ/λ − 1 and (1 − cos λ)/λ by their series (no cancellation).
            Vector3::new(
                -l2 / 6.0 * (1.0 - l2 / 20.0),
                lambda / 2.0 * (1.0 - l2 / 12.0),
                0.0,
            )
        } else {
            Vector3::new(
                lambda.sin() / lambda - 1.0,
                (1.0 - lambda.cos()) / lambda,
                0.0,
            )
        };
        for variant in rollup.magnus {
            let pose = variant.kinematics.tip(&[lambda]);
            let error = (pose.displacement - expected_u).amax();
            let (s, c) = lambda.sin_cos();
            let rotation = Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0);
            let r_error = (pose.rotation - rotation).amax();
            assert!(
                error < 1e-14 && r_error < 1e-14,
                "λ = {lambda}: {error:e} {r_error:e}"
            );
        }
    }
}
