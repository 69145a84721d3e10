//! The generated projected equations against the Gauss-point assembly (the reference,
//! which samples the generated kinematics), at random states with `∫|K| ≤ 1` rad and
//! random base motions; and their exact tangent against central differences.
//!
//! - every shipped scene's model (planar base class), and `demo_arm` at order 2 with
//!   rotary inertia, payload, gravity, a torque-driven hub and tip loads;
//! - `general_base_fixture` (the general class) under random 3-D base motion.

use rand::RngExt;
use rand::rngs::ChaCha8Rng;
use ritz::nalgebra::{DMatrix, DVector, Vector3};
use ritz::scene::{self, Scene};
use ritz::simulator::dynamics::{Assembly, FlexibleLink};
use ritz::simulator::integrator::{SecondOrderSystem, finite_difference_iteration_matrix};
use ritz::simulator::motion::BaseMotion;
use ritz::simulator::{LoadProfile, TipLoad};
use ritz::{Coordinate, Kinematics};

fn scenes_dir() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenes")
}

/// Every shipped scene with its compiled kinematics and coordinates.
fn shipped() -> Vec<(
    String,
    Scene,
    &'static (dyn Kinematics + Sync),
    &'static [Coordinate],
)> {
    let mut out = Vec::new();
    for compiled in &ritz_scenes::COMPILED {
        for name in compiled.scenes {
            // Chain scenes are tested in chain.rs.
            let scene::SceneFile::Link(scene) =
                scene::load_any(&scenes_dir().join(name)).expect("shipped scene loads")
            else {
                continue;
            };
            let variant = compiled
                .model
                .variant(ritz::Path::Recursive, scene.model.order)
                .expect("the scene's order is compiled");
            out.push((
                name.to_string(),
                scene,
                variant.kinematics,
                compiled.model.coordinates,
            ));
        }
    }
    out
}

fn pair(
    link: &ritz::simulator::Link,
    kinematics: &'static (dyn Kinematics + Sync),
    coordinates: &[Coordinate],
) -> (FlexibleLink, FlexibleLink) {
    let projected = FlexibleLink::new(link, Box::new(kinematics), coordinates).expect("builds");
    let mut gauss = FlexibleLink::new(link, Box::new(kinematics), coordinates).expect("builds");
    gauss.use_gauss_points();
    (projected, gauss)
}

fn uniform(rng: &mut ChaCha8Rng, n: usize, scale: f64) -> Vec<f64> {
    (0..n)
        .map(|_| scale * rng.random_range(-1.0..1.0))
        .collect()
}

/// A state with `∫|K| ≤ 1` rad, rates and accelerations of order one.
fn random_state(rng: &mut ChaCha8Rng, coordinates: &[Coordinate]) -> [Vec<f64>; 3] {
    let amplitude = rng.random_range(0.0..1.0);
    let q = ritz_tests::scaled(&ritz_tests::random_direction(rng, coordinates), amplitude);
    let n = coordinates.len();
    [q, uniform(rng, n, 1.0), uniform(rng, n, 10.0)]
}

fn random_vector(rng: &mut ChaCha8Rng, scale: f64) -> Vector3<f64> {
    Vector3::from_iterator(uniform(rng, 3, scale))
}

/// A base motion: about `e3` only (`planar`), or any.
fn random_base(rng: &mut ChaCha8Rng, planar: bool) -> BaseMotion {
    let mut omega = random_vector(rng, 3.0);
    let mut alpha = random_vector(rng, 10.0);
    if planar {
        omega.x = 0.0;
        omega.y = 0.0;
        alpha.x = 0.0;
        alpha.y = 0.0;
    }
    BaseMotion {
        omega,
        alpha,
        origin_acceleration: random_vector(rng, 5.0),
        gravity: random_vector(rng, 9.81),
    }
}

fn norm_inf(x: &[f64]) -> f64 {
    x.iter().fold(0.0, |m, v| m.max(v.abs()))
}

/// The largest difference of the two assemblies' inertia forces, hub rows and energies
/// over `cases` random states and base motions, relative to the scale of the forces:
/// the largest of the terms of the reference taken one kind at a time (accelerations,
/// rates, base motion).
fn worst_difference(
    projected: &FlexibleLink,
    gauss: &FlexibleLink,
    coordinates: &[Coordinate],
    planar: bool,
    seed: u64,
    cases: usize,
) -> f64 {
    let mut rng = ritz_tests::rng(seed);
    let n = coordinates.len();
    let zero = vec![0.0; n];
    let rest = BaseMotion {
        omega: Vector3::zeros(),
        alpha: Vector3::zeros(),
        origin_acceleration: Vector3::zeros(),
        gravity: Vector3::zeros(),
    };
    let mut worst = 0.0f64;
    for _ in 0..cases {
        let [q, v, a] = random_state(&mut rng, coordinates);
        let base = random_base(&mut rng, planar);
        let (f_p, hub_p, e_p) = projected.inertia_under(&base, &q, &v, &a);
        let (f_g, hub_g, e_g) = gauss.inertia_under(&base, &q, &v, &a);
        let scale = [
            gauss.inertia_under(&rest, &q, &zero, &a),
            gauss.inertia_under(&rest, &q, &v, &zero),
            gauss.inertia_under(&base, &q, &zero, &zero),
        ]
        .iter()
        .map(|(f, hub, _)| norm_inf(f.as_slice()).max(hub.abs()))
        .fold(0.0, f64::max);
        let difference = norm_inf((&f_p - &f_g).as_slice()).max((hub_p - hub_g).abs());
        worst = worst.max(difference / scale);
        let energy_scale = e_g.kinetic.abs() + e_g.potential.abs() + e_g.strain.abs();
        let energy_difference = (e_p.kinetic - e_g.kinetic).abs()
            + (e_p.potential - e_g.potential).abs()
            + (e_p.strain - e_g.strain).abs();
        worst = worst.max(energy_difference / energy_scale);
    }
    worst
}

#[test]
fn shipped_scene_models_agree_with_the_gauss_point_assembly() {
    let mut projected_scenes = 0;
    for (name, scene, kinematics, coordinates) in shipped() {
        let (projected, gauss) = pair(&scene.link(), kinematics, coordinates);
        if projected.assembly() != Assembly::Projected {
            eprintln!("{name}: Gauss points (above the projection limit)");
            continue;
        }
        projected_scenes += 1;
        let worst = worst_difference(&projected, &gauss, coordinates, true, 11, 40);
        eprintln!("{name}: worst relative difference {worst:.2e}");
        assert!(worst <= 1e-14, "{name}: {worst:e}");
    }
    assert!(
        projected_scenes >= 4,
        "{projected_scenes} scenes on the projected path"
    );
}

/// The fused assembly (stations tabulated once, order ≤ 2) against the Gauss-point
/// reference: every shipped scene, `demo_arm` at order 2 under both hubs, and the general
/// class at order 2 under random 3-D base motion; and its exact tangent against the
/// projected tangent where both exist.
#[test]
fn the_fused_assembly_agrees_with_the_gauss_point_assembly() {
    let fused_of = |link: &ritz::simulator::Link,
                    kinematics: &'static (dyn Kinematics + Sync),
                    coordinates: &[Coordinate]| {
        let (mut projected, gauss) = pair(link, kinematics, coordinates);
        let mut fused = FlexibleLink::new(link, Box::new(kinematics), coordinates).expect("builds");
        assert!(fused.use_fused(), "order ≤ 2");
        assert_eq!(fused.assembly(), Assembly::Fused);
        if projected.assembly() == Assembly::Projected {
            let error = tangent_difference(&mut projected, &gauss, coordinates, 12);
            eprintln!("projected tangent vs the Gauss points' exact tangent {error:.2e}");
            assert!(error <= 1.5e-14, "{error:e}");
        }
        (fused, gauss)
    };
    let mut cases = Vec::new();
    for (name, scene, kinematics, coordinates) in shipped() {
        if scene.model.order <= 2 {
            cases.push((name, scene.link(), kinematics, coordinates, true));
        }
    }
    let (kinematics, coordinates) = demo_arm_order_2();
    for motion in MOTIONS {
        cases.push((
            format!("demo_arm, {motion}"),
            demo_link(motion, None),
            kinematics,
            coordinates,
            true,
        ));
    }
    let model = &ritz_tests::built::general_base_fixture::MODEL;
    let general = scene::parse(
        &format!("{GENERAL}\n[hub]\nradius = 0.2\nmotion = {{ kind = \"fixed\" }}\n"),
        std::path::Path::new("general.toml"),
    )
    .expect("parses");
    let kinematics = model
        .variant(ritz::Path::Recursive, 2)
        .expect("compiled order")
        .kinematics;
    cases.push((
        "general_base_fixture".into(),
        general.link(),
        kinematics,
        model.coordinates,
        false,
    ));
    for (name, link, kinematics, coordinates, planar) in cases {
        let (mut fused, gauss) = fused_of(&link, kinematics, coordinates);
        let worst = worst_difference(&fused, &gauss, coordinates, planar, 13, 40);
        // The exact tangent on the table against the reference's, polarised at each state.
        let mut rng = ritz_tests::rng(14);
        let dimension = fused.dimension();
        let mut tangent = 0.0f64;
        for _ in 0..5 {
            let [q, v, a] = random_full_state(&mut rng, &fused, coordinates);
            let mut s_f = DMatrix::zeros(dimension, dimension);
            fused.iteration_matrix(0.7, &q, &v, &a, 0.3e-4, 0.6e-2, &mut s_f);
            let mut s_g = DMatrix::zeros(dimension, dimension);
            gauss.exact_gauss_iteration_matrix(0.7, &q, &v, &a, 0.3e-4, 0.6e-2, &mut s_g);
            tangent = tangent.max((&s_f - &s_g).amax() / s_g.amax());
        }
        eprintln!("{name}: fused vs Gauss points {worst:.2e}, tangent {tangent:.2e}");
        assert!(worst <= 5e-15, "{name}: {worst:e}");
        assert!(tangent <= 2e-15, "{name}: tangent {tangent:e}");
    }
}

