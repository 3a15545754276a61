//! Grid convergence of the interface on the default case (docs/transport.md): with
//! MUSCL (van Leer) h(1) and h(2) converge monotonically from N = 1000 to 4000 and the
//! differences of h(1) shrink (0.000594, then 0.000310); with upwind they do not shrink at all
//! (0.000368, then 0.000371), the paper scheme's order ~0.

use gelcollapse::discretisation::{Limiter, TransportKind};
use gelcollapse::integrators::SolverKind;
use gelcollapse::physics::Params;
use gelcollapse::simulation::{run, RunConfig, SolverSettings};

/// h(1), h(2) [H] of the default case on `cells` cells (CVODE, rtol 1e-8: time error ~1e-8).
fn heights(cells: usize, transport: TransportKind) -> [f64; 2] {
    let config = RunConfig {
        params: Params {
            cells,
            transport,
            limiter: Limiter::VanLeer,
            ..Params::default()
        },
        t_end: 2.0,
        times: vec![1.0, 2.0],
        solver: SolverSettings {
            kind: SolverKind::Cvode,
            rtol: 1e-8,
            ..SolverSettings::default()
        },
    };
    let r = run(&config);
    assert!(r.failure.is_none(), "{:?}", r.failure);
    let h = |t: f64| {
        r.trajectory
            .interface
            .iter()
            .find(|p| p.0 == t)
            .expect("a step lands on every output time")
            .1
    };
    [h(1.0), h(2.0)]
}

#[test]
fn muscl_interface_converges_monotonically_where_upwind_stalls() {
    let grids = [1000, 2000, 4000];
    let muscl: Vec<[f64; 2]> = grids
        .iter()
        .map(|&n| heights(n, TransportKind::Muscl))
        .collect();
    let upwind: Vec<[f64; 2]> = grids
        .iter()
        .map(|&n| heights(n, TransportKind::Upwind))
        .collect();
    eprintln!("muscl {muscl:?}\nupwind {upwind:?}");
    #[allow(clippy::needless_range_loop)] // j indexes the inner arrays of three rows
    for j in 0..2 {
        let d1 = muscl[1][j] - muscl[0][j];
        let d2 = muscl[2][j] - muscl[1][j];
        assert!(d1 * d2 > 0.0, "h({}) not monotone: {d1:e}, {d2:e}", j + 1);
    }
    let ratio = |h: &[[f64; 2]]| (h[1][0] - h[0][0]) / (h[2][0] - h[1][0]);
    // Observed order log2(ratio): MUSCL 0.9 here (2.15 on N = 2000-8000), upwind ~0.
    assert!(ratio(&muscl) > 1.6, "MUSCL h(1) ratio {}", ratio(&muscl));
    assert!(ratio(&upwind) < 1.2, "upwind h(1) ratio {}", ratio(&upwind));
    // Both approach the MUSCL extrapolation 0.80189 (N = 2000-8000) from below; MUSCL is
    // already 2.5x closer at N = 1000.
    let target = 0.80189;
    assert!((target - muscl[0][0]) * 2.0 < target - upwind[0][0]);
}

/// One run of the default case on 400 cells to t = 1 with `transport` (van Leer for MUSCL) and
/// `solver`.
fn run_400(transport: TransportKind, solver: SolverSettings) -> gelcollapse::simulation::RunRecord {
    run(&RunConfig {
        params: Params {
            cells: 400,
            transport,
            limiter: Limiter::VanLeer,
            ..Params::default()
        },
        t_end: 1.0,
        times: vec![0.5, 1.0],
        solver,
    })
}

#[test]
fn explicit_ssp_rk2_agrees_with_cvode_and_a_fixed_step_too_large_fails() {
    for transport in [TransportKind::Muscl, TransportKind::Weno5] {
        explicit_agrees_with_cvode(transport);
    }
    // A fixed step well above the CFL step is the user's choice: it fails, not shortened.
    let fixed = run_400(
        TransportKind::Muscl,
        SolverSettings {
            kind: SolverKind::Explicit,
            dt: Some(1e-2),
            ..SolverSettings::default()
        },
    );
    let f = fixed
        .failure
        .expect("a 1e-2 t_s step on 400 cells leaves [0, phi_m)");
    assert!(f.to_string().contains("dt = 0.01"), "{f}");
}

