//! The builder used from `build.rs` (prost-build style) and by the catalogue command.
//!
//! ```no_run
//! // build.rs
//! use ritz::{Basis, Field};
//! ritz_codegen::Model::new("arm")
//!     .fields([Field::K3, Field::Phi12])
//!     .basis(Basis::Legendre)
//!     .modes(4)
//!     .order(3)
//!     .write_to_out_dir()
//!     .expect("ritz model generates");
//! // lib.rs: `ritz::include_model!("arm");` then `arm::MODEL`, `arm::Order3::tip(&q)`
//! // (`Order3`: the preferred variant at order 3, whichever strategy that is).
//! ```
//!
//! The builder's parts: `settings` (what a [`Model`] records and checks), `jobs`
//! (generation as independent jobs over the cores, [`Model::auto_for`]'s choice),
//! `variant` (emitting one variant), `files` (the generated model and its file layouts,
//! writing), `report` (the Markdown tables), `error` ([`CodegenError`]).
//!
//! Emitted code names each variant by strategy and order (`Recursive3`, `Expanded2`,
//! `Magnus4x2`) and gives stable names that do not depend on which strategy won:
//! `Order3`, the builder's preferred variant at order 3, and with [`Model::auto_for`]
//! `Chosen`, the variant it chose.

use proc_macro2::Literal;
use ritz::Path;

mod error;
mod files;
mod jobs;
pub(crate) use jobs::run_jobs;
mod projected;
pub use projected::{
    SAMPLED_MAX_ORDER, tabulate, tabulate_tip, tabulate_tip_in, uncompiled_tables,
};
mod report;
mod settings;
mod variant;

pub use error::CodegenError;
pub use files::{ALLOW_LINTS, Candidate, GeneratedModel, GeneratedVariant, write_if_changed};
pub use settings::Model;

/// Which strategies to emit.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Strategy {
    /// At each order, the one with fewer operations (the default; with
    /// [`Model::dynamics`], `recursive`, the only strategy with the dynamics stage).
    Auto,
    /// Only `expanded` (an error where it exceeds the operation limit, and with
    /// [`Model::dynamics`]).
    Expanded,
    /// Only `recursive`.
    Recursive,
    /// `recursive` at every order and `expanded` where it fits the budget, to compare.
    Both,
}

/// Highest order the generator accepts.
pub const MAX_ORDER: usize = 64;

/// Default largest single emitted function, in operations.
pub const DEFAULT_OPERATION_LIMIT: usize = 20_000;

/// The default [`Model::projection_limit`]: the largest a-priori count of monomials in
/// `q` of a projected row ([`crate::projection::estimated_monomials`]) for which the
/// projected equations are emitted.
pub const DEFAULT_PROJECTION_LIMIT: u128 = 1_000;

/// The default curvature amplitude of [`Model::projection_rounding`]: `4π` (two turns),
/// the largest roll-up of the hard cases (docs/HARD_CASES.md).
pub const DEFAULT_ROUNDING_AMPLITUDE: f64 = 4.0 * std::f64::consts::PI;

/// The default largest rounding amplification of [`Model::projection_rounding`]: `ε κ`
/// then stays near `2e-10`, the size of Newton's default tolerance (`1e-10`), so the
/// residual's rounding does not decide when a step converges.
pub const DEFAULT_ROUNDING_LIMIT: f64 = 1e6;

/// The builder's default cost model ([`crate::projection::CostModel`]).
pub const DEFAULT_COST_MODEL: crate::projection::CostModel = crate::projection::CostModel {
    monomials: DEFAULT_PROJECTION_LIMIT,
    amplitude: DEFAULT_ROUNDING_AMPLITUDE,
    amplification: DEFAULT_ROUNDING_LIMIT,
};

/// An unsuffixed integer literal (`6`, not `6usize`).
fn lit(n: usize) -> Literal {
    Literal::usize_unsuffixed(n)
}

fn plural(n: usize, noun: &str) -> String {
    if n == 1 {
        format!("1 {noun}")
    } else {
        format!("{n} {noun}s")
    }
}

fn type_name(path: Path, order: usize, segments: Option<usize>) -> String {
    match segments {
        Some(n) => format!("{}{order}x{n}", capitalised(path.name())),
        None => format!("{}{order}", capitalised(path.name())),
    }
}

fn capitalised(s: &str) -> String {
    let mut c = s.chars();
    c.next()
        .map(|f| f.to_uppercase().chain(c).collect())
        .unwrap_or_default()
}
