//! Fine 1-D sweeps as a few large batches: a coarse continuation, then every fine point at once.
//!
//! 1. **Coarse**: the sequential sweep ([`crate::sweep::sweep`]'s algorithm) on every k-th
//!    point of the fine grid, plus probe sweeps up and down the whole coarse grid, which find
//!    the branches of hysteresis regions.
//! 2. **Batch**: every fine point in one Newton batch, each from a guess interpolated linearly
//!    between the two bracketing coarse solutions of its branch.
//! 3. **Replay**: the sequential sweep is replayed on the fine grid. Its step at point j is a
//!    Newton solve from the predictor through the three previous converged points; wherever those
//!    points coincide with the batch solutions, that predictor is known before the replay, so
//!    all those solves run as one more batch. The replay then walks the grid in order and takes
//!    a batched solve only where its predictor equals, to 1e-9, the one the sequential sweep
//!    would form; elsewhere (a point the batch did not converge, or where the branch left the
//!    batch's) it solves the point itself, with the sweep's retries (the previous solution,
//!    then subdivided steps). So the primary result is the sequential sweep's, point by point.
//! 4. **Multiplicity**: wherever a converged batch or probe solution differs from the primary
//!    one at the same Ω (‖Δa‖ > 1e-6·(1 + ‖a‖)), both are solutions of the harmonic balance:
//!    the other one is kept as an `alternate` and the Ω intervals are listed as multiplicities.
//!    Nothing is dropped silently.

use super::grid::{
    plan, robust_start, Branch, Direction, Leg, StartInfo, Step, SweepConfig, SweepPoint,
    SweepResult, Tracker,
};
use super::scratch::IndexedPoints;
use crate::analytic::stick;
use crate::error::Result;
use crate::eval::Point;
use crate::linalg::norm;
use crate::newton::Solution;
use crate::params::Params;
use crate::solver::{SinglePoints, Solver};
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::Path;
use std::time::Instant;

/// Two solutions at one Ω are the same where ‖a − b‖ ≤ SAME_SOLUTION·(1 + ‖a‖). Newton stops
/// at ‖Δa‖ ≤ tol·(1 + ‖a‖) with tol = 1e-10 by default, so two converged runs to one solution
/// differ by ~1e-10; distinct branches of the paper's cases differ by 1e-2 and more.
pub const SAME_SOLUTION: f64 = 1e-6;

/// Predictors equal to this relative distance give the same Newton solve (to ~1e-10): the
/// batched replay solve is then the sequential sweep's own.
const SAME_PREDICTOR: f64 = 1e-9;

/// Settings of a coarse-fine sweep.
#[derive(Debug, Clone)]
pub struct CoarseFineConfig {
    /// The problem and the fine grid (`range`) with the direction of the sequential sweep.
    pub sweep: SweepConfig,
    /// The coarse grid takes every `coarse_factor`-th fine point (and the last one).
    pub coarse_factor: usize,
    /// Whether to run the probe sweeps up and down the coarse grid that look for other
    /// branches (hysteresis). Without them only the batch can reveal a second solution.
    pub probes: bool,
}

/// The coarse step of [`CoarseFineConfig::new`] (`sweep --strategy coarse-fine`).
pub const DEFAULT_COARSE_FACTOR: usize = 10;

impl CoarseFineConfig {
    /// The default coarse step: every 10th fine point ([`DEFAULT_COARSE_FACTOR`]).
    pub fn new(sweep: SweepConfig) -> Self {
        CoarseFineConfig {
            sweep,
            coarse_factor: DEFAULT_COARSE_FACTOR,
            probes: true,
        }
    }
}

/// A closed Ω interval where two or more solutions were found.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Multiplicity {
    /// Ω of the interval's first fine point with an alternate.
    pub omega_start: f64,
    /// Ω of its last one.
    pub omega_stop: f64,
    /// Fine grid points in the interval with an alternate solution.
    pub points: usize,
}

/// Wall times of the stages, in seconds.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct CoarseFineTimings {
    /// The coarse continuation (stage 1).
    pub coarse_s: f64,
    /// The fine batch and the batch of the replay's predictors (stages 2 and 3a).
    pub batch_s: f64,
    /// The replay's walk over the fine grid (stage 3b).
    pub replay_s: f64,
    /// The probe sweeps (0 without probes).
    pub probes_s: f64,
    /// The whole sweep, multiplicities included.
    pub total_s: f64,
}

/// Counts that say how much of the work went through batches.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct CoarseFineCounts {
    /// Points of the fine grid.
    pub fine_points: usize,
    /// Points of the coarse grid (every k-th fine point and the last).
    pub coarse_points: usize,
    /// Points whose interpolated guess converged in the first batch.
    pub batch_converged: usize,
    /// Replay steps taken from the batched predictor solves.
    pub replay_batched: usize,
    /// Replay steps solved one at a time (the batch's predictor did not apply, or it failed).
    pub replay_sequential: usize,
    /// Fine points with an alternate solution.
    pub alternates: usize,
    /// Newton iterations summed over the first batch.
    pub batch_iterations: usize,
    /// Newton iterations summed over the replay's batch of predictor solves.
    pub replay_iterations: usize,
}

