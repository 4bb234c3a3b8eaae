//! The module car (`--car modules`, docs/MODEL.md §10): the K magnets grouped into M levitation
//! modules along the car, each a rigid frame with its own heave z_m, pitch φ_m and lateral motion
//! y_m, under a body (heave, pitch, lateral, yaw) that rests on one air spring per module.
//!
//! Magnet k keeps the rigid car's offset d_k = D_m + e_k (D_m the module's centre, e_k its place
//! on the module), so it meets the guideway where it always did; it moves with its module:
//! z_m + e_k φ_m vertically, y_m laterally. The air spring of module m joins the module's centre
//! to the body's point above it (u_vc + D_m θ_y, u_lc + D_m θ_z) with a vertical and a lateral
//! stiffness and damping; it carries the body's weight share as its preload, so at rest every
//! magnet carries M0 g/K as on the rigid car. The body's and the modules' equations are linear;
//! only the magnet forces are not, and they are iterated by the simulation as for the rigid car:
//! for given forces the coupled vertical and lateral systems are stepped by Newmark's average
//! acceleration with their effective stiffness factored once.

use crate::car::{CarState, LATERAL, PITCH, VERTICAL, YAW};
use crate::newmark::Newmark;
use maglev_shared::params::{AirSpring, VehicleParams, GRAVITY_M_PER_S2, MAX_MAGNETS};
use maglev_shared::scenario::{Scenario, VehicleKind};
use nalgebra::DMatrix;

/// The module car's parameters, resolved from the vehicle and the scenario.
#[derive(Debug, Clone, PartialEq)]
pub struct ModuleParams {
    /// Modules M and magnets per module n (K = M n).
    pub count: usize,
    pub per_module: usize,
    /// One module with its magnets (kg) and its pitch inertia about its centre (kg·m²).
    pub module_mass_kg: f64,
    pub module_inertia_kgm2: f64,
    /// The body: the rest of M0 (kg), and its pitch and yaw inertia about the midpoint (kg·m²).
    pub body_mass_kg: f64,
    pub body_inertia_kgm2: f64,
    /// One air spring (per module).
    pub spring: AirSpring,
    /// D_m: the modules' centres from the car's midpoint (m, forward positive), front first.
    pub centre_m: Vec<f64>,
}

/// The preset's module car (docs/MODEL.md §10.2): MG-2 on 4 modules of 1 200 kg (its four
/// magnets of 187.5 kg and a 450 kg frame), MG-1 on 3 of 1 500 kg (two of 500 kg and a 500 kg
/// frame), within the 0.8–1.5 t of HSST/UTM-type modules; air springs tuned for a body bounce of
/// 1.2 Hz and a lateral mode of 1.0 Hz, damping ratio 0.15 (the 1–1.5 Hz and 0.1–0.2 of those
/// vehicles).
struct Preset {
    module_mass_kg: f64,
    modules: usize,
}

/// Body bounce and lateral frequencies of the preset's air springs (Hz), and their damping ratio.
pub const BOUNCE_HZ: f64 = 1.2;
pub const LATERAL_HZ: f64 = 1.0;
pub const DAMPING_RATIO: f64 = 0.15;

fn preset(vehicle: VehicleKind) -> Preset {
    match vehicle {
        VehicleKind::Mg1 => Preset {
            module_mass_kg: 1500.0,
            modules: 3,
        },
        _ => Preset {
            module_mass_kg: 1200.0,
            modules: 4,
        },
    }
}

/// A body mode on the air springs with the modules held (closed form): frequency and damping.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mode {
    pub frequency_hz: f64,
    pub damping_ratio: f64,
}

impl Mode {
    fn of(stiffness: f64, damping: f64, mass: f64) -> Self {
        let omega = (stiffness / mass).sqrt();
        Self {
            frequency_hz: omega / (2.0 * std::f64::consts::PI),
            damping_ratio: damping / (2.0 * (stiffness * mass).sqrt()),
        }
    }
}

