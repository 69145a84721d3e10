//! The models compiled from the scenes under `scenes/` (workspace root).
//!
//! The build script reads every `scenes/*.toml` with `ritz::scene::load` (a scene that
//! does not parse fails the build with its one-line message) and generates one model per
//! distinct `ModelSpec::key()`, with exactly the fields, basis, modes and order the
//! scene calls for, at that single order. Each model is a module named by its key
//! (`o2_legendre_m4_bending_z::MODEL`, …); [`COMPILED`] lists them. A scene is matched
//! to its model by key only, whatever its file name or path: [`compiled`].

/// A model compiled from one or more scene files.
pub struct CompiledScene {
    /// The model key, `ModelSpec::key()` (`"o2_legendre_m4_bending_z"`).
    pub key: &'static str,
    /// The generated model (its name is the key, or the key prefixed with `scene_`).
    pub model: &'static ritz::ModelInfo,
    /// The scene file names (`"spin_up.toml"`) that use this model, sorted.
    pub scenes: &'static [&'static str],
}

include!(concat!(env!("OUT_DIR"), "/scenes.rs"));

/// Every model compiled from `scenes/*.toml`, sorted by key.
pub fn all() -> &'static [CompiledScene] {
    &COMPILED
}

/// The compiled model with `key` (`ModelSpec::key()`): its variant at its single order
/// (the builder's preferred strategy), its coordinates (field-major) and the variant's
/// path name (`"recursive"` or `"expanded"`). `None` if no scene under `scenes/` called
/// for this model when the crate was built.
pub fn compiled(
    key: &str,
) -> Option<(
    &'static (dyn ritz::Kinematics + Sync),
    &'static [ritz::Coordinate],
    &'static str,
)> {
    let model = all().iter().find(|c| c.key == key)?.model;
    let variant = model
        .preferred
        .first()
        .and_then(|&(order, _)| model.preferred_variant(order))
        .or_else(|| model.variants.first())?;
    Some((variant.kinematics, model.coordinates, variant.path.name()))
}
