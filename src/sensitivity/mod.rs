//! Forward sensitivities of the column and of the interface height h(t) with respect to the
//! model's parameters in natural units, by CVODES on the reduced ODE
//! d(phi)/dt = f(phi; p) of the CVODE backend ([`crate::integrators::cvode`]).
//!
//! # Parameters
//! In natural units (length H, speed v_s, time t_s) the dynamics depend on three numbers only
//! (docs/model.md, "Useful facts"):
//! - phi0, through the initial condition phi(z, 0) = phi0 alone (f does not contain it): its
//!   sensitivity starts at 1 in every cell and has no forcing. It also sets the interface level
//!   phi0/2, which [`interface_sensitivity`] accounts for.
//! - phi_m, through s = 1 - phi/phi_m in the permeability, the settling speed and lambda.
//! - ell, the stress length: ell^2 = 9 z_max U (1 - e^-U) (l_R/H)^2 / k0^2 = B / k0^2 with the
//!   stress prefactor B of [`Model`]. U, z_max, l_R and k0 enter only through it (k0 cancels from
//!   the gravity term and appears in F = (1 - phi) s^3 / (k0^2 phi) only beside Lam, which is
//!   proportional to B), so a sensitivity to any of them is the chain rule on ell, and two of
//!   them are never separately identifiable. The column is evaluated at B = (ell k0)^2 with the
//!   case's own k0, which reproduces every coefficient of the velocity solve.
//!
//! # Method
//! Analytic sensitivity right-hand sides by default ([`SensRhs::Analytic`]; MUSCL, whose analytic
//! ones are no faster, takes the difference quotients:
//! [`SensitivitySolver::for_transport`]): ds/dt =
//! (df/dphi) s + df/dp from [`RateTangent`], i.e. the DAE's analytic Jacobian (the one IDA
//! uses) with the velocity eliminated by one tridiagonal solve per parameter, and the velocity
//! rows' derivatives in phi_m and B = (ell k0)^2 (exact: the couplings are proportional to B).
//! SUNDIALS' centred difference quotients (CVodeSetSensParams with pbar = |p|: 2 evaluations of
//! f per sensitivity per corrector iteration) stay available ([`SensitivitySolver::rhs`]).
//! Sensitivities are in the local error test (CVodeSetSensErrCon), with their absolute tolerance
//! on the scaled sensitivity p dphi/dp ([`SensitivitySolver::SCALED_ATOL`], not
//! CVodeSensEEtolerances: measured there). The right-hand side reads the parameter array CVODES
//! holds ([`crate::sundials::ParametricOdeSystem`]) and applies it to the column before each
//! evaluation. Newton matrix, state tolerances, the per-cell atol and the Newton coefficient are
//! the CVODE backend's ([`CvodeSolver`]).
//!
//! Measured (tests/sensitivity.rs, N = 120; examples/sensitivity_cost.rs, default case to
//! t = 4, rtol 1e-8):
//! - Both agree with central differences of full runs: upwind to 1.4e-5 of each parameter's
//!   largest |dh/dp| (the differences' own truncation error); MUSCL's limiter makes f only
//!   piecewise smooth, and both agree to 3e-4 to 5e-4 (van Leer, van Albada;
//!   [`unchecked_scheme_warning`]): that is the full runs' non-smoothness, not the quotients'.
//! - Mass: the analytic rates are differences of face-flux tangents, so mean(dphi/dphi0) stays 1
//!   to 6e-16; the quotients drift by 2e-10 by t = 2 (their round-off eps |J|/dz is divided by
//!   an increment of one error-weight unit).
//! - Cost: that round-off noise also drives the error test: the quotients take 1.7x (N = 200)
//!   to 4.6x (N = 1000) the plain run's steps, the analytic form 1.1-1.3x (N = 1000: 3.1-3.8 s
//!   against 5.1-6.5 s); see `examples/sensitivity_cost.rs` for the wall-time ratios.

pub mod identifiability;
mod material;

pub use identifiability::Identifiability;

