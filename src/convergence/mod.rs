//! Grid-convergence studies: one case on a sequence of grids, and per observable its
//! observed order, Richardson-extrapolated value and grid convergence index ([`gci`], after
//! Celik et al., J. Fluids Eng. 130 (2008) 078001).
//!
//! Method, stated so that its numbers can be judged:
//! - Every grid runs the same [`RunConfig`] with only `params.cells` changed, so any transport
//!   or closure choice of the template is the one studied.
//! - The time integrator is a SUNDIALS backend at a tight tolerance (default CVODE, rtol 1e-8,
//!   atol 1e-10): its error is then far below the spatial one (the grids of the default case
//!   differ by 1e-4 to 1e-3 H), and differences between grids at or below
//!   [`NOISE_FACTOR`] rtol |value| are flagged as noise rather than read as an order.
//! - The observables are those of [`observables::measure`]; each one's grid sequence goes
//!   through [`gci::analyse`].

pub mod bar;
pub mod gci;
pub mod observables;
pub mod report;
pub mod runs;

pub use gci::{analyse, Estimate, Flag, Settings};
pub use observables::{measure, Observable};
pub use runs::{analyse_records, run_study};

use crate::integrators::SolverKind;
use crate::physics::Params;
use crate::simulation::{run_with, Monitor, RunConfig, RunRecord};
use rayon::prelude::*;
use serde::Serialize;

/// Default backend of a study: CVODE, whose reduced ODE with the band Jacobian was the fastest
/// SUNDIALS backend on the default case (bench/results.md: 112x scipy against IDA's 52x).
pub const DEFAULT_SOLVER: SolverKind = SolverKind::Cvode;
/// Default relative tolerance: 1e-8 keeps the time error some 1e4 times below the grid
/// differences of the default case.
pub const DEFAULT_RTOL: f64 = 1e-8;
/// Default absolute tolerance on phi: `run`'s 1e-10. 1e-12 (the default before) changed h by at
/// most 2.3e-9 H (CVODE, N = 4000, rtol 1e-8, t <= 4 t_s, T_d identical) and cost 1.7x (upwind),
/// 1.1x (MUSCL) and 3.3x (WENO5) the wall, spent on the emptied cells above the interface.
pub const DEFAULT_ATOL: f64 = 1e-10;
/// Differences at or below NOISE_FACTOR * rtol * |value| are within the time integrator's global
/// error (a BDF's global error is typically 1 to 100 times its local tolerance).
pub const NOISE_FACTOR: f64 = 100.0;

/// What a study runs.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct StudyConfig {
    /// The case (its `params.cells` is replaced by each grid's).
    pub case: RunConfig,
    /// The grids' cell counts, in increasing order.
    pub cells: Vec<usize>,
    /// How the estimates are judged.
    pub settings: Settings,
}

/// Why a grid sequence is refused.
pub fn check_cells(cells: &[usize]) -> Result<(), String> {
    if cells.len() < 2 {
        return Err(format!(
            "invalid `cells`: a convergence study needs at least 2 grids, got {}",
            cells.len()
        ));
    }
    for w in cells.windows(2) {
        let r = w[1] as f64 / w[0] as f64;
        if r < gci::MIN_RATIO {
            return Err(format!(
                "invalid `cells`: refinement ratio {} / {} = {r:.4} is below {} (Celik et al. \
                 2008: the grids must differ enough that discretisation error beats other noise); \
                 list the cells in increasing order",
                w[1],
                w[0],
                gci::MIN_RATIO
            ));
        }
    }
    Ok(())
}

impl StudyConfig {
    /// The run on `cells` cells.
    pub fn grid_config(&self, cells: usize) -> RunConfig {
        RunConfig {
            params: Params {
                cells,
                ..self.case.params.clone()
            },
            ..self.case.clone()
        }
    }
}

/// One grid's run, summarised.
#[derive(Clone, Debug, PartialEq, Serialize, serde::Deserialize)]
pub struct GridRun {
    /// Cells N.
    pub cells: usize,
    /// dz = H/N \[H\].
    pub dz: f64,
    /// Accepted steps.
    pub steps: u64,
    /// Wall time \[s\].
    pub wall_s: f64,
    /// |mean(phi) - phi0| at the end.
    pub mass_error: f64,
    /// Why it failed, if it did (its values are then left out).
    pub failure: Option<String>,
    /// Read from the cache of grid runs ([`runs`]): its wall time is the original run's.
    #[serde(default)]
    pub cached: bool,
}

