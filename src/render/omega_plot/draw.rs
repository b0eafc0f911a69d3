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
    BitMapBackend<'b>,
    Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
>;

/// Draws the panel into `area` and returns its pixel map.
pub fn draw(area: &Area, plot: &OmegaPlot) -> Result<PanelMap> {
    let w = window(plot);
    let Window {
        x0,
        x1,
        y0,
        y1,
        log,
    } = w;
    let mut chart = ChartBuilder::on(area)
        .caption(&plot.title, (style::FONT, style::TITLE_SIZE))
        .margin(18)
        .margin_right(30)
        .x_label_area_size(70)
        .y_label_area_size(100)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(perr)?;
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

    draw_stick(&mut chart, plot, w)?;
    draw_guides(&mut chart, plot, w)?;
    draw_bands(&mut chart, plot, w)?;
    let failed = draw_curves(&mut chart, plot, w, area)?;
    draw_specials(&mut chart, plot, w, area)?;
    draw_peaks(&mut chart, plot, w, area)?;
    draw_failed(&mut chart, w, area, failed)?;
    let coord = chart.as_coord_spec().clone();
    chart
        .configure_series_labels()
        .position(plot.legend_pos.unwrap_or(LegendAt::UpperRight).position())
        .margin(14)
        .label_font((style::FONT, style::LEGEND_SIZE))
        .background_style(WHITE.mix(0.9))
        .border_style(RGBColor(120, 120, 120))
        .draw()
        .map_err(perr)?;

    Ok(PanelMap::of_coord(&coord, (x0, x1), (y0, y1), false, log))
}

/// Pure stick first, under everything: the shaded Ω intervals, labelled once.
fn draw_stick<'a, 'b: 'a>(chart: &mut Chart<'a, 'b>, plot: &OmegaPlot, w: Window) -> Result<()> {
    let Window { x0, x1, y0, y1, .. } = w;
    let ann = &plot.annotations;
    let mut shade_labelled = false;
    for iv in &ann.stick_intervals {
        let (a, b) = (iv[0].max(x0), iv[1].min(x1));
        if b <= a {
            continue;
        }
        let s = chart
            .draw_series(std::iter::once(Rectangle::new(
                [(a, y0), (b, y1)],
                style::STICK_SHADE.filled(),
            )))
            .map_err(perr)?;
        if !shade_labelled {
            s.label(if ann.stick_source.is_empty() {
                "pure stick"
            } else {
                &ann.stick_source
            })
            .legend(|(x, y)| {
                Rectangle::new([(x, y - 8), (x + 22, y + 8)], style::STICK_SHADE.filled())
            });
            shade_labelled = true;
        }
    }

    Ok(())
}

/// Guide lines at Ω = 1/n, labelled along the top where there is room.
fn draw_guides<'a, 'b: 'a>(chart: &mut Chart<'a, 'b>, plot: &OmegaPlot, w: Window) -> Result<()> {
    let Window { x0, x1, y0, y1, .. } = w;
    let mut last_label_px = i32::MIN;
    let coord = chart.as_coord_spec().clone();
    let mut guides: Vec<usize> = plot.annotations.guides.clone();
    guides.sort();
    for &n in &guides {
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
        let px = coord.translate(&(w, y1)).0;
        let (left, right) = (coord.translate(&(x0, y1)).0, coord.translate(&(x1, y1)).0);
        if (px - last_label_px).abs() > 34 && px - left > 16 && right - px > 16 {
            chart
                .draw_series(std::iter::once(Text::new(
                    format!("1/{n}"),
                    (w, y1),
                    (style::FONT, style::LEGEND_SIZE - 2)
                        .into_font()
                        .color(&style::GUIDE)
                        .pos(plotters::style::text_anchor::Pos::new(
                            plotters::style::text_anchor::HPos::Center,
                            plotters::style::text_anchor::VPos::Top,
                        )),
                )))
                .map_err(perr)?;
            last_label_px = px;
        }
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
        let mut labelled = false;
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
            let s = chart
                .draw_series(std::iter::once(Polygon::new(poly, c.filled())))
                .map_err(perr)?;
            if !labelled && !b.label.is_empty() {
                s.label(&b.label).legend(move |(x, y)| {
                    Rectangle::new([(x, y - 8), (x + 22, y + 8)], c.filled())
                });
                labelled = true;
            }
        }
    }

    Ok(())
}

