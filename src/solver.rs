//! The solver: Newton together with the backend that evaluates its batches.
//!
//! A [`Solver`] owns the evaluator of a run (the CPU twin, or a device behind
//! [`crate::eval::backend::Fallback`]), the f64 CPU twin where that evaluator is single
//! precision, and the [`Newton`] that drives them. It is the one place that decides how a
//! device solution becomes an f64 one: a single-precision evaluator solves with ε of eq. (30)
//! raised to [`DEVICE_TOL`], then at most [`POLISH_MAX_STEPS`] f64 Newton steps on the twin
//! polish every point, so that what is written is f64-accurate. The sweep strategies take a
//! `Solver` and never see that choice.
//!
//! Single points (a robust start, a retry with a subdivided step) are no work for a device.
//! [`Solver::solve_one`] solves them where [`SinglePoints`] says: on the evaluator itself
//! (polished like a batch), as the sequential sweep does, or on the f64 twin, as the batched
//! strategies do while the device is kept for the batches.

use crate::error::{Error, Result, StopReason};
use crate::eval::cpu::CpuEvaluator;
use crate::eval::{BackendInfo, Batch, Evaluation, Evaluator, Point};
use crate::newton::{Newton, NewtonStats, Solution};
use crate::params::{HbmSettings, Params};
use serde::Serialize;

/// ε of eq. (30) for Newton on a single-precision evaluator. The f32 residue has a floor of
/// about ε_f32 · (the scale of the terms of R) · √(2nh + 1) ≈ 6e-8 · 10 · 5 ≈ 3e-6 at the
/// paper's case, and the step inherits it through J⁻¹; 1e-4 sits above both floors, so the
/// device stops in the quadratic basin instead of backtracking on rounding noise.
pub const DEVICE_TOL: f64 = 1e-4;

/// At most this many f64 Newton steps polish a device solution. From ‖R‖ ≈ 1e-4 Newton's
/// quadratic convergence reaches 1e-10 in two steps; the third is for the step criterion of
/// eq. (30), which needs one more step to see that the step itself became small.
pub const POLISH_MAX_STEPS: usize = 3;

/// The polish's [`Newton::reuse_contraction`]: a factorisation is reused only after a step
/// that cut ‖R‖ a hundredfold (the quadratic regime, where the chord step contracts as well).
pub const POLISH_REUSE_CONTRACTION: f64 = 1e-2;

/// The settings of the device's Newton solve: as `settings`, with ε raised to [`DEVICE_TOL`].
pub fn device_settings(settings: &HbmSettings) -> HbmSettings {
    HbmSettings {
        tol: settings.tol.max(DEVICE_TOL),
        ..*settings
    }
}

/// A solution polished in f64, with what the device reported before.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Polished {
    /// The f64 solution: converged only if eq. (30) holds with the caller's ε in f64. Its
    /// `iterations` count the device's steps and the polish's together.
    pub solution: Solution,
    /// ‖R‖ at the device's solution, as the f32 evaluator computed it.
    pub device_residual: f64,
    /// The device's Newton steps.
    pub device_iterations: usize,
    /// Why the device's Newton stopped.
    pub device_reason: StopReason,
    /// The f64 steps of the polish (0 when no polish ran).
    pub polish_iterations: usize,
}

impl Polished {
    /// ‖R‖ in f64 after polishing.
    pub fn polished_residual(&self) -> f64 {
        self.solution.residual
    }
    /// True where the polished solution satisfies eq. (30) in f64.
    pub fn converged(&self) -> bool {
        self.solution.converged()
    }
    /// A solve that ran in f64 throughout: its own device fields, no polish.
    fn unpolished(solution: Solution) -> Polished {
        Polished {
            device_residual: solution.residual,
            device_iterations: solution.iterations,
            device_reason: solution.reason,
            polish_iterations: 0,
            solution,
        }
    }
}

/// Polishes device solutions: at most [`POLISH_MAX_STEPS`] f64 Newton steps each on `cpu`
/// (an f64 evaluator), from the device's coefficients. Points whose device result is not
/// finite are not polished and stay unconverged.
pub fn polish(
    cpu: &mut dyn Evaluator,
    settings: &HbmSettings,
    points: &[Point],
    device: &[Solution],
) -> Result<Vec<Polished>> {
    polish_with(cpu, settings, points, device, true)
}

