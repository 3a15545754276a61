//! Time integrators of the semi-discrete column, behind one interface so that a run picks its
//! backend by name: the paper's explicit scheme here, the SUNDIALS backends beside it.

pub mod auto;
pub mod cvode;
mod driver;
pub mod explicit;
mod explicit_run;
pub mod fault;
pub mod ida;
pub mod instability;
pub mod material;
pub mod observer;
pub mod outcome;
pub mod packing_gap;
pub mod plan;
pub mod ssp_rk;
pub mod stats;

use crate::discretisation::Column;
pub use auto::{AutoSolver, HandoverRule};
pub use cvode::CvodeSolver;
pub use explicit::{ExplicitEuler, StepRule};
pub use ida::IdaSolver;
pub use observer::Observer;
pub use outcome::{Failure, SolveError};
pub use plan::OutputPlan;
pub use stats::{Handover, SolverStats};
use std::time::Instant;

/// The backends a run can choose by name.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SolverKind {
    /// SUNDIALS IDA on the DAE of phi and the face velocities, its Newton systems solved with
    /// the velocities eliminated (the default backend).
    Ida,
    /// SUNDIALS CVODE on the reduced ODE d(phi)/dt = f(phi).
    Cvode,
    /// Forward Euler with upwind fluxes: the paper's scheme (appendix, corrected).
    Explicit,
    /// The explicit solver while the front moves, IDA for the compaction ([`AutoSolver`]).
    Auto,
}

impl SolverKind {
    /// The name used on the command line and in outputs.
    pub fn name(self) -> &'static str {
        match self {
            SolverKind::Ida => "ida",
            SolverKind::Cvode => "cvode",
            SolverKind::Explicit => "explicit",
            SolverKind::Auto => "auto",
        }
    }
}

/// A time integrator of the column from its initial state to the plan's last time.
pub trait Integrator {
    /// The backend's name as it appears in outputs.
    fn name(&self) -> &'static str;

    /// Integrates `phi` (on entry the initial state, on return the state reached) through every
    /// output time of `plan`, reporting to `observer`. On failure the observer has seen every
    /// step and output up to the time reached.
    fn integrate(
        &mut self,
        column: &mut Column,
        phi: &mut [f64],
        plan: &OutputPlan,
        observer: &mut dyn Observer,
    ) -> Result<SolverStats, Box<Failure>> {
        self.integrate_from(column, phi, 0.0, plan, observer)
    }

    /// Like [`Self::integrate`], from the state `phi` at time `t0` \[t_s\] instead of t = 0: the
    /// continuation of a run (a resumed checkpoint, the IDA part of `--solver auto`).
    ///
    /// For t0 > 0 the observer has already seen the state at t0 and everything before it, so
    /// neither the initial state, nor output times <= t0, nor a delay event that already
    /// happened (top cell at or below phi0/2) are reported again. The integrator starts afresh
    /// from `phi` alone: the velocities and d(phi)/dt are functions of phi (index-1 DAE,
    /// docs/model.md), and IDA restarts at order 1 through IDACalcIC.
    fn integrate_from(
        &mut self,
        column: &mut Column,
        phi: &mut [f64],
        t0: f64,
        plan: &OutputPlan,
        observer: &mut dyn Observer,
    ) -> Result<SolverStats, Box<Failure>> {
        let start = Instant::now();
        let stats = SolverStats::named(self.name());
        let span = Span {
            phi,
            t0,
            plan,
            observer,
            stats,
            start,
        };
        self.run(column, span)
    }

    /// The backend's part of [`Self::integrate_from`]: integrates `span` on `column`.
    fn run(&mut self, column: &mut Column, span: Span<'_>) -> Result<SolverStats, Box<Failure>>;
}

/// One integration as [`Integrator::run`] receives it: the state, where it starts, the plan and
/// the observer, with the statistics so far (named after the backend) and the wall clock's
/// start.
pub struct Span<'a> {
    /// On entry the state at `t0`, on return the state reached.
    pub phi: &'a mut [f64],
    /// The start time \[t_s\].
    pub t0: f64,
    /// The output times.
    pub plan: &'a OutputPlan,
    /// Sees every step and output.
    pub observer: &'a mut dyn Observer,
    /// The statistics so far.
    pub stats: SolverStats,
    /// When the integration started.
    pub start: Instant,
}

impl Span<'_> {
    /// A failure at `t0`, before any step (the backend could not start).
    pub fn failed_at_start(&self, error: SolveError) -> Box<Failure> {
        Failure::boxed(error, self.t0, &self.stats, self.start)
    }
}
