//! `gelcollapse._native`: the compiled half of the Python package. The Python half
//! (`gelcollapse/__init__.py`) holds the public API, its docstrings and its types; this module
//! only hands cases to the library and its results back as numpy arrays.
//!
//! Every entry point builds the command line the CLI would build ([`PhysicsArgs::from_params`]
//! and the command's own `resolve`), so that a call from Python and the same flags on the
//! command line run the same configuration, with the same defaults and the same error messages.
//! Solves run on a worker thread with the GIL released; the calling thread waits on it and
//! checks for signals every [`POLL`], so Ctrl-C stops a run between two solver steps.

use gelcollapse::cli::args::{
    CaseArgs, FolderArgs, PhysicsArgs, RunArgs, SolverArgs, ToleranceArgs, ValidateArgs,
};
use gelcollapse::cli::compare::CompareArgs;
use gelcollapse::cli::config::{check_output_size, resolve_params, resolve_run_with, ConfigFile};
use gelcollapse::cli::converge::ConvergeArgs;
use gelcollapse::cli::CliError;
use gelcollapse::comparison::{Profiles, Solution};
use gelcollapse::integrators::SolverKind;
use gelcollapse::observables::scaled_height;
use gelcollapse::physics::params::ParamErrors;
use gelcollapse::physics::{Params, TransportKind};
use gelcollapse::simulation::{run_with, Cancel, RunConfig, RunRecord};
use numpy::{IntoPyArray, PyArray1};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Condvar, Mutex};
use std::time::Duration;

/// How often a waiting call looks for a pending signal (Ctrl-C) [s of wall time].
const POLL: Duration = Duration::from_millis(20);

/// The library's version, as summary.json states it.
#[pyfunction]
fn version() -> &'static str {
    gelcollapse::io::summary::version()
}

/// One bad input: (name, value, allowed), as [`gelcollapse::physics::params::ParamError`].
type Violation = (String, String, String);

/// A case from its TOML text (the keys of a `--config` file: phi0, u, phi_m, ..., cells,
/// transport, limiter; missing keys take the CLI's defaults; TOML, unlike JSON, carries nan and
/// inf, so that a bad value is reported as the CLI reports it), checked as `run` checks it. Returns the complete parameters as
/// JSON and the violations as (name, value, allowed) triples, all of them at once.
#[pyfunction]
fn check_case(case: &str) -> PyResult<(String, Vec<Violation>)> {
    let params = params_from_toml(case)?;
    let errors = match params.check() {
        Ok(()) => Vec::new(),
        Err(ParamErrors(e)) => e,
    };
    let triples = errors
        .into_iter()
        .map(|e| (e.name.to_string(), e.value, e.allowed))
        .collect();
    Ok((to_json(&params)?, triples))
}

/// The parameters of a case's TOML text, over the CLI's defaults, parsed as a `--config` file
/// is (unknown keys and wrong types are `ValueError`s naming them).
fn params_from_toml(case: &str) -> PyResult<Params> {
    let file = ConfigFile::parse(case, "(the case given from Python)").map_err(input_error)?;
    Ok(resolve_params(&PhysicsArgs::default(), &file))
}

/// The case's parameters on the grid `gelcollapse run` and `fit` would choose for it with
/// `solver`: its own `grid` if it names one, else the material grid where it applies
/// (`gelcollapse::cli::default_grid`).
fn params_on_default_grid(case: &str, solver: Option<SolverKind>) -> PyResult<Params> {
    let file = ConfigFile::parse(case, "(the case given from Python)").map_err(input_error)?;
    let mut params = resolve_params(&PhysicsArgs::default(), &file);
    params.grid =
        gelcollapse::cli::default_grid::choose(&PhysicsArgs::default(), &file, solver).grid;
    Ok(params)
}

fn to_json<T: serde::Serialize>(value: &T) -> PyResult<String> {
    serde_json::to_string(value).map_err(|e| PyRuntimeError::new_err(e.to_string()))
}

fn input_error(e: CliError) -> PyErr {
    PyValueError::new_err(e.to_string())
}

fn solver_kind(name: Option<&str>) -> PyResult<Option<SolverKind>> {
    name.map(|s| {
        <SolverKind as clap::ValueEnum>::from_str(s, false).map_err(|_| {
            PyValueError::new_err(format!(
                "invalid `solver` = {s:?}: must be one of explicit, ida, cvode, auto"
            ))
        })
    })
    .transpose()
}

