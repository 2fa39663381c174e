//! What `ros2 bag info` shows, computed from the storage files themselves (their statistics,
//! or a scan when a file was not closed), so it is right even when metadata.yaml is stale.

use std::fmt;
use std::path::PathBuf;

use swan_common::Time;

use crate::reader::BagReader;
use crate::report::ReadReport;

#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TopicInfo {
    pub name: String,
    pub type_name: String,
    pub message_count: u64,
    pub serialization_format: String,
}

/// A bag's summary, as `ros2 bag info` prints it.
#[derive(Debug, Clone, PartialEq)]
pub struct BagInfo {
    pub files: Vec<PathBuf>,
    pub size_bytes: u64,
    pub storage_identifier: String,
    pub ros_distro: String,
    /// First and last message log time; `None` for an empty bag.
    pub start: Option<Time>,
    pub end: Option<Time>,
    pub message_count: u64,
    pub topics: Vec<TopicInfo>,
    /// What could not be read while gathering this.
    pub report: ReadReport,
}

impl BagInfo {
    /// `end - start`, s; 0 for an empty bag.
    pub fn duration_s(&self) -> f64 {
        match (self.start, self.end) {
            (Some(s), Some(e)) => e.secs_since(s),
            _ => 0.0,
        }
    }
}

impl BagReader {
    /// The `ros2 bag info` summary of this bag.
    pub fn info(&self) -> BagInfo {
        let counts = self.counts();
        let mut topics: Vec<TopicInfo> = self
            .connections()
            .iter()
            .map(|c| TopicInfo {
                name: c.topic.clone(),
                type_name: c.type_name.clone(),
                message_count: counts
                    .get(&(c.topic.clone(), c.type_name.clone()))
                    .copied()
                    .unwrap_or(0),
                serialization_format: c.message_encoding.clone(),
            })
            .collect();
        topics.sort_by(|a, b| a.name.cmp(&b.name));
        let files = self.files();
        let bounds = self.time_bounds();
        BagInfo {
            size_bytes: files.iter().map(|(_, s)| s).sum(),
            files: files.into_iter().map(|(p, _)| p).collect(),
            storage_identifier: self.storage_identifier().into(),
            ros_distro: self
                .metadata()
                .map(|m| m.ros_distro.clone())
                .unwrap_or_default(),
            start: bounds.map(|b| b.0),
            end: bounds.map(|b| b.1),
            message_count: topics.iter().map(|t| t.message_count).sum(),
            topics,
            report: self.report().clone(),
        }
    }
}

/// Human-readable size the way rosbag2 prints it (B, KiB, MiB, GiB).
fn format_size(bytes: u64) -> String {
    const UNITS: [&str; 5] = ["B", "KiB", "MiB", "GiB", "TiB"];
    let mut v = bytes as f64;
    let mut u = 0;
    while v >= 1024.0 && u + 1 < UNITS.len() {
        v /= 1024.0;
        u += 1;
    }
    if u == 0 {
        format!("{bytes} B")
    } else {
        format!("{v:.1} {}", UNITS[u])
    }
}

/// Civil date from days since 1970-01-01 (proleptic Gregorian; H. Hinnant's algorithm).
fn civil_from_days(z: i64) -> (i64, u32, u32) {
    let z = z + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let y = yoe + era * 400;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let m = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    (if m <= 2 { y + 1 } else { y }, m, d)
}

/// `Nov 14 2023 22:13:20.000000000 (1700000000.000000000)`, in UTC.
fn format_time(t: Time) -> String {
    const MONTHS: [&str; 12] = [
        "Jan", "Feb", "Mar", "Apr", "May", "Jun", "Jul", "Aug", "Sep", "Oct", "Nov", "Dec",
    ];
    let secs = t.nanos.div_euclid(1_000_000_000);
    let nanos = t.nanos.rem_euclid(1_000_000_000);
    let (y, m, d) = civil_from_days(secs.div_euclid(86_400));
    let sod = secs.rem_euclid(86_400);
    format!(
        "{} {d:02} {y} {:02}:{:02}:{:02}.{nanos:09} ({secs}.{nanos:09})",
        MONTHS[(m as usize).saturating_sub(1) % 12],
        sod / 3600,
        (sod / 60) % 60,
        sod % 60,
    )
}

impl fmt::Display for BagInfo {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        const INDENT: &str = "                   ";
        let names: Vec<String> = self
            .files
            .iter()
            .map(|p| {
                p.file_name()
                    .map_or_else(|| p.display().to_string(), |n| n.to_string_lossy().into())
            })
            .collect();
        writeln!(f)?;
        for (i, n) in names.iter().enumerate() {
            if i == 0 {
                writeln!(f, "Files:             {n}")?;
            } else {
                writeln!(f, "{INDENT}{n}")?;
            }
        }
        if names.is_empty() {
            writeln!(f, "Files:             ")?;
        }
        writeln!(f, "Bag size:          {}", format_size(self.size_bytes))?;
        writeln!(f, "Storage id:        {}", self.storage_identifier)?;
        writeln!(f, "ROS Distro:        {}", self.ros_distro)?;
        writeln!(f, "Duration:          {:.9}s", self.duration_s())?;
        match (self.start, self.end) {
            (Some(s), Some(e)) => {
                writeln!(f, "Start:             {}", format_time(s))?;
                writeln!(f, "End:               {}", format_time(e))?;
            }
            _ => {
                writeln!(f, "Start:             ")?;
                writeln!(f, "End:               ")?;
            }
        }
        writeln!(f, "Messages:          {}", self.message_count)?;
        write!(f, "Topic information: ")?;
        if self.topics.is_empty() {
            writeln!(f)?;
        }
        for (i, t) in self.topics.iter().enumerate() {
            if i > 0 {
                write!(f, "{INDENT}")?;
            }
            writeln!(
                f,
                "Topic: {} | Type: {} | Count: {} | Serialization Format: {}",
                t.name, t.type_name, t.message_count, t.serialization_format
            )?;
        }
        writeln!(f, "Service:           0")?;
        writeln!(f, "Service information: ")?;
        if !self.report.is_clean() {
            writeln!(f, "Problems:")?;
            for i in &self.report.issues {
                writeln!(f, "  {i}")?;
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn formats_times_like_ros2_bag_info() {
        assert_eq!(
            format_time(Time::from_nanos(1_700_000_000_123_456_789)),
            "Nov 14 2023 22:13:20.123456789 (1700000000.123456789)"
        );
        assert_eq!(
            format_time(Time::from_nanos(951_782_400_000_000_000)),
            "Feb 29 2000 00:00:00.000000000 (951782400.000000000)"
        );
    }

    #[test]
    fn formats_sizes_in_binary_units() {
        assert_eq!(format_size(512), "512 B");
        assert_eq!(format_size(1536), "1.5 KiB");
        assert_eq!(format_size(3 * 1024 * 1024), "3.0 MiB");
    }
}
