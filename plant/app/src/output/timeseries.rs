//! `timeseries.csv`: the columns of a [`TimeRow`] and their text (docs/OUTPUTS.md).

use maglev_plant::observe::{RowLayout, TimeRow};
use std::fmt::Write as _;

/// How a column's value is written.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Text {
    /// Shortest round-trip decimal (`{}`).
    Plain,
    /// Shortest round-trip scientific (`{:e}`).
    Exp,
    /// A count or a flag, as an integer.
    Count,
}

use Text::{Count, Exp, Plain};

/// The car's columns, in the order of [`TimeRow::to_words`]'s words, and how each is written.
/// Span columns follow, five per recorded span j (scientific): `span{j}_uz_mid_m,
/// span{j}_az_mid_m_s2, span{j}_uy_mid_m, span{j}_uy_rel_mid_m, span{j}_ay_mid_m_s2`.
const CAR: [(&str, Text); maglev_plant::observe::CAR_WORDS] = [
    ("t_s", Plain),
    ("x_front_m", Plain),
    ("u_lc_m", Exp),
    ("theta_z_rad", Exp),
    ("u_vc_m", Exp),
    ("theta_y_rad", Exp),
    ("a_lc_m_s2", Exp),
    ("a_vc_m_s2", Exp),
    ("a_l_m_s2", Exp),
    ("a_v_m_s2", Exp),
    ("gap_z_min_m", Exp),
    ("gap_z_max_m", Exp),
    ("offset_y_min_m", Exp),
    ("offset_y_max_m", Exp),
    ("voltage_mean_v", Plain),
    ("current_mean_a", Plain),
    ("lateral_force_n", Plain),
    ("yaw_moment_nm", Plain),
    ("contact", Count),
    ("iterations", Count),
    ("residual_n", Exp),
    ("ug_support1_m", Exp),
];

/// The car's column names (docs/OUTPUTS.md).
pub fn car_columns() -> impl Iterator<Item = &'static str> {
    CAR.iter().map(|c| c.0)
}

/// The quantities of each recorded span, in column order.
pub const SPAN_QUANTITIES: [&str; 5] = [
    "uz_mid_m",
    "az_mid_m_s2",
    "uy_mid_m",
    "uy_rel_mid_m",
    "ay_mid_m_s2",
];

/// The quantities of each module of the module car, in column order (after the spans).
pub const MODULE_QUANTITIES: [&str; maglev_plant::observe::MODULE_WORDS] = [
    "z_m",
    "pitch_rad",
    "y_m",
    "a_z_m_s2",
    "a_y_m_s2",
    "gap_z_min_m",
    "gap_z_max_m",
];

/// The header line (with its newline) for rows carrying `record_spans`.
pub fn header(record_spans: &[usize]) -> String {
    header_of(&RowLayout {
        record_spans: record_spans.to_vec(),
        modules: 0,
    })
}

/// The header line (with its newline) for rows of `layout`: the car, the spans, the modules
/// (`module{m}_…`, m from 1 at the front).
pub fn header_of(layout: &RowLayout) -> String {
    let mut h = car_columns().collect::<Vec<_>>().join(",");
    for j in &layout.record_spans {
        for q in SPAN_QUANTITIES {
            let _ = write!(h, ",span{j}_{q}");
        }
    }
    for m in 1..=layout.modules {
        for q in MODULE_QUANTITIES {
            let _ = write!(h, ",module{m}_{q}");
        }
    }
    h.push('\n');
    h
}

/// Appends one row (with its newline), given as [`TimeRow::to_words`]'s words, to `line`.
pub fn format_words(words: &[f64], line: &mut String) {
    let texts = CAR.iter().map(|c| c.1).chain(std::iter::repeat(Exp));
    for (i, (&w, text)) in words.iter().zip(texts).enumerate() {
        if i > 0 {
            line.push(',');
        }
        let _ = match text {
            Plain => write!(line, "{w}"),
            Exp => write!(line, "{w:e}"),
            Count => write!(line, "{}", w as u64),
        };
    }
    line.push('\n');
}

