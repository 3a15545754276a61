//! Whole-solver runs for the side-by-side benchmark driver (`bench/run.py`): each invocation
//! runs one solver once and prints one JSON line, so that the driver can interleave the Rust
//! runs with the Python peers' and repeat them.
//!
//! ```text
//! solvers run <explicit|ida|ida-band|ida-reuse|ida-sundials-lu|cvode|cvode-sundials-lu|cvode-sundials-weights>[+debian-nvec] <cells> <t_end> <times,...> [rtol] [atol] [max_steps]
//! solvers kernels <cells> <reps>      # ns per cell of the residual, Jacobian, rhs
//! ```
//! `run` prints wall time (the integrator's own, setup included), steps, Jacobian and residual
//! evaluations, Newton iterations and failures, T_d, h at the output times, the last step size,
//! whether the step budget ran out (then `t_reached`), and the process's peak RSS (VmHWM).
//! `cargo bench --bench solvers` (which passes `--bench`) prints a short usage line.

use gelcollapse::discretisation::jacobian::{DaeLayout, BANDWIDTHS};
use gelcollapse::discretisation::{reconstructed_dae, Column, Grid, Transport};
use gelcollapse::integrators::ida::ColumnDae;
use gelcollapse::integrators::{
    CvodeSolver, ExplicitEuler, IdaSolver, Integrator, Observer, OutputPlan, SolveError, StepRule,
};
use gelcollapse::observables::interface::interface_height;
use gelcollapse::physics::{Model, Params};
use gelcollapse::sundials::{BandFactorisation, BandMut, DaeSystem};
use std::hint::black_box;
use std::time::Instant;

/// Keeps h at the output times and the delay time; nothing per step (cheap, allocation-free
/// after the first outputs).
struct Light {
    grid: Grid,
    phi0: f64,
    outputs: Vec<(f64, f64)>,
    delay: Option<f64>,
}

impl Observer for Light {
    fn on_step(&mut self, _t: f64, _phi: &[f64]) {}
    fn on_output(&mut self, t: f64, phi: &[f64], _v: &[f64]) {
        self.outputs
            .push((t, interface_height(&self.grid, phi, self.phi0)));
    }
    fn on_delay(&mut self, t: f64) {
        self.delay.get_or_insert(t);
    }
}

/// Peak resident set size of this process [kB] (Linux /proc; 0 elsewhere).
fn peak_rss_kb() -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmHWM:"))
                .and_then(|l| l.split_whitespace().nth(1)?.parse().ok())
        })
        .unwrap_or(0)
}

fn json_opt(x: Option<u64>) -> String {
    x.map_or("null".into(), |v| v.to_string())
}

fn json_f(x: f64) -> String {
    if x.is_finite() {
        format!("{x:.17e}")
    } else {
        "null".into()
    }
}

/// The default case on `cells` cells.
fn default_model(cells: usize) -> Model {
    Model::new(&Params {
        cells,
        ..Params::default()
    })
}

/// What `run` and `ida-weighted` read after their solver: `<cells> <t_end> <times,...> [rtol]
/// [atol]`.
struct Case {
    cells: usize,
    t_end: f64,
    times: Vec<f64>,
    rtol: f64,
    atol: f64,
    model: Model,
}

fn case_of(args: &[String]) -> Case {
    let cells: usize = args[0].parse().expect("cells");
    Case {
        cells,
        t_end: args[1].parse().expect("t_end"),
        times: args[2]
            .split(',')
            .filter(|s| !s.is_empty())
            .map(|s| s.parse().expect("time"))
            .collect(),
        rtol: args.get(3).map_or(1e-6, |s| s.parse().expect("rtol")),
        atol: args.get(4).map_or(1e-10, |s| s.parse().expect("atol")),
        model: default_model(cells),
    }
}

