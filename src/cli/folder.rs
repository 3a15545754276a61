//! The output folder of a run ([`crate::folder`]), under the name the commands use; a folder
//! refused is bad input (exit code 2).

pub use crate::folder::*;

use super::CliError;

impl From<FolderError> for CliError {
    fn from(e: FolderError) -> Self {
        CliError::Input(e.0)
    }
}
