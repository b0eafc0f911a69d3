//! One sweep on several cores: a continuation is sequential, so the grid of each branch is cut
//! into segments that run in parallel, each a sequential continuation of its own.
//!
//! A scout walks the branch from its start and solves the first point of every segment; as
//! soon as a segment's start is known the segment is handed to the thread pool, while the
//! scout goes on to the next start. Each segment then continues on the fine grid exactly as
//! [`super::sweep`] does (its predictor, retries, subdivision), and also does the caller's
//! per-point work ([`PointWork`], e.g. the sweep.csv columns) on its own points.
//!
//! The scout is cheap because it solves a smaller problem: a third of the harmonics on a
//! quarter of the samples, with steps that grow where Newton converges fast. Its solution at a
//! segment's first Ω, padded with zeros for the higher harmonics, is the guess of one full
//! solve there. Where that fails, the scout falls back to full-size coarse steps; where those
//! fail too, the segment is merged into the one before.
//!
//! Every segment but the last also solves [`CHECK_POINTS`] points past its end, the next
//! segment's first ones, as the sequential sweep would reach them. The next segment is kept
//! only where they agree ([`coarse_fine::same_solution`]), so that it went on from the state
//! the sequential sweep has there; otherwise it is run again from the continuation state at
//! the end of the segment before. So the points are the sequential sweep's, to the Newton
//! tolerance, even where the scout found another branch.

use super::coarse_fine::{self, Tracker};
use super::{
    continue_branch, continue_tracker, plan_branches, robust_start, solve_one, stick, Branch,
    StartInfo, SweepConfig, SweepPoint, SweepResult,
};
use crate::error::{Error, Result};
use crate::eval::cpu::CpuEvaluator;
use crate::eval::Evaluator;
use crate::newton::{Newton, NewtonStats, Solution};
use crate::params::{HbmSettings, Params};
use std::sync::Mutex;

/// How [`parallel_segments`] cuts a branch.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SegmentOptions {
    /// Segments per branch (at least 1, at most one per `MIN_SEGMENT_POINTS` fine points).
    /// Several per core balance uneven work, at the cost of a longer scout.
    pub segments: usize,
    /// Fine-grid points per coarse step: the scout's first step, and the step of the
    /// full-size coarse pass it falls back to.
    pub coarse_stride: usize,
}

/// The fewest fine points a segment is cut to: each segment restarts its predictor
/// (one predictor-less step), so very short segments waste work.
pub const MIN_SEGMENT_POINTS: usize = 8;

impl SegmentOptions {
    /// One segment per thread of the current rayon pool, coarse steps of 20 fine points.
    /// The cuts are placed by predicted cost (see `balanced_bounds`), so one per thread
    /// keeps every thread busy while the scout stays short.
    pub fn for_current_pool() -> SegmentOptions {
        SegmentOptions {
            segments: rayon::current_num_threads().max(1),
            coarse_stride: 20,
        }
    }
}

/// Work done on every point of a segment in the segment's own task, after its continuation:
/// what the caller would otherwise do in a second parallel pass (which waits for the slowest
/// segment, then wakes the pool again).
pub trait PointWork: Sync {
    /// Per-task state (FFT plans, buffers), made once per segment.
    type Workspace;
    type Output: Send;
    fn workspace(&self) -> Self::Workspace;
    fn run(&self, workspace: &mut Self::Workspace, point: &SweepPoint) -> Self::Output;
    /// Its cost per point in pure-stick Newton solves (the unit of `fine_weight`), for the cuts.
    fn weight(&self) -> f64;
}

/// No per-point work.
pub struct NoWork;

impl PointWork for NoWork {
    type Workspace = ();
    type Output = ();
    fn workspace(&self) {}
    fn run(&self, _: &mut (), _: &SweepPoint) {}
    fn weight(&self) -> f64 {
        0.0
    }
}

/// Predicted Newton work of a fine point: pure-stick points (eq. 37) converge in fewer
/// evaluations and factorisations than stick-slip ones. Measured on the paper sweep from the
/// segment timelines of `bench` (b), 2026-12-14: 11.9 µs per stick-slip point against 5.3 µs
/// per pure-stick one.
fn fine_weight(stuck: bool) -> f64 {
    if stuck {
        1.0
    } else {
        2.2
    }
}

