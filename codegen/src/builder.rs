//! The builder used from `build.rs` (prost-build style) and by the catalogue command.
//!
//! ```no_run
//! // build.rs
//! use ritz::{Basis, Field};
//! ritz_codegen::Model::new("arm")
//!     .fields([Field::K3, Field::Phi12])
//!     .basis(Basis::Legendre)
//!     .modes(4)
//!     .order(3)
//!     .write_to_out_dir()
//!     .expect("ritz model generates");
//! // lib.rs: `ritz::include_model!("arm");` then `arm::MODEL`, `arm::Recursive3::tip(&q)`.
//! ```

use std::fmt;
use std::path::{Path as FsPath, PathBuf};
use std::time::{Duration, Instant};

use proc_macro2::{Literal, TokenStream};
use quote::{format_ident, quote};
use ritz::{Basis, Field, FieldSpec, Operations, Path};

use crate::emit::{self, FunctionKind};
use crate::program::Program;
use crate::rational;
use crate::series::{self, CoordinateSpec, Series};
use crate::strategy;

/// Which strategies to emit.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Strategy {
    /// At each order, the one with fewer operations.
    Auto,
    /// Only `expanded` (an error where it exceeds the operation limit).
    Expanded,
    /// Only `recursive`.
    Recursive,
    /// `recursive` at every order and `expanded` where it fits the budget, to compare.
    Both,
}

/// Highest order the generator accepts.
pub const MAX_ORDER: usize = 64;

/// Default largest single emitted function, in operations.
pub const DEFAULT_OPERATION_LIMIT: usize = 20_000;

/// A model to generate: fields, bases, modes, orders and strategy.
#[derive(Clone, Debug)]
pub struct Model {
    name: String,
    fields: Vec<Field>,
    overrides: Vec<FieldSpec>,
    basis: Basis,
    modes: usize,
    orders: Vec<usize>,
    strategy: Strategy,
    operation_limit: usize,
    expanded_budget: usize,
    expanded_orders: Option<Vec<usize>>,
    dynamics: bool,
    magnus: Vec<(usize, usize)>,
    header: String,
    /// Why [`Model::order_for`] found no order.
    tolerance_error: Option<String>,
    /// [`Model::auto_for`]: `(tolerance, max_curvature)`.
    auto: Option<(f64, f64)>,
}

/// Why a model cannot be generated.
#[derive(Debug)]
pub enum CodegenError {
    /// The model name is not a lower-case Rust identifier.
    Name(String),
    /// No fields were selected.
    NoFields,
    /// A field has zero modes.
    Modes { field: Field },
    /// An order outside `1..=MAX_ORDER`, or no order at all.
    Order(usize),
    /// `Strategy::Expanded` was requested where it exceeds the operation limit.
    ExpandedTooLarge {
        order: usize,
        operations: usize,
        limit: usize,
    },
    /// [`Model::expanded_orders`]: an order whose expanded variant exceeds the budget.
    ExpandedOverBudget {
        order: usize,
        operations: usize,
        budget: usize,
    },
    /// [`Model::expanded_orders`] names an order the model does not have.
    ExpandedOrder(usize),
    /// A Magnus variant other than order 4 or 6 on at least one segment.
    Magnus { order: usize, segments: usize },
    /// [`Model::order_for`]: no order up to `MAX_ORDER` meets the tolerance, or bad input.
    Tolerance(String),
    /// Writing the output failed.
    Io {
        path: PathBuf,
        error: std::io::Error,
    },
    /// `OUT_DIR` is not set (not running in a build script).
    NoOutDir,
}

impl fmt::Display for CodegenError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            CodegenError::Name(name) => write!(
                f,
                "model name {name:?} must be a lower-case Rust identifier (a-z, 0-9, _)"
            ),
            CodegenError::NoFields => {
                f.write_str("no fields selected: choose some of K1, K2, K3, phi12, phi13")
            }
            CodegenError::Modes { field } => {
                write!(f, "field {field} has 0 modes: each field needs at least 1")
            }
            CodegenError::Order(order) => write!(
                f,
                "order {order} is out of range: orders 1..={MAX_ORDER} are supported"
            ),
            CodegenError::ExpandedTooLarge {
                order,
                operations,
                limit,
            } => write!(
                f,
                "the expanded strategy at order {order} needs a function of {operations} operations, over the limit of {limit}: use Strategy::Recursive or Strategy::Auto"
            ),
            CodegenError::ExpandedOverBudget {
                order,
                operations,
                budget,
            } => write!(
                f,
                "the expanded strategy at order {order} emits {operations} operations, over the budget of {budget}: leave order {order} out of expanded_orders"
            ),
            CodegenError::ExpandedOrder(order) => {
                write!(f, "expanded order {order} is not one of the model's orders")
            }
            CodegenError::Magnus { order, segments } => write!(
                f,
                "Magnus order {order} on {segments} segments: orders 4 and 6 on 1 or more segments are supported"
            ),
            CodegenError::Tolerance(message) => write!(f, "order_for: {message}"),
            CodegenError::Io { path, error } => {
                write!(f, "cannot write {}: {error}", path.display())
            }
            CodegenError::NoOutDir => {
                f.write_str("OUT_DIR is not set: write_to_out_dir is for build scripts")
            }
        }
    }
}

impl std::error::Error for CodegenError {}

