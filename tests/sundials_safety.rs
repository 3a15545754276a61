//! The safe SUNDIALS layer under failing callbacks: panics are caught at the C boundary and
//! errors come back as Rust errors that name the function, the flag and the time; nothing aborts.
//! Toy problems (y' = -y) drive the same trampolines as the column.
use gelcollapse::sundials::{
    BandMut, CallbackError, CallbackResult, Cvode, CvodeConfig, CvodeLinearSolver, DaeSystem, Ida,
    IdaConfig, OdeSystem, OneStep, SundialsError,
};

/// How a toy callback misbehaves after `after` good evaluations.
#[derive(Clone, Copy, Debug)]
enum Fault {
    Panic,
    Fatal,
    AlwaysRecoverable,
}

/// y' + y = 0 as a DAE with a fault injected into the residual.
struct ToyDae {
    fault: Fault,
    after: usize,
    calls: usize,
}

impl ToyDae {
    fn tick(&mut self) -> CallbackResult {
        self.calls += 1;
        if self.calls <= self.after {
            return Ok(());
        }
        match self.fault {
            Fault::Panic => panic!("injected panic in the residual"),
            Fault::Fatal => Err(CallbackError::Fatal("injected fatal error".into())),
            Fault::AlwaysRecoverable => {
                Err(CallbackError::Recoverable("trial state rejected".into()))
            }
        }
    }
}

impl DaeSystem for ToyDae {
    fn residual(&mut self, _t: f64, y: &[f64], yp: &[f64], r: &mut [f64]) -> CallbackResult {
        self.tick()?;
        r[0] = yp[0] + y[0];
        Ok(())
    }
    fn jacobian(
        &mut self,
        _t: f64,
        cj: f64,
        _y: &[f64],
        _yp: &[f64],
        jac: &mut BandMut<'_>,
    ) -> CallbackResult {
        jac.set(0, 0, 1.0 + cj);
        Ok(())
    }
}

fn ida(fault: Fault, after: usize) -> Ida<ToyDae> {
    let cfg = IdaConfig {
        rtol: 1e-8,
        atol: vec![1e-10],
        id: vec![1.0],
        constraints: None,
        bandwidths: (0, 0),
        ..IdaConfig::default()
    };
    let sys = ToyDae {
        fault,
        after,
        calls: 0,
    };
    Ida::new(sys, 0.0, &[1.0], &[-1.0], &cfg).expect("set up")
}

/// Steps `solver` to t = 1.
fn to_one<I: OneStep>(mut solver: I) -> Result<I, SundialsError> {
    let mut t = 0.0;
    while t < 1.0 {
        t = solver.one_step(1.0)?.0;
    }
    Ok(solver)
}

fn run_ida(ida: Ida<ToyDae>) -> Result<f64, SundialsError> {
    Ok(to_one(ida)?.y()[0])
}

/// Asserts that `err` is the flag of `function`, one of `flag_names`, with `detail` in what the
/// callbacks or SUNDIALS said.
fn assert_flag(err: &SundialsError, function: &str, flag_names: &[&str], detail: &str) {
    match err {
        SundialsError::Flag {
            function: f,
            flag_name,
            detail: d,
            ..
        } => {
            assert_eq!(*f, function, "{err}");
            assert!(flag_names.contains(&flag_name.as_str()), "{err}");
            assert!(d.contains(detail), "{err}");
        }
        other => panic!("expected a flag, got {other}"),
    }
}

#[test]
fn toy_dae_is_solved_when_nothing_fails() {
    let y = run_ida(ida(Fault::Panic, usize::MAX)).unwrap();
    assert!((y - (-1.0f64).exp()).abs() < 1e-6, "{y}");
}

#[test]
fn a_panicking_residual_ends_in_a_rust_error() {
    let err = run_ida(ida(Fault::Panic, 50)).unwrap_err();
    match &err {
        SundialsError::CallbackPanic { message, t } => {
            assert!(message.contains("injected panic"), "{message}");
            assert!(*t > 0.0 && *t < 1.0, "{t}");
        }
        other => panic!("expected CallbackPanic, got {other}"),
    }
}

#[test]
fn an_error_returning_residual_ends_in_a_named_flag() {
    let err = run_ida(ida(Fault::Fatal, 50)).unwrap_err();
    assert_flag(&err, "IDASolve", &["IDA_RES_FAIL"], "injected fatal error");
    let text = err.to_string();
    assert!(text.contains("at t = "), "{text}");
}

#[test]
fn a_residual_that_always_rejects_its_trial_state_ends_in_a_flag_not_a_hang() {
    // A positive flag makes IDA retry with smaller steps; when it never recovers IDA gives up.
    let err = run_ida(ida(Fault::AlwaysRecoverable, 50)).unwrap_err();
    match &err {
        SundialsError::Flag {
            function, detail, ..
        } => {
            assert_eq!(*function, "IDASolve");
            assert!(detail.contains("trial state rejected"), "{detail}");
        }
        other => panic!("expected a flag, got {other}"),
    }
}

#[test]
fn a_panic_during_consistent_initialisation_is_caught() {
    let mut ida = ida(Fault::Panic, 0);
    let err = ida.calc_ic(0.1).unwrap_err();
    assert!(matches!(err, SundialsError::CallbackPanic { .. }), "{err}");
}

/// y' = -y for CVODE with a fault after `after` evaluations.
struct ToyOde(ToyDae);

impl OdeSystem for ToyOde {
    fn rhs(&mut self, _t: f64, y: &[f64], ydot: &mut [f64]) -> CallbackResult {
        self.0.tick()?;
        ydot[0] = -y[0];
        Ok(())
    }
}

