//! Reference solutions on request: h at given times and T_d to a requested tolerance, with
//! error bars, chosen and refined by the program.
//!
//! # Method
//! - Discretisation: the material grid (docs/model.md, "The material grid": h(t) and T_d
//!   converge at second order), CVODE up to 50 t_s and IDA beyond (`--solver auto`).
//! - Grids: N_k = N_0 sqrt(2)^k from N_0 = the smallest multiple of 50 >= max(6/zeta, 200), the
//!   resolution the material grid needs ([`crate::discretisation::material::CELLS_PER_ZETA`]).
//! - Bars, per observable, from the finest grids (at most five) by Celik's procedure
//!   ([`crate::convergence::gci`]) with formal order 2:
//!   - `gci`: four or more grids in the asymptotic range (observed orders of the last two
//!     triples agree, Roache's ratio within 0.15 of 1) and no flag: GCI_fine with Fs = 1.25,
//!     with the formal order 2 where the observed one is higher;
//!   - `noise-floor`: where successive differences have reached the time integrator's noise
//!     (|diff| <= [`NOISE_FACTOR`] rtol) the order means nothing; the bar is the spread of the
//!     last three grids, measured, not a bracket;
//!   - anything else is not converged, and the grid is refined.
//!
//!   Every bar adds the measured time error: once the bars are below TOL, the finest grid is
//!   run again at rtol/10 and |difference| is added to each bar; if it exceeds TOL/10, rtol is
//!   divided by 10 and the grids are run again.
//! - rtol starts at TOL/1e4, clamped to [1e-12, 1e-6]: the noise floor is then TOL/100.
//! - Stopping: all bars <= TOL; or the budget: a grid whose predicted wall time (the last two
//!   grids' measured cost extrapolated in N) would overrun it is not started; or N beyond
//!   [`MAX_CELLS`].
//! - Runs are cached ([`cache`]) per case, N, rtol and program version: a grid already run is
//!   read back, and one that lacks a requested time runs again only as far as that time.

pub mod cache;
mod outcome;

pub use outcome::GridResult;

use crate::convergence::gci::{self, Settings};
use crate::integrators::SolverKind;
use crate::physics::{DerivedScales, GridKind, Model, Params};
use crate::simulation::{run_with, Monitor, RunConfig, SolverSettings};
use serde::Serialize;
use std::time::{Duration, Instant};

/// Differences up to this many times rtol are the time integrator's noise (as `converge`).
pub const NOISE_FACTOR: f64 = crate::convergence::NOISE_FACTOR;
/// The finest grid a reference runs.
pub const MAX_CELLS: usize = 64_000;
/// The budget of a request that names none: ten minutes.
pub const DEFAULT_BUDGET: Duration = Duration::from_secs(600);
/// At most this many of the finest grids enter an estimate.
pub const WINDOW: usize = 5;

/// What is asked for.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Request {
    /// The case (its grid and cells are the reference's own).
    pub params: Params,
    /// End time \[t_s\].
    pub t_end: f64,
    /// Times of h \[t_s\], increasing, in (0, t_end].
    pub times: Vec<f64>,
    /// Also T_d.
    pub delay_time: bool,
    /// Largest bar accepted [H for h, t_s for T_d].
    pub tol: f64,
    /// Wall-time budget.
    #[serde(serialize_with = "seconds")]
    pub budget: Duration,
}

fn seconds<S: serde::Serializer>(d: &Duration, s: S) -> Result<S::Ok, S::Error> {
    s.serialize_f64(d.as_secs_f64())
}

/// One observable's reference value.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Value {
    /// `h(t)` or `T_d`.
    pub name: String,
    /// Its time \[t_s\] (h only).
    pub t: Option<f64>,
    /// Unit: H or t_s.
    pub unit: &'static str,
    /// The finest grid's value.
    pub value: f64,
    /// Half-width of the bar: the truth lies in value +- bar (Celik's GCI or the noise-floor
    /// spread, plus the time error).
    pub bar: f64,
    /// How the bar was obtained: `gci`, `noise-floor`, or `flagged: ...` (not converged).
    pub method: String,
    /// bar <= TOL.
    pub converged: bool,
    /// The grids of the estimate.
    pub cells: Vec<usize>,
    /// Their values.
    pub values: Vec<f64>,
    /// Observed orders of their triples, coarsest first.
    pub orders: Vec<Option<f64>>,
    /// The Richardson-extrapolated value, where the estimate has one.
    pub extrapolated: Option<f64>,
    /// The time error added to the bar (rtol against rtol/10 on the finest grid), once measured.
    pub time_error: Option<f64>,
}

