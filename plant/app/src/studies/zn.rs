//! The Ziegler–Nichols tuning run (Sec. 7.1, Fig. 5, Table 3): with K_i = 0, raise K_p and
//! look for the gain at which the average control error Σe_k/(Kγ_z0) first oscillates without
//! decaying. Each run starts the car 1 mm above its nominal gap over a rigid, smooth guideway
//! and records the free response; the growth rate and period of the oscillation are fitted.

use super::jobs::vehicle_name;
use crate::output::csv::write_csv;
use crate::plot::{Chart, Panel, Reference, Series};
use anyhow::Result;
use maglev_plant::car::VERTICAL;
use maglev_plant::closed_loop::ClosedLoop;
use maglev_plant::model::Model;
use maglev_shared::scenario::{Scenario, VehicleKind};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ZnJob {
    pub vehicle: VehicleKind,
    pub kp: f64,
    pub duration_s: f64,
}

/// Amplitude change per cycle below which an oscillation counts as sustained.
const SUSTAINED_PER_CYCLE: f64 = 0.01;

pub fn jobs(quick: bool) -> Vec<ZnJob> {
    let kps: &[f64] = if quick {
        &[0.05, 0.13, 0.2]
    } else {
        &[0.02, 0.05, 0.1, 0.13, 0.15, 0.17, 0.2, 0.3, 0.4]
    };
    let duration_s = if quick { 8.0 } else { 15.0 };
    [VehicleKind::Mg1, VehicleKind::Mg2]
        .into_iter()
        .flat_map(|vehicle| {
            kps.iter().map(move |&kp| ZnJob {
                vehicle,
                kp,
                duration_s,
            })
        })
        .collect()
}

/// The average control error history of one run, every 2 ms.
pub fn run_one(job: &ZnJob) -> Result<Vec<(f64, f64)>> {
    let s = Scenario {
        vehicle: job.vehicle,
        kp: Some(job.kp),
        ki: Some(0.0),
        rigid_guideway: true,
        seismic: false,
        irregularity: false,
        duration_s: Some(job.duration_s),
        ..Scenario::default()
    };
    let model = Model::build(&s)?;
    let gamma0 = model.vehicle.gamma_z0();
    let mut lp = ClosedLoop::new(model)?;
    lp.sim_mut().displace_car(VERTICAL, 1e-3);
    let mut out = Vec::new();
    lp.run(|sim| {
        if sim.step_index().is_multiple_of(2) {
            let m = sim.magnets();
            let e: f64 =
                m.iter().map(|m| (gamma0 - m.gamma) / gamma0).sum::<f64>() / m.len() as f64;
            out.push((sim.time_s(), e));
        }
    });
    Ok(out)
}

/// Fitted oscillation of one run.
#[derive(Debug, Clone, Serialize)]
pub struct Oscillation {
    pub kp: f64,
    /// Period from the zero crossings (s).
    pub period_s: f64,
    /// Exponential growth rate of the envelope (1/s): > 0 grows.
    pub growth_per_s: f64,
    /// Relative amplitude change per cycle.
    pub change_per_cycle: f64,
    /// Largest |error| after the first half second: above [`NONLINEAR`] the loop left the
    /// linear range (a limit cycle, gaps swinging by centimetres).
    pub error_max: f64,
    /// `decaying`, `sustained` (within ±1 % per cycle), `growing`, or `limit cycle`.
    pub behaviour: &'static str,
    pub sustained_or_growing: bool,
}

/// An average control error beyond this is far outside the linearised loop.
const NONLINEAR: f64 = 0.05;

/// The outcome for one vehicle.
#[derive(Debug, Clone, Serialize)]
pub struct ZnResult {
    pub vehicle: &'static str,
    /// The critical gain, or null when none exists in the searched range.
    pub k_cr: Option<f64>,
    pub t_cr_s: Option<f64>,
    /// Z-N gains from our K_cr, T_cr (when they exist).
    pub kp_rule: Option<f64>,
    pub ki_rule: Option<f64>,
    /// The period at the paper's K_cr = 0.2 (Table 3: 0.65 s MG-1, 0.67 s MG-2).
    pub period_at_paper_k_cr_s: Option<f64>,
    pub verdict: String,
    pub evidence: Vec<Oscillation>,
}

