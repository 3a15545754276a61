//! `gelcollapse resume CHECKPOINT`: continues a run from its checkpoint into the same output
//! folder (issue 5). A truncated, corrupt or mismatched checkpoint is refused (exit 2).

use super::args::ResumeArgs;
use super::folder;
use super::run::{drive, long_run_options};
use super::CliError;
use crate::checkpoint::Checkpoint;

/// Runs the command.
pub fn execute(args: &ResumeArgs) -> Result<(), CliError> {
    super::run::checkpoint_interval(args.checkpoint_every)?;
    let ck = Checkpoint::read(&args.checkpoint).map_err(|e| CliError::Input(e.to_string()))?;
    let out = ck.out.clone();
    let mut opts = long_run_options(
        args.checkpoint_every,
        Some(args.checkpoint.clone()),
        args.no_progress,
        &out,
    )?;
    opts.owned = true;
    super::run::signal_flag()?;
    let _lock = folder::lock(&out, "resume")?;
    // The folder must still hold this run (issue 14: another run may have taken it since).
    folder::claim(
        &out,
        &ck.config,
        false,
        "this checkpoint's run cannot continue into it (move that folder away first)",
        &[],
    )?;
    let config = ck.config.clone();
    let p = &config.params;
    crate::say!(
        "gelcollapse {}: resuming phi0 = {}, U = {}, N = {}, solver {} at t = {} of {} t_s ({} \
         steps so far; the integrator restarts at order 1) into {}",
        crate::io::summary::version(),
        p.phi0,
        p.u,
        p.cells,
        config.solver.kind.name(),
        ck.t,
        config.t_end,
        ck.stats.steps,
        out.display()
    );
    drive(&config, &out, Some(ck.into_start()), &opts)
}
