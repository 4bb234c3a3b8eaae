//! The worst case of jitter: how large a delay that changes from period to period in the worst
//! pattern, each delay in [0, J], a sampled loop takes (Kao & Lincoln, Automatica 40 (2004);
//! Cervin et al., RTCSA 2004). A random delay acts about like its mean; a delay that switches
//! between its bounds in step with the loop's own oscillation can destabilise it well below its
//! constant-delay margin.
//!
//! The loop is that of [`crate::sampled`], with each sample's reply acting `d_n` after it, in
//! the plant's rule (`plant::timing::Arrivals`): at every instant the newest reply that has
//! arrived acts, and an older one never acts after a newer. Over period n the input is piecewise
//! constant, switching where the replies of the last K = ⌊J/T⌋ + 1 samples arrive, so one period
//! is a linear map of the state `(x_n, c_n, u_{n−1} … u_{n−K})` that depends on the delays of
//! samples n−K … n. A periodic pattern of delays `q_0 … q_{L−1}` is stable iff the spectral
//! radius of the product of its L period maps is below 1; its growth per period is that radius
//! to the power 1/L.
//!
//! What is searched: every pattern of length 1 … [`MAX_PATTERN`] whose delays are the bounds 0
//! and J (the switching patterns). The worst one found at J is a proof that J is not tolerated,
//! so the margin reported is an upper bound of the true worst-case margin (a longer pattern, or
//! one with delays inside the bounds, might destabilise the loop earlier); the joint spectral
//! radius over all patterns would be a proof the other way, and is not computed. The constant
//! delay J is among the patterns (all ones), so the margin is never above the constant-delay one.

use crate::eigen::EigenError;
use crate::sampled::{bisect, spectral_radius, zoh, Feedback, Plant};
use nalgebra::DMatrix;

/// The longest switching pattern searched (periods).
pub const MAX_PATTERN: usize = 10;

/// Steps of the scan up to the constant-delay margin, before the bisection.
pub const SCAN_STEPS: usize = 20;

/// One period of the loop, the reply of sample n − j arriving `delays[j]` after its sample
/// (j = 0 … K, K = `delays.len() − 1` ≥ 1, every delay below K·t).
pub fn period_map(p: &Plant, f: &Feedback, t: f64, delays: &[f64]) -> DMatrix<f64> {
    let n = p.a.nrows();
    let k = delays.len() - 1;
    debug_assert!(k >= 1 && delays.iter().all(|&d| d < k as f64 * t));
    let dim = n + 1 + k;
    // The input u_{n−j} as a row over the state: the law for j = 0, a stored input otherwise.
    let row = |j: usize| -> Vec<f64> {
        let mut r = vec![0.0; dim];
        if j == 0 {
            for (ri, k) in r.iter_mut().zip(f.kx.iter()) {
                *ri = -k;
            }
            r[n] = -f.kc;
        } else {
            r[n + j] = 1.0;
        }
        r
    };
    // Arrival of each reply in periods from this period's start; the one acting at the start
    // is the newest arrived by then (u_{n−K} always has).
    let arrival: Vec<f64> = (0..=k).map(|j| delays[j] / t - j as f64).collect();
    let mut acting = (0..=k).find(|&j| arrival[j] <= 0.0).unwrap_or(k);
    let mut events: Vec<(f64, usize)> = (0..acting)
        .filter(|&j| arrival[j] > 0.0 && arrival[j] < 1.0)
        .map(|j| (arrival[j], j))
        .collect();
    events.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    let mut segments: Vec<(f64, f64, usize)> = Vec::new();
    let mut from = 0.0;
    for (at, j) in events {
        // An older reply arriving after a newer one never acts.
        if j < acting {
            segments.push((from, at, acting));
            from = at;
            acting = j;
        }
    }
    segments.push((from, 1.0, acting));
    let (phi, _) = zoh(p, t);
    let mut m = DMatrix::<f64>::zeros(dim, dim);
    m.view_mut((0, 0), (n, n)).copy_from(&phi);
    for (a, b, j) in segments {
        if b <= a {
            continue;
        }
        // The input held over [a, b) of the period, carried to its end.
        let (_, g) = zoh(p, (b - a) * t);
        let g = zoh(p, (1.0 - b) * t).0 * g;
        let r = row(j);
        for i in 0..n {
            for (c, v) in r.iter().enumerate() {
                m[(i, c)] += g[i] * v;
            }
        }
    }
    for i in 0..n {
        m[(n, i)] = t * f.c[i];
    }
    m[(n, n)] = 1.0;
    // The inputs in flight move one place; the newest is this period's law.
    let law = row(0);
    for (c, v) in law.iter().enumerate() {
        m[(n + 1, c)] = *v;
    }
    for j in 2..=k {
        m[(n + j, n + j - 1)] = 1.0;
    }
    m
}

