//! The equations of motion of a flexible link on a hub turning about the body axis `e3`
//! (THEORY.md, "Energies and equations of motion"), assembled from generated kinematics.
//!
//! The body (hub) frame turns by `θ(t)` about the inertial `Z = e3`; the beam root sits at
//! `r e1`. A point of the neutral axis is at `p(ξ) = r e1 + L (ξ e1 + u_k(ξ, q))` (body
//! components), its inertial velocity `V = ω × p + L u̇` and acceleration
//!
//! ```text
//! A = α × p + ω × (ω × p) + 2 ω × L u̇ + L (J q̈ + D²u[q̇, q̇]) − g_b,
//! ```
//!
//! with `J = ∂u/∂q`, `ω = θ̇ e3`, `α = θ̈ e3` and `g_b` gravity in body components. Kane's
//! form of the elastic equations is `∫ ρA L Jᵀ A dX1 + K q + c K q̇ = Q_ext`; the hub
//! angle, when torque-driven, adds `I_h θ̈ + ∫ ρA (e3 × p) · A dX1 = τ(t)`.
//!
//! Rotary inertia follows Lagrange's equations for `T_r = ½ ∫ ω_sᵀ J_ρ ω_s dX1` with the
//! section rate of the truncated kinematics, `ω_s = Rᵀ ω + vect(skew(Rᵀ Ṙ))` (THEORY.md):
//! for each elastic coordinate `d/dt ∂T_r/∂q̇_i − ∂T_r/∂q_i = ∫ (Ẇ_iᵀ J_ρ ω_s + W_iᵀ J_ρ ω̇_s
//! − (∂ω_s/∂q_i)ᵀ J_ρ ω_s) dX1` with `W_i = vect(skew(Rᵀ R_i))`. The mixed derivative
//! `Ṙ_i = D²R[e_i, q̇]` enters `Ẇ_i` and `∂ω_s/∂q_i` as the same `vect(skew(Rᵀ Ṙ_i))` and
//! cancels: `Ẇ_i − ∂ω_s/∂q_i = 2 vect(skew(Ṙᵀ R_i)) − R_iᵀ ω`, so no kinematics beyond the
//! station's pose, Jacobian and directional derivatives are needed.
//! A payload is the same at `ξ = 1` with a point mass and its inertia in the tip section.
//!
//! Spatial integrals use a Gauss–Legendre rule exact for the integrands: with trial
//! functions of degree `d` and order `m`, `u` has degree `m(d + 1) + 1` in `ξ` and `R`
//! degree `m(d + 1)`, so `m(d + 1) + 2` points integrate the translational terms and
//! `2m(d + 1) + 1` the rotary ones exactly. The stiffness `K_ik = (S_f / L) ∫ ψ_i ψ_k dξ`
//! (curvatures, `S_f` = GJ, EI2, EI3) or `κGA_f L ∫ ψ_i ψ_k dξ` (shear) uses the same rule.
//!
//! Files: this one holds [`FlexibleLink`] (built from a plain [`Link`]), its stiffness and
//! the residual; `assembly.rs` the inertia forces and tip load at the Gauss points,
//! `iteration.rs` the iteration and mass matrices, `observe.rs` energies, observables
//! and the truncation estimate, `modes.rs` the lowest mode (an initial tip rotation),
//! `gauss.rs` the Gauss–Legendre rule.

use std::cell::RefCell;

use nalgebra::{DMatrix, DVector, Matrix3, Vector3};

use crate::reference::generic::GenericEvaluator;
use crate::simulator::integrator::{SecondOrderSystem, norm_inf};
use crate::simulator::motion::BaseMotion;
use crate::simulator::{HubDrive, InitialShape, Link, TipLoad};
use crate::{Coordinate, Field, Kinematics, Pose};

