//! Polynomials in the generalised coordinates `q` whose coefficients are polynomials in
//! `ξ` with exact rational coefficients, and 3×3 matrices and 3-vectors of them.

use std::cmp::Ordering;
use std::collections::BTreeMap;
use std::fmt::Write as _;

use crate::ring::Coefficient;
use crate::xipoly::XiPoly;

/// A monomial `q^α = Π_i q_i^α_i`, ordered by total degree, then `q_0` first.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct Monomial(pub Vec<u8>);

impl Monomial {
    /// The monomial 1 in `n` coordinates.
    pub fn one(n: usize) -> Monomial {
        Monomial(vec![0; n])
    }

    /// `q_i`.
    pub fn variable(n: usize, i: usize) -> Monomial {
        let mut e = vec![0; n];
        e[i] = 1;
        Monomial(e)
    }

    /// Total degree `|α|`.
    pub fn degree(&self) -> usize {
        self.0.iter().map(|&e| e as usize).sum()
    }

    /// `q^α q^β`.
    pub fn times(&self, other: &Monomial) -> Monomial {
        Monomial(self.0.iter().zip(&other.0).map(|(a, b)| a + b).collect())
    }

    /// Readable form with coordinate names: `q0 q3^2`, or `1`.
    pub fn display(&self, names: &[String]) -> String {
        let mut s = String::new();
        for (i, &e) in self.0.iter().enumerate() {
            if e == 0 {
                continue;
            }
            if !s.is_empty() {
                s.push(' ');
            }
            s.push_str(&names[i]);
            if e > 1 {
                let _ = write!(s, "^{e}");
            }
        }
        if s.is_empty() { "1".to_string() } else { s }
    }
}

impl Ord for Monomial {
    fn cmp(&self, other: &Monomial) -> Ordering {
        self.degree()
            .cmp(&other.degree())
            .then_with(|| other.0.cmp(&self.0))
    }
}

impl PartialOrd for Monomial {
    fn partial_cmp(&self, other: &Monomial) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

/// `p(q, ξ) = Σ_α c_α(ξ) q^α`, a sparse sum over monomials in `n` coordinates, with
/// coefficients in the ring `C` (exact [`XiPoly`] unless said otherwise).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct QPoly<C = XiPoly> {
    n: usize,
    terms: BTreeMap<Monomial, C>,
}

impl<C: Coefficient> QPoly<C> {
    /// Zero in `n` coordinates.
    pub fn zero(n: usize) -> QPoly<C> {
        QPoly {
            n,
            terms: BTreeMap::new(),
        }
    }

    /// The `q`-independent polynomial `c(ξ)`.
    pub fn constant(n: usize, c: C) -> QPoly<C> {
        let mut p = QPoly::zero(n);
        p.add_term(Monomial::one(n), c);
        p
    }

    /// `c(ξ) q_i`.
    pub fn linear(n: usize, i: usize, c: C) -> QPoly<C> {
        let mut p = QPoly::zero(n);
        p.add_term(Monomial::variable(n, i), c);
        p
    }

    /// Number of coordinates.
    pub fn n(&self) -> usize {
        self.n
    }

    /// `true` when every coefficient is zero.
    pub fn is_zero(&self) -> bool {
        self.terms.is_empty()
    }

    /// The terms, sorted by monomial.
    pub fn terms(&self) -> impl Iterator<Item = (&Monomial, &C)> {
        self.terms.iter()
    }

    /// Number of monomials.
    pub fn len(&self) -> usize {
        self.terms.len()
    }

    /// `true` for no terms (same as [`QPoly::is_zero`]).
    pub fn is_empty(&self) -> bool {
        self.terms.is_empty()
    }

    /// Adds `c(ξ) q^α`, dropping terms that cancel.
    pub fn add_term(&mut self, monomial: Monomial, c: C) {
        if c.is_zero() {
            return;
        }
        match self.terms.get_mut(&monomial) {
            Some(existing) => {
                let sum = existing.plus(&c);
                if sum.is_zero() {
                    self.terms.remove(&monomial);
                } else {
                    *existing = sum;
                }
            }
            None => {
                self.terms.insert(monomial, c);
            }
        }
    }

    /// `self + other`.
    pub fn add(&self, other: &QPoly<C>) -> QPoly<C> {
        let mut sum = self.clone();
        for (m, c) in &other.terms {
            sum.add_term(m.clone(), c.clone());
        }
        sum
    }

    /// `self += other`, in place.
    pub fn add_assign(&mut self, other: &QPoly<C>) {
        for (m, c) in &other.terms {
            self.add_term(m.clone(), c.clone());
        }
    }

    /// `self += a · b`, in place (no intermediate product).
    pub fn add_product(&mut self, a: &QPoly<C>, b: &QPoly<C>) {
        for (ma, ca) in &a.terms {
            for (mb, cb) in &b.terms {
                self.add_term(ma.times(mb), ca.times(cb));
            }
        }
    }

    /// `self −= a · b`, in place (no intermediate product).
    pub fn sub_product(&mut self, a: &QPoly<C>, b: &QPoly<C>) {
        for (ma, ca) in &a.terms {
            for (mb, cb) in &b.terms {
                self.add_term(ma.times(mb), ca.times(cb).negated());
            }
        }
    }

    /// `self − other`.
    pub fn sub(&self, other: &QPoly<C>) -> QPoly<C> {
        self.add(&other.neg())
    }

