//! `stickslip validate`: the MHBM against the smoothed-law integration against exact Coulomb at
//! a list of Ω, as a verdict table in DIR/validate.md and DIR/validate.json.

use super::case::ProblemArgs;
use super::time::IntegrationArgs;
use clap::Args;
use std::path::PathBuf;
use stickslip::error::{Error, InvalidInput, Result};
use stickslip::integrate::validate::Limits;
use stickslip::integrate::ValidationConfig;
use stickslip::params::OmegaRange;
use stickslip::results::write::{write_atomic, write_json};

#[derive(Debug, Clone, Args)]
pub struct ValidateArgs {
    /// The problem; --omega is a comma-separated list (0.25,0.32,0.5) or START:STOP:STEP here
    #[command(flatten)]
    pub problem: ProblemArgs,
    #[command(flatten)]
    pub integration: IntegrationArgs,
    /// Leave out exact Coulomb
    #[arg(long = "no-coulomb")]
    pub no_coulomb: bool,
    /// Exit with status 1 if any point disagrees (after writing the report)
    #[arg(long)]
    pub strict: bool,
    /// Output folder: DIR/validate.md, DIR/validate.json
    #[arg(long)]
    pub out: PathBuf,
}

/// `--omega` as a list or a range; else the case's omega_list; else its grid.
fn omegas(
    flag: Option<&str>,
    list: &[f64],
    range: Option<OmegaRange>,
    params: &stickslip::params::Params,
) -> Result<Vec<f64>> {
    let list = omega_list(flag, list, range)?;
    let scale = stickslip::integrate::steady::frequency_scale(params);
    for &w in &list {
        stickslip::integrate::steady::check_integration_omega_scaled(w, scale)?;
    }
    Ok(list)
}

/// The Ω of [`omegas`], before the bounds of a time integration are checked.
fn omega_list(flag: Option<&str>, list: &[f64], range: Option<OmegaRange>) -> Result<Vec<f64>> {
    if let Some(s) = flag {
        if s.contains(':') {
            return Ok(OmegaRange::parse("omega", s)?.points());
        }
        let mut v = Vec::new();
        for part in s.split(',').map(str::trim).filter(|p| !p.is_empty()) {
            let w: f64 = part.parse().map_err(|_| {
                InvalidInput::new(
                    "omega",
                    s,
                    "a comma-separated list of numbers > 0, or START:STOP:STEP",
                )
            })?;
            if !(w.is_finite() && w > 0.0) {
                return Err(InvalidInput::new("omega", w, "every Omega finite and > 0").into());
            }
            v.push(w);
        }
        if v.is_empty() {
            return Err(InvalidInput::new("omega", s, "at least one Omega > 0").into());
        }
        return Ok(v);
    }
    if !list.is_empty() {
        return Ok(list.to_vec());
    }
    if let Some(r) = range {
        return Ok(r.points());
    }
    Err(InvalidInput::new(
        "omega",
        "missing",
        "--omega LIST (e.g. 0.25,0.32,0.5) or omega_list in the case file",
    )
    .into())
}

/// Runs the validate command.
pub fn run(args: &ValidateArgs) -> Result<()> {
    let mut pa = args.problem.clone();
    let flag = pa.omega.take();
    let problem = pa.resolve()?;
    if problem.params.system == stickslip::params::System::Driveline {
        return run_driveline(args, flag.as_deref(), &problem);
    }
    let list = omegas(
        flag.as_deref(),
        &problem.omega_list,
        problem.range,
        &problem.params,
    )?;
    if list.len() > 1000 {
        return Err(
            InvalidInput::new("omega", list.len(), "at most 1000 points to validate").into(),
        );
    }
    let integration = args.integration.settings(1)?;
    let initial = args.integration.initial()?;
    if initial != stickslip::integrate::Initial::Mhbm {
        return Err(InvalidInput::new(
            "initial",
            &args.integration.initial,
            "mhbm for validate (each integration starts on the MHBM solution it checks)",
        )
        .into());
    }
    let cfg = ValidationConfig {
        params: problem.params.clone(),
        settings: problem.settings,
        omegas: list,
        integration,
        coulomb: !args.no_coulomb,
        limits: Limits::default(),
    };
    // Every Ω and setting is checked inside `validate` before the first point is computed;
    // the folder is created only after that succeeds, so check here first as well.
    for &w in &cfg.omegas {
        stickslip::integrate::steady::check_inputs(
            &cfg.params,
            w,
            &cfg.settings,
            stickslip::integrate::Method::Smooth,
            &cfg.integration,
        )?;
    }
    let out = stickslip::results::outdir::OutDir::open(&args.out)?;
    if !args.integration.quiet {
        eprintln!(
            "validate: {} | {} Omega value(s)",
            problem.caption(),
            cfg.omegas.len()
        );
    }
    let report = stickslip::integrate::validate_observed(&cfg, &super::progress::Bars::new())?;
    let md = report.to_markdown();
    write_atomic(&out.staging().join("validate.md"), md.as_bytes())?;
    write_json(&out.staging().join("validate.json"), &report)?;
    out.commit(&[])?;
    if !args.integration.quiet {
        eprintln!(
            "validate: {} agree, {} disagree, {} undecided; wrote {}",
            report.agree,
            report.disagree,
            report.undecided,
            args.out.join("validate.md").display()
        );
    }
    if args.strict && report.disagree > 0 {
        return Err(Error::ValidationDisagrees {
            disagree: report.disagree,
            points: report.points.len(),
            report: args.out.join("validate.md").display().to_string(),
        });
    }
    Ok(())
}

/// `validate` on a driveline: the MHBM against a DOPRI5 integration of the whole network at
/// every Ω, element by element, with the exact-Coulomb integration as an informational extra
/// reference (validate.md, validate.json); errs with
/// [`Error::ValidationDisagrees`] after writing them where a point disagrees.
fn run_driveline(
    args: &ValidateArgs,
    flag: Option<&str>,
    problem: &stickslip::case::Problem,
) -> Result<()> {
    let list = omegas(flag, &problem.omega_list, problem.range, &problem.params)?;
    if list.len() > 1000 {
        return Err(
            InvalidInput::new("omega", list.len(), "at most 1000 points to validate").into(),
        );
    }
    let cfg = stickslip::integrate::network::NetworkIntegration::default();
    cfg.validate()?;
    let out = stickslip::results::outdir::OutDir::open(&args.out)?;
    let v = stickslip::integrate::network_report::validate_network(
        &problem.params,
        &list,
        &problem.settings,
        &cfg,
        &Default::default(),
    )?;
    let md = v.markdown(&problem.caption());
    stickslip::results::write::write_atomic(&out.staging().join("validate.md"), md.as_bytes())?;
    stickslip::results::write::write_json(&out.staging().join("validate.json"), &v)?;
    out.commit(&[])?;
    let bad = v.disagreeing();
    eprintln!(
        "validate: {} of {} points agree -> {}",
        list.len() - bad,
        list.len(),
        args.out.display()
    );
    if bad > 0 {
        return Err(Error::ValidationDisagrees {
            disagree: bad,
            points: list.len(),
            report: args.out.join("validate.md").display().to_string(),
        });
    }
    Ok(())
}
