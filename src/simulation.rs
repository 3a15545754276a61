//! One simulation case from inputs to a complete record: the layer between the observables and
//! the outputs. Nothing here knows about files or the command line.

use crate::discretisation::Column;
use crate::integrators::fault::{FaultInjected, InjectedFault};
use crate::integrators::material::{MaterialBackend, MaterialSolver};
use crate::integrators::stats::merge_stats;
use crate::integrators::{
    AutoSolver, CvodeSolver, ExplicitEuler, Failure, IdaSolver, Integrator, Observer, OutputPlan,
    SolverKind, SolverStats, StepRule,
};
use crate::observables::{
    detect_linear_regime, fit_compaction, CompactionFit, LinearRegime, Trajectory,
};
use crate::physics::params::{check_positive, relative_tolerance, ParamError, ParamErrors};
use crate::physics::{DerivedScales, GridKind, Model, Params};
use serde::{Deserialize, Serialize};

/// Relative speed tolerance that defines the linear regime.
pub const LINEAR_REGIME_TOLERANCE: f64 = 0.05;

/// How the chosen backend steps.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SolverSettings {
    /// Backend.
    pub kind: SolverKind,
    /// Explicit: CFL number of the step rule dt = cfl / R (docs/explicit-stability.md, (B)).
    pub cfl: f64,
    /// Explicit: fixed step \[t_s\]; overrides `cfl` when set.
    pub dt: Option<f64>,
    /// SUNDIALS: relative tolerance.
    pub rtol: f64,
    /// SUNDIALS: absolute tolerance on phi.
    pub atol: f64,
    /// Step budget.
    pub max_steps: u64,
    /// Explicit: the CFL number bounds the transport speed alone (the step rule without the bed's bound,
    /// unstable deep in the compaction), kept so that `validate` can show it (docs/
    /// explicit-stability.md).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub transport_only: bool,
    /// Fault injection (every solver): the run fails from this time on \[t_s\]. Only for
    /// testing the failure path (hidden flag `--inject-fault-at`; [`crate::integrators::fault`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fault_at: Option<f64>,
}

impl Default for SolverSettings {
    fn default() -> Self {
        Self {
            kind: SolverKind::Ida,
            cfl: 0.5,
            dt: None,
            rtol: 1e-6,
            atol: 1e-10,
            max_steps: 100_000_000,
            transport_only: false,
            fault_at: None,
        }
    }
}

/// Everything that defines a run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunConfig {
    /// Physical and grid inputs.
    pub params: Params,
    /// End time \[t_s\].
    pub t_end: f64,
    /// Output times for profiles \[t_s\] (t_end is always added).
    pub times: Vec<f64>,
    /// Backend and its settings.
    pub solver: SolverSettings,
}

/// Smallest end time and smallest positive output time \[t_s\] a run takes. SUNDIALS forms
/// products of two times (a step and the distance to the stop time); below about 1e-154 t_s
/// (the square root of the smallest normal double) they underflow, and IDA and CVODE refuse to
/// start ("tstop is behind current t", measured from 1e-200 t_s on), while the explicit solver's
/// step underflows to NaN near 5e-324. 1e-100 leaves a wide margin and is still 95 orders
/// below any time of physical interest.
pub const MIN_TIME: f64 = 1e-100;

/// The violations of a run's end time and output times: t_end finite and >= [`MIN_TIME`], each
/// output time finite and 0 or >= [`MIN_TIME`]. The check of `run`, `converge`, `validate`,
/// `sweep` and, through them, the Python calls; `sensitivity` and `fit` apply [`MIN_TIME`] to
/// their own times.
pub fn check_times(t_end: f64, times: &[f64]) -> Vec<ParamError> {
    use crate::physics::scales::compact;
    let mut errors = Vec::new();
    if !(t_end.is_finite() && t_end > 0.0) {
        errors.push(ParamError::new(
            "t_end",
            compact(t_end),
            "finite and > 0 [t_s]",
        ));
    } else if t_end < MIN_TIME {
        errors.push(ParamError::new(
            "t_end",
            compact(t_end),
            format!(">= {MIN_TIME:e} [t_s] (the solvers cannot step below it)"),
        ));
    }
    // The first bad output time of each kind, with the count of the others (default times
    // derived from a bad t_end are all bad).
    let kinds: [(&dyn Fn(f64) -> bool, String); 2] = [
        (
            &|t: f64| !(t.is_finite() && t >= 0.0),
            "finite and >= 0 [t_s]".into(),
        ),
        (
            &|t: f64| t > 0.0 && t < MIN_TIME,
            format!("0 or >= {MIN_TIME:e} [t_s] (the solvers cannot step below it)"),
        ),
    ];
    for (bad, rule) in kinds {
        let mut found = times.iter().filter(|&&t| bad(t));
        if let Some(&t) = found.next() {
            let more = found.count();
            let rule = match more {
                0 => rule,
                n => format!("{rule}; {n} more output times are not either"),
            };
            errors.push(ParamError::new("times", compact(t), rule));
        }
    }
    errors
}

