//! The [`Model`] builder: what it records, and how the settings are resolved, once, when
//! [`Model::generate`] runs.
//!
//! Each setter records its setting and nothing else; calling the same setter again
//! replaces what it recorded. Settings that contradict each other (`dynamics(true)` with
//! `Strategy::Expanded`, two ways of choosing the order) are a [`CodegenError::Conflict`]
//! whichever order they were called in, so the result never depends on the order of calls.

use ritz::{Basis, Field, FieldSpec};

use super::{CodegenError, DEFAULT_COST_MODEL, DEFAULT_OPERATION_LIMIT, MAX_ORDER, Strategy};
use crate::emit::Runtime;

/// A model to generate: fields, bases, modes, orders and strategy.
///
/// Setters only record; [`Model::generate`] resolves the settings once, so the result
/// does not depend on the order of the calls, and rejects contradictory ones (e.g.
/// [`Model::order`] with [`Model::auto_for`]) with [`CodegenError::Conflict`].
#[derive(Clone, Debug)]
pub struct Model {
    name: String,
    fields: Vec<Field>,
    overrides: Vec<FieldSpec>,
    basis: Basis,
    modes: usize,
    /// [`Model::order`] or [`Model::orders`]: which of the two, and the orders.
    orders: Option<(&'static str, Vec<usize>)>,
    /// [`Model::order_for`]: `(tolerance, max_curvature)`.
    order_for: Option<(f64, f64)>,
    /// [`Model::auto_for`]: `(tolerance, max_curvature)`.
    auto_for: Option<(f64, f64)>,
    strategy: Option<Strategy>,
    operation_limit: usize,
    dynamics: bool,
    inertia: crate::projection::Inertia,
    base: ritz::BaseClass,
    cost: crate::projection::CostModel,
    magnus: Option<Vec<(usize, usize)>>,
    header: String,
    runtime: String,
    expanded_budget: usize,
    expanded_orders: Option<Vec<usize>>,
}

/// The settings of one generation, resolved and checked ([`Model::resolve`]).
#[derive(Clone, Debug)]
pub(super) struct Plan {
    pub(super) name: String,
    pub(super) fields: Vec<FieldSpec>,
    pub(super) orders: Vec<usize>,
    pub(super) strategy: Strategy,
    pub(super) operation_limit: usize,
    pub(super) expanded_budget: usize,
    pub(super) expanded_orders: Option<Vec<usize>>,
    pub(super) dynamics: bool,
    pub(super) inertia: crate::projection::Inertia,
    pub(super) base: ritz::BaseClass,
    pub(super) cost: crate::projection::CostModel,
    pub(super) magnus: Vec<(usize, usize)>,
    pub(super) header: String,
    pub(super) runtime: Runtime,
}

/// What [`Model::generate`] does.
pub(super) enum Resolved {
    /// Emit the plan's variants.
    Fixed(Plan),
    /// [`Model::auto_for`]: weigh the candidates. `plan` has no orders and no Magnus
    /// variants; `series_order` is the order [`Model::order_for`] would pick, or why
    /// there is none.
    Auto {
        plan: Plan,
        series_order: Result<usize, String>,
        tolerance: f64,
        max_curvature: f64,
    },
}

/// Whether `order_for`/`auto_for` can work with these: a finite tolerance > 0 and a
/// finite `max_curvature` ≥ 0.
fn valid_tolerance(tolerance: f64, max_curvature: f64) -> bool {
    tolerance.is_finite() && tolerance > 0.0 && max_curvature.is_finite() && max_curvature >= 0.0
}

/// The error for tolerance arguments `order_for`/`auto_for` cannot work with.
fn invalid_tolerance(tolerance: f64, max_curvature: f64) -> CodegenError {
    CodegenError::Tolerance(format!(
        "tolerance {tolerance} must be > 0 and max_curvature {max_curvature} finite and ≥ 0"
    ))
}

/// How [`Model::strategy`] is named in conflict messages.
fn strategy_setting(strategy: Strategy) -> &'static str {
    match strategy {
        Strategy::Auto => "strategy(Strategy::Auto)",
        Strategy::Expanded => "strategy(Strategy::Expanded)",
        Strategy::Recursive => "strategy(Strategy::Recursive)",
        Strategy::Both => "strategy(Strategy::Both)",
    }
}

