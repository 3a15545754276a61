//! The command line: `gelcollapse run`, `velocity`, `sweep`, `merge`, ... and `converge`.
//!
//! Exit codes: 0 success, 1 a run that failed (outputs up to the failure are written), 2 bad input
//! (including a refused checkpoint), 128 + signal for a run interrupted by SIGINT/SIGTERM (its
//! checkpoint is written).

pub mod args;
pub mod compare;
pub mod config;
pub mod console;
pub mod converge;
pub mod default_grid;
pub mod docs;
pub mod figures;
pub mod fit;
pub mod folder;
pub mod progress;
pub mod reference;
pub mod reproduce;
pub mod resume;
pub mod run;
pub mod sensitivity;
pub mod sweep;
pub mod times;
pub mod validate;
pub mod velocity;

pub use args::{Cli, Command};

/// An error that ends the program, with its exit code.
#[derive(Debug, thiserror::Error)]
pub enum CliError {
    /// Bad input: exit code 2.
    #[error("{0}")]
    Input(String),
    /// A run that could not finish, or outputs that could not be written: exit code 1.
    #[error("{0}")]
    Failed(String),
    /// A run stopped by a signal after writing its checkpoint: exit code 128 + the signal
    /// (130 for SIGINT, 143 for SIGTERM), the shell's convention.
    #[error("{message}")]
    Interrupted {
        /// The signal number.
        signal: i32,
        /// What happened and how to continue.
        message: String,
    },
}

impl CliError {
    /// The process exit code for this error.
    pub fn exit_code(&self) -> i32 {
        match self {
            CliError::Input(_) => 2,
            CliError::Failed(_) => 1,
            CliError::Interrupted { signal, .. } => 128 + signal,
        }
    }
}

/// The signals that stop a command: SIGINT (Ctrl-C), SIGTERM, and SIGHUP (the terminal was
/// closed), each treated as a request to stop with what is kept.
pub const STOP_SIGNALS: [i32; 3] = [
    signal_hook::consts::SIGINT,
    signal_hook::consts::SIGTERM,
    signal_hook::consts::SIGHUP,
];

/// The name of one of [`STOP_SIGNALS`].
pub fn signal_name(sig: i32) -> &'static str {
    match sig {
        signal_hook::consts::SIGINT => "SIGINT",
        signal_hook::consts::SIGHUP => "SIGHUP",
        _ => "SIGTERM",
    }
}

/// For a command whose outputs are written at its end (fit, sweep): on the first of
/// [`STOP_SIGNALS`], prints `what(signal name)` (what is kept and how to go on) and exits
/// 128 + signal. Every file is written atomically, so nothing half-written is left behind.
pub fn announce_signals(what: impl Fn(&str) -> String + Send + 'static) {
    let Ok(mut signals) = signal_hook::iterator::Signals::new(STOP_SIGNALS) else {
        return;
    };
    std::thread::spawn(move || {
        if let Some(sig) = signals.forever().next() {
            crate::warn_line!("{}", what(signal_name(sig)));
            std::process::exit(128 + sig);
        }
    });
}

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