/// A list as the CLI's comma-separated flags take it (`--times`, `--cells`, `--cfl`; Rust
/// prints an f64 so that it parses back to the same number).
fn list_spec<T: std::fmt::Display>(values: Option<Vec<T>>) -> Option<String> {
    values.map(|v| {
        v.iter()
            .map(|x| x.to_string())
            .collect::<Vec<_>>()
            .join(",")
    })
}

/// The case flags of a command: every physics flag set from `params`, and the end and output
/// times.
fn case_args(params: &Params, t_end: Option<f64>, times: Option<Vec<f64>>) -> CaseArgs {
    CaseArgs {
        physics: PhysicsArgs::from_params(params),
        t_end,
        times: list_spec(times),
    }
}

/// Runs `job` on a worker thread with the GIL released, waking every [`POLL`] to check for
/// signals: on one (KeyboardInterrupt) it sets the job's cancel flag, waits for the job to stop
/// between two steps and raises. A panic in the job is a RuntimeError, never an abort.
fn interruptible<T: Send>(
    py: Python<'_>,
    job: impl FnOnce(&AtomicBool) -> T + Send,
) -> PyResult<T> {
    let cancel = AtomicBool::new(false);
    let done = (Mutex::new(false), Condvar::new());
    std::thread::scope(|scope| {
        let worker = scope.spawn(|| {
            let out = catch_unwind(AssertUnwindSafe(|| job(&cancel)));
            let (lock, cv) = &done;
            *lock.lock().unwrap_or_else(|e| e.into_inner()) = true;
            cv.notify_all();
            out
        });
        let mut interrupted = None;
        loop {
            let finished = py.detach(|| {
                let (lock, cv) = &done;
                let guard = lock.lock().unwrap_or_else(|e| e.into_inner());
                let (guard, _) = cv
                    .wait_timeout_while(guard, POLL, |d| !*d)
                    .unwrap_or_else(|e| e.into_inner());
                *guard
            });
            if finished {
                break;
            }
            if interrupted.is_none() {
                if let Err(e) = py.check_signals() {
                    cancel.store(true, Ordering::Relaxed);
                    interrupted = Some(e);
                }
            }
        }
        let out = py.detach(|| worker.join());
        if let Some(e) = interrupted {
            return Err(e);
        }
        match out {
            Ok(Ok(value)) => Ok(value),
            Ok(Err(panic)) | Err(panic) => {
                let msg = panic
                    .downcast_ref::<String>()
                    .cloned()
                    .or_else(|| panic.downcast_ref::<&str>().map(|s| s.to_string()))
                    .unwrap_or_else(|| "unknown panic".into());
                Err(PyRuntimeError::new_err(format!(
                    "gelcollapse panicked (a bug, please report it): {msg}"
                )))
            }
        }
    })
}

/// The run settings shared by `run` and `sweep` (keywords of the Python functions).
#[derive(Clone, Debug, Default)]
struct RunSettings {
    solver: Option<String>,
    t_end: Option<f64>,
    times: Option<Vec<f64>>,
    log_times: Option<bool>,
    rtol: Option<f64>,
    atol: Option<f64>,
    cfl: Option<f64>,
    dt: Option<f64>,
    max_steps: Option<u64>,
    allow_large_output: bool,
}

/// The configuration `gelcollapse run` with the same flags would run for a case's TOML text.
fn run_config(case: &str, s: &RunSettings) -> PyResult<RunConfig> {
    let solver = solver_kind(s.solver.as_deref())?;
    let params = params_on_default_grid(case, solver)?;
    let args = RunArgs {
        case: case_args(&params, s.t_end, s.times.clone()),
        log_times: s.log_times,
        integrator: SolverArgs {
            solver,
            cfl: s.cfl,
            dt: s.dt,
            tolerances: ToleranceArgs {
                rtol: s.rtol,
                atol: s.atol,
                max_steps: s.max_steps,
            },
        },
        ..RunArgs::default()
    };
    let (config, _) = resolve_run_with(&args, ConfigFile::default()).map_err(input_error)?;
    check_output_size(
        &config,
        s.allow_large_output,
        ", or allow_large_output=True",
    )
    .map_err(input_error)?;
    Ok(config)
}

