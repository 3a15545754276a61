"""gelcollapse from Python: the gravitational collapse of attractive colloidal gels.

The 1D continuum model of Torre & de Graaf, "Delayed Gravitational Collapse of Attractive
Colloidal Suspensions", solved by the Rust library `gelcollapse` on SUNDIALS (IDA, CVODE) or by
the paper's explicit scheme. Names and units are those of the command line and its TOML files:
times in t_s (the Stokes time H / v_s), heights in H, volume fractions dimensionless; the case
inputs `height`, `stokes_speed` and `l_r` are SI (m, m/s, m). See docs/guide/python.md.

>>> import gelcollapse as gc
>>> case = gc.Case(phi0=0.25, u=30, cells=200)
>>> result = gc.run(case, solver="cvode", t_end=2.0)
>>> result.h[-1] < 1.0
True
"""

from __future__ import annotations

import json
import os
import warnings as _warnings
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple

import numpy as np

from . import _native

__all__ = [
    "Case",
    "CaseError",
    "Correlation",
    "Fit",
    "Result",
    "Sensitivity",
    "SolverError",
    "SweepTable",
    "compare",
    "converge",
    "fit",
    "rate",
    "reference",
    "run",
    "sensitivity",
    "sweep",
    "validate",
    "__version__",
]

__version__: str = _native.version()


def __dir__() -> List[str]:
    """The public names only (PEP 562): dir(gelcollapse) shows no imports."""
    return sorted(__all__)


def _renamed(old: str, new: str) -> None:
    """Warns that `old` is the deprecated spelling of `new` (the name of the JSON outputs)."""
    _warnings.warn(
        f"`{old}` is deprecated: use `{new}`, the name summary.json and the other JSON outputs use",
        DeprecationWarning,
        stacklevel=3,
    )

_CASE_FIELDS = (
    "phi0",
    "u",
    "phi_m",
    "z_max",
    "k0",
    "height",
    "stokes_speed",
    "l_r",
    "a0",
    "cells",
    "transport",
    "limiter",
    "grid",
)


class CaseError(ValueError):
    """A case or run setting out of its allowed range.

    `errors` lists every violation as (name, value, allowed), with the names spelled as the
    command line's flags and the TOML keys; the message is the one `gelcollapse run` prints
    before it exits with status 2.
    """

    def __init__(self, message: str, errors: Sequence[Tuple[str, str, str]] = ()):
        super().__init__(message)
        self.errors: List[Tuple[str, str, str]] = list(errors)

    @property
    def fields(self) -> List[str]:
        """The names of the bad inputs."""
        return [name for name, _, _ in self.errors]


class SolverError(RuntimeError):
    """A run that could not reach its end time (a SUNDIALS failure, an inadmissible state).

    `t_reached` [t_s] is how far it got and `result` is the partial `Result` up to there.
    """

    def __init__(self, message: str, t_reached: float, result: "Result"):
        super().__init__(message)
        self.t_reached = t_reached
        self.result = result


class Case:
    """One physical case and its grid, validated at construction.

    Every argument left as None takes the command line's default (`gelcollapse run --help`):
    phi0 = 0.25, u = 30, phi_m = 0.7, z_max = 12, k0 = 3 sqrt 2, height = 0.05 m,
    stokes_speed = 1e-5 m/s, l_r = 1.3e-4 m, a0 = 2.5, cells = 1000, transport = "upwind",
    limiter = "van-leer". grid: "material" (cells that move with the gel, docs/model.md "The
    material grid") or "fixed" (the paper's); left as None, run() and fit() take "material" where
    it resolves the screening length (cells >= 6/zeta) and neither solver="explicit" nor a
    transport is named, as `gelcollapse run` does, and the other functions "fixed". Raises `CaseError` (a ValueError) naming every bad field with its
    allowed range.
    """

    __slots__ = ("_params", "_unset")

    def __init__(
        self,
        phi0: Optional[float] = None,
        u: Optional[float] = None,
        phi_m: Optional[float] = None,
        z_max: Optional[float] = None,
        k0: Optional[float] = None,
        height: Optional[float] = None,
        stokes_speed: Optional[float] = None,
        l_r: Optional[float] = None,
        a0: Optional[float] = None,
        cells: Optional[int] = None,
        transport: Optional[str] = None,
        limiter: Optional[str] = None,
        grid: Optional[str] = None,
    ):
        arguments = dict(locals())
        given = {k: arguments[k] for k in _CASE_FIELDS if arguments[k] is not None}
        for k, v in given.items():
            if k == "cells":
                # An integral float (100.0, np.float64(100)) is a whole number.
                if isinstance(v, (float, np.floating)) and np.isfinite(v) and float(v).is_integer():
                    v = int(v)
                if isinstance(v, bool) or not isinstance(v, (int, np.integer)):
                    raise CaseError(
                        f"invalid `cells` = {v!r}: must be a whole number >= 16",
                        [("cells", repr(v), "a whole number >= 16")],
                    )
                given[k] = int(v)
            elif k in ("transport", "limiter", "grid"):
                if not isinstance(v, str):
                    raise CaseError(f"invalid `{k}` = {v!r}: must be a string", [(k, repr(v), "a string")])
            else:
                if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
                    raise CaseError(f"invalid `{k}` = {v!r}: must be a number", [(k, repr(v), "a number")])
                given[k] = float(v)
        try:
            params, errors = _native.check_case(_toml(given))
        except ValueError as e:
            raise CaseError(str(e)) from None
        if errors:
            message = "\n".join(f"invalid `{n}` = {v}: must be {a}" for n, v, a in errors)
            raise CaseError(message, errors)
        params = json.loads(params)
        # A grid left as None is chosen by run() and fit() (the class doc); a transport or
        # limiter left as None is not named to them (naming one means the fixed grid).
        if "grid" not in given:
            params["grid"] = None
        object.__setattr__(self, "_params", params)
        object.__setattr__(self, "_unset", tuple(k for k in ("transport", "limiter") if k not in given))

    def __getattr__(self, name: str) -> Any:
        params = object.__getattribute__(self, "_params")
        if name in params:
            return params[name]
        raise AttributeError(f"Case has no field {name!r}; fields: {', '.join(_CASE_FIELDS)}")

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError("a Case is immutable: use case.replace(field=value)")

    def replace(self, **changes: Any) -> "Case":
        """A copy with some fields changed (validated again)."""
        unknown = sorted(set(changes) - set(_CASE_FIELDS))
        if unknown:
            raise TypeError(f"Case has no field {unknown[0]!r}; fields: {', '.join(_CASE_FIELDS)}")
        fields = {k: v for k, v in self._params.items() if v is not None and k not in self._unset}
        fields.update(changes)
        return Case(**fields)

    def to_dict(self) -> Dict[str, Any]:
        """Every field, as the `params` block of summary.json (and a TOML file) spells it."""
        return dict(self._params)

    def __eq__(self, other: object) -> bool:
        return (
            isinstance(other, Case)
            and self._params == other._params
            and self._unset == other._unset
        )

    def __hash__(self) -> int:
        return hash((json.dumps(self._params, sort_keys=True), self._unset))

    def __repr__(self) -> str:
        inner = ", ".join(f"{k}={self._params[k]!r}" for k in _CASE_FIELDS if k in self._params)
        return f"Case({inner})"

    def _config(self) -> str:
        """The case as the native module takes it: the TOML of a `--config` file."""
        return _toml(
            {k: v for k, v in self._params.items() if v is not None and k not in self._unset}
        )


