//! `gelcollapse run`: one case, its outputs, a short report on the terminal; with a progress
//! bar, checkpoints (`--checkpoint-every`, and on SIGINT/SIGTERM) and a log time axis for long
//! runs.

use super::args::RunArgs;
use super::config::is_long;
use super::folder;
use super::progress::Progress;
use super::CliError;
use crate::checkpoint::{Checkpoint, FILE_NAME};
use crate::io::summary::delay_convention_of;
use crate::io::write_run;
use crate::simulation::{run_with, Monitor, RunConfig, RunRecord, RunState, Start};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

/// Checks before the run (not after hours) that `dir` can be created and written.
pub fn ensure_writable(dir: &Path) -> Result<(), CliError> {
    let fail = |e: std::io::Error| {
        CliError::Input(format!(
            "output folder {} is not writable: {e}",
            dir.display()
        ))
    };
    std::fs::create_dir_all(dir).map_err(fail)?;
    // A name of this process alone (a fixed name made concurrent starts fail).
    static PROBES: AtomicUsize = AtomicUsize::new(0);
    let probe = dir.join(format!(
        ".gelcollapse-write-probe.{}-{}",
        std::process::id(),
        PROBES.fetch_add(1, Ordering::Relaxed)
    ));
    std::fs::write(&probe, b"").map_err(fail)?;
    std::fs::remove_file(&probe).map_err(fail)
}

/// Shortest wall time between periodic checkpoints \[s\] (1e-4 s livelocked).
pub const MIN_CHECKPOINT_EVERY: f64 = 1.0;
/// Longest wall time between periodic checkpoints \[s\] (a year).
pub const MAX_CHECKPOINT_EVERY: f64 = 3.2e7;

/// How a long run is watched.
#[derive(Clone, Debug)]
pub struct LongRun {
    /// Wall time between checkpoints, if periodic checkpoints are on.
    pub checkpoint_every: Option<Duration>,
    /// The checkpoint file.
    pub checkpoint: PathBuf,
    /// Draw the progress bar (on a terminal).
    pub progress: bool,
    /// The file at `checkpoint` is this run's own (resume): removed when the run completes.
    /// Otherwise only a checkpoint this process wrote is removed.
    pub owned: bool,
    /// Test hooks (hidden flags of `run`), off in every real run.
    pub test: TestHooks,
}

/// Test-only hooks of a run (the hidden flags `--checkpoint-every-steps` and
/// `--pause-after-step`): they let the tests of checkpoints and signals act on a step count
/// and on a line the program prints, never on the machine's speed. Steps are counted from the
/// start of this process's part of the run (a resumed run counts afresh).
#[derive(Clone, Copy, Debug, Default)]
pub struct TestHooks {
    /// A periodic checkpoint after every this many accepted steps.
    pub checkpoint_every_steps: Option<u64>,
    /// After this many accepted steps (and the checkpoint due there, if any), print
    /// [`PAUSED`] with the count on stderr and wait until a stop signal arrives, which then
    /// stops the run at that step.
    pub pause_after_step: Option<u64>,
}

/// The start of the line a run paused by [`TestHooks::pause_after_step`] prints on stderr.
pub const PAUSED: &str = "paused after step";

/// The signals a run has received, counted by a thread of their own (installed once per
/// process): the first one asks the run to stop; any later one is noted and changes nothing, so
/// that the shutdown always finishes writing the checkpoint and the outputs (a second Ctrl-C
/// that ended the program would leave a temporary file and no summary).
pub(crate) struct Signals {
    first: AtomicUsize,
    count: AtomicUsize,
}

impl Signals {
    /// The first signal received (0: none).
    pub(crate) fn first(&self) -> i32 {
        self.first.load(Ordering::SeqCst) as i32
    }

    /// How many signals came after the first.
    fn more(&self) -> usize {
        self.count.load(Ordering::SeqCst).saturating_sub(1)
    }
}

