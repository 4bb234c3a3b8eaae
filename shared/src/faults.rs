//! Fault injection: the schedule a user writes (`--fault kill@5`, or `faults = [...]` in a
//! scenario file) and the directive the plant sends the controller over the `control` channel
//! for the faults the controller carries out itself (stall, delay, drop, corrupt).
//!
//! Grammar (times are seconds of simulated time; durations carry a unit: `us`, `ms` or `s`):
//! - `kill@T` — SIGKILL the controller process at T;
//! - `restart@T` — start a new controller process at T (killing a living one first);
//! - `stall@T:D` — the controller stops answering for D (wall-clock) from T;
//! - `delay@T1-T2:X` — every reply in [T1, T2) late by X; `delay@T1-T2:X-Y` — by a seeded random
//!   delay uniform in [X, Y];
//! - `jitter@T1-T2:J` — every reply in [T1, T2) late by a seeded random delay uniform in [0, J];
//!   `jitter@T1-T2:J:PATTERN` — by a deterministic pattern instead, repeating from T1: each
//!   sample's delay J or 0 by the pattern's bits (`1,0,0`, at most 64), or `alternate` (`1,0`) —
//!   what `params` and the margins report as the worst pattern;
//! - `drop@T1-T2:P` — each reply in [T1, T2) dropped with probability P (seeded);
//! - `corrupt@T1-T2` — replies in [T1, T2) carry NaN or out-of-range voltages;
//! - `repeat@T1-T2` — in place of each new reply, the last one delivered arrives again (its
//!   sequence number too): a stuck sender, the repetition of ISO 26262-6 Annex D;
//! - `reorder@T1-T2` — consecutive replies swapped in pairs: the second of each pair arrives
//!   first (wrong sequence);
//! - `insert@T1-T2:RATE` — extra commands with a stale sequence number (that of the sample
//!   before) and the voltages negated, RATE per second (at most one a period; seeded);
//! - `overrun@T1-T2:D` — the controller's compute stretched by D: it reads no sample while busy,
//!   so samples published meanwhile go unanswered.
//!
//! A delay is a transport delay: the reply is computed at once and delivered late, while the
//! controller goes on answering the next samples (so replies may overtake each other under
//! jitter); a stall stops the controller itself. The same [`ControllerFaults`] decides what a
//! fault does to each sample in a real controller and in the plant's emulation of one in
//! simulated time (lockstep and `simulate`).

use crate::units::{quote, show};
use iceoryx2::prelude::ZeroCopySend;
use std::fmt;
use std::str::FromStr;

