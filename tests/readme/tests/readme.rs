//! README.md's example is this crate: its `build.rs` and `src/lib.rs` are the README's
//! code block, character for character, and the model they generate evaluates.

use ritz::Kinematics;
use ritz::reference::generic::GenericEvaluator;

/// The README's first Rust block, split at its `// src/lib.rs` line.
fn readme_files() -> (String, String) {
    let readme = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../README.md"))
        .expect("README.md at the workspace root");
    let start = readme.find("```rust\n").expect("a Rust block in README.md") + "```rust\n".len();
    let end = start + readme[start..].find("```").expect("the block closes");
    let block = &readme[start..end];
    let split = block
        .find("// src/lib.rs")
        .expect("the block shows src/lib.rs");
    (
        format!("{}\n", block[..split].trim_end_matches('\n')),
        block[split..].to_string(),
    )
}

#[test]
fn this_crate_is_the_readme_example() {
    let (build, lib) = readme_files();
    let here = env!("CARGO_MANIFEST_DIR");
    let read = |file: &str| std::fs::read_to_string(format!("{here}/{file}")).expect(file);
    assert_eq!(read("build.rs"), build, "build.rs differs from README.md");
    assert_eq!(read("src/lib.rs"), lib, "src/lib.rs differs from README.md");
}

#[test]
fn the_readme_model_evaluates_as_the_generic_evaluator_does() {
    use ritz_readme_example::arm;
    let model = &arm::MODEL;
    assert_eq!(model.coordinates.len(), 8, "K3 and phi12, four modes each");
    assert_eq!(model.all_orders(), vec![3]);
    // A strain field of total rotation ~0.3 rad.
    let q: [f64; 8] = std::array::from_fn(|i| 0.3 / (1.0 + i as f64));
    let tip = arm::Order3::tip(&q);
    let mut generic = GenericEvaluator::new(model.coordinates, 3).expect("order 3");
    let reference = generic.pose(1.0, &q);
    let difference = (tip.rotation - reference.rotation)
        .abs()
        .max()
        .max((tip.displacement - reference.displacement).abs().max());
    // Same truncated series, different evaluation order: rounding only.
    assert!(
        difference < 64.0 * f64::EPSILON * generic.term_magnitude(),
        "{difference:e}"
    );
    assert_eq!(arm::Order3::default().order(), 3);
}
