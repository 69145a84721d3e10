//! The validated scene: what [`parse`](super::parse) returns. Every value is checked
//! (finite, in range, present when an enabled effect needs it); these types carry no
//! TOML. `Scene::link` and `Scene::integration` (`convert.rs`) turn them into the
//! simulator's plain values.

use std::collections::BTreeSet;
use std::fmt;
use std::path::PathBuf;

use super::errors::{SceneError, format_numbers, shorten};
use crate::simulator::{LoadProfile, TorqueProfile};
use crate::{BaseClass, Basis, Field, FieldSpec};

/// A validated scene.
#[derive(Clone, Debug, PartialEq)]
pub struct Scene {
    /// The file the scene was read from (as given to [`parse`](super::parse) or
    /// [`load`](super::load)); used in messages.
    pub file: PathBuf,
    /// Title: `title`, or the file stem when not given.
    pub title: String,
    /// Beam material and geometry, `[beam]`.
    pub beam: Beam,
    /// The model to compile, `[model]`.
    pub model: ModelSpec,
    /// The accuracy asked of the kinematics, `[model] tolerance` and `max_curvature`.
    pub accuracy: Accuracy,
    /// Hub geometry and motion, `[hub]` (default: radius 0, fixed).
    pub hub: Hub,
    /// Rigid tip mass, `[payload]`: `Some` exactly when the `payload` effect is on.
    pub payload: Option<Payload>,
    /// Gravity, `[gravity]`: `Some` exactly when the `gravity` effect is on.
    pub gravity: Option<Gravity>,
    /// Tip load, `[load]` (optional).
    pub load: Option<Load>,
    /// Initial state, `[initial]` (optional; `None` means the undeformed beam at rest).
    pub initial: Option<Initial>,
    /// Time integration, `[simulation]`.
    pub simulation: Simulation,
    /// One line per table given for an effect that is not enabled (ignored).
    pub warnings: Vec<String>,
}

/// Beam data (`[beam]`). Values an enabled effect does not use may be absent; they are
/// then 0. Values that are given are validated whether used or not.
#[derive(Clone, Debug, PartialEq)]
pub struct Beam {
    /// Length `L`, m (> 0).
    pub length: f64,
    /// Mass per length `ρA`, kg/m (> 0).
    pub rho_a: f64,
    /// Rotary inertia per length about `e1, e2, e3` (`ρI1, ρI2, ρI3`), kg m; used with
    /// `rotary_inertia` (then each > 0), otherwise ≥ 0 or absent (zeros).
    pub rho_i: [f64; 3],
    /// Bending stiffness `[EI2, EI3]` about `e2` (field `K2`) and `e3` (field `K3`),
    /// N m² (each > 0); zeros when absent (only without bending effects).
    pub ei: [f64; 2],
    /// Torsion stiffness `GJ` (field `K1`), N m² (> 0); 0 when absent (only without
    /// `torsion`).
    pub gj: f64,
    /// Shear stiffness `[κGA2, κGA3]` for `φ12` and `φ13`, N (each > 0); zeros when
    /// absent (only without `shear`).
    pub kga: [f64; 2],
    /// Strain-rate (Kelvin–Voigt) damping coefficient, s (≥ 0): the damping stress is
    /// `damping` times the stiffness times the strain rate. Non-zero only with `damping`.
    pub damping: f64,
}

/// A physical effect a model includes (`model.effects`). The declaration order is the
/// canonical order (used by [`ModelSpec::key`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Effect {
    /// In-plane bending about `e3`: field `K3`.
    BendingZ,
    /// Out-of-plane bending about `e2`: field `K2`.
    BendingY,
    /// Torsion: field `K1`.
    Torsion,
    /// Shear deformation: `φ12` with `bending_z`, `φ13` with `bending_y`.
    Shear,
    /// Rotary inertia of the cross-sections (`rho_i`).
    RotaryInertia,
    /// Gravity (`[gravity]`).
    Gravity,
    /// Rigid tip mass (`[payload]`).
    Payload,
    /// Strain-rate damping (`beam.damping`).
    Damping,
}

impl Effect {
    /// All effects in canonical order.
    pub const ALL: [Effect; 8] = [
        Effect::BendingZ,
        Effect::BendingY,
        Effect::Torsion,
        Effect::Shear,
        Effect::RotaryInertia,
        Effect::Gravity,
        Effect::Payload,
        Effect::Damping,
    ];

    /// The name used in scene files (`"bending_z"`).
    pub fn name(self) -> &'static str {
        match self {
            Effect::BendingZ => "bending_z",
            Effect::BendingY => "bending_y",
            Effect::Torsion => "torsion",
            Effect::Shear => "shear",
            Effect::RotaryInertia => "rotary_inertia",
            Effect::Gravity => "gravity",
            Effect::Payload => "payload",
            Effect::Damping => "damping",
        }
    }

    /// Parses a name as printed by [`Effect::name`].
    pub fn from_name(name: &str) -> Option<Effect> {
        Effect::ALL.into_iter().find(|e| e.name() == name)
    }
}