#[derive(Debug, Clone, PartialEq)]
pub enum Fault {
    Kill {
        at_s: f64,
    },
    Restart {
        at_s: f64,
    },
    Stall {
        at_s: f64,
        duration_ns: u64,
    },
    Delay {
        from_s: f64,
        to_s: f64,
        min_ns: u64,
        max_ns: u64,
    },
    Jitter {
        from_s: f64,
        to_s: f64,
        max_ns: u64,
        /// Empty: random, uniform in [0, J]. Else each sample's delay is J × its bit, repeating
        /// from the window's start.
        pattern: Vec<u8>,
    },
    Drop {
        from_s: f64,
        to_s: f64,
        probability: f64,
    },
    Corrupt {
        from_s: f64,
        to_s: f64,
    },
    Repeat {
        from_s: f64,
        to_s: f64,
    },
    Reorder {
        from_s: f64,
        to_s: f64,
    },
    Insert {
        from_s: f64,
        to_s: f64,
        rate_hz: f64,
    },
    Overrun {
        from_s: f64,
        to_s: f64,
        extra_ns: u64,
    },
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum FaultParseError {
    #[error("fault {}: {reason}. Expected kill@T, restart@T, stall@T:D, delay@T1-T2:X[-Y], jitter@T1-T2:J, drop@T1-T2:P, corrupt@T1-T2, repeat@T1-T2, reorder@T1-T2, insert@T1-T2:RATE or overrun@T1-T2:D (T in s of simulated time, D/X/Y with a unit: 1500us, 2ms, 0.5s)", crate::units::quote(spec))]
    Invalid { spec: String, reason: String },
}

fn err(spec: &str, reason: impl Into<String>) -> FaultParseError {
    FaultParseError::Invalid {
        spec: spec.to_string(),
        reason: reason.into(),
    }
}

/// A duration with its unit: `1500us`, `2ms`, `0.5s`.
pub fn parse_duration_ns(s: &str) -> Result<u64, String> {
    let s = s.trim();
    let (num, scale) = if let Some(n) = s.strip_suffix("us") {
        (n, 1e3)
    } else if let Some(n) = s.strip_suffix("µs") {
        (n, 1e3)
    } else if let Some(n) = s.strip_suffix("ms") {
        (n, 1e6)
    } else if let Some(n) = s.strip_suffix("ns") {
        (n, 1.0)
    } else if let Some(n) = s.strip_suffix('s') {
        (n, 1e9)
    } else if s.is_empty() {
        return Err("a duration is missing".into());
    } else {
        return Err(format!("duration {} needs a unit (us, ms or s)", quote(s)));
    };
    let limit_ns = crate::units::MAX_DURATION.as_nanos() as f64;
    match num.trim().parse::<f64>() {
        Ok(v) if v.is_finite() && v >= 0.0 && v * scale <= limit_ns => {
            Ok((v * scale).round() as u64)
        }
        Ok(v) if v.is_finite() && v >= 0.0 => Err(format!(
            "{} is longer than the limit of {} s",
            quote(s),
            crate::units::MAX_DURATION.as_secs()
        )),
        Ok(v) if v < 0.0 => Err(format!(
            "{} is negative: a duration is at least 0",
            quote(s)
        )),
        _ => Err(format!("{} is not a duration", quote(s))),
    }
}

/// Splits `a-b` at the dash between two values, not at a dash of an exponent (`1e-3-0.5` is
/// `1e-3` to `0.5`) nor at a leading minus sign (`-1ms` is one negative value, not a range).
fn split_range(s: &str) -> Option<(&str, &str)> {
    let bytes = s.as_bytes();
    (1..bytes.len())
        .filter(|&i| bytes[i] == b'-' && !matches!(bytes[i - 1], b'e' | b'E' | b'-'))
        .map(|i| (&s[..i], &s[i + 1..]))
        .next()
}

fn time(spec: &str, s: &str) -> Result<f64, FaultParseError> {
    let limit = crate::units::MAX_DURATION.as_secs_f64();
    match s.trim().parse::<f64>() {
        Ok(v) if v.is_finite() && (0.0..=limit).contains(&v) => Ok(v),
        Ok(v) if v.is_finite() && v > limit => Err(err(
            spec,
            format!("{} s is later than the longest run, {limit} s", show(v)),
        )),
        Ok(v) if v < 0.0 => Err(err(
            spec,
            format!(
                "{} s is before the run's start: times are at least 0",
                show(v)
            ),
        )),
        _ if s.trim().is_empty() => Err(err(spec, "a time is missing")),
        _ => Err(err(spec, format!("{} is not a time in seconds", quote(s)))),
    }
}

fn window(spec: &str, s: &str) -> Result<(f64, f64), FaultParseError> {
    let (a, b) =
        split_range(s).ok_or_else(|| err(spec, format!("{} is not a window T1-T2", quote(s))))?;
    let (a, b) = (time(spec, a)?, time(spec, b)?);
    if b <= a {
        return Err(err(spec, format!("the window {a}-{b} is empty")));
    }
    Ok((a, b))
}

/// The longest jitter pattern (its bits travel in one `u64` of the directive).
pub const MAX_PATTERN_LEN: usize = 64;

/// `alternate`, or bits `1,0,0` (each 0 or 1, at most [`MAX_PATTERN_LEN`]).
fn parse_pattern(s: &str) -> Result<Vec<u8>, String> {
    if s.trim() == "alternate" {
        return Ok(vec![1, 0]);
    }
    let bits: Vec<u8> = s
        .split(',')
        .map(|b| match b.trim() {
            "0" => Ok(0),
            "1" => Ok(1),
            other => Err(format!(
                "the pattern's step {} is not 0 or 1 (a pattern is `alternate` or bits like 1,0,0)",
                quote(other)
            )),
        })
        .collect::<Result<_, _>>()?;
    if bits.len() > MAX_PATTERN_LEN {
        return Err(format!(
            "a pattern has at most {MAX_PATTERN_LEN} steps, this one {}",
            bits.len()
        ));
    }
    Ok(bits)
}

impl FromStr for Fault {
    type Err = FaultParseError;
    fn from_str(spec: &str) -> Result<Self, Self::Err> {
        let (kind, rest) = spec
            .split_once('@')
            .ok_or_else(|| err(spec, "missing '@'"))?;
        let dur = |s: &str| parse_duration_ns(s).map_err(|e| err(spec, e));
        match kind.trim() {
            "kill" => Ok(Self::Kill {
                at_s: time(spec, rest)?,
            }),
            "restart" => Ok(Self::Restart {
                at_s: time(spec, rest)?,
            }),
            "stall" => {
                let (t, d) = rest
                    .split_once(':')
                    .ok_or_else(|| err(spec, "stall needs a duration: stall@T:D"))?;
                Ok(Self::Stall {
                    at_s: time(spec, t)?,
                    duration_ns: dur(d)?,
                })
            }
            "delay" => {
                let (w, x) = rest
                    .split_once(':')
                    .ok_or_else(|| err(spec, "delay needs a delay: delay@T1-T2:X"))?;
                let (from_s, to_s) = window(spec, w)?;
                let (min_ns, max_ns) = match split_range(x) {
                    Some((lo, hi)) => (dur(lo)?, dur(hi)?),
                    None => (dur(x)?, dur(x)?),
                };
                if max_ns < min_ns {
                    return Err(err(spec, "the delay range is reversed"));
                }
                Ok(Self::Delay {
                    from_s,
                    to_s,
                    min_ns,
                    max_ns,
                })
            }
            "jitter" => {
                let (w, j) = rest
                    .split_once(':')
                    .ok_or_else(|| err(spec, "jitter needs an amplitude: jitter@T1-T2:J"))?;
                let (from_s, to_s) = window(spec, w)?;
                let (j, pattern) = match j.split_once(':') {
                    Some((j, p)) => (j, parse_pattern(p).map_err(|e| err(spec, e))?),
                    None => (j, Vec::new()),
                };
                Ok(Self::Jitter {
                    from_s,
                    to_s,
                    max_ns: dur(j)?,
                    pattern,
                })
            }
            "drop" => {
                let (w, p) = rest
                    .split_once(':')
                    .ok_or_else(|| err(spec, "drop needs a probability: drop@T1-T2:P"))?;
                let (from_s, to_s) = window(spec, w)?;
                let probability = match p.trim().parse::<f64>() {
                    Ok(v) if (0.0..=1.0).contains(&v) => v,
                    _ => {
                        return Err(err(
                            spec,
                            format!("probability {} is not in [0, 1]", quote(p)),
                        ))
                    }
                };
                Ok(Self::Drop {
                    from_s,
                    to_s,
                    probability,
                })
            }
            "corrupt" => {
                let (from_s, to_s) = window(spec, rest)?;
                Ok(Self::Corrupt { from_s, to_s })
            }
            "repeat" => {
                let (from_s, to_s) = window(spec, rest)?;
                Ok(Self::Repeat { from_s, to_s })
            }
            "reorder" => {
                let (from_s, to_s) = window(spec, rest)?;
                Ok(Self::Reorder { from_s, to_s })
            }
            "insert" => {
                let (w, r) = rest.split_once(':').ok_or_else(|| {
                    err(spec, "insert needs a rate (per second): insert@T1-T2:RATE")
                })?;
                let (from_s, to_s) = window(spec, w)?;
                let rate_hz = match r.trim().parse::<f64>() {
                    Ok(v) if v.is_finite() && v > 0.0 && v <= 1e6 => v,
                    _ => {
                        return Err(err(
                            spec,
                            format!(
                                "rate {} is not a number of commands per second in (0, 1e6]",
                                quote(r)
                            ),
                        ))
                    }
                };
                Ok(Self::Insert {
                    from_s,
                    to_s,
                    rate_hz,
                })
            }
            "overrun" => {
                let (w, d) = rest
                    .split_once(':')
                    .ok_or_else(|| err(spec, "overrun needs a duration: overrun@T1-T2:D"))?;
                let (from_s, to_s) = window(spec, w)?;
                Ok(Self::Overrun {
                    from_s,
                    to_s,
                    extra_ns: dur(d)?,
                })
            }
            other => Err(err(spec, format!("unknown fault kind {}", quote(other)))),
        }
    }
}

impl fmt::Display for Fault {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let d = |ns: u64| format!("{}us", ns as f64 / 1e3);
        match self {
            Self::Kill { at_s } => write!(f, "kill@{at_s}"),
            Self::Restart { at_s } => write!(f, "restart@{at_s}"),
            Self::Stall { at_s, duration_ns } => write!(f, "stall@{at_s}:{}", d(*duration_ns)),
            Self::Delay {
                from_s,
                to_s,
                min_ns,
                max_ns,
            } if min_ns == max_ns => write!(f, "delay@{from_s}-{to_s}:{}", d(*min_ns)),
            Self::Delay {
                from_s,
                to_s,
                min_ns,
                max_ns,
            } => write!(f, "delay@{from_s}-{to_s}:{}-{}", d(*min_ns), d(*max_ns)),
            Self::Jitter {
                from_s,
                to_s,
                max_ns,
                pattern,
            } if pattern.is_empty() => write!(f, "jitter@{from_s}-{to_s}:{}", d(*max_ns)),
            Self::Jitter {
                from_s,
                to_s,
                max_ns,
                pattern,
            } => {
                let bits: Vec<String> = pattern.iter().map(|b| b.to_string()).collect();
                write!(
                    f,
                    "jitter@{from_s}-{to_s}:{}:{}",
                    d(*max_ns),
                    bits.join(",")
                )
            }
            Self::Drop {
                from_s,
                to_s,
                probability,
            } => write!(f, "drop@{from_s}-{to_s}:{probability}"),
            Self::Corrupt { from_s, to_s } => write!(f, "corrupt@{from_s}-{to_s}"),
            Self::Repeat { from_s, to_s } => write!(f, "repeat@{from_s}-{to_s}"),
            Self::Reorder { from_s, to_s } => write!(f, "reorder@{from_s}-{to_s}"),
            Self::Insert {
                from_s,
                to_s,
                rate_hz,
            } => write!(f, "insert@{from_s}-{to_s}:{rate_hz}"),
            Self::Overrun {
                from_s,
                to_s,
                extra_ns,
            } => write!(f, "overrun@{from_s}-{to_s}:{}", d(*extra_ns)),
        }
    }
}

