//! Integration tests of the `ritz` command line: the contract other tools rely on.

use std::io::Write;
use std::process::{Command, Output, Stdio};

use serde_json::Value;

fn ritz(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_ritz"))
        .args(args)
        .output()
        .expect("ritz runs")
}

fn ritz_with_stdin(args: &[&str], input: &str) -> Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_ritz"))
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("ritz runs");
    child
        .stdin
        .take()
        .expect("stdin is piped")
        .write_all(input.as_bytes())
        .expect("stdin takes the input");
    child.wait_with_output().expect("ritz finishes")
}

fn stdout(output: &Output) -> String {
    String::from_utf8(output.stdout.clone()).expect("stdout is UTF-8")
}

fn stderr(output: &Output) -> String {
    String::from_utf8(output.stderr.clone()).expect("stderr is UTF-8")
}

/// Runs `ritz eval …`, expects success and one JSON line.
fn eval(args: &[&str]) -> Value {
    let mut full = vec!["eval"];
    full.extend_from_slice(args);
    let output = ritz(&full);
    assert!(
        output.status.success(),
        "ritz {full:?} failed: {}",
        stderr(&output)
    );
    let text = stdout(&output);
    assert_eq!(text.lines().count(), 1, "one line expected, got {text:?}");
    serde_json::from_str(&text).expect("eval prints JSON")
}

fn numbers(value: &Value) -> Vec<f64> {
    value
        .as_array()
        .expect("an array")
        .iter()
        .map(|v| v.as_f64().expect("a number"))
        .collect()
}

fn usizes(value: &Value) -> Vec<usize> {
    value
        .as_array()
        .expect("an array")
        .iter()
        .map(|v| v.as_u64().expect("an integer") as usize)
        .collect()
}

/// The rotation (rows) and displacement of a result, as 12 numbers.
fn pose(result: &Value) -> Vec<f64> {
    let mut all: Vec<f64> = result["rotation"]
        .as_array()
        .expect("rotation rows")
        .iter()
        .flat_map(numbers)
        .collect();
    assert_eq!(all.len(), 9, "3 x 3 rotation in {result}");
    let u = numbers(&result["displacement"]);
    assert_eq!(u.len(), 3);
    all.extend(u);
    all
}

fn max_abs_difference(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

fn listing() -> Vec<Value> {
    let output = ritz(&["eval", "--list"]);
    assert!(output.status.success(), "{}", stderr(&output));
    let text = stdout(&output);
    let list: Value = serde_json::from_str(&text).expect("--list prints JSON");
    list.as_array().expect("--list prints an array").clone()
}

fn find<'a>(list: &'a [Value], name: &str) -> &'a Value {
    list.iter()
        .find(|m| m["model"] == name)
        .unwrap_or_else(|| panic!("model {name} missing from --list"))
}

#[test]
fn list_describes_the_catalogue() {
    let list = listing();
    let planar = find(&list, "planar");
    assert_eq!(planar["fields"], serde_json::json!(["K3", "phi12"]));
    assert_eq!(planar["basis"], "legendre");
    assert_eq!(planar["modes"], 3);
    // The catalogue as docs/ARCHITECTURE.md ("The catalogue") lists it.
    assert_eq!(usizes(&planar["orders"]), [1, 2, 3, 4, 5, 6, 8]);
    assert_eq!(
        usizes(&planar["strategies"]["recursive"]),
        [1, 2, 3, 4, 5, 6, 8]
    );
    assert_eq!(usizes(&planar["strategies"]["expanded"]), [1, 2, 3, 4]);
    assert!(planar.get("field_bases").is_none());

    let spatial = find(&list, "spatial");
    assert_eq!(
        spatial["fields"],
        serde_json::json!(["K1", "K2", "K3", "phi12", "phi13"])
    );
    assert_eq!(usizes(&spatial["orders"]), [1, 2, 3, 4, 6]);
    assert_eq!(usizes(&spatial["strategies"]["expanded"]), [1, 2, 3]);
    let rollup = find(&list, "rollup");
    assert_eq!(rollup["fields"], serde_json::json!(["K3"]));
    assert_eq!(usizes(&rollup["orders"]), [1, 2, 4, 8, 16, 32]);
    assert_eq!(
        usizes(&rollup["strategies"]["expanded"]),
        [1, 2, 4, 8, 16, 32]
    );
    for model in &list {
        let strategies = model["strategies"].as_object().expect("strategies");
        assert!(!strategies.is_empty());
        for (name, orders) in strategies {
            assert!(name == "expanded" || name == "recursive", "{name}");
            assert!(!usizes(orders).is_empty(), "empty {name} in {model}");
        }
        let segments = if model["model"] == "spatial" {
            serde_json::json!([1])
        } else {
            serde_json::json!([1, 8])
        };
        assert_eq!(
            model["magnus"],
            serde_json::json!([
                {"order": 4, "segments": segments},
                {"order": 6, "segments": segments}
            ]),
            "{model}"
        );
    }
}

