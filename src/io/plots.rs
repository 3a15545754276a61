//! PNG plots of a run: interface height h(t), volume-fraction profiles phi(z, t) and the initial
//! colloid velocity beside its exact solution.
//!
//! Everything is in natural units (length H, speed v_s, time t_s). Text is drawn with the DejaVu
//! Sans font embedded by the `dejavu` crate and registered with plotters' `ab_glyph` backend, so
//! plots render identically on a machine without any system font. Each PNG is rendered to a
//! temporary sibling file and renamed over its target: a reader never sees a half-written image.
//! Non-finite data points are skipped (a line is broken where they occur), never a panic.
//!
//! The drawing functions are generic over the plotters backend so that tests can render into a
//! pixel buffer and inspect it.

use crate::simulation::RunRecord;
use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::FontStyle;
use std::fs;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::OnceLock;

/// Width of every plot [px].
pub const WIDTH: u32 = 900;
/// Height of every plot [px].
pub const HEIGHT: u32 = 600;
/// Font family every text style uses (registered from the embedded DejaVu Sans).
pub const FONT_FAMILY: &str = "DejaVu Sans";

const TITLE_SIZE: u32 = 22;
const AXIS_DESC_SIZE: u32 = 19;
const TICK_SIZE: u32 = 15;
const LEGEND_SIZE: u32 = 15;

/// A plot that could not be produced; every variant names the target file.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// The embedded font could not be registered with plotters.
    #[error("cannot plot {}: embedded font {FONT_FAMILY} could not be registered", path.display())]
    Font {
        /// The target file.
        path: PathBuf,
    },
    /// Drawing or PNG encoding failed.
    #[error("cannot plot {}: {detail}", path.display())]
    Draw {
        /// The target file.
        path: PathBuf,
        /// What plotters reported.
        detail: String,
    },
    /// The finished image could not be moved into place.
    #[error("cannot write plot {}: {source}", path.display())]
    Io {
        /// The target file.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
}

/// Registers DejaVu Sans under [`FONT_FAMILY`] (and, as a fallback for any default style inside
/// plotters, under "sans-serif") exactly once. Returns whether it succeeded.
pub(crate) fn ensure_fonts() -> bool {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    *REGISTERED.get_or_init(|| {
        let faces: [(FontStyle, &'static [u8]); 4] = [
            (FontStyle::Normal, dejavu::sans::regular()),
            (FontStyle::Bold, dejavu::sans::bold()),
            (FontStyle::Italic, dejavu::sans::oblique()),
            (FontStyle::Oblique, dejavu::sans::oblique()),
        ];
        [FONT_FAMILY, "sans-serif"].iter().all(|family| {
            faces
                .iter()
                .all(|&(style, bytes)| plotters::style::register_font(family, style, bytes).is_ok())
        })
    })
}

pub(crate) fn font(size: u32) -> TextStyle<'static> {
    (FONT_FAMILY, size).into_font().color(&BLACK)
}

/// The temporary sibling used while `path` is rendered. It ends in `.png` because the encoder
/// picks the image format from the extension.
pub(crate) fn temporary_png(path: &Path) -> PathBuf {
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "plot".to_string());
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    path.with_file_name(format!(".{name}.{}-{n}.tmp.png", std::process::id()))
}

type DrawResult<DB> = Result<(), DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;

/// Renders `draw` on a white WIDTH x HEIGHT canvas into a temporary PNG, then renames it to `png`.
fn render_png<F>(png: &Path, draw: F) -> Result<(), PlotError>
where
    F: for<'a> FnOnce(&DrawingArea<BitMapBackend<'a>, Shift>) -> DrawResult<BitMapBackend<'a>>,
{
    if !ensure_fonts() {
        return Err(PlotError::Font {
            path: png.to_path_buf(),
        });
    }
    let tmp = temporary_png(png);
    let drawn = {
        let root = BitMapBackend::new(&tmp, (WIDTH, HEIGHT)).into_drawing_area();
        root.fill(&WHITE)
            .and_then(|()| draw(&root))
            .and_then(|()| root.present())
        // The backend is dropped here; after a failure it may still flush a partial image.
    };
    let result = drawn
        .map_err(|e| PlotError::Draw {
            path: png.to_path_buf(),
            detail: e.to_string(),
        })
        .and_then(|()| {
            fs::File::open(&tmp)
                .and_then(|f| f.sync_all())
                .and_then(|()| fs::rename(&tmp, png))
                .map_err(|source| PlotError::Io {
                    path: png.to_path_buf(),
                    source,
                })
        });
    if result.is_err() {
        let _ = fs::remove_file(&tmp);
    }
    result
}

/// Plots h/H against t/t_s with h_inf, the measured and predicted delay times and the fitted
/// linear regime.
pub fn plot_interface(record: &RunRecord, png: &Path) -> Result<(), PlotError> {
    render_png(png, |root| draw_interface(root, record))
}

