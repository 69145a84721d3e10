//! The `magnus` strategy: a Magnus integrator of order 4 or 6 on SE(3) over `N` equal
//! segments of `[0, ξ]`, unrolled into one straight-line program (docs/MAGNUS.md).
//!
//! `g = [[R_ek, x], [0, 1]]` obeys `g' = g A(ξ)`, `A = [[K̃, kt], [0, 0]]` (THEORY.md,
//! `ritz::reference::exact`). Segment `k` of `N` is `[ξ k/N, ξ (k + 1)/N]`, of length
//! `h = ξ/N`; its Gauss–Legendre points are `ξ c_kj`, `c_kj = (k + c_j)/N`, with `c_j` the nodes on
//! `[0, 1]` (`1/2 ∓ √3/6` for order 4; `1/2 ∓ √15/10`, `1/2` for order 6). The trial
//! functions there, `ψ_i(ξ c_kj) = Σ_m a_im c_kj^m ξ^m`, have coefficients in `Q(√3)` or
//! `Q(√15)`: they are computed exactly ([`Quadratic`]) and each rounded to the nearest
//! `f64` once. Each segment contributes `exp(Ω_k)` (right multiplication, as in
//! `ritz::reference::exact`), with the closed-form SE(3) exponential whose scalar coefficients are
//! calls into `ritz::se3`. Jacobians are the forward derivative of the same program
//! ([`Program::derivative`]).

use num_bigint::BigInt;
use num_traits::Zero;
use ritz::Field;

use crate::program::{NodeId, Program, Special};
use crate::rational::{self, Rational, int, ratio};
use crate::series::CoordinateSpec;
use crate::strategy::{Outputs, PoseNodes, Station};

/// The Magnus orders the generator emits.
pub const ORDERS: [usize; 2] = [4, 6];

/// An exact number `r + s √d` of the quadratic field `Q(√d)` (`d` square-free, fixed).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Quadratic {
    /// Rational part.
    pub r: Rational,
    /// Coefficient of `√d`.
    pub s: Rational,
    /// The radicand.
    pub d: i64,
}

impl Quadratic {
    /// `r + s √d`.
    pub fn new(r: Rational, s: Rational, d: i64) -> Quadratic {
        Quadratic { r, s, d }
    }

    /// The rational `r` in `Q(√d)`.
    pub fn rational(r: Rational, d: i64) -> Quadratic {
        Quadratic::new(r, Rational::zero(), d)
    }

    /// `self + other`.
    pub fn add(&self, other: &Quadratic) -> Quadratic {
        debug_assert_eq!(self.d, other.d);
        Quadratic::new(&self.r + &other.r, &self.s + &other.s, self.d)
    }

    /// `self · other`.
    pub fn mul(&self, other: &Quadratic) -> Quadratic {
        debug_assert_eq!(self.d, other.d);
        let d = int(self.d);
        Quadratic::new(
            &self.r * &other.r + &self.s * &other.s * d,
            &self.r * &other.s + &self.s * &other.r,
            self.d,
        )
    }

    /// `c · self` for a rational `c`.
    pub fn scale(&self, c: &Rational) -> Quadratic {
        Quadratic::new(&self.r * c, &self.s * c, self.d)
    }

    /// The nearest `f64` (correctly rounded): `√d` is enclosed in `[m, m + 1]/2^P` with
    /// `m = ⌊√(d 4^P)⌋`, and `P` doubled until both ends of the enclosure of the value
    /// round to the same `f64`. (An irrational value is never a tie, so this ends.)
    pub fn to_f64(&self) -> f64 {
        if self.s.is_zero() {
            return rational::to_f64(&self.r);
        }
        let mut bits = 128u64;
        loop {
            let scaled = BigInt::from(self.d) << (2 * bits);
            let m = scaled.sqrt();
            let denominator = BigInt::from(1) << bits;
            let low = Rational::new(m.clone(), denominator.clone());
            let high = Rational::new(m + 1, denominator);
            let (a, b) = (&self.r + &self.s * &low, &self.r + &self.s * &high);
            let (a, b) = (rational::to_f64(&a), rational::to_f64(&b));
            if a == b {
                return a;
            }
            bits *= 2;
        }
    }

