//! The paper's claims (MODEL-NOTES, "What the paper claims"), each judged from the sweep runs
//! with the numbers it rests on. Each test is stated in `rule` so a reader can disagree with
//! the threshold, not guess it.

use super::jobs::{Excitation, Point};
use serde::Serialize;
use serde_json::{json, Value};

#[derive(Debug, Clone, Serialize)]
pub struct Claim {
    pub id: u32,
    pub claim: &'static str,
    pub rule: &'static str,
    pub holds: bool,
    pub evidence: Value,
}

fn series<'a>(
    pts: &'a [Point],
    vehicle: &'a str,
    e: Excitation,
) -> impl Iterator<Item = &'a Point> + 'a {
    pts.iter()
        .filter(move |p| p.vehicle == vehicle && p.excitation == e)
}

/// Least-squares slope of y against x.
fn slope(xy: &[(f64, f64)]) -> f64 {
    let n = xy.len() as f64;
    let mx = xy.iter().map(|p| p.0).sum::<f64>() / n;
    let my = xy.iter().map(|p| p.1).sum::<f64>() / n;
    let sxy: f64 = xy.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let sxx: f64 = xy.iter().map(|p| (p.0 - mx).powi(2)).sum();
    sxy / sxx
}

fn mean(v: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = v.fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    s / n.max(1) as f64
}

/// Ratio of `f` between two excitations, averaged over speeds, for a vehicle.
fn ratio(
    pts: &[Point],
    vehicle: &str,
    num: Excitation,
    den: Excitation,
    f: fn(&Point) -> f64,
) -> f64 {
    mean(
        series(pts, vehicle, num)
            .zip(series(pts, vehicle, den))
            .map(|(a, b)| f(a) / f(b)),
    )
}

