//! Axis ranges and tick values: "nice" steps (1, 2, 5 × 10^k), their labels, and the mapping
//! from data to pixels.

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
pub(super) struct Grid {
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

pub(super) fn pad_range(lo: f64, hi: f64) -> (f64, f64) {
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

pub(super) fn nice_grid(lo: f64, hi: f64, target_count: usize) -> Option<Grid> {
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
pub(super) fn format_ticks(ticks: &[f64]) -> Vec<String> {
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
pub(super) fn exp_string(v: f64, digits: usize) -> String {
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

/// Axis mapping data → pixels.
#[derive(Clone, Copy)]
pub(super) struct Axis {
    pub lo: f64,
    pub hi: f64,
    pub p0: f64,
    pub p1: f64,
}

impl Axis {
    pub fn map(&self, v: f64) -> f64 {
        self.p0 + (v - self.lo) / (self.hi - self.lo) * (self.p1 - self.p0)
    }
    pub fn contains(&self, v: f64) -> bool {
        let eps = (self.hi - self.lo) * 1e-9;
        v >= self.lo - eps && v <= self.hi + eps
    }
}

pub(super) fn valid_range(r: Option<(f64, f64)>) -> Option<(f64, f64)> {
    match r {
        Some((a, b)) if a.is_finite() && b.is_finite() && a != b => Some((a.min(b), a.max(b))),
        _ => None,
    }
}

/// Axis range and ticks: a fixed range keeps its bounds (ticks inside it); an automatic range
/// spans the data and is widened to the outer nice ticks.
pub(super) fn axis_ticks(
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

pub(super) fn extend(r: &mut Option<(f64, f64)>, v: f64) {
    if v.is_finite() {
        *r = Some(match *r {
            None => (v, v),
            Some((a, b)) => (a.min(v), b.max(v)),
        });
    }
}
