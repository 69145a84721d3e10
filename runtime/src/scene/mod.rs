//! Scene files: what to simulate, as TOML (format reference: `docs/SCENES.md`).
//!
//! A scene names the beam's material data, the model (fields, basis, modes, order,
//! effects), the hub's motion, optional payload, gravity, tip load and initial state,
//! and the time integration. [`parse`] and [`load`] deserialise the text into private
//! raw structs (serde, unknown keys denied), then validate everything into the public
//! [`Scene`]: every number finite and in range, every key an enabled effect needs
//! present; a table given for an effect that is not enabled is ignored with a warning
//! (`Scene::warnings`).
//!
//! Every failure is one [`SceneError`], displayed as a single line naming the file, the
//! line when known, the dotted key, the offending value and what is allowed:
//!
//! ```text
//! scenes/bad.toml:3: beam.length = -1: must be a finite number > 0
//! scenes/x.toml:9: unknown key beam.lenght (allowed: length, rho_a, rho_i, ei, gj, kga, damping)
//! ```

use std::collections::BTreeSet;
use std::fmt;
use std::ops::Range;
use std::path::{Path, PathBuf};

use serde::Deserialize;
use toml::de::{DeTable, DeValue};

mod convert;

pub use crate::simulator::{LoadProfile, TorqueProfile};
use crate::{Basis, Field};

// ---------------------------------------------------------------------------------------
// Public model
// ---------------------------------------------------------------------------------------

/// A validated scene.
#[derive(Clone, Debug, PartialEq)]
pub struct Scene {
    /// The file the scene was read from (as given to [`parse`] or [`load`]); used in
    /// messages.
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

    /// Number of elastic coordinates: active fields × modes (a torque-driven hub adds
    /// its angle on top of these).
    pub fn n_coordinates(&self) -> usize {
        self.fields().len() * self.modes
    }

    /// A stable key of the model-defining settings: `o{order}_{basis}_m{modes}_{effects}`
    /// with the effects in canonical order joined by `_`, e.g.
    /// `"o2_legendre_m4_bending_z"` or `"o3_clamped_free_m6_bending_z_shear_rotary_inertia"`.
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
        let error = |message: String| SceneError {
            file: self.file.clone(),
            line: None,
            key: Some("--duration".to_string()),
            value: Some(format!("{duration}")),
            message,
            unknown_key: false,
        };
        if !(duration.is_finite() && duration > 0.0) {
            return Err(error("must be a finite number > 0".to_string()));
        }
        if self.simulation.step >= duration {
            return Err(error(format!(
                "must be greater than simulation.step = {}",
                self.simulation.step
            )));
        }
        self.simulation.duration = duration;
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

// ---------------------------------------------------------------------------------------
// Errors
// ---------------------------------------------------------------------------------------

/// Why a scene was rejected. `Display` is one line:
/// `<file>[:<line>]: <key>[ = <value>]: <what is allowed>`, or
/// `<file>[:<line>]: unknown key <key> (allowed: …)`, or `<file>[:<line>]: <message>`
/// for unreadable files and TOML syntax errors.
#[derive(Clone, Debug, PartialEq)]
pub struct SceneError {
    file: PathBuf,
    line: Option<usize>,
    key: Option<String>,
    value: Option<String>,
    message: String,
    unknown_key: bool,
}

impl SceneError {
    fn plain(file: &Path, line: Option<usize>, message: String) -> SceneError {
        SceneError {
            file: file.to_path_buf(),
            line,
            key: None,
            value: None,
            message,
            unknown_key: false,
        }
    }

    /// The scene file.
    pub fn file(&self) -> &Path {
        &self.file
    }

    /// The 1-based line of the offending key, when known.
    pub fn line(&self) -> Option<usize> {
        self.line
    }

    /// The dotted key (`"beam.length"`, `"model.effects[2]"`, `"--duration"`), when the
    /// error concerns one.
    pub fn key(&self) -> Option<&str> {
        self.key.as_deref()
    }

    /// The offending value as written (`"-1"`, `"\"ten\""`), when there is one.
    pub fn value(&self) -> Option<&str> {
        self.value.as_deref()
    }

    /// What is wrong or allowed (for an unknown key: `"allowed: length, rho_a, …"`).
    pub fn message(&self) -> &str {
        &self.message
    }

