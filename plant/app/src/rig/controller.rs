//! The controller as the plant sees it: its process (if the plant started it), whether it is
//! attached, how many periods it has missed, and what a (re)attaching one has said so far.

use super::link::{Handshake, LinkError, PlantLink};
use super::supervisor::ControllerProcess;
use maglev_shared::contract::RunId;
use maglev_shared::faults::FaultDirective;
use maglev_shared::ipc::{self, Service};
use maglev_shared::messages::ControllerSetup;

pub struct ControllerState {
    pub child: Option<ControllerProcess>,
    pub pid: Option<u32>,
    /// Admitted and ready; its commands are awaited.
    pub attached: bool,
    /// Its process is gone (killed, crashed).
    pub lost: bool,
    /// A greeting was admitted; waiting for its "ready".
    attaching: Option<u64>,
    pub consecutive_misses: u64,
    /// The fault-plan entry of the restart waiting for its new process.
    pub pending_restart: Option<usize>,
    /// Controllers that attached after the first.
    pub restarts: u64,
}

/// A controller has (re)attached: its pid.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Attached(pub u32);

impl ControllerState {
    /// The first controller, attached by [`super::attach::attach`].
    pub fn attached(child: Option<ControllerProcess>, pid: u32) -> Self {
        Self {
            child,
            pid: Some(pid),
            attached: true,
            lost: false,
            attaching: None,
            consecutive_misses: 0,
            pending_restart: None,
            restarts: 0,
        }
    }

    /// Whether this period's command is awaited at all.
    pub fn awaited(&self) -> bool {
        self.attached && !self.lost
    }

    /// Handles what the handshake channel brought mid-run: a (re)starting controller is admitted
    /// and sent its setup when it says it is ready; a refused one is reported. Never blocks.
    pub fn on_handshake<S: Service>(
        &mut self,
        handshake: Option<Handshake>,
        link: &PlantLink<S>,
        setup: &ControllerSetup,
        directives: &[FaultDirective],
    ) -> Result<Option<Attached>, LinkError> {
        match handshake {
            Some(Handshake::Greeting(g)) if g.accepted => self.attaching = Some(g.pid),
            Some(Handshake::Greeting(g)) => eprintln!("maglev-plant: {}", g.refusal()),
            Some(Handshake::Ready(pid)) if self.attaching == Some(pid) => {
                link.send_setup(setup, directives)?;
                self.attaching = None;
                self.attached = true;
                self.lost = false;
                let pid = pid as u32;
                if self.pid != Some(pid) {
                    self.restarts += 1;
                }
                self.pid = Some(pid);
                return Ok(Some(Attached(pid)));
            }
            _ => {}
        }
        Ok(None)
    }

    /// After a miss: is the controller's process still there? Cheap for the plant's own child
    /// (waitpid); a hand-started one is looked up in iceoryx2's node list, now and then.
    pub fn is_gone<S: Service>(&mut self, run: &RunId) -> bool {
        match self.child.as_mut() {
            Some(c) if self.pending_restart.is_none() => c.exited().is_some(),
            _ => {
                (self.consecutive_misses == 1 || self.consecutive_misses.is_multiple_of(100))
                    && ipc::dead_nodes::<S>(run) > 0
            }
        }
    }

    /// Marks the controller lost (its process is gone).
    pub fn mark_lost(&mut self) {
        self.lost = true;
        self.attached = false;
    }
}
