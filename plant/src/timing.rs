//! Command timing: when, in simulated time, a command takes effect (docs/MODEL.md §8).
//!
//! A period's step is driven by a [`Drive`]: the command in force at the period's start and the
//! commands that take over within it, each at a fraction of the period. [`Arrivals`] turns
//! commands that arrive (in wall time in a real-time run, emulated in lockstep and `simulate`)
//! into drives, by the scenario's [`CommandTiming`], applying them in order of arrival but never
//! one older than a command already applied. [`Emulation`] is a controller's timing in
//! simulated time: the scenario's fixed delay and its timing faults, decided per sample by the
//! same [`ControllerFaults`] a real controller carries out.

use maglev_shared::faults::{ControllerFaults, Fault, FaultDirective, Misbehaviour, Swap};
use maglev_shared::messages::Command;
use maglev_shared::scenario::CommandTiming;

/// Commands that can take over within one period; more (only under heavy jitter or bursts of
/// late replies) replace the last switch's command at its instant.
pub const MAX_SWITCHES: usize = 4;

/// What drives one step: the command in force at its start, then up to [`MAX_SWITCHES`]
/// commands taking over at fractions 0 < f < 1 of the period, in order.
#[derive(Debug, Clone)]
pub struct Drive {
    start: Command,
    switches: [(f64, Command); MAX_SWITCHES],
    n: usize,
}

impl Drive {
    /// `cmd` held over the whole period.
    pub fn held(cmd: &Command) -> Self {
        Self {
            start: *cmd,
            switches: [(0.0, *cmd); MAX_SWITCHES],
            n: 0,
        }
    }

    /// The command acting at the period's end.
    pub fn end(&self) -> &Command {
        match self.n {
            0 => &self.start,
            n => &self.switches[n - 1].1,
        }
    }

    /// The period's segments in order: (from, to, command), fractions of the period covering
    /// [0, 1] exactly (a held command is one segment from 0.0 to 1.0).
    pub fn segments(&self) -> impl Iterator<Item = (f64, f64, &Command)> + '_ {
        (0..=self.n).map(move |i| {
            let (from, cmd) = match i {
                0 => (0.0, &self.start),
                i => (self.switches[i - 1].0, &self.switches[i - 1].1),
            };
            let to = if i < self.n { self.switches[i].0 } else { 1.0 };
            (from, to, cmd)
        })
    }

    fn reset(&mut self, start: &Command) {
        self.start = *start;
        self.n = 0;
    }

    fn switch(&mut self, at: f64, cmd: &Command) {
        if self.n == MAX_SWITCHES {
            self.switches[MAX_SWITCHES - 1].1 = *cmd;
        } else {
            self.switches[self.n] = (at, *cmd);
            self.n += 1;
        }
    }
}

/// An instant of simulated time as (period, fraction of it), 0 ≤ fraction < 1: exact at period
/// boundaries, however long the run.
#[derive(Debug, Clone, Copy, PartialEq, PartialOrd)]
pub struct Due {
    pub period: u64,
    pub fraction: f64,
}

impl Due {
    /// `periods` (≥ 0) after the start of period `seq`.
    pub fn after(seq: u64, periods: f64) -> Self {
        let whole = periods.floor();
        Self {
            period: seq + whole as u64,
            fraction: periods - whole,
        }
    }

    /// The start of period `seq`.
    pub fn start_of(seq: u64) -> Self {
        Self {
            period: seq,
            fraction: 0.0,
        }
    }
}

/// A command on its way, with when it acts.
#[derive(Debug, Clone, Copy)]
struct Pending {
    due: Due,
    /// It arrived after its own period (late).
    late: bool,
    cmd: Command,
}

