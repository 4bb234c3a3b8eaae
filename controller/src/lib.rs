//! The control law of the maglev car, as a library shared by the controller process and offline
//! runs: per-magnet levitation — the paper's PI on γ (Eq. 31) or the EMS state feedback — and
//! LQR lateral guidance (Eqs. 15–21, 28–29).
//!
//! Main types:
//! - [`ControlLaw`]: the whole law of one car, built from the plant's [`ControllerSetup`] (a
//!   sheet of gains the plant computed, validated) and advanced by [`ControlLaw::update`];
//! - [`design`]: how the plant computes that sheet; [`ems`]: the EMS magnet, its design (a
//!   discrete LQR on the sampled magnet, [`riccati::solve_dare`]) and its run-time law;
//! - [`Pi`]: one magnet's PI on γ = i/h_z, an increment on the feed-forward V0 = R0·i0, with
//!   saturation and anti-windup;
//! - [`LateralLqr`]: the lateral gains `(G1, G2)` from a numerical Riccati solution
//!   ([`riccati::solve_care`], matrix-sign method), checked against Eq. 21;
//! - [`sampled`]: a sampled loop's poles, delay margin, phase margin and period limit;
//! - [`client`]: the controller's end of the iceoryx2 link (handshake, setup, one command per
//!   sample, fault directives), generic over the service type;
//! - [`stability::vertical_loop_poles`]: poles of the linearised vertical loop, the evidence for
//!   the default Γ0.
//!
//! Time semantics: [`ControlLaw::update`] is called once per control period with the
//! [`StateSample`] taken at the period's *start*; the [`Command`] it writes (coil voltages,
//! lateral force, yaw moment) acts from when the plant applies it until the next one, and the
//! integrals advance by one period per call. The law keeps no clock of its own: it never reads `t_sim_s`
//! or the timestamps, so offline and real-time runs with the same samples give the same bits.
//!
//! [`ControllerSetup`]: maglev_shared::messages::ControllerSetup
//! [`StateSample`]: maglev_shared::messages::StateSample
//! [`Command`]: maglev_shared::messages::Command

// A closed stdout or stderr drops a message instead of panicking (maglev_shared::rt).
macro_rules! eprintln { ($($t:tt)*) => { maglev_shared::lossy_eprintln!($($t)*) } }

pub mod client;
pub mod design;
pub mod eigen;
pub mod ems;
pub mod law;
pub mod lqr;
pub mod pi;
pub mod riccati;
pub mod sampled;
pub mod stability;
pub mod udp_client;
pub mod worst_jitter;

pub use law::{ControlLaw, LawError, LQR_STATE_WEIGHT};
pub use lqr::{LateralLqr, LqrError};
pub use pi::{Pi, PiError, MIN_GAP_M};
pub use riccati::{solve_care, solve_dare, RiccatiError};
pub use stability::{pitch_ratio, sampled_vertical_loop_poles, vertical_loop_poles};