use crate::discretisation::jacobian::Coefficient;
use crate::discretisation::tangent::RateTangent;
use crate::discretisation::{Column, Grid};
use crate::integrators::cvode::{ColumnOde, CvodeLinear};
use crate::integrators::CvodeSolver;
use crate::observables::interface::{crossing, Crossing};
use crate::observables::interface_height;
use crate::physics::Model;
use crate::sundials::{BandFactorisation, Counters};
use crate::sundials::{
    BandMut, CallbackError, CallbackResult, CvodeConfig, CvodesSens, ParametricOdeSystem,
    SensConfig, SensCounters, SensMethod, SensRhs, SensTolerances, SundialsError,
};
use serde::Serialize;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// A model parameter in natural units that sensitivities can be taken with respect to.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Parameter {
    /// Initial volume fraction phi0 [-].
    Phi0,
    /// Maximum packing fraction phi_m [-].
    PhiM,
    /// Stress length ell = sqrt(B)/k0 \[H\] ([`ell`]).
    Ell,
}

impl Parameter {
    /// Every parameter, in the order of the parameter array the right-hand side reads.
    pub const ALL: [Parameter; 3] = [Parameter::Phi0, Parameter::PhiM, Parameter::Ell];

    /// Its index in the parameter array.
    pub fn index(self) -> usize {
        match self {
            Parameter::Phi0 => 0,
            Parameter::PhiM => 1,
            Parameter::Ell => 2,
        }
    }

    /// The name used in outputs.
    pub fn name(self) -> &'static str {
        match self {
            Parameter::Phi0 => "phi0",
            Parameter::PhiM => "phi_m",
            Parameter::Ell => "ell",
        }
    }

    /// Its value in `model`.
    pub fn value(self, model: &Model) -> f64 {
        match self {
            Parameter::Phi0 => model.phi0,
            Parameter::PhiM => model.phi_m,
            Parameter::Ell => ell(model),
        }
    }

    /// `model` with this parameter set to `value` (the others unchanged).
    pub fn with_value(self, model: &Model, value: f64) -> Model {
        let mut m = *model;
        match self {
            Parameter::Phi0 => m.phi0 = value,
            Parameter::PhiM => m.phi_m = value,
            Parameter::Ell => m.stress_prefactor = (value * m.k0).powi(2),
        }
        m
    }
}

/// The stress length ell = sqrt(B)/k0 \[H\] of `model`: ell^2 = 9 z_max U (1 - e^-U) (l_R/H)^2 /
/// k0^2 (docs/model.md, "Useful facts").
pub fn ell(model: &Model) -> f64 {
    model.stress_prefactor.sqrt() / model.k0
}

/// The parameter array [phi0, phi_m, ell] of `model` ([`Parameter::index`]).
pub fn parameter_array(model: &Model) -> [f64; 3] {
    Parameter::ALL.map(|p| p.value(model))
}

/// The sensitivity of the interface height, dh/dp [H per unit of p], at the state `phi` with
/// sensitivity `dphi = dphi/dp`, for an interface level phi0/2 whose own derivative is
/// `dphi0 = dphi0/dp` (1 for p = phi0, else 0).
///
/// Derivation. [`interface_height`] is h = H while the top cell is above phi0/2; otherwise, with
/// k the highest cell above the level L = phi0/2, lo = phi_k > L >= hi = phi_(k+1) and the cell
/// centre z_k, the crossing of the linear interpolant between the two centres:
///
/// ```text
///     phi_lin(z) = lo + (hi - lo) (z - z_k)/dz,     phi_lin(h) = L,
///     h = z_k + dz (lo - L)/(lo - hi).
/// ```
///
/// The bracket (k, k+1) is locally constant in p (h is piecewise smooth; dh/dp is one-sided
/// where the bracket changes), so by the implicit function theorem on phi_lin(h; p) = L(p):
///
/// ```text
///     dh/dp = -(dphi_lin/dp (h) - (1/2) dphi0/dp) / (dphi_lin/dz)
///           = -((1 - theta) dlo + theta dhi - dL) / ((hi - lo)/dz),
///     theta = (h - z_k)/dz = (lo - L)/(lo - hi),   dL = dphi0/dp / 2,
/// ```
///
/// i.e. the sensitivity interpolated to the crossing with the interface's own weights, minus that
/// of the level, over the interpolant's slope; it is exactly the derivative of the closed form of
/// h above. While h = H (and where no cell exceeds the level, h = 0) h does not depend on p
/// locally: dh/dp = 0.
pub fn interface_sensitivity(grid: &Grid, phi: &[f64], dphi: &[f64], phi0: f64, dphi0: f64) -> f64 {
    let level = 0.5 * phi0;
    match crossing(phi, level) {
        Crossing::Below(k) => {
            let (lo, hi) = (phi[k], phi[k + 1]);
            let theta = (lo - level) / (lo - hi);
            let d_interp = (1.0 - theta) * dphi[k] + theta * dphi[k + 1];
            let slope = (hi - lo) / grid.dz;
            -(d_interp - 0.5 * dphi0) / slope
        }
        Crossing::Top | Crossing::Nowhere => 0.0,
    }
}

