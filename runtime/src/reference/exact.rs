//! The exact (untruncated) reference kinematics.
//!
//! For a strain field `K(ξ) = (K1, K2, K3)`, `φ(ξ) = (φ12, φ13)` on the unit-length beam
//! this module solves, without any series in the strain amplitude (THEORY.md):
//!
//! - [3.16] `dR_ek/dξ = R_ek K̃`, `R_ek(0) = I` (right multiplication, `K̃ b = K × b`);
//! - [3.27] `kt = e1 + φ12 e2 + φ13 e3` (the small-shear tangent, not of unit length);
//! - [3.29] `dx/dξ = R_ek kt`, `x(0) = 0`, and `u_k = x − ξ e1`.
//!
//! Together `g = [[R_ek, x], [0, 1]] ∈ SE(3)` obeys `g' = g A(ξ)`,
//! `A = [[K̃, kt], [0, 0]] ∈ se(3)`. Each step of length `h` is one sixth-order Magnus
//! step with 3-point Gauss–Legendre sampling (Blanes, Casas & Ros 2000), written for
//! right multiplication, `g ← g exp(Ω)`, with the closed-form SE(3) exponential
//! (Rodrigues' formula and its `V` matrix, with series for small angles). [`pose`]
//! doubles the number of equal steps until two successive results agree to about
//! `1e-14`; [`pose_with_steps`] runs a fixed number of steps.

use nalgebra::{Matrix3, Vector2, Vector3};

use crate::{Coordinate, Field, Pose};

/// Strain at one `ξ`: curvature `(K1, K2, K3)` and shear angles `(φ12, φ13)`,
/// dimensionless (unit-length beam).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Strain {
    /// `(K1, K2, K3)`: torsion and bending about `e2`, `e3`, in section components.
    pub curvature: Vector3<f64>,
    /// `(φ12, φ13)`.
    pub shear: Vector2<f64>,
}

impl Strain {
    /// The zero strain (undeformed beam).
    pub fn zero() -> Strain {
        Strain {
            curvature: Vector3::zeros(),
            shear: Vector2::zeros(),
        }
    }

    /// The small-shear tangent [3.27], `kt = e1 + φ12 e2 + φ13 e3`, section components.
    pub fn tangent(&self) -> Vector3<f64> {
        Vector3::new(1.0, self.shear.x, self.shear.y)
    }
}

/// A strain field along `ξ ∈ [0, 1]`.
pub trait StrainField {
    /// The strain at `ξ`.
    fn strain(&self, xi: f64) -> Strain;
}

impl<F: Fn(f64) -> Strain> StrainField for F {
    fn strain(&self, xi: f64) -> Strain {
        self(xi)
    }
}

/// The Rayleigh–Ritz strain field `f(ξ) = Σ_{i: coordinates[i].field = f} q_i ψ_i(ξ)`,
/// each `ψ_i` evaluated by [`Coordinate::trial`] (the stable Chebyshev form).
///
/// # Panics
/// [`StrainField::strain`] panics if `coordinates` and `q` differ in length.
#[derive(Clone, Copy, Debug)]
pub struct RitzField<'a> {
    /// The coordinates and their trial functions.
    pub coordinates: &'a [Coordinate],
    /// The generalised coordinates, one per entry of `coordinates`.
    pub q: &'a [f64],
}

impl StrainField for RitzField<'_> {
    fn strain(&self, xi: f64) -> Strain {
        assert_eq!(
            self.coordinates.len(),
            self.q.len(),
            "RitzField: {} coordinates but {} values",
            self.coordinates.len(),
            self.q.len()
        );
        let mut s = Strain::zero();
        for (c, &q) in self.coordinates.iter().zip(self.q) {
            if q == 0.0 {
                continue;
            }
            let v = q * c.trial(xi);
            match c.field {
                Field::K1 => s.curvature.x += v,
                Field::K2 => s.curvature.y += v,
                Field::K3 => s.curvature.z += v,
                Field::Phi12 => s.shear.x += v,
                Field::Phi13 => s.shear.y += v,
            }
        }
        s
    }
}

