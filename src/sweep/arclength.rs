//! Pseudo-arclength continuation in Ω: traces a response curve through folds, where the
//! fixed grid of section 5.2 jumps, and labels its stability and bifurcations.
//!
//! The unknowns are y = (a, Ω). A step goes from a solution y_i with unit tangent t_i:
//!
//! * **predictor**: y = y_i + ds·t_i (tangent), or along the secant through y_(i−1), y_i;
//! * **corrector**: bordered Newton on R(a, Ω) = 0 and the hyperplane t_i·W²·(y − y_i) = ds:
//!
//!   ```text
//!   [ J      ∂R/∂Ω ] [Δa]   [R]        J = A + M·G·P (eq. 27), with G = Δ⁺ diag(∂f/∂v) Δ
//!   [ (W²t)ᵀ       ] [ΔΩ] = [h]        ∂R/∂Ω = A'·a + M'·c + M·G·P'·a (analytic)
//!   ```
//!
//!   R and ∂f/∂v come from an [`Evaluator`] (so a batch of curves runs on the GPU just as a
//!   grid does); J is assembled on the host by [`AssemblyScratch::jacobian`]; the Fourier
//!   coefficients of f are recovered from the residue as c = M⁻¹·(R + Q − A·a);
//! * **tangent** at the new point: [J ∂R/∂Ω; (W²t_i)ᵀ]·t = (0, 1), normalised, ‖W·t‖ = 1. The
//!   last row makes t·W²·t_i > 0: the curve cannot turn back on itself. A step whose tangent
//!   turns by more than [`ArclengthSettings::max_turn_deg`] is refused and cut (it jumped
//!   branches or skipped a sharp corner), unless the step is already at its minimum.
//!
//! **Scaling.** W = diag(1/α, ..., 1/α, 1/β) with β the width of the Ω range and α the largest
//! ‖a‖ met so far (at least ‖Q‖, the excitation): Ω and the harmonics weigh alike, and ds is a
//! fraction of the range's size in both.
//!
//! **Step control.** After a converged step, ds ← ds·clamp(n*/n, 1/2, 2) with n the Newton
//! iterations and n* = [`ArclengthSettings::target_iterations`], within [ds_min, ds_max]. A
//! failed corrector halves ds; below ds_min the curve ends (`step-too-small`).
//!
//! **End.** Leaving the Ω range ends the curve with a last point solved exactly on the range's
//! end (Ω fixed); so does reaching `max_steps`.
//!
//! **Labels.** Folds (turning points of Ω: the tangent's Ω component changes sign; each fold is
//! then located by regula falsi on that component, and inserted as a point of its own), period
//! doubling (a real multiplier leaves the unit circle through −1), Neimark–Sacker (a complex
//! pair leaves it), and branch points (the determinant of the bordered tangent matrix changes
//! sign; or a real multiplier crosses +1 away from a fold). Multipliers are Hill's
//! ([`crate::stability`]).
//!
//! **Batches.** [`trace_batch`] advances several curves (lanes: other parameters, other
//! starts) together: every corrector iteration of every lane goes to the evaluator as one batch.

use crate::analytic::stick;
use crate::error::{Error, InvalidInput, Result};
use crate::eval::{Batch, Evaluation, Evaluator, Point};
use crate::hbm::aft::Aft;
use crate::linalg::{lu_factor_strided, lu_solve_strided, norm, padded_stride};
use crate::model::Operators;
use crate::newton::AssemblyScratch;
use crate::params::{HbmSettings, OmegaRange, Params};
use crate::solver::{CorrectorPass, SinglePoints, Solver};
pub use crate::stability::labels::{labels, Label, LabelKind, LabelPoint};
use crate::stability::{self, Stability};
use crate::sweep::grid::{robust_start, Branch, Direction, StartInfo, SweepConfig};
use rayon::prelude::*;
use serde::Serialize;

/// Which predictor.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Predictor {
    Tangent,
    Secant,
}

impl Predictor {
    pub fn parse(s: &str) -> std::result::Result<Self, InvalidInput> {
        match s {
            "tangent" => Ok(Predictor::Tangent),
            "secant" => Ok(Predictor::Secant),
            _ => Err(InvalidInput::new("predictor", s, "one of tangent, secant")),
        }
    }
}

/// The settings of the continuation (steps are in the scaled arclength, see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ArclengthSettings {
    /// The first step.
    pub ds: f64,
    pub ds_min: f64,
    pub ds_max: f64,
    /// n*, the Newton iterations per step the step control aims at.
    pub target_iterations: usize,
    /// A corrector that has not converged after this many iterations fails (the step is cut).
    pub max_corrector_iterations: usize,
    /// The curve ends after this many accepted steps.
    pub max_steps: usize,
    pub predictor: Predictor,
    /// The largest angle (degrees, in the scaled space) between consecutive tangents.
    pub max_turn_deg: f64,
    /// β: Ω's scale. None: the width of the Ω range.
    pub omega_scale: Option<f64>,
    /// α: the coefficients' scale. None: max(‖Q‖, the largest ‖a‖ met so far).
    pub amplitude_scale: Option<f64>,
    /// Compute Hill's multipliers at every point (and the labels that need them).
    pub stability: bool,
    /// Locate each fold precisely (regula falsi on dΩ/ds) and insert it as a point.
    pub refine_folds: bool,
}

impl Default for ArclengthSettings {
    fn default() -> Self {
        ArclengthSettings {
            ds: 0.005,
            ds_min: 1e-6,
            ds_max: 0.02,
            target_iterations: 4,
            max_corrector_iterations: 12,
            max_steps: 20_000,
            predictor: Predictor::Tangent,
            max_turn_deg: 30.0,
            omega_scale: None,
            amplitude_scale: None,
            stability: true,
            refine_folds: true,
        }
    }
}

impl ArclengthSettings {
    pub fn validate(&self) -> std::result::Result<(), InvalidInput> {
        let pos = |field: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(InvalidInput::new(field, v, "a finite number > 0"))
            }
        };
        pos("ds", self.ds)?;
        pos("ds-min", self.ds_min)?;
        pos("ds-max", self.ds_max)?;
        if !(self.ds_min <= self.ds && self.ds <= self.ds_max) {
            return Err(InvalidInput::new(
                "ds",
                self.ds,
                format!("ds-min = {} <= ds <= ds-max = {}", self.ds_min, self.ds_max),
            ));
        }
        if self.target_iterations == 0 {
            return Err(InvalidInput::new("target-iterations", 0, "an integer >= 1"));
        }
        if self.max_corrector_iterations < 2 {
            return Err(InvalidInput::new(
                "max-corrector-iterations",
                self.max_corrector_iterations,
                "an integer >= 2",
            ));
        }
        if self.max_steps == 0 {
            return Err(InvalidInput::new("max-steps", 0, "an integer >= 1"));
        }
        if !(self.max_turn_deg > 0.0 && self.max_turn_deg < 180.0) {
            return Err(InvalidInput::new(
                "max-turn-deg",
                self.max_turn_deg,
                "an angle in (0, 180) degrees",
            ));
        }
        if let Some(v) = self.omega_scale {
            pos("omega-scale", v)?;
        }
        if let Some(v) = self.amplitude_scale {
            pos("amplitude-scale", v)?;
        }
        Ok(())
    }
}

