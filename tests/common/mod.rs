//! Shared cases for the integration tests.
#![allow(dead_code)]

pub mod states;

use gelcollapse::integrators::SolverKind;
use gelcollapse::physics::Params;
use gelcollapse::simulation::{run, RunConfig, RunRecord, SolverSettings};

/// The default case (phi0 = 0.25, U = 30) on `cells` cells to `t_end` with the explicit solver.
pub fn explicit_case(cells: usize, t_end: f64, cfl: f64, times: Vec<f64>) -> RunConfig {
    RunConfig {
        params: Params {
            cells,
            ..Params::default()
        },
        t_end,
        times,
        solver: SolverSettings {
            kind: SolverKind::Explicit,
            cfl,
            ..SolverSettings::default()
        },
    }
}

/// Runs and asserts completion.
pub fn completed(config: &RunConfig) -> RunRecord {
    let r = run(config);
    if let Some(f) = &r.failure {
        panic!("run failed: {f}");
    }
    r
}

/// h at output time t from the record's interface trace.
pub fn h_at(r: &RunRecord, t: f64) -> f64 {
    r.trajectory
        .interface
        .iter()
        .find(|&&(ti, _)| ti == t)
        .unwrap_or_else(|| panic!("no step landed on t = {t}"))
        .1
}
