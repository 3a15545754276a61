//! `gelcollapse converge`: one case on a grid sequence, with observed orders, extrapolated
//! values and grid convergence indices ([`crate::convergence`]).
// The doc comments of the flags below are their --help text, written for a terminal: units in
// brackets such as [t_s] and placeholders such as <FILE> are not rustdoc links or HTML.
#![allow(rustdoc::broken_intra_doc_links, rustdoc::invalid_html_tags)]

use super::args::{CaseArgs, FolderArgs, PhysicsArgs, RunArgs, SolverArgs, ToleranceArgs};
use super::config::resolve_run_with;
use super::progress::fraction;
use super::times::parse_values;
use super::CliError;
use crate::convergence::{self, report, Settings, StudyConfig};
use crate::integrators::SolverKind;
use crate::physics::params::positive;
use crate::simulation::Monitor;
use clap::Args;
use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::io::IsTerminal;
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// Default grids: four (so that the asymptotic range can be checked), ratio 2, a minute or so.
pub const DEFAULT_CELLS: &str = "500,1000,2000,4000";
/// Default output times [t_s] (clipped to t_end; t_end is always added).
pub const DEFAULT_TIMES: &str = "0.5,1,2,4";

/// Flags of `gelcollapse converge` (the case flags are those of `run`).
#[derive(Debug, Default, Clone, Args)]
#[command(args_override_self = true)]
// The physics flags' single `--cells` gives way to the grid list below.
#[command(mut_arg("cells", |a| a.long("single-cells").hide(true)))]
#[command(mut_arg("out", |a| a.help("Output folder [default: results/converge_phi0-<phi0>_U-<U>_N-<finest>]")))]
#[command(mut_arg("rtol", |a| a.help("Relative tolerance; tight, so that the time error stays far below the space error [default: 1e-8]")))]
#[command(mut_arg("atol", |a| a.help("Absolute tolerance on phi [default: 1e-10]")))]
#[command(mut_arg("max_steps", |a| a.help("Step budget per grid [default: 1e8]")))]
#[command(mut_arg("times", |a| a.help("Output times [t_s] whose h is followed: \"T1,T2,...\" or \"START:STOP:COUNT\" [default: 0.5,1,2,4 up to t_end, and t_end]")))]
pub struct ConvergeArgs {
    /// Physical inputs, end time and the output times whose h is followed.
    #[command(flatten)]
    pub case: CaseArgs,
    /// Grids: cell counts "N1,N2,..." in increasing order, each ratio N_(i+1)/N_i >= 1.3
    /// (Celik et al. 2008); four or more grids let the asymptotic range be checked
    /// [default: 500,1000,2000,4000].
    #[arg(long = "cells", id = "grid_cells", value_name = "N1,N2,...")]
    pub grids: Option<String>,
    /// SUNDIALS backend: cvode (the reduced ODE) or ida (the DAE) [default: cvode].
    #[arg(long, value_enum)]
    pub solver: Option<SolverKind>,
    /// Tolerances and step budget per grid.
    #[command(flatten)]
    pub tolerances: ToleranceArgs,
    /// Formal order of the scheme, used with two grids (Fs = 3) and for the asymptotic check on
    /// three grids.
    #[arg(long, allow_hyphen_values = true)]
    pub assumed_order: Option<f64>,
    /// Grids run at once [default: the number of cores, at most the number of grids].
    #[arg(long)]
    pub jobs: Option<usize>,
    /// No progress bars (drawn only on a terminal anyway).
    #[arg(long)]
    pub no_progress: bool,
    /// Folder of the cached grid runs: a study run again, or with grids added, runs only the
    /// grids not in it [default: $XDG_CACHE_HOME or ~/.cache, gelcollapse/converge-runs;
    /// results/converge-cache without either].
    #[arg(long, value_name = "DIR", conflicts_with = "no_cache")]
    pub cache: Option<PathBuf>,
    /// Neither read nor write the cache.
    #[arg(long)]
    pub no_cache: bool,
    /// Output folder, overwrite and configuration file.
    #[command(flatten)]
    pub folder: FolderArgs,
}

/// The cache folder without a user cache folder.
pub const FALLBACK_CACHE: &str = "results/converge-cache";

/// The cache of `--cache`, else the default one (None with `--no-cache`).
pub fn cache_of(args: &ConvergeArgs) -> Option<PathBuf> {
    (!args.no_cache).then(|| {
        args.cache
            .clone()
            .or_else(convergence::runs::default_folder)
            .unwrap_or_else(|| FALLBACK_CACHE.into())
    })
}

