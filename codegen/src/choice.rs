//! Strategy and order from a tolerance: the cheapest configuration whose error bound
//! (truncated series) or estimate (Magnus) meets it at the largest expected `∫|K|`.
//!
//! Cost is counted at generation time, in operations of `tip`, with each call into
//! `ritz::se3` counted as [`CALL_COST`] operations.

use crate::series::CoordinateSpec;

/// Operations one `ritz::se3` call costs (it evaluates `sin` and `cos`). Fitted on the
/// tip medians of docs/BENCHMARKS.md (2-core AMD EPYC, 2026-12-13; 61 configurations
/// of all three models, series and Magnus, least squares of relative error): 0.33 ns an
/// operation and 31 ns a distinct call, about 94 operations (median predicted/measured
/// 0.93, extremes 0.44 and 1.48).
pub const CALL_COST: usize = 94;

/// Segment counts the choice tries for Magnus (powers of two).
pub const MAGNUS_SEGMENTS: [usize; 7] = [1, 2, 4, 8, 16, 32, 64];

/// The cost of a configuration: its `tip` operations, plus [`CALL_COST`] for each
/// distinct call into `ritz::se3` (three per Magnus segment, fewer where segments share
/// the argument, as for constant curvature).
pub fn cost(tip_operations: usize, tip_calls: usize) -> usize {
    tip_operations + tip_calls * CALL_COST
}

/// The fewest Magnus segments (of [`MAGNUS_SEGMENTS`]) whose estimate
/// ([`crate::magnus::error_estimate`]) meets `tolerance` at `θ`, for a method of `order`
/// (4 or 6), with that estimate.
pub fn magnus_segments_for(
    coordinates: &[CoordinateSpec],
    order: usize,
    tolerance: f64,
    theta: f64,
) -> Option<(usize, f64)> {
    MAGNUS_SEGMENTS.into_iter().find_map(|n| {
        let estimate = crate::magnus::error_estimate(coordinates, order, n, theta);
        (estimate <= tolerance).then_some((n, estimate))
    })
}
