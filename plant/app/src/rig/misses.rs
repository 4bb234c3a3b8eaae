//! Every missed period explained: the loop hands each period's phase stamps (and each late
//! reply's stamps) to a writer thread through a [`super::spool::Spool`]; the thread attributes
//! every missed period to one [`MissCause`] and writes `misses.csv`. Nothing of this runs on
//! the real-time thread but the copy of a dozen words a period.
//!
//! How a miss is attributed (docs/OUTPUTS.md, "misses.csv"):
//! - a miss the plant knows a fault or a lost controller caused is `controller_fault`;
//! - otherwise the period's time up to the reply is split into legs — the plant's wake-up
//!   lateness, the plant's own work (the previous period's work running into this one, and the
//!   bookkeeping before the publish), sample → controller, the controller's compute, command →
//!   plant — and the cause is the leg that exceeded its typical value (its median over the
//!   periods answered in time so far) by the most;
//! - a sample published after the deadline is the plant's doing, whatever the controller did;
//! - a sample never answered is `no_reply` unless the plant's own legs spent most of the
//!   budget; a reply whose stamps cannot be trusted leaves the controller's legs unknown, and
//!   a miss only they could explain is `unknown`.

use super::spool::{Drain, Record};
use hdrhistogram::Histogram;
use maglev_shared::telemetry::{MissCause, PeriodPhases, FLAG_MISSED};
use std::collections::VecDeque;
use std::io::{self, Write};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;

/// What the loop hands the writer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PhaseRecord {
    /// A period, at its end.
    Period {
        seq: u64,
        t_s: f64,
        phases: PeriodPhases,
        flags: u32,
        /// The plant knows an injected fault, or a lost controller, caused a miss here.
        faulted: bool,
    },
    /// A reply to an earlier period, seen late.
    LateReply {
        answers_seq: u64,
        ctrl_received_ns: u64,
        ctrl_sent_ns: u64,
        seen_ns: u64,
    },
}

/// Words per record.
pub const WORDS: usize = 13;

impl Record for PhaseRecord {
    type Word = u64;
    fn words(&self, out: &mut Vec<u64>) {
        match *self {
            Self::Period {
                seq,
                t_s,
                phases: p,
                flags,
                faulted,
            } => out.extend_from_slice(&[
                0,
                seq,
                p.scheduled_ns,
                p.wait_ns,
                p.woke_ns,
                p.sample_sent_ns,
                p.ctrl_received_ns,
                p.ctrl_sent_ns,
                p.command_seen_ns,
                p.step_start_ns,
                p.step_done_ns,
                u64::from(flags) | u64::from(faulted) << 32,
                t_s.to_bits(),
            ]),
            Self::LateReply {
                answers_seq,
                ctrl_received_ns,
                ctrl_sent_ns,
                seen_ns,
            } => out.extend_from_slice(&[
                1,
                answers_seq,
                0,
                0,
                0,
                0,
                ctrl_received_ns,
                ctrl_sent_ns,
                seen_ns,
                0,
                0,
                0,
                0,
            ]),
        }
    }
}

impl PhaseRecord {
    fn from_words(w: &[u64]) -> Self {
        if w[0] == 1 {
            return Self::LateReply {
                answers_seq: w[1],
                ctrl_received_ns: w[6],
                ctrl_sent_ns: w[7],
                seen_ns: w[8],
            };
        }
        Self::Period {
            seq: w[1],
            t_s: f64::from_bits(w[12]),
            phases: PeriodPhases {
                scheduled_ns: w[2],
                wait_ns: w[3],
                woke_ns: w[4],
                sample_sent_ns: w[5],
                ctrl_received_ns: w[6],
                ctrl_sent_ns: w[7],
                command_seen_ns: w[8],
                step_start_ns: w[9],
                step_done_ns: w[10],
            },
            flags: w[11] as u32,
            faulted: w[11] >> 32 != 0,
        }
    }
}

/// Misses so far by cause, shared with the status line.
pub type CauseCounts = Arc<[AtomicU64; MissCause::ALL.len()]>;

pub fn cause_counts() -> CauseCounts {
    Arc::new(std::array::from_fn(|_| AtomicU64::new(0)))
}