/// One solution on the curve.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ContinuationPoint {
    pub omega: f64,
    /// The scaled arclength from the curve's first point.
    pub s: f64,
    /// The coefficients a (layout of eq. 19).
    pub coeffs: Vec<f64>,
    /// Corrector iterations of the step that found it.
    pub iterations: usize,
    /// ‖R‖ at the point.
    pub residual: f64,
    /// Every stored point converged (failed steps are cut and retried, never stored).
    pub converged: bool,
    /// dΩ/ds, the tangent's Ω component (scaled): its sign changes at a fold.
    pub d_omega_ds: f64,
    /// Hill's multipliers (when requested).
    pub stability: Option<Stability>,
    /// True for a point inserted by fold refinement.
    pub refined: bool,
    /// The unit tangent (y-space, not scaled) and the sign of the bordered determinant.
    #[serde(skip)]
    pub tangent: Vec<f64>,
    #[serde(skip)]
    pub det_sign: f64,
    #[serde(skip)]
    pub slopes: Vec<f64>,
}

impl ContinuationPoint {
    /// "up" where Ω increases along the curve, "down" where it decreases.
    /// What the labeller reads of this point.
    pub fn label_point(&self) -> LabelPoint<'_> {
        LabelPoint {
            omega: self.omega,
            s: self.s,
            det_sign: self.det_sign,
            stability: self.stability.as_ref(),
        }
    }

    pub fn branch(&self) -> Branch {
        if self.d_omega_ds >= 0.0 {
            Branch::Up
        } else {
            Branch::Down
        }
    }
}

/// Why a curve ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum EndReason {
    LeftRange,
    MaxSteps,
    StepTooSmall,
    StartFailed,
}

/// One traced curve.
#[derive(Debug, Clone, Serialize)]
pub struct Curve {
    pub params: Params,
    pub points: Vec<ContinuationPoint>,
    pub labels: Vec<Label>,
    pub end: EndReason,
    /// Accepted and refused steps, corrector iterations and evaluated points in all.
    pub steps: usize,
    pub refused_steps: usize,
    pub iterations: usize,
}

/// Where one curve starts.
#[derive(Debug, Clone, PartialEq)]
pub struct CurveSpec {
    pub params: Params,
    pub omega: f64,
    /// The direction of Ω at the start.
    pub direction: Branch,
    /// A converged solution at `omega`, where known; otherwise a robust start is made.
    pub start: Option<Vec<f64>>,
}

/// The arclength continuation of a sweep configuration (the `sweep --continuation arclength`
/// command), with the same direction semantics as the grid sweep.
#[derive(Debug, Clone, Serialize)]
pub struct ArclengthResult {
    pub curves: Vec<Curve>,
    pub starts: Vec<StartInfo>,
}

impl ArclengthResult {
    pub fn points(&self) -> usize {
        self.curves.iter().map(|c| c.points.len()).sum()
    }
}

/// The hyperplane (or Ω fixed) that closes the bordered system.
#[derive(Debug, Clone)]
enum Constraint {
    /// normal·(y − anchor) = ds.
    Plane {
        normal: Vec<f64>,
        anchor: Vec<f64>,
        ds: f64,
    },
    /// Ω = value.
    Omega(f64),
}

impl Constraint {
    fn value(&self, y: &[f64]) -> f64 {
        match self {
            Constraint::Plane { normal, anchor, ds } => {
                normal
                    .iter()
                    .zip(y)
                    .zip(anchor)
                    .map(|((n, y), a)| n * (y - a))
                    .sum::<f64>()
                    - ds
            }
            Constraint::Omega(w) => y[y.len() - 1] - w,
        }
    }
    fn row(&self, dim1: usize, out: &mut [f64]) {
        match self {
            Constraint::Plane { normal, .. } => out.copy_from_slice(normal),
            Constraint::Omega(_) => {
                out.iter_mut().for_each(|x| *x = 0.0);
                out[dim1 - 1] = 1.0;
            }
        }
    }
}

/// One corrector solve.
struct Job {
    params: Params,
    y: Vec<f64>,
    constraint: Constraint,
    iterations: usize,
    last_step: f64,
    r_norm: f64,
    outcome: Option<bool>,
    slopes: Vec<f64>,
    /// The tangent orientation for the tangent solve at the end.
    reference: Vec<f64>,
    /// Eq. (30) is tested only after this many steps (one more f64 step after a device solve).
    min_iterations: usize,
}

impl Job {
    /// A corrector job from the predicted `y` = (a, Ω), not yet run.
    fn new(params: Params, y: Vec<f64>, constraint: Constraint, reference: Vec<f64>) -> Job {
        Job {
            params,
            y,
            constraint,
            iterations: 0,
            last_step: 0.0,
            r_norm: f64::INFINITY,
            outcome: None,
            slopes: Vec::new(),
            min_iterations: 1,
            reference,
        }
    }
}

/// The host's share of the bordered Newton: ∂R/∂Ω, J, and their small dense solves.
struct BorderedSystem {
    settings: HbmSettings,
    aft: Aft,
    scratch: AssemblyScratch,
    aft_ws: crate::hbm::aft::AftScratch,
    big: Vec<f64>,
    piv: Vec<usize>,
    buf: Vec<Vec<f64>>,
}

impl BorderedSystem {
    fn new(settings: HbmSettings) -> BorderedSystem {
        let aft = Aft::new(settings.samples);
        let scratch = AssemblyScratch::new(&aft, settings.harmonics);
        let aft_ws = aft.scratch();
        let d1 = settings.n_coeffs() + 1;
        BorderedSystem {
            settings,
            aft,
            scratch,
            aft_ws,
            big: vec![0.0; d1 * padded_stride(d1)],
            piv: vec![0; d1],
            buf: vec![vec![0.0; settings.samples.max(d1)]; 4],
        }
    }