/// The column as a [`ParametricOdeSystem`]: the CVODE backend's [`ColumnOde`] with the
/// parameters of each call applied to its model first.
#[derive(Debug)]
pub struct SensColumn {
    ode: ColumnOde,
    applied: [f64; 3],
    /// The analytic tangent (used with [`SensRhs::Analytic`]).
    tangent: RateTangent,
    /// The state and parameters of the tangent's linearisation (empty: none yet). CVODES's
    /// staggered corrector calls fS at one converged state once per sensitivity iteration, so
    /// the linearisation is reused while both are unchanged bit for bit.
    linearised_at: (Vec<f64>, [f64; 3]),
}

impl SensColumn {
    fn new(column: Column, linear: CvodeLinear) -> Self {
        let applied = parameter_array(&column.model);
        let tangent = RateTangent::new(&column.grid, column.transport());
        Self {
            ode: ColumnOde::for_sensitivities(column, linear),
            applied,
            tangent,
            linearised_at: (Vec::new(), [f64::NAN; 3]),
        }
    }

    /// Sets phi_m and ell of the model to `p` (phi0 is not in f); a parameter outside its range
    /// is a recoverable failure (CVODES retries with a smaller perturbation only through a
    /// smaller step, so this only guards against nonsense).
    fn apply(&mut self, p: &[f64]) -> CallbackResult {
        if p[1..] == self.applied[1..] {
            return Ok(());
        }
        let (phi_m, ell) = (p[Parameter::PhiM.index()], p[Parameter::Ell.index()]);
        if !(phi_m > 0.0 && phi_m < 1.0 && ell.is_finite() && ell > 0.0) {
            return Err(CallbackError::Recoverable(format!(
                "parameters out of range: phi_m = {phi_m}, ell = {ell}"
            )));
        }
        let column = self.ode.column_mut();
        column.model =
            Parameter::Ell.with_value(&Parameter::PhiM.with_value(&column.model, phi_m), ell);
        self.applied.copy_from_slice(&p[..3]);
        Ok(())
    }

    /// Trial states the column rejected (phi >= phi_m, non-finite).
    pub fn rejected(&self) -> u64 {
        self.ode.rejected()
    }
}

impl ParametricOdeSystem for SensColumn {
    fn rhs(&mut self, t: f64, y: &[f64], p: &[f64], ydot: &mut [f64]) -> CallbackResult {
        use crate::sundials::OdeSystem;
        self.apply(p)?;
        self.ode.rhs(t, y, ydot)
    }

    fn jacobian(
        &mut self,
        t: f64,
        y: &[f64],
        p: &[f64],
        fy: &[f64],
        jac: &mut BandMut<'_>,
    ) -> CallbackResult {
        use crate::sundials::OdeSystem;
        self.apply(p)?;
        self.ode.jacobian(t, y, fy, jac)
    }

    /// Linearises the rate at y: one velocity solve, the DAE's analytic Jacobian at cj = 0 and
    /// the velocity rows' derivatives in phi_m and B ([`RateTangent`]).
    fn linearise_for_sensitivities(
        &mut self,
        _t: f64,
        y: &[f64],
        p: &[f64],
        _ydot: &[f64],
    ) -> CallbackResult {
        self.apply(p)?;
        let same = |a: &[f64], b: &[f64]| {
            a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
        };
        let (at, at_p) = &self.linearised_at;
        if same(at, y) && same(at_p, &self.applied) {
            return Ok(());
        }
        self.linearised_at.0.clear();
        let column = self.ode.column_mut();
        let model = column.model;
        let v = column
            .velocity(y)
            .map_err(crate::integrators::ida::recoverable)?;
        self.tangent.linearise(&model, y, v);
        self.linearised_at.0.extend_from_slice(y);
        self.linearised_at.1 = self.applied;
        Ok(())
    }

