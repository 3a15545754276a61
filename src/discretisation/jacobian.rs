//! The semi-explicit index-1 DAE of the column (docs/model.md, "The DAE handed to SUNDIALS"): its
//! interleaved unknowns, its residual and its analytic banded Jacobian.
//!
//! Unknowns (natural units): phi_k in the N cells (differential) and the interior face
//! velocities v_1..v_{N-1} \[v_s\] (algebraic; v_0 = v_N = 0 on the walls are not unknowns),
//! interleaved as `y = [phi_0, v_1, phi_1, v_2, ..., v_{N-1}, phi_{N-1}]` (length 2N - 1), so
//! phi_k is at 2k and v_i at 2i - 1. Each residual couples only unknowns within two places of
//! its own, so dF/dy + cj dF/dy' is a band matrix with half-bandwidths mu = ml = 2.
//!
//! Residuals (row of phi_k and of v_i):
//! - `r_phi_k = phi'_k + (J_{k+1} - J_k)/dz` [1/t_s], with upwind fluxes J_i = v_i phi_up(i)
//!   (the cell above when v_i < 0, [`super::volume_balance`]); J_0 = J_N = 0.
//! - `r_v_i = v_i - [C+_i (v_{i+1} - v_i) - C-_i (v_i - v_{i-1})]/dz^2 + G(phi_f)` \[v_s\], the
//!   velocity equation of [`super::velocity`] at face i, with C+-_i from
//!   [`crate::physics::Model::face_coupling`] and G the closed-form settling speed. It is kept in
//!   units of v_s (same as its unknown, diagonal >= 1): a residual scale does not change the
//!   Newton corrections of a direct band solve, and v ~ phi ~ O(1) share one absolute tolerance.

use super::grid::Grid;
use super::velocity::VelocityCoefficients;
use super::volume_balance;
use crate::physics::closures::CellStress;
use crate::physics::Model;

/// Half-bandwidths (upper, lower) of the interleaved Jacobian.
pub const BANDWIDTHS: (usize, usize) = (2, 2);

/// Receives, face by face, the terms of the Newton matrix that a residual evaluation computes
/// anyway: the couplings C+_i/dz^2, C-_i/dz^2 [-] of the velocity row of interior face i and its
/// face value f_i = dJ_i/dv_i (the residual's, bit for bit). The velocity elimination
/// ([`super::velocity_elimination`]) solves with them at the latest residual's state.
pub trait FaceRecord {
    /// Face i's couplings (C+_i/dz^2, C-_i/dz^2) and face value f_i.
    fn face(&mut self, i: usize, couplings: (f64, f64), value: f64);
}

/// Records nothing: the residual alone.
impl FaceRecord for () {
    #[inline(always)]
    fn face(&mut self, _i: usize, _couplings: (f64, f64), _value: f64) {}
}

/// Receives the entries of a banded matrix.
pub trait BandSink {
    /// Sets element (row, column).
    fn set(&mut self, row: usize, col: usize, value: f64);
}

/// The index map of the interleaved unknowns on N cells.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct DaeLayout {
    /// Number of cells N.
    pub cells: usize,
}

impl DaeLayout {
    /// The layout on `cells` cells (N >= 2).
    pub fn new(cells: usize) -> Self {
        assert!(cells >= 2, "the DAE needs at least two cells");
        Self { cells }
    }

    /// Number of unknowns 2N - 1.
    #[inline]
    pub fn len(&self) -> usize {
        2 * self.cells - 1
    }

    /// Never empty (N >= 2).
    pub fn is_empty(&self) -> bool {
        false
    }

    /// Index of phi_k.
    #[inline]
    pub fn phi(&self, k: usize) -> usize {
        2 * k
    }

    /// Index of the interior face velocity v_i (1 <= i <= N-1).
    #[inline]
    pub fn v(&self, i: usize) -> usize {
        2 * i - 1
    }

    /// Copies the cell values out of `y`.
    pub fn gather_phi(&self, y: &[f64], phi: &mut [f64]) {
        let n = self.cells;
        assert!(y.len() == self.len() && phi.len() == n);
        // y = [phi_0, v_1, phi_1, ..., v_(N-1), phi_(N-1)]: phi_k is the first of pair k.
        phi[n - 1] = y[2 * n - 2];
        for (p, pair) in phi[..n - 1].iter_mut().zip(y.chunks_exact(2)) {
            *p = pair[0];
        }
    }

