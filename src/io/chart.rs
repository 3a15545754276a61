//! A generic chart renderer: one or more side-by-side panels of line and marker series, written
//! as both PNG and SVG.
//!
//! Text uses the embedded DejaVu Sans font (see [`crate::io::plots`]), so charts render the same
//! on a machine without system fonts. Both files are written atomically: the SVG is rendered to
//! memory and the PNG to a temporary sibling file; only when both drawings succeeded are they
//! moved into place.
//!
//! Axes are linear or logarithmic (base 10). Internally every value is mapped to "axis space"
//! (log10 for a log axis) before plotting; non-finite values, and non-positive values on a log
//! axis, are skipped and break a line. Lines are clipped to the plot area, so explicit ranges
//! narrower than the data are fine. The legend goes into whichever corner of the plot area
//! covers the least data.

use crate::io::atomic::write_atomic;
use crate::io::plots::{
    dashed_legend, decimate, ensure_fonts, finite_segments, font, num, solid_legend, temporary_png,
    PlotError,
};
use plotters::coord::ranged1d::{DefaultFormatting, KeyPointHint, KeyPointWeight, Ranged};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::fs;
use std::ops::Range;
use std::path::Path;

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
    /// Legend text; an empty label keeps the series out of the legend.
    pub label: String,
    /// (x, y) data; non-finite points are skipped and break the line.
    pub points: Vec<(f64, f64)>,
    /// Line and marker colour.
    pub color: RGBColor,
    /// How the series is drawn.
    pub style: LineStyle,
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
    /// Horizontal range (either order); `None`: the finite data extent with 5% padding (in
    /// log10 on a log axis). An unusable range (non-finite, empty, or not positive on a log
    /// axis) is ignored. Data outside the range is clipped.
    pub x_range: Option<(f64, f64)>,
    /// Vertical range, as `x_range`.
    pub y_range: Option<(f64, f64)>,
    /// Logarithmic horizontal axis (non-positive x are skipped).
    pub log_x: bool,
    /// Logarithmic vertical axis (non-positive y are skipped).
    pub log_y: bool,
    /// (x, y_low, y_high) drawn as vertical bars in the colour of the first
    /// [`LineStyle::Markers`] series (else the first series, else black).
    pub error_bars: Vec<(f64, f64, f64)>,
    /// One line of text inside the plot area, top left.
    pub note: Option<String>,
}

/// A whole image: a title over panels laid out side by side.
#[derive(Clone, Debug)]
pub struct Chart {
    /// Title over all panels (may be empty).
    pub title: String,
    /// The panels, left to right (normally 1 or 2).
    pub panels: Vec<Panel>,
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
}

impl Default for Chart {
    fn default() -> Self {
        Chart {
            title: String::new(),
            panels: Vec::new(),
            width: 900,
            height: 600,
        }
    }
}

/// Largest accepted image side in pixels.
const MAX_SIDE: u32 = 16_384;

const TITLE_SIZE: u32 = 22;
const PANEL_TITLE_SIZE: u32 = 19;
const AXIS_DESC_SIZE: u32 = 17;
const TICK_SIZE: u32 = 14;
const NOTE_SIZE: u32 = 14;
/// Length of a legend line sample (as drawn by the legend helpers in `plots`), in pixels.
const GLYPH: i32 = 24;

const LIGHT_GRID: RGBColor = RGBColor(243, 243, 243);
const BOLD_GRID: RGBColor = RGBColor(218, 218, 218);
const LEGEND_BORDER: RGBColor = RGBColor(160, 160, 160);
const NOTE_COLOUR: RGBColor = RGBColor(60, 60, 60);
const NO_DATA_COLOUR: RGBColor = RGBColor(150, 150, 150);

type DrawResult<DB> = Result<(), DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;

/// Renders `chart` into `png` and `svg`. Both are written atomically, and neither is touched
/// unless both drawings succeed.
pub fn render(chart: &Chart, png: &Path, svg: &Path) -> Result<(), PlotError> {
    if !ensure_fonts() {
        return Err(PlotError::Font {
            path: png.to_path_buf(),
        });
    }
    let (w, h) = (chart.width, chart.height);
    if w == 0 || h == 0 || w > MAX_SIDE || h > MAX_SIDE {
        return Err(PlotError::Draw {
            path: png.to_path_buf(),
            detail: format!("image size {w}x{h} outside 1..={MAX_SIDE} px"),
        });
    }
    let draw_error = |path: &Path, detail: String| PlotError::Draw {
        path: path.to_path_buf(),
        detail,
    };

    let mut text = String::new();
    {
        let root = SVGBackend::with_string(&mut text, (w, h)).into_drawing_area();
        draw_chart(&root, chart)
            .and_then(|()| root.present())
            .map_err(|e| draw_error(svg, e.to_string()))?;
    }

    let tmp = temporary_png(png);
    let drawn = {
        let root = BitMapBackend::new(&tmp, (w, h)).into_drawing_area();
        draw_chart(&root, chart).and_then(|()| root.present())
        // The backend is dropped here; after a failure it may still flush a partial image.
    };
    let result = drawn
        .map_err(|e| draw_error(png, e.to_string()))
        .and_then(|()| {
            fs::File::open(&tmp)
                .and_then(|f| f.sync_all())
                .map_err(|source| PlotError::Io {
                    path: png.to_path_buf(),
                    source,
                })
        })
        .and_then(|()| {
            write_atomic(svg, text.as_bytes()).map_err(|source| PlotError::Io {
                path: svg.to_path_buf(),
                source,
            })
        })
        .and_then(|()| {
            fs::rename(&tmp, png).map_err(|source| PlotError::Io {
                path: png.to_path_buf(),
                source,
            })
        });
    if result.is_err() {
        let _ = fs::remove_file(&tmp);
    }
    result
}