fn run(args: &[String]) {
    // SOLVER+debian-nvec: the same run on Debian's serial vector operations (the unoptimised
    // libsundials-nvecserial) instead of the crate's compiled ones (src/kernels/vector_ops.rs);
    // SOLVER+debian-sunmat: on Debian's band-matrix operations (src/kernels/band_matrix_ops.rs).
    // Both suffixes may be given.
    let mut solver = args[0].as_str();
    loop {
        if let Some(s) = solver.strip_suffix("+debian-nvec") {
            gelcollapse::sundials::nvector::use_debian_vector_kernels(true);
            solver = s;
        } else if let Some(s) = solver.strip_suffix("+debian-sunmat") {
            gelcollapse::sundials::matrix::use_debian_matrix_kernels(true);
            solver = s;
        } else {
            break;
        }
    }
    let Case {
        cells,
        t_end,
        times,
        rtol,
        atol,
        model,
    } = case_of(&args[1..]);
    let max_steps: Option<u64> = args.get(6).map(|s| s.parse().expect("max_steps"));
    let mut column = Column::new(model, cells);
    let mut phi = column.initial_state();
    let plan = OutputPlan::new(times, t_end);
    let mut obs = Light {
        grid: column.grid,
        phi0: model.phi0,
        outputs: Vec::with_capacity(plan.times().len() + 1),
        delay: None,
    };
    let mut integrator: Box<dyn Integrator> = match solver {
        "explicit" => {
            let mut e = ExplicitEuler::new(StepRule::Cfl(0.5));
            if let Some(m) = max_steps {
                e.max_steps = m;
            }
            Box::new(e)
        }
        "ida"
        | "ida-band"
        | "ida-reuse"
        | "ida-sundials-lu"
        | "ida-sundials-weights"
        | "ida-order2"
        | "ida-order3"
        | "ida-order4" => {
            // ida: the default, the velocities eliminated from the Newton solve; every other
            // variant is of the band LU of the analytic Jacobian (ida-band: at every step).
            let mut s = if solver == "ida" {
                IdaSolver::new(rtol, atol)
            } else {
                IdaSolver::with_band_jacobian(rtol, atol)
            };
            // ida-orderQ: BDF order at most Q (IDASetMaxOrd; IDA's default is 5).
            s.options.max_order = solver
                .strip_prefix("ida-order")
                .map(|q| q.parse().expect("order"));
            // ida-reuse: IDA's own Jacobian reuse (the default before jacobian_every_step).
            if solver == "ida-reuse" {
                s.options.jacobian_every_step = false;
            }
            if solver == "ida-sundials-lu" {
                s.options.band_lu = BandFactorisation::Sundials;
            }
            // ida-sundials-weights: IDA's own error weights, no cap at the gap to phi_m.
            if solver == "ida-sundials-weights" {
                s.packing_gap_fraction = None;
            }
            if let Some(m) = max_steps {
                s.max_steps = m;
            }
            Box::new(s)
        }
        "cvode" | "cvode-sundials-lu" | "cvode-sundials-weights" => {
            let mut s = CvodeSolver::new(rtol, atol);
            if solver == "cvode-sundials-lu" {
                s.band_lu = BandFactorisation::Sundials;
            }
            // cvode-sundials-weights: CVODE's own error weights, no cap at the gap to phi_m.
            if solver == "cvode-sundials-weights" {
                s.packing_gap_fraction = None;
            }
            if let Some(m) = max_steps {
                s.max_steps = m;
            }
            Box::new(s)
        }
        other => panic!("unknown solver {other}"),
    };
    let (stats, status, t_reached) =
        match integrator.integrate(&mut column, &mut phi, &plan, &mut obs) {
            Ok(s) => (s, "ok".to_string(), t_end),
            Err(f) => {
                let status = match f.error {
                    SolveError::TooManySteps { .. } => "budget".to_string(),
                    ref e => format!("failed: {e}").replace('"', "'"),
                };
                (f.stats.clone(), status, f.t_reached)
            }
        };
    let h: Vec<String> = obs
        .outputs
        .iter()
        .map(|&(t, h)| format!("[{},{}]", json_f(t), json_f(h)))
        .collect();
    let mass = (column.mean_phi(&phi) - model.phi0).abs();
    println!(
        "{{\"solver\":\"{solver}\",\"cells\":{cells},\"t_end\":{},\"rtol\":{},\"status\":\"{status}\",\
         \"t_reached\":{},\"wall_s\":{},\"steps\":{},\"rhs_evals\":{},\"jac_evals\":{},\
         \"nonlin_iters\":{},\"nonlin_conv_fails\":{},\"step_solve_fails\":{},\"err_test_fails\":{},\"last_step\":{},\
         \"T_d\":{},\"mass_error\":{},\"h\":[{}],\"peak_rss_kb\":{}}}",
        json_f(t_end),
        json_f(rtol),
        json_f(t_reached),
        json_f(stats.wall_s),
        stats.steps,
        stats.rhs_evals,
        json_opt(stats.jac_evals),
        json_opt(stats.nonlin_iters),
        json_opt(stats.nonlin_conv_fails),
        json_opt(stats.step_solve_fails),
        json_opt(stats.err_test_fails),
        json_f(stats.last_step),
        obs.delay.map_or("null".into(), json_f),
        json_f(mass),
        h.join(","),
        peak_rss_kb()
    );
}

