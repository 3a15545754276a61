//! Forward sensitivities on the material grid: CVODES on the reduced ODE dz/dt = v(z; p) of
//! the material CVODE backend ([`crate::integrators::material`]), z the interior faces.
//!
//! # Parameters
//! phi0, phi_m and ell as on the fixed grid ([`super::Parameter`]). The initial faces are the
//! graded ones whatever the parameters, so every sensitivity starts at dz/dp = 0; phi0 enters
//! the right-hand side through the cells' colloid volumes m_k = phi0 w_k(0)
//! ([`MaterialColumn::set_model`]) and the interface through its level phi0/2.
//!
//! # Method
//! The sensitivity right-hand sides (df/dz) s + df/dp_j are the system's own
//! ([`crate::sundials::SensRhs::Analytic`] in CVODES' terms: fS is given): a centred difference
//! of f along (s, e_j) with an increment that changes no cell's width, and p_j, by more than
//! [`WIDTH_CHANGE`] of itself. (A face's velocity depends on every cell below it, so the exact
//! df/dz is dense.) SUNDIALS' own quotients were tried first and are not used: their increment
//! in z is 1/||s|| in the state's error weights, which the lid's thin cells make up to 1e14, so
//! the perturbation drowned in round-off and the sensitivity corrector failed. Default case,
//! N = 400, to t = 4 t_s: at rtol 1e-8 CVODES' quotients took 9485 steps in 7.0 s (state alone:
//! 1056) and dh/dphi0 was off by 2e-3 relative; these take 1001 steps in 0.24 s, dh/dp the same
//! to 1e-7 from rtol 1e-6 to 1e-9. The state keeps the backend's error weights; the
//! sensitivities' tolerances are the fixed grid's ([`SensitivitySolver::SCALED_ATOL`] on
//! p dz/dp). dh/dp is the derivative of the material interface height
//! ([`MaterialColumn::interface_sensitivity`]). Colloid volume is conserved by construction;
//! d(mean phi)/dp is measured on the resampled sensitivities (1 for phi0, 0 otherwise, to the
//! resampling's difference error).

use super::SensitivitySolver;
use super::{parameter_array, Parameter, SensitivityError, SensitivityOutput, SensitivityRun};
use crate::discretisation::material::{MaterialColumn, MaterialScratch, DEFAULT_GRADING};
use crate::discretisation::Grid;
use crate::integrators::ida::recoverable;
use crate::integrators::material::{face_weights, CVODE_HALFWIDTH, POSITION_ATOL};
use crate::integrators::packing_gap::DEFAULT_GAP_FRACTION;
use crate::physics::Model;
use crate::sundials::{
    BandFactorisation, BandMut, CallbackError, CallbackResult, CvodeConfig, CvodeLinearSolver,
    CvodesSens, ParametricOdeSystem, SensConfig, SensRhs, SensTolerances,
};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

/// Largest relative change of a cell's width (and of the parameter) in the directional
/// differences of [`MaterialSensColumn`]'s sensitivity right-hand side.
const WIDTH_CHANGE: f64 = 1e-6;

/// The material column as a [`ParametricOdeSystem`]: the parameters of each call applied to
/// its model (and so to its cells' colloid volumes) first.
#[derive(Debug)]
struct MaterialSensColumn {
    column: MaterialColumn,
    scratch: MaterialScratch,
    applied: [f64; 3],
    rtol: f64,
    /// The state and parameters of the last linearisation.
    at: (Vec<f64>, [f64; 3]),
    /// Trial faces and their rates of the directional differences.
    trial: Vec<f64>,
    plus: Vec<f64>,
    minus: Vec<f64>,
}

impl MaterialSensColumn {
    /// Sets phi0, phi_m and ell to `p`; values outside their ranges are a recoverable failure.
    fn apply(&mut self, p: &[f64]) -> CallbackResult {
        if p[..3] == self.applied {
            return Ok(());
        }
        let (phi0, phi_m, ell) = (
            p[Parameter::Phi0.index()],
            p[Parameter::PhiM.index()],
            p[Parameter::Ell.index()],
        );
        if !(phi0 > 0.0 && phi0 < phi_m && phi_m < 1.0 && ell.is_finite() && ell > 0.0) {
            return Err(CallbackError::Recoverable(format!(
                "parameters out of range: phi0 = {phi0}, phi_m = {phi_m}, ell = {ell}"
            )));
        }
        let m = self.column.model;
        let m = Parameter::Phi0.with_value(&m, phi0);
        let m = Parameter::PhiM.with_value(&m, phi_m);
        self.column.set_model(Parameter::Ell.with_value(&m, ell));
        self.applied.copy_from_slice(&p[..3]);
        Ok(())
    }
}

