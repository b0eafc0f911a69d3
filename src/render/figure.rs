//! What a figure is written as: the format (PNG, SVG, PDF), its size in pixels or in
//! millimetres, and its resolution; the journal column widths as presets.
//!
//! A figure is laid out in pixels (fonts, margins and line widths are pixel sizes, made for a
//! figure about 1200 pixels wide). The PNG is that bitmap, tagged with `dpi`; the SVG and the
//! PDF are the same drawing with the pixels as user units, on a page of pixels / dpi inches.
//! So one figure is identical in every format, and `--size single` at 300 dpi is a
//! 1004-pixel-wide drawing on an 85 mm page.

use crate::error::{Error, InvalidInput, Result};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// The bundled font, embedded (subset) in PDFs and named in SVGs.
const FONT_BYTES: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");
/// The bundled font's family name, which SVG text names first.
pub const FONT_FAMILY: &str = "DejaVu Sans";

/// Millimetres per inch.
const MM_PER_INCH: f64 = 25.4;

/// An output format of the figures.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Format {
    /// A bitmap (the default).
    #[default]
    Png,
    /// A vector document; text stays text, in the bundled font's family.
    Svg,
    /// A one-page PDF converted from the SVG, text as text with the bundled font embedded.
    Pdf,
}

impl Format {
    /// The file extension (and the `--format` value).
    pub fn ext(self) -> &'static str {
        match self {
            Format::Png => "png",
            Format::Svg => "svg",
            Format::Pdf => "pdf",
        }
    }

    /// Parses `png`, `svg` or `pdf`; errs naming the field and the accepted values.
    pub fn parse(s: &str) -> std::result::Result<Format, InvalidInput> {
        match s {
            "png" => Ok(Format::Png),
            "svg" => Ok(Format::Svg),
            "pdf" => Ok(Format::Pdf),
            _ => Err(InvalidInput::new("format", s, "png, svg or pdf")),
        }
    }
}

/// A width or height: pixels, or a length turned into pixels at the figure's dpi.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Length {
    /// Pixels (a bare number).
    Pixels(u32),
    /// Millimetres (`85mm`; also `3.35in`, converted).
    Millimetres(f64),
}

impl Length {
    /// The journal single-column width, about 85 mm.
    pub const SINGLE_COLUMN: Length = Length::Millimetres(85.0);
    /// The journal double-column (full page) width, about 175 mm.
    pub const DOUBLE_COLUMN: Length = Length::Millimetres(175.0);

    /// Parses `1200` (pixels), `85mm` or `3.35in`; `field` names the flag in the error.
    pub fn parse(field: &str, s: &str) -> std::result::Result<Length, InvalidInput> {
        let bad = || {
            InvalidInput::new(
                field,
                s,
                "pixels (16 to 20000, e.g. 1200) or a length in mm or in (e.g. 85mm, 3.35in)",
            )
        };
        let t = s.trim();
        let (num, mm_per_unit) = if let Some(v) = t.strip_suffix("mm") {
            (v, Some(1.0))
        } else if let Some(v) = t.strip_suffix("in") {
            (v, Some(MM_PER_INCH))
        } else if let Some(v) = t.strip_suffix("px") {
            (v, None)
        } else {
            (t, None)
        };
        match mm_per_unit {
            None => {
                let px: u32 = num.trim().parse().map_err(|_| bad())?;
                if !(16..=20000).contains(&px) {
                    return Err(bad());
                }
                Ok(Length::Pixels(px))
            }
            Some(k) => {
                let v: f64 = num.trim().parse().map_err(|_| bad())?;
                // 5 mm to 2 m: a figure, not a typo.
                if !(v.is_finite() && (5.0..=2000.0).contains(&(v * k))) {
                    return Err(bad());
                }
                Ok(Length::Millimetres(v * k))
            }
        }
    }

    /// In pixels at `dpi`.
    pub fn pixels(self, dpi: f64) -> u32 {
        match self {
            Length::Pixels(p) => p,
            Length::Millimetres(mm) => (mm / MM_PER_INCH * dpi).round().max(16.0) as u32,
        }
    }
}

