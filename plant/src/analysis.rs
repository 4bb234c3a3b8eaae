//! The levitation loops of a model, linearised: heave and pitch of the rigid car under its
//! levitation law, as sampled loops ([`maglev_controller::sampled`]) whose poles, delay margin,
//! phase margin and period limit `maglev-plant params` prints and the margins predict from.
//!
//! - `paper`: one magnet of mass M0/K (heave) or I_T/Σd_k² (pitch, i.e. g → ρg) under the PI on
//!   γ; states (γ0 u, γ0 u̇, δγ), the printed gap sign (docs/MODEL.md §3.5). The loop floats at any
//!   gap (a neutral z = 1), which the analyses leave out.
//! - `ems`: the linearised attractive magnet of the same masses under the EMS gains
//!   ([`maglev_controller::ems`]), integrating the gap error.

use crate::model::Model;
use crate::modules::ModuleParams;
use maglev_controller::design::ems_gains;
use maglev_controller::eigen::EigenError;
use maglev_controller::ems::MagnetPlant;
use maglev_controller::sampled::{self, Feedback, Plant};
use maglev_shared::messages::ControllerSetup;
use maglev_shared::params::{ModelKind, GRAVITY_M_PER_S2};
use nalgebra::{Complex, DMatrix, DVector};

/// Which rigid-body mode of the car a loop is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    Heave,
    Pitch,
    /// The module car (docs/MODEL.md §10.4): a module's heave under a body that does not move
    /// (the modules' heave patterns the body does not see), its pitch (free: the spring sits at
    /// its centre), and the modules' heave with the body's bounce and with its pitch.
    ModuleHeave,
    ModulePitch,
    Bounce,
    BodyPitch,
}

impl Mode {
    pub fn name(self) -> &'static str {
        match self {
            Self::Heave => "heave",
            Self::Pitch => "pitch",
            Self::ModuleHeave => "module_heave",
            Self::ModulePitch => "module_pitch",
            Self::Bounce => "bounce",
            Self::BodyPitch => "body_pitch",
        }
    }
}

/// How the controller's gains look at a given sampling period.
#[derive(Debug, Clone)]
enum Gains {
    /// The PI's continuous gains: its discrete feedback depends on the period.
    Pi { kp: f64, ki: f64 },
    /// Discrete gains, fixed (designed at one period).
    Fixed(Feedback),
}

/// One levitation loop of a model.
#[derive(Debug, Clone)]
pub struct LevitationLoop {
    pub mode: Mode,
    pub plant: Plant,
    gains: Gains,
    /// The loop floats at any gap (the paper's PI on γ): leave z = 1 out.
    pub neutral: bool,
}

impl LevitationLoop {
    /// The controller's discrete feedback at `period_s`.
    pub fn feedback(&self, period_s: f64) -> Feedback {
        match &self.gains {
            // e_n = −δγ_n, S_n = S_{n−1} + e_n T, V = Kp e_n + Ki S_n, with c_n = S_{n−1}.
            Gains::Pi { kp, ki } => Feedback {
                kx: DVector::from_vec(vec![0.0, 0.0, kp + ki * period_s]),
                kc: -ki,
                c: DVector::from_vec(vec![0.0, 0.0, -1.0]),
            },
            Gains::Fixed(f) => f.clone(),
        }
    }

    /// Sampled poles z at `period_s` with an added transport delay.
    pub fn poles(&self, period_s: f64, delay_s: f64) -> Result<Vec<Complex<f64>>, EigenError> {
        sampled::poles(&self.plant, &self.feedback(period_s), period_s, delay_s)
    }

    /// Largest |z| (but a neutral mode) at `period_s` with an added delay.
    pub fn max_abs(&self, period_s: f64, delay_s: f64) -> Result<f64, EigenError> {
        sampled::max_abs(
            &self.plant,
            &self.feedback(period_s),
            period_s,
            delay_s,
            self.neutral,
        )
    }

