//! The whole law of one car: levitation per magnet — the paper's PI on γ (Eq. 31) or the EMS
//! state feedback ([`crate::ems`]) — and one lateral force (Eq. 28) and yaw moment (Eq. 29 as
//! printed, or the EMS's yaw LQR), all with the gains the plant sent in the [`ControllerSetup`].
//!
//! What the lateral law feeds back is chosen by [`ControllerSetup::lateral_reference`]:
//! - `Absolute`: the car's inertial lateral displacement and yaw, Eq. 28–29 read literally.
//! - `Guideway` (default): the rigid-body least-squares fit `δ_k ≈ u + d_k θ` of the magnets'
//!   measured offsets from the rail `δ_k = h_y,k − h_y0` (and the same fit of their rates), i.e.
//!   what gap sensors can measure. Over a rigid motionless rail `δ_k = u_lc + d_k θ_z` exactly
//!   (Eq. 9), the fit returns `(u_lc, θ_z)` and the law is Eqs. 28–29; over a moving rail it
//!   steers the car to follow the guideway instead of holding it in inertial space.
//!
//! The fit, for any offsets: `θ = Σ w_k δ_k` with `w_k = (d_k − d̄)/Σ(d_j − d̄)²`, and
//! `u = mean(δ_k) − d̄ θ`; for offsets centred on the midpoint (every preset) `u = mean(δ_k)`.
//! With K = 1 (or all magnets at one offset) yaw is unobservable: `θ = 0`. The EMS integrals use
//! the same fit on the gap errors.

use maglev_shared::messages::{Command, ControllerSetup, StateSample, LAW_EMS, LAW_PAPER_PI};
use maglev_shared::params::{LateralReference, MAX_MAGNETS};

use crate::design::ems_gains;
use crate::ems::{EmsLevitation, Frames};
use crate::pi::{Pi, PiError};

/// State weight k_w of the lateral LQR. Any positive value gives the same gains (only
/// `k_w/R = Ψ²` enters), so the setup does not carry it.
pub const LQR_STATE_WEIGHT: f64 = 1.0;

