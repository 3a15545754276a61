"""gelcollapse.fit and gelcollapse.sensitivity from Python against the command line: the same
numbers from arrays as from files, the truth recovered within its error bars, errors naming the
culprit, and Ctrl-C."""

import _thread
import csv
import json
import re
import subprocess
import threading
import time

import numpy as np
import pytest

import gelcollapse as gc

# Small grids, as the Rust tests of fit use (tests/fit.rs: 240 cells resolve the default case's
# screening length); the truth is the default case.
CELLS = 240
SIGMA = 1e-3  # noise of the synthetic data [H]
TRUTH = {"phi0": 0.25, "phi_m": 0.7}


@pytest.fixture(scope="module")
def synthetic():
    """h(t) of the default case at 30 times to 4 t_s (CVODE, rtol 1e-9) plus seeded noise."""
    times = np.linspace(0.2, 4.0, 30)
    r = gc.run(gc.Case(cells=CELLS), solver="cvode", rtol=1e-9, atol=1e-12, t_end=4.0, times=times)
    rng = np.random.default_rng(7)
    h = np.minimum(r.h_at_output_times + SIGMA * rng.standard_normal(times.size), 1.0)
    return times, h


def _start():
    return gc.Case(cells=CELLS, phi0=0.23, phi_m=0.72)


def test_a_fit_from_arrays_equals_the_cli_fit_of_the_same_data_and_finds_the_truth(cli, tmp_path, synthetic):
    t, h = synthetic
    data = tmp_path / "h.csv"
    with open(data, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["t", "h", "sigma"])
        w.writerows((repr(float(a)), repr(float(b)), repr(SIGMA)) for a, b in zip(t, h))
    out = tmp_path / "fit"
    proc = subprocess.run(
        [str(cli), "fit", "--data", str(data), "--data-units", "natural", "--free", "phi0,phi_m,ell",
         "--cells", str(CELLS), "--phi0", "0.23", "--phi-m", "0.72", "--out", str(out)],
        check=True, capture_output=True, text=True,
    )
    on_disk = json.loads((out / "fit.json").read_text())
    f = gc.fit(_start(), t, h, free=["phi0", "phi_m", "ell"], sigma=np.full(t.size, SIGMA), units="natural")
    assert [p["name"] for p in on_disk["parameters"]] == list(f.values)
    for p in on_disk["parameters"]:
        assert abs(f.values[p["name"]] - p["value"]) <= 1e-12 * abs(p["value"]), p
        assert abs(f.standard_errors[p["name"]] - p["standard_error"]) <= 1e-9 * p["standard_error"], p
    assert f.chi2_per_dof == pytest.approx(on_disk["chi2_per_dof"], rel=1e-10)
    assert f.summary["params"] == on_disk["params"]
    # The model's grid error against the reference continuum, as the CLI reports it.
    assert f.grid_error["method"] == on_disk["grid_error"]["method"] == "continuum"
    assert f.grid_error["cells"] == on_disk["grid_error"]["cells"]
    assert f.grid_error["max_error_h"] == pytest.approx(on_disk["grid_error"]["max_error_h"], rel=1e-9)
    # Every warning the CLI prints is in both outputs, the grid error's among them (upwind on 240
    # cells: its error is many times the noise).
    assert f.warnings == on_disk["warnings"]
    assert sum("carry a grid bias" in w for w in f.warnings) == 1, f.warnings
    # The physics: the truth lies within 3 reported standard errors, and chi^2/dof is near 1.
    for name, truth in TRUTH.items():
        assert abs(f.values[name] - truth) <= 3 * f.standard_errors[name], (name, f.values[name], truth)
    assert 0.5 < f.chi2_per_dof < 2.0
    np.testing.assert_allclose(f.residual, f.h - f.h_model, rtol=0, atol=1e-15)
    assert f.correlation.shape == (3, 3)
    # The correlation with its names; integer indexing and np.asarray as on the former ndarray.
    corr = f.correlation
    assert corr.names == ["phi0", "phi_m", "ell"]
    assert corr["phi0", "phi_m"] == corr.matrix[0, 1] == corr[0, 1] == on_disk["correlation"][0][1]
    assert corr["phi_m"]["ell"] == corr.matrix[1, 2]
    np.testing.assert_array_equal(np.asarray(corr), np.asarray(on_disk["correlation"]))
    strongest = corr.pairs()[0]
    assert strongest[:2] == ("phi0", "phi_m") and strongest[2] > 0.9, corr.pairs()
    assert [tuple(c["parameters"]) for c in on_disk["correlations"]] == [p[:2] for p in corr.pairs()]
    # lmfit's information criteria: m ln(chi^2/m) + 2k and + k ln m.
    m, k = t.size, 3
    assert f.aic == pytest.approx(m * np.log(f.chi2 / m) + 2 * k, rel=1e-12)
    assert f.bic == pytest.approx(m * np.log(f.chi2 / m) + k * np.log(m), rel=1e-12)
    # The report: what the CLI prints (its first line holds the wall time), and the warnings.
    report = f.report()
    for piece in ("[[Fit Statistics]]", "chi^2/dof", f"AIC                = {f.aic:.3f}",
                  f"BIC                = {f.bic:.3f}", "[[Variables]]", "[[Correlations]]",
                  f"C(phi0, phi_m)     = {corr['phi0', 'phi_m']:+.4f}", "[[Warnings]]",
                  "carry a grid bias"):
        assert piece in report, (piece, report)
    for name, v in f.values.items():
        line = re.search(rf"^    {name} +=  *(\S+) \+- (\S+)( H)? \((\S+)%\)", report, re.M)
        assert line, (name, report)
        assert float(line[1]) == pytest.approx(v, rel=1e-6)
        assert float(line[2]) == pytest.approx(f.standard_errors[name], rel=1e-2)
        assert float(line[4]) == pytest.approx(100 * f.relative_standard_errors[name], abs=0.006)
    body = report.split("\n", 1)[1].split("[[Warnings]]")[0]
    assert body in proc.stdout, (body, proc.stdout)
    # The best fit as a Case runs again and lands on the fitted curve.
    again = gc.run(f.case, solver="cvode", rtol=1e-9, atol=1e-12, t_end=4.0, times=t)
    assert np.max(np.abs(again.h_at_output_times - f.h_model)) < 1e-4


