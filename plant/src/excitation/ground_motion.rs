//! Seismic ground motion: reading accelerograms, baseline correction, integration and scaling.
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
//!
//! # Ground motion
//!
//! Acceleration is taken as linear between samples; velocity and displacement are its exact
//! integrals (quadratic and cubic within a sample interval), so d'' = a holds exactly and the
//! ground starts at rest (d = v = 0) at t = 0.
//!
//! **Baseline correction.** From the raw displacement we subtract its least-squares fit by
//! p(t) = c2·t² + c3·t³ over the whole record, which amounts to subtracting p''(t) = 2c2 + 6c3·t
//! from the acceleration. An offset or linear drift in the recorded acceleration (pre-event
//! offset, instrument tilt, digitisation) grows into a quadratic or cubic displacement drift that,
//! over a record of a minute or more, dwarfs the true support displacement driving the guideway;
//! this fit removes exactly such trends. (PEER records are already processed, and on them it
//! changes the peaks by well under 1 %; it matters for raw CSV input.) The polynomial has
//! p(0) = p'(0) = 0, so the ground still starts at rest, and p'' is linear in t, so the corrected
//! acceleration stays piecewise linear and the corrected (a, v, d) remain exact integrals of one
//! another. The correction does not force the final
//! velocity to zero: what is left is reported by [`GroundMotion::residual_end_velocity`], and past
//! the end of the record the ground holds its final displacement at rest.

use std::path::Path;

/// Standard gravity, for converting records given in g (m/s²). The paper's own `g` (9.8) is for
/// weights; accelerograms in g are defined against standard gravity.
pub const STANDARD_GRAVITY_M_PER_S2: f64 = 9.80665;

/// Relative tolerance on the uniformity of a CSV time column.
const CSV_TIME_STEP_TOLERANCE: f64 = 1e-6;

/// A corrected record whose largest acceleration is below this fraction of the raw one had no
/// motion beyond the removed trend (e.g. a constant acceleration): scaling it would amplify noise.
const RESIDUAL_MOTION_FLOOR: f64 = 1e-9;

/// A raw accelerogram: uniform time step, acceleration in m/s² (converted from g with 9.80665).
#[derive(Debug, Clone, PartialEq)]
pub struct Record {
    pub name: String,
    pub dt_s: f64,
    pub accel_m_per_s2: Vec<f64>,
}

/// A problem reading an accelerogram. `file` is the name given to the parser (the path, for
/// [`read_record`]); line numbers count from 1.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    #[error("{file}: cannot read: {source}")]
    Io {
        file: String,
        #[source]
        source: std::io::Error,
    },
    #[error("{file}: file is empty: expected an accelerogram")]
    Empty { file: String },
    #[error("{file}: has {found} line(s): expected 4 header lines before the data (PEER .AT2)")]
    MissingHeader { file: String, found: usize },
    #[error(
        "{file}: line 4: expected a positive whole number of points (`NPTS= 18000, DT= 0.005 \
         SEC` or `18000 0.005 NPTS, DT`), found `{found}`"
    )]
    BadNpts { file: String, found: String },
    #[error(
        "{file}: line 4: expected the time step (`NPTS= 18000, DT= 0.005 SEC` or \
         `18000 0.005 NPTS, DT`), found `{found}`"
    )]
    BadDt { file: String, found: String },
    #[error("{file}: line 4: expected a positive time step, found DT = {dt}")]
    NonPositiveDt { file: String, dt: f64 },
    #[error("{file}: line {line}: expected a number, found `{token}`")]
    BadValue {
        file: String,
        line: usize,
        token: String,
    },
    #[error("{file}: line {line}: expected a finite number, found `{token}`")]
    NonFiniteValue {
        file: String,
        line: usize,
        token: String,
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
         accel_m_per_s2 or accel_gal, found `{found}`"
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

/// A record that cannot be made into a ground motion, or a bad scaling target.
#[derive(Debug, thiserror::Error)]
pub enum GroundMotionError {
    #[error("PGA must be finite, got {pga}")]
    NonFinitePga { pga: f64 },
    #[error("PGA must not be negative, got {pga} m/s²")]
    NegativePga { pga: f64 },
    #[error("record `{name}`: time step must be finite and positive, got {dt} s")]
    InvalidTimeStep { name: String, dt: f64 },
    #[error("record `{name}`: has {found} sample(s), at least 3 are needed")]
    TooFewSamples { name: String, found: usize },
    #[error("record `{name}`: sample {index} is not finite")]
    NonFiniteSample { name: String, index: usize },
    #[error("record `{name}`: acceleration is zero throughout; there is no motion to scale")]
    AllZero { name: String },
    #[error(
        "record `{name}`: nothing is left after baseline correction (the record is a pure \
         constant or linear acceleration trend)"
    )]
    NoMotionAfterCorrection { name: String },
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