/// The largest |z| of a pattern's product, leaving out a neutral z = 1 if `neutral` (within
/// 1e-6: a product of many maps carries their rounding).
fn radius(m: &DMatrix<f64>, neutral: bool) -> Result<f64, EigenError> {
    spectral_radius(m, neutral.then_some(1e-6))
}

/// Growth per period of the loop under the periodic pattern of delays `pattern` (s), each below
/// `k`·t: the spectral radius of the pattern's product of period maps, to the power 1/L.
pub fn pattern_growth(
    p: &Plant,
    f: &Feedback,
    t: f64,
    k: usize,
    pattern: &[f64],
    neutral: bool,
) -> Result<f64, EigenError> {
    let l = pattern.len();
    let mut prod: Option<DMatrix<f64>> = None;
    for i in 0..l {
        let delays: Vec<f64> = (0..=k)
            .map(|j| pattern[(i + l * (k + 1) - j) % l])
            .collect();
        let m = period_map(p, f, t, &delays);
        prod = Some(match prod {
            None => m,
            Some(acc) => m * acc,
        });
    }
    let r = radius(&prod.expect("a pattern has a period"), neutral)?;
    Ok(r.powf(1.0 / l as f64))
}

/// The worst switching pattern at jitter `j`.
#[derive(Debug, Clone, PartialEq)]
pub struct Worst {
    /// Growth per period (≥ 1: unstable).
    pub growth: f64,
    /// Each period's delay as 0 (none) or 1 (the bound J), repeating.
    pub pattern: Vec<u8>,
}

/// The worst of every switching pattern between 0 and `j` of length 1 … `max_len`.
pub fn worst_pattern(
    p: &Plant,
    f: &Feedback,
    t: f64,
    j: f64,
    max_len: usize,
    neutral: bool,
) -> Result<Worst, EigenError> {
    // Every delay strictly below K·t.
    let k = (j / t).floor() as usize + 1;
    // One period map per window of K + 1 bits that a pattern meets, each computed once.
    let mut maps: std::collections::HashMap<u128, DMatrix<f64>> = Default::default();
    let mut map = |w: u128| -> DMatrix<f64> {
        maps.entry(w)
            .or_insert_with(|| {
                let delays: Vec<f64> = (0..=k)
                    .map(|b| if w >> b & 1 == 1 { j } else { 0.0 })
                    .collect();
                period_map(p, f, t, &delays)
            })
            .clone()
    };
    let mut worst = Worst {
        growth: 0.0,
        pattern: vec![0],
    };
    for len in 1..=max_len {
        for bits in 0..1usize << len {
            // Each pattern once: the smallest of its rotations, and not a shorter one repeated.
            let rot = |r: usize| ((bits >> r) | (bits << (len - r))) & ((1 << len) - 1);
            if (1..len).any(|r| rot(r) < bits || len % r == 0 && rot(r) == bits) {
                continue;
            }
            let bit = |i: isize| (bits >> (i.rem_euclid(len as isize) as usize)) & 1;
            let mut prod: Option<DMatrix<f64>> = None;
            for i in 0..len as isize {
                let w = (0..=k).fold(0u128, |w, b| w | (bit(i - b as isize) as u128) << b);
                let m = map(w);
                prod = Some(match prod {
                    None => m,
                    Some(acc) => m * acc,
                });
            }
            let g = radius(&prod.expect("len ≥ 1"), neutral)?.powf(1.0 / len as f64);
            // A longer pattern only if it is worse beyond rounding.
            if g > worst.growth * (1.0 + 1e-9) {
                worst = Worst {
                    growth: g,
                    pattern: (0..len).map(|i| bit(i as isize) as u8).collect(),
                };
            }
        }
    }
    Ok(worst)
}

