//! `gelcollapse reference`: values within their bars of independent estimates, bars within the
//! tolerance, the cache reused and never trusted blindly, a budget that runs out, bad input.

use crate::common;

/// h(t) of the default case from independent estimates [H]: the fixed grid's WENO5 continuum
/// (docs/transport.md, extrapolated from N = 16000), itself uncertain by about 3e-6 H.
const WENO5: [(f64, f64); 3] = [(0.5, 0.900981), (1.0, 0.801873), (2.0, 0.603711)];

fn reference(
    dir: &std::path::Path,
    out: &std::path::Path,
    flags: &[&str],
) -> assert_cmd::assert::Assert {
    common::gelcollapse()
        .arg("reference")
        .args(flags)
        .arg("--cache")
        .arg(dir.join("cache"))
        .arg("--out")
        .arg(out)
        .assert()
}

fn values(out: &std::path::Path) -> Vec<serde_json::Value> {
    common::read_json(&out.join("reference.json"))["values"]
        .as_array()
        .unwrap()
        .clone()
}

#[test]
fn the_default_case_to_1e_4_lies_within_its_bars_of_the_fixed_grid_continuum() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("ref");
    reference(dir.path(), &out, &["--tol", "1e-4", "--times", "0.5,1,2,3"]).success();
    let json = common::read_json(&out.join("reference.json"));
    assert_eq!(json["status"], "converged");
    let v = values(&out);
    assert_eq!(v.len(), 5, "{v:?}");
    for (t, truth) in WENO5 {
        let o = v.iter().find(|o| o["t"] == t).unwrap();
        let (value, bar) = (o["value"].as_f64().unwrap(), o["bar"].as_f64().unwrap());
        assert!(bar <= 1e-4 && bar > 0.0, "{o}");
        assert!(
            (value - truth).abs() <= bar + 3e-6,
            "t = {t}: {value} +- {bar} vs {truth}"
        );
        assert_eq!(o["status"], "converged");
        assert!(o["time_error"].as_f64().unwrap() <= 1e-5, "{o}");
    }
    // T_d: the claims table's 0.04357 (material grid, docs/reproduction.md).
    let td = v.iter().find(|o| o["name"] == "T_d").unwrap();
    assert!((td["value"].as_f64().unwrap() - 0.043569).abs() <= td["bar"].as_f64().unwrap() + 1e-6);
    let csv = std::fs::read_to_string(out.join("reference.csv")).unwrap();
    assert!(csv.starts_with("observable,t,value,bar,unit,status\n"));
    assert_eq!(csv.lines().count(), 6);
    assert!(out.join("reference.png").is_file() && out.join("reference.svg").is_file());
    // The same request again: every grid from the cache, the same numbers.
    let again = dir.path().join("again");
    let a = reference(
        dir.path(),
        &again,
        &["--tol", "1e-4", "--times", "0.5,1,2,3"],
    )
    .success();
    let stdout = String::from_utf8_lossy(&a.get_output().stdout).into_owned();
    let grids = json["grids"].as_array().unwrap().len();
    assert!(
        stdout.contains(&format!("{grids} grids ({grids} cached)")),
        "{stdout}"
    );
    assert_eq!(values(&again), v);
}

#[test]
fn a_new_time_runs_each_cached_grid_only_to_that_time_and_keeps_the_others() {
    let dir = tempfile::tempdir().unwrap();
    let flags = |times: &'static str| {
        [
            "--tol",
            "1e-3",
            "--times",
            times,
            "--t-end",
            "2",
            "--observables",
            "h,T_d",
        ]
    };
    let first = dir.path().join("first");
    reference(dir.path(), &first, &flags("1,2")).success();
    let second = dir.path().join("second");
    let a = reference(dir.path(), &second, &flags("0.5,1,2")).success();
    let stdout = String::from_utf8_lossy(&a.get_output().stdout).into_owned();
    let grids = common::read_json(&first.join("reference.json"))["grids"]
        .as_array()
        .unwrap()
        .len();
    assert_eq!(
        stdout.matches("1 new times: run to t = 0.5").count(),
        grids,
        "{stdout}"
    );
    let (old, new) = (values(&first), values(&second));
    for name in ["h(1)", "h(2)", "T_d"] {
        let pick = |v: &[serde_json::Value]| v.iter().find(|o| o["name"] == name).cloned();
        assert_eq!(pick(&old), pick(&new), "{name}");
    }
    // The new time's value is the one a reference without the cache gives.
    let fresh = dir.path().join("fresh");
    common::gelcollapse()
        .args(["reference", "--no-cache", "--out"])
        .arg(&fresh)
        .args(flags("0.5,1,2"))
        .assert()
        .success();
    let pick = |v: &[serde_json::Value]| v.iter().find(|o| o["name"] == "h(0.5)").cloned();
    let (a, b) = (pick(&new).unwrap(), pick(&values(&fresh)).unwrap());
    let (va, vb) = (a["value"].as_f64().unwrap(), b["value"].as_f64().unwrap());
    assert!((va - vb).abs() <= a["bar"].as_f64().unwrap(), "{a} vs {b}");
}