impl Fault {
    /// When the fault begins (s of simulated time).
    pub fn start_s(&self) -> f64 {
        match self {
            Self::Kill { at_s } | Self::Restart { at_s } | Self::Stall { at_s, .. } => *at_s,
            Self::Delay { from_s, .. }
            | Self::Jitter { from_s, .. }
            | Self::Drop { from_s, .. }
            | Self::Corrupt { from_s, .. }
            | Self::Repeat { from_s, .. }
            | Self::Reorder { from_s, .. }
            | Self::Insert { from_s, .. }
            | Self::Overrun { from_s, .. } => *from_s,
        }
    }

    /// When a windowed fault ends (s of simulated time; None for kill, restart, stall).
    pub fn end_s(&self) -> Option<f64> {
        match self {
            Self::Kill { .. } | Self::Restart { .. } | Self::Stall { .. } => None,
            Self::Delay { to_s, .. }
            | Self::Jitter { to_s, .. }
            | Self::Drop { to_s, .. }
            | Self::Corrupt { to_s, .. }
            | Self::Repeat { to_s, .. }
            | Self::Reorder { to_s, .. }
            | Self::Insert { to_s, .. }
            | Self::Overrun { to_s, .. } => Some(*to_s),
        }
    }

    /// The name used in the report's timeline.
    pub fn name(&self) -> &'static str {
        match self {
            Self::Kill { .. } => "kill",
            Self::Restart { .. } => "restart",
            Self::Stall { .. } => "stall",
            Self::Delay { .. } => "delay",
            Self::Jitter { .. } => "jitter",
            Self::Drop { .. } => "drop",
            Self::Corrupt { .. } => "corrupt",
            Self::Repeat { .. } => "repeat",
            Self::Reorder { .. } => "reorder",
            Self::Insert { .. } => "insert",
            Self::Overrun { .. } => "overrun",
        }
    }

    /// The directive for a fault the controller carries out, with periods of `period_s`.
    pub fn directive(&self, id: u32, period_s: f64, seed: u64) -> Option<FaultDirective> {
        let seq = |t: f64| (t / period_s).round() as u64;
        let mut d = FaultDirective {
            id,
            seed,
            ..FaultDirective::default()
        };
        match *self {
            Self::Stall { at_s, duration_ns } => {
                d.kind = DIRECTIVE_STALL;
                d.from_seq = seq(at_s);
                d.until_seq = d.from_seq + 1;
                d.stall_ns = duration_ns;
            }
            Self::Delay {
                from_s,
                to_s,
                min_ns,
                max_ns,
            } => {
                d.kind = DIRECTIVE_DELAY;
                (d.from_seq, d.until_seq) = (seq(from_s), seq(to_s));
                (d.delay_min_ns, d.delay_max_ns) = (min_ns, max_ns);
            }
            Self::Jitter {
                from_s,
                to_s,
                max_ns,
                ref pattern,
            } => {
                d.kind = DIRECTIVE_DELAY;
                (d.from_seq, d.until_seq) = (seq(from_s), seq(to_s));
                (d.delay_min_ns, d.delay_max_ns) = (0, max_ns);
                if !pattern.is_empty() {
                    d.kind = DIRECTIVE_PATTERN;
                    d.pattern_len = pattern.len() as u32;
                    d.pattern_bits = pattern
                        .iter()
                        .enumerate()
                        .fold(0, |b, (i, &x)| b | u64::from(x) << i);
                }
            }
            Self::Drop {
                from_s,
                to_s,
                probability,
            } => {
                d.kind = DIRECTIVE_DROP;
                (d.from_seq, d.until_seq) = (seq(from_s), seq(to_s));
                d.probability = probability;
            }
            Self::Corrupt { from_s, to_s } => {
                d.kind = DIRECTIVE_CORRUPT;
                (d.from_seq, d.until_seq) = (seq(from_s), seq(to_s));
            }
            Self::Repeat { from_s, to_s } => {
                d.kind = DIRECTIVE_REPEAT;
                (d.from_seq, d.until_seq) = (seq(from_s), seq(to_s));
            }
            Self::Reorder { from_s, to_s } => {
                d.kind = DIRECTIVE_REORDER;
                (d.from_seq, d.until_seq) = (seq(from_s), seq(to_s));
            }
            Self::Insert {
                from_s,
                to_s,
                rate_hz,
            } => {
                d.kind = DIRECTIVE_INSERT;
                (d.from_seq, d.until_seq) = (seq(from_s), seq(to_s));
                // At most one a period.
                d.probability = (rate_hz * period_s).min(1.0);
            }
            Self::Overrun {
                from_s,
                to_s,
                extra_ns,
            } => {
                d.kind = DIRECTIVE_OVERRUN;
                (d.from_seq, d.until_seq) = (seq(from_s), seq(to_s));
                (d.delay_min_ns, d.delay_max_ns) = (extra_ns, extra_ns);
            }
            Self::Kill { .. } | Self::Restart { .. } => return None,
        }
        Some(d)
    }
}

