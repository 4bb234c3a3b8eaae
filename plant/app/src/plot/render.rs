//! From a [`Chart`] to SVG text: the layout first (axes, margins, marker-label rows), then the
//! document piece by piece — header, each panel (grid, references, markers, series, labels,
//! frame, legend), marker labels, x-axis title.

use super::style::{style, symbol, Style, FONT, MAX_MARKERS};
use super::text::{fmt_px, text_width, truncate_to_width, xml_escape};
use super::ticks::{axis_ticks, extend, format_ticks, valid_range, Axis};
use super::{Chart, Panel, Series};
use std::fmt::Write as _;

const TITLE_SIZE: f64 = 16.0;
const LABEL_SIZE: f64 = 13.0;
const TICK_SIZE: f64 = 11.0;
const LEGEND_SIZE: f64 = 12.0;
const NOTE_SIZE: f64 = 11.0;
const PANEL_GAP: f64 = 18.0;
const MARKER_ROW: f64 = 15.0;
const MAX_MARKER_ROWS: usize = 4;

fn finite(p: &(f64, f64)) -> bool {
    p.0.is_finite() && p.1.is_finite()
}

/// Min/max-per-pixel-column envelope of a polyline in pixel coordinates: consecutive points
/// falling into the same column (`floor(x)`) are reduced to the first, the lowest, the highest
/// and the last of them, in their original order. Lossless at pixel resolution: every spike
/// survives, and the output has at most ~4 points per column crossed.
pub(super) fn decimate_columns(pts: &[(f64, f64)]) -> Vec<(f64, f64)> {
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

/// One panel's y axis.
struct PanelAxis {
    lo: f64,
    hi: f64,
    ticks: Vec<f64>,
    labels: Vec<String>,
}

/// A marker's label above the top panel.
struct Note {
    x: f64,
    row: usize,
    anchor_end: bool,
    text: String,
}

/// Where everything goes.
struct Layout {
    width: f64,
    hpp: f64,
    plot_h: f64,
    legend_w: f64,
    left: f64,
    right: f64,
    x_axis: Axis,
    x_ticks: Vec<f64>,
    x_labels: Vec<String>,
    y_axes: Vec<PanelAxis>,
    notes: Vec<Note>,
    title_h: f64,
    top0: f64,
    bottom_panel: f64,
    height: f64,
}

impl Layout {
    fn of(c: &Chart) -> Self {
        let width = f64::from(c.width.max(200));
        let hpp = f64::from(c.height_per_panel.max(80));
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
        // Horizontal layout (depends on tick label widths, so ticks first).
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
        let y_axes: Vec<PanelAxis> = c
            .panels
            .iter()
            .map(|p| y_axis_of(p, x_fixed, (x_lo, x_hi), y_target))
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
        let notes = place_notes(c, &x_axis, width);
        let note_rows = notes.iter().map(|n| n.row + 1).max().unwrap_or(0);
        let title_h = if c.title.is_empty() { 12.0 } else { 36.0 };
        let top0 = title_h + note_rows as f64 * MARKER_ROW + if note_rows > 0 { 8.0 } else { 6.0 };
        let bottom_panel = top0 + c.panels.len().max(1) as f64 * hpp - PANEL_GAP;
        Self {
            width,
            hpp,
            plot_h,
            legend_w,
            left,
            right,
            x_axis,
            x_ticks,
            x_labels,
            y_axes,
            notes,
            title_h,
            top0,
            bottom_panel,
            height: (bottom_panel + 50.0).round(),
        }
    }
}

/// A panel's y range and ticks: its data (within a fixed x range) and its reference lines.
fn y_axis_of(p: &Panel, x_fixed: bool, (x_lo, x_hi): (f64, f64), target: usize) -> PanelAxis {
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
    let (lo, hi, ticks) = axis_ticks(p.y_range, y_data, target);
    let labels = format_ticks(&ticks);
    PanelAxis {
        lo,
        hi,
        ticks,
        labels,
    }
}

/// Marker labels in greedy rows above the top panel, so that close events do not collide.
fn place_notes(c: &Chart, x_axis: &Axis, width: f64) -> Vec<Note> {
    let mut visible: Vec<(usize, f64)> = c
        .markers
        .iter()
        .enumerate()
        .filter(|(_, m)| m.x.is_finite() && x_axis.contains(m.x))
        .map(|(i, m)| (i, x_axis.map(m.x)))
        .collect();
    visible.sort_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)));
    let mut notes = Vec::new();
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
    notes
}

pub(super) fn render(c: &Chart) -> String {
    let lay = Layout::of(c);
    let mut s = String::with_capacity(16 * 1024);
    let _ = writeln!(
        s,
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" viewBox=\"0 0 {w} {h}\" font-family=\"{FONT}\">",
        w = lay.width,
        h = lay.height
    );
    let _ = writeln!(s, "<rect width=\"100%\" height=\"100%\" fill=\"white\"/>");
    if !c.title.is_empty() {
        let _ = writeln!(
            s,
            "<text x=\"{}\" y=\"24\" font-size=\"{TITLE_SIZE}\" font-weight=\"bold\" text-anchor=\"middle\">{}</text>",
            fmt_px(0.5 * (lay.left + lay.right)),
            xml_escape(&c.title)
        );
    }
    for (pi, (panel, ya)) in c.panels.iter().zip(&lay.y_axes).enumerate() {
        render_panel(&mut s, c, &lay, pi, panel, ya);
    }
    render_notes(&mut s, &lay);
    // X-axis title under the bottom panel.
    let _ = writeln!(
        s,
        "<text x=\"{}\" y=\"{}\" font-size=\"{LABEL_SIZE}\" text-anchor=\"middle\">{}</text>",
        fmt_px(0.5 * (lay.left + lay.right)),
        fmt_px(lay.bottom_panel + 40.0),
        xml_escape(&c.x_label)
    );
    s.push_str("</svg>\n");
    s
}

