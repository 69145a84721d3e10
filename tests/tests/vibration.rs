//! Small vibrations about an equilibrium (`ritz::simulator::vibration`) against
//! independent references: the Euler–Bernoulli cantilever's frequency equation
//! `cos β cosh β = −1`, solved here by Newton's method.

use ritz::scene;
use ritz::simulator::dynamics::FlexibleLink;
use ritz::simulator::statics::{self, StaticSettings};

/// The linearised link of `text` (a scene) about its static equilibrium, on the generic
/// evaluator at its order: the frequencies `Im s > 0`, ascending, rad/s.
fn frequencies(text: &str) -> Vec<f64> {
    let scene = scene::parse(text, std::path::Path::new("modes.toml")).expect("parses");
    let coordinates = ritz_codegen::series::runtime_coordinates(&scene.model.field_specs());
    let kinematics =
        ritz::reference::generic::GenericKinematics::new(&coordinates, scene.model.order)
            .expect("order");
    let problem = statics::static_link(&scene.link()).expect("a static problem");
    let mut link = FlexibleLink::new(&problem, Box::new(kinematics), &coordinates).expect("builds");
    let q = statics::equilibrium(&mut link, &StaticSettings::default())
        .expect("converges")
        .q;
    let pairs = link.linearise(&q).eigenpairs().expect("M regular");
    let mut f: Vec<f64> = pairs
        .iter()
        .filter(|p| p.value.im > 0.0)
        .map(|p| p.value.im)
        .collect();
    f.sort_by(f64::total_cmp);
    f
}

/// The first roots of `cos β cosh β + 1 = 0`, by Newton from `(k − ½) π`.
fn cantilever_roots(count: usize) -> Vec<f64> {
    (1..=count)
        .map(|k| {
            let mut b = (k as f64 - 0.5) * std::f64::consts::PI;
            for _ in 0..50 {
                let f = b.cos() * b.cosh() + 1.0;
                let df = -b.sin() * b.cosh() + b.cos() * b.sinh();
                b -= f / df;
            }
            b
        })
        .collect()
}

#[test]
fn the_non_rotating_cantilever_has_the_euler_bernoulli_frequencies() {
    // EI = 2, ρA = 0.5, L = 1.5: ω_k = (β_k / L)² √(EI/ρA).
    let roots = cantilever_roots(4);
    let exact: Vec<f64> = roots.iter().map(|b| (b / 1.5).powi(2) * 2.0).collect();
    let mut last = Vec::new();
    for modes in [6, 8, 10, 12] {
        let text = format!(
            "[beam]\nlength = 1.5\nrho_a = 0.5\nei = [2.0, 2.0]\n\
             [model]\norder = 1\nmodes = {modes}\neffects = [\"bending_z\"]\n\
             [simulation]\nduration = 1.0\nstep = 0.1\n"
        );
        let f = frequencies(&text);
        let errors: Vec<f64> = (0..4).map(|k| (f[k] - exact[k]) / exact[k]).collect();
        let shown: Vec<String> = errors.iter().map(|e| format!("{e:.2e}")).collect();
        println!("{modes:2} modes: relative errors {}", shown.join(", "));
        // Rayleigh–Ritz: from above, to the eigenproblem's round-off (the integrated
        // Legendre basis is ill-conditioned at many modes: about 1e-10 here).
        assert!(errors.iter().all(|&e| e > -1e-10), "{errors:?}");
        last = errors;
    }
    // 12 modes, measured: 8.8e-11, −6.5e-13, 7.0e-13 (round-off), 7.3e-8 (bounds about
    // 10×).
    for (k, bound) in [1e-9, 1e-11, 1e-11, 8e-7].into_iter().enumerate() {
        assert!(last[k].abs() < bound, "mode {}: {:e}", k + 1, last[k]);
    }
}

