//! The command line as a user meets it: exit codes, messages, outputs.

use predicates::prelude::*;
use std::fs;

use crate::common;
use common::Ends;

/// Small, fast case flags.
const SMALL: &[&str] = &["--cells", "64", "--t-end", "0.5"];

#[test]
fn bad_inputs_exit_2_and_name_the_field_the_value_and_the_range() {
    let (dir, out) = common::temp_out("o");
    let out = out.to_str().unwrap();
    let cases: &[(&[&str], &str)] = &[
        (
            &["--phi0", "0"],
            "invalid `phi0` = 0: must be finite, 0 < phi0 < phi_m = 0.7",
        ),
        (&["--phi0", "0.7"], "invalid `phi0` = 0.7"),
        (&["--phi0", "-0.1"], "invalid `phi0` = -0.1"),
        (&["--phi0", "nan"], "invalid `phi0` = NaN"),
        (
            &["--phi-m", "1.2"],
            "invalid `phi_m` = 1.2: must be finite, 0 < phi_m < 1",
        ),
        (
            &["--phi-m", "0.2"],
            "invalid `phi0` = 0.25: must be finite, 0 < phi0 < phi_m = 0.2",
        ),
        (&["--u", "0"], "invalid `u` = 0: must be finite and > 0"),
        (&["--u", "inf"], "invalid `u` = inf"),
        (&["--z-max", "-12"], "invalid `z_max` = -12"),
        (&["--k0", "0"], "invalid `k0` = 0"),
        (
            &["--height", "0"],
            "invalid `height` = 0: must be finite and > 0 [m]",
        ),
        (
            &["--stokes-speed", "-1e-5"],
            "invalid `stokes_speed` = -0.00001: must be finite and > 0 [m/s]",
        ),
        (&["--l-r", "NaN"], "invalid `l_r` = NaN"),
        (&["--a0", "0"], "invalid `a0` = 0"),
        (&["--cells", "8"], "invalid `cells` = 8: must be >= 16"),
        (
            &["--t-end", "0"],
            "invalid `t_end` = 0: must be finite and > 0 [t_s]",
        ),
        (&["--t-end", "-3"], "invalid `t_end` = -3"),
        (
            &["--cfl", "1.5"],
            "invalid `cfl` = 1.5: must be finite, 0 < cfl <= 1",
        ),
        (&["--cfl", "0"], "invalid `cfl` = 0"),
        (&["--dt", "-0.1"], "invalid `dt` = -0.1"),
        (&["--rtol", "2"], "invalid `rtol` = 2"),
        (
            &["--atol", "0"],
            "invalid `atol` = 0: must be finite and > 0",
        ),
        (
            &["--max-steps", "0"],
            "invalid `max_steps` = 0: must be >= 1",
        ),
        (
            &["--cells", "20000000"],
            "invalid `cells` = 20000000: must be <= 10000000",
        ),
        (&["--times", "2:1:5"], "reversed"),
        (&["--times", "0:1:1"], "COUNT must be >= 2"),
        (&["--times", "0,abc"], "'abc' is not a number"),
        (&["--times", "0,9"], "9 lies beyond t_end"),
        (&["--cells", "many"], "invalid value 'many' for '--cells"),
        (&["--solver", "rk4"], "invalid value 'rk4' for '--solver"),
        (&["--bogus", "1"], "unexpected argument '--bogus'"),
    ];
    for (args, message) in cases {
        common::gelcollapse()
            .arg("run")
            .args(SMALL)
            .args(*args)
            .args(["--out", out])
            .assert()
            .exits_saying(2, message);
    }
    assert!(
        !dir.path().join("o").join("summary.json").exists(),
        "no run may start on bad input"
    );
}

