//! Resource limits: work that would need more memory than the machine can
//! give is refused before it starts, with the figure (issue 22). The rule,
//! stated once: one allocation plan may take at most half of the memory
//! available now — the least of Linux's `MemAvailable`, what the process's
//! own cgroup (a batch job's or a container's limit) has left, and
//! `MASQUE_MEMORY` where set (`8G`, `512M`, `8GiB`, or bytes; it can only
//! lower the figure). Where none is known nothing is refused.

use crate::error::{Error, Result};

/// Memory the machine (or the job) can give now, in bytes, if known; an
/// error for a `MASQUE_MEMORY` that is not a size.
pub fn available_memory() -> Result<Option<u64>> {
    Ok([meminfo(), cgroup_left(), from_env()?]
        .into_iter()
        .flatten()
        .min())
}

/// `MemAvailable` of /proc/meminfo.
fn meminfo() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = s.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

/// What the process's memory cgroup has left: its limit less what it uses,
/// not counting the inactive page cache (reclaimable); the least over the
/// cgroup and its ancestors. None when unlimited or unknown.
fn cgroup_left() -> Option<u64> {
    let own = std::fs::read_to_string("/proc/self/cgroup").ok()?;
    // cgroup v2: "0::/path"; v1: "N:memory:/path" (or "N:...,memory,...:/path").
    let (root, rel, v2) = own.lines().find_map(|l| {
        let mut f = l.splitn(3, ':');
        let (_, controllers, path) = (f.next()?, f.next()?, f.next()?);
        if controllers.is_empty() {
            Some(("/sys/fs/cgroup".to_string(), path.to_string(), true))
        } else if controllers.split(',').any(|c| c == "memory") {
            Some(("/sys/fs/cgroup/memory".to_string(), path.to_string(), false))
        } else {
            None
        }
    })?;
    let read = |p: &std::path::Path| {
        std::fs::read_to_string(p)
            .ok()
            .map(|s| s.trim().to_string())
    };
    let number = |s: Option<String>| s.and_then(|s| s.parse::<u64>().ok());
    let (max, current, stat, inactive) = if v2 {
        (
            "memory.max",
            "memory.current",
            "memory.stat",
            "inactive_file",
        )
    } else {
        (
            "memory.limit_in_bytes",
            "memory.usage_in_bytes",
            "memory.stat",
            "total_inactive_file",
        )
    };
    let mut best: Option<u64> = None;
    let mut path = std::path::PathBuf::from(format!("{root}{rel}"));
    loop {
        // "max" (v2) and the v1 sentinel (about 2^63) mean no limit here.
        if let Some(limit) = number(read(&path.join(max))).filter(|&m| m < 1 << 60) {
            let used = number(read(&path.join(current))).unwrap_or(0);
            let cache = read(&path.join(stat))
                .and_then(|s| {
                    s.lines().find_map(|l| {
                        let (k, v) = l.split_once(' ')?;
                        (k == inactive)
                            .then(|| v.trim().parse::<u64>().ok())
                            .flatten()
                    })
                })
                .unwrap_or(0);
            let left = limit.saturating_sub(used.saturating_sub(cache));
            best = Some(best.map_or(left, |b| b.min(left)));
        }
        if path.as_os_str().len() <= root.len() || !path.pop() {
            break;
        }
    }
    best
}

/// `MASQUE_MEMORY`: 8G, 8GB, 8GiB, 512M, 1048576.
fn from_env() -> Result<Option<u64>> {
    let v = match std::env::var("MASQUE_MEMORY") {
        Ok(v) if !v.trim().is_empty() => v,
        _ => return Ok(None),
    };
    let bad = || {
        Error::input(format!(
            "MASQUE_MEMORY={v:?} is not a memory size (give e.g. 8G, 512M or a number of bytes)"
        ))
    };
    let t = v.trim().to_ascii_uppercase();
    let t = t.trim_end_matches("IB").trim_end_matches('B');
    let (num, shift) = match t.chars().last() {
        Some('K') => (&t[..t.len() - 1], 10),
        Some('M') => (&t[..t.len() - 1], 20),
        Some('G') => (&t[..t.len() - 1], 30),
        Some('T') => (&t[..t.len() - 1], 40),
        _ => (t, 0),
    };
    let x: f64 = num.trim().parse().map_err(|_| bad())?;
    let bytes = x * (1u64 << shift) as f64;
    if !(bytes.is_finite() && bytes >= 1.0) {
        return Err(bad());
    }
    Ok(Some(bytes as u64))
}

/// Bytes for a message: GiB from 1 GiB up, MiB below (0.1 GiB would
/// hide what a small job's limit is).
pub fn human(bytes: u128) -> String {
    let b = bytes as f64;
    if b >= (1u64 << 30) as f64 {
        format!("{:.1} GiB", b / (1u64 << 30) as f64)
    } else {
        format!("{:.0} MiB", b / (1u64 << 20) as f64)
    }
}

/// The rule: `bytes` may take at most half of `available`.
pub fn within(bytes: u128, available: u64) -> bool {
    bytes <= available as u128 / 2
}

/// Refuse `what` needing `bytes` when that is more than half the memory
/// available: "`what` needs X GiB, more than half of the Y GiB available:
/// `advice`" (MiB below 1 GiB).
pub fn check_memory(what: &str, bytes: u128, advice: &str) -> Result<()> {
    if let Some(avail) = available_memory()? {
        if !within(bytes, avail) {
            return Err(Error::input(format!(
                "{what} needs {}, more than half of the {} available: {advice}",
                human(bytes),
                human(avail as u128)
            )));
        }
    }
    Ok(())
}
