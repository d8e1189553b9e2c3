//! Project automation: `cargo xtask reproduce` regenerates the reference results, `cargo xtask bench` runs the benchmarks.
#![allow(clippy::print_stdout, clippy::print_stderr)] // a command-line tool talks to its user

use std::process::ExitCode;

const USAGE: &str = "usage: cargo xtask <command>

commands:
  reproduce [--check]   regenerate docs/reproduction/ (with --check: compare instead of writing)
  help                  this message";

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let result = match args.first().map(String::as_str) {
        Some("reproduce") => Err("reproduce: not implemented yet".to_owned()),
        Some("help") | Some("--help") | Some("-h") | None => {
            println!("{USAGE}");
            Ok(())
        }
        Some(other) => Err(format!("unknown command {other:?}\n\n{USAGE}")),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(message) => {
            eprintln!("xtask: {message}");
            ExitCode::FAILURE
        }
    }
}
