//! What an integrator reports while it runs; observables and outputs implement it.

use crate::observables::Trajectory;

/// Receives the trajectory as an integrator produces it.
pub trait Observer {
    /// After the initial state and after every accepted step, at time `t` \[t_s\].
    fn on_step(&mut self, t: f64, phi: &[f64]);
    /// Like [`Self::on_step`], with the interface height `h` \[H\] the integrator measured on a
    /// grid of its own (the material grid), which an observer that records h takes in place of
    /// the one it would measure on the cell averages `phi`.
    fn on_step_measured(&mut self, t: f64, phi: &[f64], _h: f64) {
        self.on_step(t, phi);
    }
    /// Like [`Self::on_step_measured`], on the material grid, with its faces z_0..z_N \[H\]: the
    /// integrator's own state, which a checkpoint keeps.
    fn on_step_material(&mut self, t: f64, phi: &[f64], h: f64, _faces: &[f64]) {
        self.on_step_measured(t, phi, h);
    }
    /// At each requested output time, with the face velocities `v` \[v_s\] of that state.
    fn on_output(&mut self, t: f64, phi: &[f64], v: &[f64]);
    /// Right after [`Self::on_output`], on the material grid: its faces \[H\] (N + 1), the phi
    /// of its cells (N) and the interface height it measured on them \[H\].
    fn on_output_material(&mut self, _faces: &[f64], _phi: &[f64], _h: f64) {}
    /// When the delay event (top cell reaching phi0/2) is located, at `t` \[t_s\].
    fn on_delay(&mut self, t: f64);
    /// When `--solver auto` hands over from the explicit scheme to IDA, before IDA's first step:
    /// a checkpoint written after it must record the handover, so that its resumption goes on
    /// with IDA.
    fn on_handover(&mut self, _handover: &super::Handover) {}
    /// Asked before every step: `true` ends the integration at the time reached, returning
    /// `Ok` with the statistics so far. Every step and output up to that time has been
    /// reported. The observer that asks knows why (a signal, a checkpoint, the handover of
    /// `--solver auto`), so the integrators need no other way to be interrupted.
    fn stop_requested(&mut self) -> bool {
        false
    }
    /// Asked before every step (before [`Self::stop_requested`]): `true` asks the integrator
    /// for its statistics so far through [`Self::on_stats`] (a checkpoint is being written).
    fn wants_stats(&mut self) -> bool {
        false
    }
    /// This integration's statistics up to the last accepted step, with the backend's own
    /// counters (evaluations, Newton iterations, failures) as of now, when
    /// [`Self::wants_stats`] asked.
    fn on_stats(&mut self, _stats: &super::SolverStats) {}
}

/// An observer that ignores everything (for benchmarks and tests of the integrators alone).
#[derive(Debug, Default)]
pub struct NullObserver;

impl Observer for NullObserver {
    fn on_step(&mut self, _t: f64, _phi: &[f64]) {}
    fn on_output(&mut self, _t: f64, _phi: &[f64], _v: &[f64]) {}
    fn on_delay(&mut self, _t: f64) {}
}

/// The observables' record of a run is fed by the integrators.
impl Observer for Trajectory {
    fn on_step(&mut self, t: f64, phi: &[f64]) {
        self.record_step(t, phi);
    }
    fn on_step_measured(&mut self, t: f64, phi: &[f64], h: f64) {
        self.record_step_measured(t, phi, h);
    }
    fn on_output(&mut self, t: f64, phi: &[f64], v: &[f64]) {
        self.record_output(t, phi, v);
    }
    fn on_output_material(&mut self, faces: &[f64], phi: &[f64], h: f64) {
        self.record_output_material(crate::observables::MaterialCells {
            faces: faces.to_vec(),
            phi: phi.to_vec(),
            h,
        });
    }
    fn on_delay(&mut self, t: f64) {
        self.record_delay(t);
    }
}
