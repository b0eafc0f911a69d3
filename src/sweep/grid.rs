//! The grid continuation that every strategy shares (section 5.2): the plan of a sweep's legs,
//! the robust start, and the [`Tracker`] that takes one continuation step at a time.
//!
//! `auto` starts inside a pure-stick interval (eq. 33-37) from zeros, as the paper prescribes,
//! and sweeps away from it; `up`, `down` and `both` start at an end of the range. Where the start
//! is not in pure stick, zeros may fail: then the one-term solution of eq. (17) and a homotopy
//! in σ (and in μk for the decaying law) are tried. A grid point that fails is retried from the
//! last converged point with the step subdivided; a point that still fails is kept, with
//! converged = false. The sequential sweep, the coarse-fine replay, the lane-batched atlas and
//! the parallel segments all take their steps through the same [`Tracker`], so that they take
//! the same steps.

use crate::analytic::{one_term::one_term, stick};
use crate::error::Result;
use crate::newton::Solution;
use crate::params::{HbmSettings, OmegaRange, Params, System};
use crate::solver::Solver;
use serde::Serialize;

/// The order in which the grid is swept.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Direction {
    /// From inside a pure-stick interval (eq. 37) outwards, as section 5.2 prescribes (see
    /// [`plan`]); down from the top where the grid has no pure stick.
    Auto,
    /// One branch, START to STOP.
    Up,
    /// One branch, STOP to START.
    Down,
    /// Up, then down: both branches over the whole range, to show hysteresis.
    Both,
}

impl Direction {
    /// The direction named `s` (`auto`, `up`, `down`, `both`); errs with the allowed names.
    pub fn parse(s: &str) -> std::result::Result<Self, crate::error::InvalidInput> {
        match s {
            "auto" => Ok(Direction::Auto),
            "up" => Ok(Direction::Up),
            "down" => Ok(Direction::Down),
            "both" => Ok(Direction::Both),
            _ => Err(crate::error::InvalidInput::new(
                "direction",
                s,
                "one of auto, up, down, both",
            )),
        }
    }
}

/// The direction of one branch, as written in the `direction` column.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Branch {
    /// Ω increasing.
    Up,
    /// Ω decreasing.
    Down,
}

impl Branch {
    /// `up` or `down`, as in the `direction` column.
    pub fn as_str(self) -> &'static str {
        match self {
            Branch::Up => "up",
            Branch::Down => "down",
        }
    }
}

/// One solved (or failed) grid point.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SweepPoint {
    /// Ω, the grid point.
    pub omega: f64,
    /// The branch the point was solved on.
    pub branch: Branch,
    /// Newton's outcome there: the coefficients a and whether they converged.
    pub solution: Solution,
    /// True where continuation from the previous point failed even with a subdivided step and
    /// the point was solved by a fresh robust start instead: the branch followed so far ends
    /// (a fold) or jumps here, so the response may be multi-valued nearby (hysteresis).
    pub restarted: bool,
}

/// How a branch was started.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StartInfo {
    /// The branch that starts here.
    pub branch: Branch,
    /// Ω of the start, the branch's first grid point.
    pub omega: f64,
    /// True where the start lies in a pure-stick interval (eq. 37).
    pub in_pure_stick: bool,
    /// zeros, one-term (eq. 17), sigma-homotopy, or none (the start failed).
    pub method: String,
}

/// A finished sweep.
#[derive(Debug, Clone, Serialize)]
pub struct SweepResult {
    /// Every grid point of every branch, branch after branch, each in the order it was swept.
    pub points: Vec<SweepPoint>,
    /// How each branch started, in the order of the branches.
    pub starts: Vec<StartInfo>,
    /// Grid points that needed a subdivided step.
    pub subdivided: usize,
}

impl SweepResult {
    /// Ω where a branch could not be continued and was restarted (see [`SweepPoint::restarted`]).
    pub fn restarts(&self) -> Vec<(Branch, f64)> {
        self.points
            .iter()
            .filter(|p| p.restarted)
            .map(|p| (p.branch, p.omega))
            .collect()
    }
}

