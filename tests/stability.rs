//! The explicit solver over a long compaction (docs/explicit-stability.md): accuracy
//! against IDA far into the bed's compaction with the CFL rule, no false alarm of the
//! instability detector, the linear collapse's first-order time error, and the step rule
//! against dense eigenvalues.

use crate::common;
use common::{completed, explicit_case};
use gelcollapse::discretisation::stability::{
    cell_symbol, max_rate, rate_bound, CachedRate, StepBound, BOUND_MAX_MARGIN,
};
use gelcollapse::discretisation::Column;
use gelcollapse::integrators::observer::Observer;
use gelcollapse::integrators::{ExplicitEuler, Integrator, OutputPlan, SolverKind, StepRule};
use gelcollapse::physics::{Model, Params};

/// Along an explicit run, at every accepted state: the rate of a [`CachedRate`] fed the states in
/// turn (as the step rule feeds its own) against a fresh R' of that state, and R' against the
/// sampled rate (B) and, every 500th state, the finely sampled supremum of every cell's symbol.
struct BoundCheck {
    column: Column,
    rate: Vec<f64>,
    cached: CachedRate,
    states: u64,
    /// The smallest cached rate / fresh R' seen, and at what t.
    worst: (f64, f64),
    /// The smallest R' / (B) and the largest R' / sup over the modes.
    below_b: f64,
    over_sup: f64,
}

impl Observer for BoundCheck {
    fn on_step(&mut self, t: f64, phi: &[f64]) {
        let c = &mut self.column;
        c.rate(phi, &mut self.rate).unwrap();
        let (v, coupling) = (c.last_velocity(), c.last_couplings());
        let fresh = rate_bound(&c.model, &c.grid, phi, v, coupling);
        let used = self.cached.rate(|| fresh);
        if fresh > 0.0 && used / fresh < self.worst.0 {
            self.worst = (used / fresh, t);
        }
        let (b, _) = max_rate(&c.model, &c.grid, phi, v, false);
        if b > 0.0 {
            self.below_b = self.below_b.min(fresh / b);
        }
        if self.states % 500 == 0 {
            let sup = (0..phi.len())
                .filter_map(|k| cell_symbol(&c.model, &c.grid, phi, v, k))
                .map(|s| s.exact_rate())
                .fold(0.0, f64::max);
            if sup > 0.0 {
                self.over_sup = self.over_sup.max(fresh / sup);
            }
        }
        self.states += 1;
    }
    fn on_output(&mut self, _t: f64, _phi: &[f64], _v: &[f64]) {}
    fn on_delay(&mut self, _t: f64) {}
}

