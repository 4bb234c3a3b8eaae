//! The controller as the plant sees it: its process (if the plant started it), the node it was
//! admitted from, whether it is attached, how many periods it has missed, and what a
//! (re)attaching one has said so far.
//!
//! Admission (docs/PROTOCOL.md): a greeting is admitted only if it speaks this plant's layout,
//! claims its own pid, is the process the plant started (when the plant starts its controller),
//! and no other controller is admitted and alive. Once admitted, only that node's commands are
//! obeyed. A refused greeter is told why and ignored; the run goes on.

use super::link::{Greeting, Handshake, LinkError, Peer, PlantLink};
use super::supervisor::{ControllerProcess, PeerWatch};
use maglev_shared::contract::Refusal;
use maglev_shared::faults::FaultDirective;
use maglev_shared::ipc::Service;
use maglev_shared::messages::ControllerSetup;

pub struct ControllerState {
    pub child: Option<ControllerProcess>,
    /// The admitted controller's pid (none for a UDP controller the plant did not start: its
    /// claim is never signalled) and node or address.
    pub pid: Option<u32>,
    pub peer: Option<Peer>,
    /// Admitted and ready; its commands are awaited.
    pub attached: bool,
    /// Its process is gone (killed, crashed).
    pub lost: bool,
    /// A greeting was admitted; waiting for its "ready" from the same node.
    attaching: Option<(u64, Peer)>,
    /// A controller attached after the first and has not yet had a command applied: it counts
    /// as a restart only once one is.
    fresh: bool,
    pub consecutive_misses: u64,
    /// The fault-plan entry of the restart waiting for its new process.
    pub pending_restart: Option<usize>,
    /// Controllers after the first whose commands were applied.
    pub restarts: u64,
    /// Greetings refused.
    pub refused: u64,
    /// The plant's current child has not attached yet.
    child_unattached: bool,
    /// An external run bound to one process (`--admit-pid`): greetings from any other pid are
    /// refused.
    pub admit_pid: Option<u32>,
    /// Consecutive misses after which a controller counts as stalled (`--lost-after`).
    pub lost_after: u64,
}

/// A controller has (re)attached: its pid.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Attached(pub u32);

impl ControllerState {
    /// Before the first controller has attached (`child`: the one the plant started, if any).
    pub fn starting(child: Option<ControllerProcess>) -> Self {
        Self {
            pid: None,
            peer: None,
            attached: false,
            lost: false,
            attaching: None,
            fresh: false,
            consecutive_misses: 0,
            pending_restart: None,
            restarts: 0,
            refused: 0,
            child_unattached: child.is_some(),
            child,
            admit_pid: None,
            lost_after: u64::MAX,
        }
    }

    /// A (re)started process of the plant's, replacing the old one (reaped as it drops).
    pub fn install_child(&mut self, child: ControllerProcess) {
        self.child = Some(child);
        self.child_unattached = true;
    }

    /// A controller over UDP that has missed `lost_after` periods in a row: another address
    /// may be admitted in its place (it may be the same controller, its address changed; over a
    /// network nothing else says a peer is gone). Its own commands are still obeyed until then.
    fn silent(&self) -> bool {
        matches!(self.peer, Some(Peer::Addr(_))) && self.consecutive_misses >= self.lost_after
    }

    /// Whether this period's command is awaited at all.
    pub fn awaited(&self) -> bool {
        self.attached && !self.lost
    }

    /// Whether a command from `sender` is the admitted controller's.
    pub fn is_admitted(&self, sender: &Peer) -> bool {
        self.peer.as_ref() == Some(sender)
    }

    /// Whether the plant is waiting for a controller to (re)attach.
    pub fn waiting(&self) -> bool {
        !self.awaited() || self.pending_restart.is_some()
    }

    /// The verdict on a greeting.
    pub fn admission(&self, g: &Greeting) -> Result<(), Refusal> {
        if !g.compatible() {
            return Err(Refusal::Layout);
        }
        if !g.honest() {
            return Err(Refusal::PidMismatch);
        }
        if let Some(c) = &self.child {
            // The plant's own (re)started process, and no other.
            if u64::from(c.pid()) != g.pid {
                return Err(Refusal::NotStarted);
            }
        } else if self.admit_pid.is_some_and(|p| u64::from(p) != g.pid) {
            return Err(Refusal::NotStarted);
        } else if self.awaited() && !self.is_admitted(&g.peer) && !self.silent() {
            return Err(Refusal::Busy);
        }
        Ok(())
    }

