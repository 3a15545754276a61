//! Solver statistics recorded in every run's summary.

use serde::{Deserialize, Serialize};

/// Where `--solver auto` handed over from the explicit solver to IDA.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Handover {
    /// Handover time \[t_s\].
    pub t: f64,
    /// Why, with the measured numbers.
    pub reason: String,
    /// Steps of the explicit solver before it.
    pub explicit_steps: u64,
    /// Wall time of the explicit solver before it \[s\].
    pub explicit_wall_s: f64,
}

/// Counters and step sizes of one integration. Fields a backend does not have stay `None`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SolverStats {
    /// Backend name.
    pub name: String,
    /// Accepted steps.
    pub steps: u64,
    /// Right-hand-side (or residual) evaluations.
    pub rhs_evals: u64,
    /// Jacobian evaluations.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub jac_evals: Option<u64>,
    /// Linear-solver setups.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub lin_setups: Option<u64>,
    /// Nonlinear (Newton) iterations.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub nonlin_iters: Option<u64>,
    /// Nonlinear convergence failures: every failed Newton attempt, including those SUNDIALS
    /// retried at once with a fresh Jacobian (same step size).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub nonlin_conv_fails: Option<u64>,
    /// Step attempts rejected because the Newton iteration failed even with a fresh Jacobian
    /// (each cuts the step size).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub step_solve_fails: Option<u64>,
    /// Linear (Krylov) iterations.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub lin_iters: Option<u64>,
    /// Preconditioner evaluations.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub prec_evals: Option<u64>,
    /// Trial states the callbacks rejected as recoverable (phi >= phi_m or not finite).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rejected_trials: Option<u64>,
    /// Local error-test failures.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub err_test_fails: Option<u64>,
    /// Last step size \[t_s\].
    pub last_step: f64,
    /// Smallest step size \[t_s\].
    pub min_step: f64,
    /// Largest step size \[t_s\].
    pub max_step: f64,
    /// Wall-clock time of the integration \[s\].
    pub wall_s: f64,
    /// `--solver auto`: the handover from the explicit solver to IDA, if it happened.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub handover: Option<Handover>,
    /// The explicit solver's instability detector fired (docs/explicit-stability.md, section 6):
    /// where and when, once per run.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub instability: Option<super::instability::Instability>,
    /// Times \[t_s\] at which the run was continued from a checkpoint (IDA restarts at order 1
    /// there).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub resumed_at: Vec<f64>,
}

impl SolverStats {
    /// Empty statistics for backend `name`.
    pub fn named(name: &str) -> Self {
        Self {
            name: name.to_string(),
            min_step: f64::INFINITY,
            ..Self::default()
        }
    }

    /// Records one accepted step of size `dt`.
    pub fn record_step(&mut self, dt: f64) {
        self.steps += 1;
        self.last_step = dt;
        self.min_step = self.min_step.min(dt);
        self.max_step = self.max_step.max(dt);
    }
}

/// Statistics of two consecutive integrations as one (counters added, step extremes joined,
/// the later last step, the later name unless `name` is given).
pub fn merge_stats(a: &SolverStats, b: &SolverStats, name: Option<&str>) -> SolverStats {
    let add = |x: Option<u64>, y: Option<u64>| match (x, y) {
        (None, None) => None,
        (x, y) => Some(x.unwrap_or(0) + y.unwrap_or(0)),
    };
    let mut resumed_at = a.resumed_at.clone();
    resumed_at.extend(&b.resumed_at);
    SolverStats {
        name: name.map_or_else(|| b.name.clone(), str::to_string),
        steps: a.steps + b.steps,
        rhs_evals: a.rhs_evals + b.rhs_evals,
        jac_evals: add(a.jac_evals, b.jac_evals),
        lin_setups: add(a.lin_setups, b.lin_setups),
        nonlin_iters: add(a.nonlin_iters, b.nonlin_iters),
        nonlin_conv_fails: add(a.nonlin_conv_fails, b.nonlin_conv_fails),
        step_solve_fails: add(a.step_solve_fails, b.step_solve_fails),
        lin_iters: add(a.lin_iters, b.lin_iters),
        prec_evals: add(a.prec_evals, b.prec_evals),
        rejected_trials: add(a.rejected_trials, b.rejected_trials),
        err_test_fails: add(a.err_test_fails, b.err_test_fails),
        last_step: if b.steps > 0 {
            b.last_step
        } else {
            a.last_step
        },
        min_step: a.min_step.min(b.min_step),
        max_step: a.max_step.max(b.max_step),
        wall_s: a.wall_s + b.wall_s,
        handover: b.handover.clone().or_else(|| a.handover.clone()),
        instability: a.instability.clone().or_else(|| b.instability.clone()),
        resumed_at,
    }
}
