//! The generic evaluator: the truncated Taylor series of the cross-section rotation and
//! the neutral-axis displacement (THEORY.md [3.19]–[3.30]), evaluated by plain loops over
//! the recursion, for any order `1..=MAX_ORDER` and any set of coordinates.
//!
//! It is the baseline that generated, specialised code is measured against. On the
//! unit-length beam, with the field polynomials `f(ξ) = Σ_{i ∈ f} q_i ψ_i(ξ)`,
//! `K = (K1, K2, K3)` and `φ = (0, φ12, φ13)`:
//!
//! ```text
//! R_0 = I,   R_j(ξ) = ∫_0^ξ R_{j−1}(s) K̃(s) ds                     [3.19]
//! u_j(ξ) = ∫_0^ξ (R_j(s) e1 + R_{j−1}(s) φ(s)) ds                   [3.29]–[3.30]
//! R^(m) = Σ_{j=0..m} R_j,   u^(m) = Σ_{j=1..m} u_j
//! ```
//!
//! Every `R_j`, `u_j` is a polynomial in `ξ`, kept as shifted-Chebyshev coefficients
//! ([`crate::kinematics::chebyshev`]): products and integrals are exact in that basis and
//! evaluation is stable. The Jacobian follows by forward differentiation of the same recursion,
//! `∂R_j = ∫ (∂R_{j−1} K̃ + R_{j−1} ∂K̃)`, `∂u_j = ∫ (∂R_j e1 + ∂R_{j−1} φ + R_{j−1} ∂φ)`.
//! The directional mode ([`GenericEvaluator::directional`]) runs the recursion on
//! second-order jets along a direction `v` instead, for the pose with its first and
//! second derivatives along `v`.
//! Fields without coordinates and structurally zero entries (e.g. the off-diagonal
//! entries of `R_0 = I`, or everything outside the bending plane of a planar model) are
//! skipped. All buffers are sized for the order at construction: evaluating a pose does
//! not allocate.

use std::cell::RefCell;
use std::fmt;

use nalgebra::{Matrix3, Vector3};

use kernels::field_index;

use crate::kinematics::chebyshev::basis_values;

use crate::{Coordinate, Kinematics, Path, Pose};

mod directional;
mod kernels;
mod pose;

/// The highest truncation order the generic evaluator supports.
pub const MAX_ORDER: usize = 64;

/// Why a [`GenericEvaluator`] could not be built.
#[derive(Debug, Clone, PartialEq)]
pub enum GenericError {
    /// The order is outside `1..=MAX_ORDER`.
    Order {
        /// The order requested.
        order: usize,
    },
    /// The model has no coordinates.
    NoCoordinates,
}

impl fmt::Display for GenericError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            GenericError::Order { order } => write!(
                f,
                "order {order} is out of range: the generic evaluator supports orders 1..={MAX_ORDER}"
            ),
            GenericError::NoCoordinates => f.write_str(
                "the model has no coordinates: the generic evaluator needs at least one",
            ),
        }
    }
}

impl std::error::Error for GenericError {}

