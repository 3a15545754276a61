//! `gelcollapse compare`: the errors of a solution this program did not compute (a
//! user's own explicit code, the paper's solver, another program) against this program's
//! references of the same case.
//!
//! Method, stated so that its numbers can be judged:
//! - **Against the continuum.** The reference is `converge`'s study of the case on a grid
//!   sequence (default [`DEFAULT_CELLS`], MUSCL transport, CVODE at rtol 1e-8), with the
//!   solution's times as
//!   output times. At each time the reference value is the Richardson-extrapolated h with
//!   GCI_fine as its error bar ([`Bar`], as in the claims table); a difference smaller than the
//!   bar is reported as not judged: the reference cannot tell it from zero. T_d likewise. The
//!   profiles are compared in L1 (dz sum |phi - phi_ref| \[H\]) with the finest grid's profile
//!   mapped onto the solution's grid ([`remap`], exact cell averages), and the L1 distance
//!   between the two finest grids' profiles beside it as the reference's own uncertainty.
//! - **On the same grid** (when profiles are given): `validate`'s reference (IDA, or CVODE for
//!   WENO5; rtol 1e-9,
//!   atol 1e-12) on the solution's grid at the profile times, and `validate`'s errors
//!   ([`crate::validation::compare_samples`]): the time error of a solver that discretises
//!   this model as this program does. For this program's own explicit output they are the
//!   numbers `validate` reports for that choice.
//! - h is compared at the solution's own rows, at most [`DEFAULT_MAX_TIMES`] of them (evenly
//!   spaced rows, the first and last included: each is an output time of every reference run);
//!   T_d is the solution's own if given, else the first row with h < H (placed to within the
//!   gap to the row before, which is reported).
//! - References are cached on disk ([`cache`]) under a hash of their whole configuration and
//!   the program's version, so a second comparison of the same case costs no solve.

/// The cache of references (kept in the I/O layer, which `converge` and `reference` use too).
pub use crate::io::cache;
pub mod solution;

pub use solution::{Profiles, Solution};

use crate::convergence::bar::Bar;
use crate::convergence::observables::h_name;
use crate::convergence::{analyse_records, run_grids, Settings, StudyConfig};
use crate::discretisation::Grid;
use crate::observables::{detect_linear_regime, interface_height};
use crate::physics::TransportKind;
use crate::simulation::{run_with, Cancel, RunConfig, RunRecord, LINEAR_REGIME_TOLERANCE};
use crate::validation::{compare_samples, Errors, Samples, ValidationConfig};
use serde::{Deserialize, Serialize};
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;

/// Default grids of the continuum reference: `converge`'s default.
pub const DEFAULT_CELLS: [usize; 4] = [500, 1000, 2000, 4000];
/// Tolerance of the continuum reference on the material grid [H, t_s]: bars of 1e-5 H judge
/// a solution's error down to that size, at a cost of a second or so on the default case.
pub const DEFAULT_REFERENCE_TOL: f64 = 1e-5;
/// Most rows of h compared (each is an output time of every reference run, which keeps a
/// profile there).
pub const DEFAULT_MAX_TIMES: usize = 400;

/// What a comparison runs.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CompareConfig {
    /// The case: its parameters, and the solver settings of the continuum reference (its grid
    /// and output times are set here).
    pub case: RunConfig,
    /// Grids of the continuum reference, increasing.
    pub reference_cells: Vec<usize>,
    /// Transport of the continuum reference (the limiter is the case's): MUSCL by default,
    /// whose h converges where upwind's barely does (docs/transport.md), so that its bars are
    /// narrow enough to judge a solution by. The same-grid reference keeps the case's own.
    pub reference_transport: TransportKind,
    /// Grid of the continuum reference: the material grid by default, whose h(t) and T_d
    /// converge at second order (docs/model.md, "The material grid"); on the fixed grid it
    /// runs `reference_transport`. The same-grid reference is always on the fixed grid.
    pub reference_grid: crate::physics::GridKind,
    /// Most rows of h compared.
    pub max_times: usize,
    /// On the material grid without named grids: the reference's tolerance [H for h, t_s for
    /// T_d]. The grids, rtol and backend are then [`crate::reference`]'s, and the values and
    /// bars those `gelcollapse reference` gives; `reference_cells` and the case's solver are
    /// not used. None: the study on `reference_cells`.
    pub reference_tol: Option<f64>,
    /// Folder of [`crate::reference`]'s cache of runs (None: no cache).
    pub reference_runs: Option<PathBuf>,
    /// Folder of the reference cache (None: no cache).
    pub cache: Option<PathBuf>,
    /// Reference grids run at once.
    pub jobs: usize,
}

