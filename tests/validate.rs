//! `gelcollapse validate`: the explicit solver's timestep against a SUNDIALS reference.
//!
//! Each test keeps to well under 30 s in the test profile (opt-level 3): the default case
//! (phi0 = 0.25, U = 30, N = 1000) to its default t_end = 4 t_s, without the 2N spatial
//! reference (about 13 s alone); the command-line test uses N = 100, t_end = 1.

use gelcollapse::simulation::{run, RunConfig};
use gelcollapse::validation::{validate, ValidationConfig};

use crate::common;
use common::Ends;

fn default_case() -> ValidationConfig {
    ValidationConfig {
        spatial: false,
        ..ValidationConfig::new(RunConfig::default())
    }
}

#[test]
fn explicit_solver_is_first_order_in_time_against_ida() {
    let cfg = ValidationConfig {
        cfls: vec![0.1, 0.2, 0.4, 0.8],
        ..default_case()
    };
    let v = validate(&cfg, |_| {});
    assert!(v.reference.failure.is_none(), "{:?}", v.reference);
    assert_eq!(v.order.runs, 4, "{:?}", v.choices);
    let p = v.order.phi_l1.unwrap();
    let h = v.order.h.unwrap();
    assert!((p - 1.0).abs() <= 0.2, "order in the L1 phi error {p}");
    assert!((h - 1.0).abs() <= 0.2, "order in h {h}");
}

#[test]
fn validation_of_the_default_case_names_a_largest_cfl_that_is_within_tol() {
    let cfg = default_case();
    let v = validate(&cfg, |_| {});
    let cfl = v.largest_cfl.expect("a CFL within tol");
    assert!(cfg.cfls.contains(&cfl));
    // "Largest": every listed CFL up to it was judged within tolerance, the next one above it
    // (if listed) not.
    let cfls: Vec<_> = v
        .choices
        .iter()
        .filter_map(|c| match c.choice {
            gelcollapse::validation::Choice::Cfl(x) => Some((x, c.within_tol)),
            _ => None,
        })
        .collect();
    for &(x, within) in &cfls {
        if x <= cfl {
            assert!(within, "CFL {x} <= largest {cfl} must be within tol");
        }
    }
    if let Some(&(x, within)) = cfls.iter().find(|&&(x, _)| x > cfl) {
        assert!(!within, "CFL {x} above the largest {cfl} was within tol");
    }
    // Its error, measured here independently of `compare`: the phi0/2 crossings of the output
    // profiles of an explicit run at that CFL against an IDA run at rtol 1e-10, linear
    // interpolation between cell centres (the convention of `interface_height`).
    let mut reference = cfg.reference_config(cfg.case.params.cells);
    reference.solver.rtol = 1e-10;
    let reference = run(&reference);
    let explicit = run(&cfg.explicit_config(gelcollapse::validation::Choice::Cfl(cfl)));
    assert!(explicit.failure.is_none() && reference.failure.is_none());
    let phi0 = cfg.case.params.phi0;
    let crossing = |phi: &[f64]| {
        let n = phi.len();
        let dz = 1.0 / n as f64;
        (1..n)
            .rev()
            .find(|&k| phi[k - 1] >= phi0 / 2.0 && phi[k] < phi0 / 2.0)
            .map_or(1.0, |k| {
                let (zl, zu) = ((k as f64 - 0.5) * dz, (k as f64 + 0.5) * dz);
                zl + (zu - zl) * (phi[k - 1] - phi0 / 2.0) / (phi[k - 1] - phi[k])
            })
    };
    let snaps = |r: &gelcollapse::simulation::RunRecord| r.trajectory.snapshots.clone();
    let (e, r) = (snaps(&explicit), snaps(&reference));
    assert_eq!(e.len(), r.len());
    let worst = e
        .iter()
        .zip(&r)
        .map(|(a, b)| {
            assert_eq!(a.t, b.t);
            (crossing(&a.phi) - crossing(&b.phi)).abs()
        })
        .fold(0.0, f64::max);
    assert!(worst <= cfg.tol, "max |h - h_ref| = {worst} > {}", cfg.tol);
    assert!(worst > 0.0, "an explicit run cannot match IDA exactly");
    let (lo, hi) = explicit.trajectory.phi_range;
    assert!(lo >= 0.0 && hi < explicit.model.phi_m);
}

