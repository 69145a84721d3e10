use std::borrow::Cow;

use super::*;
use crate::Field;

const P_CHEBYSHEV: [&[f64]; 3] = [&[1.0], &[0.0, 1.0], &[0.25, 0.0, 0.75]];
const P_POWER: [&[f64]; 3] = [&[1.0], &[-1.0, 2.0], &[1.0, -6.0, 6.0]];
const P_EXACT: [&[&str]; 3] = [&["1"], &["-1", "2"], &["1", "-6", "6"]];

/// The shifted Legendre trial function `P_mode(2ξ − 1)`, `mode ≤ 2`, built by hand.
fn legendre(field: Field, mode: usize) -> Coordinate {
    Coordinate {
        field,
        mode,
        power: Cow::Borrowed(P_POWER[mode]),
        power_exact: Cow::Borrowed(P_EXACT[mode]),
        chebyshev: Cow::Borrowed(P_CHEBYSHEV[mode]),
    }
}

fn coordinates(fields: &[Field], modes: usize) -> Vec<Coordinate> {
    fields
        .iter()
        .flat_map(|&f| (0..modes).map(move |m| legendre(f, m)))
        .collect()
}

fn skew(v: Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v[2], v[1], v[2], 0.0, -v[0], -v[1], v[0], 0.0)
}

/// Power-form helpers for independent references.
fn p_eval(p: &[f64], x: f64) -> f64 {
    p.iter().rev().fold(0.0, |acc, c| acc * x + c)
}
fn p_mul(a: &[f64], b: &[f64]) -> Vec<f64> {
    let mut out = vec![0.0; a.len() + b.len() - 1];
    for (i, x) in a.iter().enumerate() {
        for (j, y) in b.iter().enumerate() {
            out[i + j] += x * y;
        }
    }
    out
}
fn p_add(a: &[f64], b: &[f64], scale: f64) -> Vec<f64> {
    let mut out = vec![0.0; a.len().max(b.len())];
    for (i, x) in a.iter().enumerate() {
        out[i] += x;
    }
    for (i, y) in b.iter().enumerate() {
        out[i] += scale * y;
    }
    out
}
fn p_int(a: &[f64]) -> Vec<f64> {
    let mut out = vec![0.0; a.len() + 1];
    for (i, x) in a.iter().enumerate() {
        out[i + 1] = x / (i + 1) as f64;
    }
    out
}
/// `Σ_i q_i P_i(2ξ − 1)` in power form.
fn p_field(q: &[f64]) -> Vec<f64> {
    q.iter()
        .enumerate()
        .fold(vec![0.0], |acc, (i, &qi)| p_add(&acc, P_POWER[i], qi))
}

/// Deterministic uniform numbers in `[−1, 1)`.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }
}

fn factorial(j: usize) -> f64 {
    (1..=j).map(|k| k as f64).product()
}

#[test]
fn planar_rotation_is_the_truncated_exponential() {
    let coords = coordinates(&[Field::K3], 3);
    for q in [[1.3, -0.6, 0.4], [3.0, 1.1, -0.7]] {
        let theta = p_int(&p_field(&q));
        for m in [1, 2, 5, 12] {
            let mut ev = GenericEvaluator::new(&coords, m).unwrap();
            let mut worst: f64 = 0.0;
            for xi in [0.0, 0.1, 0.37, 0.5, 0.83, 1.0] {
                let th = skew(Vector3::new(0.0, 0.0, p_eval(&theta, xi)));
                let pose = ev.pose(xi, &q);
                let mut sum = Matrix3::identity();
                let mut power = Matrix3::identity();
                for j in 1..=m {
                    power *= th;
                    let term = power / factorial(j);
                    worst = worst.max((ev.terms()[j - 1].0 - term).amax());
                    sum += term;
                }
                worst = worst.max((pose.rotation - sum).amax());
                assert_eq!(pose.displacement[2], 0.0);
            }
            assert!(worst < 1e-13, "q {q:?} order {m}: error {worst:e}");
        }
    }
}

