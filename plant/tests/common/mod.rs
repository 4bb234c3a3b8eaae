//! Helpers shared by the plant's verification tests.
#![allow(dead_code)]

use maglev_plant::closed_loop::ClosedLoop;
use maglev_plant::model::Model;
use maglev_plant::simulation::Simulation;
use maglev_shared::report::Summary;
use maglev_shared::scenario::Scenario;

/// Runs a scenario offline without writing anything and returns its summary.
pub fn summary_of(s: &Scenario) -> Summary {
    ClosedLoop::summary(Model::build(s).expect("valid scenario")).expect("law")
}

/// Runs a scenario offline, calling `each` after every step.
pub fn run_with(s: &Scenario, each: impl FnMut(&Simulation)) -> Summary {
    run_model(Model::build(s).expect("valid scenario"), each)
}

/// Runs a model offline, calling `each` after every step.
pub fn run_model(model: Model, each: impl FnMut(&Simulation)) -> Summary {
    ClosedLoop::new(model).expect("law").run_observed(each)
}

pub fn rel(a: f64, b: f64) -> f64 {
    ((a - b) / b).abs()
}
