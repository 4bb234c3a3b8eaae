//! Accelerograms: the formats the plant accepts, parsed from text, and the embedded record.
//!
//! Reading a file is the app's work (bounded by the file's size, regular files only); this
//! module parses text, so the physics library never touches the file system.
//!
//! # Record formats
//!
//! **PEER `.AT2`** (NGA strong-motion database): four header lines, then acceleration values,
//! any number a line, separated by whitespace (or commas). The third header line names the units:
//! `CM/S/S` (also `CM/S^2`, `CM/SEC/SEC`) or `GAL` means cm/s², `M/S/S` (or `M/S^2`) means m/s²,
//! anything else (normally `ACCELERATION TIME SERIES IN UNITS OF G`) means g. The fourth line
//! gives the number of points and the time step in either of the two styles found in the wild:
//!
//! ```text
//! NPTS=  18000, DT=   0.0050 SEC
//!    4096    0.0100    NPTS, DT
//! ```
//!
//! The number of values read must equal NPTS.
//!
//! **CSV** (anything not named `*.at2`): two columns, time (s) and acceleration, one sample a
//! row, separated by a comma and/or whitespace. `#` starts a comment, to the end of the line;
//! blank lines are skipped. An optional header row (the first non-comment row, recognised by a
//! non-numeric first field) names the columns; its second name gives the acceleration units:
//! `accel_g`, `accel_m_per_s2` or `accel_gal` (case-insensitive; the time column's name is free).
//! Without a header the acceleration is in g. The time column must increase with a uniform step
//! (each step within 1e-6 of the first, relative); the record's time step is the mean step, and
//! its first row is the record's t = 0 (a time column starting at 5 s is shifted to start at 0).
//!
//! ```text
//! time_s, accel_g
//! 0.000, 0.0012
//! 0.005, -0.0031
//! ```

/// Standard gravity, for converting records given in g (m/s²). The paper's own `g` (9.8) is for
/// weights; accelerograms in g are defined against standard gravity.
pub const STANDARD_GRAVITY_M_PER_S2: f64 = 9.80665;

/// Relative tolerance on the uniformity of a CSV time column.
const CSV_TIME_STEP_TOLERANCE: f64 = 1e-6;

/// A raw accelerogram: uniform time step, acceleration in m/s² (converted from g with 9.80665).
#[derive(Debug, Clone, PartialEq)]
pub struct Record {
    pub name: String,
    pub dt_s: f64,
    pub accel_m_per_s2: Vec<f64>,
}

/// A problem in an accelerogram's text. `file` is the name given to the parser (the path, when the
/// app read a file); line numbers count from 1.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    #[error("{file}: file is empty: expected an accelerogram")]
    Empty { file: String },
    #[error("{file}: has {found} line(s): expected 4 header lines before the data (PEER .AT2)")]
    MissingHeader { file: String, found: usize },
    #[error(
        "{file}: line 4: expected a positive whole number of points (`NPTS= 18000, DT= 0.005 \
         SEC` or `18000 0.005 NPTS, DT`), found {}",
        maglev_shared::units::quote(found)
    )]
    BadNpts { file: String, found: String },
    #[error(
        "{file}: line 4: expected the time step (`NPTS= 18000, DT= 0.005 SEC` or \
         `18000 0.005 NPTS, DT`), found {}",
        maglev_shared::units::quote(found)
    )]
    BadDt { file: String, found: String },
    #[error("{file}: line 4: expected a positive time step, found DT = {dt}")]
    NonPositiveDt { file: String, dt: f64 },
    #[error(
        "{file}: line {line}: expected a number, found {}",
        maglev_shared::units::quote(token)
    )]
    BadValue {
        file: String,
        line: usize,
        token: String,
    },
    #[error(
        "{file}: line {line}: expected a finite number, found {}",
        maglev_shared::units::quote(token)
    )]
    NonFiniteValue {
        file: String,
        line: usize,
        token: String,
    },
    #[error("{file}: header says NPTS = {npts}, but {bytes} bytes can hold at most {room} values")]
    NptsBeyondText {
        file: String,
        npts: usize,
        bytes: usize,
        room: usize,
    },
    #[error("{file}: header says NPTS = {npts}, but the file holds {found} values")]
    CountMismatch {
        file: String,
        npts: usize,
        found: usize,
    },
    #[error("{file}: line {line}: expected 2 columns (time, acceleration), found {found}")]
    ColumnCount {
        file: String,
        line: usize,
        found: usize,
    },
    #[error(
        "{file}: line {line}: expected the acceleration column to be named accel_g, \
         accel_m_per_s2 or accel_gal, found {}",
        maglev_shared::units::quote(found)
    )]
    UnknownUnits {
        file: String,
        line: usize,
        found: String,
    },
    #[error("{file}: holds {found} data row(s): expected at least 2 to give the time step")]
    TooFewRows { file: String, found: usize },
    #[error("{file}: line {line}: expected time to increase, found {found} s after {previous} s")]
    TimeNotIncreasing {
        file: String,
        line: usize,
        previous: f64,
        found: f64,
    },
    #[error(
        "{file}: line {line}: expected a uniform time step of {expected} s, found a step of \
         {found} s"
    )]
    NonUniformTime {
        file: String,
        line: usize,
        expected: f64,
        found: f64,
    },
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum AccelUnit {
    G,
    Gal,
    MetrePerS2,
}

