//! The user problems and the `extern "C"` trampolines SUNDIALS calls.
//!
//! Every trampoline builds Rust slices over the vectors SUNDIALS passes, calls the user problem
//! inside `catch_unwind` and turns the outcome into SUNDIALS' convention: 0 success, a positive
//! flag for a recoverable failure (SUNDIALS retries with a smaller step or a fresh Jacobian),
//! a negative flag for an unrecoverable one. A caught panic is stored and every later callback
//! returns a negative flag at once, so the integrator stops and the safe layer can report it
//! after SUNDIALS has unwound its own frames.

use super::ffi;
use super::matrix::BandMut;
use super::nvector::{len_of, slice_of, slice_of_mut};
use std::any::Any;
use std::ffi::CStr;
use std::os::raw::{c_char, c_int, c_void};
use std::panic::{catch_unwind, AssertUnwindSafe};

/// Why a callback could not evaluate its function.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum CallbackError {
    /// The trial point is unacceptable (e.g. phi >= phi_m): retry with a smaller step.
    Recoverable(String),
    /// Evaluation is impossible: stop the integration.
    Fatal(String),
}

/// Result of one callback evaluation.
pub type CallbackResult = Result<(), CallbackError>;

/// A DAE F(t, y, y') = 0 for IDA with a banded Jacobian.
pub trait DaeSystem {
    /// Writes the residual F(t, y, y') into `r`.
    fn residual(&mut self, t: f64, y: &[f64], yp: &[f64], r: &mut [f64]) -> CallbackResult;
    /// Writes dF/dy + cj dF/dy' into `jac` (zeroed on entry).
    fn jacobian(
        &mut self,
        t: f64,
        cj: f64,
        y: &[f64],
        yp: &[f64],
        jac: &mut BandMut<'_>,
    ) -> CallbackResult;
    /// Root functions g(t, y, y') (as many as the integrator was configured with).
    fn roots(&mut self, _t: f64, _y: &[f64], _yp: &[f64], _g: &mut [f64]) -> CallbackResult {
        Ok(())
    }
    /// Prepares [`Self::solve_newton`] at the iterate (t, y, y') for `cj`. Only with
    /// [`super::IdaNewtonSolve::System`], where IDA calls it in place of [`Self::jacobian`]: when
    /// cj has changed by more than IDA's threshold, or a Newton iteration failed with an older
    /// setup.
    fn setup_newton(&mut self, _t: f64, _cj: f64, _y: &[f64], _yp: &[f64]) -> CallbackResult {
        Err(CallbackError::Fatal(
            "this system has no Newton solve of its own".into(),
        ))
    }
    /// Solves (dF/dy + cj dF/dy') x = b in place (`b` becomes x) for IDA's current `cj`, with
    /// the setup of the last [`Self::setup_newton`] and, where the system chooses, terms of the
    /// state of its latest [`Self::residual`]: IDA evaluates the residual at the Newton iterate
    /// before every linear solve, in IDACalcIC as in the steps. Only with
    /// [`super::IdaNewtonSolve::System`].
    fn solve_newton(&mut self, _cj: f64, _b: &mut [f64]) -> CallbackResult {
        Err(CallbackError::Fatal(
            "this system has no Newton solve of its own".into(),
        ))
    }
    /// The error weights W_j (W_j >= 0, the inverse of component j's tolerance) for the state
    /// `y`, in place of IDA's `1/(rtol |y_j| + atol_j)`; only called after
    /// [`super::Ida::use_error_weights`] (IDAWFtolerances).
    fn error_weights(&mut self, _y: &[f64], _ewt: &mut [f64]) -> CallbackResult {
        Err(CallbackError::Fatal(
            "this system has no error weights".into(),
        ))
    }
}

