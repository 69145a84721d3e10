//! The equations of motion from the generated projected equations
//! (`crate::ProjectedEquations`): each group's rows times its physical factor, the
//! constant stiffness, and the exact tangent from the rows' partial derivatives.
//!
//! With the variables `z = (q, q̇, q̈, ω, α, b, ρ, f, m)` of [`ProjectedVariables`]:
//!
//! ```text
//! r_i = Σ_g c_g P_{g,i}(z) + (K (q + c q̇))_i − Q_i(z),
//! ∂r/∂q̈ + c_v ∂r/∂q̇ + c_q ∂r/∂q = Σ_g c_g (∂P_g/∂q̈ + c_v ∂P_g/∂q̇ + c_q ∂P_g/∂q) + (c_q + c_v c) K − c_q ∂Q/∂q,
//! ```
//!
//! with `c_g = ρA L³` (beam translation), `m L²` (payload), `L ρI_c` (rotary inertia),
//! `I_c` (payload inertia). A torque-driven hub's angle enters through `ω₃ = θ̇`,
//! `α₃ = θ̈` and gravity in body components, `∂b/∂θ = (e3 × g_b)/L`.

use nalgebra::{DMatrix, DVector, Vector3};

use super::{Energies, FlexibleLink};
use crate::simulator::HubDrive;
use crate::simulator::motion::BaseMotion;
use crate::{GroupKind, ProjectedEquations, ProjectedVariables};

/// The buffers and factors of the projected path, set up once.
pub(super) struct ProjectedWork {
    variables: ProjectedVariables,
    /// Active groups: index, kind, factor `c_g`.
    groups: Vec<(usize, GroupKind, f64)>,
    /// First row of each active group.
    first_rows: Vec<usize>,
    z: Vec<f64>,
    values: Vec<f64>,
    jacobian: Vec<f64>,
}

impl ProjectedWork {
    /// The projected path for `link`'s data, if `equations` carry every group it needs.
    pub(super) fn new(
        equations: &dyn ProjectedEquations,
        link: &FlexibleLink,
    ) -> Option<ProjectedWork> {
        let layout = equations.layout();
        let l = link.length;
        let mut wanted = vec![(GroupKind::BeamTranslation, link.rho_a * l * l * l)];
        if let Some(inertia) = &link.rotary {
            for c in 0..3 {
                wanted.push((GroupKind::BeamRotary(c), l * inertia[(c, c)]));
            }
        }
        if let Some((mass, inertia)) = &link.payload {
            wanted.push((GroupKind::PayloadTranslation, mass * l * l));
            for c in 0..3 {
                wanted.push((GroupKind::PayloadRotary(c), inertia[(c, c)]));
            }
        }
        if let Some(load) = &link.load {
            let kind = if load.follower {
                GroupKind::FollowerLoad
            } else {
                GroupKind::DeadLoad
            };
            wanted.push((kind, -1.0));
        }
        let mut groups = Vec::new();
        let mut first_rows = Vec::new();
        for (kind, factor) in wanted {
            let index = layout.groups.iter().position(|g| g.kind == kind)?;
            if layout.groups[index].zero {
                continue;
            }
            groups.push((index, kind, factor));
            first_rows.push(layout.groups[index].first_row);
        }
        let variables = layout.variables;
        Some(ProjectedWork {
            variables,
            groups,
            first_rows,
            z: vec![0.0; variables.total()],
            values: vec![0.0; layout.rows],
            jacobian: vec![0.0; layout.jacobian_len()],
        })
    }

    fn is_load(kind: GroupKind) -> bool {
        matches!(kind, GroupKind::DeadLoad | GroupKind::FollowerLoad)
    }
}

/// What a projected evaluation returns besides the forces.
#[derive(Default)]
pub(crate) struct ProjectedSums {
    pub hub_row: f64,
    pub energies: Energies,
    /// The largest of the groups' force and hub rows, each times its factor.
    pub largest_term: f64,
}

