//! `stickslip time`: time histories at one Ω by the MHBM, the smoothed-law integration and
//! exact Coulomb, as DIR/time.csv (tau,method,excitation,d1p,tf,d2) and DIR/time.json.

use super::case::{caption, Problem, ProblemArgs};
use clap::Args;
use serde::Serialize;
use std::f64::consts::TAU;
use std::path::PathBuf;
use stickslip::error::{Error, InvalidInput, Result};
use stickslip::integrate::{
    self, solve_mhbm, steady_state_observed, Initial, IntegrationSettings, Method, Periodicity,
    SteadyState,
};
use stickslip::params::System;
use stickslip::results::write::{num, write_atomic, write_json};
use stickslip::results::{Summary, Waveforms};

/// The integration flags shared by `time` and `validate`.
#[derive(Debug, Clone, Args)]
pub struct IntegrationArgs {
    /// DOPRI5 relative tolerance
    #[arg(long, default_value = "1e-9", allow_hyphen_values = true)]
    pub rtol: f64,
    /// DOPRI5 absolute tolerance
    #[arg(long, default_value = "1e-11", allow_hyphen_values = true)]
    pub atol: f64,
    /// Steady state: largest relative difference between successive periods
    #[arg(
        long = "period-tol",
        default_value = "1e-6",
        allow_hyphen_values = true
    )]
    pub period_tol: f64,
    /// Periods integrated before the first comparison
    #[arg(long = "transient-periods", default_value_t = 2)]
    pub transient_periods: usize,
    /// No steady state within this many periods: reported as not periodic
    #[arg(long = "max-periods", default_value_t = 20_000)]
    pub max_periods: usize,
    /// Initial conditions at tau = 0: mhbm (the harmonic-balance solution) or rest
    #[arg(long, default_value = "mhbm")]
    pub initial: String,
    /// No progress output
    #[arg(long)]
    pub quiet: bool,
}

impl IntegrationArgs {
    pub fn settings(
        &self,
        record_periods: usize,
    ) -> std::result::Result<IntegrationSettings, InvalidInput> {
        let s = IntegrationSettings {
            rtol: self.rtol,
            atol: self.atol,
            period_tol: self.period_tol,
            transient_periods: self.transient_periods,
            max_periods: self.max_periods,
            record_periods,
            progress: !self.quiet,
        };
        s.validate()?;
        Ok(s)
    }

    pub fn initial(&self) -> std::result::Result<Initial, InvalidInput> {
        match self.initial.as_str() {
            "mhbm" => Ok(Initial::Mhbm),
            "rest" => Ok(Initial::Rest),
            other => Err(InvalidInput::new("initial", other, "one of mhbm, rest")),
        }
    }
}

#[derive(Debug, Clone, Args)]
pub struct TimeArgs {
    /// The problem; --omega is one excitation frequency Ω > 0 here
    #[command(flatten)]
    pub problem: ProblemArgs,
    #[command(flatten)]
    pub integration: IntegrationArgs,
    /// K, the number of steady-state periods written
    #[arg(long, default_value_t = 1)]
    pub periods: usize,
    /// Which methods, comma-separated: mhbm, tanh (the case's smoothed law), coulomb (exact);
    /// auto = all that apply to the system
    #[arg(long, default_value = "auto")]
    pub methods: String,
    /// Output folder: DIR/time.csv, DIR/time.json, DIR/time.png (the methods overlaid)
    #[arg(long)]
    pub out: PathBuf,
    /// Skip time.png
    #[arg(long = "no-plots")]
    pub no_plots: bool,
}

/// One method's entry in time.json.
#[derive(Debug, Clone, Serialize)]
pub struct MethodReport {
    pub method: String,
    /// converged / not-converged (MHBM); periodic / not-periodic / subharmonic-K (integrations).
    pub status: String,
    /// The sweep.csv columns (absent where not converged or not periodic).
    pub summary: Option<Summary>,
    pub detail: serde_json::Value,
}

