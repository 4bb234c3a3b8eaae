//! Finding a margin: probes (one run at one value: did the car stay in its gap band?) and the
//! bisection between the largest value that survived and the smallest that failed.

use super::dimension::Dimension;
use anyhow::Result;
use maglev_plant::closed_loop::ClosedLoop;
use maglev_plant::model::Model;
use maglev_plant::observe::CarReading;
use maglev_shared::scenario::Scenario;
use serde::{Deserialize, Serialize};

/// What counts as a failure: contact, or a gap outside gap0 ± band.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Band {
    pub gap0_m: f64,
    pub band_m: f64,
}

impl Band {
    pub fn within(&self, gap_min_m: f64, gap_max_m: f64, contact: bool) -> bool {
        !contact && gap_min_m >= self.gap0_m - self.band_m && gap_max_m <= self.gap0_m + self.band_m
    }
}

/// One run at one value.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Probe {
    pub value: f64,
    pub survived: bool,
    /// The gap's extremes over the run (until it failed, if it did) (m).
    pub gap_min_m: f64,
    pub gap_max_m: f64,
    pub contact: bool,
    /// When it left the band (s of simulated time), if it did.
    pub failed_at_s: Option<f64>,
}

/// A run of `scenario` in this process (the law in the loop, its timing emulated), stopped as
/// soon as the car leaves the band.
pub fn in_process(scenario: &Scenario, band: &Band, value: f64) -> Result<Probe> {
    in_process_model(crate::inputs::model_unchecked(scenario)?, band, value)
}

/// [`in_process`] of a model already built.
pub fn in_process_model(model: Model, band: &Band, value: f64) -> Result<Probe> {
    let mut lp = ClosedLoop::new(model)?;
    let (mut lo, mut hi, mut contact) = (f64::INFINITY, f64::NEG_INFINITY, false);
    while !lp.finished() {
        lp.period();
        let Some(r) = CarReading::of(lp.sim()) else {
            anyhow::bail!("margins need a magnet-borne car (mg1 or mg2)");
        };
        lo = lo.min(r.gap_z_min);
        hi = hi.max(r.gap_z_max);
        contact |= r.contact;
        // A NaN gap is a car lost to the numbers: a failure.
        if !band.within(lo, hi, contact) || r.gap_z_min.is_nan() {
            return Ok(Probe {
                value,
                survived: false,
                gap_min_m: lo,
                gap_max_m: hi,
                contact,
                failed_at_s: Some(lp.sim().time_s()),
            });
        }
    }
    Ok(Probe {
        value,
        survived: true,
        gap_min_m: lo,
        gap_max_m: hi,
        contact,
        failed_at_s: None,
    })
}

/// Where a dimension's margin lies.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Search {
    /// The largest value that survived and the smallest that failed; no failure up to the
    /// largest value tried leaves `failed` empty.
    pub survived: f64,
    pub failed: Option<f64>,
    /// Every run, in the order made.
    pub probes: Vec<Probe>,
}

impl Search {
    /// The margin: the middle of the final bracket.
    pub fn threshold(&self) -> Option<f64> {
        self.failed.map(|f| 0.5 * (self.survived + f))
    }
}

/// Bisects `dim` from its faultless value (known to survive) to `tolerance` (relative), or to the
/// dimension's [`Dimension::resolution`] if that is coarser (a tolerance of 1e-16 ends there, not
/// never): the first value tried is `guess` (theory's prediction, or the dimension's first
/// guess), doubled until a run fails or the dimension's largest value survives.
pub fn bisect(
    dim: Dimension,
    base: &Scenario,
    guess: Option<f64>,
    tolerance: f64,
    mut probe: impl FnMut(f64) -> Result<Probe>,
) -> Result<Search> {
    let (start, cap) = dim.range(base);
    let mut probes = Vec::new();
    let mut lo = start;
    let mut hi = guess
        .filter(|g| g.is_finite() && *g > start)
        .unwrap_or_else(|| dim.first_guess(base))
        .min(cap);
    // Bracket: double until a run fails.
    loop {
        let p = probe(hi)?;
        let survived = p.survived;
        probes.push(p);
        if !survived {
            break;
        }
        lo = hi;
        if hi >= cap {
            return Ok(Search {
                survived: lo,
                failed: None,
                probes,
            });
        }
        hi = (2.0 * hi).min(cap);
    }
    while hi - lo > (tolerance * hi).max(dim.resolution()) {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        let p = probe(mid)?;
        if p.survived {
            lo = mid;
        } else {
            hi = mid;
        }
        probes.push(p);
    }
    Ok(Search {
        survived: lo,
        failed: Some(hi),
        probes,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fake(threshold: f64) -> impl FnMut(f64) -> Result<Probe> {
        move |x| {
            Ok(Probe {
                value: x,
                survived: x < threshold,
                gap_min_m: 0.01,
                gap_max_m: 0.03,
                contact: x >= threshold,
                failed_at_s: None,
            })
        }
    }

    #[test]
    fn the_bisection_brackets_the_threshold_to_the_tolerance() {
        let base = Scenario {
            duration_s: Some(10.0),
            ..Scenario::default()
        };
        for (guess, threshold) in [(None, 3.3e-3), (Some(7e-4), 7.2e-4), (Some(5e-3), 1.1e-4)] {
            let s = bisect(Dimension::Delay, &base, guess, 0.02, fake(threshold)).unwrap();
            let f = s.failed.unwrap();
            assert!(s.survived < threshold && threshold <= f, "{s:?}");
            assert!(f - s.survived <= 0.02 * f);
            assert!((s.threshold().unwrap() / threshold - 1.0).abs() < 0.02);
        }
        // A tolerance finer than the dimension resolves ends on its resolution, not never.
        let s = bisect(Dimension::Delay, &base, None, 1e-16, fake(3.3e-3)).unwrap();
        let f = s.failed.unwrap();
        assert!(f - s.survived <= Dimension::Delay.resolution(), "{s:?}");
        assert!(s.probes.len() < 40, "{} probes", s.probes.len());
        // Nothing fails up to the largest value: no threshold, the largest value survived.
        let s = bisect(Dimension::DropRate, &base, None, 0.02, fake(2.0)).unwrap();
        assert_eq!((s.survived, s.failed), (1.0, None));
    }
}
