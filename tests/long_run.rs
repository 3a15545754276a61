//! Long compaction runs (issue 5): t = 1e3 t_s at N = 1000 is routine (a benchmark too: the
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
    // After the linear collapse (about 2.1 t_s for this case, MODEL.md), long before t_end.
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
