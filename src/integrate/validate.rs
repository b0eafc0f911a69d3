//! MHBM against the smoothed-law integration against exact Coulomb, at a list of Ω.

use super::steady::{check_inputs, solve_mhbm, state_from_coeffs, steady_state, Initial};
use super::{IntegrationSettings, Method, Periodicity, SteadyState};
use crate::error::{InvalidInput, Result};
use crate::observe::{Observer, Silent, Task};
use crate::params::{HbmSettings, Params};
use crate::results::Summary;
use serde::Serialize;

/// What to validate.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ValidationConfig {
    /// The case's parameters.
    pub params: Params,
    /// The harmonic-balance settings (nh, N) of the MHBM solutions and of the sampled periods.
    pub settings: HbmSettings,
    /// The Ω to validate at, each > 0.
    pub omegas: Vec<f64>,
    /// Tolerances and period limits of the two integrations.
    pub integration: IntegrationSettings,
    /// Include exact Coulomb where the system has it.
    pub coulomb: bool,
    /// Pass limits of MHBM against the smoothed integration, as relative differences.
    pub limits: Limits,
}

/// Relative limits of the verdict: the largest [`Difference::relative`] accepted per column.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Limits {
    /// The limit for max δ1' (the `d1p_max` column).
    pub d1p_max: f64,
    /// The limit for min δ1' (the `d1p_min` column).
    pub d1p_min: f64,
    /// The limit for rms δ2 (the `d2_rms` column).
    pub d2_rms: f64,
    /// The limit for max δ2 (the `d2_max` column).
    pub d2_max: f64,
}

impl Default for Limits {
    fn default() -> Self {
        Limits {
            d1p_max: 0.02,
            d1p_min: 0.02,
            d2_rms: 0.01,
            d2_max: 0.02,
        }
    }
}

/// One quantity compared: `relative` = |value − reference| / scale, where `scale` is |reference|
/// for d2_rms and the peak |signal| of the reference for the extrema (a minimum near zero, as in
/// stick, has no meaningful relative difference of its own).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Difference {
    /// The compared method's number.
    pub value: f64,
    /// The reference's number (the smoothed integration's).
    pub reference: f64,
    /// What the difference is divided by (at least 1e-12).
    pub scale: f64,
    /// |value − reference| / scale.
    pub relative: f64,
}

impl Difference {
    fn new(value: f64, reference: f64, scale: f64) -> Self {
        let scale = scale.max(1e-12);
        Difference {
            value,
            reference,
            scale,
            relative: (value - reference).abs() / scale,
        }
    }
}

/// `method` against `reference` in the four validated columns.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Comparison {
    /// max δ1', relative to the reference's peak |δ1'|.
    pub d1p_max: Difference,
    /// min δ1', relative to the reference's peak |δ1'|.
    pub d1p_min: Difference,
    /// rms δ2, relative to the reference's own.
    pub d2_rms: Difference,
    /// max δ2, relative to the reference's peak |δ2|.
    pub d2_max: Difference,
}

impl Comparison {
    /// `value` against `reference`, each column scaled as [`Difference`] says.
    pub fn new(value: &Summary, reference: &Summary) -> Self {
        let d1p_peak = reference.d1p_max.abs().max(reference.d1p_min.abs());
        let d2_peak = reference.d2_max.abs().max(reference.d2_min.abs());
        Comparison {
            d1p_max: Difference::new(value.d1p_max, reference.d1p_max, d1p_peak),
            d1p_min: Difference::new(value.d1p_min, reference.d1p_min, d1p_peak),
            d2_rms: Difference::new(value.d2_rms, reference.d2_rms, reference.d2_rms.abs()),
            d2_max: Difference::new(value.d2_max, reference.d2_max, d2_peak),
        }
    }

    /// Whether every relative difference is within its limit.
    pub fn within(&self, l: &Limits) -> bool {
        self.d1p_max.relative <= l.d1p_max
            && self.d1p_min.relative <= l.d1p_min
            && self.d2_rms.relative <= l.d2_rms
            && self.d2_max.relative <= l.d2_max
    }
}

/// One method's outcome at one Ω.
#[derive(Debug, Clone, Serialize)]
pub struct MethodOutcome {
    /// `mhbm`, the smooth integration's label (`tanh`, `rk45`) or `coulomb`.
    pub method: String,
    /// converged, not-converged (MHBM), periodic, not-periodic, subharmonic-K, failed.
    pub status: String,
    /// The sweep.csv columns; `None` where it did not converge or is not periodic.
    pub summary: Option<Summary>,
    /// Newton iterations (MHBM) or periods integrated.
    pub work: usize,
    /// Accepted DOPRI5 steps in all (0 for the MHBM).
    pub steps: usize,
    /// Stick/slip transitions in the last period (exact Coulomb; 0 otherwise).
    pub events_per_period: usize,
    /// The last successive-period difference (integrations; 0 for the MHBM).
    pub difference: f64,
    /// Wall-clock time of this method at this Ω, in seconds.
    pub elapsed_s: f64,
}

