#!/usr/bin/env python3
"""spin_up.toml three ways, interleaved in one session: today's `ritz` (OLD), this `ritz`
(NEW) and Exudyn (tools/exudyn_spin_up.py, ObjectBeamGeometricallyExact2D, 16 elements,
h = 0.01, default generalized-alpha, only SolveDynamic timed).

    pip install -r tools/requirements.txt
    python3 tools/compare_spin_up.py OLD_RITZ NEW_RITZ [--repeat 5]

Prints the median times (`wall_time_s` of summary.json for ritz), the peak deflections
and the ratios as a Markdown table.
"""
import argparse, json, pathlib, statistics, subprocess, sys, tempfile

def ritz(binary, out):
    subprocess.run([binary, "run", "scenes/spin_up.toml", "--out", str(out)], check=True,
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    s = json.loads((out / "summary.json").read_text())
    return s["wall_time_s"], s["extremes"]["tip_deflection"]["max"]

def exudyn():
    here = pathlib.Path(__file__).parent
    r = subprocess.run([sys.executable, str(here / "exudyn_spin_up.py")], check=True,
                       capture_output=True, text=True)
    s = json.loads(r.stdout)
    return s["solve_dynamic_s"], s["peak_abs_tip_u2_m"]

def main():
    p = argparse.ArgumentParser()
    p.add_argument("old"); p.add_argument("new")
    p.add_argument("--repeat", type=int, default=5)
    a = p.parse_args()
    root = pathlib.Path(tempfile.mkdtemp(prefix="ritz-spin-up-"))
    times = {"old": [], "new": [], "exudyn": []}
    peaks = {}
    for _ in range(a.repeat):
        for name, run in (("old", lambda: ritz(a.old, root / "old")),
                          ("new", lambda: ritz(a.new, root / "new")),
                          ("exudyn", exudyn)):
            t, peak = run()
            times[name].append(t)
            peaks[name] = peak
    med = {k: statistics.median(v) for k, v in times.items()}
    print("| run | median s | runs | peak tip deflection m | new is faster by |")
    print("|---|---:|---|---:|---:|")
    for k, label in (("old", "ritz, today's main"), ("new", "ritz, projected"), ("exudyn", "Exudyn 16 el., h = 0.01")):
        runs = ", ".join(f"{t:.4f}" for t in times[k])
        print(f"| {label} | {med[k]:.4f} | {runs} | {peaks[k]:.4f} | {med[k] / med['new']:.1f}× |")

if __name__ == "__main__":
    main()
