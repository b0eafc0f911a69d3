//! One sweep on several cores: a continuation is sequential, so the grid of each branch is cut
//! into segments that run in parallel, each a sequential continuation of its own.
//!
//! A coarse sequential pass walks the branch from its start with large steps and solves the
//! first point of every segment; as soon as a segment's start is known the segment is handed
//! to the thread pool, while the coarse pass goes on to the next start. Each segment then
//! continues on the fine grid exactly as [`super::sweep`] does (secant predictor, retries,
//! subdivision), so the points agree with the sequential sweep to the Newton tolerance as
//! long as the coarse pass stays on the same branch. A coarse step that fails does not cut
//! the grid there: its segment is merged into the one before.

use super::{
    continue_branch, plan_branches, robust_start, stick, Branch, StartInfo, SweepConfig,
    SweepPoint, SweepResult,
};
use crate::error::{Error, Result};
use crate::eval::Evaluator;
use crate::newton::{Newton, NewtonStats, Solution};
use crate::params::Params;
use std::sync::Mutex;

/// How [`parallel_segments`] cuts a branch.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SegmentOptions {
    /// Segments per branch (at least 1). About one per core; more balances uneven work at
    /// the cost of a longer coarse pass.
    pub segments: usize,
    /// Fine-grid points per coarse step. Each coarse step costs about one fine point (with
    /// subdivision where it fails), so the coarse pass is a fraction ≈ 1/`coarse_stride` of
    /// the branch before the last segment starts.
    pub coarse_stride: usize,
}

impl SegmentOptions {
    /// One segment per thread of the current rayon pool, coarse steps of 20 fine points.
    pub fn for_current_pool() -> SegmentOptions {
        SegmentOptions {
            segments: rayon::current_num_threads().max(1),
            coarse_stride: 20,
        }
    }
}

/// A fine segment of a branch: the grid points `start..end` of the branch, from `solution`.
struct Segment {
    index: usize,
    start: usize,
    end: usize,
    solution: Solution,
}

/// Runs the sweep of `cfg` with its branches cut into segments that run on the current rayon
/// pool. `make_evaluator` gives each segment (and the coarse pass) its own evaluator.
/// The result has the points in the order of [`super::sweep`] and the same starts.
pub fn parallel_segments<E, F>(
    cfg: &SweepConfig,
    options: SegmentOptions,
    make_evaluator: F,
) -> Result<SweepResult>
where
    E: Evaluator,
    F: Fn() -> Result<E> + Sync,
{
    Ok(parallel_segments_with_stats(cfg, options, make_evaluator)?.0)
}

/// [`parallel_segments`], also returning the Newton counters summed over all segments.
pub fn parallel_segments_with_stats<E, F>(
    cfg: &SweepConfig,
    options: SegmentOptions,
    make_evaluator: F,
) -> Result<(SweepResult, NewtonStats)>
where
    E: Evaluator,
    F: Fn() -> Result<E> + Sync,
{
    let segments = options.segments.max(1);
    let stride = options.coarse_stride.max(1);
    let params = &cfg.params;
    let mut newton = Newton::new(cfg.settings);
    let mut ev = make_evaluator()?;
    let mut points = Vec::new();
    let mut starts = Vec::new();
    let mut subdivided = 0;
    let mut stats = NewtonStats::default();
    for (grid, branch) in plan_branches(cfg) {
        let w0 = grid[0];
        let (start, method) = robust_start(&mut newton, &mut ev, params, w0)?;
        starts.push(StartInfo {
            branch,
            omega: w0,
            in_pure_stick: stick::is_pure_stick(params, w0),
            method,
        });
        let (pts, sub, seg_stats) = run_branch(
            cfg,
            &grid,
            branch,
            start,
            segments,
            stride,
            &mut newton,
            &mut ev,
            &make_evaluator,
        )?;
        points.extend(pts);
        subdivided += sub;
        stats.add(&seg_stats);
    }
    stats.add(&newton.stats());
    Ok((
        SweepResult {
            points,
            starts,
            subdivided,
        },
        stats,
    ))
}