/// `fn $name(args) -> ret`: runs `$baseline(args)` (an `#[inline(always)]` function) in a
/// build with AVX2 enabled when `$wide` holds (the CPU has AVX2 and the link may use it,
/// [`FlexibleLink::use_wide_registers`]), else as built. No FMA is enabled: both do the
/// same operations in the same order, so the results are the same to the bit. For the
/// Gauss-point loops, which the baseline x86-64 build runs two numbers at a time.
macro_rules! with_avx2_build {
    ($(#[$attr:meta])* $vis:vis fn $name:ident($($arg:ident: $ty:ty),* $(,)?) $(-> $ret:ty)?
        = $baseline:path, if $wide:expr;) => {
        $(#[$attr])*
        $vis fn $name($($arg: $ty),*) $(-> $ret)? {
            #[cfg(target_arch = "x86_64")]
            {
                #[target_feature(enable = "avx2")]
                fn avx2($($arg: $ty),*) $(-> $ret)? {
                    $baseline($($arg),*)
                }
                if $wide {
                    // SAFETY: `$wide` holds only where the CPU has AVX2
                    // (`FlexibleLink::wide`).
                    return unsafe { avx2($($arg),*) };
                }
            }
            $baseline($($arg),*)
        }
    };
}

mod assembly;
mod fused;
mod gauss;
mod hessian;
mod iteration;
mod joint;
mod joint_tangent;
pub(crate) use joint_tangent::TipPolynomials;
mod modes;
mod observe;
pub(crate) use observe::nearest_rotation_vector;
mod projected;
mod tangent;
pub(crate) use tangent::central_weights;

pub use gauss::gauss_legendre;
pub use joint::TipMotion;

/// The Gauss points of a link's assembly at order `m` with trial functions of degree up
/// to `p = degree`: `m (p + 1) + 2` for the translational terms, `2m (p + 1) + 1` with rotary
/// inertia or a payload (`rotary`), and at least `p + 1` (the stiffness). The generator
/// tabulates the fused stations at the same points (`ritz::FusedStations`).
pub fn gauss_points(order: usize, degree: usize, rotary: bool) -> usize {
    let translational = order * (degree + 1) + 2;
    let rotary = if rotary {
        2 * order * (degree + 1) + 1
    } else {
        0
    };
    translational.max(rotary).max(degree + 1)
}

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

impl Energies {
    /// `T + U + V`.
    pub fn total(&self) -> f64 {
        self.kinetic + self.strain + self.potential
    }
}

/// What a simulation records at each step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Observables {
    /// Hub angle `θ`, rad.
    pub hub_angle: f64,
    /// Tip displacement `L u_k(1)` in the hub frame, m.
    pub tip_displacement: Vector3<f64>,
    /// Tip section rotation as a rotation vector (axis × angle, from the nearest rotation
    /// to `R_ek(1)`), rad.
    pub tip_rotation: Vector3<f64>,
    /// Torque driving the hub, N m (the prescribed motion's reaction, or the applied torque).
    pub hub_torque: f64,
}

/// A flexible link's equations of motion: its kinematics, parameters and Gauss rule.
pub struct FlexibleLink {
    /// No coordinate of torsion or bending_y (`FlexibleLink::bends_in_plane`).
    in_plane: bool,
    kinematics: Box<dyn Kinematics>,
    n: usize,
    length: f64,
    rho_a: f64,
    radius: f64,
    rotary: Option<Matrix3<f64>>,
    payload: Option<(f64, Matrix3<f64>)>,
    gravity: Option<Vector3<f64>>,
    load: Option<TipLoad>,
    hub: HubDrive,
    stiffness: DMatrix<f64>,
    damping: f64,
    gauss: Vec<(f64, f64)>,
    initial_q: Vec<f64>,
    tip_rotation: f64,
    /// The generic recursion at order `m + 1`, for the next series term (none at the
    /// generator's highest order).
    next_term: Option<RefCell<GenericEvaluator>>,
    /// The projected path's buffers, when the kinematics carry projected equations
    /// covering the link's effects and the link uses them ([`Assembly::Projected`]).
    projected: Option<RefCell<projected::ProjectedWork>>,
    /// The prescribed hub's state at the last time asked for (a step evaluates the
    /// equations several times at one `t`).
    hub_cache: std::cell::Cell<Option<(f64, HubAngles)>>,
    /// The Gauss-point path's stations at the last `(q, v)` (`stations`).
    station_cache: RefCell<StationCache>,
    /// The stations' Taylor table of the fused assembly (order ≤ 2, [`Assembly::Fused`]).
    taylor: Option<Vec<fused::TaylorStation>>,
    /// The stations' Hessian table of the Gauss-point path's exact tangent (order ≥ 3,
    /// `hessian.rs`).
    hessian: Option<hessian::HessianTable>,
    /// The second derivatives the Hessian table gives at a state, and its scratch.
    hessian_work: RefCell<hessian::HessianWork>,
    /// Whether the Hessian table was made (or found over its limit) already.
    hessian_tried: bool,
    /// Whether the kinematics evaluate all stations in one call (`Kinematics::stations_at`).
    shares_stations: bool,
    /// `stations_at`'s arguments: the stations, poses and Jacobian columns.
    stations_work: RefCell<StationsWork>,
    /// The tip Jacobian's columns, for the tip load.
    tip_buffers: RefCell<JacobianColumns>,
    /// The exact tangent's buffers (`tangent.rs`).
    tangent_work: RefCell<tangent::Scratch>,
    /// Elastic rows and zero accelerations, for the energies and the hub torque.
    gauss_work: RefCell<(Vec<f64>, Vec<f64>)>,
    /// `∂Q_θ/∂q`, for the hub row of the tangent (`hub_load_stiffness`).
    hub_load_work: RefCell<Vec<f64>>,
    /// The hub row and energies the last residual evaluation computed, with its state.
    last_evaluation: RefCell<LastEvaluation>,
    /// The largest term the last residual summed (`largest_residual_term`).
    largest_term: std::cell::Cell<f64>,
    /// Whether the Gauss-point loops run their AVX2 build where the CPU has it
    /// ([`FlexibleLink::use_wide_registers`]).
    wide_registers: bool,
    /// Whether Newton may start a step on the last step's matrix where that is cheaper
    /// ([`FlexibleLink::keep_matrices`]).
    keep_matrices: bool,
    /// The static load factor `λ` ([`FlexibleLink::set_load_factor`]): the tip load and
    /// gravity times `λ`, the hub's rate times `√λ` (so the centrifugal load times `λ`).
    load_factor: f64,
}

/// What a residual evaluation computes beside the forces — the hub row `Σ ∫ (e3 × p)·A`
/// (the prescribed hub's reaction torque) and the inertia pass's kinetic and
/// gravitational energies — kept with the state `(t, q, q̇, q̈)` it was computed at. A
/// step ends on the state of its last residual evaluation, so the sample after it reads
/// them from here instead of evaluating the inertia terms again; any other state
/// computes them afresh. Both are exact functions of the state: reading them back gives
/// the same numbers.
#[derive(Default)]
struct LastEvaluation {
    t: f64,
    q: Vec<f64>,
    v: Vec<f64>,
    a: Vec<f64>,
    valid: bool,
    hub_row: f64,
    kinetic: f64,
    potential: f64,
}

impl LastEvaluation {
    fn remember(&mut self, t: f64, (q, v, a): (&[f64], &[f64], &[f64]), hub_row: f64, e: Energies) {
        self.t = t;
        for (kept, x) in [(&mut self.q, q), (&mut self.v, v), (&mut self.a, a)] {
            kept.clear();
            kept.extend_from_slice(x);
        }
        self.valid = true;
        self.hub_row = hub_row;
        self.kinetic = e.kinetic;
        self.potential = e.potential;
    }

    /// The kept hub row and `(T, V)` when they were computed at `(t, q, q̇)` (and `q̈`,
    /// when given: the energies do not depend on it).
    fn recall(&self, t: f64, q: &[f64], v: &[f64], a: Option<&[f64]>) -> Option<(f64, f64, f64)> {
        (self.valid
            && self.t.to_bits() == t.to_bits()
            && self.q == q
            && self.v == v
            && a.is_none_or(|a| self.a == a))
        .then_some((self.hub_row, self.kinetic, self.potential))
    }
}

/// `(q, v, stations)` of the last station evaluation.
type StationCache = (Vec<f64>, Vec<f64>, Vec<Station>);

/// Jacobian columns `∂R/∂q_i`, `∂u/∂q_i`.
type JacobianColumns = (Vec<Matrix3<f64>>, Vec<Vector3<f64>>);

/// A hub's angle, rate and acceleration.
type HubAngles = (f64, f64, f64);

/// How the equations of motion are assembled.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Assembly {
    /// The generated projected equations (`crate::ProjectedEquations`), with the exact
    /// tangent.
    Projected,
    /// The Gauss-point assembly on the stations' kinematics tabulated once as their
    /// exact Taylor polynomials (order ≤ 2, `fused.rs`), with the exact tangent.
    Fused,
    /// Sampling the generated kinematics at the Gauss points (the reference).
    GaussPoints,
}

