//! Integration tests of `ritz modes`: frequencies against the Euler–Bernoulli closed form
//! and against the spectral peak of a free-vibration `ritz run`, the sweep and its files,
//! the torque-driven hub's note, the unstable linear spin-up, and every bad argument.

use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("ritz-modes-{}-{name}", std::process::id()));
    let _ = fs::remove_dir_all(&dir);
    fs::create_dir_all(&dir).expect("temporary directory");
    dir
}

fn ritz(cwd: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_ritz"))
        .args(args)
        .current_dir(cwd)
        .output()
        .expect("ritz runs")
}

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8(bytes.to_vec()).expect("UTF-8")
}

fn json(output: &Output) -> serde_json::Value {
    assert_eq!(output.status.code(), Some(0), "{}", text(&output.stderr));
    let out = text(&output.stdout);
    assert_eq!(out.lines().count(), 1, "one JSON line expected: {out:?}");
    serde_json::from_str(&out).expect("stdout is JSON")
}

fn numbers(value: &serde_json::Value) -> Vec<f64> {
    value
        .as_array()
        .expect("an array")
        .iter()
        .map(|x| x.as_f64().expect("a number"))
        .collect()
}

const BEAM: &str = "title = \"Cantilever\"\n[beam]\nlength = 1.0\nrho_a = 1.0\nei = [1.0, 1.0]\n\
    [model]\norder = 2\nmodes = 3\neffects = [\"bending_z\"]\n\
    [hub]\nmotion = { kind = \"fixed\" }\n";

#[test]
fn the_cantilever_s_first_frequency_is_the_euler_bernoulli_one() {
    // β₁ = 1.8751040687119611 (the first root of cos β cosh β = −1): ω₁ = β₁² √(EI/ρA L⁴).
    let dir = scratch("cantilever");
    let scene = format!("{BEAM}[simulation]\nduration = 1.0\nstep = 0.01\n");
    fs::write(dir.join("c.toml"), scene).expect("scene");
    let object = json(&ritz(&dir, &["modes", "c.toml", "--json"]));
    let f = numbers(&object["frequencies"]);
    assert_eq!(f.len(), 3);
    let exact = 1.875_104_068_711_961_f64.powi(2);
    let error = (f[0] - exact) / exact;
    println!("ω₁ = {} against {exact}: {error:.2e} (three modes)", f[0]);
    // Three curvature modes (measured 3.0e-4, from above).
    assert!(error > 0.0 && error < 4e-4, "{error:e}");
    assert_eq!(object["stable"], true);
    assert!(numbers(&object["real_eigenvalues"]).is_empty());
    let modes = object["modes"].as_array().expect("modes");
    assert_eq!(modes.len(), 3);
    let tip = numbers(&modes[0]["tip"]);
    assert!(tip[1].abs() > 0.0 && tip[2] == 0.0, "{tip:?}");
    assert_eq!(numbers(&modes[0]["q"]).len(), 3);
    // Standing modes: imaginary parts at round-off (measured 1.3e-16; the largest
    // coordinate is 1).
    let imaginary = modes
        .iter()
        .flat_map(|m| {
            numbers(&m["q_imag"])
                .into_iter()
                .chain(numbers(&m["tip_imag"]))
        })
        .fold(0.0_f64, |a, x| a.max(x.abs()));
    println!("largest imaginary part of a standing mode {imaginary:.1e}");
    assert!(imaginary < 1e-14, "{imaginary:e}");
}

#[test]
fn a_gyroscopic_mode_reports_its_imaginary_parts() {
    // Turning, deflected in and out of plane by a tip load: Coriolis couples the modes.
    let dir = scratch("gyroscopic");
    let scene = "[beam]\nlength = 1.0\nrho_a = 1.0\nei = [1.0, 1.0]\n\
        [model]\norder = 3\nmodes = 3\neffects = [\"bending_z\", \"bending_y\"]\n\
        [hub]\nmotion = { kind = \"constant_rate\", rate = 3.0 }\n\
        [load]\nforce = [0.0, 1.5, 1.5]\n[simulation]\nduration = 1.0\nstep = 0.1\n";
    fs::write(dir.join("g.toml"), scene).expect("scene");
    let object = json(&ritz(&dir, &["modes", "g.toml", "--json"]));
    let modes = object["modes"].as_array().expect("modes");
    let largest = |key: &str| {
        modes
            .iter()
            .flat_map(|m| numbers(&m[key]))
            .fold(0.0_f64, |a, x| a.max(x.abs()))
    };
    println!(
        "largest |q_imag| {:.3e}, |tip_imag| {:.3e}",
        largest("q_imag"),
        largest("tip_imag")
    );
    // Measured 0.62 (the runtime's test checks the complex modes solve the eigenproblem).
    assert!(largest("q_imag") > 0.1 && largest("tip_imag") > 0.0);
    assert!(modes.iter().all(|m| numbers(&m["q_imag"]).len() == 6));
}