/// The K_p at which the sampled PI on the coil goes unstable: with the voltage held over a
/// period T, the current loop's pole is e^(−a) − (1 − e^(−a)) K_p/(R0 h_z0), a = R0 h_z0 T/Γ0;
/// it reaches −1 at K_p = R0 h_z0 (1 + e^(−a))/(1 − e^(−a)).
pub fn sampled_gain_limit() -> f64 {
    let v = maglev_shared::params::VehicleParams::preset(maglev_shared::params::VehiclePreset::Mg1);
    let r0h = v.resistance_ohm * v.gap_z0_m;
    let a = r0h * Scenario::default().dt_s / v.gamma0_hm;
    r0h * (1.0 + (-a).exp()) / (1.0 - (-a).exp())
}

fn fit(kp: f64, x: &[(f64, f64)]) -> Oscillation {
    let tail: Vec<(f64, f64)> = x.iter().copied().filter(|(t, _)| *t > 0.5).collect();
    let mean = tail.iter().map(|p| p.1).sum::<f64>() / tail.len().max(1) as f64;
    let mut ups = Vec::new();
    let mut peaks: Vec<(f64, f64)> = Vec::new();
    let mut current = (0.0, 0.0f64);
    for w in tail.windows(2) {
        let (a, b) = (w[0].1 - mean, w[1].1 - mean);
        if a.abs() > current.1.abs() {
            current = (w[0].0, a);
        }
        if (a < 0.0) != (b < 0.0) {
            if a < 0.0 {
                ups.push(w[0].0 + (w[1].0 - w[0].0) * (-a) / (b - a));
            }
            if current.1 != 0.0 {
                peaks.push((current.0, current.1.abs()));
            }
            current = (0.0, 0.0);
        }
    }
    let period_s = if ups.len() >= 2 {
        (ups[ups.len() - 1] - ups[0]) / (ups.len() - 1) as f64
    } else {
        f64::NAN
    };
    // Least-squares slope of ln(peak) against time.
    let pts: Vec<(f64, f64)> = peaks
        .iter()
        .filter(|p| p.1 > 0.0)
        .map(|p| (p.0, p.1.ln()))
        .collect();
    let n = pts.len() as f64;
    let growth_per_s = if pts.len() >= 3 {
        let (mt, my) = (
            pts.iter().map(|p| p.0).sum::<f64>() / n,
            pts.iter().map(|p| p.1).sum::<f64>() / n,
        );
        let sxy: f64 = pts.iter().map(|p| (p.0 - mt) * (p.1 - my)).sum();
        let sxx: f64 = pts.iter().map(|p| (p.0 - mt).powi(2)).sum();
        sxy / sxx
    } else {
        f64::NAN
    };
    let change_per_cycle = (growth_per_s * period_s).exp() - 1.0;
    let error_max = tail.iter().map(|p| (p.1 - mean).abs()).fold(0.0, f64::max);
    let behaviour = if error_max > NONLINEAR {
        "limit cycle"
    } else if change_per_cycle < -SUSTAINED_PER_CYCLE {
        "decaying"
    } else if change_per_cycle <= SUSTAINED_PER_CYCLE {
        "sustained"
    } else {
        "growing"
    };
    Oscillation {
        kp,
        period_s,
        growth_per_s,
        change_per_cycle,
        error_max,
        behaviour,
        sustained_or_growing: change_per_cycle > -SUSTAINED_PER_CYCLE || error_max > NONLINEAR,
    }
}

