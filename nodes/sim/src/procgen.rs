//! Procedurally generated worlds: a seeded distribution of layouts for training the weight
//! policy over many worlds instead of the paper's one junction (a policy trained in a single
//! world learned that world: train/models/README.md).
//!
//! Four families, each with its geometry drawn from the seed: corridor junctions (plus, T, L,
//! straight; 2.6-4 m wide), two rooms joined by a doorway (1.3-2.2 m) with tables, open areas
//! with box obstacles, and open crowds. The output is a [`SceneFile`] checked by
//! [`World::from_spec`], so a generated world is a scene like any other: it can be written as
//! YAML (`SceneFile` is `Serialize`) and loaded by every node. By name: `procgen:SEED` (the
//! family drawn from the seed) or `procgen:FAMILY:SEED` ([`scenes::find`](crate::scenes::find)).
//!
//! The test scenes are not in the distribution: their exact layouts are never generated, and
//! nothing here reads them.

use crate::world::{ObstacleSpec, PedestrianSpec, RobotTaskSpec, SceneFile, WallSpec, World};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::f64::consts::{FRAC_PI_2, PI};
use std::path::Path;
use swan_common::DVec2;

/// A family of generated layouts.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Family {
    /// Corridors meeting at a junction (plus, T, L or straight).
    Corridors,
    /// Two rooms joined by one doorway in the dividing wall, tables in the rooms.
    Rooms,
    /// An open area with box obstacles and people crossing between them.
    Obstacles,
    /// An open area with a dense crowd.
    Crowd,
}

impl Family {
    pub const ALL: [Family; 4] = [
        Family::Corridors,
        Family::Rooms,
        Family::Obstacles,
        Family::Crowd,
    ];

    pub fn as_str(self) -> &'static str {
        match self {
            Family::Corridors => "corridors",
            Family::Rooms => "rooms",
            Family::Obstacles => "obstacles",
            Family::Crowd => "crowd",
        }
    }

    pub fn parse(s: &str) -> Option<Family> {
        Family::ALL.into_iter().find(|f| f.as_str() == s)
    }

    /// The family `procgen:SEED` draws: rooms and obstacle fields, the layouts where fixed
    /// weights fail most, twice as often as the others.
    pub fn of_seed(seed: u64) -> Family {
        match rng_for(seed, 0).random_range(0..6) {
            0 => Family::Corridors,
            1 | 2 => Family::Rooms,
            3 | 4 => Family::Obstacles,
            _ => Family::Crowd,
        }
    }
}

/// What a `procgen:` scene name asks for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ProcgenName {
    /// `None`: drawn from the seed.
    pub family: Option<Family>,
    /// `None`: the episode's seed chooses the world (a distribution, for training).
    pub seed: Option<u64>,
}

pub const PREFIX: &str = "procgen";

/// Parses `procgen`, `procgen:FAMILY`, `procgen:SEED` or `procgen:FAMILY:SEED`; `None` for a
/// name that does not start with `procgen`, an error message for one that does but is wrong.
pub fn parse_name(name: &str) -> Option<Result<ProcgenName, String>> {
    let rest = name.strip_prefix(PREFIX)?;
    if !(rest.is_empty() || rest.starts_with(':')) {
        return None;
    }
    let parts: Vec<&str> = rest.split(':').skip(1).collect();
    let families = Family::ALL.map(Family::as_str).join(", ");
    let bad = |what: &str| {
        Err(format!(
            "scene `{name}`: {what} (procgen, procgen:FAMILY, procgen:SEED or \
             procgen:FAMILY:SEED; families: {families})"
        ))
    };
    let seed = |s: &str| s.parse::<u64>().ok();
    Some(match parts.as_slice() {
        [] => Ok(ProcgenName {
            family: None,
            seed: None,
        }),
        [one] => match (Family::parse(one), seed(one)) {
            (Some(f), _) => Ok(ProcgenName {
                family: Some(f),
                seed: None,
            }),
            (None, Some(s)) => Ok(ProcgenName {
                family: None,
                seed: Some(s),
            }),
            (None, None) => bad(&format!("`{one}` is neither a family nor a seed")),
        },
        [f, s] => match (Family::parse(f), seed(s)) {
            (Some(f), Some(s)) => Ok(ProcgenName {
                family: Some(f),
                seed: Some(s),
            }),
            (None, _) => bad(&format!("unknown family `{f}`")),
            (_, None) => bad(&format!("`{s}` is not a seed (an unsigned integer)")),
        },
        _ => bad("too many parts"),
    })
}

