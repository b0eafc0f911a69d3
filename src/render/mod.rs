//! Response maps rendered off-screen to PNG, like journal figures.
//!
//! No display and no system fonts: DejaVu Sans is bundled (`assets/fonts/`) and registered with
//! plotters' ab_glyph backend on first use. One file per plot kind:
//!
//! | kind | file | what |
//! |------|------|------|
//! | 1 `velocity-band` | [`velocity_band`] | max–mean–min of δ1' against Ω (Figs. 3a, 7a, 12a) |
//! | 2 `displacement-band` | [`displacement_band`] | max–min of δ2 against Ω (Figs. 3b, 7b) |
//! | 3 `rms` | [`rms`] | δ2 rms against Ω, several series overlaid (Figs. 12b, 14b, 17b) |
//! | 4 `time` | [`time_history`] | T_e, δ1', T_f, δ2 over periods, methods overlaid (Figs. 6, 10, 13) |
//! | 5 `spectrum` | [`spectrum`] | FFT of δ2 as amplitude per harmonic (Fig. 15) |
//! | 6 `harmonic-map` | [`harmonic_map`] | n × Ω × |b_n|: waterfall and heat map (Figs. 16, 19) |
//! | 7 `atlas` | [`atlas`] | Ω × a parameter heat map with colour bar (atlas.csv) |
//! | 8 `den-hartog` | [`den_hartog`] | magnification, MHBM nh = 12, 24, 48 against the closed form (Fig. 18) |
//!
//! Every drawing function returns the pixel geometry of its panels ([`PanelMap`]), so tests
//! can map a data point to its pixel and check what was drawn there.

pub mod atlas;
pub mod backend;
pub mod colormap;
pub mod data;
pub mod den_hartog;
pub mod displacement_band;
pub mod driveline;
pub mod figure;
pub mod harmonic_map;
pub mod omega_plot;
pub mod rms;
pub mod spectrum;
pub mod style;
pub mod time_history;
pub mod velocity_band;

pub use data::{AtlasData, TimeHistoryData};
pub use figure::{FigureFile, FigureOptions, Format, Length};
pub use omega_plot::{Curve, CurveStyle};

use crate::error::{Error, Result};
use crate::results::write::write_atomic;
use crate::results::{Annotations, SweepTable};
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::{Path, PathBuf};

/// The drawing surface every kind draws on: a bitmap or an SVG document ([`backend`]).
pub type Area<'a> = DrawingArea<backend::FigureBackend<'a>, Shift>;

/// Where a panel's data land in pixels: for tests and for overlays.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct PanelMap {
    /// Data range of the x axis (as drawn; log10 of the data when `log_x`).
    pub x_range: (f64, f64),
    /// Data range of the y axis (as drawn; log10 of the data when `log_y`).
    pub y_range: (f64, f64),
    /// The x axis is logarithmic: [`PanelMap::to_pixel`] takes log10 of x first.
    pub log_x: bool,
    /// The y axis is logarithmic: [`PanelMap::to_pixel`] takes log10 of y first.
    pub log_y: bool,
    /// Pixel box of the plotting area: (left, top, right, bottom), inclusive, in image pixels.
    pub pixels: (i32, i32, i32, i32),
    /// What was drawn where (legend, curves, labels), recorded while drawing; empty for
    /// panels that do not record it.
    pub layout: PanelLayout,
}

/// A box in image pixels: (left, top, right, bottom), inclusive.
pub type PixelBox = (i32, i32, i32, i32);

/// The geometry of a panel as drawn, in image pixels: what a layout check needs.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct PanelLayout {
    /// The legend's box, if a legend was drawn.
    pub legend: Option<PixelBox>,
    /// Each drawn curve as polylines (one per drawn run), clipped to the plotting area.
    pub curves: Vec<Vec<(i32, i32)>>,
    /// Boxes of the text labels drawn in the plotting area (Ω = 1/n guides, peak classes).
    pub labels: Vec<PixelBox>,
    /// Boxes of the point markers drawn in the plotting area (peaks, bifurcations).
    pub markers: Vec<PixelBox>,
}

