//! `stickslip sweep --continuation arclength|grid`: the continuation flags, the stability
//! columns of sweep.csv and the stability/labels block of sweep.json.
//!
//! sweep.csv gains two columns after the contract's last one: `stable` (true/false; `nan`
//! with `--no-stability` or where the point did not converge) and `max_multiplier` (max |μ|
//! of the Floquet multipliers). An arclength sweep adds `s`, the scaled arclength, last; its
//! rows are the curve's points in order (not on a uniform Ω grid; `direction` is the local
//! direction of Ω along the curve, up or down).

use super::case::Problem;
use crate::error::InvalidInput;
use crate::hbm::aft::Aft;
use crate::params::{HbmSettings, Params};
use crate::results::write::num;
use crate::results::{Summary, Waveforms};
use crate::stability::{self, Complex, Stability};
use crate::sweep::arclength::{
    ArclengthResult, ArclengthSettings, ContinuationPoint, EndReason, Label, Predictor,
};
use crate::sweep::SweepResult;
use clap::Args;
use rayon::prelude::*;
use serde::Serialize;

/// Which continuation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Continuation {
    Arclength,
    Grid,
}

impl Continuation {
    pub fn parse(s: &str) -> std::result::Result<Self, InvalidInput> {
        match s {
            "arclength" => Ok(Continuation::Arclength),
            "grid" => Ok(Continuation::Grid),
            _ => Err(InvalidInput::new(
                "continuation",
                s,
                "one of arclength, grid",
            )),
        }
    }
}

/// The continuation flags of `sweep`.
#[derive(Debug, Clone, Default, Args)]
pub struct ContinuationArgs {
    /// grid (default: the fixed Ω grid of --omega, each point from the previous one, jumps at
    /// folds reported) | arclength (traces folds and unstable branches; implied by --ds etc.)
    #[arg(long)]
    pub continuation: Option<String>,
    /// Arclength: the first step, in the scaled arclength (Ω range and amplitude both ~1)
    #[arg(long, allow_hyphen_values = true)]
    pub ds: Option<f64>,
    /// Arclength: the smallest step before the curve is given up
    #[arg(long = "ds-min", allow_hyphen_values = true)]
    pub ds_min: Option<f64>,
    /// Arclength: the largest step (sets the density of the output curve)
    #[arg(long = "ds-max", allow_hyphen_values = true)]
    pub ds_max: Option<f64>,
    /// Arclength: tangent | secant
    #[arg(long)]
    pub predictor: Option<String>,
    /// Arclength: the most steps per curve
    #[arg(long = "max-steps")]
    pub max_steps: Option<usize>,
    /// Skip the Floquet multipliers (stable and max_multiplier are then nan)
    #[arg(long = "no-stability")]
    pub no_stability: bool,
}

impl ContinuationArgs {
    /// The continuation and its settings, validated.
    pub fn resolve(&self) -> std::result::Result<(Continuation, ArclengthSettings), InvalidInput> {
        let arclength_flags = self.ds.is_some()
            || self.ds_min.is_some()
            || self.ds_max.is_some()
            || self.predictor.is_some()
            || self.max_steps.is_some();
        // The grid is the default: its rows land on the user's Ω grid (one per direction and Ω,
        // the sweep.csv contract), it reports where continuation had to jump at a fold, and
        // arclength is one flag away for tracing those folds.
        let kind =
            Continuation::parse(self.continuation.as_deref().unwrap_or(if arclength_flags {
                "arclength"
            } else {
                "grid"
            }))?;
        let mut s = ArclengthSettings::default();
        if let Some(v) = self.ds_max {
            s.ds_max = v;
            s.ds = s.ds.min(v);
        }
        if let Some(v) = self.ds_min {
            s.ds_min = v;
        }
        if let Some(v) = self.ds {
            s.ds = v;
        }
        if let Some(p) = &self.predictor {
            s.predictor = Predictor::parse(p)?;
        }
        if let Some(v) = self.max_steps {
            s.max_steps = v;
        }
        s.stability = !self.no_stability;
        if kind == Continuation::Grid
            && (self.ds.is_some()
                || self.ds_min.is_some()
                || self.ds_max.is_some()
                || self.predictor.is_some()
                || self.max_steps.is_some())
        {
            return Err(InvalidInput::new(
                "continuation",
                "grid",
                "arclength where --ds, --ds-min, --ds-max, --predictor or --max-steps is given",
            ));
        }
        s.validate()?;
        Ok((kind, s))
    }
}

/// The stability of one point, as listed in sweep.json.
#[derive(Debug, Clone, Serialize)]
pub struct PointStability {
    pub omega: f64,
    /// The arclength (arclength sweeps only).
    pub s: Option<f64>,
    pub direction: String,
    pub stable: bool,
    pub max_multiplier: f64,
    /// The multiplier of largest modulus.
    pub leading_multiplier: Complex,
    /// All n multipliers, leading first.
    pub multipliers: Vec<Complex>,
    /// hill, hill+liouville or monodromy.
    pub method: &'static str,
}

