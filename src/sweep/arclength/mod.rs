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
//! **Drivelines.** A network's unknowns are its nf clutch slips (nf·(2nh + 1) coefficients);
//! ∂R/∂Ω = A'·a − Q' comes from the Ω-derivative of its condensation
//! ([`crate::params::network::Network::fill_operators_d_omega`]). Its stability is the verdict
//! of [`crate::stability::network`] (the count of multipliers outside the unit circle, from
//! the network's monodromy matrix). Folds and branch points are labelled as above; where the
//! count changes elsewhere, the crossing is read from the change's parity: a complex pair
//! (Neimark–Sacker) adds two exponents to the strip, a real multiplier through −1 (period
//! doubling) one, and one through +1 is a fold or a branch point, labelled already.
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
use crate::params::{HbmSettings, OmegaRange, Params, System};
use crate::solver::{CorrectorPass, SinglePoints, Solver};
pub use crate::stability::labels::{labels, Label, LabelKind, LabelPoint};
use crate::stability::network::{network_floquet, NetworkFloquet};
use crate::stability::{self, Stability};
use crate::sweep::grid::{robust_start, Branch, Direction, StartInfo, SweepConfig};
use rayon::prelude::*;
use serde::Serialize;

mod corrector;
mod store;
mod trace;

use corrector::*;
use std::path::Path;
use store::PointStore;
use trace::*;
pub use trace::{trace, trace_batch};

/// Which predictor.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Predictor {
    /// y = y_i + ds·t_i, along the unit tangent at the last point.
    Tangent,
    /// Along the secant through the last two points (the tangent at the first step).
    Secant,
}

impl Predictor {
    /// Parses `tangent` or `secant` (the `--predictor` flag); errs naming the field otherwise.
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
    /// The smallest step: a corrector that fails there ends the curve (`step-too-small`).
    pub ds_min: f64,
    /// The largest step the step control may take.
    pub ds_max: f64,
    /// n*, the Newton iterations per step the step control aims at.
    pub target_iterations: usize,
    /// A corrector that has not converged after this many iterations fails (the step is cut).
    pub max_corrector_iterations: usize,
    /// The curve ends after this many accepted steps.
    pub max_steps: usize,
    /// How each step's first guess is formed.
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
    /// Checks every setting (steps positive and ordered, iteration counts, the turn angle, the
    /// scales); errs naming the flag, the value and what is allowed.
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
    /// Ω, eq. (2i).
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
    /// Hill's multipliers (when requested; `None` for a driveline, see `network_floquet`).
    pub stability: Option<Stability>,
    /// A driveline's Floquet verdict (when requested): the count of unstable multipliers and
    /// the largest |μ| of [`crate::stability::network`].
    #[serde(skip)]
    pub network_floquet: Option<NetworkFloquet>,
    /// True for a point inserted by fold refinement.
    pub refined: bool,
    /// The unit tangent (y-space, not scaled) and the sign of the bordered determinant.
    #[serde(skip)]
    pub tangent: Vec<f64>,
    /// The sign of the determinant of the bordered tangent matrix: a change between two
    /// points marks a branch point.
    #[serde(skip)]
    pub det_sign: f64,
    /// ∂f/∂v at the N samples of the point (the diagonal of eq. 32; nf·N for a driveline),
    /// for Hill's method.
    #[serde(skip)]
    pub slopes: Vec<f64>,
}

impl ContinuationPoint {
    /// What the labeller reads of this point.
    pub fn label_point(&self) -> LabelPoint<'_> {
        LabelPoint {
            omega: self.omega,
            s: self.s,
            det_sign: self.det_sign,
            stability: self.stability.as_ref(),
        }
    }

    /// Whether the point is stable: Hill's multipliers, or a driveline's verdict; `None`
    /// where not computed (or, for a driveline, where the count did not settle).
    pub fn stable(&self) -> Option<bool> {
        match (&self.stability, &self.network_floquet) {
            (Some(s), _) => Some(s.stable),
            (None, Some(f)) => f.stable(),
            (None, None) => None,
        }
    }

    /// [`Branch::Up`] where Ω increases along the curve here, [`Branch::Down`] where it
    /// decreases.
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
    /// The curve left the Ω range; its last point is solved on the range's end.
    LeftRange,
    /// [`ArclengthSettings::max_steps`] steps were taken.
    MaxSteps,
    /// The corrector failed at [`ArclengthSettings::ds_min`].
    StepTooSmall,
    /// No converged start was found at the curve's first Ω.
    StartFailed,
}

