//! The plots of one run as [`Chart`]s (natural units: H, v_s, t_s): interface height h(t),
//! profiles phi(z, t), and the t = 0 colloid velocity beside its exact solution.

use crate::io::chart::{finite_range, num, palette, Chart, ColorBar, LineStyle, Panel, Series};
use crate::io::summary::delay_convention_name;
use crate::simulation::RunRecord;
use plotters::style::RGBColor;
use LineStyle::{Dashed, Markers, Solid, SolidWithMarkers};

const CURVE: RGBColor = RGBColor(31, 84, 168);
const GREY: RGBColor = RGBColor(90, 90, 90);
const T_D_MEASURED: RGBColor = RGBColor(200, 30, 30);
const T_D_THEORY: RGBColor = RGBColor(20, 140, 60);
const LINEAR: RGBColor = RGBColor(240, 140, 0);
const HANDOVER: RGBColor = RGBColor(120, 60, 160);
const NUMERIC: RGBColor = RGBColor(240, 120, 0);
const EXACT: RGBColor = RGBColor(20, 20, 20);

/// "φ₀ = .., U = .., N = .., solver .." for titles.
fn case(record: &RunRecord) -> String {
    let (n, solver) = (record.config.params.cells, &record.stats.name);
    let (phi0, u) = (num(record.model.phi0), num(record.model.u));
    format!("φ₀ = {phi0}, U = {u}, N = {n}, solver {solver}")
}

/// h/H against t/t_s with h_inf, the measured and predicted delay times, the fitted linear
/// regime and the handover of `--solver auto`; on a log time axis (t > 0) if `log_time`.
pub fn interface_chart(record: &RunRecord, log_time: bool) -> Chart {
    let trace: Vec<(f64, f64)> = (record.trajectory.interface.iter().copied())
        .filter(|&(t, _)| !log_time || t > 0.0)
        .collect();
    let d = &record.derived;
    let mut t_hi = finite_range(trace.iter().map(|p| p.0)).map_or(0.0, |r| r.1);
    if record.config.t_end.is_finite() {
        t_hi = t_hi.max(record.config.t_end);
    }
    let first = trace.iter().map(|p| p.0).find(|t| t.is_finite());
    let t_lo = if log_time { first.unwrap_or(1e-3) } else { 0.0 };
    if !(t_hi.is_finite() && t_hi > t_lo) {
        t_hi = t_lo + 1.0;
    }
    let (mut y_lo, mut y_hi) = finite_range(trace.iter().map(|p| p.1)).unwrap_or((0.0, 1.0));
    if d.h_inf.is_finite() {
        y_lo = y_lo.min(d.h_inf);
    }
    y_hi = y_hi.max(1.0);
    let pad = 0.06 * (y_hi - y_lo).max(0.05);
    let (y_lo, y_hi) = ((y_lo - pad).max(0.0), y_hi + pad);

    let mut title = format!("Interface height: {}", case(record));
    if record.failure.is_some() {
        title += &format!(" (stopped at t = {} tₛ)", num(record.trajectory.t_last()));
    }
    if trace.is_empty() {
        title += " (no data)";
    }
    let mut all = Vec::new();
    if d.h_inf.is_finite() {
        let label = format!("h_∞ = φ₀/φ_m = {}", num(d.h_inf));
        let line = vec![(t_lo, d.h_inf), (t_hi, d.h_inf)];
        all.push(Series::new(label, line, GREY, Dashed));
    }
    let label = "h(t): top of φ > φ₀/2".to_string();
    all.push(Series::new(label, trace.clone(), CURVE, Solid));
    // The fitted linear regime, h = c - speed t over [start, end]; c is refitted with the stored
    // slope over the trace points inside the stretch.
    if let Some(lin) = record.linear.filter(|l| l.speed.is_finite()) {
        let inside: Vec<f64> = (trace.iter())
            .filter(|&&(t, h)| h.is_finite() && t >= lin.start && t <= lin.end)
            .map(|&(t, h)| h + lin.speed * t)
            .collect();
        if !inside.is_empty() {
            let c = inside.iter().sum::<f64>() / inside.len() as f64;
            // Sampled, so that the line is straight on a linear axis and curved on a log one.
            let fit: Vec<(f64, f64)> = (0..=40)
                .map(|k| lin.start + (lin.end - lin.start) * k as f64 / 40.0)
                .map(|t| (t, c - lin.speed * t))
                .collect();
            let ends = vec![fit[0], fit[40]];
            let (a, b, v) = (num(lin.start), num(lin.end), num(lin.speed));
            let label = format!("linear fit on [{a}, {b}] tₛ: −dh/dt = {v} H/tₛ");
            all.push(Series::new(label, fit, LINEAR, Dashed));
            all.push(Series::new("", ends, LINEAR, Markers));
        }
    }
    let handover = record.stats.handover.as_ref().map(|h| h.t);
    let measured = record.trajectory.delay_time;
    let convention = delay_convention_name(&record.config.params);
    let measured_name = format!("T_d measured ({convention})");
    let markers = [
        (measured, measured_name.as_str(), T_D_MEASURED, Solid),
        (
            Some(d.T_d_theory),
            "T_d theory a₀(1 − φ₀/φ_m)τ_d",
            T_D_THEORY,
            Dashed,
        ),
        (handover, "handover to IDA, t", HANDOVER, Dashed),
    ];
    for (t, name, colour, style) in markers {
        let Some(t) = t.filter(|t| t.is_finite()) else {
            continue;
        };
        // A vertical line, clipped away when off scale.
        let off = [" (off scale)", ""][(t_lo..=t_hi).contains(&t) as usize];
        let label = format!("{name} = {} tₛ{off}", num(t));
        all.push(Series::new(
            label,
            vec![(t, y_lo), (t, y_hi)],
            colour,
            style,
        ));
    }
    Chart {
        title,
        panels: vec![Panel {
            x_label: if log_time {
                "t / tₛ (log)"
            } else {
                "t / tₛ"
            }
            .into(),
            y_label: "h / H".into(),
            series: all,
            x_range: Some((t_lo, t_hi)),
            y_range: Some((y_lo, y_hi)),
            log_x: log_time,
            ..Panel::default()
        }],
        ..Chart::default()
    }
}

