//! A chain's fixed-step run: the rules of `driver::simulate` (steps, sampling stride,
//! divergence) with the chain's samples.

use std::time::{Duration, Instant};

use nalgebra::{DVector, Vector3};

use super::{Body, Chain, LinkState};
use crate::simulator::Integration;
use crate::simulator::driver::{MAX_SAMPLES, Peak, Status, seconds, significant, step_count};
use crate::simulator::dynamics::Energies;
use crate::simulator::integrator::{GeneralizedAlpha, IntegratorError, SecondOrderSystem, State};

/// One link at one time.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LinkSample {
    /// The joint's angle, rest angle included, rad.
    pub joint_angle: f64,
    /// `L u(1)`: the tip's elastic displacement relative to the clamped root, in the
    /// link's frame, m (zero for a rigid link).
    pub tip_displacement: Vector3<f64>,
    /// The rotation vector of the tip's joint frame `Q` relative to the link's frame, rad
    /// (`(0, 0, φ)` in plane).
    pub tip_rotation: Vector3<f64>,
    /// The joint's torque: a prescribed joint's driving torque, a torque-driven joint's
    /// applied torque, N m.
    pub joint_torque: f64,
}

/// What a chain's run records at one time.
#[derive(Clone, Debug, PartialEq)]
pub struct ChainSample {
    /// Time, s.
    pub t: f64,
    /// Each link, base outwards.
    pub links: Vec<LinkSample>,
    /// The inertial position of the last link's tip, m.
    pub end: Vector3<f64>,
    /// The chain's energies.
    pub energies: Energies,
    /// The chain's coordinates.
    pub q: Vec<f64>,
}

/// A finished chain run.
#[derive(Clone, Debug, PartialEq)]
pub struct ChainRun {
    /// Samples in time order.
    pub samples: Vec<ChainSample>,
    /// Completed or diverged.
    pub status: Status,
    /// Successful steps.
    pub steps: usize,
    /// Newton corrections over all steps.
    pub newton_iterations: usize,
    /// Wall-clock time of the run (initial state, steps and sampling).
    pub wall_time: Duration,
    /// Simulated time reached, s.
    pub simulated: f64,
    /// Each link's largest a-posteriori truncation estimate over the samples (the next
    /// series term at its tip, `FlexibleLink::truncation_estimate`) and when; `None` for a
    /// rigid link or at the generator's highest order.
    pub truncation_estimates: Vec<Option<Peak>>,
}

impl Chain {
    /// The sample at a state.
    pub fn sample(
        &self,
        t: f64,
        q: &DVector<f64>,
        v: &DVector<f64>,
        a: &DVector<f64>,
    ) -> ChainSample {
        self.with_states(t, (q.as_slice(), v.as_slice(), a.as_slice()), |states| {
            self.sample_of(t, q, states)
        })
    }

    /// The sample of the link states `states` at `(t, q)`.
    fn sample_of(&self, t: f64, q: &DVector<f64>, states: &[LinkState]) -> ChainSample {
        let links = states
            .iter()
            .zip(self.members())
            .map(|(state, member)| {
                let tip_displacement = match &member.body {
                    Body::Flexible(link) => {
                        state.tip.position - Vector3::new(link.radius() + link.length(), 0.0, 0.0)
                    }
                    Body::Rigid(_) => Vector3::zeros(),
                };
                LinkSample {
                    joint_angle: state.joint.0,
                    tip_displacement,
                    // The nearest rotation's vector: accurate to round-off at small
                    // angles (`atan2` in plane), where `acos` of the trace is not.
                    tip_rotation: crate::simulator::dynamics::nearest_rotation_vector(
                        &state.tip.frame,
                    ),
                    joint_torque: state.joint_torque,
                }
            })
            .collect();
        ChainSample {
            t,
            links,
            end: Chain::end_point(states),
            energies: self.energies_of(states),
            q: q.as_slice().to_vec(),
        }
    }

