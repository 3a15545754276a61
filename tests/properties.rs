//! Property test over random valid cases in the paper's ranges (phi0 in [0.01, 0.55], U in
//! [5, 50], N in [64, 512], short runs, upwind or MUSCL with any limiter): every run completes or fails cleanly, holds no NaN,
//! conserves colloid volume to 1e-10 and keeps phi in [0, phi_m) (to atol for IDA and CVODE).
//! More cases: PROPTEST_CASES=200 cargo test --release --test properties.

use gelcollapse::discretisation::{Limiter, TransportKind};
use gelcollapse::integrators::SolveError;
use gelcollapse::integrators::SolverKind;
use gelcollapse::physics::Params;
use gelcollapse::simulation::{run, RunConfig, SolverSettings};
use proptest::prelude::*;
use std::sync::atomic::{AtomicUsize, Ordering};

/// Cases run and cases that failed (cleanly), over every case proptest tried, shrinking
/// included; read by the test itself once proptest is done.
static RUN: AtomicUsize = AtomicUsize::new(0);
static FAILED: AtomicUsize = AtomicUsize::new(0);

fn solver() -> impl Strategy<Value = SolverKind> {
    prop_oneof![
        Just(SolverKind::Ida),
        Just(SolverKind::Cvode),
        Just(SolverKind::Explicit)
    ]
}

fn transport() -> impl Strategy<Value = (TransportKind, Limiter)> {
    prop_oneof![
        Just((TransportKind::Upwind, Limiter::default())),
        proptest::sample::select(Limiter::ALL.to_vec()).prop_map(|l| (TransportKind::Muscl, l)),
        Just((TransportKind::Weno5, Limiter::default())),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, ..ProptestConfig::default() })]

    // Not a #[test] of its own: `most_random_cases_complete` runs it and then reads the tally.
    fn random_cases_complete_or_fail_cleanly_conserving_mass_within_bounds(
        phi0 in 0.01f64..0.55,
        u in 5.0f64..50.0,
        cells in 64usize..512,
        t_end in 0.05f64..0.4,
        kind in solver(),
        (transport, limiter) in transport(),
    ) {
        let config = RunConfig {
            params: Params { phi0, u, cells, transport, limiter, ..Params::default() },
            t_end,
            times: vec![0.0, 0.5 * t_end],
            solver: SolverSettings { kind, ..SolverSettings::default() },
        };
        prop_assert!(config.validate().is_ok());
        let r = run(&config);
        RUN.fetch_add(1, Ordering::Relaxed);
        if let Some(f) = &r.failure {
            FAILED.fetch_add(1, Ordering::Relaxed);
            // A clean failure is a named SUNDIALS or step-rule failure (never a panic, an
            // injected fault or an unknown reason) at the time it reached, with the steps so far.
            let named = matches!(
                f.error,
                SolveError::Sundials { .. }
                    | SolveError::InadmissibleStep { .. }
                    | SolveError::TooManySteps { .. }
            );
            prop_assert!(named, "{kind:?}: unexpected failure {}", f);
            prop_assert!(f.t_reached >= 0.0 && f.t_reached <= t_end);
        } else {
            prop_assert_eq!(r.trajectory.snapshots.len(), 3);
            prop_assert!((r.trajectory.t_last() - t_end).abs() < 1e-12);
        }
        for s in &r.trajectory.snapshots {
            prop_assert!(s.phi.iter().chain(&s.v).all(|x| x.is_finite()), "NaN in snapshot t = {}", s.t);
        }
        prop_assert!(r.trajectory.interface.iter().all(|&(t, h)| t.is_finite() && h.is_finite()));
        prop_assert!(r.trajectory.max_mass_error < 1e-10, "mass error {}", r.trajectory.max_mass_error);
        // The explicit scheme keeps phi >= 0 exactly (CFL <= 1). IDA and CVODE do not constrain
        // phi (IDASetConstraints cost 10% and broke round-off mass conservation): an emptying
        // cell undershoots zero by a few atol before it decays back (-5.7e-10 seen with
        // atol = 1e-10), so they are held to phi >= -100 atol.
        let floor = if kind == SolverKind::Explicit { 0.0 } else { -100.0 * config.solver.atol };
        let (lo, hi) = r.trajectory.phi_range;
        prop_assert!(lo >= floor && hi < r.model.phi_m, "phi in [{lo}, {hi}] with {kind:?}");
    }
}

/// Most random cases must complete: a property test in which every case failed cleanly would
/// otherwise pass. Runs the property above (24 cases) and then checks the tally.
#[test]
fn most_random_cases_complete() {
    random_cases_complete_or_fail_cleanly_conserving_mass_within_bounds();
    let (run, failed) = (RUN.load(Ordering::Relaxed), FAILED.load(Ordering::Relaxed));
    assert!(run >= 24, "{run} cases run");
    assert!(
        failed * 10 <= run,
        "{failed} of {run} random valid cases failed (at most 10% may)"
    );
}
