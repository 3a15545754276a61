#!/usr/bin/env python3
"""Work-precision diagrams: wall time against the error of h(t <= 4 t_s).

Run from the repository root with the peers' venv (bench/peer/setup.sh makes it; `make bench`
runs this after bench/run.py):

    bench/peer/.venv/bin/python bench/wpd.py [--reps 3] [--cells 1000,4000] [--quick]
    bench/peer/.venv/bin/python bench/wpd.py --across 1000,2000,4000,8000 [--reps 3]

Default case (phi0 = 0.25, U = 30), t = 4 t_s, h at t = 0.5, 1, ..., 4. Two error measures,
each its own plot per grid:
- time error: max |h - h_ref| against a tight run on the same grid and transport (CVODE at
  rtol 1e-11, atol 1e-13): what the time integrator controls;
- continuum error: max |h - h_ext| against the Richardson-extrapolated value of
  `gelcollapse converge` (WENO5, CVODE rtol 1e-8, atol 1e-12, N = 2000 to 16000; the finest
  grid's value where the sequence oscillates, see continuum_from): what a user cares about. Its GCI is drawn as a band: an error inside it is not resolved by the reference.

Series, for upwind, MUSCL and WENO5: the explicit solver (CFL sweep; forward Euler for upwind,
SSP-RK2 for MUSCL, SSP-RK3 for WENO5), IDA and CVODE (rtol sweep, atol = rtol / 100), auto; and
the Python peers (upwind only): the numpy explicit scheme (CFL sweep) and scipy's BDF (rtol
sweep, band Jacobian). `--only ida,auto` re-runs only the series whose
name contains one of the words and keeps every other point's runs from bench/wpd-raw.jsonl.
Wall time is the solver's own (summary.json `solver.wall_s`, outputs not included; the peers time
their loop alone). Every point is the median of --reps repetitions, interleaved (rep 1 of every
point, then rep 2, ...). Writes bench/wpd.csv, bench/wpd-{time,continuum}-N{cells}.png/.svg and
caches the references in bench/wpd-reference.json (delete it to recompute). `--across GRIDS`
instead runs each solver and transport at one tolerance (rtol 1e-6, CFL 0.5) on a sequence of
grids and plots wall time against the continuum error (bench/wpd-grids.csv/.png/.svg): the cost
of a given accuracy of the model's answer, which at one grid is fixed by the grid.
"""

from __future__ import annotations

import argparse
import csv
import json
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
BUILT = REPO / "target" / "release" / "gelcollapse"
EXE = BUILT  # replaced by a private copy in main(), so a rebuild during the run changes nothing
sys.path.insert(0, str(HERE / "peer"))

TIMES = [0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0]
T_END = 4.0
TRANSPORTS = ["upwind", "muscl", "weno5"]


def log(msg: str) -> None:
    print(f"[{time.strftime('%H:%M:%S')}] {msg}", flush=True)


def times_arg() -> str:
    return ",".join(f"{t:g}" for t in TIMES)


def gc_run(cells: int, transport: str, solver: str, tmp: Path, rtol=None, atol=None,
           cfl=None) -> dict:
    """One `gelcollapse run`; returns wall, steps and h at TIMES."""
    out = tmp / "run"
    cmd = [str(EXE), "run", "--cells", str(cells), "--transport", transport, "--solver", solver,
           "--t-end", str(T_END), "--times", times_arg(), "--out", str(out), "--force",
           "--no-progress"]
    if rtol is not None:
        cmd += ["--rtol", f"{rtol:g}"]
    if atol is not None:
        cmd += ["--atol", f"{atol:g}"]
    if cfl is not None:
        cmd += ["--cfl", f"{cfl:g}"]
    p = subprocess.run(cmd, capture_output=True, text=True)
    if p.returncode != 0:
        return {"failed": p.stderr.strip().splitlines()[-1] if p.stderr.strip() else "failed"}
    s = json.loads((out / "summary.json").read_text())
    h = {}
    with open(out / "interface.csv") as f:
        for row in csv.DictReader(f):
            t = float(row["t"])
            for tt in TIMES:
                if abs(t - tt) < 1e-9:
                    h[tt] = float(row["h"])
    return {"wall": s["solver"]["wall_s"], "steps": s["solver"]["steps"], "h": h}


