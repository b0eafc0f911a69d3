//! Kind 7: the atlas heat map, Ω × a parameter (T_m, T_p, I1, ζ, μk, σ), coloured by a result
//! field (d2_rms by default), with a colour bar, a log option, the Ω = 1/n lines and the
//! stick-slip boundary of eq. (37) overlaid as a curve.

use super::colormap::{ColorScale, MISSING};
use super::data::AtlasData;
use super::harmonic_map::{cell_edges, draw_map_guides};
use super::FigureFile;
use super::{perr, plot_box, render_figure, style, Area, PanelMap, RenderInfo};
use crate::error::{InvalidInput, Result};
use crate::params::Params;
use crate::results::annotations::atlas_boundary;
use plotters::prelude::*;

/// The boundary colour: white with a dark edge reads on every viridis colour.
const BOUNDARY: RGBColor = RGBColor(255, 255, 255);

/// Label of an atlas parameter.
pub fn param_label(name: &str) -> String {
    match name {
        "tm" => "T_m (mean torque / T_sf)".into(),
        "tp" => "T_p (pulsating torque amplitude / T_sf)".into(),
        "i1" => "I₁ (inertia ratio)".into(),
        "zeta" => "ζ (damping ratio)".into(),
        "mu-k" => "μk (kinetic friction / μs)".into(),
        "sigma" => "σ (conditioning factor of tanh)".into(),
        n => n.to_string(),
    }
}

/// The stick-slip boundary over an atlas (eq. 37 with its parameter varied), as
/// [`crate::results::annotations::atlas_boundary`] computes it over the atlas's span.
pub fn boundary_points(params: &Params, a: &AtlasData) -> Vec<(f64, f64)> {
    let (ws, vs) = (a.omega_axis(), a.value_axis());
    if ws.is_empty() || vs.is_empty() {
        return Vec::new();
    }
    atlas_boundary(
        params,
        &a.param,
        (vs[0], vs[vs.len() - 1]),
        (ws[0], ws[ws.len() - 1]),
    )
}