impl MaterialSensColumn {
    /// f(z + e s; p + e e_j) into `out`.
    fn rate_along(
        &mut self,
        z: &[f64],
        s: &[f64],
        p: &[f64; 3],
        parameter: usize,
        e: f64,
        out: &mut Vec<f64>,
    ) -> CallbackResult {
        let mut q = *p;
        q[parameter] += e;
        self.apply(&q)?;
        for ((t, a), b) in self.trial.iter_mut().zip(z).zip(s) {
            *t = a + e * b;
        }
        out.resize(z.len(), 0.0);
        self.column.rate(&self.trial, out).map_err(recoverable)
    }
}

impl ParametricOdeSystem for MaterialSensColumn {
    fn rhs(&mut self, _t: f64, y: &[f64], p: &[f64], ydot: &mut [f64]) -> CallbackResult {
        self.apply(p)?;
        self.column.rate(y, ydot).map_err(recoverable)
    }

    fn jacobian(
        &mut self,
        _t: f64,
        y: &[f64],
        p: &[f64],
        _fy: &[f64],
        jac: &mut BandMut<'_>,
    ) -> CallbackResult {
        self.apply(p)?;
        self.column
            .ode_jacobian(y, CVODE_HALFWIDTH, &mut self.scratch, jac)
            .map_err(recoverable)
    }

    fn linearise_for_sensitivities(
        &mut self,
        _t: f64,
        y: &[f64],
        p: &[f64],
        _ydot: &[f64],
    ) -> CallbackResult {
        self.at.0.clear();
        self.at.0.extend_from_slice(y);
        self.at.1.copy_from_slice(&p[..3]);
        Ok(())
    }

    /// (df/dz) s + df/dp_j as the centred difference of f along (s, e_j) with an increment e
    /// that changes no cell's width by more than [`WIDTH_CHANGE`] of itself and p_j by no more
    /// than that fraction of p_j: round-off then costs about 1e-16 / WIDTH_CHANGE of |f|
    /// relative, and the truncation error is O(WIDTH_CHANGE^2).
    fn sensitivity_rhs(&mut self, parameter: usize, s: &[f64], sdot: &mut [f64]) -> CallbackResult {
        // The linearisation point, taken out of `self` for the call (no copy per call).
        let (z, p) = (std::mem::take(&mut self.at.0), self.at.1);
        let result = self.directional_rate(&z, p, parameter, s, sdot);
        self.at.0 = z;
        result
    }

    fn error_weights(&mut self, y: &[f64], p: &[f64], ewt: &mut [f64]) -> CallbackResult {
        self.apply(p)?;
        self.column.set_state(y).map_err(recoverable)?;
        face_weights(&self.column, self.rtol, DEFAULT_GAP_FRACTION, ewt, 1);
        Ok(())
    }
}

impl MaterialSensColumn {
    /// [`ParametricOdeSystem::sensitivity_rhs`] at the faces `z` and parameters `p`.
    fn directional_rate(
        &mut self,
        z: &[f64],
        p: [f64; 3],
        parameter: usize,
        s: &[f64],
        sdot: &mut [f64],
    ) -> CallbackResult {
        self.column.set_state(z).map_err(recoverable)?;
        let n = self.column.cells();
        let w = self.column.widths();
        let ds = |i: usize| if i == 0 || i == n { 0.0 } else { s[i - 1] };
        let stretch = (0..n).fold(0.0f64, |m, k| m.max((ds(k + 1) - ds(k)).abs() / w[k]));
        let e = WIDTH_CHANGE / stretch.max(1.0 / p[parameter].abs());
        let (mut plus, mut minus) = (
            std::mem::take(&mut self.plus),
            std::mem::take(&mut self.minus),
        );
        let result = self
            .rate_along(z, s, &p, parameter, e, &mut plus)
            .and_then(|()| self.rate_along(z, s, &p, parameter, -e, &mut minus));
        for ((d, a), b) in sdot.iter_mut().zip(&plus).zip(&minus) {
            *d = (a - b) / (2.0 * e);
        }
        (self.plus, self.minus) = (plus, minus);
        let restored = self.apply(&p);
        result.and(restored)
    }
}

