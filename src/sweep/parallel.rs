//! One sweep on several cores: a continuation is sequential, so the grid of each branch is cut
//! into segments that run in parallel, each a sequential continuation of its worker_state.
//!
//! The cuts are placed by predicted work (pure-stick points are cheaper than stick-slip ones,
//! see [`fine_weight`]). A scout on the calling thread walks the branch from its start and
//! solves the first point of every segment; as soon as a segment's start is known the
//! segment is queued for the workers (woken before the start is solved, so that their
//! wake-up is not waited for), while the scout goes on to the next start. Each segment
//! continues on the fine grid exactly as [`super::sweep`] does (its predictor, retries,
//! subdivision), and also does the caller's per-point work ([`PointWork`], e.g. the sweep.csv
//! columns) on its own points. The calling thread then works as one of the workers.
//!
//! The scout is cheap because it solves a smaller problem: a third of the harmonics on a
//! quarter of the samples, with steps that grow where Newton converges fast. Its solution at a
//! segment's first Ω, padded with zeros for the higher harmonics, is the guess of one full
//! solve there. Where that fails, the scout falls back to full-size coarse steps; where those
//! fail too, the segment is run after the pool from the end of the one before.
//!
//! A prediction is only a prediction, and a core of a shared machine may be slowed for a
//! while: a worker with nothing left to do takes the tail of the running segment that
//! gains most by it ([`tail_split`], weighed by both workers' measured pace). Its own scout
//! walks from that segment's last point to the cut, and the segment stops there.
//!
//! Every segment but the last also solves [`CHECK_POINTS`] points past its end, the next
//! segment's first ones, as the sequential sweep would reach them. The next segment is kept
//! only where they agree ([`coarse_fine::same_solution`]), so that it went on from the state
//! the sequential sweep has there; otherwise it is run again from the continuation state at
//! the end of the segment before. So the points are the sequential sweep's, to the Newton
//! tolerance, even where a scout found another branch.

use super::coarse_fine;
use super::grid::{
    continue_branch, continue_tracker, plan_branches, robust_start, Branch, StartInfo, SweepConfig,
    SweepPoint, SweepResult, Tracker,
};
use crate::analytic::stick;
use crate::error::{Error, Result};
use crate::eval::Evaluator;
use crate::newton::{NewtonStats, Solution};
use crate::params::{HbmSettings, Params};
use crate::solver::Solver;
use std::collections::VecDeque;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Mutex, MutexGuard, OnceLock};
use std::time::Instant;

/// How [`parallel_segments`] cuts a branch.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SegmentOptions {
    /// Segments planned per branch (at least 1, at most one per `MIN_SEGMENT_POINTS` fine
    /// points), and workers: one per core. More than one per core shortens each segment at
    /// the cost of a longer scout; the idle workers' steals balance what the plan did not.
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

/// Work done on every point in the worker that solved it, as soon as it is solved: what the
/// caller would otherwise do in a second parallel pass (which waits for the slowest segment,
/// then wakes the pool again), and part of the work that the cuts and the steals balance.
pub trait PointWork: Sync {
    /// Per-worker state (FFT plans, buffers), made once per worker.
    type Workspace: Send;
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

/// The predicted work over a branch's grid, as prefix sums in the unit of [`fine_weight`]:
/// what the cuts are placed by, and what an idle worker weighs a steal by.
struct Costs {
    /// The grid's pure-stick points (eq. 37), where the scout takes long steps.
    stuck: Vec<bool>,
    /// `fine[i]`: the fine continuation over points `0..i`, the per-point work included.
    fine: Vec<f64>,
    /// `coarse[i]`: the scout's walk over points `0..i`.
    coarse: Vec<f64>,
}

impl Costs {
    /// The costs of a grid whose pure-stick points are `stuck`, with `per_point` added to
    /// every fine point.
    fn new(stuck: Vec<bool>, per_point: f64) -> Costs {
        let n = stuck.len();
        let mut fine = vec![0.0; n + 1];
        let mut coarse = vec![0.0; n + 1];
        for (i, &s) in stuck.iter().enumerate() {
            fine[i + 1] = fine[i] + fine_weight(s) + per_point;
            coarse[i + 1] = coarse[i] + coarse_weight(s);
        }
        Costs {
            stuck,
            fine,
            coarse,
        }
    }

    /// Points in the grid.
    fn len(&self) -> usize {
        self.fine.len() - 1
    }

    /// The fine continuation over `b..e`.
    fn fine(&self, b: usize, e: usize) -> f64 {
        self.fine[e] - self.fine[b]
    }

    /// The scout's walk over `b..e`.
    fn coarse(&self, b: usize, e: usize) -> f64 {
        self.coarse[e] - self.coarse[b]
    }

