//! Fitting the model to a measured interface height h(t) (`gelcollapse fit`):
//! Levenberg-Marquardt with the Jacobian from CVODES forward sensitivities, bounds through a
//! transform, and the linearised uncertainty of the best fit.
//!
//! - [`data`]: the CSV of (t, h, sigma), validated line by line, in natural units.
//! - [`parameters`]: what can be freed (phi0, phi_m, ell, v_s, or one of U, z_max, l_R, k0 in
//!   place of ell), the degeneracy of U, z_max, l_R and k0, and the transform.
//! - [`problem`]: the model at the data times with its Jacobian; the least-squares problem.
//! - [`output`]: fit.json, fit.csv and the plot.
//! - [`synthetic`]: a seeded Gaussian noise source for synthetic data (tests, examples).
//!
//! # Method
//! Minimise chi^2 = sum_i ((h_i - h_model(t_i; q)) / sigma_i)^2 over the free parameters q
//! (sigma_i = 1 H when the data give none) with the `levenberg-marquardt` crate (MINPACK's
//! trust-region lmder, ported to nalgebra), on the unconstrained x of
//! [`parameters::Transform`]: every trial is a valid case. A trial whose model run fails gets
//! a huge residual, so the step is rejected and the trust region shrinks.
//!
//! # Uncertainty (at the best fit q*)
//! With J = dh_model/dq (m x k, physical parameters) and W = diag(1/sigma_i^2):
//!
//! ```text
//!     C = (J^T W J)^-1 s^2,     s^2 = chi^2 / (m - k)   (the residual variance),
//!     se_j = sqrt(C_jj),        rho_jl = C_jl / (se_j se_l).
//! ```
//!
//! The scaling by s^2 is that of an unknown noise level (scipy's curve_fit default,
//! `absolute_sigma=False`): sigma_i only weighs the points relative to each other, and a
//! chi^2 per degree of freedom far from 1 says that the sigma column is off by that factor
//! (reported). C is formed from the singular value decomposition of the scaled matrix
//! A = W^(1/2) J diag(q) (relative changes dq/q, one-sided Jacobi:
//! [`crate::sensitivity::identifiability::svd_values_vectors`]):
//! (J^T W J)^-1 = diag(q) V diag(1/s_k^2) V^T diag(q). Its condition number s_max / s_min
//! above [`CONDITION_WARNING`] is reported with the weakest combination, the right singular
//! vector of s_min, sum_j V_j dq_j/q_j: the one h(t) can hardly see; where s_min = 0 (h(t)
//! does not depend on a direction at these times) the standard errors are not defined. A pair
//! correlated above [`CORRELATION_WARNING`] is named too: the condition number of the scaled
//! matrix can stay moderate (about 230 on the default case) while phi0 and phi_m move together
//! at a correlation above 0.999 (h_inf = phi0/phi_m H is what the compaction fixes).

pub mod data;
pub mod grid_error;
pub mod output;
pub mod parameters;
pub mod problem;
pub mod synthetic;

pub use data::{DataError, DataUnits, Measurements};
pub use parameters::{parse_fixed, parse_free, FitParameter, FreeError, Transform};
pub use problem::{Evaluation, Evaluator, FitProblem};

use crate::physics::Params;
use crate::sensitivity::identifiability::svd_values_vectors;
use levenberg_marquardt::LevenbergMarquardt;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// Condition number of the scaled Jacobian above which the fit warns (1e6 in J^T W J): the
/// weakest combination is then determined a thousand times worse than the best one.
pub const CONDITION_WARNING: f64 = 1e3;

/// |correlation| above which the fit names the pair: the data then determine one combination
/// of the two far better than either (phi0 and phi_m through h_inf = phi0/phi_m H, typically).
pub const CORRELATION_WARNING: f64 = 0.99;

/// Settings of a fit.
#[derive(Clone, Debug, PartialEq)]
pub struct FitSettings {
    /// CVODES relative tolerance of each model run.
    pub rtol: f64,
    /// CVODES absolute tolerance on phi [-].
    pub atol: f64,
    /// Most model runs per free parameter and one (the optimiser's "patience").
    pub patience: usize,
}

impl Default for FitSettings {
    fn default() -> Self {
        Self {
            rtol: 1e-7,
            atol: 1e-10,
            patience: 10,
        }
    }
}

/// Why a fit could not be made.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum FitError {
    /// The request cannot give a fit (bad input: exit 2).
    #[error("{0}")]
    Invalid(String),
    /// The model could not be evaluated at the starting values (exit 1).
    #[error("the model cannot be evaluated at the starting values: {0}")]
    Start(String),
    /// The cancel flag of [`fit_until`] was set.
    #[error("the fit was cancelled")]
    Cancelled,
}