impl FlexibleLink {
    /// Fills `z` for `(q, v, a)` of the elastic coordinates, the base motion and the tip
    /// load at `t`.
    fn fill_variables(
        &self,
        work: &mut ProjectedWork,
        t: f64,
        base: &BaseMotion,
        (q, v, a): (&[f64], &[f64], &[f64]),
    ) {
        let vars = work.variables;
        let z = &mut work.z;
        let n = self.n;
        z[..n].copy_from_slice(q);
        z[n..2 * n].copy_from_slice(v);
        z[2 * n..3 * n].copy_from_slice(a);
        let l = self.length;
        for j in 0..3 {
            if let Some(i) = vars.omega(j) {
                z[i] = base.omega[j];
            }
            if let Some(i) = vars.alpha(j) {
                z[i] = base.alpha[j];
            }
            z[vars.b(j)] = (base.origin_acceleration[j] - base.gravity[j]) / l;
        }
        z[vars.rho()] = self.radius / l;
        let (force, moment) = match &self.load {
            Some(load) => {
                let factor = load.profile.factor(t) * self.load_factor;
                (
                    Vector3::from(load.force) * (factor * l),
                    Vector3::from(load.moment) * factor,
                )
            }
            None => (Vector3::zeros(), Vector3::zeros()),
        };
        for j in 0..3 {
            z[vars.force(j)] = force[j];
            z[vars.moment(j)] = moment[j];
        }
    }

    /// The projected equations and their buffers, with `z` filled for `(q, v, a)`, `base`
    /// and the load at `t`.
    fn projected_work(
        &self,
        t: f64,
        base: &BaseMotion,
        state: (&[f64], &[f64], &[f64]),
    ) -> (
        &dyn ProjectedEquations,
        std::cell::RefMut<'_, ProjectedWork>,
    ) {
        let equations = self.kinematics.projected().expect("checked in new");
        let mut work = self
            .projected
            .as_ref()
            .expect("projected path")
            .borrow_mut();
        self.fill_variables(&mut work, t, base, state);
        (equations, work)
    }

    /// `Σ_g c_g P_g` into `forces` (elastic rows), with the hub row and the kinetic and
    /// potential energies, from each group's one program of all rows
    /// (`ProjectedEquations::all_rows`).
    pub(super) fn projected_all_rows(
        &self,
        t: f64,
        base: &BaseMotion,
        (q, v, a): (&[f64], &[f64], &[f64]),
        forces: &mut [f64],
    ) -> ProjectedSums {
        let (equations, mut work) = self.projected_work(t, base, (q, v, a));
        let work = &mut *work;
        let n = self.n;
        forces.fill(0.0);
        let mut sums = ProjectedSums::default();
        for (&(index, kind, factor), &first) in work.groups.iter().zip(&work.first_rows) {
            equations.all_rows(index, &work.z, &mut work.values);
            for (f, r) in forces.iter_mut().zip(&work.values[first..first + n]) {
                let term = factor * r;
                sums.largest_term = sums.largest_term.max(term.abs());
                *f += term;
            }
            if !ProjectedWork::is_load(kind) {
                let term = factor * work.values[first + n];
                sums.largest_term = sums.largest_term.max(term.abs());
                sums.hub_row += term;
                self.add_energy_rows(kind, factor, base, &work.values[first..], &mut sums);
            }
        }
        sums
    }

