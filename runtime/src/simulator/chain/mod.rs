//! A chain of links: link `k`'s base frame is carried by the deformed tip section of
//! link `k − 1` through a revolute joint about that section's `e3` (THEORY.md, "Chains of
//! links"; docs/DYNAMICS.md, "Chains").
//!
//! Link `k`'s frame `C_k` (inertial components of its axes) is `C_{k−1} Q_{k−1} R₃(ϑ_k)`:
//! `Q_{k−1}` the joint frame of link `k − 1`'s tip, the polar factor of its truncated
//! `R_ek(1)` ([`TipMotion`]), and `ϑ_k = β_k + θ_k` the joint's rest angle plus its motion;
//! the first joint turns about the inertial `Z` (`C_1 = R₃(ϑ_1)`). Its origin is the
//! previous tip, `o_k = o_{k−1} + C_{k−1} p_{k−1}`. Its base motion — `ω`, `α` (body
//! components), `a₀ = C_kᵀ ö_k`, gravity `C_kᵀ g` — follows from the links before it
//! (`w`, `ẇ` the tip frame's angular velocity and acceleration relative to link `k − 1`,
//! in the tip frame; `ω_T = Qᵀ ω_{k−1} + w`):
//!
//! ```text
//! ω_k = R₃ᵀ ω_T + ϑ̇ e3,
//! α_k = R₃ᵀ (Qᵀ α_{k−1} − w × Qᵀ ω_{k−1} + Σ_i w_{,i} q̈_i + ẇ|_{q̈=0}) − ϑ̇ e3 × R₃ᵀ ω_T + ϑ̈ e3,
//! C_{k−1}ᵀ ö_k = [a₀ + α × p + ω × (ω × p) + 2 ω × ṗ + Σ_i p_{,i} q̈_i + D²p[q̇, q̇]]_{k−1},
//! ```
//!
//! linear in the accelerations of the links before it: the coupled mass matrix. Each link's
//! inertia pass under its base motion gives its elastic inertia forces and its root sums
//! ([`RootSums`]): the force `F = Σ m (A − g)` and the moment `M` about its origin of its
//! inertia less gravity. A backward pass adds to them those of the links beyond, turned
//! into the link's frame (`J = Q R₃(ϑ)`, `F = J F'`, `M = J M'`) and moved to its origin
//! (`M += p × F`), which load the link's tip: the virtual power of the distal links'
//! inertia along a coordinate of link `k` is `p_{,i} · F + (Q w_{,i}) · M` (Kane's form,
//! with `∂ȯ_{k+1}/∂q̇_i = C_k p_{,i}` and the tip frame's angular velocity `Q w_{,i}` per
//! unit `q̇_i`). A torque-driven joint's row is the moment about its axis of everything
//! beyond it, plus its rotor's `I α₃`, less the applied torque (whose reaction on the
//! previous link's tip does no work along the relative angle).
//!
//! A planar chain (no link with torsion or bending_y) has `Q = R₃(φ)` and `ω ∥ α ∥ e3`
//! throughout; its links' projected rows serve (they sum the moment about `e3` only). A
//! link after one that bends out of plane or twists has a general base motion: its model
//! is of the general base class and its inertia comes from the Gauss-point pass, which
//! sums all three components of the moment.
//!
//! Coordinates: the elastic coordinates of links 1…n (each field-major), then the angles
//! of torque-driven joints in link order. The iteration matrix is the exact tangent
//! (chain/tangent.rs); forward differences of the residual remain for comparison
//! ([`Chain::use_forward_differences`]).

use std::cell::RefCell;

mod linear;
mod run;
mod tangent;

pub use linear::{ChainEquilibrium, ChainLinear, Inputs};
pub use run::{ChainRun, ChainSample, LinkSample, simulate};

use nalgebra::{DMatrix, DVector, Matrix3, Vector3};

use super::dynamics::{Energies, FlexibleLink, TipMotion};
use super::integrator::{SecondOrderSystem, difference_step, norm_inf};
use super::motion::BaseMotion;
use super::{HubDrive, TipLoad, TipMass};