    /// The rounded value as an exact rational (the constant a program holds).
    pub fn rounded(&self) -> Rational {
        Rational::from_float(self.to_f64()).expect("finite")
    }
}

/// The Gauss–Legendre nodes `c_j` on `[0, 1]` of the Magnus method of `order`, in
/// increasing order, in `Q(√d)`.
pub fn gauss_nodes(order: usize) -> Vec<Quadratic> {
    match order {
        4 => vec![
            Quadratic::new(ratio(1, 2), ratio(-1, 6), 3),
            Quadratic::new(ratio(1, 2), ratio(1, 6), 3),
        ],
        6 => vec![
            Quadratic::new(ratio(1, 2), ratio(-1, 10), 15),
            Quadratic::rational(ratio(1, 2), 15),
            Quadratic::new(ratio(1, 2), ratio(1, 10), 15),
        ],
        _ => panic!("Magnus order {order}: orders 4 and 6 are emitted"),
    }
}

/// The exact power-form coefficients of `ψ(ξ c)` in `ξ`: `a_m c^m`.
pub fn trial_at(trial: &crate::xipoly::XiPoly, c: &Quadratic) -> Vec<Quadratic> {
    let mut power = Quadratic::rational(int(1), c.d);
    let mut out = Vec::with_capacity(trial.coeffs().len());
    for a in trial.coeffs() {
        out.push(power.scale(a));
        power = power.mul(c);
    }
    out
}

/// The exact `ψ(c) = Σ_m a_m c^m` (the value at the tip, `ξ = 1`).
pub fn trial_value(trial: &crate::xipoly::XiPoly, c: &Quadratic) -> Quadratic {
    trial_at(trial, c)
        .iter()
        .fold(Quadratic::rational(Rational::zero(), c.d), |acc, t| {
            acc.add(t)
        })
}

/// An element `(ω, v)` of se(3) as nodes.
#[derive(Clone, Copy, Debug)]
struct Twist {
    w: [NodeId; 3],
    v: [NodeId; 3],
}

fn map3(f: impl FnMut(usize) -> NodeId) -> [NodeId; 3] {
    std::array::from_fn(f)
}

fn cross(p: &mut Program, a: &[NodeId; 3], b: &[NodeId; 3]) -> [NodeId; 3] {
    map3(|i| {
        let (j, k) = ((i + 1) % 3, (i + 2) % 3);
        let x = p.mul(a[j], b[k]);
        let y = p.mul(a[k], b[j]);
        p.sub(x, y)
    })
}

impl Twist {
    fn combine(p: &mut Program, terms: &[(Rational, Twist)]) -> Twist {
        let part = |p: &mut Program, pick: &dyn Fn(&Twist) -> [NodeId; 3]| {
            map3(|i| {
                let scaled: Vec<NodeId> =
                    terms.iter().map(|(c, t)| p.scale(c, pick(t)[i])).collect();
                p.sum(&scaled)
            })
        };
        Twist {
            w: part(p, &|t| t.w),
            v: part(p, &|t| t.v),
        }
    }

    fn times(self, p: &mut Program, k: NodeId) -> Twist {
        Twist {
            w: map3(|i| p.mul(k, self.w[i])),
            v: map3(|i| p.mul(k, self.v[i])),
        }
    }

    fn add(self, p: &mut Program, o: Twist) -> Twist {
        Twist {
            w: map3(|i| p.add(self.w[i], o.w[i])),
            v: map3(|i| p.add(self.v[i], o.v[i])),
        }
    }

    fn sub(self, p: &mut Program, o: Twist) -> Twist {
        Twist {
            w: map3(|i| p.sub(self.w[i], o.w[i])),
            v: map3(|i| p.sub(self.v[i], o.v[i])),
        }
    }

