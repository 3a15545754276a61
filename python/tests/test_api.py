"""The public API as a newcomer meets it: every public function called with only its required
arguments (on cheap cases), pathlib.Path wherever a folder is taken, docstrings everywhere, and
one name per quantity (the JSON outputs' names, with the old spellings warning)."""

import inspect
import pathlib
import warnings

import numpy as np
import pytest

import gelcollapse as gc

# A case cheap enough for every command's defaults: 64 cells run in milliseconds.
CHEAP = dict(cells=64)


def _required_calls():
    """Per public function, the arguments it requires (and nothing else)."""
    case = gc.Case(**CHEAP)
    t, h = [0.5, 1.0, 2.0, 3.0], [0.95, 0.85, 0.7, 0.6]
    return {
        "run": dict(case=case),
        "sweep": dict(case=case, axes={"u": [20, 30]}),
        "converge": dict(case=case),
        "validate": dict(case=case),
        "compare": dict(case=case, t=t, h=h),
        "sensitivity": dict(case=case),
        # fit's data are SI by default: t in s (t_s = H / v_s = 5000 s), h in m (H = 0.05 m).
        "fit": dict(case=case, t=[5000 * x for x in t], h=[0.05 * x for x in h], free=["phi0"]),
        "reference": dict(case=case, tol=2e-2),
        "rate": dict(case=case, phi=np.full(64, 0.25)),
    }


def _public_functions():
    return {n: getattr(gc, n) for n in gc.__all__ if inspect.isfunction(getattr(gc, n))}


def test_the_required_arguments_of_every_public_function_are_listed_here():
    calls = _required_calls()
    assert sorted(calls) == sorted(_public_functions())
    for name, f in _public_functions().items():
        required = [p.name for p in inspect.signature(f).parameters.values()
                    if p.default is inspect.Parameter.empty]
        assert sorted(required) == sorted(calls[name]), name


@pytest.mark.parametrize("name", sorted(_required_calls()))
def test_every_public_function_works_with_only_its_required_arguments(name, tmp_path, monkeypatch):
    # Commands with a cache write it into the default folder: keep it in the test's own.
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    monkeypatch.setenv("HOME", str(tmp_path))
    with warnings.catch_warnings():
        warnings.simplefilter("error", DeprecationWarning)
        out = getattr(gc, name)(**_required_calls()[name])
    assert out is not None
    assert gc.Case() == gc.Case(phi0=0.25)


@pytest.mark.parametrize("name", ["compare", "reference"])
def test_a_cache_folder_may_be_a_pathlib_path(name, tmp_path):
    folder = tmp_path / "cache"
    folder.mkdir()
    calls = _required_calls()[name]
    if name == "compare":
        calls["reference_cells"] = [64, 96, 128]
    getattr(gc, name)(**calls, cache=folder)
    assert any(folder.iterdir()), f"{name} wrote nothing into {folder}"


def test_every_public_name_has_a_docstring():
    missing = []
    for name in gc.__all__:
        obj = getattr(gc, name)
        if name.startswith("__"):
            continue
        if not (obj.__doc__ or "").strip():
            missing.append(name)
        if inspect.isclass(obj):
            for attr, member in vars(obj).items():
                if attr.startswith("_"):
                    continue
                if isinstance(member, (property, staticmethod, classmethod)) or inspect.isfunction(member):
                    doc = member.__doc__ if not isinstance(member, (staticmethod, classmethod)) else member.__func__.__doc__
                    if not (doc or "").strip():
                        missing.append(f"{name}.{attr}")
    assert not missing, missing


def test_a_result_uses_the_names_of_summary_json_and_the_old_names_warn():
    r = gc.run(gc.Case(**CHEAP), t_end=1.0, times=[0.5, 1.0])
    results = r.summary["results"]
    assert r.T_d == results["T_d"] and r.T_d is not None
    assert r.output_times.tolist() == r.summary["run"]["output_times"] == [0.5, 1.0]
    assert r.h_at_output_times.tolist() == results["h_at_output_times"]
    for old, new in (("delay_time", "T_d"), ("times", "output_times"), ("h_times", "h_at_output_times")):
        with pytest.warns(DeprecationWarning, match=f"use `Result.{new}`"):
            value = getattr(r, old)
        assert np.array_equal(value, getattr(r, new)), old
    s = gc.sensitivity(gc.Case(**CHEAP), t_end=1.0, times=[0.5, 1.0])
    assert "scaled_sensitivity" in s.summary
    with pytest.warns(DeprecationWarning, match="scaled_sensitivity"):
        assert np.array_equal(s.scaled, s.scaled_sensitivity)
