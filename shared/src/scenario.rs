//! A run's settings: what `--scenario FILE.toml` holds and what every run writes back to
//! `DIR/scenario.toml`, so that any run can be repeated exactly.

use crate::params::{
    AirSpring, CarKind, EmsWeights, GainSet, LateralReference, ModelKind, MAX_MAGNETS,
};
use crate::units::show;
use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// Which vehicle model crosses the guideway.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum VehicleKind {
    /// Table 2's MG-1 (6 magnets), full magnet–guideway interaction.
    Mg1,
    /// Table 2's MG-2 (16 magnets), full interaction.
    Mg2,
    /// K constant forces p0/K travelling at speed v: the classic moving-load baseline.
    MovingForce,
    /// No vehicle: the guideway alone (seismic checks).
    None,
}

impl VehicleKind {
    pub fn name(self) -> &'static str {
        match self {
            Self::Mg1 => "mg1",
            Self::Mg2 => "mg2",
            Self::MovingForce => "moving-force",
            Self::None => "none",
        }
    }
}

impl FromStr for VehicleKind {
    type Err = ScenarioError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "mg1" | "mg-1" => Ok(Self::Mg1),
            "mg2" | "mg-2" => Ok(Self::Mg2),
            "moving-force" => Ok(Self::MovingForce),
            "none" => Ok(Self::None),
            other => Err(ScenarioError::UnknownVehicle(other.to_string())),
        }
    }
}

/// Apparent speed of the seismic wave along the guideway.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum WaveSpeed {
    /// All supports move together (v_s → ∞).
    Uniform,
    /// Finite speed (m/s): support j lags support 0 by j·L/v_s.
    MetersPerSecond(f64),
}

impl WaveSpeed {
    /// Time lag of a support at distance `x_m` from the first one.
    pub fn delay_s(self, x_m: f64) -> f64 {
        match self {
            Self::Uniform => 0.0,
            Self::MetersPerSecond(v) => x_m / v,
        }
    }
}

impl fmt::Display for WaveSpeed {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Uniform => write!(f, "uniform"),
            Self::MetersPerSecond(v) => write!(f, "{v}"),
        }
    }
}

impl FromStr for WaveSpeed {
    type Err = ScenarioError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let s = s.trim();
        if s.eq_ignore_ascii_case("uniform") || s.eq_ignore_ascii_case("inf") {
            return Ok(Self::Uniform);
        }
        match s.parse::<f64>() {
            Ok(v) if v.is_finite() && v > 0.0 => Ok(Self::MetersPerSecond(v)),
            _ => Err(ScenarioError::WaveSpeed(s.to_string())),
        }
    }
}

impl Serialize for WaveSpeed {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(&self.to_string())
    }
}

impl<'de> Deserialize<'de> for WaveSpeed {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        #[derive(Deserialize)]
        #[serde(untagged)]
        enum Raw {
            Num(f64),
            Text(String),
        }
        match Raw::deserialize(d)? {
            Raw::Num(v) => WaveSpeed::from_str(&v.to_string()),
            Raw::Text(t) => WaveSpeed::from_str(&t),
        }
        .map_err(serde::de::Error::custom)
    }
}

/// When a period's command takes effect in simulated time (docs/MODEL.md §8).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum CommandTiming {
    /// At the instant it arrived, counted from its period's start: the previous command holds
    /// until then (in lockstep and `simulate`, arrival is emulated: `command_delay_s` and the
    /// timing faults). A late reply still acts when it arrives, unless a newer one already has.
    #[default]
    Arrival,
    /// From its period's start, whenever it arrived by the deadline (zero effective latency);
    /// a late reply is discarded.
    PeriodStart,
    /// From the start of the next period: the fixed one-period delay of a classic sampled rig.
    NextPeriod,
}

impl CommandTiming {
    pub const ALL: [CommandTiming; 3] = [Self::Arrival, Self::PeriodStart, Self::NextPeriod];

