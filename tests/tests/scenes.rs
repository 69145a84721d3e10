//! The scenes shipped under `scenes/` and the models `ritz-scenes`' build script compiles
//! from them: every scene parses and has its model, specialised to exactly the fields,
//! basis, modes and order it calls for; a planar scene compiles a smaller model than a
//! spatial one; a scene's model key does not depend on its file name.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use ritz::Field;
use ritz::reference::generic::GenericEvaluator;
use ritz::scene::{self, ModelSpec, Scene};
use ritz_tests::{EPSILON, pose_difference, random_direction, rng};

/// `scenes/` at the workspace root.
fn scenes_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenes")
}

/// Every `scenes/*.toml`, sorted (as the build script lists them).
fn scene_files() -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(scenes_dir())
        .expect("scenes/ exists")
        .map(|entry| entry.expect("readable").path())
        .filter(|path| path.is_file() && path.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    files
}

fn load(name: &str) -> Scene {
    let path = scenes_dir().join(name);
    scene::load(&path).unwrap_or_else(|e| panic!("{e}"))
}

/// A scene file's models: a one-link scene's, or each flexible link's of a chain (its
/// distinct keys, in link order), with the scene's warnings.
fn scene_models(path: &Path) -> (Vec<ModelSpec>, Vec<String>) {
    match scene::load_any(path).unwrap_or_else(|e| panic!("{e}")) {
        scene::SceneFile::Link(scene) => (vec![scene.model], scene.warnings),
        scene::SceneFile::Chain(chain) => {
            let mut models: Vec<ModelSpec> = Vec::new();
            for (model, _) in chain.links.iter().filter_map(|l| l.model.as_ref()) {
                if !models.iter().any(|m| m.key() == model.key()) {
                    models.push(model.clone());
                }
            }
            (models, chain.warnings)
        }
    }
}

fn file_name(path: &Path) -> String {
    path.file_name().unwrap().to_string_lossy().into_owned()
}

#[test]
fn the_shipped_scenes_are_there() {
    let names: Vec<String> = scene_files().iter().map(|p| file_name(p)).collect();
    for name in [
        "arm_payload_gravity.toml",
        "free_vibration.toml",
        "shear_stiff.toml",
        "spin_up.toml",
        "spin_up_linear.toml",
    ] {
        assert!(names.iter().any(|n| n == name), "{name} missing: {names:?}");
    }
}

#[test]
fn every_scene_parses_and_has_its_compiled_model() {
    let files = scene_files();
    assert!(!files.is_empty());
    for (path, spec) in files.iter().flat_map(|path| {
        let (models, warnings) = scene_models(path);
        assert!(warnings.is_empty(), "{warnings:?}");
        models.into_iter().map(move |m| (path, m))
    }) {
        let spec = &spec;
        let key = spec.key();
        let name = file_name(path);
        let (kinematics, coordinates, path_name) =
            ritz::CompiledScene::find(&ritz_scenes::COMPILED, &key)
                .unwrap_or_else(|| panic!("{name}: no compiled model for key {key}"));

        // Exactly the fields, modes and order the scene calls for.
        assert_eq!(
            coordinates.len(),
            spec.fields().len() * spec.modes,
            "{name}"
        );
        assert_eq!(coordinates.len(), spec.n_coordinates(), "{name}");
        assert_eq!(kinematics.n_coordinates(), coordinates.len(), "{name}");
        assert_eq!(kinematics.order(), spec.order, "{name}");
        assert_eq!(kinematics.path().name(), path_name, "{name}");
        let entry = ritz_scenes::COMPILED
            .as_slice()
            .iter()
            .find(|c| c.key == key)
            .expect("listed");
        let model = entry.model;
        assert_eq!(
            model.fields.iter().map(|f| f.field).collect::<Vec<_>>(),
            spec.fields(),
            "{name}"
        );
        assert!(
            model
                .fields
                .iter()
                .all(|f| f.basis == spec.basis && f.modes == spec.modes),
            "{name}"
        );
        assert_eq!(model.all_orders(), vec![spec.order], "{name}");
        assert_eq!(model.variants.len(), 1, "{name}: one variant, at one order");
        assert!(entry.scenes.contains(&name.as_str()), "{name}");
        // Field-major coordinates, `modes` per field.
        let fields: Vec<Field> = coordinates.iter().map(|c| c.field).collect();
        let expected: Vec<Field> = spec
            .fields()
            .into_iter()
            .flat_map(|f| std::iter::repeat_n(f, spec.modes))
            .collect();
        assert_eq!(fields, expected, "{name}");
        // Generated with dynamics.
        let q = vec![0.0; coordinates.len()];
        assert!(kinematics.directional_at(0.5, &q, &q).is_some(), "{name}");
    }
}

