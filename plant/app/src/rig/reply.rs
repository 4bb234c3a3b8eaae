//! Telling the commands that arrive apart: the answer to this period, a late reply to an earlier
//! one, or something that must not touch the plant.

use maglev_shared::messages::Command;

/// Voltages beyond this multiple of the supply limit are not a saturating request but garbage.
const VOLTAGE_RANGE_FACTOR: f64 = 4.0;
/// Lateral force or yaw moment beyond this are garbage (N, N·m): ten times the car's weight.
const FORCE_RANGE_N: f64 = 2.0e6;

/// What a command that arrived during period `seq` is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// The first valid answer to this period: it is applied.
    Answer,
    /// An answer to this period with the wrong magnet count or values out of range.
    Invalid,
    /// A valid answer to an earlier period: it acts when it arrives (`arrival`) unless a newer
    /// one already has; never out of order.
    Late,
    /// A second answer to this period, or one to a period not yet sampled.
    Unexpected,
}

/// Checks a command before it may touch the plant: the right magnet count, finite values within
/// range. (Voltages within range but above the supply limit are saturated by the plant.)
pub fn valid(cmd: &Command, magnets: usize, supply_limit_v: f64) -> bool {
    let v_max = VOLTAGE_RANGE_FACTOR * supply_limit_v;
    cmd.magnets as usize == magnets
        && cmd.lateral_force_n.abs() <= FORCE_RANGE_N
        && cmd.yaw_moment_nm.abs() <= 10.0 * FORCE_RANGE_N
        && cmd.voltage_v[..magnets].iter().all(|v| v.abs() <= v_max)
}

/// The verdict on `cmd` in period `seq`, given whether this period was already answered.
pub fn classify(
    cmd: &Command,
    seq: u64,
    answered: bool,
    magnets: usize,
    supply_limit_v: f64,
) -> Verdict {
    if cmd.answers_seq == seq && !answered {
        if valid(cmd, magnets, supply_limit_v) {
            Verdict::Answer
        } else {
            Verdict::Invalid
        }
    } else if cmd.answers_seq < seq {
        // A late reply may still act (`arrival`): it must be as valid as a timely one.
        if valid(cmd, magnets, supply_limit_v) {
            Verdict::Late
        } else {
            Verdict::Invalid
        }
    } else {
        Verdict::Unexpected
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn command(seq: u64, volts: f64) -> Command {
        let mut c = Command {
            answers_seq: seq,
            magnets: 2,
            ..Command::default()
        };
        c.voltage_v[..2].fill(volts);
        c
    }

    #[test]
    fn each_command_gets_its_verdict() {
        assert_eq!(
            classify(&command(5, 25.0), 5, false, 2, 250.0),
            Verdict::Answer
        );
        assert_eq!(
            classify(&command(5, 25.0), 5, true, 2, 250.0),
            Verdict::Unexpected
        );
        assert_eq!(
            classify(&command(4, 25.0), 5, false, 2, 250.0),
            Verdict::Late
        );
        assert_eq!(
            classify(&command(4, f64::NAN), 5, false, 2, 250.0),
            Verdict::Invalid,
            "a late reply is checked like any other"
        );
        assert_eq!(
            classify(&command(6, 25.0), 5, false, 2, 250.0),
            Verdict::Unexpected
        );
        for bad in [f64::NAN, f64::INFINITY, 1001.0] {
            assert_eq!(
                classify(&command(5, bad), 5, false, 2, 250.0),
                Verdict::Invalid
            );
        }
        // Saturating requests are the plant's to clamp, not garbage.
        assert_eq!(
            classify(&command(5, 900.0), 5, false, 2, 250.0),
            Verdict::Answer
        );
        let mut wrong_count = command(5, 25.0);
        wrong_count.magnets = 3;
        assert_eq!(classify(&wrong_count, 5, false, 2, 250.0), Verdict::Invalid);
    }
}
