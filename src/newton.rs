//! Batched Newton–Raphson, eq. (29)-(30), with backtracking on ‖R‖.
//!
//! Every point of a batch iterates independently, but all trial points of one round go to the
//! evaluator as one batch (that is what a GPU needs). The host then, per point: decides
//! whether to accept the trial (‖R‖ decreased), tests eq. (30), builds the friction Jacobian
//! from the slopes (the fast form of [`crate::hbm::jacobian`]), assembles J = A + M·G·P and
//! solves J·Δa = R by LU. Converged and failed points leave the batch.

use crate::error::{Result, StopReason};
use crate::eval::{Batch, Evaluation, Evaluator, Point};
use crate::hbm::aft::{Aft, AftScratch};
use crate::hbm::jacobian::{
    jacobian_direct, jacobian_fast_strided, jacobian_interfaces, jacobian_scratch_len,
};
use crate::linalg::{
    lu_factor_strided, lu_factor_strided_sparse, lu_solve_strided, norm, padded_stride,
};
use crate::model::Operators;
use crate::params::HbmSettings;
use rayon::prelude::*;
use serde::Serialize;

/// The outcome of one Newton solve.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Solution {
    /// The coefficients a (the last accepted iterate when not converged).
    pub coeffs: Vec<f64>,
    /// Newton steps taken (Jacobian solves whose step was accepted).
    pub iterations: usize,
    /// ‖R‖ at `coeffs`.
    pub residual: f64,
    /// ‖Δa‖ of the last accepted step.
    pub step: f64,
    /// Why the iteration stopped: converged (eq. 30) or which failure.
    pub reason: StopReason,
    /// ‖R‖ that a single-precision (device) evaluator reported before the f64 polish; `None`
    /// where the solve ran in f64 throughout.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub device_residual: Option<f64>,
}

impl Solution {
    /// True where both criteria of eq. (30) held when the iteration stopped.
    pub fn converged(&self) -> bool {
        self.reason == StopReason::Converged
    }
}

/// The smallest backtracking fraction before a line search is declared failed.
const LAMBDA_MIN: f64 = 1.0 / 1024.0;
/// Below this many points the host work runs on the calling thread.
const PARALLEL_THRESHOLD: usize = 8;
/// Batches up to this size keep one LU factorisation per point, so that it can be reused
/// (5 KB per point at nh = 12; larger batches, as on a GPU, refactor every step).
pub const REUSE_MAX_BATCH: usize = 4096;
/// A factorisation is reused for the next step when the last full step (fresh or reused)
/// cut ‖R‖ by at least a factor θ: J has then moved by O(‖Δa‖) and the chord step
/// J_old⁻¹·R keeps contracting, by about the same factor. A chord step costs an evaluation
/// and a triangular solve, a fresh one also the assembly and the O(dim³) LU, so the θ that
/// pays grows with dim; see [`reuse_contraction`].
pub const REUSE_CONTRACTION_SMALL: f64 = 1e-2;
/// θ for systems of at least [`REUSE_LARGE_DIM`] unknowns (see [`reuse_contraction`]).
pub const REUSE_CONTRACTION_LARGE: f64 = 0.2;
/// From this many unknowns on, [`REUSE_CONTRACTION_LARGE`] applies.
pub const REUSE_LARGE_DIM: usize = 40;

/// The default θ of [`Newton::reuse_contraction`] for a system of `dim` unknowns: 1e-2 (the
/// quadratic regime only) below 40, 0.2 from 40 on. Measured with `bench` on one thread,
/// 2026-12-23: on workload (i) (two clutches, dim = 50) 0.2 takes 6.85 steps with 1.96 LU per
/// point against 5.07 with 2.81 at 1e-2, 10 % fewer instructions (callgrind); 0.1 and 0.3
/// gave 9 % and 10.5 % fewer, 0.5 fewer LU but more instructions than 0.2 (9.5 steps). On the
/// paper's case (dim = 25) 0.2 kept the instruction count (3.20 → 4.00 steps, 1.43 → 1.14 LU)
/// but took 4-5 % more time: its LU is cheap next to an evaluation. Eq. (30) decides
/// convergence either way, so the solutions agree to its tolerance.
pub fn reuse_contraction(dim: usize) -> f64 {
    if dim >= REUSE_LARGE_DIM {
        REUSE_CONTRACTION_LARGE
    } else {
        REUSE_CONTRACTION_SMALL
    }
}

