"""gelcollapse.run from Python against the command line, and its arrays, errors and threads."""

import _thread
import json
import subprocess
import threading
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

import gelcollapse as gc


def test_a_python_run_equals_the_cli_summary(cli, tmp_path):
    out = tmp_path / "run"
    subprocess.run(
        [str(cli), "run", "--cells", "200", "--t-end", "2", "--solver", "cvode", "--out", str(out),
         "--no-progress"],
        check=True, capture_output=True,
    )
    on_disk = json.loads((out / "summary.json").read_text())
    r = gc.run(gc.Case(cells=200), solver="cvode", t_end=2)
    for key in ("h_final", "T_d", "mass_error", "max_mass_error", "linear_speed"):
        a, b = r.summary["results"][key], on_disk["results"][key]
        assert abs(a - b) <= 1e-12 * max(1.0, abs(b)), (key, a, b)
    assert r.summary["params"] == on_disk["params"]
    assert r.summary["run"]["output_times"] == on_disk["run"]["output_times"]
    assert r.summary["solver"]["steps"] == on_disk["solver"]["steps"]
    assert r.h_final == on_disk["results"]["h_final"]
    assert r.T_d == on_disk["results"]["T_d"]


def test_arrays_have_the_documented_shapes_dtype_and_order():
    r = gc.run(gc.Case(cells=64), solver="explicit", t_end=0.5, times=[0, 0.25, 0.5])
    n = 64
    assert r.output_times.tolist() == [0.0, 0.25, 0.5]
    assert r.profiles.shape == (3, n) and r.z.shape == (n,)
    assert r.velocity.shape == (3, n + 1) and r.z_faces.shape == (n + 1,)
    assert r.t.shape == r.h.shape == r.h_scaled.shape and r.t.ndim == 1
    assert r.h_at_output_times.shape == (3,)
    for a in (r.t, r.h, r.h_scaled, r.output_times, r.h_at_output_times, r.z, r.z_faces, r.profiles, r.velocity):
        assert a.dtype == np.float64 and a.flags["C_CONTIGUOUS"]
    # Cell centres of a uniform grid over [0, 1] H; phi0 everywhere at t = 0; mass conserved.
    assert np.allclose(r.z, (np.arange(n) + 0.5) / n, rtol=0, atol=1e-15)
    assert np.all(r.profiles[0] == 0.25)
    assert abs(r.profiles[-1].mean() - 0.25) < 1e-13
    # h_scaled = (h - h_inf)/(1 - h_inf), h_inf = phi0/phi_m.
    h_inf = 0.25 / 0.7
    assert np.allclose(r.h_scaled, (r.h - h_inf) / (1 - h_inf), rtol=0, atol=1e-15)
    assert r.h[0] == 1.0 and r.h[-1] < 1.0


@pytest.mark.parametrize(
    "fields, names",
    [
        (dict(phi0=0.8), ["phi0"]),
        (dict(phi0=-1.0), ["phi0"]),
        (dict(u=0.0), ["u"]),
        (dict(phi_m=1.2), ["phi_m"]),
        (dict(cells=8), ["cells"]),
        (dict(height=-1.0), ["height"]),
        (dict(k0=float("nan")), ["k0"]),
        (dict(phi0=-1.0, u=0.0, cells=8), ["phi0", "u", "cells"]),
    ],
)
def test_a_bad_case_is_a_value_error_naming_every_field(fields, names):
    with pytest.raises(ValueError) as e:
        gc.Case(**fields)
    for n in names:
        assert f"`{n}`" in str(e.value)
    assert sorted(e.value.fields) == sorted(names)


@pytest.mark.parametrize(
    "kwargs, name",
    [
        (dict(rtol=2.0), "rtol"),
        (dict(t_end=-1.0), "t_end"),
        (dict(solver="explicit", cfl=1.5), "cfl"),
        (dict(solver="euler"), "solver"),
        (dict(times=[0.5, 9.0], t_end=1.0), "times"),
        (dict(transport="quadratic"), "transport"),
    ],
)
def test_bad_run_settings_are_value_errors_naming_the_field(kwargs, name):
    with pytest.raises(ValueError) as e:
        gc.run(gc.Case(cells=32), **kwargs)
    assert name in str(e.value)


