//! The coefficient rings of [`crate::qpoly::QPoly`]: polynomials in `ξ`, either exact
//! ([`XiPoly`], rational power form: what the generator emits from) or sampled in `f64`
//! ([`Nodal`]: values at Gauss–Legendre nodes and the tip, what the uncompiled path
//! projects with at start-up).
//!
//! A sampled polynomial of degree `d < G` is represented exactly (up to rounding) by its
//! values at the `G` nodes; products are pointwise, the antiderivative `∫₀^ξ` is the
//! integration matrix `S_ij = ∫₀^{ξ_i} ℓ_j(s) ds` (`ℓ_j` the Lagrange basis of the
//! nodes; exact for `d ≤ G − 1`), and `∫₀¹` is the Gauss rule (exact for `d ≤ 2G − 1`).
//! Every value carries a running bound of its rounding error, so that terms which cancel
//! exactly in the exact algebra are recognised as zero (`|v| ≤ 8 e`) and dropped as
//! [`XiPoly`] drops them.

use std::fmt::Debug;

use num_traits::Zero;

use crate::rational::{self, Rational};
use crate::xipoly::XiPoly;

/// The scalars of a ring: integrals and tip values of its polynomials, the coefficients of
/// the projected rows.
pub trait Scalar: Clone + Debug + Send + Sync {
    /// `0`.
    fn zero() -> Self;
    /// `n / d`.
    fn ratio(n: i64, d: i64) -> Self;
    /// `true` when zero (for [`Approx`], within its rounding bound).
    fn is_zero(&self) -> bool;
    /// `self · other`.
    fn times(&self, other: &Self) -> Self;
    /// `e · self` for an exponent brought down by a derivative.
    fn times_integer(&self, e: u32) -> Self;
    /// The nearest `f64` (exact scalars: rounded once).
    fn to_f64(&self) -> f64;
    /// `self / lead` in `f64` (exact scalars: the exact quotient rounded once).
    fn quotient_to_f64(&self, lead: &Self) -> f64;
    /// How far apart, relative to their size, two normalised coefficients of a factored
    /// program may be and still share code: `0` for exact scalars (the same `f64` to the
    /// bit), a few thousand ulps for computed ones, whose last bits are rounding.
    const SHARED_WITHIN: f64 = 0.0;
}

impl Scalar for Rational {
    fn zero() -> Self {
        Zero::zero()
    }
    fn ratio(n: i64, d: i64) -> Self {
        rational::ratio(n, d)
    }
    fn is_zero(&self) -> bool {
        Zero::is_zero(self)
    }
    fn times(&self, other: &Self) -> Self {
        self * other
    }
    fn times_integer(&self, e: u32) -> Self {
        rational::times_integer(self, e)
    }
    fn to_f64(&self) -> f64 {
        rational::to_f64(self)
    }
    fn quotient_to_f64(&self, lead: &Self) -> f64 {
        rational::quotient_to_f64(self, lead)
    }
}

/// A polynomial coefficient ring in `ξ`.
pub trait Coefficient: Clone + Debug + PartialEq + Send + Sync {
    /// Its scalars.
    type Scalar: Scalar;
    /// What creating a polynomial needs (the node set).
    type Context: Copy + Send + Sync;
    /// `0`.
    fn zero() -> Self;
    /// `true` for zero (for [`Nodal`], within its rounding bound at every node).
    fn is_zero(&self) -> bool;
    /// `self + other`.
    fn plus(&self, other: &Self) -> Self;
    /// `−self`.
    fn negated(&self) -> Self;
    /// `self · other`.
    fn times(&self, other: &Self) -> Self;
    /// `c · self`.
    fn scaled(&self, c: &Self::Scalar) -> Self;
    /// `e · self` for an exponent brought down by a derivative.
    fn times_integer(&self, e: u32) -> Self;
    /// `∫₀^ξ self`.
    fn antiderivative(&self, context: Self::Context) -> Self;
    /// `∫₀¹ self dξ`.
    fn over_beam(&self, context: Self::Context) -> Self::Scalar;
    /// `self(1)`.
    fn at_tip(&self, context: Self::Context) -> Self::Scalar;
    /// The constant `c`.
    fn constant(context: Self::Context, c: Self::Scalar) -> Self;
    /// `ξ`.
    fn xi(context: Self::Context) -> Self;
    /// The exact polynomial `p` in this ring.
    fn from_exact(context: Self::Context, p: &XiPoly) -> Self;
}

