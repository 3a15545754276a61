"""converge, validate and compare from Python: the same records as their JSON files, and
compare's errors against validate's and against a shifted reference."""

import json
import subprocess

import numpy as np
import pytest

import gelcollapse as gc

CASE = dict(cells=100)
TIMES = [0.1, 0.2, 0.3, 0.4, 0.5]
REF = [50, 100, 200]


def test_converge_returns_what_converge_json_holds(cli, tmp_path):
    out = tmp_path / "c"
    subprocess.run(
        [str(cli), "converge", "--cells", "50,100,200", "--t-end", "0.5", "--times", "0.25,0.5",
         "--out", str(out), "--no-progress"],
        check=True, capture_output=True,
    )
    on_disk = json.loads((out / "converge.json").read_text())
    mine = gc.converge(gc.Case(), cells=[50, 100, 200], t_end=0.5, times=[0.25, 0.5])
    assert set(mine["observables"]) == set(on_disk["observables"])
    for name, o in on_disk["observables"].items():
        assert mine["observables"][name]["values"] == pytest.approx(o["values"], rel=1e-12, abs=1e-15)
    with pytest.raises(ValueError, match="refinement ratio"):
        gc.converge(gc.Case(), cells=[100, 110])


def test_compare_of_the_programs_own_explicit_output_gives_validates_errors(tmp_path):
    case = gc.Case(**CASE)
    v = gc.validate(case, cfl=[0.5], t_end=0.5, times=TIMES, spatial=False)
    choice = v["validation"]["choices"][0]
    r = gc.run(case, solver="explicit", cfl=0.5, t_end=0.5, times=TIMES)
    c = gc.compare(case, t=r.output_times, h=r.h_at_output_times, profiles=r.profiles, times=r.output_times,
                   delay_time=r.T_d, reference_cells=REF, cache=tmp_path)
    same = c["comparison"]["same_grid"]["errors"]
    want = choice["errors"]
    for key in ("max_h", "max_phi_l1", "max_phi_max", "delay"):
        assert same[key] == pytest.approx(want[key], rel=1e-12, abs=1e-16), key
    assert same["h"] == pytest.approx(want["h"], rel=1e-12, abs=1e-16)
    # A second comparison reads both references from the cache, with the same numbers.
    again = gc.compare(case, t=r.output_times, h=r.h_at_output_times, profiles=r.profiles, times=r.output_times,
                       delay_time=r.T_d, reference_cells=REF, cache=tmp_path)
    assert again["comparison"]["continuum"]["cached"] and again["comparison"]["same_grid"]["cached"]
    assert again["comparison"]["same_grid"]["errors"] == c["comparison"]["same_grid"]["errors"]


def test_a_solution_shifted_by_1e_3_is_reported_1e_3_off(tmp_path):
    case = gc.Case(**CASE)
    t = np.linspace(0.2, 0.5, 7)
    probe = gc.compare(case, t=t, h=np.full(t.shape, 0.9), reference_cells=REF, cache=tmp_path)
    h_ref = np.array([p["h_ref"] for p in probe["comparison"]["continuum"]["h"]])
    shifted = gc.compare(case, t=t, h=h_ref - 1e-3, reference_cells=REF, cache=tmp_path)
    k = shifted["comparison"]["continuum"]
    assert k["max_abs_h"] == pytest.approx(1e-3, rel=1e-9)
    assert k["rms_h"] == pytest.approx(1e-3, rel=1e-9)
    # Every row is judged exactly when the shift exceeds the reference's bar there.
    for p in k["h"]:
        assert p["judged"] == (1e-3 > p["bar"])
    exact = gc.compare(case, t=t, h=h_ref, reference_cells=REF, cache=tmp_path)
    assert exact["comparison"]["continuum"]["max_abs_h"] < 1e-15
    assert exact["comparison"]["continuum"]["judged"] == 0


