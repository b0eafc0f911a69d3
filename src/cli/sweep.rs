//! `stickslip sweep`: continuation in Ω, written as sweep.csv and sweep.json. The rows are
//! streamed to the staging folder as the points are solved ([`GridStream`], a driveline's
//! [`stickslip::results::driveline_stream`], an arclength trace's
//! [`stickslip::results::arclength_stream`]), with the bytes of the whole-result writers
//! ([`stickslip::results::grid_outputs`], [`stickslip::results::arclength_outputs`] and
//! `DrivelineOutputs`).

use super::case::ProblemArgs;
use super::continuation::{Continuation, ContinuationArgs};
use clap::Args;
use std::path::{Path, PathBuf};
use std::time::Instant;
use stickslip::error::{Error, InvalidInput, Result};
use stickslip::eval::backend::BackendKind;
use stickslip::results::grid_stream::GridStream;
use stickslip::results::outdir::OutDir;
use stickslip::sweep::arclength::StreamedArclength;
use stickslip::sweep::PointSink;
use stickslip::sweep::SweepConfig;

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
    #[command(flatten)]
    pub figure: super::figure::FigureArgs,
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

/// Runs the sweep command.
pub fn run(args: &SweepArgs) -> Result<()> {
    // The figure flags are checked before any work, like the others.
    args.figure.options()?;
    let problem = args.problem.resolve()?;
    let range = problem.range()?;
    let (continuation, arclength_settings) = args.continuation.resolve()?;
    let driveline = problem.params.system == stickslip::params::System::Driveline;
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
        (true, BackendKind::Gpu) => return Err(InvalidInput::new(
            "backend",
            "gpu",
            "cpu or auto with --strategy segments (each segment runs the CPU twin on its own core)",
        )
        .into()),
        (true, _) => BackendKind::Cpu,
        (false, b) => b,
    };
    let evaluator = super::make_evaluator(backend_choice, &problem.settings)?;
    let backend = evaluator.info();
    let mut solver = stickslip::solver::Solver::new(evaluator, problem.settings);
    // All input is valid: only now take the output folder (locked, with a staging folder
    // that the end of the run commits whole).
    let out = OutDir::open(&args.out)?;
    let dir = out.staging().to_path_buf();
    // Refuse a grid whose rows do not fit. Every grid strategy and the arclength curves stream
    // their rows (a window of points, then a few numbers per point): coarse-fine holds a chunk
    // of the fine grid's solutions and the coarse continuation's besides, an arclength sweep a
    // window of points being finished and one being written; segments hold a few points of
    // each segment of the branch being run (its first ones, its checks and its continuation's
    // state; the rest wait in scratch files, eight bytes each in memory, and on disk beside
    // the rows) and the stream's window.
    let legs = if problem.direction == stickslip::sweep::Direction::Both {
        2
    } else {
        1
    };
    let points = (range.points().len() * legs) as u64;
    use super::strategy::StrategyArg;
    use stickslip::results::budget;
    let row_memory = match &problem.params.network {
        Some(net) => budget::streamed_driveline_point_memory(
            net.clutches.len(),
            net.springs.len(),
            !args.no_plots,
        ),
        None => budget::streamed_point_memory(&problem.settings, !args.no_plots),
    };
    let window = budget::window_memory(&problem.settings, stickslip::results::grid_stream::WINDOW);
    let memory = match (continuation, args.strategy) {
        (Continuation::Arclength, _) => 2 * window + points * row_memory,
        (_, StrategyArg::Segments) => {
            window
                + budget::segments_memory(&problem.settings, rayon::current_num_threads())
                + points * (row_memory + budget::SCRATCH_POINT_MEMORY)
        }
        (_, StrategyArg::CoarseFine) => {
            let coarse_factor = stickslip::sweep::coarse_fine::DEFAULT_COARSE_FACTOR;
            budget::window_memory(&problem.settings, super::harmonics::CHUNK)
                + points
                    * (row_memory
                        + budget::harmonics_point_memory(&problem.settings, coarse_factor))
        }
        (_, StrategyArg::Sequential) => window + points * row_memory,
    };
    let scratch_disk = match args.strategy {
        StrategyArg::Segments | StrategyArg::CoarseFine => {
            points * budget::scratch_point_disk(&problem.settings)
        }
        StrategyArg::Sequential => 0,
    };
    budget::check(
        &format!("a sweep of {points} points"),
        memory,
        points * budget::row_disk(20 + problem.settings.n_coeffs()) + scratch_disk,
        &args.out,
    )?;
    let cfg = SweepConfig {
        params: problem.params.clone(),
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
    let provenance = problem.provenance();
    if continuation == Continuation::Arclength {
        // The curves' points go to scratch files of the staging folder while they are traced
        // and finished, then row by row to the staged sweep.csv; only the figure columns stay
        // in memory.
        let t0 = Instant::now();
        let mut run = |sink: &mut dyn stickslip::sweep::arclength::CurveSink| {
            stickslip::sweep::arclength::arclength_sweep_into(
                &mut solver,
                &cfg,
                &arclength_settings,
                &dir,
                sink,
            )
        };
        if driveline {
            let mut stream =
                stickslip::results::arclength_stream::DrivelineArclengthStream::create(
                    &cfg,
                    &dir,
                    problem.engine.map(|e| e.cylinders),
                    !args.no_plots,
                )?;
            let result = run(&mut stream)?;
            super::warn_if_fell_back(&solver.info());
            let solve_s = t0.elapsed().as_secs_f64() - stream.work_s();
            let outputs =
                stream.finish(&result, &arclength_settings, backend, &provenance, solve_s)?;
            write_driveline_maps(args, &dir, &outputs)?;
            out.commit(&[])?;
            if !args.quiet {
                for note in &outputs.report.notes {
                    eprintln!("sweep: note: {note}");
                }
                report_arclength(args, &result, solve_s);
            }
            return Ok(());
        }
        let mut stream = stickslip::results::arclength_stream::ArclengthStream::create(
            &cfg,
            &dir,
            !args.no_plots,
        )?;
        let result = run(&mut stream)?;
        super::warn_if_fell_back(&solver.info());
        let solve_s = t0.elapsed().as_secs_f64() - stream.work_s();
        let outputs = stream.finish(&result, &arclength_settings, backend, &provenance, solve_s)?;
        if !args.no_plots {
            stickslip::render::standard_maps(
                &dir,
                &outputs.table,
                &outputs.annotations,
                &problem.params,
                &args.figure.options()?,
            )?;
        }
        out.commit(&[])?;
        if !args.quiet {
            report_arclength(args, &result, solve_s);
        }
        return Ok(());
    }
    let t0 = Instant::now();
    if driveline {
        // The rows go to the staged sweep.csv as the points are solved; only what the maps
        // draw stays in memory.
        let mut stream = stickslip::results::driveline_stream::DrivelineStream::create(
            &cfg,
            &dir,
            problem.engine.map(|e| e.cylinders),
            arclength_settings.stability,
            !args.no_plots,
        )?;
        let (result, solve_s) = solve_into(args, &mut solver, &cfg, &dir, &mut stream, t0)?;
        let solve_s = solve_s - stream.work_s();
        let outputs = stream.finish(&result, backend, &provenance, solve_s)?;
        write_driveline_maps(args, &dir, &outputs)?;
        out.commit(&[])?;
        let c = &outputs.report.counts;
        if !args.quiet {
            for note in &outputs.report.notes {
                eprintln!("sweep: note: {note}");
            }
            eprintln!(
                "sweep: {} points, {} converged, {} failed in {:.3} s -> {}",
                c.points,
                c.converged,
                c.failed,
                outputs.report.timings.solve_s,
                args.out.display()
            );
        }
        return converged_check(c.points, c.converged, &args.out);
    }
    // The rows go to the staged sweep.csv as the points are solved (the sequential strategy:
    // one at a time; the others hand over their finished points); only the figure columns
    // stay in memory.
    let mut stream = GridStream::create(&cfg, &dir, arclength_settings.stability, !args.no_plots)?;
    let (result, solve_s) = solve_into(args, &mut solver, &cfg, &dir, &mut stream, t0)?;
    // The stream's own work (summaries, multipliers, writing) ran inside the solve's wall
    // time: the continuation alone is the rest.
    let solve_s = solve_s - stream.work_s();
    let outputs = stream.finish(&result, backend, &provenance, solve_s)?;
    let report = &outputs.report;
    if let (Some(a), false) = (&report.regularisation.advice, args.quiet) {
        eprintln!("sweep: warning: {a}");
    }
    if !args.no_plots {
        stickslip::render::standard_maps(
            &dir,
            &outputs.table,
            &outputs.annotations,
            &problem.params,
            &args.figure.options()?,
        )?;
    }
    out.commit(&[])?;
    if !args.quiet {
        eprintln!(
            "sweep: {} points, {} converged, {} failed in {:.3} s -> {}",
            report.counts.points,
            report.counts.converged,
            report.counts.failed,
            report.timings.solve_s,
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
    converged_check(report.counts.points, report.counts.converged, &args.out)
}

/// Solves the grid of `cfg` with the chosen strategy, handing its points to `sink` (the
/// strategy's report, if any, goes to `dir`). Returns the sweep's starts and counts (its
/// points went to the sink) and the seconds since `t0`.
fn solve_into<S: PointSink>(
    args: &SweepArgs,
    solver: &mut stickslip::solver::Solver,
    cfg: &SweepConfig,
    dir: &Path,
    sink: &mut S,
    t0: Instant,
) -> Result<(stickslip::sweep::SweepResult, f64)> {
    use super::strategy::StrategyArg;
    match args.strategy {
        StrategyArg::Sequential => {
            let r = stickslip::sweep::sequential::run_into(solver, cfg, sink)?;
            super::warn_if_fell_back(&solver.info());
            Ok((r, t0.elapsed().as_secs_f64()))
        }
        StrategyArg::CoarseFine => {
            // The fine grid in chunks (as `harmonics` solves it), each chunk's primary points
            // handed over before the next is solved; the alternates follow them, as the
            // whole-grid strategy appends them.
            use stickslip::sweep::coarse_fine::{coarse_fine_chunked, CoarseFineConfig};
            let cf = CoarseFineConfig::new(cfg.clone());
            let grid = cfg.range.points();
            // The alternates wait in a scratch file of the staging folder.
            let r = coarse_fine_chunked(
                solver,
                &cf,
                super::harmonics::CHUNK,
                Some(dir),
                &mut |chunk| {
                    for (i, branch, solution, restarted) in chunk {
                        sink.accept(stickslip::sweep::SweepPoint {
                            omega: grid[i],
                            branch,
                            solution,
                            restarted,
                        })?;
                    }
                    Ok(())
                },
            )?;
            super::warn_if_fell_back(&solver.info());
            let report =
                stickslip::sweep::strategy::CoarseFineReport::of_chunked(cf.coarse_factor, &r);
            super::strategy::write_report(
                &stickslip::sweep::strategy::StrategyReport::CoarseFine(report),
                dir,
                args.quiet,
            )?;
            for p in r.alternates.into_sorted()? {
                sink.accept(p?)?;
            }
            let result = stickslip::sweep::SweepResult {
                points: Vec::new(),
                starts: r.starts,
                subdivided: r.subdivided,
            };
            Ok((result, t0.elapsed().as_secs_f64()))
        }
        StrategyArg::Segments => {
            // The segments' points wait in scratch files of the staging folder until each
            // branch is put in order, then go to the sink in sweep order.
            let (r, report) = stickslip::sweep::strategy::run_segments_into(cfg, Some(dir), sink)?;
            super::warn_if_fell_back(&solver.info());
            super::strategy::write_report(&report, dir, args.quiet)?;
            // The sink's work is in this wall time as in the sequential one's: the caller
            // takes it off.
            Ok((r, t0.elapsed().as_secs_f64()))
        }
    }
}

/// After the results are committed: a warning line on stderr where some points failed, and
/// [`Error::NothingConverged`] (exit code 3) where none converged.
pub fn converged_check(points: usize, converged: usize, out: &Path) -> Result<()> {
    if points > 0 && converged == 0 {
        return Err(Error::NothingConverged {
            command: "sweep",
            points,
            path: out.display().to_string(),
        });
    }
    if converged < points {
        eprintln!(
            "sweep: warning: {} of {points} points did not converge (converged = false in sweep.csv)",
            points - converged
        );
    }
    Ok(())
}

/// A driveline's maps next to the csv (slip bands, twist rms), unless `--no-plots`.
fn write_driveline_maps(
    args: &SweepArgs,
    dir: &Path,
    outputs: &stickslip::results::driveline::DrivelineOutputs,
) -> Result<()> {
    if !args.no_plots {
        stickslip::render::driveline::standard_maps(
            dir,
            "",
            &outputs.table,
            &outputs.report.caption,
            &args.figure.options()?,
        )?;
    }
    Ok(())
}

/// How the curves of an arclength sweep ended, on stderr.
fn report_arclength(args: &SweepArgs, result: &StreamedArclength, solve_s: f64) {
    for (i, c) in result.curves.iter().enumerate() {
        let (lo, hi) = (c.omega_min, c.omega_max);
        if c.end != stickslip::sweep::arclength::EndReason::LeftRange {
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
        result.points(),
        labels,
        solve_s,
        args.out.display()
    );
}
