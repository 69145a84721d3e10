//! The pose of the generic evaluator and, optionally, its Jacobian by forward
//! differentiation of the recursion.

use nalgebra::{Matrix3, Vector3};

use super::kernels::{
    CROSS_TERMS, Columns, IDENTITY_MASK, bit, dot, entry, field_polynomials, max_abs, mul_add,
};
use super::{GenericEvaluator, accumulate};
use crate::Pose;
use crate::kinematics::chebyshev::{basis_values, integrate};

impl GenericEvaluator {
    /// The recursion, with the Jacobian when `jacobian` is given.
    pub(super) fn run(&mut self, xi: f64, q: &[f64], mut jacobian: Option<Columns<'_>>) -> Pose {
        assert_eq!(
            q.len(),
            self.n,
            "q has {} entries, the model has {} coordinates",
            q.len(),
            self.n
        );
        let (nk, lr, n) = (self.nk, self.lr, self.n);
        let active = self.active;

        // Field polynomials f = Σ q_i ψ_i and their negatives.
        field_polynomials(q, &self.field_of, &self.psi, nk, &mut self.fields);

        basis_values(xi, &mut self.t);

        // R_0 = I as constant polynomials; ∂R_0 = 0. Entries outside a structural mask
        // are never read, so stale coefficients there do no harm.
        for a in 0..3 {
            self.r_prev[(4 * a) * lr] = 1.0;
        }
        let mut r_mask_prev = IDENTITY_MASK;
        if let Some((d_rotation, d_displacement)) = jacobian.as_mut() {
            d_rotation.fill(Matrix3::zeros());
            d_displacement.fill(Vector3::zeros());
            self.dr_mask_prev.fill(0);
        }

        let mut rotation = Matrix3::identity();
        let mut displacement = Vector3::zeros();
        let mut magnitude = 1.0;

        for j in 1..=self.order {
            let len_prev = (j - 1) * nk + 1;
            let len_prod = j * nk;
            let len_cur = j * nk + 1;
            let t = &self.t[..len_cur + 1];
            let fields = &self.fields;
            let kpoly = |k: usize, negative: bool| {
                let s = if negative { 5 + k } else { k };
                &fields[s * nk..(s + 1) * nk]
            };
            let integrand = &mut self.integrand;
            let integral = &mut self.integral;

            // R_j = ∫ R_{j−1} K̃.
            let mut r_j = Matrix3::zeros();
            let mut r_mask_cur = 0u16;
            for a in 0..3 {
                for b in 0..3 {
                    let prod = &mut integrand[..len_prod];
                    prod.fill(0.0);
                    let mut any = false;
                    for &(c, k, negative) in &CROSS_TERMS[b] {
                        if active[k] && r_mask_prev & bit(a, c) != 0 {
                            mul_add(
                                kpoly(k, negative),
                                entry(&self.r_prev, lr, a, c, len_prev),
                                prod,
                            );
                            any = true;
                        }
                    }
                    if any {
                        let s = (3 * a + b) * lr;
                        let out = &mut self.r_cur[s..s + len_cur];
                        integrate(prod, out);
                        r_j[(a, b)] = dot(out, t);
                        if self.accumulating {
                            accumulate(&mut self.sums, lr + 1, 0, 3 * a + b, out);
                        }
                        r_mask_cur |= bit(a, b);
                    }
                }
            }

            // u_j = ∫ (R_j e1 + R_{j−1} φ).
            let mut u_j = Vector3::zeros();
            for a in 0..3 {
                let sum = &mut integrand[..len_cur];
                sum.fill(0.0);
                let mut any = false;
                if r_mask_cur & bit(a, 0) != 0 {
                    sum.copy_from_slice(entry(&self.r_cur, lr, a, 0, len_cur));
                    any = true;
                }
                for c in 1..3 {
                    if active[2 + c] && r_mask_prev & bit(a, c) != 0 {
                        mul_add(
                            kpoly(2 + c, false),
                            entry(&self.r_prev, lr, a, c, len_prev),
                            &mut sum[..len_prod],
                        );
                        any = true;
                    }
                }
                if any {
                    let out = &mut integral[..len_cur + 1];
                    integrate(sum, out);
                    u_j[a] = dot(out, t);
                    if self.accumulating {
                        accumulate(&mut self.sums, lr + 1, 0, 9 + a, out);
                    }
                }
            }

            // Jacobian columns.
            if let Some((d_rotation, d_displacement)) = jacobian.as_mut() {
                for i in 0..n {
                    let f = self.field_of[i];
                    let psi_pos = &self.psi[i * nk..(i + 1) * nk];
                    let psi_neg = &self.psi[(n + i) * nk..(n + i + 1) * nk];
                    match self.slot_of[i] {
                        Some(slot) => {
                            // ∂R_j = ∫ (∂R_{j−1} K̃ + R_{j−1} (ψ_i e_f)~).
                            let base = slot * 9 * lr;
                            let dr_prev = &self.dr_prev[base..base + 9 * lr];
                            let dr_cur = &mut self.dr_cur[base..base + 9 * lr];
                            let mask_prev = self.dr_mask_prev[slot];
                            let mut mask_cur = 0u16;
                            let mut d_r = Matrix3::zeros();
                            for a in 0..3 {
                                for b in 0..3 {
                                    let prod = &mut integrand[..len_prod];
                                    prod.fill(0.0);
                                    let mut any = false;
                                    for &(c, k, negative) in &CROSS_TERMS[b] {
                                        if active[k] && mask_prev & bit(a, c) != 0 {
                                            mul_add(
                                                kpoly(k, negative),
                                                entry(dr_prev, lr, a, c, len_prev),
                                                prod,
                                            );
                                            any = true;
                                        }
                                        if k == f && r_mask_prev & bit(a, c) != 0 {
                                            let psi = if negative { psi_neg } else { psi_pos };
                                            mul_add(
                                                psi,
                                                entry(&self.r_prev, lr, a, c, len_prev),
                                                prod,
                                            );
                                            any = true;
                                        }
                                    }
                                    if any {
                                        let s = (3 * a + b) * lr;
                                        let out = &mut dr_cur[s..s + len_cur];
                                        integrate(prod, out);
                                        d_r[(a, b)] = dot(out, t);
                                        if self.accumulating {
                                            accumulate(
                                                &mut self.sums,
                                                lr + 1,
                                                1 + i,
                                                3 * a + b,
                                                out,
                                            );
                                        }
                                        mask_cur |= bit(a, b);
                                    }
                                }
                            }
                            // ∂u_j = ∫ (∂R_j e1 + ∂R_{j−1} φ).
                            let mut d_u = Vector3::zeros();
                            for a in 0..3 {
                                let sum = &mut integrand[..len_cur];
                                sum.fill(0.0);
                                let mut any = false;
                                if mask_cur & bit(a, 0) != 0 {
                                    sum.copy_from_slice(entry(dr_cur, lr, a, 0, len_cur));
                                    any = true;
                                }
                                for c in 1..3 {
                                    if active[2 + c] && mask_prev & bit(a, c) != 0 {
                                        mul_add(
                                            kpoly(2 + c, false),
                                            entry(dr_prev, lr, a, c, len_prev),
                                            &mut sum[..len_prod],
                                        );
                                        any = true;
                                    }
                                }
                                if any {
                                    let out = &mut integral[..len_cur + 1];
                                    integrate(sum, out);
                                    d_u[a] = dot(out, t);
                                    if self.accumulating {
                                        accumulate(&mut self.sums, lr + 1, 1 + i, 9 + a, out);
                                    }
                                }
                            }
                            self.dr_mask_cur[slot] = mask_cur;
                            d_rotation[i] += d_r;
                            d_displacement[i] += d_u;
                        }
                        None => {
                            // Shear angle φ_c: ∂R = 0, ∂u_j = ∫ R_{j−1} ψ_i e_c.
                            let c = f - 2;
                            for a in 0..3 {
                                if r_mask_prev & bit(a, c) == 0 {
                                    continue;
                                }
                                let prod = &mut integrand[..len_prod];
                                prod.fill(0.0);
                                mul_add(psi_pos, entry(&self.r_prev, lr, a, c, len_prev), prod);
                                let out = &mut integral[..len_prod + 1];
                                integrate(prod, out);
                                d_displacement[i][a] += dot(out, t);
                                if self.accumulating {
                                    accumulate(&mut self.sums, lr + 1, 1 + i, 9 + a, out);
                                }
                            }
                        }
                    }
                }
                std::mem::swap(&mut self.dr_prev, &mut self.dr_cur);
                std::mem::swap(&mut self.dr_mask_prev, &mut self.dr_mask_cur);
            }

            rotation += r_j;
            displacement += u_j;
            magnitude += max_abs(r_j.iter()) + max_abs(u_j.iter());
            self.terms[j - 1] = (r_j, u_j);
            std::mem::swap(&mut self.r_prev, &mut self.r_cur);
            r_mask_prev = r_mask_cur;
        }
        self.term_magnitude = magnitude;

        Pose {
            rotation,
            displacement,
        }
    }
}