def _toml(fields: Dict[str, Any]) -> str:
    """TOML text of case fields (TOML, unlike JSON, spells nan and inf)."""
    lines = []
    for k, v in fields.items():
        if isinstance(v, str):
            lines.append(f"{k} = {json.dumps(v)}")
        elif isinstance(v, int):
            lines.append(f"{k} = {v}")
        elif v != v:
            lines.append(f"{k} = nan")
        elif v in (float("inf"), float("-inf")):
            lines.append(f"{k} = {'inf' if v > 0 else '-inf'}")
        else:
            lines.append(f"{k} = {float(v)!r}")
    return "\n".join(lines) + "\n"


class Result:
    """One run's results, in natural units (t in t_s, z and h in H).

    Names are those of summary.json. Arrays (float64, C order):
    - `t`, `h`, `h_scaled`: the interface after every solver step; h_scaled = (h - h_inf) /
      (H - h_inf) with h_inf = phi0 / phi_m;
    - `output_times`: the output times (summary.json's run.output_times); `h_at_output_times`: h
      at each output time, from that profile (results.h_at_output_times);
    - `z`: cell centres, `profiles`: phi at the output times (len(output_times) x cells);
    - `z_faces`, `velocity`: the colloid velocity [v_s] on the faces (len(output_times) x
      (cells + 1));
    - on the material grid (`Case(grid="material")`), `profiles` and `velocity` are resampled to
      the uniform cells, and `material_faces` (len(output_times) x (cells + 1)) [H] and
      `material_phi` (len(output_times) x cells) hold the material cells themselves; None on the
      fixed grid.

    Scalars: `T_d`, `h_final`, `mass_error`, `t_reached` (summary.json's results). `summary` is
    the dict that `gelcollapse run` writes to summary.json for the same case.

    Deprecated spellings, which still work and warn (DeprecationWarning): `times` for
    `output_times`, `h_times` for `h_at_output_times`, `delay_time` for `T_d`.
    """

    __slots__ = (
        "t",
        "h",
        "h_scaled",
        "output_times",
        "h_at_output_times",
        "z",
        "z_faces",
        "profiles",
        "velocity",
        "material_faces",
        "material_phi",
        "summary",
        "failure",
        "t_reached",
    )

    def __init__(self, raw: Dict[str, Any]):
        raw = dict(raw, output_times=raw["times"], h_at_output_times=raw["h_times"])
        for name in ("t", "h", "h_scaled", "output_times", "h_at_output_times", "z", "z_faces", "profiles", "velocity"):
            setattr(self, name, np.ascontiguousarray(raw[name], dtype=np.float64))
        for name in ("material_faces", "material_phi"):
            value = raw.get(name)
            setattr(self, name, None if value is None else np.ascontiguousarray(value, dtype=np.float64))
        self.summary: Dict[str, Any] = json.loads(raw["summary"])
        self.failure: Optional[str] = raw["failure"]
        self.t_reached: float = raw["t_reached"]

    @property
    def h_final(self) -> float:
        """h at the last time reached [H] (summary.json's results.h_final)."""
        return self.summary["results"]["h_final"]

    @property
    def T_d(self) -> Optional[float]:
        """The delay time T_d [t_s], or None when the interface never left H (summary.json's
        results.T_d; its convention in results.T_d_convention)."""
        return self.summary["results"]["T_d"]

    @property
    def delay_time(self) -> Optional[float]:
        """Deprecated spelling of `T_d` (warns)."""
        _renamed("Result.delay_time", "Result.T_d")
        return self.T_d

    @property
    def times(self) -> np.ndarray:
        """Deprecated spelling of `output_times` (warns)."""
        _renamed("Result.times", "Result.output_times")
        return self.output_times

    @property
    def h_times(self) -> np.ndarray:
        """Deprecated spelling of `h_at_output_times` (warns)."""
        _renamed("Result.h_times", "Result.h_at_output_times")
        return self.h_at_output_times

    @property
    def mass_error(self) -> float:
        """|mean(phi) - phi0| / phi0 in the final state (summary.json's results.mass_error)."""
        return self.summary["results"]["mass_error"]

    def to_pandas(self):
        """The interface trace as a pandas DataFrame with columns t, h, h_scaled (needs pandas)."""
        pd = _pandas("Result.to_pandas")
        return pd.DataFrame({"t": self.t, "h": self.h, "h_scaled": self.h_scaled})

    def __repr__(self) -> str:
        status = self.summary["results"]["status"]
        return (
            f"<gelcollapse.Result {status}: t_reached={self.t_reached:.6g} t_s, "
            f"h_final={self.h_final:.6g} H, {len(self.output_times)} profiles x {self.profiles.shape[1]} cells>"
        )


