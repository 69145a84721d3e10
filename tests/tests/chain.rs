//! Chains of links (`ritz::simulator::chain`) against references computed without
//! ritz's chain: a rigid double pendulum's equations of motion in absolute angles (RK4),
//! the single link a welded pair of links makes, and the conservation laws of a free
//! chain.

use std::path::Path;

use ritz::nalgebra::{DVector, Matrix2, Vector2};
use ritz::scene::{self, ChainScene, ModelSpec, SceneFile};
use ritz::simulator::chain::{self, Body, Chain, Member, RigidLink};
use ritz::simulator::integrator::{GeneralizedAlpha, Newton, SecondOrderSystem, State};
use ritz::simulator::{HubDrive, TorqueProfile};
use ritz::{Coordinate, Kinematics};
use ritz_tests::elastica_chain::{
    self as elastica, Chain as ElasticaChain, Joint as ElasticaJoint, Link as ElasticaLink,
    Profile, Root,
};

/// Compiled kinematics of `model`'s key when the scenes compile it, else the generic
/// evaluator.
fn kinematics(model: &ModelSpec) -> Result<(Box<dyn Kinematics>, Vec<Coordinate>), String> {
    if let Some((k, c, _)) = ritz::CompiledScene::find(&ritz_scenes::COMPILED, &model.key()) {
        return Ok((Box::new(k), c.to_vec()));
    }
    let coordinates = ritz_codegen::series::runtime_coordinates(&model.field_specs());
    let generic = ritz::reference::generic::GenericKinematics::new(&coordinates, model.order)
        .map_err(|e| e.to_string())?;
    Ok((Box::new(generic), coordinates))
}

fn chain_scene(text: &str) -> ChainScene {
    match scene::parse_any(text, Path::new("test.toml")).expect("the test scene parses") {
        SceneFile::Chain(chain) => chain,
        SceneFile::Link(_) => panic!("not a chain scene"),
    }
}

fn build(scene: &ChainScene) -> Chain {
    scene
        .chain(|_, model| kinematics(model))
        .expect("the chain builds")
}

/// Integrates `chain` for `duration` with steps `h`, calling `each` after every step.
fn integrate(
    chain: &mut Chain,
    rho_inf: f64,
    h: f64,
    duration: f64,
    mut each: impl FnMut(&Chain, &State),
) -> State {
    let (q0, v0) = chain.initial_state();
    let mut state = State::new(0.0, q0, v0, chain).expect("consistent start");
    let method = GeneralizedAlpha::new(rho_inf).expect("valid rho_inf");
    let newton = Newton {
        tolerance: 1e-12,
        max_iterations: 30,
    };
    let steps = (duration / h).round() as usize;
    for i in 1..=steps {
        let target = i as f64 * h;
        let step = target - state.t;
        method
            .step(chain, &mut state, step, &newton)
            .expect("the step converges");
        state.t = target;
        each(chain, &state);
    }
    state
}

// ----- a rigid double pendulum ------------------------------------------------------

/// Two uniform rods, lengths `l`, masses `m`, at absolute angles `α` from `X`, under
/// gravity `g` along `−Y`: `M(α) α̈ + c sin(α₁ − α₂) (α̇₂², −α̇₁²) + ∂V/∂α = 0` with
/// `M₁₁ = m₁l₁²/3 + m₂l₁²`, `M₁₂ = c cos(α₁ − α₂)`, `M₂₂ = m₂l₂²/3`, `c = m₂l₁l₂/2`,
/// `∂V/∂α = g ((m₁/2 + m₂) l₁ cos α₁, m₂ l₂/2 cos α₂)`; classical RK4.
fn double_pendulum(
    (l, m, g): ([f64; 2], [f64; 2], f64),
    alpha0: [f64; 2],
    h: f64,
    duration: f64,
) -> [f64; 2] {
    let c = m[1] * l[0] * l[1] / 2.0;
    let rate = |x: &[f64; 4]| -> [f64; 4] {
        let (a1, a2, w1, w2) = (x[0], x[1], x[2], x[3]);
        let (s, co) = (a1 - a2).sin_cos();
        let mass = Matrix2::new(
            m[0] * l[0] * l[0] / 3.0 + m[1] * l[0] * l[0],
            c * co,
            c * co,
            m[1] * l[1] * l[1] / 3.0,
        );
        let rhs = -Vector2::new(
            c * s * w2 * w2 + g * (0.5 * m[0] + m[1]) * l[0] * a1.cos(),
            -c * s * w1 * w1 + g * 0.5 * m[1] * l[1] * a2.cos(),
        );
        let acc = mass.lu().solve(&rhs).expect("regular mass matrix");
        [w1, w2, acc[0], acc[1]]
    };
    let mut x = [alpha0[0], alpha0[1], 0.0, 0.0];
    let steps = (duration / h).round() as usize;
    let add = |x: &[f64; 4], k: &[f64; 4], f: f64| std::array::from_fn(|i| x[i] + f * k[i]);
    for _ in 0..steps {
        let k1 = rate(&x);
        let k2 = rate(&add(&x, &k1, 0.5 * h));
        let k3 = rate(&add(&x, &k2, 0.5 * h));
        let k4 = rate(&add(&x, &k3, h));
        x = std::array::from_fn(|i| x[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]));
    }
    [x[0], x[1]]
}

/// The chain of two rigid links on free (zero-torque) joints, rest angles `β`.
fn rigid_pendulum(l: [f64; 2], m: [f64; 2], beta: [f64; 2], g: f64) -> Chain {
    let member = |k: usize| Member {
        name: format!("rod{k}"),
        body: Body::Rigid(RigidLink {
            length: l[k],
            rho_a: m[k] / l[k],
            rho_i: [0.0; 3],
            radius: 0.0,
            payload: None,
        }),
        rest_angle: beta[k],
        drive: HubDrive::Torque {
            inertia: 0.0,
            profile: TorqueProfile::Constant { amplitude: 0.0 },
        },
        gravity: true,
    };
    Chain::new(vec![member(0), member(1)], Some([0.0, -g, 0.0]), None).expect("a chain")
}

#[test]
fn a_rigid_double_pendulum_follows_its_equations_of_motion() {
    let (l, m, g) = ([1.0, 0.8], [2.0, 1.2], 9.81);
    let beta = [0.3, 0.5];
    let duration = 2.0;
    let reference = double_pendulum((l, m, g), [beta[0], beta[0] + beta[1]], 1e-4, duration);
    let mut errors = Vec::new();
    for h in [2e-3, 1e-3] {
        let mut chain = rigid_pendulum(l, m, beta, g);
        let state = integrate(&mut chain, 1.0, h, duration, |_, _| {});
        // Absolute angles: α₁ = β₁ + θ₁, α₂ = α₁ + β₂ + θ₂.
        let a1 = beta[0] + state.q[0];
        let a2 = a1 + beta[1] + state.q[1];
        let error = (a1 - reference[0]).abs().max((a2 - reference[1]).abs());
        println!("h = {h}: α = ({a1:.9}, {a2:.9}), reference {reference:.9?}, error {error:.3e}");
        errors.push(error);
    }
    // Second order in h.
    let ratio = errors[0] / errors[1];
    println!("error ratio {ratio:.3}");
    assert!((3.5..4.5).contains(&ratio), "ratio {ratio}");
    assert!(errors[1] < 1e-4, "{errors:?}");
}

// ----- a free chain conserves energy and angular momentum -------------------------

const FREE_CHAIN: &str = r#"
[[link]]
[link.beam]
length = 2.0
rho_a = 1.0
ei = [40.0, 40.0]
[link.model]
order = 2
modes = 4
effects = ["bending_z"]
[link.joint]
motion = { kind = "torque", inertia = 0.05, profile = { kind = "pulse", amplitude = 3.0, duration = 0.3 } }
[[link]]
[link.beam]
length = 1.5
rho_a = 0.8
ei = [30.0, 30.0]
[link.model]
order = 2
modes = 4
effects = ["bending_z"]
[link.joint]
angle = 0.7
motion = { kind = "torque", inertia = 0.02, profile = { kind = "constant", amplitude = 0.0 } }
[simulation]
duration = 2.0
step = 0.001
rho_inf = 1.0
"#;

#[test]
fn a_free_chain_conserves_angular_momentum_and_energy() {
    let scene = chain_scene(FREE_CHAIN);
    let mut drift = Vec::new();
    for h in [2e-3, 1e-3] {
        let mut chain = build(&scene);
        let (mut h0, mut e0) = (None::<f64>, None::<f64>);
        let (mut dh, mut de, mut scale_h, mut scale_e) = (0.0_f64, 0.0_f64, 0.0_f64, 0.0_f64);
        integrate(&mut chain, 1.0, h, 1.5, |chain, state| {
            // After the pulse no external torque acts: both are constants.
            if state.t < 0.3 + 1e-9 {
                return;
            }
            let momentum = chain.angular_momentum(state.t, &state.q, &state.v);
            let e = chain.energies(state.t, &state.q, &state.v);
            let energy = e.total();
            let (h0, e0) = (*h0.get_or_insert(momentum), *e0.get_or_insert(energy));
            dh = dh.max((momentum - h0).abs());
            de = de.max((energy - e0).abs());
            scale_h = scale_h.max(momentum.abs());
            scale_e = scale_e.max(e.kinetic.max(e.strain));
        });
        println!(
            "h = {h}: angular momentum drift {:.3e} relative, energy drift {:.3e} relative",
            dh / scale_h,
            de / scale_e
        );
        drift.push((dh / scale_h, de / scale_e));
    }
    // The integrator's drift, second order in h (ρ∞ = 1 conserves neither exactly).
    for (i, what) in [(0, "angular momentum"), (1, "energy")] {
        let (coarse, fine) = if i == 0 {
            (drift[0].0, drift[1].0)
        } else {
            (drift[0].1, drift[1].1)
        };
        assert!(coarse / fine > 3.0, "{what}: {drift:?}");
    }
    assert!(drift[1].0 < 1e-4 && drift[1].1 < 1e-3, "{drift:?}");
}

/// `dH/dt` about `Z` and `dE/dt` along the motion the equations define from `(q, q̇)` at
/// `t` (`q̈` solving them), by central differences of step `eps` along `(q̇, q̈)` (error
/// `O(ε²)`), with the kinetic energy there.
fn conservation_rates(
    chain: &mut Chain,
    t: f64,
    (q, v): (&DVector<f64>, &DVector<f64>),
    eps: f64,
) -> (f64, f64, f64) {
    let state = State::new(t, q.clone(), v.clone(), chain).expect("solvable");
    let a = &state.a;
    let along = |sign: f64| (q + sign * eps * v, v + sign * eps * a);
    let ((qp, vp), (qm, vm)) = (along(1.0), along(-1.0));
    let h_rate =
        (chain.angular_momentum(t, &qp, &vp) - chain.angular_momentum(t, &qm, &vm)) / (2.0 * eps);
    let e_rate =
        (chain.energies(t, &qp, &vp).total() - chain.energies(t, &qm, &vm).total()) / (2.0 * eps);
    (h_rate, e_rate, chain.energies(t, q, v).kinetic)
}

/// The equations themselves conserve: along the motion they define, `dH/dt` is the
/// torque of the first joint (the only external one) and `dE/dt` the joints' power,
/// `Σ τ_k θ̇_k`, at any state. The rates are central differences along `(q̇, q̈)` with `q̈`
/// solving the equations (error `O(ε²)`).
#[test]
fn the_chain_equations_conserve_angular_momentum_and_energy() {
    let scene = chain_scene(FREE_CHAIN);
    let mut chain = build(&scene);
    let n = chain.initial_state().0.len();
    let t = 0.1; // during the pulse: τ₁ = 3 N m, τ₂ = 0
    let mut worst: (f64, f64) = (0.0, 0.0);
    for trial in 0..6 {
        let value =
            |i: usize, scale: f64| scale * ((1.7 * (i + 1) as f64 + 0.9 * trial as f64).sin());
        let q = DVector::from_fn(n, |i, _| value(i, if i < n - 2 { 0.05 } else { 1.0 }));
        let v = DVector::from_fn(n, |i, _| value(i + 7, if i < n - 2 { 0.5 } else { 2.0 }));
        let (h_rate, e_rate, kinetic) = conservation_rates(&mut chain, t, (&q, &v), 2e-6);
        let power = 3.0 * v[n - 2];
        let (dh, de) = (
            (h_rate - 3.0).abs() / 3.0,
            (e_rate - power).abs() / (kinetic / 1.0),
        );
        println!(
            "trial {trial}: dH/dt = {h_rate:.12} (τ₁ = 3), dE/dt = {e_rate:.9} (power {power:.9}), relative {dh:.2e}, {de:.2e}"
        );
        worst = (worst.0.max(dh), worst.1.max(de));
    }
    assert!(worst.0 < 5e-9, "{worst:?}");
    assert!(worst.1 < 1e-9, "{worst:?}");
}