    /// ∂R/∂Ω at (a, Ω) from the residue R and the slopes there.
    fn r_omega(
        &mut self,
        params: &Params,
        ops: &Operators,
        a: &[f64],
        omega: f64,
        r: &[f64],
        slopes: &[f64],
        out: &mut [f64],
    ) {
        let dim = self.settings.n_coeffs();
        let d = Operators::d_omega(params, omega, &self.settings);
        let [b0, b1, b2, b3] = &mut self.buf[..] else {
            unreachable!()
        };
        // c = M⁻¹·(R + Q − A·a): the coefficients of f, recovered from what the evaluator returned.
        Operators::apply(&ops.a, a, &mut b0[..dim]);
        for i in 0..dim {
            b1[i] = r[i] + ops.q[i] - b0[i];
        }
        let m_ok = ops.m.iter().all(|m| m.norm() > 1e-12);
        if m_ok {
            Operators::apply_inverse(&ops.m, &b1[..dim], &mut b2[..dim]);
        } else {
            // M singular (undamped resonance): evaluate f on the host instead.
            Operators::apply(&ops.p, a, &mut b0[..dim]);
            self.aft.synthesize(
                &b0[..dim],
                &mut b3[..self.settings.samples],
                &mut self.aft_ws,
            );
            for x in b3[..self.settings.samples].iter_mut() {
                *x = ops.law.force(*x);
            }
            self.aft.analyze(
                &b3[..self.settings.samples],
                &mut b2[..dim],
                &mut self.aft_ws,
            );
        }
        // A'·a + M'·c.
        Operators::apply(&d.a, a, out);
        Operators::apply_add(&d.m, &b2[..dim], out);
        if !d.p_is_zero {
            // M·G·P'·a, with G·x = Δ⁺(g·Δx): one synthesis and one analysis.
            Operators::apply(&d.p, a, &mut b0[..dim]);
            let n = self.settings.samples;
            self.aft
                .synthesize(&b0[..dim], &mut b3[..n], &mut self.aft_ws);
            for (x, g) in b3[..n].iter_mut().zip(slopes) {
                *x *= g;
            }
            self.aft.analyze(&b3[..n], &mut b1[..dim], &mut self.aft_ws);
            Operators::apply_add(&ops.m, &b1[..dim], out);
        }
    }

    /// Builds the bordered matrix [J ∂R/∂Ω; row] into `self.big` and factors it.
    fn factor_bordered(
        &mut self,
        params: &Params,
        a: &[f64],
        omega: f64,
        r: &[f64],
        slopes: &[f64],
        row: &[f64],
    ) -> bool {
        let dim = self.settings.n_coeffs();
        let d1 = dim + 1;
        let ops = Operators::new(params, omega, &self.settings);
        let mut ro = vec![0.0; dim];
        self.r_omega(params, &ops, a, omega, r, slopes, &mut ro);
        let j = self.scratch.jacobian(&self.aft, &ops, slopes);
        // Rows of the padded stride, so that the AVX2 factorisation serves the bordered
        // system too.
        let ld = padded_stride(d1);
        for i in 0..dim {
            self.big[i * ld..i * ld + dim].copy_from_slice(&j[i * dim..(i + 1) * dim]);
            self.big[i * ld + dim] = ro[i];
        }
        self.big[dim * ld..dim * ld + d1].copy_from_slice(row);
        lu_factor_strided(&mut self.big, d1, ld, &mut self.piv)
    }

    fn solve(&self, b: &[f64], x: &mut [f64]) {
        lu_solve_strided(&self.big, b.len(), padded_stride(b.len()), &self.piv, b, x);
    }

    /// The sign of the determinant of the factored matrix.
    fn det_sign(&self) -> f64 {
        let d1 = self.piv.len();
        let ld = padded_stride(d1);
        let mut sign = 1.0;
        for i in 0..d1 {
            if self.big[i * ld + i] < 0.0 {
                sign = -sign;
            }
        }
        // The parity of the row permutation: count the cycles.
        let mut seen = vec![false; d1];
        for i in 0..d1 {
            if seen[i] {
                continue;
            }
            let mut j = i;
            let mut len = 0;
            while !seen[j] {
                seen[j] = true;
                j = self.piv[j];
                len += 1;
            }
            if len % 2 == 0 {
                sign = -sign;
            }
        }
        sign
    }

    /// The unit tangent at a solution (y, slopes, R), oriented by `reference` (y-space):
    /// t·W²·reference > 0. Returns (t, sign of the bordered determinant with t's row).
    fn tangent(
        &mut self,
        params: &Params,
        y: &[f64],
        r: &[f64],
        slopes: &[f64],
        reference: &[f64],
        w2: &[f64],
    ) -> Option<(Vec<f64>, f64)> {
        let d1 = y.len();
        let dim = d1 - 1;
        let row: Vec<f64> = reference.iter().zip(w2).map(|(t, w)| t * w).collect();
        if !self.factor_bordered(params, &y[..dim], y[dim], r, slopes, &row) {
            return None;
        }
        let mut rhs = vec![0.0; d1];
        rhs[dim] = 1.0;
        let mut t = vec![0.0; d1];
        self.solve(&rhs, &mut t);
        let nrm = t.iter().zip(w2).map(|(x, w)| x * x * w).sum::<f64>().sqrt();
        if !(nrm.is_finite() && nrm > 0.0) {
            return None;
        }
        t.iter_mut().for_each(|x| *x /= nrm);
        // The orientation of the curve at this point: sign det B' with B' = [J ∂R/∂Ω; (W²t)ᵀ].
        // B' is B = [J ∂R/∂Ω; (W²·reference)ᵀ] (factored above) with its last row replaced,
        // B' = B + e_n·(W²t − W²·reference)ᵀ, so by the matrix determinant lemma
        // det B' = det B·(1 + (W²t − W²·reference)ᵀ·B⁻¹e_n). B⁻¹e_n is the raw tangent nrm·t,
        // whose product with B's last row is 1, so the factor is (W²t)ᵀ·nrm·t = nrm > 0:
        // sign det B' = sign det B, from the factors at hand (no second factorisation).
        Some((t, self.det_sign()))
    }
}

/// The corrector, with the solver's policy ([`Solver::correct`]): on an f64 evaluator to the
/// settings' ε; on a single-precision one first there, then on the f64 twin, where the jobs
/// the device converged start again with a few more steps allowed.
fn correct(
    solver: &mut Solver,
    bordered: &mut BorderedSystem,
    eval: &mut Evaluation,
    jobs: &mut [Job],
    max_iterations: usize,
) -> Result<usize> {
    solver.correct(|ev, pass| match pass {
        CorrectorPass::Exact { tol } | CorrectorPass::Device { tol } => {
            correct_once(ev, bordered, eval, jobs, max_iterations, tol)
        }
        CorrectorPass::Polish {
            tol,
            extra_iterations,
        } => {
            for j in jobs.iter_mut().filter(|j| j.outcome == Some(true)) {
                j.outcome = None;
                j.r_norm = f64::INFINITY;
                j.min_iterations = j.iterations + 1;
            }
            correct_once(
                ev,
                bordered,
                eval,
                jobs,
                max_iterations + extra_iterations,
                tol,
            )
        }
    })
}

