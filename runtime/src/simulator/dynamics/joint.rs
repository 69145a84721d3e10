//! What a chain needs of a flexible link besides its inertia pass: the motion of its tip
//! section, which carries the next joint, and the elastic forces alone.

use nalgebra::{Matrix3, Vector3};

use super::FlexibleLink;

/// The tip of a link (body components): the point `p = r e1 + L (e1 + u(1))` and the
/// tip section's joint frame `Q`, the polar factor of the truncated `R = R_ek(1) = Q S`
/// (`S` symmetric positive definite), which is what the next joint turns about — with
/// their derivatives: `p_{,i} = L u_{,i}(1)`, `ṗ = L D u[q̇]`, `D²p[q̇, q̇]`, and the frame's
/// angular velocity `w` relative to the link's frame in its own components (`Qᵀ Q̇ = [w]×`):
///
/// ```text
/// A w = vee(Qᵀ Ṙ − Ṙᵀ Q),   A = tr(S) I − S,
/// w_{,i} = A⁻¹ vee(Qᵀ R_{,i} − R_{,i}ᵀ Q),
/// A ẇ|_{q̈=0} = vee(Qᵀ C − Cᵀ Q − [w]× B − Bᵀ [w]×) − Ȧ w,   B = Qᵀ Ṙ, C = D²R[q̇, q̇],
/// Ȧ = tr(Ṡ) I − Ṡ,   Ṡ = sym(B − [w]× S)
/// ```
///
/// (from `Qᵀ Ṙ − Ṙᵀ Q = [w]× S + S [w]× = [A w]×`). In plane (`R = diag(a, a, 1) + b [e3]×`)
/// `Q = R₃(φ)`, `φ = atan2(b, a)`, and these reduce to `w = φ̇ e3` with
/// `φ_{,i} = (a b_{,i} − b a_{,i})/ρ²`, `ρ² = a² + b²`, and
/// `D²φ[q̇, q̇] = (a D²b − b D²a)/ρ² − 2 φ̇ (a ȧ + b ḃ)/ρ²`, which the planar case uses.
#[derive(Clone, Debug)]
pub struct TipMotion {
    /// `p`, m.
    pub position: Vector3<f64>,
    /// `p_{,i}`, m per unit coordinate.
    pub d_position: Vec<Vector3<f64>>,
    /// `ṗ` relative to the link's frame, m/s.
    pub velocity: Vector3<f64>,
    /// `D²p[q̇, q̇]`, m/s².
    pub convective: Vector3<f64>,
    /// The joint frame `Q` (the polar factor of the truncated `R_ek(1)`).
    pub frame: Matrix3<f64>,
    /// `w_{,i}`, rad per unit coordinate, in the frame's components.
    pub d_frame: Vec<Vector3<f64>>,
    /// `w = Σ w_{,i} q̇_i`, rad/s.
    pub frame_rate: Vector3<f64>,
    /// `ẇ` at `q̈ = 0`, rad/s² (`ẇ = Σ w_{,i} q̈_i` plus this).
    pub frame_convective: Vector3<f64>,
    /// The truncated `R_ek(1)` (for loads that follow the tip section).
    pub rotation: Matrix3<f64>,
}

impl Default for TipMotion {
    fn default() -> TipMotion {
        TipMotion {
            position: Vector3::zeros(),
            d_position: Vec::new(),
            velocity: Vector3::zeros(),
            convective: Vector3::zeros(),
            frame: Matrix3::identity(),
            d_frame: Vec::new(),
            frame_rate: Vector3::zeros(),
            frame_convective: Vector3::zeros(),
            rotation: Matrix3::identity(),
        }
    }
}

/// `vee(Aᵀ B − Bᵀ A)`.
pub(super) fn vee_of_skew_product(a: &Matrix3<f64>, b: &Matrix3<f64>) -> Vector3<f64> {
    2.0 * super::axial_of_product(a, b)
}

