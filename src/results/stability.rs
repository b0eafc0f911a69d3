//! The stability of a sweep as sweep.json reports it: the Floquet multipliers of every point
//! (Hill's method or the monodromy matrix, [`crate::stability`]) and the bifurcation labels,
//! for a grid sweep and for an arclength continuation; and the arclength block (how each curve
//! ended, steps taken and refused).

use super::spill::{Decoder, Encoder, Listed, Record};
use crate::hbm::aft::Aft;
use crate::params::{HbmSettings, Params};
use crate::stability::labels::{labels, Label, LabelPoint};
use crate::stability::{self, Complex, Stability};
use crate::sweep::arclength::{ArclengthResult, ArclengthSettings, EndReason};
use crate::sweep::SweepResult;
use rayon::prelude::*;
use serde::Serialize;

/// The stability of one point, as listed in sweep.json.
#[derive(Debug, Clone, Serialize)]
pub struct PointStability {
    /// Ω of the point, eq. (2i).
    pub omega: f64,
    /// The arclength (arclength sweeps only).
    pub s: Option<f64>,
    /// The branch, as the csv's `direction` column: "up" or "down".
    pub direction: String,
    /// max |μ| ≤ 1 + [`stability::STABILITY_TOLERANCE`].
    pub stable: bool,
    /// max |μ| over the Floquet multipliers μ.
    pub max_multiplier: f64,
    /// The multiplier of largest modulus.
    pub leading_multiplier: Complex,
    /// All n multipliers, leading first.
    pub multipliers: Vec<Complex>,
    /// hill, hill+liouville or monodromy.
    pub method: String,
}

impl Record for PointStability {
    fn encode(&self, out: &mut Encoder) {
        out.f64(self.omega);
        out.bool(self.s.is_some());
        out.f64(self.s.unwrap_or(0.0));
        out.str(&self.direction);
        out.bool(self.stable);
        out.f64(self.max_multiplier);
        out.f64(self.leading_multiplier.re);
        out.f64(self.leading_multiplier.im);
        out.usize(self.multipliers.len());
        for m in &self.multipliers {
            out.f64(m.re);
            out.f64(m.im);
        }
        out.str(&self.method);
    }
    fn decode(input: &mut Decoder) -> Option<Self> {
        let omega = input.f64()?;
        let has_s = input.bool()?;
        let s = input.f64()?;
        let direction = input.string()?;
        let stable = input.bool()?;
        let max_multiplier = input.f64()?;
        let leading_multiplier = Complex {
            re: input.f64()?,
            im: input.f64()?,
        };
        let n = input.usize()?;
        let mut multipliers = Vec::with_capacity(n.min(1 << 16));
        for _ in 0..n {
            multipliers.push(Complex {
                re: input.f64()?,
                im: input.f64()?,
            });
        }
        Some(PointStability {
            omega,
            s: has_s.then_some(s),
            direction,
            stable,
            max_multiplier,
            leading_multiplier,
            multipliers,
            method: input.string()?,
        })
    }
}

impl PointStability {
    pub(crate) fn new(
        omega: f64,
        s: Option<f64>,
        direction: &str,
        st: &Stability,
    ) -> PointStability {
        PointStability {
            omega,
            s,
            direction: direction.into(),
            stable: st.stable,
            max_multiplier: st.max_multiplier,
            leading_multiplier: st
                .multipliers
                .first()
                .copied()
                .unwrap_or(Complex { re: 0.0, im: 0.0 }),
            multipliers: st.multipliers.clone(),
            method: st.method.to_string(),
        }
    }
}

/// The stability block of sweep.json.
#[derive(Debug, Clone, Serialize)]
pub struct StabilityReport {
    /// Folds, period doublings, Neimark–Sacker and branch points, in curve order.
    pub labels: Vec<Label>,
    /// One entry per converged point, in the order of the csv rows.
    pub points: Listed<PointStability>,
    /// Points whose multipliers could not be computed.
    pub failed: usize,
    /// Points in `points` that are not stable.
    pub unstable_points: usize,
}

/// The arclength block of sweep.json.
#[derive(Debug, Clone, Serialize)]
pub struct ArclengthReport {
    /// The settings the continuation ran with.
    pub settings: ArclengthSettings,
    /// One entry per traced curve, in the order traced.
    pub curves: Vec<CurveReport>,
}