impl Default for RunConfig {
    fn default() -> Self {
        Self {
            params: Params::default(),
            t_end: 4.0,
            times: OutputPlan::uniform(4.0, 41).times().to_vec(),
            solver: SolverSettings::default(),
        }
    }
}

impl RunConfig {
    /// Checks every input; returns all violations at once.
    pub fn validate(&self) -> Result<(), ParamErrors> {
        let mut errors = match self.params.validate() {
            Ok(()) => Vec::new(),
            Err(ParamErrors(e)) => e,
        };
        errors.extend(check_times(self.t_end, &self.times));
        let s = &self.solver;
        if !(s.cfl.is_finite() && s.cfl > 0.0 && s.cfl <= 1.0) {
            errors.push(ParamError::new("cfl", s.cfl, "finite, 0 < cfl <= 1"));
        }
        if let Some(dt) = s.dt {
            check_positive(&mut errors, "dt", dt, "[t_s]");
        }
        errors.extend(relative_tolerance(s.rtol));
        check_positive(&mut errors, "atol", s.atol, "");
        if s.max_steps == 0 {
            errors.push(ParamError::new("max_steps", s.max_steps, ">= 1"));
        }
        if self.params.grid == GridKind::Material
            && !matches!(
                s.kind,
                SolverKind::Ida | SolverKind::Cvode | SolverKind::Auto
            )
        {
            errors.push(ParamError::new(
                "solver",
                s.kind.name(),
                "ida, cvode or auto on the material grid (`--grid material`): the explicit \
                 scheme is the paper's, on the fixed grid",
            ));
        }
        if errors.is_empty() {
            if let Err(ParamErrors(e)) = crate::physics::scales::check_scales(&self.params) {
                errors = e;
            }
        }
        if errors.is_empty() {
            if let Some(n) = self.estimated_steps() {
                if n > s.max_steps as f64 {
                    let (name, value) = match s.dt {
                        Some(dt) => ("dt", dt),
                        None => ("cfl", s.cfl),
                    };
                    errors.push(ParamError::new(
                        name,
                        crate::physics::scales::compact(value),
                        format!(
                            "large enough that the run fits its step budget: it needs at least \
                             {n:.3e} steps, more than max_steps = {}",
                            s.max_steps
                        ),
                    ));
                }
            }
        }
        if errors.is_empty() {
            Ok(())
        } else {
            Err(ParamErrors(errors))
        }
    }

    /// A lower bound on the explicit solver's step count, for the explicit and auto backends
    /// (None for IDA and CVODE, whose steps adapt): t_end/dt for a fixed step; with the CFL rule,
    /// the early stretch (a tenth of the fall from H to h_inf at V_g, the collapse's own time
    /// scale, where the carrying speed is still that of t = 0) divided by the t = 0 step
    /// cfl / R of the step rule.
    /// It lets `--cfl 1e-300` or `--dt 1e-300` be refused up front rather than never finish.
    pub fn estimated_steps(&self) -> Option<f64> {
        let s = &self.solver;
        if !matches!(s.kind, SolverKind::Explicit | SolverKind::Auto) {
            return None;
        }
        let model = Model::new(&self.params);
        let d = DerivedScales::new(&model);
        let early = (0.1 * (1.0 - d.h_inf) / d.V_g).min(self.t_end);
        match s.dt {
            Some(dt) if s.kind == SolverKind::Explicit => Some(self.t_end / dt),
            Some(dt) => Some(early / dt),
            None => {
                let mut column = Column::new(model, self.params.cells);
                let phi = column.initial_state();
                let mut rate = vec![0.0; phi.len()];
                let speed = column.rate_and_carrying_speed(&phi, &mut rate).ok()?;
                // The step rule's R (docs/explicit-stability.md, (B)): the transport's speed over
                // dz and, unless only the transport is bounded, the bed's modes, which grow like
                // (zeta/dz)^2 (`--l-r 1e45` passed this estimate and ran for ever).
                let mut r = speed / column.grid.dz;
                if !s.transport_only {
                    let v = column.last_velocity();
                    let bed = crate::discretisation::stability::max_rate(
                        &column.model,
                        &column.grid,
                        &phi,
                        v,
                        false,
                    );
                    r = r.max(bed.0);
                }
                (r > 0.0).then(|| early * r / s.cfl)
            }
        }
    }