/// `vee(X − Xᵀ)`.
pub(super) fn vee_of_difference(x: &Matrix3<f64>) -> Vector3<f64> {
    Vector3::new(
        x[(2, 1)] - x[(1, 2)],
        x[(0, 2)] - x[(2, 0)],
        x[(1, 0)] - x[(0, 1)],
    )
}

/// `sym(X) = (X + Xᵀ)/2`.
pub(super) fn symmetric_part(x: &Matrix3<f64>) -> Matrix3<f64> {
    0.5 * (x + x.transpose())
}

/// The polar factor `Q` of `r` (`r = Q S`, `S` symmetric positive definite) and `S`.
///
/// A truncated rotation series has `det r > 0` wherever it is usable; otherwise (a
/// singular or reflecting `r`, or a non-finite one) both are NaN, which the chain's
/// divergence check reports.
pub(crate) fn polar_factor(r: &Matrix3<f64>) -> (Matrix3<f64>, Matrix3<f64>) {
    let determinant = r.determinant();
    if determinant.is_nan() || determinant <= 0.0 {
        let nan = Matrix3::from_element(f64::NAN);
        return (nan, nan);
    }
    let svd = r.svd(true, true);
    let (u, v_t) = (svd.u.expect("asked for"), svd.v_t.expect("asked for"));
    let q = u * v_t;
    (q, symmetric_part(&(q.transpose() * r)))
}

impl FlexibleLink {
    /// The tip's pose, its derivatives by each coordinate (in the link's tip buffers,
    /// returned borrowed) and its first and second derivatives along `q̇`, at `(q, q̇)`.
    pub(super) fn tip_jets(
        &self,
        q: &[f64],
        v: &[f64],
    ) -> (
        std::cell::RefMut<'_, super::JacobianColumns>,
        [crate::Pose; 3],
    ) {
        let mut buffers = self.tip_buffers.borrow_mut();
        let (d_rotation, d_displacement) = &mut *buffers;
        let pose = self
            .kinematics
            .jacobian_at(1.0, q, d_rotation, d_displacement);
        let [_, rate, convective] = self
            .kinematics
            .directional_at(1.0, q, v)
            .expect("checked in FlexibleLink::new");
        (buffers, [pose, rate, convective])
    }

