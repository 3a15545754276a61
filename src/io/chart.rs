//! The one plotting stack: a [`Chart`] of [`Panel`]s of [`Series`], drawn by plotters into a PNG
//! and an SVG, both written atomically. Every plot of the program goes through [`render`].
//!
//! Text is DejaVu Sans (embedded by `dejavu`, registered with plotters' `ab_glyph` backend), so
//! plots look the same on a machine without fonts; SVG text stays searchable text. Axes are
//! linear or logarithmic (plotters' `log_scale()`), colours come from plotters' viridis map, and
//! the legend is plotters' own, in whichever corner ([`SeriesLabelPosition`]) hides the least
//! data. Non-finite points, and non-positive ones on a log axis, are skipped and break a line.
//! Lines are clipped to the plot area here (Liang-Barsky), the one thing plotters lacks (its
//! issues #429, #622, #689), so ranges narrower than the data are fine.

use crate::io::atomic::{temporary_sibling, write_atomic};
use plotters::coord::ranged1d::{AsRangedCoord, ValueFormatter};
use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use plotters::style::{register_font, FontStyle};
use std::fs;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// How a series is drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LineStyle {
    /// A solid line.
    Solid,
    /// A dashed line.
    Dashed,
    /// Filled circles at the points, no line.
    Markers,
    /// A solid line with filled circles at the points.
    SolidWithMarkers,
}

/// One curve or point set.
#[derive(Clone, Debug)]
pub struct Series {
    /// Legend text; an empty label keeps the series out of the legend. A labelled series
    /// without points is a legend entry only.
    pub label: String,
    /// (x, y) data; non-finite points are skipped and break the line.
    pub points: Vec<(f64, f64)>,
    /// Line and marker colour.
    pub color: RGBColor,
    /// How the series is drawn.
    pub style: LineStyle,
}

impl Series {
    /// A series labelled `label` (empty: none in the legend) of `points`, drawn in `color` and
    /// `style`.
    pub fn new(
        label: impl Into<String>,
        points: Vec<(f64, f64)>,
        color: RGBColor,
        style: LineStyle,
    ) -> Self {
        Self {
            label: label.into(),
            points,
            color,
            style,
        }
    }
}

/// One set of axes.
#[derive(Clone, Debug, Default)]
pub struct Panel {
    /// Caption above the axes (may be empty).
    pub title: String,
    /// Horizontal axis description (may be empty).
    pub x_label: String,
    /// Vertical axis description (may be empty).
    pub y_label: String,
    /// The data, drawn in order (later series on top).
    pub series: Vec<Series>,
    /// Horizontal range (either order); `None` or unusable (non-finite, empty, not positive on
    /// a log axis): the finite data extent padded by 5% (of log10 on a log axis).
    pub x_range: Option<(f64, f64)>,
    /// Vertical range, as `x_range`.
    pub y_range: Option<(f64, f64)>,
    /// Logarithmic horizontal axis.
    pub log_x: bool,
    /// Logarithmic vertical axis.
    pub log_y: bool,
    /// One line of text inside the plot area, top left.
    pub note: Option<String>,
}

impl Panel {
    /// A panel of `series` with these axis descriptions (no title, the data's ranges, linear
    /// axes, no note).
    pub fn new(x_label: &str, y_label: &str, series: Vec<Series>) -> Self {
        Self {
            x_label: x_label.into(),
            y_label: y_label.into(),
            series,
            ..Self::default()
        }
    }
}

/// A whole image: a title over panels laid out in rows.
#[derive(Clone, Debug)]
pub struct Chart {
    /// Title over all panels (may be empty).
    pub title: String,
    /// The panels, row by row, left to right.
    pub panels: Vec<Panel>,
    /// Panels per row, top to bottom; empty: all panels in one row.
    pub rows: Vec<usize>,
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
}

impl Chart {
    /// A chart of one panel under `title` (the default size).
    pub fn single(title: String, panel: Panel) -> Self {
        Self {
            title,
            panels: vec![panel],
            ..Self::default()
        }
    }
}

