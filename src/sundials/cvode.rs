//! CVODE (variable-order BDF with Newton iterations) with either SUNDIALS' banded
//! difference-quotient Jacobian or matrix-free SPGMR with SUNDIALS' band preconditioner.

use super::callbacks::{
    cvode_error_weights, cvode_jacobian, cvode_rhs, cvode_roots, error_handler, OdeSystem,
};
use super::context::Context;
use super::error::{check, Module, SundialsError};
use super::ffi;
use super::linsol::{BandFactorisation, LinearSolver};
use super::matrix::BandMatrix;
use super::nvector::NVector;
use super::solver_memory::{
    checked, forward_to_core, init_roots, Core, OneStep, SolverMem, StepOutcome, UserBox, CVODE,
};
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
/// solver and user data (the `Core`), matrix, vector; the context (held by all of them) last.
#[derive(Debug)]
pub struct Cvode<S: OdeSystem> {
    pub(super) core: Core<S>,
    _matrix: Option<BandMatrix>,
    y: NVector,
    linear: CvodeLinearSolver,
    _ctx: Rc<Context>,
}

forward_to_core!(Cvode<S: OdeSystem>);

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
            checked!(
                ck,
                Cvode,
                CVodeSetErrHandlerFn(raw, Some(error_handler::<S>), user.ptr())
            )?;
            checked!(ck, Cvode, CVodeInit(raw, Some(cvode_rhs::<S>), t0, y.raw()))?;
            checked!(ck, Cvode, CVodeSetUserData(raw, user.ptr()))?;
            checked!(ck, Cvode, CVodeSVtolerances(raw, cfg.rtol, atol.raw()))?;
            let a = matrix.as_ref().map_or(std::ptr::null_mut(), |m| m.raw());
            checked!(ck, CvodeLs, CVodeSetLinearSolver(raw, linsol.raw(), a))?;
            match cfg.linear {
                CvodeLinearSolver::BandDq { .. } => {
                    checked!(ck, CvodeLs, CVodeSetJacFn(raw, None))?;
                }
                CvodeLinearSolver::BandUser { .. } => {
                    checked!(ck, CvodeLs, CVodeSetJacFn(raw, Some(cvode_jacobian::<S>)))?;
                }
                CvodeLinearSolver::SpgmrBandPrec { mu, ml, .. } => {
                    checked!(
                        ck,
                        CvodeLs,
                        CVBandPrecInit(
                            raw,
                            n as ffi::sunindextype,
                            mu as ffi::sunindextype,
                            ml as ffi::sunindextype
                        )
                    )?;
                }
            }
            checked!(ck, Cvode, CVodeSetMaxNumSteps(raw, -1))?;
            if let Some(c) = cfg.nonlin_conv_coef {
                checked!(ck, Cvode, CVodeSetNonlinConvCoef(raw, c))?;
            }
            if let Some(h) = cfg.max_step {
                checked!(ck, Cvode, CVodeSetMaxStep(raw, h))?;
            }
            init_roots(
                cfg.roots,
                cfg.root_direction.as_deref(),
                |n| checked!(ck, Cvode, CVodeRootInit(raw, n, Some(cvode_roots::<S>))),
                |dir| checked!(ck, Cvode, CVodeSetRootDirection(raw, dir)),
            )?;
        }
        Ok(Self {
            core: Core::new(mem, linsol, user, &CVODE),
            _matrix: matrix,
            y,
            linear: cfg.linear,
            _ctx: ctx,
        })
    }

    /// Takes one internal step towards `stop_time` without passing it (CV_ONE_STEP with
    /// CVodeSetStopTime); the state is then in [`Self::y`].
    pub fn step(&mut self, stop_time: f64) -> Result<(f64, StepOutcome), SundialsError> {
        let y = self.y.raw();
        self.core.step(stop_time, |mem, t| {
            // SAFETY: live memory and vector; callbacks guarded.
            unsafe { ffi::CVode(mem, stop_time, y, t, ffi::CV_ONE_STEP) }
        })
    }

    /// Replaces the tolerances of the configuration by the system's own error weights
    /// ([`OdeSystem::error_weights`], CVodeWFtolerances), from the next call of CVODE on.
    /// CVODE evaluates them at the start of every step; rtol and atol of the configuration no
    /// longer apply.
    pub fn use_error_weights(&mut self) -> Result<(), SundialsError> {
        let raw = self.core.raw();
        let mut ck = |flag, module, function| self.core.decode(flag, module, function);
        // SAFETY: live memory; the trampoline matches CVEwtFn and CVODE passes it the user data
        // (CVODE sets its weight-function data to the user data in its initial setup).
        unsafe {
            checked!(
                ck,
                Cvode,
                CVodeWFtolerances(raw, Some(cvode_error_weights::<S>))
            )?
        };
        Ok(())
    }

    /// The current state.
    pub fn y(&self) -> &[f64] {
        self.y.as_slice()
    }

    /// CVODE's own statistics (the band preconditioner's rhs evaluations count as linear-solver
    /// evaluations, and its evaluations as preconditioner evaluations).
    pub fn counters(&self) -> Counters {
        let mut counters = self.core.counters();
        if let CvodeLinearSolver::SpgmrBandPrec { .. } = self.linear {
            counters.lin_fn_evals += self.core.long(ffi::CVBandPrecGetNumRhsEvals);
        }
        counters
    }

    /// The integrator memory, for the sensitivity extension (`cvodes_sens`).
    pub(super) fn raw_mem(&self) -> *mut std::os::raw::c_void {
        self.core.raw()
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
        self.core.decode(flag, module, function)
    }
}
