//! The explicit schemes for the high-resolution transports: strong-stability-preserving
//! Runge-Kutta methods (Shu & Osher, J. Comput. Phys. 77 (1988) 439, eqs. 2.15 and 2.18;
//! Gottlieb, Shu & Tadmor, SIAM Rev. 43 (2001) 89). For MUSCL the two-stage one (Heun),
//!
//!   phi1 = phi + dt f(phi),   phi(t + dt) = (phi + phi1 + dt f(phi1)) / 2;
//!
//! for WENO5 the three-stage one,
//!
//!   phi1 = phi + dt f(phi),   phi2 = (3 phi + phi1 + dt f(phi1)) / 4,
//!   phi(t + dt) = (phi + 2 phi2 + 2 dt f(phi2)) / 3,
//!
//! because linearised WENO5 is unstable under RK2 at any step (Wang & Spiteri, SIAM J. Numer.
//! Anal. 45 (2007) 1871; the Fourier symbol of its ideal weights grows by 1e-6, 1.2e-3 and 0.29
//! per step at Courant numbers 0.25, 0.5 and 1) and stable under RK3. Each is a convex
//! combination of forward-Euler stages with SSP coefficient 1. Why not forward Euler: with a second-order
//! reconstruction forward Euler is not TVD under any CFL number (the limited slopes feed the
//! unstable half of its stability region); each Heun stage is a forward-Euler step, so
//! positivity and the TVD property of a stage carry over to the step at the same dt.
//!
//! Step choice ([`StepRule::Cfl`]): dt = cfl / R with R the larger of speed/dz, speed the
//! largest outflow per unit content of a cell ([`crate::discretisation::transport::muscl_fluxes`];
//! any cfl <= 1 keeps a stage >= 0), and the stability rate of the bed's modes (the bound
//! [`stability::rate_bound`] of the sampled rate (B) over every mode, refreshed on its measured
//! drift and used with its margin, [`stability::CachedRate`]; docs/explicit-stability.md); and
//! no cell closing more than `cfl` of
//! its gap to phi_m in one stage; all evaluated at the step's start. [`StepRule::TransportCfl`]
//! leaves the bed's rate out. The instability detector of forward Euler is not run here: on the
//! default case (N = 1000, CFL 0.5, to 300 t_s) it fired at 75 t_s on cells 371-374 while the
//! run's profiles agreed with CVODE's (rtol 1e-8) to 5e-6 at every output: the semi-discrete
//! checkerboard at the top of the bed (docs/explicit-stability.md) trips its thresholds.
//! The second stage's rates are those of phi1, so a CFL step whose result leaves 0 <= phi < phi_m is retried at half the step (counted in
//! `SolverStats::rejected_trials`) rather than accepted; a fixed step ([`StepRule::Fixed`], the
//! user's) fails there, as forward Euler's does. The delay event is located by linear
//! interpolation of its indicator within the step (second-order accurate, like the step).

use super::explicit::{Base, Method, StepRule, Taken, CFL_MAX};
use super::{SolveError, SolverStats};
use crate::discretisation::{check_state, stability, Column, StateError};
use multiversion::multiversion;

/// Halvings of one step before the run fails.
const MAX_HALVINGS: u32 = 40;

/// An SSP Runge-Kutta method's own state under the time loop ([`super::explicit::Explicit`],
/// with the explicit step rule on a column whose transport is MUSCL or WENO5): its stage count
/// and the workspace of the stages.
pub(crate) struct SspRk {
    stages: usize,
    /// The bed's stability rate, refreshed on its drift.
    bound: stability::CachedRate,
    rate1: Vec<f64>,
    stage: Vec<f64>,
    stage2: Vec<f64>,
}

impl SspRk {
    /// SSP-RK2 (Heun), for MUSCL.
    pub(crate) fn two(b: &mut Base<'_>) -> Self {
        Self::with_stages(b, 2)
    }

    /// SSP-RK3 (Shu & Osher), for WENO5.
    pub(crate) fn three(b: &mut Base<'_>) -> Self {
        Self::with_stages(b, 3)
    }

    fn with_stages(b: &mut Base<'_>, stages: usize) -> Self {
        let n = b.phi.len();
        Self {
            stages,
            bound: stability::CachedRate::new(),
            rate1: vec![0.0; n],
            stage: vec![0.0; n],
            stage2: vec![0.0; n],
        }
    }

    /// The step the rule allows from the current state, before landing.
    fn rule_step(&mut self, b: &Base<'_>, remaining: f64) -> f64 {
        let (dz, phi_m) = (b.column.grid.dz, b.column.model.phi_m);
        match b.euler.rule {
            StepRule::Fixed(dt) => dt,
            StepRule::Cfl(cfl) | StepRule::TransportCfl(cfl) => {
                // The positivity speed of the MUSCL fluxes and, under `Cfl`, the bed's
                // compaction and kinematic-wave modes (docs/explicit-stability.md, eq. (B'),
                // with its margin; SSP-RK2 and RK3 are stable wherever forward Euler is).
                let mut rate = b.speed / dz;
                if let StepRule::Cfl(_) = b.euler.rule {
                    let c = &*b.column;
                    let (v, coupling) = (c.last_velocity(), c.last_couplings());
                    let bound = self
                        .bound
                        .rate(|| stability::rate_bound(&c.model, &c.grid, &b.phi, v, coupling));
                    rate = rate.max(bound);
                }
                let mut dt = if rate > 0.0 {
                    cfl.min(CFL_MAX) / rate
                } else {
                    remaining
                };
                // The gap limiter's loop (a division per filling cell) only where a
                // branch-free pass finds that it can shorten the step.
                if gap_may_bind(&b.phi, &b.rate, phi_m, cfl, dt) {
                    for (&p, &r) in b.phi.iter().zip(&b.rate) {
                        if r > 0.0 {
                            dt = dt.min(cfl * (phi_m - p) / r);
                        }
                    }
                }
                dt
            }
        }
    }
}