/// A reference value with its error bar, as stored in the cache.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct RefValue {
    /// Extrapolated value (the finest value where none).
    pub centre: f64,
    /// GCI_fine, absolute (3 |f1 - f2| where none).
    pub bar: f64,
    /// Observed order, if any.
    pub order: Option<f64>,
    /// No flag raised by the convergence analysis.
    pub reliable: bool,
}

impl RefValue {
    fn of(bar: &Bar) -> Self {
        Self {
            centre: bar.centre,
            bar: bar.half_width,
            order: bar.estimate.order,
            reliable: bar.estimate.reliable,
        }
    }
}

/// The continuum reference of a set of times, as cached.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ContinuumReference {
    /// The reference's output times \[t_s\].
    pub times: Vec<f64>,
    /// h at each \[H\].
    pub h: Vec<RefValue>,
    /// T_d \[t_s\].
    pub delay: Option<RefValue>,
    /// Cells of the grids.
    pub cells: Vec<usize>,
    /// Steps of each grid's run.
    pub steps: Vec<u64>,
    /// The finest grid's profiles at the profile times.
    pub finest: Vec<Vec<f64>>,
    /// The next finest grid's profiles at the profile times.
    pub next: Vec<Vec<f64>>,
    /// Every bar met the requested tolerance (a study on named grids: true).
    #[serde(default = "yes")]
    pub converged: bool,
}

fn yes() -> bool {
    true
}

/// One row of h against the continuum.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct HPoint {
    /// Time \[t_s\].
    pub t: f64,
    /// The solution's h \[H\].
    pub h: f64,
    /// The reference's extrapolated h \[H\].
    pub h_ref: f64,
    /// Its error bar (GCI_fine) \[H\].
    pub bar: f64,
    /// h - h_ref \[H\].
    pub error: f64,
    /// |error| exceeds the bar: the reference can tell it from zero.
    pub judged: bool,
}

/// Why a T_d error cannot be judged, in words that say what to do: the error is smaller than
/// what T_d is known to, the rows' spacing (`sample_gap`, T_d read as the first row with h < H)
/// plus the reference's bar.
pub fn delay_not_judged(d: &DelayPoint) -> String {
    let known = format!(
        "the error ({:.2e} t_s) is smaller than the uncertainty of the comparison ({:.2e} t_s",
        d.error.abs(),
        d.bar + d.sample_gap
    );
    if d.sample_gap >= d.bar {
        format!(
            "cannot tell whether T_d is right: {known}, mostly the spacing of the rows, {:.2e} \
             t_s, since T_d is read as the first row with h < H); give rows denser in time \
             around T_d, or T_d as your solver found it (--delay-time)",
            d.sample_gap
        )
    } else {
        format!(
            "cannot tell whether T_d is right: {known}, mostly the reference's own error bar, \
             {:.2e} t_s); a finer reference (--reference-cells with larger N) can judge it",
            d.bar
        )
    }
}

/// A T_d against the continuum.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct DelayPoint {
    /// The solution's T_d \[t_s\].
    pub t_d: f64,
    /// How well its samples place it (0 when the solution gave it) \[t_s\].
    pub sample_gap: f64,
    /// The reference's extrapolated T_d \[t_s\].
    pub t_d_ref: f64,
    /// Its error bar \[t_s\].
    pub bar: f64,
    /// t_d - t_d_ref \[t_s\].
    pub error: f64,
    /// |error| exceeds the bar plus the sample gap.
    pub judged: bool,
}