impl AccelUnit {
    fn to_m_per_s2(self) -> f64 {
        match self {
            Self::G => STANDARD_GRAVITY_M_PER_S2,
            Self::Gal => 0.01,
            Self::MetrePerS2 => 1.0,
        }
    }

    /// Units named by a PEER header line; g unless it says otherwise.
    fn from_at2_header(line: &str) -> Self {
        let compact: String = line
            .chars()
            .filter(|c| !c.is_whitespace())
            .map(|c| c.to_ascii_uppercase())
            .collect();
        let says = |forms: &[&str]| forms.iter().any(|f| compact.contains(f));
        // Test cm before m: "CM/S/S" contains "M/S/S".
        if says(&[
            "CM/S/S",
            "CM/S^2",
            "CM/S2",
            "CM/S**2",
            "CM/SEC/SEC",
            "CM/SEC^2",
        ]) || line
            .split(|c: char| !c.is_ascii_alphabetic())
            .any(|w| w.eq_ignore_ascii_case("gal") || w.eq_ignore_ascii_case("gals"))
        {
            Self::Gal
        } else if says(&["M/S/S", "M/S^2", "M/S2", "M/S**2", "M/SEC/SEC", "M/SEC^2"]) {
            Self::MetrePerS2
        } else {
            Self::G
        }
    }

    fn from_csv_column(name: &str) -> Option<Self> {
        let name = name.trim_matches(|c| c == '"' || c == '\'');
        [
            ("accel_g", Self::G),
            ("accel_gal", Self::Gal),
            ("accel_m_per_s2", Self::MetrePerS2),
        ]
        .into_iter()
        .find(|(n, _)| name.eq_ignore_ascii_case(n))
        .map(|(_, u)| u)
    }
}

fn fields(line: &str) -> impl Iterator<Item = &str> {
    line.split(|c: char| c.is_whitespace() || c == ',')
        .filter(|s| !s.is_empty())
}

/// A number as written in a record; Fortran `D` exponents are accepted.
fn parse_number(token: &str) -> Option<f64> {
    token
        .parse::<f64>()
        .ok()
        .or_else(|| token.replace(['D', 'd'], "E").parse::<f64>().ok())
}

fn parse_value(token: &str, file: &str, line: usize) -> Result<f64, RecordError> {
    match parse_number(token) {
        Some(x) if x.is_finite() => Ok(x),
        Some(_) => Err(RecordError::NonFiniteValue {
            file: file.to_owned(),
            line,
            token: token.to_owned(),
        }),
        None => Err(RecordError::BadValue {
            file: file.to_owned(),
            line,
            token: token.to_owned(),
        }),
    }
}

