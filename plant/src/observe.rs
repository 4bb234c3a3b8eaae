//! Reading a simulation as it runs: the maxima of `summary.json` and the rows of the time
//! history (`timeseries.csv`, formatted by the app). Kept apart from the step so that the physics
//! never depends on what is recorded.

use crate::car::{LATERAL, PITCH, VERTICAL, YAW};
use crate::guideway::Midspan;
use crate::simulation::{Simulation, StepReport};
use maglev_shared::report::{ModuleSummary, SolverSummary, SpanSummary, Summary, VehicleSummary};
use maglev_shared::scenario::VehicleKind;

/// A magnet has left the rail when its gap opens past this multiple of h_z0 or closes through
/// the rail by more than h_z0, or its lateral offset exceeds this multiple of h_z0: the force
/// law (1/h², Eqs. 6–8) is nowhere near what a magnet that far off feels, and the skids would
/// long have carried the car (the EMS lands at 2 h_z0).
pub const RAIL_RANGE_FACTOR: f64 = 5.0;

/// An acceleration no car (and nobody in it) survives, m/s²: 10 g. Counted only while no
/// magnet touches: a landing's impact on the skids is the contact model's and a contact.
pub const UNSURVIVABLE_M_PER_S2: f64 = 10.0 * 9.80665;

/// The instantaneous car quantities behind a row and the maxima.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct CarReading {
    /// max_k |ü_lc + d_k θ̈_z| and max_k |ü_vc + d_k θ̈_y| (Eq. 47 before the max over time).
    pub a_l: f64,
    pub a_v: f64,
    pub gap_z_min: f64,
    pub gap_z_max: f64,
    pub offset_y_min: f64,
    pub offset_y_max: f64,
    pub voltage_mean: f64,
    pub current_mean: f64,
    pub contact: bool,
}

impl CarReading {
    pub fn of(sim: &Simulation) -> Option<Self> {
        let magnets = sim.magnets();
        if magnets.is_empty() || sim.model().kind() == VehicleKind::MovingForce {
            return None;
        }
        let car = sim.car();
        let mut r = CarReading {
            gap_z_min: f64::INFINITY,
            gap_z_max: f64::NEG_INFINITY,
            offset_y_min: f64::INFINITY,
            offset_y_max: f64::NEG_INFINITY,
            ..CarReading::default()
        };
        for (m, &d) in magnets.iter().zip(sim.offsets()) {
            let (al, av) = car.point_acc(d);
            r.a_l = r.a_l.max(al.abs());
            r.a_v = r.a_v.max(av.abs());
            r.gap_z_min = r.gap_z_min.min(m.gap_z_m);
            r.gap_z_max = r.gap_z_max.max(m.gap_z_m);
            r.offset_y_min = r.offset_y_min.min(m.offset_y_m);
            r.offset_y_max = r.offset_y_max.max(m.offset_y_m);
            r.voltage_mean += m.voltage_v;
            r.current_mean += crate::magnet::MagnetModel::current(m.gamma, m.gap_z_m);
            r.contact |= sim.magnet_model().touches(m.gap_z_m);
        }
        let k = magnets.len() as f64;
        r.voltage_mean /= k;
        r.current_mean /= k;
        Some(r)
    }
}

/// Whether the car and its magnets are all finite numbers (the extremes fold NaN away, so they
/// cannot tell).
fn state_finite(sim: &Simulation) -> bool {
    let car = sim.car();
    let car_ok = car
        .u
        .iter()
        .chain(&car.v)
        .chain(&car.a)
        .all(|x| x.is_finite());
    car_ok
        && sim
            .magnets()
            .iter()
            .all(|m| m.gap_z_m.is_finite() && m.gamma.is_finite() && m.offset_y_m.is_finite())
}

