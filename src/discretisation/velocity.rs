//! The instantaneous velocity problem (MODEL.md, "Closures"):
//! `v_c - F(phi) d/dz( Lam(phi) dv_c/dz ) = -G(phi)`, `v_c(0) = v_c(1) = 0`, in natural units.
//!
//! Discretised on the staggered grid with the stress `Lam_k (v_{k+1} - v_k)/dz` living in cell k
//! and F, G taken at the face from the arithmetic mean of the two cells. At interior face i
//! (between cells i-1 and i):
//!
//! `v_i - [C+_i (v_{i+1} - v_i) - C-_i (v_i - v_{i-1})] / dz^2 = -G(phi_f)`,
//! `C+_i = F(phi_f) Lam(phi_i)`, `C-_i = F(phi_f) Lam(phi_{i-1})`.
//!
//! The matrix is a strictly diagonally dominant M-matrix and the right-hand side is <= 0, so the
//! solution satisfies -1 <= v <= 0 (in v_s): colloids never move up. One Thomas sweep, O(N), no
//! pivoting needed, no allocation after construction.

use super::grid::Grid;
use crate::physics::Model;

/// Coefficients of the velocity equation at one interior face.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct FaceCoefficients {
    /// C+ = F(phi_f) Lam(cell above) [H^2].
    pub upper: f64,
    /// C- = F(phi_f) Lam(cell below) [H^2].
    pub lower: f64,
    /// G(phi_f) [v_s].
    pub gravity: f64,
}

/// The coefficients at interior face `i` (1 <= i <= N-1) for the state `phi`.
#[inline]
pub fn face_coefficients(model: &Model, phi: &[f64], i: usize) -> FaceCoefficients {
    let (below, above) = (phi[i - 1], phi[i]);
    let pf = (0.5 * (below + above)).max(0.0);
    FaceCoefficients {
        upper: model.face_coupling(above, below),
        lower: model.face_coupling(below, above),
        gravity: model.settling_speed(pf),
    }
}

/// Workspace for the tridiagonal velocity solve of one grid.
#[derive(Clone, Debug)]
pub struct VelocitySolver {
    /// Lam(phi_k)/phi_k per cell, computed once per solve (each cell serves two faces).
    lam_over_phi: Vec<f64>,
    /// Modified super-diagonal of the forward sweep.
    c_prime: Vec<f64>,
    /// Modified right-hand side of the forward sweep.
    d_prime: Vec<f64>,
}

impl VelocitySolver {
    /// Workspace for `grid`.
    pub fn new(grid: &Grid) -> Self {
        Self {
            lam_over_phi: vec![0.0; grid.cells],
            c_prime: vec![0.0; grid.faces()],
            d_prime: vec![0.0; grid.faces()],
        }
    }

