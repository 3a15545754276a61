//! Reliability: an injected residual failure ends with the documented exit, message and partial
//! outputs; a run killed with SIGKILL leaves only complete files and a checkpoint that resumes.

use predicates::prelude::*;
use std::fs;
use std::path::Path;
use std::process::{Command as Std, Stdio};
use std::time::Duration;

use crate::common;
use common::Ends;

/// Every visible file in `dir` is complete: CSVs rectangular and numeric, JSON parseable, PNGs
/// ending in their IEND chunk, SVGs closed.
fn assert_complete(dir: &Path) {
    for entry in fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        let name = path.file_name().unwrap().to_string_lossy().to_string();
        if name.starts_with('.') || path.is_dir() {
            continue;
        }
        let bytes = fs::read(&path).unwrap();
        match path.extension().and_then(|e| e.to_str()) {
            Some("csv") => {
                let text = String::from_utf8(bytes).unwrap();
                let mut lines = text.lines();
                let width = lines.next().unwrap().split(',').count();
                for l in lines {
                    let fields: Vec<&str> = l.split(',').collect();
                    assert_eq!(fields.len(), width, "{name}: ragged row {l}");
                    assert!(
                        fields
                            .iter()
                            .all(|f| f.parse::<f64>().is_ok_and(f64::is_finite)),
                        "{name}: {l}"
                    );
                }
            }
            Some("json") => {
                serde_json::from_slice::<serde_json::Value>(&bytes)
                    .unwrap_or_else(|e| panic!("{name}: {e}"));
            }
            Some("png") => assert!(
                bytes.ends_with(&[0x49, 0x45, 0x4E, 0x44, 0xAE, 0x42, 0x60, 0x82]),
                "{name} truncated"
            ),
            Some("svg") => assert!(
                String::from_utf8_lossy(&bytes)
                    .trim_end()
                    .ends_with("</svg>"),
                "{name} truncated"
            ),
            _ => {}
        }
    }
}

#[test]
fn an_injected_residual_failure_exits_1_naming_it_with_outputs_up_to_that_time() {
    let (_dir, out) = common::temp_out("run");
    common::gelcollapse()
        .args([
            "run",
            "--cells",
            "200",
            "--t-end",
            "2",
            "--times",
            "0:2:21",
            "--inject-fault-at",
            "0.5",
        ])
        .args(["--out", out.to_str().unwrap()])
        .assert()
        .exits_saying_all(
            1,
            &[
                "IDA_RES_FAIL",
                "injected fault at t = ",
                "run failed at t = 0.49",
            ],
        );
    assert_complete(&out);
    let s = common::read_json(&out.join("summary.json"));
    assert_eq!(s["results"]["status"], "failed");
    let reached = s["results"]["t_reached"].as_f64().unwrap();
    assert!(reached > 0.45 && reached <= 0.5, "{reached}");
    // Profiles at 0, 0.1, ..., 0.4: every output time before the failure, none after.
    let profiles = fs::read_to_string(out.join("profiles.csv")).unwrap();
    let mut times: Vec<String> = profiles
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap().to_string())
        .collect();
    times.dedup();
    assert_eq!(times.len(), 5, "{times:?}");
}

#[test]
fn a_run_killed_with_sigkill_leaves_complete_files_and_a_checkpoint_that_resumes() {
    let (_dir, out) = common::temp_out("run");
    // Checkpoints every 100 steps, killed after step 250 (it pauses there and says so, the
    // hidden test flags): mid-run, after two checkpoints, whatever the machine's speed.
    let child = Std::new(assert_cmd::cargo::cargo_bin("gelcollapse"))
        .args([
            "run",
            "--cells",
            "1000",
            "--t-end",
            "2000",
            "--rtol",
            "1e-8",
            "--checkpoint-every-steps",
            "100",
            "--pause-after-step",
            "250",
            "--no-progress",
        ])
        .args(["--out", out.to_str().unwrap()])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let ck = out.join("checkpoint.gck");
    common::until_paused(child).kill(); // SIGKILL
    assert!(ck.is_file());
    assert_complete(&out);
    assert!(
        !out.join("summary.json").exists(),
        "a killed run must not claim completion"
    );
    common::gelcollapse()
        .args(["resume", ck.to_str().unwrap(), "--no-progress"])
        // An upper bound that only ends a hung resume (it takes seconds).
        .timeout(Duration::from_secs(900))
        .assert()
        .success()
        .stdout(predicate::str::contains("(200 steps so far"));
    assert_complete(&out);
    let s = common::read_json(&out.join("summary.json"));
    assert_eq!(s["results"]["status"], "completed");
    assert_eq!(s["solver"]["resumed_at"].as_array().unwrap().len(), 1);
    assert!((s["results"]["t_reached"].as_f64().unwrap() - 2000.0).abs() < 1e-9);
}

