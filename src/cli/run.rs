//! `gelcollapse run`: one case, its outputs, a short report on the terminal.

use super::args::RunArgs;
use super::config::resolve_run;
use super::CliError;
use crate::io::summary::DELAY_CONVENTION;
use crate::io::write_run;
use crate::simulation::{run, RunRecord};
use std::path::Path;

/// Checks before the run (not after hours) that `dir` can be created and written.
pub fn ensure_writable(dir: &Path) -> Result<(), CliError> {
    let fail = |e: std::io::Error| {
        CliError::Input(format!(
            "output folder {} is not writable: {e}",
            dir.display()
        ))
    };
    std::fs::create_dir_all(dir).map_err(fail)?;
    let probe = dir.join(".gelcollapse-write-probe");
    crate::io::atomic::write_atomic(&probe, b"").map_err(fail)?;
    std::fs::remove_file(&probe).map_err(fail)
}

/// Runs the command.
pub fn execute(args: &RunArgs) -> Result<(), CliError> {
    let (config, out) = resolve_run(args)?;
    ensure_writable(&out)?;
    let p = &config.params;
    println!(
        "gelcollapse {}: phi0 = {}, U = {}, N = {}, t_end = {} t_s, solver {}",
        crate::io::summary::version(),
        p.phi0,
        p.u,
        p.cells,
        config.t_end,
        config.solver.kind.name()
    );
    let record = run(&config);
    let written = write_run(&record, &out).map_err(|e| CliError::Failed(e.to_string()))?;
    report(&record);
    println!("results in {} ({} files)", out.display(), written.len());
    match &record.failure {
        Some(f) => Err(CliError::Failed(format!(
            "run failed at t = {} t_s: {f} (outputs up to that time are in {})",
            f.t_reached,
            out.display()
        ))),
        None => Ok(()),
    }
}

/// Prints the headline numbers of a run.
fn report(r: &RunRecord) {
    let d = &r.derived;
    println!(
        "  zeta = {:.5} H, V_g = {:.5} v_s, tau_d = {:.5} t_s, h_inf = {:.5} H",
        d.zeta, d.V_g, d.tau_d, d.h_inf
    );
    match r.trajectory.delay_time {
        Some(td) => println!(
            "  T_d = {td:.5} t_s (theory a0 (1 - phi0/phi_m) tau_d = {:.5} t_s)\n    [{DELAY_CONVENTION}]",
            d.T_d_theory
        ),
        None => println!("  T_d not reached (theory {:.5} t_s)", d.T_d_theory),
    }
    if let Some(l) = r.linear {
        println!(
            "  linear collapse: speed {:.5} H/t_s = {:.4} V_g, from {:.3} to {:.3} t_s",
            l.speed,
            l.speed / d.V_g,
            l.start,
            l.end
        );
    }
    println!(
        "  h(t = {:.4}) = {:.5} H, mass error {:.2e}, {} steps, {:.3} s",
        r.trajectory.t_last(),
        r.trajectory.h_last(),
        r.mass_error,
        r.stats.steps,
        r.stats.wall_s
    );
}
