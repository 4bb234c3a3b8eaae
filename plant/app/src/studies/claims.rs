//! The paper's claims (MODEL-NOTES, "What the paper claims"), each judged from the sweep runs
//! with the numbers it rests on. Each test is stated in `rule` so a reader can disagree with
//! the threshold, not guess it.

use super::jobs::{Excitation, Point};
use super::study_model::StudyModel;
use serde::{Deserialize, Serialize};
use serde_json::{json, Value};

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Claim {
    /// Which model's runs the verdict is on (`paper`, `ems`).
    pub model: StudyModel,
    pub id: u32,
    /// `a`, `b` when a claim is judged in parts (claim 4: MG-1 vs MG-2, the magnet sweep).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub part: Option<String>,
    pub claim: String,
    pub rule: String,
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

/// The verdicts on one model's runs (`speed`, `magnets` hold that model's points only).
pub fn evaluate(model: StudyModel, speed: &[Point], magnets: &[Point]) -> Vec<Claim> {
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

    // 4a. MG-2 responds less than MG-1 under seismic input (without it a_l,max is the
    // irregularity's, which is not the claim).
    let mut ev4a = serde_json::Map::new();
    let mut mg2_lower = 0;
    let mut total = 0;
    for e in [Excitation::Uniform, Excitation::Wave100] {
        for (a, b) in series(speed, "MG-1", e).zip(series(speed, "MG-2", e)) {
            total += 1;
            mg2_lower += usize::from(b.a_l_max < a.a_l_max);
        }
        ev4a.insert(
            format!("a_l MG-2 over MG-1, {}", e.label()),
            json!(mean(
                series(speed, "MG-2", e)
                    .zip(series(speed, "MG-1", e))
                    .map(|(b, a)| b.a_l_max / a.a_l_max)
            )),
        );
    }
    ev4a.insert(
        "speed points where MG-2 is lower".into(),
        json!({"lower": mg2_lower, "of": total}),
    );
    let holds4a = 2 * mg2_lower > total;

    // 4b. More magnets, lower a_l (the magnet sweep, M0 fixed).
    let mut ev4b = serde_json::Map::new();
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
            ev4b.insert(
                format!("a_l vs K slope, {}", e.label()),
                json!({"slope_per_magnet": s, "points": pts}),
            );
        }
    }
    let holds4b = k_trend;

    // 5. Even at 11 gal, multi-support motion changes the lateral response significantly.
    let mut ev5 = serde_json::Map::new();
    let mut holds5 = true;
    for v in vehicles {
        let r = ratio(speed, v, Excitation::Wave100, Excitation::None, al);
        holds5 &= r > 1.2;
        ev5.insert(v.into(), json!({"a_l_wave_over_none": r}));
    }

    let claim = |id: u32,
                 part: Option<&str>,
                 text: &str,
                 rule: &str,
                 holds: bool,
                 evidence: serde_json::Map<String, Value>| Claim {
        model,
        id,
        part: part.map(str::to_string),
        claim: text.into(),
        rule: rule.into(),
        holds,
        evidence: evidence.into(),
    };
    vec![
        claim(
            1,
            None,
            "a_l,max and a_v,max grow with speed over 40–100 km/h (Figs. 9–10)",
            "for each vehicle and excitation, the least-squares slope against speed is positive for both and the 100 km/h value exceeds the 40 km/h value",
            holds1,
            ev1,
        ),
        claim(
            2,
            None,
            "uniform lateral ground motion raises a_l,max considerably but hardly changes a_v,max",
            "averaged over speeds, a_l(uniform)/a_l(none) > 1.5 and |a_v(uniform)/a_v(none) − 1| < 0.1, for both vehicles (alignment irregularity on)",
            holds2,
            ev2,
        ),
        claim(
            3,
            None,
            "wave passage (v_s = 100 m/s) raises a_l,max further than uniform motion",
            "averaged over speeds a_l(wave)/a_l(uniform) > 1, and wave passage is higher at most speeds, for both vehicles",
            holds3,
            ev3,
        ),
        claim(
            4,
            Some("a"),
            "MG-2 (16 magnets) responds less than MG-1 (6 magnets)",
            "under seismic input (uniform and wave passage), MG-2's a_l,max is below MG-1's at most speed points",
            holds4a,
            ev4a,
        ),
        claim(
            4,
            Some("b"),
            "more magnets, lower a_l,max (Fig. 11)",
            "a_l,max falls with K (negative least-squares slope) in the magnet sweep, under uniform and wave-passage input",
            holds4b,
            ev4b,
        ),
        claim(
            5,
            None,
            "even at PGA 11 gal, multi-support motion changes the lateral response significantly",
            "averaged over speeds, a_l(wave)/a_l(none) > 1.2 for both vehicles (alignment irregularity on)",
            holds5,
            ev5,
        ),
    ]
}