impl Assembly {
    /// `"projected"` or `"gauss_points"`.
    pub fn name(self) -> &'static str {
        match self {
            Assembly::Projected => "projected",
            Assembly::Fused => "fused",
            Assembly::GaussPoints => "gauss_points",
        }
    }
}

/// The buffers of `Kinematics::stations_at` on the Gauss-point path: `ξ`, `[X, D[q̇]X,
/// D²X[q̇, q̇]]` and the Jacobian columns of `R` and `u`, station-major.
type StationsWork = (
    Vec<f64>,
    Vec<[Pose; 3]>,
    Vec<Matrix3<f64>>,
    Vec<Vector3<f64>>,
);

/// Kinematics at one station: pose, Jacobian columns, `D[q̇]`, `D²[q̇, q̇]`.
struct Station {
    pose: Pose,
    d_rotation: Vec<Matrix3<f64>>,
    d_displacement: Vec<Vector3<f64>>,
    rate: Pose,
    convective: Pose,
    /// `D²X[e_i, q̇] = Σ_j X_{,ij} q̇_j` of `(R, u)`, where the station has them (fused
    /// stations; empty otherwise).
    second_rate: Vec<(Matrix3<f64>, Vector3<f64>)>,
}

impl Station {
    /// A station's buffers for `n` coordinates, with `D²X[e_i, q̇]` (`with_rate`: the fused
    /// stations) or without.
    fn buffers(n: usize, with_rate: bool) -> Station {
        Station {
            pose: Pose::identity(),
            d_rotation: vec![Matrix3::zeros(); n],
            d_displacement: vec![Vector3::zeros(); n],
            rate: Pose::identity(),
            convective: Pose::identity(),
            second_rate: match with_rate {
                true => vec![(Matrix3::zeros(), Vector3::zeros()); n],
                false => Vec::new(),
            },
        }
    }
}

/// `vect(skew(Aᵀ B))`, without forming the product: `(Aᵀ B)_{kl} = a_k · b_l` with `a_k`,
/// `b_l` the columns.
pub(super) fn axial_of_product(a: &Matrix3<f64>, b: &Matrix3<f64>) -> Vector3<f64> {
    let p = |k: usize, l: usize| a.column(k).dot(&b.column(l));
    0.5 * Vector3::new(p(2, 1) - p(1, 2), p(0, 2) - p(2, 0), p(1, 0) - p(0, 1))
}

