//! Every catalogue model, order and strategy against the exact reference: the error falls
//! with slope `m + 1`, `R_ekᵀ R_ek − I` is `O(ε^(m+1))`, the strategies agree with each
//! other and with the generic evaluator, and the Jacobians match finite differences.

use ritz::nalgebra::{Matrix3, Vector3};
use ritz::reference::generic::GenericEvaluator;
use ritz::reference::truncation::series_bound;
use ritz::{Kinematics, ModelInfo, Path};
use ritz_tests::{
    EPSILON, exact_pose, log_log_slope, orthogonality_defect, pose_difference, random_direction,
    rng, scaled, total_rotation,
};

const WINDOW: (f64, f64) = (1e-10, 1e-4);

/// Error of `kinematics` against the exact reference at amplitude `s` along `direction`.
fn error_at(
    model: &ModelInfo,
    kinematics: &dyn Kinematics,
    direction: &[f64],
    s: f64,
    xi: f64,
) -> (f64, f64) {
    let q = scaled(direction, s);
    let pose = if xi == 1.0 {
        kinematics.tip(&q)
    } else {
        kinematics.at(xi, &q)
    };
    let reference = exact_pose(model.coordinates, &q, xi);
    (
        pose_difference(&pose, &reference),
        orthogonality_defect(&pose.rotation),
    )
}

/// The amplitude in `[1e-8, upper]` where `error` (increasing) crosses `target`, by
/// bisection on `log s`.
fn amplitude_for(error: impl Fn(f64) -> f64, target: f64, upper: f64) -> f64 {
    let (mut lo, mut hi) = (1e-8f64, upper);
    for _ in 0..60 {
        let mid = (lo * hi).sqrt();
        if error(mid) < target {
            lo = mid
        } else {
            hi = mid
        }
    }
    (lo * hi).sqrt()
}