impl Coefficient for XiPoly {
    type Scalar = Rational;
    type Context = ();
    fn zero() -> Self {
        XiPoly::zero()
    }
    fn is_zero(&self) -> bool {
        XiPoly::is_zero(self)
    }
    fn plus(&self, other: &Self) -> Self {
        self + other
    }
    fn negated(&self) -> Self {
        -self
    }
    fn times(&self, other: &Self) -> Self {
        self * other
    }
    fn scaled(&self, c: &Rational) -> Self {
        self.scale(c)
    }
    fn times_integer(&self, e: u32) -> Self {
        XiPoly::times_integer(self, e)
    }
    fn antiderivative(&self, (): ()) -> Self {
        self.integral()
    }
    fn over_beam(&self, (): ()) -> Rational {
        self.integral().at_tip()
    }
    fn at_tip(&self, (): ()) -> Rational {
        XiPoly::at_tip(self)
    }
    fn constant((): (), c: Rational) -> Self {
        XiPoly::constant(c)
    }
    fn xi((): ()) -> Self {
        XiPoly::monomial(1)
    }
    fn from_exact((): (), p: &XiPoly) -> Self {
        p.clone()
    }
}

/// Rounding errors below this many times the running bound count as zero.
const ZERO_BOUNDS: f64 = 8.0;

/// The unit roundoff.
const UNIT: f64 = f64::EPSILON / 2.0;

/// An `f64` with a running bound of its rounding error: `|value − exact| ≤ error`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Approx {
    /// The computed value.
    pub value: f64,
    /// The bound.
    pub error: f64,
}

impl Scalar for Approx {
    /// 2^-40 ≈ 9e-13: 4096 ulps, ten times the largest coefficient error seen (2.2e-13 of
    /// the row's largest, seven Legendre modes at order 2).
    const SHARED_WITHIN: f64 = 1.0 / (1u64 << 40) as f64;
    fn zero() -> Self {
        Approx {
            value: 0.0,
            error: 0.0,
        }
    }
    fn ratio(n: i64, d: i64) -> Self {
        let value = n as f64 / d as f64;
        Approx {
            value,
            error: UNIT * value.abs(),
        }
    }
    fn is_zero(&self) -> bool {
        self.value.abs() <= ZERO_BOUNDS * self.error
    }
    fn times(&self, other: &Self) -> Self {
        let value = self.value * other.value;
        Approx {
            value,
            error: self.value.abs() * other.error
                + other.value.abs() * self.error
                + self.error * other.error
                + UNIT * value.abs(),
        }
    }
    fn times_integer(&self, e: u32) -> Self {
        let e = f64::from(e);
        let value = self.value * e;
        Approx {
            value,
            error: self.error * e + UNIT * value.abs(),
        }
    }
    fn to_f64(&self) -> f64 {
        self.value
    }
    fn quotient_to_f64(&self, lead: &Self) -> f64 {
        self.value / lead.value
    }
}

/// The nodes of [`Nodal`]: `G` Gauss–Legendre nodes on `[0, 1]` and the tip, the Gauss
/// weights, and the integration matrix.
#[derive(Debug)]
pub struct Nodes {
    /// `ξ_0 … ξ_{G−1}`, then `1`.
    points: Vec<f64>,
    /// The Gauss weights on `[0, 1]`.
    weights: Vec<f64>,
    /// `S_ij = ∫₀^{ξ_i} ℓ_j(s) ds`, row-major `(G + 1) × G` (the last row: `∫₀¹ ℓ_j = w_j`).
    integration: Vec<f64>,
    /// `|S_ij|`, for the rounding bound.
    magnitudes: Vec<f64>,
}

