//! IDA on the semi-explicit index-1 DAE of the column (MODEL.md, "The DAE handed to SUNDIALS"):
//! phi in the cells (differential) and the interior face velocities (algebraic), interleaved so
//! that the analytic Jacobian is a band of half-width 2 ([`crate::discretisation::jacobian`]).
//!
//! Driver: IDACalcIC (IDA_YA_YDP_INIT) computes the consistent initial velocities and d(phi)/dt
//! from phi(0); IDA then runs in one-step mode with its stop time at the next output, so that
//! the observer sees every internal step (the interface trace feeds the regime detection) and
//! every output lands exactly on its time. A root function on the top cell,
//! phi_top - phi0/2 (decreasing), locates the delay time T_d.

use super::{Failure, Integrator, Observer, OutputPlan, SolveError, SolverStats};
use crate::discretisation::column::delay_indicator;
use crate::discretisation::jacobian::{self, BandSink, DaeLayout};
use crate::discretisation::{check_state, muscl_dae, Column, Grid, StateError, Transport};
use crate::physics::Model;
use crate::sundials::{
    BandMut, CallbackError, CallbackResult, Counters, DaeSystem, FlushSubnormals, Ida, IdaConfig,
    StepOutcome, SundialsError,
};
use std::time::Instant;

/// IDA with the analytic band Jacobian.
///
/// Options measured on the default case to t = 8 t_s, N = 1000 (examples/compare_backends.rs;
/// steps / Jacobian evaluations / convergence failures at rtol 1e-6, before
/// `jacobian_every_step`):
/// - `suppress_alg` true: 4715 / 1202 / 916; false: 13939 / 1176 / 631 (3x the steps, h(8)
///   unchanged to 1e-6): on by default.
/// - `constraints` (phi >= 0): 4713 / 1299 / 824, 10% slower, and its step reductions break
///   the round-off conservation of mass (3.7e-10 instead of 0): off by default.
/// - `max_nonlin_iters` 8 or 12, `nonlin_conv_coef` 1.0, `delta_cj_lsetup` 0.1 and a looser
///   `velocity_atol` (1e-8, 1e-6) trade convergence failures for Newton iterations without
///   a faster run; IDA's defaults are kept.
///
/// `jacobian_every_step` (on by default). Why IDA's Newton iteration failed about once per step
/// (N = 1000, rtol 1e-8: 2652 failures in 3395 steps), from a trace of every iteration
/// (`GELCOLLAPSE_IDA_NEWTON_TRACE`, src/sundials/newton_trace.rs):
/// - the failures were not divergence (rate > 0.9: 12 of 2652) but 4 iterations that
///   converged linearly at rate ~0.14 without meeting the test; all but 1 were retried at
///   once with a fresh Jacobian at the same step size (IDAGetNumStepSolveFails: 1), which
///   converged in 2 iterations (rate ~1e-3). So the failures cost iterations and Jacobians
///   (17915 iterations, 5.3 per step), not step size: h ~ dz is set by the error test at order 5.
/// - the norm of the first correction is dominated by the face velocities at the draining
///   front (phi from 1e-3 down to 1e-10 over a few cells, v from -0.3 to -1 v_s): IDA's
///   predictor misses v there by ~1e-3 v_s against a weight of 1/(rtol |v| + atol) ~ 1e8,
///   a WRMS norm of 2000-5000 that must fall below ~0.33/ss. The Jacobian of one step earlier
///   contracts at ~0.14 per iteration (those cells drain by a factor ~e per step, the front
///   moves about a cell), too slowly for 4 iterations; a current one solves it in 2.
/// - ruled out: IDASetLinearSolutionScaling off (the failing attempts had cj = cj_old; 3705
///   steps, 2671 failures), negative trial phi (a fresh Jacobian converges quadratically),
///   round-off (the first corrections are large), and weighting v by the colloid it carries
///   (IDAWFtolerances, benches/solvers.rs `ida-weighted`): fewer failures, but then IDA
///   accepts one-iteration corrections of a stale Jacobian on the rate of the previous step
///   (its m = 0 test), the noise lowers the order to ~4 and triples the steps (9297); with a
///   fresh Jacobian per step it takes 3937 steps, no faster than the default weights.
/// - a Jacobian every step, against IDA's reuse (benches/solvers.rs `ida` vs `ida-reuse`,
///   interleaved, 5 repetitions, median wall ratio; to t = 8, atol 1e-10; max |h - h_ref| at
///   t = 0.5, 1, 2, 4, 8 against IDA at rtol 1e-11):
///
///   | N, rtol | reuse: steps / Jacobians / its / fails (step) | every step | ratio |
///   |---|---|---|---|
///   | 1000, 1e-8 | 3395 / 2695 / 17915 / 2652 (1) | 3811 / 3816 / 7944 / 0 | 1.44x |
///   | 1000, 1e-6 | 4772 / 1170 / 12616 / 911 (1) | 3212 / 3218 / 6431 / 0 | 1.35x |
///   | 4000, 1e-8 | 10328 / 9714 / 64914 / 9265 (195) | 9610 / 9835 / 26333 / 215 | 1.75x |
///   | 4000, 1e-6 | 8292 / 5301 / 41158 / 5123 (61) | 8512 / 8533 / 18203 / 6 | 1.45x |
///
///   h error, reuse -> every step: 1.4e-9 -> 9.6e-10, 5.7e-8 -> 6.5e-8, 1.2e-9 -> 5.0e-10,
///   7.3e-8 -> 7.7e-8 (CVODE at the same rtol: 1.7e-9, 1.1e-7, 4.6e-9, 1.5e-7); T_d and mass
///   conservation (to 1e-16) unchanged.
///
///   Still slower than CVODE on the reduced ODE (N = 1000, rtol 1e-8: 1.19 s against 0.74 s
///   median): IDA's own vector arithmetic on its 2N - 1 unknowns is 45% of the run (perf,
///   libsundials_nvecserial: predictor, error weights and error-test norms every step), the
///   Jacobian and its factorisation once per step another ~25%. With a Jacobian every step
///   `max_nonlin_iters` 6 turns N = 4000's 215 step failures into 29 without a faster run (more
///   iterations), and the velocity weights above no longer help: 2 iterations per step either
///   way (after a setup IDA wants 20 |correction| <= 0.33 at once, and the phi predictor alone
///   misses that).
#[derive(Clone, Debug, PartialEq)]
pub struct IdaSolver {
    /// Scalar relative tolerance.
    pub rtol: f64,
    /// Absolute tolerance on phi [-].
    pub atol: f64,
    /// Absolute tolerance on the face velocities [v_s] (they enter the Newton convergence test;
    /// with `suppress_alg` not the error test).
    pub velocity_atol: f64,
    /// Step budget.
    pub max_steps: u64,
    /// Leave the algebraic velocities out of the local error test (IDASetSuppressAlg): the
    /// velocities are slaved to phi, and controlling them too only shortens the steps
    /// (3x fewer steps on a prototype of this model, h(t) unchanged).
    pub suppress_alg: bool,
    /// Impose phi >= 0 through IDASetConstraints.
    pub constraints: bool,
    /// Flush subnormals to zero during the solve ([`FlushSubnormals`]).
    pub flush_subnormals: bool,
    /// Newton iterations per step (IDASetMaxNonlinIters; None: IDA's 4).
    pub max_nonlin_iters: Option<i32>,
    /// Newton convergence safety factor (IDASetNonlinConvCoef; None: IDA's 0.33).
    pub nonlin_conv_coef: Option<f64>,
    /// Relative cj change that forces a new Jacobian (IDASetDeltaCjLSetup; None: IDA's 0.25).
    pub delta_cj_lsetup: Option<f64>,
    /// A fresh Jacobian at every step (IdaConfig::jacobian_every_step) instead of IDA's reuse
    /// until cj changes by 25% or the Newton iteration fails: on by default (see above).
    pub jacobian_every_step: bool,
    /// Fault injection: the residual fails from this time on [t_s] (tests of the failure path).
    pub fault_at: Option<f64>,
}