#[test]
fn magnus_is_selected_by_order_and_segments() {
    let q = "--q=0.3,-0.2,0.1,0.04,0.02,-0.01";
    for xi in ["--xi=1", "--xi=0.7"] {
        let exact = pose(&eval(&["--model", "planar", "--order", "exact", q, xi]));
        let mut errors = Vec::new();
        for (order, segments) in [("4", "1"), ("4", "8"), ("6", "1"), ("6", "8")] {
            let result = eval(&[
                "--model",
                "planar",
                "--order",
                order,
                "--strategy",
                "magnus",
                "--segments",
                segments,
                q,
                xi,
            ]);
            assert_eq!(result["path"], "magnus");
            assert_eq!(result["order"], order.parse::<u64>().unwrap());
            assert_eq!(result["segments"], segments.parse::<u64>().unwrap());
            errors.push(max_abs_difference(&pose(&result), &exact));
        }
        // More segments and a higher order are closer to the exact pose.
        assert!(errors[1] < errors[0] / 100.0, "{errors:?}");
        assert!(errors[3] < 1e-9, "{errors:?}");
    }
    // The series strategies report no segments.
    let series = eval(&["--model", "planar", "--order", "2", q]);
    assert!(series.get("segments").is_none(), "{series}");

    let input = concat!(
        r#"{"model": "rollup", "order": 6, "strategy": "magnus", "segments": 8, "q": [1.0]}"#,
        "\n",
        r#"{"model": "rollup", "order": 6, "strategy": "magnus", "segments": 3, "q": [1.0]}"#,
        "\n",
    );
    let output = ritz_with_stdin(&["eval", "--batch"], input);
    assert_eq!(output.status.code(), Some(2));
    let lines: Vec<Value> = stdout(&output)
        .lines()
        .map(|l| serde_json::from_str(l).expect("JSON"))
        .collect();
    assert_eq!(lines[0]["segments"], 8);
    let (s, c) = 1.0f64.sin_cos();
    let expected = [c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0, s - 1.0, 1.0 - c, 0.0];
    assert!(max_abs_difference(&pose(&lines[0]), &expected) < 1e-14);
    let message = lines[1]["error"].as_str().expect("an error object");
    assert!(message.starts_with("segments 3 "), "{message}");
    assert!(message.contains("1 or 8"), "{message}");
}