/// A finished coarse-fine sweep.
#[derive(Debug, Clone, Serialize)]
pub struct CoarseFineResult {
    /// The primary results: the sequential sweep's, in its order (legs concatenated).
    pub sweep: SweepResult,
    /// Other converged solutions at the same Ω as a primary point (another branch), sorted by
    /// Ω; `branch` is the direction of the leg or probe that found them.
    pub alternates: Vec<SweepPoint>,
    /// The Ω intervals with alternates, merged over contiguous fine points.
    pub multiplicities: Vec<Multiplicity>,
    /// How much of the work went through batches.
    pub counts: CoarseFineCounts,
    /// Wall time of each stage.
    pub timings: CoarseFineTimings,
}

/// The coarse indices: every k-th fine index, and the last.
fn coarse_indices(n: usize, k: usize) -> Vec<usize> {
    let mut idx: Vec<usize> = (0..n).step_by(k.max(1)).collect();
    if *idx.last().expect("n >= 1") != n - 1 {
        idx.push(n - 1);
    }
    idx
}

/// Runs the sequential algorithm along `legs` of `grid`, one point at a time. Returns, per
/// grid index, the solutions found (one per leg through it) with their branch.
fn sequential_legs(
    solver: &mut Solver,
    params: &Params,
    grid: &[f64],
    legs: &[Leg],
) -> Result<Vec<Vec<(Branch, Solution)>>> {
    let mut out: Vec<Vec<(Branch, Solution)>> = vec![Vec::new(); grid.len()];
    let mut subdivided = 0;
    for leg in legs {
        let w0 = grid[leg.indices[0]];
        let (s0, _) = robust_start(solver, params, w0)?;
        let mut tr = Tracker::start(w0, &s0);
        out[leg.indices[0]].push((leg.branch, s0));
        for &i in &leg.indices[1..] {
            let w = grid[i];
            let step = match tr.predict(w) {
                Some(g) => {
                    let s = solver.solve_one(params, w, &g)?;
                    tr.repair(solver, params, w, s, &mut subdivided)?
                }
                None => Step {
                    solution: robust_start(solver, params, w)?.0,
                    restarted: true,
                },
            };
            tr.record(w, &step.solution, step.restarted);
            out[i].push((leg.branch, step.solution));
        }
    }
    Ok(out)
}

/// Linear interpolation at fine index `i` between converged coarse solutions, preferring
/// those of `branch`. None where no coarse solution converged on either side.
fn interpolate(
    grid: &[f64],
    coarse_idx: &[usize],
    coarse: &[Vec<(Branch, Solution)>],
    branch: Option<Branch>,
    i: usize,
) -> Option<Vec<f64>> {
    let pick = |c: usize| -> Option<&Solution> {
        let sols = &coarse[c];
        let of_branch = branch.and_then(|b| {
            sols.iter()
                .find(|(bb, s)| *bb == b && s.converged())
                .map(|(_, s)| s)
        });
        of_branch.or_else(|| sols.iter().find(|(_, s)| s.converged()).map(|(_, s)| s))
    };
    // The coarse position of fine index i.
    let pos = coarse_idx.partition_point(|&c| c <= i);
    let left = (0..pos).rev().find_map(|c| pick(c).map(|s| (c, s)));
    let right = (pos.saturating_sub(1)..coarse_idx.len())
        .filter(|&c| coarse_idx[c] >= i)
        .find_map(|c| pick(c).map(|s| (c, s)));
    match (left, right) {
        (Some((cl, sl)), Some((cr, sr))) if coarse_idx[cr] != coarse_idx[cl] => {
            let (wl, wr) = (grid[coarse_idx[cl]], grid[coarse_idx[cr]]);
            let t = (grid[i] - wl) / (wr - wl);
            Some(
                sl.coeffs
                    .iter()
                    .zip(&sr.coeffs)
                    .map(|(a, b)| a + t * (b - a))
                    .collect(),
            )
        }
        (Some((_, s)), _) | (None, Some((_, s))) => Some(s.coeffs.clone()),
        (None, None) => None,
    }
}

fn distance(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y) * (x - y))
        .sum::<f64>()
        .sqrt()
}

/// True where `a` and `b` are the same solution (see [`SAME_SOLUTION`]).
pub fn same_solution(a: &[f64], b: &[f64]) -> bool {
    distance(a, b) <= SAME_SOLUTION * (1.0 + norm(a))
}

/// A batched replay step: the predictor it was solved from, and the solution.
type Predicted = (Vec<f64>, Solution);

