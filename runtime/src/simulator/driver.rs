//! The simulation driver: a flexible link integrated with fixed-step generalized-α
//! (`integrator`), sampled into a time series.
//!
//! [`simulate`] starts from [`FlexibleLink::initial_state`], takes `⌈duration / step⌉`
//! steps of [`Integration::step`] (the last one ends exactly at `duration`, so it is
//! shorter when `duration` is not a multiple of the step) with [`Integration::rho_inf`],
//! and records a [`Sample`] at `t = 0` and after every step — or
//! after every `k`-th step when there are more than [`MAX_SAMPLES`] steps, so that at
//! most about [`MAX_SAMPLES`] samples are kept; the last step is always recorded.
//!
//! A run that blows up is not an error: when an observable, an energy or a coordinate
//! becomes NaN or infinite, or the tip deflection `|tip_displacement|` exceeds the beam
//! length, the run stops, keeps what it computed and reports [`Status::Diverged`] with
//! the time and the reason. Newton failures and singular iteration matrices are errors
//! ([`IntegratorError`], carrying the time).

use std::fmt;
use std::time::{Duration, Instant};

use nalgebra::DVector;

use crate::simulator::Integration;
use crate::simulator::dynamics::{Energies, FlexibleLink, Observables};
use crate::simulator::integrator::{
    GeneralizedAlpha, IntegratorError, Newton, SecondOrderSystem, State,
};

/// The most samples a run keeps (about: the stride is `⌈steps / MAX_SAMPLES⌉`, and the
/// samples at `t = 0` and at the last step are always kept).
pub const MAX_SAMPLES: usize = 20_000;

/// What is recorded at one time.
#[derive(Clone, Debug, PartialEq)]
pub struct Sample {
    /// Time, s.
    pub t: f64,
    /// Hub angle, tip displacement and rotation, hub torque.
    pub observables: Observables,
    /// Kinetic, strain and potential energy.
    pub energies: Energies,
    /// All second-order coordinates of the link (the elastic ones, then the hub angle
    /// when the hub is torque-driven).
    pub q: Vec<f64>,
}

impl Sample {
    /// A sample of zeros (a reserved slot of [`Recording`]).
    fn placeholder() -> Sample {
        Sample {
            t: 0.0,
            observables: Observables {
                hub_angle: 0.0,
                tip_displacement: nalgebra::Vector3::zeros(),
                tip_rotation: nalgebra::Vector3::zeros(),
                hub_torque: 0.0,
            },
            energies: Energies::default(),
            q: Vec::new(),
        }
    }
}

/// How a run ended.
#[derive(Clone, Debug, PartialEq)]
pub enum Status {
    /// The run reached the requested duration.
    Completed,
    /// The run blew up at time `t` (s) and was stopped there.
    Diverged {
        /// Time of the step that blew up, s.
        t: f64,
        /// One line, e.g. `"tip deflection 10.3 m exceeds the beam length 10 m"`.
        reason: String,
    },
}

impl Status {
    /// `"completed"` or `"diverged"`.
    pub fn name(&self) -> &'static str {
        match self {
            Status::Completed => "completed",
            Status::Diverged { .. } => "diverged",
        }
    }
}

/// The largest value of a sampled quantity and its time.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Peak {
    /// The value.
    pub max: f64,
    /// When, s.
    pub t: f64,
}

/// A finished (completed or diverged) run.
#[derive(Clone, Debug, PartialEq)]
pub struct Run {
    /// Samples in time order: `t = 0`, then every recorded step.
    pub samples: Vec<Sample>,
    /// Completed or diverged.
    pub status: Status,
    /// Successful steps taken.
    pub steps: usize,
    /// Newton corrections over all steps.
    pub newton_iterations: usize,
    /// The largest a-posteriori truncation estimate over the samples
    /// (`FlexibleLink::truncation_estimate`) and when; `None` without one.
    pub truncation_estimate: Option<Peak>,
    /// Steps whose Newton iterations fell back to the refined (finite-difference)
    /// iteration matrix.
    pub refined_steps: usize,
    /// Wall-clock time of the run (initial state, steps and sampling).
    pub wall_time: Duration,
    /// Simulated time reached, s: the time of the last successful step.
    pub simulated: f64,
}

