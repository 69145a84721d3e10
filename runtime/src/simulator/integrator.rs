//! Generalized-α time integration (Chung & Hulbert 1993) of second-order systems
//!
//! ```text
//! r(t, q, v, a) = M(q) a − f(t, q, v) = 0,      v = q̇,  a = q̈,
//! ```
//!
//! in the form of Arnold & Brüls (2007), which carries an algorithmic acceleration `ā`
//! next to the true acceleration `a` and enforces the equations of motion exactly at
//! `t_{n+1}`:
//!
//! ```text
//! q_{n+1} = q_n + h v_n + h² (½ − β) ā_n + h² β ā_{n+1}
//! v_{n+1} = v_n + h (1 − γ) ā_n + h γ ā_{n+1}
//! (1 − α_m) ā_{n+1} + α_m ā_n = (1 − α_f) a_{n+1} + α_f a_n
//! r(t_{n+1}, q_{n+1}, v_{n+1}, a_{n+1}) = 0,                  ā_0 = a_0,
//! ```
//!
//! with, for a spectral radius at infinity `ρ∞ ∈ [0, 1]`,
//!
//! ```text
//! α_m = (2ρ∞ − 1)/(ρ∞ + 1),  α_f = ρ∞/(ρ∞ + 1),  γ = ½ − α_m + α_f,  β = ¼ (1 − α_m + α_f)².
//! ```
//!
//! The method is second-order accurate in `q` and `v`, unconditionally stable for linear
//! problems, and damps the modes with `ωh → ∞` by the factor `ρ∞` per step (the
//! amplification matrix has the triple eigenvalue `−ρ∞` there). `ρ∞ = 1` is the
//! trapezoidal rule (`ā = a`): no numerical dissipation, energy conserved exactly for
//! linear systems. `ρ∞ = 0` annihilates the infinitely stiff modes in a few steps.
//! With `ρ∞ < 1` the energy decays over each period but not monotonically step by step:
//! in resolved modes it oscillates within a period (by about `3e-6` relative at `ωh = 0.05`
//! and `4e-4` at `ωh = 0.3` for `ρ∞ = 0.5`), and for `ωh ≫ 1` the first step overshoots in
//! velocity (the energy of a mode with `ωh = 30` grows five-fold in that step before it is
//! damped at `ρ∞` per step).
//!
//! Each step solves for `a_{n+1}` by Newton's method. `q_{n+1}` and `v_{n+1}` are affine
//! in `a_{n+1}`, with slopes `c_q = β h² (1 − α_f)/(1 − α_m)` and
//! `c_v = γ h (1 − α_f)/(1 − α_m)`, so the iteration matrix is
//! `S = ∂r/∂a + c_v ∂r/∂v + c_q ∂r/∂q` (see [`SecondOrderSystem::iteration_matrix`]).

use std::error::Error;
use std::fmt;

use nalgebra::{DMatrix, DVector};

/// A second-order system `r(t, q, v, a) = M(q) a − f(t, q, v) = 0` of dimension `n`.
pub trait SecondOrderSystem {
    /// The number of coordinates `n`.
    fn dimension(&self) -> usize;

    /// Residual r = M(q) a − f(t, q, v), written into `out`.
    ///
    /// All vectors have length `n`. Every entry of `out` must be written.
    fn residual(
        &mut self,
        t: f64,
        q: &DVector<f64>,
        v: &DVector<f64>,
        a: &DVector<f64>,
        out: &mut DVector<f64>,
    );

    /// Iteration matrix `S = ∂r/∂a + coefficient_v ∂r/∂v + coefficient_q ∂r/∂q` at
    /// `(t, q, v, a)`, written into `out` (`n × n`, zero-filled on entry).
    ///
    /// `S` is the derivative of `r(t, q(a), v(a), a)` with respect to `a`, along the
    /// integrator's update, and the coefficients are the slopes of that update:
    /// [`GeneralizedAlpha::step`] passes `coefficient_q = β h² (1 − α_f)/(1 − α_m)` and
    /// `coefficient_v = γ h (1 − α_f)/(1 − α_m)` (a Newmark code would pass `β h²` and
    /// `γ h`: `S` here is the usual `M + γ/(βh) C + 1/(βh²) K` multiplied by the first);
    /// [`State::new`] passes `0, 0`, asking for `S = ∂r/∂a = M(q)`.
    ///
    /// The default implementation is [`finite_difference_iteration_matrix`] (central
    /// differences, `2n` residual evaluations).
    #[allow(clippy::too_many_arguments)]
    fn iteration_matrix(
        &mut self,
        t: f64,
        q: &DVector<f64>,
        v: &DVector<f64>,
        a: &DVector<f64>,
        coefficient_q: f64,
        coefficient_v: f64,
        out: &mut DMatrix<f64>,
    ) {
        finite_difference_iteration_matrix(self, t, q, v, a, coefficient_q, coefficient_v, out);
    }

    /// [`SecondOrderSystem::residual`] and [`SecondOrderSystem::iteration_matrix`] at the
    /// same point, for systems that compute both more cheaply at once (the default calls
    /// the two). [`GeneralizedAlpha::step`] asks for both at a step's first iterate, which
    /// rarely satisfies the tolerance already.
    #[allow(clippy::too_many_arguments)]
    fn residual_and_iteration_matrix(
        &mut self,
        t: f64,
        q: &DVector<f64>,
        v: &DVector<f64>,
        a: &DVector<f64>,
        coefficient_q: f64,
        coefficient_v: f64,
        residual: &mut DVector<f64>,
        matrix: &mut DMatrix<f64>,
    ) {
        self.residual(t, q, v, a, residual);
        self.iteration_matrix(t, q, v, a, coefficient_q, coefficient_v, matrix);
    }

    /// The size of the largest term the last [`SecondOrderSystem::residual`] (or
    /// [`SecondOrderSystem::residual_and_iteration_matrix`]) summed, `‖·‖∞` over its parts
    /// (say inertia, elastic and applied forces): its round-off is about `ε` times this,
    /// so Newton's scale is at least this (see [`Newton`]). The default, `0`, leaves the
    /// scale to the residual's linear extrapolation alone.
    fn largest_residual_term(&self) -> f64 {
        0.0
    }

    /// What [`SecondOrderSystem::residual_and_iteration_matrix`] costs, in residual
    /// evaluations. Above `1`, [`GeneralizedAlpha::step`] may start a step on the
    /// factored iteration matrix of the step before, updated by Broyden's rank-one
    /// formula after each correction, while the corrections such steps need make that
    /// cheaper than a fresh matrix (a system whose matrix is central differences of its
    /// residual, `2n + 1` evaluations). The default, `1`, evaluates the matrix at every
    /// step's first iterate.
    fn iteration_matrix_cost(&self) -> f64 {
        1.0
    }

    /// The fraction of [`Newton::tolerance`] an iterate must reach while a step runs on
    /// the last step's kept matrix ([`SecondOrderSystem::iteration_matrix_cost`]); once
    /// the step evaluates a matrix afresh, the tolerance itself applies. `1` by default
    /// (the tolerance, as on a fresh matrix).
    fn kept_matrix_tolerance(&self) -> f64 {
        1.0
    }

    /// The iteration matrix [`GeneralizedAlpha::step`] falls back to when Newton does not
    /// contract on [`SecondOrderSystem::iteration_matrix`] (an approximate tangent): by
    /// default [`finite_difference_iteration_matrix`], accurate to about `1e-10` relative.
    #[allow(clippy::too_many_arguments)]
    fn refined_iteration_matrix(
        &mut self,
        t: f64,
        q: &DVector<f64>,
        v: &DVector<f64>,
        a: &DVector<f64>,
        coefficient_q: f64,
        coefficient_v: f64,
        out: &mut DMatrix<f64>,
    ) {
        finite_difference_iteration_matrix(self, t, q, v, a, coefficient_q, coefficient_v, out);
    }
}