impl PanelLayout {
    /// Whether box `a` and box `b` share a pixel.
    pub fn boxes_meet(a: PixelBox, b: PixelBox) -> bool {
        a.0 <= b.2 && b.0 <= a.2 && a.1 <= b.3 && b.1 <= a.3
    }

    /// Whether the segment p–q passes through box `b` (Liang–Barsky clipping).
    pub fn segment_meets(p: (i32, i32), q: (i32, i32), b: PixelBox) -> bool {
        let (x0, y0) = (p.0 as f64, p.1 as f64);
        let (dx, dy) = ((q.0 - p.0) as f64, (q.1 - p.1) as f64);
        let (mut t0, mut t1) = (0.0f64, 1.0f64);
        for (den, num) in [
            (-dx, x0 - b.0 as f64),
            (dx, b.2 as f64 - x0),
            (-dy, y0 - b.1 as f64),
            (dy, b.3 as f64 - y0),
        ] {
            if den == 0.0 {
                if num < 0.0 {
                    return false;
                }
            } else {
                let t = num / den;
                if den < 0.0 {
                    t0 = t0.max(t);
                } else {
                    t1 = t1.min(t);
                }
                if t0 > t1 {
                    return false;
                }
            }
        }
        true
    }

    /// What the legend box covers: descriptions of each curve, label or marker it meets
    /// (empty: the legend is clear, or there is none).
    pub fn legend_conflicts(&self) -> Vec<String> {
        let Some(l) = self.legend else {
            return Vec::new();
        };
        let mut out = Vec::new();
        for (k, c) in self.curves.iter().enumerate() {
            if c.windows(2).any(|w| Self::segment_meets(w[0], w[1], l))
                || (c.len() == 1 && Self::boxes_meet((c[0].0, c[0].1, c[0].0, c[0].1), l))
            {
                out.push(format!("curve run {k}"));
            }
        }
        for b in &self.labels {
            if Self::boxes_meet(*b, l) {
                out.push(format!("label at {b:?}"));
            }
        }
        for b in &self.markers {
            if Self::boxes_meet(*b, l) {
                out.push(format!("marker at {b:?}"));
            }
        }
        out
    }
}

impl PanelMap {
    /// The map of a chart whose drawn axes span `x_range` × `y_range` (already log10 where
    /// `log_x`/`log_y`), from its coordinate spec.
    pub(crate) fn of_coord(
        coord: &Cartesian2d<RangedCoordf64, RangedCoordf64>,
        x_range: (f64, f64),
        y_range: (f64, f64),
        log_x: bool,
        log_y: bool,
    ) -> PanelMap {
        let (l, b) = coord.translate(&(x_range.0, y_range.0));
        let (r, t) = coord.translate(&(x_range.1, y_range.1));
        PanelMap {
            x_range,
            y_range,
            log_x,
            log_y,
            pixels: (l, t, r, b),
            layout: PanelLayout::default(),
        }
    }

    /// [`PanelMap::of_coord`] for linear axes.
    pub(crate) fn linear(
        coord: &Cartesian2d<RangedCoordf64, RangedCoordf64>,
        x_range: (f64, f64),
        y_range: (f64, f64),
    ) -> PanelMap {
        PanelMap::of_coord(coord, x_range, y_range, false, false)
    }

    /// The pixel of a data point (x, y), or None when it lies outside the axes.
    pub fn to_pixel(&self, x: f64, y: f64) -> Option<(i32, i32)> {
        let tx = if self.log_x { x.log10() } else { x };
        let ty = if self.log_y { y.log10() } else { y };
        let (l, t, r, b) = self.pixels;
        let fx = (tx - self.x_range.0) / (self.x_range.1 - self.x_range.0);
        let fy = (ty - self.y_range.0) / (self.y_range.1 - self.y_range.0);
        if !(0.0..=1.0).contains(&fx) || !(0.0..=1.0).contains(&fy) {
            return None;
        }
        Some((
            l + (fx * (r - l) as f64).round() as i32,
            b - (fy * (b - t) as f64).round() as i32,
        ))
    }
}