    /// Copies the N+1 face velocities (walls 0) out of `y`.
    pub fn gather_v(&self, y: &[f64], v: &mut [f64]) {
        let n = self.cells;
        assert!(y.len() == self.len() && v.len() == n + 1);
        v[0] = 0.0;
        v[n] = 0.0;
        for (vi, pair) in v[1..n].iter_mut().zip(y.chunks_exact(2)) {
            *vi = pair[1];
        }
    }

    /// Builds y from cell values and face velocities (N+1, the walls ignored).
    pub fn scatter(&self, phi: &[f64], v: &[f64], y: &mut [f64]) {
        let n = self.cells;
        assert!(y.len() == self.len() && phi.len() == n && v.len() == n + 1);
        y[2 * n - 2] = phi[n - 1];
        for ((pair, &p), &vi) in y.chunks_exact_mut(2).zip(&phi[..n - 1]).zip(&v[1..n]) {
            pair[0] = p;
            pair[1] = vi;
        }
    }

    /// 1 for differential unknowns (phi), 0 for algebraic ones (v), as IDASetId wants.
    pub fn differential_id(&self) -> Vec<f64> {
        (0..self.len())
            .map(|j| if j % 2 == 0 { 1.0 } else { 0.0 })
            .collect()
    }
}

/// The residual from the gathered state `phi` (N) and `v` (N+1), with the flux J_i = v_i f_i of
/// interior face i from the face value `f_i = face(phi, v, i)` (the transport's), J = 0 on the
/// walls; each face's couplings and value go to `record`. The velocity rows take the velocity
/// solve's coefficients (`coefficients`, assembled here), in passes that vectorise:
/// `r_v_i = v_i - [C+/dz^2 (v_(i+1) - v_i) - C-/dz^2 (v_i - v_(i-1))] - (-G)`.
#[allow(clippy::too_many_arguments)]
pub fn composed_residual(
    model: &Model,
    grid: &Grid,
    phi: &[f64],
    v: &[f64],
    yp: &[f64],
    r: &mut [f64],
    face: impl Fn(&[f64], &[f64], usize) -> f64,
    coefficients: &mut VelocityCoefficients,
    record: &mut impl FaceRecord,
) {
    let layout = DaeLayout::new(grid.cells);
    let n = grid.cells;
    let inv_dz = 1.0 / grid.dz;
    coefficients.assemble(model, grid, phi);
    let (lower, upper, rhs) = (
        coefficients.lower(),
        coefficients.upper(),
        coefficients.rhs(),
    );
    assert!(r.len() == layout.len() && yp.len() == layout.len() && v.len() == n + 1);
    let mut below = 0.0; // J_0
                         // Pairs (phi_k, v_(k+1)) of r and yp, k = 0..N-2, then phi_(N-1) alone (J_N = 0).
    for (k, (r_pair, yp_pair)) in r.chunks_exact_mut(2).zip(yp.chunks_exact(2)).enumerate() {
        let i = k + 1;
        let f_i = face(phi, v, i);
        // The velocity row of face i (the same for every transport).
        let stress = upper[i] * (v[i + 1] - v[i]) - lower[i] * (v[i] - v[i - 1]);
        record.face(i, (upper[i], lower[i]), f_i);
        let above = v[i] * f_i;
        r_pair[0] = yp_pair[0] + (above - below) * inv_dz;
        r_pair[1] = v[i] - stress - rhs[i];
        below = above;
    }
    r[layout.phi(n - 1)] = yp[layout.phi(n - 1)] - below * inv_dz;
}

/// A coefficient of the model that the velocity rows depend on, for the parameter part of
/// forward sensitivities ([`velocity_rows_derivatives`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Coefficient {
    /// Maximum packing phi_m [-].
    PhiM,
    /// Stress prefactor B [H^2] ([`Model::stress_prefactor`]).
    StressPrefactor,
}

