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

/// The block of docs/MODEL.md between `<!-- BEGIN name -->` and `<!-- END name -->`: what a
/// test compares with the figures it computes, so the document quotes the code.
pub fn model_md_block(name: &str) -> String {
    let doc = maglev_shared::docs::model_md();
    maglev_shared::docs::block(&doc, name)
        .unwrap_or_else(|| panic!("docs/MODEL.md has no block {name}"))
        .to_string()
}
