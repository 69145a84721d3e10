//! `ritz accuracy`: for every catalogue model, the tip error of every compiled variant
//! and of the generic evaluator against the exact reference, the time each takes, their
//! operation counts and code size, the exact reference's time and the generation time
//! of each model; written to `DIR/ACCURACY.md` (tables and a reading generated from the
//! numbers) and `DIR/accuracy.svg` (error against time, log–log), and with `--json`
//! printed as JSON.
//!
//! # What is measured
//! - **Configurations**: every entry of `ModelInfo::variants` and `ModelInfo::magnus`
//!   (whatever strategies the catalogue has), and the generic evaluator
//!   ([`GenericKinematics`]) at every truncation order the model compiles.
//! - **Strain fields**: per model, [`Budget::fields`] random directions `d` (SplitMix64
//!   seeded by the model name: the same on every run), entries uniform in `[−1, 1]`,
//!   shear-angle entries multiplied by [`SHEAR_RATIO`]. For each amplitude `A` of
//!   [`AMPLITUDES`] the field is `q = (A / θ(d)) d` with `θ = ∫_0^1 |K| dξ` (3-point
//!   Gauss–Legendre on 64 panels), so the total curvature is exactly `A` and the shear
//!   angles scale with it (about `SHEAR_RATIO · A`): every strain has degree one in `A`.
//! - **Error**: max-abs entrywise difference of `R_ek(1)` and `u_k(1)` from
//!   `ritz::reference::exact::pose` (converged to about `1e-14`); median and worst over the fields
//!   of each amplitude. For the truncated series, THEORY.md's bound `Σ_{j>m} A^j/j!`.
//! - **Time**: of `tip(q)` per call, on a ring of all the fields of every amplitude (the
//!   exact reference, whose step count adapts to the amplitude: on the fields of each
//!   amplitude). A warm-up estimates the cost of a call and sizes a batch; the reported
//!   time is the median over [`Budget::repeats`] batches of the time per call
//!   (`std::time::Instant`), each call on the next input of the ring through
//!   `std::hint::black_box`, so that successive repeats see different inputs.
//! - **Generation time**: `ritz_codegen::Model::generate` of each model of
//!   `ritz_codegen::catalogue::models()`, in process (expansion, emission, formatting;
//!   nothing written). Skipped with `--quick`.

use std::fmt::Write as _;
use std::hint::black_box;
use std::io::{self, Write as _};
use std::path::PathBuf;
use std::time::{Duration, Instant};

use clap::Parser;
use plotters::prelude::*;
use ritz::reference::exact::{self, RitzField};
use ritz::reference::generic::GenericKinematics;
use ritz::{Kinematics, ModelInfo, Operations, Path, Pose};
use serde::Serialize;

use crate::Failure;

mod measure;
pub(crate) mod plot;
mod report;

pub use measure::measure;
use measure::*;
pub use plot::svg;
pub use report::report;
use report::*;

/// The report file.
pub const REPORT: &str = "ACCURACY.md";
/// The plot file.
pub const PLOT: &str = "accuracy.svg";
/// Default output directory.
pub const DEFAULT_DIR: &str = "out/accuracy";

/// Total curvatures `∫_0^1 |K| dξ` of the strain fields, rad.
pub const AMPLITUDES: [f64; 4] = [0.1, 0.5, 1.0, 2.0];
/// Tolerances the reading answers for (on the worst error).
pub const TOLERANCES: [f64; 3] = [1e-3, 1e-6, 1e-9];
/// Shear-angle entries of a random direction, relative to the curvature entries.
pub const SHEAR_RATIO: f64 = 0.1;
/// Errors are drawn no lower than this on the log axis.
pub(crate) const FLOOR: f64 = 1e-17;

/// Measure every catalogue path against the exact reference.
///
/// Writes DIR/ACCURACY.md (tables and a reading of them) and DIR/accuracy.svg (tip
/// error against tip time, log–log, one panel per model and amplitude). The strain
/// fields are seeded random directions scaled to ∫|K| = 0.1, 0.5, 1, 2 rad.
///
/// Wrong flags exit with status 2 and one line on stderr.
#[derive(Debug, Parser)]
#[command(name = "ritz accuracy", verbatim_doc_comment)]
pub(crate) struct Options {
    /// Print the measurements as JSON on stdout (the files are written as well)
    #[arg(long)]
    json: bool,