impl Default for Chart {
    fn default() -> Self {
        Chart {
            title: String::new(),
            panels: Vec::new(),
            rows: Vec::new(),
            width: 900,
            height: 600,
        }
    }
}

/// Font family every text style uses (registered from the embedded DejaVu Sans).
pub const FONT_FAMILY: &str = "DejaVu Sans";
/// Largest accepted image side in pixels.
const MAX_SIDE: u32 = 16_384;
const TITLE_SIZE: u32 = 22;
const PANEL_TITLE_SIZE: u32 = 19;
const AXIS_DESC_SIZE: u32 = 17;
const TICK_SIZE: u32 = 14;
const LEGEND_SIZE: u32 = 14;

/// A plot that could not be produced (its font, drawing, encoding or file), naming the file.
#[derive(Debug, thiserror::Error)]
#[error("cannot plot {}: {detail}", path.display())]
pub struct PlotError {
    /// The target file.
    pub path: PathBuf,
    /// What went wrong.
    pub detail: String,
}

type DrawResult<DB> = Result<(), DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;

/// Registers DejaVu Sans under [`FONT_FAMILY`] (and, for any default style inside plotters,
/// "sans-serif") exactly once. Returns whether it succeeded.
fn ensure_fonts() -> bool {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    let register = |family| register_font(family, FontStyle::Normal, dejavu::sans::regular());
    *REGISTERED.get_or_init(|| {
        [FONT_FAMILY, "sans-serif"]
            .into_iter()
            .all(|f| register(f).is_ok())
    })
}

fn font(size: u32) -> TextStyle<'static> {
    (FONT_FAMILY, size).into_font().color(&BLACK)
}

/// Renders `chart` into `png` and the SVG beside it. Both are written atomically, and neither
/// is touched unless both drawings succeed.
pub fn render(chart: &Chart, png: &Path) -> Result<(), PlotError> {
    let svg = &png.with_extension("svg");
    let fail = |path: &Path| {
        let path = path.to_path_buf();
        move |e: &dyn std::fmt::Display| PlotError {
            path,
            detail: e.to_string(),
        }
    };
    let (w, h) = (chart.width, chart.height);
    if !ensure_fonts() {
        return Err(fail(png)(&format!(
            "embedded font {FONT_FAMILY} not registered"
        )));
    } else if !(1..=MAX_SIDE).contains(&w) || !(1..=MAX_SIDE).contains(&h) {
        return Err(fail(png)(&format!(
            "image size {w}x{h} outside 1..={MAX_SIDE} px"
        )));
    }
    let mut text = String::new();
    {
        let root = SVGBackend::with_string(&mut text, (w, h)).into_drawing_area();
        let drawn = draw_chart(&root, chart).and_then(|()| root.present());
        drawn.map_err(|e| fail(svg)(&e))?;
    }
    // The encoder picks the format from the extension: `.NAME.PID.tmp.png`.
    let tmp = PathBuf::from(format!("{}.png", temporary_sibling(png).display()));
    let drawn = {
        let root = BitMapBackend::new(&tmp, (w, h)).into_drawing_area();
        draw_chart(&root, chart).and_then(|()| root.present())
        // The backend is dropped here; after a failure it may still flush a partial image.
    };
    let result = (drawn.map_err(|e| fail(png)(&e)))
        .and_then(|()| {
            fs::File::open(&tmp)
                .and_then(|f| f.sync_all())
                .map_err(|e| fail(png)(&e))
        })
        .and_then(|()| write_atomic(svg, text.as_bytes()).map_err(|e| fail(svg)(&e)))
        .and_then(|()| fs::rename(&tmp, png).map_err(|e| fail(png)(&e)));
    if result.is_err() {
        let _ = fs::remove_file(&tmp);
    }
    result
}

/// An ordered colour, light (s = 0) to dark (s = 1; also NaN): plotters' viridis, stopping
/// short of its pale yellow end so that every colour stays visible on white.
pub fn ramp(s: f64) -> RGBColor {
    ViridisRGB::get_color((0.85 * (1.0 - s.clamp(0.0, 1.0))).max(0.0))
}