    pub fn name(self) -> &'static str {
        match self {
            Self::Arrival => "arrival",
            Self::PeriodStart => "period-start",
            Self::NextPeriod => "next-period",
        }
    }
}

impl FromStr for CommandTiming {
    type Err = ScenarioError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::ALL
            .into_iter()
            .find(|t| t.name() == s)
            .ok_or_else(|| ScenarioError::CommandTiming(s.to_string()))
    }
}

/// The longest emulated command delay accepted (s).
pub const MAX_COMMAND_DELAY_S: f64 = 10.0;

/// The longest integration step (s), for both models: the largest any verification covers
/// (docs/MODEL.md §9: the EMS margins' period probes reach 8.7 ms); beyond it nothing checks
/// the integration, and a 10 s step flies the car to 1.4e8 m.
pub const MAX_DT_S: f64 = 0.01;
/// The shortest step (s): a 1 MHz loop, the finest a real-time run's whole-µs period can be.
pub const MIN_DT_S: f64 = 1e-6;
/// The coil constant Γ0 = L·h (H·m) the analyses and the integration hold for: an inductance
/// from 50 nH to 50 kH at the 20 mm gap. Outside it the coil's time constant is so far from
/// any control period that the sampled loop's matrix spans more than the doubles resolve
/// (the eigenvalue iteration on Γ0 = 1e15 takes half a minute to say nothing; 1e30 never
/// converged, 1e-300 overflows).
pub const MIN_GAMMA0_HM: f64 = 1e-9;
pub const MAX_GAMMA0_HM: f64 = 1e3;
/// The finest emulated command delay (s): a nanosecond, what `--command-delay-us` and the fault
/// grammar resolve. A smaller non-zero delay would split a step at an instant the integration
/// cannot resolve (5e-324 s of coil step is an infinite Γ0/h).
pub const COMMAND_DELAY_RESOLUTION_S: f64 = 1e-9;
/// The heaviest payload (kg): 30 times MG-2's 35 t, far past any the magnets lift.
pub const MAX_PAYLOAD_KG: f64 = 1e6;
/// Bounds that no physical scenario comes near, so that a typo is an error, not a day-long run
/// or an overflow: a day of simulated time, 10 000 gal (about 10 g; the largest recorded ground
/// motions are under 4 g), 1 000 km/h, 10 000 spans, 200 modes a span each way.
pub const MAX_DURATION_S: f64 = 86_400.0;
pub const MAX_PGA_GAL: f64 = 10_000.0;
pub const MAX_SPEED_KMH: f64 = 1_000.0;
pub const MAX_SPANS: usize = 10_000;
pub const MAX_MODES: usize = 200;

fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

fn is_rigid(c: &CarKind) -> bool {
    *c == CarKind::Rigid
}

/// Name of the ground-motion record shipped inside the plant.
pub const EMBEDDED_RECORD: &str = "embedded:CHICHI_CHY101-N";