/// The world of `seed` in `family` (`None`: the family drawn from the seed).
pub fn generate(family: Option<Family>, seed: u64) -> World {
    generate_both(family, seed).1
}

/// The scene file of [`generate`], e.g. to write it as YAML.
pub fn generate_spec(family: Option<Family>, seed: u64) -> SceneFile {
    generate_both(family, seed).0
}

/// The first layout of the seed's streams that [`World::from_spec`] accepts, and its world.
fn generate_both(family: Option<Family>, seed: u64) -> (SceneFile, World) {
    let family = family.unwrap_or_else(|| Family::of_seed(seed));
    // Layouts are drawn by rejection; an attempt that cannot place everything starts over
    // with the next stream, so every seed gives a world.
    for attempt in 0.. {
        let mut rng = rng_for(seed, 1 + attempt);
        let spec = match family {
            Family::Corridors => corridors(&mut rng),
            Family::Rooms => rooms(&mut rng),
            Family::Obstacles => obstacles(&mut rng),
            Family::Crowd => crowd(&mut rng),
        };
        if let Some(mut spec) = spec {
            spec.name = format!("{PREFIX}:{}:{seed}", family.as_str());
            if let Ok(world) = World::from_spec(&spec, Path::new(&spec.name)) {
                return (spec, world);
            }
        }
    }
    unreachable!("the attempt loop only ends by returning")
}

fn rng_for(seed: u64, stream: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5357_414e_5052_4f43);
    rng.set_stream(stream);
    rng
}

fn dvec(p: [f64; 2]) -> DVec2 {
    DVec2::new(p[0], p[1])
}

/// The static part of a scene, as a world to test candidate points and legs against.
fn probe(bounds: [f64; 4], walls: &[WallSpec], obstacles: &[ObstacleSpec]) -> Option<World> {
    let spec = SceneFile {
        name: "probe".into(),
        description: String::new(),
        bounds,
        walls: walls.to_vec(),
        obstacles: obstacles.to_vec(),
        pedestrians: Vec::new(),
        robot: RobotTaskSpec {
            starts: Vec::new(),
            goals: Vec::new(),
            min_start_goal_distance_m: 0.0,
        },
    };
    World::static_geometry(&spec, Path::new("probe")).ok()
}

/// Clear of static geometry by `clearance` and inside the bounds.
fn free(world: &World, p: DVec2, clearance: f64) -> bool {
    p.x >= world.bounds_min.x
        && p.y >= world.bounds_min.y
        && p.x <= world.bounds_max.x
        && p.y <= world.bounds_max.y
        && world.obstacle_containing(p).is_none()
        && world.nearest_static(p).is_none_or(|(d, _)| d >= clearance)
}

/// A route whose points are clear (0.45 m: the scene check wants 0.3) and whose legs cross
/// nothing.
fn route_ok(world: &World, pts: &[DVec2]) -> bool {
    pts.iter().all(|&p| free(world, p, 0.45))
        && pts
            .windows(2)
            .all(|w| (w[1] - w[0]).length() >= 0.5 && !world.crosses_static(w[0], w[1]))
}

fn ped(route: &[DVec2]) -> PedestrianSpec {
    PedestrianSpec {
        route: route.iter().map(|p| [p.x, p.y]).collect(),
        mode: Default::default(),
        speed_mps: None,
        behaviour: None,
        group: None,
    }
}

fn rect_wall(x0: f64, y0: f64, x1: f64, y1: f64) -> WallSpec {
    WallSpec {
        points: vec![[x0, y0], [x1, y0], [x1, y1], [x0, y1]],
        closed: true,
    }
}

