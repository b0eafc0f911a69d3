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
    /// For an atlas of several parameters: NAME=VALUE fixes a parameter (every one but the
    /// drawn one), so that the plot is the Omega x one-parameter plane there
    #[arg(long, allow_hyphen_values = true, action = clap::ArgAction::Append)]
    pub at: Vec<String>,
    #[command(flatten)]
    pub figure: super::figure::FigureArgs,
}

/// `NAME=VALUE` of `--at`; errs with the field `at`.
fn parse_at(spec: &str) -> Result<(String, f64)> {
    spec.split_once('=')
        .and_then(|(n, v)| Some((n.trim().to_string(), v.trim().parse::<f64>().ok()?)))
        .filter(|(n, v)| !n.is_empty() && v.is_finite())
        .ok_or_else(|| {
            stickslip::error::InvalidInput::new(
                "at",
                spec,
                "NAME=VALUE with NAME an atlas parameter and VALUE a finite number",
            )
            .into()
        })
}

pub fn run(args: &PlotArgs) -> Result<()> {
    // Validate everything before reading or drawing anything.
    let kind = Kind::parse(&args.kind)?;
    let figure = args.figure.options()?;
    let at = args
        .at
        .iter()
        .map(|a| parse_at(a))
        .collect::<Result<Vec<_>>>()?;
    if !at.is_empty() && kind != Kind::Atlas {
        return Err(stickslip::error::InvalidInput::new(
            "at",
            args.at.join(" "),
            "--at with --kind atlas only (it picks a plane of an atlas of several parameters)",
        )
        .into());
    }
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
            at,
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
