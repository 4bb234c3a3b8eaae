//! The job list of the studies: which crossings make up each sweep, and what one gives.

use super::study_model::StudyModel;
use anyhow::Result;
use maglev_plant::closed_loop::ClosedLoop;
use maglev_plant::model::Model;
use maglev_shared::params::CarKind;
use maglev_shared::scenario::{Scenario, VehicleKind, WaveSpeed};
use serde::{Deserialize, Serialize};

/// Which part of the studies a crossing belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Group {
    /// a_l,max and a_v,max against speed (Figs. 9–10).
    Speed,
    /// a_l,max against the number of magnets (Fig. 11).
    Magnets,
    /// Sensitivity of the headline case to the irregularity's seed.
    Seeds,
    /// ... to the time step.
    Dt,
    /// ... to the number of modes.
    Modes,
}

/// The seismic input of a sweep point.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Excitation {
    /// No earthquake (rail irregularity only).
    None,
    /// All supports in phase.
    Uniform,
    /// Wave passage at 100 m/s.
    Wave100,
}

impl Excitation {
    pub const ALL: [Excitation; 3] = [Self::None, Self::Uniform, Self::Wave100];

    pub fn label(self) -> &'static str {
        match self {
            Self::None => "no seismic input",
            Self::Uniform => "uniform support motion",
            Self::Wave100 => "wave passage, 100 m/s",
        }
    }

    pub fn apply(self, s: &mut Scenario) {
        match self {
            Self::None => s.seismic = false,
            Self::Uniform => s.wave_speed = WaveSpeed::Uniform,
            Self::Wave100 => s.wave_speed = WaveSpeed::MetersPerSecond(100.0),
        }
    }
}

/// One crossing of a sweep and its headline results.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Point {
    pub model: StudyModel,
    pub vehicle: String,
    pub magnets: usize,
    pub speed_kmh: f64,
    pub excitation: Excitation,
    pub seed: u64,
    pub dt_s: f64,
    pub modes: usize,
    pub a_v_max: f64,
    pub a_l_max: f64,
    pub gap_z_min: f64,
    pub gap_z_max: f64,
    /// Fraction of magnet-periods at the supply limit.
    pub saturated_fraction: f64,
    pub contact: bool,
    pub uz1_mid_max: f64,
    pub uy1_mid_max: f64,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Job {
    pub group: Group,
    pub scenario: Scenario,
    pub excitation: Excitation,
}

/// The studies' crossing for a vehicle: the default scenario with the alignment irregularity on
/// (without it a_l,max without earthquake is the guidance loop's noise floor, and claims 2 and 5
/// would hold trivially).
pub fn base(model: StudyModel, vehicle: VehicleKind) -> Scenario {
    Scenario {
        model: model.model,
        car: model.car,
        vehicle,
        lateral_irregularity: Some(true),
        record_spans: vec![1],
        ..Scenario::default()
    }
}

pub fn vehicle_name(v: VehicleKind) -> &'static str {
    match v {
        VehicleKind::Mg1 => "MG-1",
        VehicleKind::Mg2 => "MG-2",
        VehicleKind::MovingForce => "moving force",
        VehicleKind::None => "none",
    }
}

/// The job list of one model: speed sweep (Figs. 9–10), magnet sweep (Fig. 11), sensitivity.
pub fn jobs(quick: bool, model: StudyModel) -> Vec<Job> {
    let base = |vehicle| base(model, vehicle);
    let speeds: Vec<f64> = if quick {
        vec![40.0, 70.0, 100.0]
    } else {
        (4..=10).map(|s| s as f64 * 10.0).collect()
    };
    let mut out = Vec::new();
    for vehicle in [VehicleKind::Mg1, VehicleKind::Mg2] {
        for &speed in &speeds {
            for e in Excitation::ALL {
                let mut s = Scenario {
                    speed_kmh: speed,
                    ..base(vehicle)
                };
                e.apply(&mut s);
                out.push(Job {
                    group: Group::Speed,
                    scenario: s,
                    excitation: e,
                });
            }
        }
    }
    let magnets: &[usize] = if quick {
        &[4, 16, 32]
    } else {
        &[2, 4, 6, 8, 12, 16, 20, 24, 32]
    };
    // The module car takes the K that fill its modules of four (at least two of them).
    let fills = |k: usize| model.car == CarKind::Rigid || (k % 4 == 0 && k >= 8);
    let magnets: Vec<usize> = magnets
        .iter()
        .map(|&k| {
            if fills(k) {
                k
            } else {
                (k.div_ceil(4) * 4).max(8)
            }
        })
        .fold(Vec::new(), |mut v, k| {
            if !v.contains(&k) {
                v.push(k);
            }
            v
        });
    for &k in &magnets {
        for e in [Excitation::Uniform, Excitation::Wave100] {
            let mut s = Scenario {
                magnets: Some(k),
                ..base(VehicleKind::Mg2)
            };
            e.apply(&mut s);
            out.push(Job {
                group: Group::Magnets,
                scenario: s,
                excitation: e,
            });
        }
    }
    // Sensitivity of the headline case (MG-2, 100 km/h, wave passage): seeds, dt, modes.
    let seeds: &[u64] = if quick { &[1, 2] } else { &[1, 2, 3, 4, 5] };
    for vehicle in [VehicleKind::Mg1, VehicleKind::Mg2] {
        for &seed in seeds {
            out.push(Job {
                group: Group::Seeds,
                scenario: Scenario {
                    seed,
                    ..base(vehicle)
                },
                excitation: Excitation::Wave100,
            });
        }
    }
    let (dts, modes): (&[f64], &[usize]) = if quick {
        (&[0.0005], &[40])
    } else {
        (&[0.0005, 0.00025], &[10, 40])
    };
    for &dt in dts {
        out.push(Job {
            group: Group::Dt,
            scenario: Scenario {
                dt_s: dt,
                ..base(VehicleKind::Mg2)
            },
            excitation: Excitation::Wave100,
        });
    }
    for &m in modes {
        out.push(Job {
            group: Group::Modes,
            scenario: Scenario {
                modes: m,
                ..base(VehicleKind::Mg2)
            },
            excitation: Excitation::Wave100,
        });
    }
    out
}

impl Job {
    /// Runs the crossing and reads its headline results.
    pub fn run(&self) -> Result<Point> {
        let sum = ClosedLoop::summary(Model::build(&self.scenario)?)?;
        let s = &self.scenario;
        Ok(Point {
            model: StudyModel {
                model: s.model,
                car: s.car,
            },
            vehicle: vehicle_name(s.vehicle).to_string(),
            magnets: s.magnet_count(),
            speed_kmh: s.speed_kmh,
            excitation: self.excitation,
            seed: s.seed,
            dt_s: s.dt_s,
            modes: s.modes,
            a_v_max: sum.vehicle.a_v_max,
            a_l_max: sum.vehicle.a_l_max,
            gap_z_min: sum.vehicle.gap_z_min,
            gap_z_max: sum.vehicle.gap_z_max,
            saturated_fraction: sum.vehicle.saturated_fraction,
            contact: sum.vehicle.contact,
            uz1_mid_max: sum.spans["1"].uz_mid_max,
            uy1_mid_max: sum.spans["1"].uy_mid_max,
        })
    }
}
