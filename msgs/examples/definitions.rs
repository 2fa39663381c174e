//! Prints the MCAP `ros2msg` definition of each type named on the command line (as
//! `pkg/msg/Type` or `pkg/Type`), or the list of known types with none:
//!   cargo run -p swan-msgs --example definitions -- swan_msgs/msg/PlannerWeights

use std::process::ExitCode;

fn main() -> ExitCode {
    let names: Vec<String> = std::env::args().skip(1).collect();
    if names.is_empty() {
        for name in swan_msgs::all_type_names() {
            println!("{name}");
        }
        return ExitCode::SUCCESS;
    }
    let mut status = ExitCode::SUCCESS;
    for name in names {
        match swan_msgs::defs::full_definition(&name.replace("/msg/", "/")) {
            Ok(text) => print!("{text}"),
            Err(e) => {
                eprintln!("{e}");
                status = ExitCode::FAILURE;
            }
        }
    }
    status
}
