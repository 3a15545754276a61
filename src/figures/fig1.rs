//! Fig. 1: scaled interface height (h - h_inf)/(H - h_inf) against t/t_s for several phi0 and U,
//! with dashed linear guides of slope (1 - phi0/phi_m)^-1 V_g (the linear-regime speed in the
//! scaled coordinate, docs/model.md "Observables").

use super::{render, write_csv, FigureError, FigureSettings};
use crate::io::chart::{palette, Chart, LineStyle, Panel, Series};
use crate::observables::{h_at, scaled_height};
use std::path::{Path, PathBuf};

/// The (phi0, U) cases of Fig. 1 and its end time \[t_s\].
pub fn cases(quick: bool) -> (Vec<f64>, Vec<f64>, f64) {
    if quick {
        (vec![0.15, 0.3], vec![10.0, 30.0], 3.0)
    } else {
        (vec![0.1, 0.2, 0.3, 0.4], vec![10.0, 30.0, 50.0], 8.0)
    }
}

/// Runs the cases and writes fig1.csv, fig1.png, fig1.svg.
pub fn make(settings: &FigureSettings, dir: &Path) -> Result<Vec<PathBuf>, FigureError> {
    let (phis, us, t_end) = cases(settings.quick);
    let configs: Vec<_> = phis
        .iter()
        .flat_map(|&p| us.iter().map(move |&u| (p, u)))
        .map(|(p, u)| settings.case(p, u, t_end, vec![]))
        .collect();
    let records = settings.run_all("1", &configs)?;
    let samples = 400;
    let mut rows = Vec::new();
    let mut series = Vec::new();
    for r in &records {
        let (p, u) = (r.config.params.phi0, r.config.params.u);
        let h_inf = r.derived.h_inf;
        let points: Vec<(f64, f64)> = (0..=samples)
            .map(|j| {
                let t = t_end * j as f64 / samples as f64;
                (t, scaled_height(h_at(&r.trajectory.interface, t), h_inf))
            })
            .collect();
        for &(t, hs) in &points {
            rows.push(format!("{p},{u},data,{t:.6e},{hs:.8e}"));
        }
        let phi_index = phis.iter().position(|&x| x == p).unwrap_or(0);
        let u_index = us.iter().position(|&x| x == u).unwrap_or(0);
        // Colour by phi0 (light to dark), line style by U.
        let (style, stride) = match u_index % 3 {
            0 => (LineStyle::Solid, 1),
            1 => (LineStyle::SolidWithMarkers, 10),
            _ => (LineStyle::Markers, 10),
        };
        series.push(Series::new(
            format!("φ₀ = {p}, U = {u}"),
            points.iter().copied().step_by(stride).collect(),
            palette(phi_index, phis.len()),
            style,
        ));
        // The guide: slope (1 - phi0/phi_m)^-1 V_g through the fitted linear regime.
        if u_index == us.len() / 2 {
            if let Some(l) = r.linear {
                let slope = r.derived.scaled_linear_speed;
                let t_mid = 0.5 * (l.start + l.end);
                let h_mid = scaled_height(h_at(&r.trajectory.interface, t_mid), h_inf);
                let t0 = (t_mid - (1.0 - h_mid) / slope).max(0.0);
                let t1 = (t_mid + h_mid / slope).min(t_end);
                let guide = vec![
                    (t0, h_mid + slope * (t_mid - t0)),
                    (t1, h_mid - slope * (t1 - t_mid)),
                ];
                for &(t, hs) in &guide {
                    rows.push(format!("{p},{u},guide,{t:.6e},{hs:.8e}"));
                }
                series.push(Series::new(
                    "",
                    guide,
                    plotters::style::RGBColor(0, 0, 0),
                    LineStyle::Dashed,
                ));
            }
        }
    }
    let mut files = vec![write_csv(
        &dir.join("fig1.csv"),
        "phi0,u,kind,t,h_scaled",
        &rows,
    )?];
    let panel = Panel {
        x_range: Some((0.0, t_end)),
        y_range: Some((0.0, 1.05)),
        note: Some("dashed: slope (1 − φ₀/φ_m)⁻¹ V_g".into()),
        ..Panel::new("t / tₛ", "(h − h_∞) / (H − h_∞)", series)
    };
    let title = format!("Fig. 1: interface height, {}", settings.caption());
    files.extend(render(&Chart::single(title, panel), dir, "fig1")?);
    Ok(files)
}