/// Reads .AT2 (by extension, case-insensitive) or CSV (anything else), naming the path in errors.
pub fn read_record(path: &Path) -> Result<Record, RecordError> {
    let name = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|source| RecordError::Io {
        file: name.clone(),
        source,
    })?;
    let is_at2 = path
        .extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("at2"));
    if is_at2 {
        parse_at2(&text, &name)
    } else {
        parse_csv(&text, &name)
    }
}

const EMBEDDED_CHICHI_AT2: &str = include_str!("../../data/ground-motions/CHICHI_CHY101-N.AT2");

/// The Chi-Chi CHY101-N record compiled into the binary.
pub fn embedded_chichi() -> Record {
    // The text is fixed at compile time and covered by a test, so failure is a build defect.
    parse_at2(EMBEDDED_CHICHI_AT2, "CHICHI_CHY101-N")
        .expect("embedded CHICHI_CHY101-N.AT2 is a valid PEER record")
}

/// Ground displacement, velocity and acceleration at one instant.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct GroundSample {
    pub disp_m: f64,
    pub vel_m_per_s: f64,
    pub acc_m_per_s2: f64,
}

/// State at a sample point and the acceleration slope (jerk) of the interval that starts there.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct Knot {
    d: f64,
    v: f64,
    a: f64,
    jerk: f64,
}

impl Knot {
    /// The exact integral of the interval's linear acceleration, τ after the knot.
    #[inline]
    fn at(&self, tau: f64) -> GroundSample {
        GroundSample {
            disp_m: self.d + tau * (self.v + tau * (0.5 * self.a + tau * (self.jerk / 6.0))),
            vel_m_per_s: self.v + tau * (self.a + tau * (0.5 * self.jerk)),
            acc_m_per_s2: self.a + tau * self.jerk,
        }
    }
}

/// Knots of the exact integral of a piecewise-linear acceleration, starting at rest.
fn integrate(accel: &[f64], dt: f64) -> Vec<Knot> {
    let mut knots = Vec::with_capacity(accel.len());
    let (mut d, mut v) = (0.0, 0.0);
    for (i, &a) in accel.iter().enumerate() {
        let next = accel.get(i + 1).copied().unwrap_or(a);
        knots.push(Knot {
            d,
            v,
            a,
            jerk: (next - a) / dt,
        });
        d += dt * v + dt * dt * (2.0 * a + next) / 6.0;
        v += 0.5 * dt * (a + next);
    }
    knots
}

/// The acceleration less p''(t) of the least-squares fit p = c2·t² + c3·t³ of its displacement.
fn baseline_correct(accel: &[f64], dt: f64) -> Vec<f64> {
    let knots = integrate(accel, dt);
    // Fit in normalised time u = t/T: sums of t⁶ over a long record would be badly scaled.
    let t_total = (accel.len() - 1) as f64 * dt;
    let (mut s44, mut s45, mut s55, mut r2, mut r3) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for (i, k) in knots.iter().enumerate() {
        let u = i as f64 * dt / t_total;
        let (u2, u3) = (u * u, u * u * u);
        s44 += u2 * u2;
        s45 += u2 * u3;
        s55 += u3 * u3;
        r2 += k.d * u2;
        r3 += k.d * u3;
    }
    // Positive for three or more samples: u², u³ are independent on two distinct nonzero u.
    let det = s44 * s55 - s45 * s45;
    let b2 = (r2 * s55 - r3 * s45) / det;
    let b3 = (s44 * r3 - s45 * r2) / det;
    let (c2, c3) = (b2 / (t_total * t_total), b3 / (t_total * t_total * t_total));
    accel
        .iter()
        .enumerate()
        .map(|(i, a)| a - (2.0 * c2 + 6.0 * c3 * (i as f64 * dt)))
        .collect()
}

