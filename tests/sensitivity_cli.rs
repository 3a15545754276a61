//! `gelcollapse sensitivity` as a user meets it: the scaled sensitivities it writes agree with
//! central differences of two `run`s, its summary is consistent, and bad inputs exit 2.

use std::fs;

use crate::common;
use common::{gelcollapse, temp_out};

/// The case of both the sensitivity and the finite-difference runs.
const CASE: [&str; 6] = ["--cells", "100", "--t-end", "1", "--times", "0.5,1"];

/// h at `t` from a run's interface.csv (the output times are always kept there).
fn h_from_run(dir: &std::path::Path, phi0: f64, t: f64) -> f64 {
    let out = dir.join(format!("run-{phi0}"));
    gelcollapse()
        .args([
            "run", "--solver", "cvode", "--rtol", "1e-10", "--atol", "1e-13",
        ])
        .args(CASE)
        .arg("--no-progress")
        .arg("--phi0")
        .arg(phi0.to_string())
        .arg("--out")
        .arg(&out)
        .assert()
        .success();
    let text = fs::read_to_string(out.join("interface.csv")).unwrap();
    text.lines()
        .skip(1)
        .map(|l| {
            let mut f = l.split(',').map(|x| x.parse::<f64>().unwrap());
            (f.next().unwrap(), f.next().unwrap())
        })
        .find(|(ti, _)| (ti - t).abs() < 1e-12)
        .expect("output time in interface.csv")
        .1
}

#[test]
fn the_phi0_sensitivity_matches_central_differences_of_two_runs() {
    let (dir, out) = temp_out("sens");
    gelcollapse()
        .arg("sensitivity")
        .args(CASE)
        .args(["--rtol", "1e-8"])
        .arg("--out")
        .arg(&out)
        .assert()
        .success();
    let csv = fs::read_to_string(out.join("sensitivity.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(
        lines.next().unwrap(),
        "t,h,phi0_dh_dphi0,phi_m_dh_dphi_m,ell_dh_dell"
    );
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 2);
    let (phi0, step) = (0.25, 1e-3);
    for row in &rows {
        let t = row[0];
        let up = h_from_run(dir.path(), phi0 * (1.0 + step), t);
        let down = h_from_run(dir.path(), phi0 * (1.0 - step), t);
        let fd = (up - down) / (2.0 * step); // p dh/dp by central differences
        assert!(
            (row[2] - fd).abs() <= 1e-3 * fd.abs(),
            "t = {t}: sensitivity {} against central difference {fd}",
            row[2]
        );
    }
    let s = common::read_json(&out.join("sensitivity.json"));
    let sv = s["identifiability"]["singular_values"].as_array().unwrap();
    assert_eq!(sv.len(), 3);
    assert!(sv.windows(2).all(|w| w[0].as_f64() >= w[1].as_f64()));
    assert!(out.join("sensitivity.png").is_file() && out.join("sensitivity.svg").is_file());
}

#[test]
fn bad_sensitivity_inputs_exit_2_naming_every_field() {
    let (_dir, out) = temp_out("bad");
    gelcollapse()
        .args([
            "sensitivity",
            "--sigma",
            "0",
            "--rtol",
            "2",
            "--times",
            "0,9",
        ])
        .arg("--out")
        .arg(&out)
        .assert()
        .code(2)
        .stderr(predicates::str::contains("`sigma` = 0"))
        .stderr(predicates::str::contains("`rtol` = 2"))
        .stderr(predicates::str::contains("`times` = \"0,9\""));
}

#[test]
fn during_the_delay_no_parameter_is_determined_and_the_summary_says_so() {
    // phi0 close to phi_m: h stays at H to t = 0.5, every sensitivity of h is zero.
    let (_dir, out) = temp_out("delay");
    gelcollapse()
        .args([
            "sensitivity",
            "--phi0",
            "0.69",
            "--cells",
            "100",
            "--t-end",
            "0.2",
        ])
        .arg("--out")
        .arg(&out)
        .assert()
        .success()
        .stdout(predicates::str::contains(
            "phi_m  not determined: h(t) does not depend on it",
        ));
    let s = common::read_json(&out.join("sensitivity.json"));
    assert!(s["identifiability"]["relative_standard_errors"]["phi_m"].is_null());
}

#[test]
fn a_weno5_study_runs_on_the_analytic_tangent_and_says_so() {
    // WENO5's analytic Jacobian gives its tangent (the command took SUNDIALS' difference
    // quotients before, and refused before that), and sensitivity.json names the method.
    let (_dir, out) = temp_out("sens");
    gelcollapse()
        .args([
            "sensitivity",
            "--transport",
            "weno5",
            "--cells",
            "100",
            "--t-end",
            "1",
        ])
        .arg("--out")
        .arg(&out)
        .assert()
        .success();
    let s = common::read_json(&out.join("sensitivity.json"));
    let method = s["settings"]["method"].as_str().unwrap();
    assert!(method.contains("analytic right-hand sides"), "{method}");
    assert_eq!(s["params"]["transport"], "weno5", "{}", s["params"]);
}
