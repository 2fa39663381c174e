//! The ROS 2 launch files (`launch_py/`), checked without ROS 2: every executable a launch file
//! names is a binary of this crate (or an explicitly pending one), every params file exists,
//! and each node accepts its params files and overrides (`--check-params`). The launch files
//! are read statically by `launch_py/check_launch_files.py` (system `python3`, `ast` only).

use std::path::{Path, PathBuf};
use std::process::Command;

/// Binaries a launch file may name before they are built (launch_py/README.md lists them);
/// none at present.
const PENDING: &[&str] = &[];

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn bin(name: &str) -> Option<PathBuf> {
    let exe = std::env::current_exe().ok()?;
    let p = exe.parent()?.parent()?.join(name);
    p.is_file().then_some(p)
}

#[derive(Debug)]
struct Entry {
    launch_file: String,
    executable: String,
    params: Vec<String>,
    overrides: Vec<(String, String)>,
}

fn scan(files: &[&Path]) -> Result<Vec<Entry>, String> {
    let out = Command::new("python3")
        .arg(repo().join("launch_py/check_launch_files.py"))
        .args(files)
        .output()
        .map_err(|e| format!("cannot run python3 (needed to read the launch files): {e}"))?;
    if !out.status.success() {
        return Err(String::from_utf8_lossy(&out.stderr).into_owned());
    }
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| {
            let v: serde_yaml_ng::Value =
                serde_yaml_ng::from_str(l).map_err(|e| format!("{l}: {e}"))?;
            let s = |k: &str| v[k].as_str().unwrap_or_default().to_string();
            Ok(Entry {
                launch_file: s("launch_file"),
                executable: s("executable"),
                params: v["params"]
                    .as_sequence()
                    .into_iter()
                    .flatten()
                    .filter_map(|p| p.as_str().map(String::from))
                    .collect(),
                overrides: v["overrides"]
                    .as_mapping()
                    .into_iter()
                    .flatten()
                    .filter_map(|(k, v)| Some((k.as_str()?.to_string(), v.as_str()?.to_string())))
                    .collect(),
            })
        })
        .collect()
}

fn check_params(
    program: &Path,
    params: &[PathBuf],
    overrides: &[(String, String)],
) -> Result<(), String> {
    let mut cmd = Command::new(program);
    cmd.arg("--check-params").arg("--ros-args");
    for p in params {
        cmd.arg("--params-file").arg(p);
    }
    for (k, v) in overrides {
        cmd.arg("-p").arg(format!("{k}:={v}"));
    }
    let out = cmd
        .current_dir(repo())
        .output()
        .map_err(|e| e.to_string())?;
    if out.status.success() {
        Ok(())
    } else {
        Err(format!(
            "{} --check-params: {}{}",
            program.display(),
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        ))
    }
}

#[test]
fn every_launch_file_names_real_binaries_params_and_keys() {
    let entries = scan(&[]).expect("launch files readable statically");
    let files: std::collections::BTreeSet<_> =
        entries.iter().map(|e| e.launch_file.as_str()).collect();
    for f in [
        "sim.launch.py",
        "robot.launch.py",
        "nuc.launch.py",
        "orin.launch.py",
    ] {
        assert!(
            files.contains(f),
            "{f} missing or starts no node: {files:?}"
        );
    }
    let readme =
        std::fs::read_to_string(repo().join("launch_py/README.md")).expect("launch_py/README.md");
    let mut problems = Vec::new();
    for e in &entries {
        let params: Vec<PathBuf> = e
            .params
            .iter()
            .map(|p| repo().join("params").join(p))
            .collect();
        for p in &params {
            if !p.is_file() {
                problems.push(format!(
                    "{}: {}: no params file {}",
                    e.launch_file,
                    e.executable,
                    p.display()
                ));
            }
        }
        if PENDING.contains(&e.executable.as_str()) {
            if !readme.contains(&format!("`{}`", e.executable)) {
                problems.push(format!(
                    "pending binary {} is not documented in launch_py/README.md",
                    e.executable
                ));
            }
            continue;
        }
        let Some(program) = bin(&e.executable) else {
            problems.push(format!(
                "{}: no binary `{}` in this crate",
                e.launch_file, e.executable
            ));
            continue;
        };
        if let Err(m) = check_params(&program, &params, &e.overrides) {
            problems.push(format!("{}: {m}", e.launch_file));
        }
    }
    // The split covers the whole robot stack: the NUC and the Orin together start what
    // robot.launch.py starts.
    let names = |f: &str| {
        let mut v: Vec<_> = entries
            .iter()
            .filter(|e| e.launch_file == f)
            .map(|e| e.executable.clone())
            .collect();
        v.sort();
        v
    };
    let mut split = [names("nuc.launch.py"), names("orin.launch.py")].concat();
    split.sort();
    assert_eq!(
        split,
        names("robot.launch.py"),
        "nuc + orin differ from robot.launch.py"
    );
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}

