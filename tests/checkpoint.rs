//! Checkpoints and `gelcollapse resume`: a run interrupted by a signal and resumed
//! matches an uninterrupted one; a truncated or corrupt checkpoint is refused with exit 2.
//!
//! The interrupted runs pause after a given step (the hidden `--pause-after-step`) and are sent
//! SIGTERM once they say so: the signal lands at that step whatever the machine's speed.

use assert_cmd::cargo::CommandCargoExt;
use gelcollapse::integrators::SolverKind;
use predicates::prelude::*;
use std::path::Path;
use std::process::{Command as Std, Stdio};

use crate::common;
use common::Ends;

fn summary(dir: &Path) -> serde_json::Value {
    common::read_json(&dir.join("summary.json"))
}

fn final_profile(dir: &Path) -> Vec<f64> {
    let text = std::fs::read_to_string(dir.join("profiles.csv")).unwrap();
    let rows: Vec<Vec<f64>> = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect();
    let t_end = rows.last().unwrap()[0];
    rows.iter()
        .filter(|r| r[0] == t_end)
        .map(|r| r[2])
        .collect()
}

/// Starts `run` with `flags` into `out`, sends SIGTERM once it has paused after step `step`;
/// returns the exit code.
fn interrupt(flags: &[&str], out: &Path, step: u64) -> i32 {
    let child = Std::cargo_bin("gelcollapse")
        .unwrap()
        .arg("run")
        .args(flags)
        .args(["--pause-after-step", &step.to_string()])
        .args(["--out", out.to_str().unwrap()])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let (code, err) = common::until_paused(child).signal("TERM");
    let code = code.unwrap_or(-1);
    assert!(
        err.contains(&format!("after {step} steps"))
            && err.contains("interrupted by SIGTERM")
            && err.contains("gelcollapse resume"),
        "{err}"
    );
    code
}

fn uninterrupted(flags: &[&str], out: &Path) {
    common::gelcollapse()
        .arg("run")
        .args(flags)
        .args(["--out", out.to_str().unwrap()])
        .assert()
        .success();
}

fn resume(out: &Path) {
    common::gelcollapse()
        .args(["resume", out.join("checkpoint.gck").to_str().unwrap()])
        .assert()
        .success()
        .stdout(predicate::str::contains("resuming"));
}

#[test]
fn an_ida_run_interrupted_by_sigterm_and_resumed_matches_an_uninterrupted_one() {
    let dir = tempfile::tempdir().unwrap();
    let flags = [
        "--solver", "ida", "--t-end", "2e3", "--rtol", "1e-8", "--cells", "1000",
    ];
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    uninterrupted(&flags, &a);
    assert_eq!(
        interrupt(&flags, &b, 200),
        143,
        "killed by SIGTERM, exit 128 + 15"
    );
    let interrupted = summary(&b);
    assert_eq!(interrupted["results"]["status"], "interrupted");
    assert!(interrupted["results"]["checkpoint"]
        .as_str()
        .unwrap()
        .ends_with("checkpoint.gck"));
    assert!(interrupted["results"]["t_reached"].as_f64().unwrap() > 0.0);
    resume(&b);
    assert!(
        !b.join("checkpoint.gck").exists(),
        "removed once the run completed"
    );
    let (sa, sb) = (summary(&a), summary(&b));
    assert!(!sb["solver"]["resumed_at"].as_array().unwrap().is_empty());
    // IDA restarts at order 1 at every checkpoint: equal to the solver tolerance.
    let (ha, hb) = (
        sa["results"]["h_final"].as_f64().unwrap(),
        sb["results"]["h_final"].as_f64().unwrap(),
    );
    assert!((ha - hb).abs() < 1e-5, "h(t_end) {ha} vs {hb}");
    let (pa, pb) = (final_profile(&a), final_profile(&b));
    assert_eq!(pa.len(), pb.len());
    let l1: f64 = pa.iter().zip(&pb).map(|(x, y)| (x - y).abs()).sum::<f64>() / pa.len() as f64;
    assert!(l1 < 1e-5, "L1 difference of the final profiles {l1}");
    assert_eq!(sa["run"]["output_times"], sb["run"]["output_times"]);
    assert_eq!(sa["results"]["T_d"], sb["results"]["T_d"]);
}