/// Commands that have arrived and are waiting to act, and the one acting now.
#[derive(Debug, Clone)]
pub struct Arrivals {
    timing: CommandTiming,
    /// Sorted by due time (equal ones in order of arrival).
    pending: Vec<Pending>,
    in_force: Command,
    /// The newest sample whose command has acted: an older one never does.
    newest: Option<u64>,
    drive: Drive,
    /// The sequence numbers received lately: a duplicate never acts.
    window: SeqWindow,
    /// Replies that arrived after their period and acted / were dropped as superseded (or, for
    /// `period-start`, as late).
    pub late_applied: u64,
    pub late_discarded: u64,
    /// Commands whose sequence number had been received already (a repetition, an insertion):
    /// discarded as they arrive.
    pub duplicates: u64,
    /// Commands that arrived after one with a later sequence number (they act only if nothing
    /// newer has).
    pub out_of_order: u64,
}

/// Whether a command's sequence number is new.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Seen {
    New,
    /// New, but after a later one.
    OutOfOrder,
    /// Received before.
    Duplicate,
}

/// The sequence numbers received: the newest and a bit for each of the 64 before it (a replay
/// window, as IPsec's). One further behind is taken as new, out of order: it cannot act over a
/// newer command anyway.
#[derive(Debug, Clone, Copy, Default)]
pub struct SeqWindow {
    newest: Option<u64>,
    bits: u64,
}

impl SeqWindow {
    pub fn receive(&mut self, seq: u64) -> Seen {
        let Some(newest) = self.newest else {
            self.newest = Some(seq);
            self.bits = 1;
            return Seen::New;
        };
        if seq > newest {
            let shift = seq - newest;
            self.bits = if shift >= 64 { 0 } else { self.bits << shift } | 1;
            self.newest = Some(seq);
            return Seen::New;
        }
        let behind = newest - seq;
        if behind >= 64 {
            return Seen::OutOfOrder;
        }
        if self.bits & (1 << behind) != 0 {
            return Seen::Duplicate;
        }
        self.bits |= 1 << behind;
        Seen::OutOfOrder
    }
}

impl Arrivals {
    /// `initial` acts until the first command does.
    pub fn new(timing: CommandTiming, initial: &Command) -> Self {
        Self {
            timing,
            pending: Vec::with_capacity(64),
            in_force: *initial,
            newest: None,
            drive: Drive::held(initial),
            window: SeqWindow::default(),
            late_applied: 0,
            late_discarded: 0,
            duplicates: 0,
            out_of_order: 0,
        }
    }

    pub fn timing(&self) -> CommandTiming {
        self.timing
    }

    /// A command (for sample `cmd.answers_seq`) arrived at `arrived`; one whose sequence number
    /// was received before is discarded.
    pub fn arrive(&mut self, arrived: Due, cmd: &Command) -> Seen {
        let seen = self.window.receive(cmd.answers_seq);
        match seen {
            Seen::Duplicate => {
                self.duplicates += 1;
                return seen;
            }
            Seen::OutOfOrder => self.out_of_order += 1,
            Seen::New => {}
        }
        self.queue(arrived, cmd);
        seen
    }

    fn queue(&mut self, arrived: Due, cmd: &Command) {
        let own = cmd.answers_seq;
        let late = arrived.period > own;
        let due = match self.timing {
            CommandTiming::Arrival => arrived,
            CommandTiming::PeriodStart if late => {
                self.late_discarded += 1;
                return;
            }
            CommandTiming::PeriodStart => Due::start_of(own),
            CommandTiming::NextPeriod => {
                let next = Due::start_of(own + 1);
                if arrived > next {
                    arrived
                } else {
                    next
                }
            }
        };
        let at = self.pending.partition_point(|p| p.due <= due);
        self.pending.insert(
            at,
            Pending {
                due,
                late,
                cmd: *cmd,
            },
        );
    }

