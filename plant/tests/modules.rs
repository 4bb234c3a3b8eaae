//! The module car (`--car modules`, docs/MODEL.md §10) against closed forms and what an EMS
//! vehicle on levitation modules must do: its body bouncing and pitching on the air springs at
//! their frequencies, every module holding h_z0 at rest and after a payload step, following a
//! span's static deflection, crossings that stay within h_z0 ± 3 mm, and air springs that
//! conserve energy when nothing damps or drives them.

mod common;

use common::{rel, run_with};
use maglev_plant::car::{PITCH, VERTICAL};
use maglev_plant::closed_loop::ClosedLoop;
use maglev_plant::model::Model;
use maglev_plant::modules::{ModuleCar, ModuleParams};
use maglev_plant::newmark::Newmark;
use maglev_plant::simulation::Simulation;
use maglev_shared::docs::assert_measured;
use maglev_shared::params::{AirSpring, CarKind, ModelKind, MAX_MAGNETS};
use maglev_shared::scenario::{Scenario, VehicleKind};

const CARS: [(VehicleKind, &str); 2] = [(VehicleKind::Mg1, "MG-1"), (VehicleKind::Mg2, "MG-2")];

fn modules(vehicle: VehicleKind) -> Scenario {
    Scenario {
        model: ModelKind::Ems,
        car: CarKind::Modules,
        vehicle,
        ..Scenario::default()
    }
}

/// A rigid, smooth, motionless guideway for `seconds`.
fn quiet(vehicle: VehicleKind, seconds: f64) -> Scenario {
    Scenario {
        rigid_guideway: true,
        seismic: false,
        irregularity: false,
        duration_s: Some(seconds),
        ..modules(vehicle)
    }
}

/// Natural frequency (Hz) and damping ratio of a decaying oscillation about zero: the damped
/// period from the upward zero crossings (interpolated), the damping from the logarithmic
/// decrement of successive peaks.
fn frequency_and_damping(t: &[f64], x: &[f64]) -> (f64, f64) {
    let mut crossings = Vec::new();
    let mut peaks = Vec::new();
    for i in 1..x.len() - 1 {
        if x[i - 1] < 0.0 && x[i] >= 0.0 {
            crossings.push(t[i - 1] + (t[i] - t[i - 1]) * (-x[i - 1]) / (x[i] - x[i - 1]));
        }
        if x[i] > x[i - 1] && x[i] >= x[i + 1] && x[i] > 0.0 {
            peaks.push(x[i]);
        }
    }
    assert!(crossings.len() >= 3 && peaks.len() >= 3, "too few cycles");
    let n = crossings.len() - 1;
    let period = (crossings[n] - crossings[0]) / n as f64;
    let decrement = (peaks[0] / peaks[2]).ln() / 2.0;
    let zeta = decrement / (4.0 * std::f64::consts::PI.powi(2) + decrement.powi(2)).sqrt();
    (1.0 / period / (1.0 - zeta * zeta).sqrt(), zeta)
}

/// The body released from `by` in its DOF `dof` on a quiet guideway: its displacement history.
fn released(vehicle: VehicleKind, dof: usize, by: f64) -> (Vec<f64>, Vec<f64>) {
    let model = Model::build(&quiet(vehicle, 6.0)).unwrap();
    let mut lp = ClosedLoop::new(model).unwrap();
    lp.sim_mut().displace_car(dof, by);
    let (mut t, mut x) = (Vec::new(), Vec::new());
    lp.run(|sim| {
        t.push(sim.time_s());
        x.push(sim.car().u[dof]);
    });
    (t, x)
}

#[test]
fn the_bodys_bounce_and_pitch_on_the_air_springs_have_their_closed_form_frequencies() {
    let mut cells = Vec::new();
    for (vehicle, name) in CARS {
        let m = Model::build(&quiet(vehicle, 1.0)).unwrap();
        let p = m.modules.clone().unwrap();
        let modes = p.body_modes();
        for (dof, by, (mode, closed)) in [(VERTICAL, 5e-3, modes[0]), (PITCH, 5e-4, modes[1])] {
            let (t, x) = released(vehicle, dof, by);
            let (f, zeta) = frequency_and_damping(&t, &x);
            assert!(
                rel(f, closed.frequency_hz) < 0.02,
                "{name} {mode}: {f} Hz against {} Hz",
                closed.frequency_hz
            );
            // The levitation is not a rigid support: it gives way a little, the damper works
            // across less than the body's whole motion.
            assert!(
                zeta > 0.5 * closed.damping_ratio && zeta <= 1.05 * closed.damping_ratio,
                "{name} {mode}: ζ = {zeta} against {}",
                closed.damping_ratio
            );
            cells.push(format!(
                "{name} {mode} {f:.3} vs {:.3} Hz (ζ {zeta:.3} vs {:.3})",
                closed.frequency_hz, closed.damping_ratio
            ));
        }
    }
    assert_measured(
        "modules checks",
        "body released 5 mm (bounce) or 0.5 mrad (pitch) on a rigid smooth guideway: frequency \
         and damping from its history vs the closed form with the modules held",
        &cells.join("; "),
    );
}

