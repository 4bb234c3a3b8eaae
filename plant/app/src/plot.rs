//! Small, dependency-free SVG line charts for reports and study curves.
//!
//! A [`Chart`] holds one or more [`Panel`]s stacked vertically that share one x axis (e.g. gap
//! on top, coil voltage below). Each panel has its own y axis, [`Series`] and horizontal
//! [`Reference`] lines; vertical [`Marker`] lines (events such as "fault injected") run
//! through every panel and are labelled above the top one.
//!
//! ```
//! use maglev_plant_app::plot::{Chart, Panel, Series};
//! # fn main() -> std::io::Result<()> {
//! let t: Vec<f64> = (0..1000).map(|i| i as f64 * 1e-3).collect();
//! let path = std::env::temp_dir().join(format!("maglev-doc-gap-{}.svg", std::process::id()));
//! Chart::new("Fig. 3 — gap after a coil fault", "time t [s]")
//!     .panel(
//!         Panel::new("gap [mm]")
//!             .series(Series::line("magnet 1", t.iter().map(|&t| (t, 10.0 - t))))
//!             .reference(0.0, "gap closed"),
//!     )
//!     .marker(0.2, "fault injected")
//!     .write(&path)?;
//! # assert!(std::fs::read_to_string(&path)?.starts_with("<svg"));
//! # std::fs::remove_file(&path)
//! # }
//! ```
//!
//! Rendering rules:
//! - series are told apart by colour (Okabe–Ito palette), dash pattern and marker shape, so
//!   a greyscale print still works;
//! - non-finite points are skipped and break the line;
//! - automatic ranges are widened to "nice" tick values (1, 2, 5 × 10^k) from
//!   [`nice_ticks`]; an empty or constant range is padded; reference lines and markers are
//!   included in the automatic ranges so they are always visible;
//! - long series are decimated to a min/max envelope per pixel column (first, min, max and
//!   last point of each column), so spikes stay visible and a 100 000-point series stays
//!   a few tens of kB;
//! - output is deterministic: the same chart gives the same string.

use std::fmt::Write as _;

/// One curve of a panel.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// Legend text.
    pub label: String,
    /// `(x, y)` data; non-finite points are skipped and break the line.
    pub points: Vec<(f64, f64)>,
    /// Draw a marker symbol at every data point (for sparse study curves).
    pub markers: bool,
}

impl Series {
    /// A plain line.
    pub fn line(label: impl Into<String>, points: impl IntoIterator<Item = (f64, f64)>) -> Self {
        Series {
            label: label.into(),
            points: points.into_iter().collect(),
            markers: false,
        }
    }

    /// A line with a marker symbol at every data point.
    pub fn with_markers(
        label: impl Into<String>,
        points: impl IntoIterator<Item = (f64, f64)>,
    ) -> Self {
        Series {
            markers: true,
            ..Series::line(label, points)
        }
    }
}

/// A labelled vertical line at `x`, drawn through every panel.
#[derive(Debug, Clone, PartialEq)]
pub struct Marker {
    pub x: f64,
    pub label: String,
}

/// A labelled horizontal reference line at `y` in one panel.
#[derive(Debug, Clone, PartialEq)]
pub struct Reference {
    pub y: f64,
    pub label: String,
}

/// One plot area with its own y axis.
#[derive(Debug, Clone, PartialEq)]
pub struct Panel {
    /// Y-axis title, with unit, e.g. `"gap [mm]"`.
    pub y_label: String,
    pub series: Vec<Series>,
    pub references: Vec<Reference>,
    /// Fixed y range; `None` fits the data (widened to nice ticks).
    pub y_range: Option<(f64, f64)>,
}

impl Panel {
    pub fn new(y_label: impl Into<String>) -> Self {
        Panel {
            y_label: y_label.into(),
            series: Vec::new(),
            references: Vec::new(),
            y_range: None,
        }
    }

    pub fn series(mut self, s: Series) -> Self {
        self.series.push(s);
        self
    }

    pub fn reference(mut self, y: f64, label: impl Into<String>) -> Self {
        self.references.push(Reference {
            y,
            label: label.into(),
        });
        self
    }

    pub fn y_range(mut self, lo: f64, hi: f64) -> Self {
        self.y_range = Some((lo, hi));
        self
    }
}

/// A figure: title, shared x axis, one or more stacked panels.
#[derive(Debug, Clone, PartialEq)]
pub struct Chart {
    /// Figure title, e.g. `"Fig. 9 — a_l,max vs speed"`.
    pub title: String,
    /// X-axis title, with unit, e.g. `"speed v [km/h]"`.
    pub x_label: String,
    pub panels: Vec<Panel>,
    pub markers: Vec<Marker>,
    /// Fixed x range; `None` fits the data (widened to nice ticks).
    pub x_range: Option<(f64, f64)>,
    /// Total width in px (default 800).
    pub width: u32,
    /// Height of each panel in px, including the gap to the next one (default 280).
    pub height_per_panel: u32,
}

impl Chart {
    pub fn new(title: impl Into<String>, x_label: impl Into<String>) -> Self {
        Chart {
            title: title.into(),
            x_label: x_label.into(),
            panels: Vec::new(),
            markers: Vec::new(),
            x_range: None,
            width: 800,
            height_per_panel: 280,
        }
    }

    pub fn panel(mut self, p: Panel) -> Self {
        self.panels.push(p);
        self
    }

    pub fn marker(mut self, x: f64, label: impl Into<String>) -> Self {
        self.markers.push(Marker {
            x,
            label: label.into(),
        });
        self
    }

    pub fn x_range(mut self, lo: f64, hi: f64) -> Self {
        self.x_range = Some((lo, hi));
        self
    }

    /// Write [`Chart::to_svg`] to `path`.
    pub fn write(&self, path: &std::path::Path) -> std::io::Result<()> {
        std::fs::write(path, self.to_svg())
    }

    /// Render the chart as a standalone SVG document.
    pub fn to_svg(&self) -> String {
        render(self)
    }
}

// ---------------------------------------------------------------------------------------------
// Ticks and number formatting

