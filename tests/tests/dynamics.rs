//! The assembled equations of motion agree with Lagrange's equations obtained numerically
//! (central differences) from the kinetic, strain and potential energy of the same
//! truncated kinematics; and free vibration conserves energy.

use ritz::nalgebra::DVector;
use ritz::scene;
use ritz::simulator::dynamics::FlexibleLink;
use ritz::simulator::integrator::{GeneralizedAlpha, Newton, SecondOrderSystem, State};

fn link(text: &str) -> FlexibleLink {
    let scene = scene::parse(text, std::path::Path::new("test.toml")).expect("test scene parses");
    let model = &ritz_tests::built::demo_arm::MODEL;
    let variant = model
        .variant(ritz::Path::Recursive, 3)
        .expect("demo_arm has order 3");
    FlexibleLink::new(
        &scene.link(),
        Box::new(variant.kinematics),
        model.coordinates,
    )
    .expect("link builds")
}

const BEAM: &str = r#"
[beam]
length = 2.0
rho_a = 1.5
rho_i = [2e-3, 1e-3, 1e-3]
ei = [30.0, 40.0]
kga = [5e3, 5e3]
"#;

fn scene_text(motion: &str, extra_effects: &str, tail: &str) -> String {
    format!(
        "{BEAM}\n[model]\norder = 3\nmodes = 3\neffects = [\"bending_z\", \"shear\", \"rotary_inertia\"{extra_effects}]\n\
         [hub]\nradius = 0.3\nmotion = {motion}\n{tail}\n[simulation]\nduration = 1.0\nstep = 0.001\n"
    )
}

/// Lagrange's residual `d/dt ∂T/∂q̇ − ∂T/∂q + ∂(U + V)/∂q` by central differences of the
/// energies, for the elastic coordinates (and the hub angle, if it is one).
fn lagrange_residual(
    link: &FlexibleLink,
    t: f64,
    q: &DVector<f64>,
    v: &DVector<f64>,
    a: &DVector<f64>,
) -> DVector<f64> {
    let n = q.len();
    let h = 1e-4;
    let kinetic = |t: f64, q: &DVector<f64>, v: &DVector<f64>| link.energies(t, q, v).kinetic;
    // Gravity turns with the hub: the potential depends on t through θ(t).
    let potential = |q: &DVector<f64>| {
        let e = link.energies(t, q, &DVector::zeros(n));
        e.strain + e.potential
    };
    let shifted = |x: &DVector<f64>, k: usize, d: f64| {
        let mut y = x.clone();
        y[k] += d;
        y
    };
    // ∂T/∂v_i as a function of (t, q, v).
    let dt_dv = |i: usize, t: f64, q: &DVector<f64>, v: &DVector<f64>| {
        (kinetic(t, q, &shifted(v, i, h)) - kinetic(t, q, &shifted(v, i, -h))) / (2.0 * h)
    };
    let mut out = DVector::zeros(n);
    for i in 0..n {
        // d/dt ∂T/∂v_i = ∂/∂t + Σ_k (∂/∂q_k) v_k + Σ_k (∂/∂v_k) a_k, along the motion.
        let mut total = (dt_dv(i, t + h, q, v) - dt_dv(i, t - h, q, v)) / (2.0 * h);
        for k in 0..n {
            total += v[k]
                * (dt_dv(i, t, &shifted(q, k, h), v) - dt_dv(i, t, &shifted(q, k, -h), v))
                / (2.0 * h);
            total += a[k]
                * (dt_dv(i, t, q, &shifted(v, k, h)) - dt_dv(i, t, q, &shifted(v, k, -h)))
                / (2.0 * h);
        }
        let dt_dq =
            (kinetic(t, &shifted(q, i, h), v) - kinetic(t, &shifted(q, i, -h), v)) / (2.0 * h);
        let du_dq = (potential(&shifted(q, i, h)) - potential(&shifted(q, i, -h))) / (2.0 * h);
        out[i] = total - dt_dq + du_dq;
    }
    out
}

fn check(link: &mut FlexibleLink, label: &str) {
    let n = link.dimension();
    let q = DVector::from_fn(n, |i, _| 0.3 * ((i as f64) * 1.7 + 0.4).sin());
    let v = DVector::from_fn(n, |i, _| 0.8 * ((i as f64) * 0.9 + 1.1).cos());
    let a = DVector::from_fn(n, |i, _| 1.3 * ((i as f64) * 2.3 + 0.2).sin());
    let t = 0.7;
    let mut generated = DVector::zeros(n);
    link.residual(t, &q, &v, &a, &mut generated);
    let lagrange = lagrange_residual(link, t, &q, &v, &a);
    let scale = generated.amax().max(1.0);
    let difference = (&generated - &lagrange).amax();
    println!("{label}: residual scale {scale:.3e}, |Kane − Lagrange| = {difference:.3e}");
    // The difference is the error of the nested central differences (h = 1e-4) of the
    // energies: measured 4.7e-11 of the scale (spin-up with rotary inertia, payload and
    // gravity); the tolerance is 10 times that, still 2e4 ε: rounding cannot reach it.
    assert!(
        difference < 5e-10 * scale,
        "{label}: |Kane − Lagrange| = {difference:e} ≥ 5e-10 × {scale:e}: generated \
         {generated} vs Lagrange {lagrange}"
    );
}

