//! Swan's laser leg tracker core: two (or one, or more) 2D lidars to tracked people with
//! velocities, with no middleware.
//!
//! Pipeline, per scan, in stamp order (the lidars are not synchronised, so each scan is
//! placed and fused at its own time rather than merged at a common one):
//! 1. [`input::sanitise`]: header and per-beam checks (NaN, infinities, zero, out of range,
//!    the robot's own body, mixed pixels), every rejection counted in [`InputStats`]; each
//!    beam placed in `odom` through its lidar mount and the odometry interpolated at the
//!    beam's own time.
//! 2. [`segment::segment`] with a range-adaptive jump distance, then [`segment::features`].
//! 3. [`classifier::LegClassifier`]: boosted trees trained on simulator scans (`models/`).
//! 4. [`static_map::StaticMap`]: leg-like clusters on structure seen continuously for
//!    seconds are rejected (ghost legs along walls).
//! 5. [`people::pair_legs`], then [`tracker::Tracker`]: constant-velocity Kalman filters,
//!    Hungarian assignment with Mahalanobis gating, confirmed births, timed deaths.
//!
//! ```
//! use swan_leg_tracker::{LegTrackerParams, State, update};
//! use swan_common::{Pose2, Time};
//! let params = LegTrackerParams::default();
//! let mut state = State::new(&params).expect("shipped model");
//! state.set_lidar_mount("laser_front", Pose2::new(0.8, 0.3, 0.7));
//! state.push_odometry(&params, Time::from_secs_f64(0.0), Pose2::IDENTITY);
//! let out = update(&params, &mut state, &[]);
//! assert!(out.people.is_empty());
//! ```

pub mod classifier;
pub mod hungarian;
pub mod input;
pub mod labelled;
pub mod metrics;
pub mod node;
pub mod params;
pub mod people;
pub mod segment;
pub mod static_map;
pub mod synth;
pub mod tracker;
pub mod training;

pub use classifier::{LegClassifier, ModelError};
pub use input::{InputStats, ScanReject};
pub use node::{LegTrackerNode, LegTrackerNodeParams};
pub use params::LegTrackerParams;

use input::{CleanScan, OdomBuffer, OdomReject};
use people::LegCandidate;
use segment::Cluster;
use serde::Serialize;
use static_map::StaticMap;
use std::collections::HashMap;
use swan_common::grid::occupancy::OCCUPIED;
use swan_common::{DVec2, GridMap, Person, Pose2, Scan, Time};
use tracker::{PersonMeasurement, Tracker};

/// A classified cluster, for markers and for the evaluation.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct LegDetection {
    /// Estimated leg centre, odom.
    pub position_m: DVec2,
    /// Classifier probability (0 when the static check rejected it before classifying).
    pub probability: f64,
    /// The cluster lies on static structure and was not used as a leg.
    pub on_static: bool,
    /// Counted as a leg (probability above the threshold and not on structure).
    pub is_leg: bool,
    pub points: usize,
    /// Frame of the lidar that saw it.
    pub frame_id: String,
}

/// A track as markers show it, tentative ones included.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TrackView {
    pub id: u64,
    pub position_m: DVec2,
    pub velocity_mps: DVec2,
    pub position_std_m: f64,
    pub confirmed: bool,
    pub age_s: f64,
}

/// What one update produced.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Output {
    /// Time of the newest scan processed (of the state, if none was).
    pub stamp: Time,
    /// Confirmed tracks, odom frame, predicted to `stamp`.
    pub people: Vec<Person>,
    /// Every tracked hypothesis, for markers.
    pub tracks: Vec<TrackView>,
    /// Every leg-sized cluster that was checked.
    pub legs: Vec<LegDetection>,
    /// Returns that are not people (odom): non-leg clusters, legs on structure, and legs not
    /// yet part of a confirmed track, for the local maps.
    pub obstacle_points_m: Vec<DVec2>,
    /// The scans that were not used, with the reason (also counted in [`State::stats`]).
    pub rejected: Vec<(String, ScanReject)>,
    /// Scans processed in this update.
    pub scans_used: usize,
}