#[test]
fn the_lazily_refreshed_bound_never_falls_below_a_fresh_one() {
    // The step rule evaluates R' (rate_bound) at an interval set by its measured drift and uses
    // it with a margin between evaluations (CachedRate, docs/explicit-stability.md, section 5).
    // Along the default case's collapse and compaction (N = 1000, CFL 0.5, to 20 t_s) and a long
    // compaction on a coarse grid (N = 200, CFL 1, to 1e3 t_s): at every accepted state the
    // cached rate is at least 0.6 of the fresh R' of that state: a step at most 1.67x the
    // every-step rule's where R' binds, which in the bed lies 3.9-29x below forward Euler's limit
    // (doc, section 5), and where transport binds the step's own fresh speed sets it. Measured:
    // 0.87 (N = 1000) and 0.71 (N = 200) at worst, at jumps of the largest R'_k between cells,
    // which no drift measured before them announces (38 and 17 evaluations found R' above the
    // margin). R' is evaluated at under a quarter of the states. R' itself is at least the sampled rate (B) (up to the rounding of c, read from the
    // velocity solve) and at most twice the supremum over the modes.
    for (cells, cfl, t_end) in [(1000, 0.5, 20.0), (200, 1.0, 1e3)] {
        let model = Model::new(&Params {
            cells,
            ..Params::default()
        });
        let mut column = Column::new(model, cells);
        let mut phi = column.initial_state();
        let mut check = BoundCheck {
            column: Column::new(model, cells),
            rate: vec![0.0; cells],
            cached: CachedRate::new(),
            states: 0,
            worst: (f64::INFINITY, 0.0),
            below_b: f64::INFINITY,
            over_sup: 0.0,
        };
        ExplicitEuler::new(StepRule::Cfl(cfl))
            .integrate(
                &mut column,
                &mut phi,
                &OutputPlan::new(vec![], t_end),
                &mut check,
            )
            .expect("the default case runs");
        let c = &check.cached;
        eprintln!(
            "N = {cells}, CFL {cfl}: {} states, {} evaluations of R', {} exceeded; cached / fresh \
             >= {:.6} (t = {}), R' / (B) >= {:.6}, R' / sup <= {:.4}",
            check.states,
            c.refreshes,
            c.exceeded,
            check.worst.0,
            check.worst.1,
            check.below_b,
            check.over_sup
        );
        assert!(
            check.worst.0 >= 0.6,
            "N = {cells}: cached rate {} of the fresh R' at t = {}",
            check.worst.0,
            check.worst.1
        );
        assert!(c.margin() <= BOUND_MAX_MARGIN);
        assert!(
            4 * c.refreshes < check.states,
            "N = {cells}: {} evaluations",
            c.refreshes
        );
        assert!(
            check.below_b >= 1.0 - 1e-12,
            "N = {cells}: R' / (B) = {}",
            check.below_b
        );
        assert!(
            check.over_sup <= 2.0,
            "N = {cells}: R' / sup = {}",
            check.over_sup
        );
    }
}

#[test]
fn the_cfl_rule_stays_unflagged_and_accurate_to_300_t_s() {
    // Explicit, default case, N = 1000, CFL 0.5 to t = 300 t_s: |h - h_IDA| <= 2e-5
    // at the output times, and the detector never fires.
    let times: Vec<f64> = vec![1.0, 3.0, 10.0, 30.0, 100.0, 200.0, 300.0];
    let explicit = completed(&explicit_case(1000, 300.0, 0.5, times.clone()));
    assert!(
        explicit.stats.instability.is_none(),
        "{:?}",
        explicit.stats.instability
    );
    let ida = ida_run(1000, 300.0, times.clone(), 1e-8, 1e-12);
    let e = gelcollapse::validation::compare(&explicit, &ida);
    assert!(e.complete);
    // From the compaction on (t >= 10 t_s) 2e-5. During the linear collapse (t = 1, 3) the step
    // is the transport CFL step (positivity, dt = cfl dz/|v|) and the error is forward Euler's
    // first-order time error: 4.3e-5 H at t = 1 and 9.3e-5 at t = 3 at CFL 0.5, halving with the
    // CFL number (checked below): 2e-5 is not reachable there at CFL 0.5, 1e-4 is the bound.
    for (t, dh) in e.times.iter().zip(&e.h) {
        let tol = if *t >= 10.0 { 2e-5 } else { 1e-4 };
        assert!(
            *dh <= tol,
            "t = {t}: |h - h_IDA| = {dh:e}, errors {:?}",
            e.h
        );
    }
    eprintln!("|h - h_IDA| at {:?}: {:?}", e.times, e.h);
    // No neighbour alternation in the bed beyond the semi-discrete solution's own: the explicit
    // profile at 300 t_s minus IDA's (both hold the converged solution's checkerboard, ~3e-3 in
    // phi) has no cell-to-cell sign alternation above 5e-5, and it stays at forward Euler's
    // first-order error, largest at the bed's surface cells. Measured with the Krylov step:
    // -1.2e-4 and -1.0e-4 in the two top bed cells; alternating differences of 1e-5 to 2.4e-5
    // in the 30 cells below them (cells 336-358 of 1000), under 1 % of that checkerboard and
    // not growing (the detector stays silent).
    let (a, b) = (
        explicit.trajectory.snapshots.last().unwrap(),
        ida.trajectory.snapshots.last().unwrap(),
    );
    assert_eq!((a.t, b.t), (300.0, 300.0));
    let d: Vec<f64> = a.phi.iter().zip(&b.phi).map(|(x, y)| x - y).collect();
    let dphi = d.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let alternations = d
        .windows(2)
        .filter(|w| w[0] * w[1] < 0.0 && w[0].abs().min(w[1].abs()) > 5e-5)
        .count();
    assert_eq!(
        alternations, 0,
        "neighbour alternation of phi - phi_IDA: {d:?}"
    );
    assert!(dphi < 2e-4, "max |phi - phi_IDA| at 300 t_s = {dphi:e}");
}

