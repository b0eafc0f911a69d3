//! Drawing one Ω panel: its data window, the mesh, then the layers in order (pure stick,
//! the 1/n guides, bands, curves, bifurcation symbols, peaks, points that did not converge)
//! and the legend.

use super::*;

/// The data window of a panel: Ω from `x0` to `x1`, the (log10 where `log`) y from `y0` to
/// `y1`, with head room for the legend and the 1/n labels unless the plot fixes its range.
#[derive(Debug, Clone, Copy)]
struct Window {
    x0: f64,
    x1: f64,
    y0: f64,
    y1: f64,
    log: bool,
}

fn window(plot: &OmegaPlot) -> Window {
    let log = plot.log_y;
    // Ranges from the drawable data.
    let mut xs: Vec<f64> = Vec::new();
    let mut ys: Vec<f64> = Vec::new();
    for c in &plot.curves {
        for i in 0..c.x.len() {
            xs.push(c.x[i]);
            if c.ok[i] {
                ys.push(ty(log, c.y[i]));
            }
        }
    }
    for b in &plot.bands {
        xs.extend(&b.x);
        for i in 0..b.x.len() {
            if b.ok[i] {
                ys.push(ty(log, b.lo[i]));
                ys.push(ty(log, b.hi[i]));
            }
        }
    }
    let (x0, x1) = plot
        .x_range
        .unwrap_or_else(|| crate::results::table::span(&xs));
    let (mut y0, mut y1) = plot
        .y_range
        .map(|(a, b)| (ty(log, a), ty(log, b)))
        .unwrap_or_else(|| crate::results::table::span(&ys));
    if plot.y_range.is_none() {
        let pad = if y1 > y0 { 0.06 * (y1 - y0) } else { 0.5 };
        y0 -= pad;
        // Head room for the legend and the 1/n labels.
        y1 += 2.5 * pad;
    }
    let (x0, x1) = if x1 > x0 {
        (x0, x1)
    } else {
        (x0 - 0.5, x0 + 0.5)
    };
    Window {
        x0,
        x1,
        y0,
        y1,
        log,
    }
}

/// The chart of an Ω panel.
type Chart<'a, 'b> = ChartContext<
    'a,
    super::super::backend::FigureBackend<'b>,
    Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
>;

/// The sample drawn beside a legend entry.
#[derive(Debug, Clone, Copy)]
enum Glyph {
    /// A filled swatch (stick shading, bands).
    Swatch(RGBAColor),
    /// A curve's line sample and marker.
    Line(CurveStyle, Option<Marker>),
    /// A lone marker.
    Mark(Marker, i32, RGBColor),
    /// The dash pattern of unstable stretches.
    Unstable,
}

/// One legend entry.
#[derive(Debug, Clone)]
struct Entry {
    label: String,
    glyph: Glyph,
}

/// The legend's font.
fn legend_font() -> TextStyle<'static> {
    (style::FONT, style::LEGEND_SIZE).into_font().color(&BLACK)
}

/// The font of the guide and peak labels in the plotting area.
fn small_font() -> FontDesc<'static> {
    (style::FONT, style::LEGEND_SIZE - 2).into_font()
}

/// Legend geometry, in pixels: padding inside the box, the sample's width, the row height.
const LEGEND_PAD: i32 = 8;
const LEGEND_SAMPLE: i32 = 30;
const LEGEND_ROW: i32 = 24;
/// The legend's distance from the plotting area's edges and from whatever it avoids.
const LEGEND_MARGIN: i32 = 10;

/// The size of the legend box of `entries`.
fn legend_size(area: &Area, entries: &[Entry]) -> Result<(i32, i32)> {
    let mut w = 0i32;
    for e in entries {
        let (tw, _) = area
            .estimate_text_size(&e.label, &legend_font())
            .map_err(perr)?;
        w = w.max(tw as i32);
    }
    Ok((
        2 * LEGEND_PAD + LEGEND_SAMPLE + 8 + w,
        2 * LEGEND_PAD + LEGEND_ROW * entries.len() as i32,
    ))
}