/// Predicted work of the scout per fine point it spans, in the same unit: big reduced steps
/// in pure stick, short ones where the stick-slip pattern changes (measured on the paper
/// sweep: ~100 µs, 19 pure-stick points' worth, to reach 40 points into stick-slip).
fn coarse_weight(stuck: bool) -> f64 {
    if stuck {
        0.02
    } else {
        0.4
    }
}

/// Cuts `0..n` into at most `segments` pieces so that the predicted finishing times are equal:
/// segment 0 starts at once; segment j starts when the scout has reached its first point, so
/// it finishes at coarse(0..b_j) + fine(b_j..b_{j+1}) + fine(b_{j+1}..b_{j+1} + CHECK_POINTS)
/// (the check points, but for the last segment), `per_point` added to every fine point.
/// Returns the bounds b_0 = 0 < … < b_k = n.
fn balanced_bounds(stuck: &[bool], segments: usize, per_point: f64) -> Vec<usize> {
    let n = stuck.len();
    let mut fine = vec![0.0; n + 1];
    let mut coarse = vec![0.0; n + 1];
    for (i, &s) in stuck.iter().enumerate() {
        fine[i + 1] = fine[i] + fine_weight(s) + per_point;
        coarse[i + 1] = coarse[i] + coarse_weight(s);
    }
    let finish = |b: usize, e: usize| coarse[b] + fine[(e + CHECK_POINTS).min(n)] - fine[b];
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
                while e < n && finish(b, e + 1) <= tau {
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
        finish(b, e) <= tau
    };
    let (mut lo, mut hi) = (0.0, fine[n] + coarse[n]);
    for _ in 0..32 {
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

/// How a parallel sweep went: its Newton counters and its segments.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SegmentReport {
    /// Newton's counters over the scout's full-size solves and all segments (the reduced
    /// problem's solves not included: they are a fraction of the size).
    pub stats: NewtonStats,
    /// The reduced problem's counters (the scout's walks).
    pub scout_stats: NewtonStats,
    /// Segments run, over all branches.
    pub segments: usize,
    /// Segments run again from the end of the one before, because the scout found no start
    /// or a start that was not the sequential sweep's solution.
    pub redone: usize,
}

/// What a segment gives back.
struct Finished<T> {
    points: Vec<SweepPoint>,
    outputs: Vec<T>,
    /// The next segment's first [`CHECK_POINTS`] points as this segment's continuation
    /// reaches them (none for the last segment).
    check: Vec<SweepPoint>,
    /// The continuation's state after the segment's last point: where a redone next segment
    /// goes on from, as the sequential sweep would (with its predictor's history, and past
    /// points that did not converge).
    tracker: Tracker,
    subdivided: usize,
    stats: NewtonStats,
}

/// A segment's outcome, `None` where the scout found no start for it.
type Slot<T> = Option<Result<Finished<T>>>;

/// Runs the sweep of `cfg` with its branches cut into segments that run on the current rayon
/// pool. `make_evaluator` gives each segment (and the scout) its own evaluator.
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
    let (result, _, report) = parallel_segments_with_work(cfg, options, make_evaluator, &NoWork)?;
    Ok((result, report.stats))
}

/// [`parallel_segments_with_stats`] that also runs `work` on every point, in the point's
/// segment; its outputs come back in the order of the points.
pub fn parallel_segments_with_work<E, F, W>(
    cfg: &SweepConfig,
    options: SegmentOptions,
    make_evaluator: F,
    work: &W,
) -> Result<(SweepResult, Vec<W::Output>, SegmentReport)>
where
    E: Evaluator,
    F: Fn() -> Result<E> + Sync,
    W: PointWork,
{
    let segments = options.segments.max(1);
    let stride = options.coarse_stride.max(1);
    let params = &cfg.params;
    let mut newton = Newton::new(cfg.settings);
    let mut ev = make_evaluator()?;
    let mut points = Vec::new();
    let mut outputs = Vec::new();
    let mut starts = Vec::new();
    let mut subdivided = 0;
    let mut report = SegmentReport::default();
    for (grid, branch) in plan_branches(cfg) {
        let w0 = grid[0];
        let (start, method) = robust_start(&mut newton, &mut ev, params, w0)?;
        starts.push(StartInfo {
            branch,
            omega: w0,
            in_pure_stick: stick::is_pure_stick(params, w0),
            method,
        });
        let branch_run = BranchRun {
            cfg,
            grid: &grid,
            branch,
            stride,
            make_evaluator: &make_evaluator,
            work,
        };
        let done = branch_run.run(start, segments, &mut newton, &mut ev, &mut report)?;
        points.extend(done.points);
        outputs.extend(done.outputs);
        subdivided += done.subdivided;
        report.stats.add(&done.stats);
    }
    report.stats.add(&newton.stats());
    Ok((
        SweepResult {
            points,
            starts,
            subdivided,
        },
        outputs,
        report,
    ))
}

