//! Static equilibrium (`ritz::simulator::statics`) against independent references: the
//! cantilever elastica under a dead tip load, by shooting on its ODE with RK4 (no ritz
//! kinematics), and the tangent `K_eff` against central differences of the residual.

use ritz::nalgebra::DVector;
use ritz::scene;
use ritz::simulator::dynamics::FlexibleLink;
use ritz::simulator::statics::{self, StaticSettings};

/// A planar cantilever (`bending_z`, Legendre) at `order` with `modes`, under the dead tip
/// force `P` along `e2` with `PL²/EI = alpha`, on the generic evaluator (the uncompiled
/// path, Gauss points with the exact polarised tangent).
fn cantilever(alpha: f64, order: usize, modes: usize) -> FlexibleLink {
    let text = format!(
        "[beam]\nlength = 1.0\nrho_a = 1.0\nei = [1.0, 1.0]\n\
         [model]\norder = {order}\nmodes = {modes}\neffects = [\"bending_z\"]\n\
         [hub]\nmotion = {{ kind = \"fixed\" }}\n\
         [load]\nforce = [0.0, {alpha}, 0.0]\n\
         [simulation]\nduration = 1.0\nstep = 0.1\n"
    );
    let scene = scene::parse(&text, std::path::Path::new("elastica.toml")).expect("parses");
    let coordinates = ritz_codegen::series::runtime_coordinates(&scene.model.field_specs());
    let kinematics =
        ritz::reference::generic::GenericKinematics::new(&coordinates, order).expect("order");
    let link = statics::static_link(&scene.link()).expect("a static problem");
    FlexibleLink::new(&link, Box::new(kinematics), &coordinates).expect("builds")
}

/// One shot of a planar elastica `θ'' = curvature_rate(θ)` from the clamp, `θ(0) = 0`,
/// `θ'(0) = slope`, by RK4 on 4000 steps of arc length (over `L`): `(θ, θ', x, y)` at the
/// tip.
fn elastica_shot(slope: f64, curvature_rate: impl Fn(f64) -> f64) -> [f64; 4] {
    let f = |s: [f64; 4]| [s[1], curvature_rate(s[0]), s[0].cos(), s[0].sin()];
    let mut s = [0.0, slope, 0.0, 0.0];
    let steps = 4000;
    let h = 1.0 / steps as f64;
    let add = |a: [f64; 4], b: [f64; 4], c: f64| std::array::from_fn(|i| a[i] + c * b[i]);
    for _ in 0..steps {
        let k1 = f(s);
        let k2 = f(add(s, k1, 0.5 * h));
        let k3 = f(add(s, k2, 0.5 * h));
        let k4 = f(add(s, k3, h));
        s = std::array::from_fn(|i| s[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]));
    }
    s
}

/// The elastica `θ'' = −α cos θ`, `θ(0) = 0`, `θ'(1) = 0` (arc length over `L`), by
/// shooting on `θ'(0)` with RK4 on 4000 steps, continued in `α` from 0 (secant
/// iterations at each of 20 increments, from the last slope): the tip `(x, y)` and
/// rotation `θ(1)`.
fn elastica(alpha: f64) -> (f64, f64, f64) {
    let integrate =
        |alpha: f64, slope: f64| -> [f64; 4] { elastica_shot(slope, |theta| -alpha * theta.cos()) };
    let mut slope = 0.0;
    for k in 1..=20 {
        let a = alpha * k as f64 / 20.0;
        let (mut x0, mut x1) = (slope, slope + 0.05 * alpha / 20.0 + 1e-3);
        let (mut f0, mut f1) = (integrate(a, x0)[1], integrate(a, x1)[1]);
        for _ in 0..60 {
            if f1 == f0 || f1.abs() < 1e-15 {
                break;
            }
            let x2 = x1 - f1 * (x1 - x0) / (f1 - f0);
            (x0, f0) = (x1, f1);
            x1 = x2;
            f1 = integrate(a, x1)[1];
        }
        slope = x1;
    }
    let s = integrate(alpha, slope);
    (s[2], s[3], s[0])
}

/// The equilibrium of `link` with Newton's tolerance at 1e-12.
fn tight_equilibrium(link: &mut FlexibleLink) -> statics::Equilibrium {
    let settings = StaticSettings {
        tolerance: 1e-12,
        ..StaticSettings::default()
    };
    statics::equilibrium(link, &settings).expect("converges")
}

