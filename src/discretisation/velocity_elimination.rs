//! IDA's Newton system of the interleaved DAE ([`super::jacobian`]) solved with the face
//! velocities eliminated: what lets IDA reuse one factorisation over many steps, as CVODE does on
//! the reduced ODE.
//!
//! The Newton matrix dF/dy + cj dF/dy' in blocks of the cell values p and the face velocities w
//! (docs/model.md, "The DAE handed to SUNDIALS"; natural units, rows of phi in 1/t_s, rows of v in
//! v_s):
//!
//! ```text
//! [ A  B ] [p]   [b_p]    A = cj I + d(divergence of J)/dphi at fixed v   (N x N, band)
//! [ C  E ] [w] = [b_v]    B = dJ/dv / dz: (B w)_k = (f_(k+1) w_(k+1) - f_k w_k)/dz, f the face values
//!                         C = d r_v/dphi (two cells per face), E = d r_v/dv (tridiagonal)
//! ```
//!
//! r_v is linear in v, so E is the velocity operator of [`super::velocity`], cheap to form and
//! to factor (N - 1 unknowns, diagonally dominant). Eliminating w:
//! `S p = b_p - B E^-1 b_v` with the Schur complement `S = A - B E^-1 C = cj I - df/dphi`,
//! f the reduced ODE's rate (E^-1 C = -dv/dphi); then `w = E^-1 (b_v - C p)`.
//!
//! S is dense (E^-1 couples every face over the screening length); its band approximation is
//! CVODE's Newton matrix: the conservative difference quotients of the face fluxes
//! ([`ConservativeBandDq`], flux half-width `FLUX_HALFWIDTH`, whose zero column sums keep
//! every correction's colloid volume). S and C are formed at a setup, which IDA calls when
//! cj has changed by 25% or a Newton iteration failed; E and the face values in B are those of
//! the Newton iterate, recorded by the residual evaluated there just before each solve
//! ([`FaceLinearisation`]), so the velocities of each iterate are those of its cells to first
//! order. The correction of the cells is scaled by 2/(1 + cj/cj_setup) for the change
//! of cj since the setup (IDA's own rule for direct solvers, applied to the cells only: the
//! velocities then follow from the scaled cells).

use super::column::Column;
use super::conservative_dq::ConservativeBandDq;
use super::grid::Grid;
use super::jacobian::{velocity_rows, BandSink, DaeLayout, FaceRecord};
use super::state::StateError;
use super::transport::Transport;
use super::velocity::FaceFactors;
use crate::linalg::BandLu;
use crate::physics::Model;

/// A band matrix in the storage [`BandLu::factor`] reads: element (i, j) at
/// `data[j * ldim + smu + i - j]`.
#[derive(Clone, Debug)]
struct BandStore {
    data: Vec<f64>,
    smu: usize,
    ldim: usize,
}

impl BandStore {
    fn new(n: usize, half: usize) -> Self {
        let ldim = 2 * half + 1;
        Self {
            data: vec![0.0; n * ldim],
            smu: half,
            ldim,
        }
    }
}

impl BandSink for BandStore {
    #[inline]
    fn set(&mut self, row: usize, col: usize, value: f64) {
        self.data[col * self.ldim + self.smu + row - col] = value;
    }
}

/// The flux half-width of S's difference quotients ([`ConservativeBandDq`]; S pentadiagonal).
/// Half-width 1 against 0 (CVODE's default for upwind), default case, N = 1000, rtol 1e-6: to
/// t = 1e4 t_s 1029 setups and 744 Newton failures in 8587 steps, against 3814 and 1684 in 9636
/// (1.2 s against 1.6 s, single runs); to t = 4 at rtol 1e-8 alike (241 setups against 234).
/// Half-widths 2 and 3 gave nothing more (1030 and 1052 setups to 1e4 t_s); nor did the exact
/// dense S of the setup's state (the full analytic Jacobian factored, 1065 setups): what the
/// band misses between setups is the change of the state, not the far couplings.
const FLUX_HALFWIDTH: usize = 1;

