#!/usr/bin/env python3
"""A student's explicit solver of the gel-collapse model, judged by gelcollapse.compare.

Ten lines of numpy (`solve` below) implement the paper's scheme: the colloid velocity on the
cell faces from the tridiagonal stress balance (docs/model.md, "The semi-discrete system"), upwind
fluxes, forward Euler with dt = cfl dz / max|v|. It is run at two CFL numbers and each result is
held against gelcollapse's converged reference of the same case: against the continuum (the
Richardson-extrapolated h with its error bar) and against IDA on the solver's own grid (its time
error alone). Writes docs/python-compare.png (needs matplotlib) and prints the errors.

Run: python/.venv/bin/python examples/python/explicit_upwind.py   (after `make python`)
"""

import pathlib
import sys

import numpy as np

import gelcollapse as gc


def solve(phi0, u, phi_m, z_max, k0, height, l_r, cells, times, cfl):
    """phi at `times` [t_s] on `cells` cells: the paper's explicit upwind scheme, natural units."""
    n, dz, b = cells, 1.0 / cells, 9 * z_max * u * -np.expm1(-u) * (l_r / height) ** 2
    darcy = lambda p: (1 - p) * (1 - p / phi_m) ** 3 / k0**2  # A(phi), docs/model.md
    lam = lambda p: p * b / ((np.sqrt(p) + 0.1 * (1 - p / phi_m) ** 1.5) ** 2 * (1 - p / phi_m))

    def velocity(phi):  # faces 1..N-1; v = 0 on the walls
        phi = np.where(phi > 1e-300, phi, 0.0)  # emptied cells: no subnormal 2A/(phi + phi)
        tot = phi[:-1] + phi[1:]
        a = darcy(tot / 2)
        w = np.divide(2 * a, tot, out=np.zeros_like(tot), where=tot > 0)
        lo, up = w * phi[:-1] * lam(phi[:-1]) / dz**2, w * phi[1:] * lam(phi[1:]) / dz**2
        m = np.diag(1 + lo + up) - np.diag(up[:-1], 1) - np.diag(lo[1:], -1)
        return np.linalg.solve(m, -(k0**2) * a)

    phi, t, out = np.full(n, phi0), 0.0, []
    for t_out in times:
        while t < t_out:
            v = velocity(phi)
            upwind = np.where(v < 0, phi[1:], phi[:-1])
            dt = min(cfl * dz / np.abs(v)[upwind > 0].max(), t_out - t)
            flux = np.concatenate(([0.0], v * upwind, [0.0]))
            phi, t = phi - dt * np.diff(flux) / dz, t + dt
        out.append(phi.copy())
    return np.array(out)


def interface(phi, phi0):
    """h [H]: the highest crossing of phi0/2 between cell centres (docs/model.md, "Observables")."""
    n, level = phi.size, phi0 / 2
    if phi[-1] > level:
        return 1.0
    k = np.flatnonzero(phi[:-1] > level)[-1]
    return (k + 0.5 + (phi[k] - level) / (phi[k] - phi[k + 1])) / n


def main():
    case = gc.Case(cells=200)
    p = case.to_dict()
    times = np.linspace(0.0, 2.0, 41)
    reference_cells = [500, 1000, 2000, 4000]  # compare's default, MUSCL: cached after one run
    rows = []
    for cfl in (0.9, 0.2):
        phi = solve(p["phi0"], p["u"], p["phi_m"], p["z_max"], p["k0"], p["height"], p["l_r"],
                    p["cells"], times, cfl)
        h = np.array([interface(x, p["phi0"]) for x in phi])
        c = gc.compare(case, t=times, h=h, profiles=phi, times=times,
                       reference_cells=reference_cells)["comparison"]
        k, same = c["continuum"], c["same_grid"]["errors"]
        print(f"CFL {cfl}: against the continuum max |h - h_ref| = {k['max_abs_h']:.3e} H "
              f"(reference bar up to {k['max_bar']:.1e} H, {k['not_judged']} of {c['compared']} "
              f"rows within it); against IDA on the same {p['cells']} cells (time error only) "
              f"max |h - h_ref| = {same['max_h']:.3e} H, max L1(phi) = {same['max_phi_l1']:.3e} H")
        rows.append((cfl, k))
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("matplotlib is not installed: no plot", file=sys.stderr)
        return
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(7, 7), sharex=True)
    k0 = rows[0][1]["h"]
    t = [q["t"] for q in k0]
    top.plot(t, [q["h_ref"] for q in k0], "k-", label="converged reference (extrapolated)")
    for (cfl, k), style in zip(rows, ("C3o--", "C0s:")):
        top.plot(t, [q["h"] for q in k["h"]], style, ms=3, label=f"numpy explicit, CFL {cfl}")
        bottom.plot(t, [q["error"] for q in k["h"]], style, ms=3, label=f"CFL {cfl}")
    bar = np.array([q["bar"] for q in k0])
    bottom.fill_between(t, -bar, bar, color="0.8", label="reference error bar (GCI)")
    top.set_ylabel("h / H")
    top.legend()
    bottom.set_xlabel("t / t_s")
    bottom.set_ylabel("h - h_ref  [H]")
    bottom.legend()
    fig.suptitle(f"A 200-cell explicit upwind solver against gelcollapse's reference "
                 f"(N = {reference_cells})", fontsize=10)
    out = pathlib.Path(__file__).resolve().parents[2] / "docs" / "python-compare.png"
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    print(f"plot: {out}")


if __name__ == "__main__":
    main()