/// The largest J (s) at which no switching pattern of length ≤ `max_len` destabilises the
/// loop, to a relative 1e-3, with the worst pattern just above it; `None` if none does up to
/// `limit_s`. The constant delay is one of the patterns, so the margin is at most the
/// constant-delay margin `constant_s` (when known): scanned in [`SCAN_STEPS`] steps up to it
/// (a tenth of a period each if unknown), then bisected.
pub fn worst_case_margin(
    p: &Plant,
    f: &Feedback,
    t: f64,
    max_len: usize,
    neutral: bool,
    limit_s: f64,
    constant_s: Option<f64>,
) -> Result<Option<(f64, Worst)>, EigenError> {
    let unstable = |j: f64| -> Result<bool, EigenError> {
        Ok(worst_pattern(p, f, t, j, max_len, neutral)?.growth >= 1.0)
    };
    if unstable(0.0)? {
        return Ok(Some((0.0, worst_pattern(p, f, t, 0.0, max_len, neutral)?)));
    }
    // Just past the constant-delay margin the constant pattern is unstable: the scan's end.
    let (end, step) = match constant_s {
        Some(c) => {
            let end = (c * (1.0 + 2e-3)).min(limit_s);
            (end, end / SCAN_STEPS as f64)
        }
        None => (limit_s, 0.1 * t),
    };
    let mut good = 0.0;
    while good < end {
        let next = (good + step).min(end);
        if unstable(next)? {
            let m = bisect(good, next, 1e-3, |j| unstable(j).map(|u| !u))?;
            // The worst pattern just past the margin (where it is unstable).
            let w = worst_pattern(p, f, t, next.min(m * (1.0 + 2e-3)), max_len, neutral)?;
            return Ok(Some((m, w)));
        }
        good = next;
    }
    Ok(None)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampled;
    use nalgebra::DVector;

    /// A double integrator under PD-like state feedback with an integrator: a loop whose delay
    /// margin is a fraction of its period.
    fn loop_() -> (Plant, Feedback, f64) {
        let p = Plant {
            a: DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 0.0, 0.0]),
            b: DVector::from_vec(vec![0.0, 1.0]),
        };
        let f = Feedback {
            kx: DVector::from_vec(vec![40.0, 9.0]),
            kc: 100.0,
            c: DVector::from_vec(vec![1.0, 0.0]),
        };
        (p, f, 0.01)
    }

    #[test]
    fn a_constant_pattern_is_the_constant_delay_loop() {
        let (p, f, t) = loop_();
        for d in [0.0, 0.3 * t, 0.9 * t, 1.4 * t] {
            let k = (d / t).floor() as usize + 1;
            let g = pattern_growth(&p, &f, t, k, &[d], false).unwrap();
            let r = sampled::max_abs(&p, &f, t, d, false).unwrap();
            assert!((g - r).abs() < 1e-9, "delay {d}: {g} vs {r}");
        }
    }

    #[test]
    fn the_worst_pattern_is_below_the_constant_delay_margin_and_found_by_search() {
        let (p, f, t) = loop_();
        let constant = sampled::delay_margin(&p, &f, t, false, 1.0)
            .unwrap()
            .unwrap();
        let (worst, w) = worst_case_margin(&p, &f, t, 8, false, 1.0, Some(constant))
            .unwrap()
            .unwrap();
        let unknown = worst_case_margin(&p, &f, t, 8, false, 1.0, None)
            .unwrap()
            .unwrap();
        assert!(
            (unknown.0 / worst - 1.0).abs() < 2e-3,
            "{} vs {worst}",
            unknown.0
        );
        assert!(worst <= constant * (1.0 + 1e-3), "{worst} vs {constant}");
        // Just above the margin the pattern found is unstable, just below nothing is.
        let bits: Vec<f64> = w
            .pattern
            .iter()
            .map(|&b| f64::from(b) * worst * 1.01)
            .collect();
        let k = (worst * 1.01 / t).floor() as usize + 1;
        assert!(pattern_growth(&p, &f, t, k, &bits, false).unwrap() >= 1.0);
        assert!(
            worst_pattern(&p, &f, t, worst * 0.99, 8, false)
                .unwrap()
                .growth
                < 1.0
        );
    }
}
