//! Kind 6: the 3-D harmonic map of δ2, harmonic order n × Ω × |b_n| (Figs. 16, 19), drawn two
//! ways: a 3-D waterfall (one curve per n, receding in depth) and a 2-D heat map with a linear
//! or log colour scale. Both take thousands of Ω.

use super::colormap::{ColorScale, MISSING};
use super::FigureFile;
use super::{perr, plot_box, render_figure, style, Area, PanelMap, RenderInfo};
use crate::error::{InvalidInput, Result};
use crate::results::{Column, SweepTable};
use plotters::prelude::*;

/// |b_n| of δ2 for n = 0..=nh over an ascending Ω grid.
#[derive(Debug, Clone, PartialEq)]
pub struct HarmonicMap {
    /// Ω of each column of cells, ascending.
    pub omega: Vec<f64>,
    /// Whether the point at `omega[i]` converged (its cells are grey when not).
    pub converged: Vec<bool>,
    /// `amplitudes[i][n]` = |b_n| at `omega[i]`.
    pub amplitudes: Vec<Vec<f64>>,
    /// The x axis's label; empty: Ω (the x values may be engine speed instead).
    pub x_label: String,
    /// The y axis's label; empty: the harmonic order of δ2.
    pub y_label: String,
}

impl HarmonicMap {
    /// From the d2_amp_n columns of a sweep.csv or harmonics.csv (first branch, sorted by Ω).
    pub fn from_sweep(d: &SweepTable) -> Result<HarmonicMap> {
        if d.harmonics == 0 && !d.has(Column::D2Amp(0)) {
            return Err(InvalidInput::new(
                "columns",
                "no d2_amp_n",
                "d2_amp_0..d2_amp_<nh> (sweep.csv or harmonics.csv)",
            )
            .into());
        }
        let cols: Vec<&[f64]> = (0..=d.harmonics)
            .map(|n| d.column(Column::D2Amp(n)))
            .collect::<Result<_>>()?;
        let (_, mut idx) = d.branches().into_iter().next().unwrap_or_default();
        if d.arclength {
            idx = sweep_following(d, &idx);
        }
        Ok(HarmonicMap {
            omega: idx.iter().map(|&i| d.omega[i]).collect(),
            converged: idx.iter().map(|&i| d.converged[i]).collect(),
            amplitudes: idx
                .iter()
                .map(|&i| cols.iter().map(|c| c[i]).collect())
                .collect(),
            x_label: String::new(),
            y_label: String::new(),
        })
    }

    /// nh, the highest harmonic order in the map (0 when it is empty).
    pub fn harmonics(&self) -> usize {
        self.amplitudes.first().map(|a| a.len() - 1).unwrap_or(0)
    }

    /// The edges of the Ω cells: midpoints between neighbours, half a step beyond the ends.
    pub fn omega_edges(&self) -> Vec<f64> {
        cell_edges(&self.omega)
    }

    /// The harmonics-CSV text of this map (`omega,converged,d2_amp_0..nh`).
    pub fn to_csv(&self) -> String {
        use crate::results::write::num;
        let nh = self.harmonics();
        let mut s = String::from("omega,converged");
        for n in 0..=nh {
            s.push_str(&format!(",d2_amp_{n}"));
        }
        s.push('\n');
        for i in 0..self.omega.len() {
            s.push_str(&format!("{},{}", num(self.omega[i]), self.converged[i]));
            for a in &self.amplitudes[i] {
                s.push(',');
                s.push_str(&num(*a));
            }
            s.push('\n');
        }
        s
    }
}

/// Cell edges of an ascending grid.
pub fn cell_edges(x: &[f64]) -> Vec<f64> {
    let n = x.len();
    if n == 1 {
        return vec![x[0] - 0.5, x[0] + 0.5];
    }
    let mut e = Vec::with_capacity(n + 1);
    e.push(x[0] - 0.5 * (x[1] - x[0]));
    for i in 1..n {
        e.push(0.5 * (x[i - 1] + x[i]));
    }
    e.push(x[n - 1] + 0.5 * (x[n - 1] - x[n - 2]));
    e
}