/// "Nice" tick values (multiples of 1, 2 or 5 × 10^k) covering `[lo, hi]`: the first tick is
/// ≤ `lo`, the last ≥ `hi`, and the count is as close to `target_count` as the nice steps
/// allow (at least 2). An empty range is padded; non-finite input gives an empty vector.
pub fn nice_ticks(lo: f64, hi: f64, target_count: usize) -> Vec<f64> {
    match nice_grid(lo, hi, target_count) {
        Some(g) => (g.i_lo..=g.i_hi).map(|i| g.value(i)).collect(),
        None if lo.is_finite() && hi.is_finite() => vec![lo.min(hi), lo.max(hi)],
        None => Vec::new(),
    }
}

/// Ticks `i · m · 10^k` for `i` in `i_lo..=i_hi`.
#[derive(Debug, Clone, Copy)]
struct Grid {
    i_lo: i64,
    i_hi: i64,
    m: i64,
    k: i32,
}

impl Grid {
    /// Exact decimal arithmetic where possible: `3 / 10` rounds to the double nearest 0.3,
    /// whereas `3 × 0.1` does not.
    fn value(&self, i: i64) -> f64 {
        let n = (i * self.m) as f64;
        let v = if self.k >= 0 {
            n * 10f64.powi(self.k)
        } else {
            n / 10f64.powi(-self.k)
        };
        if v == 0.0 {
            0.0 // no "-0"
        } else {
            v
        }
    }

    fn step(&self) -> f64 {
        self.value(1)
    }
}

fn pad_range(lo: f64, hi: f64) -> (f64, f64) {
    let (lo, hi) = if lo <= hi { (lo, hi) } else { (hi, lo) };
    let span = hi - lo;
    let scale = lo.abs().max(hi.abs());
    if span > scale * 1e-12 && span > f64::MIN_POSITIVE {
        (lo, hi)
    } else if scale > 0.0 {
        let mid = 0.5 * (lo + hi);
        (mid - 0.1 * scale, mid + 0.1 * scale)
    } else {
        (-1.0, 1.0)
    }
}

fn nice_grid(lo: f64, hi: f64, target_count: usize) -> Option<Grid> {
    if !lo.is_finite() || !hi.is_finite() {
        return None;
    }
    let (lo, hi) = pad_range(lo, hi);
    let span = hi - lo;
    if !span.is_finite() || span <= 0.0 {
        return None;
    }
    let target = target_count.max(2) as f64;
    let k0 = (span / target).log10().floor() as i32;
    let mut best: Option<(f64, Grid)> = None;
    for k in (k0 - 1)..=(k0 + 2) {
        for m in [1i64, 2, 5] {
            let g0 = Grid {
                i_lo: 0,
                i_hi: 0,
                m,
                k,
            };
            let step = g0.step();
            if step <= 0.0 || !step.is_finite() {
                continue;
            }
            let (a, b) = (lo / step, hi / step);
            if a.abs() > 1e15 || b.abs() > 1e15 {
                continue; // beyond integer precision
            }
            let i_lo = (a + 1e-9).floor() as i64;
            let i_hi = (b - 1e-9).ceil() as i64;
            let n = (i_hi - i_lo + 1) as f64;
            if n < 2.0 {
                continue;
            }
            // Closest count to the target; on a tie prefer fewer ticks, and penalise axis
            // range wasted beyond the data.
            let waste = 1.0 - span / ((i_hi - i_lo) as f64 * step);
            let score = (n - target).abs() + if n > target { 0.25 } else { 0.0 } + 2.0 * waste;
            let g = Grid { i_lo, i_hi, ..g0 };
            if best.as_ref().is_none_or(|(s, _)| score < *s) {
                best = Some((score, g));
            }
        }
    }
    best.map(|(_, g)| g)
}

/// Tick labels with just enough decimals for the tick step; exponent notation (`1.5e-6`,
/// `2e5`) when the magnitudes are very large or very small.
fn format_ticks(ticks: &[f64]) -> Vec<String> {
    let max_abs = ticks.iter().fold(0.0f64, |a, t| a.max(t.abs()));
    let step = if ticks.len() >= 2 {
        (ticks[1] - ticks[0]).abs()
    } else {
        max_abs
    };
    if step <= 0.0 || !step.is_finite() {
        return ticks.iter().map(|&t| format_number(t)).collect();
    }
    // Decimal places needed to resolve the step (exact for 1, 2, 5 × 10^k).
    let step_decimals = (-step.log10() - 1e-6).ceil() as i32;
    let exponent_form = !(1e-3..1e5).contains(&max_abs);
    ticks
        .iter()
        .map(|&t| {
            if exponent_form && t == 0.0 {
                "0".to_string()
            } else if exponent_form {
                let e = (t.abs().log10() + 1e-9).floor() as i32;
                let digits = (e + step_decimals).clamp(0, 6) as usize;
                exp_string(t, digits)
            } else {
                format!("{:.*}", step_decimals.clamp(0, 12) as usize, t)
            }
        })
        .collect()
}

/// `v` in exponent form with `digits` mantissa decimals, trailing zeros removed: `1.5e-6`.
fn exp_string(v: f64, digits: usize) -> String {
    let s = format!("{:.*e}", digits, v);
    match s.split_once('e') {
        Some((mant, exp)) if mant.contains('.') => {
            let mant = mant.trim_end_matches('0').trim_end_matches('.');
            format!("{mant}e{exp}")
        }
        _ => s,
    }
}

/// A compact number with 3 significant digits: `0.3`, `12.5`, `1.5e-6`, `2.5e6`.
pub fn format_number(v: f64) -> String {
    if !v.is_finite() {
        return format!("{v}");
    }
    if v == 0.0 {
        return "0".to_string();
    }
    let a = v.abs();
    if !(1e-3..1e5).contains(&a) {
        return exp_string(v, 2);
    }
    let e = (a.log10() + 1e-12).floor() as i32;
    let decimals = (2 - e).clamp(0, 6) as usize;
    let s = format!("{:.*}", decimals, v);
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

// ---------------------------------------------------------------------------------------------
// Text

/// Escape `&`, `<`, `>`, `"` and `'` for XML text and attribute values.
pub fn xml_escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            // Control characters other than tab/newline are not allowed in XML 1.0.
            c if (c as u32) < 0x20 && c != '\t' && c != '\n' && c != '\r' => {}
            c => out.push(c),
        }
    }
    out
}