/// How figures are written: format, size and resolution.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FigureOptions {
    /// PNG, SVG or PDF.
    pub format: Format,
    /// The width; None: the figure's own (1200 pixels for most).
    pub width: Option<Length>,
    /// The height; None: the figure's own, scaled with the width to keep its aspect.
    pub height: Option<Length>,
    /// Pixels per inch: the PNG's resolution tag, the scale of lengths in mm, and the page
    /// size of vector figures (pixels / dpi inches).
    pub dpi: f64,
}

impl Default for FigureOptions {
    fn default() -> Self {
        FigureOptions {
            format: Format::Png,
            width: None,
            height: None,
            dpi: 300.0,
        }
    }
}

impl FigureOptions {
    /// The default options in `format`.
    pub fn of_format(format: Format) -> FigureOptions {
        FigureOptions {
            format,
            ..FigureOptions::default()
        }
    }

    /// Checks the resolution: 36 to 2400 dpi.
    pub fn validate(&self) -> std::result::Result<(), InvalidInput> {
        if !(self.dpi.is_finite() && (36.0..=2400.0).contains(&self.dpi)) {
            return Err(InvalidInput::new("dpi", self.dpi, "36 to 2400"));
        }
        Ok(())
    }

    /// The drawing size of a figure whose own size is `own`: the asked width and height, the
    /// missing one scaled to keep `own`'s aspect.
    pub fn pixel_size(&self, own: (u32, u32)) -> (u32, u32) {
        let aspect = own.1 as f64 / own.0 as f64;
        match (self.width, self.height) {
            (None, None) => own,
            (Some(w), None) => {
                let w = w.pixels(self.dpi);
                (w, ((w as f64 * aspect).round() as u32).max(16))
            }
            (None, Some(h)) => {
                let h = h.pixels(self.dpi);
                (((h as f64 / aspect).round() as u32).max(16), h)
            }
            (Some(w), Some(h)) => (w.pixels(self.dpi), h.pixels(self.dpi)),
        }
    }

    /// The page size in millimetres of a drawing of `pixels` (vector formats).
    pub fn page_mm(&self, pixels: (u32, u32)) -> (f64, f64) {
        (
            pixels.0 as f64 / self.dpi * MM_PER_INCH,
            pixels.1 as f64 / self.dpi * MM_PER_INCH,
        )
    }

    /// The file `dir/stem.EXT` for this format.
    pub fn file(&self, dir: &Path, stem: &str) -> FigureFile {
        FigureFile {
            path: dir.join(format!("{stem}.{}", self.format.ext())),
            options: *self,
        }
    }

    /// The file name `stem.EXT` for this format.
    pub fn file_name(&self, stem: &str) -> String {
        format!("{stem}.{}", self.format.ext())
    }
}

/// Where one figure goes and how it is written.
#[derive(Debug, Clone, PartialEq)]
pub struct FigureFile {
    /// The path; its extension is replaced by the format's.
    pub path: PathBuf,
    /// Format, size and resolution.
    pub options: FigureOptions,
}

impl FigureFile {
    /// A PNG at `path` at the figure's own size (the default options).
    pub fn png(path: impl Into<PathBuf>) -> FigureFile {
        FigureFile {
            path: path.into(),
            options: FigureOptions::default(),
        }
    }

    /// A file at `path` (its extension made the format's) with `options`.
    pub fn new(path: impl Into<PathBuf>, options: FigureOptions) -> FigureFile {
        FigureFile {
            path: path.into(),
            options,
        }
    }

    /// The path written: `path` with the format's extension.
    pub fn path(&self) -> PathBuf {
        self.path.with_extension(self.options.format.ext())
    }
}

