//! A small logger to stderr in the ROS 2 console format: `[LEVEL] [stamp] [node]: message`.

use log::{Level, LevelFilter, Log, Metadata, Record};
use std::io::Write;
use std::sync::atomic::{AtomicBool, Ordering};

#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum LogLevelError {
    #[error("--log-level `{value}`: allowed debug, info, warn, error, fatal (or `{node}:=LEVEL`)")]
    Bad { value: String, node: String },
}

/// Parses a ROS 2 `--log-level` value: a bare level, or `name:=level` for one logger. Rules for
/// other loggers than `node` are accepted and ignored (they name other nodes in a launch file).
pub fn parse_level(value: Option<&str>, node: &str) -> Result<LevelFilter, LogLevelError> {
    let Some(raw) = value else {
        return Ok(LevelFilter::Info);
    };
    let bad = || LogLevelError::Bad {
        value: raw.to_string(),
        node: node.to_string(),
    };
    let level = match raw.split_once(":=") {
        Some((name, _)) if name != node => return Ok(LevelFilter::Info),
        Some((_, level)) => level,
        None => raw,
    };
    match level.to_ascii_lowercase().as_str() {
        "debug" => Ok(LevelFilter::Debug),
        "info" => Ok(LevelFilter::Info),
        "warn" | "warning" => Ok(LevelFilter::Warn),
        "error" => Ok(LevelFilter::Error),
        // ROS's FATAL has no `log` counterpart; error is the closest that still prints.
        "fatal" => Ok(LevelFilter::Error),
        "unset" => Ok(LevelFilter::Info),
        _ => Err(bad()),
    }
}

#[derive(Debug)]
struct StderrLogger {
    node: String,
    level: LevelFilter,
}

/// Crates whose chatter is not the node's. RustDDS warns about routine states (no multicast
/// on a loopback-only machine, peers without locators), so only their errors show, and
/// `info` from `debug` on.
const EXTERNAL: &[&str] = &["rustdds", "ros2_client", "mio", "netdev"];

/// Set while a node leaves the network: RustDDS reports its own teardown (sockets closing,
/// writers removed after the participant) as errors that need no action.
static TEARDOWN: AtomicBool = AtomicBool::new(false);

/// Demotes the DDS libraries' messages to `debug` from now on (called when a node shuts down).
pub fn quiet_dds_teardown() {
    TEARDOWN.store(true, Ordering::Relaxed);
}

impl StderrLogger {
    fn limit_for(&self, target: &str) -> LevelFilter {
        let external = EXTERNAL
            .iter()
            .any(|p| target == *p || target.starts_with(&format!("{p}::")));
        if !external {
            self.level
        } else if self.level >= LevelFilter::Debug {
            LevelFilter::Info
        } else if TEARDOWN.load(Ordering::Relaxed) {
            LevelFilter::Off
        } else {
            LevelFilter::Error.min(self.level)
        }
    }
}

impl Log for StderrLogger {
    fn enabled(&self, m: &Metadata<'_>) -> bool {
        m.level() <= self.limit_for(m.target())
    }

    fn log(&self, r: &Record<'_>) {
        if !self.enabled(r.metadata()) {
            return;
        }
        let level = match r.level() {
            Level::Error => "ERROR",
            Level::Warn => "WARN",
            Level::Info => "INFO",
            Level::Debug | Level::Trace => "DEBUG",
        };
        let t = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .unwrap_or_default();
        let who = if r.target().starts_with("swan") {
            self.node.clone()
        } else {
            format!("{}: {}", self.node, r.target())
        };
        // One write per line so lines of concurrent threads do not interleave.
        let line = format!(
            "[{level}] [{}.{:09}] [{who}]: {}\n",
            t.as_secs(),
            t.subsec_nanos(),
            r.args()
        );
        let _ = std::io::stderr().lock().write_all(line.as_bytes());
    }

    fn flush(&self) {
        let _ = std::io::stderr().flush();
    }
}

/// Installs the logger for `node` at `level`. A second call (tests, several nodes in one
/// process) keeps the first logger.
pub fn init(node: &str, level: LevelFilter) {
    let logger = StderrLogger {
        node: node.to_string(),
        level,
    };
    if log::set_boxed_logger(Box::new(logger)).is_ok() {
        log::set_max_level(level.max(LevelFilter::Warn));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn levels_parse_like_ros() {
        assert_eq!(parse_level(None, "n"), Ok(LevelFilter::Info));
        assert_eq!(parse_level(Some("DEBUG"), "n"), Ok(LevelFilter::Debug));
        assert_eq!(parse_level(Some("n:=warn"), "n"), Ok(LevelFilter::Warn));
        assert_eq!(
            parse_level(Some("other:=debug"), "n"),
            Ok(LevelFilter::Info)
        );
        let e = parse_level(Some("loud"), "n").expect_err("bad");
        assert!(e.to_string().contains("loud"), "{e}");
    }

    #[test]
    fn external_crates_are_quieter() {
        let l = StderrLogger {
            node: "n".into(),
            level: LevelFilter::Info,
        };
        assert_eq!(l.limit_for("swan_ros::node"), LevelFilter::Info);
        assert_eq!(l.limit_for("rustdds::discovery"), LevelFilter::Error);
        assert_eq!(l.limit_for("rustdds_like"), LevelFilter::Info);
        let l = StderrLogger {
            node: "n".into(),
            level: LevelFilter::Error,
        };
        assert_eq!(l.limit_for("ros2_client"), LevelFilter::Error);
        let l = StderrLogger {
            node: "n".into(),
            level: LevelFilter::Debug,
        };
        assert_eq!(l.limit_for("ros2_client::node"), LevelFilter::Info);
    }
}
