//! The `lifters` command line: see `lifters --help`.

use clap::Parser;

fn main() {
    let cli = lifters::cli::Cli::parse();
    if let Err(e) = lifters::cli::run(cli) {
        // One line, naming the problem; the chain of causes joined with ": ".
        eprintln!("error: {}", format!("{e:#}").replace('\n', " "));
        std::process::exit(2);
    }
}
