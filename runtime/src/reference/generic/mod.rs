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
//! ([`crate::kinematics::chebyshev`]): products and integrals are exact in that basis and evaluation
//! is stable. The Jacobian follows by forward differentiation of the same recursion,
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

use crate::kinematics::chebyshev::{add_product, basis_values, integrate};
use crate::{Coordinate, Field, Kinematics, Path, Pose};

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

/// Jacobian columns `(∂R/∂q_i, ∂u/∂q_i)` being filled.
type Columns<'a> = (&'a mut [Matrix3<f64>], &'a mut [Vector3<f64>]);

/// Index of a field in [`Field::ALL`] (`K1 = 0, …, Phi13 = 4`).
fn field_index(field: Field) -> usize {
    match field {
        Field::K1 => 0,
        Field::K2 => 1,
        Field::K3 => 2,
        Field::Phi12 => 3,
        Field::Phi13 => 4,
    }
}

/// The two terms of column `b` of `R K̃`: row `a` of `R K̃` is `r_a × K`, so
/// `(R K̃)_{ab} = R_{a,b+1} K_{b+2} − R_{a,b+2} K_{b+1}` (indices mod 3).
/// Each term is `(c, k, negative)`: `± R_{ac} K_k`.
const CROSS_TERMS: [[(usize, usize, bool); 2]; 3] = [
    [(1, 2, false), (2, 1, true)],
    [(2, 0, false), (0, 2, true)],
    [(0, 1, false), (1, 0, true)],
];

/// Bit of entry `(a, b)` in a 3 × 3 structural mask.
const fn bit(a: usize, b: usize) -> u16 {
    1 << (3 * a + b)
}

/// The identity's structural mask.
const IDENTITY_MASK: u16 = bit(0, 0) | bit(1, 1) | bit(2, 2);

/// `Σ_k c[k] t[k]`: a polynomial's value from precomputed `T_k(2ξ − 1)`.
fn dot(c: &[f64], t: &[f64]) -> f64 {
    c.iter().zip(t).map(|(c, t)| c * t).sum()
}

/// Entry `(a, c)` of a 3 × 3 matrix of polynomials stored row-major with stride `lr`:
/// its first `len` coefficients.
fn entry(buf: &[f64], lr: usize, a: usize, c: usize, len: usize) -> &[f64] {
    let s = (3 * a + c) * lr;
    &buf[s..s + len]
}

/// `out += k · r` for a short field polynomial `k` and a long recursion term `r`.
fn mul_add(k: &[f64], r: &[f64], out: &mut [f64]) {
    add_product(k, r, out);
}

/// Largest absolute entry of a slice.
fn max_abs<'a>(values: impl IntoIterator<Item = &'a f64>) -> f64 {
    values.into_iter().fold(0.0, |m, v| m.max(v.abs()))
}

/// `fields[f] = Σ_{i ∈ f} x_i ψ_i` for the five fields, then their negatives
/// (`10 nk` entries).
fn field_polynomials(x: &[f64], field_of: &[usize], psi: &[f64], nk: usize, fields: &mut [f64]) {
    fields.fill(0.0);
    for (i, &xi) in x.iter().enumerate() {
        let f = field_of[i];
        let psi = &psi[i * nk..(i + 1) * nk];
        for (o, &p) in fields[f * nk..(f + 1) * nk].iter_mut().zip(psi) {
            *o += xi * p;
        }
    }
    let (pos, neg) = fields.split_at_mut(5 * nk);
    for (o, &p) in neg.iter_mut().zip(pos.iter()) {
        *o = -p;
    }
}

/// Polynomial lengths of step `j` of the recursion.
#[derive(Clone, Copy)]
struct Step {
    /// Coefficients per field polynomial.
    nk: usize,
    /// Stride of a matrix entry in the rotation buffers.
    lr: usize,
    /// Coefficients of `R_{j−1}`: `(j − 1) nk + 1`.
    len_prev: usize,
    /// Coefficients of `R_{j−1} K̃`: `j nk`.
    len_prod: usize,
    /// Coefficients of `R_j`: `j nk + 1`.
    len_cur: usize,
}

impl Step {
    fn new(j: usize, nk: usize, lr: usize) -> Step {
        Step {
            nk,
            lr,
            len_prev: (j - 1) * nk + 1,
            len_prod: j * nk,
            len_cur: j * nk + 1,
        }
    }

    /// Field polynomial `k` (or its negative) of a `10 nk` field buffer.
    fn field(self, fields: &[f64], k: usize, negative: bool) -> &[f64] {
        let s = if negative { 5 + k } else { k };
        &fields[s * self.nk..(s + 1) * self.nk]
    }
}

/// One product of a recursion step: a previous rotation term (9 entries × `lr`,
/// row-major), its structural mask, and the field polynomials it multiplies
/// (`10 nk`, as [`field_polynomials`] writes them).
#[derive(Clone, Copy)]
struct Source<'a> {
    r: &'a [f64],
    mask: u16,
    fields: &'a [f64],
}

