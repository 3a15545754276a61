//! IDA (variable-order BDF for DAEs F(t, y, y') = 0) with a band LU linear solver and a
//! user-supplied analytic band Jacobian.

use super::callbacks::{
    error_handler, ida_error_weights, ida_jacobian, ida_residual, ida_roots, DaeSystem,
};
use super::context::Context;
use super::error::{check, Module, SundialsError};
use super::ffi;
use super::linsol::{BandFactorisation, LinearSolver};
use super::matrix::BandMatrix;
use super::newton::{NewtonOptions, NewtonSolver};
use super::nvector::NVector;
use super::solver_memory::{SolverMem, StepOutcome, UserBox};
use super::Counters;
use std::os::raw::c_int;
use std::rc::Rc;

/// How IDA is set up.
#[derive(Clone, Debug, Default, PartialEq)]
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
    /// no option for this: a Newton solver of our own ([`super::newton`], SUNDIALS' inside) is
    /// attached with IDASetNonlinearSolver and asks for a linear-solver setup at every solve.
    pub jacobian_every_step: bool,
    /// Which band LU factors the Newton matrix.
    pub band_lu: BandFactorisation,
    /// Write a trace of every Newton iteration to this file (see [`super::newton_trace`]).
    #[cfg(feature = "newton-trace")]
    pub newton_trace: Option<std::path::PathBuf>,
}

/// An IDA integrator of `S`. Fields drop in declaration order: integrator memory, Newton and
/// linear solver, matrix, vectors, user data; the context (held by all of them) last.
#[derive(Debug)]
pub struct Ida<S: DaeSystem> {
    mem: SolverMem,
    _nls: Option<NewtonSolver>,
    linsol: LinearSolver,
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
        let user = UserBox::new(system, cfg.roots);
        let (mu, ml) = cfg.bandwidths;
        let matrix = BandMatrix::new(&ctx, n, mu, ml)?;
        let linsol = LinearSolver::band_with(&ctx, &y, &matrix, n, mu, ml, cfg.band_lu)?;
        let atol = NVector::from_slice(&ctx, &cfg.atol)?;
        let id = NVector::from_slice(&ctx, &cfg.id)?;
        let constraints = match &cfg.constraints {
            Some(c) => Some(NVector::from_slice(&ctx, c)?),
            None => None,
        };
        #[cfg(feature = "newton-trace")]
        let traced = cfg.newton_trace.is_some();
        #[cfg(not(feature = "newton-trace"))]
        let traced = false;
        let nls = if cfg.jacobian_every_step || traced {
            let options = NewtonOptions {
                setup_every_solve: cfg.jacobian_every_step,
                #[cfg(feature = "newton-trace")]
                trace: cfg.newton_trace.clone(),
            };
            Some(NewtonSolver::new(&ctx, &y, &options)?)
        } else {
            None
        };
        // Last, so that it drops first on any early return below.
        // SAFETY: IDACreate's memory, freed by IDAFree.
        let mem = unsafe { SolverMem::new(ffi::IDACreate(ctx.raw()), ffi::IDAFree, "IDACreate")? };
        let raw = mem.raw();
        let ck = |flag, module, function| check(flag, module, function, t0, || user.get().detail());
        // SAFETY: every pointer is live: `mem`, the vectors (IDA copies atol, id and constraints),
        // the matrix, linear solver and Newton solver (owned by the returned struct, dropped after
        // `mem`; IDAFree leaves a Newton solver it did not create alone) and the user data (boxed,
        // dropped after `mem`). The callbacks match IDA's prototypes.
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
            if let Some(newton) = &nls {
                // Before IDASetMaxNonlinIters: attaching a solver resets it to IDA's 4.
                ck(
                    ffi::IDASetNonlinearSolver(raw, newton.raw()),
                    Module::Ida,
                    "IDASetNonlinearSolver",
                )?;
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
            if let Some(c) = &constraints {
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
            _nls: nls,
            linsol,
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
        let flag = unsafe { ffi::IDACalcIC(self.mem.raw(), ffi::IDA_YA_YDP_INIT, t_first) };
        self.decode(flag, Module::Ida, "IDACalcIC")?;
        // SAFETY: writes into our own vectors.
        let flag = unsafe { ffi::IDAGetConsistentIC(self.mem.raw(), self.y.raw(), self.yp.raw()) };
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
                let f = ffi::IDASetStopTime(self.mem.raw(), stop_time);
                self.decode(f, Module::Ida, "IDASetStopTime")?;
                self.stop_time = stop_time;
            }
            ffi::IDASolve(
                self.mem.raw(),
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
        let flag = unsafe { ffi::IDAGetRootInfo(self.mem.raw(), info.as_mut_ptr()) };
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
        let flag = unsafe { ffi::IDAWFtolerances(self.mem.raw(), Some(ida_error_weights::<S>)) };
        self.decode(flag, Module::Ida, "IDAWFtolerances")?;
        Ok(())
    }

    /// Stops root finding (no further root evaluations).
    pub fn disable_roots(&mut self) -> Result<(), SundialsError> {
        // SAFETY: IDARootInit with 0 functions frees the root data.
        let flag = unsafe { ffi::IDARootInit(self.mem.raw(), 0, None) };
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

    /// The user problem; an error once one of its callbacks panicked (the solver is then
    /// poisoned: the problem's state is unknown).
    pub fn system(&mut self) -> Result<&mut S, SundialsError> {
        let t = self.current_time();
        self.user.system(t)
    }

    /// The integrator's current internal time.
    pub fn current_time(&self) -> f64 {
        self.mem.real(ffi::IDAGetCurrentTime)
    }

    /// The size of the last internal step.
    pub fn last_step(&self) -> f64 {
        self.mem.real(ffi::IDAGetLastStep)
    }

    /// IDA's own statistics.
    pub fn counters(&self) -> Counters {
        let m = &self.mem;
        Counters {
            steps: m.long(ffi::IDAGetNumSteps),
            fn_evals: m.long(ffi::IDAGetNumResEvals),
            lin_fn_evals: m.long(ffi::IDAGetNumLinResEvals),
            jac_evals: m.long(ffi::IDAGetNumJacEvals),
            prec_evals: 0,
            lin_setups: m.long(ffi::IDAGetNumLinSolvSetups),
            lin_iters: 0,
            nonlin_iters: m.long(ffi::IDAGetNumNonlinSolvIters),
            nonlin_conv_fails: m.long(ffi::IDAGetNumNonlinSolvConvFails),
            step_solve_fails: m.long(ffi::IDAGetNumStepSolveFails),
            err_test_fails: m.long(ffi::IDAGetNumErrTestFails),
            last_step: m.real(ffi::IDAGetLastStep),
            current_step: m.real(ffi::IDAGetCurrentStep),
            current_time: self.current_time(),
        }
    }

    /// Maps a return flag through the decoder; a panic caught in a callback or in the linear
    /// solver takes precedence.
    fn decode(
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