impl MethodOutcome {
    fn from_steady(s: &SteadyState, label: &str) -> Self {
        let status = match &s.periodicity {
            Periodicity::Periodic => "periodic".to_string(),
            Periodicity::NotPeriodic {
                subharmonic: Some(k),
                ..
            } => format!("subharmonic-{k}"),
            Periodicity::NotPeriodic { .. } => "not-periodic".to_string(),
        };
        MethodOutcome {
            method: label.to_string(),
            status,
            summary: s.summary.clone(),
            work: s.periods,
            steps: s.stats.accepted,
            events_per_period: s.events_per_period,
            difference: s.difference,
            elapsed_s: s.elapsed_s,
        }
    }
}

/// The verdict at one Ω.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Verdict {
    /// MHBM and the smoothed integration agree within the limits.
    Agree,
    /// They differ by more than a limit.
    Disagree,
    /// One of them has no result (not converged or not periodic): nothing to compare.
    Undecided,
}

impl Verdict {
    /// The name in validate.md (`DISAGREE` in capitals, to stand out).
    pub fn as_str(self) -> &'static str {
        match self {
            Verdict::Agree => "agree",
            Verdict::Disagree => "DISAGREE",
            Verdict::Undecided => "undecided",
        }
    }
}

/// Everything at one Ω.
#[derive(Debug, Clone, Serialize)]
pub struct ValidationPoint {
    /// Ω, the dimensionless excitation frequency (eq. 2i).
    pub omega: f64,
    /// The harmonic-balance solution.
    pub mhbm: MethodOutcome,
    /// The integration with the case's smooth law.
    pub smooth: MethodOutcome,
    /// The exact-Coulomb integration, where asked for and the system has a stick state.
    pub coulomb: Option<MethodOutcome>,
    /// MHBM against the smoothed integration (the pass criterion).
    pub mhbm_vs_smooth: Option<Comparison>,
    /// Exact Coulomb against the smoothed integration (information: the effect of σ).
    pub coulomb_vs_smooth: Option<Comparison>,
    /// Whether MHBM and the smooth integration agree within the limits.
    pub verdict: Verdict,
}

/// The whole validation.
#[derive(Debug, Clone, Serialize)]
pub struct ValidationReport {
    /// The version of stickslip that wrote the report.
    pub version: &'static str,
    /// What was validated.
    pub config: ValidationConfig,
    /// One entry per Ω, in the order of `config.omegas`.
    pub points: Vec<ValidationPoint>,
    /// Points where MHBM and the smooth integration agree.
    pub agree: usize,
    /// Points where they differ by more than a limit.
    pub disagree: usize,
    /// Points with nothing to compare.
    pub undecided: usize,
    /// Wall-clock time of the whole validation, in seconds.
    pub elapsed_s: f64,
}

/// Runs the three methods at every Ω. The integrations start from the MHBM solution where it
/// converged (from rest otherwise), after `integration.transient_periods` transient periods.
pub fn validate(cfg: &ValidationConfig) -> Result<ValidationReport> {
    validate_observed(cfg, &Silent)
}

/// [`validate`], reporting each Ω done to `observer` where `cfg.integration.progress`.
pub fn validate_observed(
    cfg: &ValidationConfig,
    observer: &dyn Observer,
) -> Result<ValidationReport> {
    if cfg.omegas.is_empty() {
        return Err(InvalidInput::new("omega", "an empty list", "at least one Omega > 0").into());
    }
    for &w in &cfg.omegas {
        check_inputs(
            &cfg.params,
            w,
            &cfg.settings,
            Method::Smooth,
            &cfg.integration,
        )?;
    }
    for (name, v) in [
        ("limits.d1p_max", cfg.limits.d1p_max),
        ("limits.d1p_min", cfg.limits.d1p_min),
        ("limits.d2_rms", cfg.limits.d2_rms),
        ("limits.d2_max", cfg.limits.d2_max),
    ] {
        if !(v.is_finite() && v > 0.0) {
            return Err(InvalidInput::new(name, v, "a finite number > 0").into());
        }
    }
    let started = std::time::Instant::now();
    let p = &cfg.params;
    let sys = p.system;
    // With the exact law the case's own integration is already the event-driven one
    // (`steady_state`): no second Coulomb column.
    let with_coulomb =
        cfg.coulomb && super::steady::coulomb_supported(sys) && !p.has_exact_friction();
    let report = cfg.integration.progress;
    if report {
        observer.start(&Task {
            label: "validate".into(),
            total: cfg.omegas.len() as u64,
            unit: "Omega",
        });
    }
    let mut inner = cfg.integration;
    inner.progress = false;
    // The points are independent: one per rayon task, results in the order of the list.
    use rayon::prelude::*;
    let points: Vec<ValidationPoint> = cfg
        .omegas
        .par_iter()
        .map(|&omega| {
            let q = validate_point(cfg, omega, &inner, with_coulomb);
            if report {
                observer.advance(1, &format!("Omega {omega}"));
            }
            q
        })
        .collect::<Result<Vec<_>>>()?;
    if report {
        observer.finish();
    }
    let count = |v: Verdict| points.iter().filter(|p| p.verdict == v).count();
    Ok(ValidationReport {
        version: env!("CARGO_PKG_VERSION"),
        config: cfg.clone(),
        agree: count(Verdict::Agree),
        disagree: count(Verdict::Disagree),
        undecided: count(Verdict::Undecided),
        points,
        elapsed_s: started.elapsed().as_secs_f64(),
    })
}

