#!/usr/bin/env python3
"""Runs every shipped scene with two `ritz` binaries, in one session, and compares them.

    python3 tools/compare_runs.py OLD_RITZ NEW_RITZ [--repeat 5] [--tolerance T]

For each scene under scenes/: the median `wall_time_s` (and `setup_s` where the binary
reports it) of `--repeat` runs of each binary, run alternately; `newton_iterations /
steps`; and the largest difference of the two `series.csv`, column by column, relative to
the column's largest value. With `--tolerance T` both run on copies of the scenes with
`newton_tolerance = T` under `[simulation]`. Prints a Markdown table; a scene on which a
binary fails (Newton, a bad scene) gets a row saying so.
"""
import argparse, csv, json, os, statistics, subprocess, sys, tempfile, pathlib, re

def run(binary, scene, out):
    """The run's summary.json, or None when the run failed (it writes no outputs then)."""
    if out.exists():
        for f in out.iterdir():
            f.unlink()
    done = subprocess.run([binary, "run", str(scene), "--out", str(out)], check=False,
                          stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    if done.returncode != 0:
        return {"failed": done.stderr.strip().splitlines()[-1] if done.stderr.strip() else "failed"}
    with open(out / "summary.json") as f:
        return json.load(f)

def series(path):
    with open(path) as f:
        rows = list(csv.reader(f))
    header, data = rows[0], [[float(x) for x in r] for r in rows[1:]]
    return header, data

def difference(a, b):
    ha, da = series(a)
    hb, db = series(b)
    worst, where = 0.0, ""
    if len(da) != len(db):
        return float("inf"), f"{len(da)} vs {len(db)} rows"
    for j, name in enumerate(ha):
        if name not in hb:
            continue
        k = hb.index(name)
        scale = max(abs(r[j]) for r in da) or 1.0
        d = max(abs(ra[j] - rb[k]) for ra, rb in zip(da, db)) / scale
        if d > worst:
            worst, where = d, name
    return worst, where

def main():
    p = argparse.ArgumentParser()
    p.add_argument("old"); p.add_argument("new")
    p.add_argument("--repeat", type=int, default=5)
    p.add_argument("--tolerance", type=float)
    p.add_argument("--scenes", default="scenes")
    args = p.parse_args()
    root = pathlib.Path(tempfile.mkdtemp(prefix="ritz-compare-"))
    scenes = sorted(pathlib.Path(args.scenes).glob("*.toml"))
    print("| scene | steps | old wall s | new wall s | new setup s | speed-up | old it/step | new it/step | max series diff | column |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---|")
    for scene in scenes:
        path = scene
        if args.tolerance is not None:
            text = scene.read_text()
            text = re.sub(r"(\[simulation\][^\[]*)", lambda m: m.group(1).rstrip() + f"\nnewton_tolerance = {args.tolerance}\n\n", text, count=1)
            path = root / scene.name
            path.write_text(text)
        times = {"old": [], "new": []}
        setups = []
        summaries = {}
        for i in range(args.repeat):
            for which, binary in (("old", args.old), ("new", args.new)):
                out = root / f"{scene.stem}-{which}"
                s = run(binary, path, out)
                summaries[which] = s
                if "failed" in s:
                    continue
                times[which].append(s["wall_time_s"])
                if which == "new" and "setup_s" in s:
                    setups.append(s["setup_s"])
                summaries[which] = s
        failed = [w for w in ("old", "new") if "failed" in summaries[w]]
        if failed:
            for w in failed:
                print(f"| {scene.name} | {w} binary failed: {summaries[w]['failed']} |")
            sys.stdout.flush()
            continue
        d, col = difference(root / f"{scene.stem}-old" / "series.csv", root / f"{scene.stem}-new" / "series.csv")
        o, n = statistics.median(times["old"]), statistics.median(times["new"])
        it = lambda s: s["newton_iterations"] / max(s["steps"], 1)
        setup = f"{statistics.median(setups):.4f}" if setups else "–"
        print(f"| {scene.name} | {summaries['new']['steps']} | {o:.4f} | {n:.4f} | {setup} | {o / n:.1f}× | {it(summaries['old']):.2f} | {it(summaries['new']):.2f} | {d:.1e} | {col} |")
        sys.stdout.flush()

if __name__ == "__main__":
    main()
