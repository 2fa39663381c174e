//! Shared by the training and evaluation programs: scenes for the simulator (`swan-sim`) and
//! a small loop that steps its crowd, drives a robot along a line and takes labelled scans
//! from its lidars.

#![allow(dead_code)]

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::{HashMap, VecDeque};
use std::f64::consts::PI;
use std::path::Path;
use swan_common::{DVec2, Footprint, Pose2, Time};
use swan_leg_tracker::metrics::{Frame, Hypothesis, MotAccumulator, TruthPerson};
use swan_leg_tracker::training::add_mixed_pixels;
use swan_leg_tracker::{LegTrackerParams, State, update};
use swan_sim::crowd::{self, CrowdParams, CrowdState, RobotObstacle};
use swan_sim::geom::Segment;
use swan_sim::lidar::{BeamLabel as SimLabel, LabelledScan, Lidar, LidarParams};
use swan_sim::world::{
    BoxSpec, ObstacleSpec, PedestrianSpec, RobotTaskSpec, RouteMode, SceneFile, WallSpec, World,
};

/// Maps the simulator's beam labels onto the tracker's.
pub fn tracker_labels(labels: &[SimLabel]) -> Vec<swan_leg_tracker::training::BeamLabel> {
    use swan_leg_tracker::training::BeamLabel as L;
    labels
        .iter()
        .map(|l| match l {
            SimLabel::NoReturn => L::Unknown,
            SimLabel::Static(_) => L::Static,
            SimLabel::Leg { person_id, .. } => L::Person(*person_id),
        })
        .collect()
}

fn wall(points: &[[f64; 2]]) -> WallSpec {
    WallSpec {
        points: points.to_vec(),
        closed: false,
    }
}

/// The paper's training world as this program builds it when no scene file is given: two
/// 3 m wide, 20 m long corridors crossing at a junction at the origin, 17 people walking
/// back and forth between corridor ends (ends shared in turn), robot at the ends.
pub fn junction_scene() -> SceneFile {
    let (h, l) = (1.5, 10.0);
    let walls = vec![
        wall(&[[-l, h], [-h, h], [-h, l]]),
        wall(&[[h, l], [h, h], [l, h]]),
        wall(&[[l, -h], [h, -h], [h, -l]]),
        wall(&[[-h, -l], [-h, -h], [-l, -h]]),
    ];
    let ends = [[-9.0, 0.0], [9.0, 0.0], [0.0, -9.0], [0.0, 9.0]];
    let mut pedestrians = Vec::new();
    for i in 0..17usize {
        let a = ends[i % 4];
        let b = ends[(i / 4 + 1 + i % 4) % 4];
        let b = if a == b { ends[(i + 2) % 4] } else { b };
        let off = 0.6 * ((i % 3) as f64 - 1.0);
        let a = [
            a[0] + if a[0] == 0.0 { off } else { 0.0 },
            a[1] + if a[1] == 0.0 { off } else { 0.0 },
        ];
        let b = [
            b[0] + if b[0] == 0.0 { -off } else { 0.0 },
            b[1] + if b[1] == 0.0 { -off } else { 0.0 },
        ];
        pedestrians.push(PedestrianSpec {
            route: vec![a, [0.0 + off * 0.5, 0.0 - off * 0.5], b],
            mode: RouteMode::BackAndForth,
            speed_mps: None,
            behaviour: None,
            group: None,
        });
    }
    SceneFile {
        name: "junction (leg tracker stand-in for the training world)".into(),
        description: String::new(),
        bounds: [-l - 1.0, -l - 1.0, l + 1.0, l + 1.0],
        walls,
        obstacles: vec![],
        pedestrians,
        robot: RobotTaskSpec {
            starts: vec![
                [-8.5, 0.0, 0.0],
                [8.5, 0.0, PI],
                [0.0, -8.5, PI / 2.0],
                [0.0, 8.5, -PI / 2.0],
            ],
            goals: ends.to_vec(),
            min_start_goal_distance_m: 5.0,
        },
    }
}