#[test]
fn bad_inputs_to_the_other_commands_exit_2_with_the_named_message() {
    let cases: &[(&[&str], &str)] = &[
        (&["velocity", "--phi0", "2"], "invalid `phi0` = 2"),
        (
            &["velocity", "--cells", "4"],
            "invalid `cells` = 4: must be >= 16",
        ),
        (
            &["sweep", "--phi0", "0.1,0.9"],
            "case 1: invalid `phi0` = 0.9",
        ),
        (&["sweep", "--u", "1:0:3"], "reversed"),
        (
            &["sweep", "--cells", "100.5,200"],
            "invalid `cells` = 100.5: must be a whole number >= 16",
        ),
        (&["sweep", "--shard", "0/0"], "invalid `shard` = \"0/0\""),
        (&["sweep", "--t-end", "nan"], "invalid `t_end` = NaN"),
        (
            &["merge", "/nonexistent/sweep"],
            "cannot read /nonexistent/sweep/sweep.json",
        ),
        (
            &["figures", "--cells", "8"],
            "invalid `cells` = 8: must be 16 <= cells <= 10000000",
        ),
        (&["figures", "--rtol", "0"], "invalid `rtol` = 0"),
        (
            &["reproduce", "--cells", "10,20"],
            "invalid `cells` = 10: must be a whole number, 16 <= cells",
        ),
        (
            &["reproduce", "--cells", ""],
            "invalid `cells` = \"\": empty",
        ),
    ];
    for (args, message) in cases {
        common::gelcollapse()
            .args(*args)
            .assert()
            .exits_saying(2, message);
    }
}

#[test]
fn every_violation_is_reported_at_once() {
    common::gelcollapse()
        .args(["run", "--phi0", "2", "--cells", "1", "--u", "-1"])
        .assert()
        .exits_saying_all(2, &["`phi0`", "`cells`", "`u`"]);
}

#[test]
fn config_file_keys_are_checked_and_flags_override_them() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("case.toml");
    fs::write(&cfg, "phi0 = 0.3\ncells = 64\nt_end = 0.2\nphi_zero = 1\n").unwrap();
    common::gelcollapse()
        .args(["run", "--config", cfg.to_str().unwrap()])
        .assert()
        .code(2)
        .stderr(
            predicate::str::contains("unknown field `phi_zero`")
                .and(predicate::str::contains("line 4")),
        );
    fs::write(&cfg, "phi0 = \"a lot\"\n").unwrap();
    common::gelcollapse()
        .args(["run", "--config", cfg.to_str().unwrap()])
        .assert()
        .exits_saying(2, "invalid type");
    common::gelcollapse()
        .args(["run", "--config", "/nonexistent/case.toml"])
        .assert()
        .exits_saying(2, "cannot read config /nonexistent/case.toml");
    fs::write(
        &cfg,
        "phi0 = 0.3\ncells = 64\nt_end = 0.2\nsolver = \"explicit\"\ntimes = [0.0, 0.1]\n",
    )
    .unwrap();
    let out = dir.path().join("run");
    common::gelcollapse()
        .args([
            "run",
            "--config",
            cfg.to_str().unwrap(),
            "--phi0",
            "0.2",
            "--out",
            out.to_str().unwrap(),
        ])
        .assert()
        .success();
    let summary = common::read_json(&out.join("summary.json"));
    assert_eq!(summary["params"]["phi0"], 0.2);
    assert_eq!(summary["params"]["cells"], 64);
    assert_eq!(
        summary["run"]["output_times"],
        serde_json::json!([0.0, 0.1, 0.2])
    );
}

#[test]
fn a_runs_summary_json_fed_back_as_config_runs_the_same_case_again() {
    let dir = tempfile::tempdir().unwrap();
    let first = dir.path().join("first");
    common::gelcollapse()
        .args([
            "run", "--phi0", "0.3", "--u", "20", "--cells", "64", "--t-end", "0.5", "--solver",
            "cvode", "--rtol", "1e-7", "--times", "0.1,0.3", "--out",
        ])
        .arg(&first)
        .assert()
        .success();
    let summary = first.join("summary.json");
    let recorded = common::read_json(&summary);
    // summary.json itself, and its run.config alone as a TOML file.
    let toml_record = dir.path().join("record.toml");
    // TOML has no null: a key recorded as null (no fixed `dt`) is left out.
    fn without_nulls(v: &serde_json::Value) -> serde_json::Value {
        match v {
            serde_json::Value::Object(m) => m
                .iter()
                .filter(|(_, x)| !x.is_null())
                .map(|(k, x)| (k.clone(), without_nulls(x)))
                .collect(),
            other => other.clone(),
        }
    }
    let config: toml::Value =
        serde_json::from_value(without_nulls(&recorded["run"]["config"])).unwrap();
    fs::write(&toml_record, toml::to_string(&config).unwrap()).unwrap();
    for (name, record) in [("again", &summary), ("from_toml", &toml_record)] {
        let again = dir.path().join(name);
        common::gelcollapse()
            .args(["run", "--config"])
            .arg(record)
            .arg("--out")
            .arg(&again)
            .assert()
            .success();
        let s = common::read_json(&again.join("summary.json"));
        assert_eq!(s["run"]["id"], recorded["run"]["id"], "{name}");
        assert_eq!(s["run"]["config"], recorded["run"]["config"], "{name}");
        assert_eq!(s["params"], recorded["params"], "{name}");
        assert_eq!(
            s["results"]["h_at_output_times"], recorded["results"]["h_at_output_times"],
            "{name}"
        );
        assert_eq!(
            fs::read_to_string(again.join("interface.csv")).unwrap(),
            fs::read_to_string(first.join("interface.csv")).unwrap(),
            "{name}"
        );
    }
    // A JSON file that is no record says what --config takes.
    let other = dir.path().join("other.json");
    fs::write(&other, "{\"phi0\": 0.3}").unwrap();
    common::gelcollapse()
        .args(["run", "--config"])
        .arg(&other)
        .assert()
        .exits_saying(2, "a JSON file holding no run record");
}

