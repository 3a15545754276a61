//! How an integration can fail, and what is known when it does.

use super::stats::SolverStats;
use crate::discretisation::StateError;

/// Why an integration stopped before its end time.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SolveError {
    /// A step would leave 0 <= phi < phi_m.
    #[error(
        "step {step} from t = {t} t_s with dt = {dt} t_s would leave 0 <= phi < phi_m: {source}"
    )]
    InadmissibleStep {
        /// Start of the rejected step \[t_s\].
        t: f64,
        /// Index of the rejected step (1-based).
        step: u64,
        /// Its size \[t_s\].
        dt: f64,
        /// Which cell and value.
        source: StateError,
    },
    /// The step budget ran out.
    #[error("maximum number of steps ({max_steps}) reached at t = {t} t_s")]
    TooManySteps {
        /// The budget.
        max_steps: u64,
        /// Time reached \[t_s\].
        t: f64,
    },
    /// A SUNDIALS function returned an error flag.
    #[error("{function} failed with {flag_name} ({flag}) at t = {t} t_s{detail}")]
    Sundials {
        /// The SUNDIALS function.
        function: &'static str,
        /// Its return flag.
        flag: i32,
        /// The flag's name from SUNDIALS.
        flag_name: String,
        /// Time reached \[t_s\].
        t: f64,
        /// What the callbacks last reported, if anything (starts with "; ").
        detail: String,
    },
    /// A fault injected on purpose, by the tests of the failure path
    /// ([`super::fault::InjectedFault`]).
    #[error("{message}")]
    Injected {
        /// What was injected, and when.
        message: String,
        /// Time reached \[t_s\].
        t: f64,
    },
    /// The integrator cannot do what was asked of it.
    #[error("{message}")]
    Unsupported {
        /// What cannot be done.
        message: String,
        /// Time reached \[t_s\].
        t: f64,
    },
    /// A callback panicked; the panic was caught at the C boundary.
    #[error("a solver callback panicked at t = {t} t_s: {message}")]
    CallbackPanic {
        /// The panic message.
        message: String,
        /// Time reached \[t_s\].
        t: f64,
    },
}

/// A failed integration: the reason, the time reached and the statistics so far.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{error}")]
pub struct Failure {
    /// The reason.
    pub error: SolveError,
    /// Last time the state was valid \[t_s\].
    pub t_reached: f64,
    /// Statistics up to the failure.
    pub stats: SolverStats,
}

impl Failure {
    /// The failure `error` at `t_reached` \[t_s\] of an integration that began at `start`, with
    /// the statistics `stats` so far and their wall time filled in.
    pub fn boxed(
        error: SolveError,
        t_reached: f64,
        stats: &SolverStats,
        start: std::time::Instant,
    ) -> Box<Self> {
        Box::new(Self {
            error,
            t_reached,
            stats: SolverStats {
                wall_s: start.elapsed().as_secs_f64(),
                ..stats.clone()
            },
        })
    }
}
