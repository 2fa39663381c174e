//! Scenes: the static world (walls and obstacle polygons), pedestrian routes and the robot's
//! start and goal sets, read from `params/scenes/*.yaml` and checked once at load.
//!
//! Validation errors name the file and the entry, e.g.
//! `scenes/x.yaml: pedestrians[3].route[1]: point (2, 4) inside obstacle 2`.

use crate::behaviour::Behaviour;
use crate::geom::{Segment, point_in_polygon, polygon_area, polygon_touches_segment};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use swan_common::{DVec2, Footprint, Pose2};

/// A wall: a chain of line segments (zero thickness; lidars and people treat it as a line).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WallSpec {
    /// Vertices `[x, y]` in metres, at least two.
    pub points: Vec<[f64; 2]>,
    /// Joins the last vertex back to the first.
    #[serde(default)]
    pub closed: bool,
}

/// An axis-aligned rectangle rotated by `yaw_rad` about its centre.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoxSpec {
    /// Centre `[x, y]`, metres.
    pub center: [f64; 2],
    /// `[length along x, width along y]` before rotation, metres.
    pub size: [f64; 2],
    #[serde(default)]
    pub yaw_rad: f64,
}

/// A solid static obstacle: exactly one of `box` or `polygon`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObstacleSpec {
    #[serde(default, rename = "box", skip_serializing_if = "Option::is_none")]
    pub box_: Option<BoxSpec>,
    /// A simple polygon, vertices `[x, y]` in metres, either winding.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub polygon: Option<Vec<[f64; 2]>>,
}

impl ObstacleSpec {
    /// A `box` obstacle.
    pub fn rectangle(center: [f64; 2], size: [f64; 2], yaw_rad: f64) -> Self {
        Self {
            box_: Some(BoxSpec {
                center,
                size,
                yaw_rad,
            }),
            polygon: None,
        }
    }
}

/// What a pedestrian does at the end of its route.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RouteMode {
    /// Walk the route forwards, then backwards, and so on (the paper's training world).
    #[default]
    BackAndForth,
    /// From the last point walk on to the first.
    Loop,
    /// Reappear at the first point and walk the route again (anyone standing there is
    /// separated from the newcomer like any other overlap).
    Respawn,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PedestrianSpec {
    /// Way points `[x, y]`, metres; the person walks straight between them. One point: a person
    /// standing there (in a conversation, a queue), who steps back to it when pushed away.
    pub route: Vec<[f64; 2]>,
    #[serde(default)]
    pub mode: RouteMode,
    /// Fixed desired walking speed, m/s; drawn per person (seeded) when absent.
    #[serde(default)]
    pub speed_mps: Option<f64>,
    /// How this person treats the robot; drawn from the crowd's `behaviours` mix when absent.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub behaviour: Option<Behaviour>,
    /// People walking this route together (friends, a family): 2-4 keep together, at one
    /// speed; absent or 1: one person.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub group: Option<u32>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotTaskSpec {
    /// Start poses `[x, y, yaw_rad]` of `base_link`.
    pub starts: Vec<[f64; 3]>,
    /// Goal positions `[x, y]`.
    pub goals: Vec<[f64; 2]>,
    /// A goal closer than this to the drawn start is not drawn (so with the same points as
    /// starts and goals, the goal is one of the *other* ends), metres.
    #[serde(default)]
    pub min_start_goal_distance_m: f64,
}

/// A scene file as written.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneFile {
    pub name: String,
    #[serde(default)]
    pub description: String,
    /// `[x_min, y_min, x_max, y_max]` of the area pictures show and everything must lie in, metres.
    pub bounds: [f64; 4],
    #[serde(default)]
    pub walls: Vec<WallSpec>,
    #[serde(default)]
    pub obstacles: Vec<ObstacleSpec>,
    #[serde(default)]
    pub pedestrians: Vec<PedestrianSpec>,
    pub robot: RobotTaskSpec,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SceneError {
    #[error("cannot read scene file {path}: {message}")]
    Io { path: PathBuf, message: String },
    #[error("{path}: {message}")]
    Parse { path: PathBuf, message: String },
    /// A semantic problem with one entry, `entry` is its path inside the file.
    #[error("{path}: {entry}: {message}")]
    Invalid {
        path: PathBuf,
        entry: String,
        message: String,
    },
    #[error("scene `{name}` is neither a file nor a built-in scene (built-in: {builtin})")]
    Unknown { name: String, builtin: String },
}