/// `vect(skew(A)) = ½ (A₃₂ − A₂₃, A₁₃ − A₃₁, A₂₁ − A₁₂)`.
fn axial(a: &Matrix3<f64>) -> Vector3<f64> {
    0.5 * Vector3::new(
        a[(2, 1)] - a[(1, 2)],
        a[(0, 2)] - a[(2, 0)],
        a[(1, 0)] - a[(0, 1)],
    )
}

impl FlexibleLink {
    /// Raises the largest residual term (`largest_residual_term`) to `size`.
    fn note_terms(&self, size: f64) {
        self.largest_term.set(self.largest_term.get().max(size));
    }

    /// The flexible link `link` with the given kinematics (which must support
    /// `Kinematics::directional_at`: a model generated with dynamics, or the generic
    /// evaluator) and their coordinates. A compiled model is passed as
    /// `Box::new(variant.kinematics)`.
    ///
    /// # Errors
    /// A one-line message when the kinematics lack the dynamics stage or do not match the
    /// link's coordinates, or the initial shape does not fit them.
    pub fn new(
        link: &Link,
        kinematics: Box<dyn Kinematics>,
        coordinates: &[Coordinate],
    ) -> Result<FlexibleLink, String> {
        let n = coordinates.len();
        if kinematics.n_coordinates() != n {
            return Err(format!(
                "the kinematics have {} coordinates but the model {} has {n}",
                kinematics.n_coordinates(),
                link.name
            ));
        }
        let zero = vec![0.0; n];
        if kinematics.directional_at(0.5, &zero, &zero).is_none() {
            return Err(format!(
                "the kinematics of model {} have no dynamics stage (generate them with Model::dynamics(true))",
                link.name
            ));
        }
        let degree = coordinates
            .iter()
            .map(|c| c.chebyshev.len().saturating_sub(1))
            .max()
            .unwrap_or(0);
        let m = kinematics.order();
        let rotary = link.rotary_inertia.is_some() || link.payload.is_some();
        let gauss = gauss_legendre(gauss_points(m, degree, rotary));
        let length = link.length;
        let modulus = link.stiffness;
        let mut stiffness = DMatrix::zeros(n, n);
        for i in 0..n {
            for k in 0..n {
                let (ci, ck) = (&coordinates[i], &coordinates[k]);
                if ci.field != ck.field {
                    continue;
                }
                let modulus = match ci.field {
                    Field::K1 => modulus.gj / length,
                    Field::K2 => modulus.ei[0] / length,
                    Field::K3 => modulus.ei[1] / length,
                    Field::Phi12 => modulus.kga[0] * length,
                    Field::Phi13 => modulus.kga[1] * length,
                };
                // (ψ_i ψ_k) w: the same product for (i, k) and (k, i), so K is exactly
                // symmetric.
                let integral: f64 = gauss
                    .iter()
                    .map(|&(x, w)| (ci.trial(x) * ck.trial(x)) * w)
                    .sum();
                stiffness[(i, k)] = modulus * integral;
            }
        }
        let (initial_q, tip_rotation) = match &link.initial {
            InitialShape::Coordinates(q) if !q.is_empty() => {
                if q.len() != n {
                    return Err(format!(
                        "initial.q has {} values but the model has {n} coordinates",
                        q.len()
                    ));
                }
                (q.clone(), 0.0)
            }
            InitialShape::Coordinates(_) | InitialShape::Rest => (vec![0.0; n], 0.0),
            InitialShape::TipRotation(angle) => (vec![0.0; n], *angle),
        };
        let mut flexible = FlexibleLink {
            in_plane: coordinates
                .iter()
                .all(|c| matches!(c.field, crate::Field::K3 | crate::Field::Phi12)),
            kinematics,
            n,
            length,
            rho_a: link.rho_a,
            radius: link.hub_radius,
            rotary: link
                .rotary_inertia
                .map(|rho_i| Matrix3::from_diagonal(&Vector3::from(rho_i))),
            payload: link
                .payload
                .map(|p| (p.mass, Matrix3::from_diagonal(&Vector3::from(p.inertia)))),
            gravity: link.gravity.map(Vector3::from),
            load: link.load,
            hub: link.hub,
            stiffness,
            damping: link.damping,
            gauss,
            initial_q,
            tip_rotation: 0.0,
            next_term: GenericEvaluator::new(coordinates, m + 1)
                .ok()
                .map(RefCell::new),
            projected: None,
            hub_cache: std::cell::Cell::new(None),
            station_cache: RefCell::new((Vec::new(), Vec::new(), Vec::new())),
            taylor: None,
            hessian: None,
            hessian_work: RefCell::new(Default::default()),
            hessian_tried: false,
            shares_stations: false,
            stations_work: RefCell::new(Default::default()),
            tip_buffers: RefCell::new((vec![Matrix3::zeros(); n], vec![Vector3::zeros(); n])),
            tangent_work: RefCell::new(tangent::Scratch::new(n)),
            gauss_work: RefCell::new((vec![0.0; n], vec![0.0; n])),
            hub_load_work: RefCell::new(vec![0.0; n]),
            last_evaluation: RefCell::new(LastEvaluation::default()),
            largest_term: std::cell::Cell::new(0.0),
            wide_registers: true,
            keep_matrices: true,
            load_factor: 1.0,
        };
        flexible.projected = flexible
            .kinematics
            .projected()
            .and_then(|equations| projected::ProjectedWork::new(equations, &flexible))
            .map(RefCell::new);
        // The fused table only where the projected equations do not serve (`use_fused`
        // builds it on demand).
        if flexible.projected.is_none() {
            flexible.taylor = flexible.taylor_table();
        }
        flexible.shares_stations = flexible.kinematics.stations_at(
            &[0.5],
            &zero,
            &zero,
            &mut [[Pose::identity(); 3]],
            &mut vec![Matrix3::zeros(); n],
            &mut vec![Vector3::zeros(); n],
        );
        // At order 3 off the projected path, the exact tangent's table for Newton (at
        // orders 4 to 6 it is made on first use: `tabulated_exact_tangent`).
        if flexible.projected.is_none() && flexible.taylor.is_none() && m == 3 {
            flexible.use_hessian_table();
        }
        if tip_rotation != 0.0 {
            flexible.initial_q = flexible.lowest_mode_with_tip_rotation(tip_rotation)?;
        }
        flexible.tip_rotation = tip_rotation;
        Ok(flexible)
    }

