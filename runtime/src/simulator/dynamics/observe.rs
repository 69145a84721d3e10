//! What a run records: energies, observables and the a-posteriori truncation estimate.

use nalgebra::{DVector, Matrix3, Rotation3};

use super::{Energies, FlexibleLink, Observables};
use crate::simulator::HubDrive;

impl FlexibleLink {
    /// Energies at `(t, q, q̇)`.
    pub fn energies(&self, t: f64, q: &DVector<f64>, v: &DVector<f64>) -> Energies {
        let n = self.n;
        let (qe, ve) = (&q.as_slice()[..n], &v.as_slice()[..n]);
        let (angle, rate, _) = self.hub_state(t, q, v, v);
        let kept = self
            .last_evaluation
            .borrow()
            .recall(t, q.as_slice(), v.as_slice(), None);
        // T and V of the inertia terms: kept by the last evaluation, else computed.
        let (kinetic, potential) = match kept {
            Some((_, kinetic, potential)) => (kinetic, potential),
            None => {
                let base = self.hub_kinematics(angle, rate, 0.0);
                let energies = if self.projected.is_none() {
                    let mut work = self.gauss_work.borrow_mut();
                    let (forces, zero) = &mut *work;
                    self.gauss_inertia_into(&base, qe, ve, zero, forces).1
                } else {
                    // The energies do not depend on q̈: the variables' q̈ are left at v.
                    self.projected_sums(t, &base, (qe, ve, ve), false, true)
                        .energies
                };
                (energies.kinetic, energies.potential)
            }
        };
        let hub = match &self.hub {
            HubDrive::Torque { inertia, .. } => 0.5 * inertia * rate * rate,
            HubDrive::Prescribed(_) => 0.0,
        };
        Energies {
            kinetic: kinetic + hub,
            strain: self.strain_energy(qe),
            potential,
        }
    }

    /// The tip section's pose at `q` (its elastic coordinates first): `R_ek(1)` and
    /// `u_k(1)` of the unit-length beam (times `L` for metres).
    pub fn tip_pose(&self, q: &[f64]) -> crate::Pose {
        self.kinematics.tip(&q[..self.n])
    }

    /// The section's pose at `ξ` and `q` (its elastic coordinates first), of the
    /// unit-length beam.
    pub fn pose_at(&self, xi: f64, q: &[f64]) -> crate::Pose {
        self.kinematics.at(xi, &q[..self.n])
    }

    /// The tip displacement's Jacobian columns at `q`, `L ∂u_k(1)/∂q_i` (m), for the
    /// elastic coordinates.
    pub fn tip_displacement_columns(&self, q: &[f64]) -> Vec<nalgebra::Vector3<f64>> {
        let n = self.n;
        let mut d_rotation = vec![Matrix3::zeros(); n];
        let mut d_displacement = vec![nalgebra::Vector3::zeros(); n];
        self.kinematics
            .tip_jacobian(&q[..n], &mut d_rotation, &mut d_displacement);
        d_displacement.iter().map(|c| self.length * c).collect()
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

        let kept = || {
            self.last_evaluation
                .borrow()
                .recall(t, q.as_slice(), v.as_slice(), Some(a.as_slice()))
        };
        let hub_torque = match &self.hub {
            HubDrive::Torque { profile, .. } => profile.torque(t),
            HubDrive::Prescribed(_) if let Some((hub_row, _, _)) = kept() => hub_row,
            HubDrive::Prescribed(_) if self.projected.is_some() => {
                let n = self.n;
                let (angle, rate, acceleration) = self.hub_state(t, q, v, a);
                let base = self.hub_kinematics(angle, rate, acceleration);
                let (qe, ve, ae) = (&q.as_slice()[..n], &v.as_slice()[..n], &a.as_slice()[..n]);
                self.projected_sums(t, &base, (qe, ve, ae), true, false)
                    .hub_row
            }
            HubDrive::Prescribed(_) => {
                let n = self.n;
                let (angle, rate, acceleration) = self.hub_state(t, q, v, a);
                let base = self.hub_kinematics(angle, rate, acceleration);
                let mut work = self.gauss_work.borrow_mut();
                let (qe, ve, ae) = (&q.as_slice()[..n], &v.as_slice()[..n], &a.as_slice()[..n]);
                self.gauss_inertia_into(&base, qe, ve, ae, &mut work.0).0
            }
        };
        // A prescribed hub's torque is the reaction: the inertia's hub row less the tip
        // load's moment about the axis.
        let hub_torque = match &self.hub {
            HubDrive::Torque { .. } => hub_torque,
            HubDrive::Prescribed(_) => hub_torque - self.hub_load(t, &q.as_slice()[..self.n], None),
        };
        Observables {
            hub_angle: angle,
            tip_displacement: self.length * tip.displacement,
            tip_rotation: nearest_rotation_vector(&tip.rotation),
            hub_torque,
        }
    }

