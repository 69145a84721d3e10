//! The two emission strategies, as straight-line programs:
//! - `expanded`: the monomials in `q` with their exact coefficients;
//! - `recursive`: the recursion `R_ekj = ∫ R_ek(j−1) K̃` unrolled on shifted-Chebyshev
//!   coefficient arrays formed from `q` at run time.

use rustc_hash::FxHashMap as HashMap;

use num_traits::{Signed, Zero};
use ritz::Field;

use crate::program::{NodeId, Program};
use crate::qpoly::{Monomial, QMat3, QPoly, QVec3};
use crate::rational::{Rational, int, ratio};
use crate::series::{CoordinateSpec, Series};
use crate::xipoly::XiPoly;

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

/// `T_k(2ξ − 1)` as nodes, by `T_{k+1} = 2x T_k − T_{k−1}`, extended on demand.
struct ChebyshevValues {
    x: NodeId,
    values: Vec<NodeId>,
}

impl ChebyshevValues {
    fn new(p: &mut Program) -> ChebyshevValues {
        let xi = p.xi();
        let two_xi = p.scale(&int(2), xi);
        let one = p.constant(int(1));
        let x = p.sub(two_xi, one);
        ChebyshevValues {
            x,
            values: vec![one, x],
        }
    }

    fn get(&mut self, p: &mut Program, k: usize) -> NodeId {
        while self.values.len() <= k {
            let n = self.values.len();
            let two_x = p.scale(&int(2), self.x);
            let a = p.mul(two_x, self.values[n - 1]);
            let t = p.sub(a, self.values[n - 2]);
            self.values.push(t);
        }
        self.values[k]
    }
}

/// Evaluates coefficient arrays at the station: `Σ_k c_k T_k` (at the tip `Σ_k c_k`).
struct Evaluator {
    station: Station,
    chebyshev: Option<ChebyshevValues>,
    powers: Vec<NodeId>,
    exact_cache: HashMap<XiPoly, NodeId>,
}

impl Evaluator {
    fn new(p: &mut Program, station: Station) -> Evaluator {
        let chebyshev = (station == Station::General).then(|| ChebyshevValues::new(p));
        Evaluator {
            station,
            chebyshev,
            powers: Vec::new(),
            exact_cache: HashMap::default(),
        }
    }

    /// Value of node-coefficient array `c` at the station.
    fn nodes(&mut self, p: &mut Program, c: &[NodeId]) -> NodeId {
        let mut terms = Vec::with_capacity(c.len());
        for (k, &ck) in c.iter().enumerate() {
            if p.is_zero(ck) {
                continue;
            }
            let term = match (&mut self.chebyshev, self.station) {
                (Some(t), Station::General) => {
                    let tk = t.get(p, k);
                    p.mul(ck, tk)
                }
                _ => ck,
            };
            terms.push(term);
        }
        p.sum(&terms)
    }

    /// Value of the exact polynomial `c(ξ)` at the station, as a node.
    fn exact(&mut self, p: &mut Program, c: &XiPoly) -> NodeId {
        if let Some(&id) = self.exact_cache.get(c) {
            return id;
        }
        let id = self.exact_uncached(p, c);
        self.exact_cache.insert(c.clone(), id);
        id
    }

    fn exact_uncached(&mut self, p: &mut Program, c: &XiPoly) -> NodeId {
        match self.station {
            Station::Tip => p.constant(c.at_tip()),
            Station::General => {
                // The form with the smaller rounding bound on [0, 1]: power form when
                // Σ|a_k| ≤ Σ|b_k| (no cancellation to fear, e.g. ξ^j/j!), else Chebyshev.
                let b = c.to_chebyshev();
                let magnitude = |v: &[Rational]| v.iter().map(|x| x.abs()).sum::<Rational>();
                if magnitude(c.coeffs()) <= magnitude(&b) {
                    let mut terms = Vec::new();
                    for (k, a) in c.coeffs().iter().enumerate() {
                        if a.is_zero() {
                            continue;
                        }
                        let power = self.power(p, k);
                        terms.push(p.scale(a, power));
                    }
                    p.sum(&terms)
                } else {
                    let nodes: Vec<NodeId> = b.into_iter().map(|a| p.constant(a)).collect();
                    self.nodes(p, &nodes)
                }
            }
        }
    }