/// The curves, stable stretches solid and unstable ones dashed, with their markers and legend
/// entries; returns the Ω of the points that did not converge.
fn draw_curves<'a, 'b: 'a>(
    chart: &mut Chart<'a, 'b>,
    plot: &OmegaPlot,
    w: Window,
    area: &Area,
) -> Result<Vec<f64>> {
    let Window { x0, x1, log, .. } = w;
    let coord = chart.as_coord_spec().clone();
    let mut failed: Vec<f64> = Vec::new();
    let mut any_unstable = false;
    let mut unstable_span = (f64::INFINITY, f64::NEG_INFINITY);
    for c in &plot.curves {
        let st = c.style;
        let mut labelled = c.label.is_empty();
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
                let anno = match (seg.unstable, st.dashed) {
                    (false, false) => chart
                        .draw_series(LineSeries::new(pts.clone(), ls))
                        .map_err(perr)?,
                    (false, true) => chart
                        .draw_series(DashedLineSeries::new(pts.clone(), 10, 6, ls))
                        .map_err(perr)?,
                    (true, false) => chart
                        .draw_series(DashedLineSeries::new(
                            pts.clone(),
                            UNSTABLE_DASH.0,
                            UNSTABLE_DASH.1,
                            ls,
                        ))
                        .map_err(perr)?,
                    (true, true) => chart
                        .draw_series(DashedLineSeries::new(pts.clone(), 2, 5, ls))
                        .map_err(perr)?,
                };
                if seg.unstable && pts.len() > 1 {
                    any_unstable = true;
                    for p in &pts {
                        unstable_span.0 = unstable_span.0.min(p.0);
                        unstable_span.1 = unstable_span.1.max(p.0);
                    }
                }
                if !labelled {
                    let m = st.marker;
                    anno.label(&c.label)
                        .legend(move |(x, y)| legend_glyph(x, y, st, m));
                    labelled = true;
                }
            }
            if let Some(m) = st.marker {
                let sz = st.marker_size as i32;
                for &p in pts.iter().step_by(st.marker_every.max(1)) {
                    mark(area, coord.translate(&p), m, sz, st.color)?;
                }
                if !labelled {
                    let anno = chart
                        .draw_series(std::iter::empty::<Circle<(f64, f64), i32>>())
                        .map_err(perr)?;
                    anno.label(&c.label)
                        .legend(move |(x, y)| legend_glyph(x, y, st, Some(m)));
                    labelled = true;
                }
            }
        }
        if !labelled {
            // Nothing drawable (every point failed): still list the series.
            let anno = chart
                .draw_series(std::iter::empty::<Circle<(f64, f64), i32>>())
                .map_err(perr)?;
            anno.label(format!("{} (no point to draw)", c.label))
                .legend(move |(x, y)| legend_glyph(x, y, st, st.marker));
        }
    }

    if any_unstable {
        let anno = chart
            .draw_series(std::iter::empty::<Circle<(f64, f64), i32>>())
            .map_err(perr)?;
        // A stretch too narrow to see on the axis is named by its Ω span.
        let label = if unstable_span.1 - unstable_span.0 < 0.02 * (x1 - x0) {
            format!(
                "unstable (Floquet |μ| > 1): dashed; Ω ∈ [{:.4}, {:.4}]",
                unstable_span.0, unstable_span.1
            )
        } else {
            "unstable (Floquet |μ| > 1): dashed".to_string()
        };
        anno.label(label).legend(|(x, y)| {
            EmptyElement::at((x, y))
                + PathElement::new(vec![(0, 0), (5, 0)], BLACK.stroke_width(2))
                + PathElement::new(vec![(9, 0), (14, 0)], BLACK.stroke_width(2))
                + PathElement::new(vec![(18, 0), (22, 0)], BLACK.stroke_width(2))
        });
    }

    Ok(failed)
}

