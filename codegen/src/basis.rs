//! Trial-function bases, exact.

use num_bigint::BigInt;
use num_traits::One;
use ritz::Basis;

use crate::rational::{Rational, int};
use crate::xipoly::XiPoly;

/// Binomial coefficient `C(n, k)` as an exact integer.
fn binomial(n: u64, k: u64) -> BigInt {
    if k > n {
        return BigInt::from(0);
    }
    let mut acc = BigInt::one();
    for i in 0..k {
        acc = acc * BigInt::from(n - i) / BigInt::from(i + 1);
    }
    acc
}

/// The Jacobi polynomial `P_n^(α,β)(2ξ − 1)`, exact:
/// `Σ_s C(n+α, n−s) C(n+β, s) (ξ − 1)^s ξ^(n−s)` (with `(x ∓ 1)/2 = ξ − 1, ξ`).
pub fn shifted_jacobi(n: usize, alpha: u64, beta: u64) -> XiPoly {
    let n64 = n as u64;
    let xi_minus_one = XiPoly::from_coeffs(vec![int(-1), int(1)]);
    let mut sum = XiPoly::zero();
    for s in 0..=n {
        let weight = binomial(n64 + alpha, n64 - s as u64) * binomial(n64 + beta, s as u64);
        let mut term = XiPoly::monomial(n - s);
        for _ in 0..s {
            term = &term * &xi_minus_one;
        }
        sum = &sum + &term.scale(&Rational::from_integer(weight));
    }
    sum
}

/// Trial function `ψ_i` of `basis`:
/// - `Legendre`: `P_i(2ξ − 1)`;
/// - `ClampedFree`: `(1 − ξ) P_i^(2,0)(2ξ − 1)`, orthogonal on `[0, 1]` (the Jacobi weight
///   `(1 − x)²` is the square of the factor) and zero at the free end;
/// - `Monomial`: `ξ^i`.
pub fn trial_function(basis: Basis, i: usize) -> XiPoly {
    match basis {
        Basis::Legendre => shifted_jacobi(i, 0, 0),
        Basis::ClampedFree => {
            let one_minus_xi = XiPoly::from_coeffs(vec![int(1), int(-1)]);
            &one_minus_xi * &shifted_jacobi(i, 2, 0)
        }
        Basis::Monomial => XiPoly::monomial(i),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rational::ratio;
    use num_traits::Zero;

    #[test]
    fn legendre_matches_known_polynomials() {
        // P_2(2ξ − 1) = 6ξ² − 6ξ + 1.
        assert_eq!(
            trial_function(Basis::Legendre, 2).coeffs(),
            &[int(1), int(-6), int(6)]
        );
        // P_n(1) = 1 at the tip, P_n(−1) = (−1)^n at the root.
        for n in 0..12 {
            let p = trial_function(Basis::Legendre, n);
            assert_eq!(p.at_tip(), int(1));
            assert_eq!(p.eval(&int(0)), int(if n % 2 == 0 { 1 } else { -1 }));
        }
    }

    #[test]
    fn bases_are_orthogonal_where_claimed_and_clamped_free_vanishes_at_tip() {
        for basis in [Basis::Legendre, Basis::ClampedFree] {
            for i in 0..7 {
                for j in 0..i {
                    let product = &trial_function(basis, i) * &trial_function(basis, j);
                    assert!(product.integral().at_tip().is_zero(), "{basis} {i} {j}");
                }
            }
        }
        for i in 0..7 {
            assert!(trial_function(Basis::ClampedFree, i).at_tip().is_zero());
        }
        assert_eq!(trial_function(Basis::Monomial, 3).coeffs()[3], ratio(1, 1));
    }
}
