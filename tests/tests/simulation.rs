//! Simulations of the shipped scenes on their compiled models: energy conservation of the
//! free vibration, and the spin-up benchmark (order 1 diverges above the first bending
//! frequency, order 2 stays bounded, against an independent reference).

use std::path::Path;

use ritz::scene::{self, Scene};
use ritz::simulator::dynamics::FlexibleLink;
use ritz::simulator::integrator::{GeneralizedAlpha, Newton, State};
use ritz_tests::spin_up_reference::{Formulation, SpinUpCase, simulate};

fn scene_path(name: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../scenes")
        .join(name)
}

fn load(name: &str, edit: impl Fn(String) -> String) -> Scene {
    let path = scene_path(name);
    let text = edit(std::fs::read_to_string(&path).expect("shipped scene"));
    scene::parse(&text, &path).expect("shipped scene parses")
}

fn link(scene: &Scene) -> FlexibleLink {
    let (kinematics, coordinates, _) =
        ritz::CompiledScene::find(&ritz_scenes::COMPILED, &scene.model.key())
            .expect("shipped scenes are compiled");
    FlexibleLink::new(&scene.link(), Box::new(kinematics), coordinates).expect("link builds")
}

/// Integrates `link` from its initial state by `steps` steps of `scene`'s step and `ρ∞`
/// with `newton`, calling `each(link, state, corrections)` after every step.
fn integrate(
    link: &mut FlexibleLink,
    scene: &Scene,
    steps: usize,
    newton: &Newton,
    mut each: impl FnMut(&FlexibleLink, &State, usize),
) {
    let (q0, v0) = link.initial_state();
    let mut state = State::new(0.0, q0, v0, link).expect("consistent start");
    let integrator = GeneralizedAlpha::new(scene.simulation.rho_inf).expect("valid rho_inf");
    for _ in 0..steps {
        let report = integrator
            .step(link, &mut state, scene.simulation.step, newton)
            .expect("converges");
        each(link, &state, report.iterations);
    }
}

/// Runs `scene` for `duration`, calling `each(t, link, state)` after every step; stops when
/// the tip deflection exceeds the beam length. Returns the time it stopped at and whether
/// it diverged.
fn run(scene: &Scene, duration: f64, mut each: impl FnMut(&FlexibleLink, &State)) -> (f64, bool) {
    let mut link = link(scene);
    let (q0, v0) = link.initial_state();
    let mut state = State::new(0.0, q0, v0, &mut link).expect("consistent start");
    let integrator = GeneralizedAlpha::new(scene.simulation.rho_inf).expect("valid rho_inf");
    let h = scene.simulation.step;
    let steps = (duration / h).round() as usize;
    for _ in 0..steps {
        if integrator
            .step(&mut link, &mut state, h, &Newton::default())
            .is_err()
        {
            return (state.t, true);
        }
        let tip = link
            .observe(state.t, &state.q, &state.v, &state.a)
            .tip_displacement;
        if !tip.norm().is_finite() || tip.norm() > scene.beam.length {
            return (state.t, true);
        }
        each(&link, &state);
    }
    (state.t, false)
}

/// Newton's scale takes the largest term the residual sums
/// (`SecondOrderSystem::largest_residual_term`). While the spin-up's hub accelerates, its
/// centrifugal and elastic forces cancel to about 1e-3 of themselves, so a scale from the
/// residual's extrapolation alone is 1e-3 of the terms, and a tolerance near round-off
/// cannot be met (it stalled at 5.8e-13 at t = 1.485 s). With the terms' size in the
/// scale, 3 s of spin-up converge at `tolerance = 1e-13`, on the projected and the fused
/// assembly, at one correction a step on a fresh exact tangent; on the fused assembly
/// with kept matrices too (an iterate of a kept matrix must reach a thirtieth of the
/// tolerance, `KEPT_MATRIX_TOLERANCE`, here 3e-15), at fewer than two.
#[test]
fn spin_up_converges_at_a_tolerance_near_round_off() {
    let scene = load("spin_up.toml", |text| text);
    let newton = Newton {
        tolerance: 1e-13,
        max_iterations: 20,
    };
    for (fused, keep, bound) in [(false, true, 1.1), (true, false, 1.1), (true, true, 2.0)] {
        let mut link = link(&scene);
        if fused {
            assert!(link.use_fused(), "spin-up is at order 2");
        }
        link.keep_matrices(keep);
        let steps = 600;
        let mut corrections = 0;
        integrate(&mut link, &scene, steps, &newton, |_, _, k| {
            corrections += k
        });
        let per_step = corrections as f64 / steps as f64;
        eprintln!(
            "spin-up to 3 s at tolerance 1e-13, fused {fused}, kept matrices {keep}: \
             {per_step:.3} corrections a step"
        );
        assert!(per_step <= bound, "{per_step}");
    }
}