/// A converged reference pose and how it was obtained.
#[derive(Clone, Copy, Debug)]
pub struct Reference {
    /// `R_ek(ξ)` and `u_k(ξ)`.
    pub pose: Pose,
    /// Steps of the final run.
    pub steps: usize,
    /// Max-abs difference between the last two refinements (an error estimate).
    pub estimate: f64,
}

/// Target agreement of two successive refinements (absolute, entrywise).
const TOLERANCE: f64 = 1e-14;
/// Below this a difference that no longer shrinks is taken as rounding noise.
const NOISE: f64 = 1e-12;
/// The most steps [`pose`] takes.
const MAX_STEPS: usize = 1 << 16;

/// The exact `R_ek(ξ)`, `u_k(ξ)` of `field` ([3.16], [3.27], [3.29]), untruncated.
///
/// Runs [`pose_with_steps`] with a number of steps chosen from the total rotation
/// `∫_0^ξ |K|`, doubling it until two successive results agree to about `1e-14`
/// (absolute, entrywise), until the difference stops shrinking at the rounding level,
/// or at `2^16` steps. Returns the finer result. Accurate to about `1e-14` for total
/// rotations up to 10 rad and beyond, for smooth (e.g. polynomial) fields.
///
/// ```
/// use nalgebra::{Vector2, Vector3};
/// use ritz::reference::exact::{Strain, pose};
/// // A beam rolled into a circle: K3 = 2π.
/// let circle = |_xi: f64| Strain {
///     curvature: Vector3::new(0.0, 0.0, 2.0 * std::f64::consts::PI),
///     shear: Vector2::zeros(),
/// };
/// let tip = pose(&circle, 1.0).pose;
/// assert!(tip.displacement.x.abs() > 0.99 && tip.displacement.y.abs() < 1e-14);
/// ```
pub fn pose(field: &impl StrainField, xi: f64) -> Reference {
    assert!(xi.is_finite(), "exact::pose: ξ = {xi}");
    if xi == 0.0 {
        return Reference {
            pose: Pose::identity(),
            steps: 0,
            estimate: 0.0,
        };
    }
    let mut steps = initial_steps(field, xi);
    let mut coarse = pose_with_steps(field, xi, steps);
    let mut previous_difference = f64::INFINITY;
    loop {
        steps *= 2;
        let fine = pose_with_steps(field, xi, steps);
        let difference = max_abs_difference(&coarse, &fine);
        let converged = difference.is_nan()
            || difference <= TOLERANCE
            || (difference <= NOISE && difference > previous_difference / 8.0)
            || steps >= MAX_STEPS;
        if converged {
            return Reference {
                pose: fine,
                steps,
                estimate: difference,
            };
        }
        previous_difference = difference;
        coarse = fine;
    }
}

/// The integrator of [`pose`] with a fixed number of equal steps on `[0, ξ]`
/// (for convergence studies): `steps` sixth-order Gauss–Legendre Magnus steps on SE(3).
///
/// # Panics
/// If `steps` is 0 while `ξ ≠ 0`.
pub fn pose_with_steps(field: &impl StrainField, xi: f64, steps: usize) -> Pose {
    if xi == 0.0 {
        return Pose::identity();
    }
    assert!(steps > 0, "exact::pose_with_steps: no steps");
    let h = xi / steps as f64;
    let mut rotation = Matrix3::identity();
    let mut position = Vector3::zeros();
    // Compensation of the summed position (Kahan), to keep rounding at the level of R.
    let mut carry = Vector3::zeros();
    for n in 0..steps {
        let start = n as f64 * h;
        let a: [Twist; 3] = GAUSS_NODES.map(|c| Twist::of(&field.strain(start + c * h)));
        let omega = magnus6(&a, h);
        let (step_rotation, step_translation) = omega.exp();
        let increment = rotation * step_translation - carry;
        let sum = position + increment;
        carry = (sum - position) - increment;
        position = sum;
        rotation *= step_rotation;
    }
    Pose {
        rotation,
        displacement: position - Vector3::new(xi, 0.0, 0.0),
    }
}