impl fmt::Display for Effect {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// The model-defining settings (`[model]`).
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct ModelSpec {
    /// Truncation order `m` of the kinematics, 1..=64 (default 2).
    pub order: usize,
    /// Trial functions of every field (default Legendre).
    pub basis: Basis,
    /// Modes per active field, 1..=64 (default 4).
    pub modes: usize,
    /// Enabled effects (at least one of bending_z, bending_y, torsion).
    pub effects: BTreeSet<Effect>,
    /// The base-motion class of the equations: [`BaseClass::Planar`] for every one-link
    /// scene (its hub turns about `e3`); [`BaseClass::General`] for a link whose base
    /// may turn about any axis: a chain's link after one that bends out of plane or
    /// twists (set by the chain's validation, not by a scene key).
    pub base: BaseClass,
}

impl ModelSpec {
    /// `true` when `effect` is enabled.
    pub fn has(&self, effect: Effect) -> bool {
        self.effects.contains(&effect)
    }

    /// The active fields in coordinate (field-major) order: `K1` with torsion, `K2` with
    /// bending_y, `K3` with bending_z, `phi12` with shear and bending_z, `phi13` with
    /// shear and bending_y.
    pub fn fields(&self) -> Vec<Field> {
        Field::ALL
            .into_iter()
            .filter(|field| match field {
                Field::K1 => self.has(Effect::Torsion),
                Field::K2 => self.has(Effect::BendingY),
                Field::K3 => self.has(Effect::BendingZ),
                Field::Phi12 => self.has(Effect::Shear) && self.has(Effect::BendingZ),
                Field::Phi13 => self.has(Effect::Shear) && self.has(Effect::BendingY),
            })
            .collect()
    }

    /// The active fields ([`ModelSpec::fields`]), each with the model's basis and modes:
    /// what the build script and the uncompiled path discretise.
    pub fn field_specs(&self) -> Vec<FieldSpec> {
        self.fields()
            .into_iter()
            .map(|field| FieldSpec {
                field,
                basis: self.basis,
                modes: self.modes,
            })
            .collect()
    }

    /// Number of elastic coordinates: active fields × modes (a torque-driven hub adds
    /// its angle on top of these).
    pub fn n_coordinates(&self) -> usize {
        self.fields().len() * self.modes
    }

    /// A stable key of the model-defining settings: `o{order}_{basis}_m{modes}_{effects}`
    /// with the effects in canonical order joined by `_`, e.g.
    /// `"o2_legendre_m4_bending_z"` or `"o3_clamped_free_m6_bending_z_shear_rotary_inertia"`,
    /// and the suffix `_general_base` for [`BaseClass::General`] (a planar model's key has
    /// no suffix).
    ///
    /// Equal for scenes that compile to the same model (the fields follow from the
    /// effects), whatever their title, file name, beam data, hub motion or simulation
    /// settings; different whenever order, basis, modes or effects differ. It is
    /// lowercase ASCII letters, digits and `_`, starts with a letter, and so is usable
    /// as a Rust module or file name.
    pub fn key(&self) -> String {
        let mut key = format!("o{}_{}_m{}", self.order, self.basis.name(), self.modes);
        for effect in &self.effects {
            key.push('_');
            key.push_str(effect.name());
        }
        if self.base == BaseClass::General {
            key.push_str("_general_base");
        }
        key
    }
}

/// The accuracy a scene asks of its kinematics (`[model]`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Accuracy {
    /// `tolerance`: the largest acceptable truncation error of `R_ek` (absolute, the
    /// rotation has unit size). With `order = "auto"` it chooses the order; in every
    /// simulation, a next series term at the tip above it is reported as a warning
    /// (default [`DEFAULT_TOLERANCE`]).
    pub tolerance: f64,
    /// `max_curvature`: the largest total curvature `θ = ∫|K| dξ` (rad) the scene expects;
    /// required with `order = "auto"`.
    pub max_curvature: Option<f64>,
    /// `true` when the order was chosen by `order = "auto"`: the smallest with
    /// `Σ_{j>m} θ^j/j! ≤ tolerance` (`crate::reference::truncation::order_for`).
    pub auto_order: bool,
}

/// Tolerance of the truncation warning when `[model] tolerance` is not given.
pub const DEFAULT_TOLERANCE: f64 = 1e-3;