#[test]
fn free_vibration_keeps_energy_within_1e_6_over_100_periods() {
    let scene = load("free_vibration.toml", |t| t);
    let first = link(&scene);
    let e0 = {
        let (q, v) = first.initial_state();
        first.energies(0.0, &q, &v).total()
    };
    let mut worst: f64 = 0.0;
    let (_, diverged) = run(&scene, scene.simulation.duration, |link, s| {
        worst = worst.max((link.energies(s.t, &s.q, &s.v).total() - e0).abs() / e0);
    });
    println!("free vibration: 100 periods, largest relative energy change {worst:.3e}");
    assert!(!diverged);
    assert!(worst < 1e-6, "energy drift {worst:e}");
}

/// Peak |in-plane tip deflection| (rotating frame) over the run, and when.
fn spin_up(name: &str, rate: f64) -> (f64, f64, bool, f64) {
    let scene = load(name, |t| {
        t.replace("rate = 6.0", &format!("rate = {rate:?}"))
    });
    let mut peak = (0.0f64, 0.0);
    let (stopped, diverged) = run(&scene, scene.simulation.duration, |link, s| {
        let u2 = link.observe(s.t, &s.q, &s.v, &s.a).tip_displacement.y;
        if u2.abs() > peak.0 {
            peak = (u2.abs(), s.t);
        }
    });
    (peak.0, peak.1, diverged, stopped)
}

#[test]
fn spin_up_order_1_diverges_above_the_first_frequency_and_order_2_stays_bounded() {
    let (peak, t, diverged, stopped) = spin_up("spin_up_linear.toml", 6.0);
    println!(
        "order 1, Ω = 6: diverged {diverged} at t = {stopped:.2} s (peak before {peak:.3} m at {t:.2} s)"
    );
    assert!(
        diverged,
        "the linear model must lose stability above ω1 = 3.80 rad/s"
    );
    // Below ω1 the linear model and, above it, the foreshortening model (order 2) stay
    // bounded at the peaks of the independent reference (clamped–free eigenfunctions,
    // RK4; tests/src/spin_up_reference.rs), within the tolerances of
    // `spin_up_matches_an_independent_reference` (the measured differences 2.6e-6 and
    // 2.6e-3 times 10 and about 4).
    for (scene, rate, formulation, tolerance) in [
        ("spin_up_linear.toml", 2.0, Formulation::Linear, 2.6e-5),
        ("spin_up.toml", 6.0, Formulation::Foreshortening, 1e-2),
    ] {
        let (peak, t, diverged, _) = spin_up(scene, rate);
        let reference = simulate(&SpinUpCase::benchmark(rate), formulation, 6, 1e-3).peak;
        let relative = (peak - reference).abs() / reference;
        println!(
            "{scene}, Ω = {rate}: peak {peak:.5} m at {t:.2} s, reference {reference:.5} m, \
             relative difference {relative:.2e}"
        );
        assert!(!diverged, "{scene} Ω = {rate} diverged");
        assert!(
            relative < tolerance,
            "{scene} Ω = {rate}: peak {peak} vs reference {reference}"
        );
    }
}

/// The spin-up at order 2 on the generic path with `modes` Legendre modes: peak |u2|.
fn spin_up_generic(modes: usize, rate: f64) -> (f64, f64) {
    spin_up_generic_at(2, modes, rate, 20.0)
}

/// The spin-up at `order` on the generic path with `modes` Legendre modes over
/// `duration`: peak |u2| and its time.
fn spin_up_generic_at(order: usize, modes: usize, rate: f64, duration: f64) -> (f64, f64) {
    let scene = load("spin_up.toml", |t| {
        t.replace("modes = 4", &format!("modes = {modes}"))
            .replace("rate = 6.0", &format!("rate = {rate:?}"))
            .replace("order = 2", &format!("order = {order}"))
            .replace("duration = 20.0", &format!("duration = {duration:?}"))
    });
    assert_eq!(scene.model.modes, modes);
    let fields = scene.model.field_specs();
    let coordinates = ritz_codegen::series::runtime_coordinates(&fields);
    let kinematics =
        ritz::reference::generic::GenericKinematics::new(&coordinates, scene.model.order)
            .expect("order in range");
    let mut link =
        FlexibleLink::new(&scene.link(), Box::new(kinematics), &coordinates).expect("link builds");
    let mut peak = (0.0f64, 0.0);
    let steps = (scene.simulation.duration / scene.simulation.step).round() as usize;
    integrate(
        &mut link,
        &scene,
        steps,
        &Newton::default(),
        |link, state, _| {
            let u2 = link
                .observe(state.t, &state.q, &state.v, &state.a)
                .tip_displacement
                .y;
            if u2.abs() > peak.0 {
                peak = (u2.abs(), state.t);
            }
        },
    );
    peak
}