    /// `true` for an unknown key.
    pub fn is_unknown_key(&self) -> bool {
        self.unknown_key
    }
}

impl fmt::Display for SceneError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.file.display())?;
        if let Some(line) = self.line {
            write!(f, ":{line}")?;
        }
        f.write_str(": ")?;
        let message = one_line(&self.message);
        match (&self.key, &self.value) {
            (Some(key), _) if self.unknown_key => {
                write!(f, "unknown key {key} ({message})")
            }
            (Some(key), Some(value)) => write!(f, "{key} = {}: {message}", one_line(value)),
            (Some(key), None) => write!(f, "{key}: {message}"),
            (None, _) => f.write_str(&message),
        }
    }
}

impl std::error::Error for SceneError {}

// ---------------------------------------------------------------------------------------
// Entry points
// ---------------------------------------------------------------------------------------

/// Reads and validates the scene file `file`.
pub fn load(file: &Path) -> Result<Scene, SceneError> {
    let bytes = std::fs::read(file)
        .map_err(|e| SceneError::plain(file, None, format!("cannot read the file: {e}")))?;
    match String::from_utf8(bytes) {
        Ok(text) => parse(&text, file),
        Err(e) => {
            let at = e.utf8_error().valid_up_to();
            let line = 1 + e.as_bytes()[..at].iter().filter(|&&b| b == b'\n').count();
            Err(SceneError::plain(
                file,
                Some(line),
                format!("not valid UTF-8 (at byte {at}); scene files are UTF-8 TOML"),
            ))
        }
    }
}

/// Parses and validates scene text; `file` names it in messages and gives the default
/// title (its stem).
pub fn parse(text: &str, file: &Path) -> Result<Scene, SceneError> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let tree = DeTable::parse(text).map_err(|e| {
        let (line, snippet) = match e.span() {
            Some(span) => (
                Some(line_of(text, span.start)),
                text.get(span).filter(|s| !s.trim().is_empty()),
            ),
            None => (None, None),
        };
        let mut message = format!("invalid TOML: {}", e.message());
        if let Some(snippet) = snippet {
            message.push_str(&format!(" (at `{}`)", shorten(snippet)));
        }
        SceneError::plain(file, line, message)
    })?;
    let ctx = Ctx {
        file,
        text,
        tree: tree.get_ref(),
    };
    let raw = RawScene::deserialize(toml::de::Deserializer::from(tree.clone()))
        .map_err(|e| ctx.serde_error(&e))?;
    ctx.scene(raw)
}