/// Rough rendered width of `s` in px at `size` px (sans-serif, ~0.6 em per character).
fn text_width(s: &str, size: f64) -> f64 {
    s.chars().count() as f64 * size * 0.6
}

fn truncate_to_width(s: &str, size: f64, max_w: f64) -> String {
    if text_width(s, size) <= max_w {
        return s.to_string();
    }
    let n = ((max_w / (size * 0.6)).floor() as usize).max(2) - 1;
    let mut t: String = s.chars().take(n).collect();
    t.push('…');
    t
}

// ---------------------------------------------------------------------------------------------
// Decimation

/// Min/max-per-pixel-column envelope of a polyline in pixel coordinates: consecutive points
/// falling into the same column (`floor(x)`) are reduced to the first, the lowest, the highest
/// and the last of them, in their original order. Lossless at pixel resolution: every spike
/// survives, and the output has at most ~4 points per column crossed.
fn decimate_columns(pts: &[(f64, f64)]) -> Vec<(f64, f64)> {
    if pts.len() <= 4 {
        return pts.to_vec();
    }
    let mut out = Vec::new();
    let mut start = 0;
    while start < pts.len() {
        let col = pts[start].0.floor();
        let mut end = start + 1;
        let (mut i_min, mut i_max) = (start, start);
        while end < pts.len() && pts[end].0.floor() == col {
            if pts[end].1 < pts[i_min].1 {
                i_min = end;
            }
            if pts[end].1 > pts[i_max].1 {
                i_max = end;
            }
            end += 1;
        }
        let mut idx = [start, i_min, i_max, end - 1];
        idx.sort_unstable();
        let mut last = usize::MAX;
        for i in idx {
            if i != last {
                out.push(pts[i]);
                last = i;
            }
        }
        start = end;
    }
    out
}

// ---------------------------------------------------------------------------------------------
// Styles

const FONT: &str = "DejaVu Sans, Helvetica, Arial, sans-serif";
/// Okabe–Ito colour-blind-safe palette (yellow dropped: invisible on white).
const COLORS: [&str; 7] = [
    "#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9", "#000000",
];
const DASHES: [&str; 6] = ["", "8,4", "2,3", "10,3,2,3", "4,2", "14,3,2,3,2,3"];
const SHAPES: usize = 7;
const MAX_MARKERS: usize = 400;

struct Style {
    color: &'static str,
    dash: &'static str,
    shape: usize,
}

fn style(i: usize) -> Style {
    Style {
        color: COLORS[i % COLORS.len()],
        dash: DASHES[i % DASHES.len()],
        shape: i % SHAPES,
    }
}

fn fmt_px(v: f64) -> String {
    let v = v.clamp(-1e7, 1e7);
    let s = format!("{v:.1}");
    let s = s.strip_suffix(".0").unwrap_or(&s);
    if s == "-0" {
        "0".to_string()
    } else {
        s.to_string()
    }
}

/// A marker symbol of `shape` centred at (x, y).
fn symbol(out: &mut String, shape: usize, x: f64, y: f64, color: &str) {
    let r = 3.5;
    let (xs, ys) = (fmt_px(x), fmt_px(y));
    let filled = format!("fill=\"{color}\" stroke=\"{color}\" stroke-width=\"1\"");
    let open = format!("fill=\"white\" stroke=\"{color}\" stroke-width=\"1.5\"");
    let _ = match shape {
        0 => writeln!(out, "<circle cx=\"{xs}\" cy=\"{ys}\" r=\"{r}\" {filled}/>"),
        1 => writeln!(
            out,
            "<rect x=\"{}\" y=\"{}\" width=\"6.4\" height=\"6.4\" {filled}/>",
            fmt_px(x - 3.2),
            fmt_px(y - 3.2)
        ),
        2 => writeln!(
            out,
            "<path d=\"M{} {}L{} {}L{} {}Z\" {filled}/>",
            xs,
            fmt_px(y - 4.2),
            fmt_px(x + 4.0),
            fmt_px(y + 2.8),
            fmt_px(x - 4.0),
            fmt_px(y + 2.8)
        ),
        3 => writeln!(
            out,
            "<path d=\"M{xs} {}L{} {ys}L{xs} {}L{} {ys}Z\" {filled}/>",
            fmt_px(y - 4.5),
            fmt_px(x + 4.5),
            fmt_px(y + 4.5),
            fmt_px(x - 4.5)
        ),
        4 => writeln!(out, "<circle cx=\"{xs}\" cy=\"{ys}\" r=\"{r}\" {open}/>"),
        5 => writeln!(
            out,
            "<path d=\"M{} {ys}H{}M{xs} {}V{}\" fill=\"none\" stroke=\"{color}\" stroke-width=\"2\"/>",
            fmt_px(x - 4.5),
            fmt_px(x + 4.5),
            fmt_px(y - 4.5),
            fmt_px(y + 4.5)
        ),
        _ => writeln!(
            out,
            "<rect x=\"{}\" y=\"{}\" width=\"6.4\" height=\"6.4\" {open}/>",
            fmt_px(x - 3.2),
            fmt_px(y - 3.2)
        ),
    };
}

// ---------------------------------------------------------------------------------------------
// Layout and rendering

const TITLE_SIZE: f64 = 16.0;
const LABEL_SIZE: f64 = 13.0;
const TICK_SIZE: f64 = 11.0;
const LEGEND_SIZE: f64 = 12.0;
const NOTE_SIZE: f64 = 11.0;
const PANEL_GAP: f64 = 18.0;
const MARKER_ROW: f64 = 15.0;
const MAX_MARKER_ROWS: usize = 4;

/// Axis mapping data → pixels.
#[derive(Clone, Copy)]
struct Axis {
    lo: f64,
    hi: f64,
    p0: f64,
    p1: f64,
}

impl Axis {
    fn map(&self, v: f64) -> f64 {
        self.p0 + (v - self.lo) / (self.hi - self.lo) * (self.p1 - self.p0)
    }
    fn contains(&self, v: f64) -> bool {
        let eps = (self.hi - self.lo) * 1e-9;
        v >= self.lo - eps && v <= self.hi + eps
    }
}

