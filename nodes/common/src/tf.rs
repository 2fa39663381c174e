//! A planar transform tree, as tf2 keeps one: static transforms (`/tf_static`) and time-stamped
//! dynamic ones (`/tf`), looked up along the chain between two frames. Planar only: what a
//! ground robot's frames need (REP 105: `map -> odom -> base_link -> laser_*`).

use crate::{Pose2, Time, wrap_angle};
use std::collections::{HashMap, VecDeque};

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TfError {
    #[error("no transform chain from `{from}` to `{to}` (known frames: {known})")]
    NoChain {
        from: String,
        to: String,
        known: String,
    },
    #[error(
        "transform `{parent}` -> `{child}` has no sample near {at_s:.3} s (held: {first_s:.3} .. {last_s:.3} s)"
    )]
    OutOfRange {
        parent: String,
        child: String,
        at_s: f64,
        first_s: f64,
        last_s: f64,
    },
    #[error("transform `{parent}` -> `{child}` is not finite")]
    NonFinite { parent: String, child: String },
    #[error("frame `{child}` would get a second parent `{parent}` (it has `{existing}`)")]
    TwoParents {
        child: String,
        parent: String,
        existing: String,
    },
}

#[derive(Debug, Clone)]
struct Edge {
    parent: String,
    /// Static edges hold one sample, valid at every time.
    is_static: bool,
    samples: VecDeque<(Time, Pose2)>,
}

/// The tree: each child frame has one parent edge.
#[derive(Debug, Clone)]
pub struct TfTree {
    edges: HashMap<String, Edge>,
    /// How long dynamic samples are kept, seconds.
    pub history_s: f64,
    /// How far past the newest (or before the oldest) sample a lookup may extrapolate by
    /// holding that sample, seconds.
    pub tolerance_s: f64,
}

/// Looks up transforms between frames at a time: what a node object needs of tf, whether the
/// transforms come from a tf listener on DDS or from a tree the in-process stack fills.
pub trait Transforms {
    /// The pose of `source` expressed in `target` at time `t` (`target_T_source`).
    fn lookup(&self, target: &str, source: &str, t: Time) -> Result<Pose2, TfError>;
}

impl Transforms for TfTree {
    fn lookup(&self, target: &str, source: &str, t: Time) -> Result<Pose2, TfError> {
        TfTree::lookup(self, target, source, t)
    }
}

impl Default for TfTree {
    fn default() -> Self {
        Self::new(10.0, 0.1)
    }
}

fn interpolate(a: &(Time, Pose2), b: &(Time, Pose2), t: Time) -> Pose2 {
    let span = b.0.secs_since(a.0);
    if span <= 0.0 {
        return b.1;
    }
    let f = (t.secs_since(a.0) / span).clamp(0.0, 1.0);
    let dyaw = wrap_angle(b.1.yaw_rad - a.1.yaw_rad);
    Pose2::new(
        a.1.x_m + f * (b.1.x_m - a.1.x_m),
        a.1.y_m + f * (b.1.y_m - a.1.y_m),
        wrap_angle(a.1.yaw_rad + f * dyaw),
    )
}

impl TfTree {
    pub fn new(history_s: f64, tolerance_s: f64) -> Self {
        Self {
            edges: HashMap::new(),
            history_s,
            tolerance_s,
        }
    }

    /// Adds `child`'s pose in `parent` at `stamp` (`is_static`: valid at every time).
    /// A sample older than the newest held one for the same edge is a time jump backwards (a
    /// bag looping): the edge's history restarts from it.
    pub fn insert(
        &mut self,
        parent: &str,
        child: &str,
        stamp: Time,
        pose: Pose2,
        is_static: bool,
    ) -> Result<(), TfError> {
        if !pose.is_finite() {
            return Err(TfError::NonFinite {
                parent: parent.into(),
                child: child.into(),
            });
        }
        let edge = self.edges.entry(child.to_string()).or_insert_with(|| Edge {
            parent: parent.to_string(),
            is_static,
            samples: VecDeque::new(),
        });
        if edge.parent != parent {
            return Err(TfError::TwoParents {
                child: child.into(),
                parent: parent.into(),
                existing: edge.parent.clone(),
            });
        }
        edge.is_static = is_static;
        if is_static {
            edge.samples.clear();
            edge.samples.push_back((stamp, pose));
            return Ok(());
        }
        if edge.samples.back().is_some_and(|(t, _)| *t > stamp) {
            edge.samples.clear();
        }
        edge.samples.push_back((stamp, pose));
        let keep_from = stamp + (-self.history_s);
        while edge.samples.len() > 2 && edge.samples.front().is_some_and(|(t, _)| *t < keep_from) {
            edge.samples.pop_front();
        }
        Ok(())
    }

    fn edge_at(&self, child: &str, edge: &Edge, t: Time) -> Result<Pose2, TfError> {
        let (Some(first), Some(last)) = (edge.samples.front(), edge.samples.back()) else {
            unreachable!("edges are created with a sample")
        };
        if edge.is_static {
            return Ok(last.1);
        }
        if t >= last.0 {
            if t.secs_since(last.0) <= self.tolerance_s {
                return Ok(last.1);
            }
        } else if t <= first.0 {
            if first.0.secs_since(t) <= self.tolerance_s {
                return Ok(first.1);
            }
        } else {
            let i = edge.samples.partition_point(|(s, _)| *s <= t);
            return Ok(interpolate(&edge.samples[i - 1], &edge.samples[i], t));
        }
        Err(TfError::OutOfRange {
            parent: edge.parent.clone(),
            child: child.to_string(),
            at_s: t.as_secs_f64(),
            first_s: first.0.as_secs_f64(),
            last_s: last.0.as_secs_f64(),
        })
    }