/// A fine sweep through batches; see the module documentation.
///
/// Batches run on the solver's evaluator (a device where there is one); single points (the
/// coarse legs, starts, retries) on the host, as they are no work for a device.
pub fn coarse_fine(solver: &mut Solver, cfg: &CoarseFineConfig) -> Result<CoarseFineResult> {
    solver.set_single_points(SinglePoints::OnHost);
    let result = coarse_fine_on(solver, cfg);
    solver.set_single_points(SinglePoints::OnEvaluator);
    result
}

/// What every phase reads: the problem, the fine and coarse grids, the legs of the sweep and
/// the coarse continuation.
struct Phases {
    params: Params,
    grid: Vec<f64>,
    coarse_idx: Vec<usize>,
    coarse_grid: Vec<f64>,
    coarse_legs: Vec<Leg>,
    coarse: Vec<Vec<(Branch, Solution)>>,
    legs: Vec<Leg>,
}

/// The replay's results: the primary points in the sequential sweep's order, and what the
/// multiplicity search needs.
struct Replay {
    points: Vec<SweepPoint>,
    starts: Vec<StartInfo>,
    subdivided: usize,
    /// The converged primary solutions at each fine index (every index here; for a chunked
    /// sweep only where a probe needs them).
    primary: IndexedPoints,
    alternates: IndexedPoints,
    /// Fine indices with an alternate.
    alt_at: Vec<bool>,
}

/// Phase 1, shared by the whole-grid and the chunked map: the sequential continuation on the
/// coarse grid (every `coarse_factor`-th point), and the fine grid's legs.
fn coarse_phase(
    solver: &mut Solver,
    cfg: &CoarseFineConfig,
    params: Params,
    grid: Vec<f64>,
    counts: &mut CoarseFineCounts,
    timings: &mut CoarseFineTimings,
) -> Result<Phases> {
    let t = Instant::now();
    let coarse_idx = coarse_indices(grid.len(), cfg.coarse_factor);
    let coarse_grid: Vec<f64> = coarse_idx.iter().map(|&i| grid[i]).collect();
    counts.coarse_points = coarse_grid.len();
    let coarse_legs = plan(cfg.sweep.direction, &coarse_grid, &params);
    let coarse = sequential_legs(solver, &params, &coarse_grid, &coarse_legs)?;
    timings.coarse_s = t.elapsed().as_secs_f64();
    let legs = plan(cfg.sweep.direction, &grid, &params);
    Ok(Phases {
        params,
        grid,
        coarse_idx,
        coarse_grid,
        coarse_legs,
        coarse,
        legs,
    })
}

fn coarse_fine_on(solver: &mut Solver, cfg: &CoarseFineConfig) -> Result<CoarseFineResult> {
    let t_all = Instant::now();
    let params = cfg.sweep.params.clone();
    let grid = cfg.sweep.range.points();
    let n = grid.len();
    let mut timings = CoarseFineTimings::default();
    let mut counts = CoarseFineCounts {
        fine_points: n,
        ..Default::default()
    };

    // 1. The coarse continuation (the sequential algorithm on the coarse grid).
    let phases = coarse_phase(solver, cfg, params, grid, &mut counts, &mut timings)?;

    // 2-3a. Every fine point in one batch, then the replay's predictors in another.
    let t = Instant::now();
    let mut batch = phases.fine_batch(solver, &mut counts)?;
    let predicted = phases.predictor_batch(solver, &batch, &mut counts)?;
    timings.batch_s = t.elapsed().as_secs_f64();

    // 3b. The replay: the sequential sweep, taking the batched solves where they apply.
    let t = Instant::now();
    let mut replay = phases.replay(solver, predicted, &mut batch, &mut counts)?;
    timings.replay_s = t.elapsed().as_secs_f64();

    // 4. The probes.
    if cfg.probes {
        let t = Instant::now();
        phases.probe(solver, &mut replay)?;
        timings.probes_s = t.elapsed().as_secs_f64();
    }
    let Replay {
        points,
        starts,
        subdivided,
        alternates,
        alt_at,
        ..
    } = replay;
    let alternates = alternates.into_sorted()?.collect::<Result<Vec<_>>>()?;
    counts.alternates = alt_at.iter().filter(|&&x| x).count();
    let multiplicities = multiplicities(&phases.grid, &alt_at);
    timings.total_s = t_all.elapsed().as_secs_f64();
    Ok(CoarseFineResult {
        sweep: SweepResult {
            points,
            starts,
            subdivided,
        },
        alternates,
        multiplicities,
        counts,
        timings,
    })
}

/// The primary points of one chunk of a [`coarse_fine_chunked`] sweep, in the sequential
/// sweep's order: (fine index, branch, solution, restarted as [`SweepPoint::restarted`]).
pub type FineChunk = Vec<(usize, Branch, Solution, bool)>;

