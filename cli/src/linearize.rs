//! `ritz linearize SCENE [--at T] --out DIR`: a linear model of a scene (one link or a
//! chain) for control, about its static equilibrium or its state at time `T`
//! (docs/SCENES.md, "Linear models").
//!
//! `M δq̈ + (D + G) δq̇ + K δq = B_u δu` (`ritz::simulator::chain::Chain::linearise`) in
//! first-order form `ẋ = A x + B u`, `y = C x + D u`, `x = (δq, δq̇)`, written as
//! `DIR/linear.npz` (numpy's format: a zip of `.npy` arrays, float64, every array 2-D) and
//! `DIR/linear.json` (the names and units of states, inputs and outputs, the frame, the
//! operating point's time and rate, the scene and the ritz version).
//!
//! Exit status: 2 for bad input (the scene, `--at`, a missing `--out`, a scene that has no
//! equilibrium or is not planar; one line on stderr, nothing written), 1 when Newton
//! fails or the mass matrix is singular, 0 otherwise.

use std::io::{Cursor, Write};
use std::path::Path;

use ritz::nalgebra::{DMatrix, DVector};
use ritz::scene::{ChainScene, SceneFile};
use ritz::simulator::HubDrive;
use ritz::simulator::chain::Chain;
use ritz::simulator::integrator::{GeneralizedAlpha, SecondOrderSystem, State};
use ritz::{CompiledScene, Field};
use serde::Serialize;

use crate::Failure;
use crate::output::write_atomically;
use crate::run::check_out_dir;

/// The options of `ritz linearize`.
pub(crate) struct LinearizeOptions<'a> {
    pub scene: &'a Path,
    pub at: Option<f64>,
    pub out: Option<&'a Path>,
}

/// A named quantity of the model, with its unit.
#[derive(Clone, Debug, Serialize)]
pub struct Named {
    /// `link2.q_K3_0`, `joint2.angle`, `d(link2.q_K3_0)/dt`, …
    pub name: String,
    /// SI unit (`1` for an elastic coordinate: a curvature amplitude on the unit-length
    /// beam).
    pub unit: &'static str,
}

/// `linear.json`.
#[derive(Debug, Serialize)]
struct Description {
    scene: String,
    file: String,
    ritz_version: &'static str,
    /// `"static_equilibrium"` or `"state_at_time"`.
    operating_point: &'static str,
    /// The operating point's time, s.
    time: f64,
    /// `"hub"` (joint 1 turns at a prescribed non-zero rate: the model is written in its
    /// turning frame) or `"inertial"`.
    frame: &'static str,
    /// Joint 1's rate at the operating point, rad/s.
    rate: f64,
    states: Vec<Named>,
    inputs: Vec<Named>,
    outputs: Vec<Named>,
    /// The arrays in `linear.npz`, with their shapes.
    arrays: Vec<(String, [usize; 2])>,
}

fn named(name: String, unit: &'static str) -> Named {
    Named { name, unit }
}

/// The chain's coordinates' names (elastic coordinates of links 1…n field-major, then
/// torque-driven joints' angles) with their units.
pub fn coordinate_names(scene: &ChainScene) -> Vec<Named> {
    let mut names = Vec::new();
    for (k, link) in scene.links.iter().enumerate() {
        if let Some((model, _)) = &link.model {
            for field in model.fields() {
                for mode in 0..model.modes {
                    let unit = if matches!(field, Field::Phi12 | Field::Phi13) {
                        "rad"
                    } else {
                        "1"
                    };
                    names.push(named(
                        format!("link{}.q_{}_{mode}", k + 1, field.name()),
                        unit,
                    ));
                }
            }
        }
    }
    for (k, link) in scene.links.iter().enumerate() {
        if matches!(link.joint.motion, ritz::scene::HubMotion::Torque { .. }) {
            names.push(named(format!("joint{}.angle", k + 1), "rad"));
        }
    }
    names
}