/// d r_v_i / dphi_m into `d_phi_m[i]` and d r_v_i / dB into `d_b[i]` at fixed (phi, v), for the
/// interior faces i (both have N+1 entries; the walls get 0). The flux rows depend on neither.
///
/// With C = 2 A(phi_f) r L(phi_a), A = G/k0^2, r = phi_a/(phi_a + phi_b), L = Lam/phi:
/// - B: both couplings are proportional to B (L = B phi/W), so
///   d r_v_i/dB = -[C+ (v_(i+1) - v_i) - C- (v_i - v_(i-1))]/(B dz^2).
/// - phi_m: dC/dphi_m = 2 r (A' L + A L') with A' = [`Model::settling_speed_phi_m_derivative`]
///   /k0^2 and L' = [`Model::lam_over_phi_phi_m_derivative`], so d r_v_i/dphi_m =
///   -[dC+ (v_(i+1) - v_i) - dC- (v_i - v_(i-1))]/dz^2 + dG/dphi_m(phi_f).
///
/// One pass over the faces, each cell's L and L' evaluated once (carried from the face below).
/// The cells are seen as `residual` sees them (`volume_balance::present`).
pub fn velocity_rows_derivatives(
    model: &Model,
    grid: &Grid,
    phi: &[f64],
    v: &[f64],
    d_phi_m: &mut [f64],
    d_b: &mut [f64],
) {
    let n = grid.cells;
    let inv_dz2 = 1.0 / (grid.dz * grid.dz);
    let inv_k2 = 1.0 / (model.k0 * model.k0);
    let inv_b = 1.0 / model.stress_prefactor;
    let cell = |p: f64| {
        (
            model.lam_over_phi(p),
            model.lam_over_phi_phi_m_derivative(p),
        )
    };
    for out in [&mut *d_phi_m, &mut *d_b] {
        out[0] = 0.0;
        out[n] = 0.0;
    }
    let mut pb = volume_balance::present(phi[0]);
    let (mut lb, mut dlb) = cell(pb);
    for i in 1..n {
        let pa = volume_balance::present(phi[i]);
        let (la, dla) = cell(pa);
        let (dv_up, dv_lo) = (v[i + 1] - v[i], v[i] - v[i - 1]);
        let sum = pa + pb;
        let (stress, d_stress) = if sum == 0.0 {
            (0.0, 0.0)
        } else {
            let pf = 0.5 * sum;
            let a = model.settling_speed(pf) * inv_k2;
            let da = model.settling_speed_phi_m_derivative(pf) * inv_k2;
            let (ra, rb) = (pa / sum, pb / sum);
            let (c_up, c_lo) = (2.0 * a * ra * la, 2.0 * a * rb * lb);
            let (dc_up, dc_lo) = (
                2.0 * ra * (da * la + a * dla),
                2.0 * rb * (da * lb + a * dlb),
            );
            (c_up * dv_up - c_lo * dv_lo, dc_up * dv_up - dc_lo * dv_lo)
        };
        let pf_gravity = (0.5 * (phi[i - 1] + phi[i])).max(0.0);
        d_b[i] = -stress * inv_dz2 * inv_b;
        d_phi_m[i] = -d_stress * inv_dz2 + model.settling_speed_phi_m_derivative(pf_gravity);
        (pb, lb, dlb) = (pa, la, dla);
    }
}

/// `Model::face_coupling_with_derivatives` with the upward one-sided derivative in `phi_b` at an
/// empty cell `phi_b = 0` next to a non-empty `phi_a`.
///
/// Why: the coupling clamps negative trial values to 0, so at exactly phi_b = 0 it has a kink;
/// the closure returns the derivative of the clamped side (0 in phi_b), but the states IDA
/// visits lie on the admissible side phi_b >= 0, where the derivative of r = phi_a/(phi_a +
/// phi_b) does not vanish: dC/dphi_b = 2 (A'(phi_f)/2 Lam(phi_a)/phi_a - A Lam(phi_a)/phi_a^2)
/// (docs/model.md, "Limits"; A = G/k0^2). Evaluating at the smallest normal phi_b gives exactly that
/// derivative (it is continuous from above). At phi_a = phi_b = 0 the closure already returns
/// the upward derivatives.
#[inline]
fn coupling(model: &Model, phi_a: f64, phi_b: f64) -> (f64, f64, f64) {
    if phi_b == 0.0 && phi_a > 0.0 {
        let c = model.face_coupling(phi_a, 0.0);
        let (_, da, db) = model.face_coupling_with_derivatives(phi_a, f64::MIN_POSITIVE);
        (c, da, db)
    } else {
        model.face_coupling_with_derivatives(phi_a, phi_b)
    }
}

