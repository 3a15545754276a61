//! The default case (phi0 = 0.25, U = 30, N = 1000) with the paper's explicit scheme: prints the
//! delay time, the linear-collapse speed and end, and the mass error.
use gelcollapse::integrators::SolverKind;
use gelcollapse::simulation::{run, RunConfig};

fn main() {
    let mut config = RunConfig::default();
    config.solver.kind = SolverKind::Explicit;
    let r = run(&config);
    if let Some(f) = &r.failure {
        eprintln!("run failed: {f}");
        std::process::exit(1);
    }
    println!(
        "zeta = {:.5} H, V_g = {:.5} v_s, T_d theory = {:.4} t_s",
        r.derived.zeta, r.derived.V_g, r.derived.T_d_theory
    );
    println!("T_d = {:?} t_s", r.trajectory.delay_time);
    if let Some(l) = r.linear {
        println!(
            "linear speed = {:.5} H/t_s ({:.4} V_g) from {:.3} to {:.3} t_s",
            l.speed,
            l.speed / r.derived.V_g,
            l.start,
            l.end
        );
    }
    println!(
        "h(t_end) = {:.5} H, h_inf = {:.5} H",
        r.trajectory.h_last(),
        r.derived.h_inf
    );
    println!(
        "mass error = {:.3e}, steps = {}, wall = {:.3} s",
        r.mass_error, r.stats.steps, r.stats.wall_s
    );
}