/// One traced curve.
#[derive(Debug, Clone, Serialize)]
pub struct Curve {
    /// The problem the curve solves.
    pub params: Params,
    /// Its points in the order traced (through folds), fold points inserted.
    pub points: Vec<ContinuationPoint>,
    /// Folds, period doublings, Neimark–Sacker and branch points along it.
    pub labels: Vec<Label>,
    /// Why it ended.
    pub end: EndReason,
    /// Accepted steps.
    pub steps: usize,
    /// Steps refused (the corrector failed or the tangent turned too far) and retried.
    pub refused_steps: usize,
    /// Corrector iterations in all.
    pub iterations: usize,
}

/// Where one curve starts.
#[derive(Debug, Clone, PartialEq)]
pub struct CurveSpec {
    /// The problem.
    pub params: Params,
    /// Ω at the start.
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
    /// The curves traced (one, or two for `both`; `auto` joins its halves into one).
    pub curves: Vec<Curve>,
    /// How each curve was started.
    pub starts: Vec<StartInfo>,
}

impl ArclengthResult {
    /// The points of all curves.
    pub fn points(&self) -> usize {
        self.curves.iter().map(|c| c.points.len()).sum()
    }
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
    let mut points: Vec<Vec<ContinuationPoint>> = Vec::new();
    let r = sweep_into(solver, cfg, al, None, &mut points)?;
    let curves = r
        .curves
        .into_iter()
        .zip(points.into_iter().chain(std::iter::repeat_with(Vec::new)))
        .map(|(c, points)| Curve {
            params: c.params,
            points,
            labels: c.labels,
            end: c.end,
            steps: c.steps,
            refused_steps: c.refused_steps,
            iterations: c.iterations,
        })
        .collect();
    Ok(ArclengthResult {
        curves,
        starts: r.starts,
    })
}

/// Where the points of a streamed arclength sweep go, curve after curve, each in the order of
/// its rows (the curve's order, fold points inserted, s and multipliers final).
pub trait CurveSink {
    /// Takes the next point of curve `curve` (0, 1, ...).
    fn accept(&mut self, curve: usize, point: ContinuationPoint) -> Result<()>;
}

impl CurveSink for Vec<Vec<ContinuationPoint>> {
    fn accept(&mut self, curve: usize, point: ContinuationPoint) -> Result<()> {
        if self.len() <= curve {
            self.resize_with(curve + 1, Vec::new);
        }
        self[curve].push(point);
        Ok(())
    }
}

/// A curve of a streamed sweep once its points went to the sink: all of [`Curve`] but them.
#[derive(Debug, Clone, Serialize)]
pub struct CurveSummary {
    /// The problem the curve solves.
    pub params: Params,
    /// Folds, period doublings, Neimark–Sacker and branch points along it (`index` the
    /// point's place in the curve).
    pub labels: Vec<Label>,
    /// Why it ended.
    pub end: EndReason,
    /// Accepted steps.
    pub steps: usize,
    /// Steps refused and retried.
    pub refused_steps: usize,
    /// Corrector iterations in all.
    pub iterations: usize,
    /// Its points.
    pub points: usize,
    /// The smallest Ω of its points (+∞ where it has none).
    pub omega_min: f64,
    /// The largest Ω of its points (−∞ where it has none).
    pub omega_max: f64,
}

/// A streamed arclength sweep's curves without their points, and how each was started.
#[derive(Debug, Clone)]
pub struct StreamedArclength {
    /// The curves traced, as [`ArclengthResult::curves`].
    pub curves: Vec<CurveSummary>,
    /// How each curve was started.
    pub starts: Vec<StartInfo>,
}