/// The heat map of `a` with the colour bar, and the stick-slip `boundary` points (Ω_b,
/// value) overlaid where there are any.
pub fn draw(
    area: &Area,
    a: &AtlasData,
    boundary: &[(f64, f64)],
    title: &str,
    log: bool,
) -> Result<PanelMap> {
    let ws = a.omega_axis();
    let vs = a.value_axis();
    if ws.is_empty() || vs.is_empty() {
        return Err(InvalidInput::new(
            "atlas",
            "no cells",
            "rows of omega, parameter, converged, ...",
        )
        .into());
    }
    let we = cell_edges(&ws);
    let ve = cell_edges(&vs);
    let find = |u: &[f64], x: f64| u.partition_point(|&v| v < x - 1e-12 * (1.0 + x.abs()));
    let scale = ColorScale::of(
        a.z.iter()
            .zip(&a.converged)
            .filter(|(_, &ok)| ok)
            .map(|(z, _)| *z),
        log,
    );
    let (x0, x1) = (we[0], we[we.len() - 1]);
    let (y0, y1) = (ve[0], ve[ve.len() - 1]);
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
    let f = |v: &f64| style::g(*v);
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc(style::OMEGA_LABEL)
        .y_desc(param_label(&a.param))
        .axis_desc_style((style::FONT, style::LABEL_SIZE))
        .label_style((style::FONT, style::TICK_SIZE))
        .x_labels(10)
        .y_labels(9)
        .x_label_formatter(&f)
        .y_label_formatter(&f)
        .draw()
        .map_err(perr)?;
    // Cells not in the file stay white; cells that did not converge are grey.
    chart
        .draw_series((0..a.omega.len()).map(|k| {
            let i = find(&ws, a.omega[k]);
            let j = find(&vs, a.value[k]);
            let c = if a.converged[k] && a.z[k].is_finite() {
                scale.color(a.z[k])
            } else {
                MISSING
            };
            Rectangle::new([(we[i], ve[j]), (we[i + 1], ve[j + 1])], c.filled())
        }))
        .map_err(perr)?;
    let guide_labels = draw_map_guides(&mut chart, (x0, x1), (y0, y1), 0.75, true)?;
    let coord = chart.as_coord_spec().clone();
    let mut layout = super::PanelLayout {
        labels: guide_labels,
        ..Default::default()
    };
    if !boundary.is_empty() {
        chart
            .draw_series(boundary.iter().map(|&q| Circle::new(q, 3, BLACK.filled())))
            .map_err(perr)?;
        chart
            .draw_series(
                boundary
                    .iter()
                    .map(|&q| Circle::new(q, 2, BOUNDARY.filled())),
            )
            .map_err(perr)?;
        // The boundary as drawn, in image pixels (the chart's coordinates are the image's; its
        // dots are 3 px in radius: each point's box is a marker for the layout check).
        let (bx, by) = area.get_base_pixel();
        let pixels: Vec<(i32, i32)> = boundary.iter().map(|q| coord.translate(q)).collect();
        layout.markers = pixels
            .iter()
            .map(|&(x, y)| (x - 3, y - 3, x + 3, y + 3))
            .collect();
        layout.curves.push(pixels);
        // The legend: lower right, else another corner, where it meets neither the boundary
        // nor a guide label.
        let text = "stick-slip boundary (eq. 37)";
        let font = (style::FONT, style::LEGEND_SIZE).into_font().color(&BLACK);
        let (tw, th) = area.estimate_text_size(text, &font).map_err(perr)?;
        let (w, h) = (tw as i32 + 52, th.max(16) as i32 + 16);
        let (l, t) = coord.translate(&(x0, y1));
        let (r, b) = coord.translate(&(x1, y0));
        let m = 12;
        let top = layout.labels.iter().map(|b| b.3).max().unwrap_or(t).max(t) + m;
        let spots = [
            (r - m - w, b - m - h),
            (l + m, b - m - h),
            (r - m - w, top),
            (l + m, top),
        ];
        let mut chosen = spots[0];
        for &(x, y) in &spots {
            let trial = super::PanelLayout {
                legend: Some((x, y, x + w, y + h)),
                ..layout.clone()
            };
            if trial.legend_conflicts().is_empty() {
                chosen = (x, y);
                break;
            }
        }
        let (x, y) = chosen;
        layout.legend = Some((x, y, x + w, y + h));
        let (lx, ly) = (x - bx, y - by);
        area.draw(&Rectangle::new(
            [(lx, ly), (lx + w, ly + h)],
            WHITE.mix(0.9).filled(),
        ))
        .map_err(perr)?;
        area.draw(&Rectangle::new(
            [(lx, ly), (lx + w, ly + h)],
            RGBColor(120, 120, 120),
        ))
        .map_err(perr)?;
        let cy = ly + h / 2;
        area.draw(&Circle::new((lx + 20, cy), 4, BLACK.stroke_width(2)))
            .map_err(perr)?;
        area.draw(&Text::new(
            text,
            (lx + 40, cy),
            font.pos(plotters::style::text_anchor::Pos::new(
                plotters::style::text_anchor::HPos::Left,
                plotters::style::text_anchor::VPos::Center,
            )),
        ))
        .map_err(perr)?;
    }
    let label = format!(
        "{}{}",
        style::column_label(&a.field),
        if log { ", log scale" } else { "" }
    );
    scale.draw_bar(
        area,
        plot_box(chart.as_coord_spec(), (x0, x1), (y0, y1)),
        &label,
    )?;
    let mut map = PanelMap::linear(chart.as_coord_spec(), (x0, x1), (y0, y1));
    map.layout = layout;
    Ok(map)
}

/// Renders [`draw`] to a 1200 × 750 figure at `out` (PNG, SVG or PDF); errs when the atlas has no cells or
/// drawing or writing fails.
pub fn render(
    out: &FigureFile,
    a: &AtlasData,
    boundary: &[(f64, f64)],
    title: &str,
    log: bool,
) -> Result<RenderInfo> {
    render_figure(out, style::PANEL, |ar| {
        Ok(vec![draw(ar, a, boundary, title, log)?])
    })
}