/// One levitation module of the module car now: its motion and its magnets' gap extremes.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ModuleReading {
    pub z_m: f64,
    pub pitch_rad: f64,
    pub y_m: f64,
    /// Largest |vertical acceleration| of its magnets' points, and its lateral acceleration.
    pub a_z_m_s2: f64,
    pub a_y_m_s2: f64,
    pub gap_z_min: f64,
    pub gap_z_max: f64,
}

impl ModuleReading {
    /// Every module of the simulation's module car (none for the rigid car), into `out`.
    pub fn all(sim: &Simulation, out: &mut [ModuleReading]) {
        let Some(mc) = sim.module_car() else {
            return;
        };
        let n = mc.params().per_module;
        for (m, r) in out.iter_mut().enumerate() {
            let motion = mc.module(m);
            *r = ModuleReading {
                z_m: motion.z_m,
                pitch_rad: motion.pitch_rad,
                y_m: motion.y_m,
                a_z_m_s2: 0.0,
                a_y_m_s2: motion.a_y_m_s2,
                gap_z_min: f64::INFINITY,
                gap_z_max: f64::NEG_INFINITY,
            };
            for k in m * n..(m + 1) * n {
                let gap = sim.magnets()[k].gap_z_m;
                r.gap_z_min = r.gap_z_min.min(gap);
                r.gap_z_max = r.gap_z_max.max(gap);
                r.a_z_m_s2 = r.a_z_m_s2.max(mc.magnet_now(k).acc.1.abs());
            }
        }
    }

    /// Its words in a row, in the order of the columns (docs/OUTPUTS.md).
    fn words(&self) -> [f64; MODULE_WORDS] {
        [
            self.z_m,
            self.pitch_rad,
            self.y_m,
            self.a_z_m_s2,
            self.a_y_m_s2,
            self.gap_z_min,
            self.gap_z_max,
        ]
    }
}

/// Words of a module in a row.
pub const MODULE_WORDS: usize = 7;

/// What a run's rows carry beyond the car: its recorded spans and its modules.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RowLayout {
    pub record_spans: Vec<usize>,
    pub modules: usize,
}

impl RowLayout {
    /// The words of one row ([`TimeRow::to_words`]).
    pub fn words(&self) -> usize {
        TimeRow::word_count(self.record_spans.len()) + MODULE_WORDS * self.modules
    }
}

/// One row of the time history: the car, its magnets' extremes, the solver, and the midspans of
/// the recorded spans (in the scenario's `record_spans` order). Columns in docs/OUTPUTS.md.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TimeRow {
    pub t_s: f64,
    pub x_front_m: f64,
    /// Car displacements u_lc, θ_z, u_vc, θ_y and the midpoint accelerations ü_lc, ü_vc.
    pub car_u: [f64; 4],
    pub a_lc_m_s2: f64,
    pub a_vc_m_s2: f64,
    /// Extremes over the magnets (NaN for a vehicle without magnets).
    pub reading: CarReading,
    pub lateral_force_n: f64,
    pub yaw_moment_nm: f64,
    pub step: StepReport,
    /// Lateral ground displacement at the first support (m).
    pub ug_support1_m: f64,
    pub spans: Vec<Midspan>,
    /// The module car's modules, front first (after the spans; none for the rigid car).
    pub modules: Vec<ModuleReading>,
}

impl TimeRow {
    /// The words of a row's raw form ([`TimeRow::to_words`]) with `spans` recorded spans (and
    /// no modules: [`RowLayout::words`] counts them).
    pub const fn word_count(spans: usize) -> usize {
        CAR_WORDS + 5 * spans
    }