    /// The sampled poles that matter: without the inputs in flight (z = 0, found within 1e-6)
    /// and the neutral mode.
    pub fn significant_poles(&self, period_s: f64) -> Result<Vec<Complex<f64>>, EigenError> {
        Ok(self
            .poles(period_s, 0.0)?
            .into_iter()
            .filter(|z| z.norm() > 1e-6)
            .filter(|z| !(self.neutral && (*z - Complex::new(1.0, 0.0)).norm() < 1e-7))
            .collect())
    }

    /// The poles of the gains acting continuously.
    pub fn continuous_poles(&self, period_s: f64) -> Result<Vec<Complex<f64>>, EigenError> {
        Ok(
            sampled::continuous_poles(&self.plant, &self.feedback(period_s))?
                .into_iter()
                .filter(|s| !(self.neutral && s.norm() < 1e-9))
                .collect(),
        )
    }

    /// The largest added delay the loop stays stable with at `period_s` (s), up to 1 s (or
    /// [`sampled::MAX_DELAY_PERIODS`] periods).
    pub fn delay_margin(&self, period_s: f64) -> Result<Option<f64>, EigenError> {
        sampled::delay_margin(
            &self.plant,
            &self.feedback(period_s),
            period_s,
            self.neutral,
            1.0,
        )
    }

    /// The largest jitter J the loop takes at `period_s` whatever the pattern of its delays in
    /// [0, J], as far as the switching patterns of [`maglev_controller::worst_jitter`] find
    /// (s), with the worst pattern just past it; up to 1 s (or
    /// [`sampled::MAX_DELAY_PERIODS`] periods).
    pub fn worst_jitter_margin(
        &self,
        period_s: f64,
    ) -> Result<Option<(f64, maglev_controller::worst_jitter::Worst)>, EigenError> {
        maglev_controller::worst_jitter::worst_case_margin(
            &self.plant,
            &self.feedback(period_s),
            period_s,
            maglev_controller::worst_jitter::MAX_PATTERN,
            self.neutral,
            sampled::delay_limit(period_s, 1.0),
            self.delay_margin(period_s)?,
        )
    }

    /// The longest period the loop stays stable at with its gains (s).
    pub fn period_limit(&self, period_s: f64) -> Result<Option<f64>, EigenError> {
        match &self.gains {
            Gains::Fixed(f) => sampled::period_limit(&self.plant, f, period_s, self.neutral),
            Gains::Pi { .. } => {
                // The PI's discrete gains follow the period: scan with them.
                let stable = |t: f64| Ok(self.max_abs(t, 0.0)? < 1.0);
                let mut lo = period_s;
                for i in 1..=2000 {
                    let t = period_s * (1.0 + 0.01 * i as f64);
                    if !stable(t)? {
                        return sampled::bisect(lo, t, 1e-6, stable).map(Some);
                    }
                    lo = t;
                }
                Ok(None)
            }
        }
    }

    /// (ω rad/s, degrees) of the smallest phase margin at `period_s`.
    pub fn phase_margin(&self, period_s: f64) -> Option<(f64, f64)> {
        sampled::phase_margin(&self.plant, &self.feedback(period_s), period_s)
    }
}

/// An unstable levitation loop: which, its worst pole, and the longest period that would do.
#[derive(Debug, Clone, PartialEq)]
pub struct Instability {
    pub mode: Mode,
    /// The largest-modulus pole, or `None` when the gains make the loop's matrix non-finite.
    pub pole: Option<Complex<f64>>,
    /// `paper`: the longest period at which these gains are stable; `ems`: the longest period at
    /// which the per-magnet design still stabilises the car (both modes). `None` if unknown.
    pub longest_period_s: Option<f64>,
}

/// The first levitation loop of `model` that is unstable at its own period, if any.
/// An error if the loops' eigenvalues cannot be computed (a matrix of absurd scale).
pub fn instability(model: &Model) -> Result<Option<Instability>, EigenError> {
    let t = model.dt_s;
    let loops = levitation_loops(model);
    let mut bad = None;
    for l in &loops {
        if l.max_abs(t, 0.0)? >= 1.0 {
            bad = Some(l);
            break;
        }
    }
    let Some(bad) = bad else {
        return Ok(None);
    };
    // A matrix too wild for its poles still names the unstable loop.
    let pole = bad
        .significant_poles(t)
        .unwrap_or_default()
        .into_iter()
        .filter(|z| z.norm().is_finite())
        .max_by(|a, b| a.norm().total_cmp(&b.norm()))
        .filter(|z| z.norm() >= 1.0);
    let longest_period_s = match model.scenario.model {
        ModelKind::Paper => min_period_limit(&loops, t)?,
        ModelKind::Ems => ems_design_limit(model)?,
    };
    Ok(Some(Instability {
        mode: bad.mode,
        pole,
        longest_period_s,
    }))
}

