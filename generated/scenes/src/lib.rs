//! # ritz-scenes
//!
//! The models compiled from the scenes under `scenes/` (workspace root), generated into
//! `OUT_DIR` by this crate's build script; this file only pulls them in.
//!
//! The build script reads every `scenes/*.toml` with `ritz::scene::load` (a scene that
//! does not parse fails the build with its one-line message) and generates one model per
//! distinct `ModelSpec::key()`, with exactly the fields, basis, modes and order the
//! scene calls for, at that single order. Each model is a module named by its key
//! (`o2_legendre_m4_bending_z::MODEL`, …); [`COMPILED`] lists them, sorted by key, for
//! `ritz::CompiledScene::find`.

include!(concat!(env!("OUT_DIR"), "/scenes.rs"));

/// The path of the compiled build script that generated these models (as cargo ran
/// it), for tests that run it on other scenes.
pub const BUILD_SCRIPT: &str = env!("RITZ_SCENES_BUILD_SCRIPT");
