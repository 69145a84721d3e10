//! The references generated code is measured against, and the truncation bound.
//!
//! - [`exact`]: the exact, untruncated kinematics (6th-order Magnus on SE(3), step
//!   doubling until converged), independent of the series.
//! - [`generic`]: the generic evaluator of the same truncated series, any order to 64,
//!   in plain loops; also the fallback kinematics of a scene model that is not compiled.
//! - [`truncation`]: the series bound `Σ_{j>m} θ^j/j!`, the order it implies, and the
//!   sampled a-priori estimate of a method without a bound.
//!
//! These depend on the contract ([`crate::kinematics`]) only.

pub mod exact;
pub mod generic;
pub mod truncation;