/// The legs the attribution weighs, in ns (`None`: unknown).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct MissLegs {
    /// Wake-up lateness beyond the plant's own overrun.
    pub woke_late: Option<u64>,
    /// The plant's own work past this period's start (it began to wait only after it), plus
    /// its work between waking and the publish.
    pub overran: Option<u64>,
    pub to_controller: Option<u64>,
    pub compute: Option<u64>,
    pub to_plant: Option<u64>,
    /// Sample published → reply seen (the controller's side as a whole).
    pub controller_side: Option<u64>,
}

/// The five legs whose medians the attribution compares against.
const LEGS: usize = 5;

/// One missed period and what is known of it.
#[derive(Debug, Clone, Copy)]
struct Miss {
    seq: u64,
    t_s: f64,
    phases: PeriodPhases,
    reply: Reply,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Reply {
    /// Not (yet) seen.
    Never,
    /// Seen late, with the controller's stamps.
    Late,
    /// A fault the plant knows of.
    Fault,
}

impl Miss {
    fn legs(&self) -> MissLegs {
        let p = &self.phases;
        let scheduled = p.scheduled_ns;
        // Lockstep keeps no schedule: no wake-up, no overrun.
        if p.woke_ns == 0 {
            return self.controller_legs(MissLegs::default());
        }
        let busy_until = p.wait_ns.max(scheduled);
        let l = MissLegs {
            woke_late: Some(p.woke_ns.saturating_sub(busy_until)),
            overran: Some(
                p.wait_ns.saturating_sub(scheduled) + p.sample_sent_ns.saturating_sub(p.woke_ns),
            ),
            ..MissLegs::default()
        };
        self.controller_legs(l)
    }

    fn controller_legs(&self, mut l: MissLegs) -> MissLegs {
        if self.reply != Reply::Late {
            return l;
        }
        let legs = self.phases.legs();
        let known = |ns: u64| (ns != maglev_shared::telemetry::UNKNOWN_NS).then_some(ns);
        l.to_controller = known(legs.plant_to_controller_ns);
        l.compute = known(legs.compute_ns);
        l.to_plant = known(legs.controller_to_plant_ns);
        l.controller_side = known(legs.round_trip_ns);
        l
    }
}

/// The cause of a miss from its legs, each weighed against its typical value (`typical`, in the
/// order woke, overran, to-controller, compute, to-plant), the reply deadline from the period's
/// start, and whether a reply came at all.
pub fn attribute(
    legs: &MissLegs,
    typical: &[u64; LEGS],
    deadline_ns: u64,
    replied: bool,
) -> MissCause {
    let excess = |v: Option<u64>, t: u64| v.map(|v| v as i128 - t as i128);
    let plant = [
        (MissCause::PlantWokeLate, excess(legs.woke_late, typical[0])),
        (MissCause::PlantOverran, excess(legs.overran, typical[1])),
    ];
    let plant_spent = legs.woke_late.unwrap_or(0) + legs.overran.unwrap_or(0);
    // Where the plant's own share of the budget went (in absolute terms: when the plant cannot
    // keep its schedule at all, its overrun is its typical value).
    let plant_cause = if legs.woke_late.unwrap_or(0) > legs.overran.unwrap_or(0) {
        MissCause::PlantWokeLate
    } else {
        MissCause::PlantOverran
    };
    // The sample went out after the deadline: nothing the controller did could have saved it.
    if plant_spent >= deadline_ns {
        return plant_cause;
    }
    if !replied {
        // Never answered: the plant is to blame only if it spent most of the budget itself.
        return if 2 * plant_spent >= deadline_ns {
            plant_cause
        } else {
            MissCause::NoReply
        };
    }
    let controller = [
        (
            MissCause::SampleLate,
            excess(legs.to_controller, typical[2]),
        ),
        (
            MissCause::ControllerCompute,
            excess(legs.compute, typical[3]),
        ),
        (MissCause::CommandLate, excess(legs.to_plant, typical[4])),
    ];
    let stamps_known = controller.iter().all(|(_, e)| e.is_some());
    let mut candidates: Vec<(MissCause, i128)> = plant
        .iter()
        .filter_map(|&(c, e)| e.map(|e| (c, e)))
        .collect();
    if stamps_known {
        candidates.extend(controller.iter().filter_map(|&(c, e)| e.map(|e| (c, e))));
    } else if let Some(side) = legs.controller_side {
        // The controller's side as a whole, blamed on no leg of it.
        let t = (typical[2] + typical[3] + typical[4]) as i128;
        candidates.push((MissCause::Unknown, side as i128 - t));
    }
    candidates
        .into_iter()
        .max_by_key(|&(_, e)| e)
        .map_or(MissCause::Unknown, |(c, _)| c)
}

/// A missed period's row of `misses.csv`.
#[derive(Debug, Clone, Copy)]
struct Row {
    seq: u64,
    t_s: f64,
    cause: MissCause,
    legs: MissLegs,
    reply: Reply,
    /// Period start → reply seen (ns), when it was.
    reply_after_ns: Option<u64>,
}

/// Periods a miss waits for its late reply before it is judged unanswered: more than the
/// command channel holds (8) and than any reply delayed by a fault's window is excused for.
const REPLY_WAIT_PERIODS: u64 = 64;
/// Answered periods between two refreshes of the typical legs.
const REFRESH_EVERY: u64 = 512;

/// The writer thread's end: attributes misses, keeps their rows, writes `misses.csv` at the end.
pub struct MissLog<W: Write + Send + 'static> {
    out: W,
    deadline_ns: u64,
    pending: VecDeque<Miss>,
    rows: Vec<Row>,
    histograms: [Histogram<u64>; LEGS],
    typical: [u64; LEGS],
    since_refresh: u64,
    counts: CauseCounts,
}