/// The sums of a link's inertia pass a chain needs, in the link's base frame, about its
/// origin; velocities and accelerations are inertial, the origin's velocity left out of
/// the momenta (the chain adds it).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RootSums {
    /// `m`, kg.
    pub mass: f64,
    /// `Σ m p`, kg m.
    pub first_moment: Vector3<f64>,
    /// `Σ m (ω × p + ṗ)`, kg m/s.
    pub momentum: Vector3<f64>,
    /// `Σ m p × (ω × p + ṗ)` and the sections' `R J ω_s`, kg m²/s.
    pub angular_momentum: Vector3<f64>,
    /// `Σ m (A − g)`, N.
    pub force: Vector3<f64>,
    /// `Σ m p × (A − g)` and the sections' `d/dt (R J ω_s)`, N m.
    pub moment: Vector3<f64>,
}

/// A rigid link: a uniform rod from `radius` to `radius + length` along `e1`, with rotary
/// inertia `ρI` per length about its axes, and an optional payload at its tip.
#[derive(Clone, Debug, PartialEq)]
pub struct RigidLink {
    /// Length `L`, m.
    pub length: f64,
    /// Mass per length `ρA`, kg/m.
    pub rho_a: f64,
    /// Rotary inertia per length about `e1`, `e2`, `e3`, kg m.
    pub rho_i: [f64; 3],
    /// Offset of the root from the joint axis along `e1`, m.
    pub radius: f64,
    /// A rigid mass at the tip.
    pub payload: Option<TipMass>,
}

impl RigidLink {
    /// Mass `m`, first moment `s` along `e1` and the inertia tensor `I_O` about the joint
    /// point (body axes, diagonal): `ρA L`, `ρA ((r + L)² − r²)/2`,
    /// `ρI L + ρA ((r + L)³ − r³)/3 diag(0, 1, 1)`, plus the payload's `m_p`,
    /// `m_p (r + L)`, `I_p + m_p (r + L)² diag(0, 1, 1)`.
    fn inertia(&self) -> (f64, f64, Vector3<f64>) {
        let (r, l, rho) = (self.radius, self.length, self.rho_a);
        let tip = r + l;
        let mut mass = rho * l;
        let mut first = 0.5 * rho * (tip * tip - r * r);
        let axial = rho * (tip.powi(3) - r.powi(3)) / 3.0;
        let mut moment = Vector3::from(self.rho_i) * l + Vector3::new(0.0, axial, axial);
        if let Some(p) = &self.payload {
            mass += p.mass;
            first += p.mass * tip;
            let arm = p.mass * tip * tip;
            moment += Vector3::from(p.inertia) + Vector3::new(0.0, arm, arm);
        }
        (mass, first, moment)
    }

    /// The root sums and energies under the base motion `base`: with `S = s e1` and
    /// `I_O` ([`RigidLink::inertia`]), `F = m (a₀ − g) + α × S + ω × (ω × S)`,
    /// `M = S × (a₀ − g) + I_O α + ω × I_O ω`, `H = I_O ω`, `T = ½ ω · I_O ω`.
    fn sums(&self, base: &BaseMotion) -> (RootSums, Energies) {
        let (mass, first, inertia) = self.inertia();
        let s = Vector3::new(first, 0.0, 0.0);
        let (omega, alpha) = (base.omega, base.alpha);
        let linear = base.origin_acceleration - base.gravity;
        let angular_momentum = inertia.component_mul(&omega);
        let sums = RootSums {
            mass,
            first_moment: s,
            momentum: omega.cross(&s),
            angular_momentum,
            force: mass * linear + alpha.cross(&s) + omega.cross(&omega.cross(&s)),
            moment: s.cross(&linear)
                + inertia.component_mul(&alpha)
                + omega.cross(&angular_momentum),
        };
        let energies = Energies {
            kinetic: 0.5 * omega.dot(&angular_momentum),
            strain: 0.0,
            potential: -base.gravity.dot(&s),
        };
        (sums, energies)
    }

    fn tip(&self) -> Vector3<f64> {
        Vector3::new(self.radius + self.length, 0.0, 0.0)
    }
}

/// A link's body.
pub enum Body {
    /// A flexible link (its hub drive and gravity unused: the chain supplies its base
    /// motion; a tip load is used on the last link only).
    Flexible(Box<FlexibleLink>),
    /// A rigid link.
    Rigid(RigidLink),
}

/// One link of a chain with the joint that carries it.
pub struct Member {
    /// Names the link in messages and outputs.
    pub name: String,
    /// The link.
    pub body: Body,
    /// The joint's rest angle `β`, rad.
    pub rest_angle: f64,
    /// How the joint turns (relative to the previous tip section, or the inertial frame
    /// for the first joint): prescribed, or by a torque (its angle a coordinate; the
    /// rotor's inertia turns with this link).
    pub drive: HubDrive,
    /// Whether gravity acts on this link.
    pub gravity: bool,
}

