//! `swan eval` (also `swan-eval`): the evaluation protocol on the in-process stack. The
//! protocol, its arguments and its results directory are `swan_eval::cli`'s, so its tests go
//! through this very code path.

use std::process::ExitCode;

/// `swan eval ARGS...`: the exit status.
pub fn main(args: Vec<String>) -> ExitCode {
    swan_ros::main("swan eval", || {
        let Some(parsed) = swan_eval::cli::parse(&args)? else {
            print!("{}", swan_eval::cli::USAGE);
            return Ok(());
        };
        let command_line = std::iter::once("swan eval".to_string())
            .chain(args.iter().cloned())
            .collect::<Vec<_>>()
            .join(" ");
        let out = swan_eval::cli::run(&parsed, &command_line)?;
        println!(
            "{} runs in {:.1} s; results in {}",
            out.records.len(),
            out.wall_s,
            parsed.out.display()
        );
        Ok(())
    })
}
