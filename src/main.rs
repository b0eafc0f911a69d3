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
            ExitCode::from(exit_code(&e))
        }
    }
}

/// The exit codes of the README: 2 the input or the output folder was refused before any work,
/// 3 the run completed (its results are written) but no point converged, 1 a failure while
/// working.
fn exit_code(e: &anyhow::Error) -> u8 {
    use stickslip::Error;
    match e.downcast_ref::<Error>() {
        Some(
            Error::Invalid(_)
            | Error::CaseFile { .. }
            | Error::OutputPath { .. }
            | Error::OutputBusy { .. },
        ) => 2,
        Some(Error::NothingConverged { .. }) => 3,
        _ => 1,
    }
}
