//! A small Ω × T_m atlas of the paper's driveline: five mean torques T_m = 0..0.8, every cell a
//! converged harmonic-balance solution, all lanes advancing together as one Newton batch per
//! Ω step. The atlas engine streams `atlas.csv` and one `.npy` grid per column into a folder;
//! this reads the csv back and prints the peak rms of δ2 per T_m.
//!
//! `cargo run --release --example atlas`

use std::ops::ControlFlow;
use stickslip::results::atlas_files::write_atlas;
use stickslip::results::write::Table;
use stickslip::solver::Solver;
use stickslip::sweep::atlas::{AtlasConfig, AtlasOutcome, Vary};
use stickslip::sweep::Direction;
use stickslip::{HbmSettings, OmegaRange, Params};

fn main() -> stickslip::Result<()> {
    let out_dir =
        std::env::temp_dir().join(format!("stickslip-example-atlas-{}", std::process::id()));
    let cfg = AtlasConfig::new(
        Params::default(),
        HbmSettings::default(),
        OmegaRange::new(0.15, 1.0, 0.005)?,
        Direction::Auto,
        vec![Vary {
            name: "tm".into(),
            start: 0.0,
            stop: 0.8,
            step: 0.2,
        }],
        out_dir.clone(),
    );
    // The CPU backend; `Solver::new` takes any evaluator (a GPU one from eval::backend::select).
    let mut solver = Solver::cpu(cfg.settings);
    // The observer sees the progress after every step; Continue runs the atlas to the end.
    let outcome = write_atlas(&mut solver, &cfg, &mut |_| ControlFlow::Continue(()))?;
    if let AtlasOutcome::Finished { counts, .. } = &outcome {
        println!(
            "{} cells in {} lanes, {} converged, {} failed",
            counts.cells, counts.lanes, counts.converged, counts.failed
        );
    }

    let table = Table::read(&out_dir.join("atlas.csv"))?;
    let column = |name: &str| table.f64_column(name).expect("an atlas.csv column");
    let (omega, tm, d2_rms) = (column("omega"), column("tm"), column("d2_rms"));
    for value in cfg.vary[0].values() {
        let peak = (0..omega.len())
            .filter(|&i| (tm[i] - value).abs() < 1e-9)
            .max_by(|&i, &j| d2_rms[i].total_cmp(&d2_rms[j]));
        if let Some(i) = peak {
            println!(
                "T_m = {value:.1}: max d2_rms = {:.4} at Omega = {:.3}",
                d2_rms[i], omega[i]
            );
        }
    }
    println!("files in {}", out_dir.display());
    Ok(())
}
