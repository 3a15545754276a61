//! `gelcollapse figures` writes every figure with the CSV of exactly what it draws.

use assert_cmd::Command;
use std::fs;

fn rows(path: &std::path::Path) -> Vec<Vec<String>> {
    fs::read_to_string(path)
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect()
}

#[test]
fn figures_command_writes_every_file_with_the_data_of_its_plot() {
    let dir = tempfile::tempdir().unwrap();
    Command::cargo_bin("gelcollapse")
        .unwrap()
        .args([
            "figures", "--quick", "--cells", "100", "--solver", "explicit", "--out",
        ])
        .arg(dir.path())
        .assert()
        .success();
    let d = dir.path();
    for stem in ["fig1", "fig2a", "fig2b", "fig3"] {
        for ext in ["png", "svg"] {
            let p = d.join(format!("{stem}.{ext}"));
            assert!(
                fs::metadata(&p).map(|m| m.len() > 1000).unwrap_or(false),
                "{} missing or empty",
                p.display()
            );
        }
    }
    // Fig. 1: 2 phi0 x 2 U cases of 401 samples, plus one two-point guide per phi0.
    let fig1 = rows(&d.join("fig1.csv"));
    assert_eq!(fig1.iter().filter(|r| r[2] == "data").count(), 4 * 401);
    assert_eq!(fig1.iter().filter(|r| r[2] == "guide").count(), 2 * 2);
    assert!(fig1
        .iter()
        .all(|r| r[4].parse::<f64>().unwrap() <= 1.0 + 1e-12));
    let svg = fs::read_to_string(d.join("fig1.svg")).unwrap();
    assert!(
        svg.contains("phi0 = 0.15, U = 10"),
        "the legend names the cases"
    );
    // Fig. 2a: profiles every 0.3 t_s to 1.2 t_s, one row per cell.
    let fig2a = rows(&d.join("fig2a.csv"));
    assert_eq!(fig2a.len(), 5 * 100);
    // Fig. 2b: the early times near the top, J/J_g of -1 in the bulk at t = 0.
    let flux = rows(&d.join("fig2b_flux.csv"));
    let bulk0 = flux
        .iter()
        .find(|r| r[0] == "0" && r[1].parse::<f64>().unwrap() < -10.0)
        .unwrap();
    assert!(
        (bulk0[2].parse::<f64>().unwrap() + 1.0).abs() < 1e-3,
        "{bulk0:?}"
    );
    assert!(rows(&d.join("fig2b_phi.csv")).len() > 10);
    // Fig. 3: 3 phi0 x 2 U delays, the scaled column is T_d / c(U), and the fit file agrees.
    let fig3 = rows(&d.join("fig3.csv"));
    assert_eq!(fig3.len(), 6);
    for r in &fig3 {
        let (c, td, scaled): (f64, f64, f64) = (
            r[2].parse().unwrap(),
            r[3].parse().unwrap(),
            r[4].parse().unwrap(),
        );
        assert!((td / c - scaled).abs() < 1e-6 * scaled);
    }
    let fit: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(d.join("fig3_fit.json")).unwrap()).unwrap();
    assert_eq!(fit["cases"], 6);
    let mean: f64 = fig3
        .iter()
        .map(|r| r[6].parse::<f64>().unwrap() / r[5].parse::<f64>().unwrap())
        .sum::<f64>()
        / 6.0;
    assert!(
        (mean * 2.5 - fit["a0"].as_f64().unwrap()).abs() < 1e-6,
        "fit line = a0/2.5 x theory line"
    );
}