/// The iteration matrix of [`SecondOrderSystem::iteration_matrix`] by central differences of
/// [`SecondOrderSystem::residual`]: column `j` is the directional derivative of `r` along
/// `(δq, δv, δa) = (coefficient_q, coefficient_v, 1) e_j`,
///
/// ```text
/// S e_j ≈ [r(q + c_q ε e_j, v + c_v ε e_j, a + ε e_j) − r(q − c_q ε e_j, v − c_v ε e_j, a − ε e_j)] / 2ε,
/// ```
///
/// with `ε = ε_mach^{1/3} max(1, |a_j|, |v_j|/c_v, |q_j|/c_q)` (terms with a zero
/// coefficient left out): relative accuracy about `1e-10` for smooth residuals, exact up
/// to round-off for residuals quadratic in the coordinates. Costs `2n` residual
/// evaluations and allocates five `n`-vectors per call.
#[allow(clippy::too_many_arguments)]
pub fn finite_difference_iteration_matrix<S: SecondOrderSystem + ?Sized>(
    system: &mut S,
    t: f64,
    q: &DVector<f64>,
    v: &DVector<f64>,
    a: &DVector<f64>,
    coefficient_q: f64,
    coefficient_v: f64,
    out: &mut DMatrix<f64>,
) {
    let n = q.len();
    let (mut qp, mut vp, mut ap) = (q.clone(), v.clone(), a.clone());
    let (mut plus, mut minus) = (DVector::zeros(n), DVector::zeros(n));
    let relative = f64::EPSILON.cbrt();
    for j in 0..n {
        let e = difference_step(relative, (q[j], v[j], a[j]), coefficient_q, coefficient_v);
        qp[j] = q[j] + coefficient_q * e;
        vp[j] = v[j] + coefficient_v * e;
        ap[j] = a[j] + e;
        system.residual(t, &qp, &vp, &ap, &mut plus);
        qp[j] = q[j] - coefficient_q * e;
        vp[j] = v[j] - coefficient_v * e;
        ap[j] = a[j] - e;
        system.residual(t, &qp, &vp, &ap, &mut minus);
        qp[j] = q[j];
        vp[j] = v[j];
        ap[j] = a[j];
        for i in 0..n {
            out[(i, j)] = (plus[i] - minus[i]) / (2.0 * e);
        }
    }
}

/// The difference step along `(c_q, c_v, 1) e_j` of a finite-difference iteration matrix
/// at `(q_j, v_j, a_j)`: `relative · max(1, |a_j|, |v_j|/c_v, |q_j|/c_q)` (terms with a
/// zero coefficient left out).
pub fn difference_step(
    relative: f64,
    (q, v, a): (f64, f64, f64),
    coefficient_q: f64,
    coefficient_v: f64,
) -> f64 {
    let mut size = a.abs().max(1.0);
    if coefficient_v != 0.0 {
        size = size.max(v.abs() / coefficient_v.abs());
    }
    if coefficient_q != 0.0 {
        size = size.max(q.abs() / coefficient_q.abs());
    }
    relative * size
}

/// Why a step (or the initial state) failed. A failed step leaves the [`State`] unchanged.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum IntegratorError {
    /// [`GeneralizedAlpha::new`] was given `ρ∞` outside `[0, 1]` (or not finite).
    RhoInf(f64),
    /// The iteration matrix at time `t` is singular to working precision or not finite.
    SingularMatrix {
        /// Time (s) at which the matrix was evaluated.
        t: f64,
    },
    /// Newton's method did not reach the tolerance within `max_iterations` corrections.
    NewtonFailed {
        /// Time (s) of the failed step's end.
        t: f64,
        /// Corrections made.
        iterations: usize,
        /// Last residual relative to the residual scale (see [`Newton`]).
        residual: f64,
    },
    /// The residual or the state became NaN or infinite at time `t`.
    NonFinite {
        /// Time (s) at which it happened.
        t: f64,
    },
}

/// `t` rounded to ten significant digits, so `0.30000000000000004` reads `0.3`.
fn seconds(t: f64) -> String {
    match format!("{t:.9e}").parse::<f64>() {
        Ok(rounded) => format!("{rounded}"),
        Err(_) => format!("{t}"),
    }
}

impl fmt::Display for IntegratorError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            IntegratorError::RhoInf(rho) => write!(
                f,
                "spectral radius at infinity rho_inf = {rho} is outside [0, 1]"
            ),
            IntegratorError::SingularMatrix { t } => {
                write!(f, "iteration matrix is singular at t = {} s", seconds(t))
            }
            IntegratorError::NewtonFailed {
                t,
                iterations,
                residual,
            } => write!(
                f,
                "Newton iterations did not converge at t = {} s after {iterations} iteration{} \
                 (relative residual {residual:.1e})",
                seconds(t),
                if iterations == 1 { "" } else { "s" }
            ),
            IntegratorError::NonFinite { t } => {
                write!(f, "residual or state is not finite at t = {} s", seconds(t))
            }
        }
    }
}

impl Error for IntegratorError {}

/// Newton's method for the acceleration `a_{n+1}` of a step.
///
/// Iterate `k` (from `a⁰ = a_n`) is accepted when
///
/// ```text
/// ‖r(aᵏ)‖∞ ≤ tolerance · s,   s = max(‖r̂‖∞, ‖r(a⁰) − r̂‖∞, t),   r̂ = r(a⁰) − S(a⁰) a⁰,
/// ```
///
/// with `t` the largest term the residual sums at `a⁰`
/// ([`SecondOrderSystem::largest_residual_term`], `0` unless the system says): where
/// large terms cancel (a spinning beam's centrifugal and elastic forces), `r̂` is small
/// but the residual's round-off is `ε t`, and a tolerance near round-off must be relative
/// to `t`.
///
/// `r̂` the residual extrapolated linearly from the first iterate to `a_{n+1} = 0` with the
/// iteration matrix there: minus the force at the state the step reaches with
/// `a_{n+1} = 0`, exactly so for a linear system, where `s = max(‖S a_{n+1}‖∞, ‖S a_n‖∞)`:
/// the size of the terms the residual balances, stiff ones included, so a tolerance near
/// round-off (`1e-10`) is reachable. `s` costs one matrix–vector product (the iteration
/// matrix at the first iterate is evaluated with its residual,
/// `SecondOrderSystem::residual_and_iteration_matrix`). Later corrections keep that
/// matrix and its factors while each reduces the residual at least tenfold
/// ([`REUSE_CONTRACTION`]; with the exact tangent, Newton's quadratic convergence makes
/// the matrix of the first iterate good to the square of its first correction). A
/// correction on a matrix of an earlier iterate that does less evaluates the matrix
/// afresh at the current iterate; one on a matrix of the iterate before that reduces the
/// residual less than fourfold ([`CONTRACTION`]) switches to the refined matrix, and
/// between the two the matrix is kept. A linear system converges after one correction.
///
/// The residual must be computable to better than `tolerance · s`: in coordinates where
/// large stiff terms cancel (a stiff spring between absolute coordinates), round-off of
/// `ε ‖K‖ |q|` sets a floor that a tight tolerance cannot get under.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Newton {
    /// Relative tolerance on the residual (above).
    pub tolerance: f64,
    /// Most corrections per step; `0` accepts only the predictor.
    pub max_iterations: usize,
}

impl Default for Newton {
    /// `tolerance = 1e-10`, `max_iterations = 20`.
    fn default() -> Self {
        Newton {
            tolerance: 1e-10,
            max_iterations: 20,
        }
    }
}

/// What a successful step did.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct StepReport {
    /// Newton corrections (iteration-matrix evaluations and solves) made.
    pub iterations: usize,
    /// Whether Newton fell back to [`SecondOrderSystem::refined_iteration_matrix`].
    pub refined: bool,
}

/// Newton switches to the refined iteration matrix when a correction with the iteration
/// matrix of the iterate before reduces the residual by less than this factor.
pub const CONTRACTION: f64 = 0.25;

/// Newton keeps the factored iteration matrix of an earlier iterate while each correction
/// reduces the residual by at least this factor, and evaluates it afresh otherwise.
pub const REUSE_CONTRACTION: f64 = 0.1;

/// A step keeps the last step's matrix at least once in this many (to measure again what
/// keeping costs), however many corrections keeping needed before
/// ([`SecondOrderSystem::iteration_matrix_cost`]).
pub const KEEP_RETRY: usize = 16;

/// The weight of the latest step in the running means of the corrections steps on a kept
/// and on a fresh matrix needed.
const CORRECTIONS_WEIGHT: f64 = 0.125;

/// The generalized-α method with its parameters (module docs).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GeneralizedAlpha {
    rho_inf: f64,
    alpha_m: f64,
    alpha_f: f64,
    beta: f64,
    gamma: f64,
}

impl GeneralizedAlpha {
    /// The Chung–Hulbert parameters for the spectral radius at infinity `rho_inf`:
    /// `1` no numerical dissipation, `0` the strongest.
    ///
    /// # Errors
    /// [`IntegratorError::RhoInf`] unless `0 ≤ rho_inf ≤ 1`.
    pub fn new(rho_inf: f64) -> Result<Self, IntegratorError> {
        if !(0.0..=1.0).contains(&rho_inf) {
            return Err(IntegratorError::RhoInf(rho_inf));
        }
        let alpha_m = (2.0 * rho_inf - 1.0) / (rho_inf + 1.0);
        let alpha_f = rho_inf / (rho_inf + 1.0);
        let gamma = 0.5 - alpha_m + alpha_f;
        let beta = 0.25 * (1.0 - alpha_m + alpha_f).powi(2);
        Ok(GeneralizedAlpha {
            rho_inf,
            alpha_m,
            alpha_f,
            beta,
            gamma,
        })
    }

    /// `(alpha_m, alpha_f, beta, gamma)`.
    pub fn parameters(&self) -> (f64, f64, f64, f64) {
        (self.alpha_m, self.alpha_f, self.beta, self.gamma)
    }

