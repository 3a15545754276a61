//! Time integrators of the semi-discrete column, behind one interface so that a run picks its
//! backend by name: the paper's explicit scheme here, the SUNDIALS backends beside it.

pub mod cvode;
pub mod explicit;
pub mod ida;
pub mod observer;
pub mod outcome;
pub mod plan;
pub mod stats;

use crate::discretisation::Column;
pub use cvode::CvodeSolver;
pub use explicit::{ExplicitEuler, StepRule};
pub use ida::IdaSolver;
pub use observer::Observer;
pub use outcome::{Failure, SolveError};
pub use plan::OutputPlan;
pub use stats::SolverStats;

/// The backends a run can choose by name.
#[derive(
    Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize, clap::ValueEnum,
)]
#[serde(rename_all = "lowercase")]
pub enum SolverKind {
    /// SUNDIALS IDA on the DAE of phi and the face velocities, analytic band Jacobian
    /// (the default backend).
    Ida,
    /// SUNDIALS CVODE on the reduced ODE d(phi)/dt = f(phi).
    Cvode,
    /// Forward Euler with upwind fluxes: the paper's scheme (appendix, corrected).
    Explicit,
}

impl SolverKind {
    /// The name used on the command line and in outputs.
    pub fn name(self) -> &'static str {
        match self {
            SolverKind::Ida => "ida",
            SolverKind::Cvode => "cvode",
            SolverKind::Explicit => "explicit",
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
    ) -> Result<SolverStats, Box<Failure>>;
}
