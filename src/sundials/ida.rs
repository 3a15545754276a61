//! IDA (variable-order BDF for DAEs F(t, y, y') = 0) with a band LU linear solver and a
//! user-supplied analytic band Jacobian.

use super::callbacks::{
    error_handler, ida_error_weights, ida_jacobian, ida_residual, ida_roots, DaeSystem, UserData,
};
use super::context::Context;
use super::error::{check, null_error, Module, SundialsError};
use super::ffi;
use super::linsol::LinearSolver;
use super::matrix::BandMatrix;
use super::nvector::NVector;
use super::Counters;
use std::os::raw::{c_int, c_long, c_void};
use std::rc::Rc;

/// How IDA is set up.
#[derive(Clone, Debug, PartialEq)]
pub struct IdaConfig {
    /// Scalar relative tolerance.
    pub rtol: f64,
    /// Absolute tolerance per unknown.
    pub atol: Vec<f64>,
    /// 1 for differential unknowns, 0 for algebraic ones (IDASetId).
    pub id: Vec<f64>,
    /// Sign constraints per unknown (IDASetConstraints: 1 means >= 0, 0 none), if any.
    pub constraints: Option<Vec<f64>>,
    /// Upper and lower half-bandwidths of the Jacobian.
    pub bandwidths: (usize, usize),
    /// Exclude the algebraic unknowns from the local error test (IDASetSuppressAlg).
    pub suppress_alg: bool,
    /// Number of root functions of [`DaeSystem::roots`].
    pub roots: usize,
    /// Root directions (-1 only decreasing, 1 only increasing, 0 both); None: both.
    pub root_direction: Option<Vec<i32>>,
    /// Largest step size, if bounded.
    pub max_step: Option<f64>,
    /// Newton iterations per step before a convergence failure (IDASetMaxNonlinIters; IDA: 4).
    pub max_nonlin_iters: Option<i32>,
    /// Safety factor of the Newton convergence test (IDASetNonlinConvCoef; IDA: 0.33).
    pub nonlin_conv_coef: Option<f64>,
    /// Relative change of cj that triggers a new Jacobian (IDASetDeltaCjLSetup; IDA: 0.25).
    pub delta_cj_lsetup: Option<f64>,
    /// Evaluate the Jacobian (and factor the Newton matrix) at the start of every step instead
    /// of reusing it until cj changes by `delta_cj_lsetup` or a Newton iteration fails. IDA has
    /// no option for this: its own Newton solver (SUNNonlinSol_Newton, what IDAInit creates) is
    /// attached with IDASetNonlinearSolver and its solve is always asked for a linear-solver
    /// setup ([`newton_solve_with_setup`]).
    pub jacobian_every_step: bool,
}

/// What one call of [`Ida::step`] reached.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StepOutcome {
    /// One internal step was taken.
    Step,
    /// The stop time was reached exactly.
    StopTime,
    /// A root was located (the state is interpolated at the root time).
    Root,
}

/// Owns IDA's memory.
#[derive(Debug)]
struct IdaMem(*mut c_void);

impl Drop for IdaMem {
    fn drop(&mut self) {
        // SAFETY: created by IDACreate, freed once, first of all the solver's handles.
        unsafe { ffi::IDAFree(&mut self.0) }
    }
}

/// Owns a SUNNonlinearSolver attached to IDA (IDA frees only the solver it created itself).
#[derive(Debug)]
struct NewtonSolver(ffi::SUNNonlinearSolver);

impl NewtonSolver {
    fn new(ctx: &Rc<Context>, y: &NVector) -> Result<Self, SundialsError> {
        // SAFETY: y is a live template vector of the problem's size.
        let raw = unsafe { ffi::SUNNonlinSol_Newton(y.raw(), ctx.raw()) };
        if raw.is_null() {
            return Err(null_error("SUNNonlinSol_Newton"));
        }
        Ok(Self(raw))
    }
}

impl Drop for NewtonSolver {
    fn drop(&mut self) {
        // SAFETY: created by SUNNonlinSol_Newton, freed once, after the IDA memory using it.
        unsafe {
            ffi::SUNNonlinSolFree(self.0);
        }
    }
}

/// SUNDIALS' Newton solve with `callLSetup` always true: IDA evaluates the Jacobian and
/// factors the Newton matrix before the first iteration of every step (IDA's bookkeeping of
/// cj_old, cjratio and the rate constant runs as after any setup). Everything else is
/// SUNNonlinSolSolve_Newton's, including the failure handling: with a current Jacobian a
/// failed iteration is a step failure at once (IDA cuts h).
unsafe extern "C" fn newton_solve_with_setup(
    nls: ffi::SUNNonlinearSolver,
    y0: ffi::N_Vector,
    ycor: ffi::N_Vector,
    w: ffi::N_Vector,
    tol: ffi::realtype,
    _call_lsetup: c_int,
    mem: *mut c_void,
) -> c_int {
    ffi::SUNNonlinSolSolve_Newton(nls, y0, ycor, w, tol, 1, mem)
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
}

