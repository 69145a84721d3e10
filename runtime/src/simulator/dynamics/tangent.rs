//! The exact tangent of the Gauss-point assembly: the derivatives of every term of the
//! residual by `q`, `q̇`, `q̈` (and the hub angle), from the stations' kinematics and their
//! second derivatives.
//!
//! With `P_j = Σ_k X_{,jk} q̇_k`, `T_j = Σ_k X_{,jk} q̈_k` and `C_j = D³X[e_j, q̇, q̇]` of
//! `X = R, u` (the derivatives of `Ẋ`, `Σ_k X_{,k} q̈_k` and `D²X[q̇, q̇]` by `q_j`):
//!
//! - translation, `F_i = m L u_{,i}·A`: `∂A/∂q_j = α × L u_{,j} + ω × (ω × L u_{,j})
//!   + 2 ω × L P_j + L (T_j + C_j)`, `∂A/∂q̇_j = 2 ω × L u_{,j} + 2 L P_j`,
//!   `∂A/∂q̈_j = L u_{,j}`, and `∂F_i/∂q_j = m L (u_{,ij}·A + u_{,i}·∂A/∂q_j)`;
//! - rotary inertia, `F_i = c_i·J ω_s + W_i·J ω̇_s` with `c_i = 2 vect(skew(Ṙᵀ R_{,i})) −
//!   R_{,i}ᵀ ω`: by `q_j`, `δR = R_{,j}`, `δR_{,i} = R_{,ij}`, `δṘ = P_j`, `δR̈ = T_j + C_j`;
//!   by `q̇_j`, `δṘ = R_{,j}`, `δR̈ = 2 P_j`; by `q̈_j`, `δR̈ = R_{,j}`; each carried through
//!   `ω_s`, `ω̇_s`, `c_i` and `W_i` by the product rule;
//! - tip loads: `∂Q_i/∂q_j = L u_{,ij}·F_b + L u_{,i}·∂F_b/∂q_j + ∂W_i/∂q_j·M_s + W_i·∂M_s/∂q_j`
//!   with `∂W_i/∂q_j = vect(skew(R_{,j}ᵀ R_{,i} + Rᵀ R_{,ij}))` (follower: `F_b = R f`;
//!   dead: `M_s = Rᵀ m`).
//!
//! The second derivatives come from the directional stage by polarisation,
//! `X_{,ij} = ½ (D²X[e_i + e_j] − D²X[e_i] − D²X[e_j])` (exact for the truncated series,
//! which is a polynomial in `q`), and `C_j` by a central difference of `D²X[q̇, q̇]` along
//! `e_j` exact for its degree `m − 2` in `q`. At order `m ≤ 2` the second derivatives are
//! constant and `C_j = 0`: they are tabulated once (`fused.rs`: generated with a compiled
//! model above the projection limit, else polarised at set-up).

use nalgebra::{DMatrix, DVector, Matrix3, Vector3};

use super::{FlexibleLink, Station, axial, axial_of_product};
use crate::Pose;
use crate::simulator::HubDrive;
use crate::simulator::motion::BaseMotion;

/// The second derivatives a tangent reads at every station
/// ([`FlexibleLink::tangent_second_derivatives`]).
enum Computed<'a> {
    /// None: the fused table holds them.
    Fused,
    /// The Hessian table's, in the link's buffers.
    Tabulated(std::cell::RefMut<'a, Vec<SecondDerivatives>>),
    /// Polarised at this state.
    Polarised(Vec<SecondDerivatives>),
}

impl std::ops::Deref for Computed<'_> {
    type Target = [SecondDerivatives];

    fn deref(&self) -> &[SecondDerivatives] {
        match self {
            Computed::Fused => &[],
            Computed::Tabulated(tabulated) => tabulated,
            Computed::Polarised(polarised) => polarised,
        }
    }
}

/// The second derivatives of the kinematics at one station.
#[derive(Clone, Debug)]
pub(super) struct SecondDerivatives {
    n: usize,
    /// `R_{,ij}`, `i ≤ j`, packed by [`SecondDerivatives::index`].
    rotation: Vec<Matrix3<f64>>,
    /// `u_{,ij}`, packed likewise.
    displacement: Vec<Vector3<f64>>,
    /// `D³R[e_j, q̇, q̇]` (zero at order ≤ 2).
    rotation3: Vec<Matrix3<f64>>,
    /// `D³u[e_j, q̇, q̇]`.
    displacement3: Vec<Vector3<f64>>,
}

impl SecondDerivatives {
    pub(super) fn zeros(n: usize) -> SecondDerivatives {
        let pairs = n * (n + 1) / 2;
        SecondDerivatives {
            n,
            rotation: vec![Matrix3::zeros(); pairs],
            displacement: vec![Vector3::zeros(); pairs],
            rotation3: vec![Matrix3::zeros(); n],
            displacement3: vec![Vector3::zeros(); n],
        }
    }

    /// `(R_{,ij}, u_{,ij})` at the pair index `pair` ([`SecondDerivatives::index`]).
    pub(super) fn packed(&self, pair: usize) -> (&Matrix3<f64>, &Vector3<f64>) {
        (&self.rotation[pair], &self.displacement[pair])
    }