def _pandas(what: str) -> Any:
    """pandas, imported when first needed (it is optional), or an ImportError saying so."""
    try:
        import pandas
    except ImportError as e:
        raise ImportError(f"{what} needs pandas, which is not installed: pip install pandas") from e
    return pandas


# Keywords whose values are whole numbers (grids, counts): given as floats they must be integral.
_WHOLE_NUMBER_KEYWORDS = frozenset({"cells", "reference_cells"})


def _plain(name: str, value: Any) -> Any:
    """A keyword's value as the native module takes it: numpy scalars and arrays become Python
    floats, ints and lists; paths (pathlib.Path) strings; None (the CLI's default), bools and
    strings stay as they are."""
    if value is None or isinstance(value, (bool, str)) or name == "axes":
        return value
    if isinstance(value, os.PathLike):
        return os.fspath(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value)
    array = np.asarray(value, dtype=np.float64)
    if name == "times" and array.ndim == 1:
        # Output times are used as given, never sorted behind the caller's back.
        back = np.flatnonzero(np.diff(array) <= 0)
        if back.size:
            i = int(back[0])
            raise CaseError(
                f"invalid `times`: times[{i + 1}] = {float(array[i + 1])!r} does not come after "
                f"times[{i}] = {float(array[i])!r}; give the output times increasing",
                [("times", repr(value), "increasing times")],
            )
    if name in _WHOLE_NUMBER_KEYWORDS:
        if not np.all(array == np.round(array)):
            raise CaseError(
                f"invalid `{name}` = {value!r}: must be whole numbers",
                [(name, repr(value), "whole numbers")],
            )
        return [int(x) for x in array.ravel()]
    if array.ndim > 1:
        return array.tolist()
    return [float(x) for x in array.ravel()]


def _cache_folder(cache: Any) -> Tuple[Optional[str], bool]:
    """A `cache` argument as (folder or None for the default, whether to use a cache): True is
    the default folder, False or None no cache, a str or os.PathLike that folder."""
    if cache is True:
        return None, True
    if cache is False or cache is None:
        return None, False
    if isinstance(cache, (str, os.PathLike)):
        return os.fspath(cache), True
    raise TypeError(f"cache must be True, False or a folder, got {type(cache).__name__}")


def _forward(native: Any, case: Case, **keywords: Any) -> Any:
    """Calls the native function `native` with the case's TOML and `keywords` made plain.

    Each public function hands over its own arguments (`**locals()`, taken before it defines a
    name of its own): the native function of the same name takes the same keywords, so that
    they are declared once, in the public signature. A ValueError of the native module (the
    CLI's exit 2) is a `CaseError`.
    """
    if not isinstance(case, Case):
        raise TypeError(f"expected a gelcollapse.Case, got {type(case).__name__}")
    plain = {k: _plain(k, v) for k, v in keywords.items()}
    try:
        return native(case._config(), **plain)
    except ValueError as e:
        if isinstance(e, CaseError):
            raise
        raise CaseError(str(e)) from None


def run(
    case: Case,
    solver: Optional[str] = None,
    transport: Optional[str] = None,
    limiter: Optional[str] = None,
    t_end: Optional[float] = None,
    times: Optional[Sequence[float]] = None,
    rtol: Optional[float] = None,
    atol: Optional[float] = None,
    cfl: Optional[float] = None,
    dt: Optional[float] = None,
    max_steps: Optional[int] = None,
    log_times: Optional[bool] = None,
    allow_large_output: bool = False,
) -> Result:
    """Runs one case, as `gelcollapse run` with the same flags does, and returns its `Result`.

    solver: "ida" (the default), "cvode", "explicit" or "auto". transport/limiter override the
    case's. t_end [t_s] defaults to 4; times [t_s] to 41 uniform outputs (logarithmic beyond
    50 t_s). rtol/atol are SUNDIALS' tolerances, cfl/dt the explicit solver's step rule.

    The GIL is released while it runs, so runs in threads proceed in parallel. Ctrl-C stops it
    between two steps (KeyboardInterrupt). Raises `CaseError` on bad inputs and `SolverError`,
    carrying the partial result, when the solver fails.
    """
    keywords = dict(locals())
    del keywords["case"], keywords["transport"], keywords["limiter"]
    if not isinstance(case, Case):
        raise TypeError(f"expected a gelcollapse.Case, got {type(case).__name__}")
    scheme = {k: v for k, v in dict(transport=transport, limiter=limiter).items() if v is not None}
    result = Result(_forward(_native.run, case.replace(**scheme) if scheme else case, **keywords))
    if result.failure is not None:
        raise SolverError(result.failure, result.t_reached, result)
    return result


