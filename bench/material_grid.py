#!/usr/bin/env python3
"""Convergence of the material grid on the cases of docs/model.md's table, beside fixed-grid
WENO5: h at t = 0.5, 1, 2, 4 t_s and T_d on four or more grids, Richardson-extrapolated, with
the observed orders of consecutive triples. Writes bench/material_grid.json and prints a
Markdown table. Usage: bench/material_grid.py [--bin target/release/gelcollapse]
[--cells 200,400,800,1600] [--fixed-cells 4000,8000] [--solver ida] [--rtol 1e-9]."""
import argparse, csv, json, math, os, subprocess, sys, tempfile

CASES = [(0.25, 30.0), (0.1, 30.0), (0.4, 5.0), (0.05, 10.0), (0.55, 30.0)]
TIMES = [0.5, 1.0, 2.0, 4.0]


def run(binary, out, phi0, u, extra):
    cmd = [binary, "run", "--phi0", str(phi0), "--u", str(u), "--t-end", "4",
           "--times", ",".join(["0"] + [str(t) for t in TIMES]), "--out", out,
           "--force", "--no-progress"] + extra
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    rows = {float(r["t"]): float(r["h"]) for r in csv.DictReader(open(os.path.join(out, "interface.csv")))}
    s = json.load(open(os.path.join(out, "summary.json")))
    vals = {f"h({t:g})": rows[t] for t in TIMES}
    vals["T_d"] = s["results"]["T_d"]
    return vals, s["solver"]["wall_s"], s["solver"]["steps"]


def orders(values):
    out = []
    for a, b, c in zip(values, values[1:], values[2:]):
        d1, d2 = b - a, c - b
        out.append(math.log2(abs(d1 / d2)) if d1 and d2 and d1 / d2 > 0 else float("nan"))
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--bin", default="target/release/gelcollapse")
    ap.add_argument("--cells", default="200,400,800,1600,3200")
    ap.add_argument("--fixed-cells", default="4000,8000")
    ap.add_argument("--solver", default="ida")
    ap.add_argument("--rtol", default="1e-9")
    args = ap.parse_args()
    cells = [int(c) for c in args.cells.split(",")]
    fixed = [int(c) for c in args.fixed_cells.split(",") if c]
    result = []
    with tempfile.TemporaryDirectory() as tmp:
        for phi0, u in CASES:
            case = {"phi0": phi0, "u": u, "material": [], "weno5": []}
            for n in cells:
                v, wall, steps = run(args.bin, f"{tmp}/m", phi0, u,
                                     ["--grid", "material", "--cells", str(n), "--solver", args.solver, "--rtol", args.rtol])
                case["material"].append({"cells": n, "values": v, "wall_s": wall, "steps": steps})
            for n in fixed:
                v, wall, steps = run(args.bin, f"{tmp}/f", phi0, u,
                                     ["--transport", "weno5", "--cells", str(n), "--solver", "cvode", "--rtol", "1e-8"])
                case["weno5"].append({"cells": n, "values": v, "wall_s": wall, "steps": steps})
            result.append(case)
            report(case)
    json.dump(result, open("bench/material_grid.json", "w"), indent=1)


def report(case):
    print(f"\nphi0 = {case['phi0']}, U = {case['u']:g}")
    keys = list(case["material"][0]["values"])
    print("| grid | N | " + " | ".join(keys) + " | steps | wall [s] |")
    print("|---" * (len(keys) + 4) + "|")
    for kind in ("material", "weno5"):
        for r in case[kind]:
            print(f"| {kind} | {r['cells']} | " + " | ".join(f"{r['values'][k]:.6f}" for k in keys)
                  + f" | {r['steps']} | {r['wall_s']:.3f} |")
    m = case["material"]
    print("| observed orders | | " + " | ".join(
        ", ".join(f"{p:.2f}" for p in orders([r["values"][k] for r in m])) for k in keys) + " | | |")
    ext = []
    for k in keys:
        a, b, c = (m[-3]["values"][k], m[-2]["values"][k], m[-1]["values"][k])
        p = orders([a, b, c])[0]
        ext.append(c + (c - b) / (2 ** p - 1) if math.isfinite(p) and p > 0.5 else float("nan"))
    print("| extrapolated | | " + " | ".join(f"{e:.7f}" for e in ext) + " | | |")
    sys.stdout.flush()


if __name__ == "__main__":
    main()
