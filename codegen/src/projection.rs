//! The projected equations of motion in exact rationals (THEORY.md, "Projected
//! equations"): every inertia row of the link as a polynomial in the variables
//! `z = (q, q̇, q̈, y)` of [`ritz::ProjectedVariables`], integrated over `ξ` exactly.
//!
//! With `p̂ = (ρ + ξ) e1 + u` (the neutral axis in units of `L`), the time derivative
//! along the motion `𝒟 = Σ_k (q̇_k ∂/∂q_k + q̈_k ∂/∂q̇_k) + Σ_j α_j ∂/∂ω_j`, and
//! `Â = b + α × p̂ + ω × (ω × p̂) + 2 ω × 𝒟u + 𝒟²u` (the acceleration over `L`):
//!
//! - translation (beam: `∫ … dξ`, payload: at `ξ = 1`): forces `u_{,i}·Â`, hub row
//!   `(e3 × p̂)·Â`, kinetic energy `½ |v̂|²` (`v̂ = ω × p̂ + 𝒟u`), first moment `p̂`, and
//!   a chain link's root sums: inertia force `Â`, momentum `v̂`, angular momentum
//!   `(e3 × p̂)·v̂`;
//! - rotary inertia about section axis `c`, with `ω_s = Rᵀω + vect(skew(Rᵀ 𝒟R))` and
//!   `W_i = vect(skew(Rᵀ R_{,i}))`: forces `(𝒟W_i)_c ω_{s,c} + W_{i,c} (𝒟ω_s)_c −
//!   (∂ω_s/∂q_i)_c ω_{s,c}` (Lagrange's form), hub row `(𝒟(Rᵀe3))_c ω_{s,c} +
//!   (Rᵀe3)_c (𝒟ω_s)_c`, kinetic energy `½ ω_{s,c}²`, angular momentum `(Rᵀe3)_c ω_{s,c}`;
//! - tip loads: dead `u_{,i}(1)·f + W_i(1)·(R(1)ᵀ m)`, follower `u_{,i}(1)·(R(1) f) + W_i(1)·m`.
//!
//! These are the same expressions the Gauss-point assembly evaluates
//! (`ritz::simulator::dynamics`), expanded instead of sampled.

use num_traits::Zero;
use ritz::{BaseClass, GroupKind, ProjectedVariables};

use crate::qpoly::{Monomial, QMat3, QPoly, QVec3};
use crate::rational::Rational;
use crate::ring::{Approx, Coefficient, Nodal, Nodes, Scalar};
use crate::series::{CoordinateSpec, expand_in};
use crate::xipoly::XiPoly;

/// What the equations include besides the beam's translation.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Inertia {
    /// Rotary inertia of the sections.
    pub rotary: bool,
    /// A rigid tip mass with its inertia.
    pub payload: bool,
}

/// A polynomial in `z`: monomials with coefficients in `S`.
pub type Poly<S> = Vec<(Monomial, S)>;

/// An exact polynomial in `z`: monomials with rational coefficients.
pub type ExactPoly = Poly<Rational>;

/// Which of the rows that serve particular uses a projection holds: all of them for a
/// generated model (any scene may use it), only what its one scene uses on the uncompiled
/// path. A load group left out is absent from the groups, so a link that has that load
/// falls back to the Gauss points (`ProjectedWork::new`) rather than miss it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Uses {
    /// A chain link's root sums (`Row::root_sum`; left out: empty rows).
    pub root_sums: bool,
    /// The dead tip load's group.
    pub dead_load: bool,
    /// The follower tip load's group.
    pub follower_load: bool,
    /// The derivatives by the base's motion (`ω`, `α`, `b`) and those of the hub row:
    /// the tangent of a torque-driven hub's angle and a chain's couplings (left out:
    /// empty, for a prescribed hub, whose tangent reads only the `q`, `q̇`, `q̈` columns).
    pub base_tangent: bool,
}

impl Uses {
    /// Every row.
    pub const ALL: Uses = Uses {
        root_sums: true,
        dead_load: true,
        follower_load: true,
        base_tangent: true,
    };
}

/// One row of the projected equations (exact unless `S` says otherwise).
#[derive(Clone, Debug)]
pub struct Row<S = Rational> {
    /// The polynomial.
    pub value: Poly<S>,
    /// Its derivatives by the differentiated variables (`None`: not needed, an energy row).
    pub derivatives: Option<Vec<Poly<S>>>,
    /// A chain link's root sum (inertia force, momentum, angular momentum): emitted in
    /// the group's `root_sums` program alone, so a one-link residual does not pay for it.
    pub root_sum: bool,
}

/// The projected equations of one model at one order (exact unless `S` says otherwise).
#[derive(Clone, Debug)]
pub struct Projection<S = Rational> {
    /// The variables.
    pub variables: ProjectedVariables,
    /// The groups in row order, with their rows.
    pub groups: Vec<(GroupKind, Vec<Row<S>>)>,
}

/// The a-priori size of a projection: the monomials in `q` of its highest-degree rows,
/// `C(n + d, d)`, with `d = 2m − 1` (translation), `4m − 2` (rotary inertia), `3m − 1`
/// (tip loads). The builder compares it with its limit before expanding anything.
pub fn estimated_monomials(n: usize, order: usize, inertia: Inertia) -> u128 {
    let degree = if inertia.rotary || inertia.payload {
        4 * order - 2
    } else {
        // The dead moment's rows, 3m − 1, are the highest (translation: 2m − 1).
        3 * order - 1
    };
    binomial(n + degree, degree)
}

fn binomial(n: usize, k: usize) -> u128 {
    (0..k).fold(1u128, |acc, i| acc * (n - i) as u128 / (i as u128 + 1))
}

/// The cost model that decides whether a model carries projected equations (the
/// builder's and the uncompiled path's): the size first, a-priori, then the rounding of
/// the expanded form at large amplitude.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CostModel {
    /// The largest [`estimated_monomials`].
    pub monomials: u128,
    /// The curvature amplitude `θ` (rad) of [`rounding_amplification`].
    pub amplitude: f64,
    /// The largest [`rounding_amplification`] at that amplitude.
    pub amplification: f64,
}

impl CostModel {
    /// The projected equations of the model when the cost model admits them, else
    /// `None` (the model assembles at the Gauss points): `C(n + d, d)` within
    /// [`CostModel::monomials`], checked before anything is expanded, and the expanded
    /// form's [`rounding_amplification`] at [`CostModel::amplitude`] within
    /// [`CostModel::amplification`].
    pub fn admit(
        &self,
        coordinates: &[CoordinateSpec],
        order: usize,
        base: BaseClass,
        inertia: Inertia,
    ) -> Option<Projection> {
        self.admit_in::<XiPoly>((), coordinates, order, base, inertia, Uses::ALL)
    }

