//! `swan-bag` over DDS and in process: record from `headless_sim` (counts against what the
//! simulator published, independent readers), play (rosbags-written bag, `/clock`, filter,
//! remap, offset), replay determinism and the expected outputs in `bags/`, bad input.
//! Each case runs in its own network namespace (see `support`).

mod support;

use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode};
use std::time::{Duration, Instant};

use support::*;
use swan_bag::{BagReader, Filter};
use swan_msgs::sensor_msgs::LaserScan;
use swan_ros::Qos;

const CASES: &[Case] = &[
    Case {
        name: "record_headless_sim_loses_nothing",
        run: record_headless_sim_loses_nothing,
        needs_python: true,
    },
    Case {
        name: "play_rosbags_bag_with_clock",
        run: play_rosbags_bag_with_clock,
        needs_python: true,
    },
    Case {
        name: "play_filter_remap_offset",
        run: play_filter_remap_offset,
        needs_python: true,
    },
    Case {
        name: "replay_is_deterministic_and_matches_expected",
        run: replay_is_deterministic_and_matches_expected,
        needs_python: false,
    },
    Case {
        name: "replay_db3_written_by_rosbags_matches_mcap",
        run: replay_db3_written_by_rosbags_matches_mcap,
        needs_python: true,
    },
    Case {
        name: "bad_input_reads_what_it_can",
        run: bad_input_reads_what_it_can,
        needs_python: false,
    },
];

fn main() -> ExitCode {
    harness(CASES)
}