/// Both couplings of the face between cells `above` (value `pa`) and `below` (`pb`), with their
/// derivatives, as [`coupling`] gives them (`(C+, dC+/dpa, dC+/dpb)`, `(C-, dC-/dpb, dC-/dpa)`),
/// from the cells' stress terms evaluated once per cell. A face next to an exactly empty cell
/// takes [`coupling`]'s one-sided path.
#[inline]
fn face_couplings_with_derivatives(
    model: &Model,
    above: &CellStress,
    below: &CellStress,
    pa: f64,
    pb: f64,
) -> ((f64, f64, f64), (f64, f64, f64)) {
    if (pb == 0.0 && pa > 0.0) || (pa == 0.0 && pb > 0.0) {
        return (coupling(model, pa, pb), coupling(model, pb, pa));
    }
    let face = model.face_darcy(above, below);
    (
        model.coupling_with_derivatives(above, below, &face),
        model.coupling_with_derivatives(below, above, &face),
    )
}

/// Writes dF/dy + cj dF/dy' of `residual` into `jac`; `phi` and `v` are scratch.
///
/// Derivatives: the upwind flux is differentiated on the side of the switch where v_i lies
/// (v_i < 0: d J_i/d v_i = phi_i, d J_i/d phi_i = v_i; else the cell below; d J_i/d v_i is 0
/// below the carried floor, `volume_balance::carries`). The couplings come
/// with their partial derivatives from `Model::face_coupling_with_derivatives`; the gravity
/// term G(max(phi_f, 0)), phi_f = (phi_{i-1} + phi_i)/2, contributes G'(phi_f)/2 to each cell
/// (one-sided at phi_f = 0, and 0 below). At an empty cell (phi = 0) all derivatives are the
/// upward one-sided ones (see `coupling`).
pub fn jacobian(
    model: &Model,
    grid: &Grid,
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
            let mut diag = cj;
            // + J_{k+1}/dz
            if k + 1 < n {
                let i = k + 1;
                let up = phi[volume_balance::upwind_cell(v, i)];
                jac.set(row, layout.v(i), volume_balance::carried(up) * inv_dz);
                let slope = v[i] * inv_dz;
                if v[i] < 0.0 {
                    jac.set(row, layout.phi(i), slope);
                } else {
                    diag += slope;
                }
            }
            // - J_k/dz
            if k >= 1 {
                let i = k;
                let up = phi[volume_balance::upwind_cell(v, i)];
                jac.set(row, layout.v(i), -volume_balance::carried(up) * inv_dz);
                let slope = v[i] * inv_dz;
                if v[i] < 0.0 {
                    diag -= slope;
                } else {
                    jac.set(row, layout.phi(i - 1), -slope);
                }
            }
            jac.set(row, row, diag);
        },
    );
}

/// The frame of every transport's Jacobian: gathers phi and v of `y` into the scratch `phi`,
/// `v`, lets `cell_row(jac, layout, k, phi, v, 1/dz)` write the row of cell k's volume balance,
/// then writes the velocity rows ([`velocity_rows`]).
pub(crate) fn with_cell_rows<J: BandSink>(
    model: &Model,
    grid: &Grid,
    y: &[f64],
    jac: &mut J,
    phi: &mut [f64],
    v: &mut [f64],
    mut cell_row: impl FnMut(&mut J, DaeLayout, usize, &[f64], &[f64], f64),
) {
    let layout = DaeLayout::new(grid.cells);
    layout.gather_phi(y, phi);
    layout.gather_v(y, v);
    let inv_dz = 1.0 / grid.dz;
    for k in 0..grid.cells {
        cell_row(jac, layout, k, phi, v, inv_dz);
    }
    velocity_rows(model, grid, phi, v, jac);
}