/// The validated study and output folder of a `converge` command line.
pub fn resolve(args: &ConvergeArgs) -> Result<(StudyConfig, PathBuf), CliError> {
    let spec = args.grids.as_deref().unwrap_or(DEFAULT_CELLS);
    let raw = parse_values("cells", spec).map_err(CliError::Input)?;
    let mut cells = Vec::new();
    for x in raw {
        if !(x.fract() == 0.0 && x >= crate::physics::params::MIN_CELLS as f64 && x <= 1e9) {
            return Err(CliError::Input(format!(
                "invalid `cells` = {x}: each must be a whole number >= {}",
                crate::physics::params::MIN_CELLS
            )));
        }
        cells.push(x as usize);
    }
    convergence::check_cells(&cells).map_err(CliError::Input)?;
    // The configuration file's keys count as flags do (flags win), so read it here for the
    // keys whose defaults differ from `run`'s.
    let file = args.folder.config_file()?;
    let solver = args
        .solver
        .or(file.solver)
        .unwrap_or(convergence::DEFAULT_SOLVER);
    if !matches!(solver, SolverKind::Cvode | SolverKind::Ida) {
        return Err(CliError::Input(format!(
            "invalid `solver` = {}: converge needs a SUNDIALS backend whose time error is \
             controlled (cvode or ida)",
            solver.name()
        )));
    }
    let t_end = args.case.t_end.or(file.t_end).unwrap_or(4.0);
    let times = match (&args.case.times, &file.times) {
        (Some(t), _) => Some(t.clone()),
        (None, Some(_)) => None,
        (None, None) => Some({
            let list: Vec<String> = parse_values("times", DEFAULT_TIMES)
                .expect("valid default")
                .into_iter()
                .filter(|&t| t <= t_end)
                .map(|t| t.to_string())
                .collect();
            if list.is_empty() {
                t_end.to_string()
            } else {
                list.join(",")
            }
        }),
    };
    let tol = &args.tolerances;
    let run_args = RunArgs {
        case: CaseArgs {
            physics: PhysicsArgs {
                cells: Some(cells[0]),
                ..args.case.physics.clone()
            },
            t_end: args.case.t_end,
            times,
        },
        integrator: SolverArgs {
            solver: Some(solver),
            tolerances: ToleranceArgs {
                rtol: Some(tol.rtol.or(file.rtol).unwrap_or(convergence::DEFAULT_RTOL)),
                atol: Some(tol.atol.or(file.atol).unwrap_or(convergence::DEFAULT_ATOL)),
                max_steps: tol.max_steps,
            },
            ..SolverArgs::default()
        },
        out: args.folder.out.clone(),
        ..RunArgs::default()
    };
    let file_out = file.out.clone();
    let (mut case, _) = resolve_run_with(&run_args, file)?;
    // The debris peak is read at t = 1 t_s (or t_end): make it an output time.
    let t_debris = convergence::observables::debris_time(case.t_end);
    if !case.times.iter().any(|&t| (t - t_debris).abs() < 1e-12) {
        case.times.push(t_debris);
        case.times.sort_by(f64::total_cmp);
    }
    if let Some(p) = args.assumed_order {
        if let Some(e) = positive("assumed_order", p, "") {
            return Err(CliError::Input(e.to_string()));
        }
    }
    let settings = Settings {
        assumed_order: args.assumed_order,
        ..Settings::default()
    };
    let finest = *cells.last().expect("checked");
    let finest_case = crate::physics::Params {
        cells: finest,
        ..case.params.clone()
    };
    let out = args
        .folder
        .out_or_default(file_out, "converge", &finest_case);
    Ok((
        StudyConfig {
            case,
            cells,
            settings,
        },
        out,
    ))
}

/// Grids run at once: `jobs`, or the number of cores, at most the number of grids.
pub fn default_jobs(jobs: Option<usize>, grids: usize) -> usize {
    jobs.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
        .clamp(1, grids.max(1))
}

/// One grid's bar (simulated time on the log axis of `run`'s bar).
struct GridMonitor {
    bar: ProgressBar,
    cells: usize,
    t_end: f64,
    steps: u64,
    last_draw: Instant,
}

impl Monitor for GridMonitor {
    fn on_step(&mut self, t: f64, _phi: &[f64]) {
        self.steps += 1;
        if self.last_draw.elapsed() >= Duration::from_millis(100) || t >= self.t_end {
            self.last_draw = Instant::now();
            self.bar
                .set_position((fraction(t, self.t_end) * 10_000.0) as u64);
            self.bar.set_message(format!(
                "N = {:>6}: t = {t:.3e} / {} t_s, {} steps",
                self.cells, self.t_end, self.steps
            ));
        }
    }
}

