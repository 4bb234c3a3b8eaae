//! The fault schedule of a run and its timeline: what was injected when, what the loop saw, when
//! it recovered, and what the car went through meanwhile.

use maglev_shared::faults::{Fault, FaultDirective};
use maglev_shared::report::{Detected, FaultRecord};

/// What the loop tells the plan about a period.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Event {
    /// No valid command by the deadline.
    Miss,
    /// A command for an earlier period arrived.
    LateReply,
    /// An invalid command arrived.
    Rejected,
    /// The controller's process is gone.
    Lost,
    /// `lost_after` consecutive misses from a living controller.
    Stalled,
    /// A valid command was applied on time.
    Applied,
    /// A restarted controller's process exited before it attached (e.g. no port was free).
    RestartFailed,
    /// A command with a sequence number received before arrived (discarded).
    Duplicate,
    /// A command arrived after one with a later sequence number.
    OutOfOrder,
}

/// Point faults carried out by the plant's supervisor.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Action {
    Kill,
    Restart,
}

#[derive(Debug, Clone)]
struct Entry {
    fault: Fault,
    start_seq: u64,
    /// First period after the fault's window (start + 1 for point faults).
    end_seq: u64,
    injected_ns: Option<u64>,
    detected_seq: Option<u64>,
    recovered_seq: Option<u64>,
    /// The plant carried it out at least once (a reply held back, dropped or altered; a signal).
    acted: bool,
    record: FaultRecord,
}

/// Who carries out the faults that act on the replies (stall, delay, jitter, drop, corrupt).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FaultSide {
    /// The plant, on its side of the link: any controller, knowing nothing of faults.
    Plant,
    /// The controller, told by fault directives (the built-in one does; a cooperative mode).
    Controller,
    /// In simulated time, by the plant's emulation of the controller's timing (lockstep).
    Emulated,
}

impl FaultSide {
    pub fn name(self) -> &'static str {
        match self {
            Self::Plant => "plant",
            Self::Controller => "controller",
            Self::Emulated => "emulated",
        }
    }
}

/// Faults that act on replies one at a time: carried out by the plant, it knows each.
fn acts_on_replies(f: &Fault) -> bool {
    matches!(
        f,
        Fault::Delay { .. }
            | Fault::Jitter { .. }
            | Fault::Drop { .. }
            | Fault::Corrupt { .. }
            | Fault::Repeat { .. }
            | Fault::Reorder { .. }
            | Fault::Insert { .. }
            | Fault::Overrun { .. }
    )
}

/// Seconds of car statistics kept after recovery.
const AFTERMATH_S: f64 = 1.0;

#[derive(Debug, Clone)]
pub struct FaultPlan {
    entries: Vec<Entry>,
    period_s: f64,
    side: FaultSide,
    /// Trouble with no injected fault to blame (e.g. the machine stalled the loop).
    spontaneous: Option<Entry>,
}

/// Whether a fault of this kind produces this event.
fn explains(fault: &Fault, event: Event) -> bool {
    matches!(
        (fault, event),
        (
            Fault::Delay { .. } | Fault::Jitter { .. },
            Event::LateReply | Event::Miss
        ) | (Fault::Drop { .. }, Event::Miss)
            | (
                Fault::Stall { .. },
                Event::Miss | Event::LateReply | Event::Stalled
            )
            | (
                Fault::Kill { .. },
                Event::Miss | Event::Lost | Event::Stalled
            )
            | (Fault::Corrupt { .. }, Event::Rejected)
            | (Fault::Restart { .. }, Event::Applied | Event::RestartFailed)
            | (Fault::Repeat { .. }, Event::Duplicate | Event::Miss)
            | (Fault::Insert { .. }, Event::Duplicate)
            | (
                Fault::Reorder { .. },
                Event::OutOfOrder | Event::Miss | Event::LateReply
            )
            | (Fault::Overrun { .. }, Event::Miss | Event::LateReply)
    )
}

