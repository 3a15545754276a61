//! A cheap runtime detector of an unstable explicit step (docs/explicit-stability.md, section 6).
//!
//! Forward Euler beyond its stability limit amplifies a grid-scale mode geometrically, step
//! after step. Its signature, read from the rate d(phi)/dt after every step: in some run of
//! [`RUN`] occupied cells the rates alternate in sign from cell to cell, and the largest |r_k|
//! over such cells keeps growing. The detector fires when that amplitude has grown by at least
//! [`STEP_GAIN`] in each of at least [`STREAK`] consecutive steps and by a factor of at least
//! [`GAIN`] over that streak: a stable step damps such an alternation (|1 + dt lambda| < 1),
//! and a physical alternation (debris meeting the bed) does not grow geometrically for that
//! long. The bed's limiting mode is a wave of 0.4-1 rad per cell, not a pure checkerboard, but
//! on top of the bed's own checkerboard it makes the alternating amplitude grow by 7x in 30-35
//! steps at 3-5x forward Euler's limit (measured, section 6). One pass over the cells, no
//! division, no allocation.

use serde::{Deserialize, Serialize};

/// Consecutive steps of growth before the detector may fire.
pub const STREAK: u32 = 20;
/// Overall growth of the alternating amplitude over the streak that fires the detector.
pub const GAIN: f64 = 3.0;
/// Growth of the amplitude in one step that counts towards the streak. At 3-5x the limit the
/// bed's mode grows the amplitude by 2-10 % per step for 30-35 steps (7x in all) before the
/// bed's nonlinearity saturates it, so 8x at 5 % per step (the rule before) never fired; a run
/// of alternating cells that merely extends to a larger rate jumps once and then drifts (the
/// false alarm at 88 t_s of the default case at N = 1000, CFL 0.5: a jump of 8.5x, then
/// 0.14 % per step), which 2 % per step excludes.
pub const STEP_GAIN: f64 = 1.02;

/// What the detector found: recorded once in summary.json as `solver.instability`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Instability {
    /// Time at which it fired [t_s].
    pub t: f64,
    /// Step number.
    pub step: u64,
    /// Step size then [t_s].
    pub dt: f64,
    /// The cells (lowest, highest) of the run of alternating rates with the largest amplitude,
    /// 0 = bottom.
    pub cells: (usize, usize),
    /// Growth factor of the alternating amplitude over the last `steps_growing` steps.
    pub growth: f64,
    /// Consecutive steps in which the amplitude grew.
    pub steps_growing: u32,
}

impl Instability {
    /// The one-line warning.
    pub fn message(&self) -> String {
        format!(
            "warning: the explicit step looks unstable: at t = {:.6} t_s (step {}, dt = {:.3e} \
             t_s) the rates of cells {}..={} alternate in sign and their amplitude grew {:.1}x \
             over {} steps; use --cfl (<= 1) instead of --dt, or a smaller step",
            self.t, self.step, self.dt, self.cells.0, self.cells.1, self.growth, self.steps_growing
        )
    }
}

/// The detector's state between steps.
#[derive(Clone, Debug, Default)]
pub struct Detector {
    last: f64,
    base: f64,
    streak: u32,
    fired: bool,
}

impl Detector {
    /// A detector that has seen nothing.
    pub fn new() -> Self {
        Self::default()
    }

    /// Whether it has fired.
    pub fn fired(&self) -> bool {
        self.fired
    }

    /// Looks at the state `phi` and its rate `rate` after step `step` of size `dt`, reached at
    /// `t`; returns the finding the first time the detector fires (never again after that).
    pub fn observe(
        &mut self,
        t: f64,
        step: u64,
        dt: f64,
        phi: &[f64],
        rate: &[f64],
    ) -> Option<Instability> {
        if self.fired {
            return None;
        }
        let (amp, lo, hi, scale) = alternation(phi, rate);
        // An alternation at round-off (below 1e-9 of the largest rate) is noise, not a mode.
        let significant = amp > 1e-9 * scale;
        if significant && self.last > 1e-9 * scale && amp > STEP_GAIN * self.last {
            if self.streak == 0 {
                self.base = self.last;
            }
            self.streak += 1;
        } else {
            self.streak = 0;
        }
        self.last = amp;
        let growth = amp / self.base;
        if self.streak >= STREAK && growth >= GAIN {
            self.fired = true;
            return Some(Instability {
                t,
                step,
                dt,
                cells: (lo, hi),
                growth,
                steps_growing: self.streak,
            });
        }
        None
    }
}