fn valid_range(r: Option<(f64, f64)>) -> Option<(f64, f64)> {
    match r {
        Some((a, b)) if a.is_finite() && b.is_finite() && a != b => Some((a.min(b), a.max(b))),
        _ => None,
    }
}

/// Axis range and ticks: a fixed range keeps its bounds (ticks inside it); an automatic range
/// spans the data and is widened to the outer nice ticks.
fn axis_ticks(
    fixed: Option<(f64, f64)>,
    data: Option<(f64, f64)>,
    target: usize,
) -> (f64, f64, Vec<f64>) {
    if let Some((lo, hi)) = valid_range(fixed) {
        let eps = (hi - lo) * 1e-9;
        let ticks = nice_ticks(lo, hi, target)
            .into_iter()
            .filter(|t| *t >= lo - eps && *t <= hi + eps)
            .collect();
        return (lo, hi, ticks);
    }
    let (lo, hi) = data.unwrap_or((0.0, 1.0));
    let ticks = nice_ticks(lo, hi, target);
    match (ticks.first(), ticks.last()) {
        (Some(&a), Some(&b)) if b > a => (a, b, ticks),
        _ => {
            let (a, b) = pad_range(lo, hi);
            (a, b, vec![a, b])
        }
    }
}

fn extend(r: &mut Option<(f64, f64)>, v: f64) {
    if v.is_finite() {
        *r = Some(match *r {
            None => (v, v),
            Some((a, b)) => (a.min(v), b.max(v)),
        });
    }
}

fn finite(p: &(f64, f64)) -> bool {
    p.0.is_finite() && p.1.is_finite()
}

