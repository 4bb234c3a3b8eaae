//! Percentiles, Markdown tables and machine facts for the terminal, the README and the JSON.

use hdrhistogram::Histogram;
use maglev_shared::latency::Percentiles;
use serde::Serialize;

/// Percentiles of a histogram of nanoseconds ([`Percentiles`], the one percentile type), as the
/// bench's JSON writes every latency figure: each key with its unit (`p50_ns`, …, `mean_ns`).
#[derive(Debug, Clone, Copy, Default)]
pub struct Pcts(pub Percentiles);

impl Pcts {
    pub fn of(h: &Histogram<u64>) -> Self {
        Self(Percentiles::of(h))
    }
}

impl std::ops::Deref for Pcts {
    type Target = Percentiles;
    fn deref(&self) -> &Percentiles {
        &self.0
    }
}

impl Serialize for Pcts {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeMap;
        let p = &self.0;
        let mut m = s.serialize_map(Some(8))?;
        m.serialize_entry("count", &p.count)?;
        for (k, v) in [
            ("p50_ns", p.p50),
            ("p90_ns", p.p90),
            ("p99_ns", p.p99),
            ("p999_ns", p.p999),
            ("p9999_ns", p.p9999),
            ("max_ns", p.max),
        ] {
            m.serialize_entry(k, &v)?;
        }
        m.serialize_entry("mean_ns", &p.mean)?;
        m.end()
    }
}

/// A time in ns as µs text with sensible precision.
pub fn us(ns: u64) -> String {
    let v = ns as f64 / 1e3;
    if v < 10.0 {
        format!("{v:.2}")
    } else if v < 1000.0 {
        format!("{v:.1}")
    } else {
        format!("{v:.0}")
    }
}

pub use maglev_plant_app::output::markdown::Table;

/// Where and when the numbers were taken.
#[derive(Debug, Clone, Serialize)]
pub struct Machine {
    pub nproc: usize,
    pub kernel: String,
    pub cpu_model: String,
    /// UTC, ISO 8601.
    pub date: String,
    pub loadavg_start: String,
    pub loadavg_end: String,
}

pub fn loadavg() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .map(|s| s.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
        .unwrap_or_default()
}

/// The 1-minute load average.
pub fn load1() -> f64 {
    loadavg()
        .split_whitespace()
        .next()
        .and_then(|s| s.parse().ok())
        .unwrap_or(0.0)
}

impl Machine {
    pub fn now() -> Self {
        let kernel = std::fs::read_to_string("/proc/sys/kernel/osrelease")
            .map(|s| s.trim().to_string())
            .unwrap_or_default();
        let cpu_model = std::fs::read_to_string("/proc/cpuinfo")
            .ok()
            .and_then(|s| {
                s.lines()
                    .find(|l| l.starts_with("model name"))
                    .and_then(|l| l.split(':').nth(1))
                    .map(|m| m.trim().to_string())
            })
            .unwrap_or_default();
        Self {
            nproc: std::thread::available_parallelism().map_or(1, |n| n.get()),
            kernel,
            cpu_model,
            date: utc_now(),
            loadavg_start: loadavg(),
            loadavg_end: String::new(),
        }
    }
}

/// Now as `YYYY-MM-DDTHH:MM:SSZ` (civil-from-days, no time-zone database needed).
pub fn utc_now() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs()) as i64;
    let (days, rem) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}Z",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_date_is_iso_8601_utc() {
        assert_eq!(utc_now().len(), 20);
    }
}
