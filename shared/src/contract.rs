//! How the two processes find and trust each other: service names and the iceoryx2 prefix
//! derived from a run id, the layout hash, and the handshake messages (whose own layout never
//! changes, so that a controller of another layout can always be told why it is refused).
//!
//! Connection sequence (docs/PROTOCOL.md):
//! 1. the plant creates every service of the run, then starts (or waits for) the controller;
//! 2. the controller opens `hello` and `welcome` and publishes [`Hello`] (`kind = HELLO`) with
//!    its layout hash (`layout::LAYOUT_HASH`) until it receives a [`Welcome`];
//! 3. the plant answers with `Welcome { accepted: ADMITTED }`, or with a [`Refusal`] code (the
//!    layout or protocol differs, another controller is admitted, the greeter is not the process
//!    the plant started, or the Hello's pid is not its sender's); a refused greeter is ignored
//!    and the run goes on. An admitted controller opens the data services and publishes
//!    `Hello { kind = READY }` from the same iceoryx2 node: from then on the plant obeys
//!    commands from that node only, and the controller obeys setups, samples and directives
//!    from the node that welcomed it only;
//! 4. the plant publishes the fault directives and then the
//!    [`ControllerSetup`](crate::messages::ControllerSetup), then one
//!    [`StateSample`](crate::messages::StateSample) per period, each answered by one
//!    [`Command`](crate::messages::Command).

use iceoryx2::prelude::ZeroCopySend;

/// Bumped whenever the meaning (not only the layout) of a message changes.
pub const PROTOCOL_VERSION: u32 = 4;

/// `b"MAGLEVH1"`, little-endian: identifies handshake messages.
pub const HANDSHAKE_MAGIC: u64 = u64::from_le_bytes(*b"MAGLEVH1");

/// A [`StateSample`] with this `seq` ends the run: the controller exits cleanly.
pub const SHUTDOWN_SEQ: u64 = u64::MAX;

/// `Hello::kind`: the controller asks to be admitted.
pub const HELLO: u32 = 0;
/// `Hello::kind`: the controller's data ports exist; the plant may start.
pub const READY: u32 = 1;

/// Controller → plant during the handshake. Fixed layout across all versions.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, ZeroCopySend)]
#[type_name("maglev::Hello")]
pub struct Hello {
    pub magic: u64,
    pub layout_hash: u64,
    pub protocol: u32,
    pub kind: u32,
    pub pid: u64,
}

/// `Welcome::accepted` of an admitted controller.
pub const ADMITTED: u32 = 1;

/// Why the plant refused a greeting (`Welcome::accepted`; anything but [`ADMITTED`] refuses).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum Refusal {
    /// The layout hash or the protocol version differs.
    Layout = 0,
    /// Another controller is admitted and alive.
    Busy = 2,
    /// The run admits one process only (the controller the plant started, or the pid of
    /// `--admit-pid`), and this is another.
    NotStarted = 3,
    /// The Hello's pid is not the pid of the process that published it.
    PidMismatch = 4,
}

impl Refusal {
    pub fn code(self) -> u32 {
        self as u32
    }

    pub fn from_code(code: u32) -> Option<Self> {
        [
            Self::Layout,
            Self::Busy,
            Self::NotStarted,
            Self::PidMismatch,
        ]
        .into_iter()
        .find(|r| r.code() == code)
    }

    pub fn reason(self) -> &'static str {
        match self {
            Self::Layout => "its message layout or protocol differs from the plant's",
            Self::Busy => "another controller is admitted to this run and alive",
            Self::NotStarted => {
                "this run admits one process only (the controller the plant started, or --admit-pid) and this is another"
            }
            Self::PidMismatch => "its Hello claims a pid that is not its own",
        }
    }
}

/// Plant → controller during the handshake. Fixed layout across all versions.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, ZeroCopySend)]
#[type_name("maglev::Welcome")]
pub struct Welcome {
    pub magic: u64,
    /// The plant's own layout hash, so a refused controller can say what it should have been.
    pub layout_hash: u64,
    pub protocol: u32,
    /// [`ADMITTED`], or the [`Refusal`] code that says why not.
    pub accepted: u32,
    /// The pid of the controller this answers.
    pub controller_pid: u64,
}

/// The named channels of one run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Channel {
    /// [`Hello`], controller → plant.
    Hello,
    /// [`Welcome`], plant → controller.
    Welcome,
    /// [`ControllerSetup`], plant → controller, once per attach.
    Setup,
    /// [`StateSample`], plant → controller, once per period.
    State,
    /// [`Command`], controller → plant, once per period.
    Command,
    /// Event, plant → controller: "a state sample is waiting" (for `--wait event`).
    Wake,
    /// [`FaultDirective`], plant → controller: faults the controller carries out itself.
    Control,
    /// [`Telemetry`](crate::telemetry::Telemetry), plant → onlookers, once per period: never
    /// read by the controller, never read back by the plant.
    Telemetry,
}

