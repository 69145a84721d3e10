//! The equations of motion of a flexible link on a hub turning about the body axis `e3`
//! (THEORY.md, "Energies and equations of motion"), assembled from generated kinematics.
//!
//! The body (hub) frame turns by `θ(t)` about the inertial `Z = e3`; the beam root sits at
//! `r e1`. A point of the neutral axis is at `p(ξ) = r e1 + L (ξ e1 + u_k(ξ, q))` (body
//! components), its inertial velocity `V = ω × p + L u̇` and acceleration
//!
//! ```text
//! A = α × p + ω × (ω × p) + 2 ω × L u̇ + L (J q̈ + D²u[q̇, q̇]) − g_b,
//! ```
//!
//! with `J = ∂u/∂q`, `ω = θ̇ e3`, `α = θ̈ e3` and `g_b` gravity in body components. Kane's
//! form of the elastic equations is `∫ ρA L Jᵀ A dX1 + K q + c K q̇ = Q_ext`; the hub
//! angle, when torque-driven, adds `I_h θ̈ + ∫ ρA (e3 × p) · A dX1 = τ(t)`.
//!
//! Rotary inertia follows Lagrange's equations for `T_r = ½ ∫ ω_sᵀ J_ρ ω_s dX1` with the
//! section rate of the truncated kinematics, `ω_s = Rᵀ ω + vect(skew(Rᵀ Ṙ))` (THEORY.md):
//! for each elastic coordinate `d/dt ∂T_r/∂q̇_i − ∂T_r/∂q_i = ∫ (Ẇ_iᵀ J_ρ ω_s + W_iᵀ J_ρ ω̇_s
//! − (∂ω_s/∂q_i)ᵀ J_ρ ω_s) dX1` with `W_i = vect(skew(Rᵀ R_i))`. The mixed derivatives
//! `Ṙ_i = D²R[e_i, q̇]` come from the generated second directional derivatives by
//! polarisation, `D²R[a, b] = ¼ (D²R[a + b] − D²R[a − b])`, exact for the polynomial `R`.
//! A payload is the same at `ξ = 1` with a point mass and its inertia in the tip section.
//!
//! Spatial integrals use a Gauss–Legendre rule exact for the integrands: with trial
//! functions of degree `d` and order `m`, `u` has degree `m(d + 1) + 1` in `ξ` and `R`
//! degree `m(d + 1)`, so `m(d + 1) + 2` points integrate the translational terms and
//! `2m(d + 1) + 1` the rotary ones exactly. The stiffness `K_ik = (S_f / L) ∫ ψ_i ψ_k dξ`
//! (curvatures, `S_f` = GJ, EI2, EI3) or `κGA_f L ∫ ψ_i ψ_k dξ` (shear) uses the same rule.

use std::cell::RefCell;

use nalgebra::{DMatrix, DVector, Matrix3, Rotation3, Vector3};

use crate::reference::generic::GenericEvaluator;
use crate::simulator::integrator::SecondOrderSystem;
use crate::simulator::motion::BaseMotion;
use crate::simulator::{HubDrive, InitialShape, Link, TipLoad};
use crate::{Coordinate, Field, Kinematics, Pose};

/// Kinetic, strain and gravitational potential energy, in J.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Energies {
    /// `T`: beam, rotary inertia, payload and (torque-driven) hub.
    pub kinetic: f64,
    /// `U = ½ qᵀ K q`.
    pub strain: f64,
    /// Gravitational potential `−∫ g · r dm` (0 without gravity).
    pub potential: f64,
}

impl Energies {
    /// `T + U + V`.
    pub fn total(&self) -> f64 {
        self.kinetic + self.strain + self.potential
    }
}

/// What a simulation records at each step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Observables {
    /// Hub angle `θ`, rad.
    pub hub_angle: f64,
    /// Tip displacement `L u_k(1)` in the hub frame, m.
    pub tip_displacement: Vector3<f64>,
    /// Tip section rotation as a rotation vector (axis × angle, from the nearest rotation
    /// to `R_ek(1)`), rad.
    pub tip_rotation: Vector3<f64>,
    /// Torque driving the hub, N m (the prescribed motion's reaction, or the applied torque).
    pub hub_torque: f64,
}