#[test]
fn bad_magnus_combinations_exit_2_naming_the_flag() {
    let q6 = "--q=0.1,0,0,0,0,0";
    let magnus = |order: &'static str, rest: &[&'static str]| -> Vec<&'static str> {
        let mut args = vec![
            "eval",
            "--model",
            "planar",
            "--order",
            order,
            "--strategy",
            "magnus",
            q6,
        ];
        args.extend_from_slice(rest);
        args
    };
    let cases: Vec<(Vec<&str>, &[&str])> = vec![
        (magnus("5", &["--segments", "8"]), &["--order 5", "4 or 6"]),
        (
            magnus("4", &["--segments", "3"]),
            &["--segments 3", "1 or 8"],
        ),
        (magnus("6", &[]), &["--segments", "1 or 8"]),
        (
            magnus("4", &["--segments", "x"]),
            &["--segments \"x\"", "positive integer"],
        ),
        (magnus("4", &["--segments=-1"]), &["--segments \"-1\""]),
        (
            vec![
                "eval",
                "--model",
                "planar",
                "--order",
                "4",
                "--strategy",
                "recursive",
                "--segments",
                "4",
                q6,
            ],
            &["--segments 4", "--strategy magnus"],
        ),
        (
            vec![
                "eval",
                "--model",
                "planar",
                "--order",
                "4",
                "--segments",
                "4",
                q6,
            ],
            &["--segments 4", "--strategy magnus"],
        ),
        (
            vec![
                "eval",
                "--model",
                "planar",
                "--order",
                "exact",
                "--strategy",
                "magnus",
                "--segments",
                "4",
                q6,
            ],
            &["exact"],
        ),
    ];
    for (args, needles) in cases {
        let output = ritz(&args);
        let err = stderr(&output);
        assert_eq!(output.status.code(), Some(2), "{args:?}: {err}");
        assert!(output.stdout.is_empty(), "{args:?} wrote to stdout");
        assert_eq!(err.lines().count(), 1, "{args:?}: {err:?}");
        assert!(err.starts_with("error: "), "{args:?}: {err}");
        for needle in needles {
            assert!(err.contains(needle), "{args:?}: {err} lacks {needle:?}");
        }
    }
    // --segments belongs to a single request: not with --list.
    let output = ritz(&["eval", "--list", "--segments", "4"]);
    assert_eq!(output.status.code(), Some(2));
}

#[test]
fn every_path_agrees_at_order_two() {
    let q = "--q=0.01,-0.005,0.003,0.004,0.002,-0.001";
    for xi in ["--xi=1", "--xi=0.7"] {
        let base = ["--model", "planar", "--order", "2", q, xi];
        let default = eval(&base);
        assert_eq!(default["model"], "planar");
        assert_eq!(default["order"], 2);
        let reference = pose(&default);
        for strategy in ["expanded", "recursive", "generic"] {
            let mut args = base.to_vec();
            args.extend(["--strategy", strategy]);
            let result = eval(&args);
            assert_eq!(result["path"], strategy);
            let d = max_abs_difference(&pose(&result), &reference);
            assert!(d < 1e-13, "{strategy} at {xi}: differs by {d}");
        }
        let exact = eval(&["--model", "planar", "--order", "exact", q, xi]);
        assert_eq!(exact["order"], "exact");
        assert_eq!(exact["path"], "exact");
        let d = max_abs_difference(&pose(&exact), &reference);
        // O(ε^3) with ε ~ 1e-2; the pose itself is O(ε), so this is not vacuous.
        assert!(d < 1e-5, "order 2 vs exact at {xi}: {d}");
        assert!(d > 0.0, "order 2 should not be exact");
        assert!(reference[3].abs() > 1e-3, "a non-trivial rotation");
    }
}

#[test]
fn coordinates_are_reported_in_q_order() {
    let result = eval(&["--model", "planar", "--order", "1", "--q=0,0,0,0,0,0"]);
    assert_eq!(result["xi"], 1.0);
    let coordinates = result["coordinates"].as_array().expect("coordinates");
    let names: Vec<(String, u64)> = coordinates
        .iter()
        .map(|c| {
            (
                c["field"].as_str().expect("field").to_string(),
                c["mode"].as_u64().expect("mode"),
            )
        })
        .collect();
    let expected: Vec<(String, u64)> = ["K3", "phi12"]
        .iter()
        .flat_map(|f| (0..3).map(move |m| (f.to_string(), m)))
        .collect();
    assert_eq!(names, expected);
    // P2(2ξ − 1) = 1 − 6ξ + 6ξ².
    assert_eq!(numbers(&coordinates[2]["trial"]), vec![1.0, -6.0, 6.0]);
    assert_eq!(
        coordinates[2]["trial_exact"],
        serde_json::json!(["1", "-6", "6"])
    );
    // q = 0: the undeformed pose.
    let p = pose(&result);
    let identity = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0];
    assert_eq!(max_abs_difference(&p, &identity), 0.0);
}

#[test]
fn constant_curvature_rolls_up_exactly() {
    let result = eval(&[
        "--model", "rollup", "--order", "exact", "--xi", "1", "--q", "1.0",
    ]);
    let p = pose(&result);
    let (s, c) = 1.0f64.sin_cos();
    let expected = [c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0, s - 1.0, 1.0 - c, 0.0];
    let d = max_abs_difference(&p, &expected);
    assert!(d < 1e-12, "rollup exact tip off by {d}: {p:?}");
    // The compiled order-32 series agrees too.
    let series = eval(&["--model", "rollup", "--order", "32", "--q", "1.0"]);
    let d = max_abs_difference(&pose(&series), &expected);
    assert!(d < 1e-12, "rollup order 32 off by {d}");
}