/// The CRC-32 of PNG chunks (ISO 3309, reflected polynomial 0xEDB88320).
fn crc32(bytes: &[u8]) -> u32 {
    let mut c = 0xFFFF_FFFFu32;
    for &b in bytes {
        c ^= b as u32;
        for _ in 0..8 {
            c = if c & 1 != 0 {
                (c >> 1) ^ 0xEDB8_8320
            } else {
                c >> 1
            };
        }
    }
    !c
}

/// Encodes the RGB buffer as a PNG (best compression: the figures are mostly flat colour and
/// get committed) with a pHYs chunk saying `dpi`, so that layout programs place it at its size.
pub(crate) fn encode_png(path: &Path, w: u32, h: u32, rgb: Vec<u8>, dpi: f64) -> Result<Vec<u8>> {
    let render_err = |message: String| Error::Render {
        path: path.display().to_string(),
        message,
    };
    let img =
        image::RgbImage::from_raw(w, h, rgb).ok_or_else(|| render_err("buffer size".into()))?;
    let mut png = Vec::new();
    let enc = image::codecs::png::PngEncoder::new_with_quality(
        &mut png,
        image::codecs::png::CompressionType::Best,
        image::codecs::png::FilterType::Adaptive,
    );
    img.write_with_encoder(enc)
        .map_err(|e| render_err(format!("{e:?}")))?;
    // pHYs goes before the image data: right after IHDR (8-byte signature + 25-byte chunk).
    let per_metre = (dpi / 0.0254).round() as u32;
    let mut chunk = Vec::with_capacity(21);
    chunk.extend_from_slice(&9u32.to_be_bytes());
    chunk.extend_from_slice(b"pHYs");
    chunk.extend_from_slice(&per_metre.to_be_bytes());
    chunk.extend_from_slice(&per_metre.to_be_bytes());
    chunk.push(1); // unit: metre
    let crc = crc32(&chunk[4..]);
    chunk.extend_from_slice(&crc.to_be_bytes());
    let at = 8 + 25;
    if png.len() < at || &png[12..16] != b"IHDR" {
        return Err(render_err("the PNG encoder wrote no IHDR first".into()));
    }
    png.splice(at..at, chunk);
    Ok(png)
}

/// The SVG as written: the page size in millimetres (pixels / dpi) over the pixel view box,
/// and text in the bundled font's family first (then any sans-serif).
pub(crate) fn finish_svg(svg: &str, pixels: (u32, u32), dpi: f64) -> String {
    let (wmm, hmm) = FigureOptions {
        dpi,
        ..FigureOptions::default()
    }
    .page_mm(pixels);
    let head = format!(
        "<svg width=\"{}\" height=\"{}\" viewBox",
        pixels.0, pixels.1
    );
    let page = format!("<svg width=\"{wmm:.3}mm\" height=\"{hmm:.3}mm\" viewBox");
    svg.replacen(&head, &page, 1).replace(
        &format!("font-family=\"{}\"", super::style::FONT),
        &format!("font-family=\"{FONT_FAMILY}, sans-serif\""),
    )
}

/// Converts the SVG to a one-page PDF of its page size (svg2pdf over usvg); text stays text,
/// in the bundled font, embedded as a subset.
pub(crate) fn svg_to_pdf(path: &Path, svg: &str) -> Result<Vec<u8>> {
    let render_err = |message: String| Error::Render {
        path: path.display().to_string(),
        message,
    };
    let mut fonts = usvg::fontdb::Database::new();
    fonts.load_font_data(FONT_BYTES.to_vec());
    fonts.set_sans_serif_family(FONT_FAMILY);
    let options = usvg::Options {
        fontdb: Arc::new(fonts),
        ..usvg::Options::default()
    };
    let tree = usvg::Tree::from_str(svg, &options).map_err(|e| render_err(format!("{e}")))?;
    // usvg reads mm at 96 px per inch; the same dpi here maps those pixels back to points.
    let page = svg2pdf::PageOptions { dpi: options.dpi };
    svg2pdf::to_pdf(&tree, svg2pdf::ConversionOptions::default(), page)
        .map_err(|e| render_err(format!("{e}")))
}
