//! Records a trajectory as an integrator reports it.

use super::interface::interface_height;
use crate::discretisation::Grid;
use crate::integrators::Observer;

/// The state at one output time.
#[derive(Clone, Debug, PartialEq)]
pub struct Snapshot {
    /// Time [t_s].
    pub t: f64,
    /// Cell volume fractions (N).
    pub phi: Vec<f64>,
    /// Face velocities (N+1) [v_s].
    pub v: Vec<f64>,
}

/// Everything a run produced: the interface after every step, the snapshots, the delay time.
#[derive(Clone, Debug)]
pub struct Trajectory {
    grid: Grid,
    phi0: f64,
    /// (t [t_s], h [H]) after every accepted step.
    pub interface: Vec<(f64, f64)>,
    /// States at the output times.
    pub snapshots: Vec<Snapshot>,
    /// Delay time from the integrator's event location [t_s].
    pub delay_time: Option<f64>,
    /// Largest |mean(phi) - phi0| seen over all steps.
    pub max_mass_error: f64,
    /// Smallest and largest phi seen over all steps.
    pub phi_range: (f64, f64),
}

impl Trajectory {
    /// An empty record for `grid` and initial volume fraction `phi0`.
    pub fn new(grid: Grid, phi0: f64) -> Self {
        Self {
            grid,
            phi0,
            interface: Vec::new(),
            snapshots: Vec::new(),
            delay_time: None,
            max_mass_error: 0.0,
            phi_range: (f64::INFINITY, f64::NEG_INFINITY),
        }
    }

    /// Time of the last recorded step [t_s].
    pub fn t_last(&self) -> f64 {
        self.interface.last().map_or(0.0, |&(t, _)| t)
    }

    /// The interface height at the last recorded step [H].
    pub fn h_last(&self) -> f64 {
        self.interface.last().map_or(1.0, |&(_, h)| h)
    }
}

impl Observer for Trajectory {
    fn on_step(&mut self, t: f64, phi: &[f64]) {
        let h = interface_height(&self.grid, phi, self.phi0);
        self.interface.push((t, h));
        let mut sum = 0.0;
        let (mut lo, mut hi) = self.phi_range;
        for &p in phi {
            sum += p;
            lo = lo.min(p);
            hi = hi.max(p);
        }
        self.phi_range = (lo, hi);
        let err = (sum / phi.len() as f64 - self.phi0).abs();
        self.max_mass_error = self.max_mass_error.max(err);
    }

    fn on_output(&mut self, t: f64, phi: &[f64], v: &[f64]) {
        self.snapshots.push(Snapshot {
            t,
            phi: phi.to_vec(),
            v: v.to_vec(),
        });
    }

    fn on_delay(&mut self, t: f64) {
        if self.delay_time.is_none() {
            self.delay_time = Some(t);
        }
    }
}
