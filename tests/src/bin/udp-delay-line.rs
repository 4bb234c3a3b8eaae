//! A delay line for UDP, in place of `tc netem` where the kernel has none (this VM's kernel is
//! built without `CONFIG_NET_SCH_NETEM`, and has no modules): it sits between a controller and
//! the plant, on two real links (veth pairs into the namespaces of each), and forwards every
//! datagram in both directions after a delay drawn uniformly from [delay − jitter, delay +
//! jitter], dropping each with probability `loss` — netem's `delay D J loss P` with a uniform
//! jitter. It sleeps until the next datagram is due (SCHED_FIFO with `--rt`, timer slack 1 ns),
//! so its own lateness is a wake-up's (tens of µs), and it reports what it did when it stops.
//! Never shipped: tests/tests/netlink.rs runs it.

use clap::Parser;
use maglev_shared::clock::monotonic_ns;
use maglev_shared::rng::SplitMix64;
use std::io::ErrorKind;
use std::net::{SocketAddr, UdpSocket};
use std::os::fd::AsRawFd;

#[derive(Debug, Parser)]
struct Cli {
    /// Where the controller's datagrams are received (the address the controller is given).
    #[arg(long)]
    listen: SocketAddr,
    /// The plant's listen address.
    #[arg(long)]
    plant: SocketAddr,
    /// The local address toward the plant (its port 0: any).
    #[arg(long)]
    via: SocketAddr,
    /// One-way delay (µs).
    #[arg(long, default_value_t = 0.0)]
    delay_us: f64,
    /// Uniform jitter around it (± µs).
    #[arg(long, default_value_t = 0.0)]
    jitter_us: f64,
    /// Probability of dropping each datagram, each way.
    #[arg(long, default_value_t = 0.0)]
    loss: f64,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// SCHED_FIFO 70 (root).
    #[arg(long)]
    rt: bool,
    /// Pin to this core.
    #[arg(long)]
    core: Option<usize>,
    /// Stop after this long whatever happens (s).
    #[arg(long, default_value_t = 120)]
    max_s: u64,
}

/// A datagram on its way.
struct InFlight {
    due: u64,
    to_plant: bool,
    len: usize,
    bytes: [u8; 1500],
}

fn main() {
    let cli = Cli::parse();
    maglev_shared::rt::install_stop_handler();
    let mut rt = maglev_shared::rt::RtOutcome::default();
    if let Some(c) = cli.core {
        maglev_shared::rt::pin_to_core(c, &mut rt);
    }
    let _dma = cli
        .rt
        .then(|| maglev_shared::rt::request_realtime(70, false, &mut rt))
        .flatten();
    for r in &rt.refusals {
        eprintln!("udp-delay-line: {r}");
    }
    // SAFETY: a prctl on this thread's own timer slack.
    unsafe { libc::prctl(libc::PR_SET_TIMERSLACK, 1, 0, 0, 0) };
    let outside = UdpSocket::bind(cli.listen).expect("bind --listen");
    let inside = UdpSocket::bind(cli.via).expect("bind --via");
    inside.connect(cli.plant).expect("connect --plant");
    outside.set_nonblocking(true).unwrap();
    inside.set_nonblocking(true).unwrap();
    let mut rng = SplitMix64::new(cli.seed);
    let mut controller: Option<SocketAddr> = None;
    let mut queue: Vec<InFlight> = Vec::with_capacity(256);
    let (mut forwarded, mut dropped, mut late_ns_max) = ([0u64; 2], [0u64; 2], 0u64);
    let stop_at = monotonic_ns() + cli.max_s * 1_000_000_000;
    let mut buf = [0u8; 1500];
    while !maglev_shared::rt::stop_requested() && monotonic_ns() < stop_at {
        // Everything that came in, either way, onto the line.
        for to_plant in [true, false] {
            loop {
                let got = if to_plant {
                    outside.recv_from(&mut buf).map(|(n, from)| (n, Some(from)))
                } else {
                    inside.recv(&mut buf).map(|n| (n, None))
                };
                let (len, from) = match got {
                    Ok(r) => r,
                    Err(e) if e.kind() == ErrorKind::WouldBlock => break,
                    Err(_) => continue,
                };
                if let Some(f) = from {
                    controller = Some(f);
                }
                let now = monotonic_ns();
                if rng.next_f64() < cli.loss {
                    dropped[usize::from(to_plant)] += 1;
                    continue;
                }
                let d = cli.delay_us + cli.jitter_us * (2.0 * rng.next_f64() - 1.0);
                let mut f = InFlight {
                    due: now + (d.max(0.0) * 1e3) as u64,
                    to_plant,
                    len,
                    bytes: [0; 1500],
                };
                f.bytes[..len].copy_from_slice(&buf[..len]);
                let at = queue.partition_point(|q| q.due <= f.due);
                queue.insert(at, f);
            }
        }
        // What is due, out.
        let now = monotonic_ns();
        while queue.first().is_some_and(|q| q.due <= now) {
            let f = queue.remove(0);
            late_ns_max = late_ns_max.max(now - f.due);
            let sent = if f.to_plant {
                inside.send(&f.bytes[..f.len]).is_ok()
            } else {
                controller.is_some_and(|c| outside.send_to(&f.bytes[..f.len], c).is_ok())
            };
            forwarded[usize::from(f.to_plant)] += u64::from(sent);
        }
        // Asleep until the next is due or a datagram comes.
        let wait_ns = queue
            .first()
            .map_or(10_000_000, |q| q.due.saturating_sub(monotonic_ns()));
        let ts = libc::timespec {
            tv_sec: (wait_ns / 1_000_000_000) as libc::time_t,
            tv_nsec: (wait_ns % 1_000_000_000) as libc::c_long,
        };
        let mut fds = [outside.as_raw_fd(), inside.as_raw_fd()].map(|fd| libc::pollfd {
            fd,
            events: libc::POLLIN,
            revents: 0,
        });
        // SAFETY: two valid pollfds and a timespec, for the duration of the call.
        unsafe { libc::ppoll(fds.as_mut_ptr(), 2, &ts, std::ptr::null()) };
    }
    eprintln!(
        "udp-delay-line: to the plant {} forwarded, {} dropped; to the controller {} forwarded, {} dropped; latest send {:.1} µs after due",
        forwarded[1],
        dropped[1],
        forwarded[0],
        dropped[0],
        late_ns_max as f64 / 1e3
    );
}