/// One bordered-Newton loop for a batch of jobs, every iteration one evaluator batch.
fn correct_once(
    ev: &mut dyn Evaluator,
    bordered: &mut BorderedSystem,
    eval: &mut Evaluation,
    jobs: &mut [Job],
    max_iterations: usize,
    tol: f64,
) -> Result<usize> {
    let settings = bordered.settings;
    let dim = settings.n_coeffs();
    let n = settings.samples;
    let mut evaluations = 0;
    loop {
        let active: Vec<usize> = (0..jobs.len())
            .filter(|&i| jobs[i].outcome.is_none())
            .collect();
        if active.is_empty() {
            return Ok(evaluations);
        }
        let points: Vec<Point> = active
            .iter()
            .map(|&i| Point {
                omega: jobs[i].y[dim],
                params: jobs[i].params,
            })
            .collect();
        let ops: Vec<Operators> = points
            .iter()
            .map(|p| Operators::new(&p.params, p.omega, &settings))
            .collect();
        let mut coeffs = Vec::with_capacity(active.len() * dim);
        for &i in &active {
            coeffs.extend_from_slice(&jobs[i].y[..dim]);
        }
        ev.evaluate(
            &Batch {
                settings: &settings,
                points: &points,
                ops: &ops,
                coeffs: &coeffs,
            },
            eval,
        )?;
        evaluations += active.len();
        for (k, &i) in active.iter().enumerate() {
            let job = &mut jobs[i];
            let r = &eval.residues[k * dim..(k + 1) * dim];
            let g = &eval.slopes[k * n..(k + 1) * n];
            let h = job.constraint.value(&job.y);
            let rn = (norm(r).powi(2) + h * h).sqrt();
            if !rn.is_finite() {
                job.outcome = Some(false);
                continue;
            }
            // Eq. (30) on the extended unknowns: the step and the residue, both.
            if job.iterations >= job.min_iterations
                && job.last_step <= tol * (1.0 + norm(&job.y))
                && rn <= tol
            {
                job.r_norm = rn;
                job.slopes.clear();
                job.slopes.extend_from_slice(g);
                job.slopes.extend_from_slice(r); // residues follow the slopes
                job.outcome = Some(true);
                continue;
            }
            // A corrector that grows the residue is leaving the curve: give up, cut the step.
            if job.iterations >= max_iterations || (job.iterations > 1 && rn > 2.0 * job.r_norm) {
                job.outcome = Some(false);
                continue;
            }
            job.r_norm = rn;
            let mut row = vec![0.0; dim + 1];
            job.constraint.row(dim + 1, &mut row);
            let y = job.y.clone();
            if !bordered.factor_bordered(&job.params, &y[..dim], y[dim], r, g, &row) {
                job.outcome = Some(false);
                continue;
            }
            let mut rhs = r.to_vec();
            rhs.push(h);
            let mut dy = vec![0.0; dim + 1];
            bordered.solve(&rhs, &mut dy);
            if !dy.iter().all(|x| x.is_finite()) {
                job.outcome = Some(false);
                continue;
            }
            for (y, d) in job.y.iter_mut().zip(&dy) {
                *y -= d;
            }
            if job.y[dim].is_nan() || job.y[dim] <= 0.0 {
                // Ω must stay positive: the operators are not defined at Ω ≤ 0.
                job.outcome = Some(false);
                continue;
            }
            job.last_step = norm(&dy);
            job.iterations += 1;
        }
    }
}

/// The state of one lane.
struct Lane {
    params: Params,
    points: Vec<ContinuationPoint>,
    ds: f64,
    alpha: f64,
    end: Option<EndReason>,
    steps: usize,
    refused: usize,
    iterations: usize,
}

fn weights(dim: usize, alpha: f64, beta: f64) -> Vec<f64> {
    let mut w2 = vec![1.0 / (alpha * alpha); dim + 1];
    w2[dim] = 1.0 / (beta * beta);
    w2
}

fn y_of(p: &ContinuationPoint) -> Vec<f64> {
    let mut y = p.coeffs.clone();
    y.push(p.omega);
    y
}