/// Everything the tracker remembers between updates.
#[derive(Debug)]
pub struct State {
    classifier: LegClassifier,
    mounts: HashMap<String, Pose2>,
    odom: OdomBuffer,
    static_map: StaticMap,
    tracker: Tracker,
    /// The prior map (occupancy, its own frame) and its pose in odom, when given.
    prior_map: Option<(GridMap<i8>, Pose2)>,
    stats: InputStats,
    last_stamp_per_frame: HashMap<String, Time>,
    last_stamp: Time,
    // Scratch buffers, kept to keep the hot path free of allocation.
    clean: CleanScan,
    clusters: Vec<Cluster>,
    candidates: Vec<(Cluster, LegCandidate)>,
    measurements: Vec<PersonMeasurement>,
    leg_to_meas: Vec<Option<usize>>,
    predicted: Vec<DVec2>,
}

impl State {
    /// A fresh state with the classifier named by `params.classifier.model_path` (the shipped
    /// model when empty). Fails with a clear error if the model is missing or malformed.
    pub fn new(params: &LegTrackerParams) -> Result<Self, ModelError> {
        Ok(Self::with_classifier(
            params,
            LegClassifier::load(&params.classifier.model_path)?,
        ))
    }

    pub fn with_classifier(params: &LegTrackerParams, classifier: LegClassifier) -> Self {
        Self {
            classifier,
            mounts: HashMap::new(),
            odom: OdomBuffer::default(),
            static_map: StaticMap::new(&params.static_map),
            tracker: Tracker::default(),
            prior_map: None,
            stats: InputStats::default(),
            last_stamp_per_frame: HashMap::new(),
            last_stamp: Time::ZERO,
            clean: CleanScan::default(),
            clusters: Vec::new(),
            candidates: Vec::new(),
            measurements: Vec::new(),
            leg_to_meas: Vec::new(),
            predicted: Vec::new(),
        }
    }

    /// Sets (or replaces) the pose of lidar `frame_id` in `base_link`, from `/tf_static`.
    /// Non-finite poses are refused, counted and return false.
    pub fn set_lidar_mount(&mut self, frame_id: &str, pose_in_base: Pose2) -> bool {
        if !pose_in_base.is_finite() {
            self.stats.mounts_rejected_non_finite += 1;
            return false;
        }
        self.mounts.insert(frame_id.to_string(), pose_in_base);
        true
    }

    /// Adds an odometry sample (`odom` <- `base_link` at `stamp`). Non-finite and
    /// out-of-order samples are dropped and counted.
    pub fn push_odometry(&mut self, params: &LegTrackerParams, stamp: Time, pose: Pose2) {
        match self.odom.push(stamp, pose, params.input.odom_buffer_s) {
            Ok(()) => {}
            Err(OdomReject::NonFinite) => self.stats.odom_rejected_non_finite += 1,
            Err(OdomReject::OutOfOrder) => self.stats.odom_out_of_order += 1,
        }
    }

    pub fn stats(&self) -> &InputStats {
        &self.stats
    }

    /// Sets the prior map and where it lies in odom (`odom <- map`); `None` drops it.
    /// Leg-sized clusters on its occupied cells are structure (`static_map.prior_map_margin_m`).
    pub fn set_prior_map(&mut self, map: Option<(GridMap<i8>, Pose2)>) {
        self.prior_map = map.filter(|(_, pose)| pose.is_finite());
    }

    /// Moves the prior map in odom (localisation corrected `odom <- map`).
    pub fn set_prior_map_pose(&mut self, odom_from_map: Pose2) {
        if let Some((_, pose)) = &mut self.prior_map
            && odom_from_map.is_finite()
        {
            *pose = odom_from_map;
        }
    }

