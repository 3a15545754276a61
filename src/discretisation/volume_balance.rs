//! Volume balance d(phi)/dt = -d(phi v_c)/dz (paper eq. volumebalance) by upwind finite volumes.
//!
//! Face fluxes J_i = v_i phi_up (upwind cell: above when v_i < 0, below otherwise), J = 0 on the
//! walls, and d(phi_k)/dt = -(J_{k+1} - J_k)/dz. The fluxes telescope, so the total colloid volume
//! changes only by round-off.

use super::grid::Grid;
use multiversion::multiversion;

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

/// The upwind fluxes J_i (length N+1, zero on the walls) [v_s] for the face velocities `v`, and
/// the largest speed |v_i| of a face that carries colloids (its upwind cell is not empty) [v_s]:
/// the speed that limits a stable, positive explicit step.
///
/// Same values as [`face_flux`] and [`upwind_cell`]; the fluxes written branch-free (`pick`)
/// so that they vectorise; compiled for AVX2 as well, chosen at run time (bit for bit the same).
#[multiversion(targets("x86_64+avx2"))]
pub fn fluxes(phi: &[f64], v: &[f64], flux: &mut [f64]) -> f64 {
    let n = phi.len();
    assert!(v.len() == n + 1 && flux.len() == n + 1);
    flux[0] = 0.0;
    flux[n] = 0.0;
    let m = n.saturating_sub(1); // interior faces 1..=n-1, between cells i-1 and i
    let (below, above) = (&phi[..m], &phi[1..=m]);
    let (v, flux) = (&v[1..=m], &mut flux[1..=m]);
    // The largest speed as the largest bit pattern (as i64: non-negative floats order like
    // their bits, and AVX2 compares signed 64-bit integers), so that the reduction vectorises.
    let mut speed = 0i64;
    for i in 0..m {
        let up = pick(v[i] < 0.0, above[i], below[i]);
        flux[i] = v[i] * up;
        speed = speed.max(pick(up > 0.0, v[i].abs(), 0.0).to_bits() as i64);
    }
    f64::from_bits(speed as u64)
}

/// Writes d(phi)/dt = -(J_(k+1) - J_k)/dz [1/t_s] from the N+1 fluxes of [`fluxes`]; the same
/// values as [`rate`]. Multiversioned like [`fluxes`].
#[multiversion(targets("x86_64+avx2"))]
pub fn rate_from_fluxes(grid: &Grid, flux: &[f64], dphidt: &mut [f64]) {
    let n = grid.cells;
    let inv_dz = 1.0 / grid.dz;
    let (low, high, dphidt) = (&flux[..n], &flux[1..=n], &mut dphidt[..n]);
    for k in 0..n {
        dphidt[k] = (low[k] - high[k]) * inv_dz;
    }
}

/// `if c { x } else { y }` on the bits: LLVM turns a plain select between two loaded values into
/// a select of addresses (one load, which does not vectorise).
#[inline(always)]
fn pick(c: bool, x: f64, y: f64) -> f64 {
    let mask = 0u64.wrapping_sub(u64::from(c));
    f64::from_bits((x.to_bits() & mask) | (y.to_bits() & !mask))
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

    #[test]
    fn fused_fluxes_equal_the_face_by_face_form() {
        let g = Grid::new(6);
        let phi = [0.5, 0.2, 0.0, 0.0, 0.3, 1e-3];
        let v = [0.0, -0.1, 0.2, -0.7, -0.4, -0.9, 0.0];
        let mut flux = [1.0; 7];
        let speed = fluxes(&phi, &v, &mut flux);
        // Face 3 (|v| = 0.7) has an empty upwind cell; face 5 carries cell 5.
        assert_eq!(speed, 0.9);
        let mut fused = [0.0; 6];
        rate_from_fluxes(&g, &flux, &mut fused);
        let mut direct = [0.0; 6];
        rate(&g, &phi, &v, &mut direct);
        assert_eq!(fused, direct);
        assert_eq!((flux[0], flux[6]), (0.0, 0.0));
        for (i, &j) in flux.iter().enumerate().take(6).skip(1) {
            assert_eq!(j, face_flux(&phi, &v, i));
        }
    }
}
