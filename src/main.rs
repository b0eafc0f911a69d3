//! The `stickslip` binary: parse, run, map errors to exit codes.

mod cli;

use clap::Parser;
use cli::{run, Cli};
use std::process::ExitCode;

fn main() -> ExitCode {
    private_runtime_dir();
    let cli = Cli::parse();
    match run(&cli).map_err(anyhow::Error::from) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            // Every message of the library already says its cause: `{e}`, not the chain again.
            eprintln!("stickslip: error: {e}");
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
            | Error::ResultFile { .. }
            | Error::OutputPath { .. }
            | Error::OutputBusy { .. }
            | Error::TooLarge { .. },
        ) => 2,
        Some(Error::NothingConverged { .. }) => 3,
        _ => 1,
    }
}

/// Where `XDG_RUNTIME_DIR` is unset, sets it to a private folder (`/tmp/stickslip-runtime-UID`,
/// mode 0700, ours) before wgpu starts: Mesa's drivers print "XDG_RUNTIME_DIR is invalid or not
/// set" on stderr otherwise, into the output of successful runs. Nothing is set where that
/// folder is not ours and private.
fn private_runtime_dir() {
    use std::os::unix::fs::{DirBuilderExt, MetadataExt, PermissionsExt};
    if std::env::var_os("XDG_RUNTIME_DIR").is_some() {
        return;
    }
    // SAFETY: getuid has no preconditions.
    let uid = unsafe { libc::getuid() };
    let dir = std::env::temp_dir().join(format!("stickslip-runtime-{uid}"));
    let _ = std::fs::DirBuilder::new().mode(0o700).create(&dir);
    let private = std::fs::symlink_metadata(&dir)
        .is_ok_and(|m| m.is_dir() && m.uid() == uid && m.permissions().mode() & 0o077 == 0);
    if private {
        // Single-threaded here: nothing else reads the environment yet.
        std::env::set_var("XDG_RUNTIME_DIR", &dir);
    }
}
