//! The one plotting stack: a [`Chart`] of [`Panel`]s of [`Series`], drawn by plotters into a PNG
//! and an SVG, both written atomically. Every plot of the program goes through [`render`].
//!
//! Text is DejaVu Sans (embedded by `dejavu`, registered with plotters' `ab_glyph` backend), so
//! plots look the same on a machine without fonts; SVG text stays searchable text. Axes are
//! linear or logarithmic (plotters' `log_scale()`), colours come from plotters' viridis map, and
//! the legend is plotters' own, in whichever corner ([`SeriesLabelPosition`]) hides the least
//! data. Non-finite points, and non-positive ones on a log axis, are skipped and break a line.
//! Lines are clipped to the plot area here (Liang-Barsky), the one thing plotters lacks, so
//! ranges narrower than the data are fine.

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
    /// A colour bar beside the axes: the key of series coloured by [`ramp`] along a value
    /// (instead of one legend entry per series).
    pub colorbar: Option<ColorBar>,
}

/// The key of a colour scale: [`ramp`]`(0)` at `range.0` to [`ramp`]`(1)` at `range.1`.
#[derive(Clone, Debug, PartialEq)]
pub struct ColorBar {
    /// What the colour shows (e.g. "t / tₛ").
    pub label: String,
    /// The values at the light and the dark end.
    pub range: (f64, f64),
}

impl ColorBar {
    /// The colour of `value` on this bar ([`ramp`] of its position in `range`, clamped).
    pub fn color(&self, value: f64) -> RGBColor {
        let (a, b) = self.range;
        ramp(if b > a { (value - a) / (b - a) } else { 1.0 })
    }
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

/// The size and resolution of every figure (`--figure-size`, `--dpi`), set once per process
/// by the command line ([`set_figure_options`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FigureOptions {
    /// Width and height \[inches\]; `None`: each chart's own size ([`Chart::width`] and
    /// [`Chart::height`] at [`BASE_DPI`]).
    pub size_in: Option<(f64, f64)>,
    /// Dots per inch of the PNG. Text, lines and margins scale with it, so a figure keeps its
    /// look at any resolution (the SVG has the same pixel size).
    pub dpi: f64,
}

/// The resolution at which a [`Chart`]'s own width and height are pixels, and its fonts
/// [`TICK_SIZE`] etc. are logical pixels.
pub const BASE_DPI: f64 = 100.0;

impl FigureOptions {
    /// Each chart's own size at [`BASE_DPI`].
    pub const DEFAULT: FigureOptions = FigureOptions {
        size_in: None,
        dpi: BASE_DPI,
    };

    /// Checks the options: 10 <= dpi <= 1200, each side 0.5 to 100 inches, and a given size at
    /// most `MAX_SIDE` px a side (a chart's own size times dpi is checked when it is drawn).
    pub fn check(&self) -> Result<(), String> {
        if !(self.dpi.is_finite() && (10.0..=1200.0).contains(&self.dpi)) {
            return Err(format!(
                "invalid `dpi` = {}: must be 10 <= dpi <= 1200",
                self.dpi
            ));
        }
        let Some((w, h)) = self.size_in else {
            return Ok(());
        };
        if !([w, h].iter().all(|x| (0.5..=100.0).contains(x))) {
            return Err(format!(
                "invalid `figure-size` = {w}x{h}: each side must be 0.5 to 100 inches"
            ));
        }
        let side = w.max(h) * self.dpi;
        if side > MAX_SIDE as f64 {
            return Err(format!(
                "invalid `figure-size` = {w}x{h} at {} dpi: {side:.0} px, more than {MAX_SIDE} \
                 px a side",
                self.dpi
            ));
        }
        Ok(())
    }

