//! `maglev-plant params`: the parameters the paper derives from its tables, the gains the plant
//! computes, and the levitation loops' poles and margins (docs/MODEL.md §3.5, §7), with units.

use crate::cli::ParamsArgs;
use anyhow::{Context, Result};
use maglev_controller::eigen::EigenError;
use maglev_controller::ems::OpenLoopPoles;
use maglev_plant::analysis::{self, LevitationLoop};
use maglev_plant::model::Model;
use maglev_shared::messages::ControllerSetup;
use maglev_shared::params::{GainSet, ModelKind, GRAVITY_M_PER_S2};
use maglev_shared::scenario::{Scenario, VehicleKind};
use nalgebra::Complex;
use serde::Serialize;
use std::collections::BTreeMap;
use std::fmt::Write as _;

/// Poles as (re, im) pairs.
type Pairs = Vec<[f64; 2]>;

/// A switching pattern as the fault grammar writes it (`jitter@A-B:J:1,0,0`).
pub fn pattern_text(bits: &[u8]) -> String {
    bits.iter()
        .map(|b| b.to_string())
        .collect::<Vec<_>>()
        .join(",")
}

fn pairs(p: &[Complex<f64>]) -> Pairs {
    p.iter().map(|p| [p.re, p.im]).collect()
}

/// One closed levitation loop: its poles and margins at the run's period.
#[derive(Debug, Serialize)]
pub struct LoopReport {
    /// The gains acting continuously (1/s).
    pub continuous: Pairs,
    /// Sampled at the period: z, and s = ln z / T (1/s).
    pub sampled_z: Pairs,
    pub sampled_s: Pairs,
    pub max_abs_z: f64,
    /// Largest added transport delay with every sampled pole inside the unit circle (s).
    pub delay_margin_s: Option<f64>,
    /// Largest jitter J with no switching pattern of delays in [0, J] destabilising the loop
    /// (s; docs/MODEL.md §8.4), and the worst pattern just past it (1 = a delay of J, 0 = none,
    /// repeating).
    pub jitter_worst_margin_s: Option<f64>,
    pub jitter_worst_pattern: Option<String>,
    /// Longest period at which these gains stay stable (s).
    pub max_stable_period_s: Option<f64>,
    /// Smallest phase margin (deg) and its crossover (rad/s).
    pub phase_margin_deg: Option<f64>,
    pub crossover_rad_per_s: Option<f64>,
}

impl LoopReport {
    fn of(l: &LevitationLoop, period_s: f64) -> Result<Self, EigenError> {
        let z = l.significant_poles(period_s)?;
        let pm = l.phase_margin(period_s);
        let worst = l.worst_jitter_margin(period_s)?;
        Ok(Self {
            continuous: pairs(&l.continuous_poles(period_s)?),
            sampled_s: pairs(&maglev_controller::sampled::as_continuous(&z, period_s)),
            sampled_z: pairs(&z),
            max_abs_z: l.max_abs(period_s, 0.0)?,
            delay_margin_s: l.delay_margin(period_s)?,
            jitter_worst_margin_s: worst.as_ref().map(|w| w.0),
            jitter_worst_pattern: worst.map(|w| pattern_text(&w.1.pattern)),
            max_stable_period_s: l.period_limit(period_s)?,
            phase_margin_deg: pm.map(|p| p.1),
            crossover_rad_per_s: pm.map(|p| p.0),
        })
    }
}

