//! The vocabulary shared by generated models, the generic evaluator and the tools that
//! call them: strain fields, bases, coordinates, poses and the `Kinematics` trait.

use std::borrow::Cow;
use std::fmt;

use nalgebra::{Matrix3, Vector3};

use crate::kinematics::chebyshev;

/// A strain field of the Timoshenko beam, in cross-section components.
///
/// The declaration order is the coordinate order: generalised coordinates are
/// field-major (`K1, K2, K3, phi12, phi13`, then mode).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Field {
    /// Torsion `K1`.
    K1,
    /// Bending about `e2`, `K2`.
    K2,
    /// Bending about `e3`, `K3`.
    K3,
    /// Shear angle `φ12` (tangent tilts towards `e2`).
    Phi12,
    /// Shear angle `φ13` (tangent tilts towards `e3`).
    Phi13,
}

impl Field {
    /// All fields in coordinate order.
    pub const ALL: [Field; 5] = [Field::K1, Field::K2, Field::K3, Field::Phi12, Field::Phi13];

    /// The name used in scene files, JSON and generated code (`"K3"`, `"phi12"`).
    pub fn name(self) -> &'static str {
        match self {
            Field::K1 => "K1",
            Field::K2 => "K2",
            Field::K3 => "K3",
            Field::Phi12 => "phi12",
            Field::Phi13 => "phi13",
        }
    }

    /// Parses a name as printed by [`Field::name`].
    pub fn from_name(name: &str) -> Option<Field> {
        Field::ALL.into_iter().find(|f| f.name() == name)
    }

    /// `true` for the curvatures `K1, K2, K3`, `false` for the shear angles.
    pub fn is_curvature(self) -> bool {
        matches!(self, Field::K1 | Field::K2 | Field::K3)
    }
}

impl fmt::Display for Field {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A family of trial functions `ψ_i(ξ)`, `i = 0, 1, …`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Basis {
    /// Shifted Legendre polynomials `P_i(2ξ − 1)`: orthogonal on `[0, 1]`, no tip condition.
    Legendre,
    /// `(1 − ξ) P_i^(2,0)(2ξ − 1)`: orthogonal on `[0, 1]` and zero at the free end `ξ = 1`.
    ClampedFree,
    /// Monomials `ξ^i`: kept for comparison, badly conditioned at many modes.
    Monomial,
}

impl Basis {
    /// All bases.
    pub const ALL: [Basis; 3] = [Basis::Legendre, Basis::ClampedFree, Basis::Monomial];

    /// The name used in scene files and JSON.
    pub fn name(self) -> &'static str {
        match self {
            Basis::Legendre => "legendre",
            Basis::ClampedFree => "clamped_free",
            Basis::Monomial => "monomial",
        }
    }

    /// Parses a name as printed by [`Basis::name`].
    pub fn from_name(name: &str) -> Option<Basis> {
        Basis::ALL.into_iter().find(|b| b.name() == name)
    }
}

impl fmt::Display for Basis {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// One active field and how it is discretised.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct FieldSpec {
    /// The strain field.
    pub field: Field,
    /// Its trial functions.
    pub basis: Basis,
    /// Number of modes (trial functions) of this field.
    pub modes: usize,
}

/// How a pose is computed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Path {
    /// Generated code: the monomials in `q` with their exact coefficients.
    Expanded,
    /// Generated code: the recursion `R_j = ∫ R_{j−1} K̃` unrolled on `ξ`-polynomials.
    Recursive,
    /// Generated code: a Magnus integrator of order 4 or 6 on SE(3) over `N` equal
    /// segments of `[0, ξ]` (the variant's `segments`), untruncated in the strains.
    Magnus,
    /// The generic evaluator: the same recursion in plain loops (the baseline).
    Generic,
    /// The untruncated reference (`exact`).
    Exact,
}

impl Path {
    /// The name used on the command line and in JSON.
    pub fn name(self) -> &'static str {
        match self {
            Path::Expanded => "expanded",
            Path::Recursive => "recursive",
            Path::Magnus => "magnus",
            Path::Generic => "generic",
            Path::Exact => "exact",
        }
    }

    /// Parses a name as printed by [`Path::name`].
    pub fn from_name(name: &str) -> Option<Path> {
        [
            Path::Expanded,
            Path::Recursive,
            Path::Magnus,
            Path::Generic,
            Path::Exact,
        ]
        .into_iter()
        .find(|p| p.name() == name)
    }
}

