//! Integration tests of `ritz accuracy`: the files, the JSON (every model, order and
//! path of the catalogue), convergence with order at the smallest amplitude, and usage
//! errors.

use std::path::PathBuf;
use std::process::{Command, Output};
use std::sync::OnceLock;

use ritz::Path;
use serde_json::Value;

fn ritz(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_ritz"))
        .args(args)
        .output()
        .expect("ritz runs")
}

fn stderr(output: &Output) -> String {
    String::from_utf8(output.stderr.clone()).expect("stderr is UTF-8")
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("ritz-accuracy-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// One quick run, shared by the tests: its output directory and its JSON.
fn quick_run() -> &'static (PathBuf, Value) {
    static RUN: OnceLock<(PathBuf, Value)> = OnceLock::new();
    RUN.get_or_init(|| {
        let dir = scratch("quick");
        let output = ritz(&[
            "accuracy",
            "--quick",
            "--json",
            "--out",
            dir.to_str().expect("a UTF-8 temporary path"),
        ]);
        assert!(output.status.success(), "{}", stderr(&output));
        let text = String::from_utf8(output.stdout).expect("stdout is UTF-8");
        let value: Value = serde_json::from_str(&text).expect("--json prints JSON");
        (dir, value)
    })
}

fn models(value: &Value) -> &Vec<Value> {
    value["models"].as_array().expect("models is an array")
}

fn model<'a>(value: &'a Value, name: &str) -> &'a Value {
    models(value)
        .iter()
        .find(|m| m["name"] == name)
        .unwrap_or_else(|| panic!("model {name} missing"))
}

fn configurations(model: &Value) -> &Vec<Value> {
    model["configurations"]
        .as_array()
        .expect("configurations is an array")
}

#[test]
fn writes_the_report_and_the_plot_without_temporary_files() {
    let (dir, _) = quick_run();
    let report = std::fs::read_to_string(dir.join("ACCURACY.md")).expect("ACCURACY.md");
    assert!(
        report.contains("# Accuracy and cost of every path"),
        "{report}"
    );
    assert!(report.contains("## Reading"), "{report}");
    // The automatic choice at 0.1 rad and 1e-3: order 2 (bound after m = 1 at θ = 0.1 is
    // 5.2e-3, after m = 2 1.7e-4), for every model.
    assert!(report.contains("## Automatic choice"), "{report}");
    assert!(
        ["expanded", "recursive"]
            .iter()
            .any(|s| report.contains(&format!("| `rollup` | 0.1 rad | 1e-3 | {s} 2 · "))),
        "{report}"
    );
    for model in ritz_catalogue::catalogue() {
        assert!(
            report.contains(&format!("### `{}`", model.name)),
            "{}",
            model.name
        );
    }
    let svg = std::fs::read_to_string(dir.join("accuracy.svg")).expect("accuracy.svg");
    assert!(svg.starts_with("<svg"), "{}", &svg[..60.min(svg.len())]);
    assert!(svg.trim_end().ends_with("</svg>"));
    assert!(svg.contains("tip time (ns)"));
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .expect("the output directory")
        .map(|e| {
            e.expect("an entry")
                .file_name()
                .to_string_lossy()
                .into_owned()
        })
        .collect();
    names.sort();
    assert_eq!(names, ["ACCURACY.md", "accuracy.svg"]);
}

