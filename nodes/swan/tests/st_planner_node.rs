//! The `st_planner` node over DDS, driven from this process with synthetic inputs: an open
//! costmap with a wall across the way, the odometry of a robot at rest, people beside the
//! way, `map -> odom` on `/tf` and a goal 8 m ahead in `map`. Each case runs in its own network
//! namespace (`tests/support`); no other Swan node is involved.

mod support;

use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU32, Ordering};
use std::time::{Duration, Instant};

use support::*;
use swan_common::{DVec2, Footprint, GridMap, Person, PlannerWeights, Pose2, Time, WeightsCommand};
use swan_msgs::convert;
use swan_msgs::geometry_msgs::PoseStamped;
use swan_msgs::nav_msgs::{OccupancyGrid, Odometry, Path};
use swan_msgs::people_msgs::People;
use swan_msgs::swan_msgs::{PlannerStatus, PlannerWeights as WeightsMsg, PolyTrajectory};
use swan_msgs::tf2_msgs::TFMessage;
use swan_ros::{Node, Publisher, Qos, Subscription};

const CASES: &[Case] = &[
    Case {
        name: "st_planner_params_file_is_accepted_and_complete",
        run: params_file_is_accepted_and_complete,
        needs_python: false,
    },
    Case {
        name: "st_planner_plans_around_a_wall_and_falls_back_to_default_weights",
        run: plans_around_a_wall_and_falls_back,
        needs_python: false,
    },
    Case {
        name: "st_planner_takes_a_local_goal_along_the_plan",
        run: local_goal_along_the_plan,
        needs_python: false,
    },
];

fn main() -> ExitCode {
    harness(CASES)
}

/// `map -> odom`: the goal in `map` is 8 m ahead of the robot in `odom`.
const MAP_TO_ODOM: Pose2 = Pose2::new(2.0, 1.0, 0.0);
/// The wall across the way, in `odom`: x 3.5 .. 4.0, y -1.5 .. 1.5.
const WALL: (DVec2, DVec2) = (DVec2::new(3.5, -1.5), DVec2::new(4.0, 1.5));

fn costmap_grid(wall: bool) -> GridMap<i8> {
    let mut g = GridMap::new("odom", DVec2::new(-4.0, -6.0), 0.1, 240, 120, 0i8);
    if wall {
        for iy in 0..g.height {
            for ix in 0..g.width {
                let c = g.cell_centre(ix, iy);
                if c.cmpge(WALL.0).all() && c.cmple(WALL.1).all() {
                    let i = g.index(ix, iy);
                    g.data[i] = 100;
                }
            }
        }
    }
    g
}

fn wall_points() -> Vec<DVec2> {
    let g = costmap_grid(true);
    (0..g.height)
        .flat_map(|iy| (0..g.width).map(move |ix| (ix, iy)))
        .filter(|&(ix, iy)| g.data[g.index(ix, iy)] == 100)
        .map(|(ix, iy)| g.cell_centre(ix, iy))
        .collect()
}

fn people() -> Vec<Person> {
    [(1, 4.0, -4.0), (2, 6.0, 4.0)]
        .into_iter()
        .map(|(id, x, y)| Person {
            id,
            position_m: DVec2::new(x, y),
            velocity_mps: DVec2::ZERO,
            radius_m: 0.3,
            reliability: 1.0,
        })
        .collect()
}

/// What the test publishes continuously, as the robot's drivers, the leg tracker and local
/// maps would. Flags inject one malformed message of a kind, or switch weights on and off.
struct World {
    odom: Arc<Publisher<Odometry>>,
    costmap: Arc<Publisher<OccupancyGrid>>,
    weights: Arc<Publisher<WeightsMsg>>,
    send_weights: Arc<AtomicBool>,
    weights_sent: Arc<AtomicU32>,
    wall: bool,
}

fn err<E: std::fmt::Display>(e: E) -> String {
    e.to_string()
}