impl fmt::Display for Path {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// One generalised coordinate `q_i` and its trial function `ψ_i`.
#[derive(Clone, Debug, PartialEq)]
pub struct Coordinate {
    /// The strain field this coordinate discretises.
    pub field: Field,
    /// The mode index `i` within the field's basis.
    pub mode: usize,
    /// Power-form coefficients: `ψ(ξ) = Σ_k power[k] ξ^k`, each correctly rounded.
    /// For reporting only: evaluating from them loses digits at high degree.
    pub power: Cow<'static, [f64]>,
    /// The exact power-form coefficients, as `"p/q"` (or `"p"`).
    pub power_exact: Cow<'static, [&'static str]>,
    /// Shifted-Chebyshev coefficients: `ψ(ξ) = Σ_k chebyshev[k] T_k(2ξ − 1)`, each
    /// correctly rounded. This is the form floating-point code evaluates.
    pub chebyshev: Cow<'static, [f64]>,
}

impl Coordinate {
    /// `ψ(ξ)`, evaluated stably from the Chebyshev form.
    pub fn trial(&self, xi: f64) -> f64 {
        chebyshev::evaluate(&self.chebyshev, xi)
    }
}

/// Cross-section rotation `R_ek` and neutral-axis displacement `u_k` at one `ξ`, on the
/// unit-length beam (displacement in units of `L`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose {
    /// `R_ek`, section components to body components.
    pub rotation: Matrix3<f64>,
    /// `u_k`, body components, in units of `L`.
    pub displacement: Vector3<f64>,
}

impl Pose {
    /// The undeformed pose: `R_ek = I`, `u_k = 0`.
    pub fn identity() -> Pose {
        Pose {
            rotation: Matrix3::identity(),
            displacement: Vector3::zeros(),
        }
    }

    /// `true` when every entry is finite.
    pub fn is_finite(&self) -> bool {
        self.rotation
            .iter()
            .chain(self.displacement.iter())
            .all(|v| v.is_finite())
    }
}

/// Operation counts (additions, subtractions, multiplications, negations) of a
/// variant: per call of each of its four functions, and in the emitted code as a whole
/// (a stage shared by two functions counted once).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Operations {
    /// Pose at the tip.
    pub tip: usize,
    /// Pose at a general `ξ`.
    pub at: usize,
    /// Pose and Jacobians at the tip.
    pub tip_jacobian: usize,
    /// Pose and Jacobians at a general `ξ`.
    pub jacobian_at: usize,
    /// Operations in the emitted code, each once.
    pub emitted: usize,
}

/// The order-`m` kinematics of one model: `R_ek^(m) = I + R_ek1 + … + R_ekm` and
/// `u_k^(m) = u_k1 + … + u_km` (THEORY.md [3.19]–[3.30]), with their Jacobians.
///
/// # Panics
/// Every method panics if `q.len()` differs from [`Kinematics::n_coordinates`]; the
/// slices of Jacobian columns must have that length too. Callers validate user input
/// first.
pub trait Kinematics {
    /// Truncation order `m` (for [`Path::Magnus`], the order of the method, 4 or 6).
    fn order(&self) -> usize;
    /// How the pose is computed.
    fn path(&self) -> Path;
    /// Number of generalised coordinates.
    fn n_coordinates(&self) -> usize;
    /// The pose at the tip, `ξ = 1`.
    fn tip(&self, q: &[f64]) -> Pose;
    /// The pose at `ξ ∈ [0, 1]`.
    fn at(&self, xi: f64, q: &[f64]) -> Pose;
    /// The pose at the tip, and its Jacobian columns `∂R_ek/∂q_i`, `∂u_k/∂q_i`.
    fn tip_jacobian(
        &self,
        q: &[f64],
        d_rotation: &mut [Matrix3<f64>],
        d_displacement: &mut [Vector3<f64>],
    ) -> Pose;
    /// The pose at `ξ`, and its Jacobian columns.
    fn jacobian_at(
        &self,
        xi: f64,
        q: &[f64],
        d_rotation: &mut [Matrix3<f64>],
        d_displacement: &mut [Vector3<f64>],
    ) -> Pose;
    /// At `ξ`: the pose, its derivative along `v`, `D[v] = Σ_i v_i ∂/∂q_i`, and its second
    /// derivative `D²[v, v]` (for `v = q̇`: `Ṙ`, `u̇` and the convective `J̇ q̇` terms).
    /// `None` for models generated without dynamics (`Model::dynamics`).
    fn directional_at(&self, xi: f64, q: &[f64], v: &[f64]) -> Option<[Pose; 3]> {
        let _ = (xi, q, v);
        None
    }
    /// The first omitted series terms at the tip, `R_ek(m+1)(1)` and `u_k(m+1)(1)`: the
    /// a-posteriori estimate of the truncation error (THEORY.md: the tail after order
    /// `m` is dominated by its first term while `∫|K| < m + 2`). `None` where the pose is
    /// not a truncated series (Magnus) or the order is the highest supported.
    fn next_term(&self, q: &[f64]) -> Option<Pose> {
        let _ = q;
        None
    }
    /// The projected equations of motion (`crate::ProjectedEquations`), for models
    /// generated with dynamics whose polynomials the builder's cost model accepted.
    fn projected(&self) -> Option<&dyn crate::ProjectedEquations> {
        None
    }
    /// The generated fused table (order ≤ 2, models whose projected equations the cost
    /// model rejected): every station's pose as its exact Taylor polynomial about `q = 0`,
    /// the coefficients rounded once. `None` elsewhere: the fused assembly then forms the
    /// table at set-up from the Jacobian and the polarised directional stage.
    fn fused_stations(&self) -> Option<&'static FusedStations> {
        None
    }
    /// At every `ξ` of `xis`, what [`Kinematics::directional_at`] (into `poses`) and
    /// [`Kinematics::jacobian_at`] (into `d_rotation`, `d_displacement`, `n` columns a
    /// station) give, where the implementation shares the work between stations (the
    /// generic evaluator: one recursion for all); `false` (and nothing written) where it
    /// does not, and the caller asks station by station. With `d_rotation` and
    /// `d_displacement` empty, the poses alone (the Jacobian's work skipped).
    fn stations_at(
        &self,
        xis: &[f64],
        q: &[f64],
        v: &[f64],
        poses: &mut [[Pose; 3]],
        d_rotation: &mut [Matrix3<f64>],
        d_displacement: &mut [Vector3<f64>],
    ) -> bool {
        let _ = (xis, q, v, poses, d_rotation, d_displacement);
        false
    }
}