fn demo_arm_order_2() -> (&'static (dyn Kinematics + Sync), &'static [Coordinate]) {
    let model = &ritz_tests::built::demo_arm::MODEL;
    let variant = model
        .variant(ritz::Path::Recursive, 2)
        .expect("demo_arm has order 2");
    (variant.kinematics, model.coordinates)
}

const DEMO: &str = r#"
[beam]
length = 2.0
rho_a = 1.5
rho_i = [2e-3, 1e-3, 1e-3]
ei = [30.0, 40.0]
kga = [5e3, 5e3]
damping = 0.01
[model]
order = 2
modes = 3
effects = ["bending_z", "shear", "rotary_inertia", "payload", "gravity", "damping"]
[payload]
mass = 0.7
inertia = [1e-3, 2e-3, 3e-3]
[gravity]
g = [1.0, -9.81, 2.0]
[simulation]
duration = 1.0
step = 0.001
"#;

fn demo_link(motion: &str, load: Option<TipLoad>) -> ritz::simulator::Link {
    let text = format!("{DEMO}\n[hub]\nradius = 0.3\nmotion = {motion}\n");
    let scene = scene::parse(&text, std::path::Path::new("demo.toml")).expect("parses");
    let mut link = scene.link();
    link.load = load;
    link
}

const LOADS: [Option<TipLoad>; 3] = [
    None,
    Some(TipLoad {
        force: [3.0, -5.0, 2.0],
        moment: [0.5, 1.5, -2.0],
        follower: false,
        profile: LoadProfile::Ramp { duration: 2.0 },
    }),
    Some(TipLoad {
        force: [-4.0, 6.0, 1.0],
        moment: [-1.0, 0.7, 2.5],
        follower: true,
        profile: LoadProfile::Step,
    }),
];

const MOTIONS: [&str; 2] = [
    r#"{ kind = "spin_up", rate = 4.0, ramp = 3.0 }"#,
    r#"{ kind = "torque", inertia = 0.4, profile = { kind = "constant", amplitude = 1.5 } }"#,
];

#[test]
fn demo_arm_with_every_effect_agrees_with_the_gauss_point_assembly() {
    let (kinematics, coordinates) = demo_arm_order_2();
    let (projected, gauss) = pair(&demo_link(MOTIONS[0], None), kinematics, coordinates);
    assert_eq!(projected.assembly(), Assembly::Projected);
    let worst = worst_difference(&projected, &gauss, coordinates, true, 5, 40);
    eprintln!("demo_arm order 2: worst relative difference {worst:.2e}");
    assert!(worst <= 1e-14, "{worst:e}");
}

/// The stiffness is exactly symmetric (the elastic rows read `K`'s rows as its
/// columns), on demo_arm's three fields and on every shipped scene.
#[test]
fn the_stiffness_is_exactly_symmetric() {
    let (kinematics, coordinates) = demo_arm_order_2();
    let (link, _) = pair(&demo_link(MOTIONS[0], None), kinematics, coordinates);
    let mut links = vec![link];
    for (_, scene, kinematics, coordinates) in shipped() {
        links.push(pair(&scene.link(), kinematics, coordinates).0);
    }
    for link in &links {
        let k = link.stiffness();
        assert_eq!(k, &k.transpose());
    }
}

/// A random full state (with the hub angle, when it is a coordinate).
fn random_full_state(
    rng: &mut ChaCha8Rng,
    link: &FlexibleLink,
    coordinates: &[Coordinate],
) -> [DVector<f64>; 3] {
    let [mut q, mut v, mut a] = random_state(rng, coordinates);
    if link.torque_driven() {
        q.push(rng.random_range(-3.0..3.0));
        v.push(rng.random_range(-3.0..3.0));
        a.push(rng.random_range(-10.0..10.0));
    }
    [q, v, a].map(DVector::from_vec)
}

#[test]
fn residuals_agree_with_the_gauss_point_assembly_with_loads_and_a_torque_driven_hub() {
    let (kinematics, coordinates) = demo_arm_order_2();
    let mut rng = ritz_tests::rng(21);
    for motion in MOTIONS {
        for load in LOADS {
            let (mut projected, mut gauss) =
                pair(&demo_link(motion, load), kinematics, coordinates);
            assert_eq!(projected.assembly(), Assembly::Projected);
            let dimension = projected.dimension();
            let mut worst = 0.0f64;
            for _ in 0..20 {
                let [q, v, a] = random_full_state(&mut rng, &projected, coordinates);
                let t = rng.random_range(0.0..3.0);
                let (mut r_p, mut r_g) = (DVector::zeros(dimension), DVector::zeros(dimension));
                projected.residual(t, &q, &v, &a, &mut r_p);
                gauss.residual(t, &q, &v, &a, &mut r_g);
                // The scale: the largest of the residual's parts, the inertia forces
                // (Gauss reference) and the elastic and load terms at zero acceleration.
                let zero = DVector::zeros(dimension);
                let mut r_static = DVector::zeros(dimension);
                gauss.residual(t, &q, &zero, &zero, &mut r_static);
                let scale = norm_inf(r_g.as_slice()).max(norm_inf(r_static.as_slice()));
                worst = worst.max(norm_inf((&r_p - &r_g).as_slice()) / scale);
            }
            eprintln!("{motion} {load:?}: worst residual difference {worst:.2e}");
            assert!(worst <= 1e-14, "{motion}, {load:?}: {worst:e}");
        }
    }
}

/// `‖S_exact − S_fd‖ / ‖S_exact‖` (max norms) at random states.
fn tangent_error(link: &mut FlexibleLink, coordinates: &[Coordinate], seed: u64) -> f64 {
    let mut rng = ritz_tests::rng(seed);
    let dimension = link.dimension();
    let mut worst = 0.0f64;
    for _ in 0..10 {
        let [q, v, a] = random_full_state(&mut rng, link, coordinates);
        let t = rng.random_range(0.1..3.0);
        // Coefficients of a step of 1e-2 s: c_q ≈ β h², c_v ≈ γ h.
        let (cq, cv) = (0.3e-4, 0.6e-2);
        let mut exact = DMatrix::zeros(dimension, dimension);
        link.iteration_matrix(t, &q, &v, &a, cq, cv, &mut exact);
        let mut numeric = DMatrix::zeros(dimension, dimension);
        finite_difference_iteration_matrix(link, t, &q, &v, &a, cq, cv, &mut numeric);
        // Also with c_q = c_v = 1, where the q- and v-derivatives dominate.
        let mut exact_1 = DMatrix::zeros(dimension, dimension);
        link.iteration_matrix(t, &q, &v, &a, 1.0, 1.0, &mut exact_1);
        let mut numeric_1 = DMatrix::zeros(dimension, dimension);
        finite_difference_iteration_matrix(link, t, &q, &v, &a, 1.0, 1.0, &mut numeric_1);
        for (e, f) in [(exact, numeric), (exact_1, numeric_1)] {
            worst = worst.max((&e - &f).amax() / e.amax());
        }
    }
    worst
}

#[test]
fn the_tangent_is_exact_against_central_differences() {
    let (kinematics, coordinates) = demo_arm_order_2();
    for motion in MOTIONS {
        for load in LOADS {
            let (mut projected, _) = pair(&demo_link(motion, load), kinematics, coordinates);
            let error = tangent_error(&mut projected, coordinates, 3);
            eprintln!("{motion} {load:?}: tangent vs central differences {error:.2e}");
            assert!(error <= 2e-9, "{motion} {load:?}: {error:e}");
        }
    }
    for (name, scene, kinematics, coordinates) in shipped() {
        let (mut projected, _) = pair(&scene.link(), kinematics, coordinates);
        if projected.assembly() == Assembly::Projected {
            let error = tangent_error(&mut projected, coordinates, 4);
            eprintln!("{name}: tangent vs central differences {error:.2e}");
            assert!(error <= 2e-9, "{name}: {error:e}");
        }
    }
}

/// `‖S_projected − S_gauss‖ / ‖S_gauss‖` (max norms) at random states, the second the
/// exact tangent of the Gauss-point assembly (`FlexibleLink::exact_gauss_iteration_matrix`),
/// at step coefficients and at `c_q = c_v = 1`.
fn tangent_difference(
    projected: &mut FlexibleLink,
    gauss: &FlexibleLink,
    coordinates: &[Coordinate],
    seed: u64,
) -> f64 {
    let mut rng = ritz_tests::rng(seed);
    let dimension = projected.dimension();
    let mut worst = 0.0f64;
    for _ in 0..10 {
        let [q, v, a] = random_full_state(&mut rng, projected, coordinates);
        let t = rng.random_range(0.1..3.0);
        for (cq, cv) in [(0.3e-4, 0.6e-2), (1.0, 1.0)] {
            let mut s_p = DMatrix::zeros(dimension, dimension);
            projected.iteration_matrix(t, &q, &v, &a, cq, cv, &mut s_p);
            let mut s_g = DMatrix::zeros(dimension, dimension);
            gauss.exact_gauss_iteration_matrix(t, &q, &v, &a, cq, cv, &mut s_g);
            worst = worst.max((&s_p - &s_g).amax() / s_g.amax());
        }
    }
    worst
}

