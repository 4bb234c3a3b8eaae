//! The physical EMS (`--model ems`) against its own linear analysis and the behaviour an
//! electromagnetic suspension must show: one magnet diverging at its open-loop poles, the
//! sampled closed loop at its designed poles, a car holding its gap at rest and after a payload
//! step, and whole crossings that never touch.

mod common;

use common::{rel, run_with};
use maglev_controller::design::ems_gains;
use maglev_controller::ems::{EmsLevitation, Frames};
use maglev_plant::analysis::{levitation_loops, Mode};
use maglev_plant::magnet::MagnetModel;
use maglev_plant::model::Model;
use maglev_shared::docs::assert_measured;
use maglev_shared::messages::MagnetSample;
use maglev_shared::params::{ModelKind, MAX_MAGNETS};
use maglev_shared::scenario::{Scenario, VehicleKind};
use nalgebra::{Complex, DMatrix, DVector};

/// The two cars, with the names the document gives them.
const CARS: [(VehicleKind, &str); 2] = [(VehicleKind::Mg1, "MG-1"), (VehicleKind::Mg2, "MG-2")];

fn ems(vehicle: VehicleKind) -> Scenario {
    Scenario {
        model: ModelKind::Ems,
        vehicle,
        ..Scenario::default()
    }
}

/// One magnet of mass M0/K below a rigid rail, the plant's own force law and coil (Eq. 30):
/// state (h, ḣ, γ), integrated by RK4 with a fine step.
struct OneMagnet {
    magnet: MagnetModel,
    mass: f64,
    offset_y: f64,
}

impl OneMagnet {
    fn of(model: &Model) -> Self {
        let v = &model.vehicle;
        Self {
            magnet: MagnetModel::new(v, ModelKind::Ems),
            mass: v.total_mass_kg() / v.magnets as f64,
            offset_y: v.gap_y0_m,
        }
    }

    /// d/dt (h, ḣ, γ): the gap closes as the magnet rises, m z̈ = F − m g.
    fn rates(&self, x: [f64; 3], volts: f64, current_held: Option<f64>) -> [f64; 3] {
        let m = &self.magnet;
        let gamma = current_held.map_or(x[2], |i| i / x[0]);
        let f = m.force(gamma, x[0], x[1], self.offset_y).z_n;
        let gamma_rate = match current_held {
            Some(_) => 0.0,
            None => (volts - m.resistance_ohm * x[2] * x[0]) / m.gamma0_hm,
        };
        [
            x[1],
            -(f / self.mass - maglev_shared::params::GRAVITY_M_PER_S2),
            gamma_rate,
        ]
    }

    fn rk4(&self, x: [f64; 3], volts: f64, held: Option<f64>, dt: f64) -> [f64; 3] {
        let add = |x: [f64; 3], k: [f64; 3], h: f64| std::array::from_fn(|i| x[i] + h * k[i]);
        let k1 = self.rates(x, volts, held);
        let k2 = self.rates(add(x, k1, 0.5 * dt), volts, held);
        let k3 = self.rates(add(x, k2, 0.5 * dt), volts, held);
        let k4 = self.rates(add(x, k3, dt), volts, held);
        std::array::from_fn(|i| x[i] + dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]))
    }
}

/// Growth rate of |h − h0| fitted (least squares on the log) over the last third of the run,
/// started 1 nm off the operating point and stopped before it leaves the linear range.
fn divergence(model: &Model, current_held: bool) -> f64 {
    let v = &model.vehicle;
    let one = OneMagnet::of(model);
    let (h0, g0) = (v.gap_z0_m, v.gamma_z0());
    let held = current_held.then_some(v.current0_a);
    let mut x = [h0 + 1e-9, 0.0, g0];
    let dt = 1e-5;
    let mut log = Vec::new();
    let mut t = 0.0;
    while (x[0] - h0).abs() < 1e-4 && t < 10.0 {
        x = one.rk4(x, v.voltage0_v(), held, dt);
        t += dt;
        log.push((t, (x[0] - h0).abs().ln()));
    }
    let tail = &log[2 * log.len() / 3..];
    let n = tail.len() as f64;
    let (mt, my) = tail
        .iter()
        .fold((0.0, 0.0), |(a, b), p| (a + p.0 / n, b + p.1 / n));
    let (sxy, sxx) = tail.iter().fold((0.0, 0.0), |(a, b), p| {
        (a + (p.0 - mt) * (p.1 - my), b + (p.0 - mt).powi(2))
    });
    sxy / sxx
}

