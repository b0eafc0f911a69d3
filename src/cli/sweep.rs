//! `stickslip sweep`: continuation in Ω, written as sweep.csv and sweep.json.

use super::case::{caption, BackendChoice, Problem, ProblemArgs};
use super::continuation::{self as cont, Continuation, ContinuationArgs};
use crate::analytic::{self, stick};
use crate::error::{InvalidInput, Result};
use crate::eval::BackendInfo;
use crate::params::System;
use crate::results::write::{num, result_columns, result_values, write_atomic, write_json};
use crate::results::Summary;
use crate::sweep::{StartInfo, SweepConfig, SweepResult};
use clap::Args;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::time::Instant;

#[derive(Debug, Clone, Args)]
pub struct SweepArgs {
    #[command(flatten)]
    pub problem: ProblemArgs,
    #[command(flatten)]
    pub continuation: ContinuationArgs,
    /// Output folder: DIR/sweep.csv, DIR/sweep.json (and the standard maps)
    #[arg(long)]
    pub out: PathBuf,
    /// Skip the standard maps next to the CSV
    #[arg(long = "no-plots")]
    pub no_plots: bool,
    /// No progress output
    #[arg(long)]
    pub quiet: bool,
    /// sequential; coarse-fine: a coarse continuation, then every point in batches; segments:
    /// the grid cut into segments that run on all cores (the sequential sweep's points to the
    /// Newton tolerance, CPU backend; a segment's first point reports the iterations of its
    /// own solve from the scout's guess)
    #[arg(long, value_enum, default_value_t)]
    pub strategy: super::strategy::StrategyArg,
}

/// A failed point, as listed in sweep.json.
#[derive(Debug, Clone, Serialize)]
pub struct FailedPoint {
    pub omega: f64,
    pub direction: String,
    pub reason: String,
    pub iterations: usize,
    pub residual: f64,
}

/// sweep.json.
#[derive(Debug, Clone, Serialize)]
pub struct SweepReport {
    pub program: &'static str,
    pub version: &'static str,
    pub title: Option<String>,
    pub caption: String,
    pub case: Option<PathBuf>,
    pub params: crate::params::Params,
    pub settings: crate::params::HbmSettings,
    pub omega: crate::params::OmegaRange,
    pub direction: crate::sweep::Direction,
    pub backend: BackendInfo,
    pub scales: Option<crate::model::units::Scales>,
    pub starts: Vec<StartInfo>,
    pub stick_boundary: Option<stick::StickBoundary>,
    /// Den Hartog: where the non-stop closed form holds on this grid.
    pub den_hartog_non_stop_intervals: Option<Vec<[f64; 2]>>,
    /// Linear variant: the means of eq. (6).
    pub linear_means: Option<[f64; 2]>,
    pub counts: Counts,
    pub failed: Vec<FailedPoint>,
    /// Where continuation broke off and the point was solved afresh: a fold or a jump between
    /// branches lies just before it (possible hysteresis; compare `--direction both`).
    pub restarts: Vec<Restart>,
    /// With a single-precision (device) backend: per point, the f32 ‖R‖ the device reached
    /// and the f64 ‖R‖ after the polish (`residual`, also in the csv).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub device_residuals: Vec<DeviceResidual>,
    /// Whether N resolves the smoothed friction reversal (see `results::summary::samples_per_reversal`).
    pub regularisation: Regularisation,
    pub timings: Timings,
    /// The csv columns, in order.
    pub columns: Vec<String>,
    /// arclength or grid.
    pub continuation: Continuation,
    /// Floquet multipliers of every point and the bifurcation labels (absent with --no-stability).
    pub stability: Option<cont::StabilityReport>,
    /// The curves of an arclength sweep: how each ended, steps taken and refused.
    pub arclength: Option<cont::ArclengthReport>,
    /// The peaks of d2_rms per branch and their classification (transitional at a stick-slip
    /// boundary of eq. 37, or resonant near Ω ≈ 1/n), as marked on rms.png.
    pub peaks: Option<crate::results::peaks::PeakReport>,
}

