//! gelcollapse: the 1D continuum model of Torre & de Graaf, "Delayed Gravitational Collapse of
//! Attractive Colloidal Suspensions", discretised by staggered finite volumes and integrated by
//! the paper's explicit scheme or by SUNDIALS.
//!
//! Layers, each depending only on those before it: [`os`] (flock, process liveness) ->
//! [`physics`] (closures, scales, exact solutions) -> [`discretisation`] (grid, velocity solve,
//! fluxes, step bounds) -> [`observables`] (interface, delay, regimes, the trajectory) ->
//! [`sundials`] (all FFI `unsafe`, with [`os`]'s two POSIX calls the only `unsafe` code) ->
//! [`integrators`] (one time loop: explicit, SSP-RK2,
//! IDA, CVODE, auto) -> [`sensitivity`] (CVODES forward sensitivities) -> [`simulation`] ->
//! [`io`] (CSV, JSON, plots) -> [`checkpoint`] -> [`convergence`], [`validation`], [`sweep`],
//! [`figures`], [`reproduction`], [`fitting`] (Levenberg-Marquardt fits of h(t)) ->
//! [`comparison`] -> [`cli`]. Unit tests may reach any layer.
//!
//! A short run of the default case with the paper's explicit scheme:
//!
//! ```
//! use gelcollapse::integrators::SolverKind;
//! use gelcollapse::physics::Params;
//! use gelcollapse::simulation::{run, RunConfig, SolverSettings};
//!
//! let config = RunConfig {
//!     params: Params { cells: 200, ..Params::default() },
//!     t_end: 0.5,
//!     times: vec![0.0, 0.5],
//!     solver: SolverSettings { kind: SolverKind::Explicit, ..SolverSettings::default() },
//! };
//! let record = run(&config);
//! assert!(record.failure.is_none());
//! // Colloid volume is conserved to round-off, and the gel has started to collapse.
//! assert!(record.mass_error < 1e-13);
//! let t_d = record.trajectory.delay_time.expect("the top cell empties");
//! assert!(t_d > 0.0 && t_d < 0.5);
//! assert!(record.trajectory.h_last() < 1.0);
//! ```
#![warn(missing_docs)]

pub mod checkpoint;
pub mod cli;
pub mod comparison;
pub mod convergence;
pub mod discretisation;
pub mod figures;
pub mod fitting;
pub mod integrators;
pub mod io;
pub mod observables;
pub mod os;
pub mod physics;
pub mod reference;
pub mod reproduction;
pub mod sensitivity;
pub mod simulation;
pub mod sundials;
pub mod sweep;
#[cfg(test)]
mod test_util;
pub mod validation;