/// A finished fit.
#[derive(Clone, Debug, PartialEq)]
pub struct FitResult {
    /// Free parameters, in the order of every per-parameter vector.
    pub free: Vec<FitParameter>,
    /// The starting case.
    pub start: Params,
    /// The best-fit case.
    pub best: Params,
    /// Starting values of the free parameters [their units].
    pub start_values: Vec<f64>,
    /// Best-fit values [their units].
    pub values: Vec<f64>,
    /// Standard errors [their units]; None where not determined (a zero singular value).
    pub standard_errors: Vec<Option<f64>>,
    /// Covariance matrix C (module documentation); None if a direction is not determined.
    pub covariance: Option<Vec<Vec<f64>>>,
    /// Correlation matrix; None as the covariance.
    pub correlation: Option<Vec<Vec<f64>>>,
    /// chi^2 = sum ((h - h_model)/sigma)^2 at the best fit [-] (sigma = 1 H without sigma).
    pub chi2: f64,
    /// Degrees of freedom m - k.
    pub dof: usize,
    /// Whether the data gave sigma.
    pub weighted: bool,
    /// Singular values of the scaled Jacobian A (module documentation), largest first.
    pub singular_values: Vec<f64>,
    /// Its right singular vectors, one per singular value, in relative changes dq_j/q_j.
    pub vectors: Vec<Vec<f64>>,
    /// s_max / s_min (infinite if s_min = 0).
    pub condition_number: f64,
    /// What the user must know: ill-conditioning, undetermined parameters, no convergence.
    pub warnings: Vec<String>,
    /// h_model(t_i) at the best fit \[H\].
    pub h_model: Vec<f64>,
    /// Optimiser's termination reason.
    pub termination: String,
    /// Whether the optimiser reports convergence.
    pub converged: bool,
    /// Model runs (CVODES sensitivity runs).
    pub evaluations: usize,
    /// Levenberg-Marquardt iterations (Jacobians used).
    pub iterations: usize,
    /// Trials whose model run failed (rejected), with their messages.
    pub failed_trials: Vec<String>,
    /// Wall time of the fit.
    pub wall: Duration,
}

impl FitResult {
    /// chi^2 per degree of freedom.
    pub fn chi2_per_dof(&self) -> f64 {
        self.chi2 / self.dof as f64
    }

    /// Akaike's and the Bayesian information criterion, (AIC, BIC), as lmfit defines them for
    /// a least-squares fit (its `fit_report`): -2 ln L = m ln(chi^2/m) (Gaussian errors of one
    /// unknown scale), AIC = -2 ln L + 2k, BIC = -2 ln L + k ln m, m points, k free parameters
    /// [-]. Only differences between fits to the same data mean anything.
    pub fn information_criteria(&self) -> (f64, f64) {
        let m = self.h_model.len() as f64;
        let k = self.free.len() as f64;
        let neg2_log_l = m * (self.chi2 / m).ln();
        (neg2_log_l + 2.0 * k, neg2_log_l + k * m.ln())
    }

    /// Every pair of free parameters with its correlation, strongest |rho| first (empty when
    /// the correlation is undetermined).
    pub fn correlation_pairs(&self) -> Vec<(&'static str, &'static str, f64)> {
        let Some(c) = &self.correlation else {
            return Vec::new();
        };
        let mut pairs = Vec::new();
        for (i, a) in self.free.iter().enumerate() {
            for (j, b) in self.free.iter().enumerate().skip(i + 1) {
                pairs.push((a.name(), b.name(), c[i][j]));
            }
        }
        pairs.sort_by(|x, y| y.2.abs().total_cmp(&x.2.abs()));
        pairs
    }

    /// The weakest combination, in words: "0.64 dphi0/phi0 + 0.77 dphi_m/phi_m" (the right
    /// singular vector of the smallest singular value, largest component positive).
    pub fn weakest_combination(&self) -> String {
        let Some(v) = self.vectors.last() else {
            return String::new();
        };
        let big = v
            .iter()
            .fold(0.0f64, |m, x| if x.abs() > m.abs() { *x } else { m });
        let sign = if big < 0.0 { -1.0 } else { 1.0 };
        let mut s = String::new();
        for (c, q) in v.iter().zip(&self.free) {
            let c = sign * c;
            if c.abs() < 5e-3 {
                continue;
            }
            let term = format!("{:.2} d{q}/{q}", c.abs());
            s += &match (s.is_empty(), c < 0.0) {
                (true, false) => term,
                (true, true) => format!("-{term}"),
                (false, false) => format!(" + {term}"),
                (false, true) => format!(" - {term}"),
            };
        }
        s
    }

