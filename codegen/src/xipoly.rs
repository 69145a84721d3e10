//! Polynomials in `ξ` with exact rational coefficients, in power form.
//!
//! Exact arithmetic makes the power form harmless here; conversion to the stable
//! shifted-Chebyshev form (for floating-point code) is exact too, and only the final
//! coefficients are rounded to `f64`.

use std::fmt;
use std::ops::{Add, Mul, Neg, Sub};

use num_bigint::BigInt;
use num_integer::Integer;
use num_traits::{One, Zero};

#[cfg(test)]
use crate::rational::ratio;
use crate::rational::{self, Rational};

/// `p(ξ) = Σ_k c[k] ξ^k` with rational `c[k]`; no trailing zeros (the zero polynomial is empty).
#[derive(Clone, Debug, Default, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct XiPoly {
    coeffs: Vec<Rational>,
}

impl XiPoly {
    /// The zero polynomial.
    pub fn zero() -> XiPoly {
        XiPoly { coeffs: Vec::new() }
    }

    /// The constant `c`.
    pub fn constant(c: Rational) -> XiPoly {
        XiPoly::from_coeffs(vec![c])
    }

    /// The constant 1.
    pub fn one() -> XiPoly {
        XiPoly::constant(Rational::one())
    }

    /// `ξ^k`.
    pub fn monomial(k: usize) -> XiPoly {
        let mut coeffs = vec![Rational::zero(); k + 1];
        coeffs[k] = Rational::one();
        XiPoly { coeffs }
    }

    /// From power-form coefficients (trailing zeros are dropped).
    pub fn from_coeffs(mut coeffs: Vec<Rational>) -> XiPoly {
        while coeffs.last().is_some_and(Zero::is_zero) {
            coeffs.pop();
        }
        XiPoly { coeffs }
    }

    /// Power-form coefficients, lowest degree first.
    pub fn coeffs(&self) -> &[Rational] {
        &self.coeffs
    }

    /// `true` for the zero polynomial.
    pub fn is_zero(&self) -> bool {
        self.coeffs.is_empty()
    }

    /// Degree (0 for constants and for zero).
    pub fn degree(&self) -> usize {
        self.coeffs.len().saturating_sub(1)
    }

    /// `(N, D)` with `p = N / D`: integer numerators over the least common denominator.
    pub fn integer_form(&self) -> (Vec<BigInt>, BigInt) {
        let denominator = self
            .coeffs
            .iter()
            .fold(BigInt::one(), |d, c| d.lcm(c.denom()));
        let numerators = self
            .coeffs
            .iter()
            .map(|c| c.numer() * (&denominator / c.denom()))
            .collect();
        (numerators, denominator)
    }

    /// `c · p`.
    pub fn scale(&self, c: &Rational) -> XiPoly {
        if c.is_zero() {
            return XiPoly::zero();
        }
        XiPoly {
            coeffs: self.coeffs.iter().map(|a| a * c).collect(),
        }
    }

    /// `e · p` for a small integer `e` (an exponent a derivative brings down), by
    /// [`rational::times_integer`].
    pub fn times_integer(&self, e: u32) -> XiPoly {
        XiPoly::from_coeffs(
            self.coeffs
                .iter()
                .map(|c| rational::times_integer(c, e))
                .collect(),
        )
    }

    /// `∫_0^ξ p(s) ds`.
    pub fn integral(&self) -> XiPoly {
        if self.is_zero() {
            return XiPoly::zero();
        }
        let mut coeffs = Vec::with_capacity(self.coeffs.len() + 1);
        coeffs.push(Rational::zero());
        for (k, c) in self.coeffs.iter().enumerate() {
            coeffs.push(rational::over_integer(c, k as u32 + 1));
        }
        XiPoly { coeffs }
    }

    /// `p(x)` for rational `x`, by Horner's rule (exact).
    pub fn eval(&self, x: &Rational) -> Rational {
        self.coeffs
            .iter()
            .rev()
            .fold(Rational::zero(), |acc, c| acc * x + c)
    }

    /// `p(1)`: the sum of the coefficients.
    pub fn at_tip(&self) -> Rational {
        self.coeffs.iter().fold(Rational::zero(), |acc, c| acc + c)
    }

    /// Exact shifted-Chebyshev coefficients: `p(ξ) = Σ_k a[k] T_k(2ξ − 1)`.
    ///
    /// Uses `4^k ξ^k = Σ_j M[k][j] T_j` with integer `M` (from `ξ = (T_0 + T_1)/2` and
    /// `T_1 T_n = (T_{n+1} + T_{|n−1|})/2`), so that with a common denominator `D` of
    /// the coefficients the conversion is integer arithmetic:
    /// `a[j] = Σ_k (D c_k) 4^(K−k) M[k][j] / (D 4^K)`.
    pub fn to_chebyshev(&self) -> Vec<Rational> {
        if self.coeffs.is_empty() {
            return Vec::new();
        }
        let degree = self.coeffs.len() - 1;
        let table = power_to_chebyshev_table(degree);
        let denominator = self
            .coeffs
            .iter()
            .fold(BigInt::one(), |acc, c| acc.lcm(c.denom()));
        let mut numerators = vec![BigInt::zero(); degree + 1];
        for (k, c) in self.coeffs.iter().enumerate() {
            if c.is_zero() {
                continue;
            }
            let scaled: BigInt = (c.numer() * (&denominator / c.denom())) << (2 * (degree - k));
            for (j, m) in table[k].iter().enumerate() {
                if !m.is_zero() {
                    numerators[j] += &scaled * m;
                }
            }
        }
        let common = denominator << (2 * degree);
        let mut result: Vec<Rational> = numerators
            .into_iter()
            .map(|n| Rational::new(n, common.clone()))
            .collect();
        while result.last().is_some_and(Zero::is_zero) {
            result.pop();
        }
        result
    }
}