#[test]
fn every_module_holds_its_gap_at_rest_and_a_payload_step_leaves_no_offset() {
    let (mut at_rest, mut left) = (0.0f64, 0.0f64);
    let mut peaks = Vec::new();
    for (vehicle, name) in CARS {
        let mut worst = 0.0f64;
        let summary = run_with(&quiet(vehicle, 10.0), |sim| {
            for m in sim.magnets() {
                worst = worst.max((m.gap_z_m - 0.02).abs());
            }
        });
        assert!(worst < 1e-6, "{name}: gap drifted by {worst} m at rest");
        assert!(!summary.vehicle.contact);
        at_rest = at_rest.max(worst);

        // 5 % of the car's mass on the body at 1 s: the air springs take it, every module's
        // integrals give the magnets the current to carry it at h_z0.
        let payload = Scenario {
            payload_kg: 0.05 * 21_000.0,
            payload_at_s: 1.0,
            ..quiet(vehicle, 10.0)
        };
        let (mut peak, mut end) = (0.0f64, 0.0f64);
        let mut sag = 0.0;
        run_with(&payload, |sim| {
            let worst = sim
                .magnets()
                .iter()
                .map(|m| (m.gap_z_m - 0.02).abs())
                .fold(0.0, f64::max);
            peak = peak.max(worst);
            end = worst;
            sag = sim.car().u[VERTICAL];
        });
        // The body settles lower on its springs by the payload's weight over their stiffness.
        let p = Model::build(&payload).unwrap().modules.unwrap();
        let expected = -payload.payload_kg * 9.8 / (p.count as f64 * p.spring.vertical_n_per_m);
        assert!(peak > 1e-5, "{name}: the step was felt");
        assert!(end < 1e-6, "{name}: a steady offset of {end} m");
        assert!(
            rel(sag, expected) < 0.01,
            "{name}: body sags {sag} m, {expected}"
        );
        peaks.push(format!(
            "peak {:.3} mm, body {:.2} mm lower ({name})",
            peak * 1e3,
            -sag * 1e3
        ));
        left = left.max(end);
    }
    assert_measured(
        "modules checks",
        "car at rest, rigid smooth guideway, 10 s: every magnet",
        &format!("within {at_rest:.1e} m of h_z0"),
    );
    assert_measured(
        "modules checks",
        "5 % payload step on the body at 1 s",
        &format!("{}; {left:.1e} m left at 10 s", peaks.join("; ")),
    );
}

/// Deflection at x of a simply supported span under a unit force at a (m/N, downward).
fn unit_deflection(l: f64, ei: f64, x: f64, a: f64) -> f64 {
    let (x, a) = if x <= a { (x, a) } else { (l - x, l - a) };
    let b = l - a;
    b * x * (l * l - b * b - x * x) / (6.0 * ei * l)
}

