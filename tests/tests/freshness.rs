//! `generated/` is fresh, and regeneration is deterministic.

#[test]
fn committed_catalogue_is_fresh() {
    let dir = ritz_codegen::catalogue::default_dir();
    let (_, outcome) =
        ritz_codegen::catalogue::regenerate(&dir, true).expect("catalogue generates");
    assert!(
        outcome.changed.is_empty() && outcome.stale.is_empty(),
        "generated/catalogue/src is stale (run `cargo codegen`): changed {:?}, extra {:?}",
        outcome.changed,
        outcome.stale
    );
}

#[test]
fn regenerating_twice_gives_identical_bytes() {
    let first = ritz_codegen::catalogue::generate().expect("generates");
    let second = ritz_codegen::catalogue::generate().expect("generates");
    assert_eq!(first.files.len(), second.files.len());
    for ((path_a, a), (path_b, b)) in first.files.iter().zip(&second.files) {
        assert_eq!(path_a, path_b);
        assert!(a == b, "{} differs between two runs", path_a.display());
    }
}
