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
    let doc = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../docs/MODEL.md"))
        .expect("docs/MODEL.md");
    let begin = format!("<!-- BEGIN {name} -->\n");
    let start = doc.find(&begin).expect("a BEGIN marker") + begin.len();
    let end = doc[start..]
        .find(&format!("<!-- END {name} -->"))
        .expect("an END marker");
    doc[start..start + end].to_string()
}