/// One run, as `gelcollapse run` with the same flags would make it; returns the arrays and the
/// summary (summary.json's text) in a dict, for the Python `Result`.
#[pyfunction]
#[pyo3(signature = (case, solver=None, t_end=None, times=None, log_times=None, rtol=None, atol=None, cfl=None, dt=None, max_steps=None, allow_large_output=false))]
#[allow(clippy::too_many_arguments)]
fn run<'py>(
    py: Python<'py>,
    case: &str,
    solver: Option<String>,
    t_end: Option<f64>,
    times: Option<Vec<f64>>,
    log_times: Option<bool>,
    rtol: Option<f64>,
    atol: Option<f64>,
    cfl: Option<f64>,
    dt: Option<f64>,
    max_steps: Option<u64>,
    allow_large_output: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let settings = RunSettings {
        solver,
        t_end,
        times,
        log_times,
        rtol,
        atol,
        cfl,
        dt,
        max_steps,
        allow_large_output,
    };
    let config = run_config(case, &settings)?;
    let record = interruptible(py, |cancel| run_with(&config, None, &mut Cancel(cancel)))?;
    record_dict(py, &record)
}

/// A sweep: every case of the Cartesian product of `axes` (name, values; first axis outermost,
/// as `gelcollapse sweep` orders its grid) over the case's TOML text, each run as `run` with
/// the same settings would run it, `jobs` at once (rayon) with the GIL released. Returns JSON
/// text: `columns` (sweep.csv's, [`gelcollapse::sweep::table::COLUMNS`]), `rows` (one per case,
/// each value read from its summary as sweep.csv reads it), `summaries` (each case's
/// summary.json) and `jobs` (the cases run at once).
#[pyfunction]
#[pyo3(signature = (case, axes, jobs=None, solver=None, t_end=None, times=None, log_times=None, rtol=None, atol=None, cfl=None, dt=None, max_steps=None))]
#[allow(clippy::too_many_arguments)]
fn sweep(
    py: Python<'_>,
    case: &str,
    axes: Vec<(String, Vec<f64>)>,
    jobs: Option<usize>,
    solver: Option<String>,
    t_end: Option<f64>,
    times: Option<Vec<f64>>,
    log_times: Option<bool>,
    rtol: Option<f64>,
    atol: Option<f64>,
    cfl: Option<f64>,
    dt: Option<f64>,
    max_steps: Option<u64>,
) -> PyResult<String> {
    use gelcollapse::sweep::grid::{AXIS_NAMES, MAX_CASES};
    use gelcollapse::sweep::table::COLUMNS;
    use rayon::prelude::*;
    let settings = RunSettings {
        solver,
        t_end,
        times,
        log_times,
        rtol,
        atol,
        cfl,
        dt,
        max_steps,
        allow_large_output: false,
    };
    let mut problems = Vec::new();
    for (name, values) in &axes {
        if !AXIS_NAMES.contains(&name.as_str()) {
            problems.push(format!(
                "invalid sweep axis `{name}`: must be one of {}",
                AXIS_NAMES.join(", ")
            ));
        } else if values.is_empty() {
            problems.push(format!("sweep axis `{name}` has no values"));
        }
        if axes.iter().filter(|(n, _)| n == name).count() > 1 {
            problems.push(format!("sweep axis `{name}` is given twice"));
        }
    }
    if !problems.is_empty() {
        problems.dedup();
        return Err(PyValueError::new_err(problems.join("\n")));
    }
    let cases = axes
        .iter()
        .try_fold(1usize, |n, (_, v)| n.checked_mul(v.len()))
        .filter(|&n| n <= MAX_CASES)
        .ok_or_else(|| {
            PyValueError::new_err(format!(
                "the sweep has more than the {MAX_CASES} cases one sweep runs: use fewer values"
            ))
        })?;
    let base: toml::Table = case
        .parse()
        .map_err(|e: toml::de::Error| PyValueError::new_err(e.to_string()))?;
    // Each case as its own case text, so that it is resolved (default grid, checks) exactly as
    // `run` resolves it; every bad case is named at once.
    let mut configs = Vec::with_capacity(cases);
    let mut bad = Vec::new();
    for index in 0..cases {
        let mut table = base.clone();
        let mut rest = index;
        for (name, values) in axes.iter().rev() {
            let v = values[rest % values.len()];
            rest /= values.len();
            let value = if name == "cells" {
                if v.fract() != 0.0 || !(0.0..=1e9).contains(&v) {
                    bad.push(format!(
                        "invalid `cells` = {v} in the sweep: must be a whole number >= 16"
                    ));
                    continue;
                }
                toml::Value::Integer(v as i64)
            } else {
                toml::Value::Float(v)
            };
            table.insert(name.clone(), value);
        }
        match run_config(&table.to_string(), &settings) {
            Ok(c) => configs.push(c),
            Err(e) => bad.push(format!("case {index}: {}", e.value(py))),
        }
    }
    if !bad.is_empty() {
        bad.dedup();
        return Err(PyValueError::new_err(bad.join("\n")));
    }
    let jobs = match jobs {
        Some(j) if (1..=gelcollapse::cli::sweep::MAX_JOBS).contains(&j) => j,
        Some(j) => {
            return Err(PyValueError::new_err(format!(
                "invalid `jobs` = {j}: must be 1 <= jobs <= {}",
                gelcollapse::cli::sweep::MAX_JOBS
            )))
        }
        None => std::thread::available_parallelism().map_or(1, |n| n.get()),
    }
    .min(cases.max(1));
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(jobs)
        .build()
        .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
    let summaries: Vec<serde_json::Value> = interruptible(py, |cancel| {
        pool.install(|| {
            configs
                .par_iter()
                .map(|config| {
                    let record = run_with(config, None, &mut Cancel(cancel));
                    gelcollapse::io::summary::summary(&record)
                })
                .collect()
        })
    })?;
    let rows: Vec<Vec<serde_json::Value>> = summaries
        .iter()
        .enumerate()
        .map(|(index, s)| {
            COLUMNS
                .iter()
                .map(|&(name, pointer)| match name {
                    "case" => serde_json::Value::from(index),
                    _ => s.pointer(pointer).cloned().unwrap_or_default(),
                })
                .collect()
        })
        .collect();
    to_json(&serde_json::json!({
        "columns": COLUMNS.iter().map(|c| c.0).collect::<Vec<_>>(),
        "rows": rows,
        "summaries": summaries,
        "jobs": jobs,
    }))
}