#[test]
fn one_magnet_diverges_at_its_open_loop_poles_with_current_or_voltage_held() {
    let (mut currents, mut voltages) = (Vec::new(), Vec::new());
    for (vehicle, name) in CARS {
        let model = Model::build(&ems(vehicle)).unwrap();
        let v = &model.vehicle;
        let poles = model
            .magnet_plant(v.total_mass_kg() / v.magnets as f64)
            .open_loop_poles();
        let (current, voltage) = (divergence(&model, true), divergence(&model, false));
        assert!(rel(current, poles.current_held) < 0.02, "{vehicle:?}");
        assert!(rel(voltage, poles.voltage_held) < 0.02, "{vehicle:?}");
        currents.push(format!(
            "{current:.2} vs {:.2} ({name})",
            poles.current_held
        ));
        voltages.push(format!(
            "{voltage:.3} vs {:.3} ({name})",
            poles.voltage_held
        ));
    }
    assert_measured(
        "ems checks",
        "one magnet, current held, simulated divergence (RK4, 1e-5 s) vs \
         `open_loop_poles.current_held`",
        &format!("{} 1/s", currents.join(", ")),
    );
    assert_measured(
        "ems checks",
        "voltage held",
        &format!("{} 1/s", voltages.join(", ")),
    );
}

/// The sampled closed loop of one magnet under the EMS law (voltage held over each period,
/// the plant integrated finely in between), from 10 µm off the nominal gap: the poles of a
/// 4th-order recurrence fitted to the sampled gap error.
fn identified_poles(model: &Model) -> Vec<Complex<f64>> {
    let v = &model.vehicle;
    let setup = model.controller_setup().unwrap();
    let one = OneMagnet::of(model);
    let t = model.dt_s;
    let mut law = EmsLevitation::new(
        ems_gains(&setup),
        (v.gap_z0_m, v.gamma_z0(), v.voltage0_v()),
        setup.supply_limit_v,
        t,
        // One magnet: no offset, no pitch to fit.
        Frames::one(1, [0.0; MAX_MAGNETS], [0.0; MAX_MAGNETS]),
    );
    let mut x = [v.gap_z0_m + 1e-5, 0.0, v.gamma_z0()];
    let mut e = Vec::new();
    let sub = 50;
    for _ in 0..800 {
        e.push(x[0] - v.gap_z0_m);
        let sample = MagnetSample {
            gap_z_m: x[0],
            gap_z_rate_m_per_s: x[1],
            current_a: x[2] * x[0],
            offset_y_m: v.gap_y0_m,
            offset_y_rate_m_per_s: 0.0,
        };
        let mut volts = [0.0];
        law.update(&[sample], &mut volts);
        for _ in 0..sub {
            x = one.rk4(x, volts[0], None, t / sub as f64);
        }
    }
    // y[n+4] = a1 y[n+3] + a2 y[n+2] + a3 y[n+1] + a4 y[n], least squares.
    let rows = e.len() - 4;
    let a = DMatrix::from_fn(rows, 4, |r, c| e[r + 3 - c]);
    let b = DVector::from_fn(rows, |r, _| e[r + 4]);
    let coef = a.svd(true, true).solve(&b, 1e-30).unwrap();
    maglev_controller::stability::polynomial_roots(&[1.0, -coef[0], -coef[1], -coef[2], -coef[3]])
        .unwrap()
}