impl Run {
    /// Simulated time per wall-clock time (`∞` for a run too quick to time).
    pub fn real_time_factor(&self) -> f64 {
        real_time_factor(self.simulated, self.wall_time)
    }

    /// The extreme tip deflections over the samples (`None` without samples).
    pub fn extremes(&self) -> Option<Extremes> {
        extremes(&self.samples)
    }
}

/// `simulated / wall_time` (`∞` when `wall_time` is zero).
pub fn real_time_factor(simulated: f64, wall_time: Duration) -> f64 {
    let wall = wall_time.as_secs_f64();
    if wall > 0.0 {
        simulated / wall
    } else {
        f64::INFINITY
    }
}

/// The largest and smallest value of a recorded quantity, with their times (the first
/// time each is reached).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Extreme {
    /// Largest value.
    pub max: f64,
    /// Time of the largest value, s.
    pub t_max: f64,
    /// Smallest value.
    pub min: f64,
    /// Time of the smallest value, s.
    pub t_min: f64,
}

impl Extreme {
    fn new(t: f64, value: f64) -> Extreme {
        Extreme {
            max: value,
            t_max: t,
            min: value,
            t_min: t,
        }
    }

    fn update(&mut self, t: f64, value: f64) {
        if value > self.max {
            self.max = value;
            self.t_max = t;
        }
        if value < self.min {
            self.min = value;
            self.t_min = t;
        }
    }
}

/// Extreme tip deflections of a run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Extremes {
    /// Each component `u1, u2, u3` of the tip displacement (hub frame), m.
    pub tip_u: [Extreme; 3],
    /// The tip deflection `|u|`, m (its `max` is the peak deflection).
    pub tip_deflection: Extreme,
}

/// The extremes of the tip displacement over `samples` (`None` if there are none).
pub fn extremes(samples: &[Sample]) -> Option<Extremes> {
    let (first, rest) = samples.split_first()?;
    let u = |s: &Sample| s.observables.tip_displacement;
    let u0 = u(first);
    let mut result = Extremes {
        tip_u: [0, 1, 2].map(|k| Extreme::new(first.t, u0[k])),
        tip_deflection: Extreme::new(first.t, u0.norm()),
    };
    for sample in rest {
        let u = u(sample);
        for (k, extreme) in result.tip_u.iter_mut().enumerate() {
            extreme.update(sample.t, u[k]);
        }
        result.tip_deflection.update(sample.t, u.norm());
    }
    Some(result)
}

/// The number of steps a run of `duration` with steps of `step` takes:
/// `⌈duration / step⌉`, not counting a last step shorter than `10⁻⁹ step` (round-off).
pub fn step_count(duration: f64, step: f64) -> usize {
    let ratio = duration / step;
    if !ratio.is_finite() || ratio <= 0.0 {
        return 0;
    }
    let n = (ratio - 1e-9).ceil();
    n.max(1.0) as usize
}

/// Integrates `link` with fixed-step generalized-α by `integration` (`step`, `rho_inf`,
/// Newton's settings), from the initial state to `duration`, calling `on_step(t)` after
/// every successful step (module docs). The tip deflection that counts as a divergence is
/// the link's length. The sample buffers are reserved first ([`Recording::reserve`]),
/// outside [`Run::wall_time`]; [`simulate_into`] takes them reserved.
///
/// # Errors
/// [`IntegratorError::NewtonFailed`] or [`IntegratorError::SingularMatrix`] (with the
/// time), [`IntegratorError::RhoInf`] for a `rho_inf` outside `[0, 1]`, and any error of
/// the initial state ([`State::new`]). A step that becomes non-finite is a divergence,
/// not an error.
pub fn simulate(
    link: &mut FlexibleLink,
    integration: &Integration,
    duration: f64,
    on_step: impl FnMut(f64),
) -> Result<Run, IntegratorError> {
    let recording = Recording::reserve(step_count(duration, integration.step), link.dimension());
    simulate_into(link, integration, duration, recording, on_step)
}

