//! `ACCURACY.md`: the tables and the reading generated from the numbers.

use super::*;

/// `ACCURACY.md`.
pub fn report(m: &Measurements) -> String {
    let mut s = String::new();
    let _ = write_report(&mut s, m);
    s
}

pub(super) fn write_report(s: &mut String, m: &Measurements) -> std::fmt::Result {
    let amplitudes = &m.amplitudes;
    writeln!(
        s,
        "<!-- Written by `cargo run --release -- accuracy --out docs`{}; the times depend on the machine and its load. -->",
        if m.quick { " (--quick)" } else { "" }
    )?;
    writeln!(s, "# Accuracy and cost of every path\n")?;
    writeln!(
        s,
        "The tip pose `R_ek(1)`, `u_k(1)` of every catalogue model by every compiled variant \
         (`ModelInfo::variants` and `ModelInfo::magnus`) and by the generic evaluator at each \
         compiled truncation order, against the exact reference \
         (`ritz::reference::exact::pose`, converged to about 1e-14). Error: max-abs entrywise difference over `R_ek` and `u_k`, median and \
         worst over {} seeded random strain fields at each total curvature `∫|K| dξ` = {} rad. \
         Time: median over {} batches of the time per `tip` call. Plot: `accuracy.svg`. Run \
         took {:.0} s.\n",
        m.budget.fields,
        join(amplitudes.iter().map(|a| number(*a))),
        m.budget.repeats,
        m.wall_time_s
    )?;

    writeln!(s, "## Cheapest configuration meeting each tolerance\n")?;
    writeln!(
        s,
        "By measured tip time, among all configurations whose *worst* error over the fields \
         is within the tolerance (— where none is).\n"
    )?;
    for model in &m.models {
        write!(s, "| `{}` ∫\\|K\\| |", model.name)?;
        for t in &m.tolerances {
            write!(s, " ≤ {t:e} |")?;
        }
        writeln!(s)?;
        writeln!(s, "|---|{}", "---|".repeat(m.tolerances.len()))?;
        for &a in amplitudes {
            write!(s, "| {} rad |", number(a))?;
            for &t in &m.tolerances {
                match cheapest(&model.configurations, a, t) {
                    Some(c) => write!(s, " {} · {} |", c.label(), duration(c.time_ns))?,
                    None => write!(s, " — |")?,
                }
            }
            writeln!(s)?;
        }
        writeln!(s)?;
    }

    automatic_choice(s, m)?;

    writeln!(s, "## Reading\n")?;
    for line in reading(m) {
        writeln!(s, "- {line}")?;
    }
    writeln!(s)?;

    writeln!(s, "## Every configuration\n")?;
    writeln!(
        s,
        "Per amplitude: median / worst tip error over the fields. `ops`: operations of the \
         emitted `tip` function (`ritz::Operations`; Magnus also calls `ritz::se3` functions, \
         see CATALOGUE.md); `lines`: of the variant's generated file (`Variant::lines`); the \
         generic evaluator is runtime code and has neither.\n"
    )?;
    for model in &m.models {
        write!(
            s,
            "### `{}` — {}, {} coordinate{}",
            model.name,
            model.fields.join(", "),
            model.coordinates,
            if model.coordinates == 1 { "" } else { "s" }
        )?;
        match model.generation_time_s {
            Some(t) => writeln!(s, "; generated in {t:.2} s (`Model::generate`)\n")?,
            None => writeln!(s, "; generation not timed (--quick)\n")?,
        }
        write!(s, "Exact reference tip time:")?;
        for (i, e) in model.exact.iter().enumerate() {
            let sep = if i == 0 { "" } else { "," };
            write!(
                s,
                "{sep} {} at {} rad",
                duration(e.time_ns),
                number(e.amplitude)
            )?;
        }
        writeln!(s, ".\n")?;
        write!(s, "| path | order | segments | ops | lines | tip time |")?;
        for a in amplitudes {
            write!(s, " {} rad |", number(*a))?;
        }
        writeln!(s)?;
        writeln!(
            s,
            "|---|---:|---:|---:|---:|---:|{}",
            "---:|".repeat(amplitudes.len())
        )?;
        for c in &model.configurations {
            write!(
                s,
                "| {} | {} | {} | {} | {} | {} |",
                c.path,
                c.order,
                c.segments.map_or(String::new(), |n| n.to_string()),
                c.operations.map_or("—".to_string(), |o| o.tip.to_string()),
                c.lines.map_or("—".to_string(), |l| l.to_string()),
                duration(c.time_ns)
            )?;
            for e in &c.errors {
                write!(s, " {} / {} |", sci(e.median), sci(e.worst))?;
            }
            writeln!(s)?;
        }
        writeln!(s)?;
    }

    writeln!(s, "## How the numbers are made\n")?;
    writeln!(
        s,
        "- Strain fields: per model, {} directions `d` from SplitMix64 seeded by the model \
         name, entries uniform in [−1, 1], shear-angle entries times {}; at amplitude `A` the \
         field is `q = (A / θ(d)) d`, `θ = ∫_0^1 |K| dξ` (3-point Gauss–Legendre, 64 panels), \
         so the total curvature is exactly `A` and the shear angles scale with it. The same \
         directions at every amplitude.",
        m.budget.fields,
        number(m.shear_ratio)
    )?;
    writeln!(
        s,
        "- Time: `tip(q)` through `std::hint::black_box`, each call on the next field of a \
         ring of all fields of all amplitudes (the exact reference, whose step count adapts: \
         the fields of each amplitude); {} s of warm-up sizes a batch of about {} ms; the \
         median of {} batches. One thread; absolute times vary with machine and load, ratios \
         less so.",
        number(m.budget.warm_up_s),
        number(m.budget.batch_s * 1e3),
        m.budget.repeats
    )?;
    writeln!(
        s,
        "- Generation: `ritz_codegen::Model::generate` of each model of \
         `ritz_codegen::catalogue::models()` (expansion, emission and formatting of every \
         variant of that model, nothing written), in process, once."
    )?;
    writeln!(
        s,
        "- Bound: THEORY.md's `Σ_{{j>m}} θ^j/j!` with `θ = ∫|K|`, for the truncated series \
         (in the JSON as `bound`)."
    )?;
    writeln!(
        s,
        "- `cargo run --release -- accuracy --json` prints every number as JSON."
    )?;
    Ok(())
}