fn record_dict<'py>(py: Python<'py>, record: &RunRecord) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let trajectory = &record.trajectory;
    let h_inf = record.derived.h_inf;
    let (t, h): (Vec<f64>, Vec<f64>) = trajectory.interface.iter().copied().unzip();
    let h_scaled: Vec<f64> = h.iter().map(|&h| scaled_height(h, h_inf)).collect();
    d.set_item(
        "summary",
        to_json(&gelcollapse::io::summary::summary(record))?,
    )?;
    d.set_item("t", PyArray1::from_vec(py, t))?;
    d.set_item("h", PyArray1::from_vec(py, h))?;
    d.set_item("h_scaled", PyArray1::from_vec(py, h_scaled))?;
    d.set_item("times", trajectory.output_times().into_pyarray(py))?;
    // h at the output times, from each profile (the material grid's own, on it): what
    // `validate` compares (validation::compare).
    let h_times: Vec<f64> = trajectory
        .snapshots
        .iter()
        .map(|s| s.interface_height(record.model.phi0))
        .collect();
    d.set_item("h_times", PyArray1::from_vec(py, h_times))?;
    // The material cells at the output times (rows), on the material grid.
    let material: Vec<_> = trajectory
        .snapshots
        .iter()
        .filter_map(|s| s.material.as_ref())
        .collect();
    if !material.is_empty() && material.len() == trajectory.snapshots.len() {
        let rows = |f: &dyn Fn(&gelcollapse::observables::MaterialCells) -> &Vec<f64>| {
            let width = f(material[0]).len();
            let flat: Vec<f64> = material.iter().flat_map(|m| f(m).iter().copied()).collect();
            ndarray::Array2::from_shape_vec((material.len(), width), flat)
        };
        let faces = rows(&|m| &m.faces).map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
        let phi = rows(&|m| &m.phi).map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
        d.set_item("material_faces", faces.into_pyarray(py))?;
        d.set_item("material_phi", phi.into_pyarray(py))?;
    }
    d.set_item("z", trajectory.cell_centres().into_pyarray(py))?;
    d.set_item("z_faces", trajectory.faces().into_pyarray(py))?;
    d.set_item("profiles", trajectory.profiles().into_pyarray(py))?;
    d.set_item("velocity", trajectory.velocities().into_pyarray(py))?;
    d.set_item("failure", record.failure.as_ref().map(|f| f.to_string()))?;
    d.set_item("t_reached", trajectory.t_last())?;
    d.set_item("stopped", record.stopped)?;
    Ok(d)
}

