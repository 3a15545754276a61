//! `--solver auto`: the explicit solver while the front moves, IDA for the compaction.
//!
//! Why: while the supernatant front moves, every emptying cell drains at a rate of about
//! |v_c|/dz, which any error-controlled method must follow, so an implicit step cannot be much
//! longer than the explicit CFL step and costs far more; once the interface meets the bed the
//! flow becomes slow and smooth, IDA's step grows by orders of magnitude and the explicit step
//! (still bounded by dz / max|v_c| and by the gap to phi_m) does not.
//!
//! Handover criterion ([`HandoverRule`]): the interface speed, a secant of h(t) over a trailing
//! window of `window_cells` cells crossed at V_g (window = window_cells dz / V_g), has first
//! reached `speed_fraction` V_g (the linear collapse at speed V_g has started, docs/model.md
//! "Observables": the linear-regime speed is V_g in real height) and then fallen below it again
//! (the linear collapse has ended: the interface meets the bed). The default fraction 1/2 lies
//! well outside the 5% band that defines the linear regime
//! ([`crate::simulation::LINEAR_REGIME_TOLERANCE`]), so the whole linear regime is computed
//! by the explicit solver. At the handover IDA starts afresh from phi: IDACalcIC computes
//! consistent velocities and d(phi)/dt ([`IdaSolver::initialise_at`]).

use super::stats::merge_stats;
use super::{ExplicitEuler, Failure, Handover, IdaSolver, Integrator, Observer, SolverStats, Span};
use crate::discretisation::{Column, Grid};
use crate::observables::interface_height;
use crate::physics::DerivedScales;
use std::collections::VecDeque;

/// When the explicit solver hands over to IDA.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HandoverRule {
    /// The interface speed, as a fraction of V_g, that the front must first reach and then fall
    /// below.
    pub speed_fraction: f64,
    /// Window of the interface speed, in cells crossed at V_g.
    pub window_cells: f64,
}

impl Default for HandoverRule {
    fn default() -> Self {
        Self {
            speed_fraction: 0.5,
            window_cells: 20.0,
        }
    }
}

/// The handover criterion fed with the interface trace (t \[t_s\], h \[H\]).
#[derive(Clone, Debug)]
pub struct HandoverWatch {
    rule: HandoverRule,
    v_g: f64,
    window: f64,
    trace: VecDeque<(f64, f64)>,
    peak: f64,
}

impl HandoverWatch {
    /// The watch of `column` under `rule`.
    pub fn new(column: &Column, rule: HandoverRule) -> Self {
        let v_g = DerivedScales::new(&column.model).V_g;
        Self {
            rule,
            v_g,
            window: rule.window_cells * column.grid.dz / v_g,
            trace: VecDeque::new(),
            peak: 0.0,
        }
    }

    /// Adds a point of the trace; returns the reason when the criterion is met at it.
    pub fn feed(&mut self, t: f64, h: f64) -> Option<String> {
        self.trace.push_back((t, h));
        while self.trace.len() > 2 && self.trace[1].0 <= t - self.window {
            self.trace.pop_front();
        }
        let (t0, h0) = *self.trace.front()?;
        if t - t0 < self.window || h >= 1.0 {
            return None;
        }
        let speed = (h0 - h) / (t - t0);
        self.peak = self.peak.max(speed);
        let f = self.rule.speed_fraction;
        (self.peak >= f * self.v_g && speed < f * self.v_g).then(|| {
            format!(
                "interface speed {:.4e} H/t_s = {:.3} V_g (secant over {:.3e} t_s = {} cells at \
                 V_g) fell below {f} V_g after reaching {:.3} V_g: the interface has met the bed \
                 (end of the linear collapse)",
                speed,
                speed / self.v_g,
                t - t0,
                self.rule.window_cells,
                self.peak / self.v_g
            )
        })
    }
}

/// Explicit, then IDA.
#[derive(Clone, Debug)]
pub struct AutoSolver {
    /// The explicit part.
    pub explicit: ExplicitEuler,
    /// The IDA part.
    pub ida: IdaSolver,
    /// The handover criterion.
    pub rule: HandoverRule,
    /// The handover, once it happened (set when continuing a run that already handed over).
    pub handover: Option<Handover>,
    /// The interface trace before the start of this integration (a continued run), fed to the
    /// criterion first so that a resumed run decides as the uninterrupted one would.
    pub history: Vec<(f64, f64)>,
}

impl AutoSolver {
    /// The two parts with the default rule.
    pub fn new(explicit: ExplicitEuler, ida: IdaSolver) -> Self {
        Self {
            explicit,
            ida,
            rule: HandoverRule::default(),
            handover: None,
            history: Vec::new(),
        }
    }
}

/// Forwards everything to the run's observer, adding the statistics of the parts before this
/// one to those the running part offers ([`Observer::on_stats`]); while the explicit part runs,
/// it also watches for the handover and asks to stop there.
struct Forward<'a> {
    inner: &'a mut dyn Observer,
    before: &'a SolverStats,
    /// The handover criterion while the explicit part runs.
    watch: Option<Watch>,
}

