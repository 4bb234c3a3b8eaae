//! The control law of the maglev car: per-magnet PI levitation (Eq. 31) and LQR lateral
//! guidance (Eqs. 15–21, 28–29), as a library shared by the controller process and offline runs.
//!
//! Main types:
//! - [`ControlLaw`]: the whole law of one car, built from the plant's [`ControllerSetup`]
//!   (validated, gains solved once) and advanced by [`ControlLaw::update`];
//! - [`Pi`]: one magnet's PI on γ = i/h_z, an increment on the feed-forward V0 = R0·i0, with
//!   saturation and anti-windup;
//! - [`LateralLqr`]: the lateral gains `(G1, G2)` from a numerical Riccati solution
//!   ([`riccati::solve_care`], matrix-sign method), checked against Eq. 21;
//! - [`client`]: the controller's end of the iceoryx2 link (handshake, setup, one command per
//!   sample, fault directives), generic over the service type;
//! - [`stability::vertical_loop_poles`]: poles of the linearised vertical loop, the evidence for
//!   the default Γ0.
//!
//! Time semantics: [`ControlLaw::update`] is called once per control period with the
//! [`StateSample`] taken at the period's *start*; the [`Command`] it writes (coil voltages,
//! lateral force, yaw moment) is held by the plant for that whole period, and the PI integrals
//! advance by one period per call. The law keeps no clock of its own: it never reads `t_sim_s`
//! or the timestamps, so offline and real-time runs with the same samples give the same bits.
//!
//! [`ControllerSetup`]: maglev_shared::messages::ControllerSetup
//! [`StateSample`]: maglev_shared::messages::StateSample
//! [`Command`]: maglev_shared::messages::Command

pub mod client;
pub mod law;
pub mod lqr;
pub mod pi;
pub mod riccati;
pub mod stability;

pub use law::{ControlLaw, LawError, LQR_STATE_WEIGHT};
pub use lqr::{LateralLqr, LqrError};
pub use pi::{Pi, PiError, MIN_GAP_M};
pub use riccati::{solve_care, RiccatiError};
pub use stability::{pitch_ratio, sampled_vertical_loop_poles, vertical_loop_poles};
