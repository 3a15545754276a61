"""gelcollapse.sweep: the cases of a grid in parallel with the GIL released, each as run() runs it,
in a table with a column per parameter and observable."""

import sys
import threading

import numpy as np
import pytest

import gelcollapse as gc

CASE = gc.Case(cells=200)
SETTINGS = dict(solver="cvode", t_end=1.0, times=[0.25, 0.5, 1.0])


def test_a_sweep_equals_serial_runs_case_by_case_first_axis_outermost():
    axes = {"u": [10.0, 30.0], "phi0": [0.2, 0.25]}
    table = gc.sweep(CASE, axes, jobs=2, **SETTINGS)
    assert len(table) == 4 and table.jobs == 2 and table.parameters == ["u", "phi0"]
    assert table["case"].tolist() == [0, 1, 2, 3]
    assert table["u"].tolist() == [10.0, 10.0, 30.0, 30.0]
    assert table["phi0"].tolist() == [0.2, 0.25, 0.2, 0.25]
    assert table["cells"].dtype == np.int64 and table["T_d"].dtype == np.float64
    assert table["status"].tolist() == ["completed"] * 4
    assert table.output_times.tolist() == [0.25, 0.5, 1.0]
    for i, (u, phi0) in enumerate(zip(table["u"], table["phi0"])):
        r = gc.run(CASE.replace(u=u, phi0=phi0), **SETTINGS)
        assert table["T_d"][i] == r.T_d
        assert table["h_final"][i] == r.h_final
        assert table["steps"][i] == r.summary["solver"]["steps"]
        assert table["grid"][i] == r.summary["params"]["grid"]
        assert np.array_equal(table.h_at_output_times[i], r.h_at_output_times)
        assert table.summaries[i]["params"] == r.summary["params"]
    # The physics: a stronger gel (larger U) waits longer before it falls.
    assert table["T_d"][2] > table["T_d"][0]


def test_the_gil_is_released_while_a_sweep_runs():
    # A Python thread keeps counting while another thread's sweep solves: with the GIL held it
    # could not run at all until the sweep returned.
    done = threading.Event()
    out = {}

    def work():
        try:
            out["table"] = gc.sweep(gc.Case(cells=400), {"u": [10.0, 20.0, 30.0, 40.0]}, jobs=2,
                                    solver="ida", t_end=2.0, rtol=1e-7)
        finally:
            done.set()

    th = threading.Thread(target=work)
    th.start()
    n = 0
    while not done.is_set():
        n += 1
    th.join()
    assert len(out["table"]) == 4
    assert n > 100_000, n


def test_bad_axes_and_bad_cases_are_case_errors_naming_them():
    with pytest.raises(gc.CaseError, match="invalid sweep axis `phi_zero`: must be one of phi0"):
        gc.sweep(CASE, {"phi_zero": [0.1, 0.2]})
    with pytest.raises(gc.CaseError, match=r"case 1: invalid `phi0` = 0.9"):
        gc.sweep(CASE, {"phi0": [0.2, 0.9]}, t_end=0.1)
    with pytest.raises(gc.CaseError, match="whole number"):
        gc.sweep(CASE, {"cells": [100, 150.5]}, t_end=0.1)
    with pytest.raises(TypeError, match="mapping"):
        gc.sweep(CASE, [("u", [1, 2])])


def test_to_pandas_needs_pandas_and_says_so(monkeypatch):
    table = gc.sweep(CASE, {"u": [20.0, 30.0]}, t_end=0.2)
    assert set(table.to_dict()) == set(table.columns)
    monkeypatch.setitem(sys.modules, "pandas", None)
    with pytest.raises(ImportError, match="SweepTable.to_pandas needs pandas"):
        table.to_pandas()


def test_to_pandas_where_pandas_is_installed():
    pd = pytest.importorskip("pandas")
    table = gc.sweep(CASE, {"u": [20.0, 30.0]}, t_end=0.2)
    df = table.to_pandas()
    assert isinstance(df, pd.DataFrame) and list(df.columns) == table.columns and len(df) == 2
    assert df["u"].tolist() == [20.0, 30.0]
