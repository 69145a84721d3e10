//! Strategy and order from a tolerance: the cheapest configuration whose error bound
//! (truncated series) or estimate (Magnus) meets it at the largest expected `∫|K|`.
//!
//! Cost is counted at generation time, in operations of `tip`, with each call into
//! `ritz::se3` counted as [`CALL_COST`] operations.

use ritz::Path;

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

/// The error bound or estimate of a configuration at `θ = ∫|K|`: THEORY.md's
/// `Σ_{j>m} θ^j/j!` for the truncated series, [`crate::magnus::error_estimate`] for
/// Magnus (order `order` on `segments` segments).
pub fn error_bound(
    coordinates: &[CoordinateSpec],
    path: Path,
    order: usize,
    segments: Option<usize>,
    theta: f64,
) -> f64 {
    match (path, segments) {
        (Path::Magnus, Some(n)) => crate::magnus::error_estimate(coordinates, order, n, theta),
        _ => ritz::truncation::series_bound(theta, order),
    }
}

/// The fewest Magnus segments (of [`MAGNUS_SEGMENTS`]) whose estimate meets `tolerance`
/// at `θ`, for a method of `order` (4 or 6).
pub fn magnus_segments_for(
    coordinates: &[CoordinateSpec],
    order: usize,
    tolerance: f64,
    theta: f64,
) -> Option<usize> {
    MAGNUS_SEGMENTS
        .into_iter()
        .find(|&n| crate::magnus::error_estimate(coordinates, order, n, theta) <= tolerance)
}
