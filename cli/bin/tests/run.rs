//! Integration tests of `ritz run`: bad input exits 2 with one line on stderr and writes
//! nothing; a good scene writes `series.csv`, `summary.json` and `tip.svg`.

use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// A fresh, empty directory for one test.
fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("ritz-run-{}-{name}", std::process::id()));
    let _ = fs::remove_dir_all(&dir);
    fs::create_dir_all(&dir).expect("temporary directory");
    dir
}

/// `ritz run ARGS` with the working directory `cwd`.
fn ritz_run(cwd: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_ritz"))
        .arg("run")
        .args(args)
        .current_dir(cwd)
        .output()
        .expect("ritz runs")
}

fn stderr(output: &Output) -> String {
    String::from_utf8(output.stderr.clone()).expect("stderr is UTF-8")
}

fn stdout(output: &Output) -> String {
    String::from_utf8(output.stdout.clone()).expect("stdout is UTF-8")
}

/// The workspace root.
fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

const MINIMAL: &str = "\
[beam]
length = 1
rho_a = 2.5
ei = [3.0, 4.0]

[model]
effects = [\"bending_z\"]

[simulation]
duration = 2
step = 0.01
";

/// Writes `text` as `dir/name` and returns the name.
fn scene_file(dir: &Path, name: &str, text: &str) -> String {
    fs::write(dir.join(name), text).expect("scene written");
    name.to_string()
}

/// Expects exit status 2, exactly one stderr line (`error: …`) containing `needle`, no
/// stdout, and no output directory (neither the default `out/` nor `--out`).
fn assert_rejected(dir: &Path, output: &Output, needle: &str) {
    let err = stderr(output);
    assert_eq!(output.status.code(), Some(2), "stderr: {err}");
    assert_eq!(err.lines().count(), 1, "one stderr line expected: {err:?}");
    assert!(err.starts_with("error: "), "{err:?}");
    assert!(err.contains(needle), "{needle:?} not in {err:?}");
    assert!(stdout(output).is_empty(), "stdout: {}", stdout(output));
    assert!(!dir.join("out").exists(), "out/ was created");
    assert!(!dir.join("custom").exists(), "--out was created");
}

#[test]
fn an_unknown_key_exits_2_naming_the_key() {
    let dir = scratch("unknown-key");
    let text = MINIMAL.replace("length = 1", "length = 1\nlenght = 2");
    let file = scene_file(&dir, "bad.toml", &text);
    let output = ritz_run(&dir, &[&file]);
    assert_rejected(&dir, &output, "unknown key beam.lenght");
    assert!(
        stderr(&output).contains("bad.toml:3:"),
        "{}",
        stderr(&output)
    );
    // With --out too.
    let output = ritz_run(&dir, &[&file, "--out", "custom"]);
    assert_rejected(&dir, &output, "beam.lenght");
    fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_negative_length_exits_2_naming_the_key() {
    let dir = scratch("negative-length");
    let file = scene_file(
        &dir,
        "bad.toml",
        &MINIMAL.replace("length = 1", "length = -1"),
    );
    let output = ritz_run(&dir, &[&file]);
    assert_rejected(
        &dir,
        &output,
        "beam.length = -1: must be a finite number > 0",
    );
    fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn shear_without_rotary_inertia_exits_2_naming_the_key() {
    let dir = scratch("shear");
    let text = MINIMAL
        .replace("ei = [3.0, 4.0]", "ei = [3.0, 4.0]\nkga = [1e5, 1e5]")
        .replace("[\"bending_z\"]", "[\"bending_z\", \"shear\"]");
    let file = scene_file(&dir, "shear.toml", &text);
    let output = ritz_run(&dir, &[&file, "--out", "custom"]);
    assert_rejected(&dir, &output, "model.effects");
    assert!(
        stderr(&output).contains("rotary_inertia"),
        "{}",
        stderr(&output)
    );
    fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_missing_file_exits_2() {
    let dir = scratch("missing");
    let output = ritz_run(&dir, &["nope.toml"]);
    assert_rejected(&dir, &output, "nope.toml: cannot read the file");
    fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_bad_duration_exits_2_naming_the_option() {
    let dir = scratch("duration");
    let file = scene_file(&dir, "minimal.toml", MINIMAL);
    for (value, message) in [
        (
            "0.01",
            "--duration = 0.01: must be greater than simulation.step = 0.01",
        ),
        ("-1", "--duration = -1: must be a finite number > 0"),
        ("nan", "--duration = NaN: must be a finite number > 0"),
        ("inf", "--duration = inf: must be a finite number > 0"),
    ] {
        let output = ritz_run(&dir, &[&file, "--duration", value]);
        assert_rejected(&dir, &output, message);
    }
    // Not a number at all: clap's usage error, status 2.
    let output = ritz_run(&dir, &[&file, "--duration", "ten"]);
    assert_eq!(output.status.code(), Some(2));
    assert!(!dir.join("out").exists());
    fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn warnings_are_printed_before_an_error() {
    let dir = scratch("warnings");
    let text = format!("{MINIMAL}\n[gravity]\ng = [0, 0, -9.81]\n");
    let file = scene_file(&dir, "warn.toml", &text);
    let output = ritz_run(&dir, &[&file, "--duration", "0"]);
    let err = stderr(&output);
    assert_eq!(output.status.code(), Some(2), "{err}");
    let lines: Vec<&str> = err.lines().collect();
    assert_eq!(lines.len(), 2, "{err:?}");
    assert!(
        lines[0].starts_with("warning: warn.toml: [gravity] is ignored"),
        "{err:?}"
    );
    assert!(
        lines[1].starts_with("error: warn.toml: --duration = 0"),
        "{err:?}"
    );
    assert!(!dir.join("out").exists());
    fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn an_out_path_that_is_a_file_exits_2() {
    let dir = scratch("out-file");
    let file = scene_file(&dir, "minimal.toml", MINIMAL);
    fs::write(dir.join("taken"), "x").unwrap();
    let output = ritz_run(&dir, &[&file, "--out", "taken"]);
    let err = stderr(&output);
    assert_eq!(output.status.code(), Some(2), "{err}");
    assert_eq!(err.lines().count(), 1, "{err:?}");
    assert!(
        err.contains("--out taken: exists and is not a directory"),
        "{err:?}"
    );
    assert_eq!(fs::read_to_string(dir.join("taken")).unwrap(), "x");
    fs::remove_dir_all(&dir).unwrap();
}

const HEADER: &str = "t,hub_angle,tip_u1,tip_u2,tip_u3,kinetic_energy,strain_energy,\
                      potential_energy,tip_rot1,tip_rot2,tip_rot3,hub_torque";

/// Runs `scene` for `duration` into `dir/result` and checks the three outputs; returns
/// the parsed summary and the CSV text.
fn run_and_check(dir: &Path, scene: &Path, duration: &str) -> (serde_json::Value, String) {
    let scene = scene.to_str().expect("UTF-8 path");
    let output = ritz_run(dir, &[scene, "--duration", duration, "--out", "result"]);
    let err = stderr(&output);
    assert!(output.status.success(), "ritz run failed: {err}");
    let out = dir.join("result");
    let mut names: Vec<String> = fs::read_dir(&out)
        .expect("the output directory exists")
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(names, ["series.csv", "summary.json", "tip.svg"]);
    let csv = fs::read_to_string(out.join("series.csv")).unwrap();
    let header = csv.lines().next().expect("a header");
    assert!(header.starts_with(HEADER), "{header}");
    let summary: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(out.join("summary.json")).unwrap())
            .expect("summary.json is JSON");
    let svg = fs::read_to_string(out.join("tip.svg")).unwrap();
    assert!(svg.starts_with("<svg"));
    let text = stdout(&output);
    assert!(text.contains("status"), "{text}");
    assert!(text.contains("result"), "{text}");
    (summary, csv)
}

/// The spin-up scene under `scenes/` (every scene there is compiled): ten steps.
#[test]
fn a_compiled_scene_runs_and_writes_its_outputs() {
    let dir = scratch("spin-up");
    let scene = root().join("scenes/spin_up.toml");
    assert!(scene.exists(), "{} is missing", scene.display());
    let (summary, csv) = run_and_check(&dir, &scene, "0.05");
    assert_eq!(summary["status"], "completed", "{summary}");
    assert_eq!(summary["path"], "compiled");
    assert_eq!(summary["steps"], 10);
    assert_eq!(summary["simulated_time"], 0.05);
    assert_eq!(summary["model"]["key"], "o2_legendre_m4_bending_z");
    let header = csv.lines().next().unwrap();
    assert!(header.ends_with(",q_K3_0,q_K3_1,q_K3_2,q_K3_3"), "{header}");
    let rows: Vec<Vec<f64>> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 11);
    assert!(rows.iter().all(|r| r.len() == 16));
    assert_eq!(rows[10][0], 0.05);
    // The hub spins up (positive angle), the tip lags behind (negative u2).
    assert!(rows[10][1] > 0.0 && rows[10][3] < 0.0, "{:?}", rows[10]);
    fs::remove_dir_all(&dir).unwrap();
}

/// Every shipped scene runs (shortened), on its compiled model.
#[test]
fn every_shipped_scene_runs() {
    let mut names: Vec<PathBuf> = fs::read_dir(root().join("scenes"))
        .expect("scenes/ exists")
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    names.sort();
    assert_eq!(names.len(), 7, "{names:?}");
    for scene in names {
        let dir = scratch(&format!(
            "shipped-{}",
            scene.file_stem().unwrap().to_string_lossy()
        ));
        let chain = fs::read_to_string(&scene).unwrap().contains("[[link]]");
        let summary = if chain {
            run_chain(&dir, &scene, "0.2").0
        } else {
            run_and_check(&dir, &scene, "0.2").0
        };
        assert_eq!(
            summary["status"],
            "completed",
            "{}: {summary}",
            scene.display()
        );
        if chain {
            for link in summary["links"].as_array().unwrap() {
                assert!(
                    link["path"] == "compiled" || link["path"] == "rigid",
                    "{}: {link}",
                    scene.display()
                );
            }
        } else {
            assert_eq!(summary["path"], "compiled", "{}", scene.display());
        }
        fs::remove_dir_all(&dir).unwrap();
    }
}

/// Runs the chain scene `scene` for `duration` into `dir/result`: the four outputs, and
/// the summary and series.
fn run_chain(dir: &Path, scene: &Path, duration: &str) -> (serde_json::Value, String) {
    let scene = scene.to_str().expect("UTF-8 path");
    let output = ritz_run(dir, &[scene, "--duration", duration, "--out", "result"]);
    assert!(
        output.status.success(),
        "ritz run failed: {}",
        stderr(&output)
    );
    let out = dir.join("result");
    let mut names: Vec<String> = fs::read_dir(&out)
        .expect("the output directory exists")
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(names, ["arm.svg", "series.csv", "summary.json", "tip.svg"]);
    for svg in ["arm.svg", "tip.svg"] {
        assert!(
            fs::read_to_string(out.join(svg))
                .unwrap()
                .starts_with("<svg")
        );
    }
    let summary = serde_json::from_str(&fs::read_to_string(out.join("summary.json")).unwrap())
        .expect("summary.json is JSON");
    let text = stdout(&output);
    assert!(text.contains("status") && text.contains("result"), "{text}");
    (summary, fs::read_to_string(out.join("series.csv")).unwrap())
}

/// The shipped spatial arm leaves the plane: gravity along the first joint's axis sags
/// the end point below `Z = 0`, and `arm.svg` adds the side view.
#[test]
fn a_spatial_chain_leaves_the_plane() {
    let dir = scratch("spatial");
    let (summary, csv) = run_chain(&dir, &root().join("scenes/spatial_arm.toml"), "0.3");
    let links = summary["links"].as_array().unwrap();
    assert_eq!(links[1]["path"], "rigid", "{summary}");
    assert!(
        links[0]["model"]
            .as_str()
            .unwrap()
            .contains("bending_y_torsion")
    );
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let end_z = header.iter().position(|h| *h == "end_z").unwrap();
    let lowest = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(end_z).unwrap().parse::<f64>().unwrap())
        .fold(f64::INFINITY, f64::min);
    assert!(lowest < -1e-3, "end_z reached {lowest}");
    let arm = fs::read_to_string(dir.join("result/arm.svg")).unwrap();
    assert!(arm.contains("From the side"), "no side view");
    fs::remove_dir_all(&dir).unwrap();
}

/// The shipped two-link arm: the header names each link's columns, the rows start at
/// the rest configuration (the forearm at a right angle: end point at (5, 5)), and the
/// summary lists the links with their models and extremes.
#[test]
fn a_chain_scene_writes_its_outputs() {
    let dir = scratch("chain");
    let (summary, csv) = run_chain(&dir, &root().join("scenes/two_link_arm.toml"), "0.5");
    // A planar arm is drawn from above only.
    let arm = fs::read_to_string(dir.join("result/arm.svg")).unwrap();
    assert!(!arm.contains("From the side"));
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    assert_eq!(
        header[..23],
        [
            "t",
            "joint1_angle",
            "link1_tip_u1",
            "link1_tip_u2",
            "link1_tip_u3",
            "joint2_angle",
            "link2_tip_u1",
            "link2_tip_u2",
            "link2_tip_u3",
            "end_x",
            "end_y",
            "end_z",
            "kinetic_energy",
            "strain_energy",
            "potential_energy",
            "link1_tip_rot1",
            "link1_tip_rot2",
            "link1_tip_rot3",
            "joint1_torque",
            "link2_tip_rot1",
            "link2_tip_rot2",
            "link2_tip_rot3",
            "joint2_torque"
        ]
    );
    assert_eq!(header[23], "link1_q_K3_0");
    assert_eq!(header.len(), 23 + 6);
    let rows: Vec<Vec<f64>> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 101);
    assert!(rows.iter().all(|r| r.len() == header.len()));
    let column = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let first = &rows[0];
    assert_eq!(first[column("joint2_angle")], std::f64::consts::FRAC_PI_2);
    assert!(
        (first[column("end_x")] - 5.0).abs() < 1e-15
            && (first[column("end_y")] - 5.0).abs() < 1e-15
    );
    // Spinning up, the hub drives the arm: positive driving torque, the upper arm's tip
    // lags (negative u2).
    let last = rows.last().unwrap();
    assert!(last[column("joint1_torque")] > 0.0, "{last:?}");
    assert!(last[column("link1_tip_u2")] < 0.0, "{last:?}");
    assert_eq!(summary["status"], "completed");
    assert_eq!(summary["steps"], 100);
    let links = summary["links"].as_array().unwrap();
    assert_eq!(links.len(), 2);
    assert_eq!(links[0]["name"], "upper");
    assert_eq!(links[1]["name"], "forearm");
    assert_eq!(links[1]["model"], "o3_legendre_m3_bending_z");
    assert!(
        links[0]["extremes"]["tip_deflection"]["max"]
            .as_f64()
            .unwrap()
            > 0.0
    );
    assert!(summary["end_point"]["end_x"]["max"].is_number());
    fs::remove_dir_all(&dir).unwrap();
}

/// A chain's link keys are named with the link's index; a chain with the one-link tables
/// is rejected.
#[test]
fn chain_scene_errors_name_the_link() {
    let dir = scratch("chain-errors");
    let arm = fs::read_to_string(root().join("scenes/two_link_arm.toml")).unwrap();
    let cases = [
        (
            {
                // The forearm's length (the last `length = 5.0`).
                let at = arm.rfind("length = 5.0").unwrap();
                format!("{}length = -1{}", &arm[..at], &arm[at + 12..])
            },
            "link[1].beam.length = -1: must be a finite number > 0",
        ),
        (
            arm.replace(
                "motion = { kind = \"fixed\" }",
                "motion = { kind = \"spin\" }",
            ),
            "link[1].joint.motion.kind = \"spin\": unknown motion kind",
        ),
        (
            arm.replacen(
                "effects = [\"bending_z\"]",
                "effects = [\"bending_z\", \"bending_x\"]",
                1,
            ),
            "link[0].model.effects[1] = \"bending_x\"",
        ),
        (
            format!("{arm}\n[beam]\nlength = 1.0\nrho_a = 1.0\n"),
            "beam: a scene with [[link]] takes no [beam]",
        ),
        (
            arm.replace("angle = 1.5707963267948966", "angle = nan"),
            "link[1].joint.angle = nan",
        ),
    ];
    for (i, (text, needle)) in cases.iter().enumerate() {
        let name = scene_file(&dir, &format!("bad{i}.toml"), text);
        let output = ritz_run(&dir, &[&name, "--out", "custom"]);
        assert_rejected(&dir, &output, needle);
    }
    fs::remove_dir_all(&dir).unwrap();
}

/// A scene whose model is not compiled runs on the generic path, with a one-line notice,
/// and its summary says so.
#[test]
fn an_uncompiled_scene_runs_on_the_generic_path() {
    let dir = scratch("generic");
    let text = fs::read_to_string(root().join("scenes/spin_up.toml"))
        .unwrap()
        .replace("modes = 4", "modes = 2");
    let scene = scene_file(&dir, "two_modes.toml", &text);
    let output = ritz_run(&dir, &[&scene, "--duration", "0.05", "--out", "result"]);
    assert!(output.status.success(), "{}", stderr(&output));
    let err = stderr(&output);
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(
        err.starts_with("notice: scene model o2_legendre_m2_bending_z is not compiled"),
        "{err}"
    );
    let summary: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(dir.join("result/summary.json")).unwrap())
            .unwrap();
    assert_eq!(summary["path"], "generic");
    assert_eq!(summary["status"], "completed");
    fs::remove_dir_all(&dir).unwrap();
}

/// A compiled model of order 1 with in-plane bending only (`scenes/spin_up_linear.toml`
/// compiles one): `(basis, modes)`.
fn compiled_linear_bending() -> (String, usize) {
    ritz_scenes::COMPILED
        .as_slice()
        .iter()
        .find_map(|c| {
            let rest = c.key.strip_prefix("o1_")?.strip_suffix("_bending_z")?;
            let (basis, modes) = rest.rsplit_once("_m")?;
            Some((basis.to_string(), modes.parse().ok()?))
        })
        .expect("a scene under scenes/ compiles an order-1 bending_z model")
}

/// A first-order model spun faster than its first bending frequency (about 4.4 rad/s
/// here) is unstable (THEORY.md): the run diverges, still writes its outputs and exits 0.
#[test]
fn a_diverging_run_writes_its_outputs_and_exits_0() {
    let dir = scratch("diverging");
    let (basis, modes) = compiled_linear_bending();
    let text = format!(
        "title = \"unstable\"\n\
         [beam]\nlength = 1\nrho_a = 2.5\nei = [3.0, 4.0]\n\
         [model]\norder = 1\nbasis = \"{basis}\"\nmodes = {modes}\neffects = [\"bending_z\"]\n\
         [hub]\nmotion = {{ kind = \"constant_rate\", rate = 10.0 }}\n\
         [initial]\ntip_rotation = 0.01\n\
         [simulation]\nduration = 20\nstep = 0.01\n"
    );
    let file = scene_file(&dir, "unstable.toml", &text);
    let (summary, csv) = run_and_check(&dir, &dir.join(file), "20");
    assert_eq!(summary["status"], "diverged", "{summary}");
    let reason = summary["reason"].as_str().unwrap();
    assert!(reason.ends_with("exceeds the beam length 1 m"), "{reason}");
    let t = summary["diverged_at"].as_f64().unwrap();
    assert!(t > 0.0 && t < 20.0, "{t}");
    assert_eq!(summary["simulated_time"], t);
    let last: Vec<f64> = csv
        .lines()
        .last()
        .unwrap()
        .split(',')
        .map(|v| v.parse().unwrap())
        .collect();
    assert_eq!(last[0], t);
    assert!(last[2].hypot(last[3]).hypot(last[4]) > 1.0, "{last:?}");
    fs::remove_dir_all(&dir).unwrap();
}

/// Outputs that cannot be written: status 1, one line on stderr, nothing on stdout.
#[test]
fn an_unwritable_output_directory_exits_1() {
    let dir = scratch("unwritable");
    let scene = root().join("scenes/spin_up.toml");
    let scene = scene.to_str().unwrap();
    let output = ritz_run(
        &dir,
        &[scene, "--duration", "0.02", "--out", "/proc/ritz-run-test"],
    );
    let err = stderr(&output);
    assert_eq!(output.status.code(), Some(1), "{err}");
    assert_eq!(err.lines().count(), 1, "{err:?}");
    assert!(
        err.starts_with("error: cannot create the directory /proc/ritz-run-test"),
        "{err:?}"
    );
    assert!(stdout(&output).is_empty());
    fs::remove_dir_all(&dir).unwrap();
}

/// A step whose Newton iterations do not converge within `simulation.newton_iterations`
/// stops the run: status 1, one line on stderr naming the time and the residual, and no
/// output files.
#[test]
fn a_newton_failure_exits_1_without_outputs() {
    let dir = scratch("newton");
    // The spin-up benchmark (order 2, compiled): a correction on the generated tangent
    // cannot reach a relative residual of 1e-14 in one go.
    let shipped = fs::read_to_string(root().join("scenes/spin_up.toml")).unwrap();
    let last_table = shipped.rfind("\n[").expect("tables");
    assert!(
        shipped[last_table..].starts_with("\n[simulation]"),
        "keys are appended to it"
    );
    let text = format!("{shipped}\nnewton_tolerance = 1e-14\nnewton_iterations = 1\n");
    let file = scene_file(&dir, "stiff.toml", &text);
    let output = ritz_run(&dir, &[&file, "--out", "custom"]);
    let err = stderr(&output);
    assert_eq!(output.status.code(), Some(1), "{err}");
    assert_eq!(err.lines().count(), 1, "{err:?}");
    assert!(err.starts_with("error: stiff.toml: "), "{err:?}");
    assert!(err.contains("Newton"), "{err:?}");
    assert!(stdout(&output).is_empty());
    assert!(!dir.join("custom").exists(), "--out was created");
    fs::remove_dir_all(&dir).unwrap();
}

/// The build script of `ritz-scenes` rejects a bad scene under `scenes/` with the line
/// `ritz run` prints for it. The test runs the compiled build script itself (the
/// `build-script-build` cargo built for this test run) on a scratch workspace whose
/// `scenes/` holds the bad scene.
#[test]
fn the_build_script_rejects_a_bad_scene_with_the_run_message() {
    let dir = scratch("build-script");
    let scenes = dir.join("scenes");
    fs::create_dir_all(&scenes).unwrap();
    fs::create_dir_all(dir.join("generated/scenes")).unwrap();
    fs::create_dir_all(dir.join("out")).unwrap();
    let bad = MINIMAL.replace("length = 1", "length = -1");
    fs::write(scenes.join("bad.toml"), &bad).unwrap();

    let script = build_script();
    let built = Command::new(&script)
        .env("CARGO_MANIFEST_DIR", dir.join("generated/scenes"))
        .env("OUT_DIR", dir.join("out"))
        .current_dir(&dir)
        .output()
        .expect("the build script runs");
    let build_err = stderr(&built);
    assert_eq!(built.status.code(), Some(1), "{build_err}");
    assert_eq!(build_err.lines().count(), 1, "{build_err:?}");
    assert!(
        fs::read_dir(dir.join("out")).unwrap().next().is_none(),
        "the build script wrote to OUT_DIR"
    );

    let run = ritz_run(&dir, &["scenes/bad.toml"]);
    let run_err = stderr(&run);
    assert_eq!(run.status.code(), Some(2), "{run_err}");
    assert!(
        run_err.starts_with("error: scenes/bad.toml:") && run_err.contains("beam.length = -1"),
        "{run_err:?}"
    );
    assert_eq!(build_err, run_err);
    fs::remove_dir_all(&dir).unwrap();
}

/// The compiled build script of the `ritz-scenes` this test binary links: the script
/// records its own path when it runs (`ritz_scenes::BUILD_SCRIPT`), so no search of the
/// target directory is needed.
fn build_script() -> PathBuf {
    let script = PathBuf::from(ritz_scenes::BUILD_SCRIPT);
    assert!(script.is_file(), "{} is missing", script.display());
    script
}

/// The a-posteriori truncation estimate: released from a tip rotation of 0.5 rad, the
/// order-2 free vibration has a next series term at the tip of about `θ³/6 ≈ 2e-2`;
/// with `model.tolerance = 1e-4` the run warns (stderr and `summary.json`), and at the
/// shipped 0.02 rad (term about 1.3e-6) it does not.
#[test]
fn a_run_beyond_its_order_warns_from_the_next_series_term() {
    let dir = scratch("truncation");
    let shipped = fs::read_to_string(root().join("scenes/free_vibration.toml")).unwrap();
    let large = shipped
        .replace("tip_rotation = 0.02", "tip_rotation = 0.5")
        .replace(
            "effects = [\"bending_z\"]",
            "effects = [\"bending_z\"]\ntolerance = 1e-4",
        );
    assert!(large.contains("tip_rotation = 0.5") && large.contains("tolerance = 1e-4"));
    let file = scene_file(&dir, "large.toml", &large);
    let output = ritz_run(&dir, &[&file, "--duration", "1", "--out", "large"]);
    let err = stderr(&output);
    assert!(output.status.success(), "{err}");
    assert!(
        err.contains("warning: large.toml: the next series term at the tip reached")
            && err.contains("above model.tolerance = 0.0001: order 2 is not enough"),
        "{err}"
    );
    let summary: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(dir.join("large/summary.json")).unwrap()).unwrap();
    let estimate = summary["truncation_estimate"]["max"].as_f64().unwrap();
    assert!(estimate > 5e-3 && estimate < 5e-2, "{estimate}");
    assert_eq!(
        summary["warnings"].as_array().unwrap().len(),
        1,
        "{summary}"
    );

    let small = fs::read_to_string(root().join("scenes/free_vibration.toml")).unwrap();
    let file = scene_file(&dir, "small.toml", &small);
    let output = ritz_run(&dir, &[&file, "--duration", "1", "--out", "small"]);
    assert!(!stderr(&output).contains("warning"), "{}", stderr(&output));
    let summary: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(dir.join("small/summary.json")).unwrap()).unwrap();
    let estimate = summary["truncation_estimate"]["max"].as_f64().unwrap();
    assert!(estimate < 1e-5, "{estimate}");
    fs::remove_dir_all(&dir).unwrap();
}

/// `order = "auto"`: the scene's tolerance and max_curvature choose the order (here 4:
/// the tail after m = 3 at θ = 0.5 is 2.9e-3, after m = 4 2.8e-4, so 1e-3 needs 4); the
/// model is not compiled, so it runs on the generic path, and the summary says so.
#[test]
fn an_automatic_order_scene_runs_at_the_chosen_order() {
    let dir = scratch("auto");
    let text = MINIMAL.replace(
        "[model]\n",
        "[model]\norder = \"auto\"\ntolerance = 1e-3\nmax_curvature = 0.5\nmodes = 2\n",
    );
    let file = scene_file(&dir, "auto.toml", &text);
    let output = ritz_run(&dir, &[&file, "--duration", "0.1", "--out", "auto"]);
    assert!(output.status.success(), "{}", stderr(&output));
    let summary: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(dir.join("auto/summary.json")).unwrap()).unwrap();
    assert_eq!(summary["model"]["order"], 4, "{summary}");
    assert_eq!(summary["model"]["auto_order"], true);
    assert_eq!(summary["model"]["tolerance"], 1e-3);
    fs::remove_dir_all(&dir).unwrap();
}
