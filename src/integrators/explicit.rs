//! The paper's explicit scheme (appendix, corrected): forward Euler on the upwind finite-volume
//! rates, `phi(t + dt) = phi(t) + dt d(phi)/dt`, with the velocity solved at every step.
//!
//! Forward Euler is linear inside a step, so the delay event (top cell crossing phi0/2) is
//! located exactly, for this scheme, by linear interpolation within the step where it occurs.

use super::{Failure, Integrator, Observer, OutputPlan, SolveError, SolverStats};
use crate::discretisation::{Column, StateError};
use std::time::Instant;

/// How the explicit step is chosen: the timestep choice that `validate` judges.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum StepRule {
    /// dt = cfl * dz / max|v_c| over faces that carry colloids (0 < cfl <= 1 keeps phi >= 0),
    /// and no cell closing more than `cfl` of its gap to phi_m in one step.
    Cfl(f64),
    /// A fixed step [t_s] (shortened only to land on output times).
    Fixed(f64),
}

/// Forward Euler with a CFL-limited or fixed step.
#[derive(Clone, Debug)]
pub struct ExplicitEuler {
    /// The step rule.
    pub rule: StepRule,
    /// Step budget.
    pub max_steps: u64,
}

impl ExplicitEuler {
    /// The paper's scheme with `rule` and a generous step budget.
    pub fn new(rule: StepRule) -> Self {
        Self {
            rule,
            max_steps: 100_000_000,
        }
    }

    /// The CFL step, also limited so that no cell closes more than the fraction `cfl` of its gap
    /// to maximum packing in one step: the CFL bound keeps phi >= 0 but not phi < phi_m (a slow,
    /// dense bed under a fast-filling cell, e.g. phi0 = 0.55 on a coarse grid, overshoots it).
    fn step_size(&self, column: &Column, phi: &[f64], rate: &[f64], remaining: f64) -> f64 {
        match self.rule {
            StepRule::Fixed(dt) => dt,
            StepRule::Cfl(cfl) => {
                let speed = column.max_carrying_speed(phi);
                let mut dt = if speed > 0.0 {
                    cfl * column.grid.dz / speed
                } else {
                    remaining // nothing moves: the state is stationary
                };
                let phi_m = column.model.phi_m;
                for (&p, &r) in phi.iter().zip(rate) {
                    if r > 0.0 {
                        dt = dt.min(cfl * (phi_m - p) / r);
                    }
                }
                dt
            }
        }
    }
}

impl Integrator for ExplicitEuler {
    fn name(&self) -> &'static str {
        "explicit"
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
        let mut stats = SolverStats::named(self.name());
        let n = column.grid.cells;
        let phi_m = column.model.phi_m;
        let mut rate = vec![0.0; n];
        let mut next = vec![0.0; n];
        let mut t = t0;
        let fresh = t0 == 0.0;
        let fail = |error, t, stats: &SolverStats| {
            Box::new(Failure {
                error,
                t_reached: t,
                stats: SolverStats {
                    wall_s: start.elapsed().as_secs_f64(),
                    ..stats.clone()
                },
            })
        };
        if let Err(source) = column.rate(phi, &mut rate) {
            return Err(fail(
                SolveError::InadmissibleStep {
                    t,
                    step: 0,
                    dt: 0.0,
                    source,
                },
                t,
                &stats,
            ));
        }
        stats.rhs_evals += 1;
        if fresh {
            observer.on_step(t, phi);
        }
        let mut delay_found = column.delay_indicator(phi) <= 0.0;
        if delay_found && fresh {
            observer.on_delay(0.0);
        }
        for &t_out in plan.times() {
            if t_out <= t {
                if t_out == t && fresh {
                    observer.on_output(t, phi, column.last_velocity());
                }
                continue;
            }
            while t < t_out {
                if observer.stop_requested() {
                    stats.wall_s = start.elapsed().as_secs_f64();
                    return Ok(stats);
                }
                if stats.steps >= self.max_steps {
                    let e = SolveError::TooManySteps {
                        max_steps: self.max_steps,
                        t,
                    };
                    return Err(fail(e, t, &stats));
                }
                let mut dt = self.step_size(column, phi, &rate, t_out - t);
                // Land exactly on the output time (and do not leave a sliver before it).
                let landing = t + dt * (1.0 + 1e-9) >= t_out;
                if landing {
                    dt = t_out - t;
                }
                for k in 0..n {
                    let mut p = phi[k] + dt * rate[k];
                    if p > 0.0 && p < f64::MIN_POSITIVE {
                        p = 0.0; // flush subnormals: they slow every later step
                    }
                    next[k] = p;
                }
                if let Some(source) = inadmissible(&next, phi_m) {
                    let e = SolveError::InadmissibleStep {
                        t,
                        step: stats.steps + 1,
                        dt,
                        source,
                    };
                    return Err(fail(e, t, &stats));
                }
                let before = column.delay_indicator(phi);
                let after = column.delay_indicator(&next);
                let t_new = if landing { t_out } else { t + dt };
                if !delay_found && after <= 0.0 {
                    delay_found = true;
                    observer.on_delay(t + dt * before / (before - after));
                }
                phi.copy_from_slice(&next);
                t = t_new;
                stats.record_step(dt);
                if let Err(source) = column.rate(phi, &mut rate) {
                    let e = SolveError::InadmissibleStep {
                        t,
                        step: stats.steps,
                        dt,
                        source,
                    };
                    return Err(fail(e, t, &stats));
                }
                stats.rhs_evals += 1;
                observer.on_step(t, phi);
            }
            observer.on_output(t, phi, column.last_velocity());
        }
        stats.wall_s = start.elapsed().as_secs_f64();
        Ok(stats)
    }
}

/// The first cell outside 0 <= phi < phi_m.
fn inadmissible(phi: &[f64], phi_m: f64) -> Option<StateError> {
    crate::discretisation::check_state(phi, phi_m, false).err()
}
