//! IDA and CVODE against each other, against the explicit scheme and against exact results on
//! the default case (phi0 = 0.25, U = 30).
use gelcollapse::discretisation::Column;
use gelcollapse::integrators::{
    CvodeSolver, ExplicitEuler, IdaSolver, Integrator, OutputPlan, SolverStats, StepRule,
};
use gelcollapse::observables::{interface_height, Trajectory};
use gelcollapse::physics::{exact::initial_velocity, DerivedScales, Model, Params};
use std::sync::OnceLock;

const TIMES: [f64; 4] = [0.5, 1.0, 2.0, 4.0];

struct Run {
    traj: Trajectory,
    stats: SolverStats,
    mass_error: f64,
    cells: usize,
    phi0: f64,
}

impl Run {
    fn phi_at(&self, t: f64) -> &[f64] {
        &self
            .traj
            .snapshots
            .iter()
            .find(|s| s.t == t)
            .unwrap_or_else(|| panic!("no output at t = {t}"))
            .phi
    }
    fn h_at(&self, t: f64) -> f64 {
        let grid = gelcollapse::discretisation::Grid::new(self.cells);
        interface_height(&grid, self.phi_at(t), self.phi0)
    }
    fn delay(&self) -> f64 {
        self.traj.delay_time.expect("delay found")
    }
}

fn model(cells: usize) -> Model {
    Model::new(&Params {
        cells,
        ..Params::default()
    })
}

fn integrate(solver: &mut dyn Integrator, cells: usize, t_end: f64) -> Run {
    let model = model(cells);
    let mut column = Column::new(model, cells);
    let mut phi = column.initial_state();
    let mut traj = Trajectory::new(column.grid, model.phi0);
    let plan = OutputPlan::new(TIMES.to_vec(), t_end);
    let stats = solver
        .integrate(&mut column, &mut phi, &plan, &mut traj)
        .unwrap_or_else(|f| panic!("{} failed: {f}", solver.name()));
    Run {
        mass_error: traj.max_mass_error,
        traj,
        stats,
        cells,
        phi0: model.phi0,
    }
}

fn ida_1e8() -> &'static Run {
    static R: OnceLock<Run> = OnceLock::new();
    R.get_or_init(|| integrate(&mut IdaSolver::new(1e-8, 1e-10), 1000, 4.0))
}

fn cvode_1e8() -> &'static Run {
    static R: OnceLock<Run> = OnceLock::new();
    R.get_or_init(|| integrate(&mut CvodeSolver::new(1e-8, 1e-10), 1000, 4.0))
}

fn explicit(cfl: f64) -> Run {
    integrate(&mut ExplicitEuler::new(StepRule::Cfl(cfl)), 1000, 4.0)
}

#[test]
fn calc_ic_reproduces_the_exact_initial_velocity_to_discretisation_accuracy() {
    // IDACalcIC solves the algebraic velocity equations from uniform phi0; the exact solution is
    // V_g [cosh((1/2 - z)/zeta)/cosh(1/(2 zeta)) - 1] (docs/model.md, "Derived scales"). The
    // discretisation error falls at second order (velocity.rs), so refine twice.
    let mut errors = Vec::new();
    for cells in [250, 500, 1000] {
        let model = model(cells);
        let scales = DerivedScales::new(&model);
        let column = Column::new(model, cells);
        let phi = column.initial_state();
        let ida = IdaSolver::new(1e-8, 1e-10)
            .initialise(&column, &phi, 0.1)
            .expect("IDACalcIC");
        let y = ida.y().to_vec();
        let err = (1..cells)
            .map(|i| (y[2 * i - 1] - initial_velocity(&scales, column.grid.face(i))).abs())
            .fold(0.0, f64::max)
            / scales.V_g;
        // phi itself is left as given (IDA_YA_YDP_INIT only changes the algebraic unknowns).
        for k in 0..cells {
            assert_eq!(y[2 * k], model.phi0);
        }
        errors.push(err);
    }
    eprintln!("max |v - v_exact| / V_g at N = 250, 500, 1000: {errors:?}");
    assert!(errors[2] < 1e-3, "{errors:?}");
    for w in errors.windows(2) {
        assert!(w[0] / w[1] > 3.5, "not second order: {errors:?}");
    }
}

#[test]
fn ida_and_cvode_agree_on_the_interface_at_tight_tolerance() {
    let (ida, cvode) = (ida_1e8(), cvode_1e8());
    for t in TIMES {
        let (a, b) = (ida.h_at(t), cvode.h_at(t));
        eprintln!(
            "t = {t}: h_ida = {a:.9}, h_cvode = {b:.9}, diff {:.2e}",
            (a - b).abs()
        );
        assert!((a - b).abs() < 1e-5, "t = {t}: {a} vs {b}");
    }
}

#[test]
fn sundials_backends_agree_with_the_explicit_scheme_within_its_time_error() {
    // Forward Euler is first order in time: its error at CFL 0.05 is about the difference
    // between CFL 0.1 and 0.05. Both SUNDIALS solutions must lie within twice that (plus a
    // floor for the kinks of the piecewise-linear h(t)).
    let (e05, e10) = (explicit(0.05), explicit(0.1));
    for t in TIMES {
        let time_error = (e10.h_at(t) - e05.h_at(t)).abs();
        let bound = 2.0 * time_error + 1e-6;
        for (name, r) in [("ida", ida_1e8()), ("cvode", cvode_1e8())] {
            let d = (r.h_at(t) - e05.h_at(t)).abs();
            eprintln!(
                "t = {t}: {name} - explicit(0.05) = {d:.2e}, explicit time error {time_error:.2e}"
            );
            assert!(d <= bound, "{name} at t = {t}: {d} > {bound}");
        }
    }
    // T_d from root finding (IDA, CVODE) and from the in-step interpolation (explicit).
    let (ti, tc, te) = (ida_1e8().delay(), cvode_1e8().delay(), e05.delay());
    eprintln!("T_d: ida {ti:.7}, cvode {tc:.7}, explicit {te:.7}");
    for (a, b) in [(ti, tc), (ti, te), (tc, te)] {
        assert!((a - b).abs() < 0.01 * a, "T_d {a} vs {b}");
    }
}

