//! The command line: one file per command; `main` only parses and maps errors to exit codes.

pub mod atlas;
pub mod bench;
pub mod boundary;
pub mod case;
pub mod continuation;
pub mod figure;
pub mod harmonics;
pub mod paper;
pub mod plot;
pub mod progress;
pub mod strategy;
pub mod sweep;
pub mod time;
pub mod validate;

use clap::{Parser, Subcommand};
use stickslip::error::Result;
use stickslip::eval::Evaluator;
use stickslip::params::HbmSettings;

#[derive(Debug, Parser)]
#[command(
    name = "stickslip",
    version,
    about = "Nonlinear frequency response of drivelines with a dry-friction path (MHBM, Duan & Singh 2005)"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Commands,
}

#[derive(Debug, Subcommand)]
pub enum Commands {
    /// Continuation in Omega: DIR/sweep.csv and DIR/sweep.json
    Sweep(sweep::SweepArgs),
    /// The stick-slip boundaries (eq. 33-37) and the pure-stick intervals
    Boundary(boundary::BoundaryArgs),
    /// Performance workloads: us per converged point, iterations, points per second
    Bench(bench::BenchArgs),
    /// Regenerates every computational figure of the paper: figNN.png, data, index.md
    Paper(paper::PaperArgs),
    /// Renders a written result (sweep.csv, atlas.csv, harmonics.csv, time CSV) again
    Plot(plot::PlotArgs),
    /// Time histories at one Omega: MHBM, tanh integration, exact Coulomb (DIR/time.csv)
    Time(time::TimeArgs),
    /// MHBM against time integration at a list of Omega (DIR/validate.md, DIR/validate.json)
    Validate(validate::ValidateArgs),
    /// Omega x up to four parameters (--vary NAME=START:STOP:STEP, repeated), sharded with
    /// --shard K/N and joined with `atlas merge`: DIR/atlas.csv, DIR/*.npy, DIR/atlas.json (data
    /// only: draw it with `stickslip plot DIR/atlas.csv --kind atlas [--at NAME=VALUE] --format ...`)
    Atlas(atlas::AtlasArgs),
    /// The harmonic map of Fig. 16 on a fine grid: DIR/harmonics.csv, .npy, .json
    Harmonics(harmonics::HarmonicsArgs),
}

/// Runs a parsed command line.
pub fn run(cli: &Cli) -> Result<()> {
    match &cli.command {
        Commands::Sweep(a) => sweep::run(a),
        Commands::Boundary(a) => boundary::run(a),
        Commands::Bench(a) => bench::run(a),
        Commands::Paper(a) => paper::run(a),
        Commands::Plot(a) => plot::run(a),
        Commands::Time(a) => time::run(a),
        Commands::Validate(a) => validate::run(a),
        Commands::Atlas(a) => atlas::run(a),
        Commands::Harmonics(a) => harmonics::run(a),
    }
}

/// The evaluator for a backend choice, chosen once here (see `eval::backend::select`).
pub fn make_evaluator(
    kind: stickslip::eval::backend::BackendKind,
    settings: &HbmSettings,
) -> Result<Box<dyn Evaluator>> {
    use stickslip::eval::backend::BackendKind;
    // A network too large for the kernel's per-point arrays: `auto` takes the CPU at once and
    // `gpu` is refused here, before any folder is made.
    #[cfg(feature = "gpu")]
    let kind = {
        let max = stickslip::eval::gpu::MAX_UNKNOWNS;
        match kind {
            BackendKind::Auto if settings.n_coeffs() > max => BackendKind::Cpu,
            BackendKind::Gpu if settings.n_coeffs() > max => {
                return Err(stickslip::error::InvalidInput::new(
                    "backend",
                    "gpu",
                    format!(
                        "at most {max} unknowns nf*(2*harmonics + 1) per point on the GPU backend; here {} (fewer harmonics, or --backend cpu)",
                        settings.n_coeffs()
                    ),
                )
                .into())
            }
            k => k,
        }
    };
    let evaluator = stickslip::eval::backend::select_observed(
        kind,
        settings.samples,
        settings.harmonics,
        &progress::Bars::new(),
    )?;
    // Which adapter and API run the batches: a software rasteriser (llvmpipe, lavapipe) is
    // far slower than a GPU, and WGPU_BACKEND chooses among them (see the README).
    let info = evaluator.info();
    if info.kind == "gpu" {
        eprintln!("gpu: {} ({})", info.name, info.api);
    }
    Ok(evaluator)
}

/// Says on stderr that a device failed mid-run and the CPU backend took over, if it did (the
/// results are complete either way; `info` is the evaluator's description after the run).
pub fn warn_if_fell_back(info: &stickslip::eval::BackendInfo) {
    if info.kind.contains("fallback") {
        eprintln!(
            "warning: {}; the remaining batches ran on the CPU backend",
            info.driver
        );
    }
}

/// Names on stderr the Ω intervals where a batched strategy found two or more solutions (none
/// printed where there are none); `command` prefixes the line, `where_` says where they are.
pub fn warn_multiplicities(
    command: &str,
    where_: &str,
    multiplicities: &[stickslip::sweep::coarse_fine::Multiplicity],
) {
    if multiplicities.is_empty() {
        return;
    }
    eprintln!(
        "{command}: warning: {} Omega interval(s) with two or more solutions ({where_}):",
        multiplicities.len()
    );
    for m in multiplicities {
        eprintln!(
            "  Omega {} .. {} ({} points)",
            m.omega_start, m.omega_stop, m.points
        );
    }
}
