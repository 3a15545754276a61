//! What IDA and CVODE share in this layer: the owner of the integrator memory, the boxed user
//! data whose address C keeps (poisoned once a callback panicked), the outcome of one step, the
//! decoding of a return flag together with what the callbacks said, and [`Core`]: one step in
//! one-step mode, the accessors and the counters, written once over the [`Family`] table of the
//! two integrators' functions.

use super::callbacks::UserData;
use super::error::{check, null_error, Module, SundialsError};
use super::ffi;
use super::linsol::LinearSolver;
use super::Counters;
use std::os::raw::{c_int, c_long, c_void};

/// `$ck(ffi::$f(args), Module::$module, "$f")`: calls the SUNDIALS function `$f` and checks its
/// flag with `$ck`, naming the function by the identifier called.
macro_rules! checked {
    ($ck:expr, $module:ident, $f:ident($($arg:expr),* $(,)?)) => {
        $ck(ffi::$f($($arg),*), Module::$module, stringify!($f))
    };
}
pub(super) use checked;

/// Starts root finding of `roots` functions with `init(roots)` (`*RootInit`) and, if `direction`
/// is given (one entry per function), sets their directions with `set_direction`
/// (`*SetRootDirection`); nothing when there are no root functions.
pub(super) fn init_roots(
    roots: usize,
    direction: Option<&[i32]>,
    init: impl FnOnce(c_int) -> Result<c_int, SundialsError>,
    set_direction: impl FnOnce(*mut c_int) -> Result<c_int, SundialsError>,
) -> Result<(), SundialsError> {
    if roots == 0 {
        return Ok(());
    }
    init(roots as c_int)?;
    if let Some(dir) = direction {
        assert_eq!(dir.len(), roots);
        let mut dir: Vec<c_int> = dir.to_vec();
        set_direction(dir.as_mut_ptr())?;
    }
    Ok(())
}

/// A SUNDIALS function of the integrator memory and one real (`*SetStopTime`).
type SetReal = unsafe extern "C" fn(*mut c_void, ffi::realtype) -> c_int;