/// Traces several curves together (lanes advance in lockstep: one evaluator batch per
/// corrector iteration for all of them).
pub fn trace_batch(
    solver: &mut Solver,
    range: &OmegaRange,
    cfg: &ArclengthSettings,
    specs: &[CurveSpec],
) -> Result<Vec<Curve>> {
    let settings = &solver.settings().clone();
    cfg.validate()?;
    settings.validate()?;
    range.validate("omega")?;
    let dim = settings.n_coeffs();
    let beta = cfg.omega_scale.unwrap_or(range.stop - range.start);
    let mut bordered = BorderedSystem::new(*settings);
    let mut eval = Evaluation::default();
    let (lo, hi) = (range.start, range.stop);
    let cos_max = cfg.max_turn_deg.to_radians().cos();

    // Starts: a converged solution at each lane's first Ω.
    let mut lanes: Vec<Lane> = Vec::with_capacity(specs.len());
    let mut first_jobs: Vec<(usize, Job)> = Vec::new();
    for (li, spec) in specs.iter().enumerate() {
        spec.params.validate()?;
        let start = match &spec.start {
            Some(a) if a.len() == dim => Some(a.clone()),
            Some(a) => {
                return Err(Error::WrongLength {
                    what: "continuation start",
                    expected: dim,
                    found: a.len(),
                })
            }
            None => {
                // The start in f64 (on the host where the evaluator is single precision).
                solver.set_single_points(SinglePoints::OnHost);
                let start = robust_start(solver, &spec.params, spec.omega);
                solver.set_single_points(SinglePoints::OnEvaluator);
                let (s, _) = start?;
                s.converged().then_some(s.coeffs)
            }
        };
        let q_norm = norm(&Operators::new(&spec.params, spec.omega, settings).q);
        let mut lane = Lane {
            params: spec.params,
            points: Vec::new(),
            ds: cfg.ds,
            alpha: cfg.amplitude_scale.unwrap_or(q_norm.max(1e-12)),
            end: None,
            steps: 0,
            refused: 0,
            iterations: 0,
        };
        match start {
            None => lane.end = Some(EndReason::StartFailed),
            Some(a) => {
                if cfg.amplitude_scale.is_none() {
                    lane.alpha = lane.alpha.max(norm(&a));
                }
                let mut y = a;
                y.push(spec.omega);
                let sign = if spec.direction == Branch::Up {
                    1.0
                } else {
                    -1.0
                };
                let mut reference = vec![0.0; dim + 1];
                reference[dim] = sign;
                // Polish at fixed Ω through the bordered corrector: gives R and the slopes there.
                first_jobs.push((
                    li,
                    Job::new(spec.params, y, Constraint::Omega(spec.omega), reference),
                ));
            }
        }
        lanes.push(lane);
    }
    {
        let jobs = correct_held(
            solver,
            &mut bordered,
            &mut eval,
            &mut first_jobs,
            cfg.max_corrector_iterations,
        )?;
        for ((li, _), job) in first_jobs.iter().zip(jobs) {
            let lane = &mut lanes[*li];
            if job.outcome != Some(true) {
                lane.end = Some(EndReason::StartFailed);
                continue;
            }
            let w2 = weights(dim, lane.alpha, beta);
            let n = settings.samples;
            let (g, r) = job.slopes.split_at(n);
            match bordered.tangent(&lane.params, &job.y, r, g, &job.reference, &w2) {
                Some(tangent) => lane
                    .points
                    .push(converged_point(&job, 0.0, tangent, g, false)),
                None => lane.end = Some(EndReason::StartFailed),
            }
        }
    }

    // Steps: all lanes that are still going, one predictor-corrector round at a time.
    loop {
        let active: Vec<usize> = (0..lanes.len())
            .filter(|&i| lanes[i].end.is_none())
            .collect();
        if active.is_empty() {
            break;
        }
        let mut jobs: Vec<Job> = Vec::with_capacity(active.len());
        for &li in &active {
            let lane = &lanes[li];
            let last = lane.points.last().expect("a started lane has a point");
            let y0 = y_of(last);
            let w2 = weights(dim, lane.alpha, beta);
            // The predictor direction: the tangent, or the secant through the last two points.
            let dir: Vec<f64> = match (cfg.predictor, lane.points.len()) {
                (Predictor::Secant, k) if k >= 2 => {
                    let prev = y_of(&lane.points[k - 2]);
                    let d: Vec<f64> = y0.iter().zip(&prev).map(|(a, b)| a - b).collect();
                    let nrm = d
                        .iter()
                        .zip(&w2)
                        .map(|(x, w)| x * x * w)
                        .sum::<f64>()
                        .sqrt();
                    if nrm > 0.0 {
                        d.iter().map(|x| x / nrm).collect()
                    } else {
                        last.tangent.clone()
                    }
                }
                _ => last.tangent.clone(),
            };
            let y: Vec<f64> = y0.iter().zip(&dir).map(|(y, t)| y + lane.ds * t).collect();
            let normal: Vec<f64> = dir.iter().zip(&w2).map(|(t, w)| t * w).collect();
            jobs.push(Job::new(
                lane.params,
                y,
                Constraint::Plane {
                    normal,
                    anchor: y0,
                    ds: lane.ds,
                },
                last.tangent.clone(),
            ));
        }
        correct(
            solver,
            &mut bordered,
            &mut eval,
            &mut jobs,
            cfg.max_corrector_iterations,
        )?;
        let mut boundary: Vec<(usize, Job)> = Vec::new();
        for (job, &li) in jobs.into_iter().zip(&active) {
            let lane = &mut lanes[li];
            lane.iterations += job.iterations;
            let last = lane.points.last().expect("started").clone();
            let mut accepted = None;
            if job.outcome == Some(true) {
                if cfg.amplitude_scale.is_none() {
                    lane.alpha = lane.alpha.max(norm(&job.y[..dim]));
                }
                let w2 = weights(dim, lane.alpha, beta);
                let n = settings.samples;
                let (g, r) = job.slopes.split_at(n);
                if let Some((t, det)) =
                    bordered.tangent(&lane.params, &job.y, r, g, &last.tangent, &w2)
                {
                    let cos: f64 = t
                        .iter()
                        .zip(&last.tangent)
                        .zip(&w2)
                        .map(|((a, b), w)| a * b * w)
                        .sum::<f64>()
                        / last
                            .tangent
                            .iter()
                            .zip(&w2)
                            .map(|(a, w)| a * a * w)
                            .sum::<f64>()
                            .sqrt();
                    if cos >= cos_max || lane.ds <= cfg.ds_min * 1.000001 {
                        let s = last.s + weighted_distance(&job.y, &y_of(&last), &w2);
                        accepted = Some(converged_point(&job, s, (t, det), g, false));
                    }
                }
            }
            lane.steps += 1;
            match accepted {
                Some(p) => {
                    let its = job.iterations.max(1) as f64;
                    let factor = (cfg.target_iterations as f64 / its).clamp(0.5, 2.0);
                    lane.ds = (lane.ds * factor).clamp(cfg.ds_min, cfg.ds_max);
                    if p.omega < lo || p.omega > hi {
                        // Out of range: solve the last point on the range's end instead.
                        let wb = if p.omega < lo { lo } else { hi };
                        let y0 = y_of(&last);
                        let y1 = y_of(&p);
                        let frac = ((wb - last.omega) / (p.omega - last.omega)).clamp(0.0, 1.0);
                        let y: Vec<f64> = y0
                            .iter()
                            .zip(&y1)
                            .map(|(a, b)| a + frac * (b - a))
                            .collect();
                        boundary.push((
                            li,
                            Job::new(lane.params, y, Constraint::Omega(wb), p.tangent.clone()),
                        ));
                        lane.end = Some(EndReason::LeftRange);
                        // Keep p until the boundary point replaces it.
                        lane.points.push(p);
                    } else {
                        lane.points.push(p);
                        if lane.points.len() > cfg.max_steps {
                            lane.end = Some(EndReason::MaxSteps);
                        }
                    }
                }
                None => {
                    lane.refused += 1;
                    if lane.ds <= cfg.ds_min * 1.000001 {
                        lane.end = Some(EndReason::StepTooSmall);
                    } else {
                        lane.ds = (lane.ds * 0.5).max(cfg.ds_min);
                    }
                }
            }
        }
        if !boundary.is_empty() {
            let jobs = correct_held(
                solver,
                &mut bordered,
                &mut eval,
                &mut boundary,
                cfg.max_corrector_iterations,
            )?;
            for ((li, _), job) in boundary.iter().zip(jobs) {
                let lane = &mut lanes[*li];
                lane.iterations += job.iterations;
                let outside = lane.points.pop().expect("pushed above");
                if job.outcome != Some(true) {
                    // The end could not be solved exactly: keep the curve inside the range.
                    continue;
                }
                let last = lane.points.last().expect("start point").clone();
                let w2 = weights(dim, lane.alpha, beta);
                let n = settings.samples;
                let (g, r) = job.slopes.split_at(n);
                let tangent = bordered
                    .tangent(&lane.params, &job.y, r, g, &outside.tangent, &w2)
                    .unwrap_or((outside.tangent.clone(), outside.det_sign));
                let s = last.s + weighted_distance(&job.y, &y_of(&last), &w2);
                lane.points
                    .push(converged_point(&job, s, tangent, g, false));
            }
        }
    }

    let mut curves = Vec::with_capacity(lanes.len());
    for lane in lanes {
        let mut curve = Curve {
            params: lane.params,
            points: lane.points,
            labels: Vec::new(),
            end: lane.end.unwrap_or(EndReason::MaxSteps),
            steps: lane.steps,
            refused_steps: lane.refused,
            iterations: lane.iterations,
        };
        finish_curve(
            solver,
            &mut bordered,
            &mut eval,
            settings,
            cfg,
            beta,
            lane.alpha,
            &mut curve,
        )?;
        curves.push(curve);
    }
    Ok(curves)
}

