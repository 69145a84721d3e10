//! The derivative of a link's tip motion ([`TipMotion`]) along a direction `(δq, δq̇)` of
//! its elastic coordinates and rates: what the chain's exact tangent needs of a tip.
//!
//! The tip's kinematics `R`, `R_{,i}`, `u`, `u_{,i}`, `Ṙ`, `u̇` and `C = D²R[q̇, q̇]`,
//! `D²u[q̇, q̇]` are polynomials of degree at most `m` along the line
//! `(q + s δq, q̇ + s δq̇)` (the truncated series is of degree `m` in `q`; a rate adds one
//! degree where it removes a derivative), so the central difference of half-width
//! `⌈m/2⌉` gives their derivatives exactly, up to round-off. The joint frame is not a
//! polynomial: its derivatives follow from those by the chain rule (`A = tr(S) I − S`,
//! `vee(X)` the axial vector of a skew `X`, `⟨X, Y⟩ = vee(Xᵀ Y − Yᵀ X)`):
//!
//! ```text
//! δθ = A⁻¹ ⟨Q, δR⟩,   δQ = Q [δθ]×,   δS = sym(Qᵀ δR − [δθ]× S),   δA = tr(δS) I − δS,
//! δw_{,i} = A⁻¹ (⟨δQ, R_{,i}⟩ + ⟨Q, δR_{,i}⟩ − δA w_{,i}),
//! ```
//!
//! and the same product rule through `w` and `ẇ|_{q̈=0}` (joint.rs). In plane,
//! `δφ = (a δb − b δa)/ρ²` and the quotients of joint.rs differentiated.

use nalgebra::{Matrix3, Vector3};

use super::joint::{
    polar_factor, symmetric_part, vee_of_difference, vee_of_skew_product as skew_product,
};
use super::{FlexibleLink, TipMotion, tangent::central_weights};

/// The tip's polynomial kinematics at one `(q, q̇)` (or their derivatives along a line).
#[derive(Clone, Debug)]
pub(crate) struct TipPolynomials {
    r: Matrix3<f64>,
    d_r: Vec<Matrix3<f64>>,
    u: Vector3<f64>,
    d_u: Vec<Vector3<f64>>,
    r_dot: Matrix3<f64>,
    u_dot: Vector3<f64>,
    r_conv: Matrix3<f64>,
    u_conv: Vector3<f64>,
    /// The joint frame's polar factor `Q`, `S` and `A⁻¹` at the point (out of plane).
    polar: Option<(Matrix3<f64>, Matrix3<f64>, Matrix3<f64>)>,
}

impl TipPolynomials {
    fn zeros(n: usize) -> TipPolynomials {
        TipPolynomials {
            r: Matrix3::zeros(),
            d_r: vec![Matrix3::zeros(); n],
            u: Vector3::zeros(),
            d_u: vec![Vector3::zeros(); n],
            r_dot: Matrix3::zeros(),
            u_dot: Vector3::zeros(),
            r_conv: Matrix3::zeros(),
            u_conv: Vector3::zeros(),
            polar: None,
        }
    }

    /// `self += w (plus − minus)`.
    fn add_difference(&mut self, w: f64, plus: &TipPolynomials, minus: &TipPolynomials) {
        self.r += w * (plus.r - minus.r);
        self.u += w * (plus.u - minus.u);
        self.r_dot += w * (plus.r_dot - minus.r_dot);
        self.u_dot += w * (plus.u_dot - minus.u_dot);
        self.r_conv += w * (plus.r_conv - minus.r_conv);
        self.u_conv += w * (plus.u_conv - minus.u_conv);
        for ((d, p), m) in self.d_r.iter_mut().zip(&plus.d_r).zip(&minus.d_r) {
            *d += w * (p - m);
        }
        for ((d, p), m) in self.d_u.iter_mut().zip(&plus.d_u).zip(&minus.d_u) {
            *d += w * (p - m);
        }
    }
}

impl FlexibleLink {
    /// The tip's polynomial kinematics at `(q, q̇)`, with the joint frame's polar factor
    /// (`Q`, `S`, `A⁻¹`) of a link that bends out of plane.
    pub(crate) fn tip_polynomials(&self, q: &[f64], v: &[f64]) -> TipPolynomials {
        let mut out = TipPolynomials::zeros(self.n);
        self.tip_polynomials_into(q, v, &mut out);
        if !self.in_plane {
            let (q_frame, s) = polar_factor(&out.r);
            let a_inverse = (s.trace() * Matrix3::identity() - s)
                .try_inverse()
                .unwrap_or_else(|| Matrix3::from_element(f64::NAN));
            out.polar = Some((q_frame, s, a_inverse));
        }
        out
    }