class SweepTable:
    """The results of a `sweep`: one row per case, in the order of the grid (first axis
    outermost), with the columns of the `sweep.csv` that `gelcollapse sweep` writes.

    - `columns`: the column names: `case`, `status`, every parameter (phi0, u, phi_m, ...,
      cells, transport, limiter), `t_end`, `solver`, `rtol`, `cfl`, the derived scales (zeta,
      V_g, tau_d, c_U, h_inf, T_d_theory) and the observables (T_d, T_d_over_theory,
      linear_speed, ..., h_final, mass_error, t_reached, steps, rhs_evals, error), spelled as
      summary.json spells them; plus `grid`;
    - `table[name]`: a column as a numpy array: float64 for numbers (nan where a case has no
      value, e.g. T_d of a gel that never fell), int64 for `case`, `cells`, `steps` and
      `rhs_evals` (float64 if a value is missing), object (str or None) for text;
    - `parameters`: the names of the swept axes; `len(table)`: the number of cases;
    - `output_times` [t_s] (shared by every case) and `h_at_output_times` (cases x times) [H];
    - `summaries`: each case's summary.json as a dict; `to_pandas()`: a DataFrame (needs pandas);
      `to_dict()`: {column: array}.
    """

    __slots__ = ("columns", "parameters", "summaries", "jobs", "_data")

    _INTEGER = frozenset({"case", "cells", "steps", "rhs_evals"})
    _TEXT = frozenset({"status", "transport", "limiter", "solver", "compaction_law", "error", "grid"})

    def __init__(self, raw: Dict[str, Any], parameters: Sequence[str]):
        self.columns: List[str] = list(raw["columns"]) + ["grid"]
        self.parameters: List[str] = list(parameters)
        self.summaries: List[Dict[str, Any]] = raw["summaries"]
        self.jobs: int = raw["jobs"]
        rows = [list(r) + [s["params"].get("grid")] for r, s in zip(raw["rows"], self.summaries)]
        self._data: Dict[str, np.ndarray] = {}
        for j, name in enumerate(self.columns):
            values = [r[j] for r in rows]
            numeric = name not in self._TEXT and all(
                v is None or (isinstance(v, (int, float)) and not isinstance(v, bool)) for v in values
            )
            if numeric and name in self._INTEGER and all(isinstance(v, int) for v in values):
                self._data[name] = np.asarray(values, dtype=np.int64)
            elif numeric:
                self._data[name] = np.asarray([np.nan if v is None else v for v in values], dtype=np.float64)
            else:
                column = np.empty(len(values), dtype=object)
                column[:] = values
                self._data[name] = column

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self._data[name]
        except KeyError:
            raise KeyError(f"no column {name!r}; columns: {', '.join(self.columns)}") from None

    def __contains__(self, name: object) -> bool:
        return name in self._data

    def __len__(self) -> int:
        return len(self.summaries)

    @property
    def output_times(self) -> np.ndarray:
        """The output times [t_s] of every case (summary.json's run.output_times)."""
        if not self.summaries:
            return np.zeros(0)
        return np.asarray(self.summaries[0]["run"]["output_times"], dtype=np.float64)

    @property
    def h_at_output_times(self) -> np.ndarray:
        """h at the output times [H], one row per case (cases x output times; a failed case's row
        is shorter and padded with nan)."""
        rows = [s["results"]["h_at_output_times"] for s in self.summaries]
        width = max((len(r) for r in rows), default=0)
        return np.asarray([list(r) + [np.nan] * (width - len(r)) for r in rows], dtype=np.float64)

    def to_dict(self) -> Dict[str, np.ndarray]:
        """Every column, {name: array}."""
        return dict(self._data)

    def to_pandas(self):
        """The table as a pandas DataFrame, one row per case (needs pandas)."""
        pd = _pandas("SweepTable.to_pandas")
        return pd.DataFrame(self.to_dict(), columns=self.columns)

    def __repr__(self) -> str:
        axes = " x ".join(f"{p} ({len(np.unique(self._data[p]))})" for p in self.parameters) or "no axis"
        failed = int(np.sum(self._data["status"] != "completed")) if len(self) else 0
        return f"<gelcollapse.SweepTable of {len(self)} cases over {axes}; {failed} not completed>"