/// Runs the command.
pub fn execute(args: &ConvergeArgs) -> Result<(), CliError> {
    let (cfg, out) = resolve(args)?;
    let _lock = super::folder::lock(&out, "converge")?;
    let claim = super::folder::claim_command(
        &out,
        "converge",
        &cfg,
        args.folder.force,
        args.folder.config.as_deref().as_slice(),
    )?;
    let p = &cfg.case.params;
    let s = &cfg.case.solver;
    crate::say!(
        "gelcollapse {} converge: phi0 = {}, U = {}, t_end = {} t_s, grids {:?}, {} rtol {:e} \
         atol {:e}",
        crate::io::summary::version(),
        p.phi0,
        p.u,
        cfg.case.t_end,
        cfg.cells,
        s.kind.name(),
        s.rtol,
        s.atol
    );
    let jobs = default_jobs(args.jobs, cfg.cells.len());
    let draw = !args.no_progress && std::io::stdout().is_terminal();
    let multi = MultiProgress::with_draw_target(if draw {
        ProgressDrawTarget::stdout()
    } else {
        ProgressDrawTarget::hidden()
    });
    let style = ProgressStyle::with_template("[{elapsed_precise}] [{bar:30}] (log time) {msg}")
        .expect("a valid template")
        .progress_chars("=> ");
    let bars: Vec<ProgressBar> = cfg
        .cells
        .iter()
        .map(|&n| {
            let b = multi.add(ProgressBar::new(10_000));
            b.set_style(style.clone());
            b.set_message(format!("N = {n:>6}: waiting"));
            b
        })
        .collect();
    let cache = cache_of(args);
    let summaries =
        convergence::runs::run_summaries(&cfg, jobs, cache.as_deref(), |i| GridMonitor {
            bar: bars[i].clone(),
            cells: cfg.cells[i],
            t_end: cfg.case.t_end,
            steps: 0,
            last_draw: Instant::now(),
        })
        .map_err(CliError::Input)?;
    for b in &bars {
        b.finish_and_clear();
    }
    let study = convergence::runs::analyse(&cfg, &summaries);
    let held = study.grids.iter().filter(|g| g.cached).count();
    if held > 0 {
        crate::say!(
            "{held} of {} grids read from the cache {}",
            study.grids.len(),
            cache
                .as_ref()
                .map_or(String::new(), |d| d.display().to_string())
        );
    }
    super::console::out_text(&report::table(&study));
    let written = report::write_all(&study, &out).map_err(CliError::Failed)?;
    claim.finish(&written)?;
    crate::say!("results in {} ({} files)", out.display(), written.len());
    let failed: Vec<String> = study
        .grids
        .iter()
        .filter_map(|g| g.failure.as_ref().map(|f| format!("N = {}: {f}", g.cells)))
        .collect();
    if failed.is_empty() {
        Ok(())
    } else {
        Err(CliError::Failed(format!(
            "{} of {} grids failed ({}); their values are left out of the estimates",
            failed.len(),
            study.grids.len(),
            failed.join("; ")
        )))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_and_a_configuration_file_resolve_to_a_cvode_study() {
        let (cfg, out) = resolve(&ConvergeArgs::default()).unwrap();
        assert_eq!(cfg.cells, vec![500, 1000, 2000, 4000]);
        assert_eq!(cfg.case.solver.kind, SolverKind::Cvode);
        assert_eq!((cfg.case.solver.rtol, cfg.case.solver.atol), (1e-8, 1e-10));
        assert_eq!(cfg.case.plan().times(), &[0.5, 1.0, 2.0, 4.0]);
        assert!(out.ends_with("converge_phi0-0.25_U-30_N-4000"), "{out:?}");
        // A file's t_end below the default output times clips them (and adds the debris time).
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("c.toml");
        std::fs::write(&file, "t_end = 1.5\nphi0 = 0.3\n").unwrap();
        let args = ConvergeArgs {
            folder: FolderArgs {
                config: Some(file),
                ..FolderArgs::default()
            },
            grids: Some("100,200,400".into()),
            ..ConvergeArgs::default()
        };
        let (cfg, _) = resolve(&args).unwrap();
        assert_eq!(cfg.case.plan().times(), &[0.5, 1.0, 1.5]);
        assert_eq!(cfg.case.params.phi0, 0.3);
    }
}
