//! `ritz` / `ritz demo`: for each catalogue model, the tip pose of every compiled order
//! (the builder's preferred strategy) against the exact reference, for one fixed strain
//! field of moderate amplitude.
//!
//! # The strain field
//! Deterministic, the same on every run, derived from the model's coordinates:
//!
//! - curvature coordinate of field `K_f`, mode `k`: `s · a_f · (−1/2)^k` with
//!   `a_K1 = 1/2`, `a_K2 = 3/4`, `a_K3 = 1`; the scale `s` makes `∫_0^1 |K| dξ = 1 rad`,
//!   and each value is then rounded to 3 significant digits (so the printed `q` is
//!   exactly the `q` used, and can be passed to `ritz eval`);
//! - shear coordinate of `φ12` (`φ13`), mode `k`: `0.05 · (−1/2)^k` (`−0.03 · (−1/2)^k`).
//!
//! For the catalogue this gives `planar`: `q = [1, −0.5, 0.25, 0.05, −0.025, 0.0125]`
//! (`K3 = P0 − P1/2 + P2/4 > 0`, mean 1); `rollup`: `q = [1]` (`K3 ≡ 1`, a tip rotation of
//! 1 rad); `spatial`: `q = [0.371, −0.186, 0.557, −0.279, 0.743, −0.371, 0.05, −0.025,
//! −0.03, 0.015]`.
//!
//! The error is the max-abs entrywise difference over `R_ek` and `u_k` at the tip; the
//! orthogonality defect is the max-abs entry of `R_ekᵀ R_ek − I`.

use std::io::{self, Write};

use ritz::nalgebra::Matrix3;
use ritz::reference::exact::{self, RitzField, StrainField};
use ritz::{Field, ModelInfo, Pose};

/// Below this the error is taken to be at the rounding level.
const ROUNDING: f64 = 1e-13;

/// Writes the demo table to `out`.
pub fn run(out: &mut impl Write) -> io::Result<()> {
    writeln!(
        out,
        "ritz kinematics demo: tip pose of each catalogue model, order by order, against the exact reference"
    )?;
    writeln!(
        out,
        "(tip error: max |entry| of R_ek, u_k at ξ = 1; u error: of u_k alone; defect: max |entry| of RᵀR − I)"
    )?;
    let mut notes = Vec::new();
    for model in ritz_catalogue::catalogue() {
        writeln!(out)?;
        let q = demo_q(model);
        let field = RitzField {
            coordinates: model.coordinates,
            q: &q,
        };
        let reference = exact::pose(&field, 1.0).pose;
        writeln!(
            out,
            "{}: {} ({}), ∫|K|dξ = {:.3} rad, --q={}",
            model.name,
            fields(model),
            basis(model),
            total_rotation(&field),
            q.iter().map(f64::to_string).collect::<Vec<_>>().join(",")
        )?;
        writeln!(out, "  order  strategy   tip error    u error     defect")?;
        let mut previous: Option<(usize, f64)> = None;
        for order in model.all_orders() {
            let Some(variant) = model.preferred_variant(order) else {
                continue;
            };
            let pose = variant.kinematics.tip(&q);
            let error = max_abs_difference(&pose, &reference);
            let u_error = (pose.displacement - reference.displacement).amax();
            let defect = orthogonality_defect(&pose.rotation);
            writeln!(
                out,
                "  {order:>5}  {:<9}  {:>9}  {:>9}  {:>9}",
                variant.path.name(),
                scientific(error),
                scientific(u_error),
                scientific(defect)
            )?;
            if let Some((m, e)) = previous
                && error > e
                && error > ROUNDING
            {
                notes.push(format!(
                    "{}: the error rose from order {m} to order {order}",
                    model.name
                ));
            }
            previous = Some((order, error));
        }
    }
    writeln!(out)?;
    if notes.is_empty() {
        writeln!(
            out,
            "In every model the tip error falls with order, down to the rounding level."
        )?;
    } else {
        for note in notes {
            writeln!(out, "note: {note}")?;
        }
    }
    out.flush()
}

/// The demo's strain field of `model` (see the module documentation).
fn demo_q(model: &ModelInfo) -> Vec<f64> {
    let pattern: Vec<f64> = model
        .coordinates
        .iter()
        .map(|c| {
            let decay = (-0.5f64).powi(c.mode as i32);
            decay
                * match c.field {
                    Field::K1 => 0.5,
                    Field::K2 => 0.75,
                    Field::K3 => 1.0,
                    Field::Phi12 => 0.05,
                    Field::Phi13 => -0.03,
                }
        })
        .collect();
    let bending = RitzField {
        coordinates: model.coordinates,
        q: &pattern,
    };
    let theta = total_rotation(&bending);
    let scale = if theta > 0.0 { 1.0 / theta } else { 1.0 };
    model
        .coordinates
        .iter()
        .zip(&pattern)
        .map(|(c, &p)| {
            if c.field.is_curvature() {
                round3(p * scale)
            } else {
                p
            }
        })
        .collect()
}

/// `v` as `1.23e-04`.
fn scientific(v: f64) -> String {
    if !v.is_finite() {
        return v.to_string();
    }
    let text = format!("{v:.2e}");
    match text.split_once('e') {
        Some((mantissa, exponent)) => {
            let exponent: i32 = exponent.parse().unwrap_or(0);
            let sign = if exponent < 0 { '-' } else { '+' };
            format!("{mantissa}e{sign}{:02}", exponent.abs())
        }
        None => text,
    }
}

/// `v` rounded to 3 significant digits.
fn round3(v: f64) -> f64 {
    format!("{v:.2e}").parse().unwrap_or(v)
}

/// `∫_0^1 |K(ξ)| dξ`: 3-point Gauss–Legendre on 64 panels.
fn total_rotation(field: &impl StrainField) -> f64 {
    const PANELS: usize = 64;
    let nodes = [
        0.5 - 0.387_298_334_620_741_7,
        0.5,
        0.5 + 0.387_298_334_620_741_7,
    ];
    let weights = [5.0 / 18.0, 8.0 / 18.0, 5.0 / 18.0];
    let h = 1.0 / PANELS as f64;
    let mut total = 0.0;
    for p in 0..PANELS {
        for (c, w) in nodes.iter().zip(weights) {
            total += w * h * field.strain((p as f64 + c) * h).curvature.norm();
        }
    }
    total
}

fn max_abs_difference(a: &Pose, b: &Pose) -> f64 {
    let r = (a.rotation - b.rotation).amax();
    let u = (a.displacement - b.displacement).amax();
    if r.is_nan() || u.is_nan() {
        f64::NAN
    } else {
        r.max(u)
    }
}

fn orthogonality_defect(r: &Matrix3<f64>) -> f64 {
    (r.transpose() * r - Matrix3::identity()).amax()
}

fn fields(model: &ModelInfo) -> String {
    model
        .fields
        .iter()
        .map(|f| f.field.name())
        .collect::<Vec<_>>()
        .join(", ")
}

fn basis(model: &ModelInfo) -> String {
    match (model.uniform_basis(), model.uniform_modes()) {
        (Some(b), Some(1)) => format!("{b}, 1 mode"),
        (Some(b), Some(n)) => format!("{b}, {n} modes"),
        _ => model
            .fields
            .iter()
            .map(|f| format!("{} {} {}", f.field, f.basis, f.modes))
            .collect::<Vec<_>>()
            .join("; "),
    }
}
