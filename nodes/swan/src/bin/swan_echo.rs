//! `swan_echo`: `swan echo` as a binary of its own (see `swan::cli::echo`).

fn main() -> std::process::ExitCode {
    swan::cli::echo::main(std::env::args().skip(1).collect())
}
