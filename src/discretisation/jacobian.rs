//! The semi-explicit index-1 DAE of the column (MODEL.md, "The DAE handed to SUNDIALS"): its
//! interleaved unknowns, its residual and its analytic banded Jacobian.
//!
//! Unknowns (natural units): phi_k in the N cells (differential) and the interior face
//! velocities v_1..v_{N-1} [v_s] (algebraic; v_0 = v_N = 0 on the walls are not unknowns),
//! interleaved as `y = [phi_0, v_1, phi_1, v_2, ..., v_{N-1}, phi_{N-1}]` (length 2N - 1), so
//! phi_k is at 2k and v_i at 2i - 1. Each residual couples only unknowns within two places of
//! its own, so dF/dy + cj dF/dy' is a band matrix with half-bandwidths mu = ml = 2.
//!
//! Residuals (row of phi_k and of v_i):
//! - `r_phi_k = phi'_k + (J_{k+1} - J_k)/dz` [1/t_s], with upwind fluxes J_i = v_i phi_up(i)
//!   (the cell above when v_i < 0, [`super::volume_balance`]); J_0 = J_N = 0.
//! - `r_v_i = v_i - [C+_i (v_{i+1} - v_i) - C-_i (v_i - v_{i-1})]/dz^2 + G(phi_f)` [v_s], the
//!   velocity equation of [`super::velocity`] at face i, with C+-_i from
//!   [`crate::physics::Model::face_coupling`] and G the closed-form settling speed. It is kept in
//!   units of v_s (same as its unknown, diagonal >= 1): a residual scale does not change the
//!   Newton corrections of a direct band solve, and v ~ phi ~ O(1) share one absolute tolerance.

use super::grid::Grid;
use super::velocity::face_coefficients;
use super::volume_balance;
use crate::physics::closures::CellStress;
use crate::physics::Model;

/// Half-bandwidths (upper, lower) of the interleaved Jacobian.
pub const BANDWIDTHS: (usize, usize) = (2, 2);

/// Receives, face by face, the terms of the Newton matrix that a residual evaluation computes
/// anyway: the couplings C+_i, C-_i [H^2] of the velocity row of interior face i and its face
/// value f_i = dJ_i/dv_i (the residual's, bit for bit). The velocity elimination
/// ([`super::velocity_elimination`]) solves with them at the latest residual's state.
pub trait FaceRecord {
    /// Face i's couplings (C+_i, C-_i) and face value f_i.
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
        for (k, p) in phi.iter_mut().enumerate() {
            *p = y[2 * k];
        }
    }

    /// Copies the N+1 face velocities (walls 0) out of `y`.
    pub fn gather_v(&self, y: &[f64], v: &mut [f64]) {
        let n = self.cells;
        v[0] = 0.0;
        v[n] = 0.0;
        for (i, vi) in v.iter_mut().enumerate().take(n).skip(1) {
            *vi = y[2 * i - 1];
        }
    }

    /// Builds y from cell values and face velocities (N+1, the walls ignored).
    pub fn scatter(&self, phi: &[f64], v: &[f64], y: &mut [f64]) {
        for (k, &p) in phi.iter().enumerate() {
            y[2 * k] = p;
        }
        for i in 1..self.cells {
            y[2 * i - 1] = v[i];
        }
    }

    /// 1 for differential unknowns (phi), 0 for algebraic ones (v), as IDASetId wants.
    pub fn differential_id(&self) -> Vec<f64> {
        (0..self.len())
            .map(|j| if j % 2 == 0 { 1.0 } else { 0.0 })
            .collect()
    }
}

/// Writes the DAE residual, reading y in place.
///
/// One pass over the faces with the values of the cell below carried over (phi, its clamped
/// value, Lam/phi, v and J of the previous face), so each cell's Lam/phi (two square roots and
/// a division) is evaluated once instead of twice, and no derivative is computed. The
/// arithmetic is exactly that of [`face_coefficients`] and [`volume_balance::face_flux`]
/// (a unit test checks it bit for bit against the old, composed form). Measured side by side at
/// N = 1e4: 9.4 ns per cell against 27.9 for the composed form.
pub fn residual(model: &Model, grid: &Grid, y: &[f64], yp: &[f64], r: &mut [f64]) {
    residual_recorded(model, grid, y, yp, r, &mut ());
}