/// Colour `i` of `n` distinguishable colours: a qualitative palette (Tableau 10) for up to 10
/// series, otherwise an ordered perceptual ramp (viridis, stopping short of its pale yellow end
/// so that every colour stays visible on white). Out-of-range `i` wraps around.
pub fn palette(i: usize, n: usize) -> RGBColor {
    const QUALITATIVE: [RGBColor; 10] = [
        RGBColor(31, 119, 180),
        RGBColor(255, 127, 14),
        RGBColor(44, 160, 44),
        RGBColor(214, 39, 40),
        RGBColor(148, 103, 189),
        RGBColor(140, 86, 75),
        RGBColor(227, 119, 194),
        RGBColor(127, 127, 127),
        RGBColor(188, 189, 34),
        RGBColor(23, 190, 207),
    ];
    // viridis at 0, 1/8, ..., 1.
    const RAMP: [(f64, f64, f64); 9] = [
        (68.0, 1.0, 84.0),
        (72.0, 36.0, 117.0),
        (65.0, 68.0, 135.0),
        (53.0, 95.0, 141.0),
        (42.0, 120.0, 142.0),
        (33.0, 145.0, 140.0),
        (34.0, 168.0, 132.0),
        (68.0, 191.0, 112.0),
        (122.0, 209.0, 81.0),
    ];
    let n = n.max(1);
    let i = i % n;
    if n <= QUALITATIVE.len() {
        return QUALITATIVE[i];
    }
    let s = i as f64 / (n - 1) as f64 * (RAMP.len() - 1) as f64;
    let k = (s.floor() as usize).min(RAMP.len() - 2);
    let f = s - k as f64;
    let (a, b) = (RAMP[k], RAMP[k + 1]);
    let mix = |p: f64, q: f64| (p + (q - p) * f).round() as u8;
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

// ---------------------------------------------------------------------------------------------
// Axes

/// One axis in axis space: `lo..hi` are values, or log10 of values on a log axis.
#[derive(Clone, Debug)]
struct Axis {
    lo: f64,
    hi: f64,
    log: bool,
    /// How many labelled ticks to aim for.
    labels: usize,
}

/// Tick positions in axis space.
struct Ticks {
    major: Vec<f64>,
    minor: Vec<f64>,
    /// Spacing of linear major ticks (decides the decimals shown); 0 on log axes.
    step: f64,
}

impl Axis {
    /// The axis for `values` (data, in value space) or an explicit `range`.
    fn new(
        values: impl IntoIterator<Item = f64>,
        range: Option<(f64, f64)>,
        log: bool,
        labels: usize,
    ) -> Axis {
        let to_axis = |v: f64| axis_value(v, log);
        let explicit = range
            .map(|(a, b)| (to_axis(a), to_axis(b)))
            .filter(|(a, b)| a.is_finite() && b.is_finite() && a != b)
            .map(|(a, b)| (a.min(b), a.max(b)));
        let (lo, hi) = explicit.unwrap_or_else(|| {
            let data = values
                .into_iter()
                .map(to_axis)
                .filter(|v| v.is_finite())
                // Keeps the padded span finite.
                .map(|v| v.clamp(-1e300, 1e300))
                .fold(None, |acc: Option<(f64, f64)>, v| match acc {
                    None => Some((v, v)),
                    Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
                });
            match data {
                Some((lo, hi)) if hi > lo => {
                    let pad = 0.05 * (hi - lo);
                    (lo - pad, hi + pad)
                }
                Some((v, _)) if log => (v - 0.5, v + 0.5),
                Some((0.0, _)) => (-1.0, 1.0),
                Some((v, _)) => (v - 0.1 * v.abs(), v + 0.1 * v.abs()),
                None => (0.0, 1.0),
            }
        });
        // A span too small to resolve in f64 is widened.
        let min_span = 1e-9 * lo.abs().max(hi.abs()).max(f64::MIN_POSITIVE);
        let (lo, hi) = if hi - lo < min_span {
            let mid = 0.5 * (lo + hi);
            (mid - min_span, mid + min_span)
        } else {
            (lo, hi)
        };
        Axis {
            lo,
            hi,
            log,
            labels: labels.max(2),
        }
    }

    fn to_axis(&self, v: f64) -> f64 {
        axis_value(v, self.log)
    }

    fn contains(&self, t: f64) -> bool {
        t >= self.lo && t <= self.hi
    }

    fn ticks(&self, max: usize) -> Ticks {
        let max = max.max(2);
        if self.log {
            log_ticks(self.lo, self.hi, max)
        } else {
            linear_ticks(self.lo, self.hi, max)
        }
    }

    /// The tick label at axis-space position `t`.
    fn label(&self, t: f64) -> String {
        if self.log {
            compact(10f64.powf(t))
        } else {
            let step = self.ticks(self.labels).step;
            linear_label(t, step, self.lo.abs().max(self.hi.abs()))
        }
    }
}

fn axis_value(v: f64, log: bool) -> f64 {
    if !log {
        v
    } else if v > 0.0 {
        v.log10()
    } else {
        f64::NAN
    }
}

impl Ranged for Axis {
    type FormatOption = DefaultFormatting;
    type ValueType = f64;

    fn map(&self, value: &f64, limit: (i32, i32)) -> i32 {
        let f = (value - self.lo) / (self.hi - self.lo);
        let px = limit.0 as f64 + f * (limit.1 - limit.0) as f64;
        // Far-off points still map to coordinates the rasteriser handles.
        px.round().clamp(-1e6, 1e6) as i32
    }

    fn key_points<H: KeyPointHint>(&self, hint: H) -> Vec<f64> {
        let ticks = self.ticks(hint.bold_points());
        match hint.weight() {
            KeyPointWeight::Bold => ticks.major,
            KeyPointWeight::Any if ticks.minor.len() <= hint.max_num_points() => ticks.minor,
            KeyPointWeight::Any => ticks.major,
        }
    }

    fn range(&self) -> Range<f64> {
        self.lo..self.hi
    }
}

/// Multiples of `step` inside [lo, hi].
fn multiples(lo: f64, hi: f64, step: f64) -> Vec<f64> {
    let k0 = (lo / step - 1e-9).ceil();
    let k1 = (hi / step + 1e-9).floor();
    if !(k0.is_finite() && k1.is_finite()) || k1 - k0 > 10_000.0 {
        return Vec::new();
    }
    let mut out = Vec::new();
    let mut k = k0;
    while k <= k1 {
        let v = k * step;
        out.push(if v.abs() < 1e-9 * step { 0.0 } else { v });
        k += 1.0;
    }
    out
}

/// At most `max` ticks at 1, 2, 2.5 or 5 times a power of ten, with minor ticks between.
fn linear_ticks(lo: f64, hi: f64, max: usize) -> Ticks {
    let span = hi - lo;
    if !(span.is_finite() && span > 0.0) {
        return Ticks {
            major: Vec::new(),
            minor: Vec::new(),
            step: 1.0,
        };
    }
    let mut mag = 10f64.powf((span / max as f64).log10().floor());
    loop {
        for m in [1.0, 2.0, 2.5, 5.0] {
            let step = m * mag;
            let major = multiples(lo, hi, step);
            if major.len() <= max && !major.is_empty() || step > span {
                let sub = if m == 2.0 { 4.0 } else { 5.0 };
                return Ticks {
                    minor: multiples(lo, hi, step / sub),
                    major,
                    step,
                };
            }
        }
        mag *= 10.0;
    }
}

/// Log-axis ticks: decades (every 2nd, 5th, 10th, ... decade over a wide range) with 2..9
/// minor ticks; over less than about two decades 1-2-5 or 1..9 steps; over less than a factor
/// of about three, linear steps in value space.
fn log_ticks(lo: f64, hi: f64, max: usize) -> Ticks {
    const ALL: [u32; 9] = [1, 2, 3, 4, 5, 6, 7, 8, 9];
    let (k0, k1) = ((lo - 1e-9).ceil(), (hi + 1e-9).floor());
    // Decades labelled inside the range.
    let decades = k1 - k0 + 1.0;
    let by_decades = || {
        let mut every = 1.0;
        'search: loop {
            for m in [1.0, 2.0, 5.0] {
                if multiples(lo, hi, m * every).len() <= max {
                    every *= m;
                    break 'search;
                }
            }
            every *= 10.0;
        }
        let minor = if every == 1.0 && decades <= 60.0 {
            sub_decade(lo, hi, &ALL)
        } else if decades <= 600.0 {
            multiples(k0, k1, 1.0)
        } else {
            Vec::new()
        };
        Ticks {
            major: multiples(lo, hi, every),
            minor,
            step: 0.0,
        }
    };
    if decades >= 3.0 {
        return by_decades();
    }
    for set in [&[1, 2, 5][..], &ALL[..]] {
        let major = sub_decade(lo, hi, set);
        if major.len() >= 3 && major.len() <= max {
            return Ticks {
                major,
                minor: sub_decade(lo, hi, &ALL),
                step: 0.0,
            };
        }
    }
    if decades >= 2.0 {
        return by_decades();
    }
    let lin = linear_ticks(10f64.powf(lo), 10f64.powf(hi), max);
    let to_log = |v: Vec<f64>| v.into_iter().filter(|&v| v > 0.0).map(f64::log10).collect();
    Ticks {
        major: to_log(lin.major),
        minor: to_log(lin.minor),
        step: 0.0,
    }
}

