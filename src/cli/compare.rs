//! `gelcollapse compare`: the errors of a solution this program did not compute
//! against its converged reference of the same case ([`crate::comparison`]).
// The doc comments of the flags below are their --help text, written for a terminal: units in
// brackets such as [t_s] and placeholders such as <FILE> are not rustdoc links or HTML.
#![allow(rustdoc::broken_intra_doc_links, rustdoc::invalid_html_tags)]

use super::args::{FolderArgs, PhysicsArgs};
use super::config::resolve_params;
use super::times::parse_values;
use super::CliError;
use crate::comparison::{self, cache, CompareConfig, Comparison, Solution};
use crate::fitting::DataUnits;
use crate::integrators::SolverKind;
use crate::io::chart::{self, Chart, LineStyle, Panel, Series};
use crate::io::{atomic::write_atomic, summary::version, tables};
use crate::physics::params::relative_tolerance;
use crate::physics::units::Units;
use crate::physics::TransportKind;
use crate::simulation::{RunConfig, SolverSettings};
use clap::Args;
use plotters::style::RGBColor;
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;

/// Flags of `gelcollapse compare` (the case flags are those of `run`; the solution's grid is
/// that of its profiles).
#[derive(Debug, Default, Clone, Args)]
#[command(args_override_self = true)]
#[command(mut_arg("cells", |a| a.long("single-cells").hide(true)))]
#[command(mut_arg("out", |a| a.help("Output folder [default: results/compare_phi0-<phi0>_U-<U>_N-<finest reference>]")))]
pub struct CompareArgs {
    /// Physical inputs of the case the solution solves.
    #[command(flatten)]
    pub physics: PhysicsArgs,
    /// The solution's interface: CSV with a header naming columns `t` and `h` (others are
    /// ignored, so this program's interface.csv serves).
    #[arg(long, value_name = "FILE")]
    pub solution: PathBuf,
    /// The solution's profiles: CSV with columns `t`, `z`, `phi`, one row per cell (centres of
    /// a uniform grid, bottom first) and time, as this program's profiles.csv.
    #[arg(long, value_name = "FILE")]
    pub profiles: Option<PathBuf>,
    /// Units of the files: natural (t in t_s, z and h in H) or si (s, m) [default: natural].
    #[arg(long, value_enum)]
    pub units: Option<DataUnits>,
    /// T_d as the solution's solver found it (in the files' time unit) [default: the first row
    /// with h < H].
    #[arg(long, allow_hyphen_values = true)]
    pub delay_time: Option<f64>,
    /// Grids of the continuum reference: "N1,N2,..." increasing, ratio >= 1.3
    /// [default: 500,1000,2000,4000].
    #[arg(long, value_name = "N1,N2,...")]
    pub reference_cells: Option<String>,
    /// Transport of the continuum reference: muscl (second order; its bars are narrow enough to
    /// judge by) or upwind (the paper's) [default: muscl]. The same-grid reference uses the
    /// case's `--transport`, the solution's own discretisation.
    #[arg(long, value_enum)]
    pub reference_transport: Option<TransportKind>,
    /// Grid of the continuum reference: material (cells that move with the gel; h(t) and T_d
    /// converge at second order, docs/model.md "The material grid") or fixed (with
    /// --reference-transport) [default: material; fixed when --reference-transport is given].
    #[arg(long, value_enum)]
    pub reference_grid: Option<crate::physics::GridKind>,
    /// Tolerance of the continuum reference on the material grid [H for h, t_s for T_d]: its
    /// grids, rtol and backend are then chosen as `gelcollapse reference` chooses them, and its
    /// values and bars are the ones that command gives [default: 1e-5, unless
    /// --reference-cells names the grids].
    #[arg(long, value_name = "TOL", allow_hyphen_values = true)]
    pub reference_tol: Option<f64>,
    /// Backend of the continuum reference: cvode or ida [default: cvode].
    #[arg(long, value_enum)]
    pub solver: Option<SolverKind>,
    /// Relative tolerance of the continuum reference [default: 1e-8].
    #[arg(long, allow_hyphen_values = true)]
    pub rtol: Option<f64>,
    /// Most rows of h compared (evenly spaced) [default: 400].
    #[arg(long)]
    pub max_times: Option<usize>,
    /// Folder of the reference cache [default: $XDG_CACHE_HOME/gelcollapse/references or
    /// ~/.cache/gelcollapse/references].
    #[arg(long, value_name = "DIR")]
    pub cache: Option<PathBuf>,
    /// Compute the references afresh and store nothing.
    #[arg(long)]
    pub no_cache: bool,
    /// Reference grids run at once [default: the number of cores].
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Output folder, overwrite and configuration file.
    #[command(flatten)]
    pub folder: FolderArgs,
    /// Refused with its reason: the solution's grid is that of its profiles, the reference's
    /// is `--reference-cells`.
    #[arg(
        long = "cells",
        id = "cells_refused",
        hide = true,
        allow_hyphen_values = true
    )]
    pub cells_refused: Option<String>,
}

