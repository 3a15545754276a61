//! IDA on the semi-explicit index-1 DAE of the column (docs/model.md, "The DAE handed to SUNDIALS"):
//! phi in the cells (differential) and the interior face velocities (algebraic), interleaved so
//! that the analytic Jacobian is a band of half-width 2 ([`crate::discretisation::jacobian`]).
//! By default IDA's Newton systems are solved with the velocities eliminated
//! ([`crate::discretisation::velocity_elimination`]), the band Jacobian kept for comparisons.
//!
//! Driver: IDACalcIC (IDA_YA_YDP_INIT) computes the consistent initial velocities and d(phi)/dt
//! from phi(0); IDA then runs in one-step mode with its stop time at the next output, so that
//! the observer sees every internal step (the interface trace feeds the regime detection) and
//! every output lands exactly on its time. A root function on the top cell,
//! phi_top - phi0/2 (decreasing), locates the delay time T_d.

use super::driver::{self, Progress, Stepper};
use super::fault::InjectedFault;
use super::packing_gap::{self, GapWeights};
use super::{Failure, Integrator, SolveError, SolverStats, Span};
use crate::discretisation::column::delay_indicator;
use crate::discretisation::jacobian::{BandSink, DaeLayout};
use crate::discretisation::reconstructed_dae::ResidualScratch;
use crate::discretisation::velocity_elimination::VelocityElimination;
use crate::discretisation::{check_state, reconstructed_dae, Column, Grid, StateError, Transport};
use crate::physics::Model;
use crate::sundials::{
    BandMut, CallbackError, CallbackResult, Counters, DaeSystem, Ida, IdaConfig, IdaNewtonSolve,
    IdaOptions, OneStep, StepOutcome, SundialsError,
};

/// IDA on the column. Its defaults ([`Self::new`]: algebraic variables out of the error test,
/// no constraints, the Newton systems solved with the velocities eliminated and IDA's reuse of
/// its setups, IDA's Newton settings) were chosen by the measurements in `docs/performance.md`;
/// `with_band_jacobian` (feature `comparisons`) is the band LU of the analytic Jacobian at
/// every step.
#[derive(Clone, Debug, PartialEq)]
pub struct IdaSolver {
    /// Scalar relative tolerance.
    pub rtol: f64,
    /// Absolute tolerance on phi [-].
    pub atol: f64,
    /// Absolute tolerance on the face velocities \[v_s\] (they enter the Newton convergence test;
    /// with `options.suppress_alg` not the error test), on grids of up to 1000 cells; on N > 1000
    /// cells it is multiplied by (N/1000)^`velocity_atol_exponent` ([`Self::velocity_atol_on`]).
    pub velocity_atol: f64,
    /// How the velocities' tolerance grows with the grid beyond 1000 cells (0: not at all).
    pub velocity_atol_exponent: f64,
    /// Step budget.
    pub max_steps: u64,
    /// Impose phi >= 0 through IDASetConstraints.
    pub constraints: bool,
    /// Cap each cell's local-error tolerance at this fraction of its gap to maximum packing,
    /// phi_m - phi_k, through error weights of our own (IDAWFtolerances,
    /// [`super::packing_gap`]); `None` leaves IDA's `1/(rtol |y| + atol)`. Far from packing the
    /// two are the same bit for bit.
    pub packing_gap_fraction: Option<f64>,
    /// IDA's options. Here `suppress_alg` is on: the velocities are slaved to phi, and
    /// controlling them too only shortens the steps (3x fewer steps on a prototype of this
    /// model, h(t) unchanged). `newton_solve` is [`IdaNewtonSolve::System`] by default; with
    /// [`IdaNewtonSolve::Band`], `jacobian_every_step` replaces IDA's reuse until cj changes by
    /// 25% or the Newton iteration fails (docs/performance.md) and `band_lu` is SUNDIALS' own
    /// only for benchmarks. `newton_trace` (feature `newton-trace`) traces every Newton
    /// iteration (src/sundials/newton_trace.rs).
    pub options: IdaOptions,
    /// Test-only fault injection: the residual fails, fatally, at every t >= the fault's time
    /// ([`super::fault`]); None in every real run.
    pub fault: Option<InjectedFault>,
}

