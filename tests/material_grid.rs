//! The material grid (docs/model.md, "The material grid"): faces that move with the gel resolve
//! the falling interface on a few hundred cells, conserve colloid volume to round-off, and IDA
//! (the DAE) and CVODE (the reduced ODE) agree.

use crate::common;
use gelcollapse::integrators::SolverKind;
use gelcollapse::physics::{GridKind, Params};
use gelcollapse::simulation::{run, RunConfig, RunRecord, SolverSettings};
use predicates::prelude::PredicateBooleanExt;

/// The fixed-grid WENO5 continuum of the default case (docs/transport.md: N = 1000 ... 16000,
/// extrapolated or the N = 16000 value; bars <= 8.3e-6 H, T_d 1e-5 t_s).
const CONTINUUM: [(f64, f64); 5] = [
    (0.5, 0.900981),
    (1.0, 0.801873),
    (1.5, 0.702443),
    (2.0, 0.603711),
    (4.0, 0.459678),
];
const CONTINUUM_DELAY: f64 = 0.043569;

fn material_run(phi0: f64, u: f64, cells: usize, kind: SolverKind, t_end: f64) -> RunRecord {
    let mut times: Vec<f64> = CONTINUUM
        .iter()
        .map(|c| c.0)
        .filter(|&t| t <= t_end)
        .collect();
    times.push(t_end);
    times.dedup();
    let config = RunConfig {
        params: Params {
            phi0,
            u,
            cells,
            grid: GridKind::Material,
            ..Params::default()
        },
        t_end,
        times,
        solver: SolverSettings {
            kind,
            rtol: 1e-8,
            ..SolverSettings::default()
        },
    };
    config.validate().expect("a valid configuration");
    let r = run(&config);
    assert!(r.failure.is_none(), "{:?}", r.failure);
    r
}

fn height_at(r: &RunRecord, t: f64) -> f64 {
    r.trajectory
        .interface
        .iter()
        .find(|p| p.0 == t)
        .expect("a step lands on every output time")
        .1
}

#[test]
fn four_hundred_material_cells_reach_the_continuum_interface() {
    for kind in [SolverKind::Ida, SolverKind::Cvode] {
        let r = material_run(0.25, 30.0, 400, kind, 4.0);
        for &(t, h) in &CONTINUUM {
            let err = (height_at(&r, t) - h).abs();
            assert!(err < 3e-5, "{kind:?}: h({t}) off by {err:e}");
        }
        let t_d = r.trajectory.delay_time.expect("the delay is located");
        assert!(
            (t_d - CONTINUUM_DELAY).abs() < 2e-5,
            "{kind:?}: T_d = {t_d}"
        );
        assert!(r.mass_error < 1e-13, "{kind:?}: {}", r.mass_error);
        assert!(r.trajectory.max_mass_error < 1e-13);
    }
}

#[test]
fn ida_and_cvode_agree_on_the_material_grid() {
    let ida = material_run(0.1, 30.0, 200, SolverKind::Ida, 2.0);
    let cvode = material_run(0.1, 30.0, 200, SolverKind::Cvode, 2.0);
    for t in [0.5, 1.0, 1.5, 2.0] {
        let (a, b) = (height_at(&ida, t), height_at(&cvode, t));
        assert!((a - b).abs() < 2e-7, "h({t}): IDA {a}, CVODE {b}");
    }
    let (a, b) = (
        ida.trajectory.delay_time.unwrap(),
        cvode.trajectory.delay_time.unwrap(),
    );
    assert!((a - b).abs() < 1e-7 * a.max(1.0), "T_d: {a} against {b}");
}