impl Member {
    fn elastic_coordinates(&self) -> usize {
        match &self.body {
            Body::Flexible(link) => link.elastic_coordinates(),
            Body::Rigid(_) => 0,
        }
    }
}

/// What the chain computes of one link at a state.
#[derive(Clone, Debug)]
pub struct LinkState {
    /// The joint's angle `β + θ`, rate and acceleration.
    pub joint: (f64, f64, f64),
    /// `C`: the link frame's axes in inertial components.
    pub frame: Matrix3<f64>,
    /// `J = C_{k−1}ᵀ C_k = Q_{k−1} R₃(ϑ_k)`: the link's frame in its predecessor's (the
    /// first link's: `C_1`).
    pub relative: Matrix3<f64>,
    /// `ω`, `α`: the frame's angular velocity and acceleration, body components.
    pub omega: Vector3<f64>,
    /// See `omega`.
    pub alpha: Vector3<f64>,
    /// Origin, its velocity and acceleration, inertial, m.
    pub origin: [Vector3<f64>; 3],
    /// The tip's motion (body components; at rest for a rigid link).
    pub tip: TipMotion,
    /// The link's own root sums.
    pub sums: RootSums,
    /// The link's energies (kinetic and potential relative to its frame's origin).
    pub energies: Energies,
    /// The moment about the joint axis of this link and those beyond: a prescribed
    /// joint's driving torque, or a torque-driven joint's applied torque at a solution.
    pub joint_torque: f64,
}

impl Default for LinkState {
    fn default() -> LinkState {
        LinkState {
            joint: (0.0, 0.0, 0.0),
            frame: Matrix3::identity(),
            relative: Matrix3::identity(),
            omega: Vector3::zeros(),
            alpha: Vector3::zeros(),
            origin: [Vector3::zeros(); 3],
            tip: TipMotion::default(),
            sums: RootSums::default(),
            energies: Energies::default(),
            joint_torque: 0.0,
        }
    }
}

/// A chain's equations of motion (module docs).
pub struct Chain {
    members: Vec<Member>,
    gravity: Vector3<f64>,
    load: Option<TipLoad>,
    /// The first elastic coordinate of each link.
    offsets: Vec<usize>,
    /// The coordinate of each torque-driven joint's angle.
    joint_coordinates: Vec<Option<usize>>,
    n: usize,
    states: RefCell<Vec<LinkState>>,
    /// The point `states` were evaluated at (`Chain::states_at` reuses them there).
    evaluated: RefCell<EvaluatedAt>,
    /// The largest term the last residual summed (`largest_residual_term`).
    largest_term: std::cell::Cell<f64>,
    /// The load factor `λ` (`Chain::set_load_factor`).
    load_factor: f64,
    /// Newton's iteration matrix by forward differences instead of the exact tangent
    /// ([`Chain::use_forward_differences`]).
    forward_differences: bool,
}

/// The point of the last evaluation: `(t, q, q̇, q̈)`, bit for bit.
#[derive(Debug, Default)]
struct EvaluatedAt {
    t: f64,
    q: Vec<f64>,
    v: Vec<f64>,
    a: Vec<f64>,
    valid: bool,
}

impl EvaluatedAt {
    fn remember(&mut self, t: f64, q: &[f64], v: &[f64], a: &[f64]) {
        self.t = t;
        for (kept, x) in [(&mut self.q, q), (&mut self.v, v), (&mut self.a, a)] {
            kept.clear();
            kept.extend_from_slice(x);
        }
        self.valid = true;
    }

    fn is(&self, t: f64, q: &[f64], v: &[f64], a: &[f64]) -> bool {
        self.valid && self.t.to_bits() == t.to_bits() && self.q == q && self.v == v && self.a == a
    }
}

/// `R₃(angle)`.
fn about_e3(angle: f64) -> Matrix3<f64> {
    let (s, c) = angle.sin_cos();
    Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
}

