//! The two emission strategies, as straight-line programs:
//! - `expanded`: the monomials in `q` with their exact coefficients;
//! - `recursive`: the recursion `R_ekj = ∫ R_ek(j−1) K̃` unrolled on shifted-Chebyshev
//!   coefficient arrays formed from `q` at run time (first stage), evaluated at the
//!   station (second stage), with the directional stage of models with dynamics;
//! - `next_term`: the first omitted series terms at the tip.
//!
//! `chebyshev` holds the arithmetic they share: `ξ`-polynomials whose shifted-Chebyshev
//! coefficients are nodes (products, integrals, evaluation at the station); `strains`
//! the strain arrays formed from `q` and one order of the recursion.

use crate::program::NodeId;

mod chebyshev;
mod expanded;
mod next_term;
mod recursive;
mod strains;

pub use expanded::{SeriesDerivatives, expanded, expanded_with};
pub use next_term::next_term;
pub use recursive::{evaluate_coefficients, recursive, recursive_directional};

/// Where a function evaluates the kinematics.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Station {
    /// The tip, `ξ = 1`: every `ξ`-polynomial collapses to a constant.
    Tip,
    /// A general `ξ`, an input of the function.
    General,
}

/// Nodes of `R_ek` (row-major) and `u_k`.
#[derive(Clone, Copy, Debug)]
pub struct PoseNodes {
    /// `R_ek[r][c]`.
    pub rotation: [[NodeId; 3]; 3],
    /// `u_k[a]`.
    pub displacement: [NodeId; 3],
}

impl PoseNodes {
    /// The 12 outputs, rotation row-major first.
    pub fn all(&self) -> Vec<NodeId> {
        self.rotation
            .iter()
            .flatten()
            .chain(&self.displacement)
            .copied()
            .collect()
    }
}

/// The outputs of one function: the pose and, for Jacobian functions, one column per
/// coordinate.
#[derive(Clone, Debug)]
pub struct Outputs {
    /// The pose.
    pub pose: PoseNodes,
    /// `∂/∂q_i` of the pose, empty unless the function computes Jacobians.
    pub jacobian: Vec<PoseNodes>,
}

/// A `ξ`-polynomial whose shifted-Chebyshev coefficients are nodes.
pub type NodePoly = Vec<NodeId>;

/// A 3×3 matrix of [`NodePoly`].
type NodeMatrix = [[NodePoly; 3]; 3];