// ----- a welded pair of links is one link of twice the length --------------------

/// The spin-up of a 10 m link (Kane, Ryan & Banerjee's beam at Ω = 6 rad/s) as one link,
/// or as two 5 m links welded straight (a fixed joint at angle 0), `modes` per field, at
/// order 4 (truncation well below the comparison).
fn spin_up_text(links: usize, modes: usize) -> String {
    let length = 10.0 / links as f64;
    let model = format!("order = 4\nmodes = {modes}\neffects = [\"bending_z\"]\n");
    let beam = format!("length = {length}\nrho_a = 1.2\nei = [1.4e4, 1.4e4]\n");
    let simulation = "[simulation]\nduration = 8.0\nstep = 0.005\nrho_inf = 0.9\n";
    let spin_up = "motion = { kind = \"spin_up\", rate = 6.0, ramp = 15.0 }\n";
    if links == 1 {
        return format!("[beam]\n{beam}[model]\n{model}[hub]\n{spin_up}{simulation}");
    }
    let mut text = String::new();
    for k in 0..links {
        let joint = if k == 0 {
            spin_up.to_string()
        } else {
            "motion = { kind = \"fixed\" }\n".into()
        };
        text.push_str(&format!(
            "[[link]]\n[link.beam]\n{beam}[link.model]\n{model}[link.joint]\n{joint}"
        ));
    }
    text + simulation
}

/// The peak of the tip's in-plane deflection in the hub frame, and its time.
fn single_link_peak(modes: usize) -> (f64, f64) {
    let text = spin_up_text(1, modes);
    let scene = scene::parse(&text, Path::new("single.toml")).expect("parses");
    let (kinematics, coordinates) = kinematics(&scene.model).expect("kinematics");
    let mut link =
        ritz::simulator::dynamics::FlexibleLink::new(&scene.link(), kinematics, &coordinates)
            .expect("link");
    let run = ritz::simulator::driver::simulate(
        &mut link,
        &scene.integration(),
        scene.simulation.duration,
        |_| {},
    )
    .expect("runs");
    let peak = run.extremes().expect("samples").tip_u[1];
    if -peak.min > peak.max {
        (-peak.min, peak.t_min)
    } else {
        (peak.max, peak.t_max)
    }
}

fn welded_peak(modes: usize) -> (f64, f64) {
    let scene = chain_scene(&spin_up_text(2, modes));
    let mut chain = build(&scene);
    let run = chain::simulate(
        &mut chain,
        &scene.integration(),
        scene.simulation.duration,
        |_| {},
    )
    .expect("runs");
    run.samples
        .iter()
        .map(|s| {
            let (sin, cos) = s.links[0].joint_angle.sin_cos();
            let u2 = -sin * s.end.x + cos * s.end.y;
            (u2.abs(), s.t)
        })
        .fold((0.0, 0.0), |a, b| if b.0 > a.0 { b } else { a })
}

#[test]
fn two_links_welded_straight_are_one_link_of_twice_the_length() {
    // The two Ritz spaces differ (the pair's trial functions are piecewise, joined at the
    // weld), so the peaks agree to their discretisation error, which shrinks with modes.
    let mut differences = Vec::new();
    for modes in [2, 3, 4] {
        let (single, t_single) = single_link_peak(2 * modes);
        let (welded, t_welded) = welded_peak(modes);
        let difference = (welded - single).abs() / single;
        println!(
            "{modes} modes a link: welded {welded:.6} m at {t_welded} s, single ({} modes) \
             {single:.6} m at {t_single} s, difference {difference:.3e}",
            2 * modes
        );
        differences.push(difference);
    }
    // Within 0.1 % from 2 modes a link; at 3 and 4 the integrator's error (h = 0.005)
    // is left: 4.1e-7 and 6.3e-7 measured.
    assert!(differences[0] < 1e-3, "{differences:?}");
    assert!(
        differences[1] < 5e-6 && differences[2] < 5e-6,
        "{differences:?}"
    );
}

// ----- the joint frame differs from the exact tip frame at the truncation's order ---

/// A joint turns about the polar factor of its link's truncated `R_ek^(m)(1)`: in plane,
/// the rotation by `φ = atan2(R₂₁, R₁₁)` (also the angle of either column, so
/// Gram–Schmidt from `e1` or `e2` gives the same frame). Against the exact tip rotation
/// (`reference::exact`, Magnus integration) it is off by the series' tail
/// `Σ_{j>m} θ^j/j!` at most (`θ = ∫|K|`), at order `θ^{m+1}` (even `m`) or `θ^{m+2}`
/// (odd `m`): the frame changes a chain's results only at the truncation's order.
#[test]
fn the_joint_frame_differs_from_the_exact_tip_frame_at_the_truncation_order() {
    let spec = |order: usize| ModelSpec {
        order,
        basis: ritz::Basis::Legendre,
        modes: 3,
        effects: [ritz::scene::Effect::BendingZ].into_iter().collect(),
        base: ritz::BaseClass::Planar,
    };
    for order in 1..=6 {
        let (kinematics, coordinates) = kinematics(&spec(order)).expect("kinematics");
        let mut errors = Vec::new();
        for theta in [0.2, 0.5, 1.0] {
            // A curvature of one sign, total rotation θ: K3 = θ (ψ₀ + ½ ψ₁) / ∫|…|.
            let shape = [1.0, 0.5, 0.2];
            let field = ritz::reference::exact::RitzField {
                coordinates: &coordinates,
                q: &shape,
            };
            let total: f64 = (0..400)
                .map(|i| {
                    use ritz::reference::exact::StrainField;
                    field.strain((i as f64 + 0.5) / 400.0).curvature.z.abs() / 400.0
                })
                .sum();
            let q: Vec<f64> = shape.iter().map(|s| s * theta / total).collect();
            let exact = ritz::reference::exact::pose(
                &ritz::reference::exact::RitzField {
                    coordinates: &coordinates,
                    q: &q,
                },
                1.0,
            )
            .pose
            .rotation;
            let truncated = kinematics.tip(&q).rotation;
            let angle = |r: &ritz::nalgebra::Matrix3<f64>| r[(1, 0)].atan2(r[(0, 0)]);
            let error = (angle(&truncated) - angle(&exact)).abs();
            let mut tail = 0.0;
            let mut term = 1.0;
            for j in 1..=40 {
                term *= theta / j as f64;
                if j > order {
                    tail += term;
                }
            }
            println!("order {order}, θ = {theta}: |φ − φ_exact| = {error:.3e}, tail {tail:.3e}");
            assert!(error <= tail * 1.0001, "order {order}, θ = {theta}");
            errors.push(error);
        }
        // The observed order in θ: m + 1 for even m, m + 2 for odd m (the polar angle of
        // a truncation at odd m is one order better than its entries).
        let observed = (errors[1] / errors[0]).ln() / (0.5_f64 / 0.2).ln();
        let expected = (order + 1 + order % 2) as f64;
        println!("order {order}: observed order {observed:.2}, expected {expected}");
        assert!(
            (observed - expected).abs() < 0.35,
            "order {order}: {observed}"
        );
    }
}

// ----- against the discrete elastica (tests/src/elastica_chain.rs) --------------------

/// Two 1 m links (ρA = 1 kg/m, EI = 20 N m²): `joint1` and `joint2` the two joints'
/// `[link.joint]` bodies (ritz), run for 1.5 s with steps of 1 ms at order `order`.
/// Returns the inertial positions of link 1's tip and of the end point every 0.1 s.
fn ritz_arm(joint1: &str, joint2: &str, order: usize) -> Vec<[[f64; 2]; 2]> {
    ritz_arm_with(joint1, joint2, order, [0.0; 2])
}

/// [`ritz_arm`] with point masses `masses` at the links' tips (payloads).
fn ritz_arm_with(joint1: &str, joint2: &str, order: usize, masses: [f64; 2]) -> Vec<[[f64; 2]; 2]> {
    let link = |joint: &str, mass: f64| {
        let (effects, payload) = if mass > 0.0 {
            (
                "\"bending_z\", \"payload\"",
                format!("[link.payload]\nmass = {mass}\n"),
            )
        } else {
            ("\"bending_z\"", String::new())
        };
        format!(
            "[[link]]\n[link.beam]\nlength = 1.0\nrho_a = 1.0\nei = [20.0, 20.0]\n\
             [link.model]\norder = {order}\nmodes = 4\neffects = [{effects}]\n\
             [link.joint]\n{joint}\n{payload}"
        )
    };
    let text = format!(
        "{}{}[simulation]\nduration = 1.5\nstep = 0.001\nrho_inf = 1.0\nnewton_tolerance = 1e-12\n",
        link(joint1, masses[0]),
        link(joint2, masses[1])
    );
    let scene = chain_scene(&text);
    let mut chain = build(&scene);
    let run = chain::simulate(&mut chain, &scene.integration(), 1.5, |_| {}).expect("runs");
    (0..=15)
        .map(|k| {
            let s = &run.samples[100 * k];
            assert!((s.t - 0.1 * k as f64).abs() < 1e-9);
            let zero = DVector::zeros(s.q.len());
            let q = DVector::from_column_slice(&s.q);
            let states = chain.link_states(s.t, &q, &zero, &zero);
            let tip1 = Chain::end_point(&states[..1]);
            [[tip1.x, tip1.y], [s.end.x, s.end.y]]
        })
        .collect()
}

/// The same arm as a discrete elastica of `rods` rods a link, positions every 0.1 s.
fn elastica_arm(
    root: Root,
    joint: ElasticaJoint,
    rods: usize,
    masses: [f64; 2],
) -> Vec<[[f64; 2]; 2]> {
    let link = |mass: f64| ElasticaLink {
        tip_mass: mass,
        ..ElasticaLink::new(1.0, 1.0, 20.0, rods)
    };
    let arm = ElasticaChain::new(vec![link(masses[0]), link(masses[1])], root, vec![joint]);
    let intervals = 15;
    let steps =
        intervals * (1.5 / (intervals as f64 * elastica::stable_step(&arm))).ceil() as usize;
    let mut out = Vec::new();
    elastica::simulate_with(&arm, 1.5 / steps as f64, 1.5, steps / intervals, |s| {
        out.push([s.tips[0], s.tips[1]]);
    });
    assert_eq!(out.len(), intervals + 1);
    out
}

/// The elastica at 8 and 16 rods a link, extrapolated (second order in 1/N).
fn elastica_reference(
    root: impl Fn() -> Root,
    joint: impl Fn() -> ElasticaJoint,
) -> Vec<[[f64; 2]; 2]> {
    elastica_reference_with(root, joint, [0.0; 2])
}

/// [`elastica_reference`] with point masses `masses` at the links' tips.
fn elastica_reference_with(
    root: impl Fn() -> Root,
    joint: impl Fn() -> ElasticaJoint,
    masses: [f64; 2],
) -> Vec<[[f64; 2]; 2]> {
    let coarse = elastica_arm(root(), joint(), 8, masses);
    let fine = elastica_arm(root(), joint(), 16, masses);
    coarse
        .iter()
        .zip(&fine)
        .map(|(c, f)| {
            std::array::from_fn(|p| std::array::from_fn(|i| f[p][i] + (f[p][i] - c[p][i]) / 3.0))
        })
        .collect()
}