/// Scene 2 as this program builds it when no scene file is given: an open 20 m x 20 m area,
/// no obstacles, 31 people crossing it on straight routes in all directions.
pub fn open31_scene() -> SceneFile {
    let mut rng = ChaCha8Rng::seed_from_u64(31);
    let mut pedestrians = Vec::new();
    for _ in 0..31 {
        let a = rng.random_range(-PI..PI);
        let r = 9.0;
        let p = [r * a.cos(), r * a.sin()];
        let b = a + PI + rng.random_range(-0.8..0.8);
        let q = [r * b.cos(), r * b.sin()];
        pedestrians.push(PedestrianSpec {
            route: vec![p, q],
            mode: RouteMode::BackAndForth,
            speed_mps: None,
            behaviour: None,
            group: None,
        });
    }
    SceneFile {
        name: "open31 (leg tracker stand-in for test scene 2)".into(),
        description: String::new(),
        bounds: [-11.0, -11.0, 11.0, 11.0],
        walls: vec![],
        obstacles: vec![],
        pedestrians,
        robot: RobotTaskSpec {
            starts: vec![[-9.0, 0.5, 0.0]],
            goals: vec![[9.0, 0.5]],
            min_start_goal_distance_m: 0.0,
        },
    }
}

fn boxed(c: DVec2, size: [f64; 2], yaw_rad: f64) -> ObstacleSpec {
    ObstacleSpec {
        box_: Some(BoxSpec {
            center: [c.x, c.y],
            size,
            yaw_rad,
        }),
        polygon: None,
    }
}

/// A random scene for training: a corridor or hall of random width with boxes, and people
/// on random routes, some pausing long at their ends (people standing still).
pub fn random_scene(rng: &mut ChaCha8Rng) -> SceneFile {
    let half = rng.random_range(1.5..6.0);
    let l = 12.0;
    let mut walls = Vec::new();
    if rng.random_bool(0.8) {
        walls.push(wall(&[[-l, half], [l, half]]));
        walls.push(wall(&[[-l, -half], [l, -half]]));
    }
    let mut obstacles = Vec::new();
    let mut boxes: Vec<(DVec2, f64)> = Vec::new();
    // Boxes (corners), small square posts (table legs, bollards) and round pillars: the
    // clutter that leg detectors confuse with legs.
    for _ in 0..rng.random_range(0..9) {
        let c = DVec2::new(
            rng.random_range(-8.0..8.0),
            rng.random_range(-half + 0.5..half - 0.5),
        );
        if c.length() < 2.5 || boxes.iter().any(|(b, s)| b.distance(c) < s + 1.5) {
            continue;
        }
        let (s, spec) = match rng.random_range(0..3) {
            0 => {
                let s = rng.random_range(0.3..1.2);
                let size = [s, rng.random_range(0.3..1.2)];
                (s, boxed(c, size, rng.random_range(0.0..PI)))
            }
            1 => {
                let s = rng.random_range(0.05..0.25);
                (s, boxed(c, [s, s], rng.random_range(0.0..PI)))
            }
            _ => {
                let r = rng.random_range(0.25..0.5);
                let poly = (0..12)
                    .map(|k| {
                        let a = k as f64 * PI / 6.0;
                        [c.x + r * a.cos(), c.y + r * a.sin()]
                    })
                    .collect();
                let spec = ObstacleSpec {
                    box_: None,
                    polygon: Some(poly),
                };
                (2.0 * r, spec)
            }
        };
        boxes.push((c, s));
        obstacles.push(spec);
    }
    let free = |p: DVec2| boxes.iter().all(|(c, s)| p.distance(*c) > s + 1.0);
    let mut pedestrians = Vec::new();
    for _ in 0..rng.random_range(3..20) {
        let mut pick = || loop {
            let p = DVec2::new(
                rng.random_range(-10.0..10.0),
                rng.random_range(-half + 0.6..half - 0.6),
            );
            if free(p) {
                return [p.x, p.y];
            }
        };
        let (a, b) = (pick(), pick());
        // Routes crossing a box are rejected by the scene check; keep the straight ones clear.
        let seg_ok = boxes.iter().all(|(c, s)| {
            let (pa, pb) = (DVec2::from(a), DVec2::from(b));
            let d = pb - pa;
            let u = ((*c - pa).dot(d) / d.length_squared().max(1e-9)).clamp(0.0, 1.0);
            (pa + d * u).distance(*c) > s + 0.9
        });
        if !seg_ok || DVec2::from(a).distance(DVec2::from(b)) < 2.0 {
            continue;
        }
        pedestrians.push(PedestrianSpec {
            route: vec![a, b],
            mode: RouteMode::BackAndForth,
            speed_mps: None,
            behaviour: None,
            group: None,
        });
    }
    SceneFile {
        name: "random training scene".into(),
        description: String::new(),
        bounds: [-l - 1.0, -half - 1.0, l + 1.0, half + 1.0],
        walls,
        obstacles,
        pedestrians,
        robot: RobotTaskSpec {
            starts: vec![[-9.0, 0.0, 0.0]],
            goals: vec![[9.0, 0.0]],
            min_start_goal_distance_m: 0.0,
        },
    }
}

