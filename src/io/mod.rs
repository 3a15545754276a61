//! Outputs: every file is written atomically (temporary file, then rename).

pub mod atomic;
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

/// Writes every output of a run into `dir` (created if missing): summary.json, interface.csv,
/// profiles.csv, velocity.csv, material_cells.csv (on the material grid), interface.png/.svg (on a log time axis if `log_time`),
/// profiles.png/.svg. Returns the files written.
pub fn write_run(
    record: &RunRecord,
    dir: &Path,
    log_time: bool,
) -> Result<Vec<PathBuf>, OutputError> {
    std::fs::create_dir_all(dir).map_err(at(dir))?;
    let file = |name: &str| dir.join(name);
    let mut written = Vec::new();
    let p = file("interface.csv");
    tables::write_interface(record, &p).map_err(at(&p))?;
    written.push(p);
    let p = file("profiles.csv");
    tables::write_profiles(record, &p).map_err(at(&p))?;
    written.push(p);
    let p = file("velocity.csv");
    tables::write_velocity(record, &p).map_err(at(&p))?;
    written.push(p);
    let p = file("material_cells.csv");
    if tables::write_material_cells(record, &p).map_err(at(&p))? {
        written.push(p);
    }
    let p = file("interface.png");
    chart::render(&run_plots::interface_chart(record, log_time), &p).map_err(at(&p))?;
    written.extend([p.with_extension("svg"), p]);
    let p = file("profiles.png");
    chart::render(&run_plots::profiles_chart(record), &p).map_err(at(&p))?;
    written.extend([p.with_extension("svg"), p]);
    // The summary last: its presence says the rest is complete.
    let p = file("summary.json");
    summary::write_summary(record, &p).map_err(at(&p))?;
    written.push(p);
    Ok(written)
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