impl FaultPlan {
    pub fn new(faults: &[Fault], period_s: f64, side: FaultSide) -> Self {
        let seq = |t: f64| (t / period_s).round() as u64;
        let entries = faults
            .iter()
            .map(|f| {
                let start_seq = seq(f.start_s());
                let end_seq = match *f {
                    Fault::Delay { to_s, .. }
                    | Fault::Jitter { to_s, .. }
                    | Fault::Drop { to_s, .. }
                    | Fault::Corrupt { to_s, .. }
                    | Fault::Repeat { to_s, .. }
                    | Fault::Reorder { to_s, .. }
                    | Fault::Insert { to_s, .. }
                    | Fault::Overrun { to_s, .. } => seq(to_s),
                    Fault::Stall { at_s, duration_ns } => seq(at_s + duration_ns as f64 * 1e-9),
                    Fault::Kill { .. } | Fault::Restart { .. } => start_seq + 1,
                };
                Entry {
                    fault: f.clone(),
                    start_seq,
                    end_seq: end_seq.max(start_seq + 1),
                    injected_ns: None,
                    detected_seq: None,
                    recovered_seq: None,
                    acted: false,
                    record: new_record(Some(f.to_string())),
                }
            })
            .collect();
        Self {
            entries,
            period_s,
            side,
            spontaneous: None,
        }
    }

    /// Whether entry `e`'s events are the plant's own record of what it did, not the loop's.
    fn plant_carried(&self, e: &Entry) -> bool {
        self.side == FaultSide::Plant && acts_on_replies(&e.fault)
    }

    /// The plant carried out, on the reply to sample `seq`, the faults in `mask` (bit = index):
    /// each is credited exactly that, and detected at its first.
    pub fn acted(&mut self, mask: u64, seq: u64, t_s: f64, now_ns: u64) {
        for (i, e) in self.entries.iter_mut().enumerate() {
            if i >= 64 || mask & (1 << i) == 0 {
                continue;
            }
            e.acted = true;
            if !(self.side == FaultSide::Plant && acts_on_replies(&e.fault)) {
                // A stall: stopping the process is the act; the loop sees its effect.
                continue;
            }
            e.record.events += 1;
            if e.detected_seq.is_none() {
                let kind = match e.fault {
                    Fault::Drop { .. } => Detected::DroppedReplies,
                    Fault::Corrupt { .. } => Detected::RejectedCommands,
                    Fault::Repeat { .. } | Fault::Insert { .. } => Detected::DuplicateCommands,
                    Fault::Reorder { .. } => Detected::OutOfOrderReplies,
                    Fault::Overrun { .. } => Detected::DeadlineMisses,
                    _ => Detected::LateReplies,
                };
                detect(e, kind, seq, t_s, now_ns);
            }
        }
    }

    /// The plant carried out entry `i` (a signal sent to the controller's process).
    pub fn mark_acted(&mut self, i: usize) {
        self.entries[i].acted = true;
    }

    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// Directives for the faults the controller carries out itself.
    pub fn directives(&self, seed: u64) -> Vec<FaultDirective> {
        self.entries
            .iter()
            .enumerate()
            .filter_map(|(i, e)| e.fault.directive(i as u32, self.period_s, seed))
            .collect()
    }