/// How the Jacobian of a Newton step is formed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum JacobianForm {
    /// The fast form from the harmonics of ∂f/∂v (one FFT + O(nh²)), the default.
    #[default]
    Fast,
    /// Eq. (27) as written (O(N·nh²) dense products): the reference, and benchmark (e).
    Direct,
}

/// Counters of a [`Newton`], summed over all its solves (for benchmarks and reports).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct NewtonStats {
    /// Points solved.
    pub points: usize,
    /// Residue evaluations (trial points sent to the evaluator).
    pub evaluations: usize,
    /// Jacobians formed and factorised.
    pub factorizations: usize,
    /// Steps that reused the previous factorisation of their point.
    pub reused: usize,
}

impl NewtonStats {
    /// Adds the counters of `other` (e.g. of the Newtons of parallel segments).
    pub fn add(&mut self, other: &NewtonStats) {
        self.points += other.points;
        self.evaluations += other.evaluations;
        self.factorizations += other.factorizations;
        self.reused += other.reused;
    }

    /// The counters added since `earlier`, a copy of these taken before.
    pub fn since(&self, earlier: &NewtonStats) -> NewtonStats {
        NewtonStats {
            points: self.points - earlier.points,
            evaluations: self.evaluations - earlier.evaluations,
            factorizations: self.factorizations - earlier.factorizations,
            reused: self.reused - earlier.reused,
        }
    }
}

/// Host-side buffers for the assembly and solve of one point.
pub struct AssemblyScratch {
    gh: Vec<f64>,
    /// The slopes' coefficients of every interface (networks).
    gh_all: Vec<f64>,
    gtab: Vec<f64>,
    /// A padded LU buffer for points that keep no factors of their own.
    jac: Vec<f64>,
    piv: Vec<usize>,
    /// The unpadded Jacobian returned by [`AssemblyScratch::jacobian`].
    dense: Vec<f64>,
    aft: AftScratch,
}

impl AssemblyScratch {
    /// Buffers for nh harmonics and the N samples of `aft`.
    pub fn new(aft: &Aft, nh: usize) -> Self {
        let dim = 2 * nh + 1;
        AssemblyScratch {
            gh: vec![0.0; 4 * nh + 1],
            gh_all: Vec::new(),
            gtab: vec![0.0; jacobian_scratch_len(nh)],
            jac: vec![0.0; dim * padded_stride(dim)],
            piv: vec![0; dim],
            dense: Vec::new(),
            aft: aft.scratch(),
        }
    }

    /// J = A + M·G·P from the slopes ∂f/∂v at the samples. Returns the Jacobian (row-major,
    /// (nf·(2nh+1))², unpadded).
    pub fn jacobian(&mut self, aft: &Aft, ops: &Operators, slopes: &[f64]) -> &[f64] {
        let dim = ops.interfaces * (2 * ops.harmonics + 1);
        let mut dense = std::mem::take(&mut self.dense);
        dense.resize(dim * dim, 0.0);
        self.fill_jacobian(aft, ops, slopes, &mut dense, dim);
        self.dense = dense;
        &self.dense
    }

    /// The fast Jacobian into `lu` with rows of stride `ld`, for one interface or several.
    fn fill_jacobian(
        &mut self,
        aft: &Aft,
        ops: &Operators,
        slopes: &[f64],
        lu: &mut [f64],
        ld: usize,
    ) {
        let nh = ops.harmonics;
        let (n, gl) = (aft.samples, 4 * nh + 1);
        if ops.interfaces == 1 {
            aft.analyze(slopes, &mut self.gh, &mut self.aft);
            jacobian_fast_strided(ops, &self.gh, &mut self.gtab, lu, ld);
        } else {
            self.gh_all.resize(ops.interfaces * gl, 0.0);
            for k in 0..ops.interfaces {
                aft.analyze(
                    &slopes[k * n..(k + 1) * n],
                    &mut self.gh_all[k * gl..(k + 1) * gl],
                    &mut self.aft,
                );
            }
            jacobian_interfaces(ops, &self.gh_all, &mut self.gtab, lu, ld);
        }
        // A bridged exact clutch's mean row (`model::dlft::bridge_means`): the Jacobian's
        // entry there is the slipping fraction, 0 in pure stick; this keeps it invertible.
        let per = 2 * nh + 1;
        for &j in &ops.bridged {
            let k = j * per;
            lu[k * ld + k] += crate::model::dlft::BRIDGED_PIVOT / n as f64;
        }
    }