/// NPTS and DT from the fourth `.AT2` header line, in either style.
fn parse_npts_dt(line: &str, file: &str) -> Result<(usize, f64), RecordError> {
    let tokens: Vec<&str> = line
        .split(|c: char| c.is_whitespace() || c == ',' || c == '=')
        .filter(|s| !s.is_empty())
        .collect();
    let after = |key: &str| {
        tokens
            .iter()
            .position(|t| t.eq_ignore_ascii_case(key))
            .and_then(|i| tokens.get(i + 1).copied())
    };
    let (npts_tok, dt_tok) = match tokens.first() {
        Some(first) if parse_number(first).is_some() => (Some(*first), tokens.get(1).copied()),
        _ => (after("NPTS"), after("DT")),
    };
    let npts = npts_tok
        .and_then(|t| t.parse::<usize>().ok())
        .filter(|&n| n > 0)
        .ok_or_else(|| RecordError::BadNpts {
            file: file.to_owned(),
            found: npts_tok.unwrap_or(line.trim()).to_owned(),
        })?;
    // "0.0050SEC" occurs when the unit is written without a space.
    let dt = dt_tok
        .map(|t| t.trim_end_matches(|c: char| c.is_ascii_alphabetic()))
        .and_then(parse_number)
        .ok_or_else(|| RecordError::BadDt {
            file: file.to_owned(),
            found: dt_tok.unwrap_or(line.trim()).to_owned(),
        })?;
    if !(dt.is_finite() && dt > 0.0) {
        return Err(RecordError::NonPositiveDt {
            file: file.to_owned(),
            dt,
        });
    }
    Ok((npts, dt))
}

/// Parses a PEER `.AT2` accelerogram; `name` names the record and appears in errors.
pub fn parse_at2(text: &str, name: &str) -> Result<Record, RecordError> {
    if text.trim().is_empty() {
        return Err(RecordError::Empty {
            file: name.to_owned(),
        });
    }
    let mut lines = text.lines();
    let mut header = [""; 4];
    for (i, slot) in header.iter_mut().enumerate() {
        *slot = lines.next().ok_or_else(|| RecordError::MissingHeader {
            file: name.to_owned(),
            found: i,
        })?;
    }
    let unit = AccelUnit::from_at2_header(header[2]);
    let (npts, dt) = parse_npts_dt(header[3], name)?;
    // Every value takes at least two bytes (a digit and a separator): a header promising more
    // than the text can hold is wrong, and must not size an allocation.
    let room = text.len() / 2;
    if npts > room {
        return Err(RecordError::NptsBeyondText {
            file: name.to_owned(),
            npts,
            bytes: text.len(),
            room,
        });
    }
    let scale = unit.to_m_per_s2();
    let mut accel = Vec::with_capacity(npts);
    for (i, line) in lines.enumerate() {
        for token in fields(line) {
            accel.push(parse_value(token, name, i + 5)? * scale);
        }
    }
    if accel.len() != npts {
        return Err(RecordError::CountMismatch {
            file: name.to_owned(),
            npts,
            found: accel.len(),
        });
    }
    Ok(Record {
        name: name.to_owned(),
        dt_s: dt,
        accel_m_per_s2: accel,
    })
}