    /// The stress length ell \[H\] of the best fit and its standard error when a parameter that
    /// enters through ell is free (se_ell = ell |d ln ell / d ln q| se_q / q).
    pub fn ell(&self) -> (f64, Option<f64>) {
        let ell = FitParameter::Ell.value(&self.best);
        let se = self
            .free
            .iter()
            .zip(&self.values)
            .zip(&self.standard_errors)
            .find(|((q, _), _)| q.through_ell())
            .and_then(|((q, v), se)| se.map(|s| ell * q.ell_elasticity(&self.best).abs() * s / v));
        (ell, se)
    }
}

/// The sigma of each point \[H\]: the data's, or the residual scatter sqrt(chi^2/dof) \[H\] when
/// the data give none (then every sigma_i = 1 H in the fit).
pub fn point_sigma(result: &FitResult, data: &Measurements) -> Vec<f64> {
    match &data.sigma {
        Some(s) => s.clone(),
        None => vec![result.chi2_per_dof().sqrt(); data.len()],
    }
}

/// Fits the free parameters `free` of the case `start` (their starting values; the others
/// fixed) to `data` (module documentation).
pub fn fit(
    start: &Params,
    free: &[FitParameter],
    data: &Measurements,
    settings: &FitSettings,
) -> Result<FitResult, FitError> {
    fit_until(start, free, data, settings, None)
}

/// [`fit`] that stops with [`FitError::Cancelled`] once `cancel` is set (checked at every
/// output time of every model run; the Python bindings set it on Ctrl-C).
pub fn fit_until(
    start: &Params,
    free: &[FitParameter],
    data: &Measurements,
    settings: &FitSettings,
    cancel: Option<&AtomicBool>,
) -> Result<FitResult, FitError> {
    let cancelled = || cancel.is_some_and(|c| c.load(Ordering::Relaxed));
    let begin = Instant::now();
    let (m, k) = (data.len(), free.len());
    if m <= k {
        return Err(FitError::Invalid(format!(
            "{m} data points for {k} free parameters: a fit needs more points than free \
             parameters (at least one degree of freedom for the residual variance)"
        )));
    }
    let transform = Transform::new(free.to_vec(), start.clone());
    let evaluator = Evaluator {
        free: free.to_vec(),
        v_s0: start.stokes_speed,
        rtol: settings.rtol,
        atol: settings.atol,
    };
    let mut problem = FitProblem::new(&evaluator, &transform, data);
    problem.cancel = cancel;
    let x0 = transform.start_x();
    let start_evaluation = problem.evaluation(&x0);
    if cancelled() {
        return Err(FitError::Cancelled);
    }
    start_evaluation.map_err(FitError::Start)?;
    let lm = LevenbergMarquardt::new()
        .with_ftol(1e-10)
        .with_xtol(1e-8)
        .with_gtol(1e-8)
        .with_patience(settings.patience.max(1));
    let (problem, report) = lm.minimize(problem);
    // A cancelled model run reads as a failed trial to the minimiser: stop here, before the
    // best point is evaluated again.
    if cancelled() {
        return Err(FitError::Cancelled);
    }
    let x = problem
        .best
        .borrow()
        .as_ref()
        .map(|(_, x)| x.clone())
        .expect("the start was evaluated");
    let eval = problem
        .evaluation(&x)
        .expect("the best point was evaluated successfully");
    let best = transform.params(&x);
    let values: Vec<f64> = free.iter().map(|q| q.value(&best)).collect();
    let residuals = problem.residuals_of(&eval);
    let chi2: f64 = residuals.iter().map(|r| r * r).sum();
    let dof = m - k;
    let s2 = chi2 / dof as f64;
    // A = W^(1/2) J diag(q): rows t_i, columns q_j dh/dq_j / sigma_i.
    let rows: Vec<Vec<f64>> = (0..m)
        .map(|i| {
            (0..k)
                .map(|j| eval.dh[i][j] * values[j] / problem.sigma[i])
                .collect()
        })
        .collect();
    let (singular_values, vectors) = svd_values_vectors(&rows, k);
    let (s_max, s_min) = (singular_values[0], singular_values[k - 1]);
    let determined = s_min > 1e-13 * s_max && s_min > 0.0;
    let condition_number = if determined {
        s_max / s_min
    } else {
        f64::INFINITY
    };
    let covariance: Option<Vec<Vec<f64>>> = determined.then(|| {
        (0..k)
            .map(|a| {
                (0..k)
                    .map(|b| {
                        let rel: f64 = singular_values
                            .iter()
                            .zip(&vectors)
                            .map(|(s, v)| v[a] * v[b] / (s * s))
                            .sum();
                        values[a] * values[b] * rel * s2
                    })
                    .collect()
            })
            .collect()
    });
    let standard_errors: Vec<Option<f64>> = match &covariance {
        Some(c) => (0..k).map(|j| Some(c[j][j].sqrt())).collect(),
        // A parameter with no component along a zero singular value is still determined.
        None => (0..k)
            .map(|j| {
                let mut var = 0.0;
                for (s, v) in singular_values.iter().zip(&vectors) {
                    if v[j].abs() < 1e-12 {
                        continue;
                    }
                    if *s <= 1e-13 * s_max {
                        return None;
                    }
                    var += v[j] * v[j] / (s * s);
                }
                Some(values[j] * (var * s2).sqrt())
            })
            .collect(),
    };
    let correlation = covariance.as_ref().map(|c| {
        (0..k)
            .map(|a| {
                (0..k)
                    .map(|b| c[a][b] / (c[a][a] * c[b][b]).sqrt())
                    .collect()
            })
            .collect()
    });
    let mut result = FitResult {
        free: free.to_vec(),
        start: start.clone(),
        best,
        start_values: free.iter().map(|q| q.value(start)).collect(),
        values,
        standard_errors,
        covariance,
        correlation,
        chi2,
        dof,
        weighted: data.sigma.is_some(),
        singular_values,
        vectors,
        condition_number,
        warnings: Vec::new(),
        h_model: eval.h,
        termination: termination_words(&report.termination),
        converged: report.termination.was_successful(),
        evaluations: problem.evaluations.get(),
        iterations: problem.jacobians.get(),
        failed_trials: problem.failures.borrow().clone(),
        wall: Duration::ZERO,
    };
    result.warnings = warnings(&result);
    result.wall = begin.elapsed();
    Ok(result)
}

