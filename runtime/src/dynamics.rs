//! The equations of motion of a flexible link on a hub turning about the body axis `e3`
//! (THEORY.md, "Energies and equations of motion"), assembled from generated kinematics.
//!
//! Skeleton: the API is fixed, the bodies are being written.

use nalgebra::{DMatrix, DVector, Vector3};

use crate::Kinematics;
use crate::Coordinate;
use crate::integrator::SecondOrderSystem;
use crate::scene::Scene;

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

/// What a simulation records at each step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Observables {
    /// Hub angle `θ`, rad.
    pub hub_angle: f64,
    /// Tip displacement `L u_k(1)` in the hub frame, m.
    pub tip_displacement: Vector3<f64>,
    /// Tip section rotation as a rotation vector (axis × angle, from the orthonormal
    /// polar factor of `R_ek(1)`), rad.
    pub tip_rotation: Vector3<f64>,
    /// Torque driving the hub, N m (the prescribed motion's reaction, or the applied torque).
    pub hub_torque: f64,
}

/// A scene's flexible link: its kinematics, parameters and Gauss rule.
pub struct FlexibleLink {
    _kinematics: &'static (dyn Kinematics + Sync),
    _coordinates: &'static [Coordinate],
}

impl FlexibleLink {
    /// The link of `scene` with the given kinematics (which must support
    /// `Kinematics::directional_at`) and coordinates.
    ///
    /// # Errors
    /// A one-line message when the kinematics lack the dynamics stage or do not match the
    /// scene's coordinates.
    pub fn new(
        scene: &Scene,
        kinematics: &'static (dyn Kinematics + Sync),
        coordinates: &'static [Coordinate],
    ) -> Result<FlexibleLink, String> {
        let _ = scene;
        Ok(FlexibleLink { _kinematics: kinematics, _coordinates: coordinates })
    }

    /// Number of second-order coordinates: the elastic ones, plus the hub angle (last)
    /// when the hub is torque-driven.
    pub fn dimension(&self) -> usize {
        todo!("being written")
    }

    /// Initial `(q, q̇)` from the scene's `[initial]` (hub angle 0, at rest).
    pub fn initial_state(&self) -> (DVector<f64>, DVector<f64>) {
        todo!("being written")
    }

    /// Energies at `(t, q, q̇)`.
    pub fn energies(&self, t: f64, q: &DVector<f64>, v: &DVector<f64>) -> Energies {
        let _ = (t, q, v);
        todo!("being written")
    }

    /// Recorded quantities at `(t, q, q̇, q̈)`.
    pub fn observe(&self, t: f64, q: &DVector<f64>, v: &DVector<f64>, a: &DVector<f64>) -> Observables {
        let _ = (t, q, v, a);
        todo!("being written")
    }
}

impl SecondOrderSystem for FlexibleLink {
    fn dimension(&self) -> usize {
        FlexibleLink::dimension(self)
    }

    fn residual(&mut self, t: f64, q: &DVector<f64>, v: &DVector<f64>, a: &DVector<f64>, out: &mut DVector<f64>) {
        let _ = (t, q, v, a, out);
        todo!("being written")
    }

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
        crate::integrator::finite_difference_iteration_matrix(self, t, q, v, a, coefficient_q, coefficient_v, out);
    }
}