/// Why `--cells` has no place on `compare`'s command line.
pub const CELLS_REFUSED: &str = "invalid `--cells`: compare reads the solution's grid from the \
    rows of its --profiles file (one row per cell and time), and the continuum reference takes \
    its grids from --reference-cells N1,N2,...; leave --cells out";

/// The reference settings and the solution of a command line; every bad input at once.
pub fn resolve(args: &CompareArgs) -> Result<(CompareConfig, Solution, PathBuf), CliError> {
    let (settings, mut errors) = match settings(args) {
        Ok(s) => (Some(s), Vec::new()),
        Err(e) => (None, e),
    };
    let file = args.folder.config_file()?;
    let params = resolve_params(&args.physics, &file);
    let scales = Units::new(params.height, params.stokes_speed);
    let solution = Solution::read(
        &args.solution,
        args.profiles.as_deref(),
        args.units.unwrap_or(DataUnits::Natural),
        &scales,
        args.delay_time,
    )
    .map_err(|e| errors.push(e))
    .ok();
    match (settings, solution) {
        (Some((config, out)), Some(solution)) if errors.is_empty() => Ok((config, solution, out)),
        _ => Err(CliError::Input(errors.join("\n"))),
    }
}

/// The reference settings of a command line (every flag but the solution's files) and the
/// output folder, or every bad input.
pub fn settings(args: &CompareArgs) -> Result<(CompareConfig, PathBuf), Vec<String>> {
    let file = args.folder.config_file().map_err(|e| vec![e.to_string()])?;
    let params = resolve_params(&args.physics, &file);
    let mut errors = Vec::new();
    if args.cells_refused.is_some() {
        errors.push(CELLS_REFUSED.to_string());
    }
    if let Err(e) = params.check() {
        errors.push(e.to_string());
    }
    let spec = args
        .reference_cells
        .as_deref()
        .unwrap_or("500,1000,2000,4000");
    let cells: Vec<usize> = match parse_values("reference_cells", spec) {
        Ok(v)
            if v.iter()
                .all(|x| x.fract() == 0.0 && *x >= 16.0 && *x <= 1e7) =>
        {
            v.iter().map(|&x| x as usize).collect()
        }
        Ok(_) => {
            errors.push(format!(
                "invalid `reference_cells` = \"{spec}\": each must be a whole number >= 16"
            ));
            Vec::new()
        }
        Err(e) => {
            errors.push(e);
            Vec::new()
        }
    };
    if !cells.is_empty() {
        if let Err(e) = crate::convergence::check_cells(&cells) {
            errors.push(e.replace("`cells`", "`reference_cells`"));
        }
    }
    let solver = args
        .solver
        .or(file.solver)
        .unwrap_or(crate::convergence::DEFAULT_SOLVER);
    if !matches!(solver, SolverKind::Cvode | SolverKind::Ida) {
        errors.push(format!(
            "invalid `solver` = {}: the reference needs a SUNDIALS backend (cvode or ida)",
            solver.name()
        ));
    }
    let rtol = args
        .rtol
        .or(file.rtol)
        .unwrap_or(crate::convergence::DEFAULT_RTOL);
    errors.extend(relative_tolerance(rtol).map(|e| e.to_string()));
    let max_times = args.max_times.unwrap_or(comparison::DEFAULT_MAX_TIMES);
    if max_times < 2 {
        errors.push(format!("invalid `max_times` = {max_times}: must be >= 2"));
    }
    let reference_grid = args
        .reference_grid
        .unwrap_or(if args.reference_transport.is_some() {
            crate::physics::GridKind::Fixed
        } else {
            crate::physics::GridKind::Material
        });
    let to_tolerance =
        reference_grid == crate::physics::GridKind::Material && args.reference_cells.is_none();
    let reference_tol = match (to_tolerance, args.reference_tol) {
        (true, tol) => {
            let tol = tol.unwrap_or(comparison::DEFAULT_REFERENCE_TOL);
            if let Err(e) = crate::cli::reference::check_tol(tol) {
                errors.push(e.replace("`tol`", "`reference_tol`"));
            }
            for (named, flag) in [
                (args.rtol.or(file.rtol).is_some(), "rtol"),
                (args.solver.or(file.solver).is_some(), "solver"),
            ] {
                if named {
                    errors.push(format!(
                        "`{flag}` is chosen by the reference to its tolerance                          (--reference-tol); name --reference-cells to set it yourself"
                    ));
                }
            }
            Some(tol)
        }
        (false, Some(_)) => {
            errors.push(
                "`reference_tol` applies to the material grid's reference without \
                 --reference-cells: the grids named are run as given"
                    .into(),
            );
            None
        }
        (false, None) => None,
    };
    if !errors.is_empty() {
        return Err(errors);
    }
    let finest = crate::physics::Params {
        cells: *cells.last().expect("checked"),
        ..params.clone()
    };
    let out = args
        .folder
        .out_or_default(file.out.clone(), "compare", &finest);
    let cache = if args.no_cache {
        None
    } else {
        args.cache.clone().or_else(cache::default_folder)
    };
    let config = CompareConfig {
        // The end and output times are the solution's, set by the comparison.
        case: RunConfig {
            params,
            solver: SolverSettings {
                kind: solver,
                rtol,
                atol: crate::convergence::DEFAULT_ATOL,
                ..SolverSettings::default()
            },
            ..RunConfig::default()
        },
        jobs: super::converge::default_jobs(args.jobs, cells.len()),
        reference_cells: cells,
        reference_transport: args.reference_transport.unwrap_or(TransportKind::Muscl),
        reference_grid,
        max_times,
        reference_tol,
        reference_runs: (!args.no_cache)
            .then(|| match &args.cache {
                Some(d) => Some(d.join("reference-runs")),
                None => crate::reference::cache::default_folder(),
            })
            .flatten(),
        cache,
    };
    Ok((config, out))
}