    /// [`CostModel::admit`] with the expansion in the ring `C`: the sampled ring
    /// ([`CostModel::admit_sampled`]) for the uncompiled path.
    pub fn admit_in<C: Dots>(
        &self,
        context: C::Context,
        coordinates: &[CoordinateSpec],
        order: usize,
        base: BaseClass,
        inertia: Inertia,
        uses: Uses,
    ) -> Option<Projection<C::Scalar>> {
        if estimated_monomials(coordinates.len(), order, inertia) > self.monomials {
            return None;
        }
        let projection = project_in::<C>(context, coordinates, order, base, inertia, uses);
        (rounding_amplification(&projection, coordinates, self.amplitude) <= self.amplification)
            .then_some(projection)
    }

    /// [`CostModel::admit`] in `f64` on [`sampled_nodes`]: the uncompiled path's
    /// projection, integrated exactly by the Gauss rule (no rational arithmetic).
    pub fn admit_sampled(
        &self,
        coordinates: &[CoordinateSpec],
        order: usize,
        base: BaseClass,
        inertia: Inertia,
        uses: Uses,
    ) -> Option<Projection<Approx>> {
        self.admit_in::<Nodal>(
            sampled_nodes(coordinates, order, inertia),
            coordinates,
            order,
            base,
            inertia,
            uses,
        )
    }
}

/// The Gauss nodes on which the sampled projection of the model is exact: with `p` the
/// highest trial degree, the series to order `m + 1` integrates up to degree `(m + 1)(p + 1)`
/// (`u_k(m+1)`'s integrand `R_ek(m+1) e1`: at least one node more), the translation rows are of
/// degree up to `2m(p + 1) + 2` in `ξ` and the rotary rows `4m(p + 1)` (at most `2G − 1`).
pub fn sampled_nodes(
    coordinates: &[CoordinateSpec],
    order: usize,
    inertia: Inertia,
) -> &'static Nodes {
    let p = coordinates
        .iter()
        .map(|c| c.trial.degree())
        .max()
        .unwrap_or(0);
    let series = (order + 1) * (p + 1) + 1;
    let rows = if inertia.rotary || inertia.payload {
        4 * order * (p + 1)
    } else {
        2 * order * (p + 1) + 2
    };
    crate::ring::nodes(series.max(rows / 2 + 1))
}

/// The rounding amplification of the monomial form at curvature amplitude `theta`: the
/// largest ratio, over the coefficient polynomials `C_β(q)` of every row's factored form
/// `P(z) = Σ_β y^β C_β(q)` (`y` the variables after `q`: what the emitted code sums) and
/// over the sample states `q̂`, of the sum of the magnitudes of its terms to the
/// polynomial's size on the samples:
///
/// ```text
/// κ(θ) = max_β max_s Σ_α |c_α q̂_s^α| / max_s |C_β(q̂_s)|.
/// ```
///
/// The samples are `q = 0` and each coordinate alone at `k/8` of `±θ / ∫₀¹|ψ_i| dξ`,
/// `k = 1 … 8` (at the last its field's total curvature is `∫|K| dξ = θ`): the
/// polynomial's size is taken over the whole range, not where it happens to vanish.
/// Summing `C_β` in `f64` errs by at most about `k ε Σ_α |c_α q^α|` (`k` terms), so `ε κ`
/// bounds the relative rounding of the emitted sums, up to that factor, where the
/// cancellation of large terms is worst: the roll-up's, whose terms grow like `θ^j / j!`
/// before they cancel (docs/HARD_CASES.md). Evaluated in `f64`; a part that vanishes at
/// every sample is skipped. Monomials that mix coordinates vanish at these samples: the
/// measure sees each coordinate's own cancellation, as in the roll-up.
pub fn rounding_amplification<S: Scalar>(
    projection: &Projection<S>,
    coordinates: &[CoordinateSpec],
    theta: f64,
) -> f64 {
    let n = projection.variables.n;
    let amplitudes: Vec<f64> = coordinates
        .iter()
        .map(|c| theta / mean_magnitude(&c.trial))
        .collect();
    let mut samples = vec![vec![0.0; n]];
    for (i, amplitude) in amplitudes.iter().enumerate() {
        for k in -FRACTIONS..=FRACTIONS {
            if k != 0 {
                let mut q = vec![0.0; n];
                q[i] = amplitude * f64::from(k) / f64::from(FRACTIONS);
                samples.push(q);
            }
        }
    }
    // Row by row on the cores (`run_jobs`); the largest ratio is the same in any order.
    let rows: Vec<&Row<S>> = projection
        .groups
        .iter()
        .flat_map(|(_, rows)| rows)
        .collect();
    let worst_of = |row: &&Row<S>| -> f64 {
        let mut worst: f64 = 0.0;
        let mut sizes = vec![(0.0, 0.0); samples.len()];
        // The coefficient polynomials: terms grouped by their monomial in y, each
        // term as its coefficient and, when its monomial in q has one coordinate, that
        // coordinate and exponent (`None`: constant in q). Terms in two or more
        // coordinates vanish at every sample (q = 0 or one coordinate moved).
        let mut parts: rustc_hash::FxHashMap<&[u8], Vec<SampledTerm>> =
            rustc_hash::FxHashMap::default();
        for (m, c) in &row.value {
            let (q, y) = m.0.split_at(n);
            let mut powers = q.iter().enumerate().filter(|(_, e)| **e > 0);
            let power = match (powers.next(), powers.next()) {
                (None, _) => None,
                (Some((i, &e)), None) => Some((i, i32::from(e))),
                (Some(_), Some(_)) => continue,
            };
            parts.entry(y).or_default().push((c.to_f64(), power));
        }
        for terms in parts.values() {
            sizes.fill((0.0, 0.0));
            for &(c, power) in terms {
                // Each sample but q = 0 moves one coordinate: a term in one
                // coordinate is nonzero on that coordinate's samples alone.
                let range = match power {
                    None => 0..samples.len(),
                    Some((i, _)) => {
                        let per = 2 * FRACTIONS as usize;
                        1 + i * per..1 + (i + 1) * per
                    }
                };
                for (q, (value, absolute)) in samples[range.clone()].iter().zip(&mut sizes[range]) {
                    let term = match power {
                        None => c,
                        Some((i, e)) => c * q[i].powi(e),
                    };
                    *value += term;
                    *absolute += term.abs();
                }
            }
            let size = sizes.iter().fold(0.0_f64, |m, s| m.max(s.0.abs()));
            let magnitude = sizes.iter().fold(0.0_f64, |m, s| m.max(s.1));
            if size > 0.0 {
                worst = worst.max(magnitude / size);
            }
        }
        worst
    };
    crate::builder::run_jobs(&rows, worst_of)
        .into_iter()
        .fold(0.0, f64::max)
}