/// Corridors of one width meeting at the origin; arms east, north, west, south (present or
/// not), the robot starting at one arm's end facing the junction, its goal another arm's end.
fn corridors(rng: &mut ChaCha8Rng) -> Option<SceneFile> {
    let width = rng.random_range(2.6..4.0);
    let h = 0.5 * width;
    // Plus, T (three arms), L (two adjacent), straight (two opposite).
    let present: [bool; 4] = match rng.random_range(0..8) {
        0..=2 => [true; 4],
        3..=4 => {
            let missing = rng.random_range(0..4);
            std::array::from_fn(|d| d != missing)
        }
        5..=6 => {
            let first = rng.random_range(0..4);
            std::array::from_fn(|d| d == first || d == (first + 1) % 4)
        }
        _ => {
            let first = rng.random_range(0..2);
            std::array::from_fn(|d| d % 2 == first)
        }
    };
    let length: [f64; 4] = std::array::from_fn(|_| rng.random_range(8.0..12.0));
    // Counter-clockwise outline: each arm's right wall, end wall and left wall, or the
    // junction square's side where the arm is missing.
    let mut outline: Vec<DVec2> = Vec::new();
    for d in 0..4 {
        let (u, n) = (along(d), across(d));
        let local: &[(f64, f64)] = if present[d] {
            &[(h, -h), (length[d], -h), (length[d], h), (h, h)]
        } else {
            &[(h, -h), (h, h)]
        };
        for &(x, y) in local {
            let p = u * x + n * y;
            if outline.last().is_none_or(|q| (*q - p).length() > 1e-9) {
                outline.push(p);
            }
        }
    }
    if (outline[0] - outline[outline.len() - 1]).length() < 1e-9 {
        outline.pop();
    }
    // Drop collinear corners (a missing arm's side continues its neighbours' walls).
    let n = outline.len();
    let outline: Vec<DVec2> = (0..n)
        .filter(|&i| {
            let (a, b, c) = (outline[(i + n - 1) % n], outline[i], outline[(i + 1) % n]);
            (b - a).perp_dot(c - b).abs() > 1e-9
        })
        .map(|i| outline[i])
        .collect();
    let reach = length.iter().cloned().fold(0.0, f64::max) + 0.5;
    let bounds = [-reach, -reach, reach, reach];
    let walls = vec![WallSpec {
        points: outline.iter().map(|p| [p.x, p.y]).collect(),
        closed: true,
    }];
    let world = probe(bounds, &walls, &[])?;
    let arms: Vec<usize> = (0..4).filter(|&d| present[d]).collect();
    let lane = |rng: &mut ChaCha8Rng| rng.random_range(-(h - 0.5)..(h - 0.5));
    let mut pedestrians = Vec::new();
    let count = rng.random_range(8..=18);
    while pedestrians.len() < count {
        let a = arms[rng.random_range(0..arms.len())];
        let b = arms[rng.random_range(0..arms.len())];
        if a == b {
            continue;
        }
        let (oa, ob) = (lane(rng), lane(rng));
        let end = |d: usize, o: f64| along(d) * (length[d] - 0.8) + across(d) * o;
        let route = if (a + 2) % 4 == b {
            vec![end(a, oa), end(b, -oa)]
        } else {
            vec![end(a, oa), across(a) * oa + across(b) * ob, end(b, ob)]
        };
        if route_ok(&world, &route) {
            pedestrians.push(ped(&route));
        }
    }
    let ends: Vec<[f64; 3]> = arms
        .iter()
        .map(|&d| {
            let p = along(d) * (length[d] - 1.5);
            let a = d as f64 * FRAC_PI_2 + PI;
            [p.x, p.y, a.sin().atan2(a.cos())]
        })
        .collect();
    Some(SceneFile {
        name: String::new(),
        description: format!(
            "{} corridors {width:.1} m wide at a junction, {count} pedestrians",
            arms.len()
        ),
        bounds,
        walls,
        obstacles: Vec::new(),
        pedestrians,
        robot: RobotTaskSpec {
            goals: ends.iter().map(|e| [e[0], e[1]]).collect(),
            starts: ends,
            min_start_goal_distance_m: 5.0,
        },
    })
}