impl<S> Drop for UserBox<S> {
    fn drop(&mut self) {
        // SAFETY: from Box::into_raw, freed once after the integrator memory that pointed to it.
        unsafe { drop(Box::from_raw(self.0)) }
    }
}

/// An IDA integrator of `S`. Fields drop in declaration order: integrator memory, linear solver,
/// matrix, vectors, user data; the context (held by all of them) last.
#[derive(Debug)]
pub struct Ida<S: DaeSystem> {
    mem: IdaMem,
    _trace: Option<super::newton_trace::Trace>,
    _nls: Option<NewtonSolver>,
    _linsol: LinearSolver,
    _matrix: BandMatrix,
    y: NVector,
    yp: NVector,
    user: UserBox<S>,
    stop_time: f64,
    _ctx: Rc<Context>,
}

impl<S: DaeSystem> Ida<S> {
    /// Sets up IDA for `system` from (t0, y0, y'0).
    pub fn new(
        system: S,
        t0: f64,
        y0: &[f64],
        yp0: &[f64],
        cfg: &IdaConfig,
    ) -> Result<Self, SundialsError> {
        let n = y0.len();
        assert!(yp0.len() == n && cfg.atol.len() == n && cfg.id.len() == n);
        let ctx = Context::new()?;
        let y = NVector::from_slice(&ctx, y0)?;
        let yp = NVector::from_slice(&ctx, yp0)?;
        // SAFETY: creates IDA memory owned by IdaMem.
        let raw = unsafe { ffi::IDACreate(ctx.raw()) };
        if raw.is_null() {
            return Err(null_error("IDACreate"));
        }
        let mem = IdaMem(raw);
        let user = UserBox::new(system, cfg.roots);
        let (mu, ml) = cfg.bandwidths;
        let matrix = BandMatrix::new(&ctx, n, mu, ml)?;
        let linsol = LinearSolver::band_fast(&ctx, &y, &matrix, n, mu, ml)?;
        let atol = NVector::from_slice(&ctx, &cfg.atol)?;
        let id = NVector::from_slice(&ctx, &cfg.id)?;
        let ck = |flag, module, function| check(flag, module, function, t0, || user.get().detail());
        // SAFETY: every pointer is live: `mem`, the vectors (IDA copies atol, id and constraints),
        // the matrix, linear solver and Newton solver (owned by the returned struct, dropped after
        // `mem`; IDAFree leaves a Newton solver it did not create alone) and the user data (boxed,
        // dropped after `mem`). The callbacks match IDA's prototypes; the Newton solver's `solve`
        // slot, written before IDA first calls it, gets a function of the same prototype.
        let mut nls = None;
        let mut trace = None;
        unsafe {
            ck(
                ffi::IDASetErrHandlerFn(raw, Some(error_handler::<S>), user.ptr()),
                Module::Ida,
                "IDASetErrHandlerFn",
            )?;
            ck(
                ffi::IDAInit(raw, Some(ida_residual::<S>), t0, y.raw(), yp.raw()),
                Module::Ida,
                "IDAInit",
            )?;
            let traced = std::env::var_os(super::newton_trace::NEWTON_TRACE_ENV).is_some();
            if cfg.jacobian_every_step || traced {
                // Before IDASetMaxNonlinIters: attaching a solver resets it to IDA's 4.
                let newton = NewtonSolver::new(&ctx, &y)?;
                ck(
                    ffi::IDASetNonlinearSolver(raw, newton.0),
                    Module::Ida,
                    "IDASetNonlinearSolver",
                )?;
                if cfg.jacobian_every_step {
                    (*(*newton.0).ops).solve = Some(newton_solve_with_setup);
                }
                if traced {
                    trace = super::newton_trace::install(raw, newton.0);
                }
                nls = Some(newton);
            }
            ck(
                ffi::IDASetUserData(raw, user.ptr()),
                Module::Ida,
                "IDASetUserData",
            )?;
            ck(
                ffi::IDASVtolerances(raw, cfg.rtol, atol.raw()),
                Module::Ida,
                "IDASVtolerances",
            )?;
            ck(ffi::IDASetId(raw, id.raw()), Module::Ida, "IDASetId")?;
            if let Some(c) = &cfg.constraints {
                let c = NVector::from_slice(&ctx, c)?;
                ck(
                    ffi::IDASetConstraints(raw, c.raw()),
                    Module::Ida,
                    "IDASetConstraints",
                )?;
            }
            ck(
                ffi::IDASetLinearSolver(raw, linsol.raw(), matrix.raw()),
                Module::IdaLs,
                "IDASetLinearSolver",
            )?;
            ck(
                ffi::IDASetJacFn(raw, Some(ida_jacobian::<S>)),
                Module::IdaLs,
                "IDASetJacFn",
            )?;
            ck(
                ffi::IDASetSuppressAlg(raw, cfg.suppress_alg as c_int),
                Module::Ida,
                "IDASetSuppressAlg",
            )?;
            // The step budget is kept by the caller (per step in one-step mode).
            ck(
                ffi::IDASetMaxNumSteps(raw, -1),
                Module::Ida,
                "IDASetMaxNumSteps",
            )?;
            if let Some(h) = cfg.max_step {
                ck(ffi::IDASetMaxStep(raw, h), Module::Ida, "IDASetMaxStep")?;
            }
            if let Some(m) = cfg.max_nonlin_iters {
                ck(
                    ffi::IDASetMaxNonlinIters(raw, m),
                    Module::Ida,
                    "IDASetMaxNonlinIters",
                )?;
            }
            if let Some(c) = cfg.nonlin_conv_coef {
                ck(
                    ffi::IDASetNonlinConvCoef(raw, c),
                    Module::Ida,
                    "IDASetNonlinConvCoef",
                )?;
            }
            if let Some(d) = cfg.delta_cj_lsetup {
                ck(
                    ffi::IDASetDeltaCjLSetup(raw, d),
                    Module::IdaLs,
                    "IDASetDeltaCjLSetup",
                )?;
            }
            if cfg.roots > 0 {
                ck(
                    ffi::IDARootInit(raw, cfg.roots as c_int, Some(ida_roots::<S>)),
                    Module::Ida,
                    "IDARootInit",
                )?;
                if let Some(dir) = &cfg.root_direction {
                    assert_eq!(dir.len(), cfg.roots);
                    let mut dir: Vec<c_int> = dir.clone();
                    ck(
                        ffi::IDASetRootDirection(raw, dir.as_mut_ptr()),
                        Module::Ida,
                        "IDASetRootDirection",
                    )?;
                }
            }
        }
        Ok(Self {
            mem,
            _trace: trace,
            _nls: nls,
            _linsol: linsol,
            _matrix: matrix,
            y,
            yp,
            user,
            stop_time: f64::NAN,
            _ctx: ctx,
        })
    }

