//! Keeping the viewer out of the loop's way: the lowest scheduling class there is, and the
//! cores it may use. Both are inherited by every thread started afterwards, so they are set
//! first thing, before any thread exists.

/// `SCHED_IDLE` for the calling thread (and every thread it starts from now on): it runs only
/// when no other thread on its core wants to, so it can never preempt the plant (`SCHED_FIFO`
/// or not) or the controller. Returns whether the kernel took it.
pub fn lowest() -> bool {
    let p = libc::sched_param { sched_priority: 0 };
    // SAFETY: pid 0 is the calling thread; the parameter is a plain struct.
    let idle = unsafe { libc::sched_setscheduler(0, libc::SCHED_IDLE, &p) } == 0;
    // Nice 19 as well, for a kernel that refuses SCHED_IDLE.
    // SAFETY: as above.
    unsafe { libc::setpriority(libc::PRIO_PROCESS, 0, 19) };
    idle
}

/// Restricts the calling thread (and its future threads) to `cores`. An error names the cores
/// that do not exist.
pub fn only_on(cores: &[usize]) -> Result<(), String> {
    // SAFETY: a zeroed cpu_set_t is the empty set; CPU_SET writes inside it.
    let mut set: libc::cpu_set_t = unsafe { std::mem::zeroed() };
    for &c in cores {
        if c >= libc::CPU_SETSIZE as usize {
            return Err(format!("core {c} does not exist"));
        }
        unsafe { libc::CPU_SET(c, &mut set) };
    }
    // SAFETY: pid 0 is the calling thread; the set lives for the call.
    let r = unsafe { libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) };
    if r == 0 {
        Ok(())
    } else {
        Err(format!(
            "cannot run on cores {cores:?}: {}",
            std::io::Error::last_os_error()
        ))
    }
}

/// Parses a core list such as `0`, `0,2` or `0-3`.
pub fn parse_cores(s: &str) -> Result<Vec<usize>, String> {
    let mut out = Vec::new();
    for part in s.split(',').map(str::trim).filter(|p| !p.is_empty()) {
        let bad = || format!("'{part}' is not a core or a range of cores (e.g. 0,2-3)");
        match part.split_once('-') {
            Some((a, b)) => {
                let (a, b): (usize, usize) =
                    (a.parse().map_err(|_| bad())?, b.parse().map_err(|_| bad())?);
                if a > b {
                    return Err(bad());
                }
                out.extend(a..=b);
            }
            None => out.push(part.parse().map_err(|_| bad())?),
        }
    }
    if out.is_empty() {
        return Err("an empty core list".into());
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    #[test]
    fn core_lists_parse() {
        assert_eq!(super::parse_cores("0,2-3").unwrap(), vec![0, 2, 3]);
        assert!(super::parse_cores("3-1").is_err());
        assert!(super::parse_cores("x").is_err());
        assert!(super::parse_cores("").is_err());
    }
}
