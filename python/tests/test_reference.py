"""gelcollapse.reference: the command's answer from Python, its cache shared, bad input refused."""

import pathlib

import pytest

import gelcollapse as gc


def test_a_reference_from_python_matches_the_continuum_and_reuses_its_cache(tmp_path):
    cache = tmp_path / "cache"
    r = gc.reference(gc.Case(), tol=1e-4, times=[1, 2], observables="h", cache=cache)
    assert r["status"] == "converged"
    values = {v["t"]: v for v in r["values"]}
    # The fixed grid's WENO5 continuum (docs/transport.md), uncertain by about 3e-6 H.
    for t, truth in [(1.0, 0.801873), (2.0, 0.603711)]:
        v = values[t]
        assert v["status"] == "converged" and v["unit"] == "H"
        assert 0 < v["bar"] <= 1e-4
        assert abs(v["value"] - truth) <= v["bar"] + 3e-6, v
    again = gc.reference(gc.Case(), tol=1e-4, times=[1, 2], observables="h", cache=str(cache))
    assert all(g["cached"] for g in again["grids"])
    assert again["values"] == r["values"]


@pytest.mark.parametrize(
    "kwargs, name",
    [
        ({"tol": 0.0}, "tol"),
        ({"tol": float("nan")}, "tol"),
        ({"tol": 1e-4, "times": [5.0]}, "times"),
        ({"tol": 1e-4, "observables": "v"}, "observables"),
        ({"tol": 1e-4, "budget": 0}, "budget"),
    ],
)
def test_bad_requests_are_value_errors_naming_the_field(kwargs, name):
    with pytest.raises(ValueError, match=f"`{name}`"):
        gc.reference(gc.Case(), cache=False, **kwargs)


def test_a_cache_that_is_not_a_folder_is_a_type_error():
    with pytest.raises(TypeError):
        gc.reference(gc.Case(), tol=1e-4, cache=5)
    assert pathlib.Path("5").exists() is False


def test_compare_with_only_its_required_arguments_uses_the_default_cache(tmp_path, monkeypatch):
    # The default cache folder is a pathlib.Path: it reached the array conversion before.
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    r = gc.compare(gc.Case(cells=200), t=[0.5, 1.0, 2.0], h=[0.9, 0.8, 0.6])
    assert isinstance(r, dict) and r
    assert (tmp_path / "gelcollapse").is_dir()
