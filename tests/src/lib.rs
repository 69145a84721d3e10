//! Shared helpers of the ritz test suite: deterministic random strain fields, pose
//! comparisons and the exact reference for catalogue models.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use ritz::exact::{self, RitzField};
use ritz::nalgebra::Matrix3;
use ritz::{Coordinate, Pose};

/// `f64` machine epsilon.
pub const EPSILON: f64 = f64::EPSILON;

/// A deterministic generator for test case `seed`.
pub fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

/// A random direction in coordinate space, entries uniform in `[−1, 1]`, scaled so that
/// the total rotation `∫_0^1 |K| dξ` is 1 (or, without curvature, the largest entry).
pub fn random_direction(rng: &mut ChaCha8Rng, coordinates: &[Coordinate]) -> Vec<f64> {
    let q: Vec<f64> = coordinates
        .iter()
        .map(|_| rng.random_range(-1.0..1.0))
        .collect();
    let theta = total_rotation(coordinates, &q);
    let scale = if theta > 0.0 {
        theta
    } else {
        q.iter().fold(0.0f64, |m, v| m.max(v.abs()))
    };
    q.iter().map(|v| v / scale).collect()
}

/// `∫_0^1 |K(ξ)| dξ` by a 64-point midpoint rule (accurate enough to scale fields).
pub fn total_rotation(coordinates: &[Coordinate], q: &[f64]) -> f64 {
    let field = RitzField { coordinates, q };
    let n = 64;
    (0..n)
        .map(|i| {
            let xi = (i as f64 + 0.5) / n as f64;
            ritz::exact::StrainField::strain(&field, xi)
                .curvature
                .norm()
        })
        .sum::<f64>()
        / n as f64
}

/// `s · q`.
pub fn scaled(q: &[f64], s: f64) -> Vec<f64> {
    q.iter().map(|v| v * s).collect()
}

/// The exact reference pose of a Ritz field at `ξ`.
pub fn exact_pose(coordinates: &[Coordinate], q: &[f64], xi: f64) -> Pose {
    exact::pose(&RitzField { coordinates, q }, xi).pose
}

/// Largest entrywise difference of two poses.
pub fn pose_difference(a: &Pose, b: &Pose) -> f64 {
    let r = (a.rotation - b.rotation).abs().max();
    let u = (a.displacement - b.displacement).abs().max();
    r.max(u)
}

/// `‖RᵀR − I‖` (largest entry).
pub fn orthogonality_defect(r: &Matrix3<f64>) -> f64 {
    (r.transpose() * r - Matrix3::identity()).abs().max()
}

/// Least-squares slope of `log y` against `log x`.
pub fn log_log_slope(points: &[(f64, f64)]) -> f64 {
    let n = points.len() as f64;
    let (sx, sy) = points
        .iter()
        .fold((0.0, 0.0), |(a, b), (x, y)| (a + x.ln(), b + y.ln()));
    let (mx, my) = (sx / n, sy / n);
    let (num, den) = points.iter().fold((0.0, 0.0), |(a, b), (x, y)| {
        let dx = x.ln() - mx;
        (a + dx * (y.ln() - my), b + dx * dx)
    });
    num / den
}
pub mod spin_up_reference;