/// The flapwise frequencies `ω √(ρA L⁴/EI)` of the uniform rotating cantilever (no hub
/// radius) at the rate `γ = Ω √(ρA L⁴/EI)`, by an independent Rayleigh–Ritz on the
/// classical linear equation `EI w'''' − (T w')' = ρA ω² w`, `T = ρA Ω² (L² − x²)/2`:
/// displacement trial functions `x² P_k(2x − 1)` (`k < terms`, shifted Legendre), the
/// integrals by a 48-point Gauss rule (exact for these polynomials), `K φ = λ² M φ` by
/// Cholesky. No ritz kinematics.
fn rotating_flap_reference(gamma: f64, terms: usize) -> Vec<f64> {
    flap_reference(gamma, 0.0, terms)
}

/// [`rotating_flap_reference`] with a tip mass `mass` (no rotary inertia): `m w(1)²` in
/// the mass, `m Ω² L` in the tension.
fn flap_reference(gamma: f64, mass: f64, terms: usize) -> Vec<f64> {
    let rule = ritz::simulator::dynamics::gauss_legendre(48);
    // (φ, φ', φ'') of x² P_k(2x − 1).
    let trial = |x: f64| -> Vec<[f64; 3]> {
        shifted_legendre(x, terms)
            .iter()
            .map(|p| {
                [
                    x * x * p[0],
                    2.0 * x * p[0] + x * x * p[1],
                    2.0 * p[0] + 4.0 * x * p[1] + x * x * p[2],
                ]
            })
            .collect()
    };
    let mut k = ritz::nalgebra::DMatrix::<f64>::zeros(terms, terms);
    let mut m = ritz::nalgebra::DMatrix::<f64>::zeros(terms, terms);
    for &(x, w) in &rule {
        let phi = trial(x);
        let tension = gamma * gamma * (0.5 * (1.0 - x * x) + mass);
        for i in 0..terms {
            for j in 0..terms {
                k[(i, j)] += w * (phi[i][2] * phi[j][2] + tension * phi[i][1] * phi[j][1]);
                m[(i, j)] += w * phi[i][0] * phi[j][0];
            }
        }
    }
    let tip = trial(1.0);
    for i in 0..terms {
        for j in 0..terms {
            m[(i, j)] += mass * tip[i][0] * tip[j][0];
        }
    }
    generalized_frequencies(&k, &m)
}

fn rotating(effect: &str, gamma: f64) -> String {
    format!(
        "[beam]\nlength = 1.0\nrho_a = 1.0\nei = [1.0, 1.0]\n\
         [model]\norder = 2\nmodes = 10\neffects = [\"{effect}\"]\n\
         [hub]\nmotion = {{ kind = \"constant_rate\", rate = {gamma} }}\n\
         [simulation]\nduration = 1.0\nstep = 0.1\n"
    )
}

#[test]
fn the_rotating_cantilever_stiffens_in_flap_and_in_lag() {
    // Lag (in plane) of the inextensible beam: ω_lag² = ω_flap² − Ω², mode by mode (the
    // in-plane centrifugal term −ρA Ω² v; no Coriolis coupling at the straight state).
    let mut worst: f64 = 0.0;
    for gamma in [0.0, 1.0, 2.0, 5.0, 10.0] {
        let reference = rotating_flap_reference(gamma, 16);
        let flap = frequencies(&rotating("bending_y", gamma));
        let lag = frequencies(&rotating("bending_z", gamma));
        let mut row = format!("γ = {gamma:4}:");
        for k in 0..3 {
            let lag_reference = (reference[k].powi(2) - gamma * gamma).sqrt();
            let (ef, el) = (
                (flap[k] - reference[k]) / reference[k],
                (lag[k] - lag_reference) / lag_reference,
            );
            row += &format!(
                " flap {:.6} ({ef:.1e}), lag {:.6} ({el:.1e});",
                flap[k], lag[k]
            );
            worst = worst.max(ef.abs()).max(el.abs());
        }
        println!("{row}");
    }
    println!("largest relative difference {worst:.2e}");
    // Measured 1.1e-8 (the third modes at γ = 10).
    assert!(worst < 1.2e-7, "{worst:e}");
}