    /// Computes consistent initial values: the algebraic unknowns and the derivatives of the
    /// differential ones from the given differential unknowns (IDACalcIC with IDA_YA_YDP_INIT),
    /// `t_first` being the first output time (it sets the scale of the first step).
    pub fn calc_ic(&mut self, t_first: f64) -> Result<(), SundialsError> {
        // SAFETY: live memory and vectors; callbacks guarded.
        let flag = unsafe { ffi::IDACalcIC(self.mem.0, ffi::IDA_YA_YDP_INIT, t_first) };
        self.decode(flag, Module::Ida, "IDACalcIC")?;
        // SAFETY: writes into our own vectors.
        let flag = unsafe { ffi::IDAGetConsistentIC(self.mem.0, self.y.raw(), self.yp.raw()) };
        self.decode(flag, Module::Ida, "IDAGetConsistentIC")?;
        Ok(())
    }

    /// Takes one internal step towards `stop_time` without passing it (IDA_ONE_STEP with
    /// IDASetStopTime). The state is then in [`Self::y`] / [`Self::yp`] at the returned time.
    pub fn step(&mut self, stop_time: f64) -> Result<(f64, StepOutcome), SundialsError> {
        let mut t = 0.0;
        // SAFETY: live memory and vectors; callbacks guarded.
        let flag = unsafe {
            if stop_time != self.stop_time {
                let f = ffi::IDASetStopTime(self.mem.0, stop_time);
                self.decode(f, Module::Ida, "IDASetStopTime")?;
                self.stop_time = stop_time;
            }
            ffi::IDASolve(
                self.mem.0,
                stop_time,
                &mut t,
                self.y.raw(),
                self.yp.raw(),
                ffi::IDA_ONE_STEP,
            )
        };
        let flag = self.decode(flag, Module::Ida, "IDASolve")?;
        let outcome = match flag {
            ffi::IDA_TSTOP_RETURN => {
                self.stop_time = f64::NAN; // IDA clears its stop time on return
                StepOutcome::StopTime
            }
            ffi::IDA_ROOT_RETURN => StepOutcome::Root,
            _ => StepOutcome::Step,
        };
        Ok((t, outcome))
    }