/// Unit vector along arm `d` (east, north, west, south) away from the junction.
fn along(d: usize) -> DVec2 {
    let a = d as f64 * FRAC_PI_2;
    DVec2::new(a.cos(), a.sin())
}

/// Unit vector across arm `d`, to its left looking out of the junction.
fn across(d: usize) -> DVec2 {
    along((d + 1) % 4)
}

/// A scene with one start and one goal (the name is set by [`generate_spec`]).
fn one_task(
    description: String,
    bounds: [f64; 4],
    walls: Vec<WallSpec>,
    obstacles: Vec<ObstacleSpec>,
    pedestrians: Vec<PedestrianSpec>,
    (start, yaw, goal): (DVec2, f64, DVec2),
) -> SceneFile {
    SceneFile {
        name: String::new(),
        description,
        bounds,
        walls,
        obstacles,
        pedestrians,
        robot: RobotTaskSpec {
            starts: vec![[start.x, start.y, yaw]],
            goals: vec![[goal.x, goal.y]],
            min_start_goal_distance_m: 0.0,
        },
    }
}

/// A uniformly drawn point of `[x0, x1] x [y0, y1]` clear of everything by `clearance`.
fn free_point(
    rng: &mut ChaCha8Rng,
    world: &World,
    [x0, y0, x1, y1]: [f64; 4],
    clearance: f64,
) -> Option<DVec2> {
    (0..50)
        .map(|_| DVec2::new(rng.random_range(x0..x1), rng.random_range(y0..y1)))
        .find(|&p| free(world, p, clearance))
}

/// Two rooms side by side, a dividing wall with one doorway, tables; the robot crosses from
/// one room to the other through the door.
fn rooms(rng: &mut ChaCha8Rng) -> Option<SceneFile> {
    let (w, ht) = (rng.random_range(16.0..21.0), rng.random_range(8.0..12.0));
    let (x0, x1, y0, y1) = (-0.5 * w, 0.5 * w, -0.5 * ht, 0.5 * ht);
    let xw = rng.random_range(-1.5..1.5);
    let door = rng.random_range(1.3..2.2);
    let yd = rng.random_range(y0 + 0.5 * door + 1.0..y1 - 0.5 * door - 1.0);
    let (lo, hi) = (yd - 0.5 * door, yd + 0.5 * door);
    let walls = vec![rect_wall(x0, y0, x1, y1)];
    let mut obstacles = vec![
        ObstacleSpec::rectangle([xw, 0.5 * (y0 + lo)], [0.3, lo - y0], 0.0),
        ObstacleSpec::rectangle([xw, 0.5 * (hi + y1)], [0.3, y1 - hi], 0.0),
    ];
    let west_first = rng.random_bool(0.5);
    let side = |west: bool| if west { -1.0 } else { 1.0 };
    let ys = rng.random_range(y0 + 1.5..y1 - 1.5);
    let yg = rng.random_range(y0 + 1.5..y1 - 1.5);
    let start = DVec2::new(side(west_first) * (0.5 * w - 1.25), ys);
    let goal = DVec2::new(side(!west_first) * (0.5 * w - 1.25), yg);
    let start_yaw = if west_first { 0.0 } else { PI };
    // Tables, kept 1.3 m from walls, the doorway and the robot's start and goal, so every
    // room stays passable around them.
    let tables = rng.random_range(0..=3);
    for _ in 0..tables {
        for _ in 0..30 {
            let size: [f64; 2] = [rng.random_range(0.6..1.8), rng.random_range(0.6..1.0)];
            let yaw = if rng.random_bool(0.5) { 0.0 } else { FRAC_PI_2 };
            let c = DVec2::new(rng.random_range(x0..x1), rng.random_range(y0..y1));
            let r = 0.5 * (size[0] * size[0] + size[1] * size[1]).sqrt();
            let clear = r + 1.3;
            let near_walls = c.x - x0 < clear
                || x1 - c.x < clear
                || c.y - y0 < clear
                || y1 - c.y < clear
                || (c.x - xw).abs() < clear + 0.15;
            let near_task = [start, goal, DVec2::new(xw, yd)]
                .iter()
                .any(|q| (*q - c).length() < clear + 0.5);
            let near_table = obstacles[2..].iter().any(|o| {
                o.box_
                    .as_ref()
                    .is_some_and(|b| (dvec(b.center) - c).length() < r + 0.5 * b.size[0] + 1.5)
            });
            if !(near_walls || near_task || near_table) {
                obstacles.push(ObstacleSpec::rectangle([c.x, c.y], size, yaw));
                break;
            }
        }
    }
    let bounds = [x0 - 0.5, y0 - 0.5, x1 + 0.5, y1 + 0.5];
    let world = probe(bounds, &walls, &obstacles)?;
    let west = [x0 + 0.6, y0 + 0.6, xw - 0.9, y1 - 0.6];
    let east = [xw + 0.9, y0 + 0.6, x1 - 0.6, y1 - 0.6];
    let count = rng.random_range(4..=10);
    let mut pedestrians = Vec::new();
    let mut tries = 0;
    while pedestrians.len() < count && tries < 400 {
        tries += 1;
        let route = if rng.random_bool(0.5) {
            // Through the door, either way.
            let o = rng.random_range(-(0.5 * door - 0.4)..(0.5 * door - 0.4));
            let (a, b) = if rng.random_bool(0.5) {
                (west, east)
            } else {
                (east, west)
            };
            let sa = if a == west { -1.0 } else { 1.0 };
            let pa = free_point(rng, &world, a, 0.5)?;
            let pb = free_point(rng, &world, b, 0.5)?;
            vec![
                pa,
                DVec2::new(xw + sa, yd + o),
                DVec2::new(xw - sa, yd + o),
                pb,
            ]
        } else {
            let r = if rng.random_bool(0.5) { west } else { east };
            vec![
                free_point(rng, &world, r, 0.5)?,
                free_point(rng, &world, r, 0.5)?,
            ]
        };
        if route_ok(&world, &route) {
            pedestrians.push(ped(&route));
        }
    }
    let description = format!(
        "two rooms, a {door:.1} m doorway, {tables} tables, {} pedestrians",
        pedestrians.len()
    );
    Some(one_task(
        description,
        bounds,
        walls,
        obstacles,
        pedestrians,
        (start, start_yaw, goal),
    ))
}