/// phi/phi0 against z/H for every snapshot, coloured by its time on a colour bar (viridis,
/// light early to dark late; no legend entry per curve), with phi_m/phi0.
pub fn profiles_chart(record: &RunRecord) -> Chart {
    let snaps = &record.trajectory.snapshots;
    let phi0 = record.model.phi0;
    let phi_m = record.model.phi_m / phi0;
    let profile = |phi: &[f64]| -> Vec<(f64, f64)> {
        let z = |k: usize| (k as f64 + 0.5) / phi.len() as f64;
        phi.iter()
            .enumerate()
            .map(|(k, &p)| (z(k), p / phi0))
            .collect()
    };
    let curves: Vec<(f64, Vec<(f64, f64)>)> =
        snaps.iter().map(|s| (s.t, profile(&s.phi))).collect();
    let y = finite_range(curves.iter().flat_map(|(_, c)| c.iter().map(|p| p.1)));
    let (y_lo, mut y_hi) = y.map_or((0.0, 1.0), |(lo, hi)| (lo.min(0.0), hi.max(1.0)));
    if phi_m.is_finite() && phi_m <= 1.25 * y_hi {
        y_hi = y_hi.max(phi_m);
    }
    let y_hi = y_hi + 0.06 * (y_hi - y_lo);
    let times = finite_range(snaps.iter().map(|s| s.t));
    let colorbar = ColorBar {
        label: "t / tₛ".into(),
        range: times.unwrap_or((0.0, 1.0)),
    };
    let shade = |i: usize, t: f64| match times {
        Some((t0, t1)) if t1 > t0 && t.is_finite() => colorbar.color(t),
        _ => palette(i, curves.len()),
    };
    let mut all: Vec<Series> = (curves.iter().enumerate())
        .map(|(i, (t, curve))| Series::new("", curve.clone(), shade(i, *t), Solid))
        .collect();
    if phi_m.is_finite() && phi_m <= y_hi {
        let label = format!("φ_m / φ₀ = {}", num(phi_m));
        let line = vec![(0.0, phi_m), (1.0, phi_m)];
        all.push(Series::new(label, line, GREY, Dashed));
    }
    let mut title = format!("Volume fraction profiles: {}", case(record));
    if snaps.is_empty() {
        title += " (no data)";
    }
    let (n, span) = (curves.len(), times.map(|(a, b)| (num(a), num(b))));
    let note = span.map(|(a, b)| format!("{n} profiles, t = {a} to {b} tₛ (colour: t)"));
    Chart {
        title,
        panels: vec![Panel {
            x_label: "z / H".into(),
            y_label: "φ / φ₀".into(),
            series: all,
            x_range: Some((0.0, 1.0)),
            y_range: Some((y_lo, y_hi)),
            note,
            colorbar: times.map(|_| colorbar.clone()),
            ..Panel::default()
        }],
        ..Chart::default()
    }
}

