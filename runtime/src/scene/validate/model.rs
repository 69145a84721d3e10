//! `[model]` (effects, order, basis, modes, accuracy) and `[beam]`.

use std::collections::BTreeSet;

use super::{Ctx, DEFAULT_MODES, DEFAULT_ORDER, MAX_MODES, MAX_ORDER};
use crate::scene::SceneError;
use crate::scene::raw::{RawBeam, RawModel, RawOrder};
use crate::scene::spec::{Accuracy, Beam, DEFAULT_TOLERANCE, Effect, ModelSpec};
use crate::{BaseClass, Basis};

impl Ctx<'_, '_> {
    pub(super) fn model(&self, raw: RawModel) -> Result<(ModelSpec, Accuracy), SceneError> {
        let all: Vec<&str> = Effect::ALL.iter().map(|e| e.name()).collect();
        let names = self.need(
            raw.effects,
            "model.effects",
            &format!("a list such as [\"bending_z\"], from: {}", all.join(", ")),
        )?;
        let mut effects = BTreeSet::new();
        for (i, name) in names.iter().enumerate() {
            let key = format!("model.effects[{i}]");
            let Some(effect) = Effect::from_name(name) else {
                return Err(self.bad(
                    &key,
                    Some(format!("{name:?}")),
                    format!("unknown effect (allowed: {})", all.join(", ")),
                ));
            };
            if !effects.insert(effect) {
                return Err(self.bad(&key, Some(format!("{name:?}")), "is listed twice"));
            }
        }
        let has = |e: Effect| effects.contains(&e);
        let listed = || {
            let quoted: Vec<String> = names.iter().map(|n| format!("{n:?}")).collect();
            Some(format!("[{}]", quoted.join(", ")))
        };
        let bending = has(Effect::BendingZ) || has(Effect::BendingY);
        if !bending && !has(Effect::Torsion) {
            return Err(self.bad(
                "model.effects",
                listed(),
                "needs at least one of \"bending_z\", \"bending_y\", \"torsion\"",
            ));
        }
        if has(Effect::Shear) && !bending {
            return Err(self.bad(
                "model.effects",
                listed(),
                "\"shear\" needs \"bending_z\" or \"bending_y\" (it adds the shear angle of \
                 each bending field)",
            ));
        }
        for effect in [Effect::Shear, Effect::Torsion] {
            if has(effect) && !has(Effect::RotaryInertia) {
                return Err(self.bad(
                    "model.effects",
                    listed(),
                    format!(
                        "\"{effect}\" needs \"rotary_inertia\" (without rotary inertia the \
                         mass matrix is singular)"
                    ),
                ));
            }
        }
        let tolerance = match raw.tolerance {
            Some(x) if x.is_finite() && x > 0.0 && x < 1.0 => x,
            Some(x) => {
                return Err(self.bad_number(
                    "model.tolerance",
                    x,
                    "must be a number in (0, 1) (absolute truncation error of the rotation)",
                ));
            }
            None => DEFAULT_TOLERANCE,
        };
        let max_curvature = match raw.max_curvature {
            Some(x) if x.is_finite() && x > 0.0 => Some(x),
            Some(x) => {
                return Err(self.bad_number(
                    "model.max_curvature",
                    x,
                    "must be a finite number > 0 (rad, the largest ∫|K| dξ expected)",
                ));
            }
            None => None,
        };
        let (order, auto_order) = match raw.order {
            None => (DEFAULT_ORDER, false),
            Some(RawOrder::Integer(n)) => (self.integer_in("model.order", n, MAX_ORDER)?, false),
            Some(RawOrder::Text(text)) if text == "auto" => {
                if raw.tolerance.is_none() {
                    return Err(self.missing(
                        "model.tolerance",
                        "order = \"auto\" needs a tolerance (the largest acceptable \
                         truncation error, e.g. 1e-6)",
                    ));
                }
                let Some(theta) = max_curvature else {
                    return Err(self.missing(
                        "model.max_curvature",
                        "order = \"auto\" needs max_curvature (rad, the largest ∫|K| dξ \
                         expected)",
                    ));
                };
                let order = crate::reference::truncation::order_for(tolerance, theta)
                    .map_err(|e| self.bad("model.order", Some("\"auto\"".into()), e))?;
                (order, true)
            }
            Some(RawOrder::Text(text)) => {
                return Err(self.bad(
                    "model.order",
                    Some(format!("{text:?}")),
                    "must be an integer in 1..=64 or \"auto\"",
                ));
            }
        };
        let basis = match raw.basis {
            None => Basis::Legendre,
            Some(name) => Basis::from_name(&name).ok_or_else(|| {
                let all: Vec<&str> = Basis::ALL.iter().map(|b| b.name()).collect();
                self.bad(
                    "model.basis",
                    Some(format!("{name:?}")),
                    format!("unknown basis (allowed: {})", all.join(", ")),
                )
            })?,
        };
        let modes = match raw.modes {
            None => DEFAULT_MODES,
            Some(n) => self.integer_in("model.modes", n, MAX_MODES)?,
        };
        Ok((
            ModelSpec {
                order,
                basis,
                modes,
                effects,
                base: BaseClass::Planar,
            },
            Accuracy {
                tolerance,
                max_curvature,
                auto_order,
            },
        ))
    }