    /// ds/dt = (df/dphi) s + df/dp: phi0 does not enter f (no forcing), phi_m directly, ell
    /// through B = (ell k0)^2, dB/dell = 2 B/ell.
    fn sensitivity_rhs(&mut self, parameter: usize, s: &[f64], sdot: &mut [f64]) -> CallbackResult {
        let model = self.ode.column_mut().model;
        let tangent = &mut self.tangent;
        match Parameter::ALL[parameter] {
            Parameter::Phi0 => tangent.apply(s, None, sdot),
            Parameter::PhiM => tangent.apply(s, Some((Coefficient::PhiM, 1.0)), sdot),
            Parameter::Ell => {
                let db_dell = 2.0 * model.stress_prefactor / ell(&model);
                tangent.apply(s, Some((Coefficient::StressPrefactor, db_dell)), sdot)
            }
        }
        Ok(())
    }
}

/// A warning for a transport whose sensitivities have not been checked against finite
/// differences of full runs, or None. Checked (tests/sensitivity.rs, N = 120, rtol 1e-8; worst
/// difference relative to each parameter's largest |dh/dp|): upwind 1.4e-5; MUSCL with van Leer
/// 3.0e-4, van Albada 4.5e-4, minmod 7.8e-5 (analytic right-hand sides and difference
/// quotients alike); WENO5 6.8e-5 (both alike).
/// The compressive MC and superbee limiters switch branches more often, so their piecewise
/// derivatives (and any quotient across a kink) are less trustworthy.
pub fn unchecked_scheme_warning(params: &crate::physics::Params) -> Option<String> {
    use crate::physics::scheme::{Limiter, TransportKind};
    match (params.transport, params.limiter) {
        (TransportKind::Upwind | TransportKind::Weno5, _) => None,
        (_, Limiter::VanLeer | Limiter::VanAlbada | Limiter::Minmod) => None,
        (_, limiter) => Some(format!(
            "warning: sensitivities with --limiter {} are not checked against finite \
             differences (van-leer, van-albada and minmod agree to 5e-4): the Jacobian may be \
             inexact",
            limiter.name()
        )),
    }
}

/// How sensitivity runs are made.
#[derive(Clone, Debug, PartialEq)]
pub struct SensitivitySolver {
    /// Scalar relative tolerance (of the state and, through CVodeSensEEtolerances, of the
    /// sensitivities).
    pub rtol: f64,
    /// Absolute tolerance on phi [-] (per cell as [`CvodeSolver::cell_atol`]); the
    /// sensitivities' is atol / |p|.
    pub atol: f64,
    /// Corrector of the sensitivities.
    pub method: SensMethod,
    /// Include the sensitivities in the local error test.
    pub error_control: bool,
    /// Newton linear solver (the CVODE backend's default).
    pub linear: CvodeLinear,
    /// Safety factor of the Newton convergence test (CVodeSetNonlinConvCoef).
    pub nonlin_conv_coef: Option<f64>,
    /// Corrector iterations of the sensitivities per step (CVodeSetSensMaxNonlinIters).
    pub max_nonlin_iters: Option<usize>,
    /// Absolute tolerance of the scaled sensitivities p dphi/dp [-] (CVodeSensSStolerances with
    /// atol_i = this / |p_i| and the state's rtol); None: CVodeSensEEtolerances (atol / |p_i|
    /// with the state's per-cell atol).
    pub scaled_atol: Option<f64>,
    /// Where the sensitivity right-hand sides come from (see `examples/sensitivity_cost.rs` for
    /// the measurements behind the default, [`SensRhs::Analytic`]).
    pub rhs: SensRhs,
}

impl SensitivitySolver {
    /// The default absolute tolerance of the scaled sensitivities p dphi/dp [-].
    ///
    /// Why not CVodeSensEEtolerances (atol/|p| with the state's atol): SUNDIALS' difference
    /// quotients perturb y by about one error-weight unit (Delta = 1/||s||_WRMS), so the
    /// sensitivity right-hand side carries round-off noise of about eps |J_flux|/dz / Delta in
    /// every cell, set by the largest sensitivities (at the front); the phi_m and ell
    /// sensitivities are ~1e-6 in the bulk, where an absolute tolerance of atol/|p| ~ 1e-12
    /// then holds the step near 1e-6 t_s. Measured (N = 120, upwind, rtol 1e-8, atol 1e-12, to
    /// t = 0.5, all three parameters): EE tolerances 143113 steps (phi_m alone 191078, ell
    /// 30104, phi0 848); scaled atol 1e-10: 7297 steps; 1e-8: 368 steps; 1e-6: 296, with dh/dp
    /// the same to 2e-7 relative in all of them.
    pub const SCALED_ATOL: f64 = 1e-8;

