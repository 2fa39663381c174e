//! The node binaries' command line without the network: `--check-params` and `--dump-params`
//! (what launch-file tests call), and their exit codes.

use std::process::{Command, Output};

fn run(bin: &str, args: &[&str]) -> Output {
    Command::new(bin)
        .args(args)
        // Should a binary wrongly go on to the network, its traffic stays on loopback.
        .env("SWAN_DDS_INTERFACES", "127.0.0.1")
        .output()
        .expect("run the binary")
}

fn text(o: &Output) -> (String, String) {
    (
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

const TALKER: &str = env!("CARGO_BIN_EXE_swan_talker");
const CLOCK: &str = env!("CARGO_BIN_EXE_swan_clock");
const ECHO: &str = env!("CARGO_BIN_EXE_swan_echo");

#[test]
fn check_params_accepts_the_defaults() {
    for bin in [TALKER, CLOCK, ECHO] {
        let o = run(bin, &["--check-params"]);
        let (out, err) = text(&o);
        assert_eq!(o.status.code(), Some(0), "{bin}: {out} {err}");
        assert!(out.starts_with("OK"), "{out}");
    }
}

#[test]
fn check_params_names_file_key_value_and_range() {
    let dir = std::env::temp_dir().join(format!("swan-ros-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("mkdir");
    let file = dir.join("talker.yaml");
    std::fs::write(
        &file,
        "/**:\n  ros__parameters:\n    use_sim_time: false\nswan_talker:\n  ros__parameters:\n    rate_hzz: 20.0\n",
    )
    .expect("write");
    let f = file.to_string_lossy().into_owned();
    let o = run(
        TALKER,
        &["--check-params", "--ros-args", "--params-file", &f],
    );
    let (_, err) = text(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("talker.yaml") && err.contains("rate_hzz") && err.contains("rate_hz"),
        "{err}"
    );

    let o = run(
        TALKER,
        &["--check-params", "--ros-args", "-p", "rate_hz:=-3.0"],
    );
    let (_, err) = text(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("rate_hz") && err.contains("-3") && err.contains("[0.01, 1000]"),
        "{err}"
    );

    let o = run(TALKER, &["--check-params", "--ros-args", "-p", "qos:=fast"]);
    let (_, err) = text(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("qos") && err.contains("latched"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn dump_params_round_trips_through_a_params_file() {
    let o = run(
        CLOCK,
        &[
            "--dump-params",
            "--ros-args",
            "-p",
            "speed:=4.5",
            "-r",
            "__node:=sim_clock",
        ],
    );
    let (out, err) = text(&o);
    assert_eq!(o.status.code(), Some(0), "{err}");
    assert!(
        out.contains("sim_clock:") && out.contains("speed: 4.5"),
        "{out}"
    );
    let dir = std::env::temp_dir().join(format!("swan-ros-dump-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("mkdir");
    let file = dir.join("clock.yaml");
    std::fs::write(&file, &out).expect("write");
    let f = file.to_string_lossy().into_owned();
    let o = run(
        CLOCK,
        &[
            "--check-params",
            "--ros-args",
            "--params-file",
            &f,
            "-r",
            "__node:=sim_clock",
        ],
    );
    assert_eq!(o.status.code(), Some(0), "{:?}", text(&o));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_arguments_fail_fast_with_a_message() {
    let o = run(TALKER, &["--ros-args", "-p"]);
    let (_, err) = text(&o);
    assert_eq!(o.status.code(), Some(1));
    assert!(err.contains("-p") && err.contains("needs a value"), "{err}");
    let o = run(ECHO, &["/scan"]);
    let (_, err) = text(&o);
    assert_eq!(o.status.code(), Some(1));
    assert!(err.contains("expected TOPIC and TYPE"), "{err}");
    let o = run(ECHO, &["/scan", "std_msgs/Bool"]);
    let (_, err) = text(&o);
    assert!(
        err.contains("unknown type") && err.contains("sensor_msgs/LaserScan"),
        "{err}"
    );
}

/// `swan sim` loads every node's params the way the node will before it starts any: a bad
/// key fails at once, naming the node, the file and the key, and nothing is written.
#[test]
fn sim_checks_every_nodes_params_before_it_starts_one() {
    let dir = std::env::temp_dir().join(format!("swan-cli-sim-params-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("mkdir");
    let file = dir.join("mine.yaml");
    std::fs::write(
        &file,
        "traj_tracker:\n  ros__parameters:\n    no_such_key: 1\n",
    )
    .expect("write");
    let out = dir.join("out");
    let o = run(
        env!("CARGO_BIN_EXE_swan"),
        &[
            "sim",
            "--runs",
            "1",
            "--no-bag",
            "--params",
            &file.to_string_lossy(),
            "--out",
            &out.to_string_lossy(),
        ],
    );
    let (_, err) = text(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("traj_tracker") && err.contains("mine.yaml") && err.contains("no_such_key"),
        "{err}"
    );
    assert_eq!(err.matches("no_such_key").count(), 1, "said once: {err}");
    assert!(!out.exists(), "nothing written before the check");
    let _ = std::fs::remove_dir_all(&dir);
}
