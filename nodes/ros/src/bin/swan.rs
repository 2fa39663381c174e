//! `swan`: the command-line front door. `swan <command> [args]` runs `swan-<command>` from the
//! directory `swan` itself is in (then from `PATH`), as git does with its subcommands: each
//! command is its own binary with its own options, so a failing or slow command never weighs
//! on the others, and new commands need no change here.
//!
//! `swan sim ...` (the stack against the simulator), `swan bag record|play|info|replay ...`,
//! `swan eval ...`; `swan help` lists the commands installed.

use std::ffi::OsString;
use std::os::unix::process::CommandExt as _;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode};

const KNOWN: &[(&str, &str)] = &[
    ("sim", "run the whole stack against the headless simulator"),
    (
        "bag",
        "record, play, inspect and replay rosbag2 (MCAP) bags",
    ),
    (
        "eval",
        "run the evaluation protocol in-process and write the results table",
    ),
];

fn own_dir() -> Option<PathBuf> {
    std::env::current_exe()
        .ok()
        .and_then(|p| p.parent().map(Path::to_path_buf))
}

/// Where `swan-<name>` lives: beside this binary, else on `PATH`.
fn find(name: &str) -> Option<PathBuf> {
    let file = format!("swan-{name}");
    let beside = own_dir().map(|d| d.join(&file)).filter(|p| p.is_file());
    beside.or_else(|| {
        std::env::var_os("PATH").and_then(|path| {
            std::env::split_paths(&path)
                .map(|d| d.join(&file))
                .find(|p| p.is_file())
        })
    })
}

fn usage() -> String {
    let mut s = String::from("usage: swan <command> [args...]\n\ncommands:\n");
    for (name, what) in KNOWN {
        let state = if find(name).is_some() {
            ""
        } else {
            "  (not built yet)"
        };
        s.push_str(&format!("  {name:<6} {what}{state}\n"));
    }
    s.push_str("\n`swan <command> --help` shows a command's options.");
    s
}

fn main() -> ExitCode {
    let mut args = std::env::args_os().skip(1);
    let Some(cmd) = args.next() else {
        eprintln!("{}", usage());
        return ExitCode::from(64);
    };
    let cmd = cmd.to_string_lossy().into_owned();
    if matches!(cmd.as_str(), "help" | "-h" | "--help") {
        println!("{}", usage());
        return ExitCode::SUCCESS;
    }
    if cmd.starts_with('-') || cmd.contains('/') {
        eprintln!("swan: `{cmd}` is not a command\n\n{}", usage());
        return ExitCode::from(64);
    }
    let Some(program) = find(&cmd) else {
        eprintln!(
            "swan: no command `{cmd}` (no swan-{cmd} beside swan or on PATH)\n\n{}",
            usage()
        );
        return ExitCode::from(64);
    };
    let rest: Vec<OsString> = args.collect();
    // exec replaces this process, so signals (Ctrl-C) and the exit status are the command's own.
    let err = Command::new(&program).args(rest).exec();
    eprintln!("swan: cannot run {}: {err}", program.display());
    ExitCode::from(126)
}