/// One branch of a parallel sweep: what its segments share.
struct BranchRun<'a, F, W> {
    cfg: &'a SweepConfig,
    grid: &'a [f64],
    branch: Branch,
    stride: usize,
    make_evaluator: &'a F,
    work: &'a W,
}

impl<F, W, E> BranchRun<'_, F, W>
where
    E: Evaluator,
    F: Fn() -> Result<E> + Sync,
    W: PointWork,
{
    /// The branch's points from its converged `start`, cut into up to `segments` segments.
    /// `newton` and `ev` run the scout and whatever must be redone after the pool.
    fn run(
        &self,
        start: Solution,
        segments: usize,
        newton: &mut Newton,
        ev: &mut E,
        report: &mut SegmentReport,
    ) -> Result<Finished<W::Output>> {
        let (params, grid) = (&self.cfg.params, self.grid);
        let n = grid.len();
        // Too short to cut, or no converged start to continue from: one sequential segment.
        if segments == 1 || n < 2 * MIN_SEGMENT_POINTS || !start.converged() {
            report.segments += 1;
            return self.continuation(newton, ev, 0, n, Origin::Solution(start), false);
        }
        let stuck: Vec<bool> = grid
            .iter()
            .map(|&w| stick::is_pure_stick(params, w))
            .collect();
        let bounds = balanced_bounds(&stuck, segments, self.work.weight());
        let segments = bounds.len() - 1;
        report.segments += segments;
        let results: Mutex<Vec<Slot<W::Output>>> =
            Mutex::new((0..segments).map(|_| None).collect());
        let scout_subdivided = rayon::scope(|scope| -> Result<usize> {
            let run_segment = |seg: Segment| {
                let results = &results;
                scope.spawn(move |_| {
                    let out = self.segment(&seg, seg.index + 1 < segments);
                    results.lock().expect("no panic while holding the lock")[seg.index] = Some(out);
                });
            };
            // Segment 0's start is known: it runs at once, while the scout goes on.
            let mut scout = Scout::new(self.cfg, self.branch, start.clone());
            run_segment(Segment {
                index: 0,
                start: 0,
                end: bounds[1],
                solution: start,
            });
            let mut subdivided = 0;
            for j in 1..segments {
                let b = bounds[j];
                let found = scout.reach(newton, ev, params, grid, b, &stuck, self.stride, {
                    &mut subdivided
                })?;
                if let Some(solution) = found {
                    run_segment(Segment {
                        index: j,
                        start: b,
                        end: bounds[j + 1],
                        solution,
                    });
                }
            }
            if let Some((small, _)) = &scout.reduced {
                report.scout_stats.add(&small.stats());
            }
            Ok(subdivided)
        })?;
        let slots = results
            .into_inner()
            .expect("no panic while holding the lock");
        let start = Finished {
            points: Vec::with_capacity(n),
            outputs: Vec::with_capacity(n),
            check: Vec::new(),
            tracker: Tracker::default(),
            subdivided: scout_subdivided,
            stats: NewtonStats::default(),
        };
        let done = assemble(slots, start, &mut report.redone, |j, tracker| {
            let from = Origin::Tracker(tracker);
            self.continuation(newton, ev, bounds[j], bounds[j + 1], from, j + 1 < segments)
        })?;
        if done.points.len() != n {
            return Err(Error::Other(format!(
                "parallel sweep: {} of {n} points came back",
                done.points.len()
            )));
        }
        Ok(done)
    }

    /// One fine segment in a pool task, on its own evaluator and Newton.
    fn segment(&self, seg: &Segment, checks_next: bool) -> Result<Finished<W::Output>> {
        let mut ev = (self.make_evaluator)()?;
        let mut newton = Newton::new(self.cfg.settings);
        let mut done = self.continuation(
            &mut newton,
            &mut ev,
            seg.start,
            seg.end,
            Origin::Solution(seg.solution.clone()),
            checks_next,
        )?;
        done.stats = newton.stats();
        Ok(done)
    }

    /// The sweep's continuation over `grid[start..end]` (and on to grid[end] where
    /// `checks_next`), then the per-point work. Newton's counters stay in `newton`.
    fn continuation(
        &self,
        newton: &mut Newton,
        ev: &mut E,
        start: usize,
        end: usize,
        from: Origin,
        checks_next: bool,
    ) -> Result<Finished<W::Output>> {
        let (params, grid, branch) = (&self.cfg.params, self.grid, self.branch);
        let mut points = Vec::with_capacity(end - start);
        let (mut tracker, first) = match from {
            Origin::Solution(solution) => {
                let tracker = Tracker::start(grid[start], &solution);
                points.push(SweepPoint {
                    omega: grid[start],
                    branch,
                    solution,
                    restarted: false,
                });
                (tracker, start + 1)
            }
            Origin::Tracker(tracker) => (tracker, start),
        };
        let mut subdivided = 0;
        let steps = &grid[first..end];
        continue_tracker(
            newton,
            ev,
            params,
            steps,
            &mut tracker,
            branch,
            &mut subdivided,
            &mut points,
        )?;
        let mut check = Vec::new();
        if checks_next {
            // On a copy: the next segment, if redone, goes on from the state before these.
            let mut ahead = tracker.clone();
            let steps = &grid[end..(end + CHECK_POINTS).min(grid.len())];
            let mut sub = 0;
            continue_tracker(
                newton, ev, params, steps, &mut ahead, branch, &mut sub, &mut check,
            )?;
        }
        let mut workspace = self.work.workspace();
        let outputs = points
            .iter()
            .map(|p| self.work.run(&mut workspace, p))
            .collect();
        Ok(Finished {
            points,
            outputs,
            check,
            tracker,
            subdivided,
            stats: NewtonStats::default(),
        })
    }
}

