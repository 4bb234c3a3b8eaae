//! The one seam every run goes through: [`Simulation::step`] advances one period given the
//! command, deterministically (no clock, no threads, no allocation), and
//! [`Simulation::sample`] reports what the magnets' electronics measure.
//!
//! A step of the incremental-iterative scheme (Sec. 6):
//! 1. *kinematics* — place the magnets at t + Δt (constant speed), sample the ground at every
//!    support with its wave-passage lag, read the rail profile;
//! 2. *predictor* — move every span with all loads but the magnets'; guess the magnet forces
//!    from the last step;
//! 3. *corrector* — from the guessed forces, Newmark gives the car and the loaded spans at
//!    t + Δt, hence the gaps, the coil state (Eq. 30) and new forces (Eqs. 6–8);
//! 4. *equilibrium check* — repeat 3 until the unbalanced force norm (Eq. 45) is below the
//!    tolerance. The modal equations are met exactly for given forces, so the unbalance is the
//!    change of the magnet forces between iterations.
//!
//! A step's command may change within it ([`Simulation::step_drive`], the `arrival` command
//! timing): the coils are integrated segment by segment (the gap taken linear over the step)
//! and the lateral force and yaw moment are held at their time-weighted mean.

use crate::car::{CarLoads, CarState, LATERAL, PITCH, VERTICAL, YAW};
use crate::guideway::{Direction, Guideway, RailMotion, Stations};
use crate::magnet::{MagnetForce, MagnetModel};
use crate::model::Model;
use crate::modules::{self, ModuleCar};
use crate::newmark::Newmark;
use crate::timing::{Drive, MAX_SWITCHES};
use maglev_shared::messages::{CarSample, Command, MagnetSample, StateSample};
use maglev_shared::params::ModelKind;
use maglev_shared::scenario::VehicleKind;

/// Eq. 45's tolerance on the unbalanced force norm (N).
pub const TOLERANCE_N: f64 = 1.0e-3;
/// Iterations allowed per step before the step is counted as unconverged.
pub const MAX_ITERATIONS: u32 = 50;
/// Under-relaxation of the force iteration while a skid touches the rail.
const CONTACT_RELAXATION: f64 = 0.3;
/// The least it is relaxed to when the iteration still diverges.
const MIN_RELAXATION: f64 = 0.05;

/// Per-magnet state at the end of the last step.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct MagnetState {
    /// γ = i/h_z (A/m), the coil's state.
    pub gamma: f64,
    pub gap_z_m: f64,
    pub gap_z_rate: f64,
    pub offset_y_m: f64,
    pub offset_y_rate: f64,
    /// Voltage applied over the last step (V).
    pub voltage_v: f64,
    pub force: MagnetForce,
}

/// How the last step went.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StepReport {
    pub iterations: u32,
    /// Unbalanced force norm left (N).
    pub residual_n: f64,
    pub converged: bool,
    /// Magnets whose commanded voltage was at or beyond the supply limit.
    pub saturated: u32,
}

#[derive(Debug)]
pub struct Simulation {
    model: Model,
    nm: Newmark,
    guideway: Guideway,
    stations: Stations,
    magnet_model: MagnetModel,
    mass: [f64; 4],
    offsets: Vec<f64>,
    step: u64,
    t: f64,
    car: CarState,
    magnets: Vec<MagnetState>,
    /// Control loads applied over the last step (N, N·m).
    lateral_force_n: f64,
    yaw_moment_nm: f64,
    last: StepReport,
    // Scratch, reused every step.
    trial: Vec<MagnetState>,
    rail_force_z: Vec<f64>,
    rail_force_y: Vec<f64>,
    /// The rail's motion under each magnet, vertical and lateral.
    rail_z: Vec<RailMotion>,
    rail_y: Vec<RailMotion>,
    /// (r, ṙ) of the vertical and the lateral (alignment) profile under each magnet.
    irregularity: Vec<(f64, f64)>,
    alignment: Vec<(f64, f64)>,
    /// Per magnet, its share of the lateral control force and of the yaw moment (1, 1/m) when
    /// the model reacts them on the girders (EMS: the magnets produce them); `None` otherwise.
    control_shares: Option<Vec<(f64, f64)>>,
    /// The car's weight and heaving mass, with any payload added (N, kg).
    weight_n: f64,
    /// The scenario's payload, until it is added.
    payload_due: Option<(f64, f64)>,
    /// The module car's modules and body (`car = "modules"`); `car` then mirrors its body.
    modules: Option<ModuleCar>,
    /// Scratch: per magnet its (lateral, vertical) displacement and rate in the trial state.
    motion: Vec<[f64; 4]>,
}

