//! Fault injection, for the tests of the failure path only (the hidden flag
//! `--inject-fault-at` of `run`, [`crate::simulation::SolverSettings::fault_at`]): a run fails,
//! fatally, once it reaches the fault's time. No real run sets it.
//!
//! Two hooks carry it, both outside the column: [`FaultInjected`] wraps any integrator and
//! fails it before the first step from a time >= the fault's (the explicit scheme, auto's
//! explicit part, the material grid); IDA and CVODE also meet it in their residual and
//! right-hand-side callbacks ([`super::IdaSolver::fault`], [`super::CvodeSolver::fault`]), so
//! that their failure takes SUNDIALS' own path (IDA_RES_FAIL, CV_RHSFUNC_FAIL) at the first
//! evaluation at t >= the fault's time, before any step lands there.

use super::{Failure, Integrator, Observer, SolveError, SolverStats, Span};
use crate::discretisation::Column;

/// A fault from time `at` on \[t_s\].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct InjectedFault {
    /// The time from which every evaluation fails \[t_s\].
    pub at: f64,
}

impl InjectedFault {
    /// The fault's message, if it is due at time `t` \[t_s\].
    pub fn due(&self, t: f64) -> Option<String> {
        (t >= self.at).then(|| {
            format!(
                "injected fault at t = {t} t_s (--inject-fault-at {})",
                self.at
            )
        })
    }
}

/// `inner`, failing with [`SolveError::Injected`] before its first step from a time at or
/// after the fault's: its observer is wrapped so that it stops the integration there, and the
/// stop is turned into the failure.
pub struct FaultInjected {
    /// The integrator.
    pub inner: Box<dyn Integrator>,
    /// The fault.
    pub fault: InjectedFault,
}

/// The observer of a [`FaultInjected`] integration.
struct Watch<'a> {
    inner: &'a mut dyn Observer,
    fault: InjectedFault,
    /// The time of the last state reported.
    t: Option<f64>,
    /// The fault's message and time, once it stopped the integration.
    tripped: Option<(String, f64)>,
}

impl Observer for Watch<'_> {
    fn on_step(&mut self, t: f64, phi: &[f64]) {
        self.t = Some(t);
        self.inner.on_step(t, phi);
    }
    fn on_step_measured(&mut self, t: f64, phi: &[f64], h: f64) {
        self.t = Some(t);
        self.inner.on_step_measured(t, phi, h);
    }
    fn on_step_material(&mut self, t: f64, phi: &[f64], h: f64, faces: &[f64]) {
        self.t = Some(t);
        self.inner.on_step_material(t, phi, h, faces);
    }
    fn on_output(&mut self, t: f64, phi: &[f64], v: &[f64]) {
        self.inner.on_output(t, phi, v);
    }
    fn on_output_material(&mut self, faces: &[f64], phi: &[f64], h: f64) {
        self.inner.on_output_material(faces, phi, h);
    }
    fn on_delay(&mut self, t: f64) {
        self.inner.on_delay(t);
    }
    fn on_handover(&mut self, handover: &super::Handover) {
        self.inner.on_handover(handover);
    }
    fn stop_requested(&mut self) -> bool {
        if self.tripped.is_some() {
            return true;
        }
        if let Some(t) = self.t {
            if let Some(message) = self.fault.due(t) {
                self.tripped = Some((message, t));
                return true;
            }
        }
        self.inner.stop_requested()
    }
    fn wants_stats(&mut self) -> bool {
        self.inner.wants_stats()
    }
    fn on_stats(&mut self, stats: &SolverStats) {
        self.inner.on_stats(stats);
    }
}

impl Integrator for FaultInjected {
    fn name(&self) -> &'static str {
        self.inner.name()
    }

    fn integrate_from(
        &mut self,
        column: &mut Column,
        phi: &mut [f64],
        t0: f64,
        plan: &super::OutputPlan,
        observer: &mut dyn Observer,
    ) -> Result<SolverStats, Box<Failure>> {
        let mut watch = Watch {
            inner: observer,
            fault: self.fault,
            // A continued run has reported t0 already.
            t: (t0 > 0.0).then_some(t0),
            tripped: None,
        };
        let result = self.inner.integrate_from(column, phi, t0, plan, &mut watch);
        tripped(result, watch.tripped)
    }

    fn run(&mut self, column: &mut Column, span: Span<'_>) -> Result<SolverStats, Box<Failure>> {
        let Span {
            phi,
            t0,
            plan,
            observer,
            stats,
            start,
        } = span;
        let mut watch = Watch {
            inner: observer,
            fault: self.fault,
            t: (t0 > 0.0).then_some(t0),
            tripped: None,
        };
        let span = Span {
            phi,
            t0,
            plan,
            observer: &mut watch,
            stats,
            start,
        };
        let result = self.inner.run(column, span);
        tripped(result, watch.tripped)
    }
}

/// An integration stopped by the fault as the fault's failure.
fn tripped(
    result: Result<SolverStats, Box<Failure>>,
    fault: Option<(String, f64)>,
) -> Result<SolverStats, Box<Failure>> {
    match (result, fault) {
        (Ok(stats), Some((message, t))) => Err(Box::new(Failure {
            error: SolveError::Injected { message, t },
            t_reached: t,
            stats,
        })),
        (result, _) => result,
    }
}
