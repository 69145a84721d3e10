//! A validated scene converted into the simulator's plain values: the edge between the
//! scene file and the dynamics, which never see it.

use super::{ChainScene, Effect, HubMotion, ModelSpec, Scene};
use crate::simulator::chain::{Body, Chain, Member, RigidLink};
use crate::simulator::dynamics::FlexibleLink;
use crate::simulator::integrator::Newton;
use crate::simulator::motion::Prescribed;
use crate::simulator::{HubDrive, InitialShape, Integration, Link, Stiffness, TipLoad, TipMass};
use crate::{Coordinate, Kinematics};

impl Scene {
    /// The flexible link this scene describes, for `FlexibleLink::new`: the beam data
    /// its effects use (rotary inertia only with `rotary_inertia`, damping only with
    /// `damping`), payload, gravity, tip load, hub and initial shape; named by the
    /// model's key.
    pub fn link(&self) -> Link {
        let (beam, model) = (&self.beam, &self.model);
        let (stiffness, damping, rotary_inertia) = beam_terms(beam, model);
        Link {
            name: model.key(),
            length: beam.length,
            rho_a: beam.rho_a,
            stiffness,
            damping,
            rotary_inertia,
            payload: self.payload.as_ref().map(tip_mass),
            gravity: self.gravity.as_ref().map(|g| g.g),
            load: self.load.as_ref().map(tip_load),
            hub_radius: self.hub.radius,
            hub: self.hub.motion.drive(),
            initial: initial_shape(self.initial.as_ref()),
        }
    }

    /// The time integration of `[simulation]` (step, `rho_inf`, Newton's tolerance and
    /// iteration limit), for `driver::simulate`; the duration is passed separately.
    pub fn integration(&self) -> Integration {
        integration(&self.simulation)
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

impl ChainScene {
    /// The chain this scene describes, each flexible link on the kinematics
    /// `kinematics(k, model)` returns for link `k` (a compiled model or the generic
    /// evaluator, with its coordinates).
    ///
    /// # Errors
    /// The first message of `kinematics` or of a link's set-up, naming the link.
    pub fn chain(
        &self,
        mut kinematics: impl FnMut(
            usize,
            &ModelSpec,
        ) -> Result<(Box<dyn Kinematics>, Vec<Coordinate>), String>,
    ) -> Result<Chain, String> {
        let last = self.links.len().saturating_sub(1);
        let mut members = Vec::with_capacity(self.links.len());
        for (k, link) in self.links.iter().enumerate() {
            let beam = &link.beam;
            let payload = link.payload.as_ref().map(tip_mass);
            let (body, gravity) = match &link.model {
                None => (
                    Body::Rigid(RigidLink {
                        length: beam.length,
                        rho_a: beam.rho_a,
                        rho_i: beam.rho_i,
                        radius: link.joint.radius,
                        payload,
                    }),
                    true,
                ),
                Some((model, _)) => {
                    let (stiffness, damping, rotary_inertia) = beam_terms(beam, model);
                    let plain = Link {
                        name: format!("link[{k}] ({})", model.key()),
                        length: beam.length,
                        rho_a: beam.rho_a,
                        stiffness,
                        damping,
                        rotary_inertia,
                        payload,
                        gravity: None,
                        load: (k == last)
                            .then(|| self.load.as_ref().map(tip_load))
                            .flatten(),
                        hub_radius: link.joint.radius,
                        hub: HubDrive::Prescribed(Prescribed::Fixed),
                        initial: initial_shape(link.initial.as_ref()),
                    };
                    let (kinematics, coordinates) = kinematics(k, model)?;
                    // The generated projected rows where the model has them, else the
                    // Gauss-point pass (on the exact Taylor table where the order allows).
                    let flexible = FlexibleLink::new(&plain, kinematics, &coordinates)
                        .map_err(|e| format!("link[{k}]: {e}"))?;
                    (
                        Body::Flexible(Box::new(flexible)),
                        model.has(Effect::Gravity),
                    )
                }
            };
            members.push(Member {
                name: link.name.clone(),
                body,
                rest_angle: link.joint.angle,
                drive: link.joint.motion.drive(),
                gravity: gravity && self.gravity.is_some(),
            });
        }
        Chain::new(
            members,
            self.gravity.as_ref().map(|g| g.g),
            self.load.as_ref().map(tip_load),
        )
    }

    /// The time integration of `[simulation]`, as [`Scene::integration`].
    pub fn integration(&self) -> Integration {
        integration(&self.simulation)
    }
}

/// What a link's beam data give its model: the stiffness, the damping coefficient (with
/// `damping`) and the rotary inertia (with `rotary_inertia`).
fn beam_terms(beam: &super::Beam, model: &ModelSpec) -> (Stiffness, f64, Option<[f64; 3]>) {
    let damping = if model.has(Effect::Damping) {
        beam.damping
    } else {
        0.0
    };
    let stiffness = Stiffness {
        gj: beam.gj,
        ei: beam.ei,
        kga: beam.kga,
    };
    (
        stiffness,
        damping,
        model.has(Effect::RotaryInertia).then_some(beam.rho_i),
    )
}

fn tip_mass(p: &super::Payload) -> TipMass {
    TipMass {
        mass: p.mass,
        inertia: p.inertia,
    }
}

fn tip_load(l: &super::Load) -> TipLoad {
    TipLoad {
        force: l.force,
        moment: l.moment,
        follower: l.follower,
        profile: l.profile,
    }
}

fn initial_shape(initial: Option<&super::Initial>) -> InitialShape {
    match initial {
        None => InitialShape::Rest,
        Some(initial) if !initial.q.is_empty() => InitialShape::Coordinates(initial.q.clone()),
        Some(initial) => InitialShape::TipRotation(initial.tip_rotation),
    }
}

fn integration(simulation: &super::Simulation) -> Integration {
    Integration {
        step: simulation.step,
        rho_inf: simulation.rho_inf,
        newton: Newton {
            tolerance: simulation.newton_tolerance,
            max_iterations: simulation.newton_iterations,
        },
    }
}

impl Scene {
    /// This one-link scene as a chain of one link (its hub the chain's first joint, at
    /// rest angle 0): what `ritz linearize` works on.
    pub fn as_chain(&self) -> ChainScene {
        ChainScene {
            file: self.file.clone(),
            title: self.title.clone(),
            links: vec![super::ChainLink {
                name: "link1".to_string(),
                beam: self.beam.clone(),
                model: Some((self.model.clone(), self.accuracy)),
                joint: super::Joint {
                    radius: self.hub.radius,
                    motion: self.hub.motion.clone(),
                    angle: 0.0,
                },
                payload: self.payload.clone(),
                initial: self.initial.clone(),
            }],
            gravity: self.gravity.clone(),
            load: self.load.clone(),
            simulation: self.simulation.clone(),
            warnings: self.warnings.clone(),
        }
    }
}