/// A term of a coefficient polynomial in [`rounding_amplification`]: its coefficient and
/// the coordinate and exponent of its monomial in `q` (`None`: constant in `q`).
type SampledTerm = (f64, Option<(usize, i32)>);

/// Sample amplitudes per sign and coordinate in [`rounding_amplification`].
const FRACTIONS: i32 = 8;

/// `∫₀¹ |ψ(ξ)| dξ`, by the midpoint rule on 256 panels (an amplitude, not an exact value:
/// `ψ` rounded to `f64` and evaluated by Horner's rule).
fn mean_magnitude(trial: &XiPoly) -> f64 {
    const PANELS: i32 = 256;
    let coefficients: Vec<f64> = trial.coeffs().iter().map(crate::rational::to_f64).collect();
    let sum: f64 = (0..PANELS)
        .map(|k| {
            let xi = f64::from(2 * k + 1) / f64::from(2 * PANELS);
            coefficients
                .iter()
                .rev()
                .fold(0.0, |acc, c| acc * xi + c)
                .abs()
        })
        .sum();
    sum / f64::from(PANELS)
}

/// Expression building on `QPoly` in the variables `z`, in the ring `C`.
struct Algebra<C: Coefficient> {
    variables: ProjectedVariables,
    total: usize,
    context: C::Context,
}

type Vec3<C> = QVec3<C>;

impl<C: Coefficient> Algebra<C> {
    fn zero(&self) -> QPoly<C> {
        QPoly::zero(self.total)
    }
    fn one(&self) -> C {
        C::constant(self.context, C::Scalar::ratio(1, 1))
    }
    fn variable(&self, index: usize) -> QPoly<C> {
        QPoly::linear(self.total, index, self.one())
    }
    fn constant(&self, c: C) -> QPoly<C> {
        QPoly::constant(self.total, c)
    }
    /// A polynomial in `q` (`n` variables) as one in `z`.
    fn embed(&self, p: &QPoly<C>) -> QPoly<C> {
        let mut out = self.zero();
        for (m, c) in p.terms() {
            let mut e = m.0.clone();
            e.resize(self.total, 0);
            out.add_term(Monomial(e), c.clone());
        }
        out
    }
    fn vector(&self, f: impl Fn(usize) -> Option<usize>) -> Vec3<C> {
        std::array::from_fn(|j| f(j).map_or_else(|| self.zero(), |i| self.variable(i)))
    }
    /// `𝒟 p = Σ_k (q̇_k ∂p/∂q_k + q̈_k ∂p/∂q̇_k) + Σ_j α_j ∂p/∂ω_j`, term by term.
    fn rate(&self, p: &QPoly<C>) -> QPoly<C> {
        let v = &self.variables;
        // (from, to): each lowers one exponent and raises another.
        let mut pairs: Vec<(usize, usize)> = (0..v.n)
            .flat_map(|k| [(v.q(k), v.v(k)), (v.v(k), v.a(k))])
            .collect();
        for j in 0..3 {
            if let (Some(w), Some(a)) = (v.omega(j), v.alpha(j)) {
                pairs.push((w, a));
            }
        }
        let mut out = self.zero();
        for (m, c) in p.terms() {
            for &(from, to) in &pairs {
                let e = m.0[from];
                if e == 0 {
                    continue;
                }
                let mut shifted = m.clone();
                shifted.0[from] -= 1;
                shifted.0[to] += 1;
                out.add_term(shifted, c.times_integer(u32::from(e)));
            }
        }
        out
    }
    fn rate3(&self, a: &Vec3<C>) -> Vec3<C> {
        std::array::from_fn(|j| self.rate(&a[j]))
    }
}

fn add3<C: Coefficient>(a: &Vec3<C>, b: &Vec3<C>) -> Vec3<C> {
    std::array::from_fn(|j| a[j].add(&b[j]))
}

fn scale3<C: Coefficient>(a: &Vec3<C>, c: &C::Scalar) -> Vec3<C> {
    std::array::from_fn(|j| a[j].map(|x| x.scaled(c)))
}

fn cross<C: Coefficient>(a: &Vec3<C>, b: &Vec3<C>) -> Vec3<C> {
    let mut out = std::array::from_fn(|_| QPoly::zero(a[0].n()));
    add_cross(&mut out, a, b);
    out
}

/// `out += a × b`, in place: `out_i += a_j b_k − a_k b_j` for `(i, j, k)` cyclic.
fn add_cross<C: Coefficient>(out: &mut Vec3<C>, a: &Vec3<C>, b: &Vec3<C>) {
    for (i, j, k) in [(0, 1, 2), (1, 2, 0), (2, 0, 1)] {
        out[i].add_product(&a[j], &b[k]);
        out[i].sub_product(&a[k], &b[j]);
    }
}

fn dot<C: Coefficient>(a: &Vec3<C>, b: &Vec3<C>) -> QPoly<C> {
    let mut sum = QPoly::zero(a[0].n());
    for j in 0..3 {
        sum.add_product(&a[j], &b[j]);
    }
    sum
}

fn transpose<C: Coefficient>(r: &QMat3<C>) -> QMat3<C> {
    std::array::from_fn(|i| std::array::from_fn(|j| r[j][i].clone()))
}

fn mat_vec<C: Coefficient>(r: &QMat3<C>, x: &Vec3<C>) -> Vec3<C> {
    std::array::from_fn(|i| dot(&r[i], x))
}

fn mat_mul<C: Coefficient>(a: &QMat3<C>, b: &QMat3<C>) -> QMat3<C> {
    crate::qpoly::mat_mul(a, b)
}

/// `vect(skew(A)) = ½ (A₃₂ − A₂₃, A₁₃ − A₃₁, A₂₁ − A₁₂)`.
fn axial<C: Coefficient>(a: &QMat3<C>) -> Vec3<C> {
    let half = C::Scalar::ratio(1, 2);
    [
        a[2][1].sub(&a[1][2]).map(|c| c.scaled(&half)),
        a[0][2].sub(&a[2][0]).map(|c| c.scaled(&half)),
        a[1][0].sub(&a[0][1]).map(|c| c.scaled(&half)),
    ]
}