/// What the legend must keep clear of, in image pixels, for the window `w`.
struct Obstacles {
    layout: PanelLayout,
    /// The lowest pixel row of the labels and markers that hang from the top edge (guide
    /// labels, peak ticks): the legend goes below them.
    top_band: i32,
}

/// A guide label to draw: its Ω, text and box (image pixels).
struct GuideLabel {
    omega: f64,
    text: String,
    bbox: PixelBox,
}

/// A peak glyph to draw: marker centre (image pixels), label and its box.
struct PeakGlyph {
    at: (i32, i32),
    marker: Marker,
    color: RGBColor,
    text: String,
    text_at: (i32, i32),
    bbox: PixelBox,
}

/// The peaks in the window, with where their marker and label go.
fn peak_glyphs(
    coord: &Cartesian2d<
        plotters::coord::types::RangedCoordf64,
        plotters::coord::types::RangedCoordf64,
    >,
    area: &Area,
    plot: &OmegaPlot,
    w: Window,
) -> Result<Vec<PeakGlyph>> {
    let Window {
        x0, x1, y1, log, ..
    } = w;
    let mut out = Vec::new();
    for p in &plot.annotations.peaks {
        if !(x0..=x1).contains(&p.omega) {
            continue;
        }
        let (color, m) = peak_style(&p.kind);
        let at = if plot.peaks_on_curve {
            let y = ty(log, p.value);
            if !y.is_finite() {
                continue;
            }
            let (px, py) = coord.translate(&(p.omega, y));
            (px, py - 14)
        } else {
            let (px, py) = coord.translate(&(p.omega, y1));
            (px, py + 30)
        };
        let text = p.kind.label();
        let (tw, th) = area
            .estimate_text_size(&text, &TextStyle::from(small_font()))
            .map_err(perr)?;
        let text_at = (at.0 + 9, at.1 - 22);
        out.push(PeakGlyph {
            at,
            marker: m,
            color,
            bbox: (
                text_at.0,
                text_at.1,
                text_at.0 + tw as i32,
                text_at.1 + th as i32,
            ),
            text,
            text_at,
        });
    }
    Ok(out)
}

/// The guide labels that fit: each 1/n once, none where a peak label already says it, none
/// that would touch a label already placed (the guides are thinned, not the lines).
fn guide_labels(
    coord: &Cartesian2d<
        plotters::coord::types::RangedCoordf64,
        plotters::coord::types::RangedCoordf64,
    >,
    area: &Area,
    plot: &OmegaPlot,
    w: Window,
    peaks: &[PeakGlyph],
) -> Result<Vec<GuideLabel>> {
    let Window { x0, x1, y1, .. } = w;
    let mut guides: Vec<usize> = plot.annotations.guides.clone();
    guides.sort();
    guides.dedup();
    let (left, top) = coord.translate(&(x0, y1));
    let right = coord.translate(&(x1, y1)).0;
    let mut out: Vec<GuideLabel> = Vec::new();
    // Large Ω (small n) first: the labels that matter most are kept when crowded.
    for &n in &guides {
        let omega = 1.0 / n as f64;
        if !(x0..=x1).contains(&omega) {
            continue;
        }
        let text = format!("1/{n}");
        if peaks.iter().any(|p| p.text == text) {
            continue;
        }
        let (tw, th) = area
            .estimate_text_size(&text, &TextStyle::from(small_font()))
            .map_err(perr)?;
        let px = coord.translate(&(omega, y1)).0;
        let (tw, th) = (tw as i32, th as i32);
        let bbox = (px - tw / 2, top + 2, px + tw / 2, top + 2 + th);
        if bbox.0 < left + 2 || bbox.2 > right - 2 {
            continue;
        }
        // A gap of 6 pixels keeps neighbours legible apart.
        let padded = (bbox.0 - 6, bbox.1, bbox.2 + 6, bbox.3);
        if out.iter().any(|g| PanelLayout::boxes_meet(g.bbox, padded))
            || peaks
                .iter()
                .any(|p| PanelLayout::boxes_meet(p.bbox, padded))
        {
            continue;
        }
        out.push(GuideLabel { omega, text, bbox });
    }
    Ok(out)
}

