//! The conservative banded difference-quotient Jacobian of CVODE's reduced ODE.

use super::column::Column;
use super::jacobian::BandSink;
use super::state::StateError;

/// A banded difference-quotient approximation of the reduced ODE's Jacobian df/dphi
/// (f = d(phi)/dt of [`Column::rate`]) that keeps the exact zero column sums of the true
/// Jacobian, i.e. conservation of colloid volume by every Newton correction.
///
/// Why: f_k = -(J_{k+1} - J_k)/dz, so every column of df/dphi sums to zero and a Newton matrix
/// I - gamma J with that property conserves sum(phi) exactly in every iteration. The true
/// Jacobian is dense (the velocity solve couples all cells over the screening length), and
/// truncating it to a band, as SUNDIALS' band difference quotients do, breaks the column sums,
/// so sum(phi) then drifts by the Newton tolerance (measured 4e-8 at rtol 1e-6). Here the
/// face fluxes J_i are differenced instead, truncated to faces i with -b <= i - j <= b + 1 of the
/// perturbed cell j (`flux_halfwidth` b), and then divided exactly as f is: the truncation
/// stays in the flux, the divergence telescopes. Costs 2b + 2 velocity solves per Jacobian
/// (cells j = g mod (2b + 2) perturbed together, whose face windows do not overlap); the band
/// of df/dphi has half-bandwidths b + 1.
#[derive(Clone, Debug)]
pub struct ConservativeBandDq {
    flux_halfwidth: usize,
    perturbed: Vec<f64>,
    base_flux: Vec<f64>,
    flux: Vec<f64>,
    /// dJ_i/dphi_j stored per cell j for faces i = j - b ..= j + b + 1.
    flux_jacobian: Vec<f64>,
    increments: Vec<f64>,
}

impl ConservativeBandDq {
    /// Workspace for `cells` cells and flux half-width `flux_halfwidth`.
    pub fn new(cells: usize, flux_halfwidth: usize) -> Self {
        let w = 2 * flux_halfwidth + 2;
        Self {
            flux_halfwidth,
            perturbed: vec![0.0; cells],
            base_flux: vec![0.0; cells + 1],
            flux: vec![0.0; cells + 1],
            flux_jacobian: vec![0.0; cells * w],
            increments: vec![0.0; cells],
        }
    }

    /// Half-bandwidths (upper, lower) of the assembled df/dphi.
    pub fn bandwidths(flux_halfwidth: usize) -> (usize, usize) {
        (flux_halfwidth + 1, flux_halfwidth + 1)
    }

    fn fluxes(column: &mut Column, phi: &[f64], out: &mut [f64]) -> Result<(), StateError> {
        out.copy_from_slice(column.fluxes(phi)?);
        Ok(())
    }

    /// Assembles the approximation of df/dphi at `phi` into `jac` (which must be zeroed and hold
    /// the half-bandwidths of [`Self::bandwidths`]).
    pub fn assemble(
        &mut self,
        column: &mut Column,
        phi: &[f64],
        jac: &mut impl BandSink,
    ) -> Result<(), StateError> {
        let n = phi.len();
        let b = self.flux_halfwidth as isize;
        let w = 2 * self.flux_halfwidth + 2;
        let phi_m = column.model.phi_m;
        // Increment as SUNDIALS' difference quotients: sqrt(eps) relative, with a floor for empty
        // cells, and taken downwards where upwards would reach phi_m.
        let srur = f64::EPSILON.sqrt();
        for (d, &p) in self.increments.iter_mut().zip(phi) {
            let mut h = srur * p.abs().max(1e-3);
            if p + h >= phi_m {
                h = -h;
            }
            *d = h;
        }
        Self::fluxes(column, phi, &mut self.base_flux)?;
        self.flux_jacobian.fill(0.0);
        for g in 0..w.min(n) {
            self.perturbed.copy_from_slice(phi);
            for j in (g..n).step_by(w) {
                self.perturbed[j] += self.increments[j];
            }
            Self::fluxes(column, &self.perturbed, &mut self.flux)?;
            for j in (g..n).step_by(w) {
                for (slot, off) in (-b..=b + 1).enumerate() {
                    let i = j as isize + off;
                    if i >= 1 && i < n as isize {
                        let i = i as usize;
                        self.flux_jacobian[j * w + slot] =
                            (self.flux[i] - self.base_flux[i]) / self.increments[j];
                    }
                }
            }
        }
        // df_k/dphi_j = -(dJ_{k+1}/dphi_j - dJ_k/dphi_j)/dz.
        let inv_dz = 1.0 / column.grid.dz;
        let dj = |j: usize, i: isize| -> f64 {
            let off = i - j as isize;
            if (-b..=b + 1).contains(&off) && i >= 1 && i < n as isize {
                self.flux_jacobian[j * w + (off + b) as usize]
            } else {
                0.0
            }
        };
        for j in 0..n {
            let lo = (j as isize - b - 1).max(0);
            let hi = (j as isize + b + 1).min(n as isize - 1);
            for k in lo..=hi {
                let value = -(dj(j, k + 1) - dj(j, k)) * inv_dz;
                jac.set(k as usize, j, value);
            }
        }
        Ok(())
    }
}