impl SweepResult {
    /// How many points converged.
    pub fn converged(&self) -> usize {
        self.points
            .iter()
            .filter(|p| p.solution.converged())
            .count()
    }
    /// How many points did not converge (kept with converged = false).
    pub fn failed(&self) -> usize {
        self.points.len() - self.converged()
    }
}

/// What a sweep needs.
#[derive(Debug, Clone)]
pub struct SweepConfig {
    /// The problem's parameters.
    pub params: Params,
    /// nh, N and Newton's tolerance and iteration limit.
    pub settings: HbmSettings,
    /// The Ω grid.
    pub range: OmegaRange,
    /// Which branches to sweep, and from where.
    pub direction: Direction,
}

/// The one-term guess of eq. (17) for the torsional-type systems, where it applies.
fn one_term_guess(params: &Params, omega: f64, dim: usize) -> Option<Vec<f64>> {
    if !matches!(params.system, System::Torsional | System::Simplified) {
        return None;
    }
    let s = one_term(params, omega).ok()?;
    let mut g = vec![0.0; dim];
    g[0] = s.mean_velocity;
    // B·sin(Ωτ + φ) = B·cos φ·sin(Ωτ) + B·sin φ·cos(Ωτ).
    g[1] = s.amplitude * s.phase.cos();
    g[2] = s.amplitude * s.phase.sin();
    Some(g)
}

/// A robust start at Ω: zeros, then the one-term guess, then a homotopy in σ from a small
/// value up to the target. Returns the solution and the method that worked.
pub fn robust_start(
    solver: &mut Solver,
    params: &Params,
    omega: f64,
) -> Result<(Solution, String)> {
    let dim = solver.settings().n_coeffs();
    let zeros = vec![0.0; dim];
    if params.has_exact_friction() {
        // Exact Coulomb: the smoothed law of the case's σ first (robustly), then the exact law
        // from its solution, which is close in everything but the reversals. From zeros the
        // exact law's Newton can land on a spurious balance (a slipping orbit where the
        // clutch sticks), so zeros come only after.
        let smooth = params.smoothed()?;
        if let Ok((s, _)) = robust_start_tanh(solver, &smooth, omega) {
            let e = solver.solve_one(params, omega, &s.coeffs)?;
            if e.converged() {
                return Ok((e, "the smoothed law first".into()));
            }
        }
    }
    let first = solver.solve_one(params, omega, &zeros)?;
    if first.converged() {
        return Ok((first, "zeros".into()));
    }
    if let Some(g) = one_term_guess(params, omega, dim) {
        let s = solver.solve_one(params, omega, &g)?;
        if s.converged() {
            return Ok((s, "one-term (eq. 17)".into()));
        }
    }
    if params.has_exact_friction() {
        return Ok((first, "none".into()));
    }
    let target = params.sigma_max();
    if params.system.has_friction() && target > 1.0 {
        // σ-homotopy: a smooth law first, then sharpen it by factors of 1.5 (every clutch of a
        // driveline in proportion).
        let mut sigma = 1.0f64.min(target);
        let mut guess = zeros.clone();
        loop {
            let p = params.with_sigma(sigma)?;
            let s = solver.solve_one(&p, omega, &guess)?;
            if !s.converged() {
                break;
            }
            if sigma >= target {
                return Ok((s, "sigma-homotopy".into()));
            }
            guess = s.coeffs;
            sigma = (sigma * 1.5).min(target);
        }
    }
    // Also try the decaying law's homotopy in μk from the tanh law (every clutch of a
    // driveline at once).
    if params.has_falling_friction() {
        let p = params.with_kinetic_blend(0.0)?;
        if let Ok((s, _)) = robust_start_tanh(solver, &p, omega) {
            let mut guess = s.coeffs;
            let steps = 5;
            for k in 1..=steps {
                let q = params.with_kinetic_blend(k as f64 / steps as f64)?;
                let s = solver.solve_one(&q, omega, &guess)?;
                if !s.converged() {
                    break;
                }
                guess = s.coeffs.clone();
                if k == steps {
                    return Ok((s, "mu-k homotopy".into()));
                }
            }
        }
    }
    Ok((first, "none".into()))
}