/// [`polish`]; `reuse` false: no factorisation kept for reuse (see [`solve_polished_with`]).
fn polish_with(
    cpu: &mut dyn Evaluator,
    settings: &HbmSettings,
    points: &[Point],
    device: &[Solution],
    reuse: bool,
) -> Result<Vec<Polished>> {
    if device.len() != points.len() {
        return Err(Error::WrongLength {
            what: "device solutions",
            expected: points.len(),
            found: device.len(),
        });
    }
    let dim = settings.n_coeffs();
    let finite: Vec<usize> = (0..points.len())
        .filter(|&i| {
            device[i].coeffs.len() == dim && device[i].coeffs.iter().all(|x| x.is_finite())
        })
        .collect();
    let pts: Vec<Point> = finite.iter().map(|&i| points[i].clone()).collect();
    let guesses: Vec<f64> = finite
        .iter()
        .flat_map(|&i| device[i].coeffs.iter().copied())
        .collect();
    let mut newton = Newton::new(HbmSettings {
        max_iterations: POLISH_MAX_STEPS,
        ..*settings
    });
    newton.reuse_factorization &= reuse;
    // Three steps leave no room for slower chord steps: reuse only in the quadratic regime.
    newton.reuse_contraction = Some(POLISH_REUSE_CONTRACTION);
    let mut polished = newton.solve(cpu, &pts, &guesses)?.into_iter();
    let mut out: Vec<Polished> = device
        .iter()
        .map(|d| Polished {
            // Only the non-finite points keep this: never polished, never converged.
            solution: Solution {
                reason: StopReason::NonFinite,
                device_residual: Some(d.residual),
                ..d.clone()
            },
            device_residual: d.residual,
            device_iterations: d.iterations,
            device_reason: d.reason,
            polish_iterations: 0,
        })
        .collect();
    for &i in &finite {
        let s = polished
            .next()
            .expect("one polished solution per finite point");
        out[i].polish_iterations = s.iterations;
        out[i].solution = Solution {
            iterations: device[i].iterations + s.iterations,
            device_residual: Some(device[i].residual),
            ..s
        };
    }
    Ok(out)
}

/// Solves every point with `evaluator`; if it is single precision, on its own with ε raised to
/// [`DEVICE_TOL`] and then polished in f64 on `cpu`. On an f64 evaluator this is a plain
/// Newton solve (device fields = the solve's own, no polish).
pub fn solve_polished(
    evaluator: &mut dyn Evaluator,
    cpu: &mut dyn Evaluator,
    settings: &HbmSettings,
    points: &[Point],
    guesses: &[f64],
) -> Result<Vec<Polished>> {
    solve_polished_with(evaluator, cpu, settings, points, guesses, true)
}

/// [`solve_polished`]; `reuse` false: no factorisation is kept for reuse, as in a batch
/// larger than [`crate::newton::REUSE_MAX_BATCH`].
fn solve_polished_with(
    evaluator: &mut dyn Evaluator,
    cpu: &mut dyn Evaluator,
    settings: &HbmSettings,
    points: &[Point],
    guesses: &[f64],
    reuse: bool,
) -> Result<Vec<Polished>> {
    if evaluator.needs_polish() {
        let mut device_newton = Newton::new(device_settings(settings));
        device_newton.reuse_factorization &= reuse;
        let device = device_newton.solve(evaluator, points, guesses)?;
        polish_with(cpu, settings, points, &device, reuse)
    } else {
        let mut newton = Newton::new(*settings);
        newton.reuse_factorization &= reuse;
        let sols = newton.solve(evaluator, points, guesses)?;
        Ok(sols.into_iter().map(Polished::unpolished).collect())
    }
}

/// Where [`Solver::solve_one`] solves a single point.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum SinglePoints {
    /// On the evaluator, polished like a batch: every point of a sequential sweep.
    #[default]
    OnEvaluator,
    /// On the f64 twin where the evaluator is single precision: the batched strategies keep
    /// the device for their batches and solve starts and retries on the host.
    OnHost,
}

/// One pass of a caller's own corrector (see [`Solver::correct`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CorrectorPass {
    /// The only pass, on an f64 evaluator, to ε.
    Exact {
        /// ε of eq. (30).
        tol: f64,
    },
    /// The first of two passes, on the single-precision evaluator, to [`DEVICE_TOL`].
    Device {
        /// ε of the device pass.
        tol: f64,
    },
    /// The second pass, on the f64 twin, to ε: the corrector restarts the points that the
    /// device pass converged and allows them `extra_iterations` more steps.
    Polish {
        /// ε of eq. (30).
        tol: f64,
        /// The steps the polish may add ([`POLISH_MAX_STEPS`]).
        extra_iterations: usize,
    },
}