fn min_period_limit(loops: &[LevitationLoop], t: f64) -> Result<Option<f64>, EigenError> {
    // Scan down from the period for a stable one, then take the loops' limits from there.
    let mut start = t;
    loop {
        let mut stable = true;
        for l in loops {
            stable &= l.max_abs(start, 0.0)? < 1.0;
        }
        if stable {
            break;
        }
        start *= 0.9;
        if start < 1e-7 {
            return Ok(None);
        }
    }
    let mut limit: Option<f64> = None;
    for l in loops {
        if let Some(p) = l.period_limit(start)? {
            limit = Some(limit.map_or(p, |q| q.min(p)));
        }
    }
    Ok(limit)
}

/// The longest period at which the EMS per-magnet design, redone at that period, stabilises
/// both the heave and the pitch loop of the car (s); `None` past 0.2 s or if none is stable.
pub fn ems_design_limit(model: &Model) -> Result<Option<f64>, EigenError> {
    let stable_at = |t: f64| -> Result<bool, EigenError> {
        let mut scenario = model.scenario.clone();
        scenario.dt_s = t;
        scenario.design_period_s = None;
        scenario.duration_s = Some(t);
        scenario.seismic = false;
        scenario.irregularity = false;
        let Ok(m) = Model::build(&scenario) else {
            return Ok(false);
        };
        for l in levitation_loops(&m) {
            if l.max_abs(t, 0.0)? >= 1.0 {
                return Ok(false);
            }
        }
        Ok(true)
    };
    let mut lo = 1e-5;
    if !stable_at(lo)? {
        return Ok(None);
    }
    let mut hi = lo;
    while stable_at(hi)? {
        lo = hi;
        hi *= 1.25;
        if hi > 0.2 {
            return Ok(None);
        }
    }
    sampled::bisect(lo, hi, 1e-4, stable_at).map(Some)
}

/// ρ = M0 Σd_k² / (K I_T): how much lighter the pitch mode is per magnet than heave.
pub fn pitch_ratio(model: &Model) -> f64 {
    maglev_controller::pitch_ratio(&model.vehicle)
}

/// The heave and the pitch loop of a controlled model (none for other vehicles); for the
/// module car its four loops ([`Mode::ModuleHeave`] …).
pub fn levitation_loops(model: &Model) -> Vec<LevitationLoop> {
    let Some(setup) = model.controller_setup() else {
        return Vec::new();
    };
    if let Some(p) = &model.modules {
        return module_loops(model, p, &setup);
    }
    let v = &model.vehicle;
    let rho = pitch_ratio(model);
    let heave_mass = v.total_mass_kg() / v.magnets as f64;
    [(Mode::Heave, 1.0), (Mode::Pitch, rho)]
        .into_iter()
        .map(|(mode, ratio)| match model.scenario.model {
            ModelKind::Paper => {
                let (g0, r0, h0) = (v.gamma0_hm, v.resistance_ohm, v.gap_z0_m);
                LevitationLoop {
                    mode,
                    plant: Plant {
                        a: DMatrix::from_row_slice(
                            3,
                            3,
                            &[
                                0.0,
                                1.0,
                                0.0,
                                0.0,
                                0.0,
                                2.0 * GRAVITY_M_PER_S2 * ratio,
                                -r0 / g0,
                                0.0,
                                -r0 * h0 / g0,
                            ],
                        ),
                        b: DVector::from_vec(vec![0.0, 0.0, 1.0 / g0]),
                    },
                    gains: Gains::Pi {
                        kp: setup.kp,
                        ki: setup.ki,
                    },
                    neutral: true,
                }
            }
            ModelKind::Ems => LevitationLoop {
                mode,
                plant: model.magnet_plant(heave_mass / ratio).linear(),
                gains: Gains::Fixed(ems_gains(&setup).feedback()),
                neutral: false,
            },
        })
        .collect()
}

