//! Polynomials in `ξ` with exact rational coefficients, in power form.
//!
//! Exact arithmetic makes the power form harmless here; conversion to the stable
//! shifted-Chebyshev form (for floating-point code) is exact too, and only the final
//! coefficients are rounded to `f64`.

use std::fmt;
use std::ops::{Add, Mul, Neg, Sub};

use num_traits::{One, Zero};

use crate::rational::{self, Rational, int, ratio};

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

    /// `c · p`.
    pub fn scale(&self, c: &Rational) -> XiPoly {
        if c.is_zero() {
            return XiPoly::zero();
        }
        XiPoly {
            coeffs: self.coeffs.iter().map(|a| a * c).collect(),
        }
    }

    /// `∫_0^ξ p(s) ds`.
    pub fn integral(&self) -> XiPoly {
        if self.is_zero() {
            return XiPoly::zero();
        }
        let mut coeffs = Vec::with_capacity(self.coeffs.len() + 1);
        coeffs.push(Rational::zero());
        for (k, c) in self.coeffs.iter().enumerate() {
            coeffs.push(c / int(k as i64 + 1));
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
    /// Built from `ξ^k` by repeated multiplication with `ξ = (T_0 + T_1)/2` and
    /// `T_1 T_n = (T_{n+1} + T_{|n−1|})/2`.
    pub fn to_chebyshev(&self) -> Vec<Rational> {
        let mut result = vec![Rational::zero(); self.coeffs.len()];
        let mut power = vec![Rational::one()]; // ξ^k in T form
        for (k, c) in self.coeffs.iter().enumerate() {
            if k > 0 {
                let mut next = vec![Rational::zero(); power.len() + 1];
                let half = ratio(1, 2);
                let quarter = ratio(1, 4);
                for (n, a) in power.iter().enumerate() {
                    if a.is_zero() {
                        continue;
                    }
                    next[n] += a * &half;
                    next[n + 1] += a * &quarter;
                    next[n.abs_diff(1)] += a * &quarter;
                }
                power = next;
            }
            if !c.is_zero() {
                for (n, a) in power.iter().enumerate() {
                    result[n] += a * c;
                }
            }
        }
        while result.last().is_some_and(Zero::is_zero) {
            result.pop();
        }
        result
    }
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
        let mut coeffs = vec![Rational::zero(); self.coeffs.len() + other.coeffs.len() - 1];
        for (i, a) in self.coeffs.iter().enumerate() {
            if a.is_zero() {
                continue;
            }
            for (j, b) in other.coeffs.iter().enumerate() {
                coeffs[i + j] += a * b;
            }
        }
        XiPoly::from_coeffs(coeffs)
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
