//! Prescribed hub motion: a rotation `θ(t)` about the body axis `e3`, which stays fixed
//! in space. The body frame then has angular velocity `θ̇ e3` and angular acceleration
//! `θ̈ e3`.
//!
//! The spin-up manoeuvre is that of Kane, Ryan & Banerjee (1987):
//!
//! ```text
//! θ(t) = (Ω/T) [t²/2 + (T/2π)² (cos(2πt/T) − 1)]    for 0 ≤ t ≤ T,
//! θ(t) = Ω (t − T/2)                                 for t > T,
//! ```
//!
//! so `θ̇ = (Ω/T) [t − (T/2π) sin(2πt/T)]` and `θ̈ = (Ω/T) [1 − cos(2πt/T)]` during the
//! ramp: the rate rises smoothly from 0 to `Ω`, and angle, rate and acceleration are
//! continuous at `t = T` (`θ = ΩT/2`, `θ̇ = Ω`, `θ̈ = 0`).

use std::f64::consts::PI;

use nalgebra::Vector3;

/// Hub angle, rate and acceleration at time t.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HubState {
    /// `θ` (rad).
    pub angle: f64,
    /// `θ̇` (rad/s).
    pub rate: f64,
    /// `θ̈` (rad/s²).
    pub acceleration: f64,
}

/// A prescribed hub rotation about `e3`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Prescribed {
    /// Hub at rest: `θ ≡ 0`.
    Fixed,
    /// `θ = Ω t` (for every `t`, negative included).
    ConstantRate {
        /// `Ω` (rad/s).
        rate: f64,
    },
    /// Kane–Ryan–Banerjee spin-up to `Ω` over `T` (module docs); at rest for `t < 0`.
    /// `ramp ≤ 0` gives the `T → 0` limit, a jump to the constant rate at `t = 0`.
    SpinUp {
        /// Final rate `Ω` (rad/s).
        rate: f64,
        /// Ramp duration `T` (s).
        ramp: f64,
    },
}

const REST: HubState = HubState {
    angle: 0.0,
    rate: 0.0,
    acceleration: 0.0,
};

impl Prescribed {
    /// Hub angle, rate and acceleration at time `t`: exact closed forms, the rate and
    /// acceleration the exact derivatives of the angle.
    pub fn state(&self, t: f64) -> HubState {
        match *self {
            Prescribed::Fixed => REST,
            Prescribed::ConstantRate { rate } => HubState {
                angle: rate * t,
                rate,
                acceleration: 0.0,
            },
            Prescribed::SpinUp { rate, ramp } => {
                if t < 0.0 {
                    REST
                } else if ramp <= 0.0 || t > ramp {
                    // Also the T → 0 limit, where the angle is Ω t.
                    HubState {
                        angle: rate * (t - 0.5 * ramp.max(0.0)),
                        rate,
                        acceleration: 0.0,
                    }
                } else {
                    spin_up_ramp(rate, ramp, t)
                }
            }
        }
    }
}

/// The ramp branch (`0 ≤ t ≤ T`) of the spin-up, written with `x = 2πt/T` as
/// `θ = (ΩT/4π²) (x²/2 + cos x − 1)`, `θ̇ = (Ω/2π) (x − sin x)`, `θ̈ = (2Ω/T) sin²(x/2)`.
/// For `|x| < 1` the two differences are summed as Taylor series: written directly they
/// cancel catastrophically near `t = 0` (`θ ≈ Ω π² t⁴ / 6T³`).
fn spin_up_ramp(rate: f64, ramp: f64, t: f64) -> HubState {
    let x = 2.0 * PI * t / ramp;
    let (g, s) = if x.abs() < 1.0 {
        let x2 = x * x;
        // g = Σ_{k≥2} (−1)^k x^{2k} / (2k)!,  s = Σ_{k≥1} (−1)^{k+1} x^{2k+1} / (2k+1)!
        let mut term_g = x2 * x2 / 24.0;
        let mut term_s = x2 * x / 6.0;
        let (mut g, mut s) = (0.0, 0.0);
        for k in 2..14 {
            g += term_g;
            s += term_s;
            let k = k as f64;
            term_g *= -x2 / ((2.0 * k + 1.0) * (2.0 * k + 2.0));
            term_s *= -x2 / (2.0 * k * (2.0 * k + 1.0));
        }
        (g, s)
    } else {
        (0.5 * x * x + x.cos() - 1.0, x - x.sin())
    };
    let half = (0.5 * x).sin();
    HubState {
        angle: rate * ramp / (4.0 * PI * PI) * g,
        rate: rate / (2.0 * PI) * s,
        acceleration: 2.0 * rate / ramp * half * half,
    }
}

/// The motion of the body (hub) frame that drives the link, in body components: what a
/// moving base — this hub, or later the previous link of a chain — imposes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BaseMotion {
    /// Angular velocity `ω`, rad/s.
    pub omega: Vector3<f64>,
    /// Angular acceleration `α`, rad/s².
    pub alpha: Vector3<f64>,
    /// Acceleration of the frame's origin, m/s².
    pub origin_acceleration: Vector3<f64>,
    /// Gravity `g_b`, m/s² (zero without the gravity effect).
    pub gravity: Vector3<f64>,
}

#[cfg(test)]
mod tests {
    use super::*;