#[test]
fn ida_and_cvode_conserve_colloid_volume() {
    // The fluxes telescope and both Newton iterations keep that (IDA: exact Jacobian of
    // conservative rows; CVODE: the conservative band Jacobian), so the mean of phi stays
    // phi0 to round-off at every step, not only to the Newton tolerance.
    for (name, r) in [("ida", ida_1e8()), ("cvode", cvode_1e8())] {
        eprintln!(
            "{name}: max |mean(phi) - phi0| over all steps = {:.2e}",
            r.mass_error
        );
        assert!(r.mass_error < 1e-10, "{name}: {}", r.mass_error);
    }
    for (name, r) in [
        (
            "ida 1e-6",
            integrate(&mut IdaSolver::new(1e-6, 1e-10), 1000, 4.0),
        ),
        (
            "cvode 1e-6",
            integrate(&mut CvodeSolver::new(1e-6, 1e-10), 1000, 4.0),
        ),
    ] {
        eprintln!("{name}: {:.2e} ({} steps)", r.mass_error, r.stats.steps);
        assert!(r.mass_error < 1e-10, "{name}: {}", r.mass_error);
    }
}

#[test]
fn tightening_rtol_by_100_reduces_the_error_at_least_tenfold() {
    // Error of the cell profile at the output times against a reference at rtol 1e-11, on a
    // coarser grid to keep the test fast (error control does not depend on N).
    let cells = 400;
    let t_end = 2.0;
    let max_diff = |a: &Run, b: &Run| {
        TIMES
            .iter()
            .filter(|&&t| t <= t_end)
            .map(|&t| {
                a.phi_at(t)
                    .iter()
                    .zip(b.phi_at(t))
                    .map(|(x, y)| (x - y).abs())
                    .fold(0.0, f64::max)
            })
            .fold(0.0, f64::max)
    };
    let ida = |rtol| integrate(&mut IdaSolver::new(rtol, 1e-13), cells, t_end);
    let cvode = |rtol| integrate(&mut CvodeSolver::new(rtol, 1e-13), cells, t_end);
    for (name, run) in [("ida", &ida as &dyn Fn(f64) -> Run), ("cvode", &cvode)] {
        let reference = run(1e-11);
        let loose = max_diff(&run(1e-5), &reference);
        let tight = max_diff(&run(1e-7), &reference);
        eprintln!(
            "{name}: error at rtol 1e-5 {loose:.2e}, at 1e-7 {tight:.2e}, ratio {:.1}",
            loose / tight
        );
        assert!(loose >= 10.0 * tight, "{name}: {loose} vs {tight}");
    }
}

/// IDA's default Newton solve, the velocities eliminated (discretisation::velocity_elimination),
/// against the band LU of the analytic Jacobian at every step that it replaced: the same cell
/// profiles within the time error of rtol 1e-8, colloid volume to round-off, and the reason for
/// it, a setup every several steps instead of one per step (measured at N = 1000 to t = 4 t_s:
/// 248 setups in 3013 steps, against 3263 in 3258).
#[cfg(feature = "comparisons")]
#[test]
fn ida_with_the_velocities_eliminated_agrees_with_the_band_jacobian_and_reuses_its_setups() {
    let cells = 400;
    let t_end = 2.0;
    let eliminated = integrate(&mut IdaSolver::new(1e-8, 1e-10), cells, t_end);
    let band = integrate(
        &mut IdaSolver::with_band_jacobian(1e-8, 1e-10),
        cells,
        t_end,
    );
    for &t in TIMES.iter().filter(|&&t| t <= t_end) {
        let off = eliminated
            .phi_at(t)
            .iter()
            .zip(band.phi_at(t))
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max);
        assert!(off < 2e-7, "t = {t}: profiles differ by {off}");
        let dh = (eliminated.h_at(t) - band.h_at(t)).abs();
        assert!(dh < 1e-8, "t = {t}: h differs by {dh}");
    }
    assert!(eliminated.mass_error < 1e-13, "{}", eliminated.mass_error);
    let (setups, steps) = (eliminated.stats.jac_evals.unwrap(), eliminated.stats.steps);
    eprintln!(
        "eliminated: {steps} steps, {setups} setups; band: {} steps, {:?} Jacobians",
        band.stats.steps, band.stats.jac_evals
    );
    assert!(5 * setups < steps, "{setups} setups in {steps} steps");
    assert!(band.stats.jac_evals.unwrap() >= band.stats.steps);
    // The reported velocities are those of the reported cells (IDA's own are the iterate's to
    // first order only: off by up to 1.65e-3 v_s at the draining front at N = 1000).
    let grid = gelcollapse::discretisation::Grid::new(cells);
    let mut solver = gelcollapse::discretisation::VelocitySolver::new(&grid);
    for snap in &eliminated.traj.snapshots {
        let mut v = vec![0.0; cells + 1];
        solver.solve(&model(cells), &grid, &snap.phi, &mut v);
        let off = v
            .iter()
            .zip(&snap.v)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(off <= 1e-14, "t = {}: velocities off by {off}", snap.t);
    }
}