    /// The drive of period `seq`: what acted at its start, then every command due within it.
    pub fn drive(&mut self, seq: u64) -> &Drive {
        self.drive.reset(&self.in_force);
        let due_now = self.pending.partition_point(|p| p.due.period <= seq);
        for p in self.pending.drain(..due_now) {
            if self.newest.is_some_and(|n| p.cmd.answers_seq <= n) {
                self.late_discarded += u64::from(p.late);
                continue;
            }
            self.newest = Some(p.cmd.answers_seq);
            self.late_applied += u64::from(p.late);
            if p.due.period < seq || p.due.fraction <= 0.0 {
                self.drive.start = p.cmd;
            } else {
                self.drive.switch(p.due.fraction, &p.cmd);
            }
            self.in_force = p.cmd;
        }
        &self.drive
    }

    /// The plant drove period `seq` itself with `cmd` (the backup law, zero voltage): what was
    /// due in it is dropped, and `cmd` acts until the next command does.
    pub fn overridden(&mut self, seq: u64, cmd: &Command) {
        let due_now = self.pending.partition_point(|p| p.due.period <= seq);
        for p in self.pending.drain(..due_now) {
            self.late_discarded += u64::from(p.late);
        }
        self.in_force = *cmd;
    }

    /// The command acting now.
    pub fn in_force(&self) -> &Command {
        &self.in_force
    }
}

/// What became of a sample's reply: in the emulation, or on the plant's side of the link.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Fate {
    /// The controller is stalled: it does not read this sample.
    Stalled,
    /// The controller is still busy with an earlier sample (an overrun): it does not read this
    /// one.
    Busy,
    /// Computed, never sent.
    Dropped,
    /// Sent with values the plant rejects.
    Corrupt,
    /// Held back, to arrive after the next reply (a swapped pair's first).
    Held,
    /// Arrives at this instant, with what comes with it.
    Arrives(Due, Extra),
}

/// What arrives with, or instead of, a reply.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Extra {
    None,
    /// Instead of it, the last reply delivered, again.
    Repeated,
    /// After it, the reply held back.
    Swapped,
    /// After it, a stale command: the sequence before, the voltages negated.
    Inserted,
}

/// What the plant's receiver made of a sample's own reply.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Delivered {
    /// It arrived (as new, or after a later one).
    Reply(Seen),
    /// It did not: a duplicate of an earlier command came in its place.
    Duplicate,
    /// Nothing arrived in its place.
    Nothing,
}

/// The reply faults as a link would commit them — replies held back, swapped, repeated, stale
/// ones inserted, samples missed by a controller still busy — one state for the emulation in
/// simulated time and for the plant's side of the link in real time, so that both do the same.
#[derive(Debug, Clone, Default)]
pub struct ReplyPath {
    /// The controller is busy until this instant (periods since the start).
    busy_until: f64,
    held: Option<Command>,
    last_delivered: Option<Command>,
}

impl ReplyPath {
    /// The fate of sample `seq`'s reply under `m`, the reply arriving `base` periods after its
    /// sample when nothing interferes (the emulated delay; in real time its measured arrival),
    /// `period_s` long periods.
    pub fn fate(&mut self, seq: u64, m: &Misbehaviour, base: f64, period_s: f64) -> Fate {
        let now = seq as f64;
        // A controller busy past the next sample's publication skips this one.
        if self.busy_until >= now + 1.0 {
            return Fate::Busy;
        }
        let read = self.busy_until.max(now) - now;
        let overrun = m.overrun_ns as f64 * 1e-9 / period_s;
        if overrun > 0.0 {
            self.busy_until = now + read + overrun;
        }
        if m.drop {
            return Fate::Dropped;
        }
        if m.corrupt {
            return Fate::Corrupt;
        }
        if m.swap == Swap::First {
            return Fate::Held;
        }
        let delay = m.delay_ns as f64 * 1e-9 / period_s;
        let extra = if m.repeat {
            Extra::Repeated
        } else if m.swap == Swap::Second || self.held.is_some() {
            Extra::Swapped
        } else if m.insert {
            Extra::Inserted
        } else {
            Extra::None
        };
        Fate::Arrives(Due::after(seq, read + base + delay + overrun), extra)
    }

