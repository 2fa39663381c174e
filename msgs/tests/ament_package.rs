//! The ament package files list exactly the messages in `msg/`, and declare every package
//! those messages use: a message added to `msg/` but not to CMakeLists.txt would build here
//! and be missing for ROS 2 users.

use std::collections::BTreeSet;
use std::path::Path;

fn manifest_dir() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn msg_files() -> BTreeSet<String> {
    std::fs::read_dir(manifest_dir().join("msg"))
        .expect("msg/ exists")
        .map(|entry| {
            entry
                .expect("readable entry")
                .file_name()
                .to_string_lossy()
                .into_owned()
        })
        .filter(|name| name.ends_with(".msg"))
        .collect()
}

#[test]
fn cmakelists_generates_every_msg_file() {
    let cmake = std::fs::read_to_string(manifest_dir().join("CMakeLists.txt")).expect("CMakeLists");
    let listed: BTreeSet<String> = cmake
        .split('"')
        .filter_map(|part| part.strip_prefix("msg/"))
        .map(str::to_string)
        .collect();
    assert_eq!(listed, msg_files());
}

#[test]
fn every_package_the_messages_use_is_a_dependency() {
    let cmake = std::fs::read_to_string(manifest_dir().join("CMakeLists.txt")).expect("CMakeLists");
    let package_xml =
        std::fs::read_to_string(manifest_dir().join("package.xml")).expect("package.xml");
    let mut used = BTreeSet::new();
    for name in msg_files() {
        let stem = name.trim_end_matches(".msg");
        let text = swan_msgs::defs::own_text(&format!("swan_msgs/{stem}")).expect("in the table");
        for line in text.lines() {
            if let Some((package, _)) = line.split_once('/') {
                used.insert(package.to_string());
            }
        }
    }
    used.remove("swan_msgs");
    assert!(!used.is_empty());
    for package in used {
        assert!(
            package_xml.contains(&format!("<depend>{package}</depend>")),
            "package.xml lacks <depend>{package}</depend>"
        );
        assert!(
            cmake.contains(&format!("find_package({package} REQUIRED)")),
            "CMakeLists.txt lacks find_package({package} REQUIRED)"
        );
        let deps = cmake
            .split("DEPENDENCIES")
            .nth(1)
            .expect("DEPENDENCIES clause");
        assert!(deps.split(')').next().is_some_and(|d| d.contains(&package)));
    }
}

/// The .msg files go through ROS 2's own parser and msg-to-IDL step (rosidl_adapter, from
/// the test virtual environment: `tools/python-env.sh`), with the field and constant counts
/// our definition table reads from the same files.
#[test]
fn rosidl_accepts_every_msg_file() {
    let python = std::env::var_os("SWAN_PYTHON")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|| {
            let venv = std::env::var_os("SWAN_VENV")
                .map(std::path::PathBuf::from)
                .unwrap_or_else(|| {
                    Path::new(&std::env::var_os("HOME").expect("HOME or SWAN_PYTHON"))
                        .join(".cache/swan/venv")
                });
            venv.join("bin/python")
        });
    assert!(
        python.exists(),
        "the test Python {} does not exist: run `tools/python-env.sh` or set SWAN_PYTHON",
        python.display()
    );
    let output = std::process::Command::new(&python)
        .arg(manifest_dir().join("tests/python/rosidl_check.py"))
        .arg(manifest_dir().join("msg"))
        .output()
        .expect("python runs");
    assert!(
        output.status.success(),
        "rosidl rejected a .msg file:\n{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let stdout = String::from_utf8_lossy(&output.stdout);
    let mut checked = BTreeSet::new();
    for line in stdout.lines().filter_map(|l| l.strip_prefix("CHECKED ")) {
        let parts: Vec<&str> = line.split_whitespace().collect();
        let [name, fields, constants] = parts[..] else {
            panic!("unexpected rosidl_check line `{line}`");
        };
        let text = swan_msgs::defs::own_text(&format!("swan_msgs/{name}")).expect("in the table");
        let ours_constants = text.lines().filter(|l| l.contains('=')).count();
        let ours_fields = text.lines().count() - ours_constants;
        assert_eq!(
            (
                fields.parse::<usize>().ok(),
                constants.parse::<usize>().ok()
            ),
            (Some(ours_fields), Some(ours_constants)),
            "{name}: rosidl and the definition table disagree"
        );
        checked.insert(format!("{name}.msg"));
    }
    assert_eq!(checked, msg_files());
}