/// The handover criterion as the explicit part runs: its reason, once met, the time reached, and
/// whether the run's own observer asked to stop.
struct Watch {
    criterion: HandoverWatch,
    grid: Grid,
    phi0: f64,
    t: f64,
    reason: Option<String>,
    outer_stop: bool,
}

impl Observer for Forward<'_> {
    fn on_step(&mut self, t: f64, phi: &[f64]) {
        self.inner.on_step(t, phi);
        if let Some(w) = &mut self.watch {
            w.t = t;
            if w.reason.is_none() {
                w.reason = w.criterion.feed(t, interface_height(&w.grid, phi, w.phi0));
            }
        }
    }
    fn on_step_measured(&mut self, t: f64, phi: &[f64], h: f64) {
        self.inner.on_step_measured(t, phi, h);
        if let Some(w) = &mut self.watch {
            w.t = t;
            if w.reason.is_none() {
                w.reason = w.criterion.feed(t, h);
            }
        }
    }
    fn on_output(&mut self, t: f64, phi: &[f64], v: &[f64]) {
        self.inner.on_output(t, phi, v);
    }
    fn on_output_material(&mut self, faces: &[f64], phi: &[f64], h: f64) {
        self.inner.on_output_material(faces, phi, h);
    }
    fn on_delay(&mut self, t: f64) {
        self.inner.on_delay(t);
    }
    fn on_handover(&mut self, handover: &Handover) {
        self.inner.on_handover(handover);
    }
    fn stop_requested(&mut self) -> bool {
        let outer = self.inner.stop_requested();
        match &mut self.watch {
            Some(w) => {
                w.outer_stop |= outer;
                outer || w.reason.is_some()
            }
            None => outer,
        }
    }
    fn wants_stats(&mut self) -> bool {
        self.inner.wants_stats()
    }
    fn on_stats(&mut self, stats: &SolverStats) {
        self.inner
            .on_stats(&merge_stats(self.before, stats, Some("auto")));
    }
}

impl Integrator for AutoSolver {
    fn name(&self) -> &'static str {
        "auto"
    }

    fn run(&mut self, column: &mut Column, span: Span<'_>) -> Result<SolverStats, Box<Failure>> {
        let name = Some(self.name());
        let Span {
            phi,
            t0,
            plan,
            observer,
            stats: mut before,
            start,
        } = span;
        let mut t = t0;
        if self.handover.is_none() {
            let mut watch = HandoverWatch::new(column, self.rule);
            let mut reason = None;
            for &(t, h) in &self.history {
                reason = reason.or_else(|| watch.feed(t, h));
            }
            let mut w = Forward {
                inner: observer,
                before: &before,
                watch: Some(Watch {
                    criterion: watch,
                    grid: column.grid,
                    phi0: column.model.phi0,
                    t: t0,
                    reason,
                    outer_stop: false,
                }),
            };
            let stats = match self.explicit.integrate_from(column, phi, t0, plan, &mut w) {
                Ok(s) => s,
                Err(mut f) => {
                    f.stats.name = self.name().into();
                    return Err(f);
                }
            };
            let Some(Watch {
                reason,
                outer_stop: outer,
                t: t_reached,
                ..
            }) = w.watch
            else {
                unreachable!("the explicit part is watched")
            };
            let mut stats = merge_stats(&before, &stats, name);
            stats.wall_s = start.elapsed().as_secs_f64();
            match reason {
                Some(reason) if !outer && t_reached < plan.t_end() => {
                    self.handover = Some(Handover {
                        t: t_reached,
                        reason,
                        explicit_steps: stats.steps,
                        explicit_wall_s: stats.wall_s,
                    });
                    stats.handover = self.handover.clone();
                    if let Some(h) = &self.handover {
                        observer.on_handover(h);
                    }
                    before = stats;
                    t = t_reached;
                }
                _ => return Ok(stats), // finished, or stopped by the run's observer
            }
        }
        let mut after = Forward {
            inner: observer,
            before: &before,
            watch: None,
        };
        match self.ida.integrate_from(column, phi, t, plan, &mut after) {
            Ok(s) => Ok(merge_stats(&before, &s, name)),
            Err(mut f) => {
                f.stats = merge_stats(&before, &f.stats, name);
                Err(f)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::physics::{Model, Params};

    #[test]
    fn the_watch_waits_for_the_linear_collapse_to_start_and_end() {
        let column = Column::new(Model::new(&Params::default()), 1000);
        let mut w = HandoverWatch::new(&column, HandoverRule::default());
        let v = w.v_g;
        // At rest, then slowly accelerating: no handover before the speed reached V_g / 2.
        let h = |t: f64| {
            if t < 1.0 {
                1.0 - 0.1 * v * t * t
            } else if t < 2.0 {
                1.0 - 0.1 * v - v * (t - 1.0)
            } else {
                1.0 - 1.1 * v - 0.1 * v * (t - 2.0)
            }
        };
        let mut hand = None;
        for i in 0..=4000 {
            let t = i as f64 * 1e-3;
            if let Some(r) = w.feed(t, h(t)) {
                hand = Some((t, r));
                break;
            }
        }
        let (t, r) = hand.expect("a handover after the linear stretch");
        assert!(t > 2.0 && t < 2.0 + 2.0 * w.window, "{t} {r}");
    }
}
