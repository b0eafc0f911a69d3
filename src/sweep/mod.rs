//! Sweeps in Ω: continuation on a fixed grid, each point from the previous solution (section 5.2).
//!
//! `auto` starts inside a pure-stick interval (eq. 33-37) from zeros, as the paper prescribes,
//! and sweeps away from it; `up`, `down` and `both` start at an end of the range. Where the start
//! is not in pure stick, zeros may fail: then the one-term solution of eq. (17) and a homotopy
//! in σ are tried. A grid point that fails is retried from the last converged point with the
//! step subdivided; a point that still fails is kept, with converged = false.

pub mod arclength;
pub mod atlas;
pub mod coarse_fine;
pub mod resolve;

use crate::analytic::{one_term::one_term, stick};
use crate::error::Result;
use crate::eval::{Evaluator, Point};
use crate::newton::{Newton, NewtonStats, Solution};
use crate::params::{FrictionKind, HbmSettings, OmegaRange, Params, System};
use serde::Serialize;

mod parallel;
pub use parallel::{
    parallel_segments, parallel_segments_with_stats, parallel_segments_with_work, NoWork,
    PointWork, SegmentOptions, SegmentReport,
};

/// The order in which the grid is swept.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Direction {
    Auto,
    Up,
    Down,
    Both,
}

impl Direction {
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
    Up,
    Down,
}

impl Branch {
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
    pub omega: f64,
    pub branch: Branch,
    pub solution: Solution,
    /// True where continuation from the previous point failed even with a subdivided step and
    /// the point was solved by a fresh robust start instead: the branch followed so far ends
    /// (a fold) or jumps here, so the response may be multi-valued nearby (hysteresis).
    pub restarted: bool,
}

/// How a branch was started.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StartInfo {
    pub branch: Branch,
    pub omega: f64,
    /// True where the start lies in a pure-stick interval (eq. 37).
    pub in_pure_stick: bool,
    /// zeros, one-term (eq. 17), sigma-homotopy, or none (the start failed).
    pub method: String,
}

/// A finished sweep.
#[derive(Debug, Clone, Serialize)]
pub struct SweepResult {
    pub points: Vec<SweepPoint>,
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
    pub fn converged(&self) -> usize {
        self.points
            .iter()
            .filter(|p| p.solution.converged())
            .count()
    }
    pub fn failed(&self) -> usize {
        self.points.len() - self.converged()
    }
}

/// What a sweep needs.
#[derive(Debug, Clone, Copy)]
pub struct SweepConfig {
    pub params: Params,
    pub settings: HbmSettings,
    pub range: OmegaRange,
    pub direction: Direction,
}

