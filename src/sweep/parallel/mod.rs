//! One sweep on several cores: a continuation is sequential, so the grid of each branch is cut
//! into segments that run in parallel, each a sequential continuation on its own worker.
//!
//! The cuts are placed by predicted work (pure-stick points are cheaper than stick-slip ones,
//! see `plan::fine_weight`). A scout on the calling thread walks the branch from its start and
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
//! gains most by it (`plan::tail_split`, weighed by both workers' measured pace). Its own
//! scout walks from that segment's last point to the cut, and the segment stops there.
//!
//! Every segment but the last also solves `CHECK_POINTS` (three) points past its end, the next
//! segment's first ones, as the sequential sweep would reach them. The next segment is kept
//! only where they agree ([`coarse_fine::same_solution`]), so that it went on from the state
//! the sequential sweep has there; otherwise it is run again from the continuation state at
//! the end of the segment before. So the points are the sequential sweep's, to the Newton
//! tolerance, even where a scout found another branch.
//!
//! Memory: a segment's points past its first `CHECK_POINTS` go to a scratch file of its own
//! ([`PointFile`]) in the caller's folder as they are solved, eight bytes of memory each, and
//! once a branch's pieces are put in order the kept segments' points are handed to the caller's
//! [`PointSink`] in Ω order ([`parallel_segments_into`]); the calls that return a whole
//! [`SweepResult`] give no folder, so the files hold their points and the sink is a `Vec`.
//! The per-point work's outputs ([`PointWork::Output`]) stay in memory (for `NoWork`, `()`).

use super::coarse_fine;
use super::grid::{
    continue_branch, continue_tracker, plan_branches, robust_start, Branch, PointSink, StartInfo,
    SweepConfig, SweepPoint, SweepResult, Tracker,
};
use super::scratch::PointFile;
use crate::analytic::stick;
use crate::error::{Error, Result};
use crate::eval::Evaluator;
use crate::newton::{NewtonStats, Solution};
use crate::params::{HbmSettings, Params};
use crate::solver::Solver;
use std::collections::VecDeque;
use std::path::Path;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Mutex, MutexGuard, OnceLock};
use std::time::Instant;

mod plan;
mod scout;
mod shared;
#[cfg(test)]
mod tests;

use plan::*;
use scout::*;
use shared::*;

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
    /// What the work yields for one point (e.g. its result columns).
    type Output: Send;
    /// A fresh workspace, called once per worker.
    fn workspace(&self) -> Self::Workspace;
    /// The work on one solved point; the outputs come back in the order of the sweep's points.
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
    /// Its first [`CHECK_POINTS`] points (fewer where it is shorter), held: what [`assemble`]
    /// compares with the segment before's `check`.
    first: Vec<SweepPoint>,
    /// The points after those, in order: a scratch file of the run's folder, or held.
    rest: PointFile,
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

impl<T> Finished<T> {
    /// The number of its points.
    fn len(&self) -> usize {
        self.first.len() + self.rest.len()
    }
}

/// A branch's points put together so far: how many went to the sink, the outputs of their
/// work, and what the next piece is checked against and redone from.
struct Assembled<T> {
    /// Points handed to the sink.
    handed: usize,
    outputs: Vec<T>,
    /// The last kept segment's check points (see [`Finished::check`]).
    check: Vec<SweepPoint>,
    /// The continuation's state after the last point handed over.
    tracker: Tracker,
    subdivided: usize,
}

/// A segment's outcome, `None` where no start was found for it.
type Slot<T> = Option<Result<Finished<T>>>;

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
    let mut points = Vec::new();
    let (mut result, outputs, report) =
        parallel_segments_into(cfg, options, make_evaluator, work, None, &mut points)?;
    result.points = points;
    Ok((result, outputs, report))
}

