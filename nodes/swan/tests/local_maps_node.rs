//! The `local_maps` node over DDS, against `headless_sim`: the maps arrive at the scan rate
//! of simulated time, centred on the robot, with the scene's walls where they are, people
//! where the ground truth puts them, and byte for byte what the core's encoder gives for the
//! same inputs; malformed input and a missing lidar are counted, never a crash. Also the
//! committed params file against `--check-params` and `--dump-params`.

mod support;
use support::*;

use std::collections::BTreeMap;
use std::process::{Command, ExitCode};
use std::time::{Duration, Instant};

use swan_common::{DVec2, GridMap, Pose2, Time};
use swan_local_maps::{GREY, LocalMapsParams, WHITE, encode_observation};
use swan_msgs::convert;
use swan_msgs::nav_msgs::OccupancyGrid;
use swan_msgs::people_msgs::{People, Person as PersonMsg};
use swan_msgs::sensor_msgs::LaserScan;
use swan_msgs::swan_msgs::{PolyPiece, PolyTrajectory};
use swan_ros::{Qos, TfListener};

const CASES: &[Case] = &[
    Case {
        name: "local_maps_params_file_is_the_dump_and_is_accepted",
        run: params_file_is_the_dump_and_is_accepted,
        needs_python: false,
    },
    Case {
        name: "local_maps_against_the_simulator",
        run: against_the_simulator,
        needs_python: false,
    },
    Case {
        name: "local_maps_counts_malformed_input_and_runs_on_one_lidar",
        run: counts_malformed_input_and_runs_on_one_lidar,
        needs_python: false,
    },
];

fn main() -> ExitCode {
    harness(CASES)
}

fn params_file() -> String {
    repo_root()
        .join("params/local_maps.yaml")
        .to_string_lossy()
        .into_owned()
}

fn params_file_is_the_dump_and_is_accepted() -> CaseResult {
    let file = params_file();
    check_params_file("local_maps")?;
    // The file is the defaults' dump under a header comment: it cannot drift from the code.
    let dump = Command::new(bin("local_maps"))
        .arg("--dump-params")
        .output()
        .map_err(|e| e.to_string())?;
    let dumped = String::from_utf8_lossy(&dump.stdout);
    let text = std::fs::read_to_string(&file).map_err(|e| format!("{file}: {e}"))?;
    let body: String = text
        .lines()
        .skip_while(|l| l.starts_with('#') || l.trim().is_empty())
        .map(|l| format!("{l}\n"))
        .collect();
    let strip = |s: &str| -> String {
        s.lines()
            .filter(|l| !l.trim_start().starts_with('#') && !l.trim().is_empty())
            .map(|l| format!("{l}\n"))
            .collect()
    };
    if strip(&body) != strip(&dumped) {
        return Err(format!(
            "{file} differs from `local_maps --dump-params`; regenerate it:\n--- file\n{body}\n--- dump\n{dumped}"
        ));
    }
    // And a bad value is refused with its key.
    let bad = Command::new(bin("local_maps"))
        .args(["--check-params", "--ros-args", "--params-file", &file])
        .args(["-p", "people_timeout_s:=-1.0"])
        .output()
        .map_err(|e| e.to_string())?;
    let said = format!(
        "{}{}",
        String::from_utf8_lossy(&bad.stdout),
        String::from_utf8_lossy(&bad.stderr)
    );
    if bad.status.code() != Some(2) || !said.contains("people_timeout_s") {
        return Err(format!(
            "a negative people_timeout_s was not refused by key: {said}"
        ));
    }
    Ok(())
}

fn start_sim(rtf: &str) -> Result<Proc, String> {
    Proc::spawn(
        &bin("headless_sim"),
        &[
            "--ros-args",
            "-p",
            &format!("real_time_factor:={rtf}"),
            "-p",
            "episodes:=1",
            "-p",
            "sim.episode.time_limit_s:=600.0",
            "-p",
            "sim.scene_file:=test3_indoor",
        ],
    )
}

fn start_local_maps(extra: &[&str]) -> Result<Proc, String> {
    let mut args = vec!["--ros-args", "-p", "use_sim_time:=true"];
    args.extend_from_slice(extra);
    Proc::spawn(&bin("local_maps"), &args)
}

/// `key=value` fields of the node's final summary line.
fn summary(p: &mut Proc) -> Result<BTreeMap<String, f64>, String> {
    let line = p.wait_for_stderr("local maps done:", Duration::from_secs(5))?;
    Ok(line
        .split_whitespace()
        .filter_map(|w| w.split_once('='))
        .filter_map(|(k, v)| Some((k.to_string(), v.parse::<f64>().ok()?)))
        .collect())
}

