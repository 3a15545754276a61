//! Runs the cases of a sweep in parallel (rayon), with a progress bar (indicatif), skipping the
//! cases an earlier, interrupted run of the same sweep already finished.

use super::grid::{Shard, SweepCase, SweepGrid};
use super::table;
use crate::io::atomic::write_atomic;
use crate::io::write_run;
use crate::simulation::{run, RunConfig};
use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

/// Why a sweep could not run.
#[derive(Debug, thiserror::Error)]
pub enum SweepError {
    /// Bad input (a case outside the allowed ranges, a folder holding another sweep, ...).
    #[error("{0}")]
    Input(String),
    /// A file could not be read or written.
    #[error("{0}")]
    Io(String),
}

/// How to run a sweep.
#[derive(Clone, Debug)]
pub struct SweepOptions {
    /// Output folder: `sweep.json`, `sweep.csv` and `cases/case-NNNNN/`.
    pub out: PathBuf,
    /// The slice of the grid to run.
    pub shard: Shard,
    /// Cases run at once.
    pub jobs: usize,
    /// Draw a progress bar (on a terminal only).
    pub progress: bool,
}

/// What a sweep did.
#[derive(Clone, Debug, PartialEq)]
pub struct SweepOutcome {
    /// Cases in this slice.
    pub cases: usize,
    /// Cases run now.
    pub ran: usize,
    /// Cases found finished and skipped.
    pub skipped: usize,
    /// Cases that failed (recorded in the table).
    pub failed: usize,
    /// The table written.
    pub table: PathBuf,
}

/// The name of the table a slice writes.
pub fn table_name(shard: Shard) -> String {
    if shard == Shard::ALL {
        "sweep.csv".to_string()
    } else {
        format!("sweep-shard-{}-of-{}.csv", shard.index, shard.count)
    }
}

fn read_summary(dir: &Path) -> Option<Value> {
    let text =
        crate::io::read::read_text_capped(&dir.join("summary.json"), crate::io::read::JSON_CAP)
            .ok()?;
    serde_json::from_str(&text).ok()
}

/// Whether `dir` holds a completed run of exactly `config`.
fn finished(dir: &Path, config: &RunConfig) -> bool {
    let Some(s) = read_summary(dir) else {
        return false;
    };
    let same = |pointer: &str, v: Value| s.pointer(pointer) == Some(&v);
    s.pointer("/results/status") == Some(&Value::from("completed"))
        && same(
            "/params",
            serde_json::to_value(&config.params).unwrap_or_default(),
        )
        && same(
            "/run/solver_settings",
            serde_json::to_value(&config.solver).unwrap_or_default(),
        )
        && same("/run/t_end", Value::from(config.t_end))
}

/// Writes `sweep.json` (the grid), refusing a folder that holds a different sweep.
fn claim_folder(grid: &SweepGrid, out: &Path) -> Result<(), SweepError> {
    let io = |e: std::io::Error| SweepError::Io(format!("cannot write to {}: {e}", out.display()));
    std::fs::create_dir_all(out.join("cases")).map_err(io)?;
    let definition = serde_json::to_value(grid).map_err(|e| SweepError::Io(e.to_string()))?;
    let path = out.join("sweep.json");
    if let Ok(text) = crate::io::read::read_text_capped(&path, crate::io::read::JSON_CAP) {
        let existing: Value = serde_json::from_str(&text).unwrap_or(Value::Null);
        if existing != definition {
            return Err(SweepError::Input(format!(
                "{} holds a different sweep (its sweep.json differs); choose another --out",
                out.display()
            )));
        }
        return Ok(());
    }
    let text =
        serde_json::to_string_pretty(&definition).map_err(|e| SweepError::Io(e.to_string()))?;
    write_atomic(&path, text.as_bytes()).map_err(io)
}

/// Validates every case of the grid; the error lists each invalid case.
pub fn validate_cases(cases: &[SweepCase]) -> Result<(), SweepError> {
    let bad: Vec<String> = cases
        .iter()
        .filter_map(|c| {
            c.config
                .validate()
                .err()
                .map(|e| format!("case {}: {e}", c.index))
        })
        .collect();
    if bad.is_empty() {
        Ok(())
    } else {
        Err(SweepError::Input(bad.join("\n")))
    }
}