/// The largest distance between two position histories, relative to the largest
/// deflection of the second from `rigid` (each point's rigid path).
fn history_difference(
    a: &[[[f64; 2]; 2]],
    b: &[[[f64; 2]; 2]],
    rigid: impl Fn(usize, usize) -> [f64; 2],
) -> f64 {
    let (mut worst, mut scale): (f64, f64) = (0.0, 0.0);
    for (k, (pa, pb)) in a.iter().zip(b).enumerate() {
        for p in 0..2 {
            let r = rigid(k, p);
            worst = worst.max((pa[p][0] - pb[p][0]).hypot(pa[p][1] - pb[p][1]));
            scale = scale.max((pb[p][0] - r[0]).hypot(pb[p][1] - r[1]));
        }
    }
    worst / scale
}

/// The arm with joints `joints` (`[link.joint]` bodies) at orders 2, 4 and 6 against the
/// elastica's history `reference` (`history_difference` with the rigid positions
/// `rigid`), printed under `name`; asserts that the truncation's error falls with the
/// order (order 2 is far off here: the links turn the next one's base through large
/// angles; at order 6 what is left is the reference's and the time step's).
fn errors_by_order(
    name: &str,
    (joint1, joint2): (&str, &str),
    reference: &[[[f64; 2]; 2]],
    rigid: impl Fn(usize, usize) -> [f64; 2] + Copy,
) -> Vec<f64> {
    let errors: Vec<f64> = [2, 4, 6]
        .into_iter()
        .map(|order| {
            let difference =
                history_difference(&ritz_arm(joint1, joint2, order), reference, rigid);
            println!(
                "{name}, order {order}: largest difference {difference:.3e} of the largest deflection"
            );
            difference
        })
        .collect();
    assert!(errors[0] > errors[1] && errors[1] > errors[2], "{errors:?}");
    errors
}

#[test]
fn a_right_angle_arm_follows_the_discrete_elastica() {
    // Spun up to 2 rad/s over 1 s, the forearm welded at a right angle.
    let reference = elastica_reference(
        || Root::clamped(Profile::spin_up(2.0, 1.0)),
        || ElasticaJoint::weld(std::f64::consts::FRAC_PI_2),
    );
    let hub = ritz::simulator::motion::Prescribed::SpinUp {
        rate: 2.0,
        ramp: 1.0,
    };
    let rigid = |k: usize, p: usize| {
        let (s, c) = hub.state(0.1 * k as f64).angle.sin_cos();
        let (x, y) = if p == 0 { (1.0, 0.0) } else { (1.0, 1.0) };
        [c * x - s * y, s * x + c * y]
    };
    let errors = errors_by_order(
        "right-angle arm",
        (
            "motion = { kind = \"spin_up\", rate = 2.0, ramp = 1.0 }",
            "angle = 1.5707963267948966\nmotion = { kind = \"fixed\" }",
        ),
        &reference,
        rigid,
    );
    assert!(errors[2] < 3e-4, "{errors:?}");
}

#[test]
fn a_driven_forearm_on_a_flexible_upper_arm_follows_the_discrete_elastica() {
    // The hub fixed, the elbow driven through 3 rad: spun up to 3 rad/s over 1 s.
    let reference = elastica_reference(
        || Root::clamped(Profile::Zero),
        || ElasticaJoint::Welded {
            rest: 0.0,
            motion: Profile::spin_up(3.0, 1.0),
        },
    );
    let elbow = ritz::simulator::motion::Prescribed::SpinUp {
        rate: 3.0,
        ramp: 1.0,
    };
    let rigid = |k: usize, p: usize| {
        if p == 0 {
            return [1.0, 0.0];
        }
        let (s, c) = elbow.state(0.1 * k as f64).angle.sin_cos();
        [1.0 + c, s]
    };
    let errors = errors_by_order(
        "driven forearm",
        (
            "motion = { kind = \"fixed\" }",
            "motion = { kind = \"spin_up\", rate = 3.0, ramp = 1.0 }",
        ),
        &reference,
        rigid,
    );
    assert!(errors[2] < 6e-4, "{errors:?}");
}

// ----- linear models -----------------------------------------------------------------

/// The chain of a one-link scene file under `scenes/`.
fn shipped_chain(name: &str) -> (ChainScene, Chain) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../scenes")
        .join(name);
    let scene = match scene::load_any(&path).expect("shipped scene") {
        SceneFile::Link(scene) => scene.as_chain(),
        SceneFile::Chain(chain) => chain,
    };
    let chain = build(&scene);
    (scene, chain)
}

/// The linear model of a one-link scene as a chain (the chain's exact tangent) has the
/// frequencies `ritz modes` finds on the link's exact tangent: measured 1.8e-14, 0, 0 and
/// 5.9e-13 relative (2.6e-12 to 3.7e-10 on the central differences before).
#[test]
fn a_linear_model_has_the_frequencies_of_ritz_modes() {
    use ritz::simulator::statics::{self, StaticSettings};
    use ritz::simulator::vibration::Linearised;
    let frequencies = |l: &Linearised| -> Vec<f64> {
        let mut f: Vec<f64> = l
            .eigenpairs()
            .expect("eigenpairs")
            .iter()
            .filter(|p| p.value.im > 1e-9)
            .map(|p| p.value.im)
            .collect();
        f.sort_by(f64::total_cmp);
        f
    };
    for name in [
        "spin_up.toml",
        "free_vibration.toml",
        "shear_stiff.toml",
        "arm_payload_gravity.toml",
    ] {
        // The scene with a torque-driven hub held fixed (`ritz modes` holds it; the
        // chain's linear model would keep its free rotation).
        let path = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../scenes")
            .join(name);
        let text: String = std::fs::read_to_string(&path)
            .expect("shipped scene")
            .lines()
            .map(
                |line| match line.starts_with("motion = { kind = \"torque\"") {
                    true => "motion = { kind = \"fixed\" }\n".to_string(),
                    false => format!("{line}\n"),
                },
            )
            .collect();
        let one = scene::parse(&text, &path).expect("one-link scene");
        // The chain's linear model at its static equilibrium.
        let mut chain = build(&one.as_chain());
        chain.make_static().expect("static problem");
        let equilibrium = chain.equilibrium().expect("equilibrium");
        let n = equilibrium.q.len();
        let zero = DVector::zeros(n);
        let mut inputs = chain.inputs_at(0.0);
        inputs.torques = equilibrium.holding_torques.clone();
        let linear = chain.linearise(0.0, (&equilibrium.q, &zero, &zero), &inputs);
        let chain_frequencies = frequencies(&Linearised {
            mass: linear.mass.clone(),
            damping_gyroscopic: &linear.damping + &linear.gyroscopic,
            stiffness: linear.stiffness.clone(),
        });
        // `ritz modes`' way: the link's static problem and exact tangent.
        let plain = statics::static_link(&one.link()).expect("static link");
        let (k, c) = kinematics(&one.model).expect("kinematics");
        let mut link = ritz::simulator::dynamics::FlexibleLink::new(&plain, k, &c).expect("link");
        let q = statics::equilibrium(&mut link, &StaticSettings::default())
            .expect("equilibrium")
            .q;
        let link_frequencies = frequencies(&link.linearise(&q));
        assert_eq!(
            chain_frequencies.len(),
            link_frequencies.len(),
            "{name}: {chain_frequencies:?} vs {link_frequencies:?}"
        );
        let worst = chain_frequencies
            .iter()
            .zip(&link_frequencies)
            .map(|(a, b)| (a - b).abs() / b)
            .fold(0.0, f64::max);
        println!(
            "{name}: {} frequencies, lowest {:.9} rad/s (ritz modes {:.9}), largest relative difference {worst:.2e}",
            chain_frequencies.len(),
            chain_frequencies[0],
            link_frequencies[0]
        );
        assert!(
            worst < 5e-12,
            "{name}: {chain_frequencies:?} vs {link_frequencies:?}"
        );
    }
}

/// A second-order system `M q̈ + C q̇ + K q = f` (a chain's linear model under a constant
/// input), for the same integrator as the nonlinear run.
struct LinearSystem {
    mass: ritz::nalgebra::DMatrix<f64>,
    rate: ritz::nalgebra::DMatrix<f64>,
    stiffness: ritz::nalgebra::DMatrix<f64>,
    force: DVector<f64>,
}

impl ritz::simulator::integrator::SecondOrderSystem for LinearSystem {
    fn dimension(&self) -> usize {
        self.force.len()
    }
    fn residual(
        &mut self,
        _: f64,
        q: &DVector<f64>,
        v: &DVector<f64>,
        a: &DVector<f64>,
        out: &mut DVector<f64>,
    ) {
        *out = &self.mass * a + &self.rate * v + &self.stiffness * q - &self.force;
    }
}

/// For a small input step from the equilibrium, the linear model's response agrees with
/// the nonlinear run to second order in the step's amplitude: halving it quarters the
/// difference (the two-link arm spinning at 4 rad/s, a tip force across the forearm).
#[test]
fn a_linear_model_agrees_with_the_run_to_second_order_in_the_input() {
    let (_, mut chain) = shipped_chain("two_link_arm.toml");
    chain.make_static().expect("static problem");
    let equilibrium = chain.equilibrium().expect("equilibrium");
    let n = equilibrium.q.len();
    let zero = DVector::zeros(n);
    let inputs = chain.inputs_at(0.0);
    let linear = chain.linearise(0.0, (&equilibrium.q, &zero, &zero), &inputs);
    let method = GeneralizedAlpha::new(0.9).expect("rho_inf");
    let newton = Newton {
        tolerance: 1e-12,
        max_iterations: 30,
    };
    let (h, steps) = (0.005, 200);
    let mut differences = Vec::new();
    for amplitude in [4.0, 2.0, 1.0] {
        // The nonlinear run: the step's input from the equilibrium.
        let mut stepped = inputs.clone();
        stepped.force.y += amplitude;
        chain.set_inputs(&stepped);
        let mut state =
            State::new(0.0, equilibrium.q.clone(), zero.clone(), &mut chain).expect("start");
        // The linear model under the same step.
        let du = stepped.to_vector() - inputs.to_vector();
        let mut system = LinearSystem {
            mass: linear.mass.clone(),
            rate: &linear.damping + &linear.gyroscopic,
            stiffness: linear.stiffness.clone(),
            force: &linear.input * du,
        };
        let mut small = State::new(0.0, zero.clone(), zero.clone(), &mut system).expect("start");
        let (mut worst, mut size): (f64, f64) = (0.0, 0.0);
        for _ in 0..steps {
            method
                .step(&mut chain, &mut state, h, &newton)
                .expect("nonlinear step");
            method
                .step(&mut system, &mut small, h, &newton)
                .expect("linear step");
            let response = &state.q - &equilibrium.q;
            worst = worst.max((&response - &small.q).amax());
            size = size.max(response.amax());
        }
        println!(
            "tip force step {amplitude} N: response {size:.4e}, linear model off by {worst:.4e}"
        );
        differences.push(worst);
    }
    for pair in differences.windows(2) {
        let ratio = pair[0] / pair[1];
        println!("halving the amplitude divides the difference by {ratio:.3}");
        assert!((3.6..4.4).contains(&ratio), "{differences:?}");
    }
}

/// Each torque-driven joint of a free chain (no gravity, no stiffness at its joint) adds
/// a double zero to the first-order matrix's eigenvalues; the others are the locked
/// chain's frequencies.
#[test]
fn each_free_torque_joint_adds_a_double_zero() {
    use ritz::simulator::vibration::Linearised;
    let scene = chain_scene(FREE_CHAIN);
    let mut chain = build(&scene);
    chain.make_static().expect("static problem");
    let equilibrium = chain.equilibrium().expect("equilibrium");
    let n = equilibrium.q.len();
    let zero = DVector::zeros(n);
    let mut inputs = chain.inputs_at(0.0);
    inputs.torques = equilibrium.holding_torques.clone();
    let linear = chain.linearise(0.0, (&equilibrium.q, &zero, &zero), &inputs);
    let values: Vec<_> = Linearised {
        mass: linear.mass.clone(),
        damping_gyroscopic: &linear.damping + &linear.gyroscopic,
        stiffness: linear.stiffness.clone(),
    }
    .eigenpairs()
    .expect("eigenpairs")
    .iter()
    .map(|p| p.value)
    .collect();
    let largest = values.iter().map(|s| s.norm()).fold(0.0, f64::max);
    let zeros = values.iter().filter(|s| s.norm() < 1e-6 * largest).count();
    let smallest_nonzero = values
        .iter()
        .map(|s| s.norm())
        .filter(|&s| s >= 1e-6 * largest)
        .fold(f64::INFINITY, f64::min);
    println!(
        "{zeros} zero eigenvalues of {}; smallest other |s| = {smallest_nonzero:.4}",
        values.len()
    );
    assert_eq!(equilibrium.holding_torques, vec![0.0, 0.0]);
    assert_eq!(zeros, 4);
    assert!(smallest_nonzero > 1.0);
}