    /// The output plan of this run.
    pub fn plan(&self) -> OutputPlan {
        OutputPlan::new(self.times.clone(), self.t_end)
    }
}

/// A finished (or failed) run and everything measured on it.
#[derive(Clone, Debug)]
pub struct RunRecord {
    /// The inputs.
    pub config: RunConfig,
    /// The model in natural units.
    pub model: Model,
    /// Its derived scales.
    pub derived: DerivedScales,
    /// The recorded trajectory (up to the failure, if any).
    pub trajectory: Trajectory,
    /// Solver statistics.
    pub stats: SolverStats,
    /// Why the run stopped early, if it did.
    pub failure: Option<Failure>,
    /// The linear-collapse regime, if one was found.
    pub linear: Option<LinearRegime>,
    /// Fits of the compaction stage after the linear collapse, if long enough.
    pub compaction: Option<CompactionFit>,
    /// |mean(phi) - phi0| / phi0 in the final state (relative to the initial mass).
    pub mass_error: f64,
    /// The state reached (at `trajectory.t_last()`).
    pub final_phi: Vec<f64>,
    /// On the material grid, its faces z_0..z_N \[H\] at `trajectory.t_last()`: the
    /// integrator's own state, from which a checkpoint continues the run.
    pub final_faces: Option<Vec<f64>>,
    /// The run stopped before t_end because its [`Monitor`] asked (a signal or a checkpoint),
    /// not because it failed: continue it with [`run_with`] and [`Start::from_record`].
    pub stopped: bool,
}

/// Watches a run from outside (progress bar, checkpoint timer, signals) and may stop it.
pub trait Monitor {
    /// After every accepted step (and the initial state of a fresh run), at time `t` \[t_s\].
    fn on_step(&mut self, _t: f64, _phi: &[f64]) {}
    /// Asked before every step; `true` stops the run there ([`RunRecord::stopped`]).
    fn stop_requested(&mut self) -> bool {
        false
    }
    /// Asked after every accepted step: `true` asks for [`Self::checkpoint`] with the state
    /// reached, handed over before the next step (after that time's outputs), without
    /// stopping or restarting the integrator (a checkpointing run takes the same
    /// steps as one without).
    fn checkpoint_due(&mut self) -> bool {
        false
    }
    /// The state of the run for a checkpoint, when [`Self::checkpoint_due`] asked for it.
    fn checkpoint(&mut self, _state: &RunState<'_>) {}
}

/// The state of a running case, as [`Monitor::checkpoint`] receives it.
#[derive(Debug)]
pub struct RunState<'a> {
    /// The inputs.
    pub config: &'a RunConfig,
    /// The model.
    pub model: Model,
    /// Time reached \[t_s\].
    pub t: f64,
    /// The state at `t`.
    pub phi: &'a [f64],
    /// On the material grid, its faces z_0..z_N at `t` \[H\].
    pub faces: Option<&'a [f64]>,
    /// Everything recorded up to `t`.
    pub trajectory: &'a Trajectory,
    /// Statistics up to `t`, the backend's counters (evaluations, Newton iterations,
    /// failures) included, as the integrator reports them at `t` ([`Observer::on_stats`]).
    pub stats: SolverStats,
}

/// A monitor that watches nothing.
impl Monitor for () {}

