//! The fused assembly (order `m ≤ 2`): the Gauss-point assembly on station kinematics
//! tabulated once, with no kinematics evaluated at the Gauss stations per state (the tip
//! load and the observed tip pose still call the generated tip functions).
//!
//! At order `m ≤ 2` the pose is a quadratic polynomial in `q` at every `ξ`, so at each
//! station it is its Taylor polynomial about `q = 0`, exactly:
//!
//! ```text
//! X_{,i}(q) = X_{,i}(0) + Σ_j X_{,ij} q_j,    X(q) = X(0) + Σ_i q_i ½ (X_{,i}(0) + X_{,i}(q)),
//! D[q̇] X = Σ_i X_{,i}(q) q̇_i,                 D²X[q̇, q̇] = Σ_ij X_{,ij} q̇_i q̇_j,
//! ```
//!
//! for `X = R, u`. A compiled model above the projection limit carries the table as
//! generated constants ([`crate::FusedStations`]: the exact series at each node, rounded
//! once); otherwise (the generic evaluator, or a table for other stations) it is made once
//! at set-up, `X(0)`, `X_{,i}(0)` from the Jacobian and the constant `X_{,ij}` by
//! polarising the directional stage (`tangent.rs`). The trial functions' values at the
//! stations enter only through this table. The exact tangent uses the same table
//! ([`FlexibleLink::exact_gauss_iteration_matrix`]).

use nalgebra::{Matrix3, Vector3};

use super::tangent::SecondDerivatives;
use super::{FlexibleLink, Station};
use crate::Pose;

/// One station's Taylor polynomial about `q = 0`.
#[derive(Clone, Debug)]
pub(super) struct TaylorStation {
    /// `R(0)`, `u(0)`.
    pose: Pose,
    /// `R_{,i}(0)`.
    d_rotation: Vec<Matrix3<f64>>,
    /// `u_{,i}(0)`.
    d_displacement: Vec<Vector3<f64>>,
    /// The constant second derivatives.
    pub(super) second: SecondDerivatives,
    /// `(R_{,ij}, u_{,ij})` as 12 numbers (`R` column-major, then `u`), row-major `n × n`:
    /// [`TaylorStation::second`] unpacked, for contiguous rows.
    pub(super) square: Vec<[f64; 12]>,
}

impl FlexibleLink {
    /// The Taylor table of every station of the exact tangent (the Gauss points, then the
    /// tip) at order ≤ 2; `None` above, where the pose is not quadratic.
    pub(super) fn taylor_table(&self) -> Option<Vec<TaylorStation>> {
        if self.kinematics.order() > 2 {
            return None;
        }
        let n = self.n;
        if let Some(table) = self.generated_fused_table() {
            return Some(generated_table(table, n));
        }
        let zero = vec![0.0; n];
        Some(
            self.tangent_stations()
                .map(|xi| {
                    let mut d_rotation = vec![Matrix3::zeros(); n];
                    let mut d_displacement = vec![Vector3::zeros(); n];
                    let pose = self.kinematics.jacobian_at(
                        xi,
                        &zero,
                        &mut d_rotation,
                        &mut d_displacement,
                    );
                    let second = self.second_derivatives_at(xi, &zero, &zero);
                    let square = (0..n * n)
                        .map(|k| {
                            let (i, j) = (k / n, k % n);
                            let (r, u) = (second.rotation(i, j), second.displacement(i, j));
                            let mut entry = [0.0; 12];
                            entry[..9].copy_from_slice(r.as_slice());
                            entry[9..].copy_from_slice(u.as_slice());
                            entry
                        })
                        .collect();
                    TaylorStation {
                        pose,
                        d_rotation,
                        d_displacement,
                        second,
                        square,
                    }
                })
                .collect(),
        )
    }
}

impl FlexibleLink {
    /// The kinematics' generated fused table ([`crate::Kinematics::fused_stations`]),
    /// where it holds this link's stations: its Gauss rule follows from the model's
    /// effects, as the generator assumed, and its indices are in range.
    fn generated_fused_table(&self) -> Option<&'static crate::FusedStations> {
        let table = self.kinematics.fused_stations()?;
        let n = self.n;
        let fits = |sparse: &[(u32, f64)], per_station: usize| {
            sparse
                .iter()
                .all(|&(index, _)| (index as usize) < 12 * per_station * table.xis.len())
        };
        let same = table.xis.len() == self.gauss.len() + 1
            && table
                .xis
                .iter()
                .zip(self.tangent_stations())
                .all(|(a, b)| a.to_bits() == b.to_bits())
            && fits(table.pose, 1)
            && fits(table.first, n)
            && fits(table.second, n * n);
        same.then_some(table)
    }

    /// Whether the fused assembly runs on the generated table (`true`) rather than on one
    /// made at set-up by polarisation (`false`, also off the fused assembly).
    pub fn runs_on_generated_fused_table(&self) -> bool {
        self.taylor.is_some() && self.generated_fused_table().is_some()
    }
}