/// An ODE y' = f(t, y) for CVODE.
pub trait OdeSystem {
    /// Writes f(t, y) into `ydot`.
    fn rhs(&mut self, t: f64, y: &[f64], ydot: &mut [f64]) -> CallbackResult;
    /// Writes (an approximation of) df/dy at (t, y), f(t, y) = `fy`, into `jac` (zeroed on
    /// entry); only called with [`super::CvodeLinearSolver::BandUser`].
    fn jacobian(
        &mut self,
        _t: f64,
        _y: &[f64],
        _fy: &[f64],
        _jac: &mut BandMut<'_>,
    ) -> CallbackResult {
        Err(CallbackError::Fatal("this system has no Jacobian".into()))
    }
    /// Root functions g(t, y).
    fn roots(&mut self, _t: f64, _y: &[f64], _g: &mut [f64]) -> CallbackResult {
        Ok(())
    }
    /// The error weights W_j (W_j > 0, the inverse of component j's tolerance) for the state
    /// `y`, in place of CVODE's `1/(rtol |y_j| + atol_j)`; only called after
    /// [`super::Cvode::use_error_weights`] (CVodeWFtolerances).
    fn error_weights(&mut self, _y: &[f64], _ewt: &mut [f64]) -> CallbackResult {
        Err(CallbackError::Fatal(
            "this system has no error weights".into(),
        ))
    }
    /// Prepares the sensitivity right-hand sides at (t, y), f(t, y) = `ydot`: called once per
    /// CVODES evaluation of all of them, before [`Self::sensitivity_rhs`] for each; only with
    /// an analytic sensitivity right-hand side ([`super::SensRhs::Analytic`]).
    fn linearise_for_sensitivities(
        &mut self,
        _t: f64,
        _y: &[f64],
        _ydot: &[f64],
    ) -> CallbackResult {
        Err(CallbackError::Fatal(
            "this system has no sensitivity right-hand side".into(),
        ))
    }
    /// Writes ds_i/dt = (df/dy) s_i + df/dp_(plist_i) at the point of the last
    /// [`Self::linearise_for_sensitivities`] into `sdot`.
    fn sensitivity_rhs(&mut self, _i: usize, _s: &[f64], _sdot: &mut [f64]) -> CallbackResult {
        Err(CallbackError::Fatal(
            "this system has no sensitivity right-hand side".into(),
        ))
    }
}

/// What C holds a pointer to: the user problem and what its callbacks reported.
#[derive(Debug)]
pub(super) struct UserData<S> {
    pub system: S,
    pub roots: usize,
    /// The message of a caught panic.
    pub panic: Option<String>,
    /// The last fatal callback error.
    pub fatal: Option<String>,
    /// The last recoverable callback error.
    pub recoverable: Option<String>,
    /// The last message of SUNDIALS' error handler.
    pub sundials_message: Option<String>,
}

impl<S> UserData<S> {
    pub fn new(system: S) -> Self {
        Self {
            system,
            roots: 0,
            panic: None,
            fatal: None,
            recoverable: None,
            sundials_message: None,
        }
    }

    /// "; ..." with what the callbacks and SUNDIALS last said, for error messages.
    pub fn detail(&self) -> String {
        let mut s = String::new();
        if let Some(m) = &self.fatal {
            s.push_str(&format!("; callback: {m}"));
        }
        if let Some(m) = &self.recoverable {
            s.push_str(&format!("; last recoverable callback failure: {m}"));
        }
        if let Some(m) = &self.sundials_message {
            s.push_str(&format!("; SUNDIALS: {m}"));
        }
        s
    }
}

pub(super) fn panic_message(payload: Box<dyn Any + Send>) -> String {
    if let Some(s) = payload.downcast_ref::<&str>() {
        (*s).to_string()
    } else if let Some(s) = payload.downcast_ref::<String>() {
        s.clone()
    } else {
        "non-string panic payload".to_string()
    }
}

/// Runs `f` on the user data behind `ptr` with the flag convention of the module docs.
///
/// # Safety
/// `ptr` must be the `UserData<S>` the integrator was given, with no Rust reference to it alive.
unsafe fn guarded<S>(ptr: *mut c_void, f: impl FnOnce(&mut S, usize) -> CallbackResult) -> c_int {
    // SAFETY: the caller upholds this function's `# Safety` conditions.
    unsafe {
        let ud = &mut *ptr.cast::<UserData<S>>();
        if ud.panic.is_some() {
            return -1;
        }
        let roots = ud.roots;
        let system = &mut ud.system;
        match catch_unwind(AssertUnwindSafe(|| f(system, roots))) {
            Ok(Ok(())) => 0,
            Ok(Err(CallbackError::Recoverable(m))) => {
                ud.recoverable = Some(m);
                1
            }
            Ok(Err(CallbackError::Fatal(m))) => {
                ud.fatal = Some(m);
                -1
            }
            Err(payload) => {
                ud.panic = Some(panic_message(payload));
                -1
            }
        }
    }
}