/// A profile against the continuum.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct L1Point {
    /// Time \[t_s\].
    pub t: f64,
    /// dz sum |phi - phi_ref| on the solution's grid \[H\].
    pub l1: f64,
    /// The same distance between the two finest reference grids: the reference's own
    /// uncertainty \[H\].
    pub reference_l1: f64,
}

/// The errors against the continuum reference.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ContinuumErrors {
    /// Grids of the reference.
    pub reference_cells: Vec<usize>,
    /// The tolerance the reference was computed to, if it was ([`CompareConfig::reference_tol`]).
    pub reference_tol: Option<f64>,
    /// Every reference bar is within that tolerance.
    pub reference_converged: bool,
    /// Its transport (on the fixed grid).
    pub reference_transport: TransportKind,
    /// Its grid.
    pub reference_grid: crate::physics::GridKind,
    /// Read from the cache.
    pub cached: bool,
    /// Every compared row.
    pub h: Vec<HPoint>,
    /// max |h - h_ref| \[H\].
    pub max_abs_h: f64,
    /// rms of h - h_ref \[H\].
    pub rms_h: f64,
    /// Largest bar of the reference \[H\].
    pub max_bar: f64,
    /// Rows whose difference exceeds the bar.
    pub judged: usize,
    /// Rows whose difference lies within the bar.
    pub not_judged: usize,
    /// T_d, if both have one.
    pub delay: Option<DelayPoint>,
    /// Profiles, if given.
    pub phi_l1: Vec<L1Point>,
}

impl ContinuumErrors {
    /// Where the reference came from, in words: "the material grid to 1e-5, finest N = [...]"
    /// or "extrapolated from N = [...], `<grid` or transport>".
    pub fn source(&self) -> String {
        match self.reference_tol {
            Some(tol) => format!(
                "the material grid to {tol:e}{}, finest N = {:?}",
                if self.reference_converged {
                    ""
                } else {
                    " NOT reached (best estimate)"
                },
                self.reference_cells
            ),
            None => format!(
                "extrapolated from N = {:?}, {}",
                self.reference_cells,
                match self.reference_grid {
                    crate::physics::GridKind::Material => "material grid",
                    crate::physics::GridKind::Fixed => self.reference_transport.name(),
                }
            ),
        }
    }
}

/// The errors against the same-grid reference.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SameGridErrors {
    /// The reference's SUNDIALS backend ("ida"; "cvode" for WENO5).
    pub solver: &'static str,
    /// The grid.
    pub cells: usize,
    /// The reference's tolerances.
    pub rtol: f64,
    /// Absolute tolerance on phi.
    pub atol: f64,
    /// Read from the cache.
    pub cached: bool,
    /// `validate`'s errors.
    pub errors: Errors,
    /// T_d was estimated from the rows, not given.
    pub delay_estimated: bool,
}

/// Everything `compare` measured.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Comparison {
    /// Rows of h in the solution.
    pub rows: usize,
    /// Rows compared.
    pub compared: usize,
    /// Against the continuum.
    pub continuum: ContinuumErrors,
    /// Against the same grid, if profiles were given.
    pub same_grid: Option<SameGridErrors>,
    /// What the numbers mean, in words.
    pub notes: Vec<String>,
}

/// The rows of h compared: all, or `max` evenly spaced ones, the first and last included.
pub fn compared_rows(rows: usize, max: usize) -> Vec<usize> {
    if rows <= max.max(2) {
        return (0..rows).collect();
    }
    let mut idx: Vec<usize> = (0..max)
        .map(|k| ((k as f64) * (rows - 1) as f64 / (max - 1) as f64).round() as usize)
        .collect();
    idx.dedup();
    idx
}

