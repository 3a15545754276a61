//! Parameter sweeps: a grid of cases run in parallel, one row each in `sweep.csv`, resumable,
//! shardable across a cluster's job array and merged back (paper Figs. 1 and 3 need grids of
//! (phi0, U)).

pub mod grid;
pub mod merge;
pub mod runner;
pub mod table;

pub use grid::{Shard, SweepAxis, SweepGrid};
pub use merge::merge;
pub use runner::{run_sweep, SweepOutcome};
