//! Integration tests of `ritz static`: the JSON object and the files it writes, the
//! published elastica, the hub's holding torque against the moment balance, and every
//! bad-input and failure path (exit 2 or 1, one line on stderr, nothing written).

use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("ritz-static-{}-{name}", std::process::id()));
    let _ = fs::remove_dir_all(&dir);
    fs::create_dir_all(&dir).expect("temporary directory");
    dir
}

fn ritz_static(cwd: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_ritz"))
        .arg("static")
        .args(args)
        .current_dir(cwd)
        .output()
        .expect("ritz runs")
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8(bytes.to_vec()).expect("UTF-8")
}

/// A planar cantilever of length 2 m, `EI = 3`, under a dead tip force `P` along `e2`
/// (`PL²/EI = 4P/3`), at `order` with `modes`, and `extra` TOML appended.
fn cantilever(force: f64, order: usize, modes: usize, hub: &str, extra: &str) -> String {
    format!(
        "title = \"Cantilever\"\n[beam]\nlength = 2.0\nrho_a = 1.0\nei = [1.0, 3.0]\n\
         [model]\norder = {order}\nmodes = {modes}\neffects = [\"bending_z\"]\n\
         [hub]\nradius = 0.25\nmotion = {hub}\n\
         [load]\nforce = [0.0, {force}, 0.0]\n\
         [simulation]\nduration = 1.0\nstep = 0.1\n{extra}"
    )
}

fn json(output: &Output) -> serde_json::Value {
    let out = text(&output.stdout);
    assert_eq!(out.lines().count(), 1, "one JSON line expected: {out:?}");
    serde_json::from_str(&out).expect("stdout is JSON")
}

fn vector(value: &serde_json::Value) -> Vec<f64> {
    value
        .as_array()
        .expect("an array")
        .iter()
        .map(|x| x.as_f64().expect("a number"))
        .collect()
}

fn assert_one_error_line(output: &Output, needle: &str) {
    let err = text(&output.stderr);
    let lines: Vec<&str> = err.lines().filter(|l| !l.starts_with("notice:")).collect();
    assert_eq!(lines.len(), 1, "one error line expected: {err:?}");
    assert!(lines[0].starts_with("error: "), "{err:?}");
    assert!(lines[0].contains(needle), "{needle:?} not in {err:?}");
}

#[test]
fn the_elastica_tip_matches_the_published_table_and_the_files_hold_the_same_object() {
    // PL²/EI = 1: Bisshopp & Drucker (1945) give the tip deflection 0.30172 L and the
    // horizontal shortening 0.05643 L (five digits printed).
    let dir = scratch("elastica");
    fs::write(
        dir.join("c.toml"),
        cantilever(0.75, 8, 6, "{ kind = \"fixed\" }", ""),
    )
    .expect("scene");
    let output = ritz_static(&dir, &["c.toml", "--json", "--out", "result"]);
    assert_eq!(output.status.code(), Some(0), "{}", text(&output.stderr));
    let object = json(&output);
    assert_eq!(object["status"], "converged");
    let tip = vector(&object["tip_u"]);
    println!("tip_u = {tip:?}");
    assert!((tip[1] / 2.0 - 0.30172).abs() < 1e-5, "{tip:?}");
    assert!((-tip[0] / 2.0 - 0.05643).abs() < 1e-5, "{tip:?}");
    assert_eq!(tip[2], 0.0);
    assert_eq!(vector(&object["q"]).len(), 6);
    for key in [
        "iterations",
        "load_steps",
        "residual",
        "truncation_estimate",
        "hub_torque",
    ] {
        assert!(object[key].is_number(), "{key}: {object}");
    }
    assert!(object["residual"].as_f64().unwrap() <= 1e-10);
    let written: serde_json::Value = serde_json::from_str(
        &fs::read_to_string(dir.join("result/static.json")).expect("static.json"),
    )
    .expect("JSON");
    assert_eq!(written, object);
    let svg = fs::read_to_string(dir.join("result/shape.svg")).expect("shape.svg");
    assert!(
        svg.starts_with("<svg") && svg.contains("Centre line"),
        "{svg:.200}"
    );
}

