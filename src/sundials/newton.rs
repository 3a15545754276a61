//! IDA's Newton solver as a `SUNNonlinearSolver` of our own, built through SUNDIALS' public
//! interface for user-supplied nonlinear solvers (`SUNNonlinSolNewEmpty` and its ops table).
//!
//! Why: IDA has no option for "a fresh Jacobian at every step" (the default of this program,
//! measured in `integrators/ida.rs`), and no hook to watch its Newton iterations. Both were
//! once done by patching the ops table and a private field of SUNDIALS' own Newton solver. This
//! object instead *contains* a `SUNNonlinSol_Newton` and forwards every operation to it through
//! the public `SUNNonlinSol*` functions, changing only what it must:
//! - `solve` passes `callLSetup = 1` when [`NewtonOptions::setup_every_solve`] is set;
//! - `setctestfn` (with the `newton-trace` feature and a trace file) keeps IDA's convergence
//!   test and gives the inner solver a wrapper that calls it and writes one line per iteration
//!   ([`super::newton_trace`]).

use super::context::Context;
use super::error::{null_error, SundialsError};
use super::ffi;
use super::nvector::NVector;
use std::os::raw::{c_int, c_long, c_void};
use std::rc::Rc;

/// What the wrapper changes in SUNDIALS' Newton iteration.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct NewtonOptions {
    /// Ask for a linear-solver setup (a Jacobian evaluation and factorisation) before the first
    /// iteration of every solve.
    pub setup_every_solve: bool,
    /// Write a trace of every Newton iteration to this file (the `newton-trace` feature).
    #[cfg(feature = "newton-trace")]
    pub trace: Option<std::path::PathBuf>,
}

/// Owns the wrapper (and through it the inner SUNDIALS Newton solver). IDA does not free a
/// nonlinear solver it did not create, so this must drop after the IDA memory.
#[derive(Debug)]
pub(super) struct NewtonSolver {
    raw: ffi::SUNNonlinearSolver,
    _ctx: Rc<Context>,
}

/// The wrapper's content: the inner solver and what it was asked to change.
struct Content {
    inner: ffi::SUNNonlinearSolver,
    setup_every_solve: bool,
    #[cfg(feature = "newton-trace")]
    trace: Option<super::newton_trace::Trace>,
}

impl NewtonSolver {
    /// A Newton solver for vectors like `y`.
    pub fn new(
        ctx: &Rc<Context>,
        y: &NVector,
        options: &NewtonOptions,
    ) -> Result<Self, SundialsError> {
        #[cfg(feature = "newton-trace")]
        let trace =
            match &options.trace {
                Some(path) => Some(super::newton_trace::Trace::create(path).map_err(|e| {
                    SundialsError::Flag {
                        function: "newton trace",
                        flag: -1,
                        flag_name: "could not create the trace file".into(),
                        t: f64::NAN,
                        detail: format!("; {}: {e}", path.display()),
                    }
                })?),
                None => None,
            };
        // SAFETY: y is a live template vector; the inner solver is owned by the content from
        // here on and freed by `free_wrapper` (or below, if the wrapper cannot be made).
        unsafe {
            let inner = ffi::SUNNonlinSol_Newton(y.raw(), ctx.raw());
            if inner.is_null() {
                return Err(null_error("SUNNonlinSol_Newton"));
            }
            let raw = ffi::SUNNonlinSolNewEmpty(ctx.raw());
            if raw.is_null() {
                ffi::SUNNonlinSolFree(inner);
                return Err(null_error("SUNNonlinSolNewEmpty"));
            }
            let ops = &mut *(*raw).ops;
            ops.gettype = Some(gettype);
            ops.initialize = Some(initialize);
            ops.setup = Some(setup);
            ops.solve = Some(solve);
            ops.free = Some(free_wrapper);
            ops.setsysfn = Some(setsysfn);
            ops.setlsetupfn = Some(setlsetupfn);
            ops.setlsolvefn = Some(setlsolvefn);
            ops.setctestfn = Some(setctestfn);
            ops.setmaxiters = Some(setmaxiters);
            ops.getnumiters = Some(getnumiters);
            ops.getcuriter = Some(getcuriter);
            ops.getnumconvfails = Some(getnumconvfails);
            let content = Box::new(Content {
                inner,
                setup_every_solve: options.setup_every_solve,
                #[cfg(feature = "newton-trace")]
                trace,
            });
            (*raw).content = Box::into_raw(content).cast();
            Ok(Self {
                raw,
                _ctx: Rc::clone(ctx),
            })
        }
    }

    pub(super) fn raw(&self) -> ffi::SUNNonlinearSolver {
        self.raw
    }
}

impl Drop for NewtonSolver {
    fn drop(&mut self) {
        // SAFETY: made in `new`, freed once (SUNNonlinSolFree calls `free_wrapper`).
        unsafe {
            ffi::SUNNonlinSolFree(self.raw);
        }
    }
}

/// # Safety
/// `s` must be a solver made by [`NewtonSolver::new`] and not yet freed.
unsafe fn content<'a>(s: ffi::SUNNonlinearSolver) -> &'a mut Content {
    // SAFETY: the caller upholds this function's `# Safety` conditions.
    unsafe { &mut *(*s).content.cast::<Content>() }
}