/// Parses a two-column CSV accelerogram (format in the module docs); `name` appears in errors.
pub fn parse_csv(text: &str, name: &str) -> Result<Record, RecordError> {
    let mut unit = AccelUnit::G;
    let mut seen_content = false;
    let mut accel = Vec::new();
    let (mut t_first, mut t_prev, mut step0) = (0.0, 0.0, 0.0);
    for (i, raw) in text.lines().enumerate() {
        let line = i + 1;
        let content = raw.split('#').next().unwrap_or("").trim();
        if content.is_empty() {
            continue;
        }
        let cols: Vec<&str> = fields(content).collect();
        if cols.len() != 2 {
            return Err(RecordError::ColumnCount {
                file: name.to_owned(),
                line,
                found: cols.len(),
            });
        }
        if !seen_content && parse_number(cols[0]).is_none() {
            seen_content = true;
            unit =
                AccelUnit::from_csv_column(cols[1]).ok_or_else(|| RecordError::UnknownUnits {
                    file: name.to_owned(),
                    line,
                    found: cols[1].to_owned(),
                })?;
            continue;
        }
        seen_content = true;
        let t = parse_value(cols[0], name, line)?;
        let a = parse_value(cols[1], name, line)?;
        match accel.len() {
            0 => t_first = t,
            n => {
                let step = t - t_prev;
                if step <= 0.0 {
                    return Err(RecordError::TimeNotIncreasing {
                        file: name.to_owned(),
                        line,
                        previous: t_prev,
                        found: t,
                    });
                }
                if n == 1 {
                    step0 = step;
                } else if (step - step0).abs() > CSV_TIME_STEP_TOLERANCE * step0 {
                    return Err(RecordError::NonUniformTime {
                        file: name.to_owned(),
                        line,
                        expected: step0,
                        found: step,
                    });
                }
            }
        }
        t_prev = t;
        accel.push(a);
    }
    if !seen_content {
        return Err(RecordError::Empty {
            file: name.to_owned(),
        });
    }
    if accel.len() < 2 {
        return Err(RecordError::TooFewRows {
            file: name.to_owned(),
            found: accel.len(),
        });
    }
    // The mean step averages out the rounding of the printed times.
    let dt = (t_prev - t_first) / (accel.len() - 1) as f64;
    let scale = unit.to_m_per_s2();
    for a in &mut accel {
        *a *= scale;
    }
    Ok(Record {
        name: name.to_owned(),
        dt_s: dt,
        accel_m_per_s2: accel,
    })
}

/// Parses a record named `name`: PEER `.AT2` if the name ends in `.at2` (any case), CSV otherwise.
pub fn parse(text: &str, name: &str) -> Result<Record, RecordError> {
    let is_at2 = std::path::Path::new(name)
        .extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("at2"));
    if is_at2 {
        parse_at2(text, name)
    } else {
        parse_csv(text, name)
    }
}

const EMBEDDED_CHICHI_AT2: &str = include_str!("../../data/ground-motions/CHICHI_CHY101-N.AT2");

/// The Chi-Chi CHY101-N record compiled into the binary.
pub fn embedded_chichi() -> Record {
    // The text is fixed at compile time and covered by a test, so failure is a build defect.
    parse_at2(EMBEDDED_CHICHI_AT2, "CHICHI_CHY101-N")
        .expect("embedded CHICHI_CHY101-N.AT2 is a valid PEER record")
}

#[cfg(test)]
mod tests {
    use super::*;