impl StreamedArclength {
    /// The points of all curves.
    pub fn points(&self) -> usize {
        self.curves.iter().map(|c| c.points).sum()
    }
}

/// [`arclength_sweep`], handing each finished point to `sink` instead of holding the curves:
/// while the curves are traced and finished their points go to scratch files in `scratch`
/// (a run's staging folder; the files are removed as they are read), but for the last few of
/// each curve and a window of points whose multipliers are computed together. The points and
/// labels are [`arclength_sweep`]'s, to the bit.
pub fn arclength_sweep_into(
    solver: &mut Solver,
    cfg: &SweepConfig,
    al: &ArclengthSettings,
    scratch: &Path,
    sink: &mut dyn CurveSink,
) -> Result<StreamedArclength> {
    sweep_into(solver, cfg, al, Some(scratch), sink)
}

fn sweep_into(
    solver: &mut Solver,
    cfg: &SweepConfig,
    al: &ArclengthSettings,
    scratch: Option<&Path>,
    sink: &mut dyn CurveSink,
) -> Result<StreamedArclength> {
    al.validate()?;
    cfg.params.validate()?;
    cfg.settings.validate()?;
    cfg.range.validate("omega")?;
    let p = cfg.params.clone();
    let (lo, hi) = (cfg.range.start, cfg.range.stop);
    let spec = |omega: f64, direction: Branch| CurveSpec {
        params: p.clone(),
        omega,
        direction,
        start: None,
    };
    let info = |omega: f64, branch: Branch, curve: &Finished| StartInfo {
        branch,
        omega,
        in_pure_stick: stick::is_pure_stick(&p, omega),
        method: if curve.end == EndReason::StartFailed {
            "none".into()
        } else {
            "robust start, then arclength".into()
        },
    };
    let run = |solver: &mut Solver, specs: &[CurveSpec]| {
        trace_lanes(solver, &cfg.range, al, specs, scratch)
    };
    // The curves one by one, or the two halves of `auto` from inside the range, joined.
    let (curves, joined, starts) = match cfg.direction {
        Direction::Up => {
            let c = run(solver, &[spec(lo, Branch::Up)])?;
            let s = vec![info(lo, Branch::Up, &c[0])];
            (c, false, s)
        }
        Direction::Down => {
            let c = run(solver, &[spec(hi, Branch::Down)])?;
            let s = vec![info(hi, Branch::Down, &c[0])];
            (c, false, s)
        }
        Direction::Both => {
            let c = run(solver, &[spec(lo, Branch::Up), spec(hi, Branch::Down)])?;
            let s = vec![info(lo, Branch::Up, &c[0]), info(hi, Branch::Down, &c[1])];
            (c, false, s)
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
                    (c, false, s)
                }
                Some(w) if w == lo => {
                    let c = run(solver, &[spec(lo, Branch::Up)])?;
                    let s = vec![info(lo, Branch::Up, &c[0])];
                    (c, false, s)
                }
                Some(w) => {
                    let c = run(solver, &[spec(w, Branch::Down), spec(w, Branch::Up)])?;
                    let s = vec![info(w, Branch::Down, &c[0]), info(w, Branch::Up, &c[1])];
                    (c, true, s)
                }
            }
        }
    };
    let mut summaries = Vec::new();
    if joined {
        let mut c = curves;
        let up = c.pop().expect("two lanes");
        let down = c.pop().expect("two lanes");
        summaries.push(join_into(down, up, &cfg.settings, al, &cfg.range, 0, sink)?);
    } else {
        for (k, c) in curves.into_iter().enumerate() {
            summaries.push(emit(c, k, sink)?);
        }
    }
    Ok(StreamedArclength {
        curves: summaries,
        starts,
    })
}