    /// The link's inertia rows and root sums under a chain's base motion `base`, from each
    /// inertia group's program of all rows and its root sums' program: `Σ_g c_g P_g` into `forces` (load groups
    /// left out: the chain subtracts the last link's tip load itself), and into `sums` the
    /// root force `Σ_g (c_g/L) ∫ Â`, the moment about `e3` (the hub rows), the first moment
    /// and momentum `(c_g/L) ∫ p̂`, `(c_g/L) ∫ (ω × p̂ + u̇)`, the angular momentum about
    /// `e3` (`c_g ∫ (p̂ × v̂)₃` and the sections' `c_g (Rᵀe3)_c ω_{s,c}`) and the mass (the
    /// moment's and angular momentum's `e1`, `e2` components left zero); with the kinetic
    /// and potential energies and the largest term: what a link needs whose predecessors
    /// are all planar (`Chain::new` takes the projected path away from the others). `None`
    /// without the projected path (the chain's Gauss-point pass, `chain_inertia_into`,
    /// serves).
    pub(crate) fn projected_chain_into(
        &self,
        base: &BaseMotion,
        (q, v, a): (&[f64], &[f64], &[f64]),
        forces: &mut [f64],
        sums: &mut crate::simulator::chain::RootSums,
    ) -> Option<ProjectedSums> {
        self.projected.as_ref()?;
        let (equations, mut work) = self.projected_work(0.0, base, (q, v, a));
        let work = &mut *work;
        let n = self.n;
        let l = self.length;
        forces.fill(0.0);
        *sums = crate::simulator::chain::RootSums::default();
        let mut out = ProjectedSums::default();
        for (&(index, kind, factor), &first) in work.groups.iter().zip(&work.first_rows) {
            if ProjectedWork::is_load(kind) {
                continue;
            }
            equations.all_rows(index, &work.z, &mut work.values);
            equations.root_sums(index, &work.z, &mut work.values);
            let rows = &work.values[first..];
            for (f, r) in forces.iter_mut().zip(&rows[..n]) {
                let term = factor * r;
                out.largest_term = out.largest_term.max(term.abs());
                *f += term;
            }
            let hub = factor * rows[n];
            out.largest_term = out.largest_term.max(hub.abs());
            out.hub_row += hub;
            self.add_energy_rows(kind, factor, base, rows, &mut out);
            let row3 = |k: usize| Vector3::new(rows[k], rows[k + 1], rows[k + 2]);
            match kind {
                GroupKind::BeamTranslation | GroupKind::PayloadTranslation => {
                    let per_length = factor / l;
                    sums.first_moment += per_length * row3(n + 2);
                    sums.force += per_length * row3(n + 5);
                    sums.momentum += per_length * row3(n + 8);
                    sums.angular_momentum.z += factor * rows[n + 11];
                    sums.mass += if kind == GroupKind::BeamTranslation {
                        self.rho_a * l
                    } else {
                        self.payload.as_ref().map_or(0.0, |(m, _)| *m)
                    };
                }
                _ => sums.angular_momentum.z += factor * rows[n + 2],
            }
        }
        sums.moment.z = out.hub_row;
        out.largest_term = out.largest_term.max(sums.force.amax());
        Some(out)
    }

    /// The partial derivatives of a chain link's projected rows (as
    /// [`FlexibleLink::projected_chain_into`] sums them: load groups left out) and of its
    /// hub row (the root moment about `e3`) by the differentiated variables `z` (`q`,
    /// `q̇`, `q̈`, the base motion's `ω`, `α`, `b`) at `(q, q̇, q̈)` under `base`, into
    /// `jacobian` (`(n + 1) × d`, row-major; the hub row last): from the generated
    /// `forces_tangent` and `hub_tangent` programs. `None` without the projected path.
    pub(crate) fn projected_chain_jacobian(
        &self,
        base: &BaseMotion,
        (q, v, a): (&[f64], &[f64], &[f64]),
        jacobian: &mut Vec<f64>,
    ) -> Option<ProjectedVariables> {
        self.projected.as_ref()?;
        let (equations, mut work) = self.projected_work(0.0, base, (q, v, a));
        let work = &mut *work;
        let vars = work.variables;
        let (n, d) = (self.n, vars.differentiated());
        jacobian.clear();
        jacobian.resize((n + 1) * d, 0.0);
        for (&(index, kind, factor), &first) in work.groups.iter().zip(&work.first_rows) {
            if ProjectedWork::is_load(kind) {
                continue;
            }
            equations.forces_tangent(index, &work.z, &mut work.values, &mut work.jacobian);
            equations.hub_tangent(index, &work.z, &mut work.values, &mut work.jacobian);
            let rows = &work.jacobian[first * d..(first + n + 1) * d];
            for (out, x) in jacobian.iter_mut().zip(rows) {
                *out += factor * x;
            }
        }
        Some(vars)
    }