/// A grid-convergence study, as `gelcollapse converge` with the same flags; returns
/// converge.json's text.
#[pyfunction]
#[pyo3(signature = (case, cells=None, t_end=None, times=None, solver=None, rtol=None, atol=None, assumed_order=None, jobs=None, cache=None, use_cache=true))]
#[allow(clippy::too_many_arguments)]
fn converge(
    py: Python<'_>,
    case: &str,
    cells: Option<Vec<usize>>,
    t_end: Option<f64>,
    times: Option<Vec<f64>>,
    solver: Option<&str>,
    rtol: Option<f64>,
    atol: Option<f64>,
    assumed_order: Option<f64>,
    jobs: Option<usize>,
    cache: Option<std::path::PathBuf>,
    use_cache: bool,
) -> PyResult<String> {
    let params = params_from_toml(case)?;
    let args = ConvergeArgs {
        case: case_args(&params, t_end, times),
        grids: list_spec(cells),
        solver: solver_kind(solver)?,
        tolerances: ToleranceArgs {
            rtol,
            atol,
            max_steps: None,
        },
        assumed_order,
        jobs,
        no_progress: true,
        cache,
        no_cache: !use_cache,
        folder: FolderArgs::default(),
    };
    let (study, _) = gelcollapse::cli::converge::resolve(&args).map_err(input_error)?;
    let jobs = gelcollapse::cli::converge::default_jobs(args.jobs, study.cells.len());
    let dir = gelcollapse::cli::converge::cache_of(&args);
    let result = interruptible(py, |cancel| {
        gelcollapse::convergence::runs::run_summaries(&study, jobs, dir.as_deref(), |_| {
            Cancel(cancel)
        })
    })?;
    let summaries = result.map_err(PyRuntimeError::new_err)?;
    let study = gelcollapse::convergence::runs::analyse(&study, &summaries);
    to_json(&gelcollapse::convergence::report::json_value(&study))
}

/// The explicit solver's timestep choices judged, as `gelcollapse validate` with the same
/// flags; returns validation.json's text.
#[pyfunction]
#[pyo3(signature = (case, cfl=None, dt=None, t_end=None, times=None, rtol=None, atol=None, tol=None, spatial=true))]
#[allow(clippy::too_many_arguments)]
fn validate(
    py: Python<'_>,
    case: &str,
    cfl: Option<Vec<f64>>,
    dt: Option<Vec<f64>>,
    t_end: Option<f64>,
    times: Option<Vec<f64>>,
    rtol: Option<f64>,
    atol: Option<f64>,
    tol: Option<f64>,
    spatial: bool,
) -> PyResult<String> {
    let params = params_from_toml(case)?;
    let args = ValidateArgs {
        case: case_args(&params, t_end, times),
        cfl: list_spec(cfl),
        dt: list_spec(dt),
        tolerances: ToleranceArgs {
            rtol,
            atol,
            max_steps: None,
        },
        tol,
        no_spatial: !spatial,
        ..ValidateArgs::default()
    };
    let (config, _) = gelcollapse::cli::validate::resolve(&args).map_err(input_error)?;
    let v = interruptible(py, |cancel| {
        gelcollapse::validation::validate_until(&config, |_| {}, cancel)
    })?;
    to_json(&gelcollapse::validation::report::json_value(&v))
}