/// The velocities' absolute tolerance \[v_s\] with the velocities eliminated from the Newton
/// solve, where the run's `atol` is smaller: it only enters IDA's Newton convergence test (the
/// velocities are out of the error test), and each eliminated correction makes the velocities
/// those of the corrected cells to first order, so a strict one only asks for iterations the
/// cells do not need. Default case, N = 1000, to t = 4 t_s, against CVODE at rtol 1e-11
/// (single runs; setups / Newton failures / max |h - h_ref|):
///
/// | velocity atol | rtol 1e-6 | rtol 1e-8 | rtol 1e-10 (atol 1e-12) |
/// |---|---|---|---|
/// | 1e-10 (= atol) | 269 / 226 / 2.7e-8 | 584 / 545 / 1.1e-9 | 224 / 185 / 3.0e-11 |
/// | 1e-8 | 282 / 237 / 2.7e-8 | 462 / 424 / 6.6e-10 | 103 / 55 / 1.2e-11 |
/// | 1e-6 | 240 / 181 / 2.6e-8 | 248 / 201 / 8.5e-10 | 192 / 20 / 8.3e-12 |
/// | 1e-5 | 141 / 75 / 2.0e-8 (5023 steps) | 183 / 91 / 2.5e-9 (5076 steps) | 53 / 7 / 1.4e-11 |
///
/// Looser still, the unconverged velocities make the cells' error test fail: 1e-5 takes 5023
/// steps against 3115 at rtol 1e-6.
pub const ELIMINATED_VELOCITY_ATOL: f64 = 1e-6;

/// The exponent of [`IdaSolver::velocity_atol_exponent`] with the velocities eliminated: on
/// finer grids a looser velocity tolerance saves Newton iterations and costs fewer steps than it
/// does at N = 1000. Measured (`benches/solvers.rs run ida CELLS 4 1,2,4 1e-6` with this
/// exponent edited; single runs, wall against velocity atol 1e-6): at N = 4000, 1e-4 took
/// 0.74x on the default case (3.35 s against 4.54 s; 18758 Newton iterations against 26327;
/// 0.68x at rtol 1e-8), 0.72x-0.99x with phi0 = 0.05, 0.1, 0.4 and U = 10, 50; at N = 8000,
/// 0.69x (1e-4) and 0.63x (1e-3) on the default case; at N = 2000 1e-5 and 1e-4 were within
/// +-10% of 1e-6 (0.89x-1.16x), and at N = 1000 1e-5 and 1e-4 cost 1.1x-1.3x on the default
/// case. (N/1000)^3 gives 8e-6 at N = 2000, 6.4e-5 at 4000 and 5.1e-4 at 8000; it stops at
/// [`MAX_VELOCITY_ATOL`].
pub const ELIMINATED_VELOCITY_ATOL_EXPONENT: f64 = 3.0;

/// The loosest velocity tolerance the grid scaling gives \[v_s\]: 1e-3, the loosest measured
/// (N = 8000), reached at N = 10^4; velocities are O(V_g) ~ 0.2 v_s.
pub const MAX_VELOCITY_ATOL: f64 = 1e-3;

impl IdaSolver {
    /// The defaults of a run with tolerances `rtol`, `atol`: the Newton systems solved with the
    /// velocities eliminated ([`IdaNewtonSolve::System`],
    /// [`crate::discretisation::velocity_elimination`]), IDA's reuse of its setups, and the
    /// velocities' tolerance [`ELIMINATED_VELOCITY_ATOL`] (or `atol`, if larger).
    pub fn new(rtol: f64, atol: f64) -> Self {
        Self {
            velocity_atol: atol.max(ELIMINATED_VELOCITY_ATOL),
            velocity_atol_exponent: ELIMINATED_VELOCITY_ATOL_EXPONENT,
            options: IdaOptions {
                suppress_alg: true,
                newton_solve: IdaNewtonSolve::System,
                ..IdaOptions::default()
            },
            rtol,
            atol,
            max_steps: 10_000_000,
            constraints: false,
            packing_gap_fraction: Some(packing_gap::DEFAULT_GAP_FRACTION),
            fault: None,
        }
    }