    /// The row as plain words, every value exact (counts and flags as small integers), in the
    /// order of `timeseries.csv`'s columns (docs/OUTPUTS.md): the real-time loop copies them into
    /// its spool and the writer thread formats them, so the loop never formats a number.
    pub fn to_words(&self, out: &mut Vec<f64>) {
        let r = &self.reading;
        out.extend_from_slice(&[
            self.t_s,
            self.x_front_m,
            self.car_u[0],
            self.car_u[1],
            self.car_u[2],
            self.car_u[3],
            self.a_lc_m_s2,
            self.a_vc_m_s2,
            r.a_l,
            r.a_v,
            r.gap_z_min,
            r.gap_z_max,
            r.offset_y_min,
            r.offset_y_max,
            r.voltage_mean,
            r.current_mean,
            self.lateral_force_n,
            self.yaw_moment_nm,
            f64::from(u8::from(r.contact)),
            f64::from(self.step.iterations),
            self.step.residual_n,
            self.ug_support1_m,
        ]);
        for m in &self.spans {
            out.extend_from_slice(&[m.uz, m.az, m.uy, m.uy_rel, m.ay]);
        }
        for m in &self.modules {
            out.extend_from_slice(&m.words());
        }
    }
}

/// Words of a row before its spans.
pub const CAR_WORDS: usize = 22;

/// Accumulates the summary and, when asked, the time history's rows. Call
/// [`Observer::observe`] once before the first step and after every step.
pub struct Observer {
    vehicle: Option<VehicleSummary>,
    spans: Vec<SpanSummary>,
    solver: SolverSummary,
    iterations_total: u64,
    saturated_total: u64,
    record_spans: Vec<usize>,
    /// Every how many steps a row is taken, if rows are taken.
    every: Option<u64>,
    row: TimeRow,
    /// The module car: each module's extremes, the readings of now, and the body's vertical
    /// and pitch accelerations of every step for its Sperling index (reserved for the whole run
    /// at the start, so that observing never allocates).
    modules: Vec<ModuleSummary>,
    module_now: Vec<ModuleReading>,
    body_acc: Vec<(f64, f64)>,
}

impl Observer {
    /// `every`: take a time-history row every so many steps, or never.
    pub fn new(sim: &Simulation, every: Option<u64>) -> Self {
        let record_spans = sim.model().scenario.record_spans.clone();
        let modules = sim.module_car().map_or(0, |m| m.params().count);
        let extremes = ModuleSummary {
            gap_z_min: f64::INFINITY,
            gap_z_max: f64::NEG_INFINITY,
            ..ModuleSummary::default()
        };
        Self {
            modules: vec![extremes; modules],
            module_now: vec![ModuleReading::default(); modules],
            body_acc: Vec::with_capacity(if modules > 0 {
                sim.model().steps as usize + 1
            } else {
                0
            }),
            vehicle: None,
            spans: vec![SpanSummary::default(); sim.model().guideway.spans],
            solver: SolverSummary::default(),
            iterations_total: 0,
            saturated_total: 0,
            row: TimeRow {
                spans: vec![Midspan::default(); record_spans.len()],
                modules: vec![ModuleReading::default(); modules],
                ..TimeRow::default()
            },
            record_spans,
            every: every.map(|n| n.max(1)),
        }
    }