#[test]
fn compiled_models_are_exactly_those_of_the_scenes() {
    let keys: BTreeSet<String> = scene_files()
        .iter()
        .flat_map(|p| scene_models(p).0)
        .map(|m| m.key())
        .collect();
    let compiled: Vec<&str> = ritz_scenes::COMPILED
        .as_slice()
        .iter()
        .map(|c| c.key)
        .collect();
    // One model per distinct key, sorted by key.
    assert_eq!(
        compiled,
        keys.iter().map(String::as_str).collect::<Vec<_>>()
    );
    // Each scene file is listed once under each key it uses.
    let mut listed: Vec<(&str, &str)> = ritz_scenes::COMPILED
        .as_slice()
        .iter()
        .flat_map(|c| c.scenes.iter().map(|s| (*s, c.key)))
        .collect();
    listed.sort_unstable();
    let mut expected: Vec<(String, String)> = scene_files()
        .iter()
        .flat_map(|p| {
            let name = file_name(p);
            scene_models(p)
                .0
                .into_iter()
                .map(move |m| (name.clone(), m.key()))
        })
        .collect();
    expected.sort();
    let expected: Vec<(&str, &str)> = expected
        .iter()
        .map(|(n, k)| (n.as_str(), k.as_str()))
        .collect();
    assert_eq!(listed, expected);
    for entry in ritz_scenes::COMPILED.as_slice() {
        assert_eq!(entry.model.name, entry.key);
    }
    assert!(
        ritz::CompiledScene::find(&ritz_scenes::COMPILED, "o2_legendre_m4_no_such_effect")
            .is_none()
    );
}

#[test]
fn the_expected_keys_are_compiled() {
    let expected = [
        ("spin_up.toml", "o2_legendre_m4_bending_z"),
        ("spin_up_linear.toml", "o1_legendre_m4_bending_z"),
        (
            "arm_payload_gravity.toml",
            "o2_legendre_m3_bending_z_bending_y_torsion_rotary_inertia_gravity_payload",
        ),
        (
            "shear_stiff.toml",
            "o2_legendre_m3_bending_z_shear_rotary_inertia",
        ),
        ("free_vibration.toml", "o2_legendre_m3_bending_z"),
    ];
    for (name, key) in expected {
        assert_eq!(load(name).model.key(), key, "{name}");
        assert!(
            ritz::CompiledScene::find(&ritz_scenes::COMPILED, key).is_some(),
            "{key}"
        );
    }
}

/// The general base-motion class adds `_general_base` to the key and nothing else: a
/// planar model keeps today's key, and the two never share a compiled model. The spatial
/// arm's flexible upper arm (its base turns about `Z` only) takes the planar class, which
/// it shares with `arm_payload_gravity.toml`; no shipped scene has a flexible link after
/// one that bends out of plane, so no general-base model is compiled.
#[test]
fn the_general_base_class_has_its_own_key() {
    let planar = load("arm_payload_gravity.toml").model;
    assert_eq!(planar.base, ritz::BaseClass::Planar);
    let general = ritz::scene::ModelSpec {
        base: ritz::BaseClass::General,
        ..planar.clone()
    };
    assert_eq!(general.key(), format!("{}_general_base", planar.key()));
    assert!(ritz::CompiledScene::find(&ritz_scenes::COMPILED, &general.key()).is_none());
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenes/spatial_arm.toml");
    let arm = match ritz::scene::load_any(&path).expect("shipped") {
        ritz::scene::SceneFile::Chain(chain) => chain,
        ritz::scene::SceneFile::Link(_) => panic!("a chain"),
    };
    let models: Vec<&ModelSpec> = arm
        .links
        .iter()
        .filter_map(|l| l.model.as_ref())
        .map(|(m, _)| m)
        .collect();
    assert_eq!(models, [&planar]);
    let entry = ritz_scenes::COMPILED
        .iter()
        .find(|entry| entry.key == planar.key())
        .expect("compiled");
    assert_eq!(
        entry.scenes,
        ["arm_payload_gravity.toml", "spatial_arm.toml"]
    );
}

#[test]
fn compiled_kinematics_match_the_generic_evaluator() {
    for entry in ritz_scenes::COMPILED.as_slice() {
        let (kinematics, coordinates, _) =
            ritz::CompiledScene::find(&ritz_scenes::COMPILED, entry.key).unwrap();
        let order = kinematics.order();
        let mut generic = GenericEvaluator::new(coordinates, order).expect("in range");
        let q = random_direction(&mut rng(11), coordinates);
        for xi in [0.3, 1.0] {
            let difference = pose_difference(&kinematics.at(xi, &q), &generic.pose(xi, &q));
            assert!(
                difference < 32.0 * EPSILON * generic.term_magnitude(),
                "{} at ξ = {xi}: {difference:e}",
                entry.key
            );
        }
        let difference = pose_difference(&kinematics.tip(&q), &generic.pose(1.0, &q));
        assert!(
            difference < 32.0 * EPSILON * generic.term_magnitude(),
            "{} tip: {difference:e}",
            entry.key
        );
    }
}

