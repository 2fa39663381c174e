//! The weight policy's observation maps `I_s` and `I_p` (paper, section III-A). This is the
//! only encoder in the project: training and the robot both call [`encode_observation`].
//!
//! Layout: each map is 50 x 50 cells of 0.1 m, axes aligned with the fixed frame (odom), the
//! window `[x - 2.5, x + 2.5) x [y - 2.5, y + 2.5)` around the robot position `(x, y)`, so the
//! robot sits on the corner shared by cells 24 and 25 of both axes. Storage is a
//! [`GridMap<i8>`]: row-major, row 0 the lowest y, column 0 the lowest x, index
//! `row * 50 + col`; the network sees the same order as a `[2][50][50]` tensor
//! (channel, row = y, column = x). Cell values are OccupancyGrid values, 0 black,
//! [`GREY`] = 50, [`WHITE`] = 100, published as they are and divided by 100 for the network.

use crate::params::ObsParams;
use crate::raster;
use glam::DVec2;
use swan_common::{GridMap, Person, PolyTrajectory, Pose2, Time};

/// Cells per side of each observation map.
pub const OBS_CELLS: usize = 50;
/// Cell size of the observation maps, metres.
pub const OBS_RESOLUTION_M: f64 = 0.1;
/// Free, unknown, or no person.
pub const BLACK: i8 = 0;
/// Occupied (`I_s`) or a person's current footprint (`I_p`).
pub const GREY: i8 = 50;
/// The previous plan (`I_s`) or a person's predicted motion (`I_p`).
pub const WHITE: i8 = 100;
/// Length of the network input written by [`ObservationMaps::write_tensor`].
pub const TENSOR_LEN: usize = 2 * OBS_CELLS * OBS_CELLS;

/// Length of the policy's kinematic state vector written by [`policy_state`].
pub const STATE_LEN: usize = 5;

/// The kinematic state `X = {v, yaw}` the policy sees beside the maps (paper, section III-A),
/// from odometry exactly as the inference node reads `/odom`: `[v_x, v_y, cos yaw, sin yaw,
/// yaw_rate]` with the velocity in odom (the maps' axes), m/s, and the yaw rate in rad/s.
/// Yaw goes in as cosine and sine so the input has no jump at +-pi.
pub fn policy_state(speed_mps: f64, yaw_rate_radps: f64, yaw_rad: f64) -> [f32; STATE_LEN] {
    let (s, c) = yaw_rad.sin_cos();
    [
        (speed_mps * c) as f32,
        (speed_mps * s) as f32,
        c as f32,
        s as f32,
        yaw_rate_radps as f32,
    ]
}

const HALF_CELLS: f64 = OBS_CELLS as f64 / 2.0;

/// `I_s` and `I_p`, both centred on the robot.
#[derive(Clone, Debug, PartialEq)]
pub struct ObservationMaps {
    /// `I_s`: obstacles grey, the previous plan white over them.
    pub static_map: GridMap<i8>,
    /// `I_p`: predicted motion white, current footprints grey over it.
    pub people_map: GridMap<i8>,
}

/// What the encoder drew and what it had to leave out.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct EncodeStats {
    pub people_drawn: usize,
    /// People with a non-finite position.
    pub people_non_finite: usize,
    /// People under `min_reliability` (or with a NaN reliability).
    pub people_unreliable: usize,
    /// People drawn without prediction because their velocity was not finite.
    pub velocities_non_finite: usize,
    /// Whether a trajectory was given but failed validation.
    pub trajectory_invalid: bool,
    /// Whether the given trajectory ended before `now`.
    pub trajectory_expired: bool,
    /// Trajectory samples joined into segments (0 when none was drawn).
    pub trajectory_samples: usize,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ObservationError {
    #[error("robot pose ({x_m}, {y_m}, {yaw_rad}) is not finite; the maps cannot be centred")]
    NonFinitePose { x_m: f64, y_m: f64, yaw_rad: f64 },
    #[error("tensor buffer holds {got} floats, the observation needs {expected}")]
    TensorSize { expected: usize, got: usize },
}

impl ObservationMaps {
    /// Two black maps centred on the origin of `frame_id`.
    pub fn new(frame_id: &str) -> Self {
        let origin = DVec2::splat(-HALF_CELLS * OBS_RESOLUTION_M);
        let map = GridMap::new(
            frame_id,
            origin,
            OBS_RESOLUTION_M,
            OBS_CELLS,
            OBS_CELLS,
            BLACK,
        );
        Self {
            static_map: map.clone(),
            people_map: map,
        }
    }

