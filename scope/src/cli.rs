//! The command line.

use clap::Parser;
use std::net::IpAddr;
use std::path::PathBuf;

#[derive(Debug, Parser)]
#[command(
    name = "maglev-scope",
    version,
    about = "Watch a maglev-hil run live — a web page, the Foxglove WebSocket protocol, an MCAP \
             recording — without ever touching its loop",
    long_about = "Watch a maglev-hil run live without ever touching its loop.\n\n\
        maglev-scope opens the run's telemetry channel only (it never publishes on the run), \
        runs under SCHED_IDLE, and serves on 127.0.0.1: a self-contained web page at http://127.0.0.1:PORT/ \
        and the Foxglove WebSocket protocol (subprotocol foxglove.sdk.v1) at ws://127.0.0.1:PORT/ \
        for Foxglove, Lichtblick and PlotJuggler (layout: scope/foxglove-layout.json). \
        --record FILE.mcap keeps every period (ros2msg schema, CDR). \
        --replay DIR shows a finished run's timeseries.csv and report.json on the same page.\n\n\
        Without --run-id it watches the one run under way (or lists them to choose from)."
)]
pub struct Args {
    /// The run to watch (maglev-plant run --run-id ID). [default: the one run under way]
    #[arg(long, value_name = "ID", conflicts_with = "replay")]
    pub run_id: Option<String>,
    /// If the run is not under way yet, wait for it to start (the page says "waiting") instead
    /// of failing.
    #[arg(long, requires = "run_id")]
    pub wait: bool,
    /// TCP port of the page and the Foxglove WebSocket (0: any free port; the URL is printed).
    #[arg(long, default_value_t = 8765)]
    pub port: u16,
    /// Address to serve on. An address other than loopback also needs --allow-remote: the page
    /// and the WebSocket have no authentication.
    #[arg(long, value_name = "ADDR", default_value = "127.0.0.1")]
    pub bind: IpAddr,
    /// Allow a --bind address that is not loopback (anyone who reaches it can watch).
    #[arg(long)]
    pub allow_remote: bool,
    /// Record every period to FILE.mcap (written beside it as .FILE.partial-PID, renamed when
    /// the recording ends). An existing FILE is refused unless --overwrite.
    #[arg(long, value_name = "FILE.mcap", conflicts_with = "replay")]
    pub record: Option<PathBuf>,
    /// Replace an existing --record FILE.
    #[arg(long, requires = "record")]
    pub overwrite: bool,
    /// Show a finished run's directory (timeseries.csv, report.json, misses.csv) on the page
    /// instead of a live run.
    #[arg(long, value_name = "DIR")]
    pub replay: Option<PathBuf>,
    /// Cores the viewer may run on, e.g. 0 or 0,2-3 (maglev-plant run --scope passes every core
    /// but the controller's). [default: any]
    #[arg(long, value_name = "LIST")]
    pub cores: Option<String>,
    /// After the run ends, keep serving the page this long, then exit. [default: until Ctrl-C]
    #[arg(long, value_name = "SECONDS")]
    pub linger_s: Option<f64>,
    /// Print only the URL and errors.
    #[arg(long)]
    pub quiet: bool,
}