/// Plots phi/phi0 against z/H for every snapshot, light (early) to dark (late).
pub fn plot_profiles(record: &RunRecord, png: &Path) -> Result<(), PlotError> {
    render_png(png, |root| draw_profiles(root, record))
}

/// Plots a numerical velocity profile (v_c [v_s] at heights z [H]) beside the exact one, with
/// enlarged views of the two wall layers.
pub fn plot_velocity(
    z: &[f64],
    numeric: &[f64],
    exact: &[f64],
    png: &Path,
) -> Result<(), PlotError> {
    render_png(png, |root| draw_velocity(root, z, numeric, exact))
}

// ---------------------------------------------------------------------------------------------
// Data helpers

/// Splits a curve into runs of finite points (non-finite points are dropped and break the line).
pub(crate) fn finite_segments(
    points: impl IntoIterator<Item = (f64, f64)>,
) -> Vec<Vec<(f64, f64)>> {
    let mut segments = vec![Vec::new()];
    for (x, y) in points {
        if x.is_finite() && y.is_finite() {
            segments.last_mut().expect("never empty").push((x, y));
        } else if !segments.last().expect("never empty").is_empty() {
            segments.push(Vec::new());
        }
    }
    segments.retain(|s| !s.is_empty());
    segments
}

/// Reduces a segment with many more points than pixels: per x-bucket keep the first, lowest,
/// highest and last point, in order, so jumps and extremes survive.
pub(crate) fn decimate(segment: Vec<(f64, f64)>, buckets: usize) -> Vec<(f64, f64)> {
    if segment.len() <= 4 * buckets {
        return segment;
    }
    let x0 = segment[0].0;
    let span = segment[segment.len() - 1].0 - x0;
    if !(span.is_finite() && span > 0.0) {
        return vec![segment[0], segment[segment.len() - 1]];
    }
    let bucket_of = |x: f64| (((x - x0) / span * buckets as f64) as usize).min(buckets - 1);
    let mut out = Vec::with_capacity(4 * buckets + 1);
    let mut i = 0;
    while i < segment.len() {
        let b = bucket_of(segment[i].0);
        let mut j = i;
        let (mut lo, mut hi) = (i, i);
        while j < segment.len() && bucket_of(segment[j].0) == b {
            if segment[j].1 < segment[lo].1 {
                lo = j;
            }
            if segment[j].1 > segment[hi].1 {
                hi = j;
            }
            j += 1;
        }
        let mut keep = [i, lo, hi, j - 1];
        keep.sort_unstable();
        let mut last = usize::MAX;
        for k in keep {
            if k != last {
                out.push(segment[k]);
                last = k;
            }
        }
        i = j;
    }
    out
}

/// Smallest and largest finite value, if any.
fn finite_range(values: impl IntoIterator<Item = f64>) -> Option<(f64, f64)> {
    values
        .into_iter()
        .filter(|v| v.is_finite())
        .fold(None, |acc, v| match acc {
            None => Some((v, v)),
            Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
        })
}

/// A number in a short readable form (3 significant digits).
pub(crate) fn num(x: f64) -> String {
    if x == 0.0 {
        return "0".to_string();
    }
    if !x.is_finite() {
        return x.to_string();
    }
    let a = x.abs();
    if (1e-2..1e4).contains(&a) {
        let decimals = (2 - a.log10().floor() as i32).max(0) as usize;
        let s = format!("{x:.decimals$}");
        if s.contains('.') {
            s.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            s
        }
    } else {
        format!("{x:.2e}")
    }
}

/// A short legend sample of a dashed line.
pub(crate) fn dashed_legend(
    (x, y): (i32, i32),
    style: ShapeStyle,
) -> DashedPathElement<std::vec::IntoIter<(i32, i32)>, i32> {
    DashedPathElement::new(vec![(x, y), (x + 24, y)], 6, 4, style)
}

pub(crate) fn solid_legend((x, y): (i32, i32), style: ShapeStyle) -> PathElement<(i32, i32)> {
    PathElement::new(vec![(x, y), (x + 24, y)], style)
}

// ---------------------------------------------------------------------------------------------
// Interface

const CURVE: RGBColor = RGBColor(31, 84, 168);
const H_INF: RGBColor = RGBColor(90, 90, 90);
const T_D_MEASURED: RGBColor = RGBColor(200, 30, 30);
const T_D_THEORY: RGBColor = RGBColor(20, 140, 60);
const LINEAR: RGBColor = RGBColor(240, 140, 0);