@pytest.mark.parametrize(
    "t, h, message",
    [
        ([0.1, 0.1], [1.0, 0.9], "index 1 of t and h: t = 0.1 does not come after"),
        ([0.1, 0.2], [1.0, float("nan")], "index 1 of t and h: h = nan"),
        ([0.1, 0.2], [1.0, 1.5], "outside (0, 1] H"),
        ([0.1], [1.0, 0.9], "t has 1 values and h has 2"),
    ],
)
def test_garbage_solutions_are_value_errors_naming_the_row(t, h, message):
    with pytest.raises(ValueError) as e:
        gc.compare(gc.Case(**CASE), t=t, h=h, reference_cells=REF, cache=False)
    assert message.lower() in str(e.value).lower()
    # Arrays have indices, not the rows or lines of a file.
    assert "line" not in str(e.value) and "row" not in str(e.value)


def test_the_cli_names_the_line_of_a_garbage_file(cli, tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("t,h\n0,1\n0.1,0.99\n0.2,oops\n")
    p = subprocess.run(
        [str(cli), "compare", "--solution", str(bad), "--reference-cells", "50,100,200",
         "--no-cache", "--out", str(tmp_path / "o")],
        capture_output=True, text=True,
    )
    assert p.returncode == 2, p.stderr
    assert "line 4: h = 'oops' is not a number" in p.stderr
    missing = tmp_path / "missing.csv"
    missing.write_text("time,height\n0,1\n")
    p = subprocess.run(
        [str(cli), "compare", "--solution", str(missing), "--no-cache", "--out", str(tmp_path / "o")],
        capture_output=True, text=True,
    )
    assert p.returncode == 2 and "no column `t` (it names: time, height)" in p.stderr


def test_the_reference_transport_is_part_of_the_cache_key(tmp_path):
    case = gc.Case(**CASE)
    t = np.linspace(0.2, 0.5, 4)
    h = np.full(t.shape, 0.9)
    kw = dict(reference_cells=REF, cache=tmp_path)
    up = gc.compare(case, t=t, h=h, reference_transport="upwind", **kw)["comparison"]["continuum"]
    mu = gc.compare(case, t=t, h=h, reference_transport="muscl", **kw)["comparison"]["continuum"]
    assert not up["cached"] and not mu["cached"]
    assert (up["reference_transport"], mu["reference_transport"]) == ("upwind", "muscl")
    assert [p["h_ref"] for p in up["h"]] != [p["h_ref"] for p in mu["h"]]
    again = gc.compare(case, t=t, h=h, reference_transport="upwind", **kw)["comparison"]["continuum"]
    assert again["cached"] and again["h"] == up["h"]


@pytest.mark.parametrize("cache", [5, 2.5, ["a"]])
def test_a_cache_that_is_no_folder_is_a_type_error_and_makes_no_folder(tmp_path, monkeypatch, cache):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(TypeError, match="cache must be"):
        gc.compare(gc.Case(cells=32), [0.0, 1.0], [1.0, 0.9], cache=cache)
    assert list(tmp_path.iterdir()) == []


def test_a_converge_study_extended_by_a_grid_runs_only_that_grid(tmp_path):
    cache = tmp_path / "runs"
    first = gc.converge(gc.Case(), cells=[50, 100, 200], t_end=0.3, times=[0.3], cache=cache)
    assert not any(g["cached"] for g in first["grids"])
    more = gc.converge(gc.Case(), cells=[50, 100, 200, 400], t_end=0.3, times=[0.3], cache=str(cache))
    assert [g["cached"] for g in more["grids"]] == [True, True, True, False]
    assert more["observables"]["h(0.3)"]["values"][:3] == first["observables"]["h(0.3)"]["values"]
    fresh = gc.converge(gc.Case(), cells=[50, 100, 200, 400], t_end=0.3, times=[0.3], cache=False)
    assert not any(g["cached"] for g in fresh["grids"])
    assert fresh["observables"]["h(0.3)"]["values"] == more["observables"]["h(0.3)"]["values"]
