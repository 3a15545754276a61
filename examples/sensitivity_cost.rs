//! The cost of CVODES forward sensitivities against a plain CVODE run at the same tolerances
//! (issue 16 asks for <= 1 + 0.5 Ns): median wall time of 5 interleaved runs of each.
//!
//! Usage: cargo run --release --example sensitivity_cost [cells] [t_end] [rtol]
//! (defaults 200 cells, t = 4 t_s, rtol 1e-8; atol 1e-10, upwind, the default case otherwise).
//!
//! Measured (2-core shared machine, Ns = 3: phi0, phi_m, ell; target 2.5), wall-time ratio with
//! the ratio of f evaluations (SUNDIALS' difference quotients included) in brackets:
//! - N = 200:  simultaneous 6.52 (9.30), staggered 6.99 (10.42); steps 2513 / 2553 against 1467.
//! - N = 1000: simultaneous 23.4 (34.0), staggered 18.0 (29.5); steps 16204 / 15740 against 3519.
//!
//! - Forward quotients (CV_FORWARD, 2026-12-17, N = 200, test profile): one f per sensitivity
//!   instead of two, but their first-order error adds steps: simultaneous 8.50 (7.63), 3697
//!   steps; staggered 8.69 (10.22), 4240 steps; against centred 6.31 and 5.82 in the same run.
//!   dh/dp moved by at most 5e-6 relative. Centred stays the default.
//!
//! Centred quotients cost 2 Ns evaluations of f per corrector iteration, so they cannot reach
//! the target (1 + 2 Ns = 7 at equal steps), and their round-off noise (eps |J|/dz over an
//! increment of one error-weight unit, growing with N) adds steps. Analytic sensitivity
//! right-hand sides (one more tridiagonal solve per parameter) are the way to the target.

use gelcollapse::discretisation::Column;
use gelcollapse::integrators::SolverKind;
use gelcollapse::physics::{Model, Params};
use gelcollapse::sensitivity::{Parameter, SensitivitySolver};
use gelcollapse::simulation::{run, RunConfig, SolverSettings};
use gelcollapse::sundials::SensMethod;
use std::time::Instant;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let arg = |i: usize, d: &str| args.get(i).cloned().unwrap_or_else(|| d.to_string());
    let cells: usize = arg(1, "200").parse().expect("cells");
    let t_end: f64 = arg(2, "4").parse().expect("t_end");
    let rtol: f64 = arg(3, "1e-8").parse().expect("rtol");
    let atol = 1e-10;
    let params = Params {
        cells,
        ..Params::default()
    };
    let times: Vec<f64> = (1..=40).map(|i| t_end * i as f64 / 40.0).collect();
    let config = RunConfig {
        params: params.clone(),
        t_end,
        times: times.clone(),
        solver: SolverSettings {
            kind: SolverKind::Cvode,
            rtol,
            atol,
            ..SolverSettings::default()
        },
    };
    let column = Column::with_transport(Model::new(&params), cells, params.transport_scheme());
    let ns = Parameter::ALL.len();
    // dh/dp of the first variant (centred quotients), against which the others are compared.
    let mut reference: Option<Vec<Vec<f64>>> = None;
    for (method, forward_dq) in [
        (SensMethod::Simultaneous, false),
        (SensMethod::Simultaneous, true),
        (SensMethod::Staggered, false),
        (SensMethod::Staggered, true),
    ] {
        let solver = SensitivitySolver {
            method,
            forward_dq,
            ..SensitivitySolver::new(rtol, atol)
        };
        let mut dh = Vec::new();
        let (mut plain, mut sens) = (Vec::new(), Vec::new());
        let (mut plain_rhs, mut sens_rhs, mut steps) = (0, 0, (0, 0));
        for _ in 0..5 {
            let t0 = Instant::now();
            let record = run(&config);
            plain.push(t0.elapsed().as_secs_f64());
            assert!(record.failure.is_none());
            plain_rhs = record.stats.rhs_evals;
            steps.0 = record.stats.steps;
            let r = solver
                .run(&column, &Parameter::ALL, &times)
                .expect("sensitivity run");
            sens.push(r.wall.as_secs_f64());
            dh = r.outputs.iter().map(|o| o.dh.clone()).collect();
            sens_rhs = r.counters.fn_evals + r.sens_counters.rhs_evals_for_sens;
            steps.1 = r.counters.steps;
        }
        let (p, s) = (median(plain), median(sens));
        let reference = reference.get_or_insert_with(|| dh.clone());
        // Largest |dh/dp - reference| over the output times, relative to the largest |reference|,
        // per parameter.
        let deviation: Vec<String> = (0..ns)
            .map(|j| {
                let scale = reference.iter().map(|d| d[j].abs()).fold(0.0, f64::max);
                let worst = dh
                    .iter()
                    .zip(reference.iter())
                    .map(|(a, b)| (a[j] - b[j]).abs())
                    .fold(0.0, f64::max);
                format!("{:.1e}", worst / scale)
            })
            .collect();
        println!(
            "{method:?}, {} quotients, N = {cells}, t = {t_end}, rtol {rtol}: plain {p:.4} s ({} \
             steps, {plain_rhs} f), sensitivities {s:.4} s ({} steps, {sens_rhs} f incl. \
             quotients); ratio {:.2} (f evaluations {:.2}); target 1 + 0.5 Ns = {:.1}; dh/dp \
             against the first line: {}",
            if forward_dq { "forward" } else { "centred" },
            steps.0,
            steps.1,
            s / p,
            sens_rhs as f64 / plain_rhs as f64,
            1.0 + 0.5 * ns as f64,
            deviation.join(", ")
        );
    }
}