    /// The pixel size of `chart` and the factor its logical pixels (fonts, lines, margins)
    /// are drawn at: dpi / [`BASE_DPI`], so text keeps its size in points, times
    /// [`FigureOptions::shrink`] for a figure smaller than the chart's own.
    pub fn pixels(&self, chart: &Chart) -> (u32, u32, f64) {
        let k = self.dpi / BASE_DPI;
        match self.size_in {
            None => {
                let (w, h) = (f64::from(chart.width) * k, f64::from(chart.height) * k);
                (w.round() as u32, h.round() as u32, k)
            }
            Some((w, h)) => {
                let own = (f64::from(chart.width), f64::from(chart.height));
                let shrink = Self::shrink((w, h), (own.0 / BASE_DPI, own.1 / BASE_DPI));
                let (w, h) = (w * self.dpi, h * self.dpi);
                (w.round() as u32, h.round() as u32, k * shrink)
            }
        }
    }

    /// How much smaller than its points the text of a figure of `size` is drawn, for a chart
    /// laid out for `own` \[inches\]: 1 at or above its own size, else the cube root of the
    /// smaller ratio of the sides (0.72 for 3.4 x 2.6 in against 9 x 6 in: ticks of 7 pt
    /// instead of 10), so that titles and labels still fit a column-wide figure.
    pub fn shrink(size: (f64, f64), own: (f64, f64)) -> f64 {
        (size.0 / own.0).min(size.1 / own.1).min(1.0).cbrt()
    }
}

impl Default for FigureOptions {
    fn default() -> Self {
        Self::DEFAULT
    }
}

static FIGURE_OPTIONS: std::sync::RwLock<FigureOptions> =
    std::sync::RwLock::new(FigureOptions::DEFAULT);

/// Sets the size and resolution of every figure drawn from now on by [`render`].
pub fn set_figure_options(options: FigureOptions) {
    if let Ok(mut o) = FIGURE_OPTIONS.write() {
        *o = options;
    }
}

/// The options [`render`] draws with.
pub fn figure_options() -> FigureOptions {
    FIGURE_OPTIONS.read().map_or(FigureOptions::DEFAULT, |o| *o)
}

/// `--figure-size`: "WxH" in inches (e.g. "3.4x2.6"; `X` and `*` also separate).
pub fn parse_figure_size(s: &str) -> Result<(f64, f64), String> {
    let bad = || format!("'{s}' is not WIDTHxHEIGHT in inches, e.g. 6x4 or 3.4x2.6");
    let (w, h) = s.trim().split_once(['x', 'X', '*']).ok_or_else(bad)?;
    let (w, h): (f64, f64) = (
        w.trim().parse().map_err(|_| bad())?,
        h.trim().parse().map_err(|_| bad())?,
    );
    if !([w, h]
        .iter()
        .all(|x| x.is_finite() && (0.5..=100.0).contains(x)))
    {
        return Err(format!("{w}x{h}: each side must be 0.5 to 100 inches"));
    }
    Ok((w, h))
}

/// Font family every text style uses (registered from the embedded DejaVu Sans).
pub const FONT_FAMILY: &str = "DejaVu Sans";
/// Largest accepted image side in pixels.
const MAX_SIDE: u32 = 16_384;
// Text sizes as plotters takes them, in logical pixels at [`BASE_DPI`] (plotters draws a size
// of 17 as 13.7 px, 10 pt), large enough to read when the default 9 x 6 in figure is set at a
// column's width (the smallest was 14: 11.3 px).
const TITLE_SIZE: u32 = 23;
const PANEL_TITLE_SIZE: u32 = 21;
const AXIS_DESC_SIZE: u32 = 20;
/// Tick-label text size [logical px].
pub const TICK_SIZE: u32 = 17;
const LEGEND_SIZE: u32 = 17;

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

/// Logical pixels `n` at scale `k`, at least 1.
fn px(n: f64, k: f64) -> u32 {
    (n * k).round().max(1.0) as u32
}

fn font(size: u32, k: f64) -> TextStyle<'static> {
    font_f(f64::from(size), k)
}

