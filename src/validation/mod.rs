//! `gelcollapse validate`: judges the explicit solver's timestep choices against a SUNDIALS
//! reference.
//!
//! Method, stated so that its numbers can be judged:
//! - The reference is IDA (CVODE for a transport IDA does not run, WENO5) at a tight tolerance
//!   (default rtol 1e-9) on the *same grid* as the explicit runs, so explicit minus reference is the time-discretisation error alone (both
//!   solve the same semi-discrete system, docs/model.md "The DAE handed to SUNDIALS").
//! - The spatial error is that of grid N against the Richardson extrapolation of the
//!   references on N, 2N and 4N cells, with the GCI of Celik et al., J. Fluids Eng. 130 (2008)
//!   078001, and flagged where the sequence is not in the asymptotic range ([`spatial`]). The
//!   N vs 2N difference (the 2N profile restricted to N cells by averaging pairs of cells,
//!   exact for finite volumes) is still reported, as a difference: at a low observed order it
//!   understates the error several times over. A timestep whose time error is well below the
//!   spatial error does not matter: the grid does.
//! - Per choice: max |h - h_ref| over the output times, the L1 norm (dz sum |phi - phi_ref|, in
//!   H) and the max norm of the phi error at each output time, |T_d - T_d_ref|, the error of the
//!   linear-collapse speed (absolute [H/t_s] and relative), wall time, steps, and whether every
//!   step stayed in [0, phi_m).
//! - The largest timestep under `tol` (default 1e-3 in h) is the largest choice such
//!   that it *and every smaller choice of the same kind* has max |h - h_ref| <= tol and stayed
//!   admissible: "stays below" read conservatively, so a lucky cancellation at one large step
//!   is never named.
//! - The observed order in time is the least-squares slope of ln(error) against ln(mean step),
//!   mean step = t_end / steps (a CFL run's steps vary), over the admissible runs; first order
//!   is expected for forward Euler.

mod choice;
mod config;
pub mod report;
pub mod spatial;
pub mod windows;

pub use choice::{Choice, ChoiceResult, Errors};
pub use config::ValidationConfig;

use crate::simulation::{run_with, Cancel, RunConfig, RunRecord};
use serde::{Deserialize, Serialize};
use std::sync::atomic::AtomicBool;

/// Summary of a reference run.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ReferenceSummary {
    /// The SUNDIALS backend ("ida" or "cvode").
    pub solver: &'static str,
    /// Cells.
    pub cells: usize,
    /// Relative tolerance.
    pub rtol: f64,
    /// Steps.
    pub steps: u64,
    /// Wall time \[s\].
    pub wall_s: f64,
    /// T_d \[t_s\].
    pub delay_time: Option<f64>,
    /// Linear-collapse speed [H/t_s].
    pub linear_speed: Option<f64>,
    /// h(t_end) \[H\].
    pub h_final: f64,
    /// Why it failed, if it did.
    pub failure: Option<String>,
}

impl ReferenceSummary {
    fn new(r: &RunRecord) -> Self {
        Self {
            solver: r.config.solver.kind.name(),
            cells: r.config.params.cells,
            rtol: r.config.solver.rtol,
            steps: r.stats.steps,
            wall_s: r.stats.wall_s,
            delay_time: r.trajectory.delay_time,
            linear_speed: r.linear.map(|l| l.speed),
            h_final: r.trajectory.h_last(),
            failure: r.failure.as_ref().map(|f| f.to_string()),
        }
    }
}

/// Observed order of accuracy in time.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Order {
    /// Slope of ln(max over outputs of the L1 phi error) against ln(mean step).
    pub phi_l1: Option<f64>,
    /// Slope of ln(max |h - h_ref|) against ln(mean step).
    pub h: Option<f64>,
    /// Runs in the fit.
    pub runs: usize,
    /// Why no order is given (fewer than [`ORDER_MIN_RUNS`] admissible runs, or steps spanning
    /// less than [`ORDER_MIN_STEP_RATIO`]); `None` when the orders are given.
    pub none_because: Option<String>,
}

/// Admissible runs an observed order in time needs: two give a slope through any two points,
/// with nothing to show the errors are in their asymptotic range.
pub const ORDER_MIN_RUNS: usize = 3;