    /// The tip's polynomial kinematics at `(q, q̇)` into `out` (its polar factor left as
    /// it was).
    fn tip_polynomials_into(&self, q: &[f64], v: &[f64], out: &mut TipPolynomials) {
        let n = self.n;
        let (buffers, [pose, rate, convective]) = self.tip_jets(q, v);
        let (d_rotation, d_displacement) = &*buffers;
        out.r = pose.rotation;
        out.d_r.clear();
        out.d_r.extend_from_slice(&d_rotation[..n]);
        out.u = pose.displacement;
        out.d_u.clear();
        out.d_u.extend_from_slice(&d_displacement[..n]);
        out.r_dot = rate.rotation;
        out.u_dot = rate.displacement;
        out.r_conv = convective.rotation;
        out.u_conv = convective.displacement;
    }

    /// The derivatives of the tip's polynomial kinematics along `(δq, δq̇)` at `(q, q̇)`:
    /// the central difference of half-width `⌈m/2⌉`, exact for their degree `m` (module
    /// docs), with the largest offset `½` in the coordinates and `½ max(1, |q̇|∞)` in the
    /// rates.
    fn tip_polynomials_tangent(
        &self,
        (q, v): (&[f64], &[f64]),
        (dq, dv): (&[f64], &[f64]),
    ) -> TipPolynomials {
        let n = self.n;
        let half_width = self.kinematics.order().div_ceil(2).max(1);
        let weights = central_weights(half_width);
        let rate_scale = v.iter().fold(1.0_f64, |m, x| m.max(x.abs()));
        let size = dq
            .iter()
            .map(|x| x.abs())
            .chain(dv.iter().map(|x| x.abs() / rate_scale))
            .fold(0.0_f64, f64::max);
        let mut out = TipPolynomials::zeros(n);
        if size == 0.0 {
            return out;
        }
        let step = 0.5 / (half_width as f64 * size);
        let (mut qs, mut vs) = (q.to_vec(), v.to_vec());
        let (mut plus, mut minus) = (TipPolynomials::zeros(n), TipPolynomials::zeros(n));
        for (k, w) in weights.iter().enumerate() {
            let offset = (k + 1) as f64 * step;
            for (sign, at) in [(1.0, &mut plus), (-1.0, &mut minus)] {
                for ((x, x0), d) in qs.iter_mut().zip(q).zip(dq) {
                    *x = x0 + sign * offset * d;
                }
                for ((y, y0), d) in vs.iter_mut().zip(v).zip(dv) {
                    *y = y0 + sign * offset * d;
                }
                self.tip_polynomials_into(&qs, &vs, at);
            }
            out.add_difference(w / step, &plus, &minus);
        }
        out
    }

