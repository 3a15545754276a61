#!/usr/bin/env python3
"""Numpy peer of gelcollapse's explicit solver (src/integrators/explicit.rs).

Forward Euler on the upwind finite-volume rates, phi(t+dt) = phi(t) + dt f(phi), the velocity
solved at every step; dt = cfl dz / max|v| over faces whose upwind cell holds colloids, shortened
to land exactly on the output times (a step that would end within 1e-9 dt of an output time lands
on it), subnormal phi flushed to 0, and a state outside 0 <= phi < phi_m rejected. T_d (the first
time the top cell's phi falls to phi0/2) is located by linear interpolation inside the step, which
is exact for forward Euler.

Usage: python3 explicit_numpy.py --cells 1000 --t-end 4 --times 0,0.5,1,2,4 --cfl 0.5 --out h.csv
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from model import MIN_POSITIVE, Model, Params, output_plan, parse_times, report_th  # noqa: E402


def integrate(model: Model, times, cfl: float = 0.5, dt_fixed: float | None = None,
              max_steps: int = 100_000_000):
    """Runs the scheme through the sorted output times; returns (rows, stats).

    rows: [(t, h)] at each output time; stats: steps, T_d, wall_s (loop only), phi at the end.
    """
    phi = model.initial_state()
    v = model.velocity(phi)
    rate = model.rate_from_velocity(phi, v)
    t = 0.0
    steps = 0
    rows = []
    t_d = 0.0 if model.delay_indicator(phi) <= 0.0 else None
    start = time.perf_counter()
    for t_out in times:
        if t_out <= t:
            if t_out == t:
                rows.append((t, model.interface_height(phi)))
            continue
        while t < t_out:
            if steps >= max_steps:
                raise RuntimeError(f"step budget {max_steps} exhausted at t = {t}")
            if dt_fixed is not None:
                dt = dt_fixed
            else:
                speed = model.max_carrying_speed(phi, v)
                dt = cfl * model.dz / speed if speed > 0.0 else t_out - t
            landing = t + dt * (1.0 + 1e-9) >= t_out
            if landing:
                dt = t_out - t
            nxt = phi + dt * rate
            nxt[(nxt > 0.0) & (nxt < MIN_POSITIVE)] = 0.0
            if not np.all(np.isfinite(nxt)) or nxt.min() < 0.0 or nxt.max() >= model.phi_m:
                raise FloatingPointError(f"inadmissible state at t = {t}, step {steps + 1}, dt = {dt}")
            if t_d is None:
                before = model.delay_indicator(phi)
                after = model.delay_indicator(nxt)
                if after <= 0.0:
                    t_d = t + dt * before / (before - after)
            phi = nxt
            t = t_out if landing else t + dt
            steps += 1
            v = model.velocity(phi)
            rate = model.rate_from_velocity(phi, v)
        rows.append((t, model.interface_height(phi)))
    wall = time.perf_counter() - start
    return rows, {"steps": steps, "T_d": t_d, "wall_s": wall, "phi": phi}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cells", type=int, default=1000)
    ap.add_argument("--t-end", type=float, default=4.0)
    ap.add_argument("--times", default="0,0.5,1,2,4")
    ap.add_argument("--cfl", type=float, default=0.5)
    ap.add_argument("--dt", type=float, default=None, help="fixed step [t_s] (overrides --cfl)")
    ap.add_argument("--phi0", type=float, default=Params.phi0)
    ap.add_argument("--u", type=float, default=Params.u)
    ap.add_argument("--out", default=None, help="CSV file for t,h at the output times")
    a = ap.parse_args(argv)
    if not 0.0 < a.cfl <= 1.0:
        ap.error("--cfl must be in (0, 1]")
    model = Model(Params(cells=a.cells, phi0=a.phi0, u=a.u))
    times = output_plan(parse_times(a.times), a.t_end)
    rows, st = integrate(model, times, cfl=a.cfl, dt_fixed=a.dt)
    report_th(a.out, rows, st["T_d"], "linear interpolation inside the step")
    mass_err = abs(st["phi"].mean() - model.phi0)
    us = st["wall_s"] / max(st["steps"], 1) * 1e6
    print(f"N = {a.cells}: steps = {st['steps']}, wall = {st['wall_s']:.3f} s, "
          f"{us:.2f} us/step, mass error {mass_err:.2e}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