/// The sweep as the plots read it (from the csv text just written, so the plots, the peaks and
/// the file agree), with the stability labels of the report.
fn written_data(csv: &str, report: &SweepReport) -> Result<crate::render::SweepData> {
    let table =
        crate::results::write::Table::parse(csv).map_err(|m| crate::error::Error::Render {
            path: "sweep.csv".into(),
            message: m,
        })?;
    let mut d = crate::render::SweepData::from_table(&table, Path::new("sweep.csv"))?;
    if let Some(st) = &report.stability {
        d.labels = st
            .labels
            .iter()
            .map(crate::render::SpecialPoint::from_label)
            .collect();
    }
    Ok(d)
}

/// The peak list of sweep.json, found as the plots find them.
fn peak_report(
    d: &crate::render::SweepData,
    params: &crate::params::Params,
) -> Option<crate::results::peaks::PeakReport> {
    use crate::results::peaks::{branch_peaks, PeakReport, PeakSettings};
    let rms = d.column("d2_rms").ok()?;
    let ann = crate::render::Annotations::for_sweep(d, Some(params));
    let settings = PeakSettings::default();
    Some(PeakReport {
        quantity: "d2_rms".into(),
        branches: branch_peaks(
            &d.branches(),
            &d.omega,
            rms,
            &d.converged,
            &ann.boundaries,
            &settings,
        ),
        boundaries: ann.boundaries,
        settings,
    })
}

/// Fills in the peaks, writes sweep.json, then the standard maps unless `--no-plots`.
fn finish(args: &SweepArgs, problem: &Problem, csv: &str, report: &mut SweepReport) -> Result<()> {
    let data = written_data(csv, report)?;
    report.peaks = peak_report(&data, &problem.params);
    write_json(&args.out.join("sweep.json"), report)?;
    if !args.no_plots {
        crate::render::standard_maps(&args.out, &data, &problem.params)?;
    }
    Ok(())
}

#[derive(Debug, Clone, Serialize)]
pub struct Regularisation {
    /// The fewest samples across a friction reversal over all points (None: no reversal).
    pub min_samples_per_reversal: Option<f64>,
    /// Points where a reversal is narrower than one sample: lower σ or raise N there.
    pub under_resolved_points: usize,
    pub advice: Option<String>,
}