impl Model {
    /// A model named `name` (a lower-case identifier: it names the module and file),
    /// with the Legendre basis, 1 mode, order 1, [`Strategy::Auto`] and the runtime at
    /// `::ritz` until told.
    pub fn new(name: impl Into<String>) -> Model {
        Model {
            name: name.into(),
            fields: Vec::new(),
            overrides: Vec::new(),
            basis: Basis::Legendre,
            modes: 1,
            orders: None,
            order_for: None,
            auto_for: None,
            strategy: None,
            operation_limit: DEFAULT_OPERATION_LIMIT,
            dynamics: false,
            inertia: crate::projection::Inertia {
                rotary: false,
                payload: false,
            },
            base: ritz::BaseClass::Planar,
            cost: DEFAULT_COST_MODEL,
            magnus: None,
            header: "by ritz-codegen (`Model::write_to_out_dir`) from a build script".to_string(),
            runtime: Runtime::default().as_str().to_string(),
            expanded_budget: usize::MAX,
            expanded_orders: None,
        }
    }

    /// The active fields, with the model's `basis` and `modes` (any order; coordinates
    /// are field-major regardless). Fields given their own basis with [`Model::field`]
    /// are active too.
    pub fn fields(mut self, fields: impl IntoIterator<Item = Field>) -> Model {
        self.fields = fields.into_iter().collect();
        self
    }

    /// A field with its own basis and modes, overriding `basis` and `modes` for it; the
    /// field is active whether or not [`Model::fields`] lists it.
    pub fn field(mut self, field: Field, basis: Basis, modes: usize) -> Model {
        self.overrides.retain(|f| f.field != field);
        self.overrides.push(FieldSpec {
            field,
            basis,
            modes,
        });
        self
    }

    /// The basis of every field without an override.
    pub fn basis(mut self, basis: Basis) -> Model {
        self.basis = basis;
        self
    }

    /// Modes per field without an override.
    pub fn modes(mut self, modes: usize) -> Model {
        self.modes = modes;
        self
    }

    /// A single truncation order `m` (replaces [`Model::orders`]; conflicts with
    /// [`Model::order_for`] and [`Model::auto_for`]).
    pub fn order(mut self, order: usize) -> Model {
        self.orders = Some(("order", vec![order]));
        self
    }

    /// Several orders (replaces [`Model::order`]; conflicts with [`Model::order_for`]
    /// and [`Model::auto_for`]).
    pub fn orders(mut self, orders: impl IntoIterator<Item = usize>) -> Model {
        let mut orders: Vec<usize> = orders.into_iter().collect();
        orders.sort_unstable();
        orders.dedup();
        self.orders = Some(("orders", orders));
        self
    }

    /// The order from a tolerance: the smallest `m` whose truncation bound
    /// `Σ_{j>m} θ^j/j!` (THEORY.md, `ritz::reference::truncation`) at `θ = max_curvature` (the largest
    /// `∫|K| dξ` expected, rad) is at most `tolerance`; with [`Strategy::Auto`] (the
    /// default) the variant is the one with fewer operations. `generate` reports
    /// [`CodegenError::Tolerance`] when no order up to 64 meets it, and
    /// [`CodegenError::Conflict`] with [`Model::order`], [`Model::orders`] or
    /// [`Model::auto_for`].
    pub fn order_for(mut self, tolerance: f64, max_curvature: f64) -> Model {
        self.order_for = Some((tolerance, max_curvature));
        self
    }

