//! A custom plot with the library's render functions: the rms of δ2 of the paper's driveline
//! swept with nh = 12 and with nh = 3 harmonics, overlaid in one PNG with the stick-slip
//! boundaries and peaks of the nh = 12 sweep (Fig. 12's comparison), written to a temp folder.
//!
//! `cargo run --release --example custom_plot`

use stickslip::render::{rms, CurveStyle};
use stickslip::results::{Annotations, SweepTable};
use stickslip::sweep::{sweep, Direction, SweepConfig};
use stickslip::{CpuEvaluator, HbmSettings, OmegaRange, Params};

fn sweep_table(harmonics: usize, samples: usize) -> stickslip::Result<SweepTable> {
    let cfg = SweepConfig {
        params: Params::default(),
        settings: HbmSettings::new(harmonics, samples)?,
        range: OmegaRange::new(0.12, 1.0, 0.002)?,
        direction: Direction::Auto,
    };
    let mut evaluator = CpuEvaluator::new(samples, harmonics);
    let result = sweep(&mut evaluator, &cfg)?;
    Ok(SweepTable::from_sweep(&result, &cfg.params, &cfg.settings))
}

fn main() -> stickslip::Result<()> {
    let fine = sweep_table(12, 256)?;
    let coarse = sweep_table(3, 256)?;
    let series = [
        rms::RmsSeries::from_sweep(&fine, &[], "MHBM, nh = 12", CurveStyle::line(0)),
        rms::RmsSeries::from_sweep(&coarse, &[], "MHBM, nh = 3", CurveStyle::dashed(1)),
    ];
    // Stick-slip boundaries (eq. 37) and the classified peaks of the nh = 12 curve.
    let annotations = Annotations::for_sweep(&fine, Some(&Params::default()), Vec::new());

    let dir = std::env::temp_dir().join(format!("stickslip-example-plot-{}", std::process::id()));
    std::fs::create_dir_all(&dir).map_err(|e| stickslip::Error::io(&dir, e))?;
    let path = dir.join("rms_nh12_vs_nh3.png");
    let info = rms::render(
        &stickslip::render::FigureFile::png(&path),
        &series,
        &annotations,
        "Table 1 driveline: nh = 12 vs 3",
        true,
    )?;
    println!(
        "wrote {} ({} x {} px)",
        info.path.display(),
        info.width,
        info.height
    );
    Ok(())
}
