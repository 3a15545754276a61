//! gelcollapse: the 1D continuum model of Torre & de Graaf, "Delayed Gravitational Collapse of
//! Attractive Colloidal Suspensions", discretised by staggered finite volumes and integrated by
//! the paper's explicit scheme or by SUNDIALS.
//!
//! Layers, each depending only on those before it:
//! [`physics`] (closures, scales, exact solutions) -> [`discretisation`] (grid, velocity solve,
//! fluxes) -> [`integrators`] (explicit, IDA, CVODE) -> [`observables`] (interface, delay,
//! regimes) -> [`io`] (CSV, JSON, plots) -> [`cli`].
#![warn(missing_docs)]

pub mod cli;
pub mod discretisation;
pub mod integrators;
pub mod io;
pub mod observables;
pub mod physics;
pub mod simulation;