impl Nodes {
    /// The rule of `g` nodes: exact antiderivatives of degree-`(g − 1)` integrands and
    /// exact integrals over the beam of degree `2g − 1`.
    pub fn new(g: usize) -> Nodes {
        assert!(g >= 1, "at least one node");
        let rule = ritz::simulator::dynamics::gauss_legendre(g);
        let nodes: Vec<f64> = rule.iter().map(|r| r.0).collect();
        let weights: Vec<f64> = rule.iter().map(|r| r.1).collect();
        // Barycentric weights of the nodes: λ_j = 1 / Π_{k≠j} (ξ_j − ξ_k).
        let barycentric: Vec<f64> = (0..g)
            .map(|j| {
                1.0 / (0..g)
                    .filter(|&k| k != j)
                    .map(|k| nodes[j] - nodes[k])
                    .product::<f64>()
            })
            .collect();
        // ℓ_j(y) for all j.
        let lagrange = |y: f64, out: &mut [f64]| {
            if let Some(hit) = nodes.iter().position(|&x| x == y) {
                out.fill(0.0);
                out[hit] = 1.0;
                return;
            }
            let terms: Vec<f64> = (0..g).map(|j| barycentric[j] / (y - nodes[j])).collect();
            let total: f64 = terms.iter().sum();
            for (o, t) in out.iter_mut().zip(&terms) {
                *o = t / total;
            }
        };
        let mut points = nodes.clone();
        points.push(1.0);
        let mut integration = vec![0.0; (g + 1) * g];
        let mut values = vec![0.0; g];
        for (i, &upper) in points.iter().enumerate() {
            // ∫₀^{x} ℓ_j = x Σ_k w_k ℓ_j(x t_k): the Gauss rule on [0, x], exact for ℓ_j.
            for (&t, &w) in nodes.iter().zip(&weights) {
                lagrange(upper * t, &mut values);
                for (s, l) in integration[i * g..(i + 1) * g].iter_mut().zip(&values) {
                    *s += upper * w * l;
                }
            }
        }
        let magnitudes = integration.iter().map(|s: &f64| s.abs()).collect();
        Nodes {
            points,
            weights,
            integration,
            magnitudes,
        }
    }

    /// Gauss nodes `G`.
    pub fn gauss(&self) -> usize {
        self.weights.len()
    }
}

/// A polynomial in `ξ` by its values at [`Nodes`] (the `G` Gauss nodes, then the tip), with
/// the rounding bound of each value and a bound on its degree.
#[derive(Clone, Debug, PartialEq)]
pub struct Nodal {
    /// An upper bound of the degree.
    degree: usize,
    /// The values, then their error bounds (`2 (G + 1)` numbers; empty: zero).
    data: Vec<f64>,
}

impl Nodal {
    fn from_parts(degree: usize, values: Vec<f64>, errors: Vec<f64>) -> Nodal {
        let mut data = values;
        data.extend(errors);
        let nodal = Nodal { degree, data };
        if nodal.all_zero() {
            Nodal::zero()
        } else {
            nodal
        }
    }

    fn split(&self) -> (&[f64], &[f64]) {
        self.data.split_at(self.data.len() / 2)
    }

    fn all_zero(&self) -> bool {
        let (values, errors) = self.split();
        values
            .iter()
            .zip(errors)
            .all(|(v, e)| v.abs() <= ZERO_BOUNDS * e)
    }

    /// Applies `f(value_a, error_a, value_b, error_b) → (value, error)` at every node.
    fn zip(
        &self,
        other: &Nodal,
        degree: usize,
        f: impl Fn(f64, f64, f64, f64) -> (f64, f64),
    ) -> Nodal {
        let (va, ea) = self.split();
        let (vb, eb) = other.split();
        let (values, errors): (Vec<f64>, Vec<f64>) = va
            .iter()
            .zip(ea)
            .zip(vb.iter().zip(eb))
            .map(|((&a, &da), (&b, &db))| f(a, da, b, db))
            .unzip();
        Nodal::from_parts(degree, values, errors)
    }
}