/// What a render call produced.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct RenderInfo {
    /// The file written (PNG, SVG or PDF).
    pub path: PathBuf,
    /// Its format.
    pub format: Format,
    /// Drawing width in pixels (a vector figure's user units).
    pub width: u32,
    /// Drawing height in pixels.
    pub height: u32,
    /// The pixel map of each panel, top to bottom (empty for the 3-D waterfall, which has no
    /// linear map).
    pub panels: Vec<PanelMap>,
}

/// The pixel box (left, top, right, bottom) of a chart whose axes span `x` × `y`.
pub(crate) fn plot_box(
    coord: &Cartesian2d<RangedCoordf64, RangedCoordf64>,
    x: (f64, f64),
    y: (f64, f64),
) -> PixelBox {
    let (l, b) = coord.translate(&(x.0, y.0));
    let (r, t) = coord.translate(&(x.1, y.1));
    (l, t, r, b)
}

/// Turns any plotters error into a render error naming the output.
pub(crate) fn draw_err<E: std::fmt::Debug>(path: &Path) -> impl Fn(E) -> Error + '_ {
    move |e| Error::Render {
        path: path.display().to_string(),
        message: format!("{e:?}"),
    }
}

/// A plotters error without a path (inside drawing code); the caller adds the path.
pub(crate) fn perr<E: std::fmt::Debug>(e: E) -> Error {
    Error::Render {
        path: String::new(),
        message: format!("{e:?}"),
    }
}

/// Draws a figure whose own size is `size` pixels (resized as `out` asks), and writes it
/// whole (atomically) in `out`'s format: a PNG from the bitmap, an SVG document, or a PDF
/// converted from that same SVG.
pub fn render_figure(
    out: &FigureFile,
    size: (u32, u32),
    draw: impl FnOnce(&Area) -> Result<Vec<PanelMap>>,
) -> Result<RenderInfo> {
    style::ensure_fonts();
    let path = out.path();
    let (w, h) = out.options.pixel_size(size);
    let in_path = |e: Error| match e {
        Error::Render { message, .. } => Error::Render {
            path: path.display().to_string(),
            message,
        },
        e => e,
    };
    let panels = match out.options.format {
        Format::Png => {
            let mut buf = vec![255u8; (w * h * 3) as usize];
            let panels = {
                let backend =
                    backend::FigureBackend::Bitmap(BitMapBackend::with_buffer(&mut buf, (w, h)));
                let area = backend.into_drawing_area();
                area.fill(&WHITE).map_err(draw_err(&path))?;
                let panels = draw(&area).map_err(in_path)?;
                area.present().map_err(draw_err(&path))?;
                panels
            };
            let png = figure::encode_png(&path, w, h, buf, out.options.dpi)?;
            write_atomic(&path, &png)?;
            panels
        }
        Format::Svg | Format::Pdf => {
            let mut svg = String::new();
            let panels = {
                let backend =
                    backend::FigureBackend::Svg(SVGBackend::with_string(&mut svg, (w, h)));
                let area = backend.into_drawing_area();
                area.fill(&WHITE).map_err(draw_err(&path))?;
                let panels = draw(&area).map_err(in_path)?;
                area.present().map_err(draw_err(&path))?;
                panels
            };
            let svg = figure::finish_svg(&svg, (w, h), out.options.dpi);
            let bytes = if out.options.format == Format::Svg {
                svg.into_bytes()
            } else {
                figure::svg_to_pdf(&path, &svg)?
            };
            write_atomic(&path, &bytes)?;
            panels
        }
    };
    Ok(RenderInfo {
        path,
        format: out.options.format,
        width: w,
        height: h,
        panels,
    })
}

/// The plot kinds of `stickslip plot --kind`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Kind {
    /// Kind 1: the max–mean–min band of δ1' against Ω ([`velocity_band`]).
    VelocityBand,
    /// Kind 2: the max–min band of δ2 against Ω ([`displacement_band`]).
    DisplacementBand,
    /// Kind 3: δ2 rms against Ω ([`rms`]).
    Rms,
    /// Kind 4: T_e, δ1', T_f and δ2 against τ ([`time_history`]).
    Time,
    /// Kind 5: the spectrum |b_n| of δ2 with its last period ([`spectrum`]).
    Spectrum,
    /// Kind 6: the heat map of |b_n| of δ2 over n × Ω ([`harmonic_map::render_heat`]).
    HarmonicMap,
    /// Kind 6 as a 3-D waterfall, one |b_n|(Ω) curve per n ([`harmonic_map::render_waterfall`]).
    HarmonicWaterfall,
    /// Kind 7: an atlas.csv as an Ω × parameter heat map ([`atlas`]).
    Atlas,
    /// Kind 8: Den Hartog's magnification factor against the closed form ([`den_hartog`]).
    DenHartog,
}