/// A curve traced and finished, its points in a store, not yet handed over.
struct Finished {
    params: Params,
    store: PointStore,
    labels: Vec<Label>,
    end: EndReason,
    steps: usize,
    refused_steps: usize,
    iterations: usize,
    /// ‖a‖ of the first point, and the largest over the others (−∞ where there are none):
    /// the scaling of two joined halves.
    first_norm: f64,
    rest_norm: f64,
    /// s of the last point (0 where there is none).
    last_s: f64,
}

impl Finished {
    /// The curve with its points held.
    fn into_curve(self) -> Result<Curve> {
        let points = self.store.into_points(false)?.collect::<Result<Vec<_>>>()?;
        Ok(Curve {
            params: self.params,
            points,
            labels: self.labels,
            end: self.end,
            steps: self.steps,
            refused_steps: self.refused_steps,
            iterations: self.iterations,
        })
    }

    /// A held curve as a finished one.
    #[cfg(test)]
    fn of_curve(c: Curve) -> Result<Finished> {
        let norms: Vec<f64> = c.points.iter().map(|p| norm(&p.coeffs)).collect();
        let last_s = c.points.last().map_or(0.0, |p| p.s);
        let mut store = PointStore::held();
        for p in c.points {
            store.push(p)?;
        }
        Ok(Finished {
            params: c.params,
            store,
            labels: c.labels,
            end: c.end,
            steps: c.steps,
            refused_steps: c.refused_steps,
            iterations: c.iterations,
            first_norm: norms.first().copied().unwrap_or(f64::NAN),
            rest_norm: norms
                .iter()
                .skip(1)
                .fold(f64::NEG_INFINITY, |m, &x| m.max(x)),
            last_s,
        })
    }

    /// What is left of the curve once its points went to the sink.
    fn summary(self, labels: Vec<Label>, points: usize, span: (f64, f64)) -> CurveSummary {
        CurveSummary {
            params: self.params,
            labels,
            end: self.end,
            steps: self.steps,
            refused_steps: self.refused_steps,
            iterations: self.iterations,
            points,
            omega_min: span.0,
            omega_max: span.1,
        }
    }
}

/// The smallest and largest Ω seen, as the curve's points pass.
fn widen(span: &mut (f64, f64), omega: f64) {
    span.0 = span.0.min(omega);
    span.1 = span.1.max(omega);
}

/// Hands a curve's points to `sink` as curve `k`, in order.
fn emit(mut c: Finished, k: usize, sink: &mut dyn CurveSink) -> Result<CurveSummary> {
    let store = std::mem::replace(&mut c.store, PointStore::held());
    let points = store.into_points(false)?;
    let n = points.len();
    let mut span = (f64::INFINITY, f64::NEG_INFINITY);
    for p in points {
        let p = p?;
        widen(&mut span, p.omega);
        sink.accept(k, p)?;
    }
    let labels = std::mem::take(&mut c.labels);
    Ok(c.summary(labels, n, span))
}

/// A point of a curve read backwards: Ω's direction along it, the tangent and the orientation
/// flip (s is set by the caller).
fn flip(p: &mut ContinuationPoint) {
    p.d_omega_ds = -p.d_omega_ds;
    p.det_sign = -p.det_sign;
    p.tangent.iter_mut().for_each(|x| *x = -*x);
}

/// A curve's labels once its `n` points (of total arclength `total`) are reversed.
fn reverse_labels(labels: &mut [Label], n: usize, total: f64) {
    for l in labels.iter_mut() {
        // A fold sits at its index; the others just after theirs: keep them between the same pair.
        l.index = match l.kind {
            LabelKind::Fold => n - 1 - l.index,
            _ => n - l.index,
        };
        l.s = total - l.s;
    }
    labels.reverse();
}