/// [`simulate`] into buffers reserved at set-up ([`Recording::reserve`] for this
/// run's steps and `link`'s dimension; other sizes are grown as needed).
///
/// # Errors
/// As [`simulate`].
pub fn simulate_into(
    link: &mut FlexibleLink,
    integration: &Integration,
    duration: f64,
    recording: Recording,
    on_step: impl FnMut(f64),
) -> Result<Run, IntegratorError> {
    let settings = Settings {
        length: link.length(),
        step: integration.step,
        rho_inf: integration.rho_inf,
        duration,
        newton: integration.newton,
    };
    drive(link, &settings, recording, on_step)
}

/// The buffers a run records its samples into, reserved and written once at set-up so
/// that neither the allocations nor the first touch of their pages fall in the run.
pub struct Recording {
    samples: Vec<Sample>,
    /// One coordinate buffer a sample, each of the dimension's capacity.
    pool: Vec<Vec<f64>>,
}

impl Recording {
    /// Buffers for the samples of a run of `steps` steps of a system of `dimension`
    /// second-order coordinates: `⌊steps / stride⌋ + 2` of them (the stride of the
    /// module docs; the sample at `t = 0` and the last step's).
    pub fn reserve(steps: usize, dimension: usize) -> Recording {
        let count = steps / sample_stride(steps) + 2;
        let mut samples = Vec::with_capacity(count);
        // Write every element once, so its pages are mapped now, not in the run.
        samples.resize_with(count, Sample::placeholder);
        samples.clear();
        let pool = (0..count)
            .map(|_| {
                // Written explicitly (`vec![0.0; n]` may take zeroed pages untouched).
                let mut q = Vec::with_capacity(dimension);
                q.resize(dimension, 0.0);
                q.clear();
                q
            })
            .collect();
        Recording { samples, pool }
    }
}

/// Record every `stride`-th step: `⌈steps / MAX_SAMPLES⌉`, at least 1.
fn sample_stride(steps: usize) -> usize {
    steps.div_ceil(MAX_SAMPLES).max(1)
}

/// What the driver needs of a system besides its equations of motion.
trait Recorded: SecondOrderSystem {
    fn initial(&self) -> (DVector<f64>, DVector<f64>);
    fn energies_at(&self, t: f64, q: &DVector<f64>, v: &DVector<f64>) -> Energies;
    fn observe_at(
        &self,
        t: f64,
        q: &DVector<f64>,
        v: &DVector<f64>,
        a: &DVector<f64>,
    ) -> Observables;
    /// The a-posteriori truncation estimate at `q` (none by default).
    fn truncation_estimate_at(&self, _q: &[f64]) -> Option<f64> {
        None
    }
}

impl Recorded for FlexibleLink {
    fn initial(&self) -> (DVector<f64>, DVector<f64>) {
        self.initial_state()
    }

    fn energies_at(&self, t: f64, q: &DVector<f64>, v: &DVector<f64>) -> Energies {
        self.energies(t, q, v)
    }

    fn observe_at(
        &self,
        t: f64,
        q: &DVector<f64>,
        v: &DVector<f64>,
        a: &DVector<f64>,
    ) -> Observables {
        self.observe(t, q, v, a)
    }

    fn truncation_estimate_at(&self, q: &[f64]) -> Option<f64> {
        self.truncation_estimate(q)
    }
}

/// The numbers the driver uses.
#[derive(Clone, Copy, Debug)]
struct Settings {
    /// Beam length, m: the divergence threshold of the tip deflection.
    length: f64,
    step: f64,
    rho_inf: f64,
    duration: f64,
    newton: Newton,
}