impl Nodal {
    /// `a(1) b(1)`, with its bound, without forming the product (on the beam,
    /// [`Nodal::dots_into`]).
    pub fn tip_dot(a: &Nodal, b: &Nodal) -> Approx {
        if a.is_zero() || b.is_zero() {
            return Approx::zero();
        }
        let (va, ea) = a.split();
        let (vb, eb) = b.split();
        let k = va.len() - 1;
        let product = va[k] * vb[k];
        Approx {
            value: product,
            error: va[k].abs() * eb[k] + vb[k].abs() * ea[k] + ea[k] * eb[k] + UNIT * product.abs(),
        }
    }
}

/// The terms of one component, node-major, for [`Nodal::dots_into`]: `values[k · T + j]`
/// and `errors[k · T + j]` are term `j`'s value and bound at Gauss node `k` (`T` terms; a
/// zero term's are zeros), so one term of the other factor meets all `T` at once.
pub struct NodeMajor {
    terms: usize,
    degree: usize,
    values: Vec<f64>,
    errors: Vec<f64>,
}

impl NodeMajor {
    /// The Gauss-node values of `terms`, transposed.
    pub fn new<'a>(terms: impl ExactSizeIterator<Item = &'a Nodal>, nodes: &Nodes) -> NodeMajor {
        let (count, g) = (terms.len(), nodes.gauss());
        let (mut values, mut errors) = (vec![0.0; g * count], vec![0.0; g * count]);
        let mut degree = 0;
        for (j, x) in terms.enumerate() {
            if x.is_zero() {
                continue;
            }
            degree = degree.max(x.degree);
            let (v, e) = x.split();
            for k in 0..g {
                values[k * count + j] = v[k];
                errors[k * count + j] = e[k];
            }
        }
        NodeMajor {
            terms: count,
            degree,
            values,
            errors,
        }
    }
}

impl Nodal {
    /// `∫₀¹ a b dξ` by the Gauss rule, with its bound, of `a` with every term of `b`, into
    /// `out` (one per term), without forming the products: each pair's sums over the nodes
    /// in node order, the pairs side by side in the inner loop.
    pub fn dots_into(a: &Nodal, b: &NodeMajor, nodes: &Nodes, out: &mut Vec<Approx>) {
        out.clear();
        let t = b.terms;
        if a.is_zero() {
            out.resize(t, Approx::zero());
            return;
        }
        let g = nodes.gauss();
        assert!(
            a.degree + b.degree < 2 * g,
            "an integrand of degree {} needs more than {g} Gauss nodes",
            a.degree + b.degree
        );
        let (va, ea) = a.split();
        let (mut value, mut carried, mut size) = (vec![0.0; t], vec![0.0; t], vec![0.0; t]);
        for k in 0..g {
            let (w, a, ea) = (nodes.weights[k], va[k], ea[k]);
            let (vb, eb) = (&b.values[k * t..][..t], &b.errors[k * t..][..t]);
            for ((((value, carried), size), &b), &eb) in value
                .iter_mut()
                .zip(carried.iter_mut())
                .zip(size.iter_mut())
                .zip(vb)
                .zip(eb)
            {
                let product = a * b;
                *value += w * product;
                *carried += w * (a.abs() * eb + b.abs() * ea + ea * eb);
                *size += w * product.abs();
            }
        }
        out.extend((0..t).map(|j| Approx {
            value: value[j],
            error: carried[j] + (g as f64 + 5.0) * UNIT * size[j],
        }));
    }
}

