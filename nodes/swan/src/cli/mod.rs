//! The `swan` command: one file per command. `swan <command> [args]` runs the command in this
//! process; each command is also its own binary (`swan-sim`, `swan-bag`, `swan-eval`,
//! `swan_echo`), for scripts and launch files that name one.

pub mod bag;
pub mod echo;
pub mod eval;
pub mod sim;

use std::process::ExitCode;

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
        "echo",
        "print a topic's messages, one line each (like ros2 topic echo)",
        echo::main,
    ),
];

/// `swan`'s usage.
pub fn usage() -> String {
    let mut s = String::from("usage: swan <command> [args...]\n\ncommands:\n");
    for (name, what, _) in COMMANDS {
        s.push_str(&format!("  {name:<6} {what}\n"));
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
    match COMMANDS.iter().find(|(name, _, _)| name == cmd) {
        Some((_, _, run)) => run(rest.to_vec()),
        None => {
            eprintln!("swan: no command `{cmd}`\n\n{}", usage());
            ExitCode::from(64)
        }
    }
}
