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

use super::Failure;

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
const FLOOR: f64 = 1e-17;

/// Measure every catalogue path against the exact reference.
///
/// Writes DIR/ACCURACY.md (tables and a reading of them) and DIR/accuracy.svg (tip
/// error against tip time, log–log, one panel per model and amplitude). The strain
/// fields are seeded random directions scaled to ∫|K| = 0.1, 0.5, 1, 2 rad.
///
/// Wrong flags exit with status 2 and one line on stderr.
#[derive(Debug, Parser)]
#[command(name = "ritz accuracy", verbatim_doc_comment)]
struct Options {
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
fn usage(e: clap::Error) -> Result<(), Failure> {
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

/// Runs every measurement of the module documentation.
pub fn measure(budget: Budget) -> Measurements {
    let start = Instant::now();
    let generation = if budget.generation {
        generation_times()
    } else {
        Vec::new()
    };
    let models = ritz_catalogue::catalogue()
        .iter()
        .map(|model| {
            let time = generation
                .iter()
                .find(|(name, _)| name == model.name)
                .map(|(_, t)| t.as_secs_f64());
            measure_model(model, budget, time)
        })
        .collect();
    Measurements {
        quick: budget.quick,
        amplitudes: AMPLITUDES.to_vec(),
        tolerances: TOLERANCES.to_vec(),
        shear_ratio: SHEAR_RATIO,
        budget,
        models,
        wall_time_s: start.elapsed().as_secs_f64(),
    }
}

/// `Model::generate` of each catalogue model, timed. A model that fails to generate
/// (it cannot: the catalogue is generated from the same definitions) is left out.
fn generation_times() -> Vec<(String, Duration)> {
    ritz_codegen::catalogue::models()
        .iter()
        .filter_map(|model| {
            let start = Instant::now();
            let generated = model.generate().ok()?;
            let elapsed = start.elapsed();
            Some((generated.name, elapsed))
        })
        .collect()
}

/// A configuration to measure: its description and its kinematics.
struct Candidate {
    path: Path,
    order: usize,
    segments: Option<usize>,
    operations: Option<Operations>,
    lines: Option<usize>,
    kinematics: Box<dyn Kinematics>,
}

/// Every compiled variant (all strategies), then the generic evaluator at each
/// compiled truncation order; sorted by path, order, segments.
fn candidates(model: &'static ModelInfo) -> Vec<Candidate> {
    let mut list: Vec<Candidate> = model
        .variants
        .iter()
        .chain(model.magnus)
        .map(|v| Candidate {
            path: v.path,
            order: v.order,
            segments: v.segments,
            operations: Some(v.operations),
            lines: Some(v.lines),
            kinematics: Box::new(v.kinematics),
        })
        .collect();
    let mut orders: Vec<usize> = model
        .variants
        .iter()
        .filter(|v| v.segments.is_none() && v.path != Path::Magnus)
        .map(|v| v.order)
        .collect();
    orders.sort_unstable();
    orders.dedup();
    for order in orders {
        if let Ok(generic) = GenericKinematics::new(model.coordinates, order) {
            list.push(Candidate {
                path: Path::Generic,
                order,
                segments: None,
                operations: None,
                lines: None,
                kinematics: Box::new(generic),
            });
        }
    }
    list.sort_by_key(|c| (c.path, c.order, c.segments));
    // A variant listed in both `variants` and `magnus` is measured once.
    list.dedup_by_key(|c| (c.path, c.order, c.segments));
    list
}

fn measure_model(
    model: &'static ModelInfo,
    budget: Budget,
    generation_time_s: Option<f64>,
) -> ModelMeasurements {
    let directions = directions(model, budget.fields);
    let specs = ritz_codegen::series::coordinates(model.fields);
    // fields[a][f]: direction f scaled to amplitude a.
    let fields: Vec<Vec<Vec<f64>>> = AMPLITUDES
        .iter()
        .map(|&a| directions.iter().map(|d| scaled(model, d, a)).collect())
        .collect();
    let references: Vec<Vec<Pose>> = fields
        .iter()
        .map(|set| {
            set.iter()
                .map(|q| exact::pose(&ritz_field(model, q), 1.0).pose)
                .collect()
        })
        .collect();
    let ring: Vec<&[f64]> = fields.iter().flatten().map(Vec::as_slice).collect();

    let exact = AMPLITUDES
        .iter()
        .zip(&fields)
        .map(|(&amplitude, set)| {
            let inputs: Vec<&[f64]> = set.iter().map(Vec::as_slice).collect();
            let time = time_per_call(&inputs, budget, |q| {
                exact::pose(&ritz_field(model, q), 1.0).pose
            });
            ExactTime {
                amplitude,
                time_ns: time,
            }
        })
        .collect();

    let configurations = candidates(model)
        .into_iter()
        .map(|c| {
            let errors = AMPLITUDES
                .iter()
                .zip(fields.iter().zip(&references))
                .map(|(&amplitude, (set, reference))| {
                    let mut errors: Vec<f64> = set
                        .iter()
                        .zip(reference)
                        .map(|(q, r)| error(&c.kinematics.tip(q), r))
                        .collect();
                    let (median, worst) = median_and_worst(&mut errors);
                    ErrorStats {
                        amplitude,
                        median,
                        worst,
                        bound: c
                            .segments
                            .is_none()
                            .then(|| ritz::reference::truncation::series_bound(amplitude, c.order)),
                        estimate: c.segments.map(|n| {
                            ritz_codegen::magnus::error_estimate(&specs, c.order, n, amplitude)
                        }),
                    }
                })
                .collect();
            let kinematics = &c.kinematics;
            let time_ns = time_per_call(&ring, budget, |q| kinematics.tip(q));
            Configuration {
                path: c.path.name(),
                order: c.order,
                segments: c.segments,
                operations: c.operations.map(OperationCounts::from),
                lines: c.lines,
                time_ns,
                errors,
            }
        })
        .collect();

    ModelMeasurements {
        name: model.name.to_string(),
        fields: model.fields.iter().map(|f| f.field.name()).collect(),
        coordinates: model.coordinates.len(),
        generation_time_s,
        exact,
        configurations,
        automatic: automatic_choices(model),
    }
}

/// `Model::auto_for(tolerance, amplitude)` on the catalogue's definition of `model`, at
/// every amplitude and tolerance of the report.
fn automatic_choices(model: &ModelInfo) -> Vec<AutomaticChoice> {
    let Some(definition) = ritz_codegen::catalogue::models()
        .into_iter()
        .find(|m| m.name() == model.name)
    else {
        return Vec::new();
    };
    // The catalogue's fields and expanded budget; `auto_for` chooses orders, strategy and
    // Magnus variants itself. Kinematics only: a dynamics stage would keep Magnus out.
    let base = definition.field_specs().into_iter().fold(
        ritz_codegen::Model::new(definition.name())
            .expanded_budget(ritz_codegen::catalogue::EXPANDED_BUDGET),
        |model, spec| model.field(spec.field, spec.basis, spec.modes),
    );
    let mut out = Vec::new();
    for &amplitude in &AMPLITUDES {
        for &tolerance in &TOLERANCES {
            let generated = base.clone().auto_for(tolerance, amplitude).generate();
            let (chosen, candidates) = match &generated {
                Ok(g) => (
                    g.choice.first().map(|c| ChosenConfiguration {
                        path: c.path.name(),
                        order: c.order,
                        segments: c.segments,
                        error: c.error,
                        cost: c.cost,
                    }),
                    g.choice.len(),
                ),
                Err(_) => (None, 0),
            };
            out.push(AutomaticChoice {
                amplitude,
                tolerance,
                chosen,
                candidates,
            });
        }
    }
    out
}

fn ritz_field<'a>(model: &'a ModelInfo, q: &'a [f64]) -> RitzField<'a> {
    RitzField {
        coordinates: model.coordinates,
        q,
    }
}

/// `count` random directions of `model` (module documentation), seeded by its name.
fn directions(model: &ModelInfo, count: usize) -> Vec<Vec<f64>> {
    let mut random = Random::seeded(model.name);
    (0..count)
        .map(|_| {
            model
                .coordinates
                .iter()
                .map(|c| {
                    let v = random.uniform(-1.0, 1.0);
                    if c.field.is_curvature() {
                        v
                    } else {
                        SHEAR_RATIO * v
                    }
                })
                .collect()
        })
        .collect()
}

/// `direction` scaled so that `∫|K| = amplitude` (or, without curvature, its largest
/// entry equals `amplitude`).
fn scaled(model: &ModelInfo, direction: &[f64], amplitude: f64) -> Vec<f64> {
    let theta = ritz::reference::truncation::total_curvature(&ritz_field(model, direction));
    let size = if theta > 0.0 {
        theta
    } else {
        direction.iter().fold(0.0f64, |m, v| m.max(v.abs()))
    };
    let s = if size > 0.0 { amplitude / size } else { 0.0 };
    direction.iter().map(|v| v * s).collect()
}

/// Max-abs entrywise difference of rotation and displacement; infinite if any entry is
/// not finite.
fn error(a: &Pose, b: &Pose) -> f64 {
    let r = (a.rotation - b.rotation).amax();
    let u = (a.displacement - b.displacement).amax();
    if a.is_finite() && r.is_finite() && u.is_finite() {
        r.max(u)
    } else {
        f64::INFINITY
    }
}

/// Median and largest of `values` (sorted in place); `(NaN, NaN)` if empty.
fn median_and_worst(values: &mut [f64]) -> (f64, f64) {
    if values.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    values.sort_by(f64::total_cmp);
    let n = values.len();
    let median = if n % 2 == 1 {
        values[n / 2]
    } else {
        0.5 * (values[n / 2 - 1] + values[n / 2])
    };
    (median, values[n - 1])
}

/// Median time per call of `f`, ns: warm-up, then [`Budget::repeats`] batches sized to
/// [`Budget::batch_s`], each call on the next input of `inputs` (cyclically).
fn time_per_call(inputs: &[&[f64]], budget: Budget, mut f: impl FnMut(&[f64]) -> Pose) -> f64 {
    if inputs.is_empty() {
        return f64::NAN;
    }
    let mut next = 0usize;
    let mut call = |f: &mut dyn FnMut(&[f64]) -> Pose| {
        let q = inputs[next % inputs.len()];
        next = next.wrapping_add(1);
        black_box(f(black_box(q)));
    };
    let warm_up = Duration::from_secs_f64(budget.warm_up_s);
    let start = Instant::now();
    let mut calls = 0usize;
    while calls < inputs.len() || start.elapsed() < warm_up {
        call(&mut f);
        calls += 1;
    }
    let per_call = start.elapsed().as_secs_f64() / calls as f64;
    let batch = ((budget.batch_s / per_call.max(1e-10)).ceil() as usize).clamp(1, 1 << 24);
    let mut times: Vec<f64> = (0..budget.repeats.max(1))
        .map(|_| {
            let start = Instant::now();
            for _ in 0..batch {
                call(&mut f);
            }
            start.elapsed().as_secs_f64() * 1e9 / batch as f64
        })
        .collect();
    median_and_worst(&mut times).0
}

/// SplitMix64, seeded by FNV-1a of a name: deterministic, dependency-free.
struct Random(u64);

impl Random {
    fn seeded(name: &str) -> Random {
        let seed = name.bytes().fold(0xcbf2_9ce4_8422_2325_u64, |h, b| {
            (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
        });
        Random(seed)
    }

    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// Uniform in `[low, high)`.
    fn uniform(&mut self, low: f64, high: f64) -> f64 {
        let unit = (self.next() >> 11) as f64 / (1u64 << 53) as f64;
        low + (high - low) * unit
    }
}

// ---------------------------------------------------------------------------------------
// The report.

/// The cheapest (by tip time) configuration of `candidates` whose worst error at
/// `amplitude` is within `tolerance`.
fn cheapest<'a>(
    candidates: impl IntoIterator<Item = &'a Configuration>,
    amplitude: f64,
    tolerance: f64,
) -> Option<&'a Configuration> {
    candidates
        .into_iter()
        .filter(|c| {
            c.error_at(amplitude)
                .is_some_and(|e| e.worst.is_finite() && e.worst <= tolerance)
        })
        .min_by(|a, b| a.time_ns.total_cmp(&b.time_ns))
}

/// `ACCURACY.md`.
pub fn report(m: &Measurements) -> String {
    let mut s = String::new();
    let _ = write_report(&mut s, m);
    s
}

fn write_report(s: &mut String, m: &Measurements) -> std::fmt::Result {
    let amplitudes = &m.amplitudes;
    writeln!(
        s,
        "<!-- Written by `cargo run --release -- accuracy --out docs`{}; the times depend on the machine and its load. -->",
        if m.quick { " (--quick)" } else { "" }
    )?;
    writeln!(s, "# Accuracy and cost of every path\n")?;
    writeln!(
        s,
        "The tip pose `R_ek(1)`, `u_k(1)` of every catalogue model by every compiled variant \
         (`ModelInfo::variants` and `ModelInfo::magnus`) and by the generic evaluator at each \
         compiled truncation order, against the exact reference \
         (`ritz::reference::exact::pose`, converged to about 1e-14). Error: max-abs entrywise difference over `R_ek` and `u_k`, median and \
         worst over {} seeded random strain fields at each total curvature `∫|K| dξ` = {} rad. \
         Time: median over {} batches of the time per `tip` call. Plot: `accuracy.svg`. Run \
         took {:.0} s.\n",
        m.budget.fields,
        join(amplitudes.iter().map(|a| number(*a))),
        m.budget.repeats,
        m.wall_time_s
    )?;

    writeln!(s, "## Cheapest configuration meeting each tolerance\n")?;
    writeln!(
        s,
        "By measured tip time, among all configurations whose *worst* error over the fields \
         is within the tolerance (— where none is).\n"
    )?;
    for model in &m.models {
        write!(s, "| `{}` ∫\\|K\\| |", model.name)?;
        for t in &m.tolerances {
            write!(s, " ≤ {t:e} |")?;
        }
        writeln!(s)?;
        writeln!(s, "|---|{}", "---|".repeat(m.tolerances.len()))?;
        for &a in amplitudes {
            write!(s, "| {} rad |", number(a))?;
            for &t in &m.tolerances {
                match cheapest(&model.configurations, a, t) {
                    Some(c) => write!(s, " {} · {} |", c.label(), duration(c.time_ns))?,
                    None => write!(s, " — |")?,
                }
            }
            writeln!(s)?;
        }
        writeln!(s)?;
    }

    automatic_choice(s, m)?;

    writeln!(s, "## Reading\n")?;
    for line in reading(m) {
        writeln!(s, "- {line}")?;
    }
    writeln!(s)?;

    writeln!(s, "## Every configuration\n")?;
    writeln!(
        s,
        "Per amplitude: median / worst tip error over the fields. `ops`: operations of the \
         emitted `tip` function (`ritz::Operations`; Magnus also calls `ritz::se3` functions, \
         see CATALOGUE.md); `lines`: of the variant's generated file (`Variant::lines`); the \
         generic evaluator is runtime code and has neither.\n"
    )?;
    for model in &m.models {
        write!(
            s,
            "### `{}` — {}, {} coordinate{}",
            model.name,
            model.fields.join(", "),
            model.coordinates,
            if model.coordinates == 1 { "" } else { "s" }
        )?;
        match model.generation_time_s {
            Some(t) => writeln!(s, "; generated in {t:.2} s (`Model::generate`)\n")?,
            None => writeln!(s, "; generation not timed (--quick)\n")?,
        }
        write!(s, "Exact reference tip time:")?;
        for (i, e) in model.exact.iter().enumerate() {
            let sep = if i == 0 { "" } else { "," };
            write!(
                s,
                "{sep} {} at {} rad",
                duration(e.time_ns),
                number(e.amplitude)
            )?;
        }
        writeln!(s, ".\n")?;
        write!(s, "| path | order | segments | ops | lines | tip time |")?;
        for a in amplitudes {
            write!(s, " {} rad |", number(*a))?;
        }
        writeln!(s)?;
        writeln!(
            s,
            "|---|---:|---:|---:|---:|---:|{}",
            "---:|".repeat(amplitudes.len())
        )?;
        for c in &model.configurations {
            write!(
                s,
                "| {} | {} | {} | {} | {} | {} |",
                c.path,
                c.order,
                c.segments.map_or(String::new(), |n| n.to_string()),
                c.operations.map_or("—".to_string(), |o| o.tip.to_string()),
                c.lines.map_or("—".to_string(), |l| l.to_string()),
                duration(c.time_ns)
            )?;
            for e in &c.errors {
                write!(s, " {} / {} |", sci(e.median), sci(e.worst))?;
            }
            writeln!(s)?;
        }
        writeln!(s)?;
    }

    writeln!(s, "## How the numbers are made\n")?;
    writeln!(
        s,
        "- Strain fields: per model, {} directions `d` from SplitMix64 seeded by the model \
         name, entries uniform in [−1, 1], shear-angle entries times {}; at amplitude `A` the \
         field is `q = (A / θ(d)) d`, `θ = ∫_0^1 |K| dξ` (3-point Gauss–Legendre, 64 panels), \
         so the total curvature is exactly `A` and the shear angles scale with it. The same \
         directions at every amplitude.",
        m.budget.fields,
        number(m.shear_ratio)
    )?;
    writeln!(
        s,
        "- Time: `tip(q)` through `std::hint::black_box`, each call on the next field of a \
         ring of all fields of all amplitudes (the exact reference, whose step count adapts: \
         the fields of each amplitude); {} s of warm-up sizes a batch of about {} ms; the \
         median of {} batches. One thread; absolute times vary with machine and load, ratios \
         less so.",
        number(m.budget.warm_up_s),
        number(m.budget.batch_s * 1e3),
        m.budget.repeats
    )?;
    writeln!(
        s,
        "- Generation: `ritz_codegen::Model::generate` of each model of \
         `ritz_codegen::catalogue::models()` (expansion, emission and formatting of every \
         variant of that model, nothing written), in process, once."
    )?;
    writeln!(
        s,
        "- Bound: THEORY.md's `Σ_{{j>m}} θ^j/j!` with `θ = ∫|K|`, for the truncated series \
         (in the JSON as `bound`)."
    )?;
    writeln!(
        s,
        "- `cargo run --release -- accuracy --json` prints every number as JSON."
    )?;
    Ok(())
}

/// The automatic choice (`Model::auto_for`) against the fastest compiled configuration
/// whose bound (series) or estimate (Magnus) meets the tolerance (issue target: within
/// 20 % in measured time).
fn automatic_choice(s: &mut String, m: &Measurements) -> std::fmt::Result {
    writeln!(s, "## Automatic choice\n")?;
    writeln!(
        s,
        "`Model::auto_for(tolerance, max_curvature)` (builder) weighs the truncated series at \
         the smallest order whose bound `Σ_{{j>m}} θ^j/j!` meets the tolerance at \
         `θ = max_curvature` (expanded or recursive, the lower cost) against Magnus of \
         order 4 and 6 on the fewest segments (1, 2, 4, … 64) whose estimate meets it \
         (`ritz::reference::truncation::sampled_estimate`: {}× the worst error over {} fixed \
         fields, not those of the table above), and keeps the one with the lowest cost: the tip \
         function's operations or {} times its critical path, whichever is larger, each \
         `ritz::se3` call counted as {} (`ritz_codegen::choice`). Against \
         it: the fastest compiled configuration whose bound or estimate meets the \
         tolerance, by measured tip time. Scenes (`order = \"auto\"`) need the dynamics \
         stage, which only the recursive series has: they choose the series order alone.\n",
        number(ritz::reference::truncation::ESTIMATE_SAFETY),
        ritz::reference::truncation::ESTIMATE_FIELDS,
        ritz_codegen::choice::LATENCY,
        ritz_codegen::choice::CALL_COST
    )?;
    writeln!(
        s,
        "| model | ∫\\|K\\| | tolerance | automatic | fastest with bound or estimate met | ratio |"
    )?;
    writeln!(s, "|---|---:|---:|---|---|---:|")?;
    let (mut within, mut compared) = (0, 0);
    for model in &m.models {
        for choice in &model.automatic {
            let (a, t) = (choice.amplitude, choice.tolerance);
            let compiled = choice.chosen.as_ref().and_then(|c| {
                model.configurations.iter().find(|x| {
                    x.operations.is_some()
                        && x.path == c.path
                        && x.order == c.order
                        && x.segments == c.segments
                })
            });
            let best = model
                .configurations
                .iter()
                .filter(|c| {
                    c.operations.is_some()
                        && c.error_at(a)
                            .and_then(ErrorStats::a_priori)
                            .is_some_and(|e| e <= t)
                })
                .min_by(|x, y| x.time_ns.total_cmp(&y.time_ns));
            let (auto, ratio) = match (&choice.chosen, compiled, best) {
                (_, Some(c), Some(b)) => {
                    let ratio = c.time_ns / b.time_ns;
                    compared += 1;
                    within += usize::from(ratio <= 1.2);
                    (
                        format!("{} · {}", c.label(), duration(c.time_ns)),
                        format!("{ratio:.2}"),
                    )
                }
                (_, Some(c), None) => (c.label(), "—".into()),
                (Some(c), None, _) => {
                    let label = match c.segments {
                        Some(n) => format!("{} {}×{n}", c.path, c.order),
                        None => format!("{} {}", c.path, c.order),
                    };
                    (format!("{label} (not compiled)"), "—".into())
                }
                (None, None, _) => ("nothing meets it".into(), "—".into()),
            };
            let best = best.map_or("—".into(), |b| {
                format!("{} · {}", b.label(), duration(b.time_ns))
            });
            writeln!(
                s,
                "| `{}` | {} rad | {t:e} | {auto} | {best} | {ratio} |",
                model.name,
                number(a)
            )?;
        }
    }
    writeln!(
        s,
        "\nWithin 20 % of the fastest in {within} of {compared} compared cells (one run's \
         times; ties between neighbouring configurations swap with the machine's load).\n"
    )
}

/// The reading of the tables, sentence by sentence, from the numbers.
fn reading(m: &Measurements) -> Vec<String> {
    let mut lines = Vec::new();
    for model in &m.models {
        let series = || model.configurations.iter().filter(|c| c.is_series());
        let magnus = || model.configurations.iter().filter(|c| !c.is_series());
        let has_magnus = magnus().next().is_some();

        // Series against Magnus, per tolerance.
        if has_magnus {
            let mut parts = Vec::new();
            for &t in &m.tolerances {
                let mut series_wins = Vec::new();
                let mut magnus_wins = Vec::new();
                let mut neither = Vec::new();
                let mut first_magnus = None;
                for &a in &m.amplitudes {
                    match (cheapest(series(), a, t), cheapest(magnus(), a, t)) {
                        (Some(s), Some(g)) if s.time_ns <= g.time_ns => series_wins.push(a),
                        (Some(_), None) => series_wins.push(a),
                        (s, Some(g)) => {
                            magnus_wins.push(a);
                            first_magnus.get_or_insert((a, g, s));
                        }
                        (None, None) => neither.push(a),
                    }
                }
                let list = |v: &[f64]| join(v.iter().map(|a| number(*a))) + " rad";
                let mut clauses = Vec::new();
                if !series_wins.is_empty() {
                    clauses.push(format!("the series at {}", list(&series_wins)));
                }
                if let Some((a, g, s)) = first_magnus {
                    let against = match s {
                        Some(s) => format!(" against {} · {}", s.label(), duration(s.time_ns)),
                        None => ", no series reaches it".to_string(),
                    };
                    clauses.push(format!(
                        "Magnus at {} (at {} rad: {} · {}{against})",
                        list(&magnus_wins),
                        number(a),
                        g.label(),
                        duration(g.time_ns)
                    ));
                }
                if !neither.is_empty() {
                    clauses.push(format!("nothing measured reaches it at {}", list(&neither)));
                }
                parts.push(format!("≤ {t:e}: {}", clauses.join(", ")));
            }
            lines.push(format!(
                "`{}`, which is cheaper, the cheapest truncated series (expanded, recursive or \
                 generic) or the cheapest Magnus variant meeting the tolerance: {}.",
                model.name,
                parts.join("; ")
            ));
        }

        // Recursive against expanded, order by order.
        let time_of = |path: &str, order: usize| {
            model
                .configurations
                .iter()
                .find(|c| c.path == path && c.order == order && c.segments.is_none())
                .map(|c| c.time_ns)
        };
        let mut common: Vec<(usize, f64, f64)> = model
            .configurations
            .iter()
            .filter(|c| c.path == Path::Expanded.name())
            .filter_map(|c| {
                Some((
                    c.order,
                    c.time_ns,
                    time_of(Path::Recursive.name(), c.order)?,
                ))
            })
            .collect();
        common.sort_by_key(|x| x.0);
        if !common.is_empty() {
            let faster: Vec<usize> = common
                .iter()
                .filter(|(_, e, r)| r < e)
                .map(|x| x.0)
                .collect();
            let orders = |v: &[usize]| join(v.iter().map(usize::to_string));
            let all: Vec<usize> = common.iter().map(|x| x.0).collect();
            let text = if faster.is_empty() {
                let (o, e, r) = common[common.len() - 1];
                format!(
                    "recursive never overtakes expanded in tip time: expanded is faster at every order both are compiled for ({}; at order {o}: {} against {})",
                    orders(&all),
                    duration(e),
                    duration(r)
                )
            } else {
                let from = faster[0];
                let tail_all = common.iter().filter(|x| x.0 >= from).all(|(_, e, r)| r < e);
                let (o, e, r) = common
                    .iter()
                    .find(|x| x.0 == from)
                    .copied()
                    .unwrap_or_default();
                if tail_all {
                    format!(
                        "recursive overtakes expanded at order {from} ({} against {} at order {o}) and stays faster up to order {}",
                        duration(r),
                        duration(e),
                        all[all.len() - 1]
                    )
                } else {
                    format!(
                        "recursive is faster than expanded at orders {} of {} (first at order {o}: {} against {})",
                        orders(&faster),
                        orders(&all),
                        duration(r),
                        duration(e)
                    )
                }
            };
            let beyond: Vec<usize> = model
                .configurations
                .iter()
                .filter(|c| c.path == Path::Recursive.name())
                .map(|c| c.order)
                .filter(|o| !all.contains(o))
                .collect();
            let beyond = if beyond.is_empty() {
                String::new()
            } else {
                format!(
                    "; expanded is compiled only within the catalogue's operation budget, so at order{} {} recursive is the compiled series",
                    if beyond.len() == 1 { "" } else { "s" },
                    orders(&beyond)
                )
            };
            lines.push(format!("`{}`: {text}{beyond}.", model.name));
        }

        // The generic evaluator against the fastest compiled series of the same order.
        let ratios: Vec<f64> = model
            .configurations
            .iter()
            .filter(|c| c.path == Path::Generic.name())
            .filter_map(|g| {
                let compiled = series()
                    .filter(|c| c.path != Path::Generic.name() && c.order == g.order)
                    .map(|c| c.time_ns)
                    .min_by(f64::total_cmp)?;
                Some(g.time_ns / compiled)
            })
            .collect();
        let mut ratios = ratios;
        if !ratios.is_empty() {
            let (median, hi) = median_and_worst(&mut ratios);
            lines.push(format!(
                "`{}`: the generic evaluator takes {}–{}× (median {}×) the time of the fastest compiled series of the same order.",
                model.name,
                factor(ratios[0]),
                factor(hi),
                factor(median)
            ));
        }

        // The truncation bound.
        let mut cells = 0;
        let mut over = Vec::new();
        for c in series() {
            for e in &c.errors {
                if let Some(b) = e.bound {
                    cells += 1;
                    if e.worst > b && e.worst > 1e-13 {
                        over.push(format!("{} at {} rad", c.label(), number(e.amplitude)));
                    }
                }
            }
        }
        if cells > 0 {
            if over.is_empty() {
                lines.push(format!(
                    "`{}`: every worst series error is within the bound Σ_{{j>m}} θ^j/j! ({cells} cells).",
                    model.name
                ));
            } else {
                lines.push(format!(
                    "`{}`: the worst error exceeds the bound Σ_{{j>m}} θ^j/j! (θ = ∫|K|, which leaves out the shear angles) in {} of {cells} cells: {}.",
                    model.name,
                    over.len(),
                    over.join(", ")
                ));
            }
        }
    }
    lines
}

/// A ratio: `4.6`, `62`.
fn factor(x: f64) -> String {
    if x < 10.0 {
        format!("{x:.1}")
    } else {
        format!("{x:.0}")
    }
}

fn join(items: impl Iterator<Item = String>) -> String {
    items.collect::<Vec<_>>().join(", ")
}

/// `x` shortest (`0.1`, `2`).
fn number(x: f64) -> String {
    crate::output::number(x)
}

/// `1.2e-5`, `1.0e-3`; `∞` for non-finite values, `0` for zero.
fn sci(v: f64) -> String {
    if !v.is_finite() {
        return "∞".to_string();
    }
    if v == 0.0 {
        return "0".to_string();
    }
    format!("{v:.1e}")
}

/// A time given in ns: `85 ns`, `1.2 µs`, `3.4 ms`.
fn duration(ns: f64) -> String {
    if !ns.is_finite() {
        return "—".to_string();
    }
    let (value, unit) = if ns < 1e3 {
        (ns, "ns")
    } else if ns < 1e6 {
        (ns / 1e3, "µs")
    } else if ns < 1e9 {
        (ns / 1e6, "ms")
    } else {
        (ns / 1e9, "s")
    };
    if value < 10.0 {
        format!("{value:.2} {unit}")
    } else if value < 100.0 {
        format!("{value:.1} {unit}")
    } else {
        format!("{value:.0} {unit}")
    }
}

// ---------------------------------------------------------------------------------------
// The plot.

/// Panel size, pixels.
const PANEL: (u32, u32) = (400, 330);

/// Tableau's ten colours; the exact reference is drawn in grey.
const COLOURS: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
    RGBColor(127, 127, 127),
];
const GREY: RGBColor = RGBColor(150, 150, 150);

