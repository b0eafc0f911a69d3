//! `stickslip bench`: the fixed performance workloads of [`workloads`].

pub mod workloads;

use clap::Args;
use std::path::PathBuf;
use stickslip::error::{InvalidInput, Result};
use stickslip::results::write::write_json;
use workloads::BenchOptions;

#[derive(Debug, Clone, Args)]
pub struct BenchArgs {
    /// Print the report as JSON instead of a table
    #[arg(long)]
    pub json: bool,
    /// Fewer repeats, a 441 x 21 atlas and a batch of 2048 (a smoke run; noisier figures)
    #[arg(long)]
    pub quick: bool,
    /// Threads for the multi-core workloads (default: all cores)
    #[arg(long)]
    pub threads: Option<usize>,
    /// Also write the JSON report to this file (written whole or not at all)
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Run only these workloads, e.g. --only a,e (a: sweep 1 thread, b: all cores,
    /// c: atlas, d: evaluator throughput, e: Jacobian forms, f: arclength against grid,
    /// g: the sweep with its Floquet columns, h: the paper's system built in and as a
    /// network, solve only, i: a chain of 20 inertias with 2 clutches, solve only, j: exact
    /// Coulomb against tanh on the paper's and Den Hartog's sweeps, solve only)
    #[arg(long, value_delimiter = ',')]
    pub only: Vec<String>,
    /// Timed repeats per workload (default: 9, the atlas 3; with --quick 3 and 1). More
    /// repeats steady the medians on a noisy machine, and give a profiler a long run.
    #[arg(long)]
    pub repeats: Option<usize>,
}

pub fn run(args: &BenchArgs) -> Result<()> {
    if args.threads == Some(0) {
        return Err(InvalidInput::new("threads", 0, "an integer >= 1").into());
    }
    for w in &args.only {
        if !matches!(
            w.as_str(),
            "a" | "b" | "c" | "d" | "e" | "f" | "g" | "h" | "i" | "j"
        ) {
            return Err(InvalidInput::new(
                "only",
                w,
                "a comma-separated list of a, b, c, d, e, f, g, h, i, j",
            )
            .into());
        }
    }
    if args.repeats == Some(0) {
        return Err(InvalidInput::new("repeats", 0, "an integer >= 1").into());
    }
    // The report's folder before the run, which takes minutes: not a missing folder after.
    if let Some(dir) = args.out.as_deref().and_then(std::path::Path::parent) {
        if !dir.as_os_str().is_empty() {
            std::fs::create_dir_all(dir).map_err(|e| stickslip::error::Error::io(dir, e))?;
        }
    }
    let report = workloads::run(&BenchOptions {
        quick: args.quick,
        threads: args.threads,
        only: args.only.clone(),
        repeats: args.repeats,
    })?;
    if let Some(path) = &args.out {
        write_json(path, &report)?;
    }
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print!("{}", report.to_text());
    }
    Ok(())
}