fn explicit_agrees_with_cvode(transport: TransportKind) {
    let cvode = run_400(
        transport,
        SolverSettings {
            kind: SolverKind::Cvode,
            rtol: 1e-9,
            ..SolverSettings::default()
        },
    );
    let explicit = run_400(
        transport,
        SolverSettings {
            kind: SolverKind::Explicit,
            cfl: 0.5,
            ..SolverSettings::default()
        },
    );
    assert!(cvode.failure.is_none() && explicit.failure.is_none());
    // Same semi-discrete system: the difference is the explicit scheme's time error.
    for (a, b) in cvode
        .trajectory
        .snapshots
        .iter()
        .zip(&explicit.trajectory.snapshots)
    {
        let l1: f64 = a
            .phi
            .iter()
            .zip(&b.phi)
            .map(|(x, y)| (x - y).abs())
            .sum::<f64>()
            / 400.0;
        eprintln!("{transport:?} t = {}: L1 {l1:e}", a.t);
        assert!(l1 < 2e-5, "{transport:?} t = {}: L1 {l1:e}", a.t);
    }
    let dh = (cvode.trajectory.h_last() - explicit.trajectory.h_last()).abs();
    eprintln!("{transport:?}: |dh(1)| {dh:e}");
    assert!(dh < 1e-5, "{transport:?} h(1): {dh:e}"); // measured 2.8e-6 (MUSCL)
    let (td_c, td_e) = (
        cvode.trajectory.delay_time.unwrap(),
        explicit.trajectory.delay_time.unwrap(),
    );
    eprintln!("{transport:?}: T_d {td_c} vs {td_e}");
    assert!((td_c - td_e).abs() < 1e-4, "T_d {td_c} vs {td_e}"); // measured 5.2e-5 (MUSCL)
    assert!(explicit.trajectory.phi_range.0 >= 0.0, "explicit phi < 0");
    assert!(explicit.mass_error < 1e-13 && cvode.mass_error < 1e-13);
}

#[test]
fn weno5_at_n_1000_is_closer_to_the_continuum_than_muscl() {
    // The five-grid Richardson extrapolation of docs/transport.md (van Leer, N = 1000-16000).
    let continuum = [0.801874, 0.603792];
    let (weno, muscl) = (
        heights(1000, TransportKind::Weno5),
        heights(1000, TransportKind::Muscl),
    );
    for j in 0..2 {
        let (ew, em) = (
            (weno[j] - continuum[j]).abs(),
            (muscl[j] - continuum[j]).abs(),
        );
        eprintln!("h({}): weno5 error {ew:.2e}, muscl {em:.2e}", j + 1);
        // Measured: 4.2e-4 against 9.8e-4 at t = 1, 9.7e-4 against 1.62e-3 at t = 2.
        assert!(ew * 1.4 < em, "h({}): weno5 {ew:e}, muscl {em:e}", j + 1);
    }
}

/// IDA (the interleaved DAE with the analytic WENO5 Jacobian) and CVODE (the reduced ODE with
/// difference quotients) integrate the same semi-discrete WENO5 system: at tight tolerances their
/// profiles and interfaces agree to the time error. Measured (N = 400, rtol 1e-9, atol 1e-12):
/// at t = 1 phi within 5.3e-9 and h within 3.3e-11 (3.1e-8 in phi over every output to t = 4).
#[test]
fn ida_and_cvode_agree_on_weno5_at_tight_tolerance() {
    let tight = |kind| SolverSettings {
        kind,
        rtol: 1e-9,
        atol: 1e-12,
        ..SolverSettings::default()
    };
    let ida = run_400(TransportKind::Weno5, tight(SolverKind::Ida));
    let cvode = run_400(TransportKind::Weno5, tight(SolverKind::Cvode));
    assert!(ida.failure.is_none() && cvode.failure.is_none());
    let worst = ida
        .final_phi
        .iter()
        .zip(&cvode.final_phi)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    let h = |r: &gelcollapse::simulation::RunRecord, t: f64| {
        r.trajectory
            .interface
            .iter()
            .find(|p| p.0 == t)
            .expect("output time")
            .1
    };
    let dh = (h(&ida, 1.0) - h(&cvode, 1.0)).abs();
    eprintln!("WENO5 IDA against CVODE at t = 1: phi {worst:.2e}, h {dh:.2e}");
    assert!(worst < 1e-6 && dh < 1e-6, "phi {worst:e}, h {dh:e}");
    assert!(ida.mass_error < 1e-13, "IDA mass error {}", ida.mass_error);
}

