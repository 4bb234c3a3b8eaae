//! What a run leaves: nothing. After the loop the dead controllers' nodes are cleaned (milliseconds
//! of work, never in the loop), then the link is closed and the run's last iceoryx2 file removed.

use super::link::PlantLink;
use maglev_shared::ipc::{self, Service};

pub fn after_run<S: Service>(link: PlantLink<S>) {
    ipc::clean_dead_nodes::<S>(&link.run);
    let run = link.run.clone();
    drop(link);
    ipc::remove_leftovers::<S>(&run);
}
