//! What runs write: the output directory, the time history, the fault plots, Markdown tables.

pub mod csv;
pub mod fault_plots;
pub mod markdown;
pub mod run_dir;
pub mod timeseries;

pub use run_dir::RunDir;
