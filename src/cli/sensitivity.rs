//! `gelcollapse sensitivity`: the forward sensitivities of the interface height h(t) to
//! phi0, phi_m and the stress length ell (CVODES, src/sensitivity/), scaled as p dh/dp [H], and
//! what an h(t) curve can determine: the singular values and vectors of the scaled sensitivity
//! matrix and the relative standard errors a fit to h(t) with noise sigma would have.
// The doc comments of the flags below are their --help text, written for a terminal: units in
// brackets such as [t_s] and placeholders such as <FILE> are not rustdoc links or HTML.
#![allow(rustdoc::broken_intra_doc_links, rustdoc::invalid_html_tags)]

use super::args::{CaseArgs, FolderArgs};
use super::config::{resolve_params, ConfigFile};
use super::CliError;
use crate::io::chart::{self, Chart, LineStyle, Panel, Series};
use crate::io::{atomic::write_atomic, tables};
use crate::physics::params::{positive, relative_tolerance};
use crate::sensitivity::{Identifiability, Parameter, SensitivityRun, SensitivitySolver};
use clap::Args;
use plotters::style::RGBColor;
use std::sync::atomic::AtomicBool;

/// Flags of `gelcollapse sensitivity`.
#[derive(Debug, Default, Clone, Args)]
#[command(args_override_self = true)]
#[command(mut_arg("out", |a| a.help("Output folder [default: results/sensitivity_phi0-<phi0>_U-<U>_N-<cells>]")))]
#[command(mut_arg("times", |a| a.help("Output times [t_s], > 0: \"START:STOP:COUNT\" or \"T1,T2,...\" [default: 40 times from t_end/40 to t_end]")))]
pub struct SensitivityArgs {
    /// Physical inputs, end time and output times.
    #[command(flatten)]
    pub case: CaseArgs,
    /// CVODES relative tolerance (state and sensitivities) [default: 1e-6].
    #[arg(long, allow_hyphen_values = true)]
    pub rtol: Option<f64>,
    /// Noise of one measured h [H] for the standard errors of the summary [default: 1e-3].
    #[arg(long, allow_hyphen_values = true)]
    pub sigma: Option<f64>,
    /// Output folder, overwrite and configuration file.
    #[command(flatten)]
    pub folder: FolderArgs,
}

const PARAMETERS: [Parameter; 3] = [Parameter::Phi0, Parameter::PhiM, Parameter::Ell];
const COLOURS: [RGBColor; 3] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
];

/// Relative standard errors sqrt(diag(sigma^2 (S^T S)^-1)) of the parameters from the SVD of the
/// scaled sensitivity matrix S (rows: output times, columns: p dh/dp): (S^T S)^-1 = V diag(1/s^2)
/// V^T. Infinite where a direction the parameter enters has a zero singular value (h(t) does not
/// see it at these times, e.g. during the delay, when h = H).
fn relative_standard_errors(id: &Identifiability, sigma: f64) -> Vec<f64> {
    let n = id.parameters.len();
    (0..n)
        .map(|j| {
            let var: f64 = id
                .singular_values
                .iter()
                .zip(&id.vectors)
                .map(|(s, v)| match v[j] * v[j] {
                    0.0 => 0.0,
                    w if *s > 0.0 => w / (s * s),
                    _ => f64::INFINITY,
                })
                .sum();
            sigma * var.sqrt()
        })
        .collect()
}

/// A sensitivity study with every flag checked: what [`execute`] runs, and the Python bindings'
/// `sensitivity()`.
#[derive(Clone, Debug)]
pub struct SensitivityStudy {
    /// The case.
    pub params: crate::physics::Params,
    /// End time [t_s].
    pub t_end: f64,
    /// Output times [t_s], increasing, in (0, t_end].
    pub times: Vec<f64>,
    /// CVODES relative tolerance.
    pub rtol: f64,
    /// Noise of one measured h [H], for the standard errors.
    pub sigma: f64,
}

/// A finished study: the run, its identifiability summary and the relative standard errors.
#[derive(Clone, Debug)]
pub struct SensitivityReport {
    /// The CVODES run.
    pub run: SensitivityRun,
    /// Singular values and vectors of the scaled sensitivity matrix.
    pub identifiability: Identifiability,
    /// Relative standard error per parameter (infinite: not determined).
    pub relative_standard_errors: Vec<f64>,
}

