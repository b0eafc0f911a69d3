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