/// The velocity rows of dF/dy (the same for every transport): the derivatives of r_v_i with
/// respect to v_(i-1), v_i, v_(i+1) and the two cells beside face i. `phi` and `v` are the
/// gathered state (N and N+1 values).
pub(crate) fn velocity_rows(
    model: &Model,
    grid: &Grid,
    phi: &[f64],
    v: &[f64],
    jac: &mut impl BandSink,
) {
    let layout = DaeLayout::new(grid.cells);
    let n = grid.cells;
    let inv_dz = 1.0 / grid.dz;
    let inv_dz2 = inv_dz * inv_dz;
    // Each cell's stress terms serve both its faces: carried from one face to the next.
    let mut cell_below = model.cell_stress(volume_balance::present(phi[0]));
    for i in 1..n {
        let row = layout.v(i);
        let (below, above) = (phi[i - 1], phi[i]);
        // The couplings of the residual, which sees cells below the floor as empty.
        let (pb, pa) = (
            volume_balance::present(below),
            volume_balance::present(above),
        );
        let cell_above = model.cell_stress(pa);
        let ((c_up, dup_above, dup_below), (c_lo, dlo_below, dlo_above)) =
            face_couplings_with_derivatives(model, &cell_above, &cell_below, pa, pb);
        cell_below = cell_above;
        let dv_up = v[i + 1] - v[i];
        let dv_lo = v[i] - v[i - 1];
        let pf = 0.5 * (below + above);
        let dg = if pf >= 0.0 {
            0.5 * model.settling_speed_derivative(pf)
        } else {
            0.0
        };
        jac.set(row, row, 1.0 + (c_up + c_lo) * inv_dz2);
        if i + 1 < n {
            jac.set(row, layout.v(i + 1), -c_up * inv_dz2);
        }
        if i > 1 {
            jac.set(row, layout.v(i - 1), -c_lo * inv_dz2);
        }
        jac.set(
            row,
            layout.phi(i),
            -(dup_above * dv_up - dlo_above * dv_lo) * inv_dz2 + dg,
        );
        jac.set(
            row,
            layout.phi(i - 1),
            -(dup_below * dv_up - dlo_below * dv_lo) * inv_dz2 + dg,
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::discretisation::velocity::face_coefficients;
    use crate::physics::Params;

    /// The residual as first written, face by face with the model's own couplings
    /// ([`face_coefficients`]) and [`volume_balance::face_flux`].
    fn residual_reference(
        model: &Model,
        grid: &Grid,
        phi: &[f64],
        v: &[f64],
        yp: &[f64],
    ) -> Vec<f64> {
        let layout = DaeLayout::new(grid.cells);
        let (inv_dz, inv_dz2) = (1.0 / grid.dz, 1.0 / (grid.dz * grid.dz));
        let mut r = vec![0.0; layout.len()];
        for k in 0..grid.cells {
            let above = if k + 1 < grid.cells {
                volume_balance::face_flux(phi, v, k + 1)
            } else {
                0.0
            };
            let below = if k > 0 {
                volume_balance::face_flux(phi, v, k)
            } else {
                0.0
            };
            r[layout.phi(k)] = yp[layout.phi(k)] + (above - below) * inv_dz;
        }
        for i in 1..grid.cells {
            let f = face_coefficients(model, phi, i);
            let stress = f.upper * (v[i + 1] - v[i]) - f.lower * (v[i] - v[i - 1]);
            r[layout.v(i)] = v[i] - stress * inv_dz2 + f.gravity;
        }
        r
    }

    /// The residual on the velocity solve's vectorised coefficients is the model's, to
    /// round-off, on states with empty cells, small negative Newton iterates, both signs of v
    /// and a dense bed; the flux rows are the same bit for bit.
    #[test]
    fn the_residual_is_the_models_to_round_off() {
        for cells in [2usize, 3, 7, 64, 501] {
            let model = Model::new(&Params {
                cells,
                ..Params::default()
            });
            let grid = Grid::new(cells);
            let layout = DaeLayout::new(cells);
            let y: Vec<f64> = (0..layout.len())
                .map(|j| {
                    let x = (j as f64 * 0.731).sin();
                    if j % 2 == 0 {
                        match j % 10 {
                            0 => 0.0,
                            2 => -1e-12,
                            4 => 0.65,
                            _ => 0.3 + 0.2 * x,
                        }
                    } else {
                        -0.5 + 0.6 * x
                    }
                })
                .collect();
            let yp: Vec<f64> = (0..layout.len()).map(|j| (j as f64).cos()).collect();
            let (mut phi, mut v) = (vec![0.0; cells], vec![0.0; cells + 1]);
            layout.gather_phi(&y, &mut phi);
            layout.gather_v(&y, &mut v);
            let mut r = vec![f64::NAN; layout.len()];
            let mut coefficients = VelocityCoefficients::new(&grid);
            composed_residual(
                &model,
                &grid,
                &phi,
                &v,
                &yp,
                &mut r,
                |phi, v, i| volume_balance::carried(phi[volume_balance::upwind_cell(v, i)]),
                &mut coefficients,
                &mut (),
            );
            let reference = residual_reference(&model, &grid, &phi, &v, &yp);
            for (j, (a, b)) in r.iter().zip(&reference).enumerate() {
                if j % 2 == 0 {
                    assert_eq!(a.to_bits(), b.to_bits(), "N = {cells}, row {j}: {a} vs {b}");
                } else {
                    assert!(
                        (a - b).abs() <= 1e-12 * (1.0 + b.abs()),
                        "N = {cells}, row {j}: {a} vs {b}"
                    );
                }
            }
        }
    }
}