impl SensitivityReport {
    /// p dh/dp [H], one column per parameter, one entry per output time.
    pub fn scaled(&self) -> Vec<Vec<f64>> {
        let run = &self.run;
        (0..run.parameters.len())
            .map(|j| {
                run.outputs
                    .iter()
                    .map(|o| run.values[j] * o.dh[j])
                    .collect()
            })
            .collect()
    }
}

/// Checks every flag, naming every problem at once; `file` is the `--config` file's content.
pub fn resolve(args: &SensitivityArgs, file: &ConfigFile) -> Result<SensitivityStudy, CliError> {
    let params = resolve_params(&args.case.physics, file);
    let mut errors = Vec::new();
    if let Err(e) = params.check() {
        errors.push(e.to_string());
    }
    let t_end = args.case.t_end.or(file.t_end).unwrap_or(4.0);
    errors.extend(positive("t_end", t_end, "[t_s]").map(|e| e.to_string()));
    if t_end > 0.0 {
        // An end time the solvers can step to (one <= 0 is reported above).
        let bad = crate::simulation::check_times(t_end, &[]);
        errors.extend(bad.iter().map(|e| e.to_string()));
    }
    let times = match &args.case.times {
        Some(spec) => super::times::parse_times(spec).and_then(|t| {
            let min = crate::simulation::MIN_TIME;
            if t.iter().all(|&x| x >= min && x <= t_end) && t.windows(2).all(|w| w[0] < w[1]) {
                Ok(t)
            } else {
                Err(format!(
                    "invalid `times` = \"{spec}\": must increase, each {min:e} <= t <= t_end = \
                     {t_end} (the solvers cannot step below {min:e})"
                ))
            }
        }),
        None => Ok((1..=40).map(|k| t_end * k as f64 / 40.0).collect()),
    };
    let times = times.unwrap_or_else(|e| {
        errors.push(e);
        Vec::new()
    });
    let rtol = args.rtol.unwrap_or(1e-6);
    errors.extend(relative_tolerance(rtol).map(|e| e.to_string()));
    let sigma = args.sigma.unwrap_or(1e-3);
    errors.extend(positive("sigma", sigma, "[H]").map(|e| e.to_string()));
    if !errors.is_empty() {
        return Err(CliError::Input(errors.join("\n")));
    }
    Ok(SensitivityStudy {
        params,
        t_end,
        times,
        rtol,
        sigma,
    })
}

/// Runs the study; stops at the next output time once `cancel` is set.
pub fn compute(
    study: &SensitivityStudy,
    cancel: Option<&AtomicBool>,
) -> Result<SensitivityReport, CliError> {
    let run = SensitivitySolver::new(study.rtol, ATOL)
        .run_case(&study.params, &PARAMETERS, &study.times, cancel)
        .map_err(|e| CliError::Failed(format!("sensitivity run failed: {e}")))?;
    let identifiability = Identifiability::of(&run);
    let relative_standard_errors = relative_standard_errors(&identifiability, study.sigma);
    Ok(SensitivityReport {
        run,
        identifiability,
        relative_standard_errors,
    })
}

/// CVODES' absolute tolerance on phi [-].
const ATOL: f64 = 1e-10;

/// sensitivity.json's content, with the provenance of every JSON output (version, commit,
/// SUNDIALS version, units).
pub fn json_value(study: &SensitivityStudy, report: &SensitivityReport) -> serde_json::Value {
    let (run, id) = (&report.run, &report.identifiability);
    let fields = serde_json::json!({
        "params": study.params,
        "settings": {"t_end": study.t_end, "times": study.times, "rtol": study.rtol, "atol": ATOL,
                     "method": SensitivitySolver::new(study.rtol, ATOL)
                         .describe_case(&study.params)},
        "parameters": PARAMETERS.iter().zip(&run.values).map(|(p, v)|
            serde_json::json!({"name": p.name(), "value": v})).collect::<Vec<_>>(),
        "scaled_sensitivity": "columns of sensitivity.csv: p dh/dp [H]",
        "identifiability": {
            "singular_values": id.singular_values,
            "vectors": id.vectors,
            "sigma": study.sigma,
            // null: not determined at all (JSON has no infinity).
            "relative_standard_errors": PARAMETERS.iter().zip(&report.relative_standard_errors)
                .map(|(p, e)| (p.name().to_string(), serde_json::json!(e.is_finite().then_some(*e))))
                .collect::<serde_json::Map<_, _>>(),
        },
        "wall_s": run.wall.as_secs_f64(),
    });
    crate::io::summary::with_provenance(&study.params, fields)
}