/// Every setting of a run. Defaults are the paper's study at 100 km/h with MG-2.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Scenario {
    /// The paper's model as printed, or a physical EMS (docs/MODEL.md).
    pub model: ModelKind,
    pub vehicle: VehicleKind,
    /// How the car carries its magnets: rigidly (the paper) or on levitation modules under a
    /// body on air springs (docs/MODEL.md §10). Not written when rigid, so that a rigid run's
    /// scenario.toml is what it always was.
    #[serde(skip_serializing_if = "is_rigid")]
    pub car: CarKind,
    /// The module car's air springs; absent: the preset's.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub air_spring: Option<AirSpring>,
    /// Number of magnets K; absent means the preset's (6 for MG-1, 16 for MG-2, 1 otherwise).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub magnets: Option<usize>,
    pub speed_kmh: f64,
    pub spans: usize,
    /// Modes per span in each direction (vertical and lateral).
    pub modes: usize,
    /// Integration step and control period (s).
    pub dt_s: f64,
    /// Simulated duration (s); absent means (N·L + l)/v.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub duration_s: Option<f64>,
    /// A PEER `.AT2` or CSV file, or [`EMBEDDED_RECORD`].
    pub ground_motion: String,
    /// Target peak ground acceleration (gal = cm/s²).
    pub pga_gal: f64,
    pub wave_speed: WaveSpeed,
    pub seismic: bool,
    /// Rail irregularity: `irregularity` switches both profiles; the lateral (alignment) one is
    /// on by default in `ems` and off in `paper` (which has none), unless set here.
    pub irregularity: bool,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub lateral_irregularity: Option<bool>,
    pub seed: u64,
    /// Spans (1-based) whose midspan histories go into timeseries.csv.
    pub record_spans: Vec<usize>,
    pub gains: GainSet,
    /// Override of the preset's K_p / K_i.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub kp: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ki: Option<f64>,
    /// Γ0 of Eq. 30 (H·m); absent means the model's default (8e-5 `paper`, 2κ0 `ems`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub gamma0_hm: Option<f64>,
    /// The period the EMS gains are designed at (s); absent means the run's own period. A run
    /// at another period than its controller was designed for (the `period_s` margin).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub design_period_s: Option<f64>,
    /// A payload added at the car's midpoint at `payload_at_s` (kg; heave only): a step load for
    /// tests of the levitation's integral action and of a held voltage.
    #[serde(skip_serializing_if = "is_zero")]
    pub payload_kg: f64,
    #[serde(skip_serializing_if = "is_zero")]
    pub payload_at_s: f64,
    /// Other weights for the EMS design than the documented ones.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ems_weights: Option<EmsWeights>,
    pub lateral_reference: LateralReference,
    /// Treat the guideway as rigid (no modal response): for checks of the car alone.
    pub rigid_guideway: bool,
    /// When a command takes effect in simulated time.
    pub command_timing: CommandTiming,
    /// An emulated fixed transport delay of every command (s): in lockstep and `simulate`
    /// only (a real-time run has the machine's own).
    #[serde(skip_serializing_if = "is_zero")]
    pub command_delay_s: f64,
    /// Fault schedule (`kill@5`, `stall@2:50ms`, …; see [`crate::faults`]): carried out for real
    /// in a real-time run, in simulated time in lockstep and `simulate`.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub faults: Vec<String>,
}

impl Default for Scenario {
    fn default() -> Self {
        Self {
            model: ModelKind::Paper,
            vehicle: VehicleKind::Mg2,
            car: CarKind::Rigid,
            air_spring: None,
            magnets: None,
            speed_kmh: 100.0,
            spans: 80,
            modes: 20,
            dt_s: 0.001,
            duration_s: None,
            ground_motion: EMBEDDED_RECORD.to_string(),
            pga_gal: 10.8,
            wave_speed: WaveSpeed::MetersPerSecond(100.0),
            seismic: true,
            irregularity: true,
            lateral_irregularity: None,
            seed: 1,
            record_spans: vec![1],
            gains: GainSet::Paper,
            kp: None,
            ki: None,
            gamma0_hm: None,
            design_period_s: None,
            payload_kg: 0.0,
            payload_at_s: 0.0,
            ems_weights: None,
            lateral_reference: LateralReference::Guideway,
            rigid_guideway: false,
            command_timing: CommandTiming::Arrival,
            command_delay_s: 0.0,
            faults: Vec::new(),
        }
    }
}

impl Scenario {
    /// Reads a scenario file; absent keys take their defaults.
    pub fn from_toml_str(text: &str) -> Result<Self, ScenarioError> {
        toml::from_str(text).map_err(|e| ScenarioError::Parse(e.to_string()))
    }

    pub fn to_toml_string(&self) -> String {
        toml::to_string(self).expect("a scenario always serialises")
    }

    pub fn speed_m_per_s(&self) -> f64 {
        self.speed_kmh / 3.6
    }