#[derive(Debug, Serialize)]
#[allow(non_snake_case)]
pub struct DerivedParams {
    pub model: &'static str,
    pub vehicle: String,
    pub K: usize,
    pub M0: f64,
    pub p0: f64,
    pub I_T: f64,
    pub kappa0: f64,
    /// Γ0 of Eq. 30 (H·m), also as `gamma0_hm`.
    pub Gamma0: f64,
    pub gamma0_hm: f64,
    pub two_kappa0: f64,
    pub Psi0: f64,
    pub psi: f64,
    pub Upsilon0: f64,
    pub gamma_z0: f64,
    pub chi0: f64,
    pub V0: f64,
    pub G_z0: f64,
    pub G_y0: f64,
    pub f_v1: f64,
    pub f_L1: f64,
    /// Lateral LQR gains on (u, u̇), numerically from the Riccati equation and in closed form.
    pub lqr_gain: [f64; 2],
    pub lqr_gain_closed_form: [f64; 2],
    pub pitch_ratio: f64,
    pub period_s: f64,
    pub magnet_offsets_m: Vec<f64>,
    /// The gain sheet the plant sends the controller (`ControllerSetup`).
    pub gains: BTreeMap<&'static str, f64>,
    /// The closed levitation loops, heave and pitch.
    pub levitation_poles: BTreeMap<&'static str, LoopReport>,
    /// The car's: the smaller of heave's and pitch's.
    pub max_stable_period_s: Option<f64>,
    pub delay_margin_s: Option<f64>,
    pub jitter_worst_margin_s: Option<f64>,
    pub phase_margin_deg: Option<f64>,
    /// `paper`: K_p, K_i and the roots of Γ0 s³ + (Kp + R0 h_z0) s² + Ki s + 2 R0 ρ g for heave
    /// (ρ = 1) and pitch; the sampled loops' largest |z| but the neutral z = 1.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub Kp: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub Ki: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub vertical_loop_poles: Option<Pairs>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pitch_loop_poles: Option<Pairs>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sampled_heave_max_abs_z: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sampled_pitch_max_abs_z: Option<f64>,
    /// `ems`: the unstable pole of one magnet of mass M0/K with its current held and with its
    /// voltage held (1/s).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub open_loop_poles: Option<OpenLoopPoles>,
    /// `--car modules`: the modules, the body's modes, each loop's mode (docs/MODEL.md §10).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub modules: Option<crate::module_params::ModulesReport>,
    pub units: BTreeMap<&'static str, &'static str>,
}

fn gain_sheet(s: &ControllerSetup) -> BTreeMap<&'static str, f64> {
    [
        ("kp", s.kp),
        ("ki", s.ki),
        ("k_gap_v_per_m", s.k_gap_v_per_m),
        ("k_gap_rate_v_s_per_m", s.k_gap_rate_v_s_per_m),
        ("k_flux_v_m_per_a", s.k_flux_v_m_per_a),
        ("k_integral_v_per_m_s", s.k_integral_v_per_m_s),
        ("lateral_static_n", s.lateral_static_n),
        ("lateral_gain_n_per_m", s.lateral_gain_n_per_m),
        ("lateral_rate_gain_n_s_per_m", s.lateral_rate_gain_n_s_per_m),
        ("yaw_scale_m", s.yaw_scale_m),
        ("yaw_gain", s.yaw_gain),
        ("yaw_rate_gain", s.yaw_rate_gain),
    ]
    .into_iter()
    .collect()
}

fn min_of(values: impl Iterator<Item = Option<f64>>) -> Option<f64> {
    values
        .flatten()
        .fold(None, |m, v| Some(m.map_or(v, |m: f64| m.min(v))))
}