    /// The defaults with tolerances `rtol`, `atol`: staggered corrector, error control on.
    ///
    /// Staggered: its sensitivity iterations all see one converged state, so the analytic
    /// right-hand sides linearise once per step (`linearised_at`). Measured side by side
    /// (`examples/sensitivity_cost.rs`, rtol 1e-8, to t = 4 t_s; cost over a plain CVODE run):
    /// N = 200 5.85x staggered against 6.38x simultaneous, N = 1000 9.72x against 13.46x (again
    /// on 2026-12-18: 6.19x against 6.43x, 6.84x against 9.71x); dh/dp of both within 1.2e-6
    /// relative of the simultaneous difference-quotient run.
    pub fn new(rtol: f64, atol: f64) -> Self {
        Self {
            rtol,
            atol,
            method: SensMethod::Staggered,
            error_control: true,
            linear: CvodeSolver::DEFAULT_LINEAR,
            nonlin_conv_coef: Some(CvodeSolver::NEWTON_COEF),
            max_nonlin_iters: None,
            scaled_atol: Some(Self::SCALED_ATOL),
            rhs: SensRhs::Analytic,
        }
    }

    /// These settings for `transport`: the analytic right-hand sides for upwind and WENO5;
    /// SUNDIALS' centred difference quotients (pbar = |p|) for MUSCL, whose analytic right-hand
    /// sides are no faster.
    ///
    /// WENO5 (default case, N = 1000, to t = 4 t_s, rtol 1e-6, staggered): analytic 18314 steps
    /// in 7.90 s, the quotients 18745 in 8.37 s (medians of three interleaved pairs, 1.06x), dh/dp
    /// within 3e-5 of each parameter's largest |dh/dp| of each other. The analytic ones also
    /// keep the mass invariant exact and need no increment.
    ///
    /// Measured (MUSCL/van Leer, default case, N = 1000, to t = 4 t_s, rtol 1e-6): staggered
    /// with analytic right-hand sides broke the mass invariant at t = 3.4 t_s (2.2 t_s at rtol
    /// 1e-8; p dh/dp reached 1e54 before [`MASS_DRIFT_LIMIT`] was checked); simultaneous with
    /// them 96454 steps in 83 s, staggered with the quotients 96517 steps in 55 s, dh/dp of the
    /// two within 2e-6 relative (single runs). The cause: below the carrying
    /// floor the MUSCL stencil took the limiter's one-sided derivatives, which coupled the empty
    /// supernatant against the flow; with upwind's there (`reconstructed_dae::face_stencil`)
    /// staggered analytic completes, 96147 steps in 53.3 s against the quotients' 96517 in 45.7
    /// s, dh/dp within 8e-6 relative (single runs), so the quotients stay.
    pub fn for_transport(mut self, transport: crate::discretisation::Transport) -> Self {
        use crate::discretisation::Transport;
        if self.rhs == SensRhs::Analytic && matches!(transport, Transport::Muscl(_)) {
            self.rhs = SensRhs::DifferenceQuotients;
        }
        self
    }

    /// [`Self::describe`] for the case `params` on its own grid ([`Self::run_case`]).
    pub fn describe_case(&self, params: &crate::physics::Params) -> String {
        match params.grid {
            crate::physics::GridKind::Material => format!(
                "CVODES forward sensitivities on the material grid (the faces' dz/dp), {} \
                 corrector, SUNDIALS' centred difference quotients, pbar = |p|, error control {}",
                match self.method {
                    SensMethod::Simultaneous => "simultaneous",
                    SensMethod::Staggered => "staggered",
                },
                if self.error_control { "on" } else { "off" }
            ),
            crate::physics::GridKind::Fixed => self
                .clone()
                .for_transport(params.transport_scheme())
                .describe(),
        }
    }

    /// One line saying how the sensitivities are computed, for the JSON outputs.
    pub fn describe(&self) -> String {
        let corrector = match self.method {
            SensMethod::Simultaneous => "simultaneous",
            SensMethod::Staggered => "staggered",
        };
        let rhs = match self.rhs {
            SensRhs::Analytic => {
                "analytic right-hand sides (the DAE's Jacobian and one tridiagonal solve per \
                 parameter)"
            }
            SensRhs::DifferenceQuotients => "SUNDIALS' centred difference quotients, pbar = |p|",
            SensRhs::ForwardDifferenceQuotients => {
                "SUNDIALS' forward difference quotients, pbar = |p|"
            }
        };
        format!(
            "CVODES forward sensitivities, {corrector} corrector, {rhs}, error control {}",
            if self.error_control { "on" } else { "off" }
        )
    }
}

