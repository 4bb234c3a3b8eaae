//! The offline run: the plant and the control law in one process, closed once per period with
//! the same messages the real-time loop exchanges, as fast as the machine allows.

use crate::model::Model;
use crate::observe::Observer;
use crate::simulation::Simulation;
use maglev_controller::{ControlLaw, LawError};
use maglev_shared::messages::{Command, ControllerSetup, StateSample};
use maglev_shared::report::Summary;
use maglev_shared::scenario::VehicleKind;
use std::io::{self, Write};

#[derive(Debug, thiserror::Error)]
pub enum OfflineError {
    #[error("control law: {0}")]
    Law(#[from] LawError),
    #[error("writing the time history: {0}")]
    Io(#[from] io::Error),
}

/// The controller's view of a model: what a controller process is sent when it attaches.
pub fn controller_setup(model: &Model) -> ControllerSetup {
    ControllerSetup::new(&model.vehicle, &model.control, model.dt_s)
}

/// The control law for a model, if its vehicle is controlled.
pub fn control_law(model: &Model) -> Result<Option<ControlLaw>, LawError> {
    match model.kind() {
        VehicleKind::Mg1 | VehicleKind::Mg2 => Ok(Some(ControlLaw::new(&controller_setup(model))?)),
        VehicleKind::MovingForce | VehicleKind::None => Ok(None),
    }
}

/// Runs the whole scenario. `progress(t, duration)` is called about every 1000 steps.
pub fn run<W: Write>(
    model: Model,
    csv: Option<W>,
    csv_every: u64,
    progress: &mut dyn FnMut(f64, f64),
) -> Result<(Summary, Option<W>), OfflineError> {
    let mut law = control_law(&model)?;
    let duration = model.duration_s;
    let mut sim = Simulation::new(model);
    let mut observer = Observer::new(&sim, csv, csv_every)?;
    let mut sample = StateSample::default();
    let mut cmd = Command::default();
    while !sim.finished() {
        if let Some(law) = law.as_mut() {
            sim.sample(&mut sample);
            law.update(&sample, &mut cmd);
        }
        sim.step(&cmd);
        observer.observe(&sim)?;
        if sim.step_index().is_multiple_of(1000) {
            progress(sim.time_s(), duration);
        }
    }
    Ok(observer.finish(&sim))
}
