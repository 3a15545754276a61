//! Shared states of the tests and benchmarks (as diffsol's `test_models`): one copy of each, so
//! that a test and a benchmark of the same kernel see the same column.
#![allow(dead_code)]

use gelcollapse::discretisation::{Column, Grid, VelocitySolver};
use gelcollapse::physics::Model;

/// phi at height z in [0, 1] of a column in mid-collapse (phi0 = 0.25): a compacting bed up to
/// 0.55 on the wall, the gel, the front and the empty supernatant (every branch of the closures).
pub fn mid_collapse(z: f64) -> f64 {
    if z < 0.1 {
        0.25 + 0.3 * (0.1 - z) / 0.1
    } else if z < 0.7 {
        0.25
    } else if z < 0.75 {
        0.25 * (0.75 - z) / 0.05
    } else {
        0.0
    }
}

/// [`mid_collapse`] at the centres of `cells` cells.
pub fn mid_collapse_cells(cells: usize) -> Vec<f64> {
    at_centres(cells, mid_collapse)
}

/// `profile(z)` at the centres z = (k + 1/2)/cells of `cells` cells.
pub fn at_centres(cells: usize, profile: impl Fn(f64) -> f64) -> Vec<f64> {
    (0..cells)
        .map(|k| profile((k as f64 + 0.5) / cells as f64))
        .collect()
}

/// `phi` with its consistent face velocities.
pub fn with_velocities(model: &Model, phi: Vec<f64>) -> (Vec<f64>, Vec<f64>) {
    let grid = Grid::new(phi.len());
    let mut v = vec![0.0; phi.len() + 1];
    VelocitySolver::new(&grid).solve(model, &grid, &phi, &mut v);
    (phi, v)
}

/// A rough state: a dense bed near phi_m at the bottom, a bulk with a debris peak, a sharp
/// front and colloid-free supernatant at the top; consistent face velocities.
pub fn rough_state(cells: usize, model: &Model) -> (Vec<f64>, Vec<f64>) {
    let phi = at_centres(cells, |z| {
        if z < 0.1 {
            model.phi_m - 1e-4 * (1.0 + 10.0 * z) // near maximum packing
        } else if z < 0.6 {
            0.25 + 0.1 * (17.0 * z).sin()
        } else if z < 0.65 {
            0.45 // debris peak
        } else if z < 0.7 {
            1e-3 * (0.7 - z) / 0.05 // thinning front
        } else {
            0.0 // colloid-free supernatant
        }
    });
    with_velocities(model, phi)
}

/// A rough state without flat stretches or exact zeros, so that no limited difference sits on
/// a kink of its limiter (where the analytic derivative is one-sided): a curved bed near phi_m,
/// a bulk with a debris peak, a steep front and a thin, decaying supernatant.
pub fn rough_state_without_kinks(cells: usize, model: &Model) -> (Vec<f64>, Vec<f64>) {
    let phi = at_centres(cells, |z| {
        if z < 0.1 {
            model.phi_m - 1e-4 * (1.0 + 10.0 * z + 37.0 * z * z)
        } else if z < 0.6 {
            0.25 + 0.1 * (17.0 * z).sin()
        } else if z < 0.65 {
            0.45 - 0.3 * (z - 0.625) * (z - 0.625) // debris peak
        } else if z < 0.7 {
            1e-3 * (0.7 - z) / 0.05 + 1e-5 * (0.7 - z)
        } else {
            1e-4 * (-5.0 * (z - 0.7)).exp() // thin supernatant
        }
    });
    with_velocities(model, phi)
}

/// The dense Jacobian d(rate_i)/d(phi_j) of the reduced ODE over `cells` (rows and columns) by
/// central differences of `Column::rate` with step `step(phi_j)`, one-sided where phi_j - h < 0.
pub fn rate_jacobian(
    column: &mut Column,
    phi: &[f64],
    cells: &[usize],
    step: impl Fn(f64) -> f64,
) -> nalgebra::DMatrix<f64> {
    let n = phi.len();
    let mut jac = nalgebra::DMatrix::zeros(cells.len(), cells.len());
    let (mut plus, mut minus, mut x) = (vec![0.0; n], vec![0.0; n], phi.to_vec());
    for (jj, &j) in cells.iter().enumerate() {
        let p = phi[j];
        let h = step(p);
        let (lo, hi) = if p - h < 0.0 {
            (p, p + h)
        } else {
            (p - h, p + h)
        };
        x[j] = hi;
        column.rate(&x, &mut plus).unwrap();
        x[j] = lo;
        column.rate(&x, &mut minus).unwrap();
        x[j] = p;
        for (ii, &i) in cells.iter().enumerate() {
            jac[(ii, jj)] = (plus[i] - minus[i]) / (hi - lo);
        }
    }
    jac
}