impl Channel {
    /// Every channel, in the order of a run's life.
    pub const ALL: [Self; 8] = [
        Self::Hello,
        Self::Welcome,
        Self::Control,
        Self::Setup,
        Self::State,
        Self::Wake,
        Self::Command,
        Self::Telemetry,
    ];

    /// Who publishes on it.
    pub fn from_plant(self) -> bool {
        !matches!(self, Self::Hello | Self::Command)
    }

    /// Who publishes and who reads, in words.
    pub fn direction(self) -> &'static str {
        match self {
            Self::Hello | Self::Command => "controller → plant",
            Self::Telemetry => "plant → onlookers",
            _ => "plant → controller",
        }
    }

    /// The payload type (`None` for the event).
    pub fn payload(self) -> Option<&'static str> {
        match self {
            Self::Hello => Some("Hello"),
            Self::Welcome => Some("Welcome"),
            Self::Setup => Some("ControllerSetup"),
            Self::State => Some("StateSample"),
            Self::Command => Some("Command"),
            Self::Wake => None,
            Self::Control => Some("FaultDirective"),
            Self::Telemetry => Some("Telemetry"),
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Self::Hello => "hello",
            Self::Welcome => "welcome",
            Self::Setup => "setup",
            Self::State => "state",
            Self::Command => "command",
            Self::Wake => "wake",
            Self::Control => "control",
            Self::Telemetry => "telemetry",
        }
    }
}

/// Identifies one run: its services are `maglev/<id>/<channel>` and its iceoryx2 files carry the
/// prefix `mglv_<id>_`, so concurrent runs never see each other.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RunId(String);

/// Longest run id: iceoryx2 file names must stay short.
pub const RUN_ID_MAX_LEN: usize = 24;

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum RunIdError {
    #[error(
        "run id '{0}' is invalid: use 1 to {RUN_ID_MAX_LEN} characters from a-z, A-Z, 0-9 and '-'"
    )]
    Invalid(String),
}

impl RunId {
    pub fn new(id: &str) -> Result<Self, RunIdError> {
        let ok = !id.is_empty()
            && id.len() <= RUN_ID_MAX_LEN
            && id.chars().all(|c| c.is_ascii_alphanumeric() || c == '-');
        if ok {
            Ok(Self(id.to_string()))
        } else {
            Err(RunIdError::Invalid(id.to_string()))
        }
    }

    /// A fresh id from the pid and the clock.
    pub fn generate() -> Self {
        let nanos = crate::clock::monotonic_ns();
        Self(format!("{}-{:x}", std::process::id(), nanos & 0xff_ffff))
    }

    pub fn as_str(&self) -> &str {
        &self.0
    }

    pub fn service_name(&self, channel: Channel) -> String {
        format!("maglev/{}/{}", self.0, channel.name())
    }

    /// The iceoryx2 prefix of every file of this run.
    pub fn prefix(&self) -> String {
        format!("mglv_{}_", self.0)
    }

    /// An iceoryx2 configuration scoped to this run.
    pub fn iceoryx_config(&self) -> iceoryx2::config::Config {
        use iceoryx2::prelude::*;
        let mut config = iceoryx2::config::Config::default();
        config.global.prefix = FileName::new(self.prefix().as_bytes())
            .expect("a validated run id makes a valid file name");
        config
    }
}

impl std::fmt::Display for RunId {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn run_ids_are_validated_and_scope_everything() {
        let id = RunId::new("abc-12").unwrap();
        assert_eq!(id.service_name(Channel::State), "maglev/abc-12/state");
        assert_eq!(id.prefix(), "mglv_abc-12_");
        let _ = id.iceoryx_config();
        for bad in ["", "a/b", "a b", "ä", &"x".repeat(RUN_ID_MAX_LEN + 1)] {
            assert!(RunId::new(bad).is_err(), "{bad:?} accepted");
        }
        let g = RunId::generate();
        assert!(RunId::new(g.as_str()).is_ok());
    }

    #[test]
    fn handshake_layout_is_fixed() {
        // These two must never change: they are how a mismatch is explained.
        assert_eq!(std::mem::size_of::<Hello>(), 32);
        assert_eq!(std::mem::size_of::<Welcome>(), 32);
        assert_eq!(HANDSHAKE_MAGIC.to_le_bytes(), *b"MAGLEVH1");
    }
}