/// ritz's tip `(x, y)` (over `L`, `x = 1 + u1`) and rotation at the equilibrium.
fn ritz_tip(link: &mut FlexibleLink) -> (f64, f64, f64, usize) {
    let solution = tight_equilibrium(link);
    let pose = link.tip_pose(solution.q.as_slice());
    let r = pose.rotation;
    (
        1.0 + pose.displacement.x,
        pose.displacement.y,
        r[(1, 0)].atan2(r[(0, 0)]),
        solution.iterations,
    )
}

#[test]
fn the_shooting_reference_matches_the_published_elastica() {
    // Bisshopp & Drucker (1945), PL²/EI = 1: tip deflection 0.30172 L, horizontal
    // shortening 0.05643 L (printed to five digits).
    let (x, y, _) = elastica(1.0);
    println!("elastica α = 1: x = {x:.8}, y = {y:.8}");
    assert!((y - 0.30172).abs() < 1e-5, "{y}");
    assert!((1.0 - x - 0.05643).abs() < 1e-5, "{x}");
}

#[test]
fn a_dead_tip_load_bends_the_cantilever_into_the_elastica() {
    // Bounds about 10× the errors measured (1.3e-8, 1.05e-7 and 5.1e-11).
    for (alpha, order, modes, bound) in [
        (1.0, 8, 6, 1.5e-7),
        (3.0, 10, 8, 1e-6),
        (10.0, 16, 10, 5e-10),
    ] {
        let (x, y, theta) = elastica(alpha);
        let mut link = cantilever(alpha, order, modes);
        let (rx, ry, rtheta, iterations) = ritz_tip(&mut link);
        let error = (rx - x)
            .abs()
            .max((ry - y).abs())
            .max((rtheta - theta).abs());
        println!(
            "α = {alpha}, order {order}, {modes} modes: tip ({rx:.9}, {ry:.9}), θ {rtheta:.9}; \
             reference ({x:.9}, {y:.9}), θ {theta:.9}; error {error:.2e}; {iterations} iterations"
        );
        assert!(error < bound, "α = {alpha}: error {error:e}");
    }
}

/// `K_eff` at `q` against central differences of the static residual (step 1e-5), the
/// largest difference relative to `K_eff`'s largest entry.
fn tangent_error(link: &mut FlexibleLink, q: &DVector<f64>) -> f64 {
    let n = q.len();
    let tangent = link.static_tangent(q);
    let h = 1e-5;
    let mut worst: f64 = 0.0;
    for j in 0..n {
        let (mut plus, mut minus) = (q.clone(), q.clone());
        plus[j] += h;
        minus[j] -= h;
        let (mut rp, mut rm) = (DVector::zeros(n), DVector::zeros(n));
        link.static_residual(&plus, &mut rp);
        link.static_residual(&minus, &mut rm);
        let column = (rp - rm) / (2.0 * h);
        worst = worst.max((column - tangent.column(j)).amax() / tangent.amax());
    }
    worst
}

#[test]
fn the_static_tangent_is_the_derivative_of_the_static_residual() {
    let mut link = cantilever(3.0, 4, 4);
    let solution = statics::equilibrium(&mut link, &StaticSettings::default()).expect("converges");
    let q = solution.q;
    let worst = tangent_error(&mut link, &q);
    println!("K_eff against central differences: {worst:.2e}");
    // Measured 1.6e-11 (the differences' truncation and round-off).
    assert!(worst < 2e-10, "{worst:e}");
}

