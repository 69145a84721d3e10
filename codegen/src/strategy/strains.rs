//! The strains as node polynomials formed from `q`, and one order of the recursion.

use num_traits::Zero;
use ritz::Field;

use super::chebyshev::{add_polys, add_product, integrate};
use super::{NodeMatrix, NodePoly};
use crate::program::{NodeId, Program};
use crate::rational::Rational;
use crate::series::CoordinateSpec;

/// `K` (scaled coefficient arrays, empty when the field is inactive) and `φ`.
pub(super) struct Strains {
    pub(super) curvature: [NodePoly; 3],
    pub(super) phi12: NodePoly,
    pub(super) phi13: NodePoly,
}

impl Strains {
    /// The strain coefficient arrays `Σ_i a'_i q_(offset+i)` of each field.
    pub(super) fn from_inputs(
        p: &mut Program,
        coordinates: &[CoordinateSpec],
        scaled: &[Vec<Rational>],
        offset: usize,
    ) -> Strains {
        let mut field_poly = |field: Field| -> NodePoly {
            let len = coordinates
                .iter()
                .zip(scaled)
                .filter(|(c, _)| c.field == field)
                .map(|(_, a)| a.len())
                .max()
                .unwrap_or(0);
            (0..len)
                .map(|k| {
                    let terms: Vec<NodeId> = coordinates
                        .iter()
                        .zip(scaled)
                        .enumerate()
                        .filter(|(_, (c, a))| c.field == field && k < a.len() && !a[k].is_zero())
                        .map(|(i, (_, a))| {
                            let qi = p.coordinate(offset + i);
                            p.scale(&a[k], qi)
                        })
                        .collect();
                    p.sum(&terms)
                })
                .collect()
        };
        Strains {
            curvature: [Field::K1, Field::K2, Field::K3].map(&mut field_poly),
            phi12: field_poly(Field::Phi12),
            phi13: field_poly(Field::Phi13),
        }
    }

    /// The entries `(K̃)_{cb}` as `(row c, sign, curvature index)` for column `b`:
    /// `K̃ = [[0, −K3, K2], [K3, 0, −K1], [−K2, K1, 0]]`.
    const SKEW: [[(usize, bool, usize); 2]; 3] = [
        [(1, false, 2), (2, true, 1)],
        [(2, false, 0), (0, true, 2)],
        [(0, false, 1), (1, true, 0)],
    ];

    /// `(R K̃)` with `K̃` from the arrays `curvature`.
    pub(super) fn times_skew(
        p: &mut Program,
        r: &[[NodePoly; 3]; 3],
        curvature: &[NodePoly; 3],
    ) -> [[NodePoly; 3]; 3] {
        std::array::from_fn(|a| {
            std::array::from_fn(|b| {
                let mut acc = NodePoly::new();
                for &(c, negative, k) in &Self::SKEW[b] {
                    add_product(p, &mut acc, &r[a][c], &curvature[k], negative);
                }
                acc
            })
        })
    }

    /// `R_j e1`-free part of `u_j`: `R φ` with `φ = φ12 e2 + φ13 e3`.
    pub(super) fn times_shear(
        p: &mut Program,
        r: &[[NodePoly; 3]; 3],
        phi12: &NodePoly,
        phi13: &NodePoly,
        acc: &mut [NodePoly; 3],
    ) {
        for a in 0..3 {
            add_product(p, &mut acc[a], &r[a][1], phi12, false);
            add_product(p, &mut acc[a], &r[a][2], phi13, false);
        }
    }

    /// One order of the rotation: `R_j = ∫ R_{j−1} K̃`.
    pub(super) fn rotation_step(
        &self,
        p: &mut Program,
        previous: &[[NodePoly; 3]; 3],
    ) -> [[NodePoly; 3]; 3] {
        let product = Self::times_skew(p, previous, &self.curvature);
        product.map(|row| row.map(|e| integrate(p, &e)))
    }

    /// `∂R_j = ∫ (∂R_{j−1} K̃ + R_{j−1} ∂K̃)` for a coordinate of `field` whose scaled
    /// trial function is `d_strain`.
    pub(super) fn rotation_derivative_step(
        &self,
        p: &mut Program,
        previous: &[[NodePoly; 3]; 3],
        d_previous: &[[NodePoly; 3]; 3],
        field: Field,
        d_strain: &NodePoly,
    ) -> [[NodePoly; 3]; 3] {
        let mut product = Self::times_skew(p, d_previous, &self.curvature);
        if field.is_curvature() {
            let mut d_curvature: [NodePoly; 3] = Default::default();
            let k = match field {
                Field::K1 => 0,
                Field::K2 => 1,
                _ => 2,
            };
            d_curvature[k] = d_strain.clone();
            let extra = Self::times_skew(p, previous, &d_curvature);
            for a in 0..3 {
                for b in 0..3 {
                    product[a][b] = add_polys(p, &product[a][b], &extra[a][b]);
                }
            }
        }
        product.map(|row| row.map(|e| integrate(p, &e)))
    }

    /// `∫ (sum e1 + previous_sum φ [+ r ∂φ])`: the displacement of all orders from the
    /// sums of the rotation terms (`shear`: `(R, ∂φ12, ∂φ13)` of a shear coordinate).
    pub(super) fn displacement(
        &self,
        p: &mut Program,
        sum: &[[NodePoly; 3]; 3],
        previous_sum: &[[NodePoly; 3]; 3],
        shear: Option<(&NodeMatrix, &NodePoly, &NodePoly)>,
    ) -> [NodePoly; 3] {
        let mut integrand: [NodePoly; 3] = std::array::from_fn(|a| sum[a][0].clone());
        Self::times_shear(p, previous_sum, &self.phi12, &self.phi13, &mut integrand);
        if let Some((r, d_phi12, d_phi13)) = shear {
            Self::times_shear(p, r, d_phi12, d_phi13, &mut integrand);
        }
        integrand.map(|e| integrate(p, &e))
    }

    /// One order: `R_j = ∫ R_{j−1} K̃`, `u_j = ∫ (R_j e1 + R_{j−1} φ)`.
    pub(super) fn step(
        &self,
        p: &mut Program,
        previous: &[[NodePoly; 3]; 3],
    ) -> ([[NodePoly; 3]; 3], [NodePoly; 3]) {
        let product = Self::times_skew(p, previous, &self.curvature);
        let r_j = product.map(|row| row.map(|e| integrate(p, &e)));
        let mut integrand: [NodePoly; 3] = std::array::from_fn(|a| r_j[a][0].clone());
        Self::times_shear(p, previous, &self.phi12, &self.phi13, &mut integrand);
        let u_j = integrand.map(|e| integrate(p, &e));
        (r_j, u_j)
    }
}