fn draw_interface<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    record: &RunRecord,
) -> DrawResult<DB> {
    let trace = &record.trajectory.interface;
    let d = &record.derived;
    let h_inf = d.h_inf;

    let t_data = finite_range(trace.iter().map(|p| p.0));
    let h_data = finite_range(trace.iter().map(|p| p.1));
    let t_end = record.config.t_end;
    let mut x_max = t_data.map_or(0.0, |r| r.1);
    if t_end.is_finite() {
        x_max = x_max.max(t_end);
    }
    if !(x_max.is_finite() && x_max > 0.0) {
        x_max = 1.0;
    }
    let (mut y_lo, mut y_hi) = h_data.unwrap_or((0.0, 1.0));
    if h_inf.is_finite() {
        y_lo = y_lo.min(h_inf);
    }
    y_hi = y_hi.max(1.0);
    let pad = 0.06 * (y_hi - y_lo).max(0.05);
    let (y_lo, y_hi) = ((y_lo - pad).max(0.0), y_hi + pad);

    let p = &record.config.params;
    let mut title = format!(
        "Interface height: phi0 = {}, U = {}, N = {}, solver {}",
        num(record.model.phi0),
        num(record.model.u),
        p.cells,
        record.stats.name
    );
    if record.failure.is_some() {
        title.push_str(&format!(
            " (stopped at t = {})",
            num(record.trajectory.t_last())
        ));
    }
    if trace.is_empty() {
        title.push_str(" (no data)");
    }

    let mut chart = ChartBuilder::on(root)
        .caption(title, font(TITLE_SIZE))
        .margin(18)
        .x_label_area_size(52)
        .y_label_area_size(70)
        .build_cartesian_2d(0.0..x_max, y_lo..y_hi)?;
    chart
        .configure_mesh()
        .x_desc("t / t_s")
        .y_desc("h / H")
        .axis_desc_style(font(AXIS_DESC_SIZE))
        .label_style(font(TICK_SIZE))
        .light_line_style(RGBColor(246, 246, 246))
        .bold_line_style(RGBColor(222, 222, 222))
        .x_label_formatter(&|x| num(*x))
        .y_label_formatter(&|y| num(*y))
        .draw()?;

    // h_inf
    if h_inf.is_finite() && (y_lo..=y_hi).contains(&h_inf) {
        let style = H_INF.stroke_width(2);
        chart
            .draw_series(DashedLineSeries::new(
                vec![(0.0, h_inf), (x_max, h_inf)],
                8,
                6,
                style,
            ))?
            .label(format!("h_inf = phi0/phi_m = {}", num(h_inf)))
            .legend(move |c| dashed_legend(c, style));
    }

    // The interface itself.
    let style = CURVE.stroke_width(3);
    let mut first = true;
    for segment in finite_segments(trace.iter().copied()) {
        let drawn = chart.draw_series(LineSeries::new(
            decimate(segment, 2 * WIDTH as usize),
            style,
        ))?;
        if first {
            drawn
                .label("h(t): top of phi > phi0/2")
                .legend(move |c| solid_legend(c, style));
            first = false;
        }
    }

    // The fitted linear regime, h = c - speed t over [start, end]; c is refitted with the stored
    // slope over the trace points inside the stretch.
    if let Some(lin) = record.linear {
        let inside: Vec<f64> = trace
            .iter()
            .filter(|&&(t, h)| t.is_finite() && h.is_finite() && t >= lin.start && t <= lin.end)
            .map(|&(t, h)| h + lin.speed * t)
            .collect();
        if !inside.is_empty() && lin.speed.is_finite() {
            let c = inside.iter().sum::<f64>() / inside.len() as f64;
            let style = LINEAR.stroke_width(3);
            chart
                .draw_series(DashedLineSeries::new(
                    vec![
                        (lin.start, c - lin.speed * lin.start),
                        (lin.end, c - lin.speed * lin.end),
                    ],
                    10,
                    6,
                    style,
                ))?
                .label(format!(
                    "linear fit on [{}, {}] t_s: -dh/dt = {} H/t_s",
                    num(lin.start),
                    num(lin.end),
                    num(lin.speed)
                ))
                .legend(move |c| dashed_legend(c, style));
            // Mark where the stretch starts and ends.
            chart.draw_series([lin.start, lin.end].map(|t| {
                EmptyElement::at((t, c - lin.speed * t))
                    + Circle::new((0, 0), 5, LINEAR.filled())
                    + Circle::new((0, 0), 5, BLACK.stroke_width(1))
            }))?;
        }
    }

    // Delay-time markers.
    let markers = [
        (
            record.trajectory.delay_time,
            "T_d measured",
            T_D_MEASURED,
            true,
        ),
        (Some(d.T_d_theory), "T_d theory", T_D_THEORY, false),
    ];
    for (t, name, colour, solid) in markers {
        let Some(t) = t.filter(|t| t.is_finite()) else {
            continue;
        };
        let style = colour.stroke_width(2);
        let on_scale = (0.0..=x_max).contains(&t);
        let label = if on_scale {
            format!("{name} = {} t_s", num(t))
        } else {
            format!("{name} = {} t_s (off scale)", num(t))
        };
        let line = if on_scale {
            vec![(t, y_lo), (t, y_hi)]
        } else {
            Vec::new()
        };
        if solid {
            chart
                .draw_series(LineSeries::new(line, style))?
                .label(label)
                .legend(move |c| solid_legend(c, style));
        } else {
            chart
                .draw_series(DashedLineSeries::new(line, 4, 4, style))?
                .label(label)
                .legend(move |c| dashed_legend(c, style));
        }
    }

    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.9))
        .border_style(RGBColor(160, 160, 160))
        .label_font(font(LEGEND_SIZE))
        .legend_area_size(34)
        .margin(12)
        .draw()?;
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// Profiles

