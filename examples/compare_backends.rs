//! Side-by-side measurement of the backends on the default case (phi0 = 0.25, U = 30) to
//! t = 8 t_s: steps, Jacobian evaluations, wall time (median of `reps` runs), T_d and h(8).
//!
//! `compare_backends [main|cvode-linear|constraints] [reps] [cells,...]`
//! - main: IDA, CVODE (default linear solver) at rtol 1e-6 and 1e-8, explicit at CFL 0.5;
//! - cvode-linear: CVODE band difference quotients vs SPGMR with a band preconditioner;
//! - constraints: IDA with and without IDASetConstraints(phi >= 0).
use gelcollapse::discretisation::Column;
use gelcollapse::integrators::cvode::CvodeLinear;
use gelcollapse::integrators::{
    CvodeSolver, ExplicitEuler, IdaSolver, Integrator, OutputPlan, SolverStats, StepRule,
};
use gelcollapse::observables::Trajectory;
use gelcollapse::physics::{Model, Params};

const T_END: f64 = 8.0;

struct Measured {
    stats: SolverStats,
    wall_median: f64,
    delay: Option<f64>,
    h_end: f64,
    mass_error: f64,
}

fn measure(make: &dyn Fn() -> Box<dyn Integrator>, cells: usize, reps: usize) -> Measured {
    let model = Model::new(&Params {
        cells,
        ..Params::default()
    });
    let plan = OutputPlan::uniform(T_END, 17);
    let mut walls = Vec::new();
    let mut last = None;
    for _ in 0..reps {
        let mut column = Column::new(model, cells);
        let mut phi = column.initial_state();
        let mut traj = Trajectory::new(column.grid, model.phi0);
        let mut solver = make();
        let stats = match solver.integrate(&mut column, &mut phi, &plan, &mut traj) {
            Ok(s) => s,
            Err(f) => {
                eprintln!("{} N={cells} failed: {f}", solver.name());
                f.stats.clone()
            }
        };
        walls.push(stats.wall_s);
        let mass_error = (column.mean_phi(&phi) - model.phi0).abs();
        last = Some(Measured {
            stats,
            wall_median: 0.0,
            delay: traj.delay_time,
            h_end: traj.h_last(),
            mass_error,
        });
    }
    walls.sort_by(f64::total_cmp);
    let mut m = last.expect("reps >= 1");
    m.wall_median = walls[walls.len() / 2];
    m
}

fn header() {
    println!(
        "{:<42} {:>5} {:>7} {:>8} {:>7} {:>8} {:>7} {:>8} {:>9} {:>10} {:>9} {:>9} {:>6}",
        "solver",
        "N",
        "rtol",
        "steps",
        "jac",
        "rhs",
        "ncf",
        "etf",
        "wall[s]",
        "T_d",
        "h(8)",
        "mass",
        "rej"
    );
}

fn row(label: &str, cells: usize, rtol: &str, m: &Measured) {
    let s = &m.stats;
    let opt = |x: Option<u64>| x.map_or("-".to_string(), |v| v.to_string());
    println!(
        "{:<42} {:>5} {:>7} {:>8} {:>7} {:>8} {:>7} {:>8} {:>9.3} {:>10.6} {:>9.6} {:>9.1e} {:>6}",
        label,
        cells,
        rtol,
        s.steps,
        opt(s.prec_evals.or(s.jac_evals)),
        s.rhs_evals,
        opt(s.nonlin_conv_fails),
        opt(s.err_test_fails),
        m.wall_median,
        m.delay.unwrap_or(f64::NAN),
        m.h_end,
        m.mass_error,
        opt(s.rejected_trials)
    );
}