    /// The derivative of the tip's motion at `(q, q̇)` along `(δq, δq̇)` into `out` (each
    /// field the derivative of [`TipMotion`]'s; module docs), with `x` the tip's
    /// polynomial kinematics at the point ([`FlexibleLink::tip_polynomials`]).
    pub(crate) fn tip_motion_tangent(
        &self,
        (q, v): (&[f64], &[f64]),
        (dq, dv): (&[f64], &[f64]),
        x: &TipPolynomials,
        out: &mut TipMotion,
    ) {
        let l = self.length;
        let dx = self.tip_polynomials_tangent((q, v), (dq, dv));
        out.position = l * dx.u;
        out.d_position.clear();
        out.d_position.extend(dx.d_u.iter().map(|d| l * d));
        out.velocity = l * dx.u_dot;
        out.convective = l * dx.u_conv;
        out.rotation = dx.r;
        out.d_frame.clear();
        if self.in_plane {
            let (a, b) = (x.r[(0, 0)], x.r[(1, 0)]);
            let (da, db) = (dx.r[(0, 0)], dx.r[(1, 0)]);
            let rho2 = a * a + b * b;
            let d_rho2 = 2.0 * (a * da + b * db);
            // δ(N/ρ²) = (δN − (N/ρ²) δρ²)/ρ².
            let quotient = |n: f64, dn: f64| (dn - n / rho2 * d_rho2) / rho2;
            for (d, dd) in x.d_r.iter().zip(&dx.d_r) {
                let n = a * d[(1, 0)] - b * d[(0, 0)];
                let dn = da * d[(1, 0)] + a * dd[(1, 0)] - db * d[(0, 0)] - b * dd[(0, 0)];
                out.d_frame.push(Vector3::new(0.0, 0.0, quotient(n, dn)));
            }
            let (a_dot, b_dot) = (x.r_dot[(0, 0)], x.r_dot[(1, 0)]);
            let (da_dot, db_dot) = (dx.r_dot[(0, 0)], dx.r_dot[(1, 0)]);
            let (a_conv, b_conv) = (x.r_conv[(0, 0)], x.r_conv[(1, 0)]);
            let (da_conv, db_conv) = (dx.r_conv[(0, 0)], dx.r_conv[(1, 0)]);
            let rate_n = a * b_dot - b * a_dot;
            let d_rate_n = da * b_dot + a * db_dot - db * a_dot - b * da_dot;
            let angle_rate = rate_n / rho2;
            let d_angle_rate = quotient(rate_n, d_rate_n);
            let n1 = a * b_conv - b * a_conv;
            let dn1 = da * b_conv + a * db_conv - db * a_conv - b * da_conv;
            let n2 = a * a_dot + b * b_dot;
            let dn2 = da * a_dot + a * da_dot + db * b_dot + b * db_dot;
            let d_convective = quotient(n1, dn1)
                - 2.0 * (d_angle_rate * n2 / rho2 + angle_rate * quotient(n2, dn2));
            let d_angle = (a * db - b * da) / rho2;
            let rho = rho2.sqrt();
            let (c, s) = (a / rho, b / rho);
            let frame = Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0);
            out.frame = frame * Vector3::z().cross_matrix() * d_angle;
            out.frame_rate = Vector3::new(0.0, 0.0, d_angle_rate);
            out.frame_convective = Vector3::new(0.0, 0.0, d_convective);
            return;
        }
        let identity = Matrix3::identity();
        let (q_frame, s, a_inverse) = x.polar.expect("tip_polynomials gives a spatial tip's");
        let d_theta = a_inverse * skew_product(&q_frame, &dx.r);
        let d_q = q_frame * d_theta.cross_matrix();
        let d_s = symmetric_part(&(q_frame.transpose() * dx.r - d_theta.cross_matrix() * s));
        let d_a = d_s.trace() * identity - d_s;
        // δ(A⁻¹ y) for y = ⟨Q, X⟩: A⁻¹ (⟨δQ, X⟩ + ⟨Q, δX⟩ − δA A⁻¹ y).
        let d_frame_of = |xm: &Matrix3<f64>, dxm: &Matrix3<f64>| -> (Vector3<f64>, Vector3<f64>) {
            let value = a_inverse * skew_product(&q_frame, xm);
            let derivative =
                a_inverse * (skew_product(&d_q, xm) + skew_product(&q_frame, dxm) - d_a * value);
            (value, derivative)
        };
        for (d, dd) in x.d_r.iter().zip(&dx.d_r) {
            out.d_frame.push(d_frame_of(d, dd).1);
        }
        let (w, dw) = d_frame_of(&x.r_dot, &dx.r_dot);
        // ẇ|_{q̈=0} = A⁻¹ (⟨Q, C⟩ − vee(X − Xᵀ) − Ȧ w), X = [w]× B, B = Qᵀ Ṙ,
        // Ȧ = tr(Ṡ) I − Ṡ, Ṡ = sym(B − [w]× S).
        let b = q_frame.transpose() * x.r_dot;
        let db = d_q.transpose() * x.r_dot + q_frame.transpose() * dx.r_dot;
        let (wx, dwx) = (w.cross_matrix(), dw.cross_matrix());
        let s_dot = symmetric_part(&(b - wx * s));
        let ds_dot = symmetric_part(&(db - dwx * s - wx * d_s));
        let a_dot = s_dot.trace() * identity - s_dot;
        let da_dot = ds_dot.trace() * identity - ds_dot;
        let mixed = vee_of_difference(&(wx * b));
        let d_mixed = vee_of_difference(&(dwx * b + wx * db));
        let y = skew_product(&q_frame, &x.r_conv) - mixed - a_dot * w;
        let dy = skew_product(&d_q, &x.r_conv) + skew_product(&q_frame, &dx.r_conv)
            - d_mixed
            - da_dot * w
            - a_dot * dw;
        out.frame = d_q;
        out.frame_rate = dw;
        out.frame_convective = a_inverse * (dy - d_a * (a_inverse * y));
    }
}