impl IdaSolver {
    /// The defaults of a run with tolerances `rtol`, `atol`.
    pub fn new(rtol: f64, atol: f64) -> Self {
        Self {
            rtol,
            atol,
            velocity_atol: atol,
            max_steps: 10_000_000,
            suppress_alg: true,
            constraints: false,
            flush_subnormals: true,
            max_nonlin_iters: None,
            nonlin_conv_coef: None,
            delta_cj_lsetup: None,
            jacobian_every_step: true,
            fault_at: None,
        }
    }
}

impl Default for IdaSolver {
    fn default() -> Self {
        Self::new(1e-6, 1e-10)
    }
}

/// The column as a [`DaeSystem`].
#[derive(Debug)]
pub struct ColumnDae {
    model: Model,
    grid: Grid,
    transport: Transport,
    phi: Vec<f64>,
    v: Vec<f64>,
    delta: Vec<f64>,
    rejected: u64,
    /// Fault injection for tests of the failure path: the residual fails (fatally) from this
    /// time on [t_s].
    pub fault_at: Option<f64>,
}

impl ColumnDae {
    /// The DAE of `model` on `grid` with the paper's upwind fluxes.
    pub fn new(model: Model, grid: Grid) -> Self {
        Self::with_transport(model, grid, Transport::Upwind)
    }

