//! Coverage of the fit's error bars (outside CI): synthetic h(t) of the default case
//! plus Gaussian noise sigma = 1e-3 H at 40 times from 0.1 to 4 t_s, fitted for phi0, phi_m and
//! ell from a perturbed start, for seeds 1..=SEEDS; counts how often truth lies within
//! 2 reported standard errors (nominal 95.4% for a linear model; with 37 degrees of freedom and
//! the residual-variance scaling, Student's t gives 94.7%).
//!
//! Usage: cargo run --release --example fit_coverage [cells] [seeds]   (defaults 100, 20)

use gelcollapse::fitting::{self, FitSettings};

mod common;
use common::{Study, FREE};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let cells: usize = args.get(1).map_or(100, |a| a.parse().expect("cells"));
    let seeds: u64 = args.get(2).map_or(20, |a| a.parse().expect("seeds"));
    let study = Study::new(cells);
    let start = study.start();
    let mut covered = [0usize; 3];
    let mut all = 0usize;
    let mut wall = Vec::new();
    let mut iterations = Vec::new();
    for seed in 1..=seeds {
        let data = study.measurements(seed);
        let r = fitting::fit(&start, &FREE, &data, &FitSettings::default()).expect("fit");
        let z: Vec<f64> = FREE
            .iter()
            .enumerate()
            .map(|(j, q)| (r.values[j] - q.value(&study.truth)) / r.standard_errors[j].unwrap())
            .collect();
        for j in 0..3 {
            covered[j] += (z[j].abs() <= 2.0) as usize;
        }
        all += z.iter().all(|z| z.abs() <= 2.0) as usize;
        wall.push(r.wall.as_secs_f64());
        iterations.push(r.iterations);
        println!(
            "seed {seed:2}: z = {:+.2} {:+.2} {:+.2}, chi2/dof {:.3}, {} iterations, {} runs, {:.2} s, {}",
            z[0], z[1], z[2], r.chi2_per_dof(), r.iterations, r.evaluations,
            r.wall.as_secs_f64(), r.termination
        );
    }
    let n = seeds as f64;
    println!(
        "coverage of +-2 se over {seeds} seeds (N = {cells}): phi0 {}/{seeds}, phi_m {}/{seeds}, \
         ell {}/{seeds} ({:.1}% of {} intervals); all three at once {}/{seeds}",
        covered[0],
        covered[1],
        covered[2],
        100.0 * covered.iter().sum::<usize>() as f64 / (3.0 * n),
        3 * seeds,
        all
    );
    wall.sort_by(f64::total_cmp);
    iterations.sort();
    println!(
        "fit wall time median {:.2} s (min {:.2}, max {:.2}); iterations median {}",
        wall[wall.len() / 2],
        wall[0],
        wall[wall.len() - 1],
        iterations[iterations.len() / 2]
    );
}