/// The curves (and band edges) as pixel polylines, and the point markers, in window `w`.
fn obstacles(
    coord: &Cartesian2d<
        plotters::coord::types::RangedCoordf64,
        plotters::coord::types::RangedCoordf64,
    >,
    area: &Area,
    plot: &OmegaPlot,
    w: Window,
) -> Result<Obstacles> {
    let log = w.log;
    let (l, t, r, b) = {
        let (l, b) = coord.translate(&(w.x0, w.y0));
        let (r, t) = coord.translate(&(w.x1, w.y1));
        (l, t, r, b)
    };
    let inside = |p: (i32, i32)| p.0 >= l && p.0 <= r && p.1 >= t && p.1 <= b;
    let mut layout = PanelLayout::default();
    let polyline = |pts: Vec<(f64, f64)>, layout: &mut PanelLayout| {
        let px: Vec<(i32, i32)> = pts
            .into_iter()
            .filter(|p| p.1.is_finite())
            .map(|p| coord.translate(&p))
            .collect();
        if !px.is_empty() {
            layout.curves.push(px);
        }
    };
    for c in &plot.curves {
        for seg in c.styled_segments() {
            let pts: Vec<(f64, f64)> = seg.points.iter().map(|&(x, y)| (x, ty(log, y))).collect();
            if let Some(m) = c.style.marker {
                let s = c.style.marker_size as i32;
                for p in pts.iter().step_by(c.style.marker_every.max(1)) {
                    if !p.1.is_finite() {
                        continue;
                    }
                    let q = coord.translate(p);
                    if inside(q) {
                        let _ = m;
                        layout.markers.push((q.0 - s, q.1 - s, q.0 + s, q.1 + s));
                    }
                }
            }
            if c.style.line {
                polyline(pts, &mut layout);
            }
        }
    }
    for band in &plot.bands {
        for edge in [&band.lo, &band.hi] {
            let cv = Curve::new(
                "",
                band.x.clone(),
                edge.clone(),
                band.ok.clone(),
                CurveStyle::line(0),
            );
            for seg in cv.segments() {
                polyline(
                    seg.into_iter().map(|(x, y)| (x, ty(log, y))).collect(),
                    &mut layout,
                );
            }
        }
    }
    for sp in &plot.specials {
        let y = ty(log, sp.y);
        if (w.x0..=w.x1).contains(&sp.omega) && y.is_finite() {
            let q = coord.translate(&(sp.omega, y));
            layout.markers.push((q.0 - 7, q.1 - 7, q.0 + 7, q.1 + 7));
        }
    }
    let peaks = peak_glyphs(coord, area, plot, w)?;
    let guides = guide_labels(coord, area, plot, w, &peaks)?;
    let mut top_band = t;
    for g in &guides {
        layout.labels.push(g.bbox);
        top_band = top_band.max(g.bbox.3);
    }
    for p in &peaks {
        layout.labels.push(p.bbox);
        layout
            .markers
            .push((p.at.0 - 7, p.at.1 - 7, p.at.0 + 7, p.at.1 + 7));
        if !plot.peaks_on_curve {
            top_band = top_band.max(p.at.1 + 7);
        }
    }
    // The × of points that did not converge sit on the Ω axis.
    for c in &plot.curves {
        for i in 0..c.x.len() {
            if !c.ok[i] && (w.x0..=w.x1).contains(&c.x[i]) {
                let (px, py) = coord.translate(&(c.x[i], w.y0));
                layout.markers.push((px - 5, py - 13, px + 5, py - 3));
            }
        }
    }
    Ok(Obstacles { layout, top_band })
}