fn derivative_mat<C: Coefficient>(r: &QMat3<C>, i: usize) -> QMat3<C> {
    std::array::from_fn(|a| std::array::from_fn(|b| r[a][b].derivative(i)))
}

fn derivative3<C: Coefficient>(x: &Vec3<C>, i: usize) -> Vec3<C> {
    std::array::from_fn(|j| x[j].derivative(i))
}

/// Where a row's `ξ`-dependence goes: integrated over the beam, or taken at the tip.
#[derive(Clone, Copy, PartialEq, Eq)]
pub enum Station {
    /// `∫₀¹ … dξ`.
    Beam,
    /// At `ξ = 1`.
    Tip,
}

/// The terms of `p` integrated over the beam (`∫₀¹ … dξ`) or taken at the tip, zeros
/// dropped.
pub(crate) fn reduce<C: Coefficient>(
    p: &QPoly<C>,
    station: Station,
    context: C::Context,
) -> Poly<C::Scalar> {
    p.terms()
        .filter_map(|(m, c)| {
            let value = match station {
                Station::Beam => c.over_beam(context),
                Station::Tip => c.at_tip(context),
            };
            (!value.is_zero()).then(|| (m.clone(), value))
        })
        .collect()
}

/// A ring's form of the reduced dot product `Σ_c ∫ a_c b_c` (or at the tip) of two vectors
/// of polynomials: the exact one on integer forms ([`XiPoly`]), the sampled one by the
/// Gauss rule ([`Nodal`]).
pub trait Dots: Coefficient {
    /// The series to `order` in this ring.
    fn series(
        context: Self::Context,
        coordinates: &[CoordinateSpec],
        order: usize,
    ) -> crate::series::Series<Self> {
        expand_in::<Self>(context, coordinates, order)
    }
    /// A vector prepared for its products (once, however many it enters).
    type Forms: Sync;
    /// The prepared form of `x`.
    fn forms(x: &QVec3<Self>) -> Self::Forms;
    /// `Σ_c ∫ a_c b_c` (beam) or `Σ_c a_c(1) b_c(1)` (tip), zeros dropped, sorted by monomial.
    fn reduced_dot(
        a: &Self::Forms,
        b: &Self::Forms,
        station: Station,
        context: Self::Context,
    ) -> Poly<Self::Scalar>;
}

impl Dots for XiPoly {
    type Forms = IntegerForms;
    fn forms(x: &QVec3) -> IntegerForms {
        IntegerForms::new(x)
    }
    fn reduced_dot(a: &IntegerForms, b: &IntegerForms, station: Station, (): ()) -> ExactPoly {
        reduced_dot(a, b, station)
    }
}

impl Dots for Nodal {
    /// Expanded in `f64` for trial functions up to cubic; above, expanded exactly and
    /// sampled, since the antiderivatives of oscillating trial functions lose digits in
    /// `f64`. Measured at 4π against the exact projection (each polynomial's worst
    /// difference over the sum of its terms' magnitudes, order 2, `K3` Legendre modes,
    /// `f64` series / exact series): 4 modes (cubic) 1.1e-14 / 3.1e-15 with rotary inertia,
    /// 5 modes 2.1e-14 / 1.6e-15, 6 modes 3.8e-13 / 2.8e-14, 7 modes 2.4e-12 / 8.9e-14.
    fn series(
        nodes: &'static Nodes,
        coordinates: &[CoordinateSpec],
        order: usize,
    ) -> crate::series::Series<Nodal> {
        if coordinates.iter().all(|c| c.trial.degree() <= 3) {
            return expand_in::<Nodal>(nodes, coordinates, order);
        }
        let exact = crate::series::expand(coordinates, order);
        let sample = |p: &QPoly| -> QPoly<Nodal> {
            let mut out = QPoly::zero(p.n());
            for (m, c) in p.terms() {
                out.add_term(m.clone(), Nodal::from_exact(nodes, c));
            }
            out
        };
        crate::series::Series {
            n: exact.n,
            rotation: exact
                .rotation
                .iter()
                .map(|r| r.each_ref().map(|row| row.each_ref().map(sample)))
                .collect(),
            displacement: exact
                .displacement
                .iter()
                .map(|u| u.each_ref().map(sample))
                .collect(),
            context: nodes,
        }
    }
    type Forms = QVec3<Nodal>;
    fn forms(x: &QVec3<Nodal>) -> QVec3<Nodal> {
        x.clone()
    }
    fn reduced_dot(
        a: &QVec3<Nodal>,
        b: &QVec3<Nodal>,
        station: Station,
        nodes: &'static Nodes,
    ) -> Poly<Approx> {
        let total = a
            .iter()
            .chain(b)
            .flat_map(|x| x.terms())
            .map(|(m, _)| m.0.len())
            .next()
            .unwrap_or(0);
        let packable = total <= 8 * PACKED_WORDS
            && a.iter()
                .chain(b)
                .flat_map(|x| x.terms())
                .all(|(m, _)| m.0.iter().all(|&e| e < 128));
        if packable {
            // Sorted by monomial: degree first, then the exponents in descending
            // lexicographic order, which the big-endian words give as integers.
            let mut sums: Vec<(u64, Packed, Approx)> =
                nodal_dots(a, b, station, nodes, pack, |x, y| {
                    std::array::from_fn(|w| x[w] + y[w])
                })
                .into_iter()
                .filter(|(_, s)| !s.is_zero())
                .map(|(key, s)| (key.iter().map(|w| byte_sum(*w)).sum(), key, s))
                .collect();
            sums.sort_unstable_by(|x, y| x.0.cmp(&y.0).then_with(|| y.1.cmp(&x.1)));
            return sums
                .into_iter()
                .map(|(_, key, s)| (unpack(&key, total), s))
                .collect();
        }
        let sums = nodal_dots(a, b, station, nodes, Monomial::clone, Monomial::times);
        // Sorted by monomial (degree first), each degree computed once.
        let mut sums: Vec<(usize, Monomial, Approx)> = sums
            .into_iter()
            .filter(|(_, s)| !s.is_zero())
            .map(|(m, s)| (m.degree(), m, s))
            .collect();
        sums.sort_unstable_by(|a, b| a.0.cmp(&b.0).then_with(|| b.1.0.cmp(&a.1.0)));
        sums.into_iter().map(|(_, m, s)| (m, s)).collect()
    }
}

