//! CSV outputs, one header row each, natural units (docs/guide/outputs.md); loadable in one line,
//! e.g. `numpy.genfromtxt(path, delimiter=",", names=True)` or `pandas.read_csv(path)`.

use super::atomic::write_atomic_with;
use crate::discretisation::Grid;
use crate::observables::{scaled_height, Snapshot};
use crate::simulation::RunRecord;
use std::io;
use std::path::Path;

/// `x` if finite, else the error that stops the table from being written (no CSV may
/// hold NaN or inf; the file is left as it was).
fn finite(x: f64, column: &str, row: usize) -> io::Result<f64> {
    if x.is_finite() {
        Ok(x)
    } else {
        Err(io::Error::new(
            io::ErrorKind::InvalidData,
            format!("the computed {column} is {x} in row {row}: not written (a result that is not a number is no result)"),
        ))
    }
}

/// Most rows of `interface.csv`: longer traces are thinned evenly (first and last rows kept).
pub const MAX_INTERFACE_ROWS: usize = 20_000;

/// `interface.csv`: `t,h,h_scaled` after every solver step (thinned to at most
/// [`MAX_INTERFACE_ROWS`], the output times always kept); t in t_s, h in H,
/// h_scaled = (h - h_inf)/(H - h_inf).
pub fn write_interface(record: &RunRecord, path: &Path) -> io::Result<()> {
    let trace = &record.trajectory.interface;
    let h_inf = record.derived.h_inf;
    let stride = trace.len().div_ceil(MAX_INTERFACE_ROWS).max(1);
    // Snapshots are in time order: a binary search per row, not a scan of every output time.
    let outputs: Vec<f64> = record.trajectory.snapshots.iter().map(|s| s.t).collect();
    let is_output = |t: f64| outputs.binary_search_by(|o| o.total_cmp(&t)).is_ok();
    write_atomic_with(path, |w| {
        writeln!(w, "t,h,h_scaled")?;
        for (i, &(t, h)) in trace.iter().enumerate() {
            if i % stride == 0 || i + 1 == trace.len() || is_output(t) {
                let hs = finite(scaled_height(h, h_inf), "h_scaled", i)?;
                let (t, h) = (finite(t, "t", i)?, finite(h, "h", i)?);
                writeln!(w, "{t:.10e},{h:.10e},{hs:.10e}")?;
            }
        }
        Ok(())
    })
}

/// `profiles.csv`: `t,z,phi` at every output time and cell centre (t in t_s, z in H).
pub fn write_profiles(record: &RunRecord, path: &Path) -> io::Result<()> {
    write_snapshots(record, path, "phi", |s| &s.phi, Grid::centre)
}

/// `velocity.csv`: `t,z,v_c` at every output time and face, walls included (v_c in v_s).
pub fn write_velocity(record: &RunRecord, path: &Path) -> io::Result<()> {
    write_snapshots(record, path, "v_c", |s| &s.v, Grid::face)
}

/// The material grid's own cells at every output time: `t,cell,z_bottom,z_top,phi` rows
/// (heights \[H\], times \[t_s\]); false (and nothing written) on the fixed grid.
pub fn write_material_cells(record: &RunRecord, path: &Path) -> io::Result<bool> {
    let snapshots = &record.trajectory.snapshots;
    if snapshots.iter().all(|s| s.material.is_none()) {
        return Ok(false);
    }
    write_atomic_with(path, |w| {
        writeln!(w, "t,cell,z_bottom,z_top,phi")?;
        for s in snapshots {
            let Some(m) = &s.material else { continue };
            for (k, (f, &phi)) in m.faces.windows(2).zip(&m.phi).enumerate() {
                let phi = finite(phi, "phi", k)?;
                writeln!(w, "{:.10e},{k},{:.15e},{:.15e},{phi:.10e}", s.t, f[0], f[1])?;
            }
        }
        Ok(())
    })?;
    Ok(true)
}

/// `t,z,<name>` rows of every snapshot's `values`, at heights `z(grid, index)`.
fn write_snapshots(
    record: &RunRecord,
    path: &Path,
    name: &'static str,
    values: impl Fn(&Snapshot) -> &[f64],
    z: impl Fn(&Grid, usize) -> f64,
) -> io::Result<()> {
    let grid = Grid::new(record.config.params.cells);
    write_atomic_with(path, |w| {
        writeln!(w, "t,z,{name}")?;
        for s in &record.trajectory.snapshots {
            for (k, &x) in values(s).iter().enumerate() {
                let x = finite(x, name, k)?;
                writeln!(w, "{:.10e},{:.10e},{x:.10e}", s.t, z(&grid, k))?;
            }
        }
        Ok(())
    })
}

/// Any table of named columns (equal lengths), e.g. the t = 0 velocity check.
pub fn write_columns(path: &Path, names: &[&str], columns: &[&[f64]]) -> io::Result<()> {
    write_atomic_with(path, |w| {
        writeln!(w, "{}", names.join(","))?;
        let rows = columns.first().map_or(0, |c| c.len());
        for r in 0..rows {
            let line = columns
                .iter()
                .zip(names)
                .map(|(c, name)| finite(c[r], name, r).map(|x| format!("{x:.10e}")))
                .collect::<io::Result<Vec<String>>>()?;
            writeln!(w, "{}", line.join(","))?;
        }
        Ok(())
    })
}