#[test]
fn constant_curvature_matches_the_truncated_closed_form() {
    let coords = [legendre(Field::K3, 0)];
    for lambda in [1.0, 2.0 * std::f64::consts::PI] {
        let mut worst: f64 = 0.0;
        for m in 1..=MAX_ORDER {
            let mut ev = GenericEvaluator::new(&coords, m).unwrap();
            for xi in [1.0, 0.6] {
                let pose = ev.pose(xi, &[lambda]);
                // R e1 = Σ_j (λ s)^j / j! (cos-like, sin-like parts), integrated.
                let (mut u1, mut u2, mut c, mut s) = (0.0, 0.0, 1.0, 0.0);
                for j in 1..=m {
                    let lj = (lambda * xi).powi(j as i32) / factorial(j);
                    let sign = if (j / 2) % 2 == 0 { 1.0 } else { -1.0 };
                    if j % 2 == 0 {
                        u1 += sign * lj * xi / (j + 1) as f64;
                        c += sign * lj;
                    } else {
                        u2 += sign * lj * xi / (j + 1) as f64;
                        s += sign * lj;
                    }
                }
                let r = Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0);
                let err = (pose.displacement - Vector3::new(u1, u2, 0.0))
                    .amax()
                    .max((pose.rotation - r).amax());
                worst = worst.max(err / ev.term_magnitude());
            }
        }
        assert!(worst < 1e-15, "λ {lambda}: relative error {worst:e}");
    }
    // Order 64 at λ = 2π closes the circle.
    let mut ev = GenericEvaluator::new(&coords, 64).unwrap();
    let pose = ev.pose(1.0, &[2.0 * std::f64::consts::PI]);
    let err_u = (pose.displacement - Vector3::new(-1.0, 0.0, 0.0)).amax();
    let err_r = (pose.rotation - Matrix3::identity()).amax();
    assert!(
        err_u < 1e-12 && err_r < 1e-12,
        "circle: u {err_u:e}, R {err_r:e}"
    );
    assert!(
        ev.term_magnitude() > 100.0,
        "the partial sums cancel heavily"
    );
}

#[test]
fn shear_enters_the_displacement() {
    // φ12 constant, no curvature, order 1: u2 = φ ξ.
    let phi = 0.2;
    for coords in [
        vec![legendre(Field::Phi12, 0)],
        vec![legendre(Field::K3, 0), legendre(Field::Phi12, 0)],
    ] {
        let mut q = vec![0.0; coords.len()];
        *q.last_mut().unwrap() = phi;
        let mut ev = GenericEvaluator::new(&coords, 1).unwrap();
        for xi in [0.3, 1.0] {
            let pose = ev.pose(xi, &q);
            assert!((pose.displacement - Vector3::new(0.0, phi * xi, 0.0)).amax() < 1e-16);
            assert_eq!(pose.rotation, Matrix3::identity());
        }
    }
    // K3 and φ12 both linear: order 2 adds u1 = −∫[½θ3² + θ3 φ12] (THEORY.md).
    let coords = coordinates(&[Field::K3, Field::Phi12], 2);
    let q = [0.7, -0.4, 0.15, 0.1];
    let theta = p_int(&p_field(&q[..2]));
    let phi12 = p_field(&q[2..]);
    let u2 = p_int(&p_add(&theta, &phi12, 1.0));
    let u1 = p_int(&p_add(&p_mul(&theta, &theta), &p_mul(&theta, &phi12), 2.0));
    let mut first = GenericEvaluator::new(&coords, 1).unwrap();
    let mut second = GenericEvaluator::new(&coords, 2).unwrap();
    for xi in [0.25, 0.8, 1.0] {
        let p1 = first.pose(xi, &q);
        let p2 = second.pose(xi, &q);
        let want1 = Vector3::new(0.0, p_eval(&u2, xi), 0.0);
        let want2 = Vector3::new(-0.5 * p_eval(&u1, xi), p_eval(&u2, xi), 0.0);
        assert!(
            (p1.displacement - want1).amax() < 1e-15,
            "{p1:?} vs {want1}"
        );
        assert!(
            (p2.displacement - want2).amax() < 1e-15,
            "{p2:?} vs {want2}"
        );
        assert!(want2[0] < -1e-3, "the foreshortening is not negligible");
    }
}