/// [`parallel_segments_with_work`], handing the points to `sink` in the order of
/// [`super::sweep`] instead of holding them: the result's `points` are empty, its starts and
/// counts are the sweep's. While a branch runs, each segment's points past its first few go
/// to a scratch file in `scratch` (a run's staging folder; held in memory where `None`),
/// removed once the sink has them, or when the run fails. The outputs of `work` are held
/// (one per point, in the order of the points).
pub fn parallel_segments_into<E, F, W, S>(
    cfg: &SweepConfig,
    options: SegmentOptions,
    make_evaluator: F,
    work: &W,
    scratch: Option<&Path>,
    sink: &mut S,
) -> Result<(SweepResult, Vec<W::Output>, SegmentReport)>
where
    E: Evaluator + 'static,
    F: Fn() -> Result<E> + Sync,
    W: PointWork,
    S: PointSink + ?Sized,
{
    let segments = options.segments.max(1);
    let stride = options.coarse_stride.max(1);
    let mut worker_state = Worker::new(cfg.settings, make_evaluator()?, work.workspace());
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
            scratch,
            plan: OnceLock::new(),
        };
        let (start, done) = branch_run.run(&mut worker_state, &mut report, sink)?;
        starts.push(start);
        outputs.extend(done.outputs);
        subdivided += done.subdivided;
    }
    report.stats.add(&worker_state.solver.stats());
    report.scout_stats.add(&worker_state.scout_stats());
    Ok((
        SweepResult {
            points: Vec::new(),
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
    /// The folder of the segments' scratch files (none: held).
    scratch: Option<&'a Path>,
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
    /// The branch's start and points, cut into up to `segments` segments; the points go to
    /// `sink` in order once the pieces are put together. The calling thread solves the start,
    /// runs the scout, then works as one of the workers; `worker_state` is its own, and runs
    /// whatever must be redone after the pool.
    fn run<S: PointSink + ?Sized>(
        &self,
        worker_state: &mut Worker<W::Workspace>,
        report: &mut SegmentReport,
        sink: &mut S,
    ) -> Result<(StartInfo, Assembled<W::Output>)> {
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
        let (pieces, subdivided) = match sequential {
            // One segment over the whole grid: handed over as the one piece.
            Some(done) => (
                vec![Piece {
                    start: 0,
                    end: n,
                    slot: Some(Ok(done)),
                }],
                0,
            ),
            None => {
                // This thread's work loop emptied the queue; a piece that were missing all
                // the same would stop `assemble`, which checks that the pieces tile the grid.
                let mut board = board.into_inner().expect("no panic while holding the lock");
                board.pieces.sort_by_key(|p| p.start);
                report.stats.add(&board.stats);
                report.scout_stats.add(&board.scout_stats);
                report.stolen += board.stolen;
                (board.pieces, board.subdivided)
            }
        };
        let begin = Assembled {
            handed: 0,
            outputs: Vec::with_capacity(n),
            check: Vec::new(),
            tracker: Tracker::default(),
            subdivided,
        };
        let done = assemble(pieces, begin, &mut report.redone, sink, |b, e, tracker| {
            self.continuation(worker_state, b, e, Origin::Tracker(tracker), None)
        })?;
        if done.handed != n {
            return Err(Error::WrongLength {
                what: "parallel sweep points",
                expected: n,
                found: done.handed,
            });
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
        let mut first = Vec::with_capacity(CHECK_POINTS.min(end - start));
        let mut rest = PointFile::new(self.scratch)?;
        let mut outputs = Vec::with_capacity(end - start);
        // Records the point at grid index i; returns where the segment ends now. The point
        // is published before its work, which may take long, so that the idle workers see
        // where the continuation is.
        let planned_end = end;
        let mut record = |point: SweepPoint, i: usize| -> Result<usize> {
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
            if first.len() < CHECK_POINTS {
                first.push(point);
            } else {
                rest.push(point)?;
            }
            Ok(end)
        };
        let mut end = end;
        let (mut tracker, first_step) = match from {
            Origin::Solution(solution) => {
                let tracker = Tracker::start(grid[start], &solution);
                let point = SweepPoint {
                    omega: grid[start],
                    branch,
                    solution,
                    restarted: false,
                };
                end = record(point, start)?;
                (tracker, start + 1)
            }
            Origin::Tracker(tracker) => (tracker, start),
        };
        let mut subdivided = 0;
        let mut i = first_step;
        while i < end {
            let step = tracker.step(solver, params, grid[i], &mut subdivided)?;
            let point = SweepPoint {
                omega: grid[i],
                branch,
                solution: step.solution,
                restarted: step.restarted,
            };
            end = record(point, i)?;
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
            first,
            rest,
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
/// onto `done`, handing each kept segment's points to `sink` (where they are read back from
/// its scratch file, which is then removed). A segment is kept where its first points are the
/// solutions the segment before reached there (its `check`, all converged); otherwise (no
/// start found, another solution, or a check point that did not converge)
/// `redo(start, end, state)` runs it again from the continuation's state after the point
/// before it, as the sequential sweep would. `redone` counts those.
fn assemble<T, S: PointSink + ?Sized>(
    pieces: Vec<Piece<T>>,
    mut done: Assembled<T>,
    redone: &mut usize,
    sink: &mut S,
    mut redo: impl FnMut(usize, usize, Tracker) -> Result<Finished<T>>,
) -> Result<Assembled<T>> {
    let mut at = 0;
    for Piece { start, end, slot } in pieces {
        if start != at || end <= start {
            return Err(Error::SegmentGap {
                start,
                end,
                due: at,
            });
        }
        at = end;
        let check = std::mem::take(&mut done.check);
        let segment = match slot.transpose()? {
            // Segment 0, from the branch's own start.
            Some(seg) if start == 0 => seg,
            Some(seg)
                if !check.is_empty()
                    && check.len() <= seg.len()
                    && check.iter().zip(&seg.first).all(|(c, p)| {
                        c.solution.converged()
                            && p.solution.converged()
                            && coarse_fine::same_solution(&c.solution.coeffs, &p.solution.coeffs)
                    }) =>
            {
                seg
            }
            _ => {
                *redone += 1;
                if done.handed == 0 {
                    return Err(Error::SegmentGap { start, end, due: 0 });
                }
                redo(start, end, std::mem::take(&mut done.tracker))?
            }
        };
        let Finished {
            first,
            rest,
            outputs,
            check,
            tracker,
            subdivided,
        } = segment;
        done.handed += first.len() + rest.len();
        for point in first {
            sink.accept(point)?;
        }
        for point in rest.into_points()? {
            sink.accept(point?)?;
        }
        done.outputs.extend(outputs);
        done.check = check;
        done.tracker = tracker;
        done.subdivided += subdivided;
    }
    Ok(done)
}