/// Gauss–Legendre nodes on `[0, 1]`: `1/2 ∓ √15/10`, `1/2`.
const GAUSS_NODES: [f64; 3] = [
    0.5 - 0.387_298_334_620_741_7,
    0.5,
    0.5 + 0.387_298_334_620_741_7,
];

/// An element `(ω, v)` of se(3), the matrix `[[ω̃, v], [0, 0]]`.
#[derive(Clone, Copy, Debug)]
struct Twist {
    w: Vector3<f64>,
    v: Vector3<f64>,
}

impl Twist {
    /// `A = [[K̃, kt], [0, 0]]`.
    fn of(s: &Strain) -> Twist {
        Twist {
            w: s.curvature,
            v: s.tangent(),
        }
    }

    fn scale(self, k: f64) -> Twist {
        Twist {
            w: self.w * k,
            v: self.v * k,
        }
    }

    fn add(self, o: Twist) -> Twist {
        Twist {
            w: self.w + o.w,
            v: self.v + o.v,
        }
    }

    fn sub(self, o: Twist) -> Twist {
        Twist {
            w: self.w - o.w,
            v: self.v - o.v,
        }
    }

    /// The matrix commutator `[a, b] = ab − ba = (ω_a × ω_b, ω_a × v_b − ω_b × v_a)`.
    fn bracket(self, o: Twist) -> Twist {
        Twist {
            w: self.w.cross(&o.w),
            v: self.w.cross(&o.v) - o.w.cross(&self.v),
        }
    }

    /// `exp [[ω̃, v], [0, 0]] = [[R, V v], [0, 1]]` with `R = I + a ω̃ + b ω̃²`,
    /// `V = I + b ω̃ + c ω̃²`, `θ = |ω|`, `a = sin θ/θ`, `b = (1 − cos θ)/θ²`,
    /// `c = (θ − sin θ)/θ³`.
    fn exp(self) -> (Matrix3<f64>, Vector3<f64>) {
        let w = self.w;
        let t2 = w.norm_squared();
        let (a, b, c) = if t2 < 0.25 {
            // S_f = Σ_{k<8} (−1)^k θ^{2k} f!/(2k + f)!, nested:
            // S_f = 1 − θ²/((f+1)(f+2)) (1 − θ²/((f+3)(f+4)) (1 − …)). The first
            // neglected term is below 1e-19 relative for θ < 1/2.
            let series = |f: f64| {
                let mut s = 1.0;
                for k in (0..7).rev() {
                    let m = 2.0 * k as f64 + f;
                    s = 1.0 - t2 * s / ((m + 1.0) * (m + 2.0));
                }
                s
            };
            (series(1.0), 0.5 * series(2.0), series(3.0) / 6.0)
        } else {
            let t = t2.sqrt();
            let (s, co) = t.sin_cos();
            (s / t, (1.0 - co) / t2, (t - s) / (t2 * t))
        };
        let wx = w.cross_matrix();
        let wx2 = wx * wx;
        let rotation = Matrix3::identity() + wx * a + wx2 * b;
        let wv = w.cross(&self.v);
        let translation = self.v + wv * b + w.cross(&wv) * c;
        (rotation, translation)
    }
}

/// The sixth-order Magnus exponent of one step of `g' = g A` from the values `a` of `A`
/// at the three Gauss nodes.
///
/// For `Y' = A Y` (Blanes, Casas & Ros 2000): `α1 = h A2`, `α2 = (√15 h/3)(A3 − A1)`,
/// `α3 = (10 h/3)(A3 − 2 A2 + A1)`, `C1 = [α1, α2]`, `C2 = −[α1, 2 α3 + C1]/60`,
/// `Ω = α1 + α3/12 + [−20 α1 − α3 + C1, α2 + C2]/240`. Right multiplication is the
/// transposed problem, which reverses every commutator: here `C1 = −[α1, α2]`,
/// `C2 = [α1, 2 α3 + C1]/60`, `Ω = α1 + α3/12 − [−20 α1 − α3 + C1, α2 + C2]/240`.
fn magnus6(a: &[Twist; 3], h: f64) -> Twist {
    let sqrt15 = 3.872_983_346_207_417;
    let a1 = a[1].scale(h);
    let a2 = a[2].sub(a[0]).scale(sqrt15 * h / 3.0);
    let a3 = a[2].sub(a[1].scale(2.0)).add(a[0]).scale(10.0 * h / 3.0);
    let c1 = a1.bracket(a2).scale(-1.0);
    let c2 = a1.bracket(a3.scale(2.0).add(c1)).scale(1.0 / 60.0);
    let left = a1.scale(-20.0).sub(a3).add(c1);
    let right = a2.add(c2);
    a1.add(a3.scale(1.0 / 12.0))
        .add(left.bracket(right).scale(-1.0 / 240.0))
}