    /// The DAE of `model` on `grid` with fluxes formed by `transport`.
    pub fn with_transport(model: Model, grid: Grid, transport: Transport) -> Self {
        Self {
            model,
            grid,
            transport,
            phi: vec![0.0; grid.cells],
            v: vec![0.0; grid.faces()],
            delta: vec![0.0; grid.cells],
            rejected: 0,
            fault_at: None,
        }
    }

    /// Half-bandwidths (upper, lower) of the Jacobian for `transport`.
    pub fn bandwidths(transport: Transport) -> (usize, usize) {
        match transport {
            Transport::Upwind => jacobian::BANDWIDTHS,
            Transport::Muscl(_) => muscl_dae::BANDWIDTHS,
        }
    }

    /// Rejects trial states at or above phi_m (and NaN) as recoverable, so that IDA retries with
    /// a smaller step; small negative Newton iterates are admitted (clamped in the closures).
    fn admit(&mut self, y: &[f64]) -> CallbackResult {
        DaeLayout::new(self.grid.cells).gather_phi(y, &mut self.phi);
        check_state(&self.phi, self.model.phi_m, true).map_err(|e| {
            self.rejected += 1;
            recoverable(e)
        })
    }
}

/// A state the closures cannot evaluate, as a recoverable callback failure.
pub(crate) fn recoverable(e: StateError) -> CallbackError {
    CallbackError::Recoverable(e.to_string())
}

impl DaeSystem for ColumnDae {
    fn residual(&mut self, t: f64, y: &[f64], yp: &[f64], r: &mut [f64]) -> CallbackResult {
        if let Some(at) = self.fault_at.filter(|&at| t >= at) {
            return Err(CallbackError::Fatal(format!(
                "injected fault in the residual at t = {t} t_s (--inject-fault-at {at})"
            )));
        }
        self.admit(y)?;
        match self.transport {
            Transport::Upwind => jacobian::residual(
                &self.model,
                &self.grid,
                y,
                yp,
                r,
                &mut self.phi,
                &mut self.v,
            ),
            Transport::Muscl(limiter) => muscl_dae::residual(
                &self.model,
                &self.grid,
                limiter,
                y,
                yp,
                r,
                &mut self.phi,
                &mut self.v,
                &mut self.delta,
            ),
        }
        Ok(())
    }