def sweep(
    case: Case,
    axes: Mapping[str, Sequence[float]],
    jobs: Optional[int] = None,
    solver: Optional[str] = None,
    t_end: Optional[float] = None,
    times: Optional[Sequence[float]] = None,
    rtol: Optional[float] = None,
    atol: Optional[float] = None,
    cfl: Optional[float] = None,
    dt: Optional[float] = None,
    max_steps: Optional[int] = None,
    log_times: Optional[bool] = None,
) -> SweepTable:
    """Runs every case of a grid in parallel, as `gelcollapse sweep` does, and returns a
    `SweepTable` (one row per case, columns per parameter and observable).

    axes: {name: values}, e.g. {"u": [10, 20, 30], "phi0": [0.1, 0.2]}: the cases are the
    Cartesian product over `case`, the first axis outermost; names are the numeric fields of
    `Case` (phi0, u, phi_m, z_max, k0, height, stokes_speed, l_r, a0, cells). Each case runs
    exactly as `run(case.replace(**values), ...)` with the same settings would (the same
    defaults and grid choice, the same numbers), `jobs` at once (default: the cores, at most
    the number of cases) with the GIL released, so other Python threads go on meanwhile. A case
    whose solver fails is a row with status "failed" and its `error`; a bad case raises
    `CaseError` before anything runs. Ctrl-C stops every case between two steps
    (KeyboardInterrupt).
    """
    keywords = dict(locals())
    del keywords["case"], keywords["axes"]
    if not isinstance(axes, Mapping):
        raise TypeError(f"axes must be a mapping {{name: values}}, not {type(axes).__name__}")
    pairs = []
    for name, values in axes.items():
        if not isinstance(name, str):
            raise TypeError(f"axis names are strings, not {name!r}")
        array = np.atleast_1d(np.asarray(values, dtype=np.float64))
        if array.ndim != 1:
            raise CaseError(f"sweep axis `{name}` must be a 1-D list of values, got shape {array.shape}")
        pairs.append((name, [float(v) for v in array]))
    keywords["axes"] = pairs
    raw = _forward(_native.sweep, case, **keywords)
    return SweepTable(json.loads(raw), [name for name, _ in pairs])


def converge(
    case: Case,
    cells: Optional[Sequence[int]] = None,
    t_end: Optional[float] = None,
    times: Optional[Sequence[float]] = None,
    solver: Optional[str] = None,
    rtol: Optional[float] = None,
    atol: Optional[float] = None,
    assumed_order: Optional[float] = None,
    jobs: Optional[int] = None,
    cache: Any = True,
) -> Dict[str, Any]:
    """A grid-convergence study of one case, as `gelcollapse converge`; returns what
    converge.json holds: per observable (h(t) at the output times, T_d, linear speed, ...) its
    values per grid, observed order, Richardson-extrapolated value and GCI.

    cells: the grids, increasing, ratio >= 1.3 (default 500, 1000, 2000, 4000). The case's own
    `cells` is ignored. solver: "cvode" (default) or "ida", at rtol 1e-8 by default.
    cache: True for the default folder of grid runs (shared with the command line), a folder
    (str or pathlib.Path), or False for none: a study repeated or extended by grids runs only
    the grids not held there (`grids[i]["cached"]` says which were read back).
    """
    folder, use = _cache_folder(cache)
    args = {k: v for k, v in locals().items() if k not in ("cache", "folder", "use")}
    return json.loads(_forward(_native.converge, **args, cache=folder, use_cache=use))


def validate(
    case: Case,
    cfl: Optional[Sequence[float]] = None,
    dt: Optional[Sequence[float]] = None,
    t_end: Optional[float] = None,
    times: Optional[Sequence[float]] = None,
    rtol: Optional[float] = None,
    atol: Optional[float] = None,
    tol: Optional[float] = None,
    spatial: bool = True,
) -> Dict[str, Any]:
    """Judges the explicit solver's timestep choices against an IDA reference (CVODE for WENO5)
    on the same grid, as `gelcollapse validate`; returns what validation.json holds.

    cfl: CFL numbers (default 0.1, 0.2, 0.5, 0.9); dt: fixed steps [t_s]; tol: the tolerance on
    max |h - h_ref| [H] that names the largest safe step (default 1e-3); spatial: also run the
    references on 2N and 4N cells for the spatial error.
    """
    return json.loads(_forward(_native.validate, **locals()))


def compare(
    case: Case,
    t: Sequence[float],
    h: Sequence[float],
    profiles: Optional[Any] = None,
    times: Optional[Sequence[float]] = None,
    delay_time: Optional[float] = None,
    reference_cells: Optional[Sequence[int]] = None,
    reference_transport: Optional[str] = None,
    solver: Optional[str] = None,
    rtol: Optional[float] = None,
    max_times: Optional[int] = None,
    cache: Any = True,
    jobs: Optional[int] = None,
    reference_grid: Optional[str] = None,
) -> Dict[str, Any]:
    """Errors of a solution this program did not compute, as `gelcollapse compare`; returns
    what compare.json holds.

    t [t_s] and h [H]: the solution's interface, t increasing. profiles (optional): phi as a 2-D
    array (len(times) x N cells, cell averages on a uniform grid, bottom first) at `times`
    [t_s]. delay_time [t_s]: T_d as the solver found it (else the first row with h < H).

    `comparison.continuum` holds h - h_ref at each row against the Richardson-extrapolated
    reference with its bar (GCI): rows whose difference lies within the bar are counted as
    `not_judged`, the reference cannot tell them from zero; T_d likewise; and the L1 error of
    each profile. `comparison.same_grid` (with profiles) holds `validate`'s errors against IDA
    on the solution's own grid. reference_cells: the grids (default 500, 1000, 2000, 4000);
    reference_grid: "material" (the default: cells that move with the gel, second order in h and
    T_d) or "fixed" for the continuum reference, which on the fixed grid runs
    reference_transport: "muscl" (the default there) or "upwind"; giving reference_transport
    alone means the fixed grid (the same-grid reference uses the case's transport);
    cache: True (the default folder), a folder, or False (no cache).
    """
    keywords = dict(locals())
    if (profiles is None) != (times is None):
        raise CaseError("profiles and times go together: give both or neither")
    if profiles is not None and np.ndim(profiles) != 2:
        raise CaseError(f"profiles must be a 2-D array (times x cells), got shape {np.shape(profiles)}")
    keywords["profile_times"] = keywords.pop("times")
    if cache is True:
        keywords["cache"] = _native.default_cache()
    elif cache is False or cache is None:
        keywords["cache"] = None
    elif isinstance(cache, (str, os.PathLike)):
        keywords["cache"] = os.fspath(cache)
    else:
        raise TypeError(f"cache must be True, False or a folder (str or path), not {cache!r}")
    return json.loads(_forward(_native.compare, **keywords))