    /// Whether the rail has a lateral (alignment) irregularity.
    pub fn has_lateral_irregularity(&self) -> bool {
        self.irregularity
            && self
                .lateral_irregularity
                .unwrap_or(self.model == ModelKind::Ems)
    }

    /// The number of magnets this scenario puts under the car.
    pub fn magnet_count(&self) -> usize {
        self.magnets.unwrap_or(match self.vehicle {
            VehicleKind::Mg1 => 6,
            VehicleKind::Mg2 => 16,
            VehicleKind::MovingForce | VehicleKind::None => 1,
        })
    }

    /// Magnets per levitation module of the module car (docs/MODEL.md §10.1): MG-2's 16 in
    /// modules of 4 (four modules, as the four bogies of Korea's UTM), MG-1's 6 in modules of 2
    /// (three, one magnet at each end of an HSST-type module).
    pub fn magnets_per_module(&self) -> usize {
        match self.vehicle {
            VehicleKind::Mg1 => 2,
            _ => 4,
        }
    }

    /// Checks everything that can be checked without reading files.
    pub fn validate(&self) -> Result<(), ScenarioError> {
        let k = self.magnet_count();
        if k == 0 || k > MAX_MAGNETS {
            return Err(ScenarioError::Magnets(k));
        }
        self.validate_car(k)?;
        if !(self.speed_kmh.is_finite() && self.speed_kmh > 0.0) {
            return Err(ScenarioError::NotPositive("speed_kmh", self.speed_kmh));
        }
        let too_large = |name, value, limit| Err(ScenarioError::TooLarge { name, value, limit });
        if self.speed_kmh > MAX_SPEED_KMH {
            return too_large("speed_kmh", self.speed_kmh, MAX_SPEED_KMH);
        }
        if !(self.dt_s.is_finite() && self.dt_s > 0.0) {
            return Err(ScenarioError::NotPositive("dt_s", self.dt_s));
        }
        if self.dt_s > MAX_DT_S {
            return Err(ScenarioError::Step(self.dt_s));
        }
        if self.dt_s < MIN_DT_S {
            return Err(ScenarioError::ShortStep(self.dt_s));
        }
        if let Some(d) = self.duration_s {
            if !(d.is_finite() && d > 0.0) {
                return Err(ScenarioError::NotPositive("duration_s", d));
            }
            if d > MAX_DURATION_S {
                return too_large("duration_s", d, MAX_DURATION_S);
            }
        }
        if self.spans == 0 {
            return Err(ScenarioError::NotPositive("spans", 0.0));
        }
        if self.spans > MAX_SPANS {
            return too_large("spans", self.spans as f64, MAX_SPANS as f64);
        }
        if self.modes == 0 {
            return Err(ScenarioError::NotPositive("modes", 0.0));
        }
        if self.modes > MAX_MODES {
            return too_large("modes", self.modes as f64, MAX_MODES as f64);
        }
        if !(self.pga_gal.is_finite() && self.pga_gal >= 0.0) {
            return Err(ScenarioError::Pga(self.pga_gal));
        }
        if self.pga_gal > MAX_PGA_GAL {
            return too_large("pga_gal", self.pga_gal, MAX_PGA_GAL);
        }
        if let Some(&j) = self
            .record_spans
            .iter()
            .find(|&&j| j == 0 || j > self.spans)
        {
            return Err(ScenarioError::RecordSpan {
                span: j,
                spans: self.spans,
            });
        }
        for (name, v) in [("kp", self.kp), ("ki", self.ki)] {
            if let Some(v) = v {
                if !(v.is_finite() && v >= 0.0) {
                    return Err(ScenarioError::NotPositive(name, v));
                }
            }
        }
        for f in &self.faults {
            f.parse::<crate::faults::Fault>()
                .map_err(|e| ScenarioError::Fault(e.to_string()))?;
        }
        if let Some(g) = self.gamma0_hm {
            if !(g.is_finite() && g > 0.0) {
                return Err(ScenarioError::NotPositive("gamma0_hm", g));
            }
            if !(MIN_GAMMA0_HM..=MAX_GAMMA0_HM).contains(&g) {
                return Err(ScenarioError::Gamma0(g));
            }
        }
        if !(self.payload_kg.is_finite() && self.payload_kg <= MAX_PAYLOAD_KG) {
            return Err(ScenarioError::Payload(self.payload_kg));
        }
        if !(self.payload_at_s.is_finite() && self.payload_at_s >= 0.0) {
            return Err(ScenarioError::NotPositive(
                "payload_at_s",
                self.payload_at_s,
            ));
        }
        if let Some(t) = self.design_period_s {
            if !(t.is_finite() && t > 0.0) {
                return Err(ScenarioError::NotPositive("design_period_s", t));
            }
        }
        if !(self.command_delay_s.is_finite()
            && (0.0..=MAX_COMMAND_DELAY_S).contains(&self.command_delay_s))
        {
            return Err(ScenarioError::CommandDelay(self.command_delay_s));
        }
        if self.command_delay_s > 0.0 && self.command_delay_s < COMMAND_DELAY_RESOLUTION_S {
            return Err(ScenarioError::CommandDelayResolution(self.command_delay_s));
        }
        Ok(())
    }
}