/// The order-`m` kinematics of an arbitrary set of coordinates, by the recursion
/// `R_j = ∫ R_{j−1} K̃` [3.19] and `u_j = ∫ (R_j e1 + R_{j−1} φ)` [3.29]–[3.30] on
/// shifted-Chebyshev `ξ`-polynomials.
///
/// Only the previous term is kept, so memory is `O(n · m · d)` for `n` coordinates of
/// degree `≤ d`; with trial functions of degree `≤ d`, `R_j` has degree `j (d + 1)` and
/// `u_j` degree `j (d + 1) + 1`. The pose methods take `&mut self` for the scratch
/// buffers and never allocate.
#[derive(Clone)]
pub struct GenericEvaluator {
    order: usize,
    n: usize,
    /// Coefficients per field polynomial: `d + 1`.
    nk: usize,
    /// Coefficients of the longest `R_j` (`j = m`): `m nk + 1`.
    lr: usize,
    /// `true` for fields with at least one coordinate.
    active: [bool; 5],
    /// Field index of each coordinate.
    field_of: Vec<usize>,
    /// `ψ_i`, padded to `nk`, then `−ψ_i`: `2 n nk`.
    psi: Vec<f64>,
    /// Field polynomials for the current `q`, then their negatives: `10 nk`.
    fields: Vec<f64>,
    /// For each coordinate, its slot in the rotation-derivative buffers (curvature
    /// coordinates only; shear angles do not enter `R`).
    slot_of: Vec<Option<usize>>,
    /// `R_{j−1}` and `R_j`: 9 entries × `lr`, row-major.
    r_prev: Vec<f64>,
    r_cur: Vec<f64>,
    /// `∂R_{j−1}/∂q_i`, `∂R_j/∂q_i` per slot: `n_slots` × 9 × `lr`.
    dr_prev: Vec<f64>,
    dr_cur: Vec<f64>,
    /// Structural masks of the previous and current rotation derivatives, per slot.
    dr_mask_prev: Vec<u16>,
    dr_mask_cur: Vec<u16>,
    /// Scratch: an integrand (`lr` entries) and its integral (`lr + 1`).
    integrand: Vec<f64>,
    integral: Vec<f64>,
    /// `T_k(2ξ − 1)`, `k < lr + 1`.
    t: Vec<f64>,
    /// Directional mode: the field polynomials of the direction `v`, then their
    /// negatives: `10 nk`.
    fields_v: Vec<f64>,
    /// Directional mode: the jets `R_{j−1}^1, R_{j−1}^2` and `R_j^1, R_j^2`: 2 × 9 × `lr`
    /// each, `R^1` first.
    jet_prev: Vec<f64>,
    jet_cur: Vec<f64>,
    /// `(R_j(ξ), u_j(ξ))` for `j = 1..=m` at the last `ξ`.
    terms: Vec<(Matrix3<f64>, Vector3<f64>)>,
    term_magnitude: f64,
    /// Station mode ([`GenericEvaluator::stations`]): the Chebyshev coefficients of the
    /// sums over `j` (`lr + 1` each) of the 12 outputs (`R` row-major, then `u`) of every
    /// jet — the pose, the `n` Jacobian columns, `D[v]`, `½ D²[v, v]` — accumulated by one
    /// pass of the recursion; empty until first used.
    sums: Vec<f64>,
    accumulating: bool,
    /// Station mode with the Jacobian: its pass accumulates the pose's sums.
    jacobian_pass: bool,
    /// Station mode's Jacobian columns of the one pass (their values are not used).
    station_columns: (Vec<Matrix3<f64>>, Vec<Vector3<f64>>),
    /// Station mode's products: the values and directional outputs at the stations
    /// (outputs × stations), column-major, and the sums transposed (`len` × outputs).
    station_products: [Vec<f64>; 3],
}

/// The outputs of a jet in [`GenericEvaluator::stations`]: 9 rotation entries and 3
/// displacement entries.
const OUTPUTS: usize = 12;

/// `out[:, g] = Σ_k basis[g][k] transposed[k, :]` for every station `g` (`out` outputs ×
/// stations, `transposed` `len` × outputs, both column-major), a jet's 12 outputs at a
/// time in registers; in an AVX2 build (without FMA: the same operations, the same bits)
/// where the CPU has it.
fn station_product(transposed: &[f64], basis: &[f64], len: usize, outputs: usize, out: &mut [f64]) {
    #[cfg(target_arch = "x86_64")]
    {
        #[target_feature(enable = "avx2")]
        fn avx2(transposed: &[f64], basis: &[f64], len: usize, outputs: usize, out: &mut [f64]) {
            station_product_baseline(transposed, basis, len, outputs, out);
        }
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2 (checked above).
            return unsafe { avx2(transposed, basis, len, outputs, out) };
        }
    }
    station_product_baseline(transposed, basis, len, outputs, out);
}