    /// The spectral radius at infinity the method was built with.
    pub fn rho_inf(&self) -> f64 {
        self.rho_inf
    }

    /// The coefficients `(c_q, c_v)` the step of size `h` passes to
    /// [`SecondOrderSystem::iteration_matrix`]: `∂q_{n+1}/∂a_{n+1}` and `∂v_{n+1}/∂a_{n+1}`.
    pub fn coefficients(&self, h: f64) -> (f64, f64) {
        let c = (1.0 - self.alpha_f) / (1.0 - self.alpha_m);
        (self.beta * h * h * c, self.gamma * h * c)
    }

    /// Advances `state` from `t_n` to `t_n + h` (module docs), solving for `a_{n+1}` with
    /// Newton's method from `a_n`.
    ///
    /// # Errors
    /// [`IntegratorError::NewtonFailed`], [`IntegratorError::SingularMatrix`] or
    /// [`IntegratorError::NonFinite`]; `state` is then left as it was.
    ///
    /// # Panics
    /// If `h` is not positive and finite, or the state's dimension is not the system's.
    pub fn step(
        &self,
        system: &mut impl SecondOrderSystem,
        state: &mut State,
        h: f64,
        newton: &Newton,
    ) -> Result<StepReport, IntegratorError> {
        assert!(
            h > 0.0 && h.is_finite(),
            "step size must be positive, got {h}"
        );
        let n = system.dimension();
        state.assert_dimension(n);
        let (am, af, beta, gamma) = self.parameters();
        let c = (1.0 - af) / (1.0 - am);
        let (cq, cv) = self.coefficients(h);
        let state_t = state.t;
        let t1 = state.t + h;
        let State {
            q: q0,
            v: v0,
            a: a0,
            abar: abar0,
            work: w,
            ..
        } = state;

        // The parts of ā, q, v at t_{n+1} that do not depend on a_{n+1}.
        // On slices throughout the step: nalgebra's strided iterators and checked
        // indexing cost more than the arithmetic at a few coordinates.
        let (q0s, v0s, a0s, abar0s) = (
            q0.as_slice(),
            v0.as_slice(),
            a0.as_slice(),
            abar0.as_slice(),
        );
        for (i, ((abar_base, q_base), v_base)) in w
            .abar_base
            .as_mut_slice()
            .iter_mut()
            .zip(w.q_base.as_mut_slice())
            .zip(w.v_base.as_mut_slice())
            .enumerate()
        {
            let abar = (af * a0s[i] - am * abar0s[i]) / (1.0 - am);
            *abar_base = abar;
            *q_base = q0s[i] + h * v0s[i] + h * h * ((0.5 - beta) * abar0s[i] + beta * abar);
            *v_base = v0s[i] + h * ((1.0 - gamma) * abar0s[i] + gamma * abar);
        }
        // The predictor: q̈ extrapolated linearly from the last step when the state is the
        // one it left, else q̈_n.
        w.a.as_mut_slice().copy_from_slice(a0s);
        let left_here = w.last_a_end.as_slice() == a0s
            && w.last_q_end.as_slice() == q0s
            && w.last_v_end.as_slice() == v0s;
        if w.last_t.to_bits() == state_t.to_bits() && left_here {
            // At most one last step ahead (a step much longer than the last would
            // extrapolate far).
            let ratio = (h / w.last_h).min(1.0);
            for ((a, &a0), &start) in
                w.a.as_mut_slice()
                    .iter_mut()
                    .zip(a0s)
                    .zip(w.last_a_start.as_slice())
            {
                *a += ratio * (a0 - start);
            }
        }
        // The last step's factored matrix, when its cost says so
        // (`iteration_matrix_cost`), it was made for this `h` and this step starts where
        // that one ended (the driver may set `t` to the exact step time, an ulp from
        // `t + h`).
        let matrix_cost = system.iteration_matrix_cost();
        let kept = matrix_cost > 1.0
            && (h - w.matrix_h).abs() <= 1e-9 * h
            && (w.last_t - state_t).abs() <= 4.0 * f64::EPSILON * state_t.abs()
            && left_here
            && newton.max_iterations >= 2
            && (1.0 + w.kept_corrections < matrix_cost + w.fresh_corrections
                || w.steps_since_kept >= KEEP_RETRY);
        w.matrix_h = f64::NAN;
        let kept_acceptance = system.kept_matrix_tolerance();
        let mut scale = 0.0;
        let mut iterations = 0;
        let mut previous = f64::INFINITY;
        let mut refined = false;
        // The iterate at which the factored iteration matrix was evaluated (`None`: the
        // last step's).
        let mut matrix_at = (!kept).then_some(0);
        loop {
            for (((q, v), (q_base, v_base)), a) in
                w.q.as_mut_slice()
                    .iter_mut()
                    .zip(w.v.as_mut_slice())
                    .zip(w.q_base.as_slice().iter().zip(w.v_base.as_slice()))
                    .zip(w.a.as_slice())
            {
                *q = q_base + cq * a;
                *v = v_base + cv * a;
            }
            // At the first iterate, the iteration matrix with the residual (unless kept).
            if iterations == 0 && !kept {
                w.s.fill(0.0);
                system.residual_and_iteration_matrix(
                    t1, &w.q, &w.v, &w.a, cq, cv, &mut w.r, &mut w.s,
                );
            } else {
                system.residual(t1, &w.q, &w.v, &w.a, &mut w.r);
            }
            // `f64::max` drops NaN: the norm alone would not show one.
            if !(all_finite(&w.r) && all_finite(&w.q) && all_finite(&w.v)) {
                return Err(IntegratorError::NonFinite { t: t1 });
            }
            let norm = norm_inf(w.r.as_slice());
            if iterations == 0 {
                // r̂ by linear extrapolation from the first iterate: r(a⁰) − S(a⁰) a⁰.
                w.r_hat.as_mut_slice().copy_from_slice(w.r.as_slice());
                for (column, &aj) in w.s.as_slice().chunks_exact(n).zip(w.a.as_slice()) {
                    for (r_hat, &s_ij) in w.r_hat.as_mut_slice().iter_mut().zip(column) {
                        *r_hat -= s_ij * aj;
                    }
                }
                if !all_finite(&w.r_hat) {
                    return Err(IntegratorError::NonFinite { t: t1 });
                }
                let change =
                    w.r.as_slice()
                        .iter()
                        .zip(w.r_hat.as_slice())
                        .fold(0.0_f64, |m, (r, r0)| m.max((r - r0).abs()));
                scale = norm_inf(w.r_hat.as_slice())
                    .max(change)
                    .max(system.largest_residual_term());
            }
            // An iterate of the kept matrix (linear convergence) may have to reach further
            // than one of a matrix evaluated in this step.
            let acceptance = match matrix_at {
                None => kept_acceptance,
                Some(_) => 1.0,
            };
            if norm <= newton.tolerance * scale * acceptance {
                break;
            }
            if iterations >= newton.max_iterations {
                return Err(IntegratorError::NewtonFailed {
                    t: t1,
                    iterations,
                    residual: if scale > 0.0 { norm / scale } else { norm },
                });
            }
            let mut evaluate = iterations == 0 && !kept;
            if iterations > 0 && !refined && norm > REUSE_CONTRACTION * previous {
                if matrix_at.is_some_and(|k| k + 1 == iterations) {
                    // A matrix of the last iterate barely reduced the residual: the
                    // approximate tangent is not good enough here; use the refined one for
                    // the rest of the step.
                    refined = norm > CONTRACTION * previous;
                } else {
                    // A matrix of an earlier iterate: evaluate it here.
                    evaluate = true;
                }
            }
            if matrix_at.is_none() {
                // The kept matrix spends at most half the corrections, then a fresh one
                // takes over: a step that converges on a fresh tangent within
                // `max_iterations` still does.
                evaluate |= 2 * (iterations + 1) > newton.max_iterations;
            }
            previous = norm;
            if refined {
                w.s.fill(0.0);
                system.refined_iteration_matrix(t1, &w.q, &w.v, &w.a, cq, cv, &mut w.s);
                evaluate = true;
            } else if evaluate && iterations > 0 {
                w.s.fill(0.0);
                system.iteration_matrix(t1, &w.q, &w.v, &w.a, cq, cv, &mut w.s);
            }
            if evaluate {
                w.factors.factor(&w.s, t1)?;
                matrix_at = Some(iterations);
            } else if iterations > 0 && matrix_cost > 1.0 {
                // Broyden's update along the last correction δ: S ← S + r δᵀ/(δᵀδ) (the
                // change of r along δ is r(aᵏ) − r(aᵏ⁻¹) = r(aᵏ) + S δ).
                let dd: f64 = w.delta.iter().map(|d| d * d).sum();
                if dd > 0.0 {
                    for (column, &dj) in w.s.as_mut_slice().chunks_exact_mut(n).zip(w.delta.iter())
                    {
                        for (s_ij, &ri) in column.iter_mut().zip(w.r.iter()) {
                            *s_ij += ri * dj / dd;
                        }
                    }
                    // An update that leaves the matrix singular is dropped for a fresh one.
                    if w.factors.factor(&w.s, t1).is_err() {
                        w.s.fill(0.0);
                        system.iteration_matrix(t1, &w.q, &w.v, &w.a, cq, cv, &mut w.s);
                        w.factors.factor(&w.s, t1)?;
                        matrix_at = Some(iterations);
                    }
                }
            }
            if let Err(e) = w.factors.solve(&w.r, &mut w.delta) {
                // A kept or updated matrix that fails is replaced by a fresh one, once.
                if matrix_at == Some(iterations) {
                    return Err(e);
                }
                w.s.fill(0.0);
                system.iteration_matrix(t1, &w.q, &w.v, &w.a, cq, cv, &mut w.s);
                w.factors.factor(&w.s, t1)?;
                matrix_at = Some(iterations);
                w.factors.solve(&w.r, &mut w.delta)?;
            }
            w.a += &w.delta;
            iterations += 1;
        }

        for ((abar, &base), &a) in w
            .abar
            .as_mut_slice()
            .iter_mut()
            .zip(w.abar_base.as_slice())
            .zip(w.a.as_slice())
        {
            *abar = base + c * a;
        }
        if !(all_finite(&w.a) && all_finite(&w.abar)) {
            return Err(IntegratorError::NonFinite { t: t1 });
        }
        (w.last_t, w.last_h) = (t1, h);
        if matrix_cost > 1.0 {
            w.matrix_h = h;
            let corrections = iterations as f64;
            if kept {
                w.kept_corrections += CORRECTIONS_WEIGHT * (corrections - w.kept_corrections);
                w.steps_since_kept = 0;
            } else {
                w.fresh_corrections += CORRECTIONS_WEIGHT * (corrections - w.fresh_corrections);
                w.steps_since_kept += 1;
            }
        }
        w.last_a_start.as_mut_slice().copy_from_slice(a0.as_slice());
        w.last_q_end.as_mut_slice().copy_from_slice(w.q.as_slice());
        w.last_v_end.as_mut_slice().copy_from_slice(w.v.as_slice());
        w.last_a_end.as_mut_slice().copy_from_slice(w.a.as_slice());
        q0.as_mut_slice().copy_from_slice(w.q.as_slice());
        v0.as_mut_slice().copy_from_slice(w.v.as_slice());
        a0.as_mut_slice().copy_from_slice(w.a.as_slice());
        abar0.as_mut_slice().copy_from_slice(w.abar.as_slice());
        state.t = t1;
        Ok(StepReport {
            iterations,
            refined,
        })
    }
}

