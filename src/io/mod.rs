//! Outputs: every file is written atomically (temporary file, then rename).

pub mod atomic;
pub mod cache;
pub mod chart;
pub mod read;
pub mod run_plots;
pub mod summary;
pub mod tables;

use crate::simulation::RunRecord;
use std::path::{Path, PathBuf};

/// A failure to write one output file.
#[derive(Debug, thiserror::Error)]
#[error("cannot write {path}: {source}")]
pub struct OutputError {
    /// The file.
    pub path: PathBuf,
    /// Why.
    #[source]
    pub source: Box<dyn std::error::Error + Send + Sync>,
}

fn at<E: std::error::Error + Send + Sync + 'static>(
    path: &Path,
) -> impl FnOnce(E) -> OutputError + '_ {
    move |e| OutputError {
        path: path.to_path_buf(),
        source: Box::new(e),
    }
}

/// The output files of a run besides `summary.json` ([`write_run`]).
pub const RUN_OUTPUTS: &[&str] = &[
    "interface.csv",
    "profiles.csv",
    "velocity.csv",
    "material_cells.csv",
    "interface.png",
    "interface.svg",
    "profiles.png",
    "profiles.svg",
];

/// Writes every output of a run into `dir` (created if missing): summary.json, interface.csv,
/// profiles.csv, velocity.csv, material_cells.csv (on the material grid), interface.png/.svg
/// (on a log time axis if `log_time`), profiles.png/.svg. Returns the files written.
///
/// The new set is written aside first ([`Staging`]) and swapped in only once every file of it
/// is complete: a failure on the way (a full disk) leaves the folder's previous outputs as they
/// were, and no file of the previous set outlives the swap.
pub fn write_run(
    record: &RunRecord,
    dir: &Path,
    log_time: bool,
) -> Result<Vec<PathBuf>, OutputError> {
    write_run_with_summary(record, dir, log_time, &summary::summary(record))
}

/// [`write_run`] with the given summary.json content ([`summary::summary`] with fields added).
pub fn write_run_with_summary(
    record: &RunRecord,
    dir: &Path,
    log_time: bool,
    summary_value: &serde_json::Value,
) -> Result<Vec<PathBuf>, OutputError> {
    std::fs::create_dir_all(dir).map_err(at(dir))?;
    let stage = Staging::new(dir).map_err(at(dir))?;
    let file = |name: &str| stage.path().join(name);
    let p = file("interface.csv");
    tables::write_interface(record, &p).map_err(at(&p))?;
    let p = file("profiles.csv");
    tables::write_profiles(record, &p).map_err(at(&p))?;
    let p = file("velocity.csv");
    tables::write_velocity(record, &p).map_err(at(&p))?;
    let p = file("material_cells.csv");
    tables::write_material_cells(record, &p).map_err(at(&p))?;
    let p = file("interface.png");
    chart::render(&run_plots::interface_chart(record, log_time), &p).map_err(at(&p))?;
    let p = file("profiles.png");
    chart::render(&run_plots::profiles_chart(record), &p).map_err(at(&p))?;
    let p = file("summary.json");
    summary::write_summary_value(summary_value, &p).map_err(at(&p))?;
    stage.swap_in(RUN_OUTPUTS, "summary.json")
}

/// A hidden folder inside an output folder where a complete set of outputs is written before it
/// replaces the folder's current set ([`Staging::swap_in`]). Named like a temporary file
/// (`.gelcollapse-new.PID.tmp`): removed when dropped, and by the next writer into the folder
/// if its process died ([`atomic::clean_temporaries`]).
#[derive(Debug)]
pub struct Staging {
    dir: PathBuf,
    path: PathBuf,
}

impl Staging {
    /// Creates the staging folder of this process inside `dir` (emptied if it exists).
    pub fn new(dir: &Path) -> std::io::Result<Self> {
        let path = dir.join(format!(".gelcollapse-new.{}.tmp", std::process::id()));
        if std::fs::symlink_metadata(&path).is_ok() {
            std::fs::remove_dir_all(&path)?;
        }
        std::fs::create_dir(&path)?;
        Ok(Self {
            dir: dir.to_path_buf(),
            path,
        })
    }

    /// The staging folder.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Moves the staged files of `family`, then `last` (the file whose presence says the set is
    /// complete), into the output folder. The old `last` goes first, so that a kill half-way
    /// leaves a folder that reads as incomplete, never an old summary beside new tables; every
    /// file of `family` the new set does not hold is removed (no plot outlives its data). Only
    /// renames and removals within one file system happen here: nothing fails for want of
    /// space. Returns the files now in place, `last` last.
    pub fn swap_in(self, family: &[&str], last: &str) -> Result<Vec<PathBuf>, OutputError> {
        let staged: Vec<&str> = family
            .iter()
            .copied()
            .filter(|n| self.path.join(n).is_file())
            .collect();
        let target = |n: &str| self.dir.join(n);
        let old = target(last);
        match std::fs::remove_file(&old) {
            Err(e) if e.kind() != std::io::ErrorKind::NotFound => return Err(at(&old)(e)),
            _ => {}
        }
        let mut written = Vec::new();
        for name in &staged {
            let p = target(name);
            std::fs::rename(self.path.join(name), &p).map_err(at(&p))?;
            written.push(p);
        }
        for name in family.iter().filter(|n| !staged.contains(n)) {
            let p = target(name);
            if std::fs::symlink_metadata(&p).is_ok_and(|m| m.is_file()) {
                std::fs::remove_file(&p).map_err(at(&p))?;
            }
        }
        let p = target(last);
        std::fs::rename(self.path.join(last), &p).map_err(at(&p))?;
        written.push(p);
        Ok(written)
    }
}

impl Drop for Staging {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.path);
    }
}

/// Writes `<stem>.csv`, `<stem>.png` (with its `.svg`) and `<stem>.json` into `dir` (created if
/// missing) with the three writers; returns the files written, the JSON last.
pub fn write_csv_plot_json<P: std::fmt::Display>(
    dir: &Path,
    stem: &str,
    csv: impl FnOnce(&Path) -> std::io::Result<()>,
    plot: impl FnOnce(&Path) -> Result<(), P>,
    json: impl FnOnce(&Path) -> std::io::Result<()>,
) -> Result<Vec<PathBuf>, String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
    let csv_path = dir.join(format!("{stem}.csv"));
    csv(&csv_path).map_err(|e| format!("cannot write {}: {e}", csv_path.display()))?;
    let png = dir.join(format!("{stem}.png"));
    plot(&png).map_err(|e| e.to_string())?;
    let js = dir.join(format!("{stem}.json"));
    json(&js).map_err(|e| format!("cannot write {}: {e}", js.display()))?;
    Ok(vec![csv_path, png.with_extension("svg"), png, js])
}