/// Bifurcation symbols on the curve, one legend entry per kind present.
fn draw_specials<'a, 'b: 'a>(
    chart: &mut Chart<'a, 'b>,
    plot: &OmegaPlot,
    w: Window,
    area: &Area,
) -> Result<()> {
    let Window { x0, x1, log, .. } = w;
    let coord = chart.as_coord_spec().clone();
    let mut kinds_seen: Vec<LabelKind> = Vec::new();
    for sp in &plot.specials {
        let y = ty(log, sp.y);
        if !(x0..=x1).contains(&sp.omega) || !y.is_finite() {
            continue;
        }
        let (m, color, _) = label_style(sp.kind);
        let (px, py) = coord.translate(&(sp.omega, y));
        mark(area, (px, py), m, 7, color)?;
        if !kinds_seen.contains(&sp.kind) {
            kinds_seen.push(sp.kind);
        }
    }
    for k in kinds_seen {
        let (m, color, name) = label_style(k);
        let anno = chart
            .draw_series(std::iter::empty::<Circle<(f64, f64), i32>>())
            .map_err(perr)?;
        anno.label(name)
            .legend(move |(x, y)| marker_element((x + 11, y), m, 6, color));
    }

    Ok(())
}

/// The peaks, marked on the curve (or along the top) with their class, and one legend entry
/// per class present.
fn draw_peaks<'a, 'b: 'a>(
    chart: &mut Chart<'a, 'b>,
    plot: &OmegaPlot,
    w: Window,
    area: &Area,
) -> Result<()> {
    let Window {
        x0, x1, y1, log, ..
    } = w;
    let coord = chart.as_coord_spec().clone();
    let ann = &plot.annotations;
    for p in &ann.peaks {
        if !(x0..=x1).contains(&p.omega) {
            continue;
        }
        let (color, m) = peak_style(&p.kind);
        let at = if plot.peaks_on_curve {
            let y = ty(log, p.value);
            let (px, py) = coord.translate(&(p.omega, y));
            (px, py - 14)
        } else {
            let (px, py) = coord.translate(&(p.omega, y1));
            (px, py + 30)
        };
        mark(area, at, m, 7, color)?;
        let (bx, by) = area.get_base_pixel();
        area.draw(&Text::new(
            p.kind.label(),
            (at.0 + 9 - bx, at.1 - 22 - by),
            (style::FONT, style::LEGEND_SIZE - 2)
                .into_font()
                .color(&color),
        ))
        .map_err(perr)?;
    }
    if ann
        .peaks
        .iter()
        .any(|p| matches!(p.kind, PeakKind::Transitional { .. }))
    {
        legend_only(chart, "transitional peak (T)", style::PEAK_TRANSITIONAL)?;
    }
    if ann.peaks.iter().any(|p| {
        matches!(
            p.kind,
            PeakKind::SuperHarmonic { .. } | PeakKind::Primary { .. }
        )
    }) {
        legend_only(chart, "resonant peak at Ω ≈ 1/n", style::PEAK_RESONANT)?;
    }
    if ann
        .peaks
        .iter()
        .any(|p| matches!(p.kind, PeakKind::Unclassified))
    {
        legend_only(chart, "peak, neither (?)", style::PEAK_OTHER)?;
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
    if !failed.is_empty() {
        for &w in &failed {
            let (px, py) = coord.translate(&(w, y0));
            mark(area, (px, py - 8), Marker::Cross, 5, style::NOT_CONVERGED)?;
        }
        let n = failed.len();
        let anno = chart
            .draw_series(std::iter::empty::<Circle<(f64, f64), i32>>())
            .map_err(perr)?;
        anno.label(format!("not converged ({n} points, not drawn)"))
            .legend(|(x, y)| marker_element((x + 11, y), Marker::Cross, 5, style::NOT_CONVERGED));
    }

    Ok(())
}