/// A torque-driven hub held by the static holding torque stays at rest: the tip load's
/// moment about the hub axis enters the hub's equation (`Q_θ`), so the torque
/// `ritz static` reports balances it in the dynamics too.
#[test]
fn the_holding_torque_holds_a_torque_driven_hub_at_rest() {
    let text = "[beam]\nlength = 2.0\nrho_a = 1.0\nei = [1.0, 3.0]\n\
         [model]\norder = 4\nmodes = 3\neffects = [\"bending_z\"]\n\
         [hub]\nradius = 0.25\nmotion = { kind = \"torque\", inertia = 2.0, profile = { kind = \"constant\", amplitude = 0.0 } }\n\
         [load]\nforce = [0.0, 1.5, 0.0]\nmoment = [0.0, 0.0, 0.2]\n\
         [simulation]\nduration = 0.5\nstep = 0.001\n";
    let scene = scene::parse(text, std::path::Path::new("held.toml")).expect("parses");
    let coordinates = ritz_codegen::series::runtime_coordinates(&scene.model.field_specs());
    let kinematics = || {
        Box::new(ritz::reference::generic::GenericKinematics::new(&coordinates, 4).expect("order"))
    };
    let problem = statics::static_link(&scene.link()).expect("a static problem");
    let mut held = FlexibleLink::new(&problem, kinematics(), &coordinates).expect("builds");
    let solution = statics::equilibrium(&mut held, &StaticSettings::default()).expect("converges");
    let zero = DVector::zeros(solution.q.len());
    let torque = held.observe(0.0, &solution.q, &zero, &zero).hub_torque;
    let mut link = scene.link();
    link.hub = ritz::simulator::HubDrive::Torque {
        inertia: 2.0,
        profile: ritz::simulator::TorqueProfile::Constant { amplitude: torque },
    };
    link.initial = ritz::simulator::InitialShape::Coordinates(solution.q.iter().copied().collect());
    let mut dynamic = FlexibleLink::new(&link, kinematics(), &coordinates).expect("builds");
    let run = ritz::simulator::driver::simulate(&mut dynamic, &scene.integration(), 0.5, |_| {})
        .expect("runs");
    let drift = run
        .samples
        .iter()
        .map(|s| s.observables.hub_angle.abs())
        .fold(0.0, f64::max);
    // Without the load's moment in the hub's equation it turns by 0.15 rad (measured).
    println!("holding torque {torque:.6}; largest hub angle over 0.5 s {drift:.2e}");
    assert!(torque.abs() > 1.0, "{torque}");
    // Measured 5.3e-17: round-off.
    assert!(drift < 5e-16, "{drift:e}");
}

/// The static link of a scene `text` on the generic evaluator at its order.
fn static_problem(text: &str) -> FlexibleLink {
    let scene = scene::parse(text, std::path::Path::new("static.toml")).expect("parses");
    let coordinates = ritz_codegen::series::runtime_coordinates(&scene.model.field_specs());
    let kinematics =
        ritz::reference::generic::GenericKinematics::new(&coordinates, scene.model.order)
            .expect("order");
    let link = statics::static_link(&scene.link()).expect("a static problem");
    FlexibleLink::new(&link, Box::new(kinematics), &coordinates).expect("builds")
}

#[test]
fn a_tip_moment_rolls_the_cantilever_up_to_a_half_and_a_full_circle() {
    // M = κ EI bends the beam into an arc of curvature κ: the tip at
    // (sin κL / κ, (1 − cos κL)/κ), rotated by κL. One constant curvature mode; the
    // series to order 30 (its tail at 2π: (2π)³¹/31! ≈ 2e-9).
    // Measured 1.6e-15 (half) and 2.0e-8 (full: the series' truncation at order 30).
    for (turn, bound) in [(0.5, 1e-14), (1.0, 2e-7)] {
        let kappa = std::f64::consts::TAU * turn;
        let text = format!(
            "[beam]\nlength = 1.0\nrho_a = 1.0\nei = [2.0, 2.0]\n\
             [model]\norder = 30\nmodes = 1\neffects = [\"bending_z\"]\n\
             [load]\nmoment = [0.0, 0.0, {}]\n\
             [simulation]\nduration = 1.0\nstep = 0.1\n",
            2.0 * kappa
        );
        let mut link = static_problem(&text);
        let solution =
            statics::equilibrium(&mut link, &StaticSettings::default()).expect("converges");
        let pose = link.tip_pose(solution.q.as_slice());
        let (x, y) = (1.0 + pose.displacement.x, pose.displacement.y);
        let (ex, ey) = (kappa.sin() / kappa, (1.0 - kappa.cos()) / kappa);
        let r = pose.rotation;
        let rotation_error = (r - ritz::nalgebra::Rotation3::from_axis_angle(
            &ritz::nalgebra::Vector3::z_axis(),
            kappa,
        )
        .into_inner())
        .amax();
        let error = (x - ex).abs().max((y - ey).abs()).max(rotation_error);
        println!(
            "κL = {kappa:.6}: tip ({x:.3e}, {y:.12}) against ({ex:.3e}, {ey:.12}); error {error:.2e}; {} iterations, {} load steps",
            solution.iterations, solution.load_steps
        );
        assert!(error < bound, "κL = {kappa}: {error:e}");
    }
}