/// One emitted variant: a strategy at one order.
#[derive(Clone, Debug)]
pub struct GeneratedVariant {
    /// `Expanded`, `Recursive` or `Magnus`.
    pub path: Path,
    /// Truncation order (for `Magnus`, the order of the method).
    pub order: usize,
    /// `Magnus`: the number of segments.
    pub segments: Option<usize>,
    /// Operations of the four functions.
    pub operations: Operations,
    /// Largest single emitted function (after splitting).
    pub largest_part: usize,
    /// Number of functions emitted, parts included.
    pub functions: usize,
    /// The formatted code, header included.
    pub code: String,
    /// Until formatted: the statements behind `code`'s body placeholders.
    bodies: Vec<(usize, String)>,
    /// Calls into `ritz::se3` per `tip` call (Magnus; 0 for the series).
    pub tip_calls: usize,
    /// The critical path of a `tip` call in operations (first stage included).
    pub tip_depth: usize,
}

impl GeneratedVariant {
    /// `Expanded3`, `Recursive8`, `Magnus6x8` (order 6 on 8 segments).
    pub fn type_name(&self) -> String {
        type_name(self.path, self.order, self.segments)
    }

    /// `expanded_3`, `magnus_6x8`.
    pub fn file_stem(&self) -> String {
        match self.segments {
            Some(n) => format!("{}_{}x{n}", self.path.name(), self.order),
            None => format!("{}_{}", self.path.name(), self.order),
        }
    }

    /// Lines of the formatted code.
    pub fn lines(&self) -> usize {
        self.code.lines().count()
    }
}

/// Slots of the first stage's output array: each non-constant coefficient node once (a
/// negated node by the node it negates), in order, grouped by set (pose, then columns).
fn stage_slots(
    first: &Program,
    sets: &[[strategy::NodePoly; 12]],
) -> (
    rustc_hash::FxHashMap<crate::program::NodeId, usize>,
    Vec<Vec<crate::program::NodeId>>,
) {
    let mut slots = rustc_hash::FxHashMap::default();
    let mut units = Vec::new();
    for set in sets {
        let mut unit = Vec::new();
        for poly in set {
            for &id in poly {
                // A negated coefficient is stored positive: the second stage negates it
                // where it reads it (and absorbs the sign into its sums).
                let stored = match *first.node(id) {
                    crate::program::Node::Const(_) => continue,
                    crate::program::Node::Neg(inner)
                        if !matches!(first.node(inner), crate::program::Node::Const(_)) =>
                    {
                        inner
                    }
                    _ => id,
                };
                if !slots.contains_key(&stored) {
                    slots.insert(stored, slots.len());
                    unit.push(stored);
                }
            }
        }
        units.push(unit);
    }
    (slots, units)
}

/// Running totals while a variant's functions are emitted.
#[derive(Default)]
struct Tally {
    items: TokenStream,
    bodies: Vec<(usize, String)>,
    tip_calls: usize,
    tip_depth: usize,
    operations: Operations,
    largest_part: usize,
    functions: usize,
}

impl Tally {
    /// Adds a function whose calls also run a first stage of `shared` operations and
    /// critical path `shared_depth`.
    fn record(
        &mut self,
        kind: FunctionKind,
        f: emit::EmittedFunction,
        (shared, shared_depth): (usize, usize),
    ) {
        let per_call = f.operations + shared;
        match kind {
            FunctionKind::Tip => {
                self.operations.tip = per_call;
                self.tip_calls = f.calls;
                self.tip_depth = f.depth + shared_depth;
            }
            FunctionKind::At => self.operations.at = per_call,
            FunctionKind::TipJacobian => self.operations.tip_jacobian = per_call,
            FunctionKind::JacobianAt => self.operations.jacobian_at = per_call,
            FunctionKind::DirectionalAt | FunctionKind::NextTerm => {}
        }
        self.operations.emitted += f.operations;
        // `next_term` and the dynamics stage are not part of the strategy: their size
        // does not decide whether the strategy fits the operation limit.
        if !matches!(kind, FunctionKind::NextTerm | FunctionKind::DirectionalAt) {
            self.largest_part = self.largest_part.max(f.largest_part);
        }
        self.functions += f.parts;
        self.items.extend(f.items);
        self.bodies.extend(f.bodies);
    }

    /// Adds a first stage (coefficient function and its parts); returns its operations
    /// and critical path, which every call of the functions reading it also runs.
    fn record_stage(&mut self, stage: emit::EmittedFunction) -> (usize, usize) {
        self.operations.emitted += stage.operations;
        self.largest_part = self.largest_part.max(stage.largest_part);
        self.functions += stage.parts + 1;
        self.items.extend(stage.items);
        self.bodies.extend(stage.bodies);
        (stage.operations, stage.depth)
    }
}

/// Whether `order_for`/`auto_for` can work with these: a finite tolerance > 0 and a
/// finite `max_curvature` ≥ 0.
fn valid_tolerance(tolerance: f64, max_curvature: f64) -> bool {
    tolerance.is_finite() && tolerance > 0.0 && max_curvature.is_finite() && max_curvature >= 0.0
}

/// An unsuffixed integer literal (`6`, not `6usize`).
fn lit(n: usize) -> Literal {
    Literal::usize_unsuffixed(n)
}

fn plural(n: usize, noun: &str) -> String {
    if n == 1 {
        format!("1 {noun}")
    } else {
        format!("{n} {noun}s")
    }
}

fn type_name(path: Path, order: usize, segments: Option<usize>) -> String {
    match segments {
        Some(n) => format!("{}{order}x{n}", capitalised(path.name())),
        None => format!("{}{order}", capitalised(path.name())),
    }
}

fn capitalised(s: &str) -> String {
    let mut c = s.chars();
    c.next()
        .map(|f| f.to_uppercase().chain(c).collect())
        .unwrap_or_default()
}

