//! `swan-perception`: `swan perception` as a binary of its own (see `swan::cli::perception`).

fn main() -> std::process::ExitCode {
    swan::cli::perception::main(std::env::args().skip(1).collect())
}