/// Which piece of static geometry a segment belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum StaticId {
    Wall(usize),
    Obstacle(usize),
}

/// A pedestrian route, checked.
#[derive(Clone, Debug, PartialEq)]
pub struct Route {
    pub points: Vec<DVec2>,
    pub mode: RouteMode,
    pub speed_mps: Option<f64>,
    pub behaviour: Option<Behaviour>,
    /// People on the route, walking together (at least 1).
    pub group_size: usize,
}

/// A loaded, validated scene.
#[derive(Clone, Debug, PartialEq)]
pub struct World {
    pub name: String,
    pub description: String,
    pub bounds_min: DVec2,
    pub bounds_max: DVec2,
    /// Every static edge (walls and obstacle outlines), what lidars and contacts test.
    pub segments: Vec<Segment>,
    pub segment_owner: Vec<StaticId>,
    /// Obstacle outlines (solid polygons), counter-clockwise.
    pub obstacles: Vec<Vec<DVec2>>,
    /// Wall chains as vertex lists (closed chains repeat the first vertex at the end).
    pub walls: Vec<Vec<DVec2>>,
    pub routes: Vec<Route>,
    pub starts: Vec<Pose2>,
    pub goals: Vec<DVec2>,
    pub min_start_goal_distance_m: f64,
}

/// Clearance a route point needs from static geometry: a body radius plus a margin.
pub const ROUTE_CLEARANCE_M: f64 = 0.3;

fn v(p: [f64; 2]) -> DVec2 {
    DVec2::new(p[0], p[1])
}

fn invalid(path: &Path, entry: String, message: String) -> SceneError {
    SceneError::Invalid {
        path: path.to_path_buf(),
        entry,
        message,
    }
}

fn check_finite(path: &Path, entry: &str, xs: &[f64]) -> Result<(), SceneError> {
    if xs.iter().all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err(invalid(
            path,
            entry.to_string(),
            format!("non-finite value in {xs:?}"),
        ))
    }
}

fn fmt_pt(p: DVec2) -> String {
    format!("({}, {})", p.x, p.y)
}