    /// Solves J·x = r for the Jacobian built from `slopes`. False when J is singular.
    pub fn newton_step(
        &mut self,
        aft: &Aft,
        ops: &Operators,
        slopes: &[f64],
        r: &[f64],
        x: &mut [f64],
    ) -> bool {
        let mut jac = std::mem::take(&mut self.jac);
        let mut piv = std::mem::take(&mut self.piv);
        size_lu(&mut jac, &mut piv, r.len());
        let ok = self.factor_into(aft, ops, slopes, JacobianForm::Fast, &mut jac, &mut piv)
            && solve_finite(&jac, &piv, r, x);
        self.jac = jac;
        self.piv = piv;
        ok
    }

    /// Forms J in `lu` and factors it there. False when J is singular.
    fn factor_into(
        &mut self,
        aft: &Aft,
        ops: &Operators,
        slopes: &[f64],
        form: JacobianForm,
        lu: &mut [f64],
        piv: &mut [usize],
    ) -> bool {
        let dim = ops.interfaces * (2 * ops.harmonics + 1);
        let ld = padded_stride(dim);
        if lu.len() < dim * ld {
            return false;
        }
        match form {
            JacobianForm::Fast => self.fill_jacobian(aft, ops, slopes, lu, ld),
            JacobianForm::Direct if ops.interfaces != 1 => {
                self.fill_jacobian(aft, ops, slopes, lu, ld)
            }
            JacobianForm::Direct => {
                let j = jacobian_direct(ops, slopes);
                for (row, src) in lu.chunks_mut(ld).zip(j.chunks(dim)) {
                    row[..dim].copy_from_slice(src);
                }
            }
        }
        if ops.interfaces > 1 {
            // Interfaces couple sparsely (`lu_factor_strided_sparse`).
            lu_factor_strided_sparse(lu, dim, ld, piv)
        } else {
            lu_factor_strided(lu, dim, ld, piv)
        }
    }
}

/// Grows an LU buffer and its pivots to a system of `dim` unknowns (a network's nf·(2nh+1)).
fn size_lu(jac: &mut Vec<f64>, piv: &mut Vec<usize>, dim: usize) {
    let len = dim * padded_stride(dim);
    if jac.len() < len {
        jac.resize(len, 0.0);
    }
    if piv.len() < dim {
        piv.resize(dim, 0);
    }
}

/// x = LU⁻¹·r (factors with rows of stride `padded_stride`); false where x is not finite.
fn solve_finite(lu: &[f64], piv: &[usize], r: &[f64], x: &mut [f64]) -> bool {
    let dim = r.len();
    lu_solve_strided(lu, dim, padded_stride(dim), piv, r, x);
    x.iter().all(|v| v.is_finite())
}

struct Slot {
    original: usize,
    cur: Vec<f64>,
    r_norm: f64,
    dir: Vec<f64>,
    lambda: f64,
    iterations: usize,
    evaluations: usize,
    last_step: f64,
    initial: bool,
    finished: Option<StopReason>,
    /// This point's own LU factors (empty when the batch is too large to keep them).
    lu: Vec<f64>,
    piv: Vec<usize>,
    /// `lu` holds the factors of J at an earlier iterate of this solve.
    has_factor: bool,
    /// ‖R‖ at the iterate the current step started from.
    r_step_start: f64,
    factorizations: usize,
    reused: usize,
}

impl Slot {
    fn empty() -> Slot {
        Slot {
            original: 0,
            cur: Vec::new(),
            r_norm: f64::INFINITY,
            dir: Vec::new(),
            lambda: 1.0,
            iterations: 0,
            evaluations: 0,
            last_step: 0.0,
            initial: true,
            finished: None,
            lu: Vec::new(),
            piv: Vec::new(),
            has_factor: false,
            r_step_start: f64::INFINITY,
            factorizations: 0,
            reused: 0,
        }
    }

    /// Resets for a new solve from `guess`, keeping the buffers.
    fn reset(&mut self, original: usize, guess: &[f64], keep_factors: bool) {
        let dim = guess.len();
        self.original = original;
        self.cur.clear();
        self.cur.extend_from_slice(guess);
        self.r_norm = f64::INFINITY;
        self.dir.clear();
        self.dir.resize(dim, 0.0);
        self.lambda = 1.0;
        self.iterations = 0;
        self.evaluations = 0;
        self.last_step = 0.0;
        self.initial = true;
        self.finished = None;
        if keep_factors {
            self.lu.resize(dim * padded_stride(dim), 0.0);
            self.piv.resize(dim, 0);
        } else {
            self.lu = Vec::new();
            self.piv = Vec::new();
        }
        self.has_factor = false;
        self.r_step_start = f64::INFINITY;
        self.factorizations = 0;
        self.reused = 0;
    }
}

