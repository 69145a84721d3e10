//! The expanded strategy: every output a sum of monomials in `q` with exact
//! `ξ`-polynomial coefficients.

use rustc_hash::FxHashMap as HashMap;

use super::chebyshev::Evaluator;
use super::{Outputs, PoseNodes, Station};
use crate::program::{NodeId, Program};
use crate::qpoly::{Monomial, QMat3, QPoly, QVec3};
use crate::rational::int;
use crate::series::Series;

/// `∂R_ek^(m)/∂q_i` and `∂u_k^(m)/∂q_i` of a series, for every `i`: computed once and
/// shared by the tip and general-`ξ` Jacobians.
pub struct SeriesDerivatives {
    rotation: QMat3,
    displacement: QVec3,
    columns: Vec<(QMat3, QVec3)>,
}

impl SeriesDerivatives {
    /// The truncated sums of `series` and their derivatives by each coordinate.
    pub fn new(series: &Series) -> SeriesDerivatives {
        Self::of(series, true)
    }

    fn of(series: &Series, with_columns: bool) -> SeriesDerivatives {
        let rotation = series.total_rotation();
        let displacement = series.total_displacement();
        let n = if with_columns { series.n } else { 0 };
        let columns = (0..n)
            .map(|i| {
                (
                    rotation.clone().map(|row| row.map(|e| e.derivative(i))),
                    displacement.clone().map(|e| e.derivative(i)),
                )
            })
            .collect();
        SeriesDerivatives {
            rotation,
            displacement,
            columns,
        }
    }
}

/// The expanded strategy: every output is `Σ_α c_α(ξ) q^α` with exact `c_α`, monomials
/// shared between outputs (and between the pose and its Jacobian).
pub fn expanded(p: &mut Program, series: &Series, station: Station, jacobian: bool) -> Outputs {
    expanded_with(p, &SeriesDerivatives::of(series, jacobian), station)
}

/// [`expanded`] from precomputed sums and derivatives: the pose first, then a Jacobian
/// column `∂/∂q_i` for each derivative in `derivatives`.
pub fn expanded_with(
    p: &mut Program,
    derivatives: &SeriesDerivatives,
    station: Station,
) -> Outputs {
    let mut builder = ExpandedBuilder {
        evaluator: Evaluator::new(p, station),
        monomials: HashMap::default(),
    };
    let pose = builder.pose(p, &derivatives.rotation, &derivatives.displacement);
    let jacobian = derivatives
        .columns
        .iter()
        .map(|(d_rotation, d_displacement)| builder.pose(p, d_rotation, d_displacement))
        .collect();
    Outputs { pose, jacobian }
}

struct ExpandedBuilder {
    evaluator: Evaluator,
    monomials: HashMap<Monomial, NodeId>,
}

impl ExpandedBuilder {
    /// `q^α`, built as `q^(α − e_k) · q_k` for the last `k` with `α_k > 0` (memoised).
    fn monomial(&mut self, p: &mut Program, m: &Monomial) -> NodeId {
        if let Some(&id) = self.monomials.get(m) {
            return id;
        }
        let id = match m.0.iter().rposition(|&e| e > 0) {
            None => p.constant(int(1)),
            Some(k) => {
                let mut lower = m.clone();
                lower.0[k] -= 1;
                let rest = self.monomial(p, &lower);
                let qk = p.coordinate(k);
                p.mul(rest, qk)
            }
        };
        self.monomials.insert(m.clone(), id);
        id
    }

    fn entry(&mut self, p: &mut Program, e: &QPoly) -> NodeId {
        let mut terms = Vec::with_capacity(e.len());
        for (m, c) in e.terms() {
            let coefficient = self.evaluator.exact(p, c);
            let monomial = self.monomial(p, m);
            terms.push(p.mul(coefficient, monomial));
        }
        p.sum_pairwise(&terms)
    }

    fn pose(&mut self, p: &mut Program, rotation: &QMat3, displacement: &QVec3) -> PoseNodes {
        PoseNodes {
            rotation: std::array::from_fn(|r| {
                std::array::from_fn(|c| self.entry(p, &rotation[r][c]))
            }),
            displacement: std::array::from_fn(|a| self.entry(p, &displacement[a])),
        }
    }
}
