//! The run's verdict by its exit status (README, "Exit status"), as the page names it.

/// Every verdict a run ends with: (exit status, name). Checked against the plant's own table
/// by tests/tests/scope.rs.
pub const VERDICTS: [(u32, &str); 8] = [
    (0, "flying"),
    (3, "contact"),
    (4, "unconverged"),
    (5, "controller_lost"),
    (6, "non_finite"),
    (7, "left_rail"),
    (8, "unsurvivable"),
    (130, "interrupted"),
];

/// The name of an exit status ("exit N" for one this build does not know).
pub fn name(code: u32) -> String {
    VERDICTS
        .iter()
        .find(|(c, _)| *c == code)
        .map_or_else(|| format!("exit {code}"), |(_, n)| (*n).to_string())
}