/// What IDA and CVODE differ in, for the parts written once in [`Core`]; the two tables are
/// [`IDA`] and [`CVODE`].
#[derive(Debug)]
pub(super) struct Family {
    /// The table of flag names of the main functions.
    module: Module,
    /// The one-step solve's name (`IDASolve`, `CVode`) and its return flags on reaching the
    /// stop time and on a root.
    solve: (&'static str, c_int, c_int),
    /// `*SetStopTime` and its name.
    set_stop_time: (SetReal, &'static str),
    /// `*RootInit` with no root functions, and its name.
    roots_off: (unsafe fn(*mut c_void) -> c_int, &'static str),
    /// `*GetCurrentTime`.
    current_time: RealQuery,
    /// `*GetLastStep`.
    last_step: RealQuery,
    /// The integrator's statistics.
    counters: fn(&SolverMem) -> Counters,
}

/// `IDARootInit` with no root functions: frees the root data.
///
/// # Safety
/// `mem` is live IDA memory.
unsafe fn ida_roots_off(mem: *mut c_void) -> c_int {
    // SAFETY: live memory (the caller's condition); with 0 functions nothing else is read.
    unsafe { ffi::IDARootInit(mem, 0, None) }
}

/// `CVodeRootInit` with no root functions: frees the root data.
///
/// # Safety
/// `mem` is live CVODE memory.
unsafe fn cvode_roots_off(mem: *mut c_void) -> c_int {
    // SAFETY: as in `ida_roots_off`.
    unsafe { ffi::CVodeRootInit(mem, 0, None) }
}

/// The two families' tables, side by side: `field: IDA's entry, CVODE's entry;`.
macro_rules! families {
    ($m:ident; $($field:ident: $ida:expr, $cvode:expr;)*; $($count:ident: $ida_count:expr, $cvode_count:expr;)*) => {
        /// IDA's table.
        pub(super) const IDA: Family = Family {
            $($field: $ida,)*
            counters: |$m| Counters { $($count: $ida_count,)* },
        };
        /// CVODE's table.
        pub(super) const CVODE: Family = Family {
            $($field: $cvode,)*
            counters: |$m| Counters { $($count: $cvode_count,)* },
        };
    };
}

families! { m;
    module: Module::Ida, Module::Cvode;
    solve: ("IDASolve", ffi::IDA_TSTOP_RETURN, ffi::IDA_ROOT_RETURN),
        ("CVode", ffi::CV_TSTOP_RETURN, ffi::CV_ROOT_RETURN);
    set_stop_time: (ffi::IDASetStopTime, "IDASetStopTime"),
        (ffi::CVodeSetStopTime, "CVodeSetStopTime");
    roots_off: (ida_roots_off, "IDARootInit"), (cvode_roots_off, "CVodeRootInit");
    current_time: ffi::IDAGetCurrentTime, ffi::CVodeGetCurrentTime;
    last_step: ffi::IDAGetLastStep, ffi::CVodeGetLastStep;
    ;
    steps: m.long(ffi::IDAGetNumSteps), m.long(ffi::CVodeGetNumSteps);
    fn_evals: m.long(ffi::IDAGetNumResEvals), m.long(ffi::CVodeGetNumRhsEvals);
    lin_fn_evals: m.long(ffi::IDAGetNumLinResEvals), m.long(ffi::CVodeGetNumLinRhsEvals);
    jac_evals: m.long(ffi::IDAGetNumJacEvals), m.long(ffi::CVodeGetNumJacEvals);
    prec_evals: 0, m.long(ffi::CVodeGetNumPrecEvals);
    lin_setups: m.long(ffi::IDAGetNumLinSolvSetups), m.long(ffi::CVodeGetNumLinSolvSetups);
    lin_iters: 0, m.long(ffi::CVodeGetNumLinIters);
    nonlin_iters: m.long(ffi::IDAGetNumNonlinSolvIters), m.long(ffi::CVodeGetNumNonlinSolvIters);
    nonlin_conv_fails: m.long(ffi::IDAGetNumNonlinSolvConvFails),
        m.long(ffi::CVodeGetNumNonlinSolvConvFails);
    step_solve_fails: m.long(ffi::IDAGetNumStepSolveFails), m.long(ffi::CVodeGetNumStepSolveFails);
    err_test_fails: m.long(ffi::IDAGetNumErrTestFails), m.long(ffi::CVodeGetNumErrTestFails);
    last_step: m.real(ffi::IDAGetLastStep), m.real(ffi::CVodeGetLastStep);
    current_step: m.real(ffi::IDAGetCurrentStep), m.real(ffi::CVodeGetCurrentStep);
    current_time: m.real(ffi::IDAGetCurrentTime), m.real(ffi::CVodeGetCurrentTime);
}

/// What an IDA or CVODE integrator owns besides its matrix, vectors and Newton solver, with the
/// operations written once for both. Fields drop in declaration order: integrator memory, linear
/// solver, user data.
#[derive(Debug)]
pub(super) struct Core<S> {
    mem: SolverMem,
    linsol: LinearSolver,
    user: UserBox<S>,
    family: &'static Family,
    /// The stop time IDA or CVODE holds (NaN: none).
    stop_time: f64,
}

impl<S> Core<S> {
    /// The parts of a finished constructor.
    pub fn new(
        mem: SolverMem,
        linsol: LinearSolver,
        user: UserBox<S>,
        family: &'static Family,
    ) -> Self {
        Self {
            mem,
            linsol,
            user,
            family,
            stop_time: f64::NAN,
        }
    }

    /// The integrator memory.
    pub fn raw(&self) -> *mut c_void {
        self.mem.raw()
    }

    /// Takes one internal step towards `stop_time` without passing it: sets the stop time if it
    /// changed, then `solve(mem, &mut t)` calls the one-step solve (IDA_ONE_STEP, CV_ONE_STEP).
    pub fn step(
        &mut self,
        stop_time: f64,
        solve: impl FnOnce(*mut c_void, &mut f64) -> c_int,
    ) -> Result<(f64, StepOutcome), SundialsError> {
        let family = self.family;
        if stop_time != self.stop_time {
            let (set_stop_time, name) = family.set_stop_time;
            // SAFETY: live memory.
            let f = unsafe { set_stop_time(self.mem.raw(), stop_time) };
            self.decode(f, family.module, name)?;
            self.stop_time = stop_time;
        }
        let mut t = 0.0;
        let flag = solve(self.mem.raw(), &mut t);
        let (name, tstop_return, root_return) = family.solve;
        let flag = self.decode(flag, family.module, name)?;
        let outcome = if flag == tstop_return {
            self.stop_time = f64::NAN; // IDA and CVODE clear their stop time on return
            StepOutcome::StopTime
        } else if flag == root_return {
            StepOutcome::Root
        } else {
            StepOutcome::Step
        };
        Ok((t, outcome))
    }

    /// Stops root finding (no further root evaluations).
    pub fn disable_roots(&mut self) -> Result<(), SundialsError> {
        let (roots_off, name) = self.family.roots_off;
        // SAFETY: live memory.
        let flag = unsafe { roots_off(self.mem.raw()) };
        self.decode(flag, self.family.module, name)?;
        self.user.get_mut().roots = 0;
        Ok(())
    }

    /// The number of root functions.
    pub fn roots(&self) -> usize {
        self.user.get().roots
    }

    /// The user problem; an error once one of its callbacks panicked (the solver is then
    /// poisoned: the problem's state is unknown).
    pub fn system(&mut self) -> Result<&mut S, SundialsError> {
        let t = self.current_time();
        self.user.system(t)
    }

    /// The integrator's current internal time.
    pub fn current_time(&self) -> f64 {
        self.mem.real(self.family.current_time)
    }

    /// The size of the last internal step.
    pub fn last_step(&self) -> f64 {
        self.mem.real(self.family.last_step)
    }

    /// The integrator's own statistics.
    pub fn counters(&self) -> Counters {
        (self.family.counters)(&self.mem)
    }

    /// A counter of this integrator.
    pub fn long(&self, query: LongQuery) -> u64 {
        self.mem.long(query)
    }

    /// Maps a return flag through the decoder; a panic caught in a callback or in the linear
    /// solver takes precedence.
    pub fn decode(
        &mut self,
        flag: c_int,
        module: Module,
        function: &'static str,
    ) -> Result<c_int, SundialsError> {
        let t = self.current_time();
        if flag < 0 {
            self.linsol.sound(t)?;
        }
        self.user.decode(flag, module, function, t)
    }
}

/// What one call of `step` reached.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StepOutcome {
    /// One internal step was taken.
    Step,
    /// The stop time was reached exactly.
    StopTime,
    /// A root was located (the state is interpolated at the root time).
    Root,
}

/// A SUNDIALS `*Get*` query of one counter.
pub(super) type LongQuery = unsafe extern "C" fn(*mut c_void, *mut c_long) -> c_int;
/// A SUNDIALS `*Get*` query of one real.
pub(super) type RealQuery = unsafe extern "C" fn(*mut c_void, *mut ffi::realtype) -> c_int;

/// One internal step at a time, as a time loop drives IDA and CVODE.
pub trait OneStep {
    /// Takes one internal step towards `stop_time` without passing it.
    fn one_step(&mut self, stop_time: f64) -> Result<(f64, StepOutcome), SundialsError>;
    /// Stops root finding (no further root evaluations).
    fn disable_roots(&mut self) -> Result<(), SundialsError>;
    /// The integrator's current internal time.
    fn current_time(&self) -> f64;
    /// The size of the last internal step.
    fn last_step(&self) -> f64;
}

/// What `Ida` and `Cvode` forward to their [`Core`] alike.
macro_rules! forward_to_core {
    ($($integrator:ident<S: $system:ident>),*) => {$(
        impl<S: $system> $integrator<S> {
            /// Stops root finding (no further root evaluations).
            pub fn disable_roots(&mut self) -> Result<(), SundialsError> {
                self.core.disable_roots()
            }

            /// The user problem; an error once one of its callbacks panicked (the solver is then
            /// poisoned: the problem's state is unknown).
            pub fn system(&mut self) -> Result<&mut S, SundialsError> {
                self.core.system()
            }

            /// The integrator's current internal time.
            pub fn current_time(&self) -> f64 {
                self.core.current_time()
            }

            /// The size of the last internal step.
            pub fn last_step(&self) -> f64 {
                self.core.last_step()
            }
        }

        impl<S: $system> OneStep for $integrator<S> {
            fn one_step(&mut self, stop_time: f64) -> Result<(f64, StepOutcome), SundialsError> {
                self.step(stop_time)
            }
            fn disable_roots(&mut self) -> Result<(), SundialsError> {
                self.core.disable_roots()
            }
            fn current_time(&self) -> f64 {
                self.core.current_time()
            }
            fn last_step(&self) -> f64 {
                self.core.last_step()
            }
        }
    )*};
}

// Invoked by ida.rs and cvode.rs, which own the two types (this file does not name them).
pub(super) use forward_to_core;

/// Owns integrator memory (IDACreate or CVodeCreate) and frees it with its `*Free`.
///
/// The integrators create it after every handle it will point to, so that it is dropped first
/// both in a finished integrator (field order) and on an early `?` in a constructor (locals
/// drop in reverse order).
#[derive(Debug)]
pub(super) struct SolverMem {
    raw: *mut c_void,
    free: unsafe extern "C" fn(*mut *mut c_void),
}

impl SolverMem {
    /// Takes ownership of `raw`, the result of `function`.
    ///
    /// # Safety
    /// `raw` is null or fresh memory of the integrator that `free` frees.
    pub unsafe fn new(
        raw: *mut c_void,
        free: unsafe extern "C" fn(*mut *mut c_void),
        function: &'static str,
    ) -> Result<Self, SundialsError> {
        if raw.is_null() {
            return Err(null_error(function));
        }
        Ok(Self { raw, free })
    }

    pub fn raw(&self) -> *mut c_void {
        self.raw
    }

    /// A counter (negative answers, which SUNDIALS never gives on live memory, as 0).
    pub fn long(&self, query: LongQuery) -> u64 {
        let mut v: c_long = 0;
        // SAFETY: a query of the matching integrator on live memory.
        unsafe { query(self.raw, &mut v) };
        v.max(0) as u64
    }

    /// A real-valued query (NaN if it fails).
    pub fn real(&self, query: RealQuery) -> f64 {
        let mut v = f64::NAN;
        // SAFETY: as in `long`.
        unsafe { query(self.raw, &mut v) };
        v
    }
}

impl Drop for SolverMem {
    fn drop(&mut self) {
        // SAFETY: created by the matching *Create, freed once, before the handles it uses.
        unsafe { (self.free)(&mut self.raw) }
    }
}

/// Owns the boxed user data whose address IDA or CVODE keeps.
#[derive(Debug)]
pub(super) struct UserBox<S>(*mut UserData<S>);

impl<S> UserBox<S> {
    pub fn new(system: S, roots: usize) -> Self {
        let mut data = UserData::new(system);
        data.roots = roots;
        Self(Box::into_raw(Box::new(data)))
    }
    pub fn ptr(&self) -> *mut c_void {
        self.0.cast()
    }
    pub fn get(&self) -> &UserData<S> {
        // SAFETY: the box is alive until drop and C only touches it during solver calls, which
        // take `&mut self` on the integrator, so no Rust reference overlaps them.
        unsafe { &*self.0 }
    }
    pub fn get_mut(&mut self) -> &mut UserData<S> {
        // SAFETY: as in `get`, exclusive through `&mut self`.
        unsafe { &mut *self.0 }
    }

    /// The user problem, unless a callback panicked inside it: its state is then unknown (the
    /// panic was caught under `AssertUnwindSafe`), so the solver is poisoned and every later
    /// access is the panic's error.
    pub fn system(&mut self, t: f64) -> Result<&mut S, SundialsError> {
        self.sound(t)?;
        Ok(&mut self.get_mut().system)
    }

    /// `Err` with the panic's message once a callback has panicked.
    pub fn sound(&self, t: f64) -> Result<(), SundialsError> {
        match &self.get().panic {
            Some(message) => Err(SundialsError::CallbackPanic {
                message: message.clone(),
                t,
            }),
            None => Ok(()),
        }
    }

    /// Maps a return flag through the decoder; a caught panic takes precedence.
    pub fn decode(
        &self,
        flag: c_int,
        module: Module,
        function: &'static str,
        t: f64,
    ) -> Result<c_int, SundialsError> {
        if flag < 0 {
            self.sound(t)?;
        }
        check(flag, module, function, t, || self.get().detail())
    }
}

impl<S> Drop for UserBox<S> {
    fn drop(&mut self) {
        // SAFETY: from Box::into_raw, freed once after the integrator memory that pointed to it.
        unsafe { drop(Box::from_raw(self.0)) }
    }
}