    fn jacobian(
        &mut self,
        _t: f64,
        cj: f64,
        y: &[f64],
        _yp: &[f64],
        jac: &mut BandMut<'_>,
    ) -> CallbackResult {
        self.admit(y)?;
        match self.transport {
            Transport::Upwind => jacobian::jacobian(
                &self.model,
                &self.grid,
                y,
                cj,
                jac,
                &mut self.phi,
                &mut self.v,
            ),
            Transport::Muscl(limiter) => muscl_dae::jacobian(
                &self.model,
                &self.grid,
                limiter,
                y,
                cj,
                jac,
                &mut self.phi,
                &mut self.v,
            ),
        }
        Ok(())
    }

    fn roots(&mut self, _t: f64, y: &[f64], _yp: &[f64], g: &mut [f64]) -> CallbackResult {
        let layout = DaeLayout::new(self.grid.cells);
        let n = self.grid.cells;
        let top = [y[layout.phi(n - 2)], y[layout.phi(n - 1)]];
        g[0] = delay_indicator(self.transport, &top, self.model.phi0);
        Ok(())
    }
}

impl BandSink for BandMut<'_> {
    #[inline]
    fn set(&mut self, row: usize, col: usize, value: f64) {
        BandMut::set(self, row, col, value);
    }
}

/// The SUNDIALS error as the integrators' error.
pub(crate) fn solve_error(e: SundialsError) -> SolveError {
    match e {
        SundialsError::Flag {
            function,
            flag,
            flag_name,
            t,
            detail,
        } => SolveError::Sundials {
            function,
            flag,
            flag_name,
            t,
            detail,
        },
        SundialsError::Null { function } => SolveError::Sundials {
            function,
            flag: 0,
            flag_name: "NULL handle".into(),
            t: 0.0,
            detail: String::new(),
        },
        SundialsError::CallbackPanic { message, t } => SolveError::CallbackPanic { message, t },
    }
}

/// Copies SUNDIALS' counters into the run statistics. `rhs_evals` counts every residual/rhs
/// evaluation, those of the integrator and those spent on difference quotients by the linear
/// solver or preconditioner (the cost measure); `steps`, `min_step` and `max_step` come from
/// the driver, which sees every step.
pub(crate) fn fill_stats(stats: &mut SolverStats, c: &Counters, krylov: bool) {
    stats.rhs_evals = c.fn_evals + c.lin_fn_evals;
    stats.jac_evals = Some(c.jac_evals);
    stats.lin_setups = Some(c.lin_setups);
    stats.nonlin_iters = Some(c.nonlin_iters);
    stats.nonlin_conv_fails = Some(c.nonlin_conv_fails);
    stats.step_solve_fails = Some(c.step_solve_fails);
    stats.err_test_fails = Some(c.err_test_fails);
    if krylov {
        stats.lin_iters = Some(c.lin_iters);
        stats.prec_evals = Some(c.prec_evals);
    }
    stats.last_step = c.last_step;
}

/// The steps of one SUNDIALS integrator as the generic driver sees them.
pub(crate) trait Stepper {
    /// One internal step towards `stop` (never past it).
    fn step(&mut self, stop: f64) -> Result<(f64, StepOutcome), SundialsError>;
    /// Size of the last step.
    fn last_step(&self) -> f64;
    /// Writes the current cell values into `phi` and face velocities (N+1) into `v`.
    fn state(&mut self, phi: &mut [f64], v: &mut [f64]);
    /// Stops root finding.
    fn disable_roots(&mut self) -> Result<(), SundialsError>;
    /// The counters so far.
    fn counters(&self) -> Counters;
    /// Whether the linear solver is iterative (its iterations are then counted).
    fn krylov(&self) -> bool {
        false
    }
}

