//! `umr map bench` without building the `umr` binary: only this crate, so a release build is
//! quick. `cargo run --release -p umr-map --example bench -- [FILE] [--queries N] [--repeats N]`

use std::path::PathBuf;
use std::process::ExitCode;

use umr_map::bench::{run, BenchOptions};

fn main() -> ExitCode {
    let mut file = PathBuf::from(umr_map::office::DEFAULT_MAP);
    let mut opts = BenchOptions::default();
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        let mut number = |name: &str| -> Option<usize> {
            let v = args.next().and_then(|v| v.parse().ok());
            if v.is_none() {
                eprintln!("{name} needs a number");
            }
            v
        };
        match a.as_str() {
            "--queries" => match number("--queries") {
                Some(n) => opts.queries = n,
                None => return ExitCode::from(2),
            },
            "--repeats" => match number("--repeats") {
                Some(n) => opts.repeats = n,
                None => return ExitCode::from(2),
            },
            "--reference-queries" => match number("--reference-queries") {
                Some(n) => opts.reference_queries = n,
                None => return ExitCode::from(2),
            },
            other if !other.starts_with('-') => file = PathBuf::from(other),
            other => {
                eprintln!("unknown option {other:?}");
                return ExitCode::from(2);
            }
        }
    }
    match run(&file, &opts) {
        Ok(report) => {
            print!("{report}");
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