impl Simulation {
    pub fn new(model: Model) -> Self {
        let nm = Newmark::new(model.dt_s);
        let k = match model.kind() {
            VehicleKind::None => 0,
            _ => model.vehicle.magnets,
        };
        let mut guideway = Guideway::new(
            model.guideway,
            model.scenario.modes,
            nm,
            model.scenario.rigid_guideway,
        );
        for &j in &model.scenario.record_spans {
            guideway.watch(j.wrapping_sub(1));
        }
        let v = &model.vehicle;
        let offsets: Vec<f64> = (0..k).map(|i| v.magnet_offset_m(i)).collect();
        let shares =
            (model.scenario.model == ModelKind::Ems && k > 0).then(|| control_shares(&offsets));
        let magnet_model = MagnetModel::new(v, model.scenario.model);
        let nominal = MagnetState {
            gamma: v.gamma_z0(),
            gap_z_m: v.gap_z0_m,
            offset_y_m: v.gap_y0_m,
            voltage_v: v.voltage0_v(),
            force: magnet_model.force(v.gamma_z0(), v.gap_z0_m, 0.0, v.gap_y0_m),
            ..MagnetState::default()
        };
        let m0 = v.total_mass_kg();
        let modules = model
            .modules
            .clone()
            .filter(|_| k > 0)
            .map(|p| ModuleCar::new(p, nm, &offsets, v.weight_n()));
        let mut sim = Self {
            nm,
            guideway,
            stations: Stations::new(k, model.scenario.modes),
            magnet_model,
            mass: [m0, v.inertia_kgm2, m0, v.inertia_kgm2],
            offsets,
            step: 0,
            t: 0.0,
            car: CarState::default(),
            magnets: vec![nominal; k],
            // The LQR's static offset (Eq. 28) balances the nominal guidance forces; vehicles
            // without magnets have no control loads.
            lateral_force_n: model.controller_setup().map_or(0.0, |s| s.lateral_static_n),
            yaw_moment_nm: 0.0,
            last: StepReport::default(),
            trial: vec![nominal; k],
            rail_force_z: vec![0.0; k],
            rail_force_y: vec![0.0; k],
            rail_z: vec![RailMotion::default(); k],
            rail_y: vec![RailMotion::default(); k],
            irregularity: vec![(0.0, 0.0); k],
            alignment: vec![(0.0, 0.0); k],
            control_shares: shares,
            weight_n: v.weight_n(),
            payload_due: (model.scenario.payload_kg != 0.0)
                .then_some((model.scenario.payload_at_s, model.scenario.payload_kg)),
            modules,
            motion: vec![[0.0; 4]; k],
            model,
        };
        sim.place(0.0);
        // Without a car every span is read alike (the guideway studies): none is put apart.
        if k > 0 {
            let entry = sim.entry_steps();
            let m = &sim.model;
            sim.guideway
                .prepare(&m.ground, m.scenario.wave_speed, &entry, m.steps);
        }
        sim
    }

    /// For every span, the first step at whose end a magnet stands on it (`u64::MAX` if none
    /// within the run): the car's path is known in advance.
    fn entry_steps(&self) -> Vec<u64> {
        let g = &self.model.guideway;
        let mut entry = vec![u64::MAX; g.spans];
        let mut left = g.spans;
        for k in 1..=self.model.steps {
            let t = k as f64 * self.model.dt_s;
            for i in 0..self.offsets.len() {
                if let Some(j) = Stations::span_of(g, self.model.magnet_x(i, t)) {
                    if entry[j] == u64::MAX {
                        entry[j] = k;
                        left -= 1;
                    }
                }
            }
            if left == 0 {
                break;
            }
        }
        entry
    }