    /// The network input: channel 0 `I_s`, channel 1 `I_p`, each row-major with row 0 the
    /// lowest y, values in {0, 0.5, 1}.
    pub fn write_tensor(&self, out: &mut [f32]) -> Result<(), ObservationError> {
        if out.len() != TENSOR_LEN {
            return Err(ObservationError::TensorSize {
                expected: TENSOR_LEN,
                got: out.len(),
            });
        }
        let (s, p) = out.split_at_mut(OBS_CELLS * OBS_CELLS);
        for (o, &v) in s.iter_mut().zip(&self.static_map.data) {
            *o = f32::from(v) / 100.0;
        }
        for (o, &v) in p.iter_mut().zip(&self.people_map.data) {
            *o = f32::from(v) / 100.0;
        }
        Ok(())
    }

    /// [`Self::write_tensor`] into a new vector.
    pub fn to_tensor(&self) -> Vec<f32> {
        let mut v = vec![0.0; TENSOR_LEN];
        // The buffer has the right length by construction.
        let _ = self.write_tensor(&mut v);
        v
    }
}

/// Encodes `I_s` and `I_p` for a robot at `robot_pose` (only its position is used: the maps
/// are aligned with the fixed frame) at time `now`.
///
/// * `static_grid`: the static layer in the fixed frame (any resolution); a cell of the map is
///   grey when the static cell under its centre has cost `>= occupied_threshold`; unknown and
///   outside are black.
/// * `previous_trajectory`: drawn white from `now` (or its start, if later) for
///   `trajectory_horizon_s`, sampled every `trajectory_sample_dt_s` and joined by segments;
///   every cell a segment passes through is white.
/// * `people`: for each person, the capsule swept by its body disc from the current position
///   to the constant-velocity prediction at `prediction_horizon_s` is white; then every
///   person's current disc is grey. A cell belongs to a disc or capsule when its centre is
///   within the radius.
pub fn encode_observation(
    params: &ObsParams,
    now: Time,
    robot_pose: Pose2,
    static_grid: &GridMap<i8>,
    people: &[Person],
    previous_trajectory: Option<&PolyTrajectory>,
) -> Result<(ObservationMaps, EncodeStats), ObservationError> {
    let mut maps = ObservationMaps::new(&static_grid.frame_id);
    let stats = encode_observation_into(
        params,
        now,
        robot_pose,
        static_grid,
        people,
        previous_trajectory,
        &mut maps,
    )?;
    Ok((maps, stats))
}

/// [`encode_observation`] into existing maps (no allocation). On error both maps are black.
pub fn encode_observation_into(
    params: &ObsParams,
    now: Time,
    robot_pose: Pose2,
    static_grid: &GridMap<i8>,
    people: &[Person],
    previous_trajectory: Option<&PolyTrajectory>,
    out: &mut ObservationMaps,
) -> Result<EncodeStats, ObservationError> {
    for m in [&mut out.static_map, &mut out.people_map] {
        m.frame_id.clone_from(&static_grid.frame_id);
        m.resolution_m = OBS_RESOLUTION_M;
        m.width = OBS_CELLS;
        m.height = OBS_CELLS;
        m.data.clear();
        m.data.resize(OBS_CELLS * OBS_CELLS, BLACK);
    }
    if !robot_pose.is_finite() {
        return Err(ObservationError::NonFinitePose {
            x_m: robot_pose.x_m,
            y_m: robot_pose.y_m,
            yaw_rad: robot_pose.yaw_rad,
        });
    }
    let robot = robot_pose.position();
    let origin = DVec2::new(
        robot.x - HALF_CELLS * OBS_RESOLUTION_M,
        robot.y - HALF_CELLS * OBS_RESOLUTION_M,
    );
    out.static_map.origin_m = origin;
    out.people_map.origin_m = origin;
    let mut stats = EncodeStats::default();

    draw_static(params, robot, static_grid, &mut out.static_map.data);
    if let Some(tr) = previous_trajectory {
        draw_trajectory(params, now, robot, tr, &mut out.static_map.data, &mut stats);
    }
    draw_people(params, robot, people, &mut out.people_map.data, &mut stats);
    Ok(stats)
}

/// Centre of cell `c` relative to the robot, along one axis, metres.
fn rel_centre(c: usize) -> f64 {
    ((c as f64 + 0.5) - HALF_CELLS) * OBS_RESOLUTION_M
}