/// One curve of an arclength sweep.
#[derive(Debug, Clone, Serialize)]
pub struct CurveReport {
    /// The number of points on the curve.
    pub points: usize,
    /// Why the curve ended: it left the Ω range, took the most steps, or its step became too
    /// small (or it never started).
    pub end: EndReason,
    /// Predictor-corrector steps tried, the refused ones included.
    pub steps: usize,
    /// Steps refused (the corrector failed or the curve turned too sharply) and retried at
    /// half the step.
    pub refused_steps: usize,
    /// Newton corrector iterations over the whole curve.
    pub corrector_iterations: usize,
    /// The smallest Ω on the curve (+∞ for a curve without points).
    pub omega_min: f64,
    /// The largest Ω on the curve (−∞ for a curve without points).
    pub omega_max: f64,
}

/// Floquet multipliers of every converged grid point (in parallel), and the labels between
/// consecutive points of a branch (period doubling, Neimark–Sacker, a real multiplier through
/// +1; folds are not seen on a grid: see sweep.json's `restarts`).
pub fn grid_stability(
    params: &Params,
    settings: &HbmSettings,
    result: &SweepResult,
) -> (Vec<Option<Stability>>, StabilityReport) {
    let (params, settings) = (params.clone(), *settings);
    let aft = Aft::new(settings.samples);
    let st: Vec<Option<Stability>> = result
        .points
        .par_iter()
        .map(|p| {
            if !p.solution.converged() {
                return None;
            }
            let slopes =
                stability::slopes_of(&params, p.omega, &settings, &aft, &p.solution.coeffs);
            stability::floquet(
                &params,
                p.omega,
                &settings,
                &aft,
                &slopes,
                &p.solution.coeffs,
            )
            .ok()
        })
        .collect();
    // Labels per branch, from runs of consecutive points of one direction with multipliers.
    let mut found = Vec::new();
    let mut run: Vec<LabelPoint> = Vec::new();
    let mut last_branch = None;
    for (p, s) in result.points.iter().zip(&st) {
        if last_branch != Some(p.branch) || s.is_none() {
            found.extend(labels(&run, &[]));
            run.clear();
        }
        last_branch = Some(p.branch);
        if let Some(s) = s {
            run.push(LabelPoint {
                omega: p.omega,
                s: 0.0,
                det_sign: 0.0,
                stability: Some(s),
            });
        }
    }
    found.extend(labels(&run, &[]));
    let failed = result
        .points
        .iter()
        .zip(&st)
        .filter(|(p, s)| p.solution.converged() && s.is_none())
        .count();
    let points: Vec<PointStability> = result
        .points
        .iter()
        .zip(&st)
        .filter_map(|(p, s)| {
            s.as_ref()
                .map(|s| PointStability::new(p.omega, None, p.branch.as_str(), s))
        })
        .collect();
    let unstable_points = points.iter().filter(|p| !p.stable).count();
    let report = StabilityReport {
        labels: found,
        points: points.into(),
        failed,
        unstable_points,
    };
    (st, report)
}

/// The stability (where computed) and arclength blocks of an arclength sweep's JSON.
pub fn arclength_reports(
    result: &ArclengthResult,
    settings: &ArclengthSettings,
) -> (Option<StabilityReport>, ArclengthReport) {
    let mut found = Vec::new();
    let mut points = Vec::new();
    let mut failed = 0;
    for c in &result.curves {
        found.extend(c.labels.iter().cloned());
        for p in &c.points {
            match &p.stability {
                Some(s) => points.push(PointStability::new(
                    p.omega,
                    Some(p.s),
                    p.branch().as_str(),
                    s,
                )),
                None => failed += 1,
            }
        }
    }
    let unstable_points = points.iter().filter(|p| !p.stable).count();
    let stability = settings.stability.then_some(StabilityReport {
        labels: found,
        points: points.into(),
        failed,
        unstable_points,
    });
    let curves = result
        .curves
        .iter()
        .map(|c| CurveReport {
            points: c.points.len(),
            end: c.end,
            steps: c.steps,
            refused_steps: c.refused_steps,
            corrector_iterations: c.iterations,
            omega_min: c
                .points
                .iter()
                .map(|p| p.omega)
                .fold(f64::INFINITY, f64::min),
            omega_max: c
                .points
                .iter()
                .map(|p| p.omega)
                .fold(f64::NEG_INFINITY, f64::max),
        })
        .collect();
    (
        stability,
        ArclengthReport {
            settings: *settings,
            curves,
        },
    )
}