impl ModuleParams {
    /// The module car of `scenario` (validated: K a multiple of n, at least two modules) on
    /// `vehicle` (K and M0 already resolved). The total module mass is the preset's whatever K
    /// (as Table 2's total magnet mass is), so the body and its springs' frequencies stay.
    pub fn of(scenario: &Scenario, vehicle: &VehicleParams) -> Self {
        let n = scenario.magnets_per_module();
        let m = vehicle.magnets / n;
        let p = preset(scenario.vehicle);
        let modules_total = p.module_mass_kg * p.modules as f64;
        let module_mass_kg = modules_total / m as f64;
        let body_mass_kg = vehicle.total_mass_kg() - modules_total;
        let l = vehicle.car_length_m;
        let module_length = n as f64 * l / vehicle.magnets as f64;
        let share = body_mass_kg / m as f64;
        let stiffness = |hz: f64| share * (2.0 * std::f64::consts::PI * hz).powi(2);
        let damping = |k: f64| 2.0 * DAMPING_RATIO * (k * share).sqrt();
        let (kz, ky) = (stiffness(BOUNCE_HZ), stiffness(LATERAL_HZ));
        let spring = scenario.air_spring.unwrap_or(AirSpring {
            vertical_n_per_m: kz,
            vertical_n_s_per_m: damping(kz),
            lateral_n_per_m: ky,
            lateral_n_s_per_m: damping(ky),
        });
        let centre_m = (0..m)
            .map(|j| {
                let first = j * n;
                (first..first + n)
                    .map(|k| vehicle.magnet_offset_m(k))
                    .sum::<f64>()
                    / n as f64
            })
            .collect();
        Self {
            count: m,
            per_module: n,
            module_mass_kg,
            // A uniform frame over its magnets' length.
            module_inertia_kgm2: module_mass_kg * module_length * module_length / 12.0,
            body_mass_kg,
            // A uniform body over the car's length: the paper's I_T (3.3e4 kg·m² for MG-2) is
            // less than the modules alone give about the midpoint (docs/MODEL.md §10.2).
            body_inertia_kgm2: body_mass_kg * l * l / 12.0,
            spring,
            centre_m,
        }
    }

    /// The module of magnet k.
    pub fn module_of(&self, k: usize) -> usize {
        k / self.per_module
    }

    /// Σ D_m² (m²).
    pub fn sum_centre_sq_m2(&self) -> f64 {
        self.centre_m.iter().map(|d| d * d).sum()
    }

    /// The mass one magnet of a module moves with (kg): the module's per magnet.
    pub fn magnet_mass_kg(&self) -> f64 {
        self.module_mass_kg / self.per_module as f64
    }

    /// ρ of the module: how much lighter its pitch is per magnet than its heave (m Σe²/(n I)).
    pub fn module_pitch_ratio(&self, offsets: &[f64]) -> f64 {
        let e2: f64 = (0..self.per_module)
            .map(|j| (offsets[j] - self.centre_m[0]).powi(2))
            .sum();
        self.module_mass_kg * e2 / (self.per_module as f64 * self.module_inertia_kgm2)
    }

    /// The car's yaw inertia about its midpoint (kg·m²): the body's and the modules' carried
    /// laterally at their centres; what the yaw law is designed for.
    pub fn yaw_inertia_kgm2(&self) -> f64 {
        self.body_inertia_kgm2 + self.module_mass_kg * self.sum_centre_sq_m2()
    }

