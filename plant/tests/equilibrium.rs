//! Static equilibrium and the closed loop over the whole guideway.

mod common;

use common::{run_with, summary_of};
use maglev_shared::scenario::{Scenario, VehicleKind};

fn quiet(vehicle: VehicleKind) -> Scenario {
    Scenario {
        vehicle,
        seismic: false,
        irregularity: false,
        rigid_guideway: true,
        duration_s: Some(10.0),
        ..Scenario::default()
    }
}

#[test]
fn levitated_car_over_rigid_guideway_stays_at_nominal_gap() {
    let (mut gaps, mut lateral) = (Vec::new(), 0.0f64);
    for (vehicle, name) in [(VehicleKind::Mg1, "MG-1"), (VehicleKind::Mg2, "MG-2")] {
        let s = quiet(vehicle);
        let mut worst_z = 0.0f64;
        let mut worst_y = 0.0f64;
        let summary = run_with(&s, |sim| {
            for m in sim.magnets() {
                worst_z = worst_z.max((m.gap_z_m - 0.02).abs());
                worst_y = worst_y.max((m.offset_y_m - 0.002).abs());
            }
        });
        assert_eq!(summary.solver.steps, 10_000);
        assert!(worst_z < 1e-6, "{vehicle:?}: gap drifted by {worst_z} m");
        assert!(
            worst_y < 1e-6,
            "{vehicle:?}: lateral offset drifted by {worst_y} m"
        );
        assert!(!summary.vehicle.contact);
        gaps.push(format!("{worst_z:.1e} m ({name})"));
        lateral = lateral.max(worst_y);
    }
    maglev_shared::docs::assert_measured(
        "whole system",
        "equilibrium at rest: rigid guideway, no excitation, 10 s (10 000 steps)",
        &format!(
            "max \\|h_z − h_z0\\| {}; \\|h_y − h_y0\\| ≤ {lateral:.1e} m",
            gaps.join(", ")
        ),
    );
}

#[test]
fn both_cars_cross_80_spans_at_40_to_100_kmh_without_contact() {
    let mut table = String::from(
        "| vehicle | v (km/h) | a_v,max (m/s²) | a_l,max (m/s²) | h_z range (mm) | iterations mean / max |\n\
         | --- | --- | --- | --- | --- | --- |\n",
    );
    for vehicle in [VehicleKind::Mg1, VehicleKind::Mg2] {
        for speed in [40.0, 60.0, 80.0, 100.0] {
            let s = Scenario {
                vehicle,
                speed_kmh: speed,
                ..Scenario::default()
            };
            let summary = summary_of(&s);
            let v = &summary.vehicle;
            assert!(
                !v.contact && v.gap_z_min > 0.0,
                "{vehicle:?} at {speed} km/h: gap closed (min {} m)",
                v.gap_z_min
            );
            assert_eq!(
                summary.solver.unconverged_steps, 0,
                "{vehicle:?} at {speed} km/h"
            );
            // The run really was excited: the car moved and the girders deflected.
            assert!(
                v.a_v_max > 1e-3 && v.a_l_max > 1e-4,
                "{vehicle:?} {speed}: {v:?}"
            );
            assert!(summary.spans["1"].uz_mid_max > 1e-4);
            table += &format!(
                "| {} | {speed:.0} | {:.4} | {:.4} | {:.2}–{:.2} | {:.2} / {} |\n",
                vehicle.name().to_uppercase().replace("MG", "MG-"),
                v.a_v_max,
                v.a_l_max,
                v.gap_z_min * 1e3,
                v.gap_z_max * 1e3,
                summary.solver.iterations_mean,
                summary.solver.iterations_max
            );
        }
    }
    // docs/MODEL.md §4.4 quotes this table: it is what the code computes, never typed in.
    assert!(
        common::model_md_block("crossings") == table,
        "docs/MODEL.md §4.4's crossings should be:\n{table}"
    );
}

#[test]
fn the_step_is_deterministic() {
    let s = Scenario {
        spans: 4,
        duration_s: Some(2.0),
        ..Scenario::default()
    };
    let a = summary_of(&s);
    let b = summary_of(&s);
    assert_eq!(
        serde_json::to_string(&a).unwrap(),
        serde_json::to_string(&b).unwrap()
    );
}