/// Cell averages of `fine` (a profile on a uniform grid over [0, 1]) on a uniform grid of `n`
/// cells: differences of the cumulative volume, which is piecewise linear, so exact for
/// finite volumes, and conserving the total.
pub fn remap(fine: &[f64], n: usize) -> Vec<f64> {
    let m = fine.len();
    if m == n {
        // The same grid: no round-off from the cumulative sums.
        return fine.to_vec();
    }
    let mut cumulative = Vec::with_capacity(m + 1);
    cumulative.push(0.0);
    for (i, &x) in fine.iter().enumerate() {
        cumulative.push(cumulative[i] + x / m as f64);
    }
    let at = |z: f64| {
        let s = (z * m as f64).clamp(0.0, m as f64);
        let i = (s.floor() as usize).min(m - 1);
        cumulative[i] + (s - i as f64) * (cumulative[i + 1] - cumulative[i])
    };
    (0..n)
        .map(|j| (at((j + 1) as f64 / n as f64) - at(j as f64 / n as f64)) * n as f64)
        .collect()
}

fn l1(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).sum::<f64>() / a.len() as f64
}

fn profiles_at(record: &RunRecord, times: &[f64]) -> Vec<Vec<f64>> {
    times
        .iter()
        .filter_map(|&t| {
            record
                .trajectory
                .snapshots
                .iter()
                .find(|s| s.t == t)
                .map(|s| s.phi.clone())
        })
        .collect()
}

fn failed(what: &str, r: &RunRecord) -> Option<String> {
    r.failure.as_ref().map(|f| {
        format!(
            "the {what} on {} cells failed at t = {} t_s: {f}",
            r.config.params.cells,
            r.trajectory.t_last()
        )
    })
}

/// The study behind the continuum reference at `times`: the case with the reference's
/// transport, on the reference grids.
fn continuum_study(config: &CompareConfig, times: &[f64]) -> StudyConfig {
    StudyConfig {
        case: RunConfig {
            params: crate::physics::Params {
                transport: config.reference_transport,
                grid: config.reference_grid,
                ..config.case.params.clone()
            },
            t_end: *times.last().expect("at least one time"),
            times: times.to_vec(),
            ..config.case.clone()
        },
        cells: config.reference_cells.clone(),
        settings: Settings::default(),
    }
}

/// The continuum reference of `study`, with the profiles at `profile_times` (output times).
fn continuum_reference(
    study: &StudyConfig,
    jobs: usize,
    profile_times: &[f64],
    cancel: &AtomicBool,
) -> Result<ContinuumReference, String> {
    let times = &study.case.times;
    let records = run_grids(study, jobs, |_| Cancel(cancel))?;
    if let Some(e) = records.iter().find_map(|r| failed("reference", r)) {
        return Err(e);
    }
    let analysed = analyse_records(study, &records);
    let find = |name: &str| {
        analysed
            .observables
            .iter()
            .find(|o| o.name == name)
            .and_then(Bar::of)
            .map(|b| RefValue::of(&b))
    };
    let h = times
        .iter()
        .map(|&t| {
            // h(0) = H on every grid: the initial condition, exact.
            find(&h_name(t)).unwrap_or(RefValue {
                centre: 1.0,
                bar: 0.0,
                order: None,
                reliable: true,
            })
        })
        .collect();
    let k = records.len();
    Ok(ContinuumReference {
        times: times.to_vec(),
        h,
        delay: find("T_d"),
        cells: study.cells.clone(),
        steps: records.iter().map(|r| r.stats.steps).collect(),
        finest: profiles_at(&records[k - 1], profile_times),
        next: profiles_at(&records[k - 2], profile_times),
        converged: true,
    })
}

