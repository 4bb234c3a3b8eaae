//! What runs write: the output directory, the time history, and the fault plots.

pub mod csv;
pub mod fault_plots;
pub mod run_dir;
pub mod timeseries;

pub use run_dir::RunDir;