#[test]
fn validate_command_writes_its_outputs_and_refuses_bad_choices() {
    let (_dir, out) = common::temp_out("v");
    common::gelcollapse()
        .args([
            "validate", "--cells", "100", "--t-end", "1", "--cfl", "0.2,0.8",
        ])
        .args(["--dt", "1e-3,2e-3", "--out", out.to_str().unwrap()])
        .assert()
        .succeeds_saying(&[
            "largest CFL within tol",
            "observed order in time",
            "spatial error",
        ]);
    common::assert_outputs(&out, "validation");
    let csv = std::fs::read_to_string(out.join("validation.csv")).unwrap();
    // Four choices, the N vs 2N difference and the error against the extrapolation.
    assert_eq!(csv.lines().count(), 1 + 4 + 2, "{csv}");
    assert!(csv.contains("\nspatial_extrapolated,400,"), "{csv}");
    let json = common::read_json(&out.join("validation.json"));
    assert_eq!(json["validation"]["choices"].as_array().unwrap().len(), 4);
    let g = &json["validation"]["spatial_gci"];
    assert_eq!(g["cells"], serde_json::json!([100, 200, 400]));
    assert!(g["max_h_error"].as_f64().unwrap() > 0.0, "{g}");
    assert!(g["asymptotic"].is_boolean());
    common::into(&out, &["validate", "--cells", "100", "--cfl", "1.5"])
        .exits_saying(2, "invalid `cfl` = 1.5");
}

#[test]
fn a_window_through_300_t_s_rejects_the_transport_only_rule_that_passes_the_short_window() {
    // The transport-only CFL 0.5 (the fluxes' CFL alone) is within tol to 4 t_s and
    // goes unstable in the bed (it stops near 217 t_s at N = 1000); the step rule that also
    // bounds the bed's modes (CFL 0.5) is stable and within tol on every window.
    let mut case = RunConfig {
        t_end: 300.0,
        ..RunConfig::default()
    };
    case.times = vec![0.0, 1.0, 2.0, 3.0, 4.0, 10.0, 30.0, 100.0, 200.0, 300.0];
    let cfg = ValidationConfig {
        cfls: vec![0.5],
        transport_cfls: vec![0.5],
        spatial: false,
        ref_rtol: 1e-8,
        tol: 1e-4,
        ..ValidationConfig::new(case)
    };
    let v = validate(&cfg, |_| {});
    let ends: Vec<f64> = v.windows.iter().map(|w| w.t_end).collect();
    assert_eq!(ends, vec![1.0, 3.0, 10.0, 30.0, 100.0, 300.0]);
    let short = &v.windows[1]; // [0, 3] t_s
    let last = v.windows.last().unwrap();
    for w in [short, last] {
        assert_eq!(w.choices.len(), 2);
    }
    let of_kind = |w: &gelcollapse::validation::windows::Window, kind: &str| {
        w.choices
            .iter()
            .find(|c| c.choice.kind() == kind)
            .unwrap()
            .clone()
    };
    let transport = |w| of_kind(w, "cfl-transport");
    let bounded = |w| of_kind(w, "cfl");
    assert!(transport(short).stable && transport(short).max_h_error <= cfg.tol);
    assert!(!transport(last).stable, "{:?}", transport(last));
    assert_eq!(v.largest_transport_cfl, None);
    for w in &v.windows {
        let b = bounded(w);
        assert!(
            b.stable && b.max_h_error <= cfg.tol,
            "{} t_s: {b:?}",
            w.t_end
        );
    }
    assert_eq!(v.largest_cfl, Some(0.5));
}