/// The optimiser's termination reason in words (levenberg-marquardt's `TerminationReason`, whose
/// Debug text is Rust syntax).
pub fn termination_words(reason: &levenberg_marquardt::TerminationReason) -> String {
    use levenberg_marquardt::TerminationReason as T;
    match reason {
        T::Converged { ftol, xtol } => match (ftol, xtol) {
            (true, true) => "converged: chi^2 and the parameters stopped changing".into(),
            (true, false) => "converged: chi^2 stopped changing".into(),
            _ => "converged: the parameters stopped changing".into(),
        },
        T::Orthogonal => "converged: the residuals are orthogonal to the Jacobian".into(),
        T::ResidualsZero => "converged: the residuals are zero".into(),
        T::LostPatience => "stopped: the evaluation budget (--patience) is spent".into(),
        T::NoImprovementPossible(what) => {
            format!("stopped: no improvement possible within round-off ({what})")
        }
        T::User(what) => format!("stopped: a model run failed ({what})"),
        T::Numerical(what) => format!("stopped: a value is not a number ({what})"),
        T::NoParameters => "stopped: no free parameters".into(),
        T::NoResiduals => "stopped: no data points".into(),
        T::WrongDimensions(what) => format!("stopped: inconsistent dimensions ({what})"),
    }
}

fn warnings(r: &FitResult) -> Vec<String> {
    let mut w = Vec::new();
    if !r.converged {
        w.push(format!(
            "the optimiser did not report convergence ({}): the best point found is reported",
            r.termination
        ));
    }
    let k = r.free.len();
    if !r.condition_number.is_finite() {
        let names: Vec<&str> = r
            .free
            .iter()
            .zip(&r.standard_errors)
            .filter(|(_, se)| se.is_none())
            .map(|(q, _)| q.name())
            .collect();
        w.push(format!(
            "not determined: h(t) at these times does not depend on the combination {} \
             (singular value 0); no standard error for {}",
            r.weakest_combination(),
            names.join(", ")
        ));
    } else if k > 1 && r.condition_number > CONDITION_WARNING {
        w.push(format!(
            "ill-conditioned: condition number {:.3e} of the scaled Jacobian (> {:.0e}); h(t) \
             hardly sees the combination {} (singular value {:.3e} against {:.3e}): the \
             parameters along it are strongly correlated and poorly determined",
            r.condition_number,
            CONDITION_WARNING,
            r.weakest_combination(),
            r.singular_values[k - 1],
            r.singular_values[0]
        ));
    }
    if let Some(c) = &r.correlation {
        for (a, row) in c.iter().enumerate() {
            for (b, &rho) in row.iter().enumerate().skip(a + 1) {
                if rho.abs() > CORRELATION_WARNING {
                    w.push(format!(
                        "{} and {} are correlated at {rho:+.4}: h(t) determines a combination of \
                         the two far better than either (their standard errors are those of \
                         the pair; fixing one shrinks the other's)",
                        r.free[a], r.free[b]
                    ));
                }
            }
        }
    }
    if r.weighted && !(0.25..=4.0).contains(&r.chi2_per_dof()) {
        w.push(format!(
            "chi^2 per degree of freedom is {:.3}: the sigma column does not describe the \
             scatter about the model (standard errors are scaled by it regardless)",
            r.chi2_per_dof()
        ));
    }
    w
}
