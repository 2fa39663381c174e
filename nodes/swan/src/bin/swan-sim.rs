//! `swan-sim`: `swan sim` as a binary of its own (see `swan::cli::sim`).

fn main() -> std::process::ExitCode {
    swan::cli::sim::main(std::env::args().skip(1).collect())
}