/// The continuum reference at `times` to the tolerance `tol`: [`crate::reference::compute`]'s
/// values and bars (h(0) = H is the initial condition, exact), and the profiles of its two
/// finest grids at `profile_times`.
fn continuum_to_tolerance(
    config: &CompareConfig,
    tol: f64,
    times: &[f64],
    profile_times: &[f64],
    cancel: &AtomicBool,
    progress: &mut dyn FnMut(&str),
) -> Result<ContinuumReference, String> {
    use crate::reference::{self, cache::Cache, ReferenceError, Request};
    let request = Request {
        params: config.case.params.clone(),
        t_end: *times.last().expect("at least one time"),
        times: times.iter().copied().filter(|&t| t > 0.0).collect(),
        delay_time: true,
        tol,
        budget: reference::DEFAULT_BUDGET,
    };
    let cache = config.reference_runs.as_deref().map(Cache::new);
    let r = reference::compute(&request, cache.as_ref(), progress, &mut Cancel(cancel)).map_err(
        |e| match e {
            ReferenceError::Interrupted(_) => "stopped".to_string(),
            e => format!("the continuum reference: {e}"),
        },
    )?;
    let of = |name: &str| {
        r.values.iter().find(|v| v.name == name).map(|v| RefValue {
            centre: v.value,
            bar: v.bar,
            order: v.orders.iter().rev().find_map(|o| *o),
            reliable: !v.method.starts_with("flagged"),
        })
    };
    let h = times
        .iter()
        .map(|&t| {
            if t > 0.0 {
                of(&h_name(t)).expect("a value per time")
            } else {
                RefValue {
                    centre: 1.0,
                    bar: 0.0,
                    order: None,
                    reliable: true,
                }
            }
        })
        .collect();
    // The grids of the observable that needed the finest ones.
    let cells = r
        .values
        .iter()
        .max_by_key(|v| v.cells.last().copied().unwrap_or(0))
        .map_or_else(Vec::new, |v| v.cells.clone());
    let profiles = |n: usize| -> Result<Vec<Vec<f64>>, String> {
        if profile_times.is_empty() {
            return Ok(Vec::new());
        }
        let run = reference::grid_config(
            &Request {
                times: profile_times.to_vec(),
                ..request.clone()
            },
            n,
            r.rtol,
        );
        let record = run_with(&run, None, &mut Cancel(cancel));
        match failed("reference", &record) {
            Some(e) => Err(e),
            None => Ok(profiles_at(&record, profile_times)),
        }
    };
    let k = cells.len();
    let (finest, next) = if k >= 2 {
        (profiles(cells[k - 1])?, profiles(cells[k - 2])?)
    } else {
        (Vec::new(), Vec::new())
    };
    Ok(ContinuumReference {
        times: times.to_vec(),
        h,
        delay: of("T_d"),
        steps: r
            .grids
            .iter()
            .filter(|g| cells.contains(&g.cells) && g.rtol == r.rtol)
            .map(|g| g.steps)
            .collect(),
        cells,
        finest,
        next,
        converged: r.converged,
    })
}