#[test]
fn the_tangent_agrees_with_the_exact_tangent_of_the_gauss_point_assembly() {
    let (kinematics, coordinates) = demo_arm_order_2();
    for motion in MOTIONS {
        for load in LOADS {
            let (mut projected, gauss) = pair(&demo_link(motion, load), kinematics, coordinates);
            let error = tangent_difference(&mut projected, &gauss, coordinates, 5);
            eprintln!("{motion} {load:?}: tangent vs the Gauss points' exact tangent {error:.2e}");
            assert!(error <= 1.5e-14, "{motion} {load:?}: {error:e}");
        }
    }
    // Spatial, with rotary inertia and payload: orders 2 (tabulated second derivatives)
    // and 3 (polarised at each state).
    let model = &ritz_tests::built::general_base_fixture::MODEL;
    for order in [2, 3] {
        let kinematics = model
            .variant(ritz::Path::Recursive, order)
            .expect("compiled order")
            .kinematics;
        for motion in MOTIONS {
            let link = scene::parse(
                &format!("{GENERAL}\n[hub]\nradius = 0.2\nmotion = {motion}\n"),
                std::path::Path::new("general.toml"),
            )
            .expect("parses")
            .link();
            let (mut projected, gauss) = pair(&link, kinematics, model.coordinates);
            assert_eq!(projected.assembly(), Assembly::Projected);
            let error = tangent_difference(&mut projected, &gauss, model.coordinates, 7);
            eprintln!(
                "general_base_fixture order {order}, {motion}: tangent vs the Gauss points' exact tangent {error:.2e}"
            );
            assert!(error <= 1.5e-14, "order {order}, {motion}: {error:e}");
        }
    }
    for (name, scene, kinematics, coordinates) in shipped() {
        let (mut projected, gauss) = pair(&scene.link(), kinematics, coordinates);
        if projected.assembly() == Assembly::Projected {
            let error = tangent_difference(&mut projected, &gauss, coordinates, 6);
            eprintln!("{name}: tangent vs the Gauss points' exact tangent {error:.2e}");
            assert!(error <= 1.5e-14, "{name}: {error:e}");
        }
    }
}

/// The Gauss-point assembly's exact tangent against central differences of its residual,
/// where no projection exists to compare with: the arm scene (order 2; polarised at each
/// state, and from the fused assembly's table) and `demo_arm` at order 3 (polarised at
/// each state, with the third derivatives by an exact central difference) under every hub
/// and load.
#[test]
fn the_gauss_point_exact_tangent_matches_central_differences() {
    let mut links = Vec::new();
    for (name, scene, kinematics, coordinates) in shipped() {
        let (projected, gauss) = pair(&scene.link(), kinematics, coordinates);
        if projected.assembly() != Assembly::Projected {
            // Polarised at each state (the reference) and from the fused table.
            let mut fused = FlexibleLink::new(&scene.link(), Box::new(kinematics), coordinates)
                .expect("builds");
            if fused.use_fused() {
                links.push((format!("{name}, fused"), fused, coordinates));
            }
            links.push((name, gauss, coordinates));
        }
    }
    assert!(
        !links.is_empty(),
        "a shipped scene above the projection limit"
    );
    let model = &ritz_tests::built::demo_arm::MODEL;
    let order3 = model
        .variant(ritz::Path::Recursive, 3)
        .expect("demo_arm has order 3")
        .kinematics;
    for motion in MOTIONS {
        for load in LOADS {
            let mut link = demo_link(motion, load);
            link.name = "demo_arm order 3".into();
            let (_, gauss) = pair(&link, order3, model.coordinates);
            links.push((
                format!("demo_arm order 3, {motion}, {load:?}"),
                gauss,
                model.coordinates,
            ));
        }
    }
    // The generic evaluator, whose stations share one recursion a direction
    // (`second_derivatives_shared`), at order 4 (the third derivatives on a stencil).
    for motion in MOTIONS {
        let link = demo_link(motion, LOADS[LOADS.len() - 1]);
        let generic = ritz::reference::generic::GenericKinematics::new(model.coordinates, 4)
            .expect("order in range");
        let mut gauss =
            FlexibleLink::new(&link, Box::new(generic), model.coordinates).expect("builds");
        gauss.use_gauss_points();
        links.push((
            format!("generic order 4, {motion}"),
            gauss,
            model.coordinates,
        ));
    }
    for (name, mut link, coordinates) in links {
        let mut rng = ritz_tests::rng(9);
        let dimension = link.dimension();
        let mut worst = 0.0f64;
        for _ in 0..4 {
            let [q, v, a] = random_full_state(&mut rng, &link, coordinates);
            let t = rng.random_range(0.1..3.0);
            for (cq, cv) in [(0.3e-4, 0.6e-2), (1.0, 1.0)] {
                let mut exact = DMatrix::zeros(dimension, dimension);
                link.exact_gauss_iteration_matrix(t, &q, &v, &a, cq, cv, &mut exact);
                let mut numeric = DMatrix::zeros(dimension, dimension);
                finite_difference_iteration_matrix(&mut link, t, &q, &v, &a, cq, cv, &mut numeric);
                worst = worst.max((&exact - &numeric).amax() / exact.amax());
            }
        }
        eprintln!("{name}: Gauss-point exact tangent vs central differences {worst:.2e}");
        assert!(worst <= 1e-10, "{name}: {worst:e}");
    }
}

#[test]
fn the_mass_matrix_agrees_with_the_gauss_point_assembly() {
    let (kinematics, coordinates) = demo_arm_order_2();
    let mut rng = ritz_tests::rng(8);
    for motion in MOTIONS {
        let (mut projected, gauss) = pair(&demo_link(motion, None), kinematics, coordinates);
        let dimension = projected.dimension();
        for _ in 0..10 {
            let [q, v, a] = random_full_state(&mut rng, &projected, coordinates);
            let mut m_p = DMatrix::zeros(dimension, dimension);
            projected.iteration_matrix(0.5, &q, &v, &a, 0.0, 0.0, &mut m_p);
            let m_g = gauss.mass_matrix(0.5, &q, &v);
            let error = (&m_p - &m_g).amax() / m_g.amax();
            assert!(error <= 1e-14, "{motion}: {error:e}");
        }
    }
}

const GENERAL: &str = r#"
[beam]
length = 1.5
rho_a = 2.0
rho_i = [3e-3, 2e-3, 1e-3]
ei = [30.0, 40.0]
gj = 20.0
[model]
order = 2
modes = 1
effects = ["bending_z", "bending_y", "torsion", "rotary_inertia", "payload"]
[payload]
mass = 0.4
inertia = [1e-3, 2e-3, 3e-3]
[simulation]
duration = 1.0
step = 0.001
"#;

#[test]
fn the_general_base_class_agrees_under_random_3d_base_motion() {
    let model = &ritz_tests::built::general_base_fixture::MODEL;
    let text = &format!("{GENERAL}\n[hub]\nradius = 0.2\nmotion = {{ kind = \"fixed\" }}\n");
    let scene = scene::parse(text, std::path::Path::new("general.toml")).expect("parses");
    for order in [2, 3] {
        let variant = model
            .variant(ritz::Path::Recursive, order)
            .expect("compiled order");
        let kinematics = variant.kinematics;
        let layout = kinematics.projected().expect("projected").layout();
        assert_eq!(layout.variables.base, ritz::BaseClass::General);
        let (projected, gauss) = pair(&scene.link(), kinematics, model.coordinates);
        assert_eq!(projected.assembly(), Assembly::Projected);
        let worst = worst_difference(&projected, &gauss, model.coordinates, false, 17, 40);
        eprintln!("general base, order {order}: worst relative difference {worst:.2e}");
        assert!(worst <= 1e-14, "order {order}: {worst:e}");
    }
}

/// A system that records the residual norm of every evaluation, and the scale of the
/// first: `max(‖f‖∞, ‖r − f‖∞)` with `f = r(q, q̇, 0)` there (the forces the residual
/// balances).
struct Logged<'a> {
    link: &'a mut FlexibleLink,
    norms: Vec<f64>,
    scale: Option<f64>,
}

impl SecondOrderSystem for Logged<'_> {
    fn dimension(&self) -> usize {
        self.link.dimension()
    }
    fn largest_residual_term(&self) -> f64 {
        self.link.largest_residual_term()
    }
    fn residual(
        &mut self,
        t: f64,
        q: &DVector<f64>,
        v: &DVector<f64>,
        a: &DVector<f64>,
        out: &mut DVector<f64>,
    ) {
        self.link.residual(t, q, v, a, out);
        self.norms.push(norm_inf(out.as_slice()));
        if self.scale.is_none() {
            let mut forces = DVector::zeros(out.len());
            self.link
                .residual(t, q, v, &DVector::zeros(a.len()), &mut forces);
            self.scale =
                Some(norm_inf(forces.as_slice()).max(norm_inf((&*out - &forces).as_slice())));
        }
    }
    fn iteration_matrix(
        &mut self,
        t: f64,
        q: &DVector<f64>,
        v: &DVector<f64>,
        a: &DVector<f64>,
        cq: f64,
        cv: f64,
        out: &mut DMatrix<f64>,
    ) {
        self.link.iteration_matrix(t, q, v, a, cq, cv, out);
    }
    fn refined_iteration_matrix(
        &mut self,
        t: f64,
        q: &DVector<f64>,
        v: &DVector<f64>,
        a: &DVector<f64>,
        cq: f64,
        cv: f64,
        out: &mut DMatrix<f64>,
    ) {
        // Not logged: its residual evaluations are not Newton iterates.
        self.link.refined_iteration_matrix(t, q, v, a, cq, cv, out);
    }
}