/// `P_k(2x − 1)` and its first two `x`-derivatives for `k < terms`.
fn shifted_legendre(x: f64, terms: usize) -> Vec<[f64; 3]> {
    let y = 2.0 * x - 1.0;
    let (mut p, mut dp, mut ddp) = (vec![1.0, y], vec![0.0, 1.0], vec![0.0, 0.0]);
    for k in 1..terms {
        let kf = k as f64;
        p.push(((2.0 * kf + 1.0) * y * p[k] - kf * p[k - 1]) / (kf + 1.0));
        dp.push(((2.0 * kf + 1.0) * (p[k] + y * dp[k]) - kf * dp[k - 1]) / (kf + 1.0));
        ddp.push(((2.0 * kf + 1.0) * (2.0 * dp[k] + y * ddp[k]) - kf * ddp[k - 1]) / (kf + 1.0));
    }
    (0..terms)
        .map(|k| [p[k], 2.0 * dp[k], 4.0 * ddp[k]])
        .collect()
}

/// `√λ` of `K φ = λ M φ` (symmetric, `M` positive definite), ascending.
fn generalized_frequencies(
    k: &ritz::nalgebra::DMatrix<f64>,
    m: &ritz::nalgebra::DMatrix<f64>,
) -> Vec<f64> {
    let l_inv = m
        .clone()
        .cholesky()
        .expect("M is positive definite")
        .l()
        .try_inverse()
        .expect("regular");
    let reduced = &l_inv * k * l_inv.transpose();
    let mut values: Vec<f64> =
        ritz::nalgebra::SymmetricEigen::new((&reduced + reduced.transpose()) * 0.5)
            .eigenvalues
            .iter()
            .map(|&l| l.sqrt())
            .collect();
    values.sort_by(f64::total_cmp);
    values
}

/// The Timoshenko cantilever's frequencies by an independent Rayleigh–Ritz on
/// `T = ½∫(ρA ẇ² + ρI ψ̇²)`, `U = ½∫(EI ψ'² + κGA (w' − ψ)²)` (`L = 1`), with
/// `w, ψ ∈ span{x P_k(2x − 1)}`: no ritz kinematics.
fn timoshenko_reference(ei: f64, kga: f64, rho_a: f64, rho_i: f64, terms: usize) -> Vec<f64> {
    let rule = ritz::simulator::dynamics::gauss_legendre(48);
    let size = 2 * terms;
    let mut k = ritz::nalgebra::DMatrix::<f64>::zeros(size, size);
    let mut m = ritz::nalgebra::DMatrix::<f64>::zeros(size, size);
    for &(x, weight) in &rule {
        // (φ, φ') of x P_k: w in 0..terms, ψ in terms..2 terms.
        let p = shifted_legendre(x, terms);
        let phi: Vec<[f64; 2]> = p.iter().map(|p| [x * p[0], p[0] + x * p[1]]).collect();
        for a in 0..size {
            for b in 0..size {
                let (fa, fb) = (phi[a % terms], phi[b % terms]);
                let (wa, wb) = (a < terms, b < terms);
                // w' − ψ of each trial function.
                let shear = |f: [f64; 2], w: bool| if w { f[1] } else { -f[0] };
                let mut stiffness = kga * shear(fa, wa) * shear(fb, wb);
                let mut mass = 0.0;
                if !wa && !wb {
                    stiffness += ei * fa[1] * fb[1];
                    mass += rho_i * fa[0] * fb[0];
                }
                if wa && wb {
                    mass += rho_a * fa[0] * fb[0];
                }
                k[(a, b)] += weight * stiffness;
                m[(a, b)] += weight * mass;
            }
        }
    }
    generalized_frequencies(&k, &m)
}

#[test]
fn the_timoshenko_cantilever_with_shear_and_rotary_inertia() {
    // EI/(κGA L²) = 0.01 and ρI/(ρA L²) = 1e-3: shear and rotary inertia lower the first
    // frequencies by 2.5 %, 14 % and 26 % against Euler–Bernoulli.
    let (ei, kga, rho_a, rho_i) = (1.0, 100.0, 1.0, 1e-3);
    let reference = timoshenko_reference(ei, kga, rho_a, rho_i, 16);
    let text = format!(
        "[beam]\nlength = 1.0\nrho_a = {rho_a}\nrho_i = [{}, {rho_i}, {rho_i}]\nei = [{ei}, {ei}]\nkga = [{kga}, {kga}]\n\
         [model]\norder = 1\nmodes = 10\neffects = [\"bending_z\", \"shear\", \"rotary_inertia\"]\n\
         [simulation]\nduration = 1.0\nstep = 0.1\n",
        2.0 * rho_i
    );
    let f = frequencies(&text);
    let roots = cantilever_roots(3);
    let mut worst: f64 = 0.0;
    for k in 0..3 {
        let error = (f[k] - reference[k]) / reference[k];
        let euler = roots[k].powi(2);
        println!(
            "mode {}: {:.9} rad/s, reference {:.9} ({error:.1e}); Euler–Bernoulli {euler:.6}",
            k + 1,
            f[k],
            reference[k]
        );
        worst = worst.max(error.abs());
    }
    // Measured 8.8e-9 (the third mode).
    assert!(worst < 1e-7, "{worst:e}");
}

