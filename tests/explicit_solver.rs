//! The paper's explicit scheme on the default case: conservation, bounds, the interface and the
//! linear regime, and the size of its time error against the spatial error.

use crate::common;
use common::{completed, explicit_case, h_at};

#[test]
fn default_run_conserves_mass_to_round_off_and_stays_in_bounds() {
    let r = completed(&explicit_case(1000, 4.0, 0.5, vec![0.0, 2.0, 4.0]));
    assert!(r.mass_error < 1e-12, "mass error {}", r.mass_error);
    assert!(r.trajectory.max_mass_error < 1e-12);
    let (lo, hi) = r.trajectory.phi_range;
    assert!(lo >= 0.0 && hi < r.model.phi_m, "phi in [{lo}, {hi}]");
}

#[test]
fn interface_starts_at_the_top_never_rises_and_stays_above_h_inf() {
    let r = completed(&explicit_case(1000, 4.0, 0.5, vec![]));
    let trace = &r.trajectory.interface;
    assert_eq!(trace[0], (0.0, 1.0));
    let mut rises = 0.0f64;
    for w in trace.windows(2) {
        rises = rises.max(w[1].1 - w[0].1);
    }
    assert!(rises <= 0.0, "h rose by {rises} H in one step");
    assert!(r.trajectory.h_last() > r.derived.h_inf);
}

#[test]
fn linear_collapse_proceeds_at_the_bare_settling_speed() {
    // Paper: "the interface settles at a constant velocity ... V_g" in real height (docs/model.md).
    let r = completed(&explicit_case(1000, 4.0, 0.5, vec![]));
    let lin = r.linear.expect("a linear regime");
    let rel = lin.speed / r.derived.V_g - 1.0;
    assert!(
        rel.abs() < 0.02,
        "speed {} vs V_g {}",
        lin.speed,
        r.derived.V_g
    );
    assert!(lin.end > lin.start + 1.0, "{lin:?}");
}

#[test]
fn delay_time_is_located_inside_the_step_and_converges_in_dt() {
    let coarse = completed(&explicit_case(500, 0.3, 0.8, vec![]))
        .trajectory
        .delay_time
        .unwrap();
    let fine = completed(&explicit_case(500, 0.3, 0.1, vec![]))
        .trajectory
        .delay_time
        .unwrap();
    // Forward Euler's first-order time error at CFL 0.8 stays well under 1% of T_d, and far
    // under one coarse step (<= 0.8 dz / v_s = 1.6e-3 t_s): the event is located inside the step.
    assert!((coarse - fine).abs() < 0.01 * fine, "{coarse} vs {fine}");
    assert!((coarse - fine).abs() < 0.25 * 1.6e-3, "{coarse} vs {fine}");
}

#[test]
fn cfl_choice_changes_h_less_than_the_spatial_error() {
    let t = 2.0;
    let h_fine_grid = h_at(&completed(&explicit_case(2000, t, 0.5, vec![t])), t);
    let h_n = |cfl| h_at(&completed(&explicit_case(1000, t, cfl, vec![t])), t);
    let h_ref = h_n(0.5);
    let spatial = (h_ref - h_fine_grid).abs();
    for cfl in [0.1, 0.3, 0.7, 0.9] {
        let dh = (h_n(cfl) - h_ref).abs();
        assert!(
            dh < spatial,
            "cfl {cfl}: |dh| = {dh:e} >= spatial error {spatial:e}"
        );
    }
}

#[test]
fn a_too_large_fixed_step_stops_with_the_cell_the_time_and_the_step() {
    let mut config = explicit_case(200, 1.0, 0.5, vec![0.0, 0.5, 1.0]);
    config.solver.dt = Some(0.05); // 10x the CFL limit
    let r = gelcollapse::simulation::run(&config);
    let f = r.failure.expect("the step must be refused");
    let msg = f.to_string();
    assert!(
        msg.contains("would leave 0 <= phi < phi_m") && msg.contains("cell"),
        "{msg}"
    );
    // The top cells first empty at the third step (10x the CFL limit drains cell 197 below 0),
    // and the message names that step, its start and its size.
    assert!(
        msg.contains("step 3 from t = 0.1 t_s with dt = 0.05 t_s"),
        "{msg}"
    );
    assert!((f.t_reached - 0.1).abs() < 1e-12, "{}", f.t_reached);
    // What was computed before the failure is kept, and holds no NaN.
    assert!(!r.trajectory.snapshots.is_empty());
    for s in &r.trajectory.snapshots {
        assert!(s.phi.iter().chain(&s.v).all(|x| x.is_finite()));
    }
}
