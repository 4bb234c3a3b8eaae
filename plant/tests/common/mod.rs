//! Helpers shared by the plant's verification tests.
#![allow(dead_code)]

use maglev_plant::model::Model;
use maglev_plant::observe::Observer;
use maglev_plant::offline;
use maglev_plant::simulation::Simulation;
use maglev_shared::report::Summary;
use maglev_shared::scenario::Scenario;

/// Runs a scenario offline without writing anything and returns its summary.
pub fn summary_of(s: &Scenario) -> Summary {
    let model = Model::build(s).expect("valid scenario");
    let (summary, _) =
        offline::run::<std::io::Sink>(model, None, 1, &mut |_, _| {}).expect("run completes");
    summary
}

/// Runs a scenario offline, calling `each` after every step.
pub fn run_with(s: &Scenario, mut each: impl FnMut(&Simulation)) -> Summary {
    let model = Model::build(s).expect("valid scenario");
    let mut law = offline::control_law(&model).expect("law");
    let mut sim = Simulation::new(model);
    let mut obs = Observer::<std::io::Sink>::new(&sim, None, 1).unwrap();
    let mut sample = maglev_shared::messages::StateSample::default();
    let mut cmd = maglev_shared::messages::Command::default();
    while !sim.finished() {
        if let Some(law) = law.as_mut() {
            sim.sample(&mut sample);
            law.update(&sample, &mut cmd);
        }
        sim.step(&cmd);
        obs.observe(&sim).unwrap();
        each(&sim);
    }
    obs.finish(&sim).0
}

pub fn rel(a: f64, b: f64) -> f64 {
    ((a - b) / b).abs()
}
