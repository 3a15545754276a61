//! `gelcollapse reference`: h at given times and T_d to a requested tolerance, with error bars
//! the program derives (src/reference/): reference.json, reference.csv and a convergence plot.
// The doc comments of the flags below are their --help text, written for a terminal: units in
// brackets such as [t_s] and placeholders such as <FILE> are not rustdoc links or HTML.
#![allow(rustdoc::broken_intra_doc_links, rustdoc::invalid_html_tags)]

use super::args::{CaseArgs, FolderArgs};
use super::config::resolve_params;
use super::CliError;
use crate::io::atomic::write_atomic;
use crate::io::chart::{self, Chart, LineStyle, Panel, Series};
use crate::reference::{self, cache::Cache, Reference, Request};
use clap::Args;
use std::path::PathBuf;
use std::time::Duration;

/// Flags of `gelcollapse reference`.
#[derive(Debug, Default, Clone, Args)]
#[command(args_override_self = true)]
#[command(mut_arg("out", |a| a.help("Output folder [default: results/reference_phi0-<phi0>_U-<U>_N-<cells>]")))]
#[command(mut_arg("times", |a| a.help("Times of h [t_s], each 0 < t <= t_end: \"START:STOP:COUNT\" or \"T1,T2,...\" [default: 0.5, 1, 2, 3 times t_end/4]")))]
pub struct ReferenceArgs {
    /// Physical inputs, end time and the times of h.
    #[command(flatten)]
    pub case: CaseArgs,
    /// Largest error bar accepted, in H for h and t_s for T_d, 1e-8 <= TOL < 0.1.
    #[arg(long, allow_hyphen_values = true)]
    pub tol: Option<f64>,
    /// Observables: h (at --times), T_d, or both [default: h,T_d].
    #[arg(long)]
    pub observables: Option<String>,
    /// Wall-time budget [s], > 0: a grid predicted to overrun it is not started [default: 600].
    #[arg(long, allow_hyphen_values = true)]
    pub budget: Option<f64>,
    /// Folder of the cached runs, shared between calls [default: $XDG_CACHE_HOME or
    /// ~/.cache, gelcollapse/reference-runs; results/reference-cache without either].
    #[arg(long)]
    pub cache: Option<PathBuf>,
    /// Neither read nor write the cache.
    #[arg(long)]
    pub no_cache: bool,
    /// Output folder, overwrite and configuration file.
    #[command(flatten)]
    pub folder: FolderArgs,
}

/// The cache folder without a user cache folder.
pub const FALLBACK_CACHE: &str = "results/reference-cache";

/// The cache of `--cache`, else the default one (None with `--no-cache`).
pub fn cache_of(args: &ReferenceArgs) -> Option<Cache> {
    (!args.no_cache).then(|| {
        Cache::new(
            &args
                .cache
                .clone()
                .or_else(crate::reference::cache::default_folder)
                .unwrap_or_else(|| FALLBACK_CACHE.into()),
        )
    })
}

/// Why `tol` cannot be a reference's tolerance.
pub fn check_tol(tol: f64) -> Result<(), String> {
    if tol.is_finite() && (1e-8..0.1).contains(&tol) {
        return Ok(());
    }
    Err(format!(
        "invalid `tol` = {}: must be 1e-8 <= tol < 0.1 [H for h, t_s for T_d] (below 1e-8 the \
         time integrator's noise, at rtol >= 1e-12, cannot be held below TOL/100)",
        crate::physics::scales::compact(tol)
    ))
}

