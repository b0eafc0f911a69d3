//! `stickslip harmonics`: the dense harmonic map of Fig. 16, |b_n| of δ2 for n = 0..nh over a
//! fine Ω grid, solved by the coarse-fine strategy ([`stickslip::sweep::coarse_fine`]).
//!
//! Writes DIR/harmonics.csv (omega, converged, d2_amp_0..nh; Ω ascending), DIR/harmonics.npy
//! (shape [Ω, nh + 1], NaN where a point did not converge) and DIR/harmonics.json.

use super::case::ProblemArgs;
use clap::Args;
use std::path::PathBuf;
use stickslip::error::{Error, InvalidInput, Result};
use stickslip::params::OmegaRange;
use stickslip::results::harmonic_map::{HarmonicStream, Provenance};
use stickslip::sweep::coarse_fine::{coarse_fine_chunked, CoarseFineConfig};
use stickslip::sweep::{Direction, SweepConfig};

/// The grid of Fig. 16 at ten times its resolution, when neither --omega nor the case gives one.
pub const DEFAULT_RANGE: OmegaRange = OmegaRange {
    start: 0.12,
    stop: 1.0,
    step: 0.0002,
};

/// Fine points solved per chunk: the memory of a run is about this many points' solutions
/// whatever the grid. At least Newton's largest batch with factorisation reuse (4096), so that
/// a grid of one chunk runs the whole batches and a larger one batches that reuse nothing,
/// as the whole batch would.
pub const CHUNK: usize = stickslip::newton::REUSE_MAX_BATCH;

#[derive(Debug, Clone, Args)]
pub struct HarmonicsArgs {
    #[command(flatten)]
    pub problem: ProblemArgs,
    /// Output folder: DIR/harmonics.csv, DIR/harmonics.npy, DIR/harmonics.json and the heat map
    /// DIR/harmonic_map.png (or .svg, .pdf with --format; not for a driveline's map)
    #[arg(long)]
    pub out: PathBuf,
    /// Skip the heat map
    #[arg(long = "no-plots")]
    pub no_plots: bool,
    #[command(flatten)]
    pub figure: super::figure::FigureArgs,
    /// The coarse continuation takes every K-th point of the grid
    #[arg(long = "coarse-factor", default_value_t = 10)]
    pub coarse_factor: usize,
    /// No progress output
    #[arg(long)]
    pub quiet: bool,
    /// For a driveline: the spring whose twist the map shows (its engine-order map; the first
    /// spring when not given)
    #[arg(long)]
    pub element: Option<String>,
}

/// Runs the harmonics command.
pub fn run(args: &HarmonicsArgs) -> Result<()> {
    let problem = args.problem.resolve()?;
    let range = problem.range.unwrap_or(DEFAULT_RANGE);
    if problem.direction == Direction::Both {
        return Err(InvalidInput::new(
            "direction",
            "both",
            "auto, up or down for harmonics (one solution per Omega; other branches are listed in harmonics.json)",
        )
        .into());
    }
    if args.coarse_factor == 0 {
        return Err(InvalidInput::new("coarse-factor", 0, "an integer >= 1").into());
    }
    let figure = args.figure.options()?;
    let signal =
        stickslip::results::harmonic_map::MapSignal::of(&problem.params, args.element.as_deref())?;
    let evaluator = super::make_evaluator(problem.backend, &problem.settings)?;
    let backend = evaluator.info();
    let out = stickslip::results::outdir::OutDir::open(&args.out)?;
    let points = range.points().len() as u64;
    use stickslip::results::budget;
    budget::check(
        &format!("a harmonic map of {points} points"),
        budget::window_memory(&problem.settings, CHUNK.min(points as usize))
            + points * budget::harmonics_point_memory(&problem.settings, args.coarse_factor),
        points
            * (budget::row_disk(2 * (problem.settings.harmonics + 3))
                + budget::scratch_point_disk(&problem.settings)),
        &args.out,
    )?;
    let settings = problem.settings;
    let params = problem.params.clone();
    let grid = range.points();
    if !args.quiet {
        eprintln!(
            "harmonics: {} | Omega {} ({} points, coarse every {}) | backend {}",
            problem.caption(),
            range,
            grid.len(),
            args.coarse_factor,
            backend.name
        );
    }
    let cfg = CoarseFineConfig {
        sweep: SweepConfig {
            params: params.clone(),
            settings,
            range,
            direction: problem.direction,
        },
        coarse_factor: args.coarse_factor,
        probes: true,
    };
    let mut solver = stickslip::solver::Solver::new(evaluator, settings);
    // The fine grid in chunks, each chunk's rows written before the next is solved.
    let mut map = HarmonicStream::create(
        out.staging(),
        Provenance {
            title: problem.title.clone(),
            params,
            settings,
            range,
            direction: problem.direction,
            backend,
            coarse_factor: args.coarse_factor,
            signal,
        },
        problem.engine.map(|e| e.omega_per_rpm()),
    )?;
    // The alternate solutions (and the primary ones the probes compare against) wait in
    // scratch files of the staging folder.
    let result = coarse_fine_chunked(&mut solver, &cfg, CHUNK, Some(out.staging()), &mut |c| {
        map.chunk(c)
    })?;
    super::warn_if_fell_back(&solver.info());
    let (total_s, multiplicities) = (result.timings.total_s, result.multiplicities.clone());
    let report = map.finish(result)?;
    // A driveline's engine-order map (NAME.twist_amp_n) has no heat-map kind of its own yet.
    if !args.no_plots && problem.params.network.is_none() {
        super::figure::draw_from_staged(
            "harmonics",
            &out.staging().join("harmonics.csv"),
            stickslip::render::Kind::HarmonicMap,
            &out.staging().join("harmonic_map"),
            figure,
            grid.len(),
        )?;
    }
    out.commit(&[])?;
    let converged = report.converged;
    if !args.quiet {
        eprintln!(
            "harmonics: {} points, {} converged, {} failed in {:.3} s -> {}",
            grid.len(),
            converged,
            grid.len() - converged,
            total_s,
            args.out.display()
        );
        super::warn_multiplicities("harmonics", "see harmonics.json", &multiplicities);
    }
    if converged == 0 && !grid.is_empty() {
        return Err(Error::NothingConverged {
            command: "harmonics",
            points: grid.len(),
            path: args.out.display().to_string(),
        });
    }
    if converged < grid.len() {
        eprintln!(
            "harmonics: warning: {} of {} points did not converge (converged = false in harmonics.csv)",
            grid.len() - converged,
            grid.len()
        );
    }
    Ok(())
}