/// Runs the command.
pub fn execute(args: &SensitivityArgs) -> Result<(), CliError> {
    let file = args.folder.config_file()?;
    let study = resolve(args, &file)?;
    let SensitivityStudy {
        ref params,
        ref times,
        sigma,
        ..
    } = study;
    let out = args
        .folder
        .out_or_default(file.out.clone(), "sensitivity", params);
    let _lock = super::folder::lock(&out, "sensitivity")?;
    let inputs = (params, study.t_end, times, study.rtol, sigma);
    let claim = super::folder::claim_command(
        &out,
        "sensitivity",
        &inputs,
        args.folder.force,
        args.folder.config.as_deref().as_slice(),
    )?;

    if let Some(warning) = crate::sensitivity::unchecked_scheme_warning(params) {
        crate::warn_line!("{warning}");
    }
    let report = compute(&study, None)?;
    let (run, id, rse) = (
        &report.run,
        &report.identifiability,
        &report.relative_standard_errors,
    );

    // sensitivity.csv: t, h and p dh/dp per parameter [H].
    let t: Vec<f64> = run.outputs.iter().map(|o| o.t).collect();
    let h: Vec<f64> = run.outputs.iter().map(|o| o.h).collect();
    let scaled = report.scaled();
    let names: Vec<String> = PARAMETERS
        .iter()
        .map(|p| format!("{0}_dh_d{0}", p.name()))
        .collect();
    let mut header = vec!["t", "h"];
    header.extend(names.iter().map(String::as_str));
    let mut columns: Vec<&[f64]> = vec![&t, &h];
    columns.extend(scaled.iter().map(Vec::as_slice));
    let csv = out.join("sensitivity.csv");
    tables::write_columns(&csv, &header, &columns)
        .map_err(|e| CliError::Failed(format!("cannot write {}: {e}", csv.display())))?;

    let json = out.join("sensitivity.json");
    let summary = json_value(&study, &report);
    let text = serde_json::to_string_pretty(&summary).expect("a JSON value serialises");
    write_atomic(&json, format!("{text}\n").as_bytes())
        .map_err(|e| CliError::Failed(format!("cannot write {}: {e}", json.display())))?;

    let chart = Chart {
        title: format!(
            "Sensitivity of h(t): phi0 = {}, U = {}, N = {}",
            params.phi0, params.u, params.cells
        ),
        panels: vec![Panel {
            x_label: "t / t_s".into(),
            y_label: "p dh/dp / H".into(),
            series: PARAMETERS
                .iter()
                .zip(&scaled)
                .zip(COLOURS)
                .map(|((p, s), color)| {
                    Series::new(
                        format!("{0} dh/d{0}", p.name()),
                        t.iter().copied().zip(s.iter().copied()).collect(),
                        color,
                        LineStyle::SolidWithMarkers,
                    )
                })
                .collect(),
            ..Panel::default()
        }],
        ..Chart::default()
    };
    let png = out.join("sensitivity.png");
    chart::render(&chart, &png).map_err(|e| CliError::Failed(e.to_string()))?;
    claim.finish(&[csv, json, png.clone(), png.with_extension("svg")])?;
    crate::say!(
        "sensitivities of h to {} at {} times ({:.2} s): singular values {}",
        PARAMETERS.map(|p| p.name()).join(", "),
        times.len(),
        run.wall.as_secs_f64(),
        id.singular_values
            .iter()
            .map(|s| format!("{s:.3e}"))
            .collect::<Vec<_>>()
            .join(", ")
    );
    for (p, e) in PARAMETERS.iter().zip(rse) {
        if e.is_finite() {
            let verdict = if *e <= 0.01 {
                ""
            } else {
                " (not determined to 1%)"
            };
            crate::say!(
                "  {:6} relative standard error {e:.2e} from h(t) with sigma = {sigma:e} H{verdict}",
                p.name()
            );
        } else {
            crate::say!(
                "  {:6} not determined: h(t) does not depend on it at these times",
                p.name()
            );
        }
    }
    crate::say!("results in {}", out.display());
    Ok(())
}