    /// Strategy and order from a tolerance: the cheapest (by [`crate::choice::cost`]) of
    /// the truncated series at the order [`Model::order_for`] picks (expanded or
    /// recursive, fewer operations) and, for models without dynamics, the Magnus methods
    /// of order 4 and 6 on the fewest segments whose estimate
    /// ([`crate::magnus::error_estimate`]) meets `tolerance` at `∫|K| = max_curvature`.
    /// The model then holds that one variant, also named `Chosen` in the emitted code;
    /// [`super::GeneratedModel::choice`] says why. `generate` reports
    /// [`CodegenError::Tolerance`] when nothing meets it, and [`CodegenError::Conflict`]
    /// with the settings this one decides: [`Model::order`], [`Model::orders`],
    /// [`Model::order_for`], [`Model::strategy`] (other than `Auto`), [`Model::magnus`].
    pub fn auto_for(mut self, tolerance: f64, max_curvature: f64) -> Model {
        self.auto_for = Some((tolerance, max_curvature));
        self
    }

    /// The path by which emitted code names the runtime crate, `::ritz` by default: for
    /// a crate that depends on `ritz` through a re-export, e.g.
    /// `"::my_reexport::ritz"`. A plain path (no generic arguments), else
    /// [`CodegenError::RuntimeCrate`].
    pub fn runtime_crate(mut self, path: impl Into<String>) -> Model {
        self.runtime = path.into();
        self
    }

    /// The model's name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Which strategies to emit: [`Strategy::Auto`] unless told (with dynamics, the
    /// recursive strategy, the only one with the dynamics stage).
    pub fn strategy(mut self, strategy: Strategy) -> Model {
        self.strategy = Some(strategy);
        self
    }

    /// Largest single emitted function; bigger ones are split (Jacobians by column) or,
    /// for `expanded` where that is not enough, left to `recursive`.
    pub fn operation_limit(mut self, limit: usize) -> Model {
        self.operation_limit = limit;
        self
    }

    /// Catalogue setting (`cargo codegen`, `crate::catalogue`), not for build scripts.
    /// With `Strategy::Both`: emit `expanded` at increasing orders while one variant
    /// stays within this many operations (all four functions); with
    /// [`Model::expanded_orders`], the bound each listed order must meet.
    #[doc(hidden)]
    pub fn expanded_budget(mut self, operations: usize) -> Model {
        self.expanded_budget = operations;
        self
    }

    /// Catalogue setting (`cargo codegen`, `crate::catalogue`), not for build scripts.
    /// With `Strategy::Both`: emit `expanded` at exactly these orders (a subset of the
    /// model's orders), each generated independently, in parallel; one that exceeds the
    /// operation limit or the budget is an error naming it. Without this list the
    /// generator tries increasing orders until one does not fit, one after another.
    /// Conflicts with [`Model::auto_for`].
    #[doc(hidden)]
    pub fn expanded_orders(mut self, orders: impl IntoIterator<Item = usize>) -> Model {
        self.expanded_orders = Some(orders.into_iter().collect());
        self
    }

    /// Also emit what the equations of motion need: `directional_at(ξ, q, v)`, the pose
    /// with its first and second derivatives along `v` (for `v = q̇`: velocities and the
    /// convective accelerations). Only the recursive strategy has this stage, so a model
    /// with dynamics is recursive at every order (with [`Strategy::Both`], the expanded
    /// variants beside it have no dynamics stage); with [`Strategy::Expanded`] it is a
    /// [`CodegenError::Conflict`].
    pub fn dynamics(mut self, on: bool) -> Model {
        self.dynamics = on;
        self
    }

    /// With [`Model::dynamics`]: the inertia the equations include besides the beam's
    /// translation (a scene's `rotary_inertia` and `payload` effects). Default: neither.
    pub fn inertia(mut self, rotary: bool, payload: bool) -> Model {
        self.inertia = crate::projection::Inertia { rotary, payload };
        self
    }