pub fn analyse(jobs: &[ZnJob], runs: &[Vec<(f64, f64)>]) -> Vec<ZnResult> {
    [VehicleKind::Mg1, VehicleKind::Mg2]
        .into_iter()
        .map(|v| {
            let evidence: Vec<Oscillation> = jobs
                .iter()
                .zip(runs)
                .filter(|(j, _)| j.vehicle == v)
                .map(|(j, r)| fit(j.kp, r))
                .collect();
            // Z-N assumes decay below K_cr and sustained oscillation at it.
            let first_sustained = evidence.iter().position(|o| o.sustained_or_growing);
            let (k_cr, t_cr) = match first_sustained {
                Some(i) if i > 0 => (Some(evidence[i].kp), Some(evidence[i].period_s)),
                _ => (None, None),
            };
            let at_paper = evidence
                .iter()
                .find(|o| (o.kp - 0.2).abs() < 1e-9)
                .map(|o| o.period_s);
            let verdict = match k_cr {
                Some(k) => format!(
                    "sustained oscillation first at K_p = {k} (decaying below it): K_cr = {k}"
                ),
                None if evidence.iter().all(|o| o.sustained_or_growing) => {
                    let band: Vec<&Oscillation> =
                        evidence.iter().filter(|o| o.behaviour == "sustained").collect();
                    let k_star = sampled_gain_limit();
                    let unstable: Vec<f64> = evidence
                        .iter()
                        .filter(|o| o.behaviour == "limit cycle" && o.kp > k_star)
                        .map(|o| o.kp)
                        .collect();
                    let low = evidence.first();
                    format!(
                        "no critical gain in the Z-N sense: with K_i = 0 the oscillation decays at no K_p tried, so there is no stable range below a K_cr. At the smallest gain (K_p = {}) it grows by {:+.1}% per cycle (the coil lag Γ0 destabilises the heave loop, less as K_p rises — the opposite of what the rule assumes); {} it is sustained within ±1% per cycle{}; from K_p = {} on the sampled current loop itself is unstable (its fast mode passes z = −1 at K_p ≈ {:.3} for the 1 ms period) and the car falls into a limit cycle. Table 3's K_cr = 0.2, T_cr = 0.65/0.67 s compare with the Γ0 → 0 theory, where every K_p oscillates undamped with period 2π√((K_p + R0 h_z0)/(2 R0 g)) = 0.666 s at 0.2.",
                        low.map_or(f64::NAN, |o| o.kp),
                        100.0 * low.map_or(f64::NAN, |o| o.change_per_cycle),
                        match (band.first(), band.last()) {
                            (Some(a), Some(b)) => format!("for K_p = {}–{}", a.kp, b.kp),
                            _ => "at no gain".into(),
                        },
                        match (band.first(), band.last()) {
                            (Some(a), Some(b)) => format!(
                                ", with periods {:.2}–{:.2} s",
                                a.period_s, b.period_s
                            ),
                            _ => String::new(),
                        },
                        unstable.first().map_or("—".to_string(), |k| k.to_string()),
                        k_star
                    )
                }
                None => "no critical gain in the searched range: the oscillation decays at every K_p tried".into(),
            };
            ZnResult {
                vehicle: vehicle_name(v),
                k_cr,
                t_cr_s: t_cr,
                kp_rule: k_cr.map(|k| 0.45 * k),
                ki_rule: k_cr.zip(t_cr).map(|(k, t)| 0.54 * k / t),
                period_at_paper_k_cr_s: at_paper,
                verdict,
                evidence,
            }
        })
        .collect()
}

pub fn write(
    dir: &Path,
    jobs: &[ZnJob],
    runs: &[Vec<(f64, f64)>],
    results: &[ZnResult],
) -> Result<Vec<PathBuf>> {
    let mut files = Vec::new();
    let p = dir.join("zn_tuning.csv");
    write_csv(
        &p,
        "vehicle,kp,period_s,growth_per_s,change_per_cycle,error_max,behaviour",
        results.iter().flat_map(|r| {
            r.evidence.iter().map(move |o| {
                format!(
                    "{},{},{},{},{},{},{}",
                    r.vehicle,
                    o.kp,
                    o.period_s,
                    o.growth_per_s,
                    o.change_per_cycle,
                    o.error_max,
                    o.behaviour
                )
            })
        }),
    )?;
    files.push(p);
    let mut chart = Chart::new(
        "Fig. 5 — average control error Σe_k/(Kγ_z0) with K_i = 0 (1 mm initial offset)",
        "time (s)",
    );
    for v in [VehicleKind::Mg1, VehicleKind::Mg2] {
        let mut panel = Panel::new(format!("{} error (–)", vehicle_name(v)));
        for (j, r) in jobs.iter().zip(runs).filter(|(j, _)| j.vehicle == v) {
            if [0.05, 0.13, 0.2].iter().any(|k| (k - j.kp).abs() < 1e-9) {
                panel = panel.series(Series::line(format!("K_p = {}", j.kp), r.iter().copied()));
            }
        }
        panel.references.push(Reference {
            y: 0.0,
            label: String::new(),
        });
        chart = chart.panel(panel);
    }
    let p = dir.join("fig5_zn_tuning.svg");
    chart.write(&p)?;
    files.push(p);
    Ok(files)
}
