//! `stickslip boundary`: the stick-slip boundaries of eq. (33)-(37) and the pure-stick intervals.

use super::case::ProblemArgs;
use clap::Args;
use stickslip::analytic::stick::{max_stick_torque, stick_boundary};
use stickslip::error::{InvalidInput, Result};
use stickslip::params::OmegaRange;

#[derive(Debug, Clone, Args)]
pub struct BoundaryArgs {
    #[command(flatten)]
    pub problem: ProblemArgs,
    /// Print {"boundaries": [...], "stick_intervals": [[lo, hi], ...]}
    #[arg(long)]
    pub json: bool,
}

/// The default search range when neither --omega nor the case gives one; the step only
/// brackets the crossings, each of which is then located to 1e-9.
pub const DEFAULT_RANGE: OmegaRange = OmegaRange {
    start: 0.05,
    stop: 2.0,
    step: 0.001,
};

pub fn run(args: &BoundaryArgs) -> Result<()> {
    let problem = args.problem.resolve()?;
    let range = problem.range.unwrap_or(DEFAULT_RANGE);
    if max_stick_torque(&problem.params, range.start).is_none() {
        return Err(InvalidInput::new(
            "system",
            problem.params.system.as_str(),
            "a system with a stick state: torsional, simplified or den-hartog",
        )
        .into());
    }
    let b = stick_boundary(&problem.params, &range);
    if args.json {
        println!("{}", serde_json::to_string_pretty(&b)?);
    } else {
        println!("{}", problem.caption());
        println!("Omega range {range}");
        if b.boundaries.is_empty() {
            println!("no stick-slip boundary in range");
        }
        for w in &b.boundaries {
            println!(
                "boundary at Omega = {w:.9}  (max |T_f| under stick = {:.9})",
                max_stick_torque(&problem.params, *w).unwrap_or(f64::NAN)
            );
        }
        if b.stick_intervals.is_empty() {
            println!("no pure-stick interval in range");
        }
        for [lo, hi] in &b.stick_intervals {
            println!("pure stick for Omega in [{lo:.9}, {hi:.9}]");
        }
    }
    Ok(())
}