impl Coefficient for Nodal {
    type Scalar = Approx;
    type Context = &'static Nodes;
    fn zero() -> Self {
        Nodal {
            degree: 0,
            data: Vec::new(),
        }
    }
    fn is_zero(&self) -> bool {
        self.data.is_empty()
    }
    fn plus(&self, other: &Self) -> Self {
        if self.is_zero() {
            return other.clone();
        }
        if other.is_zero() {
            return self.clone();
        }
        self.zip(other, self.degree.max(other.degree), |a, da, b, db| {
            let sum = a + b;
            (sum, da + db + UNIT * sum.abs())
        })
    }
    fn negated(&self) -> Self {
        let (values, errors) = self.split();
        let mut data: Vec<f64> = values.iter().map(|v| -v).collect();
        data.extend_from_slice(errors);
        Nodal {
            degree: self.degree,
            data,
        }
    }
    fn times(&self, other: &Self) -> Self {
        if self.is_zero() || other.is_zero() {
            return Nodal::zero();
        }
        self.zip(other, self.degree + other.degree, |a, da, b, db| {
            let product = a * b;
            (
                product,
                a.abs() * db + b.abs() * da + da * db + UNIT * product.abs(),
            )
        })
    }
    fn scaled(&self, c: &Approx) -> Self {
        if self.is_zero() || c.value == 0.0 {
            return Nodal::zero();
        }
        let (values, errors) = self.split();
        let (values, errors): (Vec<f64>, Vec<f64>) = values
            .iter()
            .zip(errors)
            .map(|(&v, &e)| {
                let product = v * c.value;
                (
                    product,
                    v.abs() * c.error + c.value.abs() * e + e * c.error + UNIT * product.abs(),
                )
            })
            .unzip();
        Nodal::from_parts(self.degree, values, errors)
    }
    fn times_integer(&self, e: u32) -> Self {
        self.scaled(&Approx {
            value: f64::from(e),
            error: 0.0,
        })
    }
    fn antiderivative(&self, nodes: &'static Nodes) -> Self {
        if self.is_zero() {
            return Nodal::zero();
        }
        let g = nodes.gauss();
        assert!(
            self.degree < g,
            "an integrand of degree {} needs more than {g} nodes",
            self.degree
        );
        let (values, errors) = self.split();
        let (values, errors) = (&values[..g], &errors[..g]);
        let rows = nodes.points.len();
        let mut out_values = Vec::with_capacity(rows);
        let mut out_errors = Vec::with_capacity(rows);
        for i in 0..rows {
            let (s, m) = (
                &nodes.integration[i * g..(i + 1) * g],
                &nodes.magnitudes[i * g..(i + 1) * g],
            );
            let value: f64 = s.iter().zip(values).map(|(s, v)| s * v).sum();
            let carried: f64 = m.iter().zip(errors).map(|(m, e)| m * e).sum();
            let size: f64 = m.iter().zip(values).map(|(m, v)| m * v.abs()).sum();
            // The sum's rounding (G terms) and that of the rule itself (a few ulps of each
            // S_ij).
            out_values.push(value);
            out_errors.push(carried + (g as f64 + 4.0) * UNIT * size);
        }
        Nodal::from_parts(self.degree + 1, out_values, out_errors)
    }
    fn over_beam(&self, nodes: &'static Nodes) -> Approx {
        if self.is_zero() {
            return Approx::zero();
        }
        let g = nodes.gauss();
        assert!(
            self.degree < 2 * g,
            "an integrand of degree {} needs more than {g} Gauss nodes",
            self.degree
        );
        let (values, errors) = self.split();
        let value: f64 = nodes.weights.iter().zip(values).map(|(w, v)| w * v).sum();
        let carried: f64 = nodes.weights.iter().zip(errors).map(|(w, e)| w * e).sum();
        let size: f64 = nodes
            .weights
            .iter()
            .zip(values)
            .map(|(w, v)| w * v.abs())
            .sum();
        Approx {
            value,
            error: carried + (g as f64 + 4.0) * UNIT * size,
        }
    }
    fn at_tip(&self, _: &'static Nodes) -> Approx {
        if self.is_zero() {
            return Approx::zero();
        }
        let (values, errors) = self.split();
        Approx {
            value: values[values.len() - 1],
            error: errors[errors.len() - 1],
        }
    }
    fn constant(nodes: &'static Nodes, c: Approx) -> Self {
        let k = nodes.points.len();
        Nodal::from_parts(0, vec![c.value; k], vec![c.error; k])
    }
    fn xi(nodes: &'static Nodes) -> Self {
        let errors = nodes.points.iter().map(|x| UNIT * x).collect();
        Nodal::from_parts(1, nodes.points.clone(), errors)
    }
    fn from_exact(nodes: &'static Nodes, p: &XiPoly) -> Self {
        // Clenshaw's recurrence on the shifted-Chebyshev coefficients (exact, rounded
        // once): its error stays near ε Σ|a_k| where the power form's, ε Σ|c_k| ξ^k, grows
        // with the trial function's degree (the Legendre P_6's power coefficients reach
        // 3e3 for values of 1).
        let coefficients: Vec<f64> = p.to_chebyshev().iter().map(rational::to_f64).collect();
        let size: f64 = coefficients.iter().map(|a| a.abs()).sum();
        let (values, errors): (Vec<f64>, Vec<f64>) = nodes
            .points
            .iter()
            .map(|&x| {
                let t = 2.0 * x - 1.0;
                let (mut b1, mut b2) = (0.0_f64, 0.0_f64);
                for &a in coefficients.iter().skip(1).rev() {
                    let b0 = a + 2.0 * t * b1 - b2;
                    b2 = b1;
                    b1 = b0;
                }
                let value = coefficients.first().copied().unwrap_or(0.0) + t * b1 - b2;
                (value, 4.0 * (coefficients.len() as f64 + 1.0) * UNIT * size)
            })
            .unzip();
        Nodal::from_parts(p.degree(), values, errors)
    }
}