#[test]
fn an_explicit_run_resumed_from_its_checkpoint_matches_the_uninterrupted_one() {
    let dir = tempfile::tempdir().unwrap();
    let flags = ["--solver", "explicit", "--t-end", "100", "--cells", "1000"];
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    uninterrupted(&flags, &a);
    assert_eq!(interrupt(&flags, &b, 5000), 143);
    resume(&b);
    // The state is phi alone, but the step rule's memory is not in the checkpoint: the held
    // bound R' and the Krylov estimate are evaluated afresh at the resumed state, so the steps
    // after it differ by the bound's margin (docs/explicit-stability.md, section 5), and the
    // trajectories by forward Euler's time error of that difference.
    let (sa, sb) = (summary(&a), summary(&b));
    let (ha, hb) = (
        sa["results"]["h_final"].as_f64().unwrap(),
        sb["results"]["h_final"].as_f64().unwrap(),
    );
    let (pa, pb) = (final_profile(&a), final_profile(&b));
    assert_eq!(pa.len(), pb.len());
    let l1: f64 = pa.iter().zip(&pb).map(|(x, y)| (x - y).abs()).sum::<f64>() / pa.len() as f64;
    // Measured: 9.7e-11 in h(t_end), 9.0e-10 in the profile's L1 (for interruptions at other
    // steps, hence the headroom).
    assert!((ha - hb).abs() < 1e-7, "h(t_end) {ha} vs {hb}");
    assert!(l1 < 1e-7, "L1 difference of the final profiles {l1}");
    assert_eq!(sa["run"]["output_times"], sb["run"]["output_times"]);
    assert_eq!(sa["results"]["T_d"], sb["results"]["T_d"]);
}

#[test]
fn truncated_and_corrupt_checkpoints_are_refused_with_exit_2() {
    let (dir, out) = common::temp_out("a");
    let code = interrupt(
        &[
            "--solver", "ida", "--t-end", "2e3", "--rtol", "1e-8", "--cells", "1000",
        ],
        &out,
        200,
    );
    assert_eq!(code, 143);
    let ck = out.join("checkpoint.gck");
    let bytes = std::fs::read(&ck).unwrap();
    let bad = dir.path().join("bad.gck");
    let refuse = |content: &[u8], why: &str| {
        std::fs::write(&bad, content).unwrap();
        common::gelcollapse()
            .args(["resume", bad.to_str().unwrap()])
            .assert()
            .code(2)
            .stderr(predicate::str::contains("refusing checkpoint"))
            .stderr(predicate::str::contains(why));
    };
    refuse(&bytes[..bytes.len() / 2], "truncated");
    refuse(&bytes[..bytes.len() - 1], "truncated");
    let mut flipped = bytes.clone();
    let i = bytes.len() - 1000;
    flipped[i] ^= 0x10;
    refuse(&flipped, "checksum");
    refuse(
        b"hello world, not a checkpoint",
        "not a gelcollapse checkpoint",
    );
    common::gelcollapse()
        .args(["resume", dir.path().join("missing.gck").to_str().unwrap()])
        .assert()
        .exits_saying(2, "cannot read checkpoint");
    // The original is still good.
    resume(&out);
}

/// Asks for a checkpoint every `every` steps, checks that each one reads back and keeps the
/// state to resume from.
struct Every {
    every: u64,
    seen: u64,
    starts: Vec<gelcollapse::simulation::Start>,
    /// Whether each checkpoint (read back) records auto's handover.
    handed_over: Vec<bool>,
}

impl Every {
    fn new(every: u64) -> Self {
        Self {
            every,
            seen: 0,
            starts: Vec::new(),
            handed_over: Vec::new(),
        }
    }
}

