//! The physical EMS (`--model ems`) against its own linear analysis and the behaviour an
//! electromagnetic suspension must show: one magnet diverging at its open-loop poles, the
//! sampled closed loop at its designed poles, a car holding its gap at rest and after a payload
//! step, and whole crossings that never touch.

mod common;

use common::{rel, run_with};
use maglev_controller::design::ems_gains;
use maglev_controller::ems::EmsLevitation;
use maglev_plant::analysis::{levitation_loops, Mode};
use maglev_plant::magnet::MagnetModel;
use maglev_plant::model::Model;
use maglev_shared::messages::MagnetSample;
use maglev_shared::params::{ModelKind, MAX_MAGNETS};
use maglev_shared::scenario::{Scenario, VehicleKind};
use nalgebra::{Complex, DMatrix, DVector};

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
    for vehicle in [VehicleKind::Mg1, VehicleKind::Mg2] {
        let model = Model::build(&ems(vehicle)).unwrap();
        let v = &model.vehicle;
        let poles = model
            .magnet_plant(v.total_mass_kg() / v.magnets as f64)
            .open_loop_poles();
        let (current, voltage) = (divergence(&model, true), divergence(&model, false));
        eprintln!(
            "{vehicle:?}: current held {current:.4} 1/s (pole {:.4}), voltage held {voltage:.4} 1/s (pole {:.4})",
            poles.current_held, poles.voltage_held
        );
        assert!(rel(current, poles.current_held) < 0.02, "{vehicle:?}");
        assert!(rel(voltage, poles.voltage_held) < 0.02, "{vehicle:?}");
    }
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
        [0.0; MAX_MAGNETS],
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
        law.update(&[sample], &[0.0], &mut volts);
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
}

#[test]
fn the_sampled_closed_loop_of_one_magnet_has_its_designed_poles() {
    for vehicle in [VehicleKind::Mg1, VehicleKind::Mg2] {
        let model = Model::build(&ems(vehicle)).unwrap();
        let t = model.dt_s;
        let heave = levitation_loops(&model)
            .into_iter()
            .find(|l| l.mode == Mode::Heave)
            .unwrap();
        let designed = heave.significant_poles(t);
        let found = identified_poles(&model);
        let s = |z: &Complex<f64>| z.ln() / t;
        for z in &designed {
            let best = found
                .iter()
                .map(|f| (s(f) - s(z)).norm() / s(z).norm())
                .fold(f64::INFINITY, f64::min);
            eprintln!(
                "{vehicle:?}: designed s = {:.3}, nearest fitted off by {best:.2e}",
                s(z)
            );
            assert!(best < 0.05, "{vehicle:?}: {z} not among {found:?}");
        }
    }
}

#[test]
fn a_car_at_rest_holds_its_gap_and_a_payload_step_leaves_no_offset() {
    for vehicle in [VehicleKind::Mg1, VehicleKind::Mg2] {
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
        eprintln!(
            "{vehicle:?}: 5 % payload step: peak gap error {:.3} mm, within 2 % of it after {settled:.2} s, {end:.2e} m left at 10 s",
            peak * 1e3
        );
        assert!(peak > 1e-4, "the step was felt");
        assert!(end.abs() < 1e-6, "{vehicle:?}: a steady offset of {end} m");
        assert!(settled < 5.0, "{vehicle:?}: settles in {settled} s");
    }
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
    for vehicle in [VehicleKind::Mg1, VehicleKind::Mg2] {
        // MG-1 keeps every gap within h_z0 ± 5 mm; MG-2 reaches 5.3 mm above it at 80–100 km/h,
        // the girders' non-rigid deflection under a rigid 16-magnet car (docs/MODEL.md §7.5).
        let band = match vehicle {
            VehicleKind::Mg1 => 5.0e-3,
            _ => 5.5e-3,
        };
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
            eprintln!(
                "{vehicle:?} {speed} km/h: gap {:.2}–{:.2} mm, saturated {:.3} %, a_v {:.3} a_l {:.3} m/s², current spread {early:.2} → {late:.2} A",
                v.gap_z_min * 1e3,
                v.gap_z_max * 1e3,
                100.0 * v.saturated_fraction,
                v.a_v_max,
                v.a_l_max
            );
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
        }
    }
}
