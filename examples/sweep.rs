//! A sweep of the paper's driveline (Table 1: I1 = 10, ζ = 0.02, T_m = 0.5, T_p = 1.5, σ = 50,
//! nh = 12, N = 256) over Ω = 0.12..1.0, read back from its results table: how many points
//! converged, and the largest rms of δ2 on each branch and where it lies.
//!
//! `cargo run --release --example sweep`

use stickslip::results::{Column, SweepTable};
use stickslip::sweep::{sweep, Direction, SweepConfig};
use stickslip::{CpuEvaluator, HbmSettings, OmegaRange, Params};

fn main() -> stickslip::Result<()> {
    let cfg = SweepConfig {
        // Table 1 of the paper is the default problem.
        params: Params::default(),
        settings: HbmSettings::default(),
        range: OmegaRange::new(0.12, 1.0, 0.002)?,
        // Start inside the pure-stick interval at Ω = 1.0 and sweep down (section 5.2).
        direction: Direction::Auto,
    };
    let mut evaluator = CpuEvaluator::new(cfg.settings.samples, cfg.settings.harmonics);
    let result = sweep(&mut evaluator, &cfg)?;
    println!(
        "{} points, {} converged, {} failed",
        result.points.len(),
        result.converged(),
        result.failed()
    );

    // The sweep.csv columns of every point (eq. 19-22 evaluated on the N samples).
    let table = SweepTable::from_sweep(&result, &cfg.params, &cfg.settings);
    let d2_rms = table.column(Column::D2Rms)?;
    for (branch, rows) in table.branches() {
        let best = rows
            .iter()
            .copied()
            .filter(|&i| table.converged[i])
            .max_by(|&i, &j| d2_rms[i].total_cmp(&d2_rms[j]));
        if let Some(i) = best {
            println!(
                "branch {branch}: max d2_rms = {:.6} at Omega = {:.3}",
                d2_rms[i], table.omega[i]
            );
        }
    }
    Ok(())
}
