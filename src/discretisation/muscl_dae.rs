//! The DAE of [`super::jacobian`] with MUSCL face values ([`super::transport`]): the same
//! interleaved unknowns and velocity rows, the volume-balance rows with the fluxes
//! J_i = v_i phi_face(i), and its analytic Jacobian.
//!
//! A face value depends on its upwind cell and that cell's two neighbours (the limited
//! difference), so J_i couples phi_(i-1), phi_i, phi_(i+1) when v_i < 0 and phi_(i-2), phi_(i-1),
//! phi_i otherwise; the row of phi_k reaches phi_(k-2)..phi_(k+2), i.e. two places further
//! than upwind in the interleaved order: half-bandwidths (4, 4) ([`BANDWIDTHS`]).

use super::grid::Grid;
use super::jacobian::{composed_residual, with_cell_rows, BandSink, DaeLayout};
use super::transport::{face_value, limited_differences, Limiter};
use super::volume_balance;
use crate::physics::Model;

/// Half-bandwidths (upper, lower) of the interleaved Jacobian with MUSCL fluxes.
pub const BANDWIDTHS: (usize, usize) = (4, 4);

/// The face value through interior face i for velocity `vi` and its derivatives with respect
/// to the three cells of its stencil: returns (value, first cell, [d/dphi_first, +1, +2]).
///
/// With a the backward and b the forward difference of the upwind cell c and L = L(a, b):
/// v_i < 0, c = i: f = phi_c - L/2, df/dphi_(c-1) = L_a/2, df/dphi_c = 1 - (L_a - L_b)/2,
/// df/dphi_(c+1) = -L_b/2; v_i >= 0, c = i - 1: f = phi_c + L/2 with the signs of the L terms
/// reversed. A wall cell has L = 0 (no neighbour on one side).
#[inline]
pub fn face_stencil(limiter: Limiter, phi: &[f64], vi: f64, i: usize) -> (f64, usize, [f64; 3]) {
    let n = phi.len();
    let (c, sign) = if vi < 0.0 { (i, -0.5) } else { (i - 1, 0.5) };
    // Below the floor the cell carries nothing (volume_balance::carries); the derivatives are
    // those of the value it would carry, as in the upwind Jacobian.
    let carried = |value: f64| {
        if volume_balance::carries(phi[c]) {
            value
        } else {
            0.0
        }
    };
    if c == 0 || c + 1 >= n {
        return (
            carried(phi[c]),
            c.saturating_sub(1),
            stencil_of_wall_cell(c),
        );
    }
    let (a, b) = (phi[c] - phi[c - 1], phi[c + 1] - phi[c]);
    let (l, la, lb) = limiter.limit_with_derivatives(a, b);
    (
        carried(phi[c] + sign * l),
        c - 1,
        [-sign * la, 1.0 + sign * (la - lb), sign * lb],
    )
}

/// The derivative pattern of a wall cell's face value (= its average): 1 in the cell itself,
/// placed relative to the first cell of the stencil that [`face_stencil`] returns.
fn stencil_of_wall_cell(c: usize) -> [f64; 3] {
    if c == 0 {
        [1.0, 0.0, 0.0]
    } else {
        [0.0, 1.0, 0.0]
    }
}

/// Writes the DAE residual with MUSCL fluxes; `phi`, `v`, `delta` (N, N+1, N) are scratch.
#[allow(clippy::too_many_arguments)]
pub fn residual(
    model: &Model,
    grid: &Grid,
    limiter: Limiter,
    y: &[f64],
    yp: &[f64],
    r: &mut [f64],
    phi: &mut [f64],
    v: &mut [f64],
    delta: &mut [f64],
) {
    let layout = DaeLayout::new(grid.cells);
    layout.gather_phi(y, phi);
    layout.gather_v(y, v);
    limited_differences(limiter, phi, delta);
    let delta = &*delta;
    composed_residual(model, grid, phi, v, yp, r, |phi, v, i| {
        v[i] * face_value(phi, delta, v[i], i)
    });
}

/// Writes dF/dy + cj dF/dy' of [`residual`] into `jac`; `phi` and `v` are scratch.
///
/// The flux J_i = v_i f_i gives dJ_i/dv_i = f_i and dJ_i/dphi_j = v_i df_i/dphi_j
/// ([`face_stencil`]); row k collects +dJ_(k+1)/dz and -dJ_k/dz over phi_(k-2)..phi_(k+2).
/// The upwind side of each face is the side where v_i lies, as in the upwind Jacobian.
#[allow(clippy::too_many_arguments)]
pub fn jacobian(
    model: &Model,
    grid: &Grid,
    limiter: Limiter,
    y: &[f64],
    cj: f64,
    jac: &mut impl BandSink,
    phi: &mut [f64],
    v: &mut [f64],
) {
    let n = grid.cells;
    with_cell_rows(
        model,
        grid,
        y,
        jac,
        phi,
        v,
        |jac, layout, k, phi, v, inv_dz| {
            let row = layout.phi(k);
            // d(row)/dphi_(k-2+m), m = 0..5.
            let mut cells = [0.0f64; 5];
            cells[2] = cj;
            let mut add = |first: usize, d: [f64; 3], scale: f64| {
                for (m, dm) in d.iter().enumerate() {
                    let j = first + m; // cell index
                    let slot = j as isize - k as isize + 2;
                    if *dm != 0.0 {
                        cells[slot as usize] += scale * dm;
                    }
                }
            };
            if k + 1 < n {
                let i = k + 1;
                let (f, first, d) = face_stencil(limiter, phi, v[i], i);
                jac.set(row, layout.v(i), f * inv_dz);
                add(first, d, v[i] * inv_dz);
            }
            if k >= 1 {
                let i = k;
                let (f, first, d) = face_stencil(limiter, phi, v[i], i);
                jac.set(row, layout.v(i), -f * inv_dz);
                add(first, d, -v[i] * inv_dz);
            }
            for (slot, &value) in cells.iter().enumerate() {
                let j = k as isize + slot as isize - 2;
                if j >= 0 && (j as usize) < n && (value != 0.0 || slot == 2) {
                    jac.set(row, layout.phi(j as usize), value);
                }
            }
        },
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn face_stencil_matches_the_face_value_and_its_difference_quotients() {
        let phi = [0.61, 0.55, 0.4, 0.38, 0.1, 0.02, 0.011, 0.003];
        let n = phi.len();
        for limiter in Limiter::ALL {
            for i in 1..n {
                for vi in [-0.4, 0.3] {
                    let mut delta = vec![0.0; n];
                    limited_differences(limiter, &phi, &mut delta);
                    let (f, first, d) = face_stencil(limiter, &phi, vi, i);
                    assert_eq!(f, face_value(&phi, &delta, vi, i), "{limiter:?} {i} {vi}");
                    for (m, dm) in d.iter().enumerate() {
                        let j = first + m;
                        if j >= n {
                            assert_eq!(*dm, 0.0);
                            continue;
                        }
                        let h = 1e-7;
                        let mut p = phi;
                        p[j] += h;
                        let (fp, _, _) = face_stencil(limiter, &p, vi, i);
                        p[j] -= 2.0 * h;
                        let (fm, _, _) = face_stencil(limiter, &p, vi, i);
                        let fd = (fp - fm) / (2.0 * h);
                        assert!(
                            (fd - dm).abs() < 1e-5,
                            "{limiter:?} face {i} v {vi} cell {j}"
                        );
                    }
                }
            }
        }
    }
}