#[test]
fn equations_agree_with_lagrange_for_a_spinning_link_with_rotary_inertia_payload_and_gravity() {
    let text = scene_text(
        "{ kind = \"spin_up\", rate = 3.0, ramp = 2.0 }",
        ", \"payload\", \"gravity\"",
        "[payload]\nmass = 0.4\ninertia = [1e-3, 2e-3, 3e-3]\n[gravity]\ng = [0.5, -1.0, -9.81]\n",
    );
    check(
        &mut link(&text),
        "spin-up, rotary inertia, payload, gravity",
    );
}

#[test]
fn equations_agree_with_lagrange_for_a_torque_driven_hub() {
    let text = scene_text(
        "{ kind = \"torque\", inertia = 0.5, profile = { kind = \"bang_bang\", amplitude = 0.3, duration = 1.0 } }",
        ", \"payload\"",
        "[payload]\nmass = 0.4\ninertia = [1e-3, 2e-3, 3e-3]\n",
    );
    let mut l = link(&text);
    assert_eq!(l.dimension(), l.elastic_coordinates() + 1);
    // The hub row has the applied torque on the right: compare the inertia part only by
    // evaluating after the bang-bang profile has ended (t > duration).
    let n = l.dimension();
    let q = DVector::from_fn(n, |i, _| 0.2 * ((i as f64) * 1.3 + 0.4).sin());
    let v = DVector::from_fn(n, |i, _| 0.5 * ((i as f64) * 0.7 + 1.1).cos());
    let a = DVector::from_fn(n, |i, _| 1.1 * ((i as f64) * 2.1 + 0.2).sin());
    let t = 1.5;
    let mut generated = DVector::zeros(n);
    l.residual(t, &q, &v, &a, &mut generated);
    let lagrange = lagrange_residual(&l, t, &q, &v, &a);
    let difference = (&generated - &lagrange).amax();
    println!(
        "torque hub: |Kane − Lagrange| = {difference:.3e} (scale {:.3e})",
        generated.amax()
    );
    // Measured 8.4e-12 of the scale (the central differences' error); 10 times that.
    let scale = generated.amax().max(1.0);
    assert!(
        difference < 1e-10 * scale,
        "|Kane − Lagrange| = {difference:e} ≥ 1e-10 × {scale:e}"
    );
}

#[test]
fn free_vibration_conserves_energy_without_numerical_dissipation() {
    let text = scene_text(
        "{ kind = \"fixed\" }",
        "",
        "[initial]\ntip_rotation = 0.02\n",
    );
    let mut l = link(&text);
    let (q0, v0) = l.initial_state();
    let mut state = State::new(0.0, q0, v0, &mut l).expect("consistent start");
    let integrator = GeneralizedAlpha::new(1.0).expect("rho_inf = 1");
    let e0 = l.energies(0.0, &state.q, &state.v).total();
    let mut worst: f64 = 0.0;
    for _ in 0..400 {
        integrator
            .step(&mut l, &mut state, 2e-3, &Newton::default())
            .expect("step converges");
        let e = l.energies(state.t, &state.q, &state.v).total();
        worst = worst.max((e - e0).abs() / e0);
    }
    println!("energy drift over 400 steps: {worst:.3e} (E0 = {e0:.4e} J)");
    assert!(worst < 1e-6);
}

