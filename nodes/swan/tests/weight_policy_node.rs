//! The `weight_policy` node over DDS with the fixture model
//! (`nodes/weight_policy/tests/fixtures/planner_valid.onnx`), driven from this process: a
//! simulated `/clock` at 2.5x real time, `/odom` and the two observation maps as local_maps
//! publishes them. Each case runs in its own network namespace (`tests/support`). Needs the
//! ONNX Runtime library (`ORT_DYLIB_PATH` or the cached test environment, tools/python-env.sh).

mod support;

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use support::*;
use swan_common::{DVec2, GridMap, PlannerWeights, Pose2, Time};
use swan_local_maps::ObservationMaps;
use swan_msgs::convert;
use swan_msgs::nav_msgs::{OccupancyGrid, Odometry};
use swan_msgs::rosgraph_msgs::Clock;
use swan_msgs::swan_msgs::PlannerWeights as WeightsMsg;
use swan_ros::{Qos, Subscription};
use swan_weight_policy::{OdomInput, Policy, PolicyInput, build_input};

const CASES: &[Case] = &[
    Case {
        name: "weight_policy_params_file_is_accepted_and_complete",
        run: params_file_is_accepted_and_complete,
        needs_python: false,
    },
    Case {
        name: "weight_policy_publishes_policy_weights_at_1hz_of_sim_time_and_falls_back",
        run: publishes_and_falls_back,
        needs_python: false,
    },
    Case {
        name: "weight_policy_bad_model_exits_or_falls_back_when_told",
        run: bad_model,
        needs_python: false,
    },
];

fn main() -> ExitCode {
    harness(CASES)
}

fn err<E: std::fmt::Display>(e: E) -> String {
    e.to_string()
}

fn fixture(name: &str) -> PathBuf {
    repo_root()
        .join("nodes/weight_policy/tests/fixtures")
        .join(name)
}

/// Robot pose and motion of the synthetic odometry.
const ROBOT: Pose2 = Pose2::new(1.0, -0.5, 0.3);
const SPEED_MPS: f64 = 0.6;
const YAW_RATE_RADPS: f64 = 0.1;

/// `I_s` with a wall band and a plan line, `I_p` with a person, centred on the robot.
fn maps() -> (GridMap<i8>, GridMap<i8>) {
    let mut m = ObservationMaps::new("odom");
    let origin = DVec2::new(ROBOT.x_m - 2.5, ROBOT.y_m - 2.5);
    m.static_map.origin_m = origin;
    m.people_map.origin_m = origin;
    for col in 0..50 {
        m.static_map.data[3 * 50 + col] = 50;
        if col > 25 {
            m.static_map.data[25 * 50 + col] = 100;
        }
    }
    for row in 28..33 {
        for col in 33..38 {
            m.people_map.data[row * 50 + col] = 50;
        }
    }
    (m.static_map, m.people_map)
}

/// What the node must publish for that observation: the library on the same input.
fn expected_weights() -> Result<PlannerWeights, String> {
    let mut policy = Policy::load(&fixture("planner_valid.onnx"), None).map_err(err)?;
    let (s, p) = maps();
    // Through the wire types, as the node sees them (the resolution travels as f32).
    let (_, s) = convert::grid_from_msg(&convert::grid_to_msg(Time::ZERO, &s)).map_err(err)?;
    let (_, p) = convert::grid_from_msg(&convert::grid_to_msg(Time::ZERO, &p)).map_err(err)?;
    let o = convert::odometry_from_msg(&odom_msg(Time::ZERO)).map_err(err)?;
    let mut input = PolicyInput::default();
    build_input(
        &s,
        &p,
        "odom",
        &o.frame_id,
        &OdomInput {
            speed_mps: o.velocity_mps.x,
            yaw_rate_radps: o.yaw_rate_radps,
            yaw_rad: o.pose.yaw_rad,
        },
        &mut input,
    )
    .map_err(err)?;
    policy
        .infer_input(&input)
        .and_then(|o| o.planner_weights())
        .map_err(err)
}

fn odom_msg(stamp: Time) -> Odometry {
    convert::odometry_to_msg(
        stamp,
        "odom",
        "base_link",
        &ROBOT,
        SPEED_MPS,
        YAW_RATE_RADPS,
    )
}

/// Simulated time at 2.5x real time (0.05 s every 20 ms), odometry at every step and the two
/// maps of one cycle at 10 Hz while `send_maps` is set.
struct World {
    send_maps: Arc<AtomicBool>,
}