/// The errors of a solution given as arrays against the references of its case, as
/// `gelcollapse compare` with the same flags; returns compare.json's text.
#[pyfunction]
#[pyo3(signature = (case, t, h, profiles=None, profile_times=None, delay_time=None, reference_cells=None, reference_transport=None, solver=None, rtol=None, max_times=None, cache=None, jobs=None, reference_grid=None))]
#[allow(clippy::too_many_arguments)]
fn compare(
    py: Python<'_>,
    case: &str,
    t: Vec<f64>,
    h: Vec<f64>,
    profiles: Option<Vec<Vec<f64>>>,
    profile_times: Option<Vec<f64>>,
    delay_time: Option<f64>,
    reference_cells: Option<Vec<usize>>,
    reference_transport: Option<&str>,
    solver: Option<&str>,
    rtol: Option<f64>,
    max_times: Option<usize>,
    cache: Option<std::path::PathBuf>,
    jobs: Option<usize>,
    reference_grid: Option<&str>,
) -> PyResult<String> {
    let params = params_from_toml(case)?;
    let args = CompareArgs {
        reference_grid: reference_grid
            .map(|s| {
                <gelcollapse::physics::GridKind as clap::ValueEnum>::from_str(s, false).map_err(
                    |_| {
                        PyValueError::new_err(format!(
                            "invalid `reference_grid` = {s:?}: must be material or fixed"
                        ))
                    },
                )
            })
            .transpose()?,
        physics: PhysicsArgs::from_params(&params),
        reference_cells: list_spec(reference_cells),
        reference_transport: reference_transport
            .map(|s| {
                <TransportKind as clap::ValueEnum>::from_str(s, false).map_err(|_| {
                    PyValueError::new_err(format!(
                        "invalid `reference_transport` = {s:?}: must be upwind, muscl or weno5"
                    ))
                })
            })
            .transpose()?,
        solver: solver_kind(solver)?,
        rtol,
        max_times,
        no_cache: cache.is_none(),
        cache,
        jobs,
        ..CompareArgs::default()
    };
    let (config, _) = gelcollapse::cli::compare::settings(&args)
        .map_err(|e| PyValueError::new_err(e.join("\n")))?;
    let profiles = match (profiles, profile_times) {
        (Some(phi), Some(times)) => Some(Profiles { times, phi }),
        (None, None) => None,
        _ => {
            return Err(PyValueError::new_err(
                "profiles and times go together: give both or neither",
            ))
        }
    };
    let solution = Solution::new(t, h, profiles, delay_time, &|i| {
        format!("index {i} of t and h")
    })
    .map_err(PyValueError::new_err)?;
    let c = interruptible(py, |cancel| {
        gelcollapse::comparison::compare(&solution, &config, cancel, |_| {})
    })?
    .map_err(PyRuntimeError::new_err)?;
    to_json(&gelcollapse::cli::compare::json_value(&config, &c))
}

/// The forward sensitivities of h(t) to phi0, phi_m and ell, as `gelcollapse sensitivity` with
/// the same flags: a dict with `summary` (sensitivity.json's text), `t` and `h` at the output
/// times and `scaled` (times x parameters: p dh/dp [H]).
#[pyfunction]
#[pyo3(signature = (case, t_end=None, times=None, rtol=None, sigma=None))]
fn sensitivity<'py>(
    py: Python<'py>,
    case: &str,
    t_end: Option<f64>,
    times: Option<Vec<f64>>,
    rtol: Option<f64>,
    sigma: Option<f64>,
) -> PyResult<Bound<'py, PyDict>> {
    use gelcollapse::cli::sensitivity::{compute, json_value, resolve, SensitivityArgs};
    let params = params_from_toml(case)?;
    let args = SensitivityArgs {
        case: case_args(&params, t_end, times),
        rtol,
        sigma,
        folder: FolderArgs::default(),
    };
    let study = resolve(&args, &ConfigFile::default()).map_err(input_error)?;
    let report = interruptible(py, |cancel| compute(&study, Some(cancel)))?.map_err(failure)?;
    let outputs = &report.run.outputs;
    let scaled = report.scaled();
    let d = PyDict::new(py);
    d.set_item("summary", to_json(&json_value(&study, &report))?)?;
    let t: Vec<f64> = outputs.iter().map(|o| o.t).collect();
    let h: Vec<f64> = outputs.iter().map(|o| o.h).collect();
    d.set_item("t", PyArray1::from_vec(py, t))?;
    d.set_item("h", PyArray1::from_vec(py, h))?;
    let matrix =
        ndarray::Array2::from_shape_fn((outputs.len(), scaled.len()), |(i, j)| scaled[j][i]);
    d.set_item("scaled", matrix.into_pyarray(py))?;
    Ok(d)
}