/// Writes rows as they come: the header first, then each row formatted into one reused line.
pub struct CsvRows<W: std::io::Write> {
    out: W,
    line: String,
    words: Vec<f64>,
    row_words: usize,
}

impl<W: std::io::Write> CsvRows<W> {
    pub fn new(out: W, record_spans: &[usize]) -> std::io::Result<Self> {
        Self::of(
            out,
            &RowLayout {
                record_spans: record_spans.to_vec(),
                modules: 0,
            },
        )
    }

    /// Rows of `layout` (the module car's carry its modules after the spans).
    pub fn of(mut out: W, layout: &RowLayout) -> std::io::Result<Self> {
        out.write_all(header_of(layout).as_bytes())?;
        Ok(Self {
            out,
            line: String::with_capacity(1024),
            words: Vec::with_capacity(layout.words()),
            row_words: layout.words(),
        })
    }

    pub fn write(&mut self, row: &TimeRow) -> std::io::Result<()> {
        let mut words = std::mem::take(&mut self.words);
        words.clear();
        row.to_words(&mut words);
        let written = self.write_words(&words);
        self.words = words;
        written
    }

    /// Formats the whole rows in `words` ([`TimeRow::to_words`]'s, one after another).
    pub fn write_words(&mut self, words: &[f64]) -> std::io::Result<()> {
        for w in words.chunks_exact(self.row_words) {
            self.line.clear();
            format_words(w, &mut self.line);
            self.out.write_all(self.line.as_bytes())?;
        }
        Ok(())
    }

    pub fn into_inner(self) -> W {
        self.out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// docs/OUTPUTS.md lists the car columns the code writes, in the order it writes them.
    #[test]
    fn outputs_md_lists_the_car_columns_in_order() {
        let doc = std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../docs/OUTPUTS.md"
        ))
        .unwrap();
        let start = doc.find("### Car columns").unwrap();
        let table = &doc[start..doc[start..].find("\n### ").unwrap() + start];
        let listed: Vec<&str> = table
            .lines()
            .filter_map(|l| l.strip_prefix("| `"))
            .flat_map(|l| l.split(" |").next().unwrap().split(", "))
            .map(|c| c.trim_matches('`'))
            .collect();
        assert_eq!(listed, car_columns().collect::<Vec<_>>());
    }

    /// docs/OUTPUTS.md lists the module car's columns the code writes, in order.
    #[test]
    fn outputs_md_lists_the_module_columns_in_order() {
        let doc = std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../docs/OUTPUTS.md"
        ))
        .unwrap();
        let start = doc.find("### Module columns").unwrap();
        let table = &doc[start..doc[start..].find("\n### ").unwrap() + start];
        let listed: Vec<String> = table
            .lines()
            .filter_map(|l| l.strip_prefix("| `module{m}_"))
            .map(|l| l.split('`').next().unwrap().to_string())
            .collect();
        assert_eq!(listed, MODULE_QUANTITIES);
        let h = header_of(&RowLayout {
            record_spans: vec![1],
            modules: 2,
        });
        assert!(h.ends_with(",span1_ay_mid_m_s2,module1_z_m,module1_pitch_rad,module1_y_m,module1_a_z_m_s2,module1_a_y_m_s2,module1_gap_z_min_m,module1_gap_z_max_m,module2_z_m,module2_pitch_rad,module2_y_m,module2_a_z_m_s2,module2_a_y_m_s2,module2_gap_z_min_m,module2_gap_z_max_m\n"), "{h}");
    }

    /// A row's text: each column as its kind says, the spans in scientific notation.
    #[test]
    fn words_are_written_as_their_columns_say() {
        let mut words = vec![0.5, 12.0];
        words.extend([2e-2; 12]);
        words.extend([25.0, 13.5, -3001.66, 0.0, 1.0, 3.0, 1e-9, -0.0]);
        words.extend([f64::NAN, 1.5, 0.0, -1e-5, 2.0]);
        let mut line = String::new();
        format_words(&words, &mut line);
        let e = "2e-2,".repeat(12);
        assert_eq!(
            line,
            format!("0.5,12,{e}25,13.5,-3001.66,0,1,3,1e-9,-0e0,NaN,1.5e0,0e0,-1e-5,2e0\n")
        );
    }
}