    /// Whether the last evaluation's state has a link tip beyond its length (`lengths`,
    /// [`Chain::lengths`]) or a non-finite tip (cheap: no evaluation).
    pub fn tips_blown(&self, lengths: &[f64]) -> bool {
        let states = self.states.borrow();
        states
            .iter()
            .zip(self.members())
            .zip(lengths)
            .any(|((state, member), &length)| {
                let tip = match &member.body {
                    Body::Flexible(link) => {
                        state.tip.position - Vector3::new(link.radius() + link.length(), 0.0, 0.0)
                    }
                    Body::Rigid(_) => Vector3::zeros(),
                };
                let deflection = tip.norm();
                !deflection.is_finite() || deflection > length
            })
    }

    /// The length of each link, the divergence threshold of its tip deflection.
    pub fn lengths(&self) -> Vec<f64> {
        self.members()
            .iter()
            .map(|m| match &m.body {
                Body::Flexible(link) => link.length(),
                Body::Rigid(rigid) => rigid.length,
            })
            .collect()
    }
}

/// Integrates `chain` as `driver::simulate` does a link: `⌈duration / step⌉` steps, a
/// sample at `t = 0` and after every step (every `k`-th beyond `MAX_SAMPLES` steps); a
/// run diverges when a value becomes non-finite or a link's tip deflection exceeds its
/// length.
///
/// # Errors
/// Newton's failures, singular matrices and a bad `rho_inf`, as `driver::simulate`.
pub fn simulate(
    chain: &mut Chain,
    integration: &Integration,
    duration: f64,
    mut on_step: impl FnMut(f64),
) -> Result<ChainRun, IntegratorError> {
    let start = Instant::now();
    let method = GeneralizedAlpha::new(integration.rho_inf)?;
    if chain.dimension() == 0 {
        return Ok(prescribed_run(chain, integration, duration, start, on_step));
    }
    let (q0, v0) = chain.initial_state();
    let mut state = State::new(0.0, q0, v0, chain)?;
    let lengths = chain.lengths();
    let n = step_count(duration, integration.step);
    let stride = n.div_ceil(MAX_SAMPLES).max(1);
    let mut samples = Vec::with_capacity(n / stride + 2);
    let (mut steps, mut newton_iterations) = (0, 0);
    let first = chain.sample(0.0, &state.q, &state.v, &state.a);
    let mut status = check(&first, &lengths);
    if status.as_ref().is_none_or(|(_, keep)| *keep) {
        samples.push(first);
    }
    if status.is_none() {
        for i in 1..=n {
            let target = if i == n {
                duration
            } else {
                i as f64 * integration.step
            };
            let h = target - state.t;
            match method.step(chain, &mut state, h, &integration.newton) {
                Ok(report) => {
                    state.t = target;
                    steps += 1;
                    newton_iterations += report.iterations;
                }
                Err(IntegratorError::NonFinite { .. }) => {
                    status = Some((
                        Status::Diverged {
                            t: target,
                            reason: format!(
                                "the residual or the state became NaN or infinite in the step \
                                 to t = {} s",
                                seconds(target)
                            ),
                        },
                        false,
                    ));
                    break;
                }
                Err(e) => return Err(e),
            }
            on_step(state.t);
            // Every step is checked (from the step's last evaluation, at its state); a
            // step that blew up is sampled.
            if i % stride == 0 || i == n || chain.tips_blown(&lengths) {
                let sample = chain.sample(state.t, &state.q, &state.v, &state.a);
                status = check(&sample, &lengths);
                if status.as_ref().is_none_or(|(_, keep)| *keep) {
                    samples.push(sample);
                }
                if status.is_some() {
                    break;
                }
            }
        }
    }
    let truncation_estimates = (0..chain.members().len())
        .map(|k| {
            let Body::Flexible(link) = &chain.members()[k].body else {
                return None;
            };
            let offset = chain.offset(k);
            samples
                .iter()
                .filter_map(|s| {
                    let max = link.truncation_estimate(&s.q[offset..])?;
                    max.is_finite().then_some(Peak { max, t: s.t })
                })
                .reduce(|a, b| if b.max > a.max { b } else { a })
        })
        .collect();
    Ok(ChainRun {
        truncation_estimates,
        samples,
        status: status.map_or(Status::Completed, |(s, _)| s),
        steps,
        newton_iterations,
        wall_time: start.elapsed(),
        simulated: state.t,
    })
}

