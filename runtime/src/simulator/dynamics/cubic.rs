//! The second derivatives of the Gauss-point path at order `m = 3`, from a table made once
//! at set-up: the exact tangent's kinematics at the cost of two table contractions.
//!
//! At order 3 the pose is a cubic polynomial in `q` at every `ξ`, so its second
//! derivatives are linear in `q` and its third derivatives constant:
//!
//! ```text
//! X_{,ij}(q) = X_{,ij}(0) + Σ_k X_{,ijk} q_k,      D³X[e_j, q̇, q̇] = Σ_{kl} X_{,jkl} q̇_k q̇_l,
//! ```
//!
//! for `X = R, u`. The table holds `X_{,ij}(0)` (by polarising the directional stage, as
//! `tangent.rs` does at any state) and `X_{,ijk} = (X_{,ij}(s e_k) − X_{,ij}(−s e_k)) / 2s`,
//! exact for the linear `X_{,ij}` (up to rounding), for every pair `i ≤ j` and every `k`:
//! `n² (n + 1) / 2` times 12 numbers a station. Polarising at every tangent instead costs
//! `n (n + 1) / 2 + 2n` directional evaluations a station; the table's two contractions
//! cost about as much as one residual (docs/DYNAMICS.md).

use nalgebra::{Matrix3, Vector3};

use super::FlexibleLink;
use super::tangent::SecondDerivatives;

/// Stations' tables above this many numbers are not made (the Gauss path then keeps its
/// approximate tangent): 2²¹ numbers, 16 MiB.
pub(super) const CUBIC_TABLE_LIMIT: usize = 1 << 21;

/// What the exact tangent from the table costs with the residual, in residual
/// evaluations ([`crate::simulator::integrator::SecondOrderSystem::iteration_matrix_cost`]):
/// measured (perf, `arm_payload_gravity` at order 3 on the generic evaluator, a fresh
/// tangent every step) the station terms and the table's contractions took 34 % of the
/// run over 5 000 tangents and the residuals 55 % over 15 000, `1 + 1.85`. With it Newton
/// keeps the last step's matrix where that needs few corrections: `shear_stiff` at order 3
/// 0.124 → 0.067 s (1.0 → 1.1 corrections a step), the arm 0.99 → 1.03 s (2.0 → 2.4),
/// medians of alternating runs (docs/BENCHMARKS.md).
pub(super) const CUBIC_TANGENT_COST: f64 = 3.0;

/// One station's table (module docs).
#[derive(Clone, Debug)]
pub(super) struct CubicStation {
    /// `X_{,ij}(0)`.
    at_rest: SecondDerivatives,
    /// `X_{,ijk}` as 12 numbers (`R` column-major, then `u`), at `pair · n + k` for the
    /// pair index of `(i, j)` ([`SecondDerivatives`]' packing).
    third: Vec<[f64; 12]>,
}

impl FlexibleLink {
    /// The cubic table of every station of the exact tangent (the Gauss points, then the
    /// tip) at order 3 on the Gauss-point path; `None` at other orders or above
    /// [`CUBIC_TABLE_LIMIT`].
    pub(super) fn cubic_table(&self) -> Option<Vec<CubicStation>> {
        let n = self.n;
        let stations = self.gauss.len() + 1;
        if self.kinematics.order() != 3 || stations * 12 * n * n * (n + 1) / 2 > CUBIC_TABLE_LIMIT {
            return None;
        }
        let zero = vec![0.0; n];
        let at_rest = self.second_derivatives_everywhere(&zero, &zero);
        let pairs = n * (n + 1) / 2;
        let mut third = vec![vec![[0.0; 12]; pairs * n]; stations];
        // X_{,ij} is linear in q: the central difference is exact for any step.
        let step = 0.5;
        let mut shifted = zero.clone();
        for k in 0..n {
            shifted[k] = step;
            let plus = self.second_derivatives_everywhere(&shifted, &zero);
            shifted[k] = -step;
            let minus = self.second_derivatives_everywhere(&shifted, &zero);
            shifted[k] = 0.0;
            for ((third, plus), minus) in third.iter_mut().zip(&plus).zip(&minus) {
                for i in 0..n {
                    for j in i..n {
                        let entry = &mut third[plus.index(i, j) * n + k];
                        let r = (plus.rotation(i, j) - minus.rotation(i, j)) / (2.0 * step);
                        let u = (plus.displacement(i, j) - minus.displacement(i, j)) / (2.0 * step);
                        entry[..9].copy_from_slice(r.as_slice());
                        entry[9..].copy_from_slice(u.as_slice());
                    }
                }
            }
        }
        Some(
            at_rest
                .into_iter()
                .zip(third)
                .map(|(at_rest, third)| CubicStation { at_rest, third })
                .collect(),
        )
    }
}

with_avx2_build! {
    /// Every station's second derivatives at `(q, q̇)` into `out`, in the AVX2 build when
    /// `wide` (`with_avx2_build!`): the flat loops over the 12 numbers of `(R, u)`.
    pub(super) fn second_derivatives_into(
        table: &[CubicStation],
        q: &[f64],
        v: &[f64],
        rate: &mut [[f64; 12]],
        out: &mut [SecondDerivatives],
        wide: bool,
    ) = second_derivatives_baseline, if wide;
}

#[inline(always)]
fn second_derivatives_baseline(
    table: &[CubicStation],
    q: &[f64],
    v: &[f64],
    rate: &mut [[f64; 12]],
    out: &mut [SecondDerivatives],
    _wide: bool,
) {
    for (station, out) in table.iter().zip(out.iter_mut()) {
        station.second_derivatives_into(q, v, rate, out);
    }
}

impl CubicStation {
    /// The station's second derivatives at `(q, q̇)` into `out` (module docs), with
    /// `rate` as scratch for `D X_{,jl}[q̇]` (one entry a pair).
    #[inline(always)]
    fn second_derivatives_into(
        &self,
        q: &[f64],
        v: &[f64],
        rate: &mut [[f64; 12]],
        out: &mut SecondDerivatives,
    ) {
        let n = q.len();
        for (pair, (row, rate)) in self.third.chunks_exact(n).zip(rate.iter_mut()).enumerate() {
            let (r0, u0) = self.at_rest.packed(pair);
            let mut value = [0.0; 12];
            value[..9].copy_from_slice(r0.as_slice());
            value[9..].copy_from_slice(u0.as_slice());
            let mut along_v = [0.0; 12];
            for (entry, (&qk, &vk)) in row.iter().zip(q.iter().zip(v)) {
                for c in 0..12 {
                    value[c] += entry[c] * qk;
                    along_v[c] += entry[c] * vk;
                }
            }
            *rate = along_v;
            out.set_packed(
                pair,
                Matrix3::from_column_slice(&value[..9]),
                Vector3::from_column_slice(&value[9..]),
            );
        }
        // D³X[e_j, q̇, q̇] = Σ_l D X_{,jl}[q̇] q̇_l.
        for j in 0..n {
            let mut sum = [0.0; 12];
            for (l, &vl) in v.iter().enumerate() {
                let entry = &rate[out.index(j, l)];
                for c in 0..12 {
                    sum[c] += entry[c] * vl;
                }
            }
            out.set_third(
                j,
                Matrix3::from_column_slice(&sum[..9]),
                Vector3::from_column_slice(&sum[9..]),
            );
        }
    }
}