/// The Newton residual sequences (relative to the scale of [`Logged`]) of the steps of
/// `spin_up.toml` at `h = 0.05` (ten times the shipped step) from `t = 5 s`: the first
/// iterate's, then each correction's.
fn newton_sequences(link: &mut FlexibleLink, steps: usize) -> Vec<Vec<f64>> {
    use ritz::simulator::integrator::{GeneralizedAlpha, Newton, State};
    let method = GeneralizedAlpha::new(0.9).expect("valid");
    let (q0, v0) = link.initial_state();
    let mut state = State::new(0.0, q0, v0, link).expect("initial state");
    let newton = Newton {
        tolerance: 1e-15,
        max_iterations: 8,
    };
    let h = 0.05;
    while state.t < 5.0 {
        let _ = method.step(link, &mut state, h, &Newton::default());
    }
    let mut sequences = Vec::new();
    for _ in 0..steps {
        let mut logged = Logged {
            link: &mut *link,
            norms: Vec::new(),
            scale: None,
        };
        // The step fails at this tolerance once round-off is reached: the sequence is
        // what it shows.
        let mut trial = state.clone();
        let _ = method.step(&mut logged, &mut trial, h, &newton);
        let scale = logged.scale.expect("a residual was evaluated");
        sequences.push(logged.norms.iter().map(|r| r / scale).collect());
        method
            .step(link, &mut state, h, &Newton::default())
            .expect("step converges");
    }
    sequences
}

#[test]
fn newton_converges_quadratically_on_the_exact_tangent() {
    let (name, scene, kinematics, coordinates) = shipped()
        .into_iter()
        .find(|(name, ..)| name == "spin_up.toml")
        .expect("spin_up is shipped");
    let (mut projected, mut approximate_link) = pair(&scene.link(), kinematics, coordinates);
    let (_, mut gauss) = pair(&scene.link(), kinematics, coordinates);
    assert!(gauss.use_fused(), "spin-up is at order 2");
    let exact = newton_sequences(&mut projected, 3);
    let gauss_exact = newton_sequences(&mut gauss, 3);
    let approximate = newton_sequences(&mut approximate_link, 3);
    // At order 3 on the generic evaluator (no projected equations): the Gauss-point path
    // with the Hessian table's exact tangent, and without it.
    let fields = [ritz::FieldSpec {
        field: ritz::Field::K3,
        basis: ritz::Basis::Legendre,
        modes: scene.model.modes,
    }];
    let coordinates3 = ritz_codegen::series::runtime_coordinates(&fields);
    let generic = || {
        Box::new(
            ritz::reference::generic::GenericKinematics::new(&coordinates3, 3)
                .expect("order in range"),
        )
    };
    let mut cubic = FlexibleLink::new(&scene.link(), generic(), &coordinates3).expect("builds");
    assert!(cubic.has_hessian_table() && cubic.exact_tangent());
    let mut cubic_approximate =
        FlexibleLink::new(&scene.link(), generic(), &coordinates3).expect("builds");
    cubic_approximate.use_gauss_points();
    let cubic_exact = newton_sequences(&mut cubic, 3);
    let cubic_linear = newton_sequences(&mut cubic_approximate, 3);
    for (c, l) in cubic_exact.iter().zip(&cubic_linear) {
        let show = |s: &[f64]| {
            s.iter()
                .map(|r| format!("{r:.1e}"))
                .collect::<Vec<_>>()
                .join(" → ")
        };
        eprintln!(
            "{name} at order 3, h = 0.05: Hessian table, exact tangent {}",
            show(c)
        );
        eprintln!(
            "{name} at order 3, h = 0.05: approximate tangent {}",
            show(l)
        );
        for pair in c.windows(2) {
            assert!(pair[1] <= (10.0 * pair[0]).powi(2).max(1e-13), "{c:?}");
        }
        assert!(c.iter().take(4).any(|&r| r < 1e-13), "{c:?}");
        assert!(l[2] > 1e-12, "{l:?}");
    }
    for ((e, ge), g) in exact.iter().zip(&gauss_exact).zip(&approximate) {
        let show = |s: &[f64]| {
            s.iter()
                .map(|r| format!("{r:.1e}"))
                .collect::<Vec<_>>()
                .join(" → ")
        };
        eprintln!("{name}, h = 0.05: projected, exact tangent {}", show(e));
        eprintln!("{name}, h = 0.05: fused, exact tangent {}", show(ge));
        eprintln!(
            "{name}, h = 0.05: Gauss points, approximate tangent {}",
            show(g)
        );
        for e in [e, ge] {
            // Quadratic (the first iterate's matrix kept while it contracts tenfold, and
            // the predictor, as every step runs): each residual is at most
            // (10 × the previous)², down to round-off.
            for pair in e.windows(2) {
                assert!(pair[1] <= (10.0 * pair[0]).powi(2).max(1e-13), "{e:?}");
            }
            // It reaches round-off in at most three corrections.
            assert!(e.iter().take(4).any(|&r| r < 1e-13), "{e:?}");
        }
        // The approximate tangent converges linearly: its second correction is not yet at
        // round-off.
        assert!(g[2] > 1e-12, "{g:?}");
    }
}

/// The spin-up scene's link on the generic evaluator with projected equations tabulated
/// at start-up, at `order`: as the uncompiled path forms them (`sampled`: expanded in
/// `f64` on Gauss nodes, `ritz_codegen::builder::uncompiled_tables`), or from the exact
/// rational projection.
fn tabulated_link(scene: &Scene, order: usize, sampled: bool) -> (FlexibleLink, Vec<Coordinate>) {
    let fields = [ritz::FieldSpec {
        field: ritz::Field::K3,
        basis: ritz::Basis::Legendre,
        modes: scene.model.modes,
    }];
    let coordinates = ritz_codegen::series::runtime_coordinates(&fields);
    let exact = ritz_codegen::series::coordinates(&fields);
    let inertia = ritz_codegen::projection::Inertia {
        rotary: false,
        payload: false,
    };
    let equations = if sampled {
        ritz_codegen::builder::uncompiled_tables(
            &exact,
            order,
            ritz::BaseClass::Planar,
            inertia,
            ritz_codegen::projection::Uses::ALL,
            false,
        )
        .expect("admitted")
        .0
    } else {
        let projection =
            ritz_codegen::projection::project(&exact, order, ritz::BaseClass::Planar, inertia);
        ritz_codegen::builder::tabulate(&projection)
    };
    let kinematics = ritz::WithProjection {
        kinematics: ritz::reference::generic::GenericKinematics::new(&coordinates, order)
            .expect("order in range"),
        equations,
        tip: None,
    };
    let link =
        FlexibleLink::new(&scene.link(), Box::new(kinematics), &coordinates).expect("builds");
    (link, coordinates)
}

#[test]
fn the_uncompiled_path_tabulates_the_same_equations() {
    let (_, scene, kinematics, coordinates) = shipped()
        .into_iter()
        .find(|(name, ..)| name == "spin_up.toml")
        .expect("spin_up is shipped");
    // Order 2: the tables against the generated code, residual and tangent.
    let (mut tabulated, _) = tabulated_link(&scene, 2, true);
    assert_eq!(tabulated.assembly(), Assembly::Projected);
    let (mut compiled, _) = pair(&scene.link(), kinematics, coordinates);
    let mut rng = ritz_tests::rng(31);
    let n = compiled.dimension();
    // The tables are the uncompiled path's (f64 on Gauss nodes): their coefficients are
    // a few ulps off the exactly rounded ones the generated code holds.
    let (mut worst_residual, mut worst_matrix) = (0.0f64, 0.0f64);
    for _ in 0..20 {
        let [q, v, a] = random_full_state(&mut rng, &compiled, coordinates);
        let t = rng.random_range(0.0..20.0);
        let (mut r_t, mut r_c) = (DVector::zeros(n), DVector::zeros(n));
        tabulated.residual(t, &q, &v, &a, &mut r_t);
        compiled.residual(t, &q, &v, &a, &mut r_c);
        let scale = compiled
            .largest_residual_term()
            .max(norm_inf(r_c.as_slice()));
        worst_residual = worst_residual.max(norm_inf((&r_t - &r_c).as_slice()) / scale);
        let (mut s_t, mut s_c) = (DMatrix::zeros(n, n), DMatrix::zeros(n, n));
        tabulated.iteration_matrix(t, &q, &v, &a, 1e-4, 1e-2, &mut s_t);
        compiled.iteration_matrix(t, &q, &v, &a, 1e-4, 1e-2, &mut s_c);
        worst_matrix = worst_matrix.max((&s_t - &s_c).amax() / s_c.amax());
    }
    eprintln!(
        "uncompiled order 2 against the generated code: residual {worst_residual:.2e} of its \
         largest term, iteration matrix {worst_matrix:.2e} of its largest entry"
    );
    assert!(worst_residual <= 1e-14, "{worst_residual:e}");
    assert!(worst_matrix <= 1e-14, "{worst_matrix:e}");
    // Order 3 (no compiled model): the tables against the Gauss points on the generic
    // evaluator.
    let (tabulated, coordinates) = tabulated_link(&scene, 3, true);
    let mut gauss = FlexibleLink::new(
        &scene.link(),
        Box::new(
            ritz::reference::generic::GenericKinematics::new(&coordinates, 3)
                .expect("order in range"),
        ),
        &coordinates,
    )
    .expect("builds");
    gauss.use_gauss_points();
    let worst = worst_difference(&tabulated, &gauss, &coordinates, true, 41, 20);
    eprintln!("uncompiled order 3: worst relative difference {worst:.2e}");
    assert!(worst <= 1e-14, "{worst:e}");
}