    /// The band LU of the analytic Jacobian at every step, velocity tolerance `atol`: the
    /// default before the elimination (docs/performance.md), kept for comparisons with it
    /// (benches/solvers.rs, tests/sundials_accuracy.rs; feature `comparisons`).
    #[cfg(feature = "comparisons")]
    pub fn with_band_jacobian(rtol: f64, atol: f64) -> Self {
        Self {
            velocity_atol: atol,
            velocity_atol_exponent: 0.0,
            options: IdaOptions {
                suppress_alg: true,
                jacobian_every_step: true,
                ..IdaOptions::default()
            },
            ..Self::new(rtol, atol)
        }
    }
}

impl IdaSolver {
    /// The velocities' absolute tolerance \[v_s\] on a grid of `cells` cells:
    /// velocity_atol max(1, N/1000)^velocity_atol_exponent, grown to at most
    /// [`MAX_VELOCITY_ATOL`] (never below velocity_atol).
    pub fn velocity_atol_on(&self, cells: usize) -> f64 {
        let growth = (cells as f64 / 1000.0).max(1.0);
        let grown = self.velocity_atol * growth.powf(self.velocity_atol_exponent);
        grown.min(MAX_VELOCITY_ATOL.max(self.velocity_atol))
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
    scratch: ResidualScratch,
    rejected: u64,
    /// Fault injection ([`IdaSolver::fault`]).
    fault: Option<InjectedFault>,
    /// The error weights, where IDA's own are replaced ([`IdaSolver::packing_gap_fraction`]).
    weights: Option<GapWeights>,
    /// The Newton solve with the velocities eliminated, where IDA hands the Newton systems to
    /// the column ([`IdaNewtonSolve::System`]).
    elimination: Option<VelocityElimination>,
    /// A residual has been recorded for the elimination (IDA evaluates one at the Newton
    /// iterate before every linear solve).
    linearised: bool,
    /// IDACalcIC is running: its Newton corrections of the cells' rows change d(phi)/dt, not
    /// phi.
    initialising: bool,
    /// The reduced column, for the velocities of the outputs.
    outputs: Column,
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
            scratch: ResidualScratch::new(&grid),
            rejected: 0,
            fault: None,
            weights: None,
            elimination: None,
            linearised: false,
            initialising: false,
            outputs: {
                let mut column = Column::with_transport(model, grid.cells, transport);
                column.tolerate_negative = true;
                column
            },
        }
    }

    /// Half-bandwidths (upper, lower) of the Jacobian for `transport`.
    pub fn bandwidths(transport: Transport) -> (usize, usize) {
        reconstructed_dae::bandwidths(transport)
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

fn no_elimination() -> CallbackError {
    CallbackError::Fatal("IDA asked the column for a Newton solve it was not set up for".into())
}

/// A state the closures cannot evaluate, as a recoverable callback failure.
pub(crate) fn recoverable(e: StateError) -> CallbackError {
    CallbackError::Recoverable(e.to_string())
}

impl DaeSystem for ColumnDae {
    fn residual(&mut self, t: f64, y: &[f64], yp: &[f64], r: &mut [f64]) -> CallbackResult {
        if let Some(message) = self.fault.and_then(|f| f.due(t)) {
            return Err(CallbackError::Fatal(message));
        }
        self.admit(y)?;
        let scratch = &mut self.scratch;
        let (model, grid, transport) = (&self.model, &self.grid, self.transport);
        match &mut self.elimination {
            Some(e) => {
                reconstructed_dae::residual_recorded(
                    model,
                    grid,
                    transport,
                    y,
                    yp,
                    r,
                    scratch,
                    e.linearisation(),
                );
                self.linearised = true;
            }
            None => reconstructed_dae::residual_recorded(
                model,
                grid,
                transport,
                y,
                yp,
                r,
                scratch,
                &mut (),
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
        reconstructed_dae::jacobian(
            &self.model,
            &self.grid,
            self.transport,
            y,
            cj,
            jac,
            &mut self.phi,
            &mut self.v,
        );
        Ok(())
    }

    fn setup_newton(&mut self, _t: f64, cj: f64, y: &[f64], _yp: &[f64]) -> CallbackResult {
        self.admit(y)?;
        let elimination = self.elimination.as_mut().ok_or_else(no_elimination)?;
        elimination.setup(y, cj).map_err(|e| {
            self.rejected += 1;
            CallbackError::Recoverable(e.to_string())
        })
    }

    fn solve_newton(&mut self, cj: f64, b: &mut [f64]) -> CallbackResult {
        let elimination = self.elimination.as_mut().ok_or_else(no_elimination)?;
        if !self.linearised {
            return Err(CallbackError::Fatal(
                "IDA asked for a Newton solve before any residual".into(),
            ));
        }
        elimination.solve(cj, b);
        if self.initialising {
            // IDACalcIC's corrections of the cells are corrections of d(phi)/dt.
            return Ok(());
        }
        // IDA takes the last correction of a step without evaluating the residual at its
        // result, so a cell carried to phi_m would be accepted; refused, IDA retries with a fresh
        // setup or a shorter step. Without this, `auto` on the default case (N = 1000) ended at
        // 6486 t_s with cell 357 at phi = 0.7000093 (IDA_REP_RES_ERR): the eliminated solve's
        // corrections are less exact than a fresh band LU's.
        let layout = DaeLayout::new(self.grid.cells);
        let phi_m = self.model.phi_m;
        if let Some(k) = (0..self.grid.cells).find(|&k| self.phi[k] + b[layout.phi(k)] >= phi_m) {
            self.rejected += 1;
            return Err(CallbackError::Recoverable(format!(
                "the Newton correction would carry cell {k} from phi = {} to {} >= phi_m = {phi_m}",
                self.phi[k],
                self.phi[k] + b[layout.phi(k)]
            )));
        }
        Ok(())
    }

    fn roots(&mut self, _t: f64, y: &[f64], _yp: &[f64], g: &mut [f64]) -> CallbackResult {
        let layout = DaeLayout::new(self.grid.cells);
        let n = self.grid.cells;
        let top = [y[layout.phi(n - 2)], y[layout.phi(n - 1)]];
        g[0] = delay_indicator(self.model.delay_convention, &top, self.model.phi0);
        Ok(())
    }

    fn error_weights(&mut self, y: &[f64], ewt: &mut [f64]) -> CallbackResult {
        let weights = self.weights.ok_or_else(|| {
            CallbackError::Fatal("IDA asked for error weights the column was not given".into())
        })?;
        weights.fill(y, ewt);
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

/// The loop's view of a SUNDIALS step: `Root` is the delay (root finding then stops), a step
/// or the stop time an accepted step.
pub(crate) fn sundials_advance(
    solver: &mut dyn OneStep,
    t_out: f64,
) -> Result<Progress, SolveError> {
    let (t_new, outcome) = solver.one_step(t_out).map_err(solve_error)?;
    Ok(match outcome {
        StepOutcome::Root => {
            solver.disable_roots().map_err(solve_error)?;
            Progress::Delay(t_new)
        }
        StepOutcome::Step | StepOutcome::StopTime => Progress::Step {
            t: t_new,
            dt: solver.last_step(),
            landed: outcome == StepOutcome::StopTime,
            delay: None,
        },
    })
}

/// IDACalcIC's starting point from `phi`: the face velocities of the velocity problem and the
/// reduced ODE's d(phi)/dt (docs/model.md, "The DAE handed to SUNDIALS"), so that IDACalcIC starts
/// at the consistent values and only confirms them. From zero velocities its Newton iteration
/// can fail: restarting IDA on the default case (N = 1000) from its state at t = 1100 t_s, as
/// `resume` does, ended in IDA_LINESEARCH_FAIL (tests/long_run.rs). A state the velocity
/// problem rejects starts from zero velocities and IDACalcIC reports it.
fn initial_guess(column: &Column, layout: &DaeLayout, phi: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let cells = layout.cells;
    let mut reduced = Column::with_transport(column.model, cells, column.transport());
    reduced.tolerate_negative = true;
    let mut rate = vec![0.0; cells];
    let (mut y, mut yp) = (vec![0.0; layout.len()], vec![0.0; layout.len()]);
    match reduced.rate(phi, &mut rate) {
        Ok(()) => {
            layout.scatter(phi, reduced.last_velocity(), &mut y);
            layout.scatter(&rate, &vec![0.0; cells + 1], &mut yp);
        }
        Err(_) => layout.scatter(phi, &vec![0.0; cells + 1], &mut y),
    }
    (y, yp)
}

/// The velocities of an output's cells `phi` at time `t`, solved on `column` (which tolerates
/// tiny negative values); a state outside [0, phi_m) is an error, never zeros.
pub(crate) fn output_velocities<'a>(
    column: &'a mut Column,
    phi: &[f64],
    t: f64,
) -> Result<&'a [f64], SolveError> {
    column
        .velocity(phi)
        .map_err(|source| SolveError::InadmissibleStep {
            t,
            step: 0,
            dt: 0.0,
            source,
        })
}

/// IDA or CVODE on the column, as [`SundialsStepper`] drives it.
pub(crate) trait ColumnSolver: OneStep {
    /// Copies the cell values (and, where the solver has them, the face velocities) of its
    /// current state into `phi` and `v`.
    fn gather(&mut self, phi: &mut [f64], v: &mut [f64]);
    /// The face velocities of the accepted state `phi`, whose gathered velocities are `v`.
    fn velocity<'a>(&'a mut self, phi: &[f64], v: &'a [f64]) -> Result<&'a [f64], SolveError>;
    /// The delay indicator of the state `phi` (the root function's value).
    fn delay_indicator(&mut self, phi: &[f64]) -> Result<f64, SolveError>;
    /// SUNDIALS' counters.
    fn counters(&self) -> Counters;
    /// Trial states the column rejected.
    fn rejected(&mut self) -> u64;
}

/// A SUNDIALS integrator under the time loop, with the cell values (and velocities) of its
/// latest state.
pub(crate) struct SundialsStepper<I> {
    solver: I,
    phi: Vec<f64>,
    v: Vec<f64>,
    /// The linear solver is iterative (its iterations are counted).
    krylov: bool,
}

impl<I: ColumnSolver> SundialsStepper<I> {
    /// The stepper of `solver` on `cells` cells, from its current state.
    pub(crate) fn new(solver: I, cells: usize, krylov: bool) -> Self {
        let mut s = Self {
            solver,
            phi: vec![0.0; cells],
            v: vec![0.0; cells + 1],
            krylov,
        };
        s.solver.gather(&mut s.phi, &mut s.v);
        s
    }

    /// Adds SUNDIALS' counters and the rejected trial states to `stats`; `self` drops here, so
    /// SUNDIALS is freed before the result is reported.
    pub(crate) fn finish(mut self, stats: &mut SolverStats) {
        fill_stats(stats, &self.solver.counters(), self.krylov);
        stats.rejected_trials = Some(self.solver.rejected());
    }
}

impl<I: ColumnSolver> Stepper for SundialsStepper<I> {
    fn phi(&self) -> &[f64] {
        &self.phi
    }
    fn velocity(&mut self) -> Result<&[f64], SolveError> {
        self.solver.velocity(&self.phi, &self.v)
    }
    fn delay_passed(&mut self) -> Result<bool, SolveError> {
        let passed = self.solver.delay_indicator(&self.phi)? <= 0.0;
        if passed {
            self.solver.disable_roots().map_err(solve_error)?;
        }
        Ok(passed)
    }
    fn stats_so_far(&self, stats: &SolverStats) -> SolverStats {
        let mut now = stats.clone();
        fill_stats(&mut now, &self.solver.counters(), self.krylov);
        now
    }
    fn advance(
        &mut self,
        _t: f64,
        t_out: f64,
        _: &mut SolverStats,
    ) -> Result<Progress, SolveError> {
        let progress = sundials_advance(&mut self.solver, t_out)?;
        if let Progress::Step { .. } = progress {
            self.solver.gather(&mut self.phi, &mut self.v);
        }
        Ok(progress)
    }
}

impl ColumnSolver for Ida<ColumnDae> {
    fn gather(&mut self, phi: &mut [f64], v: &mut [f64]) {
        let layout = DaeLayout::new(phi.len());
        layout.gather_phi(self.y(), phi);
        layout.gather_v(self.y(), v);
    }
    /// The velocities of the output's cells, solved from them: IDA's own converge with the
    /// cells, but with the velocities eliminated they are the iterate's to first order only.
    /// At the draining front, where a face velocity moves by O(1) v_s as its cells go from
    /// 1e-6 to 1e-8, they were off by up to 1.65e-3 v_s (default case, N = 1000, to t = 2;
    /// 1.1e-7 with the band Jacobian at every step).
    fn velocity<'a>(&'a mut self, phi: &[f64], _v: &'a [f64]) -> Result<&'a [f64], SolveError> {
        let t = self.current_time();
        let system = self.system().map_err(solve_error)?;
        output_velocities(&mut system.outputs, phi, t)
    }
    fn delay_indicator(&mut self, phi: &[f64]) -> Result<f64, SolveError> {
        let system = self.system().map_err(solve_error)?;
        let n = phi.len();
        let top = [phi[n - 2], phi[n - 1]];
        Ok(delay_indicator(
            system.model.delay_convention,
            &top,
            system.model.phi0,
        ))
    }
    fn counters(&self) -> Counters {
        Ida::counters(self)
    }
    fn rejected(&mut self) -> u64 {
        self.system().map_or(0, |s| s.rejected)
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
    ///, and the algebraic unknowns are functions of phi anyway.
    pub fn initialise_at(
        &self,
        column: &Column,
        phi: &[f64],
        t0: f64,
        t_first: f64,
    ) -> Result<Ida<ColumnDae>, SundialsError> {
        let layout = DaeLayout::new(column.grid.cells);
        let (y0, yp0) = initial_guess(column, &layout, phi);
        let velocity_atol = self.velocity_atol_on(column.grid.cells);
        let atol = (0..layout.len())
            .map(|j| if j % 2 == 0 { self.atol } else { velocity_atol })
            .collect();
        let constraints = self.constraints.then(|| layout.differential_id());
        let cfg = IdaConfig {
            rtol: self.rtol,
            atol,
            id: layout.differential_id(),
            constraints,
            bandwidths: ColumnDae::bandwidths(column.transport()),
            roots: 1,
            root_direction: Some(vec![-1]),
            options: self.options.clone(),
        };
        let mut system = ColumnDae::with_transport(column.model, column.grid, column.transport());
        system.fault = self.fault;
        if self.options.newton_solve == IdaNewtonSolve::System {
            system.elimination = Some(VelocityElimination::new(
                column.model,
                column.grid,
                column.transport(),
            ));
        }
        system.weights = self.packing_gap_fraction.map(|fraction| GapWeights {
            rtol: self.rtol,
            atol: self.atol,
            velocity_atol,
            fraction,
            phi_m: column.model.phi_m,
        });
        let own_weights = system.weights.is_some();
        let mut ida = Ida::new(system, t0, &y0, &yp0, &cfg)?;
        if own_weights {
            ida.use_error_weights()?;
        }
        ida.system()?.initialising = true;
        ida.calc_ic(t_first)?;
        ida.system()?.initialising = false;
        Ok(ida)
    }
}

impl Integrator for IdaSolver {
    fn name(&self) -> &'static str {
        "ida"
    }

    fn run(&mut self, column: &mut Column, span: Span<'_>) -> Result<SolverStats, Box<Failure>> {
        let ida = self
            .initialise_at(column, span.phi, span.t0, span.plan.first_after(span.t0))
            .map_err(|e| span.failed_at_start(solve_error(e)))?;
        let stepper = SundialsStepper::new(ida, column.grid.cells, false);
        driver::integrate(stepper, span, self.max_steps, SundialsStepper::finish)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_velocity_tolerance_grows_with_the_grid_up_to_its_cap() {
        let s = IdaSolver::new(1e-6, 1e-10);
        let close = |a: f64, b: f64| (a / b - 1.0).abs() < 1e-12;
        assert_eq!(s.velocity_atol_on(200), ELIMINATED_VELOCITY_ATOL);
        assert_eq!(s.velocity_atol_on(1000), ELIMINATED_VELOCITY_ATOL);
        assert!(close(s.velocity_atol_on(2000), 8e-6));
        assert!(close(s.velocity_atol_on(4000), 6.4e-5));
        assert_eq!(s.velocity_atol_on(100_000), MAX_VELOCITY_ATOL);
        // A run's own atol above the cap is kept; the band path does not scale.
        assert_eq!(IdaSolver::new(1e-2, 1e-2).velocity_atol_on(100_000), 1e-2);
        #[cfg(feature = "comparisons")]
        assert_eq!(
            IdaSolver::with_band_jacobian(1e-6, 1e-10).velocity_atol_on(4000),
            1e-10
        );
    }
}
