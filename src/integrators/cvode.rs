//! CVODE on the reduced ODE d(phi)/dt = f(phi) of the column (docs/model.md, "The DAE handed to
//! SUNDIALS"), where f solves the tridiagonal velocity problem inside ([`Column::rate`]).
//!
//! BDF with Newton iterations. The exact Jacobian df/dphi is dense (the velocity at one face
//! depends on phi everywhere, decaying over the screening length zeta), so the Newton matrix is
//! approximated: either SUNDIALS' banded difference quotients over chosen half-bandwidths, or
//! matrix-free GMRES (exact Jacobian-vector products by differences of f) preconditioned by the
//! same band, or (the default, measured best: [`CvodeSolver::DEFAULT_LINEAR`]) a band of
//! difference quotients of the face fluxes that keeps the conservation of sum(phi) exact in every
//! Newton iteration ([`ConservativeBandDq`]). Driven like
//! IDA: one-step mode with stop times at the outputs, root function phi_top - phi0/2 for T_d.

use super::driver;
use super::fault::InjectedFault;
use super::ida::{output_velocities, recoverable, solve_error, ColumnSolver, SundialsStepper};
use super::packing_gap::{self, GapWeights};
use super::{Failure, Integrator, SolveError, SolverStats, Span};
use crate::discretisation::ConservativeBandDq;
use crate::discretisation::{Column, Transport};
use crate::sundials::{
    BandFactorisation, BandMut, CallbackError, CallbackResult, Counters, Cvode, CvodeConfig,
    CvodeLinearSolver, OdeSystem,
};

/// The linear solver of CVODE's Newton iteration on the column.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CvodeLinear {
    /// Band LU on [`ConservativeBandDq`]: difference quotients of the face fluxes over
    /// `flux_halfwidth` faces, divided exactly, so that every Newton correction conserves
    /// sum(phi).
    ConservativeBand {
        /// Flux half-width b (df/dphi then has half-bandwidths b + 1).
        flux_halfwidth: usize,
    },
    /// Band LU on SUNDIALS' own difference quotients of f over half-bandwidths (mu, ml).
    SundialsBand {
        /// Upper half-bandwidth.
        mu: usize,
        /// Lower half-bandwidth.
        ml: usize,
    },
    /// Matrix-free SPGMR with SUNDIALS' band preconditioner (CVBandPrecInit).
    Spgmr {
        /// Upper half-bandwidth of the preconditioner.
        mu: usize,
        /// Lower half-bandwidth of the preconditioner.
        ml: usize,
        /// Krylov dimension (0: SUNDIALS' default, 5).
        maxl: usize,
    },
}

impl CvodeLinear {
    /// This solver with its flux band wide enough for `transport`'s stencil: a MUSCL face value
    /// depends on the cells beside its upwind cell, so the conservative band needs flux
    /// half-width >= 1 (df/dphi pentadiagonal) to hold the local part of the Jacobian. WENO5's
    /// stencil reaches two cells, but half-width 1 is enough for the Newton iteration: default
    /// case, N = 2000 to t = 4 t_s, rtol 1e-8: 36523 steps in 6.7 s against 36450 in 10.6 s with
    /// half-width 2 (half-width 0: 37989 steps, 6.6 s); single runs, h(4) alike to 1e-8.
    pub fn widened_for(self, transport: Transport) -> Self {
        match self {
            CvodeLinear::ConservativeBand { flux_halfwidth } => CvodeLinear::ConservativeBand {
                flux_halfwidth: flux_halfwidth.max(transport.stencil_halfwidth().min(1)),
            },
            other => other,
        }
    }

    pub(crate) fn sundials(self) -> CvodeLinearSolver {
        match self {
            CvodeLinear::ConservativeBand { flux_halfwidth } => {
                let (mu, ml) = ConservativeBandDq::bandwidths(flux_halfwidth);
                CvodeLinearSolver::BandUser { mu, ml }
            }
            CvodeLinear::SundialsBand { mu, ml } => CvodeLinearSolver::BandDq { mu, ml },
            CvodeLinear::Spgmr { mu, ml, maxl } => {
                CvodeLinearSolver::SpgmrBandPrec { mu, ml, maxl }
            }
        }
    }
}