/// A finished [`coarse_fine_chunked`] sweep: what [`CoarseFineResult`] holds but the primary
/// points, which went to the caller chunk by chunk.
#[derive(Debug)]
pub struct ChunkedResult {
    /// How each leg started.
    pub starts: Vec<StartInfo>,
    /// Fine points that needed a subdivided step.
    pub subdivided: usize,
    /// As [`CoarseFineResult::alternates`], in a scratch file of the folder the sweep was
    /// given (held where none); [`IndexedPoints::into_sorted`] reads them in that order.
    pub alternates: IndexedPoints,
    /// As [`CoarseFineResult::multiplicities`].
    pub multiplicities: Vec<Multiplicity>,
    /// As [`CoarseFineResult::counts`].
    pub counts: CoarseFineCounts,
    /// As [`CoarseFineResult::timings`].
    pub timings: CoarseFineTimings,
}

/// [`coarse_fine`] with the fine grid solved `chunk` points at a time (the legs' points in
/// sweep order, cut every `chunk`): each chunk's batch, predictor batch and replay run, and its
/// primary points go to `on_chunk`, before the next chunk starts. Memory: a chunk's solutions,
/// the coarse solutions, and a byte or two per fine point (where alternates are, where the
/// probes need a primary solution). The results are [`coarse_fine`]'s: the batches solve each
/// point on its own, the replay carries its three last solutions from chunk to chunk, the
/// probes' coarse sweeps run first (they read only the coarse continuation) so that the replay
/// keeps the primary solutions the probes compare against, and their batch runs at the end, a
/// chunk at a time (as parts of the one batch). Newton keeps factorisations for reuse only in batches of at most 4096 points: a
/// chunked batch follows the rule of the whole batch it is part of (the fine batch's size is
/// known before it; the predictor batch is taken as large as the fine one, which it is unless
/// more than all but 4096 of the fine batch failed).
pub fn coarse_fine_chunked(
    solver: &mut Solver,
    cfg: &CoarseFineConfig,
    chunk: usize,
    scratch: Option<&Path>,
    on_chunk: &mut dyn FnMut(FineChunk) -> Result<()>,
) -> Result<ChunkedResult> {
    solver.set_single_points(SinglePoints::OnHost);
    let result = coarse_fine_chunked_on(solver, cfg, chunk.max(1), scratch, on_chunk);
    solver.set_single_points(SinglePoints::OnEvaluator);
    result
}