/// A monitor that stops the run once its flag is set, from any thread: how a caller that is
/// not the run's own thread (a Python interpreter's Ctrl-C, a GUI's stop button) ends a run
/// between two steps ([`RunRecord::stopped`]).
#[derive(Clone, Copy, Debug)]
pub struct Cancel<'a>(pub &'a std::sync::atomic::AtomicBool);

impl Monitor for Cancel<'_> {
    fn stop_requested(&mut self) -> bool {
        self.0.load(std::sync::atomic::Ordering::Relaxed)
    }
}

/// Where a continued run starts: the state, trajectory and statistics of its earlier part.
#[derive(Clone, Debug)]
pub struct Start {
    /// Time reached \[t_s\].
    pub t: f64,
    /// The state at `t`.
    pub phi: Vec<f64>,
    /// On the material grid, its faces z_0..z_N at `t` \[H\] (the state it continues from).
    pub faces: Option<Vec<f64>>,
    /// Everything recorded up to `t`.
    pub trajectory: Trajectory,
    /// Statistics up to `t`.
    pub stats: SolverStats,
}

impl Start {
    /// The continuation of a stopped run.
    pub fn from_record(record: RunRecord) -> Self {
        Self {
            t: record.trajectory.t_last(),
            phi: record.final_phi,
            faces: record.final_faces,
            trajectory: record.trajectory,
            stats: record.stats,
        }
    }
}

/// The trajectory and the monitor behind one observer.
struct Recorder<'a> {
    trajectory: Trajectory,
    monitor: &'a mut dyn Monitor,
    stopped: bool,
    config: &'a RunConfig,
    model: Model,
    /// Statistics of the earlier part of a continued run.
    before: Option<SolverStats>,
    t0: f64,
    /// Steps and step sizes counted here since `t0`.
    counted: SolverStats,
    t_prev: f64,
    started: std::time::Instant,
    /// A checkpoint asked for: the time, the state and (material grid) the faces, written
    /// before the next step.
    pending: Option<(f64, Vec<f64>, Option<Vec<f64>>)>,
    /// The material grid's faces at the last accepted step.
    faces: Option<Vec<f64>>,
    /// The integrator's statistics at the pending checkpoint ([`Observer::on_stats`]).
    backend: Option<SolverStats>,
}

impl Recorder<'_> {
    fn hand_over_checkpoint(&mut self) {
        let Some((t, phi, faces)) = self.pending.take() else {
            return;
        };
        let mut counted = self.counted.clone();
        if let Some(b) = self.backend.take() {
            // The backend's counters at `t`; steps and step sizes as counted here.
            counted.rhs_evals = b.rhs_evals;
            counted.jac_evals = b.jac_evals;
            counted.lin_setups = b.lin_setups;
            counted.nonlin_iters = b.nonlin_iters;
            counted.nonlin_conv_fails = b.nonlin_conv_fails;
            counted.step_solve_fails = b.step_solve_fails;
            counted.lin_iters = b.lin_iters;
            counted.prec_evals = b.prec_evals;
            counted.rejected_trials = b.rejected_trials;
            counted.err_test_fails = b.err_test_fails;
        }
        counted.wall_s = self.started.elapsed().as_secs_f64();
        let stats = continued(self.before.as_ref(), self.t0, counted);
        let state = RunState {
            config: self.config,
            model: self.model,
            t,
            phi: &phi,
            faces: faces.as_deref(),
            trajectory: &self.trajectory,
            stats,
        };
        self.monitor.checkpoint(&state);
    }
}

/// The statistics of a run continued at `t0` after `before`, `stats` being those since `t0`.
fn continued(before: Option<&SolverStats>, t0: f64, mut stats: SolverStats) -> SolverStats {
    match before {
        Some(b) => {
            if b.resumed_at.last() != Some(&t0) {
                stats.resumed_at.insert(0, t0);
            }
            merge_stats(b, &stats, None)
        }
        None => stats,
    }
}

impl Recorder<'_> {
    /// What every accepted step is counted and watched for, after the trajectory recorded it.
    fn after_step(&mut self, t: f64, phi: &[f64]) {
        self.monitor.on_step(t, phi);
        if t > self.t_prev {
            self.counted.record_step(t - self.t_prev);
            self.t_prev = t;
        }
        if self.monitor.checkpoint_due() {
            self.pending = Some((t, phi.to_vec(), self.faces.clone()));
        }
    }
}

