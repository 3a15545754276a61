//! A cheap runtime detector of an unstable explicit step (docs/explicit-stability.md, section 6).
//!
//! Forward Euler beyond its stability limit amplifies a grid-scale mode geometrically, step
//! after step. Its signature, read from the rate d(phi)/dt at every [`EVERY`]-th step: in some
//! run of [`RUN`] occupied cells the rates alternate in sign from cell to cell, and the largest
//! |r_k| over such cells keeps growing. The detector fires when that amplitude has grown by more
//! than [`STEP_GAIN`] per step (`STEP_GAIN^EVERY` between looks) over at least [`STREAK`]
//! consecutive steps and by a factor of at least [`GAIN`] over that streak: a stable step damps such an alternation (|1 + dt lambda| < 1),
//! and a physical alternation (debris meeting the bed) does not grow geometrically for that
//! long. The bed's limiting mode is a wave of 0.4-1 rad per cell, not a pure checkerboard, but
//! on top of the bed's own checkerboard it makes the alternating amplitude grow by 7x in 30-35
//! steps at 3-5x forward Euler's limit (measured, section 6). One branch-free pass over the
//! cells ([`amplitude`], vectorised), no division, no allocation; the cells of the run are
//! located ([`alternation`]) only when it fires.

use crate::discretisation::volume_balance::carrying_extent;
use multiversion::multiversion;
use serde::{Deserialize, Serialize};