    /// Sets `(R_{,ij}, u_{,ij})` at the pair index `pair`.
    pub(super) fn set_packed(&mut self, pair: usize, r: Matrix3<f64>, u: Vector3<f64>) {
        self.rotation[pair] = r;
        self.displacement[pair] = u;
    }

    /// Sets `D³R[e_j, q̇, q̇]`, `D³u[e_j, q̇, q̇]`.
    pub(super) fn set_third(&mut self, j: usize, r: Matrix3<f64>, u: Vector3<f64>) {
        self.rotation3[j] = r;
        self.displacement3[j] = u;
    }

    /// The index of the pair `(i, j)` (either order) among the pairs `i ≤ j`, row by row.
    pub(super) fn index(&self, i: usize, j: usize) -> usize {
        let (i, j) = if i <= j { (i, j) } else { (j, i) };
        i * self.n - i * (i + 1) / 2 + j
    }

    pub(super) fn rotation(&self, i: usize, j: usize) -> &Matrix3<f64> {
        &self.rotation[self.index(i, j)]
    }

    pub(super) fn displacement(&self, i: usize, j: usize) -> &Vector3<f64> {
        &self.displacement[self.index(i, j)]
    }

    /// The constant second derivatives of a pose quadratic in `q` (order ≤ 2: no third
    /// derivatives), from `square`: `(R_{,ij}, u_{,ij})` as 12 numbers, row-major `n × n`.
    pub(super) fn of_quadratic(n: usize, square: &[[f64; 12]]) -> SecondDerivatives {
        let mut second = SecondDerivatives::zeros(n);
        for i in 0..n {
            for j in i..n {
                let entry = &square[i * n + j];
                let k = second.index(i, j);
                second.rotation[k] = Matrix3::from_column_slice(&entry[..9]);
                second.displacement[k] = Vector3::from_column_slice(&entry[9..]);
            }
        }
        second
    }
}

/// The weights of the central difference `f'(0) ≈ Σ_{k=1}^{K} w_k (f(k s) − f(−k s)) / s`,
/// exact for polynomials of degree `2K`: `w_k = (−1)^{k+1} (K!)² / (k (K − k)! (K + k)!)`.
pub(crate) fn central_weights(half_width: usize) -> Vec<f64> {
    let factorial = |n: usize| (1..=n).map(|x| x as f64).product::<f64>();
    let k2 = factorial(half_width).powi(2);
    (1..=half_width)
        .map(|k| {
            let sign = if k % 2 == 1 { 1.0 } else { -1.0 };
            sign * k2 / (k as f64 * factorial(half_width - k) * factorial(half_width + k))
        })
        .collect()
}