#[test]
fn the_linear_collapse_error_is_first_order_in_the_cfl_number() {
    // The 2e-5 at t = 1, 3 t_s of the test above: the error of CFL 0.5 there is forward Euler's time
    // error, not the output landing or the step rule: it halves when the CFL number halves.
    let times = vec![1.0, 3.0];
    let ida = ida_run(1000, 3.0, times.clone(), 1e-9, 1e-13);
    let err = |cfl| {
        gelcollapse::validation::compare(
            &completed(&explicit_case(1000, 3.0, cfl, times.clone())),
            &ida,
        )
        .h
    };
    let (e1, e2) = (err(0.5), err(0.25));
    for (a, b) in e1.iter().zip(&e2) {
        let r = b / a;
        assert!(
            (0.4..0.6).contains(&r),
            "errors {e1:?} at CFL 0.5, {e2:?} at 0.25"
        );
    }
    eprintln!("|h - h_IDA| at t = 1, 3: CFL 0.5 {e1:?}, CFL 0.25 {e2:?}");
}

/// The default case on `cells` cells with IDA at (rtol, atol), run to completion.
fn ida_run(
    cells: usize,
    t_end: f64,
    times: Vec<f64>,
    rtol: f64,
    atol: f64,
) -> gelcollapse::simulation::RunRecord {
    let mut config = explicit_case(cells, t_end, 0.5, times);
    config.solver.kind = SolverKind::Ida;
    config.solver.rtol = rtol;
    config.solver.atol = atol;
    completed(&config)
}

/// The dense Jacobian of the reduced ODE over the occupied cells (central differences of
/// `Column::rate`): empty cells stay empty, their rows hold only the diagonal.
fn occupied_jacobian(column: &mut Column, phi: &[f64]) -> nalgebra::DMatrix<f64> {
    let occ: Vec<usize> = (0..phi.len()).filter(|&k| phi[k] > 0.0).collect();
    let phi_m = column.model.phi_m;
    common::states::rate_jacobian(column, phi, &occ, |p| 1e-6 * (phi_m - p).min(p))
}

/// IDA states (rtol 1e-8) of the default case on `cells` cells at `times`, cells below 1e-12
/// set to 0 (the supernatant: empty cells stay empty).
fn ida_states(
    cells: usize,
    times: Vec<f64>,
) -> (gelcollapse::simulation::RunRecord, Vec<(f64, Vec<f64>)>) {
    let t_end = *times.last().unwrap();
    let r = ida_run(cells, t_end, times, 1e-8, 1e-12);
    let states = r
        .trajectory
        .snapshots
        .iter()
        .filter(|s| s.t > 0.0)
        .map(|s| {
            let phi = s
                .phi
                .iter()
                .map(|&p| if p < 1e-12 { 0.0 } else { p })
                .collect();
            (s.t, phi)
        })
        .collect();
    (r, states)
}

/// Forward Euler's exact limit min over eigenvalues of -2 Re/|lambda|^2 (Re < 0) [t_s].
fn dense_limit(column: &mut Column, phi: &[f64]) -> f64 {
    occupied_jacobian(column, phi)
        .complex_eigenvalues()
        .iter()
        .filter(|l| l.re < 0.0)
        .map(|l| -2.0 * l.re / (l.re * l.re + l.im * l.im))
        .fold(f64::INFINITY, f64::min)
}

