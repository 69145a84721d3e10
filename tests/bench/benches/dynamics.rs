//! Dynamics benchmarks: for every model compiled from `scenes/*.toml`
//! (`ritz_scenes::COMPILED`) and every variant with a dynamics stage of the test suite's
//! build-script model (`built_dynamics`: ids `demo_arm/recursive_m/path/function`, in a
//! scene made for it, `model_scene`), on the compiled kinematics and on the generic
//! evaluator of the same coordinates and order:
//!
//! - `residual`: one `SecondOrderSystem::residual` of the scene's `FlexibleLink` (mass
//!   matrix times accelerations minus forces, assembled at the Gauss points);
//! - `iteration_matrix`: one `SecondOrderSystem::iteration_matrix`, the matrix Newton
//!   uses (whatever `FlexibleLink` implements);
//! - `iteration_matrix_fd`: the central-difference iteration matrix,
//!   `ritz::simulator::integrator::finite_difference_iteration_matrix` (`2n` residuals);
//! - `step`: one `GeneralizedAlpha::step` of the scene's step size, with its Newton
//!   iterations (the scene's `newton_tolerance` and `newton_iterations`).
//!
//! Benchmark ids are `key/path/function`, `key` the model key (`o2_legendre_m4_bending_z`)
//! and `path` `projected` (the compiled model's projected equations, where it has them),
//! `fused` (the Gauss points on the stations tabulated once, order ≤ 2, exact tangent),
//! `gauss_points` (the compiled kinematics at the Gauss points, approximate tangent) or
//! `generic` (the generic evaluator at the Gauss points). The inputs are a ring of states of the scene's own
//! trajectory (its first `TRAJECTORY_STEPS` steps, integrated once on the compiled
//! model), one per iteration. Times and filters as in `benches/kinematics.rs`:
//!
//! ```text
//! cargo bench -p ritz-benches --bench dynamics -- 'spin_up|/step'
//! ```

use std::hint::black_box;
use std::path::{Path, PathBuf};

use criterion::measurement::WallTime;
use criterion::{
    BatchSize, BenchmarkGroup, BenchmarkId, Criterion, criterion_group, criterion_main,
};
use ritz::CompiledScene;
use ritz::nalgebra::{DMatrix, DVector};
use ritz::reference::generic::GenericKinematics;
use ritz::scene::Scene;
use ritz::simulator::dynamics::{Assembly, FlexibleLink};
use ritz::simulator::integrator::{self, GeneralizedAlpha, Newton, SecondOrderSystem, State};

#[allow(
    dead_code,
    reason = "the generator of the kinematics inputs is not used here"
)]
mod support;

use support::config;

/// Steps of the trajectory the input states are taken from (fewer if the scene is
/// shorter).
const TRAJECTORY_STEPS: usize = 400;
/// Input states per ring.
const STATES: usize = 16;

/// The scene's Newton settings, as `ritz run` uses them.
fn newton(scene: &Scene) -> Newton {
    Newton {
        tolerance: scene.simulation.newton_tolerance,
        max_iterations: scene.simulation.newton_iterations,
    }
}

/// The shipped scenes, `scenes/` at the workspace root.
fn scenes_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes")
}

/// The first one-link scene file that uses `compiled`'s model (`None` for a model only
/// chains use: benches/chain.rs measures those).
fn scene_of(compiled: &CompiledScene) -> Option<Scene> {
    compiled.scenes.iter().find_map(|file| {
        match ritz::scene::load_any(&scenes_dir().join(file)).unwrap_or_else(|e| panic!("{e}")) {
            ritz::scene::SceneFile::Link(scene) => Some(scene),
            ritz::scene::SceneFile::Chain(_) => None,
        }
    })
}