pub const DIRECTIVE_STALL: u32 = 1;
pub const DIRECTIVE_DELAY: u32 = 2;
pub const DIRECTIVE_DROP: u32 = 3;
pub const DIRECTIVE_CORRUPT: u32 = 4;
pub const DIRECTIVE_REPEAT: u32 = 5;
pub const DIRECTIVE_REORDER: u32 = 6;
pub const DIRECTIVE_INSERT: u32 = 7;
pub const DIRECTIVE_OVERRUN: u32 = 8;
pub const DIRECTIVE_PATTERN: u32 = 9;

/// Plant → controller on the `control` channel: misbehave for samples `from_seq..until_seq`.
/// Sent for the whole schedule right after the setup (and again to a restarted controller), so
/// the controller acts by sample number, deterministically.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("maglev::FaultDirective")]
pub struct FaultDirective {
    pub id: u32,
    /// `DIRECTIVE_*`.
    pub kind: u32,
    pub from_seq: u64,
    pub until_seq: u64,
    /// Stall: how long to stop answering (wall clock, ns).
    pub stall_ns: u64,
    /// Delay: each reply late by a uniform draw from [min, max] (ns); overrun: the compute
    /// stretched by min (= max).
    pub delay_min_ns: u64,
    pub delay_max_ns: u64,
    /// Drop: probability of dropping each reply; insert: of inserting a stale command after it.
    pub probability: f64,
    /// Seed of the controller's draws for this directive.
    pub seed: u64,
    /// Pattern: bit i set if sample `from_seq + i` (repeating every `pattern_len`) is late by
    /// `delay_max_ns`, clear if it is not late at all.
    pub pattern_bits: u64,
    pub pattern_len: u32,
    pub _reserved: u32,
}