/// The curve point of a converged corrector job, at arclength `s`, with its unit tangent, the
/// orientation sign and the slopes there.
fn converged_point(
    job: &Job,
    s: f64,
    (tangent, det_sign): (Vec<f64>, f64),
    slopes: &[f64],
    refined: bool,
) -> ContinuationPoint {
    let dim = job.y.len() - 1;
    ContinuationPoint {
        omega: job.y[dim],
        s,
        coeffs: job.y[..dim].to_vec(),
        iterations: job.iterations,
        residual: job.r_norm,
        converged: true,
        d_omega_ds: tangent[dim],
        stability: None,
        refined,
        tangent,
        det_sign,
        slopes: slopes.to_vec(),
    }
}

/// ‖a − b‖ in the weighted norm of the arclength (weights `w2`).
fn weighted_distance(a: &[f64], b: &[f64], w2: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .zip(w2)
        .map(|((x, y), w)| (x - y) * (x - y) * w)
        .sum::<f64>()
        .sqrt()
}

/// [`correct`] on the jobs of `held` (lane index, job), which are taken out of it.
fn correct_held(
    solver: &mut Solver,
    bordered: &mut BorderedSystem,
    eval: &mut Evaluation,
    held: &mut [(usize, Job)],
    max_iterations: usize,
) -> Result<Vec<Job>> {
    let mut jobs: Vec<Job> = held
        .iter_mut()
        .map(|(_, j)| std::mem::replace(j, dummy_job()))
        .collect();
    correct(solver, bordered, eval, &mut jobs, max_iterations)?;
    Ok(jobs)
}

fn dummy_job() -> Job {
    Job {
        params: Params::default(),
        y: Vec::new(),
        constraint: Constraint::Omega(0.0),
        iterations: 0,
        last_step: 0.0,
        r_norm: 0.0,
        outcome: Some(false),
        slopes: Vec::new(),
        min_iterations: 1,
        reference: Vec::new(),
    }
}

/// Traces one curve.
pub fn trace(
    solver: &mut Solver,
    range: &OmegaRange,
    cfg: &ArclengthSettings,
    spec: &CurveSpec,
) -> Result<Curve> {
    Ok(trace_batch(solver, range, cfg, std::slice::from_ref(spec))?.remove(0))
}

/// Fold refinement, stability and labels of a finished curve.
#[allow(clippy::too_many_arguments)]
fn finish_curve(
    solver: &mut Solver,
    bordered: &mut BorderedSystem,
    eval: &mut Evaluation,
    settings: &HbmSettings,
    cfg: &ArclengthSettings,
    beta: f64,
    alpha: f64,
    curve: &mut Curve,
) -> Result<()> {
    let dim = settings.n_coeffs();
    let w2 = weights(dim, alpha, beta);
    // The arclength with the final scaling, so that s is one metric along the whole curve.
    recompute_s(&mut curve.points, &w2);
    // Folds: dΩ/ds changes sign between two points.
    let mut folds = Vec::new();
    let mut i = 0;
    while i + 1 < curve.points.len() {
        let (a, b) = (&curve.points[i], &curve.points[i + 1]);
        if a.d_omega_ds * b.d_omega_ds < 0.0 {
            let p = if cfg.refine_folds {
                locate_fold(
                    solver,
                    bordered,
                    eval,
                    settings,
                    cfg,
                    &curve.params,
                    a,
                    b,
                    &w2,
                )?
            } else {
                None
            };
            match p {
                Some(p) => {
                    curve.points.insert(i + 1, p);
                    folds.push(i + 1);
                    i += 2;
                }
                None => {
                    // Not refined: label the point with the smaller |dΩ/ds|.
                    let k = if a.d_omega_ds.abs() <= b.d_omega_ds.abs() {
                        i
                    } else {
                        i + 1
                    };
                    folds.push(k);
                    i += 1;
                }
            }
        } else {
            i += 1;
        }
    }
    recompute_s(&mut curve.points, &w2);
    if cfg.stability {
        let aft = Aft::new(settings.samples);
        let params = curve.params;
        let results: Vec<Result<Stability>> = curve
            .points
            .par_iter()
            .map(|p| stability::floquet(&params, p.omega, settings, &aft, &p.slopes, &p.coeffs))
            .collect();
        for (p, s) in curve.points.iter_mut().zip(results) {
            p.stability = Some(s?);
        }
    }
    let points: Vec<LabelPoint> = curve
        .points
        .iter()
        .map(ContinuationPoint::label_point)
        .collect();
    curve.labels = labels(&points, &folds);
    Ok(())
}

fn recompute_s(points: &mut [ContinuationPoint], w2: &[f64]) {
    let mut s = 0.0;
    for i in 0..points.len() {
        if i > 0 {
            let (a, b) = (y_of(&points[i - 1]), y_of(&points[i]));
            s += a
                .iter()
                .zip(&b)
                .zip(w2)
                .map(|((x, y), w)| (x - y) * (x - y) * w)
                .sum::<f64>()
                .sqrt();
        }
        points[i].s = s;
    }
}