#[test]
fn the_step_bound_holds_against_dense_eigenvalues_along_a_long_run() {
    // The rule's step at CFL 1, 1/max(R_K, max|v|/dz) (docs/explicit-stability.md,
    // eq. (K)), lies between forward Euler's exact limit (dense eigenvalues of the assembled
    // Jacobian) and 2x below it, at states of an IDA run of the default case (N = 200) through
    // the linear collapse and the compaction to 1000 t_s. (Where transport binds the ratio is
    // exactly 2: the upwind matrix is triangular; in the bed it is 1/S = 1.67.) The old cheap
    // frozen-coefficient rate alone is 5-30x below it in the bed.
    let cells = 200;
    let (r, states) = ida_states(cells, vec![1.0, 3.0, 10.0, 30.0, 100.0, 300.0, 1000.0]);
    let mut column = Column::new(r.model, cells);
    let mut worst_cheap = 0.0f64;
    for (t, phi) in &states {
        let limit = dense_limit(&mut column, phi);
        let mut rate = vec![0.0; cells];
        column.rate(phi, &mut rate).unwrap();
        let v = column.last_velocity().to_vec();
        let speed = column.max_carrying_speed(phi);
        let mut bound = StepBound::new(cells);
        let rule = bound
            .rate(
                &column.model,
                &column.grid,
                phi,
                &v,
                column.last_couplings(),
                speed,
            )
            .max(speed / column.grid.dz);
        let step = 1.0 / rule;
        assert!(step <= limit, "t = {t}: step {step:e} > limit {limit:e}");
        assert!(
            step >= limit / 2.05,
            "t = {t}: step {step:e} more than 2x below the limit {limit:e}"
        );
        let (cheap, _) = max_rate(&column.model, &column.grid, phi, &v, false);
        worst_cheap = worst_cheap.max(limit * cheap.max(speed / column.grid.dz));
        eprintln!(
            "t = {t}: limit {limit:.4e}, rule step {step:.4e}, ratio {:.3}; cheap ratio {:.2}",
            limit / step,
            limit * cheap.max(speed / column.grid.dz)
        );
    }
    // The Krylov estimate is what brings it within 2x: the cheap rate alone is not.
    assert!(worst_cheap > 5.0, "{worst_cheap}");
}

#[test]
fn cfl_one_keeps_every_cell_admissible() {
    // At cfl = 1 an emptying cell's update is 0 up to rounding; the rule keeps dt |v|/dz below 1
    // (it failed at 0.158 t_s with phi = -1.9e-34 before).
    let r = completed(&explicit_case(1000, 4.0, 1.0, vec![4.0]));
    let (lo, hi) = r.trajectory.phi_range;
    assert!(lo >= 0.0 && hi < r.model.phi_m);
}

#[test]
fn a_fixed_step_above_the_limit_is_flagged_by_the_detector() {
    // A fixed step well above forward Euler's limit is flagged within the run. From
    // the IDA state at 100 t_s (N = 200; the supernatant's traces below 1e-6 emptied, else the
    // fixed step first fails positivity in them: dt |v|/dz > 1 there), forward Euler with
    // dt = k L, L the exact limit of the dense eigenvalues (limiting pair -0.0209 + 0.582i,
    // |1 + dt lambda| = 1.015 at k = 3, 1.050 at k = 5). The bed's mode grows the alternating
    // amplitude 7x in 30-35 steps, then the bed top passes phi_m (step 748 at k = 3, 90 at
    // k = 5): the detector fires first (docs/explicit-stability.md, section 6; the rule before,
    // 8x at 5 % per step, never fired in either run). Below the limit (k = 0.5) it stays quiet.
    use gelcollapse::integrators::{ExplicitEuler, Integrator, OutputPlan, StepRule};
    let cells = 200;
    let t0 = 100.0;
    let (r, _) = ida_states(cells, vec![t0]);
    let phi0: Vec<f64> = r
        .trajectory
        .snapshots
        .last()
        .unwrap()
        .phi
        .iter()
        .map(|&p| if p < 1e-6 { 0.0 } else { p })
        .collect();
    let top = phi0.iter().rposition(|&p| p > 0.0).unwrap();
    let mut column = Column::new(r.model, cells);
    let limit = dense_limit(&mut column, &phi0);
    for (k, steps) in [(3.0, 1000.0), (5.0, 1000.0), (0.5, 2000.0)] {
        let dt = k * limit;
        let t_end = t0 + steps * dt;
        let mut phi = phi0.clone();
        let mut euler = ExplicitEuler::new(StepRule::Fixed(dt));
        let plan = OutputPlan::new(vec![t_end], t_end);
        let observer = &mut gelcollapse::integrators::observer::NullObserver;
        let (stats, failed_at) =
            match euler.integrate_from(&mut column, &mut phi, t0, &plan, observer) {
                Ok(stats) => (stats, None),
                Err(f) => {
                    let step = f.stats.steps + 1;
                    (f.stats, Some(step))
                }
            };
        eprintln!(
            "k = {k}: dt = {dt:.4e}, {} steps, failed at step {failed_at:?}, {:?}",
            stats.steps, stats.instability
        );
        if k < 1.0 {
            assert!(failed_at.is_none());
            assert!(stats.instability.is_none(), "{:?}", stats.instability);
            continue;
        }
        let found = stats.instability.expect("the detector fires");
        // Before any failure, in the top of the bed (the mode's cells).
        assert!(failed_at.map_or(true, |s| found.step < s), "{found:?}");
        assert!(found.t > t0 && found.t <= t0 + stats.steps as f64 * dt * (1.0 + 1e-12));
        assert!(
            found.cells.0 + 20 >= top && found.cells.1 <= top,
            "cells {:?}, top of the bed {top}",
            found.cells
        );
        assert!(found.growth >= 3.0 && found.steps_growing >= 20);
    }
}