impl FaultDirective {
    pub fn covers(&self, seq: u64) -> bool {
        (self.from_seq..self.until_seq).contains(&seq)
    }

    /// A uniform draw in [0, 1) for (this directive, sample `seq`) that does not depend on
    /// which samples a process saw: the same in a real controller and in its emulation.
    pub fn draw(&self, seq: u64) -> f64 {
        crate::rng::SplitMix64::new(
            self.seed ^ (self.id as u64).rotate_left(32) ^ seq.wrapping_mul(0x9E37_79B9_7F4A_7C15),
        )
        .next_f64()
    }
}

/// What the fault schedule does to one sample.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Misbehaviour {
    /// Stop answering (and reading) for this long from this sample on (ns).
    pub stall_ns: u64,
    /// Deliver this sample's reply late by this much (ns).
    pub delay_ns: u64,
    /// Compute the reply but never send it.
    pub drop: bool,
    /// Send NaN (even samples) or 1e6 V (odd samples) instead of the voltages.
    pub corrupt: bool,
    /// In place of this reply, the last one delivered again.
    pub repeat: bool,
    /// Its place in a swapped pair.
    pub swap: Swap,
    /// A stale command (the sequence before, the voltages negated) right after this reply.
    pub insert: bool,
    /// The compute stretched by this much (ns): no sample is read meanwhile.
    pub overrun_ns: u64,
    /// Which directives acted on this sample: bit `id` (ids are the faults' indices, < 64).
    pub acted_by: u64,
}