/// Ratio of the largest to the smallest mean step an observed order in time needs: steps a
/// few percent apart give a slope of the errors' noise (two steps 7% apart gave 1.46 and 2.17
/// for a first-order scheme).
pub const ORDER_MIN_STEP_RATIO: f64 = 3.0;

impl Order {
    /// The observed orders from (mean step, max L1 phi error, max h error) of the admissible
    /// runs, or none with the reason when the runs cannot give one.
    pub fn observed(runs: &[(f64, f64, f64)]) -> Self {
        let steps = || {
            runs.iter()
                .map(|r| r.0)
                .filter(|s| s.is_finite() && *s > 0.0)
        };
        let ratio = steps().fold(0.0, f64::max) / steps().fold(f64::INFINITY, f64::min);
        let none_because = if runs.len() < ORDER_MIN_RUNS {
            Some(format!(
                "{} admissible run{}: an order needs at least {ORDER_MIN_RUNS}, with steps \
                 spanning a factor {ORDER_MIN_STEP_RATIO} or more (e.g. --cfl 0.1,0.2,0.4)",
                runs.len(),
                if runs.len() == 1 { "" } else { "s" }
            ))
        } else if ratio.is_nan() || ratio < ORDER_MIN_STEP_RATIO {
            Some(format!(
                "the steps span a factor {ratio:.3}, less than {ORDER_MIN_STEP_RATIO}: their \
                 errors differ by their noise, not by the order (e.g. --cfl 0.1,0.2,0.4)"
            ))
        } else {
            None
        };
        let given = none_because.is_none();
        let slope = |pairs: Vec<(f64, f64)>| given.then(|| log_slope(&pairs)).flatten();
        Self {
            phi_l1: slope(runs.iter().map(|r| (r.0, r.1)).collect()),
            h: slope(runs.iter().map(|r| (r.0, r.2)).collect()),
            runs: runs.len(),
            none_because,
        }
    }
}

/// Everything `validate` measured.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Validation {
    /// The inputs.
    pub config: ValidationConfig,
    /// The reference on the same grid.
    pub reference: ReferenceSummary,
    /// The reference on 2N cells, if run.
    pub reference_2n: Option<ReferenceSummary>,
    /// The N vs 2N difference (2N restricted to N cells): not an error estimate by itself.
    pub spatial: Option<Errors>,
    /// The reference on 4N cells, if run.
    pub reference_4n: Option<ReferenceSummary>,
    /// The spatial error of grid N from N, 2N and 4N, with the GCI.
    pub spatial_gci: Option<spatial::SpatialEstimate>,
    /// The spatial error of grid N against the continuum to a tolerance, if measured.
    pub spatial_continuum: Option<spatial::ContinuumError>,
    /// Why it was not, where it was asked for.
    pub spatial_continuum_missing: Option<String>,
    /// One result per choice, CFL choices first, each kind in increasing order.
    pub choices: Vec<ChoiceResult>,
    /// The largest CFL within `tol` (with every smaller CFL), if any.
    pub largest_cfl: Option<f64>,
    /// The largest fixed step within `tol` (with every smaller one), if any \[t_s\].
    pub largest_dt: Option<f64>,
    /// The smallest CFL tried that is not within `tol` on every window: what bounds
    /// `largest_cfl` from above (`None`: every CFL tried is, so the largest is not known).
    pub failing_cfl: Option<f64>,
    /// As `failing_cfl`, for the fixed steps \[t_s\].
    pub failing_dt: Option<f64>,
    /// As `failing_cfl`, for the transport-only CFL numbers.
    pub failing_transport_cfl: Option<f64>,
    /// Observed order in time over all admissible choices.
    pub order: Order,
    /// Every choice on log-spaced windows [0, T] up to t_end.
    pub windows: Vec<windows::Window>,
    /// The largest transport-only CFL within `tol` on every window, if any.
    pub largest_transport_cfl: Option<f64>,
}

/// `fine` (2n cells) averaged onto n cells: exact cell averages for finite volumes.
pub fn restrict(fine: &[f64]) -> Vec<f64> {
    fine.chunks_exact(2).map(|c| 0.5 * (c[0] + c[1])).collect()
}