    /// Output directory, created if missing
    #[arg(long, value_name = "DIR", default_value = DEFAULT_DIR)]
    out: PathBuf,

    /// Few fields, short timings and no generation time (for tests)
    #[arg(long)]
    quick: bool,
}

/// How much work a run does.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct Budget {
    /// Whether this is the `--quick` budget.
    pub quick: bool,
    /// Random directions per model (each at every amplitude).
    pub fields: usize,
    /// Warm-up before timing a configuration, s.
    pub warm_up_s: f64,
    /// Target duration of one timed batch, s.
    pub batch_s: f64,
    /// Timed batches per configuration (the median is reported).
    pub repeats: usize,
    /// Whether the models' generation is timed.
    pub generation: bool,
}

impl Budget {
    /// The full run (about half a minute of timing on a quiet machine).
    pub const FULL: Budget = Budget {
        quick: false,
        fields: 16,
        warm_up_s: 0.02,
        batch_s: 0.002,
        repeats: 15,
        generation: true,
    };
    /// `--quick`.
    pub const QUICK: Budget = Budget {
        quick: true,
        fields: 4,
        warm_up_s: 0.001,
        batch_s: 0.0002,
        repeats: 3,
        generation: false,
    };
}

/// Everything one run measured (the `--json` output).
#[derive(Clone, Debug, Serialize)]
pub struct Measurements {
    /// Whether this was a `--quick` run.
    pub quick: bool,
    /// `∫|K|` of the fields, rad.
    pub amplitudes: Vec<f64>,
    /// Tolerances of the reading.
    pub tolerances: Vec<f64>,
    /// Shear entries relative to curvature entries of the random directions.
    pub shear_ratio: f64,
    /// The work done.
    pub budget: Budget,
    /// One entry per catalogue model.
    pub models: Vec<ModelMeasurements>,
    /// Wall time of the whole run, s.
    pub wall_time_s: f64,
}

/// The measurements of one model.
#[derive(Clone, Debug, Serialize)]
pub struct ModelMeasurements {
    /// Model name.
    pub name: String,
    /// Active fields, in coordinate order.
    pub fields: Vec<&'static str>,
    /// Number of coordinates.
    pub coordinates: usize,
    /// Wall time of `ritz_codegen::Model::generate` (null when not measured).
    pub generation_time_s: Option<f64>,
    /// The exact reference: tip time per amplitude.
    pub exact: Vec<ExactTime>,
    /// Every configuration, by path, order, segments.
    pub configurations: Vec<Configuration>,
    /// `Model::auto_for` at every amplitude and tolerance.
    pub automatic: Vec<AutomaticChoice>,
}

/// The exact reference's tip time at one amplitude.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct ExactTime {
    /// `∫|K|`, rad.
    pub amplitude: f64,
    /// Median time per call, ns.
    pub time_ns: f64,
}

/// One way of computing the tip pose.
#[derive(Clone, Debug, Serialize)]
pub struct Configuration {
    /// `expanded`, `recursive`, `magnus`, `generic`.
    pub path: &'static str,
    /// Truncation order (Magnus: the order of the method).
    pub order: usize,
    /// Magnus: equal segments of `[0, ξ]`.
    pub segments: Option<usize>,
    /// Operation counts of the emitted functions (null for the generic evaluator).
    pub operations: Option<OperationCounts>,
    /// Lines of the variant's file (null for the generic evaluator).
    pub lines: Option<usize>,
    /// Median time of `tip` per call, ns.
    pub time_ns: f64,
    /// Tip error per amplitude.
    pub errors: Vec<ErrorStats>,
}

/// `ritz::Operations`, serialisable.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct OperationCounts {
    /// `tip`.
    pub tip: usize,
    /// `at`.
    pub at: usize,
    /// `tip_jacobian`.
    pub tip_jacobian: usize,
    /// `jacobian_at`.
    pub jacobian_at: usize,
    /// All emitted functions.
    pub emitted: usize,
}

impl From<Operations> for OperationCounts {
    fn from(o: Operations) -> Self {
        OperationCounts {
            tip: o.tip,
            at: o.at,
            tip_jacobian: o.tip_jacobian,
            jacobian_at: o.jacobian_at,
            emitted: o.emitted,
        }
    }
}

