//! The recursive strategy in shifted-Chebyshev form: the first stage (the recursion on
//! coefficient arrays, with Jacobians), the second stage (evaluation at the station), and
//! the directional stage of models with dynamics.

use ritz::Field;

use super::chebyshev::{
    Evaluator, add_matrices, add_polys, flatten, integrate, scaled_integral, scaled_trials,
    sum_matrices, times_axis,
};
use super::strains::Strains;
use super::{NodeMatrix, NodePoly, Outputs, PoseNodes, Station};
use crate::program::{NodeId, Program};
use crate::rational::int;
use crate::series::CoordinateSpec;

/// The recursive strategy, first stage: shifted-Chebyshev coefficient arrays of `K`, `φ`
/// formed from `q`; then, order by order, `R_ekj = ∫ R_ek(j−1) K̃` and
/// `u_kj = ∫ (R_ekj e1 + R_ek(j−1) φ)` by products and integrals of fixed degree;
/// Jacobians by forward differentiation of the same recursion.
///
/// Returns the coefficient arrays of `R_ek^(m)` (row-major) and `u_k^(m)`: one set of 12
/// for the pose and, with `jacobian`, one per coordinate. The second stage
/// ([`evaluate_coefficients`]) evaluates them at the tip or at `ξ`.
pub fn recursive(
    p: &mut Program,
    coordinates: &[CoordinateSpec],
    order: usize,
    jacobian: bool,
) -> Vec<[NodePoly; 12]> {
    let scaled = scaled_trials(coordinates);
    let strains = Strains::from_inputs(p, coordinates, &scaled, 0);
    let one = p.constant(int(1));
    let identity: [[NodePoly; 3]; 3] = std::array::from_fn(|r| {
        std::array::from_fn(|c| if r == c { vec![one] } else { Vec::new() })
    });

    // Primal recursion: R_j = ∫ R_(j−1) K̃, then the displacement of all orders at once,
    // u^(m) = Σ_j ∫ (R_j e1 + R_(j−1) φ) = ∫ (S_m e1 + R^(m−1) φ) with S_j = Σ_(i≤j) R_i
    // (one product with φ and one integral, not one per order).
    let mut rotations = vec![identity.clone()];
    for _ in 1..=order {
        let previous = rotations.last().expect("R_ek0 = I");
        let r_j = strains.rotation_step(p, previous);
        rotations.push(r_j);
    }
    let partial = sum_matrices(p, &rotations[1..order]); // S_(m−1)
    let last_sum = add_matrices(p, &partial, &rotations[order]); // S_m
    let previous_sum = add_matrices(p, &identity, &partial); // R^(m−1)
    let rotation_sum = add_matrices(p, &identity, &last_sum); // R^(m)
    let displacement_sum = strains.displacement(p, &last_sum, &previous_sum, None);
    let mut sets = vec![flatten(p, &rotation_sum, &displacement_sum)];

    // Derivatives, one coordinate at a time: ∂u^(m) = ∫ (∂S_m e1 + ∂S_(m−1) φ + R^(m−1) ∂φ).
    // About a single axis e_f the rotations commute, ∂R_j = Ψ_i ẽ_f R_(j−1) with
    // Ψ_i = ∫_0^ξ ψ_i, so ∂S_j = Ψ_i ẽ_f R^(j−1): two products, no recursion. Otherwise
    // the recursion is differentiated forward.
    if jacobian {
        let axis = single_axis(coordinates);
        let before_previous_sum = match axis {
            Some(_) if order >= 2 => {
                let s = sum_matrices(p, &rotations[1..order - 1]); // S_(m−2)
                add_matrices(p, &identity, &s)
            }
            _ => identity.clone(),
        };
        for (i, coordinate) in coordinates.iter().enumerate() {
            let d_strain: NodePoly = scaled[i].iter().map(|a| p.constant(a.clone())).collect();
            let (d_partial, d_last_sum) = match axis {
                Some(f) if coordinate.field.is_curvature() => {
                    let psi = scaled_integral(p, coordinate);
                    // ∂S_(m−1) = Ψ ẽ_f R^(m−2) (zero at order 1), ∂S_m = Ψ ẽ_f R^(m−1).
                    let d_partial = if order >= 2 {
                        times_axis(p, &before_previous_sum, f, &psi)
                    } else {
                        Default::default()
                    };
                    (d_partial, times_axis(p, &previous_sum, f, &psi))
                }
                Some(_) => (Default::default(), Default::default()),
                None => {
                    let mut d_rotations: Vec<[[NodePoly; 3]; 3]> = vec![Default::default()];
                    for j in 1..=order {
                        let d_r = strains.rotation_derivative_step(
                            p,
                            &rotations[j - 1],
                            &d_rotations[j - 1],
                            coordinate.field,
                            &d_strain,
                        );
                        d_rotations.push(d_r);
                    }
                    let d_partial = sum_matrices(p, &d_rotations[1..order]);
                    let d_last_sum = add_matrices(p, &d_partial, &d_rotations[order]);
                    (d_partial, d_last_sum)
                }
            };
            let none = NodePoly::new();
            let d_shear = match coordinate.field {
                Field::Phi12 => Some((&previous_sum, &d_strain, &none)),
                Field::Phi13 => Some((&previous_sum, &none, &d_strain)),
                _ => None,
            };
            let d_displacement_sum = strains.displacement(p, &d_last_sum, &d_partial, d_shear);
            sets.push(flatten(p, &d_last_sum, &d_displacement_sum));
        }
    }
    sets
}

