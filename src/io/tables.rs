//! CSV outputs, one header row each, natural units (README, "Outputs"); loadable in one line,
//! e.g. `numpy.genfromtxt(path, delimiter=",", names=True)` or `pandas.read_csv(path)`.

use super::atomic::write_atomic_with;
use crate::discretisation::Grid;
use crate::observables::scaled_height;
use crate::simulation::RunRecord;
use std::io;
use std::path::Path;

/// Most rows of `interface.csv`: longer traces are thinned evenly (first and last rows kept).
pub const MAX_INTERFACE_ROWS: usize = 20_000;

/// `interface.csv`: `t,h,h_scaled` after every solver step (thinned to at most
/// [`MAX_INTERFACE_ROWS`]); t in t_s, h in H, h_scaled = (h - h_inf)/(H - h_inf).
pub fn write_interface(record: &RunRecord, path: &Path) -> io::Result<()> {
    let trace = &record.trajectory.interface;
    let h_inf = record.derived.h_inf;
    let stride = trace.len().div_ceil(MAX_INTERFACE_ROWS).max(1);
    write_atomic_with(path, |w| {
        writeln!(w, "t,h,h_scaled")?;
        for (i, &(t, h)) in trace.iter().enumerate() {
            if i % stride == 0 || i + 1 == trace.len() {
                writeln!(w, "{t:.10e},{h:.10e},{:.10e}", scaled_height(h, h_inf))?;
            }
        }
        Ok(())
    })
}

/// `profiles.csv`: `t,z,phi` at every output time and cell centre (t in t_s, z in H).
pub fn write_profiles(record: &RunRecord, path: &Path) -> io::Result<()> {
    let grid = Grid::new(record.config.params.cells);
    write_atomic_with(path, |w| {
        writeln!(w, "t,z,phi")?;
        for s in &record.trajectory.snapshots {
            for (k, &p) in s.phi.iter().enumerate() {
                writeln!(w, "{:.10e},{:.10e},{p:.10e}", s.t, grid.centre(k))?;
            }
        }
        Ok(())
    })
}

/// `velocity.csv`: `t,z,v_c` at every output time and face, walls included (v_c in v_s).
pub fn write_velocity(record: &RunRecord, path: &Path) -> io::Result<()> {
    let grid = Grid::new(record.config.params.cells);
    write_atomic_with(path, |w| {
        writeln!(w, "t,z,v_c")?;
        for s in &record.trajectory.snapshots {
            for (i, &v) in s.v.iter().enumerate() {
                writeln!(w, "{:.10e},{:.10e},{v:.10e}", s.t, grid.face(i))?;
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
            let line: Vec<String> = columns.iter().map(|c| format!("{:.10e}", c[r])).collect();
            writeln!(w, "{}", line.join(","))?;
        }
        Ok(())
    })
}
