//! Every crossing the studies run, as one deterministic list of tasks — the unit that is spread
//! over threads, sliced into shards (`--shard I/N`) and merged back — and what each gives.

use super::jobs::{self, base, Job, Point};
use super::study_model::StudyModel;
use super::zn::{self, ZnJob};
use anyhow::Result;
use maglev_plant::car::{LATERAL, VERTICAL};
use maglev_plant::closed_loop::ClosedLoop;
use maglev_plant::model::Model;
use maglev_shared::params::ModelKind;
use maglev_shared::scenario::{Scenario, VehicleKind};
use serde::{Deserialize, Serialize};

/// Histories of the car and the first girder at 100 km/h (Figs. 6–7), every 5 steps.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct History {
    pub t: Vec<f64>,
    pub car_av: Vec<f64>,
    pub car_al: Vec<f64>,
    pub girder_az: Vec<f64>,
    pub girder_ay: Vec<f64>,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub enum Task {
    /// A Z-N tuning run (the paper's model only).
    Zn(ZnJob),
    /// The time histories of one vehicle.
    History {
        model: StudyModel,
        vehicle: VehicleKind,
        duration_s: Option<f64>,
    },
    /// One crossing of a sweep (boxed: a scenario is large beside the others).
    Sweep(Box<Job>),
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub enum Outcome {
    Zn(Vec<(f64, f64)>),
    History(History),
    Sweep(Point),
}

/// The whole list, in a fixed order: per model, Z-N runs (paper), histories, sweeps.
pub fn tasks(models: &[StudyModel], quick: bool) -> Vec<Task> {
    let mut out = Vec::new();
    for &model in models {
        if model.model == ModelKind::Paper {
            out.extend(zn::jobs(quick).into_iter().map(Task::Zn));
        }
        for vehicle in [VehicleKind::Mg1, VehicleKind::Mg2] {
            out.push(Task::History {
                model,
                vehicle,
                duration_s: quick.then_some(20.0),
            });
        }
        out.extend(
            jobs::jobs(quick, model)
                .into_iter()
                .map(|j| Task::Sweep(Box::new(j))),
        );
    }
    out
}

impl Task {
    pub fn run(&self) -> Result<Outcome> {
        Ok(match self {
            Self::Zn(j) => Outcome::Zn(zn::run_one(j)?),
            Self::History {
                model,
                vehicle,
                duration_s,
            } => Outcome::History(history(*model, *vehicle, *duration_s)?),
            Self::Sweep(j) => Outcome::Sweep(j.run()?),
        })
    }
}

fn history(model: StudyModel, vehicle: VehicleKind, duration_s: Option<f64>) -> Result<History> {
    let s = Scenario {
        duration_s,
        ..base(model, vehicle)
    };
    let mut h = History::default();
    ClosedLoop::new(Model::build(&s)?)?.run(|sim| {
        if sim.step_index().is_multiple_of(5) {
            let car = sim.car();
            let m = sim.guideway().midspan(0);
            h.t.push(sim.time_s());
            h.car_av.push(car.a[VERTICAL]);
            h.car_al.push(car.a[LATERAL]);
            h.girder_az.push(m.az);
            h.girder_ay.push(m.ay);
        }
    });
    Ok(h)
}
