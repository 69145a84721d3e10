//! A validated scene converted into the simulator's plain values: the edge between the
//! scene file and the dynamics, which never see it.

use super::{Effect, HubMotion, Scene};
use crate::simulator::integrator::Newton;
use crate::simulator::motion::Prescribed;
use crate::simulator::{HubDrive, InitialShape, Integration, Link, Stiffness, TipLoad, TipMass};

impl Scene {
    /// The flexible link this scene describes, for `FlexibleLink::new`: the beam data
    /// its effects use (rotary inertia only with `rotary_inertia`, damping only with
    /// `damping`), payload, gravity, tip load, hub and initial shape; named by the
    /// model's key.
    pub fn link(&self) -> Link {
        let beam = &self.beam;
        let model = &self.model;
        Link {
            name: model.key(),
            length: beam.length,
            rho_a: beam.rho_a,
            stiffness: Stiffness {
                gj: beam.gj,
                ei: beam.ei,
                kga: beam.kga,
            },
            damping: if model.has(Effect::Damping) {
                beam.damping
            } else {
                0.0
            },
            rotary_inertia: model.has(Effect::RotaryInertia).then_some(beam.rho_i),
            payload: self.payload.as_ref().map(|p| TipMass {
                mass: p.mass,
                inertia: p.inertia,
            }),
            gravity: self.gravity.as_ref().map(|g| g.g),
            load: self.load.as_ref().map(|l| TipLoad {
                force: l.force,
                moment: l.moment,
                follower: l.follower,
                profile: l.profile,
            }),
            hub_radius: self.hub.radius,
            hub: self.hub.motion.drive(),
            initial: match &self.initial {
                None => InitialShape::Rest,
                Some(initial) if !initial.q.is_empty() => {
                    InitialShape::Coordinates(initial.q.clone())
                }
                Some(initial) => InitialShape::TipRotation(initial.tip_rotation),
            },
        }
    }

    /// The time integration of `[simulation]` (step, `rho_inf`, Newton's tolerance and
    /// iteration limit), for `driver::simulate`; the duration is passed separately.
    pub fn integration(&self) -> Integration {
        let simulation = &self.simulation;
        Integration {
            step: simulation.step,
            rho_inf: simulation.rho_inf,
            newton: Newton {
                tolerance: simulation.newton_tolerance,
                max_iterations: simulation.newton_iterations,
            },
        }
    }
}

impl HubMotion {
    /// The simulator's hub drive of this motion.
    pub fn drive(&self) -> HubDrive {
        match *self {
            HubMotion::Fixed => HubDrive::Prescribed(Prescribed::Fixed),
            HubMotion::ConstantRate { rate } => {
                HubDrive::Prescribed(Prescribed::ConstantRate { rate })
            }
            HubMotion::SpinUp { rate, ramp } => {
                HubDrive::Prescribed(Prescribed::SpinUp { rate, ramp })
            }
            HubMotion::Torque { inertia, profile } => HubDrive::Torque { inertia, profile },
        }
    }
}