#[test]
fn negative_values_are_accepted() {
    let attached = eval(&[
        "--model",
        "planar",
        "--order",
        "3",
        "--q=-0.1,0.2,-0.05,0.01,-0.02,0.0",
        "--xi=0.25",
    ]);
    assert_eq!(attached["xi"], 0.25);
    let separate = eval(&[
        "--model",
        "planar",
        "--order",
        "3",
        "--q",
        "-0.1,0.2,-0.05,0.01,-0.02,0.0",
        "--xi",
        "0.25",
    ]);
    assert_eq!(pose(&attached), pose(&separate));
    // θ3(1/4) = ∫_0^{1/4} K3 < 0 here, so R_10 = sin θ3 < 0.
    let p = pose(&attached);
    assert!(p[3] < -1e-3, "rotation should be negative: {p:?}");
}

#[test]
fn batch_reports_bad_lines_in_place() {
    let input = concat!(
        r#"{"model": "planar", "order": 3, "strategy": "recursive", "xi": 0.5, "q": [0.1, 0, 0, 0, 0, 0]}"#,
        "\n",
        r#"{"model": "planar", "order": 3, "q": [0.1, 0]}"#,
        "\n",
        "\n",
        r#"{"model": "rollup", "order": "exact", "q": [1.0]}"#,
        "\n",
    );
    let output = ritz_with_stdin(&["eval", "--batch"], input);
    assert_eq!(output.status.code(), Some(2));
    let text = stdout(&output);
    let lines: Vec<Value> = text
        .lines()
        .map(|l| serde_json::from_str(l).expect("each output line is JSON"))
        .collect();
    assert_eq!(lines.len(), 3, "{text}");
    assert_eq!(lines[0]["path"], "recursive");
    assert_eq!(lines[0]["xi"], 0.5);
    let message = lines[1]["error"].as_str().expect("an error object");
    assert!(message.contains("6 coordinates"), "{message}");
    assert_eq!(lines[1].as_object().map(|o| o.len()), Some(1));
    assert_eq!(lines[2]["order"], "exact");
    assert!(stderr(&output).contains("6 coordinates"));

    // The batch result equals the single-request one.
    let single = eval(&[
        "--model",
        "planar",
        "--order",
        "3",
        "--strategy",
        "recursive",
        "--xi",
        "0.5",
        "--q",
        "0.1,0,0,0,0,0",
    ]);
    assert_eq!(lines[0], single);
}

#[test]
fn batch_of_good_lines_succeeds() {
    let input = concat!(
        r#"{"model": "planar", "order": 2, "q": [0.01, 0, 0, 0, 0, 0]}"#,
        "\n",
        r#"{"model": "spatial", "order": 5, "strategy": "generic", "xi": 0.3, "q": [0.1, 0, 0, 0, 0.2, 0, 0, 0, 0, 0]}"#,
        "\n",
    );
    let output = ritz_with_stdin(&["eval", "--batch"], input);
    assert_eq!(output.status.code(), Some(0), "{}", stderr(&output));
    assert_eq!(stdout(&output).lines().count(), 2);
    assert!(stderr(&output).is_empty());
}

#[test]
fn batch_rejects_unknown_keys() {
    let input = r#"{"model": "planar", "order": 2, "q": [0, 0, 0, 0, 0, 0], "colour": 1}"#;
    let output = ritz_with_stdin(&["eval", "--batch"], input);
    assert_eq!(output.status.code(), Some(2));
    let line: Value = serde_json::from_str(stdout(&output).trim()).expect("JSON");
    let message = line["error"].as_str().expect("an error object");
    assert!(message.contains("colour"), "{message}");
}