    pub fn model(&self) -> &Model {
        &self.model
    }

    pub fn guideway(&self) -> &Guideway {
        &self.guideway
    }

    /// The guideway, for the checks that its shortcuts change nothing.
    pub fn guideway_mut(&mut self) -> &mut Guideway {
        &mut self.guideway
    }

    pub fn car(&self) -> &CarState {
        &self.car
    }

    pub fn magnets(&self) -> &[MagnetState] {
        &self.magnets
    }

    pub fn offsets(&self) -> &[f64] {
        &self.offsets
    }

    pub fn stations(&self) -> &Stations {
        &self.stations
    }

    pub fn time_s(&self) -> f64 {
        self.t
    }

    pub fn step_index(&self) -> u64 {
        self.step
    }

    pub fn last_step(&self) -> StepReport {
        self.last
    }

    pub fn control_loads(&self) -> (f64, f64) {
        (self.lateral_force_n, self.yaw_moment_nm)
    }

    /// True once the scenario's duration has been simulated.
    pub fn finished(&self) -> bool {
        self.step >= self.model.steps
    }

    /// What the magnets' electronics and the car's inertial unit measure now.
    pub fn sample(&self, out: &mut StateSample) {
        out.seq = self.step;
        out.t_sim_s = self.t;
        out.magnets = self.magnets.len() as u32;
        let c = &self.car;
        out.car = CarSample {
            lateral_m: c.u[LATERAL],
            lateral_rate_m_per_s: c.v[LATERAL],
            yaw_rad: c.u[YAW],
            yaw_rate_rad_per_s: c.v[YAW],
            vertical_m: c.u[VERTICAL],
            vertical_rate_m_per_s: c.v[VERTICAL],
            pitch_rad: c.u[PITCH],
            pitch_rate_rad_per_s: c.v[PITCH],
        };
        for (o, m) in out.magnet.iter_mut().zip(&self.magnets) {
            *o = MagnetSample {
                gap_z_m: m.gap_z_m,
                gap_z_rate_m_per_s: m.gap_z_rate,
                current_a: MagnetModel::current(m.gamma, m.gap_z_m),
                offset_y_m: m.offset_y_m,
                offset_y_rate_m_per_s: m.offset_y_rate,
            };
        }
    }

    /// Places the magnets and samples ground and rail for time `t`.
    fn place(&mut self, t: f64) {
        let model = &self.model;
        let k = self.offsets.len();
        self.stations
            .place(&model.guideway, (0..k).map(|i| model.magnet_x(i, t)));
        self.guideway.set_support_motion(
            &model.ground,
            model.scenario.wave_speed,
            t,
            &self.stations,
        );
        let v = model.speed_m_per_s;
        for (i, (r, a)) in self
            .irregularity
            .iter_mut()
            .zip(&mut self.alignment)
            .enumerate()
        {
            let x = self.stations.x[i];
            // The rate along the moving magnet, v·r'(x), by a central difference.
            let h = 0.01;
            let slope = (model.irregularity.at(x + h) - model.irregularity.at(x - h)) / (2.0 * h);
            *r = (model.irregularity.at(x), v * slope);
            if !model.alignment.is_none() {
                let slope = (model.alignment.at(x + h) - model.alignment.at(x - h)) / (2.0 * h);
                *a = (model.alignment.at(x), v * slope);
            }
        }
    }

    /// Advances one period Δt with `cmd` held over it.
    pub fn step(&mut self, cmd: &Command) -> StepReport {
        self.step_segments(&[(0.0, 1.0, cmd)])
    }

    /// Advances one period Δt driven by `drive`: the commands that act over it, in turn.
    pub fn step_drive(&mut self, drive: &Drive) -> StepReport {
        let end = drive.end();
        let mut segments = [(0.0, 1.0, end); MAX_SWITCHES + 1];
        let mut n = 0;
        for (s, seg) in segments.iter_mut().zip(drive.segments()) {
            *s = seg;
            n += 1;
        }
        self.step_segments(&segments[..n])
    }

