//! The `swan` front door: lists its commands, refuses unknown ones, and hands a command's
//! arguments, output and exit status through to `swan-<command>`.

use std::os::unix::fs::PermissionsExt as _;
use std::path::PathBuf;
use std::process::Command;

fn swan() -> Command {
    Command::new(env!("CARGO_BIN_EXE_swan"))
}

#[test]
fn help_lists_the_commands() {
    let out = swan().arg("help").output().expect("runs");
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    for cmd in ["sim", "bag", "eval"] {
        assert!(text.contains(&format!("  {cmd} ")), "{text}");
    }
}

#[test]
fn no_or_unknown_command_is_a_usage_error() {
    let out = swan().output().expect("runs");
    assert_eq!(out.status.code(), Some(64));
    let out = swan().arg("frobnicate").output().expect("runs");
    assert_eq!(out.status.code(), Some(64));
    assert!(String::from_utf8_lossy(&out.stderr).contains("no command `frobnicate`"));
    let out = swan().arg("../etc").output().expect("runs");
    assert_eq!(out.status.code(), Some(64));
}

#[test]
fn dispatches_to_swan_dash_command_on_path_with_args_and_status() {
    let dir = std::env::temp_dir().join(format!("swan-cli-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("mkdir");
    let script: PathBuf = dir.join("swan-probe");
    std::fs::write(&script, "#!/bin/sh\necho \"probe got: $*\"\nexit 7\n").expect("write");
    std::fs::set_permissions(&script, std::fs::Permissions::from_mode(0o755)).expect("chmod");
    let path = format!(
        "{}:{}",
        dir.display(),
        std::env::var("PATH").unwrap_or_default()
    );
    let out = swan()
        .args(["probe", "--runs", "3", "a b"])
        .env("PATH", path)
        .output()
        .expect("runs");
    assert_eq!(out.status.code(), Some(7));
    assert_eq!(
        String::from_utf8_lossy(&out.stdout).trim(),
        "probe got: --runs 3 a b"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