/// What the writer leaves: the counts by cause and the output.
#[derive(Debug)]
pub struct MissReport<W> {
    pub by_cause: [u64; MissCause::ALL.len()],
    pub out: W,
}

impl<W: Write + Send + 'static> MissLog<W> {
    pub fn new(out: W, deadline_ns: u64, counts: CauseCounts) -> Self {
        let h = || Histogram::new_with_bounds(1, 10_000_000_000, 2).expect("valid bounds");
        Self {
            out,
            deadline_ns,
            pending: VecDeque::new(),
            rows: Vec::new(),
            histograms: std::array::from_fn(|_| h()),
            typical: [0; LEGS],
            since_refresh: 0,
            counts,
        }
    }

    fn take(&mut self, r: PhaseRecord) {
        match r {
            PhaseRecord::Period {
                seq,
                t_s,
                phases,
                flags,
                faulted,
            } => {
                let miss = Miss {
                    seq,
                    t_s,
                    phases,
                    reply: if faulted { Reply::Fault } else { Reply::Never },
                };
                if flags & FLAG_MISSED == 0 {
                    self.learn(&miss);
                } else if faulted {
                    self.judge(miss);
                } else {
                    self.pending.push_back(miss);
                }
                while self
                    .pending
                    .front()
                    .is_some_and(|m| m.seq + REPLY_WAIT_PERIODS < seq)
                {
                    let m = self.pending.pop_front().expect("a front");
                    self.judge(m);
                }
            }
            PhaseRecord::LateReply {
                answers_seq,
                ctrl_received_ns,
                ctrl_sent_ns,
                seen_ns,
            } => {
                if let Some(i) = self.pending.iter().position(|m| m.seq == answers_seq) {
                    let mut m = self.pending.remove(i).expect("an index");
                    m.phases.ctrl_received_ns = ctrl_received_ns;
                    m.phases.ctrl_sent_ns = ctrl_sent_ns;
                    m.phases.command_seen_ns = seen_ns;
                    m.reply = Reply::Late;
                    self.judge(m);
                }
            }
        }
    }

    /// A period answered in time: its legs teach what is typical.
    fn learn(&mut self, m: &Miss) {
        let answered = Miss {
            reply: Reply::Late,
            ..*m
        };
        let l = answered.legs();
        for (h, v) in self.histograms.iter_mut().zip([
            l.woke_late,
            l.overran,
            l.to_controller,
            l.compute,
            l.to_plant,
        ]) {
            if let Some(v) = v {
                let _ = h.record(v.max(1));
            }
        }
        self.since_refresh += 1;
        if self.since_refresh >= REFRESH_EVERY || self.typical == [0; LEGS] {
            self.since_refresh = 0;
            for (t, h) in self.typical.iter_mut().zip(&self.histograms) {
                *t = if h.is_empty() {
                    0
                } else {
                    h.value_at_quantile(0.5)
                };
            }
        }
    }

    fn judge(&mut self, m: Miss) {
        let legs = m.legs();
        let cause = match m.reply {
            Reply::Fault => MissCause::ControllerFault,
            Reply::Late => attribute(&legs, &self.typical, self.deadline_ns, true),
            Reply::Never => attribute(&legs, &self.typical, self.deadline_ns, false),
        };
        self.counts[cause.index()].fetch_add(1, Ordering::Relaxed);
        let reply_after_ns = (m.reply == Reply::Late)
            .then(|| m.phases.command_seen_ns.checked_sub(m.phases.scheduled_ns))
            .flatten();
        self.rows.push(Row {
            seq: m.seq,
            t_s: m.t_s,
            cause,
            legs,
            reply: m.reply,
            reply_after_ns,
        });
    }

    /// The CSV header (docs/OUTPUTS.md, "misses.csv").
    pub const HEADER: &'static str = "period,t_s,cause,reply,wake_late_us,plant_work_us,plant_to_controller_us,controller_compute_us,controller_to_plant_us,round_trip_us,reply_after_us";

    fn write(&mut self) -> io::Result<()> {
        self.rows.sort_by_key(|r| r.seq);
        writeln!(self.out, "{}", Self::HEADER)?;
        let us = |v: Option<u64>| v.map_or(String::new(), |ns| format!("{:.3}", ns as f64 / 1e3));
        for r in &self.rows {
            let reply = match r.reply {
                Reply::Never => "never",
                Reply::Late => "late",
                Reply::Fault => "fault",
            };
            let l = &r.legs;
            writeln!(
                self.out,
                "{},{},{},{reply},{},{},{},{},{},{},{}",
                r.seq,
                r.t_s,
                r.cause.name(),
                us(l.woke_late),
                us(l.overran),
                us(l.to_controller),
                us(l.compute),
                us(l.to_plant),
                us(l.controller_side),
                us(r.reply_after_ns),
            )?;
        }
        self.out.flush()
    }
}