    /// Chain from `frame` up to the root: `(frame, parent)` pairs.
    fn ancestors(&self, frame: &str) -> Vec<String> {
        let mut out = vec![frame.to_string()];
        let mut cur = frame;
        while let Some(e) = self.edges.get(cur) {
            if out.contains(&e.parent) || out.len() > 64 {
                break;
            }
            out.push(e.parent.clone());
            cur = &e.parent;
        }
        out
    }

    /// Pose of `frame` in its ancestor `root` at time `t`.
    fn pose_in_ancestor(&self, frame: &str, root: &str, t: Time) -> Result<Pose2, TfError> {
        let mut pose = Pose2::IDENTITY;
        let mut cur = frame.to_string();
        while cur != root {
            let Some(edge) = self.edges.get(&cur) else {
                break;
            };
            pose = self.edge_at(&cur, edge, t)?.compose(&pose);
            cur = edge.parent.clone();
        }
        Ok(pose)
    }

    /// The pose of `source` expressed in `target` at time `t`: maps points from `source`
    /// coordinates to `target` coordinates (`target_T_source`).
    pub fn lookup(&self, target: &str, source: &str, t: Time) -> Result<Pose2, TfError> {
        if target == source {
            return Ok(Pose2::IDENTITY);
        }
        let up_source = self.ancestors(source);
        let up_target = self.ancestors(target);
        let Some(common) = up_source.iter().find(|f| up_target.contains(f)) else {
            let mut known: Vec<&str> = self
                .edges
                .iter()
                .flat_map(|(c, e)| [c.as_str(), e.parent.as_str()])
                .collect();
            known.sort_unstable();
            known.dedup();
            return Err(TfError::NoChain {
                from: source.into(),
                to: target.into(),
                known: known.join(", "),
            });
        };
        let source_in_common = self.pose_in_ancestor(source, common, t)?;
        let target_in_common = self.pose_in_ancestor(target, common, t)?;
        Ok(target_in_common.inverse().compose(&source_in_common))
    }

    /// Whether the frame appears in the tree (as a child or a parent).
    pub fn has_frame(&self, frame: &str) -> bool {
        self.edges.contains_key(frame) || self.edges.values().any(|e| e.parent == frame)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec2;

    fn t(s: f64) -> Time {
        Time::from_secs_f64(s)
    }

    #[test]
    fn chains_statics_and_interpolation() {
        let mut tf = TfTree::default();
        tf.insert(
            "base_link",
            "laser_front",
            t(0.0),
            Pose2::new(0.8, 0.3, 0.785),
            true,
        )
        .expect("ok");
        tf.insert(
            "odom",
            "base_link",
            t(1.0),
            Pose2::new(0.0, 0.0, 0.0),
            false,
        )
        .expect("ok");
        tf.insert(
            "odom",
            "base_link",
            t(2.0),
            Pose2::new(2.0, 0.0, 1.0),
            false,
        )
        .expect("ok");
        tf.insert("map", "odom", t(1.0), Pose2::new(10.0, 0.0, 0.0), false)
            .expect("ok");
        tf.insert("map", "odom", t(2.0), Pose2::new(10.0, 0.0, 0.0), false)
            .expect("ok");
        let b = tf
            .lookup("odom", "base_link", t(1.5))
            .expect("interpolated");
        assert!((b.x_m - 1.0).abs() < 1e-9 && (b.yaw_rad - 0.5).abs() < 1e-9);
        let l = tf.lookup("map", "laser_front", t(1.0)).expect("chain");
        assert!((l.x_m - 10.8).abs() < 1e-9 && (l.y_m - 0.3).abs() < 1e-9);
        // The inverse direction maps back.
        let inv = tf.lookup("laser_front", "map", t(1.0)).expect("chain");
        let p = inv.transform_point(l.transform_point(DVec2::new(1.0, 2.0)));
        assert!((p - DVec2::new(1.0, 2.0)).length() < 1e-9);
        // Static edges hold at every time; dynamic ones only near their samples.
        assert!(tf.lookup("base_link", "laser_front", t(1e6)).is_ok());
        assert!(matches!(
            tf.lookup("odom", "base_link", t(5.0)),
            Err(TfError::OutOfRange { .. })
        ));
        assert!(matches!(
            tf.lookup("odom", "nowhere", t(1.0)),
            Err(TfError::NoChain { .. })
        ));
    }

    #[test]
    fn bad_samples_are_errors_and_time_jumps_restart() {
        let mut tf = TfTree::default();
        assert!(
            tf.insert(
                "odom",
                "base_link",
                t(1.0),
                Pose2::new(f64::NAN, 0.0, 0.0),
                false
            )
            .is_err()
        );
        tf.insert("odom", "base_link", t(5.0), Pose2::IDENTITY, false)
            .expect("ok");
        assert!(matches!(
            tf.insert("map", "base_link", t(5.0), Pose2::IDENTITY, false),
            Err(TfError::TwoParents { .. })
        ));
        // A bag loop: time goes back, history restarts instead of refusing.
        tf.insert(
            "odom",
            "base_link",
            t(0.5),
            Pose2::new(1.0, 0.0, 0.0),
            false,
        )
        .expect("ok");
        assert!((tf.lookup("odom", "base_link", t(0.5)).expect("ok").x_m - 1.0).abs() < 1e-12);
    }
}