/// The cantilever under a follower tip force normal to the tip section, `PL²/EI = α`:
/// `θ'' = −α cos(θ − θ(1))`, `θ(0) = 0`, `θ'(1) = 0`, by RK4 shooting on
/// `(θ'(0), θ(1))` (Newton with a difference Jacobian, continued in `α`).
fn follower_elastica(alpha: f64) -> (f64, f64, f64) {
    let integrate = |alpha: f64, slope: f64, phase: f64| -> [f64; 4] {
        elastica_shot(slope, |theta| -alpha * (theta - phase).cos())
    };
    let residual = |alpha: f64, x: [f64; 2]| {
        let s = integrate(alpha, x[0], x[1]);
        [s[1], s[0] - x[1]]
    };
    let mut x = [0.0, 0.0];
    for k in 1..=20 {
        let a = alpha * k as f64 / 20.0;
        for _ in 0..30 {
            let r = residual(a, x);
            if r[0].abs().max(r[1].abs()) < 1e-14 {
                break;
            }
            let h = 1e-7;
            let column = |i: usize| {
                let mut p = x;
                p[i] += h;
                let rp = residual(a, p);
                [(rp[0] - r[0]) / h, (rp[1] - r[1]) / h]
            };
            let (c0, c1) = (column(0), column(1));
            let det = c0[0] * c1[1] - c1[0] * c0[1];
            x[0] -= (r[0] * c1[1] - c1[0] * r[1]) / det;
            x[1] -= (c0[0] * r[1] - r[0] * c0[1]) / det;
        }
    }
    let s = integrate(alpha, x[0], x[1]);
    (s[2], s[3], s[0])
}

#[test]
fn a_follower_tip_force_bends_the_cantilever_by_its_own_elastica() {
    let alpha = 2.0;
    let (x, y, theta) = follower_elastica(alpha);
    let text = format!(
        "[beam]\nlength = 1.0\nrho_a = 1.0\nei = [1.0, 1.0]\n\
         [model]\norder = 12\nmodes = 8\neffects = [\"bending_z\"]\n\
         [load]\nforce = [0.0, {alpha}, 0.0]\nfollower = true\n\
         [simulation]\nduration = 1.0\nstep = 0.1\n"
    );
    let mut link = static_problem(&text);
    let solution = tight_equilibrium(&mut link);
    let pose = link.tip_pose(solution.q.as_slice());
    let r = pose.rotation;
    let (rx, ry, rtheta) = (
        1.0 + pose.displacement.x,
        pose.displacement.y,
        r[(1, 0)].atan2(r[(0, 0)]),
    );
    let error = (rx - x)
        .abs()
        .max((ry - y).abs())
        .max((rtheta - theta).abs());
    println!(
        "follower α = {alpha}: tip ({rx:.9}, {ry:.9}), θ {rtheta:.9}; reference ({x:.9}, {y:.9}), θ {theta:.9}; error {error:.2e}; {} iterations",
        solution.iterations
    );
    // Measured 4.7e-10.
    assert!(error < 5e-9, "{error:e}");
}