    /// One step under `segments`: (from, to, command), fractions of the step covering [0, 1].
    fn step_segments(&mut self, segments: &[(f64, f64, &Command)]) -> StepReport {
        let t_new = (self.step + 1) as f64 * self.model.dt_s;
        if let Some((at_s, kg)) = self.payload_due {
            if t_new > at_s {
                self.add_payload(kg);
                self.payload_due = None;
            }
        }
        self.place(t_new);
        self.guideway.predict(&self.stations);
        self.last = match self.model.kind() {
            VehicleKind::None => StepReport {
                converged: true,
                ..StepReport::default()
            },
            VehicleKind::MovingForce => {
                let p = self.model.vehicle.weight_n() / self.model.vehicle.magnets as f64;
                self.rail_force_z.fill(-p);
                self.guideway
                    .apply_forces(Direction::Vertical, &self.stations, &self.rail_force_z);
                StepReport {
                    converged: true,
                    ..StepReport::default()
                }
            }
            VehicleKind::Mg1 | VehicleKind::Mg2 => self.solve_maglev(segments),
        };
        self.guideway.commit(&self.stations);
        self.step += 1;
        self.t = t_new;
        self.last
    }

    /// Displaces the car's rigid-body DOF `dof` (see [`crate::car`]) by `by` (m or rad), as an
    /// initial disturbance for step-response studies (the Z-N tuning run). The gaps follow at
    /// the next step.
    pub fn displace_car(&mut self, dof: usize, by: f64) {
        self.car.u[dof] += by;
        if let Some(m) = &mut self.modules {
            m.displace_body(dof, by);
        }
    }

    /// Adds a payload of `kg` at the car's midpoint (heave only: its weight and mass; the pitch
    /// and yaw inertia are unchanged). Negative removes one.
    pub fn add_payload(&mut self, kg: f64) {
        self.mass[VERTICAL] += kg;
        self.weight_n += kg * maglev_shared::params::GRAVITY_M_PER_S2;
        if let Some(m) = &mut self.modules {
            m.add_payload(kg);
        }
    }

    /// The module car's modules and body, if the car is on modules.
    pub fn module_car(&self) -> Option<&ModuleCar> {
        self.modules.as_ref()
    }

    /// The magnet model this simulation flies on.
    pub fn magnet_model(&self) -> &MagnetModel {
        &self.magnet_model
    }

    /// Advances the clock by one period without any physics: the state stays as it is. For
    /// measuring the loop's transport alone (`maglev-plant run --no-physics`).
    pub fn step_frozen(&mut self) {
        self.step += 1;
        self.t = self.step as f64 * self.model.dt_s;
        self.last = StepReport {
            converged: true,
            ..StepReport::default()
        };
    }