/// The curve a configuration belongs to: its path, and for Magnus the order of the
/// method (the points of a curve are then its segment counts).
fn curve(c: &Configuration) -> String {
    match c.segments {
        Some(_) => format!("{} {}", c.path, c.order),
        None => c.path.to_string(),
    }
}

/// `accuracy.svg`.
///
/// # Errors
/// A one-line message if plotting fails.
pub fn svg(m: &Measurements) -> Result<String, String> {
    let mut svg = String::new();
    draw(&mut svg, m).map_err(|e| format!("cannot draw {PLOT}: {e}"))?;
    svg.push('\n');
    Ok(svg)
}

fn draw(svg: &mut String, m: &Measurements) -> Result<(), Box<dyn std::error::Error>> {
    let rows = m.models.len().max(1);
    let columns = m.amplitudes.len().max(1);
    let size = (PANEL.0 * columns as u32, PANEL.1 * rows as u32 + 80);
    let root = SVGBackend::with_string(svg, size).into_drawing_area();
    root.fill(&WHITE)?;
    let root = root.titled(
        &format!(
            "Median tip error against tip time, {} fields per amplitude",
            m.budget.fields
        ),
        ("sans-serif", 22),
    )?;
    let (top, grid) = root.split_vertically(40);

    let mut curves: Vec<String> = Vec::new();
    for c in m.models.iter().flat_map(|model| &model.configurations) {
        let name = curve(c);
        if !curves.contains(&name) {
            curves.push(name);
        }
    }
    let colour = |name: &str| {
        let i = curves.iter().position(|c| c == name).unwrap_or(0);
        COLOURS[i % (COLOURS.len() - 1)]
    };

    // One time axis for every panel.
    let times = m.models.iter().flat_map(|model| {
        model
            .configurations
            .iter()
            .map(|c| c.time_ns)
            .chain(model.exact.iter().map(|e| e.time_ns))
    });
    let (low, high) = times
        .filter(|t| t.is_finite() && *t > 0.0)
        .fold((f64::INFINITY, 0.0f64), |(lo, hi), t| {
            (lo.min(t), hi.max(t))
        });
    let (low, high) = if low.is_finite() && high > low {
        (low / 1.5, high * 1.5)
    } else {
        (1.0, 1e6)
    };

    let panels = grid.split_evenly((rows, columns));
    for (r, model) in m.models.iter().enumerate() {
        for (k, &a) in m.amplitudes.iter().enumerate() {
            let area = &panels[r * columns + k];
            let mut chart = ChartBuilder::on(area)
                .caption(
                    format!("{}, ∫|K| = {} rad", model.name, number(a)),
                    ("sans-serif", 16),
                )
                .margin(8)
                .x_label_area_size(36)
                .y_label_area_size(52)
                .build_cartesian_2d((low..high).log_scale(), (FLOOR..10.0).log_scale())?;
            chart
                .configure_mesh()
                .x_desc("tip time (ns)")
                .y_desc("tip error")
                .label_style(("sans-serif", 12))
                .axis_desc_style(("sans-serif", 13))
                .x_label_formatter(&|v| power_of_ten(*v))
                .y_label_formatter(&|v| power_of_ten(*v))
                .light_line_style(RGBColor(240, 240, 240))
                .bold_line_style(RGBColor(215, 215, 215))
                .draw()?;
            if let Some(e) = model.exact.iter().find(|e| e.amplitude == a)
                && e.time_ns.is_finite()
            {
                chart.draw_series(LineSeries::new(
                    [(e.time_ns, FLOOR), (e.time_ns, 10.0)],
                    ShapeStyle::from(GREY).stroke_width(1),
                ))?;
            }
            for name in &curves {
                let points: Vec<(f64, f64)> = model
                    .configurations
                    .iter()
                    .filter(|c| &curve(c) == name)
                    .filter_map(|c| {
                        let e = c.error_at(a)?;
                        (c.time_ns.is_finite() && e.median.is_finite())
                            .then(|| (c.time_ns, e.median.max(FLOOR)))
                    })
                    .collect();
                if points.is_empty() {
                    continue;
                }
                let style = ShapeStyle::from(colour(name)).stroke_width(1);
                chart.draw_series(LineSeries::new(points.iter().copied(), style))?;
                chart.draw_series(
                    points
                        .iter()
                        .map(|&p| Circle::new(p, 2, ShapeStyle::from(colour(name)).filled())),
                )?;
            }
        }
    }

    // The legend across the top.
    let mut x = 20;
    for name in curves
        .iter()
        .map(String::as_str)
        .chain(["exact (its time)"])
    {
        let c = if name.starts_with("exact") {
            GREY
        } else {
            colour(name)
        };
        top.draw(&PathElement::new(
            vec![(x, 20), (x + 24, 20)],
            c.stroke_width(2),
        ))?;
        top.draw(&Text::new(
            name.to_string(),
            (x + 30, 12),
            ("sans-serif", 15).into_font(),
        ))?;
        x += 40 + 9 * name.chars().count() as i32;
    }
    root.present()?;
    Ok(())
}

/// `1e-5` for powers of ten, else empty (log axes get light lines in between).
fn power_of_ten(v: f64) -> String {
    let e = v.log10();
    if (e - e.round()).abs() < 1e-6 {
        let e = e.round() as i32;
        if (0..=3).contains(&e) {
            format!("{}", 10f64.powi(e))
        } else {
            format!("1e{e}")
        }
    } else {
        String::new()
    }
}