#[test]
fn an_injected_fault_stops_every_solver_at_its_time() {
    // The fault lives in the column, so every backend meets it (it was IDA-only before).
    for (solver, reason) in [
        ("cvode", "CV_RHSFUNC_FAIL"),
        ("explicit", "injected fault at t = "),
        ("auto", "injected fault at t = "),
    ] {
        let (_dir, out) = common::temp_out("run");
        common::gelcollapse()
            .args(["run", "--cells", "200", "--t-end", "1", "--solver", solver])
            .args(["--inject-fault-at", "0.3", "--out", out.to_str().unwrap()])
            .assert()
            .code(1)
            .stderr(
                predicate::str::contains(reason)
                    .and(predicate::str::contains("--inject-fault-at 0.3")),
            );
        let s = common::read_json(&out.join("summary.json"));
        assert_eq!(s["results"]["status"], "failed", "{solver}");
        let reached = s["results"]["t_reached"].as_f64().unwrap();
        assert!(
            reached > 0.25 && reached <= 0.3 + 1e-9,
            "{solver}: {reached}"
        );
    }
}

#[test]
fn an_injected_fault_stops_a_material_grid_run_too() {
    // The fault wraps the integrator, so the material grid meets it as well (it ignored the
    // fault while the fault lived in the fixed grid's column).
    let (_dir, out) = common::temp_out("run");
    common::gelcollapse()
        .args([
            "run", "--grid", "material", "--cells", "400", "--t-end", "1",
        ])
        .args(["--inject-fault-at", "0.3", "--out", out.to_str().unwrap()])
        .assert()
        .exits_saying_all(1, &["injected fault at t = ", "--inject-fault-at 0.3"]);
    let s = common::read_json(&out.join("summary.json"));
    assert_eq!(s["results"]["status"], "failed");
    let reached = s["results"]["t_reached"].as_f64().unwrap();
    assert!((0.3..0.4).contains(&reached), "{reached}");
}

/// phi_min and relative mass error of CVODE on the default case (N = 1000, rtol 1e-8, atol
/// 1e-10) to t = 200 t_s, with or without its positivity settings.
fn cvode_default_to_200(positivity: bool) -> (f64, f64, f64) {
    use gelcollapse::discretisation::Column;
    use gelcollapse::integrators::{CvodeSolver, Integrator, OutputPlan};
    use gelcollapse::observables::Trajectory;
    use gelcollapse::physics::{Model, Params};
    let model = Model::new(&Params::default());
    let mut column = Column::new(model, 1000);
    let mut phi = column.initial_state();
    let mut traj = Trajectory::new(column.grid, model.phi0);
    let mut solver = CvodeSolver {
        positivity,
        ..CvodeSolver::new(1e-8, 1e-10)
    };
    solver
        .integrate(
            &mut column,
            &mut phi,
            &OutputPlan::uniform(200.0, 5),
            &mut traj,
        )
        .unwrap();
    let mass = (column.mean_phi(&phi) - model.phi0).abs() / model.phi0;
    (traj.phi_range.0, mass, traj.h_last())
}

/// Without its settings CVODE undershoots phi to -80 atol by t = 200 t_s; its Newton
/// coefficient and per-cell atol (`CvodeSolver::NEWTON_COEF`, `cell_atol`) keep it within a few atol (measured
/// -3.2 atol with these output times, -3.8 to -7.6 atol with others: the undershoot depends on
/// the step sequence) with mass conserved to round-off, and the old settings still show the
/// undershoot (so this test can fail).
#[test]
fn cvode_keeps_phi_within_a_few_atol_of_zero_with_mass_conserved() {
    let atol = 1e-10;
    let (phi_min, mass, h) = cvode_default_to_200(true);
    assert!(phi_min >= -10.0 * atol, "phi_min {phi_min:e}");
    assert!(mass <= 1e-13, "mass error {mass:e}");
    let (old_min, old_mass, old_h) = cvode_default_to_200(false);
    assert!(old_min < -20.0 * atol, "old phi_min {old_min:e}");
    assert!(old_mass <= 1e-13, "old mass error {old_mass:e}");
    // The fix changes the answer by far less than the tolerance asks for.
    assert!((h - old_h).abs() <= 1e-8 * old_h, "h(200) {h} vs {old_h}");
}