/// One observable across the grids.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ObservableStudy {
    /// Its name, e.g. `h(1)`.
    pub name: String,
    /// Its unit.
    pub unit: &'static str,
    /// Cells of every grid, in increasing order.
    pub cells: Vec<usize>,
    /// Its value on each (None: failed grid or not measured).
    pub values: Vec<Option<f64>>,
    /// The exact value, where known.
    pub exact: Option<f64>,
    /// The analysis.
    pub estimate: Estimate,
}

impl ObservableStudy {
    /// Whether the exact value (if known) lies within the finest value +- GCI.
    pub fn exact_within_gci(&self) -> Option<bool> {
        self.exact.map(|x| self.estimate.covers(x))
    }
}

/// A finished study.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Study {
    /// The inputs.
    pub config: StudyConfig,
    /// One entry per grid, in increasing cells.
    pub grids: Vec<GridRun>,
    /// One entry per observable, in the order of [`measure`].
    pub observables: Vec<ObservableStudy>,
}

/// Estimates from per-grid observables (`per_grid[i]` measured on `cells[i]`).
pub fn estimate_all(
    cells: &[usize],
    per_grid: &[Vec<Observable>],
    settings: &Settings,
    rtol: f64,
) -> Vec<ObservableStudy> {
    let names: Vec<(String, &'static str, Option<f64>)> = per_grid
        .iter()
        .max_by_key(|o| o.len())
        .map(|o| {
            o.iter()
                .map(|x| (x.name.clone(), x.unit, x.exact))
                .collect()
        })
        .unwrap_or_default();
    names
        .into_iter()
        .map(|(name, unit, exact)| {
            let values: Vec<Option<f64>> = per_grid
                .iter()
                .map(|o| o.iter().find(|x| x.name == name).and_then(|x| x.value))
                .collect();
            let scale = values.iter().flatten().fold(0.0f64, |a, v| a.max(v.abs()));
            // The t = 0 velocity involves no time integration: its floor is round-off.
            let floor = if exact.is_some() {
                1e-13 * scale
            } else {
                NOISE_FACTOR * rtol * scale
            };
            let pts: Vec<(f64, f64)> = cells
                .iter()
                .zip(&values)
                .map(|(&n, v)| (1.0 / n as f64, v.unwrap_or(f64::NAN)))
                .collect();
            let estimate = analyse(
                &pts,
                &Settings {
                    noise_floor: settings.noise_floor.max(floor),
                    ..*settings
                },
            );
            ObservableStudy {
                name,
                unit,
                cells: cells.to_vec(),
                values,
                exact,
                estimate,
            }
        })
        .collect()
}

/// The runs of [`run_study`], before their analysis (`records[i]` on `config.cells[i]`).
pub fn run_grids<M: Monitor + Send>(
    config: &StudyConfig,
    jobs: usize,
    monitor: impl Fn(usize) -> M + Sync,
) -> Result<Vec<RunRecord>, String> {
    check_cells(&config.cells)?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(jobs.max(1))
        .build()
        .map_err(|e| e.to_string())?;
    let order: Vec<usize> = (0..config.cells.len()).rev().collect();
    let mut records: Vec<(usize, RunRecord)> = pool.install(|| {
        order
            .par_iter()
            .with_max_len(1)
            .map(|&i| {
                let mut m = monitor(i);
                (
                    i,
                    run_with(&config.grid_config(config.cells[i]), None, &mut m),
                )
            })
            .collect()
    });
    records.sort_by_key(|(i, _)| *i);
    Ok(records.into_iter().map(|(_, r)| r).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn refinement_ratios_below_1_3_and_single_grids_are_refused() {
        assert!(check_cells(&[100, 200, 400]).is_ok());
        assert!(check_cells(&[100, 130]).is_ok());
        let e = check_cells(&[100, 120, 400]).unwrap_err();
        assert!(e.contains("120 / 100 = 1.2000"), "{e}");
        assert!(check_cells(&[400, 200]).is_err());
        assert!(check_cells(&[100]).is_err());
    }
}
