//! `swan`: the command-line front door (`swan sim`, `swan bag`, `swan eval`, `swan echo`); see
//! `swan::cli`.

fn main() -> std::process::ExitCode {
    swan::cli::main(std::env::args().skip(1).collect())
}
