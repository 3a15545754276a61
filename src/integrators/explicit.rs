//! The paper's explicit scheme (appendix, corrected): forward Euler on the upwind finite-volume
//! rates, `phi(t + dt) = phi(t) + dt d(phi)/dt`, with the velocity solved at every step. With
//! MUSCL transport the same step rule drives SSP-RK2 stages instead, WENO5 SSP-RK3 ([`super::ssp_rk`]).
//!
//! Forward Euler is linear inside a step, so the delay event (top cell crossing phi0/2) is
//! located exactly, for this scheme, by linear interpolation within the step where it occurs.
//!
//! A step makes three passes over the cells besides the velocity solve: the fluxes with the
//! largest carrying speed (the CFL step), the rate, and one update pass ([`advance`]) that also
//! checks the new state and whether the gap limiter can bind; the state buffers are swapped,
//! not copied. The time loop is the one of every integrator (`super::driver`); the method
//! for the column's transport is chosen in `integrators/explicit_run.rs`.

use super::driver::{Progress, Stepper};
use super::instability::Detector;
use super::{SolveError, SolverStats};
use crate::discretisation::{stability, Column, StateError};
use multiversion::multiversion;
use std::io::Write;

/// The largest CFL number used: 1 less a relative 1e-12 (see [`ExplicitEuler::speed_step`]).
pub(crate) const CFL_MAX: f64 = 1.0 - 1e-12;