/// The integrator's state at time `t`: coordinates, velocities, the acceleration (which
/// satisfies `r(t, q, v, a) = 0`) and the algorithmic acceleration `ā`, with the work
/// buffers of a step, the LU factors' included (so a step allocates nothing).
///
/// Changing `q`, `v` or `a` by hand leaves `ā` as it was; to restart from a new state,
/// build a new one with [`State::new`].
#[derive(Clone, Debug)]
pub struct State {
    /// Time (s).
    pub t: f64,
    /// Coordinates.
    pub q: DVector<f64>,
    /// Velocities `q̇`.
    pub v: DVector<f64>,
    /// Accelerations `q̈`.
    pub a: DVector<f64>,
    abar: DVector<f64>,
    work: Work,
}

#[derive(Clone, Debug)]
struct Work {
    q_base: DVector<f64>,
    v_base: DVector<f64>,
    abar_base: DVector<f64>,
    q: DVector<f64>,
    v: DVector<f64>,
    a: DVector<f64>,
    abar: DVector<f64>,
    r: DVector<f64>,
    r_hat: DVector<f64>,
    delta: DVector<f64>,
    s: DMatrix<f64>,
    factors: Factors,
    /// The last step, for the predictor: `t_{n+1}` (NaN before the first), `h`, `q̈_n`,
    /// and the state it left, `(q, q̇, q̈)_{n+1}`.
    last_t: f64,
    last_h: f64,
    last_a_start: DVector<f64>,
    last_q_end: DVector<f64>,
    last_v_end: DVector<f64>,
    last_a_end: DVector<f64>,
    /// The `h` the factored matrix was made for by the last successful step (NaN: none;
    /// [`SecondOrderSystem::iteration_matrix_cost`]).
    matrix_h: f64,
    /// Running means of the corrections steps on a kept and on a fresh matrix needed,
    /// and the steps since one was kept.
    kept_corrections: f64,
    fresh_corrections: f64,
    steps_since_kept: usize,
}

impl Work {
    fn new(n: usize) -> Self {
        let z = || DVector::zeros(n);
        Work {
            q_base: z(),
            v_base: z(),
            abar_base: z(),
            q: z(),
            v: z(),
            a: z(),
            abar: z(),
            r: z(),
            r_hat: z(),
            delta: z(),
            s: DMatrix::zeros(n, n),
            factors: Factors::with_dimension(n),
            last_t: f64::NAN,
            last_h: 0.0,
            last_a_start: DVector::zeros(n),
            last_q_end: DVector::zeros(n),
            last_v_end: DVector::zeros(n),
            last_a_end: DVector::zeros(n),
            matrix_h: f64::NAN,
            kept_corrections: 1.0,
            fresh_corrections: 1.0,
            steps_since_kept: 0,
        }
    }
}

impl State {
    /// The state at `t0` with a consistent initial acceleration: `M(q0) a0 = f(t0, q0, v0)`,
    /// solved by a Newton correction from `a = 0` with `S = ∂r/∂a = M` (iteration-matrix
    /// coefficients `0, 0`), refined by up to three more corrections with the same
    /// factorisation (which make a finite-difference `M` as good as an exact one);
    /// `ā_0 = a_0`. The result must satisfy `‖r‖∞ ≤ 1e-10 max(‖f‖∞, ‖M a0‖∞)`.
    ///
    /// # Errors
    /// [`IntegratorError::SingularMatrix`] if `M(q0)` is singular: a zero pivot, a
    /// condition number beyond `1/ε_mach`, or a residual the corrections cannot reduce to
    /// the bound above (`f` outside the range of a singular `M`, whose finite-difference
    /// approximation need not be singular to working precision; or an iteration matrix
    /// that is not `M`). [`IntegratorError::NonFinite`] if the data or the residual are
    /// not finite.
    ///
    /// # Panics
    /// If `q0` or `v0` do not have the system's dimension.
    pub fn new(
        t0: f64,
        q0: DVector<f64>,
        v0: DVector<f64>,
        system: &mut impl SecondOrderSystem,
    ) -> Result<State, IntegratorError> {
        let n = system.dimension();
        assert_eq!(q0.len(), n, "q0 has {} coordinates, expected {n}", q0.len());
        assert_eq!(v0.len(), n, "v0 has {} velocities, expected {n}", v0.len());
        if !(t0.is_finite() && all_finite(&q0) && all_finite(&v0)) {
            return Err(IntegratorError::NonFinite { t: t0 });
        }
        let mut work = Work::new(n);
        let mut a = DVector::zeros(n);
        // r̂ = r(a = 0) = −f.
        system.residual(t0, &q0, &v0, &a, &mut work.r_hat);
        if !all_finite(&work.r_hat) {
            return Err(IntegratorError::NonFinite { t: t0 });
        }
        system.iteration_matrix(t0, &q0, &v0, &a, 0.0, 0.0, &mut work.s);
        let mut factors = Factors::with_dimension(n);
        factors.factor(&work.s, t0)?;
        work.r.copy_from(&work.r_hat);
        let (mut norm, mut scale) = (norm_inf(work.r.as_slice()), norm_inf(work.r_hat.as_slice()));
        for _ in 0..=INITIAL_REFINEMENTS {
            factors.solve(&work.r, &mut work.delta)?;
            a += &work.delta;
            system.residual(t0, &q0, &v0, &a, &mut work.r);
            if !(all_finite(&work.r) && all_finite(&a)) {
                return Err(IntegratorError::NonFinite { t: t0 });
            }
            // max(‖f‖∞, ‖M a‖∞, the largest term the residual sums): a state at an
            // equilibrium has ‖f‖ at round-off, which is no scale.
            scale = norm_inf(work.r_hat.as_slice())
                .max(max_difference(&work.r, &work.r_hat))
                .max(system.largest_residual_term());
            let previous = std::mem::replace(&mut norm, norm_inf(work.r.as_slice()));
            if norm <= 1e-14 * scale || norm > 0.5 * previous {
                break;
            }
        }
        if norm > Newton::default().tolerance * scale {
            return Err(IntegratorError::SingularMatrix { t: t0 });
        }
        Ok(State {
            t: t0,
            q: q0,
            v: v0,
            abar: a.clone(),
            a,
            work,
        })
    }

    /// The algorithmic acceleration `ā_n` the method carries.
    pub fn algorithmic_acceleration(&self) -> &DVector<f64> {
        &self.abar
    }