#[allow(clippy::too_many_arguments)]
fn run_branch<E, F>(
    cfg: &SweepConfig,
    grid: &[f64],
    branch: Branch,
    start: Solution,
    segments: usize,
    stride: usize,
    newton: &mut Newton,
    ev: &mut E,
    make_evaluator: &F,
) -> Result<(Vec<SweepPoint>, usize, NewtonStats)>
where
    E: Evaluator,
    F: Fn() -> Result<E> + Sync,
{
    let params = &cfg.params;
    let n = grid.len();
    // Too short to cut, or no converged start to continue from: one sequential segment.
    if segments == 1 || n < 4 * segments || !start.converged() {
        let mut sub = 0;
        let pts = continue_branch(newton, ev, params, grid, start, branch, &mut sub)?;
        return Ok((pts, sub, NewtonStats::default()));
    }
    let bounds: Vec<usize> = (0..=segments).map(|j| j * n / segments).collect();
    type SegmentResult = Result<(Vec<SweepPoint>, usize, NewtonStats)>;
    let results: Mutex<Vec<Option<SegmentResult>>> =
        Mutex::new((0..segments).map(|_| None).collect());
    let coarse_subdivided = rayon::scope(|scope| -> Result<usize> {
        let run_segment = |seg: Segment| {
            let results = &results;
            scope.spawn(move |_| {
                let out = segment(cfg, grid, branch, seg.start, seg.end, seg.solution, {
                    make_evaluator
                });
                results.lock().expect("no panic while holding the lock")[seg.index] = Some(out);
            });
        };
        let mut coarse_sub = 0;
        let mut pending = Segment {
            index: 0,
            start: 0,
            end: n,
            solution: start,
        };
        let mut from = 0; // the grid index of the last converged coarse point
        let mut coarse_start = pending.solution.clone();
        for &b in &bounds[1..segments] {
            // Coarse steps from `from` to `b`, ending exactly at b.
            let mut idx: Vec<usize> = (from..b).step_by(stride).collect();
            idx.push(b);
            let coarse_grid: Vec<f64> = idx.iter().map(|&i| grid[i]).collect();
            let pts = continue_branch(
                newton,
                ev,
                params,
                &coarse_grid,
                coarse_start.clone(),
                branch,
                &mut coarse_sub,
            )?;
            let last = pts
                .into_iter()
                .last()
                .expect("the coarse grid is not empty");
            if !last.solution.converged() {
                // No start here: the pending segment runs on through b.
                continue;
            }
            let next = Segment {
                index: pending.index + 1,
                start: b,
                end: n,
                solution: last.solution.clone(),
            };
            pending.end = b;
            run_segment(std::mem::replace(&mut pending, next));
            from = b;
            coarse_start = last.solution;
        }
        run_segment(pending);
        Ok(coarse_sub)
    })?;
    let mut points = Vec::with_capacity(n);
    let mut subdivided = coarse_subdivided;
    let mut stats = NewtonStats::default();
    for r in results
        .into_inner()
        .expect("no panic while holding the lock")
        .into_iter()
        .flatten()
    {
        let (pts, sub, seg_stats) = r?;
        points.extend(pts);
        subdivided += sub;
        stats.add(&seg_stats);
    }
    if points.len() != n {
        return Err(Error::Other(format!(
            "parallel sweep: {} of {n} points came back",
            points.len()
        )));
    }
    Ok((points, subdivided, stats))
}

/// One fine segment, sequential, on its own evaluator and Newton.
fn segment<E, F>(
    cfg: &SweepConfig,
    grid: &[f64],
    branch: Branch,
    start: usize,
    end: usize,
    solution: Solution,
    make_evaluator: &F,
) -> Result<(Vec<SweepPoint>, usize, NewtonStats)>
where
    E: Evaluator,
    F: Fn() -> Result<E> + Sync,
{
    let mut ev = make_evaluator()?;
    let mut newton = Newton::new(cfg.settings);
    let params: &Params = &cfg.params;
    let mut sub = 0;
    let pts = continue_branch(
        &mut newton,
        &mut ev,
        params,
        &grid[start..end],
        solution,
        branch,
        &mut sub,
    )?;
    Ok((pts, sub, newton.stats()))
}