impl World {
    fn start(node: &Node, wall: bool) -> Result<Self, String> {
        let odom = Arc::new(
            node.publisher::<Odometry>("/odom", Qos::reliable())
                .map_err(err)?,
        );
        let costmap = Arc::new(
            node.publisher::<OccupancyGrid>("/local_costmap", Qos::reliable())
                .map_err(err)?,
        );
        let people_pub = node
            .publisher::<People>("/people", Qos::reliable())
            .map_err(err)?;
        let tf = node
            .publisher::<TFMessage>("/tf", Qos::reliable())
            .map_err(err)?;
        let weights = Arc::new(
            node.publisher::<WeightsMsg>("/st_planner/weights", Qos::reliable())
                .map_err(err)?,
        );
        let clock = node.clock().clone();
        let send_weights = Arc::new(AtomicBool::new(false));
        let weights_sent = Arc::new(AtomicU32::new(0));
        let (o, c, w, sw, ws) = (
            odom.clone(),
            costmap.clone(),
            weights.clone(),
            send_weights.clone(),
            weights_sent.clone(),
        );
        tokio::spawn(async move {
            let grid = costmap_grid(wall);
            for k in 0u64.. {
                let now = clock.now();
                let robot = Pose2::new(0.0, 0.0, 0.0);
                let _ = o
                    .publish(convert::odometry_to_msg(
                        now,
                        "odom",
                        "base_link",
                        &robot,
                        0.0,
                        0.0,
                    ))
                    .await;
                let _ = tf
                    .publish(TFMessage {
                        transforms: vec![convert::transform_to_msg(
                            now,
                            "map",
                            "odom",
                            &MAP_TO_ODOM,
                        )],
                    })
                    .await;
                if k % 2 == 0 {
                    let _ = people_pub
                        .publish(convert::people_to_msg(now, "odom", &people()))
                        .await;
                }
                if k % 4 == 0 {
                    let _ = c.publish(convert::grid_to_msg(now, &grid)).await;
                }
                // Weights at 2 Hz while switched on: w_time 2 (a faster planner).
                if k % 10 == 0 && sw.load(Ordering::SeqCst) {
                    let wm = convert::weights_to_msg(
                        now,
                        "",
                        &WeightsCommand::Policy(PlannerWeights {
                            w_time: 2.0,
                            ..PlannerWeights::uniform(1.0)
                        }),
                        "",
                    );
                    if w.publish(wm).await.is_ok() {
                        ws.fetch_add(1, Ordering::SeqCst);
                    }
                }
                tokio::time::sleep(Duration::from_millis(50)).await;
            }
        });
        Ok(Self {
            odom,
            costmap,
            weights,
            send_weights,
            weights_sent,
            wall,
        })
    }
}

fn start_planner() -> Result<Proc, String> {
    Proc::spawn(
        &bin("st_planner"),
        &["--ros-args", "-p", "use_sim_time:=false"],
    )
}

/// Waits for a status satisfying `pred`; on failure, says what came instead.
async fn wait_status(
    sub: &Subscription<PlannerStatus>,
    planner: &mut Proc,
    what: &str,
    pred: impl Fn(&PlannerStatus) -> bool,
) -> Result<PlannerStatus, String> {
    let deadline = Instant::now() + WAIT;
    let mut seen = Vec::new();
    while Instant::now() < deadline {
        match tokio::time::timeout(Duration::from_millis(500), sub.recv()).await {
            Ok(Ok(r)) => {
                if pred(&r.msg) {
                    return Ok(r.msg);
                }
                seen.push(r.msg.message);
            }
            Ok(Err(e)) => return Err(e.to_string()),
            Err(_) => {
                if planner.child.try_wait().ok().flatten().is_some() {
                    break;
                }
            }
        }
    }
    let tail: Vec<&String> = seen.iter().rev().take(5).collect();
    Err(format!(
        "no status with {what}; last ones: {tail:#?}\n{}",
        planner.report()
    ))
}