/// What the host needs to process one point, shared by all points of a round.
#[derive(Clone, Copy)]
struct Rules {
    tol: f64,
    max_it: usize,
    form: JacobianForm,
    reuse: bool,
    reuse_contraction: f64,
}

/// What the host does with one point after an evaluation: accept or backtrack, test eq. (30),
/// then take the next step (fresh Jacobian, or the point's previous factorisation).
fn process(
    slot: &mut Slot,
    op: &Operators,
    trial: &mut [f64],
    r: &[f64],
    g: &[f64],
    ws: &mut AssemblyScratch,
    aft: &Aft,
    rules: Rules,
) {
    let tol = rules.tol;
    slot.evaluations += 1;
    let rn = norm(r);
    let finite = rn.is_finite();
    let accept = if slot.initial {
        true
    } else {
        finite && (rn <= (1.0 - 1e-4 * slot.lambda) * slot.r_norm || rn <= tol)
    };
    if !accept {
        // Damp: halve the step from the accepted iterate. The factorisation that gave this
        // direction is not trusted for the next step.
        slot.has_factor = false;
        slot.lambda *= 0.5;
        if slot.lambda < LAMBDA_MIN {
            slot.finished = Some(if finite {
                StopReason::LineSearchFailed
            } else {
                StopReason::NonFinite
            });
            return;
        }
        for ((t, c), d) in trial.iter_mut().zip(&slot.cur).zip(&slot.dir) {
            *t = c - slot.lambda * d;
        }
        return;
    }
    if !finite {
        slot.finished = Some(StopReason::NonFinite);
        return;
    }
    let full_step = !slot.initial && slot.lambda == 1.0;
    if !slot.initial {
        slot.last_step = slot.lambda * norm(&slot.dir);
        slot.iterations += 1;
    }
    slot.cur.copy_from_slice(trial);
    slot.r_norm = rn;
    let was_initial = slot.initial;
    slot.initial = false;
    // Eq. (30): the step and the residue, both.
    if !was_initial && slot.last_step <= tol * (1.0 + norm(&slot.cur)) && rn <= tol {
        slot.finished = Some(StopReason::Converged);
        return;
    }
    if slot.iterations >= rules.max_it {
        slot.finished = Some(StopReason::MaxIterations);
        return;
    }
    // Not across a bridged clutch's mean row (`model::dlft::bridge_means`): its entry jumps
    // between 0.01/N and (k + 0.01)/N as a grazing sample enters or leaves stick, so an old
    // factorisation can step 100x too far there.
    let reuse = rules.reuse
        && op.bridged.is_empty()
        && slot.has_factor
        && full_step
        && rn <= rules.reuse_contraction * slot.r_step_start;
    slot.r_step_start = rn;
    let ok = if reuse {
        slot.reused += 1;
        solve_finite(&slot.lu, &slot.piv, r, &mut slot.dir)
    } else {
        slot.factorizations += 1;
        if slot.lu.is_empty() {
            let mut jac = std::mem::take(&mut ws.jac);
            let mut piv = std::mem::take(&mut ws.piv);
            size_lu(&mut jac, &mut piv, r.len());
            let ok = ws.factor_into(aft, op, g, rules.form, &mut jac, &mut piv)
                && solve_finite(&jac, &piv, r, &mut slot.dir);
            ws.jac = jac;
            ws.piv = piv;
            ok
        } else {
            let ok = ws.factor_into(aft, op, g, rules.form, &mut slot.lu, &mut slot.piv)
                && solve_finite(&slot.lu, &slot.piv, r, &mut slot.dir);
            slot.has_factor = ok;
            ok
        }
    };
    if !ok {
        slot.finished = Some(StopReason::SingularJacobian);
        return;
    }
    slot.lambda = 1.0;
    for ((t, c), d) in trial.iter_mut().zip(&slot.cur).zip(&slot.dir) {
        *t = c - d;
    }
}