/// Where a segment's continuation starts.
enum Origin {
    /// A solution at the segment's first Ω, which is the segment's first point.
    Solution(Solution),
    /// The state after the point before the segment: the first Ω is a step.
    Tracker(Tracker),
}

/// Points past its end that a segment also solves, to be compared with the next segment's
/// first ones: as many as the predictor's history (three), so that where they agree the next
/// segment goes on from the very state the sequential sweep would have there.
const CHECK_POINTS: usize = 3;

/// Puts the segments of a branch together in order, onto `done`. A segment is kept where its
/// first points are the solutions the segment before reached there (its `check`, all
/// converged); otherwise (no start found, another solution, or a check point that did not
/// converge) `redo(j, state)` runs
/// segment j again from the continuation's state after the point before it, as the
/// sequential sweep would. `redone` counts those.
fn assemble<T>(
    slots: Vec<Slot<T>>,
    mut done: Finished<T>,
    redone: &mut usize,
    mut redo: impl FnMut(usize, Tracker) -> Result<Finished<T>>,
) -> Result<Finished<T>> {
    for (j, slot) in slots.into_iter().enumerate() {
        let check = std::mem::take(&mut done.check);
        let segment = match slot.transpose()? {
            // Segment 0, from the branch's own start.
            Some(seg) if j == 0 => seg,
            Some(seg)
                if !check.is_empty()
                    && check.len() <= seg.points.len()
                    && check.iter().zip(&seg.points).all(|(c, p)| {
                        c.solution.converged()
                            && p.solution.converged()
                            && coarse_fine::same_solution(&c.solution.coeffs, &p.solution.coeffs)
                    }) =>
            {
                seg
            }
            discarded => {
                *redone += 1;
                if let Some(seg) = discarded {
                    // Its work was done all the same.
                    done.stats.add(&seg.stats);
                }
                if done.points.is_empty() {
                    return Err(Error::Other("parallel sweep: segment 0 is missing".into()));
                }
                redo(j, std::mem::take(&mut done.tracker))?
            }
        };
        done.points.extend(segment.points);
        done.outputs.extend(segment.outputs);
        done.check = segment.check;
        done.tracker = segment.tracker;
        done.subdivided += segment.subdivided;
        done.stats.add(&segment.stats);
    }
    Ok(done)
}