/// A flexible link's equations of motion: its kinematics, parameters and Gauss rule.
pub struct FlexibleLink {
    kinematics: Box<dyn Kinematics>,
    n: usize,
    length: f64,
    rho_a: f64,
    radius: f64,
    rotary: Option<Matrix3<f64>>,
    payload: Option<(f64, Matrix3<f64>)>,
    gravity: Option<Vector3<f64>>,
    load: Option<TipLoad>,
    hub: HubDrive,
    stiffness: DMatrix<f64>,
    damping: f64,
    gauss: Vec<(f64, f64)>,
    initial_q: Vec<f64>,
    tip_rotation: f64,
    /// The generic recursion at order `m + 1`, for the next series term (none at the
    /// generator's highest order).
    next_term: Option<RefCell<GenericEvaluator>>,
}

/// Kinematics at one station: pose, Jacobian columns, `D[q̇]`, `D²[q̇, q̇]`.
struct Station {
    pose: Pose,
    d_rotation: Vec<Matrix3<f64>>,
    d_displacement: Vec<Vector3<f64>>,
    rate: Pose,
    convective: Pose,
}

/// `vect(skew(A)) = ½ (A₃₂ − A₂₃, A₁₃ − A₃₁, A₂₁ − A₁₂)`.
fn axial(a: &Matrix3<f64>) -> Vector3<f64> {
    0.5 * Vector3::new(
        a[(2, 1)] - a[(1, 2)],
        a[(0, 2)] - a[(2, 0)],
        a[(1, 0)] - a[(0, 1)],
    )
}

/// Gauss–Legendre nodes and weights on `[0, 1]`, by Newton's method on `P_n`.
pub fn gauss_legendre(n: usize) -> Vec<(f64, f64)> {
    let mut rule = Vec::with_capacity(n);
    for i in 0..n {
        let mut x = (std::f64::consts::PI * (i as f64 + 0.75) / (n as f64 + 0.5)).cos();
        let mut derivative = 1.0;
        for _ in 0..100 {
            let (mut p0, mut p1) = (1.0, x);
            for k in 2..=n {
                let p2 = ((2 * k - 1) as f64 * x * p1 - (k - 1) as f64 * p0) / k as f64;
                p0 = p1;
                p1 = p2;
            }
            let (value, previous) = if n == 0 {
                (1.0, 0.0)
            } else if n == 1 {
                (x, 1.0)
            } else {
                (p1, p0)
            };
            derivative = n as f64 * (x * value - previous) / (x * x - 1.0);
            let dx = value / derivative;
            x -= dx;
            if dx.abs() < 1e-16 {
                break;
            }
        }
        let weight = 2.0 / ((1.0 - x * x) * derivative * derivative);
        rule.push((0.5 * (1.0 - x), 0.5 * weight));
    }
    rule.sort_by(|a, b| a.0.total_cmp(&b.0));
    rule
}