    /// The body's modes on the air springs with the modules held: bounce, pitch, lateral, yaw.
    pub fn body_modes(&self) -> [(&'static str, Mode); 4] {
        let s = &self.spring;
        let (m, d2) = (self.count as f64, self.sum_centre_sq_m2());
        let (mb, ib) = (self.body_mass_kg, self.body_inertia_kgm2);
        [
            (
                "bounce",
                Mode::of(m * s.vertical_n_per_m, m * s.vertical_n_s_per_m, mb),
            ),
            (
                "pitch",
                Mode::of(d2 * s.vertical_n_per_m, d2 * s.vertical_n_s_per_m, ib),
            ),
            (
                "lateral",
                Mode::of(m * s.lateral_n_per_m, m * s.lateral_n_s_per_m, mb),
            ),
            (
                "yaw",
                Mode::of(d2 * s.lateral_n_per_m, d2 * s.lateral_n_s_per_m, ib),
            ),
        ]
    }
}

/// A linear system M ü + C u̇ + K u = F (M diagonal) stepped by Newmark's average acceleration,
/// its effective stiffness K + a1 C + a0 M inverted once.
#[derive(Debug, Clone)]
struct Linear {
    n: usize,
    mass: Vec<f64>,
    /// Row-major n × n.
    damping: Vec<f64>,
    stiffness: Vec<f64>,
    inv_eff: Vec<f64>,
}

/// Displacement, velocity and acceleration of the DOFs of a [`Linear`] system.
#[derive(Debug, Clone, Default, PartialEq)]
struct Dofs {
    u: Vec<f64>,
    v: Vec<f64>,
    a: Vec<f64>,
}

impl Dofs {
    fn zero(n: usize) -> Self {
        Self {
            u: vec![0.0; n],
            v: vec![0.0; n],
            a: vec![0.0; n],
        }
    }
}

impl Linear {
    /// Body (DOF 0: translation, 1: rotation) on M springs of stiffness `k` and damping `c` to
    /// modules (DOFs 2..) at centres `d`.
    fn body_on_springs(nm: &Newmark, p: &ModuleParams, k: f64, c: f64, modules: f64) -> Self {
        let m = p.count;
        let n = m + 2;
        let mut mass = vec![p.body_mass_kg, p.body_inertia_kgm2];
        mass.extend(std::iter::repeat_n(modules, m));
        let mut stiffness = vec![0.0; n * n];
        let mut damping = vec![0.0; n * n];
        for (j, &d) in p.centre_m.iter().enumerate() {
            // δ = u_module − u_body − d θ_body: the spring's stretch, g its gradient.
            let mut g = vec![0.0; n];
            g[0] = -1.0;
            g[1] = -d;
            g[2 + j] = 1.0;
            for r in 0..n {
                for s in 0..n {
                    stiffness[r * n + s] += k * g[r] * g[s];
                    damping[r * n + s] += c * g[r] * g[s];
                }
            }
        }
        let eff = DMatrix::from_fn(n, n, |r, s| {
            stiffness[r * n + s]
                + nm.a1 * damping[r * n + s]
                + if r == s { nm.a0 * mass[r] } else { 0.0 }
        });
        let inv = eff
            .try_inverse()
            .expect("K + a1 C + a0 M is positive definite for positive masses");
        Self {
            n,
            mass,
            damping,
            stiffness,
            inv_eff: (0..n * n).map(|i| inv[(i / n, i % n)]).collect(),
        }
    }

    /// The part of the effective load that comes from the state at the start of the step.
    fn memory(&self, nm: &Newmark, s: &Dofs, out: &mut [f64]) {
        let n = self.n;
        for (r, o) in out.iter_mut().enumerate() {
            let mut x = self.mass[r] * (nm.a0 * s.u[r] + nm.a2 * s.v[r] + s.a[r]);
            for c in 0..n {
                x += self.damping[r * n + c] * (nm.a1 * s.u[c] + s.v[c]);
            }
            *o = x;
        }
    }

    /// The state at the end of the step under the loads `f` (with `memory` of the start).
    fn advance(&self, nm: &Newmark, from: &Dofs, memory: &[f64], f: &[f64], to: &mut Dofs) {
        let n = self.n;
        for r in 0..n {
            let mut u = 0.0;
            for c in 0..n {
                u += self.inv_eff[r * n + c] * (f[c] + memory[c]);
            }
            let (v, a) = nm.rates(from.u[r], from.v[r], from.a[r], u);
            to.u[r] = u;
            to.v[r] = v;
            to.a[r] = a;
        }
    }

    /// ½ v'Mv + ½ u'Ku (J).
    fn energy(&self, s: &Dofs) -> f64 {
        let n = self.n;
        let mut e = 0.0;
        for r in 0..n {
            e += 0.5 * self.mass[r] * s.v[r] * s.v[r];
            for c in 0..n {
                e += 0.5 * s.u[r] * self.stiffness[r * n + c] * s.u[c];
            }
        }
        e
    }
}

/// The state of the module car: body and modules, vertical and lateral, and the modules' pitch.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ModuleState {
    /// Body heave, body pitch, module heaves (m, rad), and their rates and accelerations.
    vertical: Dofs,
    /// Body lateral, body yaw, module laterals.
    lateral: Dofs,
    /// Per module its pitch φ_m (rad): displacement, rate, acceleration.
    pitch: Dofs,
}

/// Where a magnet is: (lateral, vertical) displacement, rate and acceleration.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct MagnetMotion {
    pub disp: (f64, f64),
    pub rate: (f64, f64),
    pub acc: (f64, f64),
}

/// One module's motion: heave, pitch, lateral and their accelerations.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ModuleMotion {
    pub z_m: f64,
    pub pitch_rad: f64,
    pub y_m: f64,
    pub a_z_m_s2: f64,
    pub a_y_m_s2: f64,
}

