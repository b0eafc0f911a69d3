//! The scout that finds each segment's first point: a walk on a reduced problem (a third of
//! the harmonics on a quarter of the samples), then one full solve from its padded solution.

use super::*;

/// Newton iterations a scout step may take before its step is halved: the sweep's steps
/// converge in 3-6, so a step that needs more is too long, and finding that out early is the
/// point (a failed solve at the sweep's settings costs up to `max_iterations`).
pub(super) const SCOUT_MAX_ITERATIONS: usize = 8;

/// The longest scout step, in grid points.
pub(super) const SCOUT_MAX_STEP: usize = 64;

/// The scout's step after the last pure-stick point, where the stick-slip pattern starts to
/// change: grid points.
pub(super) const SCOUT_SLIP_STEP: usize = 2;

/// The scout's reduced problem: a third of the harmonics (at least one) on a quarter of the
/// samples (at least the fewest its harmonics allow), and the short iteration budget. `None`
/// where that is no smaller than the problem itself.
pub(super) fn scout_settings(s: &HbmSettings) -> Option<HbmSettings> {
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
pub(super) struct Scout {
    /// The reduced problem's solver (CPU: the scout only makes guesses).
    pub(super) reduced: Option<Solver<'static>>,
    pub(super) branch: Branch,
    /// Grid index of `solution`.
    pub(super) from: usize,
    pub(super) solution: Solution,
}

impl Scout {
    /// The scout of a branch that starts from `solution` at its first grid point.
    pub(super) fn new(cfg: &SweepConfig, branch: Branch, from: usize, solution: Solution) -> Scout {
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
    pub(super) fn reduced_stats(&self) -> NewtonStats {
        self.reduced
            .as_ref()
            .map_or_else(NewtonStats::default, Solver::stats)
    }

    /// The converged full-size solution at grid index `to` (> the last one reached), or
    /// `None` where neither the reduced walk nor full-size coarse steps reach it.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn reach(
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
pub(super) fn walk(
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
