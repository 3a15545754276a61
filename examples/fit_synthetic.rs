//! The worked example of `gelcollapse fit` (docs/fitting.md): synthetic h(t) of the default case
//! (phi0 = 0.25, phi_m = 0.7, U = 30) from a plain CVODE run at rtol 1e-9, plus seeded Gaussian
//! noise sigma = 1e-3 H at 40 times from 0.1 to 4 t_s, fitted back for phi0, phi_m and ell from
//! a start 8%, 3% and 15% off. Writes fit.json, fit.csv and fit.png/.svg into the folder given
//! (default results/fit-example) and prints truth against fit +- standard error.
//!
//! Usage: cargo run --release --example fit_synthetic [cells] [seed] [out]
//! (defaults 200 cells, seed 1). The plot in docs/fitting.png is this example's fit.png.

use gelcollapse::fitting::output::{self, DataSource};
use gelcollapse::fitting::{self, DataUnits, FitSettings};
use std::path::PathBuf;

mod common;
use common::{Study, FREE, SIGMA};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let cells: usize = args.get(1).map_or(200, |a| a.parse().expect("cells"));
    let seed: u64 = args.get(2).map_or(1, |a| a.parse().expect("seed"));
    let out = PathBuf::from(args.get(3).map_or("results/fit-example", String::as_str));
    let study = Study::new(cells);
    let data = study.measurements(seed);
    let start = study.start();
    let settings = FitSettings::default();
    let result = fitting::fit(&start, &FREE, &data, &settings).expect("fit");
    std::fs::create_dir_all(&out).expect("output folder");
    let source = DataSource {
        file: format!("synthetic: default case, N = {cells}, sigma = {SIGMA} H, seed {seed}"),
        units: DataUnits::Natural,
    };
    let grid = fitting::grid_error::grid_error(&result, &data, &settings, None).expect("grid");
    output::write(&result, &data, &source, &settings, grid.as_ref(), &out).expect("outputs");
    if let Some(g) = &grid {
        println!(
            "grid error of the model: GCI of h up to {:.2e} H on {:?} cells, {:.2} sigma",
            g.max_bar, g.cells, g.ratio
        );
    }
    println!(
        "N = {cells}, seed {seed}: {} iterations, {} model runs, {:.2} s, {}; chi2/dof = {:.3}",
        result.iterations,
        result.evaluations,
        result.wall.as_secs_f64(),
        result.termination,
        result.chi2_per_dof()
    );
    for (j, q) in FREE.iter().enumerate() {
        let t = q.value(&study.truth);
        let se = result.standard_errors[j].expect("determined");
        println!(
            "  {:6} truth {t:.5e}  start {:.5e}  fit {:.5e} +- {se:.2e} ({:.2}%), off by {:+.2} se",
            q.name(),
            result.start_values[j],
            result.values[j],
            100.0 * se / t,
            (result.values[j] - t) / se
        );
    }
    println!(
        "  condition number {:.3e}, weakest combination {}",
        result.condition_number,
        result.weakest_combination()
    );
    if let Some(c) = &result.correlation {
        println!("  correlation {c:.3?}");
    }
    for w in &result.warnings {
        println!("  warning: {w}");
    }
    println!("outputs in {}", out.display());
}