#[inline(always)]
fn station_product_baseline(
    transposed: &[f64],
    basis: &[f64],
    len: usize,
    outputs: usize,
    out: &mut [f64],
) {
    for (column, station) in out.chunks_exact_mut(outputs).zip(basis.chunks_exact(len)) {
        for (block, jet) in column.chunks_exact_mut(OUTPUTS).enumerate() {
            let mut sums = [0.0; OUTPUTS];
            for (k, &b) in station.iter().enumerate() {
                let row = &transposed[k * outputs + block * OUTPUTS..][..OUTPUTS];
                for l in 0..OUTPUTS {
                    sums[l] += row[l] * b;
                }
            }
            jet.copy_from_slice(&sums);
        }
    }
}

/// Adds the coefficients `c` of output `entry` of jet `jet` into the sums (station mode).
pub(super) fn accumulate(sums: &mut [f64], len: usize, jet: usize, entry: usize, c: &[f64]) {
    let start = (jet * OUTPUTS + entry) * len;
    for (s, &x) in sums[start..start + c.len()].iter_mut().zip(c) {
        *s += x;
    }
}

impl fmt::Debug for GenericEvaluator {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("GenericEvaluator")
            .field("order", &self.order)
            .field("n_coordinates", &self.n)
            .field("degree", &(self.nk - 1))
            .finish_non_exhaustive()
    }
}

impl GenericEvaluator {
    /// An evaluator of order `order` for `coordinates` (any order of fields and modes;
    /// Jacobian columns follow the slice). Allocates every buffer for that order.
    ///
    /// # Errors
    /// [`GenericError::Order`] unless `1 ≤ order ≤ MAX_ORDER`;
    /// [`GenericError::NoCoordinates`] for an empty slice.
    pub fn new(coordinates: &[Coordinate], order: usize) -> Result<GenericEvaluator, GenericError> {
        if !(1..=MAX_ORDER).contains(&order) {
            return Err(GenericError::Order { order });
        }
        if coordinates.is_empty() {
            return Err(GenericError::NoCoordinates);
        }
        let n = coordinates.len();
        let nk = coordinates
            .iter()
            .map(|c| c.chebyshev.len())
            .max()
            .unwrap_or(1)
            .max(1);
        let lr = order * nk + 1;

        let mut active = [false; 5];
        let mut field_of = Vec::with_capacity(n);
        let mut psi = vec![0.0; 2 * n * nk];
        let mut slot_of = Vec::with_capacity(n);
        let mut n_slots = 0;
        for (i, c) in coordinates.iter().enumerate() {
            let f = field_index(c.field);
            active[f] = true;
            field_of.push(f);
            for (k, &v) in c.chebyshev.iter().enumerate() {
                psi[i * nk + k] = v;
                psi[(n + i) * nk + k] = -v;
            }
            if c.field.is_curvature() {
                slot_of.push(Some(n_slots));
                n_slots += 1;
            } else {
                slot_of.push(None);
            }
        }

        Ok(GenericEvaluator {
            order,
            n,
            nk,
            lr,
            active,
            field_of,
            psi,
            fields: vec![0.0; 10 * nk],
            slot_of,
            r_prev: vec![0.0; 9 * lr],
            r_cur: vec![0.0; 9 * lr],
            dr_prev: vec![0.0; n_slots * 9 * lr],
            dr_cur: vec![0.0; n_slots * 9 * lr],
            dr_mask_prev: vec![0; n_slots],
            dr_mask_cur: vec![0; n_slots],
            integrand: vec![0.0; lr],
            integral: vec![0.0; lr + 1],
            t: vec![0.0; lr + 1],
            fields_v: vec![0.0; 10 * nk],
            jet_prev: vec![0.0; 18 * lr],
            jet_cur: vec![0.0; 18 * lr],
            terms: vec![(Matrix3::zeros(), Vector3::zeros()); order],
            term_magnitude: 0.0,
            sums: Vec::new(),
            accumulating: false,
            jacobian_pass: false,
            station_columns: (Vec::new(), Vec::new()),
            station_products: Default::default(),
        })
    }