/// The stability block of sweep.json.
#[derive(Debug, Clone, Serialize)]
pub struct StabilityReport {
    /// Folds, period doublings, Neimark–Sacker and branch points, in curve order.
    pub labels: Vec<Label>,
    /// One entry per converged point, in the order of the csv rows.
    pub points: Vec<PointStability>,
    /// Points whose multipliers could not be computed.
    pub failed: usize,
    pub unstable_points: usize,
}

/// The arclength block of sweep.json.
#[derive(Debug, Clone, Serialize)]
pub struct ArclengthReport {
    pub settings: ArclengthSettings,
    pub curves: Vec<CurveReport>,
}

#[derive(Debug, Clone, Serialize)]
pub struct CurveReport {
    pub points: usize,
    pub end: EndReason,
    pub steps: usize,
    pub refused_steps: usize,
    pub corrector_iterations: usize,
    pub omega_min: f64,
    pub omega_max: f64,
}

fn point_stability(omega: f64, s: Option<f64>, direction: &str, st: &Stability) -> PointStability {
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
        method: st.method,
    }
}

/// The two stability cells of a row.
pub fn stability_cells(st: Option<&Stability>) -> [String; 2] {
    match st {
        Some(s) => [s.stable.to_string(), num(s.max_multiplier)],
        None => ["nan".into(), "nan".into()],
    }
}

/// Floquet multipliers of every converged grid point (in parallel), and the labels between
/// consecutive points of a branch (period doubling, Neimark–Sacker, a real multiplier through
/// +1; folds are not seen on a grid: see `restarts`).
pub fn grid_stability(
    params: &Params,
    settings: &HbmSettings,
    result: &SweepResult,
) -> (Vec<Option<Stability>>, StabilityReport) {
    let (params, settings) = (*params, *settings);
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
    // Labels per branch, from consecutive converged points of the same direction.
    let mut labels = Vec::new();
    let mut run: Vec<ContinuationPoint> = Vec::new();
    let flush = |run: &mut Vec<ContinuationPoint>, labels: &mut Vec<Label>| {
        labels.extend(crate::sweep::arclength::labels(run, &[]));
        run.clear();
    };
    let mut last_branch = None;
    for (p, s) in result.points.iter().zip(&st) {
        if last_branch != Some(p.branch) || s.is_none() {
            flush(&mut run, &mut labels);
        }
        last_branch = Some(p.branch);
        if let Some(s) = s {
            run.push(ContinuationPoint {
                omega: p.omega,
                s: 0.0,
                coeffs: Vec::new(),
                iterations: p.solution.iterations,
                residual: p.solution.residual,
                converged: true,
                d_omega_ds: 0.0,
                stability: Some(s.clone()),
                refined: false,
                tangent: Vec::new(),
                det_sign: 0.0,
                slopes: Vec::new(),
            });
        }
    }
    flush(&mut run, &mut labels);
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
                .map(|s| point_stability(p.omega, None, p.branch.as_str(), s))
        })
        .collect();
    let unstable_points = points.iter().filter(|p| !p.stable).count();
    (
        st,
        StabilityReport {
            labels,
            points,
            failed,
            unstable_points,
        },
    )
}

/// The csv of an arclength sweep: the contract columns, `stable`, `max_multiplier`, `s`.
pub fn arclength_csv(
    problem: &Problem,
    result: &ArclengthResult,
    base_columns: &[String],
) -> (Vec<String>, String) {
    let mag = problem.params.system == crate::params::System::DenHartog;
    let mut cols = base_columns.to_vec();
    cols.extend(
        ["stable", "max_multiplier", "s"]
            .iter()
            .map(|s| s.to_string()),
    );
    let mut out = cols.join(",");
    out.push('\n');
    for c in &result.curves {
        let rows: Vec<String> = c
            .points
            .par_iter()
            .map(|p| {
                let wf = Waveforms::from_coeffs(&c.params, p.omega, &problem.settings, &p.coeffs);
                let s = Summary::from_waveforms(&c.params, &wf);
                let mut row = vec![
                    num(p.omega),
                    p.branch().as_str().to_string(),
                    p.converged.to_string(),
                    p.iterations.to_string(),
                    num(p.residual),
                ];
                row.extend(crate::results::write::result_values(&s, mag));
                row.extend(stability_cells(p.stability.as_ref()));
                row.push(num(p.s));
                row.join(",")
            })
            .collect();
        for r in rows {
            out.push_str(&r);
            out.push('\n');
        }
    }
    (cols, out)
}

/// The stability and arclength blocks of an arclength sweep's JSON.
pub fn arclength_reports(
    result: &ArclengthResult,
    settings: &ArclengthSettings,
) -> (Option<StabilityReport>, ArclengthReport) {
    let mut labels = Vec::new();
    let mut points = Vec::new();
    let mut failed = 0;
    for c in &result.curves {
        labels.extend(c.labels.iter().cloned());
        for p in &c.points {
            match &p.stability {
                Some(s) => points.push(point_stability(p.omega, Some(p.s), p.branch().as_str(), s)),
                None => failed += 1,
            }
        }
    }
    let unstable_points = points.iter().filter(|p| !p.stable).count();
    let stab = settings.stability.then_some(StabilityReport {
        labels,
        points,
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
        stab,
        ArclengthReport {
            settings: *settings,
            curves,
        },
    )
}