fn grid(m: &OccupancyGrid) -> Result<(Time, GridMap<i8>), String> {
    convert::grid_from_msg(m).map_err(|e| e.to_string())
}

const CYCLES: usize = 150;

fn against_the_simulator() -> CaseResult {
    let rt = runtime()?;
    let result = rt.block_on(async {
        let node = swan_node("local_maps_check")?;
        let sub = |topic: &str| {
            node.subscription::<OccupancyGrid>(topic, Qos::reliable().with_depth(200))
                .map_err(|e| e.to_string())
        };
        let costmaps = sub("/local_costmap")?;
        let static_maps = sub("/weight_policy/static_map")?;
        let people_maps = sub("/weight_policy/people_map")?;
        let truth = node
            .subscription::<People>("/sim/people", Qos::reliable().with_depth(200))
            .map_err(|e| e.to_string())?;
        let tf = TfListener::new(&node, 30.0).map_err(|e| e.to_string())?;
        let mut sim = start_sim("8.0")?;
        // The check looks up the robot's pose at every map cycle's stamp in this listener, so
        // it must hear /tf before the node's first cycle: on a loaded machine this listener can
        // match the simulator later than the node does.
        let deadline = Instant::now() + WAIT;
        while !tf.has_frame("odom") {
            if Instant::now() > deadline {
                return Err(format!("no /tf from the simulator\n{}", sim.report()));
            }
            tokio::time::sleep(Duration::from_millis(10)).await;
        }
        let mut maps = start_local_maps(&["-r", "/people:=/sim/people"])?;

        // 150 cycles: 15 s of simulated time, long enough for pedestrians to pass the robot.
        let mut got: Vec<(OccupancyGrid, OccupancyGrid, OccupancyGrid)> = Vec::new();
        let mut people: BTreeMap<i64, People> = BTreeMap::new();
        while got.len() < CYCLES {
            let recv = async {
                let c = costmaps.recv().await.map_err(|e| e.to_string())?;
                let s = static_maps.recv().await.map_err(|e| e.to_string())?;
                let p = people_maps.recv().await.map_err(|e| e.to_string())?;
                Ok::<_, String>((c.msg, s.msg, p.msg))
            };
            match tokio::time::timeout(WAIT, recv).await {
                Ok(Ok(three)) => got.push(three),
                Ok(Err(e)) => return Err(e),
                Err(_) => {
                    return Err(format!(
                        "only {} map cycles\n{}\n{}",
                        got.len(),
                        maps.report(),
                        sim.report()
                    ));
                }
            }
            while let Some(r) = truth.try_recv().map_err(|e| e.to_string())? {
                people.insert(convert::time_from_msg(&r.msg.header.stamp).nanos, r.msg);
            }
        }
        tokio::time::sleep(Duration::from_millis(300)).await;
        while let Some(r) = truth.try_recv().map_err(|e| e.to_string())? {
            people.insert(convert::time_from_msg(&r.msg.header.stamp).nanos, r.msg);
        }

        let params = LocalMapsParams::default();
        let world = swan_sim::scenes::builtin("test3_indoor")
            .ok_or("no built-in test3_indoor")?
            .map_err(|e| e.to_string())?;
        let mut stamps = Vec::new();
        let mut people_checked = 0;
        let mut exact_people = 0;
        let mut nearest_person = f64::INFINITY;
        for (k, (c, s, p)) in got.iter().enumerate() {
            let (stamp, costmap) = grid(c)?;
            let (s_stamp, static_map) = grid(s)?;
            let (p_stamp, people_map) = grid(p)?;
            if s_stamp != stamp || p_stamp != stamp {
                return Err(format!("cycle {k}: stamps {stamp:?} {s_stamp:?} {p_stamp:?} differ"));
            }
            stamps.push(stamp.as_secs_f64());
            for g in [&costmap, &static_map, &people_map] {
                if g.frame_id != "odom" {
                    return Err(format!("cycle {k}: frame `{}`, expected odom", g.frame_id));
                }
            }
            if (costmap.width, costmap.height) != (120, 120)
                || (static_map.width, static_map.height) != (50, 50)
                || (people_map.width, people_map.height) != (50, 50)
            {
                return Err(format!("cycle {k}: unexpected map sizes"));
            }
            // Centred on the robot: the pose at the stamp, from the simulator's own /tf.
            let robot = tf
                .lookup("odom", "base_link", stamp)
                .map_err(|e| format!("cycle {k}: {e}"))?;
            let centre = costmap.origin_m + DVec2::new(6.0, 6.0);
            if (centre - robot.position()).abs().max_element() > 0.1 + 1e-6 {
                return Err(format!(
                    "cycle {k}: costmap centre {centre} is not within a cell of the robot {:?}",
                    robot.position()
                ));
            }
            let obs_centre = static_map.origin_m + DVec2::splat(2.5);
            if (obs_centre - robot.position()).length() > 1e-9 {
                return Err(format!("cycle {k}: I_s centre {obs_centre}, robot {:?}", robot.position()));
            }
            // Exactly the encoder's output for the same inputs: the static layer published
            // with it, the ground-truth people the node held (this stamp's or the previous).
            let pose = Pose2::new(robot.x_m, robot.y_m, robot.yaw_rad);
            let (encoded, _) = encode_observation(&params.observation, stamp, pose, &costmap, &[], None)
                .map_err(|e| e.to_string())?;
            if encoded.static_map.data != static_map.data {
                return Err(format!("cycle {k}: I_s differs from encode_observation's"));
            }
            // The node draws the newest people it holds when the cycle closes: usually this
            // stamp's or the one before, later ones if it fell behind. Newest first.
            let window = (stamp.nanos - 350_000_000)..=(stamp.nanos + 250_000_000);
            let candidates: Vec<&People> = people.range(window).rev().map(|(_, m)| m).collect();
            let mut matched = None;
            for m in &candidates {
                let ps = convert::people_from_msg(m, 0.3).0.people;
                let (e, _) = encode_observation(&params.observation, stamp, pose, &costmap, &ps, None)
                    .map_err(|e| e.to_string())?;
                if e.people_map.data == people_map.data {
                    matched = Some(ps);
                    break;
                }
            }
            // Before the node's first ground-truth message, it draws nobody.
            if matched.is_none() && k < 5 {
                let (e, _) = encode_observation(&params.observation, stamp, pose, &costmap, &[], None)
                    .map_err(|e| e.to_string())?;
                if e.people_map.data == people_map.data {
                    matched = Some(Vec::new());
                }
            }
            let Some(ps) = matched else {
                return Err(format!(
                    "cycle {k}: I_p matches the encoder for none of the {} latest ground-truth messages",
                    candidates.len()
                ));
            };
            exact_people += 1;
            // Grey under every ground-truth person well inside the 5 m window.
            for person in &ps {
                let d = person.position_m - robot.position();
                nearest_person = nearest_person.min(d.length());
                if d.abs().max_element() < 2.3 {
                    let col = ((person.position_m.x - people_map.origin_m.x) / 0.1).floor() as usize;
                    let row = ((person.position_m.y - people_map.origin_m.y) / 0.1).floor() as usize;
                    if people_map.data[row * 50 + col] != GREY {
                        return Err(format!("cycle {k}: no grey under person {} at {}", person.id, person.position_m));
                    }
                    people_checked += 1;
                }
            }
            // Occupied cells lie on the scene's walls (scene coordinates through map -> odom).
            if k == got.len() - 1 {
                let map_from_odom = tf.lookup("map", "odom", stamp).map_err(|e| e.to_string())?;
                let mut occupied = 0;
                let mut on_walls = 0;
                for row in 0..costmap.height {
                    for col in 0..costmap.width {
                        if costmap.data[row * costmap.width + col] < 65 {
                            continue;
                        }
                        occupied += 1;
                        let centre = costmap.origin_m
                            + DVec2::new(col as f64 + 0.5, row as f64 + 0.5) * costmap.resolution_m;
                        let d = world
                            .nearest_static(map_from_odom.transform_point(centre))
                            .map_or(f64::INFINITY, |(d, _)| d);
                        if d < 0.15 {
                            on_walls += 1;
                        }
                    }
                }
                if occupied < 50 || (on_walls as f64) < 0.9 * occupied as f64 {
                    return Err(format!(
                        "{occupied} occupied cells, {on_walls} of them on the scene's walls"
                    ));
                }
                // Wall points near the robot (the west and south walls of the west room) are marked.
                let odom_from_map = map_from_odom.inverse();
                for wall in [DVec2::new(-10.0, -2.5), DVec2::new(-8.75, -5.0), DVec2::new(-10.0, -1.5)] {
                    let w = odom_from_map.transform_point(wall);
                    let marked = (0..costmap.height).any(|row| {
                        (0..costmap.width).any(|col| {
                            let centre = costmap.origin_m
                                + DVec2::new(col as f64 + 0.5, row as f64 + 0.5) * costmap.resolution_m;
                            (centre - w).length() < 0.1 && costmap.data[row * costmap.width + col] == 100
                        })
                    });
                    if !marked {
                        return Err(format!("the wall at {wall} (scene) is not marked"));
                    }
                }
                let grey = static_map.data.iter().filter(|&&v| v == GREY).count();
                if grey < 20 {
                    return Err(format!("I_s has {grey} grey cells; the west wall is 1.25 m away"));
                }
                println!("walls: {occupied} occupied cells, {on_walls} within 0.15 m of the scene's walls; I_s grey cells {grey}");
            }
        }
        if people_checked == 0 {
            return Err(format!(
                "no pedestrian came within 2.3 m of the robot in {CYCLES} cycles (nearest {nearest_person:.2} m): the people check saw nothing"
            ));
        }
        let mut dt: Vec<f64> = stamps.windows(2).map(|w| w[1] - w[0]).collect();
        dt.sort_by(f64::total_cmp);
        let median = dt[dt.len() / 2];
        if (median - 0.1).abs() > 0.01 || dt[0] <= 0.0 {
            return Err(format!("map stamps not at the 10 Hz scan rate: {stamps:?}"));
        }
        println!(
            "{} cycles over {:.2} s of sim time (median step {median:.3} s); I_p exact in {exact_people}, {people_checked} people checked grey, nearest {nearest_person:.2} m",
            got.len(),
            stamps[stamps.len() - 1] - stamps[0]
        );

        let status = maps.interrupt()?;
        expect_success(&mut maps, status)?;
        let s = summary(&mut maps)?;
        let updates = s.get("updates").copied().unwrap_or(0.0);
        let cpu = s.get("process_cpu_s").copied().unwrap_or(f64::NAN);
        println!(
            "local_maps: {updates} updates, update step {:.3} ms mean, process CPU {:.2} ms per update (DDS included), RSS {:.1} MB",
            s.get("update_ms_mean").copied().unwrap_or(f64::NAN),
            1e3 * cpu / updates.max(1.0),
            s.get("rss_mb").copied().unwrap_or(f64::NAN)
        );
        for key in ["scans_malformed", "updates_failed", "scans_no_tf"] {
            if s.get(key).copied() != Some(0.0) {
                return Err(format!("{key} is not 0 on clean input: {s:?}\n{}", maps.report()));
            }
        }
        let status = sim.interrupt()?;
        expect_success(&mut sim, status)
    });
    rt.shutdown_timeout(Duration::from_secs(2));
    result
}

