//! `gelcollapse fit` as a user meets it: synthetic h(t) written by `gelcollapse run` plus
//! seeded Gaussian noise (sigma = 1e-3 H) is fitted back within two reported standard errors;
//! freeing two parameters that enter only through ell is refused naming ell; bad data files
//! exit 2 naming the line and the reason.

use gelcollapse::fitting::synthetic::GaussianNoise;
use std::fs;
use std::path::{Path, PathBuf};

use crate::common;
use common::{gelcollapse, into, temp_out, Ends};

/// The grid of every run here: small, so that the whole file stays well under a minute, and
/// just above the 228 cells that resolve the default case's screening length (zeta/dz >= 4;
/// at N = 100 ell's error bars held the truth less often: docs/fitting.md).
const CELLS: &str = "240";
/// Noise of the synthetic data [H].
const SIGMA: f64 = 1e-3;
/// Sample height [m] and time scale t_s = H / v_s [s] of the default case.
const H: f64 = 0.05;
const T_S: f64 = 5000.0;

/// h(t) of the default case (`extra` flags on top) at `count` times from `t0` to `t1` [t_s],
/// from `gelcollapse run` (CVODE at rtol 1e-9): (t, h) in natural units.
fn truth(dir: &Path, extra: &[&str], t0: f64, t1: f64, count: usize) -> Vec<(f64, f64)> {
    let out = dir.join("truth");
    gelcollapse()
        .args([
            "run", "--solver", "cvode", "--rtol", "1e-9", "--atol", "1e-12",
        ])
        .args(["--cells", CELLS, "--no-progress"])
        .arg("--t-end")
        .arg(t1.to_string())
        .arg("--times")
        .arg(format!("{t0}:{t1}:{count}"))
        .args(extra)
        .arg("--out")
        .arg(&out)
        .assert()
        .success();
    let text = fs::read_to_string(out.join("interface.csv")).unwrap();
    let rows: Vec<(f64, f64)> = text
        .lines()
        .skip(1)
        .map(|l| {
            let mut f = l.split(',').map(|x| x.parse::<f64>().unwrap());
            (f.next().unwrap(), f.next().unwrap())
        })
        .collect();
    let times: Vec<f64> = (0..count)
        .map(|i| t0 + (t1 - t0) * i as f64 / (count - 1) as f64)
        .collect();
    times
        .iter()
        .map(|&t| {
            *rows
                .iter()
                .find(|(ti, _)| (ti - t).abs() <= 1e-9 * t)
                .unwrap_or_else(|| panic!("no row at output time {t}"))
        })
        .collect()
}

/// `truth` plus Gaussian noise of SIGMA [H] from `seed`, written in SI (s, m) with a sigma
/// column into `dir/data.csv`.
fn noisy_data(dir: &Path, truth: &[(f64, f64)], seed: u64) -> PathBuf {
    let h: Vec<f64> = truth.iter().map(|p| p.1).collect();
    let noisy = GaussianNoise::new(seed).add_to(&h, SIGMA);
    let mut text = String::from("t,h,sigma\n");
    for ((t, _), h) in truth.iter().zip(&noisy) {
        assert!(*h < 1.0, "the noise pushed h above H: choose later times");
        text += &format!("{},{},{}\n", t * T_S, h * H, SIGMA * H);
    }
    let path = dir.join("data.csv");
    fs::write(&path, text).unwrap();
    path
}

/// `gelcollapse fit --free FREE --data DATA --out OUT`, to which a test adds its own flags.
fn fit(free: &str, data: &Path, out: &Path) -> assert_cmd::Command {
    let mut command = gelcollapse();
    command
        .args(["fit", "--free", free, "--data"])
        .arg(data)
        .arg("--out")
        .arg(out);
    command
}

fn fit_json(out: &Path) -> serde_json::Value {
    common::read_json(&out.join("fit.json"))
}

