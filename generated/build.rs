//! Generates the models this crate compiles from a build script, with the
//! `ritz_codegen::Model` builder (prost-build style); written only to `OUT_DIR`.

use ritz_codegen::{Basis, Field};

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    let result = ritz_codegen::Model::new("demo_arm")
        .fields([Field::K3, Field::Phi12])
        .basis(Basis::ClampedFree)
        .field(Field::Phi12, Basis::Legendre, 2)
        .modes(3)
        .orders([2, 3])
        .dynamics(true)
        .write_to_out_dir();
    if let Err(e) = result {
        eprintln!("error: model `demo_arm`: {e}");
        std::process::exit(1);
    }
}