/// Checks every flag, naming every problem at once.
pub fn resolve(
    args: &ReferenceArgs,
    file: &super::config::ConfigFile,
) -> Result<Request, CliError> {
    let params = resolve_params(&args.case.physics, file);
    let mut errors = Vec::new();
    let f = &args.case.physics;
    for (given, flag) in [
        (f.cells.is_some(), "--cells"),
        (f.transport.is_some(), "--transport"),
        (f.limiter.is_some(), "--limiter"),
        (f.grid.is_some(), "--grid"),
    ] {
        if given {
            errors.push(format!(
                "{flag} does not apply: a reference chooses its own grids (the material grid, \
                 from 6/zeta cells, refined until the bars meet --tol); `converge` studies grids \
                 of your choice"
            ));
        }
    }
    if let Err(e) = params.check() {
        errors.push(e.to_string());
    }
    let t_end = args.case.t_end.or(file.t_end).unwrap_or(4.0);
    let times = match &args.case.times {
        Some(spec) => super::times::parse_times(spec).and_then(|t| {
            if t.iter().all(|&x| x > 0.0 && x <= t_end) && t.windows(2).all(|w| w[0] < w[1]) {
                Ok(t)
            } else {
                Err(format!(
                    "invalid `times` = \"{spec}\": must increase, each 0 < t <= t_end = {t_end}"
                ))
            }
        }),
        None => Ok([0.5, 1.0, 2.0, 3.0]
            .iter()
            .map(|f| f * t_end / 4.0)
            .collect()),
    }
    .unwrap_or_else(|e| {
        errors.push(e);
        Vec::new()
    });
    errors.extend(
        crate::simulation::check_times(t_end, &times)
            .iter()
            .map(|e| e.to_string()),
    );
    if errors.is_empty() {
        // Four grids from the first must fit below the largest (weak gels: zeta ~ 1e-5 H).
        let first = reference::first_grid(&params);
        if reference::grid(first, 3) > reference::MAX_CELLS {
            errors.push(format!(
                "this case needs material grids of N >= 6/zeta = {first} cells and four of them \
                 (to {} cells) exceed the {} a reference runs: its screening length is too \
                 short for a reference solution here (`run --grid fixed` still runs it)",
                reference::grid(first, 3),
                reference::MAX_CELLS
            ));
        }
    }
    let tol = match args.tol {
        None => {
            errors
                .push("--tol is required: the largest error bar accepted, e.g. --tol 1e-4".into());
            f64::NAN
        }
        Some(t) => match check_tol(t) {
            Ok(()) => t,
            Err(e) => {
                errors.push(e);
                f64::NAN
            }
        },
    };
    let (mut want_h, mut want_td) = (false, false);
    for name in args.observables.as_deref().unwrap_or("h,T_d").split(',') {
        match name.trim() {
            "h" => want_h = true,
            "T_d" | "t_d" => want_td = true,
            other => errors.push(format!(
                "invalid `observables`: unknown observable {other:?}: must be h or T_d"
            )),
        }
    }
    let budget = args
        .budget
        .unwrap_or(reference::DEFAULT_BUDGET.as_secs_f64());
    if !(budget.is_finite() && budget > 0.0 && budget <= 1e7) {
        errors.push(format!(
            "invalid `budget` = {budget}: must be 0 < budget <= 1e7 [s of wall time]"
        ));
    }
    if !errors.is_empty() {
        return Err(CliError::Input(errors.join("\n")));
    }
    Ok(Request {
        params,
        t_end,
        times: if want_h { times } else { Vec::new() },
        delay_time: want_td,
        tol,
        budget: Duration::from_secs_f64(budget),
    })
}

/// Stops the grid being run at the first SIGINT/SIGTERM/SIGHUP.
struct Stop(&'static super::run::Signals);

impl crate::simulation::Monitor for Stop {
    fn stop_requested(&mut self) -> bool {
        self.0.first() != 0
    }
}

/// Runs the command.
pub fn execute(args: &ReferenceArgs) -> Result<(), CliError> {
    let file = args.folder.config_file()?;
    let request = resolve(args, &file)?;
    let out = args
        .folder
        .out_or_default(file.out.clone(), "reference", &request.params);
    let _lock = super::folder::lock(&out, "reference")?;
    let claim = super::folder::claim_command(
        &out,
        "reference",
        &request,
        args.folder.force,
        args.folder.config.as_deref().as_slice(),
    )?;
    let cache = cache_of(args);
    let signal = super::run::signal_flag()?;
    crate::say!(
        "gelcollapse {}: reference of phi0 = {}, U = {} to TOL = {:e} on the material grid \
         (first grid {} cells, rtol {:.0e}), budget {} s",
        crate::io::summary::version(),
        request.params.phi0,
        request.params.u,
        request.tol,
        reference::first_grid(&request.params),
        reference::starting_rtol(request.tol),
        request.budget.as_secs_f64()
    );
    let mut progress = |line: &str| crate::say!("  {line}");
    let result = reference::compute(&request, cache.as_ref(), &mut progress, &mut Stop(signal));
    let r = match result {
        Ok(r) => r,
        Err(reference::ReferenceError::Interrupted(n)) => {
            let sig = signal.first();
            return Err(CliError::Interrupted {
                signal: sig,
                message: format!(
                    "interrupted; the {n} grids finished are in the cache{}: the same command \
                     continues from them",
                    cache
                        .as_ref()
                        .map(|c| format!(" {}", c.dir().display()))
                        .unwrap_or_default()
                ),
            });
        }
        Err(e) => return Err(CliError::Failed(e.to_string())),
    };
    let files = write(&out, &request, &r)?;
    claim.finish(&files)?;
    for v in &r.values {
        crate::say!(
            "  {:8} = {:.8} +- {:.2e} {} ({}, N = {:?})",
            v.name,
            v.value,
            v.bar,
            v.unit,
            v.method,
            v.cells
        );
    }
    crate::say!(
        "{} in {:.1} s, {} grids ({} cached): {}; results in {}",
        if r.converged {
            "converged"
        } else {
            "NOT converged"
        },
        r.wall_s,
        r.grids.len(),
        r.grids.iter().filter(|g| g.cached).count(),
        r.stopped,
        out.display()
    );
    if r.converged {
        Ok(())
    } else {
        Err(CliError::Failed(format!(
            "not converged to TOL = {:e} ({}): the best estimates are in {}, labelled \"not \
             converged\"",
            request.tol,
            r.stopped,
            out.display()
        )))
    }
}

/// reference.json, reference.csv and the convergence plot.
fn write(
    out: &std::path::Path,
    request: &Request,
    r: &Reference,
) -> Result<Vec<PathBuf>, CliError> {
    let fail = |p: &std::path::Path, e: &dyn std::fmt::Display| {
        CliError::Failed(format!("cannot write {}: {e}", p.display()))
    };
    let json = out.join("reference.json");
    let text =
        serde_json::to_string_pretty(&json_value(request, r)).expect("a JSON value serialises");
    write_atomic(&json, format!("{text}\n").as_bytes()).map_err(|e| fail(&json, &e))?;
    let csv = out.join("reference.csv");
    let mut text = String::from("observable,t,value,bar,unit,status\n");
    for v in &r.values {
        text += &format!(
            "{},{},{},{},{},{}\n",
            if v.t.is_some() { "h" } else { "T_d" },
            v.t.map(number).unwrap_or_default(),
            number(v.value),
            number(v.bar),
            v.unit,
            status(v.converged)
        );
    }
    write_atomic(&csv, text.as_bytes()).map_err(|e| fail(&csv, &e))?;
    let png = out.join("reference.png");
    chart::render(&convergence_chart(request, r), &png).map_err(|e| fail(&png, &e))?;
    Ok(vec![json, csv, png.clone(), png.with_extension("svg")])
}

/// The status of a value or of the whole reference, in words.
fn status(converged: bool) -> &'static str {
    if converged {
        "converged"
    } else {
        "not converged within budget"
    }
}

