//! The semi-discrete sample column: state -> face velocities -> d(phi)/dt.

use super::grid::Grid;
use super::state::{check_state, StateError};
use super::transport::{self, Transport};
use super::velocity::VelocitySolver;
use super::volume_balance;
use crate::physics::{DelayConvention, Model};

/// The discretised model of one case, with the workspace that keeps evaluations allocation-free.
#[derive(Clone, Debug)]
pub struct Column {
    /// The model in natural units.
    pub model: Model,
    /// The grid.
    pub grid: Grid,
    solver: VelocitySolver,
    velocity: Vec<f64>,
    /// Face fluxes of the last evaluation (N+1) [v_s].
    flux: Vec<f64>,
    /// How the fluxes' face values are formed.
    transport: Transport,
    /// Limited differences of the MUSCL reconstruction (N; unused for upwind).
    delta: Vec<f64>,
    /// Admit small negative trial values (treated as 0 in the closures), as Newton iterates of
    /// the implicit solvers produce; the explicit solver keeps this off.
    pub tolerate_negative: bool,
}

impl Column {
    /// The column of `model` on `cells` cells with the paper's upwind transport.
    pub fn new(model: Model, cells: usize) -> Self {
        Self::with_transport(model, cells, Transport::Upwind)
    }

    /// The column of `model` on `cells` cells with the given transport.
    pub fn with_transport(model: Model, cells: usize, transport: Transport) -> Self {
        let grid = Grid::new(cells);
        Self {
            model,
            grid,
            solver: VelocitySolver::new(&grid),
            velocity: vec![0.0; grid.faces()],
            flux: vec![0.0; grid.faces()],
            transport,
            delta: vec![0.0; cells],
            tolerate_negative: false,
        }
    }

    /// How the fluxes' face values are formed.
    pub fn transport(&self) -> Transport {
        self.transport
    }

    /// The initial condition: uniform phi0, no perturbation (docs/model.md).
    pub fn initial_state(&self) -> Vec<f64> {
        vec![self.model.phi0; self.grid.cells]
    }

    /// Solves the velocity problem for `phi`; returns the N+1 face velocities \[v_s\].
    pub fn velocity(&mut self, phi: &[f64]) -> Result<&[f64], StateError> {
        check_state(phi, self.model.phi_m, self.tolerate_negative)?;
        self.solver
            .solve(&self.model, &self.grid, phi, &mut self.velocity);
        match self.velocity_fault(phi) {
            Some(e) => Err(e),
            None => Ok(&self.velocity),
        }
    }

    /// The first face whose velocity from the last solve (at `phi`) is not finite, named with
    /// its cells and coefficients; None when every velocity is finite (one pass that
    /// vectorises). The solver's own guards keep it finite for every input that
    /// `physics::scales::check_scales` admits; this names the culprit if that ever fails,
    /// instead of the NaN phi it would leave one step later.
    pub fn velocity_fault(&self, phi: &[f64]) -> Option<StateError> {
        let v = &self.velocity;
        if v.iter().fold(true, |ok, x| ok & x.is_finite()) {
            return None;
        }
        let face = v.iter().position(|x| !x.is_finite())?;
        let n = phi.len();
        let (below, above) = (phi[face.saturating_sub(1)], phi[face.min(n - 1)]);
        let c = if (1..n).contains(&face) {
            super::velocity::face_coefficients(&self.model, phi, face)
        } else {
            super::velocity::FaceCoefficients::default()
        };
        Some(StateError::VelocityNotFinite {
            face,
            v: v[face],
            below,
            above,
            coupling: c.upper / (self.grid.dz * self.grid.dz),
            gravity: c.gravity,
        })
    }

    /// The face velocities of the last evaluation.
    pub fn last_velocity(&self) -> &[f64] {
        &self.velocity
    }

    /// The couplings (C-/dz^2, C+/dz^2 per face, N + 1 slots) of the last velocity solve: the c
    /// of the explicit step bound ([`super::stability::rate_bound`]).
    pub fn last_couplings(&self) -> (&[f64], &[f64]) {
        let c = self.solver.coefficients();
        (c.lower(), c.upper())
    }

    /// d(phi)/dt [1/t_s] of the reduced ODE; also leaves the face velocities in
    /// [`Self::last_velocity`].
    pub fn rate(&mut self, phi: &[f64], dphidt: &mut [f64]) -> Result<(), StateError> {
        self.rate_and_carrying_speed(phi, dphidt).map(|_| ())
    }