/// The state and its sensitivities at one output time.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SensitivityOutput {
    /// Time \[t_s\].
    pub t: f64,
    /// Interface height h \[H\].
    pub h: f64,
    /// dh/dp per parameter of the run [H per unit of p].
    pub dh: Vec<f64>,
    /// Mean of phi (the colloid volume per unit area) \[H\].
    pub mean_phi: f64,
    /// Mean of dphi/dp per parameter (d(mass)/dp).
    pub mean_dphi: Vec<f64>,
    /// dh/dt [H/t_s], where the run measured it on a grid of its own (the material grid);
    /// None on the fixed grid, where it follows from `phi` and the rate.
    #[serde(skip)]
    pub dh_dt: Option<f64>,
    /// The profile phi(z) [-].
    #[serde(skip)]
    pub phi: Vec<f64>,
    /// dphi/dp per parameter.
    #[serde(skip)]
    pub dphi: Vec<Vec<f64>>,
}

/// A finished sensitivity run.
#[derive(Clone, Debug, PartialEq)]
pub struct SensitivityRun {
    /// The parameters, in the order of every per-parameter vector.
    pub parameters: Vec<Parameter>,
    /// Their values [natural units].
    pub values: Vec<f64>,
    /// One entry per output time.
    pub outputs: Vec<SensitivityOutput>,
    /// CVODE's counters of the state.
    pub counters: Counters,
    /// CVODES' counters of the sensitivities.
    pub sens_counters: SensCounters,
    /// Wall time of the integration.
    pub wall: Duration,
}

/// Why a sensitivity run failed.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum SensitivityError {
    /// CVODES failed.
    #[error(transparent)]
    Sundials(#[from] SundialsError),
    /// The request itself is invalid.
    #[error("{0}")]
    Invalid(String),
    /// Its cancel flag was set (Ctrl-C in Python): stopped at an output time.
    #[error("cancelled at t = {0} t_s")]
    Cancelled(f64),
    /// The sensitivities broke the mass invariant (d mean(phi)/d phi0 = 1, 0 for the others)
    /// by more than [`MASS_DRIFT_LIMIT`]: they are not to be trusted, and nothing is written.
    #[error(
        "the sensitivities are unstable: at t = {t} t_s d mean(phi)/d {parameter} is off its \
         exact value ({exact}) by {drift:.1e}, beyond {MASS_DRIFT_LIMIT:e} (a tighter --rtol, \
         another transport or grid may help)"
    )]
    Unstable {
        /// Output time \[t_s\].
        t: f64,
        /// The parameter whose sensitivity drifted.
        parameter: &'static str,
        /// Its exact d mean(phi)/dp.
        exact: f64,
        /// |computed - exact|.
        drift: f64,
    },
}

/// Largest |d mean(phi)/dp - exact| accepted at an output time. Healthy runs drift by about
/// 1e-10 per t_s (difference quotients) or 1e-16 (analytic, tests/sensitivity.rs); a MUSCL
/// study at N = 1000, rtol 1e-6 (`gelcollapse sensitivity --transport muscl`) returned
/// scaled sensitivities of 1e54 without any CVODES error, which this catches.
pub const MASS_DRIFT_LIMIT: f64 = 1e-6;

impl SensitivitySolver {
    /// Integrates `column` from its initial state (uniform phi0) and returns h, dh/dp and the
    /// profiles' sensitivities for each of `parameters` at each of `times` (increasing, > 0).
    pub fn run(
        &self,
        column: &Column,
        parameters: &[Parameter],
        times: &[f64],
    ) -> Result<SensitivityRun, SensitivityError> {
        self.run_until(column, parameters, times, None)
    }