/// Consecutive steps of growth before the detector may fire (a multiple of [`EVERY`]).
pub const STREAK: u32 = 20;
/// The detector looks at every this many steps: the amplitude must have grown by at least
/// `STEP_GAIN^EVERY` between each two looks, over `STREAK / EVERY` consecutive looks. (Its pass
/// cost a tenth of a forward-Euler step at N = 1000; a look every fourth step quarters that.)
pub const EVERY: u32 = 4;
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
    /// Time at which it fired \[t_s\].
    pub t: f64,
    /// Step number.
    pub step: u64,
    /// Step size then \[t_s\].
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
    /// Consecutive looks with growth.
    streak: u32,
    /// Steps seen since the last look.
    skipped: u32,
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
    /// `t`, if this is the [`EVERY`]-th step since the last look; returns the finding the first
    /// time the detector fires (never again after that).
    pub fn observe(
        &mut self,
        t: f64,
        step: u64,
        dt: f64,
        phi: &[f64],
        rate: &[f64],
    ) -> Option<Instability> {
        self.skipped += 1;
        if self.fired || self.skipped < EVERY {
            return None;
        }
        self.skipped = 0;
        // Above the highest cell that carries colloids or has a rate, every cell counts 0 in
        // both numbers (not occupied, zero rate): left out, the same numbers bit for bit.
        let top = rate.iter().rposition(|&r| r != 0.0).map_or(0, |k| k + 1);
        let end = top.max(carrying_extent(phi)).min(phi.len().min(rate.len()));
        let (amp, scale) = amplitude(&phi[..end], &rate[..end]);
        // An alternation at round-off (below 1e-9 of the largest rate) is noise, not a mode.
        let significant = amp > 1e-9 * scale;
        let gain = STEP_GAIN.powi(EVERY as i32);
        if significant && self.last > 1e-9 * scale && amp > gain * self.last {
            if self.streak == 0 {
                self.base = self.last;
            }
            self.streak += 1;
        } else {
            self.streak = 0;
        }
        self.last = amp;
        let growth = amp / self.base;
        if self.streak * EVERY >= STREAK && growth >= GAIN {
            self.fired = true;
            let (_, lo, hi, _) = alternation(phi, rate);
            return Some(Instability {
                t,
                step,
                dt,
                cells: (lo, hi),
                growth,
                steps_growing: self.streak * EVERY,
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

/// The amplitude and the largest |r_k| of [`alternation`], without the cells, in one
/// branch-free pass that vectorises (compiled for AVX2 as well, chosen at run time) [1/t_s].
///
/// The same numbers as [`alternation`]'s, bit for bit: a run of >= [`RUN`] cells is the union
/// of the windows of [`RUN`] consecutive cells it contains, and a window belongs to such a run
/// exactly when its three links alternate (r_j r_(j+1) < 0) into occupied cells; so the
/// largest |r_k| over those runs is the largest over the windows whose links all alternate.
#[multiversion(targets("x86_64+avx2"))]
pub fn amplitude(phi: &[f64], rate: &[f64]) -> (f64, f64) {
    let n = phi.len().min(rate.len());
    let (phi, rate) = (&phi[..n], &rate[..n]);
    // (f64::max reductions vectorise; a compare-and-select one does not.)
    if n < RUN {
        return (0.0, rate.iter().fold(0.0f64, |m, r| m.max(r.abs())));
    }
    // Window j holds cells j..j+3 (RUN = 4).
    let m = n + 1 - RUN;
    let (r0, r1, r2, r3) = (
        &rate[..m],
        &rate[1..m + 1],
        &rate[2..m + 2],
        &rate[3..m + 3],
    );
    let (p1, p2, p3) = (&phi[1..m + 1], &phi[2..m + 2], &phi[3..m + 3]);
    // The largest |r_k| of all: over the windows' first cells here, the last three below.
    let (mut amp, mut scale) = (0.0f64, 0.0f64);
    for j in 0..m {
        let (a, b, c, d) = (r0[j], r1[j], r2[j], r3[j]);
        let links = (a * b < 0.0) & (b * c < 0.0) & (c * d < 0.0);
        let held = occupied(p1[j]) & occupied(p2[j]) & occupied(p3[j]);
        let most = a.abs().max(b.abs()).max(c.abs().max(d.abs()));
        amp = amp.max(if links & held { most } else { 0.0 });
        scale = scale.max(a.abs());
    }
    let scale = rate[m..].iter().fold(scale, |s, r| s.max(r.abs()));
    (amp, scale)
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
    fn the_vectorised_amplitude_is_the_run_scan_s() {
        // Rates of random signs and sizes, some cells empty or at traces, some runs broken by
        // a zero rate: the branch-free windows give the scan's numbers bit for bit.
        let mut seed = 0x2545_f491_4f6c_dd1du64;
        let mut next = || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        let floor = crate::discretisation::volume_balance::PHI_CARRIED;
        let mut found = 0;
        for case in 0..2000 {
            let n = 1 + case % 40;
            let phi: Vec<f64> = (0..n)
                .map(|_| match (next() * 5.0) as u32 {
                    0 => 0.0,
                    1 => 0.5 * floor,
                    _ => 0.6 * next(),
                })
                .collect();
            let rate: Vec<f64> = (0..n)
                .map(|_| {
                    let x = next();
                    if x < 0.1 {
                        0.0
                    } else {
                        (x - 0.55) * 10f64.powi((next() * 8.0) as i32 - 4)
                    }
                })
                .collect();
            let (amp, _, _, scale) = alternation(&phi, &rate);
            assert_eq!(amplitude(&phi, &rate), (amp, scale), "{phi:?} {rate:?}");
            found += usize::from(amp > 0.0);
        }
        assert!(found > 100, "{found} cases with an alternating run");
    }

    /// The rule looking at every step (STREAK steps each growing by STEP_GAIN, GAIN over
    /// them): the step at which it fires on the amplitudes `amps`.
    fn every_step_rule(amps: &[f64]) -> Option<usize> {
        let (mut base, mut streak) = (0.0, 0);
        for (n, w) in amps.windows(2).enumerate() {
            if w[1] > STEP_GAIN * w[0] {
                if streak == 0 {
                    base = w[0];
                }
                streak += 1;
            } else {
                streak = 0;
            }
            if streak >= STREAK && w[1] / base >= GAIN {
                return Some(n + 1);
            }
        }
        None
    }

    #[test]
    fn looking_every_few_steps_fires_within_twice_that_many_steps_of_every_step() {
        // A sustained growth of g per step from step `onset` on, at every phase of the looks:
        // the detector fires at most 2 EVERY - 1 steps after the rule that looks at every
        // step: the interval between two looks in which the growth began holds up to
        // EVERY - 1 steps of it but may not count (it must grow by STEP_GAIN^EVERY over the
        // whole interval), so the streak may start up to EVERY - 1 steps late, and the look
        // that fires comes up to EVERY steps after the step at which the growth reached GAIN.
        // (Near STEP_GAIN per step both lags are met.)
        let phi = vec![0.5; 8];
        let mut latest = 0;
        for g in [1.021f64, 1.03, 1.05, 1.2] {
            for onset in 0..2 * EVERY as usize + 1 {
                let amps: Vec<f64> = (0..400usize)
                    .map(|n| 1e-4 * g.powi(n.saturating_sub(onset) as i32))
                    .collect();
                let reference = every_step_rule(&amps).expect("the every-step rule fires");
                let mut d = Detector::new();
                let fired = amps.iter().enumerate().find_map(|(n, &a)| {
                    let rate: Vec<f64> = (0..8).map(|k| a * [1.0, -1.0][k % 2]).collect();
                    d.observe(n as f64, n as u64, 1.0, &phi, &rate).map(|_| n)
                });
                let fired = fired.expect("the detector fires");
                let late = 2 * EVERY as usize - 1;
                assert!(
                    fired <= reference + late,
                    "g = {g}, onset {onset}: step {fired}, every-step rule {reference}"
                );
                latest = latest.max(fired.saturating_sub(reference));
            }
        }
        // The first lag is real: near STEP_GAIN the detector is more than EVERY steps late.
        assert!(latest > EVERY as usize, "at most {latest} steps late");
    }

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