// ----- frequencies of a locked two-link arm against a frame finite-element model ------

/// The lowest frequencies of a chain's linear model at rest (every joint locked).
fn locked_frequencies(text: &str) -> Vec<f64> {
    use ritz::simulator::vibration::Linearised;
    let scene = chain_scene(text);
    let mut chain = build(&scene);
    chain.make_static().expect("static problem");
    let equilibrium = chain.equilibrium().expect("equilibrium");
    let n = equilibrium.q.len();
    let zero = DVector::zeros(n);
    let inputs = chain.inputs_at(0.0);
    let linear = chain.linearise(0.0, (&equilibrium.q, &zero, &zero), &inputs);
    let mut f: Vec<f64> = Linearised {
        mass: linear.mass,
        damping_gyroscopic: linear.damping + linear.gyroscopic,
        stiffness: linear.stiffness,
    }
    .eigenpairs()
    .expect("eigenpairs")
    .iter()
    .filter(|p| p.value.im > 0.0)
    .map(|p| p.value.im)
    .collect();
    f.sort_by(f64::total_cmp);
    f
}

/// A planar frame of Euler–Bernoulli elements (cubic Hermite bending, linear axial,
/// consistent mass), written without ritz: members from the origin along the directions
/// `angles` (rad, absolute), each of length `l` cut into `elements`, rigidly joined,
/// clamped at the origin; `EA` large (the links are inextensible). Its lowest
/// frequencies, rad/s, from `K φ = ω² M φ` (Cholesky of `M`, symmetric eigenvalues).
fn frame_frequencies(
    angles: &[f64],
    (l, rho_a, ei, ea): (f64, f64, f64, f64),
    elements: usize,
) -> Vec<f64> {
    use ritz::nalgebra::SMatrix;
    let h = l / elements as f64;
    // Local element matrices, dofs (u1, v1, θ1, u2, v2, θ2).
    let mut kl = SMatrix::<f64, 6, 6>::zeros();
    let mut ml = SMatrix::<f64, 6, 6>::zeros();
    let (a, b) = (ea / h, ei / h.powi(3));
    for (i, j, v) in [(0, 0, a), (0, 3, -a), (3, 3, a)] {
        kl[(i, j)] = v;
    }
    let bend = [
        (1, 1, 12.0),
        (1, 2, 6.0 * h),
        (1, 4, -12.0),
        (1, 5, 6.0 * h),
        (2, 2, 4.0 * h * h),
        (2, 4, -6.0 * h),
        (2, 5, 2.0 * h * h),
        (4, 4, 12.0),
        (4, 5, -6.0 * h),
        (5, 5, 4.0 * h * h),
    ];
    for (i, j, v) in bend {
        kl[(i, j)] = b * v;
    }
    let (c, d) = (rho_a * h / 6.0, rho_a * h / 420.0);
    for (i, j, v) in [(0, 0, 2.0 * c), (0, 3, c), (3, 3, 2.0 * c)] {
        ml[(i, j)] = v;
    }
    let consistent = [
        (1, 1, 156.0),
        (1, 2, 22.0 * h),
        (1, 4, 54.0),
        (1, 5, -13.0 * h),
        (2, 2, 4.0 * h * h),
        (2, 4, 13.0 * h),
        (2, 5, -3.0 * h * h),
        (4, 4, 156.0),
        (4, 5, -22.0 * h),
        (5, 5, 4.0 * h * h),
    ];
    for (i, j, v) in consistent {
        ml[(i, j)] = d * v;
    }
    for i in 0..6 {
        for j in 0..i {
            kl[(i, j)] = kl[(j, i)];
            ml[(i, j)] = ml[(j, i)];
        }
    }
    assembled_frequencies(angles, elements, &kl, &ml)
}

/// The frequencies of a frame of `angles.len()` members (absolute directions, rad), each
/// of `elements` equal elements with the local matrices `kl`, `ml` (dofs `u, v, θ` at
/// each end), turned into place and assembled, clamped at the origin
/// ([`generalized_frequencies`]).
fn assembled_frequencies(
    angles: &[f64],
    elements: usize,
    kl: &ritz::nalgebra::SMatrix<f64, 6, 6>,
    ml: &ritz::nalgebra::SMatrix<f64, 6, 6>,
) -> Vec<f64> {
    use ritz::nalgebra::{DMatrix, SMatrix};
    let nodes = angles.len() * elements + 1;
    let dofs = 3 * nodes;
    let (mut k, mut m) = (
        DMatrix::<f64>::zeros(dofs, dofs),
        DMatrix::<f64>::zeros(dofs, dofs),
    );
    for (member, &angle) in angles.iter().enumerate() {
        let (s, co) = angle.sin_cos();
        let mut t = SMatrix::<f64, 6, 6>::zeros();
        for o in [0, 3] {
            t[(o, o)] = co;
            t[(o, o + 1)] = s;
            t[(o + 1, o)] = -s;
            t[(o + 1, o + 1)] = co;
            t[(o + 2, o + 2)] = 1.0;
        }
        let (kg, mg) = (t.transpose() * kl * t, t.transpose() * ml * t);
        for e in 0..elements {
            let first = member * elements + e;
            let index = |i: usize| 3 * (first + i / 3) + i % 3;
            for i in 0..6 {
                for j in 0..6 {
                    k[(index(i), index(j))] += kg[(i, j)];
                    m[(index(i), index(j))] += mg[(i, j)];
                }
            }
        }
    }
    generalized_frequencies(k, m)
}

/// The frequencies, rad/s, of a frame's `K φ = ω² M φ` with its first node (3 dofs)
/// clamped, ascending: the eigenvalues `μ = 1/ω²` of `L⁻¹ M L⁻ᵀ` (`K = L Lᵀ`, Cholesky),
/// so that the lowest frequencies are the largest `μ` and keep their relative accuracy
/// however stiff the axial elements make `K` (reducing by `M` instead loses them to the
/// round-off of the largest `ω²`).
fn generalized_frequencies(
    k: ritz::nalgebra::DMatrix<f64>,
    m: ritz::nalgebra::DMatrix<f64>,
) -> Vec<f64> {
    use ritz::nalgebra::DMatrix;
    let dofs = k.nrows();
    // Clamp the first node.
    let k = k.view((3, 3), (dofs - 3, dofs - 3)).into_owned();
    let m = m.view((3, 3), (dofs - 3, dofs - 3)).into_owned();
    let cholesky = k.cholesky().expect("positive stiffness");
    let l_inverse = cholesky.l().try_inverse().expect("regular");
    let reduced: DMatrix<f64> = &l_inverse * m * l_inverse.transpose();
    let reduced = (&reduced + reduced.transpose()) * 0.5;
    let mut values: Vec<f64> = reduced
        .symmetric_eigenvalues()
        .iter()
        .map(|mu| 1.0 / mu.max(0.0).sqrt())
        .collect();
    values.sort_by(f64::total_cmp);
    values
}

/// A planar frame of Timoshenko elements with rotary inertia, written without ritz: the
/// interdependent interpolation (the element's exact static shapes, Friedman and
/// Kosmatka 1993: shear strain constant along the element, `φ = 12 EI/(κGA h²)`), its
/// stiffness `∫ EI ψ'² + κGA (w' − ψ)²` and consistent mass `∫ ρA w² + ρI ψ²` by
/// 5-point Gauss quadrature (exact for these degrees), linear axial; members and clamping
/// as [`frame_frequencies`]. At `κGA → ∞`, `ρI = 0` it is the Euler–Bernoulli frame.
fn timoshenko_frame_frequencies(
    angles: &[f64],
    (l, rho_a, ei, ea): (f64, f64, f64, f64),
    (kga, rho_i): (f64, f64),
    elements: usize,
) -> Vec<f64> {
    use ritz::nalgebra::{SMatrix, SVector};
    let h = l / elements as f64;
    let phi = 12.0 * ei / (kga * h * h);
    let c = 1.0 / (1.0 + phi);
    // Shapes of (w1, ψ1, w2, ψ2) at ξ = x/h: w, w' (per x), ψ, ψ' (per x).
    let shapes = |x: f64| {
        let w = SVector::<f64, 4>::new(
            c * (2.0 * x.powi(3) - 3.0 * x * x - phi * x + 1.0 + phi),
            c * h * (x.powi(3) - (2.0 + phi / 2.0) * x * x + (1.0 + phi / 2.0) * x),
            -c * (2.0 * x.powi(3) - 3.0 * x * x - phi * x),
            c * h * (x.powi(3) - (1.0 - phi / 2.0) * x * x - phi / 2.0 * x),
        );
        let dw = SVector::<f64, 4>::new(
            c * (6.0 * x * x - 6.0 * x - phi) / h,
            c * (3.0 * x * x - (4.0 + phi) * x + 1.0 + phi / 2.0),
            -c * (6.0 * x * x - 6.0 * x - phi) / h,
            c * (3.0 * x * x - (2.0 - phi) * x - phi / 2.0),
        );
        let psi = SVector::<f64, 4>::new(
            c * 6.0 * (x * x - x) / h,
            c * (3.0 * x * x - (4.0 + phi) * x + 1.0 + phi),
            -c * 6.0 * (x * x - x) / h,
            c * (3.0 * x * x - (2.0 - phi) * x),
        );
        let dpsi = SVector::<f64, 4>::new(
            c * 6.0 * (2.0 * x - 1.0) / (h * h),
            c * (6.0 * x - 4.0 - phi) / h,
            -c * 6.0 * (2.0 * x - 1.0) / (h * h),
            c * (6.0 * x - 2.0 + phi) / h,
        );
        (w, dw, psi, dpsi)
    };
    // 5-point Gauss–Legendre on [0, 1].
    let (a, b) = (
        (5.0_f64 - 2.0 * (10.0_f64 / 7.0).sqrt()).sqrt() / 3.0,
        (5.0_f64 + 2.0 * (10.0_f64 / 7.0).sqrt()).sqrt() / 3.0,
    );
    let (wa, wb) = (
        (322.0 + 13.0 * 70.0_f64.sqrt()) / 900.0,
        (322.0 - 13.0 * 70.0_f64.sqrt()) / 900.0,
    );
    let points = [(0.0, 128.0 / 225.0), (-a, wa), (a, wa), (-b, wb), (b, wb)];
    let (mut kb, mut mb) = (SMatrix::<f64, 4, 4>::zeros(), SMatrix::<f64, 4, 4>::zeros());
    for (x, weight) in points {
        let (w, dw, psi, dpsi) = shapes(0.5 * (x + 1.0));
        let dx = 0.5 * weight * h;
        let gamma = dw - psi;
        kb += (ei * dpsi * dpsi.transpose() + kga * gamma * gamma.transpose()) * dx;
        mb += (rho_a * w * w.transpose() + rho_i * psi * psi.transpose()) * dx;
    }
    // Local element matrices, dofs (u1, v1, θ1, u2, v2, θ2).
    let mut kl = SMatrix::<f64, 6, 6>::zeros();
    let mut ml = SMatrix::<f64, 6, 6>::zeros();
    let axial = ea / h;
    let mass = rho_a * h / 6.0;
    for (i, j, k, m) in [
        (0, 0, axial, 2.0 * mass),
        (0, 3, -axial, mass),
        (3, 0, -axial, mass),
        (3, 3, axial, 2.0 * mass),
    ] {
        kl[(i, j)] = k;
        ml[(i, j)] = m;
    }
    let bending = [1, 2, 4, 5];
    for (i, &gi) in bending.iter().enumerate() {
        for (j, &gj) in bending.iter().enumerate() {
            kl[(gi, gj)] = kb[(i, j)];
            ml[(gi, gj)] = mb[(i, j)];
        }
    }
    assembled_frequencies(angles, elements, &kl, &ml)
}