/// CVODE with a banded or Krylov linear solver.
#[derive(Clone, Debug, PartialEq)]
pub struct CvodeSolver {
    /// Scalar relative tolerance.
    pub rtol: f64,
    /// Absolute tolerance on phi [-].
    pub atol: f64,
    /// Step budget.
    pub max_steps: u64,
    /// The Newton linear solver.
    pub linear: CvodeLinear,
    /// Which band LU factors the Newton matrix (SUNDIALS' own only for benchmarks).
    pub band_lu: BandFactorisation,
    /// Keep phi >= -(a few) atol at the source ([`Self::NEWTON_COEF`],
    /// [`Self::cell_atol`]); `false` gives SUNDIALS' defaults and the scalar `atol` (for
    /// comparisons only).
    pub positivity: bool,
    /// Cap each cell's local-error tolerance at this fraction of its gap to maximum packing,
    /// phi_m - phi_k, through error weights of our own (CVodeWFtolerances,
    /// [`super::packing_gap`], as [`super::IdaSolver::packing_gap_fraction`]); `None` leaves
    /// CVODE's `1/(rtol |phi| + atol)`. Far from packing the two are the same bit for bit.
    pub packing_gap_fraction: Option<f64>,
    /// Test-only fault injection: the right-hand side fails, fatally, at every t >= the
    /// fault's time ([`super::fault`]); None in every real run.
    pub fault: Option<InjectedFault>,
}

impl CvodeSolver {
    /// Safety factor of CVODE's Newton convergence test (CVodeSetNonlinConvCoef; SUNDIALS'
    /// default 0.1).
    ///
    /// Why: CVODE undershot phi to -8.0e-9 = -80 atol by t = 200 t_s (default case,
    /// N = 1000, rtol 1e-8, atol 1e-10; examples/negativity.rs). The negative values are
    /// step-to-step oscillations of +-1e-9 in the few near-empty cells at the top of the
    /// settling bed (the cell that is emptying and the two or three above it), not in the bed or
    /// the supernatant. Their source is the Newton iteration: its matrix is the banded part of a
    /// dense df/dphi (the velocity couples all cells), so it converges only linearly, and with
    /// the default factor CVODE accepts iterates whose remaining error in those cells (weighted
    /// by 1/atol there, 1/(rtol phi + atol) in the bed) is a sizeable part of the error test;
    /// measured 382 error-test failures to t = 200 t_s with 0.1, 5 with 0.01. With 0.01:
    /// phi_min -1.0e-9, 46% fewer steps, 26% fewer rhs evaluations; 0.003 and 0.001 gain
    /// nothing more (the rest is the error test, see [`Self::cell_atol`]).
    pub const NEWTON_COEF: f64 = 0.01;

    /// Cells up to which the absolute tolerance is passed unchanged ([`Self::cell_atol`]).
    pub const ATOL_CELLS: f64 = 100.0;

    /// The absolute tolerance per cell handed to CVODE for `atol` on `cells` cells:
    /// atol min(1, sqrt(100 / N)) [-].
    ///
    /// Why: CVODE's error test bounds a weighted RMS over all N cells, so a local error that
    /// lives in m cells may reach sqrt(N / m) atol in each; at the emptying front m is a few
    /// cells. Scaling atol by sqrt(100 / N) caps that dilution at 100 cells. Measured on the
    /// default case, N = 1000, rtol 1e-8, with [`Self::NEWTON_COEF`]: phi_min -3.2 to -7.6 atol
    /// at t = 4 and t = 200 t_s (it depends on the step sequence, so on the output times),
    /// against -19 and -10 atol without the scaling; at N = 4000, t = 4: -13 atol (old
    /// settings: -190 atol), so the dilution is capped, not removed; rhs
    /// evaluations +5% at t = 4 and -17% at t = 200 against the old defaults, h(4) and h(200)
    /// changed by 5e-10 and 4e-10 relative. atol sqrt(1/N) (a bound per cell) costs +41% rhs
    /// evaluations at t = 4. Rejected: an outflow max(phi, 0) (a negative cell cannot drain)
    /// froze the undershoots instead of letting upwind transport decay them (-9.2e-7 at t =
    /// 200); CVodeSetConstraints projects onto phi = 0 and so adds mass (1.6e-8).
    pub fn cell_atol(atol: f64, cells: usize) -> f64 {
        atol * (Self::ATOL_CELLS / cells as f64).sqrt().min(1.0)
    }