/// Colour `i` of `n` distinguishable colours, evenly along [`ramp`] (one alone is dark; `i`
/// wraps around).
pub fn palette(i: usize, n: usize) -> RGBColor {
    let n = n.max(1);
    ramp(1.0 - (n - 1 - i % n) as f64 / (n - 1).max(1) as f64)
}

/// A number in a short readable form (3 significant digits), as in titles and tick labels.
pub fn num(x: f64) -> String {
    let rounded = format!("{x:.2e}").parse().unwrap_or(x);
    crate::physics::scales::compact(if x.is_finite() { rounded } else { x })
}

// ---------------------------------------------------------------------------------------------
// Data helpers

/// Smallest and largest finite value, if any.
pub fn finite_range(values: impl IntoIterator<Item = f64>) -> Option<(f64, f64)> {
    let finite = values.into_iter().filter(|v| v.is_finite());
    finite.fold(None, |r, v| {
        Some(r.map_or((v, v), |(lo, hi): (f64, f64)| (lo.min(v), hi.max(v))))
    })
}

/// Splits a curve into runs of finite points (non-finite points are dropped and break the line).
pub fn finite_segments(points: impl IntoIterator<Item = (f64, f64)>) -> Vec<Vec<(f64, f64)>> {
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

/// Reduces a segment (x ascending) with many more points than pixels: per x-bucket keep the
/// first, lowest, highest and last point, in order, so jumps and extremes survive.
fn decimate(segment: Vec<(f64, f64)>, buckets: usize) -> Vec<(f64, f64)> {
    let (x0, x1) = (segment[0].0, segment[segment.len() - 1].0);
    if segment.len() <= 4 * buckets || x1 <= x0 {
        return segment;
    }
    let bucket = |p: &(f64, f64)| ((p.0 - x0) / (x1 - x0) * buckets as f64) as usize;
    let mut out = Vec::with_capacity(4 * buckets + 4);
    for run in segment.chunk_by(|a, b| bucket(a) == bucket(b)) {
        let by_y = |i: &usize, j: &usize| run[*i].1.total_cmp(&run[*j].1);
        let (lo, hi) = ((0..run.len()).min_by(by_y), (0..run.len()).max_by(by_y));
        let mut keep = vec![0, lo.unwrap_or(0), hi.unwrap_or(0), run.len() - 1];
        keep.sort_unstable();
        keep.dedup();
        out.extend(keep.into_iter().map(|k| run[k]));
    }
    out
}

/// A rectangle in axis space (log10 on a log axis).
#[derive(Clone, Copy, Debug)]
struct Bounds {
    x0: f64,
    x1: f64,
    y0: f64,
    y1: f64,
}

impl Bounds {
    fn contains(&self, (x, y): (f64, f64)) -> bool {
        x >= self.x0 && x <= self.x1 && y >= self.y0 && y <= self.y1
    }
}

/// The part of the segment p-q inside `b` (Liang-Barsky), with whether each end was cut.
#[allow(clippy::type_complexity)]
fn clip_segment(
    p: (f64, f64),
    q: (f64, f64),
    b: &Bounds,
) -> Option<((f64, f64), (f64, f64), bool, bool)> {
    let (dx, dy) = (q.0 - p.0, q.1 - p.1);
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for (pk, qk) in [
        (-dx, p.0 - b.x0),
        (dx, b.x1 - p.0),
        (-dy, p.1 - b.y0),
        (dy, b.y1 - p.1),
    ] {
        if pk == 0.0 {
            if qk < 0.0 {
                return None;
            }
        } else if pk < 0.0 {
            t0 = t0.max(qk / pk);
        } else {
            t1 = t1.min(qk / pk);
        }
    }
    if t0 > t1 {
        return None;
    }
    let at = |t: f64| (p.0 + t * dx, p.1 + t * dy);
    let a = if t0 > 0.0 { at(t0) } else { p };
    let z = if t1 < 1.0 { at(t1) } else { q };
    Some((a, z, t0 > 0.0, t1 < 1.0))
}

/// Splits a polyline into its pieces inside `b`.
fn clip_polyline(line: &[(f64, f64)], b: &Bounds) -> Vec<Vec<(f64, f64)>> {
    let mut out = Vec::new();
    let mut current: Vec<(f64, f64)> = Vec::new();
    for w in line.windows(2) {
        match clip_segment(w[0], w[1], b) {
            Some((a, z, cut_start, cut_end)) => {
                if current.is_empty() || cut_start {
                    if !current.is_empty() {
                        out.push(std::mem::take(&mut current));
                    }
                    current.push(a);
                }
                current.push(z);
                if cut_end {
                    out.push(std::mem::take(&mut current));
                }
            }
            None if !current.is_empty() => out.push(std::mem::take(&mut current)),
            None => {}
        }
    }
    if !current.is_empty() {
        out.push(current);
    }
    out
}

// ---------------------------------------------------------------------------------------------
// Axes

/// A value in axis space: log10 on a log axis (NaN where the axis cannot show it).
fn to_axis(v: f64, log: bool) -> f64 {
    match log {
        false => v,
        true if v > 0.0 => v.log10(),
        true => f64::NAN,
    }
}

fn from_axis(a: f64, log: bool) -> f64 {
    if log {
        10f64.powf(a)
    } else {
        a
    }
}

/// The axis-space range of an axis: `given` if usable, else the data extent padded by 5%.
fn axis_range(
    values: impl Iterator<Item = f64>,
    given: Option<(f64, f64)>,
    log: bool,
) -> (f64, f64) {
    if let Some((a, b)) = given {
        let (a, b) = (to_axis(a.min(b), log), to_axis(a.max(b), log));
        if a.is_finite() && b.is_finite() && b > a {
            return (a, b);
        }
    }
    let Some((lo, hi)) = finite_range(values.map(|v| to_axis(v, log))) else {
        return if log { (-1.0, 1.0) } else { (0.0, 1.0) };
    };
    let pad = match hi - lo {
        span if span > 0.0 => 0.05 * span,
        _ if log || lo == 0.0 => 0.5,
        _ => 0.05 * lo.abs(),
    };
    (lo - pad, hi + pad)
}

/// Tick values on a log axis over 10^lo..10^hi: 1, 2, 5 per decade if 3 to 10 of them, else
/// every k-th decade (more) or 1..9 per decade (fewer), else 5 evenly spaced values.
fn log_ticks(lo: f64, hi: f64) -> Vec<f64> {
    let inside = |v: &f64| (lo - 1e-9..=hi + 1e-9).contains(&v.log10());
    let decades = (lo.floor() as i32)..=(hi.ceil() as i32);
    let with = |mantissas: &'static [f64], every: i32| -> Vec<f64> {
        decades
            .clone()
            .filter(|d| d.rem_euclid(every) == 0)
            .flat_map(|d| mantissas.iter().map(move |m| m * 10f64.powi(d)))
            .filter(inside)
            .collect()
    };
    let fine = with(&[1.0, 2.0, 5.0], 1);
    let finer = || with(&[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0], 1);
    let even = |k: i32| 10f64.powf(lo + (hi - lo) * k as f64 / 4.0);
    match fine.len() {
        3..=10 => fine,
        11.. => with(&[1.0], ((hi.ceil() - lo.floor()) as i32 + 10) / 10),
        _ if finer().len() >= 2 => finer(),
        _ => (0..5).map(even).collect(),
    }
}