/// The answer.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Reference {
    /// Every observable.
    pub values: Vec<Value>,
    /// Every grid run or read, in order.
    pub grids: Vec<GridResult>,
    /// The rtol of the estimate's grids.
    pub rtol: f64,
    /// Every bar <= TOL, the time error checked.
    pub converged: bool,
    /// Why it stopped, in words.
    pub stopped: String,
    /// Wall time \[s\].
    pub wall_s: f64,
}

/// Why a reference could not be computed at all.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ReferenceError {
    /// A grid's run failed.
    #[error("the run on {cells} cells failed: {why}")]
    RunFailed {
        /// Its cells.
        cells: usize,
        /// Why.
        why: String,
    },
    /// The monitor asked to stop (a signal): the grids finished so far are cached.
    #[error("interrupted; the {0} grids finished are cached and the next call starts from them")]
    Interrupted(usize),
}

/// The first grid of a case: max(6/zeta, 200) cells, rounded up to a multiple of 50 (it may
/// exceed [`MAX_CELLS`]: the request is then refused).
pub fn first_grid(params: &Params) -> usize {
    let zeta = DerivedScales::new(&Model::new(params)).zeta;
    let n = (crate::discretisation::material::CELLS_PER_ZETA / zeta).clamp(200.0, 1e9);
    (n / 50.0).ceil() as usize * 50
}

/// The k-th grid from `n0`: n0 sqrt(2)^k, rounded to a multiple of 10.
pub fn grid(n0: usize, k: usize) -> usize {
    let n = n0 as f64 * std::f64::consts::SQRT_2.powi(k as i32);
    ((n / 10.0).round() as usize * 10).max(n0)
}

/// The starting rtol for `tol`: tol/1e4 in [1e-12, 1e-6], so that the noise floor
/// [`NOISE_FACTOR`] rtol is TOL/100.
pub fn starting_rtol(tol: f64) -> f64 {
    (tol / 1e4).clamp(1e-12, 1e-6)
}

/// Computes the reference of `request`, reading and writing runs in `cache` (None: no cache),
/// telling `progress` what it does, and stopping between two steps when `monitor` asks.
pub fn compute(
    request: &Request,
    cache: Option<&cache::Cache>,
    progress: &mut dyn FnMut(&str),
    monitor: &mut dyn Monitor,
) -> Result<Reference, ReferenceError> {
    let start = Instant::now();
    let n0 = first_grid(&request.params);
    let mut rtol = starting_rtol(request.tol);
    let mut all: Vec<GridResult> = Vec::new();
    loop {
        let mut grids: Vec<GridResult> = Vec::new();
        // An observable is settled on the grids where its bar first met TOL (refining further
        // only adds round-off: T_d's top cell is 0.09 N^-2 H thick).
        let mut settled: Vec<Option<Value>> = Vec::new();
        let mut k = 0;
        let stopped = loop {
            let cells = grid(n0, k);
            if cells > MAX_CELLS {
                break format!("the next grid ({cells} cells) exceeds {MAX_CELLS}");
            }
            // A grid the cache holds costs nothing: the budget judges only grids to run.
            let held = cache
                .and_then(|c| c.get(&grid_config(request, cells, rtol)))
                .is_some_and(|e| {
                    e.answer(&request.times, request.t_end, request.delay_time)
                        .is_ok()
                });
            if !held {
                if let Some(reason) = over_budget(request, &grids, cells, start) {
                    break reason;
                }
            }
            let g = run_grid(request, cells, rtol, cache, progress, monitor, all.len())?;
            all.push(g.clone());
            grids.push(g);
            k += 1;
            let values = estimate(request, &grids, rtol);
            settled.resize(values.len(), None);
            for (s, v) in settled.iter_mut().zip(values) {
                if s.is_none() && v.converged && grids.len() >= 4 {
                    *s = Some(v);
                }
            }
            if settled.iter().all(Option::is_some) {
                break String::new();
            }
        };
        let current = estimate(request, &grids, rtol);
        let mut values: Vec<Value> = current
            .into_iter()
            .zip(settled)
            .map(|(c, s)| s.unwrap_or(c))
            .collect();
        if !stopped.is_empty() || grids.is_empty() {
            return Ok(finish(values, all, rtol, false, stopped, start));
        }
        // The time error: the finest grid again at rtol/10.
        let finest = grids.last().expect("four grids").cells;
        let tight = run_grid(
            request,
            finest,
            rtol / 10.0,
            cache,
            progress,
            monitor,
            all.len(),
        )?;
        all.push(tight.clone());
        let errors = time_errors(grids.last().expect("four grids"), &tight);
        for (v, &e) in values.iter_mut().zip(&errors) {
            v.bar += e;
            v.time_error = Some(e);
            v.converged &= v.bar <= request.tol;
        }
        if errors.iter().all(|&e| e <= request.tol / 10.0) {
            let converged = values.iter().all(|v| v.converged);
            let why = if converged {
                "every bar is within the tolerance".to_string()
            } else {
                "a bar grew beyond the tolerance with the time error".to_string()
            };
            return Ok(finish(values, all, rtol, converged, why, start));
        }
        if rtol / 10.0 < 1e-12 {
            return Ok(finish(
                values,
                all,
                rtol,
                false,
                "the time error stays above TOL/10 at rtol 1e-11".into(),
                start,
            ));
        }
        progress(&format!(
            "time error {:.2e} above TOL/10: rtol {:.0e} -> {:.0e}",
            errors.iter().fold(0.0f64, |m, &e| m.max(e)),
            rtol,
            rtol / 10.0
        ));
        rtol /= 10.0;
    }
}