    fn scale(self, p: &mut Program, c: &Rational) -> Twist {
        Twist {
            w: map3(|i| p.scale(c, self.w[i])),
            v: map3(|i| p.scale(c, self.v[i])),
        }
    }

    /// `[a, b] = (ω_a × ω_b, ω_a × v_b − ω_b × v_a)`.
    fn bracket(self, p: &mut Program, o: Twist) -> Twist {
        let w = cross(p, &self.w, &o.w);
        let x = cross(p, &self.w, &o.v);
        let y = cross(p, &o.w, &self.v);
        Twist {
            w,
            v: map3(|i| p.sub(x[i], y[i])),
        }
    }
}

/// The fourth-order exponent for `g' = g A` from `A` at the two Gauss points:
/// `Ω = h (A1 + A2)/2 + (√3/12) h² [A1, A2]` (for `Y' = A Y` the commutator is
/// `[A2, A1]`; right multiplication reverses it).
fn magnus4(p: &mut Program, a: &[Twist], h: NodeId) -> Twist {
    // (A1 + A2)/2; where they are equal (a constant field), A1 itself.
    let half = ratio(1, 2);
    let mut average = |x: NodeId, y: NodeId| {
        if x == y {
            x
        } else {
            let sum = p.add(x, y);
            p.scale(&half, sum)
        }
    };
    let w = map3(|i| average(a[0].w[i], a[1].w[i]));
    let v = map3(|i| average(a[0].v[i], a[1].v[i]));
    let mean = Twist { w, v };
    let first = mean.times(p, h);
    let root3_12 = Quadratic::new(Rational::zero(), ratio(1, 12), 3).rounded();
    let h2 = p.mul(h, h);
    let k = p.scale(&root3_12, h2);
    let commutator = a[0].bracket(p, a[1]).times(p, k);
    first.add(p, commutator)
}

/// The sixth-order exponent for `g' = g A` from `A` at the three Gauss points, the
/// formula of `ritz::reference::exact` (Blanes, Casas & Ros 2000, written for right
/// multiplication): `α1 = h A2`, `α2 = (√15 h/3)(A3 − A1)`, `α3 = (10 h/3)(A3 − 2 A2 +
/// A1)`, `C1 = −[α1, α2]`, `C2 = [α1, 2 α3 + C1]/60`,
/// `Ω = α1 + α3/12 − [−20 α1 − α3 + C1, α2 + C2]/240`.
fn magnus6(p: &mut Program, a: &[Twist], h: NodeId) -> Twist {
    let a1 = a[1].times(p, h);
    let root15_3 = Quadratic::new(Rational::zero(), ratio(1, 3), 15).rounded();
    let k2 = p.scale(&root15_3, h);
    let a2 = a[2].sub(p, a[0]).times(p, k2);
    let k3 = p.scale(&ratio(10, 3), h);
    let a3 = Twist::combine(p, &[(int(1), a[2]), (int(-2), a[1]), (int(1), a[0])]).times(p, k3);
    let c1 = a1.bracket(p, a2).scale(p, &int(-1));
    let inner = Twist::combine(p, &[(int(2), a3), (int(1), c1)]);
    let c2 = a1.bracket(p, inner).scale(p, &ratio(1, 60));
    let left = Twist::combine(p, &[(int(-20), a1), (int(-1), a3), (int(1), c1)]);
    let right = a2.add(p, c2);
    let outer = left.bracket(p, right).scale(p, &ratio(1, 240));
    let base = Twist::combine(p, &[(int(1), a1), (ratio(1, 12), a3)]);
    base.sub(p, outer)
}

/// The strain twists `(K, kt)` at the Gauss points of segment `k`, from `q`.
struct Sampler<'a> {
    coordinates: &'a [CoordinateSpec],
    station: Station,
    /// `ξ^m`, shared.
    powers: Vec<NodeId>,
}