/// Words of a packed monomial: 8 exponents to a `u64`, at most 32 variables.
const PACKED_WORDS: usize = 4;

/// A monomial's exponents packed 8 to a word, the first in the highest byte (each below
/// 128, so the sum of two packed monomials is their product's, word by word, without
/// carries, and the words compare as the exponents do, lexicographically).
type Packed = [u64; PACKED_WORDS];

fn pack(m: &Monomial) -> Packed {
    let mut packed = [0; PACKED_WORDS];
    for (i, &e) in m.0.iter().enumerate() {
        packed[i / 8] |= u64::from(e) << (56 - 8 * (i % 8));
    }
    packed
}

fn unpack(packed: &Packed, total: usize) -> Monomial {
    Monomial(
        (0..total)
            .map(|i| ((packed[i / 8] >> (56 - 8 * (i % 8))) & 0xff) as u8)
            .collect(),
    )
}

/// The sum of the bytes of `w` (below 256: a packed monomial's degree in one word).
fn byte_sum(w: u64) -> u64 {
    w.wrapping_mul(0x0101_0101_0101_0101) >> 56
}

/// The sums of the dot products ([`Nodal::dots_into`] on the beam, [`Nodal::tip_dot`] at
/// the tip) over every pair of terms of `a_c` and `b_c`, by the key of
/// the pair's monomial (`key` of each term, `product` of two keys).
fn nodal_dots<K: std::hash::Hash + Eq>(
    a: &QVec3<Nodal>,
    b: &QVec3<Nodal>,
    station: Station,
    nodes: &'static Nodes,
    key: impl Fn(&Monomial) -> K,
    product: impl Fn(&K, &K) -> K,
) -> Vec<(K, Approx)> {
    let mut sums: rustc_hash::FxHashMap<K, Approx> = rustc_hash::FxHashMap::default();
    let mut values = Vec::new();
    for c in 0..3 {
        let terms_b: Vec<(K, &Nodal)> = b[c].terms().map(|(m, x)| (key(m), x)).collect();
        let beam = (station == Station::Beam)
            .then(|| crate::ring::NodeMajor::new(terms_b.iter().map(|(_, x)| *x), nodes));
        for (ma, ca) in a[c].terms() {
            let ka = key(ma);
            match &beam {
                Some(beam) => Nodal::dots_into(ca, beam, nodes, &mut values),
                None => {
                    values.clear();
                    values.extend(terms_b.iter().map(|(_, cb)| Nodal::tip_dot(ca, cb)));
                }
            }
            for ((kb, _), value) in terms_b.iter().zip(&values) {
                let sum = sums.entry(product(&ka, kb)).or_insert_with(Approx::zero);
                let total = sum.value + value.value;
                *sum = Approx {
                    value: total,
                    error: sum.error + value.error + 0.5 * f64::EPSILON * total.abs(),
                };
            }
        }
    }
    sums.into_iter().collect()
}

/// A term's coefficient as numerators over its polynomial's common denominator, with
/// the numerators in `i128` when they fit.
struct Form {
    monomial: Monomial,
    numerators: Vec<num_bigint::BigInt>,
    small: Option<Vec<i128>>,
}

/// The components of a vector of polynomials in integer form, for [`reduced_dot`]: each
/// component's terms over one denominator (the lcm of their `XiPoly::integer_form`s).
/// Formed once per vector, however many products it enters.
pub struct IntegerForms([(Vec<Form>, num_bigint::BigInt); 3]);

impl IntegerForms {
    fn new(x: &QVec3) -> IntegerForms {
        use num_bigint::BigInt;
        use num_traits::ToPrimitive;
        let forms = |x: &QPoly| -> (Vec<Form>, BigInt) {
            let integer: Vec<(Monomial, Vec<BigInt>, BigInt)> = x
                .terms()
                .map(|(m, c)| {
                    let (numerators, denominator) = c.integer_form();
                    (m.clone(), numerators, denominator)
                })
                .collect();
            let common = integer.iter().fold(BigInt::from(1), |d, (_, _, own)| {
                num_integer::Integer::lcm(&d, own)
            });
            let forms = integer
                .into_iter()
                .map(|(monomial, numerators, own)| {
                    let numerators: Vec<BigInt> = if own == common {
                        numerators
                    } else {
                        let factor = &common / &own;
                        numerators.iter().map(|x| x * &factor).collect()
                    };
                    let small = numerators.iter().map(ToPrimitive::to_i128).collect();
                    Form {
                        monomial,
                        numerators,
                        small,
                    }
                })
                .collect();
            (forms, common)
        };
        IntegerForms(std::array::from_fn(|c| forms(&x[c])))
    }
}