fn robust_start_tanh(
    solver: &mut Solver,
    params: &Params,
    omega: f64,
) -> Result<(Solution, String)> {
    let (s, m) = robust_start(solver, params, omega)?;
    if s.converged() {
        Ok((s, m))
    } else {
        Err(crate::error::Error::NewtonDiverged {
            omega,
            reason: s.reason,
            iterations: s.iterations,
        })
    }
}

/// Continuation along `grid` (already in sweep order) from a converged start at `grid[0]`,
/// one [`Tracker::step`] per grid point. Predictor: the quadratic through the
/// last three converged points (secant with two). On failure: the previous solution itself, then
/// the step subdivided (halves, down to 1/64), then a fresh robust start (a jump).
pub fn continue_branch(
    solver: &mut Solver,
    params: &Params,
    grid: &[f64],
    start: Solution,
    branch: Branch,
    subdivided: &mut usize,
) -> Result<Vec<SweepPoint>> {
    let mut out = Vec::with_capacity(grid.len());
    continue_branch_into(solver, params, grid, start, branch, subdivided, &mut out)?;
    Ok(out)
}

/// Where a sweep's points go as they are solved: held ([`Vec`]) or, for a streamed sweep,
/// written out at once (the continuation itself keeps only its last three solutions).
pub trait PointSink {
    /// Takes the next point, in sweep order.
    fn accept(&mut self, point: SweepPoint) -> Result<()>;
}

impl PointSink for Vec<SweepPoint> {
    fn accept(&mut self, point: SweepPoint) -> Result<()> {
        self.push(point);
        Ok(())
    }
}

/// [`continue_branch`], handing each point to `sink` as soon as it is solved.
pub fn continue_branch_into<S: PointSink + ?Sized>(
    solver: &mut Solver,
    params: &Params,
    grid: &[f64],
    start: Solution,
    branch: Branch,
    subdivided: &mut usize,
    sink: &mut S,
) -> Result<()> {
    let mut tracker = Tracker::start(grid[0], &start);
    sink.accept(SweepPoint {
        omega: grid[0],
        branch,
        solution: start,
        restarted: false,
    })?;
    continue_tracker(
        solver,
        params,
        &grid[1..],
        &mut tracker,
        branch,
        subdivided,
        sink,
    )
}

/// The steps of [`continue_branch`] over every point of `grid`, from the state `tracker`
/// (which they update), appended to `out`.
#[allow(clippy::too_many_arguments)]
pub(crate) fn continue_tracker<S: PointSink + ?Sized>(
    solver: &mut Solver,
    params: &Params,
    grid: &[f64],
    tracker: &mut Tracker,
    branch: Branch,
    subdivided: &mut usize,
    out: &mut S,
) -> Result<()> {
    for &w in grid {
        let step = tracker.step(solver, params, w, subdivided)?;
        out.accept(SweepPoint {
            omega: w,
            branch,
            solution: step.solution,
            restarted: step.restarted,
        })?;
    }
    Ok(())
}

/// The branches a sweep runs, in order: each a grid in sweep order (its first point is where
/// the branch starts) and its direction; [`plan`]'s legs as Ω values.
pub fn plan_branches(cfg: &SweepConfig) -> Vec<(Vec<f64>, Branch)> {
    let grid = cfg.range.points();
    plan(cfg.direction, &grid, &cfg.params)
        .into_iter()
        .map(|leg| (leg.indices.iter().map(|&i| grid[i]).collect(), leg.branch))
        .collect()
}

/// Retries the step from a converged (w_last, a_last) to `omega` by halving it, down to 1/64,
/// each sub-step from the last; returns the solution at `omega` where one subdivision
/// converges all the way. Shared by the grid sweep and the coarse-fine tracker.
pub(crate) fn subdivided_step(
    w_last: f64,
    a_last: &[f64],
    omega: f64,
    mut solve: impl FnMut(f64, &[f64]) -> Result<Solution>,
) -> Result<Option<Solution>> {
    'depth: for depth in 1..=6 {
        let parts = 1usize << depth;
        let mut a = a_last.to_vec();
        let mut s_last = None;
        for k in 1..=parts {
            let wk = w_last + (omega - w_last) * k as f64 / parts as f64;
            let s = solve(wk, &a)?;
            if !s.converged() {
                continue 'depth;
            }
            a = s.coeffs.clone();
            s_last = Some(s);
        }
        if s_last.is_some() {
            return Ok(s_last);
        }
    }
    Ok(None)
}