#[test]
fn wrong_input_exits_2_with_one_line() {
    let q6 = "--q=0.1,0,0,0,0,0";
    let cases: &[(&[&str], &str)] = &[
        (&["--model", "beam", "--order", "2", q6], "planar"),
        (
            &["--model", "planar", "--order", "2", "--q=0.1,0"],
            "6 coordinates",
        ),
        (
            &["--model", "planar", "--order", "2", "--q=0.1,0,nan,0,0,0"],
            "finite",
        ),
        (
            &["--model", "planar", "--order", "2", "--q=inf,0,0,0,0,0"],
            "finite",
        ),
        (
            &["--model", "planar", "--order", "2", "--xi=NaN", q6],
            "finite",
        ),
        (
            &["--model", "planar", "--order", "2", "--xi=1.5", q6],
            "[0, 1]",
        ),
        (
            &["--model", "planar", "--order", "2", "--xi=-0.1", q6],
            "[0, 1]",
        ),
        (&["--model", "planar", "--order", "0", q6], "order"),
        (&["--model", "planar", "--order", "9", q6], "1..=6, 8"),
        (
            &[
                "--model",
                "planar",
                "--order",
                "8",
                "--strategy",
                "expanded",
                q6,
            ],
            "1..=4",
        ),
        (
            &[
                "--model",
                "planar",
                "--order",
                "65",
                "--strategy",
                "generic",
                q6,
            ],
            "64",
        ),
        (
            &[
                "--model",
                "planar",
                "--order",
                "exact",
                "--strategy",
                "recursive",
                q6,
            ],
            "exact",
        ),
        (
            &[
                "--model",
                "planar",
                "--order",
                "2",
                "--strategy",
                "fast",
                q6,
            ],
            "generic",
        ),
        (&["--model", "planar", "--order", "two", q6], "two"),
        (&["--model", "planar", "--order", "-1", q6], "-1"),
        (
            &["--model", "planar", "--order", "2", "--q=0.1,x,0,0,0,0"],
            "\"x\"",
        ),
        (
            &["--model", "planar", "--order", "2", "--xi=half", q6],
            "half",
        ),
    ];
    for (args, needle) in cases {
        let mut full = vec!["eval"];
        full.extend_from_slice(args);
        let output = ritz(&full);
        let err = stderr(&output);
        assert_eq!(output.status.code(), Some(2), "{full:?}: {err}");
        assert!(output.stdout.is_empty(), "{full:?} wrote to stdout");
        assert_eq!(err.lines().count(), 1, "{full:?}: {err:?}");
        assert!(err.starts_with("error: "), "{full:?}: {err}");
        assert!(err.contains(needle), "{full:?}: {err} lacks {needle:?}");
    }
}

#[test]
fn usage_errors_exit_2() {
    for args in [
        &["eval", "--bogus"][..],
        &["eval", "--model", "planar"][..],
        &["eval", "--list", "--model", "planar"][..],
        &["frobnicate"][..],
    ] {
        let output = ritz(args);
        assert_eq!(output.status.code(), Some(2), "{args:?}");
        assert!(output.stdout.is_empty(), "{args:?}");
    }
}

#[test]
fn default_job_runs_the_spin_up_scene() {
    // From an empty directory: the scene comes from the source tree, outputs go to
    // ./out/spin_up/.
    let dir = std::env::temp_dir().join(format!("ritz-default-job-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temporary directory");
    let output = Command::new(env!("CARGO_BIN_EXE_ritz"))
        .current_dir(&dir)
        .output()
        .expect("ritz runs");
    assert!(output.status.success(), "{}", stderr(&output));
    let text = stdout(&output);
    assert!(text.contains("Spin-up"), "{text}");
    assert!(text.contains("completed"), "{text}");
    for file in ["series.csv", "summary.json", "tip.svg"] {
        assert!(
            dir.join("out/spin_up").join(file).is_file(),
            "{file} missing"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn demo_prints_the_order_by_order_table() {
    let output = ritz(&["demo"]);
    assert!(output.status.success(), "{}", stderr(&output));
    let text = stdout(&output);
    for model in listing() {
        let name = model["model"].as_str().expect("name");
        assert!(
            text.lines().any(|l| l.starts_with(&format!("{name}:"))),
            "demo lacks {name}:\n{text}"
        );
    }
    assert!(text.contains("tip error"), "{text}");
    assert!(text.contains("falls with order"), "{text}");
    assert!(text.lines().count() <= 70, "demo too long:\n{text}");
}