    /// [`Self::run`] that stops with [`SensitivityError::Cancelled`] at the first output time
    /// after `cancel` is set (the Python bindings set it on Ctrl-C).
    pub fn run_until(
        &self,
        column: &Column,
        parameters: &[Parameter],
        times: &[f64],
        cancel: Option<&AtomicBool>,
    ) -> Result<SensitivityRun, SensitivityError> {
        check_request(parameters, times)?;
        let start = Instant::now();
        let model = column.model;
        let n = column.grid.cells;
        let grid = column.grid;
        let phi0 = column.initial_state();
        let linear = self.linear.widened_for(column.transport());
        let mut inner = column.clone();
        inner.tolerate_negative = true;
        let p = parameter_array(&model);
        let sens = SensConfig {
            method: self.method,
            p: p.to_vec(),
            plist: parameters.iter().map(|q| q.index()).collect(),
            pbar: parameters.iter().map(|q| p[q.index()].abs()).collect(),
            initial: parameters
                .iter()
                .map(|&q| vec![if q == Parameter::Phi0 { 1.0 } else { 0.0 }; n])
                .collect(),
            error_control: self.error_control,
            max_nonlin_iters: self.max_nonlin_iters,
            rhs: self.rhs,
            tolerances: match self.scaled_atol {
                None => SensTolerances::Estimated,
                Some(a) => SensTolerances::Scalar {
                    rtol: self.rtol,
                    atol: parameters.iter().map(|q| a / p[q.index()].abs()).collect(),
                },
            },
        };
        let cfg = CvodeConfig {
            rtol: self.rtol,
            atol: vec![CvodeSolver::cell_atol(self.atol, n); n],
            linear: linear.sundials(),
            band_lu: BandFactorisation::default(),
            roots: 0,
            root_direction: None,
            max_step: None,
            nonlin_conv_coef: self.nonlin_conv_coef,
        };
        let system = SensColumn::new(inner, linear);
        let mut cvodes = CvodesSens::new(system, 0.0, &phi0, &cfg, &sens)?;
        let mut outputs = Vec::with_capacity(times.len());
        for &t in times {
            if cancel.is_some_and(|c| c.load(Ordering::Relaxed)) {
                return Err(SensitivityError::Cancelled(cvodes.current_time()));
            }
            cvodes.advance_to(t)?;
            let phi = cvodes.y().to_vec();
            let dphi: Vec<Vec<f64>> = (0..parameters.len())
                .map(|i| cvodes.sensitivity(i).to_vec())
                .collect();
            let output = output_at(&grid, model.phi0, parameters, t, phi, dphi);
            for (&q, &m) in parameters.iter().zip(&output.mean_dphi) {
                let exact = if q == Parameter::Phi0 { 1.0 } else { 0.0 };
                let drift = (m - exact).abs();
                if drift.is_nan() || drift > MASS_DRIFT_LIMIT {
                    return Err(SensitivityError::Unstable {
                        t,
                        parameter: q.name(),
                        exact,
                        drift,
                    });
                }
            }
            outputs.push(output);
        }
        Ok(SensitivityRun {
            parameters: parameters.to_vec(),
            values: parameters.iter().map(|q| p[q.index()]).collect(),
            outputs,
            counters: cvodes.counters(),
            sens_counters: cvodes.sens_counters(),
            wall: start.elapsed(),
        })
    }
}

/// The parameters given once each, at least one; the times finite, > 0 and increasing.
fn check_request(parameters: &[Parameter], times: &[f64]) -> Result<(), SensitivityError> {
    if parameters.is_empty() {
        return Err(SensitivityError::Invalid("no parameters".into()));
    }
    for (i, p) in parameters.iter().enumerate() {
        if parameters[..i].contains(p) {
            return Err(SensitivityError::Invalid(format!(
                "parameter {} given twice",
                p.name()
            )));
        }
    }
    if !times.windows(2).all(|w| w[0] < w[1]) || times.iter().any(|t| !(t.is_finite() && *t > 0.0))
    {
        return Err(SensitivityError::Invalid(
            "output times must be finite, > 0 and increasing".into(),
        ));
    }
    Ok(())
}

impl SensitivitySolver {
    /// The study of the case `params` on its own grid: [`Self::run_until`] on the fixed grid
    /// with its transport, [`Self::run_material`] on the material grid.
    pub fn run_case(
        &self,
        params: &crate::physics::Params,
        parameters: &[Parameter],
        times: &[f64],
        cancel: Option<&AtomicBool>,
    ) -> Result<SensitivityRun, SensitivityError> {
        let model = Model::new(params);
        match params.grid {
            crate::physics::GridKind::Material => {
                self.run_material(model, params.cells, parameters, times, cancel)
            }
            crate::physics::GridKind::Fixed => {
                let column = Column::with_transport(model, params.cells, params.transport_scheme());
                self.clone()
                    .for_transport(column.transport())
                    .run_until(&column, parameters, times, cancel)
            }
        }
    }
}

