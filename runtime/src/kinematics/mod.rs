//! The kinematics contract: what generated code implements and everything it calls.
//!
//! - `model`: the vocabulary shared by generated models, the references and the
//!   simulator: [`Field`], [`Basis`], [`FieldSpec`], [`Coordinate`], [`Pose`], [`Path`],
//!   the [`Kinematics`] trait, [`Variant`], [`ModelInfo`], [`Operations`] (all
//!   re-exported at the crate root, where generated code names them: `::ritz::Pose`).
//! - [`chebyshev`]: shifted-Chebyshev polynomials, the form of the trial functions.
//! - [`se3`]: the scalar functions of the closed-form SE(3) exponential that generated
//!   Magnus code calls (`::ritz::se3::exp_a`).
//! - [`support`]: slice-to-array helpers generated code calls (`::ritz::support::fixed`).
//! - `projected`: the projected equations of motion a model with dynamics emits
//!   ([`ProjectedEquations`], [`ProjectedLayout`], [`ProjectedVariables`]).
//! - `compiled`: [`CompiledScene`], the table entry a scene-model build script emits
//!   (`ritz_scenes::COMPILED`), and the lookup by model key.
//!
//! Generated code reaches these through the crate root only; their place here may
//! change without regenerating the catalogue.

pub mod chebyshev;
mod compiled;
mod model;
mod projected;
pub mod se3;
pub mod support;

pub use compiled::{CompiledKinematics, CompiledScene};
pub use model::{
    Basis, Coordinate, Field, FieldSpec, FusedStations, Kinematics, ModelInfo, Operations, Path,
    Pose, Variant,
};
pub use projected::{
    BaseClass, Group, GroupKind, PROJECTED_FUNCTIONS, ProjectedEquations, ProjectedLayout,
    ProjectedVariables, TabulatedFunction, TabulatedOutput, TabulatedPose, TabulatedProjection,
    TabulatedTip, WithProjection,
};
