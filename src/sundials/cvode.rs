//! CVODE (variable-order BDF with Newton iterations) with either SUNDIALS' banded
//! difference-quotient Jacobian or matrix-free SPGMR with SUNDIALS' band preconditioner.

use super::callbacks::{cvode_jacobian, cvode_rhs, cvode_roots, error_handler, OdeSystem};
use super::context::Context;
use super::error::{check, null_error, Module, SundialsError};
use super::ffi;
use super::ida::{StepOutcome, UserBox};
use super::linsol::LinearSolver;
use super::matrix::BandMatrix;
use super::nvector::NVector;
use super::Counters;
use std::os::raw::{c_int, c_long, c_void};
use std::rc::Rc;

/// The linear solver inside CVODE's Newton iteration.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CvodeLinearSolver {
    /// Band LU on a difference-quotient Jacobian restricted to half-bandwidths (mu, ml)
    /// (CVodeSetJacFn(NULL): mu + ml + 1 rhs evaluations per Jacobian).
    BandDq {
        /// Upper half-bandwidth.
        mu: usize,
        /// Lower half-bandwidth.
        ml: usize,
    },
    /// Band LU on the user's band Jacobian [`OdeSystem::jacobian`] with half-bandwidths (mu, ml).
    BandUser {
        /// Upper half-bandwidth.
        mu: usize,
        /// Lower half-bandwidth.
        ml: usize,
    },
    /// Matrix-free GMRES (left-preconditioned, Krylov dimension `maxl`, 0 = SUNDIALS' default 5)
    /// with the band difference-quotient preconditioner CVBandPrecInit(mu, ml).
    SpgmrBandPrec {
        /// Upper half-bandwidth of the preconditioner.
        mu: usize,
        /// Lower half-bandwidth of the preconditioner.
        ml: usize,
        /// Krylov subspace dimension.
        maxl: usize,
    },
}

/// How CVODE is set up.
#[derive(Clone, Debug, PartialEq)]
pub struct CvodeConfig {
    /// Scalar relative tolerance.
    pub rtol: f64,
    /// Absolute tolerance per unknown.
    pub atol: Vec<f64>,
    /// The linear solver.
    pub linear: CvodeLinearSolver,
    /// Number of root functions of [`OdeSystem::roots`].
    pub roots: usize,
    /// Root directions (-1 only decreasing, 1 only increasing, 0 both); None: both.
    pub root_direction: Option<Vec<i32>>,
    /// Largest step size, if bounded.
    pub max_step: Option<f64>,
    /// Safety factor of the Newton convergence test (CVodeSetNonlinConvCoef); None: SUNDIALS'
    /// default 0.1.
    pub nonlin_conv_coef: Option<f64>,
}

#[derive(Debug)]
struct CvodeMem(*mut c_void);

impl Drop for CvodeMem {
    fn drop(&mut self) {
        // SAFETY: created by CVodeCreate, freed once, first of all the solver's handles.
        unsafe { ffi::CVodeFree(&mut self.0) }
    }
}

/// A CVODE integrator of `S`. Fields drop in declaration order: integrator memory, linear
/// solver, matrix, vector, user data; the context (held by all of them) last.
#[derive(Debug)]
pub struct Cvode<S: OdeSystem> {
    mem: CvodeMem,
    _linsol: LinearSolver,
    _matrix: Option<BandMatrix>,
    y: NVector,
    user: UserBox<S>,
    linear: CvodeLinearSolver,
    stop_time: f64,
    _ctx: Rc<Context>,
}