impl SensitivitySolver {
    /// [`Self::run_until`] on `cells` material cells of `model`: h, dh/dp and the profiles
    /// (resampled onto the uniform grid of `cells` cells, with their sensitivities) at each
    /// of `times`.
    pub fn run_material(
        &self,
        model: Model,
        cells: usize,
        parameters: &[Parameter],
        times: &[f64],
        cancel: Option<&AtomicBool>,
    ) -> Result<SensitivityRun, SensitivityError> {
        super::check_request(parameters, times)?;
        let start = Instant::now();
        let column = MaterialColumn::new(model, cells, DEFAULT_GRADING);
        let z0 = column.initial_faces();
        let m = z0.len();
        let p = parameter_array(&model);
        let sens = SensConfig {
            method: self.method,
            p: p.to_vec(),
            plist: parameters.iter().map(|q| q.index()).collect(),
            pbar: parameters.iter().map(|q| p[q.index()].abs()).collect(),
            initial: vec![vec![0.0; m]; parameters.len()],
            error_control: self.error_control,
            max_nonlin_iters: self.max_nonlin_iters,
            rhs: SensRhs::Analytic,
            tolerances: SensTolerances::Scalar {
                rtol: self.rtol,
                atol: parameters
                    .iter()
                    .map(|q| self.scaled_atol.unwrap_or(Self::SCALED_ATOL) / p[q.index()].abs())
                    .collect(),
            },
        };
        let cfg = CvodeConfig {
            rtol: self.rtol,
            atol: vec![POSITION_ATOL; m],
            linear: CvodeLinearSolver::BandUser {
                mu: CVODE_HALFWIDTH,
                ml: CVODE_HALFWIDTH,
            },
            band_lu: BandFactorisation::default(),
            roots: 0,
            root_direction: None,
            max_step: None,
            nonlin_conv_coef: None,
        };
        let system = MaterialSensColumn {
            scratch: MaterialScratch::new(cells),
            applied: p,
            rtol: self.rtol,
            column: column.clone(),
            at: (Vec::new(), p),
            trial: vec![0.0; m],
            plus: vec![0.0; m],
            minus: vec![0.0; m],
        };
        let mut cvodes = CvodesSens::new(system, 0.0, &z0, &cfg, &sens)?;
        cvodes.use_error_weights()?;
        let grid = Grid::new(cells);
        let mut observed = column;
        let mut outputs = Vec::with_capacity(times.len());
        for &t in times {
            if cancel.is_some_and(|c| c.load(Ordering::Relaxed)) {
                return Err(SensitivityError::Cancelled(cvodes.current_time()));
            }
            cvodes.advance_to(t)?;
            let z = cvodes.y().to_vec();
            let dz: Vec<Vec<f64>> = (0..parameters.len())
                .map(|i| cvodes.sensitivity(i).to_vec())
                .collect();
            outputs.push(output_at(&mut observed, &grid, parameters, t, &z, &dz)?);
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

/// The outputs at `t` of the faces `z` and their sensitivities `dz`: h and dh/dp on the
/// material cells; phi and dphi/dp resampled onto `grid` (dphi by a centred difference of the
/// conservative resampling along (dz, dp), which is smooth in both).
fn output_at(
    column: &mut MaterialColumn,
    grid: &Grid,
    parameters: &[Parameter],
    t: f64,
    z: &[f64],
    dz: &[Vec<f64>],
) -> Result<SensitivityOutput, SensitivityError> {
    let model = column.model;
    let inadmissible =
        |e| SensitivityError::Invalid(format!("the state at t = {t} t_s is not admissible: {e}"));
    column.set_state(z).map_err(inadmissible)?;
    let h = column.interface_height();
    let mut phi = vec![0.0; grid.cells];
    column.resample(grid, &mut phi);
    let mut dh = Vec::with_capacity(parameters.len());
    let mut dphi = Vec::with_capacity(parameters.len());
    for (&q, s) in parameters.iter().zip(dz) {
        let dphi0 = if q == Parameter::Phi0 { 1.0 } else { 0.0 };
        dh.push(column.interface_sensitivity(s, dphi0));
        // A step small against every cell's width and phi0.
        let e = 1e-7 / s.iter().fold(1.0f64, |m, x| m.max(x.abs()));
        let mut profile = |sign: f64| -> Result<Vec<f64>, SensitivityError> {
            let mut m = model;
            m.phi0 += sign * e * dphi0;
            column.set_model(m);
            let zz: Vec<f64> = z.iter().zip(s).map(|(a, b)| a + sign * e * b).collect();
            column.set_state(&zz).map_err(inadmissible)?;
            let mut out = vec![0.0; grid.cells];
            column.resample(grid, &mut out);
            Ok(out)
        };
        let (up, down) = (profile(1.0)?, profile(-1.0)?);
        dphi.push(
            up.iter()
                .zip(&down)
                .map(|(a, b)| (a - b) / (2.0 * e))
                .collect::<Vec<f64>>(),
        );
        column.set_model(model);
        column.set_state(z).map_err(inadmissible)?;
    }
    // dh/dt: the interface sensitivity along dz/dt = v (the level fixed).
    let n = column.cells();
    let v = column.velocity(z).map_err(inadmissible)?[1..n].to_vec();
    let dh_dt = column.interface_sensitivity(&v, 0.0);
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    Ok(SensitivityOutput {
        t,
        h,
        dh,
        mean_phi: column.total_mass(),
        mean_dphi: dphi.iter().map(|d| mean(d)).collect(),
        dh_dt: Some(dh_dt),
        phi,
        dphi,
    })
}