@pytest.mark.parametrize(
    "call",
    [
        lambda: gc.run(gc.Case(cells=32), t_end=1e-300),
        lambda: gc.run(gc.Case(cells=32), solver="explicit", t_end=5e-324),
        lambda: gc.run(gc.Case(cells=32), t_end=1.0, times=[0.0, 1e-200, 0.5]),
        lambda: gc.converge(gc.Case(), cells=[32, 64, 128], t_end=1e-300),
        lambda: gc.sensitivity(gc.Case(cells=32), t_end=1e-300),
        lambda: gc.fit(gc.Case(cells=32), [0.0, 1e-200, 1.0, 2.0], [1.0, 0.99, 0.9, 0.8], free=["phi0"], units="natural"),
    ],
)
def test_times_the_solvers_cannot_step_to_are_value_errors(call):
    with pytest.raises(ValueError, match="the solvers cannot step below|smallest time the solvers step to"):
        call()


def test_wrong_types_and_unknown_fields_are_refused():
    with pytest.raises(ValueError, match="cells"):
        gc.Case(cells=100.5)
    with pytest.raises(ValueError, match="phi0"):
        gc.Case(phi0="a lot")
    with pytest.raises(TypeError):
        gc.Case(phi_0=0.3)
    with pytest.raises(TypeError):
        gc.Case().replace(phi_0=0.3)
    with pytest.raises(AttributeError):
        gc.Case().phi0 = 0.3
    c = gc.Case(phi0=0.3)
    assert c.phi0 == 0.3 and c.u == 30.0 and c.cells == 1000
    assert c.replace(u=10).u == 10.0 and c == gc.Case(phi0=0.3)


def test_a_solver_failure_raises_carrying_the_partial_result():
    with pytest.raises(gc.SolverError) as e:
        gc.run(gc.Case(cells=100), solver="ida", t_end=4, max_steps=50)
    err = e.value
    assert 0 < err.t_reached < 4
    assert err.result.t[-1] == pytest.approx(err.t_reached)
    assert err.result.summary["results"]["status"] == "failed"


def test_the_gil_is_released_while_a_run_solves():
    # A Python thread keeps counting while another thread's run solves: with the GIL held by the
    # solve, it could not run at all until the solve returned.
    done = threading.Event()

    def solve():
        gc.run(gc.Case(cells=400), solver="ida", t_end=2, rtol=1e-7)
        done.set()

    th = threading.Thread(target=solve)
    th.start()
    n = 0
    while not done.is_set():
        n += 1
    th.join()
    assert n > 100_000, n


def test_two_threads_running_at_once_give_the_sequential_results():
    # That the runs overlap (the GIL released) is checked without a clock by the test above.
    case = gc.Case(cells=400)
    kw = dict(solver="ida", t_end=2, rtol=1e-7)
    seq = [gc.run(case, **kw) for _ in range(2)]
    with ThreadPoolExecutor(max_workers=2) as pool:
        results = list(pool.map(lambda _: gc.run(case, **kw), range(2)))
    for a, b in zip(seq, results):
        assert np.array_equal(a.h, b.h) and np.array_equal(a.profiles, b.profiles)


def test_a_keyboard_interrupt_stops_a_long_run_and_the_next_run_works(python_sigint):
    timer = threading.Timer(0.5, _thread.interrupt_main)
    t0 = time.perf_counter()
    timer.start()
    with pytest.raises(KeyboardInterrupt):
        gc.run(gc.Case(cells=4000), solver="ida", t_end=1e4, rtol=1e-9)
    elapsed = time.perf_counter() - t0
    timer.join()
    # Uninterrupted, this run takes minutes; the interrupt stops it at its next step. The bound
    # is loose on purpose: it fails only if the interrupt waited for the run to end, never on a
    # slow or throttled machine.
    assert elapsed < 60.0, elapsed
    r = gc.run(gc.Case(cells=50), solver="cvode", t_end=0.5)
    assert r.summary["results"]["status"] == "completed"


def _rss_kb():
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    raise RuntimeError("no VmRSS")