    /// The default linear solver: band LU on the conservative flux difference quotients with
    /// flux half-width 0 (df/dphi tridiagonal, 2 velocity solves per Jacobian); the
    /// alternatives measured are in `docs/performance.md`.
    pub const DEFAULT_LINEAR: CvodeLinear = CvodeLinear::ConservativeBand { flux_halfwidth: 0 };

    /// The defaults of a run with tolerances `rtol`, `atol`.
    pub fn new(rtol: f64, atol: f64) -> Self {
        Self {
            rtol,
            atol,
            max_steps: 10_000_000,
            linear: Self::DEFAULT_LINEAR,
            band_lu: BandFactorisation::default(),
            positivity: true,
            packing_gap_fraction: Some(packing_gap::DEFAULT_GAP_FRACTION),
            fault: None,
        }
    }
}

impl Default for CvodeSolver {
    fn default() -> Self {
        Self::new(1e-6, 1e-10)
    }
}

/// The column as an [`OdeSystem`].
#[derive(Debug)]
pub struct ColumnOde {
    column: Column,
    dq: Option<ConservativeBandDq>,
    rejected: u64,
    scrubbed: Vec<f64>,
    /// The error weights, where CVODE's own are replaced ([`CvodeSolver::packing_gap_fraction`]).
    weights: Option<GapWeights>,
    /// Fault injection ([`CvodeSolver::fault`]).
    fault: Option<InjectedFault>,
}

impl ColumnOde {
    /// The column (a clone with `tolerate_negative` set, as [`CvodeSolver`] makes it) as an ODE
    /// with the Newton matrix of `linear` (already widened for the column's transport), for the
    /// sensitivity runs of [`crate::sensitivity`].
    pub(crate) fn for_sensitivities(column: Column, linear: CvodeLinear) -> Self {
        let dq = match linear {
            CvodeLinear::ConservativeBand { flux_halfwidth } => {
                Some(ConservativeBandDq::new(column.grid.cells, flux_halfwidth))
            }
            _ => None,
        };
        let cells = column.grid.cells;
        Self {
            column,
            dq,
            rejected: 0,
            scrubbed: Vec::with_capacity(cells),
            weights: None,
            fault: None,
        }
    }

    /// The column, to change its model between evaluations.
    pub(crate) fn column_mut(&mut self) -> &mut Column {
        &mut self.column
    }

    /// Trial states the column rejected.
    pub(crate) fn rejected(&self) -> u64 {
        self.rejected
    }

    /// `y` with subnormal values replaced by zero (a copy only when there are any).
    ///
    /// Why: CVODE's iterates of emptying cells decay into subnormals, which once overflowed a
    /// quotient of the velocity solve (measured: CVODE failed at t = 1.8 t_s on the default case
    /// without flushing) and still cost a microcode assist per operation. The velocity solve now
    /// drops cells below 2^-300 itself (`VelocitySolver::solve`), and a cell below that floor
    /// carries no flux (`volume_balance::carried`), so the state stops decaying near 1e-91: this
    /// is a last guard for a Newton iterate. The change is below 2.2e-308, far below every
    /// tolerance.
    fn scrub<'a>(scrubbed: &'a mut Vec<f64>, y: &'a [f64]) -> &'a [f64] {
        let tiny = |p: f64| p != 0.0 && p.abs() < f64::MIN_POSITIVE;
        if !y.iter().any(|&p| tiny(p)) {
            return y;
        }
        scrubbed.clear();
        scrubbed.extend(y.iter().map(|&p| if tiny(p) { 0.0 } else { p }));
        scrubbed
    }
}

impl OdeSystem for ColumnOde {
    /// d(phi)/dt; a trial state at or above phi_m (or NaN) is a recoverable failure, small
    /// negative Newton iterates are admitted (`Column::tolerate_negative`).
    fn rhs(&mut self, t: f64, y: &[f64], ydot: &mut [f64]) -> CallbackResult {
        if let Some(fault) = self.fault.and_then(|f| f.due(t)) {
            return Err(CallbackError::Fatal(fault));
        }
        let y = Self::scrub(&mut self.scrubbed, y);
        self.column.rate(y, ydot).map_err(|e| {
            self.rejected += 1;
            recoverable(e)
        })
    }