impl<S: OdeSystem> Cvode<S> {
    /// Sets up CVODE (BDF, Newton) for `system` from (t0, y0).
    pub fn new(system: S, t0: f64, y0: &[f64], cfg: &CvodeConfig) -> Result<Self, SundialsError> {
        let n = y0.len();
        assert_eq!(cfg.atol.len(), n);
        let ctx = Context::new()?;
        let y = NVector::from_slice(&ctx, y0)?;
        // SAFETY: creates CVODE memory owned by CvodeMem.
        let raw = unsafe { ffi::CVodeCreate(ffi::CV_BDF, ctx.raw()) };
        if raw.is_null() {
            return Err(null_error("CVodeCreate"));
        }
        let mem = CvodeMem(raw);
        let user = UserBox::new(system, cfg.roots);
        let atol = NVector::from_slice(&ctx, &cfg.atol)?;
        let (matrix, linsol) = match cfg.linear {
            CvodeLinearSolver::BandDq { mu, ml } | CvodeLinearSolver::BandUser { mu, ml } => {
                let m = BandMatrix::new(&ctx, n, mu, ml)?;
                let ls = LinearSolver::band_fast(&ctx, &y, &m, n, mu, ml)?;
                (Some(m), ls)
            }
            CvodeLinearSolver::SpgmrBandPrec { maxl, .. } => {
                (None, LinearSolver::spgmr(&ctx, &y, maxl)?)
            }
        };
        let ck = |flag, module, function| check(flag, module, function, t0, || user.get().detail());
        // SAFETY: as in Ida::new: all handles are live and outlive `mem`; callbacks match
        // CVODE's prototypes.
        unsafe {
            ck(
                ffi::CVodeSetErrHandlerFn(raw, Some(error_handler::<S>), user.ptr()),
                Module::Cvode,
                "CVodeSetErrHandlerFn",
            )?;
            ck(
                ffi::CVodeInit(raw, Some(cvode_rhs::<S>), t0, y.raw()),
                Module::Cvode,
                "CVodeInit",
            )?;
            ck(
                ffi::CVodeSetUserData(raw, user.ptr()),
                Module::Cvode,
                "CVodeSetUserData",
            )?;
            ck(
                ffi::CVodeSVtolerances(raw, cfg.rtol, atol.raw()),
                Module::Cvode,
                "CVodeSVtolerances",
            )?;
            let a = matrix.as_ref().map_or(std::ptr::null_mut(), |m| m.raw());
            ck(
                ffi::CVodeSetLinearSolver(raw, linsol.raw(), a),
                Module::CvodeLs,
                "CVodeSetLinearSolver",
            )?;
            match cfg.linear {
                CvodeLinearSolver::BandDq { .. } => {
                    ck(
                        ffi::CVodeSetJacFn(raw, None),
                        Module::CvodeLs,
                        "CVodeSetJacFn",
                    )?;
                }
                CvodeLinearSolver::BandUser { .. } => {
                    ck(
                        ffi::CVodeSetJacFn(raw, Some(cvode_jacobian::<S>)),
                        Module::CvodeLs,
                        "CVodeSetJacFn",
                    )?;
                }
                CvodeLinearSolver::SpgmrBandPrec { mu, ml, .. } => {
                    ck(
                        ffi::CVBandPrecInit(
                            raw,
                            n as ffi::sunindextype,
                            mu as ffi::sunindextype,
                            ml as ffi::sunindextype,
                        ),
                        Module::CvodeLs,
                        "CVBandPrecInit",
                    )?;
                }
            }
            ck(
                ffi::CVodeSetMaxNumSteps(raw, -1),
                Module::Cvode,
                "CVodeSetMaxNumSteps",
            )?;
            if let Some(c) = cfg.nonlin_conv_coef {
                ck(
                    ffi::CVodeSetNonlinConvCoef(raw, c),
                    Module::Cvode,
                    "CVodeSetNonlinConvCoef",
                )?;
            }
            if let Some(h) = cfg.max_step {
                ck(
                    ffi::CVodeSetMaxStep(raw, h),
                    Module::Cvode,
                    "CVodeSetMaxStep",
                )?;
            }
            if cfg.roots > 0 {
                ck(
                    ffi::CVodeRootInit(raw, cfg.roots as c_int, Some(cvode_roots::<S>)),
                    Module::Cvode,
                    "CVodeRootInit",
                )?;
                if let Some(dir) = &cfg.root_direction {
                    assert_eq!(dir.len(), cfg.roots);
                    let mut dir: Vec<c_int> = dir.clone();
                    ck(
                        ffi::CVodeSetRootDirection(raw, dir.as_mut_ptr()),
                        Module::Cvode,
                        "CVodeSetRootDirection",
                    )?;
                }
            }
        }
        Ok(Self {
            mem,
            _linsol: linsol,
            _matrix: matrix,
            y,
            user,
            linear: cfg.linear,
            stop_time: f64::NAN,
            _ctx: ctx,
        })
    }