/// Largest |value| of a quadratic c0 + c1·τ + c2·τ² over 0 ≤ τ ≤ h.
fn quadratic_peak(c0: f64, c1: f64, c2: f64, h: f64) -> f64 {
    let f = |tau: f64| (c0 + tau * (c1 + tau * c2)).abs();
    let mut peak = f(0.0).max(f(h));
    if c2 != 0.0 {
        let tau = -c1 / (2.0 * c2);
        if tau > 0.0 && tau < h {
            peak = peak.max(f(tau));
        }
    }
    peak
}

/// Largest |d| over one interval: at its ends or where v(τ) = v + a·τ + jerk·τ²/2 vanishes.
fn cubic_disp_peak(k: &Knot, h: f64) -> f64 {
    let mut peak = k.at(0.0).disp_m.abs().max(k.at(h).disp_m.abs());
    let (qa, qb, qc) = (0.5 * k.jerk, k.a, k.v);
    let mut check = |tau: f64| {
        if tau > 0.0 && tau < h {
            peak = peak.max(k.at(tau).disp_m.abs());
        }
    };
    if qa == 0.0 {
        if qb != 0.0 {
            check(-qc / qb);
        }
    } else {
        let disc = qb * qb - 4.0 * qa * qc;
        if disc >= 0.0 {
            // Cancellation-free roots of a quadratic.
            let q = -0.5 * (qb + qb.signum() * disc.sqrt());
            check(q / qa);
            if q != 0.0 {
                check(qc / q);
            }
        }
    }
    peak
}

/// Baseline-corrected, scaled ground motion, evaluable at any time.
#[derive(Debug, Clone)]
pub struct GroundMotion {
    dt: f64,
    inv_dt: f64,
    duration: f64,
    knots: Vec<Knot>,
    /// Held after the end of the record: final displacement, at rest.
    hold: GroundSample,
    pga: f64,
    pgv: f64,
    pgd: f64,
}

impl GroundMotion {
    /// Baseline-corrects the record, integrates it, and scales it so that max|a| = pga_m_per_s2.
    pub fn new(record: &Record, pga_m_per_s2: f64) -> Result<Self, GroundMotionError> {
        let name = || record.name.clone();
        let pga = pga_m_per_s2;
        if !pga.is_finite() {
            return Err(GroundMotionError::NonFinitePga { pga });
        }
        if pga < 0.0 {
            return Err(GroundMotionError::NegativePga { pga });
        }
        let dt = record.dt_s;
        if !(dt.is_finite() && dt > 0.0) {
            return Err(GroundMotionError::InvalidTimeStep { name: name(), dt });
        }
        let accel = &record.accel_m_per_s2;
        if accel.len() < 3 {
            return Err(GroundMotionError::TooFewSamples {
                name: name(),
                found: accel.len(),
            });
        }
        if let Some(index) = accel.iter().position(|a| !a.is_finite()) {
            return Err(GroundMotionError::NonFiniteSample {
                name: name(),
                index,
            });
        }
        let raw_peak = accel.iter().fold(0.0_f64, |m, a| m.max(a.abs()));
        if raw_peak == 0.0 {
            return Err(GroundMotionError::AllZero { name: name() });
        }
        let corrected = baseline_correct(accel, dt);
        let peak = corrected.iter().fold(0.0_f64, |m, a| m.max(a.abs()));
        if peak <= RESIDUAL_MOTION_FLOOR * raw_peak {
            return Err(GroundMotionError::NoMotionAfterCorrection { name: name() });
        }
        let factor = pga / peak;
        let scaled: Vec<f64> = corrected.iter().map(|a| a * factor).collect();
        Ok(Self::from_accel(&scaled, dt))
    }