/// Why a setup failed: both make IDA retry with a smaller step.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum SetupError {
    /// The reduced ODE cannot be evaluated at the iterate.
    #[error(transparent)]
    State(#[from] StateError),
    /// A zero pivot in the LU of S.
    #[error("the eliminated Newton matrix has a zero pivot in column {column}")]
    Singular {
        /// Column of the zero pivot.
        column: usize,
    },
}

/// The C block's two entries per face, d r_v_i/dphi_(i-1) and d r_v_i/dphi_i, from the analytic
/// velocity rows.
struct CellCouplings<'a> {
    below: &'a mut [f64],
    above: &'a mut [f64],
}

impl BandSink for CellCouplings<'_> {
    #[inline]
    fn set(&mut self, row: usize, col: usize, value: f64) {
        // Velocity rows are odd (v_i at 2i - 1), cell columns even (phi_k at 2k).
        if row % 2 == 1 && col % 2 == 0 {
            let (i, k) = (row.div_ceil(2), col / 2);
            if k + 1 == i {
                self.below[i] = value;
            } else if k == i {
                self.above[i] = value;
            }
        }
    }
}

/// A residual's couplings C+_i, C-_i (kept as C/dz^2) and face values f_i per interior face (N + 1
/// entries, walls unused).
#[derive(Clone, Debug)]
pub struct FaceLinearisation {
    /// C+/dz^2 and C-/dz^2 [-], as the velocity solve keeps them
    /// ([`super::velocity::VelocityCoefficients`]).
    upper: Vec<f64>,
    lower: Vec<f64>,
    values: Vec<f64>,
}

impl FaceRecord for FaceLinearisation {
    #[inline]
    fn face(&mut self, i: usize, (upper, lower): (f64, f64), value: f64) {
        self.upper[i] = upper;
        self.lower[i] = lower;
        self.values[i] = value;
    }
}

/// The eliminated Newton solve of one column: factors of a setup and workspace of the solves.
#[derive(Clone, Debug)]
pub struct VelocityElimination {
    model: Model,
    grid: Grid,
    /// The reduced ODE, for the difference quotients of S.
    column: Column,
    dq: ConservativeBandDq,
    band: BandStore,
    /// LU of S (pentadiagonal, reciprocal pivots kept).
    schur: BandLu<2, 5>,
    /// cj of the setup: S = cj_setup I - df/dphi.
    cj_setup: f64,
    /// C of the setup, per face (index i, walls unused).
    c_below: Vec<f64>,
    c_above: Vec<f64>,
    /// The setup's state: cells (N), faces (N + 1).
    phi: Vec<f64>,
    v: Vec<f64>,
    /// The factors of E (those of the latest residual), and the right-hand side of its solves,
    /// per face.
    e: FaceFactors,
    rhs: Vec<f64>,
    /// The latest residual's couplings and face values.
    face: FaceLinearisation,
    /// Right-hand sides and solutions: cells (N), faces (N + 1).
    p: Vec<f64>,
    w0: Vec<f64>,
    w: Vec<f64>,
}

impl VelocityElimination {
    /// Workspace for `model` on `grid` with `transport`'s fluxes.
    pub fn new(model: Model, grid: Grid, transport: Transport) -> Self {
        let n = grid.cells;
        let (half, _) = ConservativeBandDq::bandwidths(FLUX_HALFWIDTH);
        let mut column = Column::with_transport(model, n, transport);
        // IDA's Newton iterates may hold small negative values (admitted by the DAE).
        column.tolerate_negative = true;
        let faces = vec![0.0; n + 1];
        Self {
            model,
            grid,
            column,
            dq: ConservativeBandDq::new(n, FLUX_HALFWIDTH),
            band: BandStore::new(n, half),
            schur: BandLu::new(n),
            cj_setup: 0.0,
            c_below: faces.clone(),
            c_above: faces.clone(),
            phi: vec![0.0; n],
            v: faces.clone(),
            e: FaceFactors::new(n + 1),
            rhs: faces.clone(),
            face: FaceLinearisation {
                upper: faces.clone(),
                lower: faces.clone(),
                values: faces.clone(),
            },
            p: vec![0.0; n],
            w0: faces.clone(),
            w: faces,
        }
    }

