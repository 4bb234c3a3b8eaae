//! The EMS car losing its controller, with the real processes and a real SIGKILL: with zero
//! voltage it drops onto its landing skids; with its voltage held the attractive magnet diverges
//! at the open-loop rate the plant's analysis predicts.

use maglev_tests::*;
use serde_json::Value;
use std::time::Duration;

const LIMIT: Duration = Duration::from_secs(120);

/// A run whose controller is killed: the car lands, which is what is watched (contact allowed),
/// and the controller is lost for good, which the exit status says (5) — or, `off_rail_too`, the
/// car may also have left its rail afterwards (7), a verdict that comes first.
fn run_ems(name: &str, args: &[&str], off_rail_too: bool) -> (Value, std::path::PathBuf) {
    let out = scratch(name);
    let mut cmd = plant();
    cmd.args([
        "run",
        "--model",
        "ems",
        "--spans",
        "3",
        "--quiet",
        "--allow-contact",
    ])
    .arg("--out")
    .arg(&out)
    .args(args);
    let o = run_with_watchdog(cmd, LIMIT);
    let expected: &[i32] = if off_rail_too { &[5, 7] } else { &[5] };
    assert!(
        o.status.code().is_some_and(|c| expected.contains(&c)),
        "{name}: exit {:?}, expected one of {expected:?}: {}",
        o.status.code(),
        stderr(&o)
    );
    (read_json(&out.join("report.json")), out)
}

/// (t, smallest gap) of every row of a run's time history.
fn gaps(out: &std::path::Path) -> Vec<(f64, f64)> {
    let text = std::fs::read_to_string(out.join("timeseries.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |n: &str| header.iter().position(|h| *h == n).unwrap();
    let (it, ig) = (col("t_s"), col("gap_z_min_m"));
    lines
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            (f[it].parse().unwrap(), f[ig].parse().unwrap())
        })
        .collect()
}

fn params(vehicle: &str) -> Value {
    let mut cmd = plant();
    cmd.args(["params", "--model", "ems", "--vehicle", vehicle, "--json"]);
    let o = run_with_watchdog(cmd, LIMIT);
    assert!(o.status.success(), "{}", stderr(&o));
    serde_json::from_slice(&o.stdout).unwrap()
}

#[test]
fn with_zero_voltage_on_loss_the_ems_car_lands_on_its_skids() {
    let _serial = serial();
    let (r, _) = run_ems(
        "ems-zero",
        &["--duration", "2", "--fault", "kill@1", "--on-loss", "zero"],
        false,
    );
    let v = &r["vehicle"];
    assert_eq!(v["contact"], true, "{v}");
    // The flux decays (τ = Γ0/(R0 h_z0) = 0.82 s for MG-2) and the car falls its 20 mm onto the
    // skids at twice the nominal gap: within a few tenths of a second of the kill.
    let first = v["first_contact_s"].as_f64().unwrap();
    assert!((1.02..1.6).contains(&first), "landed at {first} s");
    assert!(v["gap_z_max"].as_f64().unwrap() >= 0.039, "{v}");
    assert!(r["loop"]["zero_periods"].as_u64().unwrap() > 900);
}

#[test]
fn with_the_voltage_held_the_magnet_diverges_at_its_open_loop_rate() {
    let _serial = serial();
    for vehicle in ["mg1", "mg2"] {
        let predicted = params(vehicle)["open_loop_poles"]["voltage_held"]
            .as_f64()
            .unwrap();
        // A symmetric nudge (a 21 kg payload at the midpoint, heave only) at 0.5 s, the
        // controller killed at 1 s, its last voltages held: the heave mode diverges alone.
        let (r, out) = run_ems(
            &format!("ems-held-{vehicle}"),
            &[
                "--vehicle",
                vehicle,
                "--duration",
                "4",
                "--rigid-guideway",
                "--no-irregularity",
                "--no-seismic",
                "--payload-kg",
                "21",
                "--payload-at-s",
                "0.5",
                "--fault",
                "kill@1",
                "--on-loss",
                "hold-then-zero",
                "--hold-ms",
                "10000",
            ],
            // Once the held magnet has snapped to the rail its guidance is held too, and the
            // car may drift off sideways before the end (MG-2 does: 140 mm aside at 3.8 s).
            true,
        );
        assert_eq!(r["vehicle"]["contact"], true, "the held magnet diverged");
        // The gap's rate grows as e^{σt}: fit ln|ḣ| over the divergence, from 0.3 s after the
        // kill (the coil's other modes have decayed) until the gap has moved 5 mm.
        let g = gaps(&out);
        let mut pts = Vec::new();
        for w in g.windows(2) {
            let ((t0, g0), (t1, g1)) = (w[0], w[1]);
            if (g0 - 0.02).abs() > 5e-3 {
                break;
            }
            if t0 > 1.3 {
                pts.push((t0, ((g1 - g0) / (t1 - t0)).abs().ln()));
            }
        }
        assert!(pts.len() > 100, "{vehicle}: {} points", pts.len());
        let n = pts.len() as f64;
        let (mt, my) = pts
            .iter()
            .fold((0.0, 0.0), |(a, b), p| (a + p.0 / n, b + p.1 / n));
        let (sxy, sxx) = pts.iter().fold((0.0, 0.0), |(a, b), p| {
            (a + (p.0 - mt) * (p.1 - my), b + (p.0 - mt).powi(2))
        });
        let sigma = sxy / sxx;
        eprintln!(
            "{vehicle}: voltage held, divergence {sigma:.3} 1/s, predicted {predicted:.3} 1/s"
        );
        assert!(
            (sigma / predicted - 1.0).abs() < 0.2,
            "{vehicle}: {sigma} vs {predicted}"
        );
    }
}