/// WENO5 in a long compaction on a coarse grid: before bed maxima carried their own value
/// (`transport::is_bed_maximum`), the top cell of the bed was driven to phi_m - 3.9e-6 and IDA
/// and CVODE stalled at t = 78.3 t_s (1.2 million steps). Measured with the rule: CVODE 8146
/// and IDA 8592 steps to t = 100 t_s, max phi 0.69682; since empty cells carry themselves too
/// (`transport::WENO5_EMPTY`) CVODE 5522 and IDA 7445 (212 and 158 Newton failures, against
/// 1880 and 1869 with negative cells only, where IDA took 14314 steps after the tenth session's
/// changes). The step budget makes a relapse fail in seconds, not hang.
#[test]
fn weno5_compacts_a_coarse_bed_to_100_t_s_without_reaching_phi_m() {
    for kind in [SolverKind::Cvode, SolverKind::Ida] {
        let r = run(&RunConfig {
            params: Params {
                cells: 400,
                transport: TransportKind::Weno5,
                ..Params::default()
            },
            t_end: 100.0,
            times: vec![50.0, 100.0],
            solver: SolverSettings {
                kind,
                max_steps: 60_000,
                ..SolverSettings::default()
            },
        });
        assert!(r.failure.is_none(), "{kind:?}: {:?}", r.failure);
        let top = r.final_phi.iter().fold(0.0f64, |m, &p| m.max(p));
        eprintln!("{kind:?}: {} steps, max phi {top}", r.stats.steps);
        assert!(top < r.model.phi_m, "{kind:?}: max phi {top}");
        assert!(
            r.mass_error < 1e-13,
            "{kind:?}: mass error {}",
            r.mass_error
        );
    }
}

/// T_d [t_s] of the default case on `cells` cells with `transport` (CVODE, rtol 1e-9, to
/// t = 0.1 t_s: the delay is 0.044) in `convention`.
fn delay(
    cells: usize,
    transport: TransportKind,
    convention: gelcollapse::physics::DelayConvention,
) -> f64 {
    let r = run(&RunConfig {
        params: Params {
            cells,
            transport,
            delay_convention: convention,
            ..Params::default()
        },
        t_end: 0.1,
        times: vec![0.1],
        solver: SolverSettings {
            kind: SolverKind::Cvode,
            rtol: 1e-9,
            ..SolverSettings::default()
        },
    });
    assert!(r.failure.is_none(), "{:?}", r.failure);
    r.trajectory.delay_time.expect("the delay ends by t = 0.1")
}

#[test]
fn t_d_means_the_same_for_every_transport_and_the_wall_convention_is_kept_by_name() {
    use gelcollapse::physics::DelayConvention::{TopCell, Wall};
    use TransportKind::{Upwind, Weno5};
    let n = 250;
    let (upwind, weno5) = (delay(n, Upwind, TopCell), delay(n, Weno5, TopCell));
    // The grid error of T_d on N cells: the N vs 2N difference (first order: about the error).
    let grid_error = (delay(2 * n, Upwind, TopCell) - upwind).abs();
    let wall = delay(n, Weno5, Wall);
    eprintln!("upwind {upwind}, weno5 {weno5}, weno5 wall {wall}, grid error {grid_error:e}");
    // Under the default convention the two transports agree far inside their grid error
    // (2.4e-4 against 3.0e-3 t_s when measured; they differed by 2.7e-3, 0.88 of it, when
    // WENO5 read the wall value and upwind the top cell).
    assert!(
        (upwind - weno5).abs() < 0.2 * grid_error,
        "upwind {upwind} vs WENO5 {weno5}: grid error {grid_error:e}"
    );
    assert!((weno5 - wall).abs() > 0.5 * grid_error, "{weno5} vs {wall}");
    // The named wall convention is WENO5's T_d as this program measured it before the
    // convention was one for every transport (0.0468160 t_s when measured then).
    assert!((wall - WENO5_WALL_T_D_250).abs() < 1e-6, "wall {wall}");
}

/// WENO5's T_d of the default case on 250 cells (CVODE rtol 1e-9) with the wall
/// extrapolation, as measured with the program that read it so for MUSCL and WENO5 [t_s].
const WENO5_WALL_T_D_250: f64 = 0.046815982;