    /// With [`Model::dynamics`]: the base-motion class of the projected equations
    /// (default [`ritz::BaseClass::Planar`], a hub turning about `e3`).
    pub fn base_motion(mut self, base: ritz::BaseClass) -> Model {
        self.base = base;
        self
    }

    /// With [`Model::dynamics`]: the largest a-priori size of the projected equations
    /// ([`crate::projection::estimated_monomials`]) for which they are emitted; above it
    /// the model keeps only the Gauss-point assembly (default
    /// [`super::DEFAULT_PROJECTION_LIMIT`]).
    pub fn projection_limit(mut self, monomials: u128) -> Model {
        self.cost.monomials = monomials;
        self
    }

    /// With [`Model::dynamics`]: the projected equations are emitted only while their
    /// [`crate::projection::rounding_amplification`] at the curvature amplitude
    /// `amplitude` (rad) is at most `amplification`; otherwise the model keeps the
    /// Gauss-point assembly (defaults [`super::DEFAULT_ROUNDING_AMPLITUDE`],
    /// [`super::DEFAULT_ROUNDING_LIMIT`]).
    pub fn projection_rounding(mut self, amplitude: f64, amplification: f64) -> Model {
        self.cost.amplitude = amplitude;
        self.cost.amplification = amplification;
        self
    }

    /// Also emit the `magnus` strategy (docs/MAGNUS.md): a Magnus integrator of each of
    /// `orders` (4, 6) on SE(3), on each of `segments` equal segments of `[0, ξ]`.
    pub fn magnus(
        mut self,
        orders: impl IntoIterator<Item = usize>,
        segments: impl IntoIterator<Item = usize> + Clone,
    ) -> Model {
        let mut magnus: Vec<(usize, usize)> = orders
            .into_iter()
            .flat_map(|m| segments.clone().into_iter().map(move |n| (m, n)))
            .collect();
        magnus.sort_unstable();
        magnus.dedup();
        self.magnus = Some(magnus);
        self
    }

    /// The text after `@generated` in the file's header, naming what generated it
    /// (default: "by ritz-codegen (`Model::write_to_out_dir`) from a build script").
    pub fn generated_by(mut self, text: impl Into<String>) -> Model {
        self.header = text.into();
        self
    }

    /// The fields with their bases and modes, in coordinate order.
    pub fn field_specs(&self) -> Vec<FieldSpec> {
        let mut specs: Vec<FieldSpec> = self
            .fields
            .iter()
            .filter(|&&field| !self.overrides.iter().any(|o| o.field == field))
            .map(|&field| FieldSpec {
                field,
                basis: self.basis,
                modes: self.modes,
            })
            .chain(self.overrides.iter().copied())
            .collect();
        specs.sort();
        specs.dedup_by_key(|s| s.field);
        specs
    }

