//! Strategy and order from a tolerance: the cheapest configuration whose error bound
//! (truncated series) or estimate (Magnus) meets it at the largest expected `∫|K|`.
//!
//! Cost is counted at generation time, in operations of `tip`, with each call into
//! `ritz::se3` (three per Magnus segment) counted as [`CALL_COST`] operations.

use ritz::Path;

use crate::series::CoordinateSpec;

/// Operations one `ritz::se3` call costs, calibrated on docs/BENCHMARKS.md (2-core AMD
/// EPYC, 2026-12-13): `rollup` `magnus_4_8` tip 139 ns for 225 operations and 24 calls,
/// against `expanded_32` tip 44.6 ns for 170 operations (0.26 ns an operation), leaves
/// 3.4 ns a call, about 13 operations.
pub const CALL_COST: usize = 13;

/// Segment counts the choice tries for Magnus (powers of two).
pub const MAGNUS_SEGMENTS: [usize; 7] = [1, 2, 4, 8, 16, 32, 64];

/// The cost of a configuration: its `tip` operations, plus [`CALL_COST`] for each of the
/// three `ritz::se3` calls per Magnus segment.
pub fn cost(path: Path, tip_operations: usize, segments: Option<usize>) -> usize {
    match (path, segments) {
        (Path::Magnus, Some(n)) => tip_operations + 3 * n * CALL_COST,
        _ => tip_operations,
    }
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