impl World {
    fn start(node: &swan_ros::Node) -> Result<Self, String> {
        let clock = node
            .publisher::<Clock>("/clock", Qos::sensor_data())
            .map_err(err)?;
        let odom = node
            .publisher::<Odometry>("/odom", Qos::reliable())
            .map_err(err)?;
        let statics = node
            .publisher::<OccupancyGrid>("/weight_policy/static_map", Qos::reliable())
            .map_err(err)?;
        let people = node
            .publisher::<OccupancyGrid>("/weight_policy/people_map", Qos::reliable())
            .map_err(err)?;
        let send_maps = Arc::new(AtomicBool::new(true));
        let flag = send_maps.clone();
        tokio::spawn(async move {
            let (s, p) = maps();
            // Integer nanoseconds, so sim time steps are exact.
            for k in 1i64.. {
                let now = Time::from_nanos(100_000_000_000 + k * 50_000_000);
                let _ = clock
                    .publish(Clock {
                        clock: convert::time_to_msg(now),
                    })
                    .await;
                let _ = odom.publish(odom_msg(now)).await;
                if k % 2 == 0 && flag.load(Ordering::SeqCst) {
                    let _ = statics.publish(convert::grid_to_msg(now, &s)).await;
                    let _ = people.publish(convert::grid_to_msg(now, &p)).await;
                }
                tokio::time::sleep(Duration::from_millis(20)).await;
            }
        });
        Ok(Self { send_maps })
    }
}

fn start_node(extra: &[&str]) -> Result<Proc, String> {
    let model = fixture("planner_valid.onnx");
    let model_arg = format!("model_path:={}", model.display());
    let mut args = vec![
        "--ros-args",
        "-p",
        "use_sim_time:=true",
        "-p",
        &model_arg,
        "-p",
        "log_interval_s:=0.0",
    ];
    args.extend_from_slice(extra);
    Proc::spawn(&bin("weight_policy"), &args)
}

/// Weights messages until `n` satisfy `pred` (returned), or an error after `WAIT`.
async fn wait_weights(
    sub: &Subscription<WeightsMsg>,
    node: &mut Proc,
    n: usize,
    what: &str,
    pred: impl Fn(&WeightsMsg) -> bool,
) -> Result<Vec<WeightsMsg>, String> {
    let deadline = Instant::now() + WAIT;
    let mut got = Vec::new();
    let mut other = Vec::new();
    while Instant::now() < deadline && got.len() < n {
        match tokio::time::timeout(Duration::from_millis(500), sub.recv()).await {
            Ok(Ok(r)) if pred(&r.msg) => got.push(r.msg),
            Ok(Ok(r)) => other.push(format!("source {} reason {:?}", r.msg.source, r.msg.reason)),
            Ok(Err(e)) => return Err(e.to_string()),
            Err(_) => {
                if node.child.try_wait().ok().flatten().is_some() {
                    break;
                }
            }
        }
    }
    if got.len() < n {
        let tail: Vec<&String> = other.iter().rev().take(5).collect();
        return Err(format!(
            "{} of {n} weights messages with {what}; others: {tail:#?}\n{}",
            got.len(),
            node.report()
        ));
    }
    Ok(got)
}

fn weights_of(m: &WeightsMsg) -> PlannerWeights {
    PlannerWeights {
        w_time: m.w_time,
        w_feasibility: m.w_feasibility,
        w_yaw_rate: m.w_yaw_rate,
        w_static: m.w_static,
        w_dynamic: m.w_dynamic,
    }
}

fn stamp_s(m: &WeightsMsg) -> f64 {
    convert::time_from_msg(&m.header.stamp).as_secs_f64()
}

fn publishes_and_falls_back() -> CaseResult {
    let want = expected_weights()?;
    let rt = runtime()?;
    rt.block_on(async {
        let node = swan_node("weight_policy_check")?;
        let weights = node
            .subscription::<WeightsMsg>("/st_planner/weights", Qos::reliable().with_depth(100))
            .map_err(err)?;
        let world = World::start(&node)?;
        let mut policy = start_node(&[])?;

        // 1. Policy weights, equal to the library's for this observation, 1 s of sim time apart.
        let got = wait_weights(&weights, &mut policy, 4, "source policy", |m| {
            m.source == WeightsMsg::POLICY
        })
        .await?;
        for m in &got {
            if weights_of(m) != want || !m.reason.is_empty() {
                return Err(format!(
                    "policy weights {:?} (reason {:?}), the library gives {:?}",
                    weights_of(m),
                    m.reason,
                    want
                ));
            }
        }
        let stamps: Vec<f64> = got.iter().map(stamp_s).collect();
        let gaps: Vec<f64> = stamps.windows(2).map(|w| w[1] - w[0]).collect();
        // Ticks are at whole periods of sim time; a tick the loaded machine ran late lands on a
        // later clock step (0.05 s), never earlier.
        if gaps.iter().any(|g| !(0.99..=1.16).contains(g)) {
            return Err(format!(
                "policy weights at sim times {stamps:?}: gaps {gaps:?}, want 1 s"
            ));
        }
        println!(
            "policy weights {:?} at sim times {stamps:?}",
            want.to_array()
        );

        // 2. The maps stop: fallback weights, marked, with the reason, and a warning.
        world.send_maps.store(false, Ordering::SeqCst);
        let fb = wait_weights(
            &weights,
            &mut policy,
            1,
            "source fallback (stale maps)",
            |m| m.source == WeightsMsg::FALLBACK && m.reason.contains("maps are"),
        )
        .await?;
        // A fallback carries no weights of its own (NaN): the planner picks its defaults.
        if !weights_of(&fb[0]).to_array().iter().all(|w| w.is_nan()) {
            return Err(format!("fallback weights {:?}", weights_of(&fb[0])));
        }
        println!("fallback: {:?}", fb[0].reason);
        policy.wait_for_stderr("the policy cannot speak", WAIT)?;

        // 3. They come back: policy weights again.
        world.send_maps.store(true, Ordering::SeqCst);
        wait_weights(&weights, &mut policy, 1, "source policy again", |m| {
            m.source == WeightsMsg::POLICY && weights_of(m) == want
        })
        .await?;
        policy.wait_for_stderr("policy weights again", WAIT)?;
        let s = policy.interrupt()?;
        expect_success(&mut policy, s)?;
        if !policy
            .err_seen
            .iter()
            .any(|l| l.contains("weight policy done"))
        {
            return Err(format!("no summary line\n{}", policy.report()));
        }
        Ok(())
    })
}