impl Kind {
    /// Every kind, by number (the waterfall after the heat map).
    pub const ALL: [Kind; 9] = [
        Kind::VelocityBand,
        Kind::DisplacementBand,
        Kind::Rms,
        Kind::Time,
        Kind::Spectrum,
        Kind::HarmonicMap,
        Kind::HarmonicWaterfall,
        Kind::Atlas,
        Kind::DenHartog,
    ];

    /// The kebab-case name that `--kind` and the serialized form use.
    pub fn as_str(self) -> &'static str {
        match self {
            Kind::VelocityBand => "velocity-band",
            Kind::DisplacementBand => "displacement-band",
            Kind::Rms => "rms",
            Kind::Time => "time",
            Kind::Spectrum => "spectrum",
            Kind::HarmonicMap => "harmonic-map",
            Kind::HarmonicWaterfall => "harmonic-waterfall",
            Kind::Atlas => "atlas",
            Kind::DenHartog => "den-hartog",
        }
    }

    /// Accepts the name or the kind's number (1-8; 6 is the heat map, `harmonic-waterfall`
    /// its 3-D twin); errs with the accepted names on anything else.
    pub fn parse(s: &str) -> std::result::Result<Kind, crate::error::InvalidInput> {
        let by_number = match s {
            "1" => Some(Kind::VelocityBand),
            "2" => Some(Kind::DisplacementBand),
            "3" => Some(Kind::Rms),
            "4" => Some(Kind::Time),
            "5" => Some(Kind::Spectrum),
            "6" => Some(Kind::HarmonicMap),
            "7" => Some(Kind::Atlas),
            "8" => Some(Kind::DenHartog),
            _ => None,
        };
        by_number
            .or_else(|| Kind::ALL.into_iter().find(|k| k.as_str() == s))
            .ok_or_else(|| {
                crate::error::InvalidInput::new(
                    "kind",
                    s,
                    "1-8 or one of velocity-band, displacement-band, rms, time, spectrum, \
                     harmonic-map, harmonic-waterfall, atlas, den-hartog",
                )
            })
    }
}

/// Options of `plot`.
#[derive(Debug, Clone, Default)]
pub struct PlotOptions {
    /// Log scale: of the colour for heat maps, of the amplitude axis otherwise.
    pub log: bool,
    /// A title; by default one is made from the parameters in the sibling JSON, or the file name.
    pub title: Option<String>,
    /// Format, size and resolution of the figure.
    pub figure: FigureOptions,
    /// The slice of an atlas of several parameters to draw: `(name, value)` for every
    /// parameter but one (`plot --at tp=1.4`).
    pub at: Vec<(String, f64)>,
}

