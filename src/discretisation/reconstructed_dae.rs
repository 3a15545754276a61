//! The DAE of [`super::jacobian`] with reconstructed face values ([`super::transport`]: MUSCL
//! and WENO5): the same interleaved unknowns and velocity rows, the volume-balance rows with the
//! fluxes J_i = v_i phi_face(i), and its analytic Jacobian. [`residual`], [`jacobian()`] and
//! [`bandwidths`] take any [`Transport`] (upwind goes to [`super::jacobian`]), so IDA and the
//! sensitivity tangent dispatch in one place.
//!
//! A MUSCL face value depends on its upwind cell and that cell's two neighbours (the limited
//! difference), so J_i couples phi_(i-1), phi_i, phi_(i+1) when v_i < 0 and phi_(i-2), phi_(i-1),
//! phi_i otherwise; the row of phi_k reaches phi_(k-2)..phi_(k+2), i.e. two places further
//! than upwind in the interleaved order: half-bandwidths (4, 4) ([`MUSCL_BANDWIDTHS`]). A WENO5
//! face value depends on five cells (c - 2..c + 2 about its upwind cell c), so the row of phi_k
//! reaches phi_(k-3)..phi_(k+3): half-bandwidths (6, 6) ([`WENO5_BANDWIDTHS`]).

use super::grid::Grid;
use super::jacobian::{self, composed_residual, with_cell_rows, BandSink, DaeLayout, FaceRecord};
use super::transport::{
    carries_itself, face_value, limited_differences, weno5_face_value, weno5_face_with_derivatives,
    Limiter, Transport, WENO5_BED_FRACTION,
};
use super::velocity::VelocityCoefficients;
use super::volume_balance;
use crate::physics::Model;

/// Half-bandwidths (upper, lower) of the interleaved Jacobian with MUSCL fluxes.
pub const MUSCL_BANDWIDTHS: (usize, usize) = (4, 4);

/// Half-bandwidths (upper, lower) of the interleaved Jacobian with WENO5 fluxes.
pub const WENO5_BANDWIDTHS: (usize, usize) = (6, 6);

