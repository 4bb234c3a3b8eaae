//! `maglev-plant params`: the parameters the paper derives from its tables, with units.

use crate::cli::ParamsArgs;
use anyhow::Result;
use maglev_plant::model::Model;
use maglev_shared::params::{GainSet, GRAVITY_M_PER_S2};
use maglev_shared::scenario::{Scenario, VehicleKind};
use serde::Serialize;
use std::collections::BTreeMap;
use std::fmt::Write as _;

#[derive(Debug, Serialize)]
#[allow(non_snake_case)]
pub struct DerivedParams {
    pub vehicle: String,
    pub K: usize,
    pub M0: f64,
    pub p0: f64,
    pub I_T: f64,
    pub kappa0: f64,
    pub Gamma0: f64,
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
    pub Kp: f64,
    pub Ki: f64,
    /// Lateral LQR gains on (u, u̇), numerically from the Riccati equation and in closed form.
    pub lqr_gain: [f64; 2],
    pub lqr_gain_closed_form: [f64; 2],
    /// Roots (re, im) of Γ0 s³ + (Kp + R0 h_z0) s² + Ki s + 2 R0 ρ g: the heave loop (ρ = 1)
    /// and the pitch loop (ρ = M0 Σd_k² / (K I_T)).
    pub vertical_loop_poles: Vec<[f64; 2]>,
    pub pitch_ratio: f64,
    pub pitch_loop_poles: Vec<[f64; 2]>,
    /// Largest |z| (but the neutral z = 1 gap mode) of the sampled heave and pitch loops at the
    /// scenario's period (voltage held over each period): below 1 is stable.
    pub period_s: f64,
    pub sampled_heave_max_abs_z: f64,
    pub sampled_pitch_max_abs_z: f64,
    pub magnet_offsets_m: Vec<f64>,
    pub units: BTreeMap<&'static str, &'static str>,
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
        let psi = v.psi0() * (1.0 + c.psi_extra_ratio);
        let lqr = maglev_controller::lqr::LateralLqr::new(v.total_mass_kg(), psi, 1.0)?;
        let (g1, g2) = lqr.gains();
        let rho = maglev_controller::pitch_ratio(v);
        let poles_for = |ratio: f64| {
            maglev_controller::vertical_loop_poles(
                v.gamma0_hm,
                c.kp,
                c.ki,
                v.resistance_ohm,
                v.gap_z0_m,
                GRAVITY_M_PER_S2 * ratio,
            )
        };
        let sampled_max = |ratio: f64| {
            maglev_controller::sampled_vertical_loop_poles(
                v.gamma0_hm,
                c.kp,
                c.ki,
                v.resistance_ohm,
                v.gap_z0_m,
                GRAVITY_M_PER_S2 * ratio,
                m.dt_s,
            )
            .iter()
            .map(|z| z.norm())
            .filter(|n| (n - 1.0).abs() > 1e-9)
            .fold(0.0, f64::max)
        };
        let poles = poles_for(1.0);
        let as_pairs = |p: &[nalgebra::Complex<f64>]| p.iter().map(|p| [p.re, p.im]).collect();
        let force = maglev_plant::magnet::MagnetModel::new(v).force(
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
            ("period_s", "s"),
        ]
        .into_iter()
        .collect();
        Ok(Self {
            vehicle: scenario.vehicle.name().to_string(),
            K: v.magnets,
            M0: v.total_mass_kg(),
            p0: v.weight_n(),
            I_T: v.inertia_kgm2,
            kappa0: v.kappa0(),
            Gamma0: v.gamma0_hm,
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
            Kp: c.kp,
            Ki: c.ki,
            lqr_gain: [g1, g2],
            lqr_gain_closed_form: {
                let (c1, c2) =
                    maglev_controller::lqr::LateralLqr::closed_form_gains(v.total_mass_kg(), psi);
                [c1, c2]
            },
            vertical_loop_poles: as_pairs(&poles),
            pitch_ratio: rho,
            pitch_loop_poles: as_pairs(&poles_for(rho)),
            period_s: m.dt_s,
            sampled_heave_max_abs_z: sampled_max(1.0),
            sampled_pitch_max_abs_z: sampled_max(rho),
            magnet_offsets_m: (0..v.magnets).map(|k| v.magnet_offset_m(k)).collect(),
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
        vehicle: args.vehicle,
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
