#!/usr/bin/env python3
"""Limiter comparison (docs/transport.md): runs the release binary on the default case
for each transport and grid, and prints h(0.5, 1, 2, 4) under two interface conventions (cell
centres, the program's; and the crossing of the limited reconstruction, for comparison), the
front width at t = 1, T_d, steps, Newton failures and wall time. The table mode uses the cell
centres.

Usage: scripts/limiter_study.py OUT_DIR [--cells 1000,2000,4000,8000] [--solver cvode] [--rtol 1e-8]
       scripts/limiter_study.py --table OUT_DIR [OUT_DIR ...]   (markdown table of finished runs)
Plain Python (csv, json); no third-party packages.
"""
import argparse, csv, json, os, subprocess, sys, time

LIMITERS = ["minmod", "van-leer", "mc", "superbee", "van-albada"]
TIMES = [0.5, 1.0, 2.0, 4.0]


def limit(name, a, b):
    if a * b <= 0:
        return 0.0
    s = 1.0 if a > 0 else -1.0
    x, y = abs(a), abs(b)
    if name == "minmod":
        return s * min(x, y)
    if name == "van-leer":
        return 2 * a * b / (a + b)
    if name == "mc":
        return s * min(2 * x, 0.5 * (x + y), 2 * y)
    if name == "superbee":
        return s * max(min(2 * x, y), min(x, 2 * y))
    if name == "van-albada":
        return a * b * (a + b) / (a * a + b * b)
    raise ValueError(name)


def h_centres(phi, level):
    n = len(phi)
    dz = 1.0 / n
    if phi[-1] > level:
        return 1.0
    for k in range(n - 2, -1, -1):
        if phi[k] > level:
            lo, hi = phi[k], phi[k + 1]
            return (k + 0.5) * dz + dz * (lo - level) / (lo - hi)
    return 0.0


def h_reconstruction(phi, level, limiter):
    n = len(phi)
    dz = 1.0 / n
    for k in range(n - 1, -1, -1):
        d = 0.0 if k in (0, n - 1) else limit(limiter, phi[k] - phi[k - 1], phi[k + 1] - phi[k])
        top, bot = phi[k] + 0.5 * d, phi[k] - 0.5 * d
        if top > level:
            return (k + 1) * dz
        if bot > level:
            return (k + 0.5) * dz + dz * (level - phi[k]) / d
    return 0.0


def front_width(phi, phi0):
    """Distance between the highest crossings of 0.9 phi0 and 0.1 phi0 (centre interpolation)."""
    return h_centres(phi, 0.1 * phi0) - h_centres(phi, 0.9 * phi0)


def run(binary, out, cells, transport, limiter, solver, rtol):
    args = [binary, "run", "--solver", solver, "--rtol", str(rtol), "--cells", str(cells),
            "--times", "0.5,1,2,4", "--t-end", "4", "--out", out, "--force", "--no-progress"]
    if transport == "upwind":
        args += ["--transport", "upwind"]
    else:
        args += ["--transport", "muscl", "--limiter", limiter]
    t0 = time.perf_counter()
    p = subprocess.run(args, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if p.returncode != 0:
        return {"error": p.stderr.strip().splitlines()[-1:]}
    summary, profiles = read_run(out)
    phi0 = summary["params"]["phi0"]
    res = summary["results"]
    rec = {"wall": wall, "T_d": res["T_d"], "steps": summary["solver"]["steps"],
           "conv_fails": summary["solver"].get("nonlin_conv_fails"),
           "width1": front_width(profiles[1.0], phi0)}
    for t in TIMES:
        rec[f"hc({t:g})"] = h_centres(profiles[t], 0.5 * phi0)
        if transport != "upwind":
            rec[f"hr({t:g})"] = h_reconstruction(profiles[t], 0.5 * phi0, limiter)
    return rec


def read_run(out):
    """The summary.json of the run folder `out` and its profiles.csv as {t: [phi per cell]}."""
    with open(os.path.join(out, "summary.json")) as f:
        summary = json.load(f)
    profiles = {}
    with open(os.path.join(out, "profiles.csv")) as f:
        r = csv.reader(f)
        next(r)
        for t, z, phi in r:
            profiles.setdefault(float(t), []).append(float(phi))
    return summary, profiles


def table(dirs):
    """Markdown rows of every run folder NAME-N under `dirs` (from their summary and profiles)."""
    rows = []
    for d in dirs:
        for entry in sorted(os.listdir(d)):
            path = os.path.join(d, entry)
            if not os.path.isfile(os.path.join(path, "summary.json")):
                continue
            name, n = entry.rsplit("-", 1)
            summary, profiles = read_run(path)
            phi0 = summary["params"]["phi0"]
            s = summary["solver"]
            hs = []
            for t in TIMES:
                p = profiles[t]
                hs.append(h_centres(p, 0.5 * phi0))
            rows.append((name, int(n), hs, front_width(profiles[1.0], phi0) * int(n),
                         summary["results"]["T_d"], s["steps"], s.get("nonlin_conv_fails"),
                         s["wall_s"]))
    rows.sort(key=lambda r: (r[0], r[1]))
    print("| transport | N | h(0.5) | h(1) | h(2) | h(4) | front width at t = 1 [cells] | T_d | steps | Newton conv. fails | solver wall [s] |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for name, n, hs, w, td, steps, fails, wall in rows:
        print(f"| {name} | {n} | " + " | ".join(f"{h:.6f}" for h in hs)
              + f" | {w:.1f} | {td:.6f} | {steps} | {fails} | {wall:.2f} |")


def main():
    if len(sys.argv) > 1 and sys.argv[1] == "--table":
        table(sys.argv[2:])
        return
    ap = argparse.ArgumentParser()
    ap.add_argument("out")
    ap.add_argument("--cells", default="1000,2000,4000,8000")
    ap.add_argument("--solver", default="cvode")
    ap.add_argument("--rtol", default="1e-8")
    ap.add_argument("--limiters", default=",".join(LIMITERS))
    ap.add_argument("--upwind", action="store_true")
    ap.add_argument("--binary", default="target/release/gelcollapse")
    a = ap.parse_args()
    schemes = ([("upwind", None)] if a.upwind else []) + [("muscl", l) for l in a.limiters.split(",") if l]
    results = {}
    for transport, limiter in schemes:
        name = transport if limiter is None else limiter
        for n in [int(c) for c in a.cells.split(",")]:
            out = os.path.join(a.out, f"{name}-{n}")
            rec = run(a.binary, out, n, transport, limiter, a.solver, a.rtol)
            results.setdefault(name, {})[n] = rec
            print(name, n, json.dumps(rec), flush=True)
    json.dump(results, open(os.path.join(a.out, "study.json"), "w"), indent=1)


if __name__ == "__main__":
    main()
