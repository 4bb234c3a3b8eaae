//! What excites the system: the seismic support motion and the rail's irregularity.

pub mod ground_motion;
pub mod irregularity;
pub mod record;
