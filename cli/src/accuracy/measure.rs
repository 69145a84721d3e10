//! The measurements of `ritz accuracy`: errors against the exact reference, times per
//! call, generation times and the automatic choice (the module documentation of
//! [`super`] says what is measured).

use super::*;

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
pub(super) fn generation_times() -> Vec<(String, Duration)> {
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
pub(super) struct Candidate {
    path: Path,
    order: usize,
    segments: Option<usize>,
    operations: Option<Operations>,
    lines: Option<usize>,
    kinematics: Box<dyn Kinematics>,
}

/// Every compiled variant (all strategies), then the generic evaluator at each
/// compiled truncation order; sorted by path, order, segments.
pub(super) fn candidates(model: &'static ModelInfo) -> Vec<Candidate> {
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

pub(super) fn measure_model(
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
pub(super) fn automatic_choices(model: &ModelInfo) -> Vec<AutomaticChoice> {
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

pub(super) fn ritz_field<'a>(model: &'a ModelInfo, q: &'a [f64]) -> RitzField<'a> {
    RitzField {
        coordinates: model.coordinates,
        q,
    }
}

/// `count` random directions of `model` (module documentation), seeded by its name.
pub(super) fn directions(model: &ModelInfo, count: usize) -> Vec<Vec<f64>> {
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
pub(super) fn scaled(model: &ModelInfo, direction: &[f64], amplitude: f64) -> Vec<f64> {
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
pub(super) fn error(a: &Pose, b: &Pose) -> f64 {
    let r = (a.rotation - b.rotation).amax();
    let u = (a.displacement - b.displacement).amax();
    if a.is_finite() && r.is_finite() && u.is_finite() {
        r.max(u)
    } else {
        f64::INFINITY
    }
}

/// Median and largest of `values` (sorted in place); `(NaN, NaN)` if empty.
pub(super) fn median_and_worst(values: &mut [f64]) -> (f64, f64) {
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
pub(super) fn time_per_call(
    inputs: &[&[f64]],
    budget: Budget,
    mut f: impl FnMut(&[f64]) -> Pose,
) -> f64 {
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
pub(super) struct Random(u64);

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
pub(super) fn cheapest<'a>(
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