/// `Σ_c ∫ a_c b_c` (beam) or `Σ_c a_c(1) b_c(1)` (tip) as an exact polynomial in `z`:
/// the reduction of `dot(a, b)` without forming the product's `ξ`-polynomials. Each
/// component's terms are put over one common denominator (`D_a` for the terms of `a_c`,
/// `D_b` for those of `b_c`), so that every pair of terms adds the integer
/// `Σ_jk A_j B_k L/(j+k+1)` to its monomial's numerator over the component's
/// `D_a D_b L`; the components' numerators are then brought over one denominator, and
/// each monomial's sum becomes one rational, reduced once (none per pair). The
/// pair's sum is `Σ_k B_k (H A)_k` with the Hankel weights `H_jk = L/(j+k+1)` (at the tip,
/// `H_jk = 1`), `H A` formed once for each term of `a`; in `i128` where every number and
/// partial sum fits (checked), else in `BigInt`: exact either way.
fn reduced_dot(a: &IntegerForms, b: &IntegerForms, station: Station) -> ExactPoly {
    use num_bigint::BigInt;
    use num_traits::ToPrimitive;
    /// A numerator summed in `i128` while it fits, the overflow carried in `BigInt`.
    #[derive(Default)]
    struct Numerator {
        small: i128,
        big: Option<BigInt>,
    }
    impl Numerator {
        fn add_small(&mut self, x: i128) {
            match self.small.checked_add(x) {
                Some(sum) => self.small = sum,
                None => {
                    *self.big.get_or_insert_with(|| BigInt::from(0)) += BigInt::from(self.small);
                    self.small = x;
                }
            }
        }
        fn add_big(&mut self, x: BigInt) {
            *self.big.get_or_insert_with(|| BigInt::from(0)) += x;
        }
        fn total(self) -> BigInt {
            self.big.unwrap_or_default() + BigInt::from(self.small)
        }
    }
    // Per component: its numerators by monomial, over its denominator.
    let mut components: Vec<(rustc_hash::FxHashMap<Monomial, Numerator>, BigInt)> = Vec::new();
    for c in 0..3 {
        let ((fa, denominator_a), (fb, denominator_b)) = (&a.0[c], &b.0[c]);
        if fa.is_empty() || fb.is_empty() {
            continue;
        }
        let length_b = fb.iter().map(|f| f.numerators.len()).max().unwrap_or(0);
        let degree = fa.iter().map(|f| f.numerators.len()).max().unwrap_or(0) + length_b;
        // L = lcm(1, …, degree) and the weights L/(s+1) (1 at the tip).
        let l = (1..=degree.max(1) as i64).fold(BigInt::from(1), |acc, k| {
            num_integer::Integer::lcm(&acc, &BigInt::from(k))
        });
        let weights: Vec<BigInt> = (0..degree.max(1))
            .map(|s| match station {
                Station::Beam => &l / BigInt::from(s as i64 + 1),
                Station::Tip => BigInt::from(1),
            })
            .collect();
        let small_weights: Option<Vec<i128>> = weights.iter().map(ToPrimitive::to_i128).collect();
        let mut numerators: rustc_hash::FxHashMap<Monomial, Numerator> =
            rustc_hash::FxHashMap::default();
        for form_a in fa {
            // (H A)_k for k < length_b, exactly, and in i128 when it fits.
            let weighted: Vec<BigInt> = (0..length_b)
                .map(|k| {
                    let mut sum = BigInt::from(0);
                    for (j, x) in form_a.numerators.iter().enumerate() {
                        if !x.is_zero() {
                            sum += x * &weights[j + k];
                        }
                    }
                    sum
                })
                .collect();
            let small_weighted: Option<Vec<i128>> = match (&form_a.small, &small_weights) {
                (Some(_), Some(_)) => weighted.iter().map(ToPrimitive::to_i128).collect(),
                _ => None,
            };
            for form_b in fb {
                let fast = match (&small_weighted, &form_b.small) {
                    (Some(h), Some(y)) => y
                        .iter()
                        .zip(h)
                        .try_fold(0i128, |total, (y, h)| total.checked_add(y.checked_mul(*h)?)),
                    _ => None,
                };
                let numerator = numerators
                    .entry(form_a.monomial.times(&form_b.monomial))
                    .or_default();
                match fast {
                    Some(0) => {}
                    Some(total) => numerator.add_small(total),
                    None => numerator.add_big(
                        form_b
                            .numerators
                            .iter()
                            .zip(&weighted)
                            .filter(|(y, _)| !y.is_zero())
                            .map(|(y, h)| y * h)
                            .sum(),
                    ),
                }
            }
        }
        let denominator = match station {
            Station::Beam => denominator_a * denominator_b * &l,
            Station::Tip => denominator_a * denominator_b,
        };
        components.push((numerators, denominator));
    }
    // One denominator for all components, so that each monomial is reduced once.
    let common = components.iter().fold(BigInt::from(1), |d, (_, own)| {
        num_integer::Integer::lcm(&d, own)
    });
    let mut totals: rustc_hash::FxHashMap<Monomial, BigInt> = rustc_hash::FxHashMap::default();
    for (numerators, own) in components {
        let scale = &common / &own;
        for (monomial, numerator) in numerators {
            *totals.entry(monomial).or_default() += numerator.total() * &scale;
        }
    }
    let mut sums: ExactPoly = totals
        .into_iter()
        .filter(|(_, total)| !total.is_zero())
        .map(|(monomial, total)| (monomial, Rational::new(total, common.clone())))
        .collect();
    sums.sort_by(|a, b| a.0.cmp(&b.0));
    sums
}

/// `∂p/∂z_i` of a polynomial.
pub fn differentiate<S: Scalar>(p: &Poly<S>, i: usize) -> Poly<S> {
    p.iter()
        .filter(|(m, _)| m.0[i] > 0)
        .map(|(m, c)| {
            let mut lowered = m.clone();
            lowered.0[i] -= 1;
            let e = m.0[i];
            (lowered, c.times_integer(u32::from(e)))
        })
        .collect()
}

/// A row with, for `Some((d, kept))`, its derivatives by the `d` differentiated
/// variables, of which those from `kept` on are left empty (not used).
fn row<S: Scalar>(value: Poly<S>, differentiated: Option<(usize, usize)>) -> Row<S> {
    let derivatives = differentiated.map(|(d, kept)| {
        (0..d)
            .map(|i| match i < kept {
                true => differentiate(&value, i),
                false => Vec::new(),
            })
            .collect()
    });
    Row {
        value,
        derivatives,
        root_sum: false,
    }
}

/// A chain link's root-sum row (value only).
fn root_sum_row<S: Scalar>(value: Poly<S>) -> Row<S> {
    Row {
        root_sum: true,
        ..row(value, None)
    }
}

/// The projected equations of the model with `coordinates` at `order`, for `base` and
/// `inertia` (tip loads always).
pub fn project(
    coordinates: &[CoordinateSpec],
    order: usize,
    base: BaseClass,
    inertia: Inertia,
) -> Projection {
    project_in::<XiPoly>((), coordinates, order, base, inertia, Uses::ALL)
}

