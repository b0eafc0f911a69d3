//! The `stickslip` binary: parse, run, map errors to exit codes.

mod cli;

use clap::Parser;
use cli::{run, Cli};
use std::process::ExitCode;

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(&cli).map_err(anyhow::Error::from) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("stickslip: error: {e:#}");
            // 2: the input was refused before any work; 1: a failure while working.
            match e.downcast_ref::<stickslip::Error>() {
                Some(stickslip::Error::Invalid(_)) | Some(stickslip::Error::CaseFile { .. }) => {
                    ExitCode::from(2)
                }
                _ => ExitCode::from(1),
            }
        }
    }
}