/// The text table of a comparison.
pub fn table(c: &Comparison) -> String {
    let k = &c.continuum;
    let source = k.source();
    let mut s = format!(
        "against the continuum ({source}{}):\n",
        if k.cached { ", cached" } else { "" }
    );
    s += &format!(
        "  h: max |h - h_ref| = {:.3e} H, rms {:.3e} H over {} rows; reference bar up to {:.3e} H; \
         {} rows judged, {} within the bar (cannot be judged)\n",
        k.max_abs_h, k.rms_h, c.compared, k.max_bar, k.judged, k.not_judged
    );
    if let Some(d) = &k.delay {
        s += &format!(
            "  T_d: {:.6} t_s against {:.6} +- {:.2e} t_s: error {:+.3e} t_s{}{}\n",
            d.t_d,
            d.t_d_ref,
            d.bar,
            d.error,
            if d.sample_gap > 0.0 {
                format!(" (T_d from the rows, to within {:.2e} t_s)", d.sample_gap)
            } else {
                String::new()
            },
            if d.judged {
                String::new()
            } else {
                format!("\n    {}", comparison::delay_not_judged(d))
            }
        );
    }
    if let Some(p) = k.phi_l1.iter().max_by(|a, b| a.l1.total_cmp(&b.l1)) {
        s += &format!(
            "  phi: largest L1 error {:.3e} H at t = {} (the reference's own there: {:.3e} H; \
             every profile's in compare.json)\n",
            p.l1, p.t, p.reference_l1
        );
    }
    if let Some(g) = &c.same_grid {
        let e = &g.errors;
        s += &format!(
            "against {} (rtol {:e}) on the same {} cells: max |h - h_ref| = {:.3e} H, max L1 \
             phi {:.3e} H, max |phi - phi_ref| = {:.3e}{}\n",
            g.solver.to_uppercase(),
            g.rtol,
            g.cells,
            e.max_h,
            e.max_phi_l1,
            e.max_phi_max,
            e.delay
                .map(|d| format!(
                    ", |T_d - T_d_ref| = {d:.3e} t_s{}",
                    if g.delay_estimated {
                        " (T_d from the rows)"
                    } else {
                        ""
                    }
                ))
                .unwrap_or_default()
        );
    }
    for n in &c.notes {
        s += &format!("note: {n}\n");
    }
    s
}