impl FlexibleLink {
    /// The stations of the exact tangent: the Gauss points, then the tip.
    pub(super) fn tangent_stations(&self) -> impl Iterator<Item = f64> + '_ {
        self.gauss.iter().map(|&(xi, _)| xi).chain([1.0])
    }

    /// The second derivatives at `ξ` and `(q, q̇)`, by polarising the directional stage
    /// (module docs).
    pub(super) fn second_derivatives_at(&self, xi: f64, q: &[f64], v: &[f64]) -> SecondDerivatives {
        let second = |at: &[f64], direction: &[f64]| {
            let [_, _, d2] = self
                .kinematics
                .directional_at(xi, at, direction)
                .expect("checked in new");
            vec![(d2.rotation, d2.displacement)]
        };
        self.polarised(1, q, v, second).pop().expect("one station")
    }

    /// [`FlexibleLink::second_derivatives_at`] at every `ξ` of `xis`, each polarisation
    /// direction's `D²X` at all stations from one call of the kinematics' `stations_at`
    /// (kinematics that share the work between stations: the generic evaluator).
    fn second_derivatives_shared(
        &self,
        xis: &[f64],
        q: &[f64],
        v: &[f64],
    ) -> Vec<SecondDerivatives> {
        let count = xis.len();
        let mut poses = vec![[Pose::identity(); 3]; count];
        let second = |at: &[f64], direction: &[f64]| {
            // The directional stage alone: no Jacobian columns.
            let shared =
                self.kinematics
                    .stations_at(xis, at, direction, &mut poses, &mut [], &mut []);
            debug_assert!(shared, "checked by the caller");
            poses
                .iter()
                .map(|[_, _, d2]| (d2.rotation, d2.displacement))
                .collect()
        };
        self.polarised(count, q, v, second)
    }

    /// [`FlexibleLink::second_derivatives_at`] at every station of the exact tangent (the
    /// Gauss points, then the tip), shared between them where the kinematics allow.
    pub(super) fn second_derivatives_everywhere(
        &self,
        q: &[f64],
        v: &[f64],
    ) -> Vec<SecondDerivatives> {
        if self.shares_stations {
            let xis: Vec<f64> = self.tangent_stations().collect();
            self.second_derivatives_shared(&xis, q, v)
        } else {
            self.tangent_stations()
                .map(|xi| self.second_derivatives_at(xi, q, v))
                .collect()
        }
    }

    /// The second derivatives the exact tangent reads at `(q, q̇)`: none on the fused
    /// assembly (its table has them), the Hessian table's, else `polarise()`.
    fn tangent_second_derivatives(
        &self,
        q: &[f64],
        v: &[f64],
        polarise: impl FnOnce() -> Vec<SecondDerivatives>,
    ) -> Computed<'_> {
        match (&self.taylor, &self.hessian) {
            (Some(_), _) => Computed::Fused,
            (None, Some(table)) => {
                Computed::Tabulated(self.tabulated_second_derivatives(table, q, v))
            }
            (None, None) => Computed::Polarised(polarise()),
        }
    }

    /// The second derivatives at every station of the exact tangent at `(q, q̇)` from the
    /// Hessian table (`hessian.rs`), into the link's buffers.
    fn tabulated_second_derivatives(
        &self,
        table: &super::hessian::HessianTable,
        q: &[f64],
        v: &[f64],
    ) -> std::cell::RefMut<'_, Vec<SecondDerivatives>> {
        let mut work = self.hessian_work.borrow_mut();
        super::hessian::second_derivatives_into(table, q, v, &mut work, self.wide());
        std::cell::RefMut::map(work, |work| &mut work.out)
    }

    /// The second derivatives at `count` stations and `(q, q̇)` from `second(at, d)`, which
    /// gives `D²X[d, d]` at `q = at` at every station: `X_{,ij}` by polarisation,
    /// `X_{,ij} = ½ (D²X[e_i + e_j] − D²X[e_i] − D²X[e_j])`, and (above order 2, away from
    /// rest) `D³X[e_j, q̇, q̇]` by a central difference of `D²X[q̇, q̇]` along `e_j`.
    fn polarised(
        &self,
        count: usize,
        q: &[f64],
        v: &[f64],
        mut second: impl FnMut(&[f64], &[f64]) -> Vec<(Matrix3<f64>, Vector3<f64>)>,
    ) -> Vec<SecondDerivatives> {
        let n = self.n;
        let mut out: Vec<SecondDerivatives> =
            (0..count).map(|_| SecondDerivatives::zeros(n)).collect();
        let mut direction = vec![0.0; n];
        let mut diagonal = Vec::with_capacity(n);
        for i in 0..n {
            direction[i] = 1.0;
            diagonal.push(second(q, &direction));
            direction[i] = 0.0;
        }
        for i in 0..n {
            for (g, out) in out.iter_mut().enumerate() {
                let index = out.index(i, i);
                (out.rotation[index], out.displacement[index]) = diagonal[i][g];
            }
            for j in i + 1..n {
                direction[i] = 1.0;
                direction[j] = 1.0;
                let sum = second(q, &direction);
                direction[i] = 0.0;
                direction[j] = 0.0;
                // D²X[e_i + e_j] = X_{,ii} + 2 X_{,ij} + X_{,jj}.
                for (g, out) in out.iter_mut().enumerate() {
                    let index = out.index(i, j);
                    out.rotation[index] = 0.5 * (sum[g].0 - diagonal[i][g].0 - diagonal[j][g].0);
                    out.displacement[index] =
                        0.5 * (sum[g].1 - diagonal[i][g].1 - diagonal[j][g].1);
                }
            }
        }
        let m = self.kinematics.order();
        // (D³X[e_j, q̇, q̇] vanishes at rest.)
        if m > 2 && v.iter().any(|&x| x != 0.0) {
            // D²X[v, v] at q + s e_j is a polynomial of degree m − 2 in s.
            let half_width = (m - 1) / 2;
            let weights = central_weights(half_width);
            let s = 0.5 / half_width as f64;
            let mut shifted = q.to_vec();
            for j in 0..n {
                for (k, w) in weights.iter().enumerate() {
                    let offset = (k + 1) as f64 * s;
                    shifted[j] = q[j] + offset;
                    let plus = second(&shifted, v);
                    shifted[j] = q[j] - offset;
                    let minus = second(&shifted, v);
                    for (g, out) in out.iter_mut().enumerate() {
                        out.rotation3[j] += (w / s) * (plus[g].0 - minus[g].0);
                        out.displacement3[j] += (w / s) * (plus[g].1 - minus[g].1);
                    }
                }
                shifted[j] = q[j];
            }
        }
        out
    }

    /// The exact tangent's second derivatives by polarisation at `(q, q̇)`, zero at the
    /// stations `needed` leaves out (the reference: this allocates).
    fn polarised_where_needed(
        &self,
        qe: &[f64],
        ve: &[f64],
        stations_need: bool,
        needed: impl Fn(usize) -> bool,
    ) -> Vec<SecondDerivatives> {
        if self.shares_stations && stations_need {
            // Every station is needed then (the tip whenever the others are).
            return self.second_derivatives_everywhere(qe, ve);
        }
        self.tangent_stations()
            .enumerate()
            .map(|(g, xi)| match needed(g) {
                true => self.second_derivatives_at(xi, qe, ve),
                false => SecondDerivatives::zeros(self.n),
            })
            .collect()
    }

    /// The second derivatives at station `g`: the fused table's, else `computed[g]`.
    fn second_at<'a>(
        &'a self,
        computed: &'a [SecondDerivatives],
        g: usize,
    ) -> &'a SecondDerivatives {
        match &self.taylor {
            Some(table) => &table[g].second,
            None => &computed[g],
        }
    }

    /// The exact iteration matrix `S = ∂r/∂q̈ + c_v ∂r/∂q̇ + c_q ∂r/∂q` of the Gauss-point
    /// assembly (module docs) into `out`: with the tabulated second derivatives at order
    /// ≤ 2, else by polarising the directional stage at `(q, q̇)` (about `n²/2` directional
    /// evaluations a station: the reference, not a fast path).
    #[allow(clippy::too_many_arguments)]
    pub fn exact_gauss_iteration_matrix(
        &self,
        t: f64,
        q: &DVector<f64>,
        v: &DVector<f64>,
        a: &DVector<f64>,
        cq: f64,
        cv: f64,
        out: &mut DMatrix<f64>,
    ) {
        let n = self.n;
        let hub_column = self.torque_driven().then_some(n);
        let (angle, rate, acceleration) = self.hub_state(t, q, v, a);
        let base = self.hub_kinematics(angle, rate, acceleration);
        let (qe, ve, ae) = (&q.as_slice()[..n], &v.as_slice()[..n], &a.as_slice()[..n]);
        out.fill(0.0);
        // The fused table, else polarised here (the reference: this allocates). At rest
        // (q̇ = q̈ = 0) every term that reads them is a multiple of c_q, and of the base's
        // motion or gravity too, except the tip load's: skip what cannot contribute (the
        // mass and gyroscopic matrices, a static tangent on a hub at rest).
        let tip = self.gauss.len();
        let at_rest = ve.iter().chain(ae).all(|&x| x == 0.0);
        let still = base.omega == Vector3::zeros()
            && base.alpha == Vector3::zeros()
            && base.gravity == Vector3::zeros()
            && base.origin_acceleration == Vector3::zeros();
        let stations_need = !(at_rest && (cq == 0.0 || still));
        let tip_needs = stations_need || (cq != 0.0 && self.load.is_some());
        let needed = |g: usize| (g < tip && stations_need) || (g == tip && tip_needs);
        let computed = self.tangent_second_derivatives(qe, ve, || {
            self.polarised_where_needed(qe, ve, stations_need, needed)
        });
        let computed: &[SecondDerivatives] = &computed;
        let second = |g: usize| self.second_at(computed, g);
        let stations = self.stations(qe, ve);
        let mut scratch = self.tangent_work.borrow_mut();
        let inputs = StationInputs {
            base: &base,
            stations: &stations,
            ae,
            ve,
            cq,
            cv,
            hub_column,
            root: false,
        };
        station_terms(self, &inputs, computed, &mut scratch, out);
        drop(stations);
        self.tip_load_stiffness(t, qe, second(tip), cq, out);
        let elastic = cq + cv * self.damping;
        for i in 0..n {
            for k in 0..n {
                out[(i, k)] += elastic * self.stiffness[(i, k)];
            }
        }
        if let (Some(h), HubDrive::Torque { inertia, .. }) = (hub_column, &self.hub) {
            out[(h, h)] += inertia;
        }
        self.hub_load_stiffness(t, &q.as_slice()[..n], cq, out);
    }

    /// The fused assembly's exact tangent (its station terms) in residual evaluations,
    /// `1 + T/R`, from the work a station's loops do with `n` coordinates: the residual
    /// `R = 24 n² + 40 n` (the Taylor table's two products, the translational rows) plus
    /// `60 n` for rotary inertia; the tangent `T = 24 n² + 50 n` (the table's product along
    /// `q̈`, the translational pairs) plus `40 n² + 500 n` for rotary inertia (its pairs and
    /// each coordinate's 3 × 3 products). Against the criterion medians of
    /// docs/BENCHMARKS.md (iteration matrix over residual, fused): `arm_payload_gravity`
    /// 4.9 measured, 4.6 here; `shear_stiff`'s model 5.2 and 4.8; spin-up's 2.2 and 2.1.
    pub(super) fn fused_tangent_cost(&self) -> f64 {
        let n = self.n as f64;
        let rotary = if self.rotary.is_some() { 1.0 } else { 0.0 };
        let residual = 24.0 * n * n + 40.0 * n + rotary * 60.0 * n;
        let tangent = 24.0 * n * n + 50.0 * n + rotary * (40.0 * n * n + 500.0 * n);
        1.0 + tangent / residual
    }

    /// A chain link's own block of the exact tangent under the base motion `base`:
    /// `S = ∂r/∂q̈ + c_v ∂r/∂q̇ + c_q ∂r/∂q` of its rows (Gauss-point inertia, elastic
    /// forces, its tip load: the chain gives one to its last link only) by its own
    /// coordinates into `out` (`n × n`), and the same derivatives of its root force and
    /// moment (`F = Σ m A`, `M = Σ m p × A` and the sections' `Ṙ J ω_s + R J ω̇_s +
    /// ω × R J ω_s`) along each coordinate into `root`.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn chain_tangent_block(
        &self,
        t: f64,
        base: &BaseMotion,
        (qe, ve, ae): (&[f64], &[f64], &[f64]),
        cq: f64,
        cv: f64,
        out: &mut DMatrix<f64>,
        root: &mut Vec<(Vector3<f64>, Vector3<f64>)>,
    ) {
        let n = self.n;
        out.fill(0.0);
        let computed =
            self.tangent_second_derivatives(qe, ve, || self.second_derivatives_everywhere(qe, ve));
        let computed: &[SecondDerivatives] = &computed;
        let stations = self.stations(qe, ve);
        let mut scratch = self.tangent_work.borrow_mut();
        scratch.root.fill((Vector3::zeros(), Vector3::zeros()));
        let inputs = StationInputs {
            base,
            stations: &stations,
            ae,
            ve,
            cq,
            cv,
            hub_column: None,
            root: true,
        };
        station_terms(self, &inputs, computed, &mut scratch, out);
        drop(stations);
        root.clear();
        root.extend_from_slice(&scratch.root);
        drop(scratch);
        let tip = self.gauss.len();
        self.tip_load_stiffness(t, qe, self.second_at(computed, tip), cq, out);
        let elastic = cq + cv * self.damping;
        for i in 0..n {
            for k in 0..n {
                out[(i, k)] += elastic * self.stiffness[(i, k)];
            }
        }
    }

    /// `−c_q ∂Q/∂q` of the tip load into `out`.
    fn tip_load_stiffness(
        &self,
        t: f64,
        q: &[f64],
        second: &SecondDerivatives,
        cq: f64,
        out: &mut DMatrix<f64>,
    ) {
        let n = self.n;
        let Some((follower, force, moment)) = self.tip_load_at(t) else {
            return;
        };
        if cq == 0.0 {
            return;
        }
        let mut buffers = self.tip_buffers.borrow_mut();
        let (d_rotation, d_displacement) = &mut *buffers;
        let r = self
            .kinematics
            .tip_jacobian(q, d_rotation, d_displacement)
            .rotation;
        let l = self.length;
        for i in 0..n {
            let w_i = axial_of_product(&r, &d_rotation[i]);
            for j in 0..n {
                let d_w = axial_of_product(&d_rotation[j], &d_rotation[i])
                    + axial_of_product(&r, second.rotation(i, j));
                let derivative = if follower {
                    // Q_i = L u_i·(R f) + W_i·m.
                    l * second.displacement(i, j).dot(&(r * force))
                        + l * d_displacement[i].dot(&(d_rotation[j] * force))
                        + d_w.dot(&moment)
                } else {
                    // Q_i = L u_i·f + W_i·(Rᵀ m).
                    l * second.displacement(i, j).dot(&force)
                        + d_w.dot(&(r.transpose() * moment))
                        + w_i.dot(&(d_rotation[j].transpose() * moment))
                };
                out[(i, j)] -= cq * derivative;
            }
        }
    }
}