/// The three methods at one Ω.
fn validate_point(
    cfg: &ValidationConfig,
    omega: f64,
    inner: &IntegrationSettings,
    with_coulomb: bool,
) -> Result<ValidationPoint> {
    let p = &cfg.params;
    let sys = p.system;
    let t = std::time::Instant::now();
    let (sol, _how) = solve_mhbm(p, omega, &cfg.settings)?;
    let mhbm_summary = sol
        .converged()
        .then(|| Summary::from_coeffs(p, omega, &cfg.settings, &sol.coeffs));
    let mhbm = MethodOutcome {
        method: "mhbm".into(),
        status: if sol.converged() {
            "converged".into()
        } else {
            format!("not-converged ({})", sol.reason.as_str())
        },
        summary: mhbm_summary.clone(),
        work: sol.iterations,
        steps: 0,
        events_per_period: 0,
        difference: 0.0,
        elapsed_s: t.elapsed().as_secs_f64(),
    };
    let initial = if sol.converged() {
        Initial::State(state_from_coeffs(p, omega, &cfg.settings, &sol.coeffs))
    } else {
        Initial::Rest
    };
    let smooth_ss = steady_state(p, omega, &cfg.settings, Method::Smooth, &initial, inner)?;
    let smooth_label = if p.has_exact_friction() {
        Method::Coulomb.label(sys)
    } else {
        Method::Smooth.label(sys)
    };
    let smooth = MethodOutcome::from_steady(&smooth_ss, smooth_label);
    let coulomb = if with_coulomb {
        let c = steady_state(p, omega, &cfg.settings, Method::Coulomb, &initial, inner)?;
        Some(MethodOutcome::from_steady(&c, "coulomb"))
    } else {
        None
    };
    let mhbm_vs_smooth = match (&mhbm.summary, &smooth.summary) {
        (Some(a), Some(b)) => Some(Comparison::new(a, b)),
        _ => None,
    };
    let coulomb_vs_smooth = match (
        coulomb.as_ref().and_then(|c| c.summary.as_ref()),
        &smooth.summary,
    ) {
        (Some(a), Some(b)) => Some(Comparison::new(a, b)),
        _ => None,
    };
    let verdict = match &mhbm_vs_smooth {
        None => Verdict::Undecided,
        Some(c) if c.within(&cfg.limits) => Verdict::Agree,
        Some(_) => Verdict::Disagree,
    };
    Ok(ValidationPoint {
        omega,
        mhbm,
        smooth,
        coulomb,
        mhbm_vs_smooth,
        coulomb_vs_smooth,
        verdict,
    })
}

fn pct(d: &Option<Comparison>, f: fn(&Comparison) -> f64) -> String {
    match d {
        Some(c) => format!("{:.3} %", 100.0 * f(c)),
        None => "–".into(),
    }
}

fn val(s: &Option<Summary>, f: fn(&Summary) -> f64) -> String {
    match s {
        Some(s) => format!("{:.6}", f(s)),
        None => "–".into(),
    }
}

