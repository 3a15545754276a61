#!/usr/bin/env python3
"""Checks that the Python peers agree with the Rust program on the interface height h(t).

Runs `gelcollapse run --solver explicit --cells N --t-end 4 --times 0,0.5,1,2,4` at CFL 0.5 (the
default) and at CFL 0.05, reads each DIR/profiles.csv (t,z,phi) and computes h with model.py's
interface function (cross-checked against DIR/interface.csv), then compares at t = 0.5, 1, 2, 4:
- explicit_numpy at the same CFL against each Rust run: the same scheme and arithmetic, so they
  must agree to round-off (--same-scheme-tol, default 1e-8; in practice ~1e-12, limited by the
  11 digits of the Rust CSV files);
- scipy BDF (banded jac_sparsity) and LSODA (lband/uband), rtol 1e-8, against both Rust runs: it differs by forward Euler's
  O(dt) time-discretisation error, which shrinks tenfold from CFL 0.5 to CFL 0.05;
every pair to --tol (default 1e-4). Exits 1 on any disagreement. Prints T_d of every run.

If the Rust binary is missing it is built with `cargo build --release` (retried a few times, a
minute apart, in case someone is mid-edit).

Usage: .venv/bin/python check_agreement.py [--cells 1000] [--band B] [--radau]
"""

from __future__ import annotations

import argparse
import csv
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import explicit_numpy  # noqa: E402
import scipy_bdf  # noqa: E402
from model import Model, Params, interface_height  # noqa: E402

REPO = HERE.parent.parent
BINARY = REPO / "target" / "release" / "gelcollapse"
TIMES = [0.0, 0.5, 1.0, 2.0, 4.0]
CHECKED = [0.5, 1.0, 2.0, 4.0]


def ensure_binary(retries: int = 5, wait_s: float = 60.0) -> Path:
    for attempt in range(retries + 1):
        if BINARY.exists():
            return BINARY
        print(f"building {BINARY} (attempt {attempt + 1}) ...", flush=True)
        r = subprocess.run(["cargo", "build", "--release"], cwd=REPO)
        if r.returncode == 0 and BINARY.exists():
            return BINARY
        if attempt < retries:
            print(f"cargo build failed; retrying in {wait_s:.0f} s", flush=True)
            time.sleep(wait_s)
    sys.exit("the Rust binary could not be built")


def run_rust(cells: int, cfl: float, out: Path):
    """h at the output times (from profiles.csv), T_d and the step count of one Rust run."""
    cmd = [str(ensure_binary()), "run", "--solver", "explicit", "--cells", str(cells),
           "--t-end", str(TIMES[-1]), "--times", ",".join(f"{t:g}" for t in TIMES),
           "--cfl", f"{cfl:g}", "--out", str(out)]
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        sys.exit(f"{' '.join(cmd)} failed:\n{r.stdout}\n{r.stderr}")
    profiles = np.loadtxt(out / "profiles.csv", delimiter=",", skiprows=1)
    h = {}
    for t in TIMES:
        rows = profiles[profiles[:, 0] == t]
        if rows.shape[0] != cells:
            sys.exit(f"profiles.csv: {rows.shape[0]} rows at t = {t}, expected {cells}")
        h[t] = interface_height(rows[np.argsort(rows[:, 1]), 2], Params.phi0)
    # Cross-check against the program's own h (interface.csv, one row per step).
    with open(out / "interface.csv") as f:
        logged = {float(r["t"]): float(r["h"]) for r in csv.DictReader(f)}
    for t in TIMES:
        if t in logged and abs(logged[t] - h[t]) > 1e-9:
            sys.exit(f"interface.csv h({t}) = {logged[t]} but profiles.csv gives {h[t]}")
    summary = json.loads((out / "summary.json").read_text())
    return h, summary["results"]["T_d"], summary["solver"]["steps"], summary["solver"]["wall_s"]