/// The module car's mechanics: parameters, the two linear systems, the state and its trial.
#[derive(Debug, Clone)]
pub struct ModuleCar {
    params: ModuleParams,
    nm: Newmark,
    vertical: Linear,
    lateral: Linear,
    /// Per magnet its place on its module e_k (m).
    on_module: Vec<f64>,
    state: ModuleState,
    trial: ModuleState,
    /// Scratch: memory terms and loads of the two systems.
    memory_v: Vec<f64>,
    memory_l: Vec<f64>,
    load_v: Vec<f64>,
    load_l: Vec<f64>,
    /// What each module's magnets carry at rest (its weight and the body's share, N) and the
    /// payload's weight on the body (N).
    module_weight_n: f64,
    body_load_n: f64,
}

impl ModuleCar {
    /// At rest at the nominal point: every magnet carries `weight_n`/K.
    pub fn new(params: ModuleParams, nm: Newmark, offsets: &[f64], weight_n: f64) -> Self {
        let p = &params;
        let s = &p.spring;
        let vertical = Linear::body_on_springs(
            &nm,
            p,
            s.vertical_n_per_m,
            s.vertical_n_s_per_m,
            p.module_mass_kg,
        );
        let lateral = Linear::body_on_springs(
            &nm,
            p,
            s.lateral_n_per_m,
            s.lateral_n_s_per_m,
            p.module_mass_kg,
        );
        let n = p.count + 2;
        let state = ModuleState {
            vertical: Dofs::zero(n),
            lateral: Dofs::zero(n),
            pitch: Dofs::zero(p.count),
        };
        let on_module = offsets
            .iter()
            .enumerate()
            .map(|(k, d)| d - p.centre_m[p.module_of(k)])
            .collect();
        Self {
            module_weight_n: weight_n / p.count as f64,
            body_load_n: 0.0,
            nm,
            vertical,
            lateral,
            on_module,
            trial: state.clone(),
            state,
            memory_v: vec![0.0; n],
            memory_l: vec![0.0; n],
            load_v: vec![0.0; n],
            load_l: vec![0.0; n],
            params,
        }
    }

    pub fn params(&self) -> &ModuleParams {
        &self.params
    }

    /// Prepares a step from the committed state (the loads' memory terms).
    pub fn begin_step(&mut self) {
        self.vertical
            .memory(&self.nm, &self.state.vertical, &mut self.memory_v);
        self.lateral
            .memory(&self.nm, &self.state.lateral, &mut self.memory_l);
    }

    /// The trial state at the step's end under the magnets' forces `z`, `y` (N, on the magnets:
    /// up, +y) and the lateral control force on each module `control` (N).
    pub fn advance(&mut self, z: &[f64], y: &[f64], control: &[f64]) {
        let p = &self.params;
        let n = p.per_module;
        self.load_v[0] = -self.body_load_n;
        self.load_v[1] = 0.0;
        self.load_l[0] = 0.0;
        self.load_l[1] = 0.0;
        for m in 0..p.count {
            let (zs, ys) = (&z[m * n..(m + 1) * n], &y[m * n..(m + 1) * n]);
            let es = &self.on_module[m * n..(m + 1) * n];
            self.load_v[2 + m] = zs.iter().sum::<f64>() - self.module_weight_n;
            self.load_l[2 + m] = ys.iter().sum::<f64>() + control[m];
            // The module's pitch is free (its spring sits at its centre): moment / inertia.
            let moment: f64 = zs.iter().zip(es).map(|(f, e)| e * f).sum();
            let s = &self.state.pitch;
            let a_new = moment / p.module_inertia_kgm2;
            let t = &mut self.trial.pitch;
            t.a[m] = a_new;
            t.u[m] = self.nm.displacement(s.u[m], s.v[m], s.a[m], a_new);
            t.v[m] = self.nm.velocity(s.v[m], s.a[m], a_new);
        }
        self.vertical.advance(
            &self.nm,
            &self.state.vertical,
            &self.memory_v,
            &self.load_v,
            &mut self.trial.vertical,
        );
        self.lateral.advance(
            &self.nm,
            &self.state.lateral,
            &self.memory_l,
            &self.load_l,
            &mut self.trial.lateral,
        );
    }

    /// Magnet k's motion in the trial state.
    #[inline]
    pub fn magnet(&self, k: usize) -> MagnetMotion {
        motion(&self.trial, self.params.module_of(k), self.on_module[k])
    }

