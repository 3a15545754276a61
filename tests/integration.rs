//! The integration tests: one module per file of this folder, all in one test binary, so that
//! the library's test build is compiled and linked once rather than once per file (most of
//! CI's build time when each file was its own binary). Run one file's tests with
//! `cargo test --test integration checkpoint::`. `allocations.rs` stays a binary of its own:
//! its counting global allocator would count every other test's allocations too.

mod common;

mod architecture;
mod atomic;
mod checkpoint;
mod cli;
mod converge;
mod docs_commands;
mod docs_reference;
mod explicit_solver;
mod figures;
mod fit;
mod hostile;
mod long_run;
mod material_grid;
mod nothing_lost;
mod properties;
mod reference;
mod reliability;
mod reproduction;
mod sensitivity;
mod sensitivity_cli;
mod stability;
mod sundials_accuracy;
mod sundials_jacobian;
mod sundials_safety;
mod sweep;
mod transport_convergence;
mod transport_order;
mod validate;
