//! The contract of the projected equations of motion (THEORY.md, "Projected equations"):
//! what a model generated with dynamics emits besides its kinematics.
//!
//! Every inertia term of the link is a polynomial in the variables
//! `z = (q, q̇, q̈, y)`, where `y` holds the base motion (`ω`, `α` and
//! `b = (a₀ − g_b)/L`), the root offset `ρ = r/L` and the tip load (`f = L F`, `m = M`),
//! with coefficients that are exact integrals over `ξ` of the trial functions. The
//! generator expands them in exact rationals, integrates over `ξ` exactly and emits each
//! row and each of its partial derivatives as a straight-line sum of monomials of `z`;
//! the runtime multiplies a group's rows by the group's physical factor (`ρA L³`, …) and
//! adds them up. Rows and their tangents are therefore exact up to the rounding of
//! the emitted sums.

/// Which components of the base motion a model's equations take.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum BaseClass {
    /// A hub turning about `e3` (every one-link scene, every link of a planar chain):
    /// `ω₃`, `α₃` and all three components of `b`.
    Planar,
    /// All nine components of `ω`, `α`, `b` (links whose predecessors bend out of plane
    /// or twist); model keys carry the suffix `_general_base`.
    General,
}

impl BaseClass {
    /// The number of base-motion variables: 5 (planar) or 9 (general).
    pub const fn variables(self) -> usize {
        match self {
            BaseClass::Planar => 5,
            BaseClass::General => 9,
        }
    }
}

/// The variables `z` of the projected equations of a model with `n` elastic
/// coordinates: `q` (`0..n`), `q̇` (`n..2n`), `q̈` (`2n..3n`), the base motion (planar:
/// `ω₃, α₃, b₁, b₂, b₃`; general: `ω₁..₃, α₁..₃, b₁..₃`), then `ρ`, `f₁..₃`, `m₁..₃`.
/// Rows are differentiated with respect to the first [`ProjectedVariables::differentiated`]
/// (`q`, `q̇`, `q̈` and the base motion).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ProjectedVariables {
    /// Number of elastic coordinates.
    pub n: usize,
    /// The base-motion class.
    pub base: BaseClass,
}

impl ProjectedVariables {
    /// `q_i`.
    pub const fn q(&self, i: usize) -> usize {
        i
    }
    /// `q̇_i`.
    pub const fn v(&self, i: usize) -> usize {
        self.n + i
    }
    /// `q̈_i`.
    pub const fn a(&self, i: usize) -> usize {
        2 * self.n + i
    }
    /// `ω_j` (`None` for a component the class does not take).
    pub const fn omega(&self, j: usize) -> Option<usize> {
        match self.base {
            BaseClass::Planar if j == 2 => Some(3 * self.n),
            BaseClass::Planar => None,
            BaseClass::General => Some(3 * self.n + j),
        }
    }
    /// `α_j` (`None` for a component the class does not take).
    pub const fn alpha(&self, j: usize) -> Option<usize> {
        match self.base {
            BaseClass::Planar if j == 2 => Some(3 * self.n + 1),
            BaseClass::Planar => None,
            BaseClass::General => Some(3 * self.n + 3 + j),
        }
    }
    /// `b_j = (a₀ − g_b)_j / L`.
    pub const fn b(&self, j: usize) -> usize {
        match self.base {
            BaseClass::Planar => 3 * self.n + 2 + j,
            BaseClass::General => 3 * self.n + 6 + j,
        }
    }
    /// The variables rows are differentiated by: `q`, `q̇`, `q̈`, the base motion.
    pub const fn differentiated(&self) -> usize {
        3 * self.n + self.base.variables()
    }
    /// `ρ = r / L`.
    pub const fn rho(&self) -> usize {
        self.differentiated()
    }
    /// `f_j = L F_j` (tip force: body components for a dead load, tip-section ones for a
    /// follower load).
    pub const fn force(&self, j: usize) -> usize {
        self.differentiated() + 1 + j
    }
    /// `m_j = M_j` (tip moment, components as [`ProjectedVariables::force`]).
    pub const fn moment(&self, j: usize) -> usize {
        self.differentiated() + 4 + j
    }
    /// All variables.
    pub const fn total(&self) -> usize {
        self.differentiated() + 7
    }
}

