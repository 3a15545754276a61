#!/usr/bin/env python3
"""Fitting the model to a measured interface height from Python, with error bars.

The "measurement" is synthetic, so that the answer is known: h(t) of a gel with phi0 = 0.25 and
phi_m = 0.7 (the default case), sampled at 40 times over the collapse in seconds and metres, as a
time-lapse camera would give it, with 0.05 mm of Gaussian noise. `gelcollapse.fit` then frees
phi0, phi_m and ell from a start 8% and 3% off, and reports values, standard errors and their
correlation; `gelcollapse.sensitivity` says beforehand which of them such data can determine.
Prints a table, writes docs/python-fit.png (needs matplotlib).

Run: python/.venv/bin/python examples/python/fit_measured.py   (after `make python`)
"""

import pathlib
import sys

import numpy as np

import gelcollapse as gc

CELLS = 400  # > 228 cells resolve the default case's screening length (docs/fitting.md)
NOISE_M = 5e-5  # [m]: 1e-3 H of a 5 cm sample


def main() -> None:
    truth = gc.Case(cells=CELLS)
    t_s = truth.height / truth.stokes_speed  # the Stokes time H / v_s [s]
    times = np.linspace(0.1, 4.0, 40)  # [t_s]
    exact = gc.run(truth, solver="cvode", rtol=1e-9, atol=1e-12, t_end=4.0, times=times).h_at_output_times
    rng = np.random.default_rng(2026)
    h_m = np.minimum(exact * truth.height + NOISE_M * rng.standard_normal(times.size), truth.height)
    t_sec = times * t_s

    # Which parameters can 40 points of this noise determine, to 4 t_s?
    s = gc.sensitivity(truth, t_end=4.0, times=times, sigma=NOISE_M / truth.height)
    print("relative standard errors expected from the sensitivities:")
    for name, e in s.relative_standard_errors.items():
        print(f"  {name:6} {'not determined' if e is None else f'{100 * e:.2f} %'}")

    start = truth.replace(phi0=0.23, phi_m=0.72)
    f = gc.fit(start, t_sec, h_m, sigma=np.full(times.size, NOISE_M), free=["phi0", "phi_m", "ell"])
    # ell^2 = 9 z_max U (1 - e^-U) (l_R/H)^2 / k0^2 [H^2] (docs/model.md): the truth's stress length.
    c = truth
    ell_truth = np.sqrt(9 * c.z_max * c.u * -np.expm1(-c.u) * (c.l_r / c.height) ** 2) / c.k0
    print(f"\nfit ({f.summary['optimiser']['iterations']} iterations, chi2/dof = {f.chi2_per_dof:.3f}):")
    print(f"  {'name':6} {'truth':>10} {'fitted':>10} {'std err':>9} {'(fit - truth)/se':>17}")
    for name, want in (("phi0", 0.25), ("phi_m", 0.7), ("ell", ell_truth)):
        v, e = f.values[name], f.standard_errors[name]
        print(f"  {name:6} {want:10.5f} {v:10.5f} {e:9.2e} {(v - want) / e:17.2f}")
    print(f"  correlation(phi0, phi_m) = {f.correlation['phi0', 'phi_m']:+.4f}")
    g = f.grid_error
    print(f"  grid error of the model: GCI of h up to {g['max_gci_h']:.2e} H on {g['cells']} cells"
          f" = {g['ratio_to_sigma']:.1f} sigma (the data here come from the same grid; real data"
          " would see this bias)")
    for w in f.warnings:
        print("  warning:", w)
    print("\nthe whole report (Fit.report(), as `gelcollapse fit` prints it):")
    print(f.report())

    try:
        import matplotlib
    except ImportError:
        print("matplotlib is not installed: no plot", file=sys.stderr)
        return
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (top, bottom) = plt.subplots(2, 1, figsize=(7, 6), sharex=True, height_ratios=[3, 1])
    top.errorbar(t_sec / 3600, h_m * 100, yerr=NOISE_M * 100, fmt="o", ms=3, label="measured h (synthetic)")
    top.plot(f.t * t_s / 3600, f.h_model * truth.height * 100, label="best fit")
    top.set_ylabel("h / cm")
    top.legend()
    top.set_title("gelcollapse.fit: phi0, phi_m and ell from h(t)")
    bottom.axhline(0, color="grey", lw=0.8)
    bottom.plot(f.t * t_s / 3600, f.residual / f.sigma, "o", ms=3)
    bottom.set_xlabel("t / h")
    bottom.set_ylabel("residual / sigma")
    out = pathlib.Path(__file__).resolve().parents[2] / "docs" / "python-fit.png"
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    print("wrote", out)


if __name__ == "__main__":
    main()