pub(crate) fn signal_flag() -> Result<&'static Signals, CliError> {
    static SIGNALS: OnceLock<Signals> = OnceLock::new();
    static INSTALLED: OnceLock<()> = OnceLock::new();
    let signals = SIGNALS.get_or_init(|| Signals {
        first: AtomicUsize::new(0),
        count: AtomicUsize::new(0),
    });
    if INSTALLED.get().is_none() {
        let mut iter = signal_hook::iterator::Signals::new(super::STOP_SIGNALS)
            .map_err(|e| CliError::Failed(format!("cannot install signal handler: {e}")))?;
        std::thread::spawn(move || {
            for sig in iter.forever() {
                let _ = signals.first.compare_exchange(
                    0,
                    sig as usize,
                    Ordering::SeqCst,
                    Ordering::SeqCst,
                );
                signals.count.fetch_add(1, Ordering::SeqCst);
            }
        });
        let _ = INSTALLED.set(());
    }
    Ok(signals)
}

/// " (2 more signals during the shutdown were noted and ignored ...)", or nothing.
fn ignored(signals: &Signals) -> String {
    match signals.more() {
        0 => String::new(),
        n => format!(
            " ({n} more signal{} during the shutdown {} noted and ignored: it finishes its writes)",
            if n == 1 { "" } else { "s" },
            if n == 1 { "was" } else { "were" }
        ),
    }
}

/// Progress bar, checkpoint timer and signals: writes periodic checkpoints while the run goes
/// on (every backend; auto's handover reaches the checkpoint through `Observer::on_handover`),
/// and stops it on a signal.
struct RunMonitor<'a> {
    progress: Progress,
    signals: &'a Signals,
    every: Option<Duration>,
    since: Instant,
    test: TestHooks,
    /// Accepted steps seen by this monitor.
    steps: u64,
    /// The time of the first state reported ([`Monitor::on_step`] reports the initial state
    /// of a fresh run too, which is no step).
    t_first: Option<f64>,
    out: &'a Path,
    path: &'a Path,
    /// A checkpoint was written by this process.
    wrote: bool,
    /// Why a checkpoint could not be written (ends the run).
    error: Option<String>,
}

impl Monitor for RunMonitor<'_> {
    fn on_step(&mut self, t: f64, phi: &[f64]) {
        self.progress.on_step(t, phi);
        match self.t_first {
            None => self.t_first = Some(t),
            Some(t0) if t > t0 => self.steps += 1,
            Some(_) => {}
        }
    }
    fn stop_requested(&mut self) -> bool {
        if self.test.pause_after_step == Some(self.steps) {
            self.test.pause_after_step = None;
            crate::warn_line!("{PAUSED} {} (waiting for a stop signal)", self.steps);
            while self.signals.first() == 0 {
                std::thread::sleep(Duration::from_millis(5));
            }
        }
        self.signals.first() != 0 || self.error.is_some()
    }
    fn checkpoint_due(&mut self) -> bool {
        match self.test.checkpoint_every_steps {
            Some(k) => self.steps > 0 && self.steps % k == 0,
            None => self.every.is_some_and(|d| self.since.elapsed() >= d),
        }
    }
    fn checkpoint(&mut self, state: &RunState<'_>) {
        let written = Checkpoint::from_state(state, self.out)
            .and_then(|ck| ck.write(self.path).map_err(|e| e.to_string()));
        match written {
            Ok(()) => {
                self.wrote = true;
                crate::say!(
                    "  checkpoint at t = {:.6e} t_s ({} steps) -> {}",
                    state.t,
                    state.stats.steps,
                    self.path.display()
                );
            }
            Err(e) => {
                self.error = Some(format!(
                    "cannot write checkpoint {}: {e}",
                    self.path.display()
                ))
            }
        }
        self.since = Instant::now();
    }
}