/// What compare.json holds.
pub fn json_value(config: &CompareConfig, c: &Comparison) -> serde_json::Value {
    serde_json::json!({
        "program": "gelcollapse",
        "version": version(),
        "params": &config.case.params,
        "reference": {
            "cells": &c.continuum.reference_cells,
            "tol": config.reference_tol,
            "converged": c.continuum.reference_converged,
            "grid": config.reference_grid,
            "transport": config.reference_transport,
            "limiter": config.case.params.limiter,
            "solver": config.case.solver.kind.name(),
            "rtol": config.case.solver.rtol,
            "atol": config.case.solver.atol,
            "method": "h and T_d: Richardson extrapolation of the reference grids with GCI_fine \
                       (Celik et al. 2008) as the bar; a difference within the bar is not \
                       judged. phi: L1 against the finest grid mapped onto the solution's grid. \
                       same_grid: validate's IDA (CVODE for WENO5) reference on the solution's grid",
        },
        "comparison": c,
    })
}

/// Runs the command.
pub fn execute(args: &CompareArgs) -> Result<(), CliError> {
    let (config, solution, out) = resolve(args)?;
    let _lock = super::folder::lock(&out, "compare")?;
    let claim = super::folder::claim_command(
        &out,
        "compare",
        &config,
        args.folder.force,
        &[
            Some(args.solution.as_path()),
            args.profiles.as_deref(),
            args.folder.config.as_deref(),
        ]
        .into_iter()
        .flatten()
        .collect::<Vec<_>>(),
    )?;
    crate::say!(
        "gelcollapse {} compare: {} rows of h{}, phi0 = {}, U = {}",
        version(),
        solution.t.len(),
        solution
            .profiles
            .as_ref()
            .map(|p| format!(", {} profiles on {} cells", p.times.len(), p.cells()))
            .unwrap_or_default(),
        config.case.params.phi0,
        config.case.params.u
    );
    let c = comparison::compare(&solution, &config, &AtomicBool::new(false), |line| {
        crate::say!("  {line}")
    })
    .map_err(CliError::Failed)?;
    super::console::out_text(&table(&c));

    let json = out.join("compare.json");
    let text = serde_json::to_string_pretty(&json_value(&config, &c)).expect("JSON serialises");
    write_atomic(&json, format!("{text}\n").as_bytes())
        .map_err(|e| CliError::Failed(format!("cannot write {}: {e}", json.display())))?;

    let h = &c.continuum.h;
    let col = |f: fn(&comparison::HPoint) -> f64| h.iter().map(f).collect::<Vec<f64>>();
    let (t, hv, href, bar, err) = (
        col(|p| p.t),
        col(|p| p.h),
        col(|p| p.h_ref),
        col(|p| p.bar),
        col(|p| p.error),
    );
    let csv = out.join("compare.csv");
    tables::write_columns(
        &csv,
        &["t", "h", "h_ref", "bar", "error"],
        &[&t, &hv, &href, &bar, &err],
    )
    .map_err(|e| CliError::Failed(format!("cannot write {}: {e}", csv.display())))?;

    let pts = |y: &[f64]| t.iter().copied().zip(y.iter().copied()).collect::<Vec<_>>();
    let neg: Vec<f64> = bar.iter().map(|b| -b).collect();
    let (blue, red, grey) = (
        RGBColor(31, 119, 180),
        RGBColor(214, 39, 40),
        RGBColor(120, 120, 120),
    );
    let chart = Chart {
        title: format!(
            "Solution against the converged reference: phi0 = {}, U = {}",
            config.case.params.phi0, config.case.params.u
        ),
        panels: vec![
            Panel::new(
                "t / t_s",
                "h / H",
                vec![
                    Series::new(
                        "reference (extrapolated)",
                        pts(&href),
                        blue,
                        LineStyle::Solid,
                    ),
                    Series::new("solution", pts(&hv), red, LineStyle::Dashed),
                ],
            ),
            Panel::new(
                "t / t_s",
                "h - h_ref / H",
                vec![
                    Series::new("error", pts(&err), red, LineStyle::SolidWithMarkers),
                    Series::new("reference bar (GCI)", pts(&bar), grey, LineStyle::Dashed),
                    Series::new("", pts(&neg), grey, LineStyle::Dashed),
                ],
            ),
        ],
        rows: vec![1, 1],
        height: 800,
        ..Chart::default()
    };
    let png = out.join("compare.png");
    chart::render(&chart, &png).map_err(|e| CliError::Failed(e.to_string()))?;
    claim.finish(&[json, csv, png.clone(), png.with_extension("svg")])?;
    crate::say!("results in {}", out.display());
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    fn args(extra: &[&str]) -> CompareArgs {
        let mut line = vec!["gelcollapse", "compare", "--solution", "interface.csv"];
        line.extend(extra);
        match super::super::Cli::try_parse_from(line).unwrap().command {
            super::super::Command::Compare(a) => a,
            _ => unreachable!(),
        }
    }

    #[test]
    fn cells_is_refused_with_where_the_grid_comes_from() {
        let e = settings(&args(&["--cells", "200"])).unwrap_err();
        assert_eq!(e, [CELLS_REFUSED]);
        for words in ["--profiles", "--reference-cells", "leave --cells out"] {
            assert!(CELLS_REFUSED.contains(words), "{words}");
        }
        assert!(settings(&args(&[])).is_ok());
    }

    #[test]
    fn a_delay_error_within_the_bar_says_what_to_do() {
        // A reported case: error +4.733e-3 t_s, T_d from the rows to within 4.83e-3 t_s.
        let d = comparison::DelayPoint {
            t_d: 0.048,
            sample_gap: 4.83e-3,
            t_d_ref: 0.048 - 4.733e-3,
            bar: 2e-7,
            error: 4.733e-3,
            judged: false,
        };
        let text = comparison::delay_not_judged(&d);
        for words in ["rows denser in time", "--delay-time", "spacing of the rows"] {
            assert!(text.contains(words), "no {words:?} in {text}");
        }
        let coarse_reference = comparison::DelayPoint {
            sample_gap: 0.0,
            bar: 1e-2,
            ..d
        };
        let text = comparison::delay_not_judged(&coarse_reference);
        assert!(text.contains("--reference-cells"), "{text}");
    }
}