// ---------------------------------------------------------------------------------------
// Raw (deserialised, unvalidated) structs
// ---------------------------------------------------------------------------------------

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawScene {
    title: Option<String>,
    beam: Option<RawBeam>,
    model: Option<RawModel>,
    hub: Option<RawHub>,
    payload: Option<RawPayload>,
    gravity: Option<RawGravity>,
    load: Option<RawLoad>,
    initial: Option<RawInitial>,
    simulation: Option<RawSimulation>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawBeam {
    length: Option<f64>,
    rho_a: Option<f64>,
    rho_i: Option<Vec<f64>>,
    ei: Option<Vec<f64>>,
    gj: Option<f64>,
    kga: Option<Vec<f64>>,
    damping: Option<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawModel {
    order: Option<RawOrder>,
    basis: Option<String>,
    modes: Option<i64>,
    effects: Option<Vec<String>>,
    tolerance: Option<f64>,
    max_curvature: Option<f64>,
}

/// An integer order, or the string `"auto"`.
#[derive(Deserialize)]
#[serde(untagged, expecting = "must be an integer in 1..=64 or \"auto\"")]
enum RawOrder {
    Integer(i64),
    Text(String),
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawHub {
    radius: Option<f64>,
    motion: Option<RawMotion>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawMotion {
    kind: Option<String>,
    rate: Option<f64>,
    ramp: Option<f64>,
    inertia: Option<f64>,
    profile: Option<RawTorqueProfile>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawTorqueProfile {
    kind: Option<String>,
    amplitude: Option<f64>,
    duration: Option<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawPayload {
    mass: Option<f64>,
    inertia: Option<Vec<f64>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawGravity {
    g: Option<Vec<f64>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawLoad {
    force: Option<Vec<f64>>,
    moment: Option<Vec<f64>>,
    follower: Option<bool>,
    profile: Option<RawLoadProfile>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawLoadProfile {
    kind: Option<String>,
    duration: Option<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawInitial {
    q: Option<Vec<f64>>,
    tip_rotation: Option<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSimulation {
    duration: Option<f64>,
    step: Option<f64>,
    rho_inf: Option<f64>,
    newton_tolerance: Option<f64>,
    newton_iterations: Option<i64>,
}

// ---------------------------------------------------------------------------------------
// Validation
// ---------------------------------------------------------------------------------------

const DEFAULT_ORDER: usize = 2;
const DEFAULT_MODES: usize = 4;
const DEFAULT_RHO_INF: f64 = 0.9;
const DEFAULT_NEWTON_TOLERANCE: f64 = 1e-10;
const DEFAULT_NEWTON_ITERATIONS: usize = 20;
const MAX_NEWTON_ITERATIONS: i64 = 1000;
const MAX_ORDER: i64 = 64;
const MAX_MODES: i64 = 64;

const MOTION_KINDS: &str = "fixed, constant_rate, spin_up, torque";
const TORQUE_KINDS: &str = "bang_bang, constant, pulse";
const LOAD_KINDS: &str = "step, ramp, pulse";

/// The source text and its spanned tree, for locating keys in messages.
struct Ctx<'a, 'i> {
    file: &'a Path,
    text: &'a str,
    tree: &'a DeTable<'i>,
}

impl Ctx<'_, '_> {
    // ----- errors --------------------------------------------------------------------

    /// An error about `key`, showing its value as written (or `fallback` when the key is
    /// not in the file).
    fn bad(&self, key: &str, fallback: Option<String>, message: impl Into<String>) -> SceneError {
        let found = locate(self.tree, key);
        let line = found.line_span.map(|s| line_of(self.text, s.start));
        let value = match found.value_span {
            Some(span) => self.text.get(span).map(shorten),
            None => fallback,
        };
        SceneError {
            file: self.file.to_path_buf(),
            line,
            key: Some(key.to_string()),
            value,
            message: message.into(),
            unknown_key: false,
        }
    }

    fn bad_number(&self, key: &str, value: f64, message: impl Into<String>) -> SceneError {
        self.bad(key, Some(format!("{value}")), message)
    }

    /// A required key or table that is absent: the line is that of its enclosing table.
    fn missing(&self, key: &str, message: impl Into<String>) -> SceneError {
        let mut error = self.bad(key, None, message);
        error.value = None;
        error
    }

    /// Maps a serde/toml deserialisation error (which has a span and a message) to the
    /// one-line form, finding the dotted key from the span.
    fn serde_error(&self, error: &toml::de::Error) -> SceneError {
        let message = error.message();
        let Some(span) = error.span() else {
            return SceneError::plain(self.file, None, one_line(message));
        };
        let line = Some(line_of(self.text, span.start));
        let key = path_of_span(self.tree, &span).map(|p| render_path(&p));
        let Some(key) = key else {
            return SceneError::plain(self.file, line, one_line(message));
        };
        if let Some(rest) = message.strip_prefix("unknown field `") {
            let allowed = match rest.split_once(", expected ") {
                Some((_, names)) => {
                    let names: Vec<&str> = names.split('`').skip(1).step_by(2).collect();
                    format!("allowed: {}", names.join(", "))
                }
                None => "no keys are allowed here".to_string(),
            };
            return SceneError {
                file: self.file.to_path_buf(),
                line,
                key: Some(key),
                value: None,
                message: allowed,
                unknown_key: true,
            };
        }
        let value = self.text.get(span).map(shorten);
        let message = if message.starts_with("invalid type: ")
            || message.starts_with("invalid value: ")
            || message.starts_with("invalid length ")
        {
            match message.rsplit_once(", expected ") {
                Some((_, expected)) => must_be(expected),
                None => message.to_string(),
            }
        } else {
            message.to_string()
        };
        SceneError {
            file: self.file.to_path_buf(),
            line,
            key: Some(key),
            value,
            message,
            unknown_key: false,
        }
    }

    // ----- value checks --------------------------------------------------------------

    fn need<T>(&self, value: Option<T>, key: &str, what: &str) -> Result<T, SceneError> {
        value.ok_or_else(|| self.missing(key, format!("missing (required: {what})")))
    }

    fn positive(&self, key: &str, v: f64) -> Result<f64, SceneError> {
        if v.is_finite() && v > 0.0 {
            Ok(v)
        } else {
            Err(self.bad_number(key, v, "must be a finite number > 0"))
        }
    }

    fn non_negative(&self, key: &str, v: f64) -> Result<f64, SceneError> {
        if v.is_finite() && v >= 0.0 {
            Ok(v)
        } else {
            Err(self.bad_number(key, v, "must be a finite number >= 0"))
        }
    }

    fn finite(&self, key: &str, v: f64) -> Result<f64, SceneError> {
        if v.is_finite() {
            Ok(v)
        } else {
            Err(self.bad_number(key, v, "must be a finite number"))
        }
    }

    fn array<const N: usize>(
        &self,
        key: &str,
        values: &[f64],
        check: impl Fn(&Self, &str, f64) -> Result<f64, SceneError>,
        what: &str,
    ) -> Result<[f64; N], SceneError> {
        if values.len() != N {
            return Err(self.bad(
                key,
                Some(format_numbers(values)),
                format!("must be an array of {N} numbers ({what})"),
            ));
        }
        let mut out = [0.0; N];
        for (i, (slot, &v)) in out.iter_mut().zip(values).enumerate() {
            *slot = check(self, &format!("{key}[{i}]"), v)?;
        }
        Ok(out)
    }

    fn integer_in(&self, key: &str, v: i64, max: i64) -> Result<usize, SceneError> {
        match usize::try_from(v) {
            Ok(n) if (1..=max).contains(&v) => Ok(n),
            _ => Err(self.bad(
                key,
                Some(v.to_string()),
                format!("must be an integer in 1..={max}"),
            )),
        }
    }

    /// Rejects keys of a tagged table that its `kind` does not use.
    fn only(
        &self,
        prefix: &str,
        kind: &str,
        present: &[(&str, bool)],
        allowed: &[&str],
    ) -> Result<(), SceneError> {
        for &(name, given) in present {
            if given && !allowed.contains(&name) {
                let keys = if allowed.is_empty() {
                    "it takes no other keys".to_string()
                } else {
                    format!("its keys: {}", allowed.join(", "))
                };
                return Err(self.bad(
                    &format!("{prefix}.{name}"),
                    None,
                    format!("is not used by kind \"{kind}\" ({keys})"),
                ));
            }
        }
        Ok(())
    }

    // ----- tables --------------------------------------------------------------------

    fn scene(&self, raw: RawScene) -> Result<Scene, SceneError> {
        let title = match raw.title {
            Some(title) => title,
            None => self
                .file
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| "untitled".to_string()),
        };
        let (model, accuracy) = self.model(self.need(
            raw.model,
            "model",
            "a table [model] with at least `effects`",
        )?)?;
        let beam = self.beam(
            self.need(
                raw.beam,
                "beam",
                "a table [beam] with at least `length` and `rho_a`",
            )?,
            &model,
        )?;
        let hub = match raw.hub {
            Some(hub) => self.hub(hub)?,
            None => Hub {
                radius: 0.0,
                motion: HubMotion::Fixed,
            },
        };
        let mut warnings = Vec::new();
        // Tables are validated even when their effect is off (and they are then ignored).
        let payload = raw.payload.map(|p| self.payload(p)).transpose()?;
        let payload = self.effect_table(
            payload,
            &model,
            Effect::Payload,
            "mass and inertia",
            &mut warnings,
        )?;
        let gravity = raw.gravity.map(|g| self.gravity(g)).transpose()?;
        let gravity = self.effect_table(gravity, &model, Effect::Gravity, "g", &mut warnings)?;
        let load = raw.load.map(|l| self.load(l)).transpose()?;
        let initial = raw.initial.map(|i| self.initial(i)).transpose()?;
        let simulation = self.simulation(self.need(
            raw.simulation,
            "simulation",
            "a table [simulation] with `duration` and `step`",
        )?)?;
        Ok(Scene {
            file: self.file.to_path_buf(),
            title,
            accuracy,
            beam,
            model,
            hub,
            payload,
            gravity,
            load,
            initial,
            simulation,
            warnings,
        })
    }

    /// A table that belongs to one effect: required with the effect; without it, ignored
    /// with a warning (the format's template lists every table, so it must parse as is).
    fn effect_table<T>(
        &self,
        table: Option<T>,
        model: &ModelSpec,
        effect: Effect,
        keys: &str,
        warnings: &mut Vec<String>,
    ) -> Result<Option<T>, SceneError> {
        let name = effect.name();
        match (table, model.has(effect)) {
            (Some(t), true) => Ok(Some(t)),
            (None, false) => Ok(None),
            (None, true) => Err(self.missing(
                name,
                format!("missing table [{name}] (required by effect \"{name}\": {keys})"),
            )),
            (Some(_), false) => {
                warnings.push(format!(
                    "{}: [{name}] is ignored: model.effects lacks \"{name}\" (add it to simulate this effect)",
                    self.file.display()
                ));
                Ok(None)
            }
        }
    }

    fn model(&self, raw: RawModel) -> Result<(ModelSpec, Accuracy), SceneError> {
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
            },
            Accuracy {
                tolerance,
                max_curvature,
                auto_order,
            },
        ))
    }

    fn beam(&self, raw: RawBeam, model: &ModelSpec) -> Result<Beam, SceneError> {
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

    fn hub(&self, raw: RawHub) -> Result<Hub, SceneError> {
        let radius = match raw.radius {
            Some(r) => self.non_negative("hub.radius", r)?,
            None => 0.0,
        };
        let motion = match raw.motion {
            Some(motion) => self.motion(motion)?,
            None => HubMotion::Fixed,
        };
        Ok(Hub { radius, motion })
    }

    fn motion(&self, raw: RawMotion) -> Result<HubMotion, SceneError> {
        const P: &str = "hub.motion";
        let kind = self.need(
            raw.kind,
            "hub.motion.kind",
            &format!("one of {MOTION_KINDS}"),
        )?;
        let present = [
            ("rate", raw.rate.is_some()),
            ("ramp", raw.ramp.is_some()),
            ("inertia", raw.inertia.is_some()),
            ("profile", raw.profile.is_some()),
        ];
        let rate = |what: &str| -> Result<f64, SceneError> {
            let rate = self.need(raw.rate, "hub.motion.rate", what)?;
            self.finite("hub.motion.rate", rate)
        };
        match kind.as_str() {
            "fixed" => {
                self.only(P, &kind, &present, &[])?;
                Ok(HubMotion::Fixed)
            }
            "constant_rate" => {
                self.only(P, &kind, &present, &["rate"])?;
                Ok(HubMotion::ConstantRate {
                    rate: rate("hub rate in rad/s, by kind \"constant_rate\"")?,
                })
            }
            "spin_up" => {
                self.only(P, &kind, &present, &["rate", "ramp"])?;
                let rate = rate("final hub rate in rad/s, by kind \"spin_up\"")?;
                let ramp = self.need(
                    raw.ramp,
                    "hub.motion.ramp",
                    "spin-up time in s, > 0, by kind \"spin_up\"",
                )?;
                let ramp = self.positive("hub.motion.ramp", ramp)?;
                Ok(HubMotion::SpinUp { rate, ramp })
            }
            "torque" => {
                self.only(P, &kind, &present, &["inertia", "profile"])?;
                let inertia = self.need(
                    raw.inertia,
                    "hub.motion.inertia",
                    "hub inertia about e3 in kg m², > 0, by kind \"torque\"",
                )?;
                let inertia = self.positive("hub.motion.inertia", inertia)?;
                let profile = self.need(
                    raw.profile,
                    "hub.motion.profile",
                    &format!("a torque profile {{ kind = ... }}, kinds: {TORQUE_KINDS}"),
                )?;
                Ok(HubMotion::Torque {
                    inertia,
                    profile: self.torque_profile(profile)?,
                })
            }
            _ => Err(self.bad(
                "hub.motion.kind",
                Some(format!("{kind:?}")),
                format!("unknown motion kind (allowed: {MOTION_KINDS})"),
            )),
        }
    }

    fn torque_profile(&self, raw: RawTorqueProfile) -> Result<TorqueProfile, SceneError> {
        const P: &str = "hub.motion.profile";
        let kind = self.need(
            raw.kind,
            "hub.motion.profile.kind",
            &format!("one of {TORQUE_KINDS}"),
        )?;
        let present = [
            ("amplitude", raw.amplitude.is_some()),
            ("duration", raw.duration.is_some()),
        ];
        let amplitude = || -> Result<f64, SceneError> {
            let a = self.need(
                raw.amplitude,
                "hub.motion.profile.amplitude",
                "torque in N m",
            )?;
            self.finite("hub.motion.profile.amplitude", a)
        };
        let duration = || -> Result<f64, SceneError> {
            let d = self.need(
                raw.duration,
                "hub.motion.profile.duration",
                "duration in s, > 0",
            )?;
            self.positive("hub.motion.profile.duration", d)
        };
        match kind.as_str() {
            "bang_bang" => {
                self.only(P, &kind, &present, &["amplitude", "duration"])?;
                Ok(TorqueProfile::BangBang {
                    amplitude: amplitude()?,
                    duration: duration()?,
                })
            }
            "constant" => {
                self.only(P, &kind, &present, &["amplitude"])?;
                Ok(TorqueProfile::Constant {
                    amplitude: amplitude()?,
                })
            }
            "pulse" => {
                self.only(P, &kind, &present, &["amplitude", "duration"])?;
                Ok(TorqueProfile::Pulse {
                    amplitude: amplitude()?,
                    duration: duration()?,
                })
            }
            _ => Err(self.bad(
                "hub.motion.profile.kind",
                Some(format!("{kind:?}")),
                format!("unknown torque profile kind (allowed: {TORQUE_KINDS})"),
            )),
        }
    }

    fn payload(&self, raw: RawPayload) -> Result<Payload, SceneError> {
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

    fn gravity(&self, raw: RawGravity) -> Result<Gravity, SceneError> {
        let g = self.need(
            raw.g,
            "gravity.g",
            "inertial components in m/s², e.g. [0.0, 0.0, -9.81]",
        )?;
        let g = self.array("gravity.g", &g, Ctx::finite, "inertial components in m/s²")?;
        Ok(Gravity { g })
    }

    fn load(&self, raw: RawLoad) -> Result<Load, SceneError> {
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

    fn initial(&self, raw: RawInitial) -> Result<Initial, SceneError> {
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

    fn simulation(&self, raw: RawSimulation) -> Result<Simulation, SceneError> {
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

// ---------------------------------------------------------------------------------------
// Locating keys in the spanned tree
// ---------------------------------------------------------------------------------------

/// One step of a key path.
#[derive(Clone, Debug)]
enum Segment {
    Key(String),
    Index(usize),
}

/// `beam.ei[1]` as text; keys that are not bare TOML keys are quoted.
fn render_path(path: &[Segment]) -> String {
    let mut out = String::new();
    for segment in path {
        match segment {
            Segment::Key(key) => {
                if !out.is_empty() {
                    out.push('.');
                }
                let bare = !key.is_empty()
                    && key
                        .chars()
                        .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-');
                if bare {
                    out.push_str(key);
                } else {
                    out.push_str(&format!("{key:?}"));
                }
            }
            Segment::Index(i) => out.push_str(&format!("[{i}]")),
        }
    }
    out
}

/// Parses a dotted key of our own (bare keys and `[i]` indices only).
fn parse_path(path: &str) -> Vec<Segment> {
    let mut out = Vec::new();
    for part in path.split('.') {
        let mut pieces = part.split('[');
        if let Some(key) = pieces.next() {
            out.push(Segment::Key(key.to_string()));
        }
        for index in pieces {
            if let Ok(i) = index.trim_end_matches(']').parse() {
                out.push(Segment::Index(i));
            }
        }
    }
    out
}

fn contains(outer: &Range<usize>, inner: &Range<usize>) -> bool {
    outer.start <= inner.start && inner.end <= outer.end
}

/// The path of the deepest key or value whose span holds `span`.
fn path_of_span(table: &DeTable<'_>, span: &Range<usize>) -> Option<Vec<Segment>> {
    let mut path = Vec::new();
    table_path(table, span, &mut path)
}

fn table_path(
    table: &DeTable<'_>,
    span: &Range<usize>,
    path: &mut Vec<Segment>,
) -> Option<Vec<Segment>> {
    for (key, value) in table.iter() {
        path.push(Segment::Key(key.get_ref().to_string()));
        if contains(&key.span(), span) {
            return Some(path.clone());
        }
        if let Some(found) = value_path(value, span, path) {
            return Some(found);
        }
        path.pop();
    }
    None
}

fn value_path(
    value: &toml::Spanned<DeValue<'_>>,
    span: &Range<usize>,
    path: &mut Vec<Segment>,
) -> Option<Vec<Segment>> {
    match value.get_ref() {
        DeValue::Table(table) => {
            if let Some(found) = table_path(table, span, path) {
                return Some(found);
            }
        }
        DeValue::Array(array) => {
            for (i, item) in array.iter().enumerate() {
                path.push(Segment::Index(i));
                if let Some(found) = value_path(item, span, path) {
                    return Some(found);
                }
                path.pop();
            }
        }
        _ => {}
    }
    contains(&value.span(), span).then(|| path.clone())
}

/// Where a dotted key sits in the source.
struct Located {
    /// The span giving the line: the key itself if found, else the deepest enclosing
    /// key that exists.
    line_span: Option<Range<usize>>,
    /// The value's span when the whole path exists and the value is not a table.
    value_span: Option<Range<usize>>,
}

fn locate(tree: &DeTable<'_>, path: &str) -> Located {
    let mut located = Located {
        line_span: None,
        value_span: None,
    };
    let mut current: Option<&toml::Spanned<DeValue<'_>>> = None;
    for segment in parse_path(path) {
        let next = match (segment, current.map(|v| v.get_ref())) {
            (Segment::Key(key), None) => tree
                .iter()
                .find(|(k, _)| k.get_ref().as_ref() == key)
                .map(|(k, v)| (k.span(), v)),
            (Segment::Key(key), Some(DeValue::Table(table))) => table
                .iter()
                .find(|(k, _)| k.get_ref().as_ref() == key)
                .map(|(k, v)| (k.span(), v)),
            (Segment::Index(i), Some(DeValue::Array(array))) => {
                array.get(i).map(|item| (item.span(), item))
            }
            _ => None,
        };
        let Some((line_span, value)) = next else {
            return located;
        };
        located.line_span = Some(line_span);
        current = Some(value);
    }
    if let Some(value) = current
        && !value.get_ref().is_table()
    {
        located.value_span = Some(value.span());
    }
    located
}

// ---------------------------------------------------------------------------------------
// Text helpers
// ---------------------------------------------------------------------------------------

/// The 1-based line of byte offset `at`.
fn line_of(text: &str, at: usize) -> usize {
    let at = at.min(text.len());
    1 + text.as_bytes()[..at]
        .iter()
        .filter(|&&b| b == b'\n')
        .count()
}

/// Collapses whitespace (a value written over several lines) to one line.
fn one_line(text: &str) -> String {
    if text.contains(['\n', '\r']) {
        text.split_whitespace().collect::<Vec<_>>().join(" ")
    } else {
        text.to_string()
    }
}

/// A value as shown in a message: one line, at most 60 characters.
fn shorten(text: &str) -> String {
    const MAX: usize = 60;
    let text = one_line(text.trim());
    if text.chars().count() <= MAX {
        text
    } else {
        let mut short: String = text.chars().take(MAX - 1).collect();
        short.push('…');
        short
    }
}

fn format_numbers(values: &[f64]) -> String {
    let items: Vec<String> = values.iter().map(|v| format!("{v}")).collect();
    format!("[{}]", items.join(", "))
}

/// serde's `expected …` phrase as a requirement.
fn must_be(expected: &str) -> String {
    match expected {
        "f64" | "f32" => "must be a number".to_string(),
        "i64" | "i32" | "u64" | "u32" | "usize" => "must be an integer".to_string(),
        "a string" => "must be a string".to_string(),
        "a boolean" => "must be true or false".to_string(),
        "a sequence" => "must be an array".to_string(),
        e if e.starts_with("struct ") => "must be a table".to_string(),
        e => format!("must be {e}"),
    }
}
