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

/// fit.csv's `sigma` column (defined with [`FitResult`], which the grid error uses too).
pub use super::point_sigma;

/// h - h_model at each point \[H\] (fit.csv's `residual`).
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
    let (aic, bic) = result.information_criteria();
    let pairs: Vec<Value> = result
        .correlation_pairs()
        .into_iter()
        .map(|(a, b, rho)| json!({"parameters": [a, b], "value": rho}))
        .collect();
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
        // Rows and columns in the order of `free`; `correlations` names every pair.
        "correlation": result.correlation,
        "correlations": pairs,
        "chi2": result.chi2,
        "dof": result.dof,
        "chi2_per_dof": result.chi2_per_dof(),
        "aic": aic.is_finite().then_some(aic),
        "bic": bic.is_finite().then_some(bic),
        "information_criteria": "AIC = m ln(chi2/m) + 2k, BIC = m ln(chi2/m) + k ln m (m points, \
                                 k free parameters; lmfit's definitions): compare fits to the \
                                 same data only",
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
            "measured": g.describe(),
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

/// Correlations weaker than this are left out of [`report`] (lmfit's `min_correl` default).
pub const REPORT_MIN_CORRELATION: f64 = 0.1;

/// The report of a fit, from fit.json's content ([`json()`]): the text `gelcollapse fit`
/// prints and Python's `Fit.report()` returns, in the spirit of lmfit's `fit_report`: the fit
/// statistics (points, free parameters, chi^2, chi^2/dof, AIC, BIC), each value with its
/// standard error and relative error, the correlations above [`REPORT_MIN_CORRELATION`] by
/// name, the conditioning, the model's grid error and (with `warnings`) every warning.
pub fn report(fit: &Value, warnings: bool) -> String {
    use std::fmt::Write;
    let num = |v: &Value| v.as_f64();
    let mut out = String::new();
    let names: Vec<&str> = fit["free"]
        .as_array()
        .map(|a| a.iter().filter_map(|n| n.as_str()).collect())
        .unwrap_or_default();
    let opt = &fit["optimiser"];
    let _ = writeln!(
        out,
        "fit of {} to {} points: {} iterations, {} model runs, {:.2} s ({})",
        names.join(", "),
        fit["data"]["points"],
        opt["iterations"],
        opt["model_runs"],
        num(&fit["wall_s"]).unwrap_or(f64::NAN),
        opt["termination"].as_str().unwrap_or("")
    );
    let _ = writeln!(out, "[[Fit Statistics]]");
    let stat = |out: &mut String, label: &str, value: String| {
        let _ = writeln!(out, "    {label:<18} = {value}");
    };
    let sci = |v: &Value, digits: usize| match v.as_f64() {
        Some(x) => format!("{x:.digits$e}"),
        None => "undetermined".to_string(),
    };
    stat(&mut out, "data points", fit["data"]["points"].to_string());
    stat(&mut out, "free parameters", names.len().to_string());
    stat(&mut out, "dof", fit["dof"].to_string());
    let weighted = fit["data"]["weighted"].as_bool().unwrap_or(false);
    stat(
        &mut out,
        "chi^2",
        format!(
            "{}{}",
            sci(&fit["chi2"], 4),
            if weighted {
                ""
            } else {
                " [H^2: no sigma column, unit weights]"
            }
        ),
    );
    stat(
        &mut out,
        "chi^2/dof",
        format!(
            "{:.4} (reduced chi^2)",
            num(&fit["chi2_per_dof"]).unwrap_or(f64::NAN)
        ),
    );
    let fixed = |v: &Value| {
        v.as_f64()
            .map_or("undetermined".into(), |x| format!("{x:.3}"))
    };
    stat(&mut out, "AIC", fixed(&fit["aic"]));
    stat(&mut out, "BIC", fixed(&fit["bic"]));
    let _ = writeln!(out, "[[Variables]]");
    for p in fit["parameters"].as_array().into_iter().flatten() {
        let name = p["name"].as_str().unwrap_or("");
        let unit = p["unit"].as_str().unwrap_or("");
        let unit = if unit.is_empty() || unit == "-" {
            String::new()
        } else {
            format!(" {unit}")
        };
        let value = num(&p["value"]).unwrap_or(f64::NAN);
        let start = num(&p["start"]).unwrap_or(f64::NAN);
        match (
            num(&p["standard_error"]),
            num(&p["relative_standard_error"]),
        ) {
            (Some(se), rel) => {
                let rel = rel.map_or(String::new(), |r| format!(" ({:.2}%)", 100.0 * r));
                let _ = writeln!(
                    out,
                    "    {name:<6} = {value:.6e} +- {se:.2e}{unit}{rel}, start {start:.6e}"
                );
            }
            (None, _) => {
                let _ = writeln!(
                    out,
                    "    {name:<6} = {value:.6e}{unit}: not determined by h(t) at these times, \
                     start {start:.6e}"
                );
            }
        }
    }
    if !names.contains(&"ell") {
        if let (Some(ell), Some(se)) = (
            num(&fit["derived"]["ell"]),
            num(&fit["derived"]["ell_standard_error"]),
        ) {
            let _ = writeln!(out, "    ell    = {ell:.6e} +- {se:.2e} H (derived)");
        }
    }
    if names.len() > 1 {
        let strong: Vec<(String, f64)> = fit["correlations"]
            .as_array()
            .into_iter()
            .flatten()
            .filter_map(|c| {
                let pair = c["parameters"].as_array()?;
                let rho = c["value"].as_f64()?;
                Some((
                    format!("C({}, {})", pair.first()?.as_str()?, pair.get(1)?.as_str()?),
                    rho,
                ))
            })
            .filter(|(_, rho)| rho.abs() > REPORT_MIN_CORRELATION)
            .collect();
        if fit["correlation"].is_null() {
            let _ = writeln!(out, "[[Correlations]] undetermined");
        } else {
            let _ = writeln!(
                out,
                "[[Correlations]] (unreported correlations are below {REPORT_MIN_CORRELATION})"
            );
            for (pair, rho) in strong {
                let _ = writeln!(out, "    {pair:<18} = {rho:+.4}");
            }
        }
    }
    let cond = &fit["conditioning"];
    if let Some(c) = num(&cond["condition_number"]) {
        let _ = writeln!(
            out,
            "[[Conditioning]]\n    condition number {c:.3e}; weakest combination {}",
            cond["weakest_combination"].as_str().unwrap_or("")
        );
    }
    let g = &fit["grid_error"];
    if !g.is_null() {
        let _ = writeln!(
            out,
            "[[Grid error]]\n    grid error of the model: {}, {:.2} of the median sigma",
            g["measured"].as_str().unwrap_or(""),
            num(&g["ratio_to_sigma"]).unwrap_or(f64::NAN)
        );
    }
    let listed: Vec<&str> = fit["warnings"]
        .as_array()
        .into_iter()
        .flatten()
        .filter_map(|w| w.as_str())
        .collect();
    if warnings && !listed.is_empty() {
        let _ = writeln!(out, "[[Warnings]]");
        for w in listed {
            let _ = writeln!(out, "    {w}");
        }
    }
    out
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
