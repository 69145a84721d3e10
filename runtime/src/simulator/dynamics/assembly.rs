//! The equations of motion at the Gauss points: the kinematics at a station, the
//! acceleration of a neutral-axis point, the inertia forces (Kane's form; rotary inertia
//! and payload by Lagrange's form) with the energies, and the tip load.

use nalgebra::{DMatrix, DVector, Matrix3, Vector3};

use super::{Energies, FlexibleLink, Station, axial, axial_of_product};
use crate::Pose;
use crate::simulator::HubDrive;
use crate::simulator::chain::RootSums;
use crate::simulator::motion::BaseMotion;

impl FlexibleLink {
    /// The stations of the Gauss rule, then the tip when there is a payload, at `(q, v)`
    /// (from the Taylor table on the fused assembly):
    /// kept from the last call at the same `(q, v)` (Newton evaluates the residual and
    /// then the iteration matrix at the same state).
    pub(super) fn stations(&self, q: &[f64], v: &[f64]) -> std::cell::Ref<'_, Vec<Station>> {
        {
            let cache = self.station_cache.borrow();
            if cache.0 == q && cache.1 == v && !cache.2.is_empty() {
                return std::cell::Ref::map(cache, |c| &c.2);
            }
        }
        {
            let mut cache = self.station_cache.borrow_mut();
            let count = self.gauss.len() + usize::from(self.payload.is_some());
            match &self.taylor {
                // The fused assembly: the Gauss points, then the tip, from the table, into
                // the cached stations' buffers.
                Some(table) => {
                    cache
                        .2
                        .resize_with(count, || Station::buffers(self.n, true));
                    super::fused::stations_into(table, q, v, &mut cache.2, self.wide());
                }
                // The Gauss-point path: the stations into the cached buffers.
                None => {
                    cache
                        .2
                        .resize_with(count, || Station::buffers(self.n, false));
                    if self.shares_stations {
                        self.stations_at_once_into(q, v, &mut cache.2);
                    } else {
                        for (s, xi) in cache.2.iter_mut().zip(self.tangent_stations()) {
                            self.station_into(xi, q, v, s);
                        }
                    }
                }
            }
            cache.0.clear();
            cache.0.extend_from_slice(q);
            cache.1.clear();
            cache.1.extend_from_slice(v);
        }
        std::cell::Ref::map(self.station_cache.borrow(), |c| &c.2)
    }

    /// The first `out.len()` stations of the exact tangent (the Gauss points, then the
    /// tip) from one call of the kinematics' `stations_at` (kinematics that share the work
    /// between stations), through the link's buffers.
    fn stations_at_once_into(&self, q: &[f64], v: &[f64], out: &mut [Station]) {
        let (n, count) = (self.n, out.len());
        let mut work = self.stations_work.borrow_mut();
        let (xis, poses, d_rotation, d_displacement) = &mut *work;
        // The stations are the link's: set once.
        if xis.len() != count {
            xis.clear();
            xis.extend(self.tangent_stations().take(count));
        }
        poses.resize(count, [Pose::identity(); 3]);
        d_rotation.resize(count * n, Matrix3::zeros());
        d_displacement.resize(count * n, Vector3::zeros());
        let shared = self.kinematics.stations_at(
            xis,
            q,
            v,
            &mut poses[..count],
            &mut d_rotation[..count * n],
            &mut d_displacement[..count * n],
        );
        debug_assert!(shared, "checked in FlexibleLink::new");
        for (g, (station, &[pose, rate, convective])) in
            out.iter_mut().zip(poses.iter()).enumerate()
        {
            station.pose = pose;
            station.rate = rate;
            station.convective = convective;
            station
                .d_rotation
                .copy_from_slice(&d_rotation[g * n..(g + 1) * n]);
            station
                .d_displacement
                .copy_from_slice(&d_displacement[g * n..(g + 1) * n]);
        }
    }

    /// The station at `ξ = xi` into `out` (whose columns have `n` entries).
    fn station_into(&self, xi: f64, q: &[f64], v: &[f64], out: &mut Station) {
        out.pose = self
            .kinematics
            .jacobian_at(xi, q, &mut out.d_rotation, &mut out.d_displacement);
        let [_, rate, convective] = self
            .kinematics
            .directional_at(xi, q, v)
            .expect("checked in new");
        out.rate = rate;
        out.convective = convective;
    }

    /// The neutral-axis point at a station: position `p = r e1 + L (ξ e1 + u)`, inertial
    /// velocity `V = ω × p + L u̇` and acceleration
    /// `A = a_0 + α × p + ω × (ω × p) + 2 ω × L u̇ + L (J q̈ + D²u[q̇, q̇]) − g_b`
    /// (body components), for the elastic accelerations `ae`.
    #[inline(always)]
    pub(super) fn point(
        &self,
        s: &Station,
        xi: f64,
        base: &BaseMotion,
        ae: &[f64],
    ) -> (Vector3<f64>, Vector3<f64>, Vector3<f64>) {
        let l = self.length;
        let p = Vector3::new(self.radius + l * xi, 0.0, 0.0) + l * s.pose.displacement;
        let p_dot = l * s.rate.displacement;
        let mut j_a = Vector3::zeros();
        for (column, &ak) in s.d_displacement.iter().zip(ae) {
            j_a += column * ak;
        }
        let accel = base.origin_acceleration
            + base.alpha.cross(&p)
            + base.omega.cross(&base.omega.cross(&p))
            + 2.0 * base.omega.cross(&p_dot)
            + l * (j_a + s.convective.displacement)
            - base.gravity;
        let velocity = base.omega.cross(&p) + p_dot;
        (p, velocity, accel)
    }

    /// The left-hand side of the equations without the elastic and applied terms:
    /// the inertia forces of every coordinate (elastic first, then the hub row, which is
    /// always computed: for a prescribed hub it is the driving torque's reaction), and
    /// the energies.
    pub(super) fn inertia(
        &self,
        t: f64,
        q: &DVector<f64>,
        v: &DVector<f64>,
        a: &DVector<f64>,
    ) -> (DVector<f64>, f64, Energies) {
        let n = self.n;
        let (angle, rate, acceleration) = self.hub_state(t, q, v, a);
        let hub = self.hub_kinematics(angle, rate, acceleration);
        let (qe, ve, ae) = (&q.as_slice()[..n], &v.as_slice()[..n], &a.as_slice()[..n]);
        let (forces, mut hub_row, mut energies) = self.gauss_inertia(&hub, qe, ve, ae);
        // (allocates: for the lowest mode and the reference paths only)
        if let HubDrive::Torque { inertia, .. } = &self.hub {
            hub_row += inertia * acceleration;
            energies.kinetic += 0.5 * inertia * rate * rate;
        }
        (forces, hub_row, energies)
    }

    /// The inertia forces of the elastic coordinates, the hub row (the moment about
    /// `e3`) and the energies (strain included) under the base motion `hub`, by the
    /// Gauss rule: the reference assembly.
    pub fn gauss_inertia(
        &self,
        hub: &BaseMotion,
        qe: &[f64],
        ve: &[f64],
        ae: &[f64],
    ) -> (DVector<f64>, f64, Energies) {
        let mut forces = DVector::zeros(self.n);
        let (hub_row, energies) = self.gauss_inertia_into(hub, qe, ve, ae, forces.as_mut_slice());
        (forces, hub_row, energies)
    }

    /// [`FlexibleLink::gauss_inertia`] with the forces written into `forces` (`n`
    /// entries): allocates nothing once the stations' buffers exist. In the AVX2 build
    /// where the link may use it (`gauss_inertia_pass`).
    pub(super) fn gauss_inertia_into(
        &self,
        hub: &BaseMotion,
        qe: &[f64],
        ve: &[f64],
        ae: &[f64],
        forces: &mut [f64],
    ) -> (f64, Energies) {
        gauss_inertia_pass(self, hub, qe, ve, ae, forces)
    }

    #[inline(always)]
    fn gauss_inertia_inline(
        &self,
        hub: &BaseMotion,
        qe: &[f64],
        ve: &[f64],
        ae: &[f64],
        forces: &mut [f64],
    ) -> (f64, Energies) {
        self.inertia_pass::<false>(hub, qe, ve, ae, forces, &mut RootSums::default())
    }

    /// [`FlexibleLink::gauss_inertia`] with, into `sums`, the sums a chain needs of the
    /// link ([`RootSums`]).
    pub(crate) fn chain_inertia_into(
        &self,
        base: &BaseMotion,
        qe: &[f64],
        ve: &[f64],
        ae: &[f64],
        forces: &mut [f64],
        sums: &mut RootSums,
    ) -> (f64, Energies) {
        *sums = RootSums::default();
        self.inertia_pass::<true>(base, qe, ve, ae, forces, sums)
    }

    /// The inertia pass: forces, hub row and energies, and with `ROOT` the root sums.
    #[inline(always)]
    fn inertia_pass<const ROOT: bool>(
        &self,
        hub: &BaseMotion,
        qe: &[f64],
        ve: &[f64],
        ae: &[f64],
        forces: &mut [f64],
        sums: &mut RootSums,
    ) -> (f64, Energies) {
        let l = self.length;
        let e3 = Vector3::z();
        forces.fill(0.0);
        let mut hub_row = 0.0;
        let mut energies = Energies::default();
        // The rotary contribution (Lagrange form) of inertia `inertia` (per length × L dξ
        // weight, or a point inertia) at a station.
        #[inline(always)]
        fn rotary<const ROOT: bool>(
            (hub, ae): (&BaseMotion, &[f64]),
            s: &Station,
            inertia: &Matrix3<f64>,
            weight: f64,
            forces: &mut [f64],
            hub_row: &mut f64,
            sums: &mut RootSums,
        ) -> f64 {
            let e3 = Vector3::z();
            let r = &s.pose.rotation;
            let r_dot = &s.rate.rotation;
            let mut r_ddot = s.convective.rotation;
            for (column, &ak) in s.d_rotation.iter().zip(ae) {
                r_ddot += column * ak;
            }
            let omega_s = r.transpose() * hub.omega + axial_of_product(r, r_dot);
            let omega_s_dot = r_dot.transpose() * hub.omega
                + r.transpose() * hub.alpha
                + axial(&(r_dot.transpose() * r_dot + r.transpose() * r_ddot));
            let momentum = inertia * omega_s;
            let momentum_rate = inertia * omega_s_dot;
            // Ẇ_i − ∂ω_s/∂q_i: the mixed derivative's `vect(skew(Rᵀ Ṙ_i))`, in both, cancels,
            // leaving `vect(skew(Ṙᵀ R_i − R_iᵀ Ṙ)) − R_iᵀ ω = 2 vect(skew(Ṙᵀ R_i)) − R_iᵀ ω`; so
            // F_i = (2 vect(skew(Ṙᵀ R_i)) − R_iᵀ ω)·J ω_s + vect(skew(Rᵀ R_i))·J ω̇_s
            //     = ⟨Ṙ [J ω_s]× + ½ R [J ω̇_s]× − ω (J ω_s)ᵀ, R_i⟩
            // (vect(skew(Aᵀ B))·y = ½ ⟨A [y]×, B⟩): one Frobenius product a coordinate.
            let projector = r_dot * momentum.cross_matrix()
                + 0.5 * r * momentum_rate.cross_matrix()
                - hub.omega * momentum.transpose();
            for (force, r_i) in forces.iter_mut().zip(&s.d_rotation) {
                *force += weight * projector.dot(r_i);
            }
            // Hub row: ∂ω_s/∂θ̇ = Rᵀ e3, its rate Ṙᵀ e3 (T does not depend on θ).
            *hub_row += weight
                * ((r_dot.transpose() * e3).dot(&momentum)
                    + (r.transpose() * e3).dot(&momentum_rate));
            if ROOT {
                // The section's angular momentum `h = R J ω_s` (base components) and the
                // rate of its inertial counterpart, `Ṙ J ω_s + R J ω̇_s + ω × h`.
                let h = r * momentum;
                sums.moment +=
                    weight * (r_dot * momentum + r * momentum_rate + hub.omega.cross(&h));
                sums.angular_momentum += weight * h;
            }
            0.5 * weight * omega_s.dot(&momentum)
        }
        // The root sums of a point mass `mass` at `p` with velocity and acceleration
        // (base components; the acceleration less gravity).
        #[inline(always)]
        fn root_point(
            sums: &mut RootSums,
            mass: f64,
            (p, velocity, accel): (&Vector3<f64>, &Vector3<f64>, &Vector3<f64>),
        ) {
            sums.mass += mass;
            sums.first_moment += mass * p;
            sums.momentum += mass * velocity;
            sums.angular_momentum += mass * p.cross(velocity);
            sums.force += mass * accel;
            sums.moment += mass * p.cross(accel);
        }
        let stations = self.stations(qe, ve);
        for (s, &(xi, w)) in stations.iter().zip(&self.gauss) {
            let (p, velocity, accel) = self.point(s, xi, hub, ae);
            let mass = self.rho_a * l * w;
            for (force, column) in forces.iter_mut().zip(&s.d_displacement) {
                *force += mass * l * column.dot(&accel);
            }
            hub_row += mass * e3.cross(&p).dot(&accel);
            energies.kinetic += 0.5 * mass * velocity.norm_squared();
            energies.potential -= mass * hub.gravity.dot(&p);
            if ROOT {
                root_point(sums, mass, (&p, &velocity, &accel));
            }
            if let Some(inertia) = &self.rotary {
                energies.kinetic +=
                    rotary::<ROOT>((hub, ae), s, inertia, l * w, forces, &mut hub_row, sums);
            }
        }
        if let Some((mass, inertia)) = &self.payload {
            let s = &stations[self.gauss.len()];
            let (p, velocity, accel) = self.point(s, 1.0, hub, ae);
            for (force, column) in forces.iter_mut().zip(&s.d_displacement) {
                *force += mass * l * column.dot(&accel);
            }
            hub_row += mass * e3.cross(&p).dot(&accel);
            energies.kinetic += 0.5 * mass * velocity.norm_squared();
            energies.potential -= mass * hub.gravity.dot(&p);
            if ROOT {
                root_point(sums, *mass, (&p, &velocity, &accel));
            }
            energies.kinetic +=
                rotary::<ROOT>((hub, ae), s, inertia, 1.0, forces, &mut hub_row, sums);
        }
        energies.strain = self.strain_energy(qe);
        (hub_row, energies)
    }

    /// Subtracts the generalised forces of the tip load at `t`,
    /// `Q_i = L J_i(1)·F + W_i(1)·M_s`, from `out` (`n` entries).
    /// The tip load at `t`: whether it follows the tip section, its force and its moment
    /// (scaled by the profile); `None` without a load or while the profile is zero.
    pub(super) fn tip_load_at(&self, t: f64) -> Option<(bool, Vector3<f64>, Vector3<f64>)> {
        let load = self.load.as_ref()?;
        let factor = load.profile.factor(t) * self.load_factor;
        (factor != 0.0).then(|| {
            (
                load.follower,
                Vector3::from(load.force) * factor,
                Vector3::from(load.moment) * factor,
            )
        })
    }

    /// The tip load's generalised force on the hub angle,
    /// `Q_θ = (e3 × p)·F_b + e3·M_b` (`p = r e1 + L (e1 + u(1))` the tip, `F_b`, `M_b`
    /// the load's hub-frame components: `R(1) f`, `R(1) m` for a follower load), and into
    /// `derivative`, when given, `∂Q_θ/∂q_j = (e3 × L u_{,j}(1))·F_b + (e3 × p)·∂F_b/∂q_j +
    /// e3·∂M_b/∂q_j` (`∂F_b/∂q_j = R_{,j}(1) f` for a follower load, else 0; the same for
    /// `M_b`). Both vanish without a load. Loads are fixed in the hub or the tip frame, so
    /// `∂Q/∂θ = 0`.
    pub(super) fn hub_load(&self, t: f64, q: &[f64], derivative: Option<&mut [f64]>) -> f64 {
        let Some((follower, force, moment)) = self.tip_load_at(t) else {
            if let Some(d) = derivative {
                d.fill(0.0);
            }
            return 0.0;
        };
        let mut buffers = self.tip_buffers.borrow_mut();
        let (d_rotation, d_displacement) = &mut *buffers;
        let pose = self.kinematics.tip_jacobian(q, d_rotation, d_displacement);
        let r = pose.rotation;
        let l = self.length;
        let e3 = Vector3::z();
        let p = Vector3::new(self.radius + l, 0.0, 0.0) + l * pose.displacement;
        let (force_body, moment_body) = if follower {
            (r * force, r * moment)
        } else {
            (force, moment)
        };
        let arm = e3.cross(&p);
        if let Some(d) = derivative {
            for (j, d_j) in d.iter_mut().enumerate() {
                let mut value = e3.cross(&(l * d_displacement[j])).dot(&force_body);
                if follower {
                    value += arm.dot(&(d_rotation[j] * force)) + e3.dot(&(d_rotation[j] * moment));
                }
                *d_j = value;
            }
        }
        arm.dot(&force_body) + e3.dot(&moment_body)
    }

    /// `out[h] −= c_q ∂Q_θ/∂q_j` in the hub row `h` of a torque-driven hub's iteration
    /// matrix ([`FlexibleLink::hub_load`]).
    pub(super) fn hub_load_stiffness(&self, t: f64, q: &[f64], cq: f64, out: &mut DMatrix<f64>) {
        if !self.torque_driven() || cq == 0.0 || self.load.is_none() {
            return;
        }
        let n = self.n;
        let mut derivative = self.hub_load_work.borrow_mut();
        self.hub_load(t, q, Some(&mut derivative[..]));
        for (j, d_j) in derivative.iter().enumerate() {
            out[(n, j)] -= cq * d_j;
        }
    }

    pub(crate) fn subtract_tip_load(&self, t: f64, q: &[f64], out: &mut [f64]) {
        let Some((follower, force, moment)) = self.tip_load_at(t) else {
            return;
        };
        let mut buffers = self.tip_buffers.borrow_mut();
        let (d_rotation, d_displacement) = &mut *buffers;
        let r = self
            .kinematics
            .tip_jacobian(q, d_rotation, d_displacement)
            .rotation;
        // Dead loads are fixed in the hub frame; follower loads turn with the tip section.
        let force_body = if follower { r * force } else { force };
        let moment_section = if follower {
            moment
        } else {
            r.transpose() * moment
        };
        for i in 0..self.n {
            let w_i = axial_of_product(&r, &d_rotation[i]);
            let load = self.length * d_displacement[i].dot(&force_body) + w_i.dot(&moment_section);
            self.note_terms(load.abs());
            out[i] -= load;
        }
    }
}

with_avx2_build! {
    /// [`FlexibleLink::gauss_inertia_into`], in the AVX2 build where the link may use it
    /// (`with_avx2_build!`).
    fn gauss_inertia_pass(
        link: &FlexibleLink,
        hub: &BaseMotion,
        qe: &[f64],
        ve: &[f64],
        ae: &[f64],
        forces: &mut [f64],
    ) -> (f64, Energies) = FlexibleLink::gauss_inertia_inline, if link.wide();
}
