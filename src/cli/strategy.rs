//! `--strategy` for `stickslip sweep`: the library's [`Strategy`] as a command-line value, and
//! what each strategy writes and says besides sweep.csv.

use std::path::Path;
use stickslip::error::Result;
use stickslip::results::write::write_json;
use stickslip::sweep::strategy::{Strategy, StrategyReport};

/// How `stickslip sweep` solves its grid.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum StrategyArg {
    /// One point after the other.
    #[default]
    #[value(help = "one point after the other")]
    Sequential,
    /// A coarse continuation, then every fine point in batches.
    #[value(help = "a coarse continuation, then every fine point in batches")]
    CoarseFine,
    /// The grid cut into segments that run on all cores.
    #[value(
        help = "the grid cut into segments that run on all cores, each the sequential continuation"
    )]
    Segments,
}

impl From<StrategyArg> for Strategy {
    fn from(arg: StrategyArg) -> Strategy {
        match arg {
            StrategyArg::Sequential => Strategy::Sequential,
            StrategyArg::CoarseFine => Strategy::CoarseFine,
            StrategyArg::Segments => Strategy::Segments,
        }
    }
}

/// Writes DIR/segments.json or DIR/coarse_fine.json, and names the Ω intervals with more than
/// one solution on stderr (unless `quiet`).
pub fn write_report(report: &StrategyReport, out_dir: &Path, quiet: bool) -> Result<()> {
    match report {
        StrategyReport::Sequential => Ok(()),
        StrategyReport::Segments(report) => write_json(&out_dir.join("segments.json"), report),
        StrategyReport::CoarseFine(report) => {
            if !quiet {
                super::warn_multiplicities(
                    "sweep",
                    "rows after the primary ones in sweep.csv; see coarse_fine.json",
                    &report.multiplicities,
                );
            }
            write_json(&out_dir.join("coarse_fine.json"), report)
        }
    }
}