/// Batched Newton with reusable buffers: after the first solve of a given size, solving
/// allocates only the returned [`Solution`]s.
pub struct Newton {
    /// nh, N, the tolerance ε of eq. (30) and the iteration limit.
    pub settings: HbmSettings,
    /// How Jacobians are formed ([`JacobianForm::Fast`] unless set).
    pub jacobian: JacobianForm,
    /// Reuse a point's factorisation for the next step while the steps contract ‖R‖ fast
    /// enough (see [`Newton::reuse_contraction`]); true unless set. The convergence test
    /// (eq. 30) is the same either way.
    pub reuse_factorization: bool,
    /// The contraction θ of ‖R‖ over a step below which the next step reuses the
    /// factorisation: by the system's size ([`reuse_contraction`]) unless set; the f64 polish
    /// of device solutions, with only [`crate::solver::POLISH_MAX_STEPS`] steps, sets 1e-2 so
    /// that it reuses only in the quadratic regime.
    pub reuse_contraction: Option<f64>,
    /// Process the points of a round (assembly, LU, solve) on the rayon pool where the batch
    /// is large enough; true unless set. Set it false where the caller already runs one
    /// `Newton` per thread, so that no round pays a pool hand-off.
    pub parallel: bool,
    aft: Aft,
    scratch: AssemblyScratch,
    eval: Evaluation,
    stats: NewtonStats,
    ops: Vec<Operators>,
    spare_ops: Vec<Operators>,
    pts: Vec<Point>,
    trial: Vec<f64>,
    slots: Vec<Slot>,
    spare_slots: Vec<Slot>,
}

impl Newton {
    /// A Newton for `settings` with the fast Jacobian, factorisation reuse and the rayon pool.
    pub fn new(settings: HbmSettings) -> Newton {
        let aft = Aft::new(settings.samples);
        let scratch = AssemblyScratch::new(&aft, settings.harmonics);
        Newton {
            settings,
            jacobian: JacobianForm::Fast,
            reuse_factorization: true,
            reuse_contraction: None,
            parallel: true,
            aft,
            scratch,
            eval: Evaluation::default(),
            stats: NewtonStats::default(),
            ops: Vec::new(),
            spare_ops: Vec::new(),
            pts: Vec::new(),
            trial: Vec::new(),
            slots: Vec::new(),
            spare_slots: Vec::new(),
        }
    }

    /// The counters summed over every solve so far.
    pub fn stats(&self) -> NewtonStats {
        self.stats
    }

    /// Solves R(a) = 0 at every point from its guess (`guesses`: one row of 2nh+1 per point):
    /// one [`Solution`] per point, in order, with its [`StopReason`] where it did not converge.
    /// Errs only when `guesses` has the wrong length or the evaluator fails.
    pub fn solve(
        &mut self,
        evaluator: &mut dyn Evaluator,
        points: &[Point],
        guesses: &[f64],
    ) -> Result<Vec<Solution>> {
        let settings = self.settings;
        self.ops.clear();
        for p in points {
            match self.spare_ops.pop() {
                Some(mut op) => {
                    op.set(&p.params, p.omega, &settings);
                    self.ops.push(op);
                }
                None => self.ops.push(Operators::new(&p.params, p.omega, &settings)),
            }
        }
        self.run(evaluator, points, guesses)
    }

    /// One point from one guess: [`Newton::solve`] for a batch of one.
    pub fn solve_one(
        &mut self,
        evaluator: &mut dyn Evaluator,
        point: Point,
        guess: &[f64],
    ) -> Result<Solution> {
        Ok(self
            .solve(evaluator, std::slice::from_ref(&point), guess)?
            .pop()
            .expect("one point gives one solution"))
    }

    /// As [`Newton::solve`], with operators built by the caller.
    pub fn solve_with_ops(
        &mut self,
        evaluator: &mut dyn Evaluator,
        points: &[Point],
        ops: Vec<Operators>,
        guesses: &[f64],
    ) -> Result<Vec<Solution>> {
        if ops.len() != points.len() {
            return Err(crate::error::Error::WrongLength {
                what: "operators",
                expected: points.len(),
                found: ops.len(),
            });
        }
        self.spare_ops.append(&mut self.ops);
        self.ops = ops;
        self.run(evaluator, points, guesses)
    }

