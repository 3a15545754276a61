//! Grid-convergence studies: the GCI machinery on a quantity of known order and
//! value, and `gelcollapse converge` on a small case. Seconds each.

use gelcollapse::convergence::observables::velocity_layer;
use gelcollapse::convergence::{analyse, Settings};
use gelcollapse::discretisation::Column;
use gelcollapse::physics::exact::initial_velocity;
use gelcollapse::physics::{DerivedScales, Model, Params};
use gelcollapse::simulation::RunConfig;
use gelcollapse::validation::{validate, ValidationConfig};
use predicates::prelude::*;

use crate::common;
use common::Ends;

/// The discrete t = 0 velocity at height `z` (a face) on `cells` cells, and the exact one.
fn face_velocity(cells: usize, z: f64) -> (f64, f64) {
    let params = Params::default();
    let model = Model::new(&params);
    let scales = DerivedScales::new(&model);
    let mut column = Column::new(model, cells);
    let phi = column.initial_state();
    let i = (z * cells as f64).round() as usize;
    assert!((column.grid.face(i) - z).abs() < 1e-12, "z = {z} is a face");
    let v = column.velocity(&phi).unwrap()[i];
    (v, initial_velocity(&scales, z))
}

/// The study of `(value, exact) = of(cells)` on the grids `cells`, asserted second order (within
/// 0.1), reliable and covering the exact value; with that value.
fn second_order(
    cells: &[usize],
    of: impl Fn(usize) -> (f64, f64),
) -> (gelcollapse::convergence::Estimate, f64) {
    let mut exact = 0.0;
    let grids: Vec<(f64, f64)> = cells
        .iter()
        .map(|&n| {
            let (v, x) = of(n);
            exact = x;
            (1.0 / n as f64, v)
        })
        .collect();
    let e = analyse(&grids, &Settings::default());
    let p = e.order.unwrap();
    assert!((p - 2.0).abs() <= 0.1, "{cells:?}: order {p}");
    assert!(e.reliable, "{cells:?}: {:?}", e.flags);
    assert!(e.covers(exact), "{cells:?}: exact {exact} vs {e:?}");
    (e, exact)
}

#[test]
fn the_t0_velocity_layer_converges_at_second_order_to_its_exact_value() {
    // Constant ratio 2 and varying ratios 1.5, 1.5, 2 (the iterative form of Celik's eq. 3).
    for cells in [vec![200, 400, 800, 1600], vec![200, 300, 450, 900]] {
        let (e, exact) = second_order(&cells, |n| velocity_layer(&Params::default(), n));
        assert!(e.asymptotic, "{cells:?}: {:?}", e.flags);
        // The extrapolation is closer to the exact value than the finest grid.
        let fine = *e.values.last().unwrap();
        assert!((e.extrapolated.unwrap() - exact).abs() < 0.1 * (fine - exact).abs());
    }
}

#[test]
fn the_t0_velocity_at_a_fixed_face_converges_at_second_order_to_its_exact_value() {
    // z = 0.02 H, about one screening length (zeta = 0.0176 H) above the bottom wall: a face on
    // every grid, so no interpolation enters.
    let z = 0.02;
    let cells = [200, 300, 450, 900];
    second_order(&cells, |n| face_velocity(n, z));
}