impl FlexibleLink {
    /// The flexible link `link` with the given kinematics (which must support
    /// `Kinematics::directional_at`: a model generated with dynamics, or the generic
    /// evaluator) and their coordinates. A compiled model is passed as
    /// `Box::new(variant.kinematics)`.
    ///
    /// # Errors
    /// A one-line message when the kinematics lack the dynamics stage or do not match the
    /// link's coordinates, or the initial shape does not fit them.
    pub fn new(
        link: &Link,
        kinematics: Box<dyn Kinematics>,
        coordinates: &[Coordinate],
    ) -> Result<FlexibleLink, String> {
        let n = coordinates.len();
        if kinematics.n_coordinates() != n {
            return Err(format!(
                "the kinematics have {} coordinates but the model {} has {n}",
                kinematics.n_coordinates(),
                link.name
            ));
        }
        let zero = vec![0.0; n];
        if kinematics.directional_at(0.5, &zero, &zero).is_none() {
            return Err(format!(
                "the kinematics of model {} have no dynamics stage (generate them with Model::dynamics(true))",
                link.name
            ));
        }
        let degree = coordinates
            .iter()
            .map(|c| c.chebyshev.len().saturating_sub(1))
            .max()
            .unwrap_or(0);
        let m = kinematics.order();
        let translational_points = m * (degree + 1) + 2;
        let rotary_points = if link.rotary_inertia.is_some() || link.payload.is_some() {
            2 * m * (degree + 1) + 1
        } else {
            0
        };
        let gauss = gauss_legendre(translational_points.max(rotary_points).max(degree + 1));
        let length = link.length;
        let modulus = link.stiffness;
        let mut stiffness = DMatrix::zeros(n, n);
        for i in 0..n {
            for k in 0..n {
                let (ci, ck) = (&coordinates[i], &coordinates[k]);
                if ci.field != ck.field {
                    continue;
                }
                let modulus = match ci.field {
                    Field::K1 => modulus.gj / length,
                    Field::K2 => modulus.ei[0] / length,
                    Field::K3 => modulus.ei[1] / length,
                    Field::Phi12 => modulus.kga[0] * length,
                    Field::Phi13 => modulus.kga[1] * length,
                };
                let integral: f64 = gauss
                    .iter()
                    .map(|&(x, w)| w * ci.trial(x) * ck.trial(x))
                    .sum();
                stiffness[(i, k)] = modulus * integral;
            }
        }
        let (initial_q, tip_rotation) = match &link.initial {
            InitialShape::Coordinates(q) if !q.is_empty() => {
                if q.len() != n {
                    return Err(format!(
                        "initial.q has {} values but the model has {n} coordinates",
                        q.len()
                    ));
                }
                (q.clone(), 0.0)
            }
            InitialShape::Coordinates(_) | InitialShape::Rest => (vec![0.0; n], 0.0),
            InitialShape::TipRotation(angle) => (vec![0.0; n], *angle),
        };
        let mut flexible = FlexibleLink {
            kinematics,
            n,
            length,
            rho_a: link.rho_a,
            radius: link.hub_radius,
            rotary: link
                .rotary_inertia
                .map(|rho_i| Matrix3::from_diagonal(&Vector3::from(rho_i))),
            payload: link
                .payload
                .map(|p| (p.mass, Matrix3::from_diagonal(&Vector3::from(p.inertia)))),
            gravity: link.gravity.map(Vector3::from),
            load: link.load,
            hub: link.hub,
            stiffness,
            damping: link.damping,
            gauss,
            initial_q,
            tip_rotation: 0.0,
            next_term: GenericEvaluator::new(coordinates, m + 1)
                .ok()
                .map(RefCell::new),
        };
        if tip_rotation != 0.0 {
            flexible.initial_q = flexible.lowest_mode_with_tip_rotation(tip_rotation)?;
        }
        flexible.tip_rotation = tip_rotation;
        Ok(flexible)
    }

    /// Number of second-order coordinates: the elastic ones, plus the hub angle (last)
    /// when the hub is torque-driven.
    pub fn dimension(&self) -> usize {
        self.n + usize::from(self.torque_driven())
    }

    /// The number of elastic coordinates.
    pub fn elastic_coordinates(&self) -> usize {
        self.n
    }

    /// `true` when the hub angle is a coordinate.
    pub fn torque_driven(&self) -> bool {
        matches!(self.hub, HubDrive::Torque { .. })
    }

    /// Beam length `L`, m.
    pub fn length(&self) -> f64 {
        self.length
    }

    /// The constant stiffness matrix `K` of the elastic coordinates.
    pub fn stiffness(&self) -> &DMatrix<f64> {
        &self.stiffness
    }

    /// The Gauss rule on `[0, 1]` used for the spatial integrals.
    pub fn gauss_rule(&self) -> &[(f64, f64)] {
        &self.gauss
    }

    /// Initial `(q, q̇)` from the link's initial shape (hub angle 0, at rest).
    pub fn initial_state(&self) -> (DVector<f64>, DVector<f64>) {
        let mut q = DVector::zeros(self.dimension());
        q.rows_mut(0, self.n).copy_from_slice(&self.initial_q);
        (q, DVector::zeros(self.dimension()))
    }

    /// The hub angle, rate and acceleration at `t` for the state `(q, v, a)`.
    fn hub_state(
        &self,
        t: f64,
        q: &DVector<f64>,
        v: &DVector<f64>,
        a: &DVector<f64>,
    ) -> (f64, f64, f64) {
        match &self.hub {
            HubDrive::Prescribed(p) => {
                let s = p.state(t);
                (s.angle, s.rate, s.acceleration)
            }
            HubDrive::Torque { .. } => (q[self.n], v[self.n], a[self.n]),
        }
    }