/// What every station's terms of the exact tangent read.
struct StationInputs<'a> {
    base: &'a BaseMotion,
    /// The Gauss points, then the tip.
    stations: &'a [Station],
    ae: &'a [f64],
    ve: &'a [f64],
    cq: f64,
    cv: f64,
    hub_column: Option<usize>,
    /// Whether to sum the root force's and moment's derivatives into `Scratch::root`.
    root: bool,
}

with_avx2_build! {
    /// Every station's terms of the exact tangent (translation, rotary inertia, payload)
    /// into `out`, with the second derivatives of the fused table or `computed`
    /// ([`FlexibleLink::second_at`]); in the AVX2 build where the link may use it
    /// (`with_avx2_build!`).
    fn station_terms(
        link: &FlexibleLink,
        inputs: &StationInputs<'_>,
        computed: &[SecondDerivatives],
        scratch: &mut Scratch,
        out: &mut DMatrix<f64>,
    ) = station_terms_baseline, if link.wide();
}

#[inline(always)]
fn station_terms_baseline(
    link: &FlexibleLink,
    inputs: &StationInputs<'_>,
    computed: &[SecondDerivatives],
    scratch: &mut Scratch,
    out: &mut DMatrix<f64>,
) {
    let second = |g: usize| link.second_at(computed, g);
    let l = link.length;
    let tip = link.gauss.len();
    let terms = |g: usize| Terms {
        link,
        base: inputs.base,
        station: &inputs.stations[g],
        second: second(g),
        square: link.taylor.as_ref().map(|t| t[g].square.as_slice()),
        ae: inputs.ae,
        ve: inputs.ve,
        cq: inputs.cq,
        cv: inputs.cv,
        hub_column: inputs.hub_column,
        root: inputs.root,
    };
    for (g, &(xi, w)) in link.gauss.iter().enumerate() {
        let terms = terms(g);
        terms.directional_second(scratch);
        terms.translation(xi, link.rho_a * l * w, scratch, out);
        if let Some(inertia) = &link.rotary {
            terms.rotary(inertia, l * w, scratch, out);
        }
    }
    if let Some((mass, inertia)) = &link.payload {
        let terms = terms(tip);
        terms.directional_second(scratch);
        terms.translation(1.0, *mass, scratch, out);
        terms.rotary(inertia, 1.0, scratch, out);
    }
}