/// One leg of a sweep: a branch and the grid indices in the order they are solved.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Leg {
    /// The direction of the leg.
    pub branch: Branch,
    /// Indices into the ascending grid, in the order they are solved.
    pub indices: Vec<usize>,
}

/// The legs a sweep runs for `direction` on `grid` (ascending), in order: `auto` starts inside
/// pure stick (eq. 37) where the grid has some, at the end that is stuck or else in the middle
/// of the widest pure-stick run, and sweeps away from it both ways; without pure stick it
/// sweeps down from the top. `up`, `down` and `both` start at an end.
pub fn plan(direction: Direction, grid: &[f64], params: &Params) -> Vec<Leg> {
    let n = grid.len();
    let up = || Leg {
        branch: Branch::Up,
        indices: (0..n).collect(),
    };
    let down = || Leg {
        branch: Branch::Down,
        indices: (0..n).rev().collect(),
    };
    match direction {
        Direction::Up => vec![up()],
        Direction::Down => vec![down()],
        Direction::Both => vec![up(), down()],
        Direction::Auto => {
            let stuck: Vec<bool> = grid
                .iter()
                .map(|&w| stick::is_pure_stick(params, w))
                .collect();
            if stuck[n - 1] {
                vec![down()]
            } else if stuck[0] {
                vec![up()]
            } else if let Some(i) = middle_of_longest_stick_run(&stuck) {
                vec![
                    Leg {
                        branch: Branch::Down,
                        indices: (0..=i).rev().collect(),
                    },
                    Leg {
                        branch: Branch::Up,
                        indices: (i..n).collect(),
                    },
                ]
            } else {
                vec![down()]
            }
        }
    }
}

/// The state of a continuation along one leg: its last three converged points, for the
/// predictor.
/// [`continue_branch`] runs its steps through it, and so do the lane-batched
/// atlas and the coarse-fine replay, so that all of them take the same steps.
#[derive(Debug, Clone, Default)]
pub struct Tracker {
    /// Converged (Ω, a) of this leg, oldest first, at most three.
    history: Vec<(f64, Vec<f64>)>,
}

impl Tracker {
    /// The state after the leg's first point.
    pub fn start(omega: f64, sol: &Solution) -> Tracker {
        Tracker {
            history: if sol.converged() {
                vec![(omega, sol.coeffs.clone())]
            } else {
                Vec::new()
            },
        }
    }

    /// The last converged (Ω, a) of the leg.
    pub fn last(&self) -> Option<(f64, &[f64])> {
        self.history.last().map(|(w, a)| (*w, a.as_slice()))
    }

    /// True once a point of the leg has converged (the predictor exists).
    pub fn has_last(&self) -> bool {
        !self.history.is_empty()
    }

    /// The predictor at `omega`: the polynomial through the last three converged points
    /// (quadratic extrapolation, error O(h³)), the secant through two, or the last solution.
    /// None while no point has converged: the step is then a fresh robust start.
    ///
    /// Quadratic rather than secant: on the paper's sweep it cuts the Newton steps per point
    /// from 3.51 to 3.20, most where the stick-slip pattern changes fast (Ω < 0.55).
    pub fn predict(&self, omega: f64) -> Option<Vec<f64>> {
        let n = self.history.len();
        let (w0, a0) = self.history.last()?;
        let distinct = |a: f64, b: f64| (a - b).abs() > 0.0;
        Some(match n {
            3.. => {
                let ((w2, a2), (w1, a1)) = (&self.history[n - 3], &self.history[n - 2]);
                if distinct(*w0, *w1) && distinct(*w0, *w2) && distinct(*w1, *w2) {
                    // Lagrange weights of the three nodes at `omega`.
                    let l0 = (omega - w1) * (omega - w2) / ((w0 - w1) * (w0 - w2));
                    let l1 = (omega - w0) * (omega - w2) / ((w1 - w0) * (w1 - w2));
                    let l2 = (omega - w0) * (omega - w1) / ((w2 - w0) * (w2 - w1));
                    a0.iter()
                        .zip(a1)
                        .zip(a2)
                        .map(|((x0, x1), x2)| l0 * x0 + l1 * x1 + l2 * x2)
                        .collect()
                } else {
                    a0.clone()
                }
            }
            2 => {
                let (w1, a1) = &self.history[0];
                if distinct(*w0, *w1) {
                    let t = (omega - w0) / (w0 - w1);
                    a0.iter().zip(a1).map(|(l, p)| l + t * (l - p)).collect()
                } else {
                    a0.clone()
                }
            }
            _ => a0.clone(),
        })
    }

