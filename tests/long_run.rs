//! Long compaction runs: t = 1e3 t_s at N = 1000 is routine (a benchmark too: the
//! test prints wall time and steps), outputs are logarithmic in time, `--solver auto` hands
//! over to IDA once the interface meets the bed, and the progress bar stays off a pipe.

use gelcollapse::integrators::SolverKind;
use gelcollapse::simulation::{run, RunConfig, SolverSettings};
use predicates::prelude::*;

use crate::common;

fn long(kind: SolverKind) -> RunConfig {
    RunConfig {
        t_end: 1e3,
        times: gelcollapse::integrators::OutputPlan::logarithmic(1e3, 0.1, 10)
            .times()
            .to_vec(),
        solver: SolverSettings {
            kind,
            ..SolverSettings::default()
        },
        ..RunConfig::default()
    }
}

#[test]
fn ida_and_auto_reach_1e3_t_s_at_n_1000_and_agree() {
    let ida = run(&long(SolverKind::Ida));
    let auto = run(&long(SolverKind::Auto));
    for r in [&ida, &auto] {
        assert!(r.failure.is_none(), "{:?}", r.failure);
        assert_eq!(r.trajectory.t_last(), 1e3);
        println!(
            "{}: t = 1e3 t_s, N = 1000: {} steps, {:.2} s, largest step {:.3} t_s, h = {:.6}",
            r.stats.name,
            r.stats.steps,
            r.stats.wall_s,
            r.stats.max_step,
            r.trajectory.h_last()
        );
        // Compacting towards h_inf = phi0/phi_m H from above.
        let h_inf = r.derived.h_inf;
        assert!(r.trajectory.h_last() > h_inf && r.trajectory.h_last() < h_inf + 0.01);
    }
    // IDA's step grows by orders of magnitude once the bed settles.
    assert!(ida.stats.max_step > 1.0, "{}", ida.stats.max_step);
    let h = auto.stats.handover.as_ref().expect("auto hands over");
    // After the linear collapse (about 2.1 t_s for this case, docs/model.md), long before t_end.
    assert!(h.t > 1.5 && h.t < 10.0, "{h:?}");
    assert!(h.reason.contains("met the bed"), "{}", h.reason);
    let (a, b) = (ida.trajectory.h_last(), auto.trajectory.h_last());
    assert!((a - b).abs() < 1e-4, "h(t_end): ida {a}, auto {b}");
}

#[test]
fn long_runs_default_to_log_times_a_log_axis_and_a_quiet_bar_on_a_pipe() {
    let (_dir, out) = common::temp_out("o");
    let args = [
        "run", "--solver", "auto", "--cells", "200", "--t-end", "200",
    ];
    common::into(&out, &args)
        .success()
        .stdout(predicate::str::contains("handover to IDA at t ="))
        .stdout(predicate::str::contains("steps | dt =").not());
    let s = common::read_json(&out.join("summary.json"));
    let times: Vec<f64> = s["run"]["output_times"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| t.as_f64().unwrap())
        .collect();
    assert_eq!(times[0], 0.0);
    assert_eq!(times[1], 0.1);
    assert_eq!(*times.last().unwrap(), 200.0);
    // 10 per decade: 0.1 .. 200 is 3.3 decades.
    assert_eq!(times.len(), 2 + 34);
    assert!(s["solver"]["handover"]["t"].as_f64().unwrap() > 0.0);
    assert!(s["solver"]["handover"]["reason"].is_string());
    assert!(out.join("interface.svg").is_file(), "the log-axis plot");
    // --log-times false restores uniform times.
    // --force: a different run into the same folder, on purpose.
    let args = [
        "run",
        "--cells",
        "100",
        "--t-end",
        "60",
        "--log-times",
        "false",
        "--force",
    ];
    common::into(&out, &args).success();
    let s = common::read_json(&out.join("summary.json"));
    assert_eq!(s["run"]["output_times"].as_array().unwrap().len(), 41);
}