    /// A segment over `b..e` with its check points past `e` (none at the grid's end).
    fn segment(&self, b: usize, e: usize) -> f64 {
        self.fine(b, (e + CHECK_POINTS).min(self.len()))
    }
}

/// Cuts `0..n` into at most `segments` pieces so that the predicted finishing times are equal:
/// segment 0 starts at once; segment j starts when the scout has reached its first point, so
/// it finishes at coarse(0..b_j) + fine(b_j..b_{j+1}) + fine(b_{j+1}..b_{j+1} + CHECK_POINTS)
/// (the check points, but for the last segment).
/// Returns the bounds b_0 = 0 < … < b_k = n.
fn balanced_bounds(costs: &Costs, segments: usize) -> Vec<usize> {
    let n = costs.len();
    let finish = |b: usize, e: usize| costs.coarse(0, b) + costs.segment(b, e);
    // The bounds a finishing time `tau` allows: each segment as long as it may be, the last
    // one taking the rest.
    let cut = |tau: f64| -> Vec<usize> {
        let mut bounds = vec![0];
        let mut b = 0;
        while b < n {
            let e = if bounds.len() == segments {
                n
            } else {
                // finish(b, e) grows with e: the last e past the minimum that fits, by
                // bisection.
                let (mut lo, mut hi) = ((b + MIN_SEGMENT_POINTS).min(n), n);
                while lo < hi {
                    let mid = (lo + hi).div_ceil(2);
                    if finish(b, mid) <= tau {
                        lo = mid;
                    } else {
                        hi = mid - 1;
                    }
                }
                lo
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
    let (mut lo, mut hi) = (0.0, costs.fine(0, n) + costs.coarse(0, n));
    // To a thousandth of the lightest point's work: the cuts move by whole points.
    while hi - lo > 1e-3 * fine_weight(true) {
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

/// The fewest points a steal leaves to either piece: one more than the check points that
/// decide whether the piece after is kept (a shorter piece could not be checked whole).
/// Shorter than [`MIN_SEGMENT_POINTS`]: a tail is taken at the end, where a few points'
/// imbalance is all that is left, and the gain test weighs the restart's cost.
const MIN_STEAL_POINTS: usize = CHECK_POINTS + 1;

/// A steal's fixed cost beyond the thief's walk, in the unit of [`fine_weight`]: the reduced
/// problem's start and the full-size solve from its padded solution, which takes a couple of
/// iterations more than a continuation step.
const STEAL_OVERHEAD: f64 = 2.5;

/// The least predicted gain for which an idle worker takes a tail: a few points' worth, so
/// that a steal is not made on the prediction's noise (each one costs the victim its check
/// points and the thief its walk).
const STEAL_MIN_GAIN: f64 = 5.0;

/// Where an idle worker cuts a running segment that began at `start`, solves grid index
/// `next` now, last converged at `latest` (where the thief's scout walks from) and ends at
/// `end`. The thief takes `t..end`, the segment stops at `t` and solves its check points
/// there; `t` is chosen so that the later of the two finishes first, the segment's worker
/// taking `slowness` times as long per unit of work as the thief. Returns `t` and the
/// predicted gain over the segment going on alone, in the thief's units, where that gain is
/// at least [`STEAL_MIN_GAIN`]. Both pieces keep [`MIN_STEAL_POINTS`].
fn tail_split(
    costs: &Costs,
    start: usize,
    latest: usize,
    next: usize,
    end: usize,
    slowness: f64,
) -> Option<(usize, f64)> {
    let alone = slowness * costs.segment(next, end);
    let first = (next + 1).max(latest + 1).max(start + MIN_STEAL_POINTS);
    let last = end.checked_sub(MIN_STEAL_POINTS)?;
    (first..=last)
        .map(|t| {
            let victim = slowness * costs.segment(next, t);
            let thief = STEAL_OVERHEAD + costs.coarse(latest, t) + costs.segment(t, end);
            (t, alone - victim.max(thief))
        })
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .filter(|&(_, gain)| gain >= STEAL_MIN_GAIN)
}

/// A fine segment of a branch: the grid points `start..end` of the branch, from `solution`.
struct Segment {
    start: usize,
    end: usize,
    solution: Solution,
}

/// How a parallel sweep went: its Newton counters and its segments (`sweep --strategy
/// segments` writes it to DIR/segments.json).
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct SegmentReport {
    /// Newton's counters over the scouts' full-size solves and all segments (the reduced
    /// problem's solves not included: they are a fraction of the size).
    pub stats: NewtonStats,
    /// The reduced problem's counters (the scouts' walks).
    pub scout_stats: NewtonStats,
    /// Segments planned and run, over all branches (tails taken by idle workers not counted).
    pub segments: usize,
    /// Tails of running segments that idle workers took, over all branches.
    pub stolen: usize,
    /// Segments and tails run again from the end of the one before, because no start was
    /// found for them or their start was not the sequential sweep's solution.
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
}

/// A segment's outcome, `None` where no start was found for it.
type Slot<T> = Option<Result<Finished<T>>>;

/// The grid points `start..end` of a branch and what became of them.
struct Piece<T> {
    start: usize,
    end: usize,
    slot: Slot<T>,
}

/// A segment being run, as the idle workers see it.
struct Live {
    start: usize,
    /// The grid index it solves now (one past its last point).
    next: usize,
    /// Where it stops: lowered where an idle worker takes its tail.
    end: usize,
    /// Its last converged point, (grid index, solution): where a thief's scout walks from.
    latest: Option<(usize, Solution)>,
    /// When it started, for its worker's pace.
    since: Instant,
    running: bool,
}

/// What the workers of a branch share, under its lock.
struct SharedWork<T> {
    /// Segments whose first point the scout has solved, not yet taken by a worker.
    queue: VecDeque<Segment>,
    live: Vec<Live>,
    pieces: Vec<Piece<T>>,
    /// The spawned workers' Newton counters, full size and reduced, and subdivisions.
    stats: NewtonStats,
    scout_stats: NewtonStats,
    subdivided: usize,
    stolen: usize,
}

/// What idle workers poll without taking the lock, which the running segments take at
/// every point (a contended lock would park them).
#[derive(Default)]
struct Signals {
    /// The scout may still queue segments.
    open: AtomicBool,
    /// Segments in the queue.
    queued: AtomicUsize,
    /// Spawned workers inside their loop.
    busy: AtomicUsize,
}

/// Closes the scout's queue when dropped, on every path out of the scout (errors included),
/// so that no worker waits for segments that will not come.
struct CloseOnDrop<'a>(&'a AtomicBool);

impl Drop for CloseOnDrop<'_> {
    fn drop(&mut self) {
        self.0.store(false, Ordering::Release);
    }
}

/// A worker's next job.
enum Task {
    Run(Segment),
    /// The tail `start..end` of the running segment `victim` (its index in `live`), to be
    /// reached by a scout from the segment's last converged point, `solution` at grid index
    /// `from`.
    Steal {
        victim: usize,
        from: usize,
        solution: Solution,
        start: usize,
        end: usize,
    },
}

/// Where the pace of a worker is not known, or too short a run to tell: both alike.
const PACE_MIN_POINTS: usize = 16;

/// How much slower one worker may be judged than another: the pace is measured on a few
/// hundred microseconds of a noisy machine.
const PACE_RATIO_LIMIT: f64 = 2.0;

impl<T> SharedWork<T> {
    fn new() -> SharedWork<T> {
        SharedWork {
            queue: VecDeque::new(),
            live: Vec::new(),
            pieces: Vec::new(),
            stats: NewtonStats::default(),
            scout_stats: NewtonStats::default(),
            subdivided: 0,
            stolen: 0,
        }
    }

    /// A queued segment, else the tail of the running segment whose cut gains the most, else
    /// nothing. `pace` is the asking worker's, seconds per unit of predicted work.
    fn next_task(
        &mut self,
        costs: Option<&Costs>,
        pace: Option<f64>,
        now: Instant,
    ) -> Option<Task> {
        if let Some(seg) = self.queue.pop_front() {
            return Some(Task::Run(seg));
        }
        let costs = costs?;
        let (victim, t) = self
            .live
            .iter()
            .enumerate()
            .filter(|(_, l)| l.running)
            .filter_map(|(i, l)| {
                let (latest, _) = l.latest.as_ref()?;
                // The victim's time per unit against the thief's, where both are known.
                let victim_pace = (l.next - l.start >= PACE_MIN_POINTS).then(|| {
                    now.duration_since(l.since).as_secs_f64() / costs.fine(l.start, l.next)
                });
                let slowness = match (victim_pace, pace) {
                    (Some(v), Some(p)) if p > 0.0 => {
                        (v / p).clamp(1.0 / PACE_RATIO_LIMIT, PACE_RATIO_LIMIT)
                    }
                    _ => 1.0,
                };
                let (t, gain) = tail_split(costs, l.start, *latest, l.next, l.end, slowness)?;
                Some((i, t, gain))
            })
            .max_by(|a, b| a.2.total_cmp(&b.2))
            .map(|(i, t, _)| (i, t))?;
        let live = &mut self.live[victim];
        let (from, solution) = live.latest.clone().expect("a victim has a converged point");
        let end = std::mem::replace(&mut live.end, t);
        self.stolen += 1;
        Some(Task::Steal {
            victim,
            from,
            solution,
            start: t,
            end,
        })
    }
}

/// Yields where spinning waits have run less than [`SPIN_LIMIT`] rounds, then sleeps a little
/// per round: a wait of tens of µs (the usual one) is not paid a wake-up, and a pool with more
/// threads than cores does not spin away the time of the thread it waits for.
fn backoff(spins: &mut u32) {
    if *spins < SPIN_LIMIT {
        *spins += 1;
        std::hint::spin_loop();
        std::thread::yield_now();
    } else {
        std::thread::sleep(std::time::Duration::from_micros(20));
    }
}

/// Rounds of yielding before a waiting thread sleeps: ~0.5 ms on the 2-core guest (a yield
/// takes 0.17 µs there), several times the usual wait.
const SPIN_LIMIT: u32 = 3000;

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().expect("no panic while holding the lock")
}

/// Keeps `latest` the segment's last converged point, reusing its buffer.
fn publish(latest: &mut Option<(usize, Solution)>, index: usize, solution: &Solution) {
    match latest {
        Some((i, s)) => {
            // Every field, so that a new one is not forgotten here.
            let Solution {
                coeffs,
                iterations,
                residual,
                step,
                reason,
                device_residual,
            } = solution;
            *i = index;
            s.coeffs.clone_from(coeffs);
            s.iterations = *iterations;
            s.residual = *residual;
            s.step = *step;
            s.reason = *reason;
            s.device_residual = *device_residual;
        }
        None => *latest = Some((index, solution.clone())),
    }
}

/// A worker's own solver (with its evaluator), per-point workspace and scout.
struct Worker<S> {
    solver: Solver<'static>,
    workspace: S,
    scout: Option<Scout>,
    /// Seconds per unit of predicted work over its last segment: how fast this worker's
    /// core runs now, to weigh a steal by.
    pace: Option<f64>,
}

impl<S> Worker<S> {
    fn new<E: Evaluator + 'static>(settings: HbmSettings, ev: E, workspace: S) -> Worker<S> {
        Worker {
            solver: Solver::new(Box::new(ev), settings),
            workspace,
            scout: None,
            pace: None,
        }
    }

    /// The scout at grid index `from`, on `solution`: this worker's, reused.
    fn scout(&mut self, cfg: &SweepConfig, branch: Branch, from: usize, solution: Solution) {
        match &mut self.scout {
            Some(scout) => {
                scout.branch = branch;
                scout.from = from;
                scout.solution = solution;
            }
            None => self.scout = Some(Scout::new(cfg, branch, from, solution)),
        }
    }

    /// The reduced problem's counters of its scout.
    fn scout_stats(&self) -> NewtonStats {
        self.scout
            .as_ref()
            .map_or_else(NewtonStats::default, Scout::reduced_stats)
    }
}

/// Runs the sweep of `cfg` with its branches cut into segments that run on the current rayon
/// pool. `make_evaluator` gives each worker its own evaluator.
/// The result has the points in the order of [`super::sweep`] and the same starts.
pub fn parallel_segments<E, F>(
    cfg: &SweepConfig,
    options: SegmentOptions,
    make_evaluator: F,
) -> Result<SweepResult>
where
    E: Evaluator + 'static,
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
    E: Evaluator + 'static,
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
    E: Evaluator + 'static,
    F: Fn() -> Result<E> + Sync,
    W: PointWork,
{
    let segments = options.segments.max(1);
    let stride = options.coarse_stride.max(1);
    let mut worker_state = Worker::new(cfg.settings, make_evaluator()?, work.workspace());
    let mut points = Vec::new();
    let mut outputs = Vec::new();
    let mut starts = Vec::new();
    let mut subdivided = 0;
    let mut report = SegmentReport::default();
    for (grid, branch) in plan_branches(cfg) {
        let branch_run = BranchRun {
            cfg,
            grid: &grid,
            branch,
            stride,
            make_evaluator: &make_evaluator,
            work,
            segments,
            plan: OnceLock::new(),
        };
        let (start, done) = branch_run.run(&mut worker_state, &mut report)?;
        starts.push(start);
        points.extend(done.points);
        outputs.extend(done.outputs);
        subdivided += done.subdivided;
    }
    report.stats.add(&worker_state.solver.stats());
    report.scout_stats.add(&worker_state.scout_stats());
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

/// One branch of a parallel sweep: what its workers share.
struct BranchRun<'a, F, W> {
    cfg: &'a SweepConfig,
    grid: &'a [f64],
    branch: Branch,
    stride: usize,
    make_evaluator: &'a F,
    work: &'a W,
    /// Segments to plan.
    segments: usize,
    /// The predicted work of the grid's points and the planned cuts, made by the calling
    /// thread before it queues segment 0, then read by the workers.
    plan: OnceLock<Plan>,
}

/// A branch's predicted work and its planned cuts (see [`balanced_bounds`]).
struct Plan {
    costs: Costs,
    bounds: Vec<usize>,
}

impl<F, W, E> BranchRun<'_, F, W>
where
    E: Evaluator + 'static,
    F: Fn() -> Result<E> + Sync,
    W: PointWork,
{
    /// The branch's start and points, cut into up to `segments` segments. The calling
    /// thread solves the start, runs the scout, then works as one of the workers; `worker_state`
    /// is its own, and runs whatever must be redone after the pool.
    fn run(
        &self,
        worker_state: &mut Worker<W::Workspace>,
        report: &mut SegmentReport,
    ) -> Result<(StartInfo, Finished<W::Output>)> {
        let (params, grid) = (&self.cfg.params, self.grid);
        let n = grid.len();
        let segments = self.segments;
        let board = Mutex::new(SharedWork::new());
        let signals = Signals {
            open: AtomicBool::new(true),
            ..Signals::default()
        };
        let cut = segments > 1 && n >= 2 * MIN_SEGMENT_POINTS;
        let (start, sequential) = rayon::scope(|scope| -> Result<_> {
            let (board, signals) = (&board, &signals);
            let _close = CloseOnDrop(&signals.open);
            // The workers are woken first, so that their wake-up (tens of µs on a virtual
            // machine) passes while this thread plans the cuts and solves the start; the cuts
            // first, as they need only the grid, so that segment 0 is queued as soon as the
            // start is solved. (Not planned by a worker: a thread that waits for another's
            // plan is parked, and waking it costs more than the plan.)
            if cut {
                for _ in 1..segments {
                    scope.spawn(move |_| self.worker(board, signals));
                }
                self.plan();
            }
            let w0 = grid[0];
            let (start, method) = robust_start(&mut worker_state.solver, params, w0)?;
            let info = StartInfo {
                branch: self.branch,
                omega: w0,
                in_pure_stick: stick::is_pure_stick(params, w0),
                method,
            };
            // Too short to cut, or no converged start to continue from: one sequential
            // segment.
            if !cut || !start.converged() {
                report.segments += 1;
                let done = self.continuation(worker_state, 0, n, Origin::Solution(start), None)?;
                return Ok((info, Some(done)));
            }
            let Plan { costs, bounds } = self.plan();
            report.segments += bounds.len() - 1;
            let queue = |seg: Segment| {
                lock(board).queue.push_back(seg);
                signals.queued.fetch_add(1, Ordering::Release);
            };
            // Segment 0's start is known: it runs at once, while the scout goes on.
            queue(Segment {
                start: 0,
                end: bounds[1],
                solution: start.clone(),
            });
            worker_state.scout(self.cfg, self.branch, 0, start);
            let mut subdivided = 0;
            for w in bounds[1..].windows(2) {
                let (b, e) = (w[0], w[1]);
                match self.reach(worker_state, costs, b, &mut subdivided)? {
                    Some(solution) => queue(Segment {
                        start: b,
                        end: e,
                        solution,
                    }),
                    None => lock(board).pieces.push(Piece {
                        start: b,
                        end: e,
                        slot: None,
                    }),
                }
            }
            lock(board).subdivided += subdivided;
            drop(_close);
            self.work_loop(board, signals, worker_state);
            // The others' last segments: waited for here rather than in the scope, whose
            // sleeping wait costs a wake-up.
            let mut spins = 0;
            while signals.busy.load(Ordering::Acquire) > 0 {
                backoff(&mut spins);
            }
            Ok((info, None))
        })?;
        if let Some(done) = sequential {
            return Ok((start, done));
        }
        // This thread's work loop emptied the queue; a piece that were missing all the same
        // would stop `assemble`, which checks that the pieces tile the grid.
        let mut board = board.into_inner().expect("no panic while holding the lock");
        board.pieces.sort_by_key(|p| p.start);
        report.stats.add(&board.stats);
        report.scout_stats.add(&board.scout_stats);
        report.stolen += board.stolen;
        let begin = Finished {
            points: Vec::with_capacity(n),
            outputs: Vec::with_capacity(n),
            check: Vec::new(),
            tracker: Tracker::default(),
            subdivided: board.subdivided,
        };
        let done = assemble(board.pieces, begin, &mut report.redone, |b, e, tracker| {
            self.continuation(worker_state, b, e, Origin::Tracker(tracker), None)
        })?;
        if done.points.len() != n {
            return Err(Error::Other(format!(
                "parallel sweep: {} of {n} points came back",
                done.points.len()
            )));
        }
        Ok((start, done))
    }

    /// `worker_state`'s scout on to grid index `to` (see [`Scout::reach`]).
    fn reach(
        &self,
        worker_state: &mut Worker<W::Workspace>,
        costs: &Costs,
        to: usize,
        subdivided: &mut usize,
    ) -> Result<Option<Solution>> {
        let scout = worker_state
            .scout
            .as_mut()
            .expect("the scout is set before it walks");
        let (params, grid) = (&self.cfg.params, self.grid);
        scout.reach(
            &mut worker_state.solver,
            params,
            grid,
            to,
            &costs.stuck,
            self.stride,
            subdivided,
        )
    }

    /// The branch's predicted work and cuts, made on the first call.
    fn plan(&self) -> &Plan {
        self.plan.get_or_init(|| {
            let params = &self.cfg.params;
            let stuck = self
                .grid
                .iter()
                .map(|&w| stick::is_pure_stick(params, w))
                .collect();
            let costs = Costs::new(stuck, self.work.weight());
            let bounds = balanced_bounds(&costs, self.segments);
            Plan { costs, bounds }
        })
    }

    /// A spawned pool task: makes its own solver and evaluator, waits while the scout may
    /// still queue segments, then works until nothing is left worth taking.
    fn worker(&self, board: &Mutex<SharedWork<W::Output>>, signals: &Signals) {
        signals.busy.fetch_add(1, Ordering::AcqRel);
        // Where its evaluator cannot be made, the worker takes nothing: the calling thread's
        // own work loop runs what it leaves in the queue.
        if let Ok(ev) = (self.make_evaluator)() {
            let mut worker_state = Worker::new(self.cfg.settings, ev, self.work.workspace());
            self.work_loop(board, signals, &mut worker_state);
            let mut b = lock(board);
            b.stats.add(&worker_state.solver.stats());
            b.scout_stats.add(&worker_state.scout_stats());
        }
        signals.busy.fetch_sub(1, Ordering::AcqRel);
    }

    /// Runs queued segments, then tails of running ones, on `worker_state`, until the scout is done
    /// and nothing is left worth taking. Idle while the scout works, it waits spinning: the
    /// wait is short and a sleeping thread takes long to wake.
    fn work_loop(
        &self,
        board: &Mutex<SharedWork<W::Output>>,
        signals: &Signals,
        worker_state: &mut Worker<W::Workspace>,
    ) {
        loop {
            let mut spins = 0;
            while signals.open.load(Ordering::Acquire)
                && signals.queued.load(Ordering::Acquire) == 0
            {
                backoff(&mut spins);
            }
            let costs = self.plan.get().map(|p| &p.costs);
            let task = lock(board).next_task(costs, worker_state.pace, Instant::now());
            let seg = match task {
                None if signals.open.load(Ordering::Acquire) => continue,
                None => return,
                Some(Task::Run(seg)) => {
                    signals.queued.fetch_sub(1, Ordering::AcqRel);
                    seg
                }
                Some(Task::Steal {
                    victim,
                    from,
                    solution,
                    start,
                    end,
                }) => {
                    let costs = &self.plan.get().expect("steals follow the plan").costs;
                    worker_state.scout(self.cfg, self.branch, from, solution);
                    let mut subdivided = 0;
                    let found = self.reach(worker_state, costs, start, &mut subdivided);
                    lock(board).subdivided += subdivided;
                    let slot = match found {
                        Ok(Some(solution)) => {
                            self.live_segment(board, worker_state, start, end, solution);
                            continue;
                        }
                        Ok(None) => None,
                        Err(e) => Some(Err(e)),
                    };
                    let mut b = lock(board);
                    // No start: the tail goes back to its segment where that has not
                    // stopped at the cut yet, else it is run after the pool from the state
                    // before it.
                    let live = &mut b.live[victim];
                    if slot.is_none() && live.running && live.end == start && live.next < start {
                        live.end = end;
                    } else {
                        b.pieces.push(Piece { start, end, slot });
                    }
                    continue;
                }
            };
            self.live_segment(board, worker_state, seg.start, seg.end, seg.solution);
        }
    }

    /// Runs the segment `start..end` from `solution` where idle workers can see it and take
    /// its tail; measures the worker's pace on it.
    fn live_segment(
        &self,
        board: &Mutex<SharedWork<W::Output>>,
        worker_state: &mut Worker<W::Workspace>,
        start: usize,
        end: usize,
        solution: Solution,
    ) {
        let since = Instant::now();
        let id = {
            let mut b = lock(board);
            // Its tail may be taken from the start on: the first point is known.
            b.live.push(Live {
                start,
                next: start + 1,
                end,
                latest: solution.converged().then(|| (start, solution.clone())),
                since,
                running: true,
            });
            b.live.len() - 1
        };
        let from = Origin::Solution(solution);
        let out = self.continuation(worker_state, start, end, from, Some((board, id)));
        let mut b = lock(board);
        let live = &mut b.live[id];
        live.running = false;
        let end = live.end;
        if end - start >= PACE_MIN_POINTS {
            let costs = &self
                .plan
                .get()
                .expect("live segments follow the plan")
                .costs;
            worker_state.pace = Some(since.elapsed().as_secs_f64() / costs.segment(start, end));
        }
        b.pieces.push(Piece {
            start,
            end,
            slot: Some(out),
        });
    }

    /// The sweep's continuation over `grid[start..end]` with the per-point work, then the
    /// check points past its end (where that is not the grid's end). Where `live` names the
    /// segment on a board, each point is published there and the end read back, since an
    /// idle worker may take the tail.
    fn continuation(
        &self,
        worker_state: &mut Worker<W::Workspace>,
        start: usize,
        end: usize,
        from: Origin,
        live: Option<(&Mutex<SharedWork<W::Output>>, usize)>,
    ) -> Result<Finished<W::Output>> {
        let (params, grid, branch) = (&self.cfg.params, self.grid, self.branch);
        let n = grid.len();
        let Worker {
            solver, workspace, ..
        } = worker_state;
        let mut points = Vec::with_capacity(end - start);
        let mut outputs = Vec::with_capacity(end - start);
        // Records the point at grid index i; returns where the segment ends now. The point
        // is published before its work, which may take long, so that the idle workers see
        // where the continuation is.
        let planned_end = end;
        let mut record = |point: SweepPoint, i: usize| {
            let end = match live {
                Some((board, id)) => {
                    let mut b = lock(board);
                    let live = &mut b.live[id];
                    live.next = i + 1;
                    if point.solution.converged() {
                        publish(&mut live.latest, i, &point.solution);
                    }
                    live.end
                }
                None => planned_end,
            };
            outputs.push(self.work.run(workspace, &point));
            points.push(point);
            end
        };
        let mut end = end;
        let (mut tracker, first) = match from {
            Origin::Solution(solution) => {
                let tracker = Tracker::start(grid[start], &solution);
                let point = SweepPoint {
                    omega: grid[start],
                    branch,
                    solution,
                    restarted: false,
                };
                end = record(point, start);
                (tracker, start + 1)
            }
            Origin::Tracker(tracker) => (tracker, start),
        };
        let mut subdivided = 0;
        let mut i = first;
        while i < end {
            let step = tracker.step(solver, params, grid[i], &mut subdivided)?;
            let point = SweepPoint {
                omega: grid[i],
                branch,
                solution: step.solution,
                restarted: step.restarted,
            };
            end = record(point, i);
            i += 1;
        }
        let mut check = Vec::new();
        if end < n {
            // On a copy: the next segment, if redone, goes on from the state before these.
            let mut ahead = tracker.clone();
            let steps = &grid[end..(end + CHECK_POINTS).min(n)];
            let mut sub = 0;
            continue_tracker(
                solver, params, steps, &mut ahead, branch, &mut sub, &mut check,
            )?;
        }
        Ok(Finished {
            points,
            outputs,
            check,
            tracker,
            subdivided,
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

/// Puts the pieces of a branch together in order (sorted by start, tiling the grid from 0),
/// onto `done`. A segment is kept where its first points are the solutions the segment before
/// reached there (its `check`, all converged); otherwise (no start found, another solution,
/// or a check point that did not converge) `redo(start, end, state)` runs it again from the
/// continuation's state after the point before it, as the sequential sweep would. `redone`
/// counts those.
fn assemble<T>(
    pieces: Vec<Piece<T>>,
    mut done: Finished<T>,
    redone: &mut usize,
    mut redo: impl FnMut(usize, usize, Tracker) -> Result<Finished<T>>,
) -> Result<Finished<T>> {
    let mut at = 0;
    for Piece { start, end, slot } in pieces {
        if start != at || end <= start {
            return Err(Error::Other(format!(
                "parallel sweep: a segment over {start}..{end} where one from {at} was due"
            )));
        }
        at = end;
        let check = std::mem::take(&mut done.check);
        let segment = match slot.transpose()? {
            // Segment 0, from the branch's own start.
            Some(seg) if start == 0 => seg,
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
            _ => {
                *redone += 1;
                if done.points.is_empty() {
                    return Err(Error::Other("parallel sweep: segment 0 is missing".into()));
                }
                redo(start, end, std::mem::take(&mut done.tracker))?
            }
        };
        done.points.extend(segment.points);
        done.outputs.extend(segment.outputs);
        done.check = segment.check;
        done.tracker = segment.tracker;
        done.subdivided += segment.subdivided;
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

/// The scout's state: the last point it reached, at full size.
struct Scout {
    /// The reduced problem's solver (CPU: the scout only makes guesses).
    reduced: Option<Solver<'static>>,
    branch: Branch,
    /// Grid index of `solution`.
    from: usize,
    solution: Solution,
}

impl Scout {
    /// The scout of a branch that starts from `solution` at its first grid point.
    fn new(cfg: &SweepConfig, branch: Branch, from: usize, solution: Solution) -> Scout {
        Scout {
            reduced: scout_settings(&cfg.settings).map(|s| {
                let mut solver = Solver::cpu_sequential(s);
                solver.newton_mut().parallel = true;
                solver
            }),
            branch,
            from,
            solution,
        }
    }

    /// The reduced problem's Newton counters so far.
    fn reduced_stats(&self) -> NewtonStats {
        self.reduced
            .as_ref()
            .map_or_else(NewtonStats::default, Solver::stats)
    }

    /// The converged full-size solution at grid index `to` (> the last one reached), or
    /// `None` where neither the reduced walk nor full-size coarse steps reach it.
    #[allow(clippy::too_many_arguments)]
    fn reach(
        &mut self,
        solver: &mut Solver,
        params: &Params,
        grid: &[f64],
        to: usize,
        stuck: &[bool],
        stride: usize,
        subdivided: &mut usize,
    ) -> Result<Option<Solution>> {
        let mut found = None;
        if let Some(small) = &mut self.reduced {
            let dim = small.settings().n_coeffs();
            // The full solution, cut to the reduced harmonics, solved again in the reduced
            // problem: the walk needs a converged start there.
            let guess = &self.solution.coeffs[..dim];
            let start = small.solve_one(params, grid[self.from], guess)?;
            if start.converged() {
                let walked = walk(small, params, grid, self.from, to, start, stride, stuck)?;
                if let Some(reduced_solution) = walked {
                    let mut guess = reduced_solution.coeffs;
                    guess.resize(solver.settings().n_coeffs(), 0.0);
                    let lifted = solver.solve_one(params, grid[to], &guess)?;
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
                solver,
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
    solver: &mut Solver,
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
        let sol = solver.solve_one(params, grid[next], &guess)?;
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
        let piece = |j: usize, slot| Piece {
            start: 4 * j,
            end: 4 * j + 4,
            slot,
        };
        let slots = vec![
            piece(0, seg(0, 0.0, Some((0.0, true)))),
            // Starts on the solutions segment 0 reached: kept.
            piece(1, seg(1, 0.0, Some((0.0, true)))),
            // Starts on another solution: redone.
            piece(2, seg(2, 10.0, Some((0.0, true)))),
            // The scout found no start: redone.
            piece(3, None),
            // The same solutions as the redone segment 3 reaches, but its last check point
            // did not converge: redone.
            piece(4, seg(4, 0.0, Some((0.0, true)))),
            // Its first point agrees, its second not (the predictor's history differs): redone.
            piece(
                5,
                Some(Ok(Finished {
                    points: (20..24)
                        .map(|i| point(i as f64, i as f64 + if i == 21 { 1e-3 } else { 0.0 }, true))
                        .collect(),
                    ..finished(20, 24, 0.0, None)
                })),
            ),
        ];
        let start = Finished {
            subdivided: 5,
            ..finished(0, 0, 0.0, None)
        };
        let mut redone = 0;
        let mut calls = vec![];
        let done = assemble(slots, start, &mut redone, |b, e, state| {
            assert_eq!(e, b + 4);
            let j = b / 4;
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
        assert_eq!(done.subdivided, 5 + 6);
        assert!(done.check.is_empty());
    }

    /// An error in a segment is the sweep's error.
    #[test]
    fn assemble_passes_a_segment_error_on() {
        let slots = vec![
            Piece {
                start: 0,
                end: 4,
                slot: Some(Ok(finished(0, 4, 0.0, Some((0.0, true))))),
            },
            Piece {
                start: 4,
                end: 8,
                slot: Some(Err(Error::Other("segment failed".into()))),
            },
        ];
        let start = finished(0, 0, 0.0, None);
        let r = assemble(slots, start, &mut 0, |_, _, _| unreachable!("no redo"));
        assert!(matches!(r, Err(Error::Other(m)) if m == "segment failed"));
    }

    /// A tail is cut where the later of the two pieces finishes first: with uniform
    /// stick-slip work the thief, which first walks to the cut, takes a little less than
    /// half; from a victim twice as slow it takes more; both pieces keep MIN_STEAL_POINTS;
    /// too short a remainder is not worth a steal.
    #[test]
    fn tail_split_balances_the_two_pieces() {
        let costs = Costs::new(vec![false; 200], 0.0);
        let (t, gain) = tail_split(&costs, 0, 99, 100, 200, 1.0).expect("worth a steal");
        let victim = costs.segment(100, t);
        let thief = STEAL_OVERHEAD + costs.coarse(99, t) + costs.segment(t, 200);
        // Balanced to within one point's work (the cut moves by whole points).
        assert!(
            (victim - thief).abs() <= fine_weight(false),
            "{victim} vs {thief}"
        );
        assert!(t > 150 && t < 160, "{t}");
        assert!((gain - (costs.segment(100, 200) - victim.max(thief))).abs() < 1e-12);
        // A victim twice as slow keeps fewer points.
        let (slow, _) = tail_split(&costs, 0, 99, 100, 200, 2.0).unwrap();
        assert!(slow < t && slow > 100 + MIN_STEAL_POINTS, "{slow}");
        // Near the end: both pieces keep MIN_STEAL_POINTS, or there is no steal.
        for next in 180..200 {
            if let Some((t, _)) = tail_split(&costs, 0, next - 1, next, 200, 1.0) {
                assert!(t > next && 200 - t >= MIN_STEAL_POINTS, "{next}: {t}");
            }
        }
        assert_eq!(tail_split(&costs, 0, 194, 195, 200, 1.0), None);
        // A segment that has just started keeps its first MIN_STEAL_POINTS.
        let (t, _) = tail_split(&costs, 100, 100, 101, 110, 1.0).unwrap_or((110, 0.0));
        assert!(t >= 100 + MIN_STEAL_POINTS);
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
            let b = balanced_bounds(&Costs::new(stuck.clone(), 0.0), segments);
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
        assert!(balanced_bounds(&Costs::new(stuck, 0.0), 2)[1] > 220);
    }
}