impl gelcollapse::simulation::Monitor for Every {
    fn on_step(&mut self, _t: f64, _phi: &[f64]) {
        self.seen += 1;
    }
    fn checkpoint_due(&mut self) -> bool {
        self.seen % self.every == 0
    }
    fn checkpoint(&mut self, s: &gelcollapse::simulation::RunState<'_>) {
        let ck = gelcollapse::checkpoint::Checkpoint::from_state(s, Path::new("/tmp/x")).unwrap();
        let back = gelcollapse::checkpoint::Checkpoint::from_bytes(&ck.to_bytes()).unwrap();
        assert_eq!(back.phi, s.phi);
        assert_eq!(back.stats.steps, s.stats.steps);
        self.handed_over.push(back.stats.handover.is_some());
        self.starts.push(gelcollapse::simulation::Start {
            t: s.t,
            phi: s.phi.to_vec(),
            faces: s.faces.map(<[f64]>::to_vec),
            trajectory: s.trajectory.clone(),
            stats: s.stats.clone(),
        });
    }
}

/// Every integrator.
const KINDS: [SolverKind; 4] = [
    SolverKind::Ida,
    SolverKind::Cvode,
    SolverKind::Explicit,
    SolverKind::Auto,
];

/// The default case on 200 cells to 20 t_s with `kind`.
fn case(kind: SolverKind) -> gelcollapse::simulation::RunConfig {
    use gelcollapse::simulation::{RunConfig, SolverSettings};
    let mut config = RunConfig {
        t_end: 20.0,
        solver: SolverSettings {
            kind,
            ..SolverSettings::default()
        },
        ..RunConfig::default()
    };
    config.params.cells = 200;
    config.times = vec![0.0, 1.0, 5.0, 10.0, 20.0];
    config
}

#[test]
fn checkpoints_do_not_restart_the_integrator_same_steps_same_result() {
    use gelcollapse::simulation::{run, run_with};
    for kind in KINDS {
        let config = case(kind);
        let plain = run(&config);
        let mut every = Every::new(37);
        let ck = run_with(&config, None, &mut every);
        assert!(every.starts.len() > 5, "{kind:?}: {}", every.starts.len());
        assert!(plain.failure.is_none() && ck.failure.is_none() && !ck.stopped);
        assert_eq!(plain.stats.steps, ck.stats.steps, "{kind:?}");
        let (a, b) = (plain.trajectory.h_last(), ck.trajectory.h_last());
        assert!((a - b).abs() <= 1e-12, "{kind:?}: h_final {a} vs {b}");
        assert_eq!(plain.final_phi, ck.final_phi, "{kind:?}");
        assert!(ck.stats.resumed_at.is_empty());
        if kind == SolverKind::Auto {
            // Checkpoints before the handover (~2 t_s) carry none, those after it do, so that a
            // resumption goes on with IDA.
            let h = &every.handed_over;
            assert!(!h[0] && *h.last().unwrap(), "{h:?}");
            assert!(h.windows(2).all(|w| w[0] <= w[1]), "{h:?}");
            assert!(plain.stats.handover.is_some());
        }
    }
}