/// The module car's loops, per magnet (docs/MODEL.md §10.4). A pattern of module heaves is a
/// magnet of mass m_mod/n on its share k/n, c/n of an air spring to what the pattern moves of
/// the body: nothing (patterns the body does not see), its bounce (mass m_b/K per magnet) or its
/// pitch (I_b/(n ΣD²) per magnet); a module's pitch is the magnet with m_mod/(n ρ_m).
fn module_loops(model: &Model, p: &ModuleParams, setup: &ControllerSetup) -> Vec<LevitationLoop> {
    let n = p.per_module as f64;
    let magnet = model.magnet_plant(p.magnet_mass_kg());
    let (k, c) = (
        p.spring.vertical_n_per_m / n,
        p.spring.vertical_n_s_per_m / n,
    );
    let offsets: Vec<f64> = (0..p.per_module)
        .map(|j| model.vehicle.magnet_offset_m(j))
        .collect();
    let rho = p.module_pitch_ratio(&offsets);
    let gains = ems_gains(setup).feedback();
    let body_bounce = p.body_mass_kg / model.vehicle.magnets as f64;
    let body_pitch = p.body_inertia_kgm2 / (n * p.sum_centre_sq_m2());
    [
        (Mode::ModuleHeave, suspended(&magnet, k, c, None)),
        (
            Mode::ModulePitch,
            magnet.with_mass(magnet.mass_kg / rho).linear(),
        ),
        (Mode::Bounce, suspended(&magnet, k, c, Some(body_bounce))),
        (Mode::BodyPitch, suspended(&magnet, k, c, Some(body_pitch))),
    ]
    .into_iter()
    .map(|(mode, plant)| {
        let extra = plant.a.nrows() - 3;
        let mut f = gains.clone();
        f.kx = f.kx.push_zeros(extra);
        f.c = f.c.push_zeros(extra);
        LevitationLoop {
            mode,
            plant,
            gains: Gains::Fixed(f),
            neutral: false,
        }
    })
    .collect()
}

trait PushZeros {
    fn push_zeros(self, n: usize) -> Self;
}

impl PushZeros for DVector<f64> {
    fn push_zeros(self, n: usize) -> Self {
        let len = self.len();
        self.resize_vertically(len + n, 0.0)
    }
}

/// One magnet (states δh, δḣ, δγ) on a spring `k` and damper `c` to a body of `body` kg (two more
/// states: its displacement up and velocity), or to one held still (`None`).
fn suspended(m: &MagnetPlant, k: f64, c: f64, body: Option<f64>) -> Plant {
    let base = m.linear();
    let n = if body.is_some() { 5 } else { 3 };
    let mut a = DMatrix::<f64>::zeros(n, n);
    a.view_mut((0, 0), (3, 3)).copy_from(&base.a);
    // The magnet rises as its gap closes (δz = −δh); the spring pulls it toward the body:
    // m δḧ = −(F_γ δγ + F_h δh) − k (δh + z_b) − c (δḣ + ż_b).
    a[(1, 0)] -= k / m.mass_kg;
    a[(1, 1)] -= c / m.mass_kg;
    if let Some(mb) = body {
        a[(1, 3)] = -k / m.mass_kg;
        a[(1, 4)] = -c / m.mass_kg;
        a[(3, 4)] = 1.0;
        // m_b z̈_b = −k (δh + z_b) − c (δḣ + ż_b).
        a[(4, 0)] = -k / mb;
        a[(4, 1)] = -c / mb;
        a[(4, 3)] = -k / mb;
        a[(4, 4)] = -c / mb;
    }
    let mut b = DVector::<f64>::zeros(n);
    b[2] = base.b[2];
    Plant { a, b }
}

#[cfg(test)]
mod tests {
    use super::*;
    use maglev_shared::scenario::{Scenario, VehicleKind};