/// The first legend box of `size` that meets nothing in `obs`, trying `first` and then the
/// other corners and edge midpoints; None when every place meets something.
fn place_legend(
    plot_box: PixelBox,
    size: (i32, i32),
    obs: &Obstacles,
    first: LegendAt,
) -> (PixelBox, usize) {
    let (l, _, r, b) = plot_box;
    let top = obs.top_band + LEGEND_MARGIN;
    let (w, h) = size;
    let left = l + LEGEND_MARGIN;
    let right = r - LEGEND_MARGIN - w;
    let centre = (l + r - w) / 2;
    let bottom = b - LEGEND_MARGIN - h;
    let middle = (top + bottom) / 2;
    let corner = |at: LegendAt| match at {
        LegendAt::UpperRight => (right, top),
        LegendAt::UpperLeft => (left, top),
        LegendAt::LowerRight => (right, bottom),
        LegendAt::LowerLeft => (left, bottom),
    };
    let mut candidates = vec![corner(first)];
    for at in [
        LegendAt::UpperRight,
        LegendAt::UpperLeft,
        LegendAt::LowerRight,
        LegendAt::LowerLeft,
    ] {
        candidates.push(corner(at));
    }
    candidates.extend([
        (centre, top),
        (centre, bottom),
        (right, middle),
        (left, middle),
    ]);
    let mut best: Option<(PixelBox, usize)> = None;
    for (x, y) in candidates {
        let bbox = (x, y, x + w, y + h);
        let trial = PanelLayout {
            legend: Some((
                bbox.0 - LEGEND_MARGIN / 2,
                bbox.1 - LEGEND_MARGIN / 2,
                bbox.2 + LEGEND_MARGIN / 2,
                bbox.3 + LEGEND_MARGIN / 2,
            )),
            ..obs.layout.clone()
        };
        let n = trial.legend_conflicts().len();
        if best.is_none_or(|(_, m)| n < m) {
            best = Some((bbox, n));
        }
        if n == 0 {
            break;
        }
    }
    best.unwrap_or(((l, top, l + w, top + h), usize::MAX))
}