#[test]
fn a_locked_two_link_arm_has_the_frequencies_of_a_frame_model() {
    let (l, rho_a, ei) = (5.0, 1.2, 1.4e4);
    // EA with EI/(EA L²) = 1e-7: the frame is inextensible to that order (a stiffer
    // one loses the low frequencies to round-off in the Cholesky reduction).
    let ea = ei / (1e-7 * l * l);
    let arm = |angle: f64, modes: usize| {
        let link = |joint: &str| {
            format!(
                "[[link]]\n[link.beam]\nlength = {l}\nrho_a = {rho_a}\nei = [{ei}, {ei}]\n\
                 [link.model]\norder = 2\nmodes = {modes}\neffects = [\"bending_z\"]\n\
                 [link.joint]\n{joint}\n"
            )
        };
        format!(
            "{}{}[simulation]\nduration = 1.0\nstep = 0.01\n",
            link("motion = { kind = \"fixed\" }"),
            link(&format!("angle = {angle}\nmotion = {{ kind = \"fixed\" }}"))
        )
    };
    for (name, angle) in [
        ("straight", 0.0),
        ("right angle", std::f64::consts::FRAC_PI_2),
    ] {
        let frame = frame_frequencies(&[0.0, angle], (l, rho_a, ei, ea), 48);
        let frame_coarse = frame_frequencies(&[0.0, angle], (l, rho_a, ei, ea), 24);
        let mut differences = Vec::new();
        for modes in [4, 6] {
            let ritz = locked_frequencies(&arm(angle, modes));
            let worst = (0..3)
                .map(|i| (ritz[i] - frame[i]) / frame[i])
                .fold(0.0_f64, |m, d| m.max(d.abs()));
            println!(
                "{name}, {modes} modes a link: ritz {:.7?}, frame (48 elements a member) {:.7?} \
                 (24: {:.7?}), largest difference {worst:.2e}",
                &ritz[..3],
                &frame[..3],
                &frame_coarse[..3]
            );
            differences.push(worst);
        }
        assert!(differences[1] < differences[0], "{name}: {differences:?}");
        // Measured 1.5e-6 and 2.9e-6 (the third frequency; Ritz from above).
        assert!(differences[1] < 3e-5, "{name}: {differences:?}");
        if angle == 0.0 {
            // The frame model itself: the straight arm is a 10 m cantilever, ω₁ =
            // (1.8751041)² √(EI/ρA)/(2L)².
            let exact = 1.875_104_068_711_961_f64.powi(2) * (ei / rho_a).sqrt() / (2.0 * l).powi(2);
            assert!(
                (frame[0] - exact).abs() / exact < 1e-7,
                "{} vs {exact}",
                frame[0]
            );
        }
    }
}

/// A planar one-link scene taken as a chain of one link (its root sums, joint row and
/// the tip load through the chain) has the static equilibrium and holding torque of
/// `ritz static` on the link itself (its hub row): a torque-driven hub held against a
/// dead tip force and moment, a payload and gravity in the plane.
#[test]
fn a_one_link_chain_holds_the_equilibrium_of_ritz_static() {
    use ritz::simulator::statics::{self, StaticSettings};
    let text = "[beam]\nlength = 2.0\nrho_a = 1.0\nrho_i = [2e-3, 1e-3, 1e-3]\nei = [1.0, 3.0]\n\
         [model]\norder = 4\nmodes = 3\neffects = [\"bending_z\", \"rotary_inertia\", \"payload\", \"gravity\"]\n\
         [hub]\nradius = 0.25\nmotion = { kind = \"torque\", inertia = 2.0, profile = { kind = \"constant\", amplitude = 0.0 } }\n\
         [payload]\nmass = 0.2\ninertia = [1e-3, 1e-3, 2e-3]\n\
         [gravity]\ng = [0.0, -0.5, 0.0]\n\
         [load]\nforce = [0.3, 0.8, 0.0]\nmoment = [0.0, 0.0, 0.2]\n\
         [simulation]\nduration = 0.5\nstep = 0.001\n";
    let one = scene::parse(text, Path::new("held.toml")).expect("parses");
    // The link: `ritz static`'s problem and its exact tangent.
    let (k, c) = kinematics(&one.model).expect("kinematics");
    let problem = statics::static_link(&one.link()).expect("a static problem");
    let mut link = ritz::simulator::dynamics::FlexibleLink::new(&problem, k, &c).expect("builds");
    let settings = StaticSettings {
        tolerance: 1e-14,
        ..StaticSettings::default()
    };
    let q_link = statics::equilibrium(&mut link, &settings)
        .expect("converges")
        .q;
    let zero = DVector::zeros(q_link.len());
    let observed = link.observe(0.0, &q_link, &zero, &zero);
    // The chain.
    let mut chain = build(&one.as_chain());
    chain.make_static().expect("static problem");
    let equilibrium = chain.equilibrium().expect("equilibrium");
    let n = equilibrium.q.len();
    let tip = chain
        .sample(0.0, &equilibrium.q, &DVector::zeros(n), &DVector::zeros(n))
        .links[0]
        .tip_displacement;
    let q_difference = (0..q_link.len())
        .map(|i| (equilibrium.q[i] - q_link[i]).abs())
        .fold(0.0, f64::max)
        / q_link.amax();
    let tip_difference =
        (tip - observed.tip_displacement).amax() / observed.tip_displacement.amax();
    let torque_difference =
        (equilibrium.holding_torques[0] - observed.hub_torque).abs() / observed.hub_torque.abs();
    println!(
        "tip {tip:?} vs {:?}; holding torque {} vs {}; relative differences q {q_difference:.2e}, tip {tip_difference:.2e}, torque {torque_difference:.2e}",
        observed.tip_displacement, equilibrium.holding_torques[0], observed.hub_torque
    );
    assert!(observed.tip_displacement.amax() > 0.1);
    // Measured 1.7e-16, 4.0e-16 and 0: the same equilibrium to round-off.
    assert!(q_difference < 4e-15 && tip_difference < 4e-15 && torque_difference < 4e-15);
}

/// With point masses at the elbow (0.3 kg, a motor) and at the end (0.2 kg, a gripper),
/// the driven forearm still follows the elastica (its tip masses lumped on the joints).
#[test]
fn a_driven_forearm_with_payloads_follows_the_discrete_elastica() {
    let masses = [0.3, 0.2];
    let reference = elastica_reference_with(
        || Root::clamped(Profile::Zero),
        || ElasticaJoint::Welded {
            rest: 0.0,
            motion: Profile::spin_up(3.0, 1.0),
        },
        masses,
    );
    let elbow = ritz::simulator::motion::Prescribed::SpinUp {
        rate: 3.0,
        ramp: 1.0,
    };
    let rigid = |k: usize, p: usize| {
        if p == 0 {
            return [1.0, 0.0];
        }
        let (s, c) = elbow.state(0.1 * k as f64).angle.sin_cos();
        [1.0 + c, s]
    };
    let ritz = ritz_arm_with(
        "motion = { kind = \"fixed\" }",
        "motion = { kind = \"spin_up\", rate = 3.0, ramp = 1.0 }",
        6,
        masses,
    );
    let difference = history_difference(&ritz, &reference, rigid);
    let unloaded = history_difference(
        &ritz,
        &elastica_reference(
            || Root::clamped(Profile::Zero),
            || ElasticaJoint::Welded {
                rest: 0.0,
                motion: Profile::spin_up(3.0, 1.0),
            },
        ),
        rigid,
    );
    println!(
        "driven forearm with payloads, order 6: largest difference {difference:.3e} of the largest deflection (against the unloaded elastica: {unloaded:.3e})"
    );
    // Measured 3.9e-5.
    assert!(difference < 4e-4, "{difference}");
    // The masses matter: without them the reference is far off.
    assert!(unloaded > 30.0 * difference, "{unloaded}");
}

/// Started at its static equilibrium (gravity against the elastic forces, every term
/// large, the residual their round-off), a chain stays there: Newton's scale takes the
/// largest term the residual sums (`largest_residual_term`).
#[test]
fn a_chain_started_at_its_equilibrium_stays_there() {
    let link = |joint: &str, initial: &str| {
        format!(
            "[[link]]\n[link.beam]\nlength = 1.0\nrho_a = 2.0\nei = [5.0, 5.0]\n\
             [link.model]\norder = 3\nmodes = 3\neffects = [\"bending_z\", \"gravity\"]\n\
             [link.joint]\n{joint}\n{initial}"
        )
    };
    let text = |initial: [&str; 2]| {
        format!(
            "{}{}[gravity]\ng = [0.0, -9.81, 0.0]\n[simulation]\nduration = 0.5\nstep = 0.005\n",
            link("motion = { kind = \"fixed\" }", initial[0]),
            link("angle = 0.5\nmotion = { kind = \"fixed\" }", initial[1])
        )
    };
    let mut chain = build(&chain_scene(&text(["", ""])));
    chain.make_static().expect("static problem");
    let q = chain.equilibrium().expect("equilibrium").q;
    let initial = |k: usize| {
        let part: Vec<String> = q.as_slice()[3 * k..3 * k + 3]
            .iter()
            .map(|x| format!("{x:e}"))
            .collect();
        format!("[link.initial]\nq = [{}]\n", part.join(", "))
    };
    let (first, second) = (initial(0), initial(1));
    let scene = chain_scene(&text([&first, &second]));
    let mut chain = build(&scene);
    let run = chain::simulate(&mut chain, &scene.integration(), 0.5, |_| {}).expect("runs");
    let drift = run
        .samples
        .iter()
        .map(|s| {
            s.q.iter()
                .zip(q.iter())
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max)
        })
        .fold(0.0, f64::max)
        / q.amax();
    println!(
        "largest coordinate {:.4e}; drift over 0.5 s {drift:.2e} of it",
        q.amax()
    );
    assert!(q.amax() > 0.1);
    // Measured 0: Newton makes no correction at the equilibrium.
    assert!(drift < 1e-13, "{drift}");
}

/// The kinematics of `model` with its projected equations as the uncompiled path forms
/// them (the builder's cost model, tabulated), for models the scenes do not compile.
fn projected_kinematics(
    model: &ModelSpec,
) -> Result<(Box<dyn Kinematics>, Vec<Coordinate>), String> {
    let (compiled, coordinates) = kinematics(model)?;
    if compiled.projected().is_some() {
        return Ok((compiled, coordinates));
    }
    let kinematics = ritz::reference::generic::GenericKinematics::new(&coordinates, model.order)
        .map_err(|e| e.to_string())?;
    let inertia = ritz_codegen::projection::Inertia {
        rotary: model.has(scene::Effect::RotaryInertia),
        payload: model.has(scene::Effect::Payload),
    };
    let exact = ritz_codegen::series::coordinates(&model.field_specs());
    let (equations, tip) = ritz_codegen::builder::uncompiled_tables(
        &exact,
        model.order,
        model.base,
        inertia,
        ritz_codegen::projection::Uses::ALL,
        false,
    )
    .ok_or("the cost model declines the projected equations")?;
    Ok((
        Box::new(ritz::WithProjection {
            kinematics,
            equations,
            tip: Some(tip),
        }),
        coordinates,
    ))
}

/// A chain on every inertia group a link can have: a Timoshenko upper arm with rotary
/// inertia and a payload, spun up, and a torque-driven forearm at order 3 with a payload
/// and the tip load, both under gravity in the plane.
fn projected_test_chain(load: &str) -> String {
    format!(
        r#"
[[link]]
[link.beam]
length = 1.2
rho_a = 0.9
rho_i = [2.0e-3, 1.0e-3, 1.5e-3]
ei = [30.0, 30.0]
kga = [4.0e3, 4.0e3]
[link.model]
order = 2
modes = 2
effects = ["bending_z", "shear", "rotary_inertia", "payload", "gravity"]
[link.joint]
radius = 0.1
motion = {{ kind = "spin_up", rate = 3.0, ramp = 1.0 }}
[link.payload]
mass = 0.4
inertia = [1.0e-3, 2.0e-3, 3.0e-3]
[[link]]
[link.beam]
length = 0.8
rho_a = 0.6
ei = [12.0, 12.0]
[link.model]
order = 3
modes = 2
effects = ["bending_z", "payload", "gravity"]
[link.joint]
angle = 0.6
motion = {{ kind = "torque", inertia = 0.01, profile = {{ kind = "constant", amplitude = 0.4 }} }}
[link.payload]
mass = 0.25
inertia = [0.0, 0.0, 4.0e-4]
[gravity]
g = [1.5, -9.81, 0.0]
{load}
[simulation]
duration = 1.0
step = 0.001
"#
    )
}