/// MG-2 on one span, statically: each module follows its part of the deflection (the magnets'
/// gaps residual to the module's heave and pitch as its integrals leave them: the mid-range of
/// its gap errors and their least-squares pitch), in closed form and in a crossing at 1 km/h
/// stopped with the car's midpoint at midspan.
#[test]
fn mg2_standing_on_a_span_follows_its_deflection_module_by_module() {
    let s = Scenario {
        spans: 2,
        seismic: false,
        irregularity: false,
        speed_kmh: 1.0,
        ..modules(VehicleKind::Mg2)
    };
    let model = Model::build(&s).unwrap();
    let (g, v) = (&model.guideway, &model.vehicle);
    let p = model.modules.clone().unwrap();
    let (l, ei) = (g.span_length_m, g.ei_vertical_nm2);
    let load = v.weight_n() / v.magnets as f64;
    let d: Vec<f64> = (0..v.magnets).map(|k| v.magnet_offset_m(k)).collect();
    let x: Vec<f64> = d.iter().map(|d| 0.5 * l + d).collect();
    let w: Vec<f64> = x
        .iter()
        .map(|&xi| {
            x.iter()
                .map(|&a| load * unit_deflection(l, ei, xi, a))
                .sum()
        })
        .collect();
    // Per module: the gap error e = w − (heave + pitch·e) must have zero mid-range and zero
    // least-squares pitch; the gap opens where the rail has sagged more than the module.
    let n = p.per_module;
    let mut closed = (f64::INFINITY, f64::NEG_INFINITY);
    for m in 0..p.count {
        let (ws, es): (Vec<f64>, Vec<f64>) = (m * n..(m + 1) * n)
            .map(|k| (w[k], d[k] - p.centre_m[m]))
            .unzip();
        let pitch = ws.iter().zip(&es).map(|(w, e)| w * e).sum::<f64>()
            / es.iter().map(|e| e * e).sum::<f64>();
        let r: Vec<f64> = ws.iter().zip(&es).map(|(w, e)| w - pitch * e).collect();
        let mid = 0.5
            * (r.iter().cloned().fold(f64::INFINITY, f64::min)
                + r.iter().cloned().fold(f64::NEG_INFINITY, f64::max));
        for r in r {
            closed = (closed.0.min(r - mid), closed.1.max(r - mid));
        }
    }
    assert!(closed.1 <= 0.5e-3 && -closed.0 <= 0.5e-3, "{closed:?}");

    // The crossing, stopped with the car's midpoint at the first span's middle.
    let duration = (0.5 * l + d[0]) / model.speed_m_per_s;
    let run = Scenario {
        duration_s: Some(duration),
        ..s
    };
    let model = Model::build(&run).unwrap();
    let mut lp = ClosedLoop::new(model).unwrap();
    lp.run(|_| {});
    let sim: &Simulation = lp.sim();
    let (lo, hi) = sim
        .magnets()
        .iter()
        .map(|m| m.gap_z_m - 0.02)
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), e| {
            (a.min(e), b.max(e))
        });
    assert!(hi <= 0.5e-3 && -lo <= 0.5e-3, "{lo} {hi}");
    // The quasi-static crossing agrees with the closed form.
    assert!(
        (hi - closed.1).abs() < 0.05e-3 && (lo - closed.0).abs() < 0.05e-3,
        "{lo}..{hi} against {closed:?}"
    );
    assert_measured(
        "modules checks",
        "MG-2 standing on one span (car centred): gap residuals, closed form / crossing at \
         1 km/h stopped there",
        &format!(
            "+{:.3} / −{:.3} mm / +{:.3} / −{:.3} mm (the rigid car's: +3.65 / −2.30 mm)",
            closed.1 * 1e3,
            -closed.0 * 1e3,
            hi * 1e3,
            -lo * 1e3
        ),
    );
}

/// Non-rigid current spread within each module: the largest deviation of a magnet's current
/// from its module's heave-and-pitch fit of them (A); a force fight would grow it.
fn module_current_spread(sim: &Simulation) -> f64 {
    let p = sim.module_car().unwrap().params();
    let n = p.per_module;
    let d = sim.offsets();
    let i: Vec<f64> = sim
        .magnets()
        .iter()
        .map(|m| maglev_plant::magnet::MagnetModel::current(m.gamma, m.gap_z_m))
        .collect();
    (0..p.count)
        .map(|m| {
            let (d, i) = (&d[m * n..(m + 1) * n], &i[m * n..(m + 1) * n]);
            let k = n as f64;
            let (md, mi) = (d.iter().sum::<f64>() / k, i.iter().sum::<f64>() / k);
            let sdd: f64 = d.iter().map(|x| (x - md).powi(2)).sum();
            let slope = d
                .iter()
                .zip(i)
                .map(|(x, y)| (x - md) * (y - mi))
                .sum::<f64>()
                / sdd;
            d.iter()
                .zip(i)
                .map(|(x, y)| (y - mi - slope * (x - md)).abs())
                .fold(0.0, f64::max)
        })
        .fold(0.0, f64::max)
}

