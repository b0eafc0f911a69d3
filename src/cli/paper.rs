//! `stickslip paper`: regenerates the paper's gallery ([`stickslip::reproduce`]) into a folder.

use clap::Args;
use std::path::PathBuf;
use std::time::Instant;
use stickslip::error::{InvalidInput, Result};
use stickslip::integrate::Method;
use stickslip::reproduce::{regenerate, write_index, TimeDomain};

#[derive(Debug, Clone, Args)]
pub struct PaperArgs {
    /// Output folder for figNN.png, the CSV data and index.md
    #[arg(long, default_value = "outputs/paper")]
    pub out: PathBuf,
    /// Folder of the case files figNN.toml
    #[arg(long, default_value = "cases")]
    pub cases: PathBuf,
    /// No progress output
    #[arg(long)]
    pub quiet: bool,
}

/// Runs `stickslip paper`.
pub fn run(args: &PaperArgs) -> Result<()> {
    if !args.cases.is_dir() {
        return Err(InvalidInput::new(
            "cases",
            args.cases.display(),
            "a folder holding the case files figNN.toml",
        )
        .into());
    }
    let t = Instant::now();
    let tanh = TimeDomain {
        method: Method::Smooth,
    };
    let coulomb = TimeDomain {
        method: Method::Coulomb,
    };
    let quiet = args.quiet;
    let entries = regenerate(
        &args.out,
        &args.cases,
        &tanh,
        &[&tanh, &coulomb],
        &mut |name, s| {
            if !quiet {
                eprintln!("paper: {name} in {s:.1} s");
            }
        },
    )?;
    let total = t.elapsed().as_secs_f64();
    write_index(&args.out, &entries, total)?;
    if !args.quiet {
        eprintln!(
            "paper: {} figures in {total:.1} s -> {}",
            entries.len(),
            args.out.display()
        );
    }
    Ok(())
}