// ---------------------------------------------------------------------------------------------
// Drawing

fn draw_chart<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, chart: &Chart) -> DrawResult<DB> {
    root.fill(&WHITE)?;
    let body = if chart.title.trim().is_empty() {
        root.clone()
    } else {
        root.margin(6, 0, 0, 0)
            .titled(&chart.title, font(TITLE_SIZE))?
    };
    let one_row = [chart.panels.len().max(1)];
    let rows = if chart.rows.is_empty() {
        &one_row[..]
    } else {
        &chart.rows
    };
    let mut panels = chart.panels.iter();
    for (row, &n) in body.split_evenly((rows.len(), 1)).iter().zip(rows) {
        let n = n.max(1);
        for (area, panel) in row.split_evenly((1, n)).iter().zip(panels.by_ref().take(n)) {
            draw_panel(area, panel)?;
        }
    }
    Ok(())
}

fn draw_panel<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, panel: &Panel) -> DrawResult<DB> {
    let points = || panel.series.iter().flat_map(|s| s.points.iter());
    let (x0, x1) = axis_range(points().map(|p| p.0), panel.x_range, panel.log_x);
    let (y0, y1) = axis_range(points().map(|p| p.1), panel.y_range, panel.log_y);
    let b = Bounds { x0, x1, y0, y1 };
    let (lx, ly) = (panel.log_x, panel.log_y);
    let xs = from_axis(x0, lx)..from_axis(x1, lx);
    let ys = from_axis(y0, ly)..from_axis(y1, ly);
    let (x_log, y_log) = (
        || xs.clone().log_scale().with_key_points(log_ticks(x0, x1)),
        || ys.clone().log_scale().with_key_points(log_ticks(y0, y1)),
    );
    match (lx, ly) {
        (false, false) => draw_on(area, panel, b, xs.clone(), ys.clone()),
        (true, false) => draw_on(area, panel, b, x_log(), ys.clone()),
        (false, true) => draw_on(area, panel, b, xs.clone(), y_log()),
        (true, true) => draw_on(area, panel, b, x_log(), y_log()),
    }
}