/// The Ω × one-parameter plane of an atlas.csv of several parameters: the rows where every
/// `at` parameter has its value, without those columns. A 1-parameter atlas is returned as it
/// is (with `at` empty). Errs naming the parameters to fix, or the values that exist.
pub fn atlas_slice(
    table: &crate::results::write::Table,
    input: &Path,
    at: &[(String, f64)],
) -> Result<crate::results::write::Table> {
    use crate::results::write::Table;
    let bad = |value: String, allowed: String| -> crate::error::Error {
        crate::error::InvalidInput::new("at", value, allowed).into()
    };
    let end = table
        .column("converged")
        .filter(|&c| c >= 2 && table.header[0] == "omega")
        .ok_or_else(|| crate::error::Error::ResultFile {
            path: input.display().to_string(),
            message: "an atlas.csv starts with the columns omega, <parameters...>, converged"
                .into(),
        })?;
    let params: Vec<&str> = table.header[1..end].iter().map(|s| s.as_str()).collect();
    for (name, _) in at {
        if !params.contains(&name.as_str()) {
            return Err(bad(
                name.clone(),
                format!(
                    "NAME=VALUE with NAME one of this atlas's parameters: {}",
                    params.join(", ")
                ),
            ));
        }
    }
    let free: Vec<&str> = params
        .iter()
        .copied()
        .filter(|p| !at.iter().any(|(n, _)| n == p))
        .collect();
    if free.len() != 1 {
        return Err(bad(
            at.iter().map(|(n, v)| format!("{n}={v}")).collect::<Vec<_>>().join(" "),
            format!(
                "--at NAME=VALUE for all but one of the atlas's parameters ({}): the plot is Omega x one parameter",
                params.join(", ")
            ),
        ));
    }
    if at.is_empty() {
        return Ok(table.clone());
    }
    let cols: Vec<(usize, f64)> = at
        .iter()
        .map(|(n, v)| (table.column(n).expect("checked"), *v))
        .collect();
    let close = |text: &str, v: f64| {
        text.parse::<f64>()
            .is_ok_and(|x| (x - v).abs() <= 1e-9 * (1.0 + v.abs()))
    };
    let keep: Vec<usize> = (0..table.header.len())
        .filter(|c| !cols.iter().any(|(k, _)| k == c))
        .collect();
    let rows: Vec<Vec<String>> = table
        .rows
        .iter()
        .filter(|r| cols.iter().all(|(c, v)| close(&r[*c], *v)))
        .map(|r| keep.iter().map(|&c| r[c].clone()).collect())
        .collect();
    if rows.is_empty() {
        let (c, v) = cols
            .iter()
            .find(|(c, v)| !table.rows.iter().any(|r| close(&r[*c], *v)))
            .unwrap_or(&cols[0]);
        let mut values: Vec<f64> = table
            .rows
            .iter()
            .filter_map(|r| r[*c].parse().ok())
            .collect();
        values.sort_by(f64::total_cmp);
        values.dedup();
        let shown: Vec<String> = values.iter().take(12).map(|x| x.to_string()).collect();
        return Err(bad(
            format!("{}={v}", table.header[*c]),
            format!(
                "a value on the atlas's grid: {}{}",
                shown.join(", "),
                if values.len() > 12 { ", ..." } else { "" }
            ),
        ));
    }
    Ok(Table {
        header: keep.iter().map(|&c| table.header[c].clone()).collect(),
        rows,
    })
}

