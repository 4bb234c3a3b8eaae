//! Convergence of the headline maxima in time step and mode count (docs/MODEL.md, Verification).
//!
//! The car's accelerations, the gaps and the girder deflections converge; the girder's midspan
//! accelerations do not (a moving point force excites every mode, and Newmark at 1 ms filters
//! modes above ~100 Hz), so they are printed, not asserted.

mod common;

use common::{rel, summary_of};
use maglev_shared::report::Summary;
use maglev_shared::scenario::{Scenario, VehicleKind};

/// Largest relative change allowed when dt halves or modes double: the car's accelerations
/// (Newmark's period error at 1 ms on the ~5–6 Hz heave/pitch/girder modes is ~0.1%, but peak
/// values pick up higher harmonics) and displacements.
const ACCELERATION_TOLERANCE: f64 = 0.05;
const DISPLACEMENT_TOLERANCE: f64 = 0.01;

fn headline(s: &Summary) -> [(&'static str, f64, f64); 5] {
    let span = &s.spans["1"];
    [
        ("a_v_max", s.vehicle.a_v_max, ACCELERATION_TOLERANCE),
        ("a_l_max", s.vehicle.a_l_max, ACCELERATION_TOLERANCE),
        ("gap_z_min", s.vehicle.gap_z_min, DISPLACEMENT_TOLERANCE),
        ("uz_mid_max", span.uz_mid_max, DISPLACEMENT_TOLERANCE),
        ("uy_mid_max", span.uy_mid_max, DISPLACEMENT_TOLERANCE),
    ]
}

#[test]
fn headline_maxima_converge_in_dt_and_modes() {
    // The table docs/MODEL.md §4.5 quotes: one column per (vehicle, refinement).
    let names = [
        "a_v,max (m/s²)",
        "a_l,max (m/s²)",
        "gap_z_min (m)",
        "span 1 u_z,mid,max (m)",
        "span 1 u_y,mid,max (m)",
        "span 1 a_z,mid,max (m/s², not asserted)",
    ];
    let mut cells: Vec<Vec<String>> = vec![Vec::new(); names.len()];
    for vehicle in [VehicleKind::Mg1, VehicleKind::Mg2] {
        let base = Scenario {
            vehicle,
            spans: 10,
            ..Scenario::default()
        };
        let reference = summary_of(&base);
        let half_dt = summary_of(&Scenario {
            dt_s: base.dt_s / 2.0,
            ..base.clone()
        });
        let double_modes = summary_of(&Scenario {
            modes: 2 * base.modes,
            ..base.clone()
        });
        for (label, other) in [("dt/2", &half_dt), ("2×modes", &double_modes)] {
            for (i, ((name, a, tolerance), (_, b, _))) in headline(&reference)
                .into_iter()
                .zip(headline(other))
                .enumerate()
            {
                let change = rel(b, a);
                cells[i].push(format!(
                    "{a:.4e} → {b:.4e} ({:+.2} %)",
                    100.0 * (b / a - 1.0)
                ));
                assert!(
                    change < tolerance,
                    "{vehicle:?} {label}: {name} changed by {change}"
                );
            }
            let (a, b) = (reference.spans["1"].az_mid_max, other.spans["1"].az_mid_max);
            cells[5].push(format!("{a:.4} → {b:.4} ({:+.1} %)", 100.0 * (b / a - 1.0)));
        }
    }
    let mut table = String::from(
        "| quantity | MG-1 dt/2 | MG-1 2×modes | MG-2 dt/2 | MG-2 2×modes |\n| --- | --- | --- | --- | --- |\n",
    );
    for (name, row) in names.iter().zip(&cells) {
        table += &format!("| {name} | {} |\n", row.join(" | "));
    }
    assert!(
        common::model_md_block("convergence") == table,
        "docs/MODEL.md §4.5's table should be:\n{table}"
    );
}