class Sensitivity:
    """Forward sensitivities of h(t) to phi0, phi_m and ell (CVODES), as `gelcollapse
    sensitivity` writes them.

    - `t` [t_s], `h` [H]: the output times and h there;
    - `parameters`: the names, in the order of the columns;
    - `scaled_sensitivity`: p dh/dp [H] (len(t) x parameters): the change of h for a relative
      change of p (sensitivity.json's name; `scaled` is its deprecated spelling, which warns);
    - `singular_values`, `vectors`: the identifiability summary of `scaled` (a vector with a
      small singular value is a combination of relative changes that h(t) hardly sees);
    - `relative_standard_errors`: per name, the relative standard error a fit to h(t) at these
      times with noise `sigma` would have (None: not determined at all);
    - `summary`: the dict that sensitivity.json holds.
    """

    __slots__ = ("t", "h", "scaled_sensitivity", "summary")

    def __init__(self, raw: Dict[str, Any]):
        self.summary: Dict[str, Any] = json.loads(raw["summary"])
        for name in ("t", "h"):
            setattr(self, name, np.ascontiguousarray(raw[name], dtype=np.float64))
        self.scaled_sensitivity = np.ascontiguousarray(raw["scaled"], dtype=np.float64)

    @property
    def scaled(self) -> np.ndarray:
        """Deprecated spelling of `scaled_sensitivity` (warns)."""
        _renamed("Sensitivity.scaled", "Sensitivity.scaled_sensitivity")
        return self.scaled_sensitivity

    @property
    def parameters(self) -> List[str]:
        """The parameters' names, in the order of the columns of `scaled_sensitivity`."""
        return [p["name"] for p in self.summary["parameters"]]

    @property
    def singular_values(self) -> np.ndarray:
        """The singular values of `scaled_sensitivity`, largest first [H]."""
        return np.asarray(self.summary["identifiability"]["singular_values"], dtype=np.float64)

    @property
    def vectors(self) -> np.ndarray:
        """The right singular vectors, one row per singular value, in relative changes dp/p."""
        return np.asarray(self.summary["identifiability"]["vectors"], dtype=np.float64)

    @property
    def relative_standard_errors(self) -> Dict[str, Optional[float]]:
        """Per parameter, the relative standard error of a fit to h(t) at these times with noise
        `sigma` (None: not determined at all)."""
        return dict(self.summary["identifiability"]["relative_standard_errors"])

    def __repr__(self) -> str:
        s = ", ".join(f"{v:.3g}" for v in self.singular_values)
        return f"<gelcollapse.Sensitivity of h to {', '.join(self.parameters)} at {len(self.t)} times: singular values {s}>"


def sensitivity(
    case: Case,
    t_end: Optional[float] = None,
    times: Optional[Sequence[float]] = None,
    rtol: Optional[float] = None,
    sigma: Optional[float] = None,
) -> Sensitivity:
    """The forward sensitivities of h(t) to phi0, phi_m and ell, as `gelcollapse sensitivity`
    computes them (CVODES, error-controlled); returns a `Sensitivity`.

    t_end [t_s] defaults to 4, times to 40 uniform times up to t_end (each > 0); rtol defaults to
    1e-6; sigma [H] (default 1e-3) is the noise of one measured h for the standard errors.
    Ctrl-C stops it at the next output time (KeyboardInterrupt).
    """
    return Sensitivity(_forward(_native.sensitivity, **locals()))


def reference(
    case: Case,
    tol: float,
    times: Optional[Sequence[float]] = None,
    t_end: Optional[float] = None,
    observables: Optional[str] = None,
    budget: Optional[float] = None,
    cache: Any = True,
) -> Dict[str, Any]:
    """h at `times` and T_d of `case` to the tolerance `tol` (H for h, t_s for T_d), with error
    bars, as `gelcollapse reference` computes them (docs/guide/reference-solution.md): returns
    the dict that reference.json holds, whose `values` list has, per observable, `name`, `t`,
    `value`, `bar`, `unit`, `method` and `status` ("converged" or "not converged within budget"; a request that
    does not converge returns its best estimate so labelled, it does not raise).

    The case's cells, transport, limiter and grid are not used: a reference chooses its own
    grids. t_end [t_s] defaults to 4 and times to 0.5, 1, 2, 3 times t_end/4; observables is "h",
    "T_d" or "h,T_d" (default); budget [s] defaults to 600. cache: True for the default cache
    folder (shared with the command line), a folder (str or pathlib.Path), or False for none.
    Ctrl-C stops it between two steps (KeyboardInterrupt); the grids finished stay cached.
    """
    folder, use = _cache_folder(cache)
    if not isinstance(case, Case):
        raise TypeError(f"expected a gelcollapse.Case, got {type(case).__name__}")
    try:
        text = _native.reference(
            case._config(),
            _plain("tol", tol),
            times=_plain("times", times),
            t_end=_plain("t_end", t_end),
            observables=observables,
            budget=_plain("budget", budget),
            cache=folder,
            use_cache=use,
        )
    except ValueError as e:
        raise CaseError(str(e)) from None
    return json.loads(text)