#[test]
fn converge_command_writes_its_outputs_with_finite_or_flagged_orders() {
    let (_dir, out) = common::temp_out("c");
    common::gelcollapse()
        .args(["converge", "--cells", "100,200,400", "--t-end", "0.5"])
        .args(["--no-progress", "--out", out.to_str().unwrap()])
        .assert()
        .succeeds_saying(&["v_layer(0)", "within the GCI"]);
    common::assert_outputs(&out, "converge");
    let js = common::read_json(&out.join("converge.json"));
    assert_eq!(js["case"]["params"]["phi0"], 0.25);
    assert!(js["version"].is_string() && js.get("git_commit").is_some());
    assert!(js["backend"]
        .as_str()
        .unwrap()
        .starts_with("cvode rtol 1e-8"));
    let obs = js["observables"].as_object().unwrap();
    for name in [
        "h(0.5)",
        "T_d",
        "h(t_end)",
        "debris_peak(0.5)",
        "v_layer(0)",
    ] {
        assert!(obs.contains_key(name), "{name}: {:?}", obs.keys());
    }
    for (name, o) in obs {
        assert_eq!(o["cells"], serde_json::json!([100, 200, 400]), "{name}");
        assert_eq!(o["values"].as_array().unwrap().len(), 3, "{name}");
        for key in ["order", "extrapolated", "gci", "asymptotic", "flags"] {
            assert!(o.get(key).is_some(), "{name} lacks {key}");
        }
        let finite = o["order"].as_f64().is_some_and(f64::is_finite);
        let flags = o["flags"].as_array().unwrap();
        assert!(finite || !flags.is_empty(), "{name}: {o}");
        // Three grids and no assumed order: the asymptotic range is not claimed.
        assert_eq!(o["asymptotic"], false, "{name}");
        assert!(flags.iter().any(|f| f == "asymptotic-unverified"), "{name}");
    }
    let v = &obs["v_layer(0)"];
    assert!((v["order"].as_f64().unwrap() - 2.0).abs() < 0.1, "{v}");
    assert_eq!(v["exact_within_gci"], true);
    let csv = std::fs::read_to_string(out.join("converge.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + obs.len(), "{csv}");
    assert!(csv.starts_with("observable,unit,value_N100,value_N200,value_N400,order"));
}

#[test]
fn a_study_extended_by_a_grid_runs_only_the_new_grid() {
    let dir = tempfile::tempdir().unwrap();
    let study = |cells: &str, name: &str| {
        let out = dir.path().join(name);
        let a = common::gelcollapse()
            .args([
                "converge",
                "--cells",
                cells,
                "--t-end",
                "0.3",
                "--no-progress",
            ])
            .arg("--cache")
            .arg(dir.path().join("cache"))
            .arg("--out")
            .arg(&out)
            .assert()
            .success();
        let stdout = String::from_utf8_lossy(&a.get_output().stdout).into_owned();
        (common::read_json(&out.join("converge.json")), stdout)
    };
    let (three, first) = study("100,200,400", "three");
    assert!(!first.contains("read from the cache"), "{first}");
    let (four, stdout) = study("100,200,400,800", "four");
    assert!(
        stdout.contains("3 of 4 grids read from the cache"),
        "{stdout}"
    );
    assert_eq!(stdout.matches("(cached)").count(), 3, "{stdout}");
    let h = |js: &serde_json::Value| js["observables"]["h(0.3)"]["values"].clone();
    assert_eq!(
        h(&four).as_array().unwrap()[..3],
        h(&three).as_array().unwrap()[..]
    );
}

#[test]
fn converge_refuses_close_grids_and_uncontrolled_solvers() {
    let run = |args: &[&str]| {
        common::gelcollapse()
            .arg("converge")
            .args(args)
            .args(["--out", "/nonexistent/never-written"])
            .assert()
            .code(2)
    };
    run(&["--cells", "100,120,400"]).stderr(predicate::str::contains("below 1.3"));
    run(&["--cells", "400,200"]).stderr(predicate::str::contains("refinement ratio"));
    run(&["--cells", "100"]).stderr(predicate::str::contains("at least 2 grids"));
    run(&["--cells", "100,200", "--solver", "explicit"])
        .stderr(predicate::str::contains("SUNDIALS backend"));
}

#[test]
fn validate_no_longer_reports_the_n_vs_2n_difference_as_the_spatial_error() {
    // A small case: N = 100, 200, 400 to t = 1 with IDA at rtol 1e-9, no explicit runs.
    let case = RunConfig {
        params: Params {
            cells: 100,
            ..Params::default()
        },
        t_end: 1.0,
        times: vec![0.5, 1.0],
        ..RunConfig::default()
    };
    let cfg = ValidationConfig {
        cfls: Vec::new(),
        ..ValidationConfig::new(case)
    };
    let v = validate(&cfg, |_| {});
    let diff = v.spatial.as_ref().unwrap();
    let g = v.spatial_gci.as_ref().unwrap();
    assert_eq!(g.cells, vec![100, 200, 400]);
    assert_eq!(v.reference_4n.as_ref().unwrap().cells, 400);
    // The upwind h converges slowly here: the error against the extrapolation is larger than
    // the N vs 2N difference, and the estimate says it is not in the asymptotic range.
    assert!(
        g.max_h_error > diff.max_h,
        "{} vs {}",
        g.max_h_error,
        diff.max_h
    );
    assert!(g.max_h_bound >= g.max_h_error - 1e-15);
    assert!(!g.asymptotic, "{:?}", g.flags);
    let h1 = g.observables.iter().find(|o| o.name == "h(1)").unwrap();
    assert_eq!(h1.cells, vec![100, 200, 400]);
}

#[test]
fn a_failed_grid_is_reported_and_its_values_left_out() {
    use gelcollapse::convergence::{run_study, Flag, StudyConfig};
    use gelcollapse::integrators::SolverKind;
    use gelcollapse::simulation::SolverSettings;
    // IDA's residual fails from t = 0.05 on (the hidden fault injection of `run`): every grid
    // fails, and the study says so instead of estimating from partial runs.
    let case = RunConfig {
        t_end: 0.2,
        times: vec![0.1, 0.2],
        solver: SolverSettings {
            kind: SolverKind::Ida,
            fault_at: Some(0.05),
            ..SolverSettings::default()
        },
        ..RunConfig::default()
    };
    let cfg = StudyConfig {
        case,
        cells: vec![32, 64, 128],
        settings: Settings::default(),
    };
    let s = run_study(&cfg, 2, |_| ()).unwrap();
    assert_eq!(s.grids.len(), 3);
    assert!(s.grids.iter().all(|g| g.failure.is_some()), "{:?}", s.grids);
    let h = s.observables.iter().find(|o| o.name == "h(0.1)").unwrap();
    assert!(h.values.iter().all(Option::is_none));
    assert!(h.estimate.flags.contains(&Flag::MissingGrids));
    assert!(h.estimate.extrapolated.is_none() && !h.estimate.reliable);
}