/// Roll-up (one `K3` mode, constant curvature `q`: the tip turns by `q`) at 2π and 4π on the
/// uncompiled order-32 path. The tabulated monomial form against the exact value of the
/// same polynomials (rational arithmetic at the rational value of `z`): within the
/// first-order rounding bound `ε Σ |c_α z^α|` (measured: 0.04 and 0.06 of it; the
/// terms' sum exceeds the value 52× at 2π, 2.7e4× at 4π); and against the Gauss points
/// on the generic evaluator (the reference assembly, with its own rounding: 4.4e-14 and
/// 2.4e-9 relative — at 4π the monomial form is the more accurate of the two).
#[test]
fn rolled_up_states_stay_within_the_monomial_rounding_bound() {
    use ritz_codegen::rational::{Rational, to_f64};
    let text = std::fs::read_to_string(scenes_dir().join("spin_up.toml"))
        .expect("reads")
        .replace("modes = 4", "modes = 1");
    let scene = scene::parse(&text, std::path::Path::new("rollup.toml")).expect("parses");
    let order = 32;
    let (tabulated, coordinates) = tabulated_link(&scene, order, false);
    let (sampled, _) = tabulated_link(&scene, order, true);
    let mut gauss = FlexibleLink::new(
        &scene.link(),
        Box::new(
            ritz::reference::generic::GenericKinematics::new(&coordinates, order)
                .expect("order in range"),
        ),
        &coordinates,
    )
    .expect("builds");
    gauss.use_gauss_points();
    let fields = [ritz::FieldSpec {
        field: ritz::Field::K3,
        basis: ritz::Basis::Legendre,
        modes: 1,
    }];
    let exact = ritz_codegen::series::coordinates(&fields);
    let projection = ritz_codegen::projection::project(
        &exact,
        order,
        ritz::BaseClass::Planar,
        ritz_codegen::projection::Inertia {
            rotary: false,
            payload: false,
        },
    );
    let vars = projection.variables;
    let factor = scene.beam.rho_a * scene.beam.length.powi(3);
    for (angle, gauss_tolerance) in [
        (std::f64::consts::TAU, 4e-13),
        (2.0 * std::f64::consts::TAU, 2e-8),
    ] {
        let (q, v, a, w, alpha) = (angle, 0.7, 2.0, 3.0, 5.0);
        let base = BaseMotion {
            omega: Vector3::new(0.0, 0.0, w),
            alpha: Vector3::new(0.0, 0.0, alpha),
            origin_acceleration: Vector3::zeros(),
            gravity: Vector3::zeros(),
        };
        let (f_t, _, _) = tabulated.inertia_under(&base, &[q], &[v], &[a]);
        let (f_s, _, _) = sampled.inertia_under(&base, &[q], &[v], &[a]);
        let (f_g, _, _) = gauss.inertia_under(&base, &[q], &[v], &[a]);
        // z at the state (ρ = 0: spin_up has no hub radius), exactly.
        let mut z = vec![0.0; vars.total()];
        z[vars.q(0)] = q;
        z[vars.v(0)] = v;
        z[vars.a(0)] = a;
        z[vars.omega(2).expect("planar")] = w;
        z[vars.alpha(2).expect("planar")] = alpha;
        let z_exact: Vec<Rational> = z.iter().map(|&x| ritz_tests::rational(x)).collect();
        let (_, rows) = &projection.groups[0];
        let (mut value, mut absolute) = (Rational::from_integer(0.into()), 0.0);
        for (m, c) in &rows[0].value {
            let mut term = c.clone();
            for (i, &e) in m.0.iter().enumerate() {
                for _ in 0..e {
                    term *= &z_exact[i];
                }
            }
            absolute += to_f64(&term).abs();
            value += term;
        }
        let bound = f64::EPSILON * absolute * factor;
        let error = (f_t[0] - factor * to_f64(&value)).abs();
        let relative_to_gauss = (f_t[0] - f_g[0]).abs() / f_g[0].abs();
        eprintln!(
            "roll-up {angle:.2} rad, order {order}: force {:.4e}; monomial form vs exact {error:.2e} \
             (bound ε Σ|terms| {bound:.2e}, Σ|terms| / |value| = {:.1e}); vs Gauss points {relative_to_gauss:.1e} relative",
            f_g[0],
            absolute / to_f64(&value).abs()
        );
        // Above `SAMPLED_MAX_ORDER` the uncompiled path projects exactly: the same tables.
        assert_eq!(f_s[0].to_bits(), f_t[0].to_bits());
        assert!(error <= bound, "{error:e} > {bound:e}");
        assert!(
            relative_to_gauss <= gauss_tolerance,
            "{relative_to_gauss:e}"
        );
    }
}

/// A sample after a step reads the hub torque and the energies its last residual
/// evaluation kept: they equal what a link that never stepped computes at the same state
/// (the projected path's one program of all rows against its separate hub and energy
/// programs; the fused path's residual pass against its energy pass), to the bit, on every shipped
/// scene, on both assemblies where the model has both.
#[test]
fn a_sample_after_a_step_equals_one_computed_afresh() {
    use ritz::simulator::integrator::{GeneralizedAlpha, Newton, State};
    let mut worst = 0.0f64;
    let mut cases = 0;
    for (name, scene, kinematics, coordinates) in shipped() {
        for fused in [false, true] {
            let build = || {
                let mut link = FlexibleLink::new(&scene.link(), Box::new(kinematics), coordinates)
                    .expect("builds");
                (!fused || link.use_fused()).then_some(link)
            };
            let (Some(mut stepped), Some(fresh)) = (build(), build()) else {
                continue;
            };
            cases += 1;
            let method = GeneralizedAlpha::new(scene.simulation.rho_inf).expect("valid");
            let (q0, v0) = stepped.initial_state();
            let mut state = State::new(0.0, q0, v0, &mut stepped).expect("initial state");
            for _ in 0..20 {
                method
                    .step(
                        &mut stepped,
                        &mut state,
                        scene.simulation.step,
                        &Newton::default(),
                    )
                    .expect("step converges");
                let (s, q, v, a) = (state.t, &state.q, &state.v, &state.a);
                let (kept, afresh) = (stepped.observe(s, q, v, a), fresh.observe(s, q, v, a));
                let (e_kept, e_afresh) = (stepped.energies(s, q, v), fresh.energies(s, q, v));
                let pairs = [
                    (kept.hub_torque, afresh.hub_torque),
                    (e_kept.kinetic, e_afresh.kinetic),
                    (e_kept.potential, e_afresh.potential),
                    (e_kept.strain, e_afresh.strain),
                ];
                for (x, y) in pairs {
                    let scale = x.abs().max(y.abs()).max(f64::MIN_POSITIVE);
                    worst = worst.max((x - y).abs() / scale);
                }
                assert_eq!(kept.tip_rotation, afresh.tip_rotation, "{name}");
            }
        }
    }
    eprintln!("{cases} cases: worst relative difference {worst:.2e}");
    assert!(cases >= 6, "{cases}");
    // Exactly: the one program of all rows factors each row as the separate programs do
    // (the same coefficient polynomials, scaled alike), sharing only their evaluation.
    assert!(worst == 0.0, "{worst:e}");
}

/// The Gauss-point loops' AVX2 build (chosen at run time where the CPU has it) does the
/// same operations as the baseline build: residual, energies and exact tangent agree to
/// the bit on every shipped scene's model on the fused assembly and on demo_arm (every
/// effect, torque-driven hub), at random states.
#[test]
fn the_wide_register_build_gives_the_same_bits() {
    use rand::SeedableRng;
    #[cfg(target_arch = "x86_64")]
    eprintln!("AVX2 here: {}", std::arch::is_x86_feature_detected!("avx2"));
    let (kinematics, coordinates) = demo_arm_order_2();
    let mut cases = vec![(demo_link(MOTIONS[1], None), kinematics, coordinates)];
    for (_, scene, kinematics, coordinates) in shipped() {
        cases.push((scene.link(), kinematics, coordinates));
    }
    let mut compared = 0;
    for (k, (link, kinematics, coordinates)) in cases.iter().enumerate() {
        let build = |wide: bool| {
            let mut flexible =
                FlexibleLink::new(link, Box::new(*kinematics), coordinates).expect("builds");
            flexible.use_fused().then(|| {
                flexible.use_wide_registers(wide);
                flexible
            })
        };
        let (Some(mut wide), Some(mut narrow)) = (build(true), build(false)) else {
            continue;
        };
        let mut rng = ChaCha8Rng::seed_from_u64(31 + k as u64);
        for _ in 0..5 {
            let [q, v, a] = random_full_state(&mut rng, &wide, coordinates);
            let n = wide.dimension();
            let (mut r_wide, mut r_narrow) = (DVector::zeros(n), DVector::zeros(n));
            wide.residual(0.3, &q, &v, &a, &mut r_wide);
            narrow.residual(0.3, &q, &v, &a, &mut r_narrow);
            assert_eq!(r_wide, r_narrow);
            let (mut s_wide, mut s_narrow) = (DMatrix::zeros(n, n), DMatrix::zeros(n, n));
            wide.iteration_matrix(0.3, &q, &v, &a, 0.25, 0.5, &mut s_wide);
            narrow.iteration_matrix(0.3, &q, &v, &a, 0.25, 0.5, &mut s_narrow);
            assert_eq!(s_wide, s_narrow);
            assert_eq!(wide.energies(0.7, &q, &v), narrow.energies(0.7, &q, &v));
            compared += 1;
        }
    }
    assert!(compared >= 25, "{compared}");
}