/// Random people routes across an open area: from one side of the robot's line to the
/// other (`crossing`), or along it either way.
fn open_routes(
    rng: &mut ChaCha8Rng,
    world: &World,
    area: [f64; 4],
    count: usize,
) -> Vec<PedestrianSpec> {
    let [x0, y0, x1, y1] = area;
    let ym = 0.5 * (y0 + y1);
    let mut out = Vec::new();
    let mut tries = 0;
    while out.len() < count && tries < 50 * count {
        tries += 1;
        let (a, b) = if rng.random_bool(0.6) {
            (
                free_point(rng, world, [x0, y0, x1, ym - 1.0], 0.5),
                free_point(rng, world, [x0, ym + 1.0, x1, y1], 0.5),
            )
        } else {
            let xm = 0.5 * (x0 + x1);
            (
                free_point(rng, world, [x0, y0, xm - 2.0, y1], 0.5),
                free_point(rng, world, [xm + 2.0, y0, x1, y1], 0.5),
            )
        };
        let (Some(a), Some(b)) = (a, b) else { continue };
        let route = if rng.random_bool(0.5) {
            vec![a, b]
        } else {
            vec![b, a]
        };
        if route_ok(world, &route) {
            out.push(ped(&route));
        }
    }
    out
}

/// The robot's task across an open area of half-extents `hw`, `hh`: from one end to the other.
fn across_task(rng: &mut ChaCha8Rng, hw: f64, hh: f64) -> (DVec2, f64, DVec2) {
    let ys = rng.random_range(-0.5 * hh..0.5 * hh);
    let yg = rng.random_range(-0.5 * hh..0.5 * hh);
    if rng.random_bool(0.5) {
        (DVec2::new(-hw + 1.5, ys), 0.0, DVec2::new(hw - 1.5, yg))
    } else {
        (DVec2::new(hw - 1.5, ys), PI, DVec2::new(-hw + 1.5, yg))
    }
}

