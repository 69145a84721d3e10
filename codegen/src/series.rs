//! The exact expansion of the cross-section rotation and the neutral-axis displacement
//! (THEORY.md [3.19]–[3.30]) in the generalised coordinates.

use ritz::{Field, FieldSpec};

use crate::basis::trial_function;
use crate::qpoly::{QMat3, QPoly, QVec3, identity_mat_in, mat_mul, skew};
use crate::ring::Coefficient;
use crate::xipoly::XiPoly;

/// A generalised coordinate `q_i` and its exact trial function `ψ_i`.
#[derive(Clone, Debug, PartialEq)]
pub struct CoordinateSpec {
    /// The field it discretises.
    pub field: Field,
    /// Mode index within the field.
    pub mode: usize,
    /// `ψ_i(ξ)`, exact.
    pub trial: XiPoly,
}

impl CoordinateSpec {
    /// `K3_0`, `phi12_2`: the name used in snapshots and generated comments.
    pub fn name(&self) -> String {
        format!("{}_{}", self.field.name(), self.mode)
    }
}

/// The coordinates of `fields`, field-major (`K1, K2, K3, phi12, phi13`, then mode),
/// whatever order `fields` lists them in.
pub fn coordinates(fields: &[FieldSpec]) -> Vec<CoordinateSpec> {
    let mut sorted = fields.to_vec();
    sorted.sort_by_key(|f| f.field);
    sorted
        .iter()
        .flat_map(|f| {
            (0..f.modes).map(move |mode| CoordinateSpec {
                field: f.field,
                mode,
                trial: trial_function(f.basis, mode),
            })
        })
        .collect()
}

/// Names of the coordinates, in order.
pub fn coordinate_names(coordinates: &[CoordinateSpec]) -> Vec<String> {
    coordinates.iter().map(CoordinateSpec::name).collect()
}

/// The strain field `f(ξ) = Σ_{i ∈ f} ψ_i(ξ) q_i` as a [`QPoly`] (zero when `f` is inactive).
pub fn field_polynomial(coordinates: &[CoordinateSpec], field: Field) -> QPoly {
    field_polynomial_in((), coordinates, field)
}

/// [`field_polynomial`] in the ring `C`.
fn field_polynomial_in<C: Coefficient>(
    context: C::Context,
    coordinates: &[CoordinateSpec],
    field: Field,
) -> QPoly<C> {
    let n = coordinates.len();
    let mut p = QPoly::zero(n);
    for (i, c) in coordinates.iter().enumerate() {
        if c.field == field {
            p = p.add(&QPoly::linear(n, i, C::from_exact(context, &c.trial)));
        }
    }
    p
}

/// The terms of the truncated series: `rotation[j−1] = R_ekj`, `displacement[j−1] = u_kj`,
/// each homogeneous of degree `j` in `q`.
#[derive(Clone, Debug)]
pub struct Series<C: Coefficient = XiPoly> {
    /// Number of coordinates.
    pub n: usize,
    /// `R_ek1 … R_ekm`.
    pub rotation: Vec<QMat3<C>>,
    /// `u_k1 … u_km`.
    pub displacement: Vec<QVec3<C>>,
    /// The ring's context (the node set of a sampled series).
    pub context: C::Context,
}

/// Expands to order `m`:
/// `R_ek0 = I`, `R_ekj = ∫_0^ξ R_ek(j−1) K̃ ds` [3.19], and, with `φ = φ12 e2 + φ13 e3`
/// (the small-shear tangent `kt = e1 + φ` of [3.27]),
/// `u_kj = ∫_0^ξ (R_ekj e1 + R_ek(j−1) φ) ds` [3.29]–[3.30] (total degree `j`).
pub fn expand(coordinates: &[CoordinateSpec], order: usize) -> Series {
    expand_in((), coordinates, order)
}

/// [`expand`] in the ring `C` (the trial functions brought into it by
/// [`Coefficient::from_exact`]).
pub fn expand_in<C: Coefficient>(
    context: C::Context,
    coordinates: &[CoordinateSpec],
    order: usize,
) -> Series<C> {
    let n = coordinates.len();
    let curvature: QVec3<C> =
        [Field::K1, Field::K2, Field::K3].map(|f| field_polynomial_in(context, coordinates, f));
    let k_skew = skew(&curvature);
    let phi12 = field_polynomial_in(context, coordinates, Field::Phi12);
    let phi13 = field_polynomial_in(context, coordinates, Field::Phi13);
    let mut previous = identity_mat_in(context, n);
    let mut rotation = Vec::with_capacity(order);
    let mut displacement = Vec::with_capacity(order);
    for _ in 1..=order {
        let product = mat_mul(&previous, &k_skew);
        let r_j: QMat3<C> = product.map(|row| row.map(|p| p.antiderivative(context)));
        let u_j: QVec3<C> = std::array::from_fn(|a| {
            r_j[a][0]
                .add(&previous[a][1].mul(&phi12))
                .add(&previous[a][2].mul(&phi13))
                .antiderivative(context)
        });
        rotation.push(r_j.clone());
        displacement.push(u_j);
        previous = r_j;
    }
    Series {
        n,
        rotation,
        displacement,
        context,
    }
}