#[test]
fn sigint_keeps_the_finished_grids_cached_and_the_next_call_starts_from_them() {
    use std::io::BufRead;
    let dir = tempfile::tempdir().unwrap();
    // phi0 = 0.4, U = 5 at 1e-6: a dozen grids to tens of thousands of cells, a minute.
    let flags = [
        "--phi0", "0.4", "--u", "5", "--tol", "1e-6", "--times", "1,2", "--t-end", "2",
    ];
    let mut child = std::process::Command::new(assert_cmd::cargo::cargo_bin("gelcollapse"))
        .arg("reference")
        .args(flags)
        .arg("--cache")
        .arg(dir.path().join("cache"))
        .arg("--out")
        .arg(dir.path().join("first"))
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // Interrupt once the third grid has finished: on the program's own output, not a clock.
    let mut finished = 0;
    for line in std::io::BufReader::new(child.stdout.take().unwrap()).lines() {
        finished += line.unwrap().contains(" steps in ") as usize;
        if finished == 3 {
            break;
        }
    }
    assert_eq!(finished, 3, "the run ended before its third grid");
    let kill = std::process::Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(kill.success());
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(130), "{stderr}");
    assert!(
        stderr.contains("grids finished are in the cache"),
        "{stderr}"
    );
    assert!(!dir.path().join("first").join("reference.json").exists());
    // The same request with a budget too small for any new grid: the cached ones are read
    // (a cached grid is never refused for the budget), then it stops.
    let again = dir.path().join("again");
    let a = reference(
        dir.path(),
        &again,
        &[&flags[..], &["--budget", "0.01"]].concat(),
    )
    .code(1);
    let stdout = String::from_utf8_lossy(&a.get_output().stdout).into_owned();
    let cached = stdout.matches(": cached").count();
    assert!(cached >= 3, "{stdout}");
    assert!(stdout.contains(&format!("({cached} cached)")), "{stdout}");
}

#[test]
fn a_tampered_cache_entry_is_run_again_not_trusted() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("ref");
    let flags = [
        "--tol",
        "1e-3",
        "--times",
        "1",
        "--t-end",
        "1",
        "--observables",
        "h",
    ];
    reference(dir.path(), &out, &flags).success();
    let first = values(&out);
    // Add 0.05 to h in every entry, keeping the files valid JSON.
    for entry in std::fs::read_dir(dir.path().join("cache")).unwrap() {
        let path = entry.unwrap().path();
        let mut e: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
        let h = e["entry"]["h"][0].as_f64().unwrap();
        e["entry"]["h"][0] = (h + 0.05).into();
        std::fs::write(&path, e.to_string()).unwrap();
    }
    let again = dir.path().join("again");
    let a = reference(dir.path(), &again, &flags).success();
    let stdout = String::from_utf8_lossy(&a.get_output().stdout).into_owned();
    assert!(stdout.contains("(0 cached)"), "{stdout}");
    assert_eq!(values(&again), first);
}

#[test]
fn a_budget_too_small_says_so_exits_1_and_keeps_its_best_estimate() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("ref");
    let a = reference(
        dir.path(),
        &out,
        &["--tol", "1e-6", "--budget", "1e-6", "--times", "1"],
    )
    .code(1);
    let stderr = String::from_utf8_lossy(&a.get_output().stderr).into_owned();
    assert!(
        stderr.contains("not converged") && stderr.contains("budget"),
        "{stderr}"
    );
    let json = common::read_json(&out.join("reference.json"));
    assert_eq!(json["status"], "not converged within budget");
    // One grid ran: its values are the best estimate, labelled, with no bar below TOL.
    assert_eq!(json["grids"].as_array().unwrap().len(), 1);
    let h = &values(&out)[0];
    assert_eq!(h["status"], "not converged within budget");
    assert!(
        (h["value"].as_f64().unwrap() - 0.801873).abs() < 1e-4,
        "{h}"
    );
}

