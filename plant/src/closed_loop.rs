//! The plant and the control law closed once per period in one process, with the same messages
//! the real-time loop exchanges: the one offline loop behind `simulate`, the studies, the
//! margins, the verification tests and the step-cost benchmark.
//!
//! The controller's timing is emulated in simulated time ([`crate::timing`]): each reply acts
//! `command_delay_s` after its sample, shifted, dropped or lost to a stall by the scenario's
//! faults, and the step is driven by whatever has arrived. With no delay and no faults every
//! command acts from its period's start, as it always did.

use crate::model::Model;
use crate::observe::Observer;
use crate::simulation::{Simulation, StepReport};
use crate::timing::{Arrivals, Delivered, Emulation, EmulationError, Fate};
use maglev_controller::{ControlLaw, LawError};
use maglev_shared::messages::{Command, StateSample};
use maglev_shared::report::Summary;

#[derive(Debug, thiserror::Error)]
pub enum ClosedLoopError {
    #[error(transparent)]
    Law(#[from] LawError),
    #[error(transparent)]
    Timing(#[from] EmulationError),
}

/// What the emulated timing did over a run.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct TimingCounts {
    /// Samples whose reply never acted: dropped, lost to a stall or to a controller still busy
    /// (an overrun), held back and superseded, rejected as corrupt, or replaced by a duplicate.
    pub dropped: u64,
    pub stalled: u64,
    pub busy: u64,
    pub rejected: u64,
    pub late_applied: u64,
    pub late_discarded: u64,
    /// Commands discarded for a sequence number received before (repetitions, insertions).
    pub duplicates: u64,
    /// Commands that arrived after a later one (reordered, overtaken).
    pub out_of_order: u64,
}

/// A simulation and, for a controlled vehicle, its control law.
pub struct ClosedLoop {
    sim: Simulation,
    law: Option<ControlLaw>,
    emulation: Emulation,
    arrivals: Arrivals,
    sample: StateSample,
    cmd: Command,
    counts: TimingCounts,
}

impl ClosedLoop {
    pub fn new(model: Model) -> Result<Self, ClosedLoopError> {
        let law = model.control_law()?;
        let s = &model.scenario;
        let faults = s
            .faults
            .iter()
            .map(|f| f.parse())
            .collect::<Result<Vec<_>, _>>()
            .map_err(EmulationError::from)?;
        let emulation = Emulation::new(s.command_delay_s, model.dt_s, &faults, s.seed, false)?;
        let sim = Simulation::new(model);
        let mut sample = StateSample::default();
        let mut initial = Command::default();
        // Until the first reply acts: what the law would answer to the first sample.
        if let Some(law) = &law {
            sim.sample(&mut sample);
            law.clone().update(&sample, &mut initial);
        }
        Ok(Self {
            arrivals: Arrivals::new(sim.model().scenario.command_timing, &initial),
            sim,
            law,
            emulation,
            sample,
            cmd: initial,
            counts: TimingCounts::default(),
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

    /// What the emulated timing did so far.
    pub fn timing_counts(&self) -> TimingCounts {
        TimingCounts {
            late_applied: self.arrivals.late_applied,
            late_discarded: self.arrivals.late_discarded,
            duplicates: self.arrivals.duplicates,
            out_of_order: self.arrivals.out_of_order,
            ..self.counts
        }
    }

    /// Samples the plant and runs the law on the period about to be stepped, and sends its reply
    /// on its emulated way. An uncontrolled vehicle keeps the empty command.
    pub fn control(&mut self) -> &Command {
        let seq = self.sim.step_index();
        let fate = self.emulation.fate(seq);
        // A stalled or still busy controller does not read the sample.
        if let Some(law) = self.law.as_mut() {
            if !matches!(fate, Fate::Stalled | Fate::Busy) {
                self.sim.sample(&mut self.sample);
                law.update(&self.sample, &mut self.cmd);
            }
        }
        match fate {
            Fate::Dropped => self.counts.dropped += 1,
            Fate::Stalled => self.counts.stalled += 1,
            Fate::Busy => self.counts.busy += 1,
            Fate::Corrupt => self.counts.rejected += 1,
            Fate::Held | Fate::Arrives(..) => {}
        }
        if self.emulation.deliver(fate, &self.cmd, &mut self.arrivals) == Delivered::Duplicate {
            self.counts.dropped += 1;
        }
        &self.cmd
    }

    /// Steps the physics one period with whatever has arrived acting.
    pub fn step(&mut self) -> StepReport {
        let seq = self.sim.step_index();
        let drive = self.arrivals.drive(seq);
        self.sim.step_drive(drive)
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
    pub fn summary(model: Model) -> Result<Summary, ClosedLoopError> {
        Ok(Self::new(model)?.run_observed(|_| {}))
    }
}
