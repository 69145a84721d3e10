//! The [`Model`] builder: what it records, and the checks before generation.

use ritz::{Basis, Field, FieldSpec};

use super::{CodegenError, DEFAULT_OPERATION_LIMIT, MAX_ORDER, Strategy};

/// A model to generate: fields, bases, modes, orders and strategy.
#[derive(Clone, Debug)]
pub struct Model {
    pub(super) name: String,
    pub(super) fields: Vec<Field>,
    pub(super) overrides: Vec<FieldSpec>,
    pub(super) basis: Basis,
    pub(super) modes: usize,
    pub(super) orders: Vec<usize>,
    pub(super) strategy: Strategy,
    pub(super) operation_limit: usize,
    pub(super) expanded_budget: usize,
    pub(super) expanded_orders: Option<Vec<usize>>,
    pub(super) dynamics: bool,
    pub(super) magnus: Vec<(usize, usize)>,
    pub(super) header: String,
    /// Why [`Model::order_for`] found no order.
    pub(super) tolerance_error: Option<String>,
    /// [`Model::auto_for`]: `(tolerance, max_curvature)`.
    pub(super) auto: Option<(f64, f64)>,
}

/// Whether `order_for`/`auto_for` can work with these: a finite tolerance > 0 and a
/// finite `max_curvature` ≥ 0.
pub(super) fn valid_tolerance(tolerance: f64, max_curvature: f64) -> bool {
    tolerance.is_finite() && tolerance > 0.0 && max_curvature.is_finite() && max_curvature >= 0.0
}

impl Model {
    /// A model named `name` (a lower-case identifier: it names the module and file),
    /// with the Legendre basis, 1 mode, order 1 and `Strategy::Auto` until told.
    pub fn new(name: impl Into<String>) -> Model {
        Model {
            name: name.into(),
            fields: Vec::new(),
            overrides: Vec::new(),
            basis: Basis::Legendre,
            modes: 1,
            orders: vec![1],
            strategy: Strategy::Auto,
            operation_limit: DEFAULT_OPERATION_LIMIT,
            expanded_budget: usize::MAX,
            expanded_orders: None,
            dynamics: false,
            magnus: Vec::new(),
            tolerance_error: None,
            auto: None,
            header: "by ritz-codegen (`Model::write_to_out_dir`) from a build script".to_string(),
        }
    }

    /// The active fields (any order; coordinates are field-major regardless).
    pub fn fields(mut self, fields: impl IntoIterator<Item = Field>) -> Model {
        self.fields = fields.into_iter().collect();
        self
    }