/// The curvature axis `f` (0, 1, 2 for `K1`, `K2`, `K3`) when the model has exactly one
/// curvature field.
fn single_axis(coordinates: &[CoordinateSpec]) -> Option<usize> {
    let mut axes: Vec<usize> = coordinates
        .iter()
        .filter_map(|c| match c.field {
            Field::K1 => Some(0),
            Field::K2 => Some(1),
            Field::K3 => Some(2),
            _ => None,
        })
        .collect();
    axes.dedup(); // field-major: one entry per field
    (axes.len() == 1).then(|| axes[0])
}

/// The recursive strategy, second stage: evaluates coefficient arrays (whose nodes in
/// `first` are exact constants, read from slot `slots[node]` of the first stage's
/// output, or negations of such a node) at the station.
pub fn evaluate_coefficients<S: std::hash::BuildHasher>(
    p: &mut Program,
    first: &Program,
    sets: &[[NodePoly; 12]],
    slots: &std::collections::HashMap<NodeId, usize, S>,
    station: Station,
) -> Outputs {
    let mut evaluator = Evaluator::new(p, station);
    let mut poses: Vec<PoseNodes> = sets
        .iter()
        .map(|set| {
            let values: Vec<NodeId> = set
                .iter()
                .map(|poly| {
                    let mapped: Vec<NodeId> = poly
                        .iter()
                        .map(|id| match (first.node(*id), slots.get(id)) {
                            (crate::program::Node::Const(c), _) => p.constant(c.clone()),
                            (_, Some(&slot)) => p.coordinate(slot),
                            // Stored positive (`stage_slots`).
                            (crate::program::Node::Neg(inner), None) => {
                                let stored = p.coordinate(slots[inner]);
                                p.neg(stored)
                            }
                            (node, None) => unreachable!("no slot for {node:?}"),
                        })
                        .collect();
                    evaluator.nodes(p, &mapped)
                })
                .collect();
            PoseNodes {
                rotation: std::array::from_fn(|r| std::array::from_fn(|c| values[3 * r + c])),
                displacement: std::array::from_fn(|a| values[9 + a]),
            }
        })
        .collect();
    let pose = poses.remove(0);
    Outputs {
        pose,
        jacobian: poses,
    }
}