fn font_f(size: f64, k: f64) -> TextStyle<'static> {
    (FONT_FAMILY, size * k).into_font().color(&BLACK)
}

/// Renders `chart` into `png` and the SVG beside it at the process's [`figure_options`]. Both
/// are written atomically, and neither is touched unless both drawings succeed.
pub fn render(chart: &Chart, png: &Path) -> Result<(), PlotError> {
    render_with(chart, png, &figure_options())
}

/// [`render`] at the given size and resolution.
pub fn render_with(chart: &Chart, png: &Path, options: &FigureOptions) -> Result<(), PlotError> {
    let svg = &png.with_extension("svg");
    let fail = |path: &Path| {
        let path = path.to_path_buf();
        move |e: &dyn std::fmt::Display| PlotError {
            path,
            detail: e.to_string(),
        }
    };
    let (w, h, k) = options.pixels(chart);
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
        let drawn = draw_chart(&root, chart, k).and_then(|()| root.present());
        drawn.map_err(|e| fail(svg)(&e))?;
    }
    // The encoder picks the format from the extension: `.NAME.PID.tmp.png`.
    let tmp = PathBuf::from(format!("{}.png", temporary_sibling(png).display()));
    let drawn = {
        let root = BitMapBackend::new(&tmp, (w, h)).into_drawing_area();
        draw_chart(&root, chart, k).and_then(|()| root.present())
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
    if log && hi > lo {
        // A log axis reaches out to the decade just beyond the data when that is less than a
        // factor 2.5 away, so that the decades bracketing the data are labelled (data close to
        // a decade get the usual padding instead, off the frame).
        let reach = 2.5f64.log10();
        let (down, up) = (lo - lo.floor(), hi.ceil() - hi);
        let lo = if down > 0.2 * pad && down <= reach {
            lo.floor()
        } else {
            lo - pad
        };
        let hi = if up > 0.2 * pad && up <= reach {
            hi.ceil()
        } else {
            hi + pad
        };
        return (lo, hi);
    }
    (lo - pad, hi + pad)
}

/// Most decades a log axis labels one by one; beyond, every k-th decade.
const MAX_DECADE_TICKS: i32 = 24;

/// Tick values on a log axis over 10^lo..10^hi: every decade inside the span (every k-th past
/// `MAX_DECADE_TICKS`), with 2 and 5 between them while there are at most 10 ticks in all;
/// a span holding fewer than two decades gets 1, 2, 5 (or 1..9) per decade, else 5 evenly
/// spaced values.
pub fn log_ticks(lo: f64, hi: f64) -> Vec<f64> {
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
    let whole = with(&[1.0], 1);
    let finer = || with(&[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0], 1);
    let even = |k: i32| 10f64.powf(lo + (hi - lo) * k as f64 / 4.0);
    match (whole.len() as i32, fine.len()) {
        (2.., 0..=10) => fine,
        (2..=MAX_DECADE_TICKS, _) => whole,
        (n @ 2.., _) => with(&[1.0], (n + MAX_DECADE_TICKS - 1) / MAX_DECADE_TICKS),
        (_, 3..) => fine,
        _ if finer().len() >= 2 => finer(),
        _ => (0..5).map(even).collect(),
    }
}

/// A tick label on a log axis: a power of ten as 10⁻⁴, anything else as [`num`].
pub fn log_label(v: f64) -> String {
    let e = v.log10().round();
    if v > 0.0 && (v / 10f64.powf(e) - 1.0).abs() < 1e-9 && e.abs() <= 400.0 {
        let sup = |c: char| match c {
            '-' => '\u{207b}',
            '0' => '\u{2070}',
            '1' => '\u{b9}',
            '2' => '\u{b2}',
            '3' => '\u{b3}',
            d => char::from_u32(0x2070 + d.to_digit(10).unwrap_or(0)).unwrap_or(d),
        };
        match e as i32 {
            0 => "1".into(),
            1 => "10".into(),
            n => format!("10{}", n.to_string().chars().map(sup).collect::<String>()),
        }
    } else {
        num(v)
    }
}

