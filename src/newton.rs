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
use crate::hbm::jacobian::{assemble, friction_matrix_fast};
use crate::linalg::{lu_factor, lu_solve, norm};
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
    pub reason: StopReason,
}

impl Solution {
    pub fn converged(&self) -> bool {
        self.reason == StopReason::Converged
    }
}

/// The smallest backtracking fraction before a line search is declared failed.
const LAMBDA_MIN: f64 = 1.0 / 1024.0;
/// Below this many points the host work runs on the calling thread.
const PARALLEL_THRESHOLD: usize = 8;

/// Host-side buffers for the assembly and solve of one point.
pub struct AssemblyScratch {
    gh: Vec<f64>,
    gmat: Vec<f64>,
    jac: Vec<f64>,
    piv: Vec<usize>,
    aft: AftScratch,
}

impl AssemblyScratch {
    pub fn new(aft: &Aft, nh: usize) -> Self {
        let dim = 2 * nh + 1;
        AssemblyScratch {
            gh: vec![0.0; 4 * nh + 1],
            gmat: vec![0.0; dim * dim],
            jac: vec![0.0; dim * dim],
            piv: vec![0; dim],
            aft: aft.scratch(),
        }
    }

    /// J = A + M·G·P from the slopes ∂f/∂v at the samples. Returns the Jacobian (row-major).
    pub fn jacobian(&mut self, aft: &Aft, ops: &Operators, slopes: &[f64]) -> &[f64] {
        let nh = ops.harmonics;
        aft.analyze(slopes, &mut self.gh, &mut self.aft);
        friction_matrix_fast(&self.gh, nh, &mut self.gmat);
        assemble(ops, &self.gmat, &mut self.jac);
        &self.jac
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
        let dim = r.len();
        self.jacobian(aft, ops, slopes);
        if !lu_factor(&mut self.jac, dim, &mut self.piv) {
            return false;
        }
        lu_solve(&self.jac, dim, &self.piv, r, x);
        x.iter().all(|v| v.is_finite())
    }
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
}

/// Batched Newton with reusable buffers.
pub struct Newton {
    pub settings: HbmSettings,
    aft: Aft,
    scratch: AssemblyScratch,
    eval: Evaluation,
}

impl Newton {
    pub fn new(settings: HbmSettings) -> Newton {
        let aft = Aft::new(settings.samples);
        let scratch = AssemblyScratch::new(&aft, settings.harmonics);
        Newton {
            settings,
            aft,
            scratch,
            eval: Evaluation::default(),
        }
    }

    /// Solves R(a) = 0 at every point from its guess (`guesses`: one row of 2nh+1 per point).
    pub fn solve(
        &mut self,
        evaluator: &mut dyn Evaluator,
        points: &[Point],
        guesses: &[f64],
    ) -> Result<Vec<Solution>> {
        let ops: Vec<Operators> = points
            .iter()
            .map(|p| Operators::new(&p.params, p.omega, &self.settings))
            .collect();
        self.solve_with_ops(evaluator, points, ops, guesses)
    }

    /// As [`Newton::solve`], with operators built by the caller.
    pub fn solve_with_ops(
        &mut self,
        evaluator: &mut dyn Evaluator,
        points: &[Point],
        mut ops: Vec<Operators>,
        guesses: &[f64],
    ) -> Result<Vec<Solution>> {
        let settings = self.settings;
        let dim = settings.n_coeffs();
        let n_samples = settings.samples;
        if guesses.len() != points.len() * dim {
            return Err(crate::error::Error::WrongLength {
                what: "initial guesses",
                expected: points.len() * dim,
                found: guesses.len(),
            });
        }
        let tol = settings.tol;
        let max_it = settings.max_iterations;
        let mut pts: Vec<Point> = points.to_vec();
        let mut trial: Vec<f64> = guesses.to_vec();
        let mut slots: Vec<Slot> = (0..points.len())
            .map(|i| Slot {
                original: i,
                cur: guesses[i * dim..(i + 1) * dim].to_vec(),
                r_norm: f64::INFINITY,
                dir: vec![0.0; dim],
                lambda: 1.0,
                iterations: 0,
                evaluations: 0,
                last_step: 0.0,
                initial: true,
                finished: None,
            })
            .collect();
        let mut results: Vec<Option<Solution>> = vec![None; points.len()];

        // What the host does with one point after an evaluation.
        let process = |slot: &mut Slot,
                       op: &Operators,
                       trial: &mut [f64],
                       r: &[f64],
                       g: &[f64],
                       ws: &mut AssemblyScratch,
                       aft: &Aft| {
            slot.evaluations += 1;
            let rn = norm(r);
            let finite = rn.is_finite();
            let accept = if slot.initial {
                true
            } else {
                finite && (rn <= (1.0 - 1e-4 * slot.lambda) * slot.r_norm || rn <= tol)
            };
            if !accept {
                // Damp: halve the step from the accepted iterate.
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
            if slot.iterations >= max_it {
                slot.finished = Some(StopReason::MaxIterations);
                return;
            }
            if !ws.newton_step(aft, op, g, r, &mut slot.dir) {
                slot.finished = Some(StopReason::SingularJacobian);
                return;
            }
            slot.lambda = 1.0;
            for ((t, c), d) in trial.iter_mut().zip(&slot.cur).zip(&slot.dir) {
                *t = c - d;
            }
        };

        while !slots.is_empty() {
            let n_active = slots.len();
            {
                let batch = Batch {
                    settings: &self.settings,
                    points: &pts,
                    ops: &ops,
                    coeffs: &trial,
                };
                evaluator.evaluate(&batch, &mut self.eval)?;
            }
            let aft = &self.aft;
            let residues = &self.eval.residues[..n_active * dim];
            let slopes = &self.eval.slopes[..n_active * n_samples];
            if n_active < PARALLEL_THRESHOLD {
                for (i, slot) in slots.iter_mut().enumerate() {
                    process(
                        slot,
                        &ops[i],
                        &mut trial[i * dim..(i + 1) * dim],
                        &residues[i * dim..(i + 1) * dim],
                        &slopes[i * n_samples..(i + 1) * n_samples],
                        &mut self.scratch,
                        aft,
                    );
                }
            } else {
                let nh = settings.harmonics;
                slots
                    .par_iter_mut()
                    .zip(ops.par_iter())
                    .zip(trial.par_chunks_mut(dim))
                    .zip(residues.par_chunks(dim))
                    .zip(slopes.par_chunks(n_samples))
                    .for_each_init(
                        || AssemblyScratch::new(aft, nh),
                        |ws, ((((slot, op), t), r), g)| process(slot, op, t, r, g, ws, aft),
                    );
            }
            // Finished points leave the batch (swap-remove keeps the arrays contiguous).
            let mut i = 0;
            while i < slots.len() {
                if let Some(reason) = slots[i].finished {
                    let last = slots.len() - 1;
                    slots.swap(i, last);
                    pts.swap(i, last);
                    ops.swap(i, last);
                    if i != last {
                        let (a, b) = trial.split_at_mut(last * dim);
                        a[i * dim..(i + 1) * dim].swap_with_slice(&mut b[..dim]);
                    }
                    let s = slots.pop().expect("non-empty");
                    pts.pop();
                    ops.pop();
                    trial.truncate(last * dim);
                    results[s.original] = Some(Solution {
                        coeffs: s.cur,
                        iterations: s.iterations,
                        residual: s.r_norm,
                        step: s.last_step,
                        reason,
                    });
                } else {
                    i += 1;
                }
            }
        }
        Ok(results
            .into_iter()
            .map(|s| s.expect("every point finishes"))
            .collect())
    }
}
