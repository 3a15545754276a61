//! `gelcollapse figures`: the paper's three figures regenerated from fresh runs, each as PNG and
//! SVG with the CSV of exactly the data drawn.

pub mod fig1;
pub mod fig2;
pub mod fig3;
mod settings;

pub use settings::{render, write_csv, FigureError, FigureSettings};

use std::path::{Path, PathBuf};

/// Makes all three figures into `dir`; returns the files written.
pub fn make_figures(settings: &FigureSettings, dir: &Path) -> Result<Vec<PathBuf>, FigureError> {
    std::fs::create_dir_all(dir)
        .map_err(|e| FigureError::Output(format!("cannot create {}: {e}", dir.display())))?;
    let mut files = fig1::make(settings, dir)?;
    files.extend(fig2::make(settings, dir)?);
    files.extend(fig3::make(settings, dir)?.files);
    Ok(files)
}