fn coarse_fine_chunked_on(
    solver: &mut Solver,
    cfg: &CoarseFineConfig,
    chunk: usize,
    scratch: Option<&Path>,
    on_chunk: &mut dyn FnMut(FineChunk) -> Result<()>,
) -> Result<ChunkedResult> {
    let t_all = Instant::now();
    let params = cfg.sweep.params.clone();
    let grid = cfg.sweep.range.points();
    let n = grid.len();
    let mut timings = CoarseFineTimings::default();
    let mut counts = CoarseFineCounts {
        fine_points: n,
        ..Default::default()
    };
    let phases = coarse_phase(solver, cfg, params, grid, &mut counts, &mut timings)?;
    let params = phases.params.clone();
    let grid = &phases.grid;

    // The probes' coarse sweeps first: where they ask for fine points, the replay keeps the
    // primary solutions.
    let t = Instant::now();
    let probe_jobs = if cfg.probes {
        phases.probe_jobs(solver)?
    } else {
        ProbeJobs::default()
    };
    timings.probes_s = t.elapsed().as_secs_f64();
    let mut wanted = vec![false; n];
    for &(i, _, _) in &probe_jobs.at {
        wanted[i] = true;
    }

    // Every (leg, position) in sweep order, cut into chunks. With a single chunk the batches
    // are the whole ones; otherwise the whole fine batch (every position: each has a guess
    // once any coarse point converged) is larger than a chunk.
    let order: Vec<(usize, usize)> = phases
        .legs
        .iter()
        .enumerate()
        .flat_map(|(s, leg)| (0..leg.indices.len()).map(move |j| (s, j)))
        .collect();
    let whole = if order.len() > chunk {
        Some(order.len())
    } else {
        None
    };
    // Per leg, carried from chunk to chunk: the replay's tracker, and the fine batch's last
    // three solutions (position, solution) for the predictors at the next chunk's start.
    let mut trackers: Vec<Tracker> = phases.legs.iter().map(|_| Tracker::default()).collect();
    let mut tails: Vec<Vec<(usize, Option<Solution>)>> =
        phases.legs.iter().map(|_| Vec::new()).collect();
    let mut starts = Vec::new();
    let mut subdivided = 0;
    let mut alternates = IndexedPoints::new(scratch)?;
    let mut alt_at = vec![false; n];
    let mut primary = IndexedPoints::new(scratch)?;
    for part in order.chunks(chunk) {
        // 2. The chunk's fine batch.
        let t = Instant::now();
        let mut jobs = Vec::new();
        let mut points = Vec::new();
        let mut guesses = Vec::new();
        for &(s, j) in part {
            let leg = &phases.legs[s];
            let i = leg.indices[j];
            if let Some(g) = interpolate(
                grid,
                &phases.coarse_idx,
                &phases.coarse,
                Some(leg.branch),
                i,
            ) {
                jobs.push((s, j));
                points.push(Point {
                    omega: grid[i],
                    params: params.clone(),
                });
                guesses.extend(g);
            }
        }
        let sols = solver.solve_batch_part(&points, &guesses, whole)?;
        let mut batch: BTreeMap<(usize, usize), Solution> = BTreeMap::new();
        for ((s, j), sol) in jobs.into_iter().zip(sols) {
            if sol.converged() {
                counts.batch_converged += 1;
            }
            counts.batch_iterations += sol.iterations;
            batch.insert((s, j), sol);
        }
        // 3a. The chunk's predictors from the batch (the leg's last three batch solutions of
        // the chunk before included).
        let mut pred_jobs: Vec<(usize, usize)> = Vec::new();
        let mut pred_guesses: Vec<Vec<f64>> = Vec::new();
        let mut points = Vec::new();
        let mut guesses = Vec::new();
        for &(s, j) in part {
            if j == 0 {
                continue;
            }
            let leg = &phases.legs[s];
            let tail = tails[s].as_slice();
            let conv = |k: usize| -> Option<&Solution> {
                batch
                    .get(&(s, k))
                    .or_else(|| {
                        tail.iter()
                            .find(|(kk, _)| *kk == k)
                            .and_then(|(_, x)| x.as_ref())
                    })
                    .filter(|x| x.converged())
            };
            let mut tr = Tracker::default();
            let from = j.saturating_sub(3);
            let mut ok = true;
            for k in from..j {
                match conv(k) {
                    Some(sol) => tr.record(grid[leg.indices[k]], sol, false),
                    None => ok = false,
                }
            }
            if !ok {
                continue;
            }
            let i = leg.indices[j];
            let g = tr.predict(grid[i]).expect("a converged point was recorded");
            pred_jobs.push((s, j));
            points.push(Point {
                omega: grid[i],
                params: params.clone(),
            });
            guesses.extend_from_slice(&g);
            pred_guesses.push(g);
        }
        let pred_sols = solver.solve_batch_part(&points, &guesses, whole)?;
        counts.replay_iterations += pred_sols.iter().map(|s| s.iterations).sum::<usize>();
        let mut predicted: BTreeMap<(usize, usize), Predicted> = pred_jobs
            .into_iter()
            .zip(pred_guesses.into_iter().zip(pred_sols))
            .collect();
        // The batch's last three solutions of each leg, for the next chunk's predictors.
        for (s, tail) in tails.iter_mut().enumerate() {
            let Some(&(_, last)) = part.iter().rfind(|(ss, _)| *ss == s) else {
                continue;
            };
            *tail = (last.saturating_sub(2)..=last)
                .map(|k| {
                    let b = batch.get(&(s, k)).cloned().or_else(|| {
                        tail.iter()
                            .find(|(kk, _)| *kk == k)
                            .and_then(|(_, x)| x.clone())
                    });
                    (k, b)
                })
                .collect();
        }
        timings.batch_s += t.elapsed().as_secs_f64();

        // 3b. The replay over the chunk.
        let t = Instant::now();
        let mut out: FineChunk = Vec::with_capacity(part.len());
        for &(s, j) in part {
            let leg = &phases.legs[s];
            let i = leg.indices[j];
            let w = grid[i];
            let step = if j == 0 {
                let (s0, method) = robust_start(solver, &params, w)?;
                starts.push(StartInfo {
                    branch: leg.branch,
                    omega: w,
                    in_pure_stick: stick::is_pure_stick(&params, w),
                    method,
                });
                trackers[s] = Tracker::start(w, &s0);
                Step {
                    solution: s0,
                    restarted: false,
                }
            } else {
                let tr = &mut trackers[s];
                let step = match tr.predict(w) {
                    Some(g) => {
                        let batched = predicted.remove(&(s, j)).filter(|(gb, _)| {
                            distance(gb, &g) <= SAME_PREDICTOR * (1.0 + norm(&g))
                        });
                        let first = match batched {
                            Some((_, sol)) => {
                                counts.replay_batched += 1;
                                sol
                            }
                            None => {
                                counts.replay_sequential += 1;
                                solver.solve_one(&params, w, &g)?
                            }
                        };
                        tr.repair(solver, &params, w, first, &mut subdivided)?
                    }
                    None => {
                        counts.replay_sequential += 1;
                        Step {
                            solution: robust_start(solver, &params, w)?.0,
                            restarted: true,
                        }
                    }
                };
                tr.record(w, &step.solution, step.restarted);
                step
            };
            let (sol, restarted) = (step.solution, step.restarted);
            if sol.converged() && wanted[i] {
                primary.push(i, primary_point(w, leg.branch, &sol))?;
            }
            if let Some(b) = batch.remove(&(s, j)) {
                if b.converged() && sol.converged() && !same_solution(&sol.coeffs, &b.coeffs) {
                    alternates.push(
                        i,
                        SweepPoint {
                            omega: w,
                            branch: leg.branch,
                            solution: b,
                            restarted: false,
                        },
                    )?;
                    alt_at[i] = true;
                }
            }
            out.push((i, leg.branch, sol, restarted));
        }
        timings.replay_s += t.elapsed().as_secs_f64();
        on_chunk(out)?;
    }
    // 4. The probes' batch.
    let t = Instant::now();
    phases.probe_batch(
        solver,
        probe_jobs,
        &mut primary,
        &mut alternates,
        &mut alt_at,
        chunk,
    )?;
    drop(primary);
    timings.probes_s += t.elapsed().as_secs_f64();
    counts.alternates = alt_at.iter().filter(|&&x| x).count();
    let multiplicities = multiplicities(grid, &alt_at);
    timings.total_s = t_all.elapsed().as_secs_f64();
    Ok(ChunkedResult {
        starts,
        subdivided,
        alternates,
        multiplicities,
        counts,
        timings,
    })
}