/// Newton, the evaluator of a run, and (for a single-precision evaluator) its f64 twin.
pub struct Solver<'a> {
    newton: Newton,
    evaluator: Box<dyn Evaluator + 'a>,
    /// The f64 twin: present exactly where the evaluator needs polish.
    twin: Option<CpuEvaluator>,
    single_points: SinglePoints,
}

impl<'a> Solver<'a> {
    /// A solver on `evaluator` for `settings`.
    pub fn new(evaluator: Box<dyn Evaluator + 'a>, settings: HbmSettings) -> Solver<'a> {
        Solver::with_newton(evaluator, Newton::new(settings))
    }

    /// A solver on a caller's [`Newton`] (e.g. with the reference Jacobian of eq. (27)).
    pub fn with_newton(evaluator: Box<dyn Evaluator + 'a>, newton: Newton) -> Solver<'a> {
        let s = newton.settings;
        let twin = evaluator
            .needs_polish()
            .then(|| CpuEvaluator::new(s.samples, s.harmonics));
        Solver {
            newton,
            evaluator,
            twin,
            single_points: SinglePoints::default(),
        }
    }

    /// A solver on a borrowed evaluator.
    pub fn borrowing(evaluator: &'a mut dyn Evaluator, settings: HbmSettings) -> Solver<'a> {
        Solver::new(Box::new(evaluator), settings)
    }

    /// Where single points are solved from now on.
    pub fn single_points(mut self, where_: SinglePoints) -> Self {
        self.single_points = where_;
        self
    }

    /// Sets where single points are solved (see [`SinglePoints`]).
    pub fn set_single_points(&mut self, where_: SinglePoints) {
        self.single_points = where_;
    }

    /// The harmonic-balance settings of its Newton.
    pub fn settings(&self) -> &HbmSettings {
        &self.newton.settings
    }

    /// The Newton counters summed over every solve of this solver's own Newton.
    pub fn stats(&self) -> NewtonStats {
        self.newton.stats()
    }

    /// The evaluator's description (after a device failure: the CPU's, with the reason).
    pub fn info(&self) -> BackendInfo {
        self.evaluator.info()
    }

    /// True where the evaluator is single precision and its solutions are polished in f64.
    pub fn polishes(&self) -> bool {
        self.twin.is_some() && self.evaluator.needs_polish()
    }

    /// Gives back its Newton (with its counters).
    pub fn into_newton(self) -> Newton {
        self.newton
    }

    /// Its Newton, for callers that set its options (`parallel`, `reuse_factorization`).
    pub fn newton_mut(&mut self) -> &mut Newton {
        &mut self.newton
    }

    /// Solves a batch, each point from its guess (one row of 2nh + 1 per point). On a
    /// single-precision evaluator the points are solved there and polished in f64. A point
    /// that does not converge comes back with its reason; errs only when `guesses` has the
    /// wrong length or the evaluator fails.
    pub fn solve_batch(&mut self, points: &[Point], guesses: &[f64]) -> Result<Vec<Solution>> {
        Ok(self
            .solve_batch_polished(points, guesses)?
            .into_iter()
            .map(|p| p.solution)
            .collect())
    }

    /// [`Solver::solve_batch`] for a part of a larger batch of `whole` points (None: this is
    /// the whole batch): the points are solved as they would be in the whole batch. Each
    /// point's Newton is its own but for one rule that reads the batch's size: factorisations
    /// are kept for reuse only in batches of at most [`crate::newton::REUSE_MAX_BATCH`].
    pub fn solve_batch_part(
        &mut self,
        points: &[Point],
        guesses: &[f64],
        whole: Option<usize>,
    ) -> Result<Vec<Solution>> {
        let keep = whole.is_none_or(|w| w <= crate::newton::REUSE_MAX_BATCH);
        if keep {
            return self.solve_batch(points, guesses);
        }
        let sols = match (&mut self.twin, self.evaluator.needs_polish()) {
            (Some(twin), true) => {
                let settings = self.newton.settings;
                solve_polished_with(
                    self.evaluator.as_mut(),
                    twin,
                    &settings,
                    points,
                    guesses,
                    false,
                )?
                .into_iter()
                .map(|p| p.solution)
                .collect()
            }
            _ => {
                let reuse = self.newton.reuse_factorization;
                self.newton.reuse_factorization = false;
                let r = self.newton.solve(self.evaluator.as_mut(), points, guesses);
                self.newton.reuse_factorization = reuse;
                r?
            }
        };
        Ok(sols)
    }

    /// [`Solver::solve_batch`], keeping what the device reported before the polish.
    pub fn solve_batch_polished(
        &mut self,
        points: &[Point],
        guesses: &[f64],
    ) -> Result<Vec<Polished>> {
        match (&mut self.twin, self.evaluator.needs_polish()) {
            (Some(twin), true) => {
                let settings = self.newton.settings;
                solve_polished(self.evaluator.as_mut(), twin, &settings, points, guesses)
            }
            _ => Ok(self
                .newton
                .solve(self.evaluator.as_mut(), points, guesses)?
                .into_iter()
                .map(Polished::unpolished)
                .collect()),
        }
    }

    /// Solves one point from one guess, where [`SinglePoints`] says.
    pub fn solve_one(&mut self, params: &Params, omega: f64, guess: &[f64]) -> Result<Solution> {
        let point = Point {
            omega,
            params: params.clone(),
        };
        if self.polishes() {
            if self.single_points == SinglePoints::OnHost {
                let twin = self.twin.as_mut().expect("a polishing solver has a twin");
                return self.newton.solve_one(twin, point, guess);
            }
            // A single-precision device: solve there to its own tolerance, then polish in f64
            // on a sequential twin (one point gains nothing from the pool).
            let s = self.newton.settings;
            let mut cpu = CpuEvaluator::new(s.samples, s.harmonics).sequential();
            let mut p = solve_polished(self.evaluator.as_mut(), &mut cpu, &s, &[point], guess)?;
            return Ok(p.remove(0).solution);
        }
        // Newton keeps its operators and buffers between calls: nothing is rebuilt per point
        // but the operators' values.
        self.newton.solve_one(self.evaluator.as_mut(), point, guess)
    }

    /// Runs a caller's own corrector (a Newton-like loop with its own linear algebra, as the
    /// bordered system of pseudo-arclength continuation) with the same policy as
    /// [`Solver::solve_batch`]: one [`CorrectorPass::Exact`] pass on an f64 evaluator; on a
    /// single-precision one a [`CorrectorPass::Device`] pass there and a
    /// [`CorrectorPass::Polish`] pass on the twin. Returns the sum of what the passes return
    /// (their evaluator batches).
    pub fn correct(
        &mut self,
        mut pass: impl FnMut(&mut dyn Evaluator, CorrectorPass) -> Result<usize>,
    ) -> Result<usize> {
        let tol = self.newton.settings.tol;
        match (&mut self.twin, self.evaluator.needs_polish()) {
            (Some(twin), true) => {
                let device = pass(
                    self.evaluator.as_mut(),
                    CorrectorPass::Device {
                        tol: tol.max(DEVICE_TOL),
                    },
                )?;
                let polish = pass(
                    twin,
                    CorrectorPass::Polish {
                        tol,
                        extra_iterations: POLISH_MAX_STEPS,
                    },
                )?;
                Ok(device + polish)
            }
            _ => pass(self.evaluator.as_mut(), CorrectorPass::Exact { tol }),
        }
    }

    /// Evaluates one batch on the evaluator (no Newton), for callers that need R and ∂f/∂v.
    pub fn evaluate(&mut self, batch: &Batch, out: &mut Evaluation) -> Result<()> {
        self.evaluator.evaluate(batch, out)
    }
}

impl Solver<'static> {
    /// A solver on the CPU twin (rayon over the points of a batch).
    pub fn cpu(settings: HbmSettings) -> Solver<'static> {
        Solver::new(
            Box::new(CpuEvaluator::new(settings.samples, settings.harmonics)),
            settings,
        )
    }

    /// A solver on the CPU twin for one thread of many: a sequential evaluator and a Newton
    /// that never hands work to the pool.
    pub fn cpu_sequential(settings: HbmSettings) -> Solver<'static> {
        let mut solver = Solver::new(
            Box::new(CpuEvaluator::new(settings.samples, settings.harmonics).sequential()),
            settings,
        );
        solver.newton.parallel = false;
        solver
    }
}