/// The Taylor table of [`crate::FusedStations`], the generated coefficients.
fn generated_table(table: &crate::FusedStations, n: usize) -> Vec<TaylorStation> {
    let rotation = |x: &[f64; 12]| Matrix3::from_column_slice(&x[..9]);
    let displacement = |x: &[f64; 12]| Vector3::from_column_slice(&x[9..]);
    let stations = table.xis.len();
    let pose = crate::FusedStations::dense(table.pose, stations);
    let first = crate::FusedStations::dense(table.first, n * stations);
    let second = crate::FusedStations::dense(table.second, n * n * stations);
    (0..stations)
        .map(|s| {
            let first = &first[s * n..][..n];
            let square = second[s * n * n..][..n * n].to_vec();
            TaylorStation {
                pose: Pose {
                    rotation: rotation(&pose[s]),
                    displacement: displacement(&pose[s]),
                },
                d_rotation: first.iter().map(rotation).collect(),
                d_displacement: first.iter().map(displacement).collect(),
                second: SecondDerivatives::of_quadratic(n, &square),
                square,
            }
        })
        .collect()
}

with_avx2_build! {
    /// Every station of `table` at `(q, q̇)` into `out`, in the AVX2 build when `wide`
    /// (`with_avx2_build!`): the flat loops over the 12 numbers of `(R, u)` are most of a
    /// fused evaluation.
    pub(super) fn stations_into(
        table: &[TaylorStation],
        q: &[f64],
        v: &[f64],
        out: &mut [Station],
        wide: bool,
    ) = stations_into_baseline, if wide;
}

#[inline(always)]
fn stations_into_baseline(
    table: &[TaylorStation],
    q: &[f64],
    v: &[f64],
    out: &mut [Station],
    _wide: bool,
) {
    for (s, out) in table.iter().zip(out.iter_mut()) {
        s.station_into(q, v, out);
    }
}

impl TaylorStation {
    /// The station's kinematics at `(q, q̇)` (module docs), into `out` (whose columns have
    /// `n` entries).
    #[inline(always)]
    pub(super) fn station_into(&self, q: &[f64], v: &[f64], out: &mut Station) {
        let n = q.len();
        let mut convective_r = Matrix3::zeros();
        let mut convective_u = Vector3::zeros();
        let mut pose = self.pose;
        let mut rate_r = Matrix3::zeros();
        let mut rate_u = Vector3::zeros();
        for (i, row) in self.square.chunks_exact(n).enumerate() {
            // Σ_j X_{,ij} q_j and Σ_j X_{,ij} q̇_j over the 12 numbers of (R, u).
            let (mut along_q, mut along_v) = ([0.0; 12], [0.0; 12]);
            for (entry, (&qj, &vj)) in row.iter().zip(q.iter().zip(v)) {
                for k in 0..12 {
                    along_q[k] += entry[k] * qj;
                    along_v[k] += entry[k] * vj;
                }
            }
            let d_r = self.d_rotation[i] + Matrix3::from_column_slice(&along_q[..9]);
            let d_u = self.d_displacement[i] + Vector3::from_column_slice(&along_q[9..]);
            let second_v_r = Matrix3::from_column_slice(&along_v[..9]);
            let second_v_u = Vector3::from_column_slice(&along_v[9..]);
            convective_r += second_v_r * v[i];
            convective_u += second_v_u * v[i];
            out.second_rate[i] = (second_v_r, second_v_u);
            pose.rotation += (0.5 * q[i]) * (self.d_rotation[i] + d_r);
            pose.displacement += (0.5 * q[i]) * (self.d_displacement[i] + d_u);
            rate_r += d_r * v[i];
            rate_u += d_u * v[i];
            out.d_rotation[i] = d_r;
            out.d_displacement[i] = d_u;
        }
        out.pose = pose;
        out.rate = Pose {
            rotation: rate_r,
            displacement: rate_u,
        };
        out.convective = Pose {
            rotation: convective_r,
            displacement: convective_u,
        };
    }
}
