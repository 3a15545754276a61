//! How much of a fit's model is grid, not physics: the best fit run again on N/2, N/sqrt(2) and
//! N cells (a `converge` study of it at the data's times, refinement ratio sqrt(2), so that the
//! estimate is of the fit's own grid rather than of coarse pre-asymptotic ones), whose GCI bar on h at each data time
//! is the discretisation error of the model curve the data were fitted to. A bar comparable to
//! the data's noise means the fitted values carry a grid bias of that order (the brief: a
//! difference between N and 2N is not an error bar when the observed order is low, so three
//! grids and the GCI, as `converge` reports them).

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
    /// The grids of the study (N/2, N/sqrt(2), N of the fit).
    pub cells: Vec<usize>,
    /// The largest GCI bar of h over the data's times [H].
    pub max_bar: f64,
    /// The data time where it is largest [t_s of the data's time axis].
    pub at_t: f64,
    /// The median sigma of the data [H] (the residual scatter when they give none).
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

    /// The warning to print, when the grid error is comparable to the noise.
    pub fn warning(&self) -> Option<String> {
        (self.ratio > WARN_FRACTION).then(|| {
            format!(
                "warning: the model's grid error (GCI of h up to {:.2e} H at t = {:.4} t_s, from \
                 N = {}) is {:.2} of the data's noise (median sigma {:.2e} H): the fitted values \
                 carry a grid bias of that order; fit on more cells, or on the material grid \
                 (--grid material: second order, docs/model.md)",
                self.max_bar,
                self.at_t,
                self.cells
                    .iter()
                    .map(usize::to_string)
                    .collect::<Vec<_>>()
                    .join(", "),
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
    let mut sigma = super::output::point_sigma(result, data);
    sigma.sort_by(f64::total_cmp);
    let median_sigma = sigma[sigma.len() / 2];
    Ok(Some(GridError {
        cells: study.cells,
        max_bar: worst.0,
        at_t: worst.1,
        median_sigma,
        ratio: worst.0 / median_sigma,
    }))
}