impl Chain {
    /// The chain of `members` (base outwards) under inertial gravity `gravity`, with
    /// `load` at the last link's tip (dead: components in its joint frame; follower: in
    /// its tip section frame).
    ///
    /// Each flexible link's own tip load is replaced: the last link carries `load`, the
    /// others none.
    ///
    /// # Errors
    /// A one-line message when the chain is empty.
    pub fn new(
        mut members: Vec<Member>,
        gravity: Option<[f64; 3]>,
        load: Option<TipLoad>,
    ) -> Result<Chain, String> {
        if members.is_empty() {
            return Err("a chain needs at least one link".into());
        }
        let mut offsets = Vec::with_capacity(members.len());
        let mut n = 0;
        for member in &members {
            offsets.push(n);
            n += member.elastic_coordinates();
        }
        let mut joint_coordinates = Vec::with_capacity(members.len());
        for member in &members {
            joint_coordinates.push(match member.drive {
                HubDrive::Torque { .. } => {
                    n += 1;
                    Some(n - 1)
                }
                HubDrive::Prescribed(_) => None,
            });
        }
        let last = members.len() - 1;
        // After a link that bends out of plane or twists, the base motion is general and
        // every component of a link's moment counts: the Gauss-point pass (fused, or with
        // the Hessian table, where the order allows).
        let mut out_of_plane = false;
        for (k, member) in members.iter_mut().enumerate() {
            if let Body::Flexible(link) = &mut member.body {
                link.set_tip_load(if k == last { load } else { None });
                if out_of_plane && !link.use_fused() && !link.use_hessian_table() {
                    link.use_gauss_points();
                }
                out_of_plane |= !link.bends_in_plane();
            }
        }
        let states = RefCell::new(vec![LinkState::default(); members.len()]);
        Ok(Chain {
            members,
            gravity: gravity.map_or_else(Vector3::zeros, Vector3::from),
            load,
            offsets,
            joint_coordinates,
            n,
            states,
            evaluated: RefCell::new(EvaluatedAt::default()),
            load_factor: 1.0,
            largest_term: std::cell::Cell::new(0.0),
            forward_differences: false,
        })
    }

    /// Newton's iteration matrix by forward differences of the residual (`n + 1`
    /// residuals, relative accuracy about `1e-8`) when `on`, else (the default) the exact
    /// tangent (chain/tangent.rs): the comparison the tests and benchmarks make.
    pub fn use_forward_differences(&mut self, on: bool) {
        self.forward_differences = on;
    }

    /// The links, base outwards.
    pub fn members(&self) -> &[Member] {
        &self.members
    }

    /// Every flexible link's inertia rows and root sums from the Gauss-point pass from
    /// now on, projected equations or not (the reference the tests and benchmarks compare
    /// the projected rows with).
    pub fn use_gauss_points(&mut self) {
        for member in &mut self.members {
            if let Body::Flexible(link) = &mut member.body {
                link.use_gauss_points();
            }
        }
        self.forget_evaluation();
    }

    /// The first elastic coordinate of link `k` in the chain's coordinates.
    pub fn offset(&self, k: usize) -> usize {
        self.offsets[k]
    }

    /// The coordinate of joint `k`'s angle when it is torque-driven.
    pub fn joint_coordinate(&self, k: usize) -> Option<usize> {
        self.joint_coordinates[k]
    }

    /// The initial state: each flexible link's initial shape, joints at rest at angle 0
    /// (plus their rest angles).
    pub fn initial_state(&self) -> (DVector<f64>, DVector<f64>) {
        let mut q = DVector::zeros(self.n);
        for (member, &offset) in self.members.iter().zip(&self.offsets) {
            if let Body::Flexible(link) = &member.body {
                let (q0, _) = link.initial_state();
                let ne = link.elastic_coordinates();
                q.rows_mut(offset, ne).copy_from(&q0.rows(0, ne));
            }
        }
        (q, DVector::zeros(self.n))
    }

    /// The joint's angle `β + θ`, rate and acceleration at `t` for the state.
    fn joint_state(&self, k: usize, t: f64, q: &[f64], v: &[f64], a: &[f64]) -> (f64, f64, f64) {
        let member = &self.members[k];
        let (angle, rate, acceleration) = match (&member.drive, self.joint_coordinates[k]) {
            (HubDrive::Torque { .. }, Some(j)) => (q[j], v[j], a[j]),
            (HubDrive::Prescribed(p), _) => {
                let s = p.state(t);
                let factor = self.load_factor;
                if factor == 1.0 {
                    (s.angle, s.rate, s.acceleration)
                } else {
                    (s.angle, s.rate * factor.sqrt(), s.acceleration * factor)
                }
            }
            (HubDrive::Torque { .. }, None) => unreachable!("set in Chain::new"),
        };
        (member.rest_angle + angle, rate, acceleration)
    }