impl<C: Coefficient> Series<C> {
    /// The first `order` terms (the series to a lower order: the terms do not depend on
    /// where it is truncated).
    pub fn truncated(&self, order: usize) -> Series<C> {
        assert!(
            order <= self.order(),
            "cannot extend a series by truncating it"
        );
        Series {
            n: self.n,
            rotation: self.rotation[..order].to_vec(),
            displacement: self.displacement[..order].to_vec(),
            context: self.context,
        }
    }

    /// Truncation order `m`.
    pub fn order(&self) -> usize {
        self.rotation.len()
    }

    /// `R_ek^(m) = I + R_ek1 + … + R_ekm`.
    pub fn total_rotation(&self) -> QMat3<C> {
        let mut sum = identity_mat_in(self.context, self.n);
        for term in &self.rotation {
            for r in 0..3 {
                for c in 0..3 {
                    sum[r][c] = sum[r][c].add(&term[r][c]);
                }
            }
        }
        sum
    }

    /// `u_k^(m) = u_k1 + … + u_km`.
    pub fn total_displacement(&self) -> QVec3<C> {
        let mut sum: QVec3<C> = std::array::from_fn(|_| QPoly::zero(self.n));
        for term in &self.displacement {
            for a in 0..3 {
                sum[a] = sum[a].add(&term[a]);
            }
        }
        sum
    }
}

impl Series {
    /// Readable algebra of every term, for snapshots: one block per `R_ekj[r][c]` and
    /// `u_kj[a]` that is not zero, terms sorted.
    pub fn display(&self, coordinates: &[CoordinateSpec]) -> String {
        let names = coordinate_names(coordinates);
        let mut s = String::new();
        for (j, (r, u)) in self.rotation.iter().zip(&self.displacement).enumerate() {
            for (row, entries) in r.iter().enumerate() {
                for (col, p) in entries.iter().enumerate() {
                    if !p.is_zero() {
                        s += &format!(
                            "R_ek{}[{row}][{col}] =\n{}\n\n",
                            j + 1,
                            indent(&p.display(&names))
                        );
                    }
                }
            }
            for (a, p) in u.iter().enumerate() {
                if !p.is_zero() {
                    s += &format!("u_k{}[{a}] =\n{}\n\n", j + 1, indent(&p.display(&names)));
                }
            }
        }
        s
    }
}

fn indent(text: &str) -> String {
    text.lines()
        .map(|l| format!("    {l}\n"))
        .collect::<String>()
        .trim_end()
        .to_string()
}

/// `∫_0^1 p` of a coefficient, used by tests and reports.
pub fn integral_over_beam(p: &XiPoly) -> crate::rational::Rational {
    p.integral().at_tip()
}

/// The runtime description of the coordinates of `fields` (trial functions in power and
/// shifted-Chebyshev form, each coefficient rounded once, and the exact power form), for
/// tools that evaluate a model without compiling it (the generic path).
pub fn runtime_coordinates(fields: &[ritz::FieldSpec]) -> Vec<ritz::Coordinate> {
    use std::borrow::Cow;
    coordinates(fields)
        .into_iter()
        .map(|c| {
            let exact: Vec<&'static str> = c
                .trial
                .coeffs()
                .iter()
                .map(|r| &*Box::leak(crate::rational::to_exact_string(r).into_boxed_str()))
                .collect();
            ritz::Coordinate {
                field: c.field,
                mode: c.mode,
                power: Cow::Owned(
                    c.trial
                        .coeffs()
                        .iter()
                        .map(crate::rational::to_f64)
                        .collect(),
                ),
                power_exact: Cow::Owned(exact),
                chebyshev: Cow::Owned(
                    c.trial
                        .to_chebyshev()
                        .iter()
                        .map(crate::rational::to_f64)
                        .collect(),
                ),
            }
        })
        .collect()
}