/// The pose of every station of the fused assembly as its Taylor polynomial about
/// `q = 0`, exact at order `m ≤ 2` (where the pose is quadratic in `q`):
///
/// ```text
/// X(q) = X(0) + Σ_i X_{,i}(0) q_i + ½ Σ_ij X_{,ij} q_i q_j,    X = R, u,
/// ```
///
/// generated from the exact series at each station's `ξ` (the exact value of the `f64`
/// node), each coefficient rounded once. Each entry of `X` holds 12 numbers (`R`
/// column-major, then `u`); the tables list only the nonzero numbers, as
/// `(index, value)` with `index = 12 · entry + component` (most of `X_{,ij}` vanishes
/// identically: within a pair of fields only 2–3 of the 12 numbers are nonzero).
#[derive(Debug)]
pub struct FusedStations {
    /// The stations: the Gauss–Legendre nodes of
    /// `simulator::dynamics::gauss_legendre(points)`, then the tip, `1`.
    pub xis: &'static [f64],
    /// `X(0)`: entry `s` for station `s`.
    pub pose: &'static [(u32, f64)],
    /// `X_{,i}(0)`: entry `n s + i`.
    pub first: &'static [(u32, f64)],
    /// `X_{,ij}`: entry `n² s + n i + j`.
    pub second: &'static [(u32, f64)],
}

impl FusedStations {
    /// The `entries` (of 12 numbers) that `table` lists sparsely, dense.
    ///
    /// # Panics
    /// If an index of `table` is `12 · entries` or more.
    pub fn dense(table: &[(u32, f64)], entries: usize) -> Vec<[f64; 12]> {
        let mut dense = vec![[0.0; 12]; entries];
        for &(index, value) in table {
            let index = index as usize;
            dense[index / 12][index % 12] = value;
        }
        dense
    }
}

/// A reference to kinematics is kinematics (so `Box::new(&STATIC_MODEL)` boxes a
/// compiled model without copying it).
impl<T: Kinematics + ?Sized> Kinematics for &T {
    fn order(&self) -> usize {
        (**self).order()
    }
    fn path(&self) -> Path {
        (**self).path()
    }
    fn n_coordinates(&self) -> usize {
        (**self).n_coordinates()
    }
    fn tip(&self, q: &[f64]) -> Pose {
        (**self).tip(q)
    }
    fn at(&self, xi: f64, q: &[f64]) -> Pose {
        (**self).at(xi, q)
    }
    fn tip_jacobian(
        &self,
        q: &[f64],
        d_rotation: &mut [Matrix3<f64>],
        d_displacement: &mut [Vector3<f64>],
    ) -> Pose {
        (**self).tip_jacobian(q, d_rotation, d_displacement)
    }
    fn jacobian_at(
        &self,
        xi: f64,
        q: &[f64],
        d_rotation: &mut [Matrix3<f64>],
        d_displacement: &mut [Vector3<f64>],
    ) -> Pose {
        (**self).jacobian_at(xi, q, d_rotation, d_displacement)
    }
    fn directional_at(&self, xi: f64, q: &[f64], v: &[f64]) -> Option<[Pose; 3]> {
        (**self).directional_at(xi, q, v)
    }
    fn next_term(&self, q: &[f64]) -> Option<Pose> {
        (**self).next_term(q)
    }
    fn projected(&self) -> Option<&dyn crate::ProjectedEquations> {
        (**self).projected()
    }
    fn fused_stations(&self) -> Option<&'static FusedStations> {
        (**self).fused_stations()
    }
    fn stations_at(
        &self,
        xis: &[f64],
        q: &[f64],
        v: &[f64],
        poses: &mut [[Pose; 3]],
        d_rotation: &mut [Matrix3<f64>],
        d_displacement: &mut [Vector3<f64>],
    ) -> bool {
        (**self).stations_at(xis, q, v, poses, d_rotation, d_displacement)
    }
}

