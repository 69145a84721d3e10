//! The iteration matrix from the generated Jacobians, and the mass matrix.

use nalgebra::{DMatrix, DVector, Matrix3, Vector3};

use super::{FlexibleLink, Station, axial};
use crate::simulator::HubDrive;

impl FlexibleLink {
    /// The iteration matrix `S = M(q) + c_v (c K + G) + c_q (K + K_ω)` from the generated
    /// Jacobians `J = ∂u/∂q`, `W_i = vect(skew(Rᵀ R_i))`, written into `out`.
    ///
    /// - `M = ∂r/∂a`, exact: `∫ ρA L (L J_i)·(L J_k) dξ`, the rotary `∫ L W_iᵀ J_ρ W_k dξ`,
    ///   the payload's, and with a torque-driven hub the couplings through `e3 × p` and `Rᵀ e3`
    ///   and `I_h + ∫ ρA |e3 × p|² + …`.
    /// - `∂r/∂v`: the damping `c K` and the Coriolis coupling `2 ∫ ρA (L J_i)·(ω × L J_k)`
    ///   (and the hub rate's `∂A/∂θ̇`); the convective `2 D²u[e_k, q̇]` is left out.
    /// - `∂r/∂q`: `K`, the base-motion terms `∫ ρA (L J_i)·(α × L J_k + ω × (ω × L J_k))`,
    ///   the hub row's `(e3 × L J_k)·A` and gravity's `∂g_b/∂θ`; the terms with second
    ///   derivatives of the kinematics (`D²u[e_i, e_k]·A`, the rotary `∂/∂q`, follower
    ///   loads) are left out.
    ///
    /// The left-out terms are `O(h)` (in `c_v`) and `O(h²)` (in `c_q`) relative to `M`:
    /// Newton converges on this matrix (linearly, at a rate of that size); when it does not,
    /// the integrator falls back to [`FlexibleLink::refined_iteration_matrix`]
    /// (`SecondOrderSystem::refined_iteration_matrix`).
    #[allow(clippy::too_many_arguments)]
    pub fn generated_iteration_matrix(
        &self,
        t: f64,
        q: &DVector<f64>,
        v: &DVector<f64>,
        a: &DVector<f64>,
        coefficient_q: f64,
        coefficient_v: f64,
        out: &mut DMatrix<f64>,
    ) {
        let n = self.n;
        let (cq, cv) = (coefficient_q, coefficient_v);
        let hub_column = self.torque_driven().then_some(n);
        let (angle, rate, acceleration) = self.hub_state(t, q, v, a);
        let base = self.hub_kinematics(angle, rate, acceleration);
        let (qe, ve, ae) = (&q.as_slice()[..n], &v.as_slice()[..n], &a.as_slice()[..n]);
        let l = self.length;
        let e3 = Vector3::z();
        out.fill(0.0);
        // Translational terms of a point of mass `mass` at a station, with the tangent's
        // buffers for `L J_k` and `L J_k + c_v ∂A/∂v_k + c_q ∂A/∂q_k` (no allocation).
        let translational = |s: &Station,
                             xi: f64,
                             mass: f64,
                             (columns, directions): (&mut [Vector3<f64>], &mut [Vector3<f64>]),
                             out: &mut DMatrix<f64>| {
            for ((column, direction), j) in columns
                .iter_mut()
                .zip(directions.iter_mut())
                .zip(&s.d_displacement)
            {
                *column = l * j;
                let g = &*column;
                // ∂A/∂q_k (base-motion part) and ∂A/∂v_k.
                let d_q = base.alpha.cross(g) + base.omega.cross(&base.omega.cross(g));
                let d_v = 2.0 * base.omega.cross(g);
                *direction = g + cv * d_v + cq * d_q;
            }
            for i in 0..n {
                for k in 0..n {
                    out[(i, k)] += mass * columns[i].dot(&directions[k]);
                }
            }
            let Some(h) = hub_column else { return };
            let (p, _, accel) = self.point(s, xi, &base, ae);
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
        };
        // Rotary terms (∂/∂a only) of inertia `inertia` with weight `weight`, with the
        // buffers for `W_k` and `J W_k`.
        let rotary = |s: &Station,
                      inertia: &Matrix3<f64>,
                      weight: f64,
                      (w, jw): (&mut [Vector3<f64>], &mut [Vector3<f64>]),
                      out: &mut DMatrix<f64>| {
            let r = &s.pose.rotation;
            for ((w, jw), r_i) in w.iter_mut().zip(jw.iter_mut()).zip(&s.d_rotation) {
                *w = axial(&(r.transpose() * r_i));
                *jw = inertia * *w;
            }
            for i in 0..n {
                for k in 0..n {
                    out[(i, k)] += weight * w[i].dot(&jw[k]);
                }
            }
            if let Some(h) = hub_column {
                let axis = r.transpose() * e3;
                let j_axis = inertia * axis;
                for i in 0..n {
                    out[(i, h)] += weight * w[i].dot(&j_axis);
                    out[(h, i)] += weight * axis.dot(&jw[i]);
                }
                out[(h, h)] += weight * axis.dot(&j_axis);
            }
        };
        let mut scratch = self.tangent_work.borrow_mut();
        let stations = self.stations(qe, ve);
        for (s, &(xi, w)) in stations.iter().zip(&self.gauss) {
            translational(
                s,
                xi,
                self.rho_a * l * w,
                scratch.translation_buffers(),
                out,
            );
            if let Some(inertia) = &self.rotary {
                rotary(s, inertia, l * w, scratch.rotary_buffers(), out);
            }
        }
        if let Some((mass, inertia)) = &self.payload {
            let s = &stations[self.gauss.len()];
            translational(s, 1.0, *mass, scratch.translation_buffers(), out);
            rotary(s, inertia, 1.0, scratch.rotary_buffers(), out);
        }
        drop(scratch);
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

    /// The mass matrix `M(q) = ∂r/∂a` (exact; see [`FlexibleLink::generated_iteration_matrix`]).
    pub fn mass_matrix(&self, t: f64, q: &DVector<f64>, v: &DVector<f64>) -> DMatrix<f64> {
        let dimension = self.dimension();
        let mut out = DMatrix::zeros(dimension, dimension);
        let a = DVector::zeros(dimension);
        self.generated_iteration_matrix(t, q, v, &a, 0.0, 0.0, &mut out);
        out
    }
}