fn finish(
    values: Vec<Value>,
    grids: Vec<GridResult>,
    rtol: f64,
    converged: bool,
    stopped: String,
    start: Instant,
) -> Reference {
    Reference {
        values,
        grids,
        rtol,
        converged,
        stopped,
        wall_s: start.elapsed().as_secs_f64(),
    }
}

/// Why the grid of `cells` cells is not started: its predicted wall time, from the cost of the
/// last two grids extrapolated in N (at least linear), would overrun the budget. The first
/// grid is always run.
fn over_budget(
    request: &Request,
    grids: &[GridResult],
    cells: usize,
    start: Instant,
) -> Option<String> {
    let spent = start.elapsed().as_secs_f64();
    let budget = request.budget.as_secs_f64();
    let predicted = match grids {
        [.., a, b] if a.wall_s > 0.0 && b.wall_s > 0.0 => {
            let slope = ((b.wall_s / a.wall_s).ln() / (b.cells as f64 / a.cells as f64).ln())
                .clamp(1.0, 3.0);
            b.wall_s * (cells as f64 / b.cells as f64).powf(slope)
        }
        [.., b] => b.wall_s * cells as f64 / b.cells as f64,
        // The first grid always runs: a best estimate exists whatever the budget.
        [] => return None,
    };
    (spent + predicted > budget).then(|| {
        format!(
            "the budget of {budget} s: {spent:.1} s spent, the next grid ({cells} cells) would \
             take about {predicted:.1} s"
        )
    })
}

/// One grid, from the cache or run: a cached grid that lacks some of the request's times, or
/// T_d, runs again only as far as they need, and the cache keeps the union.
fn run_grid(
    request: &Request,
    cells: usize,
    rtol: f64,
    cache: Option<&cache::Cache>,
    progress: &mut dyn FnMut(&str),
    monitor: &mut dyn Monitor,
    done: usize,
) -> Result<GridResult, ReferenceError> {
    let mut config = grid_config(request, cells, rtol);
    let held = cache.and_then(|c| c.get(&config));
    if let Some(e) = &held {
        match e.answer(&request.times, request.t_end, request.delay_time) {
            Ok(g) => {
                progress(&format!("N = {cells}, rtol {rtol:.0e}: cached"));
                return Ok(g);
            }
            Err(missing) => {
                progress(&format!(
                    "N = {cells}, rtol {rtol:.0e}: cached to t = {}, {} new times: run to t = {}",
                    e.t_reached,
                    missing.times.len(),
                    missing.t_end
                ));
                config.t_end = missing.t_end;
                config.times = missing.times;
                config.times.push(missing.t_end);
                config.times.dedup();
            }
        }
    }
    let record = run_with(&config, None, monitor);
    if record.stopped {
        return Err(ReferenceError::Interrupted(done));
    }
    if let Some(f) = &record.failure {
        return Err(ReferenceError::RunFailed {
            cells,
            why: f.to_string(),
        });
    }
    let h: Vec<f64> = config
        .times
        .iter()
        .map(|&t| {
            record
                .trajectory
                .snapshots
                .iter()
                .find(|s| s.t == t)
                .map_or(f64::NAN, |s| s.interface_height(record.model.phi0))
        })
        .collect();
    let ran = cache::Entry {
        cells,
        rtol,
        t_reached: config.t_end,
        times: config.times.clone(),
        h,
        delay_time: record.trajectory.delay_time,
        steps: record.stats.steps,
        wall_s: record.stats.wall_s,
    };
    progress(&format!(
        "N = {cells}, rtol {rtol:.0e}: {} steps in {:.2} s",
        ran.steps, ran.wall_s
    ));
    let mut entry = held.unwrap_or_else(|| cache::Entry {
        times: Vec::new(),
        h: Vec::new(),
        t_reached: 0.0,
        ..ran.clone()
    });
    entry.merge(&ran);
    if let Some(c) = cache {
        if let Err(e) = c.put(&config, &entry) {
            progress(&format!("warning: the run is not cached: {e}"));
        }
    }
    let mut g = entry
        .answer(&request.times, request.t_end, request.delay_time)
        .map_err(|_| ReferenceError::RunFailed {
            cells,
            why: "the run ended before an output time".into(),
        })?;
    g.cached = false;
    Ok(g)
}

