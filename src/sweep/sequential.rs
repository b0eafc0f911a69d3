//! The sequential sweep: the paper's continuation on the grid, one point after the other from
//! the previous solution (section 5.2), branch after branch as [`super::grid::plan`] orders them.

use super::grid::{
    continue_branch_into, plan_branches, robust_start, PointSink, StartInfo, SweepConfig,
    SweepResult,
};
use crate::analytic::stick;
use crate::error::Result;
use crate::eval::Evaluator;
use crate::newton::{Newton, NewtonStats};
use crate::solver::Solver;

/// Runs the sequential sweep of `cfg` on `solver` (whose settings must be `cfg.settings`).
pub fn run(solver: &mut Solver, cfg: &SweepConfig) -> Result<SweepResult> {
    let mut points = Vec::new();
    let mut r = run_into(solver, cfg, &mut points)?;
    r.points = points;
    Ok(r)
}

/// [`run`], handing each point to `sink` as it is solved instead of holding it: the result's
/// `points` are empty, its starts and counts are the sweep's.
pub fn run_into<S: PointSink + ?Sized>(
    solver: &mut Solver,
    cfg: &SweepConfig,
    sink: &mut S,
) -> Result<SweepResult> {
    let params = &cfg.params;
    let mut starts = Vec::new();
    let mut subdivided = 0;
    for (grid, branch) in plan_branches(cfg) {
        let w0 = grid[0];
        let (s, method) = robust_start(solver, params, w0)?;
        starts.push(StartInfo {
            branch,
            omega: w0,
            in_pure_stick: stick::is_pure_stick(params, w0),
            method,
        });
        continue_branch_into(solver, params, &grid, s, branch, &mut subdivided, sink)?;
    }
    Ok(SweepResult {
        points: Vec::new(),
        starts,
        subdivided,
    })
}

/// The sequential sweep on a borrowed evaluator.
pub fn sweep(ev: &mut dyn Evaluator, cfg: &SweepConfig) -> Result<SweepResult> {
    Ok(sweep_with_stats(ev, cfg)?.0)
}

/// [`sweep`], also returning its Newton counters (evaluations, factorisations).
pub fn sweep_with_stats(
    ev: &mut dyn Evaluator,
    cfg: &SweepConfig,
) -> Result<(SweepResult, NewtonStats)> {
    let mut solver = Solver::borrowing(ev, cfg.settings);
    let r = run(&mut solver, cfg)?;
    Ok((r, solver.stats()))
}

/// [`sweep`] with a caller's [`Newton`] (e.g. with the reference Jacobian of eq. (27), or
/// without factorisation reuse). Its settings must be `cfg.settings`; its counters include
/// this sweep's afterwards.
pub fn sweep_with_newton(
    newton: &mut Newton,
    ev: &mut dyn Evaluator,
    cfg: &SweepConfig,
) -> Result<SweepResult> {
    let owned = std::mem::replace(newton, Newton::new(cfg.settings));
    let mut solver = Solver::with_newton(Box::new(ev), owned);
    let r = run(&mut solver, cfg);
    *newton = solver.into_newton();
    r
}