/// Rows `k = 0..=degree` of the integer table `4^k ξ^k = Σ_j M[k][j] T_j(2ξ − 1)`,
/// cached per thread (the generator converts many polynomials of the same degrees).
fn power_to_chebyshev_table(degree: usize) -> std::rc::Rc<Vec<Vec<BigInt>>> {
    thread_local! {
        static TABLE: std::cell::RefCell<std::rc::Rc<Vec<Vec<BigInt>>>> =
            std::cell::RefCell::new(std::rc::Rc::new(vec![vec![BigInt::one()]]));
    }
    TABLE.with(|cell| {
        if cell.borrow().len() <= degree {
            let mut rows = (**cell.borrow()).clone();
            while rows.len() <= degree {
                // 4 ξ · (Σ_n m_n T_n) = Σ_n m_n (2 T_n + T_{n+1} + T_{|n−1|}).
                let last = rows.last().expect("row 0 exists");
                let mut next = vec![BigInt::zero(); last.len() + 1];
                for (n, m) in last.iter().enumerate() {
                    next[n] += m * 2;
                    next[n + 1] += m;
                    next[n.abs_diff(1)] += m;
                }
                rows.push(next);
            }
            *cell.borrow_mut() = std::rc::Rc::new(rows);
        }
        cell.borrow().clone()
    })
}

impl Add for &XiPoly {
    type Output = XiPoly;
    fn add(self, other: &XiPoly) -> XiPoly {
        let n = self.coeffs.len().max(other.coeffs.len());
        let zero = Rational::zero();
        let coeffs = (0..n)
            .map(|k| self.coeffs.get(k).unwrap_or(&zero) + other.coeffs.get(k).unwrap_or(&zero))
            .collect();
        XiPoly::from_coeffs(coeffs)
    }
}

impl Sub for &XiPoly {
    type Output = XiPoly;
    fn sub(self, other: &XiPoly) -> XiPoly {
        self + &(-other)
    }
}

impl Neg for &XiPoly {
    type Output = XiPoly;
    fn neg(self) -> XiPoly {
        XiPoly {
            coeffs: self.coeffs.iter().map(|c| -c).collect(),
        }
    }
}

impl Mul for &XiPoly {
    type Output = XiPoly;
    fn mul(self, other: &XiPoly) -> XiPoly {
        if self.is_zero() || other.is_zero() {
            return XiPoly::zero();
        }
        // Over common denominators: an integer convolution, one reduction per
        // coefficient instead of two per product (exact either way).
        let (a, da) = self.integer_form();
        let (b, db) = other.integer_form();
        let mut numerators = vec![BigInt::zero(); a.len() + b.len() - 1];
        for (i, x) in a.iter().enumerate() {
            if x.is_zero() {
                continue;
            }
            for (j, y) in b.iter().enumerate() {
                numerators[i + j] += x * y;
            }
        }
        let denominator = da * db;
        XiPoly::from_coeffs(
            numerators
                .into_iter()
                .map(|n| Rational::new(n, denominator.clone()))
                .collect(),
        )
    }
}

impl fmt::Display for XiPoly {
    /// Readable algebra, lowest degree first: `1/2 ξ − 3 ξ^2`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.is_zero() {
            return f.write_str("0");
        }
        let mut first = true;
        for (k, c) in self.coeffs.iter().enumerate() {
            if c.is_zero() {
                continue;
            }
            let negative = c < &Rational::zero();
            let magnitude = if negative { -c } else { c.clone() };
            match (first, negative) {
                (true, true) => f.write_str("-")?,
                (true, false) => {}
                (false, true) => f.write_str(" - ")?,
                (false, false) => f.write_str(" + ")?,
            }
            first = false;
            let text = rational::to_exact_string(&magnitude);
            match k {
                0 => f.write_str(&text)?,
                _ => {
                    if !magnitude.is_one() {
                        write!(f, "{text} ")?;
                    }
                    if k == 1 {
                        f.write_str("ξ")?
                    } else {
                        write!(f, "ξ^{k}")?
                    }
                }
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rational::int;

    #[test]
    fn chebyshev_form_is_exact() {
        // ξ² = (3 T0 + 4 T1 + T2)/8 for T_k(2ξ − 1).
        assert_eq!(
            XiPoly::monomial(2).to_chebyshev(),
            vec![ratio(3, 8), ratio(1, 2), ratio(1, 8)]
        );
        // Random polynomial: compare values at rational points via T_k recurrence.
        let p = XiPoly::from_coeffs(vec![
            ratio(3, 7),
            int(-2),
            ratio(5, 3),
            int(0),
            ratio(-11, 13),
        ]);
        let a = p.to_chebyshev();
        for num in 0..=8 {
            let xi = ratio(num, 8);
            let x = &xi * int(2) - int(1);
            let mut t = vec![int(1), x.clone()];
            for k in 2..a.len() {
                let next = &x * int(2) * &t[k - 1] - &t[k - 2];
                t.push(next);
            }
            let value: Rational = a.iter().zip(&t).map(|(a, t)| a * t).sum();
            assert_eq!(value, p.eval(&xi));
        }
    }

    #[test]
    fn integral_and_product() {
        let p = XiPoly::from_coeffs(vec![int(1), int(2)]);
        assert_eq!((&p * &p).coeffs(), &[int(1), int(4), int(4)]);
        assert_eq!(p.integral().coeffs(), &[int(0), int(1), int(1)]);
        assert_eq!(p.integral().at_tip(), int(2));
        assert_eq!(
            format!("{}", &p - &XiPoly::monomial(3).scale(&ratio(1, 2))),
            "1 + 2 ξ - 1/2 ξ^3"
        );
    }
}