fn render(c: &Chart) -> String {
    let width = f64::from(c.width.max(200));
    let hpp = f64::from(c.height_per_panel.max(80));
    let n_panels = c.panels.len();

    // Shared x range.
    let mut x_data = None;
    for p in &c.panels {
        for s in &p.series {
            for pt in s.points.iter().filter(|p| finite(p)) {
                extend(&mut x_data, pt.0);
            }
        }
    }
    for m in &c.markers {
        extend(&mut x_data, m.x);
    }

    // Horizontal layout (depends on tick label widths, so ticks first with a guessed width).
    let legend_w = {
        let longest = c
            .panels
            .iter()
            .flat_map(|p| p.series.iter())
            .map(|s| text_width(&s.label, LEGEND_SIZE))
            .fold(0.0f64, f64::max);
        if longest > 0.0 {
            (longest + 52.0).min(0.35 * width)
        } else {
            16.0
        }
    };
    let x_target = (((width - 200.0) / 90.0).round() as usize).clamp(3, 12);
    let (x_lo, x_hi, x_ticks) = axis_ticks(c.x_range, x_data, x_target);
    let x_fixed = valid_range(c.x_range).is_some();

    let plot_h = hpp - PANEL_GAP;
    let y_target = ((plot_h / 45.0).round() as usize).clamp(3, 10);
    struct PanelAxis {
        lo: f64,
        hi: f64,
        ticks: Vec<f64>,
        labels: Vec<String>,
    }
    let y_axes: Vec<PanelAxis> = c
        .panels
        .iter()
        .map(|p| {
            let mut y_data = None;
            for s in &p.series {
                for pt in s.points.iter().filter(|p| finite(p)) {
                    if !x_fixed || (pt.0 >= x_lo && pt.0 <= x_hi) {
                        extend(&mut y_data, pt.1);
                    }
                }
            }
            for r in &p.references {
                extend(&mut y_data, r.y);
            }
            let (lo, hi, ticks) = axis_ticks(p.y_range, y_data, y_target);
            let labels = format_ticks(&ticks);
            PanelAxis {
                lo,
                hi,
                ticks,
                labels,
            }
        })
        .collect();
    let y_label_w = y_axes
        .iter()
        .flat_map(|a| a.labels.iter())
        .map(|l| text_width(l, TICK_SIZE))
        .fold(0.0f64, f64::max);
    let left = (24.0 + 8.0 + y_label_w + 10.0).round();
    let right = (width - legend_w).round();
    let x_axis = Axis {
        lo: x_lo,
        hi: x_hi,
        p0: left,
        p1: right,
    };
    let x_labels = format_ticks(&x_ticks);

    // Marker labels: greedy rows above the top panel so that close events do not collide.
    struct Note {
        x: f64,
        row: usize,
        anchor_end: bool,
        text: String,
    }
    let mut notes = Vec::new();
    {
        let mut visible: Vec<(usize, f64)> = c
            .markers
            .iter()
            .enumerate()
            .filter(|(_, m)| m.x.is_finite() && x_axis.contains(m.x))
            .map(|(i, m)| (i, x_axis.map(m.x)))
            .collect();
        visible.sort_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)));
        let mut row_end: Vec<f64> = Vec::new();
        for (i, px) in visible {
            let text = c.markers[i].label.clone();
            let w = text_width(&text, NOTE_SIZE);
            let anchor_end = px + 3.0 + w > width - 4.0;
            let (a, b) = if anchor_end {
                (px - 3.0 - w, px)
            } else {
                (px, px + 3.0 + w)
            };
            let row = row_end
                .iter()
                .position(|&e| e + 6.0 < a)
                .unwrap_or_else(|| {
                    if row_end.len() < MAX_MARKER_ROWS {
                        row_end.push(f64::NEG_INFINITY);
                        row_end.len() - 1
                    } else {
                        MAX_MARKER_ROWS - 1
                    }
                });
            row_end[row] = row_end[row].max(b);
            notes.push(Note {
                x: px,
                row,
                anchor_end,
                text,
            });
        }
    }
    let note_rows = notes.iter().map(|n| n.row + 1).max().unwrap_or(0);
    let title_h = if c.title.is_empty() { 12.0 } else { 36.0 };
    let top0 = title_h + note_rows as f64 * MARKER_ROW + if note_rows > 0 { 8.0 } else { 6.0 };
    let bottom_panel = top0 + n_panels.max(1) as f64 * hpp - PANEL_GAP;
    let height = (bottom_panel + 50.0).round();

    let mut s = String::with_capacity(16 * 1024);
    let _ = writeln!(
        s,
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" viewBox=\"0 0 {w} {h}\" font-family=\"{FONT}\">",
        w = width,
        h = height
    );
    let _ = writeln!(s, "<rect width=\"100%\" height=\"100%\" fill=\"white\"/>");
    if !c.title.is_empty() {
        let _ = writeln!(
            s,
            "<text x=\"{}\" y=\"24\" font-size=\"{TITLE_SIZE}\" font-weight=\"bold\" text-anchor=\"middle\">{}</text>",
            fmt_px(0.5 * (left + right)),
            xml_escape(&c.title)
        );
    }

    for (pi, (panel, ya)) in c.panels.iter().zip(&y_axes).enumerate() {
        let top = top0 + pi as f64 * hpp;
        let bottom = top + plot_h;
        let y_axis = Axis {
            lo: ya.lo,
            hi: ya.hi,
            p0: bottom,
            p1: top,
        };
        let last = pi + 1 == n_panels;
        let _ = writeln!(s, "<g class=\"panel\">");
        let _ = writeln!(
            s,
            "<clipPath id=\"clip{pi}\"><rect x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\"/></clipPath>",
            fmt_px(left),
            fmt_px(top),
            fmt_px(right - left),
            fmt_px(plot_h)
        );

        // Grid, ticks and tick labels.
        let mut grid = String::new();
        let mut tick_marks = String::new();
        for (t, l) in ya.ticks.iter().zip(&ya.labels) {
            let y = fmt_px(y_axis.map(*t));
            let _ = write!(grid, "M{} {y}H{}", fmt_px(left), fmt_px(right));
            let _ = write!(tick_marks, "M{} {y}h5", fmt_px(left - 5.0));
            let _ = writeln!(
                s,
                "<text x=\"{}\" y=\"{y}\" dy=\"0.35em\" font-size=\"{TICK_SIZE}\" text-anchor=\"end\">{}</text>",
                fmt_px(left - 8.0),
                xml_escape(l)
            );
        }
        for (t, l) in x_ticks.iter().zip(&x_labels) {
            let x = fmt_px(x_axis.map(*t));
            let _ = write!(grid, "M{x} {}V{}", fmt_px(top), fmt_px(bottom));
            let _ = write!(tick_marks, "M{x} {}v5", fmt_px(bottom));
            if last {
                let _ = writeln!(
                    s,
                    "<text x=\"{x}\" y=\"{}\" font-size=\"{TICK_SIZE}\" text-anchor=\"middle\">{}</text>",
                    fmt_px(bottom + 18.0),
                    xml_escape(l)
                );
            }
        }
        let _ = writeln!(
            s,
            "<path d=\"{grid}\" stroke=\"#e3e3e3\" stroke-width=\"1\" fill=\"none\"/>"
        );
        let _ = writeln!(
            s,
            "<path d=\"{tick_marks}\" stroke=\"black\" stroke-width=\"1\" fill=\"none\"/>"
        );

        // Y-axis title.
        let yc = fmt_px(0.5 * (top + bottom));
        let _ = writeln!(
            s,
            "<text x=\"18\" y=\"{yc}\" font-size=\"{LABEL_SIZE}\" text-anchor=\"middle\" transform=\"rotate(-90 18 {yc})\">{}</text>",
            xml_escape(&panel.y_label)
        );

        let _ = writeln!(s, "<g clip-path=\"url(#clip{pi})\">");
        // Reference lines (under the data).
        for r in panel.references.iter().filter(|r| r.y.is_finite()) {
            let y = fmt_px(y_axis.map(r.y));
            let _ = writeln!(
                s,
                "<path d=\"M{} {y}H{}\" stroke=\"#888\" stroke-width=\"1\" fill=\"none\"/>",
                fmt_px(left),
                fmt_px(right)
            );
        }
        // Event markers (under the data).
        for m in c.markers.iter().filter(|m| m.x.is_finite()) {
            let x = fmt_px(x_axis.map(m.x));
            let _ = writeln!(
                s,
                "<path d=\"M{x} {}V{}\" stroke=\"#444\" stroke-width=\"1\" stroke-dasharray=\"5,3\" fill=\"none\"/>",
                fmt_px(top),
                fmt_px(bottom)
            );
        }
        // Series.
        for (si, ser) in panel.series.iter().enumerate() {
            let st = style(si);
            let mut d = String::new();
            let mut dots = Vec::new();
            let mut seg: Vec<(f64, f64)> = Vec::new();
            let mut flush = |seg: &mut Vec<(f64, f64)>, d: &mut String| {
                let dec = decimate_columns(seg);
                if dec.len() == 1 {
                    dots.push(dec[0]);
                } else {
                    let mut prev = String::new();
                    for (j, (x, y)) in dec.iter().enumerate() {
                        let xy = format!("{} {}", fmt_px(*x), fmt_px(*y));
                        if xy == prev {
                            continue;
                        }
                        d.push_str(if j == 0 { "M" } else { "L" });
                        d.push_str(&xy);
                        prev = xy;
                    }
                }
                seg.clear();
            };
            for p in &ser.points {
                if finite(p) {
                    seg.push((x_axis.map(p.0), y_axis.map(p.1)));
                } else if !seg.is_empty() {
                    flush(&mut seg, &mut d);
                }
            }
            if !seg.is_empty() {
                flush(&mut seg, &mut d);
            }
            let dash = if st.dash.is_empty() {
                String::new()
            } else {
                format!(" stroke-dasharray=\"{}\"", st.dash)
            };
            if !d.is_empty() {
                let _ = writeln!(
                    s,
                    "<path class=\"series\" d=\"{d}\" stroke=\"{}\" stroke-width=\"1.6\"{dash} stroke-linejoin=\"round\" fill=\"none\"/>",
                    st.color
                );
            }
            if !ser.markers {
                for (x, y) in dots {
                    let _ = writeln!(
                        s,
                        "<circle cx=\"{}\" cy=\"{}\" r=\"1.8\" fill=\"{}\"/>",
                        fmt_px(x),
                        fmt_px(y),
                        st.color
                    );
                }
            } else {
                let pts: Vec<(f64, f64)> = ser
                    .points
                    .iter()
                    .filter(|p| finite(p) && x_axis.contains(p.0) && y_axis.contains(p.1))
                    .copied()
                    .collect();
                let stride = pts.len().div_ceil(MAX_MARKERS).max(1);
                for p in pts.iter().step_by(stride) {
                    symbol(&mut s, st.shape, x_axis.map(p.0), y_axis.map(p.1), st.color);
                }
            }
        }
        let _ = writeln!(s, "</g>");

        // Reference labels (over the data, with a white halo).
        for r in panel
            .references
            .iter()
            .filter(|r| r.y.is_finite() && y_axis.contains(r.y))
        {
            let y = y_axis.map(r.y);
            let ty = if y - top < 16.0 { y + 13.0 } else { y - 4.0 };
            let _ = writeln!(
                s,
                "<text x=\"{}\" y=\"{}\" font-size=\"{NOTE_SIZE}\" text-anchor=\"end\" fill=\"#333\" stroke=\"white\" stroke-width=\"3\" paint-order=\"stroke\">{}</text>",
                fmt_px(right - 5.0),
                fmt_px(ty),
                xml_escape(&r.label)
            );
        }

        // Frame.
        let _ = writeln!(
            s,
            "<rect x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\" fill=\"none\" stroke=\"black\" stroke-width=\"1\"/>",
            fmt_px(left),
            fmt_px(top),
            fmt_px(right - left),
            fmt_px(plot_h)
        );

        // Legend, in the column right of the panel.
        let lx = right + 10.0;
        let max_text = legend_w - 52.0 + 1.0;
        for (si, ser) in panel.series.iter().enumerate() {
            let st = style(si);
            let ly = top + 12.0 + si as f64 * 20.0;
            let dash = if st.dash.is_empty() {
                String::new()
            } else {
                format!(" stroke-dasharray=\"{}\"", st.dash)
            };
            let _ = writeln!(
                s,
                "<path d=\"M{} {}h30\" stroke=\"{}\" stroke-width=\"1.6\"{dash} fill=\"none\"/>",
                fmt_px(lx),
                fmt_px(ly),
                st.color
            );
            if ser.markers {
                symbol(&mut s, st.shape, lx + 15.0, ly, st.color);
            }
            let _ = writeln!(
                s,
                "<text class=\"legend\" x=\"{}\" y=\"{}\" dy=\"0.35em\" font-size=\"{LEGEND_SIZE}\">{}</text>",
                fmt_px(lx + 36.0),
                fmt_px(ly),
                xml_escape(&truncate_to_width(&ser.label, LEGEND_SIZE, max_text))
            );
        }
        let _ = writeln!(s, "</g>");
    }

    // Marker labels above the top panel, with a short tick down to the frame.
    for n in &notes {
        let y = title_h + (n.row as f64 + 0.75) * MARKER_ROW;
        let (tx, anchor) = if n.anchor_end {
            (n.x - 3.0, "end")
        } else {
            (n.x + 3.0, "start")
        };
        let _ = writeln!(
            s,
            "<path d=\"M{x} {}V{}\" stroke=\"#333\" stroke-width=\"1\" stroke-dasharray=\"2,2\" fill=\"none\"/>",
            fmt_px(y - 9.0),
            fmt_px(top0),
            x = fmt_px(n.x)
        );
        let _ = writeln!(
            s,
            "<text class=\"marker\" x=\"{}\" y=\"{}\" font-size=\"{NOTE_SIZE}\" text-anchor=\"{anchor}\" fill=\"#222\">{}</text>",
            fmt_px(tx),
            fmt_px(y),
            xml_escape(&n.text)
        );
    }

    // X-axis title under the bottom panel.
    let _ = writeln!(
        s,
        "<text x=\"{}\" y=\"{}\" font-size=\"{LABEL_SIZE}\" text-anchor=\"middle\">{}</text>",
        fmt_px(0.5 * (left + right)),
        fmt_px(bottom_panel + 40.0),
        xml_escape(&c.x_label)
    );
    s.push_str("</svg>\n");
    s
}

