//! Whether the machine is someone else's before a real-time run starts: a second run or a
//! benchmark on the same cores lands both cars (issue 22 measured 2 800 of 4 000 deadlines
//! missed) and the misses would read as the controller's. The plant says so plainly before it
//! starts and keeps the words in `report.json → processes.busy_before`.

use std::time::Duration;

/// A pinned core busier than this over [`SAMPLE`] (all its time but idle and iowait) is named.
pub const BUSY_FRACTION: f64 = 0.5;
/// How long the cores are watched before the run.
pub const SAMPLE: Duration = Duration::from_millis(200);
/// Process names (as `/proc/PID/comm` gives them) of other runs and benchmarks.
const RIVALS: [&str; 3] = ["maglev-plant", "maglev-bench", "cyclictest"];

/// (busy, total) clock ticks of every `cpuN` line of a `/proc/stat` text, by N.
fn ticks(stat: &str) -> Vec<(usize, u64, u64)> {
    stat.lines()
        .filter_map(|l| {
            let mut f = l.split_whitespace();
            let n = f.next()?.strip_prefix("cpu")?.parse().ok()?;
            let v: Vec<u64> = f.filter_map(|x| x.parse().ok()).collect();
            // user nice system idle iowait irq softirq steal (guest time is inside user).
            let at = |i: usize| v.get(i).copied().unwrap_or(0);
            let idle = at(3) + at(4);
            let busy = at(0) + at(1) + at(2) + at(5) + at(6) + at(7);
            Some((n, busy, busy + idle))
        })
        .collect()
}

/// The busy fraction of each of `cores` between two `/proc/stat` texts (None where a core is
/// missing or no tick passed).
fn fractions(before: &str, after: &str, cores: &[usize]) -> Vec<(usize, Option<f64>)> {
    let (a, b) = (ticks(before), ticks(after));
    cores
        .iter()
        .map(|&c| {
            let find = |t: &[(usize, u64, u64)]| t.iter().find(|x| x.0 == c).copied();
            let f = find(&a).zip(find(&b)).and_then(|(x, y)| {
                let total = y.2.saturating_sub(x.2);
                (total > 0).then(|| y.1.saturating_sub(x.1) as f64 / total as f64)
            });
            (c, f)
        })
        .collect()
}

/// The parent pid of `pid` (None once it is gone).
fn parent_of(pid: u32) -> Option<u32> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // "pid (comm) state ppid …": comm may hold spaces and parentheses.
    stat.rsplit_once(')')?
        .1
        .split_whitespace()
        .nth(1)?
        .parse()
        .ok()
}

/// Other runs and benchmarks alive now: (pid, name), this process, its ancestors (a bench or
/// `margins` that started this run) and its children left out.
pub fn rival_processes() -> Vec<(u32, String)> {
    let me = std::process::id();
    let mut ancestors = vec![me];
    while let Some(p) = ancestors.last().and_then(|&p| parent_of(p)) {
        if p <= 1 || ancestors.contains(&p) {
            break;
        }
        ancestors.push(p);
    }
    let mut found = Vec::new();
    for e in std::fs::read_dir("/proc").into_iter().flatten().flatten() {
        let Ok(pid) = e.file_name().to_string_lossy().parse::<u32>() else {
            continue;
        };
        let Ok(comm) = std::fs::read_to_string(format!("/proc/{pid}/comm")) else {
            continue;
        };
        let comm = comm.trim();
        if RIVALS.contains(&comm) && !ancestors.contains(&pid) && parent_of(pid) != Some(me) {
            found.push((pid, comm.to_string()));
        }
    }
    found.sort();
    found
}

/// A line per core of `cores` busier than [`BUSY_FRACTION`] over [`SAMPLE`]; no cores (an
/// unpinned run, `--no-pin`): no sample, and no wait.
fn busy(cores: &[usize]) -> Vec<String> {
    if cores.is_empty() {
        return Vec::new();
    }
    let read = || std::fs::read_to_string("/proc/stat").unwrap_or_default();
    let before = read();
    std::thread::sleep(SAMPLE);
    let after = read();
    fractions(&before, &after, cores)
        .into_iter()
        .filter_map(|(c, f)| {
            let f = f.filter(|f| *f > BUSY_FRACTION)?;
            Some(format!(
                "core {c} was {:.0} % busy over the {} ms before the run: another job is on it, \
                 and the periods it takes from the loop will be missed",
                f * 100.0,
                SAMPLE.as_millis()
            ))
        })
        .collect()
}

/// What to say before a real-time run pinning `cores`: a line per busy core ([`busy`]), and
/// one naming the other runs and benchmarks seen.
pub fn warnings(cores: &[usize]) -> Vec<String> {
    let mut lines = busy(cores);
    let rivals = rival_processes();
    if !rivals.is_empty() {
        let names: Vec<String> = rivals
            .iter()
            .map(|(pid, n)| format!("{n} (pid {pid})"))
            .collect();
        lines.push(format!(
            "other runs or benchmarks are going on this machine: {}; on 2 cores they take each \
             other's deadlines",
            names.join(", ")
        ));
    }
    lines
}

#[cfg(test)]
mod tests {
    use super::*;

    const BEFORE: &str = "cpu  10 0 10 100 0 0 0 0 0 0\n\
                          cpu0 5 0 5 50 0 0 0 0 0 0\n\
                          cpu1 5 0 5 50 0 0 0 0 0 0\n";
    const AFTER: &str = "cpu  40 0 10 130 0 0 0 0 0 0\n\
                         cpu0 5 0 5 80 0 0 0 0 0 0\n\
                         cpu1 35 0 5 50 0 0 0 0 0 0\n";

    #[test]
    fn a_core_spinning_between_samples_is_busy_an_idle_one_is_not() {
        let f = fractions(BEFORE, AFTER, &[0, 1, 7]);
        assert_eq!(f[0], (0, Some(0.0)));
        assert_eq!(f[1], (1, Some(1.0)));
        assert_eq!(f[2], (7, None), "a core /proc/stat does not list");
    }

    #[test]
    fn an_unpinned_run_samples_no_core_and_does_not_wait() {
        let t = std::time::Instant::now();
        assert!(busy(&[]).is_empty());
        assert!(t.elapsed() < SAMPLE / 2, "{:?}", t.elapsed());
    }

    #[test]
    fn the_parent_is_read_past_a_name_with_spaces_and_parentheses() {
        // SAFETY: getppid has no preconditions.
        let ppid = unsafe { libc::getppid() } as u32;
        assert_eq!(parent_of(std::process::id()), Some(ppid));
    }
}