/// The cost model's rounding amplification (`projection::rounding_amplification`),
/// against the same quantity in exact arithmetic: the roll-up (one `K3` Legendre mode
/// `ψ = 1`, so the samples are `k/8` of `±θ`) at order 32, just under 2π and 4π; the
/// values at 2π and 4π, orders 16 and 32, are printed (docs/THEORY.md). And the
/// rule: the default limit admits the roll-up at 4π and every shipped scene's model; a
/// limit below the roll-up's amplification sends it to the Gauss points.
#[test]
fn the_cost_model_weighs_the_rounding_at_large_amplitude() {
    use ritz_codegen::projection::{CostModel, Inertia, project, rounding_amplification};
    use ritz_codegen::rational::{Rational, to_f64};
    use std::f64::consts::TAU;
    let k3 = |modes| {
        ritz_codegen::series::coordinates(&[ritz::FieldSpec {
            field: ritz::Field::K3,
            basis: ritz::Basis::Legendre,
            modes,
        }])
    };
    let translation = Inertia {
        rotary: false,
        payload: false,
    };
    let planar = ritz::BaseClass::Planar;
    // max over parts C_β and samples of Σ|c q^k| / max |C|, exactly (n = 1): Horner's
    // rule on the coefficients for C(q), on their magnitudes at |q| for Σ|c q^k|.
    let exact_amplification = |projection: &ritz_codegen::projection::Projection, theta: f64| {
        let samples: Vec<Rational> = (-8..=8)
            .map(|k| ritz_tests::rational(theta * f64::from(k) / 8.0))
            .collect();
        let zero = || Rational::from_integer(0.into());
        let horner = |coefficients: &[Rational], x: &Rational| {
            coefficients.iter().rev().fold(zero(), |acc, c| acc * x + c)
        };
        let mut worst: f64 = 0.0;
        for (_, rows) in &projection.groups {
            for row in rows {
                let mut parts: std::collections::BTreeMap<Vec<u8>, Vec<Rational>> =
                    std::collections::BTreeMap::new();
                for (m, c) in &row.value {
                    let coefficients = parts.entry(m.0[1..].to_vec()).or_default();
                    let e = usize::from(m.0[0]);
                    if coefficients.len() <= e {
                        coefficients.resize(e + 1, zero());
                    }
                    coefficients[e] += c;
                }
                for coefficients in parts.values() {
                    let magnitudes: Vec<Rational> = coefficients
                        .iter()
                        .map(|c| if *c < zero() { -c.clone() } else { c.clone() })
                        .collect();
                    let (mut size, mut magnitude) = (0.0_f64, 0.0_f64);
                    for q in &samples {
                        let q_abs = if *q < zero() { -q.clone() } else { q.clone() };
                        size = size.max(to_f64(&horner(coefficients, q)).abs());
                        magnitude = magnitude.max(to_f64(&horner(&magnitudes, &q_abs)));
                    }
                    if size > 0.0 {
                        worst = worst.max(magnitude / size);
                    }
                }
            }
        }
        worst
    };
    let rollup = k3(1);
    // The amplitudes 6.25 and 12.5 (just under 2π and 4π) have short binary expansions,
    // which keeps the exact powers small; the function is the same at every θ.
    let projection = project(&rollup, 32, planar, translation);
    for theta in [6.25, 12.5] {
        let computed = rounding_amplification(&projection, &rollup, theta);
        let exact = exact_amplification(&projection, theta);
        let difference = (computed - exact).abs() / exact;
        eprintln!(
            "roll-up order 32, θ = {theta}: amplification {computed:.4e} (exact {exact:.4e}, \
             relative difference {difference:.1e})"
        );
        assert!(difference <= 5e-15, "{computed:e} vs {exact:e}");
    }
    for order in [16, 32] {
        let projection = project(&rollup, order, planar, translation);
        for theta in [TAU, 2.0 * TAU] {
            eprintln!(
                "roll-up order {order}, θ = {theta:.2}: amplification {:.4e}",
                rounding_amplification(&projection, &rollup, theta)
            );
        }
    }
    // The default admits the roll-up at 4π (3.6e4: ε κ = 8e-12), and every shipped
    // scene's model that is compiled with projected equations.
    let default = ritz_codegen::builder::DEFAULT_COST_MODEL;
    assert!(default.admit(&rollup, 32, planar, translation).is_some());
    for (name, scene, kinematics, _) in shipped() {
        let exact = ritz_codegen::series::coordinates(&scene.model.field_specs());
        let inertia = Inertia {
            rotary: scene.model.has(ritz::scene::Effect::RotaryInertia),
            payload: scene.model.has(ritz::scene::Effect::Payload),
        };
        let admitted = default.admit(&exact, scene.model.order, planar, inertia);
        assert_eq!(
            admitted.is_some(),
            kinematics.projected().is_some(),
            "{name}"
        );
        if let Some(projection) = admitted {
            let kappa = rounding_amplification(&projection, &exact, 2.0 * TAU);
            eprintln!("{name}: amplification at 4π {kappa:.3}");
            assert!(kappa <= 4.0, "{name}: {kappa}");
        }
    }
    let tight = CostModel {
        amplification: 1e4,
        ..default
    };
    assert!(tight.admit(&rollup, 32, planar, translation).is_none());
    assert!(tight.admit(&k3(4), 2, planar, translation).is_some());
}

/// The uncompiled path's projection — expanded in `f64` on Gauss nodes, integrated by the
/// Gauss rule, each value with a running rounding bound (`ritz_codegen::ring::Nodal`) —
/// against the exact rational one, on models across the range it serves (order ≤
/// `SAMPLED_MAX_ORDER`, the cost model's limit): every row and derivative has the same
/// monomials (the exact cancellations are recognised), each coefficient agrees to a few
/// ulps of the row's largest, and at 4π, where high powers of `q` count, each polynomial
/// to a few hundred ulps of the sum of its terms' magnitudes.
#[test]
fn the_sampled_projection_matches_the_exact_one() {
    use ritz::{BaseClass, Basis, Field, FieldSpec};
    use ritz_codegen::projection::{Inertia, project, project_in, sampled_nodes};
    use ritz_codegen::ring::{Nodal, Scalar};
    let spec = |field, modes| FieldSpec {
        field,
        basis: Basis::Legendre,
        modes,
    };
    let (translation, rotary_payload) = (
        Inertia {
            rotary: false,
            payload: false,
        },
        Inertia {
            rotary: true,
            payload: true,
        },
    );
    let cases = [
        (
            "K3 × 4, order 3",
            vec![spec(Field::K3, 4)],
            3,
            BaseClass::Planar,
            translation,
        ),
        (
            "K3 × 5, order 2",
            vec![spec(Field::K3, 5)],
            2,
            BaseClass::Planar,
            translation,
        ),
        (
            "K3 × 6, order 2",
            vec![spec(Field::K3, 6)],
            2,
            BaseClass::Planar,
            translation,
        ),
        (
            "K3 × 4, order 2, rotary",
            vec![spec(Field::K3, 4)],
            2,
            BaseClass::Planar,
            rotary_payload,
        ),
        (
            "K3 × 7, order 2",
            vec![spec(Field::K3, 7)],
            2,
            BaseClass::Planar,
            translation,
        ),
        (
            "K3 × 1, order 16",
            vec![spec(Field::K3, 1)],
            16,
            BaseClass::Planar,
            translation,
        ),
        (
            "K1, K2, K3, order 2, rotary and payload, general base",
            vec![spec(Field::K1, 1), spec(Field::K2, 1), spec(Field::K3, 1)],
            2,
            BaseClass::General,
            rotary_payload,
        ),
        (
            "K3 × 2 and φ12 × 2, order 2, rotary and payload",
            vec![spec(Field::K3, 2), spec(Field::Phi12, 2)],
            2,
            BaseClass::Planar,
            rotary_payload,
        ),
        (
            "K2, K3 × 2, order 3, rotary",
            vec![spec(Field::K2, 1), spec(Field::K3, 2)],
            3,
            BaseClass::Planar,
            Inertia {
                rotary: true,
                payload: false,
            },
        ),
    ];
    let (mut worst_overall, mut worst_amplitude_overall) = (0.0f64, 0.0f64);
    for (name, fields, order, base, inertia) in cases {
        let coordinates = ritz_codegen::series::coordinates(&fields);
        let exact = project(&coordinates, order, base, inertia);
        let nodes = sampled_nodes(&coordinates, order, inertia);
        let uses = ritz_codegen::projection::Uses::ALL;
        let sampled = project_in::<Nodal>(nodes, &coordinates, order, base, inertia, uses);
        let (mut terms, mut worst, mut worst_at_amplitude) = (0, 0.0f64, 0.0f64);
        for ((kind, rows), (_, sampled_rows)) in exact.groups.iter().zip(&sampled.groups) {
            for (row, (e, s)) in rows.iter().zip(sampled_rows).enumerate() {
                let exact_polys = std::iter::once(&e.value).chain(e.derivatives.iter().flatten());
                let sampled_polys = std::iter::once(&s.value).chain(s.derivatives.iter().flatten());
                for (pe, ps) in exact_polys.zip(sampled_polys) {
                    let monomials_e: Vec<_> = pe.iter().map(|(m, _)| m).collect();
                    let monomials_s: Vec<_> = ps.iter().map(|(m, _)| m).collect();
                    assert_eq!(monomials_e, monomials_s, "{name}: {kind:?} row {row}");
                    let scale = pe.iter().fold(0.0f64, |m, (_, c)| {
                        m.max(ritz_codegen::rational::to_f64(c).abs())
                    });
                    for ((_, ce), (_, cs)) in pe.iter().zip(ps) {
                        let difference = (ritz_codegen::rational::to_f64(ce) - cs.to_f64()).abs();
                        worst = worst.max(difference / scale);
                    }
                    // At large amplitude, where the high powers of q count: each coordinate
                    // alone at ±4π (|ψ| ≤ 1: a total curvature of at most 4π), every other
                    // variable 1; the difference over the sum of the terms' magnitudes.
                    let n = exact.variables.n;
                    for i in 0..n {
                        for q in [-2.0 * std::f64::consts::TAU, 2.0 * std::f64::consts::TAU] {
                            let power = |m: &ritz_codegen::qpoly::Monomial| {
                                if m.0[..n].iter().enumerate().any(|(k, &e)| k != i && e > 0) {
                                    0.0
                                } else {
                                    q.powi(i32::from(m.0[i]))
                                }
                            };
                            let (mut difference, mut magnitude) = (0.0f64, 0.0f64);
                            for ((m, ce), (_, cs)) in pe.iter().zip(ps) {
                                let ce = ritz_codegen::rational::to_f64(ce);
                                difference += (ce - cs.to_f64()) * power(m);
                                magnitude += (ce * power(m)).abs();
                            }
                            if magnitude > 0.0 {
                                worst_at_amplitude =
                                    worst_at_amplitude.max(difference.abs() / magnitude);
                            }
                        }
                    }
                    terms += pe.len();
                }
            }
        }
        eprintln!(
            "{name}: {terms} terms on {} Gauss nodes, worst difference {worst:.2e} of the \
             row's largest coefficient, {worst_at_amplitude:.2e} of the terms' magnitude at 4π",
            nodes.gauss()
        );
        worst_overall = worst_overall.max(worst);
        worst_amplitude_overall = worst_amplitude_overall.max(worst_at_amplitude);
    }
    // Measured: 7.5e-15 (four modes with rotary inertia, the series in f64) and 8.9e-14
    // (seven modes, the series exact).
    assert!(worst_overall <= 2e-14, "{worst_overall:e}");
    assert!(
        worst_amplitude_overall <= 5e-13,
        "{worst_amplitude_overall:e}"
    );
}