/// What a group of rows stands for, and so which physical factor multiplies it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum GroupKind {
    /// The beam's mass, `∫ ρA … dX₁`: factor `ρA L³`. Rows: `n` forces
    /// `∫ u_{,i}·Â dξ`, the hub row `∫ (e3 × p̂)·Â dξ`, the kinetic energy
    /// `½ ∫ |v̂|² dξ` (`v̂ = ω × p̂ + u̇`), the first moment `∫ p̂ dξ` (3 rows), and
    /// the root sums a chain needs: the inertia force `∫ Â dξ` (3), the momentum
    /// `∫ v̂ dξ` (3) and the angular momentum about `e3`, `∫ (p̂ × v̂)₃ dξ`.
    BeamTranslation,
    /// The payload's mass at `ξ = 1`: factor `m L²`; rows as `BeamTranslation`, at the tip.
    PayloadTranslation,
    /// Rotary inertia of the sections about their axis `c` (0, 1, 2): factor `L ρI_c`.
    /// Rows: `n` forces (Lagrange's form), the hub row, the kinetic energy `½ ω_{s,c}²`,
    /// and the angular momentum about `e3`, `(Rᵀe3)_c ω_{s,c}`.
    BeamRotary(usize),
    /// The payload's inertia about the tip section's axis `c`: factor `I_c`; rows as
    /// `BeamRotary`, at the tip.
    PayloadRotary(usize),
    /// A tip load fixed in the body frame: `n` rows `Q_i = u_{,i}(1)·f + W_i(1)·(R(1)ᵀ m)`.
    DeadLoad,
    /// A tip load turning with the tip section: `n` rows `Q_i = u_{,i}(1)·(R(1) f) + W_i(1)·m`.
    FollowerLoad,
}

impl GroupKind {
    /// Rows of a group of this kind in a model with `n` elastic coordinates.
    pub const fn rows(self, n: usize) -> usize {
        match self {
            GroupKind::BeamTranslation | GroupKind::PayloadTranslation => n + 12,
            GroupKind::BeamRotary(_) | GroupKind::PayloadRotary(_) => n + 3,
            GroupKind::DeadLoad | GroupKind::FollowerLoad => n,
        }
    }
}

/// A group and where its rows start.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Group {
    /// What it stands for.
    pub kind: GroupKind,
    /// Its first row in the value array.
    pub first_row: usize,
    /// Every row is identically zero (rotary inertia about `e1` and `e2` of in-plane
    /// bending, say): callers may skip the group.
    pub zero: bool,
}

/// The shape and size of a model's projected equations.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ProjectedLayout {
    /// The variables.
    pub variables: ProjectedVariables,
    /// The groups, in row order.
    pub groups: &'static [Group],
    /// Rows in all (the length of the value array).
    pub rows: usize,
    /// Distinct monomials of `z` the tangent uses.
    pub monomials: usize,
    /// Operations (additions, multiplications) of the programs of all rows (a residual
    /// evaluation) over all groups.
    pub operations_values: usize,
    /// Operations of `tangent` over all groups.
    pub operations_tangent: usize,
}

impl ProjectedLayout {
    /// The length of the Jacobian array: `rows × differentiated` (row-major).
    pub const fn jacobian_len(&self) -> usize {
        self.rows * self.variables.differentiated()
    }
}