fn render_panel(s: &mut String, c: &Chart, lay: &Layout, pi: usize, panel: &Panel, ya: &PanelAxis) {
    let (left, right) = (lay.left, lay.right);
    let top = lay.top0 + pi as f64 * lay.hpp;
    let bottom = top + lay.plot_h;
    let y_axis = Axis {
        lo: ya.lo,
        hi: ya.hi,
        p0: bottom,
        p1: top,
    };
    let last = pi + 1 == c.panels.len();
    let _ = writeln!(s, "<g class=\"panel\">");
    let _ = writeln!(
        s,
        "<clipPath id=\"clip{pi}\"><rect x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\"/></clipPath>",
        fmt_px(left),
        fmt_px(top),
        fmt_px(right - left),
        fmt_px(lay.plot_h)
    );
    render_grid(s, lay, ya, &y_axis, (top, bottom), last);
    // Y-axis title.
    let yc = fmt_px(0.5 * (top + bottom));
    let _ = writeln!(
        s,
        "<text x=\"18\" y=\"{yc}\" font-size=\"{LABEL_SIZE}\" text-anchor=\"middle\" transform=\"rotate(-90 18 {yc})\">{}</text>",
        xml_escape(&panel.y_label)
    );
    let _ = writeln!(s, "<g clip-path=\"url(#clip{pi})\">");
    // Reference lines and event markers, under the data.
    for r in panel.references.iter().filter(|r| r.y.is_finite()) {
        let y = fmt_px(y_axis.map(r.y));
        let _ = writeln!(
            s,
            "<path d=\"M{} {y}H{}\" stroke=\"#888\" stroke-width=\"1\" fill=\"none\"/>",
            fmt_px(left),
            fmt_px(right)
        );
    }
    for m in c.markers.iter().filter(|m| m.x.is_finite()) {
        let x = fmt_px(lay.x_axis.map(m.x));
        let _ = writeln!(
            s,
            "<path d=\"M{x} {}V{}\" stroke=\"#444\" stroke-width=\"1\" stroke-dasharray=\"5,3\" fill=\"none\"/>",
            fmt_px(top),
            fmt_px(bottom)
        );
    }
    for (si, ser) in panel.series.iter().enumerate() {
        render_series(s, ser, &style(si), &lay.x_axis, &y_axis);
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
        fmt_px(lay.plot_h)
    );
    render_legend(s, lay, panel, top);
    let _ = writeln!(s, "</g>");
}

/// Grid lines, tick marks and tick labels (x labels under the bottom panel only).
fn render_grid(
    s: &mut String,
    lay: &Layout,
    ya: &PanelAxis,
    y_axis: &Axis,
    (top, bottom): (f64, f64),
    last: bool,
) {
    let (left, right) = (lay.left, lay.right);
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
    for (t, l) in lay.x_ticks.iter().zip(&lay.x_labels) {
        let x = fmt_px(lay.x_axis.map(*t));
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
}

fn dash_attr(st: &Style) -> String {
    if st.dash.is_empty() {
        String::new()
    } else {
        format!(" stroke-dasharray=\"{}\"", st.dash)
    }
}

/// One series: its line (broken at non-finite points, decimated per pixel column), single
/// isolated points as dots, and its marker symbols if it has them.
fn render_series(s: &mut String, ser: &Series, st: &Style, x_axis: &Axis, y_axis: &Axis) {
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
    let dash = dash_attr(st);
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
            symbol(s, st.shape, x_axis.map(p.0), y_axis.map(p.1), st.color);
        }
    }
}

/// The legend, in the column right of the panel.
fn render_legend(s: &mut String, lay: &Layout, panel: &Panel, top: f64) {
    let lx = lay.right + 10.0;
    let max_text = lay.legend_w - 52.0 + 1.0;
    for (si, ser) in panel.series.iter().enumerate() {
        let st = style(si);
        let ly = top + 12.0 + si as f64 * 20.0;
        let dash = dash_attr(&st);
        let _ = writeln!(
            s,
            "<path d=\"M{} {}h30\" stroke=\"{}\" stroke-width=\"1.6\"{dash} fill=\"none\"/>",
            fmt_px(lx),
            fmt_px(ly),
            st.color
        );
        if ser.markers {
            symbol(s, st.shape, lx + 15.0, ly, st.color);
        }
        let _ = writeln!(
            s,
            "<text class=\"legend\" x=\"{}\" y=\"{}\" dy=\"0.35em\" font-size=\"{LEGEND_SIZE}\">{}</text>",
            fmt_px(lx + 36.0),
            fmt_px(ly),
            xml_escape(&truncate_to_width(&ser.label, LEGEND_SIZE, max_text))
        );
    }
}

/// Marker labels above the top panel, with a short tick down to the frame.
fn render_notes(s: &mut String, lay: &Layout) {
    for n in &lay.notes {
        let y = lay.title_h + (n.row as f64 + 0.75) * MARKER_ROW;
        let (tx, anchor) = if n.anchor_end {
            (n.x - 3.0, "end")
        } else {
            (n.x + 3.0, "start")
        };
        let _ = writeln!(
            s,
            "<path d=\"M{x} {}V{}\" stroke=\"#333\" stroke-width=\"1\" stroke-dasharray=\"2,2\" fill=\"none\"/>",
            fmt_px(y - 9.0),
            fmt_px(lay.top0),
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
}
