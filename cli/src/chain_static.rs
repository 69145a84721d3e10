//! `ritz static` and `ritz modes` on a chain scene: the static equilibrium with
//! torque-driven joints held at their rest angles (their holding torques reported),
//! joint 1 at its constant (a spin-up's final) rate, other joints fixed; and the
//! frequencies about it with every torque-driven joint locked
//! (`ritz::simulator::chain::Chain::{make_static, equilibrium_in, linearise}`).

use std::io::{self, Write};
use std::path::Path;

use ritz::CompiledScene;
use ritz::nalgebra::{DMatrix, DVector};
use ritz::scene::ChainScene;
use ritz::simulator::HubDrive;
use ritz::simulator::chain::{Chain, ChainEquilibrium};
use ritz::simulator::motion::Prescribed;
use ritz::simulator::vibration::Linearised;
use serde::Serialize;

use crate::Failure;
use crate::output::{Source, write_atomically};
use crate::run::{check_out_dir, choose_model, one_line};

/// One link at the equilibrium.
#[derive(Debug, Serialize)]
struct LinkAt {
    name: String,
    /// Tip displacement in the link's frame, m.
    tip_u: [f64; 3],
    /// The rotation vector of the tip's joint frame in the link's frame, rad.
    tip_rotation: [f64; 3],
    /// The link's elastic coordinates.
    q: Vec<f64>,
}

/// One joint at the equilibrium.
#[derive(Debug, Serialize)]
struct JointAt {
    joint: usize,
    /// `"held"` (torque-driven) or `"prescribed"`.
    drive: &'static str,
    /// Angle, rest angle included, rad.
    angle: f64,
    /// The holding torque (held) or the driving torque (prescribed), N m.
    torque: f64,
}

/// `static.json` of a chain.
#[derive(Debug, Serialize)]
struct ChainStatic {
    status: &'static str,
    links: Vec<LinkAt>,
    joints: Vec<JointAt>,
    /// The last link's tip, inertial at `t = 0`, m.
    end_point: [f64; 3],
    iterations: usize,
    load_steps: usize,
}

/// The chain of `scene`, each flexible link on its compiled model or the generic evaluator.
pub(crate) fn build(
    compiled: &'static [CompiledScene],
    scene: &ChainScene,
) -> Result<Chain, Failure> {
    build_with_sources(compiled, scene).map(|(chain, _)| chain)
}

/// [`build`], with which kinematics each flexible link runs on (by link index).
pub(crate) fn build_with_sources(
    compiled: &'static [CompiledScene],
    scene: &ChainScene,
) -> Result<(Chain, Vec<(usize, Source)>), Failure> {
    let mut failure = None;
    let mut sources = Vec::new();
    let chain = scene.chain(|k, model| {
        // A chain's link: every row (the root sums carry it to its predecessor).
        let table = format!("link[{k}].model");
        let uses = ritz_codegen::projection::Uses::ALL;
        match choose_model(compiled, model, &scene.file, &table, uses) {
            Ok(chosen) => {
                sources.push((k, chosen.source));
                Ok((chosen.kinematics, chosen.coordinates.into_owned()))
            }
            Err(e) => {
                failure = Some(e);
                Err(String::new())
            }
        }
    });
    match (chain, failure) {
        (Ok(chain), _) => Ok((chain, sources)),
        (Err(_), Some(failure)) => Err(failure),
        (Err(e), None) => Err(Failure::Input(format!("{}: {e}", scene.file.display()))),
    }
}

/// The chain's static problem and its equilibrium.
fn equilibrium(
    compiled: &'static [CompiledScene],
    scene: &ChainScene,
    rate: Option<f64>,
    steps: Option<usize>,
) -> Result<(Chain, ChainEquilibrium), Failure> {
    let file = scene.file.display();
    let mut chain = build(compiled, scene)?;
    if let Some(rate) = rate {
        if !matches!(chain.members()[0].drive, HubDrive::Prescribed(_)) {
            return Err(Failure::Input(format!(
                "{file}: --rate {rate}: joint 1 is torque-driven; --rate replaces a prescribed motion"
            )));
        }
        chain.set_drive(0, HubDrive::Prescribed(Prescribed::ConstantRate { rate }));
    }
    chain
        .make_static()
        .map_err(|e| Failure::Input(format!("{file}: {e}")))?;
    let equilibrium = chain
        .equilibrium_in(steps)
        .map_err(|e| Failure::Failed(format!("{file}: {e}")))?;
    Ok((chain, equilibrium))
}

