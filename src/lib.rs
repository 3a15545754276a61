//! gelcollapse: the 1D continuum model of Torre & de Graaf, "Delayed Gravitational Collapse of
//! Attractive Colloidal Suspensions", discretised by staggered finite volumes and integrated by
//! the paper's explicit scheme or by SUNDIALS.
//!
//! Layers, each depending only on those before it: [`os`] (flock, process liveness) ->
//! [`linalg`] (the band LU, safe Rust) -> [`physics`] (closures, scales, exact solutions) ->
//! [`discretisation`] (grid, velocity solve, fluxes, step bounds) -> [`observables`] (interface,
//! delay, regimes, the trajectory) -> `ffi` (the raw SUNDIALS bindings, private) -> `kernels`
//! (SUNDIALS' serial vector and band-matrix operations re-compiled, private; what they mirror
//! of SUNDIALS: `src/kernels/SYNC.md`) -> [`sundials`] (the wrapper) -> [`integrators`] (one time
//! loop: explicit, SSP-RK2, IDA, CVODE, auto) -> [`sensitivity`] (CVODES forward sensitivities)
//! -> [`simulation`] -> [`io`] (CSV, JSON, plots) -> [`checkpoint`] -> [`folder`] (an output
//! folder's lock and owner) -> [`convergence`] -> [`reference`](mod@reference) (the continuum to
//! a tolerance) -> [`validation`], [`sweep`], [`figures`], [`reproduction`], [`fitting`]
//! (Levenberg-Marquardt fits of h(t)) -> [`comparison`] -> [`cli`]. Unit tests may reach any
//! layer; tests/architecture.rs checks the order and that no files import each other in a circle.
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
#![deny(unsafe_code, unsafe_op_in_unsafe_fn)]
#![warn(clippy::undocumented_unsafe_blocks)]

pub mod checkpoint;
pub mod cli;
pub mod comparison;
pub mod convergence;
pub mod discretisation;
mod ffi;
pub mod figures;
pub mod fitting;
pub mod folder;
pub mod integrators;
pub mod io;
#[allow(unsafe_code)]
mod kernels;
pub mod linalg;
pub mod observables;
#[allow(unsafe_code)]
pub mod os;
pub mod physics;
pub mod reference;
pub mod reproduction;
pub mod sensitivity;
pub mod simulation;
#[allow(unsafe_code)]
pub mod sundials;
pub mod sweep;
#[cfg(test)]
mod test_util;
pub mod validation;