/// Joins a curve traced down from a start and one traced up from the same start into one
/// curve ordered by Ω's first direction, from the low end, handed to `sink` as curve `k`:
/// the down half reversed (its start, shared with the up half, left out), then the up half,
/// with s from the scaling of the two together.
fn join_into(
    mut down: Finished,
    mut up: Finished,
    settings: &HbmSettings,
    al: &ArclengthSettings,
    range: &OmegaRange,
    k: usize,
    sink: &mut dyn CurveSink,
) -> Result<CurveSummary> {
    if down.store.is_empty() {
        return emit(up, k, sink);
    }
    let n_down = down.store.len();
    let total = down.last_s;
    let mut span = (f64::INFINITY, f64::NEG_INFINITY);
    if up.store.is_empty() {
        let store = std::mem::replace(&mut down.store, PointStore::held());
        for p in store.into_points(true)? {
            let mut p = p?;
            p.s = total - p.s;
            flip(&mut p);
            widen(&mut span, p.omega);
            sink.accept(k, p)?;
        }
        let mut labels = std::mem::take(&mut down.labels);
        reverse_labels(&mut labels, n_down, total);
        return Ok(down.summary(labels, n_down, span));
    }
    let offset = n_down - 1;
    let n = offset + up.store.len();
    let dim = settings.n_coeffs();
    let beta = al.omega_scale.unwrap_or(range.stop - range.start);
    let alpha = al.amplitude_scale.unwrap_or_else(|| {
        [down.rest_norm, up.first_norm, up.rest_norm]
            .into_iter()
            .fold(
                norm(&Operators::new(&up.params, range.start, settings).q),
                f64::max,
            )
    });
    let w2 = weights(dim, alpha, beta);
    let mut labels = std::mem::take(&mut down.labels);
    reverse_labels(&mut labels, n_down, total);
    labels.extend(std::mem::take(&mut up.labels).into_iter().map(|mut l| {
        l.index += offset;
        l
    }));
    // Each label takes the s of its point on the joined curve.
    let mut s_at: std::collections::BTreeMap<usize, f64> = labels
        .iter()
        .map(|l| (l.index.min(n - 1), f64::NAN))
        .collect();
    let down_points = std::mem::replace(&mut down.store, PointStore::held())
        .into_points(true)?
        .take(offset)
        .map(|p| {
            p.map(|mut p| {
                flip(&mut p);
                p
            })
        });
    let up_points = std::mem::replace(&mut up.store, PointStore::held()).into_points(false)?;
    let mut s = 0.0;
    let mut last_y: Option<Vec<f64>> = None;
    for (i, p) in down_points.chain(up_points).enumerate() {
        let mut p = p?;
        let y = y_of(&p);
        if let Some(a) = &last_y {
            s += a
                .iter()
                .zip(&y)
                .zip(&w2)
                .map(|((x, y), w)| (x - y) * (x - y) * w)
                .sum::<f64>()
                .sqrt();
        }
        p.s = s;
        last_y = Some(y);
        if let Some(x) = s_at.get_mut(&i) {
            *x = s;
        }
        widen(&mut span, p.omega);
        sink.accept(k, p)?;
    }
    for l in labels.iter_mut() {
        l.s = s_at[&l.index.min(n - 1)];
    }
    labels.sort_by(|x, y| x.s.total_cmp(&y.s));
    let summary = CurveSummary {
        params: up.params,
        labels,
        end: up.end,
        steps: down.steps + up.steps,
        refused_steps: down.refused_steps + up.refused_steps,
        iterations: down.iterations + up.iterations,
        points: n,
        omega_min: span.0,
        omega_max: span.1,
    };
    Ok(summary)
}