/// Newton iterations a scout step may take before its step is halved: the sweep's steps
/// converge in 3-6, so a step that needs more is too long, and finding that out early is the
/// point (a failed solve at the sweep's settings costs up to `max_iterations`).
const SCOUT_MAX_ITERATIONS: usize = 8;

/// The longest scout step, in grid points.
const SCOUT_MAX_STEP: usize = 64;

/// The scout's step after the last pure-stick point, where the stick-slip pattern starts to
/// change: grid points.
const SCOUT_SLIP_STEP: usize = 2;

/// The scout's reduced problem: a third of the harmonics (at least one) on a quarter of the
/// samples (at least the fewest its harmonics allow), and the short iteration budget. `None`
/// where that is no smaller than the problem itself.
fn scout_settings(s: &HbmSettings) -> Option<HbmSettings> {
    let harmonics = (s.harmonics / 3).max(1);
    let samples = (s.samples / 4).max((4 * harmonics + 1).next_power_of_two());
    (harmonics < s.harmonics && samples <= s.samples).then_some(HbmSettings {
        harmonics,
        samples,
        max_iterations: SCOUT_MAX_ITERATIONS.min(s.max_iterations),
        ..*s
    })
}

/// The scout's state: the branch's last solved segment start, at full size.
struct Scout {
    /// The reduced problem's solver and evaluator (CPU: the scout only makes guesses).
    reduced: Option<(Newton, CpuEvaluator)>,
    branch: Branch,
    /// Grid index of `solution`.
    from: usize,
    solution: Solution,
}

impl Scout {
    /// The scout of a branch that starts from `solution` at its first grid point.
    fn new(cfg: &SweepConfig, branch: Branch, solution: Solution) -> Scout {
        Scout {
            reduced: scout_settings(&cfg.settings).map(|s| {
                (
                    Newton::new(s),
                    CpuEvaluator::new(s.samples, s.harmonics).sequential(),
                )
            }),
            branch,
            from: 0,
            solution,
        }
    }

    /// The converged full-size solution at grid index `to` (> the last one reached), or
    /// `None` where neither the reduced walk nor full-size coarse steps reach it.
    #[allow(clippy::too_many_arguments)]
    fn reach<E: Evaluator>(
        &mut self,
        newton: &mut Newton,
        ev: &mut E,
        params: &Params,
        grid: &[f64],
        to: usize,
        stuck: &[bool],
        stride: usize,
        subdivided: &mut usize,
    ) -> Result<Option<Solution>> {
        let mut found = None;
        if let Some((small_newton, small_ev)) = &mut self.reduced {
            let dim = small_newton.settings.n_coeffs();
            // The full solution, cut to the reduced harmonics, solved again in the reduced
            // problem: the walk needs a converged start there.
            let guess = &self.solution.coeffs[..dim];
            let start = solve_one(small_newton, small_ev, params, grid[self.from], guess)?;
            if start.converged() {
                let walked = walk(
                    small_newton,
                    small_ev,
                    params,
                    grid,
                    self.from,
                    to,
                    start,
                    stride,
                    stuck,
                )?;
                if let Some(small) = walked {
                    let mut guess = small.coeffs;
                    guess.resize(newton.settings.n_coeffs(), 0.0);
                    let lifted = solve_one(newton, ev, params, grid[to], &guess)?;
                    found = lifted.converged().then_some(lifted);
                }
            }
        }
        if found.is_none() {
            // Full-size coarse steps with the sweep's own retries.
            let mut idx: Vec<usize> = (self.from..to).step_by(stride).collect();
            idx.push(to);
            let coarse_grid: Vec<f64> = idx.iter().map(|&i| grid[i]).collect();
            let pts = continue_branch(
                newton,
                ev,
                params,
                &coarse_grid,
                self.solution.clone(),
                self.branch,
                subdivided,
            )?;
            let last = pts
                .into_iter()
                .last()
                .expect("the coarse grid is not empty");
            found = last.solution.converged().then_some(last.solution);
        }
        if let Some(s) = &found {
            self.from = to;
            self.solution = s.clone();
        }
        Ok(found)
    }
}