/// Steps for the first run of [`pose`]: about 4 per radian of `∫_0^ξ |K|` (estimated by
/// 16-panel Gauss quadrature), at least 8, a power of two.
fn initial_steps(field: &impl StrainField, xi: f64) -> usize {
    const PANELS: usize = 16;
    let h = xi / PANELS as f64;
    let weights = [5.0 / 18.0, 8.0 / 18.0, 5.0 / 18.0];
    let mut total = 0.0;
    for p in 0..PANELS {
        for (c, w) in GAUSS_NODES.iter().zip(weights) {
            total += w * field.strain((p as f64 + c) * h).curvature.norm();
        }
    }
    total *= h.abs();
    let wanted = (4.0 * total).min(MAX_STEPS as f64 / 4.0);
    (wanted.ceil() as usize).max(8).next_power_of_two()
}

fn max_abs_difference(a: &Pose, b: &Pose) -> f64 {
    let r = (a.rotation - b.rotation).amax();
    let u = (a.displacement - b.displacement).amax();
    if r.is_nan() || u.is_nan() {
        f64::NAN
    } else {
        r.max(u)
    }
}

#[cfg(test)]
mod tests {
    use std::borrow::Cow;
    use std::f64::consts::PI;

    use super::*;

    fn rotation_e3(angle: f64) -> Matrix3<f64> {
        let (s, c) = angle.sin_cos();
        Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
    }

    fn strain(k: [f64; 3], phi: [f64; 2]) -> Strain {
        Strain {
            curvature: Vector3::from(k),
            shear: Vector2::from(phi),
        }
    }

    /// 5-point Gauss–Legendre rule on `[0, 1]`.
    fn gauss5() -> ([f64; 5], [f64; 5]) {
        let r = (10.0f64 / 7.0).sqrt();
        let x1 = (5.0 - 2.0 * r).sqrt() / 3.0;
        let x2 = (5.0 + 2.0 * r).sqrt() / 3.0;
        let w1 = (322.0 + 13.0 * 70.0f64.sqrt()) / 900.0;
        let w2 = (322.0 - 13.0 * 70.0f64.sqrt()) / 900.0;
        let x = [-x2, -x1, 0.0, x1, x2].map(|x| 0.5 * (1.0 + x));
        let w = [w2, w1, 128.0 / 225.0, w1, w2].map(|w| 0.5 * w);
        (x, w)
    }

    /// Composite 5-point Gauss–Legendre quadrature of `f` on `[0, b]`.
    fn quadrature<const N: usize>(f: impl Fn(f64) -> [f64; N], b: f64, panels: usize) -> [f64; N] {
        let (x, w) = gauss5();
        let h = b / panels as f64;
        let mut sum = [0.0; N];
        for p in 0..panels {
            for (x, w) in x.iter().zip(w) {
                let v = f((p as f64 + x) * h);
                for (s, v) in sum.iter_mut().zip(v) {
                    *s += w * h * v;
                }
            }
        }
        sum
    }

    fn total_rotation(field: &impl StrainField) -> f64 {
        quadrature(|s| [field.strain(s).curvature.norm()], 1.0, 200)[0]
    }

    fn max_abs(pose: &Pose, rotation: &Matrix3<f64>, displacement: &Vector3<f64>) -> f64 {
        (pose.rotation - rotation)
            .amax()
            .max((pose.displacement - displacement).amax())
    }