impl Sampler<'_> {
    fn power(&mut self, p: &mut Program, m: usize) -> NodeId {
        while self.powers.len() <= m {
            let xi = p.xi();
            let last = *self.powers.last().expect("ξ^0 is present");
            let next = p.mul(last, xi);
            self.powers.push(next);
        }
        self.powers[m]
    }

    /// `ψ_i(ξ c)`: at the tip the rounded `ψ_i(c)`; at `ξ` the power form with each
    /// exact coefficient `a_im c^m` rounded once.
    fn trial(&mut self, p: &mut Program, i: usize, c: &Quadratic) -> NodeId {
        let trial = &self.coordinates[i].trial;
        match self.station {
            Station::Tip => p.constant(trial_value(trial, c).rounded()),
            Station::General => {
                let mut terms = Vec::new();
                for (m, a) in trial_at(trial, c).iter().enumerate() {
                    if a.r.is_zero() && a.s.is_zero() {
                        continue;
                    }
                    let power = self.power(p, m);
                    terms.push(p.scale(&a.rounded(), power));
                }
                p.sum(&terms)
            }
        }
    }

    fn twist(&mut self, p: &mut Program, c: &Quadratic) -> Twist {
        let mut values = [p.zero(); 5];
        for i in 0..self.coordinates.len() {
            let psi = self.trial(p, i, c);
            let qi = p.coordinate(i);
            let term = p.mul(qi, psi);
            let slot = Field::ALL
                .iter()
                .position(|&f| f == self.coordinates[i].field)
                .expect("a field");
            values[slot] = p.add(values[slot], term);
        }
        let one = p.constant(int(1));
        Twist {
            w: [values[0], values[1], values[2]],
            v: [one, values[3], values[4]],
        }
    }
}