/// The legend entries of the panel, in the order they are listed.
fn legend_entries(plot: &OmegaPlot, w: Window) -> Vec<Entry> {
    let mut out = Vec::new();
    let ann = &plot.annotations;
    if ann
        .stick_intervals
        .iter()
        .any(|iv| iv[1].min(w.x1) > iv[0].max(w.x0))
    {
        out.push(Entry {
            label: if ann.stick_source.is_empty() {
                "pure stick".into()
            } else {
                ann.stick_source.clone()
            },
            glyph: Glyph::Swatch(style::STICK_SHADE.to_rgba()),
        });
    }
    for b in &plot.bands {
        if !b.label.is_empty() && b.ok.iter().any(|&k| k) {
            out.push(Entry {
                label: b.label.clone(),
                glyph: Glyph::Swatch(b.color.mix(0.22)),
            });
        }
    }
    let mut any_unstable = false;
    let mut unstable_span = (f64::INFINITY, f64::NEG_INFINITY);
    for c in &plot.curves {
        let segs = c.styled_segments();
        for seg in &segs {
            if seg.unstable && seg.points.len() > 1 && c.style.line {
                any_unstable = true;
                for p in &seg.points {
                    unstable_span.0 = unstable_span.0.min(p.0);
                    unstable_span.1 = unstable_span.1.max(p.0);
                }
            }
        }
        if c.label.is_empty() {
            continue;
        }
        let drawable = segs
            .iter()
            .any(|s| s.points.iter().any(|p| ty(w.log, p.1).is_finite()));
        out.push(Entry {
            label: if drawable {
                c.label.clone()
            } else {
                format!("{} (no point to draw)", c.label)
            },
            glyph: Glyph::Line(c.style, c.style.marker),
        });
    }
    if any_unstable {
        // A stretch too narrow to see on the axis is named by its Ω span.
        let label = if unstable_span.1 - unstable_span.0 < 0.02 * (w.x1 - w.x0) {
            format!(
                "unstable (Floquet |μ| > 1): dashed; Ω ∈ [{:.4}, {:.4}]",
                unstable_span.0, unstable_span.1
            )
        } else {
            "unstable (Floquet |μ| > 1): dashed".to_string()
        };
        out.push(Entry {
            label,
            glyph: Glyph::Unstable,
        });
    }
    let mut kinds_seen: Vec<LabelKind> = Vec::new();
    for sp in &plot.specials {
        if (w.x0..=w.x1).contains(&sp.omega)
            && ty(w.log, sp.y).is_finite()
            && !kinds_seen.contains(&sp.kind)
        {
            kinds_seen.push(sp.kind);
        }
    }
    for k in kinds_seen {
        let (m, color, name) = label_style(k);
        out.push(Entry {
            label: name.into(),
            glyph: Glyph::Mark(m, 6, color),
        });
    }
    let shown: Vec<&crate::results::peaks::Peak> = ann
        .peaks
        .iter()
        .filter(|p| (w.x0..=w.x1).contains(&p.omega))
        .collect();
    if shown
        .iter()
        .any(|p| matches!(p.kind, PeakKind::Transitional { .. }))
    {
        out.push(Entry {
            label: "transitional peak (T)".into(),
            glyph: Glyph::Mark(Marker::Square, 6, style::PEAK_TRANSITIONAL),
        });
    }
    if shown.iter().any(|p| {
        matches!(
            p.kind,
            PeakKind::SuperHarmonic { .. } | PeakKind::Primary { .. }
        )
    }) {
        out.push(Entry {
            label: "resonant peak at Ω ≈ 1/n".into(),
            glyph: Glyph::Mark(Marker::Triangle, 6, style::PEAK_RESONANT),
        });
    }
    if shown
        .iter()
        .any(|p| matches!(p.kind, PeakKind::Unclassified))
    {
        out.push(Entry {
            label: "peak, neither (?)".into(),
            glyph: Glyph::Mark(Marker::Circle, 6, style::PEAK_OTHER),
        });
    }
    let mut failed: Vec<f64> = plot
        .curves
        .iter()
        .flat_map(|c| (0..c.x.len()).filter(|&i| !c.ok[i]).map(|i| c.x[i]))
        .collect();
    failed.sort_by(f64::total_cmp);
    failed.dedup();
    if !failed.is_empty() {
        out.push(Entry {
            label: format!("not converged ({} points, not drawn)", failed.len()),
            glyph: Glyph::Mark(Marker::Cross, 5, style::NOT_CONVERGED),
        });
    }
    out
}

/// Draws the legend box at `bbox` (image pixels).
fn draw_legend(area: &Area, entries: &[Entry], bbox: PixelBox) -> Result<()> {
    let (bx, by) = area.get_base_pixel();
    let (l, t, r, b) = (bbox.0 - bx, bbox.1 - by, bbox.2 - bx, bbox.3 - by);
    area.draw(&Rectangle::new([(l, t), (r, b)], WHITE.mix(0.9).filled()))
        .map_err(perr)?;
    area.draw(&Rectangle::new([(l, t), (r, b)], RGBColor(120, 120, 120)))
        .map_err(perr)?;
    for (k, e) in entries.iter().enumerate() {
        let y = t + LEGEND_PAD + LEGEND_ROW * k as i32 + LEGEND_ROW / 2;
        let x = l + LEGEND_PAD;
        match e.glyph {
            Glyph::Swatch(c) => area
                .draw(&Rectangle::new([(x, y - 8), (x + 22, y + 8)], c.filled()))
                .map_err(perr)?,
            Glyph::Line(st, m) => area
                .draw(&legend_glyph(x, y, st, m).into_dyn())
                .map_err(perr)?,
            Glyph::Mark(m, s, c) => area
                .draw(&marker_element((x + 11, y), m, s, c).into_dyn())
                .map_err(perr)?,
            Glyph::Unstable => {
                for (a, z) in [(0, 5), (9, 14), (18, 22)] {
                    area.draw(&PathElement::new(
                        vec![(x + a, y), (x + z, y)],
                        BLACK.stroke_width(2),
                    ))
                    .map_err(perr)?;
                }
            }
        }
        area.draw(&Text::new(
            e.label.clone(),
            (x + LEGEND_SAMPLE + 8, y),
            legend_font().pos(plotters::style::text_anchor::Pos::new(
                plotters::style::text_anchor::HPos::Left,
                plotters::style::text_anchor::VPos::Center,
            )),
        ))
        .map_err(perr)?;
    }
    Ok(())
}