    /// A 3D polynomial field with all five strains, scaled to `∫|K|` of `scale` × 4.381.
    fn general(scale: f64) -> impl Fn(f64) -> Strain {
        move |x: f64| {
            strain(
                [
                    scale * (2.0 + 3.0 * x - x * x),
                    scale * (-4.0 + 6.0 * x * x),
                    scale * (3.0 - 5.0 * x + 2.0 * x * x * x),
                ],
                [0.1 - 0.2 * x, 0.05 + 0.1 * x * x],
            )
        }
    }

    /// The scale of [`general`] for `∫|K| = 10`.
    const TEN: f64 = 10.0 / 4.380_999_625_074_58;

    #[test]
    fn constant_curvature_rolls_up() {
        for lambda in [0.3, 2.0 * PI, 10.0] {
            let field = move |_: f64| strain([0.0, 0.0, lambda], [0.0, 0.0]);
            let r = pose(&field, 1.0);
            let u = Vector3::new(
                lambda.sin() / lambda - 1.0,
                (1.0 - lambda.cos()) / lambda,
                0.0,
            );
            let error = max_abs(&r.pose, &rotation_e3(lambda), &u);
            eprintln!(
                "roll-up λ = {lambda:.4}: error {error:.2e}, steps {}, estimate {:.1e}",
                r.steps, r.estimate
            );
            assert!(error < 1e-13, "λ = {lambda}: error {error:e}");
        }
    }

    #[test]
    fn planar_with_shear_matches_quadrature() {
        let (a, b, phi) = (1.5, 5.0, 0.2);
        let field = move |x: f64| strain([0.0, 0.0, a + b * x], [phi, 0.0]);
        let theta = move |x: f64| a * x + 0.5 * b * x * x;
        for xi in [0.37, 1.0] {
            let r = pose(&field, xi);
            let [u1, u2] = quadrature(
                |s| {
                    let (sn, cs) = theta(s).sin_cos();
                    [cs - 1.0 - phi * sn, sn + phi * cs]
                },
                xi,
                400,
            );
            let error = max_abs(&r.pose, &rotation_e3(theta(xi)), &Vector3::new(u1, u2, 0.0));
            eprintln!(
                "planar with shear ξ = {xi}: error {error:.2e}, steps {}, estimate {:.1e}",
                r.steps, r.estimate
            );
            assert!(error < 1e-12, "ξ = {xi}: error {error:e}");
            // Not a constant field: the steps actually matter.
            let coarse = pose_with_steps(&field, xi, 2);
            assert!(max_abs(&coarse, &r.pose.rotation, &r.pose.displacement) > 1e-8);
        }
    }

    /// Classical RK4 on the 12 components of `R' = R K̃`, `x' = R kt`.
    fn rk4(field: &impl StrainField, xi: f64, steps: usize) -> Pose {
        let rhs = |s: f64, r: &Matrix3<f64>| {
            let e = field.strain(s);
            (r * e.curvature.cross_matrix(), r * e.tangent())
        };
        let h = xi / steps as f64;
        let mut r = Matrix3::identity();
        let mut x = Vector3::zeros();
        for n in 0..steps {
            let s = n as f64 * h;
            let (r1, x1) = rhs(s, &r);
            let (r2, x2) = rhs(s + 0.5 * h, &(r + r1 * (0.5 * h)));
            let (r3, x3) = rhs(s + 0.5 * h, &(r + r2 * (0.5 * h)));
            let (r4, x4) = rhs(s + h, &(r + r3 * h));
            r += (r1 + r2 * 2.0 + r3 * 2.0 + r4) * (h / 6.0);
            x += (x1 + x2 * 2.0 + x3 * 2.0 + x4) * (h / 6.0);
        }
        Pose {
            rotation: r,
            displacement: x - Vector3::new(xi, 0.0, 0.0),
        }
    }

