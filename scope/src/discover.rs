//! Finding runs to watch: a run is under way while its plant's iceoryx2 node is alive.

use iceoryx2::node::NodeView;
use iceoryx2::prelude::*;
use maglev_shared::contract::RunId;
use maglev_shared::ipc::{self, Ipc, PeerId};

/// The name the plant gives its node (plant/app/src/rig/link.rs).
pub const PLANT_NODE: &str = "maglev-plant";

/// A run under way.
#[derive(Debug, Clone, PartialEq)]
pub struct Run {
    pub id: RunId,
    pub plant_pid: u32,
}

/// The plant's node of the run if it is alive, with its pid.
pub fn plant_of(run: &RunId) -> Option<(PeerId, u32)> {
    let mut found = None;
    let _ = Node::<Ipc>::list(&run.iceoryx_config(), |state| {
        if let NodeState::Alive(v) = &state {
            if let Some(d) = v.details() {
                if d.name().as_str() == PLANT_NODE {
                    found = Some((*v.id(), d.process_id().value() as u32));
                    return CallbackProgression::Stop;
                }
            }
        }
        CallbackProgression::Continue
    });
    found
}

/// Every run under way on this machine.
pub fn runs_under_way() -> Vec<Run> {
    ipc::run_ids_on_machine()
        .iter()
        .filter_map(|id| RunId::new(id).ok())
        .filter_map(|id| plant_of(&id).map(|(_, pid)| Run { id, plant_pid: pid }))
        .collect()
}

/// "a (pid 12), b (pid 34)" or "none".
pub fn describe(runs: &[Run]) -> String {
    if runs.is_empty() {
        return "none".into();
    }
    runs.iter()
        .map(|r| format!("{} (plant pid {})", r.id, r.plant_pid))
        .collect::<Vec<_>>()
        .join(", ")
}