/// IDA restarted from states of the compaction (as `resume` and `--solver auto` restart it)
/// reaches t = 1e4 t_s at rtol 1e-6. The two restart times are measured failures of the build
/// before src/integrators/packing_gap.rs (N = 1000): from 1100 t_s IDACalcIC ended in
/// IDA_LINESEARCH_FAIL when it started from zero velocities; from 1898.7 t_s IDA's weights let
/// the top cell of the bed step over phi_m near 6500 t_s (IDA_REP_RES_ERR). h(1e4) agrees with
/// the restart at rtol 1e-8 within the time error of rtol 1e-6.
#[test]
fn ida_restarted_in_the_compaction_reaches_1e4_t_s_beside_the_packing_limit() {
    use gelcollapse::discretisation::Column;
    use gelcollapse::integrators::{IdaSolver, Integrator, OutputPlan};
    use gelcollapse::observables::Trajectory;
    use gelcollapse::physics::{Model, Params};
    let cells = 1000;
    let model = Model::new(&Params {
        cells,
        ..Params::default()
    });
    let mut column = Column::new(model, cells);
    for t1 in [1100.0, 1898.7] {
        let mut phi = column.initial_state();
        let mut before = Trajectory::new(column.grid, model.phi0);
        IdaSolver::new(1e-6, 1e-10)
            .integrate(
                &mut column,
                &mut phi,
                &OutputPlan::new(vec![t1], t1),
                &mut before,
            )
            .unwrap_or_else(|f| panic!("to {t1}: {f}"));
        let mut h_end = Vec::new();
        for rtol in [1e-6, 1e-8] {
            let mut state = phi.clone();
            let mut after = Trajectory::new(column.grid, model.phi0);
            let stats = IdaSolver::new(rtol, 1e-10)
                .integrate_from(
                    &mut column,
                    &mut state,
                    t1,
                    &OutputPlan::new(vec![1e4], 1e4),
                    &mut after,
                )
                .unwrap_or_else(|f| panic!("restarted at {t1} t_s, rtol {rtol}: {f}"));
            assert_eq!(after.t_last(), 1e4);
            assert!(state.iter().all(|&p| p < model.phi_m));
            println!(
                "restart at {t1} t_s, rtol {rtol}: {} steps, h(1e4) = {:.10}",
                stats.steps,
                after.h_last()
            );
            h_end.push(after.h_last());
        }
        assert!((h_end[0] - h_end[1]).abs() < 1e-7, "{h_end:?}");
    }
}

/// `--solver auto` to 1e4 t_s on the default case (N = 1000): the explicit part, then IDA with
/// the velocities eliminated from its Newton solve. Before IDA refused Newton corrections that
/// carry a cell to phi_m (`ColumnDae::solve_newton`), this run ended at 6486 t_s with cell 357 at
/// phi = 0.7000093 (IDA_REP_RES_ERR): IDA takes a step's last correction without evaluating
/// the residual there.
#[test]
fn auto_reaches_1e4_t_s_on_the_default_case() {
    let mut config = long(SolverKind::Auto);
    config.t_end = 1e4;
    config.times = gelcollapse::integrators::OutputPlan::logarithmic(1e4, 0.1, 10)
        .times()
        .to_vec();
    let r = run(&config);
    assert!(r.failure.is_none(), "{:?}", r.failure);
    assert_eq!(r.trajectory.t_last(), 1e4);
    let h_inf = r.derived.h_inf;
    assert!(r.trajectory.h_last() > h_inf && r.trajectory.h_last() < h_inf + 0.003);
    assert!(r.mass_error < 1e-13, "{}", r.mass_error);
    println!(
        "auto to 1e4 t_s: {} steps, {:.2} s, h = {:.8}",
        r.stats.steps,
        r.stats.wall_s,
        r.trajectory.h_last()
    );
}

/// Coarse grids to 1e4 t_s with IDA and CVODE: both cap each cell's tolerance, its absolute
/// part too, at a fraction of its gap to phi_m (`integrators::packing_gap`). Before CVODE had
/// those weights it ended at 931 t_s at N = 200 and at 3392 t_s at N = 400 (rtol 1e-6,
/// CV_REPTD_RHSFUNC_ERR with a cell beyond phi_m); before the absolute part was capped IDA took
/// 45327 steps in this run at N = 200.
#[test]
fn ida_and_cvode_reach_1e4_t_s_on_coarse_grids_and_agree() {
    for cells in [200, 400] {
        let h: Vec<f64> = [SolverKind::Ida, SolverKind::Cvode]
            .into_iter()
            .map(|kind| {
                let mut config = long(kind);
                config.params.cells = cells;
                config.t_end = 1e4;
                config.times = gelcollapse::integrators::OutputPlan::logarithmic(1e4, 0.1, 10)
                    .times()
                    .to_vec();
                let r = run(&config);
                assert!(
                    r.failure.is_none(),
                    "{kind:?}, N = {cells}: {:?}",
                    r.failure
                );
                assert_eq!(r.trajectory.t_last(), 1e4);
                assert!(r.mass_error < 1e-13, "{}", r.mass_error);
                assert!(
                    r.stats.steps < 15_000,
                    "{kind:?}, N = {cells}: {} steps",
                    r.stats.steps
                );
                r.trajectory.h_last()
            })
            .collect();
        // Measured: 7e-8 H at N = 200, 1.1e-7 H at N = 400.
        assert!((h[0] - h[1]).abs() < 1e-6, "N = {cells}: {h:?}");
    }
}
