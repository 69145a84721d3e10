//! `ritz linearize`: the files it writes (numpy's `.npz`, read back here; the names in
//! `linear.json` match the arrays' shapes), the operating points, and bad input.

use std::collections::BTreeMap;
use std::fs;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("ritz-linearize-{}-{name}", std::process::id()));
    let _ = fs::remove_dir_all(&dir);
    fs::create_dir_all(&dir).expect("temporary directory");
    dir
}

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn linearize(cwd: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_ritz"))
        .arg("linearize")
        .args(args)
        .current_dir(cwd)
        .output()
        .expect("ritz runs")
}

/// The arrays of an `.npz`: name → (rows, columns, row-major values), from each `.npy`'s
/// header (`'<f8'`, C order, 2-D).
fn read_npz(path: &Path) -> BTreeMap<String, (usize, usize, Vec<f64>)> {
    let mut archive = zip::ZipArchive::new(fs::File::open(path).unwrap()).expect("a zip");
    let mut arrays = BTreeMap::new();
    for i in 0..archive.len() {
        let mut file = archive.by_index(i).unwrap();
        let name = file.name().strip_suffix(".npy").expect(".npy").to_string();
        let mut bytes = Vec::new();
        file.read_to_end(&mut bytes).unwrap();
        assert_eq!(&bytes[..8], b"\x93NUMPY\x01\x00");
        let length = u16::from_le_bytes([bytes[8], bytes[9]]) as usize;
        assert_eq!((10 + length) % 64, 0, "aligned header");
        let header = std::str::from_utf8(&bytes[10..10 + length]).unwrap();
        assert!(header.contains("'descr': '<f8'") && header.contains("'fortran_order': False"));
        let shape = header
            .split("'shape': (")
            .nth(1)
            .unwrap()
            .split(')')
            .next()
            .unwrap();
        let dims: Vec<usize> = shape
            .split(',')
            .map(|d| d.trim().parse().unwrap())
            .collect();
        let values: Vec<f64> = bytes[10 + length..]
            .chunks_exact(8)
            .map(|c| f64::from_le_bytes(c.try_into().unwrap()))
            .collect();
        assert_eq!(values.len(), dims[0] * dims[1], "{name}");
        arrays.insert(name, (dims[0], dims[1], values));
    }
    arrays
}

#[test]
fn a_chain_linearizes_about_its_equilibrium_and_a_state() {
    let dir = scratch("arm");
    let scene = root().join("scenes/two_link_arm.toml");
    let scene = scene.to_str().unwrap();
    for (at, out) in [(None, "eq"), (Some("5"), "at5")] {
        let mut args = vec![scene, "--out", out];
        if let Some(t) = at {
            args.extend(["--at", t]);
        }
        let output = linearize(&dir, &args);
        assert!(
            output.status.success(),
            "{}",
            String::from_utf8_lossy(&output.stderr)
        );
        let arrays = read_npz(&dir.join(out).join("linear.npz"));
        let names: Vec<&str> = arrays.keys().map(String::as_str).collect();
        assert_eq!(
            names,
            [
                "A",
                "B",
                "C",
                "D",
                "D_damping",
                "G",
                "K",
                "M",
                "u0",
                "x0",
                "xdot0",
                "y0"
            ]
        );
        let json: serde_json::Value =
            serde_json::from_str(&fs::read_to_string(dir.join(out).join("linear.json")).unwrap())
                .unwrap();
        let count = |key: &str| json[key].as_array().unwrap().len();
        // Two links of 3 coordinates, no torque-driven joint: 12 states, the tip force
        // and moment, each link's tip and the end point.
        assert_eq!(
            (count("states"), count("inputs"), count("outputs")),
            (12, 6, 9)
        );
        assert_eq!(arrays["A"].0, 12);
        assert_eq!(arrays["A"].1, 12);
        assert_eq!((arrays["B"].0, arrays["B"].1), (12, 6));
        assert_eq!((arrays["C"].0, arrays["C"].1), (9, 12));
        assert_eq!((arrays["M"].0, arrays["K"].1), (6, 6));
        assert_eq!(json["states"][0]["name"], "link1.q_K3_0");
        assert_eq!(json["states"][6]["name"], "d(link1.q_K3_0)/dt");
        assert_eq!(json["outputs"][6]["name"], "end_x");
        assert_eq!(json["frame"], "hub");
        let xdot0 = &arrays["xdot0"].2;
        let largest = xdot0.iter().fold(0.0_f64, |m, x| m.max(x.abs()));
        match at {
            // At the equilibrium ẋ₀ = 0 (to Newton's tolerance).
            None => {
                assert_eq!(json["operating_point"], "static_equilibrium");
                assert_eq!(json["rate"], 4.0);
                assert!(largest < 1e-9, "{largest}");
            }
            // Spinning up at 5 s the state moves.
            Some(_) => {
                assert_eq!(json["operating_point"], "state_at_time");
                assert_eq!(json["time"], 5.0);
                assert!(largest > 1e-3, "{largest}");
            }
        }
        // The mass matrix is symmetric (to the differences' round-off).
        let (n, _, m) = &arrays["M"];
        let largest = m.iter().fold(0.0_f64, |a, x| a.max(x.abs()));
        for i in 0..*n {
            for j in 0..*n {
                let (a, b) = (m[i * n + j], m[j * n + i]);
                assert!((a - b).abs() <= 3e-14 * largest, "M[{i},{j}]");
            }
        }
    }
    fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bad_linearize_input_exits_2_with_one_line_and_writes_nothing() {
    let dir = scratch("bad");
    let spin_up = root().join("scenes/spin_up.toml");
    let spin_up = spin_up.to_str().unwrap();
    // A forearm that turns relative to the upper arm: no equilibrium to linearise about.
    let turning = dir.join("turning_forearm.toml");
    let text = fs::read_to_string(root().join("scenes/two_link_arm.toml"))
        .unwrap()
        .replace(
            "motion = { kind = \"fixed\" }",
            "motion = { kind = \"constant_rate\", rate = 1.0 }",
        );
    fs::write(&turning, text).unwrap();
    let turning = turning.to_str().unwrap();
    for (args, needle) in [
        (vec![spin_up], "--out DIR is required"),
        (
            vec![spin_up, "--out", "x", "--at", "-1"],
            "--at = -1: must be a finite time in [0, simulation.duration = 20] s",
        ),
        (vec![spin_up, "--out", "x", "--at", "21"], "--at = 21"),
        (vec![spin_up, "--out", "x", "--at", "nan"], "--at = NaN"),
        (
            vec![turning, "--out", "x"],
            "there is no static equilibrium",
        ),
    ] {
        let output = linearize(&dir, &args);
        let err = String::from_utf8(output.stderr.clone()).unwrap();
        assert_eq!(output.status.code(), Some(2), "{args:?}: {err}");
        assert_eq!(err.lines().count(), 1, "{err}");
        assert!(err.contains(needle), "{needle:?} not in {err:?}");
        assert!(!dir.join("x").exists(), "{args:?} wrote x/");
    }
    fs::remove_dir_all(&dir).unwrap();
}