/// The automatic choice (`Model::auto_for`) against the fastest compiled configuration
/// whose bound (series) or estimate (Magnus) meets the tolerance (issue target: within
/// 20 % in measured time).
pub(super) fn automatic_choice(s: &mut String, m: &Measurements) -> std::fmt::Result {
    writeln!(s, "## Automatic choice\n")?;
    writeln!(
        s,
        "`Model::auto_for(tolerance, max_curvature)` (builder) weighs the truncated series at \
         the smallest order whose bound `Σ_{{j>m}} θ^j/j!` meets the tolerance at \
         `θ = max_curvature` (expanded or recursive, the lower cost) against Magnus of \
         order 4 and 6 on the fewest segments (1, 2, 4, … 64) whose estimate meets it \
         (`ritz::reference::truncation::sampled_estimate`: {}× the worst error over {} fixed \
         fields, not those of the table above), and keeps the one with the lowest cost: the tip \
         function's operations or {} times its critical path, whichever is larger, each \
         `ritz::se3` call counted as {} (`ritz_codegen::choice`). Against \
         it: the fastest compiled configuration whose bound or estimate meets the \
         tolerance, by measured tip time. Scenes (`order = \"auto\"`) need the dynamics \
         stage, which only the recursive series has: they choose the series order alone.\n",
        number(ritz::reference::truncation::ESTIMATE_SAFETY),
        ritz::reference::truncation::ESTIMATE_FIELDS,
        ritz_codegen::choice::LATENCY,
        ritz_codegen::choice::CALL_COST
    )?;
    writeln!(
        s,
        "| model | ∫\\|K\\| | tolerance | automatic | fastest with bound or estimate met | ratio |"
    )?;
    writeln!(s, "|---|---:|---:|---|---|---:|")?;
    let (mut within, mut compared) = (0, 0);
    for model in &m.models {
        for choice in &model.automatic {
            let (a, t) = (choice.amplitude, choice.tolerance);
            let compiled = choice.chosen.as_ref().and_then(|c| {
                model.configurations.iter().find(|x| {
                    x.operations.is_some()
                        && x.path == c.path
                        && x.order == c.order
                        && x.segments == c.segments
                })
            });
            let best = model
                .configurations
                .iter()
                .filter(|c| {
                    c.operations.is_some()
                        && c.error_at(a)
                            .and_then(ErrorStats::a_priori)
                            .is_some_and(|e| e <= t)
                })
                .min_by(|x, y| x.time_ns.total_cmp(&y.time_ns));
            let (auto, ratio) = match (&choice.chosen, compiled, best) {
                (_, Some(c), Some(b)) => {
                    let ratio = c.time_ns / b.time_ns;
                    compared += 1;
                    within += usize::from(ratio <= 1.2);
                    (
                        format!("{} · {}", c.label(), duration(c.time_ns)),
                        format!("{ratio:.2}"),
                    )
                }
                (_, Some(c), None) => (c.label(), "—".into()),
                (Some(c), None, _) => {
                    let label = match c.segments {
                        Some(n) => format!("{} {}×{n}", c.path, c.order),
                        None => format!("{} {}", c.path, c.order),
                    };
                    (format!("{label} (not compiled)"), "—".into())
                }
                (None, None, _) => ("nothing meets it".into(), "—".into()),
            };
            let best = best.map_or("—".into(), |b| {
                format!("{} · {}", b.label(), duration(b.time_ns))
            });
            writeln!(
                s,
                "| `{}` | {} rad | {t:e} | {auto} | {best} | {ratio} |",
                model.name,
                number(a)
            )?;
        }
    }
    writeln!(
        s,
        "\nWithin 20 % of the fastest in {within} of {compared} compared cells (one run's \
         times; ties between neighbouring configurations swap with the machine's load).\n"
    )
}