/// `ritz static` on a chain: the equilibrium on stdout (a summary, or one JSON object
/// with `json`), and `DIR/static.json` with `out`.
pub(crate) fn statics(
    compiled: &'static [CompiledScene],
    scene: &ChainScene,
    (json, out, steps): (bool, Option<&Path>, Option<usize>),
) -> Result<(), Failure> {
    if let Some(dir) = out {
        check_out_dir(dir)?;
    }
    print_warnings(scene);
    if steps == Some(0) {
        return Err(Failure::Input("--steps 0: must be at least 1".into()));
    }
    let result = equilibrium(compiled, scene, None, steps);
    let (chain, equilibrium) = match result {
        Ok(found) => found,
        Err(failure) => {
            if json {
                let (status, reason) = match &failure {
                    Failure::Input(r) => ("error", r.clone()),
                    Failure::Failed(r) => ("failed", r.clone()),
                    _ => ("failed", String::new()),
                };
                let object = serde_json::json!({"status": status, "reason": one_line(&reason)});
                writeln!(io::stdout().lock(), "{object}")?;
            }
            return Err(failure);
        }
    };
    let zero = DVector::zeros(equilibrium.q.len());
    let states = chain.link_states(0.0, &equilibrium.q, &zero, &zero);
    let sample = chain.sample(0.0, &equilibrium.q, &zero, &zero);
    let links = scene
        .links
        .iter()
        .enumerate()
        .map(|(k, link)| {
            let offset = chain.offset(k);
            LinkAt {
                name: link.name.clone(),
                tip_u: sample.links[k].tip_displacement.into(),
                tip_rotation: sample.links[k].tip_rotation.map(|x| x + 0.0).into(),
                q: equilibrium.q.as_slice()[offset..offset + link.n_coordinates()].to_vec(),
            }
        })
        .collect();
    let joints = (0..scene.links.len())
        .map(|k| JointAt {
            joint: k + 1,
            drive: if chain.joint_coordinate(k).is_some() {
                "held"
            } else {
                "prescribed"
            },
            angle: states[k].joint.0,
            torque: states[k].joint_torque,
        })
        .collect();
    let object = ChainStatic {
        status: "converged",
        links,
        joints,
        end_point: sample.end.into(),
        iterations: equilibrium.iterations,
        load_steps: equilibrium.load_steps,
    };
    let mut stdout = io::stdout().lock();
    if write_object(&object, out, "static.json", json, &mut stdout)? {
        return Ok(());
    }
    writeln!(stdout, "{} ({})", scene.title, scene.file.display())?;
    writeln!(
        stdout,
        "  status      converged ({} Newton iterations, {} load steps)",
        object.iterations, object.load_steps
    )?;
    for (link, at) in scene.links.iter().zip(&object.links) {
        writeln!(
            stdout,
            "  {:<11} tip u = ({:.6e}, {:.6e}, {:.6e}) m, rotation ({:.6e}, {:.6e}, {:.6e}) rad",
            link.name,
            at.tip_u[0],
            at.tip_u[1],
            at.tip_u[2],
            at.tip_rotation[0],
            at.tip_rotation[1],
            at.tip_rotation[2]
        )?;
    }
    for joint in &object.joints {
        writeln!(
            stdout,
            "  joint {}     {} at {:.6} rad, torque {:.6e} N m",
            joint.joint, joint.drive, joint.angle, joint.torque
        )?;
    }
    if let Some(dir) = out {
        writeln!(stdout, "  wrote       {}", dir.display())?;
    }
    Ok(())
}

/// `modes.json` of a chain.
#[derive(Debug, Serialize)]
pub(crate) struct ChainModes {
    /// Joint 1's rate, rad/s.
    pub(crate) rate: f64,
    /// The lowest frequencies, rad/s.
    pub(crate) frequencies: Vec<f64>,
    pub(crate) damping_ratios: Vec<f64>,
    real_eigenvalues: Vec<f64>,
    stable: bool,
    /// The torque-driven joints, locked at their angles.
    locked_joints: Vec<usize>,
}

/// `ritz modes` on a chain: the frequencies about the equilibrium with every
/// torque-driven joint locked (joint 1 at `rate` when given).
pub(crate) fn modes(
    compiled: &'static [CompiledScene],
    scene: &ChainScene,
    (count, rate, json, out): (Option<usize>, Option<f64>, bool, Option<&Path>),
) -> Result<(), Failure> {
    if let Some(dir) = out {
        check_out_dir(dir)?;
    }
    print_warnings(scene);
    let object = modes_at(compiled, scene, rate, count)?;
    let mut stdout = io::stdout().lock();
    if write_object(&object, out, "modes.json", json, &mut stdout)? {
        return Ok(());
    }
    writeln!(
        stdout,
        "{} ({}): joint 1 at {} rad/s, torque-driven joints locked",
        scene.title,
        scene.file.display(),
        object.rate
    )?;
    for (k, (f, z)) in object
        .frequencies
        .iter()
        .zip(&object.damping_ratios)
        .enumerate()
    {
        writeln!(
            stdout,
            "  mode {}  {f:.6} rad/s  damping ratio {z:.3e}",
            k + 1
        )?;
    }
    if !object.stable {
        writeln!(stdout, "unstable: an eigenvalue has a positive real part")?;
    }
    Ok(())
}