/// The fine points with alternates, merged into intervals.
fn multiplicities(grid: &[f64], alt_at: &[bool]) -> Vec<Multiplicity> {
    let n = grid.len();
    let mut out = Vec::new();
    let mut i = 0;
    while i < n {
        if alt_at[i] {
            let j0 = i;
            while i < n && alt_at[i] {
                i += 1;
            }
            out.push(Multiplicity {
                omega_start: grid[j0],
                omega_stop: grid[i - 1],
                points: i - j0,
            });
        } else {
            i += 1;
        }
    }
    out
}

impl Phases {
    /// Every fine point of every leg in one batch, from the interpolated coarse branch:
    /// `batch[leg][fine index]`.
    fn fine_batch(
        &self,
        solver: &mut Solver,
        counts: &mut CoarseFineCounts,
    ) -> Result<Vec<Vec<Option<Solution>>>> {
        let (params, grid) = (self.params.clone(), &self.grid);
        let mut jobs: Vec<(usize, usize)> = Vec::new(); // (leg, fine index)
        let mut points = Vec::new();
        let mut guesses = Vec::new();
        for (s, leg) in self.legs.iter().enumerate() {
            for &i in &leg.indices {
                if let Some(g) =
                    interpolate(grid, &self.coarse_idx, &self.coarse, Some(leg.branch), i)
                {
                    jobs.push((s, i));
                    points.push(Point {
                        omega: grid[i],
                        params: params.clone(),
                    });
                    guesses.extend(g);
                }
            }
        }
        let sols = solver.solve_batch(&points, &guesses)?;
        let mut batch: Vec<Vec<Option<Solution>>> = vec![vec![None; grid.len()]; self.legs.len()];
        for ((s, i), sol) in jobs.into_iter().zip(sols) {
            if sol.converged() {
                counts.batch_converged += 1;
            }
            counts.batch_iterations += sol.iterations;
            batch[s][i] = Some(sol);
        }
        Ok(batch)
    }

    /// The replay's predictors, formed from the batch solutions, all solved in one batch:
    /// `predicted[leg][position in the leg]`.
    fn predictor_batch(
        &self,
        solver: &mut Solver,
        batch: &[Vec<Option<Solution>>],
        counts: &mut CoarseFineCounts,
    ) -> Result<Vec<Vec<Option<Predicted>>>> {
        let (params, grid) = (self.params.clone(), &self.grid);
        let mut pred_jobs: Vec<(usize, usize)> = Vec::new(); // (leg, position in the leg)
        let mut pred_guesses: Vec<Vec<f64>> = Vec::new();
        let mut points = Vec::new();
        let mut guesses = Vec::new();
        for (s, leg) in self.legs.iter().enumerate() {
            let conv = |i: usize| batch[s][i].as_ref().filter(|x| x.converged());
            for j in 1..leg.indices.len() {
                let i = leg.indices[j];
                // The tracker as it would stand if the batch solutions were the sweep's.
                let mut tr = Tracker::default();
                // (The predictor uses the last three converged points of the leg.)
                let from = j.saturating_sub(3);
                let mut ok = true;
                for &k in &leg.indices[from..j] {
                    match conv(k) {
                        Some(sol) => tr.record(grid[k], sol, false),
                        None => ok = false,
                    }
                }
                if !ok {
                    continue;
                }
                let g = tr.predict(grid[i]).expect("a converged point was recorded");
                pred_jobs.push((s, j));
                points.push(Point {
                    omega: grid[i],
                    params: params.clone(),
                });
                guesses.extend_from_slice(&g);
                pred_guesses.push(g);
            }
        }
        let pred_sols = solver.solve_batch(&points, &guesses)?;
        counts.replay_iterations = pred_sols.iter().map(|s| s.iterations).sum();
        let mut predicted: Vec<Vec<Option<Predicted>>> = self
            .legs
            .iter()
            .map(|leg| vec![None; leg.indices.len()])
            .collect();
        for (((s, j), g), sol) in pred_jobs.into_iter().zip(pred_guesses).zip(pred_sols) {
            predicted[s][j] = Some((g, sol));
        }
        Ok(predicted)
    }