#[test]
fn bad_requests_exit_2_naming_the_field() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("ref");
    for (flags, field) in [
        (&["--tol", "0"][..], "`tol`"),
        (&["--tol", "nan"], "`tol`"),
        (&["--tol", "-1e-4"], "`tol`"),
        (&[], "--tol is required"),
        (&["--tol", "1e-4", "--times", "5"], "`times`"),
        (&["--tol", "1e-4", "--times", "0"], "`times`"),
        (&["--tol", "1e-4", "--observables", "h,v"], "`observables`"),
        (&["--tol", "1e-4", "--budget", "0"], "`budget`"),
        (&["--tol", "1e-4", "--phi0", "0.9"], "`phi0`"),
        (&["--tol", "1e-300"], "`tol`"),
        (
            &["--tol", "1e-4", "--cells", "400"],
            "--cells does not apply",
        ),
        (
            &["--tol", "1e-4", "--transport", "weno5"],
            "--transport does not apply",
        ),
        (&["--tol", "1e-4", "--times", "1e-300,1"], "`times`"),
        (
            &["--tol", "1e-4", "--u", "0.01"],
            "screening length is too short",
        ),
    ] {
        reference(dir.path(), &out, flags)
            .code(2)
            .stderr(predicates::str::contains(field));
        assert!(!out.exists(), "{flags:?}");
    }
}

#[test]
fn compare_quotes_the_values_and_bars_the_reference_command_gives() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    common::into(
        &run,
        &[
            "run",
            "--grid",
            "material",
            "--cells",
            "100",
            "--t-end",
            "1",
            "--no-progress",
        ],
    )
    .success();
    let cmp = dir.path().join("compare");
    common::gelcollapse()
        .args([
            "compare",
            "--max-times",
            "5",
            "--reference-tol",
            "1e-5",
            "--solution",
        ])
        .arg(run.join("interface.csv"))
        .arg("--cache")
        .arg(dir.path().join("compare-cache"))
        .arg("--out")
        .arg(&cmp)
        .assert()
        .success()
        .stdout(predicates::str::contains("the material grid to 1e-5"));
    let json = common::read_json(&cmp.join("compare.json"));
    assert_eq!(json["reference"]["tol"], 1e-5);
    let points = json["comparison"]["continuum"]["h"]
        .as_array()
        .unwrap()
        .clone();
    let times: Vec<f64> = points
        .iter()
        .map(|p| p["t"].as_f64().unwrap())
        .filter(|&t| t > 0.0)
        .collect();
    assert_eq!(times.len(), 4, "{points:?}");
    let spec: Vec<String> = times.iter().map(|t| format!("{t:?}")).collect();
    let out = dir.path().join("ref");
    reference(
        dir.path(),
        &out,
        &["--tol", "1e-5", "--times", &spec.join(","), "--t-end", "1"],
    )
    .success();
    let v = values(&out);
    for p in points.iter().filter(|p| p["t"].as_f64().unwrap() > 0.0) {
        let o = v.iter().find(|o| o["t"] == p["t"]).unwrap();
        assert_eq!(p["h_ref"], o["value"], "{p} vs {o}");
        assert_eq!(p["bar"], o["bar"], "{p} vs {o}");
        assert!(o["bar"].as_f64().unwrap() <= 1e-5);
    }
    let td = v.iter().find(|o| o["name"] == "T_d").unwrap();
    let delay = &json["comparison"]["continuum"]["delay"];
    assert_eq!(delay["t_d_ref"], td["value"]);
    // Settings the reference chooses itself are refused, not ignored.
    common::gelcollapse()
        .args(["compare", "--rtol", "1e-9", "--no-cache", "--solution"])
        .arg(run.join("interface.csv"))
        .arg("--out")
        .arg(dir.path().join("never"))
        .assert()
        .code(2)
        .stderr(predicates::str::contains(
            "`rtol` is chosen by the reference",
        ));
    common::gelcollapse()
        .args([
            "compare",
            "--reference-grid",
            "fixed",
            "--reference-tol",
            "1e-5",
        ])
        .args(["--no-cache", "--solution"])
        .arg(run.join("interface.csv"))
        .arg("--out")
        .arg(dir.path().join("never"))
        .assert()
        .code(2)
        .stderr(predicates::str::contains(
            "reference without --reference-cells: the grids named are run as given",
        ));
}