#[test]
fn robot_yaml_sections_are_nodes_this_crate_builds() {
    let text =
        std::fs::read_to_string(repo().join("params/robot.yaml")).expect("params/robot.yaml");
    let doc: serde_yaml_ng::Value = serde_yaml_ng::from_str(&text).expect("robot.yaml is YAML");
    for (k, _) in doc.as_mapping().expect("a map of sections") {
        let k = k.as_str().expect("section names are strings");
        if k == "/**" || k == "lidar_mounts" {
            continue;
        }
        let program = bin(k)
            .unwrap_or_else(|| panic!("robot.yaml section `{k}` is not a binary of this crate"));
        // As the launch files pass it: after the node's own file (route_planner's map is an argument).
        let map = [(
            "map_file".to_string(),
            "params/maps/test3_indoor.yaml".to_string(),
        )];
        let overrides: &[(String, String)] = if k == "route_planner" { &map } else { &[] };
        check_params(
            &program,
            &[
                repo().join(format!("params/{k}.yaml")),
                repo().join("params/robot.yaml"),
            ],
            overrides,
        )
        .expect("robot.yaml accepted");
    }
    let mounts = &doc["lidar_mounts"]["ros__parameters"]["lidars"];
    for frame in ["laser_front", "laser_rear"] {
        for key in ["x_m", "y_m", "z_m", "yaw_rad"] {
            assert!(
                mounts[frame][key].as_f64().is_some(),
                "lidar_mounts {frame}.{key}"
            );
        }
    }
    // The paper's real-robot speed threshold.
    assert_eq!(
        doc["st_planner"]["ros__parameters"]["planner"]["v_th_mps"].as_f64(),
        Some(0.6)
    );
}

/// The checks can fail: a launch file with a computed executable is refused by the reader,
/// and a misspelt key is refused by the node.
#[test]
fn the_checks_catch_bad_launch_files_and_keys() {
    let dir = std::env::temp_dir().join(format!("swan-launch-check-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let bad = dir.join("bad.launch.py");
    std::fs::write(
        &bad,
        "from launch.actions import DeclareLaunchArgument\ndef generate_launch_description():\n    DeclareLaunchArgument('bin_dir', default_value='x', description='d')\n    name = 'leg' + '_tracker'\n    return [swan_node(name, params=['leg_tracker.yaml'])]\n",
    )
    .expect("write");
    let e = scan(&[&bad]).expect_err("computed executable");
    assert!(e.contains("literal executable"), "{e}");
    let typo = dir.join("typo.yaml");
    std::fs::write(
        &typo,
        "st_planner:\n  ros__parameters:\n    planner:\n      v_th_mps_: 0.6\n",
    )
    .expect("write");
    let program = bin("st_planner").expect("st_planner built");
    let e = check_params(&program, &[typo], &[]).expect_err("typo");
    assert!(e.contains("v_th_mps_"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}