/// IDA's DAE of the column with error weights from [`DaeSystem::error_weights`]: phi_k with
/// IDA's own `1/(rtol |phi_k| + atol)`, the face velocity v_i weighted by the colloid it carries,
/// `phi_up / (rtol |phi_up v_i| + atol)` (the tolerance of the flux phi_up v_i, which is all
/// that v_i does to the differential unknowns); the measured proposal for src/integrators/ida.rs.
/// N = 1000, rtol 1e-8, to t = 8: with IDA's Jacobian reuse 9297 steps (order ~4: IDA accepts
/// one-iteration corrections of a stale Jacobian), with a Jacobian every step (as IdaSolver's
/// default, used here) 3937 steps and 2 Newton iterations per step, as with IDA's own weights.
struct WeightedDae {
    inner: ColumnDae,
    rtol: f64,
    atol: f64,
}

impl DaeSystem for WeightedDae {
    fn residual(
        &mut self,
        t: f64,
        y: &[f64],
        yp: &[f64],
        r: &mut [f64],
    ) -> gelcollapse::sundials::CallbackResult {
        self.inner.residual(t, y, yp, r)
    }
    fn jacobian(
        &mut self,
        t: f64,
        cj: f64,
        y: &[f64],
        yp: &[f64],
        jac: &mut BandMut<'_>,
    ) -> gelcollapse::sundials::CallbackResult {
        self.inner.jacobian(t, cj, y, yp, jac)
    }
    fn roots(
        &mut self,
        t: f64,
        y: &[f64],
        yp: &[f64],
        g: &mut [f64],
    ) -> gelcollapse::sundials::CallbackResult {
        self.inner.roots(t, y, yp, g)
    }
    fn error_weights(
        &mut self,
        y: &[f64],
        ewt: &mut [f64],
    ) -> gelcollapse::sundials::CallbackResult {
        let len = y.len();
        for j in (0..len).step_by(2) {
            ewt[j] = 1.0 / (self.rtol * y[j].abs() + self.atol);
        }
        for j in (1..len).step_by(2) {
            let v = y[j];
            let up = if v < 0.0 { y[j + 1] } else { y[j - 1] }.max(0.0);
            ewt[j] = up / (self.rtol * (up * v).abs() + self.atol);
        }
        Ok(())
    }
}

/// IDA with [`WeightedDae`], set up as `IdaSolver::initialise` does, driven to the outputs.
fn run_weighted(args: &[String]) {
    use gelcollapse::sundials::{Ida, IdaConfig, IdaOptions, StepOutcome};
    let Case {
        cells,
        t_end,
        mut times,
        rtol,
        atol,
        model,
    } = case_of(args);
    if times.last() != Some(&t_end) {
        times.push(t_end);
    }
    let grid = Grid::new(cells);
    let layout = DaeLayout::new(cells);
    let start = Instant::now();
    let mut y0 = vec![0.0; layout.len()];
    layout.scatter(&vec![model.phi0; cells], &vec![0.0; cells + 1], &mut y0);
    let cfg = IdaConfig {
        rtol,
        atol: vec![atol; layout.len()],
        id: layout.differential_id(),
        constraints: None,
        bandwidths: BANDWIDTHS,
        roots: 1,
        root_direction: Some(vec![-1]),
        options: IdaOptions {
            suppress_alg: true,
            jacobian_every_step: true,
            ..IdaOptions::default()
        },
    };
    let system = WeightedDae {
        inner: ColumnDae::new(model, grid),
        rtol,
        atol,
    };
    let mut ida = Ida::new(system, 0.0, &y0, &vec![0.0; layout.len()], &cfg).expect("IDA");
    ida.use_error_weights().expect("IDAWFtolerances");
    ida.calc_ic(times[0]).expect("IDACalcIC");
    let mut phi = vec![0.0; cells];
    let mut steps = 0u64;
    let mut delay = None;
    let mut h = Vec::new();
    let mut status = "ok".to_string();
    'outer: for &t_out in &times {
        loop {
            match ida.step(t_out) {
                Ok((t, StepOutcome::Root)) => {
                    delay.get_or_insert(t);
                    ida.disable_roots().expect("roots");
                }
                Ok((_, StepOutcome::Step)) => steps += 1,
                Ok((_, StepOutcome::StopTime)) => {
                    steps += 1;
                    break;
                }
                Err(e) => {
                    status = format!("failed: {e}").replace('"', "'");
                    break 'outer;
                }
            }
        }
        layout.gather_phi(ida.y(), &mut phi);
        h.push(format!(
            "[{},{}]",
            json_f(t_out),
            json_f(interface_height(&grid, &phi, model.phi0))
        ));
    }
    let wall = start.elapsed().as_secs_f64();
    let c = ida.counters();
    println!(
        "{{\"solver\":\"ida-weighted\",\"cells\":{cells},\"t_end\":{},\"rtol\":{},\"status\":\"{status}\",\
         \"wall_s\":{},\"steps\":{steps},\"rhs_evals\":{},\"jac_evals\":{},\"nonlin_iters\":{},\
         \"nonlin_conv_fails\":{},\"step_solve_fails\":{},\"err_test_fails\":{},\"T_d\":{},\"h\":[{}],\"peak_rss_kb\":{}}}",
        json_f(t_end),
        json_f(rtol),
        json_f(wall),
        c.fn_evals + c.lin_fn_evals,
        c.jac_evals,
        c.nonlin_iters,
        c.nonlin_conv_fails,
        c.step_solve_fails,
        c.err_test_fails,
        delay.map_or("null".into(), json_f),
        h.join(","),
        peak_rss_kb()
    );
}