    /// `−self`.
    pub fn neg(&self) -> QPoly<C> {
        self.map(C::negated)
    }

    /// `self · other`.
    pub fn mul(&self, other: &QPoly<C>) -> QPoly<C> {
        let mut product = QPoly::zero(self.n);
        for (ma, ca) in &self.terms {
            for (mb, cb) in &other.terms {
                product.add_term(ma.times(mb), ca.times(cb));
            }
        }
        product
    }

    /// Applies `f` to every coefficient (terms that become zero are dropped).
    pub fn map(&self, f: impl Fn(&C) -> C) -> QPoly<C> {
        let mut out = QPoly::zero(self.n);
        for (m, c) in &self.terms {
            out.add_term(m.clone(), f(c));
        }
        out
    }

    /// `∫_0^ξ p(q, s) ds`, coefficient by coefficient.
    pub fn antiderivative(&self, context: C::Context) -> QPoly<C> {
        self.map(|c| c.antiderivative(context))
    }

    /// `∂p/∂q_i`.
    pub fn derivative(&self, i: usize) -> QPoly<C> {
        let mut out = QPoly::zero(self.n);
        for (m, c) in &self.terms {
            let e = m.0[i];
            if e == 0 {
                continue;
            }
            let mut lowered = m.clone();
            lowered.0[i] -= 1;
            out.add_term(lowered, c.times_integer(u32::from(e)));
        }
        out
    }

    /// The terms of total degree at most `max_degree`.
    pub fn truncated(&self, max_degree: usize) -> QPoly<C> {
        QPoly {
            n: self.n,
            terms: self
                .terms
                .iter()
                .filter(|(m, _)| m.degree() <= max_degree)
                .map(|(m, c)| (m.clone(), c.clone()))
                .collect(),
        }
    }

    /// Largest total degree of a term (0 for zero).
    pub fn degree(&self) -> usize {
        self.terms.keys().map(Monomial::degree).max().unwrap_or(0)
    }
}

impl QPoly {
    /// `∫_0^ξ p(q, s) ds`, coefficient by coefficient (exact).
    pub fn integral(&self) -> QPoly {
        self.map(XiPoly::integral)
    }

    /// One line per term: `q0 q1^2: 1/2 ξ - ξ^3`, sorted; `0` when empty.
    pub fn display(&self, names: &[String]) -> String {
        if self.terms.is_empty() {
            return "0".to_string();
        }
        let mut s = String::new();
        for (m, c) in &self.terms {
            let _ = writeln!(s, "{}: {}", m.display(names), c);
        }
        s.pop();
        s
    }
}

/// A 3×3 matrix of [`QPoly`], row-major.
pub type QMat3<C = XiPoly> = [[QPoly<C>; 3]; 3];
/// A 3-vector of [`QPoly`].
pub type QVec3<C = XiPoly> = [QPoly<C>; 3];

/// The zero matrix.
pub fn zero_mat<C: Coefficient>(n: usize) -> QMat3<C> {
    std::array::from_fn(|_| std::array::from_fn(|_| QPoly::zero(n)))
}

/// The identity matrix (exact).
pub fn identity_mat(n: usize) -> QMat3 {
    identity_mat_in((), n)
}

/// The identity matrix in the ring `C`.
pub fn identity_mat_in<C: Coefficient>(context: C::Context, n: usize) -> QMat3<C> {
    std::array::from_fn(|r| {
        std::array::from_fn(|c| {
            if r == c {
                QPoly::constant(
                    n,
                    C::constant(context, <C::Scalar as crate::ring::Scalar>::ratio(1, 1)),
                )
            } else {
                QPoly::zero(n)
            }
        })
    })
}

/// `a · b`, skipping zero entries.
pub fn mat_mul<C: Coefficient>(a: &QMat3<C>, b: &QMat3<C>) -> QMat3<C> {
    let n = a[0][0].n();
    std::array::from_fn(|r| {
        std::array::from_fn(|c| {
            let mut sum = QPoly::zero(n);
            for k in 0..3 {
                sum.add_product(&a[r][k], &b[k][c]);
            }
            sum
        })
    })
}

/// The skew matrix `ã` of `a`, with `ã b = a × b`.
pub fn skew<C: Coefficient>(a: &QVec3<C>) -> QMat3<C> {
    let n = a[0].n();
    let z = || QPoly::zero(n);
    [
        [z(), a[2].neg(), a[1].clone()],
        [a[2].clone(), z(), a[0].neg()],
        [a[1].neg(), a[0].clone(), z()],
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rational::int;

    #[test]
    fn derivative_of_product_follows_leibniz() {
        let n = 2;
        let xi = XiPoly::monomial(1);
        let a = QPoly::linear(n, 0, xi.clone()).add(&QPoly::constant(n, XiPoly::one()));
        let b = QPoly::linear(n, 1, XiPoly::one()).mul(&QPoly::linear(n, 0, xi));
        let lhs = a.mul(&b).derivative(0);
        let rhs = a.derivative(0).mul(&b).add(&a.mul(&b.derivative(0)));
        assert_eq!(lhs, rhs);
        assert_eq!(a.mul(&b).truncated(2).degree(), 2);
        let names = vec!["a".to_string(), "b".to_string()];
        assert_eq!(b.display(&names), "a b: ξ");
        assert_eq!(b.integral().display(&names), "a b: 1/2 ξ^2");
        let _ = int(0);
    }
}