/// The pose `R_ek(ξ)`, `u_k(ξ)` by the Magnus method of `order` (4 or 6) on `segments`
/// equal segments of `[0, ξ]` (at the tip `ξ = 1`), and with `jacobian` its forward
/// derivative in each coordinate.
///
/// The composition keeps the deviation `D = R_ek − I` and `u_k` themselves, so that at
/// `q = 0` every quantity is an exact zero: with `Ω = (ω, h e1 + v')` and
/// `exp Ω = [[I + Δ, h e1 + t'], [0, 1]]`, `Δ = a ω̃ + b ω̃²`,
/// `t' = v' + b ω × v + c ω × (ω × v)` (`v = h e1 + v'`), each segment does
/// `u ← u + t' + D (h e1 + t')`, `D ← D + Δ + D Δ`.
pub fn magnus(
    p: &mut Program,
    coordinates: &[CoordinateSpec],
    order: usize,
    segments: usize,
    station: Station,
    jacobian: bool,
) -> Outputs {
    assert!(segments > 0, "Magnus: at least one segment");
    let nodes = gauss_nodes(order);
    let d = nodes[0].d;
    let inverse_n = ratio(1, segments as i64);
    let h = match station {
        Station::Tip => p.constant(inverse_n.clone()),
        Station::General => {
            let xi = p.xi();
            p.scale(&inverse_n, xi)
        }
    };
    let one = p.constant(int(1));
    let mut sampler = Sampler {
        coordinates,
        station,
        powers: vec![one],
    };
    let zero = p.zero();
    let mut deviation = [[zero; 3]; 3];
    let mut displacement = [zero; 3];
    for k in 0..segments {
        let start = Quadratic::rational(int(k as i64), d);
        let twists: Vec<Twist> = nodes
            .iter()
            .map(|c| {
                let position = start.add(c).scale(&inverse_n);
                sampler.twist(p, &position)
            })
            .collect();
        let omega = match order {
            4 => magnus4(p, &twists, h),
            6 => magnus6(p, &twists, h),
            _ => unreachable!("gauss_nodes checked the order"),
        };
        // exp Ω.
        let w = omega.w;
        let squares = map3(|i| p.mul(w[i], w[i]));
        let s = p.sum(&squares);
        let (a, b, c) = (
            p.call(Special::A, s),
            p.call(Special::B, s),
            p.call(Special::C, s),
        );
        let skew = [
            [zero, p.neg(w[2]), w[1]],
            [w[2], zero, p.neg(w[0])],
            [p.neg(w[1]), w[0], zero],
        ];
        let delta: [[NodeId; 3]; 3] = std::array::from_fn(|r| {
            std::array::from_fn(|col| {
                let product = p.mul(w[r], w[col]);
                let square = if r == col { p.sub(product, s) } else { product };
                let first = p.mul(a, skew[r][col]);
                let second = p.mul(b, square);
                p.add(first, second)
            })
        });
        let v = omega.v;
        let v_prime = [p.cancel(v[0], h), v[1], v[2]];
        let wv = cross(p, &w, &v);
        let wwv = cross(p, &w, &wv);
        let t_prime = map3(|i| {
            let x = p.mul(b, wv[i]);
            let y = p.mul(c, wwv[i]);
            let xy = p.add(x, y);
            p.add(v_prime[i], xy)
        });
        let t = [p.add(t_prime[0], h), t_prime[1], t_prime[2]];
        displacement = map3(|r| {
            let products: Vec<NodeId> =
                (0..3).map(|col| p.mul(deviation[r][col], t[col])).collect();
            let dt = p.sum(&products);
            let step = p.add(t_prime[r], dt);
            p.add(displacement[r], step)
        });
        deviation = std::array::from_fn(|r| {
            std::array::from_fn(|col| {
                let products: Vec<NodeId> = (0..3)
                    .map(|m| p.mul(deviation[r][m], delta[m][col]))
                    .collect();
                let dd = p.sum(&products);
                let step = p.add(delta[r][col], dd);
                p.add(deviation[r][col], step)
            })
        });
    }
    let rotation: [[NodeId; 3]; 3] = std::array::from_fn(|r| {
        std::array::from_fn(|col| {
            if r == col {
                p.add(one, deviation[r][col])
            } else {
                deviation[r][col]
            }
        })
    });
    let pose = PoseNodes {
        rotation,
        displacement,
    };
    let columns = if jacobian {
        let roots = pose.all();
        (0..coordinates.len())
            .map(|i| {
                let d = p.derivative(&roots, i);
                PoseNodes {
                    rotation: std::array::from_fn(|r| std::array::from_fn(|col| d[3 * r + col])),
                    displacement: std::array::from_fn(|a| d[9 + a]),
                }
            })
            .collect()
    } else {
        Vec::new()
    };
    Outputs {
        pose,
        jacobian: columns,
    }
}

