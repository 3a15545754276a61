//! The wrapper: a small safe layer over SUNDIALS 6 (Debian's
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
//! - `newton` (features `comparisons` and `newton-trace` only): IDA's Newton solver as a
//!   SUNNonlinearSolver of our own (public API), which forces a Jacobian per step for
//!   comparisons with the default; `newton_trace` (feature `newton-trace`) traces its iterations.
//! - [`linsol`] plugs [`crate::linalg::BandLu`] in as a custom `SUNLinearSolver` (public API).
//!
//! What is not wrapping lives elsewhere: the compiled re-implementations of SUNDIALS' serial
//! vector and band-matrix operations, which mirror private SUNDIALS layouts, are in `kernels`
//! (`src/kernels/SYNC.md` lists what they mirror and the test of each), and the band LU is
//! plain linear algebra in [`crate::linalg`].

pub mod callbacks;
pub mod context;
pub mod cvode;
pub mod cvodes_sens;
pub mod error;
pub mod ida;
pub mod linsol;
pub mod matrix;
#[cfg(any(feature = "comparisons", feature = "newton-trace"))]
mod newton;
#[cfg(feature = "newton-trace")]
mod newton_trace;
pub mod nvector;
mod solver_memory;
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
#[cfg(any(feature = "comparisons", feature = "newton-trace"))]
pub use newton::NewtonOptions;
pub use solver_memory::{OneStep, StepOutcome};

use crate::ffi;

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