/// A reference solution of the case, as `gelcollapse reference` with the same flags; returns
/// reference.json's text. `cache`: a folder, or None for the default one; `use_cache` false
/// for none.
#[pyfunction]
#[pyo3(signature = (case, tol, times=None, t_end=None, observables=None, budget=None, cache=None, use_cache=true))]
#[allow(clippy::too_many_arguments)]
fn reference(
    py: Python<'_>,
    case: &str,
    tol: f64,
    times: Option<Vec<f64>>,
    t_end: Option<f64>,
    observables: Option<&str>,
    budget: Option<f64>,
    cache: Option<std::path::PathBuf>,
    use_cache: bool,
) -> PyResult<String> {
    use gelcollapse::cli::reference::{cache_of, json_value, resolve, ReferenceArgs};
    let params = params_from_toml(case)?;
    // The reference chooses its own grids: the case's cells, transport, limiter and grid are
    // not named to it.
    let mut case = case_args(&params, t_end, times);
    case.physics.cells = None;
    case.physics.transport = None;
    case.physics.limiter = None;
    case.physics.grid = None;
    let args = ReferenceArgs {
        case,
        tol: Some(tol),
        observables: observables.map(str::to_string),
        budget,
        cache,
        no_cache: !use_cache,
        folder: FolderArgs::default(),
    };
    let request = resolve(&args, &ConfigFile::default()).map_err(input_error)?;
    let cache = cache_of(&args);
    let result = interruptible(py, |cancel| {
        gelcollapse::reference::compute(
            &request,
            cache.as_ref(),
            &mut |_| {},
            &mut gelcollapse::simulation::Cancel(cancel),
        )
    })?
    .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
    to_json(&json_value(&request, &result))
}

/// A fit of the case's free parameters to a measured h(t), as `gelcollapse fit` with the same
/// flags and a data file holding `t`, `h` (and `sigma`): a dict with `summary` (fit.json's
/// text) and fit.csv's columns `t`, `h`, `h_model`, `residual`, `sigma` in natural units.
#[pyfunction]
#[pyo3(signature = (case, t, h, free, sigma=None, fixed=None, units=None, rtol=None, patience=None))]
#[allow(clippy::too_many_arguments)]
fn fit<'py>(
    py: Python<'py>,
    case: &str,
    t: Vec<f64>,
    h: Vec<f64>,
    free: &str,
    sigma: Option<Vec<f64>>,
    fixed: Option<&str>,
    units: Option<&str>,
    rtol: Option<f64>,
    patience: Option<usize>,
) -> PyResult<Bound<'py, PyDict>> {
    use gelcollapse::cli::fit::{fit_error, resolve, FitArgs, FitRequest};
    use gelcollapse::fitting::{self, output, DataUnits};
    let params = params_on_default_grid(case, None)?;
    let data_units = units
        .map(|s| {
            <DataUnits as clap::ValueEnum>::from_str(s, false).map_err(|_| {
                PyValueError::new_err(format!("invalid `units` = {s:?}: must be si or natural"))
            })
        })
        .transpose()?;
    let args = FitArgs {
        physics: PhysicsArgs::from_params(&params),
        data_units,
        free: Some(free.to_string()),
        fixed: fixed.map(str::to_string),
        rtol,
        patience,
        ..FitArgs::default()
    };
    let FitRequest {
        params,
        free,
        settings,
        units,
    } = resolve(&args, &ConfigFile::default()).map_err(|e| PyValueError::new_err(e.join("\n")))?;
    let case_units = gelcollapse::physics::Units::new(params.height, params.stokes_speed);
    let data = fitting::data::from_arrays(
        &t,
        &h,
        sigma.as_deref(),
        "(the arrays given to fit())",
        units,
        &case_units,
    )
    .map_err(|e| PyValueError::new_err(e.to_string()))?;
    let mut result = interruptible(py, |cancel| {
        fitting::fit_until(&params, &free, &data, &settings, Some(cancel))
    })?
    .map_err(|e| failure(fit_error(e)))?;
    let grid = interruptible(py, |cancel| {
        fitting::grid_error::grid_error(&result, &data, &settings, Some(cancel))
    })?
    .map_err(PyRuntimeError::new_err)?;
    if let Some(g) = &grid {
        g.add_to(&mut result.warnings);
    }
    let source = output::DataSource {
        file: "(arrays from Python)".into(),
        units,
    };
    let d = PyDict::new(py);
    d.set_item(
        "summary",
        to_json(&output::json(
            &result,
            &data,
            &source,
            &settings,
            grid.as_ref(),
        ))?,
    )?;
    d.set_item(
        "sigma",
        PyArray1::from_vec(py, output::point_sigma(&result, &data)),
    )?;
    d.set_item(
        "residual",
        PyArray1::from_vec(py, output::residual(&result, &data)),
    )?;
    d.set_item("h_model", PyArray1::from_vec(py, result.h_model))?;
    d.set_item("t", PyArray1::from_vec(py, data.t))?;
    d.set_item("h", PyArray1::from_vec(py, data.h))?;
    Ok(d)
}