    /// The sequential sweep replayed on the fine grid, taking a batched solve only where its
    /// predictor is the one the sweep forms; the batch's own solutions that differ are kept
    /// as alternates.
    fn replay(
        &self,
        solver: &mut Solver,
        mut predicted: Vec<Vec<Option<Predicted>>>,
        batch: &mut [Vec<Option<Solution>>],
        counts: &mut CoarseFineCounts,
    ) -> Result<Replay> {
        let (params, grid) = (self.params.clone(), &self.grid);
        let n = grid.len();
        let mut result_points: Vec<SweepPoint> = Vec::with_capacity(n + 1);
        let mut starts = Vec::new();
        let mut subdivided = 0;
        let mut primary = IndexedPoints::new(None)?;
        let mut alternates = IndexedPoints::new(None)?;
        let mut alt_at: Vec<bool> = vec![false; n];
        for (s, leg) in self.legs.iter().enumerate() {
            let i0 = leg.indices[0];
            let w0 = grid[i0];
            let (s0, method) = robust_start(solver, &params, w0)?;
            starts.push(StartInfo {
                branch: leg.branch,
                omega: w0,
                in_pure_stick: stick::is_pure_stick(&params, w0),
                method,
            });
            let mut tr = Tracker::start(w0, &s0);
            let mut sols: Vec<Step> = Vec::with_capacity(leg.indices.len());
            sols.push(Step {
                solution: s0,
                restarted: false,
            });
            for j in 1..leg.indices.len() {
                let w = grid[leg.indices[j]];
                let step = match tr.predict(w) {
                    Some(g) => {
                        let batched = predicted[s][j].take().filter(|(gb, _)| {
                            distance(gb, &g) <= SAME_PREDICTOR * (1.0 + norm(&g))
                        });
                        let first = match batched {
                            Some((_, sol)) => {
                                counts.replay_batched += 1;
                                sol
                            }
                            None => {
                                counts.replay_sequential += 1;
                                solver.solve_one(&params, w, &g)?
                            }
                        };
                        tr.repair(solver, &params, w, first, &mut subdivided)?
                    }
                    None => {
                        counts.replay_sequential += 1;
                        Step {
                            solution: robust_start(solver, &params, w)?.0,
                            restarted: true,
                        }
                    }
                };
                tr.record(w, &step.solution, step.restarted);
                sols.push(step);
            }
            for (&i, step) in leg.indices.iter().zip(sols) {
                let Step {
                    solution: sol,
                    restarted,
                } = step;
                if sol.converged() {
                    primary.push(i, primary_point(grid[i], leg.branch, &sol))?;
                }
                // The batch's own solution, where it is another one.
                if let Some(b) = batch[s][i].take() {
                    if b.converged() && sol.converged() && !same_solution(&sol.coeffs, &b.coeffs) {
                        alternates.push(
                            i,
                            SweepPoint {
                                omega: grid[i],
                                branch: leg.branch,
                                solution: b,
                                restarted: false,
                            },
                        )?;
                        alt_at[i] = true;
                    }
                }
                result_points.push(SweepPoint {
                    omega: grid[i],
                    branch: leg.branch,
                    solution: sol,
                    restarted,
                });
            }
        }
        Ok(Replay {
            points: result_points,
            starts,
            subdivided,
            primary,
            alternates,
            alt_at,
        })
    }

    /// The probes: coarse sweeps up and down the whole grid; where a probe's branch is not a
    /// primary one, the fine points around it are solved from that branch, and the new
    /// solutions become alternates.
    fn probe(&self, solver: &mut Solver, replay: &mut Replay) -> Result<()> {
        let jobs = self.probe_jobs(solver)?;
        self.probe_batch(
            solver,
            jobs,
            &mut replay.primary,
            &mut replay.alternates,
            &mut replay.alt_at,
            usize::MAX,
        )
    }