/// Draws the panel into `area` and returns its pixel map, with the layout as drawn.
///
/// The legend goes where it meets no curve, label or marker: the preferred corner, else
/// another corner or edge, else (when the plot does not fix its y range) with more head
/// room above the data, up to three times.
pub fn draw(area: &Area, plot: &OmegaPlot) -> Result<PanelMap> {
    let mut w = window(plot);
    // The title once, above the chart; the chart is then built (which draws nothing) for
    // each window tried.
    let inner = area.margin(18, 18, 18, 30);
    let inner = if plot.title.is_empty() {
        inner
    } else {
        // A long title gets a smaller font rather than being cut at the edges.
        let font = style::title_font_fitting(&inner, &plot.title)?;
        inner.titled(&plot.title, font).map_err(perr)?
    };
    let entries = legend_entries(plot, w);
    let size = legend_size(area, &entries)?;
    let mut attempt = 0;
    let (mut chart, obs, legend_box) = loop {
        let chart = ChartBuilder::on(&inner)
            .x_label_area_size(70)
            .y_label_area_size(100)
            .build_cartesian_2d(w.x0..w.x1, w.y0..w.y1)
            .map_err(perr)?;
        let coord = chart.as_coord_spec().clone();
        let obs = obstacles(&coord, area, plot, w)?;
        let (l, b) = coord.translate(&(w.x0, w.y0));
        let (r, t) = coord.translate(&(w.x1, w.y1));
        let (bbox, conflicts) = place_legend(
            (l, t, r, b),
            size,
            &obs,
            plot.legend_pos.unwrap_or(LegendAt::UpperRight),
        );
        if entries.is_empty() || conflicts == 0 || plot.y_range.is_some() || attempt == 3 {
            break (chart, obs, bbox);
        }
        // More head room: the data move down, clear of a legend along the top.
        w.y1 = w.y0 + (w.y1 - w.y0) * 1.3;
        attempt += 1;
    };
    let Window {
        x0,
        x1,
        y0,
        y1,
        log,
    } = w;
    let yfmt = move |v: &f64| {
        if log {
            style::g2(10f64.powf(*v))
        } else {
            style::g(*v)
        }
    };
    let xfmt = |v: &f64| style::g(*v);
    chart
        .configure_mesh()
        .x_desc(if plot.x_label.is_empty() {
            style::OMEGA_LABEL
        } else {
            &plot.x_label
        })
        .y_desc(&plot.y_label)
        .axis_desc_style((style::FONT, style::LABEL_SIZE))
        .label_style((style::FONT, style::TICK_SIZE))
        .x_labels(10)
        .y_labels(8)
        .x_label_formatter(&xfmt)
        .y_label_formatter(&yfmt)
        .bold_line_style(RGBColor(232, 232, 232))
        .light_line_style(TRANSPARENT)
        .axis_style(BLACK.stroke_width(1))
        .draw()
        .map_err(perr)?;

    let coord = chart.as_coord_spec().clone();
    let peaks = peak_glyphs(&coord, area, plot, w)?;
    let guides = guide_labels(&coord, area, plot, w, &peaks)?;
    draw_stick(&mut chart, plot, w)?;
    draw_guides(&mut chart, plot, w, area, &guides)?;
    draw_bands(&mut chart, plot, w)?;
    let failed = draw_curves(&mut chart, plot, w, area)?;
    draw_specials(&mut chart, plot, w, area)?;
    draw_peaks(area, &peaks)?;
    draw_failed(&mut chart, w, area, failed)?;
    let mut layout = obs.layout;
    if !entries.is_empty() {
        draw_legend(area, &entries, legend_box)?;
        layout.legend = Some(legend_box);
    }
    let mut map = PanelMap::of_coord(&coord, (x0, x1), (y0, y1), false, log);
    map.layout = layout;
    Ok(map)
}