fn drive<S: Recorded>(
    system: &mut S,
    settings: &Settings,
    recording: Recording,
    mut on_step: impl FnMut(f64),
) -> Result<Run, IntegratorError> {
    let start = Instant::now();
    let method = GeneralizedAlpha::new(settings.rho_inf)?;
    let newton = settings.newton;
    let (q0, v0) = system.initial();
    let mut state = State::new(0.0, q0, v0, system)?;

    let n = step_count(settings.duration, settings.step);
    let stride = sample_stride(n);
    // Every sample and its coordinates in buffers reserved at set-up: a step allocates
    // nothing.
    let Recording {
        mut samples,
        mut pool,
    } = recording;
    let mut steps = 0;
    let mut newton_iterations = 0;
    let mut refined_steps = 0;

    let mut status = record(system, &state, settings.length, &mut samples, &mut pool);
    if status == Status::Completed {
        for i in 1..=n {
            let target = if i == n {
                settings.duration
            } else {
                i as f64 * settings.step
            };
            let h = target - state.t;
            match method.step(system, &mut state, h, &newton) {
                Ok(report) => {
                    // `t + (target − t)` may miss `target` by an ulp: sample at the
                    // exact step times.
                    state.t = target;
                    steps += 1;
                    newton_iterations += report.iterations;
                    refined_steps += usize::from(report.refined);
                }
                Err(IntegratorError::NonFinite { .. }) => {
                    let t = target;
                    status = Status::Diverged {
                        t,
                        reason: format!(
                            "the residual or the state became NaN or infinite in the step to \
                             t = {} s",
                            seconds(t)
                        ),
                    };
                    break;
                }
                Err(e) => return Err(e),
            }
            on_step(state.t);
            let observables = system.observe_at(state.t, &state.q, &state.v, &state.a);
            let problem = check_observables(&observables, settings.length);
            if problem.is_some() || i % stride == 0 || i == n {
                status = record_checked(
                    system,
                    &state,
                    (observables, problem),
                    &mut samples,
                    &mut pool,
                );
                if status != Status::Completed {
                    break;
                }
            }
        }
    }

    let truncation_estimate = samples
        .iter()
        .filter_map(|s| {
            let max = system.truncation_estimate_at(&s.q)?;
            max.is_finite().then_some(Peak { max, t: s.t })
        })
        .reduce(|a, b| if b.max > a.max { b } else { a });
    Ok(Run {
        samples,
        truncation_estimate,
        status,
        steps,
        newton_iterations,
        refined_steps,
        wall_time: start.elapsed(),
        simulated: state.t,
    })
}

/// Records the sample of `state` (observing it first).
fn record<S: Recorded>(
    system: &S,
    state: &State,
    length: f64,
    samples: &mut Vec<Sample>,
    pool: &mut Vec<Vec<f64>>,
) -> Status {
    let observables = system.observe_at(state.t, &state.q, &state.v, &state.a);
    let problem = check_observables(&observables, length);
    record_checked(system, state, (observables, problem), samples, pool)
}

/// Records the sample of `state` with its `observables` and what [`check_observables`]
/// found in them, and says whether the run goes on. A sample with a non-finite value is not recorded (it diverged); one whose tip
/// deflection exceeds the beam length is (the divergence shows in the series).
fn record_checked<S: Recorded>(
    system: &S,
    state: &State,
    (observables, problem): (Observables, Option<Problem>),
    samples: &mut Vec<Sample>,
    pool: &mut Vec<Vec<f64>>,
) -> Status {
    let t = state.t;
    let energies = system.energies_at(t, &state.q, &state.v);
    let mut q = pool.pop().unwrap_or_default();
    q.extend_from_slice(state.q.as_slice());
    let sample = Sample {
        t,
        observables,
        energies,
        q,
    };
    let problem = problem.or_else(|| check_finite(&sample));
    match problem {
        None => {
            samples.push(sample);
            Status::Completed
        }
        Some(problem) => {
            if problem.keep {
                samples.push(sample);
            }
            Status::Diverged {
                t,
                reason: problem.reason,
            }
        }
    }
}

/// Why a sample ends the run, and whether it is recorded.
struct Problem {
    reason: String,
    keep: bool,
}

/// A non-finite observable, or a tip deflection beyond the beam length.
fn check_observables(observables: &Observables, length: f64) -> Option<Problem> {
    let o = observables;
    let deflection = o.tip_displacement.norm();
    // The usual case at once: everything finite (then so is the deflection) and in range.
    let sum = o.hub_angle + o.tip_rotation.x + o.tip_rotation.y + o.tip_rotation.z + o.hub_torque;
    if sum.is_finite() && deflection <= length {
        return None;
    }
    let named = [
        ("hub angle", o.hub_angle),
        ("tip displacement u1", o.tip_displacement[0]),
        ("tip displacement u2", o.tip_displacement[1]),
        ("tip displacement u3", o.tip_displacement[2]),
        ("tip rotation", o.tip_rotation[0]),
        ("tip rotation", o.tip_rotation[1]),
        ("tip rotation", o.tip_rotation[2]),
        ("hub torque", o.hub_torque),
    ];
    if let Some((name, value)) = named.iter().find(|(_, v)| !v.is_finite()) {
        return Some(Problem {
            reason: format!("the {name} is {}", non_finite(*value)),
            keep: false,
        });
    }
    (deflection > length).then(|| Problem {
        reason: format!(
            "tip deflection {} m exceeds the beam length {} m",
            significant(deflection),
            length
        ),
        keep: true,
    })
}