/// How the explicit step is chosen: the timestep choice that `validate` judges.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum StepRule {
    /// dt = cfl / R, R the stability rate of [`stability::StepBound`] (docs/explicit-stability.md,
    /// eq. (K)): at least max|v_c|/dz over faces that carry colloids (so 0 < cfl <= 1 keeps
    /// phi >= 0), and where the bed binds the Krylov estimate of forward Euler's limit there
    /// (taken at the fraction S = 0.6, refreshed every 100 to 3200 steps as its measured change
    /// allows, or when the bound of [`stability::rate_bound`] drifts by 50 %), never less than
    /// that bound allows (evaluated every 1 to 16 steps as its drift allows, with a margin:
    /// [`stability::CachedRate`]), so that any cfl <= 1 is stable; and no cell closing more than
    /// `cfl` of its gap to phi_m in one step.
    Cfl(f64),
    /// A fixed step \[t_s\] (shortened only to land on output times).
    Fixed(f64),
    /// dt = cfl * dz / max|v_c| alone (with the gap limiter): the transport-only rule, which
    /// does not bound the bed's modes and goes unstable deep in the compaction (kept for
    /// `validate`'s comparison, docs/explicit-stability.md).
    TransportCfl(f64),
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

    /// The step before the gap limiter: the CFL step on `speed`, the largest carrying speed
    /// ([`Column::max_carrying_speed`]) [v_s], and on `bound`, the stability rate of
    /// [`stability::StepBound::rate`] [1/t_s] (docs/explicit-stability.md, eq. (K)), or the fixed
    /// step.
    fn speed_step(&self, column: &Column, speed: f64, bound: f64, remaining: f64) -> f64 {
        match self.rule {
            StepRule::Fixed(dt) => dt,
            StepRule::TransportCfl(cfl) if speed > 0.0 => cfl * column.grid.dz / speed,
            StepRule::TransportCfl(_) => remaining,
            StepRule::Cfl(cfl) => {
                let rate = bound.max(speed / column.grid.dz);
                if rate > 0.0 {
                    // At cfl = 1 an emptying cell's update p (1 - dt |v|/dz) is 0 up to rounding,
                    // which can make it -1e-16 p: keep dt |v|/dz just below 1.
                    cfl.min(CFL_MAX) / rate
                } else {
                    remaining // nothing moves: the state is stationary
                }
            }
        }
    }

    /// The stability rate of the state `phi` whose velocities the column holds and whose largest
    /// carrying speed is `speed` (0 for a fixed step or the transport-only rule, which do not use
    /// it): [`stability::StepBound::rate`], the frozen-coefficient bound R' and, where it binds,
    /// the refreshed Krylov estimate of the bed's limit (docs/explicit-stability.md, eq. (K)).
    fn bound(
        &self,
        bounder: &mut stability::StepBound,
        column: &Column,
        phi: &[f64],
        speed: f64,
    ) -> f64 {
        match self.rule {
            StepRule::Fixed(_) | StepRule::TransportCfl(_) => 0.0,
            StepRule::Cfl(_) => bounder.rate(
                &column.model,
                &column.grid,
                phi,
                column.last_velocity(),
                column.last_couplings(),
                speed,
            ),
        }
    }

    /// The CFL step, also limited so that no cell closes more than the fraction `cfl` of its gap
    /// to maximum packing in one step: the CFL bound keeps phi >= 0 but not phi < phi_m (a slow,
    /// dense bed under a fast-filling cell, e.g. phi0 = 0.55 on a coarse grid, overshoots it).
    ///
    /// `dt` is [`Self::speed_step`]; the update pass ([`advance`]) tells whether the limiter can
    /// bind at all, so this loop (a division per filling cell) runs only then.
    fn gap_limited(&self, phi_m: f64, phi: &[f64], rate: &[f64], dt: f64) -> f64 {
        match self.rule {
            StepRule::Fixed(_) => dt,
            StepRule::Cfl(cfl) | StepRule::TransportCfl(cfl) => {
                let mut dt = dt;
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

/// What one update pass ([`advance`]) found.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Advance {
    /// Some cell of the new state is outside 0 <= phi < phi_m (or not finite).
    pub inadmissible: bool,
    /// The gap limiter may shorten the step below the one it was tested against.
    pub gap_binds: bool,
}

/// Forward Euler `next = phi + dt rate` (subnormal results flushed to zero: they slow every
/// later step) in one branch-free pass that also checks the new state and whether any filling
/// cell would close more than `cfl` of its gap to phi_m within `dt_test` (`cfl = None`: no gap
/// test). The gap test is conservative (a relative margin of 1e-12 over the rounding of the
/// exact test `cfl (phi_m - p) / r < dt_test`), so when it passes, the limiter leaves the step
/// exactly as it was. Compiled for AVX2 as well, chosen at run time (bit for bit the same).
/// Public for the step benchmark (benches/kernels.rs).
#[multiversion(targets("x86_64+avx2"))]
pub fn advance(
    phi: &[f64],
    rate: &[f64],
    next: &mut [f64],
    dt: f64,
    phi_m: f64,
    gap: Option<(f64, f64)>,
) -> Advance {
    let n = phi.len();
    let (rate, next) = (&rate[..n], &mut next[..n]);
    let (cfl, dt_test) = gap.unwrap_or((0.0, 0.0));
    let margin = dt_test * (1.0 + 1e-12);
    let (mut bad, mut binds) = (false, false);
    for k in 0..n {
        let (p, r) = (phi[k], rate[k]);
        let x = p + dt * r;
        // Positive subnormals to 0 (written so that it compiles to float compares and a min;
        // the plain `x > 0 && x < MIN_POSITIVE` becomes 64-bit integer compares, slow on SSE2).
        let x = if x < f64::MIN_POSITIVE { x.min(0.0) } else { x };
        next[k] = x;
        bad |= !(x >= 0.0 && x < phi_m);
        binds |= r > 0.0 && cfl * (phi_m - p) < margin * r;
    }
    Advance {
        inadmissible: bad,
        gap_binds: gap.is_some() && binds,
    }
}

/// What an explicit method shares under the time loop ([`Explicit`]): the step rule, the
/// column, the state `phi` with its rate and largest carrying speed [v_s], and `next`, which a
/// step writes and which is then swapped with `phi` (no copy).
pub(crate) struct Base<'a> {
    pub(crate) euler: &'a ExplicitEuler,
    pub(crate) column: &'a mut Column,
    pub(crate) phi: Vec<f64>,
    pub(crate) next: Vec<f64>,
    pub(crate) rate: Vec<f64>,
    pub(crate) speed: f64,
    delay_found: bool,
}

/// What one step of a [`Method`] took: its size and whether it landed on the output time.
pub(crate) type Taken = Result<(f64, bool), SolveError>;

/// One explicit method (forward Euler, SSP-RK2) on the state of [`Base`].
pub(crate) trait Method {
    /// Writes one step from `b.phi` at `t` towards `t_out` (never past it) into `b.next`.
    fn step(&mut self, b: &mut Base<'_>, t: f64, t_out: f64, stats: &mut SolverStats) -> Taken;
    /// After an accepted step of `dt` to `t_new`: the new state is `b.phi`, with its rate and
    /// speed evaluated.
    fn accepted(&mut self, _b: &mut Base<'_>, _t_new: f64, _dt: f64, _stats: &mut SolverStats) {}
}

/// An explicit method under the time loop. The delay event is located by linear interpolation
/// of its indicator within the step: exactly for forward Euler, which is linear inside a step,
/// to second order for SSP-RK2 (like its step).
pub(crate) struct Explicit<'a, M> {
    base: Base<'a>,
    method: M,
}

impl<'a, M: Method> Explicit<'a, M> {
    /// The stepper from `phi`, with its rate evaluated (one evaluation); `method` builds the
    /// method's own state from it.
    pub(crate) fn new(
        euler: &'a ExplicitEuler,
        column: &'a mut Column,
        phi: &[f64],
        method: impl FnOnce(&mut Base<'a>) -> M,
    ) -> Result<Self, StateError> {
        let n = phi.len();
        let mut rate = vec![0.0; n];
        let speed = column.rate_and_carrying_speed(phi, &mut rate)?;
        let mut base = Base {
            euler,
            column,
            phi: phi.to_vec(),
            next: vec![0.0; n],
            rate,
            speed,
            delay_found: false,
        };
        let method = method(&mut base);
        Ok(Self { base, method })
    }
}

impl<M: Method> Stepper for Explicit<'_, M> {
    fn phi(&self) -> &[f64] {
        &self.base.phi
    }

    fn velocity(&mut self) -> Result<&[f64], SolveError> {
        Ok(self.base.column.last_velocity())
    }

    fn delay_passed(&mut self) -> Result<bool, SolveError> {
        let b = &mut self.base;
        b.delay_found = b.column.delay_indicator(&b.phi) <= 0.0;
        Ok(b.delay_found)
    }

    fn advance(
        &mut self,
        t: f64,
        t_out: f64,
        stats: &mut SolverStats,
    ) -> Result<Progress, SolveError> {
        let (dt, landed) = self.method.step(&mut self.base, t, t_out, stats)?;
        let b = &mut self.base;
        let before = b.column.delay_indicator(&b.phi);
        let after = b.column.delay_indicator(&b.next);
        let mut delay = None;
        if !b.delay_found && after <= 0.0 {
            b.delay_found = true;
            delay = Some(t + dt * before / (before - after));
        }
        std::mem::swap(&mut b.phi, &mut b.next);
        let t_new = if landed { t_out } else { t + dt };
        b.speed = b.column.rate_of_admissible(&b.phi, &mut b.rate);
        stats.rhs_evals += 1;
        self.method.accepted(b, t_new, dt, stats);
        Ok(Progress::Step {
            t: t_new,
            dt,
            landed,
            delay,
        })
    }
}

/// Forward Euler's own state: the stability rate and the instability detector.
pub(super) struct Euler {
    /// Stability rate of the state [1/t_s].
    bound: f64,
    /// The step bound's state (its Krylov estimate of the bed's limit, refreshed as it goes).
    bounder: stability::StepBound,
    detector: Detector,
}

impl Euler {
    pub(super) fn new(b: &mut Base<'_>) -> Self {
        let mut bounder = stability::StepBound::new(b.phi.len());
        let bound = b.euler.bound(&mut bounder, b.column, &b.phi, b.speed);
        Self {
            bound,
            bounder,
            detector: Detector::new(),
        }
    }
}

impl Method for Euler {
    fn step(&mut self, b: &mut Base<'_>, t: f64, t_out: f64, stats: &mut SolverStats) -> Taken {
        let euler = b.euler;
        let phi_m = b.column.model.phi_m;
        let gap_cfl = match euler.rule {
            StepRule::Cfl(cfl) | StepRule::TransportCfl(cfl) => Some(cfl),
            StepRule::Fixed(_) => None,
        };
        // Land exactly on the output time (and do not leave a sliver before it).
        let land = |dt: f64| {
            if t + dt * (1.0 + 1e-9) >= t_out {
                (t_out - t, true)
            } else {
                (dt, false)
            }
        };
        let dt_speed = euler.speed_step(b.column, b.speed, self.bound, t_out - t);
        let (mut dt, mut landed) = land(dt_speed);
        let gap = gap_cfl.map(|cfl| (cfl, dt_speed));
        let mut pass = advance(&b.phi, &b.rate, &mut b.next, dt, phi_m, gap);
        if pass.gap_binds {
            let limited = euler.gap_limited(phi_m, &b.phi, &b.rate, dt_speed);
            if limited != dt_speed {
                (dt, landed) = land(limited);
                pass = advance(&b.phi, &b.rate, &mut b.next, dt, phi_m, None);
            }
        }
        if pass.inadmissible {
            // A velocity that overflowed is the culprit, not the NaN it left in phi.
            let source = b
                .column
                .velocity_fault(&b.phi)
                .or_else(|| inadmissible(&b.next, phi_m))
                .expect("the update pass saw one");
            return Err(SolveError::InadmissibleStep {
                t,
                step: stats.steps + 1,
                dt,
                source,
            });
        }
        Ok((dt, landed))
    }

    fn accepted(&mut self, b: &mut Base<'_>, t_new: f64, dt: f64, stats: &mut SolverStats) {
        self.bound = b.euler.bound(&mut self.bounder, b.column, &b.phi, b.speed);
        if let Some(found) = self
            .detector
            .observe(t_new, stats.steps + 1, dt, &b.phi, &b.rate)
        {
            // Written, never panicking on a closed stderr; also in the summary.
            let _ = writeln!(std::io::stderr(), "{}", found.message());
            stats.instability = Some(found);
        }
    }
}

/// The first cell outside 0 <= phi < phi_m.
fn inadmissible(phi: &[f64], phi_m: f64) -> Option<StateError> {
    crate::discretisation::check_state(phi, phi_m, false).err()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::discretisation::check_state;
    use crate::integrators::{Integrator, Observer, OutputPlan};
    use crate::physics::{Model, Params};

    /// Every state the integrator reports, and the delay time.
    #[derive(Default)]
    struct Record {
        states: Vec<(f64, Vec<f64>)>,
        delay: Option<f64>,
        /// Steps the gap limiter shortened (reference only).
        gap_bound: usize,
    }

    impl Observer for Record {
        fn on_step(&mut self, t: f64, phi: &[f64]) {
            self.states.push((t, phi.to_vec()));
        }
        fn on_output(&mut self, _t: f64, _phi: &[f64], _v: &[f64]) {}
        fn on_delay(&mut self, t: f64) {
            self.delay.get_or_insert(t);
        }
    }

    /// The step as first written (separate passes: carrying speed, gap limiter with a division
    /// per filling cell, update, check, copy, checked rate), to t_end from phi0.
    fn reference(column: &mut Column, rule: StepRule, times: &[f64]) -> Record {
        let n = column.grid.cells;
        let phi_m = column.model.phi_m;
        let mut phi = column.initial_state();
        let (mut rate, mut next) = (vec![0.0; n], vec![0.0; n]);
        let mut rec = Record::default();
        let mut bounder = stability::StepBound::new(n);
        column.rate(&phi, &mut rate).unwrap();
        rec.on_step(0.0, &phi);
        let mut t = 0.0;
        for &t_out in times {
            while t < t_out {
                let mut dt = match rule {
                    StepRule::Fixed(dt) => dt,
                    StepRule::TransportCfl(_) => unreachable!("not a reference case"),
                    StepRule::Cfl(cfl) => {
                        let speed = column.max_carrying_speed(&phi);
                        let bound = bounder.rate(
                            &column.model,
                            &column.grid,
                            &phi,
                            column.last_velocity(),
                            column.last_couplings(),
                            speed,
                        );
                        let stab = bound.max(speed / column.grid.dz);
                        let mut dt = if stab > 0.0 {
                            cfl.min(CFL_MAX) / stab
                        } else {
                            t_out - t
                        };
                        let dt_speed = dt;
                        for (&p, &r) in phi.iter().zip(&rate) {
                            if r > 0.0 {
                                dt = dt.min(cfl * (phi_m - p) / r);
                            }
                        }
                        rec.gap_bound += usize::from(dt < dt_speed);
                        dt
                    }
                };
                let landing = t + dt * (1.0 + 1e-9) >= t_out;
                if landing {
                    dt = t_out - t;
                }
                for k in 0..n {
                    let mut p = phi[k] + dt * rate[k];
                    if p > 0.0 && p < f64::MIN_POSITIVE {
                        p = 0.0;
                    }
                    next[k] = p;
                }
                check_state(&next, phi_m, false).unwrap();
                let (before, after) = (column.delay_indicator(&phi), column.delay_indicator(&next));
                if rec.delay.is_none() && after <= 0.0 {
                    rec.on_delay(t + dt * before / (before - after));
                }
                phi.copy_from_slice(&next);
                t = if landing { t_out } else { t + dt };
                column.rate(&phi, &mut rate).unwrap();
                rec.on_step(t, &phi);
            }
        }
        rec
    }

    #[test]
    fn fused_step_reproduces_the_reference_step_bit_for_bit() {
        // A dense, coarse case (phi0 = 0.55 on 40 cells, where the gap limiter bound before the
        // step bounded the compaction mode), the default case through its delay, a fixed step.
        let cases = [
            (0.55, 40, StepRule::Cfl(0.9), vec![0.05, 0.3]),
            (0.25, 200, StepRule::Cfl(0.5), vec![0.02, 0.1]),
            (0.25, 100, StepRule::Fixed(1e-3), vec![0.01, 0.0505]),
        ];
        for (phi0, cells, rule, times) in cases {
            let model = Model::new(&Params {
                phi0,
                cells,
                ..Params::default()
            });
            let expected = reference(&mut Column::new(model, cells), rule, &times);
            // Since the step also bounds the compaction mode (docs/explicit-stability.md), the
            // gap limiter does not bind in these cases (nor at phi0 = 0.45-0.6 on 16 cells at
            // CFL 1): it stays as a guard, and the reference counts how often it binds.
            let _ = expected.gap_bound;
            let mut column = Column::new(model, cells);
            let mut phi = column.initial_state();
            let plan = OutputPlan::new(times.clone(), *times.last().unwrap());
            let mut got = Record::default();
            let stats = ExplicitEuler::new(rule)
                .integrate(&mut column, &mut phi, &plan, &mut got)
                .unwrap();
            assert_eq!(
                stats.steps as usize + 1,
                expected.states.len(),
                "phi0 = {phi0}"
            );
            assert_eq!(got.delay, expected.delay, "phi0 = {phi0}");
            for ((t, a), (t_ref, b)) in got.states.iter().zip(&expected.states) {
                assert_eq!(t, t_ref, "phi0 = {phi0}");
                assert_eq!(a, b, "phi0 = {phi0}, t = {t}");
            }
            // The caller's buffer holds the final state whichever buffer it ended in.
            assert_eq!(phi, expected.states.last().unwrap().1);
        }
    }
}
