//! The grid strategies of `stickslip sweep --strategy`: one choice, one entry point, and what
//! each strategy reports besides its points.

use super::coarse_fine::{
    coarse_fine, CoarseFineConfig, CoarseFineCounts, CoarseFineTimings, Multiplicity,
};
use super::grid::{PointSink, SweepConfig, SweepPoint, SweepResult};
use super::parallel::{parallel_segments_into, NoWork, SegmentOptions, SegmentReport};
use crate::error::Result;
use crate::eval::cpu::CpuEvaluator;
use crate::solver::Solver;
use serde::Serialize;
use std::path::Path;

/// How a grid sweep solves its grid.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Strategy {
    /// One point after the other ([`super::sequential::run`]).
    #[default]
    Sequential,
    /// A coarse continuation, then every fine point in batches ([`coarse_fine`]).
    CoarseFine,
    /// The grid cut into segments that run on all cores, each the sequential continuation
    /// ([`super::parallel_segments`]): the sequential sweep's points. CPU backend.
    Segments,
}

/// DIR/coarse_fine.json: how the batches went and where more than one solution was found.
#[derive(Debug, Clone, Serialize)]
pub struct CoarseFineReport {
    /// Every k-th fine point is a coarse point.
    pub coarse_factor: usize,
    /// Points and Newton work of each phase.
    pub counts: CoarseFineCounts,
    /// Seconds of each phase.
    pub timings: CoarseFineTimings,
    /// The Ω intervals with two or more solutions.
    pub multiplicities: Vec<Multiplicity>,
    /// The rows of sweep.csv after the primary ones: other solutions at the same Ω.
    pub alternate_rows: usize,
    /// How to read the rows.
    pub note: &'static str,
}

impl CoarseFineReport {
    /// How to read the rows of a coarse-fine sweep.csv.
    pub const NOTE: &'static str = "primary rows are the sequential sweep's, point by point; alternate rows are other converged solutions at the same Omega, labelled with the direction of the leg or probe that found them";

    /// The report of a sweep whose fine grid was solved in chunks
    /// ([`super::coarse_fine::coarse_fine_chunked`]): the whole sweep's report.
    pub fn of_chunked(coarse_factor: usize, r: &super::coarse_fine::ChunkedResult) -> Self {
        CoarseFineReport {
            coarse_factor,
            counts: r.counts.clone(),
            timings: r.timings.clone(),
            multiplicities: r.multiplicities.clone(),
            alternate_rows: r.alternates.len(),
            note: Self::NOTE,
        }
    }
}

/// DIR/segments.json: how the parallel segments went.
#[derive(Debug, Clone, Serialize)]
pub struct SegmentsReport {
    /// Worker threads.
    pub threads: usize,
    /// Segments planned per branch.
    pub planned_per_branch: usize,
    /// Cuts, steals, redos and Newton work.
    #[serde(flatten)]
    pub report: SegmentReport,
    /// How to read the points.
    pub note: &'static str,
}

/// What a strategy reports besides its points.
#[derive(Debug, Clone, Serialize)]
#[serde(untagged)]
pub enum StrategyReport {
    /// The sequential sweep reports nothing more.
    Sequential,
    /// The coarse-fine batches.
    CoarseFine(CoarseFineReport),
    /// The parallel segments.
    Segments(SegmentsReport),
}

/// A strategy's sweep and report.
#[derive(Debug, Clone)]
pub struct StrategyOutcome {
    /// The points (for coarse-fine: the primary points, then the alternates).
    pub sweep: SweepResult,
    /// What the strategy reports besides.
    pub report: StrategyReport,
}

/// Runs a grid sweep with `strategy`. Sequential and coarse-fine run on `solver`; segments run
/// one CPU twin per thread of the current rayon pool. For coarse-fine, the alternates (other
/// converged solutions at the same Ω) follow the primary points.
pub fn run_strategy(
    strategy: Strategy,
    solver: &mut Solver,
    cfg: &SweepConfig,
) -> Result<StrategyOutcome> {
    match strategy {
        Strategy::Sequential => Ok(StrategyOutcome {
            sweep: super::sequential::run(solver, cfg)?,
            report: StrategyReport::Sequential,
        }),
        Strategy::Segments => {
            let mut points: Vec<SweepPoint> = Vec::new();
            let (mut sweep, report) = run_segments_into(cfg, None, &mut points)?;
            sweep.points = points;
            Ok(StrategyOutcome { sweep, report })
        }
        Strategy::CoarseFine => {
            let cf_cfg = CoarseFineConfig::new(cfg.clone());
            let r = coarse_fine(solver, &cf_cfg)?;
            let report = CoarseFineReport {
                coarse_factor: cf_cfg.coarse_factor,
                counts: r.counts.clone(),
                timings: r.timings.clone(),
                multiplicities: r.multiplicities.clone(),
                alternate_rows: r.alternates.len(),
                note: CoarseFineReport::NOTE,
            };
            let mut sweep = r.sweep;
            sweep.points.extend(r.alternates);
            Ok(StrategyOutcome {
                sweep,
                report: StrategyReport::CoarseFine(report),
            })
        }
    }
}

/// The segments strategy ([`Strategy::Segments`]), handing its points to `sink` in sweep
/// order: the result's `points` are empty, its starts and counts are the sweep's. The
/// segments keep their points in scratch files of `scratch` (a run's staging folder) until
/// they are put in order, held in memory where `None` (see [`parallel_segments_into`]). One
/// CPU twin per thread of the current rayon pool.
pub fn run_segments_into<S: PointSink + ?Sized>(
    cfg: &SweepConfig,
    scratch: Option<&Path>,
    sink: &mut S,
) -> Result<(SweepResult, StrategyReport)> {
    // Each worker has its own evaluator: the CPU twin, one per thread.
    let s = cfg.settings;
    let options = SegmentOptions::for_current_pool();
    let (sweep, _, report) = parallel_segments_into(
        cfg,
        options,
        || Ok(CpuEvaluator::new(s.samples, s.harmonics).sequential()),
        &NoWork,
        scratch,
        sink,
    )?;
    Ok((
        sweep,
        StrategyReport::Segments(SegmentsReport {
            threads: rayon::current_num_threads(),
            planned_per_branch: options.segments,
            report,
            note: "the points are the sequential sweep's, point by point: a segment (or a tail taken by an idle thread) is kept only where its first points are those the segment before reaches there, and redone from that segment's end otherwise",
        }),
    ))
}
