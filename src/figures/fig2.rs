//! Fig. 2 for phi0 = 0.25, U = 30: (a) phi/phi0 against z/H at times 0.3 t_s apart; (b) the colloid
//! flux J_c/(V_g phi0) and phi/phi0 against (z - H)/zeta at early times (t = 0, the creation of
//! debris at T_d, the linear collapse, and the paper's intermediate times).

use super::{render, write_csv, FigureError, FigureSettings};
use crate::discretisation::volume_balance::face_flux;
use crate::discretisation::Grid;
use crate::io::chart::{palette, Chart, LineStyle, Panel, Series};
use std::path::{Path, PathBuf};

/// The paper's intermediate times of Fig. 2b \[t_s\].
pub const INTERMEDIATE_TIMES: [f64; 8] = [0.02, 0.04, 0.07, 0.09, 0.13, 0.15, 0.5, 0.75];

/// Times of Fig. 2b besides T_d: 0, the intermediate times, and 1.0 (linear collapse) \[t_s\].
pub fn early_times() -> Vec<f64> {
    let mut t = vec![0.0];
    t.extend(INTERMEDIATE_TIMES);
    t.push(1.0);
    t
}

/// Runs the default case and writes fig2a.{csv,png,svg} and fig2b_flux.csv, fig2b_phi.csv,
/// fig2b.{png,svg}.
pub fn make(settings: &FigureSettings, dir: &Path) -> Result<Vec<PathBuf>, FigureError> {
    let t_end: f64 = if settings.quick { 1.2 } else { 3.9 };
    let profile_times: Vec<f64> = (0..=((t_end / 0.3).round() as usize))
        .map(|k| 0.3 * k as f64)
        .collect();
    let mut times = profile_times.clone();
    times.extend(early_times());
    let records = settings.run_all("2", &[settings.case(0.25, 30.0, t_end, times)])?;
    let r = &records[0];
    let grid = Grid::new(r.config.params.cells);
    let phi0 = r.model.phi0;
    let mut files = Vec::new();

    // (a) profiles every 0.3 t_s.
    let snaps: Vec<_> = r
        .trajectory
        .snapshots
        .iter()
        .filter(|s| profile_times.iter().any(|&t| (t - s.t).abs() < 1e-9))
        .collect();
    let mut rows = Vec::new();
    let mut series = Vec::new();
    for (i, s) in snaps.iter().enumerate() {
        let pts: Vec<(f64, f64)> = s
            .phi
            .iter()
            .enumerate()
            .map(|(k, &p)| (grid.centre(k), p / phi0))
            .collect();
        rows.extend(
            pts.iter()
                .map(|&(z, y)| format!("{:.4},{z:.6e},{y:.8e}", s.t)),
        );
        let label = if i == 0 || i + 1 == snaps.len() {
            format!("t = {:.1} tₛ", s.t)
        } else {
            String::new()
        };
        series.push(Series::new(
            label,
            pts,
            palette(i, snaps.len()),
            LineStyle::Solid,
        ));
    }
    files.push(write_csv(
        &dir.join("fig2a.csv"),
        "t,z_over_H,phi_over_phi0",
        &rows,
    )?);
    let chart = Chart {
        title: format!(
            "Fig. 2a: φ₀ = 0.25, U = 30, profiles every 0.3 tₛ (N = {})",
            grid.cells
        ),
        panels: vec![Panel {
            x_label: "z / H".into(),
            y_label: "φ / φ₀".into(),
            series,
            x_range: Some((0.0, 1.0)),
            note: Some("light to dark: increasing time".into()),
            ..Panel::default()
        }],
        ..Chart::default()
    };
    files.extend(render(&chart, dir, "fig2a")?);

    // (b) flux and density near the top, in units of the screening length.
    let zeta = r.derived.zeta;
    let j_g = r.derived.V_g * phi0;
    let x_min = -12.0;
    // The creation of debris (the paper's triangles): the state at the measured T_d, from a
    // second run that ends there.
    let at_delay = match r.trajectory.delay_time {
        Some(td) => settings
            .run_all("2", &[settings.case(0.25, 30.0, td, vec![td])])?
            .pop()
            .and_then(|d| d.trajectory.snapshots.last().cloned()),
        None => None,
    };
    let mut early: Vec<&crate::observables::Snapshot> = r
        .trajectory
        .snapshots
        .iter()
        .filter(|s| early_times().iter().any(|&t| (t - s.t).abs() < 1e-9))
        .collect();
    if let Some(snap) = &at_delay {
        early.push(snap);
        early.sort_by(|a, b| a.t.total_cmp(&b.t));
    }
    let (mut flux_rows, mut phi_rows) = (Vec::new(), Vec::new());
    let (mut flux_series, mut phi_series) = (Vec::new(), Vec::new());
    for (i, s) in early.iter().enumerate() {
        let flux: Vec<(f64, f64)> = (1..grid.cells)
            .map(|f| {
                (
                    (grid.face(f) - 1.0) / zeta,
                    face_flux(&s.phi, &s.v, f) / j_g,
                )
            })
            .filter(|&(x, _)| x >= x_min)
            .collect();
        let dens: Vec<(f64, f64)> = (0..grid.cells)
            .map(|k| ((grid.centre(k) - 1.0) / zeta, s.phi[k] / phi0))
            .filter(|&(x, _)| x >= x_min)
            .collect();
        flux_rows.extend(
            flux.iter()
                .map(|&(x, y)| format!("{},{x:.6e},{y:.8e}", s.t)),
        );
        phi_rows.extend(
            dens.iter()
                .map(|&(x, y)| format!("{},{x:.6e},{y:.8e}", s.t)),
        );
        let is_delay = at_delay.as_ref().is_some_and(|d| d.t == s.t);
        let thick = s.t == 0.0 || s.t == 1.0 || is_delay;
        let label = if is_delay {
            format!("t = T_d = {:.4} tₛ (debris forms)", s.t)
        } else if thick {
            format!("t = {} tₛ", s.t)
        } else {
            String::new()
        };
        let style = if thick {
            LineStyle::SolidWithMarkers
        } else {
            LineStyle::Solid
        };
        let color = palette(i, early.len());
        flux_series.push(Series::new(label.clone(), flux, color, style));
        phi_series.push(Series::new(label, dens, color, style));
    }
    files.push(write_csv(
        &dir.join("fig2b_flux.csv"),
        "t,x_over_zeta,J_over_Jg",
        &flux_rows,
    )?);
    files.push(write_csv(
        &dir.join("fig2b_phi.csv"),
        "t,x_over_zeta,phi_over_phi0",
        &phi_rows,
    )?);
    let td = r.trajectory.delay_time.unwrap_or(f64::NAN);
    let panel = |title: &str, y: &str, series| Panel {
        title: title.into(),
        x_label: "(z − H) / ζ".into(),
        y_label: y.into(),
        series,
        x_range: Some((x_min, 0.0)),
        ..Panel::default()
    };
    let chart = Chart {
        title: format!(
            "Fig. 2b: early times t = 0, {:?}, 1 tₛ (T_d = {td:.3} tₛ), ζ = {zeta:.4} H",
            INTERMEDIATE_TIMES
        ),
        panels: vec![
            panel("colloid flux", "J_c / (V_g φ₀)", flux_series),
            panel("volume fraction", "φ / φ₀", phi_series),
        ],
        width: 1400,
        height: 600,
        ..Chart::default()
    };
    files.extend(render(&chart, dir, "fig2b")?);
    Ok(files)
}