@pytest.mark.parametrize(
    "kwargs, culprit",
    [
        (dict(free=["u", "k0"]), "ell"),
        (dict(free=["phi0"], fixed={"phi0": 0.2}), "both free and fixed"),
        (dict(free=["phi0"], units="furlongs"), "units"),
        (dict(free=["bogus"]), "bogus"),
        (dict(free=["phi0"], rtol=2.0), "rtol"),
    ],
)
def test_bad_fit_requests_are_case_errors_naming_the_culprit(kwargs, culprit):
    with pytest.raises(gc.CaseError, match=culprit):
        gc.fit(_start(), [0.5, 1.0, 1.5], [0.9, 0.8, 0.7], **{"units": "natural", **kwargs})


def test_bad_data_arrays_name_the_element():
    # Arrays have indices: element 2 is "index 2", never the line of the file the CLI would read.
    with pytest.raises(gc.CaseError, match=r"\(the arrays given to fit\(\)\) index 2: h = NaN is not a finite number") as e:
        gc.fit(_start(), [0.5, 1.0, 1.5], [0.9, 0.8, float("nan")], free=["phi0"], units="natural")
    assert "line" not in str(e.value)
    with pytest.raises(gc.CaseError, match=r"index 2: t = 0.7 t_s is not after t = 1 t_s of index 1") as e:
        gc.fit(_start(), [0.5, 1.0, 0.7], [0.9, 0.8, 0.7], free=["phi0"], units="natural")
    assert "line" not in str(e.value)
    with pytest.raises(gc.CaseError, match="1-D"):
        gc.fit(_start(), [[0.5, 1.0], [1.5, 2.0]], [0.9, 0.8, 0.7, 0.6], free=["phi0"], units="natural")
    with pytest.raises(gc.CaseError, match="`ell`"):
        gc.fit(_start(), [0.5, 1.0, 1.5], [0.9, 0.8, 0.7], free=["phi0"], fixed={"ell": "abc"}, units="natural")
    with pytest.raises(gc.CaseError, match="one length"):
        gc.fit(_start(), [0.5, 1.0], [0.9, 0.8, 0.7], free=["phi0"], units="natural")


