//! `timeseries.csv`: the columns of a [`TimeRow`] and their text (docs/OUTPUTS.md).

use maglev_plant::observe::TimeRow;
use std::fmt::Write as _;

/// The car's columns. Span columns follow, five per recorded span j: `span{j}_uz_mid_m,
/// span{j}_az_mid_m_s2, span{j}_uy_mid_m, span{j}_uy_rel_mid_m, span{j}_ay_mid_m_s2`.
pub const CAR_COLUMNS: &[&str] = &[
    "t_s",
    "x_front_m",
    "u_lc_m",
    "theta_z_rad",
    "u_vc_m",
    "theta_y_rad",
    "a_lc_m_s2",
    "a_vc_m_s2",
    "a_l_m_s2",
    "a_v_m_s2",
    "gap_z_min_m",
    "gap_z_max_m",
    "offset_y_min_m",
    "offset_y_max_m",
    "voltage_mean_v",
    "current_mean_a",
    "lateral_force_n",
    "yaw_moment_nm",
    "contact",
    "iterations",
    "residual_n",
    "ug_support1_m",
];

/// The quantities of each recorded span, in column order.
pub const SPAN_QUANTITIES: [&str; 5] = [
    "uz_mid_m",
    "az_mid_m_s2",
    "uy_mid_m",
    "uy_rel_mid_m",
    "ay_mid_m_s2",
];

/// The header line (with its newline) for rows carrying `record_spans`.
pub fn header(record_spans: &[usize]) -> String {
    let mut h = CAR_COLUMNS.join(",");
    for j in record_spans {
        for q in SPAN_QUANTITIES {
            let _ = write!(h, ",span{j}_{q}");
        }
    }
    h.push('\n');
    h
}

/// Appends one row (with its newline) to `line`.
pub fn format_row(row: &TimeRow, line: &mut String) {
    let r = &row.reading;
    let _ = write!(
        line,
        "{},{},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{},{},{},{},{},{},{:e},{:e}",
        row.t_s,
        row.x_front_m,
        row.car_u[0],
        row.car_u[1],
        row.car_u[2],
        row.car_u[3],
        row.a_lc_m_s2,
        row.a_vc_m_s2,
        r.a_l,
        r.a_v,
        r.gap_z_min,
        r.gap_z_max,
        r.offset_y_min,
        r.offset_y_max,
        r.voltage_mean,
        r.current_mean,
        row.lateral_force_n,
        row.yaw_moment_nm,
        u8::from(r.contact),
        row.step.iterations,
        row.step.residual_n,
        row.ug_support1_m,
    );
    for m in &row.spans {
        let _ = write!(
            line,
            ",{:e},{:e},{:e},{:e},{:e}",
            m.uz, m.az, m.uy, m.uy_rel, m.ay
        );
    }
    line.push('\n');
}

/// Writes rows as they come: the header first, then each row formatted into one reused line.
pub struct CsvRows<W: std::io::Write> {
    out: W,
    line: String,
}

impl<W: std::io::Write> CsvRows<W> {
    pub fn new(mut out: W, record_spans: &[usize]) -> std::io::Result<Self> {
        out.write_all(header(record_spans).as_bytes())?;
        Ok(Self {
            out,
            line: String::with_capacity(1024),
        })
    }

    pub fn write(&mut self, row: &TimeRow) -> std::io::Result<()> {
        self.line.clear();
        format_row(row, &mut self.line);
        self.out.write_all(self.line.as_bytes())
    }

    pub fn into_inner(self) -> W {
        self.out
    }
}

/// Rows arriving as raw words ([`TimeRow::to_words`]), formatted as they come: the time history
/// the real-time loop spools to its writer thread.
pub struct CsvWords<W: std::io::Write> {
    rows: CsvRows<W>,
    row: TimeRow,
}

impl<W: std::io::Write> CsvWords<W> {
    pub fn new(out: W, record_spans: &[usize]) -> std::io::Result<Self> {
        Ok(Self {
            rows: CsvRows::new(out, record_spans)?,
            row: TimeRow {
                spans: vec![Default::default(); record_spans.len()],
                ..TimeRow::default()
            },
        })
    }

    /// Formats the whole rows in `words`.
    pub fn write_words(&mut self, words: &[f64]) -> std::io::Result<()> {
        let n = TimeRow::word_count(self.row.spans.len());
        for w in words.chunks_exact(n) {
            self.row.read_words(w);
            self.rows.write(&self.row)?;
        }
        Ok(())
    }

    pub fn into_inner(self) -> W {
        self.rows.into_inner()
    }
}
