//! CVODE (variable-order BDF with Newton iterations) with either SUNDIALS' banded
//! difference-quotient Jacobian or matrix-free SPGMR with SUNDIALS' band preconditioner.

use super::callbacks::{cvode_jacobian, cvode_rhs, cvode_roots, error_handler, OdeSystem};
use super::context::Context;
use super::error::{check, Module, SundialsError};
use super::ffi;
use super::linsol::{BandFactorisation, LinearSolver};
use super::matrix::BandMatrix;
use super::nvector::NVector;
use super::solver_memory::{SolverMem, StepOutcome, UserBox};
use super::Counters;
use std::os::raw::c_int;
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
    /// Which band LU factors the Newton matrix (band linear solvers only).
    pub band_lu: BandFactorisation,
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

/// A CVODE integrator of `S`. Fields drop in declaration order: integrator memory, linear
/// solver, matrix, vector, user data; the context (held by all of them) last.
#[derive(Debug)]
pub struct Cvode<S: OdeSystem> {
    mem: SolverMem,
    linsol: LinearSolver,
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
        let user = UserBox::new(system, cfg.roots);
        let atol = NVector::from_slice(&ctx, &cfg.atol)?;
        let (matrix, linsol) = match cfg.linear {
            CvodeLinearSolver::BandDq { mu, ml } | CvodeLinearSolver::BandUser { mu, ml } => {
                let m = BandMatrix::new(&ctx, n, mu, ml)?;
                let ls = LinearSolver::band_with(&ctx, &y, &m, n, mu, ml, cfg.band_lu)?;
                (Some(m), ls)
            }
            CvodeLinearSolver::SpgmrBandPrec { maxl, .. } => {
                (None, LinearSolver::spgmr(&ctx, &y, maxl)?)
            }
        };
        // Last, so that it drops first on any early return below.
        // SAFETY: CVodeCreate's memory, freed by CVodeFree.
        let mem = unsafe {
            SolverMem::new(
                ffi::CVodeCreate(ffi::CV_BDF, ctx.raw()),
                ffi::CVodeFree,
                "CVodeCreate",
            )?
        };
        let raw = mem.raw();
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
            linsol,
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
                let f = ffi::CVodeSetStopTime(self.mem.raw(), stop_time);
                self.decode(f, Module::Cvode, "CVodeSetStopTime")?;
                self.stop_time = stop_time;
            }
            ffi::CVode(
                self.mem.raw(),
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
        let flag = unsafe { ffi::CVodeRootInit(self.mem.raw(), 0, None) };
        self.decode(flag, Module::Cvode, "CVodeRootInit")?;
        self.user.get_mut().roots = 0;
        Ok(())
    }

    /// The current state.
    pub fn y(&self) -> &[f64] {
        self.y.as_slice()
    }

    /// The user problem; an error once one of its callbacks panicked (the solver is then
    /// poisoned: the problem's state is unknown).
    pub fn system(&mut self) -> Result<&mut S, SundialsError> {
        let t = self.current_time();
        self.user.system(t)
    }

    /// The integrator's current internal time.
    pub fn current_time(&self) -> f64 {
        self.mem.real(ffi::CVodeGetCurrentTime)
    }

    /// The size of the last internal step.
    pub fn last_step(&self) -> f64 {
        self.mem.real(ffi::CVodeGetLastStep)
    }

    /// CVODE's own statistics (the band preconditioner's rhs evaluations count as linear-solver
    /// evaluations, and its evaluations as preconditioner evaluations).
    pub fn counters(&self) -> Counters {
        let m = &self.mem;
        let mut lin_fn_evals = m.long(ffi::CVodeGetNumLinRhsEvals);
        if let CvodeLinearSolver::SpgmrBandPrec { .. } = self.linear {
            lin_fn_evals += m.long(ffi::CVBandPrecGetNumRhsEvals);
        }
        Counters {
            steps: m.long(ffi::CVodeGetNumSteps),
            fn_evals: m.long(ffi::CVodeGetNumRhsEvals),
            lin_fn_evals,
            jac_evals: m.long(ffi::CVodeGetNumJacEvals),
            prec_evals: m.long(ffi::CVodeGetNumPrecEvals),
            lin_setups: m.long(ffi::CVodeGetNumLinSolvSetups),
            lin_iters: m.long(ffi::CVodeGetNumLinIters),
            nonlin_iters: m.long(ffi::CVodeGetNumNonlinSolvIters),
            nonlin_conv_fails: m.long(ffi::CVodeGetNumNonlinSolvConvFails),
            step_solve_fails: m.long(ffi::CVodeGetNumStepSolveFails),
            err_test_fails: m.long(ffi::CVodeGetNumErrTestFails),
            last_step: m.real(ffi::CVodeGetLastStep),
            current_step: m.real(ffi::CVodeGetCurrentStep),
            current_time: self.current_time(),
        }
    }

    /// The integrator memory, for the sensitivity extension (`cvodes_sens`).
    pub(super) fn raw_mem(&self) -> *mut std::os::raw::c_void {
        self.mem.raw()
    }

    /// The context every handle of this integrator holds.
    pub(super) fn context(&self) -> &Rc<Context> {
        &self._ctx
    }

    /// Maps a return flag through the decoder; a panic caught in a callback or in the linear
    /// solver takes precedence.
    pub(super) fn decode(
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