#[test]
fn spin_up_peak_converges_as_modes_are_added() {
    let mut table = Vec::new();
    for modes in 1..=5 {
        let (peak, t) = spin_up_generic(modes, 6.0);
        table.push((modes, peak, t));
        println!(
            "order 2, Ω = 6, {modes} modes (generic path): peak |u2| = {peak:.5} m at {t:.3} s"
        );
    }
    // The compiled 4-mode model and the generic one agree.
    let (compiled, _, _, _) = spin_up("spin_up.toml", 6.0);
    assert!(
        (compiled - table[3].1).abs() < 1e-6 * compiled,
        "compiled {compiled} vs generic {}",
        table[3].1
    );
    // Differences between successive mode counts shrink.
    let differences: Vec<f64> = table.windows(2).map(|w| (w[1].1 - w[0].1).abs()).collect();
    println!("successive differences: {differences:?}");
    assert!(differences[3] < differences[1] && differences[3] < 1e-3 * table[4].1);
}

#[test]
fn with_numerical_dissipation_energy_does_not_increase() {
    // The free vibration with ρ∞ = 0.5: the energy decays. Step to step, generalized-α
    // lets the physical energy of a resolved mode oscillate within a period by O((ωh)³);
    // so: no step rises above the largest energy of the previous period, each period's
    // largest energy is below the previous one's, and every step stays below E0.
    let scene = load("free_vibration.toml", |t| {
        t.replace("rho_inf = 1.0", "rho_inf = 0.5")
    });
    let period = 2.0 * std::f64::consts::PI / 3.516;
    let first = link(&scene);
    let e0 = {
        let (q, v) = first.initial_state();
        first.energies(0.0, &q, &v).total()
    };
    let mut energies = Vec::new();
    run(&scene, 20.0 * period, |link, s| {
        energies.push((s.t, link.energies(s.t, &s.q, &s.v).total()))
    });
    let mut maxima = vec![0.0f64; 20];
    let mut largest_rise: f64 = 0.0;
    for w in energies.windows(2) {
        largest_rise = largest_rise.max((w[1].1 - w[0].1) / e0);
    }
    for &(t, e) in &energies {
        let k = ((t / period) as usize).min(19);
        maxima[k] = maxima[k].max(e);
        assert!(
            e <= e0 * (1.0 + 1e-12),
            "energy {e} above the initial {e0} at t = {t}"
        );
    }
    println!(
        "ρ∞ = 0.5: E(20 periods)/E0 = {:.6}, largest step-to-step rise {largest_rise:.2e} E0",
        energies.last().expect("steps ran").1 / e0
    );
    for w in maxima.windows(2) {
        assert!(w[1] < w[0], "period maxima must decrease: {maxima:?}");
    }
}

#[test]
fn spin_up_matches_an_independent_reference() {
    // Reference: clamped–free eigenfunctions (6 modes), RK4 — the conventional linear model
    // and the foreshortening model of Kane, Ryan & Banerjee (tests/src/spin_up_reference.rs).
    // Tolerances: about 10 times the measured relative differences (2.6e-6 for the linear
    // model, the same equations in another basis; 2.6e-4, 1.1e-3, 2.6e-3 for the
    // foreshortening model, whose reference is linearised in `q`: the models differ
    // there, growing with Ω), at most 1e-2.
    let mut rows = Vec::new();
    for (scene, rate, formulation, tolerance) in [
        ("spin_up_linear.toml", 2.0, Formulation::Linear, 2.6e-5),
        ("spin_up.toml", 2.0, Formulation::Foreshortening, 2.6e-3),
        ("spin_up.toml", 4.0, Formulation::Foreshortening, 1e-2),
        ("spin_up.toml", 6.0, Formulation::Foreshortening, 1e-2),
    ] {
        let reference = simulate(&SpinUpCase::benchmark(rate), formulation, 6, 1e-3);
        let (peak, t, diverged, _) = spin_up(scene, rate);
        let relative = (peak - reference.peak).abs() / reference.peak;
        rows.push(format!(
            "{scene} Ω = {rate}: ritz {peak:.5} m at {t:.2} s, reference {:.5} m at {:.2} s, relative difference {relative:.2e}",
            reference.peak, reference.t_peak
        ));
        assert!(!diverged && !reference.diverged);
        assert!(relative < tolerance, "{}", rows.last().expect("pushed"));
    }
    println!("{}", rows.join("\n"));
}