    /// Truncation order `m`.
    pub fn order(&self) -> usize {
        self.order
    }

    /// Number of generalised coordinates.
    pub fn n_coordinates(&self) -> usize {
        self.n
    }

    /// The pose `R^(m)(ξ) = Σ_{j≤m} R_j(ξ)`, `u^(m)(ξ) = Σ_{j≤m} u_j(ξ)` (THEORY.md
    /// [3.19], [3.29]–[3.30]). `ξ` is meant to lie in `[0, 1]`; outside it the
    /// polynomials are extrapolated.
    ///
    /// # Panics
    /// If `q.len()` differs from [`GenericEvaluator::n_coordinates`].
    pub fn pose(&mut self, xi: f64, q: &[f64]) -> Pose {
        self.run(xi, q, None)
    }

    /// The pose at `ξ` and its Jacobian columns `d_rotation[i] = ∂R^(m)/∂q_i`,
    /// `d_displacement[i] = ∂u^(m)/∂q_i`, by forward differentiation of the recursion:
    /// `∂R_j = ∫ (∂R_{j−1} K̃ + R_{j−1} ∂K̃)`, `∂u_j = ∫ (∂R_j e1 + ∂R_{j−1} φ + R_{j−1} ∂φ)`,
    /// with `∂K̃ = (ψ_i e_f)~` for a curvature coordinate and `∂φ = ψ_i e_f` for a shear
    /// angle.
    ///
    /// # Panics
    /// If `q`, `d_rotation` or `d_displacement` has a length other than
    /// [`GenericEvaluator::n_coordinates`].
    pub fn pose_with_jacobian(
        &mut self,
        xi: f64,
        q: &[f64],
        d_rotation: &mut [Matrix3<f64>],
        d_displacement: &mut [Vector3<f64>],
    ) -> Pose {
        assert_eq!(
            d_rotation.len(),
            self.n,
            "d_rotation has {} columns, the model has {} coordinates",
            d_rotation.len(),
            self.n
        );
        assert_eq!(
            d_displacement.len(),
            self.n,
            "d_displacement has {} columns, the model has {} coordinates",
            d_displacement.len(),
            self.n
        );
        self.run(xi, q, Some((d_rotation, d_displacement)))
    }

