//! The kernels of the recursion: one step `R_j = ∫ R_{j−1} K̃`, `u_j = ∫ (R_j e1 +
//! R_{j−1} φ)` on shifted-Chebyshev arrays, skipping structurally zero entries, and the
//! small helpers they share. Used by the pose and Jacobian (`pose.rs`) and the
//! directional jets (`directional.rs`).

use nalgebra::{Matrix3, Vector3};

use super::accumulate;
use crate::Field;
use crate::kinematics::chebyshev::{add_product, integrate};

/// Jacobian columns `(∂R/∂q_i, ∂u/∂q_i)` being filled.
pub(super) type Columns<'a> = (&'a mut [Matrix3<f64>], &'a mut [Vector3<f64>]);

/// Index of a field in [`Field::ALL`] (`K1 = 0, …, Phi13 = 4`).
pub(super) fn field_index(field: Field) -> usize {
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
pub(super) const CROSS_TERMS: [[(usize, usize, bool); 2]; 3] = [
    [(1, 2, false), (2, 1, true)],
    [(2, 0, false), (0, 2, true)],
    [(0, 1, false), (1, 0, true)],
];

/// Bit of entry `(a, b)` in a 3 × 3 structural mask.
pub(super) const fn bit(a: usize, b: usize) -> u16 {
    1 << (3 * a + b)
}

/// The identity's structural mask.
pub(super) const IDENTITY_MASK: u16 = bit(0, 0) | bit(1, 1) | bit(2, 2);

/// `Σ_k c[k] t[k]`: a polynomial's value from precomputed `T_k(2ξ − 1)`.
pub(super) fn dot(c: &[f64], t: &[f64]) -> f64 {
    c.iter().zip(t).map(|(c, t)| c * t).sum()
}

/// Entry `(a, c)` of a 3 × 3 matrix of polynomials stored row-major with stride `lr`:
/// its first `len` coefficients.
pub(super) fn entry(buf: &[f64], lr: usize, a: usize, c: usize, len: usize) -> &[f64] {
    let s = (3 * a + c) * lr;
    &buf[s..s + len]
}

/// `out += k · r` for a short field polynomial `k` and a long recursion term `r`.
pub(super) fn mul_add(k: &[f64], r: &[f64], out: &mut [f64]) {
    add_product(k, r, out);
}

/// Largest absolute entry of a slice.
pub(super) fn max_abs<'a>(values: impl IntoIterator<Item = &'a f64>) -> f64 {
    values.into_iter().fold(0.0, |m, v| m.max(v.abs()))
}

/// `fields[f] = Σ_{i ∈ f} x_i ψ_i` for the five fields, then their negatives
/// (`10 nk` entries).
pub(super) fn field_polynomials(
    x: &[f64],
    field_of: &[usize],
    psi: &[f64],
    nk: usize,
    fields: &mut [f64],
) {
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
pub(super) struct Step {
    /// Coefficients per field polynomial.
    pub(super) nk: usize,
    /// Stride of a matrix entry in the rotation buffers.
    pub(super) lr: usize,
    /// Coefficients of `R_{j−1}`: `(j − 1) nk + 1`.
    pub(super) len_prev: usize,
    /// Coefficients of `R_{j−1} K̃`: `j nk`.
    pub(super) len_prod: usize,
    /// Coefficients of `R_j`: `j nk + 1`.
    pub(super) len_cur: usize,
}

impl Step {
    pub(super) fn new(j: usize, nk: usize, lr: usize) -> Step {
        Step {
            nk,
            lr,
            len_prev: (j - 1) * nk + 1,
            len_prod: j * nk,
            len_cur: j * nk + 1,
        }
    }

    /// Field polynomial `k` (or its negative) of a `10 nk` field buffer.
    pub(super) fn field(self, fields: &[f64], k: usize, negative: bool) -> &[f64] {
        let s = if negative { 5 + k } else { k };
        &fields[s * self.nk..(s + 1) * self.nk]
    }
}

/// One product of a recursion step: a previous rotation term (9 entries × `lr`,
/// row-major), its structural mask, and the field polynomials it multiplies
/// (`10 nk`, as [`field_polynomials`] writes them).
#[derive(Clone, Copy)]
pub(super) struct Source<'a> {
    pub(super) r: &'a [f64],
    pub(super) mask: u16,
    pub(super) fields: &'a [f64],
}

/// `R = ∫ Σ_s R_s K̃_s` over the sources, entry by entry into `out` (9 × `lr`); returns
/// its value at the `ξ` of `t` and its structural mask, and adds the coefficients to a
/// jet's sums (`sink`, station mode). Entries outside the mask are
/// left stale and are zero in the returned matrix.
pub(super) fn rotation_step(
    step: Step,
    active: [bool; 5],
    sources: &[Source<'_>],
    t: &[f64],
    integrand: &mut [f64],
    out: &mut [f64],
    mut sink: Option<&mut [f64]>,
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
                if let Some(sink) = sink.as_deref_mut() {
                    accumulate(sink, step.lr + 1, 0, 3 * a + b, out);
                }
                mask |= bit(a, b);
            }
        }
    }
    (value, mask)
}

/// `u = ∫ (R e1 + Σ_s R_s φ_s)` at the `ξ` of `t`, for the new rotation term `r`
/// (mask `r_mask`) and the sources' shear angles `φ_s = (0, φ12, φ13)`.
#[allow(clippy::too_many_arguments)]
pub(super) fn displacement_step(
    step: Step,
    active: [bool; 5],
    r: &[f64],
    r_mask: u16,
    sources: &[Source<'_>],
    t: &[f64],
    integrand: &mut [f64],
    integral: &mut [f64],
    mut sink: Option<&mut [f64]>,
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
            if let Some(sink) = sink.as_deref_mut() {
                accumulate(sink, step.lr + 1, 0, 9 + a, out);
            }
        }
    }
    value
}