/// A robot-relative coordinate in cell units of the observation map.
fn to_cells(rel: f64) -> f64 {
    rel / OBS_RESOLUTION_M + HALF_CELLS
}

fn draw_static(params: &ObsParams, robot: DVec2, grid: &GridMap<i8>, data: &mut [i8]) {
    if grid.data.len() != grid.width * grid.height {
        return;
    }
    for row in 0..OBS_CELLS {
        let y = robot.y + rel_centre(row);
        for col in 0..OBS_CELLS {
            let p = DVec2::new(robot.x + rel_centre(col), y);
            if grid.at(p).is_some_and(|&c| c >= params.occupied_threshold) {
                data[row * OBS_CELLS + col] = GREY;
            }
        }
    }
}

fn draw_trajectory(
    params: &ObsParams,
    now: Time,
    robot: DVec2,
    tr: &PolyTrajectory,
    data: &mut [i8],
    stats: &mut EncodeStats,
) {
    if tr.validate().is_err() {
        stats.trajectory_invalid = true;
        return;
    }
    let total = tr.duration_s();
    // Saturating: stamps come from outside and their difference must not overflow.
    let t_start = (now.nanos.saturating_sub(tr.start_time.nanos) as f64 * 1e-9).max(0.0);
    // Both are finite: the durations passed validation.
    if t_start > total {
        stats.trajectory_expired = true;
        return;
    }
    let t_end = total.min(t_start + params.trajectory_horizon_s);
    let dt = params.trajectory_sample_dt_s;
    if !(dt > 0.0 && dt.is_finite()) {
        return;
    }
    let cells = |t: f64| {
        let p = tr.eval_rel(t).position_m;
        DVec2::new(to_cells(p.x - robot.x), to_cells(p.y - robot.y))
    };
    let n = OBS_CELLS as f64;
    let mut paint = |a: DVec2, b: DVec2| {
        if let Some((s, e)) = raster::clip_to_box(a, b, n, n) {
            raster::traverse(s, e, 4 * OBS_CELLS + 4, |ix, iy| {
                if (0..OBS_CELLS as i64).contains(&ix) && (0..OBS_CELLS as i64).contains(&iy) {
                    data[iy as usize * OBS_CELLS + ix as usize] = WHITE;
                }
                true
            });
        }
    };
    let mut prev = cells(t_start);
    let mut samples = 1;
    // Each sample time is computed from `t_start`, not accumulated, so the loop ends even
    // where `t_start` is so large that adding `dt` would not change it; the cap is a backstop.
    let max_samples = (params.trajectory_horizon_s / dt).ceil().min(1e5) as usize + 2;
    let mut k = 1usize;
    while k < max_samples {
        let t = t_start + k as f64 * dt;
        if t >= t_end {
            break;
        }
        let p = cells(t);
        paint(prev, p);
        prev = p;
        samples += 1;
        k += 1;
    }
    let last = cells(t_end);
    paint(prev, last);
    stats.trajectory_samples = samples + 1;
}

fn draw_people(
    params: &ObsParams,
    robot: DVec2,
    people: &[Person],
    data: &mut [i8],
    stats: &mut EncodeStats,
) {
    // (relative position, relative predicted position, radius) of everyone drawn.
    let mut drawn: Vec<(DVec2, DVec2, f64)> = Vec::with_capacity(people.len());
    for person in people {
        if !person.position_m.is_finite() {
            stats.people_non_finite += 1;
            continue;
        }
        if person.reliability.is_nan() || person.reliability < params.min_reliability {
            stats.people_unreliable += 1;
            continue;
        }
        let r = if person.radius_m.is_finite() {
            // max/min rather than clamp: unvalidated params (min > max) must not panic.
            person
                .radius_m
                .max(params.min_person_radius_m)
                .min(params.max_person_radius_m)
        } else {
            params.default_person_radius_m
        };
        let mut v = person.velocity_mps;
        if !v.is_finite() {
            stats.velocities_non_finite += 1;
            v = DVec2::ZERO;
        }
        let speed = (v.x * v.x + v.y * v.y).sqrt();
        if speed > params.max_person_speed_mps {
            let scale = params.max_person_speed_mps / speed;
            v = DVec2::new(v.x * scale, v.y * scale);
        }
        let a = DVec2::new(person.position_m.x - robot.x, person.position_m.y - robot.y);
        let h = params.prediction_horizon_s;
        let b = DVec2::new(a.x + v.x * h, a.y + v.y * h);
        drawn.push((a, b, r));
        stats.people_drawn += 1;
    }
    for &(a, b, r) in &drawn {
        paint_capsule(data, a, b, r, WHITE);
    }
    for &(a, _, r) in &drawn {
        paint_capsule(data, a, a, r, GREY);
    }
}

