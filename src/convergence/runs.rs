//! A study's grids as a study needs them: each run reduced to its [`GridRun`] and its
//! observables ([`measure`]), which is what the cache of grid runs keeps. A study run again
//! with a grid added (`converge --cells 500,1000,2000,4000,8000` after the four-grid study)
//! runs only the new grid.
//!
//! The cache holds one file per grid, keyed by the grid's whole [`RunConfig`](crate::simulation::RunConfig) (case, grid, N,
//! solver and tolerances, end and output times) and the program's version, with a checksum
//! ([`crate::io::cache`]); failed and interrupted runs are not kept.

use super::{estimate_all, measure, run_grids, GridRun, Observable, Study, StudyConfig};
use crate::io::cache;
use crate::simulation::{run_with, Monitor, RunRecord};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Name of the cache's files.
const WHAT: &str = "grid";

/// The default folder: `converge-runs` beside `compare`'s cache
/// ([`crate::io::cache::default_folder`]); None without a user cache folder.
pub fn default_folder() -> Option<PathBuf> {
    cache::default_folder().and_then(|d| d.parent().map(|p| p.join("converge-runs")))
}

/// One grid's run as a study needs it.
#[derive(Clone, Debug, PartialEq)]
pub struct GridSummary {
    /// Its cost and outcome.
    pub run: GridRun,
    /// Its observables, in the order of [`measure`].
    pub observables: Vec<Observable>,
}

/// A [`GridSummary`] as stored (units as text).
#[derive(Serialize, Deserialize)]
struct Stored {
    run: GridRun,
    observables: Vec<(String, String, Option<f64>, Option<f64>)>,
}

impl From<&GridSummary> for Stored {
    fn from(s: &GridSummary) -> Self {
        Self {
            run: s.run.clone(),
            observables: s
                .observables
                .iter()
                .map(|o| (o.name.clone(), o.unit.to_string(), o.value, o.exact))
                .collect(),
        }
    }
}

impl Stored {
    fn summary(self) -> Option<GridSummary> {
        let observables = self
            .observables
            .into_iter()
            .map(|(name, unit, value, exact)| {
                Some(Observable {
                    name,
                    unit: super::observables::unit_named(&unit)?,
                    value: value.filter(|v| v.is_finite()),
                    exact,
                })
            })
            .collect::<Option<_>>()?;
        Some(GridSummary {
            run: self.run,
            observables,
        })
    }
}

/// The summary of `record`.
pub fn summarise(record: &RunRecord) -> GridSummary {
    GridSummary {
        run: GridRun {
            cells: record.config.params.cells,
            dz: 1.0 / record.config.params.cells as f64,
            steps: record.stats.steps,
            wall_s: record.stats.wall_s,
            mass_error: record.mass_error,
            failure: record.failure.as_ref().map(|f| f.to_string()),
            cached: false,
        },
        observables: measure(record),
    }
}

/// The summary of grid `cells` of `config` held in `dir`, if any.
pub fn cached(config: &StudyConfig, cells: usize, dir: &Path) -> Option<GridSummary> {
    let stored: Stored = cache::load(dir, WHAT, &config.grid_config(cells))?;
    let mut s = stored.summary()?;
    let sane = s.run.cells == cells && s.run.failure.is_none() && s.run.wall_s.is_finite();
    s.run.cached = true;
    sane.then_some(s)
}

/// Every grid of `config`: read from `dir` where it holds them, the others run (at most `jobs`
/// at once, the finest first) and stored there unless they failed or were stopped.
/// `monitor(i)` watches grid `i`'s run.
pub fn run_summaries<M: Monitor + Send>(
    config: &StudyConfig,
    jobs: usize,
    dir: Option<&Path>,
    monitor: impl Fn(usize) -> M + Sync,
) -> Result<Vec<GridSummary>, String> {
    super::check_cells(&config.cells)?;
    let held: Vec<Option<GridSummary>> = config
        .cells
        .iter()
        .map(|&n| dir.and_then(|d| cached(config, n, d)))
        .collect();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(jobs.max(1))
        .build()
        .map_err(|e| e.to_string())?;
    let order: Vec<usize> = (0..config.cells.len())
        .rev()
        .filter(|&i| held[i].is_none())
        .collect();
    let ran: Vec<(usize, GridSummary)> = pool.install(|| {
        order
            .par_iter()
            .with_max_len(1)
            .map(|&i| {
                let mut m = monitor(i);
                let grid = config.grid_config(config.cells[i]);
                let record = run_with(&grid, None, &mut m);
                let summary = summarise(&record);
                if let Some(d) = dir.filter(|_| record.failure.is_none() && !record.stopped) {
                    cache::store(d, WHAT, &grid, &Stored::from(&summary));
                }
                (i, summary)
            })
            .collect()
    });
    let mut out = held;
    for (i, s) in ran {
        out[i] = Some(s);
    }
    Ok(out.into_iter().map(|s| s.expect("every grid")).collect())
}

/// The study of `summaries` (`summaries[i]` on `config.cells[i]`).
pub fn analyse(config: &StudyConfig, summaries: &[GridSummary]) -> Study {
    let per_grid: Vec<Vec<Observable>> = summaries.iter().map(|s| s.observables.clone()).collect();
    let observables = estimate_all(
        &config.cells,
        &per_grid,
        &config.settings,
        config.case.solver.rtol,
    );
    Study {
        config: config.clone(),
        grids: summaries.iter().map(|s| s.run.clone()).collect(),
        observables,
    }
}

/// Runs every grid (at most `jobs` at once, the finest started first so that the longest run
/// does not start last) and analyses them. `monitor(i)` watches grid `i`'s run.
pub fn run_study<M: Monitor + Send>(
    config: &StudyConfig,
    jobs: usize,
    monitor: impl Fn(usize) -> M + Sync,
) -> Result<Study, String> {
    Ok(analyse_records(config, &run_grids(config, jobs, monitor)?))
}

/// The study of runs already made (`records[i]` on `config.cells[i]`).
pub fn analyse_records(config: &StudyConfig, records: &[RunRecord]) -> Study {
    let summaries: Vec<GridSummary> = records.iter().map(summarise).collect();
    analyse(config, &summaries)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::convergence::Settings;
    use crate::simulation::{Cancel, RunConfig};
    use std::sync::atomic::AtomicBool;

    #[test]
    fn a_study_extended_by_a_grid_runs_only_that_grid_and_agrees_with_a_fresh_one() {
        let dir = tempfile::tempdir().unwrap();
        let mut case = RunConfig::default();
        case.params.cells = 40;
        case.t_end = 0.2;
        case.times = vec![0.1];
        let stop = AtomicBool::new(false);
        let study = |cells: Vec<usize>, dir: Option<&Path>| {
            let config = StudyConfig {
                case: case.clone(),
                cells,
                settings: Settings::default(),
            };
            let s = run_summaries(&config, 1, dir, |_| Cancel(&stop)).unwrap();
            analyse(&config, &s)
        };
        let first = study(vec![40, 80, 160], Some(dir.path()));
        assert!(first.grids.iter().all(|g| !g.cached));
        let extended = study(vec![40, 80, 160, 320], Some(dir.path()));
        let cached: Vec<bool> = extended.grids.iter().map(|g| g.cached).collect();
        assert_eq!(cached, [true, true, true, false]);
        let fresh = study(vec![40, 80, 160, 320], None);
        for (a, b) in extended.observables.iter().zip(&fresh.observables) {
            assert_eq!(a.values, b.values, "{}", a.name);
        }
    }
}