    /// Delivers sample `seq`'s reply `cmd` as `fate` says into `arrivals`.
    pub fn deliver(&mut self, fate: Fate, cmd: &Command, arrivals: &mut Arrivals) -> Delivered {
        match fate {
            Fate::Held => {
                self.held = Some(*cmd);
                Delivered::Nothing
            }
            Fate::Arrives(due, Extra::Repeated) => match self.last_delivered {
                Some(last) => match arrivals.arrive(due, &last) {
                    Seen::Duplicate => Delivered::Duplicate,
                    // Repeating one that never arrived: it is new to the plant.
                    seen => Delivered::Reply(seen),
                },
                None => Delivered::Nothing,
            },
            Fate::Arrives(due, extra) => {
                let seen = arrivals.arrive(due, cmd);
                self.last_delivered = Some(*cmd);
                if let (Extra::Swapped, Some(held)) = (extra, self.held.take()) {
                    arrivals.arrive(due, &held);
                    self.last_delivered = Some(held);
                }
                if extra == Extra::Inserted {
                    arrivals.arrive(due, &cmd.stale());
                }
                Delivered::Reply(seen)
            }
            Fate::Stalled | Fate::Busy | Fate::Dropped | Fate::Corrupt => Delivered::Nothing,
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum EmulationError {
    #[error("fault '{0}' needs a real controller process: use `maglev-plant run` (real time or lockstep)")]
    NeedsProcess(String),
    #[error(transparent)]
    Parse(#[from] maglev_shared::faults::FaultParseError),
}

/// A controller's timing in simulated time: every reply `delay_s` after its sample, plus what
/// the fault schedule does to it.
#[derive(Debug, Clone)]
pub struct Emulation {
    delay_s: f64,
    period_s: f64,
    faults: ControllerFaults,
    /// The current stall ends before this sample.
    stalled_until: u64,
    replies: ReplyPath,
}

impl Emulation {
    /// The timing of `faults` (kill and restart are refused when `processes` is false, and left
    /// to the supervisor when it is true). Directive ids are the faults' indices, as in a real
    /// run, so the seeded draws are the same.
    pub fn new(
        delay_s: f64,
        period_s: f64,
        faults: &[Fault],
        seed: u64,
        processes: bool,
    ) -> Result<Self, EmulationError> {
        let mut directives: Vec<FaultDirective> = Vec::new();
        for (i, f) in faults.iter().enumerate() {
            match f.directive(i as u32, period_s, seed) {
                Some(d) => directives.push(d),
                None if processes => {}
                None => return Err(EmulationError::NeedsProcess(f.to_string())),
            }
        }
        Ok(Self {
            delay_s,
            period_s,
            faults: ControllerFaults::new(&directives),
            stalled_until: 0,
            replies: ReplyPath::default(),
        })
    }

    /// The fate of sample `seq` (call once per sample, in order).
    pub fn fate(&mut self, seq: u64) -> Fate {
        if seq < self.stalled_until {
            return Fate::Stalled;
        }
        let m = self.faults.for_sample(seq);
        if m.stall_ns > 0 {
            // The samples taken within the stall, [t, t + stall): none is read.
            let periods = m.stall_ns as f64 * 1e-9 / self.period_s;
            self.stalled_until = seq + (periods - 1e-9).ceil().max(1.0) as u64;
            return Fate::Stalled;
        }
        self.replies
            .fate(seq, &m, self.delay_s / self.period_s, self.period_s)
    }

    /// Delivers sample `seq`'s reply `cmd` as its fate says into `arrivals`.
    pub fn deliver(&mut self, fate: Fate, cmd: &Command, arrivals: &mut Arrivals) -> Delivered {
        self.replies.deliver(fate, cmd, arrivals)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cmd(seq: u64, v: f64) -> Command {
        let mut c = Command {
            answers_seq: seq,
            magnets: 1,
            ..Command::default()
        };
        c.voltage_v[0] = v;
        c
    }

    fn volts(d: &Drive) -> Vec<(f64, f64, f64)> {
        d.segments()
            .map(|(a, b, c)| (a, b, c.voltage_v[0]))
            .collect()
    }

    #[test]
    fn a_held_command_is_one_segment_over_the_whole_period() {
        let d = Drive::held(&cmd(0, 5.0));
        assert_eq!(volts(&d), vec![(0.0, 1.0, 5.0)]);
    }

    #[test]
    fn arrival_switches_within_the_period_and_late_replies_act_unless_superseded() {
        let mut a = Arrivals::new(CommandTiming::Arrival, &cmd(0, 1.0));
        a.arrive(Due::after(0, 0.25), &cmd(0, 2.0));
        assert_eq!(volts(a.drive(0)), vec![(0.0, 0.25, 1.0), (0.25, 1.0, 2.0)]);
        // Nothing for sample 1 in period 1: the last command holds.
        assert_eq!(volts(a.drive(1)), vec![(0.0, 1.0, 2.0)]);
        // Sample 1's reply arrives in period 2 (late) and acts at its arrival.
        a.arrive(Due::after(2, 0.5), &cmd(1, 3.0));
        assert_eq!(volts(a.drive(2)), vec![(0.0, 0.5, 2.0), (0.5, 1.0, 3.0)]);
        assert_eq!((a.late_applied, a.late_discarded), (1, 0));
        // Under jitter sample 4's reply overtakes sample 3's: the older one never acts.
        a.arrive(Due::after(4, 0.1), &cmd(4, 5.0));
        a.arrive(Due::after(4, 0.6), &cmd(3, 4.0));
        assert_eq!(volts(a.drive(4)), vec![(0.0, 0.1, 3.0), (0.1, 1.0, 5.0)]);
        assert_eq!((a.late_applied, a.late_discarded), (1, 1));
    }

    #[test]
    fn period_start_discards_late_replies_and_next_period_delays_by_one() {
        let mut a = Arrivals::new(CommandTiming::PeriodStart, &cmd(0, 1.0));
        a.arrive(Due::after(0, 0.7), &cmd(0, 2.0));
        assert_eq!(volts(a.drive(0)), vec![(0.0, 1.0, 2.0)]);
        a.arrive(Due::after(2, 0.1), &cmd(1, 3.0));
        assert_eq!(volts(a.drive(2)), vec![(0.0, 1.0, 2.0)]);
        assert_eq!(a.late_discarded, 1);

        let mut a = Arrivals::new(CommandTiming::NextPeriod, &cmd(0, 1.0));
        a.arrive(Due::after(0, 0.3), &cmd(0, 2.0));
        assert_eq!(volts(a.drive(0)), vec![(0.0, 1.0, 1.0)]);
        assert_eq!(volts(a.drive(1)), vec![(0.0, 1.0, 2.0)]);
        // Later than the next period's start: at its arrival.
        a.arrive(Due::after(2, 1.5), &cmd(1, 3.0));
        assert_eq!(volts(a.drive(3)), vec![(0.0, 0.5, 2.0), (0.5, 1.0, 3.0)]);
    }

    #[test]
    fn the_emulation_delays_drops_and_stalls_by_sample() {
        let faults: Vec<Fault> = ["drop@0.010-0.011:1", "stall@0.02:3ms"]
            .iter()
            .map(|f| f.parse().unwrap())
            .collect();
        let mut e = Emulation::new(1.5e-3, 1e-3, &faults, 1, false).unwrap();
        assert_eq!(e.fate(0), Fate::Arrives(Due::after(1, 0.5), Extra::None));
        assert_eq!(e.fate(10), Fate::Dropped);
        assert_eq!(e.fate(20), Fate::Stalled);
        assert_eq!(e.fate(22), Fate::Stalled);
        assert!(matches!(e.fate(23), Fate::Arrives(..)));
        let kill = ["kill@1".parse().unwrap()];
        let err = Emulation::new(0.0, 1e-3, &kill, 1, false).unwrap_err();
        assert!(err.to_string().contains("real controller process"), "{err}");
    }

    #[test]
    fn the_window_knows_duplicates_and_late_comers() {
        let mut w = SeqWindow::default();
        assert_eq!(w.receive(5), Seen::New);
        assert_eq!(w.receive(7), Seen::New);
        assert_eq!(w.receive(6), Seen::OutOfOrder);
        assert_eq!(w.receive(6), Seen::Duplicate);
        assert_eq!(w.receive(7), Seen::Duplicate);
        assert_eq!(w.receive(5), Seen::Duplicate);
        assert_eq!(w.receive(200), Seen::New);
        assert_eq!(w.receive(7), Seen::OutOfOrder, "too far behind to know");
    }

    #[test]
    fn the_reply_path_repeats_swaps_inserts_and_skips_while_busy() {
        let m = |f: &dyn Fn(&mut Misbehaviour)| {
            let mut m = Misbehaviour::default();
            f(&mut m);
            m
        };
        let mut a = Arrivals::new(CommandTiming::Arrival, &cmd(0, -1.0));
        let mut p = ReplyPath::default();
        let go = |p: &mut ReplyPath, a: &mut Arrivals, seq: u64, mb: Misbehaviour| {
            let fate = p.fate(seq, &mb, 0.25, 1e-3);
            (fate, p.deliver(fate, &cmd(seq, seq as f64), a))
        };
        let plain = Misbehaviour::default();
        assert_eq!(go(&mut p, &mut a, 0, plain).1, Delivered::Reply(Seen::New));
        assert_eq!(volts(a.drive(0)), vec![(0.0, 0.25, -1.0), (0.25, 1.0, 0.0)]);
        // A repetition delivers sample 0's reply again: a duplicate, and nothing new acts.
        let (_, d) = go(&mut p, &mut a, 1, m(&|m| m.repeat = true));
        assert_eq!((d, a.duplicates), (Delivered::Duplicate, 1));
        assert_eq!(volts(a.drive(1)), vec![(0.0, 1.0, 0.0)]);
        // A swapped pair: 2 held, then 3 and 2 after it; 2 never acts over 3.
        let (f, _) = go(&mut p, &mut a, 2, m(&|m| m.swap = Swap::First));
        assert_eq!(f, Fate::Held);
        assert_eq!(volts(a.drive(2)), vec![(0.0, 1.0, 0.0)]);
        go(&mut p, &mut a, 3, m(&|m| m.swap = Swap::Second));
        assert_eq!(a.out_of_order, 1);
        assert_eq!(volts(a.drive(3)), vec![(0.0, 0.25, 0.0), (0.25, 1.0, 3.0)]);
        // An insertion: sample 4's reply, then a stale negated command that never acts.
        go(&mut p, &mut a, 4, m(&|m| m.insert = true));
        assert_eq!(volts(a.drive(4)), vec![(0.0, 0.25, 3.0), (0.25, 1.0, 4.0)]);
        assert_eq!(a.duplicates, 2, "the stale one carries 3, received before");
        // An overrun of 1.5 periods: 5 answered 1.5 periods later than it would be; the
        // controller is busy until 6.5, so it reads 6 half a period late.
        let (f, _) = go(&mut p, &mut a, 5, m(&|m| m.overrun_ns = 1_500_000));
        assert_eq!(f, Fate::Arrives(Due::after(5, 1.75), Extra::None));
        let (f, _) = go(&mut p, &mut a, 6, plain);
        assert_eq!(f, Fate::Arrives(Due::after(6, 0.75), Extra::None));
        // An overrun of 2.5 periods from 8: busy until 10.5, so 9 is skipped and 10 read late.
        go(&mut p, &mut a, 8, m(&|m| m.overrun_ns = 2_500_000));
        assert_eq!(go(&mut p, &mut a, 9, plain).0, Fate::Busy);
        assert_eq!(
            go(&mut p, &mut a, 10, plain).0,
            Fate::Arrives(Due::after(10, 0.75), Extra::None)
        );
    }
}