/// Data positions sampled along a piece (in plot-area fractions), for placing the legend.
fn sample(piece: &[(f64, f64)], b: &Bounds, out: &mut Vec<(f64, f64)>) {
    let norm = |(x, y): (f64, f64)| ((x - b.x0) / (b.x1 - b.x0), (y - b.y0) / (b.y1 - b.y0));
    for w in piece.windows(2) {
        let (p, q) = (norm(w[0]), norm(w[1]));
        let steps = ((q.0 - p.0).hypot(q.1 - p.1) / 0.01)
            .ceil()
            .clamp(1.0, 100.0) as usize;
        out.extend((0..steps).map(|k| {
            let f = k as f64 / steps as f64;
            (p.0 + f * (q.0 - p.0), p.1 + f * (q.1 - p.1))
        }));
    }
    out.extend(piece.last().map(|&p| norm(p)));
}

fn draw_on<DB, X, Y>(
    area: &DrawingArea<DB, Shift>,
    panel: &Panel,
    b: Bounds,
    x: X,
    y: Y,
) -> DrawResult<DB>
where
    DB: DrawingBackend,
    X: AsRangedCoord<Value = f64>,
    Y: AsRangedCoord<Value = f64>,
    X::CoordDescType: ValueFormatter<f64>,
    Y::CoordDescType: ValueFormatter<f64>,
{
    let has = |s: &str| !s.trim().is_empty();
    let desc = |s: &str| if has(s) { AXIS_DESC_SIZE + 12 } else { 0 };
    let mut builder = ChartBuilder::on(area);
    builder
        .margin(10)
        .margin_right(24)
        .x_label_area_size(TICK_SIZE + 16 + desc(&panel.x_label))
        .y_label_area_size(62 + desc(&panel.y_label));
    if has(&panel.title) {
        builder.caption(&panel.title, font(PANEL_TITLE_SIZE));
    } else {
        builder.margin_top(16);
    }
    let mut chart = builder.build_cartesian_2d(x, y)?;
    let (lx, ly) = (panel.log_x, panel.log_y);
    let (w, h) = chart.plotting_area().dim_in_pixel();
    // A linear tick at round-off distance from zero reads 0 (not -2.22e-16).
    let tick = |span: f64| move |v: &f64| num(if v.abs() < 1e-9 * span { 0.0 } else { *v });
    let (fx, fy) = (
        tick(if lx { 0.0 } else { b.x1 - b.x0 }),
        tick(if ly { 0.0 } else { b.y1 - b.y0 }),
    );
    {
        let mut mesh = chart.configure_mesh();
        mesh.x_labels((w as usize / 90).clamp(3, 12))
            .y_labels((h as usize / 48).clamp(3, 12))
            .label_style(font(TICK_SIZE))
            .axis_desc_style(font(AXIS_DESC_SIZE))
            .light_line_style(RGBColor(243, 243, 243))
            .bold_line_style(RGBColor(218, 218, 218))
            .x_label_formatter(&fx)
            .y_label_formatter(&fy);
        if has(&panel.x_label) {
            mesh.x_desc(panel.x_label.as_str());
        }
        if has(&panel.y_label) {
            mesh.y_desc(panel.y_label.as_str());
        }
        mesh.draw()?;
    }

    let value = move |(x, y): (f64, f64)| (from_axis(x, lx), from_axis(y, ly));
    let mut covered = Vec::new();
    for s in &panel.series {
        let mapped: Vec<(f64, f64)> = s
            .points
            .iter()
            .map(|&(x, y)| (to_axis(x, lx), to_axis(y, ly)))
            .collect();
        let style = s.color.stroke_width(2);
        if s.style != LineStyle::Markers {
            let pieces = finite_segments(mapped.iter().copied());
            for piece in pieces.iter().flat_map(|seg| clip_polyline(seg, &b)) {
                let piece = match piece.windows(2).all(|w| w[0].0 <= w[1].0) {
                    true => decimate(piece, 2 * w.max(1) as usize),
                    false => piece,
                };
                sample(&piece, &b, &mut covered);
                let pts = piece.into_iter().map(value);
                if s.style == LineStyle::Dashed {
                    chart.draw_series(DashedLineSeries::new(pts, 8, 5, style))?;
                } else {
                    chart.draw_series(LineSeries::new(pts, style))?;
                }
            }
        }
        let markers: Vec<(f64, f64)> = match s.style {
            LineStyle::Markers | LineStyle::SolidWithMarkers => {
                mapped.into_iter().filter(|&p| b.contains(p)).collect()
            }
            _ => Vec::new(),
        };
        for &m in &markers {
            sample(&[m], &b, &mut covered);
        }
        let radius = match (s.style, markers.len()) {
            (LineStyle::Markers, 0..=300) => 5,
            (_, 0..=300) => 4,
            (_, 301..=3000) => 3,
            _ => 2,
        };
        let (c, fill) = (s.color, s.color.filled());
        let circles = markers
            .into_iter()
            .map(|m| Circle::new(value(m), radius, fill));
        let drawn = chart.draw_series(circles)?;
        if !has(&s.label) {
            continue;
        }
        let line = move |(x, y): (i32, i32)| PathElement::new(vec![(x, y), (x + 24, y)], style);
        let anno = drawn.label(s.label.as_str());
        match s.style {
            LineStyle::Solid => anno.legend(line),
            LineStyle::Dashed => anno.legend(move |(x, y)| {
                DashedPathElement::new(vec![(x, y), (x + 24, y)], 6, 4, style)
            }),
            LineStyle::Markers => anno.legend(move |(x, y)| Circle::new((x + 12, y), 4, fill)),
            LineStyle::SolidWithMarkers => anno.legend(move |(x, y)| {
                EmptyElement::at((x, y)) + line((0, 0)) + Circle::new((12, 0), 3, c.filled())
            }),
        };
    }

    let plot = chart.plotting_area().strip_coord_spec();
    if covered.is_empty() {
        let style = font(AXIS_DESC_SIZE)
            .color(&RGBColor(150, 150, 150))
            .pos(Pos::new(HPos::Center, VPos::Center));
        plot.draw_text("no data", &style, (w as i32 / 2, h as i32 / 2))?;
    }
    let note = panel.note.as_deref().map(|n| n.replace(['\n', '\r'], " "));
    let note = note.filter(|n| has(n));
    if let Some(note) = &note {
        let style = font(TICK_SIZE).color(&RGBColor(60, 60, 60));
        let (tw, th) = plot.estimate_text_size(note, &style)?;
        let corner = [(4, 4), (tw as i32 + 12, th as i32 + 10)];
        plot.draw(&Rectangle::new(corner, WHITE.mix(0.85).filled()))?;
        plot.draw_text(note, &style, (8, 7))?;
    }

    // The legend goes into the corner that hides the fewest data samples (upper right, upper
    // left unless the note is there, lower right, lower left on ties).
    let all = panel.series.iter().map(|s| s.label.as_str());
    let labels: Vec<&str> = all.filter(|l| has(l)).collect();
    if labels.is_empty() {
        return Ok(());
    }
    let chars = labels.iter().map(|l| l.chars().count()).max().unwrap_or(0);
    let box_w = (chars as f64 * 8.0 + 64.0) / w.max(1) as f64;
    let box_h = (labels.len() as f64 * 20.0 + 24.0) / h.max(1) as f64;
    let hidden = |right: bool, top: bool| {
        let in_x = |x: f64| if right { x >= 1.0 - box_w } else { x <= box_w };
        let in_y = |y: f64| if top { y >= 1.0 - box_h } else { y <= box_h };
        covered.iter().filter(|p| in_x(p.0) && in_y(p.1)).count()
    };
    use SeriesLabelPosition::{LowerLeft, LowerRight, UpperLeft, UpperRight};
    let corners = [
        (UpperRight, 1, 1),
        (UpperLeft, 0, 1),
        (LowerRight, 1, 0),
        (LowerLeft, 0, 0),
    ];
    let free = corners
        .into_iter()
        .filter(|c| note.is_none() || c.1 + (1 - c.2) > 0);
    let best = free.min_by_key(|c| hidden(c.1 == 1, c.2 == 1));
    let position = best.map_or(UpperRight, |c| c.0);
    chart
        .configure_series_labels()
        .position(position)
        .background_style(WHITE.mix(0.9))
        .border_style(RGBColor(160, 160, 160))
        .label_font(font(LEGEND_SIZE))
        .legend_area_size(34)
        .margin(10)
        .draw()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clipping_ticks_ranges_and_decimation() {
        let b = Bounds {
            x0: 0.0,
            x1: 1.0,
            y0: 0.0,
            y1: 1.0,
        };
        let clip = |line: &[(f64, f64)]| clip_polyline(line, &b);
        assert_eq!(clip(&[(-1.0, 0.5), (2.0, 0.5)]), [[(0.0, 0.5), (1.0, 0.5)]]);
        assert_eq!(clip(&[(0.5, 0.5), (0.5, 2.0), (0.6, 0.5)]).len(), 2);
        assert!(clip(&[(2.0, 2.0), (3.0, 3.0)]).is_empty());
        assert_eq!(log_ticks(0.0, 1.0), [1.0, 2.0, 5.0, 10.0]);
        assert_eq!(
            (log_ticks(-6.0, 6.0).len(), log_ticks(-0.5, -0.4).len()),
            (7, 5)
        );
        assert_eq!(
            axis_range([0.0, 10.0, 1e3].into_iter(), None, true),
            (0.9, 3.1)
        );
        assert_eq!(
            axis_range([].into_iter(), Some((2.0, 1.0)), false),
            (1.0, 2.0)
        );
        let spike = |i: usize| (i as f64, if i == 54_321 { 5e5 } else { 0.0 });
        let pts: Vec<(f64, f64)> = (0..100_000).map(spike).collect();
        let d = decimate(pts.clone(), 500);
        assert!(d.len() <= 2_000 && d.contains(&pts[54_321]) && d[0] == pts[0]);
        assert_eq!(d.last(), pts.last());
        for (x, s) in [
            (0.123456, "0.123"),
            (1.5e-5, "1.5e-5"),
            (30.0, "30"),
            (f64::NAN, "NaN"),
        ] {
            assert_eq!(num(x), s);
        }
    }
}