/// Runs `config` (from `start`, if continuing) into `out` under `opts`: stops for every
/// checkpoint, writes it, continues from it (so a checkpointing run takes exactly the path a
/// resumed one takes), and on a signal writes the checkpoint and partial outputs and returns
/// [`CliError::Interrupted`]. The complete outputs are written at the end, the checkpoint
/// then removed.
pub fn drive(
    config: &RunConfig,
    out: &Path,
    mut start: Option<Start>,
    opts: &LongRun,
) -> Result<(), CliError> {
    let signals = signal_flag()?;
    let mut owned = opts.owned;
    loop {
        let t0 = start.as_ref().map_or(0.0, |s| s.t);
        let mut monitor = RunMonitor {
            progress: Progress::new(t0, config.t_end, opts.progress),
            signals,
            every: opts.checkpoint_every,
            since: Instant::now(),
            test: opts.test,
            steps: 0,
            t_first: None,
            out,
            path: &opts.checkpoint,
            wrote: false,
            error: None,
        };
        let record = run_with(config, start.take(), &mut monitor);
        monitor.progress.finish();
        owned |= monitor.wrote;
        if let Some(e) = monitor.error {
            return Err(CliError::Failed(e));
        }
        let sig = signals.first();
        if record.stopped {
            let t = record.trajectory.t_last();
            let ck = Checkpoint::from_record(&record, out).map_err(CliError::Failed)?;
            ck.write(&opts.checkpoint).map_err(|e| {
                CliError::Failed(format!(
                    "cannot write checkpoint {}: {e}",
                    opts.checkpoint.display()
                ))
            })?;
            owned = true;
            if sig != 0 {
                let kept = write_partial(&record, out, Some(&opts.checkpoint))?;
                let name = signal_name(sig);
                return Err(CliError::Interrupted {
                    signal: sig,
                    message: format!(
                        "interrupted by {name} at t = {t} t_s after {} steps; checkpoint written to \
                         {}; {kept}; continue with: gelcollapse resume {}{}",
                        record.stats.steps,
                        opts.checkpoint.display(),
                        opts.checkpoint.display(),
                        ignored(signals)
                    ),
                });
            }
            crate::say!(
                "  checkpoint at t = {t:.6e} t_s ({} steps) -> {}",
                record.stats.steps,
                opts.checkpoint.display()
            );
            start = Some(Start::from_record(record));
            continue;
        }
        let written = write_run(&record, out, is_long(config.t_end))
            .map_err(|e| CliError::Failed(e.to_string()))?;
        // Only a checkpoint of this run, recognised by its header (the path was
        // removed even when no checkpoint had been written there).
        if owned && crate::cli::folder::is_checkpoint_file(&opts.checkpoint) {
            let _ = std::fs::remove_file(&opts.checkpoint);
        }
        report(&record);
        crate::say!("results in {} ({} files)", out.display(), written.len());
        return match &record.failure {
            Some(f) => Err(CliError::Failed(format!(
                "run failed at t = {} t_s: {f} (outputs up to that time are in {})",
                f.t_reached,
                out.display()
            ))),
            None => Ok(()),
        };
    }
}

use super::signal_name;

/// The outputs of a run stopped by a signal, with a summary.json of `"status": "interrupted"`,
/// the checkpoint (if one was written) and the time reached, swapped in as a whole as
/// [`write_run`]'s are. A finished run's outputs in `out` (completed or failed, of these inputs
/// or, after `--force`, of others) are kept instead: they are complete, and the checkpoint holds
/// the rest of this one. Returns what the folder now holds, for the message.
fn write_partial(
    record: &RunRecord,
    out: &Path,
    checkpoint: Option<&Path>,
) -> Result<String, CliError> {
    if let Some(status) = folder::finished_run(out) {
        return Ok(format!(
            "the {status} run's outputs in {} are kept as they were",
            out.display()
        ));
    }
    let mut summary = crate::io::summary::summary(record);
    if let Some(checkpoint) = checkpoint {
        let ck = std::path::absolute(checkpoint).unwrap_or_else(|_| checkpoint.to_path_buf());
        summary["results"]["checkpoint"] = serde_json::Value::from(ck.display().to_string());
        summary["results"]["resume_with"] =
            serde_json::Value::from(format!("gelcollapse resume {}", ck.display()));
    }
    crate::io::write_run_with_summary(record, out, is_long(record.config.t_end), &summary)
        .map_err(|e| CliError::Failed(e.to_string()))?;
    Ok(format!(
        "the outputs up to then are in {} (status \"interrupted\")",
        out.display()
    ))
}

/// The watch options of `run` from its flags.
pub fn long_run_options(
    every: Option<f64>,
    checkpoint: Option<PathBuf>,
    no_progress: bool,
    out: &Path,
) -> Result<LongRun, CliError> {
    Ok(LongRun {
        checkpoint_every: checkpoint_interval(every)?,
        checkpoint: checkpoint.unwrap_or_else(|| out.join(FILE_NAME)),
        progress: !no_progress,
        owned: false,
        test: TestHooks::default(),
    })
}

