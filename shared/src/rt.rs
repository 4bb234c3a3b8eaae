//! Real-time settings for either process: core pinning, SCHED_FIFO, locked memory and the CPU's
//! wake-up latency. Each is a request that may be refused (no privilege, no such core); a refusal
//! is reported in plain words, never silently ignored, and never fatal.
//!
//! And how a process of the rig ends: the signals that stop it cleanly ([`install_stop_handler`])
//! and its standard streams, which may close under it ([`lossy_stdio!`]).

use std::fs::File;
use std::io::Write;

/// What was asked and what was granted, for the report and the terminal.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RtOutcome {
    pub core: Option<usize>,
    pub pinned: bool,
    pub sched_fifo: bool,
    pub mlockall: bool,
    pub cpu_dma_latency: bool,
    /// One line per refusal.
    pub refusals: Vec<String>,
}

/// Pins the calling thread to `core`. The core is checked against the machine's online cores,
/// not against the inherited affinity mask (a child of a pinned parent would see only its
/// parent's core).
pub fn pin_to_core(core: usize, out: &mut RtOutcome) {
    out.core = Some(core);
    let online = online_cores();
    if core >= online {
        out.refusals.push(format!(
            "core {core} does not exist on this machine ({online} online): not pinned"
        ));
    } else if core_affinity::set_for_current(core_affinity::CoreId { id: core }) {
        out.pinned = true;
    } else {
        out.refusals
            .push(format!("pinning to core {core} was refused by the kernel"));
    }
}

/// The machine's online cores (at least 1).
pub fn online_cores() -> usize {
    // SAFETY: sysconf has no preconditions.
    unsafe { libc::sysconf(libc::_SC_NPROCESSORS_ONLN) }.max(1) as usize
}

/// SCHED_FIFO at `priority` and mlockall; returns the handle that keeps the CPU's DMA latency at
/// 0 while it lives when `dma_latency` is set.
pub fn request_realtime(priority: i32, dma_latency: bool, out: &mut RtOutcome) -> Option<File> {
    let param = libc::sched_param {
        sched_priority: priority,
    };
    // SAFETY: plain syscalls on the calling thread with valid arguments.
    if unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) } == 0 {
        out.sched_fifo = true;
    } else {
        out.refusals.push(format!(
            "SCHED_FIFO priority {priority} was refused: {}",
            std::io::Error::last_os_error()
        ));
    }
    // SAFETY: as above.
    if unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) } == 0 {
        out.mlockall = true;
    } else {
        out.refusals.push(format!(
            "mlockall was refused: {}",
            std::io::Error::last_os_error()
        ));
    }
    if !dma_latency {
        return None;
    }
    // Holding /dev/cpu_dma_latency open with 0 keeps the CPU out of deep idle states.
    match File::options().write(true).open("/dev/cpu_dma_latency") {
        Ok(mut f) => match f.write_all(&0i32.to_ne_bytes()) {
            Ok(()) => {
                out.cpu_dma_latency = true;
                Some(f)
            }
            Err(e) => {
                out.refusals
                    .push(format!("writing /dev/cpu_dma_latency was refused: {e}"));
                None
            }
        },
        Err(e) => {
            out.refusals
                .push(format!("/dev/cpu_dma_latency cannot be opened: {e}"));
            None
        }
    }
}

/// Puts the calling thread on the default scheduler at its inherited nice value (a thread of
/// a SCHED_FIFO process whose work has no deadline, and whose children must not inherit the
/// real-time policy). Best effort.
pub fn normal_this_thread() {
    let normal = libc::sched_param { sched_priority: 0 };
    // SAFETY: acts on the calling thread only.
    unsafe {
        libc::sched_setscheduler(0, libc::SCHED_OTHER, &normal);
    }
}

/// The first stop signal that arrived (0: none).
static STOP: std::sync::atomic::AtomicI32 = std::sync::atomic::AtomicI32::new(0);

extern "C" fn on_stop_signal(signal: libc::c_int) {
    let _ = STOP.compare_exchange(
        0,
        signal,
        std::sync::atomic::Ordering::Relaxed,
        std::sync::atomic::Ordering::Relaxed,
    );
}

/// The signals that stop a command cleanly, its results written: Ctrl-C, `kill`, a closed
/// terminal, Ctrl-\, and SIGUSR1 (whose default would end the process with nothing written).
pub const STOP_SIGNALS: [libc::c_int; 5] = [
    libc::SIGINT,
    libc::SIGTERM,
    libc::SIGHUP,
    libc::SIGQUIT,
    libc::SIGUSR1,
];

/// Makes the calling thread the least favoured of normal threads (the default scheduler even if
/// it inherited SCHED_FIFO, nice 19), so a helper thread on the loop's core (a log writer) runs
/// in the loop's idle time instead of delaying it. Best effort: if refused, nothing changes.
pub fn lower_this_thread() {
    let normal = libc::sched_param { sched_priority: 0 };
    // SAFETY: on Linux both calls with pid/who = 0 act on the calling thread only.
    unsafe {
        libc::sched_setscheduler(0, libc::SCHED_OTHER, &normal);
        libc::setpriority(libc::PRIO_PROCESS, 0, 19);
    }
}