#[test]
fn jacobians_match_central_differences() {
    let cases = [
        (coordinates(&Field::ALL, 2), 4),
        (coordinates(&Field::ALL, 2), 1),
        (coordinates(&[Field::K3, Field::Phi12], 3), 5),
        (coordinates(&[Field::K2, Field::Phi13], 2), 3),
    ];
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    let h = 1e-5;
    for (coords, order) in cases {
        let n = coords.len();
        let q: Vec<f64> = (0..n).map(|_| 0.3 * rng.next()).collect();
        let mut ev = GenericEvaluator::new(&coords, order).unwrap();
        let mut d_r = vec![Matrix3::zeros(); n];
        let mut d_u = vec![Vector3::zeros(); n];
        let mut worst: f64 = 0.0;
        for xi in [1.0, 0.43] {
            let pose = ev.pose_with_jacobian(xi, &q, &mut d_r, &mut d_u);
            let terms: Vec<_> = ev.terms().to_vec();
            assert_eq!(pose, ev.pose(xi, &q));
            assert_eq!(terms, ev.terms(), "pose and pose_with_jacobian agree");
            for i in 0..n {
                let mut qp = q.clone();
                qp[i] += h;
                let plus = ev.pose(xi, &qp);
                qp[i] -= 2.0 * h;
                let minus = ev.pose(xi, &qp);
                let fd_r = (plus.rotation - minus.rotation) / (2.0 * h);
                let fd_u = (plus.displacement - minus.displacement) / (2.0 * h);
                let scale = d_r[i].amax().max(d_u[i].amax());
                // At order 1, torsion has no effect (e1 × e1 = 0) and neither does
                // any mode with zero mean at the tip.
                assert!(order == 1 || scale > 1e-3, "column {i} vanishes");
                let err = (fd_r - d_r[i]).amax().max((fd_u - d_u[i]).amax()) / scale.max(1e-3);
                worst = worst.max(err);
                if !coords[i].field.is_curvature() {
                    assert_eq!(d_r[i], Matrix3::zeros());
                }
            }
        }
        assert!(
            worst < 1e-6,
            "order {order}, {n} coordinates: relative error {worst:e}"
        );
    }
}

#[test]
fn invalid_input_is_rejected() {
    let coords = [legendre(Field::K3, 0)];
    for order in [0, MAX_ORDER + 1] {
        let err = GenericEvaluator::new(&coords, order).unwrap_err();
        assert_eq!(err, GenericError::Order { order });
        assert!(
            err.to_string()
                .contains(&format!("order {order} is out of range"))
        );
        assert!(GenericKinematics::new(&coords, order).is_err());
    }
    assert_eq!(
        GenericEvaluator::new(&[], 3).unwrap_err(),
        GenericError::NoCoordinates
    );
    assert!(
        GenericError::NoCoordinates
            .to_string()
            .contains("no coordinates")
    );
    assert!(GenericEvaluator::new(&coords, MAX_ORDER).is_ok());
}

#[test]
#[should_panic(expected = "q has 1 entries, the model has 2 coordinates")]
fn wrong_number_of_coordinates_panics() {
    let coords = coordinates(&[Field::K3], 2);
    GenericEvaluator::new(&coords, 2).unwrap().pose(0.5, &[1.0]);
}