/// Light-to-dark blue ramp, s in [0, 1].
fn ramp(s: f64) -> RGBColor {
    const STOPS: [(f64, f64, f64); 4] = [
        (158.0, 202.0, 225.0),
        (66.0, 146.0, 198.0),
        (8.0, 81.0, 156.0),
        (8.0, 29.0, 88.0),
    ];
    let s = if s.is_finite() {
        s.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let x = s * (STOPS.len() - 1) as f64;
    let i = (x.floor() as usize).min(STOPS.len() - 2);
    let f = x - i as f64;
    let (a, b) = (STOPS[i], STOPS[i + 1]);
    let mix = |p: f64, q: f64| (p + (q - p) * f).round() as u8;
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

/// Indices of at most `n` snapshots to name in the legend: first, last and evenly in between.
fn labelled(count: usize, n: usize) -> Vec<usize> {
    if count <= n {
        return (0..count).collect();
    }
    let mut idx: Vec<usize> = (0..n)
        .map(|j| ((j * (count - 1)) as f64 / (n - 1) as f64).round() as usize)
        .collect();
    idx.dedup();
    idx
}

fn draw_profiles<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    record: &RunRecord,
) -> DrawResult<DB> {
    let snaps = &record.trajectory.snapshots;
    let phi0 = record.model.phi0;
    let phi_m_rel = record.model.phi_m / phi0;
    let profile = |phi: &[f64]| -> Vec<(f64, f64)> {
        let n = phi.len() as f64;
        phi.iter()
            .enumerate()
            .map(|(k, &p)| ((k as f64 + 0.5) / n, p / phi0))
            .collect()
    };
    let curves: Vec<(f64, Vec<(f64, f64)>)> =
        snaps.iter().map(|s| (s.t, profile(&s.phi))).collect();

    let y_data = finite_range(curves.iter().flat_map(|(_, c)| c.iter().map(|p| p.1)));
    let (mut y_lo, mut y_hi) = y_data.unwrap_or((0.0, 1.0));
    y_lo = y_lo.min(0.0);
    y_hi = y_hi.max(1.0);
    if phi_m_rel.is_finite() && phi_m_rel <= 1.25 * y_hi {
        y_hi = y_hi.max(phi_m_rel);
    }
    let y_hi = y_hi + 0.06 * (y_hi - y_lo);

    let times = finite_range(snaps.iter().map(|s| s.t));
    let p = &record.config.params;
    let mut title = format!(
        "Volume fraction profiles: phi0 = {}, U = {}, N = {}, solver {}",
        num(phi0),
        num(record.model.u),
        p.cells,
        record.stats.name
    );
    if snaps.is_empty() {
        title.push_str(" (no data)");
    }
    let mut chart = ChartBuilder::on(root)
        .caption(title, font(TITLE_SIZE))
        .margin(18)
        .x_label_area_size(52)
        .y_label_area_size(70)
        .build_cartesian_2d(0.0..1.0, y_lo..y_hi)?;
    chart
        .configure_mesh()
        .x_desc("z / H")
        .y_desc("phi / phi0")
        .axis_desc_style(font(AXIS_DESC_SIZE))
        .label_style(font(TICK_SIZE))
        .light_line_style(RGBColor(246, 246, 246))
        .bold_line_style(RGBColor(222, 222, 222))
        .x_label_formatter(&|x| num(*x))
        .y_label_formatter(&|y| num(*y))
        .draw()?;

    let shade = |i: usize, t: f64| -> f64 {
        match times {
            Some((t0, t1)) if t1 > t0 && t.is_finite() => (t - t0) / (t1 - t0),
            _ if curves.len() > 1 => i as f64 / (curves.len() - 1) as f64,
            _ => 1.0,
        }
    };
    if let Some((t0, t1)) = times {
        // A legend header without a symbol.
        chart
            .draw_series(std::iter::empty::<Circle<(f64, f64), i32>>())?
            .label(format!(
                "{} profiles, t = {} to {} t_s (light to dark):",
                curves.len(),
                num(t0),
                num(t1)
            ))
            .legend(EmptyElement::at);
    }
    let named = labelled(curves.len(), 5);
    let width = if curves.len() > 12 { 2 } else { 3 };
    for (i, (t, curve)) in curves.iter().enumerate() {
        let style = ramp(shade(i, *t)).stroke_width(width);
        let mut first = true;
        for segment in finite_segments(curve.iter().copied()) {
            let drawn = chart.draw_series(LineSeries::new(
                decimate(segment, 2 * WIDTH as usize),
                style,
            ))?;
            if first && named.contains(&i) {
                let legend_style = ramp(shade(i, *t)).stroke_width(4);
                drawn
                    .label(format!("t = {} t_s", num(*t)))
                    .legend(move |c| solid_legend(c, legend_style));
            }
            first = false;
        }
    }

    if phi_m_rel.is_finite() && phi_m_rel <= y_hi {
        let style = H_INF.stroke_width(1);
        chart
            .draw_series(DashedLineSeries::new(
                vec![(0.0, phi_m_rel), (1.0, phi_m_rel)],
                6,
                5,
                style,
            ))?
            .label(format!("phi_m / phi0 = {}", num(phi_m_rel)))
            .legend(move |c| dashed_legend(c, style));
    }

    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.9))
        .border_style(RGBColor(160, 160, 160))
        .label_font(font(LEGEND_SIZE))
        .legend_area_size(34)
        .margin(12)
        .draw()?;

    Ok(())
}