    fn assert_dimension(&self, n: usize) {
        assert!(
            self.q.len() == n
                && self.v.len() == n
                && self.a.len() == n
                && self.abar.len() == n
                && self.work.s.nrows() == n,
            "state has dimension {}, the system {n}",
            self.q.len()
        );
    }
}

/// Corrections after the first in [`State::new`], reusing its factorisation.
const INITIAL_REFINEMENTS: usize = 3;

#[inline]
fn all_finite(x: &DVector<f64>) -> bool {
    // The slice's iterator: nalgebra's strided one costs more than the test itself.
    x.as_slice().iter().all(|x| x.is_finite())
}

/// `‖x‖∞`.
#[inline]
pub(crate) fn norm_inf(x: &[f64]) -> f64 {
    x.iter().fold(0.0, |m, x| m.max(x.abs()))
}

/// `‖x − y‖∞`.
#[inline]
fn max_difference(x: &DVector<f64>, y: &DVector<f64>) -> f64 {
    x.as_slice()
        .iter()
        .zip(y.as_slice())
        .fold(0.0, |m, (x, y)| m.max((x - y).abs()))
}

#[inline]
fn norm_1(x: &DVector<f64>) -> f64 {
    x.as_slice().iter().map(|x| x.abs()).sum()
}

/// An LU factorisation with partial pivoting of an iteration matrix `S`, in place in
/// buffers reserved once (a step allocates nothing), with `‖S‖₁`. `S` counts as
/// singular when it is not finite, has an exactly zero pivot, or a solve shows a
/// condition number `κ₁(S) ≥ ‖S‖₁ ‖δ‖₁ / ‖r‖₁` beyond `1/ε_mach`.
#[derive(Clone, Debug)]
struct Factors {
    /// `L` (unit lower, below the diagonal) and `U`, row-permuted, row-major (`n × n`):
    /// a row swap and a row update are contiguous.
    lu: Vec<f64>,
    /// Row `i` of the factors is row `pivots[i]` of `S`.
    pivots: Vec<usize>,
    norm: f64,
    t: f64,
}

impl Factors {
    fn with_dimension(n: usize) -> Self {
        Factors {
            lu: vec![0.0; n * n],
            pivots: (0..n).collect(),
            norm: 0.0,
            t: 0.0,
        }
    }

    /// Factors `s` (Doolittle, partial pivoting by rows).
    fn factor(&mut self, s: &DMatrix<f64>, t: f64) -> Result<&Self, IntegratorError> {
        self.t = t;
        let n = s.nrows();
        let (mut norm, mut finite) = (0.0_f64, true);
        for (j, column) in s.as_slice().chunks_exact(n).enumerate() {
            let mut sum = 0.0;
            for (i, &x) in column.iter().enumerate() {
                finite &= x.is_finite();
                sum += x.abs();
                self.lu[i * n + j] = x;
            }
            norm = norm.max(sum);
        }
        if !finite {
            return Err(IntegratorError::SingularMatrix { t });
        }
        self.norm = norm;
        for (i, p) in self.pivots.iter_mut().enumerate() {
            *p = i;
        }
        let lu = &mut self.lu[..n * n];
        for k in 0..n {
            let (mut pivot_row, mut pivot) = (k, -1.0);
            for i in k..n {
                let x = lu[i * n + k].abs();
                if x > pivot {
                    (pivot_row, pivot) = (i, x);
                }
            }
            if pivot == 0.0 {
                return Err(IntegratorError::SingularMatrix { t });
            }
            if pivot_row != k {
                let (upper, lower) = lu.split_at_mut(pivot_row * n);
                upper[k * n..(k + 1) * n].swap_with_slice(&mut lower[..n]);
                self.pivots.swap(k, pivot_row);
            }
            let (upper, lower) = lu.split_at_mut((k + 1) * n);
            let row_k = &upper[k * n..];
            let diagonal = row_k[k];
            for row_i in lower.chunks_exact_mut(n) {
                let factor = row_i[k] / diagonal;
                row_i[k] = factor;
                if factor != 0.0 {
                    for (x, &y) in row_i[k + 1..].iter_mut().zip(&row_k[k + 1..]) {
                        *x -= factor * y;
                    }
                }
            }
        }
        Ok(self)
    }