impl World {
    /// Reads and validates a scene file.
    pub fn load(path: &Path) -> Result<World, SceneError> {
        let text = std::fs::read_to_string(path).map_err(|e| SceneError::Io {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        Self::from_yaml(&text, path)
    }

    /// Parses and validates scene text; `path` is only used in error messages.
    pub fn from_yaml(text: &str, path: &Path) -> Result<World, SceneError> {
        let file: SceneFile = serde_yaml_ng::from_str(text).map_err(|e| SceneError::Parse {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        Self::from_spec(&file, path)
    }

    /// Checks a scene's bounds, walls and obstacles and builds its static geometry alone: no
    /// pedestrians, starts or goals (those of `file` are ignored). What a scene generator tests
    /// candidate routes and tasks against before the scene is whole.
    pub fn static_geometry(file: &SceneFile, path: &Path) -> Result<World, SceneError> {
        let bad = |entry: String, message: String| invalid(path, entry, message);
        let finite = |entry: &str, xs: &[f64]| check_finite(path, entry, xs);
        finite("bounds", &file.bounds)?;
        let [x0, y0, x1, y1] = file.bounds;
        if !(x1 > x0 && y1 > y0) {
            return Err(bad(
                "bounds".into(),
                format!(
                    "{:?} must be [x_min, y_min, x_max, y_max] with max > min",
                    file.bounds
                ),
            ));
        }
        let (bmin, bmax) = (DVec2::new(x0, y0), DVec2::new(x1, y1));
        let in_bounds = |p: DVec2| p.x >= x0 && p.x <= x1 && p.y >= y0 && p.y <= y1;

        let mut segments = Vec::new();
        let mut owner = Vec::new();
        let mut walls = Vec::new();
        for (i, w) in file.walls.iter().enumerate() {
            if w.points.len() < 2 {
                return Err(bad(
                    format!("walls[{i}].points"),
                    "needs at least 2 points".into(),
                ));
            }
            let mut pts = Vec::new();
            for (j, p) in w.points.iter().enumerate() {
                finite(&format!("walls[{i}].points[{j}]"), p)?;
                pts.push(v(*p));
            }
            if w.closed {
                pts.push(pts[0]);
            }
            for (j, pair) in pts.windows(2).enumerate() {
                if pair[0] == pair[1] {
                    return Err(bad(
                        format!("walls[{i}].points[{j}]"),
                        "repeats the previous point (zero-length segment)".into(),
                    ));
                }
                segments.push(Segment::new(pair[0], pair[1]));
                owner.push(StaticId::Wall(i));
            }
            walls.push(pts);
        }
        let mut obstacles = Vec::new();
        for (i, o) in file.obstacles.iter().enumerate() {
            let entry = format!("obstacles[{i}]");
            let mut pts: Vec<DVec2> = match (&o.box_, &o.polygon) {
                (Some(b), None) => {
                    let (center, size) = (b.center, b.size);
                    finite(&entry, &[center[0], center[1], size[0], size[1], b.yaw_rad])?;
                    if !(size[0] > 0.0 && size[1] > 0.0) {
                        return Err(bad(
                            format!("{entry}.box.size"),
                            format!("{size:?} must be positive"),
                        ));
                    }
                    let pose = Pose2::new(center[0], center[1], b.yaw_rad);
                    let (hx, hy) = (0.5 * size[0], 0.5 * size[1]);
                    [(hx, hy), (-hx, hy), (-hx, -hy), (hx, -hy)]
                        .iter()
                        .map(|&(x, y)| pose.transform_point(DVec2::new(x, y)))
                        .collect()
                }
                (None, Some(p)) => {
                    for (j, q) in p.iter().enumerate() {
                        finite(&format!("{entry}.polygon[{j}]"), q)?;
                    }
                    p.iter().map(|&q| v(q)).collect()
                }
                _ => {
                    return Err(bad(entry, "needs exactly one of `box` or `polygon`".into()));
                }
            };
            if pts.len() < 3 || polygon_area(&pts).abs() < 1e-6 {
                return Err(bad(
                    entry,
                    "polygon needs 3 or more points and a non-zero area".into(),
                ));
            }
            let n = pts.len();
            for a in 0..n {
                for b in a + 2..n {
                    if a == 0 && b == n - 1 {
                        continue;
                    }
                    let s = Segment::new(pts[a], pts[(a + 1) % n]);
                    let t = Segment::new(pts[b], pts[(b + 1) % n]);
                    if s.intersects(&t) {
                        return Err(bad(
                            entry,
                            format!("edges {a} and {b} cross (the polygon must be simple)"),
                        ));
                    }
                }
            }
            if polygon_area(&pts) < 0.0 {
                pts.reverse();
            }
            for k in 0..n {
                segments.push(Segment::new(pts[k], pts[(k + 1) % n]));
                owner.push(StaticId::Obstacle(i));
            }
            obstacles.push(pts);
        }
        for (k, s) in segments.iter().enumerate() {
            if !in_bounds(s.a) || !in_bounds(s.b) {
                let e = match owner[k] {
                    StaticId::Wall(i) => format!("walls[{i}]"),
                    StaticId::Obstacle(i) => format!("obstacles[{i}]"),
                };
                return Err(bad(e, "lies outside bounds".into()));
            }
        }

        Ok(World {
            name: file.name.clone(),
            description: file.description.clone(),
            bounds_min: bmin,
            bounds_max: bmax,
            segments,
            segment_owner: owner,
            obstacles,
            walls,
            routes: Vec::new(),
            starts: Vec::new(),
            goals: Vec::new(),
            min_start_goal_distance_m: file.robot.min_start_goal_distance_m,
        })
    }

    /// Validates a scene and builds its geometry; `path` is only used in error messages.
    pub fn from_spec(file: &SceneFile, path: &Path) -> Result<World, SceneError> {
        let world_probe = Self::static_geometry(file, path)?;
        let bad = |entry: String, message: String| invalid(path, entry, message);
        let finite = |entry: &str, xs: &[f64]| check_finite(path, entry, xs);
        let (bmin, bmax) = (world_probe.bounds_min, world_probe.bounds_max);
        let in_bounds = |p: DVec2| p.x >= bmin.x && p.x <= bmax.x && p.y >= bmin.y && p.y <= bmax.y;
        let point_problem = |p: DVec2, clearance: f64| -> Option<String> {
            if !in_bounds(p) {
                return Some(format!("point {} outside bounds", fmt_pt(p)));
            }
            if let Some(i) = world_probe.obstacle_containing(p) {
                return Some(format!("point {} inside obstacle {i}", fmt_pt(p)));
            }
            let (d, id) = world_probe.nearest_static(p)?;
            (d < clearance).then(|| {
                format!(
                    "point {} is {d:.3} m from {}, closer than {clearance} m",
                    fmt_pt(p),
                    id.describe()
                )
            })
        };

        let mut routes = Vec::new();
        for (i, ped) in file.pedestrians.iter().enumerate() {
            if ped.route.is_empty() {
                return Err(bad(
                    format!("pedestrians[{i}].route"),
                    "needs at least 1 point (one: a person standing there)".into(),
                ));
            }
            if let Some(g) = ped.group
                && !(1..=6).contains(&g)
            {
                return Err(bad(
                    format!("pedestrians[{i}].group"),
                    format!("{g} people: allowed 1 to 6"),
                ));
            }
            if let Some(s) = ped.speed_mps
                && !(s.is_finite() && s > 0.1 && s < 3.0)
            {
                return Err(bad(
                    format!("pedestrians[{i}].speed_mps"),
                    format!("{s} outside (0.1, 3.0) m/s"),
                ));
            }
            let mut pts: Vec<DVec2> = Vec::new();
            for (j, p) in ped.route.iter().enumerate() {
                let entry = format!("pedestrians[{i}].route[{j}]");
                finite(&entry, p)?;
                let p = v(*p);
                if let Some(m) = point_problem(p, ROUTE_CLEARANCE_M) {
                    return Err(bad(entry, m));
                }
                if let Some(&prev) = pts.last() {
                    if (p - prev).length() < 0.5 {
                        return Err(bad(entry, "closer than 0.5 m to the previous point".into()));
                    }
                    if let Some(id) = world_probe.first_crossing(&Segment::new(prev, p)) {
                        return Err(bad(
                            entry,
                            format!("the leg from the previous point crosses {}", id.describe()),
                        ));
                    }
                }
                pts.push(p);
            }
            if ped.mode == RouteMode::Loop && pts.len() > 1 {
                let closing = Segment::new(pts[pts.len() - 1], pts[0]);
                if let Some(id) = world_probe.first_crossing(&closing) {
                    return Err(bad(
                        format!("pedestrians[{i}].mode"),
                        format!(
                            "loop: the leg from the last point back to the first crosses {}",
                            id.describe()
                        ),
                    ));
                }
            }
            routes.push(Route {
                points: pts,
                mode: ped.mode,
                speed_mps: ped.speed_mps,
                behaviour: ped.behaviour,
                group_size: ped.group.unwrap_or(1) as usize,
            });
        }

        if file.robot.starts.is_empty() {
            return Err(bad(
                "robot.starts".into(),
                "needs at least one start".into(),
            ));
        }
        if file.robot.goals.is_empty() {
            return Err(bad("robot.goals".into(), "needs at least one goal".into()));
        }
        let mut starts = Vec::new();
        for (i, s) in file.robot.starts.iter().enumerate() {
            let entry = format!("robot.starts[{i}]");
            finite(&entry, s)?;
            let p = DVec2::new(s[0], s[1]);
            if let Some(m) = point_problem(p, 0.0) {
                return Err(bad(entry, m));
            }
            starts.push(Pose2::new(s[0], s[1], s[2]));
        }
        let mut goals = Vec::new();
        for (i, g) in file.robot.goals.iter().enumerate() {
            let entry = format!("robot.goals[{i}]");
            finite(&entry, g)?;
            if let Some(m) = point_problem(v(*g), ROUTE_CLEARANCE_M) {
                return Err(bad(entry, m));
            }
            goals.push(v(*g));
        }
        let d = file.robot.min_start_goal_distance_m;
        if !(d.is_finite() && d >= 0.0) {
            return Err(bad(
                "robot.min_start_goal_distance_m".into(),
                format!("{d} must be finite and >= 0"),
            ));
        }
        for (i, s) in starts.iter().enumerate() {
            if !goals.iter().any(|g| (*g - s.position()).length() >= d) {
                return Err(bad(
                    format!("robot.starts[{i}]"),
                    format!("no goal is at least min_start_goal_distance_m = {d} m away"),
                ));
            }
        }
        Ok(World {
            routes,
            starts,
            goals,
            ..world_probe
        })
    }

    /// Checks that the robot footprint fits at every start pose; errors name the start.
    pub fn check_footprint(&self, footprint: &Footprint, path: &Path) -> Result<(), SceneError> {
        for (i, s) in self.starts.iter().enumerate() {
            if let Some(id) = self.footprint_contact(footprint, s) {
                return Err(SceneError::Invalid {
                    path: path.to_path_buf(),
                    entry: format!("robot.starts[{i}]"),
                    message: format!("the robot footprint overlaps {}", id.describe()),
                });
            }
        }
        Ok(())
    }

    /// Static segments whose bounding boxes overlap the box `[lo, hi]` (a cheap cull before
    /// exact tests).
    pub fn segments_near(&self, lo: DVec2, hi: DVec2) -> impl Iterator<Item = &Segment> {
        self.segments.iter().filter(move |s| {
            let (a, b) = (s.a, s.b);
            a.x.max(b.x) >= lo.x
                && a.x.min(b.x) <= hi.x
                && a.y.max(b.y) >= lo.y
                && a.y.min(b.y) <= hi.y
        })
    }

    /// Whether the straight move from `from` to `to` touches any static segment.
    pub fn crosses_static(&self, from: DVec2, to: DVec2) -> bool {
        let m = Segment::new(from, to);
        self.segments_near(from.min(to), from.max(to))
            .any(|s| s.intersects(&m))
    }

    /// Index of an obstacle whose interior holds `p`.
    pub fn obstacle_containing(&self, p: DVec2) -> Option<usize> {
        self.obstacles.iter().position(|o| point_in_polygon(p, o))
    }

    /// Distance to the nearest static segment and whose it is.
    pub fn nearest_static(&self, p: DVec2) -> Option<(f64, StaticId)> {
        self.segments
            .iter()
            .zip(&self.segment_owner)
            .map(|(s, id)| (s.distance(p), *id))
            .min_by(|a, b| a.0.total_cmp(&b.0))
    }

    /// The first static piece (in file order) that segment `s` touches.
    pub fn first_crossing(&self, s: &Segment) -> Option<StaticId> {
        self.segments
            .iter()
            .zip(&self.segment_owner)
            .find(|(w, _)| w.intersects(s))
            .map(|(_, id)| *id)
    }

    /// Static geometry the footprint at `pose` touches (edges crossing it, or the robot
    /// wholly inside an obstacle).
    pub fn footprint_contact(&self, footprint: &Footprint, pose: &Pose2) -> Option<StaticId> {
        let corners = footprint.corners_at(pose);
        let (lo, hi) = corners
            .iter()
            .fold((corners[0], corners[0]), |(lo, hi), c| {
                (lo.min(*c), hi.max(*c))
            });
        for (s, id) in self.segments.iter().zip(&self.segment_owner) {
            let (smin, smax) = (s.min(), s.max());
            if smax.x < lo.x || smin.x > hi.x || smax.y < lo.y || smin.y > hi.y {
                continue;
            }
            if polygon_touches_segment(&corners, s) {
                return Some(*id);
            }
        }
        self.obstacle_containing(pose.position())
            .map(StaticId::Obstacle)
    }
}

impl StaticId {
    pub fn describe(&self) -> String {
        match self {
            StaticId::Wall(i) => format!("wall {i}"),
            StaticId::Obstacle(i) => format!("obstacle {i}"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = r#"
name: t
bounds: [-10, -10, 10, 10]
walls:
  - points: [[-9, -9], [9, -9], [9, 9], [-9, 9]]
    closed: true
obstacles:
  - box: { center: [0, 0], size: [2, 2] }
  - polygon: [[3, 3], [5, 3], [4, 5]]
pedestrians:
  - route: [[-5, -5], [5, -5]]
  - route: [[-5, 5], [-5, -4], [5, -4]]
  - route: [[-6, -6], [-6, 6], [-7, 6]]
    mode: loop
robot:
  starts: [[-7, 0, 0]]
  goals: [[7, 0]]
"#;

    fn err(text: &str) -> String {
        World::from_yaml(text, Path::new("scenes/x.yaml"))
            .expect_err("must fail")
            .to_string()
    }

    #[test]
    fn good_scene_loads() {
        let w = World::from_yaml(GOOD, Path::new("x.yaml")).expect("loads");
        assert_eq!(w.segments.len(), 4 + 4 + 3);
        assert_eq!(w.obstacles.len(), 2);
        assert_eq!(w.routes.len(), 3);
        assert_eq!(w.obstacle_containing(DVec2::new(0.5, 0.5)), Some(0));
        assert!(polygon_area(&w.obstacles[1]) > 0.0);
        let fp = Footprint {
            front_m: 0.8,
            rear_m: 0.2,
            width_m: 0.6,
        };
        w.check_footprint(&fp, Path::new("x.yaml")).expect("fits");
        assert_eq!(
            w.footprint_contact(&fp, &Pose2::new(-1.5, 0.0, 0.0)),
            Some(StaticId::Obstacle(0))
        );
        assert_eq!(
            w.footprint_contact(&fp, &Pose2::new(8.5, 0.0, 0.0)),
            Some(StaticId::Wall(0))
        );
    }

    #[test]
    fn errors_name_the_entry() {
        let m = err(&GOOD.replace("[-5, -4], [5, -4]", "[0.5, 0.5], [5, -4]"));
        assert!(
            m.starts_with(
                "scenes/x.yaml: pedestrians[1].route[1]: point (0.5, 0.5) inside obstacle 0"
            ),
            "{m}"
        );
        let m = err(&GOOD.replace("[[-5, -5], [5, -5]]", "[[-5, -5], [-5, 5.0], [5, 5]]"));
        assert!(
            m.contains("pedestrians[0].route[2]") && m.contains("crosses obstacle"),
            "{m}"
        );
        let m = err(&GOOD.replace("[[-5, -5], [5, -5]]", "[[-5, -8.9], [5, -5]]"));
        assert!(
            m.contains("pedestrians[0].route[0]") && m.contains("from wall 0"),
            "{m}"
        );
        let m = err(&GOOD.replace("goals: [[7, 0]]", "goals: [[0, 0]]"));
        assert!(
            m.contains("robot.goals[0]") && m.contains("inside obstacle 0"),
            "{m}"
        );
        let m = err(&GOOD.replace("size: [2, 2]", "size: [2, -2]"));
        assert!(m.contains("obstacles[0].box.size"), "{m}");
        let m = err(&GOOD.replace("[[3, 3], [5, 3], [4, 5]]", "[[3, 3], [5, 3]]"));
        assert!(m.contains("obstacles[1]"), "{m}");
        let m = err(&GOOD.replace(
            "[[3, 3], [5, 3], [4, 5]]",
            "[[3, 3], [6, 5], [6, 3], [3, 4]]",
        ));
        assert!(m.contains("obstacles[1]") && m.contains("simple"), "{m}");
        let m = err(&GOOD.replace("route: [[-5, -5], [5, -5]]", "rout: [[-5, -5], [5, -5]]"));
        assert!(m.contains("scenes/x.yaml") && m.contains("rout"), "{m}");
        let m = err(&GOOD.replace("starts: [[-7, 0, 0]]", "starts: [[-7, 0, .nan]]"));
        assert!(
            m.contains("robot.starts[0]") && m.contains("non-finite"),
            "{m}"
        );
        let m = err(&GOOD.replace(
            "goals: [[7, 0]]",
            "goals: [[7, 0]]\n  min_start_goal_distance_m: 20",
        ));
        assert!(
            m.contains("robot.starts[0]") && m.contains("no goal"),
            "{m}"
        );
        let m = err(&GOOD.replace("[-10, -10, 10, 10]", "[-8, -10, 10, 10]"));
        assert!(
            m.contains("walls[0]") && m.contains("outside bounds"),
            "{m}"
        );
    }

    #[test]
    fn footprint_check_names_the_start() {
        let w = World::from_yaml(
            &GOOD.replace("[[-7, 0, 0]]", "[[-7, 0, 0], [-8.8, 3, 0]]"),
            Path::new("s.yaml"),
        )
        .expect("loads");
        let fp = Footprint {
            front_m: 0.8,
            rear_m: 0.2,
            width_m: 0.6,
        };
        let m = w
            .check_footprint(&fp, Path::new("s.yaml"))
            .expect_err("overlaps")
            .to_string();
        assert!(m.contains("robot.starts[1]") && m.contains("wall 0"), "{m}");
    }
}