    /// The supervisor's actions due at period `seq`.
    pub fn actions_at(&self, seq: u64) -> impl Iterator<Item = (usize, Action)> + '_ {
        self.entries.iter().enumerate().filter_map(move |(i, e)| {
            (e.start_seq == seq)
                .then_some(match e.fault {
                    Fault::Kill { .. } => Some((i, Action::Kill)),
                    Fault::Restart { .. } => Some((i, Action::Restart)),
                    _ => None,
                })
                .flatten()
        })
    }

    /// Marks the faults starting at `seq` as injected at wall time `now_ns`.
    pub fn mark_injections(&mut self, seq: u64, now_ns: u64) {
        for e in self.entries.iter_mut().filter(|e| e.start_seq == seq) {
            e.injected_ns.get_or_insert(now_ns);
        }
    }

    /// Sets the injection time of entry `i` (a restart counts from the new process's start).
    pub fn set_injected_ns(&mut self, i: usize, now_ns: u64) {
        self.entries[i].injected_ns = Some(now_ns);
    }

    /// The entry an event at `seq` belongs to: among the faults whose window (plus its aftermath
    /// until recovery) covers it, one whose kind explains the event (a late reply is a delay's
    /// doing even inside a drop window), then the latest-starting.
    fn culprit(&mut self, seq: u64, event: Event) -> Option<&mut Entry> {
        let rank = |e: &Entry| (explains(&e.fault, event), e.start_seq);
        let mut best: Option<usize> = None;
        for (i, e) in self.entries.iter().enumerate() {
            if seq < e.start_seq {
                continue;
            }
            // Within a fault's window everything that goes wrong is its doing; a restart
            // only waits for its controller's first command.
            let relevant = !matches!(e.fault, Fault::Restart { .. })
                || matches!(event, Event::Applied | Event::RestartFailed);
            // A restart stays open until its new controller's first command; other faults for
            // their window, and after it until they recover.
            let open = e.recovered_seq.is_none()
                && (seq < e.end_seq
                    || e.detected_seq.is_some()
                    || matches!(e.fault, Fault::Restart { .. })
                    || Self::dying(e));
            if relevant && open && best.is_none_or(|b| rank(&self.entries[b]) <= rank(e)) {
                best = Some(i);
            }
        }
        best.map(|i| &mut self.entries[i])
    }

    /// A kill that was carried out and whose loss the plant has not seen yet: a process takes a
    /// moment to die (on a loaded machine past the period of its SIGKILL, measured once: one
    /// period), and until it is seen gone what goes wrong is the kill's doing.
    fn dying(e: &Entry) -> bool {
        matches!(e.fault, Fault::Kill { .. }) && e.acted && e.detected_seq.is_none()
    }

    /// Whether entry `e` is active at `seq`: within its window, or after it detected and not
    /// yet recovered (a killed controller stays a fault until a restart answers).
    fn open_at(e: &Entry, seq: u64) -> bool {
        seq >= e.start_seq
            && e.recovered_seq.is_none_or(|r| seq < r)
            && (seq < e.end_seq
                || e.detected_seq.is_some()
                || Self::dying(e)
                || matches!(e.fault, Fault::Restart { .. }) && e.injected_ns.is_some())
    }

    /// The faults active at `seq`: a bit per kind (`Telemetry::faults_active`) and a bit per
    /// schedule entry (the first 64).
    pub fn active(&self, seq: u64) -> (u32, u64) {
        let (mut kinds, mut entries) = (0, 0);
        for (i, e) in self.entries.iter().enumerate() {
            if Self::open_at(e, seq) {
                kinds |= maglev_shared::telemetry::fault_kind_bit(e.fault.name()).unwrap_or(0);
                if i < 64 {
                    entries |= 1 << i;
                }
            }
        }
        (kinds, entries)
    }

    /// Whether a miss at `seq` is an active fault's doing: one whose kind explains a miss and
    /// that the controller carries out, or that stops or kills the controller. (A reply fault
    /// the plant carries out itself is known reply by reply, not from its window.)
    pub fn blames_miss(&self, seq: u64) -> bool {
        self.entries.iter().any(|e| {
            Self::open_at(e, seq) && explains(&e.fault, Event::Miss) && !self.plant_carried(e)
        })
    }

    /// Records an event of period `seq` (simulated time `t_s`, wall clock `now_ns`).
    pub fn event(&mut self, event: Event, seq: u64, t_s: f64, now_ns: u64) {
        let period_s = self.period_s;
        let plant_side = self.side == FaultSide::Plant;
        let mut spontaneous = false;
        let entry = match self.culprit(seq, event) {
            Some(e) => e,
            None => {
                spontaneous = true;
                if event == Event::Applied {
                    if let Some(s) = self.spontaneous.as_mut() {
                        if s.recovered_seq.is_none() {
                            s.recovered_seq = Some(seq);
                            s.record.recovered_at_s = Some(t_s);
                        }
                    }
                    return;
                }
                // Isolated misses of the machine's making are counted in the loop totals;
                // only a lost or stalled controller nobody injected enters the timeline.
                if !matches!(event, Event::Lost | Event::Stalled) {
                    return;
                }
                let s = self.spontaneous.get_or_insert_with(|| Entry {
                    fault: Fault::Kill { at_s: t_s },
                    start_seq: seq,
                    end_seq: seq + 1,
                    injected_ns: None,
                    detected_seq: None,
                    recovered_seq: None,
                    acted: true,
                    record: new_record(None),
                });
                if s.recovered_seq.is_some() {
                    // A new episode: start over.
                    *s = Entry {
                        start_seq: seq,
                        end_seq: seq + 1,
                        detected_seq: None,
                        recovered_seq: None,
                        record: new_record(None),
                        ..s.clone()
                    };
                }
                s
            }
        };
        let kind = match (&entry.fault, event) {
            (_, Event::Lost) => Some(Detected::ControllerLost),
            (_, Event::Stalled) => Some(Detected::ControllerStalled),
            (Fault::Restart { .. }, Event::Applied) => Some(Detected::ControllerRestart),
            (_, Event::RestartFailed) => Some(Detected::RestartFailed),
            (Fault::Delay { .. }, Event::LateReply | Event::Miss) => Some(Detected::LateReplies),
            (Fault::Drop { .. }, Event::Miss) => Some(Detected::DroppedReplies),
            (_, Event::Rejected) => Some(Detected::RejectedCommands),
            (_, Event::Duplicate) => Some(Detected::DuplicateCommands),
            (_, Event::OutOfOrder) => Some(Detected::OutOfOrderReplies),
            (_, Event::Miss | Event::LateReply) => Some(Detected::DeadlineMisses),
            (_, Event::Applied) => None,
        };
        match (event, kind) {
            (Event::Applied, _) => {
                let restart = matches!(entry.fault, Fault::Restart { .. });
                if restart && entry.detected_seq.is_none() {
                    // A restart is "detected" when the new controller's first command is applied.
                    detect(entry, Detected::ControllerRestart, seq, t_s, now_ns);
                    entry.recovered_seq = Some(seq);
                    entry.record.recovered_at_s = Some(t_s);
                } else if entry.detected_seq.is_some()
                    && entry.recovered_seq.is_none()
                    && seq >= entry.end_seq.min(entry.detected_seq.unwrap_or(0) + 1)
                    // A reply fault recovers after its window, but jitter, which can leave
                    // whole stretches untouched, within it.
                    && !(acts_on_replies(&entry.fault)
                        && !matches!(entry.fault, Fault::Jitter { .. })
                        && seq < entry.end_seq)
                {
                    entry.recovered_seq = Some(seq);
                    entry.record.recovered_at_s = Some(t_s);
                }
            }
            // Trouble a fault's kind cannot cause (a machine's miss inside a corrupt window) is
            // not credited to it, nor is anything to a fault the plant carried out itself (it
            // knows what it did: [`Self::acted`]); both are counted in the loop's totals only.
            (_, Some(_))
                if !spontaneous
                    && (!explains(&entry.fault, event)
                        || plant_side && acts_on_replies(&entry.fault)) => {}
            (_, Some(kind)) => {
                entry.record.events += 1;
                // A stall or loss outranks the misses that led to it.
                // (Delayed, dropped or corrupt replies keep their name: that controller is alive
                // and talking, even when too many go wrong in a row.)
                let upgrade = matches!(kind, Detected::ControllerLost | Detected::ControllerStalled)
                        && entry.record.kind != Detected::ControllerLost
                        && matches!(entry.fault, Fault::Stall { .. } | Fault::Kill { .. })
                        // A wrong sequence or a duplicate is what the plant saw of a reorder or
                        // a repetition, not the deadline miss it caused first.
                        || matches!(kind, Detected::DuplicateCommands | Detected::OutOfOrderReplies)
                            && entry.record.kind == Detected::DeadlineMisses;
                if entry.detected_seq.is_none() {
                    detect(entry, kind, seq, t_s, now_ns);
                } else if upgrade {
                    entry.record.kind = kind;
                }
            }
            (_, None) => {}
        }
        let _ = period_s;
    }

    /// Car statistics of period `seq` for every fault it falls in.
    pub fn observe(&mut self, seq: u64, gap_min_m: f64, a_l: f64, contact: bool) {
        let aftermath = (AFTERMATH_S / self.period_s) as u64;
        for e in self.entries.iter_mut().chain(self.spontaneous.as_mut()) {
            let until = e.recovered_seq.map_or(u64::MAX, |r| r + aftermath);
            if seq >= e.start_seq && seq <= until {
                e.record.min_gap_z = e.record.min_gap_z.min(gap_min_m);
                e.record.max_a_l = e.record.max_a_l.max(a_l);
                e.record.contact |= contact;
            }
        }
    }

    /// The timeline, in order of injection.
    pub fn records(&self) -> Vec<FaultRecord> {
        let mut out: Vec<FaultRecord> = self
            .entries
            .iter()
            .map(|e| {
                let mut r = e.record.clone();
                let side = match e.fault {
                    Fault::Kill { .. } | Fault::Restart { .. } => FaultSide::Plant,
                    _ => self.side,
                };
                r.side = Some(side.name().into());
                // The plant knows what it did; of what the controller did it sees the effect.
                r.acted = if self.plant_carried(e) {
                    e.acted
                } else {
                    e.acted || r.events > 0 || e.detected_seq.is_some()
                };
                r.injected_at_s = Some(e.start_seq as f64 * self.period_s);
                if r.min_gap_z.is_infinite() {
                    r.min_gap_z = f64::NAN;
                }
                r
            })
            .collect();
        if let Some(s) = &self.spontaneous {
            out.push(s.record.clone());
        }
        out
    }

    /// (injection time, detection time, recovery time) of each entry, for plots.
    pub fn windows(&self) -> Vec<(String, f64, Option<f64>, Option<f64>)> {
        self.entries
            .iter()
            .map(|e| {
                (
                    e.fault.to_string(),
                    e.start_seq as f64 * self.period_s,
                    e.record.detected_at_s,
                    e.record.recovered_at_s,
                )
            })
            .collect()
    }
}