/// Loads a scene file, or builds the named stand-in.
pub fn load_scene(name: &str) -> anyhow::Result<World> {
    let spec = match name {
        "junction" => junction_scene(),
        "open31" => open31_scene(),
        path => return Ok(World::load(Path::new(path))?),
    };
    Ok(World::from_spec(&spec, Path::new(name))?)
}

/// The simulated robot's footprint (the default of the simulator's robot model).
pub fn footprint() -> Footprint {
    swan_sim::robot::RobotParams::default().footprint
}

/// A path from `a` to `b` clear of static geometry: straight if possible, else through one
/// via point (the midpoint, the scene's centre or a pedestrian route point, which the scene
/// check keeps clear), else straight anyway.
fn robot_path(world: &World, a: DVec2, b: DVec2) -> Vec<DVec2> {
    let clear = |p: DVec2, q: DVec2| world.first_crossing(&Segment::new(p, q)).is_none();
    if clear(a, b) {
        return vec![a, b];
    }
    let centre = 0.5 * (world.bounds_min + world.bounds_max);
    let mut via = vec![0.5 * (a + b), centre];
    via.extend(world.routes.iter().flat_map(|r| r.points.iter().copied()));
    via.sort_by(|p, q| {
        let (dp, dq) = (p.distance(a) + p.distance(b), q.distance(a) + q.distance(b));
        dp.total_cmp(&dq)
    });
    match via.into_iter().find(|&v| clear(a, v) && clear(v, b)) {
        Some(v) => vec![a, v, b],
        None => vec![a, b],
    }
}

/// A running simulation: crowd, lidars, and a robot shuttling between a start and a goal.
pub struct SimRun {
    pub world: World,
    pub crowd_params: CrowdParams,
    pub crowd: CrowdState,
    pub lidars: Vec<Lidar>,
    pub robot: Pose2,
    pub speed_mps: f64,
    /// Way points from the start to the goal; the robot drives them forth and back.
    path: Vec<DVec2>,
    next_point: usize,
    forward: bool,
    footprint: Footprint,
    pub rng: ChaCha8Rng,
    pub t_s: f64,
    /// Physics tick, seconds.
    pub dt_s: f64,
    /// Offset of each lidar's scan phase, seconds (the lidars are not synchronised).
    pub phase_s: Vec<f64>,
    next_scan_s: Vec<f64>,
}

