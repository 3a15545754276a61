//! The cost of CVODES forward sensitivities against a plain CVODE run at the same tolerances
//! (the target: <= 1 + 0.5 Ns): median wall time of 5 interleaved runs of each.
//!
//! Usage: cargo run --release --example sensitivity_cost [cells] [t_end] [rtol]
//! (defaults 200 cells, t = 4 t_s, rtol 1e-8; atol 1e-10, upwind, the default case otherwise).
//!
//! Measured 2026-12-17 (2-core shared machine, Ns = 3: phi0, phi_m, ell; target 2.5), wall-time
//! ratio with the ratio of f evaluations (SUNDIALS' difference quotients included) in brackets
//! and the CVODES steps (plain run: 1467 steps at N = 200, 3519 at N = 1000).
//!
//! On Debian's serial vector operations (before `sundials::vector_ops`):
//!
//! | N | corrector | difference quotients | analytic |
//! |---|---|---|---|
//! | 200 | simultaneous | 6.59 (9.30), 2513 steps | 5.11 (1.06), 1657 steps |
//! | 200 | staggered | 6.34 (10.42), 2553 steps | 5.47 (1.68), 1616 steps |
//! | 1000 | simultaneous | 19.4 (34.0), 16204 steps | 8.36 (1.26), 4376 steps |
//! | 1000 | staggered | 17.7 (29.5), 15740 steps | 7.44 (1.47), 4252 steps |
//!
//! On the crate's vector operations, which made the plain run 2.5x faster (N = 1000: 0.27 s
//! against 0.72-0.86 s) and the sensitivity runs 1.6-2x faster (analytic: 3.1-3.8 s against
//! 5.8-6.0 s), so that the ratios to the now faster plain run grew:
//!
//! | N | corrector | difference quotients | analytic |
//! |---|---|---|---|
//! | 200 | simultaneous | 6.06 (9.30) | 6.46 (1.04), 1686 steps |
//! | 200 | staggered | 6.22 (10.42) | 7.09 (1.76), 1720 steps |
//! | 1000 | simultaneous | 23.6 (34.0), 6.46 s | 14.1 (1.31), 3.84 s, 4346 steps |
//! | 1000 | staggered | 19.6 (29.5), 5.13 s | 11.5 (1.56), 3.11 s, 4471 steps |
//!
//! With the linearisation reused while the state is unchanged (the staggered corrector's
//! sensitivity iterations all see the converged state; `SensColumn::linearised_at`) and the
//! compiled band-matrix operations, same day, side by side, analytic right-hand sides:
//!
//! | N | simultaneous | staggered (now the default) |
//! |---|---|---|
//! | 200 | 6.38 (1.04), 1686 steps | 5.85 (1.76), 1720 steps |
//! | 1000 | 13.46 (1.31), 4.72 s, 4346 steps | 9.72 (1.56), 3.51 s, 4471 steps |
//!
//! (plain run 0.026 s at N = 200, 0.36 s at N = 1000 in this session's runs). Re-measured
//! 2026-12-18 (eighth session, same build for upwind), staggered analytic against the plain run:
//! N = 200 6.19x (0.112 s against 0.018 s), N = 1000 6.84x (1.99 s against 0.29 s, 4471 steps
//! against 3519); the ratio moves with the machine's state more than with the code. dh/dp of both
//! within 1.2e-6 (simultaneous) and 1.1e-6 (staggered) relative of the first line's. Tried and not kept: applying the three directions'
//! tangents in one interleaved pass (one load of each band row, three independent Thomas
//! chains; bit for bit the same): N = 1000, 5 interleaved pairs, median 3.36 s either way. The quotients' round-off noise (eps |J|/dz over an
//! increment of one error-weight unit, growing with N) drives their extra steps; the analytic
//! right-hand sides take 1.2-1.3x the plain run's steps. What bounds the ratio: CVODES does its
//! vector arithmetic and one band back-solve per iteration on 1 + Ns vectors, and each analytic
//! right-hand side (one linearisation: a velocity solve, the DAE's band Jacobian and the
//! parameter rows; then one band product, tridiagonal solve and band product per parameter)
//! costs several evaluations of f, which is one tridiagonal solve. perf on the N = 1000 run
//! (crate vector ops): the tangent's products 20%, the band back-solves 20%, the vector
//! operations 29%, the Jacobian and parameter rows 17%. So the ratio cannot reach 1 + 0.5 Ns
//! while f is this cheap relative to the integrator's per-vector work; it is measured, not met.
//! Fused vector operations on Debian's sensitivity vectors (N_VEnableFusedOps_Serial) changed
//! nothing (7.71/8.02/7.99 s against 7.38/8.09/7.92 s).
//!
//! Earlier: forward quotients (CV_FORWARD, N = 200) took more steps for their first-order
//! error: simultaneous 8.50, staggered 8.69, against centred 6.31 and 5.82 in the same run.

use gelcollapse::discretisation::Column;
use gelcollapse::integrators::SolverKind;
use gelcollapse::physics::{Model, Params};
use gelcollapse::sensitivity::{Parameter, SensitivitySolver};
use gelcollapse::simulation::{run, RunConfig, SolverSettings};
use gelcollapse::sundials::{SensMethod, SensRhs};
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
    for (method, rhs) in [
        (SensMethod::Simultaneous, SensRhs::DifferenceQuotients),
        (SensMethod::Simultaneous, SensRhs::Analytic),
        (SensMethod::Staggered, SensRhs::DifferenceQuotients),
        (SensMethod::Staggered, SensRhs::Analytic),
    ] {
        let solver = SensitivitySolver {
            method,
            rhs,
            ..SensitivitySolver::new(rtol, atol)
        };
        let mut dh = Vec::new();
        let (mut plain, mut sens) = (Vec::new(), Vec::new());
        let (mut plain_rhs, mut sens_rhs, mut steps, mut fs) = (0, 0, (0, 0), 0);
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
            fs = r.sens_counters.sens_rhs_evals;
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
            "{method:?}, {rhs:?}, N = {cells}, t = {t_end}, rtol {rtol}: plain {p:.4} s ({} \
             steps, {plain_rhs} f), sensitivities {s:.4} s ({} steps, {sens_rhs} f incl. \
             quotients, {fs} sensitivity rhs); ratio {:.2} (f evaluations {:.2}); target 1 + \
             0.5 Ns = {:.1}; dh/dp against the first line: {}",
            steps.0,
            steps.1,
            s / p,
            sens_rhs as f64 / plain_rhs as f64,
            1.0 + 0.5 * ns as f64,
            deviation.join(", ")
        );
    }
}