/// The geometrically exact (Kirchhoff) cantilever under a dead tip force `f` (unit
/// length), by shooting: `R' = R K̃`, `p' = R e1`, the moment `m' = −(R e1) × f` (global
/// components; the internal force is `f` everywhere), `K = C⁻¹ Rᵀ m` with
/// `C = diag(GJ, EI2, EI3)`; the unknown `m(0)` by Newton (difference Jacobian) so that
/// `m(1) = 0`, continued in the load; RK4 on 2000 steps. No ritz kinematics. Returns
/// the tip position and rotation.
fn kirchhoff_cantilever(
    f: ritz::nalgebra::Vector3<f64>,
    c: ritz::nalgebra::Vector3<f64>,
) -> (ritz::nalgebra::Vector3<f64>, ritz::nalgebra::Matrix3<f64>) {
    use ritz::nalgebra::{Matrix3, Vector3};
    type State = (Matrix3<f64>, Vector3<f64>, Vector3<f64>);
    let rate = |s: &State, f: &Vector3<f64>| -> State {
        let (r, _, m) = s;
        let k = (r.transpose() * m).component_div(&c);
        (
            r * k.cross_matrix(),
            r.column(0).into_owned(),
            -r.column(0).cross(f),
        )
    };
    let shoot = |m0: Vector3<f64>, f: &Vector3<f64>| -> State {
        let mut s: State = (Matrix3::identity(), Vector3::zeros(), m0);
        let steps = 2000;
        let h = 1.0 / steps as f64;
        let add = |s: &State, d: &State, c: f64| -> State {
            (s.0 + d.0 * c, s.1 + d.1 * c, s.2 + d.2 * c)
        };
        for _ in 0..steps {
            let k1 = rate(&s, f);
            let k2 = rate(&add(&s, &k1, 0.5 * h), f);
            let k3 = rate(&add(&s, &k2, 0.5 * h), f);
            let k4 = rate(&add(&s, &k3, h), f);
            s = (
                s.0 + (k1.0 + k2.0 * 2.0 + k3.0 * 2.0 + k4.0) * (h / 6.0),
                s.1 + (k1.1 + k2.1 * 2.0 + k3.1 * 2.0 + k4.1) * (h / 6.0),
                s.2 + (k1.2 + k2.2 * 2.0 + k3.2 * 2.0 + k4.2) * (h / 6.0),
            );
        }
        s
    };
    // The linear guess: m(0) = e1 × f (the moment of the tip force about the root).
    let mut m0 = Vector3::x().cross(&f) * (1.0 / 20.0);
    for k in 1..=20 {
        let load = f * (k as f64 / 20.0);
        for _ in 0..30 {
            let r = shoot(m0, &load).2;
            if r.amax() < 1e-13 {
                break;
            }
            let h = 1e-7;
            let mut jacobian = Matrix3::zeros();
            for i in 0..3 {
                let mut p = m0;
                p[i] += h;
                jacobian.set_column(i, &((shoot(p, &load).2 - r) / h));
            }
            m0 -= jacobian.lu().solve(&r).expect("regular");
        }
    }
    let s = shoot(m0, &f);
    (s.1, s.0)
}

#[test]
fn an_oblique_tip_load_bends_in_two_planes_and_twists() {
    // A dead tip force with components along e2 and e3 on a beam with unequal bending
    // stiffnesses: the two bendings couple to twist at second order and beyond.
    use ritz::nalgebra::Vector3;
    let force = Vector3::new(0.3, 1.2, 0.9);
    let stiffness = Vector3::new(0.8, 1.0, 2.0); // GJ, EI2, EI3
    let (position, rotation) = kirchhoff_cantilever(force, stiffness);
    let text = format!(
        "[beam]\nlength = 1.0\nrho_a = 1.0\nrho_i = [2e-3, 1e-3, 1e-3]\nei = [{}, {}]\ngj = {}\n\
         [model]\norder = 12\nmodes = 6\neffects = [\"torsion\", \"bending_y\", \"bending_z\", \"rotary_inertia\"]\n\
         [load]\nforce = [{}, {}, {}]\n\
         [simulation]\nduration = 1.0\nstep = 0.1\n",
        stiffness.y, stiffness.z, stiffness.x, force.x, force.y, force.z
    );
    let mut link = static_problem(&text);
    let solution = tight_equilibrium(&mut link);
    let pose = link.tip_pose(solution.q.as_slice());
    let tip = Vector3::x() + pose.displacement;
    let error = (tip - position)
        .amax()
        .max((pose.rotation - rotation).amax());
    let twist = solution.q.rows(0, 6).amax();
    println!(
        "oblique load: tip {:.9?} against {:.9?}; error {error:.2e}; largest twist coordinate {twist:.3e}; {} iterations",
        tip.as_slice(),
        position.as_slice(),
        solution.iterations
    );
    assert!(twist > 1e-3, "the bendings couple to twist: {twist:e}");
    // Measured 1.1e-10.
    assert!(error < 1.2e-9, "{error:e}");
}