// ---------------------------------------------------------------------------------------------

#[cfg(test)]
mod tests {
    use super::*;

    fn is_nice_step(step: f64) -> bool {
        let k = step.log10().floor();
        let m = step / 10f64.powf(k);
        [1.0, 2.0, 5.0, 10.0].iter().any(|n| (m - n).abs() < 1e-6)
    }

    #[test]
    fn nice_ticks_cover_are_round_and_near_target() {
        let cases = [
            (0.0, 1.0),
            (0.0, 0.3),
            (-3.7, 12.2),
            (1e-7, 3.3e-6),
            (97.0, 103.0),
            (-1e6, 2.5e6),
            (0.1, 0.1000003),
            (-5.0, -4.0),
            (12345.0, 12346.5),
            (0.0, 280.0),
        ];
        for (lo, hi) in cases {
            for target in [3usize, 5, 6, 8, 10] {
                let t = nice_ticks(lo, hi, target);
                assert!(t.len() >= 2, "{lo} {hi} {target}: {t:?}");
                // The difference of two ticks is inexact; snap it to the nearest 1, 2, 5 × 10^k.
                let raw = t[1] - t[0];
                let e = 10f64.powf(raw.log10().floor());
                let step = (raw / e).round() * e;
                let tol = step * 1e-6;
                assert!(
                    t[0] <= lo + tol && *t.last().unwrap() >= hi - tol,
                    "{lo} {hi}: {t:?}"
                );
                assert!(is_nice_step(step), "step {step} of {t:?}");
                for w in t.windows(2) {
                    assert!(((w[1] - w[0]) - step).abs() < tol, "uneven {t:?}");
                }
                for v in &t {
                    let q = v / step;
                    assert!((q - q.round()).abs() < 1e-6, "{v} not a multiple of {step}");
                }
                let n = t.len();
                // Nice steps are 2–2.5× apart, so the count can be off by that factor.
                assert!(
                    n * 3 >= target && n <= 2 * target + 1,
                    "{lo} {hi} target {target}: {n} ticks {t:?}"
                );
            }
        }
    }