class Correlation:
    """A correlation matrix with its parameters' names.

    - `names`: the parameters, in the order of the rows and columns;
    - `matrix`: the matrix as a numpy array (k x k);
    - `corr["phi0", "phi_m"]`: one correlation by name; `corr["phi0"]`: that row as
      {name: value}; `to_dict()`: {name: {name: value}};
    - `pairs(min_abs=0.0)`: [(a, b, value)] for every pair a before b, strongest first.

    Integer indexing, `shape`, `len()`, iteration over rows and `np.asarray(corr)` behave as on
    an ndarray; for anything else (arithmetic, slicing into arrays) use
    `corr.matrix`.
    """

    __slots__ = ("names", "matrix")

    def __init__(self, names: Sequence[str], matrix: Any):
        self.names: List[str] = list(names)
        self.matrix: np.ndarray = np.asarray(matrix, dtype=np.float64)

    def _index(self, name: str) -> int:
        try:
            return self.names.index(name)
        except ValueError:
            raise KeyError(f"no parameter {name!r}; parameters: {', '.join(self.names)}") from None

    def __getitem__(self, key: Any) -> Any:
        if isinstance(key, str):
            i = self._index(key)
            return dict(zip(self.names, self.matrix[i].tolist()))
        if isinstance(key, tuple) and len(key) == 2 and all(isinstance(k, str) for k in key):
            return float(self.matrix[self._index(key[0]), self._index(key[1])])
        return self.matrix[key]

    def __array__(self, dtype: Any = None, copy: Any = None) -> np.ndarray:
        return self.matrix if dtype is None else self.matrix.astype(dtype)

    @property
    def shape(self) -> Tuple[int, ...]:
        """The matrix's shape (k, k)."""
        return self.matrix.shape

    def __len__(self) -> int:
        return len(self.names)

    def __iter__(self):
        return iter(self.matrix)

    def to_dict(self) -> Dict[str, Dict[str, float]]:
        """{name: {name: correlation}}."""
        return {a: self[a] for a in self.names}

    def pairs(self, min_abs: float = 0.0) -> List[Tuple[str, str, float]]:
        """Every pair (a, b, correlation), a listed before b, with |correlation| >= min_abs,
        strongest first."""
        out = [
            (a, b, float(self.matrix[i, j]))
            for i, a in enumerate(self.names)
            for j, b in enumerate(self.names)
            if j > i and abs(self.matrix[i, j]) >= min_abs
        ]
        return sorted(out, key=lambda p: -abs(p[2]))

    def __repr__(self) -> str:
        width = max([len(n) for n in self.names] + [6])
        head = " " * width + " " + " ".join(f"{n:>{width}}" for n in self.names)
        rows = [f"{a:<{width}} " + " ".join(f"{x:>+{width}.3f}" for x in row) for a, row in zip(self.names, self.matrix)]
        return "Correlation(\n" + "\n".join([head] + rows) + "\n)"


