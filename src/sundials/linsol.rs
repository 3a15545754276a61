//! SUNDIALS linear solvers: dense-band LU and matrix-free SPGMR.

use super::context::Context;
use super::error::{null_error, SundialsError};
use super::ffi;
use super::matrix::BandMatrix;
use super::nvector::NVector;
use std::rc::Rc;

/// Owns one `SUNLinearSolver`.
#[derive(Debug)]
pub struct LinearSolver {
    raw: ffi::SUNLinearSolver,
    _ctx: Rc<Context>,
}

impl LinearSolver {
    /// The band LU solver for `matrix` (template vector `y`).
    pub fn band(
        ctx: &Rc<Context>,
        y: &NVector,
        matrix: &BandMatrix,
    ) -> Result<Self, SundialsError> {
        // SAFETY: y and matrix are live; the solver keeps no ownership of them.
        let raw = unsafe { ffi::SUNLinSol_Band(y.raw(), matrix.raw(), ctx.raw()) };
        Self::wrap(raw, ctx, "SUNLinSol_Band")
    }

    /// Scaled preconditioned GMRES with left preconditioning and Krylov dimension `maxl`.
    pub fn spgmr(ctx: &Rc<Context>, y: &NVector, maxl: usize) -> Result<Self, SundialsError> {
        // SAFETY: y is a live template vector.
        let raw = unsafe {
            ffi::SUNLinSol_SPGMR(
                y.raw(),
                ffi::SUN_PREC_LEFT as std::os::raw::c_int,
                maxl as std::os::raw::c_int,
                ctx.raw(),
            )
        };
        Self::wrap(raw, ctx, "SUNLinSol_SPGMR")
    }

    fn wrap(
        raw: ffi::SUNLinearSolver,
        ctx: &Rc<Context>,
        function: &'static str,
    ) -> Result<Self, SundialsError> {
        if raw.is_null() {
            return Err(null_error(function));
        }
        Ok(Self {
            raw,
            _ctx: Rc::clone(ctx),
        })
    }

    pub(super) fn raw(&self) -> ffi::SUNLinearSolver {
        self.raw
    }
}

impl Drop for LinearSolver {
    fn drop(&mut self) {
        // SAFETY: `raw` came from a SUNLinSol constructor and is freed once, here, after the
        // integrator memory that referenced it (field order of the integrators).
        unsafe {
            ffi::SUNLinSolFree(self.raw);
        }
    }
}
