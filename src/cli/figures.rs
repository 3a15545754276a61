//! `gelcollapse figures`: the paper's Figs. 1-3 as PNG, SVG and CSV.
// The doc comments of the flags below are their --help text, written for a terminal: units in
// brackets such as [t_s] and placeholders such as <FILE> are not rustdoc links or HTML.
#![allow(rustdoc::broken_intra_doc_links, rustdoc::invalid_html_tags)]

use super::CliError;
use crate::figures::{make_figures, FigureSettings};
use crate::integrators::SolverKind;
use crate::physics::params::relative_tolerance;
use crate::simulation::SolverSettings;
use clap::Args;
use std::path::PathBuf;

/// Flags of `gelcollapse figures`.
#[derive(Debug, Clone, Args)]
#[command(args_override_self = true)]
pub struct FiguresArgs {
    /// Output folder [default: results/figures].
    #[arg(long, default_value = "results/figures")]
    pub out: PathBuf,
    /// Cells N of every run.
    #[arg(long, default_value_t = 1000)]
    pub cells: usize,
    /// Time integrator of every run.
    #[arg(long, value_enum, default_value = "ida")]
    pub solver: SolverKind,
    /// SUNDIALS relative tolerance.
    #[arg(long, default_value_t = 1e-6, allow_hyphen_values = true)]
    pub rtol: f64,
    /// Reduced grids of cases (a quick look, and the tests).
    #[arg(long)]
    pub quick: bool,
    /// Write into an output folder that holds another run's or command's outputs, or figures
    /// of other inputs (only this command's old files are removed).
    #[arg(long)]
    pub force: bool,
    /// Runs at once [default: the number of cores].
    #[arg(long)]
    pub jobs: Option<usize>,
}

/// Runs the command.
pub fn execute(args: &FiguresArgs) -> Result<(), CliError> {
    // Every bad field at once (only the first was reported).
    let mut errors = Vec::new();
    if !(crate::physics::params::MIN_CELLS..=crate::physics::params::MAX_CELLS)
        .contains(&args.cells)
    {
        errors.push(format!(
            "invalid `cells` = {}: must be {} <= cells <= {}",
            args.cells,
            crate::physics::params::MIN_CELLS,
            crate::physics::params::MAX_CELLS
        ));
    }
    check_rtol_and_jobs(errors, args.rtol, args.jobs)?;
    let _lock = super::folder::lock(&args.out, "figures")?;
    // The identity leaves out --jobs (it changes no output).
    let inputs = (args.cells, args.solver, args.rtol, args.quick);
    let claim = super::folder::claim_command(&args.out, "figures", &inputs, args.force, &[])?;
    let settings = FigureSettings {
        cells: args.cells,
        solver: SolverSettings {
            kind: args.solver,
            rtol: args.rtol,
            ..SolverSettings::default()
        },
        quick: args.quick,
        transport: Default::default(),
        grid: Default::default(),
        jobs: args
            .jobs
            .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get())),
    };
    let files = make_figures(&settings, &args.out).map_err(|e| CliError::Failed(e.to_string()))?;
    claim.finish(&files)?;
    crate::say!("{} files in {}", files.len(), args.out.display());
    Ok(())
}

/// The checks `figures` and `reproduce` share, after their own (`errors`): every bad field at
/// once, or `Ok`.
pub(super) fn check_rtol_and_jobs(
    mut errors: Vec<String>,
    rtol: f64,
    jobs: Option<usize>,
) -> Result<(), CliError> {
    errors.extend(relative_tolerance(rtol).map(|e| e.to_string()));
    if let Some(j) = jobs {
        if !(1..=super::sweep::MAX_JOBS).contains(&j) {
            errors.push(format!(
                "invalid `jobs` = {j}: must be 1 <= jobs <= {}",
                super::sweep::MAX_JOBS
            ));
        }
    }
    if errors.is_empty() {
        Ok(())
    } else {
        Err(CliError::Input(errors.join("\n")))
    }
}
