//! The spatial error of `validate` (item 6): the SUNDIALS reference on N, 2N and 4N
//! cells through the grid-convergence machinery of [`crate::convergence`], so that grid N is judged
//! against the Richardson-extrapolated value with a GCI, not against 2N alone (the N vs 2N
//! difference understates the error several times over when the observed order is low: at
//! order p and ratio 2 the error of N is the difference times 1/(1 - 2^-p), e.g. 7.7 at
//! p = 0.2).
//!
//! Ratio 2 (N, 2N, 4N): the cheapest that keeps the grids nested, so that the N vs 2N profile
//! comparison ([`super::restrict`]) is still reported beside it; 4N costs about four times the
//! N reference. Three grids cannot check the asymptotic range by themselves (see
//! [`crate::convergence::gci`]): it is checked against the transport's formal order
//! ([`super::ValidationConfig::spatial_formal_order`], 1 for the paper's upwind scheme).

use crate::convergence::{estimate_all, measure, ObservableStudy, Settings};
use crate::simulation::{Cancel, RunRecord};
use serde::Serialize;
use std::sync::atomic::AtomicBool;

pub use super::config::CONTINUUM_TOL;

/// The spatial error of grid N against the continuum that `gelcollapse reference` gives
/// ([`crate::reference`], the material grid): measured, not extrapolated from grid N's own
/// transport, so it holds however slowly that transport converges.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ContinuumError {
    /// The continuum's tolerance [H, t_s].
    pub tol: f64,
    /// Every bar of the continuum met it.
    pub converged: bool,
    /// The finest grid of the continuum (material cells).
    pub finest_cells: usize,
    /// max over the output times of |h_N - h| \[H\].
    pub max_h_error: f64,
    /// Its time \[t_s\].
    pub max_h_error_at: f64,
    /// The largest bar of the continuum's h \[H\].
    pub max_h_bar: f64,
    /// |T_d(N) - T_d| \[t_s\], if both have one.
    pub delay_error: Option<f64>,
    /// Per output time: t \[t_s\], h_N, h, bar \[H\].
    pub h: Vec<[f64; 4]>,
}

/// The spatial error of `reference` (the SUNDIALS run on grid N) against the continuum to
/// `config.continuum_tol` at its positive output times; an error where no continuum can be had
/// (a weak gel whose screening length needs too many material cells, a failed or stopped run).
pub fn continuum_error(
    reference: &RunRecord,
    config: &super::ValidationConfig,
    cancel: &AtomicBool,
    progress: &mut dyn FnMut(&str),
) -> Result<ContinuumError, String> {
    use crate::reference::{self, cache::Cache, Request};
    if reference.failure.is_some() || reference.stopped {
        return Err("the reference on grid N did not finish".into());
    }
    let first = reference::first_grid(&config.case.params);
    if reference::grid(first, 3) > reference::MAX_CELLS {
        return Err(format!(
            "the material grid would need {first} cells or more to resolve the screening length"
        ));
    }
    let phi0 = reference.model.phi0;
    let samples: Vec<(f64, f64)> = reference
        .trajectory
        .snapshots
        .iter()
        .filter(|s| s.t > 0.0)
        .map(|s| (s.t, s.interface_height(phi0)))
        .collect();
    let request = Request {
        params: config.case.params.clone(),
        t_end: reference.trajectory.t_last(),
        times: samples.iter().map(|p| p.0).collect(),
        delay_time: true,
        tol: config.continuum_tol,
        budget: reference::DEFAULT_BUDGET,
    };
    let cache = config.continuum_cache.as_deref().map(Cache::new);
    let r = reference::compute(&request, cache.as_ref(), progress, &mut Cancel(cancel))
        .map_err(|e| e.to_string())?;
    let mut out = ContinuumError {
        tol: config.continuum_tol,
        converged: r.converged,
        finest_cells: r
            .values
            .iter()
            .filter_map(|v| v.cells.last().copied())
            .max()
            .unwrap_or(0),
        max_h_error: 0.0,
        max_h_error_at: 0.0,
        max_h_bar: 0.0,
        delay_error: None,
        h: Vec::new(),
    };
    for (&(t, h_n), v) in samples.iter().zip(&r.values) {
        let e = (h_n - v.value).abs();
        if e > out.max_h_error {
            out.max_h_error = e;
            out.max_h_error_at = t;
        }
        out.max_h_bar = out.max_h_bar.max(v.bar);
        out.h.push([t, h_n, v.value, v.bar]);
    }
    out.delay_error = r
        .values
        .iter()
        .find(|v| v.name == "T_d")
        .zip(reference.trajectory.delay_time)
        .map(|(v, t)| (t - v.value).abs());
    Ok(out)
}