fn main() {
    let mut args = std::env::args().skip(1);
    let mode = args.next().unwrap_or_else(|| "main".into());
    let reps: usize = args.next().map_or(3, |a| a.parse().expect("reps"));
    let cells: Vec<usize> = args.next().map_or(vec![1000, 4000], |a| {
        a.split(',').map(|c| c.parse().expect("cells")).collect()
    });
    println!("default case to t = {T_END} t_s, wall = median of {reps}; jac = Jacobian (or preconditioner) evaluations");
    header();
    for &n in &cells {
        match mode.as_str() {
            "main" => {
                for rtol in [1e-6, 1e-8] {
                    let r = format!("{rtol:.0e}");
                    let m = measure(&|| Box::new(IdaSolver::new(rtol, 1e-10)), n, reps);
                    row("ida", n, &r, &m);
                    let m = measure(&|| Box::new(CvodeSolver::new(rtol, 1e-10)), n, reps);
                    row("cvode", n, &r, &m);
                }
                let m = measure(
                    &|| Box::new(ExplicitEuler::new(StepRule::Cfl(0.5))),
                    n,
                    reps,
                );
                row("explicit cfl 0.5", n, "-", &m);
            }
            "cvode-linear" => {
                for rtol in [1e-6, 1e-8] {
                    let r = format!("{rtol:.0e}");
                    let linears = [
                        CvodeLinear::ConservativeBand { flux_halfwidth: 0 },
                        CvodeLinear::ConservativeBand { flux_halfwidth: 1 },
                        CvodeLinear::ConservativeBand { flux_halfwidth: 3 },
                        CvodeLinear::SundialsBand { mu: 1, ml: 1 },
                        CvodeLinear::SundialsBand { mu: 2, ml: 2 },
                        CvodeLinear::SundialsBand { mu: 4, ml: 4 },
                        CvodeLinear::Spgmr {
                            mu: 1,
                            ml: 1,
                            maxl: 0,
                        },
                        CvodeLinear::Spgmr {
                            mu: 2,
                            ml: 2,
                            maxl: 0,
                        },
                    ];
                    for linear in linears {
                        let m = measure(
                            &|| {
                                Box::new(CvodeSolver {
                                    linear,
                                    ..CvodeSolver::new(rtol, 1e-10)
                                })
                            },
                            n,
                            reps,
                        );
                        row(&format!("{linear:?}"), n, &r, &m);
                    }
                }
            }
            "constraints" => {
                for rtol in [1e-6, 1e-8] {
                    let r = format!("{rtol:.0e}");
                    for (c, s) in [(false, true), (true, true), (false, false)] {
                        let m = measure(
                            &|| {
                                let mut ida = IdaSolver::new(rtol, 1e-10);
                                ida.constraints = c;
                                ida.options.suppress_alg = s;
                                Box::new(ida)
                            },
                            n,
                            reps,
                        );
                        row(&format!("ida constraints={c} suppress={s}"), n, &r, &m);
                    }
                }
            }
            "ida-newton" => {
                for rtol in [1e-6, 1e-8] {
                    let r = format!("{rtol:.0e}");
                    for (it, coef, dcj) in [
                        (None, None, None),
                        (Some(8), None, None),
                        (Some(12), None, None),
                        (None, Some(1.0), None),
                        (None, None, Some(0.1)),
                        (Some(8), Some(1.0), None),
                    ] {
                        let m = measure(
                            &|| {
                                let mut ida = IdaSolver::new(rtol, 1e-10);
                                ida.options.max_nonlin_iters = it;
                                ida.options.nonlin_conv_coef = coef;
                                ida.options.delta_cj_lsetup = dcj;
                                Box::new(ida)
                            },
                            n,
                            reps,
                        );
                        row(
                            &format!("ida it={it:?} coef={coef:?} dcj={dcj:?}"),
                            n,
                            &r,
                            &m,
                        );
                    }
                }
            }
            "ida-vatol" => {
                for rtol in [1e-6, 1e-8] {
                    let r = format!("{rtol:.0e}");
                    for vatol in [1e-10, 1e-8, 1e-6] {
                        let m = measure(
                            &|| {
                                Box::new(IdaSolver {
                                    velocity_atol: vatol,
                                    ..IdaSolver::new(rtol, 1e-10)
                                })
                            },
                            n,
                            reps,
                        );
                        row(&format!("ida velocity_atol={vatol:e}"), n, &r, &m);
                    }
                }
            }
            other => panic!("unknown mode {other}"),
        }
    }
}