/// `Mᵀ x`, from `M`'s last row alone when `x` lies along `e3` (the planar hub's `ω`, `α`).
fn transpose_times(m: &Matrix3<f64>, x: &Vector3<f64>) -> Vector3<f64> {
    if x.x == 0.0 && x.y == 0.0 {
        last_row(m) * x.z
    } else {
        m.transpose() * x
    }
}

/// `Mᵀ e3`: `M`'s last row.
fn last_row(m: &Matrix3<f64>) -> Vector3<f64> {
    Vector3::new(m[(2, 0)], m[(2, 1)], m[(2, 2)])
}

/// Per-coordinate buffers of a station's terms, allocated once per tangent.
pub(super) struct Scratch {
    p_r: Vec<Matrix3<f64>>,
    p_u: Vec<Vector3<f64>>,
    t_r: Vec<Matrix3<f64>>,
    t_u: Vec<Vector3<f64>>,
    e: Vec<Matrix3<f64>>,
    f: Vec<Vector3<f64>>,
    g: Vec<Vector3<f64>>,
    w: Vec<Vector3<f64>>,
    c: Vec<Vector3<f64>>,
    columns: Vec<Vector3<f64>>,
    directions: Vec<Vector3<f64>>,
    /// The root force's and moment's derivatives along each coordinate's column
    /// (`FlexibleLink::chain_tangent_block`).
    pub(super) root: Vec<(Vector3<f64>, Vector3<f64>)>,
}