#[test]
fn the_cfl_rule_is_never_flagged_at_cfl_half_and_one() {
    // No false alarm of the detector (docs/explicit-stability.md, section 6) with the default
    // rule on the default case to 300 t_s: N = 200 at CFL 0.5 and 1, N = 1000 at CFL 1 (CFL 0.5
    // at N = 1000 is checked above).
    for (cells, cfl) in [(200, 0.5), (200, 1.0), (1000, 1.0)] {
        let r = completed(&explicit_case(cells, 300.0, cfl, vec![300.0]));
        assert!(
            r.stats.instability.is_none(),
            "N = {cells}, CFL {cfl}: {:?}",
            r.stats.instability
        );
    }
}

/// Every `every`-th accepted state of a run, kept.
struct EveryNth {
    every: u64,
    steps: u64,
    states: Vec<(f64, Vec<f64>)>,
}

impl Observer for EveryNth {
    fn on_step(&mut self, t: f64, phi: &[f64]) {
        if self.steps % self.every == 0 {
            self.states.push((t, phi.to_vec()));
        }
        self.steps += 1;
    }
    fn on_output(&mut self, _t: f64, _phi: &[f64], _v: &[f64]) {}
    fn on_delay(&mut self, _t: f64) {}
}

#[test]
fn a_warm_started_krylov_refresh_taken_at_its_safety_lies_below_a_full_one() {
    // A refresh forced within WARM_MAX_AGE steps of the last starts from the last limiting Ritz
    // vector and runs KRYLOV_WARM_DIM Arnoldi steps (docs/explicit-stability.md, section 5);
    // the step rule takes KRYLOV_WARM_SAFETY of its limit. At states of an explicit run of the
    // default case (N = 200, CFL 0.5, to 30 t_s: the bed forms and compacts), each taken
    // WARM_MAX_AGE / 2 steps after the state that seeded the Ritz vector (any state, not only
    // those where a refresh is forced): the warm limit at its safety lies within 2 % of the full
    // estimate of the same state (measured: at most 1.008, at t = 15.8; the full estimate equals
    // forward Euler's exact limit here), and the rule's step with it stays below that limit
    // with the margin KRYLOV_SAFETY leaves for the bound's drift.
    use gelcollapse::discretisation::stability::{
        krylov_limit, krylov_limit_warm, KrylovWork, Linearisation, KRYLOV_SAFETY,
        KRYLOV_WARM_SAFETY, REFRESH_DRIFT, WARM_MAX_AGE,
    };
    let cells = 200;
    let config = explicit_case(cells, 30.0, 0.5, vec![30.0]);
    let model = Model::new(&config.params);
    let mut column = Column::new(model, cells);
    let mut phi = vec![config.params.phi0; cells];
    let mut keep = EveryNth {
        every: u64::from(WARM_MAX_AGE / 2),
        steps: 0,
        states: Vec::new(),
    };
    ExplicitEuler::new(StepRule::Cfl(0.5))
        .integrate(
            &mut column,
            &mut phi,
            &OutputPlan::new(vec![30.0], 30.0),
            &mut keep,
        )
        .unwrap();
    let (mut lin, mut rate) = (Linearisation::new(cells), vec![0.0; cells]);
    fn limit_at(
        column: &mut Column,
        lin: &mut Linearisation,
        phi: &[f64],
        work: &mut KrylovWork,
        warm: bool,
    ) -> f64 {
        column.rate(phi, &mut vec![0.0; phi.len()]).unwrap();
        lin.assemble(&column.model, &column.grid, phi, column.last_velocity());
        if warm {
            krylov_limit_warm(lin, phi, work).0
        } else {
            krylov_limit(lin, phi, work).0
        }
    }
    let (mut compared, mut worst, mut worst_dense) = (0, 0.0f64, 0.0f64);
    for pair in keep.states.windows(2) {
        let ((_, seed), (t, phi)) = (&pair[0], &pair[1]);
        let mut work = KrylovWork::new(cells);
        let seeded = limit_at(&mut column, &mut lin, seed, &mut work, false);
        let warm = limit_at(&mut column, &mut lin, phi, &mut work, true);
        let full = limit_at(
            &mut column,
            &mut lin,
            phi,
            &mut KrylovWork::new(cells),
            false,
        );
        if !(seeded.is_finite() && warm.is_finite() && full.is_finite()) {
            continue; // no bed mode to estimate (the column before the bed forms)
        }
        column.rate(phi, &mut rate).unwrap();
        let dense = dense_limit(&mut column, phi);
        let (r, rd) = (
            KRYLOV_WARM_SAFETY * warm / full,
            KRYLOV_WARM_SAFETY * warm / dense,
        );
        worst = worst.max(r);
        worst_dense = worst_dense.max(rd);
        eprintln!("t = {t:.3}: safety x warm / full {r:.4}, / exact {rd:.4}");
        assert!(
            r <= 1.02,
            "t = {t}: warm {warm:e} x safety 2 % above the full {full:e}"
        );
        // The rule's step at cfl = 1 with this estimate, after the drift of the bound that
        // forces the next refresh, still below forward Euler's limit.
        let step = KRYLOV_SAFETY * rd * (1.0 + REFRESH_DRIFT);
        assert!(
            step < 0.95,
            "t = {t}: the step reaches {step:.3} of the limit"
        );
        compared += 1;
    }
    eprintln!(
        "{compared} states: safety x warm / full at most {worst:.4}, / exact {worst_dense:.4}"
    );
    assert!(compared >= 20, "only {compared} states with a bed");
}