/// `R' = R K̃`, `u' = R (e1 + φ) − e1` by classical Runge–Kutta: an independent
/// reference for the full (non-commuting) case.
fn runge_kutta(q: &[f64], modes: usize, xi: f64, steps: usize) -> (Matrix3<f64>, Vector3<f64>) {
    let polys: Vec<Vec<f64>> = (0..5)
        .map(|f| p_field(&q[f * modes..(f + 1) * modes]))
        .collect();
    let rhs = |s: f64, r: &Matrix3<f64>| {
        let v = |f: usize| p_eval(&polys[f], s);
        let k = Vector3::new(v(0), v(1), v(2));
        let tangent = Vector3::new(1.0, v(3), v(4));
        (r * skew(k), r * tangent - Vector3::x())
    };
    let (mut r, mut u) = (Matrix3::identity(), Vector3::zeros());
    let h = xi / steps as f64;
    for k in 0..steps {
        let s = k as f64 * h;
        let (r1, u1) = rhs(s, &r);
        let (r2, u2) = rhs(s + 0.5 * h, &(r + 0.5 * h * r1));
        let (r3, u3) = rhs(s + 0.5 * h, &(r + 0.5 * h * r2));
        let (r4, u4) = rhs(s + h, &(r + h * r3));
        r += h / 6.0 * (r1 + 2.0 * r2 + 2.0 * r3 + r4);
        u += h / 6.0 * (u1 + 2.0 * u2 + 2.0 * u3 + u4);
    }
    (r, u)
}

#[test]
fn all_fields_high_order_is_orthogonal_and_converged() {
    let coords = coordinates(&Field::ALL, 2);
    let q = [1.0, 0.5, -1.5, 0.3, 2.0, -0.4, 0.05, -0.03, -0.04, 0.02];
    // ∫_0^1 |K| by the midpoint rule: about 3.
    let k_norm: f64 = (0..1000)
        .map(|i| {
            let s = (i as f64 + 0.5) / 1000.0;
            let k = |f: usize| p_eval(&p_field(&q[2 * f..2 * f + 2]), s);
            (k(0).powi(2) + k(1).powi(2) + k(2).powi(2)).sqrt() / 1000.0
        })
        .sum();
    assert!((2.5..3.5).contains(&k_norm), "∫|K| = {k_norm}");
    let kin = GenericKinematics::new(&coords, 30).unwrap();
    let mut ev = GenericEvaluator::new(&coords, 30).unwrap();
    for xi in [0.5, 1.0] {
        let pose = ev.pose(xi, &q);
        assert_eq!(pose, kin.at(xi, &q));
        let orth = (pose.rotation.transpose() * pose.rotation - Matrix3::identity()).amax();
        assert!(orth < 1e-12, "ξ {xi}: ‖RᵀR − I‖ = {orth:e}");
        let (r, u) = runge_kutta(&q, 2, xi, 4000);
        let err = (pose.rotation - r)
            .amax()
            .max((pose.displacement - u).amax());
        assert!(err < 1e-10, "ξ {xi}: differs from Runge–Kutta by {err:e}");
        let last = ev.terms()[29];
        assert!(last.0.amax().max(last.1.amax()) < 1e-15);
    }
    assert_eq!(kin.tip(&q), ev.pose(1.0, &q));
    assert_eq!(
        (kin.order(), kin.path(), kin.n_coordinates()),
        (30, Path::Generic, 10)
    );
    // A low order is visibly not orthogonal: the test above is not vacuous.
    let low = GenericEvaluator::new(&coords, 3).unwrap().pose(1.0, &q);
    assert!((low.rotation.transpose() * low.rotation - Matrix3::identity()).amax() > 1e-2);
}