def test_sensitivities_equal_the_cli_csv_and_central_differences(cli, tmp_path):
    out = tmp_path / "sens"
    subprocess.run(
        [str(cli), "sensitivity", "--cells", "120", "--t-end", "1", "--times", "0.25:1:4", "--out", str(out)],
        check=True, capture_output=True,
    )
    with open(out / "sensitivity.csv") as f:
        rows = list(csv.DictReader(f))
    s = gc.sensitivity(gc.Case(cells=120), t_end=1, times=[0.25, 0.5, 0.75, 1.0])
    assert s.parameters == ["phi0", "phi_m", "ell"]
    assert s.scaled_sensitivity.shape == (4, 3)
    for i, row in enumerate(rows):
        assert float(row["t"]) == pytest.approx(s.t[i], rel=1e-12)
        for j, p in enumerate(s.parameters):
            assert float(row[f"{p}_dh_d{p}"]) == pytest.approx(s.scaled_sensitivity[i, j], rel=1e-9, abs=1e-14)
    on_disk = json.loads((out / "sensitivity.json").read_text())
    np.testing.assert_allclose(s.singular_values, on_disk["identifiability"]["singular_values"], rtol=1e-9)
    # Column 0 is phi0's: p dh/dp against central differences of two runs, 0.1% apart.
    d = 1e-3 * 0.25
    plus, minus = (
        gc.run(gc.Case(cells=120, phi0=0.25 + sgn * d), solver="cvode", rtol=1e-10, atol=1e-13,
               t_end=1, times=s.t).h_at_output_times
        for sgn in (1, -1)
    )
    fd = 0.25 * (plus - minus) / (2 * d)
    np.testing.assert_allclose(s.scaled_sensitivity[1:, 0], fd[1:], rtol=2e-3)


def test_a_keyboard_interrupt_stops_a_fit_and_the_next_call_works(synthetic, python_sigint):
    t, h = synthetic
    timer = threading.Timer(0.5, _thread.interrupt_main)
    t0 = time.perf_counter()
    timer.start()
    with pytest.raises(KeyboardInterrupt):
        gc.fit(_start().replace(cells=2000), t, h, free=["phi0", "phi_m", "ell"], units="natural")
    elapsed = time.perf_counter() - t0
    timer.join()
    # It stops at the next output time of the model run under way (30 in 4 t_s); uninterrupted,
    # the fit takes minutes. The bound fails only if the interrupt waited for the fit to end,
    # never on a slow or throttled machine.
    assert elapsed < 60.0, elapsed
    s = gc.sensitivity(gc.Case(cells=50), t_end=0.5, times=[0.25, 0.5])
    assert s.scaled_sensitivity.shape == (2, 3)


def test_rate_is_the_velocity_and_the_time_derivative_the_solvers_integrate(cli, tmp_path):
    out = tmp_path / "v"
    subprocess.run([str(cli), "velocity", "--cells", "200", "--out", str(out)], check=True, capture_output=True)
    with open(out / "velocity_t0.csv") as f:
        rows = list(csv.DictReader(f))
    case = gc.Case(cells=200)
    v, dphi = gc.rate(case, np.full(200, case.phi0))
    assert v.shape == (201,) and dphi.shape == (200,)
    # (velocity_t0.csv holds 11 significant digits)
    np.testing.assert_allclose(v, [float(r["v_c"]) for r in rows], rtol=1e-10, atol=1e-15)
    # Against the exact t = 0 velocity (paper eq. v_c_init): the discretisation error only.
    v_exact = np.array([float(r["v_exact"]) for r in rows])
    assert np.max(np.abs(v - v_exact)) < 1e-2 * np.max(np.abs(v_exact))
    # Mid-collapse: the velocity a run recorded, and d(phi)/dt against central differences of
    # its profiles 2e-3 t_s apart; the column's colloid volume is conserved to round-off.
    case = gc.Case(cells=100, transport="muscl")
    dt = 1e-3
    r = gc.run(case, solver="cvode", rtol=1e-11, atol=1e-14, t_end=0.5 + dt, times=[0.5 - dt, 0.5, 0.5 + dt])
    v, dphi = gc.rate(case, r.profiles[1])
    np.testing.assert_allclose(v, r.velocity[1], rtol=1e-9, atol=1e-12)
    fd = (r.profiles[2] - r.profiles[0]) / (2 * dt)
    assert np.max(np.abs(dphi - fd)) < 1e-3 * np.max(np.abs(dphi)), np.max(np.abs(dphi - fd))
    assert abs(dphi.sum()) <= 1e-13 * np.abs(dphi).sum()
    with pytest.raises(gc.CaseError, match="cell 3"):
        gc.rate(case, np.where(np.arange(100) == 3, 0.75, 0.25))
    with pytest.raises(gc.CaseError, match="cells"):
        gc.rate(case, np.full(99, 0.25))