    pub(super) fn beam(&self, raw: RawBeam, model: &ModelSpec) -> Result<Beam, SceneError> {
        let length = self.need(raw.length, "beam.length", "beam length in m, a number > 0")?;
        let length = self.positive("beam.length", length)?;
        let rho_a = self.need(raw.rho_a, "beam.rho_a", "mass per length in kg/m, > 0")?;
        let rho_a = self.positive("beam.rho_a", rho_a)?;

        let bending: Vec<&str> = [Effect::BendingZ, Effect::BendingY]
            .into_iter()
            .filter(|&e| model.has(e))
            .map(Effect::name)
            .collect();
        let ei = match raw.ei {
            Some(ei) => self.array("beam.ei", &ei, Ctx::positive, "[EI2, EI3] in N m², > 0")?,
            None if !bending.is_empty() => {
                return Err(self.missing(
                    "beam.ei",
                    format!(
                        "missing (required by effect \"{}\": [EI2, EI3] in N m², each > 0)",
                        bending[0]
                    ),
                ));
            }
            None => [0.0; 2],
        };
        let gj = match raw.gj {
            Some(gj) => self.positive("beam.gj", gj)?,
            None if model.has(Effect::Torsion) => {
                return Err(self.missing(
                    "beam.gj",
                    "missing (required by effect \"torsion\": torsion stiffness GJ in N m², > 0)",
                ));
            }
            None => 0.0,
        };
        let kga = match raw.kga {
            Some(kga) => self.array("beam.kga", &kga, Ctx::positive, "[kGA2, kGA3] in N, > 0")?,
            None if model.has(Effect::Shear) => {
                return Err(self.missing(
                    "beam.kga",
                    "missing (required by effect \"shear\": [kGA2, kGA3] in N, each > 0)",
                ));
            }
            None => [0.0; 2],
        };
        let rotary = model.has(Effect::RotaryInertia);
        let rho_i = match raw.rho_i {
            Some(rho_i) if rotary => self.array(
                "beam.rho_i",
                &rho_i,
                Ctx::positive,
                "[rhoI1, rhoI2, rhoI3] in kg m, > 0 with rotary_inertia",
            )?,
            Some(rho_i) => self.array(
                "beam.rho_i",
                &rho_i,
                Ctx::non_negative,
                "[rhoI1, rhoI2, rhoI3] in kg m, >= 0",
            )?,
            None if rotary => {
                return Err(self.missing(
                    "beam.rho_i",
                    "missing (required by effect \"rotary_inertia\": [rhoI1, rhoI2, rhoI3] in \
                     kg m, each > 0)",
                ));
            }
            None => [0.0; 3],
        };
        let damping = match raw.damping {
            Some(d) => {
                let d = self.non_negative("beam.damping", d)?;
                if d > 0.0 && !model.has(Effect::Damping) {
                    return Err(self.bad_number(
                        "beam.damping",
                        d,
                        "needs \"damping\" in model.effects (without it the damping would be \
                         ignored)",
                    ));
                }
                d
            }
            None if model.has(Effect::Damping) => {
                return Err(self.missing(
                    "beam.damping",
                    "missing (required by effect \"damping\": strain-rate coefficient in s, >= 0)",
                ));
            }
            None => 0.0,
        };
        Ok(Beam {
            length,
            rho_a,
            rho_i,
            ei,
            gj,
            kga,
            damping,
        })
    }
}