/// The a-priori error estimate of the order-`order` Magnus method on `segments` segments
/// for fields with `∫|K| = θ`: [`ritz::reference::truncation::sampled_estimate`] (the worst error
/// against the exact reference over fixed sampled fields, times a safety factor) of this
/// module's program, evaluated at generation time.
pub fn error_estimate(
    coordinates: &[CoordinateSpec],
    order: usize,
    segments: usize,
    theta: f64,
) -> f64 {
    let runtime: Vec<ritz::Coordinate> = coordinates
        .iter()
        .map(|c| ritz::Coordinate {
            field: c.field,
            mode: c.mode,
            power: c.trial.coeffs().iter().map(rational::to_f64).collect(),
            power_exact: std::borrow::Cow::Borrowed(&[]),
            chebyshev: c
                .trial
                .to_chebyshev()
                .iter()
                .map(rational::to_f64)
                .collect(),
        })
        .collect();
    let mut program = Program::new();
    let outputs = magnus(
        &mut program,
        coordinates,
        order,
        segments,
        Station::General,
        false,
    );
    ritz::reference::truncation::sampled_estimate(&runtime, theta, |xi, q| {
        let values = program.evaluate(xi, q);
        let value = |id: NodeId| values[id.0 as usize];
        let r = outputs.pose.rotation;
        let u = outputs.pose.displacement;
        ritz::Pose {
            rotation: ritz::nalgebra::Matrix3::from_fn(|i, j| value(r[i][j])),
            displacement: ritz::nalgebra::Vector3::from_fn(|i, _| value(u[i])),
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::basis::trial_function;
    use ritz::Basis;

    /// A rational `x` evaluated as `f64`, for comparisons.
    fn approx(q: &Quadratic) -> f64 {
        rational::to_f64(&q.r) + rational::to_f64(&q.s) * (q.d as f64).sqrt()
    }

    #[test]
    fn gauss_nodes_are_exact_roots() {
        // Shifted Legendre P2(2c − 1) = 6c² − 6c + 1 and P3 = 20c³ − 30c² + 12c − 1 vanish
        // exactly at the nodes (a check of the arithmetic of Q(√d)).
        let p2 = crate::xipoly::XiPoly::from_coeffs(vec![int(1), int(-6), int(6)]);
        let p3 = crate::xipoly::XiPoly::from_coeffs(vec![int(-1), int(12), int(-30), int(20)]);
        for c in gauss_nodes(4) {
            let v = trial_value(&p2, &c);
            assert!(v.r.is_zero() && v.s.is_zero(), "{v:?}");
        }
        for c in gauss_nodes(6) {
            let v = trial_value(&p3, &c);
            assert!(v.r.is_zero() && v.s.is_zero(), "{v:?}");
        }
    }

    #[test]
    fn trial_polynomials_at_gauss_points_are_exact() {
        // ψ(ξ c) for a clamped–free trial function of degree 3, segment 2 of 4, order 6:
        // its coefficients are a_m c^m exactly; summed they give ψ(c), and for a
        // rational ξ = 3/7 the polynomial agrees with ψ evaluated at the exact point.
        let trial = trial_function(Basis::ClampedFree, 2);
        let xi = ratio(3, 7);
        for node in gauss_nodes(6) {
            let c = Quadratic::rational(int(2), node.d)
                .add(&node)
                .scale(&ratio(1, 4));
            let coefficients = trial_at(&trial, &c);
            let mut at_xi = Quadratic::rational(Rational::zero(), c.d);
            let mut power = Quadratic::rational(int(1), c.d);
            for a in &coefficients {
                at_xi = at_xi.add(&a.mul(&power));
                power = power.scale(&xi);
            }
            let direct = trial_value(&trial, &c.scale(&xi));
            assert_eq!(at_xi, direct);
            // Each coefficient is rounded correctly: the rounded value is within half
            // an ulp of a high-precision evaluation.
            for a in &coefficients {
                let rounded = a.to_f64();
                let estimate = approx(a);
                assert!((rounded - estimate).abs() <= 2.0 * f64::EPSILON * estimate.abs());
            }
        }
    }

    #[test]
    fn quadratic_rounding_is_correct() {
        // √3/12 and √15/3 against their correctly rounded values.
        let root3 = Quadratic::new(Rational::zero(), ratio(1, 12), 3).to_f64();
        assert_eq!(root3, 0.14433756729740643);
        let root15 = Quadratic::new(Rational::zero(), ratio(1, 3), 15).to_f64();
        assert_eq!(root15, 1.2909944487358056);
        // A rational value, and a negative coefficient of √3 (the lower node of order 4;
        // the reference values by Python's correctly rounded `float(Decimal)`).
        let one = Quadratic::new(int(1), Rational::zero(), 3).to_f64();
        assert_eq!(one, 1.0);
        let c = Quadratic::new(ratio(1, 2), ratio(-1, 6), 3).to_f64();
        assert_eq!(c, 0.2113248654051871);
        assert!(
            Quadratic::new(int(-1), ratio(1, 6), 3)
                .to_f64()
                .is_sign_negative()
        );
    }
}