/// The reading of the tables, sentence by sentence, from the numbers.
pub(super) fn reading(m: &Measurements) -> Vec<String> {
    let mut lines = Vec::new();
    for model in &m.models {
        let series = || model.configurations.iter().filter(|c| c.is_series());
        let magnus = || model.configurations.iter().filter(|c| !c.is_series());
        let has_magnus = magnus().next().is_some();

        // Series against Magnus, per tolerance.
        if has_magnus {
            let mut parts = Vec::new();
            for &t in &m.tolerances {
                let mut series_wins = Vec::new();
                let mut magnus_wins = Vec::new();
                let mut neither = Vec::new();
                let mut first_magnus = None;
                for &a in &m.amplitudes {
                    match (cheapest(series(), a, t), cheapest(magnus(), a, t)) {
                        (Some(s), Some(g)) if s.time_ns <= g.time_ns => series_wins.push(a),
                        (Some(_), None) => series_wins.push(a),
                        (s, Some(g)) => {
                            magnus_wins.push(a);
                            first_magnus.get_or_insert((a, g, s));
                        }
                        (None, None) => neither.push(a),
                    }
                }
                let list = |v: &[f64]| join(v.iter().map(|a| number(*a))) + " rad";
                let mut clauses = Vec::new();
                if !series_wins.is_empty() {
                    clauses.push(format!("the series at {}", list(&series_wins)));
                }
                if let Some((a, g, s)) = first_magnus {
                    let against = match s {
                        Some(s) => format!(" against {} · {}", s.label(), duration(s.time_ns)),
                        None => ", no series reaches it".to_string(),
                    };
                    clauses.push(format!(
                        "Magnus at {} (at {} rad: {} · {}{against})",
                        list(&magnus_wins),
                        number(a),
                        g.label(),
                        duration(g.time_ns)
                    ));
                }
                if !neither.is_empty() {
                    clauses.push(format!("nothing measured reaches it at {}", list(&neither)));
                }
                parts.push(format!("≤ {t:e}: {}", clauses.join(", ")));
            }
            lines.push(format!(
                "`{}`, which is cheaper, the cheapest truncated series (expanded, recursive or \
                 generic) or the cheapest Magnus variant meeting the tolerance: {}.",
                model.name,
                parts.join("; ")
            ));
        }

        // Recursive against expanded, order by order.
        let time_of = |path: &str, order: usize| {
            model
                .configurations
                .iter()
                .find(|c| c.path == path && c.order == order && c.segments.is_none())
                .map(|c| c.time_ns)
        };
        let mut common: Vec<(usize, f64, f64)> = model
            .configurations
            .iter()
            .filter(|c| c.path == Path::Expanded.name())
            .filter_map(|c| {
                Some((
                    c.order,
                    c.time_ns,
                    time_of(Path::Recursive.name(), c.order)?,
                ))
            })
            .collect();
        common.sort_by_key(|x| x.0);
        if !common.is_empty() {
            let faster: Vec<usize> = common
                .iter()
                .filter(|(_, e, r)| r < e)
                .map(|x| x.0)
                .collect();
            let orders = |v: &[usize]| join(v.iter().map(usize::to_string));
            let all: Vec<usize> = common.iter().map(|x| x.0).collect();
            let text = if faster.is_empty() {
                let (o, e, r) = common[common.len() - 1];
                format!(
                    "recursive never overtakes expanded in tip time: expanded is faster at every order both are compiled for ({}; at order {o}: {} against {})",
                    orders(&all),
                    duration(e),
                    duration(r)
                )
            } else {
                let from = faster[0];
                let tail_all = common.iter().filter(|x| x.0 >= from).all(|(_, e, r)| r < e);
                let (o, e, r) = common
                    .iter()
                    .find(|x| x.0 == from)
                    .copied()
                    .unwrap_or_default();
                if tail_all {
                    format!(
                        "recursive overtakes expanded at order {from} ({} against {} at order {o}) and stays faster up to order {}",
                        duration(r),
                        duration(e),
                        all[all.len() - 1]
                    )
                } else {
                    format!(
                        "recursive is faster than expanded at orders {} of {} (first at order {o}: {} against {})",
                        orders(&faster),
                        orders(&all),
                        duration(r),
                        duration(e)
                    )
                }
            };
            let beyond: Vec<usize> = model
                .configurations
                .iter()
                .filter(|c| c.path == Path::Recursive.name())
                .map(|c| c.order)
                .filter(|o| !all.contains(o))
                .collect();
            let beyond = if beyond.is_empty() {
                String::new()
            } else {
                format!(
                    "; expanded is compiled only within the catalogue's operation budget, so at order{} {} recursive is the compiled series",
                    if beyond.len() == 1 { "" } else { "s" },
                    orders(&beyond)
                )
            };
            lines.push(format!("`{}`: {text}{beyond}.", model.name));
        }

        // The generic evaluator against the fastest compiled series of the same order.
        let ratios: Vec<f64> = model
            .configurations
            .iter()
            .filter(|c| c.path == Path::Generic.name())
            .filter_map(|g| {
                let compiled = series()
                    .filter(|c| c.path != Path::Generic.name() && c.order == g.order)
                    .map(|c| c.time_ns)
                    .min_by(f64::total_cmp)?;
                Some(g.time_ns / compiled)
            })
            .collect();
        let mut ratios = ratios;
        if !ratios.is_empty() {
            let (median, hi) = median_and_worst(&mut ratios);
            lines.push(format!(
                "`{}`: the generic evaluator takes {}–{}× (median {}×) the time of the fastest compiled series of the same order.",
                model.name,
                factor(ratios[0]),
                factor(hi),
                factor(median)
            ));
        }

        // The truncation bound.
        let mut cells = 0;
        let mut over = Vec::new();
        for c in series() {
            for e in &c.errors {
                if let Some(b) = e.bound {
                    cells += 1;
                    if e.worst > b && e.worst > 1e-13 {
                        over.push(format!("{} at {} rad", c.label(), number(e.amplitude)));
                    }
                }
            }
        }
        if cells > 0 {
            if over.is_empty() {
                lines.push(format!(
                    "`{}`: every worst series error is within the bound Σ_{{j>m}} θ^j/j! ({cells} cells).",
                    model.name
                ));
            } else {
                lines.push(format!(
                    "`{}`: the worst error exceeds the bound Σ_{{j>m}} θ^j/j! (θ = ∫|K|, which leaves out the shear angles) in {} of {cells} cells: {}.",
                    model.name,
                    over.len(),
                    over.join(", ")
                ));
            }
        }
    }
    lines
}