/// Half-bandwidths (upper, lower) of the interleaved Jacobian with `transport`'s fluxes.
pub fn bandwidths(transport: Transport) -> (usize, usize) {
    match transport {
        Transport::Upwind => jacobian::BANDWIDTHS,
        Transport::Muscl(_) => MUSCL_BANDWIDTHS,
        Transport::Weno5 => WENO5_BANDWIDTHS,
    }
}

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
    // Below the floor the limited slope would be noise: the derivatives are upwind's (1 in the
    // cell itself), not the limiter's, whose one-sided derivatives at a = 0 (an empty cell
    // beside another, e.g. 2 for van Leer) couple the empty supernatant against the flow. Those
    // made the staggered analytic MUSCL sensitivities blow up (default case, N = 1000, rtol 1e-6:
    // mass check off by 2.0e-3 at t = 3.4 t_s); with upwind's, the run completes (96147 steps)
    // and agrees with the difference quotients to 8e-6 relative. IDA's Newton does not notice
    // (5611 steps to t = 4 against 5605).
    if !volume_balance::carries(phi[c]) {
        return (0.0, c - 1, [0.0, 1.0, 0.0]);
    }
    let (a, b) = (phi[c] - phi[c - 1], phi[c + 1] - phi[c]);
    let (l, la, lb) = limiter.limit_with_derivatives(a, b);
    (
        phi[c] + sign * l,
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

/// The face value carried through interior face i for velocity `vi` under WENO5
/// ([`weno5_face_value`], bit for bit) and its derivatives: (value, [(cell, d value/d phi_cell);
/// 5]). Cells beyond a wall repeat the wall cell, so a wall cell may appear more than once (the
/// derivatives add). Where the clamp to [0, 2 phi_up] binds, the value is 0 or 2 phi_up and so
/// are its derivatives; below the floor the derivatives are those of the value it would carry,
/// as in the upwind and MUSCL Jacobians; an empty upwind cell carries itself.
#[inline]
pub fn weno5_face_stencil(phi: &[f64], vi: f64, i: usize, bed: f64) -> (f64, [(usize, f64); 5]) {
    let n = phi.len() as isize;
    let (c, dir) = if vi < 0.0 {
        (i as isize, -1)
    } else {
        (i as isize - 1, 1)
    };
    // p_m = phi at the cell c + dir (m - 2), m = 0..5, counted along the flow.
    let cell = |m: usize| (c + dir * (m as isize - 2)).clamp(0, n - 1) as usize;
    let up = phi[c as usize];
    let mut stencil = [(0, 0.0); 5];
    for (m, slot) in stencil.iter_mut().enumerate() {
        slot.0 = cell(m);
    }
    if carries_itself(up, phi[cell(1)], phi[cell(3)], bed) {
        // Below the floor too: the value is 0 there, its derivative that of the value it
        // would carry (upwind's), so the Jacobian does not jump at the floor.
        stencil[2].1 = 1.0;
        let value = if volume_balance::carries(up) { up } else { 0.0 };
        return (value, stencil);
    }
    let (raw, d) = weno5_face_with_derivatives(std::array::from_fn(|m| phi[cell(m)]));
    let (value, d) = if raw < 0.0 {
        (0.0, [0.0; 5])
    } else if raw > 2.0 * up {
        (2.0 * up, [0.0, 0.0, 2.0, 0.0, 0.0])
    } else {
        (raw, d)
    };
    for (slot, dm) in stencil.iter_mut().zip(d) {
        slot.1 = dm;
    }
    let value = if volume_balance::carries(up) {
        value
    } else {
        0.0
    };
    (value, stencil)
}

/// The workspace of [`residual`] on one grid: the gathered cells and face velocities, MUSCL's
/// limited differences and the velocity equation's coefficients.
#[derive(Clone, Debug)]
pub struct ResidualScratch {
    phi: Vec<f64>,
    v: Vec<f64>,
    delta: Vec<f64>,
    coefficients: VelocityCoefficients,
}

impl ResidualScratch {
    /// Workspace for `grid`.
    pub fn new(grid: &Grid) -> Self {
        Self {
            phi: vec![0.0; grid.cells],
            v: vec![0.0; grid.faces()],
            delta: vec![0.0; grid.cells],
            coefficients: VelocityCoefficients::new(grid),
        }
    }
}

/// Writes the DAE residual with `transport`'s fluxes.
pub fn residual(
    model: &Model,
    grid: &Grid,
    transport: Transport,
    y: &[f64],
    yp: &[f64],
    r: &mut [f64],
    scratch: &mut ResidualScratch,
) {
    residual_recorded(model, grid, transport, y, yp, r, scratch, &mut ());
}

/// [`residual`], with each interior face's couplings and face value given to `record`.
#[allow(clippy::too_many_arguments)]
pub fn residual_recorded(
    model: &Model,
    grid: &Grid,
    transport: Transport,
    y: &[f64],
    yp: &[f64],
    r: &mut [f64],
    scratch: &mut ResidualScratch,
    record: &mut impl FaceRecord,
) {
    let layout = DaeLayout::new(grid.cells);
    let ResidualScratch {
        phi,
        v,
        delta,
        coefficients,
    } = scratch;
    layout.gather_phi(y, phi);
    layout.gather_v(y, v);
    match transport {
        Transport::Upwind => composed_residual(
            model,
            grid,
            phi,
            v,
            yp,
            r,
            |phi, v, i| volume_balance::carried(phi[volume_balance::upwind_cell(v, i)]),
            coefficients,
            record,
        ),
        Transport::Muscl(limiter) => {
            limited_differences(limiter, phi, delta);
            let delta = &*delta;
            composed_residual(
                model,
                grid,
                phi,
                v,
                yp,
                r,
                |phi, v, i| face_value(phi, delta, v[i], i),
                coefficients,
                record,
            );
        }
        Transport::Weno5 => {
            let bed = WENO5_BED_FRACTION * model.phi_m;
            composed_residual(
                model,
                grid,
                phi,
                v,
                yp,
                r,
                |phi, v, i| weno5_face_value(phi, v[i], i, bed),
                coefficients,
                record,
            );
        }
    }
}

/// Writes dF/dy + cj dF/dy' of [`residual`] with `transport`'s fluxes into `jac`; `phi` and
/// `v` are scratch.
#[allow(clippy::too_many_arguments)]
pub fn jacobian(
    model: &Model,
    grid: &Grid,
    transport: Transport,
    y: &[f64],
    cj: f64,
    jac: &mut impl BandSink,
    phi: &mut [f64],
    v: &mut [f64],
) {
    match transport {
        Transport::Upwind => jacobian::jacobian(model, grid, y, cj, jac, phi, v),
        Transport::Muscl(limiter) => {
            stencil_jacobian::<3, 5>(model, grid, y, cj, jac, phi, v, |phi, vi, i| {
                let (f, first, d) = face_stencil(limiter, phi, vi, i);
                (f, std::array::from_fn(|m| (first + m, d[m])))
            })
        }
        Transport::Weno5 => {
            let bed = WENO5_BED_FRACTION * model.phi_m;
            stencil_jacobian::<5, 7>(model, grid, y, cj, jac, phi, v, |phi, vi, i| {
                weno5_face_stencil(phi, vi, i, bed)
            })
        }
    }
}

/// dF/dy + cj dF/dy' for face values of W cells each, `face(phi, v_i, i)` = (value,
/// [(cell, d value/d phi_cell); W]); the row of phi_k reaches the S = 2R + 1 cells
/// phi_(k-R)..phi_(k+R).
///
/// The flux J_i = v_i f_i gives dJ_i/dv_i = f_i and dJ_i/dphi_j = v_i df_i/dphi_j; row k
/// collects +dJ_(k+1)/dz and -dJ_k/dz. The upwind side of each face is the side where v_i lies,
/// as in the upwind Jacobian.
#[allow(clippy::too_many_arguments)]
fn stencil_jacobian<const W: usize, const S: usize>(
    model: &Model,
    grid: &Grid,
    y: &[f64],
    cj: f64,
    jac: &mut impl BandSink,
    phi: &mut [f64],
    v: &mut [f64],
    face: impl Fn(&[f64], f64, usize) -> (f64, [(usize, f64); W]),
) {
    let n = grid.cells;
    let reach = S / 2;
    // Face k + 1 of row k is face k of row k + 1 (the rows come in order): evaluated once.
    let mut shared: Option<(f64, [(usize, f64); W])> = None;
    with_cell_rows(
        model,
        grid,
        y,
        jac,
        phi,
        v,
        |jac, layout, k, phi, v, inv_dz| {
            let row = layout.phi(k);
            // d(row)/dphi_(k-R+m), m = 0..S.
            let mut cells = [0.0f64; S];
            cells[reach] = cj;
            let mut add = |stencil: [(usize, f64); W], scale: f64| {
                for (j, dm) in stencil {
                    if dm != 0.0 {
                        cells[j + reach - k] += scale * dm;
                    }
                }
            };
            let lower = shared.take();
            if k + 1 < n {
                let i = k + 1;
                let (f, stencil) = face(phi, v[i], i);
                jac.set(row, layout.v(i), f * inv_dz);
                add(stencil, v[i] * inv_dz);
                shared = Some((f, stencil));
            }
            if k >= 1 {
                let i = k;
                let (f, stencil) = lower.unwrap_or_else(|| face(phi, v[i], i));
                jac.set(row, layout.v(i), -f * inv_dz);
                add(stencil, -v[i] * inv_dz);
            }
            for (slot, &value) in cells.iter().enumerate() {
                let j = k as isize + slot as isize - reach as isize;
                if j >= 0 && (j as usize) < n && (value != 0.0 || slot == reach) {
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
    fn an_empty_upwind_cell_has_upwinds_derivatives_under_every_limiter() {
        // Two empty cells beside a full one: a = 0 at cell 2, where the limiters' one-sided
        // derivatives are large; the face carries nothing and its derivative is upwind's.
        let phi = [0.3, 0.2, 0.0, 0.0, 0.1, 0.2];
        for limiter in Limiter::ALL {
            for (vi, i) in [(-0.4, 2), (0.3, 3)] {
                let (f, first, d) = face_stencil(limiter, &phi, vi, i);
                assert_eq!(f, 0.0, "{limiter:?} face {i}");
                assert_eq!((first, d), (1, [0.0, 1.0, 0.0]), "{limiter:?} face {i}");
            }
        }
    }

    #[test]
    fn weno5_face_stencil_matches_the_face_value_and_its_difference_quotients() {
        // A bed with two local maxima above `bed` (they carry themselves), a front, a draining
        // cell, a nearly empty one, a negative undershoot, an empty cell (below WENO5_EMPTY) and
        // one below the floor (value 0, derivative 1, as the difference quotient across the
        // floor sees it): the clamp binds at some faces (its derivatives are then those of 0 or
        // 2 phi_up).
        let bed = 0.56;
        let phi = [
            0.66, 0.69, 0.61, 0.63, 0.55, 0.4, 0.38, 0.1, 0.02, 0.011, 0.003, 1e-7, -1e-9, 2e-8,
            5e-11, 1e-95, 3e-9,
        ];
        let n = phi.len();
        for i in 1..n {
            for vi in [-0.4, 0.3] {
                let (f, stencil) = weno5_face_stencil(&phi, vi, i, bed);
                assert_eq!(f, weno5_face_value(&phi, vi, i, bed), "face {i} v {vi}");
                for j in 0..n {
                    let dm: f64 = stencil.iter().filter(|s| s.0 == j).map(|s| s.1).sum();
                    let h = 1e-9 * phi[j].abs().max(1e-3);
                    let mut p = phi;
                    p[j] += h;
                    let fp = weno5_face_value(&p, vi, i, bed);
                    p[j] -= 2.0 * h;
                    let fm = weno5_face_value(&p, vi, i, bed);
                    let fd = (fp - fm) / (2.0 * h);
                    assert!(
                        (fd - dm).abs() < 1e-5 * (1.0 + dm.abs()),
                        "face {i} v {vi} cell {j}: {dm} vs {fd}"
                    );
                }
            }
        }
    }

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