/// Runs `ritz linearize`.
pub(crate) fn main(
    compiled: &'static [CompiledScene],
    options: &LinearizeOptions,
) -> Result<(), Failure> {
    let Some(out) = options.out else {
        return Err(Failure::Input(
            "ritz linearize: --out DIR is required (the directory for linear.npz and linear.json)"
                .into(),
        ));
    };
    let scene =
        match ritz::scene::load_any(options.scene).map_err(|e| Failure::Input(e.to_string()))? {
            SceneFile::Chain(chain) => chain,
            SceneFile::Link(scene) => scene.as_chain(),
        };
    for warning in &scene.warnings {
        eprintln!("warning: {}", crate::run::one_line(warning));
    }
    if let Some(t) = options.at
        && !(t.is_finite() && (0.0..=scene.simulation.duration).contains(&t))
    {
        return Err(Failure::Input(format!(
            "--at = {t}: must be a finite time in [0, simulation.duration = {}] s",
            scene.simulation.duration
        )));
    }
    check_out_dir(out)?;
    let mut chain = crate::chain_static::build(compiled, &scene)?;

    // The operating point and its inputs.
    let n = chain.initial_state().0.len();
    if n == 0 {
        return Err(Failure::Input(format!(
            "{}: the chain has no coordinates (rigid links on prescribed joints): nothing to linearise",
            scene.file.display()
        )));
    }
    let (t, q, v, a, inputs) = match options.at {
        None => {
            chain
                .make_static()
                .map_err(|e| Failure::Input(format!("{}: {e}", scene.file.display())))?;
            let equilibrium = chain
                .equilibrium()
                .map_err(|e| Failure::Failed(format!("{}: {e}", scene.file.display())))?;
            let mut inputs = chain.inputs_at(0.0);
            inputs.torques = equilibrium.holding_torques.clone();
            let zero = DVector::zeros(n);
            (0.0, equilibrium.q, zero.clone(), zero, inputs)
        }
        Some(time) => {
            let state = integrate_to(&mut chain, &scene, time)?;
            let inputs = chain.inputs_at(time);
            (time, state.q, state.v, state.a, inputs)
        }
    };
    let linear = chain.linearise(t, (&q, &v, &a), &inputs);
    let lu = linear.mass.clone().lu();
    let (Some(mk), Some(mc), Some(mb)) = (
        lu.solve(&linear.stiffness),
        lu.solve(&(&linear.damping + &linear.gyroscopic)),
        lu.solve(&linear.input),
    ) else {
        return Err(Failure::Failed(format!(
            "{}: the mass matrix is singular at the operating point",
            scene.file.display()
        )));
    };
    let nu = inputs.torques.len() + 6;
    let mut a_matrix = DMatrix::zeros(2 * n, 2 * n);
    a_matrix
        .view_mut((0, n), (n, n))
        .copy_from(&DMatrix::identity(n, n));
    a_matrix.view_mut((n, 0), (n, n)).copy_from(&(-&mk));
    a_matrix.view_mut((n, n), (n, n)).copy_from(&(-&mc));
    let mut b_matrix = DMatrix::zeros(2 * n, nu);
    b_matrix.view_mut((n, 0), (n, nu)).copy_from(&mb);
    // ẋ₀ = (q̇₀, q̈₀) with q̈₀ corrected once to r = 0 (zero at an equilibrium).
    let mut r = DVector::zeros(n);
    chain.residual(t, &q, &v, &a, &mut r);
    let a_exact = &a - lu.solve(&r).unwrap_or_else(|| DVector::zeros(n));
    let x0 = DVector::from_iterator(2 * n, q.iter().chain(v.iter()).copied());
    let xdot0 = DVector::from_iterator(2 * n, v.iter().chain(a_exact.iter()).copied());

    let hub_frame = match &chain.members()[0].drive {
        HubDrive::Prescribed(p) => p.state(t).rate != 0.0,
        HubDrive::Torque { .. } => false,
    };
    let rate = match &chain.members()[0].drive {
        HubDrive::Prescribed(p) => p.state(t).rate,
        HubDrive::Torque { .. } => chain.joint_coordinate(0).map_or(0.0, |j| v[j]),
    };
    let output = |chain: &Chain, q: &DVector<f64>, v: &DVector<f64>| -> DVector<f64> {
        outputs(chain, t, q, v, &a, hub_frame)
    };
    let y0 = output(&chain, &q, &v);
    let mut c_matrix = DMatrix::zeros(y0.len(), 2 * n);
    for j in 0..2 * n {
        let (mut qp, mut vp) = (q.clone(), v.clone());
        let base = x0[j];
        let e = f64::EPSILON.cbrt() * base.abs().max(1.0);
        let slot = |qp: &mut DVector<f64>, vp: &mut DVector<f64>, value: f64| {
            if j < n {
                qp[j] = value
            } else {
                vp[j - n] = value
            }
        };
        slot(&mut qp, &mut vp, base + e);
        let plus = output(&chain, &qp, &vp);
        slot(&mut qp, &mut vp, base - e);
        let minus = output(&chain, &qp, &vp);
        c_matrix.set_column(j, &((plus - minus) / (2.0 * e)));
    }
    let d_matrix = DMatrix::zeros(y0.len(), nu);

    let states = state_names(&scene);
    let input_names = input_names(&scene);
    let output_names = output_names(&scene);
    let column = |x: &DVector<f64>| DMatrix::from_column_slice(x.len(), 1, x.as_slice());
    let u0 = inputs.to_vector();
    let arrays: Vec<(&str, DMatrix<f64>)> = vec![
        ("A", a_matrix),
        ("B", b_matrix),
        ("C", c_matrix),
        ("D", d_matrix),
        ("x0", column(&x0)),
        ("u0", column(&u0)),
        ("y0", column(&y0)),
        ("xdot0", column(&xdot0)),
        ("M", linear.mass),
        ("D_damping", linear.damping),
        ("G", linear.gyroscopic),
        ("K", linear.stiffness),
    ];
    let description = Description {
        scene: scene.title.clone(),
        file: scene.file.display().to_string(),
        ritz_version: env!("CARGO_PKG_VERSION"),
        operating_point: if options.at.is_some() {
            "state_at_time"
        } else {
            "static_equilibrium"
        },
        time: t,
        frame: if hub_frame { "hub" } else { "inertial" },
        rate,
        states,
        inputs: input_names,
        outputs: output_names,
        arrays: arrays
            .iter()
            .map(|(name, m)| (name.to_string(), [m.nrows(), m.ncols()]))
            .collect(),
    };
    if let Some((name, _)) = arrays
        .iter()
        .find(|(_, m)| m.iter().any(|x| !x.is_finite()))
    {
        return Err(Failure::Failed(format!(
            "{}: the linear model's {name} is not finite at the operating point",
            scene.file.display()
        )));
    }
    let npz = npz(&arrays).map_err(|e| Failure::Failed(format!("cannot write linear.npz: {e}")))?;
    let mut json = serde_json::to_string_pretty(&description)
        .unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}"));
    json.push('\n');
    write_atomically(
        out,
        &[("linear.npz", &npz), ("linear.json", json.as_bytes())],
    )
    .map_err(Failure::Failed)?;
    let mut stdout = std::io::stdout().lock();
    writeln!(
        stdout,
        "{} ({}): linear model at {}, {} states, {} inputs, {} outputs, frame {}\n  wrote       {}",
        scene.title,
        scene.file.display(),
        if options.at.is_some() {
            format!("t = {t} s")
        } else {
            "the static equilibrium".to_string()
        },
        2 * n,
        nu,
        y0.len(),
        description.frame,
        out.display()
    )?;
    Ok(())
}