class Fit:
    """A fit of a case's free parameters to a measured h(t), as `gelcollapse fit` makes it.

    - `values`, `standard_errors`, `relative_standard_errors`: per free parameter (units as in
      `free`: phi0, phi_m [-], ell [H], v_s [m/s], u, z_max, l_r [m], k0); a standard error is
      None when h(t) does not determine the parameter;
    - `correlation`: a `Correlation` (names and matrix; `fit.correlation["phi0", "phi_m"]`),
      None when undetermined;
    - `chi2`, `dof`, `chi2_per_dof`, `aic`, `bic` (lmfit's definitions: compare fits to the same
      data only); `warnings` (weakly determined combinations, strong correlations, a model grid
      error comparable to the noise: every warning the command line prints);
    - `report()`: all of it as text, the report `gelcollapse fit` prints (in the spirit of
      lmfit's `fit_report`);
    - `case`: the best-fit `Case`, to run again;
    - `t` [t_s of the starting case], `h`, `h_model`, `residual` = h - h_model and `sigma` [H]:
      fit.csv's columns (sigma: the data's, or the residual scatter when they give none);
    - `summary`: the dict that fit.json holds (the names above are its keys).
    """

    __slots__ = ("t", "h", "h_model", "residual", "sigma", "summary")

    def __init__(self, raw: Dict[str, Any]):
        self.summary: Dict[str, Any] = json.loads(raw["summary"])
        for name in ("t", "h", "h_model", "residual", "sigma"):
            setattr(self, name, np.ascontiguousarray(raw[name], dtype=np.float64))

    @property
    def values(self) -> Dict[str, float]:
        """The best-fit value of each free parameter, {name: value}."""
        return {p["name"]: p["value"] for p in self.summary["parameters"]}

    @property
    def standard_errors(self) -> Dict[str, Optional[float]]:
        """The standard error of each free parameter, {name: error or None (undetermined)}."""
        return {p["name"]: p["standard_error"] for p in self.summary["parameters"]}

    @property
    def relative_standard_errors(self) -> Dict[str, Optional[float]]:
        """standard error / |value| of each free parameter (fit.json's
        relative_standard_error)."""
        return {p["name"]: p["relative_standard_error"] for p in self.summary["parameters"]}

    @property
    def correlation(self) -> Optional[Correlation]:
        """The correlation matrix of the free parameters with their names (None when
        undetermined)."""
        c = self.summary["correlation"]
        return None if c is None else Correlation(self.summary["free"], c)

    @property
    def chi2(self) -> float:
        """chi^2 = sum ((h - h_model) / sigma)^2 at the best fit (sigma = 1 H without sigma)."""
        return self.summary["chi2"]

    @property
    def dof(self) -> int:
        """Degrees of freedom: points - free parameters."""
        return self.summary["dof"]

    @property
    def chi2_per_dof(self) -> float:
        """chi^2 / dof, the reduced chi^2."""
        return self.summary["chi2_per_dof"]

    @property
    def aic(self) -> Optional[float]:
        """Akaike's information criterion, m ln(chi^2/m) + 2k (lmfit's definition)."""
        return self.summary["aic"]

    @property
    def bic(self) -> Optional[float]:
        """The Bayesian information criterion, m ln(chi^2/m) + k ln m (lmfit's definition)."""
        return self.summary["bic"]

    @property
    def warnings(self) -> List[str]:
        """Every warning of the fit, as the command line prints them."""
        return list(self.summary["warnings"])

    @property
    def grid_error(self) -> Optional[Dict[str, Any]]:
        """The model's discretisation error at the data's times: `max_error_h` [H] (at `at_t`)
        is the largest |h_N - h| plus bar against the continuum of `reference()` to
        `continuum_tol` (method "continuum"), or, where the material grid cannot resolve the
        case, the largest GCI of the best fit on N/2, N/sqrt(2) and N cells (method "gci");
        `ratio_to_sigma` is its ratio to the data's median sigma (above 0.5 the fitted values
        carry a grid bias of the noise's order: fit on the material grid or on more cells);
        None below 64 cells."""
        return self.summary["grid_error"]

    @property
    def case(self) -> Case:
        """The best-fit case."""
        return Case(**{k: v for k, v in self.summary["params"].items() if k in _CASE_FIELDS})

    def report(self) -> str:
        """The fit as text, as `gelcollapse fit` prints it: the statistics (points, free
        parameters, chi^2, reduced chi^2, AIC, BIC), each value with its standard error and
        relative error, the correlations above 0.1 by name, the conditioning, the model's grid
        error and every warning."""
        return _native.fit_report(json.dumps(self.summary))

    def __repr__(self) -> str:
        inner = ", ".join(
            f"{k}={v:.6g}" + ("" if e is None else f" +- {e:.2g}")
            for (k, v), e in zip(self.values.items(), self.standard_errors.values())
        )
        return f"<gelcollapse.Fit {inner}; chi2/dof = {self.chi2_per_dof:.4g}>"


def fit(
    case: Case,
    t: Sequence[float],
    h: Sequence[float],
    free: Any,
    sigma: Optional[Sequence[float]] = None,
    fixed: Optional[Dict[str, float]] = None,
    units: Optional[str] = None,
    rtol: Optional[float] = None,
    patience: Optional[int] = None,
) -> Fit:
    """Fits the free parameters of `case` (their starting values; the others held) to a
    measured interface height, as `gelcollapse fit --data FILE` does; returns a `Fit`.

    t, h (and sigma, the noise of each h): the data, in SI units (s, m) by default or in t_s and
    H with units="natural", every row checked as the command checks a file. free: names, e.g.
    ["phi0", "phi_m", "ell"] (phi0, phi_m, ell, v_s, or one of u, z_max, l_r, k0 in place of
    ell: they enter h(t) only through ell, so freeing two of them is a CaseError naming ell).
    fixed: {name: value} held at given values. rtol: CVODES' tolerance (default 1e-7);
    patience: model runs per (free parameter + 1) (default 10). Ctrl-C stops the fit
    (KeyboardInterrupt).
    """
    keywords = dict(locals())
    for name in ("t", "h", "sigma"):
        if keywords[name] is not None and np.ndim(keywords[name]) != 1:
            raise CaseError(f"`{name}` must be a 1-D array, got shape {np.shape(keywords[name])}")
    keywords["free"] = free if isinstance(free, str) else ",".join(str(q) for q in free)
    if fixed is not None:
        bad = [k for k, v in dict(fixed).items() if isinstance(v, bool) or not isinstance(v, (int, float, np.number))]
        if bad:
            raise CaseError(f"invalid fixed value of `{bad[0]}` = {fixed[bad[0]]!r}: must be a number", [(bad[0], repr(fixed[bad[0]]), "a number")])
        keywords["fixed"] = ",".join(f"{k}={float(v)!r}" for k, v in dict(fixed).items())
    return Fit(_forward(_native.fit, **keywords))


def rate(case: Case, phi: Sequence[float]) -> Tuple[np.ndarray, np.ndarray]:
    """The model at one instant, for a profile of your own: returns (v, dphi_dt).

    phi: the volume fraction of each of the case's cells (cell averages on the uniform grid,
    bottom first), each in [0, phi_m). v [v_s]: the colloid velocity on the N + 1 faces from the
    stress balance (zero on the walls); dphi_dt [1/t_s]: d(phi)/dt of the semi-discrete volume
    balance with the case's transport, which sums to zero (mass is conserved). These are what
    every solver here integrates (docs/model.md, "The semi-discrete system"): check a solver of your
    own against them. Raises `CaseError` naming the first inadmissible cell.
    """
    if np.ndim(phi) != 1:
        raise CaseError(f"`phi` must be a 1-D array, got shape {np.shape(phi)}")
    v, dphi_dt = _forward(_native.rate, case, phi=phi)
    return np.ascontiguousarray(v), np.ascontiguousarray(dphi_dt)
