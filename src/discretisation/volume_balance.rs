//! Volume balance d(phi)/dt = -d(phi v_c)/dz (paper eq. volumebalance) by upwind finite volumes.
//!
//! Face fluxes J_i = v_i phi_up (upwind cell: above when v_i < 0, below otherwise), J = 0 on the
//! walls, and d(phi_k)/dt = -(J_{k+1} - J_k)/dz. The fluxes telescope, so the total colloid volume
//! changes only by round-off.

use super::grid::Grid;

/// Upwind flux through interior face i [v_s]; `phi` has N cells, `v` N+1 faces.
#[inline]
pub fn face_flux(phi: &[f64], v: &[f64], i: usize) -> f64 {
    let vi = v[i];
    if vi < 0.0 {
        vi * phi[i]
    } else {
        vi * phi[i - 1]
    }
}

/// The upwind phi of face i (the cell whose colloids the face carries).
#[inline]
pub fn upwind_cell(v: &[f64], i: usize) -> usize {
    if v[i] < 0.0 {
        i
    } else {
        i - 1
    }
}

/// Writes d(phi)/dt [1/t_s] for the face velocities `v`.
pub fn rate(grid: &Grid, phi: &[f64], v: &[f64], dphidt: &mut [f64]) {
    let n = grid.cells;
    let inv_dz = 1.0 / grid.dz;
    let mut below = 0.0; // J_0 = 0 on the bottom wall
    for (k, rate) in dphidt[..n].iter_mut().enumerate() {
        let above = if k + 1 < n {
            face_flux(phi, v, k + 1)
        } else {
            0.0
        };
        *rate = -(above - below) * inv_dz;
        below = above;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fluxes_telescope_and_empty_cells_gain_only_from_above() {
        let g = Grid::new(4);
        let phi = [0.5, 0.2, 0.0, 0.3];
        let v = [0.0, -0.1, -0.2, -0.4, 0.0];
        let mut r = [0.0; 4];
        rate(&g, &phi, &v, &mut r);
        let total: f64 = r.iter().sum();
        assert!(total.abs() < 1e-15);
        // Cell 2 is empty: it loses nothing through face 2 and gains 0.4*0.3 through face 3.
        assert!((r[2] - 0.4 * 0.3 * 4.0).abs() < 1e-15);
        // Cell 0 rests on the wall and only gains.
        assert!((r[0] - 0.1 * 0.2 * 4.0).abs() < 1e-15);
    }
}