#[test]
fn the_sampled_closed_loop_of_one_magnet_has_its_designed_poles() {
    let mut worst = 0.0f64;
    for vehicle in [VehicleKind::Mg1, VehicleKind::Mg2] {
        let model = Model::build(&ems(vehicle)).unwrap();
        let t = model.dt_s;
        let heave = levitation_loops(&model)
            .into_iter()
            .find(|l| l.mode == Mode::Heave)
            .unwrap();
        let designed = heave.significant_poles(t).unwrap();
        let found = identified_poles(&model);
        let s = |z: &Complex<f64>| z.ln() / t;
        for z in &designed {
            let best = found
                .iter()
                .map(|f| (s(f) - s(z)).norm() / s(z).norm())
                .fold(f64::INFINITY, f64::min);
            assert!(best < 0.05, "{vehicle:?}: {z} not among {found:?}");
            worst = worst.max(best);
        }
    }
    assert_measured(
        "ems checks",
        "one magnet, sampled loop (ZOH at 1 ms, RK4 in between) from 10 µm off: poles of a \
         4th-order recurrence fitted to the gap vs the design's",
        &format!("within {:.2} %", 100.0 * worst),
    );
}

#[test]
fn a_car_at_rest_holds_its_gap_and_a_payload_step_leaves_no_offset() {
    let (mut at_rest, mut left) = (0.0f64, 0.0f64);
    let (mut peaks, mut settling) = (Vec::new(), Vec::new());
    for (vehicle, name) in CARS {
        let quiet = Scenario {
            rigid_guideway: true,
            seismic: false,
            irregularity: false,
            duration_s: Some(10.0),
            ..ems(vehicle)
        };
        let mut worst = 0.0f64;
        let summary = run_with(&quiet, |sim| {
            for m in sim.magnets() {
                worst = worst.max((m.gap_z_m - 0.02).abs());
            }
        });
        assert!(
            worst < 1e-6,
            "{vehicle:?}: gap drifted by {worst} m at rest"
        );
        assert!(!summary.vehicle.contact);
        at_rest = at_rest.max(worst);

        // 5 % of the car's mass added at 1 s.
        let payload = Scenario {
            payload_kg: 0.05 * 21_000.0,
            payload_at_s: 1.0,
            ..quiet
        };
        let mut history = Vec::new();
        run_with(&payload, |sim| {
            let mean =
                sim.magnets().iter().map(|m| m.gap_z_m).sum::<f64>() / sim.magnets().len() as f64;
            history.push((sim.time_s(), mean - 0.02));
        });
        let peak = history.iter().map(|p| p.1.abs()).fold(0.0, f64::max);
        let settled = history
            .iter()
            .rev()
            .find(|p| p.1.abs() > 0.02 * peak)
            .map_or(0.0, |p| p.0 - 1.0);
        let end = history.last().unwrap().1;
        assert!(peak > 1e-4, "the step was felt");
        assert!(end.abs() < 1e-6, "{vehicle:?}: a steady offset of {end} m");
        assert!(settled < 5.0, "{vehicle:?}: settles in {settled} s");
        peaks.push(format!("{:.2} mm ({name})", peak * 1e3));
        settling.push(format!("{settled:.2} s"));
        left = left.max(end.abs());
    }
    assert_measured(
        "ems checks",
        "car at rest, rigid smooth guideway, 10 s",
        &format!("within {at_rest:.1e} m of h_z0"),
    );
    assert_measured(
        "ems checks",
        "5 % payload step",
        &format!(
            "peak {}; within 2 % of the peak after {}; {left:.1e} m left at 10 s",
            peaks.join(", "),
            settling.join(" / ")
        ),
    );
}