/// Drives `stepper` from `t0` through `plan`, reporting to `observer` exactly as the explicit
/// solver does: on_step after every internal step, on_output at each plan time, on_delay once
/// (for t0 > 0 the initial state, earlier outputs and a past delay are not reported again, see
/// [`Integrator::integrate_from`](super::Integrator::integrate_from)). Returns early, with
/// `Ok`, when the observer asks to stop.
#[allow(clippy::too_many_arguments)]
pub(crate) fn drive(
    stepper: &mut dyn Stepper,
    column: &Column,
    phi: &mut [f64],
    t0: f64,
    plan: &OutputPlan,
    observer: &mut dyn Observer,
    stats: &mut SolverStats,
    max_steps: u64,
) -> Result<(), (SolveError, f64)> {
    let n = column.grid.cells;
    let mut v = vec![0.0; n + 1];
    stepper.state(phi, &mut v);
    let mut t = t0;
    let fresh = t0 == 0.0;
    if fresh {
        observer.on_step(t, phi);
    }
    if column.delay_indicator(phi) <= 0.0 {
        if fresh {
            observer.on_delay(0.0);
        }
        stepper.disable_roots().map_err(|e| (solve_error(e), t))?;
    }
    for &t_out in plan.times() {
        if t_out <= t {
            if t_out == t && fresh {
                observer.on_output(t, phi, &v);
            }
            continue;
        }
        loop {
            if observer.wants_stats() {
                let mut now = stats.clone();
                fill_stats(&mut now, &stepper.counters(), stepper.krylov());
                observer.on_stats(&now);
            }
            if observer.stop_requested() {
                return Ok(());
            }
            if stats.steps >= max_steps {
                return Err((SolveError::TooManySteps { max_steps, t }, t));
            }
            let (t_new, outcome) = stepper.step(t_out).map_err(|e| (solve_error(e), t))?;
            match outcome {
                StepOutcome::Root => {
                    observer.on_delay(t_new);
                    stepper.disable_roots().map_err(|e| (solve_error(e), t))?;
                }
                StepOutcome::Step | StepOutcome::StopTime => {
                    let landed = outcome == StepOutcome::StopTime;
                    t = if landed { t_out } else { t_new };
                    stats.record_step(stepper.last_step());
                    stepper.state(phi, &mut v);
                    observer.on_step(t, phi);
                    if landed {
                        break;
                    }
                }
            }
        }
        observer.on_output(t, phi, &v);
    }
    Ok(())
}

/// The initial unknowns of the DAE: phi(0), zero velocities (IDACalcIC computes them).
fn initial_unknowns(layout: &DaeLayout, phi: &[f64]) -> Vec<f64> {
    let mut y = vec![0.0; layout.len()];
    layout.scatter(phi, &vec![0.0; layout.cells + 1], &mut y);
    y
}

struct IdaStepper {
    ida: Ida<ColumnDae>,
    layout: DaeLayout,
}

impl Stepper for IdaStepper {
    fn step(&mut self, stop: f64) -> Result<(f64, StepOutcome), SundialsError> {
        self.ida.step(stop)
    }
    fn last_step(&self) -> f64 {
        self.ida.last_step()
    }
    fn state(&mut self, phi: &mut [f64], v: &mut [f64]) {
        self.layout.gather_phi(self.ida.y(), phi);
        self.layout.gather_v(self.ida.y(), v);
    }
    fn disable_roots(&mut self) -> Result<(), SundialsError> {
        self.ida.disable_roots()
    }
    fn counters(&self) -> Counters {
        self.ida.counters()
    }
}

impl IdaStepper {
    fn rejected(&mut self) -> u64 {
        self.ida.system().rejected
    }
}