    /// `delta = −S⁻¹ r`.
    fn solve(&self, r: &DVector<f64>, delta: &mut DVector<f64>) -> Result<(), IntegratorError> {
        let n = r.len();
        let (lu, x) = (&self.lu[..n * n], delta.as_mut_slice());
        for (i, row) in lu.chunks_exact(n).enumerate() {
            let mut sum = -r[self.pivots[i]];
            for (l, y) in row[..i].iter().zip(&x[..i]) {
                sum -= l * y;
            }
            x[i] = sum;
        }
        for (i, row) in lu.chunks_exact(n).enumerate().rev() {
            let mut sum = x[i];
            for (u, y) in row[i + 1..].iter().zip(&x[i + 1..]) {
                sum -= u * y;
            }
            x[i] = sum / row[i];
        }
        if !all_finite(delta) || self.norm * norm_1(delta) * f64::EPSILON > norm_1(r) {
            return Err(IntegratorError::SingularMatrix { t: self.t });
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    /// `M a + C v + K q = 0`.
    struct Linear {
        m: DMatrix<f64>,
        c: DMatrix<f64>,
        k: DMatrix<f64>,
        analytic: bool,
    }

    impl Linear {
        fn new(m: DMatrix<f64>, k: DMatrix<f64>) -> Self {
            let n = m.nrows();
            Linear {
                m,
                c: DMatrix::zeros(n, n),
                k,
                analytic: true,
            }
        }

        fn oscillator(m: f64, k: f64) -> Self {
            Linear::new(
                DMatrix::from_element(1, 1, m),
                DMatrix::from_element(1, 1, k),
            )
        }

        fn energy(&self, q: &DVector<f64>, v: &DVector<f64>) -> f64 {
            0.5 * v.dot(&(&self.m * v)) + 0.5 * q.dot(&(&self.k * q))
        }
    }

    impl SecondOrderSystem for Linear {
        fn dimension(&self) -> usize {
            self.m.nrows()
        }

        fn residual(
            &mut self,
            _t: f64,
            q: &DVector<f64>,
            v: &DVector<f64>,
            a: &DVector<f64>,
            out: &mut DVector<f64>,
        ) {
            out.gemv(1.0, &self.m, a, 0.0);
            out.gemv(1.0, &self.c, v, 1.0);
            out.gemv(1.0, &self.k, q, 1.0);
        }

        fn iteration_matrix(
            &mut self,
            t: f64,
            q: &DVector<f64>,
            v: &DVector<f64>,
            a: &DVector<f64>,
            cq: f64,
            cv: f64,
            out: &mut DMatrix<f64>,
        ) {
            if self.analytic {
                out.copy_from(&(&self.m + cv * &self.c + cq * &self.k));
            } else {
                finite_difference_iteration_matrix(self, t, q, v, a, cq, cv, out);
            }
        }
    }

    /// `a + sin q = 0` (finite-difference iteration matrix).
    struct Pendulum;

    impl SecondOrderSystem for Pendulum {
        fn dimension(&self) -> usize {
            1
        }

        fn residual(
            &mut self,
            _t: f64,
            q: &DVector<f64>,
            _v: &DVector<f64>,
            a: &DVector<f64>,
            out: &mut DVector<f64>,
        ) {
            out[0] = a[0] + q[0].sin();
        }
    }

    /// A coupled nonlinear system with configuration-dependent mass and its analytic
    /// iteration matrix:
    /// `M(q) = [[2 + cos q1, 0.3 sin q0], [0.3 sin q0, 1 + q0²]]`,
    /// `f = [−3 q0 − 0.5 v0 v1 + sin t, −q1³ − v0²]`.
    struct Coupled {
        analytic: bool,
    }

    impl SecondOrderSystem for Coupled {
        fn dimension(&self) -> usize {
            2
        }

        fn residual(
            &mut self,
            t: f64,
            q: &DVector<f64>,
            v: &DVector<f64>,
            a: &DVector<f64>,
            out: &mut DVector<f64>,
        ) {
            let (m00, m01, m11) = (2.0 + q[1].cos(), 0.3 * q[0].sin(), 1.0 + q[0] * q[0]);
            let f0 = -3.0 * q[0] - 0.5 * v[0] * v[1] + t.sin();
            let f1 = -q[1].powi(3) - v[0] * v[0];
            out[0] = m00 * a[0] + m01 * a[1] - f0;
            out[1] = m01 * a[0] + m11 * a[1] - f1;
        }

        fn iteration_matrix(
            &mut self,
            t: f64,
            q: &DVector<f64>,
            v: &DVector<f64>,
            a: &DVector<f64>,
            cq: f64,
            cv: f64,
            out: &mut DMatrix<f64>,
        ) {
            if !self.analytic {
                finite_difference_iteration_matrix(self, t, q, v, a, cq, cv, out);
                return;
            }
            let m = DMatrix::from_row_slice(
                2,
                2,
                &[
                    2.0 + q[1].cos(),
                    0.3 * q[0].sin(),
                    0.3 * q[0].sin(),
                    1.0 + q[0] * q[0],
                ],
            );
            let dv = DMatrix::from_row_slice(2, 2, &[0.5 * v[1], 0.5 * v[0], 2.0 * v[0], 0.0]);
            let dq = DMatrix::from_row_slice(
                2,
                2,
                &[
                    0.3 * q[0].cos() * a[1] + 3.0,
                    -q[1].sin() * a[0],
                    0.3 * q[0].cos() * a[0] + 2.0 * q[0] * a[1],
                    3.0 * q[1] * q[1],
                ],
            );
            out.copy_from(&(m + cv * dv + cq * dq));
        }
    }

    fn vector(x: &[f64]) -> DVector<f64> {
        DVector::from_column_slice(x)
    }

    fn method(rho: f64) -> GeneralizedAlpha {
        GeneralizedAlpha::new(rho).unwrap()
    }

    /// Integrates `steps` steps, calling `each` after every one.
    fn run(
        system: &mut impl SecondOrderSystem,
        rho: f64,
        state: &mut State,
        h: f64,
        steps: usize,
        mut each: impl FnMut(&State),
    ) {
        let alpha = method(rho);
        let newton = Newton::default();
        for _ in 0..steps {
            alpha.step(system, state, h, &newton).unwrap();
            each(state);
        }
    }

    fn sci(x: &[f64]) -> String {
        let items: Vec<String> = x.iter().map(|x| format!("{x:.2e}")).collect();
        format!("[{}]", items.join(", "))
    }

    fn order(errors: &[f64]) -> Vec<f64> {
        errors.windows(2).map(|e| (e[0] / e[1]).log2()).collect()
    }

    #[test]
    fn parameters_follow_chung_hulbert() {
        let (am, af, beta, gamma) = method(1.0).parameters();
        assert_eq!((am, af, beta, gamma), (0.5, 0.5, 0.25, 0.5));
        let (am, af, beta, gamma) = method(0.0).parameters();
        assert_eq!((am, af, beta, gamma), (-1.0, 0.0, 1.0, 1.5));
        let (am, af, beta, gamma) = method(0.5).parameters();
        assert!((am - 0.0).abs() < 1e-15 && (af - 1.0 / 3.0).abs() < 1e-15);
        assert!((gamma - (0.5 + 1.0 / 3.0)).abs() < 1e-15);
        assert!((beta - 0.25 * (4.0_f64 / 3.0).powi(2)).abs() < 1e-15);
        for rho in [1.5, -0.1, f64::NAN, f64::INFINITY] {
            let err = GeneralizedAlpha::new(rho).unwrap_err();
            assert!(matches!(err, IntegratorError::RhoInf(_)), "{rho}");
            assert!(err.to_string().contains("outside [0, 1]"));
        }
        assert_eq!(
            GeneralizedAlpha::new(1.5).unwrap_err(),
            IntegratorError::RhoInf(1.5)
        );
    }

    #[test]
    fn initial_acceleration_is_consistent() {
        let mut system = Coupled { analytic: false };
        let (q0, v0) = (vector(&[0.4, -0.7]), vector(&[1.1, 0.3]));
        let state = State::new(0.2, q0.clone(), v0.clone(), &mut system).unwrap();
        let mut r = DVector::zeros(2);
        system.residual(0.2, &q0, &v0, &state.a, &mut r);
        assert!(r.amax() < 1e-12, "{r}");
        assert_eq!(state.algorithmic_acceleration(), &state.a);
    }

    #[test]
    fn trapezoidal_limit_conserves_energy() {
        // ω = 2π: period 1, 50 steps per period, 100 periods.
        let mut system = Linear::oscillator(2.0, 2.0 * 4.0 * PI * PI);
        let mut state = State::new(0.0, vector(&[1.0]), vector(&[0.0]), &mut system).unwrap();
        let e0 = system.energy(&state.q, &state.v);
        let mut drift = 0.0_f64;
        let mut energies = Vec::new();
        let alpha = method(1.0);
        for _ in 0..5000 {
            let report = alpha
                .step(&mut system, &mut state, 0.02, &Newton::default())
                .unwrap();
            assert_eq!(report.iterations, 1);
            let e = system.energy(&state.q, &state.v);
            drift = drift.max((e / e0 - 1.0).abs());
            energies.push(e);
        }
        eprintln!("rho_inf = 1: largest relative energy drift over 100 periods {drift:.2e}");
        assert!(drift < 1e-10);
        assert!((state.t - 100.0).abs() < 1e-9);
    }

    /// Errors in `q` and `v/ω` after two periods of `q'' + ω² q = 0` from `q = 1`.
    fn oscillator_error(rho: f64, steps_per_period: usize) -> f64 {
        let omega = 2.0 * PI;
        let mut system = Linear::oscillator(1.0, omega * omega);
        let mut state = State::new(0.0, vector(&[1.0]), vector(&[0.0]), &mut system).unwrap();
        let h = 1.0 / steps_per_period as f64;
        run(
            &mut system,
            rho,
            &mut state,
            h,
            2 * steps_per_period,
            |_| {},
        );
        let t = state.t;
        let eq = state.q[0] - (omega * t).cos();
        let ev = state.v[0] / omega + (omega * t).sin();
        eq.hypot(ev)
    }

    #[test]
    fn linear_oscillator_converges_at_second_order() {
        for rho in [1.0, 0.5, 0.0] {
            let errors: Vec<f64> = [40, 80, 160, 320]
                .iter()
                .map(|&n| oscillator_error(rho, n))
                .collect();
            let orders = order(&errors);
            eprintln!(
                "oscillator rho_inf = {rho}: errors {}, orders {orders:.3?}",
                sci(&errors)
            );
            for p in orders {
                assert!((1.8..2.2).contains(&p), "rho_inf = {rho}: order {p}");
            }
        }
    }

    #[test]
    fn dissipative_method_loses_energy() {
        // The energy ½v² + ½q² of a free unit oscillator under ρ∞ = 0.5. It is not monotone
        // step to step (the amplification matrix is not normal in the energy norm, and the
        // first step overshoots in velocity when ωh ≫ 1), so the test is: where a period
        // spans many steps, the largest energy within each period decreases from period
        // to period; where it does not, the energy decreases at every step after the first.
        for omega_h in [0.05, 0.3, 1.0, 3.0, 30.0] {
            let mut system = Linear::oscillator(1.0, 1.0);
            let mut state = State::new(0.0, vector(&[1.0]), vector(&[0.5]), &mut system).unwrap();
            let e0 = system_energy(&state);
            let window = (2.0 * PI / omega_h).ceil() as usize;
            let mut energies = vec![e0];
            run(
                &mut system,
                0.5,
                &mut state,
                omega_h,
                12 * window.max(40),
                |s| energies.push(system_energy(s)),
            );
            let growth: Vec<f64> = energies.windows(2).map(|e| e[1] / e[0] - 1.0).collect();
            let worst = growth.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
            let worst_later = growth[1..]
                .iter()
                .cloned()
                .fold(f64::NEG_INFINITY, f64::max);
            let last = *energies.last().unwrap();
            eprintln!(
                "rho_inf = 0.5, omega h = {omega_h}: final/initial energy {:.3e}, largest \
                 step-to-step growth {worst:+.2e} (after the first step {worst_later:+.2e})",
                last / e0
            );
            assert!(last < e0);
            if omega_h < 1.0 {
                let envelope: Vec<f64> = energies
                    .chunks_exact(window)
                    .map(|c| c.iter().cloned().fold(0.0, f64::max))
                    .collect();
                assert!(envelope.len() >= 12);
                for pair in envelope.windows(2) {
                    assert!(pair[1] < pair[0], "omega h = {omega_h}: {envelope:?}");
                }
                assert!(worst < 1e-3);
            } else {
                assert!(
                    worst_later <= 1e-14,
                    "omega h = {omega_h}: grew by {worst_later}"
                );
            }
        }
    }

    /// `½ v² + ½ q²` for the unit oscillator.
    fn system_energy(s: &State) -> f64 {
        0.5 * (s.v[0] * s.v[0] + s.q[0] * s.q[0])
    }

    #[test]
    fn stiff_mode_is_damped_and_soft_mode_kept() {
        // Modes ω1 = 1, ω2 = 1e5, in modal coordinates. (Mixed by a rotation, the soft
        // forces would carry round-off ε ‖K‖ |q| ≈ 1e-6 from cancelling stiff terms, and a
        // residual tolerance of 1e-10 would be out of reach.)
        let k = DMatrix::from_diagonal(&vector(&[1.0, 1e10]));
        let mut system = Linear::new(DMatrix::identity(2, 2), k);
        system.analytic = false; // the finite-difference default on a stiff system
        let mut state =
            State::new(0.0, vector(&[1.0, 1e-4]), vector(&[0.0, 0.0]), &mut system).unwrap();
        let modal = |s: &State| {
            (
                0.5 * (s.v[0] * s.v[0] + s.q[0] * s.q[0]),
                0.5 * (s.v[1] * s.v[1] + 1e10 * s.q[1] * s.q[1]),
            )
        };
        let (soft0, stiff0) = modal(&state);
        let h = 0.01;
        let steps = (2.0 * PI / h).round() as usize;
        let mut stiff_after_20 = f64::NAN;
        let mut n = 0;
        run(&mut system, 0.5, &mut state, h, steps, |s| {
            n += 1;
            if n == 20 {
                stiff_after_20 = modal(s).1;
            }
        });
        let (soft, _) = modal(&state);
        let amplitude_ratio = (stiff_after_20 / stiff0).sqrt();
        let soft_change = soft / soft0 - 1.0;
        eprintln!(
            "stiff 2-DOF: stiff amplitude ratio after 20 steps {amplitude_ratio:.2e}, \
             soft energy change over a period {soft_change:+.2e}"
        );
        assert!(amplitude_ratio < 0.1);
        assert!(soft_change.abs() < 1e-3);
    }

    /// The amplification matrix of the unit oscillator with `ω h` over the state
    /// `(q, v, ā)` (with `a = −ω² q`), built by stepping the three unit states.
    fn amplification(rho: f64, omega_h: f64) -> DMatrix<f64> {
        let omega = omega_h; // h = 1
        let mut system = Linear::oscillator(1.0, omega * omega);
        let alpha = method(rho);
        let scale = [1.0, omega, omega * omega]; // columns in (q, v/ω, ā/ω²)
        let mut amp = DMatrix::zeros(3, 3);
        for j in 0..3 {
            let mut state = State::new(0.0, vector(&[0.0]), vector(&[0.0]), &mut system).unwrap();
            state.q[0] = if j == 0 { 1.0 } else { 0.0 };
            state.v[0] = if j == 1 { omega } else { 0.0 };
            state.abar[0] = if j == 2 { omega * omega } else { 0.0 };
            state.a[0] = -omega * omega * state.q[0];
            alpha
                .step(&mut system, &mut state, 1.0, &Newton::default())
                .unwrap();
            let out = [state.q[0], state.v[0], state.abar[0]];
            for i in 0..3 {
                amp[(i, j)] = out[i] / scale[i];
            }
        }
        amp
    }

    #[test]
    fn spectral_radius_at_infinity_is_rho_inf() {
        for rho in [0.0, 0.3, 0.5, 0.8, 1.0] {
            // Eigenvalues of the amplification matrix at ωh = 1e6.
            let amp = amplification(rho, 1e6);
            let radius = amp
                .complex_eigenvalues()
                .iter()
                .map(|z| z.norm())
                .fold(0.0, f64::max);
            // Decay of a free stiff oscillator (ωh = 1e6): geometric mean of the ratio of
            // successive amplitudes over steps 200..400, after the transient.
            let omega = 1e6;
            let mut system = Linear::oscillator(1.0, omega * omega);
            let mut state = State::new(0.0, vector(&[1.0]), vector(&[0.0]), &mut system).unwrap();
            let mut amplitudes = vec![];
            run(&mut system, rho, &mut state, 1.0, 400, |s| {
                let abar = s.algorithmic_acceleration()[0];
                amplitudes.push(
                    (omega * s.q[0])
                        .hypot(s.v[0])
                        .hypot(abar / omega)
                        .max(f64::MIN_POSITIVE),
                );
            });
            let ratio = (amplitudes[399] / amplitudes[199]).powf(1.0 / 200.0);
            let last = amplitudes[399] / amplitudes[398];
            let initial = omega * 2.0_f64.sqrt(); // q = 1, v = 0, ā = −ω²
            assert!((radius - rho).abs() < 0.02, "rho_inf = {rho}: {radius}");
            if rho > 0.0 {
                eprintln!(
                    "rho_inf = {rho}: amplification-matrix spectral radius {radius:.5}, \
                     amplitude ratio over steps 200..400 {ratio:.4} (last step {last:.4})"
                );
                assert!((ratio - rho).abs() < 0.02, "rho_inf = {rho}: {ratio}");
            } else {
                let after = amplitudes[9] / initial;
                eprintln!(
                    "rho_inf = 0: amplification-matrix spectral radius {radius:.1e}, \
                     amplitude after 10 steps / initial {after:.1e}"
                );
                assert!(after < 1e-12);
            }
        }
    }

    /// RK4 for the pendulum `q'' = −sin q`.
    fn pendulum_rk4(q0: f64, v0: f64, t: f64, steps: usize) -> (f64, f64) {
        let h = t / steps as f64;
        let f = |q: f64, v: f64| (v, -q.sin());
        let (mut q, mut v) = (q0, v0);
        for _ in 0..steps {
            let k1 = f(q, v);
            let k2 = f(q + 0.5 * h * k1.0, v + 0.5 * h * k1.1);
            let k3 = f(q + 0.5 * h * k2.0, v + 0.5 * h * k2.1);
            let k4 = f(q + h * k3.0, v + h * k3.1);
            q += h / 6.0 * (k1.0 + 2.0 * k2.0 + 2.0 * k3.0 + k4.0);
            v += h / 6.0 * (k1.1 + 2.0 * k2.1 + 2.0 * k3.1 + k4.1);
        }
        (q, v)
    }

    #[test]
    fn pendulum_converges_at_second_order() {
        let (q0, t_end) = (2.0, 5.0);
        let (q_ref, v_ref) = pendulum_rk4(q0, 0.0, t_end, 50_000);
        // RK4 self-check: halving its step changes nothing at the level that matters.
        let (q_half, _) = pendulum_rk4(q0, 0.0, t_end, 25_000);
        assert!((q_half - q_ref).abs() < 1e-12);
        for rho in [1.0, 0.5, 0.0] {
            let errors: Vec<f64> = [200, 400, 800, 1600]
                .iter()
                .map(|&steps| {
                    let mut state =
                        State::new(0.0, vector(&[q0]), vector(&[0.0]), &mut Pendulum).unwrap();
                    let h = t_end / steps as f64;
                    run(&mut Pendulum, rho, &mut state, h, steps, |_| {});
                    (state.q[0] - q_ref).hypot(state.v[0] - v_ref)
                })
                .collect();
            let orders = order(&errors);
            eprintln!(
                "pendulum rho_inf = {rho}: errors {}, orders {orders:.3?}",
                sci(&errors)
            );
            for p in orders {
                assert!((1.8..2.2).contains(&p), "rho_inf = {rho}: order {p}");
            }
        }
    }

    #[test]
    fn finite_differences_match_the_analytic_iteration_matrix() {
        let (t, q, v, a) = (
            0.7,
            vector(&[0.4, -1.3]),
            vector(&[2.1, -0.6]),
            vector(&[-3.0, 0.8]),
        );
        let (mut fd, mut exact) = (DMatrix::zeros(2, 2), DMatrix::zeros(2, 2));
        let (cq, cv) = method(0.5).coefficients(0.05);
        for (cq, cv) in [(0.0, 0.0), (cq, cv), (0.3, 0.7)] {
            Coupled { analytic: false }.iteration_matrix(t, &q, &v, &a, cq, cv, &mut fd);
            Coupled { analytic: true }.iteration_matrix(t, &q, &v, &a, cq, cv, &mut exact);
            let error = (&fd - &exact).amax() / exact.amax();
            eprintln!(
                "finite-difference iteration matrix, c_q = {cq:.2e}, c_v = {cv:.2e}: relative error {error:.1e}"
            );
            assert!(error < 1e-8, "{fd} vs {exact}");
        }
        // A wrong analytic matrix would be caught: drop the ∂r/∂q term.
        Coupled { analytic: true }.iteration_matrix(t, &q, &v, &a, 0.0, cv, &mut exact);
        Coupled { analytic: false }.iteration_matrix(t, &q, &v, &a, 0.3, cv, &mut fd);
        assert!((&fd - &exact).amax() / exact.amax() > 1e-3);
    }

    #[test]
    fn analytic_and_finite_difference_runs_agree() {
        let mut runs = vec![];
        for analytic in [true, false] {
            let mut system = Coupled { analytic };
            let mut state =
                State::new(0.0, vector(&[0.4, -0.7]), vector(&[1.1, 0.3]), &mut system).unwrap();
            let mut iterations = 0;
            let alpha = method(0.6);
            for _ in 0..200 {
                iterations += alpha
                    .step(&mut system, &mut state, 0.02, &Newton::default())
                    .unwrap()
                    .iterations;
            }
            runs.push((state.q.clone(), iterations));
        }
        eprintln!(
            "coupled system: Newton corrections in 200 steps, analytic {} / finite differences {}",
            runs[0].1, runs[1].1
        );
        assert!((&runs[0].0 - &runs[1].0).amax() < 1e-9);
    }

    /// `a0 + q0 = 0` and a second equation `m1 a1 + k1 q1 = 0` whose coefficients can
    /// vanish from a given time on.
    struct Degenerate {
        m: DMatrix<f64>,
        k1: f64,
        from: f64,
        nan: bool,
    }

    impl SecondOrderSystem for Degenerate {
        fn dimension(&self) -> usize {
            2
        }

        fn residual(
            &mut self,
            t: f64,
            q: &DVector<f64>,
            _v: &DVector<f64>,
            a: &DVector<f64>,
            out: &mut DVector<f64>,
        ) {
            out.gemv(1.0, &self.m, a, 0.0);
            out[0] += q[0];
            out[1] += self.k1 * q[1];
            if t > self.from {
                if self.nan {
                    out[1] = f64::NAN;
                } else {
                    out[1] = 0.0;
                }
            }
        }
    }

    #[test]
    fn singular_mass_matrix_is_reported() {
        let masses = [
            DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, 0.0]),
            DMatrix::from_row_slice(2, 2, &[1.0, 2.0, 2.0, 4.0]),
        ];
        for m in masses {
            let mut system = Degenerate {
                m,
                k1: 1.0,
                from: f64::INFINITY,
                nan: false,
            };
            let err =
                State::new(1.5, vector(&[1.0, 1.0]), vector(&[0.0, 0.0]), &mut system).unwrap_err();
            assert_eq!(err, IntegratorError::SingularMatrix { t: 1.5 });
            assert_eq!(err.to_string(), "iteration matrix is singular at t = 1.5 s");
        }
        // Nearly singular (κ ≈ 1e16): caught by the condition check, not by a zero pivot.
        let mut system = Linear::new(
            DMatrix::from_row_slice(2, 2, &[1.0, 1.0, 1.0, 1.0 + f64::EPSILON]),
            DMatrix::identity(2, 2),
        );
        let err = State::new(0.0, vector(&[1.0, 0.0]), vector(&[0.0, 0.0]), &mut system);
        assert_eq!(err.unwrap_err(), IntegratorError::SingularMatrix { t: 0.0 });
        // A system that degenerates during the run: S loses its second row at t > 0.25.
        let mut system = Degenerate {
            m: DMatrix::identity(2, 2),
            k1: 1.0,
            from: 0.25,
            nan: false,
        };
        let mut state =
            State::new(0.0, vector(&[1.0, 1.0]), vector(&[0.0, 0.0]), &mut system).unwrap();
        let alpha = method(0.8);
        let newton = Newton::default();
        alpha.step(&mut system, &mut state, 0.1, &newton).unwrap();
        alpha.step(&mut system, &mut state, 0.1, &newton).unwrap();
        let before = state.clone();
        let err = alpha
            .step(&mut system, &mut state, 0.1, &newton)
            .unwrap_err();
        assert!(matches!(err, IntegratorError::SingularMatrix { t } if (t - 0.3).abs() < 1e-12));
        assert_eq!(err.to_string(), "iteration matrix is singular at t = 0.3 s");
        assert_eq!(
            (state.t, &state.q, &state.a),
            (before.t, &before.q, &before.a)
        );
    }