/// One compiled variant of a model: a strategy at one order (and, for Magnus, one
/// number of segments).
pub struct Variant {
    /// `Expanded`, `Recursive` or `Magnus`.
    pub path: Path,
    /// Truncation order `m`; for `Magnus` the order of the method (4 or 6).
    pub order: usize,
    /// `Magnus`: the number `N` of equal segments of `[0, ξ]`; `None` otherwise.
    pub segments: Option<usize>,
    /// Emitted operation counts.
    pub operations: Operations,
    /// Lines of the emitted file.
    pub lines: usize,
    /// The generated code.
    pub kinematics: &'static (dyn Kinematics + Sync),
}

/// A generated model: its fields, basis, coordinates and compiled variants.
pub struct ModelInfo {
    /// Model name (`"planar"`).
    pub name: &'static str,
    /// Active fields, in coordinate order, with their bases and modes.
    pub fields: &'static [FieldSpec],
    /// The coordinates, field-major.
    pub coordinates: &'static [Coordinate],
    /// Compiled variants of the series strategies (`Expanded`, `Recursive`), by strategy
    /// then order.
    pub variants: &'static [Variant],
    /// Compiled Magnus variants, by order then segments (kept apart: their order is that
    /// of a method, not a truncation order).
    pub magnus: &'static [Variant],
    /// The builder's choice of strategy for each compiled order: `(order, path)`.
    pub preferred: &'static [(usize, Path)],
}

impl ModelInfo {
    /// The basis shared by every field, if they share one.
    pub fn uniform_basis(&self) -> Option<Basis> {
        let first = self.fields.first()?.basis;
        self.fields
            .iter()
            .all(|f| f.basis == first)
            .then_some(first)
    }

    /// The number of modes shared by every field, if they share one.
    pub fn uniform_modes(&self) -> Option<usize> {
        let first = self.fields.first()?.modes;
        self.fields
            .iter()
            .all(|f| f.modes == first)
            .then_some(first)
    }

    /// The variants of `path`: [`ModelInfo::magnus`] for `Magnus`, else from
    /// [`ModelInfo::variants`].
    fn of_path(&self, path: Path) -> impl Iterator<Item = &Variant> {
        let list = if path == Path::Magnus {
            self.magnus
        } else {
            self.variants
        };
        list.iter().filter(move |v| v.path == path)
    }

    /// The compiled orders of one strategy, ascending (for `Magnus`, each order once).
    pub fn orders(&self, path: Path) -> Vec<usize> {
        let mut orders: Vec<usize> = self.of_path(path).map(|v| v.order).collect();
        orders.sort_unstable();
        orders.dedup();
        orders
    }

    /// Every compiled truncation order of the series strategies, ascending (Magnus
    /// orders are orders of a method, not truncation orders: see [`ModelInfo::segments`]).
    pub fn all_orders(&self) -> Vec<usize> {
        let mut orders: Vec<usize> = self.variants.iter().map(|v| v.order).collect();
        orders.sort_unstable();
        orders.dedup();
        orders
    }

    /// The variant of `path` at `order`, if compiled (for `Magnus`, the one with the
    /// fewest segments; see [`ModelInfo::magnus`]).
    pub fn variant(&self, path: Path, order: usize) -> Option<&Variant> {
        self.of_path(path)
            .filter(|v| v.order == order)
            .min_by_key(|v| v.segments)
    }

    /// The Magnus variant of `order` (4 or 6) on `segments` segments, if compiled.
    pub fn magnus(&self, order: usize, segments: usize) -> Option<&Variant> {
        self.magnus
            .iter()
            .find(|v| v.order == order && v.segments == Some(segments))
    }

    /// The compiled segment counts of the Magnus variants of `order`, ascending.
    pub fn segments(&self, order: usize) -> Vec<usize> {
        let mut segments: Vec<usize> = self
            .magnus
            .iter()
            .filter(|v| v.order == order)
            .filter_map(|v| v.segments)
            .collect();
        segments.sort_unstable();
        segments.dedup();
        segments
    }

    /// The builder's choice at `order`, if compiled.
    pub fn preferred_variant(&self, order: usize) -> Option<&Variant> {
        let (_, path) = self.preferred.iter().find(|(m, _)| *m == order)?;
        self.variant(*path, order)
    }
}
