//! The plain values that configure the simulator: the physical description of a flexible
//! link ([`Link`]) and the settings of its time integration ([`Integration`]).
//!
//! Nothing here knows about scene files: `crate::scene` validates a file and converts it
//! into these (`Scene::link`, `Scene::integration`); a program or a test may as well
//! build them directly.

use crate::simulator::integrator::Newton;
use crate::simulator::motion::Prescribed;

/// A flexible link clamped to a hub that turns about the body axis `e3` (fixed in space,
/// the inertial `Z`): beam data, the effects that add runtime terms, the hub's drive, the
/// tip load and the initial shape. SI units throughout.
#[derive(Clone, Debug, PartialEq)]
pub struct Link {
    /// Names the model in messages (a scene's `ModelSpec::key`).
    pub name: String,
    /// Length `L`, m.
    pub length: f64,
    /// Mass per length `ρA`, kg/m.
    pub rho_a: f64,
    /// Stiffness of the strain fields.
    pub stiffness: Stiffness,
    /// Strain-rate (Kelvin–Voigt) damping coefficient, s: the damping stress is this
    /// times the stiffness times the strain rate (0: no damping).
    pub damping: f64,
    /// Rotary inertia per length about `e1, e2, e3` (`ρI1, ρI2, ρI3`), kg m; `None`:
    /// the cross-sections carry no rotary inertia.
    pub rotary_inertia: Option<[f64; 3]>,
    /// Rigid tip mass, attached to the tip section.
    pub payload: Option<TipMass>,
    /// Gravitational acceleration in inertial components, m/s².
    pub gravity: Option<[f64; 3]>,
    /// Load at the tip.
    pub load: Option<TipLoad>,
    /// Offset of the beam root from the hub axis along `e1`, m.
    pub hub_radius: f64,
    /// How the hub turns.
    pub hub: HubDrive,
    /// The initial shape (velocities start at zero).
    pub initial: InitialShape,
}

/// Stiffness of the strain fields; a field the model lacks does not use its value.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Stiffness {
    /// Torsion `GJ` (field `K1`), N m².
    pub gj: f64,
    /// Bending `[EI2, EI3]` about `e2` (field `K2`) and `e3` (field `K3`), N m².
    pub ei: [f64; 2],
    /// Shear `[κGA2, κGA3]` for `φ12` and `φ13`, N.
    pub kga: [f64; 2],
}

/// A rigid tip mass.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TipMass {
    /// Mass, kg.
    pub mass: f64,
    /// Principal moments of inertia about the tip section's axes `e1, e2, e3`, through the
    /// tip, kg m².
    pub inertia: [f64; 3],
}

/// A load at the tip: `profile.factor(t)` times `force` and `moment`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TipLoad {
    /// Force, N: body-frame components, or tip-section components if `follower`.
    pub force: [f64; 3],
    /// Moment, N m: body-frame components, or tip-section components if `follower`.
    pub moment: [f64; 3],
    /// `true`: the load turns with the tip section (a follower load); `false`: fixed in
    /// the body frame.
    pub follower: bool,
    /// Time history of the load.
    pub profile: LoadProfile,
}

/// The time history of a tip load, as a factor of its force and moment; zero before
/// `t = 0`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum LoadProfile {
    /// On from `t = 0`.
    Step,
    /// Linear from 0 at `t = 0` to full at `duration`, then held.
    Ramp {
        /// Ramp time, s (> 0).
        duration: f64,
    },
    /// On for `0 ≤ t < duration`, then off.
    Pulse {
        /// Pulse length, s (> 0).
        duration: f64,
    },
}

impl LoadProfile {
    /// The load factor at time `t` (0 before `t = 0`).
    pub fn factor(&self, t: f64) -> f64 {
        if t.is_nan() || t < 0.0 {
            return 0.0;
        }
        match *self {
            LoadProfile::Step => 1.0,
            LoadProfile::Ramp { duration } => (t / duration).min(1.0),
            LoadProfile::Pulse { duration } => {
                if t < duration {
                    1.0
                } else {
                    0.0
                }
            }
        }
    }
}

/// The torque on a torque-driven hub; zero before `t = 0`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum TorqueProfile {
    /// `+amplitude` for `t < duration/2`, `−amplitude` until `duration`, then 0 (rest to
    /// rest).
    BangBang {
        /// Torque, N m (any sign).
        amplitude: f64,
        /// Total duration, s (> 0).
        duration: f64,
    },
    /// `amplitude` for all `t ≥ 0`.
    Constant {
        /// Torque, N m (any sign).
        amplitude: f64,
    },
    /// `amplitude` for `0 ≤ t < duration`, then 0.
    Pulse {
        /// Torque, N m (any sign).
        amplitude: f64,
        /// Duration, s (> 0).
        duration: f64,
    },
}

impl TorqueProfile {
    /// The torque at time `t`, N m.
    pub fn torque(&self, t: f64) -> f64 {
        if t.is_nan() || t < 0.0 {
            return 0.0;
        }
        match *self {
            TorqueProfile::BangBang {
                amplitude,
                duration,
            } => {
                if t < 0.5 * duration {
                    amplitude
                } else if t < duration {
                    -amplitude
                } else {
                    0.0
                }
            }
            TorqueProfile::Constant { amplitude } => amplitude,
            TorqueProfile::Pulse {
                amplitude,
                duration,
            } => {
                if t < duration {
                    amplitude
                } else {
                    0.0
                }
            }
        }
    }
}

/// How the hub turns about `e3`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum HubDrive {
    /// A prescribed rotation `θ(t)`.
    Prescribed(Prescribed),
    /// The hub angle is a coordinate (the last), driven by a torque about `e3`.
    Torque {
        /// Hub moment of inertia about `e3`, kg m².
        inertia: f64,
        /// The applied torque.
        profile: TorqueProfile,
    },
}

/// The link's initial shape; it starts at rest, hub angle 0.
#[derive(Clone, Debug, PartialEq)]
pub enum InitialShape {
    /// Undeformed.
    Rest,
    /// These elastic coordinates (field-major; one per elastic coordinate of the model).
    Coordinates(Vec<f64>),
    /// The lowest mode of the linearised, non-rotating link, scaled to this tip rotation
    /// angle, rad (0: undeformed).
    TipRotation(f64),
}

/// The settings of a run's fixed-step time integration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Integration {
    /// Time step, s (> 0).
    pub step: f64,
    /// Spectral radius of generalized-α at infinite frequency, in `[0, 1]`.
    pub rho_inf: f64,
    /// Newton's convergence test and iteration limit per step.
    pub newton: Newton,
}