/// The generated iteration matrix against central differences of the residual
/// (`finite_difference_iteration_matrix`): `∂r/∂a = M` agrees to difference accuracy, and
/// the full matrix at a step's coefficients differs only by the left-out terms, which
/// are `O(c_v)` and `O(c_q)` (a few per cent of `‖S‖` at most at `h = 1e-3`).
fn check_tangent(link: &mut FlexibleLink, label: &str) {
    use ritz::nalgebra::DMatrix;
    use ritz::simulator::integrator::finite_difference_iteration_matrix;
    let n = link.dimension();
    let q = DVector::from_fn(n, |i, _| 0.2 * ((i as f64) * 1.3 + 0.4).sin());
    let v = DVector::from_fn(n, |i, _| 0.5 * ((i as f64) * 0.7 + 1.1).cos());
    let a = DVector::from_fn(n, |i, _| 1.1 * ((i as f64) * 2.1 + 0.2).sin());
    let t = 0.7;
    let mass = link.mass_matrix(t, &q, &v);
    let mut reference = DMatrix::zeros(n, n);
    finite_difference_iteration_matrix(link, t, &q, &v, &a, 0.0, 0.0, &mut reference);
    let mass_error = (&mass - &reference).amax() / reference.amax();
    let asymmetry = (&mass - mass.transpose()).amax() / mass.amax();
    println!("{label}: |M − M_fd| / |M| = {mass_error:.2e}, asymmetry {asymmetry:.2e}");
    assert!(
        mass_error < 1e-7,
        "{label}: mass matrix {mass} vs {reference}"
    );
    assert!(asymmetry < 1e-12, "{label}: M is not symmetric");
    assert!(
        mass.clone().cholesky().is_some(),
        "{label}: M not positive definite"
    );

    let (cq, cv) = GeneralizedAlpha::new(0.9).unwrap().coefficients(1e-3);
    let mut generated = DMatrix::zeros(n, n);
    link.generated_iteration_matrix(t, &q, &v, &a, cq, cv, &mut generated);
    finite_difference_iteration_matrix(link, t, &q, &v, &a, cq, cv, &mut reference);
    let error = (&generated - &reference).amax() / reference.amax();
    // Newton's contraction rate on the generated matrix: the spectral radius of
    // I − S⁻¹ S_fd, bounded by its largest singular value.
    let rate = (DMatrix::identity(n, n) - generated.clone().lu().solve(&reference).unwrap())
        .singular_values()
        .max();
    println!("{label}: |S − S_fd| / |S| = {error:.2e}, contraction ≤ {rate:.2e}");
    assert!(error < 2e-2, "{label}: iteration matrix too far from S_fd");
    assert!(rate < 0.1, "{label}: Newton would contract at {rate}");
}

#[test]
fn generated_iteration_matrix_matches_finite_differences() {
    let spinning = scene_text(
        "{ kind = \"spin_up\", rate = 3.0, ramp = 2.0 }",
        ", \"payload\", \"gravity\"",
        "[payload]\nmass = 0.4\ninertia = [1e-3, 2e-3, 3e-3]\n[gravity]\ng = [0.5, -1.0, -9.81]\n",
    );
    check_tangent(&mut link(&spinning), "spin-up");
    let torque = scene_text(
        "{ kind = \"torque\", inertia = 0.5, profile = { kind = \"bang_bang\", amplitude = 0.3, duration = 1.0 } }",
        ", \"payload\", \"gravity\"",
        "[payload]\nmass = 0.4\ninertia = [1e-3, 2e-3, 3e-3]\n[gravity]\ng = [0.5, -1.0, -9.81]\n",
    );
    check_tangent(&mut link(&torque), "torque-driven hub");
}

/// Newton on the generated matrix converges to the same steps as Newton on the
/// finite-difference matrix (the solution does not depend on the tangent, only the path
/// to it).
#[test]
fn runs_on_the_generated_and_the_finite_difference_tangent_agree() {
    struct FiniteDifference<'a>(&'a mut FlexibleLink);
    impl SecondOrderSystem for FiniteDifference<'_> {
        fn dimension(&self) -> usize {
            self.0.dimension()
        }
        fn residual(
            &mut self,
            t: f64,
            q: &DVector<f64>,
            v: &DVector<f64>,
            a: &DVector<f64>,
            out: &mut DVector<f64>,
        ) {
            self.0.residual(t, q, v, a, out);
        }
    }
    let text = scene_text(
        "{ kind = \"torque\", inertia = 0.5, profile = { kind = \"bang_bang\", amplitude = 0.3, duration = 0.2 } }",
        ", \"gravity\"",
        "[gravity]\ng = [0.0, 0.0, -9.81]\n",
    );
    let mut generated = link(&text);
    let mut reference = link(&text);
    let (q0, v0) = generated.initial_state();
    let integrator = GeneralizedAlpha::new(0.8).unwrap();
    let mut a = State::new(0.0, q0.clone(), v0.clone(), &mut generated).unwrap();
    let mut fd = FiniteDifference(&mut reference);
    let mut b = State::new(0.0, q0, v0, &mut fd).unwrap();
    let (mut iterations_generated, mut iterations_fd) = (0, 0);
    for _ in 0..300 {
        let ra = integrator
            .step(&mut generated, &mut a, 1e-3, &Newton::default())
            .unwrap();
        let rb = integrator
            .step(&mut fd, &mut b, 1e-3, &Newton::default())
            .unwrap();
        iterations_generated += ra.iterations;
        iterations_fd += rb.iterations;
    }
    let difference = (&a.q - &b.q).amax() / b.q.amax();
    println!(
        "300 steps: |q − q_fd| / |q| = {difference:.2e}; Newton corrections {iterations_generated} \
         (generated) vs {iterations_fd} (finite differences)"
    );
    assert!(difference < 1e-8);
}