/// The scene's link on the compiled kinematics, or on the generic evaluator.
fn link(scene: &Scene, compiled: &CompiledScene, generic: bool) -> FlexibleLink {
    let (kinematics, coordinates, _) =
        ritz::CompiledScene::find(&ritz_scenes::COMPILED, compiled.key)
            .unwrap_or_else(|| panic!("model {} is not compiled", compiled.key));
    let kinematics: Box<dyn ritz::Kinematics> = if generic {
        Box::new(
            GenericKinematics::new(coordinates, kinematics.order())
                .unwrap_or_else(|e| panic!("{}: {e}", compiled.key)),
        )
    } else {
        Box::new(kinematics)
    };
    let mut link =
        FlexibleLink::new(&scene.link(), kinematics, coordinates).unwrap_or_else(|e| panic!("{e}"));
    if generic {
        // The generic evaluator sampled at the Gauss points (the baseline).
        link.use_gauss_points();
    }
    link
}

/// `STATES` states spread evenly over the scene's first `TRAJECTORY_STEPS` steps, the mean
/// number of Newton iterations per step there and how many steps fell back to the refined
/// iteration matrix.
fn trajectory(
    scene: &Scene,
    link: &mut FlexibleLink,
    method: &GeneralizedAlpha,
) -> (Vec<State>, f64, usize) {
    let h = scene.simulation.step;
    let newton = newton(scene);
    let steps = ritz::simulator::driver::step_count(scene.simulation.duration, h)
        .clamp(1, TRAJECTORY_STEPS);
    let stride = (steps / STATES).max(1);
    let (q0, v0) = link.initial_state();
    let mut state =
        State::new(0.0, q0, v0, &mut *link).unwrap_or_else(|e| panic!("initial state: {e}"));
    let mut states = Vec::with_capacity(STATES);
    let (mut iterations, mut refined) = (0, 0);
    for k in 0..steps {
        if k % stride == 0 && states.len() < STATES {
            states.push(state.clone());
        }
        let report = method
            .step(&mut *link, &mut state, h, &newton)
            .unwrap_or_else(|e| panic!("step {k}: {e}"));
        iterations += report.iterations;
        refined += usize::from(report.refined);
    }
    (states, iterations as f64 / steps as f64, refined)
}

/// The five benchmarks of one link.
fn bench_link(
    group: &mut BenchmarkGroup<'_, WallTime>,
    path: &str,
    link: &mut FlexibleLink,
    scene: &Scene,
    method: &GeneralizedAlpha,
    states: &[State],
) {
    let n = link.dimension();
    let h = scene.simulation.step;
    let newton = newton(scene);
    let (cq, cv) = method.coefficients(h);
    let mut residual = DVector::zeros(n);
    group.bench_function(BenchmarkId::new(path, "residual"), |b| {
        let mut i = 0;
        b.iter(|| {
            i = (i + 1) % states.len();
            let s = black_box(&states[i]);
            link.residual(s.t, &s.q, &s.v, &s.a, &mut residual);
            black_box(&residual);
        });
    });
    let mut matrix = DMatrix::zeros(n, n);
    group.bench_function(BenchmarkId::new(path, "iteration_matrix"), |b| {
        let mut i = 0;
        b.iter(|| {
            i = (i + 1) % states.len();
            let s = black_box(&states[i]);
            matrix.fill(0.0);
            link.iteration_matrix(s.t, &s.q, &s.v, &s.a, cq, cv, &mut matrix);
            black_box(&matrix);
        });
    });
    // The exact tangent on every assembly (on the Gauss-point path polarised at each
    // state, or from the Hessian table).
    group.bench_function(BenchmarkId::new(path, "exact_tangent"), |b| {
        let mut i = 0;
        b.iter(|| {
            i = (i + 1) % states.len();
            let s = black_box(&states[i]);
            link.exact_iteration_matrix(s.t, &s.q, &s.v, &s.a, cq, cv, &mut matrix);
            black_box(&matrix);
        });
    });
    group.bench_function(BenchmarkId::new(path, "iteration_matrix_fd"), |b| {
        let mut i = 0;
        b.iter(|| {
            i = (i + 1) % states.len();
            let s = black_box(&states[i]);
            integrator::finite_difference_iteration_matrix(
                &mut *link,
                s.t,
                &s.q,
                &s.v,
                &s.a,
                cq,
                cv,
                &mut matrix,
            );
            black_box(&matrix);
        });
    });
    // What the driver does at each sample besides the step: observables, energies and
    // the truncation estimate.
    group.bench_function(BenchmarkId::new(path, "sample"), |b| {
        let mut i = 0;
        b.iter(|| {
            i = (i + 1) % states.len();
            let s = black_box(&states[i]);
            let observed = link.observe(s.t, &s.q, &s.v, &s.a);
            let energies = link.energies(s.t, &s.q, &s.v);
            let estimate = link.truncation_estimate(s.q.as_slice());
            black_box((observed, energies, estimate));
        });
    });
    group.bench_function(BenchmarkId::new(path, "step"), |b| {
        let mut i = 0;
        b.iter_batched_ref(
            || {
                i = (i + 1) % states.len();
                states[i].clone()
            },
            |state| {
                method
                    .step(&mut *link, state, black_box(h), &newton)
                    .unwrap_or_else(|e| panic!("step: {e}"))
            },
            BatchSize::SmallInput,
        );
    });
}