    /// Evaluates the residual (into `out`, when given) and every link's state (module
    /// docs).
    fn evaluate(&self, t: f64, q: &[f64], v: &[f64], a: &[f64], out: Option<&mut [f64]>) {
        let mut states = self.states.borrow_mut();
        let mut scratch;
        let out_rows: &mut [f64] = match out {
            Some(rows) => rows,
            None => {
                scratch = vec![0.0; self.n];
                &mut scratch
            }
        };
        out_rows.fill(0.0);
        // The largest term summed: inertia rows, elastic forces, loads, joint moments.
        let mut largest: f64 = 0.0;
        // Forward: base motions, inertia passes, tips.
        for k in 0..self.members.len() {
            let joint = self.joint_state(k, t, q, v, a);
            let turn = about_e3(joint.0);
            let e3 = Vector3::z();
            let (relative, frame, omega, alpha, origin) = if k == 0 {
                (
                    turn,
                    turn,
                    joint.1 * e3,
                    joint.2 * e3,
                    [Vector3::zeros(); 3],
                )
            } else {
                let prev = &states[k - 1];
                let tip = &prev.tip;
                let offset = self.offsets[k - 1];
                let ae = &a[offset..offset + tip.d_frame.len()];
                let mut frame_acceleration = tip.frame_convective;
                let mut relative_acceleration = tip.convective;
                for ((dw, dp), a) in tip.d_frame.iter().zip(&tip.d_position).zip(ae) {
                    frame_acceleration += dw * *a;
                    relative_acceleration += dp * *a;
                }
                let (omega, alpha) = (&prev.omega, &prev.alpha);
                let p = &tip.position;
                let acceleration = prev.frame.transpose() * prev.origin[2]
                    + alpha.cross(p)
                    + omega.cross(&omega.cross(p))
                    + 2.0 * omega.cross(&tip.velocity)
                    + relative_acceleration;
                // The tip frame's angular velocity and acceleration, its components.
                let omega_carried = tip.frame.transpose() * omega;
                let omega_tip = omega_carried + tip.frame_rate;
                let alpha_tip = tip.frame.transpose() * alpha
                    - tip.frame_rate.cross(&omega_carried)
                    + frame_acceleration;
                let omega_turned = turn.transpose() * omega_tip;
                let relative = tip.frame * turn;
                (
                    relative,
                    prev.frame * relative,
                    omega_turned + joint.1 * e3,
                    turn.transpose() * alpha_tip - joint.1 * e3.cross(&omega_turned) + joint.2 * e3,
                    [
                        prev.origin[0] + prev.frame * p,
                        prev.origin[1] + prev.frame * (omega.cross(p) + tip.velocity),
                        prev.frame * acceleration,
                    ],
                )
            };
            let base = self.base_motion(k, &frame, omega, alpha, &origin[2]);
            let state = &mut states[k];
            state.joint = joint;
            state.frame = frame;
            state.relative = relative;
            state.omega = omega;
            state.alpha = alpha;
            state.origin = origin;
            let range = self.coordinates(k);
            let own = (&q[range.clone()], &v[range.clone()], &a[range.clone()]);
            let (energies, terms) =
                self.link_pass(k, t, &base, own, &mut out_rows[range], &mut state.sums);
            largest = largest.max(terms);
            state.energies = energies;
            match &self.members[k].body {
                Body::Flexible(link) => link.tip_motion_into(own.0, own.1, &mut state.tip),
                Body::Rigid(rigid) => {
                    state.tip = TipMotion {
                        position: rigid.tip(),
                        rotation: nalgebra::Matrix3::identity(),
                        ..TipMotion::default()
                    };
                }
            }
        }
        // Backward: the loads of the links beyond on each tip, and the joint rows.
        let last = self.members.len() - 1;
        // The links beyond link k: their frame in link k's, force and moment about its tip.
        let mut beyond: Option<(Matrix3<f64>, Vector3<f64>, Vector3<f64>)> = None;
        for k in (0..=last).rev() {
            let state = &mut states[k];
            let mut force = state.sums.force;
            let mut moment = state.sums.moment;
            let p = state.tip.position;
            if k == last
                && let Some((f, m)) = self.tip_load_body(t, &state.tip)
            {
                largest = largest.max(f.amax()).max(m.amax());
                force -= f;
                moment -= p.cross(&f) + m;
            }
            if let Some((relative, child_force, child_moment)) = beyond {
                // The links beyond, in this link's frame, about its tip.
                let turned = relative * child_force;
                let about_tip = relative * child_moment;
                if let Body::Flexible(_) = &self.members[k].body {
                    let offset = self.offsets[k];
                    // `(Q w_{,i}) · M = w_{,i} · (Qᵀ M)`.
                    let in_tip_frame = state.tip.frame.transpose() * about_tip;
                    for (i, (dp, dw)) in state
                        .tip
                        .d_position
                        .iter()
                        .zip(&state.tip.d_frame)
                        .enumerate()
                    {
                        out_rows[offset + i] += dp.dot(&turned) + dw.dot(&in_tip_frame);
                    }
                }
                force += turned;
                moment += p.cross(&turned) + about_tip;
            }
            state.joint_torque = moment.z;
            if let (HubDrive::Torque { profile, .. }, Some(j)) =
                (&self.members[k].drive, self.joint_coordinates[k])
            {
                let torque = profile.torque(t);
                largest = largest.max(moment.z.abs()).max(torque.abs());
                out_rows[j] = moment.z - torque;
            }
            largest = largest.max(force.amax()).max(moment.amax());
            beyond = Some((state.relative, force, moment));
        }
        self.largest_term.set(largest);
        self.evaluated.borrow_mut().remember(t, q, v, a);
    }