# What the continuum value is computed from (kept in bench/wpd-reference.json).
CONTINUUM_SOURCE = "converge --transport weno5 --solver cvode --rtol 1e-8 --atol 1e-12"


def continuum_from(converge: dict) -> dict:
    """The continuum value of h at TIMES from a `converge.json`, with its bar.

    The Richardson-extrapolated value where the grid sequence converges monotonically; where it
    oscillates or diverges (the compaction, at differences of a few 1e-5 H) the finest grid's
    value, with the last difference between grids as its bar, because an extrapolation through
    an oscillation is not an estimate of anything.
    """
    obs = converge["observables"]
    cont = {}
    for t in TIMES:
        name = next(k for k in obs if k.startswith("h(") and k[2:-1] != "t_end"
                    and abs(float(k[2:-1]) - t) < 1e-9)
        o = obs[name]
        erratic = {"non-monotone", "oscillatory", "divergent"} & set(o["flags"])
        if erratic:
            value, bar = o["values"][-1], abs(o["values"][-1] - o["values"][-2])
        else:
            value, bar = o["extrapolated"], o["gci_abs"]
        cont[str(t)] = {"value": value, "gci_abs": bar, "flags": o["flags"],
                        "finest": o["values"][-1], "cells": o["cells"]}
    return cont


def references(cells_list, tmp: Path, continuum_file: Path | None = None) -> dict:
    """Same-grid references per (N, transport) and the continuum value; cached."""
    path = HERE / "wpd-reference.json"
    ref = json.loads(path.read_text()) if path.exists() else {}
    changed = False
    for n in cells_list:
        for tr in TRANSPORTS:
            key = f"{tr}-N{n}"
            if key in ref.get("same_grid", {}):
                continue
            log(f"reference {key}: CVODE rtol 1e-11, atol 1e-13")
            r = gc_run(n, tr, "cvode", tmp, rtol=1e-11, atol=1e-13)
            if "failed" in r:
                raise RuntimeError(f"reference {key}: {r['failed']}")
            ref.setdefault("same_grid", {})[key] = {str(t): h for t, h in r["h"].items()}
            changed = True
    if continuum_file is not None:
        given = json.loads(continuum_file.read_text())
        ref["continuum"] = continuum_from(given)
        transport = given["case"]["params"]["transport"]
        ref["continuum_source"] = (CONTINUUM_SOURCE if transport == "weno5"
                                   else f"{continuum_file} ({transport})")
        path.write_text(json.dumps(ref, indent=1) + "\n")
    # A cached reference of another scheme (the van Leer one before) is recomputed.
    if ref.get("continuum_source") not in (None, CONTINUUM_SOURCE) and continuum_file is None:
        log(f"cached continuum reference from {ref['continuum_source']}: recomputed")
        ref.pop("continuum", None)
    if ref.get("continuum_source") is None:
        ref.pop("continuum", None)
    if "continuum" not in ref:
        log("continuum reference: converge WENO5, N = 2000 to 16000 (about 10 minutes)")
        out = tmp / "converge"
        subprocess.run([str(EXE), "converge", "--transport", "weno5", "--cells",
                        "2000,4000,8000,16000", "--t-end", str(T_END), "--times", times_arg(),
                        "--solver", "cvode", "--rtol", "1e-8", "--atol", "1e-12",
                        "--no-progress", "--out", str(out), "--force"],
                       check=True, capture_output=True)
        ref["continuum"] = continuum_from(json.loads((out / "converge.json").read_text()))
        ref["continuum_source"] = CONTINUUM_SOURCE
        changed = True
    if changed:
        path.write_text(json.dumps(ref, indent=1) + "\n")
    return ref


