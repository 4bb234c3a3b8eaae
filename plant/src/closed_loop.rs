//! The plant and the control law closed once per period in one process, with the same messages
//! the real-time loop exchanges: the one offline loop behind `simulate`, the studies, the
//! verification tests and the step-cost benchmark.

use crate::model::Model;
use crate::observe::Observer;
use crate::simulation::{Simulation, StepReport};
use maglev_controller::{ControlLaw, LawError};
use maglev_shared::messages::{Command, StateSample};
use maglev_shared::report::Summary;

/// A simulation and, for a controlled vehicle, its control law.
pub struct ClosedLoop {
    sim: Simulation,
    law: Option<ControlLaw>,
    sample: StateSample,
    cmd: Command,
}

impl ClosedLoop {
    pub fn new(model: Model) -> Result<Self, LawError> {
        let law = model.control_law()?;
        Ok(Self {
            sim: Simulation::new(model),
            law,
            sample: StateSample::default(),
            cmd: Command::default(),
        })
    }

    pub fn sim(&self) -> &Simulation {
        &self.sim
    }

    /// For initial disturbances (see [`Simulation::displace_car`]).
    pub fn sim_mut(&mut self) -> &mut Simulation {
        &mut self.sim
    }

    pub fn finished(&self) -> bool {
        self.sim.finished()
    }

    /// Samples the plant and runs the law: the command for the period about to be stepped. An
    /// uncontrolled vehicle keeps the empty command.
    pub fn control(&mut self) -> &Command {
        if let Some(law) = self.law.as_mut() {
            self.sim.sample(&mut self.sample);
            law.update(&self.sample, &mut self.cmd);
        }
        &self.cmd
    }

    /// Steps the physics one period with the last command held.
    pub fn step(&mut self) -> StepReport {
        self.sim.step(&self.cmd)
    }

    /// One period: the law on the state at its start, then the step.
    pub fn period(&mut self) -> StepReport {
        self.control();
        self.step()
    }

    /// Runs to the end, calling `each` after every period.
    pub fn run(&mut self, mut each: impl FnMut(&Simulation)) {
        while !self.finished() {
            self.period();
            each(&self.sim);
        }
    }

    /// Runs to the end and returns what an observer saw, calling `each` after every period.
    pub fn run_observed(mut self, mut each: impl FnMut(&Simulation)) -> Summary {
        let mut observer = Observer::new(&self.sim, None);
        observer.observe(&self.sim);
        self.run(|sim| {
            observer.observe(sim);
            each(sim);
        });
        observer.finish(&self.sim)
    }

    /// The summary of a whole run of `model`.
    pub fn summary(model: Model) -> Result<Summary, LawError> {
        Ok(Self::new(model)?.run_observed(|_| {}))
    }
}
