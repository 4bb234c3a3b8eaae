//! The exit status is the verdict (README, "Exit status"): a script or CI job learns how a run
//! ended from the code alone, and reads the report for the rest.

use maglev_shared::report::{Detected, FaultRecord, Summary};
use std::process::ExitCode;

/// How a command ended, in order of precedence (the first that applies is the status).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ending {
    /// Completed with the car flying (or a command other than a run that succeeded).
    Ok,
    /// Stopped by a stop signal; the results of what ran are written.
    Interrupted,
    /// The state stopped being finite numbers: nothing after it is physics.
    NonFinite,
    /// A magnet left the range the model's force law covers: the car has left the rail.
    LeftRail,
    /// An acceleration no car survives, outside contact.
    Unsurvivable,
    /// The car touched (its gap closed, or an EMS car landed on its skids).
    Contact,
    /// The controller was lost (killed, crashed, stalled) and no controller took over.
    ControllerLost,
    /// The solver's iteration did not converge in more than [`UNCONVERGED_LIMIT`] of steps.
    Unconverged,
    /// A campaign case did not show what it expects (or could not be judged).
    CasesFailed,
}

/// A command stopped by one of [`maglev_shared::rt::STOP_SIGNALS`] before it was done: the error
/// a stage returns so the command writes what it has and exits 130.
#[derive(Debug, Clone, Copy, thiserror::Error)]
#[error("interrupted by {0}")]
pub struct Interrupted(pub &'static str);

impl Interrupted {
    /// `Err(Interrupted)` if a stop signal has arrived.
    pub fn check() -> Result<(), Self> {
        match maglev_shared::rt::stop_signal() {
            Some(s) => Err(Self(s)),
            None => Ok(()),
        }
    }
}

/// Exit code of an error (bad input, a failed start): what `anyhow` errors end with.
pub const ERROR: u8 = 1;
/// Exit code clap uses for a command line it cannot parse.
pub const USAGE: u8 = 2;

/// The share of unconverged steps above which a run's results are not to be trusted.
pub const UNCONVERGED_LIMIT: f64 = 1e-3;

impl Ending {
    pub fn code(self) -> u8 {
        match self {
            Self::Ok => 0,
            Self::Contact => 3,
            Self::Unconverged => 4,
            Self::ControllerLost => 5,
            Self::NonFinite => 6,
            Self::LeftRail => 7,
            Self::Unsurvivable => 8,
            Self::CasesFailed => 9,
            Self::Interrupted => 130,
        }
    }

    /// Every ending with its code and meaning, for `--help` and the README.
    pub const ALL: [Self; 9] = [
        Self::Ok,
        Self::Contact,
        Self::Unconverged,
        Self::ControllerLost,
        Self::NonFinite,
        Self::LeftRail,
        Self::Unsurvivable,
        Self::CasesFailed,
        Self::Interrupted,
    ];

    /// The verdicts a run or a simulation ends with: every ending but a campaign's
    /// `cases_failed`.
    pub fn run_verdicts() -> impl Iterator<Item = Self> {
        Self::ALL.into_iter().filter(|e| *e != Self::CasesFailed)
    }

    /// The name in `report.json → verdict`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Ok => "flying",
            Self::Contact => "contact",
            Self::Unconverged => "unconverged",
            Self::ControllerLost => "controller_lost",
            Self::Interrupted => "interrupted",
            Self::NonFinite => "non_finite",
            Self::LeftRail => "left_rail",
            Self::Unsurvivable => "unsurvivable",
            Self::CasesFailed => "cases_failed",
        }
    }

    pub fn meaning(self) -> &'static str {
        match self {
            Self::Ok => "completed, the car flying",
            Self::Contact => "the car touched (0 with --allow-contact)",
            Self::Unconverged => "the solver did not converge in more than 0.1 % of steps",
            Self::ControllerLost => "the controller was lost and never recovered",
            Self::NonFinite => {
                "the state stopped being finite (NaN or infinite): nothing after it is physics"
            }
            Self::LeftRail => {
                "a magnet left the model's physical range (gap or offset beyond 5 h_z0, or through the rail): the car has left the rail"
            }
            Self::Unsurvivable => "an acceleration above 10 g outside contact: no car survives it",
            Self::CasesFailed => "campaign: a case failed its expectations or could not be judged (junit.xml says which)",
            Self::Interrupted => {
                "interrupted (SIGINT, SIGTERM, SIGHUP, SIGQUIT or SIGUSR1); the results so far are written"
            }
        }
    }

    pub fn exit_code(self) -> ExitCode {
        ExitCode::from(self.code())
    }
}