#[test]
fn term_magnitude_sums_the_largest_entries() {
    let coords = coordinates(&[Field::K1, Field::K3, Field::Phi13], 2);
    let q = [0.4, -0.2, 1.1, 0.3, 0.05, 0.01];
    let mut ev = GenericEvaluator::new(&coords, 6).unwrap();
    let pose = ev.pose(0.7, &q);
    let sum = ev
        .terms()
        .iter()
        .fold((Matrix3::identity(), Vector3::zeros()), |(r, u), t| {
            (r + t.0, u + t.1)
        });
    assert!((sum.0 - pose.rotation).amax() < 1e-15);
    assert!((sum.1 - pose.displacement).amax() < 1e-15);
    let magnitude: f64 = 1.0
        + ev.terms()
            .iter()
            .map(|(r, u)| r.amax() + u.amax())
            .sum::<f64>();
    assert!((ev.term_magnitude() - magnitude).abs() < 1e-15);
    assert!(ev.term_magnitude() > 1.5);
}

/// The derivatives at `t = 0` of the Lagrange interpolant through `nodes`:
/// weights `(ℓ_k'(0), ℓ_k''(0))`.
fn lagrange_weights(nodes: &[f64]) -> Vec<(f64, f64)> {
    (0..nodes.len())
        .map(|k| {
            let l = (0..nodes.len())
                .filter(|&i| i != k)
                .fold(vec![1.0], |l, i| {
                    let d = nodes[k] - nodes[i];
                    p_mul(&l, &[-nodes[i] / d, 1.0 / d])
                });
            (
                l.get(1).copied().unwrap_or(0.0),
                2.0 * l.get(2).copied().unwrap_or(0.0),
            )
        })
        .collect()
}

/// Largest absolute entry of a pose.
fn pose_amax(p: &Pose) -> f64 {
    p.rotation.amax().max(p.displacement.amax())
}

/// Largest absolute difference of two poses.
fn pose_diff(a: &Pose, b: &Pose) -> f64 {
    (a.rotation - b.rotation)
        .amax()
        .max((a.displacement - b.displacement).amax())
}

/// A directional test case: coordinates, order, `q`, `v`.
type DirectionalCase = (Vec<Coordinate>, usize, Vec<f64>, Vec<f64>);

/// The cases of the directional tests.
fn directional_cases() -> Vec<DirectionalCase> {
    let mut rng = Rng(0x2545_f491_4f6c_dd1d);
    let mut cases = Vec::new();
    for (coords, order) in [
        (coordinates(&Field::ALL, 2), 1),
        (coordinates(&Field::ALL, 2), 3),
        (coordinates(&Field::ALL, 2), 6),
        (coordinates(&[Field::K3, Field::Phi12], 3), 5),
    ] {
        let n = coords.len();
        let q: Vec<f64> = (0..n).map(|_| 0.6 * rng.next()).collect();
        let v: Vec<f64> = (0..n).map(|_| 0.6 * rng.next()).collect();
        cases.push((coords, order, q, v));
    }
    cases
}

#[test]
fn directional_derivatives_are_exact_along_the_line() {
    // Along q + t v the order-m pose is a polynomial of degree ≤ m in t: its
    // derivatives at t = 0 follow exactly from m + 1 samples (Chebyshev nodes on
    // [−s, s]) by Lagrange differentiation.
    let s = 0.5;
    let mut worst = [0.0f64; 2];
    for (coords, order, q, v) in directional_cases() {
        let mut ev = GenericEvaluator::new(&coords, order).unwrap();
        let nodes: Vec<f64> = (0..=order)
            .map(|k| s * (std::f64::consts::PI * k as f64 / order as f64).cos())
            .collect();
        let weights = lagrange_weights(&nodes);
        for xi in [1.0, 0.43] {
            let [pose, d1, d2] = ev.directional(xi, &q, &v);
            assert_eq!(pose, ev.pose(xi, &q));
            let mut want = [Pose::identity(), Pose::identity()];
            for w in &mut want {
                w.rotation = Matrix3::zeros();
            }
            for (&t, &(w1, w2)) in nodes.iter().zip(&weights) {
                let x: Vec<f64> = q.iter().zip(&v).map(|(q, v)| q + t * v).collect();
                let p = ev.pose(xi, &x);
                for (want, w) in want.iter_mut().zip([w1, w2]) {
                    want.rotation += w * p.rotation;
                    want.displacement += w * p.displacement;
                }
            }
            for (k, (got, want)) in [d1, d2].iter().zip(&want).enumerate() {
                let scale = pose_amax(want);
                assert!(
                    order == 1 && k == 1 || scale > 1e-2,
                    "order {order}: D^{} is too small to test ({scale:e})",
                    k + 1
                );
                let err = pose_diff(got, want) / scale.max(1e-2);
                assert!(
                    err < 1e-10,
                    "order {order}, ξ {xi}: D^{} relative error {err:e}",
                    k + 1
                );
                worst[k] = worst[k].max(err);
            }
        }
    }
    eprintln!(
        "directional vs exact differentiation: D {:e}, D² {:e}",
        worst[0], worst[1]
    );
}