/// The chain's modes about its equilibrium, every torque-driven joint locked, joint 1 at
/// `rate` when given; the lowest `count` (default 6) frequencies.
pub(crate) fn modes_at(
    compiled: &'static [CompiledScene],
    scene: &ChainScene,
    rate: Option<f64>,
    count: Option<usize>,
) -> Result<ChainModes, Failure> {
    if scene.links.iter().all(|link| link.is_rigid()) {
        return Err(Failure::Input(format!(
            "{}: the chain has no elastic coordinates (every link is rigid): it has no modes",
            scene.file.display()
        )));
    }
    let (mut chain, equilibrium) = equilibrium(compiled, scene, rate, None)?;
    let n = equilibrium.q.len();
    let zero = DVector::zeros(n);
    let mut inputs = chain.inputs_at(0.0);
    inputs.torques = equilibrium.holding_torques.clone();
    let linear = chain.linearise(0.0, (&equilibrium.q, &zero, &zero), &inputs);
    let elastic = chain.elastic();
    let block = |m: &DMatrix<f64>| {
        DMatrix::from_fn(elastic.len(), elastic.len(), |i, j| {
            m[(elastic[i], elastic[j])]
        })
    };
    let locked = Linearised {
        mass: block(&linear.mass),
        damping_gyroscopic: block(&(&linear.damping + &linear.gyroscopic)),
        stiffness: block(&linear.stiffness),
    };
    let pairs = locked
        .eigenpairs()
        .map_err(|e| Failure::Failed(format!("{}: {e}", scene.file.display())))?;
    let size = pairs.iter().map(|p| p.value.norm()).fold(0.0, f64::max);
    let mut oscillating: Vec<(f64, f64)> = pairs
        .iter()
        .filter(|p| p.value.im > 1e-9 * size.max(1.0))
        .map(|p| (p.value.im, -p.value.re / p.value.norm()))
        .collect();
    oscillating.sort_by(|a, b| a.0.total_cmp(&b.0));
    let count = count.unwrap_or(6).min(oscillating.len());
    let real: Vec<f64> = pairs
        .iter()
        .filter(|p| p.value.im.abs() <= 1e-9 * size.max(1.0))
        .map(|p| p.value.re)
        .collect();
    let rate = match &chain.members()[0].drive {
        HubDrive::Prescribed(p) => p.state(0.0).rate,
        HubDrive::Torque { .. } => 0.0,
    };
    let object = ChainModes {
        rate,
        frequencies: oscillating[..count].iter().map(|f| f.0).collect(),
        damping_ratios: oscillating[..count].iter().map(|f| f.1).collect(),
        // The matrices are central differences (about 1e-10 relative): an undamped
        // gyroscopic mode's eigenvalue leaves the imaginary axis by about 1e-7 of the
        // largest.
        stable: pairs.iter().all(|p| p.value.re <= 1e-6 * size.max(1.0)),
        real_eigenvalues: real,
        locked_joints: chain.torque_joints().iter().map(|k| k + 1).collect(),
    };
    Ok(object)
}

/// The scene's warnings on stderr, one line each.
/// Writes `object` pretty-printed to `DIR/name` when `out` is given, and prints it on one
/// line when `json`: `true` when it printed (the caller's report is then done).
fn write_object(
    object: &impl Serialize,
    out: Option<&Path>,
    name: &str,
    json: bool,
    stdout: &mut impl Write,
) -> Result<bool, Failure> {
    let text = serde_json::to_string_pretty(object)
        .map_err(|e| Failure::Failed(format!("cannot write JSON: {e}")))?;
    if let Some(dir) = out {
        write_atomically(dir, &[(name, format!("{text}\n").as_bytes())])
            .map_err(Failure::Failed)?;
    }
    if json {
        writeln!(
            stdout,
            "{}",
            serde_json::to_string(object).unwrap_or_default()
        )?;
    }
    Ok(json)
}

pub(crate) fn print_warnings(scene: &ChainScene) {
    for warning in &scene.warnings {
        eprintln!("warning: {}", one_line(warning));
    }
}