    /// The probes' coarse sweeps and the fine points they ask for: which fine index, from
    /// which branch, from which guess.
    fn probe_jobs(&self, solver: &mut Solver) -> Result<ProbeJobs> {
        let (params, grid, coarse_idx) = (self.params.clone(), &self.grid, &self.coarse_idx);
        let mut jobs = ProbeJobs::default();
        for dir in [Direction::Up, Direction::Down] {
            let probe_legs = plan(dir, &self.coarse_grid, &params);
            if probe_legs == self.coarse_legs {
                continue; // the primary coarse sweep already is this probe
            }
            let probe = sequential_legs(solver, &params, &self.coarse_grid, &probe_legs)?;
            let branch = probe_legs[0].branch;
            // Coarse points where the probe found a solution that is no primary one.
            let differs: Vec<bool> = (0..coarse_idx.len())
                .map(|c| {
                    probe[c].iter().any(|(_, p)| {
                        p.converged()
                            && !self.coarse[c]
                                .iter()
                                .any(|(_, q)| q.converged() && same_solution(&q.coeffs, &p.coeffs))
                    })
                })
                .collect();
            for c in 0..coarse_idx.len() {
                if !differs[c] {
                    continue;
                }
                // The fine points of the coarse intervals on either side.
                let lo = coarse_idx[c.saturating_sub(1)];
                let hi = coarse_idx[(c + 1).min(coarse_idx.len() - 1)];
                for i in lo..=hi {
                    // The guess is interpolated again when the job is solved: only the jobs
                    // are kept (a few bytes each), with the probe's coarse solutions.
                    if interpolate(grid, coarse_idx, &probe, Some(branch), i).is_some() {
                        jobs.at.push((i, branch, jobs.probes.len()));
                    }
                }
            }
            jobs.probes.push(probe);
        }
        Ok(jobs)
    }

    /// Solves the probes' fine points as one batch, `part` points at a time (as parts of the
    /// whole batch, [`Solver::solve_batch_part`]: the same solutions, with the memory of a
    /// part); each converged solution that is neither a primary one (`primary`, by fine
    /// index) nor a known alternate becomes an alternate.
    fn probe_batch(
        &self,
        solver: &mut Solver,
        jobs: ProbeJobs,
        primary: &mut IndexedPoints,
        alternates: &mut IndexedPoints,
        alt_at: &mut [bool],
        part: usize,
    ) -> Result<()> {
        let (grid, coarse_idx) = (&self.grid, &self.coarse_idx);
        let total = jobs.at.len();
        let whole = (total > part).then_some(total);
        for chunk in jobs.at.chunks(part.max(1)) {
            let mut points = Vec::with_capacity(chunk.len());
            let mut guesses = Vec::new();
            for &(i, branch, k) in chunk {
                points.push(Point {
                    omega: grid[i],
                    params: self.params.clone(),
                });
                guesses.extend(
                    interpolate(grid, coarse_idx, &jobs.probes[k], Some(branch), i)
                        .expect("a job has a guess"),
                );
            }
            let sols = solver.solve_batch_part(&points, &guesses, whole)?;
            self.probe_solutions(chunk, sols, primary, alternates, alt_at)?;
        }
        Ok(())
    }

    /// The alternates among a part's probe solutions (compared with the points at the same
    /// fine index: on the ascending grid, those at the same Ω).
    fn probe_solutions(
        &self,
        chunk: &[(usize, Branch, usize)],
        sols: Vec<Solution>,
        primary: &mut IndexedPoints,
        alternates: &mut IndexedPoints,
        alt_at: &mut [bool],
    ) -> Result<()> {
        let grid = &self.grid;
        for (&(i, branch, _), sol) in chunk.iter().zip(sols) {
            if !sol.converged() {
                continue;
            }
            let here = primary.at(i)?;
            if here.is_empty() {
                continue;
            }
            let same = |p: &SweepPoint| same_solution(&p.solution.coeffs, &sol.coeffs);
            let known = here.iter().any(same) || alternates.at(i)?.iter().any(same);
            if !known {
                alternates.push(
                    i,
                    SweepPoint {
                        omega: grid[i],
                        branch,
                        solution: sol,
                        restarted: false,
                    },
                )?;
                alt_at[i] = true;
            }
        }
        Ok(())
    }
}

/// A primary solution as the probes compare against it (only its coefficients are read).
fn primary_point(omega: f64, branch: Branch, solution: &Solution) -> SweepPoint {
    SweepPoint {
        omega,
        branch,
        solution: solution.clone(),
        restarted: false,
    }
}

/// The fine points the probes solve: (fine index, branch, which probe's coarse solutions give
/// the guess), and those coarse solutions (coarse-sized, at most two probes).
#[derive(Debug, Default)]
struct ProbeJobs {
    at: Vec<(usize, Branch, usize)>,
    probes: Vec<Vec<Vec<(Branch, Solution)>>>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn coarse_indices_keep_both_ends() {
        assert_eq!(coarse_indices(11, 5), vec![0, 5, 10]);
        assert_eq!(coarse_indices(12, 5), vec![0, 5, 10, 11]);
        assert_eq!(coarse_indices(1, 5), vec![0]);
    }

    #[test]
    fn longest_run_middle() {
        assert_eq!(
            crate::sweep::grid::middle_of_longest_stick_run(&[
                false, true, true, true, false, true
            ]),
            Some(2)
        );
        assert_eq!(
            crate::sweep::grid::middle_of_longest_stick_run(&[false, false]),
            None
        );
    }
}