#[test]
fn both_module_cars_cross_80_spans_at_40_to_100_kmh_within_3_mm_of_their_gap() {
    let mut saturated = 0.0f64;
    let (mut gaps, mut rides, mut spreads) = (Vec::new(), Vec::new(), Vec::new());
    for (vehicle, name) in CARS {
        let mut gap = (0.0f64, 0.0f64, 0.0);
        let mut spread = 0.0f64;
        for speed in [40.0, 50.0, 60.0, 70.0, 80.0, 90.0, 100.0] {
            let s = Scenario {
                speed_kmh: speed,
                ..modules(vehicle)
            };
            let (mut early, mut late) = (0.0f64, 0.0f64);
            let summary = run_with(&s, |sim| {
                let t = sim.time_s() / sim.model().duration_s;
                if vehicle == VehicleKind::Mg2 {
                    let x = module_current_spread(sim);
                    if (0.1..0.4).contains(&t) {
                        early = early.max(x);
                    } else if t >= 0.7 {
                        late = late.max(x);
                    }
                }
            });
            let v = &summary.vehicle;
            let (below, above) = (0.02 - v.gap_z_min, v.gap_z_max - 0.02);
            assert!(!v.contact, "{name} {speed}: contact");
            assert!(
                below <= 3e-3 && above <= 3e-3,
                "{name} {speed} km/h: gap {}–{} m",
                v.gap_z_min,
                v.gap_z_max
            );
            assert!(v.saturated_fraction < 0.01, "{name} {speed}");
            assert_eq!(summary.solver.unconverged_steps, 0, "{name} {speed}");
            if vehicle == VehicleKind::Mg2 {
                // No force fight among a module's four magnets.
                assert!(
                    late < 1.2 * early.max(1.0),
                    "{name} {speed}: {early} → {late}"
                );
                spread = spread.max(early.max(late));
            }
            if below.max(above) > gap.0.max(gap.1) {
                gap = (below, above, speed);
            }
            saturated = saturated.max(v.saturated_fraction);
            if speed == 100.0 {
                let rigid = common::summary_of(&Scenario {
                    car: CarKind::Rigid,
                    ..s.clone()
                });
                assert!(
                    v.a_v_max < rigid.vehicle.a_v_max,
                    "{name}: body a_v,max {} against the rigid car's {}",
                    v.a_v_max,
                    rigid.vehicle.a_v_max
                );
                rides.push(format!(
                    "{:.2} vs {:.2} m/s² ({name})",
                    v.a_v_max, rigid.vehicle.a_v_max
                ));
            }
        }
        gaps.push(format!(
            "−{:.2} / +{:.2} mm {name} (widest at {:.0} km/h)",
            gap.0 * 1e3,
            gap.1 * 1e3,
            gap.2
        ));
        if vehicle == VehicleKind::Mg2 {
            spreads.push(format!("{spread:.2} A ({name})"));
        }
    }
    assert_measured(
        "modules checks",
        "crossings 40, 50, … 100 km/h, 80 spans, default record and irregularity",
        &format!(
            "no contact, saturated in {:.2} % of the magnet-periods at most; gap within {}; \
             non-rigid current spread in a module at most {}",
            100.0 * saturated,
            gaps.join(", "),
            spreads.join(", ")
        ),
    );
    assert_measured(
        "modules checks",
        "body a_v,max at 100 km/h, module car vs rigid car (same crossing)",
        &rides.join(", "),
    );
}