#[test]
fn a_held_torque_hub_reports_the_moment_of_the_tip_load() {
    // Moment balance about the hub axis, whatever the model's order: the holding torque is
    // −[(r + L + u1) F_y − u2 F_x] − M_z for the tip force F and moment M in the hub frame
    // (a follower force turns with the tip: F = R(1) f, which is R_z(θ_tip) f once the
    // series is orthogonal to round-off: order 16 there).
    let dir = scratch("torque");
    let hub =
        "{ kind = \"torque\", inertia = 2.0, profile = { kind = \"constant\", amplitude = 1.0 } }";
    for (extra, follower, order) in [
        ("", false, 6),
        ("moment = [0.0, 0.0, 0.4]\n", false, 6),
        ("moment = [0.0, 0.0, -0.3]\nfollower = true\n", true, 16),
    ] {
        let scene = cantilever(1.5, order, 4, hub, "").replace(
            "force = [0.0, 1.5, 0.0]\n",
            &format!("force = [0.0, 1.5, 0.0]\n{extra}"),
        );
        fs::write(dir.join("c.toml"), scene).expect("scene");
        let object = json(&ritz_static(&dir, &["c.toml", "--json"]));
        let tip = vector(&object["tip_u"]);
        let theta = vector(&object["tip_rotation"])[2];
        let torque = object["hub_torque"].as_f64().expect("a number");
        let (fx, fy) = if follower {
            (-1.5 * theta.sin(), 1.5 * theta.cos())
        } else {
            (0.0, 1.5)
        };
        let mz = match extra {
            "" => 0.0,
            _ if follower => -0.3,
            _ => 0.4,
        };
        let balance = -((0.25 + 2.0 + tip[0]) * fy - tip[1] * fx) - mz;
        println!("{extra:?}: hub torque {torque}, moment balance {balance}");
        // Measured equal to the last digit or two.
        assert!(
            (torque - balance).abs() < 1e-14 * balance.abs(),
            "{torque} vs {balance}"
        );
    }
}

#[test]
fn a_spin_up_hub_is_taken_at_its_final_rate() {
    let dir = scratch("final-rate");
    let mut objects = Vec::new();
    for hub in [
        "{ kind = \"spin_up\", rate = 3.0, ramp = 5.0 }",
        "{ kind = \"constant_rate\", rate = 3.0 }",
    ] {
        fs::write(dir.join("c.toml"), cantilever(0.75, 4, 3, hub, "")).expect("scene");
        objects.push(json(&ritz_static(&dir, &["c.toml", "--json"])));
    }
    assert_eq!(objects[0], objects[1]);
    // The rate matters: centrifugal stiffening reduces the deflection.
    fs::write(
        dir.join("c.toml"),
        cantilever(0.75, 4, 3, "{ kind = \"fixed\" }", ""),
    )
    .expect("scene");
    let fixed = json(&ritz_static(&dir, &["c.toml", "--json"]));
    let (spun, at_rest) = (vector(&objects[0]["tip_u"])[1], vector(&fixed["tip_u"])[1]);
    assert!(spun < 0.9 * at_rest, "{spun} vs {at_rest}");
}

#[test]
fn forced_load_steps_are_taken_and_reported() {
    let dir = scratch("steps");
    fs::write(
        dir.join("c.toml"),
        cantilever(0.75, 4, 3, "{ kind = \"fixed\" }", ""),
    )
    .expect("scene");
    for steps in [4, 49] {
        let n = steps.to_string();
        let object = json(&ritz_static(&dir, &["c.toml", "--json", "--steps", &n]));
        assert_eq!(object["load_steps"], steps);
        assert_eq!(object["status"], "converged");
    }
}

