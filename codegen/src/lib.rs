//! # ritz-codegen
//!
//! Exact algebra, trial-function bases, the series expansion of the beam kinematics,
//! and the emission of specialised Rust, for `build.rs` use and for the committed
//! catalogue.

pub mod basis;
pub mod builder;
pub mod choice;
pub mod emit;
pub mod magnus;
pub mod power;
pub mod program;
pub mod projection;
pub mod qpoly;
pub mod rational;
pub mod ring;
pub mod series;
pub mod strategy;
pub mod xipoly;

pub use builder::{Candidate, CodegenError, GeneratedModel, GeneratedVariant, Model, Strategy};
pub use ritz::{BaseClass, Basis, Field, FieldSpec, Path};
pub mod catalogue;