/// Joins two held halves ([`join_into`]) into one held curve.
#[cfg(test)]
fn join(
    down: Curve,
    up: Curve,
    settings: &HbmSettings,
    al: &ArclengthSettings,
    range: &OmegaRange,
) -> Curve {
    let mut points: Vec<Vec<ContinuationPoint>> = Vec::new();
    let c = join_into(
        Finished::of_curve(down).unwrap(),
        Finished::of_curve(up).unwrap(),
        settings,
        al,
        range,
        0,
        &mut points,
    )
    .unwrap();
    Curve {
        params: c.params,
        points: points.pop().unwrap_or_default(),
        labels: c.labels,
        end: c.end,
        steps: c.steps,
        refused_steps: c.refused_steps,
        iterations: c.iterations,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::eval::cpu::CpuEvaluator;
    use crate::params::{FrictionKind, System};

    /// R and the slopes at the N samples of the point (`params`, Ω) with the operators `ops`,
    /// by the CPU evaluator.
    fn residue_with(
        ev: &mut CpuEvaluator,
        settings: &HbmSettings,
        params: &Params,
        omega: f64,
        ops: &Operators,
        a: &[f64],
    ) -> (Vec<f64>, Vec<f64>) {
        let pts = [Point {
            omega,
            params: params.clone(),
        }];
        let mut eval = Evaluation::default();
        ev.evaluate(
            &Batch {
                settings,
                points: &pts,
                ops: std::slice::from_ref(ops),
                coeffs: a,
            },
            &mut eval,
        )
        .unwrap();
        let dim = settings.n_coeffs();
        (
            eval.residues[..dim].to_vec(),
            eval.slopes[..settings.samples].to_vec(),
        )
    }

    /// ∂R/∂Ω from the operators' analytic derivatives (and c recovered from R) against central
    /// differences of R evaluated by the CPU evaluator, for every system.
    #[test]
    fn r_omega_matches_finite_differences() {
        let settings = HbmSettings::new(5, 64).unwrap();
        let dim = settings.n_coeffs();
        let mut bordered = BorderedSystem::new(settings);
        let mut ev = CpuEvaluator::new(64, 5);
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
                let ops = Operators::new(&params, omega, &settings);
                residue_with(&mut ev, &settings, &params, omega, &ops, &a)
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

    /// The exact law's ∂R/∂Ω (`hbm::dlft::r_omega`, at the fixed ε of the point) against
    /// central differences of the residue with ε pinned to that value. The projection is
    /// piecewise linear in λ; at these coefficients no sample lies within the differences'
    /// reach (~1e-6) of |λ| = 1, so the residue is smooth in Ω there.
    #[test]
    fn r_omega_of_the_exact_law_matches_finite_differences() {
        let settings = HbmSettings::new(5, 64).unwrap();
        let dim = settings.n_coeffs();
        let mut bordered = BorderedSystem::new(settings);
        let mut ev = CpuEvaluator::new(64, 5);
        for system in [System::Torsional, System::Simplified, System::DenHartog] {
            for friction in [FrictionKind::Coulomb, FrictionKind::CoulombDecaying] {
                let params = Params {
                    system,
                    friction,
                    mu_k: 0.8,
                    ..Params::default()
                };
                let a: Vec<f64> = (0..dim)
                    .map(|i| 0.3 * ((i as f64) * 1.3).sin() + 0.1)
                    .collect();
                let w = 0.81;
                let eps = crate::hbm::dlft::penalties(&Operators::new(&params, w, &settings));
                let mut residue_at = |omega: f64| {
                    let mut ops = Operators::new(&params, omega, &settings);
                    crate::hbm::dlft::fill_arguments_pinned(&mut ops, &eps);
                    residue_with(&mut ev, &settings, &params, omega, &ops, &a)
                };
                let (r, g) = residue_at(w);
                let stuck = g.iter().filter(|&&x| x == 1.0).count();
                assert!(
                    stuck > 0 && stuck < 64,
                    "{system:?}: stick and slip samples"
                );
                let h = 1e-6;
                let (rp, _) = residue_at(w + h);
                let (rm, _) = residue_at(w - h);
                let ops = Operators::new(&params, w, &settings);
                let mut ro = vec![0.0; dim];
                bordered.r_omega(&params, &ops, &a, w, &r, &g, &mut ro);
                for i in 0..dim {
                    let fd = (rp[i] - rm[i]) / (2.0 * h);
                    // r_omega takes X' and q' by differences itself (h = 1e-6·Ω): both
                    // carry O(h²) truncation and O(1e-16/h) round-off, ~1e-9 here.
                    assert!(
                        (fd - ro[i]).abs() <= 1e-6 * (1.0 + fd.abs()),
                        "{system:?} {friction:?} row {i}: fd {fd} vs r_omega {}",
                        ro[i]
                    );
                }
            }
        }
    }

    /// A driveline of a TOML network text, with its settings (nf interfaces).
    fn driveline(text: &str, harmonics: usize, samples: usize) -> (Params, HbmSettings) {
        let spec: crate::params::network::NetworkSpec = toml::from_str(text).unwrap();
        let net = crate::params::network::Network::new(spec).unwrap();
        let mut settings = HbmSettings::new(harmonics, samples).unwrap();
        settings.interfaces = net.n_interfaces();
        let params = Params {
            system: System::Driveline,
            network: Some(crate::params::network::NetworkRef(std::sync::Arc::new(net))),
            ..Params::default()
        };
        (params, settings)
    }

    /// The paper's system as a network (nf = 1) and two clutches with a vehicle on road load
    /// (nf = 2, a mean slip, a clutch in parallel with a spring, two engine orders).
    const PAPER_NETWORK: &str = r#"
        inertia = [{ name = "i1", inertia = 10.0 }, { name = "i2", inertia = 1.0 }]
        spring = [{ name = "shaft", between = ["i2", "ground"], stiffness = 1.0, damping = 0.04 }]
        clutch = [{ name = "clutch", between = ["i1", "i2"], capacity = 1.0, sigma = 5.0 }]
        torque = [{ name = "engine", at = "i1", mean = 0.5, orders = [{ order = 1, amplitude = 1.5 }] }]
    "#;
    /// Den Hartog's damper: every inertia is a clutch's end, nothing is condensed (Φ empty).
    const DEN_HARTOG_NETWORK: &str = r#"
        inertia = [{ name = "m", inertia = 1.0 }]
        spring = [{ name = "k", between = ["m", "ground"], stiffness = 1.0, damping = 0.1 }]
        clutch = [{ name = "c", between = ["m", "ground"], capacity = 1.0, sigma = 5.0 }]
        torque = [{ name = "p", at = "m", orders = [{ order = 1, amplitude = 1.25 }] }]
    "#;
    const TWO_CLUTCHES: &str = r#"
        inertia = [{ name = "engine", inertia = 4.0 }, { name = "hub", inertia = 0.6 },
                   { name = "gearbox", inertia = 1.0 }, { name = "vehicle", inertia = 20.0 }]
        spring = [{ name = "damper", between = ["hub", "gearbox"], stiffness = 1.5, damping = 0.03 },
                  { name = "washer", between = ["hub", "gearbox"], stiffness = 0.5 },
                  { name = "shaft", between = ["gearbox", "vehicle"], stiffness = 3.0, damping = 0.05 },
                  { name = "road", between = ["vehicle", "ground"], damping = 0.8 }]
        clutch = [{ name = "tcc", between = ["engine", "hub"], capacity = 1.0, sigma = 3.0 },
                  { name = "hysteresis", between = ["hub", "gearbox"], capacity = 0.15, sigma = 3.0,
                    friction = "decaying", mu_k = 0.8, alpha = 1.0 }]
        torque = [{ name = "engine_torque", at = "engine", mean = 0.5, orders = [
                    { order = 1, amplitude = 1.2 }, { order = 2, amplitude = 0.3, phase = 0.7 },
                    { order = 3, amplitude = 0.1, phase = -0.4 }] }]
    "#;

    /// ∂R/∂Ω of a network (the Ω-derivative of its condensation, A'·a − Q') against central
    /// differences of the whole residue R(a, Ω) at fixed a, evaluated by the CPU evaluator
    /// (which condenses the network afresh at each Ω), for nf = 1 (with and without inertias
    /// to condense) and nf = 2.
    #[test]
    fn r_omega_of_a_network_matches_finite_differences() {
        for (name, text) in [
            ("paper network", PAPER_NETWORK),
            ("den hartog network", DEN_HARTOG_NETWORK),
            ("two clutches", TWO_CLUTCHES),
        ] {
            let (params, settings) = driveline(text, 5, 64);
            let dim = settings.n_coeffs();
            let mut bordered = BorderedSystem::new(settings);
            let mut ev = CpuEvaluator::new(64, 5);
            let mut eval = Evaluation::default();
            let a: Vec<f64> = (0..dim)
                .map(|i| 0.3 * ((i as f64) * 1.3).sin() + 0.1)
                .collect();
            let mut residue_at = |omega: f64| {
                let pts = [Point {
                    omega,
                    params: params.clone(),
                }];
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
                (
                    eval.residues[..dim].to_vec(),
                    eval.slopes[..settings.slopes_len()].to_vec(),
                )
            };
            // Between resonances and on one (the stuck networks' first modes lie near 0.3-0.9).
            for w in [0.23, 0.81, 1.37] {
                let (r, g) = residue_at(w);
                let h = 1e-6;
                let (rp, _) = residue_at(w + h);
                let (rm, _) = residue_at(w - h);
                let ops = Operators::new(&params, w, &settings);
                let mut ro = vec![0.0; dim];
                bordered.r_omega(&params, &ops, &a, w, &r, &g, &mut ro);
                let scale = ro.iter().fold(1.0f64, |m, x| m.max(x.abs()));
                for i in 0..dim {
                    let fd = (rp[i] - rm[i]) / (2.0 * h);
                    // Central differences: O(h²·R''') ≈ 1e-12·scale plus round-off
                    // ε·|R|/h ≈ 1e-10; a wrong term (A' without −Ẑ/w, Q' left out, n missing)
                    // is O(scale).
                    assert!(
                        (fd - ro[i]).abs() <= 1e-6 * scale,
                        "{name} Ω = {w} row {i}: fd {fd} vs analytic {}",
                        ro[i]
                    );
                }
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
            params: params.clone(),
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

    /// A driveline's labels from its counts of unstable exponents: +2 is a complex pair
    /// (Neimark–Sacker), an odd change a period doubling, but not next to a fold (a real
    /// multiplier through +1 there) nor where the bordered determinant marks a branch point.
    #[test]
    fn a_drivelines_counts_label_its_bifurcations() {
        let point = |i: usize, unstable: Option<usize>, det_sign: f64| ContinuationPoint {
            omega: 0.1 * i as f64,
            s: i as f64,
            coeffs: Vec::new(),
            iterations: 1,
            residual: 0.0,
            converged: true,
            d_omega_ds: 1.0,
            stability: None,
            network_floquet: Some(NetworkFloquet {
                unstable,
                max_multiplier: f64::NAN,
                method: crate::stability::network::VerdictMethod::Monodromy,
            }),
            refined: false,
            tangent: Vec::new(),
            det_sign,
            slopes: Vec::new(),
        };
        // Counts 0 0 2 2 1 1 0 0 1 1 (none) 0 0 1, a fold at point 7 and the determinant's
        // sign changing between points 12 and 13.
        let counts = [
            Some(0),
            Some(0),
            Some(2),
            Some(2),
            Some(1),
            Some(1),
            Some(0),
            Some(0),
            Some(1),
            Some(1),
            None,
            Some(0),
            Some(0),
            Some(1),
        ];
        let points: Vec<ContinuationPoint> = counts
            .iter()
            .enumerate()
            .map(|(i, &c)| point(i, c, if i < 13 { 1.0 } else { -1.0 }))
            .collect();
        let folds = [7];
        let label_points: Vec<LabelPoint> =
            points.iter().map(ContinuationPoint::label_point).collect();
        let mut found = labels(&label_points, &folds);
        add_count_labels(&points, &folds, &mut found);
        let got: Vec<(LabelKind, usize)> = found.iter().map(|l| (l.kind, l.index)).collect();
        assert_eq!(
            got,
            [
                (LabelKind::NeimarkSacker, 2),
                (LabelKind::PeriodDoubling, 4),
                (LabelKind::PeriodDoubling, 6),
                (LabelKind::Fold, 7),
                (LabelKind::BranchPoint, 13),
            ]
        );
        // Midway between the two points, no multiplier located.
        assert_eq!(found[0].omega, 0.5 * (0.1 + 0.2));
        assert!(found[0].multiplier.is_none());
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