/// The hub (`[hub]`): it turns about the body axis `e3`, which is fixed in space (the
/// inertial `Z` axis).
#[derive(Clone, Debug, PartialEq)]
pub struct Hub {
    /// Offset of the beam root from the axis along `e1`, m (≥ 0, default 0).
    pub radius: f64,
    /// The hub's rotation (default fixed).
    pub motion: HubMotion,
}

/// How the hub turns about `e3` (`hub.motion`, tagged by `kind`).
#[derive(Clone, Debug, PartialEq)]
pub enum HubMotion {
    /// `kind = "fixed"`: the hub does not move.
    Fixed,
    /// `kind = "constant_rate"`: `θ = rate · t` from `t = 0`.
    ConstantRate {
        /// Hub rate, rad/s (any sign).
        rate: f64,
    },
    /// `kind = "spin_up"`: the smooth spin-up of Kane, Ryan & Banerjee, `θ(t) =
    /// (Ω/T)[t²/2 + (T/2π)²(cos(2πt/T) − 1)]` for `t ≤ T`, `Ω (t − T/2)` after.
    SpinUp {
        /// Final rate `Ω`, rad/s (any sign).
        rate: f64,
        /// Spin-up time `T`, s (> 0).
        ramp: f64,
    },
    /// `kind = "torque"`: the hub angle is a coordinate, driven by a torque about `e3`.
    Torque {
        /// Hub moment of inertia about `e3`, kg m² (> 0).
        inertia: f64,
        /// The applied torque (`hub.motion.profile`, tagged by `kind`: `"bang_bang"`,
        /// `"constant"`, `"pulse"`).
        profile: TorqueProfile,
    },
}

/// A rigid tip mass (`[payload]`), attached to the tip section.
#[derive(Clone, Debug, PartialEq)]
pub struct Payload {
    /// Mass, kg (≥ 0).
    pub mass: f64,
    /// Principal moments of inertia about the tip section's axes `e1, e2, e3`, through
    /// the tip, kg m² (each ≥ 0; default zeros).
    pub inertia: [f64; 3],
}

/// Gravity (`[gravity]`).
#[derive(Clone, Debug, PartialEq)]
pub struct Gravity {
    /// Gravitational acceleration in inertial components (the hub axis is inertial
    /// `Z`), m/s² (finite).
    pub g: [f64; 3],
}

/// A load at the tip (`[load]`).
#[derive(Clone, Debug, PartialEq)]
pub struct Load {
    /// Force, N: body-frame components, or tip-section components if `follower`
    /// (default zeros).
    pub force: [f64; 3],
    /// Moment, N m: body-frame components, or tip-section components if `follower`
    /// (default zeros).
    pub moment: [f64; 3],
    /// `true`: the load turns with the tip section (a follower load); `false` (default):
    /// fixed in the body frame.
    pub follower: bool,
    /// Time history of the load (`load.profile`, tagged by `kind`: `"step"`, `"ramp"`,
    /// `"pulse"`; default step).
    pub profile: LoadProfile,
}

/// The initial state (`[initial]`); velocities start at zero. At most one of the two is
/// non-default.
#[derive(Clone, Debug, PartialEq)]
pub struct Initial {
    /// Generalised coordinates, field-major (empty: not given). Each finite; the length
    /// is checked against the model by [`Scene::validate_initial`].
    pub q: Vec<f64>,
    /// Tip rotation, rad: the lowest mode shape scaled to this tip rotation (0: not
    /// given).
    pub tip_rotation: f64,
}

/// Time integration (`[simulation]`).
#[derive(Clone, Debug, PartialEq)]
pub struct Simulation {
    /// Simulated time, s (> 0).
    pub duration: f64,
    /// Time step, s (> 0, < duration).
    pub step: f64,
    /// Spectral radius of the integrator at infinite frequency, in `[0, 1]` (1: no
    /// numerical dissipation; default 0.9).
    pub rho_inf: f64,
    /// Newton's convergence test: residual ≤ this × the step's residual scale (default
    /// 1e-10, in [1e-14, 1e-2]).
    pub newton_tolerance: f64,
    /// Most Newton corrections per step before the run stops with an error (default 20,
    /// in 1..=1000).
    pub newton_iterations: usize,
}

impl Scene {
    /// The scene with `simulation.duration` replaced (a `--duration` override),
    /// validated like the file's value: finite, > 0 and greater than `simulation.step`.
    pub fn with_duration(mut self, duration: f64) -> Result<Scene, SceneError> {
        self.simulation = checked_duration(&self.file, &self.simulation, duration)?;
        Ok(self)
    }