/// Turns the [`STOP_SIGNALS`] into a flag the loop polls, so a stop still ends the run cleanly
/// (report written, peer told, shared memory released).
pub fn install_stop_handler() {
    let handler = on_stop_signal as extern "C" fn(libc::c_int);
    for signal in STOP_SIGNALS {
        // SAFETY: the handler only stores to an atomic, which is async-signal-safe.
        unsafe {
            libc::signal(signal, handler as *const () as libc::sighandler_t);
        }
    }
}

/// True once one of the [`STOP_SIGNALS`] arrived.
#[inline]
pub fn stop_requested() -> bool {
    STOP.load(std::sync::atomic::Ordering::Relaxed) != 0
}

/// The name of the stop signal that arrived, if one did (`SIGINT`, …).
pub fn stop_signal() -> Option<&'static str> {
    Some(match STOP.load(std::sync::atomic::Ordering::Relaxed) {
        0 => return None,
        libc::SIGINT => "SIGINT",
        libc::SIGTERM => "SIGTERM",
        libc::SIGHUP => "SIGHUP",
        libc::SIGQUIT => "SIGQUIT",
        libc::SIGUSR1 => "SIGUSR1",
        _ => "a signal",
    })
}

/// Writes to stderr what can be written: a closed stderr (`2>&1 | head -c 20`) drops the text
/// instead of panicking. See [`lossy_stdio!`].
pub fn write_stderr(args: std::fmt::Arguments) {
    let _ = std::io::stderr().write_fmt(args);
}

/// Writes to stdout what can be written (a closed stdout drops the text).
pub fn write_stdout(args: std::fmt::Arguments) {
    let _ = std::io::stdout().write_fmt(args);
}

/// `eprintln!` that drops what a closed stderr cannot take instead of panicking (a panic
/// mid-run is an exit 101 that loses the run's results). Each crate of the rig shadows std's
/// `eprintln!`, `eprint!`, `println!` and `print!` with these at its root (textual scope reaches
/// every module), so no message anywhere can end a run.
#[macro_export]
macro_rules! lossy_eprintln {
    () => { $crate::rt::write_stderr(format_args!("\n")) };
    ($($arg:tt)*) => { $crate::rt::write_stderr(format_args!("{}\n", format_args!($($arg)*))) };
}

/// `eprint!`, lossy: see [`lossy_eprintln!`].
#[macro_export]
macro_rules! lossy_eprint {
    ($($arg:tt)*) => { $crate::rt::write_stderr(format_args!($($arg)*)) };
}

/// `println!`, lossy: see [`lossy_eprintln!`].
#[macro_export]
macro_rules! lossy_println {
    () => { $crate::rt::write_stdout(format_args!("\n")) };
    ($($arg:tt)*) => { $crate::rt::write_stdout(format_args!("{}\n", format_args!($($arg)*))) };
}

/// `print!`, lossy: see [`lossy_eprintln!`].
#[macro_export]
macro_rules! lossy_print {
    ($($arg:tt)*) => { $crate::rt::write_stdout(format_args!($($arg)*)) };
}

/// A thread's counts from the kernel (`getrusage(RUSAGE_THREAD)`), or their growth over an
/// interval.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct ThreadUsage {
    pub minor_faults: u64,
    pub major_faults: u64,
    /// The thread gave up the CPU (a sleep, a blocking call).
    pub voluntary_switches: u64,
    /// The thread was preempted: something else ran on its core while it wanted to run.
    pub involuntary_switches: u64,
    /// CPU time, user and system (ns).
    pub cpu_ns: u64,
}

impl ThreadUsage {
    /// The growth from `earlier` to `self`.
    pub fn since(&self, earlier: &Self) -> Self {
        Self {
            minor_faults: self.minor_faults.saturating_sub(earlier.minor_faults),
            major_faults: self.major_faults.saturating_sub(earlier.major_faults),
            voluntary_switches: self
                .voluntary_switches
                .saturating_sub(earlier.voluntary_switches),
            involuntary_switches: self
                .involuntary_switches
                .saturating_sub(earlier.involuntary_switches),
            cpu_ns: self.cpu_ns.saturating_sub(earlier.cpu_ns),
        }
    }
}

/// The calling thread's counts from the kernel: page faults, context switches, CPU time.
pub fn thread_usage() -> ThreadUsage {
    // SAFETY: getrusage writes the struct it is given; RUSAGE_THREAD is the calling thread.
    let mut u: libc::rusage = unsafe { std::mem::zeroed() };
    unsafe {
        libc::getrusage(libc::RUSAGE_THREAD, &mut u);
    }
    let ns = |t: libc::timeval| t.tv_sec as u64 * 1_000_000_000 + t.tv_usec as u64 * 1_000;
    ThreadUsage {
        minor_faults: u.ru_minflt as u64,
        major_faults: u.ru_majflt as u64,
        voluntary_switches: u.ru_nvcsw as u64,
        involuntary_switches: u.ru_nivcsw as u64,
        cpu_ns: ns(u.ru_utime) + ns(u.ru_stime),
    }
}