/// Compares `solution` with the references of `config`'s case. `cancel` stops the reference
/// runs between two steps (the result is then an error). `progress` hears one line per stage.
pub fn compare(
    solution: &Solution,
    config: &CompareConfig,
    cancel: &AtomicBool,
    mut progress: impl FnMut(&str),
) -> Result<Comparison, String> {
    crate::convergence::check_cells(&config.reference_cells)?;
    let rows = compared_rows(solution.t.len(), config.max_times);
    let profile_times: Vec<f64> = solution
        .profiles
        .as_ref()
        .map_or_else(Vec::new, |p| p.times.clone());
    let mut times: Vec<f64> = rows.iter().map(|&i| solution.t[i]).collect();
    times.extend(&profile_times);
    times.sort_by(f64::total_cmp);
    times.dedup();
    if *times.last().expect("a solution has rows") <= 0.0 {
        return Err("the solution ends at t = 0: there is nothing to compare".into());
    }
    let stopped = || cancel.load(std::sync::atomic::Ordering::Relaxed);
    let (reference, cached) = match config.reference_tol {
        Some(tol) => {
            progress(&format!(
                "continuum reference: the material grid to {tol:e} ({} output times)",
                times.len()
            ));
            // Keyed by everything that decides it: the case, the tolerance and the times.
            let key = (
                &config.case.params,
                tol,
                &times,
                &profile_times,
                "material to tolerance",
            );
            cache::cached(config.cache.as_deref(), "continuum", &key, || {
                continuum_to_tolerance(config, tol, &times, &profile_times, cancel, &mut progress)
            })?
        }
        None => {
            progress(&format!(
                "continuum reference: grids {:?}, {} rtol {:e}, {} output times",
                config.reference_cells,
                config.case.solver.kind.name(),
                config.case.solver.rtol,
                times.len()
            ));
            // Keyed by everything that decides the reference: the whole study and the profile
            // times.
            let study = continuum_study(config, &times);
            let key = (&study, &profile_times);
            cache::cached(config.cache.as_deref(), "continuum", &key, || {
                continuum_reference(&study, config.jobs, &profile_times, cancel)
            })?
        }
    };
    if stopped() {
        return Err("stopped".into());
    }
    let mut h = Vec::with_capacity(rows.len());
    for &i in &rows {
        let (t, hv) = (solution.t[i], solution.h[i]);
        let k = reference
            .times
            .iter()
            .position(|&x| x == t)
            .expect("every compared time is a reference time");
        let r = reference.h[k];
        let error = hv - r.centre;
        h.push(HPoint {
            t,
            h: hv,
            h_ref: r.centre,
            bar: r.bar,
            error,
            judged: error.abs() > r.bar,
        });
    }
    let n = h.len() as f64;
    let max_abs_h = h.iter().map(|p| p.error.abs()).fold(0.0, f64::max);
    let rms_h = (h.iter().map(|p| p.error * p.error).sum::<f64>() / n).sqrt();
    let max_bar = h.iter().map(|p| p.bar).fold(0.0, f64::max);
    let judged = h.iter().filter(|p| p.judged).count();
    let delay = match (solution.delay(), reference.delay) {
        (Some((t_d, sample_gap)), Some(r)) => {
            let error = t_d - r.centre;
            Some(DelayPoint {
                t_d,
                sample_gap,
                t_d_ref: r.centre,
                bar: r.bar,
                error,
                judged: error.abs() > r.bar + sample_gap,
            })
        }
        _ => None,
    };
    let phi_l1 = match &solution.profiles {
        Some(p) => p
            .times
            .iter()
            .zip(&p.phi)
            .zip(reference.finest.iter().zip(&reference.next))
            .map(|((&t, phi), (fine, next))| {
                let fine = remap(fine, phi.len());
                L1Point {
                    t,
                    l1: l1(phi, &fine),
                    reference_l1: l1(&fine, &remap(next, phi.len())),
                }
            })
            .collect(),
        None => Vec::new(),
    };
    let continuum = ContinuumErrors {
        reference_cells: reference.cells.clone(),
        reference_tol: config.reference_tol,
        reference_converged: reference.converged,
        reference_transport: config.reference_transport,
        reference_grid: config.reference_grid,
        cached,
        max_abs_h,
        rms_h,
        max_bar,
        judged,
        not_judged: h.len() - judged,
        h,
        delay,
        phi_l1,
    };
    let same_grid = match &solution.profiles {
        Some(p) => Some(same_grid(solution, p, config, cancel, &mut progress)?),
        None => None,
    };
    if stopped() {
        return Err("stopped".into());
    }
    let mut notes = vec![format!(
        "h: max |h - h_ref| = {max_abs_h:.3e} H, rms {rms_h:.3e} H over {} rows, against the \
         continuum ({}; bar up to {max_bar:.3e} H)",
        rows.len(),
        continuum.source(),
    )];
    if continuum.not_judged > 0 {
        notes.push(format!(
            "{} of {} rows differ from the reference by less than its error bar (GCI): those \
             differences cannot be judged (they may be the reference's error): a finer \
             reference (--reference-cells with larger N) can judge them",
            continuum.not_judged,
            rows.len()
        ));
    }
    if rows.len() < solution.t.len() {
        notes.push(format!(
            "{} of {} rows compared (evenly spaced, first and last included)",
            rows.len(),
            solution.t.len()
        ));
    }
    Ok(Comparison {
        rows: solution.t.len(),
        compared: rows.len(),
        continuum,
        same_grid,
        notes,
    })
}