/// The state at `time` of a run from the scene's initial state (its step; the last step
/// shorter where `time` is not a multiple).
fn integrate_to(chain: &mut Chain, scene: &ChainScene, time: f64) -> Result<State, Failure> {
    let integration = scene.integration();
    let (q0, v0) = chain.initial_state();
    let failed = |e: ritz::simulator::integrator::IntegratorError| {
        Failure::Failed(format!("{}: {e}", scene.file.display()))
    };
    let mut state = State::new(0.0, q0, v0, chain).map_err(failed)?;
    let method = GeneralizedAlpha::new(integration.rho_inf).map_err(failed)?;
    let steps = ritz::simulator::driver::step_count(time, integration.step);
    let lengths = chain.lengths();
    for i in 1..=steps {
        if time == 0.0 {
            break;
        }
        let target = if i == steps {
            time
        } else {
            i as f64 * integration.step
        };
        let h = target - state.t;
        method
            .step(chain, &mut state, h, &integration.newton)
            .map_err(failed)?;
        state.t = target;
        if chain.tips_blown(&lengths) {
            return Err(Failure::Failed(format!(
                "{}: the run diverged by t = {target} s (a link's tip beyond its length): no linear model",
                scene.file.display()
            )));
        }
    }
    Ok(state)
}

/// `y`: torque-driven joints' angles (rest angles included) and rates, each link's tip
/// displacement in its frame, the end point (in joint 1's frame when `hub_frame`).
fn outputs(
    chain: &Chain,
    t: f64,
    q: &DVector<f64>,
    v: &DVector<f64>,
    a: &DVector<f64>,
    hub_frame: bool,
) -> DVector<f64> {
    let sample = chain.sample(t, q, v, a);
    let mut y = Vec::new();
    let joints = chain.torque_joints();
    for &k in &joints {
        y.push(sample.links[k].joint_angle);
    }
    for &k in &joints {
        y.push(v[chain.joint_coordinate(k).expect("torque-driven")]);
    }
    for link in &sample.links {
        y.extend(link.tip_displacement.iter());
    }
    let end = if hub_frame {
        let (s, c) = sample.links[0].joint_angle.sin_cos();
        [
            c * sample.end.x + s * sample.end.y,
            -s * sample.end.x + c * sample.end.y,
            sample.end.z,
        ]
    } else {
        [sample.end.x, sample.end.y, sample.end.z]
    };
    y.extend(end);
    DVector::from_vec(y)
}