/// (value, standard error) of parameter `name` in fit.json.
fn fitted(json: &serde_json::Value, name: &str) -> (f64, f64) {
    let p = json["parameters"]
        .as_array()
        .unwrap()
        .iter()
        .find(|p| p["name"] == name)
        .unwrap_or_else(|| panic!("no parameter {name}"));
    (
        p["value"].as_f64().unwrap(),
        p["standard_error"].as_f64().expect("a standard error"),
    )
}

/// The fit of `name` is within `k` of its standard errors of `truth`, and the standard error
/// is below `max_relative` of the truth (an error bar of the size the sensitivities predict,
/// not a vacuous one).
fn assert_within(json: &serde_json::Value, name: &str, truth: f64, k: f64, max_relative: f64) {
    let (v, se) = fitted(json, name);
    println!("{name}: truth {truth:.6e}, fit {v:.6e} +- {se:.2e}");
    assert!(
        (v - truth).abs() <= k * se,
        "{name}: fit {v} +- {se} misses the truth {truth} by {:.2} standard errors",
        (v - truth).abs() / se
    );
    assert!(se > 0.0 && se < max_relative * truth, "{name}: se {se}");
}

/// ell of the default case: sqrt(9 z_max U (1 - e^-U)) (l_R / H) / k0 (docs/model.md).
fn default_ell() -> f64 {
    let u: f64 = 30.0;
    (9.0 * 12.0 * u * (1.0 - (-u).exp())).sqrt() * (1.3e-4 / H) / (3.0 * 2f64.sqrt())
}

/// A fit of `free` (plus `flags`) on CELLS cells to the default case's h at 40 times from 0.1
/// to 4 t_s plus noise from `seed`.
struct SyntheticFit {
    /// Keeps the folder of the data and the output alive.
    _dir: tempfile::TempDir,
    /// The noise-free h(t) (natural units).
    truth: Vec<(f64, f64)>,
    /// The fit's output folder.
    out: PathBuf,
    /// Its fit.json.
    json: serde_json::Value,
    /// What it printed.
    stdout: String,
    /// Its warnings.
    stderr: String,
}

fn synthetic_fit(seed: u64, free: &str, flags: &[&str]) -> SyntheticFit {
    let (dir, out) = temp_out("fit");
    let truth = truth(dir.path(), &[], 0.1, 4.0, 40);
    let data = noisy_data(dir.path(), &truth, seed);
    let assert = fit(free, &data, &out)
        .args(["--cells", CELLS])
        .args(flags)
        .assert()
        .success();
    let stdout = String::from_utf8_lossy(&assert.get_output().stdout).into_owned();
    let stderr = String::from_utf8_lossy(&assert.get_output().stderr).into_owned();
    SyntheticFit {
        stderr,
        json: fit_json(&out),
        _dir: dir,
        truth,
        out,
        stdout,
    }
}