impl Scratch {
    pub(super) fn new(n: usize) -> Scratch {
        let (m, v) = (vec![Matrix3::zeros(); n], vec![Vector3::zeros(); n]);
        Scratch {
            p_r: m.clone(),
            p_u: v.clone(),
            t_r: m.clone(),
            t_u: v.clone(),
            e: m,
            f: v.clone(),
            g: v.clone(),
            w: v.clone(),
            c: v.clone(),
            columns: v.clone(),
            directions: v,
            root: vec![(Vector3::zeros(), Vector3::zeros()); n],
        }
    }
}

impl Scratch {
    /// Two buffers of `n` vectors for the approximate matrix's translational terms.
    pub(super) fn translation_buffers(&mut self) -> (&mut [Vector3<f64>], &mut [Vector3<f64>]) {
        (&mut self.columns, &mut self.directions)
    }

    /// Two buffers of `n` vectors for the approximate matrix's rotary terms.
    pub(super) fn rotary_buffers(&mut self) -> (&mut [Vector3<f64>], &mut [Vector3<f64>]) {
        (&mut self.w, &mut self.c)
    }
}

/// One station's contribution to the exact tangent.
struct Terms<'a> {
    link: &'a FlexibleLink,
    base: &'a BaseMotion,
    station: &'a Station,
    second: &'a SecondDerivatives,
    /// The fused station's unpacked second derivatives, when the link is fused.
    square: Option<&'a [[f64; 12]]>,
    ae: &'a [f64],
    ve: &'a [f64],
    cq: f64,
    cv: f64,
    hub_column: Option<usize>,
    root: bool,
}

