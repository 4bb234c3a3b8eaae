//! The end of a run: the report's parts gathered into `report.json`, and the table on the
//! terminal.

use maglev_shared::latency::Percentiles;
use maglev_shared::report::RunReport;
use maglev_shared::telemetry::MissCause;

fn row(name: &str, p: &Percentiles) -> String {
    let us = |v: u64| v as f64 / 1e3;
    format!(
        "  {name:<22} {:>9.2} {:>9.2} {:>9.2} {:>9.2} {:>10.2} {:>9.2}\n",
        us(p.p50),
        us(p.p90),
        us(p.p99),
        us(p.p999),
        us(p.max),
        p.mean / 1e3
    )
}

/// The end-of-run table on the terminal.
pub fn table(r: &RunReport) -> String {
    let l = &r.loop_;
    let v = &r.vehicle;
    let mut s = format!(
        "\nrun {} {}: {} cycles of {} µs ({} pace, waiting {}), deadline {} µs\n",
        r.run_id,
        r.ended,
        l.cycles,
        l.period_ns as f64 / 1e3,
        l.pace,
        l.waiting,
        l.deadline_ns as f64 / 1e3
    );
    s += &format!(
        "  deadline misses {} (of which in late wake-ups {}; the loop's own {}), late replies {}, rejected {}, overruns {}\n",
        l.deadline_misses,
        l.deadline_misses - l.misses_excluding_late_wakeups,
        l.misses_excluding_late_wakeups,
        l.late_replies,
        l.rejected_commands,
        l.overruns
    );
    if l.deadline_misses > 0 {
        s += "  misses by cause (misses.csv has each):";
        for c in MissCause::ALL {
            let n = l.misses_by_cause.get(c.name()).copied().unwrap_or(0);
            if n > 0 {
                s += &format!(" {} {n} ({})", c.name(), c.meaning());
            }
        }
        s += "\n";
    }
    s += &format!(
        "  foreign commands {} (ignored), premature {}, refused greetings {}, restarts {}\n",
        l.foreign_commands, l.premature_commands, l.refused_greetings, l.controller_restarts
    );
    if l.transport == "udp" {
        s += &format!(
            "  over UDP: malformed datagrams {} (dropped), unsent {}, the controller's dropped unread {}\n",
            l.malformed_datagrams, l.unsent_datagrams, l.dropped_datagrams
        );
    }
    if l.unknown_stamps > 0 {
        s += &format!(
            "  commands with untrusted stamps {} (their legs unknown)\n",
            l.unknown_stamps
        );
    }
    s += &format!(
        "  {:<22} {:>9} {:>9} {:>9} {:>9} {:>10} {:>9}\n",
        "latency (µs)", "p50", "p90", "p99", "p99.9", "max", "mean"
    );
    s += &row("round trip", &l.round_trip_ns);
    s += &row("  plant → controller", &l.plant_to_controller_ns);
    s += &row("  controller compute", &l.controller_compute_ns);
    s += &row("  controller → plant", &l.controller_to_plant_ns);
    s += &row("plant wake-up lateness", &l.wakeup_late_ns);
    s += &row("plant step + observe", &l.plant_step_ns);
    s += &row("telemetry publish", &l.telemetry_publish_ns);
    let u = &l.loop_thread;
    s += &format!(
        "  loop thread: {} steps over 200 µs; {} involuntary switches (preempted), {} voluntary, {} minor page faults, {} major; CPU {:.3} s\n",
        l.plant_steps_over_200us,
        u.involuntary_switches,
        u.voluntary_switches,
        u.minor_faults,
        u.major_faults,
        u.cpu_ns as f64 / 1e9
    );
    if !r.faults.is_empty() {
        s += &format!(
            "  faults ({} restarts; held {} periods, backup law {}, zero voltage {}):\n",
            l.controller_restarts, l.held_periods, l.backup_periods, l.zero_periods
        );
        let t = |v: Option<f64>| v.map_or("—".to_string(), |x| format!("{x:.3} s"));
        for f in &r.faults {
            s += &format!(
                "    {:<22} {:<20} injected {:>9} detected {:>9} ({}) recovered {:>9}  events {:>5}  min gap {:6.2} mm{}\n",
                f.injected.as_deref().unwrap_or("(not injected)"),
                f.kind,
                t(f.injected_at_s),
                t(f.detected_at_s),
                f.detection_latency_ns
                    .map_or("—".to_string(), |ns| format!("{:.2} ms", ns as f64 / 1e6)),
                t(f.recovered_at_s),
                f.events,
                f.min_gap_z * 1e3,
                if f.contact { ", CONTACT" } else { "" }
            );
        }
    }
    s += &format!(
        "  car: a_v,max {:.4} m/s², a_l,max {:.4} m/s², gap_z {:.2}–{:.2} mm{}\n",
        v.a_v_max,
        v.a_l_max,
        v.gap_z_min * 1e3,
        v.gap_z_max * 1e3,
        if v.contact { ", CONTACT" } else { "" }
    );
    s
}