/// The air springs and the modules with no damping and no control (the magnets' forces held
/// at their static values): the mechanical energy is conserved to rounding over several
/// periods of the slowest mode (the average-acceleration rule conserves it exactly for a linear
/// undamped system), and with the damping on it only decreases.
#[test]
fn undamped_air_springs_conserve_energy_and_damped_ones_dissipate_it() {
    let s = quiet(VehicleKind::Mg2, 1.0);
    let model = Model::build(&s).unwrap();
    let v = &model.vehicle;
    let offsets: Vec<f64> = (0..v.magnets).map(|k| v.magnet_offset_m(k)).collect();
    let params = model.modules.clone().unwrap();
    let undamped = ModuleParams {
        spring: AirSpring {
            vertical_n_s_per_m: 0.0,
            lateral_n_s_per_m: 0.0,
            ..params.spring
        },
        ..params.clone()
    };
    let nm = Newmark::new(1e-3);
    let k = v.magnets;
    let static_force = [v.weight_n() / k as f64; MAX_MAGNETS];
    let mut drifts = Vec::new();
    for (p, damped) in [(undamped, false), (params, true)] {
        let mut car = ModuleCar::new(p, nm, &offsets, v.weight_n());
        for dof in 0..4 {
            car.displace_body(dof, [2e-3, 1e-4, 5e-3, 3e-4][dof]);
        }
        let step = |car: &mut ModuleCar| {
            car.begin_step();
            car.advance(
                &static_force[..k],
                &[0.0; MAX_MAGNETS][..k],
                &[0.0; MAX_MAGNETS],
            );
            car.commit();
        };
        // The displaced state starts with no acceleration; the first step makes it consistent
        // with the springs' forces, and from there the rule conserves the energy.
        step(&mut car);
        let e0 = car.energy();
        let (mut worst, mut last) = (0.0f64, e0);
        // 10 s: about ten periods of the slowest (yaw, 0.97 Hz) mode.
        for _ in 0..10_000 {
            step(&mut car);
            let e = car.energy();
            worst = worst.max((e - e0).abs() / e0);
            if damped && e > 1e-9 * e0 {
                assert!(e <= last * (1.0 + 1e-12), "energy grew: {last} → {e}");
            }
            last = e;
        }
        if damped {
            assert!(last < 0.01 * e0, "damped: {last} of {e0} J left");
        } else {
            assert!(worst < 1e-9, "undamped: relative drift {worst}");
            drifts.push(format!("{worst:.1e}"));
        }
    }
    assert_measured(
        "modules checks",
        "air springs undamped, magnet forces held static (no control), body displaced in all \
         four DOFs, 10 s at 1 ms after the first step",
        &format!(
            "energy conserved within {} (relative); damped: falls every step, < 1 % left",
            drifts[0]
        ),
    );
}

/// Renders docs/MODEL.md §10.2's parameter table from what the model resolves.
#[test]
fn the_parameters_table_is_what_the_model_resolves() {
    let p: Vec<ModuleParams> = CARS
        .iter()
        .map(|(v, _)| Model::build(&modules(*v)).unwrap().modules.unwrap())
        .collect();
    let v: Vec<maglev_shared::params::VehicleParams> = CARS
        .iter()
        .map(|(c, _)| Model::build(&modules(*c)).unwrap().vehicle)
        .collect();
    let row =
        |name: &str, f: &dyn Fn(usize) -> String| format!("| {name} | {} | {} |\n", f(0), f(1));
    let e = |x: f64| format!("{x:.3e}");
    let mut t = String::from("| quantity | MG-1 | MG-2 |\n| --- | --- | --- |\n");
    t += &row("modules M × magnets n", &|i| {
        format!("{} × {}", p[i].count, p[i].per_module)
    });
    t += &row("module mass m_mod (kg), of it its magnets'", &|i| {
        format!(
            "{:.0}, {:.0}",
            p[i].module_mass_kg,
            p[i].per_module as f64 * v[i].magnet_mass_kg
        )
    });
    t += &row("module pitch inertia (kg·m²)", &|i| {
        format!("{:.0}", p[i].module_inertia_kgm2)
    });
    t += &row("body mass m_b = M0 − M m_mod (kg)", &|i| {
        format!("{:.0}", p[i].body_mass_kg)
    });
    t += &row("body pitch and yaw inertia I_b (kg·m²)", &|i| {
        format!("{:.0}", p[i].body_inertia_kgm2)
    });
    t += &row(
        "air spring vertical k_z (N/m), c_z (N·s/m), per module",
        &|i| {
            format!(
                "{}, {}",
                e(p[i].spring.vertical_n_per_m),
                e(p[i].spring.vertical_n_s_per_m)
            )
        },
    );
    t += &row("air spring lateral k_y (N/m), c_y (N·s/m)", &|i| {
        format!(
            "{}, {}",
            e(p[i].spring.lateral_n_per_m),
            e(p[i].spring.lateral_n_s_per_m)
        )
    });
    let modes: Vec<_> = p.iter().map(|p| p.body_modes()).collect();
    for (j, name) in ["bounce", "pitch", "lateral", "yaw"].iter().enumerate() {
        t += &row(
            &format!("body {name} on the springs, modules held: f (Hz), ζ"),
            &|i| {
                let m = modes[i][j].1;
                format!("{:.3}, {:.3}", m.frequency_hz, m.damping_ratio)
            },
        );
    }
    t += &row("Σ m_mod D_m² (kg·m²), against the paper's I_T", &|i| {
        format!(
            "{:.0} vs {:.0}",
            p[i].module_mass_kg * p[i].sum_centre_sq_m2(),
            v[i].inertia_kgm2
        )
    });
    assert!(
        common::model_md_block("modules parameters") == t,
        "docs/MODEL.md §10.2's parameter table should be:\n{t}"
    );
}