/// A fresh scratch directory for a case (inside the crate's target dir, removed first).
fn scratch(name: &str) -> Result<PathBuf, String> {
    let dir = std::env::temp_dir().join(format!("swan_bag_node_{name}_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    Ok(dir)
}

fn swan_bag() -> PathBuf {
    bin("swan-bag")
}

/// Runs `swan-bag ARGS` to completion; (status ok, stdout, stderr).
fn run_bag(args: &[&str]) -> Result<(bool, String, String), String> {
    let out = Command::new(swan_bag())
        .args(args)
        .output()
        .map_err(|e| format!("cannot run swan-bag: {e}"))?;
    Ok((
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    ))
}

fn interop_script() -> PathBuf {
    repo_root().join("nodes/bag/scripts/bag_interop.py")
}

/// Per-topic counts as the two independent readers (rosbags, mcap_ros2) see them, and the
/// header stamps of `/scan_front` each decoded: lines `reader topic count` and
/// `reader stamps s1 s2 ...`.
fn independent_counts(bag: &Path) -> Result<String, String> {
    let code = r#"
import sys, collections
from pathlib import Path
sys.path.insert(0, sys.argv[1])
import bag_interop as b
p = Path(sys.argv[2])
for name, msgs in (("rosbags", b.read_rosbags(p)), ("mcap_ros2", b.read_mcap_ros2(p))):
    c = collections.Counter(m["topic"] for m in msgs)
    for t, n in sorted(c.items()):
        print(name, t, n)
    st = [m["msg"]["header"]["stamp"] for m in msgs if m["topic"] == "/scan_front"]
    print(name, "stamps", " ".join(str(s["sec"] * 10**9 + s["nanosec"]) for s in st))
"#;
    let scripts = interop_script()
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_default();
    let out = Command::new(python())
        .arg("-c")
        .arg(code)
        .arg(&scripts)
        .arg(bag)
        .output()
        .map_err(|e| format!("cannot run python: {e}"))?;
    if !out.status.success() {
        return Err(format!(
            "independent readers failed on {}:\n{}",
            bag.display(),
            String::from_utf8_lossy(&out.stderr)
        ));
    }
    Ok(String::from_utf8_lossy(&out.stdout).into_owned())
}

/// Counts per topic and the `/scan_front` stamps (ns), read with swan-bag.
/// Messages per topic, in topic order.
type TopicCounts = Vec<(String, u64)>;

fn own_counts(bag: &Path) -> Result<(TopicCounts, Vec<i64>), String> {
    let mut r = BagReader::open(bag).map_err(|e| e.to_string())?;
    let mut counts = std::collections::BTreeMap::<String, u64>::new();
    let mut stamps = Vec::new();
    let mut msgs = r.messages(&Filter::all());
    for m in msgs.by_ref() {
        *counts.entry(m.topic().to_owned()).or_default() += 1;
        if m.topic() == "/scan_front" {
            let s: LaserScan = m.decode().map_err(|e| e.to_string())?;
            stamps.push(
                i64::from(s.header.stamp.sec) * 1_000_000_000 + i64::from(s.header.stamp.nanosec),
            );
        }
    }
    if !msgs.report().is_clean() {
        return Err(format!("{}: {}", bag.display(), msgs.report()));
    }
    Ok((counts.into_iter().collect(), stamps))
}

/// Stamps in ns that must be an unbroken sequence of `period_ns` steps.
fn check_unbroken(what: &str, stamps: &[i64], period_ns: i64) -> CaseResult {
    for w in stamps.windows(2) {
        if w[1] - w[0] != period_ns {
            return Err(format!(
                "{what}: gap or reorder between stamps {} and {} ns (period {period_ns} ns): a message was lost",
                w[0], w[1]
            ));
        }
    }
    Ok(())
}

fn record_headless_sim_loses_nothing() -> CaseResult {
    let dir = scratch("record")?;
    let all = dir.join("all");
    let split = dir.join("split");
    let (all_s, split_s) = (
        all.to_string_lossy().into_owned(),
        split.to_string_lossy().into_owned(),
    );
    // Two recorders at once: every stack topic (zstd), and two topics split every 2 s of
    // sim time, uncompressed. Both follow /clock.
    let mut rec = Proc::spawn(
        &swan_bag(),
        &[
            "record",
            "-o",
            &all_s,
            "--ros-args",
            "-p",
            "use_sim_time:=true",
        ],
    )?;
    let mut rec_split = Proc::spawn(
        &swan_bag(),
        &[
            "record",
            "-o",
            &split_s,
            "--topics",
            "/scan_front",
            "/odom",
            "--max-bag-duration",
            "2",
            "--compression",
            "none",
            "--ros-args",
            "-p",
            "use_sim_time:=true",
        ],
    )?;
    rec.wait_for_stderr("recording 18 topics", WAIT)?;
    rec_split.wait_for_stderr("recording 2 topics", WAIT)?;
    // Let discovery settle so the first scans are heard too.
    std::thread::sleep(Duration::from_secs(2));
    let mut sim = Proc::spawn(
        &bin("headless_sim"),
        &[
            "--ros-args",
            "-p",
            "real_time_factor:=2.0",
            "-p",
            "episodes:=1",
            "-p",
            "sim.episode.time_limit_s:=6.0",
            "-p",
            "sim.scene_file:=test3_indoor",
        ],
    )?;
    let s = sim.wait(Duration::from_secs(60))?;
    expect_success(&mut sim, s)?;
    std::thread::sleep(Duration::from_secs(1));
    let s = rec.interrupt()?;
    expect_success(&mut rec, s)?;
    let s = rec_split.interrupt()?;
    expect_success(&mut rec_split, s)?;

    let (counts, stamps) = own_counts(&all)?;
    let count = |t: &str| counts.iter().find(|(n, _)| n == t).map_or(0, |(_, c)| *c);
    // The sim ran 6 s of episode + 1 s pause (events: start, timeout, end); scans at 10 Hz, odom at 50 Hz of sim time.
    check_unbroken("/scan_front", &stamps, 100_000_000)?;
    let first = stamps.first().copied().unwrap_or(i64::MAX);
    let last = stamps.last().copied().unwrap_or(0);
    if first > 500_000_000 || last < 6_800_000_000 {
        return Err(format!(
            "/scan_front stamps {first}..{last} ns: the sim published from 0 to 7 s\n{counts:?}"
        ));
    }
    let scans = count("/scan_front");
    let rear = count("/scan_rear");
    let odom = count("/odom");
    if rear + 1 < scans || odom < 5 * scans - 5 {
        return Err(format!(
            "rear {rear} / odom {odom} against {scans} front scans: {counts:?}"
        ));
    }
    for (t, want) in [("/tf_static", 1), ("/goal_pose", 1), ("/sim/events", 3)] {
        if count(t) != want {
            return Err(format!(
                "{t}: {} messages, the sim published {want}: {counts:?}",
                count(t)
            ));
        }
    }
    if count("/clock") == 0 || count("/tf") == 0 || count("/sim/people") == 0 {
        return Err(format!("missing /clock, /tf or /sim/people: {counts:?}"));
    }
    // Both independent readers see the same counts and the same scan stamps.
    let text = independent_counts(&all)?;
    for reader in ["rosbags", "mcap_ros2"] {
        for (t, n) in &counts {
            let line = format!("{reader} {t} {n}");
            if !text.lines().any(|l| l == line) {
                return Err(format!("{reader} disagrees on {t} ({n} here):\n{text}"));
            }
        }
        let want = format!(
            "{reader} stamps {}",
            stamps
                .iter()
                .map(|s| s.to_string())
                .collect::<Vec<_>>()
                .join(" ")
        );
        if !text.lines().any(|l| l == want) {
            return Err(format!("{reader} decoded other /scan_front stamps"));
        }
    }
    // The split recording: several files, same scans, readable by the others.
    let files: Vec<_> = std::fs::read_dir(&split)
        .map_err(|e| e.to_string())?
        .filter_map(Result::ok)
        .filter(|e| e.path().extension().is_some_and(|x| x == "mcap"))
        .collect();
    if files.len() < 3 {
        return Err(format!("{} files after 7 s split every 2 s", files.len()));
    }
    let (split_counts, split_stamps) = own_counts(&split)?;
    check_unbroken("split /scan_front", &split_stamps, 100_000_000)?;
    let text = independent_counts(&split)?;
    for (t, n) in &split_counts {
        for reader in ["rosbags", "mcap_ros2"] {
            if !text.lines().any(|l| l == format!("{reader} {t} {n}")) {
                return Err(format!(
                    "{reader} disagrees on split {t} ({n} here):\n{text}"
                ));
            }
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
    Ok(())
}

/// Writes the rosbags test bag (30 scans on /scan, 20 twists on /cmd_vel, 5 unknown widgets).
fn rosbags_bag(dir: &Path) -> Result<PathBuf, String> {
    let bag = dir.join("rosbags_bag");
    let out = Command::new(python())
        .arg(interop_script())
        .arg("write")
        .arg(&bag)
        .arg("mcap")
        .arg("zstd")
        .output()
        .map_err(|e| format!("cannot run python: {e}"))?;
    if !out.status.success() {
        return Err(format!(
            "rosbags writer: {}",
            String::from_utf8_lossy(&out.stderr)
        ));
    }
    Ok(bag)
}

/// Waits for a process without blocking the runtime's thread (the node's readers keep going).
async fn wait_async(p: &mut Proc) -> Result<std::process::ExitStatus, String> {
    let deadline = Instant::now() + Duration::from_secs(60);
    loop {
        p.pump();
        if let Some(s) = p.child.try_wait().map_err(|e| e.to_string())? {
            tokio::time::sleep(Duration::from_millis(50)).await;
            p.pump();
            return Ok(s);
        }
        if Instant::now() >= deadline {
            return Err(format!("still running after 60 s\n{}", p.report()));
        }
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
}

const T0_NS: i64 = 1_700_000_000_000_000_000;

fn play_rosbags_bag_with_clock() -> CaseResult {
    use swan_msgs::geometry_msgs::Twist;
    use swan_msgs::rosgraph_msgs::Clock;
    let dir = scratch("play_clock")?;
    let bag = rosbags_bag(&dir)?;
    let rt = runtime()?;
    rt.block_on(async {
        let node = swan_node("bag_check")?;
        let scans = node
            .subscription::<LaserScan>("/scan", Qos::sensor_data().with_depth(1000))
            .map_err(|e| e.to_string())?;
        let cmd = node
            .subscription::<Twist>("/cmd_vel", Qos::reliable().with_depth(100))
            .map_err(|e| e.to_string())?;
        let clock = node
            .subscription::<Clock>("/clock", Qos::sensor_data().with_depth(1000))
            .map_err(|e| e.to_string())?;
        let bag_s = bag.to_string_lossy().into_owned();
        // --wait-for-subscribers sees this node's readers; the delay lets this node's readers
        // see the player's writers too (a reliable reader ignores a writer it has not matched).
        let mut play = Proc::spawn(
            &swan_bag(),
            &[
                "play",
                &bag_s,
                "--clock",
                "--rate",
                "4",
                "--wait-for-subscribers",
                "--delay",
                "2",
            ],
        )?;
        // Taken while the player runs: a reader may drop what it holds of a writer that left.
        let mut got_scans = Vec::new();
        let mut got_cmd = Vec::new();
        let mut clocks = Vec::new();
        let deadline = Instant::now() + Duration::from_secs(60);
        let status = loop {
            play.pump();
            while let Some(r) = scans.try_recv().map_err(|e| e.to_string())? {
                got_scans.push(r.msg);
            }
            while let Some(r) = cmd.try_recv().map_err(|e| e.to_string())? {
                got_cmd.push(r.msg);
            }
            while let Some(r) = clock.try_recv().map_err(|e| e.to_string())? {
                clocks.push(swan_msgs::convert::time_from_msg(&r.msg.clock).nanos);
            }
            if let Some(s) = play.child.try_wait().map_err(|e| e.to_string())? {
                break s;
            }
            if Instant::now() >= deadline {
                return Err(format!("play still running after 60 s\n{}", play.report()));
            }
            tokio::time::sleep(Duration::from_millis(10)).await;
        };
        tokio::time::sleep(Duration::from_millis(50)).await;
        play.pump();
        expect_success(&mut play, status)?;
        if !play
            .err_seen
            .iter()
            .any(|l| l.contains("acme_msgs/msg/Widget unknown here"))
        {
            return Err(format!("unknown type not reported\n{}", play.report()));
        }
        if got_scans.len() != 30 || got_cmd.len() != 20 {
            return Err(format!(
                "received {} scans (of 30), {} twists (of 20)\n{}",
                got_scans.len(),
                got_cmd.len(),
                play.report()
            ));
        }
        for (i, s) in got_scans.iter().enumerate() {
            if s.ranges.first().copied() != Some(i as f32) || s.header.frame_id != "laser_front" {
                return Err(format!("scan {i}: {:?} {:?}", s.header, s.ranges.first()));
            }
        }
        for (j, t) in got_cmd.iter().enumerate() {
            if t.linear.x != j as f64 / 8.0 || t.angular.z != -(j as f64) / 16.0 {
                return Err(format!("twist {j}: {t:?}"));
            }
        }
        // /clock: bag time, never back, from the first message to the last (widget 4 at 2.01 s
        // after scan 29 at 2.9 s: the last is scan 29's 2.9 s).
        if clocks.len() < 20 || clocks.windows(2).any(|w| w[1] < w[0]) {
            return Err(format!(
                "{} /clock messages, monotonic: {}",
                clocks.len(),
                clocks.windows(2).all(|w| w[1] >= w[0])
            ));
        }
        let (first, last) = (clocks[0], clocks[clocks.len() - 1]);
        if first < T0_NS || last != T0_NS + 2_900_000_000 {
            return Err(format!(
                "/clock from {} to {} ns after t0",
                first - T0_NS,
                last - T0_NS
            ));
        }
        Ok(())
    })?;
    let _ = std::fs::remove_dir_all(&dir);
    Ok(())
}

fn play_filter_remap_offset() -> CaseResult {
    use swan_msgs::geometry_msgs::Twist;
    let dir = scratch("play_remap")?;
    let bag = rosbags_bag(&dir)?;
    let rt = runtime()?;
    rt.block_on(async {
        let node = swan_node("bag_check")?;
        let scans = node
            .subscription::<LaserScan>("/scan_x", Qos::sensor_data().with_depth(1000))
            .map_err(|e| e.to_string())?;
        let cmd = node
            .subscription::<Twist>("/cmd_vel", Qos::reliable().with_depth(1000))
            .map_err(|e| e.to_string())?;
        let bag_s = bag.to_string_lossy().into_owned();
        // Scans from 1.0 s for 1.45 s (scans 10..=24), remapped; /cmd_vel filtered out.
        let mut play = Proc::spawn(
            &swan_bag(),
            &[
                "play",
                &bag_s,
                "--topics",
                "/scan",
                "--remap",
                "/scan:=/scan_x",
                "--start-offset",
                "1.0",
                "--duration",
                "1.45",
                "--rate",
                "5",
                "--wait-for-subscribers",
                "--delay",
                "1",
            ],
        )?;
        let s = wait_async(&mut play).await?;
        expect_success(&mut play, s)?;
        tokio::time::sleep(Duration::from_millis(300)).await;
        let mut firsts = Vec::new();
        while let Some(r) = scans.try_recv().map_err(|e| e.to_string())? {
            firsts.push(r.msg.ranges.first().copied().unwrap_or(-1.0));
        }
        let want: Vec<f32> = (10..=24).map(|i| i as f32).collect();
        if firsts != want {
            return Err(format!(
                "scans {firsts:?}, expected {want:?}\n{}",
                play.report()
            ));
        }
        if cmd.try_recv().map_err(|e| e.to_string())?.is_some() {
            return Err("/cmd_vel was played despite --topics /scan".into());
        }
        Ok(())
    })?;
    let _ = std::fs::remove_dir_all(&dir);
    Ok(())
}

/// The sample bags with expected replay outputs (`bags/<name>.replay.txt`).
fn sample_bags() -> Result<Vec<(PathBuf, PathBuf)>, String> {
    let root = repo_root().join("bags");
    let mut out = Vec::new();
    for e in std::fs::read_dir(&root).map_err(|e| format!("{}: {e}", root.display()))? {
        let p = e.map_err(|e| e.to_string())?.path();
        let expected = p.with_extension("replay.txt");
        if p.is_dir() && expected.is_file() {
            out.push((p, expected));
        }
    }
    out.sort();
    if out.is_empty() {
        return Err(format!(
            "no sample bags with expected replay output in {}",
            root.display()
        ));
    }
    Ok(out)
}

fn replay_is_deterministic_and_matches_expected() -> CaseResult {
    let dir = scratch("replay")?;
    for (bag, expected) in sample_bags()? {
        let name = bag
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let mut outputs = Vec::new();
        // Pipelined (the default) then on one thread: the same bytes either way.
        for (k, extra) in [[].as_slice(), ["--sequential"].as_slice()]
            .into_iter()
            .enumerate()
        {
            let out = dir.join(format!("{name}_{k}"));
            let mut args = vec![
                "replay".to_owned(),
                bag.to_string_lossy().into_owned(),
                "-o".to_owned(),
                out.to_string_lossy().into_owned(),
            ];
            args.extend(extra.iter().map(|s| (*s).to_owned()));
            let args: Vec<&str> = args.iter().map(String::as_str).collect();
            let (ok, stdout, stderr) = run_bag(&args)?;
            if !ok {
                return Err(format!("replay of {name} failed:\n{stderr}"));
            }
            // The effective params of the run, beside the bag's files.
            let params = std::fs::read_to_string(out.join("params.yaml")).unwrap_or_default();
            if !params.contains("st_planner:") || !params.contains("rate_hz") {
                return Err(format!(
                    "{name}: no effective params in the output:\n{params}"
                ));
            }
            outputs.push((out, stdout));
        }
        if outputs[0].1 != outputs[1].1 {
            return Err(format!(
                "{name}: pipelined and sequential replays differ:\n{}\n---\n{}",
                outputs[0].1, outputs[1].1
            ));
        }
        // Byte-identical output messages, read back from both new bags.
        let read = |p: &Path| -> Result<Vec<(String, i64, Vec<u8>)>, String> {
            let mut r = BagReader::open(p).map_err(|e| e.to_string())?;
            Ok(r.messages(&Filter::all())
                .map(|m| (m.topic().to_owned(), m.log_time.nanos, m.data().to_vec()))
                .collect())
        };
        let (a, b) = (read(&outputs[0].0)?, read(&outputs[1].0)?);
        if a != b || a.is_empty() {
            return Err(format!(
                "{name}: output bags differ ({} / {} messages)",
                a.len(),
                b.len()
            ));
        }
        let want = std::fs::read_to_string(&expected).map_err(|e| e.to_string())?;
        if outputs[0].1 != want {
            return Err(format!(
                "{name}: replay output differs from {}:\n--- got\n{}--- expected\n{want}\
                 (if the cores changed on purpose, regenerate as bags/README.md says)",
                expected.display(),
                outputs[0].1
            ));
        }
        for topic in ["/people", "/local_costmap", "/st_planner/status"] {
            if !a.iter().any(|(t, _, _)| t == topic) {
                return Err(format!("{name}: no {topic} in the replay output"));
            }
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
    Ok(())
}

/// A sample bag copied by Python `rosbags` into rosbag2's SQLite storage (`bags/to_db3.py`,
/// schema versions 8 and 9): `info` names the storage and counts every input, and the replay
/// prints the same counts and digest as from the MCAP original (SQLite keeps no publish time,
/// which the outputs do not use).
fn replay_db3_written_by_rosbags_matches_mcap() -> CaseResult {
    let dir = scratch("db3")?;
    let (bag, _) = sample_bags()?.remove(0);
    let replay = |b: &Path, out: &Path| -> Result<String, String> {
        let (ok, stdout, stderr) =
            run_bag(&["replay", &b.to_string_lossy(), "-o", &out.to_string_lossy()])?;
        if !ok {
            return Err(format!("replay of {} failed:\n{stderr}", b.display()));
        }
        Ok(stdout)
    };
    let want = replay(&bag, &dir.join("mcap_out"))?;
    for version in ["8", "9"] {
        let db3 = dir.join(format!("db3_v{version}"));
        let out = Command::new(python())
            .arg(repo_root().join("bags/to_db3.py"))
            .args([bag.as_os_str(), db3.as_os_str()])
            .arg(version)
            .output()
            .map_err(|e| format!("cannot run python: {e}"))?;
        if !out.status.success() {
            return Err(format!(
                "to_db3.py failed: {}",
                String::from_utf8_lossy(&out.stderr)
            ));
        }
        let (ok, info, stderr) = run_bag(&["info", &db3.to_string_lossy()])?;
        if !ok || !info.contains("Storage id:        sqlite3") || !info.contains(".db3") {
            return Err(format!("info of the db3 bag: ok={ok}\n{info}\n{stderr}"));
        }
        let got = replay(&db3, &dir.join(format!("db3_v{version}_out")))?;
        if got != want {
            return Err(format!(
                "v{version}: replay from db3 differs from MCAP:\n--- db3\n{got}--- mcap\n{want}"
            ));
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
    Ok(())
}

/// Copies a bag directory.
fn copy_bag(from: &Path, to: &Path) -> Result<(), String> {
    std::fs::create_dir_all(to).map_err(|e| e.to_string())?;
    for e in std::fs::read_dir(from).map_err(|e| e.to_string())? {
        let p = e.map_err(|e| e.to_string())?.path();
        if let Some(n) = p.file_name() {
            std::fs::copy(&p, to.join(n)).map_err(|e| e.to_string())?;
        }
    }
    Ok(())
}

fn bad_input_reads_what_it_can() -> CaseResult {
    let dir = scratch("bad")?;
    let (bag, _) = sample_bags()?.remove(0);
    let (full, _) = own_counts(&bag)?;
    let full_total: u64 = full.iter().map(|(_, c)| c).sum();

    // Power loss: the .mcap cut at 60 %.
    let cut = dir.join("cut");
    copy_bag(&bag, &cut)?;
    let mcap = std::fs::read_dir(&cut)
        .map_err(|e| e.to_string())?
        .filter_map(Result::ok)
        .map(|e| e.path())
        .find(|p| p.extension().is_some_and(|x| x == "mcap"))
        .ok_or("no .mcap in the sample bag")?;
    let len = std::fs::metadata(&mcap).map_err(|e| e.to_string())?.len();
    let f = std::fs::OpenOptions::new()
        .write(true)
        .open(&mcap)
        .map_err(|e| e.to_string())?;
    f.set_len(len * 6 / 10).map_err(|e| e.to_string())?;
    drop(f);
    let (ok, stdout, stderr) = run_bag(&["info", &cut.to_string_lossy()])?;
    let total: u64 = stdout
        .lines()
        .find_map(|l| l.strip_prefix("Messages:"))
        .and_then(|v| v.trim().parse().ok())
        .unwrap_or(0);
    if !ok || total == 0 || total >= full_total {
        return Err(format!(
            "info of a cut bag: ok={ok}, {total} of {full_total}\n{stdout}\n{stderr}"
        ));
    }
    if !(stdout.contains("ummary") || stderr.contains("ummary") || stdout.contains("runcat")) {
        return Err(format!(
            "info does not say the bag was cut:\n{stdout}\n{stderr}"
        ));
    }
    let out = dir.join("cut_replay");
    let (ok, stdout, stderr) = run_bag(&[
        "replay",
        &cut.to_string_lossy(),
        "-o",
        &out.to_string_lossy(),
    ])?;
    if !ok || !stdout.contains("output /people") || !stderr.contains("truncated") {
        return Err(format!("replay of a cut bag: ok={ok}\n{stdout}\n{stderr}"));
    }

    // No metadata.yaml: read from the .mcap files, said so.
    let nometa = dir.join("nometa");
    copy_bag(&bag, &nometa)?;
    std::fs::remove_file(nometa.join("metadata.yaml")).map_err(|e| e.to_string())?;
    let (ok, stdout, stderr) = run_bag(&["info", &nometa.to_string_lossy()])?;
    if !ok || !stdout.contains(&format!("Messages:          {full_total}")) {
        return Err(format!(
            "info without metadata.yaml: ok={ok}\n{stdout}\n{stderr}"
        ));
    }
    if !(stdout.contains("metadata") || stderr.contains("metadata")) {
        return Err(format!(
            "info does not say metadata.yaml is missing:\n{stdout}\n{stderr}"
        ));
    }

    // A params file with a key no core knows: refused, naming the key, before any output.
    let params = dir.join("bad_params.yaml");
    std::fs::write(
        &params,
        "st_planner:\n  ros__parameters:\n    bogus_weight: 1.0\n",
    )
    .map_err(|e| e.to_string())?;
    let out = dir.join("bad_params_out");
    let (ok, _, stderr) = run_bag(&[
        "replay",
        &bag.to_string_lossy(),
        "-o",
        &out.to_string_lossy(),
        "--params",
        &params.to_string_lossy(),
    ])?;
    if ok || !stderr.contains("bogus_weight") || out.exists() {
        return Err(format!("replay with an unknown param: ok={ok}\n{stderr}"));
    }

    // Not a bag at all: a clear error, exit 1, no panic.
    let junk = dir.join("junk.mcap");
    std::fs::write(&junk, b"this is not an mcap file").map_err(|e| e.to_string())?;
    for args in [
        vec!["info", junk.to_str().unwrap_or_default()],
        vec!["play", junk.to_str().unwrap_or_default(), "--fast"],
        vec![
            "replay",
            junk.to_str().unwrap_or_default(),
            "-o",
            "/nonexistent/x",
        ],
    ] {
        let started = Instant::now();
        let (ok, _, stderr) = run_bag(&args)?;
        if ok || stderr.contains("panicked") || stderr.is_empty() {
            return Err(format!(
                "{args:?}: ok={ok} after {:?}\n{stderr}",
                started.elapsed()
            ));
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
    Ok(())
}