    /// How the equations are assembled: [`Assembly::Projected`] when the kinematics carry
    /// projected equations with every group the link needs, else at the Gauss points.
    pub fn assembly(&self) -> Assembly {
        if self.projected.is_some() {
            Assembly::Projected
        } else if self.taylor.is_some() {
            Assembly::Fused
        } else {
            Assembly::GaussPoints
        }
    }

    /// Assembles at the Gauss points, sampling the generated kinematics at each state,
    /// from now on (the reference assembly; Newton on the approximate tangent, the exact
    /// one polarised at each state).
    pub fn use_gauss_points(&mut self) {
        self.forget_evaluations();
        self.projected = None;
        self.taylor = None;
        self.hessian = None;
        // The reference: no table on first use either.
        self.hessian_tried = true;
    }

    /// Forgets what the last evaluations left (the last residual's by-products, the
    /// cached stations): before another assembly or build of the loops takes over.
    fn forget_evaluations(&mut self) {
        self.last_evaluation.get_mut().valid = false;
        self.station_cache.get_mut().2.clear();
    }

    /// Assembles at the Gauss points with the exact tangent from the Hessian table
    /// (`hessian.rs`) from now on, if the order is at least 3 and the table within its
    /// limit; `false` otherwise (and the assembly is then unchanged).
    pub fn use_hessian_table(&mut self) -> bool {
        if self.hessian.is_none() {
            self.hessian = self.hessian_table();
            self.hessian_tried = true;
        }
        let Some(table) = &self.hessian else {
            return false;
        };
        *self.hessian_work.get_mut() = table.work();
        self.forget_evaluations();
        self.projected = None;
        self.taylor = None;
        true
    }

    /// On the Gauss-point path at orders 3 to 6, the Hessian table, made now if it was
    /// not (once: a table over its limit or failing its check is not tried again).
    fn tabulated_exact_tangent(&mut self) -> bool {
        if self.hessian.is_none() && !self.hessian_tried && self.assembly() == Assembly::GaussPoints
        {
            self.use_hessian_table();
        }
        self.hessian.is_some()
    }

    /// Whether the Gauss-point path has the Hessian table
    /// ([`FlexibleLink::use_hessian_table`]): its exact tangent from the table, for Newton
    /// at order 3 and where the approximate matrix does not contract, and for every
    /// other use of the exact tangent (statics, modes, linear models, chains).
    pub fn has_hessian_table(&self) -> bool {
        self.hessian.is_some()
    }

    /// Whether Newton iterates on the Hessian table's exact tangent
    /// (`HessianTable::serves_newton`).
    fn hessian_serves_newton(&self) -> bool {
        self.hessian
            .as_ref()
            .is_some_and(hessian::HessianTable::serves_newton)
    }

    /// Assembles by the fused assembly from now on ([`Assembly::Fused`]), if the order
    /// allows it (≤ 2); `false` otherwise (and the assembly is then unchanged).
    pub fn use_fused(&mut self) -> bool {
        if self.taylor.is_none() {
            self.taylor = self.taylor_table();
        }
        if self.taylor.is_some() {
            self.forget_evaluations();
            self.projected = None;
        }
        self.taylor.is_some()
    }