    /// Link `k`'s elastic coordinates in the chain's.
    fn coordinates(&self, k: usize) -> std::ops::Range<usize> {
        let offset = self.offsets[k];
        offset..offset + self.members[k].elastic_coordinates()
    }

    /// Link `k`'s base motion from its frame `C`, `ω`, `α` and its origin's acceleration
    /// `ö`: `a₀ = Cᵀ ö`, gravity `Cᵀ λ g` where it acts on the link.
    fn base_motion(
        &self,
        k: usize,
        frame: &Matrix3<f64>,
        omega: Vector3<f64>,
        alpha: Vector3<f64>,
        origin_acceleration: &Vector3<f64>,
    ) -> BaseMotion {
        BaseMotion {
            omega,
            alpha,
            origin_acceleration: frame.transpose() * origin_acceleration,
            gravity: if self.members[k].gravity {
                frame.transpose() * (self.gravity * self.load_factor)
            } else {
                Vector3::zeros()
            },
        }
    }

    /// Link `k`'s own rows under `base` at its `(q, q̇, q̈)` — the inertia rows (the
    /// generated projected rows where the model has them, else the Gauss-point pass), the
    /// elastic forces and, on the last link, its tip load — into `rows`, and its root sums
    /// with a torque joint's rotor (`h = I ω₃ e3`, whose inertial rate is
    /// `I α₃ e3 + ω × h`) into `sums`; returns its energies and the largest term summed.
    pub(super) fn link_pass(
        &self,
        k: usize,
        t: f64,
        base: &BaseMotion,
        (qe, ve, ae): (&[f64], &[f64], &[f64]),
        rows: &mut [f64],
        sums: &mut RootSums,
    ) -> (Energies, f64) {
        let member = &self.members[k];
        let mut largest: f64 = 0.0;
        let mut energies = match &member.body {
            Body::Flexible(link) => {
                let energies = match link.projected_chain_into(base, (qe, ve, ae), rows, sums) {
                    Some(projected) => {
                        largest = projected.largest_term;
                        Energies {
                            strain: link.strain_energy(qe),
                            ..projected.energies
                        }
                    }
                    None => link.chain_inertia_into(base, qe, ve, ae, rows, sums).1,
                };
                largest = largest.max(norm_inf(rows));
                largest = largest.max(link.add_elastic_forces(qe, ve, rows));
                if k + 1 == self.members.len() {
                    link.subtract_tip_load(t, qe, rows);
                }
                energies
            }
            Body::Rigid(rigid) => {
                let (rigid_sums, energies) = rigid.sums(base);
                *sums = rigid_sums;
                energies
            }
        };
        if let HubDrive::Torque { inertia, .. } = member.drive {
            let e3 = Vector3::z();
            let h = inertia * base.omega.z * e3;
            sums.moment += inertia * base.alpha.z * e3 + base.omega.cross(&h);
            sums.angular_momentum += h;
            energies.kinetic += 0.5 * inertia * base.omega.z * base.omega.z;
        }
        (energies, largest)
    }

    /// Forgets the last evaluation's point (the chain's drives, loads or load factor
    /// changed).
    fn forget_evaluation(&mut self) {
        self.evaluated.get_mut().valid = false;
    }