/// Non-rigid spread of the magnets' currents: the largest deviation from the heave-and-pitch
/// fit of the K currents (A). A force fight would show as this growing over the crossing.
fn current_spread(sim: &maglev_plant::simulation::Simulation) -> f64 {
    let d = sim.offsets();
    let i: Vec<f64> = sim
        .magnets()
        .iter()
        .map(|m| MagnetModel::current(m.gamma, m.gap_z_m))
        .collect();
    let k = d.len() as f64;
    let (md, mi) = (d.iter().sum::<f64>() / k, i.iter().sum::<f64>() / k);
    let sdd: f64 = d.iter().map(|x| (x - md).powi(2)).sum();
    let slope = d
        .iter()
        .zip(&i)
        .map(|(x, y)| (x - md) * (y - mi))
        .sum::<f64>()
        / sdd;
    d.iter()
        .zip(&i)
        .map(|(x, y)| (y - mi - slope * (x - md)).abs())
        .fold(0.0, f64::max)
}

#[test]
fn both_cars_cross_80_spans_at_40_to_100_kmh_without_touching_or_a_force_fight() {
    let (mut saturated, mut growth) = (0.0f64, 0.0f64);
    let (mut gaps, mut spreads) = (Vec::new(), Vec::new());
    for (vehicle, name) in CARS {
        // MG-1 keeps every gap within h_z0 ± 5 mm; MG-2 goes beyond 5 mm above it (the block
        // `ems checks` quotes how far), the girders' non-rigid deflection under a rigid
        // 16-magnet car (docs/MODEL.md §7.5).
        let band = match vehicle {
            VehicleKind::Mg1 => 5.0e-3,
            _ => 5.5e-3,
        };
        let mut gap = (f64::INFINITY, f64::NEG_INFINITY, 0.0);
        let mut spread = (f64::INFINITY, f64::NEG_INFINITY);
        for speed in [40.0, 60.0, 80.0, 100.0] {
            let s = Scenario {
                speed_kmh: speed,
                ..ems(vehicle)
            };
            let (mut early, mut late) = (0.0f64, 0.0f64);
            let summary = run_with(&s, |sim| {
                let t = sim.time_s() / sim.model().duration_s;
                let spread = current_spread(sim);
                if (0.1..0.4).contains(&t) {
                    early = early.max(spread);
                } else if t >= 0.7 {
                    late = late.max(spread);
                }
            });
            let v = &summary.vehicle;
            assert!(!v.contact, "{vehicle:?} {speed}: contact");
            assert!(
                (v.gap_z_min - 0.02).abs() < band && (v.gap_z_max - 0.02).abs() < band,
                "{vehicle:?} {speed}: gap {}–{}",
                v.gap_z_min,
                v.gap_z_max
            );
            assert!(v.saturated_fraction < 0.01, "{vehicle:?} {speed}");
            assert_eq!(summary.solver.unconverged_steps, 0);
            // No force fight: the magnets' non-rigid current spread (how the girders' deflection
            // shares the weight) does not grow over the crossing, and no magnet is driven to 0 or
            // to twice its nominal current by it.
            assert!(late < 25.0 && late < 1.2 * early, "{early} → {late}");
            gap.0 = gap.0.min(v.gap_z_min);
            if v.gap_z_max > gap.1 {
                gap = (gap.0, v.gap_z_max, speed);
            }
            saturated = saturated.max(v.saturated_fraction);
            spread = (spread.0.min(early.min(late)), spread.1.max(early.max(late)));
            growth = growth.max(late / early);
        }
        gaps.push(format!(
            "{:.1}–{:.1} mm {name} (highest at {:.0} km/h)",
            gap.0 * 1e3,
            gap.1 * 1e3,
            gap.2
        ));
        spreads.push(format!("{:.1}–{:.1} A ({name})", spread.0, spread.1));
    }
    assert_measured(
        "ems checks",
        "crossings 40–100 km/h, 80 spans, default record and irregularity",
        &format!(
            "no contact, saturated in {:.2} % of the magnet-periods at most; gap {}",
            100.0 * saturated,
            gaps.join(", ")
        ),
    );
    assert_measured(
        "ems checks",
        "no force fight",
        &format!(
            "non-rigid current spread {}, late/early at most {growth:.2}",
            spreads.join(", ")
        ),
    );
}