    /// The solve proper, on `self.ops` (one per point, already built).
    fn run(
        &mut self,
        evaluator: &mut dyn Evaluator,
        points: &[Point],
        guesses: &[f64],
    ) -> Result<Vec<Solution>> {
        let settings = self.settings;
        let dim = settings.n_coeffs();
        let n_samples = settings.slopes_len();
        if guesses.len() != points.len() * dim {
            self.spare_ops.append(&mut self.ops);
            return Err(crate::error::Error::WrongLength {
                what: "initial guesses",
                expected: points.len() * dim,
                found: guesses.len(),
            });
        }
        if dim == 0 {
            // A network with no clutch is linear: nothing to solve, its response is the
            // recovery alone (`Network::response`).
            self.spare_ops.append(&mut self.ops);
            self.stats.points += points.len();
            return Ok(points
                .iter()
                .map(|_| Solution {
                    coeffs: Vec::new(),
                    iterations: 0,
                    residual: 0.0,
                    step: 0.0,
                    reason: StopReason::Converged,
                    device_residual: None,
                })
                .collect());
        }
        let rules = Rules {
            tol: settings.tol,
            max_it: settings.max_iterations,
            form: self.jacobian,
            reuse: self.reuse_factorization,
            reuse_contraction: self
                .reuse_contraction
                .unwrap_or_else(|| reuse_contraction(dim)),
        };
        let keep_factors = self.reuse_factorization && points.len() <= REUSE_MAX_BATCH;
        self.pts.clear();
        self.pts.extend_from_slice(points);
        self.trial.clear();
        self.trial.extend_from_slice(guesses);
        self.spare_slots.append(&mut self.slots);
        for i in 0..points.len() {
            let mut slot = self.spare_slots.pop().unwrap_or_else(Slot::empty);
            slot.reset(i, &guesses[i * dim..(i + 1) * dim], keep_factors);
            self.slots.push(slot);
        }
        let mut results: Vec<Option<Solution>> = vec![None; points.len()];

        let outcome = loop {
            if self.slots.is_empty() {
                break Ok(());
            }
            let n_active = self.slots.len();
            {
                let batch = Batch {
                    settings: &self.settings,
                    points: &self.pts,
                    ops: &self.ops,
                    coeffs: &self.trial,
                };
                if let Err(e) = evaluator.evaluate(&batch, &mut self.eval) {
                    break Err(e);
                }
            }
            self.stats.evaluations += n_active;
            let aft = &self.aft;
            let residues = &self.eval.residues[..n_active * dim];
            let slopes = &self.eval.slopes[..n_active * n_samples];
            if !self.parallel || n_active < PARALLEL_THRESHOLD {
                for (i, slot) in self.slots.iter_mut().enumerate() {
                    process(
                        slot,
                        &self.ops[i],
                        &mut self.trial[i * dim..(i + 1) * dim],
                        &residues[i * dim..(i + 1) * dim],
                        &slopes[i * n_samples..(i + 1) * n_samples],
                        &mut self.scratch,
                        aft,
                        rules,
                    );
                }
            } else {
                let nh = settings.harmonics;
                self.slots
                    .par_iter_mut()
                    .zip(self.ops.par_iter())
                    .zip(self.trial.par_chunks_mut(dim))
                    .zip(residues.par_chunks(dim))
                    .zip(slopes.par_chunks(n_samples))
                    .for_each_init(
                        || AssemblyScratch::new(aft, nh),
                        |ws, ((((slot, op), t), r), g)| process(slot, op, t, r, g, ws, aft, rules),
                    );
            }
            // Finished points leave the batch (swap-remove keeps the arrays contiguous).
            let mut i = 0;
            while i < self.slots.len() {
                if let Some(reason) = self.slots[i].finished {
                    let last = self.slots.len() - 1;
                    if i != last {
                        let (a, b) = self.trial.split_at_mut(last * dim);
                        a[i * dim..(i + 1) * dim].swap_with_slice(&mut b[..dim]);
                    }
                    let s = self.slots.swap_remove(i);
                    self.pts.swap_remove(i);
                    self.spare_ops.push(self.ops.swap_remove(i));
                    self.trial.truncate(last * dim);
                    self.stats.points += 1;
                    self.stats.factorizations += s.factorizations;
                    self.stats.reused += s.reused;
                    results[s.original] = Some(Solution {
                        coeffs: s.cur.clone(),
                        iterations: s.iterations,
                        residual: s.r_norm,
                        step: s.last_step,
                        reason,
                        device_residual: None,
                    });
                    self.spare_slots.push(s);
                } else {
                    i += 1;
                }
            }
        };
        // Whatever is left (after an evaluator error) goes back to the pools.
        self.spare_ops.append(&mut self.ops);
        self.spare_slots.append(&mut self.slots);
        outcome?;
        Ok(results
            .into_iter()
            .map(|s| s.expect("every point finishes"))
            .collect())
    }
}
