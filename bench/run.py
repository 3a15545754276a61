#!/usr/bin/env python3
"""Side-by-side benchmark of gelcollapse against its numpy and scipy peers; writes bench/results.md.

Run from the repository root with the peers' venv (bench/peer/setup.sh makes it):

    bash bench/peer/setup.sh            # once
    bench/peer/.venv/bin/python bench/run.py [--reps 3] [--quick] [--skip-criterion]

Every measurement is repeated --reps times, the repetitions interleaved (rep 1 of every case, then
rep 2, ...), and reported as median [min-max]; ratios are taken within a repetition (runs made side
by side) and their median is reported. Not run by CI; about 15-20 minutes on 2 cores.

The Rust side is `benches/solvers.rs` (one JSON line per run) and `benches/kernels.rs`
(criterion). Both are built once with `cargo bench --no-run` and the executables are copied, so
that edits made while the benchmark runs cannot rebuild them half-way.

Sections:
1. explicit: gelcollapse vs numpy, microseconds per step, N = 1000, 4000, 16000 (CFL 0.5);
2. reference accuracy to t = 8 t_s at N = 1000, rtol 1e-8, atol 1e-10: IDA, CVODE, scipy BDF
   (band 100) and LSODA (band 40, scipy's fastest): wall, steps, Jacobian evaluations, max |h - h_ref|
   at t = 0.5, 1, 2, 4, 8 against the tightest reference (IDA at rtol 1e-11, atol 1e-13, checked
   against CVODE at the same tolerances);
3. long compaction: IDA to t = 1e4 t_s at N = 1000 and 4000 against the explicit solver, whose time
   is projected from a run with a step budget (its steps per second and its last step size);
4. scaling: ns per cell of the residual, the Jacobian assembly and the rhs at N = 1e3, 1e4, 1e5,
   criterion's estimates of the four kernels, and peak RSS at N = 1e5.

Then every ratio of the new results.md that says how gelcollapse compares (numpy / gelcollapse,
scipy BDF / solver, and explicit / IDA inverted) is compared with the same cell of the results.md
it replaces, and those whose median dropped by more than 20 % are printed (with whether even the
best repetition did: 'beyond the spread'). Both are medians of interleaved repetitions, so one
slow run does not trip it; a noisy machine still can: re-run before believing a single line.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
sys.path.insert(0, str(HERE / "peer"))

import explicit_numpy  # noqa: E402
import scipy_bdf  # noqa: E402
from model import Model, Params  # noqa: E402

TIMES8 = [0.5, 1.0, 2.0, 4.0, 8.0]


def log(msg: str) -> None:
    print(f"[{time.strftime('%H:%M:%S')}] {msg}", flush=True)


def build(tmp: Path) -> dict[str, Path]:
    """Builds the bench executables and copies them to `tmp`; retries while others edit."""
    for attempt in range(6):
        r = subprocess.run(
            ["cargo", "bench", "--no-run", "--bench", "solvers", "--bench", "kernels",
             "--features", "comparisons", "--message-format=json"],
            cwd=REPO, capture_output=True, text=True)
        exes = {}
        for line in r.stdout.splitlines():
            try:
                msg = json.loads(line)
            except json.JSONDecodeError:
                continue
            if msg.get("reason") == "compiler-artifact" and msg.get("executable"):
                name = msg["target"]["name"]
                if name in ("solvers", "kernels"):
                    dst = tmp / name
                    shutil.copy2(msg["executable"], dst)
                    exes[name] = dst
        if r.returncode == 0 and len(exes) == 2:
            return exes
        log(f"cargo bench --no-run failed (attempt {attempt + 1}); retrying in 60 s")
        sys.stderr.write(r.stderr[-3000:])
        time.sleep(60)
    sys.exit("could not build the benchmarks")


def rust(exe: Path, *args, env=None) -> dict:
    out = subprocess.run([str(exe), *map(str, args)], capture_output=True, text=True,
                         env={**os.environ, **(env or {})})
    if out.returncode != 0:
        raise RuntimeError(f"{exe.name} {args}: {out.stderr[-2000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def med(xs):
    xs = [x for x in xs if x is not None]
    if not xs:
        return "-"
    return statistics.median(xs)


def fmt(xs, unit="", digits=3, scale=1.0):
    """median [min-max] of xs."""
    xs = [x * scale for x in xs if x is not None]
    if not xs:
        return "-"
    m = statistics.median(xs)
    f = f"{{:.{digits}g}}"
    if len(xs) == 1:
        return f.format(m) + unit
    return f"{f.format(m)}{unit} [{f.format(min(xs))}-{f.format(max(xs))}]"


def h_error(h_rows, ref):
    """max |h - h_ref| over the reference's output times."""
    got = {round(t, 9): h for t, h in h_rows}
    return max(abs(got[round(t, 9)] - h) for t, h in ref.items())