#[test]
fn the_material_grid_converges_where_a_fixed_grid_of_the_same_size_does_not() {
    // Differences of h(1) between successive grids shrink, and the finest is within 1e-5 of the
    // continuum, where upwind on 1000 fixed cells is 2.4e-3 off (docs/transport.md).
    let h: Vec<f64> = [100, 200, 400]
        .iter()
        .map(|&n| height_at(&material_run(0.25, 30.0, n, SolverKind::Cvode, 1.0), 1.0))
        .collect();
    let d1 = (h[1] - h[0]).abs();
    let d2 = (h[2] - h[1]).abs();
    assert!(d2 < 0.5 * d1, "{h:?}");
    assert!((h[2] - 0.801873).abs() < 1e-5, "{h:?}");
}

#[test]
fn the_explicit_scheme_is_refused_on_the_material_grid() {
    let config = RunConfig {
        params: Params {
            grid: GridKind::Material,
            ..Params::default()
        },
        solver: SolverSettings {
            kind: SolverKind::Explicit,
            ..SolverSettings::default()
        },
        ..RunConfig::default()
    };
    let e = config.validate().unwrap_err().to_string();
    assert!(e.contains("solver") && e.contains("material"), "{e}");
}

#[test]
fn convergence_studies_read_the_interface_the_material_grid_measured() {
    // converge's h(t) must be the material grid's own interface, not one re-measured on the
    // resampled uniform profiles (0.802085 at N = 400, 2e-4 H off, before it was).
    let r = material_run(0.25, 30.0, 400, SolverKind::Cvode, 1.0);
    let measured = gelcollapse::convergence::observables::measure(&r);
    let h1 = measured
        .iter()
        .find(|o| o.name == "h(1)")
        .and_then(|o| o.value)
        .expect("h(1) measured");
    assert_eq!(h1, height_at(&r, 1.0));
    assert!((h1 - 0.801873).abs() < 3e-5, "{h1}");
    // The material cells are kept at every output time, and their phi times widths sums to
    // the colloid volume phi0 H.
    for s in &r.trajectory.snapshots {
        let m = s.material.as_ref().expect("material cells at every output");
        let volume: f64 = m
            .faces
            .windows(2)
            .zip(&m.phi)
            .map(|(f, p)| (f[1] - f[0]) * p)
            .sum();
        assert!((volume - 0.25).abs() < 1e-13, "t = {}: {volume}", s.t);
    }
}

#[test]
fn a_material_run_writes_its_cells_and_states_its_grid() {
    let (_dir, out) = common::temp_out("material");
    common::into(
        &out,
        &[
            "run",
            "--grid",
            "material",
            "--cells",
            "200",
            "--solver",
            "cvode",
            "--no-progress",
        ],
    )
    .success()
    .stdout(predicates::str::contains("material grid"));
    let summary = common::read_json(&out.join("summary.json"));
    assert_eq!(summary["grid"]["kind"], "material");
    let top = summary["grid"]["initial_top_cell"].as_f64().unwrap();
    assert!(
        (top - 0.005f64.powi(2) * (0.005 + 0.1) / 1.1).abs() < 1e-12,
        "{top}"
    );
    let convention = summary["results"]["T_d_convention"].as_str().unwrap();
    assert!(convention.contains("top material cell"), "{convention}");
    let cells = std::fs::read_to_string(out.join("material_cells.csv")).unwrap();
    assert!(cells.starts_with("t,cell,z_bottom,z_top,phi\n"));
    // 41 output times x 200 cells, and the header.
    assert_eq!(cells.lines().count(), 41 * 200 + 1);
}

/// Stops a run after `n` accepted steps.
struct After(u64);

impl gelcollapse::simulation::Monitor for After {
    fn stop_requested(&mut self) -> bool {
        if self.0 == 0 {
            return true;
        }
        self.0 -= 1;
        false
    }
}

/// Stops a run at its first step past `.0` [t_s].
struct Past(f64, f64);

impl gelcollapse::simulation::Monitor for Past {
    fn on_step(&mut self, t: f64, _phi: &[f64]) {
        self.1 = t;
    }
    fn stop_requested(&mut self) -> bool {
        self.1 > self.0
    }
}