    /// The first pair of recorded settings that contradict each other.
    fn conflict(&self) -> Option<CodegenError> {
        let conflict = |first: &'static str, second: &'static str, reason: &'static str| {
            Some(CodegenError::Conflict {
                first,
                second,
                reason,
            })
        };
        let orders = self.orders.as_ref().map(|(setter, _)| *setter);
        if self.auto_for.is_some() {
            if let Some(setter) = orders {
                return conflict(
                    setter,
                    "auto_for",
                    "auto_for chooses the order: use one of them",
                );
            }
            if self.order_for.is_some() {
                return conflict(
                    "order_for",
                    "auto_for",
                    "auto_for chooses the order as order_for does, and the strategy: use one of them",
                );
            }
            if let Some(strategy) = self.strategy.filter(|&s| s != Strategy::Auto) {
                return conflict(
                    strategy_setting(strategy),
                    "auto_for",
                    "auto_for chooses the strategy: leave the strategy out",
                );
            }
            if self.magnus.is_some() {
                return conflict(
                    "magnus",
                    "auto_for",
                    "auto_for chooses the Magnus variant: leave magnus out",
                );
            }
            if self.expanded_orders.is_some() {
                return conflict(
                    "expanded_orders",
                    "auto_for",
                    "auto_for chooses the order: leave expanded_orders out",
                );
            }
        }
        if let (Some(setter), Some(_)) = (orders, self.order_for) {
            return conflict(
                setter,
                "order_for",
                "both choose the order: use one of them",
            );
        }
        if self.dynamics && self.strategy == Some(Strategy::Expanded) {
            return conflict(
                "dynamics(true)",
                "strategy(Strategy::Expanded)",
                "only the recursive strategy has the dynamics stage: use Strategy::Recursive, Strategy::Auto or Strategy::Both",
            );
        }
        None
    }

    /// Resolves the recorded settings into what `generate` does, checking them: the
    /// result depends on what was set, never on the order of the calls.
    pub(super) fn resolve(&self) -> Result<Resolved, CodegenError> {
        if let Some(conflict) = self.conflict() {
            return Err(conflict);
        }
        let valid_name = !self.name.is_empty()
            && self
                .name
                .chars()
                .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_')
            && !self.name.starts_with(|c: char| c.is_ascii_digit());
        if !valid_name {
            return Err(CodegenError::Name(self.name.clone()));
        }
        let fields = self.field_specs();
        if fields.is_empty() {
            return Err(CodegenError::NoFields);
        }
        if let Some(s) = fields.iter().find(|s| s.modes == 0) {
            return Err(CodegenError::Modes { field: s.field });
        }
        let runtime = Runtime::new(&self.runtime)
            .ok_or_else(|| CodegenError::RuntimeCrate(self.runtime.clone()))?;
        let magnus = self.magnus.clone().unwrap_or_default();
        if let Some(&(order, segments)) = magnus
            .iter()
            .find(|(m, n)| !crate::magnus::ORDERS.contains(m) || *n == 0)
        {
            return Err(CodegenError::Magnus { order, segments });
        }
        let strategy = match (self.strategy, self.dynamics) {
            // Only the recursive strategy has the dynamics stage.
            (None | Some(Strategy::Auto), true) => Strategy::Recursive,
            (Some(strategy), _) => strategy,
            (None, false) => Strategy::Auto,
        };
        let mut plan = Plan {
            name: self.name.clone(),
            fields,
            orders: Vec::new(),
            strategy,
            operation_limit: self.operation_limit,
            expanded_budget: self.expanded_budget,
            expanded_orders: self.expanded_orders.clone(),
            dynamics: self.dynamics,
            inertia: self.inertia,
            base: self.base,
            cost: self.cost,
            magnus,
            header: self.header.clone(),
            runtime,
        };
        if let Some((tolerance, max_curvature)) = self.auto_for {
            if !valid_tolerance(tolerance, max_curvature) {
                return Err(invalid_tolerance(tolerance, max_curvature));
            }
            return Ok(Resolved::Auto {
                plan,
                series_order: ritz::reference::truncation::order_for(tolerance, max_curvature),
                tolerance,
                max_curvature,
            });
        }
        plan.orders = match (&self.orders, self.order_for) {
            (Some((_, orders)), _) => orders.clone(),
            (None, Some((tolerance, max_curvature))) => {
                if !valid_tolerance(tolerance, max_curvature) {
                    return Err(invalid_tolerance(tolerance, max_curvature));
                }
                let order = ritz::reference::truncation::order_for(tolerance, max_curvature)
                    .map_err(CodegenError::Tolerance)?;
                vec![order]
            }
            (None, None) => vec![1],
        };
        if let Some(&m) = plan
            .expanded_orders
            .iter()
            .flatten()
            .find(|m| !plan.orders.contains(m))
        {
            return Err(CodegenError::ExpandedOrder(m));
        }
        match plan.orders.iter().find(|&&m| m == 0 || m > MAX_ORDER) {
            Some(&m) => Err(CodegenError::Order(m)),
            None if plan.orders.is_empty() && plan.magnus.is_empty() => Err(CodegenError::Order(0)),
            None => Ok(Resolved::Fixed(plan)),
        }
    }
}