#[test]
fn a_run_with_periodic_checkpoints_takes_the_steps_of_one_without() {
    let dir = tempfile::tempdir().unwrap();
    let flags = [
        "--solver",
        "ida",
        "--t-end",
        "2e3",
        "--rtol",
        "1e-8",
        "--cells",
        "1000",
        "--no-progress",
    ];
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    uninterrupted(&flags, &a);
    // A checkpoint every 100 steps (the hidden test flag; --checkpoint-every counts wall time).
    let out = common::gelcollapse()
        .arg("run")
        .args(flags)
        .args([
            "--checkpoint-every-steps",
            "100",
            "--out",
            b.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    let written = text.matches("checkpoint at t =").count();
    assert!(written >= 3, "{written} checkpoints written: {text}");
    assert!(text.contains("(100 steps)"), "{text}");
    assert!(!b.join("checkpoint.gck").exists(), "removed at the end");
    let (sa, sb) = (summary(&a), summary(&b));
    assert_eq!(sa["solver"]["steps"], sb["solver"]["steps"]);
    let (ha, hb) = (
        sa["results"]["h_final"].as_f64().unwrap(),
        sb["results"]["h_final"].as_f64().unwrap(),
    );
    assert!((ha - hb).abs() <= 1e-12, "h_final {ha} vs {hb}");
    assert!(sb["solver"].get("resumed_at").is_none());
}

/// A checkpoint holds the backend's counters at its own time (not those of the start of the
/// integration): every counter grows from one checkpoint to the next, the last is
/// at most the run's total, and a run resumed from a checkpoint ends with the checkpoint's
/// counters plus those of the resumed part.
#[test]
fn checkpoints_hold_the_counters_at_their_time_and_a_resumed_run_adds_them_up() {
    use gelcollapse::integrators::SolverStats;
    use gelcollapse::simulation::{run, run_with, Start};
    let newton = |s: &SolverStats| [s.nonlin_iters, s.lin_setups, s.jac_evals];
    for kind in KINDS {
        let config = case(kind);
        let plain = run(&config);
        let mut m = Every::new(97);
        let ck = run_with(&config, None, &mut m);
        assert_eq!(plain.stats.rhs_evals, ck.stats.rhs_evals, "{kind:?}");
        assert!(
            m.starts.len() >= 3,
            "{kind:?}: {} checkpoints",
            m.starts.len()
        );
        for w in m.starts.windows(2) {
            let (a, b) = (&w[0].stats, &w[1].stats);
            assert!(a.steps < b.steps, "{kind:?}");
            assert!(a.rhs_evals < b.rhs_evals, "{kind:?}: {a:?} then {b:?}");
            if matches!(kind, SolverKind::Ida | SolverKind::Cvode) {
                assert!(a.nonlin_iters.unwrap() > 0, "{kind:?}: {a:?}");
                assert!(a.nonlin_iters < b.nonlin_iters, "{kind:?}");
                for (x, y) in newton(a).into_iter().zip(newton(b)) {
                    assert!(x.unwrap() <= y.unwrap(), "{kind:?}: {a:?} then {b:?}");
                }
            }
        }
        let last = &m.starts.last().unwrap().stats;
        assert!(last.rhs_evals >= last.steps, "{kind:?}: {last:?}");
        assert!(last.rhs_evals < plain.stats.rhs_evals, "{kind:?}");
        // Resume from the middle checkpoint: its counters plus those of the resumed part alone.
        let mid = m.starts[m.starts.len() / 2].clone();
        let resumed = run_with(&config, Some(mid.clone()), &mut ());
        // The resumed part alone: no counters, but `auto`'s handover kept, as the checkpoint
        // has it (without it `auto` starts its explicit part, which evaluates the rate once
        // before it finds the handover already due).
        let alone = run_with(
            &config,
            Some(Start {
                stats: SolverStats {
                    handover: mid.stats.handover.clone(),
                    ..SolverStats::named(&mid.stats.name)
                },
                ..mid.clone()
            }),
            &mut (),
        );
        assert!(resumed.failure.is_none() && alone.stats.rhs_evals > 0);
        assert_eq!(
            resumed.stats.rhs_evals,
            mid.stats.rhs_evals + alone.stats.rhs_evals,
            "{kind:?}"
        );
        assert_eq!(
            resumed.stats.steps,
            mid.stats.steps + alone.stats.steps,
            "{kind:?}"
        );
        if matches!(kind, SolverKind::Ida | SolverKind::Cvode) {
            assert_eq!(
                resumed.stats.nonlin_iters.unwrap(),
                mid.stats.nonlin_iters.unwrap() + alone.stats.nonlin_iters.unwrap(),
                "{kind:?}"
            );
        }
    }
}

#[test]
fn a_checkpoint_every_zero_steps_is_refused_by_the_parser() {
    // The test-only step count divides the step counter: 0 is refused before any run starts.
    let (_dir, out) = common::temp_out("zero");
    common::gelcollapse()
        .args([
            "run",
            "--cells",
            "64",
            "--t-end",
            "0.1",
            "--checkpoint-every-steps",
            "0",
        ])
        .arg("--out")
        .arg(&out)
        .assert()
        .code(2)
        .stderr(predicate::str::contains("--checkpoint-every-steps"));
    assert!(!out.exists());
}
