//! Shared helpers of the ritz test suite: deterministic random strain fields, pose
//! comparisons and the exact reference for catalogue models.

/// The models this crate's build script generates with the `ritz_codegen::Model`
/// builder, pulled in with `ritz::include_model!` as a user's crate would: `demo_arm`
/// `magnus_fixture` and `general_base_fixture`.
pub mod built {
    ritz::include_model!("demo_arm");
    ritz::include_model!("magnus_fixture");
    ritz::include_model!("general_base_fixture");
}

use rand::rngs::ChaCha8Rng;
use rand::{RngExt, SeedableRng};
use ritz::nalgebra::{DVector, Matrix3};
use ritz::reference::exact::{self, RitzField};
use ritz::{Coordinate, Pose};

/// `demo_arm`'s compiled kinematics at `order` (recursive).
pub fn demo_arm_compiled(order: usize) -> &'static (dyn ritz::Kinematics + Sync) {
    built::demo_arm::MODEL
        .variant(ritz::Path::Recursive, order)
        .unwrap_or_else(|| panic!("demo_arm has no order {order}"))
        .kinematics
}

/// The generic evaluator on `demo_arm`'s coordinates at `order`.
pub fn demo_arm_generic(order: usize) -> Box<ritz::reference::generic::GenericKinematics> {
    Box::new(
        ritz::reference::generic::GenericKinematics::new(built::demo_arm::MODEL.coordinates, order)
            .expect("order in range"),
    )
}

/// `f64` machine epsilon.
pub const EPSILON: f64 = f64::EPSILON;

/// A deterministic generator for test case `seed`.
pub fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

/// A random direction in coordinate space, entries uniform in `[−1, 1]`, scaled so that
/// the total rotation `∫_0^1 |K| dξ` is 1 (or, without curvature, the largest entry).
pub fn random_direction(rng: &mut ChaCha8Rng, coordinates: &[Coordinate]) -> Vec<f64> {
    let q: Vec<f64> = coordinates
        .iter()
        .map(|_| rng.random_range(-1.0..1.0))
        .collect();
    let theta = total_rotation(coordinates, &q);
    let scale = if theta > 0.0 {
        theta
    } else {
        q.iter().fold(0.0f64, |m, v| m.max(v.abs()))
    };
    q.iter().map(|v| v / scale).collect()
}

/// `∫_0^1 |K(ξ)| dξ` by a 64-point midpoint rule (accurate enough to scale fields).
pub fn total_rotation(coordinates: &[Coordinate], q: &[f64]) -> f64 {
    let field = RitzField { coordinates, q };
    let n = 64;
    (0..n)
        .map(|i| {
            let xi = (i as f64 + 0.5) / n as f64;
            ritz::reference::exact::StrainField::strain(&field, xi)
                .curvature
                .norm()
        })
        .sum::<f64>()
        / n as f64
}

/// `s · q`.
pub fn scaled(q: &[f64], s: f64) -> Vec<f64> {
    q.iter().map(|v| v * s).collect()
}

/// The exact reference pose of a Ritz field at `ξ`.
pub fn exact_pose(coordinates: &[Coordinate], q: &[f64], xi: f64) -> Pose {
    exact::pose(&RitzField { coordinates, q }, xi).pose
}

/// Largest entrywise difference of two poses.
pub fn pose_difference(a: &Pose, b: &Pose) -> f64 {
    let r = (a.rotation - b.rotation).abs().max();
    let u = (a.displacement - b.displacement).abs().max();
    r.max(u)
}

/// `‖RᵀR − I‖` (largest entry).
pub fn orthogonality_defect(r: &Matrix3<f64>) -> f64 {
    (r.transpose() * r - Matrix3::identity()).abs().max()
}

/// Least-squares slope of `log y` against `log x`.
pub fn log_log_slope(points: &[(f64, f64)]) -> f64 {
    let n = points.len() as f64;
    let (sx, sy) = points
        .iter()
        .fold((0.0, 0.0), |(a, b), (x, y)| (a + x.ln(), b + y.ln()));
    let (mx, my) = (sx / n, sy / n);
    let (num, den) = points.iter().fold((0.0, 0.0), |(a, b), (x, y)| {
        let dx = x.ln() - mx;
        (a + dx * (y.ln() - my), b + dx * dx)
    });
    num / den
}
pub mod elastica_chain;
pub mod spin_up_chain;
pub mod spin_up_reference;
pub mod timoshenko;

// Exact references for the hard cases (`hard_cases.rs`, `conditioning.rs`,
// `algebra_props.rs`): the truncated series at an exact input, an interpreter of the
// generator's straight-line programs, and the bounds of THEORY.md.

use ritz_codegen::program::{Node, NodeId, Program};
use ritz_codegen::rational::{Rational, int, to_f64};
use ritz_codegen::series::CoordinateSpec;
use ritz_codegen::xipoly::XiPoly;