/// `validate`'s errors against `validate`'s reference on the solution's grid.
fn same_grid(
    solution: &Solution,
    p: &Profiles,
    config: &CompareConfig,
    cancel: &AtomicBool,
    progress: &mut dyn FnMut(&str),
) -> Result<SameGridErrors, String> {
    let cells = p.cells();
    if cells < crate::physics::params::MIN_CELLS {
        return Err(format!(
            "profiles on {cells} cells: the same-grid reference needs at least {}",
            crate::physics::params::MIN_CELLS
        ));
    }
    let mut case = RunConfig {
        t_end: *p.times.last().expect("checked non-empty"),
        times: p.times.clone(),
        ..config.case.clone()
    };
    // The solution's own discretisation: cell averages on a uniform grid.
    case.params.grid = crate::physics::GridKind::Fixed;
    let reference = ValidationConfig::new(case).reference_config(cells);
    progress(&format!(
        "same-grid reference: {} rtol {:e} on {cells} cells at {} profile times",
        reference.solver.kind.name().to_uppercase(),
        reference.solver.rtol,
        p.times.len()
    ));
    let (samples, cached) =
        cache::cached(config.cache.as_deref(), "same-grid", &reference, || {
            let r = run_with(&reference, None, &mut Cancel(cancel));
            match failed("same-grid reference", &r) {
                Some(e) if !r.stopped => Err(e),
                _ => Ok(Samples::of_run(&r)),
            }
        })?;
    let grid = Grid::new(cells);
    let delay = solution.delay();
    let trace: Vec<(f64, f64)> = solution
        .t
        .iter()
        .copied()
        .zip(solution.h.iter().copied())
        .collect();
    let mine = Samples {
        times: p.times.clone(),
        h: p.phi
            .iter()
            .map(|phi| interface_height(&grid, phi, config.case.params.phi0))
            .collect(),
        phi: p.phi.clone(),
        delay: delay.map(|d| d.0),
        linear_speed: detect_linear_regime(&trace, LINEAR_REGIME_TOLERANCE).map(|l| l.speed),
        complete: true,
    };
    Ok(SameGridErrors {
        solver: reference.solver.kind.name(),
        cells,
        rtol: reference.solver.rtol,
        atol: reference.solver.atol,
        cached,
        errors: compare_samples(&mine, &samples),
        delay_estimated: solution.delay_time.is_none(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn remap_is_exact_for_cell_averages_and_conserves_the_total() {
        let fine: Vec<f64> = (0..8).map(|i| (i as f64 * 0.7).sin().abs()).collect();
        assert_eq!(remap(&fine, 8), fine);
        let coarse = remap(&fine, 4);
        let pairs = crate::validation::restrict(&fine);
        for (a, b) in coarse.iter().zip(&pairs) {
            assert!((a - b).abs() < 1e-15, "{a} {b}");
        }
        let odd = remap(&fine, 3);
        let total = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
        assert!((total(&odd) - total(&fine)).abs() < 1e-15);
        // The middle third of 8 cells: 2/3 of cell 2, all of 3 and 4, 2/3 of cell 5 ... in
        // thirds of a cell width 8/3.
        let want =
            (fine[2] * (1.0 / 3.0) + fine[3] + fine[4] + fine[5] * (1.0 / 3.0)) / (8.0 / 3.0);
        assert!((odd[1] - want).abs() < 1e-14, "{} {want}", odd[1]);
    }

    #[test]
    fn compared_rows_keep_the_first_and_last_and_are_evenly_spaced() {
        assert_eq!(compared_rows(5, 400), vec![0, 1, 2, 3, 4]);
        let r = compared_rows(1001, 11);
        assert_eq!(r, (0..=10).map(|k| 100 * k).collect::<Vec<_>>());
        assert_eq!(compared_rows(3000, 400).len(), 400);
    }
}