impl<W: Write + Send + 'static> Drain for MissLog<W> {
    type Record = PhaseRecord;
    type Output = MissReport<W>;

    fn drain(&mut self, words: &[u64]) -> io::Result<()> {
        for w in words.chunks_exact(WORDS) {
            self.take(PhaseRecord::from_words(w));
        }
        Ok(())
    }

    fn finish(mut self) -> io::Result<MissReport<W>> {
        while let Some(m) = self.pending.pop_front() {
            self.judge(m);
        }
        self.write()?;
        let mut by_cause = [0; MissCause::ALL.len()];
        for r in &self.rows {
            by_cause[r.cause.index()] += 1;
        }
        Ok(MissReport {
            by_cause,
            out: self.out,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use maglev_shared::telemetry::FLAG_MISSED;

    const US: u64 = 1_000;
    const DEADLINE: u64 = 500 * US;

    /// A period at `start` answered (or not) with legs of the given µs.
    fn period(seq: u64, wake: u64, pre: u64, to_c: u64, compute: u64, to_p: u64) -> PeriodPhases {
        let s = 1_000_000 * (seq + 1);
        let woke = s + wake * US;
        let wait = s - 500 * US;
        let sent = woke + pre * US;
        let r = sent + to_c * US;
        let c = r + compute * US;
        let a = c + to_p * US;
        PeriodPhases {
            scheduled_ns: s,
            wait_ns: wait,
            woke_ns: woke,
            sample_sent_ns: sent,
            ctrl_received_ns: r,
            ctrl_sent_ns: c,
            command_seen_ns: a,
            step_start_ns: a + US,
            step_done_ns: a + 5 * US,
        }
    }

    fn missed(p: PeriodPhases) -> PeriodPhases {
        PeriodPhases {
            ctrl_received_ns: 0,
            ctrl_sent_ns: 0,
            command_seen_ns: 0,
            ..p
        }
    }

    /// Runs the log over `records`, returns the causes in period order.
    fn causes(records: &[PhaseRecord]) -> (Vec<MissCause>, String) {
        let mut log = MissLog::new(Vec::new(), DEADLINE, cause_counts());
        let mut words = Vec::new();
        for r in records {
            r.words(&mut words);
        }
        log.drain(&words).unwrap();
        let report = log.finish().unwrap();
        let text = String::from_utf8(report.out).unwrap();
        let causes = text
            .lines()
            .skip(1)
            .map(|l| {
                let name = l.split(',').nth(2).unwrap();
                *MissCause::ALL.iter().find(|c| c.name() == name).unwrap()
            })
            .collect();
        (causes, text)
    }

    fn rec(seq: u64, phases: PeriodPhases, missed: bool, faulted: bool) -> PhaseRecord {
        PhaseRecord::Period {
            seq,
            t_s: seq as f64 * 1e-3,
            phases,
            flags: if missed { FLAG_MISSED } else { 0 },
            faulted,
        }
    }

    /// Ten ordinary periods: wake 20 µs, publish 5, legs 10/30/10 µs.
    fn ordinary() -> Vec<PhaseRecord> {
        (0..10)
            .map(|s| rec(s, period(s, 20, 5, 10, 30, 10), false, false))
            .collect()
    }

    fn late_reply(seq: u64, p: PeriodPhases) -> PhaseRecord {
        PhaseRecord::LateReply {
            answers_seq: seq,
            ctrl_received_ns: p.ctrl_received_ns,
            ctrl_sent_ns: p.ctrl_sent_ns,
            seen_ns: p.command_seen_ns,
        }
    }

    #[test]
    fn records_survive_their_words() {
        let r = rec(7, period(7, 1, 2, 3, 4, 5), true, true);
        let mut w = Vec::new();
        r.words(&mut w);
        assert_eq!(w.len(), WORDS);
        assert_eq!(PhaseRecord::from_words(&w), r);
        let l = late_reply(3, period(3, 1, 2, 3, 4, 5));
        w.clear();
        l.words(&mut w);
        assert_eq!(PhaseRecord::from_words(&w), l);
    }

    #[test]
    fn each_leg_that_ran_long_is_blamed() {
        // (wake, pre, to controller, compute, to plant) in µs, and the cause expected.
        let cases = [
            ((600, 5, 10, 30, 10), MissCause::PlantWokeLate),
            ((420, 5, 10, 60, 10), MissCause::PlantWokeLate),
            ((20, 5, 400, 30, 10), MissCause::SampleLate),
            ((20, 5, 10, 700, 10), MissCause::ControllerCompute),
            ((20, 5, 10, 30, 600), MissCause::CommandLate),
            ((20, 480, 10, 30, 10), MissCause::PlantOverran),
        ];
        for ((w, pre, c, k, p), expected) in cases {
            let mut records = ordinary();
            let late = period(10, w, pre, c, k, p);
            records.push(rec(10, missed(late), true, false));
            records.push(late_reply(10, late));
            let (found, _) = causes(&records);
            assert_eq!(found, vec![expected], "{:?}", (w, pre, c, k, p));
        }
    }

    #[test]
    fn the_previous_periods_work_running_into_this_one_is_the_plants_overrun() {
        let mut records = ordinary();
        // Period 9's work ends 700 µs into period 10; the plant wakes at once after it.
        let mut p10 = period(10, 702, 5, 10, 30, 10);
        p10.wait_ns = p10.scheduled_ns + 700 * US;
        records.push(rec(10, missed(p10), true, false));
        let (found, text) = causes(&records);
        assert_eq!(found, vec![MissCause::PlantOverran], "{text}");
    }

    #[test]
    fn faults_unanswered_samples_and_untrusted_stamps_have_their_own_causes() {
        let mut records = ordinary();
        records.push(rec(10, missed(period(10, 20, 5, 10, 30, 10)), true, true));
        records.push(rec(11, missed(period(11, 20, 5, 10, 30, 10)), true, false));
        let mut lying = period(12, 20, 5, 10, 30, 600);
        records.push(rec(12, missed(lying), true, false));
        // Stamps in the future of the plant's reading of the command.
        lying.ctrl_received_ns = lying.command_seen_ns + 5;
        lying.ctrl_sent_ns = lying.command_seen_ns + 9;
        records.push(late_reply(12, lying));
        let (found, text) = causes(&records);
        assert_eq!(
            found,
            vec![
                MissCause::ControllerFault,
                MissCause::NoReply,
                MissCause::Unknown
            ],
            "{text}"
        );
        let row12 = text.lines().find(|l| l.starts_with("12,")).unwrap();
        assert!(row12.contains(",late,20.000,5.000,,,,"), "{row12}");
    }

    #[test]
    fn every_miss_is_counted_once_whatever_happens_to_its_reply() {
        let mut records = ordinary();
        for s in 10..200 {
            let p = period(s, 20, 5, 10, 30, 10);
            let miss = s % 3 == 0;
            records.push(rec(s, if miss { missed(p) } else { p }, miss, s % 9 == 0));
            if miss && s % 2 == 0 {
                records.push(late_reply(s, period(s, 20, 5, 10, 600, 10)));
            }
        }
        let expected = records
            .iter()
            .filter(|r| matches!(r, PhaseRecord::Period { flags, .. } if flags & FLAG_MISSED != 0))
            .count();
        let (found, _) = causes(&records);
        assert_eq!(found.len(), expected);
    }
}
