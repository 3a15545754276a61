//! IDA (variable-order BDF for DAEs F(t, y, y') = 0) with a band LU linear solver and a
//! user-supplied analytic band Jacobian.

use super::callbacks::{
    error_handler, ida_error_weights, ida_jacobian, ida_newton_setup, ida_newton_solve,
    ida_residual, ida_roots, DaeSystem,
};
use super::context::Context;
use super::error::{check, Module, SundialsError};
use super::ffi;
use super::linsol::{BandFactorisation, LinearSolver};
use super::matrix::BandMatrix;
#[cfg(any(feature = "comparisons", feature = "newton-trace"))]
use super::newton::{NewtonOptions, NewtonSolver};
use super::nvector::NVector;
use super::solver_memory::{
    checked, forward_to_core, init_roots, Core, OneStep, SolverMem, StepOutcome, UserBox, IDA,
};
use super::Counters;
use std::os::raw::c_int;
use std::rc::Rc;

/// How IDA is set up: the problem's tolerances, structure and roots, and the integrator's
/// options.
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
    /// Number of root functions of [`DaeSystem::roots`].
    pub roots: usize,
    /// Root directions (-1 only decreasing, 1 only increasing, 0 both); None: both.
    pub root_direction: Option<Vec<i32>>,
    /// The integrator's options.
    pub options: IdaOptions,
}

/// IDA's options that do not depend on the problem's size (error test, steps, Newton
/// iteration, linear solver); the defaults are IDA's own.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct IdaOptions {
    /// Exclude the algebraic unknowns from the local error test (IDASetSuppressAlg).
    pub suppress_alg: bool,
    /// Largest step size, if bounded.
    pub max_step: Option<f64>,
    /// Newton iterations per step before a convergence failure (IDASetMaxNonlinIters; IDA: 4).
    pub max_nonlin_iters: Option<i32>,
    /// Safety factor of the Newton convergence test (IDASetNonlinConvCoef; IDA: 0.33).
    pub nonlin_conv_coef: Option<f64>,
    /// Relative change of cj that triggers a new Jacobian (IDASetDeltaCjLSetup; IDA: 0.25).
    pub delta_cj_lsetup: Option<f64>,
    /// Highest BDF order (IDASetMaxOrd; IDA: 5).
    pub max_order: Option<i32>,
    /// Evaluate the Jacobian (and factor the Newton matrix) at the start of every step instead
    /// of reusing it until cj changes by `delta_cj_lsetup` or a Newton iteration fails. IDA has
    /// no option for this: a Newton solver of our own (`src/sundials/newton.rs`, SUNDIALS'
    /// inside) is attached with IDASetNonlinearSolver and asks for a linear-solver setup at
    /// every solve. Only for comparisons with the default (feature `comparisons`).
    #[cfg(feature = "comparisons")]
    pub jacobian_every_step: bool,
    /// Which band LU factors the Newton matrix.
    pub band_lu: BandFactorisation,
    /// Who solves the Newton systems: a band LU of the analytic Jacobian, or the system itself.
    pub newton_solve: IdaNewtonSolve,
    /// Write a trace of every Newton iteration to this file (see [`super::newton_trace`]).
    #[cfg(feature = "newton-trace")]
    pub newton_trace: Option<std::path::PathBuf>,
}

/// Who solves IDA's Newton systems (dF/dy + cj dF/dy') x = b.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum IdaNewtonSolve {
    /// A band LU of the analytic Jacobian of [`DaeSystem::jacobian`].
    #[default]
    Band,
    /// The system's own setup and solve ([`DaeSystem::setup_newton`],
    /// [`DaeSystem::solve_newton`]), through a custom direct SUNLinearSolver
    /// ([`LinearSolver::system`]); IDA decides when to set up, and its scaling of the solution
    /// for a changed cj is left to the system (IDASetLinearSolutionScaling off).
    System,
}

/// IDA's Newton solver of our own, where the options ask for one: a setup at every solve
/// (`jacobian_every_step`) or a trace of the iterations (`newton_trace`); None: IDA's own.
#[cfg(any(feature = "comparisons", feature = "newton-trace"))]
fn own_newton(
    ctx: &Rc<Context>,
    y: &NVector,
    options: &IdaOptions,
) -> Result<Option<NewtonSolver>, SundialsError> {
    #[cfg(feature = "comparisons")]
    let every_step = options.jacobian_every_step;
    #[cfg(not(feature = "comparisons"))]
    let every_step = false;
    #[cfg(feature = "newton-trace")]
    let traced = options.newton_trace.is_some();
    #[cfg(not(feature = "newton-trace"))]
    let traced = false;
    if !(every_step || traced) {
        return Ok(None);
    }
    let options = NewtonOptions {
        setup_every_solve: every_step,
        #[cfg(feature = "newton-trace")]
        trace: options.newton_trace.clone(),
    };
    NewtonSolver::new(ctx, y, &options).map(Some)
}