// ---------------------------------------------------------------------------------------------
// Velocity

const NUMERIC: RGBColor = RGBColor(240, 120, 0);
const EXACT: RGBColor = RGBColor(20, 20, 20);

/// Half-width of the enlarged wall views: 1.5 times the distance from the bottom wall at which
/// the exact profile first comes within 1% of its bulk value, clamped to [4 dz, span/2].
fn wall_window(z: &[f64], exact: &[f64]) -> f64 {
    let pts: Vec<(f64, f64)> = z
        .iter()
        .zip(exact)
        .map(|(&a, &b)| (a, b))
        .filter(|p| p.0.is_finite() && p.1.is_finite())
        .collect();
    let Some((z0, z1)) = finite_range(pts.iter().map(|p| p.0)) else {
        return 0.1;
    };
    let span = (z1 - z0).max(f64::MIN_POSITIVE);
    let dz = span / pts.len().max(2) as f64;
    let bulk = pts[pts.len() / 2].1;
    let layer = pts
        .iter()
        .find(|p| (p.1 - bulk).abs() <= 0.01 * bulk.abs())
        .map(|p| p.0 - z0);
    match layer {
        Some(l) if l > 0.0 => (1.5 * l).clamp(4.0 * dz, 0.5 * span),
        _ => 0.1 * span,
    }
}

fn velocity_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    caption: &str,
    (x_lo, x_hi): (f64, f64),
    numeric: &[(f64, f64)],
    exact: &[(f64, f64)],
    legend: bool,
    label_area: u32,
) -> DrawResult<DB> {
    let visible = |p: &&(f64, f64)| p.0 >= x_lo && p.0 <= x_hi;
    let y = finite_range(
        numeric
            .iter()
            .filter(visible)
            .chain(exact.iter().filter(visible))
            .map(|p| p.1),
    );
    let (mut y_lo, mut y_hi) = y.unwrap_or((-1.0, 0.0));
    y_hi = y_hi.max(0.0);
    y_lo = y_lo.min(0.0);
    let pad = 0.08 * (y_hi - y_lo).max(1e-12);
    let (y_lo, y_hi) = (y_lo - pad, y_hi + if legend { 3.5 } else { 1.0 } * pad);
    let x_pad = 0.01 * (x_hi - x_lo);

    let mut chart = ChartBuilder::on(area)
        .caption(
            caption,
            font(if legend { TITLE_SIZE } else { LEGEND_SIZE + 1 }),
        )
        .margin(12)
        .x_label_area_size(if legend { 50 } else { 44 })
        .y_label_area_size(label_area)
        .build_cartesian_2d((x_lo - x_pad)..(x_hi + x_pad), y_lo..y_hi)?;
    chart
        .configure_mesh()
        .x_desc("z / H")
        .y_desc("v_c / v_s")
        .axis_desc_style(font(if legend {
            AXIS_DESC_SIZE
        } else {
            TICK_SIZE + 1
        }))
        .label_style(font(TICK_SIZE))
        .light_line_style(RGBColor(246, 246, 246))
        .bold_line_style(RGBColor(222, 222, 222))
        .x_labels(if legend { 11 } else { 5 })
        .y_labels(if legend { 8 } else { 5 })
        .x_label_formatter(&|x| num(*x))
        .y_label_formatter(&|y| num(*y))
        .draw()?;

    let shown: Vec<(f64, f64)> = numeric.iter().filter(visible).copied().collect();
    let markers = shown.len() <= 160;
    let style = NUMERIC.stroke_width(3);
    let mut first = true;
    for segment in finite_segments(shown.iter().copied()) {
        let drawn = chart.draw_series(LineSeries::new(
            decimate(segment, 2 * WIDTH as usize),
            style,
        ))?;
        if first {
            drawn.label("numerical").legend(move |(x, y)| {
                EmptyElement::at((x, y))
                    + PathElement::new(vec![(0, 0), (24, 0)], style)
                    + Circle::new((12, 0), 3, NUMERIC.filled())
            });
            first = false;
        }
    }
    if markers {
        chart.draw_series(shown.iter().map(|&p| Circle::new(p, 3, NUMERIC.filled())))?;
    }
    let style = EXACT.stroke_width(1);
    let mut first = true;
    for segment in finite_segments(exact.iter().filter(visible).copied()) {
        let drawn = chart.draw_series(LineSeries::new(
            decimate(segment, 2 * WIDTH as usize),
            style,
        ))?;
        if first {
            drawn
                .label("exact (eq. v_c_init)")
                .legend(move |c| solid_legend(c, style.stroke_width(2)));
            first = false;
        }
    }
    if legend {
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperMiddle)
            .background_style(WHITE.mix(0.9))
            .border_style(RGBColor(160, 160, 160))
            .label_font(font(LEGEND_SIZE))
            .legend_area_size(34)
            .margin(10)
            .draw()?;
    }
    Ok(())
}