    #[test]
    fn general_field_matches_rk4() {
        let field = general(TEN);
        let total = total_rotation(&field);
        assert!((total - 10.0).abs() < 1e-6, "∫|K| = {total}");
        for xi in [0.61, 1.0] {
            let r = pose(&field, xi);
            let reference = rk4(&field, xi, 20_000);
            let error = max_abs(&r.pose, &reference.rotation, &reference.displacement);
            let rot = r.pose.rotation;
            let orthogonality = (rot.transpose() * rot - Matrix3::identity()).amax();
            let det = (rot.determinant() - 1.0).abs();
            eprintln!(
                "general ξ = {xi}: error vs RK4 {error:.2e}, |RᵀR − I| {orthogonality:.1e}, \
                 |det R − 1| {det:.1e}, steps {}, estimate {:.1e}",
                r.steps, r.estimate
            );
            assert!(error < 1e-10, "ξ = {xi}: error {error:e}");
            assert!(orthogonality < 1e-13 && det < 1e-13);
            // Genuinely three-dimensional, with order-one displacements.
            let u = r.pose.displacement;
            eprintln!("general ξ = {xi}: u = {:?}", u.as_slice());
            assert!(u.iter().all(|c| c.abs() > 1e-2), "u = {u:?}");
            let off_plane = rot[(2, 0)].abs().max(rot[(2, 1)].abs());
            assert!(off_plane > 1e-2);
        }
    }

    #[test]
    fn sixth_order_convergence() {
        let field = general(TEN);
        let reference = pose(&field, 1.0).pose;
        let error = |steps| {
            let p = pose_with_steps(&field, 1.0, steps);
            max_abs(&p, &reference.rotation, &reference.displacement)
        };
        let mut previous = error(16);
        for steps in [32, 64, 128] {
            let e = error(steps);
            let ratio = previous / e;
            eprintln!("convergence: {steps} steps, error {e:.2e}, ratio {ratio:.1}");
            assert!(ratio > 40.0, "{steps} steps: ratio {ratio}");
            assert!(e > 1e-12, "left the asymptotic range");
            previous = e;
        }
    }

    #[test]
    fn ritz_field_sums_trial_functions() {
        let coordinate =
            |field, mode, chebyshev: &'static [f64], power: &'static [f64]| Coordinate {
                field,
                mode,
                power: Cow::Borrowed(power),
                power_exact: Cow::Borrowed(&[]),
                chebyshev: Cow::Borrowed(chebyshev),
            };
        let coordinates = [
            coordinate(Field::K3, 0, &[1.0], &[1.0]),
            coordinate(Field::K3, 1, &[0.0, 1.0], &[-1.0, 2.0]),
            coordinate(Field::Phi12, 0, &[1.0], &[1.0]),
            coordinate(Field::K1, 1, &[0.0, 1.0], &[-1.0, 2.0]),
        ];
        let q = [0.7, -1.3, 0.05, 0.4];
        let ritz = RitzField {
            coordinates: &coordinates,
            q: &q,
        };
        let by_hand = move |x: f64| {
            let p1 = 2.0 * x - 1.0;
            strain([0.4 * p1, 0.0, 0.7 - 1.3 * p1], [0.05, 0.0])
        };
        let mut worst: f64 = 0.0;
        for i in 0..=20 {
            let x = i as f64 / 20.0;
            let (a, b) = (ritz.strain(x), by_hand(x));
            worst = worst
                .max((a.curvature - b.curvature).amax())
                .max((a.shear - b.shear).amax());
        }
        eprintln!("RitzField: worst strain error {worst:.1e}");
        assert!(worst < 1e-15);
        let (a, b) = (pose(&ritz, 1.0), pose(&by_hand, 1.0));
        assert!(max_abs(&a.pose, &b.pose.rotation, &b.pose.displacement) < 1e-14);
        assert!(a.pose.displacement.y.abs() > 1e-2);
    }

    #[test]
    fn step_counts() {
        for (name, scale) in [("∫|K| = 1", TEN / 10.0), ("∫|K| = 10", TEN)] {
            let field = general(scale);
            let r = pose(&field, 1.0);
            eprintln!("{name}: steps {}, estimate {:.1e}", r.steps, r.estimate);
            assert!(r.estimate < 1e-13 && r.steps <= 4096);
        }
    }
}