/// What a solution holds at its output times, wherever it came from: this program's run, or a
/// user's own solver ([`crate::comparison`]).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Samples {
    /// Output times \[t_s\].
    pub times: Vec<f64>,
    /// h at each \[H\].
    pub h: Vec<f64>,
    /// The profile at each: cell averages of phi on a uniform grid.
    pub phi: Vec<Vec<f64>>,
    /// T_d \[t_s\], if the interface left H.
    pub delay: Option<f64>,
    /// Speed of the linear collapse [H/t_s], if one was found.
    pub linear_speed: Option<f64>,
    /// The solution reached its end time.
    pub complete: bool,
}

impl Samples {
    /// The samples of a run of this program: h from each output profile.
    pub fn of_run(r: &RunRecord) -> Self {
        let snaps = &r.trajectory.snapshots;
        Self {
            times: snaps.iter().map(|s| s.t).collect(),
            h: snaps
                .iter()
                .map(|s| s.interface_height(r.model.phi0))
                .collect(),
            phi: snaps.iter().map(|s| s.phi.clone()).collect(),
            delay: r.trajectory.delay_time,
            linear_speed: r.linear.map(|l| l.speed),
            complete: r.failure.is_none(),
        }
    }
}

/// The errors of `run` against `reference`; the run's profiles are restricted onto the
/// reference grid (2N -> N) when it has twice the cells.
pub fn compare(run: &RunRecord, reference: &RunRecord) -> Errors {
    compare_samples(&Samples::of_run(run), &Samples::of_run(reference))
}

/// [`compare`] on samples: at the common output times (in order, until the first time that
/// differs), |h - h_ref|, dz sum |phi - phi_ref| \[H\] and max |phi - phi_ref|.
pub fn compare_samples(run: &Samples, reference: &Samples) -> Errors {
    let mut e = Errors {
        complete: run.complete,
        ..Errors::default()
    };
    let n_ref = reference.phi.first().map_or(0, Vec::len);
    let dz = 1.0 / n_ref.max(1) as f64;
    for (i, &t_ref) in reference.times.iter().enumerate() {
        let Some(&t) = run.times.get(i) else {
            e.complete = false;
            break;
        };
        if (t - t_ref).abs() > 1e-12 * t_ref.abs().max(1.0) {
            e.complete = false;
            break;
        }
        let (phi, phi_ref) = (&run.phi[i], &reference.phi[i]);
        let phi: Vec<f64> = if phi.len() == 2 * phi_ref.len() {
            restrict(phi)
        } else {
            phi.clone()
        };
        let (mut l1, mut mx) = (0.0, 0.0f64);
        for (a, b) in phi.iter().zip(phi_ref) {
            let d = (a - b).abs();
            l1 += d;
            mx = mx.max(d);
        }
        e.times.push(t_ref);
        e.h.push((run.h[i] - reference.h[i]).abs());
        e.phi_l1.push(l1 * dz);
        e.phi_max.push(mx);
    }
    let fmax = |v: &[f64]| v.iter().copied().fold(0.0, f64::max);
    e.max_h = fmax(&e.h);
    e.max_phi_l1 = fmax(&e.phi_l1);
    e.max_phi_max = fmax(&e.phi_max);
    e.delay = match (run.delay, reference.delay) {
        (Some(a), Some(b)) => Some((a - b).abs()),
        _ => None,
    };
    if let (Some(a), Some(b)) = (run.linear_speed, reference.linear_speed) {
        let d = (a - b).abs();
        e.linear_speed = Some(d);
        e.linear_speed_rel = Some(d / b.abs());
    }
    e
}

