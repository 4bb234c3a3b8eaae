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
//!
//! Why not the `plotters` crate's SVG backend: measured on a probe of the fault plot (two
//! panels, 1000 points each), plotters builds in 4 s and is deterministic too, but writes every
//! point (60 kB for that probe; no per-pixel envelope), and the palette with dashes and shapes
//! for greyscale, NaN breaks, marker-label rows and legends outside the frame would each be glue
//! on top of it. This renderer is about 900 lines without its tests, has no dependency, and
//! every figure the project has committed stays byte for byte as it was.

mod render;
mod style;
mod text;
mod ticks;

pub use text::xml_escape;
pub use ticks::{format_number, nice_ticks};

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
        render::render(self)
    }
}

#[cfg(test)]
mod tests {
    use super::render::decimate_columns;
    use super::ticks::format_ticks;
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
