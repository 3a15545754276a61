//! What every figure shares: the settings of its runs, its errors, and how it writes its CSV
//! and its chart.

use crate::discretisation::{Limiter, TransportKind};
use crate::io::atomic::write_atomic;
use crate::physics::Params;
use crate::simulation::{run, RunConfig, RunRecord, SolverSettings};
use rayon::prelude::*;
use std::path::{Path, PathBuf};

/// Why the figures could not be made.
#[derive(Debug, thiserror::Error)]
pub enum FigureError {
    /// A run the figure needs failed.
    #[error("figure {figure}: run phi0 = {phi0}, U = {u} failed: {message}")]
    Run {
        /// Which figure.
        figure: &'static str,
        /// Its phi0.
        phi0: f64,
        /// Its U.
        u: f64,
        /// The failure.
        message: String,
    },
    /// A file could not be written.
    #[error("{0}")]
    Output(String),
}

/// What every figure's runs share.
#[derive(Clone, Debug)]
pub struct FigureSettings {
    /// Cells per run.
    pub cells: usize,
    /// Solver of every run.
    pub solver: SolverSettings,
    /// Reduced grids of cases (for tests and quick looks).
    pub quick: bool,
    /// Transport of every run, with its limiter (docs/transport.md).
    pub transport: (TransportKind, Limiter),
    /// Grid of every run (the transport applies to the fixed grid).
    pub grid: crate::physics::GridKind,
    /// Runs at once.
    pub jobs: usize,
}

impl FigureSettings {
    /// "N = \<cells>, solver `<name>`", for figure titles.
    pub fn caption(&self) -> String {
        format!("N = {}, solver {}", self.cells, self.solver.kind.name())
    }

    /// A configuration for (phi0, U) on these settings.
    pub fn case(&self, phi0: f64, u: f64, t_end: f64, times: Vec<f64>) -> RunConfig {
        RunConfig {
            params: Params {
                phi0,
                u,
                cells: self.cells,
                transport: self.transport.0,
                limiter: self.transport.1,
                grid: self.grid,
                ..Params::default()
            },
            t_end,
            times,
            solver: self.solver.clone(),
        }
    }

    /// Runs configurations in parallel; every one must complete.
    pub fn run_all(
        &self,
        figure: &'static str,
        configs: &[RunConfig],
    ) -> Result<Vec<RunRecord>, FigureError> {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(self.jobs.max(1))
            .build()
            .map_err(|e| FigureError::Output(e.to_string()))?;
        let records: Vec<RunRecord> = pool.install(|| configs.par_iter().map(run).collect());
        for r in &records {
            if let Some(f) = &r.failure {
                return Err(FigureError::Run {
                    figure,
                    phi0: r.config.params.phi0,
                    u: r.config.params.u,
                    message: f.to_string(),
                });
            }
        }
        Ok(records)
    }
}

/// Writes a CSV table atomically (header, then rows already formatted).
pub fn write_csv(path: &Path, header: &str, rows: &[String]) -> Result<PathBuf, FigureError> {
    let text = format!("{header}\n{}\n", rows.join("\n"));
    write_atomic(path, text.as_bytes())
        .map_err(|e| FigureError::Output(format!("cannot write {}: {e}", path.display())))?;
    Ok(path.to_path_buf())
}

/// Renders a chart to `<stem>.png` and `<stem>.svg` in `dir`.
pub fn render(
    chart: &crate::io::chart::Chart,
    dir: &Path,
    stem: &str,
) -> Result<Vec<PathBuf>, FigureError> {
    let (png, svg) = (
        dir.join(format!("{stem}.png")),
        dir.join(format!("{stem}.svg")),
    );
    crate::io::chart::render(chart, &png).map_err(|e| FigureError::Output(e.to_string()))?;
    Ok(vec![png, svg])
}