/// The tip error over the fields of one amplitude. Non-finite errors serialise as null.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct ErrorStats {
    /// `∫|K|`, rad.
    pub amplitude: f64,
    /// Median over the fields.
    pub median: f64,
    /// Largest over the fields.
    pub worst: f64,
    /// Truncated series: `Σ_{j>m} A^j/j!` (THEORY.md); null for Magnus.
    pub bound: Option<f64>,
    /// Magnus: the a-priori estimate `ritz_codegen::magnus::error_estimate` (other
    /// fields than these); null for the series.
    pub estimate: Option<f64>,
}

impl ErrorStats {
    /// The bound (series) or the estimate (Magnus).
    fn a_priori(&self) -> Option<f64> {
        self.bound.or(self.estimate)
    }
}

/// What `ritz_codegen::Model::auto_for` picks for one model, amplitude and tolerance.
#[derive(Clone, Debug, Serialize)]
pub struct AutomaticChoice {
    /// `∫|K|` given as `max_curvature`, rad.
    pub amplitude: f64,
    /// The tolerance.
    pub tolerance: f64,
    /// The chosen configuration; null when nothing meets the tolerance.
    pub chosen: Option<ChosenConfiguration>,
    /// Number of candidates weighed.
    pub candidates: usize,
}

/// One configuration of an automatic choice.
#[derive(Clone, Debug, Serialize)]
pub struct ChosenConfiguration {
    /// `expanded`, `recursive`, `magnus`.
    pub path: &'static str,
    /// Order.
    pub order: usize,
    /// Magnus segments.
    pub segments: Option<usize>,
    /// Its bound or estimate at the amplitude.
    pub error: f64,
    /// `ritz_codegen::choice::cost`.
    pub cost: usize,
}

impl Configuration {
    /// `expanded 3`, `magnus 4×8`, `generic 5`.
    pub fn label(&self) -> String {
        match self.segments {
            Some(n) => format!("{} {}×{n}", self.path, self.order),
            None => format!("{} {}", self.path, self.order),
        }
    }

    /// Whether this is a truncated series (not Magnus).
    pub fn is_series(&self) -> bool {
        self.segments.is_none()
    }

    fn error_at(&self, amplitude: f64) -> Option<&ErrorStats> {
        self.errors.iter().find(|e| e.amplitude == amplitude)
    }
}

/// Parses `args` (the words after `ritz accuracy`), measures, writes the files and
/// prints a summary (or, with `--json`, the measurements).
pub fn main(args: &[String]) -> Result<(), Failure> {
    let options = match Options::try_parse_from(
        std::iter::once("ritz accuracy".to_string()).chain(args.iter().cloned()),
    ) {
        Ok(options) => options,
        Err(e) => return usage(e),
    };
    let budget = if options.quick {
        Budget::QUICK
    } else {
        Budget::FULL
    };
    let measurements = measure(budget);
    let report = report(&measurements);
    let svg = svg(&measurements).map_err(Failure::Failed)?;
    crate::output::write_atomically(
        &options.out,
        &[(REPORT, report.as_bytes()), (PLOT, svg.as_bytes())],
    )
    .map_err(Failure::Failed)?;
    let mut out = io::stdout().lock();
    if options.json {
        let text = serde_json::to_string_pretty(&measurements)
            .map_err(|e| Failure::Failed(format!("cannot serialise the measurements: {e}")))?;
        writeln!(out, "{text}")?;
    } else {
        writeln!(
            out,
            "ritz accuracy: {} configurations of {} models measured in {:.1} s",
            measurements
                .models
                .iter()
                .map(|m| m.configurations.len())
                .sum::<usize>(),
            measurements.models.len(),
            measurements.wall_time_s
        )?;
        for name in [REPORT, PLOT] {
            writeln!(out, "wrote {}", options.out.join(name).display())?;
        }
    }
    out.flush()?;
    Ok(())
}

/// Help and version go to stdout (status 0); any other clap error becomes one line.
pub(crate) fn usage(e: clap::Error) -> Result<(), Failure> {
    use clap::error::ErrorKind;
    if matches!(e.kind(), ErrorKind::DisplayHelp | ErrorKind::DisplayVersion) {
        let mut out = io::stdout().lock();
        write!(out, "{}", e.render())?;
        out.flush()?;
        return Ok(());
    }
    let text = e.render().to_string();
    let first = text
        .lines()
        .find(|l| !l.trim().is_empty())
        .unwrap_or("invalid arguments");
    let first = first.strip_prefix("error: ").unwrap_or(first);
    Err(Failure::Input(format!(
        "ritz accuracy: {first} (see `ritz accuracy --help`)"
    )))
}
