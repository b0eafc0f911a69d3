//! `stickslip atlas`: Ω × one parameter, every cell a converged MHBM solution.
//!
//! Writes `DIR/atlas.csv` (long format), one `DIR/<column>.npy` grid per column (`[lanes, Ω]`),
//! `DIR/axis_omega.npy`, `DIR/axis_<name>.npy` and `DIR/atlas.json`. See [`stickslip::sweep::atlas`].

use super::case::{CaseFile, Problem, ProblemArgs};
use clap::Args;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::ops::ControlFlow;
use std::path::PathBuf;
use stickslip::error::{Error, InvalidInput, Result};
use stickslip::results::atlas_files::write_atlas;
use stickslip::sweep::atlas::{AtlasConfig, AtlasOutcome, Vary};

#[derive(Debug, Clone, Args)]
pub struct AtlasArgs {
    #[command(flatten)]
    pub problem: ProblemArgs,
    /// The second axis, NAME=START:STOP:STEP with NAME one of tm, tp, i1, zeta, zeta1, mu-k,
    /// alpha, sigma (or `vary` in the case file)
    #[arg(long, allow_hyphen_values = true)]
    pub vary: Option<String>,
    /// Output folder: DIR/atlas.csv, DIR/COLUMN.npy, DIR/atlas.json
    #[arg(long)]
    pub out: PathBuf,
    /// Continue an interrupted atlas in DIR (made with the same settings): the lanes already
    /// written are kept
    #[arg(long)]
    pub resume: bool,
    /// Lanes per group: each group is solved as one batch per Omega step and written before
    /// the next (default: as many as make about 16,384 cells, so that a kill loses little)
    #[arg(long = "group-lanes")]
    pub group_lanes: Option<usize>,
    /// No progress bar
    #[arg(long)]
    pub quiet: bool,
}

/// Resolves and validates the flags into an atlas configuration (no output yet).
pub fn config(args: &AtlasArgs) -> Result<(AtlasConfig, Problem)> {
    let problem = args.problem.resolve()?;
    let omega = problem.range()?;
    let from_case = match &problem.case {
        Some(p) => CaseFile::read(p)?.vary,
        None => None,
    };
    let spec = args.vary.clone().or(from_case).ok_or_else(|| {
        InvalidInput::new(
            "vary",
            "missing",
            "--vary NAME=START:STOP:STEP or `vary` in the case file",
        )
    })?;
    let vary = Vary::parse(&spec, &problem.params)?;
    let cfg = AtlasConfig {
        params: problem.params.clone(),
        settings: problem.settings,
        omega,
        direction: problem.direction,
        vary,
        out_dir: args.out.clone(),
        resume: args.resume,
        group_lanes: args.group_lanes,
    };
    cfg.validate()?;
    Ok((cfg, problem))
}

pub fn run(args: &AtlasArgs) -> Result<()> {
    let (cfg, problem) = config(args)?;
    // Before any output: a backend that cannot start is refused here.
    let evaluator = super::make_evaluator(problem.backend, &problem.settings)?;
    let n_omega = cfg.omega.points().len();
    let lanes = cfg.vary.values().len();
    let bar = if args.quiet {
        ProgressBar::hidden()
    } else {
        eprintln!(
            "atlas: {} | Omega {} ({n_omega}) x {} {}:{}:{} ({lanes}) | {} lanes per group | backend {}",
            problem.caption(),
            cfg.omega,
            cfg.vary.name,
            cfg.vary.start,
            cfg.vary.stop,
            cfg.vary.step,
            cfg.lanes_per_group(),
            evaluator.info().name
        );
        let b = ProgressBar::with_draw_target(
            Some((n_omega * lanes) as u64),
            ProgressDrawTarget::stderr(),
        );
        b.set_style(
            ProgressStyle::with_template(
                "{elapsed_precise} [{bar:40}] {pos}/{len} cells ({per_sec}, eta {eta}) {msg}",
            )
            .expect("a valid template")
            .progress_chars("=> "),
        );
        b
    };
    let mut solver = stickslip::solver::Solver::new(evaluator, cfg.settings);
    let outcome = write_atlas(&mut solver, &cfg, &mut |p| {
        bar.set_position(p.cells_done as u64);
        if p.group_written {
            bar.set_message(format!(
                "{}/{} lanes written",
                p.lanes_written, p.lanes_total
            ));
        }
        ControlFlow::Continue(())
    })?;
    super::warn_if_fell_back(&solver.info());
    bar.finish_and_clear();
    match outcome {
        AtlasOutcome::Finished { counts, timings } => {
            if !args.quiet {
                eprintln!(
                    "atlas: {} cells, {} converged, {} failed ({} lanes resumed) in {:.3} s (solve {:.3} s, columns {:.3} s, write {:.3} s) -> {}",
                    counts.cells,
                    counts.converged,
                    counts.failed,
                    counts.lanes_resumed,
                    timings.total_s,
                    timings.solve_s,
                    timings.columns_s,
                    timings.write_s,
                    cfg.out_dir.display()
                );
                if counts.restarts > 0 {
                    eprintln!(
                        "atlas: {} steps restarted after a failed continuation (folds: the response may be multi-valued there)",
                        counts.restarts
                    );
                }
            }
            converged_check(counts.cells, counts.converged, &cfg.out_dir)
        }
        AtlasOutcome::Complete { cells, converged } => {
            eprintln!(
                "atlas: {} already holds this atlas complete ({cells} cells, {converged} converged): nothing to resume",
                cfg.out_dir.display()
            );
            Ok(())
        }
        AtlasOutcome::Interrupted { .. } => Ok(()),
    }
}

/// A warning line where some cells failed; [`Error::NothingConverged`] (exit code 3) where none
/// converged (the files are written either way).
fn converged_check(cells: usize, converged: usize, out: &std::path::Path) -> Result<()> {
    if cells > 0 && converged == 0 {
        return Err(Error::NothingConverged {
            command: "atlas",
            points: cells,
            path: out.display().to_string(),
        });
    }
    if converged < cells {
        eprintln!(
            "atlas: warning: {} of {cells} cells did not converge (converged = false in atlas.csv)",
            cells - converged
        );
    }
    Ok(())
}