/// log10(m 10^k) for every m in `mantissas` and every decade k, inside [lo, hi].
fn sub_decade(lo: f64, hi: f64, mantissas: &[u32]) -> Vec<f64> {
    let mut out = Vec::new();
    for k in multiples(lo.floor(), hi.ceil(), 1.0) {
        for &m in mantissas {
            let t = k + f64::from(m).log10();
            if t >= lo - 1e-9 && t <= hi + 1e-9 {
                out.push(t);
            }
        }
    }
    out
}

/// A linear tick label: as many decimals as `step` needs, scientific for very large or small
/// magnitudes (`magnitude`: the largest |value| on the axis).
fn linear_label(v: f64, step: f64, magnitude: f64) -> String {
    if v.abs() < 1e-6 * step {
        return "0".to_string();
    }
    let decimals = |s: f64| {
        (0..=12)
            .find(|&d| {
                let scaled = s * 10f64.powi(d);
                (scaled - scaled.round()).abs() < 1e-6 * scaled.abs().max(1.0)
            })
            .unwrap_or(12) as usize
    };
    if (1e-3..1e5).contains(&magnitude) {
        let d = decimals(step);
        format!("{v:.d$}")
    } else {
        let e = magnitude.log10().floor() as i32;
        let d = decimals(step / 10f64.powi(e)).min(6);
        trim_exponent_form(format!("{v:.d$e}"))
    }
}

/// Drops trailing zeros from the mantissa of a number in scientific notation ("1.50e-5" to
/// "1.5e-5", "2.0e3" to "2e3"); other text is returned unchanged.
fn trim_exponent_form(s: String) -> String {
    match s.split_once('e') {
        Some((mantissa, exponent)) if mantissa.contains('.') => {
            let mantissa = mantissa.trim_end_matches('0').trim_end_matches('.');
            format!("{mantissa}e{exponent}")
        }
        _ => s,
    }
}

/// A short form of a log-axis tick value (3 significant digits, trailing zeros dropped):
/// "0.001", "0.05", "200", "2e-5", "1e6".
fn compact(v: f64) -> String {
    let a = v.abs();
    if (1e-3..1e-2).contains(&a) {
        let s = format!("{v:.5}");
        return s.trim_end_matches('0').trim_end_matches('.').to_string();
    }
    trim_exponent_form(num(v))
}

// ---------------------------------------------------------------------------------------------
// Geometry

/// A rectangle in axis space.
#[derive(Clone, Copy)]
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
        } else {
            let t = qk / pk;
            if pk < 0.0 {
                if t > t1 {
                    return None;
                }
                t0 = t0.max(t);
            } else {
                if t < t0 {
                    return None;
                }
                t1 = t1.min(t);
            }
        }
    }
    let at = |t: f64| (p.0 + t * dx, p.1 + t * dy);
    let a = if t0 > 0.0 { at(t0) } else { p };
    let z = if t1 < 1.0 { at(t1) } else { q };
    Some((a, z, t0 > 0.0, t1 < 1.0))
}