# ---------------------------------------------------------------------------------------------
def section_explicit(exe, reps, quick):
    cases = [(1000, 4.0), (4000, 1.0), (16000, 0.25)]
    if quick:
        cases = [(1000, 1.0), (4000, 0.25), (16000, 0.05)]
    rows = {n: {"rust": [], "numpy": [], "ratio": [], "steps": None, "dh": None} for n, _ in cases}
    for rep in range(reps):
        for n, t_end in cases:
            log(f"explicit rep {rep + 1}/{reps} N = {n}")
            r = rust(exe, "run", "explicit", n, t_end, t_end)
            us_r = r["wall_s"] / r["steps"] * 1e6
            model = Model(Params(cells=n))
            prow, st = explicit_numpy.integrate(model, [t_end], cfl=0.5)
            us_p = st["wall_s"] / st["steps"] * 1e6
            d = rows[n]
            d["rust"].append(us_r)
            d["numpy"].append(us_p)
            d["ratio"].append(us_p / us_r)
            d["steps"] = (r["steps"], st["steps"])
            d["dh"] = abs(prow[-1][1] - r["h"][-1][1])
            d["t_end"] = t_end
    return rows


def section_reference(exe, reps, quick):
    n = 1000
    times = ",".join(map(str, TIMES8))
    log("reference: IDA and CVODE at rtol 1e-11, atol 1e-13")
    ref_ida = rust(exe, "run", "ida", n, 8.0, times, 1e-11, 1e-13)
    ref_cv = rust(exe, "run", "cvode", n, 8.0, times, 1e-11, 1e-13)
    ref = {t: h for t, h in ref_ida["h"]}
    ref_gap = h_error(ref_cv["h"], ref)
    variants = ["ida", "ida-band", "ida-reuse", "ida-sundials-lu", "ida-weighted", "cvode",
                "cvode-sundials-lu", "lsoda", "bdf"]
    if quick:
        variants = [v for v in variants if v != "bdf"]
    res = {v: {"wall": [], "steps": None, "jac": None, "err": None, "extra": ""} for v in variants}
    for rep in range(reps):
        for v in variants:
            log(f"reference rep {rep + 1}/{reps} {v}")
            if v in ("ida", "ida-band", "ida-reuse", "cvode", "ida-sundials-lu",
                     "cvode-sundials-lu", "ida-weighted"):
                if v == "ida-weighted":
                    r = rust(exe, "ida-weighted", n, 8.0, times, 1e-8, 1e-10)
                else:
                    r = rust(exe, "run", v, n, 8.0, times, 1e-8, 1e-10)
                d = res[v]
                d["wall"].append(r["wall_s"])
                d["steps"] = r["steps"]
                d["jac"] = r["jac_evals"]
                d["err"] = h_error(r["h"], ref)
                d["extra"] = (f"{r['nonlin_iters']} Newton iterations, "
                              f"{r['nonlin_conv_fails']} convergence failures "
                              f"({r.get('step_solve_fails')} of them cut the step), "
                              f"{r['rhs_evals']} residual/rhs evaluations")
            else:
                method, band = ("LSODA", 40) if v == "lsoda" else ("BDF", 100)
                model = Model(Params(cells=n))
                rows, info = scipy_bdf.run(model, [0.0] + TIMES8, method, "band", band, 1e-8,
                                           1e-10, time_limit=600.0)
                d = res[v]
                if rows is None:
                    d["wall"].append(None)
                    d["extra"] = "stopped at the 600 s limit"
                    continue
                d["wall"].append(info["wall_s"])
                d["steps"] = None
                d["jac"] = info["njev"]
                d["err"] = h_error([r for r in rows if r[0] > 0], ref)
                d["extra"] = (f"band {band}, nfev {info['nfev']}, nlu {info['nlu']}, "
                              f"f states incl. Jacobian {info['calls']}")
    return res, ref_ida, ref_gap