#[test]
fn the_frequency_is_the_spectral_peak_of_a_free_vibration_run() {
    // A small release in the lowest mode (linear regime), 40 periods at h = 1 ms: the tip's
    // period from its zero crossings; generalized-α with ρ∞ = 1 lengthens it by about
    // (ω h)²/12 ≈ 1e-6.
    let dir = scratch("spectrum");
    let scene = format!(
        "{BEAM}[initial]\ntip_rotation = 1e-4\n[simulation]\nduration = 72.0\nstep = 0.001\nrho_inf = 1.0\n"
    );
    fs::write(dir.join("c.toml"), scene).expect("scene");
    let modes = json(&ritz(&dir, &["modes", "c.toml", "--json"]));
    let omega = numbers(&modes["frequencies"])[0];
    let run = ritz(&dir, &["run", "c.toml", "--out", "run"]);
    assert_eq!(run.status.code(), Some(0), "{}", text(&run.stderr));
    let series = fs::read_to_string(dir.join("run/series.csv")).expect("series");
    let mut lines = series.lines();
    let header: Vec<&str> = lines.next().expect("header").split(',').collect();
    let column = header.iter().position(|&h| h == "tip_u2").expect("tip_u2");
    let rows: Vec<(f64, f64)> = lines
        .map(|l| {
            let v: Vec<f64> = l.split(',').map(|x| x.parse().expect("number")).collect();
            (v[0], v[column])
        })
        .collect();
    // Downward zero crossings, linearly interpolated.
    let crossings: Vec<f64> = rows
        .windows(2)
        .filter(|w| w[0].1 > 0.0 && w[1].1 <= 0.0)
        .map(|w| w[0].0 + (w[1].0 - w[0].0) * w[0].1 / (w[0].1 - w[1].1))
        .collect();
    let periods = (crossings.len() - 1) as f64;
    let measured = std::f64::consts::TAU * periods / (crossings.last().unwrap() - crossings[0]);
    let error = (measured - omega) / omega;
    println!(
        "ritz modes ω₁ = {omega:.9}; free vibration {measured:.9} over {periods} periods: {error:.2e}"
    );
    assert!(periods >= 30.0, "{periods}");
    assert!(error.abs() < 1e-5, "{error:e}");
}

#[test]
fn a_sweep_writes_the_campbell_diagram_and_the_same_object() {
    let dir = scratch("sweep");
    let scene = root().join("scenes/spin_up.toml");
    let scene = scene.to_str().expect("UTF-8 path");
    let output = ritz(
        &dir,
        &["modes", scene, "--rate", "0:6:2.5", "--json", "--out", "o"],
    );
    let object = json(&output);
    let sweep = object["sweep"].as_array().expect("a sweep");
    let rates: Vec<f64> = sweep.iter().map(|r| r["rate"].as_f64().unwrap()).collect();
    assert_eq!(rates, [0.0, 2.5, 5.0, 6.0]);
    let first: Vec<f64> = sweep
        .iter()
        .map(|r| numbers(&r["frequencies"])[0])
        .collect();
    println!("first frequency against the rate: {first:?}");
    // Centrifugal stiffening: the first frequency rises with the rate.
    assert!(first.windows(2).all(|w| w[1] > w[0]), "{first:?}");
    let written: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(dir.join("o/modes.json")).expect("modes.json"))
            .expect("JSON");
    assert_eq!(written, object);
    let svg = fs::read_to_string(dir.join("o/campbell.svg")).expect("campbell.svg");
    assert!(
        svg.starts_with("<svg") && svg.contains("Campbell"),
        "{svg:.200}"
    );
}