    /// `f` of every link's state at `(t, q, q̇, q̈)`: the last evaluation's when it was at
    /// that point (a step's last residual, at the state it ended on), else a new one.
    pub fn with_states<R>(
        &self,
        t: f64,
        (q, v, a): (&[f64], &[f64], &[f64]),
        f: impl FnOnce(&[LinkState]) -> R,
    ) -> R {
        if !self.evaluated.borrow().is(t, q, v, a) {
            self.evaluate(t, q, v, a, None);
        }
        f(&self.states.borrow())
    }

    /// The tip load of the last link at `t` in its body frame.
    fn tip_load_body(&self, t: f64, tip: &TipMotion) -> Option<(Vector3<f64>, Vector3<f64>)> {
        match &self.members.last()?.body {
            Body::Flexible(link) => link.tip_load_body(t, &tip.rotation),
            Body::Rigid(_) => {
                let load = self.load.as_ref()?;
                let factor = load.profile.factor(t) * self.load_factor;
                (factor != 0.0).then(|| {
                    (
                        Vector3::from(load.force) * factor,
                        Vector3::from(load.moment) * factor,
                    )
                })
            }
        }
    }

    /// Every link's state at `(t, q, q̇, q̈)` (module docs).
    pub fn link_states(
        &self,
        t: f64,
        q: &DVector<f64>,
        v: &DVector<f64>,
        a: &DVector<f64>,
    ) -> Vec<LinkState> {
        self.with_states(
            t,
            (q.as_slice(), v.as_slice(), a.as_slice()),
            <[LinkState]>::to_vec,
        )
    }

    /// Kinetic, strain and gravitational energy of the chain at `(t, q, q̇)`: each link's
    /// `T_rel + v₀ · P + ½ m |v₀|²` (`v₀` its origin's velocity, `P` its momentum
    /// relative to it), `U`, and `V_rel − m g · o`.
    pub fn energies(&self, t: f64, q: &DVector<f64>, v: &DVector<f64>) -> Energies {
        let a = DVector::zeros(self.n);
        self.energies_of(&self.link_states(t, q, v, &a))
    }

    /// [`Chain::energies`] of the link states of one evaluation (they do not depend on
    /// `q̈`).
    pub fn energies_of(&self, states: &[LinkState]) -> Energies {
        let mut total = Energies::default();
        for (state, member) in states.iter().zip(&self.members) {
            let v0 = state.frame.transpose() * state.origin[1];
            let sums = &state.sums;
            total.kinetic += state.energies.kinetic
                + v0.dot(&sums.momentum)
                + 0.5 * sums.mass * v0.norm_squared();
            total.strain += state.energies.strain;
            total.potential += state.energies.potential;
            if member.gravity {
                total.potential -= sums.mass * self.gravity.dot(&state.origin[0]);
            }
        }
        total
    }

    /// The angular momentum about the inertial `Z` axis through the origin at `(t, q, q̇)`:
    /// `Σ [o × (m ȯ + C P) + C S × ȯ + C H_rel]_z` per link.
    pub fn angular_momentum(&self, t: f64, q: &DVector<f64>, v: &DVector<f64>) -> f64 {
        let a = DVector::zeros(self.n);
        let states = self.link_states(t, q, v, &a);
        states
            .iter()
            .map(|state| {
                let (o, o_dot) = (&state.origin[0], &state.origin[1]);
                let sums = &state.sums;
                let c = &state.frame;
                let momentum = sums.mass * o_dot + c * sums.momentum;
                (o.cross(&momentum)
                    + (c * sums.first_moment).cross(o_dot)
                    + c * sums.angular_momentum)
                    .z
            })
            .sum()
    }

    /// Each link's deformed centre line at `(t, q)`, inertial, at `points + 1` equally
    /// spaced `ξ` from the root to the tip (a rigid link: its two ends).
    pub fn centre_lines(&self, t: f64, q: &DVector<f64>, points: usize) -> Vec<Vec<Vector3<f64>>> {
        let zero = DVector::zeros(self.n);
        let states = self.link_states(t, q, &zero, &zero);
        states
            .iter()
            .zip(&self.members)
            .enumerate()
            .map(|(k, (state, member))| {
                let place = |p: Vector3<f64>| state.origin[0] + state.frame * p;
                match &member.body {
                    Body::Flexible(link) => {
                        let offset = self.offsets[k];
                        let qe = &q.as_slice()[offset..offset + link.elastic_coordinates()];
                        (0..=points.max(1))
                            .map(|i| {
                                place(link.centre_line_at(i as f64 / points.max(1) as f64, qe))
                            })
                            .collect()
                    }
                    Body::Rigid(rigid) => vec![
                        place(Vector3::new(rigid.radius, 0.0, 0.0)),
                        place(rigid.tip()),
                    ],
                }
            })
            .collect()
    }