    /// The base's pose in odom at `t` from the odometry held (as the scans are placed).
    pub fn base_pose_at(&self, t: Time, max_extrapolation_s: f64) -> Option<Pose2> {
        self.odom.pose_at(t, max_extrapolation_s)
    }

    /// The frame of the prior map in use, if one is placed.
    pub fn prior_map_frame(&self) -> Option<&str> {
        self.prior_map.as_ref().map(|(m, _)| m.frame_id.as_str())
    }

    pub fn tracker(&self) -> &Tracker {
        &self.tracker
    }

    pub fn classifier(&self) -> &LegClassifier {
        &self.classifier
    }
}

/// Processes `scans` (any number, any order, from any known lidars) and returns the people.
pub fn update(params: &LegTrackerParams, state: &mut State, scans: &[Scan]) -> Output {
    let mut out = Output::default();
    let mut order: Vec<usize> = (0..scans.len()).collect();
    order.sort_by_key(|&i| scans[i].stamp);
    for i in order {
        let scan = &scans[i];
        state.stats.scans_received += 1;
        match process_scan(params, state, scan, &mut out) {
            Ok(()) => {
                state.stats.scans_used += 1;
                out.scans_used += 1;
            }
            Err(r) => out.rejected.push((scan.frame_id.clone(), r)),
        }
    }
    out.stamp = state.last_stamp;
    let tp = &params.tracking;
    out.people = state
        .tracker
        .people(tp, out.stamp, params.people.person_radius_m);
    out.tracks = state
        .tracker
        .tracks
        .iter()
        .map(|t| TrackView {
            id: t.id,
            position_m: t.position_m(),
            velocity_mps: t.velocity_mps(),
            position_std_m: t.position_std_m(),
            confirmed: t.confirmed,
            age_s: t.age_s(out.stamp),
        })
        .collect();
    out
}

