//! The model h(t_i; q) at the data's times with its Jacobian dh/dq, and the least-squares
//! problem handed to Levenberg-Marquardt.
//!
//! # Model at the data times
//! The data's times t_i are in t_s0 = H / v_s0 of the starting case (data.rs). With a trial
//! Stokes speed v_s the model's own natural time is tau_i = t_i v_s / v_s0 (t_s = H / v_s,
//! docs/model.md "Units and the paper's numbers"), and h_model(t_i) = h(tau_i; phi0, phi_m, ell) \[H\].
//!
//! # Jacobian
//! CVODES forward sensitivities give dh/dphi0, dh/dphi_m and dh/d(ell) at each tau_i
//! ([`crate::sensitivity::SensitivitySolver`], [`crate::sensitivity::interface_sensitivity`]).
//! A parameter q that enters through ell gets dh/dq = dh/d(ell) (ell / q) (d ln ell / d ln q)
//! ([`FitParameter::ell_elasticity`]). The Stokes speed enters only the time: dh/dv_s =
//! (dh/dtau) (dtau/dv_s) = (dh/dtau) tau / v_s, with dh/dtau the interface sensitivity of the
//! state's own rate d(phi)/dtau = f(phi) (the same implicit-function formula, level fixed).
//!
//! # Residuals
//! r_i = (h_model(t_i) - h_i) / sigma_i [-] (sigma_i = 1 H without a sigma column), so that
//! sum r_i^2 = chi^2 = (h - h_model)^T W (h - h_model), W = diag(1 / sigma_i^2). The optimiser
//! works on the unconstrained x of [`Transform`]: J_x = diag(1/sigma) J_q D, D = dq/dx.

use super::data::Measurements;
use super::parameters::{FitParameter, Transform};
use crate::discretisation::Column;
use crate::physics::Params;
use crate::sensitivity::{interface_sensitivity, Parameter, SensitivitySolver};
use levenberg_marquardt::LeastSquaresProblem;
use nalgebra::{DMatrix, DVector, Dyn, Owned};
use std::cell::{Cell, RefCell};
use std::sync::atomic::AtomicBool;

/// The model's interface heights at the data times and their derivatives.
#[derive(Clone, Debug, PartialEq)]
pub struct Evaluation {
    /// h_model(t_i) \[H\].
    pub h: Vec<f64>,
    /// dh/dq_j (t_i) per free parameter j, row i [H per unit of q_j].
    pub dh: Vec<Vec<f64>>,
}

/// How the model is evaluated.
#[derive(Clone, Debug, PartialEq)]
pub struct Evaluator {
    /// Free parameters, in the order of the Jacobian's columns.
    pub free: Vec<FitParameter>,
    /// The Stokes speed v_s0 [m/s] of the case the data's times are measured in.
    pub v_s0: f64,
    /// CVODES relative tolerance.
    pub rtol: f64,
    /// CVODES absolute tolerance on phi [-].
    pub atol: f64,
}

impl Evaluator {
    /// The sensitivity parameters a run needs for the free set (at least one: CVODES wants
    /// Ns >= 1; phi0's costs least when nothing else is asked).
    fn sensitivity_parameters(&self) -> Vec<Parameter> {
        let mut s = Vec::new();
        if self.free.contains(&FitParameter::Phi0) {
            s.push(Parameter::Phi0);
        }
        if self.free.contains(&FitParameter::PhiM) {
            s.push(Parameter::PhiM);
        }
        if self.free.iter().any(|q| q.through_ell()) {
            s.push(Parameter::Ell);
        }
        if s.is_empty() {
            s.push(Parameter::Phi0);
        }
        s
    }

    /// h_model and dh/dq at the data times `t` \[t_s0\] for the case `p`.
    pub fn evaluate(&self, p: &Params, t: &[f64]) -> Result<Evaluation, String> {
        self.evaluate_until(p, t, None)
    }