/// The run of a chain without coordinates (rigid links on prescribed joints): its motion
/// is given, so each step is a sample of it.
fn prescribed_run(
    chain: &Chain,
    integration: &Integration,
    duration: f64,
    start: Instant,
    mut on_step: impl FnMut(f64),
) -> ChainRun {
    let n = step_count(duration, integration.step);
    let stride = n.div_ceil(MAX_SAMPLES).max(1);
    let empty = DVector::zeros(0);
    let mut samples = vec![chain.sample(0.0, &empty, &empty, &empty)];
    for i in 1..=n {
        let t = if i == n {
            duration
        } else {
            i as f64 * integration.step
        };
        on_step(t);
        if i % stride == 0 || i == n {
            samples.push(chain.sample(t, &empty, &empty, &empty));
        }
    }
    ChainRun {
        truncation_estimates: vec![None; chain.members().len()],
        samples,
        status: Status::Completed,
        steps: n,
        newton_iterations: 0,
        wall_time: start.elapsed(),
        simulated: duration,
    }
}

/// Why a sample ends the run (and whether it is kept): a non-finite value, or a tip
/// deflection beyond its link's length (kept).
fn check(sample: &ChainSample, lengths: &[f64]) -> Option<(Status, bool)> {
    let diverged = |reason: String| Status::Diverged {
        t: sample.t,
        reason,
    };
    if !all_finite(sample)
        && let Some((name, value)) = named_values(sample)
            .into_iter()
            .find(|(_, v)| !v.is_finite())
    {
        let what = if value.is_nan() { "NaN" } else { "infinite" };
        return Some((diverged(format!("the {name} is {what}")), false));
    }
    for (k, (link, &length)) in sample.links.iter().zip(lengths).enumerate() {
        let deflection = link.tip_displacement.norm();
        if deflection > length {
            return Some((
                diverged(format!(
                    "tip deflection of link {} {} m exceeds its length {length} m",
                    k + 1,
                    significant(deflection)
                )),
                true,
            ));
        }
    }
    None
}

/// Whether every value [`named_values`] names is finite (without naming them).
fn all_finite(sample: &ChainSample) -> bool {
    let e = &sample.energies;
    [e.kinetic, e.strain, e.potential, sample.end.norm()]
        .iter()
        .all(|x| x.is_finite())
        && sample.links.iter().all(|l| {
            [
                l.joint_angle,
                l.joint_torque,
                l.tip_rotation.norm(),
                l.tip_displacement.norm(),
            ]
            .iter()
            .all(|x| x.is_finite())
        })
        && sample.q.iter().all(|x| x.is_finite())
}

/// A sample's values with the names a divergence message gives them.
fn named_values(sample: &ChainSample) -> Vec<(String, f64)> {
    let e = &sample.energies;
    let mut values = vec![
        ("kinetic energy".to_string(), e.kinetic),
        ("strain energy".to_string(), e.strain),
        ("potential energy".to_string(), e.potential),
        ("end point".to_string(), sample.end.norm()),
    ];
    for (k, link) in sample.links.iter().enumerate() {
        let name = |what: &str| format!("{what} of link {}", k + 1);
        values.push((name("joint angle"), link.joint_angle));
        values.push((name("joint torque"), link.joint_torque));
        values.push((name("tip rotation"), link.tip_rotation.norm()));
        values.push((name("tip displacement"), link.tip_displacement.norm()));
    }
    for (i, q) in sample.q.iter().enumerate() {
        values.push((format!("coordinate q[{i}]"), *q));
    }
    values
}