/// [`project`] with the expansion and the integrals in the ring `C`, holding the rows of
/// `uses`.
pub fn project_in<C: Dots>(
    context: C::Context,
    coordinates: &[CoordinateSpec],
    order: usize,
    base: BaseClass,
    inertia: Inertia,
    uses: Uses,
) -> Projection<C::Scalar> {
    let n = coordinates.len();
    let variables = ProjectedVariables { n, base };
    let algebra = Algebra::<C> {
        variables,
        total: variables.total(),
        context,
    };
    let g = &algebra;
    let d = variables.differentiated();
    let (force_d, hub_d) = match uses.base_tangent {
        true => (Some((d, d)), Some((d, d))),
        false => (Some((d, 3 * n)), Some((d, 0))),
    };
    let series = C::series(context, coordinates, order);
    // The rotation R(ξ) for the rotary and payload rows and the tip loads.
    let needs_rotation = inertia.rotary || inertia.payload || uses.dead_load || uses.follower_load;
    let displacement: Vec3<C> = series.total_displacement().map(|p| algebra.embed(&p));

    let omega = g.vector(|j| variables.omega(j));
    let alpha = g.vector(|j| variables.alpha(j));
    let b = g.vector(|j| Some(variables.b(j)));
    let e3 = [g.zero(), g.zero(), g.constant(g.one())];
    let rho = g.variable(variables.rho());
    // p̂ = (ρ + ξ) e1 + u.
    let p_hat: Vec3<C> = [
        displacement[0].add(&rho).add(&g.constant(C::xi(context))),
        displacement[1].clone(),
        displacement[2].clone(),
    ];
    let u_dot = g.rate3(&displacement);
    let u_ddot = g.rate3(&u_dot);
    let columns: Vec<Vec3<C>> = (0..n)
        .map(|i| derivative3(&displacement, variables.q(i)))
        .collect();
    // v̂ = ω × p̂ + u̇ and Â = b + α × p̂ + ω × (ω × p̂) + 2 ω × u̇ + ü, summed in place.
    let omega_p = cross(&omega, &p_hat);
    let mut accel = b;
    for (sum, ddot) in accel.iter_mut().zip(&u_ddot) {
        sum.add_assign(ddot);
    }
    add_cross(&mut accel, &alpha, &p_hat);
    add_cross(&mut accel, &omega, &omega_p);
    add_cross(&mut accel, &omega, &scale3(&u_dot, &C::Scalar::ratio(2, 1)));
    let mut velocity = omega_p;
    for (sum, rate) in velocity.iter_mut().zip(&u_dot) {
        sum.add_assign(rate);
    }
    let rotation: Option<QMat3<C>> = needs_rotation.then(|| {
        series
            .total_rotation()
            .map(|row| row.map(|p| algebra.embed(&p)))
    });
    let column_forms: Vec<C::Forms> = columns.iter().map(C::forms).collect();
    let (accel_forms, arm_forms, velocity_forms) = (
        C::forms(&accel),
        C::forms(&cross(&e3, &p_hat)),
        C::forms(&velocity),
    );
    let dots =
        |a: &C::Forms, b: &C::Forms, station: Station| C::reduced_dot(a, b, station, context);
    let half = C::Scalar::ratio(1, 2);
    let translation = |station: Station| -> Vec<Row<C::Scalar>> {
        // The force rows, the hub row and the kinetic energy, one reduced dot product
        // each, on the cores (`run_jobs`; the same rows in the same order).
        // The largest products first (pairs of terms), so that the last job is short.
        let pairs =
            |a: &Vec3<C>, b: &Vec3<C>| -> usize { (0..3).map(|c| a[c].len() * b[c].len()).sum() };
        let mut jobs: Vec<usize> = (0..n + 2).collect();
        jobs.sort_by_key(|&k| {
            std::cmp::Reverse(match k {
                k if k < n => pairs(&columns[k], &accel),
                k if k == n => pairs(&p_hat, &accel),
                _ => pairs(&velocity, &velocity),
            })
        });
        let done = crate::builder::run_jobs(&jobs, |&k| {
            if k < n {
                row(dots(&column_forms[k], &accel_forms, station), force_d)
            } else if k == n {
                row(dots(&arm_forms, &accel_forms, station), hub_d)
            } else {
                let kinetic = dots(&velocity_forms, &velocity_forms, station)
                    .into_iter()
                    .map(|(m, c)| (m, c.times(&half)))
                    .collect();
                row(kinetic, None)
            }
        });
        let mut rows: Vec<Option<Row<C::Scalar>>> = (0..n + 2).map(|_| None).collect();
        for (&k, row) in jobs.iter().zip(done) {
            rows[k] = Some(row);
        }
        let mut rows: Vec<Row<C::Scalar>> = rows
            .into_iter()
            .map(|r| r.expect("every row's job ran"))
            .collect();
        for p in &p_hat {
            rows.push(row(reduce(p, station, context), None));
        }
        // The root sums of a chain's link: inertia force, momentum, angular momentum
        // about e3 ((p̂ × v̂)₃ = (e3 × p̂)·v̂).
        for c in accel.iter().chain(&velocity) {
            rows.push(root_sum_row(match uses.root_sums {
                true => reduce(c, station, context),
                false => Vec::new(),
            }));
        }
        rows.push(root_sum_row(match uses.root_sums {
            true => dots(&arm_forms, &velocity_forms, station),
            false => Vec::new(),
        }));
        rows
    };
    let mut groups = vec![(GroupKind::BeamTranslation, translation(Station::Beam))];
    if inertia.payload {
        groups.push((GroupKind::PayloadTranslation, translation(Station::Tip)));
    }

    // W_i = vect(skew(Rᵀ R_{,i})) of a rotation (as functions of ξ, or at the tip).
    let w_columns_of = |rotation: &QMat3<C>| -> Vec<Vec3<C>> {
        let rt = transpose(rotation);
        (0..n)
            .map(|i| axial(&mat_mul(&rt, &derivative_mat(rotation, variables.q(i)))))
            .collect()
    };
    if inertia.rotary || inertia.payload {
        let rotation = rotation
            .as_ref()
            .expect("the rotation is formed for rotary inertia");
        let rt = transpose(rotation);
        let w_columns = w_columns_of(rotation);
        let r_dot: QMat3<C> = rotation.clone().map(|row| row.map(|p| g.rate(&p)));
        // ω_s = Rᵀ ω + vect(skew(Rᵀ Ṙ)).
        let omega_s = add3(&mat_vec(&rt, &omega), &axial(&mat_mul(&rt, &r_dot)));
        let omega_s_dot = g.rate3(&omega_s);
        let axis = mat_vec(&rt, &e3);
        let axis_dot = g.rate3(&axis);
        let coordinates: Vec<usize> = (0..n).collect();
        let rotary = |station: Station, c: usize| -> Vec<Row<C::Scalar>> {
            let mut rows: Vec<Row<C::Scalar>> = crate::builder::run_jobs(&coordinates, |&i| {
                let w = &w_columns[i][c];
                let force = g
                    .rate(w)
                    .mul(&omega_s[c])
                    .add(&w.mul(&omega_s_dot[c]))
                    .sub(&omega_s[c].derivative(variables.q(i)).mul(&omega_s[c]));
                row(reduce(&force, station, context), force_d)
            });
            let hub = axis_dot[c]
                .mul(&omega_s[c])
                .add(&axis[c].mul(&omega_s_dot[c]));
            rows.push(row(reduce(&hub, station, context), hub_d));
            let kinetic = omega_s[c].mul(&omega_s[c]).map(|x| x.scaled(&half));
            rows.push(row(reduce(&kinetic, station, context), None));
            // The section's angular momentum about e3, (Rᵀe3)_c ω_{s,c} (per J_c).
            rows.push(root_sum_row(match uses.root_sums {
                true => reduce(&axis[c].mul(&omega_s[c]), station, context),
                false => Vec::new(),
            }));
            rows
        };
        for c in 0..3 {
            if inertia.rotary {
                groups.push((GroupKind::BeamRotary(c), rotary(Station::Beam, c)));
            }
        }
        for c in 0..3 {
            if inertia.payload {
                groups.push((GroupKind::PayloadRotary(c), rotary(Station::Tip, c)));
            }
        }
    }

    // Tip loads: the tip values of u_{,i}, W_i and R.
    let tip = |p: &QPoly<C>| -> QPoly<C> { p.map(|c| C::constant(context, c.at_tip(context))) };
    let tip3 = |x: &Vec3<C>| -> Vec3<C> { std::array::from_fn(|j| tip(&x[j])) };
    // Evaluating at the tip commutes with products and q-derivatives: W_i(1) from R(1).
    let tip_rotation = rotation
        .as_ref()
        .filter(|_| uses.dead_load || uses.follower_load)
        .map(|rotation| {
            let r_tip: QMat3<C> = rotation.clone().map(|row| row.map(|p| tip(&p)));
            let w_tip = w_columns_of(&r_tip);
            (r_tip, w_tip)
        });
    let force = g.vector(|j| Some(variables.force(j)));
    let moment = g.vector(|j| Some(variables.moment(j)));
    let load = |follower: bool| -> Vec<Row<C::Scalar>> {
        let (r_tip, w_tip) = tip_rotation
            .as_ref()
            .expect("the tip rotation is formed for loads");
        let (f, m) = if follower {
            (mat_vec(r_tip, &force), moment.clone())
        } else {
            (force.clone(), mat_vec(&transpose(r_tip), &moment))
        };
        (0..n)
            .map(|i| {
                let q = dot(&tip3(&columns[i]), &f).add(&dot(&w_tip[i], &m));
                row(reduce(&q, Station::Tip, context), force_d)
            })
            .collect()
    };
    if uses.dead_load {
        groups.push((GroupKind::DeadLoad, load(false)));
    }
    if uses.follower_load {
        groups.push((GroupKind::FollowerLoad, load(true)));
    }
    debug_assert!(
        groups.iter().all(|(kind, rows)| rows.len() == kind.rows(n)),
        "every group has the rows ritz::GroupKind::rows promises"
    );
    Projection { variables, groups }
}

