//! Tracing curves: the predictor, the step control, the end on the range's edge, the folds
//! located by regula falsi, and the curves' labels, for a batch of lanes advancing together.

use super::*;

/// The state of one lane.
pub(super) struct Lane {
    pub(super) params: Params,
    pub(super) points: PointStore,
    pub(super) ds: f64,
    pub(super) alpha: f64,
    pub(super) end: Option<EndReason>,
    pub(super) steps: usize,
    pub(super) refused: usize,
    pub(super) iterations: usize,
}

pub(super) fn weights(dim: usize, alpha: f64, beta: f64) -> Vec<f64> {
    let mut w2 = vec![1.0 / (alpha * alpha); dim + 1];
    w2[dim] = 1.0 / (beta * beta);
    w2
}

pub(super) fn y_of(p: &ContinuationPoint) -> Vec<f64> {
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
    trace_lanes(solver, range, cfg, specs, None)?
        .into_iter()
        .map(Finished::into_curve)
        .collect()
}

/// [`trace_batch`], each curve's points kept in a [`PointStore`]: held, or spilled to
/// `scratch` beyond the last few (then the walk and the finishing hold a few points and a
/// window of them, whatever the curve's length).
pub(super) fn trace_lanes(
    solver: &mut Solver,
    range: &OmegaRange,
    cfg: &ArclengthSettings,
    specs: &[CurveSpec],
    scratch: Option<&Path>,
) -> Result<Vec<Finished>> {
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
    let mut lanes = start_lanes(solver, &mut bordered, &mut eval, cfg, specs, beta, scratch)?;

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
            let dir: Vec<f64> = match (cfg.predictor, lane.points.before_last()) {
                (Predictor::Secant, Some(before)) => {
                    let prev = y_of(before);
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
                lane.params.clone(),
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
                let n = settings.slopes_len();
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
                            Job::new(
                                lane.params.clone(),
                                y,
                                Constraint::Omega(wb),
                                p.tangent.clone(),
                            ),
                        ));
                        lane.end = Some(EndReason::LeftRange);
                        // Keep p until the boundary point replaces it.
                        lane.points.push(p)?;
                    } else {
                        lane.points.push(p)?;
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
                let n = settings.slopes_len();
                let (g, r) = job.slopes.split_at(n);
                let tangent = bordered
                    .tangent(&lane.params, &job.y, r, g, &outside.tangent, &w2)
                    .unwrap_or((outside.tangent.clone(), outside.det_sign));
                let s = last.s + weighted_distance(&job.y, &y_of(&last), &w2);
                lane.points
                    .push(converged_point(&job, s, tangent, g, false))?;
            }
        }
    }

    let mut curves = Vec::with_capacity(lanes.len());
    for lane in lanes {
        curves.push(finish_lane(
            solver,
            &mut bordered,
            &mut eval,
            settings,
            cfg,
            beta,
            lane,
        )?);
    }
    Ok(curves)
}

/// The lanes of [`trace_batch`] at their starts: each start solved (a robust start where the
/// spec gives none), polished at fixed Ω through the bordered corrector, and its tangent;
/// a lane whose start fails ends at once (`start-failed`).
fn start_lanes(
    solver: &mut Solver,
    bordered: &mut BorderedSystem,
    eval: &mut Evaluation,
    cfg: &ArclengthSettings,
    specs: &[CurveSpec],
    beta: f64,
    scratch: Option<&Path>,
) -> Result<Vec<Lane>> {
    let settings = &solver.settings().clone();
    let dim = settings.n_coeffs();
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
            params: spec.params.clone(),
            points: PointStore::new(scratch)?,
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
                    Job::new(
                        spec.params.clone(),
                        y,
                        Constraint::Omega(spec.omega),
                        reference,
                    ),
                ));
            }
        }
        lanes.push(lane);
    }
    {
        let jobs = correct_held(
            solver,
            bordered,
            eval,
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
            let n = settings.slopes_len();
            let (g, r) = job.slopes.split_at(n);
            match bordered.tangent(&lane.params, &job.y, r, g, &job.reference, &w2) {
                Some(tangent) => lane
                    .points
                    .push(converged_point(&job, 0.0, tangent, g, false))?,
                None => lane.end = Some(EndReason::StartFailed),
            }
        }
    }
    Ok(lanes)
}

/// The curve point of a converged corrector job, at arclength `s`, with its unit tangent, the
/// orientation sign and the slopes there.
pub(super) fn converged_point(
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
        network_floquet: None,
        refined,
        tangent,
        det_sign,
        slopes: slopes.to_vec(),
    }
}