    /// [`Self::evaluate`] that stops at an output time once `cancel` is set.
    pub fn evaluate_until(
        &self,
        p: &Params,
        t: &[f64],
        cancel: Option<&AtomicBool>,
    ) -> Result<Evaluation, String> {
        p.check().map_err(|e| e.to_string())?;
        let model = crate::physics::Model::new(p);
        let column = Column::with_transport(model, p.cells, p.transport_scheme());
        let factor = p.stokes_speed / self.v_s0;
        let tau: Vec<f64> = t.iter().map(|&ti| ti * factor).collect();
        // Points at tau = 0 have h = H and no sensitivity: only tau > 0 go to the solver.
        let first = tau.iter().position(|&x| x > 0.0).unwrap_or(tau.len());
        let sens = self.sensitivity_parameters();
        let k = self.free.len();
        let mut h = vec![1.0; tau.len()];
        let mut dh = vec![vec![0.0; k]; tau.len()];
        if first == tau.len() {
            return Ok(Evaluation { h, dh });
        }
        let run = SensitivitySolver::new(self.rtol, self.atol)
            .run_case(p, &sens, &tau[first..], cancel)
            .map_err(|e| e.to_string())?;
        let need_rate = self.free.contains(&FitParameter::StokesSpeed);
        let mut rate_column = column.clone();
        rate_column.tolerate_negative = true;
        let mut rate = vec![0.0; p.cells];
        let ell = FitParameter::Ell.value(p);
        let at = |q: Parameter| sens.iter().position(|&s| s == q);
        for (o, i) in run.outputs.iter().zip(first..) {
            h[i] = o.h;
            for (j, &q) in self.free.iter().enumerate() {
                dh[i][j] = match q {
                    FitParameter::Phi0 => o.dh[at(Parameter::Phi0).expect("phi0 run")],
                    FitParameter::PhiM => o.dh[at(Parameter::PhiM).expect("phi_m run")],
                    // dh/dtau: measured by the run on the material grid, else the
                    // interface sensitivity of the state's own rate.
                    FitParameter::StokesSpeed => {
                        let dh_dtau = match o.dh_dt {
                            Some(d) => d,
                            None => {
                                debug_assert!(need_rate);
                                rate_column
                                    .rate(&o.phi, &mut rate)
                                    .map_err(|e| format!("d(phi)/dt at t = {} t_s: {e}", o.t))?;
                                interface_sensitivity(&column.grid, &o.phi, &rate, p.phi0, 0.0)
                            }
                        };
                        dh_dtau * tau[i] / p.stokes_speed
                    }
                    q => {
                        o.dh[at(Parameter::Ell).expect("ell run")] * ell / q.value(p)
                            * q.ell_elasticity(p)
                    }
                };
            }
        }
        if let Some((i, _)) = h
            .iter()
            .enumerate()
            .find(|(i, x)| !x.is_finite() || dh[*i].iter().any(|d| !d.is_finite()))
        {
            return Err(format!("h or dh/dp not finite at t = {} t_s", tau[i]));
        }
        Ok(Evaluation { h, dh })
    }
}

/// A model evaluation at one x, kept so that the residuals and the Jacobian of a point share
/// one run.
type Cached = Option<(Vec<f64>, Result<Evaluation, String>)>;

/// A residual that tells the optimiser a trial failed (a failed model run): far above any
/// residual of a valid trial, so the step is rejected and the trust region shrinks.
const FAILED_RESIDUAL: f64 = 1e10;

