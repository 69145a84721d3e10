//! Integration tests of `ritz accuracy`: the files, the JSON (every model, order and
//! path of the catalogue), convergence with order at the smallest amplitude, and usage
//! errors.

use std::path::PathBuf;
use std::process::{Command, Output};
use std::sync::OnceLock;
use std::time::Instant;

use ritz::{Kinematics, Path};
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
            let errors = c["errors"].as_array().expect("errors");
            assert_eq!(errors.len(), amplitudes.len());
        }
    }
}

/// A reproducible sequence in `[−1, 1)` (64-bit LCG, top bits): the test's own strain
/// fields, not the command's.
struct Lcg(u64);

impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    }
}

/// `count` fields of `model` at `∫|K| = amplitude`: curvature entries uniform in
/// `[−1, 1]`, shear entries a tenth of that, scaled (the command's recipe, other numbers).
fn fields(model: &ritz::ModelInfo, amplitude: f64, count: usize, seed: u64) -> Vec<Vec<f64>> {
    let mut lcg = Lcg(seed);
    (0..count)
        .map(|_| {
            let d: Vec<f64> = model
                .coordinates
                .iter()
                .map(|c| {
                    let v = lcg.next();
                    if c.field.is_curvature() { v } else { 0.1 * v }
                })
                .collect();
            let field = ritz::reference::exact::RitzField {
                coordinates: model.coordinates,
                q: &d,
            };
            let theta = ritz::reference::truncation::total_curvature(&field);
            let size = if theta > 0.0 {
                theta
            } else {
                d.iter().fold(0.0f64, |m, v| m.max(v.abs()))
            };
            d.iter().map(|v| v * amplitude / size).collect()
        })
        .collect()
}

/// The test's own time per call of `f`, ns: the median of 7 batches of about 2 ms, the
/// inputs in turn.
fn time_ns(inputs: &[Vec<f64>], mut f: impl FnMut(&[f64]) -> ritz::Pose) -> f64 {
    let mut calls = 0usize;
    let start = Instant::now();
    while calls < inputs.len() || start.elapsed().as_secs_f64() < 2e-3 {
        std::hint::black_box(f(std::hint::black_box(&inputs[calls % inputs.len()])));
        calls += 1;
    }
    let mut times: Vec<f64> = (0..7)
        .map(|_| {
            let start = Instant::now();
            for k in 0..calls {
                std::hint::black_box(f(std::hint::black_box(&inputs[k % inputs.len()])));
            }
            start.elapsed().as_secs_f64() * 1e9 / calls as f64
        })
        .collect();
    times.sort_by(f64::total_cmp);
    times[3]
}

/// The reported times against the test's own timing of the same functions on other
/// fields of the same amplitudes: the exact reference per amplitude, and every
/// configuration. Timings on a shared, loaded machine vary (measured over two runs:
/// single ratios reported / own from 0.13 to 9.6, each model's median from 0.54 to 1.07),
/// so each model's median ratio must lie within a factor `MEDIAN_FACTOR` and every single
/// ratio within `SINGLE_FACTOR`: a wrong unit or batch count moves all of them by 1000
/// or the batch size, times given to the wrong configuration (they span 10 ns to 100 µs)
/// single ones.
#[test]
fn reported_times_agree_with_an_independent_timing() {
    const MEDIAN_FACTOR: f64 = 4.0;
    const SINGLE_FACTOR: f64 = 40.0;
    let (_, value) = quick_run();
    for info in ritz_catalogue::catalogue() {
        let mut ratios: Vec<(f64, String)> = Vec::new();
        let m = model(value, info.name);
        let per_amplitude: Vec<Vec<Vec<f64>>> = [0.1, 0.5, 1.0, 2.0]
            .iter()
            .map(|&a| fields(info, a, 4, 7))
            .collect();
        for (e, inputs) in m["exact"]
            .as_array()
            .expect("exact")
            .iter()
            .zip(&per_amplitude)
        {
            let reported = e["time_ns"].as_f64().expect("a time");
            let own = time_ns(inputs, |q| {
                let field = ritz::reference::exact::RitzField {
                    coordinates: info.coordinates,
                    q,
                };
                ritz::reference::exact::pose(&field, 1.0).pose
            });
            ratios.push((reported / own, format!("exact at {}", e["amplitude"])));
        }
        let ring: Vec<Vec<f64>> = per_amplitude.concat();
        for c in configurations(m) {
            let path = c["path"].as_str().expect("a path");
            let order = c["order"].as_u64().expect("an order") as usize;
            let segments = c["segments"].as_u64().map(|n| n as usize);
            let reported = c["time_ns"].as_f64().expect("a time");
            let own = if path == Path::Generic.name() {
                let generic =
                    ritz::reference::generic::GenericKinematics::new(info.coordinates, order)
                        .expect("a compiled order");
                time_ns(&ring, |q| generic.tip(q))
            } else {
                let v = info
                    .variants
                    .iter()
                    .chain(info.magnus)
                    .find(|v| v.path.name() == path && v.order == order && v.segments == segments)
                    .unwrap_or_else(|| panic!("{c}"));
                time_ns(&ring, |q| v.kinematics.tip(q))
            };
            ratios.push((reported / own, format!("{path} {order} {segments:?}")));
        }
        ratios.sort_by(|a, b| a.0.total_cmp(&b.0));
        let (low, high) = (&ratios[0], &ratios[ratios.len() - 1]);
        let median = ratios[ratios.len() / 2].0;
        eprintln!(
            "{}: reported / own time of {} configurations from {:.3} ({}) to {:.3} ({}), median {median:.3}",
            info.name,
            ratios.len(),
            low.0,
            low.1,
            high.0,
            high.1
        );
        assert!(
            (1.0 / MEDIAN_FACTOR..=MEDIAN_FACTOR).contains(&median),
            "{}: median reported / own time {median}",
            info.name
        );
        for (ratio, what) in [low, high] {
            assert!(
                (1.0 / SINGLE_FACTOR..=SINGLE_FACTOR).contains(ratio),
                "{} {what}: reported / own time {ratio}",
                info.name
            );
        }
    }
}