pub fn evaluate(speed: &[Point], magnets: &[Point]) -> Vec<Claim> {
    let vehicles = ["MG-1", "MG-2"];
    let al = |p: &Point| p.a_l_max;
    let av = |p: &Point| p.a_v_max;

    // 1. Growth with speed.
    let mut ev1 = serde_json::Map::new();
    let mut holds1 = true;
    for v in vehicles {
        for e in Excitation::ALL {
            let s: Vec<&Point> = series(speed, v, e).collect();
            if s.len() < 2 {
                continue;
            }
            let sl = slope(
                &s.iter()
                    .map(|p| (p.speed_kmh, p.a_l_max))
                    .collect::<Vec<_>>(),
            );
            let sv = slope(
                &s.iter()
                    .map(|p| (p.speed_kmh, p.a_v_max))
                    .collect::<Vec<_>>(),
            );
            let (lo, hi) = (s[0], s[s.len() - 1]);
            let ok = sl > 0.0 && sv > 0.0 && hi.a_l_max > lo.a_l_max && hi.a_v_max > lo.a_v_max;
            holds1 &= ok;
            ev1.insert(
                format!("{v}, {}", e.label()),
                json!({"a_l_slope_per_kmh": sl, "a_v_slope_per_kmh": sv,
                       "a_l_40": lo.a_l_max, "a_l_100": hi.a_l_max,
                       "a_v_40": lo.a_v_max, "a_v_100": hi.a_v_max, "grows": ok}),
            );
        }
    }

    // 2. Uniform motion raises a_l considerably, hardly changes a_v.
    let mut ev2 = serde_json::Map::new();
    let mut holds2 = true;
    for v in vehicles {
        let rl = ratio(speed, v, Excitation::Uniform, Excitation::None, al);
        let rv = ratio(speed, v, Excitation::Uniform, Excitation::None, av);
        holds2 &= rl > 1.5 && (rv - 1.0).abs() < 0.1;
        ev2.insert(
            v.into(),
            json!({"a_l_uniform_over_none": rl, "a_v_uniform_over_none": rv}),
        );
    }

    // 3. Wave passage raises a_l further than uniform motion.
    let mut ev3 = serde_json::Map::new();
    let mut holds3 = true;
    for v in vehicles {
        let r = ratio(speed, v, Excitation::Wave100, Excitation::Uniform, al);
        let higher = series(speed, v, Excitation::Wave100)
            .zip(series(speed, v, Excitation::Uniform))
            .filter(|(w, u)| w.a_l_max > u.a_l_max)
            .count();
        let n = series(speed, v, Excitation::Wave100).count();
        holds3 &= r > 1.0 && 2 * higher > n;
        ev3.insert(
            v.into(),
            json!({"a_l_wave_over_uniform": r, "speeds_where_wave_is_higher": higher, "speeds": n}),
        );
    }

    // 4. MG-2 responds less than MG-1; more magnets, lower a_l.
    let mut ev4 = serde_json::Map::new();
    let mut mg2_lower = 0;
    let mut total = 0;
    for e in Excitation::ALL {
        for (a, b) in series(speed, "MG-1", e).zip(series(speed, "MG-2", e)) {
            total += 1;
            mg2_lower += usize::from(b.a_l_max < a.a_l_max);
        }
        ev4.insert(
            format!("a_l MG-2 over MG-1, {}", e.label()),
            json!(mean(
                series(speed, "MG-2", e)
                    .zip(series(speed, "MG-1", e))
                    .map(|(b, a)| b.a_l_max / a.a_l_max)
            )),
        );
    }
    let mut k_trend = true;
    for e in [Excitation::Uniform, Excitation::Wave100] {
        let pts: Vec<(f64, f64)> = magnets
            .iter()
            .filter(|p| p.excitation == e)
            .map(|p| (p.magnets as f64, p.a_l_max))
            .collect();
        if pts.len() >= 2 {
            let s = slope(&pts);
            k_trend &= s < 0.0;
            ev4.insert(
                format!("a_l vs K slope, {}", e.label()),
                json!({"slope_per_magnet": s, "points": pts}),
            );
        }
    }
    ev4.insert(
        "speed points where MG-2 is lower".into(),
        json!({"lower": mg2_lower, "of": total}),
    );
    let holds4 = 2 * mg2_lower > total && k_trend;

    // 5. Even at 11 gal, multi-support motion changes the lateral response significantly.
    let mut ev5 = serde_json::Map::new();
    let mut holds5 = true;
    for v in vehicles {
        let r = ratio(speed, v, Excitation::Wave100, Excitation::None, al);
        holds5 &= r > 1.2;
        ev5.insert(v.into(), json!({"a_l_wave_over_none": r}));
    }

    vec![
        Claim {
            id: 1,
            claim: "a_l,max and a_v,max grow with speed over 40–100 km/h (Figs. 9–10)",
            rule: "for each vehicle and excitation, the least-squares slope against speed is positive for both and the 100 km/h value exceeds the 40 km/h value",
            holds: holds1,
            evidence: ev1.into(),
        },
        Claim {
            id: 2,
            claim: "uniform lateral ground motion raises a_l,max considerably but hardly changes a_v,max",
            rule: "averaged over speeds, a_l(uniform)/a_l(none) > 1.5 and |a_v(uniform)/a_v(none) − 1| < 0.1, for both vehicles",
            holds: holds2,
            evidence: ev2.into(),
        },
        Claim {
            id: 3,
            claim: "wave passage (v_s = 100 m/s) raises a_l,max further than uniform motion",
            rule: "averaged over speeds a_l(wave)/a_l(uniform) > 1, and wave passage is higher at most speeds, for both vehicles",
            holds: holds3,
            evidence: ev3.into(),
        },
        Claim {
            id: 4,
            claim: "MG-2 (16 magnets) responds less than MG-1 (6 magnets); more magnets, lower a_l,max (Fig. 11)",
            rule: "MG-2's a_l,max is below MG-1's at most speed points, and a_l,max falls with K (negative slope) in the magnet sweep",
            holds: holds4,
            evidence: ev4.into(),
        },
        Claim {
            id: 5,
            claim: "even at PGA 11 gal, multi-support motion changes the lateral response significantly",
            rule: "averaged over speeds, a_l(wave)/a_l(none) > 1.2 for both vehicles",
            holds: holds5,
            evidence: ev5.into(),
        },
    ]
}