def points(cells: int, quick: bool):
    """(series, transport, solver, knob name, knob value) for one grid."""
    rtols = [1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10]
    cfls = [1.0, 0.5, 0.25, 0.125]
    if quick:
        rtols, cfls = [1e-4, 1e-6, 1e-8], [1.0, 0.5]
    if cells > 2000:
        rtols = [r for r in rtols if r >= 1e-9]
    out = []
    for tr in TRANSPORTS:
        out += [(f"ida {tr}", tr, "ida", "rtol", r) for r in rtols]
        out += [(f"cvode {tr}", tr, "cvode", "rtol", r) for r in rtols]
        out += [(f"explicit {tr}", tr, "explicit", "cfl", c) for c in cfls]
        out += [(f"auto {tr}", tr, "auto", "rtol", r)
                for r in ([1e-6, 1e-8] if not quick else [1e-6])]
    out += [("numpy explicit upwind", "upwind", "numpy", "cfl", c) for c in cfls]
    if cells <= 1000:
        out += [("scipy BDF upwind", "upwind", "scipy-bdf", "rtol", r)
                for r in ([1e-4, 1e-6, 1e-8] if not quick else [1e-4])]
    return out


def peer_run(cells: int, solver: str, knob: float) -> dict:
    import explicit_numpy
    import scipy_bdf
    from model import Model, Params
    model = Model(Params(cells=cells))
    if solver == "numpy":
        rows, st = explicit_numpy.integrate(model, TIMES, cfl=knob)
        return {"wall": st["wall_s"], "steps": st["steps"], "h": {t: h for t, h in rows}}
    rows, info = scipy_bdf.run(model, [0.0] + TIMES, "BDF", "band", 100, knob, knob / 100,
                               time_limit=600.0)
    if rows is None:
        return {"failed": "stopped at the 600 s limit"}
    if info["status"] != "ok":
        return {"failed": info["status"]}
    return {"wall": info["wall_s"], "steps": None, "h": {t: h for t, h in rows if t > 0}}


def max_error(h: dict, ref: dict):
    """max |h - ref| over TIMES, or None when a time is missing from h."""
    if any(t not in h for t in TIMES):
        return None
    return max(abs(h[t] - ref[t]) for t in TIMES)


def plot(rows, cells: int, measure: str, ref: dict) -> list[Path]:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(8, 6))
    colours = {"ida": "C0", "cvode": "C1", "explicit": "C2", "auto": "C3", "numpy": "C4",
               "scipy": "C5"}
    series = sorted({r["series"] for r in rows if r["cells"] == cells})
    for s in series:
        pts = sorted((r[f"{measure}_error"], r["wall_median"]) for r in rows
                     if r["cells"] == cells and r["series"] == s and r["wall_median"] is not None)
        if not pts:
            continue
        ls = LINE_STYLES[s.split()[-1]]
        ax.loglog([p[0] for p in pts], [p[1] for p in pts], ls, marker="o", ms=4,
                  color=colours[s.split()[0]], label=s)
    if measure == "continuum":
        # Errors below the reference's own bar are not resolved by it.
        reference_band(ax, ref)
    ax.set_xlabel(f"max |h - h_ref| over t = 0.5..4 t_s [H] ({measure} error)")
    ax.set_ylabel("solver wall time [s] (median)")
    ax.set_title(f"default case, N = {cells}, t = 4 t_s: "
                 + ("time error (same-grid reference)" if measure == "time"
                    else "error against the continuum value"))
    return finish(fig, ax, f"wpd-{measure}-N{cells}")


# Line style per transport, in every diagram.
LINE_STYLES = {"upwind": "--", "muscl": "-", "weno5": ":"}


def reference_band(ax, ref: dict) -> None:
    """Shades the errors below the continuum reference's own bar: not resolved by it."""
    bar = max(v["gci_abs"] for v in ref["continuum"].values())
    lo = min(ax.get_xlim()[0], bar / 3)
    ax.axvspan(lo, bar, color="0.85", zorder=0, label=f"reference bar ({bar:.1e} H)")
    ax.set_xlim(lo, ax.get_xlim()[1])