// ---------------------------------------------------------------------------------------------
// Drawing

fn draw_chart<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    chart: &Chart,
    k: f64,
) -> DrawResult<DB> {
    root.fill(&WHITE)?;
    let body = if chart.title.trim().is_empty() {
        root.clone()
    } else {
        // A title wider than the image is set smaller until it fits (a narrow --figure-size).
        let room = f64::from(root.dim_in_pixel().0) * 0.96;
        let mut size = f64::from(TITLE_SIZE);
        while size > 8.0 {
            let (w, _) = root.estimate_text_size(&chart.title, &font_f(size, k))?;
            if f64::from(w) <= room {
                break;
            }
            size *= 0.92;
        }
        root.margin(px(6.0, k), 0, 0, 0)
            .titled(&chart.title, font_f(size, k))?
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
            draw_panel(area, panel, k)?;
        }
    }
    Ok(())
}

fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    panel: &Panel,
    k: f64,
) -> DrawResult<DB> {
    let area = &match &panel.colorbar {
        Some(bar) => {
            let width = area.dim_in_pixel().0 as i32;
            let (main, key) = area.split_horizontally(width - px(132.0, k) as i32);
            draw_colorbar(&key, bar, k)?;
            main
        }
        None => area.clone(),
    };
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
        (false, false) => draw_on(area, panel, b, xs.clone(), ys.clone(), k),
        (true, false) => draw_on(area, panel, b, x_log(), ys.clone(), k),
        (false, true) => draw_on(area, panel, b, xs.clone(), y_log(), k),
        (true, true) => draw_on(area, panel, b, x_log(), y_log(), k),
    }
}

