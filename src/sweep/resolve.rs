//! Policies on top of the sweep that any command can use: raising N where points fail
//! ([`sweep_resolved`], [`point_resolved`]), and solving one point on the branch a sweep
//! would follow to it ([`point_on_branch`]).
//!
//! Why raise N: in continuous slip |δ1'| reaches 10^3, so tanh(σ·δ1') (eq. 31) switches
//! within ~1/(σ·|δ1'|) of a period and 256 samples miss the switch; Newton then has no
//! friction Jacobian to work with. Doubling the AFT samples N resolves the switch.

use super::{robust_start, sweep, Direction, SweepConfig, SweepResult};
use crate::error::Result;
use crate::eval::cpu::CpuEvaluator;
use crate::newton::Solution;
use crate::params::{HbmSettings, OmegaRange, Params};
use crate::solver::Solver;

/// The largest N tried when points fail.
pub const MAX_SAMPLES: usize = 8192;

/// A sweep solved with the N that converged the most points.
#[derive(Debug, Clone)]
pub struct Resolved {
    /// The sweep with the fewest failed points over the N tried (the lowest such N).
    pub result: SweepResult,
    /// The settings of `result` (N raised where that converged more points).
    pub settings: HbmSettings,
    /// The points that failed with the requested N.
    pub first_failed: usize,
}

/// A sweep on the CPU backend.
pub fn sweep_cpu(
    params: &Params,
    settings: &HbmSettings,
    range: OmegaRange,
    direction: Direction,
) -> Result<SweepResult> {
    let mut ev = CpuEvaluator::new(settings.samples, settings.harmonics);
    let cfg = SweepConfig {
        params: params.clone(),
        settings: *settings,
        range,
        direction,
    };
    sweep(&mut ev, &cfg)
}

/// [`sweep_cpu`], and where points fail again with N doubled (up to [`MAX_SAMPLES`]), keeping
/// the run with the fewest failed points.
pub fn sweep_resolved(
    params: &Params,
    settings: &HbmSettings,
    range: OmegaRange,
    direction: Direction,
) -> Result<Resolved> {
    let mut best = (sweep_cpu(params, settings, range, direction)?, *settings);
    let first_failed = best.0.failed();
    let mut s = *settings;
    while best.0.failed() > 0 && s.samples < MAX_SAMPLES {
        s.samples *= 2;
        let r = sweep_cpu(params, &s, range, direction)?;
        if r.failed() < best.0.failed() {
            best = (r, s);
        }
    }
    Ok(Resolved {
        result: best.0,
        settings: best.1,
        first_failed,
    })
}

/// One point on the branch of a sweep over `range` in `direction`: a sweep in that direction
/// that ends at Ω (from the range's start going up, from its stop going down), else, outside
/// the range or where that fails, a robust start at Ω. CPU backend.
pub fn point_on_branch(
    params: &Params,
    settings: &HbmSettings,
    omega: f64,
    range: Option<OmegaRange>,
    direction: Direction,
) -> Result<Solution> {
    if let Some(r) = range {
        if r.start < omega && omega < r.stop {
            let (leg, dir) = match direction {
                Direction::Up => {
                    let k = ((omega - r.start) / r.step).floor();
                    (
                        OmegaRange::new(omega - k * r.step, omega, r.step),
                        Direction::Up,
                    )
                }
                _ => (OmegaRange::new(omega, r.stop, r.step), Direction::Down),
            };
            if let Ok(leg) = leg {
                let res = sweep_cpu(params, settings, leg, dir)?;
                if let Some(p) = res.points.iter().find(|p| (p.omega - omega).abs() < 1e-9) {
                    if p.solution.converged() {
                        return Ok(p.solution.clone());
                    }
                }
            }
        }
    }
    let (s, _) = robust_start(&mut Solver::cpu(*settings), params, omega)?;
    Ok(s)
}

/// [`point_on_branch`], with N doubled (up to [`MAX_SAMPLES`]) while the point fails; returns
/// the solution and the settings it was solved with.
pub fn point_resolved(
    params: &Params,
    settings: &HbmSettings,
    omega: f64,
    range: Option<OmegaRange>,
    direction: Direction,
) -> Result<(Solution, HbmSettings)> {
    let mut used = *settings;
    let mut s = point_on_branch(params, &used, omega, range, direction)?;
    while !s.converged() && used.samples < MAX_SAMPLES {
        used.samples *= 2;
        s = point_on_branch(params, &used, omega, range, direction)?;
    }
    Ok((s, used))
}