def section_long(exe, reps, quick, explicit_us):
    t_end = 1e4
    times = "1,10,100,1000,10000"
    cells = [1000, 4000] if not quick else [1000]
    out = {}
    for n in cells:
        out[n] = {"ida": [], "ida_run": None, "explicit": None}
    for rep in range(reps):
        for n in cells:
            log(f"long compaction rep {rep + 1}/{reps} IDA N = {n}")
            r = rust(exe, "run", "ida", n, t_end, times, 1e-6, 1e-10)
            out[n]["ida"].append(r["wall_s"])
            out[n]["ida_run"] = r
    # The explicit solver with a step budget of about `budget_s` seconds; projected from there.
    budget_s = 8.0 if quick else 20.0
    for n in cells:
        us = explicit_us.get(n, 30.0 * n / 1000)
        steps = int(budget_s / (us * 1e-6))
        log(f"long compaction explicit N = {n}, step budget {steps}")
        r = rust(exe, "run", "explicit", n, t_end, times, 0, 0, steps)
        s = r["steps"]
        rate = s / r["wall_s"]
        t = r["t_reached"]
        dt = r["last_step"]
        if r["status"] == "ok":
            proj_steps, proj_wall = s, r["wall_s"]
        else:
            proj_steps = s + (t_end - t) / dt
            proj_wall = proj_steps / rate
        out[n]["explicit"] = {"steps_run": s, "t_reached": t, "last_dt": dt, "rate": rate,
                              "status": r["status"], "proj_steps": proj_steps,
                              "proj_wall": proj_wall}
    return out


def section_scaling(exe_solvers, exe_kernels, reps, skip_criterion):
    sizes = [1000, 10000, 100000]
    keys = ["residual_ns_per_cell", "jacobian_ns_per_cell", "rhs_ns_per_cell"]
    res = {n: {k: [] for k in keys} | {"rss": None} for n in sizes}
    for rep in range(reps):
        for n in sizes:
            log(f"kernels rep {rep + 1}/{reps} N = {n}")
            r = rust(exe_solvers, "kernels", n, 5)
            for k in keys:
                res[n][k].append(r[k])
            res[n]["rss"] = r["peak_rss_kb"]
    log("peak RSS: IDA and explicit at N = 1e5")
    rss = {
        "ida": rust(exe_solvers, "run", "ida", 100000, 0.002, "0.002", 1e-6, 1e-10),
        "explicit": rust(exe_solvers, "run", "explicit", 100000, 0.002, "0.002"),
        "ida_1e4": rust(exe_solvers, "run", "ida", 10000, 0.002, "0.002", 1e-6, 1e-10),
        "explicit_1e4": rust(exe_solvers, "run", "explicit", 10000, 0.002, "0.002"),
    }
    crit = {}
    if not skip_criterion:
        log("criterion: benches/kernels.rs")
        subprocess.run([str(exe_kernels), "--bench"], cwd=REPO, capture_output=True, text=True)
        for group in ["velocity_solve", "residual", "jacobian", "explicit_step"]:
            for n in sizes:
                est = REPO / "target" / "criterion" / group / str(n) / "new" / "estimates.json"
                if est.exists():
                    e = json.loads(est.read_text())
                    crit[(group, n)] = (e["median"]["point_estimate"] / n,
                                        e["median"]["confidence_interval"]["lower_bound"] / n,
                                        e["median"]["confidence_interval"]["upper_bound"] / n)
    return res, rss, crit


