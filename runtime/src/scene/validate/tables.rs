//! `[payload]`, `[gravity]`, `[load]`, `[initial]` and `[simulation]`.

use super::{
    Ctx, DEFAULT_NEWTON_ITERATIONS, DEFAULT_NEWTON_TOLERANCE, DEFAULT_RHO_INF, LOAD_KINDS,
    MAX_NEWTON_ITERATIONS,
};
use crate::scene::SceneError;
use crate::scene::raw::{
    RawGravity, RawInitial, RawLoad, RawLoadProfile, RawPayload, RawSimulation,
};
use crate::scene::spec::{Gravity, Initial, Load, Payload, Simulation};
use crate::simulator::LoadProfile;

impl Ctx<'_, '_> {
    pub(super) fn payload(&self, raw: RawPayload) -> Result<Payload, SceneError> {
        let mass = self.need(raw.mass, "payload.mass", "tip mass in kg, >= 0")?;
        let mass = self.non_negative("payload.mass", mass)?;
        let inertia = match raw.inertia {
            Some(inertia) => self.array(
                "payload.inertia",
                &inertia,
                Ctx::non_negative,
                "principal moments about the tip section axes in kg m², >= 0",
            )?,
            None => [0.0; 3],
        };
        Ok(Payload { mass, inertia })
    }

    pub(super) fn gravity(&self, raw: RawGravity) -> Result<Gravity, SceneError> {
        let g = self.need(
            raw.g,
            "gravity.g",
            "inertial components in m/s², e.g. [0.0, 0.0, -9.81]",
        )?;
        let g = self.array("gravity.g", &g, Ctx::finite, "inertial components in m/s²")?;
        Ok(Gravity { g })
    }

    pub(super) fn load(&self, raw: RawLoad) -> Result<Load, SceneError> {
        let vector = |key: &str, v: Option<Vec<f64>>, what: &str| match v {
            Some(v) => self.array(key, &v, Ctx::finite, what),
            None => Ok([0.0; 3]),
        };
        let force = vector("load.force", raw.force, "components in N")?;
        let moment = vector("load.moment", raw.moment, "components in N m")?;
        let profile = match raw.profile {
            Some(profile) => self.load_profile(profile)?,
            None => LoadProfile::Step,
        };
        Ok(Load {
            force,
            moment,
            follower: raw.follower.unwrap_or(false),
            profile,
        })
    }

    fn load_profile(&self, raw: RawLoadProfile) -> Result<LoadProfile, SceneError> {
        const P: &str = "load.profile";
        let kind = self.need(
            raw.kind,
            "load.profile.kind",
            &format!("one of {LOAD_KINDS}"),
        )?;
        let present = [("duration", raw.duration.is_some())];
        let duration = || -> Result<f64, SceneError> {
            let d = self.need(raw.duration, "load.profile.duration", "duration in s, > 0")?;
            self.positive("load.profile.duration", d)
        };
        match kind.as_str() {
            "step" => {
                self.only(P, &kind, &present, &[])?;
                Ok(LoadProfile::Step)
            }
            "ramp" => {
                self.only(P, &kind, &present, &["duration"])?;
                Ok(LoadProfile::Ramp {
                    duration: duration()?,
                })
            }
            "pulse" => {
                self.only(P, &kind, &present, &["duration"])?;
                Ok(LoadProfile::Pulse {
                    duration: duration()?,
                })
            }
            _ => Err(self.bad(
                "load.profile.kind",
                Some(format!("{kind:?}")),
                format!("unknown load profile kind (allowed: {LOAD_KINDS})"),
            )),
        }
    }

    pub(super) fn initial(&self, raw: RawInitial) -> Result<Initial, SceneError> {
        let q = raw.q.unwrap_or_default();
        for (i, &v) in q.iter().enumerate() {
            self.finite(&format!("initial.q[{i}]"), v)?;
        }
        let tip_rotation = match raw.tip_rotation {
            Some(r) => self.finite("initial.tip_rotation", r)?,
            None => 0.0,
        };
        if !q.is_empty() && tip_rotation != 0.0 {
            return Err(self.bad_number(
                "initial.tip_rotation",
                tip_rotation,
                "give either initial.q or initial.tip_rotation, not both",
            ));
        }
        Ok(Initial { q, tip_rotation })
    }

    pub(super) fn simulation(&self, raw: RawSimulation) -> Result<Simulation, SceneError> {
        let duration = self.need(
            raw.duration,
            "simulation.duration",
            "simulated time in s, > 0",
        )?;
        let duration = self.positive("simulation.duration", duration)?;
        let step = self.need(raw.step, "simulation.step", "time step in s, > 0")?;
        let step = self.positive("simulation.step", step)?;
        if step >= duration {
            return Err(self.bad_number(
                "simulation.step",
                step,
                format!("must be smaller than simulation.duration = {duration}"),
            ));
        }
        let rho_inf = match raw.rho_inf {
            Some(r) if r.is_finite() && (0.0..=1.0).contains(&r) => r,
            Some(r) => {
                return Err(self.bad_number(
                    "simulation.rho_inf",
                    r,
                    "must be a finite number in [0, 1] (1: no numerical dissipation)",
                ));
            }
            None => DEFAULT_RHO_INF,
        };
        let newton_tolerance = match raw.newton_tolerance {
            Some(x) if x.is_finite() && (1e-14..=1e-2).contains(&x) => x,
            Some(x) => {
                return Err(self.bad_number(
                    "simulation.newton_tolerance",
                    x,
                    "must be a number in [1e-14, 1e-2] (relative residual)",
                ));
            }
            None => DEFAULT_NEWTON_TOLERANCE,
        };
        let newton_iterations = match raw.newton_iterations {
            Some(n) => self.integer_in("simulation.newton_iterations", n, MAX_NEWTON_ITERATIONS)?,
            None => DEFAULT_NEWTON_ITERATIONS,
        };
        Ok(Simulation {
            duration,
            step,
            rho_inf,
            newton_tolerance,
            newton_iterations,
        })
    }
}
