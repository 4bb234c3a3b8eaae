//! The measuring harness shared by every raw ping-pong (iceoryx2, UNIX socket): the payloads, the
//! ping loop (paced like the plant or back to back) with its histogram, and the pong loop.
//! Transports only implement [`PingEnd`] and [`PongEnd`], so the two ping-pongs measure exactly
//! the same thing and differ only in how the bytes travel.

use anyhow::{bail, Result};
use hdrhistogram::Histogram;
use maglev_shared::clock::{monotonic_ns, Schedule, Waiting};
use maglev_shared::contract::SHUTDOWN_SEQ;
use maglev_shared::messages::{Command, StateSample};
use maglev_shared::params::MAX_MAGNETS;

/// Magnets filled in every sample (MG-2's K), so the pong has as much to read as the controller.
pub const MAGNETS: u32 = 16;

/// The ping side of a transport.
pub trait PingEnd {
    /// Sends `s`, stamping `s.sent_ns` at the same point the plant does (after the loan, before
    /// the payload is written); returns that stamp.
    fn send(&mut self, s: &mut StateSample) -> Result<u64>;
    /// The next reply if one is there (never blocks: the ping spins, as the plant does).
    fn try_recv(&mut self) -> Result<Option<Command>>;
}

/// What one wait of the pong side gave.
pub enum Served {
    Answered,
    /// Nothing arrived within the wait's own timeout.
    Idle,
    /// The shutdown sample, or the peer is gone.
    Shutdown,
}

/// The pong side of a transport: waits for one sample (busy or sleeping, per its mode), answers
/// it with `answer` and sends the reply.
pub trait PongEnd {
    fn serve_one(&mut self, answer: &mut dyn FnMut(&StateSample, u64) -> Command)
        -> Result<Served>;
}

/// Writes the whole sample for period `seq` (every field changes with `seq`).
pub fn fill(s: &mut StateSample, seq: u64) {
    let x = seq as f64 * 1e-3;
    s.seq = seq;
    s.t_sim_s = x;
    s.magnets = MAGNETS;
    s.car.lateral_m = x;
    s.car.lateral_rate_m_per_s = x + 1.0;
    s.car.yaw_rad = x + 2.0;
    s.car.yaw_rate_rad_per_s = x + 3.0;
    s.car.vertical_m = x + 4.0;
    s.car.vertical_rate_m_per_s = x + 5.0;
    s.car.pitch_rad = x + 6.0;
    s.car.pitch_rate_rad_per_s = x + 7.0;
    for (k, m) in s.magnet.iter_mut().enumerate() {
        let y = x + k as f64;
        m.gap_z_m = y;
        m.gap_z_rate_m_per_s = y * 0.5;
        m.current_a = y * 0.25;
        m.offset_y_m = -y;
        m.offset_y_rate_m_per_s = -0.5 * y;
    }
}

/// The pong's reply: reads every field of the sample (all 32 magnet slots) and writes every
/// field of the command, so that neither side can skip touching its payload.
pub fn answer(s: &StateSample, received_ns: u64) -> Command {
    let c = &s.car;
    let mut acc = s.t_sim_s
        + c.lateral_m
        + c.lateral_rate_m_per_s
        + c.yaw_rad
        + c.yaw_rate_rad_per_s
        + c.vertical_m
        + c.vertical_rate_m_per_s
        + c.pitch_rad
        + c.pitch_rate_rad_per_s;
    let mut cmd = Command {
        answers_seq: s.seq,
        received_ns,
        magnets: s.magnets,
        ..Command::default()
    };
    for (v, m) in cmd.voltage_v.iter_mut().zip(s.magnet.iter()) {
        *v =
            m.gap_z_m + m.gap_z_rate_m_per_s + m.current_a + m.offset_y_m + m.offset_y_rate_m_per_s;
        acc += *v;
    }
    cmd.lateral_force_n = acc;
    cmd.yaw_moment_nm = -acc;
    cmd.sent_ns = monotonic_ns();
    cmd
}

/// The pong loop: answers until shutdown or `max_ns` of lifetime (its own watchdog).
pub fn pong_loop<P: PongEnd>(p: &mut P, max_ns: u64) -> Result<()> {
    let until = monotonic_ns() + max_ns;
    let mut f = answer;
    loop {
        match p.serve_one(&mut f)? {
            Served::Shutdown => return Ok(()),
            Served::Answered | Served::Idle => {
                if monotonic_ns() > until {
                    bail!("pong: lifetime of {} s exceeded", max_ns / 1_000_000_000);
                }
            }
        }
    }
}