#[derive(Debug, Clone, Serialize)]
pub struct DeviceResidual {
    pub omega: f64,
    pub direction: String,
    /// ‖R‖ in f32 on the device.
    pub device_residual: f64,
    /// ‖R‖ in f64 after the polish.
    pub residual: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct Restart {
    pub omega: f64,
    pub direction: String,
}

#[derive(Debug, Clone, Serialize)]
pub struct Counts {
    pub points: usize,
    pub converged: usize,
    pub failed: usize,
    pub subdivided_steps: usize,
    pub newton_iterations: usize,
}

#[derive(Debug, Clone, Serialize)]
pub struct Timings {
    /// Wall time of the continuation (solves), seconds.
    pub solve_s: f64,
    /// Wall time of the result columns and the writing, seconds.
    pub output_s: f64,
    /// Solve time per point, µs.
    pub us_per_point: f64,
}

/// The CSV text of a sweep (header + one row per (direction, Ω)), and the resolution of the
/// friction reversals seen on the way.
pub fn sweep_csv(
    problem: &Problem,
    result: &SweepResult,
    stability: Option<&[Option<crate::stability::Stability>]>,
) -> (Vec<String>, String, Regularisation) {
    let law = crate::model::Law::of(&problem.params);
    let mut min_spr: Option<f64> = None;
    let mut under = 0;
    let mag = problem.params.system == System::DenHartog;
    let mut cols: Vec<String> = ["omega", "direction", "converged", "iterations", "residual"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    cols.extend(result_columns(problem.settings.harmonics, mag));
    cols.extend(["stable", "max_multiplier"].iter().map(|s| s.to_string()));
    let mut out = cols.join(",");
    out.push('\n');
    for (i, p) in result.points.iter().enumerate() {
        let wf = crate::results::Waveforms::from_coeffs(
            &problem.params,
            p.omega,
            &problem.settings,
            &p.solution.coeffs,
        );
        let s = Summary::from_waveforms(&problem.params, &wf);
        // The friction's argument is δ1' (torsional) or δ' (Den Hartog): the d1p samples.
        if let Some(spr) = crate::results::summary::samples_per_reversal(&wf.d1p, &law) {
            min_spr = Some(min_spr.map_or(spr, |m: f64| m.min(spr)));
            if spr < 1.0 {
                under += 1;
            }
        }
        let mut row = vec![
            num(p.omega),
            p.branch.as_str().to_string(),
            p.solution.converged().to_string(),
            p.solution.iterations.to_string(),
            num(p.solution.residual),
        ];
        row.extend(result_values(&s, mag));
        row.extend(cont::stability_cells(
            stability.and_then(|st| st[i].as_ref()),
        ));
        out.push_str(&row.join(","));
        out.push('\n');
    }
    let advice = (under > 0).then(|| {
        format!(
            "at {under} points the smoothed friction reversal is narrower than one of the N = {} \
             samples (sigma = {}): lower sigma in proportion to the slip velocity, or raise --samples",
            problem.settings.samples, problem.params.sigma
        )
    });
    (
        cols,
        out,
        Regularisation {
            min_samples_per_reversal: min_spr,
            under_resolved_points: under,
            advice,
        },
    )
}

/// Runs the sweep command.
pub fn run(args: &SweepArgs) -> Result<()> {
    let problem = args.problem.resolve()?;
    let range = problem.range()?;
    let (continuation, arclength_settings) = args.continuation.resolve()?;
    let segments = args.strategy == super::strategy::StrategyArg::Segments;
    if segments && continuation == Continuation::Arclength {
        return Err(InvalidInput::new(
            "strategy",
            "segments",
            "sequential with --continuation arclength (a pseudo-arclength curve is one sequential walk)",
        )
        .into());
    }
    // Segments run one CPU evaluator per core: `auto` means the CPU backend there.
    let backend_choice = match (segments, problem.backend) {
        (true, BackendChoice::Gpu) => return Err(InvalidInput::new(
            "backend",
            "gpu",
            "cpu or auto with --strategy segments (each segment runs the CPU twin on its own core)",
        )
        .into()),
        (true, _) => BackendChoice::Cpu,
        (false, b) => b,
    };
    let evaluator = super::make_evaluator(backend_choice, &problem.settings)?;
    let backend = evaluator.info();
    // All input is valid: only now create the output folder.
    std::fs::create_dir_all(&args.out).map_err(|e| crate::error::Error::io(&args.out, e))?;
    let cfg = SweepConfig {
        params: problem.params,
        settings: problem.settings,
        range,
        direction: problem.direction,
    };
    if !args.quiet {
        eprintln!(
            "sweep: {} | Omega {} | {} | backend {}",
            problem.caption(),
            range,
            format!("{:?}", problem.direction).to_lowercase(),
            backend.name
        );
    }
    if continuation == Continuation::Arclength {
        return run_arclength(
            args,
            &problem,
            &cfg,
            &arclength_settings,
            &mut crate::solver::Solver::new(evaluator, cfg.settings),
            backend,
        );
    }
    let t0 = Instant::now();
    let mut solver = crate::solver::Solver::new(evaluator, cfg.settings);
    let outcome = crate::sweep::run_strategy(args.strategy.into(), &mut solver, &cfg)?;
    super::warn_if_fell_back(&solver.info());
    super::strategy::write_report(&outcome, &args.out, args.quiet)?;
    let result = outcome.sweep;
    let (stability, stability_report) = if arclength_settings.stability {
        let (s, r) = cont::grid_stability(&problem.params, &problem.settings, &result);
        (Some(s), Some(r))
    } else {
        (None, None)
    };
    let solve_s = t0.elapsed().as_secs_f64();
    let t1 = Instant::now();
    let (columns, csv, regularisation) = sweep_csv(&problem, &result, stability.as_deref());
    write_atomic(&args.out.join("sweep.csv"), csv.as_bytes())?;
    if let (Some(a), false) = (&regularisation.advice, args.quiet) {
        eprintln!("sweep: warning: {a}");
    }
    let mut report = build_report(
        &problem,
        &result,
        backend,
        columns,
        regularisation,
        solve_s,
        t1,
    );
    report.stability = stability_report;
    finish(args, &problem, &csv, &mut report)?;
    if !args.quiet {
        eprintln!(
            "sweep: {} points, {} converged, {} failed in {:.3} s -> {}",
            report.counts.points,
            report.counts.converged,
            report.counts.failed,
            solve_s,
            args.out.display()
        );
        if !report.restarts.is_empty() {
            let at: Vec<String> = report
                .restarts
                .iter()
                .map(|r| format!("{} ({})", r.omega, r.direction))
                .collect();
            eprintln!(
                "sweep: note: continuation jumped at Omega = {}: a fold or another branch lies \
                 there; --continuation arclength traces it, --direction both shows the hysteresis",
                at.join(", ")
            );
        }
    }
    Ok(())
}

fn build_report(
    problem: &Problem,
    result: &SweepResult,
    backend: BackendInfo,
    columns: Vec<String>,
    regularisation: Regularisation,
    solve_s: f64,
    t_output: Instant,
) -> SweepReport {
    let range = problem.range.expect("validated");
    let p = &problem.params;
    let stick_boundary = match p.system {
        System::Torsional | System::Simplified | System::DenHartog => {
            Some(stick::stick_boundary(p, &range))
        }
        _ => None,
    };
    let failed: Vec<FailedPoint> = result
        .points
        .iter()
        .filter(|x| !x.solution.converged())
        .map(|x| FailedPoint {
            omega: x.omega,
            direction: x.branch.as_str().into(),
            reason: x.solution.reason.as_str().into(),
            iterations: x.solution.iterations,
            residual: x.solution.residual,
        })
        .collect();
    let n = result.points.len();
    SweepReport {
        program: "stickslip",
        version: env!("CARGO_PKG_VERSION"),
        title: problem.title.clone(),
        caption: caption(p, &problem.settings),
        case: problem.case.clone(),
        params: *p,
        settings: problem.settings,
        omega: range,
        direction: problem.direction,
        backend,
        scales: problem.scales,
        starts: result.starts.clone(),
        stick_boundary,
        den_hartog_non_stop_intervals: (p.system == System::DenHartog && p.zeta == 0.0)
            .then(|| analytic::den_hartog::valid_intervals(p.tp, &range.points())),
        linear_means: (p.system == System::Linear).then(|| {
            let (a, b) = analytic::linear_means(p);
            [a, b]
        }),
        counts: Counts {
            points: n,
            converged: result.converged(),
            failed: result.failed(),
            subdivided_steps: result.subdivided,
            newton_iterations: result.points.iter().map(|x| x.solution.iterations).sum(),
        },
        failed,
        device_residuals: result
            .points
            .iter()
            .filter_map(|x| {
                x.solution.device_residual.map(|d| DeviceResidual {
                    omega: x.omega,
                    direction: x.branch.as_str().into(),
                    device_residual: d,
                    residual: x.solution.residual,
                })
            })
            .collect(),
        restarts: result
            .restarts()
            .into_iter()
            .map(|(b, w)| Restart {
                omega: w,
                direction: b.as_str().into(),
            })
            .collect(),
        regularisation,
        timings: Timings {
            solve_s,
            output_s: t_output.elapsed().as_secs_f64(),
            us_per_point: solve_s * 1e6 / n.max(1) as f64,
        },
        columns,
        continuation: Continuation::Grid,
        stability: None,
        arclength: None,
        peaks: None,
    }
}

/// `--continuation arclength`: the curve's points as the csv rows, with `s` last.
fn run_arclength(
    args: &SweepArgs,
    problem: &Problem,
    cfg: &SweepConfig,
    al: &crate::sweep::arclength::ArclengthSettings,
    solver: &mut crate::solver::Solver,
    backend: BackendInfo,
) -> Result<()> {
    let t0 = Instant::now();
    let result = crate::sweep::arclength::arclength_sweep(solver, cfg, al)?;
    super::warn_if_fell_back(&solver.info());
    let solve_s = t0.elapsed().as_secs_f64();
    let t1 = Instant::now();
    // The grid sweep's report, on an empty grid result, carries the shared fields.
    let empty = SweepResult {
        points: Vec::new(),
        starts: result.starts.clone(),
        subdivided: 0,
    };
    let mag = problem.params.system == System::DenHartog;
    let mut base: Vec<String> = ["omega", "direction", "converged", "iterations", "residual"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    base.extend(result_columns(problem.settings.harmonics, mag));
    let (columns, csv) = cont::arclength_csv(problem, &result, &base);
    write_atomic(&args.out.join("sweep.csv"), csv.as_bytes())?;
    let law = crate::model::Law::of(&problem.params);
    let mut min_spr: Option<f64> = None;
    let mut under = 0;
    for c in &result.curves {
        for p in &c.points {
            let wf = crate::results::Waveforms::from_coeffs(
                &c.params,
                p.omega,
                &problem.settings,
                &p.coeffs,
            );
            if let Some(spr) = crate::results::summary::samples_per_reversal(&wf.d1p, &law) {
                min_spr = Some(min_spr.map_or(spr, |m: f64| m.min(spr)));
                if spr < 1.0 {
                    under += 1;
                }
            }
        }
    }
    let regularisation = Regularisation {
        min_samples_per_reversal: min_spr,
        under_resolved_points: under,
        advice: (under > 0).then(|| {
            format!(
                "at {under} points the smoothed friction reversal is narrower than one of the N = {} \
                 samples (sigma = {}): lower sigma in proportion to the slip velocity, or raise --samples",
                problem.settings.samples, problem.params.sigma
            )
        }),
    };
    let mut report = build_report(
        problem,
        &empty,
        backend,
        columns,
        regularisation,
        solve_s,
        t1,
    );
    let n = result.points();
    report.counts = Counts {
        points: n,
        converged: n,
        failed: 0,
        subdivided_steps: result.curves.iter().map(|c| c.refused_steps).sum(),
        newton_iterations: result.curves.iter().map(|c| c.iterations).sum(),
    };
    report.timings.us_per_point = solve_s * 1e6 / n.max(1) as f64;
    report.continuation = Continuation::Arclength;
    let (stab, arc) = cont::arclength_reports(&result, al);
    report.stability = stab;
    report.arclength = Some(arc);
    finish(args, problem, &csv, &mut report)?;
    if !args.quiet {
        for (i, c) in result.curves.iter().enumerate() {
            let lo = c
                .points
                .iter()
                .map(|p| p.omega)
                .fold(f64::INFINITY, f64::min);
            let hi = c
                .points
                .iter()
                .map(|p| p.omega)
                .fold(f64::NEG_INFINITY, f64::max);
            if c.end != crate::sweep::arclength::EndReason::LeftRange {
                eprintln!(
                    "sweep: warning: curve {} ended ({:?}) at Omega in [{lo}, {hi}] before leaving the range; \
                     try a smaller --ds-min, or --continuation grid",
                    i + 1,
                    c.end
                );
            }
        }
        let labels: usize = result.curves.iter().map(|c| c.labels.len()).sum();
        eprintln!(
            "sweep: arclength, {} points, {} labels in {:.3} s -> {}",
            n,
            labels,
            solve_s,
            args.out.display()
        );
    }
    Ok(())
}

/// The sweep.csv path inside an output folder.
pub fn csv_path(dir: &Path) -> PathBuf {
    dir.join("sweep.csv")
}