    /// [`Self::rate`], also returning the speed that limits a positive explicit step \[v_s\]: for
    /// upwind [`Self::max_carrying_speed`] at `phi`, for MUSCL the largest outflow per unit
    /// content of a cell ([`transport::muscl_fluxes`]); dz / speed keeps a forward-Euler
    /// stage >= 0.
    pub fn rate_and_carrying_speed(
        &mut self,
        phi: &[f64],
        dphidt: &mut [f64],
    ) -> Result<f64, StateError> {
        check_state(phi, self.model.phi_m, self.tolerate_negative)?;
        self.solver
            .solve(&self.model, &self.grid, phi, &mut self.velocity);
        let speed = self.fluxes_of_velocity(phi);
        volume_balance::rate_from_fluxes(&self.grid, &self.flux, dphidt);
        match self.velocity_fault(phi) {
            Some(e) => Err(e),
            None => Ok(speed),
        }
    }

    /// [`Self::rate_and_carrying_speed`] for a state the caller has already checked (every cell
    /// finite and in [0, phi_m), as [`check_state`] without negatives admits): the explicit
    /// solver checks each new state in its update pass. The velocities are solved for below
    /// the highest carrying cell only ([`VelocitySolver::solve_below_top`]: the same to
    /// rounding); the implicit solvers' rates ([`Self::rate`]) solve the whole column, so
    /// that their step sequences are those of the whole-column solve, bit for bit.
    pub fn rate_of_admissible(&mut self, phi: &[f64], dphidt: &mut [f64]) -> f64 {
        self.solver
            .solve_below_top(&self.model, &self.grid, phi, &mut self.velocity);
        let speed = self.fluxes_of_velocity(phi);
        volume_balance::rate_from_fluxes(&self.grid, &self.flux, dphidt);
        speed
    }

    /// The face fluxes \[v_s\] for `phi` (checked) with the velocities it implies.
    pub fn fluxes(&mut self, phi: &[f64]) -> Result<&[f64], StateError> {
        self.velocity(phi)?;
        self.fluxes_of_velocity(phi);
        Ok(&self.flux)
    }

    /// Fills `self.flux` from `phi` and the last velocities; returns the carrying speed of
    /// [`Self::rate_and_carrying_speed`].
    fn fluxes_of_velocity(&mut self, phi: &[f64]) -> f64 {
        match self.transport {
            Transport::Upwind => volume_balance::fluxes(phi, &self.velocity, &mut self.flux),
            Transport::Muscl(limiter) => transport::muscl_fluxes(
                limiter,
                phi,
                &self.velocity,
                &mut self.delta,
                &mut self.flux,
            ),
            Transport::Weno5 => transport::weno5_fluxes(
                phi,
                &self.velocity,
                &mut self.flux,
                transport::WENO5_BED_FRACTION * self.model.phi_m,
            ),
        }
    }

    /// Root function of the delay event, positive before T_d: [`delay_indicator`] in this
    /// model's convention.
    #[inline]
    pub fn delay_indicator(&self, phi: &[f64]) -> f64 {
        delay_indicator(self.model.delay_convention, phi, self.model.phi0)
    }

    /// Mean volume fraction (total colloid volume per unit area, in H).
    pub fn mean_phi(&self, phi: &[f64]) -> f64 {
        phi.iter().sum::<f64>() / phi.len() as f64
    }

    /// The largest speed of a face that actually carries colloids (its upwind cell is not empty)
    /// \[v_s\], from the velocities of the last evaluation at `phi`: the speed that limits a stable,
    /// positive explicit step (an empty cell's outflow face carries nothing).
    pub fn max_carrying_speed(&self, phi: &[f64]) -> f64 {
        let v = &self.velocity;
        (1..self.grid.cells)
            .filter(|&i| phi[volume_balance::upwind_cell(v, i)] >= volume_balance::PHI_CARRIED)
            .map(|i| v[i].abs())
            .fold(0.0, f64::max)
    }
}

/// Root function of the delay event, positive before T_d: (phi at the lid in `convention`) -
/// phi0/2 (docs/model.md, "Observables"), the same for every transport.
///
/// `TopCell`: the top cell's average, the paper's reading ("the top cell's phi equals phi0/2");
/// `Wall`: the linear extrapolation of the two top cell averages to the wall,
/// phi_top + (phi_top - phi_below)/2. Both make T_d first order in dz, to the same limit.
#[inline]
pub fn delay_indicator(convention: DelayConvention, phi: &[f64], phi0: f64) -> f64 {
    let n = phi.len();
    let top = phi[n - 1];
    let wall = match convention {
        DelayConvention::TopCell => top,
        DelayConvention::Wall => top + 0.5 * (top - phi[n - 2]),
    };
    wall - 0.5 * phi0
}