/// [`residual`], with each interior face's couplings and face value given to `record`.
pub fn residual_recorded(
    model: &Model,
    grid: &Grid,
    y: &[f64],
    yp: &[f64],
    r: &mut [f64],
    record: &mut impl FaceRecord,
) {
    let n = grid.cells;
    let len = DaeLayout::new(n).len();
    let (y, yp, r) = (&y[..len], &yp[..len], &mut r[..len]);
    let inv_dz = 1.0 / grid.dz;
    let inv_dz2 = inv_dz * inv_dz;
    // Carried from face i-1 to face i: the cell below (i-1), v_{i-1}, J_{i-1}, and v_i.
    let mut below = y[0];
    let mut pb = volume_balance::present(below);
    let mut l_below = model.lam_over_phi(pb);
    let mut v_lo = 0.0; // v_0 = 0 (wall)
    let mut j_lo = 0.0; // J_0 = 0
    let mut v_i = y[1];
    for i in 1..n {
        let above = y[2 * i];
        let pa = volume_balance::present(above);
        let l_above = model.lam_over_phi(pa);
        let v_up = if i + 1 < n { y[2 * i + 1] } else { 0.0 };
        // Upwind flux through face i, and the volume balance of cell i-1.
        let face = volume_balance::carried(if v_i < 0.0 { above } else { below });
        let j_i = v_i * face;
        r[2 * i - 2] = yp[2 * i - 2] + (j_i - j_lo) * inv_dz;
        // The velocity equation at face i.
        let (c_up, c_lo) = model.face_couplings(pa, pb, l_above, l_below);
        record.face(i, (c_up, c_lo), face);
        let gravity = model.settling_speed((0.5 * (below + above)).max(0.0));
        let stress = c_up * (v_up - v_i) - c_lo * (v_i - v_lo);
        r[2 * i - 1] = v_i - stress * inv_dz2 + gravity;
        below = above;
        pb = pa;
        l_below = l_above;
        v_lo = v_i;
        v_i = v_up;
        j_lo = j_i;
    }
    // The top cell: J_N = 0.
    r[2 * n - 2] = yp[2 * n - 2] + (0.0 - j_lo) * inv_dz;
}

/// The residual from the gathered state `phi` (N) and `v` (N+1), with the flux J_i = v_i f_i of
/// interior face i from the face value `f_i = face(phi, v, i)` (the transport's), J = 0 on the
/// walls; each face's couplings and value go to `record`.
#[allow(clippy::too_many_arguments)]
pub(crate) fn composed_residual(
    model: &Model,
    grid: &Grid,
    phi: &[f64],
    v: &[f64],
    yp: &[f64],
    r: &mut [f64],
    face: impl Fn(&[f64], &[f64], usize) -> f64,
    record: &mut impl FaceRecord,
) {
    let layout = DaeLayout::new(grid.cells);
    let n = grid.cells;
    let inv_dz = 1.0 / grid.dz;
    let inv_dz2 = inv_dz * inv_dz;
    let mut below = 0.0; // J_0
    for k in 0..n {
        let above = if k + 1 < n {
            let i = k + 1;
            let f_i = face(phi, v, i);
            // The velocity row of face i (the same for every transport).
            let f = face_coefficients(model, phi, i);
            let stress = f.upper * (v[i + 1] - v[i]) - f.lower * (v[i] - v[i - 1]);
            r[layout.v(i)] = v[i] - stress * inv_dz2 + f.gravity;
            record.face(i, (f.upper, f.lower), f_i);
            v[i] * f_i
        } else {
            0.0
        };
        r[layout.phi(k)] = yp[layout.phi(k)] + (above - below) * inv_dz;
        below = above;
    }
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
/// The cells are seen as [`residual`] sees them (`volume_balance::present`).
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
/// (MODEL.md, "Limits"; A = G/k0^2). Evaluating at the smallest normal phi_b gives exactly that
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

/// Writes dF/dy + cj dF/dy' of [`residual`] into `jac`; `phi` and `v` are scratch.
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

    /// The residual as first written (gather, then [`volume_balance::face_flux`] and
    /// [`face_coefficients`] per face): the reference the fused [`residual`] must equal bit for
    /// bit.
    fn residual_reference(
        model: &Model,
        grid: &Grid,
        y: &[f64],
        yp: &[f64],
        r: &mut [f64],
        phi: &mut [f64],
        v: &mut [f64],
    ) {
        let layout = DaeLayout::new(grid.cells);
        layout.gather_phi(y, phi);
        layout.gather_v(y, v);
        composed_residual(
            model,
            grid,
            phi,
            v,
            yp,
            r,
            |phi, v, i| volume_balance::carried(phi[volume_balance::upwind_cell(v, i)]),
            &mut (),
        );
    }
    use crate::physics::Params;

    /// The fused residual is the reference residual, bit for bit, on states with empty cells,
    /// small negative Newton iterates, both signs of v and a dense bed.
    #[test]
    fn fused_residual_equals_the_reference_bit_for_bit() {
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
            let mut r1 = vec![f64::NAN; layout.len()];
            let mut r2 = vec![f64::NAN; layout.len()];
            let (mut p, mut v) = (vec![0.0; cells], vec![0.0; cells + 1]);
            residual(&model, &grid, &y, &yp, &mut r1);
            residual_reference(&model, &grid, &y, &yp, &mut r2, &mut p, &mut v);
            for (j, (a, b)) in r1.iter().zip(&r2).enumerate() {
                assert_eq!(a.to_bits(), b.to_bits(), "N = {cells}, row {j}: {a} vs {b}");
            }
        }
    }
}