    /// The root force `Σ_g (c_g/L) ∫ Â` of a chain link's projected path at `(q, q̇, q̈)`
    /// under `base` (the root-sums programs alone).
    pub(crate) fn projected_root_force(
        &self,
        base: &BaseMotion,
        (q, v, a): (&[f64], &[f64], &[f64]),
    ) -> Vector3<f64> {
        let (equations, mut work) = self.projected_work(0.0, base, (q, v, a));
        let work = &mut *work;
        let n = self.n;
        let mut force = Vector3::zeros();
        for (&(index, kind, factor), &first) in work.groups.iter().zip(&work.first_rows) {
            if matches!(
                kind,
                GroupKind::BeamTranslation | GroupKind::PayloadTranslation
            ) {
                equations.root_sums(index, &work.z, &mut work.values);
                let rows = &work.values[first + n + 5..first + n + 8];
                force += factor / self.length * Vector3::new(rows[0], rows[1], rows[2]);
            }
        }
        force
    }

    /// Adds a group's energy rows (`rows` from its first) times `factor` to `sums`.
    fn add_energy_rows(
        &self,
        kind: GroupKind,
        factor: f64,
        base: &BaseMotion,
        rows: &[f64],
        sums: &mut ProjectedSums,
    ) {
        let n = self.n;
        sums.energies.kinetic += factor * rows[n + 1];
        if matches!(
            kind,
            GroupKind::BeamTranslation | GroupKind::PayloadTranslation
        ) {
            let moment = Vector3::new(rows[n + 2], rows[n + 3], rows[n + 4]);
            sums.energies.potential -= factor / self.length * base.gravity.dot(&moment);
        }
    }

    /// The hub row when `hub` and the kinetic and potential energies when `energies`,
    /// each from its own program (a sample at a state no residual was evaluated at).
    pub(super) fn projected_sums(
        &self,
        t: f64,
        base: &BaseMotion,
        (q, v, a): (&[f64], &[f64], &[f64]),
        hub: bool,
        energies: bool,
    ) -> ProjectedSums {
        let (equations, mut work) = self.projected_work(t, base, (q, v, a));
        let work = &mut *work;
        let n = self.n;
        let mut sums = ProjectedSums::default();
        for (&(index, kind, factor), &first) in work.groups.iter().zip(&work.first_rows) {
            if ProjectedWork::is_load(kind) {
                continue;
            }
            if hub {
                equations.hub(index, &work.z, &mut work.values);
                sums.hub_row += factor * work.values[first + n];
            }
            if energies {
                equations.energies(index, &work.z, &mut work.values);
                self.add_energy_rows(kind, factor, base, &work.values[first..], &mut sums);
            }
        }
        sums
    }

    /// Adds `K (q + c q̇)` to the elastic rows and, with a torque-driven hub, completes
    /// its row, `Σ_g c_g P_{g,hub} + I_h θ̈ − τ(t)` (its sum already in `r[n]`).
    pub(super) fn add_elastic_and_hub(
        &self,
        t: f64,
        qe: &[f64],
        ve: &[f64],
        acceleration: f64,
        r: &mut DVector<f64>,
    ) {
        let n = self.n;
        let mut largest = self.add_elastic_forces(qe, ve, &mut r.as_mut_slice()[..n]);
        if let HubDrive::Torque { profile, inertia } = &self.hub {
            let (hub, torque) = (inertia * acceleration, profile.torque(t));
            let load = self.hub_load(t, qe, None);
            largest = largest.max(hub.abs()).max(torque.abs()).max(load.abs());
            r[n] += hub - torque - load;
        }
        self.note_terms(largest);
    }