    /// Whether Newton may start a step on the last step's factored matrix, Broyden-updated,
    /// where the cost rule finds that cheaper than a fresh exact tangent (the default; on
    /// the fused assembly, `SecondOrderSystem::iteration_matrix_cost`), or evaluates the
    /// tangent at every step's first iterate.
    pub fn keep_matrices(&mut self, on: bool) {
        self.keep_matrices = on;
    }

    /// Whether the Gauss-point loops (the fused stations, the inertia pass, the exact
    /// tangent's station terms) may run their AVX2 build on a CPU that has it (the
    /// default) or only the baseline x86-64 one. Both do the same operations: the results
    /// are the same to the bit (`tests/tests/projected.rs`).
    pub fn use_wide_registers(&mut self, on: bool) {
        self.wide_registers = on;
        self.forget_evaluations();
    }

    /// `true` where the Gauss-point loops run their AVX2 build.
    fn wide(&self) -> bool {
        #[cfg(target_arch = "x86_64")]
        {
            self.wide_registers && std::arch::is_x86_feature_detected!("avx2")
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            false
        }
    }

    /// `true` when Newton iterates on an exact tangent: the projected and fused
    /// assemblies, and the Gauss-point path with its Hessian table at order 3
    /// (`HessianTable::serves_newton`).
    pub fn exact_tangent(&self) -> bool {
        self.assembly() != Assembly::GaussPoints || self.hessian_serves_newton()
    }

    /// The inertia forces of the elastic coordinates and the hub row under the base
    /// motion `base` at `(q, q̇, q̈)` (elastic coordinates), by the link's assembly: for
    /// comparing the assemblies under any base motion.
    pub fn inertia_under(
        &self,
        base: &BaseMotion,
        q: &[f64],
        v: &[f64],
        a: &[f64],
    ) -> (DVector<f64>, f64, Energies) {
        match self.assembly() {
            Assembly::GaussPoints | Assembly::Fused => self.gauss_inertia(base, q, v, a),
            Assembly::Projected => {
                let mut forces = DVector::zeros(self.n);
                let mut sums = self.projected_all_rows(0.0, base, (q, v, a), forces.as_mut_slice());
                sums.energies.strain = self.strain_energy(q);
                (forces, sums.hub_row, sums.energies)
            }
        }
    }

    /// `U = ½ qᵀ K q` of the elastic coordinates.
    pub(crate) fn strain_energy(&self, q: &[f64]) -> f64 {
        let mut u = 0.0;
        for i in 0..self.n {
            for k in 0..self.n {
                u += q[i] * self.stiffness[(i, k)] * q[k];
            }
        }
        0.5 * u
    }

    /// Scales the loads by `λ` from now on (continuation in the load factor, for the
    /// static equilibrium): the tip load, gravity and the hub's angular acceleration by
    /// `λ`, its rate by `√λ` (so the centrifugal load by `λ`); `1` restores the scene's
    /// loads.
    pub fn set_load_factor(&mut self, factor: f64) {
        self.load_factor = factor;
        self.last_evaluation.get_mut().valid = false;
    }

    /// The exact iteration matrix `S = ∂r/∂q̈ + c_v ∂r/∂q̇ + c_q ∂r/∂q` on every assembly
    /// (on the Gauss-point path from the Hessian table at orders 3 to 6, made on first
    /// use, else polarised; whatever Newton uses in time).
    #[allow(clippy::too_many_arguments)]
    pub fn exact_iteration_matrix(
        &mut self,
        t: f64,
        q: &DVector<f64>,
        v: &DVector<f64>,
        a: &DVector<f64>,
        coefficient_q: f64,
        coefficient_v: f64,
        out: &mut DMatrix<f64>,
    ) {
        out.fill(0.0);
        if self.projected.is_some() {
            self.projected_iteration_matrix(t, q, v, a, coefficient_q, coefficient_v, out, None);
        } else {
            self.tabulated_exact_tangent();
            self.exact_gauss_iteration_matrix(t, q, v, a, coefficient_q, coefficient_v, out);
        }
    }

    /// Replaces a prescribed hub's motion (`Err` for a torque-driven hub, whose angle is a
    /// coordinate): e.g. each rate of a sweep of the modes about a spinning state.
    pub fn set_hub_motion(
        &mut self,
        motion: crate::simulator::motion::Prescribed,
    ) -> Result<(), String> {
        if self.torque_driven() {
            return Err("the hub is torque-driven: its motion is not prescribed".into());
        }
        self.hub = HubDrive::Prescribed(motion);
        self.hub_cache.set(None);
        self.last_evaluation.get_mut().valid = false;
        Ok(())
    }

    /// The load factor `λ` ([`FlexibleLink::set_load_factor`]).
    pub fn load_factor(&self) -> f64 {
        self.load_factor
    }

    /// Number of second-order coordinates: the elastic ones, plus the hub angle (last)
    /// when the hub is torque-driven.
    pub fn dimension(&self) -> usize {
        self.n + usize::from(self.torque_driven())
    }

    /// The order `m` of the link's rotation series.
    pub fn kinematics_order(&self) -> usize {
        self.kinematics.order()
    }

