//! Small vibrations about an equilibrium: the linearised equations
//! `M δq̈ + (D + G) δq̇ + K_eff δq = 0` from the exact iteration matrix
//! `S(c_q, c_v) = ∂r/∂q̈ + c_v ∂r/∂q̇ + c_q ∂r/∂q` at the equilibrium (`q̇ = q̈ = 0`):
//! `M = S(0, 0)`, `D + G = S(0, 1) − M` (damping and gyroscopic terms), `K_eff = S(1, 0) − M`
//! (with the loads' geometric stiffness and the centrifugal softening and stiffening), and
//! the quadratic eigenproblem `(s² M + s (D + G) + K_eff) φ = 0` through its first-order
//! form `A = [[0, σ I], [−M⁻¹ K_eff / σ, −M⁻¹ (D + G)]]` (state `(δq, δq̇/σ)`): eigenvalues by nalgebra's real Schur
//! form, each eigenvector by inverse iteration on `A − s I`.

use nalgebra::{Complex, DMatrix, DVector};

use super::dynamics::FlexibleLink;

/// The linearised equations at an equilibrium.
#[derive(Clone, Debug, PartialEq)]
pub struct Linearised {
    /// `M`.
    pub mass: DMatrix<f64>,
    /// `D + G`: damping and gyroscopic.
    pub damping_gyroscopic: DMatrix<f64>,
    /// `K_eff`.
    pub stiffness: DMatrix<f64>,
}

/// One eigenvalue `s` of the quadratic eigenproblem and its mode `φ` (the coordinates'
/// part of the eigenvector, scaled to a largest component of 1, real and positive).
#[derive(Clone, Debug, PartialEq)]
pub struct Eigenpair {
    /// `s`.
    pub value: Complex<f64>,
    /// `φ`.
    pub mode: DVector<Complex<f64>>,
}

impl FlexibleLink {
    /// `M`, `D + G`, `K_eff` at the equilibrium `q` (module docs).
    pub fn linearise(&mut self, q: &DVector<f64>) -> Linearised {
        let n = q.len();
        let zero = DVector::zeros(n);
        let mut at = |cq: f64, cv: f64| {
            let mut out = DMatrix::zeros(n, n);
            self.exact_iteration_matrix(0.0, q, &zero, &zero, cq, cv, &mut out);
            out
        };
        let mass = at(0.0, 0.0);
        let damping_gyroscopic = at(0.0, 1.0) - &mass;
        let stiffness = at(1.0, 0.0) - &mass;
        Linearised {
            mass,
            damping_gyroscopic,
            stiffness,
        }
    }
}

impl Linearised {
    /// Every eigenvalue (`2n`) with its mode; `Err` where `M` is singular.
    pub fn eigenpairs(&self) -> Result<Vec<Eigenpair>, String> {
        let n = self.mass.nrows();
        let lu = self.mass.clone().lu();
        let (Some(mk), Some(mc)) = (
            lu.solve(&self.stiffness),
            lu.solve(&self.damping_gyroscopic),
        ) else {
            return Err("the mass matrix is singular".into());
        };
        // In the state (q, q̇/σ), σ² ≈ ‖M⁻¹ K‖: the first-order matrix has norm about 2σ
        // instead of σ², so the Schur form's error, relative to the norm, costs the low
        // frequencies σ/ω instead of (σ/ω)².
        let sigma = mk
            .amax()
            .max(mc.amax().powi(2))
            .sqrt()
            .max(f64::MIN_POSITIVE);
        let mut a = DMatrix::zeros(2 * n, 2 * n);
        for i in 0..n {
            a[(i, n + i)] = sigma;
            for j in 0..n {
                a[(n + i, j)] = -mk[(i, j)] / sigma;
                a[(n + i, n + j)] = -mc[(i, j)];
            }
        }
        let schur = nalgebra::linalg::Schur::try_new(a.clone(), f64::EPSILON, 1000 * 2 * n)
            .ok_or_else(|| "the eigenvalues did not converge (Schur iterations)".to_string())?;
        let values = schur.complex_eigenvalues();
        let size = a.amax().max(1.0);
        let a = a.map(|x| Complex::new(x, 0.0));
        let mut found: Vec<(Complex<f64>, DVector<Complex<f64>>)> = Vec::new();
        let mut pairs = Vec::with_capacity(2 * n);
        for (k, &s) in values.iter().enumerate() {
            // Inverse iteration, shifted off `s` by a relative 1e-10 so the solve is
            // regular: a few steps reach round-off for a simple eigenvalue. A repeated
            // eigenvalue's copies start from different vectors and are kept orthogonal to
            // the ones already found at (nearly) the same value.
            let shift = s + Complex::new(1e-10 * size, 1e-10 * size);
            let lu = (&a - DMatrix::identity(2 * n, 2 * n) * shift).lu();
            let mut x = DVector::from_fn(2 * n, |i, _| {
                Complex::new(1.0 + 0.37 * ((i * (k + 1)) % 7) as f64, 0.0)
            });
            let near: Vec<&DVector<Complex<f64>>> = found
                .iter()
                .filter(|(t, _)| (t - s).norm() <= 1e-6 * size)
                .map(|(_, v)| v)
                .collect();
            for _ in 0..3 {
                x = lu
                    .solve(&x)
                    .ok_or_else(|| "an eigenvector's shifted system is singular".to_string())?;
                for v in &near {
                    let projection = v.dotc(&x);
                    x -= *v * projection;
                }
                let norm = x.norm();
                x /= Complex::new(norm, 0.0);
            }
            found.push((s, x.clone()));
            let mut mode = x.rows(0, n).into_owned();
            let (largest, _) = mode.iter().enumerate().fold((0, 0.0), |(k, m), (i, z)| {
                if z.norm() > m { (i, z.norm()) } else { (k, m) }
            });
            let pivot = mode[largest];
            if pivot.norm() > 0.0 {
                mode /= pivot;
            }
            pairs.push(Eigenpair { value: s, mode });
        }
        Ok(pairs)
    }
}