/// Stiffer designs follow the girders' deflection more closely but cut the pitch loop's delay
/// margin: MG-2 at 100 km/h (the default crossing) under four sets of Bryson weights, the used
/// ones among them. Renders docs/MODEL.md §7.5's table of them.
#[test]
fn stiffer_designs_keep_mg2_closer_to_its_gap_but_cut_its_pitch_delay_margin() {
    use maglev_controller::ems::{Weights, WEIGHTS};
    let designs = [
        (
            "3 mm, 0.2 m/s, 5 %, 0.6 mm·s, 25 V",
            Weights {
                gap_m: 3e-3,
                gap_rate_m_per_s: 0.2,
                flux_fraction: 0.05,
                integral_m_s: 6e-4,
                voltage_v: 25.0,
            },
        ),
        ("1 mm, 0.1 m/s, 5 %, 0.1 mm·s, 50 V (used)", WEIGHTS),
        (
            "0.7 mm, 0.1 m/s, 20 %, 0.1 mm·s, 75 V",
            Weights {
                gap_m: 0.7e-3,
                gap_rate_m_per_s: 0.1,
                flux_fraction: 0.2,
                integral_m_s: 1e-4,
                voltage_v: 75.0,
            },
        ),
        (
            "0.7 mm, 0.05 m/s, 20 %, 0.1 mm·s, 100 V",
            Weights {
                gap_m: 0.7e-3,
                gap_rate_m_per_s: 0.05,
                flux_fraction: 0.2,
                integral_m_s: 1e-4,
                voltage_v: 100.0,
            },
        ),
    ];
    let mut table = String::from(
        "| weights (gap, rate, flux, integral, voltage) | MG-2 gap at 100 km/h | MG-2 pitch delay \
         margin |\n| --- | --- | --- |\n",
    );
    let mut last = (f64::INFINITY, f64::INFINITY);
    for (label, weights) in designs {
        let s = Scenario {
            speed_kmh: 100.0,
            ems_weights: Some(weights),
            ..ems(VehicleKind::Mg2)
        };
        let model = Model::build(&s).unwrap();
        let margin = levitation_loops(&model)
            .into_iter()
            .find(|l| l.mode == Mode::Pitch)
            .and_then(|l| l.delay_margin(model.dt_s).unwrap())
            .expect("a stable pitch loop");
        let above = run_with(&s, |_| {}).vehicle.gap_z_max - model.vehicle.gap_z0_m;
        // Each stiffer design is closer to its gap and has less delay margin.
        assert!(
            above < last.0 && margin < last.1,
            "{label}: {above} m, {margin} s"
        );
        last = (above, margin);
        let cells = [
            label.to_string(),
            format!("+{:.1} mm", above * 1e3),
            format!("{:.2} ms", margin * 1e3),
        ];
        table += &if weights == WEIGHTS {
            format!("| **{}** |\n", cells.join("** | **"))
        } else {
            format!("| {} |\n", cells.join(" | "))
        };
    }
    assert!(
        common::model_md_block("ems weights") == table,
        "docs/MODEL.md §7.5's weights table should be:\n{table}"
    );
}

