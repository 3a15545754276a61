//! The default case (phi0 = 0.25, U = 30) with SUNDIALS IDA: prints T_d, h(t_end), the mass error
//! and IDA's statistics. Used under valgrind by `scripts/valgrind-check.sh`, hence the optional
//! arguments: `ida_default [cells] [t_end]` (defaults: the paper's 1000 cells, 4 t_s).
use gelcollapse::integrators::SolverKind;
use gelcollapse::physics::Params;
use gelcollapse::simulation::{run, RunConfig, SolverSettings};

fn main() {
    let mut args = std::env::args().skip(1);
    let cells = args
        .next()
        .map_or(1000, |a| a.parse().expect("cells: an integer"));
    let t_end: f64 = args
        .next()
        .map_or(4.0, |a| a.parse().expect("t_end: a number"));
    let config = RunConfig {
        params: Params {
            cells,
            ..Params::default()
        },
        t_end,
        times: vec![0.0, 0.5 * t_end, t_end],
        solver: SolverSettings {
            kind: SolverKind::Ida,
            ..SolverSettings::default()
        },
    };
    let r = run(&config);
    if let Some(f) = &r.failure {
        eprintln!("run failed: {f}");
        std::process::exit(1);
    }
    println!("N = {cells}, t_end = {t_end} t_s");
    println!(
        "T_d = {:?} t_s (top cell reaches phi0/2), theory {:.4} t_s",
        r.trajectory.delay_time, r.derived.T_d_theory
    );
    println!(
        "h(t_end) = {:.6} H, h_inf = {:.5} H",
        r.trajectory.h_last(),
        r.derived.h_inf
    );
    println!("mass error = {:.3e}", r.mass_error);
    println!("{:?}", r.stats);
}