#[test]
fn a_weno5_case_is_judged_against_cvode_and_its_ssp_rk3_steps_are_third_order() {
    // The WENO5 reference is CVODE's (5x faster than IDA's); N = 400 to t = 1 t_s, CFL 0.2,
    // 0.4, 0.8: orders 2.991 (L1 phi) and 3.002 (h) when measured (SSP-RK2 gave 2.00).
    let (_dir, out) = common::temp_out("v");
    common::gelcollapse()
        .args([
            "validate",
            "--transport",
            "weno5",
            "--cells",
            "400",
            "--t-end",
            "1",
        ])
        .args(["--cfl", "0.2,0.4,0.8", "--out", out.to_str().unwrap()])
        .assert()
        .succeeds_saying(&["reference: CVODE rtol 1e-9", "(SSP-RK3: 3)"]);
    let json = common::read_json(&out.join("validation.json"));
    let v = &json["validation"];
    assert_eq!(v["reference"]["solver"], "cvode", "{}", v["reference"]);
    for key in ["phi_l1", "h"] {
        let p = v["order"][key].as_f64().unwrap();
        assert!((p - 3.0).abs() <= 0.2, "order in time {key} = {p}");
    }
}

#[test]
fn the_spatial_error_is_also_measured_against_the_continuum_of_the_reference_command() {
    let mut case = RunConfig::default();
    case.params.cells = 200;
    case.t_end = 2.0;
    case.times = vec![0.5, 1.0, 2.0];
    let dir = tempfile::tempdir().unwrap();
    let cfg = ValidationConfig {
        cfls: vec![0.5],
        continuum_cache: Some(dir.path().to_path_buf()),
        ..ValidationConfig::new(case)
    };
    let v = validate(&cfg, |_| {});
    let c = v.spatial_continuum.as_ref().expect("a continuum");
    assert!(c.converged && c.tol == 1e-5 && c.max_h_bar <= 1e-5, "{c:?}");
    // The continuum's h against the fixed grid's WENO5 continuum (docs/transport.md,
    // extrapolated from N = 16000, itself uncertain by about 3e-6 H).
    for (t, truth) in [(1.0, 0.801873), (2.0, 0.603711)] {
        let row = c.h.iter().find(|r| r[0] == t).unwrap();
        assert!((row[2] - truth).abs() <= row[3] + 3e-6, "{row:?}");
    }
    let largest = c.h.iter().map(|r| (r[1] - r[2]).abs()).fold(0.0, f64::max);
    assert_eq!(c.max_h_error, largest);
    // Upwind on 200 cells: an error of order 1e-2 H, which the continuum measures to 1e-5.
    assert!(c.max_h_error > 1e-3, "{c:?}");
    assert!(v.spatial_continuum_missing.is_none());
}

#[test]
fn validate_gives_no_order_from_close_steps_and_no_largest_without_a_failing_one() {
    // Two CFL numbers 7% apart, both within tol: no observed order (it printed 1.46 and 2.17
    // from such a pair), and the larger is not "the largest" but "and everything tried".
    let (_dir, out) = common::temp_out("v");
    let o = common::gelcollapse()
        .args(["validate", "--cells", "100", "--t-end", "1", "--no-spatial"])
        .args(["--cfl", "0.5,0.535", "--out", out.to_str().unwrap()])
        .assert()
        .success();
    let stdout = String::from_utf8_lossy(&o.get_output().stdout).into_owned();
    assert!(
        stdout.contains("observed order in time: none (2 admissible runs"),
        "{stdout}"
    );
    assert!(
        !stdout.contains("observed order in time (2 runs)"),
        "{stdout}"
    );
    assert!(
        stdout.contains("in h: 0.535 and everything tried"),
        "{stdout}"
    );
    // The CFL is the program's own rule; --dt judges another code's step, with the conversion.
    for words in [
        "dt = cfl / R",
        "not the CFL number of another code",
        "--dt",
        "max|v| = ",
    ] {
        assert!(stdout.contains(words), "no {words:?} in {stdout}");
    }
    let json = common::read_json(&out.join("validation.json"));
    let v = &json["validation"];
    assert!(
        v["order"]["h"].is_null() && v["order"]["none_because"].is_string(),
        "{}",
        v["order"]
    );
    assert!(v["failing_cfl"].is_null());
    let help = common::gelcollapse()
        .args(["validate", "--help"])
        .assert()
        .success();
    let help = String::from_utf8_lossy(&help.get_output().stdout).into_owned();
    let help = help.split_whitespace().collect::<Vec<_>>().join(" ");
    assert!(
        help.contains("not the CFL number of another code"),
        "{help}"
    );
    assert!(
        help.contains("the way to judge the step of your own code"),
        "{help}"
    );
}