/// Why [`ControlLaw::new`] rejected a setup.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LawError {
    #[error("setup has {0} magnets: it must be 1..={MAX_MAGNETS}")]
    Magnets(u32),
    #[error("setup field {name} = {value} must be a positive finite number")]
    NotPositive { name: &'static str, value: f64 },
    #[error("setup field {name} = {value} must be finite")]
    NotFinite { name: &'static str, value: f64 },
    #[error("setup offset_m[{index}] = {value} (magnet offset) must be finite")]
    Offset { index: usize, value: f64 },
    #[error("setup lateral_reference = {0} is unknown: 0 = guideway, 1 = absolute")]
    LateralReference(u32),
    #[error("setup levitation_law = {0} is unknown: 0 = the paper's PI, 1 = EMS")]
    LevitationLaw(u32),
    #[error("PI of the levitation loop: {0}")]
    Pi(#[from] PiError),
    #[error("setup groups = {groups} does not divide its {magnets} magnets into equal groups")]
    Groups { groups: u32, magnets: u32 },
    #[error("EMS feed-forward voltage V0 = {v0} V is outside the supply limit ±{limit_v} V")]
    V0OutsideLimit { v0: f64, limit_v: f64 },
}

/// How the magnets levitate.
#[derive(Debug, Clone)]
#[allow(clippy::large_enum_variant)] // one per car, built once, never moved in the loop
enum Levitation {
    Paper([Pi; MAX_MAGNETS]),
    Ems(EmsLevitation),
}

/// The control law of one car. Everything is taken from the setup in [`ControlLaw::new`];
/// [`update`] only reads the sample, advances the integrators and writes the command.
///
/// [`update`]: ControlLaw::update
#[derive(Debug, Clone)]
pub struct ControlLaw {
    setup: ControllerSetup,
    magnets: usize,
    reference: LateralReference,
    levitation: Levitation,
    /// Mean magnet offset d̄ (m).
    mean_offset_m: f64,
    /// `(d_k − d̄)/Σ(d_j − d̄)²` (1/m): θ = Σ w_k δ_k.
    yaw_weight: [f64; MAX_MAGNETS],
}

impl ControlLaw {
    /// The control period the setup gave (s).
    pub fn period_s(&self) -> f64 {
        self.setup.period_s
    }

    /// Validates the setup and prepares the integrators and the fit.
    pub fn new(setup: &ControllerSetup) -> Result<Self, LawError> {
        let k = setup.magnets as usize;
        if k == 0 || k > MAX_MAGNETS {
            return Err(LawError::Magnets(setup.magnets));
        }
        let reference = match setup.lateral_reference {
            0 => LateralReference::Guideway,
            1 => LateralReference::Absolute,
            other => return Err(LawError::LateralReference(other)),
        };
        for (name, value) in [
            ("period_s", setup.period_s),
            ("supply_limit_v", setup.supply_limit_v),
        ] {
            if !(value.is_finite() && value > 0.0) {
                return Err(LawError::NotPositive { name, value });
            }
        }
        for (name, value) in [
            ("lateral_static_n", setup.lateral_static_n),
            ("lateral_gain_n_per_m", setup.lateral_gain_n_per_m),
            (
                "lateral_rate_gain_n_s_per_m",
                setup.lateral_rate_gain_n_s_per_m,
            ),
            ("yaw_scale_m", setup.yaw_scale_m),
            ("yaw_gain", setup.yaw_gain),
            ("yaw_rate_gain", setup.yaw_rate_gain),
            ("gap_y0_m", setup.gap_y0_m),
            ("k_gap_v_per_m", setup.k_gap_v_per_m),
            ("k_gap_rate_v_s_per_m", setup.k_gap_rate_v_s_per_m),
            ("k_flux_v_m_per_a", setup.k_flux_v_m_per_a),
            ("k_integral_v_per_m_s", setup.k_integral_v_per_m_s),
        ] {
            if !value.is_finite() {
                return Err(LawError::NotFinite { name, value });
            }
        }
        let offsets = &setup.offset_m[..k];
        if let Some((index, &value)) = offsets.iter().enumerate().find(|(_, d)| !d.is_finite()) {
            return Err(LawError::Offset { index, value });
        }
        let (mean_offset_m, yaw_weight, centred) = fit_weights(offsets);
        let groups = setup.groups as usize;
        if groups == 0 || !k.is_multiple_of(groups) {
            return Err(LawError::Groups {
                groups: setup.groups,
                magnets: setup.magnets,
            });
        }
        let group_size = k / groups;
        // Each group's integrals are over its own frame: its own centred offsets and fit.
        let frames = if groups == 1 {
            Frames::one(k, centred, yaw_weight)
        } else {
            let mut f = Frames {
                centred: [0.0; MAX_MAGNETS],
                fit: [0.0; MAX_MAGNETS],
                group_size,
            };
            for (g, d) in offsets.chunks(group_size).enumerate() {
                let (_, w, c) = fit_weights(d);
                let at = g * group_size;
                f.fit[at..at + group_size].copy_from_slice(&w[..group_size]);
                f.centred[at..at + group_size].copy_from_slice(&c[..group_size]);
            }
            f
        };
        let levitation = match setup.levitation_law {
            LAW_PAPER_PI => {
                let pi = Pi::new(
                    setup.kp,
                    setup.ki,
                    setup.period_s,
                    setup.supply_limit_v,
                    setup.voltage0_v,
                    setup.gamma_z0,
                )?;
                Levitation::Paper([pi; MAX_MAGNETS])
            }
            LAW_EMS => {
                for (name, value) in [("gap_z0_m", setup.gap_z0_m), ("gamma_z0", setup.gamma_z0)] {
                    if !(value.is_finite() && value > 0.0) {
                        return Err(LawError::NotPositive { name, value });
                    }
                }
                if setup.voltage0_v.is_nan() || setup.voltage0_v.abs() > setup.supply_limit_v {
                    return Err(LawError::V0OutsideLimit {
                        v0: setup.voltage0_v,
                        limit_v: setup.supply_limit_v,
                    });
                }
                Levitation::Ems(EmsLevitation::new(
                    ems_gains(setup),
                    (setup.gap_z0_m, setup.gamma_z0, setup.voltage0_v),
                    setup.supply_limit_v,
                    setup.period_s,
                    frames,
                ))
            }
            other => return Err(LawError::LevitationLaw(other)),
        };
        Ok(Self {
            setup: *setup,
            magnets: k,
            reference,
            levitation,
            mean_offset_m,
            yaw_weight,
        })
    }

    /// One control period.
    ///
    /// `sample` is the state at the start of the period; the plant applies the command written
    /// into `cmd` from when it arrives (docs/PROTOCOL.md), and the integrals advance by one
    /// period. Writes `voltage_v[..K]` (entries beyond K are zeroed), `lateral_force_n`,
    /// `yaw_moment_nm`, `magnets = K` and `answers_seq = sample.seq`; leaves the timestamps
    /// (`received_ns`, `sent_ns`) to the caller. K is the setup's; `sample.magnets` is not read.
    /// Allocation-free and deterministic.
    pub fn update(&mut self, sample: &StateSample, cmd: &mut Command) {
        let k = self.magnets;
        match &mut self.levitation {
            Levitation::Paper(pi) => {
                for ((pi, m), v) in pi
                    .iter_mut()
                    .zip(&sample.magnet[..k])
                    .zip(&mut cmd.voltage_v[..k])
                {
                    *v = pi.update(m.gap_z_m, m.current_a);
                }
            }
            Levitation::Ems(ems) => ems.update(&sample.magnet[..k], &mut cmd.voltage_v[..k]),
        }
        cmd.voltage_v[k..].fill(0.0);

        let (u, u_rate, theta, theta_rate) = match self.reference {
            LateralReference::Absolute => (
                sample.car.lateral_m,
                sample.car.lateral_rate_m_per_s,
                sample.car.yaw_rad,
                sample.car.yaw_rate_rad_per_s,
            ),
            LateralReference::Guideway => self.fit_guideway(sample),
        };
        let s = &self.setup;
        cmd.lateral_force_n = s.lateral_static_n
            - (s.lateral_gain_n_per_m * u + s.lateral_rate_gain_n_s_per_m * u_rate);
        cmd.yaw_moment_nm = -s.yaw_scale_m * (s.yaw_gain * theta + s.yaw_rate_gain * theta_rate);
        cmd.magnets = k as u32;
        cmd.answers_seq = sample.seq;
    }

    /// Rigid-body least-squares fit `(u, u̇, θ, θ̇)` of the magnets' offsets from the rail.
    fn fit_guideway(&self, sample: &StateSample) -> (f64, f64, f64, f64) {
        let h_y0 = self.setup.gap_y0_m;
        let (mut sum, mut sum_rate, mut theta, mut theta_rate) = (0.0, 0.0, 0.0, 0.0);
        for (m, w) in sample.magnet[..self.magnets].iter().zip(&self.yaw_weight) {
            let delta = m.offset_y_m - h_y0;
            sum += delta;
            sum_rate += m.offset_y_rate_m_per_s;
            theta += w * delta;
            theta_rate += w * m.offset_y_rate_m_per_s;
        }
        let n = self.magnets as f64;
        (
            sum / n - self.mean_offset_m * theta,
            sum_rate / n - self.mean_offset_m * theta_rate,
            theta,
            theta_rate,
        )
    }

    pub fn setup(&self) -> &ControllerSetup {
        &self.setup
    }

    /// The K per-magnet PI states (the paper's law; empty for the EMS law).
    pub fn pi(&self) -> &[Pi] {
        match &self.levitation {
            Levitation::Paper(pi) => &pi[..self.magnets],
            Levitation::Ems(_) => &[],
        }
    }

    /// The EMS levitation's state, if this is the EMS law.
    pub fn ems(&self) -> Option<&EmsLevitation> {
        match &self.levitation {
            Levitation::Ems(e) => Some(e),
            Levitation::Paper(_) => None,
        }
    }

    /// Restarts every integrator at 0 (the equilibrium start).
    pub fn reset(&mut self) {
        match &mut self.levitation {
            Levitation::Paper(pi) => pi.iter_mut().for_each(Pi::reset),
            Levitation::Ems(e) => e.reset(),
        }
    }
}

/// The rigid-body fit over magnets at `offsets`: their mean d̄, the pitch (yaw) weights
/// `(d_k − d̄)/Σ(d_j − d̄)²` and the centred offsets `d_k − d̄` (both zero when the offsets are one
/// point to rounding: pitch and yaw cannot be fitted).
fn fit_weights(offsets: &[f64]) -> (f64, [f64; MAX_MAGNETS], [f64; MAX_MAGNETS]) {
    let mean = offsets.iter().sum::<f64>() / offsets.len() as f64;
    let spread: f64 = offsets.iter().map(|d| (d - mean).powi(2)).sum();
    let scale = offsets.iter().fold(0.0f64, |m, d| m.max(d * d));
    let mut weight = [0.0; MAX_MAGNETS];
    let mut centred = [0.0; MAX_MAGNETS];
    if spread > 1e-12 * scale {
        for ((w, c), d) in weight.iter_mut().zip(&mut centred).zip(offsets) {
            *w = (d - mean) / spread;
            *c = d - mean;
        }
    }
    (mean, weight, centred)
}

#[cfg(test)]
mod tests {
    use super::*;
    use maglev_shared::params::{ControlParams, GainSet, VehicleParams, VehiclePreset};
    use std::alloc::{GlobalAlloc, Layout, System};
    use std::cell::Cell;

    /// Counts this thread's allocations, to show `update` makes none.
    struct Counting;
    thread_local! {
        static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
    }
    unsafe impl GlobalAlloc for Counting {
        unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
            ALLOCATIONS.with(|c| c.set(c.get() + 1));
            System.alloc(layout)
        }
        unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
            System.dealloc(ptr, layout)
        }
    }
    #[global_allocator]
    static GLOBAL: Counting = Counting;

    fn setup(preset: VehiclePreset, reference: LateralReference) -> ControllerSetup {
        let v = VehicleParams::preset(preset);
        let mut c = ControlParams::preset(preset, GainSet::Paper);
        c.lateral_reference = reference;
        crate::design::setup(&v, &c, 0.001, &crate::design::Levitation::PaperPi).unwrap()
    }

    /// Ψ = Ψ0 + ψ of the preset (Eq. 28).
    fn psi_of(p: VehiclePreset) -> f64 {
        1.25 * VehicleParams::preset(p).psi0()
    }

    /// The operating point: every magnet at (h_z0, i0, h_y0), car at rest.
    fn equilibrium(s: &ControllerSetup) -> StateSample {
        let mut sample = StateSample {
            magnets: s.magnets,
            ..Default::default()
        };
        let v = VehicleParams::preset(VehiclePreset::Mg1);
        for m in &mut sample.magnet[..s.magnets as usize] {
            m.gap_z_m = v.gap_z0_m;
            m.current_a = v.current0_a;
            m.offset_y_m = s.gap_y0_m;
        }
        sample
    }

    /// A rigid car at (u, u̇, θ, θ̇) over a rigid motionless rail: δ_k = u + d_k θ exactly.
    fn rigid(s: &ControllerSetup, u: f64, du: f64, th: f64, dth: f64) -> StateSample {
        let mut sample = equilibrium(s);
        sample.car.lateral_m = u;
        sample.car.lateral_rate_m_per_s = du;
        sample.car.yaw_rad = th;
        sample.car.yaw_rate_rad_per_s = dth;
        for (m, d) in sample
            .magnet
            .iter_mut()
            .zip(&s.offset_m[..s.magnets as usize])
        {
            m.offset_y_m = s.gap_y0_m + u + d * th;
            m.offset_y_rate_m_per_s = du + d * dth;
        }
        sample
    }

    fn close(a: f64, b: f64, scale: f64) -> bool {
        (a - b).abs() <= 1e-12 * scale
    }

    #[test]
    fn gains_are_eq_21_with_psi_extra() {
        for p in [VehiclePreset::Mg1, VehiclePreset::Mg2] {
            let s = setup(p, LateralReference::Guideway);
            let law = ControlLaw::new(&s).unwrap();
            let psi = psi_of(p);
            let (g1, g2) = (
                law.setup().lateral_gain_n_per_m,
                law.setup().lateral_rate_gain_n_s_per_m,
            );
            assert!(((g1 - psi) / psi).abs() < 1e-9);
            let g2c = (2.0 * 21_000.0 * psi).sqrt();
            assert!(((g2 - g2c) / g2c).abs() < 1e-9);
        }
    }

    #[test]
    fn equilibrium_sample_gives_the_static_command() {
        for reference in [LateralReference::Guideway, LateralReference::Absolute] {
            let s = setup(VehiclePreset::Mg1, reference);
            let mut law = ControlLaw::new(&s).unwrap();
            let mut sample = equilibrium(&s);
            sample.seq = 41;
            let mut cmd = Command {
                received_ns: 7,
                sent_ns: 9,
                voltage_v: [99.0; MAX_MAGNETS],
                ..Default::default()
            };
            law.update(&sample, &mut cmd);
            assert_eq!(cmd.answers_seq, 41);
            assert_eq!(cmd.magnets, 6);
            assert_eq!((cmd.received_ns, cmd.sent_ns), (7, 9));
            assert!(cmd.voltage_v[..6].iter().all(|&v| v == 25.0));
            assert!(cmd.voltage_v[6..].iter().all(|&v| v == 0.0));
            let static_force = s.lateral_static_n;
            assert!(close(cmd.lateral_force_n, static_force, 3000.0));
            assert!(cmd.yaw_moment_nm.abs() < 1e-9);
            maglev_shared::docs::assert_measured(
                "control law",
                "equilibrium sample gives V0 and −Ψ0 h_y0",
                &format!("{:.0} V, {:.2} N", cmd.voltage_v[0], cmd.lateral_force_n),
            );
        }
    }

    #[test]
    fn both_references_reduce_to_eqs_28_29_over_a_rigid_rail() {
        let states = [
            (1e-3, 0.0, 0.0, 0.0),
            (0.0, 0.0, 2e-4, 0.0),
            (-2.5e-3, 0.03, 1e-4, -0.002),
            (4e-4, -0.01, -3e-4, 0.004),
        ];
        let mut asymmetric = setup(VehiclePreset::Mg1, LateralReference::Guideway);
        asymmetric.offset_m[..6].copy_from_slice(&[7.0, 4.5, 2.0, -1.0, -3.5, -5.0]);
        let mut single = setup(VehiclePreset::Mg1, LateralReference::Guideway);
        single.magnets = 1;
        single.offset_m[0] = 0.0;
        let cases = [
            setup(VehiclePreset::Mg1, LateralReference::Guideway),
            setup(VehiclePreset::Mg2, LateralReference::Guideway),
            asymmetric,
            single,
        ];
        for guide in cases {
            let mut absolute = guide;
            absolute.lateral_reference = 1;
            let mut law_g = ControlLaw::new(&guide).unwrap();
            let mut law_a = ControlLaw::new(&absolute).unwrap();
            let psi = psi_of(VehiclePreset::Mg1);
            let c = (2.0 * 21_000.0 * psi).sqrt();
            let l = 15.0;
            for (u, du, th, dth) in states {
                // A single magnet cannot see yaw; the Absolute law can.
                let (th, dth) = if guide.magnets == 1 {
                    (0.0, 0.0)
                } else {
                    (th, dth)
                };
                let sample = rigid(&guide, u, du, th, dth);
                let (mut cg, mut ca) = (Command::default(), Command::default());
                law_g.update(&sample, &mut cg);
                law_a.update(&sample, &mut ca);
                let g28 = guide.lateral_static_n - psi * u - c * du;
                let m29 = -l * (psi * th + c * dth);
                let (fs, ms) = (1e4, 1e5); // N, N·m: the scale of these commands
                assert!(
                    close(ca.lateral_force_n, g28, fs),
                    "{} vs {g28}",
                    ca.lateral_force_n
                );
                assert!(
                    close(ca.yaw_moment_nm, m29, ms),
                    "{} vs {m29}",
                    ca.yaw_moment_nm
                );
                assert!(
                    close(cg.lateral_force_n, g28, fs),
                    "{} vs {g28}",
                    cg.lateral_force_n
                );
                assert!(
                    close(cg.yaw_moment_nm, m29, ms),
                    "{} vs {m29}",
                    cg.yaw_moment_nm
                );
                assert_eq!(cg.voltage_v, ca.voltage_v);
            }
        }
    }

    #[test]
    fn guideway_reference_follows_a_displaced_rail() {
        // Rail and car shifted together by 5 mm: no relative offset, so only the static force.
        let s = setup(VehiclePreset::Mg2, LateralReference::Guideway);
        let mut law = ControlLaw::new(&s).unwrap();
        let mut sample = equilibrium(&s);
        sample.car.lateral_m = 5e-3;
        let mut cmd = Command::default();
        law.update(&sample, &mut cmd);
        assert!(close(cmd.lateral_force_n, s.lateral_static_n, 3000.0));
        assert!(cmd.yaw_moment_nm.abs() < 1e-9);
    }

    #[test]
    fn magnets_are_independent() {
        let s = setup(VehiclePreset::Mg1, LateralReference::Guideway);
        let mut law = ControlLaw::new(&s).unwrap();
        let mut sample = equilibrium(&s);
        sample.magnet[2].current_a = 24.0; // e = 50 A/m
        let mut cmd = Command::default();
        law.update(&sample, &mut cmd);
        let expected = 25.0 + 0.130 * 50.0 + 0.166 * 50.0 * s.period_s;
        assert!((cmd.voltage_v[2] - expected).abs() < 1e-12);
        for k in [0, 1, 3, 4, 5] {
            assert_eq!(cmd.voltage_v[k], 25.0);
        }
        assert!((law.pi()[2].integral() - 50.0 * s.period_s).abs() < 1e-15);
        law.reset();
        assert!(law.pi().iter().all(|p| p.integral() == 0.0));
    }

    /// A sequence of varied samples (deterministic pseudo-random perturbations).
    fn samples(s: &ControllerSetup, n: usize) -> Vec<StateSample> {
        let mut x: u64 = 0x2545_f491_4f6c_dd1d;
        let mut next = move || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        (0..n)
            .map(|i| {
                let mut sample = rigid(
                    s,
                    1e-3 * next(),
                    1e-2 * next(),
                    1e-4 * next(),
                    1e-3 * next(),
                );
                sample.seq = i as u64;
                for m in &mut sample.magnet[..s.magnets as usize] {
                    m.gap_z_m += 1e-3 * next();
                    m.current_a += 2.0 * next();
                    m.offset_y_m += 1e-4 * next();
                }
                sample
            })
            .collect()
    }

    #[test]
    fn update_is_deterministic_and_allocation_free() {
        let s = setup(VehiclePreset::Mg2, LateralReference::Guideway);
        let inputs = samples(&s, 500);
        let mut law1 = ControlLaw::new(&s).unwrap();
        let mut law2 = ControlLaw::new(&s).unwrap();
        let mut out1 = vec![Command::default(); inputs.len()];
        let before = ALLOCATIONS.with(Cell::get);
        for (sample, cmd) in inputs.iter().zip(&mut out1) {
            law1.update(sample, cmd);
        }
        assert_eq!(ALLOCATIONS.with(Cell::get), before, "update allocated");
        for (sample, c1) in inputs.iter().zip(&out1) {
            let mut c2 = Command::default();
            law2.update(sample, &mut c2);
            let bits = |c: &Command| {
                let mut v: Vec<u64> = c.voltage_v.iter().map(|x| x.to_bits()).collect();
                v.push(c.lateral_force_n.to_bits());
                v.push(c.yaw_moment_nm.to_bits());
                v
            };
            assert_eq!(bits(c1), bits(&c2));
            assert_eq!(c1.answers_seq, sample.seq);
        }
    }

    #[test]
    fn corrupt_gaps_give_finite_commands() {
        let s = setup(VehiclePreset::Mg1, LateralReference::Guideway);
        let mut law = ControlLaw::new(&s).unwrap();
        let mut sample = equilibrium(&s);
        sample.magnet[0].gap_z_m = 0.0;
        sample.magnet[1].gap_z_m = -1e-3;
        sample.magnet[2].gap_z_m = f64::NAN;
        let mut cmd = Command::default();
        law.update(&sample, &mut cmd);
        assert!(cmd.voltage_v.iter().all(|v| v.is_finite()));
        assert_eq!(&cmd.voltage_v[..3], &[-250.0; 3]);
    }

    #[test]
    fn setup_validation_names_the_field() {
        let good = setup(VehiclePreset::Mg1, LateralReference::Guideway);
        let check = |mutate: &dyn Fn(&mut ControllerSetup), needle: &str| {
            let mut s = good;
            mutate(&mut s);
            let e = ControlLaw::new(&s).unwrap_err().to_string();
            assert!(e.contains(needle), "{e:?} should mention {needle:?}");
        };
        check(&|s| s.magnets = 0, "0 magnets");
        check(&|s| s.magnets = 33, "33 magnets");
        check(&|s| s.period_s = 0.0, "period_s = 0");
        check(&|s| s.supply_limit_v = -1.0, "supply_limit_v = -1");
        check(&|s| s.kp = f64::INFINITY, "kp = inf");
        check(&|s| s.supply_limit_v = 10.0, "V0 = 25");
        check(&|s| s.offset_m[3] = f64::NAN, "offset_m[3]");
        check(&|s| s.lateral_reference = 7, "lateral_reference = 7");
        check(
            &|s| s.lateral_gain_n_per_m = f64::NAN,
            "lateral_gain_n_per_m",
        );
        check(&|s| s.levitation_law = 9, "levitation_law = 9");
        check(&|s| s.gamma_z0 = 0.0, "gamma0 = 0");
    }

    /// A single magnet of mass M0/K under the printed sign convention (h_z = h_z0 + u), force
    /// κ0 γ² (Eq. 7 without the small lateral factor), circuit Eq. 30 integrated finely (RK4),
    /// the discrete PI in the loop at 1 ms with zero-order hold, started 1 mm off the nominal gap.
    /// It must come to rest near h_z0. Not exactly at it: the PI regulates γ, not the gap, so the
    /// loop has a neutral gap-offset mode (see `stability::sampled_vertical_loop_poles`); in
    /// continuous time momentum ties the final gap to h_z0, the sampled integral leaves µm.
    #[test]
    fn sampled_vertical_loop_settles() {
        let v = VehicleParams::preset(VehiclePreset::Mg1);
        let s = setup(VehiclePreset::Mg1, LateralReference::Guideway);
        let mass = v.total_mass_kg() / v.magnets as f64;
        let kappa = v.weight_n() / v.magnets as f64 / v.gamma_z0().powi(2);
        let (g, r0, gamma0_hm) = (9.8, v.resistance_ohm, v.gamma0_hm);
        let mut pi = Pi::new(
            s.kp,
            s.ki,
            s.period_s,
            s.supply_limit_v,
            s.voltage0_v,
            s.gamma_z0,
        )
        .unwrap();
        // State (u, u̇, γ): gap 1 mm above nominal, at rest, γ at its set-point.
        let mut x = [1e-3, 0.0, v.gamma_z0()];
        let f = |x: [f64; 3], volt: f64| {
            let h = v.gap_z0_m + x[0];
            [
                x[1],
                -g + kappa * x[2] * x[2] / mass,
                (volt - r0 * x[2] * h) / gamma0_hm,
            ]
        };
        let sub = 50;
        let dt = s.period_s / sub as f64;
        let mut peak_late: f64 = 0.0;
        let mut late_range = (f64::INFINITY, f64::NEG_INFINITY);
        for step in 0..(60.0 / s.period_s) as usize {
            let h = v.gap_z0_m + x[0];
            let volt = pi.update(h, x[2] * h);
            assert!(volt.abs() < s.supply_limit_v, "saturated at step {step}");
            for _ in 0..sub {
                let k1 = f(x, volt);
                let k2 = f(std::array::from_fn(|i| x[i] + 0.5 * dt * k1[i]), volt);
                let k3 = f(std::array::from_fn(|i| x[i] + 0.5 * dt * k2[i]), volt);
                let k4 = f(std::array::from_fn(|i| x[i] + dt * k3[i]), volt);
                x = std::array::from_fn(|i| {
                    x[i] + dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
                });
            }
            if step as f64 * s.period_s > 50.0 {
                peak_late = peak_late.max(x[0].abs());
                late_range = (late_range.0.min(x[0]), late_range.1.max(x[0]));
            }
        }

        let drift = late_range.1 - late_range.0;
        assert!(peak_late < 1e-5 && drift < 1e-9, "{late_range:?}");
        maglev_shared::docs::assert_measured(
            "control law",
            "single magnet, sampled PI at 1 ms, RK4 plant, from 1 mm off",
            &format!("rests at {peak_late:.1e} m, drift {drift:.1e} m over the last 10 s"),
        );
        assert!((x[2] - v.gamma_z0()).abs() < 1e-6 * v.gamma_z0());
    }
}