/// Half-width of the enlarged wall views: 1.5 times the distance from the bottom wall at which
/// the exact profile first comes within 1% of its bulk value, clamped to [4 dz, span/2].
fn wall_window(z: &[f64], exact: &[f64]) -> f64 {
    let pts: Vec<(f64, f64)> = (z.iter().zip(exact))
        .map(|(&a, &b)| (a, b))
        .filter(|p| p.0.is_finite() && p.1.is_finite())
        .collect();
    let Some((z0, z1)) = finite_range(pts.iter().map(|p| p.0)) else {
        return 0.1;
    };
    let span = (z1 - z0).max(f64::MIN_POSITIVE);
    let dz = span / pts.len().max(2) as f64;
    let bulk = pts[pts.len() / 2].1;
    let layer = pts.iter().find(|p| (p.1 - bulk).abs() <= 0.01 * bulk.abs());
    match layer.map(|p| p.0 - z0) {
        Some(l) if l > 0.0 => (1.5 * l).clamp(4.0 * dz, 0.5 * span),
        _ => 0.1 * span,
    }
}

/// A numerical velocity profile (v_c \[v_s\] at heights z \[H\]) beside the exact one, over the
/// column and, below, enlarged over the two wall layers.
pub fn velocity_chart(z: &[f64], numeric: &[f64], exact: &[f64]) -> Chart {
    let pair =
        |v: &[f64]| -> Vec<(f64, f64)> { z.iter().copied().zip(v.iter().copied()).collect() };
    let (num_pts, ex_pts) = (pair(numeric), pair(exact));
    let max_diff = finite_range(numeric.iter().zip(exact).map(|(a, b)| (a - b).abs()));
    let (z0, z1) = finite_range(z.iter().copied()).unwrap_or((0.0, 1.0));
    let (z0, z1) = if z1 > z0 { (z0, z1) } else { (z0, z0 + 1.0) };
    let title = match max_diff {
        Some((_, d)) => format!(
            "Initial colloid velocity: numerical vs exact, max |difference| = {} vₛ",
            num(d)
        ),
        None => "Initial colloid velocity: numerical vs exact (no data)".to_string(),
    };
    let w = wall_window(z, exact).min(z1 - z0);
    let style = [Solid, SolidWithMarkers][(num_pts.len() <= 160) as usize];
    let panel = |title: &str, (lo, hi): (f64, f64), legend: bool| {
        let inside = |p: &&(f64, f64)| p.0 >= lo && p.0 <= hi;
        let y = finite_range(num_pts.iter().chain(&ex_pts).filter(inside).map(|p| p.1));
        let (y_lo, y_hi) = y.map_or((-1.0, 0.0), |(a, b)| (a.min(0.0), b.max(0.0)));
        let pad = 0.08 * (y_hi - y_lo).max(1e-12);
        let label = |l: &str| if legend { l.to_string() } else { String::new() };
        let x_pad = 0.01 * (hi - lo);
        Panel {
            title: title.into(),
            x_label: "z / H".into(),
            y_label: "v_c / vₛ".into(),
            series: vec![
                Series::new(label("numerical"), num_pts.clone(), NUMERIC, style),
                Series::new(label("exact (eq. v_c_init)"), ex_pts.clone(), EXACT, Solid),
            ],
            x_range: Some((lo - x_pad, hi + x_pad)),
            y_range: Some((y_lo - pad, y_hi + if legend { 3.5 } else { 1.0 } * pad)),
            ..Panel::default()
        }
    };
    Chart {
        title,
        panels: vec![
            panel("", (z0, z1), true),
            panel("bottom wall (enlarged)", (z0, z0 + w), false),
            panel("top wall (enlarged)", (z1 - w, z1), false),
        ],
        rows: vec![1, 2],
        height: 800,
        ..Chart::default()
    }
}