    #[test]
    fn nice_ticks_are_exact_decimals_and_labels_compact() {
        let t = nice_ticks(0.0, 1.0, 11);
        assert!(t.contains(&0.3), "{t:?}");
        assert_eq!(format_ticks(&t)[3], "0.3");
        assert_eq!(
            format_ticks(&nice_ticks(0.0, 1.0, 6)),
            ["0.0", "0.2", "0.4", "0.6", "0.8", "1.0"]
        );
        assert_eq!(format_ticks(&[0.0, 5.0, 10.0]), ["0", "5", "10"]);
        assert_eq!(format_ticks(&[-0.5, 0.0, 0.5]), ["-0.5", "0.0", "0.5"]);
        assert_eq!(
            format_ticks(&[1e-6, 1.5e-6, 2e-6]),
            ["1e-6", "1.5e-6", "2e-6"]
        );
        assert_eq!(
            format_ticks(&[0.0, 5e5, 1e6, 1.5e6]),
            ["0", "5e5", "1e6", "1.5e6"]
        );
        for s in format_ticks(&nice_ticks(0.1, 0.7, 7)) {
            assert!(s.len() <= 4, "{s}");
        }
        assert_eq!(format_number(0.1 + 0.2), "0.3");
        assert_eq!(format_number(1.5e-6), "1.5e-6");
        assert_eq!(format_number(123456.0), "1.23e5");
        assert_eq!(format_number(12.345), "12.3");
        assert_eq!(format_number(-0.0), "0");
    }

    #[test]
    fn nice_ticks_degenerate_input() {
        assert!(nice_ticks(f64::NAN, 1.0, 5).is_empty());
        assert!(nice_ticks(0.0, f64::INFINITY, 5).is_empty());
        let t = nice_ticks(5.0, 5.0, 5);
        assert!(
            t.len() >= 2 && t[0] < 5.0 && *t.last().unwrap() > 5.0,
            "{t:?}"
        );
        let t = nice_ticks(0.0, 0.0, 5);
        assert!(t[0] < 0.0 && *t.last().unwrap() > 0.0, "{t:?}");
        let t = nice_ticks(3.0, 1.0, 5); // swapped
        assert!(t[0] <= 1.0 && *t.last().unwrap() >= 3.0, "{t:?}");
        assert!(nice_ticks(0.0, 1.0, 0).len() >= 2);
        assert!(!nice_ticks(-1e300, 1e300, 5).is_empty());
    }

    #[test]
    fn text_is_escaped() {
        assert_eq!(
            xml_escape("a<b & c>\"d\" 'e'"),
            "a&lt;b &amp; c&gt;&quot;d&quot; &apos;e&apos;"
        );
        let svg = Chart::new("R&D <test>", "t [s] \"x\"")
            .panel(Panel::new("F <kN>").series(Series::line("a & b", vec![(0.0, 1.0), (1.0, 2.0)])))
            .marker(0.5, "<fault>")
            .to_svg();
        assert!(svg.contains("R&amp;D &lt;test&gt;"));
        assert!(svg.contains("F &lt;kN&gt;"));
        assert!(svg.contains("a &amp; b"));
        assert!(svg.contains("&lt;fault&gt;"));
        assert!(!svg.contains("<test>") && !svg.contains("<fault>") && !svg.contains("<kN>"));
        assert_well_formed(&svg);
    }

    fn series_paths(svg: &str) -> Vec<String> {
        svg.lines()
            .filter(|l| l.starts_with("<path class=\"series\""))
            .map(|l| {
                let a = l.find(" d=\"").unwrap() + 4;
                let b = a + l[a..].find('"').unwrap();
                l[a..b].to_string()
            })
            .collect()
    }

    #[test]
    fn nan_and_inf_are_skipped_and_break_the_line() {
        let pts = vec![
            (0.0, 1.0),
            (1.0, 2.0),
            (2.0, f64::NAN),
            (3.0, 3.0),
            (f64::INFINITY, 1.0),
            (4.0, 2.0),
            (5.0, f64::NEG_INFINITY),
            (6.0, 1.0),
            (7.0, 0.0),
        ];
        let svg = Chart::new("t", "x")
            .panel(Panel::new("y").series(Series::line("s", pts)))
            .to_svg();
        assert!(!svg.contains("NaN") && !svg.contains("inf"), "{svg}");
        let paths = series_paths(&svg);
        assert_eq!(paths.len(), 1);
        assert_eq!(paths[0].matches('M').count(), 2, "{}", paths[0]); // (0,1)-(1,2) and (6,1)-(7,0)
                                                                      // Isolated points (3,3) and (4,2) become dots.
        assert_eq!(svg.matches("r=\"1.8\"").count(), 2);
        // The auto range ignored the non-finite values.
        assert_well_formed(&svg);
    }

    #[test]
    fn empty_and_constant_series_do_not_panic() {
        let charts = [
            Chart::new("", ""),
            Chart::new("empty", "x").panel(Panel::new("y")),
            Chart::new("empty series", "x")
                .panel(Panel::new("y").series(Series::line("e", vec![]))),
            Chart::new("all non-finite", "x")
                .panel(Panel::new("y").series(Series::line("n", vec![(f64::NAN, f64::NAN)]))),
            Chart::new("const", "x").panel(
                Panel::new("y").series(Series::with_markers("c", vec![(1.0, 7.0), (2.0, 7.0)])),
            ),
            Chart::new("one point", "x")
                .panel(Panel::new("y").series(Series::line("p", vec![(3.0, 0.0)]))),
            Chart::new("bad ranges", "x").x_range(1.0, 1.0).panel(
                Panel::new("y")
                    .y_range(f64::NAN, 2.0)
                    .series(Series::line("p", vec![(0.0, 0.0), (1.0, 1.0)])),
            ),
            Chart::new("tiny", "x").panel(
                Panel::new("y").series(Series::line("p", vec![(0.0, 1e-300), (1e-300, 2e-300)])),
            ),
        ];
        for c in charts {
            let svg = c.to_svg();
            assert!(svg.starts_with("<svg") && svg.ends_with("</svg>\n"));
            assert!(
                !svg.contains("NaN") && !svg.contains("inf"),
                "{}: {svg}",
                c.title
            );
            assert_well_formed(&svg);
        }
        // Zero-sized chart still renders.
        let mut c = Chart::new("z", "x").panel(Panel::new("y"));
        c.width = 0;
        c.height_per_panel = 0;
        assert!(c.to_svg().starts_with("<svg"));
    }