/// The spin-up against a geometrically exact reference: the discrete elastica of
/// `ritz_tests::spin_up_chain` (rigid rods and rotational springs, absolute angles, RK4),
/// second order in `1/N` and extrapolated by Richardson from 8 and 16 rods. Over the
/// first 7.5 s (the peak is at 6.76 s), ritz's order-2 peak lies 0.37 % above it and
/// order 4 within its own modes' and steps' floor.
#[test]
fn the_spin_up_converges_in_order_to_a_geometrically_exact_chain() {
    use ritz_tests::spin_up_chain::{simulate, stable_step};
    let case = ritz_tests::spin_up_reference::SpinUpCase {
        duration: 7.5,
        ..ritz_tests::spin_up_reference::SpinUpCase::benchmark(6.0)
    };
    let peaks: Vec<f64> = [4, 8, 16]
        .iter()
        .map(|&n| simulate(&case, n, stable_step(&case, n)).peak)
        .collect();
    let (d0, d1) = (peaks[1] - peaks[0], peaks[2] - peaks[1]);
    let reference = (4.0 * peaks[2] - peaks[1]) / 3.0;
    let (order2, _) = spin_up_generic_at(2, 4, 6.0, 7.5);
    let (order4, _) = spin_up_generic_at(4, 4, 6.0, 7.5);
    let e2 = (order2 - reference) / reference;
    let e4 = (order4 - reference) / reference;
    println!(
        "chain N = 4, 8, 16: {peaks:?} (changes' ratio {:.3}); extrapolated {reference:.7} m; \
         ritz order 2: {order2:.7} ({e2:.2e}), order 4: {order4:.7} ({e4:.2e})",
        d0 / d1
    );
    // Second order in 1/N (measured 4.02 at N = 8, 16, 32 over the full run).
    assert!((d0 / d1 - 4.0).abs() < 0.2, "{}", d0 / d1);
    // Measured 3.67e-3 and 6.6e-6 (the chain's extrapolation from N = 8, 16 is good to
    // about 8e-6, the full run's from N = 16, 32 to about 1e-6).
    assert!((e2 - 3.67e-3).abs() < 5e-5, "{e2:e}");
    assert!(e4.abs() < 7e-5, "{e4:e}");
}

/// The torque-driven arm (fused assembly) keeps the last step's matrix where the cost rule
/// finds that cheaper, and an iterate of a kept matrix is accepted only at a thirtieth of
/// the tolerance (`KEPT_MATRIX_TOLERANCE`): its coordinates then stay within 1e-6 of their
/// largest values of the run with a fresh exact tangent every step (at the full tolerance
/// they would move by several times that). 2 s: the torque's both phases.
#[test]
fn kept_matrices_keep_the_arm_as_accurate_as_fresh_tangents() {
    let scene = load("arm_payload_gravity.toml", |text| text);
    let trajectory = |keep: bool| {
        let mut link = link(&scene);
        assert_eq!(link.assembly(), ritz::simulator::dynamics::Assembly::Fused);
        link.keep_matrices(keep);
        let (mut samples, mut corrections) = (Vec::new(), 0);
        integrate(
            &mut link,
            &scene,
            2000,
            &Newton::default(),
            |_, state, k| {
                corrections += k;
                samples.push(state.q.clone());
            },
        );
        (samples, corrections as f64 / 2000.0)
    };
    let ((kept, kept_corrections), (fresh, fresh_corrections)) =
        (trajectory(true), trajectory(false));
    let worst = ritz_tests::largest_relative_difference(&kept, &fresh);
    eprintln!(
        "arm, 2 s: corrections a step {kept_corrections:.2} (kept matrices), \
         {fresh_corrections:.2} (fresh); largest difference {worst:.1e} of a coordinate's \
         largest value"
    );
    assert!(kept_corrections > fresh_corrections, "matrices were kept");
    assert!(worst <= 1e-6, "{worst:.2e}");
}

/// A kept matrix spends at most half of `newton_iterations`, then a fresh exact tangent
/// takes over: the arm, which converges in two corrections on a fresh tangent, still runs
/// at `newton_iterations = 2` and 3 with kept matrices on (before that rule it stopped
/// at t = 2 ms: a kept matrix converges linearly, to a thirtieth of the tolerance).
#[test]
fn kept_matrices_leave_a_small_newton_budget_enough() {
    let scene = load("arm_payload_gravity.toml", |text| text);
    for max_iterations in [2, 3] {
        let newton = Newton {
            tolerance: 1e-10,
            max_iterations,
        };
        let mut link = link(&scene);
        let mut corrections = 0;
        integrate(&mut link, &scene, 300, &newton, |_, _, k| corrections += k);
        eprintln!(
            "arm, 300 steps at newton_iterations = {max_iterations}: {:.3} corrections a step",
            corrections as f64 / 300.0
        );
    }
}
