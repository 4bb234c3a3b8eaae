//! Turning a [`Scenario`] into the immutable inputs of a simulation: parameters, the scaled
//! ground motion and the sampled rail profile. Everything is validated here, before anything
//! runs, so a bad input fails fast with a message that names it. A record named by the scenario
//! is read by the caller (the app) and handed in: the library reads no files.

use crate::excitation::ground_motion::{GroundMotion, GroundMotionError};
use crate::excitation::irregularity::{self, Irregularity, IrregularityError, IrregularityParams};
use crate::excitation::record::{self, Record};
use crate::magnet::MagnetModel;
use crate::modules::ModuleParams;
use maglev_controller::design::{self, Levitation, SetupError};
use maglev_controller::ems::{MODULE_WEIGHTS, WEIGHTS};
use maglev_controller::{ControlLaw, LawError};
use maglev_shared::messages::ControllerSetup;
use maglev_shared::params::{
    CarKind, ControlParams, GuidewayParams, ModelKind, ParamError, VehicleParams, VehiclePreset,
};
use maglev_shared::scenario::{Scenario, ScenarioError, VehicleKind, EMBEDDED_RECORD};

/// Everything a run needs, resolved and checked.
#[derive(Debug, Clone)]
pub struct Model {
    pub scenario: Scenario,
    pub guideway: GuidewayParams,
    /// The car's parameters. For `moving-force` they give the load (p0/K) and its spacing; for
    /// `none` they are unused.
    pub vehicle: VehicleParams,
    pub control: ControlParams,
    pub ground: GroundMotion,
    /// The vertical rail profile (Eq. 46) and the lateral (alignment) one.
    pub irregularity: Irregularity,
    pub alignment: Irregularity,
    /// The controller's gain sheet, for a controlled vehicle.
    pub setup: Option<ControllerSetup>,
    /// The module car's parameters (`car = "modules"`); `None` for the rigid car.
    pub modules: Option<ModuleParams>,
    pub speed_m_per_s: f64,
    pub dt_s: f64,
    pub duration_s: f64,
    pub steps: u64,
}