/// A reply's place in a pair that `reorder` swaps.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum Swap {
    #[default]
    None,
    /// Held back until the next reply has gone.
    First,
    /// Sent before the one held back.
    Second,
}

/// The faults a controller carries out, by sample number.
#[derive(Debug, Clone, Default)]
pub struct ControllerFaults {
    directives: Vec<FaultDirective>,
    /// Stall directives already carried out (a stall happens once).
    stalled: Vec<u32>,
}

impl ControllerFaults {
    pub fn new(directives: &[FaultDirective]) -> Self {
        let mut f = Self::default();
        for d in directives {
            f.add(*d);
        }
        f
    }

    /// Adds a directive (one already known by its id is ignored: a resent schedule).
    pub fn add(&mut self, d: FaultDirective) {
        if !self.directives.iter().any(|x| x.id == d.id) {
            self.directives.push(d);
        }
    }

    pub fn is_empty(&self) -> bool {
        self.directives.is_empty()
    }

    /// What the schedule does to sample `seq` (a stall only the first time it is met).
    pub fn for_sample(&mut self, seq: u64) -> Misbehaviour {
        let mut m = Misbehaviour::default();
        for d in self.directives.iter().filter(|d| d.covers(seq)) {
            let acted = match d.kind {
                DIRECTIVE_STALL if !self.stalled.contains(&d.id) => {
                    self.stalled.push(d.id);
                    m.stall_ns = m.stall_ns.max(d.stall_ns);
                    d.stall_ns > 0
                }
                DIRECTIVE_PATTERN => {
                    let step = (seq - d.from_seq) % u64::from(d.pattern_len.max(1));
                    let delay = if d.pattern_bits >> step & 1 == 1 {
                        d.delay_max_ns
                    } else {
                        0
                    };
                    m.delay_ns += delay;
                    delay > 0
                }
                DIRECTIVE_DELAY => {
                    let span = d.delay_max_ns - d.delay_min_ns;
                    let delay = d.delay_min_ns + (d.draw(seq) * span as f64) as u64;
                    m.delay_ns += delay;
                    delay > 0
                }
                DIRECTIVE_DROP => {
                    let dropped = d.draw(seq) < d.probability;
                    m.drop |= dropped;
                    dropped
                }
                DIRECTIVE_CORRUPT => {
                    m.corrupt = true;
                    true
                }
                DIRECTIVE_REPEAT => {
                    m.repeat = true;
                    true
                }
                DIRECTIVE_REORDER => {
                    // Pairs from the window's start; a last reply without a partner stays.
                    let second = (seq - d.from_seq) % 2 == 1;
                    m.swap = match second {
                        true => Swap::Second,
                        false if seq + 1 < d.until_seq => Swap::First,
                        false => Swap::None,
                    };
                    m.swap != Swap::None
                }
                DIRECTIVE_INSERT => {
                    let inserted = seq > 0 && d.draw(seq) < d.probability;
                    m.insert |= inserted;
                    inserted
                }
                DIRECTIVE_OVERRUN => {
                    m.overrun_ns += d.delay_min_ns;
                    d.delay_min_ns > 0
                }
                _ => false,
            };
            if acted && d.id < 64 {
                m.acted_by |= 1 << d.id;
            }
        }
        m
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_every_kind_and_round_trips() {
        let cases = [
            ("kill@5", Fault::Kill { at_s: 5.0 }),
            ("restart@5.5", Fault::Restart { at_s: 5.5 }),
            (
                "stall@2:1500us",
                Fault::Stall {
                    at_s: 2.0,
                    duration_ns: 1_500_000,
                },
            ),
            (
                "delay@1-2:2ms",
                Fault::Delay {
                    from_s: 1.0,
                    to_s: 2.0,
                    min_ns: 2_000_000,
                    max_ns: 2_000_000,
                },
            ),
            (
                "delay@1-2:100us-0.5s",
                Fault::Delay {
                    from_s: 1.0,
                    to_s: 2.0,
                    min_ns: 100_000,
                    max_ns: 500_000_000,
                },
            ),
            (
                "jitter@0-5:300us",
                Fault::Jitter {
                    from_s: 0.0,
                    to_s: 5.0,
                    max_ns: 300_000,
                    pattern: Vec::new(),
                },
            ),
            (
                "drop@0-10:0.25",
                Fault::Drop {
                    from_s: 0.0,
                    to_s: 10.0,
                    probability: 0.25,
                },
            ),
            (
                "corrupt@3-4",
                Fault::Corrupt {
                    from_s: 3.0,
                    to_s: 4.0,
                },
            ),
        ];
        let cases = cases.into_iter().chain([
            (
                "repeat@1-1.1",
                Fault::Repeat {
                    from_s: 1.0,
                    to_s: 1.1,
                },
            ),
            (
                "reorder@2-3",
                Fault::Reorder {
                    from_s: 2.0,
                    to_s: 3.0,
                },
            ),
            (
                "insert@0-1:250",
                Fault::Insert {
                    from_s: 0.0,
                    to_s: 1.0,
                    rate_hz: 250.0,
                },
            ),
            (
                "overrun@1-2:1500us",
                Fault::Overrun {
                    from_s: 1.0,
                    to_s: 2.0,
                    extra_ns: 1_500_000,
                },
            ),
        ]);
        let cases = cases.chain([(
            "delay@1e-3-0.5:1e-3s",
            Fault::Delay {
                from_s: 1e-3,
                to_s: 0.5,
                min_ns: 1_000_000,
                max_ns: 1_000_000,
            },
        )]);
        for (text, fault) in cases {
            let parsed: Fault = text.parse().unwrap();
            assert_eq!(parsed, fault, "{text}");
            assert_eq!(parsed.to_string().parse::<Fault>().unwrap(), fault);
        }
    }

    #[test]
    fn bad_specs_say_what_is_wrong() {
        for (text, needle) in [
            ("kill5", "missing '@'"),
            ("explode@3", "unknown fault kind"),
            ("stall@2:15", "needs a unit"),
            ("stall@2", "needs a duration"),
            ("delay@2-1:1ms", "empty"),
            ("drop@1-2:1.5", "not in [0, 1]"),
            ("delay@1-2:3ms-1ms", "reversed"),
            ("stall@1:1e30s", "longer than the limit"),
            ("stall@1e30:1s", "later than the longest run"),
            ("delay@1-1e300:1ms", "later than the longest run"),
            // The right cause: an exponent's dash is not a window's, a minus is not a range's.
            ("delay@1e-3-0.5:-1ms", "is negative"),
            ("delay@0-1:-1ms", "`-1ms` is negative"),
            ("delay@0-1:1ms--1ms", "`-1ms` is negative"),
            ("kill@-1", "before the run's start"),
            ("delay@1e-3-0.5", "delay needs a delay"),
            ("delay@0.5-1e-3:1ms", "empty"),
            ("stall@1:", "a duration is missing"),
            ("repeat@2-1", "empty"),
            ("jitter@0-1:1ms:1,2", "`2` is not 0 or 1"),
            ("jitter@0-1:1ms:often", "`often` is not 0 or 1"),
            ("insert@0-1", "insert needs a rate"),
            ("insert@0-1:0", "not a number of commands per second"),
            ("insert@0-1:nan", "not a number of commands per second"),
            ("overrun@0-1:5", "needs a unit"),
            ("overrun@0-1", "overrun needs a duration"),
        ] {
            let e = text.parse::<Fault>().unwrap_err().to_string();
            assert!(e.contains(needle), "{text}: {e}");
        }
    }

    #[test]
    fn directives_cover_their_periods() {
        let d = "drop@1-2:0.5"
            .parse::<Fault>()
            .unwrap()
            .directive(3, 1e-3, 9)
            .unwrap();
        assert_eq!(
            (d.from_seq, d.until_seq, d.kind),
            (1000, 2000, DIRECTIVE_DROP)
        );
        assert!(d.covers(1000) && d.covers(1999) && !d.covers(2000));
        assert!("kill@1"
            .parse::<Fault>()
            .unwrap()
            .directive(0, 1e-3, 0)
            .is_none());
    }

    #[test]
    fn the_schedule_stalls_once_and_draws_jitter_within_its_bounds() {
        let fault = |s: &str, id| s.parse::<Fault>().unwrap().directive(id, 1e-3, 7).unwrap();
        let mut f =
            ControllerFaults::new(&[fault("stall@0.01:5ms", 0), fault("jitter@0-1:300us", 1)]);
        assert_eq!(f.for_sample(9).stall_ns, 0);
        assert_eq!(f.for_sample(10).stall_ns, 5_000_000);
        assert_eq!(f.for_sample(10).stall_ns, 0, "a stall happens once");
        let delays: Vec<u64> = (0..1000).map(|s| f.for_sample(s).delay_ns).collect();
        assert!(delays.iter().all(|&d| d <= 300_000));
        let mean = delays.iter().sum::<u64>() as f64 / 1000.0;
        assert!((mean / 150_000.0 - 1.0).abs() < 0.1, "mean {mean}");
        assert_eq!(f.for_sample(1000).delay_ns, 0, "outside its window");
    }

    #[test]
    fn reorder_swaps_pairs_insert_draws_its_rate_and_overrun_stretches() {
        let fault = |s: &str, id| s.parse::<Fault>().unwrap().directive(id, 1e-3, 7).unwrap();
        // A window of five samples, 10..15: pairs (10, 11), (12, 13), and 14 alone.
        let mut f = ControllerFaults::new(&[fault("reorder@0.010-0.015", 0)]);
        let swaps: Vec<Swap> = (9..16).map(|s| f.for_sample(s).swap).collect();
        use Swap::*;
        assert_eq!(swaps, [None, First, Second, First, Second, None, None]);
        let mut f = ControllerFaults::new(&[fault("insert@0-1:250", 1)]);
        let n = (0..1000).filter(|&s| f.for_sample(s).insert).count();
        assert!((200..300).contains(&n), "{n} insertions at 250/s over 1 s");
        let mut f =
            ControllerFaults::new(&[fault("overrun@0-0.5:2ms", 2), fault("repeat@0.6-0.7", 3)]);
        assert_eq!(f.for_sample(3).overrun_ns, 2_000_000);
        assert_eq!(f.for_sample(600).overrun_ns, 0);
        assert!(f.for_sample(600).repeat && !f.for_sample(700).repeat);
    }
}
