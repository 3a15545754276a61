//! The explicit solver ([`ExplicitEuler`]) as an [`Integrator`]: the method for the column's
//! transport, forward Euler ([`super::explicit`]) for upwind, SSP-RK2 and SSP-RK3
//! ([`super::ssp_rk`]) for MUSCL and WENO5, run under the time loop of every integrator
//! ([`super::driver`]).

use super::driver::{self, Stepper};
use super::explicit::{Euler, Explicit, ExplicitEuler};
use super::{Failure, Integrator, SolveError, SolverStats, Span};
use crate::discretisation::{Column, StateError, Transport};

impl Integrator for ExplicitEuler {
    fn name(&self) -> &'static str {
        "explicit"
    }

    fn run(
        &mut self,
        column: &mut Column,
        mut span: Span<'_>,
    ) -> Result<SolverStats, Box<Failure>> {
        if column.transport() != Transport::Upwind {
            // Forward Euler is not TVD with a second-order reconstruction: SSP-RK2 stages for
            // MUSCL; WENO5 needs SSP-RK3 (linearised WENO5 is unstable under RK2, super::ssp_rk).
            span.stats.rejected_trials = Some(0);
            let stages = if column.transport() == Transport::Weno5 {
                super::ssp_rk::SspRk::three
            } else {
                super::ssp_rk::SspRk::two
            };
            let stepper = Explicit::new(self, column, span.phi, stages);
            return from_state(stepper, span, self.max_steps);
        }
        let stepper = Explicit::new(self, column, span.phi, Euler::new);
        from_state(stepper, span, self.max_steps)
    }
}

/// Runs `stepper` through `span` ([`driver::integrate`]); a state whose first rate was refused
/// fails at `t0`.
fn from_state<S: Stepper>(
    stepper: Result<S, StateError>,
    mut span: Span<'_>,
    max_steps: u64,
) -> Result<SolverStats, Box<Failure>> {
    let stepper = stepper.map_err(|e| span.failed_at_start(initial_state(span.t0, e)))?;
    span.stats.rhs_evals += 1;
    driver::integrate(stepper, span, max_steps, |_, _| {})
}

/// An initial state the column cannot evaluate, as the failure of step 0.
fn initial_state(t: f64, source: StateError) -> SolveError {
    SolveError::InadmissibleStep {
        t,
        step: 0,
        dt: 0.0,
        source,
    }
}