#[test]
fn the_json_has_every_model_order_and_path() {
    let (_, value) = quick_run();
    assert_eq!(value["quick"], true);
    let amplitudes: Vec<f64> = value["amplitudes"]
        .as_array()
        .expect("amplitudes")
        .iter()
        .map(|a| a.as_f64().expect("a number"))
        .collect();
    assert_eq!(amplitudes, [0.1, 0.5, 1.0, 2.0]);
    assert_eq!(models(value).len(), ritz_catalogue::catalogue().len());
    for info in ritz_catalogue::catalogue() {
        let m = model(value, info.name);
        assert_eq!(m["coordinates"], info.coordinates.len());
        let exact = m["exact"].as_array().expect("exact");
        assert_eq!(exact.len(), amplitudes.len(), "{}", info.name);
        assert!(exact.iter().all(|e| e["time_ns"].as_f64().unwrap() > 0.0));
        let configs = configurations(m);
        let find = |path: &str, order: usize, segments: Option<usize>| {
            configs.iter().find(|c| {
                c["path"] == path
                    && c["order"] == order
                    && c["segments"].as_u64().map(|n| n as usize) == segments
            })
        };
        // Every compiled variant, of every strategy, and the generic evaluator at every
        // compiled order.
        let compiled = info.variants.iter().chain(info.magnus);
        for v in compiled {
            let c = find(v.path.name(), v.order, v.segments)
                .unwrap_or_else(|| panic!("{} {:?} {} missing", info.name, v.path, v.order));
            assert_eq!(c["lines"], v.lines);
            assert_eq!(c["operations"]["tip"], v.operations.tip);
        }
        for order in info.all_orders() {
            let c = find(Path::Generic.name(), order, None)
                .unwrap_or_else(|| panic!("{} generic {order} missing", info.name));
            assert!(c["operations"].is_null());
        }
        let mut keys: Vec<_> = info
            .variants
            .iter()
            .chain(info.magnus)
            .map(|v| (v.path, v.order, v.segments))
            .collect();
        keys.sort_unstable();
        keys.dedup();
        assert_eq!(
            configs.len(),
            keys.len() + info.all_orders().len(),
            "{}",
            info.name
        );
        for c in configs {
            assert!(c["time_ns"].as_f64().expect("a time") > 0.0, "{c}");
            let errors = c["errors"].as_array().expect("errors");
            assert_eq!(errors.len(), amplitudes.len());
            for e in errors {
                let median = e["median"].as_f64().expect("a finite median");
                let worst = e["worst"].as_f64().expect("a finite worst");
                assert!(0.0 <= median && median <= worst, "{c}");
            }
        }
    }
}

/// At ∫|K| = 0.1 rad the median error of each truncated series falls with the order
/// (by at least a factor 2 per order) until it reaches the rounding level; Magnus falls
/// with the segments.
#[test]
fn errors_decrease_with_order_at_the_smallest_amplitude() {
    const ROUNDING: f64 = 1e-13;
    let (_, value) = quick_run();
    for m in models(value) {
        let configs = configurations(m);
        let median = |c: &Value| c["errors"][0]["median"].as_f64().expect("a median");
        let mut curves: Vec<(String, Vec<(u64, f64)>)> = Vec::new();
        for c in configs {
            let (key, x) = match c["segments"].as_u64() {
                Some(n) => (format!("{} {}", c["path"], c["order"]), n),
                None => (c["path"].to_string(), c["order"].as_u64().unwrap()),
            };
            match curves.iter_mut().find(|(k, _)| *k == key) {
                Some((_, points)) => points.push((x, median(c))),
                None => curves.push((key, vec![(x, median(c))])),
            }
        }
        for (key, mut points) in curves {
            points.sort_by_key(|p| p.0);
            for pair in points.windows(2) {
                let ((a, ea), (b, eb)) = (pair[0], pair[1]);
                if eb > ROUNDING {
                    assert!(
                        eb < 0.5 * ea,
                        "{} {key}: error {ea:e} at {a}, {eb:e} at {b}",
                        m["name"]
                    );
                }
            }
        }
    }
}

#[test]
fn bad_flags_exit_2_with_one_line() {
    let dir = scratch("bad");
    for args in [
        &["accuracy", "--bogus"][..],
        &["accuracy", "--out"][..],
        &["accuracy", "extra"][..],
        &["accuracy", "--json=yes"][..],
    ] {
        let output = ritz(args);
        let err = stderr(&output);
        assert_eq!(output.status.code(), Some(2), "{args:?}: {err}");
        assert!(output.stdout.is_empty(), "{args:?} wrote to stdout");
        assert_eq!(err.lines().count(), 1, "{args:?}: {err:?}");
        assert!(err.starts_with("error: "), "{args:?}: {err}");
    }
    assert!(!dir.exists());
    let help = ritz(&["accuracy", "--help"]);
    assert!(help.status.success());
    let text = String::from_utf8(help.stdout).expect("UTF-8");
    assert!(text.contains("--quick") && text.contains("--out"), "{text}");
}