/// time.json.
#[derive(Debug, Clone, Serialize)]
pub struct TimeReport {
    pub program: &'static str,
    pub version: &'static str,
    pub caption: String,
    pub case: Option<PathBuf>,
    pub params: stickslip::params::Params,
    pub settings: stickslip::params::HbmSettings,
    pub omega: f64,
    pub period: f64,
    pub periods_written: usize,
    pub integration: IntegrationSettings,
    pub methods: Vec<MethodReport>,
    pub columns: Vec<&'static str>,
}

/// A single Ω from `--omega` (or a one-entry `omega_list` in the case), and the problem without it.
fn single_omega(problem: &ProblemArgs) -> Result<(f64, Problem)> {
    let mut p = problem.clone();
    let flag = p.omega.take();
    let resolved = p.resolve()?;
    let omega = match flag {
        Some(s) => s.trim().parse::<f64>().map_err(|_| {
            InvalidInput::new(
                "omega",
                &s,
                "one excitation frequency, a number > 0 (e.g. --omega 0.5)",
            )
        })?,
        None => match resolved.omega_list.as_slice() {
            [w] => *w,
            _ => {
                return Err(InvalidInput::new(
                    "omega",
                    "missing",
                    "--omega OMEGA (or a case with a one-entry omega_list)",
                )
                .into())
            }
        },
    };
    if !(omega.is_finite() && omega > 0.0) {
        return Err(InvalidInput::new("omega", omega, "a finite number > 0").into());
    }
    Ok((omega, resolved))
}

