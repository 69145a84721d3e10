//! What a run records: energies, observables and the a-posteriori truncation estimate.

use nalgebra::{DVector, Rotation3};

use super::{Energies, FlexibleLink, Observables};
use crate::simulator::HubDrive;

impl FlexibleLink {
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
}
