//! What a period leaves behind besides the physics: its trace (phase stamps, flags, whether a
//! fault is to blame for a miss), and the telemetry sample the plant publishes from it for
//! onlookers ([`maglev_shared::telemetry`]), filled in place after the step.

use maglev_plant::magnet::{Geometry, MagnetModel};
use maglev_plant::model::Model;
use maglev_plant::observe::CarReading;
use maglev_plant::simulation::Simulation;
use maglev_shared::telemetry::{PeriodPhases, Telemetry};

/// One period's trace, reset at its start.
#[derive(Debug, Clone, Copy, Default)]
pub struct Trace {
    pub phases: PeriodPhases,
    /// `FLAG_*` bits.
    pub flags: u32,
    /// A miss of this period is a fault's or a lost controller's doing (the plant knows).
    pub faulted: bool,
}

impl Trace {
    pub fn starting(scheduled_ns: u64) -> Self {
        Self {
            phases: PeriodPhases {
                scheduled_ns,
                ..PeriodPhases::default()
            },
            ..Self::default()
        }
    }

    pub fn set(&mut self, flag: u32) {
        self.flags |= flag;
    }

    pub fn has(&self, flag: u32) -> bool {
        self.flags & flag != 0
    }
}

/// A telemetry sample with the run's constants in place.
pub fn for_run(model: &Model, period_ns: u64) -> Telemetry {
    let magnet = MagnetModel::new(&model.vehicle, model.scenario.model);
    Telemetry {
        period_ns,
        gap_z0_m: model.vehicle.gap_z0_m,
        gap_band_m: model.default_gap_band_m(),
        landing_gap_m: match magnet.geometry {
            Geometry::Attractive => magnet.landing_gap_m,
            Geometry::Printed => 0.0,
        },
        supply_limit_v: model.control.supply_limit_v,
        magnets: model.vehicle.magnets as u32,
        ..Telemetry::default()
    }
}

/// Fills the sample's physical part from the simulation after the period's step.
pub fn fill_physics(t: &mut Telemetry, sim: &Simulation, reading: Option<&CarReading>) {
    use maglev_plant::car::{LATERAL, PITCH, VERTICAL, YAW};
    t.t_sim_s = sim.time_s();
    let car = sim.car();
    let (lateral_force_n, yaw_moment_nm) = sim.control_loads();
    t.car.x_front_m = sim.model().magnet_x(0, sim.time_s());
    t.car.a_l_m_s2 = reading.map_or(f64::NAN, |r| r.a_l);
    t.car.a_v_m_s2 = reading.map_or(f64::NAN, |r| r.a_v);
    t.car.lateral_m = car.u[LATERAL];
    t.car.yaw_rad = car.u[YAW];
    t.car.vertical_m = car.u[VERTICAL];
    t.car.pitch_rad = car.u[PITCH];
    t.car.lateral_force_n = lateral_force_n;
    t.car.yaw_moment_nm = yaw_moment_nm;
    for (k, m) in sim.magnets().iter().enumerate().take(t.gap_z_m.len()) {
        t.gap_z_m[k] = m.gap_z_m;
        t.gap_z_rate_m_per_s[k] = m.gap_z_rate;
        t.current_a[k] = MagnetModel::current(m.gamma, m.gap_z_m);
        t.voltage_v[k] = m.voltage_v;
    }
}