#[test]
fn the_linear_spin_up_is_unstable_at_its_final_rate() {
    // Order 1 carries no centrifugal stiffening: at 6 rad/s the first bending mode softens
    // through zero (why spin_up_linear diverges), a real pair ±s.
    let dir = scratch("linear");
    let scene = root().join("scenes/spin_up_linear.toml");
    let object = json(&ritz(&dir, &["modes", scene.to_str().unwrap(), "--json"]));
    assert_eq!(object["stable"], false);
    let real = numbers(&object["real_eigenvalues"]);
    assert_eq!(real.len(), 2, "{real:?}");
    assert!((real[0] + real[1]).abs() < 1e-9 * real[1], "{real:?}");
}

#[test]
fn a_torque_driven_hub_s_free_rotation_is_left_out_with_a_note() {
    let dir = scratch("torque");
    let scene = root().join("scenes/arm_payload_gravity.toml");
    let output = ritz(
        &dir,
        &["modes", scene.to_str().unwrap(), "--json", "--count", "9"],
    );
    let object = json(&output);
    assert!(
        text(&output.stderr).contains("free rotation"),
        "{}",
        text(&output.stderr)
    );
    let f = numbers(&object["frequencies"]);
    assert_eq!(f.len(), 9);
    assert!(f[0] > 1.0, "{f:?}");
}

#[test]
fn bad_arguments_exit_2_with_one_line_and_write_nothing() {
    let dir = scratch("bad");
    let scene = format!("{BEAM}[simulation]\nduration = 1.0\nstep = 0.01\n");
    fs::write(dir.join("c.toml"), scene).expect("scene");
    fs::write(dir.join("file"), "").expect("a file");
    for args in [
        &["--count", "0"][..],
        &["--count", "4"][..],
        &["--rate", "x"][..],
        &["--rate", "2:1:1"][..],
        &["--rate", "0:1:0"][..],
        &["--rate", "0:1:-1"][..],
        &["--rate", "0:1e6:1"][..],
        &["--rate", "nan"][..],
        &["--rate", "1:2"][..],
        &["--out", "file"][..],
    ] {
        let mut all = vec!["modes", "c.toml", "--out", "o"];
        if args[0] == "--out" {
            all.truncate(2);
        }
        all.extend_from_slice(args);
        let output = ritz(&dir, &all);
        assert_eq!(output.status.code(), Some(2), "{args:?}");
        let err = text(&output.stderr);
        assert_eq!(err.lines().count(), 1, "{args:?}: {err:?}");
        assert!(err.starts_with("error: "), "{err:?}");
        assert!(text(&output.stdout).is_empty(), "{args:?}");
        assert!(!dir.join("o").exists(), "{args:?} wrote o/");
    }
}

#[test]
fn no_equilibrium_exits_1_with_one_line_and_writes_nothing() {
    // A load that overflows: every increment's residual is infinite, down to 1/1024.
    let dir = scratch("failed");
    let scene = format!(
        "{BEAM}[load]\nforce = [0.0, 1e300, 0.0]\n[simulation]\nduration = 1.0\nstep = 0.01\n"
    );
    fs::write(dir.join("c.toml"), scene).expect("scene");
    let output = ritz(&dir, &["modes", "c.toml", "--out", "o"]);
    assert_eq!(output.status.code(), Some(1), "{}", text(&output.stderr));
    let err = text(&output.stderr);
    assert_eq!(err.lines().count(), 1, "{err:?}");
    assert!(
        err.contains("no static equilibrium found at load factor"),
        "{err:?}"
    );
    assert!(!dir.join("o").exists());
}

#[test]
fn a_sweep_through_rates_without_an_equilibrium_exits_2() {
    // Gravity in the plane of rotation: no relative equilibrium at any rate but 0.
    let dir = scratch("sweep-gravity");
    let scene = format!("{BEAM}[simulation]\nduration = 1.0\nstep = 0.01\n").replace(
        "effects = [\"bending_z\"]",
        "effects = [\"bending_z\", \"gravity\"]",
    ) + "[gravity]\ng = [9.81, 0.0, 0.0]\n";
    fs::write(dir.join("c.toml"), scene).expect("scene");
    let output = ritz(&dir, &["modes", "c.toml", "--rate", "0:4:2", "--out", "o"]);
    assert_eq!(output.status.code(), Some(2));
    let err = text(&output.stderr);
    assert!(
        err.contains("at rate 2 rad/s") && err.contains("no relative equilibrium"),
        "{err}"
    );
    assert!(!dir.join("o").exists());
}