    /// Checks `initial.q`, if given, against the model's number of coordinates
    /// `n_coordinates` (the caller knows it: [`ModelSpec::n_coordinates`], plus one for
    /// a torque-driven hub's angle if the model counts it).
    pub fn validate_initial(&self, n_coordinates: usize) -> Result<(), SceneError> {
        let Some(initial) = &self.initial else {
            return Ok(());
        };
        if initial.q.is_empty() || initial.q.len() == n_coordinates {
            return Ok(());
        }
        let layout: Vec<String> = self
            .model
            .fields()
            .iter()
            .map(|f| format!("{f} × {}", self.model.modes))
            .collect();
        Err(SceneError {
            file: self.file.clone(),
            line: None,
            key: Some("initial.q".to_string()),
            value: Some(shorten(&format_numbers(&initial.q))),
            message: format!(
                "has {} entries, the model has {n_coordinates} coordinates (field-major: {})",
                initial.q.len(),
                layout.join(", ")
            ),
            unknown_key: false,
        })
    }
}

/// A scene file: one link on a hub, or a chain of links (`[[link]]`).
// A scene is read once and unpacked at once: its size does not matter.
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Debug, PartialEq)]
pub enum SceneFile {
    /// A scene without `[[link]]`.
    Link(Scene),
    /// A scene with `[[link]]`.
    Chain(ChainScene),
}

/// A validated chain scene (`[[link]]`): links carried by the deformed tips of the links
/// before them.
#[derive(Clone, Debug, PartialEq)]
pub struct ChainScene {
    /// The file the scene was read from; used in messages.
    pub file: PathBuf,
    /// Title: `title`, or the file stem when not given.
    pub title: String,
    /// The links from the base outwards (at least one).
    pub links: Vec<ChainLink>,
    /// Gravity, `[gravity]`: `Some` when a rigid link or a flexible link whose effects
    /// name `gravity` uses it.
    pub gravity: Option<Gravity>,
    /// A load at the last link's tip, `[load]`: dead components in that link's joint
    /// frame, follower components in its tip section frame.
    pub load: Option<Load>,
    /// Time integration, `[simulation]`.
    pub simulation: Simulation,
    /// One line per table that is given but ignored.
    pub warnings: Vec<String>,
}

/// One link of a chain (`[[link]]`).
#[derive(Clone, Debug, PartialEq)]
pub struct ChainLink {
    /// `name`, or `link{k}` (1-based) when not given.
    pub name: String,
    /// `[link.beam]`: for a rigid link only `length`, `rho_a` and `rho_i` are used (its
    /// mass `ρA L`, its rotary inertia `ρI L` about its axes).
    pub beam: Beam,
    /// `[link.model]` with its accuracy; `None`: a rigid link.
    pub model: Option<(ModelSpec, Accuracy)>,
    /// `[link.joint]`: the joint that carries this link.
    pub joint: Joint,
    /// `[link.payload]`, at this link's tip: always used by a rigid link, by a flexible
    /// one with the `payload` effect.
    pub payload: Option<Payload>,
    /// `[link.initial]` (flexible links only).
    pub initial: Option<Initial>,
}

/// A chain's joint (`[link.joint]`): joint 1 turns about the inertial `Z` axis at the
/// origin, joint `k > 1` about the `e3` of the previous link's tip section.
#[derive(Clone, Debug, PartialEq)]
pub struct Joint {
    /// Offset of the link's root from the joint axis along the link's `e1`, m (≥ 0).
    pub radius: f64,
    /// The joint's motion (every kind of `hub.motion`; default fixed).
    pub motion: HubMotion,
    /// The rest angle, rad, added to the motion's angle (default 0).
    pub angle: f64,
}

impl ChainLink {
    /// `true` for a link without `[link.model]`.
    pub fn is_rigid(&self) -> bool {
        self.model.is_none()
    }

    /// The number of elastic coordinates (0 for a rigid link).
    pub fn n_coordinates(&self) -> usize {
        self.model.as_ref().map_or(0, |(m, _)| m.n_coordinates())
    }
}

impl ChainScene {
    /// The scene with `simulation.duration` replaced (a `--duration` override), as
    /// [`Scene::with_duration`].
    pub fn with_duration(mut self, duration: f64) -> Result<ChainScene, SceneError> {
        self.simulation = checked_duration(&self.file, &self.simulation, duration)?;
        Ok(self)
    }
}

/// `simulation` with its duration replaced, checked as the file's value is.
fn checked_duration(
    file: &std::path::Path,
    simulation: &Simulation,
    duration: f64,
) -> Result<Simulation, SceneError> {
    let error = |message: String| SceneError {
        file: file.to_path_buf(),
        line: None,
        key: Some("--duration".to_string()),
        value: Some(format!("{duration}")),
        message,
        unknown_key: false,
    };
    if !(duration.is_finite() && duration > 0.0) {
        return Err(error("must be a finite number > 0".to_string()));
    }
    if simulation.step >= duration {
        return Err(error(format!(
            "must be greater than simulation.step = {}",
            simulation.step
        )));
    }
    Ok(Simulation {
        duration,
        ..simulation.clone()
    })
}