    /// `ξ^k` as a node, `ξ^k = ξ^(k−1) · ξ` (shared).
    fn power(&mut self, p: &mut Program, k: usize) -> NodeId {
        if self.powers.is_empty() {
            let one = p.constant(int(1));
            self.powers.push(one);
        }
        while self.powers.len() <= k {
            let xi = p.xi();
            let last = *self.powers.last().expect("ξ^0 is present");
            let next = p.mul(last, xi);
            self.powers.push(next);
        }
        self.powers[k]
    }
}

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

/// A `ξ`-polynomial whose shifted-Chebyshev coefficients are nodes.
pub type NodePoly = Vec<NodeId>;

/// A 3×3 matrix of [`NodePoly`].
type NodeMatrix = [[NodePoly; 3]; 3];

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

/// `Ψ = ∫_0^ξ ψ` of a coordinate's trial function, in the scaled shifted-Chebyshev form
/// of `add_product`.
fn scaled_integral(p: &mut Program, coordinate: &CoordinateSpec) -> NodePoly {
    coordinate
        .trial
        .integral()
        .to_chebyshev()
        .into_iter()
        .enumerate()
        .map(|(k, a)| p.constant(if k == 0 { a } else { a * ratio(1, 2) }))
        .collect()
}

/// `Ψ ẽ_f M`: rows `f+1` and `f+2` of `ẽ_f M` are `−M_(f+2)` and `M_(f+1)`, row `f` zero.
fn times_axis(p: &mut Program, m: &NodeMatrix, f: usize, psi: &[NodeId]) -> NodeMatrix {
    let (g, h) = ((f + 1) % 3, (f + 2) % 3);
    let mut out: NodeMatrix = Default::default();
    for b in 0..3 {
        add_product(p, &mut out[g][b], &m[h][b], psi, true);
        add_product(p, &mut out[h][b], &m[g][b], psi, false);
    }
    out
}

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