/// The heat map: Ω across, n up, colour = |b_n|. Returns the map's panel.
pub fn draw_heat(area: &Area, m: &HarmonicMap, title: &str, log: bool) -> Result<PanelMap> {
    if m.omega.is_empty() {
        return Err(InvalidInput::new("harmonic map", "no points", "at least one Ω").into());
    }
    let nh = m.harmonics();
    let scale = ColorScale::of(
        m.amplitudes
            .iter()
            .zip(&m.converged)
            .filter(|(_, &ok)| ok)
            .flat_map(|(a, _)| a.iter().copied()),
        log,
    );
    let edges = m.omega_edges();
    let (x0, x1) = (edges[0], edges[edges.len() - 1]);
    let (y0, y1) = (-0.5, nh as f64 + 0.5);
    // The title fits the figure's width: a long one gets a smaller font, never cut.
    let title_font = super::style::title_font_fitting(area, title)?;
    let mut chart = ChartBuilder::on(area)
        .caption(title, title_font)
        .margin(18)
        .margin_right(super::colormap::BAR_ROOM + 8)
        .x_label_area_size(70)
        .y_label_area_size(100)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(perr)?;
    let xfmt = |v: &f64| style::g(*v);
    let yfmt = |v: &f64| format!("{}", v.round() as i64);
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc(if m.x_label.is_empty() {
            style::OMEGA_LABEL
        } else {
            m.x_label.as_str()
        })
        .y_desc(if m.y_label.is_empty() {
            "n (harmonic order of δ₂)"
        } else {
            m.y_label.as_str()
        })
        .axis_desc_style((style::FONT, style::LABEL_SIZE))
        .label_style((style::FONT, style::TICK_SIZE))
        .x_labels(10)
        .y_labels((nh + 1).min(13))
        .x_label_formatter(&xfmt)
        .y_label_formatter(&yfmt)
        .draw()
        .map_err(perr)?;
    chart
        .draw_series((0..m.omega.len()).flat_map(|i| {
            let (a, b) = (edges[i], edges[i + 1]);
            let scale = &scale;
            (0..=nh).map(move |n| {
                let c = if m.converged[i] && m.amplitudes[i][n].is_finite() {
                    scale.color(m.amplitudes[i][n])
                } else {
                    MISSING
                };
                Rectangle::new([(a, n as f64 - 0.5), (b, n as f64 + 0.5)], c.filled())
            })
        }))
        .map_err(perr)?;
    // Ω = 1/n guides, thin and light so the cells stay readable.
    let _ = draw_map_guides(&mut chart, (x0, x1), (y0, y1), 0.7, false)?;
    let label = if log { "|b_n| (log scale)" } else { "|b_n|" };
    scale.draw_bar(
        area,
        plot_box(chart.as_coord_spec(), (x0, x1), (y0, y1)),
        label,
    )?;
    Ok(PanelMap::linear(chart.as_coord_spec(), (x0, x1), (y0, y1)))
}

/// Renders [`draw_heat`] to a 1200 × 750 figure at `out` (PNG, SVG or PDF); `log` makes the colour scale log10.
pub fn render_heat(
    out: &FigureFile,
    m: &HarmonicMap,
    title: &str,
    log: bool,
) -> Result<RenderInfo> {
    render_figure(out, style::PANEL, |a| {
        Ok(vec![draw_heat(a, m, title, log)?])
    })
}

/// The waterfall: one |b_n|(Ω) curve per harmonic, n receding in depth, each filled to its
/// base so the nearer curves hide the farther ones (Figs. 16, 19).
pub fn draw_waterfall(area: &Area, m: &HarmonicMap, title: &str) -> Result<()> {
    if m.omega.is_empty() {
        return Err(InvalidInput::new("harmonic map", "no points", "at least one Ω").into());
    }
    let nh = m.harmonics();
    let (x0, x1) = crate::results::table::span(&m.omega);
    let top = m
        .amplitudes
        .iter()
        .zip(&m.converged)
        .filter(|(_, &ok)| ok)
        .flat_map(|(a, _)| a.iter().copied())
        .filter(|v| v.is_finite())
        .fold(0.0f64, f64::max)
        .max(1e-12)
        * 1.05;
    let mut chart = ChartBuilder::on(area)
        .caption(title, (style::FONT, style::TITLE_SIZE))
        .margin(30)
        .build_cartesian_3d(x0..x1, 0.0..top, 0.0..nh as f64)
        .map_err(perr)?;
    chart.with_projection(|mut p| {
        p.yaw = 0.62;
        p.pitch = 0.42;
        p.scale = 0.78;
        p.into_matrix()
    });
    let xfmt = |v: &f64| style::g(*v);
    chart
        .configure_axes()
        .light_grid_style(RGBColor(235, 235, 235))
        .bold_grid_style(RGBColor(215, 215, 215))
        .max_light_lines(1)
        .label_style((style::FONT, style::TICK_SIZE - 2))
        .x_formatter(&xfmt)
        .y_formatter(&xfmt)
        .z_formatter(&|v: &f64| format!("{}", v.round() as i64))
        .z_labels(nh.min(12) + 1)
        .draw()
        .map_err(perr)?;
    // Farthest (n = 0, at the back in this projection) first, so nearer curves paint over it.
    for n in 0..=nh {
        let z = n as f64;
        let c = style::color(n % 6 + 1);
        let c = if n == 0 { style::color(0) } else { c };
        let mut seg: Vec<(f64, f64, f64)> = Vec::new();
        let flush =
            |seg: &mut Vec<(f64, f64, f64)>, chart: &mut ChartContext<_, _>| -> Result<()> {
                if seg.len() >= 2 {
                    let mut poly = seg.clone();
                    poly.push((seg[seg.len() - 1].0, 0.0, z));
                    poly.push((seg[0].0, 0.0, z));
                    chart
                        .draw_series(std::iter::once(Polygon::new(
                            poly,
                            WHITE.mix(0.85).filled(),
                        )))
                        .map_err(perr)?;
                    chart
                        .draw_series(LineSeries::new(seg.clone(), c.stroke_width(2)))
                        .map_err(perr)?;
                }
                seg.clear();
                Ok(())
            };
        for i in 0..m.omega.len() {
            let a = m.amplitudes[i][n];
            if m.converged[i] && a.is_finite() {
                seg.push((m.omega[i], a, z));
            } else {
                flush(&mut seg, &mut chart)?;
            }
        }
        flush(&mut seg, &mut chart)?;
    }
    // Axis titles beside the axes (plotters' 3-D axes carry ticks only).
    let coord = chart.as_coord_spec().clone();
    let (bx, by) = area.get_base_pixel();
    let put = |p: (f64, f64, f64), text: &str, dx: i32, dy: i32| -> Result<()> {
        let (x, y) = coord.translate(&p);
        area.draw(&Text::new(
            text.to_string(),
            (x - bx + dx, y - by + dy),
            (style::FONT, style::LABEL_SIZE).into_font(),
        ))
        .map_err(perr)
    };
    put(
        (0.5 * (x0 + x1), 0.0, nh as f64),
        "Ω (excitation frequency)",
        -200,
        40,
    )?;
    put((x1, 0.0, 0.5 * nh as f64), "n (harmonic order)", 40, 10)?;
    put((x0, top, nh as f64), "|b_n| of δ₂", -50, -40)?;
    Ok(())
}