#[test]
fn a_fit_of_phi0_phi_m_and_ell_recovers_the_truth_within_two_standard_errors() {
    // Seed 2: one realisation; over seeds 1-20 the 2-se intervals held the truth in 18 of 20
    // per parameter (examples/fit_coverage.rs, docs/fitting.md). Start 8%, 3% and 15% off the
    // truth.
    let synthetic = synthetic_fit(
        2,
        "phi0,phi_m,ell",
        &["--phi0", "0.23", "--phi-m", "0.68", "--l-r", "1.1e-4"],
    );
    assert!(
        synthetic.stdout.contains("chi^2/dof"),
        "{}",
        synthetic.stdout
    );
    let json = &synthetic.json;
    assert_within(json, "phi0", 0.25, 2.0, 0.05);
    assert_within(json, "phi_m", 0.7, 2.0, 0.05);
    assert_within(json, "ell", default_ell(), 2.0, 0.1);
    // 37 degrees of freedom: chi^2/dof = 1 +- 0.23 for noise of the stated sigma.
    let c = json["chi2_per_dof"].as_f64().unwrap();
    assert!((0.5..1.7).contains(&c), "chi2/dof {c}");
    assert_eq!(json["dof"], 37);
    let corr = json["correlation"].as_array().unwrap();
    assert_eq!(corr.len(), 3);
    // The correlations by name (every pair, strongest first) and lmfit's AIC and BIC, in
    // fit.json and in the report.
    let pairs = json["correlations"].as_array().unwrap();
    assert_eq!(pairs.len(), 3);
    let (i, j) = (0, 1);
    let phi0_phi_m = pairs
        .iter()
        .find(|p| p["parameters"] == serde_json::json!(["phi0", "phi_m"]))
        .unwrap();
    assert_eq!(phi0_phi_m["value"], corr[i][j]);
    let rho = |p: &serde_json::Value| p["value"].as_f64().unwrap().abs();
    assert!(pairs.windows(2).all(|w| rho(&w[0]) >= rho(&w[1])));
    let (m, chi2) = (40.0_f64, json["chi2"].as_f64().unwrap());
    let aic = json["aic"].as_f64().unwrap();
    let bic = json["bic"].as_f64().unwrap();
    assert!((aic - (m * (chi2 / m).ln() + 6.0)).abs() < 1e-9, "{aic}");
    assert!(
        (bic - (m * (chi2 / m).ln() + 3.0 * m.ln())).abs() < 1e-9,
        "{bic}"
    );
    let out = &synthetic.stdout;
    for expected in [
        "[[Fit Statistics]]",
        "chi^2/dof",
        &format!("AIC                = {aic:.3}"),
        "[[Variables]]",
        "[[Correlations]] (unreported correlations are below 0.1)",
        "C(phi0, phi_m)",
    ] {
        assert!(out.contains(expected), "{expected:?} missing from\n{out}");
    }
    for (i, row) in corr.iter().enumerate() {
        let r = row.as_array().unwrap();
        assert!((r[i].as_f64().unwrap() - 1.0).abs() < 1e-12);
        assert!(r.iter().all(|x| x.as_f64().unwrap().abs() <= 1.0 + 1e-12));
    }
    assert!(json["optimiser"]["converged"].as_bool().unwrap());
    // The termination in words, never the optimiser's Rust syntax
    // (`Converged { ftol: false, xtol: true }` before).
    let termination = json["optimiser"]["termination"].as_str().unwrap();
    assert!(termination.starts_with("converged: "), "{termination}");
    assert!(!synthetic.stdout.contains('{'), "{}", synthetic.stdout);
    // The compaction fixes h_inf = phi0/phi_m: the pair is named.
    let warnings = json["warnings"].to_string();
    assert!(
        warnings.contains("phi0 and phi_m are correlated at +0.99"),
        "{warnings}"
    );
    assert!(json["version"].is_string() && json["params"]["cells"] == 240);
    let csv = fs::read_to_string(synthetic.out.join("fit.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(lines.next().unwrap(), "t,h,h_model,residual,sigma");
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 40);
    for (r, (t, h)) in rows.iter().zip(&synthetic.truth) {
        assert!((r[0] - t).abs() < 1e-9 && (r[3] - (r[1] - r[2])).abs() < 1e-9);
        // The model at the best fit is close to the noise-free truth.
        assert!(
            (r[2] - h).abs() < 2e-3,
            "t = {t}: model {} vs truth {h}",
            r[2]
        );
        assert!((r[4] - SIGMA).abs() < 1e-15);
    }
    assert!(synthetic.out.join("fit.png").is_file() && synthetic.out.join("fit.svg").is_file());
    // The model's own grid error: its curve against the continuum of `gelcollapse reference`.
    // Upwind's h converges slowly (docs/transport.md), so at 240 cells its error is far above
    // the noise and the fit says so: the recovery above holds only because the data come from
    // the same grid.
    let grid = &json["grid_error"];
    assert_eq!(grid["method"], "continuum");
    assert_eq!(grid["continuum_tol"], SIGMA / 20.0);
    let bar = grid["max_error_h"].as_f64().unwrap();
    assert!((2e-3..0.1).contains(&bar), "{grid}");
    assert!((grid["ratio_to_sigma"].as_f64().unwrap() - bar / SIGMA).abs() < 1e-9 * bar / SIGMA);
    let at = grid["at_t"].as_f64().unwrap();
    assert!(
        synthetic.truth.iter().any(|(t, _)| (t - at).abs() < 1e-12),
        "{at}"
    );
    assert!(
        synthetic.stdout.contains("grid error of the model"),
        "{}",
        synthetic.stdout
    );
    assert!(
        synthetic.stderr.contains("carry a grid bias"),
        "{}",
        synthetic.stderr
    );
    // Every warning printed is in fit.json too (it held only the correlation warning), once.
    let warnings: Vec<&str> = json["warnings"]
        .as_array()
        .unwrap()
        .iter()
        .map(|w| w.as_str().unwrap())
        .collect();
    assert_eq!(
        warnings
            .iter()
            .filter(|w| w.contains("carry a grid bias"))
            .count(),
        1,
        "{warnings:?}"
    );
    assert_eq!(synthetic.stderr.matches("carry a grid bias").count(), 1);
}

#[test]
fn one_parameter_that_enters_through_ell_is_fitted_by_the_chain_rule() {
    // U alone (phi0, phi_m fixed at the truth) from U = 20: the fit goes through ell.
    let json = synthetic_fit(3, "u", &["--u", "20"]).json;
    // Within 3 se here and below: these check the chain rule and the time derivative (a wrong
    // one moves the minimum or the error bar); the 2-se coverage is the first test's and
    // examples/fit_coverage.rs's.
    assert_within(&json, "u", 30.0, 3.0, 0.2);
    let ell = json["derived"]["ell"].as_f64().unwrap();
    let ell_se = json["derived"]["ell_standard_error"].as_f64().unwrap();
    assert!(
        (ell - default_ell()).abs() <= 2.0 * ell_se,
        "ell {ell} +- {ell_se}"
    );
}

#[test]
fn the_time_scale_is_fitted_with_the_stress_length() {
    // v_s from 1.2e-5 m/s (truth 1e-5): dh/dv_s from t dh/dt.
    let json = synthetic_fit(4, "v_s,ell", &["--stokes-speed", "1.2e-5"]).json;
    assert_within(&json, "v_s", 1e-5, 3.0, 0.01);
    assert_within(&json, "ell", default_ell(), 3.0, 0.1);
}

#[test]
fn data_from_the_delay_alone_determine_nothing_and_the_report_says_so() {
    // h = H at every point (the default case's delay ends near 0.045 t_s): dh/dp = 0.
    let (dir, out) = temp_out("fit-delay");
    let data = dir.path().join("delay.csv");
    fs::write(&data, "t,h\n0.005,1\n0.01,1\n0.02,1\n0.03,1\n").unwrap();
    fit("phi_m,ell", &data, &out)
        .args(["--data-units", "natural", "--cells", CELLS])
        .assert()
        .success()
        .stdout(predicates::str::contains("not determined by h(t)"))
        .stderr(predicates::str::contains("warning: not determined"));
    let json = fit_json(&out);
    for p in json["parameters"].as_array().unwrap() {
        assert!(p["standard_error"].is_null(), "{p}");
    }
    assert!(json["conditioning"]["condition_number"].is_null());
}

/// A small valid data file (SI) for the tests that must fail before any fit.
fn small_data(dir: &Path) -> PathBuf {
    let path = dir.join("small.csv");
    fs::write(
        &path,
        "t,h\n500,0.0495\n1000,0.049\n1500,0.0485\n2000,0.048\n",
    )
    .unwrap();
    path
}

#[test]
fn two_parameters_that_enter_only_through_ell_are_not_identifiable() {
    let (dir, out) = temp_out("degenerate");
    let data = small_data(dir.path());
    for free in ["u,k0", "z_max,l_r", "phi0,ell,k0"] {
        let assert = fit(free, &data, &out)
            .args(["--cells", CELLS])
            .assert()
            .code(2)
            .stderr(predicates::str::contains("not identifiable"))
            .stderr(predicates::str::contains(
                "ell^2 = 9 z_max U (1 - e^-U) (l_R/H)^2 / k0^2",
            ))
            .stderr(predicates::str::contains("free `ell`"));
        // No split printed, nothing written.
        assert!(assert.get_output().stdout.is_empty(), "{free}");
        assert!(!out.join("fit.json").exists());
    }
}

#[test]
fn bad_data_files_exit_2_naming_the_line_and_the_reason() {
    let (dir, out) = temp_out("bad-data");
    // (name, content, free, expected fragments of the message)
    let cases: &[(&str, &str, &str, &[&str])] = &[
        ("empty", "", "phi0", &["empty file"]),
        ("comments only", "# nothing\n\n", "phi0", &["empty file"]),
        (
            "missing column h",
            "t,height\n0,0.05\n",
            "phi0",
            &["line 1", "no column `h`", "t, height"],
        ),
        ("header only", "t,h\n", "phi0", &["no data rows"]),
        (
            "non-monotone times",
            "t,h\n0,0.05\n100,0.049\n50,0.048\n200,0.047\n",
            "phi0",
            &[
                "line 4",
                "t = 50 s is not after t = 100 s of line 3",
                "increase strictly",
            ],
        ),
        (
            "repeated time",
            "t,h\n0,0.05\n100,0.049\n100,0.048\n",
            "phi0",
            &["line 4", "increase strictly"],
        ),
        (
            "h above H",
            "t,h\n0,0.05\n100,0.0501\n200,0.049\n",
            "phi0",
            &["line 3", "h = 0.0501 m is outside (0, H], H = 0.05 m"],
        ),
        (
            "h zero",
            "t,h\n0,0.05\n100,0\n200,0.049\n",
            "phi0",
            &["line 3", "outside (0, H]"],
        ),
        (
            "NaN",
            "t,h\n0,0.05\n100,NaN\n200,0.049\n",
            "phi0",
            &["line 3", "h = NaN is not a finite number"],
        ),
        (
            "infinite time",
            "t,h\n0,0.05\ninf,0.049\n",
            "phi0",
            &["line 3", "t = inf is not a finite number"],
        ),
        (
            "not a number",
            "t,h\n0,0.05\n100,abc\n",
            "phi0",
            &["line 3", "h = 'abc' is not a number"],
        ),
        (
            "short row",
            "t,h,sigma\n0,0.05,1e-4\n100,0.049\n",
            "phi0",
            &["line 3", "2 fields, the header names 3"],
        ),
        (
            "negative time",
            "t,h\n-1,0.05\n100,0.049\n",
            "phi0",
            &["line 2", "negative"],
        ),
        (
            "zero sigma",
            "t,h,sigma\n0,0.05,1e-4\n100,0.049,0\n200,0.048,1e-4\n",
            "phi0",
            &["line 3", "sigma = 0 m must be > 0"],
        ),
        (
            "fewer points than free parameters",
            "t,h\n100,0.049\n200,0.048\n",
            "phi0,phi_m,ell",
            &["2 data points for 3 free parameters"],
        ),
        (
            "every problem listed",
            "t,h\n0,0.05\n100,NaN\n50,0.049\n200,0.06\n",
            "phi0",
            &["line 3", "line 4", "line 5"],
        ),
    ];
    for (i, (name, content, free, expected)) in cases.iter().enumerate() {
        let path = dir.path().join(format!("case-{i}.csv"));
        fs::write(&path, content).unwrap();
        let output = fit(free, &path, &out)
            .args(["--cells", CELLS])
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert_eq!(output.status.code(), Some(2), "{name}: {stderr}");
        for e in *expected {
            assert!(stderr.contains(e), "{name}: expected '{e}' in:\n{stderr}");
        }
        assert!(!out.join("fit.json").exists(), "{name}");
    }
    // Natural units: H = 1, so h = 1.2 is outside and named in H.
    let path = dir.path().join("natural.csv");
    fs::write(&path, "t,h\n0,1\n0.5,1.2\n").unwrap();
    fit("phi0", &path, &out)
        .args(["--data-units", "natural"])
        .assert()
        .code(2)
        .stderr(predicates::str::contains(
            "line 3: h = 1.2 H is outside (0, H], H = 1 H",
        ));
}

#[test]
fn bad_fit_flags_exit_2_naming_each() {
    let (dir, out) = temp_out("bad-flags");
    let data = small_data(dir.path());
    let cases: [(&str, &[&str], &[&str]); 3] = [
        (
            "phi0,a0,",
            &["--fixed", "u=-3", "--rtol", "2"],
            &[
                "`a0` enters only the delay-law",
                "--fixed u = -3",
                "`rtol` = 2",
            ],
        ),
        (
            "phi0",
            &["--fixed", "phi0=0.2"],
            &["`phi0` is both free and fixed"],
        ),
        (
            "k0",
            &["--fixed", "ell=0.03"],
            &["`ell` cannot be fixed while `k0` is free"],
        ),
    ];
    for (free, flags, messages) in cases {
        fit(free, &data, &out)
            .args(flags)
            .assert()
            .exits_saying_all(2, messages);
    }
    into(&out, &["fit", "--free", "phi0"])
        .code(2)
        .stderr(predicates::str::contains("--data is required"));
}

#[test]
fn a_fit_on_the_material_grid_recovers_the_truth_with_a_grid_error_below_the_noise() {
    // The data: the material grid's own h(t) on 400 cells (within 6e-6 H of the continuum);
    // the fit starts 8%, 3% and 15% off the truth, and its Jacobian includes dh/dv_s from the
    // material interface's own time derivative.
    let (dir, out) = temp_out("fit");
    let material = ["--grid", "material", "--cells", "400"];
    let truth = truth(dir.path(), &material, 0.1, 4.0, 40);
    let data = noisy_data(dir.path(), &truth, 2);
    let assert = fit("phi0,phi_m,ell", &data, &out)
        .args(material)
        .args(["--phi0", "0.23", "--phi-m", "0.68", "--l-r", "1.1e-4"])
        .assert()
        .success();
    let stderr = String::from_utf8_lossy(&assert.get_output().stderr).into_owned();
    let json = fit_json(&out);
    assert_within(&json, "phi0", 0.25, 2.0, 0.05);
    assert_within(&json, "phi_m", 0.7, 2.0, 0.05);
    assert_within(&json, "ell", default_ell(), 2.0, 0.1);
    assert_eq!(json["params"]["grid"], "material");
    // Upwind on 240 fixed cells: an error of about 1e-2 H, 10 times the noise (the test
    // above); the material grid's on 400 cells stays below the noise.
    let grid = &json["grid_error"];
    assert_eq!(grid["method"], "continuum");
    assert!(grid["ratio_to_sigma"].as_f64().unwrap() < 0.5, "{grid}");
    assert!(!stderr.contains("carry a grid bias"), "{stderr}");
    // The time scale with the stress length, from 1.2e-5 m/s (truth 1e-5).
    let (_, out2) = temp_out("fit-v");
    fit("v_s,ell", &data, &out2)
        .args(material)
        .args(["--stokes-speed", "1.2e-5"])
        .assert()
        .success();
    let json = fit_json(&out2);
    assert_within(&json, "v_s", 1e-5, 3.0, 0.01);
    assert_within(&json, "ell", default_ell(), 3.0, 0.1);
}
