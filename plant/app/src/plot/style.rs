//! How series are told apart: colour (Okabe–Ito), dash pattern and marker shape.

use super::text::fmt_px;
use std::fmt::Write as _;

pub(super) const FONT: &str = "DejaVu Sans, Helvetica, Arial, sans-serif";
/// Okabe–Ito colour-blind-safe palette (yellow dropped: invisible on white).
pub(super) const COLORS: [&str; 7] = [
    "#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9", "#000000",
];
pub(super) const DASHES: [&str; 6] = ["", "8,4", "2,3", "10,3,2,3", "4,2", "14,3,2,3,2,3"];
pub(super) const SHAPES: usize = 7;
pub(super) const MAX_MARKERS: usize = 400;

pub(super) struct Style {
    pub color: &'static str,
    pub dash: &'static str,
    pub shape: usize,
}

pub(super) fn style(i: usize) -> Style {
    Style {
        color: COLORS[i % COLORS.len()],
        dash: DASHES[i % DASHES.len()],
        shape: i % SHAPES,
    }
}

/// A marker symbol of `shape` centred at (x, y).
pub(super) fn symbol(out: &mut String, shape: usize, x: f64, y: f64, color: &str) {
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
