//! Time histories at one Ω, as `stickslip time` writes them: the MHBM's periodic solution,
//! the smoothed-law integration and the exact-Coulomb one, in one long table (time.csv:
//! tau,method,excitation,d1p,tf,d2) and a report (time.json).
//!
//! The integrations start from the MHBM solution, from rest or from a given state; a
//! trajectory that is not periodic is written under a label that says so (`tanh-not-periodic`,
//! `tanh-subharmonic-2`), never as a steady state. What is worth saying about the run goes to
//! the observer ([`Observer::note`], [`Observer::warning`]).

use super::steady::{solve_mhbm, state_from_coeffs, steady_state_observed, Initial, SteadyState};
use super::{IntegrationSettings, Method, Periodicity};
use crate::error::Result;
use crate::observe::Observer;
use crate::params::{HbmSettings, Params};
use crate::results::write::num;
use crate::results::{Summary, Waveforms};
use serde::Serialize;
use std::f64::consts::TAU;
use std::path::PathBuf;

/// One method's entry in time.json.
#[derive(Debug, Clone, Serialize)]
pub struct MethodReport {
    /// `mhbm`, or the integration's label (`tanh`, `coulomb`, ...).
    pub method: String,
    /// converged / not-converged (MHBM); periodic / not-periodic / subharmonic-K (integrations).
    pub status: String,
    /// The sweep.csv columns (absent where not converged or not periodic).
    pub summary: Option<Summary>,
    /// The method's own figures (iterations and residual; periods, steps, events, timing).
    pub detail: serde_json::Value,
}

/// time.json.
#[derive(Debug, Clone, Serialize)]
pub struct TimeReport {
    /// `stickslip time`.
    pub program: &'static str,
    /// The crate's version.
    pub version: &'static str,
    /// The problem in words.
    pub caption: String,
    /// The case file, where there is one.
    pub case: Option<PathBuf>,
    /// The problem.
    pub params: Params,
    /// nh, N and Newton's settings.
    pub settings: HbmSettings,
    /// Ω, eq. (2i).
    pub omega: f64,
    /// The period 2π/Ω.
    pub period: f64,
    /// Periods of the MHBM written.
    pub periods_written: usize,
    /// The integrations' settings.
    pub integration: IntegrationSettings,
    /// One entry per method, in the order of the csv.
    pub methods: Vec<MethodReport>,
    /// The time.csv header.
    pub columns: Vec<&'static str>,
}

/// What to integrate at one Ω.
#[derive(Debug, Clone)]
pub struct TimeRequest {
    /// The problem.
    pub params: Params,
    /// nh, N (the samples per period written for the MHBM) and Newton's settings.
    pub settings: HbmSettings,
    /// Ω, eq. (2i).
    pub omega: f64,
    /// Periods written for the MHBM (the integrations write their last recorded periods).
    pub periods: usize,
    /// Write the MHBM's periodic solution.
    pub mhbm: bool,
    /// Integrate the case's smoothed law (DOPRI5).
    pub smooth: bool,
    /// Integrate exact Coulomb friction (event-driven).
    pub coulomb: bool,
    /// Where the integrations start.
    pub initial: Initial,
    /// The integrations' tolerances and period limits.
    pub integration: IntegrationSettings,
    /// The problem in words, for the report.
    pub caption: String,
    /// The case file, where there is one.
    pub case: Option<PathBuf>,
}

/// The time histories and their report.
#[derive(Debug, Clone)]
pub struct TimeHistories {
    /// time.csv.
    pub csv: String,
    /// time.json.
    pub report: TimeReport,
}

impl TimeHistories {
    /// True where some method produced a time history (the csv has rows).
    pub fn has_rows(&self) -> bool {
        self.csv.lines().count() > 1
    }
}

