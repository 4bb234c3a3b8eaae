//! `maglev-scope`: a passive live viewer of a maglev-hil run. It reads the plant's telemetry
//! channel (and nothing else), and serves what it reads — a self-contained web page, the
//! Foxglove WebSocket protocol, an MCAP recording — without ever publishing on the run or
//! slowing its loop.
//!
//! Why these crates (chosen by what they cost): the WebSocket is `tungstenite` with its
//! handshake only (blocking, no async runtime, 10 small crates), the HTTP side a hand-written
//! responder of three routes (no server framework: `axum` or `tiny_http` would add a runtime or
//! a second request parser for a page and two JSON files), and MCAP is the `mcap` crate with its
//! default features off (no zstd/lz4 C code to build; chunks are written uncompressed, about
//! 0.9 kB a period). The Foxglove SDK (`foxglove`, ~115 crates, Rust ≥ 1.88, an async runtime)
//! would do both jobs but costs more build than the whole rest of the workspace's viewer side,
//! and its API still changes from release to release.
//!
//! Threads: the reader polls the subscriber every millisecond and never blocks on anything the
//! browsers or the disk do (every hand-off is a bounded queue that drops and counts); each web
//! or Foxglove client has a thread of its own; the recorder writes on its own thread. The whole
//! process runs under `SCHED_IDLE` ([`priority`]), so it only ever gets the CPU the loop leaves.

pub mod cdr;
pub mod cli;
pub mod discover;
pub mod envelope;
pub mod foxglove;
pub mod http;
pub mod hub;
pub mod live;
pub mod priority;
pub mod record;
pub mod replay;
pub mod verdict;