impl Observer for Recorder<'_> {
    fn on_step(&mut self, t: f64, phi: &[f64]) {
        self.trajectory.on_step(t, phi);
        self.after_step(t, phi);
    }
    fn on_step_measured(&mut self, t: f64, phi: &[f64], h: f64) {
        self.trajectory.on_step_measured(t, phi, h);
        self.after_step(t, phi);
    }
    fn on_step_material(&mut self, t: f64, phi: &[f64], h: f64, faces: &[f64]) {
        match &mut self.faces {
            Some(f) => f.copy_from_slice(faces),
            None => self.faces = Some(faces.to_vec()),
        }
        self.on_step_measured(t, phi, h);
    }
    fn on_output(&mut self, t: f64, phi: &[f64], v: &[f64]) {
        self.trajectory.on_output(t, phi, v);
    }
    fn on_output_material(&mut self, faces: &[f64], phi: &[f64], h: f64) {
        self.trajectory.on_output_material(faces, phi, h);
    }
    fn on_delay(&mut self, t: f64) {
        self.trajectory.on_delay(t);
    }
    fn on_handover(&mut self, handover: &crate::integrators::Handover) {
        self.counted.handover = Some(handover.clone());
    }
    fn wants_stats(&mut self) -> bool {
        self.pending.is_some()
    }
    fn on_stats(&mut self, stats: &SolverStats) {
        self.backend = Some(stats.clone());
    }
    fn stop_requested(&mut self) -> bool {
        self.hand_over_checkpoint();
        if !self.stopped && self.monitor.stop_requested() {
            self.stopped = true;
        }
        self.stopped
    }
}

/// Builds the integrator a configuration names, on the fixed grid.
pub fn integrator(settings: &SolverSettings) -> Box<dyn Integrator> {
    match settings.kind {
        SolverKind::Ida => Box::new(IdaSolver {
            max_steps: settings.max_steps,
            fault: fault(settings),
            ..IdaSolver::new(settings.rtol, settings.atol)
        }),
        SolverKind::Cvode => Box::new(CvodeSolver {
            max_steps: settings.max_steps,
            fault: fault(settings),
            ..CvodeSolver::new(settings.rtol, settings.atol)
        }),
        SolverKind::Explicit => Box::new(explicit(settings)),
        SolverKind::Auto => Box::new(auto(settings)),
    }
}

/// IDA or CVODE on the material grid (validation refuses the other backends there).
/// The material grid's integrator. `auto` takes CVODE up to [`AUTO_MATERIAL_IDA_AFTER`] t_s
/// and IDA beyond (default case, N = 400 and 1000: CVODE in 0.3x-0.5x IDA's wall to 4 t_s; IDA
/// in half CVODE's steps to 1e4 t_s, 10323 against 21676 at N = 400).
fn material(
    settings: &SolverSettings,
    t_end: f64,
    start_faces: Option<Vec<f64>>,
) -> Box<dyn Integrator> {
    let backend = match settings.kind {
        SolverKind::Cvode => MaterialBackend::Cvode,
        SolverKind::Auto if t_end <= AUTO_MATERIAL_IDA_AFTER => MaterialBackend::Cvode,
        _ => MaterialBackend::Ida,
    };
    Box::new(MaterialSolver {
        max_steps: settings.max_steps,
        start_faces,
        ..MaterialSolver::new(backend, settings.rtol)
    })
}

/// The end time \[t_s\] beyond which `auto` on the material grid takes IDA (`material`).
pub const AUTO_MATERIAL_IDA_AFTER: f64 = 50.0;

/// The test-only fault of `settings`, for the callbacks of IDA and CVODE
/// ([`crate::integrators::fault`]).
fn fault(settings: &SolverSettings) -> Option<InjectedFault> {
    settings.fault_at.map(|at| InjectedFault { at })
}