/// Least-squares slope of ln(y) against ln(x) over the positive finite pairs (None below 2).
pub fn log_slope(points: &[(f64, f64)]) -> Option<f64> {
    let pts: Vec<(f64, f64)> = points
        .iter()
        .filter(|(x, y)| x.is_finite() && y.is_finite() && *x > 0.0 && *y > 0.0)
        .map(|(x, y)| (x.ln(), y.ln()))
        .collect();
    if pts.len() < 2 {
        return None;
    }
    let n = pts.len() as f64;
    let xm = pts.iter().map(|p| p.0).sum::<f64>() / n;
    let ym = pts.iter().map(|p| p.1).sum::<f64>() / n;
    let sxy: f64 = pts.iter().map(|(x, y)| (x - xm) * (y - ym)).sum();
    let sxx: f64 = pts.iter().map(|(x, _)| (x - xm) * (x - xm)).sum();
    (sxx > 0.0).then(|| sxy / sxx)
}

/// Runs the reference(s) and every choice, reporting progress through `progress` (one line per
/// finished run).
pub fn validate(config: &ValidationConfig, progress: impl FnMut(&str)) -> Validation {
    validate_until(config, progress, &AtomicBool::new(false))
}

/// [`validate`], with every run stopped between two steps once `cancel` is set (the result is
/// then incomplete and only fit to be dropped).
pub fn validate_until(
    config: &ValidationConfig,
    mut progress: impl FnMut(&str),
    cancel: &AtomicBool,
) -> Validation {
    let run = |c: &RunConfig| run_with(c, None, &mut Cancel(cancel));
    let n = config.case.params.cells;
    let reference = run(&config.reference_config(n));
    let backend = config.reference_solver().name().to_uppercase();
    progress(&format!(
        "reference {backend} rtol {:e}, N = {n}: {} steps, {:.2} s",
        config.ref_rtol, reference.stats.steps, reference.stats.wall_s
    ));
    let (reference_2n, spatial, reference_4n, spatial_gci) = if config.spatial {
        let (fine, finest) = rayon::join(
            || run(&config.reference_config(spatial::RATIO * n)),
            || run(&config.reference_config(spatial::RATIO * spatial::RATIO * n)),
        );
        for r in [&fine, &finest] {
            progress(&format!(
                "reference {backend} rtol {:e}, N = {}: {} steps, {:.2} s",
                config.ref_rtol, r.config.params.cells, r.stats.steps, r.stats.wall_s
            ));
        }
        let e = compare(&fine, &reference);
        let g = spatial::estimate([&reference, &fine, &finest], config.spatial_formal_order);
        (
            Some(ReferenceSummary::new(&fine)),
            Some(e),
            Some(ReferenceSummary::new(&finest)),
            Some(g),
        )
    } else {
        (None, None, None, None)
    };
    let (spatial_continuum, spatial_continuum_missing) = if config.spatial {
        match spatial::continuum_error(&reference, config, cancel, &mut progress) {
            Ok(c) => {
                progress(&format!(
                    "continuum to {:e} (material grid, finest N = {}): max |h_N - h| = {:.3e} H",
                    c.tol, c.finest_cells, c.max_h_error
                ));
                (Some(c), None)
            }
            Err(e) => {
                progress(&format!("no continuum: {e}"));
                (None, Some(e))
            }
        }
    } else {
        (None, None)
    };
    let mut list: Vec<Choice> = Vec::new();
    let mut cfls = config.cfls.clone();
    cfls.sort_by(f64::total_cmp);
    cfls.dedup();
    let mut dts = config.dts.clone();
    dts.sort_by(f64::total_cmp);
    dts.dedup();
    list.extend(cfls.into_iter().map(Choice::Cfl));
    list.extend(dts.into_iter().map(Choice::Dt));
    let mut tcfls = config.transport_cfls.clone();
    tcfls.sort_by(f64::total_cmp);
    tcfls.dedup();
    list.extend(tcfls.into_iter().map(Choice::TransportCfl));
    let reference_samples = Samples::of_run(&reference);
    let mut choices = Vec::new();
    for choice in list {
        let r = run(&config.explicit_config(choice));
        let errors = compare_samples(&Samples::of_run(&r), &reference_samples);
        let (lo, hi) = r.trajectory.phi_range;
        let admissible = r.failure.is_none() && errors.complete && lo >= 0.0 && hi < r.model.phi_m;
        let steps = r.stats.steps;
        let c = ChoiceResult {
            choice,
            mean_step: config.case.t_end / steps.max(1) as f64,
            steps,
            wall_s: r.stats.wall_s,
            admissible,
            failure: r.failure.as_ref().map(|f| f.to_string()),
            within_tol: admissible && r.stats.instability.is_none() && errors.max_h <= config.tol,
            errors,
            instability: r.stats.instability.clone(),
            t_reached: r.trajectory.t_last(),
        };
        progress(&format!(
            "explicit {} = {}: {} steps, {:.2} s, max |h - h_ref| = {:.3e}",
            choice.kind(),
            choice.value_text(),
            c.steps,
            c.wall_s,
            c.errors.max_h
        ));
        choices.push(c);
    }
    let fit: Vec<(f64, f64, f64)> = (choices.iter().filter(|c| c.admissible))
        .map(|c| (c.mean_step, c.errors.max_phi_l1, c.errors.max_h))
        .collect();
    let order = Order::observed(&fit);
    let windows: Vec<windows::Window> = windows::window_ends(config.case.t_end)
        .into_iter()
        .map(|t_end| windows::Window {
            t_end,
            choices: choices
                .iter()
                .map(|c| windows::judge(c, c.instability.as_ref(), c.t_reached, t_end))
                .collect(),
        })
        .collect();
    let on_every = |kind| windows::largest_on_every_window(&windows, kind, config.tol);
    let failing = |kind| windows::first_failing_on_every_window(&windows, kind, config.tol);
    Validation {
        largest_transport_cfl: on_every("cfl-transport"),
        failing_cfl: failing("cfl"),
        failing_dt: failing("dt"),
        failing_transport_cfl: failing("cfl-transport"),
        windows: windows.clone(),
        config: config.clone(),
        reference: ReferenceSummary::new(&reference),
        reference_2n,
        spatial,
        reference_4n,
        spatial_gci,
        spatial_continuum,
        spatial_continuum_missing,
        largest_cfl: on_every("cfl"),
        largest_dt: on_every("dt"),
        choices,
        order,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_order_in_time_needs_three_runs_over_a_factor_three_in_step() {
        // Two steps 7% apart (errors with noise): no order, and the reason.
        let two = Order::observed(&[(1.0e-3, 2.0e-4, 1.0e-4), (1.07e-3, 2.2e-4, 1.1e-4)]);
        assert_eq!((two.h, two.phi_l1, two.runs), (None, None, 2));
        assert!(two.none_because.as_deref().unwrap().contains("at least 3"));
        // Three runs within 20%: still none.
        let close: Vec<_> = [1.0, 1.1, 1.2]
            .iter()
            .map(|&k| (k * 1e-3, k * 1e-4, k * 1e-4))
            .collect();
        let close = Order::observed(&close);
        assert_eq!(close.h, None);
        assert!(close
            .none_because
            .as_deref()
            .unwrap()
            .contains("factor 1.2"));
        // Three runs over a factor 4 of a first-order error: order 1.
        let wide: Vec<_> = [1.0, 2.0, 4.0]
            .iter()
            .map(|&k| (k * 1e-3, k * 1e-4, k * 2e-4))
            .collect();
        let wide = Order::observed(&wide);
        assert!((wide.h.unwrap() - 1.0).abs() < 1e-12 && wide.none_because.is_none());
    }

    #[test]
    fn a_largest_step_needs_a_failing_larger_one() {
        let show = |c: f64| c.to_string();
        assert_eq!(
            report::largest_text(Some(0.5), Some(0.9), &show),
            "0.5 (0.9 is not)"
        );
        let all = report::largest_text(Some(0.8), None, &show);
        assert!(all.starts_with("0.8 and everything tried"), "{all}");
        assert_eq!(
            report::largest_text(None, Some(0.1), &show),
            "none (the smallest tried, 0.1, is not)"
        );
    }

    #[test]
    fn slope_of_a_power_law_and_restriction() {
        let pts: Vec<(f64, f64)> = [1e-3, 2e-3, 4e-3].iter().map(|&x| (x, 3.0 * x)).collect();
        assert!((log_slope(&pts).unwrap() - 1.0).abs() < 1e-12);
        assert_eq!(log_slope(&pts[..1]), None);
        assert_eq!(restrict(&[1.0, 3.0, 0.0, 2.0]), vec![2.0, 1.0]);
    }
}