    const G: f64 = STANDARD_GRAVITY_M_PER_S2;

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol
    }

    fn at2(line3: &str, line4: &str, data: &str) -> String {
        format!("PEER NGA STRONG MOTION DATABASE RECORD\nTest record\n{line3}\n{line4}\n{data}")
    }

    const UNITS_G: &str = "ACCELERATION TIME SERIES IN UNITS OF G";

    // ---- .AT2 parsing ----

    #[test]
    fn at2_npts_equals_style() {
        let text = at2(
            UNITS_G,
            "NPTS=      7, DT=   0.0050 SEC",
            " -3.7740900E-06  1.0000000E-01 -2.0E-01  0.0  5.0E-02\n  1.0E-02 -1.0E-02\n",
        );
        let r = parse_at2(&text, "x").expect("valid record");
        assert_eq!(r.name, "x");
        assert_eq!(r.dt_s, 0.005);
        assert_eq!(r.accel_m_per_s2.len(), 7);
        assert_eq!(r.accel_m_per_s2[0], -3.77409e-6 * G);
        assert_eq!(r.accel_m_per_s2[2], -0.2 * G);
        assert_eq!(r.accel_m_per_s2[6], -0.01 * G);
    }

    #[test]
    fn at2_numbers_first_style() {
        let text = at2(UNITS_G, "   4    0.0100    NPTS, DT", "0.1 0.2\n0.3 0.4\n");
        let r = parse_at2(&text, "x").expect("valid record");
        assert_eq!(r.dt_s, 0.01);
        assert_eq!(r.accel_m_per_s2, vec![0.1 * G, 0.2 * G, 0.3 * G, 0.4 * G]);
    }

    #[test]
    fn at2_header_variants() {
        for line4 in [
            "NPTS=3, DT=.0050 SEC",
            "NPTS = 3 , DT = 0.0050SEC",
            "npts=  3, dt=   5.0E-03 sec",
            "3 0.005 NPTS, DT",
        ] {
            let r = parse_at2(&at2(UNITS_G, line4, "1 2 3"), "x")
                .unwrap_or_else(|e| panic!("{line4}: {e}"));
            assert_eq!(r.dt_s, 0.005, "{line4}");
            assert_eq!(r.accel_m_per_s2.len(), 3, "{line4}");
        }
    }

    #[test]
    fn at2_crlf_short_final_line_and_trailing_blanks() {
        let text = "PEER\r\nrec\r\nACCELERATION TIME SERIES IN UNITS OF G\r\n\
                    NPTS=      6, DT=   0.0200 SEC\r\n\
                    \x20 1.0E-01  2.0E-01  3.0E-01  4.0E-01  5.0E-01\r\n\
                    \x20-6.0E-01\r\n\r\n   \r\n";
        let r = parse_at2(text, "crlf").expect("valid record");
        assert_eq!(r.dt_s, 0.02);
        assert_eq!(r.accel_m_per_s2.len(), 6);
        assert_eq!(r.accel_m_per_s2[5], -0.6 * G);
    }

    #[test]
    fn at2_units_conversion() {
        let data = "100.0 -50.0";
        let cases = [
            ("ACCELERATION TIME SERIES IN UNITS OF CM/S/S", 1.0, -0.5),
            ("ACCELERATION IN cm/sec/sec", 1.0, -0.5),
            ("UNITS: GAL", 1.0, -0.5),
            ("ACCELERATION TIME SERIES IN UNITS OF M/S/S", 100.0, -50.0),
            (UNITS_G, 100.0 * G, -50.0 * G),
            ("SOMETHING ELSE ENTIRELY", 100.0 * G, -50.0 * G),
        ];
        for (line3, a0, a1) in cases {
            let r = parse_at2(&at2(line3, "NPTS= 2, DT= 0.01", data), "u").expect("valid");
            assert!(close(r.accel_m_per_s2[0], a0, 1e-12), "{line3}");
            assert!(close(r.accel_m_per_s2[1], a1, 1e-12), "{line3}");
        }
    }

    #[test]
    fn at2_count_mismatch_names_both_numbers() {
        let e = parse_at2(
            &at2(UNITS_G, "NPTS=  18, DT= 0.005", "1 2 3\n4 5"),
            "short.at2",
        )
        .unwrap_err();
        assert!(
            matches!(
                e,
                RecordError::CountMismatch {
                    npts: 18,
                    found: 5,
                    ..
                }
            ),
            "{e:?}"
        );
        let msg = e.to_string();
        assert!(
            msg.contains("short.at2") && msg.contains("18") && msg.contains('5'),
            "{msg}"
        );
    }

    #[test]
    fn at2_bad_token_names_line_and_token() {
        let e = parse_at2(
            &at2(UNITS_G, "NPTS= 4, DT= 0.005", "1 2\n3 4.5.6"),
            "bad.at2",
        )
        .unwrap_err();
        assert!(matches!(e, RecordError::BadValue { line: 6, .. }), "{e:?}");
        let msg = e.to_string();
        assert!(
            msg.contains("bad.at2") && msg.contains("line 6") && msg.contains("`4.5.6`"),
            "{msg}"
        );
        let e = parse_at2(&at2(UNITS_G, "NPTS= 2, DT= 0.005", "1 NaN"), "nan").unwrap_err();
        assert!(
            matches!(e, RecordError::NonFiniteValue { line: 5, .. }),
            "{e:?}"
        );
    }

    #[test]
    fn at2_malformed_headers() {
        let e = parse_at2("", "empty.at2").unwrap_err();
        assert!(matches!(e, RecordError::Empty { .. }), "{e:?}");
        assert!(e.to_string().contains("empty.at2"));
        assert!(matches!(
            parse_at2(" \n\r\n ", "blank").unwrap_err(),
            RecordError::Empty { .. }
        ));

        let e = parse_at2("PEER\nrec\nUNITS OF G\n", "h").unwrap_err();
        assert!(
            matches!(e, RecordError::MissingHeader { found: 3, .. }),
            "{e:?}"
        );
        assert!(e.to_string().contains("4 header lines"));

        let e = parse_at2(&at2(UNITS_G, "NPTS= many, DT= 0.005", "1"), "h").unwrap_err();
        assert!(
            matches!(&e, RecordError::BadNpts { found, .. } if found == "many"),
            "{e:?}"
        );
        assert!(e.to_string().contains("line 4"));

        let e = parse_at2(&at2(UNITS_G, "NPTS= 1, DT= fast", "1"), "h").unwrap_err();
        assert!(
            matches!(&e, RecordError::BadDt { found, .. } if found == "fast"),
            "{e:?}"
        );

        let e = parse_at2(&at2(UNITS_G, "NPTS= 1", "1"), "h").unwrap_err();
        assert!(matches!(e, RecordError::BadDt { .. }), "{e:?}");

        let e = parse_at2(&at2(UNITS_G, "no numbers here", "1"), "h").unwrap_err();
        assert!(matches!(e, RecordError::BadNpts { .. }), "{e:?}");

        for dt in ["0.0", "-0.005"] {
            let line4 = format!("NPTS= 1, DT= {dt}");
            let e = parse_at2(&at2(UNITS_G, &line4, "1"), "h").unwrap_err();
            assert!(matches!(e, RecordError::NonPositiveDt { .. }), "{e:?}");
        }
    }

    // ---- CSV parsing ----

    #[test]
    fn csv_without_header_is_g() {
        let text = "# a comment line\n0.0, 0.1\n0.01,0.2 # trailing comment\n\n0.02 -0.3\n";
        let r = parse_csv(text, "n.csv").expect("valid");
        assert!(close(r.dt_s, 0.01, 1e-15));
        assert_eq!(r.accel_m_per_s2, vec![0.1 * G, 0.2 * G, -0.3 * G]);
    }

    #[test]
    fn csv_header_units() {
        for (col, factor) in [
            ("accel_g", G),
            ("accel_m_per_s2", 1.0),
            ("ACCEL_GAL", 0.01),
            ("\"accel_gal\"", 0.01),
        ] {
            let text = format!("time_s, {col}\r\n5.0, 2.0\r\n5.5, -4.0\r\n6.0, 1.0\r\n");
            let r = parse_csv(&text, "h.csv").unwrap_or_else(|e| panic!("{col}: {e}"));
            assert!(close(r.dt_s, 0.5, 1e-15), "{col}");
            assert_eq!(
                r.accel_m_per_s2,
                vec![2.0 * factor, -4.0 * factor, 1.0 * factor],
                "{col}"
            );
        }
    }

    #[test]
    fn csv_errors_name_the_line() {
        let e = parse_csv("time_s,accel_g\n0,1\n0.01,1\n0.02,1\n0.04,1\n", "gap.csv").unwrap_err();
        assert!(
            matches!(e, RecordError::NonUniformTime { line: 5, .. }),
            "{e:?}"
        );
        let msg = e.to_string();
        assert!(msg.contains("gap.csv") && msg.contains("line 5"), "{msg}");

        let e = parse_csv("0,1\n0.01,1\n0.01,1\n", "dup.csv").unwrap_err();
        assert!(
            matches!(e, RecordError::TimeNotIncreasing { line: 3, .. }),
            "{e:?}"
        );

        let e = parse_csv("0,1\n0.01,1\n0.005,1\n", "back.csv").unwrap_err();
        assert!(
            matches!(e, RecordError::TimeNotIncreasing { line: 3, .. }),
            "{e:?}"
        );

        let e = parse_csv("time_s, accel_ft\n0,1\n1,2\n", "u.csv").unwrap_err();
        assert!(
            matches!(&e, RecordError::UnknownUnits { line: 1, found, .. } if found == "accel_ft"),
            "{e:?}"
        );

        let e = parse_csv("0,1\n0.01,1,7\n", "c.csv").unwrap_err();
        assert!(
            matches!(
                e,
                RecordError::ColumnCount {
                    line: 2,
                    found: 3,
                    ..
                }
            ),
            "{e:?}"
        );

        let e = parse_csv("0,1\n0.01,x\n", "v.csv").unwrap_err();
        assert!(matches!(&e, RecordError::BadValue { line: 2, token, .. } if token == "x"));

        let e = parse_csv("time_s,accel_g\n0,1\n", "one.csv").unwrap_err();
        assert!(
            matches!(e, RecordError::TooFewRows { found: 1, .. }),
            "{e:?}"
        );

        let e = parse_csv("# only a comment\n\n", "e.csv").unwrap_err();
        assert!(matches!(e, RecordError::Empty { .. }), "{e:?}");

        // A header is only recognised as the first row.
        let e = parse_csv("0,1\ntime_s,accel_g\n", "late.csv").unwrap_err();
        assert!(matches!(e, RecordError::BadValue { line: 2, .. }), "{e:?}");
    }

    #[test]
    fn csv_tolerates_printed_rounding_of_time() {
        // Steps of 0.005 printed with 6 decimals: well inside the 1e-6 relative tolerance.
        let text: String = (0..2000)
            .map(|i| format!("{:.6},{}\n", i as f64 * 0.005, (i % 7) as f64))
            .collect();
        let r = parse_csv(&text, "long.csv").expect("uniform within tolerance");
        assert!(close(r.dt_s, 0.005, 1e-15));
        assert_eq!(r.accel_m_per_s2.len(), 2000);
    }

    // ---- files ----

    fn manifest_path(rel: &str) -> std::path::PathBuf {
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(rel)
    }

    #[test]
    fn an_npts_beyond_the_text_is_refused_before_any_allocation() {
        for npts in ["1000000000000", "10000000000000000000"] {
            let text = at2(
                "UNITS OF G",
                &format!("NPTS= {npts}, DT= 0.01 SEC"),
                "0.1 0.2\n",
            );
            let e = parse_at2(&text, "huge.AT2").unwrap_err();
            assert!(matches!(e, RecordError::NptsBeyondText { .. }), "{e}");
            assert!(e.to_string().contains("can hold at most"), "{e}");
        }
    }

    #[test]
    fn parse_dispatches_by_extension() {
        let at2 = parse(
            "PEER\nx\nACCELERATION TIME SERIES IN UNITS OF G\n2 0.01 NPTS, DT\n0.1 0.2\n",
            "a/b.At2",
        )
        .expect("an AT2 by its extension");
        assert_eq!(at2.accel_m_per_s2.len(), 2);
        let csv = parse("0, 0.1\n0.01, 0.2\n", "pulse.txt").expect("anything else is CSV");
        assert!(close(csv.dt_s, 0.01, 1e-15));
    }

    #[test]
    fn embedded_chichi_matches_readme_and_data_file() {
        let r = embedded_chichi();
        assert_eq!(r.accel_m_per_s2.len(), 18000);
        assert_eq!(r.dt_s, 0.005);
        let pga_g = r.accel_m_per_s2.iter().fold(0.0_f64, |m, a| m.max(a.abs())) / G;
        assert!((pga_g - 0.440).abs() <= 0.01 * 0.440, "raw PGA {pga_g} g");
        maglev_shared::docs::assert_measured(
            "excitation",
            "embedded record: 18 000 points, 0.005 s, raw PGA 0.440 g",
            &format!("raw PGA {pga_g:.4} g"),
        );
        let path = manifest_path("data/ground-motions/CHICHI_CHY101-N.AT2");
        let from_file = parse(
            &std::fs::read_to_string(&path).unwrap(),
            "CHICHI_CHY101-N.AT2",
        )
        .expect("data file parses");
        assert_eq!(from_file.accel_m_per_s2, r.accel_m_per_s2);
    }
}