    /// Magnet k's motion in the committed state.
    pub fn magnet_now(&self, k: usize) -> MagnetMotion {
        motion(&self.state, self.params.module_of(k), self.on_module[k])
    }

    /// Takes the trial state as the step's end.
    pub fn commit(&mut self) {
        std::mem::swap(&mut self.state, &mut self.trial);
        // The trial's vectors are overwritten in full by the next `advance`.
    }

    /// The body as the rigid car's four DOFs (lateral, yaw, vertical, pitch).
    pub fn body(&self) -> CarState {
        let (v, l) = (&self.state.vertical, &self.state.lateral);
        let mut c = CarState::default();
        for (dst, s, i) in [
            (LATERAL, l, 0),
            (YAW, l, 1),
            (VERTICAL, v, 0),
            (PITCH, v, 1),
        ] {
            c.u[dst] = s.u[i];
            c.v[dst] = s.v[i];
            c.a[dst] = s.a[i];
        }
        c
    }

    /// Module m's motion.
    pub fn module(&self, m: usize) -> ModuleMotion {
        let s = &self.state;
        ModuleMotion {
            z_m: s.vertical.u[2 + m],
            pitch_rad: s.pitch.u[m],
            y_m: s.lateral.u[2 + m],
            a_z_m_s2: s.vertical.a[2 + m],
            a_y_m_s2: s.lateral.a[2 + m],
        }
    }

    /// Displaces one of the body's DOFs ([`crate::car`] order) by `by`.
    pub fn displace_body(&mut self, dof: usize, by: f64) {
        let s = &mut self.state;
        match dof {
            LATERAL => s.lateral.u[0] += by,
            YAW => s.lateral.u[1] += by,
            VERTICAL => s.vertical.u[0] += by,
            _ => s.vertical.u[1] += by,
        }
    }

    /// A payload of `kg` on the body at its midpoint (heave: its mass and weight).
    pub fn add_payload(&mut self, kg: f64) {
        self.vertical.mass[0] += kg;
        self.body_load_n += kg * GRAVITY_M_PER_S2;
        // The effective stiffness changed with the mass.
        self.vertical = self.vertical.rebuilt(&self.nm);
    }

    /// The mechanical energy of the suspension (J): the kinetic energy of body and modules and
    /// the air springs' elastic energy (about the static point).
    pub fn energy(&self) -> f64 {
        let s = &self.state;
        let pitch: f64 = (0..self.params.count)
            .map(|m| 0.5 * self.params.module_inertia_kgm2 * s.pitch.v[m].powi(2))
            .sum();
        self.vertical.energy(&s.vertical) + self.lateral.energy(&s.lateral) + pitch
    }
}

impl Linear {
    /// The same system with its effective stiffness inverted again (after a mass changed).
    fn rebuilt(&self, nm: &Newmark) -> Self {
        let n = self.n;
        let eff = DMatrix::from_fn(n, n, |r, s| {
            self.stiffness[r * n + s]
                + nm.a1 * self.damping[r * n + s]
                + if r == s { nm.a0 * self.mass[r] } else { 0.0 }
        });
        let inv = eff.try_inverse().expect("positive definite");
        Self {
            inv_eff: (0..n * n).map(|i| inv[(i / n, i % n)]).collect(),
            ..self.clone()
        }
    }
}

#[inline]
fn motion(s: &ModuleState, m: usize, e: f64) -> MagnetMotion {
    let (v, l, p) = (&s.vertical, &s.lateral, &s.pitch);
    MagnetMotion {
        disp: (l.u[2 + m], v.u[2 + m] + e * p.u[m]),
        rate: (l.v[2 + m], v.v[2 + m] + e * p.v[m]),
        acc: (l.a[2 + m], v.a[2 + m] + e * p.a[m]),
    }
}

/// Each module's lateral control force from the car's lateral force `g` and yaw moment `mz`
/// and the magnets' shares of them (see `simulation::control_shares`): the sum of its magnets'.
pub fn module_controls(
    shares: &[(f64, f64)],
    per_module: usize,
    g: f64,
    mz: f64,
    out: &mut [f64; MAX_MAGNETS],
) {
    for (o, s) in out.iter_mut().zip(shares.chunks(per_module)) {
        *o = s.iter().map(|(a, b)| a * g + b * mz).sum();
    }
}
