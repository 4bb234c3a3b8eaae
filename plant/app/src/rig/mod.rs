//! The rig: wall time and processes around the physics — the iceoryx2 link, the controller's
//! process, and the fixed-period loop with its deadlines and latency measurement.

pub mod faults;
pub mod link;
pub mod realtime;
pub mod spool;
pub mod supervisor;
