//! The models compiled from scene files, as a build script lists them.
//!
//! `ritz-scenes`' build script generates one model per distinct `ModelSpec::key()` of
//! the scenes under `scenes/`, and a table of [`CompiledScene`]s; the program looks a
//! scene's model up in it by key ([`CompiledScene::find`]), whatever the scene's file
//! name or path.

use super::{Coordinate, Kinematics, ModelInfo};

/// A model compiled from one or more scene files.
pub struct CompiledScene {
    /// The model key, `ModelSpec::key()` (`"o2_legendre_m4_bending_z"`).
    pub key: &'static str,
    /// The generated model (its name is the key, or the key prefixed with `scene_`).
    pub model: &'static ModelInfo,
    /// The scene file names (`"spin_up.toml"`) that use this model, sorted.
    pub scenes: &'static [&'static str],
}

/// The kinematics of a compiled scene model: its variant at its single order, its
/// coordinates (field-major) and the variant's path name (`"recursive"`, `"expanded"`).
pub type CompiledKinematics = (
    &'static (dyn Kinematics + Sync),
    &'static [Coordinate],
    &'static str,
);

impl CompiledScene {
    /// The model of `table` with `key`: its variant at its single order (the builder's
    /// preferred strategy). `None` if no scene called for this model when `table` was
    /// built.
    pub fn find(table: &'static [CompiledScene], key: &str) -> Option<CompiledKinematics> {
        table.iter().find(|c| c.key == key)?.kinematics()
    }

    /// This model's variant at its single order (the builder's preferred strategy).
    pub fn kinematics(&self) -> Option<CompiledKinematics> {
        let model = self.model;
        let variant = model
            .preferred
            .first()
            .and_then(|&(order, _)| model.preferred_variant(order))
            .or_else(|| model.variants.first())?;
        Some((variant.kinematics, model.coordinates, variant.path.name()))
    }
}