/// Only the effects a scene calls for: the planar spin-up compiles in-plane bending
/// alone, the spatial arm bending in two planes and torsion, and pays for it.
#[test]
fn a_planar_scene_compiles_a_smaller_model_than_a_spatial_one() {
    let planar = load("spin_up.toml");
    let spatial = load("arm_payload_gravity.toml");
    assert_eq!(planar.model.fields(), vec![Field::K3]);
    assert_eq!(
        spatial.model.fields(),
        vec![Field::K1, Field::K2, Field::K3]
    );

    let (_, planar_coordinates, _) =
        ritz::CompiledScene::find(&ritz_scenes::COMPILED, &planar.model.key()).unwrap();
    let (_, spatial_coordinates, _) =
        ritz::CompiledScene::find(&ritz_scenes::COMPILED, &spatial.model.key()).unwrap();
    assert_eq!(planar_coordinates.len(), 4); // K3 × 4 modes
    assert_eq!(spatial_coordinates.len(), 9); // (K1, K2, K3) × 3 modes
    for absent in [Field::K1, Field::K2, Field::Phi12, Field::Phi13] {
        assert!(
            planar_coordinates.iter().all(|c| c.field != absent),
            "planar model has a {absent} coordinate"
        );
    }
    for present in [Field::K1, Field::K2, Field::K3] {
        assert!(spatial_coordinates.iter().any(|c| c.field == present));
    }

    let model = |key: String| {
        ritz_scenes::COMPILED
            .as_slice()
            .iter()
            .find(|c| c.key == key)
            .unwrap()
            .model
    };
    let planar = &model(planar.model.key()).variants[0].operations;
    let spatial = &model(spatial.model.key()).variants[0].operations;
    // With 4 modes against 3, the planar model still needs fewer operations everywhere.
    assert!(planar.tip < spatial.tip, "{planar:?} vs {spatial:?}");
    assert!(planar.at < spatial.at, "{planar:?} vs {spatial:?}");
    assert!(planar.tip_jacobian < spatial.tip_jacobian);
    assert!(planar.jacobian_at < spatial.jacobian_at);
    assert!(
        2 * planar.emitted < spatial.emitted,
        "{planar:?} vs {spatial:?}"
    );
}

#[test]
fn renaming_a_scene_file_does_not_change_its_key() {
    let text = std::fs::read_to_string(scenes_dir().join("spin_up.toml")).unwrap();
    let a = scene::parse(&text, Path::new("scenes/spin_up.toml")).unwrap();
    let b = scene::parse(&text, Path::new("/elsewhere/other_name.toml")).unwrap();
    let c = scene::parse(&text, Path::new("x.toml")).unwrap();
    assert_eq!(a.model, b.model);
    assert_eq!(a.model.key(), b.model.key());
    assert_eq!(a.model.key(), c.model.key());
    assert_eq!(a.model.key(), "o2_legendre_m4_bending_z");
    // The same compiled model, whatever the file is called.
    let (ka, ca, _) = ritz::CompiledScene::find(&ritz_scenes::COMPILED, &a.model.key()).unwrap();
    let (kb, cb, _) = ritz::CompiledScene::find(&ritz_scenes::COMPILED, &b.model.key()).unwrap();
    assert!(std::ptr::eq(ca, cb));
    assert!(std::ptr::addr_eq(ka, kb));
    // The title is given, so it does not follow the file name either.
    assert_eq!(a.title, b.title);
}

/// What the build script prints (as `error: <message>`) and fails with, for a scene it
/// cannot parse: the scene's one-line message.
#[test]
fn a_bad_scene_is_rejected_with_its_one_line_message() {
    let text = std::fs::read_to_string(scenes_dir().join("free_vibration.toml"))
        .unwrap()
        .replace("length = 1.0", "length = -1.0");
    let error = scene::parse(&text, Path::new("scenes/bad.toml")).unwrap_err();
    let line = 1 + text[..text.find("length = -1.0").unwrap()]
        .matches('\n')
        .count();
    assert_eq!(
        error.to_string(),
        format!("scenes/bad.toml:{line}: beam.length = -1.0: must be a finite number > 0")
    );
    assert!(!error.to_string().contains('\n'));

    let error = scene::parse(
        &text.replace("length = -1.0", "lenght = 1.0"),
        Path::new("scenes/bad.toml"),
    )
    .unwrap_err();
    assert!(
        error.to_string().starts_with(&format!(
            "scenes/bad.toml:{line}: unknown key beam.lenght (allowed: "
        )),
        "{error}"
    );
}