/// A generated model: metadata and variants, ready to be written.
#[derive(Clone, Debug)]
pub struct GeneratedModel {
    /// Model name.
    pub name: String,
    /// Active fields, in coordinate order.
    pub fields: Vec<FieldSpec>,
    /// The coordinates and their exact trial functions.
    pub coordinates: Vec<CoordinateSpec>,
    /// Emitted variants, by strategy then order.
    pub variants: Vec<GeneratedVariant>,
    /// The builder's choice at each order.
    pub preferred: Vec<(usize, Path)>,
    /// Time spent generating.
    pub generation_time: Duration,
    /// [`Model::auto_for`]: every candidate considered, the chosen one first.
    pub choice: Vec<Candidate>,
    header: String,
}

/// A configuration [`Model::auto_for`] considered.
#[derive(Clone, Debug, PartialEq)]
pub struct Candidate {
    /// Strategy.
    pub path: Path,
    /// Truncation order, or the order of the Magnus method.
    pub order: usize,
    /// Magnus segments.
    pub segments: Option<usize>,
    /// Its error bound (series) or estimate (Magnus) at `max_curvature`.
    pub error: f64,
    /// [`crate::choice::cost`]: `tip` operations or critical path, calls counted.
    pub cost: usize,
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
    /// `Σ_{j>m} θ^j/j!` (THEORY.md, `ritz::reference::truncation`) at `θ = max_curvature`
    /// (the largest `∫|K| dξ` expected, rad) is at most `tolerance`; with [`Strategy::Auto`] (the
    /// default) the variant is the one with fewer operations. `generate` reports
    /// [`CodegenError::Tolerance`] when no order up to 64 meets it.
    pub fn order_for(mut self, tolerance: f64, max_curvature: f64) -> Model {
        let order = if valid_tolerance(tolerance, max_curvature) {
            ritz::reference::truncation::order_for(tolerance, max_curvature)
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

    fn validate(&self) -> Result<(), CodegenError> {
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
    fn validate_without_orders(&self) -> Result<(), CodegenError> {
        let mut probe = self.clone();
        probe.orders = vec![1];
        probe.expanded_orders = None;
        probe.tolerance_error = None;
        probe.validate()
    }

    /// Expands, emits and formats every variant (nothing is written).
    pub fn generate(&self) -> Result<GeneratedModel, CodegenError> {
        if let Some((tolerance, theta)) = self.auto {
            return self.generate_auto(tolerance, theta);
        }
        self.validate()?;
        let start = Instant::now();
        let fields = self.field_specs();
        let coordinates = series::coordinates(&fields);
        // Independent jobs, run on all cores: the expanded chain (orders in turn, since
        // it stops at the first order that does not fit), each recursive order, each
        // Magnus variant.
        let recursive_wanted = matches!(
            self.strategy,
            Strategy::Auto | Strategy::Recursive | Strategy::Both
        );
        let listed = match (self.strategy, &self.expanded_orders) {
            (Strategy::Expanded, _) => Some(self.orders.clone()),
            (Strategy::Both, Some(list)) => Some(list.clone()),
            _ => None,
        };
        let mut jobs = match &listed {
            // Largest first, so the long jobs start early.
            Some(list) => list
                .iter()
                .rev()
                .map(|&order| Job::Expanded(order))
                .collect(),
            None => vec![Job::ExpandedChain],
        };
        if recursive_wanted {
            jobs.extend(self.orders.iter().rev().map(|&order| Job::Recursive(order)));
        }
        jobs.extend(
            self.magnus
                .iter()
                .rev()
                .map(|&(order, segments)| Job::Magnus(order, segments)),
        );
        // The series of the highest expanded order, expanded once and truncated for the
        // lower orders (its terms do not depend on the truncation order).
        let highest = match &listed {
            Some(list) => list.iter().max().copied(),
            None => self
                .orders
                .iter()
                .copied()
                .filter(|&m| !expanded_hopeless(coordinates.len(), m, self.operation_limit))
                .max(),
        };
        let series = std::sync::OnceLock::new();
        let series_to = |order: usize| -> Series {
            series
                .get_or_init(|| series::expand(&coordinates, highest.unwrap_or(order)))
                .truncated(order)
        };
        let results = run_jobs(&jobs, |job| match *job {
            Job::ExpandedChain => {
                JobResult::Expanded(self.expanded_chain(&coordinates, &series_to))
            }
            Job::Expanded(order) => JobResult::Expanded(
                self.expanded_listed(&coordinates, &series_to(order), order)
                    .map(|v| vec![v]),
            ),
            Job::Recursive(order) => {
                JobResult::Variant(self.variant(&coordinates, Path::Recursive, order, None, None))
            }
            Job::Magnus(order, segments) => JobResult::Variant(self.variant(
                &coordinates,
                Path::Magnus,
                order,
                Some(segments),
                None,
            )),
        });
        let mut expanded_variants = Vec::new();
        let mut recursive_variants = Vec::new();
        let mut variants = Vec::new();
        let mut first_error: Option<(usize, CodegenError)> = None;
        for result in results {
            match result {
                JobResult::Expanded(Ok(chain)) => expanded_variants.extend(chain),
                JobResult::Expanded(Err((order, e))) => {
                    // Report the lowest failing order, as a sequential run would.
                    if first_error.as_ref().is_none_or(|(o, _)| order < *o) {
                        first_error = Some((order, e));
                    }
                }
                JobResult::Variant(v) if v.path == Path::Recursive => recursive_variants.push(v),
                JobResult::Variant(v) => variants.push(v),
            }
        }
        if let Some((_, e)) = first_error {
            return Err(e);
        }
        let mut preferred = Vec::new();
        for &order in &self.orders {
            let take = |list: &mut Vec<GeneratedVariant>| {
                list.iter()
                    .position(|v| v.order == order)
                    .map(|i| list.swap_remove(i))
            };
            let expanded = take(&mut expanded_variants);
            let recursive = take(&mut recursive_variants);
            let choice = match (&expanded, &recursive) {
                (Some(e), Some(r)) if e.operations.emitted <= r.operations.emitted => {
                    Path::Expanded
                }
                (Some(_), None) => Path::Expanded,
                _ => Path::Recursive,
            };
            preferred.push((order, choice));
            if self.strategy == Strategy::Auto {
                variants.extend(if choice == Path::Expanded {
                    expanded
                } else {
                    recursive
                });
            } else {
                variants.extend(expanded);
                variants.extend(recursive);
            }
        }
        variants.sort_by_key(|v| (v.path, v.order, v.segments));
        format_variants(&mut variants);
        Ok(GeneratedModel {
            name: self.name.clone(),
            fields,
            coordinates,
            variants,
            preferred,
            generation_time: start.elapsed(),
            choice: Vec::new(),
            header: self.header.clone(),
        })
    }

    /// [`Model::auto_for`]: generates each candidate, keeps the cheapest.
    fn generate_auto(&self, tolerance: f64, theta: f64) -> Result<GeneratedModel, CodegenError> {
        let start = Instant::now();
        let coordinates = series::coordinates(&self.field_specs());
        let mut models = Vec::new();
        if self.tolerance_error.is_none() {
            let mut series_model = self.clone();
            series_model.auto = None;
            series_model.magnus.clear();
            series_model.expanded_orders = None;
            // Both strategies where they fit (the operation limit, the budget): the cost
            // decides between them, as between the series and Magnus.
            if !self.dynamics {
                series_model.strategy = Strategy::Both;
            }
            models.push(series_model.generate()?);
        }
        // The Magnus estimates, computed once while choosing the segments.
        let mut estimates: Vec<(usize, usize, f64)> = Vec::new();
        if !self.dynamics {
            self.validate_without_orders()?;
            for order in crate::magnus::ORDERS {
                if let Some((n, estimate)) =
                    crate::choice::magnus_segments_for(&coordinates, order, tolerance, theta)
                {
                    estimates.push((order, n, estimate));
                    let mut magnus_model = self.clone();
                    magnus_model.auto = None;
                    magnus_model.orders.clear();
                    magnus_model.expanded_orders = None;
                    magnus_model.magnus = vec![(order, n)];
                    models.push(magnus_model.generate()?);
                }
            }
        }
        let candidate = |v: &GeneratedVariant| Candidate {
            path: v.path,
            order: v.order,
            segments: v.segments,
            error: match v.segments {
                Some(n) => estimates
                    .iter()
                    .find(|&&(order, segments, _)| (order, segments) == (v.order, n))
                    .map_or(f64::INFINITY, |&(_, _, estimate)| estimate),
                None => ritz::reference::truncation::series_bound(theta, v.order),
            },
            cost: crate::choice::cost(v.operations.tip, v.tip_depth, v.tip_calls),
        };
        let mut ranked: Vec<(Candidate, usize, usize)> = models
            .iter()
            .enumerate()
            .flat_map(|(m, model)| {
                model
                    .variants
                    .iter()
                    .enumerate()
                    .map(move |(v, variant)| (m, v, variant))
            })
            .map(|(m, v, variant)| (candidate(variant), m, v))
            .collect();
        ranked.sort_by_key(|(c, _, _)| c.cost);
        let choice: Vec<Candidate> = ranked.iter().map(|(c, _, _)| c.clone()).collect();
        let Some(&(ref best, m, v)) = ranked.first() else {
            return Err(CodegenError::Tolerance(
                self.tolerance_error.clone().unwrap_or_else(|| {
                    format!("nothing meets the tolerance {tolerance:e} at ∫|K| = {theta} rad")
                }),
            ));
        };
        let mut chosen = models.swap_remove(m);
        let variant = chosen.variants.swap_remove(v);
        chosen.variants = vec![variant];
        chosen.preferred = match best.path {
            Path::Magnus => Vec::new(),
            path => vec![(best.order, path)],
        };
        chosen.choice = choice;
        chosen.generation_time = start.elapsed();
        Ok(chosen)
    }

    /// The expanded variants of `Auto` and of `Both` without a list of orders: order by
    /// order up to the first that does not fit (the limit, and for `Both` the budget),
    /// after which costs only grow.
    fn expanded_chain(
        &self,
        coordinates: &[CoordinateSpec],
        series_to: &(dyn Fn(usize) -> Series + Sync),
    ) -> Result<Vec<GeneratedVariant>, (usize, CodegenError)> {
        let mut chain = Vec::new();
        if self.strategy == Strategy::Recursive {
            return Ok(chain);
        }
        for &order in &self.orders {
            if expanded_hopeless(coordinates.len(), order, self.operation_limit) {
                break;
            }
            let v = self.expanded_variant(coordinates, &series_to(order), order);
            let fits = v.largest_part <= self.operation_limit
                && (self.strategy == Strategy::Auto
                    || v.operations.emitted <= self.expanded_budget);
            if !fits {
                break;
            }
            chain.push(v);
        }
        Ok(chain)
    }

    /// One listed expanded order (of [`Strategy::Expanded`] or
    /// [`Model::expanded_orders`]): an error when it does not fit.
    fn expanded_listed(
        &self,
        coordinates: &[CoordinateSpec],
        series: &Series,
        order: usize,
    ) -> Result<GeneratedVariant, (usize, CodegenError)> {
        let v = self.expanded_variant(coordinates, series, order);
        if v.largest_part > self.operation_limit {
            return Err((
                order,
                CodegenError::ExpandedTooLarge {
                    order,
                    operations: v.largest_part,
                    limit: self.operation_limit,
                },
            ));
        }
        if self.strategy == Strategy::Both && v.operations.emitted > self.expanded_budget {
            return Err((
                order,
                CodegenError::ExpandedOverBudget {
                    order,
                    operations: v.operations.emitted,
                    budget: self.expanded_budget,
                },
            ));
        }
        Ok(v)
    }

    fn expanded_variant(
        &self,
        coordinates: &[CoordinateSpec],
        series: &Series,
        order: usize,
    ) -> GeneratedVariant {
        self.variant(coordinates, Path::Expanded, order, None, Some(series))
    }

    /// Emits one variant (`series`: the expansion to `order`, for `expanded`).
    fn variant(
        &self,
        coordinates: &[CoordinateSpec],
        path: Path,
        order: usize,
        segments: Option<usize>,
        series: Option<&Series>,
    ) -> GeneratedVariant {
        let n = coordinates.len();
        let mut tally = Tally::default();
        // Recursive on linear trial functions: the power form, one program per station.
        let power_form = path == Path::Recursive && crate::power::applies(coordinates, order);
        match path {
            _ if path != Path::Recursive || power_form => {
                // One program per station: the pose is built first, so the pose
                // function's cone is the same whether or not the Jacobian follows it, and
                // `tip`/`at` are emitted from the programs of `tip_jacobian`/`jacobian_at`.
                let derivatives = match (path, series) {
                    (Path::Expanded, Some(series)) => {
                        Some(strategy::SeriesDerivatives::new(series))
                    }
                    (Path::Expanded, None) => Some(strategy::SeriesDerivatives::new(
                        &series::expand(coordinates, order),
                    )),
                    _ => None,
                };
                let inputs = match path {
                    Path::Magnus => emit::Inputs {
                        pose: "`R_ek` and `u_k` by the Magnus method",
                        ..emit::Inputs::coordinates()
                    },
                    _ => emit::Inputs::coordinates(),
                };
                let mut functions = Vec::new();
                for (pose_kind, jacobian_kind) in [
                    (FunctionKind::Tip, FunctionKind::TipJacobian),
                    (FunctionKind::At, FunctionKind::JacobianAt),
                ] {
                    let station = pose_kind.station();
                    let mut program = Program::new();
                    let outputs = match &derivatives {
                        Some(derivatives) => {
                            strategy::expanded_with(&mut program, derivatives, station)
                        }
                        None if power_form => crate::power::recursive_power(
                            &mut program,
                            coordinates,
                            order,
                            station,
                            true,
                        ),
                        None => crate::magnus::magnus(
                            &mut program,
                            coordinates,
                            order,
                            segments.expect("Magnus variants have segments"),
                            station,
                            true,
                        ),
                    };
                    let pose_only = strategy::Outputs {
                        pose: outputs.pose,
                        jacobian: Vec::new(),
                    };
                    for (kind, outputs) in [(pose_kind, &pose_only), (jacobian_kind, &outputs)] {
                        let f = emit::function(
                            &program,
                            kind,
                            outputs,
                            n,
                            self.operation_limit,
                            &inputs,
                        );
                        functions.push((kind, f));
                    }
                }
                // Recorded in the order of `FunctionKind::ALL`.
                functions.sort_by_key(|(kind, _)| FunctionKind::ALL.iter().position(|k| k == kind));
                for (kind, f) in functions {
                    tally.record(kind, f, (0, 0));
                }
            }
            _ => {
                // Two stages: the recursion (shared by the tip and the general-ξ function)
                // writes coefficient arrays; each function evaluates them at its station.
                for (jacobian, stage_name, kinds) in [
                    (false, "coefficients", [FunctionKind::Tip, FunctionKind::At]),
                    (
                        true,
                        "coefficients_with_jacobian",
                        [FunctionKind::TipJacobian, FunctionKind::JacobianAt],
                    ),
                ] {
                    let mut first = Program::new();
                    let sets = strategy::recursive(&mut first, coordinates, order, jacobian);
                    let (slots, units) = stage_slots(&first, &sets);
                    let (stage, _, _) = emit::coefficients_function(
                        &first,
                        stage_name,
                        &units,
                        n,
                        self.operation_limit,
                    );
                    let stage_ident = format_ident!("{}", stage_name);
                    let inputs = emit::Inputs {
                        array: "c",
                        call: Some(quote!(let c = Self::#stage_ident(q);)),
                        ..emit::Inputs::coordinates()
                    };
                    let shared = tally.record_stage(stage);
                    for kind in kinds {
                        let mut second = Program::new();
                        let outputs = strategy::evaluate_coefficients(
                            &mut second,
                            &first,
                            &sets,
                            &slots,
                            kind.station(),
                        );
                        let f = emit::function(&second, kind, &outputs, n, usize::MAX, &inputs);
                        tally.record(kind, f, shared);
                    }
                }
            }
        }
        if self.dynamics && path == Path::Recursive {
            self.directional_stage(coordinates, order, &mut tally);
        }
        let next_term = path != Path::Magnus && order < MAX_ORDER;
        if next_term {
            let mut program = Program::new();
            let outputs = strategy::next_term(&mut program, coordinates, order);
            let f = emit::function(
                &program,
                FunctionKind::NextTerm,
                &outputs,
                n,
                self.operation_limit,
                &emit::Inputs::coordinates(),
            );
            tally.record(FunctionKind::NextTerm, f, (0, 0));
        }
        let Tally {
            items,
            bodies,
            tip_calls,
            tip_depth,
            operations,
            largest_part,
            functions,
        } = tally;
        let type_name = format_ident!("{}", type_name(path, order, segments));
        let (n, order_lit) = (lit(n), lit(order));
        let path_ident = format_ident!("{}", capitalised(path.name()));
        let strategy_text = match segments {
            Some(s) => format!("{} strategy on {}", path.name(), plural(s, "segment")),
            None => format!("{} strategy", path.name()),
        };
        let doc = format!(
            " Model `{}` at order {order}, {strategy_text}: {} coordinates.",
            self.name, n
        );
        let directional = (self.dynamics && path == Path::Recursive).then(|| {
            quote! {
                fn directional_at(&self, xi: f64, q: &[f64], v: &[f64]) -> Option<[::ritz::Pose; 3]> {
                    Some(Self::directional_at(xi, ::ritz::support::fixed(q), ::ritz::support::fixed(v)))
                }
            }
        });
        let next_term_impl = next_term.then(|| {
            quote! {
                fn next_term(&self, q: &[f64]) -> Option<::ritz::Pose> {
                    Some(Self::next_term(::ritz::support::fixed(q)))
                }
            }
        });
        let tokens = quote! {
            #[doc = #doc]
            #[derive(Clone, Copy, Debug, Default)]
            pub struct #type_name;

            impl #type_name {
                /// Number of generalised coordinates.
                pub const N: usize = #n;
                #items
            }

            impl ::ritz::Kinematics for #type_name {
                fn order(&self) -> usize { #order_lit }
                fn path(&self) -> ::ritz::Path { ::ritz::Path::#path_ident }
                fn n_coordinates(&self) -> usize { #n }
                fn tip(&self, q: &[f64]) -> ::ritz::Pose {
                    Self::tip(::ritz::support::fixed(q))
                }
                fn at(&self, xi: f64, q: &[f64]) -> ::ritz::Pose {
                    Self::at(xi, ::ritz::support::fixed(q))
                }
                fn tip_jacobian(&self, q: &[f64], d_rotation: &mut [::ritz::nalgebra::Matrix3<f64>], d_displacement: &mut [::ritz::nalgebra::Vector3<f64>]) -> ::ritz::Pose {
                    Self::tip_jacobian(::ritz::support::fixed(q), ::ritz::support::fixed_mut(d_rotation), ::ritz::support::fixed_mut(d_displacement))
                }
                fn jacobian_at(&self, xi: f64, q: &[f64], d_rotation: &mut [::ritz::nalgebra::Matrix3<f64>], d_displacement: &mut [::ritz::nalgebra::Vector3<f64>]) -> ::ritz::Pose {
                    Self::jacobian_at(xi, ::ritz::support::fixed(q), ::ritz::support::fixed_mut(d_rotation), ::ritz::support::fixed_mut(d_displacement))
                }
                #directional
                #next_term_impl
            }
        };
        let header = format!(
            "// @generated {}: do not edit by hand.\n// Model `{}`, order {order}, {}: {} operations emitted; per call: tip {}, at {}, tip_jacobian {}, jacobian_at {}.\n\n",
            self.header,
            self.name,
            match segments {
                Some(s) => format!("{} on {}", path.name(), plural(s, "segment")),
                None => path.name().to_string(),
            },
            operations.emitted,
            operations.tip,
            operations.at,
            operations.tip_jacobian,
            operations.jacobian_at
        );
        GeneratedVariant {
            path,
            order,
            segments,
            operations,
            largest_part,
            functions,
            // Formatted later, only if kept (see `format_variants`).
            code: header + &tokens.to_string(),
            bodies,
            tip_calls,
            tip_depth,
        }
    }

    /// The directional stage of a model with dynamics: `coefficients_directional(q, v)`
    /// (the recursion on second-order jets) and `directional_at(ξ, q, v)`.
    fn directional_stage(&self, coordinates: &[CoordinateSpec], order: usize, tally: &mut Tally) {
        let n = coordinates.len();
        let mut first = Program::new();
        let sets = strategy::recursive_directional(&mut first, coordinates, order);
        let (slots, units) = stage_slots(&first, &sets);
        let (stage, _, _) = emit::coefficients_function(
            &first,
            "coefficients_directional",
            &units,
            2 * n,
            self.operation_limit,
        );
        let (n_lit, two_n) = (lit(n), lit(2 * n));
        let call = quote! {
            let mut qv = [0.0; #two_n];
            qv[..#n_lit].copy_from_slice(q);
            qv[#n_lit..].copy_from_slice(v);
            let c = Self::coefficients_directional(&qv);
        };
        let inputs = emit::Inputs {
            array: "c",
            call: Some(call),
            ..emit::Inputs::coordinates()
        };
        tally.record_stage(stage);
        let mut second = Program::new();
        let outputs = strategy::evaluate_coefficients(
            &mut second,
            &first,
            &sets,
            &slots,
            strategy::Station::General,
        );
        let f = emit::function(
            &second,
            FunctionKind::DirectionalAt,
            &outputs,
            n,
            usize::MAX,
            &inputs,
        );
        tally.record(FunctionKind::DirectionalAt, f, (0, 0));
    }

    /// Generates and writes `$OUT_DIR/<name>.rs`, for `ritz::include_model!("<name>")`.
    /// Prints `cargo:rerun-if-env-changed=OUT_DIR`... nothing else is read.
    pub fn write_to_out_dir(&self) -> Result<PathBuf, CodegenError> {
        let dir = std::env::var_os("OUT_DIR").ok_or(CodegenError::NoOutDir)?;
        self.write_to(FsPath::new(&dir))
    }

    /// Generates and writes `<dir>/<name>.rs` (only if its content changed).
    pub fn write_to(&self, dir: &FsPath) -> Result<PathBuf, CodegenError> {
        let model = self.generate()?;
        let path = dir.join(format!("{}.rs", self.name));
        write_if_changed(&path, &model.single_file())?;
        Ok(path)
    }
}

/// Formats the kept variants (`quote` tokens → `syn::File` → `prettyplease`, then the
/// straight-line bodies put in), on all
/// available cores: each variant's code holds its header, then its unformatted tokens.
fn format_variants(variants: &mut [GeneratedVariant]) {
    let threads = std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .min(variants.len().max(1));
    let chunk = variants.len().div_ceil(threads).max(1);
    std::thread::scope(|scope| {
        for part in variants.chunks_mut(chunk) {
            scope.spawn(move || {
                for v in part {
                    let split = v.code.find("\n\n").map_or(0, |i| i + 2);
                    let (header, source) = v.code.split_at(split);
                    let file: syn::File =
                        syn::parse_str(source).expect("emitted tokens parse as a Rust file");
                    let formatted = prettyplease::unparse(&file);
                    v.code = header.to_string()
                        + &emit::substitute_bodies(&formatted, &std::mem::take(&mut v.bodies));
                }
            });
        }
    });
}

/// `true` when the expanded form at `order` is not worth trying under `limit`: it has
/// one product per monomial `q^α` of degree ≤ `order` in `n` coordinates (`C(n + m, m)`
/// of them for a general field) in the pose alone, and several times that in `at` and
/// the Jacobians; above `limit / 8` monomials it has never fitted (the catalogue's
/// `planar` order 8 and `spatial` order 5 exceed their budget), and expanding it would
/// take long before the check.
fn expanded_hopeless(n: usize, order: usize, limit: usize) -> bool {
    let mut monomials: f64 = 1.0;
    for k in 1..=order {
        monomials = monomials * (n + k) as f64 / k as f64;
    }
    monomials > limit as f64 / 8.0
}

/// One unit of a model's generation.
enum Job {
    ExpandedChain,
    Expanded(usize),
    Recursive(usize),
    Magnus(usize, usize),
}

enum JobResult {
    Expanded(Result<Vec<GeneratedVariant>, (usize, CodegenError)>),
    Variant(GeneratedVariant),
}

/// Runs `work` on every job, on all available cores (each thread takes the next job
/// not yet taken); results in the order of `jobs`.
fn run_jobs<J: Sync, R: Send>(jobs: &[J], work: impl Fn(&J) -> R + Sync) -> Vec<R> {
    use std::sync::atomic::{AtomicUsize, Ordering};
    let threads = std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .min(jobs.len().max(1));
    let next = AtomicUsize::new(0);
    let mut results: Vec<(usize, R)> = std::thread::scope(|scope| {
        let handles: Vec<_> = (0..threads)
            .map(|_| {
                scope.spawn(|| {
                    let mut done = Vec::new();
                    loop {
                        let index = next.fetch_add(1, Ordering::Relaxed);
                        let Some(job) = jobs.get(index) else {
                            return done;
                        };
                        done.push((index, work(job)));
                    }
                })
            })
            .collect();
        handles
            .into_iter()
            .flat_map(|h| h.join().expect("a generation job panicked"))
            .collect()
    });
    results.sort_by_key(|(index, _)| *index);
    results.into_iter().map(|(_, r)| r).collect()
}

/// Writes `contents` to `path` unless it already holds exactly that (prost's
/// `write_file_if_changed`), through a temporary file so readers never see half a file.
pub fn write_if_changed(path: &FsPath, contents: &str) -> Result<bool, CodegenError> {
    if std::fs::read(path).is_ok_and(|old| old == contents.as_bytes()) {
        return Ok(false);
    }
    let io = |error| CodegenError::Io {
        path: path.to_path_buf(),
        error,
    };
    if let Some(parent) = path.parent() {
        std::fs::create_dir_all(parent).map_err(io)?;
    }
    let temporary = path.with_extension("rs.tmp");
    std::fs::write(&temporary, contents).map_err(io)?;
    std::fs::rename(&temporary, path).map_err(io)?;
    Ok(true)
}

impl GeneratedModel {
    /// The model-level items: coordinates, fields and `MODEL`; `includes` are the
    /// variant files (catalogue layout) or `None` for one self-contained file.
    fn model_items(&self, include_dir: Option<&str>) -> String {
        let n = self.coordinates.len();
        let field_tokens = self.fields.iter().map(|f| {
            let field = format_ident!("{}", format!("{:?}", f.field));
            let basis = format_ident!("{}", format!("{:?}", f.basis));
            let modes = lit(f.modes);
            quote!(::ritz::FieldSpec { field: ::ritz::Field::#field, basis: ::ritz::Basis::#basis, modes: #modes })
        });
        let n_fields = lit(self.fields.len());
        let n = lit(n);
        let coordinate_tokens = self.coordinates.iter().map(|c| {
            let field = format_ident!("{}", format!("{:?}", c.field));
            let mode = lit(c.mode);
            let power = c
                .trial
                .coeffs()
                .iter()
                .map(|r| emit::literal(rational::to_f64(r)));
            let exact = c.trial.coeffs().iter().map(rational::to_exact_string);
            let chebyshev = c.trial.to_chebyshev();
            let chebyshev = chebyshev.iter().map(|r| emit::literal(rational::to_f64(r)));
            quote! {
                ::ritz::Coordinate {
                    field: ::ritz::Field::#field,
                    mode: #mode,
                    power: ::std::borrow::Cow::Borrowed(&[#(#power),*]),
                    power_exact: ::std::borrow::Cow::Borrowed(&[#(#exact),*]),
                    chebyshev: ::std::borrow::Cow::Borrowed(&[#(#chebyshev),*]),
                }
            }
        });
        let variant_token = |v: &GeneratedVariant| {
            let path = format_ident!("{}", capitalised(v.path.name()));
            let order = lit(v.order);
            let Operations {
                tip,
                at,
                tip_jacobian,
                jacobian_at,
                emitted,
            } = v.operations;
            let [tip, at, tip_jacobian, jacobian_at, emitted] =
                [tip, at, tip_jacobian, jacobian_at, emitted].map(lit);
            let lines = lit(v.lines());
            let ty = format_ident!("{}", v.type_name());
            let segments = match v.segments {
                Some(s) => {
                    let s = lit(s);
                    quote!(Some(#s))
                }
                None => quote!(None),
            };
            quote! {
                ::ritz::Variant {
                    path: ::ritz::Path::#path,
                    order: #order,
                    segments: #segments,
                    operations: ::ritz::Operations { tip: #tip, at: #at, tip_jacobian: #tip_jacobian, jacobian_at: #jacobian_at, emitted: #emitted },
                    lines: #lines,
                    kinematics: &#ty,
                }
            }
        };
        let variant_tokens = self
            .variants
            .iter()
            .filter(|v| v.segments.is_none())
            .map(variant_token);
        let magnus_tokens: Vec<TokenStream> = self
            .variants
            .iter()
            .filter(|v| v.segments.is_some())
            .map(variant_token)
            .collect();
        let preferred_tokens = self.preferred.iter().map(|(order, path)| {
            let order = lit(*order);
            let path = format_ident!("{}", capitalised(path.name()));
            quote!((#order, ::ritz::Path::#path))
        });
        let name = &self.name;
        let includes = include_dir.map(|dir| {
            let files = self
                .variants
                .iter()
                .map(|v| format!("{dir}/{}.rs", v.file_stem()));
            quote!(#(include!(#files);)*)
        });
        let doc = format!(
            " Fields {}; {} coordinates, field-major.",
            self.fields
                .iter()
                .map(|f| format!("{} ({}, {} modes)", f.field, f.basis, f.modes))
                .collect::<Vec<_>>()
                .join(", "),
            n
        );
        let tokens = quote! {
            #[doc = #doc]
            pub const N: usize = #n;

            /// The active fields with their bases and modes.
            pub static FIELDS: [::ritz::FieldSpec; #n_fields] = [#(#field_tokens),*];

            /// Each coordinate's trial function, exact and rounded.
            pub static COORDINATES: [::ritz::Coordinate; #n] = [#(#coordinate_tokens),*];

            /// The model and its compiled variants.
            pub static MODEL: ::ritz::ModelInfo = ::ritz::ModelInfo {
                name: #name,
                fields: &FIELDS,
                coordinates: &COORDINATES,
                variants: &[#(#variant_tokens),*],
                magnus: &[#(#magnus_tokens),*],
                preferred: &[#(#preferred_tokens),*],
            };

            #includes
        };
        emit::format_file(tokens)
    }

    fn header_line(&self) -> String {
        format!("// @generated {}: do not edit by hand.\n", self.header)
    }

    /// One self-contained file (for `OUT_DIR`): `pub mod <name> { … }`.
    pub fn single_file(&self) -> String {
        let mut body = self.model_items(None);
        for v in &self.variants {
            body.push('\n');
            body.push_str(&v.code);
        }
        let indented: String = body
            .lines()
            .map(|l| {
                if l.is_empty() {
                    "\n".to_string()
                } else {
                    format!("    {l}\n")
                }
            })
            .collect();
        format!(
            "{}\n/// Generated model `{}`.\npub mod {} {{\n{}}}\n",
            self.header_line(),
            self.name,
            self.name,
            indented
        )
    }

    /// The catalogue layout: `<name>.rs` (model items, `include!`s) and
    /// `<name>/<strategy>_<order>.rs`, paths relative to the catalogue directory.
    pub fn files(&self) -> Vec<(PathBuf, String)> {
        let mut files = vec![(
            PathBuf::from(format!("{}.rs", self.name)),
            format!(
                "{}\n{}",
                self.header_line(),
                self.model_items(Some(&self.name))
            ),
        )];
        for v in &self.variants {
            files.push((
                PathBuf::from(format!("{}/{}.rs", self.name, v.file_stem())),
                v.code.clone(),
            ));
        }
        files
    }

    /// Total operations over every variant.
    pub fn total_operations(&self) -> usize {
        self.variants.iter().map(|v| v.operations.emitted).sum()
    }

    /// A Markdown table: each variant's operation counts, largest function and lines.
    pub fn report(&self) -> String {
        let mut s = format!(
            "### `{}`\n\n{} coordinates; generated in {:.1} ms; {} operations in all.\n\n| strategy | order | emitted | tip | at | tip_jacobian | jacobian_at | largest fn | fns | lines |\n|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n",
            self.name,
            self.coordinates.len(),
            self.generation_time.as_secs_f64() * 1e3,
            self.total_operations()
        );
        for v in self.variants.iter().filter(|v| v.segments.is_none()) {
            let o = v.operations;
            s += &format!(
                "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
                v.path.name(),
                v.order,
                o.emitted,
                o.tip,
                o.at,
                o.tip_jacobian,
                o.jacobian_at,
                v.largest_part,
                v.functions,
                v.lines()
            );
        }
        let magnus: Vec<&GeneratedVariant> = self
            .variants
            .iter()
            .filter(|v| v.segments.is_some())
            .collect();
        if !magnus.is_empty() {
            s += "\nMagnus on SE(3) (order of the method, equal segments of `[0, ξ]`); besides the\noperations, 3 `ritz::se3` calls per segment in `tip`, `at` and 6 in the Jacobian functions.\n\n| order | segments | emitted | tip | at | tip_jacobian | jacobian_at | largest fn | fns | lines |\n|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n";
            for v in magnus {
                let o = v.operations;
                s += &format!(
                    "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
                    v.order,
                    v.segments.unwrap_or(0),
                    o.emitted,
                    o.tip,
                    o.at,
                    o.tip_jacobian,
                    o.jacobian_at,
                    v.largest_part,
                    v.functions,
                    v.lines()
                );
            }
        }
        s
    }
}