    /// A field with its own basis and modes, overriding `basis` and `modes` for it.
    pub fn field(mut self, field: Field, basis: Basis, modes: usize) -> Model {
        if !self.fields.contains(&field) {
            self.fields.push(field);
        }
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

    /// A single truncation order `m`.
    pub fn order(mut self, order: usize) -> Model {
        self.orders = vec![order];
        self
    }

    /// The order from a tolerance: the smallest `m` whose truncation bound
    /// `Σ_{j>m} θ^j/j!` (THEORY.md, `ritz::truncation`) at `θ = max_curvature` (the largest
    /// `∫|K| dξ` expected, rad) is at most `tolerance`; with [`Strategy::Auto`] (the
    /// default) the variant is the one with fewer operations. `generate` reports
    /// [`CodegenError::Tolerance`] when no order up to 64 meets it.
    pub fn order_for(mut self, tolerance: f64, max_curvature: f64) -> Model {
        let order = if valid_tolerance(tolerance, max_curvature) {
            ritz::truncation::order_for(tolerance, max_curvature)
        } else {
            Err(format!(
                "tolerance {tolerance} must be > 0 and max_curvature {max_curvature} finite and ≥ 0"
            ))
        };
        match order {
            Ok(order) => {
                self.orders = vec![order];
                self.expanded_orders = None;
                self.tolerance_error = None;
            }
            Err(message) => self.tolerance_error = Some(message),
        }
        self
    }

    /// Strategy and order from a tolerance: the cheapest (by [`crate::choice::cost`]) of
    /// the truncated series at the order [`Model::order_for`] picks (expanded or
    /// recursive, fewer operations) and, for models without dynamics, the Magnus methods
    /// of order 4 and 6 on the fewest segments whose estimate
    /// ([`crate::magnus::error_estimate`]) meets `tolerance` at `∫|K| = max_curvature`.
    /// The model then holds that one variant; [`GeneratedModel::choice`] says why.
    /// `generate` reports [`CodegenError::Tolerance`] when nothing meets it.
    pub fn auto_for(mut self, tolerance: f64, max_curvature: f64) -> Model {
        self = self.order_for(tolerance, max_curvature);
        if !valid_tolerance(tolerance, max_curvature) {
            // `order_for` has recorded the error `generate` reports.
            return self;
        }
        self.auto = Some((tolerance, max_curvature));
        self
    }

    /// The model's name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Several orders.
    pub fn orders(mut self, orders: impl IntoIterator<Item = usize>) -> Model {
        self.orders = orders.into_iter().collect();
        self.orders.sort_unstable();
        self.orders.dedup();
        self
    }

    /// Which strategies to emit.
    pub fn strategy(mut self, strategy: Strategy) -> Model {
        self.strategy = strategy;
        self
    }

    /// Largest single emitted function; bigger ones are split (Jacobians by column) or,
    /// for `expanded` where that is not enough, left to `recursive`.
    pub fn operation_limit(mut self, limit: usize) -> Model {
        self.operation_limit = limit;
        self
    }

    /// With `Strategy::Both`: emit `expanded` at increasing orders while one variant
    /// stays within this many operations (all four functions); with
    /// [`Model::expanded_orders`], the bound each listed order must meet.
    pub fn expanded_budget(mut self, operations: usize) -> Model {
        self.expanded_budget = operations;
        self
    }

    /// With `Strategy::Both`: emit `expanded` at exactly these orders (a subset of the
    /// model's orders), each generated independently, in parallel; one that exceeds the
    /// operation limit or the budget is an error naming it. Without this list the
    /// generator tries increasing orders until one does not fit, one after another.
    pub fn expanded_orders(mut self, orders: impl IntoIterator<Item = usize>) -> Model {
        self.expanded_orders = Some(orders.into_iter().collect());
        self
    }

    /// Also emit what the equations of motion need: `directional_at(ξ, q, v)`, the pose
    /// with its first and second derivatives along `v` (for `v = q̇`: velocities and the
    /// convective accelerations). Only the recursive strategy has this stage, so a model
    /// with dynamics is recursive at every order.
    pub fn dynamics(mut self, on: bool) -> Model {
        self.dynamics = on;
        if on {
            self.strategy = Strategy::Recursive;
        }
        self
    }

    /// Also emit the `magnus` strategy (docs/MAGNUS.md): a Magnus integrator of each of
    /// `orders` (4, 6) on SE(3), on each of `segments` equal segments of `[0, ξ]`.
    pub fn magnus(
        mut self,
        orders: impl IntoIterator<Item = usize>,
        segments: impl IntoIterator<Item = usize> + Clone,
    ) -> Model {
        self.magnus = orders
            .into_iter()
            .flat_map(|m| segments.clone().into_iter().map(move |n| (m, n)))
            .collect();
        self.magnus.sort_unstable();
        self.magnus.dedup();
        self
    }

    /// The text after `@generated` in each file's header (names the regeneration command).
    pub fn generated_by(mut self, text: impl Into<String>) -> Model {
        self.header = text.into();
        self
    }

    /// The fields with their bases and modes, in coordinate order.
    pub fn field_specs(&self) -> Vec<FieldSpec> {
        let mut specs: Vec<FieldSpec> = self
            .fields
            .iter()
            .map(|&field| {
                self.overrides
                    .iter()
                    .copied()
                    .find(|o| o.field == field)
                    .unwrap_or(FieldSpec {
                        field,
                        basis: self.basis,
                        modes: self.modes,
                    })
            })
            .collect();
        specs.sort();
        specs.dedup_by_key(|s| s.field);
        specs
    }

    pub(super) fn validate(&self) -> Result<(), CodegenError> {
        let valid_name = !self.name.is_empty()
            && self
                .name
                .chars()
                .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_')
            && !self.name.starts_with(|c: char| c.is_ascii_digit());
        if !valid_name {
            return Err(CodegenError::Name(self.name.clone()));
        }
        let specs = self.field_specs();
        if specs.is_empty() {
            return Err(CodegenError::NoFields);
        }
        if let Some(s) = specs.iter().find(|s| s.modes == 0) {
            return Err(CodegenError::Modes { field: s.field });
        }
        if let Some(message) = &self.tolerance_error {
            return Err(CodegenError::Tolerance(message.clone()));
        }
        if let Some(&(order, segments)) = self
            .magnus
            .iter()
            .find(|(m, n)| !crate::magnus::ORDERS.contains(m) || *n == 0)
        {
            return Err(CodegenError::Magnus { order, segments });
        }
        if let Some(&m) = self
            .expanded_orders
            .iter()
            .flatten()
            .find(|m| !self.orders.contains(m))
        {
            return Err(CodegenError::ExpandedOrder(m));
        }
        match self.orders.iter().find(|&&m| m == 0 || m > MAX_ORDER) {
            Some(&m) => Err(CodegenError::Order(m)),
            None if self.orders.is_empty() && self.magnus.is_empty() => Err(CodegenError::Order(0)),
            None => Ok(()),
        }
    }

    /// The checks that do not concern the series orders.
    pub(super) fn validate_without_orders(&self) -> Result<(), CodegenError> {
        let mut probe = self.clone();
        probe.orders = vec![1];
        probe.expanded_orders = None;
        probe.tolerance_error = None;
        probe.validate()
    }
}