/// A non-finite energy or coordinate.
fn check_finite(sample: &Sample) -> Option<Problem> {
    let e = &sample.energies;
    let energies = [
        ("kinetic energy", e.kinetic),
        ("strain energy", e.strain),
        ("potential energy", e.potential),
    ];
    if let Some((name, value)) = energies.iter().find(|(_, v)| !v.is_finite()) {
        return Some(Problem {
            reason: format!("the {name} is {}", non_finite(*value)),
            keep: false,
        });
    }
    let (i, value) = sample.q.iter().enumerate().find(|(_, v)| !v.is_finite())?;
    Some(Problem {
        reason: format!("coordinate q[{i}] is {}", non_finite(*value)),
        keep: false,
    })
}

fn non_finite(value: f64) -> &'static str {
    if value.is_nan() { "NaN" } else { "infinite" }
}

/// `x` to four significant digits, as `{}` prints it (`10.3`, `0.001235`).
pub(crate) fn significant(x: f64) -> String {
    match format!("{x:.3e}").parse::<f64>() {
        Ok(rounded) => format!("{rounded}"),
        Err(_) => format!("{x}"),
    }
}

/// `t` rounded to ten significant digits, so `0.30000000000000004` reads `0.3`.
pub(crate) fn seconds(t: f64) -> String {
    match format!("{t:.9e}").parse::<f64>() {
        Ok(rounded) => format!("{rounded}"),
        Err(_) => format!("{t}"),
    }
}

