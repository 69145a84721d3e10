//! The power form of the recursion (`ritz_codegen::power`) against the runtime's generic
//! evaluator (shifted-Chebyshev loops, Jacobians by differentiating the recursion): pose
//! and Jacobian at the tip and at general `ξ`, for every order and several field sets.

use ritz::reference::generic::GenericKinematics;
use ritz::{Basis, Field, FieldSpec, Kinematics};
use ritz_codegen::power;
use ritz_codegen::program::Program;
use ritz_codegen::series;
use ritz_codegen::strategy::{Outputs, PoseNodes, Station};

/// A reproducible sequence in `[−1, 1)` (64-bit LCG, top bits).
struct Lcg(u64);

impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    }
}

fn specs(fields: &[Field], basis: Basis, modes: usize) -> Vec<FieldSpec> {
    fields
        .iter()
        .map(|&field| FieldSpec {
            field,
            basis,
            modes,
        })
        .collect()
}

fn values(pose: &PoseNodes, v: &[f64]) -> Vec<f64> {
    pose.all().iter().map(|id| v[id.0 as usize]).collect()
}

fn flat(pose: &ritz::Pose) -> Vec<f64> {
    let mut out: Vec<f64> = (0..9).map(|k| pose.rotation[(k / 3, k % 3)]).collect();
    out.extend(pose.displacement.iter());
    out
}

fn assert_close(what: &str, got: &[f64], want: &[f64], tolerance: f64) {
    for (k, (g, w)) in got.iter().zip(want).enumerate() {
        assert!(
            (g - w).abs() <= tolerance * (1.0 + w.abs()),
            "{what}, output {k}: power {g:e}, generic {w:e}"
        );
    }
}

fn check(fields: &[FieldSpec], orders: std::ops::RangeInclusive<usize>, amplitude: f64) {
    let coordinates = series::coordinates(fields);
    assert!(power::applies(&coordinates, *orders.start()), "{fields:?}");
    let runtime = series::runtime_coordinates(fields);
    let n = coordinates.len();
    let mut rng = Lcg(n as u64 * 7919 + 17);
    for order in orders {
        let generic = GenericKinematics::new(&runtime, order).expect("generic");
        for station in [Station::Tip, Station::General] {
            let mut p = Program::new();
            let Outputs { pose, jacobian } =
                power::recursive_power(&mut p, &coordinates, order, station, true);
            assert_eq!(jacobian.len(), n);
            for sample in 0..8 {
                let q: Vec<f64> = (0..n).map(|_| amplitude * rng.next()).collect();
                let xi = match station {
                    Station::Tip => 1.0,
                    Station::General => 0.5 + 0.45 * rng.next(),
                };
                let v = p.evaluate(xi, &q);
                let mut d_rotation = vec![ritz::nalgebra::Matrix3::zeros(); n];
                let mut d_displacement = vec![ritz::nalgebra::Vector3::zeros(); n];
                let want = generic.jacobian_at(xi, &q, &mut d_rotation, &mut d_displacement);
                let what = format!("{fields:?} order {order} {station:?} sample {sample}");
                assert_close(&what, &values(&pose, &v), &flat(&want), 1e-13);
                for i in 0..n {
                    let column = ritz::Pose {
                        rotation: d_rotation[i],
                        displacement: d_displacement[i],
                    };
                    assert_close(
                        &format!("{what} ∂/∂q{i}"),
                        &values(&jacobian[i], &v),
                        &flat(&column),
                        1e-12,
                    );
                }
            }
        }
    }
}

#[test]
fn spatial_two_legendre_modes_matches_generic() {
    check(&specs(&Field::ALL, Basis::Legendre, 2), 1..=7, 0.6);
}

#[test]
fn monomial_and_single_mode_fields_match_generic() {
    check(&specs(&Field::ALL, Basis::Monomial, 2), 1..=5, 0.6);
    check(&specs(&Field::ALL, Basis::Legendre, 1), 1..=8, 0.8);
    check(
        &specs(&[Field::K3, Field::Phi12], Basis::Legendre, 2),
        1..=8,
        0.8,
    );
    check(
        &specs(&[Field::K1, Field::K2], Basis::Legendre, 2),
        1..=6,
        0.8,
    );
}

#[test]
fn shear_only_models_have_identity_rotation() {
    check(&specs(&[Field::Phi13], Basis::Legendre, 2), 1..=3, 0.5);
}

#[test]
fn applies_only_to_linear_trial_functions_and_orders_whose_rounding_fits() {
    let three = series::coordinates(&specs(&[Field::K3], Basis::Legendre, 3));
    assert!(!power::applies(&three, 2));
    // One clamped–free mode is `(1 − ξ) P_0^(2,0) = 1 − ξ`: linear, so the power form
    // applies (ρ = 5 for a non-constant linear field; at order 2 the truncation bound
    // stays ≤ 1 up to θ ≈ 1.5, where the power form's rounding (5·7.5 + 16) ε e^7.5 ≈
    // 2e-11 is far below a tenth of the bound, 0.09; at small θ it is about 16ε, below
    // ten times the Chebyshev form's 16ε). Two modes add `(1 − ξ)(4ξ − 1)` (up to scale): quadratic,
    // so it does not, at any order.
    let clamped = series::coordinates(&specs(&[Field::K3], Basis::ClampedFree, 1));
    assert!(power::applies(&clamped, 2));
    let clamped_two = series::coordinates(&specs(&[Field::K3], Basis::ClampedFree, 2));
    assert!((1..=8).all(|m| !power::applies(&clamped_two, m)));
    // The catalogue's spatial model: ρ = 5√3, the power form to order 6 and not beyond.
    let spatial = series::coordinates(&specs(&Field::ALL, Basis::Legendre, 2));
    assert!((power::majorant_ratio(&spatial) - 5.0 * 3f64.sqrt()).abs() < 1e-12);
    assert!((1..=6).all(|m| power::applies(&spatial, m)));
    assert!(!power::applies(&spatial, 7));
    // One constant field (roll-up): ρ = 1, the rounding of the Chebyshev form.
    let rollup = series::coordinates(&specs(&[Field::K3], Basis::Legendre, 1));
    assert_eq!(power::majorant_ratio(&rollup), 1.0);
    assert!((1..=64).all(|m| power::applies(&rollup, m)));
}
