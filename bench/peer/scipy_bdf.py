#!/usr/bin/env python3
"""scipy.integrate.solve_ivp peer of gelcollapse: the reduced ODE d(phi)/dt = f(phi), with the
tridiagonal velocity solve inside f (model.py, the same staggered discretisation as the Rust code).

The exact Jacobian df/dphi is dense (the velocity solve couples every cell) but its entries decay
like exp(-|i-j| dz / zeta), zeta ~ 0.018 H the stress screening length, so a banded approximation
is what scipy can exploit:
- BDF / Radau with `jac_sparsity` = a band of half-width --band (scipy groups the columns, so one
  finite-difference Jacobian costs 2 band + 1 evaluations of f, and the LU is sparse, SuperLU);
- LSODA with `lband = uband = --band` (banded finite differences and banded LU in ODEPACK);
- `--jac dense`: BDF / Radau / LSODA with scipy's dense finite-difference Jacobian (N evaluations
  of f per Jacobian and a dense LU), as the baseline.
Newton only needs an approximate Jacobian, so the truncated band changes the cost, not the answer
(the answer is controlled by rtol/atol).

T_d, the first time the top cell's phi falls to phi0/2, is found as an event root (dense output).

Usage: python3 scipy_bdf.py --method LSODA --band 40 --cells 1000 --t-end 8 \
           --times 0,0.5,1,2,4,8 --rtol 1e-8 --atol 1e-10 --out h.csv
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp
from scipy.sparse import diags

sys.path.insert(0, str(Path(__file__).resolve().parent))
from model import Model, Params, output_plan, parse_times, report_th  # noqa: E402


# Half-bandwidths that were fastest at N = 1000, rtol 1e-8 (bench/peer/README.md). scipy's BDF
# re-evaluates its Jacobian ~1000 times to t = 8 whatever the band, and a band narrower than
# ~60 costs it more Newton failures; LSODA's banded LINPACK LU grows like band^2 and is cheapest
# near 30-40. The screening length zeta ~ 18 dz at N = 1000 sets the scale: scale with N.
DEFAULT_BAND = {"BDF": 100, "Radau": 100, "LSODA": 40}


class TimeLimit(Exception):
    """Raised from f when the wall-time budget of one run is spent."""


def band_sparsity(n: int, band: int):
    """The n x n pattern with half-bandwidth `band` (CSC, as scipy wants it)."""
    band = min(band, n - 1)
    return diags([np.ones(n - abs(k)) for k in range(-band, band + 1)],
                 list(range(-band, band + 1)), shape=(n, n), format="csc")


def run(model: Model, times, method="BDF", jac="band", band=20, rtol=1e-8, atol=1e-10,
        time_limit=None, progress=None, vectorized=False):
    """Integrates to times[-1]; returns (rows [(t, h)], info dict)."""
    calls = [0]
    start = time.perf_counter()
    last_report = [start]

    def f(t, y):
        before = calls[0]
        calls[0] += y.shape[1] if y.ndim == 2 else 1  # states evaluated
        if calls[0] // 64 != before // 64:
            now = time.perf_counter()
            if time_limit is not None and now - start > time_limit:
                raise TimeLimit
            if progress and now - last_report[0] > progress:
                last_report[0] = now
                print(f"  ... t = {t:.5g} after {now - start:.0f} s, {calls[0]} f calls", flush=True)
        return model.rate_many(y) if vectorized else model.rate(y)

    def delay(t, y):
        return y[-1] - 0.5 * model.phi0

    delay.terminal = False
    delay.direction = -1.0

    opts = {}
    if jac == "band":
        if method == "LSODA":
            opts.update(lband=band, uband=band)
        else:
            opts.update(jac_sparsity=band_sparsity(model.n, band))
    elif jac != "dense":
        raise ValueError(f"unknown jac option {jac!r}")
    if vectorized:
        if method == "LSODA":
            raise ValueError("LSODA evaluates f one state at a time: no vectorized option")
        opts.update(vectorized=True)

    y0 = model.initial_state()
    t_end = times[-1]
    try:
        sol = solve_ivp(f, (0.0, t_end), y0, method=method, t_eval=times, events=delay,
                        rtol=rtol, atol=atol, **opts)
    except TimeLimit:
        wall = time.perf_counter() - start
        return None, {"status": "time limit", "wall_s": wall, "calls": calls[0]}
    wall = time.perf_counter() - start
    rows = [(float(t), model.interface_height(sol.y[:, i])) for i, t in enumerate(sol.t)]
    t_d = float(sol.t_events[0][0]) if sol.t_events and len(sol.t_events[0]) else None
    info = {
        "status": "ok" if sol.success else f"failed: {sol.message}",
        "wall_s": wall,
        "nfev": int(sol.nfev),
        "njev": int(sol.njev),
        "nlu": int(sol.nlu),
        "calls": calls[0],  # states f was evaluated at, finite-difference Jacobian included
        "T_d": t_d,
        "mass_error": float(abs(sol.y[:, -1].mean() - model.phi0)) if sol.y.size else None,
    }
    return rows, info


def label(method, jac, band, vectorized=False):
    return (f"{method}/{'band' + str(band) if jac == 'band' else 'dense'}"
            + ("/vectorized" if vectorized else ""))


def describe(method, jac, band, info, vectorized=False) -> str:
    if info["status"] == "time limit":
        return f"{label(method, jac, band, vectorized)}: > {info['wall_s']:.0f} s (stopped), {info['calls']} f states"
    return (f"{label(method, jac, band, vectorized)}: {info['status']}, wall {info['wall_s']:.2f} s, "
            f"nfev {info['nfev']}, njev {info['njev']}, nlu {info['nlu']}, "
            f"f states incl. Jacobian {info['calls']}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--method", default="BDF", choices=["BDF", "Radau", "LSODA"])
    ap.add_argument("--jac", default="band", choices=["band", "dense"])
    ap.add_argument("--band", type=int, default=None,
                    help="half-bandwidth of the Jacobian pattern (default: 100 for BDF/Radau, "
                         "40 for LSODA)")
    ap.add_argument("--cells", type=int, default=1000)
    ap.add_argument("--t-end", type=float, default=4.0)
    ap.add_argument("--times", default="0,0.5,1,2,4")
    ap.add_argument("--rtol", type=float, default=1e-8)
    ap.add_argument("--atol", type=float, default=1e-10)
    ap.add_argument("--phi0", type=float, default=Params.phi0)
    ap.add_argument("--u", type=float, default=Params.u)
    ap.add_argument("--time-limit", type=float, default=600.0, help="wall-time budget [s]")
    ap.add_argument("--out", default=None, help="CSV file for t,h at the output times")
    ap.add_argument("--vectorized", action="store_true",
                    help="BDF/Radau: evaluate the finite-difference Jacobian's columns in one call")
    ap.add_argument("--progress", type=float, default=None, help="print t every this many s")
    a = ap.parse_args(argv)
    if a.band is None:
        a.band = DEFAULT_BAND[a.method]
    model = Model(Params(cells=a.cells, phi0=a.phi0, u=a.u))
    times = output_plan(parse_times(a.times), a.t_end)
    rows, info = run(model, times, a.method, a.jac, a.band, a.rtol, a.atol, a.time_limit,
                     a.progress, a.vectorized)
    if rows is not None:
        report_th(a.out, rows, info["T_d"], "event root on the dense output")
    print(f"N = {a.cells}, rtol {a.rtol:g}, atol {a.atol:g}: " + describe(a.method, a.jac, a.band, info,
                                                                    a.vectorized))
    return 0 if rows is not None and info["status"] == "ok" else 1


if __name__ == "__main__":
    sys.exit(main())