fn output_at(
    grid: &Grid,
    phi0: f64,
    parameters: &[Parameter],
    t: f64,
    phi: Vec<f64>,
    dphi: Vec<Vec<f64>>,
) -> SensitivityOutput {
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let dh = parameters
        .iter()
        .zip(&dphi)
        .map(|(&q, s)| {
            let dphi0 = if q == Parameter::Phi0 { 1.0 } else { 0.0 };
            interface_sensitivity(grid, &phi, s, phi0, dphi0)
        })
        .collect();
    SensitivityOutput {
        t,
        h: interface_height(grid, &phi, phi0),
        dh,
        mean_phi: mean(&phi),
        mean_dphi: dphi.iter().map(|s| mean(s)).collect(),
        dh_dt: None,
        phi,
        dphi,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_muscl_takes_the_difference_quotients() {
        use crate::discretisation::{Limiter, Transport};
        let pick = |t| SensitivitySolver::new(1e-6, 1e-10).for_transport(t).rhs;
        assert_eq!(pick(Transport::Upwind), SensRhs::Analytic);
        assert_eq!(
            pick(Transport::Muscl(Limiter::VanLeer)),
            SensRhs::DifferenceQuotients
        );
        assert_eq!(pick(Transport::Weno5), SensRhs::Analytic);
        // A caller's explicit choice of quotients is kept.
        let forward = SensitivitySolver {
            rhs: SensRhs::ForwardDifferenceQuotients,
            ..SensitivitySolver::new(1e-6, 1e-10)
        };
        assert_eq!(
            forward.for_transport(Transport::Upwind).rhs,
            SensRhs::ForwardDifferenceQuotients
        );
    }

    #[test]
    fn the_interface_sensitivity_is_the_derivative_of_the_interface_height() {
        let g = Grid::new(8);
        let phi = [0.3, 0.3, 0.29, 0.28, 0.2, 0.05, 0.0, 0.0];
        let dphi = [0.1, -0.2, 0.3, 0.05, 0.7, -0.4, 0.0, 0.0];
        for (phi0, dphi0) in [(0.25, 0.0), (0.25, 1.0)] {
            let e = 1e-7;
            let hp = |s: f64| {
                let p: Vec<f64> = phi.iter().zip(&dphi).map(|(a, b)| a + s * b).collect();
                interface_height(&g, &p, phi0 + s * dphi0)
            };
            let fd = (hp(e) - hp(-e)) / (2.0 * e);
            let d = interface_sensitivity(&g, &phi, &dphi, phi0, dphi0);
            assert!((d - fd).abs() < 1e-7 * d.abs().max(1.0), "{d} vs {fd}");
        }
        assert_eq!(interface_sensitivity(&g, &[0.3; 8], &dphi, 0.25, 1.0), 0.0);
    }

    /// The linearisation is reused only at the same state and parameters: a new state gives a
    /// new tangent, and returning to the first gives the first's tangent bit for bit.
    #[test]
    fn the_linearisation_follows_the_state() {
        use crate::sundials::ParametricOdeSystem;
        let cells = 40;
        let column = Column::new(
            Model::new(&crate::physics::Params {
                cells,
                ..Default::default()
            }),
            cells,
        );
        let p = parameter_array(&column.model);
        let y1 = column.initial_state();
        let y2: Vec<f64> = y1
            .iter()
            .enumerate()
            .map(|(k, v)| v * (1.0 + 0.3 * (k as f64 * 0.7).sin()))
            .collect();
        let mut sys = SensColumn::new(column, CvodeSolver::DEFAULT_LINEAR);
        let s: Vec<f64> = (0..cells).map(|k| (k as f64 * 0.37).cos()).collect();
        let mut tangent_at = |y: &[f64]| {
            sys.linearise_for_sensitivities(0.0, y, &p, &vec![0.0; cells])
                .expect("linearise");
            let mut out = vec![0.0; cells];
            sys.sensitivity_rhs(Parameter::PhiM.index(), &s, &mut out)
                .expect("rhs");
            out.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
        };
        let (a, b, a_again) = (tangent_at(&y1), tangent_at(&y2), tangent_at(&y1));
        assert_ne!(a, b);
        assert_eq!(a, a_again);
    }

    #[test]
    fn ell_round_trips_through_the_stress_prefactor() {
        let m = Model::new(&crate::physics::Params::default());
        let e = ell(&m);
        let back = Parameter::Ell.with_value(&m, e);
        assert!((back.stress_prefactor - m.stress_prefactor).abs() < 1e-15 * m.stress_prefactor);
        assert!((e - 0.0349).abs() < 1e-3, "{e}");
    }
}