    /// Reads the simulation after a step (and once at the start); returns the time-history row
    /// when one is due.
    pub fn observe(&mut self, sim: &Simulation) -> Option<&TimeRow> {
        let step = sim.last_step();
        if sim.step_index() > 0 {
            self.solver.steps += 1;
            self.iterations_total += step.iterations as u64;
            self.solver.iterations_max = self.solver.iterations_max.max(step.iterations);
            self.solver.unconverged_steps += u64::from(!step.converged);
            self.solver.residual_max_n = self.solver.residual_max_n.max(step.residual_n);
            self.saturated_total += u64::from(step.saturated);
        }
        let reading = CarReading::of(sim);
        if let Some(r) = reading {
            let v = self.vehicle.get_or_insert(VehicleSummary {
                gap_z_min: f64::INFINITY,
                gap_z_max: f64::NEG_INFINITY,
                gap_y_min: f64::INFINITY,
                gap_y_max: f64::NEG_INFINITY,
                ..VehicleSummary::default()
            });
            v.a_l_max = v.a_l_max.max(r.a_l);
            v.a_v_max = v.a_v_max.max(r.a_v);
            v.gap_z_min = v.gap_z_min.min(r.gap_z_min);
            v.gap_z_max = v.gap_z_max.max(r.gap_z_max);
            v.gap_y_min = v.gap_y_min.min(r.offset_y_min);
            v.gap_y_max = v.gap_y_max.max(r.offset_y_max);
            if r.contact && !v.contact {
                v.contact = true;
                v.first_contact_s = Some(sim.time_s());
            }
            let t = sim.time_s();
            if v.non_finite_at_s.is_none() && !state_finite(sim) {
                v.non_finite_at_s = Some(t);
            }
            let h0 = sim.model().vehicle.gap_z0_m;
            let range = RAIL_RANGE_FACTOR * h0;
            let off_rail = r.gap_z_max > range
                || r.gap_z_min < -h0
                || r.offset_y_min < -range
                || r.offset_y_max > range;
            if v.left_rail_at_s.is_none() && off_rail {
                v.left_rail_at_s = Some(t);
            }
            let lethal = r.a_v.max(r.a_l) > UNSURVIVABLE_M_PER_S2;
            if v.unsurvivable_at_s.is_none() && lethal && !r.contact {
                v.unsurvivable_at_s = Some(t);
            }
        }
        if !self.modules.is_empty() {
            ModuleReading::all(sim, &mut self.module_now);
            for (s, r) in self.modules.iter_mut().zip(&self.module_now) {
                s.gap_z_min = s.gap_z_min.min(r.gap_z_min);
                s.gap_z_max = s.gap_z_max.max(r.gap_z_max);
                s.a_z_max = s.a_z_max.max(r.a_z_m_s2);
                s.a_y_max = s.a_y_max.max(r.a_y_m_s2.abs());
            }
            if sim.step_index() > 0 {
                let c = sim.car();
                self.body_acc.push((c.a[VERTICAL], c.a[PITCH]));
            }
        }
        let g = sim.guideway();
        // The others have no value this step (computed apart, see `finish`, or final).
        for &j in g.spans_in_view() {
            let (m, s) = (g.midspan(j), &mut self.spans[j]);
            s.uz_mid_max = s.uz_mid_max.max(m.uz.abs());
            s.az_mid_max = s.az_mid_max.max(m.az.abs());
            s.uy_mid_max = s.uy_mid_max.max(m.uy.abs());
            s.uy_rel_mid_max = s.uy_rel_mid_max.max(m.uy_rel.abs());
            s.ay_mid_max = s.ay_mid_max.max(m.ay.abs());
        }
        let due = self
            .every
            .is_some_and(|n| sim.step_index().is_multiple_of(n));
        if !due {
            return None;
        }
        self.fill_row(sim, reading, step);
        Some(&self.row)
    }

    fn fill_row(&mut self, sim: &Simulation, reading: Option<CarReading>, step: StepReport) {
        let car = sim.car();
        let (lateral_force_n, yaw_moment_nm) = sim.control_loads();
        let r = &mut self.row;
        r.t_s = sim.time_s();
        r.x_front_m = sim.model().magnet_x(0, sim.time_s());
        r.car_u = [car.u[LATERAL], car.u[YAW], car.u[VERTICAL], car.u[PITCH]];
        r.a_lc_m_s2 = car.a[LATERAL];
        r.a_vc_m_s2 = car.a[VERTICAL];
        r.reading = reading.unwrap_or(CarReading {
            gap_z_min: f64::NAN,
            gap_z_max: f64::NAN,
            offset_y_min: f64::NAN,
            offset_y_max: f64::NAN,
            ..CarReading::default()
        });
        r.lateral_force_n = lateral_force_n;
        r.yaw_moment_nm = yaw_moment_nm;
        r.step = step;
        r.ug_support1_m = sim.guideway().support_motion(0).disp_m;
        for (m, &j) in r.spans.iter_mut().zip(&self.record_spans) {
            *m = sim.guideway().midspan(j - 1);
        }
        r.modules.copy_from_slice(&self.module_now);
    }

