//! The contract between the maglev plant and controller processes.
//!
//! - [`params`]: the paper's tables and what it derives from them;
//! - [`scenario`]: a run's settings (`--scenario FILE.toml`, `DIR/scenario.toml`);
//! - [`messages`]: the fixed-layout samples and commands exchanged once per period;
//! - [`contract`]: run ids, service names, the layout hash and the handshake;
//! - [`ipc`]: the iceoryx2 node and each channel's service, shared by both sides;
//! - [`clock`]: the deadline clock and absolute-schedule waiting;
//! - [`latency`]: loop latency histograms and their interval log;
//! - [`faults`]: the fault schedule and the directives the controller carries out;
//! - [`rng`]: the one seeded PRNG (SplitMix64), identical on every platform;
//! - [`rt`]: core pinning and real-time scheduling requests;
//! - [`report`]: what a run writes (`summary.json`, `report.json`);
//! - [`telemetry`]: what a run publishes each period for onlookers, and its phase stamps;
//! - [`udp`]: the same messages as fixed-layout datagrams, for a controller on a network;
//! - [`units`]: checked conversions of the durations users type;
//! - `docs`: for the tests, the figures docs/MODEL.md quotes from runs (hidden).
//!
//! No physics, no control law, no process management lives here.

pub mod clock;
pub mod contract;
#[doc(hidden)]
pub mod docs;
pub mod faults;
pub mod hlog;
pub mod ipc;
pub mod latency;
pub mod layout;
pub mod messages;
pub mod params;
pub mod report;
pub mod rng;
pub mod rt;
pub mod scenario;
pub mod telemetry;
pub mod udp;
pub mod units;