#[test]
fn a_material_run_continued_from_its_checkpoint_matches_one_run_through() {
    use gelcollapse::checkpoint::Checkpoint;
    use gelcollapse::simulation::run_with;
    for kind in [SolverKind::Ida, SolverKind::Cvode] {
        let through = material_run(0.25, 30.0, 400, kind, 2.0);
        let mut config = through.config.clone();
        config.validate().unwrap();
        // Stopped in the linear collapse, written to bytes and read back, then continued.
        let first = run_with(&config, None, &mut Past(0.7, 0.0));
        assert!(first.stopped && first.failure.is_none(), "{kind:?}");
        let t_stop = first.trajectory.t_last();
        assert!(
            t_stop > 0.1 && t_stop < 1.5,
            "{kind:?}: stopped at {t_stop}"
        );
        let ck = Checkpoint::from_record(&first, std::path::Path::new("/tmp/x")).unwrap();
        let back = Checkpoint::from_bytes(&ck.to_bytes()).unwrap();
        assert_eq!(back.faces, first.final_faces, "{kind:?}");
        let rest = run_with(&config, Some(back.into_start()), &mut ());
        assert!(rest.failure.is_none(), "{kind:?}: {:?}", rest.failure);
        assert_eq!(rest.stats.resumed_at, vec![t_stop]);
        // Every output time, before and after the stop: the same h to the solver's tolerance
        // (rtol 1e-8; the continuation restarts at order 1, so its steps differ).
        assert_eq!(
            rest.trajectory.snapshots.len(),
            through.trajectory.snapshots.len()
        );
        for (a, b) in rest
            .trajectory
            .snapshots
            .iter()
            .zip(&through.trajectory.snapshots)
        {
            let (ma, mb) = (a.material.as_ref().unwrap(), b.material.as_ref().unwrap());
            assert!(
                (ma.h - mb.h).abs() < 1e-7,
                "{kind:?} t = {}: {} vs {}",
                a.t,
                ma.h,
                mb.h
            );
        }
        assert!(
            (rest.trajectory.delay_time.unwrap() - through.trajectory.delay_time.unwrap()).abs()
                < 1e-12
        );
        assert!(rest.mass_error < 1e-12, "{}", rest.mass_error);
        config.params.phi0 = 0.26;
        let mut other = ck.clone();
        other.config = config;
        let e = Checkpoint::from_bytes(&other.to_bytes()).unwrap_err();
        assert!(e.contains("does not belong to this model"), "{e}");
    }
}

#[test]
fn a_material_checkpoint_with_crossed_faces_is_refused() {
    use gelcollapse::checkpoint::Checkpoint;
    let r = material_run(0.25, 30.0, 100, SolverKind::Cvode, 0.5);
    let mut config = r.config.clone();
    config.t_end = 1.0;
    let first = gelcollapse::simulation::run_with(&config, None, &mut After(40));
    let ck = Checkpoint::from_record(&first, std::path::Path::new("/tmp/x")).unwrap();
    let mut bad = ck.clone();
    let faces = bad.faces.as_mut().unwrap();
    faces.swap(50, 51);
    let e = Checkpoint::from_bytes(&bad.to_bytes()).unwrap_err();
    assert!(e.contains("material cells are not admissible"), "{e}");
    let mut bad = ck;
    bad.faces.as_mut().unwrap()[100] = 1.5;
    let e = Checkpoint::from_bytes(&bad.to_bytes()).unwrap_err();
    assert!(e.contains("not from 0 to 1"), "{e}");
}

#[test]
fn auto_takes_cvode_for_the_collapse_and_ida_for_long_compactions() {
    for (t_end, expected) in [(1.0, "cvode"), (60.0, "ida")] {
        let r = material_run(0.25, 30.0, 100, SolverKind::Auto, t_end);
        assert_eq!(r.stats.name, expected, "t_end = {t_end}");
    }
}

#[test]
fn validate_runs_only_on_the_fixed_grid_and_refuses_the_material_grid() {
    let (_dir, out) = common::temp_out("validate");
    common::into(&out, &["validate", "--grid", "material"])
        .code(2)
        .stderr(predicates::str::contains("`grid` = material"));
    assert!(!out.exists(), "validate wrote {}", out.display());
}

