// build.rs (with ritz-codegen as a build-dependency)
use ritz_codegen::{Basis, Field, Model};

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    Model::new("arm")
        .fields([Field::K3, Field::Phi12])
        .basis(Basis::Legendre)
        .modes(4)
        .order(3) // or .auto_for(1e-6, 1.0): the cheapest series or Magnus variant meeting 1e-6 at ∫|K| = 1
        .write_to_out_dir()
        .unwrap_or_else(|e| panic!("model arm: {e}"));
}
