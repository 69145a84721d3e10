//! Static equilibrium of a flexible link: the relative equilibrium in the hub frame under
//! the tip load at full amplitude, gravity (and the payload's weight) and the centrifugal
//! load of a hub turning at a constant rate.
//!
//! The static residual is the link's residual at rest in the hub frame,
//! `r(q; λ) = r(t = 0, q, q̇ = 0, q̈ = 0)` with the loads scaled by the load factor `λ`
//! ([`FlexibleLink::set_load_factor`]); its tangent is
//! `K_eff = ∂r/∂q = S(c_q = 1) − S(c_q = 0)` from the exact iteration matrix
//! `S = ∂r/∂q̈ + c_q ∂r/∂q` (the geometric stiffness of the loads and the centrifugal
//! softening and stiffening included). Newton on `K_eff` converges quadratically; the load
//! is applied in increments (continuation in `λ`), an increment halved where Newton fails.

use nalgebra::{DMatrix, DVector};

use super::dynamics::FlexibleLink;
use super::integrator::SecondOrderSystem;
use super::link::{HubDrive, Link, LoadProfile};
use super::motion::Prescribed;

/// How the equilibrium is sought.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StaticSettings {
    /// Equal load increments to take (`None`: start with the full load and halve the
    /// increment where Newton fails).
    pub load_steps: Option<usize>,
    /// Newton stops when `‖r‖∞ ≤ tolerance · scale`, `scale` the largest term the
    /// residual sums (as in the time integration).
    pub tolerance: f64,
    /// Newton iterations allowed per load increment.
    pub max_iterations: usize,
}

impl Default for StaticSettings {
    fn default() -> StaticSettings {
        StaticSettings {
            load_steps: None,
            tolerance: 1e-10,
            max_iterations: 30,
        }
    }
}

/// A converged equilibrium.
#[derive(Clone, Debug, PartialEq)]
pub struct Equilibrium {
    /// The elastic coordinates.
    pub q: DVector<f64>,
    /// Newton iterations over all increments.
    pub iterations: usize,
    /// Load increments taken.
    pub load_steps: usize,
    /// `‖r‖∞ / scale` at the end.
    pub residual: f64,
}

/// Newton did not converge.
#[derive(Clone, Debug, PartialEq)]
pub struct StaticFailure {
    /// The load factor it was aiming at.
    pub load_factor: f64,
    /// Why.
    pub reason: String,
}

impl std::fmt::Display for StaticFailure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "no static equilibrium found at load factor {}: {}",
            self.load_factor, self.reason
        )
    }
}

/// The static problem of `link`: the hub turning at its constant (a spin-up's final)
/// rate, a fixed hub at rest, a torque-driven hub held at angle 0 (its holding torque is
/// the hub torque of the result), and the tip load at full amplitude. An error where
/// there is no relative equilibrium: a turning hub with gravity off its axis.
pub fn static_link(link: &Link) -> Result<Link, String> {
    let hub = match link.hub {
        HubDrive::Prescribed(Prescribed::SpinUp { rate, .. }) => Prescribed::ConstantRate { rate },
        HubDrive::Prescribed(p) => p,
        HubDrive::Torque { .. } => Prescribed::Fixed,
    };
    let turning = matches!(hub, Prescribed::ConstantRate { rate } if rate != 0.0);
    if turning && let Some(g) = link.gravity.filter(|g| g[0] != 0.0 || g[1] != 0.0) {
        return Err(format!(
            "the hub turns and gravity {g:?} is not along its axis (inertial Z): the link has \
             no relative equilibrium"
        ));
    }
    let mut out = link.clone();
    out.hub = HubDrive::Prescribed(hub);
    if let Some(load) = &mut out.load {
        load.profile = LoadProfile::Step;
    }
    Ok(out)
}

impl FlexibleLink {
    /// The static residual `r(q; λ)` at the current load factor into `out` (module docs).
    pub fn static_residual(&mut self, q: &DVector<f64>, out: &mut DVector<f64>) {
        let zero = DVector::zeros(q.len());
        self.residual(0.0, q, &zero, &zero, out);
    }

    /// `K_eff = ∂r/∂q` at `q` and the current load factor, exact on every assembly.
    pub fn static_tangent(&mut self, q: &DVector<f64>) -> DMatrix<f64> {
        let n = q.len();
        let zero = DVector::zeros(n);
        let mut with = DMatrix::zeros(n, n);
        let mut without = DMatrix::zeros(n, n);
        self.exact_iteration_matrix(0.0, q, &zero, &zero, 1.0, 0.0, &mut with);
        self.exact_iteration_matrix(0.0, q, &zero, &zero, 0.0, 0.0, &mut without);
        with - without
    }
}

/// Newton at one load factor from `q`; `Err` with the reason where it fails.
fn newton(
    link: &mut FlexibleLink,
    q: &mut DVector<f64>,
    settings: &StaticSettings,
    iterations: &mut usize,
) -> Result<f64, String> {
    let mut r = DVector::zeros(q.len());
    for k in 0..=settings.max_iterations {
        link.static_residual(q, &mut r);
        if !r.iter().all(|x| x.is_finite()) {
            return Err("the residual became NaN or infinite".into());
        }
        let scale = link.largest_residual_term().max(f64::MIN_POSITIVE);
        let relative = r.amax() / scale;
        if relative <= settings.tolerance {
            return Ok(relative);
        }
        if k == settings.max_iterations {
            return Err(format!(
                "Newton did not converge in {} iterations (residual {relative:.3e} of its scale)",
                settings.max_iterations
            ));
        }
        let tangent = link.static_tangent(q);
        let Some(delta) = tangent.lu().solve(&r) else {
            return Err("the tangent stiffness is singular".into());
        };
        *q -= delta;
        *iterations += 1;
    }
    unreachable!("the loop returns")
}

/// The equilibrium of `link` (a link built from [`static_link`]'s problem), from the
/// undeformed state, by continuation in the load factor (module docs). The link is left
/// at load factor 1.
pub fn equilibrium(
    link: &mut FlexibleLink,
    settings: &StaticSettings,
) -> Result<Equilibrium, StaticFailure> {
    let mut q = DVector::zeros(link.dimension());
    let mut iterations = 0;
    let mut load_steps = 0;
    let mut reached = 0.0;
    let mut increment: f64 = 1.0;
    let forced = settings.load_steps.is_some();
    let mut residual = 0.0;
    while reached < 1.0 {
        let target = match settings.load_steps {
            // Exactly N increments: the last target is 1 to the bit.
            Some(steps) => ((load_steps + 1) as f64 / steps.max(1) as f64).min(1.0),
            None => (reached + increment).min(1.0),
        };
        link.set_load_factor(target);
        let mut trial = q.clone();
        match newton(link, &mut trial, settings, &mut iterations) {
            Ok(r) => {
                q = trial;
                reached = target;
                residual = r;
                load_steps += 1;
            }
            Err(reason) if forced || increment < 1.0 / 1024.0 => {
                link.set_load_factor(1.0);
                return Err(StaticFailure {
                    load_factor: target,
                    reason,
                });
            }
            Err(_) => increment *= 0.5,
        }
    }
    link.set_load_factor(1.0);
    Ok(Equilibrium {
        q,
        iterations,
        load_steps,
        residual,
    })
}
