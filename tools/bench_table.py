#!/usr/bin/env python3
"""Markdown tables of the medians criterion measured (docs/BENCHMARKS.md).

    python3 tools/bench_table.py [CRITERION_DIR]

CRITERION_DIR defaults to $CARGO_TARGET_DIR/criterion, else target/criterion. Reads every
`*/new/benchmark.json` and its `estimates.json` (the median's point estimate) as written by
`cargo bench -p ritz-benches --bench kinematics` and `--bench dynamics` (ids
`group/label/function`), and prints: the kinematics medians per catalogue model, the ratio
generic / specialised per model, strategy and order, and the dynamics medians per scene
model with the ratio generic / compiled.
"""

import json
import os
import re
import sys
from collections import defaultdict
from pathlib import Path

KINEMATICS = ["tip", "at", "tip_jacobian", "jacobian_at"]
DYNAMICS = ["residual", "iteration_matrix", "iteration_matrix_fd", "step"]
TARGET = 10.0


def load(root):
    """{(group, label, function): median in ns}."""
    medians = {}
    for bench in root.glob("**/new/benchmark.json"):
        meta = json.loads(bench.read_text())
        estimates = json.loads((bench.parent / "estimates.json").read_text())
        key = (meta["group_id"], meta.get("function_id") or "", meta.get("value_str") or "")
        medians[key] = estimates["median"]["point_estimate"]
    return medians


def duration(ns):
    if ns is None:
        return "–"
    for unit, scale in (("s", 1e9), ("ms", 1e6), ("µs", 1e3)):
        if ns >= scale:
            return f"{ns / scale:.3g} {unit}"
    return f"{ns:.3g} ns"


def ratio(slow, fast):
    if slow is None or fast is None or fast <= 0:
        return "–"
    r = slow / fast
    text = f"{r:.1f}" if r < 100 else f"{r:.0f}"
    return text if r >= TARGET else f"**{text}**"


def label_key(label):
    """Compiled strategies first (by name), then generic, then exact; by order."""
    m = re.fullmatch(r"([a-z]+)_(\d+)(.*)", label)
    if not m:
        return (2, label, 0, "")
    strategy, order = m.group(1), int(m.group(2))
    rest = tuple(int(x) if x.isdigit() else 0 for x in m.group(3).split("_")[1:])
    return (1 if strategy == "generic" else 0, strategy, order, rest)


def series_label(label):
    """The match of a series strategy's label (`expanded_3`, `recursive_4`), else None."""
    m = re.fullmatch(r"([a-z]+)_(\d+)", label)
    return m if m and m.group(1) not in ("generic", "magnus") else None


def kinematics_tables(medians, out):
    groups = defaultdict(dict)
    for (group, label, function), ns in medians.items():
        if function in KINEMATICS:
            groups[group].setdefault(label, {})[function] = ns
    for group in sorted(groups):
        labels = groups[group]
        out.append(f"#### `{group}`: medians\n")
        out.append("| variant | " + " | ".join(KINEMATICS) + " |")
        out.append("|---|" + "---:|" * len(KINEMATICS))
        for label in sorted(labels, key=label_key):
            row = labels[label]
            out.append(f"| {label} | " + " | ".join(duration(row.get(f)) for f in KINEMATICS) + " |")
        out.append("")
        out.append(f"#### `{group}`: generic / specialised (≥ {TARGET:g} wanted; bold where not)\n")
        out.append("| variant | " + " | ".join(KINEMATICS) + " | min |")
        out.append("|---|" + "---:|" * (len(KINEMATICS) + 1))
        for label in sorted(labels, key=label_key):
            m = re.fullmatch(r"([a-z]+)_(\d+)(.*)", label)
            # Magnus orders are orders of a method, not truncation orders: compared with
            # the exact reference below instead.
            if not m or m.group(1) in ("generic", "magnus"):
                continue
            generic = labels.get(f"generic_{m.group(2)}", {})
            row = labels[label]
            ratios = [
                generic[f] / row[f]
                for f in KINEMATICS
                if generic.get(f) is not None and row.get(f)
            ]
            worst = ratio(min(ratios), 1.0) if len(ratios) == len(KINEMATICS) else "–"
            out.append(
                f"| {label} | "
                + " | ".join(ratio(generic.get(f), row.get(f)) for f in KINEMATICS)
                + f" | {worst} |"
            )
        out.append("")
        # Per order: the fastest series strategy for each function against generic.
        orders = sorted({int(m.group(2)) for m in map(series_label, labels) if m})
        if orders:
            out.append(f"#### `{group}`: generic / fastest specialised, per order\n")
            out.append("| order | " + " | ".join(KINEMATICS) + " | min |")
            out.append("|---:|" + "---:|" * (len(KINEMATICS) + 1))
            for order in orders:
                generic = labels.get(f"generic_{order}", {})
                cells, ratios = [], []
                for f in KINEMATICS:
                    best = [
                        (row[f], m.group(1))
                        for label, row in labels.items()
                        if (m := series_label(label)) and int(m.group(2)) == order and row.get(f)
                    ]
                    if not best or generic.get(f) is None:
                        cells.append("–")
                        continue
                    ns, strategy = min(best)
                    ratios.append(generic[f] / ns)
                    cells.append(f"{ratio(generic[f], ns)} ({strategy[0]})")
                worst = ratio(min(ratios), 1.0) if len(ratios) == len(KINEMATICS) else "–"
                out.append(f"| {order} | " + " | ".join(cells) + f" | {worst} |")
            out.append("")
        magnus = [label for label in labels if label.startswith("magnus_")]
        if magnus and "exact" in labels:
            out.append(f"#### `{group}`: exact / magnus\n")
            out.append("| variant | tip | at |")
            out.append("|---|---:|---:|")
            for label in sorted(magnus, key=label_key):
                row, exact = labels[label], labels["exact"]
                out.append(
                    f"| {label} | "
                    + " | ".join(ratio(exact.get(f), row.get(f)).replace("**", "") for f in ("tip", "at"))
                    + " |"
                )
            out.append("")


def dynamics_tables(medians, out):
    groups = defaultdict(dict)
    for (group, label, function), ns in medians.items():
        if function in DYNAMICS:
            groups[group].setdefault(label, {})[function] = ns
    if not groups:
        return
    out.append("#### Dynamics: medians, and generic / compiled\n")
    out.append("| model | path | " + " | ".join(DYNAMICS) + " |")
    out.append("|---|---|" + "---:|" * len(DYNAMICS))
    for group in sorted(groups):
        paths = groups[group]
        for path in ("compiled", "generic"):
            row = paths.get(path, {})
            out.append(f"| `{group}` | {path} | " + " | ".join(duration(row.get(f)) for f in DYNAMICS) + " |")
        fast, slow = paths.get("compiled", {}), paths.get("generic", {})
        out.append(
            f"| `{group}` | ratio | "
            + " | ".join(ratio(slow.get(f), fast.get(f)) for f in DYNAMICS)
            + " |"
        )
    out.append("")


def main():
    if len(sys.argv) > 1:
        root = Path(sys.argv[1])
    elif os.environ.get("CARGO_TARGET_DIR"):
        root = Path(os.environ["CARGO_TARGET_DIR"]) / "criterion"
    else:
        root = Path("target/criterion")
    medians = load(root)
    if not medians:
        sys.exit(f"no criterion results under {root}")
    out = []
    kinematics_tables(medians, out)
    dynamics_tables(medians, out)
    print("\n".join(out))


if __name__ == "__main__":
    main()