#[test]
fn a_run_writes_loadable_tables_and_a_summary_that_says_what_produced_it() {
    let (_dir, out) = common::temp_out("run");
    common::gelcollapse()
        .arg("run")
        .args(SMALL)
        .args(["--times", "0:0.5:3", "--out", out.to_str().unwrap()])
        .assert()
        .success()
        .stdout(predicate::str::contains("T_d = ").and(predicate::str::contains("results in")));
    for f in [
        "summary.json",
        "interface.csv",
        "profiles.csv",
        "velocity.csv",
        "interface.png",
        "profiles.png",
    ] {
        assert!(out.join(f).exists(), "{f} missing");
    }
    let profiles = fs::read_to_string(out.join("profiles.csv")).unwrap();
    assert!(profiles.starts_with("t,z,phi\n"));
    assert_eq!(profiles.lines().count(), 1 + 3 * 64);
    let velocity = fs::read_to_string(out.join("velocity.csv")).unwrap();
    assert!(velocity.starts_with("t,z,v_c\n"));
    assert_eq!(velocity.lines().count(), 1 + 3 * 65);
    let interface = fs::read_to_string(out.join("interface.csv")).unwrap();
    assert!(interface.starts_with("t,h,h_scaled\n"));
    for line in interface.lines().skip(1).chain(profiles.lines().skip(1)) {
        for x in line.split(',') {
            assert!(x.parse::<f64>().unwrap().is_finite(), "{line}");
        }
    }
    let s = common::read_json(&out.join("summary.json"));
    assert_eq!(s["version"], env!("CARGO_PKG_VERSION"));
    assert_eq!(s["results"]["status"], "completed");
    assert!(s["unit_system"].as_str().unwrap().contains("t_s = H / v_s"));
    assert!(s["derived"]["zeta"].as_f64().unwrap() > 0.0);
    assert!(s["results"]["T_d"].as_f64().unwrap() > 0.0);
    assert!(s["solver"]["steps"].as_u64().unwrap() > 0);
}

#[test]
fn a_failed_run_exits_1_with_the_reason_and_keeps_outputs_up_to_the_failure() {
    let (_dir, out) = common::temp_out("run");
    common::gelcollapse()
        .args([
            "run", "--cells", "200", "--t-end", "1", "--solver", "explicit", "--dt", "0.05",
        ])
        .args(["--out", out.to_str().unwrap()])
        .assert()
        .code(1)
        .stderr(
            predicate::str::contains("run failed at t = ")
                .and(predicate::str::contains("is negative")),
        );
    let s = common::read_json(&out.join("summary.json"));
    assert_eq!(s["results"]["status"], "failed");
    assert!(s["results"]["error"].as_str().unwrap().contains("cell"));
    assert!(
        fs::read_to_string(out.join("profiles.csv"))
            .unwrap()
            .lines()
            .count()
            > 1
    );
}

