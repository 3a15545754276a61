//! Every plot the program writes: `gelcollapse figures` (with the CSV of exactly what each
//! figure draws, checked against physics), `run` and `velocity`, and the one renderer behind
//! them. Each plot is a PNG of the chart's size and an SVG whose text holds the axis labels
//! and legend entries.

use assert_cmd::Command;
use gelcollapse::io::chart::{render, Chart, LineStyle, Panel, Series};
use gelcollapse::io::run_plots::{interface_chart, profiles_chart, velocity_chart};
use gelcollapse::physics::{DerivedScales, Model, Params};
use std::fs;
use std::path::Path;

use crate::common;

fn rows(path: &Path) -> Vec<Vec<String>> {
    let text = fs::read_to_string(path).unwrap();
    let lines = text.lines().skip(1);
    lines
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect()
}

fn f(s: &str) -> f64 {
    s.parse().unwrap()
}

/// Width and height from a PNG's IHDR chunk, after checking its signature.
fn png_size(path: &Path) -> (u32, u32) {
    let bytes = fs::read(path).unwrap();
    assert!(bytes.len() > 1000, "{} missing or empty", path.display());
    assert_eq!(
        bytes[..8],
        *b"\x89PNG\r\n\x1a\n",
        "{} not a PNG",
        path.display()
    );
    assert_eq!(&bytes[12..16], b"IHDR");
    let be = |b: &[u8]| u32::from_be_bytes([b[0], b[1], b[2], b[3]]);
    (be(&bytes[16..20]), be(&bytes[20..24]))
}

/// The text elements of an SVG, trimmed and unescaped.
fn svg_texts(path: &Path) -> Vec<String> {
    fn inner(t: &str) -> Option<&str> {
        Some(t.split_once('>')?.1.split_once("</text>")?.0.trim())
    }
    let svg = fs::read_to_string(path).unwrap();
    assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
    let entities = [
        ("&lt;", "<"),
        ("&gt;", ">"),
        ("&quot;", "\""),
        ("&apos;", "'"),
    ];
    let unescape = |t: &str| {
        let t = entities
            .iter()
            .fold(t.to_string(), |t, (e, c)| t.replace(e, c));
        t.replace("&amp;", "&")
    };
    svg.split("<text")
        .skip(1)
        .filter_map(inner)
        .map(unescape)
        .collect()
}

/// Checks `<stem>.png` (size) and `<stem>.svg` (every text in `texts`, and `prefixes` matched
/// by the given number of texts); returns the SVG texts.
fn check_plot(dir: &Path, stem: &str, size: (u32, u32), texts: &[&str]) -> Vec<String> {
    assert_eq!(
        png_size(&dir.join(format!("{stem}.png"))),
        size,
        "{stem}.png"
    );
    let all = svg_texts(&dir.join(format!("{stem}.svg")));
    for t in texts {
        assert!(
            all.iter().any(|a| a == t),
            "{stem}.svg lacks {t:?}: {all:?}"
        );
    }
    all
}

/// Runs `gelcollapse ARGS --out OUT` and expects success.
fn gelcollapse(args: &[&str], out: &Path) {
    let mut command = Command::cargo_bin("gelcollapse").unwrap();
    command.args(args).arg("--out").arg(out).assert().success();
}

fn count(texts: &[String], prefix: &str) -> usize {
    texts.iter().filter(|t| t.starts_with(prefix)).count()
}

fn params(phi0: f64, u: f64) -> Params {
    Params {
        phi0,
        u,
        cells: 100,
        ..Params::default()
    }
}