/// docs/MODEL.md §7.5's geometric reason why MG-2 leaves ±5 mm: the static deflection of one
/// span under the car's magnets (each carrying p0/K; Euler–Bernoulli, simply supported, in closed
/// form), minus the car's best heave and pitch (least squares), as gap residuals: the gap opens
/// where the rail sits above the car's fit (the magnet hangs below the rail). Renders the block
/// `ems span fit`.
#[test]
fn a_rigid_mg2_cannot_follow_the_static_deflection_of_a_span_under_it() {
    let model = Model::build(&ems(VehicleKind::Mg2)).unwrap();
    let (g, v) = (&model.guideway, &model.vehicle);
    let (l, ei) = (g.span_length_m, g.ei_vertical_nm2);
    let load = v.weight_n() / v.magnets as f64;
    let d: Vec<f64> = (0..v.magnets).map(|k| v.magnet_offset_m(k)).collect();
    assert!(
        d.iter().sum::<f64>().abs() < 1e-12,
        "heave and pitch decouple"
    );
    // Downward deflection at x of the span under a unit force at a (m/N).
    let unit = |x: f64, a: f64| {
        let (x, a) = if x <= a { (x, a) } else { (l - x, l - a) };
        let b = l - a;
        b * x * (l * l - b * b - x * x) / (6.0 * ei * l)
    };
    // The closed form is the modal series' limit (the plant's vertical modes, sin(nπx/L)).
    let series = |x: f64, a: f64| {
        (1..=400)
            .map(|n| {
                let k = n as f64 * std::f64::consts::PI / l;
                2.0 / (l * ei * k.powi(4)) * (k * a).sin() * (k * x).sin()
            })
            .sum::<f64>()
    };
    for (x, a) in [(10.0, 10.0), (3.0, 12.5), (17.0, 4.0)] {
        assert!(rel(series(x, a), unit(x, a)) < 1e-6, "{x} {a}");
    }
    // (least, largest) gap residual with the car's midpoint at c along the span.
    let residuals = |c: f64| {
        let x: Vec<f64> = d.iter().map(|d| c + d).collect();
        assert!(x.iter().all(|x| (0.0..=l).contains(x)));
        let w: Vec<f64> = x
            .iter()
            .map(|&xi| x.iter().map(|&a| load * unit(xi, a)).sum())
            .collect();
        let heave = w.iter().sum::<f64>() / d.len() as f64;
        let pitch = w.iter().zip(&d).map(|(w, d)| w * d).sum::<f64>()
            / d.iter().map(|d| d * d).sum::<f64>();
        w.iter()
            .zip(&d)
            .map(|(w, d)| heave + pitch * d - w)
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), r| {
                (lo.min(r), hi.max(r))
            })
    };
    let cells = |(lo, hi): (f64, f64)| {
        assert!(lo < 0.0 && hi > 0.0);
        (
            format!("+{:.2} / −{:.2} mm", 1e3 * hi, -1e3 * lo),
            format!("±{:.2} mm", 0.5e3 * (hi - lo)),
        )
    };
    let centred = cells(residuals(0.5 * l));
    // Every midpoint 1 cm apart with all magnets on the span: the widest spread.
    let reach = 0.5 * l - d.iter().fold(0.0f64, |m, d| m.max(d.abs()));
    let steps = (reach / 0.01).floor() as i32;
    let (offset, worst) = (-steps..=steps)
        .map(|i| {
            let c = 0.5 * l + 0.01 * i as f64;
            (c - 0.5 * l, residuals(c))
        })
        .fold((0.0, (0.0, 0.0)), |best, (o, r)| {
            if r.1 - r.0 > best.1 .1 - best.1 .0 {
                (o, r)
            } else {
                best
            }
        });
    let worst = cells(worst);
    assert_eq!(model.scenario.speed_kmh, 100.0);
    let table = format!(
        "| MG-2 on one {l} m span, static, p0/{k} per magnet | gap residuals of the best heave \
         and pitch (least squares) | half their spread |\n| --- | --- | --- |\n\
         | car centred on the span | {} | {} |\n\
         | worst midpoint with all {k} magnets on the span (every 1 cm) | {} ({:.2} m off \
         centre) | {} |\n\
         | spans passing at {:.0} km/h, v/L | {:.2} Hz | |\n",
        centred.0,
        centred.1,
        worst.0,
        offset.abs(),
        worst.1,
        model.scenario.speed_kmh,
        model.speed_m_per_s / l,
        k = v.magnets,
    );
    assert!(
        common::model_md_block("ems span fit") == table,
        "docs/MODEL.md §7.5's span-fit table should be:\n{table}"
    );
}
