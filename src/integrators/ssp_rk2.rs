//! The explicit scheme for MUSCL transport: the two-stage strong-stability-preserving
//! Runge-Kutta method (Heun; Shu & Osher, J. Comput. Phys. 77 (1988) 439, eq. 2.15; Gottlieb,
//! Shu & Tadmor, SIAM Rev. 43 (2001) 89):
//!
//!   phi1 = phi + dt f(phi),   phi(t + dt) = (phi + phi1 + dt f(phi1)) / 2,
//!
//! a convex combination of forward-Euler stages. Why not forward Euler: with a second-order
//! reconstruction forward Euler is not TVD under any CFL number (the limited slopes feed the
//! unstable half of its stability region); each Heun stage is a forward-Euler step, so
//! positivity and the TVD property of a stage carry over to the step at the same dt.
//!
//! Step choice ([`StepRule::Cfl`]): dt = cfl / R with R the larger of speed/dz, speed the
//! largest outflow per unit content of a cell ([`crate::discretisation::transport::muscl_fluxes`];
//! any cfl <= 1 keeps a stage >= 0), and the stability rate of the bed's modes
//! ([`stability::max_rate`], docs/explicit-stability.md); and no cell closing more than `cfl` of
//! its gap to phi_m in one stage; all evaluated at the step's start. [`StepRule::TransportCfl`]
//! leaves the bed's rate out. The instability detector of forward Euler is not run here: on the
//! default case (N = 1000, CFL 0.5, to 300 t_s) it fired at 75 t_s on cells 371-374 while the
//! run's profiles agreed with CVODE's (rtol 1e-8) to 5e-6 at every output: the semi-discrete
//! checkerboard at the top of the bed (docs/explicit-stability.md) trips its thresholds.
//! The second stage's rates are those of phi1, so a CFL step whose result leaves 0 <= phi < phi_m is retried at half the step (counted in
//! `SolverStats::rejected_trials`) rather than accepted; a fixed step ([`StepRule::Fixed`], the
//! user's) fails there, as forward Euler's does. The delay event is located by linear
//! interpolation of its indicator within the step (second-order accurate, like the step).

use super::explicit::{ExplicitEuler, StepRule, CFL_MAX};
use super::{Failure, Observer, OutputPlan, SolveError, SolverStats};
use crate::discretisation::{check_state, stability, Column};
use std::time::Instant;

/// Halvings of one step before the run fails.
const MAX_HALVINGS: u32 = 40;

