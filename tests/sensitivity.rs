//! CVODES forward sensitivities of the interface height against central finite
//! differences of full CVODE runs, and the mass check of the phi0 sensitivity.

use gelcollapse::discretisation::{Column, Limiter, TransportKind};
use gelcollapse::integrators::SolverKind;
use gelcollapse::observables::interface_height;
use gelcollapse::physics::{Model, Params};
use gelcollapse::sensitivity::{Identifiability, Parameter, SensitivityRun, SensitivitySolver};
use gelcollapse::simulation::{run, RunConfig, SolverSettings};
use gelcollapse::sundials::{SensMethod, SensRhs};

const CELLS: usize = 120;
const TIMES: [f64; 3] = [0.5, 1.0, 2.0];
/// Tolerance of the full runs that the finite differences are made of.
const RTOL: f64 = 1e-10;
/// Tolerance of the sensitivity runs (SUNDIALS' difference quotients are noise-limited below
/// about 1e-8: `SensitivitySolver::SCALED_ATOL`).
const SENS_RTOL: f64 = 1e-8;
const ATOL: f64 = 1e-12;
/// Relative step of the central differences (of phi0, phi_m and l_R, so of ell). Their
/// truncation error is quadratic in it: measured worst relative difference (upwind) 1.4e-3 at
/// 1e-3, 1.4e-5 at 1e-4 (dominated by phi0 and phi_m at t = 2).
const DELTA: f64 = 1e-4;
/// Absolute tolerance of the scaled sensitivities p dphi/dp.
const SCALED_ATOL: f64 = 1e-8;
/// Bound on |mean(dphi/dphi0) - 1| and |mean(dphi/dp)| for p = phi_m, ell.
const MASS_TOL: f64 = 1e-8;

fn case(transport: TransportKind) -> Params {
    case_with(transport, Limiter::VanLeer)
}

fn case_with(transport: TransportKind, limiter: Limiter) -> Params {
    Params {
        cells: CELLS,
        transport,
        limiter,
        ..Params::default()
    }
}

/// h at `TIMES` from a full CVODE run of `params` at rtol 1e-10 (the program's `run` path).
fn full_run_heights(params: &Params) -> Vec<f64> {
    let config = RunConfig {
        params: params.clone(),
        t_end: *TIMES.last().unwrap(),
        times: TIMES.to_vec(),
        solver: SolverSettings {
            kind: SolverKind::Cvode,
            rtol: RTOL,
            atol: ATOL,
            ..SolverSettings::default()
        },
    };
    let record = run(&config);
    assert!(record.failure.is_none(), "{:?}", record.failure);
    let grid = Column::new(Model::new(params), params.cells).grid;
    TIMES
        .iter()
        .map(|&t| {
            let s = record
                .trajectory
                .snapshots
                .iter()
                .find(|s| s.t == t)
                .unwrap_or_else(|| panic!("no snapshot at t = {t}"));
            interface_height(&grid, &s.phi, params.phi0)
        })
        .collect()
}

/// `params` with parameter `q` scaled by `factor` (ell through l_R, to which it is proportional).
fn scaled(params: &Params, q: Parameter, factor: f64) -> Params {
    let mut p = params.clone();
    match q {
        Parameter::Phi0 => p.phi0 *= factor,
        Parameter::PhiM => p.phi_m *= factor,
        Parameter::Ell => p.l_r *= factor,
    }
    p
}

fn sensitivities(params: &Params, method: SensMethod, rhs: SensRhs) -> SensitivityRun {
    let model = Model::new(params);
    let column = Column::with_transport(model, params.cells, params.transport_scheme());
    let solver = SensitivitySolver {
        method,
        rhs,
        scaled_atol: Some(SCALED_ATOL),
        ..SensitivitySolver::new(SENS_RTOL, ATOL)
    };
    solver
        .run(&column, &Parameter::ALL, &TIMES)
        .expect("the sensitivity run succeeds")
}