    /// The base motion of this hub: rotation about `e3` by `θ(t)`, origin fixed.
    fn hub_kinematics(&self, angle: f64, rate: f64, acceleration: f64) -> BaseMotion {
        let gravity_body = match self.gravity {
            // g_b = R_z(θ)ᵀ g.
            Some(g) => {
                let (s, c) = angle.sin_cos();
                Vector3::new(c * g.x + s * g.y, -s * g.x + c * g.y, g.z)
            }
            None => Vector3::zeros(),
        };
        BaseMotion {
            omega: Vector3::new(0.0, 0.0, rate),
            alpha: Vector3::new(0.0, 0.0, acceleration),
            origin_acceleration: Vector3::zeros(),
            gravity: gravity_body,
        }
    }

    fn station(&self, xi: f64, q: &[f64], v: &[f64]) -> Station {
        let mut d_rotation = vec![Matrix3::zeros(); self.n];
        let mut d_displacement = vec![Vector3::zeros(); self.n];
        let pose = self
            .kinematics
            .jacobian_at(xi, q, &mut d_rotation, &mut d_displacement);
        let [_, rate, convective] = self
            .kinematics
            .directional_at(xi, q, v)
            .expect("checked in new");
        Station {
            pose,
            d_rotation,
            d_displacement,
            rate,
            convective,
        }
    }