/// The values of the `roots` root functions that SUNDIALS asks for, at `g`.
///
/// # Safety
/// `g` holds `roots` reals (it may be null when there are none).
unsafe fn root_values<'a>(g: *mut ffi::realtype, roots: usize) -> &'a mut [f64] {
    // SAFETY: the caller upholds this function's `# Safety` conditions.
    unsafe {
        if roots == 0 {
            &mut []
        } else {
            std::slice::from_raw_parts_mut(g, roots)
        }
    }
}

/// The band matrix `jac` that SUNDIALS passes a Jacobian callback.
///
/// Already zero: IDA's and CVODE's linear-solver interfaces call SUNMatZero on the matrix
/// before every call of the user's Jacobian (idaLsSetup, cvLsSetup; a callgrind count of the
/// default case gives 439 SUNMatZero_Band calls for 439 Jacobians), so it is not zeroed again
/// here (that second pass was 5% of an IDA run).
///
/// # Safety
/// `jac` is a live band SUNMatrix that nothing else touches while the view lives.
unsafe fn zeroed<'a>(jac: ffi::SUNMatrix) -> BandMut<'a> {
    // SAFETY: the caller upholds this function's `# Safety` conditions.
    unsafe { BandMut::of(jac) }
}

/// Defines a trampoline: `extern "C"` with the C signature given, the user-data pointer at the
/// place marked `@user`, its body run under [`guarded`] with `$s` the user problem, `$roots`
/// the number of root functions and `$n` the length of the state `$y`. One definition of the
/// pattern, so no trampoline can forget the guard.
///
/// # Safety
/// A generated function may only be called by SUNDIALS with the vectors its signature names
/// live and of the state's length, and `user` the `UserData<S>` of [`guarded`].
macro_rules! trampoline {
    ($(#[$attr:meta])*
     fn $name:ident<S: $bound:ident>($($arg:ident: $ty:ty,)* @$user:ident $(, $tail:ident: $tty:ty)*)
     |$s:ident, $roots:tt, $n:ident = len_of($y:ident)| $body:expr) => {
        $(#[$attr])*
        pub(super) unsafe extern "C" fn $name<S: $bound>(
            $($arg: $ty,)* $user: *mut c_void $(, $tail: $tty)*
        ) -> c_int {
            // SAFETY: SUNDIALS calls a trampoline with the vectors of its signature live and of
            // the state's length, and `user` the `UserData<S>` it was given (the macro's
            // `# Safety`).
            unsafe {
                guarded::<S>($user, |$s, $roots| {
                    let $n = len_of($y);
                    $body
                })
            }
        }
    };
}

trampoline! {
    fn ida_residual<S: DaeSystem>(
        t: ffi::realtype, y: ffi::N_Vector, yp: ffi::N_Vector, r: ffi::N_Vector, @user
    )
    |s, _, n = len_of(y)| s.residual(t, slice_of(y, n), slice_of(yp, n), slice_of_mut(r, n))
}

trampoline! {
    #[allow(clippy::too_many_arguments)]
    fn ida_jacobian<S: DaeSystem>(
        t: ffi::realtype, cj: ffi::realtype, y: ffi::N_Vector, yp: ffi::N_Vector,
        _r: ffi::N_Vector, jac: ffi::SUNMatrix, @user,
        _tmp1: ffi::N_Vector, _tmp2: ffi::N_Vector, _tmp3: ffi::N_Vector
    )
    |s, _, n = len_of(y)| s.jacobian(t, cj, slice_of(y, n), slice_of(yp, n), &mut zeroed(jac))
}

trampoline! {
    /// IDA's Jacobian callback with [`super::IdaNewtonSolve::System`]: the system's own setup;
    /// `jac` is the stand-in matrix that IDA's direct-solver interface requires, left alone.
    #[allow(clippy::too_many_arguments)]
    fn ida_newton_setup<S: DaeSystem>(
        t: ffi::realtype, cj: ffi::realtype, y: ffi::N_Vector, yp: ffi::N_Vector,
        _r: ffi::N_Vector, _jac: ffi::SUNMatrix, @user,
        _tmp1: ffi::N_Vector, _tmp2: ffi::N_Vector, _tmp3: ffi::N_Vector
    )
    |s, _, n = len_of(y)| s.setup_newton(t, cj, slice_of(y, n), slice_of(yp, n))
}

/// The system's Newton solve of `b` (length `n`, in place) for `cj`, under [`guarded`]: called
/// by the system-solve linear solver ([`super::linsol::LinearSolver::system`]).
///
/// # Safety
/// `user` is the `UserData<S>` of [`guarded`]; `b` points at `n` reals that nothing else
/// touches during the call.
pub(super) unsafe fn ida_newton_solve<S: DaeSystem>(
    user: *mut c_void,
    cj: f64,
    b: *mut f64,
    n: usize,
) -> c_int {
    // SAFETY: the caller upholds this function's `# Safety` conditions.
    unsafe {
        guarded::<S>(user, |s, _| {
            s.solve_newton(cj, std::slice::from_raw_parts_mut(b, n))
        })
    }
}

trampoline! {
    fn ida_roots<S: DaeSystem>(
        t: ffi::realtype, y: ffi::N_Vector, yp: ffi::N_Vector, g: *mut ffi::realtype, @user
    )
    |s, roots, n = len_of(y)| s.roots(t, slice_of(y, n), slice_of(yp, n), root_values(g, roots))
}

trampoline! {
    fn ida_error_weights<S: DaeSystem>(y: ffi::N_Vector, ewt: ffi::N_Vector, @user)
    |s, _, n = len_of(y)| s.error_weights(slice_of(y, n), slice_of_mut(ewt, n))
}

trampoline! {
    fn cvode_error_weights<S: OdeSystem>(y: ffi::N_Vector, ewt: ffi::N_Vector, @user)
    |s, _, n = len_of(y)| s.error_weights(slice_of(y, n), slice_of_mut(ewt, n))
}

trampoline! {
    fn cvode_rhs<S: OdeSystem>(t: ffi::realtype, y: ffi::N_Vector, ydot: ffi::N_Vector, @user)
    |s, _, n = len_of(y)| s.rhs(t, slice_of(y, n), slice_of_mut(ydot, n))
}

trampoline! {
    #[allow(clippy::too_many_arguments)]
    fn cvode_jacobian<S: OdeSystem>(
        t: ffi::realtype, y: ffi::N_Vector, fy: ffi::N_Vector, jac: ffi::SUNMatrix, @user,
        _tmp1: ffi::N_Vector, _tmp2: ffi::N_Vector, _tmp3: ffi::N_Vector
    )
    |s, _, n = len_of(y)| s.jacobian(t, slice_of(y, n), slice_of(fy, n), &mut zeroed(jac))
}

trampoline! {
    fn cvode_roots<S: OdeSystem>(
        t: ffi::realtype, y: ffi::N_Vector, g: *mut ffi::realtype, @user
    )
    |s, roots, n = len_of(y)| s.roots(t, slice_of(y, n), root_values(g, roots))
}

trampoline! {
    /// CVODES' sensitivity right-hand side (CVSensRhsFn): all Ns of them at (t, y).
    #[allow(clippy::too_many_arguments)]
    fn cvodes_sens_rhs<S: OdeSystem>(
        ns: c_int, t: ffi::realtype, y: ffi::N_Vector, ydot: ffi::N_Vector,
        ys: *mut ffi::N_Vector, ysdot: *mut ffi::N_Vector, @user,
        _tmp1: ffi::N_Vector, _tmp2: ffi::N_Vector
    )
    |s, _, n = len_of(y)| {
        s.linearise_for_sensitivities(t, slice_of(y, n), slice_of(ydot, n))?;
        for i in 0..ns.max(0) as usize {
            // CVODES passes arrays of Ns distinct live vectors of y's length.
            s.sensitivity_rhs(i, slice_of(*ys.add(i), n), slice_of_mut(*ysdot.add(i), n))?;
        }
        Ok(())
    }
}

/// SUNDIALS' error handler: keeps the last message (instead of printing it to stderr) so that
/// the decoded error can carry it.
pub(super) unsafe extern "C" fn error_handler<S>(
    _code: c_int,
    module: *const c_char,
    function: *const c_char,
    msg: *mut c_char,
    user: *mut c_void,
) {
    // SAFETY: SUNDIALS calls this with the user data it was given (the `UserData` this module
    // boxed) and live vectors and matrices of the state's size.
    unsafe {
        let text = |p: *const c_char| {
            if p.is_null() {
                String::new()
            } else {
                CStr::from_ptr(p).to_string_lossy().into_owned()
            }
        };
        let m = format!("[{}] {}: {}", text(module), text(function), text(msg));
        // No user code runs here, and formatting cannot panic short of an allocation failure
        // (which aborts anyway); still, never unwind into C.
        let _ = catch_unwind(AssertUnwindSafe(|| {
            let ud = &mut *user.cast::<UserData<S>>();
            ud.sundials_message = Some(m);
        }));
    }
}