    /// Stages 3–4 for the magnet-borne car, under the step's command segments.
    fn solve_maglev(&mut self, segments: &[(f64, f64, &Command)]) -> StepReport {
        let v = self.model.vehicle;
        let limit = self.model.control.supply_limit_v;
        let k = self.offsets.len();
        let (_, _, end) = segments[segments.len() - 1];
        // The supply saturates whatever was asked (counted on the command acting at the end).
        let mut saturated = 0;
        for (m, &volts) in self.trial.iter_mut().zip(&end.voltage_v[..k]) {
            m.voltage_v = volts.clamp(-limit, limit);
            saturated += u32::from(volts.is_nan() || volts.abs() >= limit);
        }
        // Forces applied as such act with their time-weighted mean (one segment: exactly).
        let weighted = |f: fn(&Command) -> f64| {
            let (from, to, first) = segments[0];
            let rest = segments[1..].iter().map(|&(a, b, c)| (b - a) * f(c));
            rest.fold((to - from) * f(first), |sum, x| sum + x)
        };
        self.lateral_force_n = weighted(|c| c.lateral_force_n);
        self.yaw_moment_nm = weighted(|c| c.yaw_moment_nm);
        // Predictor: the forces of the last step.
        let mut force: [MagnetForce; maglev_shared::params::MAX_MAGNETS] =
            [MagnetForce::default(); maglev_shared::params::MAX_MAGNETS];
        for (f, m) in force.iter_mut().zip(&self.magnets) {
            *f = m.force;
        }
        let speed = self.model.speed_m_per_s;
        let mut report = StepReport {
            saturated,
            ..StepReport::default()
        };
        let mut car_new = self.car;
        if let Some(mc) = &mut self.modules {
            mc.begin_step();
        }
        let (mut relaxation, mut last_unbalance_sq) = (CONTACT_RELAXATION, f64::INFINITY);
        for iteration in 1..=MAX_ITERATIONS {
            // Corrector: car and loaded spans under the guessed forces.
            match &mut self.modules {
                None => {
                    let mut loads: CarLoads = [
                        self.lateral_force_n,
                        self.yaw_moment_nm,
                        -self.weight_n,
                        0.0,
                    ];
                    for (i, f) in force[..k].iter().enumerate() {
                        let d = self.offsets[i];
                        loads[LATERAL] += f.y_n;
                        loads[YAW] += d * f.y_n;
                        loads[VERTICAL] += f.z_n;
                        loads[PITCH] += d * f.z_n;
                        self.rail_force_z[i] = -f.z_n;
                        self.rail_force_y[i] = match &self.control_shares {
                            Some(shares) => {
                                let (g, m) = shares[i];
                                -f.y_n - (g * self.lateral_force_n + m * self.yaw_moment_nm)
                            }
                            None => -f.y_n,
                        };
                    }
                    car_new = self.car.advanced(&self.nm, &self.mass, &loads);
                    for (m, &d) in self.motion.iter_mut().zip(&self.offsets) {
                        let (lat, vert) = car_new.point_disp(d);
                        let (lat_v, vert_v) = car_new.point_vel(d);
                        *m = [lat, vert, lat_v, vert_v];
                    }
                }
                Some(mc) => {
                    // The magnets' forces on their modules, the lateral control force and yaw
                    // moment shared out to the modules (the magnets produce them), the girders
                    // under each magnet the reaction of both.
                    let shares = self
                        .control_shares
                        .as_deref()
                        .expect("the module car flies the EMS");
                    let mut z = [0.0; maglev_shared::params::MAX_MAGNETS];
                    let mut y = [0.0; maglev_shared::params::MAX_MAGNETS];
                    let mut control = [0.0; maglev_shared::params::MAX_MAGNETS];
                    let (g, mz) = (self.lateral_force_n, self.yaw_moment_nm);
                    for (i, f) in force[..k].iter().enumerate() {
                        let (sg, sm) = shares[i];
                        z[i] = f.z_n;
                        y[i] = f.y_n;
                        self.rail_force_z[i] = -f.z_n;
                        self.rail_force_y[i] = -f.y_n - (sg * g + sm * mz);
                    }
                    modules::module_controls(shares, mc.params().per_module, g, mz, &mut control);
                    mc.advance(&z[..k], &y[..k], &control);
                    for (i, m) in self.motion.iter_mut().enumerate() {
                        let q = mc.magnet(i);
                        *m = [q.disp.0, q.disp.1, q.rate.0, q.rate.1];
                    }
                }
            }
            self.guideway
                .apply_forces(Direction::Vertical, &self.stations, &self.rail_force_z);
            self.guideway
                .apply_forces(Direction::Lateral, &self.stations, &self.rail_force_y);
            // Gaps, coils and the forces they give.
            self.guideway
                .rails(Direction::Vertical, &self.stations, speed, &mut self.rail_z);
            self.guideway
                .rails(Direction::Lateral, &self.stations, speed, &mut self.rail_y);
            let mut unbalance_sq = 0.0;
            #[allow(clippy::needless_range_loop)] // i indexes five parallel arrays
            for i in 0..k {
                let [lat, vert, lat_v, vert_v] = self.motion[i];
                let (rz, ry) = (self.rail_z[i], self.rail_y[i]);
                let (r, r_rate) = self.irregularity[i];
                let (a, a_rate) = self.alignment[i];
                let mm = &self.magnet_model;
                let m = &mut self.trial[i];
                m.gap_z_m = mm.gap(v.gap_z0_m, vert, rz.disp_m, r);
                m.gap_z_rate = mm.gap_rate(vert_v, rz.rate_m_per_s, r_rate);
                m.offset_y_m = v.gap_y0_m + lat - ry.disp_m - a;
                m.offset_y_rate = lat_v - ry.rate_m_per_s - a_rate;
                m.gamma = coil_over(
                    mm,
                    self.model.dt_s,
                    limit,
                    &self.magnets[i],
                    segments,
                    i,
                    m.gap_z_m,
                );
                m.force = self
                    .magnet_model
                    .force(m.gamma, m.gap_z_m, m.gap_z_rate, m.offset_y_m);
                unbalance_sq +=
                    (m.force.z_n - force[i].z_n).powi(2) + (m.force.y_n - force[i].y_n).powi(2);
            }
            // On the skids the contact stiffness makes the plain fixed-point map expansive (for
            // MG-2's light pitch mode by a factor of ~2): relax it then. Flying, the map contracts
            // by ~1e-5 and the forces are taken as they are.
            // Should the map still grow (a longer step makes it more expansive), the relaxation
            // is halved each time the unbalance grows.
            let on_skids = self.trial[..k].iter().any(|m| m.force.contact_n != 0.0);
            if on_skids && unbalance_sq > last_unbalance_sq {
                relaxation = (0.5 * relaxation).max(MIN_RELAXATION);
            }
            last_unbalance_sq = unbalance_sq;
            for (f, m) in force[..k].iter_mut().zip(&self.trial) {
                if on_skids {
                    f.z_n += relaxation * (m.force.z_n - f.z_n);
                    f.y_n += relaxation * (m.force.y_n - f.y_n);
                    f.contact_n = m.force.contact_n;
                } else {
                    *f = m.force;
                }
            }
            report.iterations = iteration;
            report.residual_n = unbalance_sq.sqrt();
            if report.residual_n < TOLERANCE_N {
                report.converged = true;
                break;
            }
        }
        self.car = match &mut self.modules {
            None => car_new,
            Some(mc) => {
                mc.commit();
                mc.body()
            }
        };
        self.magnets.copy_from_slice(&self.trial);
        report
    }
}

