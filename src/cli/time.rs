//! `stickslip time`: time histories at one Ω by the MHBM, the smoothed-law integration and
//! exact Coulomb, as DIR/time.csv (tau,method,excitation,d1p,tf,d2) and DIR/time.json.

use super::case::{caption, Problem, ProblemArgs};
use clap::Args;
use std::path::PathBuf;
use stickslip::error::{Error, InvalidInput, Result};
use stickslip::integrate::time_report::{time_histories, TimeRequest};
use stickslip::integrate::{self, Initial, IntegrationSettings, Method};
use stickslip::observe::{Observer, Task};
use stickslip::params::System;
use stickslip::results::write::{write_atomic, write_json};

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
    /// Output folder: DIR/time.csv, DIR/time.json, DIR/time.png (or .svg, .pdf: the methods overlaid)
    #[arg(long)]
    pub out: PathBuf,
    /// Skip time.png
    #[arg(long = "no-plots")]
    pub no_plots: bool,
    #[command(flatten)]
    pub figure: super::figure::FigureArgs,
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

/// Runs the time command.
pub fn run(args: &TimeArgs) -> Result<()> {
    // The figure flags are checked before any work, like the others.
    let figure = args.figure.options()?;
    let (omega, problem) = single_omega(&args.problem)?;
    if problem.params.system == stickslip::params::System::Driveline {
        return run_driveline(args, omega, &problem);
    }
    let (p, s) = (problem.params, problem.settings);
    if args.periods == 0 || args.periods > 10_000 {
        return Err(
            InvalidInput::new("periods", args.periods, "an integer from 1 to 10000").into(),
        );
    }
    let cfg = args.integration.settings(args.periods)?;
    let initial = args.integration.initial()?;
    let (use_mhbm, mut use_smooth, mut use_coulomb) = parse_methods(&args.methods, p.system)?;
    if p.has_exact_friction() {
        // The case's law is exact: its integration is the event-driven one, written once.
        use_coulomb |= use_smooth;
        use_smooth = false;
    }
    for m in [Method::Smooth, Method::Coulomb] {
        if (m == Method::Smooth && use_smooth) || (m == Method::Coulomb && use_coulomb) {
            integrate::steady::check_inputs(&p, omega, &s, m, &cfg)?;
        }
    }
    let out = stickslip::results::outdir::OutDir::open(&args.out)?;
    let quiet = args.integration.quiet;
    if !quiet {
        eprintln!(
            "time: {} | Omega {omega} | {} period(s)",
            caption(&p, &s),
            args.periods
        );
    }
    let request = TimeRequest {
        params: p.clone(),
        settings: s,
        omega,
        periods: args.periods,
        mhbm: use_mhbm,
        smooth: use_smooth,
        coulomb: use_coulomb,
        initial,
        integration: cfg,
        caption: caption(&p, &s),
        case: problem.case.clone(),
    };
    let histories = time_histories(&request, &Messages::new(quiet))?;
    let csv = &histories.csv;
    write_atomic(&out.staging().join("time.csv"), csv.as_bytes())?;
    write_json(&out.staging().join("time.json"), &histories.report)?;
    if !args.no_plots && !histories.has_rows() {
        if !quiet {
            eprintln!("time: no method produced a time history: time.png not drawn");
        }
    } else if !args.no_plots {
        // Kind 4 from the csv text just written, so the picture is the file's data: one panel
        // each for T_e, δ1', T_f and δ2 against τ, one line per method.
        let table = stickslip::results::write::Table::parse(csv).map_err(|m| Error::Render {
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
        stickslip::render::time_history::render(
            &figure.file(out.staging(), "time"),
            &data,
            &title,
        )?;
    }
    out.commit(&[])?;
    if !quiet {
        eprintln!("time: wrote {}", args.out.join("time.csv").display());
    }
    Ok(())
}

/// What `time` says on stderr: the library's notes and warnings as `time: ...` lines (none
/// with --quiet), and its progress bars.
struct Messages {
    quiet: bool,
    bars: super::progress::Bars,
}

impl Messages {
    fn new(quiet: bool) -> Messages {
        Messages {
            quiet,
            bars: super::progress::Bars::new(),
        }
    }
}

impl Observer for Messages {
    fn start(&self, task: &Task) {
        self.bars.start(task);
    }
    fn advance(&self, units: u64, message: &str) {
        self.bars.advance(units, message);
    }
    fn finish(&self) {
        self.bars.finish();
    }
    fn note(&self, message: &str) {
        if !self.quiet {
            eprintln!("time: {message}");
        }
    }
    fn warning(&self, message: &str) {
        self.note(message);
    }
}

/// `time` on a driveline: one period of every element by the MHBM, by a DOPRI5
/// integration of the whole network from the MHBM state and by its event-driven
/// exact-Coulomb integration from the same state (where that succeeds), in time.csv (`tau,method`, then
/// `NAME.slip`, `NAME.torque` per clutch and `NAME.twist` per spring) and time.json.
fn run_driveline(args: &TimeArgs, omega: f64, problem: &Problem) -> Result<()> {
    if !(omega.is_finite() && omega > 0.0) {
        return Err(InvalidInput::new("omega", omega, "a finite number > 0").into());
    }
    integrate::steady::check_integration_omega_scaled(
        omega,
        integrate::steady::frequency_scale(&problem.params),
    )?;
    let cfg = stickslip::integrate::network::NetworkIntegration::default();
    cfg.validate()?;
    let out = stickslip::results::outdir::OutDir::open(&args.out)?;
    let quiet = args.integration.quiet;
    let caption = problem.caption();
    if !quiet {
        eprintln!(
            "time: {caption} | Omega {omega} | MHBM, DOPRI5 and exact Coulomb of the whole network"
        );
    }
    let (cmp, hbm, run) = stickslip::integrate::network_report::compare_at(
        &problem.params,
        omega,
        &problem.settings,
        &cfg,
        &Default::default(),
    )?;
    // The exact-Coulomb integration from the same start, beside the two smooth ones.
    let (coulomb, coulomb_period) = stickslip::integrate::network_report::coulomb_reference(
        &problem.params,
        omega,
        &problem.settings,
        stickslip::integrate::NetworkStart::State(run.initial_state.clone()),
        &cfg,
    )?;
    let mut periods = vec![("mhbm", &hbm), ("dopri5", &run.period)];
    if let Some(p) = &coulomb_period {
        periods.push(("coulomb", p));
    }
    let csv = stickslip::integrate::network_report::time_csv(&problem.params, omega, &periods);
    write_atomic(&out.staging().join("time.csv"), csv.as_bytes())?;
    stickslip::results::write::write_json(
        &out.staging().join("time.json"),
        &serde_json::json!({
            "program": "stickslip",
            "version": env!("CARGO_PKG_VERSION"),
            "system": "driveline",
            "caption": caption,
            "case": problem.case,
            "omega": omega,
            "settings": problem.settings,
            "integration": cfg,
            "mhbm_converged": cmp.mhbm_converged,
            "periodic": run.periodic,
            "periods": run.periods,
            "difference": run.difference,
            "mean_speeds": run.mean_speeds,
            "comparison": cmp,
            "coulomb": coulomb,
        }),
    )?;
    out.commit(&[])?;
    if !quiet {
        eprintln!(
            "time: MHBM {} | DOPRI5 {} after {} periods -> {}",
            if cmp.mhbm_converged {
                "converged"
            } else {
                "did not converge"
            },
            if run.periodic {
                "periodic"
            } else {
                "not periodic"
            },
            run.periods,
            args.out.display()
        );
        match &coulomb.error {
            None => eprintln!(
                "time: exact Coulomb {} after {} periods, {} events per period",
                if coulomb.periodic {
                    "periodic"
                } else {
                    "not periodic"
                },
                coulomb.periods,
                coulomb.events_per_period
            ),
            Some(e) => eprintln!("time: exact Coulomb failed (no coulomb rows): {e}"),
        }
    }
    Ok(())
}