/// The 12 coefficient arrays of a pose, rotation row-major first, trailing zeros dropped.
fn flatten(
    p: &Program,
    rotation: &[[NodePoly; 3]; 3],
    displacement: &[NodePoly; 3],
) -> [NodePoly; 12] {
    std::array::from_fn(|k| {
        let mut poly = if k < 9 {
            rotation[k / 3][k % 3].clone()
        } else {
            displacement[k - 9].clone()
        };
        while poly.last().is_some_and(|&id| p.is_zero(id)) {
            poly.pop();
        }
        poly
    })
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

/// Trial functions in the scaled shifted-Chebyshev form used by `add_product`:
/// `a'_0 = a_0`, `a'_k = a_k / 2`, so that a product needs one multiplication per pair.
fn scaled_trials(coordinates: &[CoordinateSpec]) -> Vec<Vec<Rational>> {
    coordinates
        .iter()
        .map(|c| {
            c.trial
                .to_chebyshev()
                .into_iter()
                .enumerate()
                .map(|(k, a)| if k == 0 { a } else { a * ratio(1, 2) })
                .collect()
        })
        .collect()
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

/// `K` (scaled coefficient arrays, empty when the field is inactive) and `φ`.
struct Strains {
    curvature: [NodePoly; 3],
    phi12: NodePoly,
    phi13: NodePoly,
}

impl Strains {
    /// The strain coefficient arrays `Σ_i a'_i q_(offset+i)` of each field.
    fn from_inputs(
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
    fn times_skew(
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
    fn times_shear(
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
    fn rotation_step(&self, p: &mut Program, previous: &[[NodePoly; 3]; 3]) -> [[NodePoly; 3]; 3] {
        let product = Self::times_skew(p, previous, &self.curvature);
        product.map(|row| row.map(|e| integrate(p, &e)))
    }

    /// `∂R_j = ∫ (∂R_{j−1} K̃ + R_{j−1} ∂K̃)` for a coordinate of `field` whose scaled
    /// trial function is `d_strain`.
    fn rotation_derivative_step(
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
    fn displacement(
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
    fn step(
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

/// `acc ± a · k'`, where `k'` is in the scaled form (`k'_0 = k_0`, `k'_j = k_j/2`):
/// `T_i T_0 = T_i` and `T_i T_j = (T_{i+j} + T_{|i−j|})/2`.
fn add_product(p: &mut Program, acc: &mut NodePoly, a: &[NodeId], k: &[NodeId], negative: bool) {
    if a.iter().all(|&x| p.is_zero(x)) || k.iter().all(|&x| p.is_zero(x)) {
        return;
    }
    let len = a.len() + k.len() - 1;
    if acc.len() < len {
        acc.resize(len, p.zero());
    }
    let accumulate = |p: &mut Program, acc: &mut NodePoly, index: usize, term: NodeId| {
        acc[index] = if negative {
            p.sub(acc[index], term)
        } else {
            p.add(acc[index], term)
        };
    };
    for (i, &ai) in a.iter().enumerate() {
        if p.is_zero(ai) {
            continue;
        }
        for (j, &kj) in k.iter().enumerate() {
            if p.is_zero(kj) {
                continue;
            }
            let term = p.mul(ai, kj);
            accumulate(p, acc, i + j, term);
            if j > 0 {
                accumulate(p, acc, i.abs_diff(j), term);
            }
        }
    }
}

/// `∫_0^ξ` in the shifted-Chebyshev basis: `b_1 = c_0/2 − c_2/4`,
/// `b_k = (c_{k−1} − c_{k+1})/(4k)`, `b_0 = −Σ_{k≥1} (−1)^k b_k` (zero at the root).
fn integrate(p: &mut Program, c: &[NodeId]) -> NodePoly {
    if c.iter().all(|&x| p.is_zero(x)) {
        return NodePoly::new();
    }
    let n = c.len();
    let zero = p.zero();
    let get = |k: usize| if k < n { c[k] } else { zero };
    let mut b = vec![zero; n + 1];
    for (k, slot) in b.iter_mut().enumerate().skip(1) {
        *slot = if k == 1 {
            let half = p.scale(&ratio(1, 2), get(0));
            let quarter = p.scale(&ratio(1, 4), get(2));
            p.sub(half, quarter)
        } else {
            let difference = p.sub(get(k - 1), get(k + 1));
            p.scale(&ratio(1, 4 * k as i64), difference)
        };
    }
    let mut root = zero;
    for (k, &bk) in b.iter().enumerate().skip(1) {
        root = if k % 2 == 0 {
            p.sub(root, bk)
        } else {
            p.add(root, bk)
        };
    }
    // b_0 = −Σ (−1)^k b_k = Σ_{odd} b_k − Σ_{even} b_k.
    b[0] = root;
    b
}

fn add_polys(p: &mut Program, a: &[NodeId], b: &[NodeId]) -> NodePoly {
    let zero = p.zero();
    (0..a.len().max(b.len()))
        .map(|k| p.add(*a.get(k).unwrap_or(&zero), *b.get(k).unwrap_or(&zero)))
        .collect()
}

fn add_matrices(
    p: &mut Program,
    a: &[[NodePoly; 3]; 3],
    b: &[[NodePoly; 3]; 3],
) -> [[NodePoly; 3]; 3] {
    std::array::from_fn(|r| std::array::from_fn(|c| add_polys(p, &a[r][c], &b[r][c])))
}

fn sum_matrices(p: &mut Program, terms: &[[[NodePoly; 3]; 3]]) -> [[NodePoly; 3]; 3] {
    let mut sum: [[NodePoly; 3]; 3] = Default::default();
    for term in terms {
        for a in 0..3 {
            for c in 0..3 {
                sum[a][c] = add_polys(p, &sum[a][c], &term[a][c]);
            }
        }
    }
    sum
}