/// Parses `--methods`.
fn parse_methods(s: &str, system: System) -> std::result::Result<(bool, bool, bool), InvalidInput> {
    if s.trim() == "auto" {
        return Ok((true, true, integrate::models::Coulomb::supports(system)));
    }
    let (mut m, mut t, mut c) = (false, false, false);
    for part in s.split(',').map(str::trim).filter(|x| !x.is_empty()) {
        match part {
            "mhbm" => m = true,
            "tanh" | "rk45" => t = true,
            "coulomb" => {
                if !integrate::models::Coulomb::supports(system) {
                    return Err(InvalidInput::new(
                        "methods",
                        s,
                        format!(
                            "mhbm, tanh/rk45 (exact Coulomb exists for torsional, simplified, den-hartog, not {})",
                            system.as_str()
                        ),
                    ));
                }
                c = true
            }
            _ => {
                return Err(InvalidInput::new(
                    "methods",
                    s,
                    "a comma-separated list of mhbm, tanh, coulomb",
                ))
            }
        }
    }
    if !(m || t || c) {
        return Err(InvalidInput::new(
            "methods",
            s,
            "at least one of mhbm, tanh, coulomb",
        ));
    }
    Ok((m, t, c))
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

/// Runs the time command.
pub fn run(args: &TimeArgs) -> Result<()> {
    let (omega, problem) = single_omega(&args.problem)?;
    let (p, s) = (problem.params, problem.settings);
    if args.periods == 0 || args.periods > 10_000 {
        return Err(
            InvalidInput::new("periods", args.periods, "an integer from 1 to 10000").into(),
        );
    }
    let cfg = args.integration.settings(args.periods)?;
    let initial = args.integration.initial()?;
    let (use_mhbm, use_smooth, use_coulomb) = parse_methods(&args.methods, p.system)?;
    for m in [Method::Smooth, Method::Coulomb] {
        if (m == Method::Smooth && use_smooth) || (m == Method::Coulomb && use_coulomb) {
            integrate::steady::check_inputs(&p, omega, &s, m, &cfg)?;
        }
    }
    std::fs::create_dir_all(&args.out).map_err(|e| Error::io(&args.out, e))?;
    let quiet = args.integration.quiet;
    if !quiet {
        eprintln!(
            "time: {} | Omega {omega} | {} period(s)",
            caption(&p, &s),
            args.periods
        );
    }
    let period = TAU / omega;
    let n = s.samples;
    let mut csv = String::from("tau,method,excitation,d1p,tf,d2\n");
    let mut reports = Vec::new();
    // The MHBM once, reused as the integrations' start.
    let mhbm = if use_mhbm || initial == Initial::Mhbm {
        Some(solve_mhbm(&p, omega, &s)?)
    } else {
        None
    };
    let start = match (&initial, &mhbm) {
        (Initial::Mhbm, Some((sol, _))) if sol.converged() => {
            Initial::State(integrate::state_from_coeffs(&p, omega, &s, &sol.coeffs))
        }
        (Initial::Mhbm, _) => {
            if !quiet {
                eprintln!("time: the MHBM did not converge at Omega = {omega}: the integrations start from rest");
            }
            Initial::Rest
        }
        (other, _) => other.clone(),
    };
    if use_mhbm {
        let (sol, how) = mhbm.as_ref().expect("solved above");
        if sol.converged() {
            let w = Waveforms::from_coeffs(&p, omega, &s, &sol.coeffs);
            for k in 0..args.periods {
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
        } else if !quiet {
            eprintln!(
                "time: MHBM not converged at Omega = {omega} ({}): not written",
                sol.reason.as_str()
            );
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
        let r = steady_state_observed(
            &p,
            omega,
            &s,
            m,
            &start,
            &cfg,
            &super::progress::Bars::new(),
        )?;
        let status = status_of(&r);
        // A trajectory that is not periodic is written under a label that says so, never as a
        // steady state.
        let label = if r.is_periodic() {
            m.label(p.system).to_string()
        } else {
            if !quiet {
                eprintln!(
                    "time: {} integration at Omega = {omega} is {status} after {} periods: the last {} period(s) are written as `{}-{status}`",
                    m.label(p.system), r.periods, r.history.len(), m.label(p.system)
                );
            }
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
        if !quiet {
            eprintln!(
                "time: {} {status}: {} periods, {} steps ({} per period), {} rejected, {} events per period, {:.3} s",
                m.label(p.system), r.periods, r.stats.accepted, r.steps_per_period, r.stats.rejected, r.events_per_period, r.elapsed_s
            );
        }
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
    write_atomic(&args.out.join("time.csv"), csv.as_bytes())?;
    let report = TimeReport {
        program: "stickslip time",
        version: env!("CARGO_PKG_VERSION"),
        caption: caption(&p, &s),
        case: problem.case.clone(),
        params: p,
        settings: s,
        omega,
        period,
        periods_written: args.periods,
        integration: cfg,
        methods: reports,
        columns: vec!["tau", "method", "excitation", "d1p", "tf", "d2"],
    };
    write_json(&args.out.join("time.json"), &report)?;
    if !args.no_plots && csv.lines().count() <= 1 {
        if !quiet {
            eprintln!("time: no method produced a time history: time.png not drawn");
        }
    } else if !args.no_plots {
        // Kind 4 from the csv text just written, so the picture is the file's data: one panel
        // each for T_e, δ1', T_f and δ2 against τ, one line per method.
        let table = stickslip::results::write::Table::parse(&csv).map_err(|m| Error::Render {
            path: "time.csv".into(),
            message: m,
        })?;
        let mut data = stickslip::render::TimeHistoryData::from_table(
            &table,
            std::path::Path::new("time.csv"),
        )?;
        data.omega = Some(omega);
        let title = format!(
            "{}, Ω = {}",
            stickslip::render::style::params_title(&p, s.harmonics),
            stickslip::render::style::g(omega)
        );
        stickslip::render::time_history::render(&args.out.join("time.png"), &data, &title)?;
    }
    if !quiet {
        eprintln!("time: wrote {}", args.out.join("time.csv").display());
    }
    Ok(())
}
