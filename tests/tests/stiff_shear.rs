//! Hard case: a Timoshenko beam with shear stiffness `κGA L²/EI = 1e8` (and rotary
//! inertia), released from a bent shape and integrated for 1e5 steps with numerical
//! dissipation (`ρ∞ = 0.8`). The shear modes (`√(κGA/ρI) ≈ 3e5 rad/s`) are far beyond
//! the step (`ωh ≈ 150`); the implicit integrator must stay stable, damp them, leave the
//! bending response that of the Euler–Bernoulli beam, and never let the energy grow.

use std::path::Path;

use ritz::scene;
use ritz::simulator::dynamics::FlexibleLink;
use ritz::simulator::integrator::{GeneralizedAlpha, Newton, State};

/// First clamped–free bending frequency of the Euler–Bernoulli beam, `β₁² √(EI/ρA L⁴)`
/// with `β₁ = 1.8751040687…` (root of `cos β cosh β = −1`): 3.5160 rad/s here.
const EULER_BERNOULLI_FIRST: f64 = 1.875_104_068_711_961 * 1.875_104_068_711_961;

#[test]
fn stiff_shear_long_run_is_stable_and_dissipative() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenes/shear_stiff.toml");
    let text = std::fs::read_to_string(&path)
        .expect("shipped scene")
        .replace("kga = [1.0e6, 1.0e6]", "kga = [1.0e8, 1.0e8]");
    assert!(text.contains("kga = [1.0e8, 1.0e8]"));
    let scene = scene::parse(&text, &path).expect("scene parses");
    assert_eq!(
        scene.beam.kga[0] * scene.beam.length.powi(2) / scene.beam.ei[1],
        1e8
    );
    let (kinematics, coordinates, _) =
        ritz::CompiledScene::find(&ritz_scenes::COMPILED, &scene.model.key())
            .expect("shear_stiff is compiled");
    let mut link = FlexibleLink::new(&scene.link(), Box::new(kinematics), coordinates).unwrap();

    let (q0, v0) = link.initial_state();
    let e0 = link.energies(0.0, &q0, &v0).total();
    let mut state = State::new(0.0, q0, v0, &mut link).expect("consistent start");
    let integrator = GeneralizedAlpha::new(scene.simulation.rho_inf).unwrap();
    let h = scene.simulation.step;
    let steps = 100_000;
    let period = 2.0 * std::f64::consts::PI / EULER_BERNOULLI_FIRST;
    let periods = (steps as f64 * h / period) as usize;
    let mut maxima = vec![0.0f64; periods + 1];
    let mut highest: f64 = 0.0;
    let (mut iterations, mut refined) = (0, 0);
    // Upward zero crossings of the tip deflection, for the bending period.
    let (mut previous_tip, mut crossings) = (0.0, Vec::new());
    for _ in 0..steps {
        let report = integrator
            .step(&mut link, &mut state, h, &Newton::default())
            .expect("every step converges");
        iterations += report.iterations;
        refined += usize::from(report.refined);
        assert!(state.q.iter().all(|x| x.is_finite()));
        let e = link.energies(state.t, &state.q, &state.v).total();
        highest = highest.max(e / e0);
        let k = ((state.t / period) as usize).min(periods);
        maxima[k] = maxima[k].max(e);
        let tip = link
            .observe(state.t, &state.q, &state.v, &state.a)
            .tip_displacement
            .y;
        if previous_tip < 0.0 && tip >= 0.0 {
            crossings.push(state.t - h * tip / (tip - previous_tip));
        }
        previous_tip = tip;
    }
    let measured_period =
        (crossings[crossings.len() - 1] - crossings[0]) / (crossings.len() - 1) as f64;
    let final_energy = link.energies(state.t, &state.q, &state.v).total() / e0;
    println!(
        "κGA L²/EI = 1e8, {steps} steps of {h} s ({periods} periods): E_max/E0 − 1 = {:.2e}, \
         E(end)/E0 = {final_energy:.6}, bending period {measured_period:.5} s vs \
         Euler–Bernoulli {period:.5} s (rel {:.2e}), {:.2} Newton corrections per step, \
         {refined} steps on the finite-difference tangent",
        highest - 1.0,
        (measured_period - period).abs() / period,
        iterations as f64 / steps as f64
    );
    // Stable and dissipative: never above E0; each period's peak below the previous one's.
    assert!(highest <= 1.0 + 1e-9, "energy rose to {highest} E0");
    for w in maxima[..periods].windows(2) {
        assert!(w[1] <= w[0], "period maxima must not increase: {maxima:?}");
    }
    // The bending mode is resolved (ωh ≈ 1.8e-3): ρ∞ = 0.8 barely damps it, and with
    // shear this stiff it vibrates at the Euler–Bernoulli frequency (3 Legendre modes of
    // K3 at order 2: within 0.5 %).
    assert!(final_energy > 0.99, "bending over-damped: {final_energy}");
    assert!((measured_period - period).abs() < 5e-3 * period);
}
