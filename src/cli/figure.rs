//! The figure flags shared by every command that draws: `--format`, `--size`, `--width`,
//! `--height`, `--dpi`.

use clap::Args;
use stickslip::error::{InvalidInput, Result};
use stickslip::render::{FigureOptions, Format, Length};

#[derive(Debug, Clone, Args)]
pub struct FigureArgs {
    /// Figure format: png, svg (text as text, in DejaVu Sans) or pdf (one page, the font
    /// embedded)
    #[arg(long, default_value = "png")]
    pub format: String,
    /// Journal preset width: single (85 mm column) or double (175 mm page); the height keeps
    /// each figure's aspect unless --height is given
    #[arg(long, conflicts_with = "width")]
    pub size: Option<String>,
    /// Width: pixels (1200) or a length (85mm, 3.35in) at --dpi; the page width of a vector
    /// figure is pixels / dpi. Default: each figure's own (1200 pixels for most)
    #[arg(long)]
    pub width: Option<String>,
    /// Height, as --width; default: the figure's own aspect at the chosen width
    #[arg(long)]
    pub height: Option<String>,
    /// Resolution, pixels per inch (36-2400): the PNG's tag, lengths in mm, a vector page's size
    #[arg(long, default_value_t = 300.0)]
    pub dpi: f64,
}

impl FigureArgs {
    /// The options, checked: each bad flag named with its value and what is allowed.
    pub fn options(&self) -> Result<FigureOptions> {
        let width = match (&self.size, &self.width) {
            (Some(s), _) => Some(match s.as_str() {
                "single" => Length::SINGLE_COLUMN,
                "double" => Length::DOUBLE_COLUMN,
                _ => {
                    return Err(
                        InvalidInput::new("size", s, "single (85 mm) or double (175 mm)").into(),
                    )
                }
            }),
            (None, Some(w)) => Some(Length::parse("width", w)?),
            (None, None) => None,
        };
        let height = self
            .height
            .as_deref()
            .map(|h| Length::parse("height", h))
            .transpose()?;
        let options = FigureOptions {
            format: Format::parse(&self.format)?,
            width,
            height,
            dpi: self.dpi,
        };
        options.validate()?;
        Ok(options)
    }
}

/// At most this many rows are read back to draw a command's own figure: the figure is drawn
/// from the written CSV, held whole as text while it is drawn (about 0.5 kB a row), and a map
/// of more columns than the figure has pixels shows nothing more. Beyond it the command says
/// how to draw a part with `stickslip plot`.
pub const MAX_FIGURE_ROWS: usize = 200_000;

/// Draws `kind` from the staged result `csv` (the command's own file, before the commit) into
/// `out` (its extension made the format's); where `rows` exceeds [`MAX_FIGURE_ROWS`], says so
/// on stderr instead.
pub fn draw_from_staged(
    command: &str,
    csv: &std::path::Path,
    kind: stickslip::render::Kind,
    out: &std::path::Path,
    figure: FigureOptions,
    rows: usize,
) -> Result<()> {
    if rows > MAX_FIGURE_ROWS {
        eprintln!(
            "{command}: note: {rows} rows are more than a figure draws ({MAX_FIGURE_ROWS}); no figure written (draw a part with `stickslip plot`)"
        );
        return Ok(());
    }
    let path = out.with_extension(figure.format.ext());
    stickslip::render::plot_file(
        csv,
        kind,
        &path,
        &stickslip::render::PlotOptions {
            log: false,
            title: None,
            figure,
            at: Vec::new(),
        },
    )?;
    Ok(())
}