/// A ratio: `4.6`, `62`.
pub(super) fn factor(x: f64) -> String {
    if x < 10.0 {
        format!("{x:.1}")
    } else {
        format!("{x:.0}")
    }
}

pub(super) fn join(items: impl Iterator<Item = String>) -> String {
    items.collect::<Vec<_>>().join(", ")
}

/// `x` shortest (`0.1`, `2`).
pub(super) fn number(x: f64) -> String {
    crate::output::number(x)
}

/// `1.2e-5`, `1.0e-3`; `∞` for non-finite values, `0` for zero.
pub(super) fn sci(v: f64) -> String {
    if !v.is_finite() {
        return "∞".to_string();
    }
    if v == 0.0 {
        return "0".to_string();
    }
    format!("{v:.1e}")
}

/// A time given in ns: `85 ns`, `1.2 µs`, `3.4 ms`.
pub(super) fn duration(ns: f64) -> String {
    if !ns.is_finite() {
        return "—".to_string();
    }
    let (value, unit) = if ns < 1e3 {
        (ns, "ns")
    } else if ns < 1e6 {
        (ns / 1e3, "µs")
    } else if ns < 1e9 {
        (ns / 1e6, "ms")
    } else {
        (ns / 1e9, "s")
    };
    if value < 10.0 {
        format!("{value:.2} {unit}")
    } else if value < 100.0 {
        format!("{value:.1} {unit}")
    } else {
        format!("{value:.0} {unit}")
    }
}