/// Refinement ratio between the three reference grids.
pub const RATIO: usize = 2;

/// The spatial error of grid N from three grids.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SpatialEstimate {
    /// N, 2N, 4N.
    pub cells: Vec<usize>,
    /// The formal order the asymptotic check assumes.
    pub formal_order: f64,
    /// Every observable of [`measure`] on the three grids, with its estimate.
    pub observables: Vec<ObservableStudy>,
    /// max over the output times of |h_N - h_ext| \[H\]: the spatial error of grid N.
    pub max_h_error: f64,
    /// The output time of that maximum \[t_s\].
    pub max_h_error_at: f64,
    /// max over the output times of |h_N - h_4N| + GCI_abs(4N) \[H\]: a bound that holds
    /// whatever the extrapolation, if the exact value lies within the finest grid's GCI.
    pub max_h_bound: f64,
    /// |T_d(N) - T_d_ext| \[t_s\].
    pub delay_error: Option<f64>,
    /// |speed(N) - speed_ext| of the linear collapse [H/t_s].
    pub linear_speed_error: Option<f64>,
    /// Every h(t) that moves between the grids, T_d and the linear speed are in the asymptotic
    /// range.
    pub asymptotic: bool,
    /// The flags raised on any h(t), T_d or linear speed, by name.
    pub flags: Vec<String>,
}

/// |value(N) - extrapolated|; where no order could be observed (a zero difference, e.g. h
/// still at H on one grid but not on another near T_d), the flagged safety factor 3 times the
/// spread of the three values instead: no extrapolation, but no understatement either. None if
/// a grid has no value.
fn error_of_coarsest(o: &ObservableStudy) -> Option<f64> {
    let v: Vec<f64> = o.values.iter().copied().collect::<Option<_>>()?;
    Some(match o.estimate.extrapolated {
        Some(x) => (v[0] - x).abs(),
        None => {
            let (lo, hi) = v
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
                    (a.min(x), b.max(x))
                });
            crate::convergence::gci::SAFETY_TWO_GRIDS * (hi - lo)
        }
    })
}

/// The estimate from the references on N, 2N and 4N (in that order).
pub fn estimate(records: [&RunRecord; 3], formal_order: f64) -> SpatialEstimate {
    let cells: Vec<usize> = records.iter().map(|r| r.config.params.cells).collect();
    let per_grid: Vec<_> = records.iter().map(|r| measure(r)).collect();
    let settings = Settings {
        assumed_order: Some(formal_order),
        ..Settings::default()
    };
    let rtol = records[0].config.solver.rtol;
    let observables = estimate_all(&cells, &per_grid, &settings, rtol);
    let mut s = SpatialEstimate {
        cells,
        formal_order,
        max_h_error: 0.0,
        max_h_error_at: 0.0,
        max_h_bound: 0.0,
        delay_error: None,
        linear_speed_error: None,
        asymptotic: true,
        flags: Vec::new(),
        observables: Vec::new(),
    };
    let note = |s: &mut SpatialEstimate, o: &ObservableStudy| {
        for f in &o.estimate.flags {
            if !s.flags.iter().any(|x| x == f.name()) {
                s.flags.push(f.name().to_string());
            }
        }
        s.asymptotic &= o.estimate.asymptotic;
    };
    for o in &observables {
        let moves = {
            let v: Vec<f64> = o.values.iter().flatten().copied().collect();
            v.len() == o.values.len() && v.windows(2).any(|w| w[0] != w[1])
        };
        if o.name.starts_with("h(") && o.name != "h(t_end)" {
            let t: f64 = o.name[2..o.name.len() - 1].parse().unwrap_or(f64::NAN);
            if !moves {
                // h = H on every grid (before the delay): no spatial error to estimate, unless
                // a grid failed.
                if o.values.iter().any(Option::is_none) {
                    note(&mut s, o);
                }
                continue;
            }
            note(&mut s, o);
            let err = error_of_coarsest(o).unwrap_or(f64::INFINITY);
            if err > s.max_h_error || !err.is_finite() {
                s.max_h_error = err;
                s.max_h_error_at = t;
            }
            let bound = match (o.values.first(), o.values.last(), o.estimate.gci_abs) {
                (Some(Some(n)), Some(Some(f)), Some(g)) => (n - f).abs() + g,
                _ => err,
            };
            s.max_h_bound = s.max_h_bound.max(bound);
        } else if o.name == "T_d" {
            note(&mut s, o);
            s.delay_error = error_of_coarsest(o);
        } else if o.name == "linear_speed" {
            note(&mut s, o);
            s.linear_speed_error = error_of_coarsest(o);
        }
    }
    s.observables = observables;
    s
}
