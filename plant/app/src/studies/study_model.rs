//! What a study runs on: a model and the car that carries its magnets — `paper`, `ems` (both on
//! the rigid car) or `ems-modules` (the EMS on the module car, docs/MODEL.md §10). Written as
//! that name, so the rigid studies' files read as they always did.

use maglev_shared::params::{CarKind, ModelKind};
use serde::{Deserialize, Deserializer, Serialize, Serializer};

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StudyModel {
    pub model: ModelKind,
    pub car: CarKind,
}

impl StudyModel {
    pub const PAPER: Self = Self {
        model: ModelKind::Paper,
        car: CarKind::Rigid,
    };

    pub fn rigid(model: ModelKind) -> Self {
        Self {
            model,
            car: CarKind::Rigid,
        }
    }

    pub fn name(self) -> &'static str {
        match (self.model, self.car) {
            (ModelKind::Paper, _) => "paper",
            (ModelKind::Ems, CarKind::Rigid) => "ems",
            (ModelKind::Ems, CarKind::Modules) => "ems-modules",
        }
    }

    /// The models a study is asked for, with the EMS's on `car`; the paper's PI flies only the
    /// rigid car (docs/MODEL.md §10).
    pub fn of(models: &[ModelKind], car: CarKind) -> Result<Vec<Self>, String> {
        if car == CarKind::Modules && !models.contains(&ModelKind::Ems) {
            return Err(
                "studies --car modules needs --model ems or both: the paper's PI on γ \
                        flies only the rigid car (its gap is neutral, docs/MODEL.md §3.5)"
                    .into(),
            );
        }
        Ok(models
            .iter()
            .map(|&model| Self {
                model,
                car: if model == ModelKind::Ems {
                    car
                } else {
                    CarKind::Rigid
                },
            })
            .collect())
    }
}

impl Serialize for StudyModel {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.name())
    }
}

impl<'de> Deserialize<'de> for StudyModel {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let name = String::deserialize(d)?;
        [
            Self::PAPER,
            Self::rigid(ModelKind::Ems),
            Self {
                model: ModelKind::Ems,
                car: CarKind::Modules,
            },
        ]
        .into_iter()
        .find(|m| m.name() == name)
        .ok_or_else(|| serde::de::Error::custom(format!("unknown study model '{name}'")))
    }
}