    /// Whether the link bends in its `e1, e2` plane only (no torsion, no bending_y):
    /// its tip's joint frame then turns about `e3` only.
    pub fn bends_in_plane(&self) -> bool {
        self.in_plane
    }

    /// The number of elastic coordinates.
    pub fn elastic_coordinates(&self) -> usize {
        self.n
    }

    /// `true` when the hub angle is a coordinate.
    pub fn torque_driven(&self) -> bool {
        matches!(self.hub, HubDrive::Torque { .. })
    }

    /// Beam length `L`, m.
    pub fn length(&self) -> f64 {
        self.length
    }

    /// The constant stiffness matrix `K` of the elastic coordinates.
    pub fn stiffness(&self) -> &DMatrix<f64> {
        &self.stiffness
    }

    /// The Gauss rule on `[0, 1]` used for the spatial integrals.
    pub fn gauss_rule(&self) -> &[(f64, f64)] {
        &self.gauss
    }

    /// Initial `(q, q̇)` from the link's initial shape (hub angle 0, at rest).
    pub fn initial_state(&self) -> (DVector<f64>, DVector<f64>) {
        let mut q = DVector::zeros(self.dimension());
        q.rows_mut(0, self.n).copy_from_slice(&self.initial_q);
        (q, DVector::zeros(self.dimension()))
    }

    /// The hub angle, rate and acceleration at `t` for the state `(q, v, a)`.
    fn hub_state(
        &self,
        t: f64,
        q: &DVector<f64>,
        v: &DVector<f64>,
        a: &DVector<f64>,
    ) -> (f64, f64, f64) {
        match &self.hub {
            HubDrive::Prescribed(p) => match self.hub_cache.get() {
                Some((cached, state)) if cached.to_bits() == t.to_bits() => state,
                _ => {
                    let s = p.state(t);
                    let state = (s.angle, s.rate, s.acceleration);
                    self.hub_cache.set(Some((t, state)));
                    state
                }
            },
            HubDrive::Torque { .. } => (q[self.n], v[self.n], a[self.n]),
        }
    }

    /// The base motion of this hub: rotation about `e3` by `θ(t)`, origin fixed (with the
    /// load factor's scaling of gravity and of the rate).
    fn hub_kinematics(&self, angle: f64, rate: f64, acceleration: f64) -> BaseMotion {
        let factor = self.load_factor;
        let (rate, acceleration, gravity) = if factor == 1.0 {
            (rate, acceleration, self.gravity)
        } else {
            (
                rate * factor.sqrt(),
                acceleration * factor,
                self.gravity.map(|g| g * factor),
            )
        };
        let gravity_body = match gravity {
            // g_b = R_z(θ)ᵀ g.
            Some(g) => {
                let (s, c) = angle.sin_cos();
                Vector3::new(c * g.x + s * g.y, -s * g.x + c * g.y, g.z)
            }
            None => Vector3::zeros(),
        };
        BaseMotion {
            omega: Vector3::new(0.0, 0.0, rate),
            alpha: Vector3::new(0.0, 0.0, acceleration),
            origin_acceleration: Vector3::zeros(),
            gravity: gravity_body,
        }
    }
}

/// The fraction of Newton's tolerance a link's iterate must reach when the step runs on
/// the last step's (Broyden-updated) matrix. On a fresh exact tangent the accepted iterate
/// lands far below the tolerance (`arm_payload_gravity`: relative residuals 4e-4, 5e-8,
/// 1e-13 in a step); on a kept matrix, which converges linearly, just below it. Against
/// the original Gauss-point assembly (`bf3d563`), the arm's `series.csv` then moves by
/// 9.7e-6 of a column's largest value at the full tolerance, by 1.2e-6 at a tenth, by
/// 4.2e-7 at a thirtieth; with a fresh tangent every step, by 3.4e-7
/// (docs/BENCHMARKS.md).
pub const KEPT_MATRIX_TOLERANCE: f64 = 1.0 / 30.0;

impl SecondOrderSystem for FlexibleLink {
    fn dimension(&self) -> usize {
        FlexibleLink::dimension(self)
    }

    /// The largest of the inertia rows (each group's, on the projected path), the tip
    /// load's, the elastic forces `K (q + c q̇)` and the hub's terms.
    fn largest_residual_term(&self) -> f64 {
        self.largest_term.get()
    }

    /// On the fused assembly, the exact tangent's station work over the residual's
    /// (`FlexibleLink::fused_tangent_cost`), on the Gauss-point path with the Hessian
    /// table its estimate (`HessianTable::tangent_cost`), on the projected path the equations' own
    /// (`ProjectedEquations::tangent_cost`: the interpreted tables' operation ratio; `1`
    /// for generated code, where the tangent costs no more than the extra corrections a
    /// kept matrix needs: the same time, measured, docs/BENCHMARKS.md), so that Newton may start a step on the last
    /// step's matrix where that is cheaper; else `1` (a fresh matrix every step).
    fn iteration_matrix_cost(&self) -> f64 {
        match self.assembly() {
            Assembly::Fused if self.keep_matrices => self.fused_tangent_cost(),
            Assembly::Projected if self.keep_matrices => self
                .kinematics
                .projected()
                .map_or(1.0, |equations| equations.tangent_cost()),
            Assembly::GaussPoints if self.keep_matrices && self.hessian_serves_newton() => self
                .hessian
                .as_ref()
                .map_or(1.0, hessian::HessianTable::tangent_cost),
            _ => 1.0,
        }
    }