async fn wait_trajectory(
    sub: &Subscription<PolyTrajectory>,
    planner: &mut Proc,
) -> Result<swan_common::PolyTrajectory, String> {
    let deadline = Instant::now() + WAIT;
    while Instant::now() < deadline {
        if let Ok(r) = tokio::time::timeout(Duration::from_millis(500), sub.recv()).await {
            let r = r.map_err(err)?;
            if r.msg.header.frame_id != "odom" {
                return Err(format!("trajectory in `{}`", r.msg.header.frame_id));
            }
            let (_, _, t) = convert::trajectory_from_msg(&r.msg).map_err(err)?;
            if !t.pieces.is_empty() {
                return Ok(t);
            }
        }
    }
    Err(format!("no trajectory\n{}", planner.report()))
}

/// The count of `key` in the status message's `rejected(...)` list.
fn rejected(message: &str, key: &str) -> u64 {
    let Some(start) = message.find("rejected(") else {
        return 0;
    };
    message[start + "rejected(".len()..]
        .split([' ', ')'])
        .find_map(|kv| kv.strip_prefix(key)?.strip_prefix('=')?.parse().ok())
        .unwrap_or(0)
}

fn plans_around_a_wall_and_falls_back() -> CaseResult {
    let rt = runtime()?;
    rt.block_on(async {
        let node = swan_node("st_planner_check")?;
        let status = node
            .subscription::<PlannerStatus>("/st_planner/status", Qos::reliable().with_depth(100))
            .map_err(err)?;
        let trajectories = node
            .subscription::<PolyTrajectory>(
                "/st_planner/trajectory",
                Qos::reliable().with_depth(20),
            )
            .map_err(err)?;
        let paths = node
            .subscription::<Path>("/st_planner/path", Qos::reliable().with_depth(20))
            .map_err(err)?;
        let goal = node
            .publisher::<PoseStamped>("/goal_pose", Qos::latched())
            .map_err(err)?;
        let world = World::start(&node, true)?;
        // The goal in `map`: (10, 1) there is (8, 0) in `odom`.
        let goal_odom = DVec2::new(8.0, 0.0);
        goal.publish(convert::pose_stamped_to_msg(
            Time::ZERO,
            "map",
            &MAP_TO_ODOM.compose(&Pose2::new(goal_odom.x, goal_odom.y, 0.0)),
        ))
        .await
        .map_err(err)?;
        let mut planner = start_planner()?;

        // 1. A trajectory from the robot to the goal, around the wall, with default weights.
        let t = wait_trajectory(&trajectories, &mut planner).await?;
        let start = t.eval_rel(0.0).position_m;
        let end = t.eval_rel(t.duration_s()).position_m;
        if start.length() > 0.1 || (end - goal_odom).length() > 0.35 {
            return Err(format!(
                "trajectory from {start:?} to {end:?}, want (0, 0) to {goal_odom:?}"
            ));
        }
        let footprint = Footprint {
            front_m: 0.85,
            rear_m: 0.2,
            width_m: 0.7,
        };
        let wall = wall_points();
        let mut heading = 0.0;
        let mut max_detour: f64 = 0.0;
        let steps = (t.duration_s() / 0.02).ceil() as usize;
        for k in 0..=steps {
            let s = t.eval_rel((k as f64 * 0.02).min(t.duration_s()));
            if s.velocity_mps.length() > 0.05 {
                heading = s.velocity_mps.y.atan2(s.velocity_mps.x);
            }
            let pose = Pose2::new(s.position_m.x, s.position_m.y, heading);
            max_detour = max_detour.max(s.position_m.y.abs());
            if let Some(w) = wall
                .iter()
                .find(|w| footprint.contains(pose.inverse_transform_point(**w)))
            {
                return Err(format!("the footprint at {pose:?} covers wall cell {w:?}"));
            }
            for p in people() {
                let d = footprint.signed_distance(pose.inverse_transform_point(p.position_m));
                if d < p.radius_m {
                    return Err(format!("the footprint at {pose:?} touches person {}", p.id));
                }
            }
        }
        println!(
            "trajectory: {:.2} s, {} pieces, ends {:.2} m from the goal, detour {max_detour:.2} m",
            t.duration_s(),
            t.pieces.len(),
            (end - goal_odom).length()
        );
        let first = wait_status(&status, &mut planner, "a successful plan", |s| s.success).await?;
        if first.weights_source != PlannerStatus::WEIGHTS_DEFAULT
            || first.hold != PlannerStatus::HOLD_NONE
            || first.plan_source != PlannerStatus::PLAN_OPTIMISED
            || !first.message.contains("weights=default(none_received)")
        {
            return Err(format!(
                "status does not say default weights: {}",
                first.message
            ));
        }
        if !(first.j_time > 0.0 && first.total.is_finite() && first.solve_time_s > 0.0) {
            return Err(format!("status terms not filled: {first:?}"));
        }
        println!(
            "first plan: {} iterations, solve time {:.2} ms, total {:.1}",
            first.iterations,
            first.solve_time_s * 1e3,
            first.total
        );
        planner.wait_for_stderr(
            "no weights received yet: planning with default_weights",
            WAIT,
        )?;
        match tokio::time::timeout(WAIT, paths.recv()).await {
            Ok(Ok(r)) if r.msg.poses.len() > 10 && r.msg.header.frame_id == "odom" => {}
            other => return Err(format!("no /st_planner/path: {other:?}")),
        }

        // 2. Weights arrive: they are used (a replan for them, the status says so).
        world.send_weights.store(true, Ordering::SeqCst);
        // A replan for them (NEW_WEIGHTS; NEW_GOAL if the planner had to start afresh then).
        let s = wait_status(&status, &mut planner, "a replan for new weights", |s| {
            s.success && s.weights_source == PlannerStatus::WEIGHTS_POLICY
        })
        .await?;
        if s.message.contains("default_weights")
            || (s.w_time, s.w_feasibility, s.w_dynamic) != (2.0, 1.0, 1.0)
            || !s.message.contains("w=[2.000,1.000,1.000,1.000,1.000]")
        {
            return Err(format!(
                "policy weights but the status says defaults: {}",
                s.message
            ));
        }
        // A weight that is NaN is ignored and counted.
        let mut bad = convert::weights_to_msg(
            Time::ZERO,
            "",
            &WeightsCommand::Policy(PlannerWeights::uniform(1.0)),
            "",
        );
        bad.w_static = f64::NAN;
        world.weights.publish(bad).await.map_err(err)?;
        wait_status(&status, &mut planner, "the NaN weights counted", |s| {
            rejected(&s.message, "weights") == 1
                && s.weights_source == PlannerStatus::WEIGHTS_POLICY
        })
        .await?;

        // 3. Weights stop: the defaults again after weights_timeout_s (2 s), in the status and log.
        world.send_weights.store(false, Ordering::SeqCst);
        let stopped = Instant::now();
        let sent = world.weights_sent.load(Ordering::SeqCst);
        let s = wait_status(
            &status,
            &mut planner,
            "the fallback to default weights",
            |s| s.weights_source == PlannerStatus::WEIGHTS_TIMEOUT,
        )
        .await?;
        println!(
            "fallback status {:.2} s after the weights stopped ({sent} weights sent); reason {}",
            stopped.elapsed().as_secs_f64(),
            s.replan_reason
        );
        if !s.message.contains("weights=default(timeout")
            || (s.w_time, s.w_feasibility, s.w_dynamic) != (1.0, 1.0, 1.0)
        {
            return Err(format!("fallback without a replan on the defaults: {s:?}"));
        }
        planner.wait_for_stderr("falling back to default_weights", WAIT)?;

        // 4. They come back: used again.
        world.send_weights.store(true, Ordering::SeqCst);
        wait_status(&status, &mut planner, "policy weights again", |s| {
            s.success && s.weights_source == PlannerStatus::WEIGHTS_POLICY
        })
        .await?;
        planner.wait_for_stderr("weights received (policy)", WAIT)?;

        // 5. Malformed inputs are counted, the node goes on.
        let mut nan_odom =
            convert::odometry_to_msg(Time::ZERO, "odom", "base_link", &Pose2::IDENTITY, 0.0, 0.0);
        nan_odom.pose.pose.position.x = f64::NAN;
        world.odom.publish(nan_odom).await.map_err(err)?;
        let mut short = convert::grid_to_msg(Time::ZERO, &costmap_grid(world.wall));
        short.data.truncate(100);
        world.costmap.publish(short).await.map_err(err)?;
        wait_status(
            &status,
            &mut planner,
            "the NaN odometry and the short costmap counted",
            |s| rejected(&s.message, "odom") == 1 && rejected(&s.message, "costmap") == 1,
        )
        .await?;
        planner.wait_for_stderr("ignored an input (costmap)", WAIT)?;
        let after = wait_status(&status, &mut planner, "a plan after the bad inputs", |s| {
            s.success
        })
        .await?;
        if after.hold != PlannerStatus::HOLD_NONE || after.message.contains("holding:") {
            return Err(format!("bad samples made the node hold: {}", after.message));
        }
        let s = planner.interrupt()?;
        expect_success(&mut planner, s)
    })
}

