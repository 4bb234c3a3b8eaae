//! Reading a simulation as it runs: the maxima of `summary.json` and the rows of
//! `timeseries.csv`. Kept apart from the step so that the physics never depends on what is
//! recorded.

use crate::car::{LATERAL, PITCH, VERTICAL, YAW};
use crate::simulation::Simulation;
use maglev_shared::report::{SolverSummary, SpanSummary, Summary, VehicleSummary};
use maglev_shared::scenario::VehicleKind;
use std::io::{self, Write};

/// The columns of `timeseries.csv`, documented in docs/OUTPUTS.md. Span columns follow, five
/// per recorded span j: `span{j}_uz_mid_m, span{j}_az_mid_m_s2, span{j}_uy_mid_m,
/// span{j}_uy_rel_mid_m, span{j}_ay_mid_m_s2`.
pub const CAR_COLUMNS: &[&str] = &[
    "t_s",
    "x_front_m",
    "u_lc_m",
    "theta_z_rad",
    "u_vc_m",
    "theta_y_rad",
    "a_lc_m_s2",
    "a_vc_m_s2",
    "a_l_m_s2",
    "a_v_m_s2",
    "gap_z_min_m",
    "gap_z_max_m",
    "offset_y_min_m",
    "offset_y_max_m",
    "voltage_mean_v",
    "current_mean_a",
    "lateral_force_n",
    "yaw_moment_nm",
    "contact",
    "iterations",
    "residual_n",
    "ug_support1_m",
];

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
            r.contact |= m.gap_z_m <= 0.0;
        }
        let k = magnets.len() as f64;
        r.voltage_mean /= k;
        r.current_mean /= k;
        Some(r)
    }
}

/// Accumulates the summary and, optionally, writes the time history.
pub struct Observer<W: Write> {
    vehicle: Option<VehicleSummary>,
    spans: Vec<SpanSummary>,
    solver: SolverSummary,
    iterations_total: u64,
    record_spans: Vec<usize>,
    csv: Option<W>,
    every: u64,
    line: String,
}

impl<W: Write> Observer<W> {
    /// `csv`: where to write `timeseries.csv` (every `every`-th step), or `None`.
    pub fn new(sim: &Simulation, csv: Option<W>, every: u64) -> io::Result<Self> {
        let spans = sim.model().guideway.spans;
        let mut obs = Self {
            vehicle: None,
            spans: vec![SpanSummary::default(); spans],
            solver: SolverSummary::default(),
            iterations_total: 0,
            record_spans: sim.model().scenario.record_spans.clone(),
            csv,
            every: every.max(1),
            line: String::with_capacity(1024),
        };
        if let Some(w) = obs.csv.as_mut() {
            let mut header = CAR_COLUMNS.join(",");
            for j in &obs.record_spans {
                for q in [
                    "uz_mid_m",
                    "az_mid_m_s2",
                    "uy_mid_m",
                    "uy_rel_mid_m",
                    "ay_mid_m_s2",
                ] {
                    header.push_str(&format!(",span{j}_{q}"));
                }
            }
            writeln!(w, "{header}")?;
        }
        obs.observe(sim)?;
        Ok(obs)
    }

    /// Reads the simulation after a step (and once at the start).
    pub fn observe(&mut self, sim: &Simulation) -> io::Result<()> {
        let step = sim.last_step();
        if sim.step_index() > 0 {
            self.solver.steps += 1;
            self.iterations_total += step.iterations as u64;
            self.solver.iterations_max = self.solver.iterations_max.max(step.iterations);
            self.solver.unconverged_steps += u64::from(!step.converged);
            self.solver.residual_max_n = self.solver.residual_max_n.max(step.residual_n);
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
        }
        let g = sim.guideway();
        for (j, s) in self.spans.iter_mut().enumerate() {
            let m = g.midspan(j);
            s.uz_mid_max = s.uz_mid_max.max(m.uz.abs());
            s.az_mid_max = s.az_mid_max.max(m.az.abs());
            s.uy_mid_max = s.uy_mid_max.max(m.uy.abs());
            s.uy_rel_mid_max = s.uy_rel_mid_max.max(m.uy_rel.abs());
            s.ay_mid_max = s.ay_mid_max.max(m.ay.abs());
        }
        if self.csv.is_some() && sim.step_index().is_multiple_of(self.every) {
            self.write_row(sim, reading, step)?;
        }
        Ok(())
    }

    fn write_row(
        &mut self,
        sim: &Simulation,
        r: Option<CarReading>,
        step: crate::simulation::StepReport,
    ) -> io::Result<()> {
        use std::fmt::Write as _;
        let car = sim.car();
        let r = r.unwrap_or(CarReading {
            gap_z_min: f64::NAN,
            gap_z_max: f64::NAN,
            offset_y_min: f64::NAN,
            offset_y_max: f64::NAN,
            ..CarReading::default()
        });
        let (lat_force, yaw_moment) = sim.control_loads();
        let line = &mut self.line;
        line.clear();
        let _ = write!(
            line,
            "{},{},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{},{},{},{},{},{},{:e},{:e}",
            sim.time_s(),
            sim.model().magnet_x(0, sim.time_s()),
            car.u[LATERAL],
            car.u[YAW],
            car.u[VERTICAL],
            car.u[PITCH],
            car.a[LATERAL],
            car.a[VERTICAL],
            r.a_l,
            r.a_v,
            r.gap_z_min,
            r.gap_z_max,
            r.offset_y_min,
            r.offset_y_max,
            r.voltage_mean,
            r.current_mean,
            lat_force,
            yaw_moment,
            u8::from(r.contact),
            step.iterations,
            step.residual_n,
            sim.guideway().support_motion(0).disp_m,
        );
        for &j in &self.record_spans {
            let m = sim.guideway().midspan(j - 1);
            let _ = write!(
                line,
                ",{:e},{:e},{:e},{:e},{:e}",
                m.uz, m.az, m.uy, m.uy_rel, m.ay
            );
        }
        line.push('\n');
        if let Some(w) = self.csv.as_mut() {
            w.write_all(line.as_bytes())?;
        }
        Ok(())
    }

    /// The summary, and the CSV writer back for flushing.
    pub fn finish(self, sim: &Simulation) -> (Summary, Option<W>) {
        let mut solver = self.solver;
        if solver.steps > 0 {
            solver.iterations_mean = self.iterations_total as f64 / solver.steps as f64;
        }
        let vehicle = self.vehicle.unwrap_or(VehicleSummary {
            gap_z_min: f64::NAN,
            gap_z_max: f64::NAN,
            gap_y_min: f64::NAN,
            gap_y_max: f64::NAN,
            ..VehicleSummary::default()
        });
        let spans = self
            .spans
            .into_iter()
            .enumerate()
            .map(|(j, s)| ((j + 1).to_string(), s))
            .collect();
        (
            Summary {
                vehicle,
                spans,
                solver,
                duration_s: sim.time_s(),
                dt_s: sim.model().dt_s,
            },
            self.csv,
        )
    }
}