    /// The a-posteriori estimate of the truncation error at the tip: the largest entry of
    /// the next series term, `max(|R_ek(m+1)(1)|, |u_k(m+1)(1)|)` at the elastic
    /// coordinates of `q`: from the generated code's `next_term` where the kinematics
    /// provide it, else by the generic recursion at order `m + 1`. `None` at order 64.
    pub fn truncation_estimate(&self, q: &[f64]) -> Option<f64> {
        let q = &q[..self.n];
        if let Some(term) = self.kinematics.next_term(q) {
            // On the slices: nalgebra's `amax` iterates with strides.
            let entries = term.rotation.as_slice().iter();
            return Some(
                entries
                    .chain(term.displacement.as_slice())
                    .fold(0.0, |m, x| m.max(x.abs())),
            );
        }
        let mut evaluator = self.next_term.as_ref()?.borrow_mut();
        evaluator.pose(1.0, q);
        let (rotation, displacement) = evaluator.terms().last()?;
        Some(rotation.amax().max(displacement.amax()))
    }
}

/// The rotation vector of the rotation nearest to `m`: `rotation_vector(nearest_rotation(m))`,
/// in closed form when `m` turns only about `e3` (third row and column exactly `e3`, as
/// in every planar model): the nearest rotation of the plane's block `[[a, b], [c, d]]`
/// turns by `atan2(c − b, a + d)` (it maximises `tr(Rᵀ m) = (a + d) cos φ + (c − b) sin φ`).
pub fn nearest_rotation_vector(m: &Matrix3<f64>) -> nalgebra::Vector3<f64> {
    let in_plane = m[(0, 2)] == 0.0
        && m[(1, 2)] == 0.0
        && m[(2, 0)] == 0.0
        && m[(2, 1)] == 0.0
        && m[(2, 2)] == 1.0;
    if in_plane {
        let angle = (m[(1, 0)] - m[(0, 1)]).atan2(m[(0, 0)] + m[(1, 1)]);
        return nalgebra::Vector3::new(0.0, 0.0, angle);
    }
    rotation_vector(&nearest_rotation(m))
}

/// The rotation vector (axis × angle, angle in `[0, π]`) of `r`, through its unit
/// quaternion: `2 atan2(|v|, w)` keeps full relative precision at small angles, where the
/// trace's `acos` loses `ε/θ` (2e-10 absolute at θ = 1e-6).
pub fn rotation_vector(r: &Rotation3<f64>) -> nalgebra::Vector3<f64> {
    nalgebra::UnitQuaternion::from_rotation_matrix(r).scaled_axis()
}

/// The rotation nearest to `m` (in the Frobenius norm): nalgebra's iteration
/// (`Rotation3::from_matrix_eps`) to round-off, from [`orthonormalised`]. (Before, the
/// iteration stopped at `1e-12` from the identity: errors up to `1.3e-12`, the test below.)
pub fn nearest_rotation(m: &Matrix3<f64>) -> Rotation3<f64> {
    Rotation3::from_matrix_eps(m, f64::EPSILON, 100, orthonormalised(m))
}