def compare(name: str, peer: dict, ref: dict, tol: float) -> tuple[float, bool]:
    diffs = [abs(peer[t] - ref[t]) for t in CHECKED]
    worst = max(diffs)
    ok = worst <= tol
    cells = "  ".join(f"t={t:g}: {d:.2e}" for t, d in zip(CHECKED, diffs))
    print(f"  {'ok  ' if ok else 'FAIL'} {name:<44s} max {worst:.3e} (tol {tol:g})   {cells}")
    return worst, ok


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cells", type=int, default=1000)
    ap.add_argument("--tol", type=float, default=1e-4)
    ap.add_argument("--same-scheme-tol", type=float, default=1e-8)
    ap.add_argument("--band", type=int, default=None,
                    help="Jacobian half-bandwidth (default per method, see scipy_bdf.py)")
    ap.add_argument("--rtol", type=float, default=1e-8)
    ap.add_argument("--atol", type=float, default=1e-10)
    ap.add_argument("--radau", action="store_true",
                    help="also check Radau (jac_sparsity; several minutes)")
    a = ap.parse_args(argv)

    model = Model(Params(cells=a.cells))
    results = {}
    with tempfile.TemporaryDirectory(prefix="gelcollapse-peer-") as tmp:
        for cfl in (0.5, 0.05):
            h, t_d, steps, wall = run_rust(a.cells, cfl, Path(tmp) / f"cfl{cfl:g}")
            results[f"rust explicit cfl {cfl:g}"] = h
            print(f"rust explicit cfl {cfl:g}: {steps} steps, {wall:.2f} s, T_d = {t_d:.12g}")

    for cfl in (0.5, 0.05):
        rows, st = explicit_numpy.integrate(model, TIMES, cfl=cfl)
        results[f"numpy explicit cfl {cfl:g}"] = dict(rows)
        us = st["wall_s"] / st["steps"] * 1e6
        print(f"numpy explicit cfl {cfl:g}: {st['steps']} steps, {st['wall_s']:.2f} s "
              f"({us:.1f} us/step), T_d = {st['T_d']:.12g}")

    methods = ["BDF", "LSODA"] + (["Radau"] if a.radau else [])
    for method in methods:
        jac, band = "band", a.band or scipy_bdf.DEFAULT_BAND[method]
        rows, info = scipy_bdf.run(model, TIMES, method, jac, band, a.rtol, a.atol, time_limit=600)
        print(scipy_bdf.describe(method, jac, band, info)
              + (f", T_d = {info['T_d']:.12g}" if rows is not None and info["T_d"] else ""))
        if rows is None or info["status"] != "ok":
            print(f"FAIL: {method} did not finish")
            return 1
        results[f"scipy {scipy_bdf.label(method, jac, band)}"] = dict(rows)
    print("(T_d: first time the top cell's phi falls to phi0/2; explicit: linear interpolation in "
          "the step, scipy: event root on the dense output)")

    print(f"max |h_peer - h_rust| at t = {', '.join(f'{t:g}' for t in CHECKED)} (N = {a.cells}):")
    all_ok = True
    for cfl in (0.5, 0.05):
        ref = results[f"rust explicit cfl {cfl:g}"]
        tol = min(a.tol, a.same_scheme_tol)
        _, ok = compare(f"numpy explicit vs rust explicit (cfl {cfl:g})",
                        results[f"numpy explicit cfl {cfl:g}"], ref, tol)
        all_ok &= ok
    for name in [k for k in results if k.startswith("scipy")]:
        for cfl in (0.5, 0.05):
            _, ok = compare(f"{name} vs rust explicit (cfl {cfl:g})", results[name],
                            results[f"rust explicit cfl {cfl:g}"], a.tol)
            all_ok &= ok
    print("agreement: " + ("PASS" if all_ok else "FAIL"))
    return 0 if all_ok else 1


if __name__ == "__main__":
    sys.exit(main())