    #[test]
    fn non_finite_residual_is_reported() {
        let mut system = Degenerate {
            m: DMatrix::identity(2, 2),
            k1: 4.0,
            from: 0.25,
            nan: true,
        };
        let mut state =
            State::new(0.0, vector(&[1.0, 1.0]), vector(&[0.0, 0.0]), &mut system).unwrap();
        let alpha = method(0.8);
        let newton = Newton::default();
        alpha.step(&mut system, &mut state, 0.1, &newton).unwrap();
        alpha.step(&mut system, &mut state, 0.1, &newton).unwrap();
        let q = state.q.clone();
        let err = alpha
            .step(&mut system, &mut state, 0.1, &newton)
            .unwrap_err();
        assert!(matches!(err, IntegratorError::NonFinite { t } if (t - 0.3).abs() < 1e-12));
        assert_eq!(
            err.to_string(),
            "residual or state is not finite at t = 0.3 s"
        );
        assert_eq!(state.q, q);
        assert!((state.t - 0.2).abs() < 1e-15);
        // Non-finite initial data and an initial residual that is NaN.
        let err = State::new(
            0.0,
            vector(&[f64::NAN, 1.0]),
            vector(&[0.0, 0.0]),
            &mut system,
        );
        assert_eq!(err.unwrap_err(), IntegratorError::NonFinite { t: 0.0 });
        let err = State::new(1.0, vector(&[1.0, 1.0]), vector(&[0.0, 0.0]), &mut system);
        assert_eq!(err.unwrap_err(), IntegratorError::NonFinite { t: 1.0 });
    }

