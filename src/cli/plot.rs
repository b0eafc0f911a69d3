//! `stickslip plot FILE.csv --kind KIND [--out FILE] [--log] [--format png|svg|pdf]`: renders a written result again.

use clap::Args;
use std::path::PathBuf;
use stickslip::error::Result;
use stickslip::render::{plot_file, Kind, PlotOptions};

#[derive(Debug, Clone, Args)]
pub struct PlotArgs {
    /// A result file: sweep.csv, atlas.csv, harmonics.csv or a time-history CSV
    #[arg(value_name = "FILE.csv")]
    pub input: PathBuf,
    /// 1 velocity-band | 2 displacement-band | 3 rms | 4 time | 5 spectrum | 6 harmonic-map |
    /// harmonic-waterfall | 7 atlas | 8 den-hartog
    #[arg(long)]
    pub kind: String,
    /// Output file, ending in the --format's extension (default: FILE's folder, named after the kind)
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Log scale: the colour of heat maps, the amplitude axis of the others
    #[arg(long)]
    pub log: bool,
    /// A title instead of the one made from the parameters in the sibling JSON
    #[arg(long)]
    pub title: Option<String>,
    #[command(flatten)]
    pub figure: super::figure::FigureArgs,
}

pub fn run(args: &PlotArgs) -> Result<()> {
    // Validate everything before reading or drawing anything.
    let kind = Kind::parse(&args.kind)?;
    let figure = args.figure.options()?;
    let ext = figure.format.ext();
    if !args.input.is_file() {
        return Err(stickslip::error::InvalidInput::new(
            "FILE.csv",
            args.input.display(),
            "an existing CSV file written by stickslip",
        )
        .into());
    }
    let out = match &args.out {
        Some(o) => {
            if o.extension().and_then(|e| e.to_str()) != Some(ext) {
                return Err(stickslip::error::InvalidInput::new(
                    "out",
                    o.display(),
                    format!("a path ending in .{ext} (the --format)"),
                )
                .into());
            }
            o.clone()
        }
        None => args
            .input
            .with_file_name(format!("{}.{ext}", kind.as_str().replace('-', "_"))),
    };
    let info = plot_file(
        &args.input,
        kind,
        &out,
        &PlotOptions {
            log: args.log,
            title: args.title.clone(),
            figure,
        },
    )?;
    eprintln!(
        "plot: {} ({}×{})",
        info.path.display(),
        info.width,
        info.height
    );
    Ok(())
}