impl fmt::Display for Status {
    /// `completed`, or `diverged at t = … s: <reason>`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Status::Completed => f.write_str("completed"),
            Status::Diverged { t, reason } => {
                write!(f, "diverged at t = {} s: {reason}", seconds(*t))
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{DMatrix, Vector3};

    /// `m q̈ + k q = growth · q̇` in each coordinate (`growth > 0` blows up); the "tip
    /// displacement" is `(q0, q1, 0)` (or `(q0, 0, 0)`), the hub angle `t`.
    struct Toy {
        n: usize,
        k: f64,
        growth: f64,
        q0: f64,
        /// Observe a NaN from this time on.
        nan_after: f64,
        /// The residual is NaN from this time on.
        bad_residual_after: f64,
    }

    impl Toy {
        fn oscillator(q0: f64) -> Toy {
            Toy {
                n: 2,
                k: 4.0 * std::f64::consts::PI.powi(2),
                growth: 0.0,
                q0,
                nan_after: f64::INFINITY,
                bad_residual_after: f64::INFINITY,
            }
        }
    }

    impl SecondOrderSystem for Toy {
        fn dimension(&self) -> usize {
            self.n
        }

        fn residual(
            &mut self,
            t: f64,
            q: &DVector<f64>,
            v: &DVector<f64>,
            a: &DVector<f64>,
            out: &mut DVector<f64>,
        ) {
            for i in 0..self.n {
                out[i] = a[i] + self.k * q[i] - self.growth * v[i];
            }
            if t >= self.bad_residual_after {
                out[0] = f64::NAN;
            }
        }

        fn iteration_matrix(
            &mut self,
            _t: f64,
            _q: &DVector<f64>,
            _v: &DVector<f64>,
            _a: &DVector<f64>,
            cq: f64,
            cv: f64,
            out: &mut DMatrix<f64>,
        ) {
            for i in 0..self.n {
                out[(i, i)] = 1.0 + self.k * cq - self.growth * cv;
            }
        }
    }

    impl Recorded for Toy {
        fn initial(&self) -> (DVector<f64>, DVector<f64>) {
            let mut q = DVector::zeros(self.n);
            q[0] = self.q0;
            (q, DVector::zeros(self.n))
        }

        fn energies_at(&self, _t: f64, q: &DVector<f64>, v: &DVector<f64>) -> Energies {
            Energies {
                kinetic: 0.5 * v.norm_squared(),
                strain: 0.5 * self.k * q.norm_squared(),
                potential: 0.0,
            }
        }

        fn observe_at(
            &self,
            t: f64,
            q: &DVector<f64>,
            _v: &DVector<f64>,
            _a: &DVector<f64>,
        ) -> Observables {
            let bad = if t >= self.nan_after { f64::NAN } else { 0.0 };
            Observables {
                hub_angle: t,
                tip_displacement: Vector3::new(q[0], if self.n > 1 { q[1] } else { 0.0 }, bad),
                tip_rotation: Vector3::zeros(),
                hub_torque: 0.0,
            }
        }
    }

    /// `drive` into buffers reserved for the run (a toy of one coordinate).
    fn drive_toy<S: Recorded>(
        toy: &mut S,
        settings: &Settings,
        on_step: impl FnMut(f64),
    ) -> Result<Run, IntegratorError> {
        let recording = Recording::reserve(
            step_count(settings.duration, settings.step),
            toy.dimension(),
        );
        drive(toy, settings, recording, on_step)
    }

    fn settings(step: f64, duration: f64) -> Settings {
        Settings {
            length: 1.0,
            step,
            rho_inf: 1.0,
            duration,
            newton: Newton::default(),
        }
    }

    #[test]
    fn step_count_rounds_up_and_ignores_round_off() {
        assert_eq!(step_count(1.0, 0.1), 10);
        assert_eq!(step_count(0.3, 0.1), 3);
        assert_eq!(step_count(1.05, 0.1), 11);
        assert_eq!(step_count(20.0, 0.005), 4000);
        assert_eq!(step_count(0.05, 0.01), 5);
        assert_eq!(step_count(0.0, 0.01), 0);
    }

    #[test]
    fn a_completed_run_samples_every_step_and_ends_at_the_duration() {
        let mut toy = Toy::oscillator(0.1);
        let mut ticks = Vec::new();
        let run = drive_toy(&mut toy, &settings(0.01, 1.05), |t| ticks.push(t)).unwrap();
        assert_eq!(run.status, Status::Completed);
        assert_eq!(run.steps, 105);
        assert_eq!(ticks.len(), 105);
        assert_eq!(run.samples.len(), 106);
        assert_eq!(run.samples[0].t, 0.0);
        assert_eq!(run.simulated, 1.05);
        assert_eq!(run.samples.last().unwrap().t, 1.05);
        // Linear: one Newton correction per step.
        assert_eq!(run.newton_iterations, 105);
        // The trapezoidal rule keeps the energy of the oscillator.
        let e = |s: &Sample| s.energies.kinetic + s.energies.strain;
        let e0 = e(&run.samples[0]);
        for s in &run.samples {
            assert!(
                (e(s) - e0).abs() < 1e-12 * e0,
                "energy drifts at t = {}",
                s.t
            );
        }
        // Period 1 s: back at the start after one period, to second order in h.
        let one = run
            .samples
            .iter()
            .find(|s| (s.t - 1.0).abs() < 1e-9)
            .unwrap();
        assert!((one.q[0] - 0.1).abs() < 2e-3, "{}", one.q[0]);
        assert!(run.real_time_factor() > 0.0);
    }

    #[test]
    fn a_long_run_keeps_at_most_max_samples_and_the_last() {
        let mut toy = Toy::oscillator(0.1);
        toy.n = 1;
        let n = 3 * MAX_SAMPLES + 7;
        let step = 1e-4;
        let duration = n as f64 * step;
        let run = drive_toy(&mut toy, &settings(step, duration), |_| {}).unwrap();
        assert_eq!(run.steps, n);
        assert!(
            run.samples.len() <= MAX_SAMPLES + 2,
            "{}",
            run.samples.len()
        );
        assert!(run.samples.len() >= MAX_SAMPLES / 2);
        assert_eq!(run.samples.last().unwrap().t, duration);
        assert!(run.samples.windows(2).all(|w| w[0].t < w[1].t));
    }

    #[test]
    fn a_tip_deflection_beyond_the_length_is_a_divergence() {
        let mut toy = Toy::oscillator(0.1);
        toy.growth = 5.0;
        let run = drive_toy(&mut toy, &settings(0.01, 10.0), |_| {}).unwrap();
        let Status::Diverged { t, reason } = &run.status else {
            panic!("expected a divergence, got {:?}", run.status);
        };
        assert!(*t > 0.0 && *t < 10.0);
        assert_eq!(run.simulated, *t);
        assert!(
            reason.starts_with("tip deflection ")
                && reason.ends_with(" m exceeds the beam length 1 m"),
            "{reason}"
        );
        // The step that crossed the threshold is kept.
        let last = run.samples.last().unwrap();
        assert_eq!(last.t, *t);
        assert!(last.observables.tip_displacement.norm() > 1.0);
        assert!(
            run.samples[run.samples.len() - 2]
                .observables
                .tip_displacement
                .norm()
                <= 1.0
        );
    }

    #[test]
    fn a_non_finite_observable_is_a_divergence_and_is_not_recorded() {
        let mut toy = Toy::oscillator(0.1);
        toy.nan_after = 0.5;
        let run = drive_toy(&mut toy, &settings(0.1, 2.0), |_| {}).unwrap();
        assert_eq!(
            run.status,
            Status::Diverged {
                t: 0.5,
                reason: "the tip displacement u3 is NaN".to_string()
            }
        );
        assert_eq!(run.samples.len(), 5);
        assert!(run.samples.iter().all(|s| s.t < 0.5));
        assert_eq!(
            run.status.to_string(),
            "diverged at t = 0.5 s: the tip displacement u3 is NaN"
        );
    }

    #[test]
    fn a_non_finite_step_is_a_divergence() {
        let mut toy = Toy::oscillator(0.1);
        toy.bad_residual_after = 0.3;
        let run = drive_toy(&mut toy, &settings(0.1, 1.0), |_| {}).unwrap();
        let Status::Diverged { t, reason } = &run.status else {
            panic!("expected a divergence, got {:?}", run.status);
        };
        assert!((t - 0.3).abs() < 1e-12, "{t}");
        assert_eq!(
            reason,
            "the residual or the state became NaN or infinite in the step to t = 0.3 s"
        );
        // The state before the failed step is the last one kept.
        assert_eq!(run.steps, 2);
        assert_eq!(run.simulated, 0.2);
        assert_eq!(run.samples.len(), 3);
    }

    fn sample(t: f64, u: [f64; 3]) -> Sample {
        Sample {
            t,
            observables: Observables {
                hub_angle: 0.0,
                tip_displacement: Vector3::from(u),
                tip_rotation: Vector3::zeros(),
                hub_torque: 0.0,
            },
            energies: Energies::default(),
            q: vec![],
        }
    }

    #[test]
    fn extremes_of_synthetic_samples() {
        assert_eq!(extremes(&[]), None);
        let samples = [
            sample(0.0, [0.0, 0.0, 0.0]),
            sample(0.5, [-0.1, 0.3, 0.0]),
            sample(1.0, [-0.2, -0.4, 0.1]),
            sample(1.5, [-0.2, 0.2, -0.3]),
            sample(2.0, [0.05, 0.0, 0.0]),
        ];
        let e = extremes(&samples).unwrap();
        let x = |max, t_max, min, t_min| Extreme {
            max,
            t_max,
            min,
            t_min,
        };
        assert_eq!(e.tip_u[0], x(0.05, 2.0, -0.2, 1.0)); // the first time of a tie
        assert_eq!(e.tip_u[1], x(0.3, 0.5, -0.4, 1.0));
        assert_eq!(e.tip_u[2], x(0.1, 1.0, -0.3, 1.5));
        let peak = (0.04f64 + 0.16 + 0.01).sqrt();
        assert_eq!(e.tip_deflection.max, peak);
        assert_eq!(e.tip_deflection.t_max, 1.0);
        assert_eq!(e.tip_deflection.min, 0.0);
        assert_eq!(e.tip_deflection.t_min, 0.0);
    }

    #[test]
    fn real_time_factor_of_an_untimed_run_is_infinite() {
        assert_eq!(real_time_factor(2.0, Duration::from_secs(4)), 0.5);
        assert_eq!(real_time_factor(2.0, Duration::ZERO), f64::INFINITY);
    }
}
