//! The error that ends a command, and its exit code.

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