/// The compiled model's link on each of its assemblies: `projected` (when the model
/// carries projected equations), `fused` (order ≤ 2), `gauss_points` (the reference:
/// the generated kinematics at every state, the approximate tangent) and
/// `hessian_table` (orders 3 to 6: the Gauss-point path with its table).
fn bench_assemblies(
    group: &mut BenchmarkGroup<'_, WallTime>,
    mut fast: FlexibleLink,
    build: impl Fn() -> FlexibleLink,
    scene: &Scene,
    method: &GeneralizedAlpha,
    states: &[State],
) {
    if fast.assembly() == Assembly::Projected {
        bench_link(group, "projected", &mut fast, scene, method, states);
    }
    let mut fused = build();
    if fused.use_fused() {
        bench_link(group, "fused", &mut fused, scene, method, states);
    }
    let mut gauss = build();
    gauss.use_gauss_points();
    bench_link(group, "gauss_points", &mut gauss, scene, method, states);
    let mut table = build();
    if table.use_hessian_table() {
        bench_link(group, "hessian_table", &mut table, scene, method, states);
    }
}

fn dynamics(c: &mut Criterion) {
    for compiled in ritz_scenes::COMPILED.as_slice() {
        let Some(scene) = scene_of(compiled) else {
            continue;
        };
        let method = GeneralizedAlpha::new(scene.simulation.rho_inf)
            .unwrap_or_else(|e| panic!("{}: {e}", compiled.key));
        let mut fast = link(&scene, compiled, false);
        let (states, iterations, refined) = trajectory(&scene, &mut fast, &method);
        eprintln!(
            "{}: scene {}, {} coordinates; its first {} steps: {iterations:.2} Newton \
             iterations per step, {refined} steps on the refined iteration matrix",
            compiled.key,
            scene.file.display(),
            fast.dimension(),
            ritz::simulator::driver::step_count(scene.simulation.duration, scene.simulation.step)
                .clamp(1, TRAJECTORY_STEPS),
        );
        let mut group = c.benchmark_group(compiled.key);
        bench_assemblies(
            &mut group,
            fast,
            || link(&scene, compiled, false),
            &scene,
            &method,
            &states,
        );
        let mut slow = link(&scene, compiled, true);
        bench_link(&mut group, "generic", &mut slow, &scene, &method, &states);
        group.finish();
    }
}