/// The least-squares problem of one fit.
pub struct FitProblem<'a> {
    /// Model evaluation.
    pub evaluator: &'a Evaluator,
    /// x -> parameters.
    pub transform: &'a Transform,
    /// The data.
    pub data: &'a Measurements,
    /// sigma_i \[H\] (1 without a sigma column).
    pub sigma: Vec<f64>,
    x: DVector<f64>,
    cache: RefCell<Cached>,
    /// Model runs.
    pub evaluations: Cell<usize>,
    /// Jacobians handed out (one per Levenberg-Marquardt iteration).
    pub jacobians: Cell<usize>,
    /// Trials whose model run failed, with the first few messages.
    pub failures: RefCell<Vec<String>>,
    /// The trial with the smallest chi^2 so far: (chi^2, x).
    pub best: RefCell<Option<(f64, Vec<f64>)>>,
    /// Set from outside (Ctrl-C in Python) to stop the model run under way.
    pub cancel: Option<&'a AtomicBool>,
}

impl<'a> FitProblem<'a> {
    /// The problem at the transform's starting point.
    pub fn new(evaluator: &'a Evaluator, transform: &'a Transform, data: &'a Measurements) -> Self {
        let sigma = data.sigma.clone().unwrap_or_else(|| vec![1.0; data.len()]);
        Self {
            evaluator,
            transform,
            data,
            sigma,
            x: DVector::from_vec(transform.start_x()),
            cache: RefCell::new(None),
            evaluations: Cell::new(0),
            jacobians: Cell::new(0),
            failures: RefCell::new(Vec::new()),
            best: RefCell::new(None),
            cancel: None,
        }
    }

    /// The model at `x` (cached: the residuals and the Jacobian of one point share a run).
    pub fn evaluation(&self, x: &[f64]) -> Result<Evaluation, String> {
        if let Some((cx, e)) = &*self.cache.borrow() {
            if cx.as_slice() == x {
                return e.clone();
            }
        }
        self.evaluations.set(self.evaluations.get() + 1);
        let p = self.transform.params(x);
        let e = self.evaluator.evaluate_until(&p, &self.data.t, self.cancel);
        match &e {
            Ok(ev) => {
                let chi2: f64 = self.residuals_of(ev).iter().map(|r| r * r).sum();
                let mut best = self.best.borrow_mut();
                if best.as_ref().map_or(true, |(b, _)| chi2 < *b) {
                    *best = Some((chi2, x.to_vec()));
                }
            }
            Err(msg) => self.failures.borrow_mut().push(msg.clone()),
        }
        *self.cache.borrow_mut() = Some((x.to_vec(), e.clone()));
        e
    }

    /// (h_model - h) / sigma.
    pub fn residuals_of(&self, e: &Evaluation) -> Vec<f64> {
        e.h.iter()
            .zip(&self.data.h)
            .zip(&self.sigma)
            .map(|((m, d), s)| (m - d) / s)
            .collect()
    }
}

impl LeastSquaresProblem<f64, Dyn, Dyn> for FitProblem<'_> {
    type ResidualStorage = Owned<f64, Dyn>;
    type JacobianStorage = Owned<f64, Dyn, Dyn>;
    type ParameterStorage = Owned<f64, Dyn>;

    fn set_params(&mut self, x: &DVector<f64>) {
        self.x.copy_from(x);
    }

    fn params(&self) -> DVector<f64> {
        self.x.clone()
    }

    fn residuals(&self) -> Option<DVector<f64>> {
        let m = self.data.len();
        Some(match self.evaluation(self.x.as_slice()) {
            Ok(e) => DVector::from_vec(self.residuals_of(&e)),
            Err(_) => DVector::from_element(m, FAILED_RESIDUAL),
        })
    }

    fn jacobian(&self) -> Option<DMatrix<f64>> {
        let e = self.evaluation(self.x.as_slice()).ok()?;
        self.jacobians.set(self.jacobians.get() + 1);
        let d = self.transform.derivative(self.x.as_slice());
        let (m, k) = (self.data.len(), self.transform.free.len());
        Some(DMatrix::from_fn(m, k, |i, l| {
            (0..k).map(|j| e.dh[i][j] * d[j][l]).sum::<f64>() / self.sigma[i]
        }))
    }
}