fn local_goal_along_the_plan() -> CaseResult {
    let rt = runtime()?;
    rt.block_on(async {
        let node = swan_node("st_planner_plan_check")?;
        let trajectories = node
            .subscription::<PolyTrajectory>(
                "/st_planner/trajectory",
                Qos::reliable().with_depth(20),
            )
            .map_err(err)?;
        let plan = node
            .publisher::<Path>("/plan", Qos::latched())
            .map_err(err)?;
        let _world = World::start(&node, false)?;
        // A straight 20 m path along odom's x axis, given in `map`.
        let poses = (0..=200)
            .map(|i| {
                let p = MAP_TO_ODOM.compose(&Pose2::new(i as f64 * 0.1, 0.0, 0.0));
                convert::pose_stamped_to_msg(Time::ZERO, "map", &p)
            })
            .collect();
        plan.publish(Path {
            header: convert::header(Time::ZERO, "map"),
            poses,
        })
        .await
        .map_err(err)?;
        let mut planner = start_planner()?;
        let t = wait_trajectory(&trajectories, &mut planner).await?;
        let end = t.eval_rel(t.duration_s());
        // The default lookahead is 7 m; the local goal is passed at v_th (1 m/s) along the path.
        if (end.position_m - DVec2::new(7.0, 0.0)).length() > 0.35 || end.velocity_mps.x < 0.5 {
            return Err(format!(
                "trajectory ends at {:?} with {:?}, want (7, 0) passing at 1 m/s",
                end.position_m, end.velocity_mps
            ));
        }
        planner.wait_for_stderr("new path: 201 poses", WAIT)?;
        let s = planner.interrupt()?;
        expect_success(&mut planner, s)
    })
}

fn params_file_is_accepted_and_complete() -> CaseResult {
    check_params_file("st_planner")?;
    // Every key with its default: the file, comments aside, is what --dump-params prints.
    let dump = std::process::Command::new(bin("st_planner"))
        .arg("--dump-params")
        .output()
        .map_err(err)?;
    let strip = |text: &str| -> Vec<String> {
        text.lines()
            .map(|l| l.split(" #").next().unwrap_or("").trim_end().to_string())
            .filter(|l| !l.trim().is_empty() && !l.trim_start().starts_with('#'))
            .collect()
    };
    let want = strip(&String::from_utf8_lossy(&dump.stdout));
    let have =
        strip(&std::fs::read_to_string(repo_root().join("params/st_planner.yaml")).map_err(err)?);
    if want != have {
        return Err(format!(
            "params/st_planner.yaml differs from `st_planner --dump-params` (regenerate it):\nwant {want:#?}\nhave {have:#?}"
        ));
    }
    Ok(())
}
