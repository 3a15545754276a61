//! The command line: `gelcollapse run`, `velocity`, `sweep`, `merge`, ... and `converge`.
//!
//! Exit codes: 0 success, 1 a run that failed (outputs up to the failure are written), 2 bad input
//! (including a refused checkpoint), 128 + signal for a run interrupted by SIGINT/SIGTERM (its
//! checkpoint is written).

pub mod args;
pub mod command;
pub mod compare;
pub mod config;
pub mod console;
pub mod converge;
pub mod default_grid;
pub mod docs;
pub mod error;
pub mod figures;
pub mod fit;
pub mod folder;
pub mod progress;
pub mod reference;
pub mod reproduce;
pub mod resume;
pub mod run;
pub mod sensitivity;
pub mod signals;
pub mod sweep;
pub mod times;
pub mod validate;
pub mod velocity;

pub use command::{Cli, Command};
pub use error::CliError;
pub use signals::{announce_signals, signal_name, STOP_SIGNALS};

/// Runs a parsed command line.
pub fn execute(cli: Cli) -> Result<(), CliError> {
    let figures = crate::io::chart::FigureOptions {
        size_in: cli.figure_size,
        dpi: cli.dpi.unwrap_or(crate::io::chart::BASE_DPI),
    };
    figures.check().map_err(CliError::Input)?;
    crate::io::chart::set_figure_options(figures);
    match cli.command {
        Command::Run(args) => run::execute(&args),
        Command::Velocity(args) => velocity::execute(&args),
        Command::Sweep(args) => sweep::execute(&args),
        Command::Merge(args) => sweep::execute_merge(&args),
        Command::Figures(args) => figures::execute(&args),
        Command::Reproduce(args) => reproduce::execute(&args),
        Command::Validate(args) => validate::execute(&args),
        Command::Resume(args) => resume::execute(&args),
        Command::Converge(args) => converge::execute(&args),
        Command::Sensitivity(args) => sensitivity::execute(&args),
        Command::Reference(args) => reference::execute(&args),
        Command::Compare(args) => compare::execute(&args),
        Command::Fit(args) => fit::execute(&args),
        Command::Docs(args) => docs::execute(&args),
    }
}