    /// The exact integral of `accel` (at least two samples), without correction or scaling.
    fn from_accel(accel: &[f64], dt: f64) -> Self {
        let knots = integrate(accel, dt);
        let n = knots.len();
        // Intervals are between knots; the last knot starts none, and its values are the end of
        // the one before, so the peaks over the intervals cover it.
        let (mut pga, mut pgv, mut pgd) = (0.0_f64, 0.0_f64, 0.0_f64);
        for k in &knots[..n - 1] {
            pga = pga.max(k.a.abs()).max((k.a + dt * k.jerk).abs());
            pgv = pgv.max(quadratic_peak(k.v, k.a, 0.5 * k.jerk, dt));
            pgd = pgd.max(cubic_disp_peak(k, dt));
        }
        let duration = (n - 1) as f64 * dt;
        // Hold what `sample(duration)` gives, so that d is continuous bit for bit at the end.
        let end = knots[n - 2].at(duration - (n - 2) as f64 * dt);
        Self {
            dt,
            inv_dt: 1.0 / dt,
            duration,
            knots,
            hold: GroundSample {
                disp_m: end.disp_m,
                ..GroundSample::default()
            },
            pga,
            pgv,
            pgd,
        }
    }

    /// Ground motion that is zero everywhere (no seismic input).
    pub fn none() -> Self {
        Self {
            dt: 1.0,
            inv_dt: 1.0,
            duration: 0.0,
            knots: Vec::new(),
            hold: GroundSample::default(),
            pga: 0.0,
            pgv: 0.0,
            pgd: 0.0,
        }
    }

    /// Displacement, velocity and acceleration at time t (s); t < 0 gives zeros (at rest before the
    /// record); t past the end holds the final displacement with zero velocity and acceleration.
    /// A NaN time gives NaN (for a real record), so a bad clock shows up rather than hides.
    #[inline]
    pub fn sample(&self, t: f64) -> GroundSample {
        if t < 0.0 || self.knots.len() < 2 {
            return GroundSample::default();
        }
        if t > self.duration {
            return self.hold;
        }
        // The last knot starts no interval: t = duration evaluates the final one at τ = dt.
        let i = ((t * self.inv_dt) as usize).min(self.knots.len() - 2);
        self.knots[i].at(t - i as f64 * self.dt)
    }

    /// Length of the record (s): the time of its last sample.
    pub fn duration_s(&self) -> f64 {
        self.duration
    }

    /// Peak ground acceleration, max|a| (m/s²).
    pub fn pga(&self) -> f64 {
        self.pga
    }

    /// Peak ground velocity, max|v| over the continuous motion (m/s).
    pub fn pgv(&self) -> f64 {
        self.pgv
    }

    /// Peak ground displacement, max|d| over the continuous motion (m).
    pub fn pgd(&self) -> f64 {
        self.pgd
    }