#[test]
fn directional_derivative_is_the_contracted_jacobian() {
    let mut worst: f64 = 0.0;
    for (coords, order, q, v) in directional_cases() {
        let n = coords.len();
        let mut ev = GenericEvaluator::new(&coords, order).unwrap();
        let kin = GenericKinematics::new(&coords, order).unwrap();
        let mut d_r = vec![Matrix3::zeros(); n];
        let mut d_u = vec![Vector3::zeros(); n];
        for xi in [1.0, 0.43] {
            let pose = ev.pose_with_jacobian(xi, &q, &mut d_r, &mut d_u);
            let jets = ev.directional(xi, &q, &v);
            assert_eq!(kin.directional_at(xi, &q, &v), Some(jets));
            assert_eq!(jets[0], pose);
            let mut want = Pose {
                rotation: Matrix3::zeros(),
                displacement: Vector3::zeros(),
            };
            for i in 0..n {
                want.rotation += v[i] * d_r[i];
                want.displacement += v[i] * d_u[i];
            }
            let err = pose_diff(&jets[1], &want) / pose_amax(&want);
            assert!(err < 1e-13, "order {order}, ξ {xi}: relative error {err:e}");
            worst = worst.max(err);
        }
    }
    eprintln!("directional vs contracted Jacobian: {worst:e}");
}

#[test]
fn directional_at_order_one_is_linear() {
    // R^(1) = I + R_1(q), u^(1) = u_1(q) are linear in q: D[v] is the pose of v
    // minus the identity, D²[v, v] vanishes exactly.
    let coords = coordinates(&Field::ALL, 2);
    let mut ev = GenericEvaluator::new(&coords, 1).unwrap();
    let q = [0.3, -0.2, 0.5, 0.1, -0.4, 0.2, 0.05, 0.02, -0.03, 0.01];
    let v = [-0.1, 0.4, 0.2, -0.3, 0.6, 0.1, -0.02, 0.04, 0.01, -0.05];
    for xi in [1.0, 0.43] {
        let [_, d1, d2] = ev.directional(xi, &q, &v);
        let mut want = ev.pose(xi, &v);
        want.rotation -= Matrix3::identity();
        assert!(pose_diff(&d1, &want) < 1e-16, "{d1:?} vs {want:?}");
        assert!(pose_amax(&d1) > 0.1);
        assert_eq!(d2.rotation, Matrix3::zeros());
        assert_eq!(d2.displacement, Vector3::zeros());
    }
}

