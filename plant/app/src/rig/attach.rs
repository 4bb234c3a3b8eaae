//! Attaching the first controller: start it (if the plant spawns it), admit it through the
//! handshake, send it the setup and the fault directives.

use super::config::{ControllerSource, RunConfig};
use super::controller::ControllerState;
use super::link::{Handshake, PlantLink};
use super::supervisor::{ControllerProcess, SupervisorThread};
use super::RigError;
use maglev_shared::clock::monotonic_ns;
use maglev_shared::faults::FaultDirective;
use maglev_shared::ipc::Service;
use maglev_shared::messages::ControllerSetup;
use maglev_shared::rt;
use std::time::Duration;

/// Waits (up to the connect timeout) for a controller to greet, be admitted and become ready,
/// then sends it its setup.
pub fn attach<S: Service>(
    link: &PlantLink<S>,
    supervisor: &SupervisorThread,
    cfg: &RunConfig,
    setup: &ControllerSetup,
    directives: &[FaultDirective],
) -> Result<ControllerState, RigError> {
    let mut child = match &cfg.controller {
        ControllerSource::Spawn(spec) => Some(supervisor.spawn(spec)?.0),
        ControllerSource::External => {
            eprintln!(
                "maglev-plant: waiting for a controller: maglev-controller --run-id {}",
                link.run
            );
            None
        }
    };
    let deadline = monotonic_ns() + cfg.connect_timeout.as_nanos() as u64;
    let timeout = |detail: &str| RigError::NoController {
        run: link.run.to_string(),
        timeout_s: cfg.connect_timeout.as_secs_f64(),
        detail: detail.to_string(),
    };
    let mut admitted: Option<u64> = None;
    loop {
        match link.poll_handshake()? {
            Some(Handshake::Greeting(g)) if !g.accepted => {
                // Let a refused controller read its answer and say why before it is stopped.
                if let Some(c) = child.as_mut() {
                    let _ = c.wait_or_stop(Duration::from_secs(1), Duration::from_secs(1));
                }
                return Err(g.refusal().into());
            }
            Some(Handshake::Greeting(g)) => admitted = Some(g.pid),
            Some(Handshake::Ready(pid)) if admitted == Some(pid) => break,
            Some(Handshake::Ready(_)) => {}
            None => {
                exited_during_start_up(&mut child)?;
                if monotonic_ns() > deadline || rt::stop_requested() {
                    return Err(timeout(if admitted.is_some() {
                        ": it was admitted but never became ready"
                    } else {
                        ""
                    }));
                }
                std::thread::sleep(Duration::from_micros(500));
            }
        }
    }
    let pid = admitted.expect("ready only after admission");
    link.send_setup(setup, directives)?;
    Ok(ControllerState::attached(child, pid as u32))
}

fn exited_during_start_up(child: &mut Option<ControllerProcess>) -> Result<(), RigError> {
    if let Some(c) = child.as_mut() {
        if let Some(status) = c.exited() {
            return Err(RigError::ControllerExited {
                pid: c.pid(),
                status: status.to_string(),
            });
        }
    }
    Ok(())
}