impl ValidationReport {
    /// The verdict table as markdown (validate.md).
    pub fn to_markdown(&self) -> String {
        let c = &self.config;
        let p = &c.params;
        let l = &c.limits;
        let mut s = String::new();
        s.push_str("# stickslip validate: MHBM against time integration\n\n");
        s.push_str(&format!(
            "system {}, friction {}, I1 = {}, zeta = {}, Tm = {}, Tp = {}, sigma = {}; nh = {}, N = {}\n\n",
            p.system.as_str(), p.friction.as_str(), p.i1, p.zeta, p.tm, p.tp, p.sigma,
            c.settings.harmonics, c.settings.samples
        ));
        s.push_str(&format!(
            "Integrations: DOPRI5 rtol = {:e}, atol = {:e}; steady when successive periods differ by <= {:e} \
             (relative to each signal's peak) after {} transient periods, within {} periods; started from the MHBM \
             solution at tau = 0 (rest where it did not converge).\n\n",
            c.integration.rtol, c.integration.atol, c.integration.period_tol,
            c.integration.transient_periods, c.integration.max_periods
        ));
        // The reference: the event-driven integration where the case's law is exact Coulomb
        // (`steady_state`), the smoothed law's DOPRI5 otherwise.
        let (reference, extra) = if c.params.has_exact_friction() {
            ("coulomb", "")
        } else {
            (
                "tanh",
                " Exact Coulomb against `tanh` is information (the effect of sigma), not a criterion.",
            )
        };
        s.push_str(&format!(
            "Verdict: MHBM against the `{reference}` integration of the same equations, limits d1p_max {} %, d1p_min {} %, \
             d2_rms {} %, d2_max {} %. Extrema are compared relative to the peak |signal|, d2_rms relative to itself.{extra}\n\n",
            100.0 * l.d1p_max, 100.0 * l.d1p_min, 100.0 * l.d2_rms, 100.0 * l.d2_max
        ));
        s.push_str(&format!(
            "**{} agree, {} disagree, {} undecided** ({:.2} s)\n\n",
            self.agree, self.disagree, self.undecided, self.elapsed_s
        ));
        s.push_str(&format!(
            "| Omega | verdict | MHBM | {reference} | d1p_max | d1p_min | d2_rms | d2_max |\n"
        ));
        s.push_str("|---|---|---|---|---|---|---|---|\n");
        for q in &self.points {
            s.push_str(&format!(
                "| {} | {} | {} | {} | {} | {} | {} | {} |\n",
                q.omega,
                q.verdict.as_str(),
                q.mhbm.status,
                q.smooth.status,
                pct(&q.mhbm_vs_smooth, |c| c.d1p_max.relative),
                pct(&q.mhbm_vs_smooth, |c| c.d1p_min.relative),
                pct(&q.mhbm_vs_smooth, |c| c.d2_rms.relative),
                pct(&q.mhbm_vs_smooth, |c| c.d2_max.relative),
            ));
        }
        if self.points.iter().any(|q| q.coulomb.is_some()) {
            s.push_str("\n## Exact Coulomb against tanh (information)\n\n");
            s.push_str(
                "Where the motion sticks, the tanh law creeps (|d1p| below atanh(0.99)/sigma) while exact Coulomb holds \
                 d1p = 0: there the d1p differences measure that creep.\n\n",
            );
            s.push_str(
                "| Omega | coulomb | events/period | d1p_max | d1p_min | d2_rms | d2_max |\n",
            );
            s.push_str("|---|---|---|---|---|---|---|\n");
            for q in &self.points {
                if let Some(cq) = &q.coulomb {
                    s.push_str(&format!(
                        "| {} | {} | {} | {} | {} | {} | {} |\n",
                        q.omega,
                        cq.status,
                        cq.events_per_period,
                        pct(&q.coulomb_vs_smooth, |c| c.d1p_max.relative),
                        pct(&q.coulomb_vs_smooth, |c| c.d1p_min.relative),
                        pct(&q.coulomb_vs_smooth, |c| c.d2_rms.relative),
                        pct(&q.coulomb_vs_smooth, |c| c.d2_max.relative),
                    ));
                }
            }
        }
        s.push_str("\n## Values\n\n");
        s.push_str("| Omega | method | status | d1p_max | d1p_min | d2_rms | d2_max | stick_fraction | periods/iterations | steps | seconds |\n");
        s.push_str("|---|---|---|---|---|---|---|---|---|---|---|\n");
        for q in &self.points {
            for m in std::iter::once(&q.mhbm)
                .chain(std::iter::once(&q.smooth))
                .chain(q.coulomb.iter())
            {
                s.push_str(&format!(
                    "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {:.3} |\n",
                    q.omega,
                    m.method,
                    m.status,
                    val(&m.summary, |s| s.d1p_max),
                    val(&m.summary, |s| s.d1p_min),
                    val(&m.summary, |s| s.d2_rms),
                    val(&m.summary, |s| s.d2_max),
                    val(&m.summary, |s| s.stick_fraction),
                    m.work,
                    m.steps,
                    m.elapsed_s
                ));
            }
        }
        s
    }
}