fn state_names(scene: &ChainScene) -> Vec<Named> {
    let coordinates = coordinate_names(scene);
    let rates = coordinates.iter().map(|c| {
        named(
            format!("d({})/dt", c.name),
            if c.unit == "rad" { "rad/s" } else { "1/s" },
        )
    });
    let mut states = coordinates.clone();
    states.extend(rates);
    states
}

fn torque_joint_numbers(scene: &ChainScene) -> Vec<usize> {
    scene
        .links
        .iter()
        .enumerate()
        .filter(|(_, l)| matches!(l.joint.motion, ritz::scene::HubMotion::Torque { .. }))
        .map(|(k, _)| k + 1)
        .collect()
}

fn input_names(scene: &ChainScene) -> Vec<Named> {
    let mut inputs: Vec<Named> = torque_joint_numbers(scene)
        .into_iter()
        .map(|k| named(format!("joint{k}.torque"), "N m"))
        .collect();
    for c in ["x", "y", "z"] {
        inputs.push(named(format!("tip.force_{c}"), "N"));
    }
    for c in ["x", "y", "z"] {
        inputs.push(named(format!("tip.moment_{c}"), "N m"));
    }
    inputs
}

fn output_names(scene: &ChainScene) -> Vec<Named> {
    let joints = torque_joint_numbers(scene);
    let mut outputs: Vec<Named> = joints
        .iter()
        .map(|k| named(format!("joint{k}.angle"), "rad"))
        .collect();
    outputs.extend(
        joints
            .iter()
            .map(|k| named(format!("joint{k}.rate"), "rad/s")),
    );
    for k in 1..=scene.links.len() {
        for c in 1..=3 {
            outputs.push(named(format!("link{k}.tip_u{c}"), "m"));
        }
    }
    for c in ["x", "y", "z"] {
        outputs.push(named(format!("end_{c}"), "m"));
    }
    outputs
}

/// One array in numpy's `.npy` format (version 1.0, little-endian float64, C order).
pub fn npy(matrix: &DMatrix<f64>) -> Vec<u8> {
    let mut header = format!(
        "{{'descr': '<f8', 'fortran_order': False, 'shape': ({}, {}), }}",
        matrix.nrows(),
        matrix.ncols()
    );
    // Magic (6) + version (2) + length (2) + header + '\n', a multiple of 64.
    while (10 + header.len() + 1) % 64 != 0 {
        header.push(' ');
    }
    header.push('\n');
    let mut bytes = Vec::with_capacity(10 + header.len() + 8 * matrix.len());
    bytes.extend_from_slice(b"\x93NUMPY\x01\x00");
    bytes.extend_from_slice(&(header.len() as u16).to_le_bytes());
    bytes.extend_from_slice(header.as_bytes());
    for i in 0..matrix.nrows() {
        for j in 0..matrix.ncols() {
            bytes.extend_from_slice(&matrix[(i, j)].to_le_bytes());
        }
    }
    bytes
}

/// numpy's `.npz`: a zip of `NAME.npy` files (stored, not compressed).
pub fn npz(arrays: &[(&str, DMatrix<f64>)]) -> Result<Vec<u8>, zip::result::ZipError> {
    let mut zip = zip::ZipWriter::new(Cursor::new(Vec::new()));
    let options =
        zip::write::SimpleFileOptions::default().compression_method(zip::CompressionMethod::Stored);
    for (name, matrix) in arrays {
        zip.start_file(format!("{name}.npy"), options)?;
        zip.write_all(&npy(matrix))?;
    }
    Ok(zip.finish()?.into_inner())
}