#[test]
fn figures_are_written_with_their_labels_and_data_that_obey_the_physics() {
    let dir = tempfile::tempdir().unwrap();
    let quick = [
        "figures", "--quick", "--cells", "100", "--solver", "explicit",
    ];
    gelcollapse(&quick, dir.path());
    let d = dir.path();

    // Fig. 1: 2 phi0 x 2 U cases of 401 samples, plus one two-point guide per phi0.
    let axes = ["t / tₛ", "(h − h_∞) / (H − h_∞)"];
    let texts = check_plot(d, "fig1", (900, 600), &axes);
    assert_eq!(count(&texts, "φ₀ = "), 4, "one legend entry per case");
    assert!(texts.iter().any(|t| t == "φ₀ = 0.15, U = 10"));
    let fig1 = rows(&d.join("fig1.csv"));
    let data: Vec<_> = fig1.iter().filter(|r| r[2] == "data").collect();
    assert_eq!(data.len(), 4 * 401);
    assert_eq!(fig1.iter().filter(|r| r[2] == "guide").count(), 2 * 2);
    for case in data.chunks(401) {
        // h(0) = H exactly, and the interface only falls.
        assert_eq!(f(&case[0][3]), 0.0);
        assert!((f(&case[0][4]) - 1.0).abs() < 1e-12, "{:?}", case[0]);
        let h: Vec<f64> = case.iter().map(|r| f(&r[4])).collect();
        assert!(
            h.windows(2).all(|w| w[1] <= w[0] + 1e-9),
            "h rises: {:?}",
            case[0]
        );
        assert!(h[400] < 0.9, "no collapse by the end: {:?}", case[0]);
    }

    // Fig. 2a: profiles every 0.3 t_s to 1.2 t_s, one row per cell; uniform at t = 0, and the
    // mass conserved: the mean of phi/phi0 over the cells stays 1.
    let texts = check_plot(d, "fig2a", (900, 600), &["z / H", "φ / φ₀"]);
    assert_eq!(count(&texts, "t = "), 2, "first and last profile named");
    let fig2a = rows(&d.join("fig2a.csv"));
    assert_eq!(fig2a.len(), 5 * 100);
    for profile in fig2a.chunks(100) {
        let mean = profile.iter().map(|r| f(&r[2])).sum::<f64>() / 100.0;
        assert!(
            (mean - 1.0).abs() < 1e-6,
            "t = {}: mass {mean}",
            profile[0][0]
        );
    }
    assert!(fig2a[..100].iter().all(|r| (f(&r[2]) - 1.0).abs() < 1e-12));

    // Fig. 2b: J/J_g = -1 in the bulk at t = 0 (the exact initial velocity -V_g there).
    let panels = [
        "colloid flux",
        "volume fraction",
        "J_c / (V_g φ₀)",
        "(z − H) / ζ",
    ];
    let texts = check_plot(d, "fig2b", (1400, 600), &panels);
    assert_eq!(
        count(&texts, "t = T_d = "),
        2,
        "the debris time in both legends"
    );
    let flux = rows(&d.join("fig2b_flux.csv"));
    let bulk0 = (flux.iter())
        .find(|r| r[0] == "0" && f(&r[1]) < -10.0)
        .unwrap();
    assert!((f(&bulk0[2]) + 1.0).abs() < 1e-3, "{bulk0:?}");
    assert!(rows(&d.join("fig2b_phi.csv")).len() > 10);

    // Fig. 3: 3 phi0 x 2 U delays. c(U) and the theory column agree with the model's own
    // scales; the delay grows with phi0 at each U and is of the order of the theory.
    let texts = check_plot(d, "fig3", (900, 600), &["φ₀", "T_d / c(U)  [tₛ]"]);
    for t in ["U = 10", "U = 30", "theory, a0 = 5/2"] {
        assert!(texts.iter().any(|x| x == t), "{t}");
    }
    assert_eq!(count(&texts, "best fit, a0 = "), 1);
    let fig3 = rows(&d.join("fig3.csv"));
    assert_eq!(fig3.len(), 6);
    for r in &fig3 {
        let scales = DerivedScales::new(&Model::new(&params(f(&r[0]), f(&r[1]))));
        let (c, td, theory) = (f(&r[2]), f(&r[3]), f(&r[5]));
        assert!((c / scales.c_U - 1.0).abs() < 1e-6, "{r:?}");
        assert!((theory * c / scales.T_d_theory - 1.0).abs() < 1e-6, "{r:?}");
        let ratio = td / scales.T_d_theory;
        assert!((0.2..5.0).contains(&ratio), "T_d / theory = {ratio}: {r:?}");
    }
    for u in ["10", "30"] {
        let td: Vec<f64> = fig3
            .iter()
            .filter(|r| r[1] == u)
            .map(|r| f(&r[3]))
            .collect();
        assert!(td.windows(2).all(|w| w[1] > w[0]), "U = {u}: {td:?}");
    }
    let fit = common::read_json(&d.join("fig3_fit.json"));
    assert_eq!(fit["cases"], 6);
}