unsafe extern "C" fn gettype(s: ffi::SUNNonlinearSolver) -> ffi::SUNNonlinearSolver_Type {
    // SAFETY: SUNDIALS calls the operations of this table only on the wrapper made by
    // `NewtonSolver::new`, whose content holds the live inner solver; the arguments are SUNDIALS'
    // own, handed on unchanged.
    unsafe { ffi::SUNNonlinSolGetType(content(s).inner) }
}

/// Defines ops that hand the call to the inner Newton solver unchanged: `name(args) =>
/// SUNNonlinSol function`.
macro_rules! forward {
    ($($name:ident($($arg:ident: $ty:ty),*) => $inner:ident;)*) => {$(
        unsafe extern "C" fn $name(s: ffi::SUNNonlinearSolver $(, $arg: $ty)*) -> c_int {
            // SAFETY: SUNDIALS calls these only on the wrapper made by `NewtonSolver::new`
            // (its content holds the live inner solver), with arguments handed on unchanged.
            unsafe { ffi::$inner(content(s).inner $(, $arg)*) }
        }
    )*};
}

forward! {
    initialize() => SUNNonlinSolInitialize;
    setup(y: ffi::N_Vector, mem: *mut c_void) => SUNNonlinSolSetup;
    setsysfn(f: ffi::SUNNonlinSolSysFn) => SUNNonlinSolSetSysFn;
    setlsetupfn(f: ffi::SUNNonlinSolLSetupFn) => SUNNonlinSolSetLSetupFn;
    setlsolvefn(f: ffi::SUNNonlinSolLSolveFn) => SUNNonlinSolSetLSolveFn;
    setmaxiters(m: c_int) => SUNNonlinSolSetMaxIters;
    getnumiters(n: *mut c_long) => SUNNonlinSolGetNumIters;
    getcuriter(m: *mut c_int) => SUNNonlinSolGetCurIter;
    getnumconvfails(n: *mut c_long) => SUNNonlinSolGetNumConvFails;
}

/// SUNDIALS' Newton solve, with `callLSetup` forced on when asked: the integrator evaluates
/// the Jacobian and factors the Newton matrix before the first iteration (its bookkeeping of
/// the setup runs as after any setup). The failure handling is SUNDIALS': with a current
/// Jacobian a failed iteration is a step failure at once (IDA cuts h).
unsafe extern "C" fn solve(
    s: ffi::SUNNonlinearSolver,
    y0: ffi::N_Vector,
    ycor: ffi::N_Vector,
    w: ffi::N_Vector,
    tol: ffi::realtype,
    call_lsetup: c_int,
    mem: *mut c_void,
) -> c_int {
    // SAFETY: SUNDIALS calls the operations of this table only on the wrapper made by
    // `NewtonSolver::new`, whose content holds the live inner solver; the arguments are SUNDIALS'
    // own, handed on unchanged.
    unsafe {
        let c = content(s);
        let call = if c.setup_every_solve { 1 } else { call_lsetup };
        ffi::SUNNonlinSolSolve(c.inner, y0, ycor, w, tol, call, mem)
    }
}

/// Frees the inner solver, the content and the wrapper (SUNNonlinSolFree calls this).
unsafe extern "C" fn free_wrapper(s: ffi::SUNNonlinearSolver) -> c_int {
    // SAFETY: SUNDIALS calls the operations of this table only on the wrapper made by
    // `NewtonSolver::new`, whose content holds the live inner solver; the arguments are SUNDIALS'
    // own, handed on unchanged.
    unsafe {
        if s.is_null() {
            return 0;
        }
        if !(*s).content.is_null() {
            let c = Box::from_raw((*s).content.cast::<Content>());
            ffi::SUNNonlinSolFree(c.inner);
            drop(c);
            (*s).content = std::ptr::null_mut();
        }
        ffi::SUNNonlinSolFreeEmpty(s);
        0
    }
}

/// The integrator's convergence test goes to the inner solver unchanged, or, when tracing,
/// through the trace (which keeps the integrator's test and data and calls it).
unsafe extern "C" fn setctestfn(
    s: ffi::SUNNonlinearSolver,
    f: ffi::SUNNonlinSolConvTestFn,
    data: *mut c_void,
) -> c_int {
    // SAFETY: SUNDIALS calls the operations of this table only on the wrapper made by
    // `NewtonSolver::new`, whose content holds the live inner solver; the arguments are SUNDIALS'
    // own, handed on unchanged.
    unsafe {
        let c = content(s);
        #[cfg(feature = "newton-trace")]
        if let Some(trace) = c.trace.as_mut() {
            trace.set_test(f, data);
            let trace_ptr: *mut super::newton_trace::Trace = trace;
            return ffi::SUNNonlinSolSetConvTestFn(
                c.inner,
                Some(super::newton_trace::traced_test),
                trace_ptr.cast(),
            );
        }
        ffi::SUNNonlinSolSetConvTestFn(c.inner, f, data)
    }
}
