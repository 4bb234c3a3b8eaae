//! What `maglev-plant params --car modules` adds: the module car's parameters, its body's modes
//! on the air springs (closed form, the modules held), each levitation loop's least-damped mode,
//! the modules' lateral mode and the magnet each loop is designed on (docs/MODEL.md §10).

use maglev_plant::analysis::LevitationLoop;
use maglev_plant::magnet::MagnetModel;
use maglev_plant::model::{self, Model};
use maglev_plant::modules::{Mode, ModuleParams};
use maglev_shared::params::AirSpring;
use nalgebra::Complex;
use serde::Serialize;
use std::collections::BTreeMap;

/// A mode: frequency (Hz) and damping ratio.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct ModeReport {
    pub frequency_hz: f64,
    pub damping_ratio: f64,
}

impl From<Mode> for ModeReport {
    fn from(m: Mode) -> Self {
        Self {
            frequency_hz: m.frequency_hz,
            damping_ratio: m.damping_ratio,
        }
    }
}

impl ModeReport {
    /// The mode of a continuous pole s.
    pub fn of_pole(s: Complex<f64>) -> Self {
        Self {
            frequency_hz: s.norm() / (2.0 * std::f64::consts::PI),
            damping_ratio: -s.re / s.norm(),
        }
    }
}

#[derive(Debug, Serialize)]
pub struct ModulesReport {
    pub modules: usize,
    pub magnets_per_module: usize,
    pub module_mass_kg: f64,
    pub module_pitch_inertia_kgm2: f64,
    pub body_mass_kg: f64,
    pub body_inertia_kgm2: f64,
    /// D_m (m, forward positive), front first.
    pub module_centres_m: Vec<f64>,
    /// One air spring (per module).
    pub air_spring: AirSpring,
    /// The body on the air springs with the modules held (closed form).
    pub body_modes: BTreeMap<&'static str, ModeReport>,
    /// Each levitation loop's least-damped mode, sampled at the run's period.
    pub loop_modes: BTreeMap<&'static str, ModeReport>,
    /// A module's lateral mode with the body held: guidance, its air spring and its share of the
    /// lateral law's gains.
    pub module_lateral: ModeReport,
    /// The magnet the design is made on: a module's mass per magnet, its share of the air
    /// spring's stiffness in the gap stiffness.
    pub design_mass_kg: f64,
    pub design_force_per_gap_n_per_m: f64,
    /// That magnet's open-loop poles (1/s): current held, voltage held.
    pub open_loop_poles: maglev_controller::ems::OpenLoopPoles,
}

impl ModulesReport {
    pub fn of(m: &Model, p: &ModuleParams, loops: &[LevitationLoop]) -> Self {
        let v = &m.vehicle;
        let design = model::module_magnet_plant(&m.scenario, v, p);
        let loop_modes = loops
            .iter()
            .filter_map(|l| {
                // A loop whose poles the eigen solver could not find has no least-damped mode
                // to show here.
                let z = l.significant_poles(m.dt_s).ok()?;
                let s = maglev_controller::sampled::as_continuous(&z, m.dt_s);
                let least = s
                    .into_iter()
                    .filter(|s| s.im.abs() > 1e-9)
                    .max_by(|a, b| (-a.re / a.norm()).total_cmp(&(-b.re / b.norm())).reverse())?;
                Some((l.mode.name(), ModeReport::of_pole(least)))
            })
            .collect();
        Self {
            modules: p.count,
            magnets_per_module: p.per_module,
            module_mass_kg: p.module_mass_kg,
            module_pitch_inertia_kgm2: p.module_inertia_kgm2,
            body_mass_kg: p.body_mass_kg,
            body_inertia_kgm2: p.body_inertia_kgm2,
            module_centres_m: p.centre_m.clone(),
            air_spring: p.spring,
            body_modes: p
                .body_modes()
                .into_iter()
                .map(|(k, mode)| (k, mode.into()))
                .collect(),
            loop_modes,
            module_lateral: module_lateral(m, p),
            design_mass_kg: design.mass_kg,
            design_force_per_gap_n_per_m: design.force_per_gap,
            open_loop_poles: design.open_loop_poles(),
        }
    }
}

/// A module's lateral mode, the body held: its magnets' restoring guidance (by a central
/// difference of the force law), its air spring and its magnets' shares (n/K) of the lateral
/// law's stiffness and damping.
fn module_lateral(m: &Model, p: &ModuleParams) -> ModeReport {
    let v = &m.vehicle;
    let magnet = MagnetModel::new(v, m.scenario.model);
    let h = 1e-6;
    let force = |y: f64| magnet.force(v.gamma_z0(), v.gap_z0_m, 0.0, y).y_n;
    let guidance = -(force(v.gap_y0_m + h) - force(v.gap_y0_m - h)) / (2.0 * h);
    let share = p.per_module as f64 / v.magnets as f64;
    let s = m.setup.expect("a controlled car");
    let k =
        p.per_module as f64 * guidance + p.spring.lateral_n_per_m + share * s.lateral_gain_n_per_m;
    let c = p.spring.lateral_n_s_per_m + share * s.lateral_rate_gain_n_s_per_m;
    let omega = (k / p.module_mass_kg).sqrt();
    ModeReport {
        frequency_hz: omega / (2.0 * std::f64::consts::PI),
        damping_ratio: c / (2.0 * (k * p.module_mass_kg).sqrt()),
    }
}