/// The recursive strategy's directional stage: with inputs `q` (`Coordinate(i)`) and a
/// direction `v` (`Coordinate(n + i)`), the Taylor coefficients of `R(q + t v)`,
/// `u(q + t v)` to second order in `t`, by the same recursion on jets
/// (`K(t) = K + t K_v`, `φ(t) = φ + t φ_v`):
///
/// `R_j^0 = ∫ R_{j−1}^0 K̃`, `R_j^1 = ∫ (R_{j−1}^1 K̃ + R_{j−1}^0 K̃_v)`,
/// `R_j^2 = ∫ (R_{j−1}^2 K̃ + R_{j−1}^1 K̃_v)`, and for `u` likewise with
/// `u_j^k = ∫ (R_j^k e1 + Σ_{a+b=k} R_{j−1}^a φ^b)`.
///
/// Returns three sets of 12 coefficient arrays: the pose, `D[v]` (`Ṙ`, `u̇` when `v = q̇`)
/// and `D²[v, v]` (the convective part of `R̈`, `ü`).
pub fn recursive_directional(
    p: &mut Program,
    coordinates: &[CoordinateSpec],
    order: usize,
) -> Vec<[NodePoly; 12]> {
    let scaled = scaled_trials(coordinates);
    let strains = Strains::from_inputs(p, coordinates, &scaled, 0);
    let direction = Strains::from_inputs(p, coordinates, &scaled, coordinates.len());
    let one = p.constant(int(1));
    let mut value: [[NodePoly; 3]; 3] = std::array::from_fn(|r| {
        std::array::from_fn(|c| if r == c { vec![one] } else { Vec::new() })
    });
    let identity = value.clone();
    let mut first: NodeMatrix = Default::default();
    let mut second: NodeMatrix = Default::default();
    // Jets k = 0, 1, 2 of S_j = Σ_(i≤j) R_i (without R_0 = I), order by order.
    let mut sums: [NodeMatrix; 3] = Default::default();
    let mut previous_sums: [NodeMatrix; 3] = Default::default();
    for _ in 1..=order {
        // The jets of S_(j−1), for the displacement after the loop.
        previous_sums = sums.clone();
        // Rotation jets.
        let r0 = Strains::times_skew(p, &value, &strains.curvature);
        let mut r1 = Strains::times_skew(p, &first, &strains.curvature);
        let extra1 = Strains::times_skew(p, &value, &direction.curvature);
        let mut r2 = Strains::times_skew(p, &second, &strains.curvature);
        let extra2 = Strains::times_skew(p, &first, &direction.curvature);
        for a in 0..3 {
            for b in 0..3 {
                r1[a][b] = add_polys(p, &r1[a][b], &extra1[a][b]);
                r2[a][b] = add_polys(p, &r2[a][b], &extra2[a][b]);
            }
        }
        let next: [NodeMatrix; 3] =
            [r0, r1, r2].map(|m| m.map(|row| row.map(|e| integrate(p, &e))));
        for k in 0..3 {
            sums[k] = add_matrices(p, &sums[k], &next[k]);
        }
        [value, first, second] = next;
    }
    // Displacement jets of all orders at once: u^k = ∫ (S_m^k e1 + Σ_(a+b=k) R^(m−1),a φ^b)
    // with R^(m−1),0 = I + S_(m−1)^0 and R^(m−1),a = S_(m−1)^a for a > 0.
    previous_sums[0] = add_matrices(p, &identity, &previous_sums[0]);
    let mut displacements: [[NodePoly; 3]; 3] = Default::default();
    for k in 0..3 {
        let mut integrand: [NodePoly; 3] = std::array::from_fn(|a| sums[k][a][0].clone());
        Strains::times_shear(
            p,
            &previous_sums[k],
            &strains.phi12,
            &strains.phi13,
            &mut integrand,
        );
        if k > 0 {
            Strains::times_shear(
                p,
                &previous_sums[k - 1],
                &direction.phi12,
                &direction.phi13,
                &mut integrand,
            );
        }
        displacements[k] = integrand.map(|e| integrate(p, &e));
    }
    let mut sums: [(NodeMatrix, [NodePoly; 3]); 3] =
        [0, 1, 2].map(|k| (sums[k].clone(), std::mem::take(&mut displacements[k])));
    sums[0].0 = add_matrices(p, &identity, &sums[0].0);
    // D²[v, v] = 2 × the second Taylor coefficient.
    let two = int(2);
    let (r2, u2) = &sums[2];
    let doubled_r: [[NodePoly; 3]; 3] = std::array::from_fn(|a| {
        std::array::from_fn(|b| r2[a][b].iter().map(|&c| p.scale(&two, c)).collect())
    });
    let doubled_u: [NodePoly; 3] =
        std::array::from_fn(|a| u2[a].iter().map(|&c| p.scale(&two, c)).collect());
    vec![
        flatten(p, &sums[0].0, &sums[0].1),
        flatten(p, &sums[1].0, &sums[1].1),
        flatten(p, &doubled_r, &doubled_u),
    ]
}