impl<S> Projection<S> {
    /// Rows in all.
    pub fn rows(&self) -> usize {
        self.groups.iter().map(|(_, rows)| rows.len()).sum()
    }
}

/// The names of the variables in displays: the coordinates' names for `q`, then `v_…`,
/// `a_…`, `ω1…`, `α1…`, `b1…`, `ρ`, `f1…`, `m1…`.
pub fn variable_names(coordinates: &[CoordinateSpec], base: BaseClass) -> Vec<String> {
    let variables = ProjectedVariables {
        n: coordinates.len(),
        base,
    };
    let mut names = vec![String::new(); variables.total()];
    for (i, c) in coordinates.iter().enumerate() {
        names[variables.q(i)] = c.name();
        names[variables.v(i)] = format!("v_{}", c.name());
        names[variables.a(i)] = format!("a_{}", c.name());
    }
    for j in 0..3 {
        if let Some(i) = variables.omega(j) {
            names[i] = format!("ω{}", j + 1);
        }
        if let Some(i) = variables.alpha(j) {
            names[i] = format!("α{}", j + 1);
        }
        names[variables.b(j)] = format!("b{}", j + 1);
        names[variables.force(j)] = format!("f{}", j + 1);
        names[variables.moment(j)] = format!("m{}", j + 1);
    }
    names[variables.rho()] = "ρ".to_string();
    names
}

/// `c₁ m₁ + c₂ m₂ + …` with exact coefficients, terms in monomial order.
fn display_poly(terms: &[(Monomial, Rational)], names: &[String]) -> String {
    let mut sorted: Vec<&(Monomial, Rational)> = terms.iter().collect();
    sorted.sort_by(|a, b| a.0.cmp(&b.0));
    let parts: Vec<String> = sorted
        .iter()
        .map(|(m, c)| {
            let c = crate::rational::to_exact_string(c);
            if m.degree() == 0 {
                c
            } else {
                format!("{c} {}", m.display(names))
            }
        })
        .collect();
    if parts.is_empty() {
        "0".to_string()
    } else {
        parts.join(" + ").replace("+ -", "- ")
    }
}

impl Projection {
    /// The beam's mass matrix `M_ik(q)` (the coefficient of `a_k` in force row `i`,
    /// upper triangle) and its centrifugal rows (the coefficients of `ω3²` and `ρ ω3²`),
    /// exact: the review surface of the projected equations.
    pub fn display_mass_and_centrifugal(&self, coordinates: &[CoordinateSpec]) -> String {
        let v = self.variables;
        let names = variable_names(coordinates, v.base);
        let (_, rows) = &self.groups[0];
        let coefficient = |row: &Row, y: &Monomial| -> Vec<(Monomial, Rational)> {
            row.value
                .iter()
                .filter(|(m, _)| m.0[v.n..] == y.0[v.n..])
                .map(|(m, c)| {
                    let mut q = m.clone();
                    q.0[v.n..].iter_mut().for_each(|e| *e = 0);
                    (q, c.clone())
                })
                .collect()
        };
        let mut out = String::from("M(q) / (ρA L³), upper triangle:\n");
        for i in 0..v.n {
            for k in i..v.n {
                let y = Monomial::variable(v.total(), v.a(k));
                let _ = std::fmt::Write::write_fmt(
                    &mut out,
                    format_args!(
                        "M[{}, {}] = {}\n",
                        names[i],
                        names[k],
                        display_poly(&coefficient(&rows[i], &y), &names)
                    ),
                );
            }
        }
        if let Some(w) = v.omega(2) {
            out.push_str("\ncentrifugal rows / (ρA L³): coefficients of ω3² and ρ ω3²:\n");
            let mut w2 = Monomial::one(v.total());
            w2.0[w] = 2;
            let mut rho_w2 = w2.clone();
            rho_w2.0[v.rho()] = 1;
            for i in 0..v.n {
                for (label, y) in [("ω3²", &w2), ("ρ ω3²", &rho_w2)] {
                    let _ = std::fmt::Write::write_fmt(
                        &mut out,
                        format_args!(
                            "row {} [{label}] = {}\n",
                            names[i],
                            display_poly(&coefficient(&rows[i], y), &names)
                        ),
                    );
                }
            }
        }
        out
    }
}
