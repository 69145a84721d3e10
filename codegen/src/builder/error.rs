//! [`CodegenError`]: why a model cannot be generated.

use std::fmt;
use std::path::PathBuf;

use ritz::Field;

use super::MAX_ORDER;

/// Why a model cannot be generated.
#[derive(Debug)]
#[non_exhaustive]
pub enum CodegenError {
    /// Two settings contradict each other (named by their setters, e.g. `auto_for` and
    /// `order`): rejected whichever order they were set in.
    Conflict {
        first: &'static str,
        second: &'static str,
        reason: &'static str,
    },
    /// [`crate::Model::runtime_crate`] is not a plain path (`::ritz`, `::my_reexport::ritz`).
    RuntimeCrate(String),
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
    /// [`crate::Model::expanded_orders`]: an order whose expanded variant exceeds the budget.
    ExpandedOverBudget {
        order: usize,
        operations: usize,
        budget: usize,
    },
    /// [`crate::Model::expanded_orders`] names an order the model does not have.
    ExpandedOrder(usize),
    /// A Magnus variant other than order 4 or 6 on at least one segment.
    Magnus { order: usize, segments: usize },
    /// [`crate::Model::order_for`]: no order up to `MAX_ORDER` meets the tolerance, or bad input.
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
            CodegenError::Conflict {
                first,
                second,
                reason,
            } => write!(f, "`{first}` conflicts with `{second}`: {reason}"),
            CodegenError::RuntimeCrate(path) => write!(
                f,
                "runtime crate path {path:?} is not a plain path such as `::ritz` or `::my_reexport::ritz`"
            ),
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