/// The run of one grid: the material grid, `auto` (CVODE to 50 t_s, IDA beyond).
pub fn grid_config(request: &Request, cells: usize, rtol: f64) -> RunConfig {
    let mut times = request.times.clone();
    times.push(request.t_end);
    times.dedup();
    RunConfig {
        params: Params {
            cells,
            grid: GridKind::Material,
            ..request.params.clone()
        },
        t_end: request.t_end,
        times,
        solver: SolverSettings {
            kind: SolverKind::Auto,
            rtol,
            ..SolverSettings::default()
        },
    }
}

/// |difference| per observable between a grid at rtol and at rtol/10 (h first, then T_d).
fn time_errors(a: &GridResult, b: &GridResult) -> Vec<f64> {
    let mut e: Vec<f64> = a.h.iter().zip(&b.h).map(|(x, y)| (x - y).abs()).collect();
    if let (Some(x), Some(y)) = (a.delay_time, b.delay_time) {
        e.push((x - y).abs());
    }
    e
}

/// Every observable's value and bar from `grids` (coarsest first) at `rtol` (h first, then T_d).
fn estimate(request: &Request, grids: &[GridResult], rtol: f64) -> Vec<Value> {
    let tail = &grids[grids.len().saturating_sub(WINDOW)..];
    let mut out = Vec::new();
    for (i, &t) in request.times.iter().enumerate() {
        let series: Vec<(usize, f64)> = tail.iter().map(|g| (g.cells, g.h[i])).collect();
        out.push(value(
            format!("h({t})"),
            Some(t),
            "H",
            &series,
            rtol,
            request.tol,
        ));
    }
    if request.delay_time {
        let series: Vec<(usize, f64)> = tail
            .iter()
            .map(|g| (g.cells, g.delay_time.unwrap_or(f64::NAN)))
            .collect();
        out.push(value("T_d".into(), None, "t_s", &series, rtol, request.tol));
    }
    out
}

/// One observable's value and bar (the module doc's rule).
fn value(
    name: String,
    t: Option<f64>,
    unit: &'static str,
    series: &[(usize, f64)],
    rtol: f64,
    tol: f64,
) -> Value {
    let noise = NOISE_FACTOR * rtol;
    let settings = Settings {
        assumed_order: Some(2.0),
        noise_floor: noise,
        ..Settings::default()
    };
    let pts: Vec<(f64, f64)> = series.iter().map(|&(n, v)| (1.0 / n as f64, v)).collect();
    let e = gci::analyse(&pts, &settings);
    let finest = series.last().map_or(f64::NAN, |p| p.1);
    let (bar, method) = if series.len() >= 4 && e.reliable && e.asymptotic {
        // An observed order above the formal one is not trusted: the GCI with order 2 where
        // that is larger (phi0 = 0.1, U = 30, h(3): the observed order's bar missed N = 8000 by
        // 1%).
        let n = series.len();
        let (h1, f1, h2, f2) = (pts[n - 1].0, pts[n - 1].1, pts[n - 2].0, pts[n - 2].1);
        let formal = gci::gci_abs(h1, f1, h2, f2, 2.0, gci::SAFETY_THREE_GRIDS);
        (
            e.gci_abs.unwrap_or(f64::INFINITY).max(formal),
            "gci".to_string(),
        )
    } else if series.len() >= 3
        && e.flags.contains(&gci::Flag::BelowNoise)
        && diffs(series, 3).iter().all(|d| d.abs() <= noise)
    {
        let spread = diffs(series, 3).iter().fold(0.0f64, |m, d| m.max(d.abs()));
        (spread, "noise-floor".to_string())
    } else {
        (
            e.gci_abs.unwrap_or(f64::INFINITY),
            format!("flagged: {}", e.flag_names()),
        )
    };
    let converged = series.len() >= 4 && !method.starts_with("flagged") && bar <= tol;
    Value {
        name,
        t,
        unit,
        value: finest,
        bar,
        method,
        converged,
        cells: series.iter().map(|p| p.0).collect(),
        values: series.iter().map(|p| p.1).collect(),
        orders: e.orders,
        extrapolated: e.extrapolated,
        time_error: None,
    }
}

/// The successive differences of the last `k` values.
fn diffs(series: &[(usize, f64)], k: usize) -> Vec<f64> {
    let tail = &series[series.len().saturating_sub(k)..];
    tail.windows(2).map(|w| w[1].1 - w[0].1).collect()
}