/// An open area (walled or not) with box obstacles at least 1.4 m apart.
fn obstacles(rng: &mut ChaCha8Rng) -> Option<SceneFile> {
    let (hw, hh) = (rng.random_range(9.0..12.0), rng.random_range(7.0..9.0));
    let walled = rng.random_bool(0.5);
    let (start, yaw, goal) = across_task(rng, hw, hh);
    let count = rng.random_range(4..=12);
    let mut placed: Vec<(DVec2, f64)> = Vec::new();
    let mut obstacles = Vec::new();
    for _ in 0..count * 30 {
        if placed.len() == count {
            break;
        }
        let size: [f64; 2] = [rng.random_range(0.6..1.5), rng.random_range(0.6..1.5)];
        let r = 0.5 * (size[0] * size[0] + size[1] * size[1]).sqrt();
        let c = DVec2::new(
            rng.random_range(-hw + 3.0..hw - 3.0),
            rng.random_range(-hh + 1.0..hh - 1.0),
        );
        let clear_of_task = [start, goal].iter().all(|q| (*q - c).length() > r + 2.0);
        let apart = placed
            .iter()
            .all(|(q, rq)| (*q - c).length() > r + rq + 1.4);
        if clear_of_task && apart {
            placed.push((c, r));
            obstacles.push(ObstacleSpec::rectangle(
                [c.x, c.y],
                size,
                rng.random_range(0.0..PI),
            ));
        }
    }
    open_area(rng, hw, hh, walled, obstacles, 8..=20, (start, yaw, goal))
}

/// An open area (walled or not) with a dense crowd and no obstacles.
fn crowd(rng: &mut ChaCha8Rng) -> Option<SceneFile> {
    let (hw, hh) = (rng.random_range(8.0..11.0), rng.random_range(5.0..8.0));
    let walled = rng.random_bool(0.5);
    let task = across_task(rng, hw, hh);
    open_area(rng, hw, hh, walled, Vec::new(), 15..=32, task)
}