/// The static response to a small extra tip force `δF e2` at a loaded equilibrium is
/// `K_eff⁻¹ B δF` to `O(δF²)`, `B_i = L u_{,i}(1)·e2` (the dead force's generalised force
/// per newton): halving `δF` quarters the difference.
#[test]
fn the_response_to_a_small_extra_load_is_the_linearised_one() {
    let settings = StaticSettings {
        tolerance: 1e-13,
        ..StaticSettings::default()
    };
    let equilibrium = |alpha: f64| {
        let mut link = cantilever(alpha, 6, 4);
        let q = statics::equilibrium(&mut link, &settings)
            .expect("converges")
            .q;
        (link, q)
    };
    let (mut link, q) = equilibrium(3.0);
    let tangent = link.static_tangent(&q);
    let columns = link.tip_displacement_columns(q.as_slice());
    let b = DVector::from_iterator(columns.len(), columns.iter().map(|c| c.y));
    let linear = tangent.lu().solve(&b).expect("K_eff regular");
    let mut differences = Vec::new();
    for delta in [1e-2, 5e-3, 2.5e-3] {
        let (_, shifted) = equilibrium(3.0 + delta);
        let difference = (&shifted - &q - &linear * delta).amax();
        differences.push(difference);
    }
    let ratios = [
        differences[0] / differences[1],
        differences[1] / differences[2],
    ];
    println!("δF = 1e-2, 5e-3, 2.5e-3: differences {differences:?}; ratios {ratios:?}");
    for r in ratios {
        // Measured 3.9964 and 3.9982.
        assert!((r - 4.0).abs() < 0.02, "{ratios:?}");
    }
}

/// The elastica at `PL²/EI = 3` by order (8 modes) and by modes (order 12): the series'
/// and the trial functions' convergence, each printed as a table for VALIDATION.md.
#[test]
fn the_elastica_converges_in_order_and_in_modes() {
    let (x, y, theta) = elastica(3.0);
    let error = |order: usize, modes: usize| {
        let mut link = cantilever(3.0, order, modes);
        let (rx, ry, rtheta, _) = ritz_tip(&mut link);
        (rx - x)
            .abs()
            .max((ry - y).abs())
            .max((rtheta - theta).abs())
    };
    let by_order: Vec<(usize, f64)> = [2, 4, 6, 8, 10, 12]
        .into_iter()
        .map(|m| (m, error(m, 8)))
        .collect();
    let by_modes: Vec<(usize, f64)> = [2, 4, 6, 8, 10]
        .into_iter()
        .map(|p| (p, error(12, p)))
        .collect();
    println!("by order (8 modes): {by_order:?}");
    println!("by modes (order 12): {by_modes:?}");
    // Measured: by order 0.67, 2.3e-2, 6.9e-4, 1.1e-5, 1.05e-7, 7.2e-10 (each step ≥ 29×);
    // by modes 3.7e-3, 5.0e-6, 1.1e-8, 7.2e-10, 7.2e-10 (the order-12 floor).
    for w in by_order.windows(2) {
        assert!(w[1].1 < 0.1 * w[0].1, "{by_order:?}");
    }
    for w in by_modes.windows(2) {
        assert!(w[1].1 < 0.125 * w[0].1 || w[1].1 < 1e-9, "{by_modes:?}");
    }
}

/// `K_eff` against central differences where every station's second derivatives count:
/// a turning hub, gravity along its axis, a payload and a follower tip load, out of plane
/// too, at order 4 on the generic evaluator (the Gauss-point exact tangent, shared
/// between stations).
#[test]
fn the_static_tangent_of_a_turning_loaded_link_is_the_derivative_of_its_residual() {
    let text = "[beam]\nlength = 1.2\nrho_a = 0.8\nrho_i = [2e-3, 1e-3, 1e-3]\nei = [1.0, 1.5]\ngj = 0.9\n\
         [model]\norder = 4\nmodes = 3\neffects = [\"torsion\", \"bending_y\", \"bending_z\", \"rotary_inertia\", \"payload\", \"gravity\"]\n\
         [hub]\nradius = 0.2\nmotion = { kind = \"constant_rate\", rate = 1.5 }\n\
         [payload]\nmass = 0.3\ninertia = [1e-3, 2e-3, 2e-3]\n\
         [gravity]\ng = [0.0, 0.0, -9.81]\n\
         [load]\nforce = [0.1, 0.4, 0.3]\nmoment = [0.05, 0.0, 0.1]\nfollower = true\n\
         [simulation]\nduration = 1.0\nstep = 0.1\n";
    let mut link = static_problem(text);
    let q = statics::equilibrium(&mut link, &StaticSettings::default())
        .expect("converges")
        .q;
    let worst = tangent_error(&mut link, &q);
    println!("turning, loaded: K_eff against central differences {worst:.2e}");
    assert!(worst < 2e-10, "{worst:e}");
}
