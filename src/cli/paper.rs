//! `stickslip paper`: regenerates the paper's gallery ([`stickslip::reproduce`]) into a folder.

use clap::Args;
use std::path::Path;
use std::path::PathBuf;
use std::time::Instant;
use stickslip::error::{Error, InvalidInput, Result};
use stickslip::integrate::Method;
use stickslip::reproduce::{regenerate, write_index, TimeDomain};
use stickslip::results::outdir::OutDir;

#[derive(Debug, Clone, Args)]
pub struct PaperArgs {
    /// Output folder for figNN.png (or .svg, .pdf), the CSV data and index.md
    #[arg(long, default_value = "outputs/paper")]
    pub out: PathBuf,
    /// Folder of the case files figNN.toml
    #[arg(long, default_value = "cases")]
    pub cases: PathBuf,
    /// No progress output
    #[arg(long)]
    pub quiet: bool,
    #[command(flatten)]
    pub figure: super::figure::FigureArgs,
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
    // Every case file is read and validated before any figure is computed: a bad one is
    // refused with exit code 2 and nothing written.
    let figure = args.figure.options()?;
    let cases = case_files(&args.cases)?;
    for case in &cases {
        stickslip::case::Problem::from_case(case)?;
    }
    let out = OutDir::open(&args.out)?;
    let t = Instant::now();
    let tanh = TimeDomain {
        method: Method::Smooth,
    };
    let coulomb = TimeDomain {
        method: Method::Coulomb,
    };
    let quiet = args.quiet;
    let entries = regenerate(
        out.staging(),
        &args.cases,
        &tanh,
        &[&tanh, &coulomb],
        &figure,
        &mut |name, s| {
            if !quiet {
                eprintln!("paper: {name} in {s:.1} s");
            }
        },
    )?;
    let total = t.elapsed().as_secs_f64();
    write_index(out.staging(), &entries, total)?;
    out.commit(&[])?;
    if !args.quiet {
        eprintln!(
            "paper: {} figures in {total:.1} s -> {}",
            entries.len(),
            args.out.display()
        );
    }
    Ok(())
}

/// The case files (`*.toml`) of the folder `cases`, sorted; errs where there are none.
fn case_files(cases: &Path) -> Result<Vec<PathBuf>> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(cases)
        .map_err(|e| Error::io(cases, e))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_file() && p.extension().and_then(|e| e.to_str()) == Some("toml"))
        .collect();
    files.sort();
    if files.is_empty() {
        return Err(InvalidInput::new(
            "cases",
            cases.display(),
            "a folder holding the case files figNN.toml (this one has no .toml file)",
        )
        .into());
    }
    Ok(files)
}