/// The one [`Nodes`] of each size a process uses, made once and kept (their tables are a
/// few kilobytes).
pub fn nodes(g: usize) -> &'static Nodes {
    use std::sync::{Mutex, OnceLock};
    static MADE: OnceLock<Mutex<Vec<&'static Nodes>>> = OnceLock::new();
    let mut made = MADE
        .get_or_init(|| Mutex::new(Vec::new()))
        .lock()
        .expect("not poisoned");
    if let Some(found) = made.iter().find(|n| n.gauss() == g) {
        return found;
    }
    let leaked: &'static Nodes = Box::leak(Box::new(Nodes::new(g)));
    made.push(leaked);
    leaked
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The sampled ring's integrals against the closed forms `∫₀^x ξ^k = x^{k+1}/(k+1)` and
    /// `∫₀¹ ξ^k = 1/(k+1)`: exact (to a few ulps) up to the degrees the node count allows,
    /// and each result within its own rounding bound.
    #[test]
    fn nodal_integrals_are_exact_up_to_their_degree() {
        let g = 6;
        let nodes = nodes(g);
        let mut worst: f64 = 0.0;
        for k in 0..g {
            let p = Nodal::from_exact(nodes, &XiPoly::monomial(k)).antiderivative(nodes);
            let (values, errors) = p.split();
            for (i, &x) in nodes.points.iter().enumerate() {
                let exact = x.powi(k as i32 + 1) / (k as f64 + 1.0);
                let difference = (values[i] - exact).abs();
                assert!(difference <= errors[i], "k = {k}, node {i}: {difference:e}");
                worst = worst.max(difference);
            }
        }
        for k in 0..2 * g {
            let integral = Nodal::from_exact(nodes, &XiPoly::monomial(k)).over_beam(nodes);
            let difference = (integral.value - 1.0 / (k as f64 + 1.0)).abs();
            assert!(difference <= integral.error, "k = {k}: {difference:e}");
            worst = worst.max(difference);
        }
        // Measured: 4.4e-16 (2 ulps of 1).
        assert!(worst <= 2e-15, "{worst:e}");
    }

    /// An exact cancellation is zero in the sampled ring, a small true value is not.
    #[test]
    fn nodal_cancellations_are_recognised() {
        let nodes = nodes(8);
        let xi = Nodal::xi(nodes);
        let square = xi.times(&xi);
        // ξ² − ξ·ξ: zero; (1 + ξ)² − 1 − 2ξ − ξ²: zero after rounding at every node.
        assert!(square.plus(&xi.times(&xi).negated()).is_zero());
        let one = Nodal::constant(nodes, Approx::ratio(1, 1));
        let shifted = one.plus(&xi);
        let expanded = shifted
            .times(&shifted)
            .plus(&one.negated())
            .plus(&xi.times_integer(2).negated())
            .plus(&square.negated());
        assert!(expanded.is_zero());
        // 1e-6 ξ is far above its rounding bound.
        let small = xi.scaled(&Approx {
            value: 1e-6,
            error: 0.0,
        });
        assert!(!small.plus(&Nodal::zero()).is_zero());
    }
}
