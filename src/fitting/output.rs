//! The outputs of a fit, each written atomically: `fit.json` (version, every input, the best
//! fit with standard errors, correlations, chi^2, the conditioning and the warnings),
//! `fit.csv` (t, h, h_model, residual = h - h_model, sigma; natural units: t in t_s of the
//! starting case's v_s, the data's own time axis, h in H) and `fit.png`/`.svg` (data with
//! error bars and the model above, residuals with error bars below).

use super::grid_error::GridError;
use super::{data::DataUnits, Evaluator, FitResult, FitSettings, Measurements};
use crate::io::atomic::write_atomic;
use crate::io::chart::{self, Chart, LineStyle, Panel, Series};
use crate::io::summary::{git_commit, version};
use crate::io::tables;
use crate::physics::units::{Units, UNIT_SYSTEM};
use plotters::style::RGBColor;
use serde_json::{json, Value};
use std::path::{Path, PathBuf};

/// Where the data came from.
#[derive(Clone, Debug, PartialEq)]
pub struct DataSource {
    /// The file as named.
    pub file: String,
    /// Its units.
    pub units: DataUnits,
}

/// The sigma of each point [H]: the data's, or the residual scatter sqrt(chi^2/dof) [H] when
/// the data give none (then every sigma_i = 1 H in the fit).
pub fn point_sigma(result: &FitResult, data: &Measurements) -> Vec<f64> {
    match &data.sigma {
        Some(s) => s.clone(),
        None => vec![result.chi2_per_dof().sqrt(); data.len()],
    }
}

/// h - h_model at each point [H] (fit.csv's `residual`).
pub fn residual(result: &FitResult, data: &Measurements) -> Vec<f64> {
    data.h
        .iter()
        .zip(&result.h_model)
        .map(|(d, m)| d - m)
        .collect()
}

/// fit.json's content.
pub fn json(
    result: &FitResult,
    data: &Measurements,
    source: &DataSource,
    s: &FitSettings,
    grid: Option<&GridError>,
) -> Value {
    let best_units = Units::new(result.best.height, result.best.stokes_speed);
    let start_units = Units::new(result.start.height, result.start.stokes_speed);
    let parameters: Vec<Value> = result
        .free
        .iter()
        .enumerate()
        .map(|(j, q)| {
            let se = result.standard_errors[j];
            json!({
                "name": q.name(),
                "unit": q.unit(),
                "start": result.start_values[j],
                "value": result.values[j],
                // null: not determined (JSON has no infinity).
                "standard_error": se,
                "relative_standard_error": se.map(|e| e / result.values[j].abs()),
            })
        })
        .collect();
    let (ell, ell_se) = result.ell();
    let names: Vec<&str> = result.free.iter().map(|q| q.name()).collect();
    json!({
        "program": "gelcollapse",
        "command": "fit",
        "version": version(),
        "git_commit": git_commit(),
        "unit_system": UNIT_SYSTEM,
        "units_si": {"best_fit": best_units, "data_time_axis": start_units},
        "data": {
            "file": source.file,
            "units": source.units,
            "points": data.len(),
            "weighted": result.weighted,
            "csv": "fit.csv: t [t_s = H / v_s of the starting case, the data's time axis], \
                    h, h_model, residual = h - h_model, sigma [H] (sigma: the data's, or the \
                    residual scatter sqrt(chi2/dof) when the data give none)",
        },
        "params": result.best,
        "start": result.start,
        "free": names,
        "parameters": parameters,
        "derived": {
            "ell": ell,
            "ell_standard_error": ell_se,
            "ell_definition": "ell^2 = 9 z_max U (1 - e^-U) (l_R/H)^2 / k0^2 [H^2] (docs/model.md)",
            "t_s": best_units.time_s,
        },
        "covariance": result.covariance,
        "correlation": result.correlation,
        "chi2": result.chi2,
        "dof": result.dof,
        "chi2_per_dof": result.chi2_per_dof(),
        "standard_errors": "sqrt(diag((J^T W J)^-1) chi2/dof), J = dh/dq at the best fit, \
                            W = diag(1/sigma^2) (sigma = 1 H without a sigma column)",
        "conditioning": {
            "parameters": names,
            "singular_values": result.singular_values,
            "vectors": result.vectors,
            "scaling": "A = W^(1/2) J diag(q): relative changes dq/q",
            // null: infinite (a direction h(t) does not see at all).
            "condition_number": result.condition_number.is_finite().then_some(result.condition_number),
            "weakest_combination": result.weakest_combination(),
        },
        "warnings": result.warnings,
        // null: the grid is too coarse for three levels (fewer than 64 cells).
        "grid_error": grid.map(|g| json!({
            "cells": g.cells,
            "max_error_h": g.max_bar,
            "at_t": g.at_t,
            "median_sigma": g.median_sigma,
            "ratio_to_sigma": g.ratio,
            "continuum_tol": g.continuum_tol,
            "method": g.method,
            "how": if g.method == "continuum" {
                "|h_N - h| + bar at each data time, h the continuum of `gelcollapse reference` \
                 (material grid) to continuum_tol = median sigma / 20"
            } else {
                "the best fit on N/2, N/sqrt(2) and N cells (CVODE at the fit's tolerances): \
                 GCI_fine of h at each data time (Celik et al. 2008), as `converge`"
            },
        })),
        "optimiser": {
            "method": "Levenberg-Marquardt (crate levenberg-marquardt 0.14, MINPACK lmder \
                       trust region) on logit/log-transformed parameters, Jacobian from CVODES \
                       forward sensitivities",
            "termination": result.termination,
            "converged": result.converged,
            "iterations": result.iterations,
            "model_runs": result.evaluations,
            "failed_trials": result.failed_trials.len(),
        },
        "settings": {
            "rtol": s.rtol,
            "atol": s.atol,
            "patience": s.patience,
            "cells": result.best.cells,
            "transport": result.best.transport,
        },
        "wall_s": result.wall.as_secs_f64(),
    })
}