    /// One whole continuation step to `omega` on one point, as the sequential sweep takes it:
    /// the predicted solve, the retries of
    /// [`Tracker::repair`] where it fails, and [`Tracker::record`]. Without a converged point
    /// yet, a fresh robust start.
    pub fn step(
        &mut self,
        solver: &mut Solver,
        params: &Params,
        omega: f64,
        subdivided: &mut usize,
    ) -> Result<Step> {
        let step = match self.predict(omega) {
            None => Step {
                solution: robust_start(solver, params, omega)?.0,
                restarted: true,
            },
            Some(guess) => {
                let sol = solver.solve_one(params, omega, &guess)?;
                self.repair(solver, params, omega, sol, subdivided)?
            }
        };
        self.record(omega, &step.solution, step.restarted);
        Ok(step)
    }

    /// The sweep's retries for a step whose predicted solve `sol` failed: the last solution
    /// itself as the guess, then the step from the last converged point in 2, 4, ... 64 parts,
    /// then a fresh robust start at Ω (a jump off a fold: `restarted`).
    /// `subdivided` counts the steps that needed the subdivision.
    pub fn repair(
        &mut self,
        solver: &mut Solver,
        params: &Params,
        omega: f64,
        mut sol: Solution,
        subdivided: &mut usize,
    ) -> Result<Step> {
        if sol.converged() {
            return Ok(Step {
                solution: sol,
                restarted: false,
            });
        }
        let Some((w_last, a_last)) = self.history.last() else {
            return Ok(Step {
                solution: sol,
                restarted: false,
            });
        };
        if self.history.len() > 1 {
            sol = solver.solve_one(params, omega, a_last)?;
        }
        if !sol.converged() {
            *subdivided += 1;
            if let Some(s) = subdivided_step(*w_last, a_last, omega, |wk, a| {
                solver.solve_one(params, wk, a)
            })? {
                sol = s;
            }
        }
        let mut restarted = false;
        if !sol.converged() {
            let (s, _) = robust_start(solver, params, omega)?;
            if s.converged() {
                sol = s;
                restarted = true;
            }
        }
        Ok(Step {
            solution: sol,
            restarted,
        })
    }

    /// Takes the step's final solution into the state. After a restart the predictor through
    /// the old branch would mislead, so only the new point is kept.
    pub fn record(&mut self, omega: f64, sol: &Solution, restarted: bool) {
        if sol.converged() {
            if restarted {
                self.history.clear();
            }
            if self.history.len() == 3 {
                self.history.remove(0);
            }
            self.history.push((omega, sol.coeffs.clone()));
        }
    }
}

/// The outcome of one continuation step.
#[derive(Debug, Clone)]
pub struct Step {
    /// The solution at the step's Ω; not converged where every retry failed.
    pub solution: Solution,
    /// Continuation failed and the point was solved afresh ([`SweepPoint::restarted`]).
    pub restarted: bool,
}

/// The middle index of the longest run of `true` (the first of equal runs): where a sweep that
/// starts in pure stick begins. Shared by the grid, coarse-fine and arclength strategies.
pub(crate) fn middle_of_longest_stick_run(stuck: &[bool]) -> Option<usize> {
    let mut best: Option<(usize, usize)> = None;
    let mut i = 0;
    while i < stuck.len() {
        if stuck[i] {
            let j0 = i;
            while i < stuck.len() && stuck[i] {
                i += 1;
            }
            if best.is_none_or(|(a, b)| i - j0 > b - a) {
                best = Some((j0, i));
            }
        } else {
            i += 1;
        }
    }
    best.map(|(a, b)| (a + b - 1) / 2)
}
