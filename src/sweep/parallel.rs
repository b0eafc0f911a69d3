//! One sweep on several cores: a continuation is sequential, so the grid of each branch is cut
//! into segments that run in parallel, each a sequential continuation of its own.
//!
//! A coarse sequential pass walks the branch from its start with large steps and solves the
//! first point of every segment; as soon as a segment's start is known the segment is handed
//! to the thread pool, while the coarse pass goes on to the next start. Each segment then
//! continues on the fine grid exactly as [`super::sweep`] does (its predictor, retries,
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
    /// Segments per branch (at least 1, at most one per [`MIN_SEGMENT_POINTS`] fine points).
    /// Several per core balance uneven work, at the cost of a few more coarse steps.
    pub segments: usize,
    /// Fine-grid points per coarse step. Each coarse step costs about one fine point (with
    /// subdivision where it fails), so the coarse pass is a fraction ≈ 1/`coarse_stride` of
    /// the branch before the last segment starts.
    pub coarse_stride: usize,
}

/// The fewest fine points a segment is cut to: each segment restarts its predictor
/// (one predictor-less step), so very short segments waste work.
pub const MIN_SEGMENT_POINTS: usize = 8;

impl SegmentOptions {
    /// One segment per thread of the current rayon pool, coarse steps of 20 fine points.
    /// The cuts are placed by predicted cost (see `balanced_bounds`), so one per thread
    /// keeps every thread busy while the coarse pass stays short.
    pub fn for_current_pool() -> SegmentOptions {
        SegmentOptions {
            segments: rayon::current_num_threads().max(1),
            coarse_stride: 20,
        }
    }
}

/// Predicted Newton work of a fine point: pure-stick points (eq. 37) converge in fewer
/// evaluations and factorisations than stick-slip ones. Measured on the paper sweep with the
/// quadratic predictor (segment wall times of `bench` (b)): a stick-slip point costs 1.8
/// pure-stick ones.
fn fine_weight(stuck: bool) -> f64 {
    if stuck {
        1.0
    } else {
        1.8
    }
}

/// Predicted work of the coarse pass per fine point it spans: cheap in pure stick (big steps
/// converge at once), but a good part of the fine work in stick-slip, where coarse steps fail
/// and are subdivided (measured on the paper sweep, stride 20: 0.7 of a pure-stick point).
fn coarse_weight(stuck: bool) -> f64 {
    if stuck {
        0.05
    } else {
        0.7
    }
}