fn counts_malformed_input_and_runs_on_one_lidar() -> CaseResult {
    let rt = runtime()?;
    let result = rt.block_on(async {
        let node = swan_node("local_maps_abuse")?;
        let costmaps = node
            .subscription::<OccupancyGrid>("/local_costmap", Qos::reliable().with_depth(200))
            .map_err(|e| e.to_string())?;
        let static_maps = node
            .subscription::<OccupancyGrid>(
                "/weight_policy/static_map",
                Qos::reliable().with_depth(200),
            )
            .map_err(|e| e.to_string())?;
        let scan_pub = node
            .publisher::<LaserScan>("/scan_front", Qos::sensor_data())
            .map_err(|e| e.to_string())?;
        let traj_pub = node
            .publisher::<PolyTrajectory>("/st_planner/trajectory", Qos::reliable())
            .map_err(|e| e.to_string())?;
        let people_pub = node
            .publisher::<People>("/people", Qos::reliable())
            .map_err(|e| e.to_string())?;
        let mut sim = start_sim("2.0")?;
        // The rear lidar's topic goes nowhere: the node must run on the front one alone.
        let mut maps = start_local_maps(&["-r", "/scan_rear:=/scan_unplugged"])?;
        let first = tokio::time::timeout(WAIT, costmaps.recv()).await;
        if !matches!(first, Ok(Ok(_))) {
            return Err(format!(
                "no costmap with one lidar\n{}\n{}",
                maps.report(),
                sim.report()
            ));
        }
        traj_pub
            .wait_for_subscriptions(1, WAIT)
            .await
            .map_err(|e| e.to_string())?;
        people_pub
            .wait_for_subscriptions(1, WAIT)
            .await
            .map_err(|e| e.to_string())?;
        // A scan with a NaN geometry field, a plan with a negative duration, and a person at NaN.
        let mut bad_scan = LaserScan::default();
        bad_scan.header.frame_id = "laser_front".into();
        bad_scan.angle_increment = f32::NAN;
        bad_scan.range_max = 10.0;
        bad_scan.ranges = vec![1.0; 10];
        let mut bad_plan = PolyTrajectory::default();
        bad_plan.header.frame_id = "odom".into();
        bad_plan.pieces = vec![PolyPiece {
            duration: -1.0,
            coefficients: [0.0; 12],
        }];
        let mut bad_people = People::default();
        bad_people.header.frame_id = "odom".into();
        bad_people.people = vec![PersonMsg {
            name: "1".into(),
            ..Default::default()
        }];
        bad_people.people[0].position.x = f64::NAN;
        for _ in 0..5 {
            scan_pub
                .publish(bad_scan.clone())
                .await
                .map_err(|e| e.to_string())?;
            traj_pub
                .publish(bad_plan.clone())
                .await
                .map_err(|e| e.to_string())?;
            people_pub
                .publish(bad_people.clone())
                .await
                .map_err(|e| e.to_string())?;
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
        maps.wait_for_stderr("malformed trajectory", WAIT)?;
        maps.wait_for_stderr("malformed scan", WAIT)?;
        // Still publishing afterwards, at the front lidar's rate.
        while costmaps.try_recv().map_err(|e| e.to_string())?.is_some() {}
        let mut stamps = Vec::new();
        let mut last = None;
        while stamps.len() < 10 {
            match tokio::time::timeout(WAIT, costmaps.recv()).await {
                Ok(Ok(r)) => {
                    stamps.push(convert::time_from_msg(&r.msg.header.stamp).as_secs_f64());
                    last = Some(r.msg);
                }
                _ => {
                    return Err(format!(
                        "costmaps stopped after malformed input\n{}",
                        maps.report()
                    ));
                }
            }
        }
        // A valid plan after the malformed ones is drawn white into I_s: a straight line east
        // from the robot, starting at the latest map's stamp.
        let (last_stamp, last_costmap) = grid(&last.ok_or("no costmap")?)?;
        let robot = last_costmap.origin_m + DVec2::new(6.0, 6.0);
        let mut coefficients = [0.0; 12];
        coefficients[0] = robot.x;
        coefficients[1] = 1.0;
        coefficients[6] = robot.y;
        let plan = PolyTrajectory {
            header: convert::header(last_stamp, "odom"),
            start_time: convert::time_to_msg(last_stamp),
            pieces: vec![PolyPiece {
                duration: 3.0,
                coefficients,
            }],
        };
        while static_maps.try_recv().map_err(|e| e.to_string())?.is_some() {}
        traj_pub.publish(plan).await.map_err(|e| e.to_string())?;
        let mut drawn = None;
        for _ in 0..30 {
            match tokio::time::timeout(WAIT, static_maps.recv()).await {
                Ok(Ok(r)) => {
                    let (_, g) = grid(&r.msg)?;
                    let white: Vec<usize> =
                        (0..g.data.len()).filter(|&i| g.data[i] == WHITE).collect();
                    if !white.is_empty() {
                        drawn = Some((g, white));
                        break;
                    }
                }
                _ => return Err(format!("I_s stopped\n{}", maps.report())),
            }
        }
        let Some((g, white)) = drawn else {
            return Err(format!(
                "the plan was never drawn into I_s\n{}",
                maps.report()
            ));
        };
        // East of the robot along its row (the robot moved little since): 2 m and more of cells.
        let robot_row = ((robot.y - g.origin_m.y) / 0.1).floor() as i64;
        let east = white
            .iter()
            .filter(|&&i| ((i / 50) as i64 - robot_row).abs() <= 1 && i % 50 >= 24)
            .count();
        if east < 20 || east * 10 < white.len() * 9 {
            return Err(format!(
                "{} white cells, {east} east of the robot on its row",
                white.len()
            ));
        }

        println!(
            "plan: {} white cells in I_s, {east} east of the robot",
            white.len()
        );
        let status = maps.interrupt()?;
        expect_success(&mut maps, status)?;
        let s = summary(&mut maps)?;
        println!("{s:?}");
        let get = |k: &str| s.get(k).copied().unwrap_or(0.0);
        if get("scans_malformed") < 5.0
            || get("trajectories_malformed") < 1.0
            || get("people_malformed") < 1.0
            || get("updates_one_lidar") < 10.0
        {
            return Err(format!(
                "malformed input not counted: {s:?}\n{}",
                maps.report()
            ));
        }
        let mut dt: Vec<f64> = stamps.windows(2).map(|w| w[1] - w[0]).collect();
        dt.sort_by(f64::total_cmp);
        if (dt[dt.len() / 2] - 0.1).abs() > 0.01 {
            return Err(format!("one-lidar maps not at 10 Hz: {stamps:?}"));
        }
        let status = sim.interrupt()?;
        expect_success(&mut sim, status)
    });
    rt.shutdown_timeout(Duration::from_secs(2));
    result
}
