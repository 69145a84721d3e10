//! Generates the scene models with the `ritz_codegen::Model` builder (prost-build
//! style); written only to `OUT_DIR`.
//!
//! One model per distinct `ModelSpec::key()` of the scenes under `scenes/` (workspace
//! root; each flexible link of a chain scene counts as a scene's model), specialised to exactly the fields, basis, modes and order a scene calls for,
//! and `OUT_DIR/scenes.rs`: a module per model and the `COMPILED` table (pulled in by
//! `src/lib.rs`). A scene that does not parse fails the build with its one-line message
//! (the same line `ritz run` prints for it; checked before anything is generated, so a
//! bad scene fails the build at once).

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use ritz::BaseClass;
use ritz::scene::{self, Effect, HubMotion, ModelSpec, SceneFile};

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    // The script's own path, for the test that runs it on a bad scene (`BUILD_SCRIPT`).
    if let Ok(script) = std::env::current_exe() {
        println!(
            "cargo:rustc-env=RITZ_SCENES_BUILD_SCRIPT={}",
            script.display()
        );
    }
    let out_dir = PathBuf::from(std::env::var_os("OUT_DIR").expect("cargo sets OUT_DIR"));
    let manifest_dir =
        PathBuf::from(std::env::var_os("CARGO_MANIFEST_DIR").expect("cargo sets it"));
    let root = manifest_dir.join("../..");
    let root = root.canonicalize().unwrap_or(root);
    // Scene messages name files relative to the workspace root (`scenes/x.toml:3: …`),
    // as `ritz run scenes/x.toml` would from there.
    let relative = std::env::set_current_dir(&root).is_ok();
    let dir = if relative {
        PathBuf::from("scenes")
    } else {
        root.join("scenes")
    };
    println!("cargo:rerun-if-changed={}", root.join("scenes").display());
    let files = scene_files(&dir);
    for file in &files {
        println!("cargo:rerun-if-changed={}", root.join(file).display());
    }

    // Distinct models by key, each with the scene file names that use it.
    let mut models: BTreeMap<String, (ModelSpec, Vec<String>)> = BTreeMap::new();
    for file in &files {
        let name = file
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let mut uses = |model: &ModelSpec| {
            models
                .entry(model.key())
                .or_insert_with(|| (model.clone(), Vec::new()))
                .1
                .push(name.clone());
        };
        match scene::load_any(file).unwrap_or_else(|e| fail(&e.to_string())) {
            SceneFile::Link(scene) => {
                for warning in &scene.warnings {
                    println!("cargo:warning={warning}");
                }
                // The coordinate count is known here unless a torque-driven hub adds its
                // angle.
                if !matches!(scene.hub.motion, HubMotion::Torque { .. })
                    && let Err(e) = scene.validate_initial(scene.model.n_coordinates())
                {
                    fail(&e.to_string());
                }
                uses(&scene.model);
            }
            // Each flexible link of a chain gets its own model (its initial coordinates
            // are checked against it by the scene's validation).
            SceneFile::Chain(chain) => {
                for warning in &chain.warnings {
                    println!("cargo:warning={warning}");
                }
                for (model, _) in chain.links.iter().filter_map(|l| l.model.as_ref()) {
                    uses(model);
                }
            }
        }
    }
    // A model used by several links of one scene lists the scene once.
    for (_, scenes) in models.values_mut() {
        scenes.dedup();
    }

    let mut table = String::new();
    let mut modules = String::new();
    for (key, (spec, scenes)) in &models {
        let module = module_name(key);
        let result = ritz_codegen::Model::new(module.clone())
            .fields(spec.fields())
            .basis(spec.basis)
            .modes(spec.modes)
            .order(spec.order)
            .dynamics(true)
            .inertia(spec.has(Effect::RotaryInertia), spec.has(Effect::Payload))
            .base_motion(spec.base)
            // A link of the general class rides on a link that bends out of plane; the
            // chain takes its inertia from the Gauss-point pass (the projected root sums
            // hold the moment about e3 only), so its projected equations would go unused.
            .projection_limit(match spec.base {
                BaseClass::General => 0,
                BaseClass::Planar => ritz_codegen::builder::DEFAULT_PROJECTION_LIMIT,
            })
            .generated_by(format!(
                "by ritz-scenes' build script for the scenes with model key `{key}`"
            ))
            .write_to(&out_dir);
        if let Err(e) = result {
            fail(&format!(
                "model `{key}` (scenes {}): {e}",
                scenes.join(", ")
            ));
        }
        writeln!(
            modules,
            "include!(concat!(env!(\"OUT_DIR\"), \"/{module}.rs\"));"
        )
        .unwrap();
        let names: Vec<String> = scenes.iter().map(|s| format!("{s:?}")).collect();
        writeln!(
            table,
            "    ::ritz::CompiledScene {{ key: {key:?}, model: &{module}::MODEL, scenes: &[{}] }},",
            names.join(", ")
        )
        .unwrap();
    }
    let contents = format!(
        "// @generated by ritz-scenes' build script from scenes/*.toml: do not edit by hand.\n\n\
         {modules}\n\
         /// Every model compiled from `scenes/*.toml`, by key.\n\
         pub static COMPILED: [::ritz::CompiledScene; {}] = [\n{table}];\n",
        models.len()
    );
    if let Err(e) = ritz_codegen::builder::write_if_changed(&out_dir.join("scenes.rs"), &contents) {
        fail(&e.to_string());
    }
}

/// The `*.toml` files directly under `dir`, sorted by name (none if `dir` is absent).
fn scene_files(dir: &Path) -> Vec<PathBuf> {
    let entries = match std::fs::read_dir(dir) {
        Ok(entries) => entries,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Vec::new(),
        Err(e) => fail(&format!(
            "{}: cannot list the directory: {e}",
            dir.display()
        )),
    };
    let mut files: Vec<PathBuf> = entries
        .filter_map(|entry| {
            let entry = entry.unwrap_or_else(|e| {
                fail(&format!(
                    "{}: cannot list the directory: {e}",
                    dir.display()
                ))
            });
            let path = entry.path();
            let is_file = entry.file_type().is_ok_and(|t| !t.is_dir());
            (is_file && path.extension().is_some_and(|x| x == "toml")).then_some(path)
        })
        .collect();
    files.sort();
    files
}

/// The module (and `OUT_DIR` file) name of the model with `key`: the key itself, which
/// `ModelSpec::key` guarantees is a lower-case identifier starting with a letter;
/// prefixed with `scene_` should that ever not hold.
fn module_name(key: &str) -> String {
    let identifier = key.starts_with(|c: char| c.is_ascii_lowercase())
        && key
            .chars()
            .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_');
    if identifier && key != "scenes" {
        key.to_string()
    } else {
        let cleaned: String = key
            .chars()
            .map(|c| {
                if c.is_ascii_alphanumeric() {
                    c.to_ascii_lowercase()
                } else {
                    '_'
                }
            })
            .collect();
        format!("scene_{cleaned}")
    }
}

/// Prints `error: <message>` and fails the build (cargo shows a failed build script's
/// stderr).
fn fail(message: &str) -> ! {
    eprintln!("error: {message}");
    std::process::exit(1);
}