/// The colour bar of a panel, in the strip `area` at its right: [`ColorBar::color`] from the
/// light end at the bottom to the dark end at the top, with ticks and the label on its right.
fn draw_colorbar<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    bar: &ColorBar,
    k: f64,
) -> DrawResult<DB> {
    let (a, b) = bar.range;
    let (lo, hi) = match (a.min(b), a.max(b)) {
        (lo, hi) if lo.is_finite() && hi > lo => (lo, hi),
        (lo, _) if lo.is_finite() => (lo, lo + 1.0),
        _ => (0.0, 1.0),
    };
    let mut chart = ChartBuilder::on(area)
        .margin(px(10.0, k))
        .margin_top(px(46.0, k))
        .margin_bottom(px(10.0, k) + TICK_SIZE * px(1.0, k) + px(16.0, k))
        .right_y_label_area_size(px(56.0, k) + px(f64::from(AXIS_DESC_SIZE) + 10.0, k))
        .build_cartesian_2d(0.0..1.0, lo..hi)?;
    let span = hi - lo;
    let tick = move |v: &f64| num(if v.abs() < 1e-9 * span { 0.0 } else { *v });
    chart
        .configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_labels(6)
        .label_style(font(TICK_SIZE, k))
        .axis_desc_style(font(AXIS_DESC_SIZE, k))
        .y_label_formatter(&tick)
        .y_desc(bar.label.as_str())
        .draw()?;
    let steps = 128;
    chart.draw_series((0..steps).map(|i| {
        let (y0, y1) = (
            lo + span * i as f64 / steps as f64,
            lo + span * (i + 1) as f64 / steps as f64,
        );
        let colour = bar.color(if a <= b {
            0.5 * (y0 + y1)
        } else {
            a + b - 0.5 * (y0 + y1)
        });
        Rectangle::new([(0.0, y0), (1.0, y1)], colour.filled())
    }))?;
    chart.draw_series(std::iter::once(Rectangle::new(
        [(0.0, lo), (1.0, hi)],
        RGBColor(120, 120, 120).stroke_width(1),
    )))?;
    Ok(())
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
    k: f64,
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
        .margin(px(10.0, k))
        .margin_right(px(24.0, k))
        .x_label_area_size(px(f64::from(TICK_SIZE + 16 + desc(&panel.x_label)), k))
        .y_label_area_size(px(f64::from(72 + desc(&panel.y_label)), k));
    if has(&panel.title) {
        builder.caption(&panel.title, font(PANEL_TITLE_SIZE, k));
    } else {
        builder.margin_top(px(16.0, k));
    }
    let mut chart = builder.build_cartesian_2d(x, y)?;
    let (lx, ly) = (panel.log_x, panel.log_y);
    let (w, h) = chart.plotting_area().dim_in_pixel();
    // A linear tick at round-off distance from zero reads 0 (not -2.22e-16).
    let tick = |span: f64, log: bool| {
        move |v: &f64| match log {
            true => log_label(*v),
            false => num(if v.abs() < 1e-9 * span { 0.0 } else { *v }),
        }
    };
    let (fx, fy) = (tick(b.x1 - b.x0, lx), tick(b.y1 - b.y0, ly));
    let (wl, hl) = (f64::from(w) / k, f64::from(h) / k);
    {
        let mut mesh = chart.configure_mesh();
        mesh.x_labels((wl as usize / 100).clamp(3, 12))
            .y_labels((hl as usize / 52).clamp(3, 12))
            .label_style(font(TICK_SIZE, k))
            .axis_desc_style(font(AXIS_DESC_SIZE, k))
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
        let style = s.color.stroke_width(px(2.0, k));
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
                    chart.draw_series(DashedLineSeries::new(pts, px(8.0, k), px(5.0, k), style))?;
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
        let radius = px(
            match (s.style, markers.len()) {
                (LineStyle::Markers, 0..=300) => 5.0,
                (_, 0..=300) => 4.0,
                (_, 301..=3000) => 3.0,
                _ => 2.0,
            },
            k,
        );
        let (c, fill) = (s.color, s.color.filled());
        let circles = markers
            .into_iter()
            .map(|m| Circle::new(value(m), radius, fill));
        let drawn = chart.draw_series(circles)?;
        if !has(&s.label) {
            continue;
        }
        let (len, half) = (px(24.0, k) as i32, px(12.0, k) as i32);
        let (dash, gap, dot) = (px(6.0, k), px(4.0, k), px(4.0, k));
        let line = move |(x, y): (i32, i32)| PathElement::new(vec![(x, y), (x + len, y)], style);
        let anno = drawn.label(s.label.as_str());
        match s.style {
            LineStyle::Solid => anno.legend(line),
            LineStyle::Dashed => anno.legend(move |(x, y)| {
                DashedPathElement::new(vec![(x, y), (x + len, y)], dash, gap, style)
            }),
            LineStyle::Markers => anno.legend(move |(x, y)| Circle::new((x + half, y), dot, fill)),
            LineStyle::SolidWithMarkers => anno.legend(move |(x, y)| {
                EmptyElement::at((x, y)) + line((0, 0)) + Circle::new((half, 0), dot, c.filled())
            }),
        };
    }

    let plot = chart.plotting_area().strip_coord_spec();
    if covered.is_empty() {
        let style = font(AXIS_DESC_SIZE, k)
            .color(&RGBColor(150, 150, 150))
            .pos(Pos::new(HPos::Center, VPos::Center));
        plot.draw_text("no data", &style, (w as i32 / 2, h as i32 / 2))?;
    }
    let note = panel.note.as_deref().map(|n| n.replace(['\n', '\r'], " "));
    let note = note.filter(|n| has(n));
    if let Some(note) = &note {
        let style = font(TICK_SIZE, k).color(&RGBColor(60, 60, 60));
        let (tw, th) = plot.estimate_text_size(note, &style)?;
        let p = |n: f64| px(n, k) as i32;
        let corner = [(p(4.0), p(4.0)), (tw as i32 + p(12.0), th as i32 + p(10.0))];
        plot.draw(&Rectangle::new(corner, WHITE.mix(0.85).filled()))?;
        plot.draw_text(note, &style, (p(8.0), p(7.0)))?;
    }

    // The legend goes into the corner that hides the fewest data samples (upper right, upper
    // left unless the note is there, lower right, lower left on ties).
    let all = panel.series.iter().map(|s| s.label.as_str());
    let labels: Vec<&str> = all.filter(|l| has(l)).collect();
    if labels.is_empty() {
        return Ok(());
    }
    let chars = labels.iter().map(|l| l.chars().count()).max().unwrap_or(0);
    // A legend wider than 3/4 of the plot (a narrow --figure-size) is set smaller to fit.
    let fit = (0.75 * w as f64 / ((chars as f64 * 9.0 + 64.0) * k)).clamp(0.5, 1.0);
    let box_w = (chars as f64 * 9.0 + 64.0) * k * fit / w.max(1) as f64;
    let box_h = (labels.len() as f64 * 22.0 + 24.0) * k * fit / h.max(1) as f64;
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
        .label_font(font_f(f64::from(LEGEND_SIZE) * fit, k))
        .legend_area_size(px(34.0, k))
        .margin(px(10.0, k))
        .draw()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every power of ten inside [10^lo, 10^hi] is a tick (so it is labelled).
    fn every_decade_ticked(lo: f64, hi: f64) -> Result<(), String> {
        let ticks = log_ticks(lo, hi);
        for d in (lo.ceil() as i32)..=(hi.floor() as i32) {
            let v = 10f64.powi(d);
            if !ticks.iter().any(|t| (t / v - 1.0).abs() < 1e-9) {
                return Err(format!("10^{d} not ticked on [{lo}, {hi}]: {ticks:?}"));
            }
        }
        Ok(())
    }

    #[test]
    fn log_axes_label_every_decade_the_data_span() {
        // The spans of validate's, converge's and the windows' errors: 13 decades were labelled
        // every other decade, and between the labels there were none.
        for (lo, hi) in [
            (-12.3, 0.4),
            (-9.3, -2.7),
            (-6.0, 6.0),
            (-4.2, -2.1),
            (-20.0, 3.0),
        ] {
            every_decade_ticked(lo, hi).unwrap();
        }
        // Past MAX_DECADE_TICKS decades, every k-th.
        let wide = log_ticks(-30.0, 30.0);
        assert_eq!(wide.len(), 21);
        assert!(wide
            .iter()
            .all(|t| (t.log10() - t.log10().round()).abs() < 1e-9));
        // Data from 1.17e-3 to 9.5e-3 (validate's mean steps at CFL 0.1 ... 0.9): the axis
        // reaches both bracketing decades, so 1e-3 and 1e-2 are labelled (it showed 2e-3, 5e-3
        // and 1e-2 only).
        let (lo, hi) = axis_range([1.17e-3, 9.5e-3].into_iter(), None, true);
        assert_eq!((lo, hi), (-3.0, -2.0));
        let labels: Vec<String> = log_ticks(lo, hi).into_iter().map(log_label).collect();
        assert_eq!(labels, ["10⁻³", "0.002", "0.005", "10⁻²"]);
        // Far from a decade (a factor 4), the usual 5% padding.
        let (lo, _) = axis_range([4e-3, 9.5e-3].into_iter(), None, true);
        assert!(lo > -2.5 && lo < (4e-3f64).log10(), "{lo}");
        assert_eq!(
            [1e-4, 1.0, 10.0, 1e12, 2e-4].map(log_label),
            ["10⁻⁴", "1", "10", "10¹²", "0.0002"]
        );
    }

    #[test]
    fn figure_size_and_dpi_set_the_png_size_and_scale_the_text() {
        assert_eq!(parse_figure_size("3.4x2.6"), Ok((3.4, 2.6)));
        assert_eq!(parse_figure_size(" 6 X 4 "), Ok((6.0, 4.0)));
        assert!(parse_figure_size("6,4").is_err() && parse_figure_size("0.1x4").is_err());
        let chart = Chart::single("size".into(), Panel::new("x", "y", Vec::new()));
        let dir = tempfile::tempdir().unwrap();
        let png = dir.path().join("a.png");
        let size = |path: &Path| {
            let b = fs::read(path).unwrap();
            assert_eq!(&b[12..16], b"IHDR");
            let be = |i: usize| u32::from_be_bytes([b[i], b[i + 1], b[i + 2], b[i + 3]]);
            (be(16), be(20))
        };
        let font_sizes = |path: &Path| -> Vec<f64> {
            let svg = fs::read_to_string(path.with_extension("svg")).unwrap();
            svg.split("font-size=\"")
                .skip(1)
                .filter_map(|r| r.split('"').next()?.parse().ok())
                .collect()
        };
        render_with(&chart, &png, &FigureOptions::DEFAULT).unwrap();
        assert_eq!(size(&png), (900, 600));
        // The SVG's font sizes are plotters' sizes / 1.24: 13.7 px is 17 (was 14: 11.3 px).
        let smallest = font_sizes(&png).into_iter().fold(f64::INFINITY, f64::min);
        assert!(smallest >= 13.5, "text of {smallest} px on a 900 px figure");
        let options = FigureOptions {
            size_in: Some((6.0, 4.0)),
            dpi: 200.0,
        };
        render_with(&chart, &png, &options).unwrap();
        assert_eq!(size(&png), (1200, 800));
        let scaled = font_sizes(&png).into_iter().fold(f64::INFINITY, f64::min);
        assert!(
            (scaled / smallest - 2.0 * FigureOptions::shrink((6.0, 4.0), (9.0, 6.0))).abs() < 0.05,
            "{scaled} vs {smallest}"
        );
        let shrink = FigureOptions::shrink((3.4, 2.6), (9.0, 6.0));
        assert!((shrink - 0.7228).abs() < 1e-3, "{shrink}");
        assert_eq!(FigureOptions::shrink((18.0, 6.0), (9.0, 6.0)), 1.0);
        let dpi_only = FigureOptions {
            size_in: None,
            dpi: 300.0,
        };
        assert_eq!(dpi_only.pixels(&chart), (2700, 1800, 3.0));
        assert!(FigureOptions {
            dpi: 5.0,
            ..dpi_only
        }
        .check()
        .is_err());
        let at = |dpi: f64| FigureOptions { dpi, ..dpi_only }.check();
        assert!(at(1200.0).is_ok() && at(1500.0).is_err());
        let huge = FigureOptions {
            size_in: Some((20.0, 4.0)),
            dpi: 1000.0,
        };
        assert!(huge.check().unwrap_err().contains("20000 px"));
        assert!(options.check().is_ok());
    }

    #[test]
    fn a_colour_bar_runs_light_to_dark_over_its_range() {
        let bar = ColorBar {
            label: "t".into(),
            range: (0.0, 4.0),
        };
        assert_eq!(bar.color(0.0), ramp(0.0));
        assert_eq!(bar.color(4.0), ramp(1.0));
        assert_eq!(bar.color(2.0), ramp(0.5));
        assert_eq!(bar.color(9.0), ramp(1.0));
        let dir = tempfile::tempdir().unwrap();
        let panel = Panel {
            colorbar: Some(bar),
            ..Panel::new(
                "x",
                "y",
                vec![Series::new(
                    "",
                    vec![(0.0, 0.0), (1.0, 1.0)],
                    BLACK,
                    LineStyle::Solid,
                )],
            )
        };
        render(
            &Chart::single(String::new(), panel),
            &dir.path().join("c.png"),
        )
        .unwrap();
        let svg = fs::read_to_string(dir.path().join("c.svg")).unwrap();
        assert!(svg.contains(">\nt\n</text>"), "the bar's label");
    }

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
            (13, 5)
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