#[test]
fn directional_reuses_its_buffers() {
    // The jet buffers are sized in `new` and reused: stale coefficients from a call
    // with every field active, or from a pose call, must not leak into the next.
    let coords = coordinates(&Field::ALL, 2);
    let mut ev = GenericEvaluator::new(&coords, 4).unwrap();
    let pointers = |ev: &GenericEvaluator| {
        [
            ev.jet_prev.as_ptr(),
            ev.jet_cur.as_ptr(),
            ev.fields_v.as_ptr(),
        ]
    };
    let before = {
        let mut p = pointers(&ev);
        p.sort();
        p
    };
    let q = [0.0, 0.0, 0.7, -0.3, 0.0, 0.0, 0.1, 0.0, 0.0, 0.0];
    let v = [0.0, 0.0, 0.2, 0.5, 0.0, 0.0, -0.3, 0.1, 0.0, 0.0];
    let first = ev.directional(0.8, &q, &v);
    let dense: Vec<f64> = (0..10).map(|i| 0.1 * (i as f64) - 0.45).collect();
    ev.directional(0.3, &dense, &dense);
    ev.pose(0.6, &dense);
    assert_eq!(ev.directional(0.8, &q, &v), first);
    let mut fresh = GenericEvaluator::new(&coords, 4).unwrap();
    assert_eq!(fresh.directional(0.8, &q, &v), first);
    let mut after = pointers(&ev);
    after.sort();
    assert_eq!(before, after, "the buffers were not reallocated");
}

#[test]
#[should_panic(expected = "v has 1 entries, the model has 2 coordinates")]
fn directional_with_a_wrong_direction_panics() {
    let coords = coordinates(&[Field::K3], 2);
    GenericEvaluator::new(&coords, 2)
        .unwrap()
        .directional(0.5, &[1.0, 0.0], &[1.0]);
}

#[test]
fn stations_agree_with_station_by_station_calls() {
    // One recursion for every station (the sums over j evaluated at each ξ) against
    // `pose_with_jacobian` and `directional` at each ξ, with every field active (shear
    // coordinates have no rotation slot) and at two orders; with and without the
    // Jacobian.
    let coords = coordinates(&Field::ALL, 2);
    let n = coords.len();
    let q: Vec<f64> = (0..n).map(|i| 0.35 * ((i as f64) * 1.7).sin()).collect();
    let v: Vec<f64> = (0..n)
        .map(|i| 0.6 * ((i as f64) * 0.9 + 0.4).cos())
        .collect();
    let xis = [0.0, 0.07, 0.31, 0.5, 0.82, 1.0];
    for order in [3, 7] {
        let mut ev = GenericEvaluator::new(&coords, order).unwrap();
        let basis = ev.station_basis(&xis);
        let mut poses = vec![[Pose::identity(); 3]; xis.len()];
        let mut d_rotation = vec![Matrix3::zeros(); xis.len() * n];
        let mut d_displacement = vec![Vector3::zeros(); xis.len() * n];
        ev.stations(
            &basis,
            &q,
            &v,
            &mut poses,
            &mut d_rotation,
            &mut d_displacement,
        );
        let mut worst = 0.0f64;
        for (g, &xi) in xis.iter().enumerate() {
            let want = ev.directional(xi, &q, &v);
            for k in 0..3 {
                let scale = pose_amax(&want[k]).max(1.0);
                worst = worst.max(pose_diff(&poses[g][k], &want[k]) / scale);
            }
            let mut columns_r = vec![Matrix3::zeros(); n];
            let mut columns_u = vec![Vector3::zeros(); n];
            ev.pose_with_jacobian(xi, &q, &mut columns_r, &mut columns_u);
            for i in 0..n {
                worst = worst.max((d_rotation[g * n + i] - columns_r[i]).amax());
                worst = worst.max((d_displacement[g * n + i] - columns_u[i]).amax());
            }
        }
        // The poses alone (empty Jacobian buffers): the directional pass only.
        let mut alone = vec![[Pose::identity(); 3]; xis.len()];
        ev.stations(&basis, &q, &v, &mut alone, &mut [], &mut []);
        for (g, &xi) in xis.iter().enumerate() {
            let want = ev.directional(xi, &q, &v);
            for k in 0..3 {
                let scale = pose_amax(&want[k]).max(1.0);
                worst = worst.max(pose_diff(&alone[g][k], &want[k]) / scale);
            }
        }
        eprintln!("order {order}: stations vs station by station {worst:e}");
        assert!(worst <= 2e-15, "order {order}: {worst:e}");
    }
}