    /// Takes one internal step towards `stop_time` without passing it (CV_ONE_STEP with
    /// CVodeSetStopTime); the state is then in [`Self::y`].
    pub fn step(&mut self, stop_time: f64) -> Result<(f64, StepOutcome), SundialsError> {
        let mut t = 0.0;
        // SAFETY: live memory and vector; callbacks guarded.
        let flag = unsafe {
            if stop_time != self.stop_time {
                let f = ffi::CVodeSetStopTime(self.mem.0, stop_time);
                self.decode(f, Module::Cvode, "CVodeSetStopTime")?;
                self.stop_time = stop_time;
            }
            ffi::CVode(
                self.mem.0,
                stop_time,
                self.y.raw(),
                &mut t,
                ffi::CV_ONE_STEP,
            )
        };
        let flag = self.decode(flag, Module::Cvode, "CVode")?;
        let outcome = match flag {
            ffi::CV_TSTOP_RETURN => {
                self.stop_time = f64::NAN; // CVODE clears its stop time on return
                StepOutcome::StopTime
            }
            ffi::CV_ROOT_RETURN => StepOutcome::Root,
            _ => StepOutcome::Step,
        };
        Ok((t, outcome))
    }

    /// Stops root finding.
    pub fn disable_roots(&mut self) -> Result<(), SundialsError> {
        // SAFETY: CVodeRootInit with 0 functions frees the root data.
        let flag = unsafe { ffi::CVodeRootInit(self.mem.0, 0, None) };
        self.decode(flag, Module::Cvode, "CVodeRootInit")?;
        self.user.get_mut().roots = 0;
        Ok(())
    }

    /// The current state.
    pub fn y(&self) -> &[f64] {
        self.y.as_slice()
    }

    /// The user problem.
    pub fn system(&mut self) -> &mut S {
        &mut self.user.get_mut().system
    }

    /// The integrator's current internal time.
    pub fn current_time(&self) -> f64 {
        let mut t = f64::NAN;
        // SAFETY: a query on live memory.
        unsafe { ffi::CVodeGetCurrentTime(self.mem.0, &mut t) };
        t
    }

    /// The size of the last internal step.
    pub fn last_step(&self) -> f64 {
        let mut h = f64::NAN;
        // SAFETY: a query on live memory.
        unsafe { ffi::CVodeGetLastStep(self.mem.0, &mut h) };
        h
    }

    /// CVODE's own statistics (the band preconditioner's rhs evaluations count as linear-solver
    /// evaluations, and its evaluations as preconditioner evaluations).
    pub fn counters(&self) -> Counters {
        let m = self.mem.0;
        let get = |f: unsafe extern "C" fn(*mut c_void, *mut c_long) -> c_int| {
            let mut v: c_long = 0;
            // SAFETY: CVodeGet* queries on live memory.
            unsafe { f(m, &mut v) };
            v.max(0) as u64
        };
        let mut last = 0.0;
        let mut current = 0.0;
        // SAFETY: as above.
        unsafe {
            ffi::CVodeGetLastStep(m, &mut last);
            ffi::CVodeGetCurrentStep(m, &mut current);
        }
        let mut lin_fn_evals = get(ffi::CVodeGetNumLinRhsEvals);
        if let CvodeLinearSolver::SpgmrBandPrec { .. } = self.linear {
            lin_fn_evals += get(ffi::CVBandPrecGetNumRhsEvals);
        }
        Counters {
            steps: get(ffi::CVodeGetNumSteps),
            fn_evals: get(ffi::CVodeGetNumRhsEvals),
            lin_fn_evals,
            jac_evals: get(ffi::CVodeGetNumJacEvals),
            prec_evals: get(ffi::CVodeGetNumPrecEvals),
            lin_setups: get(ffi::CVodeGetNumLinSolvSetups),
            lin_iters: get(ffi::CVodeGetNumLinIters),
            nonlin_iters: get(ffi::CVodeGetNumNonlinSolvIters),
            nonlin_conv_fails: get(ffi::CVodeGetNumNonlinSolvConvFails),
            step_solve_fails: get(ffi::CVodeGetNumStepSolveFails),
            err_test_fails: get(ffi::CVodeGetNumErrTestFails),
            last_step: last,
            current_step: current,
            current_time: self.current_time(),
        }
    }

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