#[test]
fn a_tip_mass_on_the_rotating_cantilever() {
    // Flap with a tip mass m (no rotary inertia): the reference adds m w(1)² to the mass
    // and the tip mass's centrifugal pull m Ω² L to the tension.
    let (mass, terms) = (0.5, 16);
    let mut worst: f64 = 0.0;
    for gamma in [0.0, 2.0, 6.0] {
        let reference = flap_reference(gamma, mass, terms);
        let text = format!(
            "[beam]\nlength = 1.0\nrho_a = 1.0\nei = [1.0, 1.0]\n\
             [model]\norder = 2\nmodes = 10\neffects = [\"bending_y\", \"payload\"]\n\
             [payload]\nmass = {mass}\n\
             [hub]\nmotion = {{ kind = \"constant_rate\", rate = {gamma} }}\n\
             [simulation]\nduration = 1.0\nstep = 0.1\n"
        );
        let f = frequencies(&text);
        for k in 0..3 {
            let error = (f[k] - reference[k]) / reference[k];
            worst = worst.max(error.abs());
        }
        println!(
            "γ = {gamma}: flap with a tip mass {:.6} {:.6} {:.6}, reference {:.6} {:.6} {:.6}",
            f[0], f[1], f[2], reference[0], reference[1], reference[2]
        );
    }
    println!("largest relative difference {worst:.2e}");
    // Measured 2.4e-9.
    assert!(worst < 2.5e-8, "{worst:e}");
}

/// A round section's bending frequencies come in equal pairs (`bending_y` with
/// `bending_z`): each pair's two modes are independent, not one vector twice.
#[test]
fn a_repeated_frequency_has_two_independent_modes() {
    let text = "[beam]\nlength = 1.0\nrho_a = 1.0\nei = [1.0, 1.0]\n\
                [model]\norder = 1\nmodes = 3\neffects = [\"bending_y\", \"bending_z\"]\n\
                [simulation]\nduration = 1.0\nstep = 0.1\n";
    let scene = scene::parse(text, std::path::Path::new("round.toml")).expect("parses");
    let coordinates = ritz_codegen::series::runtime_coordinates(&scene.model.field_specs());
    let kinematics =
        ritz::reference::generic::GenericKinematics::new(&coordinates, 1).expect("order");
    let mut link =
        FlexibleLink::new(&scene.link(), Box::new(kinematics), &coordinates).expect("builds");
    let q = ritz::nalgebra::DVector::zeros(link.dimension());
    let mut pairs: Vec<_> = link
        .linearise(&q)
        .eigenpairs()
        .expect("M regular")
        .into_iter()
        .filter(|p| p.value.im > 0.0)
        .collect();
    pairs.sort_by(|a, b| a.value.im.total_cmp(&b.value.im));
    let mut worst: f64 = 0.0;
    for pair in pairs.chunks(2).take(2) {
        let (a, b) = (&pair[0], &pair[1]);
        assert!(
            (a.value.im - b.value.im).abs() < 1e-9 * a.value.im,
            "a pair"
        );
        let overlap = a.mode.dotc(&b.mode).norm() / (a.mode.norm() * b.mode.norm());
        worst = worst.max(overlap);
    }
    println!("largest overlap of a pair's modes {worst:.2e}");
    // Orthogonal to round-off (measured 7.7e-17); one vector twice gives 1.
    assert!(worst < 1e-12, "{worst:e}");
}