#[path = "../tests/common/states.rs"]
mod states;
use states::mid_collapse_cells;

/// Median-of-`reps` ns per cell of one residual, one Jacobian assembly and one rhs (velocity
/// solve + fluxes), each timed over enough calls to last about 20 ms.
fn kernels(args: &[String]) {
    let cells: usize = args[0].parse().expect("cells");
    let reps: usize = args.get(1).map_or(5, |s| s.parse().expect("reps"));
    let model = default_model(cells);
    let grid = Grid::new(cells);
    let phi = mid_collapse_cells(cells);
    let mut column = Column::new(model, cells);
    let mut rate = vec![0.0; cells];
    column.rate(&phi, &mut rate).expect("admissible");
    let v = column.last_velocity().to_vec();
    let layout = DaeLayout::new(cells);
    let mut y = vec![0.0; layout.len()];
    layout.scatter(&phi, &v, &mut y);
    let mut yp = vec![0.0; layout.len()];
    layout.scatter(&rate, &vec![0.0; cells + 1], &mut yp);
    let mut r = vec![0.0; layout.len()];
    let mut dae = ColumnDae::new(model, grid);
    let (mu, ml) = BANDWIDTHS;
    let (smu, ldim) = (mu + ml, 2 * ml + mu + 1);
    let mut storage = vec![0.0; layout.len() * ldim];
    let calls = (2e7 / (20.0 * cells as f64)).ceil().max(1.0) as usize;
    let time = |f: &mut dyn FnMut()| -> f64 {
        let mut samples: Vec<f64> = (0..reps)
            .map(|_| {
                let start = Instant::now();
                for _ in 0..calls {
                    f();
                }
                start.elapsed().as_secs_f64() * 1e9 / (calls * cells) as f64
            })
            .collect();
        samples.sort_by(f64::total_cmp);
        samples[reps / 2]
    };
    let residual = time(&mut || {
        dae.residual(0.0, black_box(&y), black_box(&yp), &mut r)
            .expect("admissible");
        black_box(r[0]);
    });
    let mut scratch = reconstructed_dae::ResidualScratch::new(&grid);
    let residual_kernel = time(&mut || {
        reconstructed_dae::residual(
            &model,
            &grid,
            Transport::Upwind,
            black_box(&y),
            black_box(&yp),
            &mut r,
            &mut scratch,
        );
        black_box(r[0]);
    });
    let mut dae = ColumnDae::new(model, grid);
    let jac = time(&mut || {
        let mut band = BandMut::from_storage(&mut storage, layout.len(), mu, ml, smu, ldim);
        band.zero();
        dae.jacobian(0.0, 1e3, black_box(&y), black_box(&yp), &mut band)
            .expect("admissible");
        black_box(storage[smu]);
    });
    let rhs = time(&mut || {
        column.rate(black_box(&phi), &mut rate).expect("admissible");
        black_box(rate[0]);
    });
    println!(
        "{{\"cells\":{cells},\"residual_ns_per_cell\":{residual:.3},\"jacobian_ns_per_cell\":{jac:.3},\
         \"rhs_ns_per_cell\":{rhs:.3},\"residual_kernel_ns_per_cell\":{residual_kernel:.3},\"peak_rss_kb\":{}}}",
        peak_rss_kb()
    );
}

fn main() {
    let args: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| a != "--bench")
        .collect();
    match args.first().map(String::as_str) {
        Some("run") => run(&args[1..]),
        Some("kernels") => kernels(&args[1..]),
        Some("ida-weighted") => run_weighted(&args[1..]),
        _ => eprintln!(
            "solvers: a helper of bench/run.py; usage: solvers run <explicit|ida|ida-band|ida-reuse|cvode> <cells> \
             <t_end> <times> [rtol] [atol] [max_steps] | solvers kernels <cells> [reps]"
        ),
    }
}