/// Without the features that use one, IDA always keeps its own Newton solver.
#[cfg(not(any(feature = "comparisons", feature = "newton-trace")))]
fn own_newton(
    _ctx: &Rc<Context>,
    _y: &NVector,
    _options: &IdaOptions,
) -> Result<Option<NewtonSolver>, SundialsError> {
    Ok(None)
}

/// No Newton solver of our own exists in this build (see [`own_newton`]).
#[cfg(not(any(feature = "comparisons", feature = "newton-trace")))]
#[derive(Debug)]
enum NewtonSolver {}

#[cfg(not(any(feature = "comparisons", feature = "newton-trace")))]
impl NewtonSolver {
    fn raw(&self) -> ffi::SUNNonlinearSolver {
        match *self {}
    }
}

/// An IDA integrator of `S`. Fields drop in declaration order: integrator memory, linear
/// solver and user data (the `Core`), Newton solver, matrix, vectors; the context (held by all
/// of them) last.
#[derive(Debug)]
pub struct Ida<S: DaeSystem> {
    pub(super) core: Core<S>,
    _nls: Option<NewtonSolver>,
    _matrix: BandMatrix,
    y: NVector,
    yp: NVector,
    _ctx: Rc<Context>,
}

forward_to_core!(Ida<S: DaeSystem>);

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
        let own_solve = cfg.options.newton_solve == IdaNewtonSolve::System;
        let (matrix, mut linsol) = if own_solve {
            // The stand-in that IDA's direct-solver interface zeroes before every setup.
            let stand_in = BandMatrix::new(&ctx, 1, 0, 0)?;
            let solver = LinearSolver::system(&ctx, user.ptr(), ida_newton_solve::<S>)?;
            (stand_in, solver)
        } else {
            let matrix = BandMatrix::new(&ctx, n, mu, ml)?;
            let solver =
                LinearSolver::band_with(&ctx, &y, &matrix, n, mu, ml, cfg.options.band_lu)?;
            (matrix, solver)
        };
        let atol = NVector::from_slice(&ctx, &cfg.atol)?;
        let id = NVector::from_slice(&ctx, &cfg.id)?;
        let constraints = match &cfg.constraints {
            Some(c) => Some(NVector::from_slice(&ctx, c)?),
            None => None,
        };
        let nls = own_newton(&ctx, &y, &cfg.options)?;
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
            checked!(
                ck,
                Ida,
                IDASetErrHandlerFn(raw, Some(error_handler::<S>), user.ptr())
            )?;
            checked!(
                ck,
                Ida,
                IDAInit(raw, Some(ida_residual::<S>), t0, y.raw(), yp.raw())
            )?;
            if let Some(newton) = &nls {
                // Before IDASetMaxNonlinIters: attaching a solver resets it to IDA's 4.
                checked!(ck, Ida, IDASetNonlinearSolver(raw, newton.raw()))?;
            }
            checked!(ck, Ida, IDASetUserData(raw, user.ptr()))?;
            checked!(ck, Ida, IDASVtolerances(raw, cfg.rtol, atol.raw()))?;
            checked!(ck, Ida, IDASetId(raw, id.raw()))?;
            if let Some(c) = &constraints {
                checked!(ck, Ida, IDASetConstraints(raw, c.raw()))?;
            }
            checked!(
                ck,
                IdaLs,
                IDASetLinearSolver(raw, linsol.raw(), matrix.raw())
            )?;
            if own_solve {
                linsol.attach(raw);
                checked!(ck, IdaLs, IDASetJacFn(raw, Some(ida_newton_setup::<S>)))?;
                checked!(ck, IdaLs, IDASetLinearSolutionScaling(raw, 0))?;
            } else {
                checked!(ck, IdaLs, IDASetJacFn(raw, Some(ida_jacobian::<S>)))?;
            }
            checked!(
                ck,
                Ida,
                IDASetSuppressAlg(raw, cfg.options.suppress_alg as c_int)
            )?;
            // The step budget is kept by the caller (per step in one-step mode).
            checked!(ck, Ida, IDASetMaxNumSteps(raw, -1))?;
            if let Some(h) = cfg.options.max_step {
                checked!(ck, Ida, IDASetMaxStep(raw, h))?;
            }
            if let Some(m) = cfg.options.max_nonlin_iters {
                checked!(ck, Ida, IDASetMaxNonlinIters(raw, m))?;
            }
            if let Some(c) = cfg.options.nonlin_conv_coef {
                checked!(ck, Ida, IDASetNonlinConvCoef(raw, c))?;
            }
            if let Some(d) = cfg.options.delta_cj_lsetup {
                checked!(ck, IdaLs, IDASetDeltaCjLSetup(raw, d))?;
            }
            if let Some(q) = cfg.options.max_order {
                checked!(ck, Ida, IDASetMaxOrd(raw, q))?;
            }
            init_roots(
                cfg.roots,
                cfg.root_direction.as_deref(),
                |n| checked!(ck, Ida, IDARootInit(raw, n, Some(ida_roots::<S>))),
                |dir| checked!(ck, Ida, IDASetRootDirection(raw, dir)),
            )?;
        }
        Ok(Self {
            core: Core::new(mem, linsol, user, &IDA),
            _nls: nls,
            _matrix: matrix,
            y,
            yp,
            _ctx: ctx,
        })
    }

    /// Computes consistent initial values: the algebraic unknowns and the derivatives of the
    /// differential ones from the given differential unknowns (IDACalcIC with IDA_YA_YDP_INIT),
    /// `t_first` being the first output time (it sets the scale of the first step).
    pub fn calc_ic(&mut self, t_first: f64) -> Result<(), SundialsError> {
        let raw = self.core.raw();
        let mut ck = |flag, module, function| self.core.decode(flag, module, function);
        // SAFETY: live memory and vectors (IDAGetConsistentIC writes into our own); callbacks
        // guarded.
        unsafe {
            checked!(ck, Ida, IDACalcIC(raw, ffi::IDA_YA_YDP_INIT, t_first))?;
            checked!(
                ck,
                Ida,
                IDAGetConsistentIC(raw, self.y.raw(), self.yp.raw())
            )?;
        }
        Ok(())
    }

    /// Takes one internal step towards `stop_time` without passing it (IDA_ONE_STEP with
    /// IDASetStopTime). The state is then in [`Self::y`] / [`Self::yp`] at the returned time.
    pub fn step(&mut self, stop_time: f64) -> Result<(f64, StepOutcome), SundialsError> {
        let (y, yp) = (self.y.raw(), self.yp.raw());
        self.core.step(stop_time, |mem, t| {
            // SAFETY: live memory and vectors; callbacks guarded.
            unsafe { ffi::IDASolve(mem, stop_time, t, y, yp, ffi::IDA_ONE_STEP) }
        })
    }

    /// Which root functions have a root at the last [`StepOutcome::Root`] (IDAGetRootInfo).
    pub fn root_info(&mut self) -> Result<Vec<i32>, SundialsError> {
        let mut info = vec![0 as c_int; self.core.roots()];
        if info.is_empty() {
            return Ok(info);
        }
        let raw = self.core.raw();
        let mut ck = |flag, module, function| self.core.decode(flag, module, function);
        // SAFETY: `info` holds one int per root function.
        unsafe { checked!(ck, Ida, IDAGetRootInfo(raw, info.as_mut_ptr()))? };
        Ok(info)
    }

    /// Replaces the tolerances of the configuration by the system's own error weights
    /// ([`DaeSystem::error_weights`], IDAWFtolerances), from the next call of IDA on; call it
    /// before [`Self::calc_ic`]. IDA evaluates the weights at the start of every step (and in
    /// IDACalcIC); from then on rtol and atol of the configuration do not apply.
    pub fn use_error_weights(&mut self) -> Result<(), SundialsError> {
        let raw = self.core.raw();
        let mut ck = |flag, module, function| self.core.decode(flag, module, function);
        // SAFETY: live memory; the trampoline matches IDAEwtFn and IDA passes it the user data
        // (IDA sets its weight-function data to the user data in its initial setup).
        unsafe { checked!(ck, Ida, IDAWFtolerances(raw, Some(ida_error_weights::<S>)))? };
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

    /// IDA's own statistics.
    pub fn counters(&self) -> Counters {
        self.core.counters()
    }
}
