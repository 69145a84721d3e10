//! A geometrically exact reference for the spin-up benchmark: the inextensible
//! Euler–Bernoulli cantilever as a chain of `N` rigid uniform rods (a discrete elastica),
//! each at its absolute angle `α_k`, with no small-angle or small-`q` approximation and
//! nothing of ritz's kinematics, dynamics or integrators.
//!
//! Rod `k` spans arc length `[(k − 1)Δ, kΔ]`, `Δ = L/N`, mass `m = ρA Δ`, rotary inertia
//! `m Δ²/12` about its centre. The bending energy is carried by rotational springs between
//! neighbouring rods, `EI/Δ`, and between the hub and the first rod, `2EI/Δ` (the rod's
//! angle is the beam's slope at its midpoint, `Δ/2` from the clamp), so the chain is a
//! second-order discretisation of `½∫EI θ'² ds`. The hub's prescribed angle `Θ(t)` enters
//! only through that root spring: with absolute angles the inertial kinetic energy is
//! `T = ½ Σ_jl M_jl(α) α̇_j α̇_l`, `M_jl = c_jl cos(α_j − α_l) + δ_jl m Δ²/12`,
//! `c_jl = m Σ_k a_kj a_kl` (`a_kj = Δ` for `j < k`, `Δ/2` for `j = k`), and Lagrange's
//! equations are
//!
//! ```text
//! Σ_l M_jl α̈_l + Σ_l c_jl sin(α_j − α_l) α̇_l² + ∂V/∂α_j = 0.
//! ```
//!
//! Integrated by classical RK4 with a step below the chain's highest frequency. The tip
//! deflection in the hub frame is the component along `e2(Θ)` of `Σ_k Δ e(α_k)`.

use ritz::nalgebra::{DMatrix, DVector};

use crate::spin_up_reference::SpinUpCase;

/// The result of one chain run.
#[derive(Clone, Debug, PartialEq)]
pub struct ChainRun {
    /// `max |u2|` of the tip in the hub frame, sampled every step (m).
    pub peak: f64,
    /// Its time (s).
    pub t_peak: f64,
    /// Steps taken.
    pub steps: usize,
}

/// The chain of `links` rods for `case`, integrated with `steps_per_second` RK4 steps a
/// second (it must resolve the highest frequency, about `7.5 N² √(EI/ρA)/L²·…`; see
/// [`stable_step`]).
pub fn simulate(case: &SpinUpCase, links: usize, step: f64) -> ChainRun {
    let n = links;
    let delta = case.length / n as f64;
    let m = case.rho_a * delta;
    let inertia = m * delta * delta / 12.0;
    let spring = |k: usize| {
        if k == 0 {
            2.0 * case.ei / delta
        } else {
            case.ei / delta
        }
    };
    // c_jl = m Σ_{k ≥ max(j, l)} a_kj a_kl.
    let c = DMatrix::from_fn(n, n, |j, l| {
        let (lo, hi) = (j.min(l), j.max(l));
        let at_hi = if lo < hi {
            delta * 0.5 * delta
        } else {
            0.25 * delta * delta
        };
        m * (at_hi + (n - 1 - hi) as f64 * delta * delta)
    });
    let rate = |t: f64, y: &DVector<f64>| -> DVector<f64> {
        let (alpha, omega) = (y.rows(0, n), y.rows(n, n));
        let theta = case.hub_angle(t);
        let mut mass = DMatrix::zeros(n, n);
        let mut rhs = DVector::zeros(n);
        for j in 0..n {
            for l in 0..n {
                let d = alpha[j] - alpha[l];
                mass[(j, l)] = c[(j, l)] * d.cos() + if j == l { inertia } else { 0.0 };
                rhs[j] -= c[(j, l)] * d.sin() * omega[l] * omega[l];
            }
            let below = if j == 0 { theta } else { alpha[j - 1] };
            rhs[j] -= spring(j) * (alpha[j] - below);
            if j + 1 < n {
                rhs[j] += spring(j + 1) * (alpha[j + 1] - alpha[j]);
            }
        }
        let accel = mass
            .lu()
            .solve(&rhs)
            .expect("the chain's mass matrix is regular");
        let mut out = DVector::zeros(2 * n);
        out.rows_mut(0, n).copy_from(&omega);
        out.rows_mut(n, n).copy_from(&accel);
        out
    };
    let deflection = |t: f64, y: &DVector<f64>| -> f64 {
        let theta = case.hub_angle(t);
        // Σ Δ e(α_k) · e2(Θ) = Σ Δ sin(α_k − Θ).
        (0..n).map(|k| delta * (y[k] - theta).sin()).sum()
    };
    let mut y = DVector::zeros(2 * n);
    let steps = (case.duration / step).ceil() as usize;
    let h = case.duration / steps as f64;
    let (mut peak, mut t_peak) = (0.0_f64, 0.0);
    for i in 0..steps {
        let t = i as f64 * h;
        let k1 = rate(t, &y);
        let k2 = rate(t + 0.5 * h, &(&y + &k1 * (0.5 * h)));
        let k3 = rate(t + 0.5 * h, &(&y + &k2 * (0.5 * h)));
        let k4 = rate(t + h, &(&y + &k3 * h));
        y += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0);
        let u2 = deflection(t + h, &y).abs();
        if u2 > peak {
            (peak, t_peak) = (u2, t + h);
        }
    }
    ChainRun {
        peak,
        t_peak,
        steps,
    }
}

/// A stable RK4 step for `links` rods: a quarter of `2.8/ω_max` with the bound
/// `ω_max² ≤ 4 (2EI/Δ)/(m Δ²/12)·4` of the stiffest spring on the lightest rod.
pub fn stable_step(case: &SpinUpCase, links: usize) -> f64 {
    let delta = case.length / links as f64;
    let m = case.rho_a * delta;
    let omega_max = (16.0 * 2.0 * case.ei / delta / (m * delta * delta / 12.0)).sqrt();
    0.25 * 2.8 / omega_max
}