/// The uncompiled path's tables hold only what the scene uses (`projection::Uses`): for
/// the spin-up at order 3 (one link, prescribed hub, no load) the residual and the
/// iteration matrix of the tailored tables equal those of the full ones (measured: equal
/// to the bit, 0 and 0); a link with a follower load on tables without the follower group
/// falls back to the Gauss points instead of missing its load.
#[test]
fn tailored_uncompiled_tables_serve_their_scene() {
    use ritz_codegen::projection::{Inertia, Uses};
    let text = std::fs::read_to_string(scenes_dir().join("spin_up.toml")).expect("reads");
    let scene = scene::parse(&text, std::path::Path::new("spin_up.toml")).expect("parses");
    let fields = scene.model.field_specs();
    let coordinates = ritz_codegen::series::runtime_coordinates(&fields);
    let exact = ritz_codegen::series::coordinates(&fields);
    let order = 3;
    let translation = Inertia {
        rotary: false,
        payload: false,
    };
    let tailored = Uses {
        root_sums: false,
        dead_load: false,
        follower_load: false,
        base_tangent: false,
    };
    let link_on = |scene: &Scene, uses: Uses| {
        let (equations, tip) = ritz_codegen::builder::uncompiled_tables(
            &exact,
            order,
            ritz::BaseClass::Planar,
            translation,
            uses,
            true,
        )
        .expect("admitted");
        let kinematics = ritz::WithProjection {
            kinematics: ritz::reference::generic::GenericKinematics::new(&coordinates, order)
                .expect("order in range"),
            equations,
            tip: Some(tip),
        };
        FlexibleLink::new(&scene.link(), Box::new(kinematics), &coordinates).expect("builds")
    };
    let (mut full, mut own) = (link_on(&scene, Uses::ALL), link_on(&scene, tailored));
    assert_eq!(own.assembly(), Assembly::Projected);
    let mut rng = ritz_tests::rng(47);
    let n = full.dimension();
    let (mut worst_residual, mut worst_matrix) = (0.0f64, 0.0f64);
    for _ in 0..20 {
        let [q, v, a] = random_full_state(&mut rng, &full, &coordinates);
        let t = rng.random_range(0.0..20.0);
        let (mut r_full, mut r_own) = (DVector::zeros(n), DVector::zeros(n));
        full.residual(t, &q, &v, &a, &mut r_full);
        own.residual(t, &q, &v, &a, &mut r_own);
        worst_residual = worst_residual
            .max(norm_inf((&r_full - &r_own).as_slice()) / full.largest_residual_term());
        let (mut s_full, mut s_own) = (DMatrix::zeros(n, n), DMatrix::zeros(n, n));
        full.iteration_matrix(t, &q, &v, &a, 1e-4, 1e-2, &mut s_full);
        own.iteration_matrix(t, &q, &v, &a, 1e-4, 1e-2, &mut s_own);
        worst_matrix = worst_matrix.max((&s_full - &s_own).amax() / s_full.amax());
    }
    eprintln!(
        "tailored tables: residual {worst_residual:.1e}, iteration matrix {worst_matrix:.1e}"
    );
    assert!(worst_residual <= 1e-15, "{worst_residual:e}");
    assert!(worst_matrix <= 1e-15, "{worst_matrix:e}");
    // A follower load the tables do not hold: the Gauss points; tables that hold it serve.
    let loaded_text = format!("{text}\n[load]\nforce = [0.0, 5.0, 0.0]\nfollower = true\n");
    let loaded = scene::parse(&loaded_text, std::path::Path::new("loaded.toml")).expect("parses");
    assert_eq!(link_on(&loaded, tailored).assembly(), Assembly::GaussPoints);
    let with_follower = Uses {
        follower_load: true,
        ..tailored
    };
    assert_eq!(
        link_on(&loaded, with_follower).assembly(),
        Assembly::Projected
    );
}

/// The uncompiled path's interpreted tables weigh a fresh tangent at their operations'
/// ratio (`ProjectedEquations::tangent_cost`, 2.1 at order 3), so Newton keeps the last
/// step's matrix where the cost rule finds that cheaper: the order-3 spin-up then takes
/// more corrections than the one a step of a fresh exact tangent, and its coordinates stay
/// within 2e-8 of their largest values of the run with a fresh tangent every step
/// (measured 2.0e-9 over the 20 s `ritz run`). 4 s: the ramp's first part.
#[test]
fn the_tables_keep_matrices_as_accurate_as_fresh_tangents() {
    use ritz::simulator::integrator::{GeneralizedAlpha, Newton, State};
    let text = std::fs::read_to_string(scenes_dir().join("spin_up.toml")).expect("reads");
    let scene = scene::parse(&text, std::path::Path::new("spin_up.toml")).expect("parses");
    let trajectory = |keep: bool| {
        let (mut link, _) = tabulated_link(&scene, 3, true);
        assert_eq!(link.assembly(), Assembly::Projected);
        link.keep_matrices(keep);
        let method = GeneralizedAlpha::new(scene.simulation.rho_inf).expect("valid");
        let (q0, v0) = link.initial_state();
        let mut state = State::new(0.0, q0, v0, &mut link).expect("initial state");
        let (mut samples, mut corrections) = (Vec::new(), 0);
        for _ in 0..800 {
            let report = method
                .step(
                    &mut link,
                    &mut state,
                    scene.simulation.step,
                    &Newton::default(),
                )
                .expect("step converges");
            corrections += report.iterations;
            samples.push(state.q.clone());
        }
        (samples, corrections as f64 / 800.0)
    };
    let ((kept, kept_corrections), (fresh, fresh_corrections)) =
        (trajectory(true), trajectory(false));
    let worst = ritz_tests::largest_relative_difference(&kept, &fresh);
    eprintln!(
        "order-3 spin-up tables, 4 s: corrections a step {kept_corrections:.2} (kept \
         matrices), {fresh_corrections:.2} (fresh); largest difference {worst:.1e} of a \
         coordinate's largest value"
    );
    assert!(kept_corrections > fresh_corrections, "matrices were kept");
    assert!(worst <= 2e-8, "{worst:.2e}");
}