/// Paints every cell whose centre lies within `r` of the segment `a -> b` (robot-relative).
fn paint_capsule(data: &mut [i8], a: DVec2, b: DVec2, r: f64, value: i8) {
    let r2 = r * r;
    let (ex, ey) = (b.x - a.x, b.y - a.y);
    let l2 = ex * ex + ey * ey;
    // Conservative cell bounds of the capsule; the exact test below decides.
    let range = |lo: f64, hi: f64| {
        let c0 = (to_cells(lo - r).floor() - 1.0).clamp(0.0, OBS_CELLS as f64) as usize;
        let c1 = (to_cells(hi + r).floor() + 2.0).clamp(0.0, OBS_CELLS as f64) as usize;
        c0..c1
    };
    for row in range(a.y.min(b.y), a.y.max(b.y)) {
        let cy = rel_centre(row);
        for col in range(a.x.min(b.x), a.x.max(b.x)) {
            let cx = rel_centre(col);
            let (qx, qy) = (cx - a.x, cy - a.y);
            let t = if l2 > 0.0 {
                ((qx * ex + qy * ey) / l2).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let (dx, dy) = (qx - t * ex, qy - t * ey);
            if dx * dx + dy * dy <= r2 {
                data[row * OBS_CELLS + col] = value;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use swan_common::PolyPiece;
    use swan_common::grid::occupancy::{OCCUPIED, UNKNOWN};

    fn person(x: f64, y: f64, vx: f64, vy: f64) -> Person {
        Person {
            id: 1,
            position_m: DVec2::new(x, y),
            velocity_mps: DVec2::new(vx, vy),
            radius_m: 0.25,
            reliability: 1.0,
        }
    }

    fn empty_grid() -> GridMap<i8> {
        GridMap::new("odom", DVec2::new(-10.0, -10.0), 0.1, 200, 200, 0)
    }

    fn count(map: &GridMap<i8>, v: i8) -> usize {
        map.data.iter().filter(|&&c| c == v).count()
    }

    #[test]
    fn origin_layout_and_tensor() {
        let (m, _) = encode_observation(
            &ObsParams::default(),
            Time::ZERO,
            Pose2::new(1.0, -2.0, 0.7),
            &empty_grid(),
            &[],
            None,
        )
        .expect("encodes");
        assert_eq!(m.static_map.origin_m, DVec2::new(-1.5, -4.5));
        assert_eq!((m.people_map.width, m.people_map.height), (50, 50));
        assert!(m.to_tensor().iter().all(|&v| v == 0.0));
    }

    #[test]
    fn static_cells_and_unknown() {
        let mut g = empty_grid();
        // Cell of world point (0.33, 0.12) is occupied; (-0.5, 0.0) unknown.
        *g.get_mut(103, 101).expect("in") = OCCUPIED;
        *g.get_mut(95, 100).expect("in") = UNKNOWN;
        let (m, _) = encode_observation(
            &ObsParams::default(),
            Time::ZERO,
            Pose2::IDENTITY,
            &g,
            &[],
            None,
        )
        .expect("encodes");
        assert_eq!(count(&m.static_map, GREY), 1);
        // World (0.35, 0.15) is the centre of map cell (28, 26).
        assert_eq!(m.static_map.data[26 * 50 + 28], GREY);
        let t = m.to_tensor();
        assert_eq!(t[26 * 50 + 28], 0.5);
    }

    #[test]
    fn person_footprint_and_prediction() {
        let p = ObsParams::default();
        let (m, stats) = encode_observation(
            &p,
            Time::ZERO,
            Pose2::IDENTITY,
            &empty_grid(),
            &[person(0.0, 0.0, 1.0, 0.0)],
            None,
        )
        .expect("encodes");
        assert_eq!(stats.people_drawn, 1);
        // Grey cells are exactly those whose centres lie within the 0.25 m radius.
        let grey = count(&m.people_map, GREY);
        let mut want = 0;
        for r in 0..50 {
            for c in 0..50 {
                let (x, y) = (rel_centre(c), rel_centre(r));
                if x * x + y * y <= 0.0625 {
                    want += 1;
                }
            }
        }
        assert_eq!(grey, want);
        // The prediction reaches 1.5 m east (+ radius), not west.
        assert_eq!(m.people_map.data[25 * 50 + 25 + 16], WHITE);
        assert_eq!(m.people_map.data[25 * 50 + 25 - 4], BLACK);
        assert_eq!(m.people_map.data[25 * 50 + 25 + 18], BLACK);
    }

    #[test]
    fn bad_people_are_counted_not_drawn() {
        let mut nan = person(f64::NAN, 0.0, 0.0, 0.0);
        nan.id = 2;
        let mut unreliable = person(0.0, 0.0, 0.0, 0.0);
        unreliable.reliability = f64::NAN;
        let mut no_v = person(1.0, 1.0, f64::INFINITY, 0.0);
        no_v.radius_m = f64::NAN;
        let (m, s) = encode_observation(
            &ObsParams::default(),
            Time::ZERO,
            Pose2::IDENTITY,
            &empty_grid(),
            &[nan, unreliable, no_v],
            None,
        )
        .expect("encodes");
        assert_eq!(
            (
                s.people_drawn,
                s.people_non_finite,
                s.people_unreliable,
                s.velocities_non_finite
            ),
            (1, 1, 1, 1)
        );
        assert_eq!(count(&m.people_map, WHITE), 0);
        assert!(count(&m.people_map, GREY) > 0);
    }

    fn straight(start: Time, vx: f64, duration_s: f64) -> PolyTrajectory {
        PolyTrajectory {
            start_time: start,
            pieces: vec![PolyPiece {
                duration_s,
                coeffs: [
                    [0.03, vx, 0.0, 0.0, 0.0, 0.0],
                    [0.07, 0.0, 0.0, 0.0, 0.0, 0.0],
                ],
            }],
        }
    }

    #[test]
    fn trajectory_from_now_on() {
        let p = ObsParams::default();
        let tr = straight(Time::ZERO, 1.0, 3.0);
        let (m, s) = encode_observation(
            &p,
            Time::from_secs_f64(1.0),
            Pose2::IDENTITY,
            &empty_grid(),
            &[],
            Some(&tr),
        )
        .expect("encodes");
        // From x = 1.03 to the map edge at 2.5 m: columns 35..=49 of row 25.
        let row: Vec<usize> = (0..50)
            .filter(|&c| m.static_map.data[25 * 50 + c] == WHITE)
            .collect();
        assert_eq!(row, (35..50).collect::<Vec<_>>());
        assert_eq!(count(&m.static_map, WHITE), 15);
        assert!(s.trajectory_samples > 2);
        // White over grey.
        let mut g = empty_grid();
        *g.get_mut(110, 100).expect("in") = OCCUPIED;
        let (m, _) = encode_observation(
            &p,
            Time::from_secs_f64(1.0),
            Pose2::IDENTITY,
            &g,
            &[],
            Some(&tr),
        )
        .expect("encodes");
        assert_eq!(m.static_map.data[25 * 50 + 35], WHITE);
    }

    #[test]
    fn bad_trajectories_and_pose() {
        let p = ObsParams::default();
        let mut tr = straight(Time::ZERO, 1.0, 2.0);
        let (_, s) = encode_observation(
            &p,
            Time::from_secs_f64(2.5),
            Pose2::IDENTITY,
            &empty_grid(),
            &[],
            Some(&tr),
        )
        .expect("encodes");
        assert!(s.trajectory_expired);
        tr.pieces[0].coeffs[1][2] = f64::NAN;
        let (m, s) = encode_observation(
            &p,
            Time::ZERO,
            Pose2::IDENTITY,
            &empty_grid(),
            &[],
            Some(&tr),
        )
        .expect("encodes");
        assert!(s.trajectory_invalid);
        assert_eq!(count(&m.static_map, WHITE), 0);
        let err = encode_observation(
            &p,
            Time::ZERO,
            Pose2::new(f64::NAN, 0.0, 0.0),
            &empty_grid(),
            &[person(0.0, 0.0, 0.0, 0.0)],
            None,
        )
        .expect_err("cannot centre");
        assert!(matches!(err, ObservationError::NonFinitePose { .. }));
        let mut buf = [0.0f32; 3];
        assert_eq!(
            ObservationMaps::new("odom").write_tensor(&mut buf),
            Err(ObservationError::TensorSize {
                expected: TENSOR_LEN,
                got: 3
            })
        );
    }
}