/// The projected equations of a model, generated (or tabulated at start-up). `group`
/// indexes [`ProjectedLayout::groups`]; each call writes only that group's rows of the
/// value array (`values.len() == rows`) and Jacobian (`jacobian[row · d + var]`,
/// `d = variables.differentiated()`); `z.len() == variables.total()`.
pub trait ProjectedEquations: Sync {
    /// Shape and size.
    fn layout(&self) -> &'static ProjectedLayout;
    /// The group's force rows (`0..n`) and their partial derivatives. Entries that are identically zero
    /// are never written: pass an array zeroed once.
    fn forces_tangent(&self, group: usize, z: &[f64], values: &mut [f64], jacobian: &mut [f64]);
    /// The group's hub row (none for a load group).
    fn hub(&self, group: usize, z: &[f64], values: &mut [f64]);
    /// The hub row and its partial derivatives.
    fn hub_tangent(&self, group: usize, z: &[f64], values: &mut [f64], jacobian: &mut [f64]);
    /// The group's energy and first-moment rows (the rows without derivatives, root sums
    /// aside).
    fn energies(&self, group: usize, z: &[f64], values: &mut [f64]);
    /// Every row of the group but the root sums — forces, hub row, energies and first
    /// moment — from one program
    /// (its monomials and coefficient polynomials shared): what a residual evaluation
    /// and the sample at its state need together.
    fn all_rows(&self, group: usize, z: &[f64], values: &mut [f64]);
    /// The group's root sums of a chain link — the translation groups' inertia force,
    /// momentum and angular momentum rows, the rotary groups' angular momentum row —
    /// which `all_rows` leaves out (a one-link residual does not need them).
    fn root_sums(&self, group: usize, z: &[f64], values: &mut [f64]);
    /// What Newton weighs a fresh tangent at, in residual evaluations, against the extra
    /// corrections of the last step's (Broyden-updated) matrix
    /// (`SecondOrderSystem::iteration_matrix_cost`). `1`, a fresh tangent every step, for
    /// generated code: there a kept matrix gained nothing (docs/BENCHMARKS.md).
    fn tangent_cost(&self) -> f64 {
        1.0
    }
}

/// The functions a group has, in the order of [`TabulatedProjection::new`]'s tables:
/// forces with tangent, hub, hub with tangent, energies, all rows, root sums.
pub const PROJECTED_FUNCTIONS: usize = 6;

/// One output of a [`TabulatedFunction`]: `Σ c · slot[a] · slot[b]` into the value or
/// the Jacobian array.
#[derive(Clone, Debug, PartialEq)]
pub struct TabulatedOutput {
    /// `true`: the Jacobian array; `false`: the value array.
    pub jacobian: bool,
    /// The index in that array.
    pub index: usize,
    /// `(c, a, b)`: coefficient and two slots.
    pub terms: Vec<(f64, usize, usize)>,
}

/// A projected-equations function as a table, the form the uncompiled path interprets:
/// the same factored program the generator emits as straight-line code. Slots: `0` holds
/// 1; then one per input variable, one per product (`slot[a] · slot[b]`: the monomials),
/// one per sum (`Σ c · slot[k]`: the coefficient polynomials); the outputs read them.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TabulatedFunction {
    /// The variables of `z` read into slots `1, 2, …`.
    pub inputs: Vec<usize>,
    /// Products, in order.
    pub products: Vec<(usize, usize)>,
    /// Sums, in order.
    pub sums: Vec<Vec<(f64, usize)>>,
    /// The outputs.
    pub outputs: Vec<TabulatedOutput>,
    /// Slots in all.
    pub slots: usize,
}

/// A slot index of a [`FlatFunction`]: `u16` where the function has at most 65 536
/// slots (the tables a tenth smaller, so the streams of a step displace fewer slots from
/// the cache), else `u32`.
trait SlotIndex: Copy + Default + std::fmt::Debug {
    fn from_usize(i: usize) -> Self;
    fn get(self) -> usize;
}

impl SlotIndex for u16 {
    fn from_usize(i: usize) -> Self {
        u16::try_from(i).expect("checked against the slot count")
    }
    fn get(self) -> usize {
        usize::from(self)
    }
}

impl SlotIndex for u32 {
    fn from_usize(i: usize) -> Self {
        u32::try_from(i).expect("tables index below 2^32")
    }
    fn get(self) -> usize {
        self as usize
    }
}