/// Splits a polyline into its pieces inside `b`.
fn clip_polyline(line: &[(f64, f64)], b: &Bounds) -> Vec<Vec<(f64, f64)>> {
    if line.len() == 1 {
        return if b.contains(line[0]) {
            vec![line.to_vec()]
        } else {
            Vec::new()
        };
    }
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

/// Indices of the vertices of a pixel polyline kept by Douglas-Peucker simplification with
/// tolerance `tol` (pixels); the ends are always kept.
fn simplify(pixels: &[(i32, i32)], tol: f64) -> Vec<usize> {
    let n = pixels.len();
    if n <= 2 {
        return (0..n).collect();
    }
    let mut keep = vec![false; n];
    keep[0] = true;
    keep[n - 1] = true;
    let mut stack = vec![(0, n - 1)];
    while let Some((a, b)) = stack.pop() {
        if b <= a + 1 {
            continue;
        }
        let (ax, ay) = (pixels[a].0 as f64, pixels[a].1 as f64);
        let (dx, dy) = (pixels[b].0 as f64 - ax, pixels[b].1 as f64 - ay);
        let len = dx.hypot(dy);
        let (mut worst, mut at) = (-1.0, a);
        for (i, p) in pixels.iter().enumerate().take(b).skip(a + 1) {
            let (px, py) = (p.0 as f64 - ax, p.1 as f64 - ay);
            let d = if len > 0.0 {
                (px * dy - py * dx).abs() / len
            } else {
                px.hypot(py)
            };
            if d > worst {
                worst = d;
                at = i;
            }
        }
        if worst > tol {
            keep[at] = true;
            stack.push((a, at));
            stack.push((at, b));
        }
    }
    (0..n).filter(|&i| keep[i]).collect()
}

/// Adds pixel samples along a polyline (every few pixels) to `out`.
fn sample_pixels(pixels: &[(i32, i32)], out: &mut Vec<(i32, i32)>) {
    if let Some(&first) = pixels.first() {
        out.push(first);
    }
    for w in pixels.windows(2) {
        let (dx, dy) = (w[1].0 - w[0].0, w[1].1 - w[0].1);
        let steps = (dx.abs().max(dy.abs()) / 3).clamp(1, 2_000);
        for s in 1..=steps {
            out.push((w[0].0 + dx * s / steps, w[0].1 + dy * s / steps));
        }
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
    if chart.panels.is_empty() {
        return Ok(());
    }
    let areas = body.split_evenly((1, chart.panels.len()));
    for (area, panel) in areas.iter().zip(&chart.panels) {
        draw_panel(area, panel)?;
    }
    Ok(())
}

/// A series mapped to axis space and clipped to the plot area.
struct Prepared<'a> {
    series: &'a Series,
    lines: Vec<Vec<(f64, f64)>>,
    markers: Vec<(f64, f64)>,
}

fn has_line(style: LineStyle) -> bool {
    matches!(
        style,
        LineStyle::Solid | LineStyle::Dashed | LineStyle::SolidWithMarkers
    )
}

fn has_markers(style: LineStyle) -> bool {
    matches!(style, LineStyle::Markers | LineStyle::SolidWithMarkers)
}

fn draw_panel<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, panel: &Panel) -> DrawResult<DB> {
    let (w, h) = area.dim_in_pixel();
    let xs = panel
        .series
        .iter()
        .flat_map(|s| s.points.iter().map(|p| p.0))
        .chain(panel.error_bars.iter().map(|e| e.0));
    let ys = panel
        .series
        .iter()
        .flat_map(|s| s.points.iter().map(|p| p.1))
        .chain(panel.error_bars.iter().flat_map(|e| [e.1, e.2]));
    let x_labels = ((w as i32 - 140) / 90).clamp(3, 12) as usize;
    let y_labels = ((h as i32 - 120) / 48).clamp(3, 12) as usize;
    let xa = Axis::new(xs, panel.x_range, panel.log_x, x_labels);
    let ya = Axis::new(ys, panel.y_range, panel.log_y, y_labels);

    // Room for the widest y tick label.
    let tick_font = font(TICK_SIZE);
    let mut widest = 0;
    for t in ya.ticks(ya.labels).major {
        widest = widest.max(area.estimate_text_size(&ya.label(t), &tick_font)?.0);
    }
    let has_x_desc = !panel.x_label.trim().is_empty();
    let has_y_desc = !panel.y_label.trim().is_empty();
    let y_area = widest + 14 + if has_y_desc { AXIS_DESC_SIZE + 12 } else { 0 };
    let x_area = TICK_SIZE + 16 + if has_x_desc { AXIS_DESC_SIZE + 12 } else { 0 };

    let mut builder = ChartBuilder::on(area);
    builder
        .margin(10)
        .margin_right(24)
        .x_label_area_size(x_area)
        .y_label_area_size(y_area);
    if !panel.title.trim().is_empty() {
        builder.caption(&panel.title, font(PANEL_TITLE_SIZE));
    } else {
        builder.margin_top(16);
    }
    let mut chart = builder.build_cartesian_2d(xa.clone(), ya.clone())?;
    let x_format = |t: &f64| xa.label(*t);
    let y_format = |t: &f64| ya.label(*t);
    {
        let mut mesh = chart.configure_mesh();
        mesh.x_labels(xa.labels)
            .y_labels(ya.labels)
            .label_style(font(TICK_SIZE))
            .axis_desc_style(font(AXIS_DESC_SIZE))
            .light_line_style(LIGHT_GRID)
            .bold_line_style(BOLD_GRID)
            .x_label_formatter(&x_format)
            .y_label_formatter(&y_format);
        if has_x_desc {
            mesh.x_desc(panel.x_label.as_str());
        }
        if has_y_desc {
            mesh.y_desc(panel.y_label.as_str());
        }
        mesh.draw()?;
    }

    let bounds = Bounds {
        x0: xa.lo,
        x1: xa.hi,
        y0: ya.lo,
        y1: ya.hi,
    };
    let (plot_w, plot_h) = chart.plotting_area().dim_in_pixel();
    let base = chart.plotting_area().get_base_pixel();
    let mapper = chart.plotting_area().clone();
    let to_pixel = |p: &(f64, f64)| {
        let (x, y) = mapper.map_coordinate(p);
        (x - base.0, y - base.1)
    };
    let buckets = 2 * plot_w.max(1) as usize;

    let prepared: Vec<Prepared> = panel
        .series
        .iter()
        .map(|s| {
            let mapped: Vec<(f64, f64)> = s
                .points
                .iter()
                .map(|&(x, y)| (xa.to_axis(x), ya.to_axis(y)))
                .collect();
            let lines = if has_line(s.style) {
                finite_segments(mapped.iter().copied())
                    .iter()
                    .flat_map(|seg| clip_polyline(seg, &bounds))
                    .filter(|piece| piece.len() >= 2)
                    .map(|piece| {
                        if piece.windows(2).all(|w| w[0].0 <= w[1].0) {
                            decimate(piece, buckets)
                        } else {
                            piece
                        }
                    })
                    .collect()
            } else {
                Vec::new()
            };
            let markers = if has_markers(s.style) {
                mapped
                    .into_iter()
                    .filter(|p| p.0.is_finite() && p.1.is_finite() && bounds.contains(*p))
                    .collect()
            } else {
                Vec::new()
            };
            Prepared {
                series: s,
                lines,
                markers,
            }
        })
        .collect();

    // Pixels covered by data, for placing the legend.
    let mut covered: Vec<(i32, i32)> = Vec::new();

    // Lines first, then error bars, then markers on top.
    for p in &prepared {
        let style = p.series.color.stroke_width(2);
        for piece in &p.lines {
            let pixels: Vec<(i32, i32)> = piece.iter().map(&to_pixel).collect();
            sample_pixels(&pixels, &mut covered);
            // Fewer, longer segments rasterise more smoothly than many pixel-sized ones.
            let keep = simplify(&pixels, 0.75);
            let piece: Vec<(f64, f64)> = keep.iter().map(|&i| piece[i]).collect();
            if p.series.style == LineStyle::Dashed {
                chart.draw_series(DashedLineSeries::new(piece.iter().copied(), 8, 5, style))?;
            } else {
                chart.draw_series(LineSeries::new(piece.iter().copied(), style))?;
            }
        }
    }

    let bar_colour = panel
        .series
        .iter()
        .find(|s| s.style == LineStyle::Markers)
        .or(panel.series.first())
        .map_or(BLACK, |s| s.color);
    let bar_style = bar_colour.stroke_width(1);
    let mut bars = Vec::new();
    for &(x, low, high) in &panel.error_bars {
        let x = xa.to_axis(x);
        let (low, high) = (low.min(high), low.max(high));
        let high = ya.to_axis(high);
        // On a log axis a non-positive lower end reaches the bottom of the plot.
        let low = if ya.log && low <= 0.0 {
            ya.lo
        } else {
            ya.to_axis(low)
        };
        if !(xa.contains(x) && low.is_finite() && high.is_finite()) {
            continue;
        }
        if high < ya.lo || low > ya.hi {
            continue;
        }
        bars.push((
            x,
            low.max(ya.lo),
            high.min(ya.hi),
            low >= ya.lo,
            high <= ya.hi,
        ));
    }
    let cap = if bars.len() > 60 { 2 } else { 4 };
    for &(x, low, high, low_cap, high_cap) in &bars {
        sample_pixels(&[to_pixel(&(x, low)), to_pixel(&(x, high))], &mut covered);
        chart.draw_series(std::iter::once(PathElement::new(
            vec![(x, low), (x, high)],
            bar_style,
        )))?;
        for (y, show) in [(low, low_cap), (high, high_cap)] {
            if show {
                chart.draw_series(std::iter::once(
                    EmptyElement::at((x, y))
                        + PathElement::new(vec![(-cap, 0), (cap, 0)], bar_style),
                ))?;
            }
        }
    }

    for p in &prepared {
        if p.markers.is_empty() {
            continue;
        }
        let radius = marker_radius(p.series.style, p.markers.len());
        let colour = p.series.color;
        for m in &p.markers {
            covered.push(to_pixel(m));
        }
        chart.draw_series(
            p.markers
                .iter()
                .map(|&m| Circle::new(m, radius, colour.filled())),
        )?;
    }

    let plot = chart.plotting_area().strip_coord_spec();
    let no_data = prepared
        .iter()
        .all(|p| p.lines.is_empty() && p.markers.is_empty())
        && bars.is_empty();
    if no_data {
        let style = font(AXIS_DESC_SIZE)
            .color(&NO_DATA_COLOUR)
            .pos(Pos::new(HPos::Center, VPos::Center));
        plot.draw_text("no data", &style, (plot_w as i32 / 2, plot_h as i32 / 2))?;
    }

    let note = panel
        .note
        .as_deref()
        .map(|n| n.replace(['\n', '\r'], " "))
        .filter(|n| !n.trim().is_empty());
    if let Some(note) = &note {
        let style = font(NOTE_SIZE).color(&NOTE_COLOUR);
        let (tw, th) = plot.estimate_text_size(note, &style)?;
        let (x, y) = (8, 7);
        plot.draw(&Rectangle::new(
            [(x - 4, y - 3), (x + tw as i32 + 4, y + th as i32 + 3)],
            WHITE.mix(0.85).filled(),
        ))?;
        plot.draw_text(note, &style, (x, y))?;
    }

    let entries: Vec<&Series> = panel
        .series
        .iter()
        .filter(|s| !s.label.trim().is_empty())
        .collect();
    draw_legend(&plot, &entries, &covered, note.is_some())
}