/// The chain's generated projected rows (inertia rows and root sums from the exact
/// polynomials) against the Gauss-point pass (the link's kinematics sampled at the Gauss
/// points): residual, joint torques, energies and angular momentum at random states,
/// with dead and follower tip loads.
#[test]
fn a_chains_projected_rows_equal_its_gauss_point_pass() {
    let mut worst: f64 = 0.0;
    for load in [
        "[load]\nforce = [0.3, -0.8, 0.0]\nmoment = [0.0, 0.0, 0.2]",
        "[load]\nforce = [0.5, 0.4, 0.0]\nmoment = [0.0, 0.0, -0.1]\nfollower = true",
    ] {
        let scene = chain_scene(&projected_test_chain(load));
        let build = || {
            scene
                .chain(|_, model| projected_kinematics(model))
                .expect("the chain builds")
        };
        let mut projected = build();
        for member in projected.members() {
            let Body::Flexible(link) = &member.body else {
                panic!("flexible links");
            };
            assert_eq!(
                link.assembly(),
                ritz::simulator::dynamics::Assembly::Projected
            );
        }
        let mut reference = build();
        reference.use_gauss_points();
        let n = projected.dimension();
        assert_eq!(n, 4 + 2 + 1);
        // A deterministic spread of states: elastic coordinates up to 0.3, rates up to 2,
        // accelerations up to 5, the joint's angle up to 1 rad.
        let mut seed = 0x2545_f491_4f6c_dd1d_u64;
        let mut uniform = |scale: f64| {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            scale * ((seed >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0)
        };
        for t in [0.0, 0.37, 2.5] {
            let q = DVector::from_fn(n, |_, _| uniform(0.3));
            let v = DVector::from_fn(n, |_, _| uniform(2.0));
            let a = DVector::from_fn(n, |_, _| uniform(5.0));
            let (mut r_projected, mut r_reference) = (DVector::zeros(n), DVector::zeros(n));
            projected.residual(t, &q, &v, &a, &mut r_projected);
            reference.residual(t, &q, &v, &a, &mut r_reference);
            let scale = reference.largest_residual_term();
            worst = worst.max((&r_projected - &r_reference).amax() / scale);
            let (states_p, states_r) = (
                projected.link_states(t, &q, &v, &a),
                reference.link_states(t, &q, &v, &a),
            );
            for (p, r) in states_p.iter().zip(&states_r) {
                worst = worst.max((p.joint_torque - r.joint_torque).abs() / scale);
                worst = worst.max((p.sums.force - r.sums.force).amax() / scale);
            }
            let (e_p, e_r) = (projected.energies(t, &q, &v), reference.energies(t, &q, &v));
            let e_scale = e_r.kinetic.abs() + e_r.strain.abs() + e_r.potential.abs();
            for (x, y) in [
                (e_p.kinetic, e_r.kinetic),
                (e_p.strain, e_r.strain),
                (e_p.potential, e_r.potential),
            ] {
                worst = worst.max((x - y).abs() / e_scale);
            }
            let (h_p, h_r) = (
                projected.angular_momentum(t, &q, &v),
                reference.angular_momentum(t, &q, &v),
            );
            worst = worst.max((h_p - h_r).abs() / h_r.abs());
        }
    }
    println!("largest difference, relative: {worst:.2e}");
    assert!(worst < 2e-15, "{worst}");
}

/// Links with shear and rotary inertia (`κGA`, `ρI₃`): a locked two-link arm, straight
/// and at a right angle, against the Timoshenko frame, which is itself checked against
/// the Timoshenko cantilever's frequency equation (the straight arm).
#[test]
fn a_locked_timoshenko_arm_has_the_frequencies_of_a_timoshenko_frame() {
    // Per link EI/(κGA L²) = 0.01 and ρI/(ρA L²) = 1e-3: shear and rotary inertia lower
    // the frame's third frequency by about 10 %.
    let (l, rho_a, ei, kga, rho_i) = (1.0, 1.0, 1.0, 100.0, 1e-3);
    let ea = ei / (1e-7 * l * l);
    let arm = |angle: f64, modes: usize| {
        let link = |joint: &str| {
            format!(
                "[[link]]\n[link.beam]\nlength = {l}\nrho_a = {rho_a}\n\
                 rho_i = [{}, {rho_i}, {rho_i}]\nei = [{ei}, {ei}]\nkga = [{kga}, {kga}]\n\
                 [link.model]\norder = 2\nmodes = {modes}\n\
                 effects = [\"bending_z\", \"shear\", \"rotary_inertia\"]\n\
                 [link.joint]\n{joint}\n",
                2.0 * rho_i
            )
        };
        format!(
            "{}{}[simulation]\nduration = 1.0\nstep = 0.01\n",
            link("motion = { kind = \"fixed\" }"),
            link(&format!("angle = {angle}\nmotion = {{ kind = \"fixed\" }}"))
        )
    };
    for (name, angle) in [
        ("straight", 0.0),
        ("right angle", std::f64::consts::FRAC_PI_2),
    ] {
        // The elements converge as h² (φ = 12 EI/(κGA h²) grows as they shrink, and
        // their shapes tend to linear ones): Richardson's extrapolation from 32 and 64
        // elements a member.
        let frame = |elements: usize| {
            timoshenko_frame_frequencies(&[0.0, angle], (l, rho_a, ei, ea), (kga, rho_i), elements)
        };
        let (coarse, fine) = (frame(32), frame(64));
        let frame: Vec<f64> = coarse
            .iter()
            .zip(&fine)
            .map(|(c, f)| (4.0 * f - c) / 3.0)
            .collect();
        let euler = frame_frequencies(&[0.0, angle], (l, rho_a, ei, ea), 48);
        if angle == 0.0 {
            // The straight arm is a Timoshenko cantilever of length 2L.
            let length = 2.0 * l;
            let exact = ritz_tests::timoshenko::timoshenko_frequencies(
                rho_i / (rho_a * length * length),
                ei / (kga * length * length),
                3,
            );
            let scale = (ei / (rho_a * length.powi(4))).sqrt();
            let worst = (0..3)
                .map(|i| ((frame[i] - exact[i] * scale) / (exact[i] * scale)).abs())
                .fold(0.0_f64, f64::max);
            println!("Timoshenko frame against the frequency equation: {worst:.2e}");
            // Measured 2.4e-8 (64 elements alone: 2.2e-6).
            assert!(worst < 2e-7, "{worst}");
        }
        let mut differences = Vec::new();
        for modes in [4, 6] {
            let ritz = locked_frequencies(&arm(angle, modes));
            let worst = (0..3)
                .map(|i| (ritz[i] - frame[i]) / frame[i])
                .fold(0.0_f64, |m, d| m.max(d.abs()));
            println!(
                "{name}, {modes} modes a field: ritz {:.7?}, Timoshenko frame {:.7?} \
                 (Euler–Bernoulli {:.7?}), largest difference {worst:.2e}",
                &ritz[..3],
                &frame[..3],
                &euler[..3]
            );
            differences.push(worst);
        }
        assert!(differences[1] < differences[0], "{name}: {differences:?}");
        // Measured 1.3e-6 (straight) and 2.4e-6 (right angle), the third frequency, Ritz
        // from above; the frame's own uncertainty at the right angle is about 2e-6.
        assert!(differences[1] < 3e-5, "{name}: {differences:?}");
    }
}

// ----- chains out of plane -----------------------------------------------------------

/// A link's tables for a spatial chain: both bendings, torsion and rotary inertia (the
/// twist's inertia) at order 3, `modes` a field, then the joint's.
/// A torque joint's motion: a rotor of 0.03 kg m² and a constant torque `amplitude`.
fn torque(amplitude: f64) -> String {
    format!(
        "motion = {{ kind = \"torque\", inertia = 0.03, profile = {{ kind = \"constant\", \
         amplitude = {amplitude} }} }}"
    )
}

/// Two links that bend in two planes and twist, on torque joints (3 and 0.5 N m), the
/// second at 0.7 rad.
fn spatial_pair() -> String {
    spatial_link(2.0, [40.0, 60.0], 30.0, 2, &torque(3.0))
        + &spatial_link(
            1.5,
            [30.0, 45.0],
            20.0,
            2,
            &format!("angle = 0.7\n{}", torque(0.5)),
        )
}

/// A rigid hand with a payload (its inertia tensor about the wrist) on a free torque
/// joint at 0.4 rad.
fn rigid_hand() -> String {
    format!(
        "[[link]]\n[link.beam]\nlength = 0.4\nrho_a = 2.0\nrho_i = [3e-3, 2e-3, 1e-3]\n\
         [link.joint]\nangle = 0.4\n{}\n[link.payload]\nmass = 0.3\n\
         inertia = [1e-3, 2e-3, 3e-3]\n",
        torque(0.0)
    )
}

fn spatial_link(length: f64, ei: [f64; 2], gj: f64, modes: usize, joint: &str) -> String {
    format!(
        "[[link]]\n[link.beam]\nlength = {length}\nrho_a = 1.0\nrho_i = [2e-3, 1e-3, 1e-3]\n\
         ei = [{}, {}]\ngj = {gj}\n[link.model]\norder = 3\nmodes = {modes}\n\
         effects = [\"bending_y\", \"bending_z\", \"torsion\", \"rotary_inertia\"]\n\
         [link.joint]\n{joint}\n",
        ei[0], ei[1]
    )
}

/// Three links that bend in two planes and twist and a rigid hand, on torque joints: the
/// bases of all but the first turn about all three axes. As for the planar chain, `dH/dt` about `Z` is
/// the first joint's torque and `dE/dt` the joints' power at any state — which holds only
/// if the inertia forces are the Lagrange equations of the kinetic energy the chain sums
/// (the energy takes the velocities alone, the residual the accelerations `α`, `ö` of the
/// forward pass).
#[test]
fn a_spatial_chain_conserves_angular_momentum_and_energy() {
    let text = spatial_pair()
        + &spatial_link(
            1.0,
            [20.0, 25.0],
            15.0,
            2,
            &format!("angle = -1.1\n{}", torque(0.0)),
        )
        // A rigid hand with a payload, its inertia tensor about the wrist.
        + &rigid_hand()
        + "[simulation]\nduration = 1.0\nstep = 0.001\n";
    let scene = chain_scene(&text);
    let mut chain = build(&scene);
    let n = chain.initial_state().0.len();
    let joints: Vec<usize> = (0..4).map(|k| chain.joint_coordinate(k).unwrap()).collect();
    let t = 0.1;
    let mut worst: (f64, f64) = (0.0, 0.0);
    for trial in 0..6 {
        let value =
            |i: usize, scale: f64| scale * ((1.3 * (i + 1) as f64 + 0.7 * trial as f64).sin());
        let elastic = |i: usize| !joints.contains(&i);
        let q = DVector::from_fn(n, |i, _| value(i, if elastic(i) { 0.1 } else { 1.0 }));
        let v = DVector::from_fn(n, |i, _| value(i + 5, if elastic(i) { 0.5 } else { 2.0 }));
        // The central differences' truncation error is `O(ε²)`: 1e-7 at ε = 1e-5 here.
        let (h_rate, e_rate, kinetic) = conservation_rates(&mut chain, t, (&q, &v), 5e-7);
        let power = 3.0 * v[joints[0]] + 0.5 * v[joints[1]];
        let (dh, de) = ((h_rate - 3.0).abs() / 3.0, (e_rate - power).abs() / kinetic);
        println!(
            "trial {trial}: dH/dt = {h_rate:.12} (τ₁ = 3), dE/dt = {e_rate:.9} (power {power:.9}), relative {dh:.2e}, {de:.2e}"
        );
        worst = (worst.0.max(dh), worst.1.max(de));
    }
    // Measured 7.0e-9 and 1.7e-9.
    assert!(worst.0 < 3e-8 && worst.1 < 1e-8, "{worst:?}");
}

/// An L-shaped arm — an upper arm of length `a` along `X`, a forearm of length `b` welded
/// at a right angle — under a small tip force `P` along `Z` deflects as a linear frame:
/// the upper arm bends (`P a³/3EI₂`) and twists under the forearm's lever (`P b a/GJ`,
/// which swings the forearm's tip by `b` times that), and the forearm bends
/// (`P b³/3EI₂`):
///
/// ```text
/// δ = P a³/(3 EI₂,₁) + P a b²/GJ₁ + P b³/(3 EI₂,₂),
/// ```
///
/// with the upper arm's tip twist `P a b/GJ₁` and slope `P a²/(2 EI₂,₁)`. The Ritz spaces
/// hold these fields exactly (linear curvature, constant twist), so the difference is the
/// geometric nonlinearity, odd in `P`: relative `O(P²)`.
#[test]
fn an_l_shaped_arm_deflects_out_of_plane_as_a_linear_frame() {
    let (a, b) = (2.0, 1.5);
    let (ei1, gj1, ei2) = (50.0, 40.0, 30.0);
    let fixed = "motion = { kind = \"fixed\" }";
    let mut errors = Vec::new();
    // The last, tiny load (twist 7.5e-11 rad) checks the tip rotation's accuracy at small
    // angles: there the difference is round-off.
    for force in [0.02, 0.01, 1e-9] {
        let text = spatial_link(a, [ei1, 80.0], gj1, 3, fixed)
            + &spatial_link(
                b,
                [ei2, 60.0],
                25.0,
                3,
                &format!("angle = {}\n{fixed}", std::f64::consts::FRAC_PI_2),
            )
            + &format!("[load]\nforce = [0.0, 0.0, {force}]\n")
            + "[simulation]\nduration = 1.0\nstep = 0.001\n";
        let mut chain = build(&chain_scene(&text));
        chain.make_static().expect("a static problem");
        let q = chain.equilibrium().expect("converges").q;
        let zero = DVector::zeros(q.len());
        let sample = chain.sample(0.0, &q, &zero, &zero);
        let deflection =
            force * (a.powi(3) / (3.0 * ei1) + a * b * b / gj1 + b.powi(3) / (3.0 * ei2));
        let twist = force * a * b / gj1;
        let slope = force * a * a / (2.0 * ei1);
        let upper = &sample.links[0];
        let error = [
            (sample.end.z - deflection) / deflection,
            (upper.tip_rotation.x - twist) / twist,
            (upper.tip_rotation.y + slope) / slope,
        ]
        .map(f64::abs);
        println!(
            "P = {force}: end z {:.9e} vs {deflection:.9e}, twist {:.9e} vs {twist:.9e}, slope {:.9e} vs {:.9e}; relative {error:?}",
            sample.end.z, upper.tip_rotation.x, upper.tip_rotation.y, -slope
        );
        errors.push(error.into_iter().fold(0.0, f64::max));
    }
    // Measured 5.1e-16 at the tiny load (an `acos` of the trace gives 0 rad there).
    assert!(errors[2] < 5e-15, "{errors:?}");
    // Halving the load quarters the difference.
    let ratio = errors[0] / errors[1];
    println!("ratio {ratio:.3}");
    assert!((3.5..4.5).contains(&ratio), "{errors:?}");
    // Measured 2.3e-7.
    assert!(errors[1] < 1e-6, "{errors:?}");
}

/// A 4 m link spun up under gravity along the hub axis — it sags out of plane, lags in
/// plane, and the two couple — as one link or as two 2 m links welded straight,
/// `modes` a field a link (order 3): the second link's base turns about all three axes
/// with the first link's tip. The end point's path in the hub frame, relative to the
/// largest deflection.
fn welded_spatial_difference(modes: usize) -> f64 {
    let beam = |length: f64| {
        format!(
            "length = {length}\nrho_a = 1.0\nrho_i = [2e-3, 1e-3, 1e-3]\nei = [2000.0, 3000.0]\n\
             gj = 1500.0\n"
        )
    };
    let model = |modes: usize| {
        format!(
            "order = 3\nmodes = {modes}\neffects = [\"bending_y\", \"bending_z\", \"torsion\", \
             \"rotary_inertia\", \"gravity\"]\n"
        )
    };
    let spin_up = "motion = { kind = \"spin_up\", rate = 3.0, ramp = 2.0 }\n";
    let rest = "[gravity]\ng = [0.0, 0.0, -9.81]\n\
                [simulation]\nduration = 2.0\nstep = 0.005\nrho_inf = 0.9\n";
    let single = format!(
        "[beam]\n{}[model]\n{}[hub]\n{spin_up}{rest}",
        beam(4.0),
        model(2 * modes)
    );
    let scene = scene::parse(&single, Path::new("single.toml")).expect("parses");
    let (kinematics, coordinates) = kinematics(&scene.model).expect("kinematics");
    let mut link =
        ritz::simulator::dynamics::FlexibleLink::new(&scene.link(), kinematics, &coordinates)
            .expect("link");
    let single = ritz::simulator::driver::simulate(
        &mut link,
        &scene.integration(),
        scene.simulation.duration,
        |_| {},
    )
    .expect("runs");
    let welded = format!(
        "[[link]]\n[link.beam]\n{beam}[link.model]\n{model}[link.joint]\n{spin_up}\
         [[link]]\n[link.beam]\n{beam}[link.model]\n{model}[link.joint]\n\
         motion = {{ kind = \"fixed\" }}\n{rest}",
        beam = beam(2.0),
        model = model(modes)
    );
    let scene = chain_scene(&welded);
    let mut chain = build(&scene);
    let welded = chain::simulate(
        &mut chain,
        &scene.integration(),
        scene.simulation.duration,
        |_| {},
    )
    .expect("runs");
    assert!(matches!(
        welded.status,
        ritz::simulator::driver::Status::Completed
    ));
    assert_eq!(single.samples.len(), welded.samples.len());
    let (mut difference, mut scale) = (0.0_f64, 0.0_f64);
    for (one, two) in single.samples.iter().zip(&welded.samples) {
        assert_eq!(one.t, two.t);
        let (s, c) = one.observables.hub_angle.sin_cos();
        let end = &two.end;
        let in_hub =
            ritz::nalgebra::Vector3::new(c * end.x + s * end.y, -s * end.x + c * end.y, end.z);
        let u = one.observables.tip_displacement;
        let tip = ritz::nalgebra::Vector3::new(4.0, 0.0, 0.0) + u;
        difference = difference.max((in_hub - tip).norm());
        scale = scale.max(u.norm());
    }
    println!(
        "{modes} modes a field a link: largest deflection {scale:.6} m, end points differ by {:.3e} of it",
        difference / scale
    );
    difference / scale
}

#[test]
fn two_links_welded_straight_bend_out_of_plane_as_one_link() {
    // As in plane, the Ritz spaces differ: agreement to their discretisation error, which
    // falls by about 4 a mode (gravity comes on at once and excites the high modes):
    // 6.6e-3, 1.8e-3, 4.5e-4 measured.
    let differences: Vec<f64> = [2, 3, 4].map(welded_spatial_difference).to_vec();
    assert!(
        differences.windows(2).all(|w| w[1] < w[0] / 3.0),
        "{differences:?}"
    );
    assert!(differences[2] < 1e-3, "{differences:?}");
}

/// Turned by 90° about the links' axis, a chain that bends out of plane (bending_y,
/// gravity along `Z`) is the chain that bends in plane (bending_z, gravity along `−Y`)
/// with its coordinates negated (`K₂ = −K₃`; `EI₂ = EI₃` and `ρI₂ = ρI₃`): the
/// residuals agree at any state. One side goes through the polar factor's derivatives
/// and the Gauss-point pass under a general base motion, the other through the planar
/// angle and the projected rows. (This caught the planar formulas applied at rest to a
/// link whose fields bend out of plane.)
#[test]
fn a_chain_turned_about_its_axis_has_the_same_equations() {
    let text = |effect: &str, g: &str| {
        let beam = "length = 2.0\nrho_a = 1.0\nrho_i = [2e-3, 1e-3, 1e-3]\nei = [3000.0, 3000.0]\n\
                    gj = 1500.0\n";
        let model = format!(
            "order = 3\nmodes = 2\neffects = [\"{effect}\", \"gravity\", \"rotary_inertia\", \"payload\"]\n"
        );
        let link = format!(
            "[[link]]\n[link.beam]\n{beam}[link.model]\n{model}[link.joint]\n\
             motion = {{ kind = \"fixed\" }}\n[link.payload]\nmass = 0.3\ninertia = [1e-3, 2e-3, 2e-3]\n"
        );
        format!(
            "{link}{link}{link}[gravity]\ng = {g}\n[simulation]\nduration = 1.0\nstep = 0.005\n"
        )
    };
    let mut in_plane = build(&chain_scene(&text("bending_z", "[0.0, -9.81, 0.0]")));
    let mut out_of_plane = build(&chain_scene(&text("bending_y", "[0.0, 0.0, -9.81]")));
    let n = in_plane.initial_state().0.len();
    let mut worst: f64 = 0.0;
    for (trial, scales) in [
        [0.0, 0.0, 0.0],
        [0.0, 0.0, 1.0],
        [0.0, 0.5, 0.0],
        [0.1, 0.0, 0.0],
        [0.1, 0.5, 1.0],
    ]
    .into_iter()
    .enumerate()
    {
        let f = |i: usize, s: f64| s * ((1.3 * (i + 1) as f64 + 0.4 * trial as f64).sin());
        let q = DVector::from_fn(n, |i, _| f(i, scales[0]));
        let v = DVector::from_fn(n, |i, _| f(i + 3, scales[1]));
        let a = DVector::from_fn(n, |i, _| f(i + 7, scales[2]));
        let (mut r_in, mut r_out) = (DVector::zeros(n), DVector::zeros(n));
        in_plane.residual(0.0, &q, &v, &a, &mut r_in);
        out_of_plane.residual(0.0, &(-&q), &(-&v), &(-&a), &mut r_out);
        let difference = (&r_in + &r_out).amax() / r_in.amax();
        println!(
            "state {trial}: residual {:.6e}, relative difference {difference:.2e}",
            r_in.amax()
        );
        worst = worst.max(difference);
    }
    // Measured 0 to 3.3e-16.
    assert!(worst < 3e-15, "{worst:.2e}");
}

/// The largest difference, relative to each matrix's largest entry, between the chain's
/// exact tangent and central differences of its residual, for `∂r/∂q`, `∂r/∂q̇`, `∂r/∂q̈`
/// at `(t, q, q̇, q̈)`: Richardson-extrapolated along `q` (truncation `O(h⁴)`, about
/// 1e-12 at `h = 1e-3` of the coordinate's scale), with a unit step along `q̇` and `q̈`
/// (the residual is quadratic in the one and affine in the other, so these are exact).
fn tangent_errors(
    chain: &mut Chain,
    t: f64,
    (q, v, a): (&DVector<f64>, &DVector<f64>, &DVector<f64>),
) -> [f64; 3] {
    let n = q.len();
    let mut errors = [0.0; 3];
    let mut residual = DVector::zeros(n);
    for (which, error) in errors.iter_mut().enumerate() {
        let mut coefficients = [0.0; 3];
        coefficients[2 - which] = 1.0;
        let mut exact = ritz::nalgebra::DMatrix::zeros(n, n);
        chain.exact_tangent(
            t,
            (q, v, a),
            (coefficients[0], coefficients[1], coefficients[2]),
            &mut residual,
            &mut exact,
        );
        let mut x = [q.clone(), v.clone(), a.clone()];
        let (mut plus, mut minus) = (DVector::zeros(n), DVector::zeros(n));
        let mut central = |x: &mut [DVector<f64>; 3], j: usize, h: f64| {
            let base = x[which][j];
            x[which][j] = base + h;
            chain.residual(t, &x[0], &x[1], &x[2], &mut plus);
            x[which][j] = base - h;
            chain.residual(t, &x[0], &x[1], &x[2], &mut minus);
            x[which][j] = base;
            (&plus - &minus) / (2.0 * h)
        };
        let mut differences = ritz::nalgebra::DMatrix::zeros(n, n);
        for j in 0..n {
            let scale = x[which][j].abs().max(1.0);
            let column = if which == 0 {
                let coarse = central(&mut x, j, 1e-3 * scale);
                let fine = central(&mut x, j, 0.5e-3 * scale);
                (4.0 * fine - coarse) / 3.0
            } else {
                // The residual is quadratic in q̇ and affine in q̈: exact at any step.
                central(&mut x, j, scale)
            };
            differences.set_column(j, &column);
        }
        *error = (&exact - &differences).amax() / differences.amax().max(f64::MIN_POSITIVE);
    }
    errors
}

/// The largest difference, relative to the largest entry, between the exact tangent
/// for Newton's coefficients together, `S(1, c_v, c_q)` and `S(0, c_v, c_q)`, and the
/// same sums of its one-coefficient matrices `∂r/∂q̈ + c_v ∂r/∂q̇ + c_q ∂r/∂q` (the
/// coefficients of `h = 5 ms`).
fn combination_error(
    chain: &mut Chain,
    t: f64,
    state: (&DVector<f64>, &DVector<f64>, &DVector<f64>),
) -> f64 {
    let n = state.0.len();
    let mut residual = DVector::zeros(n);
    let mut tangent = |coefficients: (f64, f64, f64)| {
        let mut s = ritz::nalgebra::DMatrix::zeros(n, n);
        chain.exact_tangent(t, state, coefficients, &mut residual, &mut s);
        s
    };
    let (cv, cq) = (2.5e-3, 6.25e-6);
    let [mass, rate, stiffness] = [
        tangent((1.0, 0.0, 0.0)),
        tangent((0.0, 1.0, 0.0)),
        tangent((0.0, 0.0, 1.0)),
    ];
    let mut worst: f64 = 0.0;
    for ca in [1.0, 0.0] {
        let sum = ca * &mass + cv * &rate + cq * &stiffness;
        let together = tangent((ca, cv, cq));
        worst = worst.max((&together - &sum).amax() / sum.amax());
    }
    worst
}

/// A state of `chain` for trial `trial`: strain coordinates up to `0.1`, joint angles up
/// to 1 rad, rates and accelerations of a few units.
fn trial_state(chain: &Chain, links: usize, trial: usize) -> [DVector<f64>; 3] {
    let n = chain.initial_state().0.len();
    let joints: Vec<usize> = (0..links)
        .filter_map(|k| chain.joint_coordinate(k))
        .collect();
    let value = |i: usize, scale: f64| scale * ((1.3 * (i + 1) as f64 + 0.7 * trial as f64).sin());
    let scale =
        |i: usize, elastic: f64, joint: f64| if joints.contains(&i) { joint } else { elastic };
    [
        DVector::from_fn(n, |i, _| value(i, scale(i, 0.1, 1.0))),
        DVector::from_fn(n, |i, _| value(i + 5, scale(i, 0.5, 2.0))),
        DVector::from_fn(n, |i, _| value(i + 11, scale(i, 3.0, 5.0))),
    ]
}

/// The chain's exact tangent (chain/tangent.rs) against central differences of its
/// residual, on chains that take every path: a spatial chain of three flexible links
/// (order 3, generic evaluator) and a rigid hand on torque joints; the shipped planar
/// arm (projected rows, prescribed joints); the shipped spatial arm (gravity, a rigid
/// forearm with a gripper); a planar arm on torque joints under gravity with a follower
/// tip load on a flexible forearm (fused); a rigid upper arm, a flexible forearm and a
/// rigid hand with a dead tip load; the projected rows' test chain (shear, rotary
/// inertia, payloads, a torque joint) with a follower and with a dead tip load. The
/// second trial of each runs under half the load (`Chain::set_load_factor`, as the
/// statics' continuation does), and Newton's coefficients together equal the sums of the
/// one-coefficient matrices.
#[test]
fn the_chain_tangent_is_its_residual_s_derivative() {
    let spatial = spatial_pair() + &rigid_hand() + "[simulation]\nduration = 1.0\nstep = 0.001\n";
    let planar_link = |joint: &str| {
        format!(
            "[[link]]\n[link.beam]\nlength = 1.5\nrho_a = 1.0\nei = [30.0, 30.0]\n\
             [link.model]\norder = 2\nmodes = 3\neffects = [\"bending_z\", \"gravity\"]\n\
             [link.joint]\n{joint}\n"
        )
    };
    let follower = planar_link(&torque(1.0))
        + &planar_link(&format!("angle = 0.9\n{}", torque(-0.5)))
        + "[gravity]\ng = [0.0, -9.81, 0.0]\n\
           [load]\nforce = [0.5, -2.0, 0.0]\nmoment = [0.0, 0.0, 0.3]\nfollower = true\n\
           [simulation]\nduration = 1.0\nstep = 0.001\n";
    let mut chains = vec![
        ("spatial", build(&chain_scene(&spatial)), 3),
        ("two_link_arm", shipped_chain("two_link_arm.toml").1, 2),
        ("spatial_arm", shipped_chain("spatial_arm.toml").1, 2),
        ("follower", build(&chain_scene(&follower)), 2),
        (
            "projected_follower",
            chain_scene(&projected_test_chain(
                "[load]\nforce = [0.5, 0.4, 0.0]\nmoment = [0.0, 0.0, -0.1]\nfollower = true",
            ))
            .chain(|_, model| projected_kinematics(model))
            .expect("the chain builds"),
            2,
        ),
        (
            "rigid_ends",
            build(&chain_scene(
                &(format!(
                    "[[link]]\n[link.beam]\nlength = 0.5\nrho_a = 3.0\nrho_i = [1e-3, 1e-3, 2e-3]\n\
                 [link.joint]\n{}\n",
                    torque(2.0)
                ) + &planar_link(&format!("angle = -0.4\n{}", torque(0.3)))
                    + &rigid_hand()
                    + "[gravity]\ng = [0.0, -9.81, 0.0]\n[load]\nforce = [0.4, -1.0, 0.2]\n\
                   moment = [0.1, 0.0, 0.3]\n[simulation]\nduration = 1.0\nstep = 0.001\n"),
            )),
            3,
        ),
        (
            "projected_dead",
            chain_scene(&projected_test_chain(
                "[load]\nforce = [0.3, -0.8, 0.0]\nmoment = [0.0, 0.0, 0.2]",
            ))
            .chain(|_, model| projected_kinematics(model))
            .expect("the chain builds"),
            2,
        ),
    ];
    // The worst `∂r/∂q` and the worst `∂r/∂q̇`, `∂r/∂q̈`.
    let mut worst: (f64, f64) = (0.0, 0.0);
    let mut worst_combination: f64 = 0.0;
    for (name, chain, links) in &mut chains {
        let paths: Vec<&str> = chain
            .members()
            .iter()
            .map(|member| match &member.body {
                Body::Flexible(link) => link.assembly().name(),
                Body::Rigid(_) => "rigid",
            })
            .collect();
        println!("{name}: {paths:?}");
        for trial in 0..2 {
            let [q, v, a] = trial_state(chain, *links, trial);
            // The second trial under half the load (the statics' continuation).
            chain.set_load_factor(if trial == 0 { 1.0 } else { 0.5 });
            let errors = tangent_errors(chain, 3.0, (&q, &v, &a));
            let combined = combination_error(chain, 3.0, (&q, &v, &a));
            worst_combination = worst_combination.max(combined);
            println!(
                "{name} trial {trial}: ∂q {:.2e}, ∂q̇ {:.2e}, ∂q̈ {:.2e}, combined {combined:.2e}",
                errors[0], errors[1], errors[2]
            );
            worst = (
                worst.0.max(errors[0]),
                worst.1.max(errors[1]).max(errors[2]),
            );
        }
    }
    // Measured 5.0e-12 (the Richardson differences' truncation) and 5.1e-14 (round-off).
    assert!(worst.0 < 5e-11 && worst.1 < 4e-13, "{worst:?}");
    // Measured 3.7e-14.
    println!("combined coefficients: {worst_combination:.2e}");
    assert!(worst_combination < 1e-13, "{worst_combination:e}");
}

/// Newton's residuals `‖r‖∞ / ‖r₀‖∞` from `q = 0` to the static equilibrium of `chain`
/// (at `t`, rest), each step on `tangent(q)` — at most 12 steps, until `1e-14`.
fn newton_residuals(
    chain: &mut Chain,
    t: f64,
    mut tangent: impl FnMut(&mut Chain, &DVector<f64>) -> ritz::nalgebra::DMatrix<f64>,
) -> Vec<f64> {
    let n = chain.initial_state().0.len();
    let zero = DVector::zeros(n);
    let mut q = DVector::zeros(n);
    let mut r = DVector::zeros(n);
    let mut sequence = Vec::new();
    for _ in 0..12 {
        chain.residual(t, &q, &zero, &zero, &mut r);
        let norm = r.amax();
        let first = *sequence.first().unwrap_or(&norm);
        sequence.push(norm / first);
        if norm <= 1e-14 * first {
            break;
        }
        let s = tangent(chain, &q);
        q -= s.lu().solve(&r).expect("a regular tangent");
    }
    sequence.into_iter().skip(1).collect()
}

/// Newton on the chain's exact tangent converges quadratically, to round-off: an L-shaped
/// arm (welded at a right angle; both bendings, torsion, rotary inertia, order 3, 3
/// modes a field) under gravity and a large dead tip force along `Z` (the tip deflects
/// by a quarter of the upper arm), solved from rest. Each relative residual is
/// `C r²` of the one before (`C` measured 0.032–0.036) until it reaches `1e-14`, in five
/// steps. (Newton on forward differences, the old iteration matrix, prints beside it:
/// their relative error of about `1e-8` only shows below `1e-8` of the residual.)
#[test]
fn newton_on_the_exact_tangent_converges_quadratically() {
    let link = |joint: &str| {
        format!(
            "[[link]]\n[link.beam]\nlength = 1.0\nrho_a = 1.0\nrho_i = [2e-3, 1e-3, 1e-3]\n\
             ei = [20.0, 30.0]\ngj = 15.0\n[link.model]\norder = 3\nmodes = 3\n\
             effects = [\"bending_y\", \"bending_z\", \"torsion\", \"rotary_inertia\", \
             \"gravity\"]\n[link.joint]\n{joint}\n"
        )
    };
    let text = link("motion = { kind = \"fixed\" }")
        + &link("angle = 1.5707963267948966\nmotion = { kind = \"fixed\" }")
        + "[gravity]\ng = [0.0, 0.0, -9.81]\n[load]\nforce = [0.0, 0.0, 12.0]\n\
           [simulation]\nduration = 1.0\nstep = 0.001\n";
    let mut chain = build(&chain_scene(&text));
    let t = 1.0;
    let exact = newton_residuals(&mut chain, t, |chain, q| {
        let n = q.len();
        let zero = DVector::zeros(n);
        let (mut r, mut s) = (DVector::zeros(n), ritz::nalgebra::DMatrix::zeros(n, n));
        chain.exact_tangent(t, (q, &zero, &zero), (0.0, 0.0, 1.0), &mut r, &mut s);
        s
    });
    let differences = newton_residuals(&mut chain, t, |chain, q| {
        let n = q.len();
        let zero = DVector::zeros(n);
        let (mut r0, mut r) = (DVector::zeros(n), DVector::zeros(n));
        chain.residual(t, q, &zero, &zero, &mut r0);
        let mut s = ritz::nalgebra::DMatrix::zeros(n, n);
        let mut x = q.clone();
        for j in 0..n {
            let h = f64::EPSILON.sqrt() * q[j].abs().max(1.0);
            x[j] = q[j] + h;
            chain.residual(t, &x, &zero, &zero, &mut r);
            x[j] = q[j];
            s.set_column(j, &((&r - &r0) / h));
        }
        s
    });
    let show = |s: &[f64]| {
        s.iter()
            .map(|x| format!("{x:.1e}"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    println!("exact tangent:       {}", show(&exact));
    println!("forward differences: {}", show(&differences));
    // Quadratic: r_{k+1} ≤ C r_k² while above round-off (1e-13).
    let rates: Vec<f64> = exact
        .windows(2)
        .filter(|w| w[1] > 1e-13)
        .map(|w| w[1] / (w[0] * w[0]))
        .collect();
    println!("r_(k+1) / r_k²: {}", show(&rates));
    assert!(
        exact.len() <= 5 && exact.last().is_some_and(|&r| r <= 1e-14),
        "{exact:?}"
    );
    assert!(
        rates.len() >= 2 && rates.iter().all(|&c| c < 0.3),
        "{rates:?}"
    );
}
