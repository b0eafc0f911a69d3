//! `stickslip harmonics`: the dense harmonic map of Fig. 16, |b_n| of δ2 for n = 0..nh over a
//! fine Ω grid, solved by the coarse-fine strategy ([`stickslip::sweep::coarse_fine`]).
//!
//! Writes DIR/harmonics.csv (omega, converged, d2_amp_0..nh; Ω ascending), DIR/harmonics.npy
//! (shape [Ω, nh + 1], NaN where a point did not converge) and DIR/harmonics.json.

use super::case::ProblemArgs;
use clap::Args;
use rayon::prelude::*;
use serde::Serialize;
use std::path::PathBuf;
use std::time::Instant;
use stickslip::error::{Error, InvalidInput, Result};
use stickslip::eval::BackendInfo;
use stickslip::params::{HbmSettings, OmegaRange, Params};
use stickslip::results::npy;
use stickslip::results::write::{num, write_atomic, write_json};
use stickslip::results::Summary;
use stickslip::sweep::coarse_fine::{
    coarse_fine, CoarseFineConfig, CoarseFineCounts, CoarseFineTimings, Multiplicity,
};
use stickslip::sweep::{Direction, SweepConfig};

/// The grid of Fig. 16 at ten times its resolution, when neither --omega nor the case gives one.
pub const DEFAULT_RANGE: OmegaRange = OmegaRange {
    start: 0.12,
    stop: 1.0,
    step: 0.0002,
};

#[derive(Debug, Clone, Args)]
pub struct HarmonicsArgs {
    #[command(flatten)]
    pub problem: ProblemArgs,
    /// Output folder: DIR/harmonics.csv, DIR/harmonics.npy, DIR/harmonics.json
    #[arg(long)]
    pub out: PathBuf,
    /// The coarse continuation takes every K-th point of the grid
    #[arg(long = "coarse-factor", default_value_t = 10)]
    pub coarse_factor: usize,
    /// No progress output
    #[arg(long)]
    pub quiet: bool,
}

/// An alternate solution, as listed in harmonics.json.
#[derive(Debug, Clone, Serialize)]
struct Alternate {
    omega: f64,
    direction: &'static str,
    d2_amp: Vec<f64>,
}

#[derive(Debug, Serialize)]
struct HarmonicsJson {
    version: &'static str,
    title: Option<String>,
    params: Params,
    settings: HbmSettings,
    omega: OmegaRange,
    direction: Direction,
    backend: BackendInfo,
    /// What harmonics.npy holds.
    layout: String,
    columns: Vec<String>,
    points: usize,
    converged: usize,
    coarse_factor: usize,
    counts: CoarseFineCounts,
    timings: CoarseFineTimings,
    output_s: f64,
    /// Ω intervals with more than one solution; the rows and grid hold the primary one (the
    /// sequential sweep's), `alternates` the others.
    multiplicities: Vec<Multiplicity>,
    alternates: Vec<Alternate>,
}

fn amplitudes(params: &Params, omega: f64, settings: &HbmSettings, coeffs: &[f64]) -> Vec<f64> {
    Summary::from_coeffs(params, omega, settings, coeffs).d2_amp
}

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
    let evaluator = super::make_evaluator(problem.backend, &problem.settings)?;
    let backend = evaluator.info();
    std::fs::create_dir_all(&args.out).map_err(|e| Error::io(&args.out, e))?;
    let settings = problem.settings;
    let params = problem.params;
    let nh = settings.harmonics;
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
            params,
            settings,
            range,
            direction: problem.direction,
        },
        coarse_factor: args.coarse_factor,
        probes: true,
    };
    let mut solver = stickslip::solver::Solver::new(evaluator, settings);
    let result = coarse_fine(&mut solver, &cfg)?;
    super::warn_if_fell_back(&solver.info());

    let t = Instant::now();
    // One primary solution per grid point (the start of `auto` lies on two legs: the first).
    let mut at: Vec<Option<&stickslip::newton::Solution>> = vec![None; grid.len()];
    for p in &result.sweep.points {
        let i = ((p.omega - range.start) / range.step).round() as usize;
        debug_assert_eq!(grid[i], p.omega);
        if at[i].is_none() {
            at[i] = Some(&p.solution);
        }
    }
    let rows: Vec<Option<Vec<f64>>> = grid
        .par_iter()
        .zip(at.par_iter())
        .map(|(&w, s)| {
            s.filter(|s| s.converged())
                .map(|s| amplitudes(&params, w, &settings, &s.coeffs))
        })
        .collect();
    let mut columns = vec!["omega".to_string(), "converged".to_string()];
    columns.extend((0..=nh).map(|n| format!("d2_amp_{n}")));
    let mut csv = columns.join(",");
    csv.push('\n');
    let mut grid_values = Vec::with_capacity(grid.len() * (nh + 1));
    for (&w, row) in grid.iter().zip(&rows) {
        csv.push_str(&num(w));
        csv.push_str(if row.is_some() { ",true" } else { ",false" });
        match row {
            Some(a) => {
                for &x in a {
                    csv.push(',');
                    csv.push_str(&num(x));
                }
                grid_values.extend_from_slice(a);
            }
            None => {
                for _ in 0..=nh {
                    csv.push_str(",nan");
                }
                grid_values.extend(std::iter::repeat_n(f64::NAN, nh + 1));
            }
        }
        csv.push('\n');
    }
    let converged = rows.iter().filter(|r| r.is_some()).count();
    write_atomic(&args.out.join("harmonics.csv"), csv.as_bytes())?;
    npy::write_f64(
        &args.out.join("harmonics.npy"),
        &[grid.len(), nh + 1],
        &grid_values,
    )?;
    let alternates: Vec<Alternate> = result
        .alternates
        .iter()
        .map(|p| Alternate {
            omega: p.omega,
            direction: p.branch.as_str(),
            d2_amp: amplitudes(&params, p.omega, &settings, &p.solution.coeffs),
        })
        .collect();
    let report = HarmonicsJson {
        version: env!("CARGO_PKG_VERSION"),
        title: problem.title.clone(),
        params,
        settings,
        omega: range,
        direction: problem.direction,
        backend,
        layout: format!(
            "harmonics.npy is float64 [{}, {}]: row i is omega[i] (harmonics.csv order, ascending), column n is |b_n| of d2 (n = 0..{nh}); NaN where not converged",
            grid.len(),
            nh + 1
        ),
        columns,
        points: grid.len(),
        converged,
        coarse_factor: args.coarse_factor,
        counts: result.counts.clone(),
        timings: result.timings.clone(),
        output_s: t.elapsed().as_secs_f64(),
        multiplicities: result.multiplicities.clone(),
        alternates,
    };
    write_json(&args.out.join("harmonics.json"), &report)?;
    if !args.quiet {
        eprintln!(
            "harmonics: {} points, {} converged, {} failed in {:.3} s -> {}",
            grid.len(),
            converged,
            grid.len() - converged,
            result.timings.total_s,
            args.out.display()
        );
        if !result.multiplicities.is_empty() {
            eprintln!(
                "harmonics: warning: {} Omega interval(s) with two or more solutions (see harmonics.json):",
                result.multiplicities.len()
            );
            for m in &result.multiplicities {
                eprintln!(
                    "  Omega {} .. {} ({} points)",
                    m.omega_start, m.omega_stop, m.points
                );
            }
        }
    }
    Ok(())
}