impl DerivedParams {
    pub fn of(scenario: &Scenario) -> Result<Self> {
        let s = Scenario {
            seismic: false,
            irregularity: false,
            ..scenario.clone()
        };
        let m = Model::build(&s)?;
        let v = &m.vehicle;
        let c = &m.control;
        let setup = m
            .controller_setup()
            .ok_or_else(|| anyhow::anyhow!("params describes a controlled car"))?;
        let psi = v.psi0() * (1.0 + c.psi_extra_ratio);
        let (g1, g2) = (
            setup.lateral_gain_n_per_m,
            setup.lateral_rate_gain_n_s_per_m,
        );
        let rho = analysis::pitch_ratio(&m);
        let loops = analysis::levitation_loops(&m);
        let reports = loops
            .iter()
            .map(|l| Ok((l.mode.name(), LoopReport::of(l, m.dt_s)?)))
            .collect::<Result<Vec<(&'static str, LoopReport)>, EigenError>>()
            .context("the levitation loops cannot be analysed")?;
        let paper = m.scenario.model == ModelKind::Paper;
        let cubic = |ratio: f64| -> Result<Pairs> {
            Ok(pairs(
                &maglev_controller::vertical_loop_poles(
                    v.gamma0_hm,
                    c.kp,
                    c.ki,
                    v.resistance_ohm,
                    v.gap_z0_m,
                    GRAVITY_M_PER_S2 * ratio,
                )
                .context("the vertical loop's characteristic polynomial cannot be solved")?,
            ))
        };
        let force = maglev_plant::magnet::MagnetModel::new(v, m.scenario.model).force(
            v.gamma_z0(),
            v.gap_z0_m,
            0.0,
            v.gap_y0_m,
        );
        let units = [
            ("M0", "kg"),
            ("p0", "N"),
            ("I_T", "kg·m²"),
            ("kappa0", "H·m"),
            ("Gamma0", "H·m"),
            ("gamma0_hm", "H·m"),
            ("two_kappa0", "H·m"),
            ("Psi0", "N/m"),
            ("psi", "N/m"),
            ("Upsilon0", "N"),
            ("gamma_z0", "A/m"),
            ("V0", "V"),
            ("G_z0", "N"),
            ("G_y0", "N"),
            ("f_v1", "Hz"),
            ("f_L1", "Hz"),
            ("Kp", "V/(A/m)"),
            ("Ki", "V/(A/m·s)"),
            ("lqr_gain", "N/m, N·s/m"),
            ("vertical_loop_poles", "1/s"),
            ("pitch_loop_poles", "1/s"),
            ("open_loop_poles", "1/s"),
            ("levitation_poles", "1/s (z: 1)"),
            ("period_s", "s"),
            ("max_stable_period_s", "s"),
            ("delay_margin_s", "s"),
            ("jitter_worst_margin_s", "s"),
            ("phase_margin_deg", "°"),
        ]
        .into_iter()
        .collect();
        Ok(Self {
            model: m.scenario.model.name(),
            vehicle: scenario.vehicle.name().to_string(),
            K: v.magnets,
            M0: v.total_mass_kg(),
            p0: v.weight_n(),
            I_T: v.inertia_kgm2,
            kappa0: v.kappa0(),
            Gamma0: v.gamma0_hm,
            gamma0_hm: v.gamma0_hm,
            two_kappa0: 2.0 * v.kappa0(),
            Psi0: v.psi0(),
            psi: v.psi0() * c.psi_extra_ratio,
            Upsilon0: v.upsilon0(),
            gamma_z0: v.gamma_z0(),
            chi0: v.chi0(),
            V0: v.voltage0_v(),
            G_z0: force.z_n,
            G_y0: force.y_n,
            f_v1: m.guideway.f_v1_hz(),
            f_L1: m.guideway.f_l1_hz(),
            lqr_gain: [g1, g2],
            lqr_gain_closed_form: {
                let (c1, c2) =
                    maglev_controller::lqr::LateralLqr::closed_form_gains(v.total_mass_kg(), psi);
                [c1, c2]
            },
            pitch_ratio: rho,
            period_s: m.dt_s,
            magnet_offsets_m: (0..v.magnets).map(|k| v.magnet_offset_m(k)).collect(),
            gains: gain_sheet(&setup),
            max_stable_period_s: min_of(reports.iter().map(|r| r.1.max_stable_period_s)),
            delay_margin_s: min_of(reports.iter().map(|r| r.1.delay_margin_s)),
            jitter_worst_margin_s: min_of(reports.iter().map(|r| r.1.jitter_worst_margin_s)),
            phase_margin_deg: min_of(reports.iter().map(|r| r.1.phase_margin_deg)),
            levitation_poles: reports.into_iter().collect(),
            Kp: paper.then_some(c.kp),
            Ki: paper.then_some(c.ki),
            vertical_loop_poles: paper.then(|| cubic(1.0)).transpose()?,
            pitch_loop_poles: paper.then(|| cubic(rho)).transpose()?,
            sampled_heave_max_abs_z: paper.then(|| loops[0].max_abs(m.dt_s, 0.0)).transpose()?,
            sampled_pitch_max_abs_z: paper.then(|| loops[1].max_abs(m.dt_s, 0.0)).transpose()?,
            modules: m
                .modules
                .as_ref()
                .map(|p| crate::module_params::ModulesReport::of(&m, p, &loops)),
            open_loop_poles: (!paper).then(|| {
                m.magnet_plant(v.total_mass_kg() / v.magnets as f64)
                    .open_loop_poles()
            }),
            units,
        })
    }

    pub fn table(&self) -> String {
        let value = serde_json::to_value(self).expect("serialisable");
        let mut out = String::new();
        if let serde_json::Value::Object(map) = value {
            for (k, v) in map {
                if k == "units" {
                    continue;
                }
                let unit = self.units.get(k.as_str()).copied().unwrap_or("");
                let _ = writeln!(out, "{k:<24} {v} {unit}");
            }
        }
        out
    }
}

pub fn run(args: ParamsArgs) -> Result<()> {
    let scenario = Scenario {
        model: args.model.unwrap_or_default(),
        vehicle: args.vehicle,
        car: args.car,
        magnets: args.magnets,
        gamma0_hm: args.gamma0,
        gains: args.gains.unwrap_or(GainSet::Paper),
        dt_s: args.dt,
        ..Scenario::default()
    };
    if !matches!(args.vehicle, VehicleKind::Mg1 | VehicleKind::Mg2) {
        anyhow::bail!("params describes a magnet-borne car: use --vehicle mg1 or mg2");
    }
    scenario.validate()?;
    let report = DerivedParams::of(&scenario)?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print!("{}", report.table());
    }
    Ok(())
}