/// Locates a fold between `a` and `b` (dΩ/ds of opposite signs) by regula falsi (Illinois) on
/// dΩ/ds(σ), σ the distance along a's tangent hyperplane family from a.
#[allow(clippy::too_many_arguments)]
fn locate_fold(
    solver: &mut Solver,
    bordered: &mut BorderedSystem,
    eval: &mut Evaluation,
    settings: &HbmSettings,
    cfg: &ArclengthSettings,
    params: &Params,
    a: &ContinuationPoint,
    b: &ContinuationPoint,
    w2: &[f64],
) -> Result<Option<ContinuationPoint>> {
    let dim = settings.n_coeffs();
    let ya = y_of(a);
    let yb = y_of(b);
    let normal: Vec<f64> = a.tangent.iter().zip(w2).map(|(t, w)| t * w).collect();
    let proj = |y: &[f64]| -> f64 {
        normal
            .iter()
            .zip(y)
            .zip(&ya)
            .map(|((n, y), a)| n * (y - a))
            .sum()
    };
    let (mut s_lo, mut f_lo) = (0.0, a.d_omega_ds);
    let (mut s_hi, mut f_hi) = (proj(&yb), b.d_omega_ds);
    if s_hi.is_nan() || s_hi <= 0.0 {
        return Ok(None);
    }
    let (mut y_lo, mut y_hi) = (ya.clone(), yb.clone());
    let mut side = 0i32;
    let mut best: Option<ContinuationPoint> = None;
    for _ in 0..40 {
        let s = (s_lo * f_hi - s_hi * f_lo) / (f_hi - f_lo);
        let s = if s.is_finite() && s > s_lo && s < s_hi {
            s
        } else {
            0.5 * (s_lo + s_hi)
        };
        // Predictor: interpolate between the bracketing solutions.
        let frac = (s - s_lo) / (s_hi - s_lo);
        let y: Vec<f64> = y_lo
            .iter()
            .zip(&y_hi)
            .map(|(l, h)| l + frac * (h - l))
            .collect();
        let mut jobs = [Job::new(
            *params,
            y,
            Constraint::Plane {
                normal: normal.clone(),
                anchor: ya.clone(),
                ds: s,
            },
            a.tangent.clone(),
        )];
        correct(
            solver,
            bordered,
            eval,
            &mut jobs,
            cfg.max_corrector_iterations,
        )?;
        let [job] = jobs;
        if job.outcome != Some(true) {
            return Ok(best);
        }
        let (g, r) = job.slopes.split_at(settings.samples);
        let Some((t, det)) = bordered.tangent(params, &job.y, r, g, &a.tangent, w2) else {
            return Ok(best);
        };
        let f = t[dim];
        let p = converged_point(&job, 0.0, (t, det), g, true);
        let done = f.abs() < 1e-12 || (s_hi - s_lo) < 1e-13;
        best = Some(p);
        if done {
            break;
        }
        if f * f_lo > 0.0 {
            s_lo = s;
            f_lo = f;
            y_lo = job.y.clone();
            if side == -1 {
                f_hi *= 0.5;
            }
            side = -1;
        } else {
            s_hi = s;
            f_hi = f;
            y_hi = job.y.clone();
            if side == 1 {
                f_lo *= 0.5;
            }
            side = 1;
        }
    }
    Ok(best)
}

/// Runs the continuation for a sweep configuration: `up` starts at the range's start heading
/// up, `down` at its stop heading down, `both` traces those two curves as one batch, and `auto`
/// starts like the grid sweep (in pure stick, eq. 37, where there is any; otherwise at the top)
/// and, from a start inside the range, traces both ways and joins the two halves into one curve.
pub fn arclength_sweep(
    solver: &mut Solver,
    cfg: &SweepConfig,
    al: &ArclengthSettings,
) -> Result<ArclengthResult> {
    al.validate()?;
    cfg.params.validate()?;
    cfg.settings.validate()?;
    cfg.range.validate("omega")?;
    let p = cfg.params;
    let (lo, hi) = (cfg.range.start, cfg.range.stop);
    let spec = |omega: f64, direction: Branch| CurveSpec {
        params: p,
        omega,
        direction,
        start: None,
    };
    let info = |omega: f64, branch: Branch, curve: &Curve| StartInfo {
        branch,
        omega,
        in_pure_stick: stick::is_pure_stick(&p, omega),
        method: if curve.end == EndReason::StartFailed {
            "none".into()
        } else {
            "robust start, then arclength".into()
        },
    };
    let run = |solver: &mut Solver, specs: &[CurveSpec]| trace_batch(solver, &cfg.range, al, specs);
    let (curves, starts) = match cfg.direction {
        Direction::Up => {
            let c = run(solver, &[spec(lo, Branch::Up)])?;
            let s = vec![info(lo, Branch::Up, &c[0])];
            (c, s)
        }
        Direction::Down => {
            let c = run(solver, &[spec(hi, Branch::Down)])?;
            let s = vec![info(hi, Branch::Down, &c[0])];
            (c, s)
        }
        Direction::Both => {
            let c = run(solver, &[spec(lo, Branch::Up), spec(hi, Branch::Down)])?;
            let s = vec![info(lo, Branch::Up, &c[0]), info(hi, Branch::Down, &c[1])];
            (c, s)
        }
        Direction::Auto => {
            let grid = cfg.range.points();
            let stuck: Vec<bool> = grid.iter().map(|&w| stick::is_pure_stick(&p, w)).collect();
            let n = grid.len();
            let start = if stuck[n - 1] || !stuck.iter().any(|&x| x) {
                None
            } else if stuck[0] {
                Some(lo)
            } else {
                crate::sweep::grid::middle_of_longest_stick_run(&stuck).map(|i| grid[i])
            };
            match start {
                None => {
                    let c = run(solver, &[spec(hi, Branch::Down)])?;
                    let s = vec![info(hi, Branch::Down, &c[0])];
                    (c, s)
                }
                Some(w) if w == lo => {
                    let c = run(solver, &[spec(lo, Branch::Up)])?;
                    let s = vec![info(lo, Branch::Up, &c[0])];
                    (c, s)
                }
                Some(w) => {
                    let mut c = run(solver, &[spec(w, Branch::Down), spec(w, Branch::Up)])?;
                    let up = c.pop().expect("two lanes");
                    let down = c.pop().expect("two lanes");
                    let s = vec![info(w, Branch::Down, &down), info(w, Branch::Up, &up)];
                    (vec![join(down, up, &cfg.settings, al, &cfg.range)], s)
                }
            }
        }
    };
    Ok(ArclengthResult { curves, starts })
}

