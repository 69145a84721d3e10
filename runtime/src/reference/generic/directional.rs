//! The directional mode of the generic evaluator: the recursion on second-order jets
//! along a direction `v`, for the pose with its first and second derivatives along `v`.

use nalgebra::{Matrix3, Vector3};

use super::kernels::{
    IDENTITY_MASK, Source, Step, displacement_step, field_polynomials, max_abs, rotation_step,
};
use super::{GenericEvaluator, OUTPUTS};
use crate::Pose;
use crate::kinematics::chebyshev::basis_values;

impl GenericEvaluator {
    /// Directional mode: at `ξ`, the pose of the order-`m` series, its derivative along
    /// `v`, `D[v] = Σ_i v_i ∂/∂q_i`, and its second derivative `D²[v, v]`, as
    /// `[pose, D[v] pose, D²[v, v] pose]` (rotation and displacement in each). All three
    /// are exact for the truncated series (no finite differences). For `v = q̇` they are
    /// `(R, u)`, `(Ṙ, u̇)` and the convective part `(J̇ q̇)` of the second time derivative.
    ///
    /// Along the line `q + t v` the fields are `K(t) = K(q) + t K(v)`,
    /// `φ(t) = φ(q) + t φ(v)`, so each term is a polynomial in `t`; the recursion runs
    /// on its second-order jets `R_j = R_j^0 + t R_j^1 + t² R_j^2 + O(t³)` (likewise
    /// `u_j`), with `K̃ = K̃(q)`, `K̃_v = K̃(v)`, `φ = φ(q)`, `φ_v = φ(v)`:
    ///
    /// ```text
    /// R_0^0 = I,   R_0^1 = R_0^2 = 0
    /// R_j^0 = ∫ R_{j−1}^0 K̃
    /// R_j^1 = ∫ (R_{j−1}^1 K̃ + R_{j−1}^0 K̃_v)
    /// R_j^2 = ∫ (R_{j−1}^2 K̃ + R_{j−1}^1 K̃_v)
    /// u_j^k = ∫ (R_j^k e1 + R_{j−1}^k φ + R_{j−1}^{k−1} φ_v)     (last term for k ≥ 1)
    /// pose = (Σ_j R_j^0, Σ_j u_j^0),   D[v] = (Σ_j R_j^1, Σ_j u_j^1),
    /// D²[v, v] = 2 (Σ_j R_j^2, Σ_j u_j^2)
    /// ```
    ///
    /// The pose is bit-for-bit that of [`GenericEvaluator::pose`], and [`terms`] and
    /// [`term_magnitude`] describe it afterwards. The jet buffers are allocated in
    /// [`GenericEvaluator::new`]: this does not allocate. A step has five polynomial
    /// products per matrix entry where the pose has one, so the call costs about 4–6
    /// pose evaluations, independently of the number of coordinates `n` (the Jacobian
    /// costs about `n`).
    ///
    /// [`terms`]: GenericEvaluator::terms
    /// [`term_magnitude`]: GenericEvaluator::term_magnitude
    ///
    /// # Panics
    /// If `q` or `v` has a length other than [`GenericEvaluator::n_coordinates`].
    pub fn directional(&mut self, xi: f64, q: &[f64], v: &[f64]) -> [Pose; 3] {
        assert_eq!(
            q.len(),
            self.n,
            "q has {} entries, the model has {} coordinates",
            q.len(),
            self.n
        );
        assert_eq!(
            v.len(),
            self.n,
            "v has {} entries, the model has {} coordinates",
            v.len(),
            self.n
        );
        let (nk, lr) = (self.nk, self.lr);
        let active = self.active;

        field_polynomials(q, &self.field_of, &self.psi, nk, &mut self.fields);
        field_polynomials(v, &self.field_of, &self.psi, nk, &mut self.fields_v);
        basis_values(xi, &mut self.t);

        // R_0^0 = I; R_0^1 = R_0^2 = 0 (empty masks: their stale entries are never read).
        for a in 0..3 {
            self.r_prev[(4 * a) * lr] = 1.0;
        }
        let mut masks_prev = [IDENTITY_MASK, 0, 0];

        let mut rotation = [Matrix3::identity(), Matrix3::zeros(), Matrix3::zeros()];
        let mut displacement = [Vector3::zeros(); 3];
        let mut magnitude = 1.0;

        for j in 1..=self.order {
            let step = Step::new(j, nk, lr);
            let t = &self.t[..step.len_cur + 1];
            let (fields, fields_v) = (&self.fields[..], &self.fields_v[..]);
            let (r1_prev, r2_prev) = self.jet_prev.split_at(9 * lr);
            let (r1_cur, r2_cur) = self.jet_cur.split_at_mut(9 * lr);
            let source = |r, mask, fields| Source { r, mask, fields };
            let r0_prev = &self.r_prev[..];
            // The products of R_j^k, k = 0, 1, 2: the same for u_j^k.
            let s0 = [source(r0_prev, masks_prev[0], fields)];
            let s1 = [
                source(r1_prev, masks_prev[1], fields),
                source(r0_prev, masks_prev[0], fields_v),
            ];
            let s2 = [
                source(r2_prev, masks_prev[2], fields),
                source(r1_prev, masks_prev[1], fields_v),
            ];
            let mut masks_cur = [0u16; 3];
            let mut u_j = [Vector3::zeros(); 3];
            let mut r_j = [Matrix3::zeros(); 3];
            for (k, (sources, out)) in [
                (&s0[..], &mut self.r_cur[..]),
                (&s1[..], r1_cur),
                (&s2[..], r2_cur),
            ]
            .into_iter()
            .enumerate()
            {
                // Station mode: the rate's and the convective jets' sums, and the pose's
                // unless they come from the pass of `pose_with_jacobian`.
                let len = self.lr + 1;
                let jet = if k == 0 { 0 } else { self.n + k };
                let mut sink = (self.accumulating && (k > 0 || !self.jacobian_pass))
                    .then(|| &mut self.sums[jet * OUTPUTS * len..(jet + 1) * OUTPUTS * len]);
                let (r, mask) = rotation_step(
                    step,
                    active,
                    sources,
                    t,
                    &mut self.integrand,
                    out,
                    sink.as_deref_mut(),
                );
                u_j[k] = displacement_step(
                    step,
                    active,
                    out,
                    mask,
                    sources,
                    t,
                    &mut self.integrand,
                    &mut self.integral,
                    sink,
                );
                r_j[k] = r;
                masks_cur[k] = mask;
            }
            for k in 0..3 {
                rotation[k] += r_j[k];
                displacement[k] += u_j[k];
            }
            magnitude += max_abs(r_j[0].iter()) + max_abs(u_j[0].iter());
            self.terms[j - 1] = (r_j[0], u_j[0]);
            std::mem::swap(&mut self.r_prev, &mut self.r_cur);
            std::mem::swap(&mut self.jet_prev, &mut self.jet_cur);
            masks_prev = masks_cur;
        }
        self.term_magnitude = magnitude;

        [
            Pose {
                rotation: rotation[0],
                displacement: displacement[0],
            },
            Pose {
                rotation: rotation[1],
                displacement: displacement[1],
            },
            Pose {
                rotation: 2.0 * rotation[2],
                displacement: 2.0 * displacement[2],
            },
        ]
    }
}