/// A [`TabulatedFunction`] in contiguous arrays, the form [`TabulatedProjection`] runs:
/// every sum's and every output's coefficients and slots in arrays of their own,
/// delimited by end offsets. The same operations in the same order as the table (and as
/// the emitted code).
#[derive(Debug, Default)]
struct Flat<I> {
    inputs: Vec<I>,
    products: Vec<[I; 2]>,
    /// `c` of every sum's terms, in order.
    sum_coefficients: Vec<f64>,
    /// The slot of every sum's terms.
    sum_slots: Vec<I>,
    /// Where each sum's terms end.
    sum_ends: Vec<u32>,
    /// `c` of every output's terms `c · slot[a] · slot[b]`, in order.
    output_coefficients: Vec<f64>,
    /// `(a, b)` of every output's terms.
    output_slots: Vec<[I; 2]>,
    /// Per output: where its terms end, whether it is a Jacobian entry, and its index.
    outputs: Vec<(u32, bool, u32)>,
}

impl<I: SlotIndex> Flat<I> {
    fn new(table: &TabulatedFunction) -> Flat<I> {
        let end = |i: usize| u32::try_from(i).expect("tables index below 2^32");
        let mut flat = Flat {
            inputs: table.inputs.iter().map(|&i| I::from_usize(i)).collect(),
            products: table
                .products
                .iter()
                .map(|&(a, b)| [I::from_usize(a), I::from_usize(b)])
                .collect(),
            ..Flat::default()
        };
        for sum in &table.sums {
            for &(c, k) in sum {
                flat.sum_coefficients.push(c);
                flat.sum_slots.push(I::from_usize(k));
            }
            flat.sum_ends.push(end(flat.sum_slots.len()));
        }
        for output in &table.outputs {
            for &(c, a, b) in &output.terms {
                flat.output_coefficients.push(c);
                flat.output_slots.push([I::from_usize(a), I::from_usize(b)]);
            }
            flat.outputs.push((
                end(flat.output_slots.len()),
                output.jacobian,
                end(output.index),
            ));
        }
        flat
    }

    fn run(&self, z: &[f64], slots: &mut [f64], values: &mut [f64], jacobian: &mut [f64]) {
        slots[0] = 1.0;
        let mut next = 1;
        for &i in &self.inputs {
            slots[next] = z[i.get()];
            next += 1;
        }
        for &[a, b] in &self.products {
            slots[next] = slots[a.get()] * slots[b.get()];
            next += 1;
        }
        let mut start = 0;
        for &end in &self.sum_ends {
            let end = end as usize;
            slots[next] = self.sum_coefficients[start..end]
                .iter()
                .zip(&self.sum_slots[start..end])
                .map(|(&c, &k)| c * slots[k.get()])
                .sum();
            start = end;
            next += 1;
        }
        let mut start = 0;
        for &(end, is_jacobian, index) in &self.outputs {
            let end = end as usize;
            let value: f64 = self.output_coefficients[start..end]
                .iter()
                .zip(&self.output_slots[start..end])
                .map(|(&c, &[a, b])| c * slots[a.get()] * slots[b.get()])
                .sum();
            start = end;
            if is_jacobian {
                jacobian[index as usize] = value;
            } else {
                values[index as usize] = value;
            }
        }
    }
}

/// A [`Flat`] function with the narrowest slot index its slots allow.
#[derive(Debug)]
enum FlatFunction {
    Narrow(Flat<u16>),
    Wide(Flat<u32>),
}

impl FlatFunction {
    fn new(table: &TabulatedFunction) -> FlatFunction {
        if table.slots <= usize::from(u16::MAX) + 1 {
            FlatFunction::Narrow(Flat::new(table))
        } else {
            FlatFunction::Wide(Flat::new(table))
        }
    }

    fn run(&self, z: &[f64], slots: &mut [f64], values: &mut [f64], jacobian: &mut [f64]) {
        match self {
            FlatFunction::Narrow(f) => f.run(z, slots, values, jacobian),
            FlatFunction::Wide(f) => f.run(z, slots, values, jacobian),
        }
    }
}