/// The scene a model's dynamics are measured in: the model's fields as effects
/// (with the rotary inertia that shear and torsion need), a 1 m beam with the stiffnesses
/// they use, a hub spun up to 3 rad/s over 0.2 s, steps of 1 ms; `order` the variant's.
fn model_scene(model: &ritz::ModelInfo, order: usize) -> Scene {
    use ritz::Field;
    let has = |f: Field| model.fields.iter().any(|s| s.field == f);
    let shear = has(Field::Phi12) || has(Field::Phi13);
    let rotary = shear || has(Field::K1);
    let mut effects = Vec::new();
    let mut beam = String::from("length = 1.0\nrho_a = 1.0\nei = [1.0, 1.0]\n");
    for (field, effect) in [
        (Field::K3, "bending_z"),
        (Field::K2, "bending_y"),
        (Field::K1, "torsion"),
    ] {
        if has(field) {
            effects.push(format!("\"{effect}\""));
        }
    }
    if has(Field::K1) {
        beam += "gj = 0.8\n";
    }
    if shear {
        effects.push("\"shear\"".into());
        beam += "kga = [1.0e3, 1.0e3]\n";
    }
    if rotary {
        effects.push("\"rotary_inertia\"".into());
        beam += "rho_i = [2.0e-3, 1.0e-3, 1.0e-3]\n";
    }
    let spec = &model.fields[0];
    let text = format!(
        "title = \"model {name}, order {order}\"\n[beam]\n{beam}[model]\norder = {order}\n\
         basis = \"{basis}\"\nmodes = {modes}\neffects = [{effects}]\n[hub]\n\
         motion = {{ kind = \"spin_up\", rate = 3.0, ramp = 0.2 }}\n[simulation]\n\
         duration = 0.4\nstep = 1.0e-3\nrho_inf = 0.8\n",
        name = model.name,
        basis = spec.basis.name(),
        modes = spec.modes,
        effects = effects.join(", "),
    );
    ritz::scene::parse(&text, Path::new("<model>"))
        .unwrap_or_else(|e| panic!("{}: {e}", model.name))
}

/// Every variant with a dynamics stage of the test suite's build-script model `demo_arm`
/// (orders 2 and 3; the catalogue is kinematics only), against the generic evaluator of
/// the same order: groups `demo_arm/recursive_m`.
fn built_dynamics(c: &mut Criterion) {
    for model in [&ritz_tests::built::demo_arm::MODEL] {
        let n = model.coordinates.len();
        for variant in model.variants.iter().filter(|v| {
            v.kinematics
                .directional_at(0.5, &vec![0.0; n], &vec![0.0; n])
                .is_some()
        }) {
            let scene = model_scene(model, variant.order);
            let method = GeneralizedAlpha::new(scene.simulation.rho_inf)
                .unwrap_or_else(|e| panic!("{}: {e}", model.name));
            let name = format!("{}/recursive_{}", model.name, variant.order);
            let mut fast = FlexibleLink::new(
                &scene.link(),
                Box::new(variant.kinematics),
                model.coordinates,
            )
            .unwrap_or_else(|e| panic!("{name}: {e}"));
            let (states, iterations, refined) = trajectory(&scene, &mut fast, &method);
            eprintln!(
                "{name}: {} coordinates; {iterations:.2} Newton iterations per step, \
                 {refined} steps on the refined iteration matrix",
                fast.dimension()
            );
            let mut group = c.benchmark_group(&name);
            let build = || {
                FlexibleLink::new(
                    &scene.link(),
                    Box::new(variant.kinematics),
                    model.coordinates,
                )
                .unwrap_or_else(|e| panic!("{e}"))
            };
            bench_assemblies(&mut group, fast, build, &scene, &method, &states);
            let generic = GenericKinematics::new(model.coordinates, variant.order)
                .unwrap_or_else(|e| panic!("{name}: {e}"));
            let mut slow = FlexibleLink::new(&scene.link(), Box::new(generic), model.coordinates)
                .unwrap_or_else(|e| panic!("{name}: {e}"));
            slow.use_gauss_points();
            bench_link(&mut group, "generic", &mut slow, &scene, &method, &states);
            if slow.use_hessian_table() {
                bench_link(
                    &mut group,
                    "generic_hessian_table",
                    &mut slow,
                    &scene,
                    &method,
                    &states,
                );
            }
            group.finish();
        }
    }
}

criterion_group! {
    name = benches;
    config = config();
    targets = dynamics, built_dynamics
}
criterion_main!(benches);