/// Computes the time histories of `request` (see the module doc).
pub fn time_histories(request: &TimeRequest, observer: &dyn Observer) -> Result<TimeHistories> {
    let (p, s, omega) = (request.params.clone(), request.settings, request.omega);
    let (use_mhbm, use_smooth, use_coulomb) = (request.mhbm, request.smooth, request.coulomb);
    let initial = &request.initial;
    let cfg = request.integration;
    let period = TAU / omega;
    let n = s.samples;
    let mut csv = String::from("tau,method,excitation,d1p,tf,d2\n");
    let mut reports = Vec::new();
    // The MHBM once, reused as the integrations' start.
    let mhbm = if use_mhbm || *initial == Initial::Mhbm {
        Some(solve_mhbm(&p, omega, &s)?)
    } else {
        None
    };
    let start = match (initial, &mhbm) {
        (Initial::Mhbm, Some((sol, _))) if sol.converged() => {
            Initial::State(state_from_coeffs(&p, omega, &s, &sol.coeffs))
        }
        (Initial::Mhbm, _) => {
            observer.warning(&format!(
                "the MHBM did not converge at Omega = {omega}: the integrations start from rest"
            ));
            Initial::Rest
        }
        (other, _) => other.clone(),
    };
    if use_mhbm {
        let (sol, how) = mhbm.as_ref().expect("solved above");
        if sol.converged() {
            let w = Waveforms::from_coeffs(&p, omega, &s, &sol.coeffs);
            for k in 0..request.periods {
                let tau: Vec<f64> = (0..n)
                    .map(|j| (k as f64 + j as f64 / n as f64) * period)
                    .collect();
                push_rows(
                    &mut csv,
                    "mhbm",
                    0.0,
                    &tau,
                    &w.excitation,
                    &w.d1p,
                    &w.tf,
                    &w.d2,
                );
            }
        } else {
            observer.warning(&format!(
                "MHBM not converged at Omega = {omega} ({}): not written",
                sol.reason.as_str()
            ));
        }
        reports.push(MethodReport {
            method: "mhbm".into(),
            status: if sol.converged() {
                "converged".into()
            } else {
                format!("not-converged ({})", sol.reason.as_str())
            },
            summary: sol
                .converged()
                .then(|| Summary::from_coeffs(&p, omega, &s, &sol.coeffs)),
            detail: serde_json::json!({
                "iterations": sol.iterations,
                "residual": sol.residual,
                "start": how,
            }),
        });
    }
    let mut methods = Vec::new();
    if use_smooth {
        methods.push(Method::Smooth);
    }
    if use_coulomb {
        methods.push(Method::Coulomb);
    }
    for m in methods {
        let r = steady_state_observed(&p, omega, &s, m, &start, &cfg, observer)?;
        let status = status_of(&r);
        // A trajectory that is not periodic is written under a label that says so, never as a
        // steady state.
        let label = if r.is_periodic() {
            m.label(p.system).to_string()
        } else {
            observer.warning(&format!(
                "{} integration at Omega = {omega} is {status} after {} periods: the last {} period(s) are written as `{}-{status}`",
                m.label(p.system), r.periods, r.history.len(), m.label(p.system)
            ));
            format!("{}-{status}", m.label(p.system))
        };
        let tau0 = r.history.first().map(|h| h.tau[0]).unwrap_or(0.0);
        for h in &r.history {
            push_rows(
                &mut csv,
                &label,
                tau0,
                &h.tau,
                &h.excitation,
                &h.d1p,
                &h.tf,
                &h.d2,
            );
        }
        observer.note(&format!(
            "{} {status}: {} periods, {} steps ({} per period), {} rejected, {} events per period, {:.3} s",
            m.label(p.system), r.periods, r.stats.accepted, r.steps_per_period, r.stats.rejected, r.events_per_period, r.elapsed_s
        ));
        reports.push(MethodReport {
            method: m.label(p.system).into(),
            status,
            summary: r.summary.clone(),
            detail: serde_json::json!({
                "initial": r.initial,
                "initial_state": r.initial_state,
                "periods": r.periods,
                "difference": r.difference,
                "steps_per_period": r.steps_per_period,
                "events_per_period": r.events_per_period,
                "stats": r.stats,
                "elapsed_s": r.elapsed_s,
            }),
        });
    }
    let report = TimeReport {
        program: "stickslip time",
        version: env!("CARGO_PKG_VERSION"),
        caption: request.caption.clone(),
        case: request.case.clone(),
        params: p,
        settings: s,
        omega,
        period,
        periods_written: request.periods,
        integration: cfg,
        methods: reports,
        columns: vec!["tau", "method", "excitation", "d1p", "tf", "d2"],
    };
    Ok(TimeHistories { csv, report })
}

fn status_of(s: &SteadyState) -> String {
    match &s.periodicity {
        Periodicity::Periodic => "periodic".into(),
        Periodicity::NotPeriodic {
            subharmonic: Some(k),
            ..
        } => format!("subharmonic-{k}"),
        Periodicity::NotPeriodic { .. } => "not-periodic".into(),
    }
}

fn push_rows(
    out: &mut String,
    label: &str,
    tau0: f64,
    tau: &[f64],
    e: &[f64],
    d1p: &[f64],
    tf: &[f64],
    d2: &[f64],
) {
    for k in 0..tau.len() {
        out.push_str(&format!(
            "{},{label},{},{},{},{}\n",
            num(tau[k] - tau0),
            num(e[k]),
            num(d1p[k]),
            num(tf[k]),
            num(d2[k])
        ));
    }
}
