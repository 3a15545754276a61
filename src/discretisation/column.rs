//! The semi-discrete sample column: state -> face velocities -> d(phi)/dt.

use super::grid::Grid;
use super::state::{check_state, StateError};
use super::velocity::VelocitySolver;
use super::volume_balance;
use crate::physics::Model;

/// The discretised model of one case, with the workspace that keeps evaluations allocation-free.
#[derive(Clone, Debug)]
pub struct Column {
    /// The model in natural units.
    pub model: Model,
    /// The grid.
    pub grid: Grid,
    solver: VelocitySolver,
    velocity: Vec<f64>,
    /// Upwind face fluxes of the last evaluation (N+1) [v_s].
    flux: Vec<f64>,
    /// Admit small negative trial values (treated as 0 in the closures), as Newton iterates of
    /// the implicit solvers produce; the explicit solver keeps this off.
    pub tolerate_negative: bool,
}

impl Column {
    /// The column of `model` on `cells` cells.
    pub fn new(model: Model, cells: usize) -> Self {
        let grid = Grid::new(cells);
        Self {
            model,
            grid,
            solver: VelocitySolver::new(&grid),
            velocity: vec![0.0; grid.faces()],
            flux: vec![0.0; grid.faces()],
            tolerate_negative: false,
        }
    }

    /// The initial condition: uniform phi0, no perturbation (MODEL.md).
    pub fn initial_state(&self) -> Vec<f64> {
        vec![self.model.phi0; self.grid.cells]
    }

    /// Solves the velocity problem for `phi`; returns the N+1 face velocities [v_s].
    pub fn velocity(&mut self, phi: &[f64]) -> Result<&[f64], StateError> {
        check_state(phi, self.model.phi_m, self.tolerate_negative)?;
        self.solver
            .solve(&self.model, &self.grid, phi, &mut self.velocity);
        Ok(&self.velocity)
    }

    /// The face velocities of the last evaluation.
    pub fn last_velocity(&self) -> &[f64] {
        &self.velocity
    }

    /// d(phi)/dt [1/t_s] of the reduced ODE; also leaves the face velocities in
    /// [`Self::last_velocity`].
    pub fn rate(&mut self, phi: &[f64], dphidt: &mut [f64]) -> Result<(), StateError> {
        self.rate_and_carrying_speed(phi, dphidt).map(|_| ())
    }

    /// [`Self::rate`], also returning [`Self::max_carrying_speed`] at `phi` (one pass less).
    pub fn rate_and_carrying_speed(
        &mut self,
        phi: &[f64],
        dphidt: &mut [f64],
    ) -> Result<f64, StateError> {
        check_state(phi, self.model.phi_m, self.tolerate_negative)?;
        Ok(self.rate_of_admissible(phi, dphidt))
    }

    /// [`Self::rate_and_carrying_speed`] for a state the caller has already checked (every cell
    /// finite and in [0, phi_m), as [`check_state`] without negatives admits): the explicit
    /// solver checks each new state in its update pass.
    pub fn rate_of_admissible(&mut self, phi: &[f64], dphidt: &mut [f64]) -> f64 {
        self.solver
            .solve(&self.model, &self.grid, phi, &mut self.velocity);
        let speed = volume_balance::fluxes(phi, &self.velocity, &mut self.flux);
        volume_balance::rate_from_fluxes(&self.grid, &self.flux, dphidt);
        speed
    }

    /// Root function of the delay event: phi_top - phi0/2, positive before T_d (MODEL.md,
    /// "Observables": T_d is the first time the top cell's phi equals phi0/2).
    #[inline]
    pub fn delay_indicator(&self, phi: &[f64]) -> f64 {
        phi[self.grid.cells - 1] - 0.5 * self.model.phi0
    }

    /// Mean volume fraction (total colloid volume per unit area, in H).
    pub fn mean_phi(&self, phi: &[f64]) -> f64 {
        phi.iter().sum::<f64>() / phi.len() as f64
    }

    /// The largest speed of a face that actually carries colloids (its upwind cell is not empty)
    /// [v_s], from the velocities of the last evaluation at `phi`: the speed that limits a stable,
    /// positive explicit step (an empty cell's outflow face carries nothing).
    pub fn max_carrying_speed(&self, phi: &[f64]) -> f64 {
        let v = &self.velocity;
        (1..self.grid.cells)
            .filter(|&i| phi[volume_balance::upwind_cell(v, i)] > 0.0)
            .map(|i| v[i].abs())
            .fold(0.0, f64::max)
    }
}