#[test]
fn compare_takes_its_continuum_from_the_material_grid() {
    // The interface of a material run on 100 cells against the continuum of N = 100, 200, 400,
    // 800: the reference names its grid.
    let (_dir, out) = common::temp_out("run");
    let args = [
        "run",
        "--grid",
        "material",
        "--cells",
        "100",
        "--t-end",
        "1",
        "--no-progress",
    ];
    common::into(&out, &args).success();
    let solution = out.join("interface.csv");
    let (_d2, cmp) = common::temp_out("compare");
    let args = [
        "compare",
        "--solution",
        solution.to_str().unwrap(),
        "--reference-cells",
        "100,200,400,800",
        "--no-cache",
    ];
    // The material grid is the continuum reference by default ...
    common::into(&cmp, &args)
        .success()
        .stdout(predicates::str::contains("material grid"));
    let json = common::read_json(&cmp.join("compare.json"));
    let continuum = &json["comparison"]["continuum"];
    assert_eq!(continuum["reference_grid"], "material");
    // ... and a bar of a few 1e-6 H on these grids (the fixed grid's MUSCL: about 1e-3 H).
    let bar = continuum["h"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["bar"].as_f64().unwrap_or(f64::INFINITY))
        .fold(0.0, f64::max);
    assert!(bar < 1e-4, "{bar}");
    // Naming a transport means the fixed grid.
    let (_d3, cmp) = common::temp_out("compare-muscl");
    let mut fixed = args.to_vec();
    fixed.extend(["--reference-transport", "muscl"]);
    common::into(&cmp, &fixed)
        .success()
        .stdout(predicates::str::contains("muscl"));
}

#[test]
fn the_material_interface_is_a_smooth_function_of_phi0() {
    // Central differences of h(1) in phi0 with relative steps 1e-5 and 1e-3 agree: on the fixed
    // grid (upwind, N = 500) they give 0.4091 and 0.4035, the interpolated interface crossing
    // a cell centre in between; on the material grid 0.39846 both (N = 400).
    let slope = |rel: f64| {
        let d = 0.25 * rel;
        let hp = height_at(
            &material_run(0.25 + d, 30.0, 200, SolverKind::Cvode, 1.0),
            1.0,
        );
        let hm = height_at(
            &material_run(0.25 - d, 30.0, 200, SolverKind::Cvode, 1.0),
            1.0,
        );
        0.25 * (hp - hm) / (2.0 * d)
    };
    let (fine, coarse) = (slope(1e-5), slope(1e-3));
    assert!(
        (fine - coarse).abs() < 1e-3 * fine.abs(),
        "{fine} against {coarse}"
    );
    assert!((fine - 0.39846).abs() < 4e-3, "{fine}");
}

#[test]
fn an_interrupted_material_run_resumes_from_its_checkpoint() {
    use std::process::Stdio;
    let (_dir, out) = common::temp_out("material");
    let (_dir2, plain) = common::temp_out("plain");
    let args = [
        "run",
        "--grid",
        "material",
        "--cells",
        "1000",
        "--t-end",
        "1e4",
        "--no-progress",
    ];
    common::into(&plain, &args).success();
    // Paused after step 300 (the hidden test flag), then SIGTERM: mid-run on a step count.
    let child = std::process::Command::new(assert_cmd::cargo::cargo_bin("gelcollapse"))
        .args(args)
        .args(["--pause-after-step", "300"])
        .args(["--out", out.to_str().unwrap()])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let (code, err) = common::until_paused(child).signal("TERM");
    assert_eq!(code, Some(143), "{err}");
    assert!(err.contains("after 300 steps"), "{err}");
    assert!(err.contains("gelcollapse resume"), "{err}");
    let summary = common::read_json(&out.join("summary.json"));
    assert_eq!(summary["results"]["status"], "interrupted");
    let ck = out.join("checkpoint.gck");
    assert!(ck.is_file());
    common::gelcollapse()
        .args(["resume", ck.to_str().unwrap(), "--no-progress"])
        .assert()
        .success();
    assert!(!ck.exists());
    let (a, b) = (
        common::read_json(&plain.join("summary.json")),
        common::read_json(&out.join("summary.json")),
    );
    assert_eq!(b["results"]["status"], "completed");
    let h = |s: &serde_json::Value| s["results"]["h_final"].as_f64().unwrap();
    assert!((h(&a) - h(&b)).abs() < 1e-7, "{} vs {}", h(&a), h(&b));
    let rows = |d: &std::path::Path| {
        std::fs::read_to_string(d.join("material_cells.csv"))
            .unwrap()
            .lines()
            .count()
    };
    assert_eq!(rows(&plain), rows(&out));
}

