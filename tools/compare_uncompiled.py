#!/usr/bin/env python3
"""Times the uncompiled path against the compiled spin-up, for one or more `ritz` binaries.

    python3 tools/compare_uncompiled.py RITZ [RITZ ...] [--repeat 15]

Writes copies of scenes/spin_up.toml whose models are not compiled — order 3 (the
issue-11 target: `setup_s + wall_time_s` of the order-3 copy ≤ 5× the compiled order-2
`wall_time_s`) and order 36 with one mode over 1 s — and runs them and the shipped
spin-up alternately with every binary, `--repeat` times. Prints the medians of `setup_s`,
`wall_time_s` and their sum, and, per binary, the order-3 total over the compiled run's
wall time, all from the one session.
"""
import argparse, json, pathlib, re, statistics, subprocess, tempfile

ROOT = pathlib.Path(__file__).resolve().parent.parent

def copies(directory):
    text = (ROOT / "scenes" / "spin_up.toml").read_text()
    order3 = re.sub(r"(?m)^order = 2$", "order = 3", text)
    order36 = re.sub(r"(?m)^order = 2$", "order = 36", text)
    order36 = re.sub(r"(?m)^modes = 4$", "modes = 1", order36)
    order36 = re.sub(r"(?m)^duration = .*$", "duration = 1.0", order36)
    scenes = {"order 3 (uncompiled)": order3, "order 36, 1 mode (uncompiled)": order36}
    paths = {}
    for name, body in scenes.items():
        path = directory / (name.split(" (")[0].replace(" ", "_").replace(",", "") + ".toml")
        path.write_text(body)
        paths[name] = path
    paths["order 2 (compiled, shipped)"] = ROOT / "scenes" / "spin_up.toml"
    return paths

def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("binaries", nargs="+")
    parser.add_argument("--repeat", type=int, default=15)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = pathlib.Path(tmp)
        scenes = copies(tmp)
        times = {(s, b): [] for s in scenes for b in args.binaries}
        for _ in range(args.repeat):
            for s, path in scenes.items():
                for b in args.binaries:
                    out = tmp / "out"
                    subprocess.run([b, "run", str(path), "--out", str(out)], check=True,
                                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
                    d = json.loads((out / "summary.json").read_text())
                    times[(s, b)].append((d.get("setup_s", 0.0), d["wall_time_s"]))
    print("| scene | binary | `setup_s` | `wall_time_s` | total |")
    print("|---|---|---:|---:|---:|")
    medians = {}
    for (s, b), runs in times.items():
        setup = statistics.median(r[0] for r in runs)
        wall = statistics.median(r[1] for r in runs)
        total = statistics.median(r[0] + r[1] for r in runs)
        medians[(s, b)] = (setup, wall, total)
        print(f"| {s} | `{b}` | {setup * 1e3:.1f} ms | {wall * 1e3:.1f} ms | {total * 1e3:.1f} ms |")
    for b in args.binaries:
        ratio = medians[("order 3 (uncompiled)", b)][2] / medians[("order 2 (compiled, shipped)", b)][1]
        print(f"\n`{b}`: order-3 uncompiled total / compiled order-2 wall = {ratio:.1f}× (target ≤ 5×)")

if __name__ == "__main__":
    main()
