//! The one time loop of every integrator: forward Euler, SSP-RK2, IDA and CVODE are
//! [`Stepper`]s that take one step at a time, and [`integrate`] drives them through the output
//! plan, reporting to the observer, keeping the step budget, landing on every output time and
//! turning a failure into a [`Failure`] at the last valid time. (`--solver auto` composes two of
//! these integrations; it has no loop of its own.)
//!
//! The observer sees, in this order: the initial state (`on_step`, a fresh start only), the
//! delay if it has already happened at the start (`on_delay(0)`, fresh start only), then after
//! every accepted step `on_delay` (if the step located it) and `on_step`, and `on_output` at each
//! plan time. For t0 > 0 (a continued run) nothing at or before t0 is reported again.

use super::{Failure, Observer, OutputPlan, SolveError, SolverStats, Span};

/// What one call of [`Stepper::advance`] did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Progress {
    /// An accepted step of size `dt` [t_s] to `t` (= the output time when `landed`), which
    /// located the delay event at `delay` if it did.
    Step {
        /// The time reached [t_s].
        t: f64,
        /// The step taken [t_s].
        dt: f64,
        /// The step ended exactly on the output time it was aimed at.
        landed: bool,
        /// The delay time located inside the step [t_s], if any.
        delay: Option<f64>,
    },
    /// The delay event, located by a root finder without taking a step (the state is not
    /// reported).
    Delay(f64),
}

/// One integrator as the loop sees it.
pub(crate) trait Stepper {
    /// The current cell values (N).
    fn phi(&self) -> &[f64];
    /// The interface height [H] the stepper measured on a grid of its own (the material grid),
    /// in place of the one the observer would measure on [`Self::phi`]; None on the fixed grid.
    fn interface(&self) -> Option<f64> {
        None
    }
    /// The material grid's faces [H] (N + 1) and cell phi (N) of the current state; None on the
    /// fixed grid.
    fn material_cells(&self) -> Option<(&[f64], &[f64])> {
        None
    }
    /// The face velocities (N + 1) [v_s] of the current state.
    fn velocity(&mut self) -> Result<&[f64], SolveError>;
    /// Whether the delay event has already happened in the initial state (its indicator is
    /// <= 0); if so the stepper stops looking for it.
    fn delay_passed(&mut self) -> Result<bool, SolveError>;
    /// This integration's statistics so far with the backend's own counters as of now (a
    /// checkpoint being written asks, [`Observer::wants_stats`]).
    fn stats_so_far(&self, stats: &SolverStats) -> SolverStats {
        stats.clone()
    }
    /// One step from `t` towards `t_out`, never past it. `stats` gets what only the stepper
    /// knows (evaluations, rejected trials, instabilities); the loop records the step itself.
    fn advance(
        &mut self,
        t: f64,
        t_out: f64,
        stats: &mut SolverStats,
    ) -> Result<Progress, SolveError>;
}

/// Drives `stepper` from the span's `t0` through its plan, then copies its final (or last
/// valid) state into the span's `phi`, lets `finish` add the backend's own statistics (and free
/// it), and returns the statistics with the wall time since the span's start. Stops early, with
/// `Ok`, when the observer asks.
pub(crate) fn integrate<S: Stepper>(
    mut stepper: S,
    span: Span<'_>,
    max_steps: u64,
    finish: impl FnOnce(S, &mut SolverStats),
) -> Result<SolverStats, Box<Failure>> {
    let Span {
        phi,
        t0,
        plan,
        observer,
        mut stats,
        start,
    } = span;
    let result = drive(&mut stepper, t0, plan, observer, &mut stats, max_steps);
    phi.copy_from_slice(stepper.phi());
    finish(stepper, &mut stats);
    match result {
        Ok(()) => {
            stats.wall_s = start.elapsed().as_secs_f64();
            Ok(stats)
        }
        Err((error, t_reached)) => Err(Failure::boxed(error, t_reached, &stats, start)),
    }
}

fn drive(
    stepper: &mut dyn Stepper,
    t0: f64,
    plan: &OutputPlan,
    observer: &mut dyn Observer,
    stats: &mut SolverStats,
    max_steps: u64,
) -> Result<(), (SolveError, f64)> {
    let mut t = t0;
    let fresh = t0 == 0.0;
    if fresh {
        report_step(stepper, observer, t);
    }
    if stepper.delay_passed().map_err(|e| (e, t))? && fresh {
        observer.on_delay(0.0);
    }
    for &t_out in plan.times() {
        if t_out <= t {
            if t_out == t && fresh {
                output(stepper, observer, t)?;
            }
            continue;
        }
        while t < t_out {
            if observer.wants_stats() {
                observer.on_stats(&stepper.stats_so_far(stats));
            }
            if observer.stop_requested() {
                return Ok(());
            }
            if stats.steps >= max_steps {
                return Err((SolveError::TooManySteps { max_steps, t }, t));
            }
            match stepper.advance(t, t_out, stats).map_err(|e| (e, t))? {
                Progress::Delay(t_d) => observer.on_delay(t_d),
                Progress::Step {
                    t: t_new,
                    dt,
                    landed,
                    delay,
                } => {
                    if let Some(t_d) = delay {
                        observer.on_delay(t_d);
                    }
                    t = if landed { t_out } else { t_new };
                    stats.record_step(dt);
                    report_step(stepper, observer, t);
                }
            }
        }
        output(stepper, observer, t)?;
    }
    Ok(())
}

/// The accepted state at `t` to the observer, with the stepper's own interface height if it
/// measured one and its material faces if it has them.
fn report_step(stepper: &dyn Stepper, observer: &mut dyn Observer, t: f64) {
    match (stepper.interface(), stepper.material_cells()) {
        (Some(h), Some((faces, _))) => observer.on_step_material(t, stepper.phi(), h, faces),
        (Some(h), None) => observer.on_step_measured(t, stepper.phi(), h),
        (None, _) => observer.on_step(t, stepper.phi()),
    }
}

fn output(
    stepper: &mut dyn Stepper,
    observer: &mut dyn Observer,
    t: f64,
) -> Result<(), (SolveError, f64)> {
    let v = stepper.velocity().map_err(|e| (e, t))?.to_vec();
    observer.on_output(t, stepper.phi(), &v);
    if let (Some((faces, phi)), Some(h)) = (stepper.material_cells(), stepper.interface()) {
        observer.on_output_material(faces, phi, h);
    }
    Ok(())
}
