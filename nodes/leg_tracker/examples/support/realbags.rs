//! Real lidar recordings for the classifier's training and validation: the labelled scans of a
//! labels bag in the `leg_tracker` package's layout, and every scan of a recording.

use anyhow::{Context, Result};
use std::collections::HashMap;
use std::path::Path;
use swan_bag::{BagReader, Filter};
use swan_common::{DVec2, Scan};
use swan_leg_tracker::labelled::ScanLabels;
use swan_msgs::convert;
use swan_msgs::geometry_msgs::PoseArray;
use swan_msgs::sensor_msgs::LaserScan;

/// A labelled scan: the scan and its labelled leg positions (lidar frame).
pub struct LabelledScan {
    pub scan: Scan,
    pub legs_m: Vec<DVec2>,
}

fn scan_of(m: &swan_bag::Message, path: &Path) -> Result<Scan> {
    let s: LaserScan = m.decode().with_context(|| path.display().to_string())?;
    convert::scan_from_msg(&s).with_context(|| format!("{}: {}", path.display(), m.topic()))
}

/// The labelled scans of a labels bag: the k-th `/leg_cluster_positions` belongs to the k-th
/// `/training_scan` (the PoseArrays carry no stamps).
pub fn labelled_scans(path: &Path) -> Result<Vec<LabelledScan>> {
    let mut bag = BagReader::open(path).with_context(|| path.display().to_string())?;
    let (mut legs, mut scans) = (Vec::new(), Vec::new());
    // Topics come out absolute (ROS 1 relative names are made absolute on read).
    for m in bag.messages(&Filter::all()) {
        match m.topic() {
            "/leg_cluster_positions" => {
                let a: PoseArray = m.decode().with_context(|| path.display().to_string())?;
                legs.push(
                    a.poses
                        .iter()
                        .map(|p| DVec2::new(p.position.x, p.position.y))
                        .collect::<Vec<_>>(),
                );
            }
            "/training_scan" => scans.push(scan_of(&m, path)?),
            _ => {}
        }
    }
    Ok(scans
        .into_iter()
        .zip(legs)
        .map(|(scan, legs_m)| LabelledScan { scan, legs_m })
        .collect())
}

/// Every scan on `topic` of a recording, in order.
pub fn scans(path: &Path, topic: &str) -> Result<Vec<Scan>> {
    let mut bag = BagReader::open(path).with_context(|| path.display().to_string())?;
    let mut out = Vec::new();
    for m in bag.messages(&Filter::all().topics([topic])) {
        out.push(scan_of(&m, path)?);
    }
    Ok(out)
}

/// Labels by scan stamp, for the tracker evaluation.
pub fn labels_by_stamp(labelled: &[LabelledScan], max_leg_pair_m: f64) -> HashMap<i64, ScanLabels> {
    labelled
        .iter()
        .map(|l| {
            (
                l.scan.stamp.nanos,
                ScanLabels::from_legs(l.legs_m.clone(), max_leg_pair_m),
            )
        })
        .collect()
}