    /// Handles what the handshake channel brought: a greeting is answered (admitted or
    /// refused with its reason, printed); an admitted controller that says it is ready is sent
    /// its setup and attached. Never blocks.
    pub fn on_handshake<S: Service>(
        &mut self,
        handshake: Option<Handshake>,
        link: &mut PlantLink<S>,
        setup: &ControllerSetup,
        directives: &[FaultDirective],
    ) -> Result<Option<Attached>, LinkError> {
        match handshake {
            // A restart under way whose process the supervisor has not handed over yet: the
            // greeter may be it, so it is not refused; it greets again.
            Some(Handshake::Greeting(g))
                if self.pending_restart.is_some()
                    && self
                        .child
                        .as_ref()
                        .is_some_and(|c| u64::from(c.pid()) != g.pid) => {}
            Some(Handshake::Greeting(g)) => {
                let verdict = self.admission(&g);
                link.answer(&g, verdict)?;
                match verdict {
                    // Answered again (over UDP a Hello may cross its Welcome), not re-admitted.
                    Ok(()) if self.attached && self.peer == Some(g.peer) => {}
                    Ok(()) => self.attaching = Some((g.pid, g.peer)),
                    Err(why) => {
                        self.refused += 1;
                        eprintln!("maglev-plant: {}", g.refused_because(why));
                    }
                }
            }
            Some(Handshake::Ready { pid, peer }) if self.attaching == Some((pid, peer)) => {
                link.send_setup(peer, setup, directives)?;
                self.attaching = None;
                self.attached = true;
                self.child_unattached = false;
                self.lost = false;
                self.consecutive_misses = 0;
                // A new node, after a first one: a restart, once its first command acts.
                self.fresh = self.peer.is_some_and(|p| p != peer);
                self.pid = match peer {
                    Peer::Node(_) => Some(pid as u32),
                    // Over UDP only the plant's own child has a pid the plant can trust.
                    Peer::Addr(_) => self.child.as_ref().map(|c| c.pid()),
                };
                self.peer = Some(peer);
                return Ok(Some(Attached(self.pid.unwrap_or(0))));
            }
            Some(Handshake::Ready { peer, .. }) if self.attached && self.peer == Some(peer) => {
                // Over UDP the setup or a directive may have been lost on the way: the
                // admitted controller asks again.
                link.send_setup(peer, setup, directives)?;
            }
            _ => {}
        }
        Ok(None)
    }

    /// The admitted controller's command was applied: a fresh one now counts as a restart.
    /// Returns whether this was its first.
    pub fn on_applied(&mut self) -> bool {
        let first = self.fresh;
        self.restarts += u64::from(first);
        self.fresh = false;
        first
    }

    /// The plant's own (re)started process has exited before attaching: its exit status.
    pub fn exited_unattached(&mut self) -> Option<(u32, String)> {
        if !self.child_unattached {
            return None;
        }
        let c = self.child.as_mut()?;
        let status = c.exited()?;
        self.child_unattached = false;
        self.attaching = None;
        Some((c.pid(), status.to_string()))
    }

    /// After a miss: is the controller's process still there? Cheap for the plant's own child
    /// (waitpid); a hand-started one is looked up in iceoryx2's node list by the supervisor
    /// thread, asked on a streak's first miss and every 100th.
    pub fn is_gone(&mut self, watch: &PeerWatch) -> bool {
        match self.child.as_mut() {
            Some(c) if self.pending_restart.is_none() => c.exited().is_some(),
            _ => {
                // The admitted node itself: an onlooker (a viewer) killed on the same run is a
                // dead node too, and says nothing about the controller.
                // A UDP controller's process cannot be looked up (see `silent`).
                let Some(Peer::Node(peer)) = self.peer else {
                    return false;
                };
                if self.consecutive_misses == 1 || self.consecutive_misses.is_multiple_of(100) {
                    watch.ask(peer);
                }
                watch.gone()
            }
        }
    }

    /// Marks the controller lost (its process is gone).
    pub fn mark_lost(&mut self) {
        self.lost = true;
        self.attached = false;
    }
}