# ---------------------------------------------------------------------------------------------
def machine():
    cpu = "?"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"cores": os.cpu_count(), "cpu": cpu, "platform": platform.platform(),
            "python": platform.python_version()}


def write(path: Path, m, load, t0, explicit, reference, long_, scaling, reps):
    res, ref_ida, ref_gap = reference
    kern, rss, crit = scaling
    L = []
    a = L.append
    a("# gelcollapse benchmark results\n")
    a(f"Written by `bench/run.py` on {time.strftime('%Y-%m-%d %H:%M')} in {time.time() - t0:.0f} s. "
      f"Machine: {m['cores']} cores ({m['cpu']}), {m['platform']}, Python {m['python']}, "
      f"numpy/scipy from bench/peer/setup.sh. Load average at start / end: {load[0]} / {load[1]} "
      "(other builds and runs shared the machine, so absolute times are noisy: read the ratios, "
      "which come from runs made side by side).\n")
    a(f"Every cell: median [min-max] of {reps} interleaved repetitions.\n")

    a("## 1. Explicit scheme: gelcollapse vs numpy (CFL 0.5, default case)\n")
    a("| N | t_end [t_s] | steps (Rust / numpy) | gelcollapse [us/step] | numpy [us/step] | numpy / gelcollapse | target | |h_numpy - h_rust| at t_end |")
    a("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for n, d in explicit.items():
        target = ">= 10x" if n == 1000 else (">= 5x" if n == 16000 else "")
        a(f"| {n} | {d['t_end']:g} | {d['steps'][0]} / {d['steps'][1]} | {fmt(d['rust'])} | "
          f"{fmt(d['numpy'])} | {fmt(d['ratio'], 'x')} | {target} | {d['dh']:.1e} |")
    a("")

    a("## 2. Reference accuracy: to t = 8 t_s, N = 1000, rtol 1e-8, atol 1e-10\n")
    a(f"Reference h(t): IDA at rtol 1e-11, atol 1e-13 ({ref_ida['steps']} steps, "
      f"{ref_ida['wall_s']:.1f} s); CVODE at the same tolerances differs from it by at most "
      f"{ref_gap:.1e} at t = 0.5, 1, 2, 4, 8 (the reference's own uncertainty). "
      f"Error = max |h - h_ref| at those times.\n")
    a("| solver | wall [s] | steps | Jacobian evals | h error | scipy BDF / solver | details |")
    a("| --- | --- | --- | --- | --- | --- | --- |")
    bdf = res.get("bdf", {}).get("wall", [])
    for v, label in [("ida", "gelcollapse IDA (velocities eliminated, setups reused)"),
                     ("ida-band", "IDA, band Jacobian at every step (compared)"),
                     ("ida-reuse", "IDA, band Jacobian reused as IDA decides (compared)"),
                     ("ida-sundials-lu", "IDA, band Jacobian every step, SUNDIALS' band LU"),
                     ("ida-weighted", "IDA, band, flux-weighted v (IDAWFtolerances; not adopted)"),
                     ("cvode", "gelcollapse CVODE"),
                     ("cvode-sundials-lu", "CVODE with SUNDIALS' band LU (compared)"),
                     ("lsoda", "scipy LSODA (band 40)"), ("bdf", "scipy BDF (band 100)")]:
        if v not in res:
            continue
        d = res[v]
        ratio = "-"
        if bdf and all(b is not None for b in bdf) and v != "bdf":
            ratio = fmt([b / w for b, w in zip(bdf, d["wall"]) if w], "x")
        if v.endswith("sundials-lu") or v in ("ida-weighted", "ida-reuse", "ida-band"):
            base = res[v.split("-")[0]]["wall"]
            d = dict(d, extra=d["extra"] + "; wall / default run in the same repetition: "
                     + fmt([w / b for w, b in zip(d["wall"], base)], "x"))
        err = f"{d['err']:.1e}" if d["err"] is not None else "-"
        steps = d["steps"] if d["steps"] is not None else "-"
        a(f"| {label} | {fmt(d['wall'])} | {steps} | {d['jac']} | {err} | {ratio} | {d['extra']} |")
    a("\nscipy's `njev` counts banded finite-difference Jacobians (2 band + 1 evaluations of f "
      "each for BDF); gelcollapse's Jacobian evaluations are analytic (IDA) or the conservative "
      "flux difference quotients (CVODE, 2 rhs each). Target: IDA >= 100x faster than scipy BDF "
      "at equal or better accuracy.\n")

    a("## 3. Long compaction: to t = 1e4 t_s (IDA rtol 1e-6, atol 1e-10: what `gelcollapse run` "
      "uses, its weights holding each cell to 1e-3 of its gap to phi_m)\n")
    a("| N | IDA wall [s] | IDA steps | IDA h(1e4) | explicit: steps run, t reached | explicit steps/s | explicit projected steps | explicit projected wall | explicit / IDA |")
    a("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for n, d in long_.items():
        r = d["ida_run"]
        e = d["explicit"]
        kind = "measured" if e["status"] == "ok" else "projected"
        if e["status"] not in ("ok", "budget"):
            kind = "projected; the explicit run " + e["status"][:300]
        a(f"| {n} | {fmt(d['ida'])} | {r['steps']} | {r['h'][-1][1]:.6f} | {e['steps_run']}, "
          f"t = {e['t_reached']:.4g} | {e['rate']:.0f} | {e['proj_steps']:.3g} ({kind}) | "
          f"{e['proj_wall']:.3g} s = {e['proj_wall'] / 3600:.3g} h | "
          f"{e['proj_wall'] / med(d['ida']):.3g}x |")
    a("\nThe explicit projection: steps run within the budget plus (1e4 - t reached) / (last "
      "CFL step), at the measured steps per second. The CFL step grows as the bed slows down, "
      "so the projection is an upper bound on the step count if the step keeps growing."
      " It is a cost estimate only: at these CFL steps forward Euler is not stable in the compacting bed (N = 1000, CFL 0.5: grid-scale oscillations from ~100-150 t_s, h(200 t_s) off by 1e-3 against IDA and CVODE; see README), so the explicit solver cannot take them and stay accurate.\n")

    a("## 4. Scaling: cost per cell of one evaluation (must be flat in N)\n")
    a("Timed in `benches/solvers.rs kernels` (median of 5 timings of ~20 ms each per repetition) "
      "on a mid-collapse state (bed, gel, front, empty supernatant).\n")
    a("| N | IDA residual [ns/cell] | Jacobian assembly [ns/cell] | CVODE rhs / explicit rate [ns/cell] | peak RSS of the kernel run [MB] |")
    a("| --- | --- | --- | --- | --- |")
    for n, d in kern.items():
        a(f"| {n:.0e} | {fmt(d['residual_ns_per_cell'])} | {fmt(d['jacobian_ns_per_cell'])} | "
          f"{fmt(d['rhs_ns_per_cell'])} | {d['rss'] / 1024:.1f} |")
    a("\nTarget: residual <= 20 ns per cell at N = 1e4, no heap allocation in the residual, the "
      "Jacobian or the explicit step (tests/allocations.rs, a counting global allocator).\n")
    if crit:
        a("Criterion (`cargo bench --bench kernels`), median and its 95% interval, ns per cell:\n")
        a("| kernel | N = 1e3 | N = 1e4 | N = 1e5 |")
        a("| --- | --- | --- | --- |")
        for g in ["velocity_solve", "residual", "jacobian", "explicit_step"]:
            cells = []
            for n in [1000, 10000, 100000]:
                c = crit.get((g, n))
                cells.append(f"{c[0]:.2f} [{c[1]:.2f}-{c[2]:.2f}]" if c else "-")
            a(f"| {g} | " + " | ".join(cells) + " |")
        a("")
    a("Peak RSS (VmHWM of the whole process, to t = 0.002 t_s):\n")
    a("| run | N = 1e4 [MB] | N = 1e5 [MB] | per cell at 1e5 [bytes] |")
    a("| --- | --- | --- | --- |")
    for k in ["ida", "explicit"]:
        big, small = rss[k]["peak_rss_kb"], rss[k + "_1e4"]["peak_rss_kb"]
        per = (big - small) * 1024 / 90000
        a(f"| {k} | {small / 1024:.1f} | {big / 1024:.1f} | {per:.0f} (slope 1e4 -> 1e5) |")
    a("")
    path.write_text("\n".join(L) + "\n")


# ---------------------------------------------------------------------------------------------
# Ratios against the committed results: a slowdown is seen when it lands.
SPEEDUPS = ("numpy / gelcollapse", "scipy BDF / solver")  # higher is better for gelcollapse
COSTS = ("explicit / IDA",)  # higher is worse (the explicit solver's cost relative to IDA)
DROP = 0.2


def ratio_cells(text: str) -> dict:
    """{(section, row, column): (median, max)} of the ratio columns of results.md's tables."""
    import re
    out, section, header = {}, "", None
    for line in text.splitlines():
        if line.startswith("## "):
            section, header = line[3:].split(":")[0].strip(), None
            continue
        if not line.startswith("|"):
            header = None
            continue
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if header is None:
            header = cells
            continue
        if set(line) <= set("|- "):
            continue
        for col, cell in zip(header, cells):
            if col not in SPEEDUPS + COSTS:
                continue
            m = re.match(r"([0-9.e+-]+)x(?: \[([0-9.e+-]+)-([0-9.e+-]+)\])?", cell)
            if m:
                med = float(m.group(1))
                lo = float(m.group(2)) if m.group(2) else med
                hi = float(m.group(3)) if m.group(3) else med
                # Stored as "higher is better": a cost ratio is inverted (its min becomes the max).
                out[(section, cells[0], col)] = (med, hi) if col in SPEEDUPS else (1 / med, 1 / lo)
    return out


def regressions(old_text: str, new_text: str) -> list[str]:
    """The ratios of new_text that dropped by more than DROP against old_text (medians of
    interleaved repetitions both; 'beyond the spread' when even the best new repetition did)."""
    old, new = ratio_cells(old_text), ratio_cells(new_text)
    lines = []
    for key, (med, hi) in new.items():
        if key not in old:
            continue
        before = old[key][0]
        if med < (1 - DROP) * before:
            section, row, col = key
            shown = (lambda x: f"{x:.3g}x") if col in SPEEDUPS else (lambda x: f"{1 / x:.3g}x")
            spread = "beyond the spread" if hi < (1 - DROP) * before else "within the spread"
            lines.append(f"{section} | {row} | {col}: {shown(med)} against {shown(before)} "
                         f"committed ({med / before - 1:+.0%} as a speed-up; {spread})")
    return lines


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--quick", action="store_true", help="short runs, no scipy BDF (smoke test)")
    ap.add_argument("--skip-criterion", action="store_true")
    ap.add_argument("--out", default=str(HERE / "results.md"))
    a = ap.parse_args()
    t0 = time.time()
    load0 = os.getloadavg()[0]
    with tempfile.TemporaryDirectory() as tmp:
        exes = build(Path(tmp))
        explicit = section_explicit(exes["solvers"], a.reps, a.quick)
        explicit_us = {n: med(d["rust"]) for n, d in explicit.items()}
        reference = section_reference(exes["solvers"], a.reps, a.quick)
        long_ = section_long(exes["solvers"], a.reps, a.quick, explicit_us)
        scaling = section_scaling(exes["solvers"], exes["kernels"], a.reps, a.skip_criterion)
    load1 = os.getloadavg()[0]
    out = Path(a.out)
    old_text = out.read_text() if out.exists() else ""
    write(out, machine(), (f"{load0:.1f}", f"{load1:.1f}"), t0, explicit, reference,
          long_, scaling, a.reps)
    log(f"wrote {a.out}")
    dropped = regressions(old_text, out.read_text())
    if dropped:
        log(f"ratios that dropped by more than {DROP:.0%} against the committed {out.name}:")
        for line in dropped:
            print("  " + line, flush=True)
    else:
        log(f"no ratio dropped by more than {DROP:.0%} against the committed {out.name}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
