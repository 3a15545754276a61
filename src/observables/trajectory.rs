//! A trajectory as an integrator reports it (the integrators' `Observer` feeds it), and its
//! profiles as arrays for a library user.

use super::interface::interface_height;
use crate::discretisation::Grid;
use ndarray::{Array1, Array2};

/// The state at one output time.
#[derive(Clone, Debug, PartialEq)]
pub struct Snapshot {
    /// Time \[t_s\].
    pub t: f64,
    /// Cell volume fractions (N).
    pub phi: Vec<f64>,
    /// Face velocities (N+1) \[v_s\].
    pub v: Vec<f64>,
    /// The material cells themselves, on the material grid.
    pub material: Option<MaterialCells>,
}

/// The state of the material grid at an output time, as the integrator holds it.
#[derive(Clone, Debug, PartialEq)]
pub struct MaterialCells {
    /// Faces z_0 = 0, ..., z_N = 1 \[H\] (N + 1).
    pub faces: Vec<f64>,
    /// phi of each material cell (N).
    pub phi: Vec<f64>,
    /// The interface height measured on the material cells \[H\].
    pub h: f64,
}

impl Snapshot {
    /// The interface height of this state \[H\]: the one the material grid measured on its own
    /// cells, else the fixed grid's convention on the cell averages ([`interface_height`]).
    pub fn interface_height(&self, phi0: f64) -> f64 {
        match &self.material {
            Some(m) => m.h,
            None => interface_height(&Grid::new(self.phi.len()), &self.phi, phi0),
        }
    }
}

/// Everything a run produced: the interface after every step, the snapshots, the delay time.
#[derive(Clone, Debug)]
pub struct Trajectory {
    grid: Grid,
    phi0: f64,
    /// (t \[t_s\], h \[H\]) after every accepted step.
    pub interface: Vec<(f64, f64)>,
    /// States at the output times.
    pub snapshots: Vec<Snapshot>,
    /// Delay time from the integrator's event location \[t_s\].
    pub delay_time: Option<f64>,
    /// Largest |mean(phi) - phi0| / phi0 seen over all steps (relative to the initial mass).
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

    /// Time of the last recorded step \[t_s\].
    pub fn t_last(&self) -> f64 {
        self.interface.last().map_or(0.0, |&(t, _)| t)
    }

    /// The interface height at the last recorded step \[H\].
    pub fn h_last(&self) -> f64 {
        self.interface.last().map_or(1.0, |&(_, h)| h)
    }

    /// The output times \[t_s\], one per row of [`Self::profiles`].
    pub fn output_times(&self) -> Array1<f64> {
        self.snapshots.iter().map(|s| s.t).collect()
    }

    /// The cell centres z_k = (k + 1/2) dz \[H\], one per column of [`Self::profiles`].
    pub fn cell_centres(&self) -> Array1<f64> {
        (0..self.grid.cells).map(|k| self.grid.centre(k)).collect()
    }

    /// The faces z_i = i dz \[H\], one per column of [`Self::velocities`].
    pub fn faces(&self) -> Array1<f64> {
        (0..self.grid.faces()).map(|i| self.grid.face(i)).collect()
    }

    /// phi at the output times: rows are [`Self::output_times`], columns the cells.
    pub fn profiles(&self) -> Array2<f64> {
        self.stack(|s| &s.phi, self.grid.cells)
    }

    /// The face velocities at the output times \[v_s\]: rows the output times, columns the N + 1
    /// faces (zero on the walls).
    pub fn velocities(&self) -> Array2<f64> {
        self.stack(|s| &s.v, self.grid.faces())
    }

    fn stack(&self, field: impl Fn(&Snapshot) -> &Vec<f64>, width: usize) -> Array2<f64> {
        let mut a = Array2::zeros((self.snapshots.len(), width));
        for (mut row, s) in a.rows_mut().into_iter().zip(&self.snapshots) {
            row.assign(&ndarray::ArrayView1::from(field(s).as_slice()));
        }
        a
    }

    /// Records the state after the initial state or an accepted step at `t` \[t_s\]: the interface
    /// height, the mass error relative to the initial mass, the range of phi.
    pub fn record_step(&mut self, t: f64, phi: &[f64]) {
        let h = interface_height(&self.grid, phi, self.phi0);
        self.record_step_measured(t, phi, h);
    }