fn new_record(injected: Option<String>) -> FaultRecord {
    FaultRecord {
        kind: Detected::Undetected,
        injected,
        min_gap_z: f64::INFINITY,
        ..FaultRecord::default()
    }
}

fn detect(e: &mut Entry, kind: Detected, seq: u64, t_s: f64, now_ns: u64) {
    e.detected_seq = Some(seq);
    e.record.kind = kind;
    e.record.detected_at_s = Some(t_s);
    e.record.detection_periods = Some(seq.saturating_sub(e.start_seq));
    e.record.detection_latency_ns = e.injected_ns.map(|i| now_ns.saturating_sub(i));
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plan(specs: &[&str]) -> FaultPlan {
        let faults: Vec<Fault> = specs.iter().map(|s| s.parse().unwrap()).collect();
        FaultPlan::new(&faults, 1e-3, FaultSide::Controller)
    }

    #[test]
    fn a_kill_is_detected_as_lost_and_recovered_by_the_restart() {
        let mut p = plan(&["kill@1", "restart@1.5"]);
        assert_eq!(
            p.actions_at(1000).collect::<Vec<_>>(),
            vec![(0, Action::Kill)]
        );
        p.mark_injections(1000, 10);
        p.event(Event::Miss, 1000, 1.0, 1_000_010);
        p.event(Event::Lost, 1000, 1.0, 1_000_020);
        for s in 1001..1520 {
            p.event(Event::Miss, s, s as f64 * 1e-3, 0);
        }
        p.set_injected_ns(1, 5_000);
        p.event(Event::Applied, 1520, 1.52, 25_000);
        let r = p.records();
        assert_eq!(r[0].kind, Detected::ControllerLost);
        assert_eq!(r[0].detection_periods, Some(0));
        assert_eq!(r[0].detection_latency_ns, Some(1_000_000));
        assert_eq!(r[1].kind, Detected::ControllerRestart);
        assert_eq!(r[1].detection_latency_ns, Some(20_000));
        assert_eq!(r[1].recovered_at_s, Some(1.52));
    }

    #[test]
    fn a_kill_seen_a_period_late_is_still_the_kills() {
        // On a loaded machine the killed process was not yet gone at its period's deadline.
        let mut p = plan(&["kill@1"]);
        p.mark_acted(0);
        p.mark_injections(1000, 10);
        p.event(Event::Miss, 1000, 1.0, 1_000_010);
        p.event(Event::Miss, 1001, 1.001, 2_000_010);
        p.event(Event::Lost, 1001, 1.001, 2_000_020);
        let r = p.records();
        assert_eq!(r.len(), 1, "no trouble nobody injected: {r:?}");
        // Seen by its first miss, named by the loss.
        assert_eq!(r[0].kind, Detected::ControllerLost);
        assert_eq!(r[0].detection_periods, Some(0));
        // One that never acted (no process to kill) claims nothing.
        let mut p = plan(&["kill@1"]);
        p.mark_injections(1000, 10);
        p.event(Event::Lost, 1001, 1.001, 2_000_020);
        let r = p.records();
        assert_eq!((r.len(), r[0].kind), (2, Detected::Undetected));
    }

    #[test]
    fn trouble_a_fault_cannot_cause_is_not_credited_to_it() {
        // A machine's miss inside a corrupt window: not the corruption's doing.
        let mut p = plan(&["corrupt@1-2"]);
        p.event(Event::Miss, 1000, 1.0, 0);
        p.event(Event::Rejected, 1001, 1.001, 0);
        let r = &p.records()[0];
        assert_eq!((r.kind, r.events), (Detected::RejectedCommands, 1));
        assert_eq!(r.detected_at_s, Some(1.001));
    }

    #[test]
    fn window_faults_are_attributed_and_recover_after_their_window() {
        let mut p = plan(&["corrupt@1-2"]);
        p.event(Event::Applied, 999, 0.999, 0);
        p.event(Event::Rejected, 1000, 1.0, 0);
        p.event(Event::Rejected, 1001, 1.001, 0);
        p.event(Event::Applied, 1500, 1.5, 0);
        p.event(Event::Applied, 2000, 2.0, 0);
        let r = &p.records()[0];
        assert_eq!(r.kind, Detected::RejectedCommands);
        assert_eq!(r.events, 2);
        assert_eq!(r.recovered_at_s, Some(2.0));
    }

    #[test]
    fn overlapping_windows_give_each_event_to_the_fault_that_explains_it() {
        // The soak's pair: late replies are the delay's, dropped replies the drop's, and a
        // rejection is neither's doing (counted in the loop's totals only).
        let mut p = plan(&["delay@1-2:50us-800us", "drop@1-2:0.01"]);
        p.event(Event::LateReply, 1100, 1.1, 0);
        p.event(Event::Miss, 1200, 1.2, 0);
        p.event(Event::Rejected, 1300, 1.3, 0);
        let r = p.records();
        assert_eq!((r[0].kind, r[0].events), (Detected::LateReplies, 1));
        assert_eq!((r[1].kind, r[1].events), (Detected::DroppedReplies, 1));
    }

    #[test]
    fn a_loss_nobody_injected_is_reported_but_isolated_misses_are_not() {
        let mut p = plan(&[]);
        p.event(Event::Miss, 10, 0.01, 0);
        p.event(Event::Applied, 11, 0.011, 0);
        assert!(p.records().is_empty());
        p.event(Event::Miss, 20, 0.02, 0);
        p.event(Event::Stalled, 30, 0.03, 0);
        p.event(Event::Applied, 40, 0.04, 0);
        let r = p.records();
        assert_eq!(r.len(), 1);
        assert_eq!(r[0].injected, None);
        assert_eq!(r[0].kind, Detected::ControllerStalled);
        assert_eq!(r[0].recovered_at_s, Some(0.04));
    }
}