/// Whether more than [`UNCONVERGED_LIMIT`] of the steps did not converge.
pub fn unconverged(summary: &Summary) -> bool {
    summary.solver.unconverged_steps as f64 > UNCONVERGED_LIMIT * summary.solver.steps as f64
}

/// The verdict on a crossing: `interrupted` and `lost` from the run (false offline).
pub fn of_crossing(
    summary: &Summary,
    interrupted: bool,
    lost: bool,
    allow_contact: bool,
) -> Ending {
    let v = &summary.vehicle;
    if interrupted {
        Ending::Interrupted
    } else if v.non_finite_at_s.is_some() {
        Ending::NonFinite
    } else if v.left_rail_at_s.is_some() {
        Ending::LeftRail
    } else if v.unsurvivable_at_s.is_some() {
        Ending::Unsurvivable
    } else if summary.vehicle.contact && !allow_contact {
        Ending::Contact
    } else if lost {
        Ending::ControllerLost
    } else if unconverged(summary) {
        Ending::Unconverged
    } else {
        Ending::Ok
    }
}

/// Whether the fault timeline ends with a controller lost and never recovered.
pub fn controller_lost(faults: &[FaultRecord]) -> bool {
    faults.iter().any(|f| {
        matches!(
            f.kind,
            Detected::ControllerLost | Detected::ControllerStalled
        ) && f.recovered_at_s.is_none()
    })
}

/// The terminal's warning for an unconverged run.
pub fn unconverged_warning(summary: &Summary) -> Option<String> {
    unconverged(summary).then(|| {
        format!(
            "warning: the solver did not converge in {} of {} steps ({:.2} %): the results are not to be trusted (a smaller --dt?)",
            summary.solver.unconverged_steps,
            summary.solver.steps,
            100.0 * summary.solver.unconverged_steps as f64 / summary.solver.steps.max(1) as f64
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_codes_are_distinct_and_the_order_is_the_precedence() {
        let mut codes: Vec<u8> = Ending::ALL.iter().map(|e| e.code()).collect();
        codes.extend([ERROR, USAGE]);
        let n = codes.len();
        codes.sort_unstable();
        codes.dedup();
        assert_eq!(codes.len(), n);
        let mut s = Summary::default();
        s.vehicle.contact = true;
        s.solver.steps = 1000;
        s.solver.unconverged_steps = 2;
        assert_eq!(of_crossing(&s, true, true, false), Ending::Interrupted);
        assert_eq!(of_crossing(&s, false, true, false), Ending::Contact);
        assert_eq!(of_crossing(&s, false, true, true), Ending::ControllerLost);
        assert_eq!(of_crossing(&s, false, false, true), Ending::Unconverged);
        s.solver.unconverged_steps = 1;
        assert_eq!(of_crossing(&s, false, false, true), Ending::Ok);
        s.vehicle.unsurvivable_at_s = Some(0.5);
        assert_eq!(of_crossing(&s, false, true, false), Ending::Unsurvivable);
        s.vehicle.left_rail_at_s = Some(0.6);
        assert_eq!(of_crossing(&s, false, true, true), Ending::LeftRail);
        s.vehicle.non_finite_at_s = Some(0.7);
        assert_eq!(of_crossing(&s, false, true, false), Ending::NonFinite);
        assert_eq!(of_crossing(&s, true, true, false), Ending::Interrupted);
    }
}