/// Cells in a row whose rates alternate before the detector counts them as a mode.
pub const RUN: usize = 4;

/// The largest |r_k| over runs of at least [`RUN`] occupied cells whose rates alternate in
/// sign from each cell to the next, the lowest and highest cell of the run that holds it, and
/// the largest |r_k| of all [1/t_s].
pub fn alternation(phi: &[f64], rate: &[f64]) -> (f64, usize, usize, f64) {
    let n = phi.len().min(rate.len());
    let (mut amp, mut lo, mut hi) = (0.0f64, usize::MAX, 0);
    let scale = rate[..n].iter().fold(0.0f64, |m, r| m.max(r.abs()));
    let (mut start, mut run_amp) = (0, 0.0f64);
    for k in 0..n {
        let continues = k > start && occupied(phi[k]) && rate[k] * rate[k - 1] < 0.0;
        if !continues {
            start = k;
            run_amp = 0.0;
        }
        run_amp = run_amp.max(rate[k].abs());
        if occupied(phi[k]) && k + 1 - start >= RUN && (run_amp > amp || start == lo) {
            // The run holding the largest amplitude (extended while it continues).
            amp = run_amp;
            lo = start;
            hi = k;
        }
    }
    (amp, lo.min(hi), hi, scale)
}

/// A cell that holds colloids: at or above the carried floor (`volume_balance::PHI_CARRIED`);
/// the traces an emptied cell leaves below it are empty.
#[inline]
fn occupied(phi: f64) -> bool {
    phi >= crate::discretisation::volume_balance::PHI_CARRIED
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fires_on_a_growing_alternation_only() {
        let phi = vec![0.5; 10];
        let mut d = Detector::new();
        let mut fired = None;
        for step in 0..100u64 {
            let amp = 1e-6 * 1.2f64.powi(step as i32);
            let rate: Vec<f64> = (0..10)
                .map(|k| {
                    if (4..8).contains(&k) {
                        amp * if k % 2 == 0 { 1.0 } else { -1.0 }
                    } else {
                        0.0
                    }
                })
                .collect();
            if let Some(f) = d.observe(step as f64, step, 1.0, &phi, &rate) {
                fired.get_or_insert(f);
            }
        }
        let f = fired.expect("a growing alternation");
        assert_eq!(f.cells, (4, 7));
        assert!(f.growth >= GAIN && f.steps_growing >= STREAK);
        // A run that extends once to a larger rate (a jump of 8.5x) and then drifts up slowly
        // never fires (the false alarm of the default case at 88 t_s, N = 1000, CFL 0.5).
        let mut d = Detector::new();
        for step in 0..200u64 {
            let amp = if step < 50 { 1e-3 } else { 8.5e-3 } * 1.0014f64.powi(step as i32);
            let rate: Vec<f64> = (0..10)
                .map(|k| amp * if k % 2 == 0 { 1.0 } else { -1.0 })
                .collect();
            assert!(d.observe(step as f64, step, 1.0, &phi, &rate).is_none());
        }
        // A decaying one never fires.
        let mut d = Detector::new();
        for step in 0..200u64 {
            let amp = 1e-2 * 0.95f64.powi(step as i32);
            let rate: Vec<f64> = (0..10)
                .map(|k| amp * if k % 2 == 0 { 1.0 } else { -1.0 })
                .collect();
            assert!(d.observe(step as f64, step, 1.0, &phi, &rate).is_none());
        }
    }
}