fn draw_velocity<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    z: &[f64],
    numeric: &[f64],
    exact: &[f64],
) -> DrawResult<DB> {
    let num_pts: Vec<(f64, f64)> = z.iter().copied().zip(numeric.iter().copied()).collect();
    let ex_pts: Vec<(f64, f64)> = z.iter().copied().zip(exact.iter().copied()).collect();
    let max_diff = numeric
        .iter()
        .zip(exact)
        .map(|(a, b)| (a - b).abs())
        .filter(|d| d.is_finite())
        .fold(None, |m: Option<f64>, d| Some(m.map_or(d, |m| m.max(d))));
    let (z0, z1) = finite_range(z.iter().copied()).unwrap_or((0.0, 1.0));
    let (z0, z1) = if z1 > z0 { (z0, z1) } else { (z0, z0 + 1.0) };

    let caption = match max_diff {
        Some(d) => format!(
            "Initial colloid velocity: numerical vs exact, max |difference| = {} v_s",
            num(d)
        ),
        None => "Initial colloid velocity: numerical vs exact (no data)".to_string(),
    };
    let (top, bottom) = root.split_vertically((HEIGHT as f64 * 0.6) as u32);
    velocity_panel(&top, &caption, (z0, z1), &num_pts, &ex_pts, true, 80)?;
    let w = wall_window(z, exact).min(z1 - z0);
    let (left, right) = bottom.split_horizontally(WIDTH / 2);
    velocity_panel(
        &left,
        "bottom wall (enlarged)",
        (z0, z0 + w),
        &num_pts,
        &ex_pts,
        false,
        80,
    )?;
    velocity_panel(
        &right,
        "top wall (enlarged)",
        (z1 - w, z1),
        &num_pts,
        &ex_pts,
        false,
        80,
    )?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::integrators::SolverKind;
    use crate::physics::exact::initial_velocity;
    use crate::physics::Params;
    use crate::simulation::{run, RunConfig, SolverSettings};

    const PNG_SIGNATURE: [u8; 8] = [0x89, b'P', b'N', b'G', b'\r', b'\n', 0x1a, b'\n'];

    fn small_record() -> &'static RunRecord {
        static RECORD: OnceLock<RunRecord> = OnceLock::new();
        RECORD.get_or_init(|| {
            run(&RunConfig {
                params: Params {
                    cells: 64,
                    ..Default::default()
                },
                t_end: 1.0,
                times: vec![0.0, 0.5, 1.0],
                solver: SolverSettings {
                    kind: SolverKind::Explicit,
                    ..Default::default()
                },
            })
        })
    }

    /// Width and height from the IHDR chunk, after checking the signature.
    fn png_size(path: &Path) -> (u32, u32) {
        let bytes = fs::read(path).unwrap();
        assert!(bytes.len() > 24, "{} is too short", path.display());
        assert_eq!(bytes[..8], PNG_SIGNATURE, "{} is not a PNG", path.display());
        assert_eq!(&bytes[12..16], b"IHDR");
        let be = |b: &[u8]| u32::from_be_bytes([b[0], b[1], b[2], b[3]]);
        (be(&bytes[16..20]), be(&bytes[20..24]))
    }

    /// Renders into an RGB buffer.
    fn render_buffer(
        draw: impl for<'a> FnOnce(
            &DrawingArea<BitMapBackend<'a>, Shift>,
        ) -> DrawResult<BitMapBackend<'a>>,
    ) -> Vec<u8> {
        assert!(ensure_fonts());
        let mut buf = vec![0u8; (WIDTH * HEIGHT * 3) as usize];
        {
            let root = BitMapBackend::with_buffer(&mut buf, (WIDTH, HEIGHT)).into_drawing_area();
            root.fill(&WHITE).unwrap();
            draw(&root).unwrap();
            root.present().unwrap();
        }
        buf
    }

    /// Non-white pixels in the rectangle [x0, x1) x [y0, y1).
    fn ink(buf: &[u8], (x0, x1): (u32, u32), (y0, y1): (u32, u32)) -> usize {
        let mut n = 0;
        for y in y0..y1 {
            for x in x0..x1 {
                let i = ((y * WIDTH + x) * 3) as usize;
                if buf[i..i + 3] != [255, 255, 255] {
                    n += 1;
                }
            }
        }
        n
    }

    /// Pixels close to `c` in the whole image.
    fn count_colour(buf: &[u8], c: RGBColor) -> usize {
        buf.chunks_exact(3)
            .filter(|p| {
                (p[0] as i32 - c.0 as i32).abs() < 12
                    && (p[1] as i32 - c.1 as i32).abs() < 12
                    && (p[2] as i32 - c.2 as i32).abs() < 12
            })
            .count()
    }

    fn assert_written(path: &Path) {
        assert_eq!(png_size(path), (WIDTH, HEIGHT));
        let size = fs::metadata(path).unwrap().len();
        assert!(size > 10_000, "{} only {size} bytes", path.display());
        let dir = path.parent().unwrap();
        let leftovers: Vec<_> = fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| n.contains(".tmp"))
            .collect();
        assert!(leftovers.is_empty(), "temporary files left: {leftovers:?}");
    }

    fn velocity_data(cells: usize) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let record = small_record();
        let z: Vec<f64> = (0..=cells).map(|i| i as f64 / cells as f64).collect();
        let exact: Vec<f64> = z
            .iter()
            .map(|&zi| initial_velocity(&record.derived, zi))
            .collect();
        // A stand-in "numerical" profile: the exact one with a small smooth error.
        let numeric: Vec<f64> = z
            .iter()
            .zip(&exact)
            .map(|(&zi, &e)| e * (1.0 + 0.02 * (std::f64::consts::PI * zi).sin()))
            .collect();
        (z, numeric, exact)
    }

    #[test]
    fn interface_png_is_written_with_the_right_size() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("interface.png");
        plot_interface(small_record(), &p).unwrap();
        assert_written(&p);
        // A second write replaces the first.
        plot_interface(small_record(), &p).unwrap();
        assert_written(&p);
        assert_eq!(fs::read_dir(dir.path()).unwrap().count(), 1);
    }

    #[test]
    fn interface_plot_draws_curve_markers_and_text() {
        let record = small_record();
        let buf = render_buffer(|root| draw_interface(root, record));
        // Plot area (inside the axes) and the title strip both carry ink.
        assert!(ink(&buf, (120, 860), (60, 500)) > 5_000);
        assert!(ink(&buf, (0, WIDTH), (0, 40)) > 300, "title text missing");
        assert!(ink(&buf, (0, 80), (150, 450)) > 100, "y-axis text missing");
        assert!(count_colour(&buf, CURVE) > 500, "h(t) curve missing");
        assert!(
            count_colour(&buf, T_D_THEORY) > 50,
            "theory T_d marker missing"
        );
        if record.trajectory.delay_time.is_some() {
            assert!(
                count_colour(&buf, T_D_MEASURED) > 50,
                "measured T_d missing"
            );
        }
    }

    #[test]
    fn profiles_png_is_written_and_not_blank() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("profiles.png");
        plot_profiles(small_record(), &p).unwrap();
        assert_written(&p);
        let buf = render_buffer(|root| draw_profiles(root, small_record()));
        assert!(ink(&buf, (120, 860), (60, 500)) > 5_000);
        assert!(ink(&buf, (0, WIDTH), (0, 40)) > 300, "title text missing");
        // Earliest and latest profile colours both appear.
        assert!(count_colour(&buf, ramp(0.0)) > 200);
        assert!(count_colour(&buf, ramp(1.0)) > 200);
    }

    #[test]
    fn velocity_png_is_written_and_not_blank() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("velocity.png");
        let (z, numeric, exact) = velocity_data(64);
        plot_velocity(&z, &numeric, &exact, &p).unwrap();
        assert_written(&p);
        let buf = render_buffer(|root| draw_velocity(root, &z, &numeric, &exact));
        assert!(ink(&buf, (100, 860), (60, 330)) > 3_000);
        assert!(count_colour(&buf, NUMERIC) > 500);
        assert!(ink(&buf, (0, WIDTH), (0, 40)) > 300, "title text missing");
    }

    #[test]
    fn non_finite_data_is_skipped_without_panic() {
        let mut record = small_record().clone();
        let n = record.trajectory.interface.len();
        record.trajectory.interface[n / 3].1 = f64::NAN;
        record.trajectory.interface[n / 2].0 = f64::INFINITY;
        record
            .trajectory
            .interface
            .push((f64::NAN, f64::NEG_INFINITY));
        record.trajectory.delay_time = Some(f64::NAN);
        record.derived.T_d_theory = f64::INFINITY;
        for s in &mut record.trajectory.snapshots {
            s.phi[3] = f64::NAN;
            s.phi[5] = f64::INFINITY;
        }
        record.trajectory.snapshots[0].t = f64::NAN;
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("interface.png");
        plot_interface(&record, &p).unwrap();
        assert_written(&p);
        let p = dir.path().join("profiles.png");
        plot_profiles(&record, &p).unwrap();
        assert_written(&p);
        let (z, mut numeric, exact) = velocity_data(64);
        numeric[10] = f64::NAN;
        numeric[11] = f64::INFINITY;
        let p = dir.path().join("velocity.png");
        plot_velocity(&z, &numeric, &exact, &p).unwrap();
        assert_written(&p);
        // Entirely empty or entirely non-finite data still gives a (labelled) empty plot.
        let p = dir.path().join("empty.png");
        plot_velocity(&[], &[], &[], &p).unwrap();
        plot_velocity(&[f64::NAN], &[f64::NAN], &[f64::NAN], &p).unwrap();
        record.trajectory.interface.clear();
        record.trajectory.snapshots.clear();
        plot_interface(&record, &p).unwrap();
        plot_profiles(&record, &p).unwrap();
        assert_eq!(png_size(&p), (WIDTH, HEIGHT));
    }

    #[test]
    fn a_failed_write_names_the_file_and_leaves_nothing_behind() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("missing-dir").join("interface.png");
        let err = plot_interface(small_record(), &p).unwrap_err();
        let msg = err.to_string();
        assert!(msg.contains("interface.png"), "{msg}");
        assert!(!p.exists());
        assert_eq!(fs::read_dir(dir.path()).unwrap().count(), 0);
    }

    #[test]
    fn many_snapshots_get_few_legend_entries() {
        assert_eq!(labelled(3, 5), vec![0, 1, 2]);
        assert_eq!(labelled(41, 5), vec![0, 10, 20, 30, 40]);
        assert_eq!(labelled(6, 5), vec![0, 1, 3, 4, 5]);
        let mut record = small_record().clone();
        let s = record.trajectory.snapshots[0].clone();
        record.trajectory.snapshots = (0..41)
            .map(|i| {
                let mut s = s.clone();
                s.t = i as f64 * 0.1;
                s
            })
            .collect();
        let buf = render_buffer(|root| draw_profiles(root, &record));
        assert!(ink(&buf, (120, 860), (60, 500)) > 2_000);
    }

    #[test]
    fn decimation_keeps_ends_and_extremes() {
        let pts: Vec<(f64, f64)> = (0..100_000)
            .map(|i| {
                let t = i as f64 * 1e-4;
                (t, if i == 54_321 { 5.0 } else { -t })
            })
            .collect();
        let d = decimate(pts.clone(), 500);
        assert!(d.len() <= 2_000);
        assert_eq!(d[0], pts[0]);
        assert_eq!(*d.last().unwrap(), *pts.last().unwrap());
        assert!(d.contains(&pts[54_321]));
        assert!(d.windows(2).all(|w| w[0].0 <= w[1].0));
        let segs = finite_segments([(0.0, 1.0), (f64::NAN, 1.0), (1.0, 2.0), (2.0, f64::NAN)]);
        assert_eq!(segs, vec![vec![(0.0, 1.0)], vec![(1.0, 2.0)]]);
        assert_eq!(num(0.25), "0.25");
        assert_eq!(num(30.0), "30");
        assert_eq!(num(0.123456), "0.123");
        assert_eq!(num(1.5e-5), "1.50e-5");
    }

    /// Writes sample plots of the default case to `target/plot-samples` for inspection:
    /// `cargo test --lib io::plots -- --ignored`.
    #[test]
    #[ignore]
    fn sample_plots_of_the_default_case() {
        let out = Path::new(env!("CARGO_MANIFEST_DIR")).join("target/plot-samples");
        fs::create_dir_all(&out).unwrap();
        let record = run(&RunConfig {
            solver: SolverSettings {
                kind: SolverKind::Explicit,
                ..Default::default()
            },
            ..RunConfig::default()
        });
        plot_interface(&record, &out.join("interface.png")).unwrap();
        plot_profiles(&record, &out.join("profiles.png")).unwrap();
        plot_interface(small_record(), &out.join("interface_small.png")).unwrap();
        plot_profiles(small_record(), &out.join("profiles_small.png")).unwrap();
        let (z, numeric, exact) = velocity_data(1000);
        plot_velocity(&z, &numeric, &exact, &out.join("velocity.png")).unwrap();
        let (z, numeric, exact) = velocity_data(64);
        plot_velocity(&z, &numeric, &exact, &out.join("velocity_small.png")).unwrap();
    }
}