/// Pure stick first, under everything: the shaded Ω intervals (listed in the legend once).
fn draw_stick<'a, 'b: 'a>(chart: &mut Chart<'a, 'b>, plot: &OmegaPlot, w: Window) -> Result<()> {
    let Window { x0, x1, y0, y1, .. } = w;
    for iv in &plot.annotations.stick_intervals {
        let (a, b) = (iv[0].max(x0), iv[1].min(x1));
        if b <= a {
            continue;
        }
        chart
            .draw_series(std::iter::once(Rectangle::new(
                [(a, y0), (b, y1)],
                style::STICK_SHADE.filled(),
            )))
            .map_err(perr)?;
    }
    Ok(())
}

/// Guide lines at Ω = 1/n, and the labels [`guide_labels`] kept, along the top.
fn draw_guides<'a, 'b: 'a>(
    chart: &mut Chart<'a, 'b>,
    plot: &OmegaPlot,
    w: Window,
    area: &Area,
    labels: &[GuideLabel],
) -> Result<()> {
    let Window { x0, x1, y0, y1, .. } = w;
    for &n in &plot.annotations.guides {
        let w = 1.0 / n as f64;
        if !(x0..=x1).contains(&w) {
            continue;
        }
        chart
            .draw_series(DashedLineSeries::new(
                vec![(w, y0), (w, y1)],
                6,
                5,
                style::GUIDE.stroke_width(1),
            ))
            .map_err(perr)?;
    }
    let (bx, by) = area.get_base_pixel();
    for g in labels {
        let _ = g.omega;
        area.draw(&Text::new(
            g.text.clone(),
            (g.bbox.0 - bx, g.bbox.1 - by),
            small_font().color(&style::GUIDE),
        ))
        .map_err(perr)?;
    }
    Ok(())
}

/// The bands (filled between their lower and upper curves), each labelled once.
fn draw_bands<'a, 'b: 'a>(chart: &mut Chart<'a, 'b>, plot: &OmegaPlot, w: Window) -> Result<()> {
    let Window { log, .. } = w;
    for b in &plot.bands {
        let curve = Curve::new(
            "",
            b.x.clone(),
            b.lo.clone(),
            b.ok.clone(),
            CurveStyle::line(0),
        );
        let mut start = 0;
        for seg in curve.segments() {
            // Find the indices of this segment in b (segments are in order).
            let n = seg.len();
            while !(b.ok[start] && b.x[start] == seg[0].0) {
                start += 1;
            }
            let idx = start..start + n;
            start += n;
            let mut poly: Vec<(f64, f64)> =
                idx.clone().map(|i| (b.x[i], ty(log, b.hi[i]))).collect();
            poly.extend(idx.rev().map(|i| (b.x[i], ty(log, b.lo[i]))));
            let c = b.color.mix(0.22);
            chart
                .draw_series(std::iter::once(Polygon::new(poly, c.filled())))
                .map_err(perr)?;
        }
    }

    Ok(())
}

