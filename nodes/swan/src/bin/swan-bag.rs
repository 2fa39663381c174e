//! `swan-bag`: `swan bag` as a binary of its own (see `swan::cli::bag`).

fn main() -> std::process::ExitCode {
    swan::cli::bag::main(std::env::args().skip(1).collect())
}