/// Renders any written result file again (`stickslip plot FILE.csv --kind K`).
pub fn plot_file(input: &Path, kind: Kind, out: &Path, opts: &PlotOptions) -> Result<RenderInfo> {
    let out = &FigureFile::new(out, opts.figure);
    let table = crate::results::write::Table::read(input)?;
    let title = opts.title.clone().unwrap_or_else(|| data::title_for(input));
    if crate::results::driveline::DrivelineTable::is_driveline_header(&table.header) {
        let d = crate::results::driveline::DrivelineTable::from_table(&table)?;
        return match kind {
            Kind::VelocityBand => driveline::render_slip(out, &d),
            Kind::Rms => driveline::render_twist(out, &d, &title),
            _ => Err(crate::error::InvalidInput::new(
                "kind",
                kind.as_str(),
                "velocity-band (every clutch's slip) or rms (every spring's twist) for a driveline sweep.csv",
            )
            .into()),
        };
    }
    // The columns each kind draws: a file without them is refused, not drawn empty.
    let needs: &[&str] = match kind {
        Kind::VelocityBand => &["d1p_max", "d1p_min"],
        Kind::DisplacementBand => &["d2_max", "d2_min"],
        Kind::Rms => &["d2_rms"],
        Kind::DenHartog => &["magnification"],
        Kind::HarmonicMap | Kind::HarmonicWaterfall => &["d2_amp_0"],
        Kind::Atlas => &["d2_rms"],
        Kind::Time | Kind::Spectrum => &[],
    };
    if let Some(c) = needs.iter().find(|c| table.column(c).is_none()) {
        return Err(crate::error::Error::ResultFile {
            path: input.display().to_string(),
            message: format!(
                "no column `{c}`: --kind {} draws it (is this the file that kind is for?)",
                kind.as_str()
            ),
        });
    }
    match kind {
        Kind::VelocityBand | Kind::DisplacementBand | Kind::Rms | Kind::DenHartog => {
            let d = SweepTable::from_table(&table, input)?;
            let params = data::sibling_params(input);
            let ann = Annotations::for_sweep(&d, params.as_ref(), data::sibling_labels(input));
            match kind {
                Kind::VelocityBand => velocity_band::render(out, &d, &ann, &title),
                Kind::DisplacementBand => displacement_band::render(out, &d, &ann, &title),
                Kind::Rms => rms::render(
                    out,
                    &[rms::RmsSeries::from_sweep(
                        &d,
                        &ann.labels,
                        "MHBM",
                        CurveStyle::line(0),
                    )],
                    &ann,
                    &title,
                    opts.log,
                ),
                _ => {
                    let series = [den_hartog::MagnificationSeries::from_sweep(
                        &d,
                        &format!("MHBM, nh = {}", d.harmonics),
                        den_hartog::nh_style(0),
                    )?];
                    let closed =
                        den_hartog::closed_form(&series, params.map(|p| p.tp).unwrap_or(1.25));
                    den_hartog::render(out, &series, &closed, &title)
                }
            }
        }
        Kind::HarmonicMap | Kind::HarmonicWaterfall => {
            let d = SweepTable::from_table(&table, input)?;
            let m = harmonic_map::HarmonicMap::from_sweep(&d)?;
            if kind == Kind::HarmonicMap {
                harmonic_map::render_heat(out, &m, &title, opts.log)
            } else {
                harmonic_map::render_waterfall(out, &m, &title)
            }
        }
        Kind::Atlas => {
            let plane = atlas_slice(&table, input, &opts.at)?;
            let a = AtlasData::from_table(&plane, input, "d2_rms")?;
            // The boundary of the slice: the sibling parameters with the slice's values.
            let boundary = data::sibling_params(input)
                .and_then(|mut p| {
                    for (n, v) in &opts.at {
                        p.set_by_name(n, *v).ok()?;
                    }
                    Some(p)
                })
                .map(|p| atlas::boundary_points(&p, &a))
                .unwrap_or_default();
            let title = if opts.at.is_empty() || opts.title.is_some() {
                title
            } else {
                let at: Vec<String> = opts.at.iter().map(|(n, v)| format!("{n} = {v}")).collect();
                format!("{title}, at {}", at.join(", "))
            };
            atlas::render(out, &a, &boundary, &title, opts.log)
        }
        Kind::Time => {
            let t = TimeHistoryData::from_table(&table, input)?;
            time_history::render(out, &t, &title)
        }
        Kind::Spectrum => {
            let t = TimeHistoryData::from_table(&table, input)?;
            spectrum::render(out, &t, &title, 12)
        }
    }
}

/// Renders kinds 1, 3 and 6 next to a sweep.csv: `velocity_band`, `rms`, `harmonic_map`
/// (`.png`, `.svg` or `.pdf` as `figure` says) in `dir`, marked with `ann`. The `sweep` command calls this unless
/// `--no-plots`.
pub fn standard_maps(
    dir: &Path,
    data: &SweepTable,
    ann: &Annotations,
    params: &crate::params::Params,
    figure: &FigureOptions,
) -> Result<Vec<RenderInfo>> {
    let title = style::params_title(params, data.harmonics);
    let mut out = vec![
        velocity_band::render(&figure.file(dir, "velocity_band"), data, ann, &title)?,
        rms::render(
            &figure.file(dir, "rms"),
            &[rms::RmsSeries::from_sweep(
                data,
                &ann.labels,
                "MHBM",
                CurveStyle::line(0),
            )],
            ann,
            &title,
            false,
        )?,
    ];
    let map = harmonic_map::HarmonicMap::from_sweep(data)?;
    out.push(harmonic_map::render_heat(
        &figure.file(dir, "harmonic_map"),
        &map,
        &title,
        true,
    )?);
    Ok(out)
}