/// `--checkpoint-every` as a duration: [`MIN_CHECKPOINT_EVERY`] to [`MAX_CHECKPOINT_EVERY`]
/// seconds (1e300 panicked converting to a Duration, 1e-4 livelocked).
pub fn checkpoint_interval(every: Option<f64>) -> Result<Option<Duration>, CliError> {
    Ok(match every {
        None => None,
        Some(s) if (MIN_CHECKPOINT_EVERY..=MAX_CHECKPOINT_EVERY).contains(&s) => Some(
            Duration::try_from_secs_f64(s)
                .map_err(|e| CliError::Input(format!("invalid `checkpoint_every` = {s}: {e}")))?,
        ),
        Some(s) => {
            return Err(CliError::Input(format!(
                "invalid `checkpoint_every` = {}: must be {MIN_CHECKPOINT_EVERY} <= \
                 checkpoint_every <= {MAX_CHECKPOINT_EVERY:e} [s of wall time]",
                crate::physics::scales::compact(s)
            )))
        }
    })
}

/// Runs the command.
pub fn execute(args: &RunArgs) -> Result<(), CliError> {
    let file = super::config::ConfigFile::load_optional(args.config.as_ref())?;
    let solver = args.integrator.solver.or(file.solver);
    let choice = super::default_grid::choose(&args.case.physics, &file, solver);
    let mut args = args.clone();
    args.case.physics.grid = Some(choice.grid);
    let args = &args;
    let (config, out) = super::config::resolve_run_with(args, file)?;
    let mut opts = long_run_options(
        args.checkpoint_every,
        args.checkpoint.clone(),
        args.no_progress,
        &out,
    )?;
    opts.test = TestHooks {
        checkpoint_every_steps: args.checkpoint_every_steps.filter(|&k| k > 0),
        pause_after_step: args.pause_after_step,
    };
    // --force over a checkpoint at the path: this run takes it over (and removes it at the end).
    opts.owned = args.force && folder::is_checkpoint_file(&opts.checkpoint);
    super::config::check_output_size(
        &config,
        args.allow_large_output,
        ", or pass --allow-large-output",
    )?;
    folder::check_checkpoint_path(
        &opts.checkpoint,
        &out,
        args.config.as_deref(),
        &config,
        args.force,
    )?;
    // Installed before the folder is claimed: a signal from then on stops the run with what is
    // kept, never the default way (no checkpoint, no word).
    signal_flag()?;
    let _checkpoint_lock = folder::lock_checkpoint(&opts.checkpoint, &out, "run")?;
    let _lock = folder::lock(&out, "run")?;
    folder::claim(
        &out,
        &config,
        args.force,
        "choose another --out, or pass --force to replace it",
        args.config.as_deref().as_slice(),
    )?;
    let p = &config.params;
    for w in ignored_flags(args, &config) {
        crate::warn_line!("warning: {w}");
    }
    let scales = crate::physics::DerivedScales::new(&crate::physics::Model::new(p));
    let resolution = scales.zeta * p.cells as f64;
    // The material grid's coarsest cells, at the bottom, are about DEFAULT_GRADING / N thick.
    let coarsest = crate::discretisation::material::DEFAULT_GRADING;
    if p.grid == crate::physics::GridKind::Material && resolution < 2.0 * coarsest {
        crate::warn_line!(
            "warning: the screening length spans {:.2} of the material grid's coarsest cells \
             (zeta < 2 x 3/N, docs/model.md \"The material grid\"): h(t) is then off by more \
             than about 1e-5 H, and where colloids land (on the bed, on the falling gel) a cell \
             may be packed to phi_m, which stops the run with that error; use --cells >= {}",
            resolution / coarsest,
            (2.0 * coarsest / scales.zeta).ceil()
        );
    } else if p.grid == crate::physics::GridKind::Fixed && resolution < 4.0 {
        crate::warn_line!(
            "warning: the screening length spans {resolution:.2} cells (zeta/dz < 4): the top and \
             bottom layers are unresolved; use --cells >= {}",
            (4.0 / scales.zeta).ceil()
        );
    }
    crate::say!(
        "gelcollapse {}: phi0 = {}, U = {}, N = {}, t_end = {} t_s, solver {}, {}",
        crate::io::summary::version(),
        p.phi0,
        p.u,
        p.cells,
        crate::physics::scales::compact(config.t_end),
        config.solver.kind.name(),
        match p.grid {
            crate::physics::GridKind::Material => "material grid".to_string(),
            crate::physics::GridKind::Fixed =>
                format!("fixed grid, transport {}", p.transport_scheme().label()),
        }
    );
    if let Some(why) = &choice.reason {
        crate::say!("  grid: {} ({why})", p.grid.name());
    }
    drive(&config, &out, None, &opts)
}