/// The exact value of a finite `f64` as a rational.
pub fn rational(x: f64) -> Rational {
    Rational::from_float(x).expect("a finite f64")
}

/// `|r|` as the nearest `f64`.
pub fn abs_f64(r: &Rational) -> f64 {
    to_f64(r).abs()
}

/// `|x − r|` for an `f64` `x` and an exact `r`, rounded once.
pub fn distance(x: f64, r: &Rational) -> f64 {
    abs_f64(&(rational(x) - r))
}

/// The terms `R_j(ξ)`, `u_j(ξ)` (`j = 0..=m`, `R_0 = I`, `u_0 = 0`) of the truncated
/// series, exactly, for the `f64` input `q` and station `ξ` taken as exact rationals.
#[derive(Clone, Debug)]
pub struct ExactTerms {
    /// `R_j(ξ)`, entry `j` is order `j`.
    pub rotation: Vec<[[Rational; 3]; 3]>,
    /// `u_j(ξ)`.
    pub displacement: Vec<[Rational; 3]>,
}

impl ExactTerms {
    /// `R^(m)`, `u^(m)` for `m ≤` the order computed: the partial sums, exact.
    pub fn partial_sum(&self, m: usize) -> ([[Rational; 3]; 3], [Rational; 3]) {
        let mut r: [[Rational; 3]; 3] = std::array::from_fn(|_| std::array::from_fn(|_| int(0)));
        let mut u: [Rational; 3] = std::array::from_fn(|_| int(0));
        for (rj, uj) in self.rotation.iter().zip(&self.displacement).take(m + 1) {
            for ((row, term_row), (ua, term_u)) in r.iter_mut().zip(rj).zip(u.iter_mut().zip(uj)) {
                for (entry, term) in row.iter_mut().zip(term_row) {
                    *entry += term;
                }
                *ua += term_u;
            }
        }
        (r, u)
    }

    /// Largest absolute entry of `(R_j, u_j)`: `max |R_j| + max |u_j|` (the runtime's
    /// `term_magnitude` summand), rounded.
    pub fn term_norm(&self, j: usize) -> f64 {
        let r = self.rotation[j]
            .iter()
            .flatten()
            .map(abs_f64)
            .fold(0.0, f64::max);
        let u = self.displacement[j].iter().map(abs_f64).fold(0.0, f64::max);
        r + u
    }

    /// `Σ_{j=0..=m} (max |R_j| + max |u_j|)`: the scale of the rounding error of the partial sums.
    pub fn magnitude(&self, m: usize) -> f64 {
        (0..=m).map(|j| self.term_norm(j)).sum()
    }

    /// Largest entrywise `|computed − S_m|` against the exact partial sum `S_m`.
    pub fn rounding_error(&self, m: usize, computed: &Pose) -> f64 {
        let (r, u) = self.partial_sum(m);
        let mut e = 0.0f64;
        for (a, (row, ua)) in r.iter().zip(&u).enumerate() {
            for (b, entry) in row.iter().enumerate() {
                e = e.max(distance(computed.rotation[(a, b)], entry));
            }
            e = e.max(distance(computed.displacement[a], ua));
        }
        e
    }

    /// `S_m` rounded to `f64`.
    pub fn partial_sum_f64(&self, m: usize) -> Pose {
        let (r, u) = self.partial_sum(m);
        Pose {
            rotation: Matrix3::from_fn(|a, b| to_f64(&r[a][b])),
            displacement: ritz::nalgebra::Vector3::from_fn(|a, _| to_f64(&u[a])),
        }
    }
}

