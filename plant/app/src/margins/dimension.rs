//! The dimensions of a controller's timing margin, and how a value of each becomes a scenario:
//! emulated in simulated time for the search, carried out for real for the confirmation.

use maglev_shared::scenario::{Scenario, MAX_DT_S};
use serde::{Deserialize, Serialize};

/// One way a controller's timing can go wrong.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Dimension {
    /// A fixed added transport delay of every reply (s).
    #[serde(rename = "delay_s")]
    Delay,
    /// A random added delay, uniform in [0, J] per reply (s): the random case.
    #[serde(rename = "jitter_s")]
    Jitter,
    /// An added delay switching between 0 and J in the worst pattern theory finds (s): the
    /// worst case (docs/MODEL.md §8.4).
    #[serde(rename = "jitter_worst_s")]
    JitterWorst,
    /// The probability that a reply is lost.
    #[serde(rename = "drop_rate")]
    DropRate,
    /// The length of one stall of the controller (s).
    #[serde(rename = "stall_s")]
    Stall,
    /// The control period, the controller's design held at the scenario's period (s).
    #[serde(rename = "period_s")]
    Period,
}

/// When the stall starts (s of simulated time): after the start-up transient.
pub const STALL_AT_S: f64 = 1.0;

impl Dimension {
    pub const ALL: [Dimension; 6] = [
        Self::Delay,
        Self::Jitter,
        Self::JitterWorst,
        Self::DropRate,
        Self::Stall,
        Self::Period,
    ];

    /// The key in margins.json and the name on the command line.
    pub fn key(self) -> &'static str {
        match self {
            Self::Delay => "delay_s",
            Self::Jitter => "jitter_s",
            Self::JitterWorst => "jitter_worst_s",
            Self::DropRate => "drop_rate",
            Self::Stall => "stall_s",
            Self::Period => "period_s",
        }
    }

    pub fn parse(s: &str) -> Result<Self, String> {
        Self::ALL.into_iter().find(|d| d.key() == s).ok_or_else(|| {
            format!(
                "unknown dimension '{s}': expected one of {}",
                Self::ALL.map(Self::key).join(", ")
            )
        })
    }

    /// A value as the table shows it.
    pub fn show(self, x: f64) -> String {
        match self {
            Self::DropRate => format!("{:.3}", x),
            _ if x < 1e-3 => format!("{:.1} µs", x * 1e6),
            _ if x < 1.0 => format!("{:.3} ms", x * 1e3),
            _ => format!("{x:.3} s"),
        }
    }

    /// The value at which the search starts (the faultless run), and the largest it tries.
    pub fn range(self, base: &Scenario) -> (f64, f64) {
        let duration = base.duration_s.unwrap_or(1.0);
        match self {
            Self::Delay | Self::Jitter | Self::JitterWorst => (0.0, 1.0_f64.min(duration / 2.0)),
            Self::DropRate => (0.0, 1.0),
            Self::Stall => (0.0, (duration - STALL_AT_S).max(0.0)),
            // No longer than the longest step the models are verified at (a longer one is refused).
            Self::Period => (base.dt_s, (100.0 * base.dt_s).min(MAX_DT_S.max(base.dt_s))),
        }
    }

    /// The finest step between two values that differ in a run: a nanosecond of delay, jitter,
    /// stall or period (what the fault grammar and a real-time period resolve), a millionth of
    /// drop rate. The bisection stops there, whatever its tolerance.
    pub fn resolution(self) -> f64 {
        match self {
            Self::DropRate => 1e-6,
            _ => 1e-9,
        }
    }

    /// A first guess of where the car fails, when theory has none.
    pub fn first_guess(self, base: &Scenario) -> f64 {
        let (lo, hi) = self.range(base);
        match self {
            Self::Delay | Self::Jitter | Self::JitterWorst => base.dt_s,
            Self::DropRate => 0.5,
            Self::Stall => 0.05_f64.min(hi),
            Self::Period => 2.0 * lo,
        }
    }

    /// The scenario with this dimension at `x`. `real`: for a real-time run (a delay is then a
    /// fault the controller carries out, not an emulated one). `pattern`: the worst jitter's
    /// (`1,0`, …), for [`Self::JitterWorst`].
    pub fn apply(self, base: &Scenario, x: f64, real: bool, pattern: &str) -> Scenario {
        let mut s = base.clone();
        let end = base.duration_s.unwrap_or(1.0);
        let us = |v: f64| format!("{:.3}us", v * 1e6);
        match self {
            Self::Delay if real => s.faults.push(format!("delay@0-{end}:{}", us(x))),
            Self::Delay => s.command_delay_s = x,
            Self::Jitter => s.faults.push(format!("jitter@0-{end}:{}", us(x))),
            Self::JitterWorst => s.faults.push(format!("jitter@0-{end}:{}:{pattern}", us(x))),
            Self::DropRate => s.faults.push(format!("drop@0-{end}:{x}")),
            Self::Stall => s.faults.push(format!("stall@{STALL_AT_S}:{}", us(x))),
            Self::Period => {
                // Whole nanoseconds, as a real-time run's period is.
                s.dt_s = (x * 1e9).round() * 1e-9;
                s.design_period_s = Some(base.design_period_s.unwrap_or(base.dt_s));
            }
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn three_seconds() -> Scenario {
        Scenario {
            duration_s: Some(3.0),
            ..Scenario::default()
        }
    }

    #[test]
    fn every_dimension_round_trips_its_key_and_makes_a_valid_scenario() {
        let base = three_seconds();
        for d in Dimension::ALL {
            assert_eq!(Dimension::parse(d.key()), Ok(d));
            let x = d.first_guess(&base);
            for real in [false, true] {
                d.apply(&base, x, real, "1,0").validate().unwrap();
            }
        }
        assert!(Dimension::parse("latency").unwrap_err().contains("delay_s"));
        let real = Dimension::Delay.apply(&base, 7e-4, true, "");
        assert_eq!(real.faults, vec!["delay@0-3:700.000us".to_string()]);
        assert_eq!(real.command_delay_s, 0.0);
    }

    #[test]
    fn every_dimension_at_its_largest_value_makes_a_valid_scenario() {
        let base = three_seconds();
        for d in Dimension::ALL {
            let (_, cap) = d.range(&base);
            for real in [false, true] {
                d.apply(&base, cap, real, "1,0").validate().unwrap();
            }
        }
    }
}