def finish(fig, ax, stem: str) -> list[Path]:
    """Grid and legend, then bench/STEM.png and .svg; returns their paths."""
    import matplotlib.pyplot as plt
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8, ncol=2)
    files = []
    for ext in ("png", "svg"):
        p = HERE / f"{stem}.{ext}"
        fig.savefig(p, dpi=120)
        files.append(p)
    plt.close(fig)
    return files


# The across-grids diagram: each series at one tolerance (time error far below the grid's) on a
# sequence of grids, so that its curve is the cost of accuracy against the continuum.
ACROSS_RTOL = 1e-6
ACROSS_SERIES = [  # (series, transport, solver, knob name, knob, largest N run)
    ("cvode weno5", "weno5", "cvode", "rtol", ACROSS_RTOL, 8000),
    ("cvode muscl", "muscl", "cvode", "rtol", ACROSS_RTOL, 8000),
    ("cvode upwind", "upwind", "cvode", "rtol", ACROSS_RTOL, 8000),
    ("ida upwind", "upwind", "ida", "rtol", ACROSS_RTOL, 8000),
    ("ida muscl", "muscl", "ida", "rtol", ACROSS_RTOL, 4000),
    ("explicit weno5", "weno5", "explicit", "cfl", 0.5, 8000),
    ("explicit upwind", "upwind", "explicit", "cfl", 0.5, 8000),
    ("numpy explicit upwind", "upwind", "numpy", "cfl", 0.5, 4000),
]


def across(grids, reps: int, ref: dict, tmp: Path) -> list[Path]:
    """Runs ACROSS_SERIES on `grids` (reps interleaved) and writes bench/wpd-grids.*."""
    cont = {float(t): v["value"] for t, v in ref["continuum"].items()}
    plan = [(n, *p[:5]) for n in grids for p in ACROSS_SERIES if n <= p[5]]
    if not plan:
        raise SystemExit(f"--across {grids}: no series runs on these grids")
    walls = {i: [] for i in range(len(plan))}
    result = {}
    for rep in range(reps):
        for i, (n, series, tr, solver, knob_name, knob) in enumerate(plan):
            log(f"across rep {rep + 1}/{reps} N = {n} {series} {knob_name} {knob:g}")
            if solver == "numpy":
                r = peer_run(n, solver, knob)
            else:
                kw = {"cfl": knob} if knob_name == "cfl" else {"rtol": knob, "atol": knob / 100}
                r = gc_run(n, tr, solver, tmp, **kw)
            result[i] = r
            if "failed" in r:
                log(f"  failed: {r['failed']}")
            else:
                walls[i].append(r["wall"])
    rows = []
    for i, (n, series, tr, solver, knob_name, knob) in enumerate(plan):
        r = result[i]
        ok = "failed" not in r and walls[i]
        rows.append({"cells": n, "series": series, "transport": tr, "solver": solver,
                     "knob": knob_name, "value": knob,
                     "wall_median": statistics.median(walls[i]) if ok else None,
                     "wall_min": min(walls[i]) if ok else None,
                     "wall_max": max(walls[i]) if ok else None, "reps": len(walls[i]),
                     "steps": r.get("steps") if ok else None,
                     "continuum_error": max_error(r["h"], cont) if ok else None,
                     "failure": r.get("failed", "")})
    with open(HERE / "wpd-grids.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0].keys()))
        w.writeheader()
        w.writerows(rows)
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(8, 6))
    colours = {"ida": "C0", "cvode": "C1", "explicit": "C2", "numpy": "C4"}
    for series, tr, *_ in ACROSS_SERIES:
        pts = sorted((r["continuum_error"], r["wall_median"], r["cells"]) for r in rows
                     if r["series"] == series and r["wall_median"] is not None
                     and r["continuum_error"] is not None)
        if not pts:
            continue
        ls = LINE_STYLES[tr]
        ax.loglog([p[0] for p in pts], [p[1] for p in pts], ls, marker="o", ms=4,
                  color=colours[series.split()[0]], label=series)
        for e, wall, n in pts:
            ax.annotate(f"{n}", (e, wall), fontsize=6, xytext=(3, 3), textcoords="offset points")
    reference_band(ax, ref)
    for level in (1e-4, 3e-4):
        ax.axvline(level, color="0.5", lw=0.8, ls="-.")
    ax.set_xlabel("max |h - h_continuum| over t = 0.5..4 t_s [H] (labels: N)")
    ax.set_ylabel("solver wall time [s] (median)")
    ax.set_title(f"default case to t = 4 t_s across grids (rtol {ACROSS_RTOL:g}, CFL 0.5)")
    return [HERE / "wpd-grids.csv"] + finish(fig, ax, "wpd-grids")


