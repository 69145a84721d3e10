//! `next_term`: the first omitted series terms at the tip, the a-posteriori truncation
//! estimate emitted with every series variant.

use super::chebyshev::{Evaluator, scaled_trials};
use super::strains::Strains;
use super::{NodePoly, Outputs, PoseNodes, Station};
use crate::program::Program;
use crate::rational::int;
use crate::series::CoordinateSpec;

/// The first omitted terms of the order-`order` series at the tip, `R_ek(m+1)(1)` and
/// `u_k(m+1)(1)`, by the primal recursion to `m + 1` (one program, inputs `q`).
pub fn next_term(p: &mut Program, coordinates: &[CoordinateSpec], order: usize) -> Outputs {
    let scaled = scaled_trials(coordinates);
    let strains = Strains::from_inputs(p, coordinates, &scaled, 0);
    let one = p.constant(int(1));
    let mut previous: [[NodePoly; 3]; 3] = std::array::from_fn(|r| {
        std::array::from_fn(|c| if r == c { vec![one] } else { Vec::new() })
    });
    let mut displacement: [NodePoly; 3] = Default::default();
    for _ in 0..=order {
        let (r_j, u_j) = strains.step(p, &previous);
        previous = r_j;
        displacement = u_j;
    }
    let mut evaluator = Evaluator::new(p, Station::Tip);
    let pose = PoseNodes {
        rotation: std::array::from_fn(|r| {
            std::array::from_fn(|c| evaluator.nodes(p, &previous[r][c]))
        }),
        displacement: std::array::from_fn(|a| evaluator.nodes(p, &displacement[a])),
    };
    Outputs {
        pose,
        jacobian: Vec::new(),
    }
}
