//! How much of a fit's model is grid, not physics: the best fit's model curve h_N(t_i) against
//! the continuum at the data's times, as `gelcollapse reference` gives it ([`crate::reference`],
//! the material grid, to a tolerance of a twentieth of the data's median sigma): the error plus
//! the continuum's bar, at each data time, is the discretisation error of the curve the data
//! were fitted to. A bar comparable to the data's noise means the fitted values carry a grid
//! bias of that order. Where the material grid cannot resolve the case (a weak gel), the best
//! fit is run again on N/2, N/sqrt(2) and N cells instead and the GCI of h at each data time
//! taken (a `converge` study, as Celik et al. 2008).

use super::{FitResult, FitSettings, Measurements};
use crate::convergence::{bar::Bar, observables::h_name, run_study, Settings, StudyConfig};
use crate::integrators::SolverKind;
use crate::simulation::{Cancel, RunConfig, SolverSettings};
use serde::Serialize;
use std::sync::atomic::AtomicBool;

/// A grid bar above this fraction of the data's median sigma earns a warning.
pub const WARN_FRACTION: f64 = 0.5;

/// The grid error of a fitted model at the data's times.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct GridError {
    /// How it was measured: `continuum` (against the reference continuum) or `gci` (three
    /// grids).
    pub method: &'static str,
    /// The continuum's tolerance \[H\] (method `continuum`).
    pub continuum_tol: Option<f64>,
    /// The grids: the continuum's finest grids (material cells), or N/2, N/sqrt(2), N.
    pub cells: Vec<usize>,
    /// The largest grid error of h over the data's times, |h_N - h| plus the continuum's bar,
    /// or the GCI \[H\].
    pub max_bar: f64,
    /// The data time where it is largest [t_s of the data's time axis].
    pub at_t: f64,
    /// The median sigma of the data \[H\] (the residual scatter when they give none).
    pub median_sigma: f64,
    /// max_bar / median_sigma.
    pub ratio: f64,
}

impl GridError {
    /// Adds [`Self::warning`] (without its "warning: ") to a fit's `warnings`, so that every
    /// output of the fit (fit.json, the terminal, Python's `Fit.warnings`) holds it.
    pub fn add_to(&self, warnings: &mut Vec<String>) {
        if let Some(w) = self.warning() {
            warnings.push(w.trim_start_matches("warning: ").to_string());
        }
    }

    /// What was measured, in words: "|h_N - h| up to ... against the continuum ..." or "GCI of
    /// h up to ...".
    pub fn describe(&self) -> String {
        let cells = self
            .cells
            .iter()
            .map(usize::to_string)
            .collect::<Vec<_>>()
            .join(", ");
        match self.continuum_tol {
            Some(tol) => format!(
                "|h_N - h| up to {:.2e} H at t = {:.4} t_s against the continuum to {tol:.0e} \
                 (`gelcollapse reference`, material grid N = {cells})",
                self.max_bar, self.at_t
            ),
            None => format!(
                "GCI of h up to {:.2e} H at t = {:.4} t_s, from N = {cells}",
                self.max_bar, self.at_t
            ),
        }
    }

    /// The warning to print, when the grid error is comparable to the noise.
    pub fn warning(&self) -> Option<String> {
        (self.ratio > WARN_FRACTION).then(|| {
            format!(
                "warning: the model's grid error ({}) is {:.2} of the data's noise (median sigma \
                 {:.2e} H): the fitted values carry a grid bias of that order; fit on more cells, \
                 or on the material grid (--grid material: second order, docs/model.md)",
                self.describe(),
                self.ratio,
                self.median_sigma
            )
        })
    }
}