/// A [`StepBound`] fed every accepted state of a run, as the explicit integrator's own is, that
/// compares the limit each of its Krylov refreshes takes with references at the same state.
struct RefreshCheck {
    column: Column,
    bound: StepBound,
    rate: Vec<f64>,
    /// Compare with the dense eigenvalues too (small grids only).
    dense: bool,
    /// The largest taken / reference limit: against 96 Arnoldi steps, and the dense limit.
    worst: (f64, f64),
    compared: u64,
}

impl RefreshCheck {
    fn new(model: Model, cells: usize, dense: bool) -> Self {
        Self {
            column: Column::new(model, cells),
            bound: StepBound::new(cells),
            rate: vec![0.0; cells],
            dense,
            worst: (0.0, 0.0),
            compared: 0,
        }
    }

    fn look(&mut self, t: f64, phi: &[f64]) {
        use gelcollapse::discretisation::stability::{
            krylov_limit_unstopped, KrylovWork, Linearisation, KRYLOV_SAFETY,
        };
        let c = &mut self.column;
        let speed = c.rate_and_carrying_speed(phi, &mut self.rate).unwrap();
        let before = self.bound.refreshes;
        let (v, coupling) = (c.last_velocity(), c.last_couplings());
        self.bound.rate(&c.model, &c.grid, phi, v, coupling, speed);
        if self.bound.refreshes == before || self.bound.krylov_rate() <= 0.0 {
            return;
        }
        let taken = 1.0 / (KRYLOV_SAFETY * self.bound.krylov_rate());
        let n = phi.len();
        let mut lin = Linearisation::new(n);
        lin.assemble(&c.model, &c.grid, phi, v);
        let long = krylov_limit_unstopped(&mut lin, phi, &mut KrylovWork::with_steps(n, 96)).0;
        if !long.is_finite() {
            return; // no mode with Re < 0 to estimate
        }
        let r = taken / long;
        self.worst.0 = self.worst.0.max(r);
        assert!(
            r <= 1.02,
            "N = {n}, t = {t}: taken limit {taken:e} is {r:.4} x the 96-step one"
        );
        if self.dense {
            let rd = taken / dense_limit(&mut self.column, phi);
            self.worst.1 = self.worst.1.max(rd);
            assert!(rd <= 1.02, "N = {n}, t = {t}: {rd:.4} x the dense limit");
        }
        self.compared += 1;
    }
}

