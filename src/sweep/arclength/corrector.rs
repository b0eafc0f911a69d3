//! The corrector: the bordered Newton system [J ∂R/∂Ω; (W²t)ᵀ] on R(a, Ω) = 0 and the
//! step's hyperplane (or Ω held fixed), for a batch of jobs whose every iteration is one
//! evaluator batch, under the solver's polish policy.

use super::*;

/// The hyperplane (or Ω fixed) that closes the bordered system.
#[derive(Debug, Clone)]
pub(super) enum Constraint {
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
    pub(super) fn value(&self, y: &[f64]) -> f64 {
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
    pub(super) fn row(&self, dim1: usize, out: &mut [f64]) {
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
pub(super) struct Job {
    pub(super) params: Params,
    pub(super) y: Vec<f64>,
    pub(super) constraint: Constraint,
    pub(super) iterations: usize,
    pub(super) last_step: f64,
    pub(super) r_norm: f64,
    pub(super) outcome: Option<bool>,
    pub(super) slopes: Vec<f64>,
    /// The tangent orientation for the tangent solve at the end.
    pub(super) reference: Vec<f64>,
    /// Eq. (30) is tested only after this many steps (one more f64 step after a device solve).
    pub(super) min_iterations: usize,
}

impl Job {
    /// A corrector job from the predicted `y` = (a, Ω), not yet run.
    pub(super) fn new(
        params: Params,
        y: Vec<f64>,
        constraint: Constraint,
        reference: Vec<f64>,
    ) -> Job {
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
pub(super) struct BorderedSystem {
    pub(super) settings: HbmSettings,
    pub(super) aft: Aft,
    pub(super) scratch: AssemblyScratch,
    pub(super) aft_ws: crate::hbm::aft::AftScratch,
    pub(super) big: Vec<f64>,
    pub(super) piv: Vec<usize>,
    pub(super) buf: Vec<Vec<f64>>,
}

impl BorderedSystem {
    pub(super) fn new(settings: HbmSettings) -> BorderedSystem {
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
    pub(super) fn r_omega(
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
        if crate::hbm::dlft::has_exact_law(ops) {
            crate::hbm::dlft::r_omega(
                params,
                &self.settings,
                ops,
                a,
                omega,
                slopes,
                &self.aft,
                &mut self.aft_ws,
                out,
            );
            return;
        }
        let d = Operators::d_omega(params, omega, &self.settings);
        if params.system == System::Driveline {
            // A network's M = diag(T_sf) and P = 1 do not depend on Ω, its condensed Q does:
            // ∂R/∂Ω = A'·a − Q', block row by block row.
            let nf = ops.interfaces;
            let per = self.settings.coeffs_per_interface();
            for i in 0..nf {
                Operators::apply_block_row(&d.a, nf, i, a, &mut out[i * per..(i + 1) * per]);
            }
            for (o, q) in out[..dim].iter_mut().zip(&d.q) {
                *o -= q;
            }
            return;
        }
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
                *x = ops.laws[0].force(*x);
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
    pub(super) fn factor_bordered(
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

    pub(super) fn solve(&self, b: &[f64], x: &mut [f64]) {
        lu_solve_strided(&self.big, b.len(), padded_stride(b.len()), &self.piv, b, x);
    }

    /// The sign of the determinant of the factored matrix.
    pub(super) fn det_sign(&self) -> f64 {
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
    pub(super) fn tangent(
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
pub(super) fn correct(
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
pub(super) fn correct_once(
    ev: &mut dyn Evaluator,
    bordered: &mut BorderedSystem,
    eval: &mut Evaluation,
    jobs: &mut [Job],
    max_iterations: usize,
    tol: f64,
) -> Result<usize> {
    let settings = bordered.settings;
    let dim = settings.n_coeffs();
    // ∂f/∂v of every interface (nf·N per point).
    let n = settings.slopes_len();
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
                params: jobs[i].params.clone(),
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

/// [`correct`] on the jobs of `held` (lane index, job), which are taken out of it.
pub(super) fn correct_held(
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

pub(super) fn dummy_job() -> Job {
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
