//! The progress bar of `run` and `resume`: simulated time against t_end on a log
//! scale, the steps and the current step size. Quiet when stdout is not a terminal.

use crate::simulation::Monitor;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::io::IsTerminal;
use std::time::{Duration, Instant};

/// Resolution of the bar.
const TICKS: u64 = 10_000;

/// Time scale of the log axis \[t_s\]: the bar is ln(1 + t/TAU) / ln(1 + t_end/TAU), linear for
/// t << TAU and logarithmic beyond. 0.01 t_s is of the order of the delay time of the default
/// case (T_d ~ 0.05 t_s), so a 1e4 t_s compaction spreads its decades evenly while the early
/// dynamics still moves the bar.
pub const TAU: f64 = 0.01;

/// Fraction of the bar at time `t` of a run to `t_end`.
pub fn fraction(t: f64, t_end: f64) -> f64 {
    ((1.0 + t.max(0.0) / TAU).ln() / (1.0 + t_end / TAU).ln()).clamp(0.0, 1.0)
}

/// A [`Monitor`] that draws the bar (and counts steps and their sizes).
#[derive(Debug)]
pub struct Progress {
    bar: Option<ProgressBar>,
    t_end: f64,
    /// Steps seen.
    pub steps: u64,
    t_prev: f64,
    /// Last step size \[t_s\].
    pub last_step: f64,
    last_draw: Instant,
}

impl Progress {
    /// A bar for a run to `t_end` from `t0`, drawn only if `enabled` and stdout is a terminal.
    pub fn new(t0: f64, t_end: f64, enabled: bool) -> Self {
        let bar = (enabled && std::io::stdout().is_terminal()).then(|| {
            let bar = ProgressBar::with_draw_target(Some(TICKS), ProgressDrawTarget::stdout());
            bar.set_style(
                ProgressStyle::with_template(
                    "{spinner} [{elapsed_precise}] [{bar:30}] (log time) {msg}",
                )
                .expect("a valid template")
                .progress_chars("=> "),
            );
            bar.enable_steady_tick(Duration::from_millis(200));
            bar
        });
        let p = Self {
            bar,
            t_end,
            steps: 0,
            t_prev: t0,
            last_step: 0.0,
            last_draw: Instant::now(),
        };
        p.draw(t0);
        p
    }

    fn draw(&self, t: f64) {
        if let Some(bar) = &self.bar {
            bar.set_position((fraction(t, self.t_end) * TICKS as f64) as u64);
            bar.set_message(format!(
                "t = {t:.4e} / {:e} t_s | {} steps | dt = {:.3e} t_s",
                self.t_end, self.steps, self.last_step
            ));
        }
    }

    /// Removes the bar from the terminal.
    pub fn finish(&self) {
        if let Some(bar) = &self.bar {
            bar.finish_and_clear();
        }
    }
}

impl Monitor for Progress {
    fn on_step(&mut self, t: f64, _phi: &[f64]) {
        if t > self.t_prev {
            self.steps += 1;
            self.last_step = t - self.t_prev;
            self.t_prev = t;
        }
        // Redraw at most 10 times a second: an explicit step takes microseconds.
        if self.bar.is_some() && self.last_draw.elapsed() >= Duration::from_millis(100) {
            self.last_draw = Instant::now();
            self.draw(t);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_bar_is_logarithmic_in_time() {
        assert_eq!(fraction(0.0, 1e4), 0.0);
        assert_eq!(fraction(1e4, 1e4), 1.0);
        // Each decade beyond TAU takes about the same length of the bar.
        let d1 = fraction(10.0, 1e4) - fraction(1.0, 1e4);
        let d2 = fraction(1000.0, 1e4) - fraction(100.0, 1e4);
        assert!((d1 / d2 - 1.0).abs() < 0.01, "{d1} {d2}");
    }
}