    /// At every station of a basis table (`basis`: `T_k(2ξ_g − 1)`, `k ≤ lr`, station
    /// after station, from [`GenericEvaluator::station_basis`]): the pose, its
    /// derivative along `v` and its second derivative `D²[v, v]` into `poses[g]`, as
    /// [`GenericEvaluator::directional`] gives them, and the Jacobian columns into
    /// `d_rotation[g n..(g + 1) n]`, `d_displacement[…]`, as
    /// [`GenericEvaluator::pose_with_jacobian`] does — from one pass of the recursion for
    /// all stations: the Chebyshev coefficients of each output's sum over `j` are
    /// accumulated once and evaluated at each station (about `12 (n + 3) (lr + 1)`
    /// multiplications a station, where one station costs a whole recursion otherwise).
    /// Agrees with the per-station calls to round-off (the sum is taken before the
    /// evaluation instead of after). With `d_rotation` and `d_displacement` empty, the
    /// poses alone, from the directional pass (what a polarisation direction needs): no
    /// Jacobian jets, one recursion instead of two.
    ///
    /// # Panics
    /// If the buffers' lengths do not match the stations and coordinates.
    pub fn stations(
        &mut self,
        basis: &[f64],
        q: &[f64],
        v: &[f64],
        poses: &mut [[Pose; 3]],
        d_rotation: &mut [Matrix3<f64>],
        d_displacement: &mut [Vector3<f64>],
    ) {
        let (n, len) = (self.n, self.lr + 1);
        let count = basis.len() / len;
        assert_eq!(basis.len(), count * len, "basis table of whole stations");
        assert_eq!(poses.len(), count, "one pose triple a station");
        let jacobian = !(d_rotation.is_empty() && d_displacement.is_empty());
        if jacobian {
            assert_eq!(d_rotation.len(), count * n, "n rotation columns a station");
            assert_eq!(
                d_displacement.len(),
                count * n,
                "n displacement columns a station"
            );
        }
        let jets = n + 3;
        self.sums.clear();
        self.sums.resize(jets * OUTPUTS * len, 0.0);
        self.accumulating = true;
        // The pose's sums from the Jacobian's pass, else from the directional pass.
        self.jacobian_pass = jacobian;
        if jacobian {
            let mut columns_r = std::mem::take(&mut self.station_columns.0);
            let mut columns_u = std::mem::take(&mut self.station_columns.1);
            columns_r.resize(n, Matrix3::zeros());
            columns_u.resize(n, Vector3::zeros());
            self.run(0.0, q, Some((&mut columns_r, &mut columns_u)));
            self.station_columns = (columns_r, columns_u);
        }
        self.directional(0.0, q, v);
        self.accumulating = false;
        // Every needed output at every station as one product: the sums (a row of `len`
        // Chebyshev coefficients an output) times the basis table (a column a station),
        // into the evaluator's buffers (matrixmultiply would allocate its packing buffers
        // at every call): the sums transposed once, then each station's column as `len`
        // contiguous multiply-adds over the outputs.
        let [values, directional, transposed] = &mut self.station_products;
        let mut product = |jets: std::ops::Range<usize>, out: &mut Vec<f64>| {
            let outputs = jets.len() * OUTPUTS;
            let sums = &self.sums[jets.start * OUTPUTS * len..jets.end * OUTPUTS * len];
            transposed.resize(outputs * len, 0.0);
            for (o, row) in sums.chunks_exact(len).enumerate() {
                for (k, &x) in row.iter().enumerate() {
                    transposed[k * outputs + o] = x;
                }
            }
            out.resize(outputs * count, 0.0);
            station_product(transposed, basis, len, outputs, out);
        };
        // The pose and the Jacobian columns (jets 0..=n), the rate and D² (n + 1, n + 2).
        product(0..if jacobian { n + 1 } else { 1 }, values);
        product(n + 1..n + 3, directional);
        let values = nalgebra::DMatrixView::from_slice(values, values.len() / count.max(1), count);
        let directional =
            nalgebra::DMatrixView::from_slice(directional, directional.len() / count.max(1), count);
        let pose_of = |column: &[f64]| Pose {
            rotation: Matrix3::from_fn(|a, b| column[3 * a + b]),
            displacement: Vector3::from_fn(|a, _| column[9 + a]),
        };
        for (g, (at, along)) in values
            .column_iter()
            .zip(directional.column_iter())
            .enumerate()
        {
            let (at, along) = (at.as_slice(), along.as_slice());
            let mut pose = pose_of(&at[..OUTPUTS]);
            pose.rotation += Matrix3::identity();
            let rate = pose_of(&along[..OUTPUTS]);
            let mut convective = pose_of(&along[OUTPUTS..]);
            convective.rotation *= 2.0;
            convective.displacement *= 2.0;
            poses[g] = [pose, rate, convective];
            if !jacobian {
                continue;
            }
            for i in 0..n {
                let column = pose_of(&at[(1 + i) * OUTPUTS..(2 + i) * OUTPUTS]);
                d_rotation[g * n + i] = column.rotation;
                d_displacement[g * n + i] = column.displacement;
            }
        }
    }

    /// The basis table of [`GenericEvaluator::stations`] for the stations `xis`.
    pub fn station_basis(&self, xis: &[f64]) -> Vec<f64> {
        let len = self.lr + 1;
        let mut basis = vec![0.0; xis.len() * len];
        for (&xi, t) in xis.iter().zip(basis.chunks_exact_mut(len)) {
            basis_values(xi, t);
        }
        basis
    }

