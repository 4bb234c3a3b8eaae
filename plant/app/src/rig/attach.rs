//! Attaching the first controller: start it (if the plant spawns it), admit it through the
//! handshake ([`ControllerState::admission`]), send it the setup and the fault directives.

use super::config::{ControllerSource, RunConfig};
use super::controller::ControllerState;
use super::link::PlantLink;
use super::supervisor::SupervisorThread;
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
    link: &mut PlantLink<S>,
    supervisor: &SupervisorThread,
    cfg: &RunConfig,
    setup: &ControllerSetup,
    directives: &[FaultDirective],
) -> Result<ControllerState, RigError> {
    let child = match &cfg.controller {
        ControllerSource::Spawn(spec) => Some(supervisor.spawn(spec)?.0),
        ControllerSource::External if link.udp_addr().is_some() => {
            let addr = link.udp_addr().map_or_else(String::new, |a| a.to_string());
            eprintln!(
                "maglev-plant: waiting for a controller over UDP on {addr}: maglev-controller --udp {addr}"
            );
            None
        }
        ControllerSource::External => {
            // What a controller started by hand needs: the run, and the pid its Welcome must
            // come from (`--plant-pid`: a Welcome from any other process is ignored).
            let bound = cfg
                .admit_pid
                .map_or_else(String::new, |p| format!(" (admitting pid {p} only)"));
            eprintln!(
                "maglev-plant: waiting for a controller{bound}: maglev-controller --run-id {} --plant-pid {}",
                link.run,
                std::process::id()
            );
            None
        }
    };
    let deadline = monotonic_ns() + cfg.connect_timeout.as_nanos() as u64;
    let run = link.run.to_string();
    let timeout = |detail: &str| RigError::NoController {
        run: run.clone(),
        timeout_s: cfg.connect_timeout.as_secs_f64(),
        detail: detail.to_string(),
    };
    let mut ctl = ControllerState::starting(child);
    ctl.admit_pid = cfg.admit_pid;
    ctl.lost_after = cfg.lost_after;
    // Greetings are admitted or refused by the same rules as mid-run; a refused one does not
    // end the wait (a bad Hello next to a good controller must not abort the run).
    loop {
        let handshake = link.poll_handshake()?;
        let idle = handshake.is_none();
        if ctl
            .on_handshake(handshake, link, setup, directives)?
            .is_some()
        {
            return Ok(ctl);
        }
        if idle {
            if let Some((pid, status)) = ctl.exited_unattached() {
                return Err(RigError::ControllerExited { pid, status });
            }
            if let Some(signal) = rt::stop_signal() {
                return Err(RigError::Interrupted {
                    signal,
                    stage: "while waiting for a controller to attach",
                });
            }
            if monotonic_ns() > deadline {
                let detail = if ctl.refused > 0 {
                    format!(": {} greeting(s) refused (see above)", ctl.refused)
                } else {
                    String::new()
                };
                return Err(timeout(&detail));
            }
            std::thread::sleep(Duration::from_micros(500));
        }
    }
}