impl Observer for RefreshCheck {
    fn on_step(&mut self, t: f64, phi: &[f64]) {
        self.look(t, phi);
    }
    fn on_output(&mut self, _t: f64, _phi: &[f64], _v: &[f64]) {}
    fn on_delay(&mut self, _t: f64) {}
}

#[test]
fn the_krylov_refreshes_of_real_runs_lie_below_converged_limits() {
    // Every Krylov refresh the step rule makes along explicit runs of the default case at CFL
    // 0.5 (full estimates that stop once their limit stalls, warm-started ones at their
    // safety; docs/explicit-stability.md, section 5) takes a limit at most 2 % above forward
    // Euler's limit at that state: the one of 96 Arnoldi steps without the early stop, and at
    // N = 200 the dense eigenvalues' (measured: at most 1.0043 and 1.0002; a stall tolerance
    // of 1 % instead of 0.5 % reaches 1.036, warm estimates taken whole 1.034). With S = 0.6
    // and the 50 % drift of the bound that forces the next refresh, the rule's step then stays
    // within 0.6 x 1.02 x 1.5 = 0.92 of the limit. The runs: N = 8000 to 0.5 t_s (the bed
    // forming: 11 refreshes, 8 warm), N = 1000 to 4 t_s (6, 5 warm) and to 30 t_s (the
    // compaction: 159, most of them full at the end of their interval), N = 200 to 300 t_s.
    for (cells, t_end, dense, min_full, min_warm) in [
        (8000usize, 0.5, false, 2, 5),
        (1000, 4.0, false, 1, 3),
        (1000, 30.0, false, 100, 3),
        (200, 300.0, true, 50, 3),
    ] {
        let config = explicit_case(cells, t_end, 0.5, vec![t_end]);
        let model = Model::new(&config.params);
        let mut column = Column::new(model, cells);
        let mut phi = vec![config.params.phi0; cells];
        let mut check = RefreshCheck::new(model, cells, dense);
        check.look(0.0, &phi.clone());
        ExplicitEuler::new(StepRule::Cfl(0.5))
            .integrate(
                &mut column,
                &mut phi,
                &OutputPlan::new(vec![t_end], t_end),
                &mut check,
            )
            .unwrap();
        let (refreshes, warm) = (check.bound.refreshes, check.bound.warm_refreshes);
        eprintln!(
            "N = {cells} to {t_end} t_s: {refreshes} refreshes ({warm} warm), {} compared; \
             taken / 96-step limit at most {:.4}, / dense {:.4}",
            check.compared, check.worst.0, check.worst.1
        );
        assert!(
            refreshes - warm >= min_full && warm >= min_warm,
            "N = {cells}: {refreshes} refreshes, {warm} warm"
        );
    }
}
