//! Strategy and order from a tolerance: the cheapest configuration whose error bound
//! (truncated series) or estimate (Magnus) meets it at the largest expected `∫|K|`.
//!
//! Cost is counted at generation time, from `tip`: [`cost`] takes the larger of its
//! operations and [`LATENCY`] times its critical path, and counts each call into
//! `ritz::se3` as [`CALL_COST`] operations.

use crate::series::CoordinateSpec;

/// Operations one `ritz::se3` call costs (it evaluates `sin` and `cos`). Fitted on the
/// tip medians of docs/BENCHMARKS.md (2-core AMD EPYC, 2026-12-13, 21:24 UTC run; the 83
/// configurations of all three models with more than 50 operations, series and Magnus,
/// least squares of the log of predicted/measured): 0.29 ns a unit of [`cost`], a call
/// about 94 units.
pub const CALL_COST: usize = 94;

/// Operations' worth of one step of the critical path: a function whose chain of
/// dependent operations is long cannot use the core's parallel units, and takes about
/// `LATENCY` times its depth. Fitted on the same run: with it the squared log error of
/// the prediction halves (1.03 against 2.33 for operations alone), predicted/measured
/// stays within 0.62–1.31, and the long serial chains of the recursion on a single
/// constant field (`rollup`) stop looking cheaper than the expanded sums.
pub const LATENCY: usize = 4;

/// Segment counts the choice tries for Magnus (powers of two).
pub const MAGNUS_SEGMENTS: [usize; 7] = [1, 2, 4, 8, 16, 32, 64];

/// The cost of a configuration, `max(operations, LATENCY · depth) + CALL_COST · calls`
/// of its `tip`: the operations or the critical path (in operations, first stage
/// included), whichever bounds the time, plus each distinct call into `ritz::se3` (three
/// per Magnus segment, fewer where segments share the argument, as for constant
/// curvature).
pub fn cost(tip_operations: usize, tip_depth: usize, tip_calls: usize) -> usize {
    tip_operations.max(LATENCY * tip_depth) + tip_calls * CALL_COST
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