/// dh/dp of the sensitivity run against central differences of full runs, at every time and for
/// every parameter: the worst |dh/dp - FD| relative to that parameter's largest |FD| over the
/// times must stay within `tol`. (Scaled by the largest value, not pointwise: dh/dell passes
/// through zero near t = 0.5, where a pointwise relative difference means nothing.)
fn check_against_finite_differences(params: &Params, rhs: SensRhs, tol: f64) {
    let params = params.clone();
    let transport = (params.transport, params.limiter, rhs);
    let sens = sensitivities(&params, SensMethod::Simultaneous, rhs);
    let h0 = full_run_heights(&params);
    let mut worst: f64 = 0.0;
    for (j, &q) in Parameter::ALL.iter().enumerate() {
        let p = sens.values[j];
        let up = full_run_heights(&scaled(&params, q, 1.0 + DELTA));
        let down = full_run_heights(&scaled(&params, q, 1.0 - DELTA));
        let fd_of = |i: usize| (up[i] - down[i]) / (2.0 * DELTA * p);
        let scale = (0..TIMES.len()).map(|i| fd_of(i).abs()).fold(0.0, f64::max);
        for (i, &t) in TIMES.iter().enumerate() {
            let fd = fd_of(i);
            let s = sens.outputs[i].dh[j];
            let rel = (s - fd).abs() / scale;
            eprintln!(
                "{transport:?} t = {t}: h = {:.6} (full run {:.6}), d h/d {} = {s:.9e}, central FD \
                 {fd:.9e}, difference {rel:.2e} of the largest |FD|",
                sens.outputs[i].h,
                h0[i],
                q.name()
            );
            assert!(
                (sens.outputs[i].h - h0[i]).abs() < 1e-7,
                "h of the sensitivity run {} against {}",
                sens.outputs[i].h,
                h0[i]
            );
            assert!(h0[i] < 1.0, "t = {t} is after the delay");
            worst = worst.max(rel);
        }
    }
    eprintln!(
        "{transport:?}: worst relative difference {worst:.2e}; counters {:?}; sens {:?}",
        sens.counters, sens.sens_counters
    );
    assert!(
        worst <= tol,
        "worst relative difference {worst:e} > {tol:e}"
    );
    let summary = Identifiability::of(&sens);
    eprintln!("{transport:?}: {summary:?}");
    let s = &summary.singular_values;
    assert!(s.len() == 3 && s[0] >= s[1] && s[1] >= s[2] && s[2] > 0.0);
}

/// Upwind, analytic right-hand sides (the default) and SUNDIALS' difference quotients: worst
/// 1.4e-5 (phi0 at t = 2), the central differences' own truncation error.
#[test]
fn interface_sensitivities_match_central_differences_of_full_runs_upwind() {
    for rhs in [SensRhs::Analytic, SensRhs::DifferenceQuotients] {
        check_against_finite_differences(&case(TransportKind::Upwind), rhs, 1e-4);
    }
}

/// MUSCL: the limiters are not differentiable everywhere (van Leer where a slope ratio changes
/// sign, minmod where the slopes are equal in size; van Albada is smooth where both slopes are
/// nonzero), so f(phi; p) is only piecewise smooth and SUNDIALS' difference quotients straddle
/// kinks. Measured (N = 120, rtol 1e-8), the worst difference relative to each parameter's
/// largest |FD|: van Leer 3.0e-4 (ell at t = 0.5, where dh/dell = -1.0e-3 crosses zero: 1.6e-2
/// pointwise), van Albada 4.5e-4 (ell at t = 1), minmod 7.8e-5; phi0 and phi_m within 5.5e-5 in
/// all three. The analytic right-hand sides give the same (3.06e-4 van Leer, 4.49e-4 van
/// Albada), so this is the full runs' non-smoothness in p, not the quotients' error. MUSCL costs 7-13x upwind's steps here (10067 van Leer, 9177 van Albada, 16394
/// minmod, against 1267) with 1300-3200 error-test failures.
#[test]
fn interface_sensitivities_match_central_differences_of_full_runs_muscl() {
    for limiter in [Limiter::VanLeer, Limiter::VanAlbada] {
        let case = case_with(TransportKind::Muscl, limiter);
        check_against_finite_differences(&case, SensRhs::DifferenceQuotients, 1e-3);
        check_against_finite_differences(&case, SensRhs::Analytic, 1e-3);
    }
}

/// WENO5's nonlinear weights are smooth, but the face values are clipped to [0, 2 phi_upwind]
/// and a cell below the carrying floor passes nothing, so f is piecewise smooth as for MUSCL.
/// Both right-hand sides are checked: the analytic tangent (the default) and SUNDIALS' centred
/// difference quotients. Measured (N = 120, rtol 1e-8): worst 6.8e-5 relative to each
/// parameter's largest |FD| for the quotients (5015 steps, 72 error-test failures), within the
/// 1e-4 asserted here.
#[test]
fn interface_sensitivities_match_central_differences_of_full_runs_weno5() {
    let case = case(TransportKind::Weno5);
    let column = Column::with_transport(Model::new(&case), case.cells, case.transport_scheme());
    let chosen = SensitivitySolver::new(SENS_RTOL, ATOL).for_transport(column.transport());
    assert_eq!(chosen.rhs, SensRhs::Analytic);
    check_against_finite_differences(&case, SensRhs::Analytic, 1e-4);
    check_against_finite_differences(&case, SensRhs::DifferenceQuotients, 1e-4);
}