/// The rotation whose first two columns are those of `m` made orthonormal (Gram–Schmidt):
/// for the nearly orthogonal truncated `R_ek(1)` a start from which the iteration towards
/// the nearest rotation converges in a step or two, where the identity needs dozens at
/// large angles (`Rotation3::identity()` when `m` is degenerate).
fn orthonormalised(m: &Matrix3<f64>) -> Rotation3<f64> {
    let first = m.column(0).into_owned();
    let second = m.column(1).into_owned();
    let Some(c0) = first.try_normalize(1e-12) else {
        return Rotation3::identity();
    };
    let Some(c1) = (second - c0 * c0.dot(&second)).try_normalize(1e-12) else {
        return Rotation3::identity();
    };
    let c2 = c0.cross(&c1);
    Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[c0, c1, c2]))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Against the polar factor by SVD (`U Vᵀ`), independently: a rotation plus a small
    /// perturbation (as the truncated series gives), at angles up to 3 rad. The old
    /// stopping rule (`1e-12` from the identity) is off by up to 1.3e-12 on these.
    #[test]
    fn the_nearest_rotation_is_the_polar_factor_to_round_off() {
        let mut worst = 0.0f64;
        for k in 0..200 {
            let x = k as f64;
            let axis =
                nalgebra::Vector3::new((0.7 * x).sin(), (1.3 * x).cos(), 0.5 + (0.3 * x).sin());
            let angle = 3.0 * ((0.37 * x).sin()).abs();
            let r = Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(axis), angle);
            let perturbation = Matrix3::from_fn(|i, j| 1e-3 * ((i * 3 + j) as f64 + x).sin());
            let m = r.matrix() + perturbation;
            let svd = m.svd(true, true);
            let polar = svd.u.expect("u") * svd.v_t.expect("v_t");
            worst = worst.max((nearest_rotation(&m).matrix() - polar).amax());
        }
        assert!(worst < 1e-14, "{worst:e}");
    }
}
#[cfg(test)]
mod planar {
    use super::*;

    /// The closed form for rotations about `e3` against the general path (nalgebra's
    /// iteration and the quaternion), on truncated planar rotations `a I + b J` with an
    /// unequal diagonal as the series gives, at angles up to 3 rad either way.
    #[test]
    fn the_planar_closed_form_is_the_general_nearest_rotation() {
        let mut worst = 0.0f64;
        for k in 0..400 {
            let x = f64::from(k);
            let angle = 3.0 * (0.37 * x).sin();
            let (s, c) = angle.sin_cos();
            let m = Matrix3::new(
                c * (1.0 + 1e-3 * (0.9 * x).sin()),
                -s * (1.0 - 2e-3 * (1.7 * x).cos()),
                0.0,
                s * (1.0 + 1e-3 * (0.3 * x).cos()),
                c * (1.0 - 1e-3 * (2.1 * x).sin()),
                0.0,
                0.0,
                0.0,
                1.0,
            );
            let general = rotation_vector(&nearest_rotation(&m));
            worst = worst.max((nearest_rotation_vector(&m) - general).amax());
        }
        assert!(worst < 2e-15, "{worst:e}");
    }
}

#[cfg(test)]
mod small_angles {
    use super::*;

    /// A planar truncated rotation `I + K̃ + c K̃²` is `a I + b J` in the plane, whose
    /// nearest rotation turns by `atan2(b, a)` exactly: the rotation vector keeps full
    /// relative precision down to 1e-6 rad (the trace's `acos` lost 2e-10 absolute there;
    /// measured now: 2e-16 relative).
    #[test]
    fn the_rotation_vector_is_exact_at_small_angles() {
        for theta in [1.0202e-6f64, 4.6e-6, 1e-5, 0.02, 0.5] {
            for c in [0.5, 0.3] {
                let k = Matrix3::new(0.0, -theta, 0.0, theta, 0.0, 0.0, 0.0, 0.0, 0.0);
                let m = Matrix3::identity() + k + k * k * c;
                let exact = m[(1, 0)].atan2(m[(0, 0)]);
                let angle = rotation_vector(&nearest_rotation(&m)).z;
                assert!(
                    (angle - exact).abs() <= 1e-15 * exact.abs(),
                    "θ = {theta}, c = {c}: {angle:e} vs {exact:e}"
                );
            }
        }
    }
}
