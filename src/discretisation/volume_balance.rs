//! Volume balance d(phi)/dt = -d(phi v_c)/dz (paper eq. volumebalance) by upwind finite volumes.
//!
//! Face fluxes J_i = v_i phi_up (upwind cell: above when v_i < 0, below otherwise), J = 0 on the
//! walls, and d(phi_k)/dt = -(J_{k+1} - J_k)/dz. The fluxes telescope, so the total colloid volume
//! changes only by round-off.

use super::grid::Grid;
use multiversion::multiversion;

/// Cells below this volume fraction (2^-300, about 4.9e-91) carry nothing through their faces,
/// as they couple nothing in the velocity solve (`velocity.rs`, the same floor).
///
/// Why: a cell above the falling interface drains at |v|/dz ~ 1e3 per t_s and would decay
/// through the subnormal numbers within about 0.7 t_s; every operation on a subnormal takes a
/// microcode assist (~100 cycles), in our code and in SUNDIALS' vector arithmetic alike. With
/// this floor the state stops decaying near 1e-91 instead, 80 decades below every tolerance,
/// and no solver sees a subnormal (this replaced flushing them to zero in the FP environment,
/// which is undefined behaviour under compiled Rust). A negative value (an implicit solver's
/// undershoot within its tolerance) keeps its flux, so that it relaxes back towards zero at
/// the same rate (measured: freezing negative values left CVODE undershoots of -1e-8 where they
/// relax to -9e-14), until it too is within the floor. The fluxes still telescope: mass is
/// conserved to round-off.
pub const PHI_CARRIED: f64 = 4.909093465297727e-91;

/// The volume fraction a face carries from its upwind cell value `phi_up` [-]: `phi_up`, or 0
/// where |phi_up| < [`PHI_CARRIED`].
#[inline(always)]
pub fn carried(phi_up: f64) -> f64 {
    pick(phi_up.abs() >= PHI_CARRIED, phi_up, 0.0)
}

/// The volume fraction as the couplings see it [-]: max(phi, 0), and 0 below [`PHI_CARRIED`]
/// (the velocity solve drops such cells too, `velocity.rs`), so that no closure is evaluated on
/// the decaying tail of an emptied cell, where its powers of phi would be subnormal.
#[inline]
pub fn present(phi: f64) -> f64 {
    if phi >= PHI_CARRIED {
        phi
    } else {
        0.0
    }
}

/// Whether a cell of value `phi` carries colloids through its faces ([`carried`]).
///
/// The Jacobians differentiate the flux as if it always did (d J/d phi_up = v): the floor only
/// acts 80 decades below every tolerance, and at an empty cell the upward one-sided derivative
/// is the one Newton needs.
#[inline]
pub fn carries(phi: f64) -> bool {
    phi.abs() >= PHI_CARRIED
}

/// The number of cells up to the highest one that [`carries`] (0 if none does): the cells
/// above are empty, so no face above the next one carries anything. One comparison per empty
/// cell, from the top down.
#[inline]
pub fn carrying_extent(phi: &[f64]) -> usize {
    phi.iter().rposition(|&p| carries(p)).map_or(0, |k| k + 1)
}

/// Upwind flux through interior face i \[v_s\]; `phi` has N cells, `v` N+1 faces.
#[inline]
pub fn face_flux(phi: &[f64], v: &[f64], i: usize) -> f64 {
    v[i] * carried(phi[upwind_cell(v, i)])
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

/// The upwind fluxes J_i (length N+1, zero on the walls) \[v_s\] for the face velocities `v`, and
/// the largest speed |v_i| of a face that carries colloids (its upwind cell is not below
/// [`PHI_CARRIED`]) \[v_s\]:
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
        let up = carried(pick(v[i] < 0.0, above[i], below[i]));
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
    fn cells_below_the_floor_carry_nothing_and_mass_still_telescopes() {
        let g = Grid::new(5);
        // A draining tail at and below 2^-300, a negative undershoot, and a normal cell.
        let phi = [0.3, 1e-90, 4e-91, -1e-95, 0.2];
        let v = [0.0, -0.5, -0.5, -0.5, -0.5, 0.0];
        let mut flux = [0.0; 6];
        let speed = fluxes(&phi, &v, &mut flux);
        assert_eq!(flux[1], -0.5 * 1e-90); // above the floor: carried
        assert_eq!(flux[2], 0.0); // 4e-91 < 2^-300
        assert_eq!(flux[3], 0.0); // a negative value within the floor carries nothing
        assert_eq!(
            carried(-1e-12),
            -1e-12,
            "an undershoot keeps its flux and relaxes to 0"
        );
        assert_eq!(flux[4], -0.5 * 0.2);
        assert_eq!(speed, 0.5);
        let mut r = [0.0; 5];
        rate_from_fluxes(&g, &flux, &mut r);
        assert_eq!(
            r[2], 0.0,
            "a cell below the floor neither drains nor fills from below"
        );
        let total: f64 = r.iter().sum();
        assert!(total.abs() < 1e-15);
        assert_eq!(PHI_CARRIED, 2f64.powi(-300));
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