    /// The inertial position of the last link's tip at the state of `states`.
    pub fn end_point(states: &[LinkState]) -> Vector3<f64> {
        let last = states.last().expect("a chain has links");
        last.origin[0] + last.frame * last.tip.position
    }
}

impl Chain {
    /// The residual `r` at `(t, q, q̇, q̈)` and the iteration matrix by forward
    /// differences along the integrator's update, `n + 1` residuals:
    ///
    /// ```text
    /// S e_j ≈ [r(q + c_q ε e_j, q̇ + c_v ε e_j, q̈ + ε e_j) − r(q, q̇, q̈)] / ε,
    /// ```
    ///
    /// `ε = √ε_mach max(1, |q̈_j|, |q̇_j|/c_v, |q_j|/c_q)` (terms with a zero coefficient left
    /// out): relative accuracy about `1e-8`, exact to round-off along `q̈` (`r` is affine
    /// in it). The residual at the point is evaluated last, so the chain's link states
    /// are the point's.
    fn forward_differences(
        &mut self,
        t: f64,
        (q, v, a): (&DVector<f64>, &DVector<f64>, &DVector<f64>),
        coefficient_q: f64,
        coefficient_v: f64,
        residual: &mut DVector<f64>,
        out: &mut DMatrix<f64>,
    ) {
        let n = self.n;
        let (mut qp, mut vp, mut ap) = (q.clone(), v.clone(), a.clone());
        let relative = f64::EPSILON.sqrt();
        let mut steps = vec![0.0; n];
        for (j, step) in steps.iter_mut().enumerate() {
            let e = difference_step(relative, (q[j], v[j], a[j]), coefficient_q, coefficient_v);
            qp[j] = q[j] + coefficient_q * e;
            vp[j] = v[j] + coefficient_v * e;
            ap[j] = a[j] + e;
            // The step actually taken along q̈ (round-off in a + e).
            *step = ap[j] - a[j];
            let column = &mut out.as_mut_slice()[j * n..(j + 1) * n];
            self.evaluate(t, qp.as_slice(), vp.as_slice(), ap.as_slice(), Some(column));
            qp[j] = q[j];
            vp[j] = v[j];
            ap[j] = a[j];
        }
        self.evaluate(
            t,
            q.as_slice(),
            v.as_slice(),
            a.as_slice(),
            Some(residual.as_mut_slice()),
        );
        for (column, step) in out.as_mut_slice().chunks_exact_mut(n).zip(&steps) {
            for (s_ij, r_i) in column.iter_mut().zip(residual.iter()) {
                *s_ij = (*s_ij - r_i) / step;
            }
        }
    }
}

impl SecondOrderSystem for Chain {
    fn dimension(&self) -> usize {
        self.n
    }

    /// The largest term the last residual summed (the inertia rows, elastic forces, the
    /// links' root force and moment, joint moments and torques): where large terms cancel
    /// (at an equilibrium) the residual's round-off is relative to these.
    fn largest_residual_term(&self) -> f64 {
        self.largest_term.get()
    }

    /// The exact tangent's link passes over a residual's (chain/tangent.rs), or the forward
    /// differences' `n + 1` residuals.
    fn iteration_matrix_cost(&self) -> f64 {
        if self.forward_differences {
            (self.n + 1) as f64
        } else {
            self.tangent_cost()
        }
    }

    /// `S`, the exact tangent (or by forward differences), with the residual.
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
        let mut residual = DVector::zeros(self.n);
        self.residual_and_iteration_matrix(
            t,
            q,
            v,
            a,
            coefficient_q,
            coefficient_v,
            &mut residual,
            out,
        );
    }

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
        if self.forward_differences {
            self.forward_differences(t, (q, v, a), coefficient_q, coefficient_v, residual, matrix);
        } else {
            let coefficients = (1.0, coefficient_v, coefficient_q);
            self.exact_tangent(t, (q, v, a), coefficients, residual, matrix);
        }
    }

    /// `r` of every coordinate (module docs).
    fn residual(
        &mut self,
        t: f64,
        q: &DVector<f64>,
        v: &DVector<f64>,
        a: &DVector<f64>,
        out: &mut DVector<f64>,
    ) {
        self.evaluate(
            t,
            q.as_slice(),
            v.as_slice(),
            a.as_slice(),
            Some(out.as_mut_slice()),
        );
    }
}