    #[test]
    fn decimation_keeps_extremes_and_order() {
        let mut pts: Vec<(f64, f64)> = (0..100_000)
            .map(|i| (i as f64 * 0.0065, (i as f64 * 0.01).sin()))
            .collect();
        pts[54_321].1 = 100.0;
        pts[77_777].1 = -100.0;
        let dec = decimate_columns(&pts);
        assert!(dec.len() <= 4 * 651, "{}", dec.len());
        assert!(dec.contains(&pts[54_321]) && dec.contains(&pts[77_777]));
        assert_eq!(dec.first(), pts.first());
        assert_eq!(dec.last(), pts.last());
        assert!(dec.windows(2).all(|w| w[0].0 <= w[1].0));
        // Sparse data passes unchanged.
        let sparse: Vec<(f64, f64)> = (0..50).map(|i| (i as f64 * 10.0, i as f64)).collect();
        assert_eq!(decimate_columns(&sparse), sparse);
    }

    #[test]
    fn long_series_stays_small_and_keeps_spike() {
        let mut pts: Vec<(f64, f64)> = (0..100_000)
            .map(|i| {
                let t = i as f64 * 1e-4;
                (
                    t,
                    10.0 + 0.5 * (t * 40.0).sin()
                        + 0.05 * ((i * 7919 % 1000) as f64 / 1000.0 - 0.5),
                )
            })
            .collect();
        pts[61_234].1 = 14.0; // a one-sample spike
        let c = Chart::new("long", "t [s]")
            .panel(
                Panel::new("gap [mm]")
                    .y_range(8.0, 14.0)
                    .series(Series::line("gap", pts.clone())),
            )
            .panel(Panel::new("u [V]").series(Series::with_markers("u", pts)));
        let svg = c.to_svg();
        assert!(svg.len() < 200_000, "{} bytes", svg.len());
        // With the y range fixed at [8, 14] the spike reaches the top of the frame.
        let frame_top = {
            let l = svg
                .lines()
                .find(|l| l.starts_with("<rect x=") && l.contains("fill=\"none\""))
                .unwrap();
            let a = l.find(" y=\"").unwrap() + 4;
            l[a..a + l[a..].find('"').unwrap()].to_string()
        };
        let path = &series_paths(&svg)[0];
        assert!(
            path.contains(&format!(" {frame_top}L")) || path.ends_with(&format!(" {frame_top}")),
            "spike lost"
        );
        assert_well_formed(&svg);
    }

    fn two_panel_chart() -> Chart {
        let t: Vec<f64> = (0..=400).map(|i| i as f64 * 0.005).collect();
        Chart::new("Fig. 4 — gap and coil voltage after a fault", "time t [s]")
            .panel(
                Panel::new("gap s [mm]")
                    .series(Series::line(
                        "front magnet",
                        t.iter().map(|&t| (t, 10.0 - 4.0 * (t - 0.5).max(0.0))),
                    ))
                    .series(Series::line(
                        "rear magnet",
                        t.iter().map(|&t| (t, 10.0 - 3.0 * (t - 0.6).max(0.0))),
                    ))
                    .reference(0.0, "gap closed"),
            )
            .panel(
                Panel::new("voltage u [V]")
                    .series(Series::line(
                        "front coil",
                        t.iter().map(|&t| (t, 100.0 * (t * 9.0).sin())),
                    ))
                    .series(Series::with_markers(
                        "rear coil (10 Hz)",
                        t.iter().step_by(20).map(|&t| (t, 80.0 * (t * 7.0).cos())),
                    )),
            )
            .marker(0.5, "fault injected")
            .marker(0.56, "detected")
    }

    #[test]
    fn two_panel_chart_renders() {
        let svg = two_panel_chart().to_svg();
        assert!(svg.starts_with("<svg xmlns=\"http://www.w3.org/2000/svg\""));
        assert!(svg.ends_with("</svg>\n"));
        for needle in [
            "gap s [mm]",
            "voltage u [V]",
            "time t [s]",
            "Fig. 4 — gap and coil voltage after a fault",
            ">front magnet<",
            ">rear magnet<",
            ">front coil<",
            ">rear coil (10 Hz)<",
            ">fault injected<",
            ">detected<",
            ">gap closed<",
        ] {
            assert!(svg.contains(needle), "missing {needle}");
        }
        assert_eq!(svg.matches("class=\"panel\"").count(), 2);
        assert_eq!(series_paths(&svg).len(), 4);
        // X tick labels only under the bottom panel; every panel has y tick labels.
        assert!(svg.contains(">0.5<"));
        assert_well_formed(&svg);
    }

    #[test]
    fn rendering_is_deterministic() {
        assert_eq!(two_panel_chart().to_svg(), two_panel_chart().to_svg());
        let c = two_panel_chart();
        assert_eq!(c.to_svg(), c.clone().to_svg());
    }

    /// Minimal well-formedness check: tags balance and attribute quotes pair up.
    fn assert_well_formed(svg: &str) {
        let mut stack: Vec<String> = Vec::new();
        let mut rest = svg;
        while let Some(a) = rest.find('<') {
            let b = a + rest[a..].find('>').expect("unclosed tag");
            let tag = &rest[a + 1..b];
            assert!(!tag.contains('<'), "nested < in {tag}");
            assert_eq!(tag.matches('"').count() % 2, 0, "quotes in {tag}");
            if let Some(name) = tag.strip_prefix('/') {
                assert_eq!(stack.pop().as_deref(), Some(name), "mismatched </{name}>");
            } else if !tag.ends_with('/') {
                stack.push(tag.split_whitespace().next().unwrap().to_string());
            }
            let text = &rest[b + 1..];
            let next = text.find('<').unwrap_or(text.len());
            for (i, _) in text[..next].match_indices('&') {
                let ent = &text[i..next];
                assert!(
                    ["&amp;", "&lt;", "&gt;", "&quot;", "&apos;"]
                        .iter()
                        .any(|e| ent.starts_with(e)),
                    "bare & in text"
                );
            }
            rest = &rest[b + 1..];
        }
        assert!(stack.is_empty(), "unclosed {stack:?}");
    }
}