    /// After a pose call, the terms `(R_j(ξ), u_j(ξ))` for `j = 1..=m` at the last `ξ`
    /// (entry `j − 1` is order `j`; `R_0 = I`, `u_0 = 0` are omitted). The norm of the
    /// last term is an a-posteriori estimate of the truncation error.
    pub fn terms(&self) -> &[(Matrix3<f64>, Vector3<f64>)] {
        &self.terms
    }

    /// After a pose call, `Σ_{j=0..m} (max |R_j(ξ)| + max |u_j(ξ)|)` (largest absolute
    /// entries) at the last `ξ`: the scale of the rounding error of the partial sums.
    pub fn term_magnitude(&self) -> f64 {
        self.term_magnitude
    }
}

/// The generic evaluator behind the [`Kinematics`] trait ([`Path::Generic`]). Interior
/// mutability (a `RefCell` around the scratch buffers) lets the `&self` methods work;
/// it is therefore not `Sync`, and a call from inside another call on the same value
/// panics (which cannot happen through the trait alone).
#[derive(Debug)]
pub struct GenericKinematics {
    evaluator: RefCell<GenericEvaluator>,
    order: usize,
    n: usize,
    /// The stations of the last `stations_at` and their basis table.
    station_basis: RefCell<(Vec<f64>, Vec<f64>)>,
}

impl GenericKinematics {
    /// The generic kinematics of `coordinates` at `order`.
    ///
    /// # Errors
    /// As [`GenericEvaluator::new`].
    pub fn new(coordinates: &[Coordinate], order: usize) -> Result<Self, GenericError> {
        let evaluator = GenericEvaluator::new(coordinates, order)?;
        Ok(GenericKinematics {
            order,
            n: evaluator.n_coordinates(),
            evaluator: RefCell::new(evaluator),
            station_basis: RefCell::new((Vec::new(), Vec::new())),
        })
    }
}

impl Kinematics for GenericKinematics {
    fn order(&self) -> usize {
        self.order
    }

    fn path(&self) -> Path {
        Path::Generic
    }

    fn n_coordinates(&self) -> usize {
        self.n
    }

    fn tip(&self, q: &[f64]) -> Pose {
        self.evaluator.borrow_mut().pose(1.0, q)
    }

    fn at(&self, xi: f64, q: &[f64]) -> Pose {
        self.evaluator.borrow_mut().pose(xi, q)
    }

    fn tip_jacobian(
        &self,
        q: &[f64],
        d_rotation: &mut [Matrix3<f64>],
        d_displacement: &mut [Vector3<f64>],
    ) -> Pose {
        self.evaluator
            .borrow_mut()
            .pose_with_jacobian(1.0, q, d_rotation, d_displacement)
    }

    fn jacobian_at(
        &self,
        xi: f64,
        q: &[f64],
        d_rotation: &mut [Matrix3<f64>],
        d_displacement: &mut [Vector3<f64>],
    ) -> Pose {
        self.evaluator
            .borrow_mut()
            .pose_with_jacobian(xi, q, d_rotation, d_displacement)
    }

    fn directional_at(&self, xi: f64, q: &[f64], v: &[f64]) -> Option<[Pose; 3]> {
        Some(self.evaluator.borrow_mut().directional(xi, q, v))
    }

    /// One recursion for every station ([`GenericEvaluator::stations`]), with the basis
    /// table of the last `xis` kept.
    fn stations_at(
        &self,
        xis: &[f64],
        q: &[f64],
        v: &[f64],
        poses: &mut [[Pose; 3]],
        d_rotation: &mut [Matrix3<f64>],
        d_displacement: &mut [Vector3<f64>],
    ) -> bool {
        let mut evaluator = self.evaluator.borrow_mut();
        let mut table = self.station_basis.borrow_mut();
        if table.0 != xis {
            *table = (xis.to_vec(), evaluator.station_basis(xis));
        }
        evaluator.stations(&table.1, q, v, poses, d_rotation, d_displacement);
        true
    }
}

#[cfg(test)]
mod tests;