/// A failed run (exit 1 on the command line) as a RuntimeError; bad input stays a ValueError.
fn failure(e: CliError) -> PyErr {
    match e {
        CliError::Input(m) => PyValueError::new_err(m),
        other => PyRuntimeError::new_err(other.to_string()),
    }
}

/// Two numpy vectors.
type ArrayPair<'py> = (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>);

/// The model at one instant: for a profile `phi` of the case's cells (bottom first), the face
/// velocities v [v_s] of the stress balance (N + 1, zero on the walls) and d(phi)/dt [1/t_s]
/// of the semi-discrete volume balance with the case's transport: what every solver of this
/// program integrates (docs/model.md, "The semi-discrete system").
#[pyfunction]
fn rate<'py>(py: Python<'py>, case: &str, phi: Vec<f64>) -> PyResult<ArrayPair<'py>> {
    let params = params_from_toml(case)?;
    params
        .check()
        .map_err(|e| PyValueError::new_err(e.to_string()))?;
    if phi.len() != params.cells {
        return Err(PyValueError::new_err(format!(
            "phi has {} cells, the case {}",
            phi.len(),
            params.cells
        )));
    }
    let model = gelcollapse::physics::Model::new(&params);
    let mut column = gelcollapse::discretisation::Column::with_transport(
        model,
        params.cells,
        params.transport_scheme(),
    );
    let mut dphidt = vec![0.0; params.cells];
    column
        .rate(&phi, &mut dphidt)
        .map_err(|e| PyValueError::new_err(format!("invalid `phi`: {e}")))?;
    let v = column.last_velocity().to_vec();
    Ok((PyArray1::from_vec(py, v), PyArray1::from_vec(py, dphidt)))
}

/// The report of a fit from fit.json's text, as `gelcollapse fit` prints it, warnings
/// included ([`gelcollapse::fitting::output::report`]).
#[pyfunction]
fn fit_report(summary: &str) -> PyResult<String> {
    let value: serde_json::Value =
        serde_json::from_str(summary).map_err(|e| PyValueError::new_err(e.to_string()))?;
    Ok(gelcollapse::fitting::output::report(&value, true))
}

/// The default reference cache folder of `compare` (None without a home folder).
#[pyfunction]
fn default_cache() -> Option<std::path::PathBuf> {
    gelcollapse::comparison::cache::default_folder()
}

/// The module.
#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(version, m)?)?;
    m.add_function(wrap_pyfunction!(check_case, m)?)?;
    m.add_function(wrap_pyfunction!(run, m)?)?;
    m.add_function(wrap_pyfunction!(sweep, m)?)?;
    m.add_function(wrap_pyfunction!(fit_report, m)?)?;
    m.add_function(wrap_pyfunction!(converge, m)?)?;
    m.add_function(wrap_pyfunction!(validate, m)?)?;
    m.add_function(wrap_pyfunction!(compare, m)?)?;
    m.add_function(wrap_pyfunction!(sensitivity, m)?)?;
    m.add_function(wrap_pyfunction!(fit, m)?)?;
    m.add_function(wrap_pyfunction!(reference, m)?)?;
    m.add_function(wrap_pyfunction!(rate, m)?)?;
    m.add_function(wrap_pyfunction!(default_cache, m)?)?;
    Ok(())
}