/// Runs one case into its folder; returns whether it completed.
fn run_case(case: &SweepCase, dir: &Path) -> Result<bool, String> {
    let outcome = std::panic::catch_unwind(|| {
        // The case's folder is this case's alone: a run going on in it, or another run's
        // outputs there (`gelcollapse run --out` into it), is left alone and the case fails.
        use crate::folder::{holder, lock, Holder};
        let _lock = lock(dir, "sweep").map_err(|e| e.to_string())?;
        let id = crate::io::summary::run_id(&case.config);
        let other = match holder(dir) {
            Holder::Run { id: other, what } if other != id => Some(what),
            // A case killed while writing leaves files of no identified run: its own.
            Holder::Unknown(what) if !what.starts_with("files of an unidentified run") => {
                Some(what)
            }
            _ => None,
        };
        if let Some(what) = other {
            return Err(format!(
                "{} holds {what}, not this case's run: left alone (move it away, then run the \
                 sweep again)",
                dir.display()
            ));
        }
        // The outputs are written aside and swapped in (io::write_run): an earlier attempt's
        // files stay complete until this attempt's are.
        crate::io::atomic::clean_temporaries(dir);
        let record = run(&case.config);
        write_run(&record, dir, false).map_err(|e| e.to_string())?;
        Ok(record.failure.is_none())
    });
    match outcome {
        Ok(r) => r,
        Err(panic) => Err(format!(
            "panicked: {}",
            panic
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| panic.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_default()
        )),
    }
}

/// Runs the slice `options.shard` of `grid`; a failed case is recorded and the rest go on.
pub fn run_sweep(grid: &SweepGrid, options: &SweepOptions) -> Result<SweepOutcome, SweepError> {
    grid.bounded_len().map_err(SweepError::Input)?;
    let all = grid.cases().map_err(|e| SweepError::Input(e.to_string()))?;
    validate_cases(&all)?;
    claim_folder(grid, &options.out)?;
    let mine: Vec<&SweepCase> = all
        .iter()
        .filter(|c| options.shard.holds(c.index))
        .collect();
    let bar = if options.progress {
        ProgressBar::new(mine.len() as u64)
    } else {
        ProgressBar::hidden()
    };
    bar.set_style(
        ProgressStyle::with_template("{bar:30} {pos}/{len} cases [{elapsed_precise}] {msg}")
            .expect("valid template"),
    );
    let (running, failed, skipped) = (
        AtomicUsize::new(0),
        AtomicUsize::new(0),
        AtomicUsize::new(0),
    );
    let message = || {
        format!(
            "running {}, failed {}",
            running.load(Ordering::Relaxed),
            failed.load(Ordering::Relaxed)
        )
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(options.jobs.max(1))
        .build()
        .map_err(|e| SweepError::Io(e.to_string()))?;
    let rows: Vec<String> = pool.install(|| {
        mine.par_iter()
            .map(|case| {
                let dir = options.out.join("cases").join(case.folder());
                let row = if finished(&dir, &case.config) {
                    skipped.fetch_add(1, Ordering::Relaxed);
                    None
                } else {
                    running.fetch_add(1, Ordering::Relaxed);
                    bar.set_message(message());
                    let result = run_case(case, &dir);
                    running.fetch_sub(1, Ordering::Relaxed);
                    match result {
                        Ok(true) => None,
                        Ok(false) => {
                            failed.fetch_add(1, Ordering::Relaxed);
                            None
                        }
                        Err(msg) => {
                            failed.fetch_add(1, Ordering::Relaxed);
                            Some(table::row_without_summary(case.index, "failed", &msg))
                        }
                    }
                };
                bar.inc(1);
                bar.set_message(message());
                row.unwrap_or_else(|| match read_summary(&dir) {
                    Some(s) => table::row_from_summary(case.index, &s),
                    None => {
                        table::row_without_summary(case.index, "failed", "no summary.json written")
                    }
                })
            })
            .collect()
    });
    bar.finish_and_clear();
    let table = options.out.join(table_name(options.shard));
    let text = format!("{}\n{}\n", table::header(), rows.join("\n"));
    write_atomic(&table, text.as_bytes())
        .map_err(|e| SweepError::Io(format!("cannot write {}: {e}", table.display())))?;
    let skipped = skipped.into_inner();
    Ok(SweepOutcome {
        cases: mine.len(),
        ran: mine.len() - skipped,
        skipped,
        failed: failed.into_inner(),
        table,
    })
}
