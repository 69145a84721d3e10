//! Generates the test suite's own models with the `ritz_codegen::Model` builder, as a
//! user's `build.rs` would (written only to `OUT_DIR`):
//!
//! - `demo_arm`: a clamped–free basis for `K3` beside Legendre for `phi12`, two orders
//!   and the dynamics stage with rotary inertia and payload (`tests/built.rs`,
//!   `tests/dynamics.rs`, `tests/projected.rs`): projected equations at order 2, the
//!   Gauss-point assembly alone at order 3 (above the projection limit);
//! - `general_base_fixture`: `K1, K2, K3` on one Legendre mode, orders 2 and 3, the
//!   projected equations of the general base-motion class (`tests/projected.rs`);
//! - `magnus_fixture`: `K3` and `phi12` on two Legendre modes with Magnus of orders 4
//!   and 6 on 1, 2, 4 and 8 segments, for the convergence slope in the segments
//!   (`tests/magnus.rs`; the catalogue keeps 1 and 8 segments only).

use ritz_codegen::{Basis, Field, Model};

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    let result = Model::new("demo_arm")
        .fields([Field::K3, Field::Phi12])
        .basis(Basis::ClampedFree)
        .field(Field::Phi12, Basis::Legendre, 2)
        .modes(3)
        .orders([2, 3])
        .dynamics(true)
        .inertia(true, true)
        .write_to_out_dir();
    if let Err(e) = result {
        fail("demo_arm", &e);
    }
    let result = Model::new("general_base_fixture")
        .fields([Field::K1, Field::K2, Field::K3])
        .basis(Basis::Legendre)
        .modes(1)
        .orders([2, 3])
        .dynamics(true)
        .inertia(true, true)
        .base_motion(ritz_codegen::BaseClass::General)
        .write_to_out_dir();
    if let Err(e) = result {
        fail("general_base_fixture", &e);
    }
    let result = Model::new("magnus_fixture")
        .fields([Field::K3, Field::Phi12])
        .basis(Basis::Legendre)
        .modes(2)
        .orders([2])
        .magnus(ritz_codegen::magnus::ORDERS, [1, 2, 4, 8])
        .write_to_out_dir();
    if let Err(e) = result {
        fail("magnus_fixture", &e);
    }
}

fn fail(model: &str, error: &ritz_codegen::CodegenError) -> ! {
    eprintln!("error: model `{model}`: {error}");
    std::process::exit(1);
}