impl Method for SspRk {
    fn step(&mut self, b: &mut Base<'_>, t: f64, t_out: f64, stats: &mut SolverStats) -> Taken {
        let mut dt = self.rule_step(b, t_out - t);
        let mut halvings = 0;
        let (dt, landed) = loop {
            // Land exactly on the output time (and do not leave a sliver before it).
            let landing = t + dt * (1.0 + 1e-9) >= t_out;
            let h = if landing { t_out - t } else { dt };
            let stepped = ssp_step(
                self.stages,
                b.column,
                &b.phi,
                &b.rate,
                [&mut self.stage, &mut self.stage2],
                &mut self.rate1,
                &mut b.next,
                h,
            );
            match stepped {
                Ok(()) => break (h, landing),
                Err(source) => {
                    stats.rhs_evals += self.stages as u64 - 1;
                    halvings += 1;
                    *stats.rejected_trials.get_or_insert(0) += 1;
                    // A fixed step is the user's: it fails as forward Euler's does, never
                    // silently shortened.
                    let fixed = matches!(b.euler.rule, StepRule::Fixed(_));
                    if fixed || halvings > MAX_HALVINGS {
                        return Err(SolveError::InadmissibleStep {
                            t,
                            step: stats.steps + 1,
                            dt: h,
                            source,
                        });
                    }
                    dt = 0.5 * h;
                }
            }
        };
        stats.rhs_evals += self.stages as u64 - 1;
        Ok((dt, landed))
    }
}

/// One SSP-RK step (`stages` 2 or 3) of size `dt` from `phi` with its rate `rate` into `next`
/// (`stage`, `rate1`: workspace). Fails, leaving `phi` untouched, when a stage or the result
/// leaves 0 <= phi < phi_m. Subnormal results are flushed to zero as in the forward-Euler pass.
#[allow(clippy::too_many_arguments)]
fn ssp_step(
    stages: usize,
    column: &mut Column,
    phi: &[f64],
    rate: &[f64],
    stage: [&mut [f64]; 2],
    rate1: &mut [f64],
    next: &mut [f64],
    dt: f64,
) -> Result<(), StateError> {
    let phi_m = column.model.phi_m;
    let [stage1, stage2] = stage;
    for ((s, &p), &r) in stage1.iter_mut().zip(phi).zip(rate) {
        *s = flush(p + dt * r);
    }
    check_state(stage1, phi_m, false)?;
    column.rate_and_carrying_speed(stage1, rate1)?;
    if stages == 2 {
        for (((x, &p), &s), &r) in next
            .iter_mut()
            .zip(phi)
            .zip(stage1.iter())
            .zip(rate1.iter())
        {
            *x = flush(0.5 * (p + s + dt * r));
        }
        return check_state(next, phi_m, false);
    }
    for (((x, &p), &s), &r) in stage2
        .iter_mut()
        .zip(phi)
        .zip(stage1.iter())
        .zip(rate1.iter())
    {
        *x = flush(0.25 * (3.0 * p + s + dt * r));
    }
    check_state(stage2, phi_m, false)?;
    column.rate_and_carrying_speed(stage2, rate1)?;
    for (((x, &p), &s), &r) in next
        .iter_mut()
        .zip(phi)
        .zip(stage2.iter())
        .zip(rate1.iter())
    {
        *x = flush((p + 2.0 * s + 2.0 * dt * r) / 3.0);
    }
    check_state(next, phi_m, false)
}

/// Whether some filling cell (r > 0) of `phi` would close more than `cfl` of its gap to
/// `phi_m` within `dt`: the test of [`super::explicit::advance`], conservative by a relative
/// 1e-12 over the rounding of `cfl (phi_m - p) / r < dt`, so that when it is false the gap
/// limiter leaves `dt` exactly as it was. No division; compiled for AVX2 as well.
#[multiversion(targets("x86_64+avx2"))]
fn gap_may_bind(phi: &[f64], rate: &[f64], phi_m: f64, cfl: f64, dt: f64) -> bool {
    let margin = dt * (1.0 + 1e-12);
    let rate = &rate[..phi.len()];
    let mut binds = false;
    for (&p, &r) in phi.iter().zip(rate) {
        binds |= r > 0.0 && cfl * (phi_m - p) < margin * r;
    }
    binds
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_gap_limiter_leaves_the_step_alone_where_the_test_says_it_cannot_bind() {
        let mut next = crate::test_util::uniform(11);
        let (phi_m, cfl) = (0.7, 0.5);
        let (mut free, mut bound) = (0, 0);
        for case in 0..3000 {
            let n = 1 + case % 50;
            let phi: Vec<f64> = (0..n).map(|_| phi_m * next()).collect();
            let rate: Vec<f64> = (0..n).map(|_| next() - 0.3).collect();
            let dt = 10f64.powf(-3.0 * next());
            let limited = phi
                .iter()
                .zip(&rate)
                .filter(|(_, &r)| r > 0.0)
                .fold(dt, |d, (&p, &r)| d.min(cfl * (phi_m - p) / r));
            if gap_may_bind(&phi, &rate, phi_m, cfl, dt) {
                bound += 1;
            } else {
                assert_eq!(limited, dt, "case {case}");
                free += 1;
            }
            // And wherever the limiter shortens the step, the test says so.
            if limited < dt {
                assert!(gap_may_bind(&phi, &rate, phi_m, cfl, dt));
            }
        }
        assert!(free > 300 && bound > 300, "{free} free, {bound} binding");
    }
}