impl Terms<'_> {
    /// `P_j = Σ_k X_{,jk} q̇_k` and `T_j + C_j = Σ_k X_{,jk} q̈_k + D³X[e_j, q̇, q̇]` of the
    /// rotation and the displacement, into `scratch`.
    #[inline(always)]
    fn directional_second(&self, scratch: &mut Scratch) {
        let n = self.link.n;
        let d2 = self.second;
        // The fused stations carry `P_j` (they form it for `D²X[q̇, q̇]`).
        let have_rate = self.station.second_rate.len() == n;
        for j in 0..n {
            let (mut p_r, mut p_u) = (Matrix3::zeros(), Vector3::zeros());
            let (mut t_r, mut t_u) = (d2.rotation3[j], d2.displacement3[j]);
            if let (true, Some(square)) = (have_rate, self.square) {
                (p_r, p_u) = self.station.second_rate[j];
                // Σ_k X_{,jk} q̈_k over the 12 numbers of (R, u), row j of the fused table.
                let mut along_a = [0.0; 12];
                for (entry, &ak) in square[j * n..(j + 1) * n].iter().zip(self.ae) {
                    for (sum, &x) in along_a.iter_mut().zip(entry) {
                        *sum += x * ak;
                    }
                }
                t_r += Matrix3::from_column_slice(&along_a[..9]);
                t_u += Vector3::from_column_slice(&along_a[9..]);
            } else {
                for k in 0..n {
                    let index = d2.index(j, k);
                    let (r, u) = (&d2.rotation[index], &d2.displacement[index]);
                    p_r += r * self.ve[k];
                    p_u += u * self.ve[k];
                    t_r += r * self.ae[k];
                    t_u += u * self.ae[k];
                }
            }
            scratch.p_r[j] = p_r;
            scratch.p_u[j] = p_u;
            scratch.t_r[j] = t_r;
            scratch.t_u[j] = t_u;
        }
    }

    /// The translational terms of a point of mass `mass` at `ξ = xi`.
    #[inline(always)]
    fn translation(&self, xi: f64, mass: f64, scratch: &mut Scratch, out: &mut DMatrix<f64>) {
        let link = self.link;
        let (n, l) = (link.n, link.length);
        let (s, base) = (self.station, self.base);
        let (cq, cv) = (self.cq, self.cv);
        let e3 = Vector3::z();
        let Scratch {
            p_u,
            t_u,
            columns,
            directions,
            ..
        } = scratch;
        let (p, _, accel) = link.point(s, xi, base, self.ae);
        for j in 0..n {
            let g = l * s.d_displacement[j];
            // ∂A/∂q̈_j + c_v ∂A/∂q̇_j + c_q ∂A/∂q_j.
            let d_v = 2.0 * base.omega.cross(&g) + 2.0 * l * p_u[j];
            let d_q = base.alpha.cross(&g)
                + base.omega.cross(&base.omega.cross(&g))
                + 2.0 * l * base.omega.cross(&p_u[j])
                + l * t_u[j];
            columns[j] = g;
            directions[j] = g + cv * d_v + cq * d_q;
        }
        if self.root {
            // F = Σ m A, M = Σ m p × A: δF = m δA, δM = m (c_q p_{,j} × A + p × δA).
            for ((root, g), direction) in scratch.root.iter_mut().zip(&*columns).zip(&*directions) {
                root.0 += mass * direction;
                root.1 += mass * (cq * g.cross(&accel) + p.cross(direction));
            }
        }
        // u_{,ij}·A is symmetric in (i, j): once a pair.
        let d2 = self.second;
        for i in 0..n {
            let first = d2.index(i, i);
            for j in i..n {
                let symmetric = cq * l * d2.displacement[first + j - i].dot(&accel);
                out[(i, j)] += mass * (columns[i].dot(&directions[j]) + symmetric);
                if j != i {
                    out[(j, i)] += mass * (columns[j].dot(&directions[i]) + symmetric);
                }
            }
        }
        let Some(h) = self.hub_column else { return };
        let p_dot = l * s.rate.displacement;
        let arm = e3.cross(&p);
        // ∂A/∂θ̈ = e3 × p, ∂A/∂θ̇ = e3 × (ω × p) + ω × (e3 × p) + 2 e3 × ṗ,
        // ∂A/∂θ = ∂(−g_b)/∂θ = e3 × g_b.
        let d_rate =
            e3.cross(&base.omega.cross(&p)) + base.omega.cross(&arm) + 2.0 * e3.cross(&p_dot);
        let hub_direction = arm + cv * d_rate + cq * e3.cross(&base.gravity);
        for i in 0..n {
            out[(i, h)] += mass * columns[i].dot(&hub_direction);
            out[(h, i)] +=
                mass * (arm.dot(&directions[i]) + cq * e3.cross(&columns[i]).dot(&accel));
        }
        out[(h, h)] += mass * arm.dot(&hub_direction);
    }

    /// The rotary terms of inertia `inertia` with weight `weight`, with `P_j`, `T_j + C_j`
    /// of the rotation.
    ///
    /// The products `vect(skew(Aᵀ B))·y` are taken as `½ ⟨A [y]×, B⟩` (Frobenius), so each
    /// pair `(i, j)` costs two such products and two dot products.
    #[inline(always)]
    fn rotary(
        &self,
        inertia: &Matrix3<f64>,
        weight: f64,
        scratch: &mut Scratch,
        out: &mut DMatrix<f64>,
    ) {
        let n = self.link.n;
        let (s, base, d2) = (self.station, self.base, self.second);
        let (cq, cv) = (self.cq, self.cv);
        let e3 = Vector3::z();
        let (omega, alpha) = (&base.omega, &base.alpha);
        let r = &s.pose.rotation;
        let r_dot = &s.rate.rotation;
        let mut r_ddot = s.convective.rotation;
        for (column, &ak) in s.d_rotation.iter().zip(self.ae) {
            r_ddot += column * ak;
        }
        let r_i = &s.d_rotation;
        let omega_s = r.transpose() * omega + axial_of_product(r, r_dot);
        let omega_s_dot = r_dot.transpose() * omega
            + r.transpose() * alpha
            + axial(&(r_dot.transpose() * r_dot + r.transpose() * r_ddot));
        // J x, by its diagonal when J is diagonal (the section and payload inertias are).
        let diagonal = inertia.diagonal();
        let is_diagonal = *inertia == Matrix3::from_diagonal(&diagonal);
        let inertia_times = |x: Vector3<f64>| {
            if is_diagonal {
                diagonal.component_mul(&x)
            } else {
                inertia * x
            }
        };
        let y = inertia_times(omega_s);
        let y_dot = inertia_times(omega_s_dot);
        let (y_cross, y_dot_cross) = (y.cross_matrix(), y_dot.cross_matrix());
        let axis = r.transpose() * e3;
        let axis_dot = r_dot.transpose() * e3;
        let j_axis = inertia_times(axis);
        let j_axis_dot = inertia_times(axis_dot);
        // ⟨R_{,ij}, B⟩ = (Ṙᵀ R_{,ij}) and (Rᵀ R_{,ij}) terms of δc_i·y, δW_i·ẏ by q_j, and
        // −(R_{,ij}ᵀ ω)·y.
        let b = r_dot * y_cross + 0.5 * r * y_dot_cross - omega * y.transpose();
        let e_r = 0.5 * cq * y_dot_cross + cv * y_cross;
        let e_p = cq * y_cross;
        let Scratch {
            p_r,
            t_r,
            e,
            f,
            g,
            w,
            c,
            ..
        } = scratch;
        for j in 0..n {
            let (rj, pj, qj) = (&r_i[j], &p_r[j], &t_r[j]);
            let rj_omega = transpose_times(rj, omega);
            let r_dot_rj = axial_of_product(r_dot, rj);
            let r_pj = axial_of_product(r, pj);
            w[j] = axial_of_product(r, rj);
            c[j] = 2.0 * r_dot_rj - rj_omega;
            // J δω_s and J δω̇_s by q_j and q̇_j (by q̈_j: 0 and J W_j), with
            // vect(skew(Aᵀ B)) = −vect(skew(Bᵀ A)): vect(skew(R_jᵀ Ṙ)) = −vect(skew(Ṙᵀ R_j)),
            // and P_jᵀ Ṙ + Ṙᵀ P_j, R_jᵀ Ṙ + Ṙᵀ R_j are symmetric (no axial part).
            let dws_q = inertia_times(rj_omega - r_dot_rj + r_pj);
            let dwsd_q = inertia_times(
                transpose_times(pj, omega)
                    + transpose_times(rj, alpha)
                    + axial_of_product(rj, &r_ddot)
                    + axial_of_product(r, qj),
            );
            let dws_v = inertia_times(w[j]);
            let dwsd_v = inertia_times(rj_omega + 2.0 * r_pj);
            f[j] = cq * dws_q + cv * dws_v;
            g[j] = cq * dwsd_q + cv * dwsd_v + dws_v;
            if self.root {
                // M = Ṙ y + R ẏ + ω × R y (y = J ω_s): δR = c_q R_{,j},
                // δṘ = c_q P_j + c_v R_{,j}, δy = f_j, δẏ = g_j.
                let d_r = cq * rj;
                let d_r_dot = cq * pj + cv * rj;
                scratch.root[j].1 += weight
                    * (d_r_dot * y
                        + r_dot * f[j]
                        + d_r * y_dot
                        + r * g[j]
                        + omega.cross(&(d_r * y + r * f[j])));
            }
            // ⟨R_{,i}, E_j⟩: δc_i·y and δW_i·ẏ by q_j (2 vect(skew(P_jᵀ R_i))·y,
            // vect(skew(R_jᵀ R_i))·ẏ) and δc_i·y by q̇_j (2 vect(skew(R_jᵀ R_i))·y).
            e[j] = rj * e_r + pj * e_p;
            // The hub row H = (Ṙᵀ e3)·J ω_s + (Rᵀ e3)·J ω̇_s by q_j, q̇_j, q̈_j.
            if let Some(h) = self.hub_column {
                let d_q = last_row(pj).dot(&y)
                    + axis_dot.dot(&dws_q)
                    + last_row(rj).dot(&y_dot)
                    + axis.dot(&dwsd_q);
                let d_v = last_row(rj).dot(&y) + axis_dot.dot(&dws_v) + axis.dot(&dwsd_v);
                let d_a = axis.dot(&dws_v);
                out[(h, j)] += weight * (d_a + cv * d_v + cq * d_q);
            }
        }
        // ⟨R_{,ij}, B⟩ is symmetric in (i, j): once a pair.
        for i in 0..n {
            let first = d2.index(i, i);
            for j in i..n {
                let symmetric = cq * d2.rotation[first + j - i].dot(&b);
                out[(i, j)] +=
                    weight * (symmetric + r_i[i].dot(&e[j]) + c[i].dot(&f[j]) + w[i].dot(&g[j]));
                if j != i {
                    out[(j, i)] += weight
                        * (symmetric + r_i[j].dot(&e[i]) + c[j].dot(&f[i]) + w[j].dot(&g[i]));
                }
            }
        }
        let Some(h) = self.hub_column else { return };
        // By θ̇ (ω = θ̇ e3: δω_s = Rᵀe3, δω̇_s = Ṙᵀe3, δc_i = −R_iᵀ e3) and θ̈ (δω̇_s = Rᵀe3).
        for i in 0..n {
            let d_v = -last_row(&r_i[i]).dot(&y) + c[i].dot(&j_axis) + w[i].dot(&j_axis_dot);
            let d_a = w[i].dot(&j_axis);
            out[(i, h)] += weight * (d_a + cv * d_v);
        }
        let d_v = axis_dot.dot(&j_axis) + axis.dot(&j_axis_dot);
        let d_a = axis.dot(&j_axis);
        out[(h, h)] += weight * (d_a + cv * d_v);
    }
}