/// The model h(t) of the best fit at `n` times from 0 to `t_max` [t_s of the starting case].
pub fn model_curve(
    result: &FitResult,
    s: &FitSettings,
    t_max: f64,
    n: usize,
) -> Result<Vec<(f64, f64)>, String> {
    let t: Vec<f64> = (0..=n).map(|i| t_max * i as f64 / n as f64).collect();
    let e = Evaluator {
        free: Vec::new(),
        v_s0: result.start.stokes_speed,
        rtol: s.rtol,
        atol: s.atol,
    }
    .evaluate(&result.best, &t)?;
    Ok(t.into_iter().zip(e.h).collect())
}

const DATA: RGBColor = RGBColor(31, 119, 180);
const MODEL: RGBColor = RGBColor(214, 39, 40);

/// Vertical bars (t, y - e) to (t, y + e), one line each (NaN breaks the line).
fn error_bars(t: &[f64], y: &[f64], e: &[f64]) -> Vec<(f64, f64)> {
    t.iter()
        .zip(y)
        .zip(e)
        .flat_map(|((&t, &y), &e)| [(t, y - e), (t, y + e), (f64::NAN, f64::NAN)])
        .collect()
}

/// The chart: data with error bars and the model curve, residuals below.
pub fn chart(result: &FitResult, data: &Measurements, curve: &[(f64, f64)]) -> Chart {
    let sigma = point_sigma(result, data);
    let residual = residual(result, data);
    let fitted = result
        .free
        .iter()
        .zip(&result.values)
        .zip(&result.standard_errors)
        .map(|((q, v), se)| match se {
            Some(e) => format!("{q} = {} ± {}", chart::num(*v), chart::num(*e)),
            None => format!("{q} = {} (not determined)", chart::num(*v)),
        })
        .collect::<Vec<_>>()
        .join(", ");
    let t_end = data.t.last().copied().unwrap_or(1.0);
    let bar_label = if result.weighted {
        "±sigma"
    } else {
        "±residual scatter"
    };
    Chart {
        title: format!(
            "Fit: {fitted}; chi²/dof = {}",
            chart::num(result.chi2_per_dof())
        ),
        panels: vec![
            Panel {
                x_label: "t / t_s".into(),
                y_label: "h / H".into(),
                series: vec![
                    Series::new(
                        bar_label,
                        error_bars(&data.t, &data.h, &sigma),
                        DATA,
                        LineStyle::Solid,
                    ),
                    Series::new(
                        "data",
                        data.t.iter().copied().zip(data.h.iter().copied()).collect(),
                        DATA,
                        LineStyle::Markers,
                    ),
                    Series::new("model (best fit)", curve.to_vec(), MODEL, LineStyle::Solid),
                ],
                x_range: Some((0.0, t_end)),
                ..Panel::default()
            },
            Panel {
                x_label: "t / t_s".into(),
                y_label: "(h - h_model) / H".into(),
                series: vec![
                    Series::new(
                        "",
                        error_bars(&data.t, &residual, &sigma),
                        DATA,
                        LineStyle::Solid,
                    ),
                    Series::new(
                        "residual",
                        data.t.iter().copied().zip(residual).collect(),
                        DATA,
                        LineStyle::Markers,
                    ),
                    Series::new("", vec![(0.0, 0.0), (t_end, 0.0)], MODEL, LineStyle::Dashed),
                ],
                x_range: Some((0.0, t_end)),
                note: (!result.warnings.is_empty()).then(|| "warnings: see fit.json".to_string()),
                ..Panel::default()
            },
        ],
        rows: vec![1, 1],
        width: 1000,
        height: 900,
    }
}

/// Writes fit.csv, fit.png/.svg and fit.json (last) into `dir`; returns the files written.
pub fn write(
    result: &FitResult,
    data: &Measurements,
    source: &DataSource,
    settings: &FitSettings,
    grid: Option<&GridError>,
    dir: &Path,
) -> Result<Vec<PathBuf>, String> {
    let csv = dir.join("fit.csv");
    let residual = residual(result, data);
    let sigma = point_sigma(result, data);
    tables::write_columns(
        &csv,
        &["t", "h", "h_model", "residual", "sigma"],
        &[&data.t, &data.h, &result.h_model, &residual, &sigma],
    )
    .map_err(|e| format!("cannot write {}: {e}", csv.display()))?;
    let t_end = data.t.last().copied().unwrap_or(1.0);
    let curve = model_curve(result, settings, t_end, 200)
        .map_err(|e| format!("the best fit's model curve failed: {e}"))?;
    let png = dir.join("fit.png");
    chart::render(&chart(result, data, &curve), &png).map_err(|e| e.to_string())?;
    let path = dir.join("fit.json");
    let text = serde_json::to_string_pretty(&json(result, data, source, settings, grid))
        .expect("a JSON value serialises");
    write_atomic(&path, format!("{text}\n").as_bytes())
        .map_err(|e| format!("cannot write {}: {e}", path.display()))?;
    Ok(vec![csv, png.with_extension("svg"), png, path])
}