    /// Forms and factors S at the state `y` (interleaved) for `cj`, and keeps C of `y`.
    pub fn setup(&mut self, y: &[f64], cj: f64) -> Result<(), SetupError> {
        let layout = DaeLayout::new(self.grid.cells);
        layout.gather_phi(y, &mut self.phi);
        layout.gather_v(y, &mut self.v);
        self.band.data.fill(0.0);
        self.dq
            .assemble(&mut self.column, &self.phi, &mut self.band)?;
        // S = cj I - df/dphi.
        for x in self.band.data.iter_mut() {
            *x = -*x;
        }
        let (smu, ldim) = (self.band.smu, self.band.ldim);
        for k in 0..self.grid.cells {
            self.band.data[k * ldim + smu] += cj;
        }
        self.schur
            .factor(&self.band.data, self.band.smu, self.band.ldim)
            .map_err(|k| SetupError::Singular { column: k - 1 })?;
        self.schur.keep_reciprocal_pivots();
        self.cj_setup = cj;
        self.c_below.fill(0.0);
        self.c_above.fill(0.0);
        velocity_rows(
            &self.model,
            &self.grid,
            &self.phi,
            &self.v,
            &mut CellCouplings {
                below: &mut self.c_below,
                above: &mut self.c_above,
            },
        );
        Ok(())
    }

    /// The recorder of the residual whose state the next [`Self::solve`] linearises at: E and
    /// the face values in B are those of the latest residual evaluation.
    pub fn linearisation(&mut self) -> &mut FaceLinearisation {
        &mut self.face
    }

    /// Solves the Newton system for the right-hand side `b` (interleaved, overwritten by the
    /// solution) with E and the face values of the latest residual evaluation
    /// ([`Self::linearisation`]) and the factors of the last [`Self::setup`], for IDA's current
    /// `cj`.
    pub fn solve(&mut self, cj: f64, b: &mut [f64]) {
        let n = self.grid.cells;
        assert_eq!(b.len(), DaeLayout::new(n).len());
        let face = &self.face;
        // E is the same for both solves: factored once.
        self.e.factor(&face.lower, &face.upper);
        // w0 = E^-1 b_v (b = [phi_0, v_1, phi_1, ..., v_(N-1), phi_(N-1)]).
        for (r, pair) in self.rhs[1..n].iter_mut().zip(b.chunks_exact(2)) {
            *r = pair[1];
        }
        self.e
            .solve((&face.lower, &face.upper, &self.rhs), &mut self.w0);
        // S p = b_p - B w0: (B w0)_k = (J_(k+1) - J_k)/dz with J_i = f_i w0_i, J = 0 on the
        // walls (w0 is 0 there).
        let inv_dz = 1.0 / self.grid.dz;
        let flux = |i: usize| face.values[i] * self.w0[i];
        let mut below = 0.0;
        for (k, (p, pair)) in self.p[..n - 1]
            .iter_mut()
            .zip(b.chunks_exact(2))
            .enumerate()
        {
            let above = flux(k + 1);
            *p = pair[0] - (above - below) * inv_dz;
            below = above;
        }
        self.p[n - 1] = b[2 * n - 2] + below * inv_dz;
        self.schur.solve_by_reciprocals(&mut self.p);
        let scale = 2.0 / (1.0 + cj / self.cj_setup);
        if scale != 1.0 {
            for x in self.p.iter_mut() {
                *x *= scale;
            }
        }
        // w = w0 - E^-1 C p.
        for (i, r) in self.rhs.iter_mut().enumerate().take(n).skip(1) {
            *r = self.c_below[i] * self.p[i - 1] + self.c_above[i] * self.p[i];
        }
        self.e
            .solve((&face.lower, &face.upper, &self.rhs), &mut self.w);
        b[2 * n - 2] = self.p[n - 1];
        for (((pair, &p), &w0), &w) in b
            .chunks_exact_mut(2)
            .zip(&self.p[..n - 1])
            .zip(&self.w0[1..n])
            .zip(&self.w[1..n])
        {
            pair[0] = p;
            pair[1] = w0 - w;
        }
    }
}