/// How the ping side sends.
#[derive(Debug, Clone, Copy)]
pub enum Pace {
    /// One sample per period on an absolute schedule, waiting as the plant does.
    Paced { period_ns: u64, waiting: Waiting },
    /// The next sample as soon as the reply is in.
    BackToBack,
}

#[derive(Debug, Default, Clone, Copy)]
pub struct Counts {
    pub sent: u64,
    /// No reply within the timeout (counted, not recorded).
    pub lost: u64,
    /// Replies whose content did not match the sample (the pong did not read it all).
    pub wrong: u64,
}

/// Waits for the first reply (the pong is up and connected), sending a sample every 2 ms.
pub fn connect<P: PingEnd>(
    p: &mut P,
    timeout_ns: u64,
    alive: &mut dyn FnMut() -> Result<()>,
) -> Result<()> {
    let until = monotonic_ns() + timeout_ns;
    let mut s = StateSample::default();
    let mut seq = 1u64 << 40;
    loop {
        fill(&mut s, seq);
        p.send(&mut s)?;
        let resend = monotonic_ns() + 2_000_000;
        while monotonic_ns() < resend {
            if let Some(c) = p.try_recv()? {
                if c.answers_seq == seq {
                    return Ok(());
                }
            }
            std::hint::spin_loop();
        }
        alive()?;
        if monotonic_ns() > until {
            bail!(
                "the pong side did not answer within {} s",
                timeout_ns / 1_000_000_000
            );
        }
        seq += 1;
    }
}

/// Pings for `duration_ns`, recording each round trip (send stamp → reply received) into `hist`.
pub fn ping<P: PingEnd>(
    p: &mut P,
    pace: Pace,
    duration_ns: u64,
    reply_timeout_ns: u64,
    hist: &mut Histogram<u64>,
) -> Result<Counts> {
    let mut counts = Counts::default();
    let mut s = StateSample::default();
    let start = monotonic_ns() + 1_000_000;
    let end = start + duration_ns;
    let mut schedule = match pace {
        Pace::Paced { period_ns, .. } => Some(Schedule::starting_at(start, period_ns)),
        Pace::BackToBack => None,
    };
    let mut seq = 0u64;
    loop {
        if let (Some(sch), Pace::Paced { waiting, .. }) = (schedule.as_ref(), pace) {
            waiting.until(sch.current_ns());
        }
        if monotonic_ns() >= end {
            break;
        }
        fill(&mut s, seq);
        let sent = p.send(&mut s)?;
        counts.sent += 1;
        let deadline = sent + reply_timeout_ns;
        let reply = loop {
            if let Some(c) = p.try_recv()? {
                if c.answers_seq == seq {
                    break Some((monotonic_ns(), c));
                }
                continue; // a late reply to an earlier sample
            }
            if monotonic_ns() >= deadline {
                break None;
            }
            std::hint::spin_loop();
        };
        match reply {
            Some((now, c)) => {
                hist.saturating_record((now - sent).max(1));
                let want = answer(&s, 0);
                if c.lateral_force_n != want.lateral_force_n || c.voltage_v != want.voltage_v {
                    counts.wrong += 1;
                }
            }
            None => counts.lost += 1,
        }
        seq += 1;
        if let Some(sch) = schedule.as_mut() {
            sch.advance(monotonic_ns());
        }
    }
    Ok(counts)
}

/// The shutdown sample.
pub fn shutdown<P: PingEnd>(p: &mut P) {
    let mut s = StateSample {
        seq: SHUTDOWN_SEQ,
        ..StateSample::default()
    };
    let _ = p.send(&mut s);
}

/// Byte view of a plain `#[repr(C)]` message (no padding: every field is explicit).
pub fn bytes_of<T: Copy>(v: &T) -> &[u8] {
    // SAFETY: T is a Copy #[repr(C)] message of numbers without implicit padding; any reading
    // of its bytes is defined.
    unsafe { std::slice::from_raw_parts(v as *const T as *const u8, std::mem::size_of::<T>()) }
}

/// A message read back from its bytes (any bit pattern is a valid message of numbers).
pub fn from_bytes<T: Copy>(b: &[u8]) -> T {
    assert_eq!(b.len(), std::mem::size_of::<T>());
    // SAFETY: the length matches and every bit pattern is a valid T (u64, u32, f64 fields).
    unsafe { std::ptr::read_unaligned(b.as_ptr() as *const T) }
}

/// Histogram of round trips (ns), as the loop records them.
pub fn new_hist() -> Histogram<u64> {
    Histogram::new_with_bounds(1, 10_000_000_000, 3).expect("valid bounds")
}

const _: () = assert!(std::mem::size_of::<StateSample>() == 1384);
const _: () = assert!(std::mem::size_of::<Command>() == 304);
const _: () = assert!(MAX_MAGNETS == 32);