/// Magnet `i`'s γ at the step's end from its state `last`, its coil integrated over each command
/// segment in turn with the gap taken linear from its last value to `gap_new`.
#[inline]
fn coil_over(
    magnet: &MagnetModel,
    dt: f64,
    limit: f64,
    last: &MagnetState,
    segments: &[(f64, f64, &Command)],
    i: usize,
    gap_new: f64,
) -> f64 {
    let gap0 = last.gap_z_m;
    // The endpoints exactly, so that one segment is the plain step.
    let gap_at = |f: f64| {
        if f == 0.0 {
            gap0
        } else if f == 1.0 {
            gap_new
        } else {
            gap0 + f * (gap_new - gap0)
        }
    };
    let mut gamma = last.gamma;
    for &(from, to, c) in segments {
        gamma = magnet.coil_step(
            (to - from) * dt,
            gamma,
            c.voltage_v[i].clamp(-limit, limit),
            gap_at(from),
            gap_at(to),
        );
    }
    gamma
}

/// Each magnet's share of a lateral force and a yaw moment produced by the K magnets together:
/// f_k = g/K + M_z (d_k − d̄)/Σ(d_j − d̄)², so that Σf_k = g and Σ d_k f_k = M_z (for K = 1, or all
/// magnets at one offset, a moment cannot be produced and only the force is shared).
fn control_shares(offsets: &[f64]) -> Vec<(f64, f64)> {
    let k = offsets.len() as f64;
    let mean = offsets.iter().sum::<f64>() / k;
    let spread: f64 = offsets.iter().map(|d| (d - mean).powi(2)).sum();
    offsets
        .iter()
        .map(|d| {
            let m = if spread > 0.0 {
                (d - mean) / spread
            } else {
                0.0
            };
            (1.0 / k, m)
        })
        .collect()
}
