//! The generic evaluator allocates nothing after construction (a counting allocator
//! watches every `pose` and `pose_with_jacobian` call). Only the test's own thread is
//! counted: the harness's threads may allocate at any time.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use ritz::nalgebra::{Matrix3, Vector3};
use ritz::reference::generic::GenericEvaluator;

struct Counting;

thread_local! {
    /// Whether this thread's allocations are counted (const-initialised: reading it
    /// never allocates).
    static COUNTED: Cell<bool> = const { Cell::new(false) };
    /// This thread's counted allocations (per thread: tests run side by side).
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if COUNTED.try_with(Cell::get).unwrap_or(false) {
            let _ = ALLOCATIONS.try_with(|a| a.set(a.get() + 1));
        }
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn generic_evaluator_is_allocation_free_after_setup() {
    let model = ritz_catalogue::model("spatial").expect("spatial is in the catalogue");
    let n = model.coordinates.len();
    let q: Vec<f64> = (0..n).map(|i| 0.1 * (i as f64 + 1.0).sin()).collect();
    let mut d_rotation = vec![Matrix3::zeros(); n];
    let mut d_displacement = vec![Vector3::zeros(); n];
    for order in [1, 6, 64] {
        let mut generic = GenericEvaluator::new(model.coordinates, order).expect("in range");
        COUNTED.with(|c| c.set(true));
        let before = ALLOCATIONS.with(Cell::get);
        let mut sum = 0.0;
        for k in 0..10 {
            let xi = k as f64 / 9.0;
            sum += generic.pose(xi, &q).displacement.x;
            sum += generic
                .pose_with_jacobian(xi, &q, &mut d_rotation, &mut d_displacement)
                .rotation[(0, 1)];
        }
        let after = ALLOCATIONS.with(Cell::get);
        COUNTED.with(|c| c.set(false));
        assert!(sum.is_finite());
        assert_eq!(
            after - before,
            0,
            "order {order}: {} allocations in 20 calls",
            after - before
        );
    }
}

/// Allocations on this thread while `f` runs.
fn allocations_in<T>(f: impl FnOnce() -> T) -> (usize, T) {
    COUNTED.with(|c| c.set(true));
    let before = ALLOCATIONS.with(Cell::get);
    let value = f();
    let after = ALLOCATIONS.with(Cell::get);
    COUNTED.with(|c| c.set(false));
    (after - before, value)
}

/// The allocations of `steps` steps of `link` from its initial state, each with its
/// observation and energies (after the initial state and the first step's set-up).
fn allocations_in_steps(
    link: &mut ritz::simulator::dynamics::FlexibleLink,
    integration: &ritz::simulator::Integration,
    steps: usize,
) -> usize {
    use ritz::simulator::integrator::{GeneralizedAlpha, State};
    let method = GeneralizedAlpha::new(integration.rho_inf).expect("valid");
    let (q0, v0) = link.initial_state();
    let mut state = State::new(0.0, q0, v0, link).expect("initial state");
    let (count, _) = allocations_in(|| {
        for _ in 0..steps {
            method
                .step(link, &mut state, integration.step, &integration.newton)
                .expect("step");
            let o = link.observe(state.t, &state.q, &state.v, &state.a);
            let e = link.energies(state.t, &state.q, &state.v);
            assert!(o.hub_torque.is_finite() && e.total().is_finite());
        }
    });
    count
}

/// On the projected and fused paths a step, its observation and its energies allocate
/// nothing after set-up; and a run allocates only its samples' buffers, reserved before the first step
/// (so a run twice as long allocates exactly one buffer more per extra sample).
#[test]
fn a_projected_or_fused_step_allocates_nothing() {
    use ritz::simulator::driver;
    use ritz::simulator::dynamics::{Assembly, FlexibleLink};
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenes");
    let mut checked = 0;
    for compiled in &ritz_scenes::COMPILED {
        for name in compiled.scenes {
            // Chain scenes are not on the projected or fused path (yet).
            let ritz::scene::SceneFile::Link(scene) =
                ritz::scene::load_any(&root.join(name)).expect("shipped scene loads")
            else {
                continue;
            };
            let variant = compiled
                .model
                .variant(ritz::Path::Recursive, scene.model.order)
                .expect("compiled order");
            let build = || {
                FlexibleLink::new(
                    &scene.link(),
                    Box::new(variant.kinematics),
                    compiled.model.coordinates,
                )
                .expect("builds")
            };
            // The scene's own assembly when projected, and the fused one at order ≤ 2.
            let mut links = Vec::new();
            let default = build();
            if default.assembly() == Assembly::Projected {
                links.push((Assembly::Projected, &build as &dyn Fn() -> FlexibleLink));
            }
            let fused = || {
                let mut link = build();
                assert!(link.use_fused(), "order ≤ 2");
                link
            };
            if scene.model.order <= 2 {
                links.push((Assembly::Fused, &fused));
            }
            for (assembly, build) in links {
                let mut link = build();
                assert_eq!(link.assembly(), assembly);
                checked += 1;
                let integration = scene.integration();
                let count = allocations_in_steps(&mut link, &integration, 50);
                assert_eq!(
                    count, 0,
                    "{name}, {assembly:?}: {count} allocations in 50 steps"
                );
                let steps = 200;
                let duration = |k: usize| k as f64 * integration.step;
                let (short, _) = allocations_in(|| {
                    driver::simulate(&mut build(), &integration, duration(steps), |_| {})
                });
                let (long, _) = allocations_in(|| {
                    driver::simulate(&mut build(), &integration, duration(2 * steps), |_| {})
                });
                assert_eq!(long - short, steps, "{name}: {short} vs {long} allocations");
            }
        }
    }
    assert!(checked >= 9, "{checked} scene links checked");
}

/// On the Gauss-point path, a step, its observation and its energies allocate nothing
/// after set-up either: at order 3 (Newton on the Hessian table's exact tangent) on the
/// generic evaluator and on a compiled model's `stations_at`, at order 4 (on the
/// approximate matrix) on the generic evaluator; with a prescribed and a torque-driven
/// hub.
#[test]
fn a_gauss_point_step_with_the_hessian_table_allocates_nothing() {
    use ritz::simulator::dynamics::{Assembly, FlexibleLink};
    let model = &ritz_tests::built::demo_arm::MODEL;
    let compiled = ritz_tests::demo_arm_compiled(3);
    let motions = [
        r#"{ kind = "spin_up", rate = 4.0, ramp = 3.0 }"#,
        r#"{ kind = "torque", inertia = 0.4, profile = { kind = "constant", amplitude = 1.5 } }"#,
    ];
    for motion in motions {
        let text = format!(
            "[beam]\nlength = 2.0\nrho_a = 1.5\nrho_i = [2e-3, 1e-3, 1e-3]\nei = [30.0, 40.0]\n\
             kga = [5e3, 5e3]\n[model]\norder = 3\nmodes = 3\n\
             effects = [\"bending_z\", \"shear\", \"rotary_inertia\", \"payload\", \"gravity\"]\n\
             [payload]\nmass = 0.7\n[gravity]\ng = [1.0, -9.81, 2.0]\n\
             [simulation]\nduration = 1.0\nstep = 0.001\n[hub]\nmotion = {motion}\n"
        );
        let scene = ritz::scene::parse(&text, std::path::Path::new("demo.toml")).expect("parses");
        let generic = |order| {
            FlexibleLink::new(
                &scene.link(),
                ritz_tests::demo_arm_generic(order),
                model.coordinates,
            )
            .expect("builds")
        };
        let mut on_compiled =
            FlexibleLink::new(&scene.link(), Box::new(compiled), model.coordinates)
                .expect("builds");
        assert!(on_compiled.use_hessian_table());
        for (name, mut link) in [
            ("generic, order 3", generic(3)),
            ("compiled, order 3", on_compiled),
            ("generic, order 4", generic(4)),
        ] {
            assert_eq!(link.assembly(), Assembly::GaussPoints);
            // At order 4 the table is made on first use (none here: the approximate
            // matrix contracts).
            assert_eq!(
                link.has_hessian_table(),
                !name.ends_with("order 4"),
                "{name}"
            );
            let count = allocations_in_steps(&mut link, &scene.integration(), 50);
            assert_eq!(
                count, 0,
                "{name}, {motion}: {count} allocations in 50 steps"
            );
        }
    }
}