#[test]
fn error_falls_with_slope_order_plus_one_for_every_variant() {
    let mut report = Vec::new();
    let mut failures = Vec::new();
    let mut skipped = Vec::new();
    let mut checked = 0;
    for model in ritz_catalogue::catalogue() {
        for variant in model.variants {
            let m = variant.order;
            for (case, xi) in [(0u64, 1.0), (1, 0.7)] {
                let mut rng = rng(1000 * m as u64 + case);
                let direction = random_direction(&mut rng, model.coordinates);
                let error = |s: f64| error_at(model, variant.kinematics, &direction, s, xi).0;
                let s_lo = amplitude_for(error, WINDOW.0, 20.0);
                let s_hi = amplitude_for(error, WINDOW.1, 20.0);
                let points: Vec<(f64, f64)> = (0..6)
                    .map(|k| {
                        let s = s_lo * (s_hi / s_lo).powf(k as f64 / 5.0);
                        (s, error(s))
                    })
                    .collect();
                let slope = log_log_slope(&points);
                // Orthogonality defect, O(ε^(m+1)), checked two ways:
                // (a) below the THEORY.md bound: with b = Σ_{j>m} θ^j/j!, θ = ∫|K|,
                //     ‖R^(m) − R‖ ≤ b so ‖R^(m)ᵀ R^(m) − I‖ ≤ 2b + b², at every amplitude;
                // (b) its log–log slope is at least m + 1 where the leading term dominates
                //     and rounding does not (defect in [1e-13, 1e-10]). That regime exists
                //     in f64 only up to order 10: beyond, the defect reaches rounding before
                //     θ is small (planar: the leading term carries a factor cos θ).
                let defect = |s: f64| error_at(model, variant.kinematics, &direction, s, xi).1;
                let (d_lo, d_hi) = (defect(s_lo), defect(s_hi));
                // 2 % over the midpoint-rule value of ∫|K|, which can fall short where K changes sign.
                let theta_unit = 1.02 * total_rotation(model.coordinates, &direction);
                for &(s, _) in &points {
                    let b = series_bound(theta_unit * s, m);
                    let d = defect(s);
                    if d > 2.0 * b + b * b + 64.0 * EPSILON {
                        failures.push(format!(
                            "{} {} order {m}: defect {d:e} above the bound {:e}",
                            model.name,
                            variant.path.name(),
                            2.0 * b + b * b
                        ));
                    }
                }
                // The slope check (b) where it applies; otherwise the reason it is skipped,
                // reported with the results.
                let defect_slope: Result<f64, String> = if m > 10 {
                    Err(format!("order {m} > 10: the defect reaches rounding first"))
                } else if d_hi <= 1e-10 {
                    Err(format!(
                        "the defect at the largest amplitude, {d_hi:.1e}, stays below 1e-10"
                    ))
                } else {
                    let (a, b) = (
                        amplitude_for(defect, 1e-13, s_hi),
                        amplitude_for(defect, 1e-10, s_hi),
                    );
                    let points: Vec<(f64, f64)> = (0..5)
                        .map(|k| a * (b / a).powf(k as f64 / 4.0))
                        .map(|s| (s, defect(s)))
                        .collect();
                    Ok(log_log_slope(&points))
                };
                let label = format!("{:8} {:9} m={m:2} xi={xi}", model.name, variant.path.name());
                let defect_text = match &defect_slope {
                    Ok(slope) => format!("defect slope {slope:.2}"),
                    Err(reason) => {
                        skipped.push(format!("{label}: defect slope not checked: {reason}"));
                        "defect slope not checked".to_string()
                    }
                };
                report.push(format!(
                    "{label}: slope {slope:6.3} (want {}), amplitudes {s_lo:.3e}..{s_hi:.3e}, defect {d_lo:.1e}..{d_hi:.1e}, {defect_text}",
                    m + 1
                ));
                if (slope - (m as f64 + 1.0)).abs() > 0.3 {
                    failures.push(format!(
                        "{} {} order {m}: slope {slope}",
                        model.name,
                        variant.path.name()
                    ));
                }
                if let Ok(d) = defect_slope {
                    checked += 1;
                    // A NaN slope (a zero defect in the window) fails too.
                    if d.is_nan() || d < m as f64 + 0.7 {
                        failures.push(format!(
                            "{} {} order {m}: orthogonality defect slope {d} below m + 1",
                            model.name,
                            variant.path.name()
                        ));
                    }
                }
            }
        }
    }
    println!("{}", report.join("\n"));
    println!(
        "orthogonality defect slope: checked in {checked} cases, not checked in {}:\n{}",
        skipped.len(),
        skipped.join("\n")
    );
    assert!(checked > 0, "the defect slope was never checked");
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn expanded_recursive_and_generic_agree_to_rounding() {
    let mut worst = 0.0f64;
    for model in ritz_catalogue::catalogue() {
        for order in model.all_orders() {
            let mut generic =
                GenericEvaluator::new(model.coordinates, order).expect("order in range");
            for case in 0..3u64 {
                let mut rng = rng(77 + case);
                let q = random_direction(&mut rng, model.coordinates);
                for xi in [1.0, 0.37] {
                    let reference = generic.pose(xi, &q);
                    let scale = generic.term_magnitude();
                    for path in [Path::Expanded, Path::Recursive] {
                        let Some(variant) = model.variant(path, order) else {
                            continue;
                        };
                        let pose = if xi == 1.0 {
                            variant.kinematics.tip(&q)
                        } else {
                            variant.kinematics.at(xi, &q)
                        };
                        let difference = pose_difference(&pose, &reference);
                        let allowed = 32.0 * EPSILON * scale;
                        worst = worst.max(difference / allowed);
                        assert!(
                            difference <= allowed,
                            "{} {} order {order} at xi {xi}: differs from generic by {difference:e} > 32 eps Σ|terms| = {allowed:e}",
                            model.name,
                            path.name()
                        );
                    }
                }
            }
        }
    }
    println!("largest difference / (32 eps Σ|terms|) = {worst:.3}");
}

#[test]
fn jacobians_match_central_differences() {
    for model in ritz_catalogue::catalogue() {
        let n = model.coordinates.len();
        for variant in model.variants {
            let k = variant.kinematics;
            let mut rng = rng(5 + variant.order as u64);
            let q = scaled(&random_direction(&mut rng, model.coordinates), 0.8);
            for xi in [1.0, 0.61] {
                let mut d_rotation = vec![Matrix3::zeros(); n];
                let mut d_displacement = vec![Vector3::zeros(); n];
                let pose = if xi == 1.0 {
                    k.tip_jacobian(&q, &mut d_rotation, &mut d_displacement)
                } else {
                    k.jacobian_at(xi, &q, &mut d_rotation, &mut d_displacement)
                };
                let plain = if xi == 1.0 { k.tip(&q) } else { k.at(xi, &q) };
                assert!(
                    pose_difference(&pose, &plain) < 1e-14,
                    "{} {}: pose of the Jacobian function",
                    model.name,
                    variant.path
                );
                let h = 1e-6;
                for i in 0..n {
                    let mut plus = q.clone();
                    let mut minus = q.clone();
                    plus[i] += h;
                    minus[i] -= h;
                    let (a, b) = if xi == 1.0 {
                        (k.tip(&plus), k.tip(&minus))
                    } else {
                        (k.at(xi, &plus), k.at(xi, &minus))
                    };
                    let fd_r = (a.rotation - b.rotation) / (2.0 * h);
                    let fd_u = (a.displacement - b.displacement) / (2.0 * h);
                    let error = (fd_r - d_rotation[i])
                        .abs()
                        .max()
                        .max((fd_u - d_displacement[i]).abs().max());
                    let scale = 1.0 + d_rotation[i].abs().max().max(d_displacement[i].abs().max());
                    assert!(
                        error < 1e-7 * scale,
                        "{} {} order {} xi {xi}: column {i} differs from central differences by {error:e}",
                        model.name,
                        variant.path,
                        variant.order
                    );
                }
            }
        }
    }
}