/// Cuts `0..n` into at most `segments` pieces so that the predicted finishing times are equal:
/// segment 0 starts at once; segment j starts when the coarse pass has reached its first
/// point, so it finishes at coarse(0..b_j) + fine(b_j..b_{j+1}). Returns the bounds
/// b_0 = 0 < … < b_k = n.
fn balanced_bounds(stuck: &[bool], segments: usize) -> Vec<usize> {
    let n = stuck.len();
    let mut fine = vec![0.0; n + 1];
    let mut coarse = vec![0.0; n + 1];
    for (i, &s) in stuck.iter().enumerate() {
        fine[i + 1] = fine[i] + fine_weight(s);
        coarse[i + 1] = coarse[i] + coarse_weight(s);
    }
    // The bounds a finishing time `tau` allows: each segment as long as it may be, the last
    // one taking the rest.
    let cut = |tau: f64| -> Vec<usize> {
        let mut bounds = vec![0];
        let mut b = 0;
        while b < n {
            let e = if bounds.len() == segments {
                n
            } else {
                let mut e = (b + MIN_SEGMENT_POINTS).min(n);
                while e < n && coarse[b] + fine[e + 1] - fine[b] <= tau {
                    e += 1;
                }
                e
            };
            bounds.push(e);
            b = e;
        }
        bounds
    };
    let fits = |tau: f64| {
        let bounds = cut(tau);
        let (b, e) = (bounds[bounds.len() - 2], bounds[bounds.len() - 1]);
        coarse[b] + fine[e] - fine[b] <= tau
    };
    let (mut lo, mut hi) = (0.0, fine[n] + coarse[n]);
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if fits(mid) {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    let mut bounds = cut(hi);
    // A last piece shorter than a segment's minimum joins the one before.
    if bounds.len() > 2 && bounds[bounds.len() - 1] - bounds[bounds.len() - 2] < MIN_SEGMENT_POINTS
    {
        let last = bounds.pop().expect("more than two bounds");
        *bounds.last_mut().expect("at least two bounds") = last;
    }
    bounds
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
    if segments == 1 || n < 2 * MIN_SEGMENT_POINTS || !start.converged() {
        let mut sub = 0;
        let pts = continue_branch(newton, ev, params, grid, start, branch, &mut sub)?;
        return Ok((pts, sub, NewtonStats::default()));
    }
    let stuck: Vec<bool> = grid
        .iter()
        .map(|&w| stick::is_pure_stick(params, w))
        .collect();
    let bounds = balanced_bounds(&stuck, segments);
    let segments = bounds.len() - 1;
    type SegmentResult = Result<(Vec<SweepPoint>, usize, NewtonStats)>;
    let results: Mutex<Vec<Option<SegmentResult>>> =
        Mutex::new((0..segments).map(|_| None).collect());
    // Segments whose first point the coarse pass could not solve: they run after the pool,
    // continuing from the last fine point of the segment before (as if merged into it).
    let mut chained = vec![false; segments];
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
        // Segment 0's start is known: it runs at once, while the coarse pass goes on.
        let mut coarse_start = start.clone();
        run_segment(Segment {
            index: 0,
            start: 0,
            end: bounds[1],
            solution: start,
        });
        let mut coarse_sub = 0;
        let mut from = 0; // the grid index of the last converged coarse point
        for j in 1..segments {
            let b = bounds[j];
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
                chained[j] = true;
                continue;
            }
            run_segment(Segment {
                index: j,
                start: b,
                end: bounds[j + 1],
                solution: last.solution.clone(),
            });
            from = b;
            coarse_start = last.solution;
        }
        Ok(coarse_sub)
    })?;
    let mut slots = results
        .into_inner()
        .expect("no panic while holding the lock");
    let mut points: Vec<SweepPoint> = Vec::with_capacity(n);
    let mut subdivided = coarse_subdivided;
    let mut stats = NewtonStats::default();
    for j in 0..segments {
        if chained[j] {
            // From the last fine point before b_j, on through the segment.
            let before = points
                .last()
                .map(|p| p.solution.clone())
                .expect("segment 0 is never chained");
            let mut sub = 0;
            let mut pts = continue_branch(
                newton,
                ev,
                params,
                &grid[bounds[j] - 1..bounds[j + 1]],
                before,
                branch,
                &mut sub,
            )?;
            pts.remove(0);
            points.extend(pts);
            subdivided += sub;
            continue;
        }
        let (pts, sub, seg_stats) = slots[j]
            .take()
            .expect("every segment that is not chained was spawned")?;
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

#[cfg(test)]
mod tests {
    use super::*;

    /// Uniform work: segment j starts later by the coarse pass, so it gets fewer points; the
    /// bounds cover the grid, increase, and respect the minimum length.
    #[test]
    fn balanced_bounds_cover_the_grid_and_balance_the_predicted_work() {
        for (stuck, segments) in [
            (vec![false; 441], 2),
            (vec![true; 441], 2),
            ((0..441).map(|i| i < 220).collect::<Vec<_>>(), 2),
            ((0..441).map(|i| i < 220).collect::<Vec<_>>(), 5),
            (vec![false; 20], 4),
        ] {
            let b = balanced_bounds(&stuck, segments);
            assert_eq!(b[0], 0);
            assert_eq!(*b.last().unwrap(), stuck.len());
            assert!(b.len() - 1 <= segments);
            assert!(b.windows(2).all(|w| w[1] - w[0] >= MIN_SEGMENT_POINTS));
            // Predicted finishing times within one point's weight (2) plus the coarse step.
            let fine: Vec<f64> = stuck.iter().map(|&s| fine_weight(s)).collect();
            let coarse: Vec<f64> = stuck.iter().map(|&s| coarse_weight(s)).collect();
            let finish: Vec<f64> = b
                .windows(2)
                .map(|w| coarse[..w[0]].iter().sum::<f64>() + fine[w[0]..w[1]].iter().sum::<f64>())
                .collect();
            let (lo, hi) = finish
                .iter()
                .fold((f64::INFINITY, 0.0f64), |(l, h), &t| (l.min(t), h.max(t)));
            if b.len() > 2 && stuck.len() > 100 {
                assert!(hi - lo <= 2.0 + 1e-9, "{b:?}: finishing times {finish:?}");
            }
        }
        // Pure stick then stick-slip (the paper's sweep): the first segment reaches past the
        // pure-stick half, since its points are cheap.
        let stuck: Vec<bool> = (0..441).map(|i| i < 220).collect();
        assert!(balanced_bounds(&stuck, 2)[1] > 220);
    }
}