fn explicit(settings: &SolverSettings) -> ExplicitEuler {
    let rule = match settings.dt {
        Some(dt) => StepRule::Fixed(dt),
        None if settings.transport_only => StepRule::TransportCfl(settings.cfl),
        None => StepRule::Cfl(settings.cfl),
    };
    ExplicitEuler {
        rule,
        max_steps: settings.max_steps,
    }
}

fn auto(settings: &SolverSettings) -> AutoSolver {
    AutoSolver::new(
        explicit(settings),
        IdaSolver {
            max_steps: settings.max_steps,
            fault: fault(settings),
            ..IdaSolver::new(settings.rtol, settings.atol)
        },
    )
}

/// Runs a validated configuration to its end time (or to its failure).
pub fn run(config: &RunConfig) -> RunRecord {
    run_with(config, None, &mut ())
}

/// Runs a validated configuration from `start` (None: t = 0) to its end time, its failure, or
/// until `monitor` asks it to stop. A continued run restarts its integrator from the state
/// alone (IDA at order 1 through IDACalcIC), and its statistics add to the earlier
/// ones; `stats.resumed_at` lists the continuation times.
pub fn run_with(config: &RunConfig, start: Option<Start>, monitor: &mut dyn Monitor) -> RunRecord {
    let model = Model::new(&config.params);
    let derived = DerivedScales::new(&model);
    let mut column =
        Column::with_transport(model, config.params.cells, config.params.transport_scheme());
    let (t0, mut phi, start_faces, trajectory, before) = match start {
        Some(s) => (s.t, s.phi, s.faces, s.trajectory, Some(s.stats)),
        None => (
            0.0,
            column.initial_state(),
            None,
            Trajectory::new(column.grid, model.phi0),
            None,
        ),
    };
    let mut solver: Box<dyn Integrator> = match config.solver.kind {
        _ if config.params.grid == GridKind::Material => {
            material(&config.solver, config.t_end, start_faces.clone())
        }
        SolverKind::Auto => {
            let mut a = auto(&config.solver);
            if let Some(b) = &before {
                a.handover = b.handover.clone();
                a.history = trajectory.interface.clone();
            }
            Box::new(a)
        }
        _ => integrator(&config.solver),
    };
    if let Some(at) = config.solver.fault_at {
        solver = Box::new(FaultInjected {
            inner: solver,
            fault: InjectedFault { at },
        });
    }
    let mut recorder = Recorder {
        trajectory,
        monitor,
        stopped: false,
        config,
        model,
        before: before.clone(),
        t0,
        counted: SolverStats::named(config.solver.kind.name()),
        t_prev: t0,
        started: std::time::Instant::now(),
        pending: None,
        faces: start_faces,
        backend: None,
    };
    let result = solver.integrate_from(&mut column, &mut phi, t0, &config.plan(), &mut recorder);
    let stopped = recorder.stopped;
    let final_faces = recorder.faces;
    let mut trajectory = recorder.trajectory;
    let (mut stats, failure) = match result {
        Ok(stats) => (stats, None),
        Err(f) => (f.stats.clone(), Some(*f)),
    };
    let stopped = stopped && failure.is_none();
    stats = continued(before.as_ref(), t0, stats);
    // The linear collapse cannot outlast the fall from H to h_inf at V_g: look for it within
    // twice that time, so that a long compaction run does not dilute its resolution.
    let horizon = 2.0 * (1.0 - derived.h_inf) / derived.V_g;
    let early: Vec<(f64, f64)> = trajectory
        .interface
        .iter()
        .copied()
        .take_while(|&(t, _)| t <= horizon)
        .collect();
    let linear = detect_linear_regime(&early, LINEAR_REGIME_TOLERANCE);
    let compaction =
        linear.and_then(|l| fit_compaction(&trajectory.interface, derived.h_inf, l.end));
    // Relative to the initial mass (an absolute error hides the loss of all the
    // mass of a tiny phi0).
    // The final state counts toward the largest error (a failed run's last state was not
    // recorded as a step).
    let mass_error = crate::observables::trajectory::mass_error(&phi, model.phi0);
    trajectory.max_mass_error = trajectory.max_mass_error.max(mass_error);
    RunRecord {
        config: config.clone(),
        model,
        derived,
        trajectory,
        stats,
        failure,
        linear,
        compaction,
        mass_error,
        final_phi: phi,
        final_faces,
        stopped,
    }
}