    /// The neutral-axis point at a station: position `p = r e1 + L (ξ e1 + u)`, inertial
    /// velocity `V = ω × p + L u̇` and acceleration
    /// `A = a_0 + α × p + ω × (ω × p) + 2 ω × L u̇ + L (J q̈ + D²u[q̇, q̇]) − g_b`
    /// (body components), for the elastic accelerations `ae`.
    fn point(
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

    /// `D²R[e_i, v]` for every coordinate, by polarisation of `D²R[w, w]`.
    fn mixed_rotation(&self, xi: f64, q: &[f64], v: &[f64]) -> Vec<Matrix3<f64>> {
        let speed = v.iter().map(|x| x * x).sum::<f64>().sqrt();
        if speed == 0.0 {
            return vec![Matrix3::zeros(); self.n];
        }
        (0..self.n)
            .map(|i| {
                let direction = |sign: f64| -> Vec<f64> {
                    let mut w: Vec<f64> = v.iter().map(|x| sign * x / speed).collect();
                    w[i] += 1.0;
                    w
                };
                let plus = self
                    .kinematics
                    .directional_at(xi, q, &direction(1.0))
                    .expect("checked in new")[2]
                    .rotation;
                let minus = self
                    .kinematics
                    .directional_at(xi, q, &direction(-1.0))
                    .expect("checked in new")[2]
                    .rotation;
                // D²R[e_i + v̂] − D²R[e_i − v̂] = 4 D²R[e_i, v̂], and D²R[e_i, v] = |v| D²R[e_i, v̂].
                (plus - minus) * (0.25 * speed)
            })
            .collect()
    }

    /// The left-hand side of the equations without the elastic and applied terms:
    /// the inertia forces of every coordinate (elastic first, then the hub row, which is
    /// always computed: for a prescribed hub it is the driving torque's reaction), and
    /// the energies.
    fn inertia(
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
        let l = self.length;
        let e3 = Vector3::z();
        let mut forces = DVector::zeros(n);
        let mut hub_row = 0.0;
        let mut energies = Energies::default();
        // The rotary contribution (Lagrange form) of inertia `inertia` (per length × L dξ
        // weight, or a point inertia) at a station.
        let rotary = |s: &Station,
                      xi: f64,
                      inertia: &Matrix3<f64>,
                      weight: f64,
                      forces: &mut DVector<f64>,
                      hub_row: &mut f64|
         -> f64 {
            let r = &s.pose.rotation;
            let r_dot = &s.rate.rotation;
            let mixed = self.mixed_rotation(xi, qe, ve);
            let mut r_ddot = s.convective.rotation;
            for (column, &ak) in s.d_rotation.iter().zip(ae) {
                r_ddot += column * ak;
            }
            let omega_s = r.transpose() * hub.omega + axial(&(r.transpose() * r_dot));
            let omega_s_dot = r_dot.transpose() * hub.omega
                + r.transpose() * hub.alpha
                + axial(&(r_dot.transpose() * r_dot + r.transpose() * r_ddot));
            let momentum = inertia * omega_s;
            let momentum_rate = inertia * omega_s_dot;
            for i in 0..n {
                let r_i = &s.d_rotation[i];
                let w_i = axial(&(r.transpose() * r_i));
                let w_i_dot = axial(&(r_dot.transpose() * r_i + r.transpose() * mixed[i]));
                let d_omega = r_i.transpose() * hub.omega
                    + axial(&(r_i.transpose() * r_dot + r.transpose() * mixed[i]));
                forces[i] += weight
                    * (w_i_dot.dot(&momentum) + w_i.dot(&momentum_rate) - d_omega.dot(&momentum));
            }
            // Hub row: ∂ω_s/∂θ̇ = Rᵀ e3, its rate Ṙᵀ e3 (T does not depend on θ).
            *hub_row += weight
                * ((r_dot.transpose() * e3).dot(&momentum)
                    + (r.transpose() * e3).dot(&momentum_rate));
            0.5 * weight * omega_s.dot(&momentum)
        };
        for &(xi, w) in &self.gauss {
            let s = self.station(xi, qe, ve);
            let (p, velocity, accel) = self.point(&s, xi, &hub, ae);
            let mass = self.rho_a * l * w;
            for i in 0..n {
                forces[i] += mass * l * s.d_displacement[i].dot(&accel);
            }
            hub_row += mass * e3.cross(&p).dot(&accel);
            energies.kinetic += 0.5 * mass * velocity.norm_squared();
            energies.potential -= mass * hub.gravity.dot(&p);
            if let Some(inertia) = &self.rotary {
                energies.kinetic += rotary(&s, xi, inertia, l * w, &mut forces, &mut hub_row);
            }
        }
        if let Some((mass, inertia)) = &self.payload {
            let s = self.station(1.0, qe, ve);
            let (p, velocity, accel) = self.point(&s, 1.0, &hub, ae);
            for i in 0..n {
                forces[i] += mass * l * s.d_displacement[i].dot(&accel);
            }
            hub_row += mass * e3.cross(&p).dot(&accel);
            energies.kinetic += 0.5 * mass * velocity.norm_squared();
            energies.potential -= mass * hub.gravity.dot(&p);
            energies.kinetic += rotary(&s, 1.0, inertia, 1.0, &mut forces, &mut hub_row);
        }
        let k_q = &self.stiffness * DVector::from_column_slice(qe);
        energies.strain = 0.5 * k_q.dot(&DVector::from_column_slice(qe));
        if let HubDrive::Torque { inertia, .. } = &self.hub {
            hub_row += inertia * acceleration;
            energies.kinetic += 0.5 * inertia * rate * rate;
        }
        (forces, hub_row, energies)
    }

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
        // Translational terms of a point of mass `mass` at a station.
        let translational = |s: &Station, xi: f64, mass: f64, out: &mut DMatrix<f64>| {
            let columns: Vec<Vector3<f64>> = s.d_displacement.iter().map(|j| l * j).collect();
            // ∂A/∂q_k (base-motion part) and ∂A/∂v_k.
            let d_q: Vec<Vector3<f64>> = columns
                .iter()
                .map(|g| base.alpha.cross(g) + base.omega.cross(&base.omega.cross(g)))
                .collect();
            let d_v: Vec<Vector3<f64>> =
                columns.iter().map(|g| 2.0 * base.omega.cross(g)).collect();
            for i in 0..n {
                for k in 0..n {
                    out[(i, k)] += mass * columns[i].dot(&(columns[k] + cv * d_v[k] + cq * d_q[k]));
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
                out[(h, i)] += mass
                    * (arm.dot(&(columns[i] + cv * d_v[i] + cq * d_q[i]))
                        + cq * e3.cross(&columns[i]).dot(&accel));
            }
            out[(h, h)] += mass * arm.dot(&hub_direction);
        };
        // Rotary terms (∂/∂a only) of inertia `inertia` with weight `weight`.
        let rotary = |s: &Station, inertia: &Matrix3<f64>, weight: f64, out: &mut DMatrix<f64>| {
            let r = &s.pose.rotation;
            let w: Vec<Vector3<f64>> = s
                .d_rotation
                .iter()
                .map(|r_i| axial(&(r.transpose() * r_i)))
                .collect();
            let jw: Vec<Vector3<f64>> = w.iter().map(|w| inertia * w).collect();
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
        for &(xi, w) in &self.gauss {
            let s = self.station(xi, qe, ve);
            translational(&s, xi, self.rho_a * l * w, out);
            if let Some(inertia) = &self.rotary {
                rotary(&s, inertia, l * w, out);
            }
        }
        if let Some((mass, inertia)) = &self.payload {
            let s = self.station(1.0, qe, ve);
            translational(&s, 1.0, *mass, out);
            rotary(&s, inertia, 1.0, out);
        }
        let elastic = cq + cv * self.damping;
        for i in 0..n {
            for k in 0..n {
                out[(i, k)] += elastic * self.stiffness[(i, k)];
            }
        }
        if let (Some(h), HubDrive::Torque { inertia, .. }) = (hub_column, &self.hub) {
            out[(h, h)] += inertia;
        }
    }

    /// The a-posteriori estimate of the truncation error at the tip: the largest entry of
    /// the next series term, `max(|R_ek(m+1)(1)|, |u_k(m+1)(1)|)` at the elastic
    /// coordinates of `q`: from the generated code's `next_term` where the kinematics
    /// provide it, else by the generic recursion at order `m + 1`. `None` at order 64.
    pub fn truncation_estimate(&self, q: &[f64]) -> Option<f64> {
        let q = &q[..self.n];
        if let Some(term) = self.kinematics.next_term(q) {
            return Some(term.rotation.amax().max(term.displacement.amax()));
        }
        let mut evaluator = self.next_term.as_ref()?.borrow_mut();
        evaluator.pose(1.0, q);
        let (rotation, displacement) = evaluator.terms().last()?;
        Some(rotation.amax().max(displacement.amax()))
    }

    /// The mass matrix `M(q) = ∂r/∂a` (exact; see [`FlexibleLink::generated_iteration_matrix`]).
    pub fn mass_matrix(&self, t: f64, q: &DVector<f64>, v: &DVector<f64>) -> DMatrix<f64> {
        let dimension = self.dimension();
        let mut out = DMatrix::zeros(dimension, dimension);
        let a = DVector::zeros(dimension);
        self.generated_iteration_matrix(t, q, v, &a, 0.0, 0.0, &mut out);
        out
    }

    /// Generalised forces of the tip load at `t`: `Q_i = L J_i(1)·F + W_i(1)·M_s`.
    fn tip_load(&self, t: f64, q: &[f64]) -> DVector<f64> {
        let mut out = DVector::zeros(self.n);
        let Some(load) = &self.load else { return out };
        let factor = load.profile.factor(t);
        if factor == 0.0 {
            return out;
        }
        let mut d_rotation = vec![Matrix3::zeros(); self.n];
        let mut d_displacement = vec![Vector3::zeros(); self.n];
        let pose = self
            .kinematics
            .tip_jacobian(q, &mut d_rotation, &mut d_displacement);
        let r = pose.rotation;
        let (force, moment) = (
            Vector3::from(load.force) * factor,
            Vector3::from(load.moment) * factor,
        );
        // Dead loads are fixed in the hub frame; follower loads turn with the tip section.
        let force_body = if load.follower { r * force } else { force };
        let moment_section = if load.follower {
            moment
        } else {
            r.transpose() * moment
        };
        for i in 0..self.n {
            let w_i = axial(&(r.transpose() * d_rotation[i]));
            out[i] = self.length * d_displacement[i].dot(&force_body) + w_i.dot(&moment_section);
        }
        out
    }

    /// Energies at `(t, q, q̇)`.
    pub fn energies(&self, t: f64, q: &DVector<f64>, v: &DVector<f64>) -> Energies {
        let a = DVector::zeros(self.dimension());
        self.inertia(t, q, v, &a).2
    }

    /// Recorded quantities at `(t, q, q̇, q̈)`.
    pub fn observe(
        &self,
        t: f64,
        q: &DVector<f64>,
        v: &DVector<f64>,
        a: &DVector<f64>,
    ) -> Observables {
        let (angle, _, _) = self.hub_state(t, q, v, a);
        let tip = self.kinematics.tip(&q.as_slice()[..self.n]);
        let rotation = Rotation3::from_matrix_eps(&tip.rotation, 1e-12, 100, Rotation3::identity());
        let hub_torque = match &self.hub {
            HubDrive::Torque { profile, .. } => profile.torque(t),
            HubDrive::Prescribed(_) => self.inertia(t, q, v, a).1,
        };
        Observables {
            hub_angle: angle,
            tip_displacement: self.length * tip.displacement,
            tip_rotation: rotation.scaled_axis(),
            hub_torque,
        }
    }

    /// The lowest mode of the linearised, non-rotating link (`K x = λ M(0) x`), scaled so
    /// that its tip rotation angle is `angle`.
    fn lowest_mode_with_tip_rotation(&self, angle: f64) -> Result<Vec<f64>, String> {
        let n = self.n;
        let zero = DVector::zeros(self.dimension());
        let mut mass = DMatrix::zeros(n, n);
        for k in 0..n {
            let mut a = zero.clone();
            a[k] = 1.0;
            let (with, _, _) = self.inertia(0.0, &zero, &zero, &a);
            let (without, _, _) = self.inertia(0.0, &zero, &zero, &zero);
            mass.set_column(k, &(with - without));
        }
        let cholesky = mass.clone().cholesky().ok_or_else(|| {
            "the mass matrix is not positive definite: add rotary_inertia for shear and torsion"
                .to_string()
        })?;
        let l_inv = cholesky.l().try_inverse().ok_or("singular mass matrix")?;
        let reduced = &l_inv * &self.stiffness * l_inv.transpose();
        let eigen = nalgebra::SymmetricEigen::new((&reduced + reduced.transpose()) * 0.5);
        let lowest = eigen.eigenvalues.imin();
        let shape = l_inv.transpose() * eigen.eigenvectors.column(lowest);
        // Tip rotation of the linearised kinematics: W(1) x at q = 0.
        let mut d_rotation = vec![Matrix3::zeros(); n];
        let mut d_displacement = vec![Vector3::zeros(); n];
        self.kinematics
            .tip_jacobian(&vec![0.0; n], &mut d_rotation, &mut d_displacement);
        let mut tip = Vector3::zeros();
        for i in 0..n {
            tip += axial(&d_rotation[i]) * shape[i];
        }
        if tip.norm() == 0.0 {
            return Err("the lowest mode has no tip rotation: give initial.q instead of initial.tip_rotation".into());
        }
        let scale = angle / tip.norm();
        Ok(shape.iter().map(|x| x * scale).collect())
    }
}

impl SecondOrderSystem for FlexibleLink {
    fn dimension(&self) -> usize {
        FlexibleLink::dimension(self)
    }

    /// `r = inertia forces + K q + c K q̇ − Q_ext` (and, with a torque-driven hub,
    /// `I_h θ̈ + hub inertia − τ(t)`).
    fn residual(
        &mut self,
        t: f64,
        q: &DVector<f64>,
        v: &DVector<f64>,
        a: &DVector<f64>,
        out: &mut DVector<f64>,
    ) {
        let n = self.n;
        let (forces, hub_row, _) = self.inertia(t, q, v, a);
        let qe = DVector::from_column_slice(&q.as_slice()[..n]);
        let ve = DVector::from_column_slice(&v.as_slice()[..n]);
        let elastic = &self.stiffness * (qe + ve * self.damping);
        let load = self.tip_load(t, &q.as_slice()[..n]);
        for i in 0..n {
            out[i] = forces[i] + elastic[i] - load[i];
        }
        if let HubDrive::Torque { profile, .. } = &self.hub {
            out[n] = hub_row - profile.torque(t);
        }
    }

    /// [`FlexibleLink::generated_iteration_matrix`].
    fn iteration_matrix(
        &mut self,
        t: f64,
        q: &DVector<f64>,
        v: &DVector<f64>,
        a: &DVector<f64>,
        coefficient_q: f64,
        coefficient_v: f64,
        out: &mut DMatrix<f64>,
    ) {
        self.generated_iteration_matrix(t, q, v, a, coefficient_q, coefficient_v, out);
    }
}