    /// Which root functions have a root at the last [`StepOutcome::Root`] (IDAGetRootInfo).
    pub fn root_info(&mut self) -> Result<Vec<i32>, SundialsError> {
        let mut info = vec![0 as c_int; self.user.get().roots];
        if info.is_empty() {
            return Ok(info);
        }
        // SAFETY: `info` holds one int per root function.
        let flag = unsafe { ffi::IDAGetRootInfo(self.mem.0, info.as_mut_ptr()) };
        self.decode(flag, Module::Ida, "IDAGetRootInfo")?;
        Ok(info)
    }

    /// Replaces the tolerances of the configuration by the system's own error weights
    /// ([`DaeSystem::error_weights`], IDAWFtolerances), from the next call of IDA on; call it
    /// before [`Self::calc_ic`]. IDA evaluates the weights at the start of every step (and in
    /// IDACalcIC); rtol and atol of the configuration no longer apply.
    pub fn use_error_weights(&mut self) -> Result<(), SundialsError> {
        // SAFETY: live memory; the trampoline matches IDAEwtFn and IDA passes it the user data
        // (IDA sets its weight-function data to the user data in its initial setup).
        let flag = unsafe { ffi::IDAWFtolerances(self.mem.0, Some(ida_error_weights::<S>)) };
        self.decode(flag, Module::Ida, "IDAWFtolerances")?;
        Ok(())
    }

    /// Stops root finding (no further root evaluations).
    pub fn disable_roots(&mut self) -> Result<(), SundialsError> {
        // SAFETY: IDARootInit with 0 functions frees the root data.
        let flag = unsafe { ffi::IDARootInit(self.mem.0, 0, None) };
        self.decode(flag, Module::Ida, "IDARootInit")?;
        self.user.get_mut().roots = 0;
        Ok(())
    }

    /// The current unknowns.
    pub fn y(&self) -> &[f64] {
        self.y.as_slice()
    }

    /// The current derivatives.
    pub fn yp(&self) -> &[f64] {
        self.yp.as_slice()
    }

    /// The user problem.
    pub fn system(&mut self) -> &mut S {
        &mut self.user.get_mut().system
    }

    /// The integrator's current internal time.
    pub fn current_time(&self) -> f64 {
        let mut t = f64::NAN;
        // SAFETY: a query on live memory.
        unsafe { ffi::IDAGetCurrentTime(self.mem.0, &mut t) };
        t
    }

    /// The size of the last internal step.
    pub fn last_step(&self) -> f64 {
        let mut h = f64::NAN;
        // SAFETY: a query on live memory.
        unsafe { ffi::IDAGetLastStep(self.mem.0, &mut h) };
        h
    }

    /// IDA's own statistics.
    pub fn counters(&self) -> Counters {
        let m = self.mem.0;
        let get = |f: unsafe extern "C" fn(*mut c_void, *mut c_long) -> c_int| {
            let mut v: c_long = 0;
            // SAFETY: IDAGet* queries on live memory.
            unsafe { f(m, &mut v) };
            v.max(0) as u64
        };
        let mut last = 0.0;
        let mut current = 0.0;
        // SAFETY: as above.
        unsafe {
            ffi::IDAGetLastStep(m, &mut last);
            ffi::IDAGetCurrentStep(m, &mut current);
        }
        Counters {
            steps: get(ffi::IDAGetNumSteps),
            fn_evals: get(ffi::IDAGetNumResEvals),
            lin_fn_evals: get(ffi::IDAGetNumLinResEvals),
            jac_evals: get(ffi::IDAGetNumJacEvals),
            prec_evals: 0,
            lin_setups: get(ffi::IDAGetNumLinSolvSetups),
            lin_iters: 0,
            nonlin_iters: get(ffi::IDAGetNumNonlinSolvIters),
            nonlin_conv_fails: get(ffi::IDAGetNumNonlinSolvConvFails),
            step_solve_fails: get(ffi::IDAGetNumStepSolveFails),
            err_test_fails: get(ffi::IDAGetNumErrTestFails),
            last_step: last,
            current_step: current,
            current_time: self.current_time(),
        }
    }

    /// Maps a return flag through the decoder; a caught panic takes precedence.
    fn decode(
        &mut self,
        flag: c_int,
        module: Module,
        function: &'static str,
    ) -> Result<c_int, SundialsError> {
        if flag < 0 {
            if let Some(message) = self.user.get().panic.clone() {
                return Err(SundialsError::CallbackPanic {
                    message,
                    t: self.current_time(),
                });
            }
        }
        let t = self.current_time();
        let user = &self.user;
        check(flag, module, function, t, || user.get().detail())
    }
}