    fn jacobian(
        &mut self,
        _t: f64,
        y: &[f64],
        _fy: &[f64],
        jac: &mut BandMut<'_>,
    ) -> CallbackResult {
        let dq = self
            .dq
            .as_mut()
            .expect("BandUser is only configured with a ConservativeBandDq");
        let y = Self::scrub(&mut self.scrubbed, y);
        dq.assemble(&mut self.column, y, jac).map_err(|e| {
            self.rejected += 1;
            recoverable(e)
        })
    }

    fn roots(&mut self, _t: f64, y: &[f64], g: &mut [f64]) -> CallbackResult {
        g[0] = self.column.delay_indicator(y);
        Ok(())
    }

    fn error_weights(&mut self, y: &[f64], ewt: &mut [f64]) -> CallbackResult {
        let weights = self.weights.ok_or_else(|| {
            CallbackError::Fatal("CVODE asked for error weights the column was not given".into())
        })?;
        weights.fill_cells(y, ewt);
        Ok(())
    }
}

impl ColumnSolver for Cvode<ColumnOde> {
    fn gather(&mut self, phi: &mut [f64], _v: &mut [f64]) {
        // Reported with subnormals as zero (as the explicit solver does), see ColumnOde::scrub.
        for (p, &y) in phi.iter_mut().zip(self.y()) {
            *p = if y.abs() < f64::MIN_POSITIVE { 0.0 } else { y };
        }
    }
    /// The velocities of an accepted state, solved when asked (at the outputs only): phi is
    /// within [0, phi_m) up to tiny negative values the column tolerates; a state outside that
    /// is an error, never zeros.
    fn velocity<'a>(&'a mut self, phi: &[f64], _v: &'a [f64]) -> Result<&'a [f64], SolveError> {
        let t = self.current_time();
        let system = self.system().map_err(solve_error)?;
        output_velocities(&mut system.column, phi, t)
    }
    fn delay_indicator(&mut self, phi: &[f64]) -> Result<f64, SolveError> {
        let system = self.system().map_err(solve_error)?;
        Ok(system.column.delay_indicator(phi))
    }
    fn counters(&self) -> Counters {
        Cvode::counters(self)
    }
    fn rejected(&mut self) -> u64 {
        self.system().map_or(0, |s| s.rejected)
    }
}

impl Integrator for CvodeSolver {
    fn name(&self) -> &'static str {
        "cvode"
    }

    fn run(&mut self, column: &mut Column, span: Span<'_>) -> Result<SolverStats, Box<Failure>> {
        let phi = &*span.phi;
        let krylov = matches!(self.linear, CvodeLinear::Spgmr { .. });
        let linear = self.linear.widened_for(column.transport());
        let dq = match linear {
            CvodeLinear::ConservativeBand { flux_halfwidth } => {
                Some(ConservativeBandDq::new(phi.len(), flux_halfwidth))
            }
            _ => None,
        };
        let mut inner = column.clone();
        inner.tolerate_negative = true;
        let (atol, nonlin_conv_coef) = if self.positivity {
            (
                Self::cell_atol(self.atol, phi.len()),
                Some(Self::NEWTON_COEF),
            )
        } else {
            (self.atol, None)
        };
        let cfg = CvodeConfig {
            rtol: self.rtol,
            atol: vec![atol; phi.len()],
            linear: linear.sundials(),
            band_lu: self.band_lu,
            roots: 1,
            root_direction: Some(vec![-1]),
            max_step: None,
            nonlin_conv_coef,
        };
        let weights = self.packing_gap_fraction.map(|fraction| GapWeights {
            rtol: self.rtol,
            atol,
            velocity_atol: 0.0,
            fraction,
            phi_m: inner.model.phi_m,
        });
        let system = ColumnOde {
            column: inner,
            dq,
            rejected: 0,
            scrubbed: Vec::with_capacity(phi.len()),
            weights,
            fault: self.fault,
        };
        let mut cvode = Cvode::new(system, span.t0, phi, &cfg)
            .map_err(|e| span.failed_at_start(solve_error(e)))?;
        if weights.is_some() {
            cvode
                .use_error_weights()
                .map_err(|e| span.failed_at_start(solve_error(e)))?;
        }
        let stepper = SundialsStepper::new(cvode, phi.len(), krylov);
        driver::integrate(stepper, span, self.max_steps, SundialsStepper::finish)
    }
}