/// Solves one point from one guess.
pub(crate) fn solve_one(
    newton: &mut Newton,
    ev: &mut dyn Evaluator,
    params: &Params,
    omega: f64,
    guess: &[f64],
) -> Result<Solution> {
    let point = Point {
        omega,
        params: *params,
    };
    if ev.needs_polish() {
        // A single-precision device: solve there to its own tolerance, then polish in f64 on
        // the CPU twin so that what is written is f64-accurate (the device's ‖R‖ is kept).
        let s = newton.settings;
        let mut cpu = crate::eval::cpu::CpuEvaluator::new(s.samples, s.harmonics).sequential();
        let mut p = crate::eval::backend::solve_polished(ev, &mut cpu, &s, &[point], guess)?;
        return Ok(p.remove(0).solution);
    }
    // Newton keeps its operators and buffers between calls: nothing is rebuilt per point
    // but the operators' values.
    newton.solve_one(ev, point, guess)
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
    newton: &mut Newton,
    ev: &mut dyn Evaluator,
    params: &Params,
    omega: f64,
) -> Result<(Solution, String)> {
    let dim = newton.settings.n_coeffs();
    let zeros = vec![0.0; dim];
    let first = solve_one(newton, ev, params, omega, &zeros)?;
    if first.converged() {
        return Ok((first, "zeros".into()));
    }
    if let Some(g) = one_term_guess(params, omega, dim) {
        let s = solve_one(newton, ev, params, omega, &g)?;
        if s.converged() {
            return Ok((s, "one-term (eq. 17)".into()));
        }
    }
    if params.system.has_friction() && params.sigma > 1.0 {
        // σ-homotopy: a smooth law first, then sharpen it by factors of 1.5.
        let mut sigma = 1.0f64.min(params.sigma);
        let mut guess = zeros.clone();
        loop {
            let mut p = *params;
            p.sigma = sigma;
            let s = solve_one(newton, ev, &p, omega, &guess)?;
            if !s.converged() {
                break;
            }
            if sigma >= params.sigma {
                return Ok((s, "sigma-homotopy".into()));
            }
            guess = s.coeffs;
            sigma = (sigma * 1.5).min(params.sigma);
        }
    }
    // Also try the decaying law's homotopy in μk from the Coulomb law.
    if params.friction == FrictionKind::Decaying && params.mu_k < 1.0 {
        let mut p = *params;
        p.mu_k = 1.0;
        if let Ok((s, _)) = robust_start_tanh(newton, ev, &p, omega) {
            let mut guess = s.coeffs;
            let steps = 5;
            for k in 1..=steps {
                let mut q = *params;
                q.mu_k = 1.0 - (1.0 - params.mu_k) * k as f64 / steps as f64;
                let s = solve_one(newton, ev, &q, omega, &guess)?;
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
    newton: &mut Newton,
    ev: &mut dyn Evaluator,
    params: &Params,
    omega: f64,
) -> Result<(Solution, String)> {
    let (s, m) = robust_start(newton, ev, params, omega)?;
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
/// one [`coarse_fine::Tracker::step`] per grid point. Predictor: the quadratic through the
/// last three converged points (secant with two). On failure: the previous solution itself, then
/// the step subdivided (halves, down to 1/64), then a fresh robust start (a jump).
pub fn continue_branch(
    newton: &mut Newton,
    ev: &mut dyn Evaluator,
    params: &Params,
    grid: &[f64],
    start: Solution,
    branch: Branch,
    subdivided: &mut usize,
) -> Result<Vec<SweepPoint>> {
    let mut out = Vec::with_capacity(grid.len());
    let mut tracker = coarse_fine::Tracker::start(grid[0], &start);
    out.push(SweepPoint {
        omega: grid[0],
        branch,
        solution: start,
        restarted: false,
    });
    continue_tracker(
        newton,
        ev,
        params,
        &grid[1..],
        &mut tracker,
        branch,
        subdivided,
        &mut out,
    )?;
    Ok(out)
}

/// The steps of [`continue_branch`] over every point of `grid`, from the state `tracker`
/// (which they update), appended to `out`.
#[allow(clippy::too_many_arguments)]
pub(crate) fn continue_tracker(
    newton: &mut Newton,
    ev: &mut dyn Evaluator,
    params: &Params,
    grid: &[f64],
    tracker: &mut coarse_fine::Tracker,
    branch: Branch,
    subdivided: &mut usize,
    out: &mut Vec<SweepPoint>,
) -> Result<()> {
    for &w in grid {
        let step = tracker.step(newton, ev, params, w, subdivided)?;
        out.push(SweepPoint {
            omega: w,
            branch,
            solution: step.solution,
            restarted: step.restarted,
        });
    }
    Ok(())
}

/// The branches a sweep runs, in order: each a grid in sweep order (its first point is where
/// the branch starts) and its direction. `auto` starts inside pure stick (eq. 37) where the
/// grid has some and sweeps away from it; without pure stick it sweeps down from the top.
pub fn plan_branches(cfg: &SweepConfig) -> Vec<(Vec<f64>, Branch)> {
    let grid = cfg.range.points();
    let params = &cfg.params;
    let up: Vec<f64> = grid.clone();
    let down: Vec<f64> = grid.iter().rev().copied().collect();
    match cfg.direction {
        Direction::Up => vec![(up, Branch::Up)],
        Direction::Down => vec![(down, Branch::Down)],
        Direction::Both => vec![(up, Branch::Up), (down, Branch::Down)],
        Direction::Auto => {
            let stuck: Vec<bool> = grid
                .iter()
                .map(|&w| stick::is_pure_stick(params, w))
                .collect();
            let n = grid.len();
            if stuck[n - 1] {
                vec![(down, Branch::Down)]
            } else if stuck[0] {
                vec![(up, Branch::Up)]
            } else if let Some(i) = middle_of_longest_stick_run(&stuck) {
                // Start in the middle of the widest stick interval and sweep away both ways.
                let down_part: Vec<f64> = grid[..=i].iter().rev().copied().collect();
                let up_part: Vec<f64> = grid[i..].to_vec();
                vec![(down_part, Branch::Down), (up_part, Branch::Up)]
            } else {
                // No pure stick in range: sweep down from the top with a robust start.
                vec![(down, Branch::Down)]
            }
        }
    }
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

/// Runs a sweep with the chosen direction.
pub fn sweep(ev: &mut dyn Evaluator, cfg: &SweepConfig) -> Result<SweepResult> {
    Ok(sweep_with_stats(ev, cfg)?.0)
}

/// [`sweep`], also returning its Newton counters (evaluations, factorisations).
pub fn sweep_with_stats(
    ev: &mut dyn Evaluator,
    cfg: &SweepConfig,
) -> Result<(SweepResult, NewtonStats)> {
    let mut newton = Newton::new(cfg.settings);
    let r = sweep_with_newton(&mut newton, ev, cfg)?;
    Ok((r, newton.stats()))
}

/// [`sweep`] with a caller's [`Newton`] (e.g. with the reference Jacobian of eq. (27), or
/// without factorisation reuse). Its settings must be `cfg.settings`.
pub fn sweep_with_newton(
    newton: &mut Newton,
    ev: &mut dyn Evaluator,
    cfg: &SweepConfig,
) -> Result<SweepResult> {
    let params = &cfg.params;
    let mut points = Vec::new();
    let mut starts = Vec::new();
    let mut subdivided = 0;
    for (grid, branch) in plan_branches(cfg) {
        let w0 = grid[0];
        let (s, method) = robust_start(newton, ev, params, w0)?;
        starts.push(StartInfo {
            branch,
            omega: w0,
            in_pure_stick: stick::is_pure_stick(params, w0),
            method,
        });
        points.extend(continue_branch(
            newton,
            ev,
            params,
            &grid,
            s,
            branch,
            &mut subdivided,
        )?);
    }
    Ok(SweepResult {
        points,
        starts,
        subdivided,
    })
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