#[test]
fn run_and_velocity_plots_are_written_with_their_labels() {
    let (dir, out) = common::temp_out("run");
    let small = [
        "run", "--cells", "64", "--t-end", "0.5", "--solver", "explicit",
    ];
    gelcollapse(&[&small[..], &["--times", "0:0.25:3"]].concat(), &out);
    let texts = check_plot(&out, "interface", (900, 600), &["t / tₛ", "h / H"]);
    for prefix in [
        "h_∞ = φ₀/φ_m = ",
        "h(t): top of φ > φ₀/2",
        "T_d theory a₀(1 − φ₀/φ_m)τ_d = ",
        "T_d measured (top-cell) = ",
    ] {
        assert_eq!(count(&texts, prefix), 1, "{prefix}");
    }
    assert!(texts[0].starts_with("Interface height: φ₀ = 0.25, U = 30, N = 64"));
    let texts = check_plot(&out, "profiles", (900, 600), &["z / H", "φ / φ₀", "t / tₛ"]);
    assert_eq!(
        count(&texts, "t = "),
        0,
        "no legend entry per profile: {texts:?}"
    );
    assert_eq!(count(&texts, "φ_m / φ₀ = 2.8"), 1);
    assert!(texts
        .iter()
        .any(|t| t == "4 profiles, t = 0 to 0.5 tₛ (colour: t)"));

    let out = dir.path().join("velocity");
    gelcollapse(&["velocity", "--cells", "64"], &out);
    let labels = [
        "numerical",
        "exact (eq. v_c_init)",
        "bottom wall (enlarged)",
        "v_c / vₛ",
    ];
    let texts = check_plot(&out, "velocity_t0", (900, 800), &labels);
    assert_eq!(count(&texts, "z / H"), 3, "three panels");
    assert_eq!(
        count(&texts, "Initial colloid velocity: numerical vs exact, max"),
        1
    );
    // The drawn data obey the physics: no flux through the walls, -V_g in the bulk, and the
    // discrete profile within 3% of V_g of the exact one at N = 64.
    let v = rows(&out.join("velocity_t0.csv"));
    let v_g = DerivedScales::new(&Model::new(&params(0.25, 30.0))).V_g;
    assert_eq!(v.len(), 65);
    for wall in [&v[0], &v[64]] {
        assert_eq!((f(&wall[1]), f(&wall[2])), (0.0, 0.0), "{wall:?}");
    }
    assert!((f(&v[32][1]) / -v_g - 1.0).abs() < 1e-6, "{:?}", v[32]);
    let worst = v
        .iter()
        .map(|r| (f(&r[1]) - f(&r[2])).abs())
        .fold(0.0, f64::max);
    assert!(worst < 0.03 * v_g, "max |v_c - v_exact| = {worst}");
}

#[test]
fn odd_data_still_plots_on_log_axes_and_failures_name_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (t_end, times) = (0.3, vec![0.0, 0.3]);
    let params = Params {
        cells: 32,
        ..params(0.25, 30.0)
    };
    let config = gelcollapse::simulation::RunConfig {
        params,
        t_end,
        times,
        ..Default::default()
    };
    let mut record = gelcollapse::simulation::run(&config);
    let n = record.trajectory.interface.len();
    record.trajectory.interface[n / 3].1 = f64::NAN;
    record.trajectory.interface[n / 2].0 = f64::INFINITY;
    record.trajectory.delay_time = Some(f64::NAN);
    record.derived.T_d_theory = 1e9;
    record.trajectory.snapshots[0].phi[3] = f64::NAN;
    let write = |chart: &Chart, stem: &str| {
        let (png, svg) = (d.join(format!("{stem}.png")), d.join(format!("{stem}.svg")));
        render(chart, &png).unwrap();
        assert!(svg.is_file());
        check_plot(d, stem, (chart.width, chart.height), &[])
    };
    let texts = write(&interface_chart(&record, true), "log");
    assert!(texts.iter().any(|t| t == "t / tₛ (log)"));
    assert_eq!(
        count(&texts, "T_d theory a₀(1 − φ₀/φ_m)τ_d = 1e9 tₛ (off scale)"),
        1
    );
    write(&profiles_chart(&record), "profiles");
    write(&velocity_chart(&[f64::NAN], &[f64::NAN], &[1.0]), "v1");
    record.trajectory.interface.clear();
    record.trajectory.snapshots.clear();
    let texts = write(&interface_chart(&record, false), "empty");
    assert!(texts[0].ends_with(" (no data)"), "{texts:?}");
    write(&profiles_chart(&record), "empty2");

    let series = |label: &str, points: Vec<(f64, f64)>, style| {
        Series::new(label, points, gelcollapse::io::chart::palette(1, 3), style)
    };
    let pts: Vec<(f64, f64)> = (0..20)
        .map(|i| (10f64.powf(i as f64 / 4.0), 0.3 + i as f64))
        .collect();
    let nasty = vec![
        (f64::NAN, 1.0),
        (-1.0, 2.0),
        (0.0, 0.0),
        (1e3, f64::INFINITY),
    ];
    let mut chart = Chart {
        title: "T & <title>".into(),
        panels: vec![
            Panel {
                x_label: "dz [H]".into(),
                y_label: "relative error".into(),
                series: vec![
                    series("curve A", pts, LineStyle::SolidWithMarkers),
                    series("nasty", nasty, LineStyle::Dashed),
                    series("", vec![(1.0, 1.0), (1e6, 1e6)], LineStyle::Solid),
                    series("dots", vec![(2.0, 2.0)], LineStyle::Markers),
                ],
                log_x: true,
                log_y: true,
                note: Some("a note".into()),
                ..Panel::default()
            },
            Panel::default(),
        ],
        ..Chart::default()
    };
    let texts = write(&chart, "loglog");
    for t in [
        "T & <title>",
        "dz [H]",
        "curve A",
        "nasty",
        "dots",
        "a note",
        "10³",
        "no data",
    ] {
        assert!(texts.iter().any(|x| x == t), "{t} missing: {texts:?}");
    }
    assert_eq!(texts.len(), texts.iter().filter(|t| !t.is_empty()).count());
    chart.width = 0;
    let err = render(&chart, &d.join("x.png")).unwrap_err();
    assert!(err.to_string().contains("x.png"), "{err}");
    let missing = d.join("missing").join("y.png");
    let err = render(&chart, &missing).unwrap_err();
    assert!(err.to_string().contains("y."), "{err}");
    let left: Vec<_> = fs::read_dir(d)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert!(
        left.iter().all(|n| !n.to_string_lossy().starts_with('.')),
        "temporaries: {left:?}"
    );
}