    const OMEGA: f64 = 6.0;
    const RAMP: f64 = 15.0;
    const SPIN_UP: Prescribed = Prescribed::SpinUp {
        rate: OMEGA,
        ramp: RAMP,
    };

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol * (1.0 + b.abs())
    }

    fn assert_state(s: HubState, angle: f64, rate: f64, acceleration: f64) {
        assert!(close(s.angle, angle, 1e-14), "{s:?} vs angle {angle}");
        assert!(close(s.rate, rate, 1e-14), "{s:?} vs rate {rate}");
        assert!(
            close(s.acceleration, acceleration, 1e-14),
            "{s:?} vs acceleration {acceleration}"
        );
    }

    #[test]
    fn spin_up_closed_forms() {
        let (w, t) = (OMEGA, RAMP);
        assert_eq!(SPIN_UP.state(0.0), REST);
        // t = T/2: cos(π) = −1, sin(π) = 0.
        assert_state(
            SPIN_UP.state(0.5 * t),
            w * t / 8.0 - w * t / (2.0 * PI * PI),
            w / 2.0,
            2.0 * w / t,
        );
        assert_state(SPIN_UP.state(t), w * t / 2.0, w, 0.0);
        assert_state(SPIN_UP.state(2.0 * t), 1.5 * w * t, w, 0.0);
        // The numbers of the spin-up benchmark: θ(T) = 45 rad, θ(2T) = 135 rad.
        assert!(close(SPIN_UP.state(t).angle, 45.0, 1e-14));
        assert!(close(SPIN_UP.state(2.0 * t).angle, 135.0, 1e-14));
        // Before the start the hub is at rest.
        assert_eq!(SPIN_UP.state(-1.0), REST);
    }

    #[test]
    fn spin_up_small_times_are_accurate() {
        // θ = (ΩT/4π²)(x⁴/24 − x⁶/720 + …): the leading terms, with x = 2πt/T.
        for t in [1e-6, 1e-3, 0.1, 1.0] {
            let x = 2.0 * PI * t / RAMP;
            let s = SPIN_UP.state(t);
            let angle = OMEGA * RAMP / (4.0 * PI * PI) * (x.powi(4) / 24.0 - x.powi(6) / 720.0);
            let rate = OMEGA / (2.0 * PI) * (x.powi(3) / 6.0 - x.powi(5) / 120.0);
            let acceleration = OMEGA / RAMP * (x * x / 2.0 - x.powi(4) / 24.0);
            let next = x.powi(4) / 30.0; // relative size of the next omitted terms
            assert!((s.angle / angle - 1.0).abs() <= next + 1e-14, "t = {t}");
            assert!((s.rate / rate - 1.0).abs() <= next + 1e-14, "t = {t}");
            assert!((s.acceleration / acceleration - 1.0).abs() <= next + 1e-14);
        }
        // The two evaluations agree where they meet (|x| = 1).
        for x in [0.999_999, 1.000_001] {
            let t = x * RAMP / (2.0 * PI);
            let series = SPIN_UP.state(t * (1.0 - 2e-6)).angle;
            let direct = SPIN_UP.state(t * (1.0 + 2e-6)).angle;
            let slope = SPIN_UP.state(t).rate;
            assert!((direct - series - slope * 4e-6 * t).abs() < 1e-12 * series);
        }
    }

    #[test]
    fn spin_up_derivatives_match_finite_differences() {
        let d = 1e-4;
        for t in [0.3, 1.0, 2.4, 5.0, 7.5, 11.0, 14.9, 16.0, 20.0] {
            let s = SPIN_UP.state(t);
            let (m, p) = (SPIN_UP.state(t - d), SPIN_UP.state(t + d));
            let rate = (p.angle - m.angle) / (2.0 * d);
            let acceleration = (p.rate - m.rate) / (2.0 * d);
            let second = (p.angle - 2.0 * s.angle + m.angle) / (d * d);
            assert!(close(s.rate, rate, 1e-8), "t = {t}: {} vs {rate}", s.rate);
            assert!(close(s.acceleration, acceleration, 1e-8), "t = {t}");
            assert!(close(s.acceleration, second, 1e-5), "t = {t}: {second}");
        }
    }

    #[test]
    fn spin_up_is_continuous_at_the_end_of_the_ramp() {
        let ramp = spin_up_ramp(OMEGA, RAMP, RAMP);
        let after = SPIN_UP.state(RAMP * (1.0 + 1e-15));
        assert!(close(ramp.angle, after.angle, 1e-13));
        assert!(close(ramp.rate, after.rate, 1e-13));
        assert!(ramp.acceleration.abs() < 1e-13 && after.acceleration == 0.0);
        let (before, after) = (SPIN_UP.state(RAMP - 1e-7), SPIN_UP.state(RAMP + 1e-7));
        assert!((after.angle - before.angle - 2e-7 * OMEGA).abs() < 1e-10);
        assert!((before.rate - after.rate).abs() < 1e-10);
        assert!((before.acceleration - after.acceleration).abs() < 1e-10);
    }

    #[test]
    fn fixed_constant_rate_and_instant_spin_up() {
        assert_eq!(Prescribed::Fixed.state(3.0), REST);
        let c = Prescribed::ConstantRate { rate: 2.0 };
        assert_state(c.state(1.5), 3.0, 2.0, 0.0);
        let instant = Prescribed::SpinUp {
            rate: 2.0,
            ramp: 0.0,
        };
        assert_state(instant.state(1.5), 3.0, 2.0, 0.0);
        assert_eq!(instant.state(-1.0), REST);
    }
}