fn process_scan(
    params: &LegTrackerParams,
    state: &mut State,
    scan: &Scan,
    out: &mut Output,
) -> Result<(), ScanReject> {
    let Some(&mount) = state.mounts.get(&scan.frame_id) else {
        state.stats.scans_unknown_frame += 1;
        return Err(ScanReject::UnknownFrame);
    };
    if let Some(&last) = state.last_stamp_per_frame.get(&scan.frame_id)
        && scan.stamp <= last
    {
        state.stats.scans_out_of_order += 1;
        return Err(ScanReject::OutOfOrder);
    }
    input::sanitise(
        &params.input,
        scan,
        mount,
        &state.odom,
        &mut state.stats,
        &mut state.clean,
    )?;
    state
        .last_stamp_per_frame
        .insert(scan.frame_id.clone(), scan.stamp);
    let clean = &state.clean;
    let t = clean.stamp;
    if t > state.last_stamp {
        state.last_stamp = t;
    }

    let sp = &params.segmentation;
    let mp = &params.static_map;
    segment::segment(sp, clean, &mut state.clusters);
    state.candidates.clear();
    let mut leg_cluster = vec![false; state.clusters.len()];
    for (ci, &c) in state.clusters.iter().enumerate() {
        let pts = &clean.returns[c.start..c.end];
        let leg_sized = c.len() >= sp.min_points
            && pts.iter().all(|r| r.detectable)
            && pts[0].lidar_m.distance(pts[c.len() - 1].lidar_m) <= sp.max_leg_width_m;
        if !leg_sized {
            continue;
        }
        let on_static = mp.enabled && {
            let hits = pts
                .iter()
                .filter(|r| state.static_map.is_static(mp, r.odom_m, t))
                .count();
            hits as f64 >= mp.static_fraction * c.len() as f64
        };
        let (f, g) = segment::features(clean, c, params.input.mixed_pixel_jump_m);
        let on_static = on_static
            || state.prior_map.as_ref().is_some_and(|(map, pose)| {
                on_prior_map(map, pose, g.centre_odom_m, mp.prior_map_margin_m)
            });
        let probability = if on_static {
            0.0
        } else {
            state.classifier.probability(&f)
        };
        let is_leg = !on_static && probability >= params.classifier.leg_threshold;
        out.legs.push(LegDetection {
            position_m: g.centre_odom_m,
            probability,
            on_static,
            is_leg,
            points: c.len(),
            frame_id: scan.frame_id.clone(),
        });
        if is_leg {
            leg_cluster[ci] = true;
            state.candidates.push((
                c,
                LegCandidate {
                    centre_m: g.centre_odom_m,
                    probability,
                    width_m: g.width_m,
                },
            ));
        }
    }

    let legs: Vec<LegCandidate> = state.candidates.iter().map(|(_, l)| *l).collect();
    state.tracker.predicted_confirmed(t, &mut state.predicted);
    people::pair_legs(
        &params.people,
        &params.tracking,
        &legs,
        &state.predicted,
        &mut state.measurements,
        &mut state.leg_to_meas,
    );
    let report = state.tracker.step(&params.tracking, t, &state.measurements);

    // Legs that went into a confirmed track are people; every other return is an obstacle.
    let confirmed: Vec<u64> = state
        .tracker
        .tracks
        .iter()
        .filter(|tr| tr.confirmed)
        .map(|tr| tr.id)
        .collect();
    let mut person_cluster = vec![false; state.clusters.len()];
    let mut k = 0;
    for (ci, is_leg) in leg_cluster.iter().enumerate() {
        if !*is_leg {
            continue;
        }
        let track = state.leg_to_meas[k].and_then(|m| report.measurement_track[m]);
        person_cluster[ci] = track.is_some_and(|id| confirmed.contains(&id));
        k += 1;
    }
    for (ci, c) in state.clusters.iter().enumerate() {
        if !person_cluster[ci] {
            out.obstacle_points_m
                .extend(clean.returns[c.start..c.end].iter().map(|r| r.odom_m));
        }
    }

    // Feed the structure memory with everything not near a person seen walking, so that a
    // person who stops is never learned as a wall.
    if mp.enabled {
        let ex2 = mp.track_exclusion_radius_m * mp.track_exclusion_radius_m;
        let people: Vec<DVec2> = state
            .tracker
            .tracks
            .iter()
            .filter(|tr| tr.confirmed && tr.travelled_m >= mp.exclusion_min_travel_m)
            .map(|tr| tr.position_m())
            .collect();
        for r in &clean.returns {
            if people.iter().all(|p| p.distance_squared(r.odom_m) > ex2) {
                state.static_map.hit(mp, r.odom_m, t);
            }
        }
    }
    Ok(())
}

/// Whether `p` (odom) lies within `margin_m` of an occupied cell of `map` (placed at
/// `odom_from_map`); never for a negative margin or a point off the map.
fn on_prior_map(map: &GridMap<i8>, odom_from_map: &Pose2, p: DVec2, margin_m: f64) -> bool {
    if margin_m < 0.0 || map.resolution_m <= 0.0 {
        return false;
    }
    let q = odom_from_map.inverse_transform_point(p);
    let r = (margin_m / map.resolution_m).ceil() as i64;
    let Some((cx, cy)) = map.cell_of(q) else {
        return false;
    };
    for dy in -r..=r {
        for dx in -r..=r {
            let (ix, iy) = (cx as i64 + dx, cy as i64 + dy);
            if ix < 0 || iy < 0 {
                continue;
            }
            let (ix, iy) = (ix as usize, iy as usize);
            if map.get(ix, iy).is_some_and(|&v| v >= OCCUPIED)
                && map.cell_centre(ix, iy).distance(q) <= margin_m + 0.5 * map.resolution_m
            {
                return true;
            }
        }
    }
    false
}

#[cfg(test)]
mod tests;
