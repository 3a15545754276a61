//! The one module of the crate that holds `unsafe`: a small safe layer over SUNDIALS 6 (Debian's
//! libsundials-dev 6.4, through `sundials-sys` and the shim in `wrapper/`).
//!
//! Above this module nothing sees a raw pointer. Its parts:
//! - [`context`], [`nvector`], [`matrix`], [`linsol`]: one owning struct per C handle, each freed
//!   in its `Drop`. Every handle keeps the [`context::Context`] alive through an `Rc`, so the
//!   context is always freed last; the integrators declare their fields in the order
//!   integrator memory, linear solver, matrix, vectors, so they drop in that order.
//! - [`callbacks`]: the user problem traits ([`DaeSystem`], [`OdeSystem`]) and the `extern "C"`
//!   trampolines. The user data lives in a `Box` whose address C keeps until the integrator is
//!   freed; a panic is caught at the C boundary (negative flag, reported after cleanup as
//!   [`SundialsError::CallbackPanic`]); a [`CallbackError::Recoverable`] returns a positive flag
//!   so SUNDIALS retries with a smaller step.
//! - [`error`]: every return code through one decoder into [`SundialsError`], naming the function,
//!   the flag name and the time reached.
//! - [`cvodes_sens`]: CVODES' forward sensitivities on [`Cvode`], with the parameter array
//!   that SUNDIALS' difference quotients perturb owned here.
//! - [`ida`], [`cvode`]: the integrators, on what they share in `solver_memory` (the owner of
//!   the integrator memory, the user data, flag decoding).
//! - `newton`: IDA's Newton solver as a SUNNonlinearSolver of our own (public API), which
//!   forces a Jacobian per step; `newton_trace` (feature `newton-trace`) traces its iterations.
//! - [`band_lu`]: the fixed-bandwidth band LU that [`linsol`] plugs in as a custom
//!   `SUNLinearSolver` (safe Rust on SUNDIALS' band storage).

pub mod band_lu;
mod band_matrix_ops;
pub mod callbacks;
pub mod context;
pub mod cvode;
pub mod cvodes_sens;
pub mod error;
pub mod ida;
pub mod linsol;
pub mod matrix;
mod newton;
#[cfg(feature = "newton-trace")]
mod newton_trace;
pub mod nvector;
mod solver_memory;
pub mod vector_ops;
pub mod version;

pub use callbacks::{CallbackError, CallbackResult, DaeSystem, OdeSystem};
pub use cvode::{Cvode, CvodeConfig, CvodeLinearSolver};
pub use cvodes_sens::{
    CvodesSens, ParametricOdeSystem, SensConfig, SensCounters, SensMethod, SensRhs, SensTolerances,
};
pub use error::SundialsError;
pub use ida::{Ida, IdaConfig, IdaNewtonSolve, IdaOptions};
pub use linsol::BandFactorisation;
pub use matrix::BandMut;
pub use newton::NewtonOptions;
pub use solver_memory::{OneStep, StepOutcome};

/// The raw bindings: sundials-sys for SUNDIALS itself, plus the declarations bindgen generated
/// from `wrapper/gelcollapse_sundials.h` (the band preconditioner of CVODE),
/// which use sundials-sys's types.
#[allow(
    non_upper_case_globals,
    non_camel_case_types,
    non_snake_case,
    dead_code
)]
mod ffi {
    pub use sundials_sys::*;
    include!(concat!(env!("OUT_DIR"), "/wrapper_bindings.rs"));
}

// sundials-sys silently builds a vendored SUNDIALS 7 when bindgen cannot read the system headers;
// this crate is written against (and must link) Debian's SUNDIALS 6.
const _: () = assert!(
    sundials_sys::SUNDIALS_VERSION_MAJOR == 6,
    "sundials-sys did not bind the system SUNDIALS 6 (libsundials-dev): is libclang-dev installed?"
);
// realtype must be f64 and sunindextype i64 (slices of f64, bandwidths as i64).
const _: () = {
    let _: fn(ffi::realtype) -> f64 = |x| x;
    let _: fn(ffi::sunindextype) -> i64 = |x| x;
};

/// Counters of one SUNDIALS integration (its own statistics).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Counters {
    /// Internal steps taken.
    pub steps: u64,
    /// Residual (IDA) or right-hand-side (CVODE) evaluations by the integrator.
    pub fn_evals: u64,
    /// Residual/rhs evaluations spent by the linear solver (difference quotients, Krylov).
    pub lin_fn_evals: u64,
    /// Jacobian evaluations.
    pub jac_evals: u64,
    /// Preconditioner evaluations (Krylov solvers).
    pub prec_evals: u64,
    /// Linear-solver setups.
    pub lin_setups: u64,
    /// Linear (Krylov) iterations.
    pub lin_iters: u64,
    /// Nonlinear (Newton) iterations.
    pub nonlin_iters: u64,
    /// Nonlinear convergence failures (SUNDIALS 6.2+: every failed Newton attempt, also those
    /// that SUNDIALS retried with a fresh Jacobian without changing the step).
    pub nonlin_conv_fails: u64,
    /// Step attempts that failed because the nonlinear solve failed (each one cuts the step;
    /// IDAGetNumStepSolveFails, CVodeGetNumStepSolveFails).
    pub step_solve_fails: u64,
    /// Local error-test failures.
    pub err_test_fails: u64,
    /// Last step size taken.
    pub last_step: f64,
    /// Current (next) step size.
    pub current_step: f64,
    /// Current internal time.
    pub current_time: f64,
}