def test_500_small_runs_do_not_grow_resident_memory():
    case = gc.Case(cells=32)
    for _ in range(50):
        gc.run(case, solver="cvode", t_end=0.2, times=[0.1, 0.2])
    before = _rss_kb()
    for _ in range(500):
        gc.run(case, solver="cvode", t_end=0.2, times=[0.1, 0.2])
    grown = _rss_kb() - before
    assert grown < 5 * 1024, f"resident memory grew by {grown} kB"


def test_to_pandas_where_pandas_is_installed():
    pd = pytest.importorskip("pandas")
    df = gc.run(gc.Case(cells=32), solver="cvode", t_end=0.2).to_pandas()
    assert list(df.columns) == ["t", "h", "h_scaled"] and isinstance(df, pd.DataFrame)


def test_the_material_grid_from_python_gives_its_own_cells_and_interface():
    r = gc.run(gc.Case(cells=400, grid="material"), solver="cvode", t_end=1, times=[0, 0.5, 1])
    assert r.summary["grid"]["kind"] == "material"
    assert r.material_faces.shape == (3, 401) and r.material_phi.shape == (3, 400)
    widths = np.diff(r.material_faces, axis=1)
    assert (widths > 0).all()
    # Colloid volume phi0 H in every state, to round-off.
    assert np.allclose((widths * r.material_phi).sum(axis=1), 0.25, rtol=0, atol=1e-13)
    # h(1) against the fixed-grid WENO5 continuum 0.801873 (docs/model.md).
    assert abs(r.h_at_output_times[2] - 0.801873) < 3e-5
    fixed = gc.run(gc.Case(cells=64), solver="cvode", t_end=0.1, times=[0, 0.1])
    assert fixed.material_faces is None and fixed.material_phi is None


def test_an_integral_float_is_a_whole_number_of_cells():
    assert gc.Case(cells=100.0).cells == 100
    assert gc.Case(cells=np.float64(64)).cells == 64
    for bad in (100.5, float("nan"), float("inf"), True):
        with pytest.raises(gc.CaseError, match="whole number"):
            gc.Case(cells=bad)


def test_the_module_namespace_shows_the_public_names_only():
    names = dir(gc)
    assert "run" in names and "Case" in names and "__version__" in names
    for private in ("Any", "Dict", "np", "json", "_native", "annotations"):
        assert private not in names, private
    assert set(names) == set(gc.__all__)


def test_unsorted_output_times_are_refused_naming_the_indices():
    with pytest.raises(gc.CaseError, match=r"times\[1\] = 0.5 does not come after times\[0\] = 1.0"):
        gc.run(gc.Case(cells=64), solver="cvode", t_end=1, times=[1, 0.5])
    with pytest.raises(gc.CaseError, match=r"times\[2\]"):
        gc.run(gc.Case(cells=64), solver="cvode", t_end=1, times=np.array([0.0, 0.5, 0.5]))
    r = gc.run(gc.Case(cells=64), solver="cvode", t_end=1, times=[0.0, 0.5, 1.0])
    assert r.output_times.tolist() == [0.0, 0.5, 1.0]


def test_run_and_the_cli_choose_the_same_default_grid(cli, tmp_path):
    # The default case on 1000 cells resolves the screening length on the material grid; the
    # explicit scheme and a weak gel (U = 0.01: zeta = 2e-5 H) run on the fixed grid.
    for case, solver, grid in [
        (gc.Case(), None, "material"),
        (gc.Case(), "explicit", "fixed"),
        (gc.Case(u=0.01), None, "fixed"),
        (gc.Case(grid="fixed"), None, "fixed"),
    ]:
        r = gc.run(case, solver=solver, t_end=0.1, times=[0, 0.1])
        assert r.summary["params"]["grid"] == grid, (case, solver)
        assert (r.material_faces is not None) == (grid == "material")
    out = tmp_path / "run"
    subprocess.run([str(cli), "run", "--t-end", "0.1", "--times", "0,0.1", "--out", str(out),
                    "--no-progress"], check=True, capture_output=True)
    on_disk = json.loads((out / "summary.json").read_text())
    r = gc.run(gc.Case(), t_end=0.1, times=[0, 0.1])
    assert r.summary["params"] == on_disk["params"]
    assert abs(r.h_final - on_disk["results"]["h_final"]) < 1e-12