/// Kinematics without their generated fused table (`Kinematics::fused_stations`): the
/// fused assembly then forms it at set-up from the Jacobian and the polarised directional
/// stage, the reference of `the_generated_fused_table_matches_the_polarised_one`.
struct WithoutFusedTable(&'static (dyn Kinematics + Sync));

impl Kinematics for WithoutFusedTable {
    fn order(&self) -> usize {
        self.0.order()
    }
    fn path(&self) -> ritz::Path {
        self.0.path()
    }
    fn n_coordinates(&self) -> usize {
        self.0.n_coordinates()
    }
    fn tip(&self, q: &[f64]) -> ritz::Pose {
        self.0.tip(q)
    }
    fn at(&self, xi: f64, q: &[f64]) -> ritz::Pose {
        self.0.at(xi, q)
    }
    fn tip_jacobian(
        &self,
        q: &[f64],
        d_rotation: &mut [ritz::nalgebra::Matrix3<f64>],
        d_displacement: &mut [Vector3<f64>],
    ) -> ritz::Pose {
        self.0.tip_jacobian(q, d_rotation, d_displacement)
    }
    fn jacobian_at(
        &self,
        xi: f64,
        q: &[f64],
        d_rotation: &mut [ritz::nalgebra::Matrix3<f64>],
        d_displacement: &mut [Vector3<f64>],
    ) -> ritz::Pose {
        self.0.jacobian_at(xi, q, d_rotation, d_displacement)
    }
    fn directional_at(&self, xi: f64, q: &[f64], v: &[f64]) -> Option<[ritz::Pose; 3]> {
        self.0.directional_at(xi, q, v)
    }
    fn next_term(&self, q: &[f64]) -> Option<ritz::Pose> {
        self.0.next_term(q)
    }
}

/// The generated fused table (the exact series' Taylor coefficients at each station,
/// rounded once) against the one the fused assembly forms from the generated Jacobian and
/// the polarised directional stage, on every shipped scene on the fused assembly: the
/// residual and the exact iteration matrix at random states agree to round-off of their
/// scales.
#[test]
fn the_generated_fused_table_matches_the_polarised_one() {
    let mut rng = ritz_tests::rng(47);
    let (mut cases, mut worst_residual, mut worst_matrix) = (0, 0.0f64, 0.0f64);
    for (name, scene, kinematics, coordinates) in shipped() {
        if kinematics.fused_stations().is_none() {
            continue;
        }
        let mut generated =
            FlexibleLink::new(&scene.link(), Box::new(kinematics), coordinates).expect("builds");
        let mut polarised = FlexibleLink::new(
            &scene.link(),
            Box::new(WithoutFusedTable(kinematics)),
            coordinates,
        )
        .expect("builds");
        assert_eq!(generated.assembly(), Assembly::Fused, "{name}");
        assert_eq!(polarised.assembly(), Assembly::Fused, "{name}");
        assert!(generated.runs_on_generated_fused_table(), "{name}");
        assert!(!polarised.runs_on_generated_fused_table(), "{name}");
        cases += 1;
        let n = generated.dimension();
        for _ in 0..10 {
            let [q, v, a] = random_full_state(&mut rng, &generated, coordinates);
            let t = rng.random_range(0.0..2.0);
            let (mut r_g, mut r_p) = (DVector::zeros(n), DVector::zeros(n));
            generated.residual(t, &q, &v, &a, &mut r_g);
            polarised.residual(t, &q, &v, &a, &mut r_p);
            let scale = polarised.largest_residual_term();
            worst_residual = worst_residual.max((&r_g - &r_p).amax() / scale);
            let (mut s_g, mut s_p) = (DMatrix::zeros(n, n), DMatrix::zeros(n, n));
            generated.iteration_matrix(t, &q, &v, &a, 1e4, 1e2, &mut s_g);
            polarised.iteration_matrix(t, &q, &v, &a, 1e4, 1e2, &mut s_p);
            worst_matrix = worst_matrix.max((&s_g - &s_p).amax() / s_p.amax());
        }
    }
    eprintln!(
        "{cases} scenes on the generated fused table: residual within {worst_residual:.2e} of \
         its largest term, iteration matrix within {worst_matrix:.2e} of its largest entry"
    );
    assert!(cases >= 1, "the arm runs on the fused assembly");
    assert!(worst_residual <= 1e-13, "{worst_residual:e}");
    assert!(worst_matrix <= 1e-13, "{worst_matrix:e}");
}

/// The generated `stations_at` (each first stage run once for all stations) gives, at the
/// Gauss points and the tip, what `directional_at` and `jacobian_at` give station by
/// station, to the bit, for every shipped scene's model (the poses alone when no Jacobian
/// is asked for).
#[test]
fn generated_stations_at_once_equal_each_station() {
    let mut rng = ritz_tests::rng(53);
    let mut models = 0;
    for (name, scene, kinematics, coordinates) in shipped() {
        let n = coordinates.len();
        let xis: Vec<f64> = ritz::simulator::dynamics::gauss_legendre(14)
            .into_iter()
            .map(|(xi, _)| xi)
            .chain([1.0])
            .collect();
        let count = xis.len();
        let [q, v, _] = random_state(&mut rng, coordinates);
        let mut poses = vec![[ritz::Pose::identity(); 3]; count];
        let mut d_rotation = vec![ritz::nalgebra::Matrix3::zeros(); n * count];
        let mut d_displacement = vec![Vector3::zeros(); n * count];
        assert!(
            kinematics.stations_at(
                &xis,
                &q,
                &v,
                &mut poses,
                &mut d_rotation,
                &mut d_displacement
            ),
            "{name}: a compiled model with dynamics shares its stages"
        );
        let mut poses_alone = vec![[ritz::Pose::identity(); 3]; count];
        assert!(kinematics.stations_at(&xis, &q, &v, &mut poses_alone, &mut [], &mut []));
        for (k, &xi) in xis.iter().enumerate() {
            let directional = kinematics.directional_at(xi, &q, &v).expect("dynamics");
            let (mut r, mut u) = (
                vec![ritz::nalgebra::Matrix3::zeros(); n],
                vec![Vector3::zeros(); n],
            );
            kinematics.jacobian_at(xi, &q, &mut r, &mut u);
            assert_eq!(poses[k], directional, "{name} at ξ = {xi}");
            assert_eq!(poses_alone[k], directional, "{name} at ξ = {xi}");
            assert_eq!(
                &d_rotation[k * n..(k + 1) * n],
                &r[..],
                "{name} at ξ = {xi}"
            );
            assert_eq!(
                &d_displacement[k * n..(k + 1) * n],
                &u[..],
                "{name} at ξ = {xi}"
            );
        }
        models += 1;
        let _ = scene;
    }
    assert!(models >= 5, "{models}");
}

/// The Gauss-point path's exact tangent at orders 3 to 5 from the Hessian table
/// (`hessian.rs`), against the same tangent polarised at each state (≤ 1e-12 of its
/// largest entry) and against central differences of the residual (≤ 1e-6), on demo_arm
/// (shear, rotary inertia, payload, gravity, damping; both hubs; no, dead and follower
/// loads): on the generic evaluator, and at order 3 on the compiled model's `stations_at`.
#[test]
fn the_hessian_table_gives_the_polarised_tangent() {
    let model = &ritz_tests::built::demo_arm::MODEL;
    let compiled = ritz_tests::demo_arm_compiled(3);
    let generic = ritz_tests::demo_arm_generic;
    let mut rng = ritz_tests::rng(21);
    for order in [3, 4, 5] {
        let (mut worst_polarised, mut worst_numeric) = (0.0f64, 0.0f64);
        for motion in MOTIONS {
            for load in LOADS {
                let link = demo_link(motion, load);
                let mut links = Vec::new();
                // The generic evaluator has no projected equations: at order 3 the table
                // comes with it, for Newton (`HessianTable::serves_newton`); above, on
                // first use.
                let mut table =
                    FlexibleLink::new(&link, generic(order), model.coordinates).expect("builds");
                assert_eq!(table.has_hessian_table(), order == 3);
                assert!(table.use_hessian_table());
                assert_eq!(table.exact_tangent(), order == 3);
                let mut polarised =
                    FlexibleLink::new(&link, generic(order), model.coordinates).expect("builds");
                polarised.use_gauss_points();
                assert!(!polarised.has_hessian_table() && !polarised.exact_tangent());
                links.push((table, polarised));
                if order == 3 {
                    let mut table = FlexibleLink::new(&link, Box::new(compiled), model.coordinates)
                        .expect("builds");
                    assert!(table.use_hessian_table(), "order 3");
                    assert_eq!(table.assembly(), Assembly::GaussPoints);
                    let mut polarised =
                        FlexibleLink::new(&link, Box::new(compiled), model.coordinates)
                            .expect("builds");
                    polarised.use_gauss_points();
                    links.push((table, polarised));
                }
                for (mut table, polarised) in links {
                    let dimension = table.dimension();
                    for _ in 0..3 {
                        let [q, v, a] = random_full_state(&mut rng, &table, model.coordinates);
                        let t = rng.random_range(0.1..3.0);
                        for (cq, cv) in [(0.3e-4, 0.6e-2), (1.0, 1.0)] {
                            let mut from_table = DMatrix::zeros(dimension, dimension);
                            table.exact_gauss_iteration_matrix(
                                t,
                                &q,
                                &v,
                                &a,
                                cq,
                                cv,
                                &mut from_table,
                            );
                            let mut reference = DMatrix::zeros(dimension, dimension);
                            polarised.exact_gauss_iteration_matrix(
                                t,
                                &q,
                                &v,
                                &a,
                                cq,
                                cv,
                                &mut reference,
                            );
                            let mut numeric = DMatrix::zeros(dimension, dimension);
                            finite_difference_iteration_matrix(
                                &mut table,
                                t,
                                &q,
                                &v,
                                &a,
                                cq,
                                cv,
                                &mut numeric,
                            );
                            let scale = reference.amax();
                            worst_polarised =
                                worst_polarised.max((&from_table - &reference).amax() / scale);
                            worst_numeric =
                                worst_numeric.max((&from_table - &numeric).amax() / scale);
                        }
                    }
                }
            }
        }
        eprintln!(
            "demo_arm order {order}, Hessian table: against the polarised tangent \
             {worst_polarised:.2e}, against central differences {worst_numeric:.2e}"
        );
        assert!(
            worst_polarised <= 1e-12,
            "order {order}: {worst_polarised:e}"
        );
        assert!(worst_numeric <= 1e-6, "order {order}: {worst_numeric:e}");
    }
}