fn run_cvode(fault: Fault, after: usize, linear: CvodeLinearSolver) -> Result<f64, SundialsError> {
    let cfg = CvodeConfig {
        rtol: 1e-8,
        atol: vec![1e-10],
        linear,
        band_lu: Default::default(),
        roots: 0,
        root_direction: None,
        max_step: None,
        nonlin_conv_coef: None,
    };
    let sys = ToyOde(ToyDae {
        fault,
        after,
        calls: 0,
    });
    Ok(to_one(Cvode::new(sys, 0.0, &[1.0], &cfg)?)?.y()[0])
}

/// Band half-widths beyond the order (n = 1 with mu = ml = 1 or 2) are legal SUNDIALS input:
/// the band matrix stores mu + ml upper diagonals, as SUNBandMatrix does, on the crate's
/// matrix operations as on Debian's (a review found the crate's storing fewer, and a heap
/// overrun in SUNDIALS' own copy).
#[test]
fn band_widths_beyond_the_order_are_solved() {
    for w in [1, 2] {
        // Debian's own band-matrix operations too, where the build can switch to them.
        for debian in [false, cfg!(feature = "comparisons")] {
            #[cfg(feature = "comparisons")]
            gelcollapse::sundials::matrix::use_debian_matrix_kernels(debian);
            let linear = CvodeLinearSolver::BandDq { mu: w, ml: w };
            let y = run_cvode(Fault::Panic, usize::MAX, linear);
            #[cfg(feature = "comparisons")]
            gelcollapse::sundials::matrix::use_debian_matrix_kernels(false);
            let y = y.unwrap();
            assert!(
                (y - (-1.0f64).exp()).abs() < 1e-6,
                "{linear:?}, Debian's {debian}: {y}"
            );
        }
    }
}

#[test]
fn cvode_callbacks_fail_safely_with_every_linear_solver() {
    for linear in [
        CvodeLinearSolver::BandDq { mu: 0, ml: 0 },
        CvodeLinearSolver::SpgmrBandPrec {
            mu: 0,
            ml: 0,
            maxl: 0,
        },
    ] {
        let y = run_cvode(Fault::Panic, usize::MAX, linear).unwrap();
        assert!((y - (-1.0f64).exp()).abs() < 1e-6, "{linear:?}: {y}");
        let err = run_cvode(Fault::Panic, 40, linear).unwrap_err();
        assert!(matches!(err, SundialsError::CallbackPanic { .. }), "{err}");
        // Inside GMRES the failing evaluation is a Jacobian-vector product, which CVODE reports
        // as a linear-solver failure.
        assert_flag(
            &run_cvode(Fault::Fatal, 40, linear).unwrap_err(),
            "CVode",
            &["CV_RHSFUNC_FAIL", "CV_LSOLVE_FAIL"],
            "injected fatal error",
        );
    }
}

#[test]
fn a_system_without_a_jacobian_reports_it_instead_of_crashing() {
    // BandUser asks the system for its Jacobian; the toy has none (the trait's default).
    let err = run_cvode(
        Fault::Panic,
        usize::MAX,
        CvodeLinearSolver::BandUser { mu: 0, ml: 0 },
    )
    .unwrap_err();
    assert_flag(
        &err,
        "CVode",
        &["CV_LSETUP_FAIL"],
        "this system has no Jacobian",
    );
}

#[test]
fn a_solver_whose_callback_panicked_is_poisoned() {
    // The panic was caught under AssertUnwindSafe: the problem's state is unknown, so neither
    // the problem nor another step may be had afterwards, only the panic's error.
    let mut ida = ida(Fault::Panic, 50);
    let mut t = 0.0;
    let first = loop {
        match ida.step(1.0) {
            Ok((t_new, _)) => t = t_new,
            Err(e) => break e,
        }
    };
    assert!(
        matches!(first, SundialsError::CallbackPanic { .. }),
        "{first}"
    );
    match ida.system() {
        Err(SundialsError::CallbackPanic { message, .. }) => {
            assert!(message.contains("injected panic"), "{message}")
        }
        Err(other) => panic!("expected the panic, got {other}"),
        Ok(_) => panic!("a poisoned solver handed out its problem"),
    }
    match ida.step(1.0) {
        Err(SundialsError::CallbackPanic { t: at, .. }) => assert!(at >= t, "{at} < {t}"),
        other => panic!("expected the panic again, got {other:?}"),
    }
}

#[test]
fn a_column_trial_state_at_maximum_packing_is_recoverable_not_fatal() {
    // IDA must retry with a smaller step (positive flag), not stop, when a Newton iterate
    // reaches phi_m, where s^(3/2) and 1/s are undefined (docs/model.md, "Limits").
    use gelcollapse::discretisation::jacobian::DaeLayout;
    use gelcollapse::discretisation::Grid;
    use gelcollapse::integrators::ida::ColumnDae;
    use gelcollapse::physics::{Model, Params};
    let model = Model::new(&Params::default());
    let cells = 8;
    let layout = DaeLayout::new(cells);
    let mut dae = ColumnDae::new(model, Grid::new(cells));
    let mut y = vec![0.0; layout.len()];
    let mut r = vec![0.0; layout.len()];
    let yp = vec![0.0; layout.len()];
    for k in 0..cells {
        y[layout.phi(k)] = 0.25;
    }
    assert!(dae.residual(0.0, &y, &yp, &mut r).is_ok());
    y[layout.phi(0)] = model.phi_m;
    match dae.residual(0.0, &y, &yp, &mut r) {
        Err(CallbackError::Recoverable(m)) => assert!(m.contains("phi_m"), "{m}"),
        other => panic!("expected a recoverable failure, got {other:?}"),
    }
    // Small negative Newton iterates are admitted (clamped in the closures).
    y[layout.phi(0)] = -1e-12;
    assert!(dae.residual(0.0, &y, &yp, &mut r).is_ok());
}