impl IdaSolver {
    /// Sets up IDA on the column at t = 0 from `phi` and computes consistent initial values
    /// (IDACalcIC up to `t_first`). Exposed for tests of the initial velocity.
    pub fn initialise(
        &self,
        column: &Column,
        phi: &[f64],
        t_first: f64,
    ) -> Result<Ida<ColumnDae>, SundialsError> {
        self.initialise_at(column, phi, 0.0, t_first)
    }

    /// Like [`Self::initialise`], from `phi` at time `t0`: a fresh IDA at order 1 whose
    /// velocities and d(phi)/dt come from IDACalcIC. This is how a checkpoint is resumed and how
    /// `--solver auto` hands over: IDA's history cannot be saved through its public API
    /// (issue 5), and the algebraic unknowns are functions of phi anyway.
    pub fn initialise_at(
        &self,
        column: &Column,
        phi: &[f64],
        t0: f64,
        t_first: f64,
    ) -> Result<Ida<ColumnDae>, SundialsError> {
        let layout = DaeLayout::new(column.grid.cells);
        let y0 = initial_unknowns(&layout, phi);
        let yp0 = vec![0.0; layout.len()];
        let atol = (0..layout.len())
            .map(|j| {
                if j % 2 == 0 {
                    self.atol
                } else {
                    self.velocity_atol
                }
            })
            .collect();
        let constraints = self.constraints.then(|| layout.differential_id());
        let cfg = IdaConfig {
            rtol: self.rtol,
            atol,
            id: layout.differential_id(),
            constraints,
            bandwidths: ColumnDae::bandwidths(column.transport()),
            suppress_alg: self.suppress_alg,
            roots: 1,
            root_direction: Some(vec![-1]),
            max_step: None,
            max_nonlin_iters: self.max_nonlin_iters,
            nonlin_conv_coef: self.nonlin_conv_coef,
            delta_cj_lsetup: self.delta_cj_lsetup,
            jacobian_every_step: self.jacobian_every_step,
        };
        let mut system = ColumnDae::with_transport(column.model, column.grid, column.transport());
        system.fault_at = self.fault_at;
        let mut ida = Ida::new(system, t0, &y0, &yp0, &cfg)?;
        ida.calc_ic(t_first)?;
        Ok(ida)
    }
}

impl Integrator for IdaSolver {
    fn name(&self) -> &'static str {
        "ida"
    }

    fn integrate_from(
        &mut self,
        column: &mut Column,
        phi: &mut [f64],
        t0: f64,
        plan: &OutputPlan,
        observer: &mut dyn Observer,
    ) -> Result<SolverStats, Box<Failure>> {
        let start = Instant::now();
        let _flush = self.flush_subnormals.then(FlushSubnormals::new);
        let mut stats = SolverStats::named(self.name());
        let t_first = plan
            .times()
            .iter()
            .copied()
            .find(|&t| t > t0)
            .unwrap_or(plan.t_end());
        let finish = |stats: &mut SolverStats, counters: Option<Counters>| {
            if let Some(c) = counters {
                fill_stats(stats, &c, false);
            }
            stats.wall_s = start.elapsed().as_secs_f64();
        };
        let ida = match self.initialise_at(column, phi, t0, t_first) {
            Ok(ida) => ida,
            Err(e) => {
                finish(&mut stats, None);
                return Err(Box::new(Failure {
                    error: solve_error(e),
                    t_reached: t0,
                    stats,
                }));
            }
        };
        let mut stepper = IdaStepper {
            ida,
            layout: DaeLayout::new(column.grid.cells),
        };
        let result = drive(
            &mut stepper,
            column,
            phi,
            t0,
            plan,
            observer,
            &mut stats,
            self.max_steps,
        );
        finish(&mut stats, Some(stepper.counters()));
        stats.rejected_trials = Some(stepper.rejected());
        drop(stepper); // free SUNDIALS before reporting
        match result {
            Ok(()) => Ok(stats),
            Err((error, t_reached)) => Err(Box::new(Failure {
                error,
                t_reached,
                stats,
            })),
        }
    }
}