    /// What the rows carry beyond the car.
    pub fn layout(&self) -> RowLayout {
        RowLayout {
            record_spans: self.record_spans.clone(),
            modules: self.modules.len(),
        }
    }

    /// The spans whose midspans the rows carry (1-based).
    pub fn record_spans(&self) -> &[usize] {
        &self.record_spans
    }

    /// The summary of everything observed.
    pub fn finish(self, sim: &Simulation) -> Summary {
        let mut solver = self.solver;
        if solver.steps > 0 {
            solver.iterations_mean = self.iterations_total as f64 / solver.steps as f64;
        }
        let mut vehicle = self.vehicle.unwrap_or(VehicleSummary {
            gap_z_min: f64::NAN,
            gap_z_max: f64::NAN,
            gap_y_min: f64::NAN,
            gap_y_max: f64::NAN,
            ..VehicleSummary::default()
        });
        let magnet_periods = solver.steps * sim.magnets().len() as u64;
        if magnet_periods > 0 {
            vehicle.saturated_fraction = self.saturated_total as f64 / magnet_periods as f64;
        }
        // What the loop did not step: the spans' lateral motion before the car and after it.
        let m = sim.model();
        let deferred = sim
            .guideway()
            .deferred_peaks(&m.ground, m.scenario.wave_speed);
        let spans = self
            .spans
            .into_iter()
            .zip(deferred)
            .enumerate()
            .map(|(j, (mut s, d))| {
                s.uy_mid_max = s.uy_mid_max.max(d.uy);
                s.uy_rel_mid_max = s.uy_rel_mid_max.max(d.uy_rel);
                s.ay_mid_max = s.ay_mid_max.max(d.ay);
                ((j + 1).to_string(), s)
            })
            .collect();
        if !self.modules.is_empty() {
            vehicle.sperling_wz = body_sperling(sim, &self.body_acc);
        }
        Summary {
            vehicle,
            spans,
            solver,
            duration_s: sim.time_s(),
            dt_s: sim.model().dt_s,
            modules: self.modules,
        }
    }
}

/// The body's W_z: the largest of its front end's, midpoint's and rear end's (the first and the
/// last magnet's offsets), from its heave and pitch accelerations.
fn body_sperling(sim: &Simulation, acc: &[(f64, f64)]) -> Option<f64> {
    let d = sim.offsets();
    let ends = [d[0], 0.0, d[d.len() - 1]];
    ends.iter()
        .filter_map(|&x| {
            let a: Vec<f64> = acc.iter().map(|(z, p)| z + x * p).collect();
            crate::ride::sperling_wz(&a, sim.model().dt_s)
        })
        .reduce(f64::max)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_row_has_its_word_count_and_keeps_every_value_exact() {
        let row = TimeRow {
            t_s: 1.25,
            car_u: [1e-3, -2e-4, 3e-5, f64::MIN_POSITIVE],
            reading: CarReading {
                gap_z_min: f64::NAN,
                contact: true,
                ..CarReading::default()
            },
            step: StepReport {
                iterations: 3,
                ..StepReport::default()
            },
            ug_support1_m: 2e-3,
            spans: vec![
                Midspan {
                    uy_rel: -0.0,
                    ay: 7.5,
                    ..Midspan::default()
                };
                2
            ],
            ..TimeRow::default()
        };
        let mut words = Vec::new();
        row.to_words(&mut words);
        assert_eq!(words.len(), TimeRow::word_count(2));
        assert_eq!(words[5].to_bits(), f64::MIN_POSITIVE.to_bits());
        assert!(words[10].is_nan());
        assert_eq!((words[18], words[19]), (1.0, 3.0));
        assert_eq!(words[CAR_WORDS + 3].to_bits(), (-0.0f64).to_bits());
        assert_eq!(words[CAR_WORDS + 5 + 4], 7.5);
    }
}