/// Projected equations as tables, built at start-up for a model that is not compiled
/// (`ritz_codegen::builder::tabulate`): exact in the same way as the generated code
/// (coefficients integrated exactly, rounded once), interpreted instead of compiled.
#[derive(Debug)]
pub struct TabulatedProjection {
    layout: &'static ProjectedLayout,
    /// Per group: forces with tangent, hub, hub with tangent, energies, all rows, root
    /// sums.
    functions: Vec<[FlatFunction; PROJECTED_FUNCTIONS]>,
    scratch: std::sync::Mutex<Vec<f64>>,
}

impl TabulatedProjection {
    /// The tables of `layout` (leaked: one per model and run), [`PROJECTED_FUNCTIONS`]
    /// functions per group.
    pub fn new(
        layout: ProjectedLayout,
        functions: &[[TabulatedFunction; PROJECTED_FUNCTIONS]],
    ) -> Self {
        let slots = functions
            .iter()
            .flatten()
            .map(|f| f.slots)
            .max()
            .unwrap_or(0);
        TabulatedProjection {
            layout: Box::leak(Box::new(layout)),
            functions: functions
                .iter()
                .map(|group| std::array::from_fn(|k| FlatFunction::new(&group[k])))
                .collect(),
            scratch: std::sync::Mutex::new(vec![0.0; slots]),
        }
    }

    fn run(&self, group: usize, kind: usize, z: &[f64], values: &mut [f64], jacobian: &mut [f64]) {
        let mut slots = self
            .scratch
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        self.functions[group][kind].run(z, &mut slots, values, jacobian);
    }
}

impl ProjectedEquations for TabulatedProjection {
    fn layout(&self) -> &'static ProjectedLayout {
        self.layout
    }
    /// The tables' operations of a tangent (`forces_tangent`, values included) over a
    /// residual's (`all_rows`): 2.1 at order 3 on spin-up, whose uncompiled run then takes
    /// 1.49 corrections a step on kept matrices and 14 % less time.
    fn tangent_cost(&self) -> f64 {
        self.layout.operations_tangent as f64 / self.layout.operations_values.max(1) as f64
    }
    fn forces_tangent(&self, group: usize, z: &[f64], values: &mut [f64], jacobian: &mut [f64]) {
        self.run(group, 0, z, values, jacobian);
    }
    fn hub(&self, group: usize, z: &[f64], values: &mut [f64]) {
        self.run(group, 1, z, values, &mut []);
    }
    fn hub_tangent(&self, group: usize, z: &[f64], values: &mut [f64], jacobian: &mut [f64]) {
        self.run(group, 2, z, values, jacobian);
    }
    fn energies(&self, group: usize, z: &[f64], values: &mut [f64]) {
        self.run(group, 3, z, values, &mut []);
    }
    fn all_rows(&self, group: usize, z: &[f64], values: &mut [f64]) {
        self.run(group, 4, z, values, &mut []);
    }
    fn root_sums(&self, group: usize, z: &[f64], values: &mut [f64]) {
        self.run(group, 5, z, values, &mut []);
    }
}

/// A pose at the tip as a table of polynomials in `q` (`ritz_codegen::builder::tabulate_tip`):
/// the uncompiled path's form of the generated `tip` (the truncated series at `ξ = 1`)
/// and `next_term` (its first omitted terms `R_ek(m+1)(1)`, `u_k(m+1)(1)`, the
/// a-posteriori truncation estimate). The coefficients are exact tip values, rounded
/// once. The table's outputs are the value indices `0..9` (`R`, column-major) and `9..12`
/// (`u`).
#[derive(Debug)]
pub struct TabulatedPose {
    function: FlatFunction,
    scratch: std::sync::Mutex<(Vec<f64>, [f64; 12])>,
}

impl TabulatedPose {
    /// The table of `function` (no Jacobian outputs, value indices below 12).
    pub fn new(function: &TabulatedFunction) -> Self {
        assert!(
            function.outputs.iter().all(|o| !o.jacobian && o.index < 12),
            "a pose has 12 value outputs"
        );
        TabulatedPose {
            function: FlatFunction::new(function),
            scratch: std::sync::Mutex::new((vec![0.0; function.slots], [0.0; 12])),
        }
    }