#[test]
fn profiles_are_coloured_by_time_on_a_colour_bar_and_t_d_names_its_convention() {
    use gelcollapse::physics::{DelayConvention, TransportKind};
    let config = gelcollapse::simulation::RunConfig {
        params: Params {
            cells: 48,
            transport: TransportKind::Weno5,
            delay_convention: DelayConvention::Wall,
            ..params(0.25, 30.0)
        },
        t_end: 1.0,
        times: (0..=40).map(|i| i as f64 / 40.0).collect(),
        ..Default::default()
    };
    let record = gelcollapse::simulation::run(&config);
    assert_eq!(record.trajectory.snapshots.len(), 41);
    // 41 profiles: none in the legend (only phi_m / phi0), their times on the colour bar.
    let chart = profiles_chart(&record);
    let panel = &chart.panels[0];
    let labelled: Vec<&str> = (panel.series.iter())
        .map(|s| s.label.as_str())
        .filter(|l| !l.is_empty())
        .collect();
    assert_eq!(labelled.len(), 1, "{labelled:?}");
    assert!(labelled[0].starts_with("φ_m / φ₀"));
    let bar = panel.colorbar.as_ref().expect("a colour bar");
    assert_eq!((bar.range, bar.label.as_str()), ((0.0, 1.0), "t / tₛ"));
    let curves = &panel.series[..41];
    assert_eq!(
        (curves[0].color, curves[40].color),
        (bar.color(0.0), bar.color(1.0))
    );
    assert_ne!(curves[0].color, curves[40].color);
    // interface.png names the convention of its T_d: WENO5 with --delay-convention wall.
    let chart = interface_chart(&record, false);
    let names: Vec<&str> = chart.panels[0]
        .series
        .iter()
        .map(|s| s.label.as_str())
        .collect();
    assert!(
        names
            .iter()
            .any(|l| l.starts_with("T_d measured (wall) = ")),
        "{names:?}"
    );
    // The global size and resolution flags set the PNG's pixels.
    let (_dir, out) = common::temp_out("v");
    common::gelcollapse()
        .args([
            "--figure-size",
            "6x4",
            "velocity",
            "--cells",
            "64",
            "--dpi",
            "150",
        ])
        .arg("--out")
        .arg(&out)
        .assert()
        .success();
    assert_eq!(png_size(&out.join("velocity_t0.png")), (900, 600));
    common::gelcollapse()
        .args(["velocity", "--dpi", "5000", "--out"])
        .arg(out.join("x"))
        .assert()
        .code(2);
}
