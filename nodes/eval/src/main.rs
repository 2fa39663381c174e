//! `swan-eval`: see [`swan_eval::cli::USAGE`].

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let Some(parsed) = swan_eval::cli::parse(&args)? else {
        print!("{}", swan_eval::cli::USAGE);
        return Ok(());
    };
    let command_line = std::iter::once("swan-eval".to_string())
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
}