    /// Solves for the face velocities `v` (length N+1, walls set to zero) given cell values `phi`
    /// (length N, each in [0, phi_m); negative trial values are treated as 0 in the coefficients).
    ///
    /// Same coefficients as [`face_coefficients`], arranged for speed: with
    /// `A = F phi = (1 - phi)(1 - phi/phi_m)^3 / k0^2` and `L = Lam/phi` per cell,
    /// `C+ = A(phi_f) 2 phi_i/(phi_{i-1} + phi_i) L(phi_i)` (and C- likewise), `G = k0^2 A(phi_f)`.
    pub fn solve(&mut self, model: &Model, grid: &Grid, phi: &[f64], v: &mut [f64]) {
        let n = grid.cells;
        assert_eq!(phi.len(), n);
        assert_eq!(v.len(), n + 1);
        for (l, &p) in self.lam_over_phi.iter_mut().zip(phi) {
            *l = model.lam_over_phi(p.max(0.0));
        }
        let inv_dz2 = 1.0 / (grid.dz * grid.dz);
        let k2 = model.k0 * model.k0;
        // Forward sweep over interior faces 1..=n-1 (a: sub, b: diag, c: super, d: rhs).
        let mut c_prev = 0.0;
        let mut d_prev = 0.0;
        for i in 1..n {
            let (below, above) = (phi[i - 1].max(0.0), phi[i].max(0.0));
            let sum = below + above;
            let a_f = model.darcy_numerator(0.5 * sum);
            let (upper, lower) = if sum > 0.0 {
                // The share r = phi_i/(phi_{i-1} + phi_i) <= 1 first: 2 a_f / sum overflows when
                // the sum is subnormal (implicit solvers' trial states).
                let r = above / sum;
                let w = 2.0 * a_f;
                (
                    w * r * self.lam_over_phi[i],
                    w * (1.0 - r) * self.lam_over_phi[i - 1],
                )
            } else {
                (0.0, 0.0)
            };
            let a = -lower * inv_dz2;
            let c = -upper * inv_dz2;
            let b = 1.0 + (upper + lower) * inv_dz2;
            let d = -k2 * a_f;
            let denom = b - a * c_prev;
            c_prev = c / denom;
            d_prev = (d - a * d_prev) / denom;
            self.c_prime[i] = c_prev;
            self.d_prime[i] = d_prev;
        }
        // Back substitution; v_n = 0 (top wall).
        v[n] = 0.0;
        let mut next = 0.0;
        for i in (1..n).rev() {
            next = self.d_prime[i] - self.c_prime[i] * next;
            v[i] = next;
        }
        v[0] = 0.0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::physics::{exact::initial_velocity, DerivedScales, Params};

    fn max_error_over_vg(cells: usize) -> f64 {
        let p = Params {
            cells,
            ..Params::default()
        };
        let model = Model::new(&p);
        let scales = DerivedScales::new(&model);
        let grid = Grid::new(cells);
        let phi = vec![model.phi0; cells];
        let mut v = vec![0.0; cells + 1];
        VelocitySolver::new(&grid).solve(&model, &grid, &phi, &mut v);
        (0..=cells)
            .map(|i| (v[i] - initial_velocity(&scales, grid.face(i))).abs())
            .fold(0.0, f64::max)
            / scales.V_g
    }

    #[test]
    fn initial_velocity_matches_exact_solution_to_second_order() {
        let errs: Vec<f64> = [250, 500, 1000, 2000]
            .iter()
            .map(|&n| max_error_over_vg(n))
            .collect();
        for w in errs.windows(2) {
            assert!(
                w[0] / w[1] >= 3.5,
                "errors {errs:?} do not fall at second order"
            );
        }
        assert!(errs[2] < 1e-3, "{errs:?}");
    }

    #[test]
    fn fast_solve_uses_the_same_coefficients_as_face_coefficients() {
        let p = Params {
            cells: 32,
            ..Params::default()
        };
        let model = Model::new(&p);
        let grid = Grid::new(32);
        let phi: Vec<f64> = (0..32)
            .map(|k| [0.0, 0.05, 0.3, 0.69][k % 4] * (k as f64 / 31.0))
            .collect();
        let mut v = vec![0.0; 33];
        VelocitySolver::new(&grid).solve(&model, &grid, &phi, &mut v);
        let inv = 1.0 / (grid.dz * grid.dz);
        for i in 1..32 {
            let f = face_coefficients(&model, &phi, i);
            let residual = v[i] - (f.upper * (v[i + 1] - v[i]) - f.lower * (v[i] - v[i - 1])) * inv
                + f.gravity;
            assert!(residual.abs() < 1e-12, "face {i}: residual {residual}");
        }
    }

    #[test]
    fn subnormal_cells_give_finite_velocities() {
        let p = Params {
            cells: 16,
            ..Params::default()
        };
        let model = Model::new(&p);
        let grid = Grid::new(16);
        let mut phi = vec![0.25; 16];
        phi[10] = 1e-310;
        phi[11] = 0.0;
        phi[12] = 5e-324;
        phi[13] = 5e-324;
        let mut v = vec![0.0; 17];
        VelocitySolver::new(&grid).solve(&model, &grid, &phi, &mut v);
        assert!(v.iter().all(|x| x.is_finite()), "{v:?}");
    }

    #[test]
    fn velocity_is_bounded_by_minus_stokes_speed_and_zero() {
        let p = Params {
            cells: 64,
            ..Params::default()
        };
        let model = Model::new(&p);
        let grid = Grid::new(64);
        // A rough state: empty supernatant on top, dense bed below, noise in between.
        let phi: Vec<f64> = (0..64)
            .map(|k| match k {
                0..=9 => 0.69,
                50..=63 => 0.0,
                _ => 0.25 + 0.1 * ((k as f64) * 1.7).sin(),
            })
            .collect();
        let mut v = vec![1.0; 65];
        VelocitySolver::new(&grid).solve(&model, &grid, &phi, &mut v);
        assert_eq!(v[0], 0.0);
        assert_eq!(v[64], 0.0);
        for (i, &vi) in v.iter().enumerate() {
            assert!((-1.0..=0.0).contains(&vi), "v[{i}] = {vi}");
        }
        // Deep in colloid-free liquid a lone colloid settles at the Stokes speed.
        assert!((v[57] + 1.0).abs() < 1e-12, "{}", v[57]);
    }
}
