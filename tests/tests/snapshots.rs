//! Snapshots of the generated algebra, readable as algebra: exact rationals, sorted terms.
//! Review changes with `cargo insta review`; CI never writes snapshots.

use ritz_codegen::series::{self, coordinates};
use ritz_codegen::{Basis, Field, FieldSpec, Model, Strategy};

fn fields(list: &[Field], modes: usize) -> Vec<FieldSpec> {
    list.iter()
        .map(|&field| FieldSpec {
            field,
            basis: Basis::Legendre,
            modes,
        })
        .collect()
}

#[test]
fn planar_order2_terms() {
    let c = coordinates(&fields(&[Field::K3, Field::Phi12], 3));
    let s = series::expand(&c, 2);
    insta::assert_snapshot!(s.display(&c));
}

#[test]
fn all_fields_one_mode_order3_terms() {
    let c = coordinates(&fields(&Field::ALL, 1));
    let s = series::expand(&c, 3);
    insta::assert_snapshot!(s.display(&c));
}

#[test]
fn emitted_rust_of_a_small_model() {
    let model = Model::new("tiny")
        .fields([Field::K3, Field::Phi12])
        .modes(1)
        .orders([2])
        .strategy(Strategy::Both)
        .generated_by("by the snapshot test")
        .generate()
        .expect("generates");
    let report: String = model
        .report()
        .lines()
        .filter(|l| !l.contains("generated in"))
        .collect::<Vec<_>>()
        .join("\n");
    insta::assert_snapshot!(format!("{report}\n\n{}", model.single_file()));
}

/// The shifted-Chebyshev form of the recursive strategy (quadratic trial functions keep a
/// model off the power form): the two stages, coefficients and their evaluation.
#[test]
fn emitted_rust_of_the_chebyshev_recursion() {
    let model = Model::new("quadratic")
        .fields([Field::K3])
        .modes(3)
        .orders([2])
        .strategy(Strategy::Recursive)
        .generated_by("by the snapshot test")
        .generate()
        .expect("generates");
    assert!(model.single_file().contains("fn coefficients("));
    insta::assert_snapshot!(model.single_file());
}

/// The exact projected equations of the spin-up model (`scenes/spin_up.toml`: `K3` on four
/// Legendre modes, order 2): the mass matrix and the centrifugal rows, as rationals.
#[test]
fn projected_equations_of_the_spin_up_model() {
    let c = coordinates(&fields(&[Field::K3], 4));
    let projection = ritz_codegen::projection::project(
        &c,
        2,
        ritz_codegen::BaseClass::Planar,
        ritz_codegen::projection::Inertia {
            rotary: false,
            payload: false,
        },
    );
    insta::assert_snapshot!(projection.display_mass_and_centrifugal(&c));
}