/// ‖a − b‖ in the weighted norm of the arclength (weights `w2`).
pub(super) fn weighted_distance(a: &[f64], b: &[f64], w2: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .zip(w2)
        .map(|((x, y), w)| (x - y) * (x - y) * w)
        .sum::<f64>()
        .sqrt()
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

/// Points whose multipliers are computed together (in parallel) while a curve is finished:
/// enough to keep every core busy, few enough that a spilled curve holds a few hundred kB.
const WINDOW: usize = 256;

/// Fold refinement, arclength, stability and labels of a traced lane, in two passes over its
/// points (each reading one store and writing the next): the folds first (a fold point is
/// solved between the two points whose dΩ/ds differ in sign, and inserted), then s with the
/// final scaling, the multipliers (a window at a time) and the labels, pair by pair.
#[allow(clippy::too_many_arguments)]
pub(super) fn finish_lane(
    solver: &mut Solver,
    bordered: &mut BorderedSystem,
    eval: &mut Evaluation,
    settings: &HbmSettings,
    cfg: &ArclengthSettings,
    beta: f64,
    lane: Lane,
) -> Result<Finished> {
    let dim = settings.n_coeffs();
    let w2 = weights(dim, lane.alpha, beta);
    let params = lane.params;
    // 1. Folds: dΩ/ds changes sign between two points. (The arclength is not read here:
    // it is computed once, in the second pass, over the points with the folds inserted.)
    let mut refined = lane.points.like()?;
    let mut folds = Vec::new();
    let mut previous: Option<ContinuationPoint> = None;
    for b in lane.points.into_points(false)? {
        let b = b?;
        if let Some(a) = previous.take() {
            let i = refined.len();
            if a.d_omega_ds * b.d_omega_ds < 0.0 {
                let p = if cfg.refine_folds {
                    locate_fold(solver, bordered, eval, settings, cfg, &params, &a, &b, &w2)?
                } else {
                    None
                };
                match p {
                    Some(p) => {
                        refined.push(a)?;
                        folds.push(i + 1);
                        refined.push(p)?;
                    }
                    None => {
                        // Not refined: label the point with the smaller |dΩ/ds|.
                        folds.push(if a.d_omega_ds.abs() <= b.d_omega_ds.abs() {
                            i
                        } else {
                            i + 1
                        });
                        refined.push(a)?;
                    }
                }
            } else {
                refined.push(a)?;
            }
        }
        previous = Some(b);
    }
    if let Some(a) = previous {
        refined.push(a)?;
    }
    // 2. s, the multipliers and the labels.
    let driveline = params.system == System::Driveline;
    // Exact clutches of a driveline that do not fall are stable by the energy bound; falling
    // ones and a built-in system's exact law get the multipliers of the event-driven period
    // map, which may not settle (a subharmonic or chaotic response there): that point's
    // verdict is not located and the curve goes on.
    let stability = cfg.stability;
    let aft = Aft::new(settings.samples);
    let exact = params.has_exact_friction();
    let mut done = refined.like()?;
    let mut pass = Labelling::new(folds, driveline);
    let (mut first_norm, mut rest_norm) = (f64::NAN, f64::NEG_INFINITY);
    let mut s = 0.0;
    let mut last_y: Option<Vec<f64>> = None;
    let mut window: Vec<ContinuationPoint> = Vec::with_capacity(WINDOW);
    let mut points = refined.into_points(false)?.peekable();
    while let Some(p) = points.next() {
        let mut p = p?;
        // The arclength with the final scaling, so that s is one metric along the whole curve.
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
        let n = norm(&p.coeffs);
        if done.len() + window.len() == 0 {
            first_norm = n;
        } else {
            rest_norm = rest_norm.max(n);
        }
        window.push(p);
        if window.len() < WINDOW && points.peek().is_some() {
            continue;
        }
        if stability && driveline {
            // `network_floquet`: the energy bound, the network's monodromy matrix or, for
            // falling exact clutches, the event-driven period map's.
            let results: Vec<Result<NetworkFloquet>> = window
                .par_iter()
                .map(|p| network_floquet(&params, p.omega, settings, &p.coeffs))
                .collect();
            for (p, f) in window.iter_mut().zip(results) {
                p.network_floquet = if exact { f.ok() } else { Some(f?) };
            }
        } else if stability {
            let results: Vec<Result<Stability>> = window
                .par_iter()
                .map(|p| stability::floquet(&params, p.omega, settings, &aft, &p.slopes, &p.coeffs))
                .collect();
            for (p, s) in window.iter_mut().zip(results) {
                // The exact law's period map may not settle (a subharmonic or chaotic response
                // there): that point's multipliers are not located, the curve goes on.
                p.stability = if exact { s.ok() } else { Some(s?) };
            }
        }
        for p in window.drain(..) {
            pass.add(&p);
            done.push(p)?;
        }
    }
    let last_s = if done.is_empty() { 0.0 } else { s };
    Ok(Finished {
        params,
        last_s,
        store: done,
        labels: pass.finish(),
        end: lane.end.unwrap_or(EndReason::MaxSteps),
        steps: lane.steps,
        refused_steps: lane.refused,
        iterations: lane.iterations,
        first_norm,
        rest_norm,
    })
}

/// The labels of a curve found pair by pair as its points pass, as [`labels`] and
/// [`add_count_labels`] find them over the whole curve (in the same order, so that labels at
/// the same s sort alike).
struct Labelling {
    folds: Vec<usize>,
    driveline: bool,
    /// Fold labels, then the labels of the pairs in order (what `labels` sorts by s).
    fold_labels: Vec<Label>,
    pair_labels: Vec<Label>,
    /// A driveline's labels from its Floquet counts, in pair order.
    count_labels: Vec<Label>,
    previous: Option<ContinuationPoint>,
    index: usize,
}

impl Labelling {
    fn new(folds: Vec<usize>, driveline: bool) -> Labelling {
        Labelling {
            folds,
            driveline,
            fold_labels: Vec::new(),
            pair_labels: Vec::new(),
            count_labels: Vec::new(),
            previous: None,
            index: 0,
        }
    }

    fn near_fold(&self, i: usize) -> bool {
        self.folds
            .iter()
            .any(|&k| k == i || k + 1 == i || k == i + 1)
    }

    /// The next point of the curve (its s and multipliers final).
    fn add(&mut self, p: &ContinuationPoint) {
        let i = self.index;
        // A fold's label, where a fold sits at this point (as often as it is listed).
        for _ in self.folds.iter().filter(|&&k| k == i) {
            for mut l in labels(&[p.label_point()], &[0]) {
                l.index = i;
                self.fold_labels.push(l);
            }
        }
        if let Some(a) = self.previous.take() {
            // The pair (i - 1, i): `labels` of the pair alone, told whether a fold is near
            // (a fold listed at the pair's first point stands for one at i - 2..=i).
            let pair = [a.label_point(), p.label_point()];
            let near = self.near_fold(i - 1);
            let found: Vec<Label> = labels(&pair, if near { &[0] } else { &[] })
                .into_iter()
                .filter(|l| l.kind != LabelKind::Fold)
                .map(|mut l| {
                    l.index += i - 1;
                    l
                })
                .collect();
            if self.driveline {
                let bp_here = found
                    .iter()
                    .any(|l| l.kind == LabelKind::BranchPoint && l.index == i);
                if let Some(l) = count_label(&a, p, near, bp_here, i) {
                    self.count_labels.push(l);
                }
            }
            self.pair_labels.extend(found);
        }
        self.previous = Some(p.clone());
        self.index += 1;
    }

    fn finish(self) -> Vec<Label> {
        let mut out = self.fold_labels;
        out.extend(self.pair_labels);
        out.sort_by(|x, y| x.s.total_cmp(&y.s));
        if self.driveline {
            out.extend(self.count_labels);
            out.sort_by(|x, y| x.s.total_cmp(&y.s));
        }
        out
    }
}

/// The labels a driveline's Floquet verdicts give beside the folds and branch points (which
/// `labels` finds from the tangent and the bordered determinant): where the count of unstable
/// exponents changes between two points, a change by an even number is a complex pair through
/// the unit circle (Neimark–Sacker), an odd one a real multiplier through −1 (period doubling)
/// unless a fold or a branch point is there (a real multiplier through +1). The crossing is not
/// refined, so the label sits midway between the two points and carries no multiplier. (The
/// whole-curve form of [`Labelling`]'s, for the tests.)
#[cfg(test)]
pub(super) fn add_count_labels(
    points: &[ContinuationPoint],
    folds: &[usize],
    out: &mut Vec<Label>,
) {
    let near_fold = |i: usize| folds.iter().any(|&k| k == i || k + 1 == i || k == i + 1);
    for i in 0..points.len().saturating_sub(1) {
        let branch_point_here = out
            .iter()
            .any(|l| l.kind == LabelKind::BranchPoint && l.index == i + 1);
        if let Some(l) = count_label(
            &points[i],
            &points[i + 1],
            near_fold(i),
            branch_point_here,
            i + 1,
        ) {
            out.push(l);
        }
    }
    out.sort_by(|x, y| x.s.total_cmp(&y.s));
}

/// [`add_count_labels`]'s label between `a` and `b` (`index` that of `b`), if any: `near` where
/// a fold is at or next to `a`, `bp_here` where a branch point is labelled at `b`.
fn count_label(
    a: &ContinuationPoint,
    b: &ContinuationPoint,
    near: bool,
    bp_here: bool,
    index: usize,
) -> Option<Label> {
    let count = |p: &ContinuationPoint| p.network_floquet.and_then(|f| f.unstable);
    let (na, nb) = (count(a)?, count(b)?);
    if na == nb {
        return None;
    }
    let kind = if na.abs_diff(nb) % 2 == 0 {
        LabelKind::NeimarkSacker
    } else if near || bp_here {
        return None;
    } else {
        LabelKind::PeriodDoubling
    };
    Some(Label {
        kind,
        omega: 0.5 * (a.omega + b.omega),
        s: 0.5 * (a.s + b.s),
        index,
        multiplier: None,
    })
}

/// Locates a fold between `a` and `b` (dΩ/ds of opposite signs) by regula falsi (Illinois) on
/// dΩ/ds(σ), σ the distance along a's tangent hyperplane family from a.
#[allow(clippy::too_many_arguments)]
pub(super) fn locate_fold(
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
            params.clone(),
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
        let (g, r) = job.slopes.split_at(settings.slopes_len());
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