/// The reported errors checked against theory and against each other (on the quick
/// run's seeded fields; measured values in brackets):
/// - truncated series of the same order (expanded, recursive, generic: three programs
///   of the same polynomial) report the same median and worst to rounding, within
///   `100 ε e^A` (the terms sum to at most `e^A`) [spread ≤ 8.9e-16];
/// - on the same directions scaled from ∫|K| = 0.1 to 0.5 the median error of the
///   order-`m` series grows like its first omitted term, by `5^(m+1)`: log₅ of the
///   ratio within `SLOPE_TOLERANCE` of `m + 1` where the error at 0.1 is above rounding
///   [−0.017 to 0.0014];
/// - at A = 0.5, 1, 2 the worst error of the series is of the size of THEORY.md's bound
///   `Σ_{j>m} A^j/j! = e^A − Σ_{j≤m} A^j/j!` (the closed form, well conditioned there):
///   at most the bound, at least `BOUND_FLOOR` times it [0.29 to 0.96]. With shear the
///   bound is not a theorem (θ leaves out the shear angles) and the full run's fields
///   exceed it in places; on these fields it holds.
#[test]
fn reported_errors_agree_with_theory_and_across_strategies() {
    const ROUNDING: f64 = 1e-13;
    const SLOPE_TOLERANCE: f64 = 0.17;
    const BOUND_FLOOR: f64 = 0.03;
    let (_, value) = quick_run();
    let amplitudes = [0.1f64, 0.5, 1.0, 2.0];
    assert_eq!(value["amplitudes"], serde_json::json!(amplitudes));
    for m in models(value) {
        let configs = configurations(m);
        let stats = |c: &Value, a: usize| {
            let e = &c["errors"][a];
            (
                e["median"].as_f64().expect("a median"),
                e["worst"].as_f64().expect("a worst"),
            )
        };
        for c in configs {
            for a in 0..amplitudes.len() {
                let (median, worst) = stats(c, a);
                assert!(0.0 <= median && median <= worst, "{c}");
            }
        }
        let series: Vec<&Value> = configs.iter().filter(|c| c["segments"].is_null()).collect();
        for c in &series {
            let what = format!("{} {} {}", m["name"], c["path"], c["order"]);
            let order = c["order"].as_u64().expect("an order") as i32;
            for b in series.iter().filter(|b| b["order"] == c["order"]) {
                for (a, amplitude) in amplitudes.iter().enumerate() {
                    let ((mc, wc), (mb, wb)) = (stats(c, a), stats(b, a));
                    let allowed = 100.0 * f64::EPSILON * amplitude.exp();
                    assert!(
                        (mc - mb).abs() <= allowed && (wc - wb).abs() <= allowed,
                        "{what} and {} at ∫|K| = {amplitude}: median/worst {mc:e}/{wc:e} vs \
                         {mb:e}/{wb:e}",
                        b["path"]
                    );
                }
            }
            let ((small, _), (large, _)) = (stats(c, 0), stats(c, 1));
            if small > ROUNDING {
                let slope = (large / small).ln() / 5f64.ln();
                assert!(
                    (slope - f64::from(order + 1)).abs() <= SLOPE_TOLERANCE,
                    "{what}: median {small:e} at 0.1, {large:e} at 0.5: slope {slope}"
                );
            }
            for (a, &amplitude) in amplitudes.iter().enumerate().skip(1) {
                let partial: f64 = (0..=order)
                    .map(|j| amplitude.powi(j) / (1..=j).map(f64::from).product::<f64>())
                    .sum();
                let bound = amplitude.exp() - partial;
                let (_, worst) = stats(c, a);
                if worst > ROUNDING {
                    assert!(
                        BOUND_FLOOR * bound <= worst && worst <= bound,
                        "{what} at ∫|K| = {amplitude}: worst {worst:e}, bound {bound:e}"
                    );
                }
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
    // Each wrong command line names an output directory (but the one that lacks its
    // value): a usage error must not create it, let alone measure and write there.
    let dir = scratch("bad");
    let out = dir.to_str().expect("a UTF-8 temporary path");
    for args in [
        &["accuracy", "--out", out, "--bogus"][..],
        &["accuracy", "--quick", "--out", out, "--out"][..],
        &["accuracy", "--out"][..],
        &["accuracy", "--out", out, "extra"][..],
        &["accuracy", "--quick", "--out", out, "--json=yes"][..],
    ] {
        let output = ritz(args);
        let err = stderr(&output);
        assert_eq!(output.status.code(), Some(2), "{args:?}: {err}");
        assert!(output.stdout.is_empty(), "{args:?} wrote to stdout");
        assert_eq!(err.lines().count(), 1, "{args:?}: {err:?}");
        assert!(err.starts_with("error: "), "{args:?}: {err}");
        assert!(!dir.exists(), "{args:?} created {}", dir.display());
    }
    let help = ritz(&["accuracy", "--help"]);
    assert!(help.status.success());
    let text = String::from_utf8(help.stdout).expect("UTF-8");
    assert!(text.contains("--quick") && text.contains("--out"), "{text}");
}