    fn model(model: ModelKind, vehicle: VehicleKind) -> Model {
        Model::build(&Scenario {
            model,
            vehicle,
            spans: 2,
            duration_s: Some(0.1),
            ..Scenario::default()
        })
        .unwrap()
    }

    #[test]
    fn the_paper_loops_reproduce_the_documented_sampled_poles_and_period_limit() {
        let m = model(ModelKind::Paper, VehicleKind::Mg2);
        let loops = levitation_loops(&m);
        let v = &m.vehicle;
        for l in &loops {
            let ratio = if l.mode == Mode::Heave {
                1.0
            } else {
                pitch_ratio(&m)
            };
            let reference = maglev_controller::sampled_vertical_loop_poles(
                v.gamma0_hm,
                0.134,
                0.161,
                v.resistance_ohm,
                v.gap_z0_m,
                GRAVITY_M_PER_S2 * ratio,
                1e-3,
            )
            .unwrap();
            let ours = l.significant_poles(1e-3).unwrap();
            for z in reference
                .iter()
                .filter(|z| (*z - Complex::new(1.0, 0.0)).norm() > 1e-7)
            {
                assert!(
                    ours.iter().any(|o| (o - z).norm() < 1e-9),
                    "{:?}: {z} not in {ours:?}",
                    l.mode
                );
            }
        }
        // docs/MODEL.md §3.5 (rendered by maglev-controller's stability tests): MG-2's limit
        // is 1.202 ms.
        let limit = loops
            .iter()
            .filter_map(|l| l.period_limit(1e-3).unwrap())
            .fold(f64::INFINITY, f64::min);
        assert!((1.202e-3..1.205e-3).contains(&limit), "{limit}");
    }

    #[test]
    fn the_longest_ems_design_period_is_where_pitch_goes_unstable() {
        let m = model(ModelKind::Ems, VehicleKind::Mg2);
        let limit = ems_design_limit(&m).unwrap().unwrap();
        assert!((2e-3..4e-3).contains(&limit), "{limit}");
        let beyond = Model::build(&Scenario {
            dt_s: 1.1 * limit,
            ..m.scenario.clone()
        })
        .unwrap();
        let bad = instability(&beyond)
            .unwrap()
            .expect("unstable past the limit");
        assert_eq!(bad.mode, Mode::Pitch);
        assert!(bad.pole.unwrap().norm() > 1.0);
        assert!((bad.longest_period_s.unwrap() - limit).abs() < 1e-3 * limit);
        assert!(instability(&m).unwrap().is_none());
    }

    #[test]
    fn paper_gains_that_destabilise_name_the_loop() {
        let m = Model::build(&Scenario {
            kp: Some(10.0),
            spans: 2,
            duration_s: Some(0.1),
            ..Scenario::default()
        })
        .unwrap();
        let bad = instability(&m)
            .unwrap()
            .expect("K_p = 10 is unstable at 1 ms");
        assert!(bad.pole.unwrap().norm() > 1.0, "{bad:?}");
        let at_5ms = Model::build(&Scenario {
            dt_s: 5e-3,
            spans: 2,
            duration_s: Some(0.1),
            ..Scenario::default()
        })
        .unwrap();
        let bad = instability(&at_5ms)
            .unwrap()
            .expect("the paper's gains at 5 ms");
        assert!(
            (1.19e-3..1.21e-3).contains(&bad.longest_period_s.unwrap()),
            "{bad:?}"
        );
    }

    #[test]
    fn the_ems_loops_are_stable_at_their_design_period() {
        for vehicle in [VehicleKind::Mg1, VehicleKind::Mg2] {
            let m = model(ModelKind::Ems, vehicle);
            for l in levitation_loops(&m) {
                assert!(
                    l.max_abs(1e-3, 0.0).unwrap() < 1.0,
                    "{vehicle:?} {:?}",
                    l.mode
                );
                assert!(
                    l.delay_margin(1e-3).unwrap().unwrap() > 1e-3,
                    "{vehicle:?} {:?}",
                    l.mode
                );
            }
        }
    }
}