#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    #[error(transparent)]
    Params(#[from] ParamError),
    #[error("the scenario names the record file {0}: read it and build with Model::with_record")]
    RecordNotGiven(String),
    #[error("ground motion: {0}")]
    Ground(#[from] GroundMotionError),
    #[error("rail irregularity: {0}")]
    Irregularity(#[from] IrregularityError),
    #[error("controller design")]
    Design(#[from] SetupError),
    #[error("the run would take {steps} steps (duration {duration_s} s at dt = {dt_s} s): more than the limit of {limit}")]
    TooManySteps {
        steps: u64,
        duration_s: f64,
        dt_s: f64,
        limit: u64,
    },
}

/// Refuse runs that could never finish (a typo in dt): 10⁹ steps is hours of work.
const STEP_LIMIT: u64 = 1_000_000_000;

impl Model {
    /// Builds the model of a scenario that uses the embedded record (or no seismic input).
    pub fn build(scenario: &Scenario) -> Result<Self, ModelError> {
        if scenario.seismic && scenario.ground_motion != EMBEDDED_RECORD {
            return Err(ModelError::RecordNotGiven(scenario.ground_motion.clone()));
        }
        Self::assemble(scenario, None)
    }

    /// Builds the model with the record the scenario's `ground_motion` names, already parsed.
    pub fn with_record(scenario: &Scenario, record: &Record) -> Result<Self, ModelError> {
        Self::assemble(scenario, Some(record))
    }

    fn assemble(scenario: &Scenario, given: Option<&Record>) -> Result<Self, ModelError> {
        scenario.validate()?;
        let mut guideway = GuidewayParams::paper();
        guideway.spans = scenario.spans;
        let preset = match scenario.vehicle {
            VehicleKind::Mg1 => VehiclePreset::Mg1,
            _ => VehiclePreset::Mg2,
        };
        let mut vehicle = VehicleParams::preset(preset);
        // Another K keeps Table 2's total magnet mass (K·m_w = 3000 kg), hence M0 and p0: a
        // study over K then changes the number of magnets, not the car's weight.
        let k = scenario.magnet_count();
        vehicle.magnet_mass_kg *= vehicle.magnets as f64 / k as f64;
        vehicle.magnets = k;
        // The EMS coil is the physical one: the flux linkage Φ = L(h) i = 2κ0 γ.
        vehicle.gamma0_hm = match (scenario.gamma0_hm, scenario.model) {
            (Some(g), _) => g,
            (None, ModelKind::Paper) => vehicle.gamma0_hm,
            (None, ModelKind::Ems) => 2.0 * vehicle.kappa0(),
        };
        vehicle.validate()?;
        if scenario.payload_kg <= -0.5 * vehicle.total_mass_kg() {
            return Err(ScenarioError::Payload(scenario.payload_kg).into());
        }
        let mut control = ControlParams::preset(preset, scenario.gains);
        control.kp = scenario.kp.unwrap_or(control.kp);
        control.ki = scenario.ki.unwrap_or(control.ki);
        control.lateral_reference = scenario.lateral_reference;
        control.validate()?;

        let speed = scenario.speed_m_per_s();
        let duration_s = scenario
            .duration_s
            .unwrap_or((guideway.length_m() + vehicle.car_length_m) / speed);
        let steps = (duration_s / scenario.dt_s - 1e-9).ceil().max(1.0) as u64;
        if steps > STEP_LIMIT {
            return Err(ModelError::TooManySteps {
                steps,
                duration_s,
                dt_s: scenario.dt_s,
                limit: STEP_LIMIT,
            });
        }

        let ground = if scenario.seismic {
            let embedded;
            let record = match given {
                Some(r) => r,
                None => {
                    embedded = record::embedded_chichi();
                    &embedded
                }
            };
            GroundMotion::new(record, scenario.pga_gal / 100.0)?
        } else {
            GroundMotion::none()
        };
        // Cover every point a magnet reaches: from the last magnet's start to the front's end.
        let (x_start, x_end) = (-vehicle.car_length_m, speed * duration_s + 1.0);
        let on_rail = scenario.vehicle != VehicleKind::None;
        let irregularity = if scenario.irregularity && on_rail {
            Irregularity::generate(&IrregularityParams::paper(), scenario.seed, x_start, x_end)?
        } else {
            Irregularity::none()
        };
        let alignment = if scenario.has_lateral_irregularity() && on_rail {
            Irregularity::generate(
                &IrregularityParams::alignment(),
                irregularity::alignment_seed(scenario.seed),
                x_start,
                x_end,
            )?
        } else {
            Irregularity::none()
        };
        let modules =
            (scenario.car == CarKind::Modules).then(|| ModuleParams::of(scenario, &vehicle));
        let setup = match scenario.vehicle {
            VehicleKind::Mg1 | VehicleKind::Mg2 => Some(design::setup(
                &designed_for(&vehicle, modules.as_ref()),
                &control,
                scenario.dt_s,
                &levitation(scenario, &vehicle, modules.as_ref()),
            )?),
            VehicleKind::MovingForce | VehicleKind::None => None,
        };
        Ok(Self {
            scenario: scenario.clone(),
            guideway,
            vehicle,
            control,
            ground,
            irregularity,
            alignment,
            setup,
            modules,
            speed_m_per_s: speed,
            dt_s: scenario.dt_s,
            duration_s,
            steps,
        })
    }

    pub fn kind(&self) -> VehicleKind {
        self.scenario.vehicle
    }

    /// The controller's view of the model: what a controller is sent when it attaches (for a
    /// controlled vehicle).
    pub fn controller_setup(&self) -> Option<ControllerSetup> {
        self.setup
    }

    /// The control law of the model's vehicle, if it is controlled (mg1, mg2).
    pub fn control_law(&self) -> Result<Option<ControlLaw>, LawError> {
        self.setup.as_ref().map(ControlLaw::new).transpose()
    }

    /// One magnet of the car, linearised at its operating point (h_z0, γ_z0, h_y0), carrying
    /// `mass_kg`: the model the EMS law is designed on.
    pub fn magnet_plant(&self, mass_kg: f64) -> maglev_controller::ems::MagnetPlant {
        magnet_plant(&self.scenario, &self.vehicle, mass_kg)
    }

    /// Half-width of the band the gap is judged against by default: ±50 % of h_z0 for the
    /// physical magnet; ±15 mm for the paper's, whose unregulated gap swings by more than
    /// ±10 mm over the flexible guideway (README, "Timing margins").
    pub fn default_gap_band_m(&self) -> f64 {
        match self.scenario.model {
            ModelKind::Paper => PAPER_GAP_BAND_M,
            ModelKind::Ems => EMS_GAP_BAND_FRACTION * self.vehicle.gap_z0_m,
        }
    }

    /// Position along the guideway of magnet k (0 = front) at time t: the front magnet enters
    /// span 1 at t = 0 and the others follow at the spacing l/K (Eq. 3's t_k = (k−1)d/v).
    pub fn magnet_x(&self, k: usize, t: f64) -> f64 {
        self.speed_m_per_s * t - k as f64 * self.vehicle.car_length_m / self.vehicle.magnets as f64
    }
}

/// The paper's default gap band (m), see [`Model::default_gap_band_m`].
pub const PAPER_GAP_BAND_M: f64 = 0.015;
/// The physical magnet's default gap band, as a fraction of h_z0.
pub const EMS_GAP_BAND_FRACTION: f64 = 0.5;

/// How the scenario's car levitates: the design the plant computes the gains from. On the
/// module car each magnet's loop is designed for its module: the module's mass per magnet, with
/// its share of the air spring's stiffness to a body that, at the loop's frequencies, barely
/// moves (docs/MODEL.md §10.3).
fn levitation(
    scenario: &Scenario,
    vehicle: &VehicleParams,
    modules: Option<&ModuleParams>,
) -> Levitation {
    match scenario.model {
        ModelKind::Paper => Levitation::PaperPi,
        ModelKind::Ems => Levitation::Ems {
            magnet: match modules {
                None => magnet_plant(
                    scenario,
                    vehicle,
                    vehicle.total_mass_kg() / vehicle.magnets as f64,
                ),
                Some(p) => module_magnet_plant(scenario, vehicle, p),
            },
            weights: scenario.ems_weights.unwrap_or(match modules {
                None => WEIGHTS,
                Some(_) => MODULE_WEIGHTS,
            }),
            design_period_s: scenario.design_period_s.unwrap_or(scenario.dt_s),
            groups: modules.map_or(1, |p| p.count as u32),
        },
    }
}

/// The vehicle the lateral and yaw laws are designed for: the module car's yaw inertia is its
/// body's and its modules' (the paper's I_T is the rigid car's).
fn designed_for(vehicle: &VehicleParams, modules: Option<&ModuleParams>) -> VehicleParams {
    match modules {
        None => *vehicle,
        Some(p) => VehicleParams {
            inertia_kgm2: p.yaw_inertia_kgm2(),
            ..*vehicle
        },
    }
}

/// One magnet of a module at its operating point: the module's mass per magnet, the air
/// spring's stiffness per magnet added to the gap stiffness (the body held).
pub fn module_magnet_plant(
    scenario: &Scenario,
    v: &VehicleParams,
    p: &ModuleParams,
) -> maglev_controller::ems::MagnetPlant {
    let mut plant = magnet_plant(scenario, v, p.magnet_mass_kg());
    plant.force_per_gap += p.spring.vertical_n_per_m / p.per_module as f64;
    plant
}

fn magnet_plant(
    scenario: &Scenario,
    v: &VehicleParams,
    mass_kg: f64,
) -> maglev_controller::ems::MagnetPlant {
    MagnetModel::new(v, scenario.model).linearized(mass_kg, v.gamma_z0(), v.gap_z0_m, v.gap_y0_m)
}