#[test]
fn a_folder_holding_another_run_is_refused_unless_forced() {
    let (_dir, out) = common::temp_out("run");
    let run = |extra: &[&str]| {
        common::gelcollapse()
            .arg("run")
            .args(SMALL)
            .args(extra)
            .args(["--out", out.to_str().unwrap()])
            .assert()
    };
    run(&[]).success();
    run(&[]).success(); // the same run again may overwrite itself
    run(&["--u", "10"]).code(2).stderr(
        predicate::str::contains("with other inputs").and(predicate::str::contains("--force")),
    );
    let before = fs::read_to_string(out.join("summary.json")).unwrap();
    assert!(
        before.contains("\"u\": 30.0"),
        "the refused run must not touch the old one"
    );
    run(&["--u", "10", "--force"]).success();
}

#[test]
fn an_unresolved_screening_length_is_warned_about() {
    let dir = tempfile::tempdir().unwrap();
    common::gelcollapse()
        .args([
            "run", "--cells", "100", "--t-end", "0.05", "--solver", "explicit", "--out",
        ])
        .arg(dir.path())
        .assert()
        .success()
        .stderr(predicate::str::contains(
            "warning: the screening length spans 1.76 cells (zeta/dz < 4)",
        ));
}

#[test]
fn a_long_explicit_run_is_no_longer_warned_about_its_compaction_step() {
    // The CFL step bounds the bed's modes too (docs/explicit-stability.md), so the
    // warning of long explicit runs is gone.
    let dir = tempfile::tempdir().unwrap();
    let warning = "deep in the compaction";
    let run = |t_end: &str, out: &std::path::Path| {
        common::gelcollapse()
            .args([
                "run", "--cells", "32", "--t-end", t_end, "--solver", "explicit",
            ])
            .args(["--no-progress", "--out"])
            .arg(out)
            .assert()
    };
    run("60", &dir.path().join("long"))
        .success()
        .stderr(predicate::str::contains(warning).not());
    run("4", &dir.path().join("short"))
        .success()
        .stderr(predicate::str::contains(warning).not());
}

#[test]
fn an_unwritable_output_folder_is_refused_before_the_run() {
    let dir = tempfile::tempdir().unwrap();
    let blocker = dir.path().join("file");
    fs::write(&blocker, "").unwrap();
    let run = [&["run"], SMALL].concat();
    common::into(&blocker.join("sub"), &run).exits_saying(2, "is not writable");
}

#[test]
fn velocity_command_reports_the_error_against_the_exact_solution() {
    let dir = tempfile::tempdir().unwrap();
    common::gelcollapse()
        .args([
            "velocity",
            "--cells",
            "1000",
            "--out",
            dir.path().to_str().unwrap(),
        ])
        .assert()
        .success()
        .stdout(predicate::str::contains("max |v_c - v_exact| / V_g = 4.9"));
    let csv = fs::read_to_string(dir.path().join("velocity_t0.csv")).unwrap();
    assert!(csv.starts_with("z,v_c,v_exact\n"));
    assert_eq!(csv.lines().count(), 1002);
}

#[test]
fn help_explains_each_parameter_with_its_unit() {
    common::gelcollapse()
        .args(["run", "--help"])
        .assert()
        .success()
        .stdout(
            predicate::str::contains("[m/s]")
                .and(predicate::str::contains("Stokes settling speed"))
                .and(predicate::str::contains("[t_s]"))
                .and(predicate::str::contains("--config")),
        );
}

#[test]
fn a_thinned_interface_csv_keeps_every_output_time() {
    // 30000 fixed steps: more than the 20000 rows interface.csv keeps, so the trace is thinned
    // (stride 2); the output times 0.10001 and 0.20001 fall on odd steps and must survive.
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o");
    common::gelcollapse()
        .args([
            "run", "--solver", "explicit", "--dt", "1e-5", "--cells", "100",
        ])
        .args([
            "--t-end",
            "0.3",
            "--times",
            "0.10001,0.20001,0.3",
            "--no-progress",
        ])
        .arg("--out")
        .arg(&out)
        .assert()
        .success();
    let text = fs::read_to_string(out.join("interface.csv")).unwrap();
    let times: Vec<f64> = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap().parse().unwrap())
        .collect();
    assert!(
        times.len() <= 20_001 && times.len() > 10_000,
        "{}",
        times.len()
    );
    for t in [0.10001, 0.20001, 0.3] {
        assert!(
            times.iter().any(|&x| (x - t).abs() < 1e-12),
            "output time {t} missing from the thinned trace"
        );
    }
}