    /// [`KEPT_MATRIX_TOLERANCE`]: an iterate a kept matrix converged to (linearly) is
    /// accepted only as far under the tolerance as a fresh exact tangent's (quadratically)
    /// typically lands.
    fn kept_matrix_tolerance(&self) -> f64 {
        KEPT_MATRIX_TOLERANCE
    }

    /// `r = inertia forces + K q + c K q̇ − Q_ext` (and, with a torque-driven hub,
    /// `I_h θ̈ + hub inertia − τ(t)`).
    fn residual(
        &mut self,
        t: f64,
        q: &DVector<f64>,
        v: &DVector<f64>,
        a: &DVector<f64>,
        out: &mut DVector<f64>,
    ) {
        let n = self.n;
        self.largest_term.set(0.0);
        if self.projected.is_some() {
            let (angle, rate, acceleration) = self.hub_state(t, q, v, a);
            let base = self.hub_kinematics(angle, rate, acceleration);
            let (qe, ve, ae) = (&q.as_slice()[..n], &v.as_slice()[..n], &a.as_slice()[..n]);
            let sums =
                self.projected_all_rows(t, &base, (qe, ve, ae), &mut out.as_mut_slice()[..n]);
            self.note_terms(sums.largest_term);
            self.last_evaluation.get_mut().remember(
                t,
                (q.as_slice(), v.as_slice(), a.as_slice()),
                sums.hub_row,
                sums.energies,
            );
            if self.torque_driven() {
                out[n] = sums.hub_row;
            }
            self.add_elastic_and_hub(t, qe, ve, acceleration, out);
            return;
        }
        let (angle, rate, acceleration) = self.hub_state(t, q, v, a);
        let base = self.hub_kinematics(angle, rate, acceleration);
        let (qe, ve, ae) = (&q.as_slice()[..n], &v.as_slice()[..n], &a.as_slice()[..n]);
        let (hub_row, energies) =
            self.gauss_inertia_into(&base, qe, ve, ae, &mut out.as_mut_slice()[..n]);
        self.note_terms(norm_inf(&out.as_slice()[..n]).max(hub_row.abs()));
        self.last_evaluation.get_mut().remember(
            t,
            (q.as_slice(), v.as_slice(), a.as_slice()),
            hub_row,
            energies,
        );
        if self.torque_driven() {
            out[n] = hub_row;
        }
        self.subtract_tip_load(t, qe, &mut out.as_mut_slice()[..n]);
        self.add_elastic_and_hub(t, qe, ve, acceleration, out);
    }

    /// The exact tangent of the projected path, else
    /// [`FlexibleLink::generated_iteration_matrix`].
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
        if self.projected.is_some() {
            self.projected_iteration_matrix(t, q, v, a, coefficient_q, coefficient_v, out, None);
        } else if self.taylor.is_some() || self.hessian_serves_newton() {
            self.exact_gauss_iteration_matrix(t, q, v, a, coefficient_q, coefficient_v, out);
        } else {
            self.generated_iteration_matrix(t, q, v, a, coefficient_q, coefficient_v, out);
        }
    }

    /// Where the approximate matrix does not contract: the exact tangent from the Hessian
    /// table where the link has one, else central differences of the residual.
    fn refined_iteration_matrix(
        &mut self,
        t: f64,
        q: &DVector<f64>,
        v: &DVector<f64>,
        a: &DVector<f64>,
        coefficient_q: f64,
        coefficient_v: f64,
        out: &mut DMatrix<f64>,
    ) {
        if self.tabulated_exact_tangent() {
            self.exact_gauss_iteration_matrix(t, q, v, a, coefficient_q, coefficient_v, out);
        } else {
            crate::simulator::integrator::finite_difference_iteration_matrix(
                self,
                t,
                q,
                v,
                a,
                coefficient_q,
                coefficient_v,
                out,
            );
        }
    }

    /// On the projected path both from one evaluation of the rows and their derivatives.
    fn residual_and_iteration_matrix(
        &mut self,
        t: f64,
        q: &DVector<f64>,
        v: &DVector<f64>,
        a: &DVector<f64>,
        coefficient_q: f64,
        coefficient_v: f64,
        residual: &mut DVector<f64>,
        matrix: &mut DMatrix<f64>,
    ) {
        if self.projected.is_some() {
            self.largest_term.set(0.0);
            self.projected_iteration_matrix(
                t,
                q,
                v,
                a,
                coefficient_q,
                coefficient_v,
                matrix,
                Some(residual),
            );
        } else {
            self.residual(t, q, v, a, residual);
            self.iteration_matrix(t, q, v, a, coefficient_q, coefficient_v, matrix);
        }
    }
}
