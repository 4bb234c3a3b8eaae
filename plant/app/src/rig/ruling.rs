//! Which command rules a period: the pure decision behind the degraded modes (docs/FAULTS.md).

use super::config::OnLoss;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ruling {
    /// The controller's command for this period.
    Controller,
    /// The last command, held.
    Held,
    /// The plant-side backup law.
    Backup,
    /// Zero voltage.
    Zero,
}

/// What the loop knows about the controller when it rules on a period.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Situation {
    /// A valid command for this period arrived in time.
    pub answered: bool,
    /// The controller is gone, not attached, or has missed `lost_after` periods in a row.
    pub lost: bool,
    pub consecutive_misses: u64,
}

/// The ruling: the controller's answer if there is one; otherwise the last command for up to
/// `hold_periods` missed periods, then the degraded mode `on_loss` asks for (zero voltage at once
/// for [`OnLoss::Zero`] as soon as the controller counts as lost).
pub fn rule(s: Situation, hold_periods: u64, on_loss: OnLoss) -> Ruling {
    if s.answered {
        Ruling::Controller
    } else if on_loss == OnLoss::Hold {
        Ruling::Held
    } else if on_loss == OnLoss::Zero && s.lost {
        Ruling::Zero
    } else if s.consecutive_misses <= hold_periods {
        Ruling::Held
    } else if on_loss == OnLoss::HoldThenBackup {
        Ruling::Backup
    } else {
        Ruling::Zero
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(answered: bool, lost: bool, misses: u64) -> Situation {
        Situation {
            answered,
            lost,
            consecutive_misses: misses,
        }
    }

    #[test]
    fn an_answer_always_rules() {
        for on_loss in [OnLoss::HoldThenBackup, OnLoss::HoldThenZero, OnLoss::Zero] {
            assert_eq!(rule(at(true, true, 0), 20, on_loss), Ruling::Controller);
        }
    }

    #[test]
    fn misses_hold_then_fall_back_as_asked() {
        for (on_loss, after) in [
            (OnLoss::HoldThenBackup, Ruling::Backup),
            (OnLoss::HoldThenZero, Ruling::Zero),
        ] {
            assert_eq!(rule(at(false, false, 1), 20, on_loss), Ruling::Held);
            assert_eq!(rule(at(false, true, 20), 20, on_loss), Ruling::Held);
            assert_eq!(rule(at(false, true, 21), 20, on_loss), after);
        }
    }

    #[test]
    fn hold_never_falls_back() {
        assert_eq!(
            rule(at(false, true, 100_000), 20, OnLoss::Hold),
            Ruling::Held
        );
    }

    #[test]
    fn zero_cuts_the_voltage_only_once_the_controller_counts_as_lost() {
        assert_eq!(rule(at(false, false, 3), 20, OnLoss::Zero), Ruling::Held);
        assert_eq!(rule(at(false, true, 1), 20, OnLoss::Zero), Ruling::Zero);
        assert_eq!(rule(at(false, false, 21), 20, OnLoss::Zero), Ruling::Zero);
    }
}