fn bad_model() -> CaseResult {
    // Missing, corrupt, wrong controller: exit 1 within a few seconds, naming file and reason.
    for (model, words) in [
        (
            Path::new("/nonexistent/policy.onnx").to_path_buf(),
            "no such file",
        ),
        (fixture("corrupt.onnx"), "is not an ONNX model"),
        (fixture("dwa_valid.onnx"), "sets the dwa weights"),
    ] {
        let arg = format!("model_path:={}", model.display());
        let mut p = Proc::spawn(&bin("weight_policy"), &["--ros-args", "-p", &arg])?;
        let status = p.wait(Duration::from_secs(20))?;
        let name = model.file_name().map(|n| n.to_string_lossy().into_owned());
        let says = p
            .err_seen
            .iter()
            .any(|l| l.contains(words) && name.as_deref().is_some_and(|n| l.contains(n)));
        if status.code() != Some(1) || !says {
            return Err(format!(
                "{}: exit {status}, want 1 with `{words}`\n{}",
                model.display(),
                p.report()
            ));
        }
        if p.err_seen.iter().any(|l| l.contains("panicked")) {
            return Err(format!("panic\n{}", p.report()));
        }
    }
    // With fallback_without_model it runs and publishes fallback weights, marked.
    let rt = runtime()?;
    rt.block_on(async {
        let node = swan_node("weight_policy_no_model_check")?;
        let weights = node
            .subscription::<WeightsMsg>("/st_planner/weights", Qos::reliable().with_depth(100))
            .map_err(err)?;
        let _world = World::start(&node)?;
        let mut p = Proc::spawn(
            &bin("weight_policy"),
            &[
                "--ros-args",
                "-p",
                "use_sim_time:=true",
                "-p",
                "model_path:=/nonexistent/policy.onnx",
                "-p",
                "fallback_without_model:=true",
            ],
        )?;
        let got = wait_weights(&weights, &mut p, 2, "source fallback (no model)", |m| {
            m.source == WeightsMsg::FALLBACK && m.reason.contains("no model")
        })
        .await?;
        if !weights_of(&got[0]).to_array().iter().all(|w| w.is_nan()) {
            return Err(format!("fallback weights {:?}", weights_of(&got[0])));
        }
        p.wait_for_stderr("fallback_without_model is set", WAIT)?;
        let s = p.interrupt()?;
        expect_success(&mut p, s)
    })
}

fn params_file_is_accepted_and_complete() -> CaseResult {
    check_params_file("weight_policy")?;
    let bad = std::process::Command::new(bin("weight_policy"))
        .args(["--check-params", "--ros-args", "-p", "period_s:=-1.0"])
        .output()
        .map_err(err)?;
    let bad_err = String::from_utf8_lossy(&bad.stderr);
    if bad.status.success() || !bad_err.contains("period_s") {
        return Err(format!(
            "a negative period was not refused by key: {bad_err}"
        ));
    }
    // The fallback weights are the planner's (planner.default_weights), not the policy's.
    let gone = std::process::Command::new(bin("weight_policy"))
        .args([
            "--check-params",
            "--ros-args",
            "-p",
            "fallback_weights.w_time:=1.0",
        ])
        .output()
        .map_err(err)?;
    let gone_err = String::from_utf8_lossy(&gone.stderr);
    if gone.status.success() || !gone_err.contains("fallback_weights") {
        return Err(format!("a removed key was accepted: {gone_err}"));
    }
    // Every key with its default: the file, comments aside, is what --dump-params prints.
    let dump = std::process::Command::new(bin("weight_policy"))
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
    let have = strip(
        &std::fs::read_to_string(repo_root().join("params/weight_policy.yaml")).map_err(err)?,
    );
    if want != have {
        return Err(format!(
            "params/weight_policy.yaml differs from `weight_policy --dump-params` (regenerate it):\nwant {want:#?}\nhave {have:#?}"
        ));
    }
    Ok(())
}