/// Flags given that the run does not use (they were ignored silently).
pub fn ignored_flags(args: &RunArgs, config: &RunConfig) -> Vec<String> {
    use crate::integrators::SolverKind;
    let mut w = Vec::new();
    if matches!(config.solver.kind, SolverKind::Ida | SolverKind::Cvode) {
        let s = &args.integrator;
        for (flag, given) in [("--dt", s.dt.is_some()), ("--cfl", s.cfl.is_some())] {
            if given {
                w.push(format!(
                    "{flag} is ignored by --solver {} (its step is error-controlled: set \
                     --rtol/--atol); it applies to --solver explicit and auto",
                    config.solver.kind.name()
                ));
            }
        }
    }
    if args.log_times.is_some() && args.case.times.is_some() {
        w.push("--log-times is ignored: --times gives the output times".into());
    }
    if args.integrator.dt.is_some() && args.integrator.cfl.is_some() {
        w.push("--cfl is ignored: --dt fixes the explicit step".into());
    }
    w
}

/// Prints the headline numbers of a run.
pub fn report(r: &RunRecord) {
    let d = &r.derived;
    crate::say!(
        "  zeta = {:.5} H, V_g = {:.5} v_s, tau_d = {:.5} t_s, h_inf = {:.5} H",
        d.zeta,
        d.V_g,
        d.tau_d,
        d.h_inf
    );
    match r.trajectory.delay_time {
        Some(td) => crate::say!(
            "  T_d = {td:.5} t_s (theory a0 (1 - phi0/phi_m) tau_d = {:.5} t_s)\n    [{}]",
            d.T_d_theory,
            delay_convention_of(&r.config.params)
        ),
        None => crate::say!("  T_d not reached (theory {:.5} t_s)", d.T_d_theory),
    }
    if let Some(l) = r.linear {
        crate::say!(
            "  linear collapse: speed {:.5} H/t_s = {:.4} V_g, from {:.3} to {:.3} t_s",
            l.speed,
            l.speed / d.V_g,
            l.start,
            l.end
        );
    }
    if let Some(h) = &r.stats.handover {
        crate::say!(
            "  handover to IDA at t = {:.5} t_s after {} explicit steps ({:.3} s): {}",
            h.t,
            h.explicit_steps,
            h.explicit_wall_s,
            h.reason
        );
    }
    let growth = step_growth(&r.trajectory.interface);
    if growth.len() > 1 {
        let parts: Vec<String> = growth
            .iter()
            .map(|(t, dt)| format!("{dt:.2e} at t = {t:.0e}"))
            .collect();
        crate::say!("  step size: {} t_s", parts.join(", "));
    }
    if !r.stats.resumed_at.is_empty() {
        crate::say!(
            "  continued from checkpoints at t = {:?} t_s",
            r.stats.resumed_at
        );
    }
    crate::say!(
        "  h(t = {:.4}) = {:.5} H, mass error {:.2e}, {} steps (step {:.3e} to {:.3e} t_s), {:.3} s",
        r.trajectory.t_last(),
        r.trajectory.h_last(),
        r.mass_error,
        r.stats.steps,
        r.stats.min_step,
        r.stats.max_step,
        r.stats.wall_s
    );
}

/// The step size around each decade of t from 0.1 t_s: (t, median step of the 21 steps
/// around the first step after t), showing how an error-controlled solver's step grows once
/// the bed settles ("report how the step size grows").
pub fn step_growth(trace: &[(f64, f64)]) -> Vec<(f64, f64)> {
    let t_end = trace.last().map_or(0.0, |p| p.0);
    let mut out = Vec::new();
    let mut t = 0.1;
    while t <= t_end {
        let i = trace.partition_point(|p| p.0 < t).max(1);
        let (a, b) = (i.saturating_sub(10).max(1), (i + 11).min(trace.len()));
        let mut steps: Vec<f64> = (a..b).map(|k| trace[k].0 - trace[k - 1].0).collect();
        steps.sort_by(f64::total_cmp);
        if let Some(&m) = steps.get(steps.len() / 2) {
            out.push((t, m));
        }
        t *= 10.0;
    }
    out
}