impl SimRun {
    pub fn new(
        world: World,
        crowd_params: CrowdParams,
        lidars: Vec<LidarParams>,
        speed_mps: f64,
        seed: u64,
    ) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let start_pose = world.starts[rng.random_range(0..world.starts.len())];
        let far: Vec<DVec2> = world
            .goals
            .iter()
            .copied()
            .filter(|g| {
                g.distance(start_pose.position()) >= world.min_start_goal_distance_m.max(1.0)
            })
            .collect();
        let goal = if far.is_empty() {
            start_pose.position() + start_pose.heading() * 5.0
        } else {
            far[rng.random_range(0..far.len())]
        };
        let path = robot_path(&world, start_pose.position(), goal);
        let d = path[1] - path[0];
        let robot = Pose2::new(start_pose.x_m, start_pose.y_m, d.y.atan2(d.x));
        let crowd = CrowdState::spawn(&crowd_params, &world, seed, &[robot.position()]);
        let n = lidars.len();
        let phase_s: Vec<f64> = (0..n).map(|i| 0.037 * i as f64).collect();
        Self {
            world,
            crowd_params,
            crowd,
            lidars: lidars.into_iter().map(Lidar::new).collect(),
            robot,
            speed_mps,
            path,
            next_point: 1,
            forward: true,
            footprint: footprint(),
            rng,
            t_s: 0.0,
            dt_s: 0.02,
            next_scan_s: phase_s.clone(),
            phase_s,
        }
    }

    /// Advances one physics tick; returns the scans taken during it.
    pub fn step(&mut self) -> Vec<LabelledScan> {
        let dt = self.dt_s;
        crowd::update(
            &self.crowd_params,
            &self.world,
            &mut self.crowd,
            Some(RobotObstacle {
                footprint: &self.footprint,
                pose: self.robot,
            }),
            dt,
        );
        // Drive the path to the goal, then back: odometry is exact here, so tracking errors
        // are the tracker's own.
        let to_goal = self.path[self.next_point] - self.robot.position();
        if to_goal.length() < 0.3 {
            let last = self.path.len() - 1;
            if self.forward && self.next_point == last {
                self.forward = false;
            } else if !self.forward && self.next_point == 0 {
                self.forward = true;
            }
            self.next_point = if self.forward {
                self.next_point + 1
            } else {
                self.next_point - 1
            };
        } else {
            let dir = to_goal / to_goal.length();
            let p = self.robot.position() + dir * self.speed_mps * dt;
            self.robot = Pose2::new(p.x, p.y, dir.y.atan2(dir.x));
        }
        self.t_s += dt;
        let mut out = Vec::new();
        for (i, l) in self.lidars.iter().enumerate() {
            if self.t_s + 1e-9 >= self.next_scan_s[i] {
                self.next_scan_s[i] += 1.0 / l.params.rate_hz;
                let stamp = Time::from_secs_f64(self.t_s);
                out.push(l.scan(
                    &self.world,
                    &self.crowd.people,
                    &self.robot,
                    &mut self.rng,
                    stamp,
                ));
            }
        }
        out
    }
}

/// The lidars of an evaluation run, and edge effects added to their scans.
pub struct SensorSetup {
    pub lidars: Vec<LidarParams>,
    /// Probability of a mixed pixel at each depth edge (`training::add_mixed_pixels`).
    pub mixed_pixel_probability: f64,
}

impl Default for SensorSetup {
    /// The simulator's two default lidars, no mixed pixels.
    fn default() -> Self {
        Self {
            lidars: vec![LidarParams::default_front(), LidarParams::default_rear()],
            mixed_pixel_probability: 0.0,
        }
    }
}

/// Accumulated scores of evaluation runs.
pub struct Scores {
    /// Against the simulator's instantaneous velocities.
    pub acc: MotAccumulator,
    /// The same matches, velocities against each person's displacement over 0.5 s.
    pub acc_smooth: MotAccumulator,
    pub update_us: u128,
    pub updates: u64,
    /// Runs scored so far; keeps identities of different runs apart.
    pub runs: u64,
    /// Where the next run starts on the scoring clock, seconds.
    pub time_offset_s: f64,
}

impl Default for Scores {
    fn default() -> Self {
        Self {
            acc: MotAccumulator::standard(),
            acc_smooth: MotAccumulator::standard(),
            update_us: 0,
            updates: 0,
            runs: 0,
            time_offset_s: 0.0,
        }
    }
}