    #[test]
    fn newton_failure_is_reported() {
        // A large step near the inverted pendulum: one correction is far from enough.
        let alpha = method(0.5);
        let mut state = State::new(0.0, vector(&[3.0]), vector(&[0.0]), &mut Pendulum).unwrap();
        let one = Newton {
            tolerance: 1e-10,
            max_iterations: 1,
        };
        let err = alpha
            .step(&mut Pendulum, &mut state, 1.5, &one)
            .unwrap_err();
        let IntegratorError::NewtonFailed {
            t,
            iterations,
            residual,
        } = err
        else {
            panic!("{err:?}");
        };
        assert_eq!((t, iterations), (1.5, 1));
        assert!(residual > 1e-10);
        let message = err.to_string();
        eprintln!("{message}");
        assert!(message.starts_with(
            "Newton iterations did not converge at t = 1.5 s after 1 iteration (relative residual"
        ));
        assert_eq!((state.t, state.q[0]), (0.0, 3.0));
        // The same step converges given more iterations, quadratically.
        let report = alpha
            .step(&mut Pendulum, &mut state, 1.5, &Newton::default())
            .unwrap();
        eprintln!(
            "the same step with Newton::default(): {} iterations",
            report.iterations
        );
        assert!((2..=8).contains(&report.iterations));
    }

    /// A pendulum chain's stand-in: `q̈ + sin q + ε q³ = 0` per coordinate, coupled by
    /// `κ (q_i − q_{i+1})`; its iteration matrix by central differences, with the cost
    /// `cost` (`iteration_matrix_cost`). Counts its matrix evaluations.
    struct Costly {
        n: usize,
        cost: f64,
        matrices: usize,
    }

    impl SecondOrderSystem for Costly {
        fn dimension(&self) -> usize {
            self.n
        }

        fn residual(
            &mut self,
            _: f64,
            q: &DVector<f64>,
            _: &DVector<f64>,
            a: &DVector<f64>,
            out: &mut DVector<f64>,
        ) {
            for i in 0..self.n {
                let coupling = if i + 1 < self.n { q[i] - q[i + 1] } else { 0.0 }
                    - if i > 0 { q[i - 1] - q[i] } else { 0.0 };
                out[i] = a[i] + q[i].sin() + 0.1 * q[i].powi(3) + 2.0 * coupling;
            }
        }

        fn iteration_matrix(
            &mut self,
            t: f64,
            q: &DVector<f64>,
            v: &DVector<f64>,
            a: &DVector<f64>,
            cq: f64,
            cv: f64,
            out: &mut DMatrix<f64>,
        ) {
            self.matrices += 1;
            finite_difference_iteration_matrix(self, t, q, v, a, cq, cv, out);
        }

        fn iteration_matrix_cost(&self) -> f64 {
            self.cost
        }
    }

    /// A system whose matrix costs many residuals keeps the last step's (Broyden-updated)
    /// matrix: far fewer matrices, the same solution to the tolerance's order.
    #[test]
    fn a_costly_iteration_matrix_is_kept_across_steps() {
        let run = |cost: f64| {
            let mut system = Costly {
                n: 6,
                cost,
                matrices: 0,
            };
            let q0 = DVector::from_fn(6, |i, _| 0.3 + 0.2 * i as f64);
            let mut state = State::new(0.0, q0, DVector::zeros(6), &mut system).unwrap();
            let method = GeneralizedAlpha::new(0.9).unwrap();
            let newton = Newton {
                tolerance: 1e-12,
                max_iterations: 30,
            };
            let mut iterations = 0;
            for _ in 0..2000 {
                iterations += method
                    .step(&mut system, &mut state, 0.005, &newton)
                    .unwrap()
                    .iterations;
            }
            (state.q, system.matrices, iterations)
        };
        let (fresh, fresh_matrices, fresh_iterations) = run(1.0);
        let (kept, kept_matrices, kept_iterations) = run(13.0);
        let difference = (&fresh - &kept).amax() / fresh.amax();
        println!(
            "fresh: {fresh_matrices} matrices, {fresh_iterations} corrections; kept: \
             {kept_matrices} matrices, {kept_iterations} corrections; difference {difference:.2e}"
        );
        assert!(fresh_matrices >= 2000);
        assert!(kept_matrices * 10 < fresh_matrices, "{kept_matrices}");
        assert!(difference < 5e-12, "{difference}");
    }
}