def typed_row(old: dict) -> dict:
    """A row read back from bench/wpd.csv with the types of a fresh one."""
    def num(x, kind=float):
        return kind(x) if x not in ("", None) else None
    row = dict(old)
    row["cells"] = int(old["cells"])
    row["value"] = float(old["value"])
    for k in ("wall_median", "wall_min", "wall_max", "time_error", "continuum_error"):
        row[k] = num(old[k])
    row["reps"] = num(old["reps"], int) or 0
    row["steps"] = num(old["steps"], int)
    return row


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--cells", default="1000,4000")
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--continuum", type=Path, default=None,
                    help="take the continuum value from this converge.json (replaces the cached one)")
    ap.add_argument("--only", default="",
                    help="comma-separated words: keep the series whose name contains one")
    ap.add_argument("--across", default="",
                    help="only the across-grids diagram, on these grids (e.g. 1000,2000,4000,8000)")
    ap.add_argument("--from-raw", action="store_true",
                    help="no runs: rebuild the CSV and plots from bench/wpd-raw.jsonl")
    a = ap.parse_args()
    cells_list = [int(x) for x in a.cells.split(",")]
    global EXE
    if not BUILT.exists():
        print(f"{BUILT} missing: run `cargo build --release` first", file=sys.stderr)
        return 2
    with tempfile.TemporaryDirectory() as tmpdir:
        tmp = Path(tmpdir)
        EXE = tmp / "gelcollapse"
        shutil.copy2(BUILT, EXE)
        ref = references(cells_list, tmp, a.continuum)
        if a.across:
            files = across([int(x) for x in a.across.split(",")], a.reps, ref, tmp)
            log("wrote " + ", ".join(str(p.relative_to(REPO)) for p in files))
            return 0
        only = [w for w in a.only.split(",") if w]
        raw_path = HERE / "wpd-raw.jsonl"
        kept_raw = []
        if a.from_raw:
            kept_raw = raw_path.read_text().splitlines()
        elif only and raw_path.exists():
            # --only re-runs the series it names; every other point keeps its earlier runs.
            kept_raw = [line for line in raw_path.read_text().splitlines()
                        if not any(w in json.loads(line)["series"] for w in only)]
        raw_path.write_text("".join(line + "\n" for line in kept_raw))
        plan = [(n, *p) for n in cells_list for p in points(n, a.quick)]
        to_run = [i for i, p in enumerate(plan)
                  if not a.from_raw and (not only or any(w in p[1] for w in only))]
        walls = {i: [] for i in range(len(plan))}
        result = {}
        index = {(n, series, knob): i for i, (n, series, _, _, _, knob) in enumerate(plan)}
        for line in kept_raw:
            d = json.loads(line)
            i = index.get((d["cells"], d["series"], d["knob"]))
            if i is not None:
                walls[i].append(d["wall"])
                result[i] = {"wall": d["wall"], "steps": d.get("steps"),
                             "h": {float(t): h for t, h in d["h"].items()}}
        for i in range(len(plan)):
            if i not in to_run:
                result.setdefault(i, {"failed": "not in bench/wpd-raw.jsonl"})
        for rep in range(a.reps if to_run else 0):
            for i, (n, series, tr, solver, knob_name, knob) in enumerate(plan):
                if i not in to_run:
                    continue
                log(f"rep {rep + 1}/{a.reps} N = {n} {series} {knob_name} {knob:g}")
                if solver in ("numpy", "scipy-bdf"):
                    try:
                        r = peer_run(n, solver, knob)
                    except (FloatingPointError, RuntimeError, ValueError) as e:
                        r = {"failed": f"{type(e).__name__}: {e}"}
                else:
                    kw = {"cfl": knob} if knob_name == "cfl" else {"rtol": knob,
                                                                   "atol": knob / 100}
                    r = gc_run(n, tr, solver, tmp, **kw)
                if "failed" in r:
                    log(f"  failed: {r['failed']}")
                    result[i] = r
                    continue
                walls[i].append(r["wall"])
                result[i] = r
                with open(HERE / "wpd-raw.jsonl", "a") as raw:
                    raw.write(json.dumps({"cells": n, "series": series, "knob": knob,
                                          "rep": rep, "wall": r["wall"], "steps": r.get("steps"),
                                          "h": {str(t): h for t, h in r["h"].items()}}) + "\n")
    # A point not run this time whose runs bench/wpd-raw.jsonl does not hold (the raw file is
    # not committed) keeps its row of bench/wpd.csv.
    earlier = {}
    if (HERE / "wpd.csv").exists():
        with open(HERE / "wpd.csv", newline="") as f:
            for old in csv.DictReader(f):
                earlier[(int(old["cells"]), old["series"], float(old["value"]))] = old
    rows = []
    for i, (n, series, tr, solver, knob_name, knob) in enumerate(plan):
        r = result[i]
        old = earlier.get((n, series, float(knob)))
        if i not in to_run and "failed" in r and r["failed"].startswith("not in") and old:
            rows.append(typed_row(old))
            continue
        same = {float(t): h for t, h in ref["same_grid"][f"{tr}-N{n}"].items()}
        cont = {float(t): v["value"] for t, v in ref["continuum"].items()}
        ok = "failed" not in r
        if ok and max_error(r["h"], same) is None:
            r = {"failed": "missing output times: " + ",".join(
                f"{t:g}" for t in TIMES if t not in r["h"])}
            ok = False
        rows.append({
            "cells": n, "series": series, "transport": tr, "solver": solver,
            "knob": knob_name, "value": knob,
            "wall_median": statistics.median(walls[i]) if walls[i] and ok else None,
            "wall_min": min(walls[i]) if walls[i] else None,
            "wall_max": max(walls[i]) if walls[i] else None,
            "reps": len(walls[i]),
            "steps": r.get("steps") if ok else None,
            # (a point whose repetitions failed keeps no wall time)
            "time_error": max_error(r["h"], same) if ok else None,
            "continuum_error": max_error(r["h"], cont) if ok else None,
            "failure": r.get("failed", ""),
        })
    # Rows of grids not run this time stay (`--cells 1000` refreshes N = 1000 only), in grid
    # order; columns are this version's (a column the old file lacks is left empty).
    fields = list(rows[0].keys())
    if (HERE / "wpd.csv").exists():
        with open(HERE / "wpd.csv", newline="") as f:
            kept = [r for r in csv.DictReader(f) if int(r["cells"]) not in cells_list]
        rows = sorted(kept + rows, key=lambda r: int(r["cells"]))
    with open(HERE / "wpd.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=fields, restval="", extrasaction="ignore")
        w.writeheader()
        w.writerows(rows)
    files = [HERE / "wpd.csv"]
    for n in cells_list:
        ok_rows = [r for r in rows if r["wall_median"] is not None]
        for measure in ("time", "continuum"):
            files += plot(ok_rows, n, measure, ref)
    log("wrote " + ", ".join(str(p.relative_to(REPO)) for p in files))
    return 0


if __name__ == "__main__":
    sys.exit(main())