#[test]
fn the_summary_names_the_model_and_the_tip() {
    let dir = scratch("summary");
    fs::write(
        dir.join("c.toml"),
        cantilever(0.75, 4, 3, "{ kind = \"fixed\" }", ""),
    )
    .expect("scene");
    let output = ritz_static(&dir, &["c.toml"]);
    assert_eq!(output.status.code(), Some(0));
    let out = text(&output.stdout);
    for needle in [
        "o4_legendre_m3_bending_z",
        "converged",
        "tip u",
        "hub torque",
    ] {
        assert!(out.contains(needle), "{needle:?} not in {out}");
    }
    assert!(
        !dir.join("out").exists(),
        "without --out nothing is written"
    );
}

#[test]
fn no_convergence_exits_1_with_the_load_factor_and_writes_nothing() {
    let dir = scratch("failed");
    let scene = cantilever(7.5, 6, 4, "{ kind = \"fixed\" }", "newton_iterations = 1\n");
    fs::write(dir.join("c.toml"), scene).expect("scene");
    let output = ritz_static(
        &dir,
        &["c.toml", "--json", "--steps", "1", "--out", "result"],
    );
    assert_eq!(output.status.code(), Some(1));
    assert_one_error_line(&output, "at load factor 1");
    let object = json(&output);
    assert_eq!(object["status"], "failed");
    assert_eq!(object["load_factor"], 1.0);
    assert!(!dir.join("result").exists());
}

#[test]
fn a_turning_hub_with_gravity_off_its_axis_exits_2() {
    let dir = scratch("gravity");
    let scene = cantilever(0.75, 4, 3, "{ kind = \"constant_rate\", rate = 2.0 }", "").replace(
        "effects = [\"bending_z\"]",
        "effects = [\"bending_z\", \"gravity\"]",
    ) + "[gravity]\ng = [0.0, -9.81, 0.0]\n";
    fs::write(dir.join("c.toml"), scene).expect("scene");
    let output = ritz_static(&dir, &["c.toml", "--out", "result"]);
    assert_eq!(output.status.code(), Some(2));
    assert_one_error_line(&output, "no relative equilibrium");
    assert!(text(&output.stdout).is_empty());
    assert!(!dir.join("result").exists());
    let output = ritz_static(&dir, &["c.toml", "--json"]);
    assert_eq!(output.status.code(), Some(2));
    assert_eq!(json(&output)["status"], "error");
}

#[test]
fn bad_options_exit_2_with_one_line() {
    let dir = scratch("options");
    fs::write(
        dir.join("c.toml"),
        cantilever(0.75, 4, 3, "{ kind = \"fixed\" }", ""),
    )
    .expect("scene");
    fs::write(dir.join("file"), "").expect("a file");
    for (args, needle) in [
        (&["c.toml", "--steps", "0"][..], "--steps 0"),
        (&["c.toml", "--out", "file"][..], "is not a directory"),
        (&["missing.toml"][..], "missing.toml"),
    ] {
        let output = ritz_static(&dir, args);
        assert_eq!(output.status.code(), Some(2), "{args:?}");
        assert_one_error_line(&output, needle);
    }
    let output = ritz_static(&dir, &["c.toml", "--steps", "x"]);
    assert_eq!(output.status.code(), Some(2));
}

#[test]
fn a_spinning_hub_leaves_a_radial_beam_straight() {
    // The centrifugal load of a hub at constant rate acts along the straight beam: the
    // relative equilibrium is q = 0 (a spin-up at its final rate, without a tip load).
    let dir = scratch("spin");
    let scene = cantilever(
        0.0,
        4,
        3,
        "{ kind = \"spin_up\", rate = 3.0, ramp = 5.0 }",
        "",
    );
    fs::write(dir.join("c.toml"), scene).expect("scene");
    let object = json(&ritz_static(&dir, &["c.toml", "--json"]));
    assert_eq!(object["status"], "converged");
    assert!(
        vector(&object["tip_u"]).iter().all(|&u| u == 0.0),
        "{object}"
    );
}