/// reference.json's content, with the provenance of every JSON output.
pub fn json_value(request: &Request, r: &Reference) -> serde_json::Value {
    let fields = serde_json::json!({
        "request": request,
        "method": "material grid, solver auto (CVODE to 50 t_s, IDA beyond); grids N0 sqrt(2)^k; \
                   bars: Celik's GCI (Fs 1.25) on four or more grids in the asymptotic range, or the \
                   spread of the last three grids at the time integrator's noise floor, plus the \
                   time error measured at rtol/10 on the finest grid",
        "status": status(r.converged),
        "stopped": r.stopped,
        "rtol": r.rtol,
        "wall_s": r.wall_s,
        "values": r.values.iter().map(|v| {
            let mut o = serde_json::to_value(v).expect("a value serialises");
            o["status"] = status(v.converged).into();
            o
        }).collect::<Vec<_>>(),
        "grids": r.grids,
    });
    crate::io::summary::with_provenance(&request.params, fields)
}

/// A CSV number; empty where it is not finite (a bar never computed).
fn number(x: f64) -> String {
    if x.is_finite() {
        format!("{x:.10e}")
    } else {
        String::new()
    }
}

/// |value(N) - value(finest)| against N, log-log, per observable, with TOL and the N^-2 slope.
fn convergence_chart(request: &Request, r: &Reference) -> Chart {
    let n = r.values.len();
    let mut series: Vec<Series> = r
        .values
        .iter()
        .enumerate()
        .map(|(i, v)| {
            let last = v.values.last().copied().unwrap_or(f64::NAN);
            let pts = v
                .cells
                .iter()
                .zip(&v.values)
                .take(v.values.len().saturating_sub(1))
                .map(|(&c, &x)| (c as f64, (x - last).abs()))
                .collect();
            Series::new(
                format!("{} [{}]", v.name, v.unit),
                pts,
                chart::palette(i, n),
                LineStyle::SolidWithMarkers,
            )
        })
        .collect();
    let cells: Vec<f64> = r.grids.iter().map(|g| g.cells as f64).collect();
    if let (Some(lo), Some(hi)) = (
        cells.iter().copied().reduce(f64::min),
        cells.iter().copied().reduce(f64::max),
    ) {
        series.push(Series::new(
            format!("TOL = {:e}", request.tol),
            vec![(lo, request.tol), (hi, request.tol)],
            plotters::style::RGBColor(120, 120, 120),
            LineStyle::Dashed,
        ));
    }
    Chart::single(
        format!(
            "Reference: phi0 = {}, U = {}, difference to the finest grid",
            request.params.phi0, request.params.u
        ),
        Panel {
            log_x: true,
            log_y: true,
            note: Some(format!(
                "{}: {}",
                if r.converged {
                    "converged"
                } else {
                    "not converged"
                },
                r.stopped
            )),
            ..Panel::new("N (material cells)", "|value(N) - value(finest)|", series)
        },
    )
}