    /// The pose at `q`.
    pub fn at(&self, q: &[f64]) -> crate::Pose {
        let mut scratch = self
            .scratch
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        let (slots, values) = &mut *scratch;
        values.fill(0.0);
        self.function.run(q, slots, values, &mut []);
        crate::Pose {
            rotation: nalgebra::Matrix3::from_column_slice(&values[..9]),
            displacement: nalgebra::Vector3::from_column_slice(&values[9..]),
        }
    }
}

/// The tables of the tip pose and of the next series term at the tip
/// (`ritz_codegen::builder::tabulate_tip`).
#[derive(Debug)]
pub struct TabulatedTip {
    /// `R_ek(1)`, `u_k(1)` of the truncated series.
    pub pose: TabulatedPose,
    /// `R_ek(m+1)(1)`, `u_k(m+1)(1)` (none at the generic evaluator's highest order).
    pub next_term: Option<TabulatedPose>,
}

/// Kinematics with projected equations attached: the generic evaluator with tables built
/// at start-up, so an uncompiled model takes the projected path too.
pub struct WithProjection<K> {
    /// The kinematics.
    pub kinematics: K,
    /// Their projected equations.
    pub equations: TabulatedProjection,
    /// The tip pose and the next series term at the tip as tables, when built; else
    /// the kinematics' own [`crate::Kinematics::tip`] and [`crate::Kinematics::next_term`].
    pub tip: Option<TabulatedTip>,
}

impl<K: crate::Kinematics> crate::Kinematics for WithProjection<K> {
    fn order(&self) -> usize {
        self.kinematics.order()
    }
    fn path(&self) -> crate::Path {
        self.kinematics.path()
    }
    fn n_coordinates(&self) -> usize {
        self.kinematics.n_coordinates()
    }
    fn tip(&self, q: &[f64]) -> crate::Pose {
        match &self.tip {
            Some(tip) => tip.pose.at(q),
            None => self.kinematics.tip(q),
        }
    }
    fn at(&self, xi: f64, q: &[f64]) -> crate::Pose {
        self.kinematics.at(xi, q)
    }
    fn tip_jacobian(
        &self,
        q: &[f64],
        d_rotation: &mut [nalgebra::Matrix3<f64>],
        d_displacement: &mut [nalgebra::Vector3<f64>],
    ) -> crate::Pose {
        self.kinematics.tip_jacobian(q, d_rotation, d_displacement)
    }
    fn jacobian_at(
        &self,
        xi: f64,
        q: &[f64],
        d_rotation: &mut [nalgebra::Matrix3<f64>],
        d_displacement: &mut [nalgebra::Vector3<f64>],
    ) -> crate::Pose {
        self.kinematics
            .jacobian_at(xi, q, d_rotation, d_displacement)
    }
    fn directional_at(&self, xi: f64, q: &[f64], v: &[f64]) -> Option<[crate::Pose; 3]> {
        self.kinematics.directional_at(xi, q, v)
    }
    fn next_term(&self, q: &[f64]) -> Option<crate::Pose> {
        match self.tip.as_ref().and_then(|tip| tip.next_term.as_ref()) {
            Some(table) => Some(table.at(q)),
            None => self.kinematics.next_term(q),
        }
    }
    fn projected(&self) -> Option<&dyn ProjectedEquations> {
        Some(&self.equations)
    }
    fn fused_stations(&self) -> Option<&'static crate::FusedStations> {
        self.kinematics.fused_stations()
    }
    fn stations_at(
        &self,
        xis: &[f64],
        q: &[f64],
        v: &[f64],
        poses: &mut [[crate::Pose; 3]],
        d_rotation: &mut [nalgebra::Matrix3<f64>],
        d_displacement: &mut [nalgebra::Vector3<f64>],
    ) -> bool {
        self.kinematics
            .stations_at(xis, q, v, poses, d_rotation, d_displacement)
    }
}
