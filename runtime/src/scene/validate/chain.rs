//! Chain scenes (`[[link]]`): each link's tables validated as the one-link scene's are,
//! with keys under `link[i].` (the hub's as `link[i].joint`), and the rules of a chain.

use std::collections::BTreeSet;

use super::{Ctx, DEFAULT_MODES, DEFAULT_ORDER};
use crate::scene::SceneError;
use crate::scene::raw::{RawHub, RawLink, RawScene};
use crate::scene::spec::{ChainLink, ChainScene, Effect, Joint, ModelSpec, SceneFile};
use crate::{BaseClass, Basis};

impl Ctx<'_, '_> {
    /// A one-link scene, or a chain when the file has `[[link]]`.
    pub(in crate::scene) fn scene_file(&self, mut raw: RawScene) -> Result<SceneFile, SceneError> {
        match raw.link.take() {
            None => self.scene(raw).map(SceneFile::Link),
            Some(links) => self.chain(raw, links).map(SceneFile::Chain),
        }
    }

    fn chain(&self, raw: RawScene, links: Vec<RawLink>) -> Result<ChainScene, SceneError> {
        let one_link_tables = [
            ("beam", raw.beam.is_some()),
            ("model", raw.model.is_some()),
            ("hub", raw.hub.is_some()),
            ("payload", raw.payload.is_some()),
            ("initial", raw.initial.is_some()),
        ];
        if let Some((table, _)) = one_link_tables.iter().find(|(_, given)| *given) {
            return Err(self.bad(
                table,
                None,
                format!(
                    "a scene with [[link]] takes no [{table}]: give it per link (as \
                     [link.beam], [link.model], [link.joint], [link.payload], [link.initial])"
                ),
            ));
        }
        if links.is_empty() {
            return Err(self.bad(
                "link",
                Some("[]".into()),
                "must hold at least one link (a [[link]] table each)",
            ));
        }
        let title = self.title(raw.title);
        let mut warnings = Vec::new();
        let mut links = links
            .into_iter()
            .enumerate()
            .map(|(i, link)| self.for_link(i).chain_link(i, link, &mut warnings))
            .collect::<Result<Vec<_>, _>>()?;
        // A link after one that bends out of plane or twists has a base that turns about
        // any axis: the general base-motion class (its model key says so).
        let mut out_of_plane = false;
        for link in &mut links {
            if let Some((spec, _)) = &mut link.model {
                if out_of_plane {
                    spec.base = BaseClass::General;
                }
                out_of_plane |= spec.has(Effect::BendingY) || spec.has(Effect::Torsion);
            }
        }
        let gravity = raw.gravity.map(|g| self.gravity(g)).transpose()?;
        let named = links.iter().position(|l| {
            l.model
                .as_ref()
                .is_some_and(|(m, _)| m.has(Effect::Gravity))
        });
        let rigid = links.iter().any(ChainLink::is_rigid);
        let gravity = match (gravity, named, rigid) {
            (None, Some(i), _) => {
                return Err(self.missing(
                    "gravity",
                    format!(
                        "missing table [gravity] (required by effect \"gravity\" of \
                         link[{i}]: g)"
                    ),
                ));
            }
            (Some(_), None, false) => {
                warnings.push(format!(
                    "{}: [gravity] is ignored: no link is rigid or names \"gravity\" in its \
                     model.effects (add it to simulate this effect)",
                    self.file.display()
                ));
                None
            }
            (gravity, _, _) => gravity,
        };
        let load = raw.load.map(|l| self.load(l)).transpose()?;
        if let Some(load) = &load
            && !out_of_plane
            && (load.force[2] != 0.0 || load.moment[0] != 0.0 || load.moment[1] != 0.0)
        {
            warnings.push(format!(
                "{}: load.force[2], load.moment[0] and load.moment[1] do no work on a planar \
                 chain (no link names torsion or bending_y) and are ignored",
                self.file.display()
            ));
        }
        let simulation = self.simulation(self.need(
            raw.simulation,
            "simulation",
            "a table [simulation] with `duration` and `step`",
        )?)?;
        Ok(ChainScene {
            file: self.file.to_path_buf(),
            title,
            links,
            gravity,
            load,
            simulation,
            warnings,
        })
    }

    /// Link `index` of a chain; `self` is that link's context (`Ctx::for_link`).
    fn chain_link(
        &self,
        index: usize,
        raw: RawLink,
        warnings: &mut Vec<String>,
    ) -> Result<ChainLink, SceneError> {
        let name = match raw.name {
            Some(name) if name.trim().is_empty() => {
                return Err(self.bad("name", None, "must not be empty"));
            }
            Some(name) => name,
            None => format!("link{}", index + 1),
        };
        let model = raw.model.map(|m| self.model(m)).transpose()?;
        // A rigid link's beam: no effect asks for a stiffness.
        let rigid_spec = ModelSpec {
            order: DEFAULT_ORDER,
            basis: Basis::Legendre,
            modes: DEFAULT_MODES,
            effects: BTreeSet::new(),
            base: BaseClass::Planar,
        };
        let beam = self.beam(
            self.need(
                raw.beam,
                "beam",
                "a table [link.beam] with at least `length` and `rho_a`",
            )?,
            model.as_ref().map_or(&rigid_spec, |(m, _)| m),
        )?;
        let joint = match raw.joint {
            Some(joint) => {
                let hub = self.hub(RawHub {
                    radius: joint.radius,
                    motion: joint.motion,
                })?;
                let angle = match joint.angle {
                    Some(angle) => self.finite("hub.angle", angle)?,
                    None => 0.0,
                };
                Joint {
                    radius: hub.radius,
                    motion: hub.motion,
                    angle,
                }
            }
            None => Joint {
                radius: 0.0,
                motion: crate::scene::HubMotion::Fixed,
                angle: 0.0,
            },
        };
        let payload = raw.payload.map(|p| self.payload(p)).transpose()?;
        let payload = match &model {
            Some((spec, _)) => {
                self.effect_table(payload, spec, Effect::Payload, "mass and inertia", warnings)?
            }
            None => payload,
        };
        let initial = match (raw.initial, &model) {
            (None, _) => None,
            (Some(_), None) => {
                return Err(self.bad(
                    "initial",
                    None,
                    "a rigid link (no [link.model]) has no elastic coordinates to start from",
                ));
            }
            (Some(initial), Some((spec, _))) => {
                let initial = self.initial(initial)?;
                let n = spec.n_coordinates();
                if !initial.q.is_empty() && initial.q.len() != n {
                    return Err(self.bad(
                        "initial.q",
                        None,
                        format!(
                            "has {} entries, the link's model has {n} elastic coordinates \
                             (field-major)",
                            initial.q.len()
                        ),
                    ));
                }
                Some(initial)
            }
        };
        Ok(ChainLink {
            name,
            beam,
            model,
            joint,
            payload,
            initial,
        })
    }
}