/// Walks from the converged `start` at grid index `from` to grid index `to` on grid points,
/// with the quadratic predictor: the step doubles (up to [`SCOUT_MAX_STEP`]) where Newton
/// converges in at most 5 iterations and halves where it does not converge; it lands on the
/// last pure-stick point on the way and goes on from there with [`SCOUT_SLIP_STEP`]. Returns
/// the solution at `to`, or `None` where a one-point step fails.
#[allow(clippy::too_many_arguments)]
fn walk(
    newton: &mut Newton,
    ev: &mut dyn Evaluator,
    params: &Params,
    grid: &[f64],
    from: usize,
    to: usize,
    start: Solution,
    first_step: usize,
    stuck: &[bool],
) -> Result<Option<Solution>> {
    let stick_end = (from + 1..to).rev().find(|&i| stuck[i]);
    let mut tracker = Tracker::start(grid[from], &start);
    let (mut at, mut last) = (from, start);
    let mut step = first_step.clamp(1, SCOUT_MAX_STEP);
    while at < to {
        let mut next = (at + step).min(to);
        if let Some(e) = stick_end.filter(|&e| at < e && next > e) {
            next = e;
        }
        let guess = tracker
            .predict(grid[next])
            .expect("the walk's start is converged");
        let sol = solve_one(newton, ev, params, grid[next], &guess)?;
        if sol.converged() {
            step = if Some(next) == stick_end {
                SCOUT_SLIP_STEP
            } else if sol.iterations <= 5 {
                (2 * step).min(SCOUT_MAX_STEP)
            } else {
                step
            };
            tracker.record(grid[next], &sol, false);
            at = next;
            last = sol;
        } else if step > 1 {
            step /= 2;
        } else {
            return Ok(None);
        }
    }
    Ok(Some(last))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::error::StopReason;

    /// A point at Ω = `omega` whose coefficients are all `a`.
    fn point(omega: f64, a: f64, converged: bool) -> SweepPoint {
        SweepPoint {
            omega,
            branch: Branch::Down,
            solution: Solution {
                coeffs: vec![a; 3],
                iterations: 3,
                residual: 0.0,
                step: 0.0,
                reason: if converged {
                    StopReason::Converged
                } else {
                    StopReason::MaxIterations
                },
                device_residual: None,
            },
            restarted: false,
        }
    }

    /// The segment over Ω = `from..to` with a = Ω + `shift`, its outputs the Ωs, and its check
    /// points from Ω = `to` on with a = Ω + `check.0` (converged, but the last one only where
    /// `check.1`).
    fn finished(from: usize, to: usize, shift: f64, check: Option<(f64, bool)>) -> Finished<f64> {
        let points: Vec<SweepPoint> = (from..to)
            .map(|i| point(i as f64, i as f64 + shift, true))
            .collect();
        let mut tracker = Tracker::default();
        for p in &points {
            tracker.record(p.omega, &p.solution, false);
        }
        Finished {
            outputs: points.iter().map(|p| p.omega).collect(),
            points,
            check: check.map_or(vec![], |(shift, ok)| {
                (to..to + CHECK_POINTS)
                    .map(|i| {
                        let w = i as f64;
                        point(w, w + shift, ok || i + 1 < to + CHECK_POINTS)
                    })
                    .collect()
            }),
            tracker,
            subdivided: 1,
            stats: NewtonStats {
                points: to - from,
                ..Default::default()
            },
        }
    }

    /// Segments are kept where their first points are the solutions the one before reached,
    /// and redone from the state after the point before them where one of those differs, a
    /// check point did not converge, or there is no start; a redone segment's own check then
    /// decides the next one. Segments of four points, the sequential solution a = Ω.
    #[test]
    fn assemble_keeps_agreeing_segments_and_redoes_the_others() {
        let seg = |j: usize, shift: f64, check: Option<(f64, bool)>| {
            Some(Ok(finished(4 * j, 4 * j + 4, shift, check)))
        };
        let slots = vec![
            seg(0, 0.0, Some((0.0, true))),
            // Starts on the solutions segment 0 reached: kept.
            seg(1, 0.0, Some((0.0, true))),
            // Starts on another solution: redone.
            seg(2, 10.0, Some((0.0, true))),
            // The scout found no start: redone.
            None,
            // The same solutions as the redone segment 3 reaches, but its last check point
            // did not converge: redone.
            seg(4, 0.0, Some((0.0, true))),
            // Its first point agrees, its second not (the predictor's history differs): redone.
            Some(Ok(Finished {
                points: (20..24)
                    .map(|i| point(i as f64, i as f64 + if i == 21 { 1e-3 } else { 0.0 }, true))
                    .collect(),
                ..finished(20, 24, 0.0, None)
            })),
        ];
        let start = Finished {
            subdivided: 5,
            ..finished(0, 0, 0.0, None)
        };
        let mut redone = 0;
        let mut calls = vec![];
        let done = assemble(slots, start, &mut redone, |j, state| {
            let (w, a) = state.last().expect("a converged point before");
            calls.push((j, w, a[0]));
            // The redo of segment 3 reaches segment 4 without converging its last check.
            let check = (j < 5).then_some((0.0, j != 3));
            Ok(finished(4 * j, 4 * j + 4, 0.0, check))
        })
        .unwrap();
        // Each redo goes on from the state after the point before it.
        assert_eq!(
            calls,
            vec![
                (2, 7.0, 7.0),
                (3, 11.0, 11.0),
                (4, 15.0, 15.0),
                (5, 19.0, 19.0)
            ]
        );
        assert_eq!(redone, 4);
        let a: Vec<f64> = done.points.iter().map(|p| p.solution.coeffs[0]).collect();
        assert_eq!(a, (0..24).map(|i| i as f64).collect::<Vec<_>>());
        assert_eq!(done.outputs, a);
        // Every segment's work counts, the discarded ones' too (segments 2, 4 and 5 ran twice).
        assert_eq!(done.stats.points, 24 + 3 * 4);
        assert_eq!(done.subdivided, 5 + 6);
        assert!(done.check.is_empty());
    }

    /// An error in a segment is the sweep's error.
    #[test]
    fn assemble_passes_a_segment_error_on() {
        let slots = vec![
            Some(Ok(finished(0, 4, 0.0, Some((0.0, true))))),
            Some(Err(Error::Other("segment failed".into()))),
        ];
        let start = finished(0, 0, 0.0, None);
        let r = assemble(slots, start, &mut 0, |_, _| unreachable!("no redo"));
        assert!(matches!(r, Err(Error::Other(m)) if m == "segment failed"));
    }

    /// Uniform work: segment j starts later by the scout, so it gets fewer points; the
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
            let b = balanced_bounds(&stuck, segments, 0.0);
            assert_eq!(b[0], 0);
            assert_eq!(*b.last().unwrap(), stuck.len());
            assert!(b.len() - 1 <= segments);
            assert!(b.windows(2).all(|w| w[1] - w[0] >= MIN_SEGMENT_POINTS));
            // Predicted finishing times within the heaviest point's weight: a cut moves by
            // whole points.
            let fine: Vec<f64> = stuck.iter().map(|&s| fine_weight(s)).collect();
            let coarse: Vec<f64> = stuck.iter().map(|&s| coarse_weight(s)).collect();
            // Each segment but the last also solves the next one's first CHECK_POINTS points.
            let n = stuck.len();
            let finish: Vec<f64> = b
                .windows(2)
                .map(|w| {
                    let end = if w[1] == n { n } else { w[1] + CHECK_POINTS };
                    coarse[..w[0]].iter().sum::<f64>() + fine[w[0]..end].iter().sum::<f64>()
                })
                .collect();
            let (lo, hi) = finish
                .iter()
                .fold((f64::INFINITY, 0.0f64), |(l, h), &t| (l.min(t), h.max(t)));
            if b.len() > 2 && stuck.len() > 100 {
                let heaviest = fine_weight(false);
                assert!(
                    hi - lo <= heaviest + 1e-9,
                    "{b:?}: finishing times {finish:?}"
                );
            }
        }
        // Pure stick then stick-slip (the paper's sweep): the first segment reaches past the
        // pure-stick half, since its points are cheap.
        let stuck: Vec<bool> = (0..441).map(|i| i < 220).collect();
        assert!(balanced_bounds(&stuck, 2, 0.0)[1] > 220);
    }
}