/// `R = ∫ Σ_s R_s K̃_s` over the sources, entry by entry into `out` (9 × `lr`); returns
/// its value at the `ξ` of `t` and its structural mask. Entries outside the mask are
/// left stale and are zero in the returned matrix.
fn rotation_step(
    step: Step,
    active: [bool; 5],
    sources: &[Source<'_>],
    t: &[f64],
    integrand: &mut [f64],
    out: &mut [f64],
) -> (Matrix3<f64>, u16) {
    let mut value = Matrix3::zeros();
    let mut mask = 0u16;
    for a in 0..3 {
        for b in 0..3 {
            let prod = &mut integrand[..step.len_prod];
            prod.fill(0.0);
            let mut any = false;
            for source in sources {
                for &(c, k, negative) in &CROSS_TERMS[b] {
                    if active[k] && source.mask & bit(a, c) != 0 {
                        mul_add(
                            step.field(source.fields, k, negative),
                            entry(source.r, step.lr, a, c, step.len_prev),
                            prod,
                        );
                        any = true;
                    }
                }
            }
            if any {
                let s = (3 * a + b) * step.lr;
                let out = &mut out[s..s + step.len_cur];
                integrate(prod, out);
                value[(a, b)] = dot(out, t);
                mask |= bit(a, b);
            }
        }
    }
    (value, mask)
}

/// `u = ∫ (R e1 + Σ_s R_s φ_s)` at the `ξ` of `t`, for the new rotation term `r`
/// (mask `r_mask`) and the sources' shear angles `φ_s = (0, φ12, φ13)`.
#[allow(clippy::too_many_arguments)]
fn displacement_step(
    step: Step,
    active: [bool; 5],
    r: &[f64],
    r_mask: u16,
    sources: &[Source<'_>],
    t: &[f64],
    integrand: &mut [f64],
    integral: &mut [f64],
) -> Vector3<f64> {
    let mut value = Vector3::zeros();
    for a in 0..3 {
        let sum = &mut integrand[..step.len_cur];
        sum.fill(0.0);
        let mut any = false;
        if r_mask & bit(a, 0) != 0 {
            sum.copy_from_slice(entry(r, step.lr, a, 0, step.len_cur));
            any = true;
        }
        for source in sources {
            for c in 1..3 {
                if active[2 + c] && source.mask & bit(a, c) != 0 {
                    mul_add(
                        step.field(source.fields, 2 + c, false),
                        entry(source.r, step.lr, a, c, step.len_prev),
                        &mut sum[..step.len_prod],
                    );
                    any = true;
                }
            }
        }
        if any {
            let out = &mut integral[..step.len_cur + 1];
            integrate(sum, out);
            value[a] = dot(out, t);
        }
    }
    value
}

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

    /// Directional mode: at `ξ`, the pose of the order-`m` series, its derivative along
    /// `v`, `D[v] = Σ_i v_i ∂/∂q_i`, and its second derivative `D²[v, v]`, as
    /// `[pose, D[v] pose, D²[v, v] pose]` (rotation and displacement in each). All three
    /// are exact for the truncated series (no finite differences). For `v = q̇` they are
    /// `(R, u)`, `(Ṙ, u̇)` and the convective part `(J̇ q̇)` of the second time derivative.
    ///
    /// Along the line `q + t v` the fields are `K(t) = K(q) + t K(v)`,
    /// `φ(t) = φ(q) + t φ(v)`, so each term is a polynomial in `t`; the recursion runs
    /// on its second-order jets `R_j = R_j^0 + t R_j^1 + t² R_j^2 + O(t³)` (likewise
    /// `u_j`), with `K̃ = K̃(q)`, `K̃_v = K̃(v)`, `φ = φ(q)`, `φ_v = φ(v)`:
    ///
    /// ```text
    /// R_0^0 = I,   R_0^1 = R_0^2 = 0
    /// R_j^0 = ∫ R_{j−1}^0 K̃
    /// R_j^1 = ∫ (R_{j−1}^1 K̃ + R_{j−1}^0 K̃_v)
    /// R_j^2 = ∫ (R_{j−1}^2 K̃ + R_{j−1}^1 K̃_v)
    /// u_j^k = ∫ (R_j^k e1 + R_{j−1}^k φ + R_{j−1}^{k−1} φ_v)     (last term for k ≥ 1)
    /// pose = (Σ_j R_j^0, Σ_j u_j^0),   D[v] = (Σ_j R_j^1, Σ_j u_j^1),
    /// D²[v, v] = 2 (Σ_j R_j^2, Σ_j u_j^2)
    /// ```
    ///
    /// The pose is bit-for-bit that of [`GenericEvaluator::pose`], and [`terms`] and
    /// [`term_magnitude`] describe it afterwards. The jet buffers are allocated in
    /// [`GenericEvaluator::new`]: this does not allocate. A step has five polynomial
    /// products per matrix entry where the pose has one, so the call costs about 4–6
    /// pose evaluations, independently of the number of coordinates `n` (the Jacobian
    /// costs about `n`).
    ///
    /// [`terms`]: GenericEvaluator::terms
    /// [`term_magnitude`]: GenericEvaluator::term_magnitude
    ///
    /// # Panics
    /// If `q` or `v` has a length other than [`GenericEvaluator::n_coordinates`].
    pub fn directional(&mut self, xi: f64, q: &[f64], v: &[f64]) -> [Pose; 3] {
        assert_eq!(
            q.len(),
            self.n,
            "q has {} entries, the model has {} coordinates",
            q.len(),
            self.n
        );
        assert_eq!(
            v.len(),
            self.n,
            "v has {} entries, the model has {} coordinates",
            v.len(),
            self.n
        );
        let (nk, lr) = (self.nk, self.lr);
        let active = self.active;

        field_polynomials(q, &self.field_of, &self.psi, nk, &mut self.fields);
        field_polynomials(v, &self.field_of, &self.psi, nk, &mut self.fields_v);
        basis_values(xi, &mut self.t);

        // R_0^0 = I; R_0^1 = R_0^2 = 0 (empty masks: their stale entries are never read).
        for a in 0..3 {
            self.r_prev[(4 * a) * lr] = 1.0;
        }
        let mut masks_prev = [IDENTITY_MASK, 0, 0];

        let mut rotation = [Matrix3::identity(), Matrix3::zeros(), Matrix3::zeros()];
        let mut displacement = [Vector3::zeros(); 3];
        let mut magnitude = 1.0;

        for j in 1..=self.order {
            let step = Step::new(j, nk, lr);
            let t = &self.t[..step.len_cur + 1];
            let (fields, fields_v) = (&self.fields[..], &self.fields_v[..]);
            let (r1_prev, r2_prev) = self.jet_prev.split_at(9 * lr);
            let (r1_cur, r2_cur) = self.jet_cur.split_at_mut(9 * lr);
            let source = |r, mask, fields| Source { r, mask, fields };
            let r0_prev = &self.r_prev[..];
            // The products of R_j^k, k = 0, 1, 2: the same for u_j^k.
            let s0 = [source(r0_prev, masks_prev[0], fields)];
            let s1 = [
                source(r1_prev, masks_prev[1], fields),
                source(r0_prev, masks_prev[0], fields_v),
            ];
            let s2 = [
                source(r2_prev, masks_prev[2], fields),
                source(r1_prev, masks_prev[1], fields_v),
            ];
            let mut masks_cur = [0u16; 3];
            let mut u_j = [Vector3::zeros(); 3];
            let mut r_j = [Matrix3::zeros(); 3];
            for (k, (sources, out)) in [
                (&s0[..], &mut self.r_cur[..]),
                (&s1[..], r1_cur),
                (&s2[..], r2_cur),
            ]
            .into_iter()
            .enumerate()
            {
                let (r, mask) = rotation_step(step, active, sources, t, &mut self.integrand, out);
                u_j[k] = displacement_step(
                    step,
                    active,
                    out,
                    mask,
                    sources,
                    t,
                    &mut self.integrand,
                    &mut self.integral,
                );
                r_j[k] = r;
                masks_cur[k] = mask;
            }
            for k in 0..3 {
                rotation[k] += r_j[k];
                displacement[k] += u_j[k];
            }
            magnitude += max_abs(r_j[0].iter()) + max_abs(u_j[0].iter());
            self.terms[j - 1] = (r_j[0], u_j[0]);
            std::mem::swap(&mut self.r_prev, &mut self.r_cur);
            std::mem::swap(&mut self.jet_prev, &mut self.jet_cur);
            masks_prev = masks_cur;
        }
        self.term_magnitude = magnitude;

        [
            Pose {
                rotation: rotation[0],
                displacement: displacement[0],
            },
            Pose {
                rotation: rotation[1],
                displacement: displacement[1],
            },
            Pose {
                rotation: 2.0 * rotation[2],
                displacement: 2.0 * displacement[2],
            },
        ]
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

    /// The recursion, with the Jacobian when `jacobian` is given.
    fn run(&mut self, xi: f64, q: &[f64], mut jacobian: Option<Columns<'_>>) -> Pose {
        assert_eq!(
            q.len(),
            self.n,
            "q has {} entries, the model has {} coordinates",
            q.len(),
            self.n
        );
        let (nk, lr, n) = (self.nk, self.lr, self.n);
        let active = self.active;

        // Field polynomials f = Σ q_i ψ_i and their negatives.
        field_polynomials(q, &self.field_of, &self.psi, nk, &mut self.fields);

        basis_values(xi, &mut self.t);

        // R_0 = I as constant polynomials; ∂R_0 = 0. Entries outside a structural mask
        // are never read, so stale coefficients there do no harm.
        for a in 0..3 {
            self.r_prev[(4 * a) * lr] = 1.0;
        }
        let mut r_mask_prev = IDENTITY_MASK;
        if let Some((d_rotation, d_displacement)) = jacobian.as_mut() {
            d_rotation.fill(Matrix3::zeros());
            d_displacement.fill(Vector3::zeros());
            self.dr_mask_prev.fill(0);
        }

        let mut rotation = Matrix3::identity();
        let mut displacement = Vector3::zeros();
        let mut magnitude = 1.0;

        for j in 1..=self.order {
            let len_prev = (j - 1) * nk + 1;
            let len_prod = j * nk;
            let len_cur = j * nk + 1;
            let t = &self.t[..len_cur + 1];
            let fields = &self.fields;
            let kpoly = |k: usize, negative: bool| {
                let s = if negative { 5 + k } else { k };
                &fields[s * nk..(s + 1) * nk]
            };
            let integrand = &mut self.integrand;
            let integral = &mut self.integral;

            // R_j = ∫ R_{j−1} K̃.
            let mut r_j = Matrix3::zeros();
            let mut r_mask_cur = 0u16;
            for a in 0..3 {
                for b in 0..3 {
                    let prod = &mut integrand[..len_prod];
                    prod.fill(0.0);
                    let mut any = false;
                    for &(c, k, negative) in &CROSS_TERMS[b] {
                        if active[k] && r_mask_prev & bit(a, c) != 0 {
                            mul_add(
                                kpoly(k, negative),
                                entry(&self.r_prev, lr, a, c, len_prev),
                                prod,
                            );
                            any = true;
                        }
                    }
                    if any {
                        let s = (3 * a + b) * lr;
                        let out = &mut self.r_cur[s..s + len_cur];
                        integrate(prod, out);
                        r_j[(a, b)] = dot(out, t);
                        r_mask_cur |= bit(a, b);
                    }
                }
            }

            // u_j = ∫ (R_j e1 + R_{j−1} φ).
            let mut u_j = Vector3::zeros();
            for a in 0..3 {
                let sum = &mut integrand[..len_cur];
                sum.fill(0.0);
                let mut any = false;
                if r_mask_cur & bit(a, 0) != 0 {
                    sum.copy_from_slice(entry(&self.r_cur, lr, a, 0, len_cur));
                    any = true;
                }
                for c in 1..3 {
                    if active[2 + c] && r_mask_prev & bit(a, c) != 0 {
                        mul_add(
                            kpoly(2 + c, false),
                            entry(&self.r_prev, lr, a, c, len_prev),
                            &mut sum[..len_prod],
                        );
                        any = true;
                    }
                }
                if any {
                    let out = &mut integral[..len_cur + 1];
                    integrate(sum, out);
                    u_j[a] = dot(out, t);
                }
            }

            // Jacobian columns.
            if let Some((d_rotation, d_displacement)) = jacobian.as_mut() {
                for i in 0..n {
                    let f = self.field_of[i];
                    let psi_pos = &self.psi[i * nk..(i + 1) * nk];
                    let psi_neg = &self.psi[(n + i) * nk..(n + i + 1) * nk];
                    match self.slot_of[i] {
                        Some(slot) => {
                            // ∂R_j = ∫ (∂R_{j−1} K̃ + R_{j−1} (ψ_i e_f)~).
                            let base = slot * 9 * lr;
                            let dr_prev = &self.dr_prev[base..base + 9 * lr];
                            let dr_cur = &mut self.dr_cur[base..base + 9 * lr];
                            let mask_prev = self.dr_mask_prev[slot];
                            let mut mask_cur = 0u16;
                            let mut d_r = Matrix3::zeros();
                            for a in 0..3 {
                                for b in 0..3 {
                                    let prod = &mut integrand[..len_prod];
                                    prod.fill(0.0);
                                    let mut any = false;
                                    for &(c, k, negative) in &CROSS_TERMS[b] {
                                        if active[k] && mask_prev & bit(a, c) != 0 {
                                            mul_add(
                                                kpoly(k, negative),
                                                entry(dr_prev, lr, a, c, len_prev),
                                                prod,
                                            );
                                            any = true;
                                        }
                                        if k == f && r_mask_prev & bit(a, c) != 0 {
                                            let psi = if negative { psi_neg } else { psi_pos };
                                            mul_add(
                                                psi,
                                                entry(&self.r_prev, lr, a, c, len_prev),
                                                prod,
                                            );
                                            any = true;
                                        }
                                    }
                                    if any {
                                        let s = (3 * a + b) * lr;
                                        let out = &mut dr_cur[s..s + len_cur];
                                        integrate(prod, out);
                                        d_r[(a, b)] = dot(out, t);
                                        mask_cur |= bit(a, b);
                                    }
                                }
                            }
                            // ∂u_j = ∫ (∂R_j e1 + ∂R_{j−1} φ).
                            let mut d_u = Vector3::zeros();
                            for a in 0..3 {
                                let sum = &mut integrand[..len_cur];
                                sum.fill(0.0);
                                let mut any = false;
                                if mask_cur & bit(a, 0) != 0 {
                                    sum.copy_from_slice(entry(dr_cur, lr, a, 0, len_cur));
                                    any = true;
                                }
                                for c in 1..3 {
                                    if active[2 + c] && mask_prev & bit(a, c) != 0 {
                                        mul_add(
                                            kpoly(2 + c, false),
                                            entry(dr_prev, lr, a, c, len_prev),
                                            &mut sum[..len_prod],
                                        );
                                        any = true;
                                    }
                                }
                                if any {
                                    let out = &mut integral[..len_cur + 1];
                                    integrate(sum, out);
                                    d_u[a] = dot(out, t);
                                }
                            }
                            self.dr_mask_cur[slot] = mask_cur;
                            d_rotation[i] += d_r;
                            d_displacement[i] += d_u;
                        }
                        None => {
                            // Shear angle φ_c: ∂R = 0, ∂u_j = ∫ R_{j−1} ψ_i e_c.
                            let c = f - 2;
                            for a in 0..3 {
                                if r_mask_prev & bit(a, c) == 0 {
                                    continue;
                                }
                                let prod = &mut integrand[..len_prod];
                                prod.fill(0.0);
                                mul_add(psi_pos, entry(&self.r_prev, lr, a, c, len_prev), prod);
                                let out = &mut integral[..len_prod + 1];
                                integrate(prod, out);
                                d_displacement[i][a] += dot(out, t);
                            }
                        }
                    }
                }
                std::mem::swap(&mut self.dr_prev, &mut self.dr_cur);
                std::mem::swap(&mut self.dr_mask_prev, &mut self.dr_mask_cur);
            }

            rotation += r_j;
            displacement += u_j;
            magnitude += max_abs(r_j.iter()) + max_abs(u_j.iter());
            self.terms[j - 1] = (r_j, u_j);
            std::mem::swap(&mut self.r_prev, &mut self.r_cur);
            r_mask_prev = r_mask_cur;
        }
        self.term_magnitude = magnitude;

        Pose {
            rotation,
            displacement,
        }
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
}

#[cfg(test)]
mod tests {
    use std::borrow::Cow;

    use super::*;

    const P_CHEBYSHEV: [&[f64]; 3] = [&[1.0], &[0.0, 1.0], &[0.25, 0.0, 0.75]];
    const P_POWER: [&[f64]; 3] = [&[1.0], &[-1.0, 2.0], &[1.0, -6.0, 6.0]];
    const P_EXACT: [&[&str]; 3] = [&["1"], &["-1", "2"], &["1", "-6", "6"]];

    /// The shifted Legendre trial function `P_mode(2ξ − 1)`, `mode ≤ 2`, built by hand.
    fn legendre(field: Field, mode: usize) -> Coordinate {
        Coordinate {
            field,
            mode,
            power: Cow::Borrowed(P_POWER[mode]),
            power_exact: Cow::Borrowed(P_EXACT[mode]),
            chebyshev: Cow::Borrowed(P_CHEBYSHEV[mode]),
        }
    }

    fn coordinates(fields: &[Field], modes: usize) -> Vec<Coordinate> {
        fields
            .iter()
            .flat_map(|&f| (0..modes).map(move |m| legendre(f, m)))
            .collect()
    }

    fn skew(v: Vector3<f64>) -> Matrix3<f64> {
        Matrix3::new(0.0, -v[2], v[1], v[2], 0.0, -v[0], -v[1], v[0], 0.0)
    }

    /// Power-form helpers for independent references.
    fn p_eval(p: &[f64], x: f64) -> f64 {
        p.iter().rev().fold(0.0, |acc, c| acc * x + c)
    }
    fn p_mul(a: &[f64], b: &[f64]) -> Vec<f64> {
        let mut out = vec![0.0; a.len() + b.len() - 1];
        for (i, x) in a.iter().enumerate() {
            for (j, y) in b.iter().enumerate() {
                out[i + j] += x * y;
            }
        }
        out
    }
    fn p_add(a: &[f64], b: &[f64], scale: f64) -> Vec<f64> {
        let mut out = vec![0.0; a.len().max(b.len())];
        for (i, x) in a.iter().enumerate() {
            out[i] += x;
        }
        for (i, y) in b.iter().enumerate() {
            out[i] += scale * y;
        }
        out
    }
    fn p_int(a: &[f64]) -> Vec<f64> {
        let mut out = vec![0.0; a.len() + 1];
        for (i, x) in a.iter().enumerate() {
            out[i + 1] = x / (i + 1) as f64;
        }
        out
    }
    /// `Σ_i q_i P_i(2ξ − 1)` in power form.
    fn p_field(q: &[f64]) -> Vec<f64> {
        q.iter()
            .enumerate()
            .fold(vec![0.0], |acc, (i, &qi)| p_add(&acc, P_POWER[i], qi))
    }

    /// Deterministic uniform numbers in `[−1, 1)`.
    struct Rng(u64);
    impl Rng {
        fn next(&mut self) -> f64 {
            self.0 ^= self.0 << 13;
            self.0 ^= self.0 >> 7;
            self.0 ^= self.0 << 17;
            (self.0 >> 11) as f64 / (1u64 << 52) as f64 - 1.0
        }
    }

    fn factorial(j: usize) -> f64 {
        (1..=j).map(|k| k as f64).product()
    }

    #[test]
    fn planar_rotation_is_the_truncated_exponential() {
        let coords = coordinates(&[Field::K3], 3);
        for q in [[1.3, -0.6, 0.4], [3.0, 1.1, -0.7]] {
            let theta = p_int(&p_field(&q));
            for m in [1, 2, 5, 12] {
                let mut ev = GenericEvaluator::new(&coords, m).unwrap();
                let mut worst: f64 = 0.0;
                for xi in [0.0, 0.1, 0.37, 0.5, 0.83, 1.0] {
                    let th = skew(Vector3::new(0.0, 0.0, p_eval(&theta, xi)));
                    let pose = ev.pose(xi, &q);
                    let mut sum = Matrix3::identity();
                    let mut power = Matrix3::identity();
                    for j in 1..=m {
                        power *= th;
                        let term = power / factorial(j);
                        worst = worst.max((ev.terms()[j - 1].0 - term).amax());
                        sum += term;
                    }
                    worst = worst.max((pose.rotation - sum).amax());
                    assert_eq!(pose.displacement[2], 0.0);
                }
                assert!(worst < 1e-13, "q {q:?} order {m}: error {worst:e}");
            }
        }
    }

    #[test]
    fn constant_curvature_matches_the_truncated_closed_form() {
        let coords = [legendre(Field::K3, 0)];
        for lambda in [1.0, 2.0 * std::f64::consts::PI] {
            let mut worst: f64 = 0.0;
            for m in 1..=MAX_ORDER {
                let mut ev = GenericEvaluator::new(&coords, m).unwrap();
                for xi in [1.0, 0.6] {
                    let pose = ev.pose(xi, &[lambda]);
                    // R e1 = Σ_j (λ s)^j / j! (cos-like, sin-like parts), integrated.
                    let (mut u1, mut u2, mut c, mut s) = (0.0, 0.0, 1.0, 0.0);
                    for j in 1..=m {
                        let lj = (lambda * xi).powi(j as i32) / factorial(j);
                        let sign = if (j / 2) % 2 == 0 { 1.0 } else { -1.0 };
                        if j % 2 == 0 {
                            u1 += sign * lj * xi / (j + 1) as f64;
                            c += sign * lj;
                        } else {
                            u2 += sign * lj * xi / (j + 1) as f64;
                            s += sign * lj;
                        }
                    }
                    let r = Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0);
                    let err = (pose.displacement - Vector3::new(u1, u2, 0.0))
                        .amax()
                        .max((pose.rotation - r).amax());
                    worst = worst.max(err / ev.term_magnitude());
                }
            }
            assert!(worst < 1e-15, "λ {lambda}: relative error {worst:e}");
        }
        // Order 64 at λ = 2π closes the circle.
        let mut ev = GenericEvaluator::new(&coords, 64).unwrap();
        let pose = ev.pose(1.0, &[2.0 * std::f64::consts::PI]);
        let err_u = (pose.displacement - Vector3::new(-1.0, 0.0, 0.0)).amax();
        let err_r = (pose.rotation - Matrix3::identity()).amax();
        assert!(
            err_u < 1e-12 && err_r < 1e-12,
            "circle: u {err_u:e}, R {err_r:e}"
        );
        assert!(
            ev.term_magnitude() > 100.0,
            "the partial sums cancel heavily"
        );
    }

    #[test]
    fn shear_enters_the_displacement() {
        // φ12 constant, no curvature, order 1: u2 = φ ξ.
        let phi = 0.2;
        for coords in [
            vec![legendre(Field::Phi12, 0)],
            vec![legendre(Field::K3, 0), legendre(Field::Phi12, 0)],
        ] {
            let mut q = vec![0.0; coords.len()];
            *q.last_mut().unwrap() = phi;
            let mut ev = GenericEvaluator::new(&coords, 1).unwrap();
            for xi in [0.3, 1.0] {
                let pose = ev.pose(xi, &q);
                assert!((pose.displacement - Vector3::new(0.0, phi * xi, 0.0)).amax() < 1e-16);
                assert_eq!(pose.rotation, Matrix3::identity());
            }
        }
        // K3 and φ12 both linear: order 2 adds u1 = −∫[½θ3² + θ3 φ12] (THEORY.md).
        let coords = coordinates(&[Field::K3, Field::Phi12], 2);
        let q = [0.7, -0.4, 0.15, 0.1];
        let theta = p_int(&p_field(&q[..2]));
        let phi12 = p_field(&q[2..]);
        let u2 = p_int(&p_add(&theta, &phi12, 1.0));
        let u1 = p_int(&p_add(&p_mul(&theta, &theta), &p_mul(&theta, &phi12), 2.0));
        let mut first = GenericEvaluator::new(&coords, 1).unwrap();
        let mut second = GenericEvaluator::new(&coords, 2).unwrap();
        for xi in [0.25, 0.8, 1.0] {
            let p1 = first.pose(xi, &q);
            let p2 = second.pose(xi, &q);
            let want1 = Vector3::new(0.0, p_eval(&u2, xi), 0.0);
            let want2 = Vector3::new(-0.5 * p_eval(&u1, xi), p_eval(&u2, xi), 0.0);
            assert!(
                (p1.displacement - want1).amax() < 1e-15,
                "{p1:?} vs {want1}"
            );
            assert!(
                (p2.displacement - want2).amax() < 1e-15,
                "{p2:?} vs {want2}"
            );
            assert!(want2[0] < -1e-3, "the foreshortening is not negligible");
        }
    }

    #[test]
    fn jacobians_match_central_differences() {
        let cases = [
            (coordinates(&Field::ALL, 2), 4),
            (coordinates(&Field::ALL, 2), 1),
            (coordinates(&[Field::K3, Field::Phi12], 3), 5),
            (coordinates(&[Field::K2, Field::Phi13], 2), 3),
        ];
        let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
        let h = 1e-5;
        for (coords, order) in cases {
            let n = coords.len();
            let q: Vec<f64> = (0..n).map(|_| 0.3 * rng.next()).collect();
            let mut ev = GenericEvaluator::new(&coords, order).unwrap();
            let mut d_r = vec![Matrix3::zeros(); n];
            let mut d_u = vec![Vector3::zeros(); n];
            let mut worst: f64 = 0.0;
            for xi in [1.0, 0.43] {
                let pose = ev.pose_with_jacobian(xi, &q, &mut d_r, &mut d_u);
                let terms: Vec<_> = ev.terms().to_vec();
                assert_eq!(pose, ev.pose(xi, &q));
                assert_eq!(terms, ev.terms(), "pose and pose_with_jacobian agree");
                for i in 0..n {
                    let mut qp = q.clone();
                    qp[i] += h;
                    let plus = ev.pose(xi, &qp);
                    qp[i] -= 2.0 * h;
                    let minus = ev.pose(xi, &qp);
                    let fd_r = (plus.rotation - minus.rotation) / (2.0 * h);
                    let fd_u = (plus.displacement - minus.displacement) / (2.0 * h);
                    let scale = d_r[i].amax().max(d_u[i].amax());
                    // At order 1, torsion has no effect (e1 × e1 = 0) and neither does
                    // any mode with zero mean at the tip.
                    assert!(order == 1 || scale > 1e-3, "column {i} vanishes");
                    let err = (fd_r - d_r[i]).amax().max((fd_u - d_u[i]).amax()) / scale.max(1e-3);
                    worst = worst.max(err);
                    if !coords[i].field.is_curvature() {
                        assert_eq!(d_r[i], Matrix3::zeros());
                    }
                }
            }
            assert!(
                worst < 1e-6,
                "order {order}, {n} coordinates: relative error {worst:e}"
            );
        }
    }

    #[test]
    fn invalid_input_is_rejected() {
        let coords = [legendre(Field::K3, 0)];
        for order in [0, MAX_ORDER + 1] {
            let err = GenericEvaluator::new(&coords, order).unwrap_err();
            assert_eq!(err, GenericError::Order { order });
            assert!(
                err.to_string()
                    .contains(&format!("order {order} is out of range"))
            );
            assert!(GenericKinematics::new(&coords, order).is_err());
        }
        assert_eq!(
            GenericEvaluator::new(&[], 3).unwrap_err(),
            GenericError::NoCoordinates
        );
        assert!(
            GenericError::NoCoordinates
                .to_string()
                .contains("no coordinates")
        );
        assert!(GenericEvaluator::new(&coords, MAX_ORDER).is_ok());
    }

    #[test]
    #[should_panic(expected = "q has 1 entries, the model has 2 coordinates")]
    fn wrong_number_of_coordinates_panics() {
        let coords = coordinates(&[Field::K3], 2);
        GenericEvaluator::new(&coords, 2).unwrap().pose(0.5, &[1.0]);
    }

    /// `R' = R K̃`, `u' = R (e1 + φ) − e1` by classical Runge–Kutta: an independent
    /// reference for the full (non-commuting) case.
    fn runge_kutta(q: &[f64], modes: usize, xi: f64, steps: usize) -> (Matrix3<f64>, Vector3<f64>) {
        let polys: Vec<Vec<f64>> = (0..5)
            .map(|f| p_field(&q[f * modes..(f + 1) * modes]))
            .collect();
        let rhs = |s: f64, r: &Matrix3<f64>| {
            let v = |f: usize| p_eval(&polys[f], s);
            let k = Vector3::new(v(0), v(1), v(2));
            let tangent = Vector3::new(1.0, v(3), v(4));
            (r * skew(k), r * tangent - Vector3::x())
        };
        let (mut r, mut u) = (Matrix3::identity(), Vector3::zeros());
        let h = xi / steps as f64;
        for k in 0..steps {
            let s = k as f64 * h;
            let (r1, u1) = rhs(s, &r);
            let (r2, u2) = rhs(s + 0.5 * h, &(r + 0.5 * h * r1));
            let (r3, u3) = rhs(s + 0.5 * h, &(r + 0.5 * h * r2));
            let (r4, u4) = rhs(s + h, &(r + h * r3));
            r += h / 6.0 * (r1 + 2.0 * r2 + 2.0 * r3 + r4);
            u += h / 6.0 * (u1 + 2.0 * u2 + 2.0 * u3 + u4);
        }
        (r, u)
    }

    #[test]
    fn all_fields_high_order_is_orthogonal_and_converged() {
        let coords = coordinates(&Field::ALL, 2);
        let q = [1.0, 0.5, -1.5, 0.3, 2.0, -0.4, 0.05, -0.03, -0.04, 0.02];
        // ∫_0^1 |K| by the midpoint rule: about 3.
        let k_norm: f64 = (0..1000)
            .map(|i| {
                let s = (i as f64 + 0.5) / 1000.0;
                let k = |f: usize| p_eval(&p_field(&q[2 * f..2 * f + 2]), s);
                (k(0).powi(2) + k(1).powi(2) + k(2).powi(2)).sqrt() / 1000.0
            })
            .sum();
        assert!((2.5..3.5).contains(&k_norm), "∫|K| = {k_norm}");
        let kin = GenericKinematics::new(&coords, 30).unwrap();
        let mut ev = GenericEvaluator::new(&coords, 30).unwrap();
        for xi in [0.5, 1.0] {
            let pose = ev.pose(xi, &q);
            assert_eq!(pose, kin.at(xi, &q));
            let orth = (pose.rotation.transpose() * pose.rotation - Matrix3::identity()).amax();
            assert!(orth < 1e-12, "ξ {xi}: ‖RᵀR − I‖ = {orth:e}");
            let (r, u) = runge_kutta(&q, 2, xi, 4000);
            let err = (pose.rotation - r)
                .amax()
                .max((pose.displacement - u).amax());
            assert!(err < 1e-10, "ξ {xi}: differs from Runge–Kutta by {err:e}");
            let last = ev.terms()[29];
            assert!(last.0.amax().max(last.1.amax()) < 1e-15);
        }
        assert_eq!(kin.tip(&q), ev.pose(1.0, &q));
        assert_eq!(
            (kin.order(), kin.path(), kin.n_coordinates()),
            (30, Path::Generic, 10)
        );
        // A low order is visibly not orthogonal: the test above is not vacuous.
        let low = GenericEvaluator::new(&coords, 3).unwrap().pose(1.0, &q);
        assert!((low.rotation.transpose() * low.rotation - Matrix3::identity()).amax() > 1e-2);
    }

    #[test]
    fn term_magnitude_sums_the_largest_entries() {
        let coords = coordinates(&[Field::K1, Field::K3, Field::Phi13], 2);
        let q = [0.4, -0.2, 1.1, 0.3, 0.05, 0.01];
        let mut ev = GenericEvaluator::new(&coords, 6).unwrap();
        let pose = ev.pose(0.7, &q);
        let sum = ev
            .terms()
            .iter()
            .fold((Matrix3::identity(), Vector3::zeros()), |(r, u), t| {
                (r + t.0, u + t.1)
            });
        assert!((sum.0 - pose.rotation).amax() < 1e-15);
        assert!((sum.1 - pose.displacement).amax() < 1e-15);
        let magnitude: f64 = 1.0
            + ev.terms()
                .iter()
                .map(|(r, u)| r.amax() + u.amax())
                .sum::<f64>();
        assert!((ev.term_magnitude() - magnitude).abs() < 1e-15);
        assert!(ev.term_magnitude() > 1.5);
    }

    /// The derivatives at `t = 0` of the Lagrange interpolant through `nodes`:
    /// weights `(ℓ_k'(0), ℓ_k''(0))`.
    fn lagrange_weights(nodes: &[f64]) -> Vec<(f64, f64)> {
        (0..nodes.len())
            .map(|k| {
                let l = (0..nodes.len())
                    .filter(|&i| i != k)
                    .fold(vec![1.0], |l, i| {
                        let d = nodes[k] - nodes[i];
                        p_mul(&l, &[-nodes[i] / d, 1.0 / d])
                    });
                (
                    l.get(1).copied().unwrap_or(0.0),
                    2.0 * l.get(2).copied().unwrap_or(0.0),
                )
            })
            .collect()
    }

    /// Largest absolute entry of a pose.
    fn pose_amax(p: &Pose) -> f64 {
        p.rotation.amax().max(p.displacement.amax())
    }

    /// Largest absolute difference of two poses.
    fn pose_diff(a: &Pose, b: &Pose) -> f64 {
        (a.rotation - b.rotation)
            .amax()
            .max((a.displacement - b.displacement).amax())
    }

    /// A directional test case: coordinates, order, `q`, `v`.
    type DirectionalCase = (Vec<Coordinate>, usize, Vec<f64>, Vec<f64>);

    /// The cases of the directional tests.
    fn directional_cases() -> Vec<DirectionalCase> {
        let mut rng = Rng(0x2545_f491_4f6c_dd1d);
        let mut cases = Vec::new();
        for (coords, order) in [
            (coordinates(&Field::ALL, 2), 1),
            (coordinates(&Field::ALL, 2), 3),
            (coordinates(&Field::ALL, 2), 6),
            (coordinates(&[Field::K3, Field::Phi12], 3), 5),
        ] {
            let n = coords.len();
            let q: Vec<f64> = (0..n).map(|_| 0.6 * rng.next()).collect();
            let v: Vec<f64> = (0..n).map(|_| 0.6 * rng.next()).collect();
            cases.push((coords, order, q, v));
        }
        cases
    }

    #[test]
    fn directional_derivatives_are_exact_along_the_line() {
        // Along q + t v the order-m pose is a polynomial of degree ≤ m in t: its
        // derivatives at t = 0 follow exactly from m + 1 samples (Chebyshev nodes on
        // [−s, s]) by Lagrange differentiation.
        let s = 0.5;
        let mut worst = [0.0f64; 2];
        for (coords, order, q, v) in directional_cases() {
            let mut ev = GenericEvaluator::new(&coords, order).unwrap();
            let nodes: Vec<f64> = (0..=order)
                .map(|k| s * (std::f64::consts::PI * k as f64 / order as f64).cos())
                .collect();
            let weights = lagrange_weights(&nodes);
            for xi in [1.0, 0.43] {
                let [pose, d1, d2] = ev.directional(xi, &q, &v);
                assert_eq!(pose, ev.pose(xi, &q));
                let mut want = [Pose::identity(), Pose::identity()];
                for w in &mut want {
                    w.rotation = Matrix3::zeros();
                }
                for (&t, &(w1, w2)) in nodes.iter().zip(&weights) {
                    let x: Vec<f64> = q.iter().zip(&v).map(|(q, v)| q + t * v).collect();
                    let p = ev.pose(xi, &x);
                    for (want, w) in want.iter_mut().zip([w1, w2]) {
                        want.rotation += w * p.rotation;
                        want.displacement += w * p.displacement;
                    }
                }
                for (k, (got, want)) in [d1, d2].iter().zip(&want).enumerate() {
                    let scale = pose_amax(want);
                    assert!(
                        order == 1 && k == 1 || scale > 1e-2,
                        "order {order}: D^{} is too small to test ({scale:e})",
                        k + 1
                    );
                    let err = pose_diff(got, want) / scale.max(1e-2);
                    assert!(
                        err < 1e-10,
                        "order {order}, ξ {xi}: D^{} relative error {err:e}",
                        k + 1
                    );
                    worst[k] = worst[k].max(err);
                }
            }
        }
        eprintln!(
            "directional vs exact differentiation: D {:e}, D² {:e}",
            worst[0], worst[1]
        );
    }

    #[test]
    fn directional_derivative_is_the_contracted_jacobian() {
        let mut worst: f64 = 0.0;
        for (coords, order, q, v) in directional_cases() {
            let n = coords.len();
            let mut ev = GenericEvaluator::new(&coords, order).unwrap();
            let kin = GenericKinematics::new(&coords, order).unwrap();
            let mut d_r = vec![Matrix3::zeros(); n];
            let mut d_u = vec![Vector3::zeros(); n];
            for xi in [1.0, 0.43] {
                let pose = ev.pose_with_jacobian(xi, &q, &mut d_r, &mut d_u);
                let jets = ev.directional(xi, &q, &v);
                assert_eq!(kin.directional_at(xi, &q, &v), Some(jets));
                assert_eq!(jets[0], pose);
                let mut want = Pose {
                    rotation: Matrix3::zeros(),
                    displacement: Vector3::zeros(),
                };
                for i in 0..n {
                    want.rotation += v[i] * d_r[i];
                    want.displacement += v[i] * d_u[i];
                }
                let err = pose_diff(&jets[1], &want) / pose_amax(&want);
                assert!(err < 1e-13, "order {order}, ξ {xi}: relative error {err:e}");
                worst = worst.max(err);
            }
        }
        eprintln!("directional vs contracted Jacobian: {worst:e}");
    }

    #[test]
    fn directional_at_order_one_is_linear() {
        // R^(1) = I + R_1(q), u^(1) = u_1(q) are linear in q: D[v] is the pose of v
        // minus the identity, D²[v, v] vanishes exactly.
        let coords = coordinates(&Field::ALL, 2);
        let mut ev = GenericEvaluator::new(&coords, 1).unwrap();
        let q = [0.3, -0.2, 0.5, 0.1, -0.4, 0.2, 0.05, 0.02, -0.03, 0.01];
        let v = [-0.1, 0.4, 0.2, -0.3, 0.6, 0.1, -0.02, 0.04, 0.01, -0.05];
        for xi in [1.0, 0.43] {
            let [_, d1, d2] = ev.directional(xi, &q, &v);
            let mut want = ev.pose(xi, &v);
            want.rotation -= Matrix3::identity();
            assert!(pose_diff(&d1, &want) < 1e-16, "{d1:?} vs {want:?}");
            assert!(pose_amax(&d1) > 0.1);
            assert_eq!(d2.rotation, Matrix3::zeros());
            assert_eq!(d2.displacement, Vector3::zeros());
        }
    }

    #[test]
    fn directional_reuses_its_buffers() {
        // The jet buffers are sized in `new` and reused: stale coefficients from a call
        // with every field active, or from a pose call, must not leak into the next.
        let coords = coordinates(&Field::ALL, 2);
        let mut ev = GenericEvaluator::new(&coords, 4).unwrap();
        let pointers = |ev: &GenericEvaluator| {
            [
                ev.jet_prev.as_ptr(),
                ev.jet_cur.as_ptr(),
                ev.fields_v.as_ptr(),
            ]
        };
        let before = {
            let mut p = pointers(&ev);
            p.sort();
            p
        };
        let q = [0.0, 0.0, 0.7, -0.3, 0.0, 0.0, 0.1, 0.0, 0.0, 0.0];
        let v = [0.0, 0.0, 0.2, 0.5, 0.0, 0.0, -0.3, 0.1, 0.0, 0.0];
        let first = ev.directional(0.8, &q, &v);
        let dense: Vec<f64> = (0..10).map(|i| 0.1 * (i as f64) - 0.45).collect();
        ev.directional(0.3, &dense, &dense);
        ev.pose(0.6, &dense);
        assert_eq!(ev.directional(0.8, &q, &v), first);
        let mut fresh = GenericEvaluator::new(&coords, 4).unwrap();
        assert_eq!(fresh.directional(0.8, &q, &v), first);
        let mut after = pointers(&ev);
        after.sort();
        assert_eq!(before, after, "the buffers were not reallocated");
    }

    #[test]
    #[should_panic(expected = "v has 1 entries, the model has 2 coordinates")]
    fn directional_with_a_wrong_direction_panics() {
        let coords = coordinates(&[Field::K3], 2);
        GenericEvaluator::new(&coords, 2)
            .unwrap()
            .directional(0.5, &[1.0, 0.0], &[1.0]);
    }
}