/// One evaluation run: the robot drives at 0.8 m/s through `world` with `sensors`; every scan goes to the tracker as it arrives, and at every front scan after the
/// first 2 s the confirmed people are scored. A person hit by fewer than 3 beams in the
/// latest scans of both lidars is not visible (neither a miss nor, if tracked, a false
/// positive). Runs scored into the same `scores` follow each other on its clock.
pub fn evaluate_run(
    params: &LegTrackerParams,
    sensors: &SensorSetup,
    world: World,
    seed: u64,
    seconds: f64,
    scores: &mut Scores,
) -> anyhow::Result<()> {
    let ids = 1_000_000 * scores.runs;
    let time_offset_s = scores.time_offset_s;
    let lidars = sensors.lidars.clone();
    let mut edge_rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5eed);
    let front = lidars
        .first()
        .map(|l| l.frame_id.clone())
        .unwrap_or_default();
    let mounts: Vec<_> = lidars
        .iter()
        .map(|l| (l.frame_id.clone(), l.mount_pose()))
        .collect();
    let mut run = SimRun::new(world, CrowdParams::default(), lidars, 0.8, seed);
    let mut state = State::new(params)?;
    for (f, m) in &mounts {
        state.set_lidar_mount(f, *m);
    }
    let mut hits: HashMap<String, HashMap<u64, usize>> = HashMap::new();
    let mut history: HashMap<u64, VecDeque<(f64, DVec2)>> = HashMap::new();
    while run.t_s < seconds {
        let scans = run.step();
        let t = Time::from_secs_f64(run.t_s);
        state.push_odometry(params, t, run.robot);
        for mut ls in scans {
            if sensors.mixed_pixel_probability > 0.0 {
                let mut labels = tracker_labels(&ls.labels);
                add_mixed_pixels(
                    &mut ls.scan,
                    &mut labels,
                    sensors.mixed_pixel_probability,
                    &mut edge_rng,
                );
                // A blended beam hit no one: it no longer counts towards visibility.
                for (l, t) in ls.labels.iter_mut().zip(&labels) {
                    if *t == swan_leg_tracker::training::BeamLabel::Unknown {
                        *l = SimLabel::NoReturn;
                    }
                }
            }
            let mut per_person = HashMap::new();
            for &l in &ls.labels {
                if let SimLabel::Leg { person_id, .. } = l {
                    *per_person.entry(person_id).or_insert(0usize) += 1;
                }
            }
            let frame_id = ls.scan.frame_id.clone();
            hits.insert(frame_id.clone(), per_person);
            let t0 = std::time::Instant::now();
            let out = update(params, &mut state, std::slice::from_ref(&ls.scan));
            scores.update_us += t0.elapsed().as_micros();
            scores.updates += 1;
            if frame_id != front || run.t_s < 2.0 {
                continue;
            }
            let age: HashMap<u64, f64> = out.tracks.iter().map(|t| (t.id, t.age_s)).collect();
            for p in &run.crowd.people {
                let h = history.entry(p.id).or_default();
                h.push_back((run.t_s, p.position_m));
                while h.len() > 6 {
                    h.pop_front();
                }
            }
            let truth: Vec<TruthPerson> = run
                .crowd
                .people
                .iter()
                .map(|p| {
                    let seen: usize = hits
                        .values()
                        .map(|h| h.get(&p.id).copied().unwrap_or(0))
                        .sum();
                    TruthPerson {
                        id: p.id + ids,
                        position_m: p.position_m,
                        velocity_mps: p.velocity_mps,
                        visible: seen >= 3,
                    }
                })
                .collect();
            let hypotheses = out
                .people
                .iter()
                .map(|p| Hypothesis {
                    // Identities must not collide across runs.
                    id: p.id + ids,
                    position_m: p.position_m,
                    velocity_mps: p.velocity_mps,
                    age_s: age.get(&p.id).copied().unwrap_or(0.0),
                })
                .collect();
            let mut frame = Frame {
                time_s: time_offset_s + run.t_s,
                robot_m: run.robot.position(),
                truth,
                hypotheses,
            };
            scores.acc.add_frame(&frame);
            for (p, ped) in frame.truth.iter_mut().zip(&run.crowd.people) {
                if let Some(h) = history.get(&ped.id).filter(|h| h.len() == 6) {
                    let ((t0, p0), (t1, p1)) = (h[0], h[5]);
                    p.velocity_mps = (p1 - p0) / (t1 - t0);
                }
            }
            scores.acc_smooth.add_frame(&frame);
        }
    }
    scores.runs += 1;
    scores.time_offset_s += seconds + 1.0;
    Ok(())
}