impl Scenario {
    /// The module car's own limits: a magnet-borne vehicle, the EMS model, K a multiple of the
    /// module size with at least two modules (one air spring gives the body no pitch stiffness),
    /// air springs with positive finite stiffness and damping (none undamped or unstable).
    fn validate_car(&self, k: usize) -> Result<(), ScenarioError> {
        if self.car == CarKind::Rigid {
            if self.air_spring.is_some() {
                return Err(ScenarioError::Car(
                    "air_spring is set but car = \"rigid\": the air springs belong to the module car (car = \"modules\")".into(),
                ));
            }
            return Ok(());
        }
        if !matches!(self.vehicle, VehicleKind::Mg1 | VehicleKind::Mg2) {
            return Err(ScenarioError::Car(format!(
                "car = \"modules\" needs a magnet-borne vehicle (mg1 or mg2), not {}",
                self.vehicle.name()
            )));
        }
        if self.model == ModelKind::Paper {
            return Err(ScenarioError::Car(
                "car = \"modules\" needs model = \"ems\": the paper's PI on γ regulates each magnet's flux, not its gap (its gap is neutral, docs/MODEL.md §3.5), so a module under it drifts to its stops; use --model ems".into(),
            ));
        }
        let n = self.magnets_per_module();
        if !k.is_multiple_of(n) || k / n < 2 {
            return Err(ScenarioError::Car(format!(
                "K = {k} magnets do not divide into the {}'s levitation modules of {n} magnets with at least two modules: K must be a multiple of {n} from {} to {}",
                self.vehicle.name(),
                2 * n,
                MAX_MAGNETS / n * n
            )));
        }
        if let Some(a) = &self.air_spring {
            for (name, value) in [
                ("air_spring.vertical_n_per_m", a.vertical_n_per_m),
                ("air_spring.vertical_n_s_per_m", a.vertical_n_s_per_m),
                ("air_spring.lateral_n_per_m", a.lateral_n_per_m),
                ("air_spring.lateral_n_s_per_m", a.lateral_n_s_per_m),
            ] {
                if !(value.is_finite() && value > 0.0) {
                    return Err(ScenarioError::Car(format!(
                        "{name} = {value} must be a positive finite number: a spring without stiffness or damping leaves a body mode unstable or undamped"
                    )));
                }
            }
        }
        Ok(())
    }
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum ScenarioError {
    #[error("{0}")]
    Car(String),
    #[error("unknown vehicle {}: expected one of mg1, mg2, moving-force, none", crate::units::quote(.0))]
    UnknownVehicle(String),
    #[error("invalid wave speed {}: expected a speed in m/s greater than 0, or 'uniform'", crate::units::quote(.0))]
    WaveSpeed(String),
    #[error("number of magnets K = {0} is out of range: it must be 1..={MAX_MAGNETS} (the message capacity)")]
    Magnets(usize),
    #[error("{} = {} must be greater than 0", .0, show(*.1))]
    NotPositive(&'static str, f64),
    #[error("payload_kg = {} must be finite, at most {} kg, and may remove at most half the car's mass", show(*.0), show(MAX_PAYLOAD_KG))]
    Payload(f64),
    #[error("PGA = {} gal must be zero or positive", show(*.0))]
    Pga(f64),
    #[error("record span {span} does not exist: spans are numbered 1..={spans}")]
    RecordSpan { span: usize, spans: usize },
    #[error("scenario file: {0}")]
    Parse(String),
    #[error("{0}")]
    Fault(String),
    #[error("unknown command timing {}: expected arrival, period-start or next-period", crate::units::quote(.0))]
    CommandTiming(String),
    #[error("command_delay_s = {} must be within 0..={MAX_COMMAND_DELAY_S} s", show(*.0))]
    CommandDelay(f64),
    #[error("command_delay_s = {} s is below the resolution of a nanosecond (1e-9 s): give 0 or at least 1e-9", show(*.0))]
    CommandDelayResolution(f64),
    #[error("dt_s = {} s is beyond the longest step of either model, {MAX_DT_S} s (docs/MODEL.md: nothing verifies the integration beyond it)", show(*.0))]
    Step(f64),
    #[error("dt_s = {} s is below the shortest step, {} s (a 1 MHz loop)", show(*.0), show(MIN_DT_S))]
    ShortStep(f64),
    #[error("gamma0_hm = {} H·m is outside {}..={} H·m, the coil constants the loop analysis and the integration resolve (an inductance of 50 nH to 50 kH at the 20 mm gap)", show(*.0), show(MIN_GAMMA0_HM), show(MAX_GAMMA0_HM))]
    Gamma0(f64),
    #[error("{name} = {} is beyond its limit of {}", crate::units::show(*value), crate::units::show(*limit))]
    TooLarge {
        name: &'static str,
        value: f64,
        limit: f64,
    },
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trips_through_toml() {
        let mut s = Scenario {
            magnets: Some(8),
            wave_speed: WaveSpeed::Uniform,
            duration_s: Some(3.5),
            ..Scenario::default()
        };
        assert_eq!(Scenario::from_toml_str(&s.to_toml_string()).unwrap(), s);
        s.wave_speed = WaveSpeed::MetersPerSecond(250.0);
        assert_eq!(Scenario::from_toml_str(&s.to_toml_string()).unwrap(), s);
    }

    #[test]
    fn wave_speed_accepts_numbers_and_uniform() {
        let s = Scenario::from_toml_str("wave_speed = 100").unwrap();
        assert_eq!(s.wave_speed, WaveSpeed::MetersPerSecond(100.0));
        let s = Scenario::from_toml_str("wave_speed = \"uniform\"").unwrap();
        assert_eq!(s.wave_speed, WaveSpeed::Uniform);
        assert!(Scenario::from_toml_str("wave_speed = -3").is_err());
    }

    #[test]
    fn unknown_keys_and_bad_values_are_refused() {
        let e = Scenario::from_toml_str("speed = 3").unwrap_err();
        assert!(e.to_string().contains("speed"), "{e}");
        let s = Scenario {
            speed_kmh: 0.0,
            ..Scenario::default()
        };
        assert!(s.validate().unwrap_err().to_string().contains("speed_kmh"));
        let s = Scenario {
            magnets: Some(0),
            ..Scenario::default()
        };
        assert_eq!(s.validate(), Err(ScenarioError::Magnets(0)));
        let s = Scenario {
            pga_gal: -1.0,
            ..Scenario::default()
        };
        assert_eq!(s.validate(), Err(ScenarioError::Pga(-1.0)));
        let s = Scenario {
            record_spans: vec![81],
            ..Scenario::default()
        };
        assert!(s.validate().is_err());
    }
}
