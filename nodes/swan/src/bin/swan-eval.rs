//! `swan-eval`: `swan eval` as a binary of its own (see `swan::cli::eval`).

fn main() -> std::process::ExitCode {
    swan::cli::eval::main(std::env::args().skip(1).collect())
}