fn marker_radius(style: LineStyle, count: usize) -> u32 {
    match (style, count) {
        (LineStyle::Markers, 0..=300) => 5,
        (_, 0..=300) => 4,
        (_, 301..=3000) => 3,
        _ => 2,
    }
}

/// The legend sample of a series, centred vertically on `y`, starting at `x`.
fn draw_glyph<DB: DrawingBackend>(
    plot: &DrawingArea<DB, Shift>,
    (x, y): (i32, i32),
    series: &Series,
) -> DrawResult<DB> {
    let style = series.color.stroke_width(2);
    match series.style {
        LineStyle::Solid | LineStyle::SolidWithMarkers => {
            plot.draw(&solid_legend((x, y), style))?
        }
        LineStyle::Dashed => plot.draw(&dashed_legend((x, y), style))?,
        LineStyle::Markers => {}
    }
    if has_markers(series.style) {
        let r = if series.style == LineStyle::Markers {
            4
        } else {
            3
        };
        plot.draw(&Circle::new((x + GLYPH / 2, y), r, series.color.filled()))?;
    }
    Ok(())
}

/// Draws the legend box in the plot-area corner that hides the fewest `covered` pixels
/// (preferring upper right, upper left, lower right, lower left on ties; upper left is left to
/// the note when there is one). Many entries use a smaller font and, if needed, more columns.
fn draw_legend<DB: DrawingBackend>(
    plot: &DrawingArea<DB, Shift>,
    entries: &[&Series],
    covered: &[(i32, i32)],
    has_note: bool,
) -> DrawResult<DB> {
    if entries.is_empty() {
        return Ok(());
    }
    let n = entries.len();
    let size = match n {
        0..=5 => 14,
        6..=10 => 13,
        _ => 12,
    };
    let text = font(size).pos(Pos::new(HPos::Left, VPos::Center));
    let mut widths = Vec::with_capacity(n);
    for s in entries {
        widths.push(plot.estimate_text_size(&s.label, &text)?.0 as i32);
    }
    let (pw, ph) = plot.dim_in_pixel();
    let (pw, ph) = (pw as i32, ph as i32);
    let (pad, gap, col_gap, margin) = (7, 6, 14, 8);
    let row = size as i32 + 6;
    let max_rows = ((ph - 2 * margin - 2 * pad) / row).max(1) as usize;
    let cols = n.div_ceil(max_rows);
    let rows = n.div_ceil(cols);
    let col_w: Vec<i32> = (0..cols)
        .map(|c| {
            let widest = widths.iter().skip(c * rows).take(rows).max().copied();
            GLYPH + gap + widest.unwrap_or(0)
        })
        .collect();
    let box_w = 2 * pad + col_w.iter().sum::<i32>() + col_gap * (cols as i32 - 1);
    let box_h = 2 * pad + rows as i32 * row;

    let right = (pw - margin - box_w).max(0);
    let bottom = (ph - margin - box_h).max(0);
    let mut corners = vec![(right, margin)];
    if !has_note {
        corners.push((margin, margin));
    }
    corners.extend([(right, bottom), (margin, bottom)]);
    let hidden = |&(x, y): &(i32, i32)| {
        covered
            .iter()
            .filter(|&&(px, py)| {
                px >= x - 3 && px <= x + box_w + 3 && py >= y - 3 && py <= y + box_h + 3
            })
            .count()
    };
    let mut best = corners[0];
    let mut best_hidden = hidden(&best);
    for c in &corners[1..] {
        let h = hidden(c);
        if h < best_hidden {
            best = *c;
            best_hidden = h;
        }
    }
    let (x0, y0) = best;

    plot.draw(&Rectangle::new(
        [(x0, y0), (x0 + box_w, y0 + box_h)],
        WHITE.mix(0.9).filled(),
    ))?;
    plot.draw(&Rectangle::new(
        [(x0, y0), (x0 + box_w, y0 + box_h)],
        LEGEND_BORDER.stroke_width(1),
    ))?;
    let mut cx = x0 + pad;
    for (c, &w) in col_w.iter().enumerate() {
        for r in 0..rows {
            let Some(series) = entries.get(c * rows + r) else {
                break;
            };
            let y = y0 + pad + r as i32 * row + row / 2;
            draw_glyph(plot, (cx, y), series)?;
            plot.draw_text(&series.label, &text, (cx + GLYPH + gap, y))?;
        }
        cx += w + col_gap;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::PathBuf;

    const PNG_SIGNATURE: [u8; 8] = [0x89, b'P', b'N', b'G', b'\r', b'\n', 0x1a, b'\n'];

    /// Width and height from the IHDR chunk, after checking the signature.
    fn png_size(path: &Path) -> (u32, u32) {
        let bytes = fs::read(path).unwrap();
        assert!(bytes.len() > 24, "{} is too short", path.display());
        assert_eq!(bytes[..8], PNG_SIGNATURE, "{} is not a PNG", path.display());
        assert_eq!(&bytes[12..16], b"IHDR");
        let be = |b: &[u8]| u32::from_be_bytes([b[0], b[1], b[2], b[3]]);
        (be(&bytes[16..20]), be(&bytes[20..24]))
    }

    fn assert_no_temporaries(dir: &Path) {
        let leftovers: Vec<_> = fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| n.contains(".tmp") || n.starts_with('.'))
            .collect();
        assert!(leftovers.is_empty(), "temporary files left: {leftovers:?}");
    }

    /// Renders `chart` into `dir`/`name`.png and .svg and checks both.
    fn render_and_check(chart: &Chart, dir: &Path, name: &str, legend_text: &str) -> PathBuf {
        let png = dir.join(format!("{name}.png"));
        let svg = dir.join(format!("{name}.svg"));
        render(chart, &png, &svg).unwrap();
        assert_eq!(png_size(&png), (chart.width, chart.height));
        assert!(fs::metadata(&png).unwrap().len() > 5_000);
        let text = fs::read_to_string(&svg).unwrap();
        let head = text.trim_start();
        assert!(
            head.starts_with("<svg") || head.starts_with("<?xml"),
            "{head:.80}"
        );
        assert!(text.trim_end().ends_with("</svg>"));
        assert!(
            text.contains(legend_text),
            "legend text {legend_text:?} missing"
        );
        assert_no_temporaries(dir);
        png
    }

    /// A parameter sweep: 15 curves on a log x axis, plus a dashed reference line.
    fn sweep_chart() -> Chart {
        let n = 15;
        let mut series: Vec<Series> = (0..n)
            .map(|i| {
                let a = 0.2 + 0.15 * i as f64;
                Series {
                    label: format!("U = {}", num(a)),
                    points: (0..400)
                        .map(|k| {
                            let t = 10f64.powf(-3.0 + 5.0 * k as f64 / 399.0);
                            (t, 1.0 - 0.6 * (1.0 - (-a * t).exp()))
                        })
                        .collect(),
                    color: palette(i, n),
                    style: LineStyle::Solid,
                }
            })
            .collect();
        series.push(Series {
            label: "h_inf".to_string(),
            points: vec![(1e-3, 0.4), (100.0, 0.4)],
            color: RGBColor(90, 90, 90),
            style: LineStyle::Dashed,
        });
        Chart {
            title: "Interface height for 15 attraction strengths".to_string(),
            panels: vec![Panel {
                title: String::new(),
                x_label: "t / t_s".to_string(),
                y_label: "h / H".to_string(),
                series,
                log_x: true,
                note: Some("phi0 = 0.1, N = 400".to_string()),
                ..Default::default()
            }],
            width: 900,
            height: 600,
        }
    }

    /// Two panels: measured points with error bars and a fit (linear axes), and a log-y
    /// convergence plot with NaN holes and a clipped explicit range.
    fn two_panel_chart() -> Chart {
        let xs: Vec<f64> = (0..12).map(|i| 0.05 + 0.08 * i as f64).collect();
        let measured: Vec<(f64, f64)> = xs
            .iter()
            .map(|&x| (x, 2.0 * x + 0.3 + 0.05 * (7.0 * x).sin()))
            .collect();
        let bars = measured
            .iter()
            .map(|&(x, y)| (x, y - 0.08 - 0.1 * x, y + 0.08 + 0.1 * x))
            .collect();
        let fit = Series {
            label: "fit: y = 2x + 0.3".to_string(),
            points: vec![(0.0, 0.3), (1.0, 2.3)],
            color: palette(1, 3),
            style: LineStyle::Solid,
        };
        let left = Panel {
            title: "Delay time against phi0".to_string(),
            x_label: "phi0".to_string(),
            y_label: "T_d / t_s".to_string(),
            series: vec![
                Series {
                    label: "measured".to_string(),
                    points: measured,
                    color: palette(0, 3),
                    style: LineStyle::Markers,
                },
                fit,
            ],
            error_bars: bars,
            note: Some("bars: spread over 5 seeds".to_string()),
            ..Default::default()
        };
        let cells = [16.0, 32.0, 64.0, 128.0, 256.0, 512.0, 1024.0];
        let err = |p: f64, c: f64| 3.0 * c.powf(-p);
        let right = Panel {
            title: "Convergence".to_string(),
            x_label: "cells N".to_string(),
            y_label: "max |error|".to_string(),
            series: vec![
                Series {
                    label: "explicit".to_string(),
                    points: cells.iter().map(|&c| (c, err(1.0, c))).collect(),
                    color: palette(0, 3),
                    style: LineStyle::SolidWithMarkers,
                },
                Series {
                    label: "IDA (NaN at N = 128)".to_string(),
                    points: cells
                        .iter()
                        .map(|&c| (c, if c == 128.0 { f64::NAN } else { err(2.0, c) }))
                        .collect(),
                    color: palette(2, 3),
                    style: LineStyle::SolidWithMarkers,
                },
                Series {
                    label: "order 1".to_string(),
                    points: vec![(10.0, 0.5), (2000.0, 0.0025), (3000.0, 0.0)],
                    color: RGBColor(120, 120, 120),
                    style: LineStyle::Dashed,
                },
                Series {
                    label: String::new(),
                    points: vec![(100.0, -1.0), (200.0, 1e-3)],
                    color: BLACK,
                    style: LineStyle::Solid,
                },
            ],
            log_x: true,
            log_y: true,
            x_range: Some((10.0, 2000.0)),
            ..Default::default()
        };
        Chart {
            title: "Two panels".to_string(),
            panels: vec![left, right],
            width: 1400,
            height: 600,
        }
    }

    #[test]
    fn one_panel_log_x_chart_is_written() {
        let dir = tempfile::tempdir().unwrap();
        let chart = sweep_chart();
        render_and_check(&chart, dir.path(), "sweep", "U = 2.3");
        assert!(fs::read_to_string(dir.path().join("sweep.svg"))
            .unwrap()
            .contains("h_inf"));
        // A second render replaces the first.
        render_and_check(&chart, dir.path(), "sweep", "U = 0.2");
        assert_eq!(fs::read_dir(dir.path()).unwrap().count(), 2);
    }

    #[test]
    fn two_panel_chart_with_error_bars_is_written() {
        let dir = tempfile::tempdir().unwrap();
        let chart = two_panel_chart();
        render_and_check(&chart, dir.path(), "two", "measured");
        let svg = fs::read_to_string(dir.path().join("two.svg")).unwrap();
        assert!(svg.contains("IDA (NaN at N = 128)"));
        assert!(svg.contains("bars: spread over 5 seeds"));
    }

    fn nasty() -> Vec<(f64, f64)> {
        vec![
            (f64::NAN, 1.0),
            (1.0, f64::INFINITY),
            (f64::NEG_INFINITY, f64::NAN),
            (2.0, 2.0),
            (3.0, f64::NAN),
            (1e300, -1e300),
            (-1e300, 1e300),
        ]
    }

    /// Non-finite points, huge values, a zero-width explicit range, a NaN range end, an
    /// all-NaN panel and a note with a line break.
    fn degenerate_chart() -> Chart {
        let series = |style| Series {
            label: "nasty".to_string(),
            points: nasty(),
            color: palette(3, 4),
            style,
        };
        let panels = vec![
            Panel {
                series: vec![series(LineStyle::Solid), series(LineStyle::Markers)],
                error_bars: vec![
                    (f64::NAN, 0.0, 1.0),
                    (2.0, f64::INFINITY, 1.0),
                    (2.0, 3.0, 1.0),
                ],
                x_range: Some((f64::NAN, 1.0)),
                y_range: Some((5.0, 5.0)),
                log_y: true,
                ..Default::default()
            },
            Panel {
                title: "all NaN".to_string(),
                series: vec![Series {
                    label: "nothing".to_string(),
                    points: vec![(f64::NAN, f64::NAN); 3],
                    color: BLACK,
                    style: LineStyle::SolidWithMarkers,
                }],
                log_x: true,
                note: Some("a\nnote".to_string()),
                ..Default::default()
            },
        ];
        Chart {
            title: "degenerate".to_string(),
            panels,
            width: 1400,
            height: 600,
        }
    }

    #[test]
    fn non_finite_and_degenerate_data_do_not_panic() {
        let dir = tempfile::tempdir().unwrap();
        let chart = degenerate_chart();
        let series = |style| Series {
            label: "nasty".to_string(),
            points: nasty(),
            color: palette(3, 4),
            style,
        };
        render_and_check(&chart, dir.path(), "nan", "nothing");
        // A single point, an empty panel, no panels at all, a tiny canvas.
        let single = Chart {
            panels: vec![Panel {
                series: vec![series(LineStyle::SolidWithMarkers)],
                error_bars: vec![(2.0, 2.0, 2.0)],
                ..Default::default()
            }],
            ..Default::default()
        };
        render_and_check(&single, dir.path(), "single", "nasty");
        for (i, chart) in [
            Chart {
                panels: vec![Panel::default()],
                ..Default::default()
            },
            Chart::default(),
            Chart {
                panels: vec![Panel::default(), Panel::default()],
                width: 40,
                height: 30,
                ..Default::default()
            },
        ]
        .iter()
        .enumerate()
        {
            let png = dir.path().join(format!("empty{i}.png"));
            let svg = dir.path().join(format!("empty{i}.svg"));
            render(chart, &png, &svg).unwrap();
            assert_eq!(png_size(&png), (chart.width, chart.height));
        }
        assert_no_temporaries(dir.path());
    }

    #[test]
    fn a_failed_write_names_the_file_and_leaves_nothing_behind() {
        let dir = tempfile::tempdir().unwrap();
        let png = dir.path().join("missing").join("c.png");
        let svg = dir.path().join("c.svg");
        let err = render(&sweep_chart(), &png, &svg).unwrap_err();
        assert!(err.to_string().contains("c.png"), "{err}");
        assert_eq!(fs::read_dir(dir.path()).unwrap().count(), 0);
        // An impossible size is refused before anything is written.
        let chart = Chart {
            width: 0,
            ..sweep_chart()
        };
        assert!(render(&chart, &dir.path().join("z.png"), &svg).is_err());
        assert_eq!(fs::read_dir(dir.path()).unwrap().count(), 0);
    }

    #[test]
    fn ranges_default_to_padded_data_and_respect_log_axes() {
        let a = Axis::new([0.0, 10.0, f64::NAN], None, false, 6);
        assert!((a.lo + 0.5).abs() < 1e-12 && (a.hi - 10.5).abs() < 1e-12);
        let a = Axis::new([-1.0, 0.0, 1.0, 100.0], None, true, 6);
        assert!((a.lo + 0.1).abs() < 1e-12 && (a.hi - 2.1).abs() < 1e-12);
        let a = Axis::new([1.0], Some((5.0, 2.0)), false, 6);
        assert_eq!((a.lo, a.hi), (2.0, 5.0));
        let a = Axis::new([3.0, 3.0], None, false, 6);
        assert!(a.lo < 3.0 && a.hi > 3.0);
        let a = Axis::new([f64::NAN], Some((-1.0, 1.0)), true, 6);
        assert_eq!((a.lo, a.hi), (0.0, 1.0));
    }

    #[test]
    fn ticks_are_round_and_labels_short() {
        let t = linear_ticks(-0.05, 1.05, 6);
        assert_eq!(t.major, vec![0.0, 0.2, 0.4, 0.6000000000000001, 0.8, 1.0]);
        let a = Axis::new([0.0, 1.0], None, false, 6);
        let labels: Vec<String> = a.ticks(6).major.iter().map(|&t| a.label(t)).collect();
        assert_eq!(labels, ["0", "0.2", "0.4", "0.6", "0.8", "1.0"]);
        let a = Axis::new([0.0, 2.5e-5], None, false, 6);
        let labels: Vec<String> = a.ticks(6).major.iter().map(|&t| a.label(t)).collect();
        assert_eq!(labels, ["0", "5e-6", "1e-5", "1.5e-5", "2e-5", "2.5e-5"]);
        let a = Axis::new([1e-3, 1e2], None, true, 8);
        let labels: Vec<String> = a.ticks(8).major.iter().map(|&t| a.label(t)).collect();
        assert_eq!(labels, ["0.001", "0.01", "0.1", "1", "10", "100"]);
        assert_eq!(compact(1e-4), "1e-4");
        assert_eq!(compact(2e4), "2e4");
        assert_eq!(compact(0.005), "0.005");
        assert!(a.ticks(8).minor.len() > 30);
        let a = Axis::new([1e-9, 1e9], None, true, 5);
        let major = a.ticks(5).major;
        assert_eq!(major, [-5.0, 0.0, 5.0]);
        let a = Axis::new([1.0, 1e300], None, true, 8);
        assert_eq!(
            a.ticks(8).major,
            [0.0, 50.0, 100.0, 150.0, 200.0, 250.0, 300.0]
        );
        let a = Axis::new([], None, true, 8);
        let labels: Vec<String> = a.ticks(8).major.iter().map(|&t| a.label(t)).collect();
        assert_eq!(labels, ["1", "2", "5", "10"]);
        assert_eq!(a.label(-8.0), "1e-8");
        let a = Axis::new([2.0, 30.0], None, true, 8);
        let labels: Vec<String> = a.ticks(8).major.iter().map(|&t| a.label(t)).collect();
        assert_eq!(labels, ["2", "5", "10", "20"]);
        let a = Axis::new([1.0, 1.2], None, true, 6);
        assert!(a.ticks(6).major.len() >= 2);
    }

    #[test]
    fn clipping_keeps_the_inside_pieces() {
        let b = Bounds {
            x0: 0.0,
            x1: 1.0,
            y0: 0.0,
            y1: 1.0,
        };
        let pieces = clip_polyline(&[(-1.0, 0.5), (0.5, 0.5), (2.0, 0.5), (0.5, 0.2)], &b);
        assert_eq!(pieces.len(), 2);
        assert_eq!(pieces[0], vec![(0.0, 0.5), (0.5, 0.5), (1.0, 0.5)]);
        assert_eq!(pieces[1].len(), 2);
        assert_eq!(pieces[1][0].0, 1.0);
        assert!((pieces[1][0].1 - 0.3).abs() < 1e-12);
        assert_eq!(pieces[1][1], (0.5, 0.2));
        assert!(clip_polyline(&[(2.0, 2.0), (3.0, 3.0)], &b).is_empty());
    }

    #[test]
    fn palette_colours_are_distinct() {
        for n in [1, 2, 5, 10, 11, 15, 30] {
            let colours: Vec<RGBColor> = (0..n).map(|i| palette(i, n)).collect();
            for i in 0..n {
                for j in 0..i {
                    assert_ne!(colours[i], colours[j], "n = {n}: {i} and {j}");
                }
            }
        }
        assert_eq!(palette(12, 10), palette(2, 10));
        assert_eq!(palette(0, 0), palette(0, 1));
    }

    /// Writes sample charts to `target/chart-samples` for inspection:
    /// `cargo test --lib io::chart -- --ignored`.
    #[test]
    #[ignore]
    fn sample_charts() {
        let out = Path::new(env!("CARGO_MANIFEST_DIR")).join("target/chart-samples");
        fs::create_dir_all(&out).unwrap();
        let write = |chart: &Chart, name: &str| {
            render(
                chart,
                &out.join(format!("{name}.png")),
                &out.join(format!("{name}.svg")),
            )
            .unwrap();
        };
        write(&sweep_chart(), "sweep");
        write(&two_panel_chart(), "two_panels");
        let mut few = sweep_chart();
        few.panels[0].series.drain(3..15);
        few.panels[0].log_x = false;
        few.panels[0].x_range = Some((0.0, 20.0));
        for (i, s) in few.panels[0].series.iter_mut().take(3).enumerate() {
            s.color = palette(i, 3);
        }
        write(&few, "few_linear");
        write(&degenerate_chart(), "degenerate");
        let mut many = two_panel_chart();
        many.panels[0] = sweep_chart().panels.remove(0);
        many.panels[0].title = "15 series in a half-width panel".to_string();
        write(&many, "two_panels_many");
    }
}
