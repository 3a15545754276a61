//! `gelcollapse resume CHECKPOINT`: continues a run from its checkpoint into its output folder:
//! the folder the checkpoint records, or the one the checkpoint now lies in if the
//! run's folder was moved (`output_folder`). A truncated, corrupt or mismatched checkpoint
//! is refused (exit 2).

use super::args::ResumeArgs;
use super::folder;
use super::run::{drive, long_run_options};
use super::CliError;
use crate::checkpoint::{Checkpoint, FILE_NAME};
use std::path::{Path, PathBuf};

/// Where the run of checkpoint `ck`, read from `path`, continues: the output folder it records,
/// unless the checkpoint lies in another folder that is this run's own (its manifest names
/// this run, or it is the run's default `checkpoint.gck` and the recorded folder no longer
/// holds this run): the run's folder was moved, and it continues there, never in the old
/// place.
fn output_folder(path: &Path, ck: &Checkpoint) -> PathBuf {
    let here = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    if folder::same_file(&here, &ck.out) {
        return ck.out.clone();
    }
    let id = crate::io::summary::run_id(&ck.config);
    let holds_run = |dir: &Path| matches!(folder::holder(dir), folder::Holder::Run { id: other, .. } if other == id);
    let manifest_names_it = folder::manifest_run_id(&here).is_some_and(|m| m == id);
    let default_name = path.file_name().is_some_and(|n| n == FILE_NAME);
    if manifest_names_it || (default_name && !holds_run(&ck.out)) {
        std::path::absolute(&here).unwrap_or(here)
    } else {
        ck.out.clone()
    }
}

/// Runs the command.
pub fn execute(args: &ResumeArgs) -> Result<(), CliError> {
    super::run::checkpoint_interval(args.checkpoint_every)?;
    let ck = Checkpoint::read(&args.checkpoint).map_err(|e| CliError::Input(e.to_string()))?;
    let out = output_folder(&args.checkpoint, &ck);
    if out != ck.out {
        crate::say!(
            "the run's folder was moved: resuming into {}, where its checkpoint is (it was {})",
            out.display(),
            ck.out.display()
        );
    }
    let mut opts = long_run_options(
        args.checkpoint_every,
        Some(args.checkpoint.clone()),
        args.no_progress,
        &out,
    )?;
    opts.owned = true;
    super::run::signal_flag()?;
    let _checkpoint_lock = folder::lock_checkpoint(&opts.checkpoint, &out, "resume")?;
    let _lock = folder::lock(&out, "resume")?;
    // The folder must still hold this run (another run may have taken it since).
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