    /// The tip's motion at `(q, q̇)` (elastic coordinates), into `tip` (its vectors
    /// resized to the coordinates).
    pub(crate) fn tip_motion_into(&self, qe: &[f64], ve: &[f64], tip: &mut TipMotion) {
        let n = self.n;
        let l = self.length;
        let (buffers, [pose, rate, convective]) = self.tip_jets(qe, ve);
        let (d_rotation, d_displacement) = &*buffers;
        let r = pose.rotation;
        tip.position = Vector3::new(self.radius + l, 0.0, 0.0) + l * pose.displacement;
        tip.velocity = l * rate.displacement;
        tip.convective = l * convective.displacement;
        tip.d_position.clear();
        tip.d_position
            .extend(d_displacement.iter().take(n).map(|d| l * d));
        tip.d_frame.clear();
        tip.rotation = r;
        // In plane by the link's fields (not by `r`, which is in plane at rest whatever
        // the fields: its derivatives are not).
        if self.in_plane {
            let (a, b) = (r[(0, 0)], r[(1, 0)]);
            let rho2 = a * a + b * b;
            tip.d_frame.extend(
                d_rotation
                    .iter()
                    .take(n)
                    .map(|d| Vector3::new(0.0, 0.0, (a * d[(1, 0)] - b * d[(0, 0)]) / rho2)),
            );
            let (a_dot, b_dot) = (rate.rotation[(0, 0)], rate.rotation[(1, 0)]);
            let (a_conv, b_conv) = (convective.rotation[(0, 0)], convective.rotation[(1, 0)]);
            let angle_rate = (a * b_dot - b * a_dot) / rho2;
            // R₃(φ) = (a I + b [e3]×)/ρ in the plane.
            let rho = rho2.sqrt();
            let (c, s) = (a / rho, b / rho);
            tip.frame = Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0);
            tip.frame_rate = Vector3::new(0.0, 0.0, angle_rate);
            tip.frame_convective = Vector3::new(
                0.0,
                0.0,
                (a * b_conv - b * a_conv) / rho2
                    - 2.0 * angle_rate * (a * a_dot + b * b_dot) / rho2,
            );
            return;
        }
        let (q, s) = polar_factor(&r);
        let identity = Matrix3::identity();
        let a_inverse = (s.trace() * identity - s)
            .try_inverse()
            .unwrap_or_else(|| Matrix3::from_element(f64::NAN));
        tip.d_frame.extend(
            d_rotation
                .iter()
                .take(n)
                .map(|d| a_inverse * vee_of_skew_product(&q, d)),
        );
        let r_dot = rate.rotation;
        let w = a_inverse * vee_of_skew_product(&q, &r_dot);
        let b = q.transpose() * r_dot;
        let wx = w.cross_matrix();
        let s_dot = symmetric_part(&(b - wx * s));
        let a_dot = s_dot.trace() * identity - s_dot;
        // vee(X − Xᵀ), X = [w]× B: the skew `[w]× B + Bᵀ [w]×`.
        let mixed = vee_of_difference(&(wx * b));
        tip.frame = q;
        tip.frame_rate = w;
        tip.frame_convective =
            a_inverse * (vee_of_skew_product(&q, &convective.rotation) - mixed - a_dot * w);
    }

    /// Adds `K (q + c q̇)` to the elastic rows `r` (`n` entries); returns the largest term.
    pub(crate) fn add_elastic_forces(&self, qe: &[f64], ve: &[f64], r: &mut [f64]) -> f64 {
        let n = self.n;
        let (stiffness, c) = (self.stiffness.as_slice(), self.damping);
        // K is exactly symmetric (ψ_i ψ_k = ψ_k ψ_i in its sums): row i is column i.
        let mut largest: f64 = 0.0;
        for (i, row) in stiffness.chunks_exact(n).enumerate() {
            let mut elastic = 0.0;
            for ((k_ik, q), v) in row.iter().zip(qe).zip(ve) {
                elastic += k_ik * (q + c * v);
            }
            largest = largest.max(elastic.abs());
            r[i] += elastic;
        }
        largest
    }

    /// The tip load's force and moment at `t` in the link's body frame (a follower
    /// load turned by the truncated `R_ek(1)` = `rotation`, as the elastic rows use it);
    /// `None` without a load or while its profile is zero.
    pub(crate) fn tip_load_body(
        &self,
        t: f64,
        rotation: &Matrix3<f64>,
    ) -> Option<(Vector3<f64>, Vector3<f64>)> {
        let (follower, force, moment) = self.tip_load_at(t)?;
        Some(if follower {
            (rotation * force, rotation * moment)
        } else {
            (force, moment)
        })
    }

    /// Replaces the tip load (a chain's links: only the last carries the chain's load).
    pub(crate) fn set_tip_load(&mut self, load: Option<crate::simulator::TipLoad>) {
        self.load = load;
        self.last_evaluation.get_mut().valid = false;
    }

    /// The root's offset from the joint (hub) axis along `e1`, m.
    pub fn radius(&self) -> f64 {
        self.radius
    }

    /// The neutral axis's point `r e1 + L (ξ e1 + u(ξ))` (body components) at `q`
    /// (elastic coordinates), m.
    pub fn centre_line_at(&self, xi: f64, qe: &[f64]) -> Vector3<f64> {
        let pose = self.kinematics.at(xi, qe);
        Vector3::new(self.radius + self.length * xi, 0.0, 0.0) + self.length * pose.displacement
    }

    /// The strain-rate damping coefficient `c` (the damping forces are `c K q̇`), s.
    pub fn damping_coefficient(&self) -> f64 {
        self.damping
    }
}
