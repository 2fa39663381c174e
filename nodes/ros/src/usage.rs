//! What a node process uses: CPU time and resident memory from procfs, for the nodes' summary
//! lines and the stack's benchmarks.

use std::time::Instant;

/// CPU time of this process (user + system, s) and its resident memory now and at peak
/// (bytes), from `/proc/self` (Linux); `None` elsewhere.
pub fn process_usage() -> Option<ProcessUsage> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    // Fields after the command name (which may hold spaces) start at the state, field 3.
    let rest = stat.rsplit_once(')')?.1;
    let f: Vec<&str> = rest.split_whitespace().collect();
    // utime and stime, in clock ticks of USER_HZ (100 on every Linux ABI).
    let ticks = f.get(11)?.parse::<f64>().ok()? + f.get(12)?.parse::<f64>().ok()?;
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let kb = |key: &str| {
        status
            .lines()
            .find_map(|l| l.strip_prefix(key))
            .and_then(|l| l.split_whitespace().next())
            .and_then(|v| v.parse::<u64>().ok())
    };
    Some(ProcessUsage {
        cpu_s: ticks / 100.0,
        rss_bytes: kb("VmRSS:")? * 1024,
        peak_rss_bytes: kb("VmHWM:")? * 1024,
    })
}

/// See [`process_usage`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProcessUsage {
    pub cpu_s: f64,
    pub rss_bytes: u64,
    pub peak_rss_bytes: u64,
}

/// "CPU x % of one core since start, RSS y MB (peak z MB)" since `since`.
pub fn usage_line(since: Instant) -> String {
    match process_usage() {
        Some(u) => format!(
            "CPU {:.1} % of one core since start, RSS {:.1} MB (peak {:.1} MB)",
            100.0 * u.cpu_s / since.elapsed().as_secs_f64().max(1e-3),
            u.rss_bytes as f64 / 1e6,
            u.peak_rss_bytes as f64 / 1e6
        ),
        None => "CPU and memory unknown (no /proc/self)".into(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn this_process_has_cpu_time_and_memory() {
        let u = process_usage().expect("Linux procfs");
        assert!(u.cpu_s >= 0.0 && u.rss_bytes > 0 && u.peak_rss_bytes >= u.rss_bytes);
        assert!(usage_line(Instant::now()).starts_with("CPU "));
    }
}