/// The curves, stable stretches solid and unstable ones dashed, with their markers (the
/// legend lists them); returns the Ω of the points that did not converge.
fn draw_curves<'a, 'b: 'a>(
    chart: &mut Chart<'a, 'b>,
    plot: &OmegaPlot,
    w: Window,
    area: &Area,
) -> Result<Vec<f64>> {
    let log = w.log;
    let coord = chart.as_coord_spec().clone();
    let mut failed: Vec<f64> = Vec::new();
    for c in &plot.curves {
        let st = c.style;
        for i in 0..c.x.len() {
            if !c.ok[i] {
                failed.push(c.x[i]);
            }
        }
        for seg in c.styled_segments() {
            let pts: Vec<(f64, f64)> = seg
                .points
                .iter()
                .map(|&(x, y)| (x, ty(log, y)))
                .filter(|p| p.1.is_finite())
                .collect();
            if st.line {
                let ls = st.color.stroke_width(st.width);
                // Unstable: short dashes, or dots on a curve that is dashed already.
                match (seg.unstable, st.dashed) {
                    (false, false) => chart
                        .draw_series(LineSeries::new(pts.clone(), ls))
                        .map(|_| ())
                        .map_err(perr)?,
                    (false, true) => chart
                        .draw_series(DashedLineSeries::new(pts.clone(), 10, 6, ls))
                        .map(|_| ())
                        .map_err(perr)?,
                    (true, false) => chart
                        .draw_series(DashedLineSeries::new(
                            pts.clone(),
                            UNSTABLE_DASH.0,
                            UNSTABLE_DASH.1,
                            ls,
                        ))
                        .map(|_| ())
                        .map_err(perr)?,
                    (true, true) => chart
                        .draw_series(DashedLineSeries::new(pts.clone(), 2, 5, ls))
                        .map(|_| ())
                        .map_err(perr)?,
                };
            }
            if let Some(m) = st.marker {
                let sz = st.marker_size as i32;
                for &p in pts.iter().step_by(st.marker_every.max(1)) {
                    mark(area, coord.translate(&p), m, sz, st.color)?;
                }
            }
        }
    }
    Ok(failed)
}

/// Bifurcation symbols on the curve (the legend lists each kind present once).
fn draw_specials<'a, 'b: 'a>(
    chart: &mut Chart<'a, 'b>,
    plot: &OmegaPlot,
    w: Window,
    area: &Area,
) -> Result<()> {
    let Window { x0, x1, log, .. } = w;
    let coord = chart.as_coord_spec().clone();
    for sp in &plot.specials {
        let y = ty(log, sp.y);
        if !(x0..=x1).contains(&sp.omega) || !y.is_finite() {
            continue;
        }
        let (m, color, _) = label_style(sp.kind);
        mark(area, coord.translate(&(sp.omega, y)), m, 7, color)?;
    }
    Ok(())
}

/// The peaks, marked on the curve (or along the top) with their class ([`peak_glyphs`]).
fn draw_peaks(area: &Area, peaks: &[PeakGlyph]) -> Result<()> {
    let (bx, by) = area.get_base_pixel();
    for p in peaks {
        mark(area, p.at, p.marker, 7, p.color)?;
        area.draw(&Text::new(
            p.text.clone(),
            (p.text_at.0 - bx, p.text_at.1 - by),
            small_font().color(&p.color),
        ))
        .map_err(perr)?;
    }
    Ok(())
}

/// Points that did not converge: × on the Ω axis, never joined.
fn draw_failed<'a, 'b: 'a>(
    chart: &mut Chart<'a, 'b>,
    w: Window,
    area: &Area,
    mut failed: Vec<f64>,
) -> Result<()> {
    let Window { y0, .. } = w;
    let coord = chart.as_coord_spec().clone();
    failed.sort_by(f64::total_cmp);
    failed.dedup();
    for &w in &failed {
        let (px, py) = coord.translate(&(w, y0));
        mark(area, (px, py - 8), Marker::Cross, 5, style::NOT_CONVERGED)?;
    }
    Ok(())
}