/// Joins a curve traced down from a start and one traced up from the same start into one
/// curve ordered by Ω's first direction, from the low end.
fn join(
    down: Curve,
    up: Curve,
    settings: &HbmSettings,
    al: &ArclengthSettings,
    range: &OmegaRange,
) -> Curve {
    if down.points.is_empty() {
        return up;
    }
    if up.points.is_empty() {
        let mut d = down;
        reverse(&mut d);
        return d;
    }
    let mut d = down;
    reverse(&mut d);
    let offset = d.points.len() - 1;
    let mut points = d.points;
    points.pop(); // the shared start point appears in both halves
    points.extend(up.points);
    let dim = settings.n_coeffs();
    let beta = al.omega_scale.unwrap_or(range.stop - range.start);
    let alpha = al.amplitude_scale.unwrap_or_else(|| {
        points.iter().map(|p| norm(&p.coeffs)).fold(
            norm(&Operators::new(&up.params, range.start, settings).q),
            f64::max,
        )
    });
    recompute_s(&mut points, &weights(dim, alpha, beta));
    let mut labels: Vec<Label> = d.labels;
    labels.extend(up.labels.into_iter().map(|mut l| {
        l.index += offset;
        l
    }));
    for l in labels.iter_mut() {
        l.s = points[l.index.min(points.len() - 1)].s;
    }
    labels.sort_by(|x, y| x.s.total_cmp(&y.s));
    Curve {
        params: up.params,
        points,
        labels,
        end: up.end,
        steps: d.steps + up.steps,
        refused_steps: d.refused_steps + up.refused_steps,
        iterations: d.iterations + up.iterations,
    }
}

/// Reverses a curve's order (tangents flip, labels re-index).
fn reverse(c: &mut Curve) {
    let n = c.points.len();
    c.points.reverse();
    let total = c.points.first().map(|p| p.s).unwrap_or(0.0);
    for p in c.points.iter_mut() {
        p.s = total - p.s;
        p.d_omega_ds = -p.d_omega_ds;
        p.det_sign = -p.det_sign;
        p.tangent.iter_mut().for_each(|x| *x = -*x);
    }
    for l in c.labels.iter_mut() {
        // A fold sits at its index; the others just after theirs: keep them between the same pair.
        l.index = match l.kind {
            LabelKind::Fold => n - 1 - l.index,
            _ => n - l.index,
        };
        l.s = total - l.s;
    }
    c.labels.reverse();
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::eval::cpu::CpuEvaluator;
    use crate::params::System;

    /// ∂R/∂Ω from the operators' analytic derivatives (and c recovered from R) against central
    /// differences of R evaluated by the CPU evaluator, for every system.
    #[test]
    fn r_omega_matches_finite_differences() {
        let settings = HbmSettings::new(5, 64).unwrap();
        let dim = settings.n_coeffs();
        let mut bordered = BorderedSystem::new(settings);
        let mut ev = CpuEvaluator::new(64, 5);
        let mut eval = Evaluation::default();
        for system in System::ALL {
            let params = Params {
                system,
                sigma: 5.0,
                ..Params::default()
            };
            let a: Vec<f64> = (0..dim)
                .map(|i| 0.3 * ((i as f64) * 1.3).sin() + 0.1)
                .collect();
            let w = 0.81;
            let mut residue_at = |omega: f64| {
                let pts = [Point { omega, params }];
                let ops = [Operators::new(&params, omega, &settings)];
                ev.evaluate(
                    &Batch {
                        settings: &settings,
                        points: &pts,
                        ops: &ops,
                        coeffs: &a,
                    },
                    &mut eval,
                )
                .unwrap();
                (eval.residues[..dim].to_vec(), eval.slopes[..64].to_vec())
            };
            let (r, g) = residue_at(w);
            let h = 1e-6;
            let (rp, _) = residue_at(w + h);
            let (rm, _) = residue_at(w - h);
            let ops = Operators::new(&params, w, &settings);
            let mut ro = vec![0.0; dim];
            bordered.r_omega(&params, &ops, &a, w, &r, &g, &mut ro);
            for i in 0..dim {
                let fd = (rp[i] - rm[i]) / (2.0 * h);
                // Central differences: O(h²) truncation plus O(ε/h) round-off, ~1e-9 here.
                assert!(
                    (fd - ro[i]).abs() <= 1e-6 * (1.0 + fd.abs()),
                    "{system:?} row {i}: fd {fd} vs analytic {}",
                    ro[i]
                );
            }
        }
    }

    /// Two halves traced down and up from a start inside the range, joined, give the curve
    /// traced from the low end: same folds, s increasing, labels on the fold points.
    #[test]
    fn halves_join_into_one_curve() {
        let settings = HbmSettings::new(1, 16).unwrap();
        let range = OmegaRange::new(0.5, 2.0, 0.01).unwrap();
        let cfg = ArclengthSettings::default();
        let params = Params {
            system: System::Duffing,
            zeta: 0.05,
            gamma: 0.1,
            force: 0.5,
            ..Params::default()
        };
        let mut solver = Solver::cpu(settings);
        let spec = |omega: f64, direction: Branch| CurveSpec {
            params,
            omega,
            direction,
            start: None,
        };
        // Ω = 1.8: above both folds, on the single (lower) branch.
        let mut halves = trace_batch(
            &mut solver,
            &range,
            &cfg,
            &[spec(1.8, Branch::Down), spec(1.8, Branch::Up)],
        )
        .unwrap();
        let up = halves.pop().unwrap();
        let down = halves.pop().unwrap();
        let joined = join(down, up, &settings, &cfg, &range);
        let whole = trace(&mut solver, &range, &cfg, &spec(0.5, Branch::Up)).unwrap();
        assert_eq!(joined.points.first().unwrap().omega, 0.5);
        assert_eq!(joined.points.last().unwrap().omega, 2.0);
        assert!(joined.points.windows(2).all(|w| w[1].s > w[0].s));
        let folds = |c: &Curve| -> Vec<f64> {
            c.labels
                .iter()
                .filter(|l| l.kind == LabelKind::Fold)
                .map(|l| {
                    // The label points at the fold point itself.
                    assert_eq!(c.points[l.index].omega, l.omega);
                    l.omega
                })
                .collect()
        };
        let (a, b) = (folds(&joined), folds(&whole));
        assert_eq!(a.len(), 2);
        for (x, y) in a.iter().zip(&b) {
            // The same folds located from different points: agreement to the refinement's tolerance.
            assert!((x - y).abs() < 1e-8, "{x} vs {y}");
        }
        // Orientation: Ω increases along the joined curve at its start, as along the whole.
        assert!(joined.points[0].d_omega_ds > 0.0);
    }

    #[test]
    fn settings_are_validated_with_the_field_name() {
        let bad = ArclengthSettings {
            ds: -1.0,
            ..Default::default()
        };
        assert_eq!(bad.validate().unwrap_err().field, "ds");
        let bad = ArclengthSettings {
            ds_min: 0.1,
            ds: 0.01,
            ..Default::default()
        };
        assert_eq!(bad.validate().unwrap_err().field, "ds");
        let bad = ArclengthSettings {
            max_turn_deg: 200.0,
            ..Default::default()
        };
        assert_eq!(bad.validate().unwrap_err().field, "max-turn-deg");
        assert_eq!(Predictor::parse("chord").unwrap_err().field, "predictor");
    }
}
