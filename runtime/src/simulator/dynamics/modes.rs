//! The lowest mode of the linearised link, for an initial shape given by its tip rotation.

use nalgebra::{DMatrix, DVector, Matrix3, Vector3};

use super::{FlexibleLink, axial};

impl FlexibleLink {
    /// The lowest mode of the linearised, non-rotating link (`K x = λ M(0) x`), scaled so
    /// that its tip rotation angle is `angle`.
    pub(super) fn lowest_mode_with_tip_rotation(&self, angle: f64) -> Result<Vec<f64>, String> {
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