/// `euler`'s step rule and budget with SSP-RK2 stages on `column` (whose transport is MUSCL)
/// from `phi` at `t0` through `plan`, reporting to `observer` as the forward-Euler loop does.
pub(crate) fn integrate(
    euler: &ExplicitEuler,
    column: &mut Column,
    phi: &mut [f64],
    t0: f64,
    plan: &OutputPlan,
    observer: &mut dyn Observer,
) -> Result<SolverStats, Box<Failure>> {
    let start = Instant::now();
    let mut stats = SolverStats::named("explicit");
    stats.rejected_trials = Some(0);
    let n = column.grid.cells;
    let dz = column.grid.dz;
    let phi_m = column.model.phi_m;
    let (mut rate_now, mut rate1) = (vec![0.0; n], vec![0.0; n]);
    let (mut stage, mut next) = (vec![0.0; n], vec![0.0; n]);
    let mut t = t0;
    let fresh = t0 == 0.0;
    let fail = |error, t, stats: &SolverStats| Failure::boxed(error, t, stats, start);
    let inadmissible = |t, step, dt, source| SolveError::InadmissibleStep {
        t,
        step,
        dt,
        source,
    };
    let mut speed = column
        .rate_and_carrying_speed(phi, &mut rate_now)
        .map_err(|e| fail(inadmissible(t, 0, 0.0, e), t, &stats))?;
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
            if observer.wants_stats() {
                observer.on_stats(&stats);
            }
            if observer.stop_requested() {
                stats.wall_s = start.elapsed().as_secs_f64();
                return Ok(stats);
            }
            if stats.steps >= euler.max_steps {
                let e = SolveError::TooManySteps {
                    max_steps: euler.max_steps,
                    t,
                };
                return Err(fail(e, t, &stats));
            }
            let mut dt = match euler.rule {
                StepRule::Fixed(dt) => dt,
                StepRule::Cfl(cfl) | StepRule::TransportCfl(cfl) => {
                    // The positivity speed of the MUSCL fluxes and, under `Cfl`, the bed's
                    // compaction and kinematic-wave modes (docs/explicit-stability.md, eq. (B);
                    // SSP-RK2 is stable wherever forward Euler is).
                    let mut rate = speed / dz;
                    if let StepRule::Cfl(_) = euler.rule {
                        let v = column.last_velocity();
                        let bound = stability::max_rate(&column.model, &column.grid, phi, v, false);
                        rate = rate.max(bound.0);
                    }
                    let mut dt = if rate > 0.0 {
                        cfl.min(CFL_MAX) / rate
                    } else {
                        t_out - t
                    };
                    for (&p, &r) in phi.iter().zip(&rate_now) {
                        if r > 0.0 {
                            dt = dt.min(cfl * (phi_m - p) / r);
                        }
                    }
                    dt
                }
            };
            let mut halvings = 0;
            let (dt, landing) = loop {
                // Land exactly on the output time (and do not leave a sliver before it).
                let landing = t + dt * (1.0 + 1e-9) >= t_out;
                let h = if landing { t_out - t } else { dt };
                match heun_step(column, phi, &rate_now, &mut stage, &mut rate1, &mut next, h) {
                    Ok(()) => break (h, landing),
                    Err(source) => {
                        stats.rhs_evals += 1;
                        halvings += 1;
                        *stats.rejected_trials.as_mut().expect("set above") += 1;
                        // A fixed step is the user's: it fails as forward Euler's does, never
                        // silently shortened.
                        let fixed = matches!(euler.rule, StepRule::Fixed(_));
                        if fixed || halvings > MAX_HALVINGS {
                            let e = inadmissible(t, stats.steps + 1, h, source);
                            return Err(fail(e, t, &stats));
                        }
                        dt = 0.5 * h;
                    }
                }
            };
            stats.rhs_evals += 1;
            let before = column.delay_indicator(phi);
            let after = column.delay_indicator(&next);
            if !delay_found && after <= 0.0 {
                delay_found = true;
                observer.on_delay(t + dt * before / (before - after));
            }
            phi.copy_from_slice(&next);
            t = if landing { t_out } else { t + dt };
            stats.record_step(dt);
            speed = column.rate_of_admissible(phi, &mut rate_now);
            stats.rhs_evals += 1;
            observer.on_step(t, phi);
        }
        observer.on_output(t, phi, column.last_velocity());
    }
    stats.wall_s = start.elapsed().as_secs_f64();
    Ok(stats)
}

/// One Heun step of size `dt` from `phi` with its rate `rate` into `next` (`stage`, `rate1`:
/// workspace). Fails, leaving `phi` untouched, when the stage or the result leaves
/// 0 <= phi < phi_m. Subnormal results are flushed to zero as in the forward-Euler pass.
fn heun_step(
    column: &mut Column,
    phi: &[f64],
    rate: &[f64],
    stage: &mut [f64],
    rate1: &mut [f64],
    next: &mut [f64],
    dt: f64,
) -> Result<(), crate::discretisation::StateError> {
    let phi_m = column.model.phi_m;
    for ((s, &p), &r) in stage.iter_mut().zip(phi).zip(rate) {
        *s = flush(p + dt * r);
    }
    check_state(stage, phi_m, false)?;
    column.rate_and_carrying_speed(stage, rate1)?;
    for (((x, &p), &s), &r) in next.iter_mut().zip(phi).zip(stage.iter()).zip(rate1.iter()) {
        *x = flush(0.5 * (p + s + dt * r));
    }
    check_state(next, phi_m, false)
}

/// Positive subnormals to zero: they slow every later evaluation and mean nothing physically.
#[inline]
fn flush(x: f64) -> f64 {
    if x < f64::MIN_POSITIVE {
        x.min(0.0)
    } else {
        x
    }
}