/// The fluxes conserve sum(phi) for every state, so d(mean phi)/dphi0 = 1 for all time (the
/// initial sensitivity is 1 everywhere), and the mass does not depend on phi_m or ell.
///
/// Not to round-off: each sensitivity right-hand side is a difference quotient of f, whose cells
/// sum to zero only to round-off, eps |J|/dz, and the quotient divides that by its increment
/// (about one error-weight unit), so the mean drifts by about 1e-10 per t_s at rtol 1e-8
/// (measured at t = 2, N = 120: -2.2e-10 simultaneous, -3.1e-10 staggered).
#[test]
fn the_phi0_sensitivity_of_the_mass_stays_one() {
    for method in [SensMethod::Simultaneous, SensMethod::Staggered] {
        let run = sensitivities(
            &case(TransportKind::Upwind),
            method,
            SensRhs::DifferenceQuotients,
        );
        for out in &run.outputs {
            eprintln!(
                "{method:?} t = {}: mean dphi/dphi0 - 1 = {:.3e}, mean dphi/dphi_m = {:.3e}, mean \
                 dphi/dell = {:.3e}",
                out.t,
                out.mean_dphi[0] - 1.0,
                out.mean_dphi[1],
                out.mean_dphi[2]
            );
            assert!(
                (out.mean_dphi[0] - 1.0).abs() < MASS_TOL,
                "{}",
                out.mean_dphi[0]
            );
            assert!(out.mean_dphi[1].abs() < MASS_TOL);
            assert!(out.mean_dphi[2].abs() < MASS_TOL);
        }
    }
}

/// With the analytic right-hand sides each sensitivity's rate is a difference of face-flux
/// tangents (the flux rows of the DAE Jacobian), so its cells sum to zero up to the rounding of
/// one band product, not of a quotient divided by its increment: the mean stays at 1 (phi0) and
/// 0 (phi_m, ell) far below the difference quotients' 1e-10 drift.
#[test]
fn the_phi0_sensitivity_of_the_mass_stays_one_with_analytic_right_hand_sides() {
    let run = sensitivities(
        &case(TransportKind::Upwind),
        SensMethod::Simultaneous,
        SensRhs::Analytic,
    );
    for out in &run.outputs {
        let drift = [out.mean_dphi[0] - 1.0, out.mean_dphi[1], out.mean_dphi[2]];
        eprintln!("t = {}: mass drift of the sensitivities {drift:?}", out.t);
        assert!(drift.iter().all(|d| d.abs() < 1e-13), "{drift:?}");
    }
}

/// The staggered and the simultaneous corrector agree to the tolerances.
#[test]
fn staggered_and_simultaneous_correctors_agree() {
    let params = case(TransportKind::Upwind);
    let a = sensitivities(&params, SensMethod::Simultaneous, SensRhs::Analytic);
    let b = sensitivities(&params, SensMethod::Staggered, SensRhs::Analytic);
    for (x, y) in a.outputs.iter().zip(&b.outputs) {
        for (p, q) in x.dh.iter().zip(&y.dh) {
            assert!((p - q).abs() <= 1e-6 * p.abs().max(q.abs()), "{p} vs {q}");
        }
    }
}

/// The program links SUNDIALS' sensitivity-capable integrators only: CVODES (and IDAS), never
/// CVODE or IDA beside them (SUNDIALS forbids linking both).
#[test]
#[cfg(target_os = "linux")]
fn links_cvodes_and_idas_never_cvode_or_ida() {
    // Make sure the SUNDIALS libraries are in use in this process.
    let _ = sensitivities(
        &Params {
            cells: 32,
            ..case(TransportKind::Upwind)
        },
        SensMethod::Simultaneous,
        SensRhs::Analytic,
    );
    let maps = std::fs::read_to_string("/proc/self/maps").expect("/proc/self/maps");
    let libs: std::collections::BTreeSet<&str> = maps
        .split_whitespace()
        .filter_map(|w| w.rsplit('/').next())
        .filter(|w| w.starts_with("libsundials_"))
        .collect();
    eprintln!("{libs:?}");
    assert!(libs.iter().any(|l| l.starts_with("libsundials_cvodes.so")));
    assert!(!libs.iter().any(|l| l.starts_with("libsundials_cvode.so")));
    assert!(!libs.iter().any(|l| l.starts_with("libsundials_ida.so")));
}