/// The rest of an open area of half-extents `hw`, `hh` around its `obstacles`: the walls if
/// `walled`, and a number of people drawn from `people` on [`open_routes`].
fn open_area(
    rng: &mut ChaCha8Rng,
    hw: f64,
    hh: f64,
    walled: bool,
    obstacles: Vec<ObstacleSpec>,
    people: std::ops::RangeInclusive<usize>,
    task: (DVec2, f64, DVec2),
) -> Option<SceneFile> {
    let walls = if walled {
        vec![rect_wall(-hw, -hh, hw, hh)]
    } else {
        Vec::new()
    };
    let bounds = [-hw - 0.5, -hh - 0.5, hw + 0.5, hh + 0.5];
    let world = probe(bounds, &walls, &obstacles)?;
    let people = rng.random_range(people);
    let pedestrians = open_routes(
        rng,
        &world,
        [-hw + 0.8, -hh + 0.8, hw - 0.8, hh - 0.8],
        people,
    );
    let description = if obstacles.is_empty() {
        format!("open area, {} pedestrians", pedestrians.len())
    } else {
        format!(
            "open area, {} obstacles, {} pedestrians",
            obstacles.len(),
            pedestrians.len()
        )
    };
    Some(one_task(
        description,
        bounds,
        walls,
        obstacles,
        pedestrians,
        task,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::{Sim, SimParams};
    use std::collections::VecDeque;

    /// Whether a disc of `radius` can move from `a` to `b` on a 0.2 m grid.
    fn reachable(world: &World, a: DVec2, b: DVec2, radius: f64) -> bool {
        let cell = 0.2;
        let (lo, hi) = (world.bounds_min, world.bounds_max);
        let (nx, ny) = (
            ((hi.x - lo.x) / cell) as usize + 1,
            ((hi.y - lo.y) / cell) as usize + 1,
        );
        let at = |i: usize, j: usize| lo + DVec2::new(i as f64, j as f64) * cell;
        let index = |p: DVec2| {
            (
                ((p.x - lo.x) / cell).round() as usize,
                ((p.y - lo.y) / cell).round() as usize,
            )
        };
        let ok = |i: usize, j: usize| free(world, at(i, j), radius);
        let (start, goal) = (index(a), index(b));
        let mut seen = vec![false; nx * ny];
        let mut queue = VecDeque::from([start]);
        seen[start.1 * nx + start.0] = true;
        while let Some((i, j)) = queue.pop_front() {
            if (i as i64 - goal.0 as i64).abs() <= 1 && (j as i64 - goal.1 as i64).abs() <= 1 {
                return true;
            }
            for (di, dj) in [(1i64, 0i64), (-1, 0), (0, 1), (0, -1)] {
                let (ni, nj) = (i as i64 + di, j as i64 + dj);
                if ni < 0 || nj < 0 || ni >= nx as i64 || nj >= ny as i64 {
                    continue;
                }
                let (ni, nj) = (ni as usize, nj as usize);
                if !seen[nj * nx + ni] && ok(ni, nj) {
                    seen[nj * nx + ni] = true;
                    queue.push_back((ni, nj));
                }
            }
        }
        false
    }

    #[test]
    fn every_family_gives_valid_worlds_the_robot_can_cross() {
        for family in Family::ALL {
            for seed in 0..25 {
                let world = generate(Some(family), seed);
                let sim = Sim::new(SimParams::default(), world.clone());
                assert!(sim.is_ok(), "{}: {:?}", world.name, sim.err());
                assert!(!world.routes.is_empty(), "{}: nobody walks", world.name);
                for s in &world.starts {
                    for g in &world.goals {
                        let d = (*g - s.position()).length();
                        if d < world.min_start_goal_distance_m {
                            continue;
                        }
                        assert!(d > 9.0, "{}: a task of only {d:.1} m", world.name);
                        // The body is 0.7 m wide: a disc of 0.4 m must get through.
                        assert!(
                            reachable(&world, s.position(), *g, 0.4),
                            "{}: goal {g:?} unreachable from {s:?}",
                            world.name
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn a_seed_always_gives_the_same_world_and_seeds_differ() {
        for family in [None, Some(Family::Rooms), Some(Family::Obstacles)] {
            let a = generate_spec(family, 11);
            assert_eq!(a, generate_spec(family, 11));
            assert_ne!(a, generate_spec(family, 12));
        }
    }

    #[test]
    fn seeds_draw_every_family() {
        let mut counts = std::collections::HashMap::new();
        for seed in 0..600 {
            *counts.entry(Family::of_seed(seed)).or_insert(0) += 1;
        }
        for f in Family::ALL {
            assert!(counts.get(&f).copied().unwrap_or(0) > 50, "{counts:?}");
        }
        assert!(
            counts[&Family::Rooms] > counts[&Family::Crowd],
            "{counts:?}"
        );
    }

    #[test]
    fn names_parse_and_bad_names_say_what_is_wrong() {
        assert_eq!(parse_name("training"), None);
        assert_eq!(parse_name("procgenx"), None);
        let ok = |name: &str| parse_name(name).expect("procgen name").expect("valid");
        assert_eq!(
            ok("procgen"),
            ProcgenName {
                family: None,
                seed: None
            }
        );
        assert_eq!(ok("procgen:rooms").family, Some(Family::Rooms));
        assert_eq!(ok("procgen:7").seed, Some(7));
        assert_eq!(
            ok("procgen:crowd:9"),
            ProcgenName {
                family: Some(Family::Crowd),
                seed: Some(9)
            }
        );
        for (bad, says) in [
            ("procgen:castle", "`castle`"),
            ("procgen:castle:3", "unknown family `castle`"),
            ("procgen:rooms:-1", "`-1` is not a seed"),
            ("procgen:rooms:1:2", "too many parts"),
        ] {
            let e = parse_name(bad).expect("procgen name").expect_err(bad);
            assert!(e.contains(says) && e.contains("families: corridors"), "{e}");
        }
    }

    #[test]
    fn generated_worlds_round_trip_through_yaml() {
        let spec = generate_spec(Some(Family::Corridors), 3);
        let text = serde_yaml_ng::to_string(&spec).expect("yaml");
        let world = World::from_yaml(&text, Path::new("x.yaml")).expect("loads");
        assert_eq!(world, generate(Some(Family::Corridors), 3));
    }
}
