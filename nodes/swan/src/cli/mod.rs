//! The `swan` command: one file per command. `swan <command> [args]` runs the command in this
//! process; each command is also its own binary (`swan-sim`, `swan-bag`, `swan-eval`,
//! `swan_echo`), for scripts and launch files that name one. Any other `swan <name>` runs
//! `swan-<name>` from `PATH`, as git runs its external commands, so tools can add commands.

pub mod bag;
pub mod echo;
pub mod eval;
pub mod perception;
pub mod sim;

use std::process::ExitCode;

#[cfg(unix)]
use std::os::unix::process::ExitStatusExt as _;

/// A command's entry point: its arguments in, its exit status out.
pub type Command = fn(Vec<String>) -> ExitCode;

/// The commands: name, what it does, its entry point.
pub const COMMANDS: &[(&str, &str, Command)] = &[
    (
        "sim",
        "run the whole stack against the headless simulator (DDS, every node its own process)",
        sim::main,
    ),
    (
        "bag",
        "record, play, inspect and replay rosbag2 (MCAP) bags",
        bag::main,
    ),
    (
        "eval",
        "run the evaluation protocol on the in-process stack and write the results",
        eval::main,
    ),
    (
        "perception",
        "the leg tracker on recorded, labelled scans (recall, precision, CLEAR-MOT)",
        perception::main,
    ),
    (
        "echo",
        "print a topic's messages, one line each (like ros2 topic echo)",
        echo::main,
    ),
];

/// `swan`'s usage.
pub fn usage() -> String {
    let mut s = String::from("usage: swan <command> [args...]\n\ncommands:\n");
    for (name, what, _) in COMMANDS {
        s.push_str(&format!("  {name:<10} {what}\n"));
    }
    s.push_str("\n`swan <command> --help` shows a command's options.");
    s
}

/// `swan ARGS...` (the arguments after the program's name): the exit status.
pub fn main(args: Vec<String>) -> ExitCode {
    let Some((cmd, rest)) = args.split_first() else {
        eprintln!("{}", usage());
        return ExitCode::from(64);
    };
    if matches!(cmd.as_str(), "help" | "-h" | "--help") {
        println!("{}", usage());
        return ExitCode::SUCCESS;
    }
    if let Some((_, _, run)) = COMMANDS.iter().find(|(name, _, _)| name == cmd) {
        return run(rest.to_vec());
    }
    match external(cmd) {
        Some(program) => run_external(&program, rest),
        None => {
            eprintln!("swan: no command `{cmd}`\n\n{}", usage());
            ExitCode::from(64)
        }
    }
}

/// `swan-<cmd>` on `PATH`, for a name that is a plain word (never a path).
fn external(cmd: &str) -> Option<std::path::PathBuf> {
    let plain = !cmd.is_empty()
        && cmd
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_');
    if !plain {
        return None;
    }
    let name = format!("swan-{cmd}");
    std::env::split_paths(&std::env::var_os("PATH")?)
        .map(|dir| dir.join(&name))
        .find(|p| p.is_file())
}

/// Runs an external command with the rest of the arguments; its exit status is ours.
fn run_external(program: &std::path::Path, args: &[String]) -> ExitCode {
    match std::process::Command::new(program).args(args).status() {
        Ok(status) => match status.code() {
            Some(c) => ExitCode::from(u8::try_from(c).unwrap_or(1)),
            // Killed by a signal: the shell's convention, 128 + the signal.
            None => {
                #[cfg(unix)]
                let code = status.signal().map_or(1, |s| 128 + s);
                #[cfg(not(unix))]
                let code = 1;
                ExitCode::from(u8::try_from(code).unwrap_or(1))
            }
        },
        Err(e) => {
            eprintln!("swan: cannot run {}: {e}", program.display());
            ExitCode::from(1)
        }
    }
}