/// The recursion `R_j = ∫_0^ξ R_{j−1} K̃`, `u_j = ∫_0^ξ (R_j e1 + R_{j−1} φ)` (THEORY.md
/// [3.19], [3.29]–[3.30]) on exact `ξ`-polynomials, with the fields
/// `f = Σ_{i ∈ f} q_i ψ_i` formed from the exact trial functions and the exact value of
/// each `q_i`; every term is then evaluated at the exact `ξ`. Written here from THEORY.md,
/// independently of `ritz_codegen::series` and of the runtime.
pub fn exact_terms(coordinates: &[CoordinateSpec], q: &[f64], xi: f64, order: usize) -> ExactTerms {
    use ritz::Field;
    assert_eq!(coordinates.len(), q.len());
    let field = |f: Field| {
        coordinates
            .iter()
            .zip(q)
            .filter(|(c, _)| c.field == f)
            .fold(XiPoly::zero(), |acc, (c, &v)| {
                &acc + &c.trial.scale(&rational(v))
            })
    };
    let (k1, k2, k3) = (field(Field::K1), field(Field::K2), field(Field::K3));
    let (p12, p13) = (field(Field::Phi12), field(Field::Phi13));
    let zero = XiPoly::zero();
    // K̃ = [[0, −K3, K2], [K3, 0, −K1], [−K2, K1, 0]].
    let k_skew = [
        [zero.clone(), -&k3, k2.clone()],
        [k3.clone(), zero.clone(), -&k1],
        [-&k2, k1.clone(), zero.clone()],
    ];
    let x = rational(xi);
    let at = |p: &XiPoly| if xi == 1.0 { p.at_tip() } else { p.eval(&x) };
    let mut previous: [[XiPoly; 3]; 3] = std::array::from_fn(|a| {
        std::array::from_fn(|b| {
            if a == b {
                XiPoly::one()
            } else {
                XiPoly::zero()
            }
        })
    });
    let mut terms = ExactTerms {
        rotation: vec![std::array::from_fn(|a| {
            std::array::from_fn(|b| int(i64::from(a == b)))
        })],
        displacement: vec![std::array::from_fn(|_| int(0))],
    };
    for _ in 1..=order {
        let current: [[XiPoly; 3]; 3] = std::array::from_fn(|a| {
            std::array::from_fn(|b| {
                (0..3)
                    .fold(XiPoly::zero(), |acc, c| {
                        &acc + &(&previous[a][c] * &k_skew[c][b])
                    })
                    .integral()
            })
        });
        let u: [XiPoly; 3] = std::array::from_fn(|a| {
            (&(&current[a][0] + &(&previous[a][1] * &p12)) + &(&previous[a][2] * &p13)).integral()
        });
        terms.rotation.push(std::array::from_fn(|a| {
            std::array::from_fn(|b| at(&current[a][b]))
        }));
        terms.displacement.push(std::array::from_fn(|a| at(&u[a])));
        previous = current;
    }
    terms
}

/// Values of every node of a straight-line program in `f64`, each exact constant
/// rounded once (`to_f64`, as the emitter writes it), `Coordinate(i)` read from
/// `inputs[i]`: the arithmetic of the emitted function, operation for operation.
pub fn interpret(program: &Program, inputs: &[f64], xi: f64) -> Vec<f64> {
    let mut v: Vec<f64> = Vec::with_capacity(program.len());
    for i in 0..program.len() {
        let value = match program.node(NodeId(i as u32)) {
            Node::Coordinate(k) => inputs[*k],
            Node::Xi => xi,
            Node::Const(c) => to_f64(c),
            Node::Add(a, b) => v[a.0 as usize] + v[b.0 as usize],
            Node::Sub(a, b) => v[a.0 as usize] - v[b.0 as usize],
            Node::Mul(a, b) => v[a.0 as usize] * v[b.0 as usize],
            Node::Neg(a) => -v[a.0 as usize],
            Node::Call(f, a) => f.evaluate(v[a.0 as usize]),
        };
        v.push(value);
    }
    v
}

/// The pose read from interpreted node values.
pub fn pose_of(values: &[f64], nodes: &ritz_codegen::strategy::PoseNodes) -> Pose {
    let at = |id: NodeId| values[id.0 as usize];
    Pose {
        rotation: Matrix3::from_fn(|a, b| at(nodes.rotation[a][b])),
        displacement: ritz::nalgebra::Vector3::from_fn(|a, _| at(nodes.displacement[a])),
    }
}

/// `true` when `r` rounds to `x` correctly: `|r − x| ≤ |r − y|` for both neighbours `y`
/// of `x` (computed in rationals, independently of `to_f64`), ties to the even mantissa.
pub fn correctly_rounded(r: &Rational, x: f64) -> bool {
    if !x.is_finite() {
        return false;
    }
    let d = (rational(x) - r).abs_sub_free();
    [x.next_down(), x.next_up()].iter().all(|&y| {
        if !y.is_finite() {
            return true;
        }
        let e = (rational(y) - r).abs_sub_free();
        d < e || (d == e && x.to_bits() & 1 == 0)
    })
}

/// `|r|` without the `Signed` trait in scope.
trait AbsSubFree {
    fn abs_sub_free(self) -> Rational;
}

impl AbsSubFree for Rational {
    fn abs_sub_free(self) -> Rational {
        if self < int(0) { -self } else { self }
    }
}

/// The largest difference between two trajectories of the same coordinates, each
/// coordinate's relative to its largest magnitude in `reference`:
/// `max_i max_t |a_t,i − b_t,i| / max_t |b_t,i|` (`b` = `reference`).
pub fn largest_relative_difference(a: &[DVector<f64>], reference: &[DVector<f64>]) -> f64 {
    let mut worst: f64 = 0.0;
    for i in 0..reference.first().map_or(0, |q| q.len()) {
        let largest = reference.iter().fold(0.0_f64, |m, q| m.max(q[i].abs()));
        let difference = a
            .iter()
            .zip(reference)
            .fold(0.0_f64, |m, (x, y)| m.max((x[i] - y[i]).abs()));
        worst = worst.max(difference / largest);
    }
    worst
}
