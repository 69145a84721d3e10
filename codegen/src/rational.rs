//! Exact rationals and their one-time conversion to `f64`.

use num_bigint::BigInt;
use num_integer::Integer;
use num_traits::{One, Signed, ToPrimitive, Zero};

/// An exact rational of arbitrary precision: coefficients never overflow.
pub type Rational = num_rational::BigRational;

/// `n / d` as a [`Rational`].
pub fn ratio(n: i64, d: i64) -> Rational {
    Rational::new(BigInt::from(n), BigInt::from(d))
}

/// The integer `n` as a [`Rational`].
pub fn int(n: i64) -> Rational {
    Rational::from_integer(BigInt::from(n))
}

/// `r · e` for a small non-negative integer `e` (an exponent brought down by a
/// derivative), reduced without a general `gcd`: with `r = p/q` in lowest terms and
/// `g = gcd(e, q mod e)` (= `gcd(e, q)`), `r · e = (p · e/g) / (q/g)`, again in lowest
/// terms since `gcd(e/g, q/g) = 1`.
pub fn times_integer(r: &Rational, e: u32) -> Rational {
    if e == 0 || r.is_zero() {
        return Rational::zero();
    }
    if e == 1 {
        return r.clone();
    }
    let remainder = (r.denom() % e).to_u32().expect("below e");
    let g = num_integer::Integer::gcd(&e, &remainder);
    Rational::new_raw(r.numer() * (e / g), r.denom() / g)
}

/// `p/q` (or `p` when `q = 1`), the exact form reported in JSON and snapshots.
pub fn to_exact_string(r: &Rational) -> String {
    if r.denom().is_one() {
        r.numer().to_string()
    } else {
        format!("{}/{}", r.numer(), r.denom())
    }
}

/// The `f64` nearest to `r` (ties to even): the one rounding a coefficient ever gets.
///
/// Works on the exact integers: with `E = ⌊log2 |r|⌋` and the quantum
/// `2^e`, `e = max(E − 52, −1074)`, it rounds `|r| / 2^e` to an integer `N ≤ 2^53` once,
/// using the exact remainder, and returns `N · 2^e` (exact in `f64`). When numerator and
/// denominator both have at most 53 bits they are exact in `f64`, and their IEEE quotient
/// is the correctly rounded value: that is the fast path.
pub fn to_f64(r: &Rational) -> f64 {
    if r.is_zero() {
        return 0.0;
    }
    if r.numer().bits() <= 53
        && r.denom().bits() <= 53
        && let (Some(p), Some(q)) = (r.numer().to_i64(), r.denom().to_i64())
    {
        return p as f64 / q as f64;
    }
    rounded(r)
}

/// `r / d` for a small positive integer `d` (an integral's `1/(k+1)`), reduced without a
/// general `gcd`: with `r = p/q` in lowest terms and `g = gcd(d, |p| mod d)`,
/// `r / d = (p/g) / (q · d/g)`, again in lowest terms.
pub fn over_integer(r: &Rational, d: u32) -> Rational {
    assert!(d > 0, "division by zero");
    if d == 1 || r.is_zero() {
        return r.clone();
    }
    let remainder = (r.numer().magnitude() % d).to_u32().expect("below d");
    let g = num_integer::Integer::gcd(&d, &remainder);
    Rational::new_raw(r.numer() / g, r.denom() * (d / g))
}

/// The `f64` nearest to `a / b` (`b ≠ 0`), rounded once from the exact quotient
/// `(p_a q_b) / (q_a p_b)` without reducing it (rounding does not need lowest terms).
pub fn quotient_to_f64(a: &Rational, b: &Rational) -> f64 {
    let mut numerator = a.numer() * b.denom();
    let mut denominator = a.denom() * b.numer();
    if denominator.is_negative() {
        numerator = -numerator;
        denominator = -denominator;
    }
    to_f64(&Rational::new_raw(numerator, denominator))
}

/// [`to_f64`] on the exact integers alone (the path for numerators or denominators
/// beyond 53 bits).
fn rounded(r: &Rational) -> f64 {
    if r.is_zero() {
        return 0.0;
    }
    let p = r.numer().abs();
    let q = r.denom().clone();
    let shifted = |value: &BigInt, by: i64| -> BigInt {
        if by >= 0 {
            value << (by as u64)
        } else {
            value >> ((-by) as u64)
        }
    };
    let mut floor_log2 = p.bits() as i64 - q.bits() as i64;
    // p/q ≥ 2^E  ⇔  p ≥ q·2^E (or p·2^−E ≥ q).
    let at_least = |e: i64| {
        if e >= 0 {
            p >= shifted(&q, e)
        } else {
            shifted(&p, -e) >= q
        }
    };
    if !at_least(floor_log2) {
        floor_log2 -= 1;
    }
    if floor_log2 > 1023 {
        return if r.is_negative() {
            f64::NEG_INFINITY
        } else {
            f64::INFINITY
        };
    }
    let quantum = (floor_log2 - 52).max(-1074);
    // |r| / 2^quantum = num / den exactly.
    let (num, den) = if quantum >= 0 {
        (p, shifted(&q, quantum))
    } else {
        (shifted(&p, -quantum), q)
    };
    let (mut n, rem) = num.div_rem(&den);
    let twice_rem: BigInt = rem << 1u32;
    let round_up = match twice_rem.cmp(&den) {
        std::cmp::Ordering::Greater => true,
        std::cmp::Ordering::Less => false,
        std::cmp::Ordering::Equal => n.is_odd(),
    };
    if round_up {
        n += 1;
    }
    let magnitude = n.to_u64().expect("at most 2^53") as f64 * pow2(quantum);
    if r.is_negative() {
        -magnitude
    } else {
        magnitude
    }
}