    /// The exact iteration matrix of the projected path into `out` (zero-filled), and
    /// the residual into `residual` when given (from the same evaluation).
    #[allow(clippy::too_many_arguments)]
    pub(super) fn projected_iteration_matrix(
        &self,
        t: f64,
        q: &DVector<f64>,
        v: &DVector<f64>,
        a: &DVector<f64>,
        cq: f64,
        cv: f64,
        out: &mut DMatrix<f64>,
        mut residual: Option<&mut DVector<f64>>,
    ) {
        let n = self.n;
        let (angle, rate, acceleration) = self.hub_state(t, q, v, a);
        let base = self.hub_kinematics(angle, rate, acceleration);
        let (qe, ve, ae) = (&q.as_slice()[..n], &v.as_slice()[..n], &a.as_slice()[..n]);
        let (equations, mut work) = self.projected_work(t, &base, (qe, ve, ae));
        let work = &mut *work;
        let vars = work.variables;
        let d = vars.differentiated();
        let hub = self.torque_driven().then_some(n);
        let omega3 = vars.omega(2).expect("every class takes ω₃");
        let alpha3 = vars.alpha(2).expect("every class takes α₃");
        // ∂b/∂θ = (e3 × g_b)/L.
        let db = Vector3::z().cross(&base.gravity) / self.length;
        if let Some(r) = residual.as_deref_mut() {
            r.fill(0.0);
        }
        // `out` column-major on its slice: entry (i, j) at `j rows + i`.
        let out_rows = out.nrows();
        let out_slice = out.as_mut_slice();
        for (&(index, kind, factor), &first) in work.groups.iter().zip(&work.first_rows) {
            equations.forces_tangent(index, &work.z, &mut work.values, &mut work.jacobian);
            let load = ProjectedWork::is_load(kind);
            let rows = if load || hub.is_none() {
                n
            } else {
                equations.hub_tangent(index, &work.z, &mut work.values, &mut work.jacobian);
                n + 1
            };
            if let Some(r) = residual.as_deref_mut() {
                for i in 0..rows {
                    let term = factor * work.values[first + i];
                    self.note_terms(term.abs());
                    r[i] += term;
                }
            }
            for i in 0..rows {
                let jac = &work.jacobian[(first + i) * d..(first + i + 1) * d];
                // z = (q, q̇, q̈, …): the three blocks of n.
                let (by_q, rest) = jac[..3 * n].split_at(n);
                let (by_v, by_a) = rest.split_at(n);
                let row = out_slice[i..].iter_mut().step_by(out_rows);
                for (x, ((a, v), q)) in row.zip(by_a.iter().zip(by_v).zip(by_q)) {
                    *x += factor * (a + cv * v + cq * q);
                }
                if let Some(h) = hub {
                    let d_theta: f64 = (0..3).map(|l| jac[vars.b(l)] * db[l]).sum();
                    out_slice[h * out_rows + i] +=
                        factor * (jac[alpha3] + cv * jac[omega3] + cq * d_theta);
                }
            }
        }
        let elastic = cq + cv * self.damping;
        let columns = out.as_mut_slice().chunks_exact_mut(out_rows);
        for (column, stiffness) in columns.zip(self.stiffness.as_slice().chunks_exact(n)) {
            for (x, k) in column.iter_mut().zip(stiffness) {
                *x += elastic * k;
            }
        }
        if let (Some(h), HubDrive::Torque { inertia, .. }) = (hub, &self.hub) {
            out[(h, h)] += inertia;
        }
        self.hub_load_stiffness(t, qe, cq, out);
        if let Some(r) = residual {
            self.add_elastic_and_hub(t, qe, ve, acceleration, r);
        }
    }
}