    /// Like [`Self::record_step`], with the interface height `h` \[H\] measured elsewhere (on the
    /// material grid, which resolves the front that the cell averages `phi` blur).
    pub fn record_step_measured(&mut self, t: f64, phi: &[f64], h: f64) {
        self.interface.push((t, h));
        let (sum, lo, hi) = sum_min_max(phi);
        self.phi_range = (self.phi_range.0.min(lo), self.phi_range.1.max(hi));
        let err = relative_mass_error(sum, phi.len(), self.phi0);
        self.max_mass_error = self.max_mass_error.max(err);
    }

    /// Records the state at an output time `t` \[t_s\] with its face velocities `v` \[v_s\].
    pub fn record_output(&mut self, t: f64, phi: &[f64], v: &[f64]) {
        self.snapshots.push(Snapshot {
            t,
            phi: phi.to_vec(),
            v: v.to_vec(),
            material: None,
        });
    }

    /// Attaches the material cells to the output recorded last.
    pub fn record_output_material(&mut self, cells: MaterialCells) {
        if let Some(s) = self.snapshots.last_mut() {
            s.material = Some(cells);
        }
    }

    /// Records the delay time (the first one reported) \[t_s\].
    pub fn record_delay(&mut self, t: f64) {
        if self.delay_time.is_none() {
            self.delay_time = Some(t);
        }
    }
}

/// The mass error of a state relative to the initial mass, |mean phi - phi0| / phi0: the one
/// definition of every mass error reported (the largest over a run and the final one), so that
/// the final error is never above the largest by the round-off of a different summation.
pub fn mass_error(phi: &[f64], phi0: f64) -> f64 {
    relative_mass_error(sum_min_max(phi).0, phi.len(), phi0)
}

fn relative_mass_error(sum: f64, cells: usize, phi0: f64) -> f64 {
    (sum / cells as f64 - phi0).abs() / phi0
}

/// The sum, smallest and largest value of `phi` in four interleaved running totals (independent
/// add chains, which a single running sum is not: this runs after every explicit step). The sum
/// differs from the sequential one by round-off only; NaN is skipped by min and max as before.
fn sum_min_max(phi: &[f64]) -> (f64, f64, f64) {
    let mut sum = [0.0; 4];
    let mut lo = [f64::INFINITY; 4];
    let mut hi = [f64::NEG_INFINITY; 4];
    let chunks = phi.chunks_exact(4);
    let tail = chunks.remainder();
    for c in chunks {
        for l in 0..4 {
            sum[l] += c[l];
            lo[l] = if c[l] < lo[l] { c[l] } else { lo[l] };
            hi[l] = if c[l] > hi[l] { c[l] } else { hi[l] };
        }
    }
    for (l, &p) in tail.iter().enumerate() {
        sum[l] += p;
        lo[l] = lo[l].min(p);
        hi[l] = hi[l].max(p);
    }
    (
        (sum[0] + sum[1]) + (sum[2] + sum[3]),
        lo.iter().fold(f64::INFINITY, |a, &b| a.min(b)),
        hi.iter().fold(f64::NEG_INFINITY, |a, &b| a.max(b)),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lane_sums_agree_with_the_sequential_sum() {
        let phi: Vec<f64> = (0..1003)
            .map(|k| 0.25 + 0.2 * (k as f64 * 0.7).sin())
            .collect();
        let (sum, lo, hi) = sum_min_max(&phi);
        let seq: f64 = phi.iter().sum();
        assert!((sum - seq).abs() <= 1e-12 * seq, "{sum} {seq}");
        assert_eq!(lo, phi.iter().copied().fold(f64::INFINITY, f64::min));
        assert_eq!(hi, phi.iter().copied().fold(f64::NEG_INFINITY, f64::max));
        assert_eq!(sum_min_max(&[0.5, 0.1]), (0.6, 0.1, 0.5));
    }

    #[test]
    fn profiles_are_output_time_by_cell_arrays() {
        let grid = Grid::new(4);
        let mut t = Trajectory::new(grid, 0.25);
        t.record_output(0.0, &[0.25; 4], &[0.0, -0.1, -0.2, -0.1, 0.0]);
        t.record_output(1.5, &[0.5, 0.3, 0.2, 0.0], &[0.0, -0.3, -0.2, -0.1, 0.0]);
        let p = t.profiles();
        assert_eq!(p.shape(), &[2, 4]);
        assert_eq!(p[[1, 0]], 0.5);
        assert_eq!(t.velocities().shape(), &[2, 5]);
        assert_eq!(t.velocities()[[1, 1]], -0.3);
        assert_eq!(t.output_times().to_vec(), vec![0.0, 1.5]);
        assert_eq!(t.cell_centres().to_vec(), vec![0.125, 0.375, 0.625, 0.875]);
        assert_eq!(t.faces()[4], 1.0);
    }
}