/// `2^e` for `e` in the `f64` range (subnormals included), exactly.
fn pow2(e: i64) -> f64 {
    let mut v = 1.0f64;
    let mut e = e;
    while e > 1000 {
        v *= 2f64.powi(1000);
        e -= 1000;
    }
    while e < -1000 {
        v *= 2f64.powi(-1000);
        e += 1000;
    }
    v * 2f64.powi(e as i32)
}

/// Rust source text of the literal `f64` nearest to `r`: the shortest decimal that
/// round-trips, always with a `.` or an exponent so it reads as a float.
pub fn f64_literal(value: f64) -> String {
    let a = value.abs();
    let text = if a != 0.0 && !(1e-5..1e16).contains(&a) {
        format!("{value:e}")
    } else {
        format!("{value}")
    };
    if text.contains('.') || text.contains('e') || text.contains("inf") || text.contains("NaN") {
        text
    } else {
        format!("{text}.0")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rounding_matches_ieee_division_of_exact_integers() {
        // p and q below 2^53 are exact in f64, and IEEE division rounds p/q correctly.
        let mut seed = 0x2545_f491_4f6c_dd1du64;
        for _ in 0..20_000 {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            let p = (seed >> 11) as i64 - (1 << 52);
            let q = ((seed.rotate_left(29) >> 12) as i64) | 1;
            let expected = p as f64 / q as f64;
            // The exact path on its own, and the fast one `to_f64` takes here.
            assert_eq!(rounded(&ratio(p, q)), expected, "{p}/{q}");
            assert_eq!(to_f64(&ratio(p, q)), expected, "{p}/{q}");
        }
    }

    #[test]
    fn rounding_of_tiny_huge_and_tie_cases() {
        assert_eq!(to_f64(&ratio(1, 3)), 1.0 / 3.0);
        assert_eq!(to_f64(&ratio(-7, 10)), -0.7);
        // 2^53 + 1 is a tie between 2^53 and 2^53 + 2: ties go to even.
        let tie = Rational::from_integer((BigInt::one() << 53u32) + 1);
        assert_eq!(to_f64(&tie), 9007199254740992.0);
        let above = Rational::from_integer((BigInt::one() << 53u32) + 3);
        assert_eq!(to_f64(&above), 9007199254740996.0);
        // 1/64! is far from overflow but far below 1.
        let mut factorial = BigInt::one();
        for k in 1..=64 {
            factorial *= k;
        }
        let inv = Rational::new(BigInt::one(), factorial.clone());
        let expected = 1.0 / factorial.to_f64().unwrap();
        assert!((to_f64(&inv) - expected).abs() <= expected * 2e-16);
        assert_eq!(
            to_f64(&Rational::new(BigInt::one(), BigInt::one() << 1074u32)),
            f64::from_bits(1)
        );
    }

    #[test]
    fn integer_multiples_and_quotients_agree_with_rational_arithmetic() {
        let mut seed = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            seed
        };
        for case in 0..10_000 {
            // Small integers (where an off-by-one shows in the f64) and ones beyond 64
            // bits (the BigInt paths).
            let big = |x: u64| {
                if case % 2 == 0 {
                    BigInt::from(x >> 44)
                } else {
                    BigInt::from(x) * BigInt::from(x >> 7)
                }
            };
            let a = Rational::new(big(next()) - big(next()), big(next()) + 1);
            let b = Rational::new(big(next()) - big(next()), big(next()) + 1);
            let e = (next() % 40) as u32;
            // In lowest terms, as `Ratio`'s own product and quotient: the same numerator
            // and denominator.
            let (product, expected) = (times_integer(&a, e), &a * int(i64::from(e)));
            assert_eq!(
                (product.numer(), product.denom()),
                (expected.numer(), expected.denom()),
                "{a} × {e}"
            );
            let (quotient, expected) = (over_integer(&a, e + 1), &a / int(i64::from(e) + 1));
            assert_eq!(
                (quotient.numer(), quotient.denom()),
                (expected.numer(), expected.denom()),
                "{a} / {}",
                e + 1
            );
            if !b.is_zero() {
                assert_eq!(quotient_to_f64(&a, &b), to_f64(&(&a / &b)), "{a} / {b}");
            }
        }
    }

    #[test]
    fn literals_round_trip_and_read_as_floats() {
        for v in [0.5, 2.0, -0.25, 1.0 / 3.0, 1e-30, 6.02e23, 123456.0] {
            let text = f64_literal(v);
            assert_eq!(text.parse::<f64>().unwrap(), v);
            assert!(text.contains('.') || text.contains('e'), "{text}");
        }
    }
}