    /// Velocity left at the end of the record after correction (m/s): documented residual.
    pub fn residual_end_velocity(&self) -> f64 {
        self.knots.last().map_or(0.0, |k| k.v)
    }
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
            &at2(UNITS_G, "NPTS=  18000, DT= 0.005", "1 2 3\n4 5"),
            "short.at2",
        )
        .unwrap_err();
        assert!(
            matches!(
                e,
                RecordError::CountMismatch {
                    npts: 18000,
                    found: 5,
                    ..
                }
            ),
            "{e:?}"
        );
        let msg = e.to_string();
        assert!(
            msg.contains("short.at2") && msg.contains("18000") && msg.contains('5'),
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
        Path::new(env!("CARGO_MANIFEST_DIR")).join(rel)
    }

    #[test]
    fn read_record_dispatches_by_extension() {
        let at2 = read_record(&manifest_path(
            "tests-data/ground-motions/numbers-first-crlf.at2",
        ))
        .expect("fixture parses");
        assert_eq!(at2.dt_s, 0.01);
        assert_eq!(at2.accel_m_per_s2.len(), 7);
        assert!(close(at2.accel_m_per_s2[6], -0.07 * G, 1e-15));

        let csv = read_record(&manifest_path("tests-data/ground-motions/pulse-gal.csv"))
            .expect("fixture parses");
        assert!(close(csv.dt_s, 0.01, 1e-15));
        assert_eq!(csv.accel_m_per_s2.len(), 6);
        assert!(close(csv.accel_m_per_s2[2], 0.1, 1e-15));

        let missing = manifest_path("tests-data/ground-motions/no-such-file.AT2");
        let e = read_record(&missing).unwrap_err();
        assert!(matches!(e, RecordError::Io { .. }));
        assert!(e.to_string().contains("no-such-file.AT2"));
    }

    #[test]
    fn embedded_chichi_matches_readme_and_data_file() {
        let r = embedded_chichi();
        assert_eq!(r.accel_m_per_s2.len(), 18000);
        assert_eq!(r.dt_s, 0.005);
        let pga_g = r.accel_m_per_s2.iter().fold(0.0_f64, |m, a| m.max(a.abs())) / G;
        assert!((pga_g - 0.440).abs() <= 0.01 * 0.440, "raw PGA {pga_g} g");
        let from_file = read_record(&manifest_path("data/ground-motions/CHICHI_CHY101-N.AT2"))
            .expect("data file parses");
        assert_eq!(from_file.accel_m_per_s2, r.accel_m_per_s2);
    }

    // ---- integration ----

    #[test]
    fn integration_is_exact_for_piecewise_linear_acceleration() {
        // Triangle pulse 0 → 1 → 0 over [0, 2] s, then zero: closed-form v and d below.
        let m = GroundMotion::from_accel(&[0.0, 1.0, 0.0, 0.0], 1.0);
        let exact = |t: f64| -> (f64, f64, f64) {
            if t <= 1.0 {
                (t * t * t / 6.0, t * t / 2.0, t)
            } else if t <= 2.0 {
                let s = t - 1.0;
                (
                    1.0 / 6.0 + s / 2.0 + s * s / 2.0 - s * s * s / 6.0,
                    0.5 + s - s * s / 2.0,
                    1.0 - s,
                )
            } else {
                (1.0 + (t - 2.0), 1.0, 0.0)
            }
        };
        for i in 0..=300 {
            let t = i as f64 * 0.01;
            let (d, v, a) = exact(t);
            let s = m.sample(t);
            assert!(close(s.disp_m, d, 1e-14), "d at {t}: {} vs {d}", s.disp_m);
            assert!(close(s.vel_m_per_s, v, 1e-14), "v at {t}");
            assert!(close(s.acc_m_per_s2, a, 1e-14), "a at {t}");
        }
        assert_eq!(m.residual_end_velocity(), 1.0);
        assert!(close(m.pgv(), 1.0, 1e-15));
        assert!(close(m.pgd(), 2.0, 1e-14));
    }

    #[test]
    fn integration_converges_for_a_sine() {
        // a = A sin ωt: v = A/ω (1 − cos ωt), d = A/ω (t − sin(ωt)/ω); error O(dt²).
        let (amp, w, dt) = (2.0, 3.0, 1e-3);
        let accel: Vec<f64> = (0..=10_000)
            .map(|i| amp * (w * i as f64 * dt).sin())
            .collect();
        let m = GroundMotion::from_accel(&accel, dt);
        for i in 0..=200 {
            let t = i as f64 * 0.05 + 0.000_37;
            let s = m.sample(t.min(10.0));
            let t = t.min(10.0);
            let v = amp / w * (1.0 - (w * t).cos());
            let d = amp / w * (t - (w * t).sin() / w);
            assert!(close(s.vel_m_per_s, v, 1e-6), "v at {t}");
            assert!(close(s.disp_m, d, 1e-5), "d at {t}");
            assert!(close(s.acc_m_per_s2, amp * (w * t).sin(), 1e-5), "a at {t}");
        }
    }

    #[test]
    fn constant_acceleration_is_removed_by_the_correction() {
        let accel = vec![0.3; 2001];
        let dt = 0.005;
        let corrected = baseline_correct(&accel, dt);
        let m = GroundMotion::from_accel(&corrected, dt);
        // The raw motion would reach ½·0.3·10² = 15 m; what remains is rounding.
        assert!(m.pga() < 1e-10, "pga {}", m.pga());
        assert!(
            m.pgv() < 1e-10 && m.pgd() < 1e-10,
            "{} {}",
            m.pgv(),
            m.pgd()
        );
        let e = GroundMotion::new(&record(accel, dt), 1.0).err();
        assert!(
            matches!(e, Some(GroundMotionError::NoMotionAfterCorrection { .. })),
            "{e:?}"
        );
    }

    #[test]
    fn linear_acceleration_trend_is_removed_exactly() {
        // The fit is linear in the data, so adding any trend 2c2 + 6c3·t to the acceleration
        // leaves the corrected record unchanged.
        let dt = 0.01;
        let signal: Vec<f64> = (0..3000)
            .map(|i| {
                let t = i as f64 * dt;
                (7.0 * t).sin() * (-0.1 * t).exp()
            })
            .collect();
        let trended: Vec<f64> = signal
            .iter()
            .enumerate()
            .map(|(i, a)| a + 0.05 - 0.004 * (i as f64 * dt))
            .collect();
        let clean = baseline_correct(&signal, dt);
        let fixed = baseline_correct(&trended, dt);
        for (x, y) in clean.iter().zip(&fixed) {
            assert!(close(*x, *y, 1e-9), "{x} vs {y}");
        }
    }

    fn record(accel: Vec<f64>, dt: f64) -> Record {
        Record {
            name: "synthetic".into(),
            dt_s: dt,
            accel_m_per_s2: accel,
        }
    }

    fn scaled_chichi() -> GroundMotion {
        GroundMotion::new(&embedded_chichi(), 0.108).expect("embedded record scales")
    }

    #[test]
    fn corrected_motion_is_continuous_and_consistent() {
        let m = scaled_chichi();
        assert_eq!(m.sample(0.0).disp_m, 0.0);
        assert_eq!(m.sample(0.0).vel_m_per_s, 0.0);
        let dt = 0.005;
        // Each interval's polynomial ends where the next one starts.
        for w in m.knots.windows(2) {
            let (end, start) = (w[0].at(dt), w[1].at(0.0));
            assert!(close(end.disp_m, start.disp_m, 1e-15 * m.pgd().max(1e-3)));
            assert!(close(end.vel_m_per_s, start.vel_m_per_s, 1e-13 * m.pgv()));
            assert!(close(end.acc_m_per_s2, start.acc_m_per_s2, 1e-13 * m.pga()));
        }
        // And so does `sample` either side of a boundary, up to the change over 2ε.
        let eps = 1e-9;
        for i in (1..17999).step_by(97) {
            let t = i as f64 * dt;
            let (l, r) = (m.sample(t - eps), m.sample(t + eps));
            assert!(
                close(l.disp_m, r.disp_m, 2.0 * eps * m.pgv() + 1e-15),
                "d jump at {t}"
            );
            let v_tol = 2.0 * eps * m.pga() + 1e-15;
            assert!(close(l.vel_m_per_s, r.vel_m_per_s, v_tol), "v jump at {t}");
            assert!(close(l.acc_m_per_s2, r.acc_m_per_s2, 1e-7), "a jump at {t}");
        }
        // Central differences of d and v give v and a (step inside one interval).
        let h = 1e-5;
        for k in 0..2000 {
            let t = 0.0123 + k as f64 * 0.044_4;
            let (lo, mid, hi) = (m.sample(t - h), m.sample(t), m.sample(t + h));
            let dv = (hi.disp_m - lo.disp_m) / (2.0 * h);
            let da = (hi.vel_m_per_s - lo.vel_m_per_s) / (2.0 * h);
            assert!(close(dv, mid.vel_m_per_s, 1e-8), "d' vs v at {t}");
            assert!(close(da, mid.acc_m_per_s2, 1e-6), "v' vs a at {t}");
        }
    }

    #[test]
    fn scaling_hits_the_target_pga() {
        let rec = embedded_chichi();
        for target in [0.108, 1.0, 4.3] {
            let m = GroundMotion::new(&rec, target).expect("scales");
            let n = rec.accel_m_per_s2.len();
            let peak = (0..n)
                .map(|i| m.sample(i as f64 * rec.dt_s).acc_m_per_s2.abs())
                .fold(0.0_f64, f64::max);
            assert!(close(peak, target, 1e-12 * target), "{peak} vs {target}");
            assert!(close(m.pga(), target, 1e-15 * target));
            // Peaks are over the continuous motion: no fine sample exceeds them.
            let (mut v, mut d) = (0.0_f64, 0.0_f64);
            for k in 0..=200_000 {
                let s = m.sample(k as f64 * m.duration_s() / 200_000.0);
                v = v.max(s.vel_m_per_s.abs());
                d = d.max(s.disp_m.abs());
            }
            assert!(v <= m.pgv() * (1.0 + 1e-12) && v >= m.pgv() * (1.0 - 1e-6));
            assert!(d <= m.pgd() * (1.0 + 1e-12) && d >= m.pgd() * (1.0 - 1e-6));
        }
        let zero = GroundMotion::new(&rec, 0.0).expect("zero PGA is allowed");
        assert_eq!(zero.sample(30.0), GroundSample::default());
        assert_eq!((zero.pga(), zero.pgv(), zero.pgd()), (0.0, 0.0, 0.0));
    }

    #[test]
    fn before_and_after_the_record() {
        let m = scaled_chichi();
        assert_eq!(m.duration_s(), 17999.0 * 0.005);
        assert_eq!(m.sample(-1e-9), GroundSample::default());
        assert_eq!(m.sample(-100.0), GroundSample::default());
        let end = m.sample(m.duration_s());
        assert!(close(end.vel_m_per_s, m.residual_end_velocity(), 1e-15));
        for t in [m.duration_s() + 1e-9, 200.0, f64::INFINITY] {
            let s = m.sample(t);
            assert_eq!(s.disp_m, end.disp_m);
            assert_eq!((s.vel_m_per_s, s.acc_m_per_s2), (0.0, 0.0));
        }
        assert!(m.sample(f64::NAN).disp_m.is_nan());
    }

    #[test]
    fn none_is_zero_everywhere() {
        let m = GroundMotion::none();
        for t in [-1.0, 0.0, 1.0, 1e6, f64::NAN] {
            assert_eq!(m.sample(t), GroundSample::default());
        }
        assert_eq!(m.duration_s(), 0.0);
        assert_eq!(m.residual_end_velocity(), 0.0);
        assert_eq!((m.pga(), m.pgv(), m.pgd()), (0.0, 0.0, 0.0));
    }

    #[test]
    fn deterministic() {
        let (a, b) = (scaled_chichi(), scaled_chichi());
        for k in 0..1000 {
            let t = k as f64 * 0.0917;
            assert_eq!(a.sample(t), b.sample(t));
        }
    }

    #[test]
    fn ground_motion_errors() {
        let ok = record(vec![0.0, 1.0, -1.0, 0.5], 0.01);
        for (pga, nonfinite) in [(f64::NAN, true), (f64::INFINITY, true), (-0.1, false)] {
            match GroundMotion::new(&ok, pga).err() {
                Some(GroundMotionError::NonFinitePga { .. }) => assert!(nonfinite),
                Some(GroundMotionError::NegativePga { .. }) => assert!(!nonfinite),
                other => panic!("pga {pga}: {other:?}"),
            }
        }
        let cases = [
            (record(vec![], 0.01), "has 0 sample"),
            (record(vec![1.0, 2.0], 0.01), "has 2 sample"),
            (record(vec![0.0; 10], 0.01), "zero throughout"),
            (record(vec![0.0, f64::NAN, 1.0], 0.01), "sample 1"),
            (record(vec![0.0, 1.0, 2.0], 0.0), "time step"),
            (record(vec![0.0, 1.0, 2.0], f64::NAN), "time step"),
        ];
        for (rec, expect) in cases {
            let e = GroundMotion::new(&rec, 1.0).expect_err(expect);
            let msg = e.to_string();
            assert!(msg.contains(expect) && msg.contains("synthetic"), "{msg}");
        }
        // Three samples is the least the fit needs.
        let m = GroundMotion::new(&record(vec![0.0, 1.0, 0.0], 0.01), 2.0).expect("fits");
        assert!(close(m.pga(), 2.0, 1e-12));
    }

    #[test]
    fn report_embedded_record_scaled_to_paper_pga() {
        let m = scaled_chichi();
        println!(
            "CHICHI_CHY101-N scaled to 0.108 m/s²: PGA {:.6} m/s², PGV {:.6e} m/s, PGD {:.6e} m, \
             residual end velocity {:.6e} m/s, final displacement {:.6e} m, duration {} s",
            m.pga(),
            m.pgv(),
            m.pgd(),
            m.residual_end_velocity(),
            m.sample(1e9).disp_m,
            m.duration_s()
        );
        assert!(m.residual_end_velocity().abs() < m.pgv());
    }
}