/// Renders [`draw_waterfall`] to a 1200 × 900 figure at `out` (PNG, SVG or PDF); its
/// [`RenderInfo::panels`] is empty (a 3-D chart has no linear pixel map).
pub fn render_waterfall(out: &FigureFile, m: &HarmonicMap, title: &str) -> Result<RenderInfo> {
    render_figure(out, (1200, 900), |a| {
        draw_waterfall(a, m, title)?;
        Ok(vec![])
    })
}

/// An arclength curve is multi-valued in Ω between folds; a heat map has one cell per Ω. It
/// shows what a slow sweep in the curve's own direction would follow: the points that are not
/// unstable, each beyond the last one kept (so the map jumps at a fold, as the physical
/// response does, instead of interleaving the two stable branches), in ascending Ω.
pub fn sweep_following(d: &SweepTable, rows: &[usize]) -> Vec<usize> {
    let (Some(&first), Some(&last)) = (rows.first(), rows.last()) else {
        return Vec::new();
    };
    let up = d.omega[last] >= d.omega[first];
    let mut kept: Vec<usize> = Vec::new();
    for &i in rows {
        if d.stable.get(i).copied().flatten() == Some(false) || !d.omega[i].is_finite() {
            continue;
        }
        let beyond = kept.last().is_none_or(|&k| {
            if up {
                d.omega[i] > d.omega[k]
            } else {
                d.omega[i] < d.omega[k]
            }
        });
        if beyond {
            kept.push(i);
        }
    }
    kept.sort_by(|&a, &b| d.omega[a].total_cmp(&d.omega[b]));
    kept
}

/// The Ω = 1/n guides over a colour map: dashed white lines of opacity `alpha` across
/// y0..y1, labelled "1/n" at the top where `labelled`. Shared by the harmonic map and the
/// atlas map.
pub(super) fn draw_map_guides<DB: DrawingBackend>(
    chart: &mut ChartContext<
        '_,
        DB,
        Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
    >,
    (x0, x1): (f64, f64),
    (y0, y1): (f64, f64),
    alpha: f64,
    labelled: bool,
) -> Result<Vec<super::PixelBox>> {
    let coord = chart.as_coord_spec().clone();
    let mut boxes = Vec::new();
    let font = (style::FONT, style::LEGEND_SIZE - 3)
        .into_font()
        .color(&WHITE);
    // Kept labels' pixel spans: a label that would come within 6 pixels of one is left out
    // (the guide line stays); larger Ω (small n) first, as those matter most.
    let mut kept: Vec<(i32, i32)> = Vec::new();
    let mut guides = crate::results::Annotations::guides_in(x0, x1);
    guides.sort();
    for n in guides {
        let w = 1.0 / n as f64;
        chart
            .draw_series(DashedLineSeries::new(
                vec![(w, y0), (w, y1)],
                6,
                6,
                WHITE.mix(alpha).stroke_width(1),
            ))
            .map_err(perr)?;
        let text = format!("1/{n}");
        let (tw, _) = chart
            .plotting_area()
            .estimate_text_size(&text, &font)
            .map_err(perr)?;
        let px = coord.translate(&(w, y1)).0;
        let span = (px, px + tw as i32);
        let right = coord.translate(&(x1, y1)).0;
        let fits = span.1 < right - 2 && kept.iter().all(|k| span.1 + 6 < k.0 || k.1 + 6 < span.0);
        if labelled && fits {
            kept.push(span);
            let (_, th) = chart
                .plotting_area()
                .estimate_text_size(&text, &font)
                .map_err(perr)?;
            let top = coord.translate(&(w, y1)).1;
            boxes.push((span.0, top, span.1, top + th as i32));
            chart
                .draw_series(std::iter::once(Text::new(text, (w, y1), font.clone())))
                .map_err(perr)?;
        }
    }
    Ok(boxes)
}