#[test]
fn a_material_grid_too_coarse_for_the_screening_length_is_named() {
    // Default case: zeta = 0.0176 H, so N >= 6/zeta = 341 keeps two coarsest cells per zeta.
    let (_dir, out) = common::temp_out("coarse");
    let args = [
        "run", "--grid", "material", "--cells", "100", "--t-end", "0.5",
    ];
    common::into(&out, &args)
        .success()
        .stderr(predicates::str::contains("--cells >= 341"));
    let (_dir, out) = common::temp_out("fine");
    let args = [
        "run", "--grid", "material", "--cells", "400", "--t-end", "0.5",
    ];
    common::into(&out, &args)
        .success()
        .stderr(predicates::str::contains("coarsest").not());
}

#[test]
fn the_summary_holds_h_at_the_output_times_on_either_grid() {
    for grid in ["fixed", "material"] {
        let (_dir, out) = common::temp_out(grid);
        let args = [
            "run", "--grid", grid, "--cells", "200", "--times", "0,0.5,1", "--t-end", "1",
        ];
        common::into(&out, &args).success();
        let summary = common::read_json(&out.join("summary.json"));
        let h: Vec<f64> = summary["results"]["h_at_output_times"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        let times = summary["run"]["output_times"].as_array().unwrap();
        assert_eq!(h.len(), times.len(), "{grid}");
        // The same values as interface.csv's rows at those times (10 significant digits there).
        let rows = std::fs::read_to_string(out.join("interface.csv")).unwrap();
        for (t, h) in times.iter().zip(&h) {
            let t = t.as_f64().unwrap();
            let row = rows
                .lines()
                .skip(1)
                .map(|l| {
                    l.split(',')
                        .map(|x| x.parse::<f64>().unwrap())
                        .collect::<Vec<_>>()
                })
                .find(|r| r[0] == t)
                .unwrap_or_else(|| panic!("{grid}: no row at t = {t}"));
            assert!(
                (row[1] - h).abs() < 1e-9,
                "{grid}, t = {t}: {} against {h}",
                row[1]
            );
        }
    }
}

#[test]
fn the_sensitivity_command_runs_on_the_material_grid_and_names_its_method() {
    let (_dir, out) = common::temp_out("sensitivity");
    common::into(
        &out,
        &[
            "sensitivity",
            "--grid",
            "material",
            "--cells",
            "400",
            "--times",
            "0.5,1,2",
        ],
    )
    .success();
    let json = common::read_json(&out.join("sensitivity.json"));
    let method = json["settings"]["method"].as_str().unwrap();
    assert!(method.contains("material grid"), "{method}");
    let csv = std::fs::read_to_string(out.join("sensitivity.csv")).unwrap();
    let row: Vec<f64> = csv
        .lines()
        .nth(2)
        .unwrap()
        .split(',')
        .map(|x| x.parse().unwrap())
        .collect();
    // t = 1: h and phi0 dh/dphi0 (central differences of full runs: 0.39846).
    assert_eq!(row[0], 1.0);
    assert!((row[1] - 0.801866).abs() < 2e-5, "{row:?}");
    assert!((row[2] - 0.39846).abs() < 1e-4, "{row:?}");
}

#[test]
fn material_sensitivities_agree_with_central_differences_of_full_runs() {
    use gelcollapse::sensitivity::{Parameter, SensitivitySolver};
    let times = [0.5, 1.0, 1.5, 2.0];
    let base = Params {
        cells: 200,
        grid: GridKind::Material,
        ..Params::default()
    };
    let heights = |p: &Params| -> Vec<f64> {
        let config = RunConfig {
            params: p.clone(),
            t_end: 2.0,
            times: times.to_vec(),
            solver: SolverSettings {
                kind: SolverKind::Cvode,
                rtol: 1e-10,
                ..SolverSettings::default()
            },
        };
        let r = run(&config);
        assert!(r.failure.is_none(), "{:?}", r.failure);
        times.iter().map(|&t| height_at(&r, t)).collect()
    };
    let run = SensitivitySolver::new(1e-8, 1e-10)
        .run_case(&base, &Parameter::ALL, &times, None)
        .unwrap();
    // p dh/dp by central differences, relative step 1e-4; ell = sqrt(B)/k0 is proportional to
    // l_R. Measured (N = 200): phi0 within 6e-7 of its largest |p dh/dp|, phi_m 3e-6, ell 2e-4
    // (the fixed grid, upwind N = 500: 3% at t = 1, where its interface crosses a cell centre).
    let rel = 1e-4;
    let perturbed = |q: Parameter, sign: f64| {
        let mut p = base.clone();
        let f = 1.0 + sign * rel;
        match q {
            Parameter::Phi0 => p.phi0 *= f,
            Parameter::PhiM => p.phi_m *= f,
            Parameter::Ell => p.l_r *= f,
        }
        heights(&p)
    };
    for (j, &q) in Parameter::ALL.iter().enumerate() {
        let (up, down) = (perturbed(q, 1.0), perturbed(q, -1.0));
        let fd: Vec<f64> = up
            .iter()
            .zip(&down)
            .map(|(a, b)| (a - b) / (2.0 * rel))
            .collect();
        let cvodes: Vec<f64> = run
            .outputs
            .iter()
            .map(|o| run.values[j] * o.dh[j])
            .collect();
        let scale = fd.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        for (k, (a, b)) in cvodes.iter().zip(&fd).enumerate() {
            assert!(
                (a - b).abs() < 5e-4 * scale,
                "{} t = {}: {a} vs {b}",
                q.name(),
                times[k]
            );
        }
    }
    for o in &run.outputs {
        assert!(
            (o.mean_dphi[0] - 1.0).abs() < 1e-6 && o.mean_dphi[1].abs() < 1e-6,
            "{:?}",
            o.mean_dphi
        );
    }
}

#[test]
fn run_takes_the_material_grid_unless_the_case_asks_for_the_fixed_one() {
    // (flags, expected grid): the default case resolves zeta on 1000 material cells; the
    // explicit scheme, a transport, a weak gel (zeta = 2e-5 H) or too few cells mean fixed.
    let cases: [(&[&str], &str); 5] = [
        (&[], "material"),
        (&["--solver", "explicit"], "fixed"),
        (&["--transport", "weno5"], "fixed"),
        (&["--u", "0.01"], "fixed"),
        (&["--cells", "300"], "fixed"),
    ];
    for (flags, expected) in cases {
        let (_dir, out) = common::temp_out("default");
        let mut args = vec!["run", "--t-end", "0.2", "--no-progress"];
        args.extend_from_slice(flags);
        let assert = common::into(&out, &args).success();
        let stdout = String::from_utf8_lossy(&assert.get_output().stdout).into_owned();
        let summary = common::read_json(&out.join("summary.json"));
        assert_eq!(summary["params"]["grid"], expected, "{flags:?}");
        assert!(
            stdout.contains(&format!("grid: {expected} (")),
            "{flags:?}: {stdout}"
        );
        assert_eq!(
            out.join("material_cells.csv").exists(),
            expected == "material"
        );
    }
}