/// The grid error of `result`'s best fit at the times of `data`; None on grids too coarse for
/// three levels (fewer than 64 cells). Stops once `cancel` is set, as [`super::fit_until`].
pub fn grid_error(
    result: &FitResult,
    data: &Measurements,
    settings: &FitSettings,
    cancel: Option<&AtomicBool>,
) -> Result<Option<GridError>, String> {
    let never = AtomicBool::new(false);
    let cancel = cancel.unwrap_or(&never);
    let n = result.best.cells;
    if n < 64 {
        return Ok(None);
    }
    // The data's times in t_s of the best fit (its v_s may differ from the start's).
    let factor = result.best.stokes_speed / result.start.stokes_speed;
    let tau: Vec<f64> = data.t.iter().map(|&t| t * factor).collect();
    let t_end = tau.iter().copied().fold(0.0, f64::max);
    if t_end <= 0.0 {
        return Ok(None);
    }
    let mut sigma = super::point_sigma(result, data);
    sigma.sort_by(f64::total_cmp);
    let median_sigma = sigma[sigma.len() / 2];
    let first = crate::reference::first_grid(&result.best);
    if crate::reference::grid(first, 3) <= crate::reference::MAX_CELLS {
        return against_continuum(result, &tau, t_end, median_sigma, data, cancel).map(Some);
    }
    let study = StudyConfig {
        case: RunConfig {
            params: result.best.clone(),
            t_end,
            times: tau.clone(),
            solver: SolverSettings {
                kind: SolverKind::Cvode,
                rtol: settings.rtol,
                atol: settings.atol,
                ..SolverSettings::default()
            },
        },
        cells: vec![
            n / 2,
            (n as f64 / std::f64::consts::SQRT_2).round() as usize,
            n,
        ],
        settings: Settings::default(),
    };
    let jobs = std::thread::available_parallelism().map_or(1, |j| j.get().min(3));
    let analysed = run_study(&study, jobs, |_| Cancel(cancel))?;
    if cancel.load(std::sync::atomic::Ordering::Relaxed) {
        return Err("cancelled".into());
    }
    let mut worst = (0.0, 0.0);
    for (&t, &tau) in data.t.iter().zip(&tau) {
        let bar = analysed
            .observables
            .iter()
            .find(|o| o.name == h_name(tau))
            .and_then(Bar::of)
            .map_or(0.0, |b| b.half_width);
        if bar > worst.0 {
            worst = (bar, t);
        }
    }
    Ok(Some(GridError {
        method: "gci",
        continuum_tol: None,
        cells: study.cells,
        max_bar: worst.0,
        at_t: worst.1,
        median_sigma,
        ratio: worst.0 / median_sigma,
    }))
}

/// The continuum's tolerance for data of median sigma `sigma`: sigma/20 within the reference's
/// range [1e-8, 1e-3].
fn continuum_tol(sigma: f64) -> f64 {
    (sigma / 20.0).clamp(1e-8, 1e-3)
}

/// The grid error of the model curve `result.h_model` at the data's times `tau` [t_s] against
/// the reference continuum.
fn against_continuum(
    result: &FitResult,
    tau: &[f64],
    t_end: f64,
    median_sigma: f64,
    data: &Measurements,
    cancel: &AtomicBool,
) -> Result<GridError, String> {
    use crate::reference::{self, cache::Cache, Request};
    let mut times: Vec<f64> = tau.iter().copied().filter(|&t| t > 0.0).collect();
    times.sort_by(f64::total_cmp);
    times.dedup();
    let tol = continuum_tol(median_sigma);
    let request = Request {
        params: result.best.clone(),
        t_end,
        times,
        delay_time: false,
        tol,
        budget: reference::DEFAULT_BUDGET,
    };
    let cache = reference::cache::default_folder().map(|d| Cache::new(&d));
    let r = reference::compute(&request, cache.as_ref(), &mut |_| {}, &mut Cancel(cancel))
        .map_err(|e| e.to_string())?;
    let mut worst = (0.0, 0.0);
    for ((&t, &tau), &h_n) in data.t.iter().zip(tau).zip(&result.h_model) {
        let Some(k) = request.times.iter().position(|&x| x == tau) else {
            continue; // t = 0: h = H on every grid
        };
        let v = &r.values[k];
        let error = (h_n - v.value).abs() + v.bar;
        if error > worst.0 {
            worst = (error, t);
        }
    }
    Ok(GridError {
        method: "continuum",
        continuum_tol: Some(tol),
        cells: r
            .values
            .iter()
            .max_by_key(|v| v.cells.last().copied().unwrap_or(0))
            .map_or_else(Vec::new, |v| v.cells.clone()),
        max_bar: worst.0,
        at_t: worst.1,
        median_sigma,
        ratio: worst.0 / median_sigma,
    })
}
