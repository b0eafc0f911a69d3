//! Kind 7: the atlas heat map, Ω × a parameter (T_m, T_p, I1, ζ, μk, σ), coloured by a result
//! field (d2_rms by default), with a colour bar, a log option, the Ω = 1/n lines and the
//! stick-slip boundary of eq. (37) overlaid as a curve.

use super::colormap::{ColorScale, MISSING};
use super::data::AtlasData;
use super::harmonic_map::{cell_edges, draw_map_guides};
use super::{perr, render_png, style, Area, PanelMap, RenderInfo};
use crate::analytic::stick::stick_boundary;
use crate::error::{InvalidInput, Result};
use crate::params::{OmegaRange, Params};
use plotters::prelude::*;
use std::path::Path;

/// The boundary colour: white with a dark edge reads on every viridis colour.
const BOUNDARY: RGBColor = RGBColor(255, 255, 255);

fn uniq(v: &[f64]) -> Vec<f64> {
    let mut u: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
    u.sort_by(f64::total_cmp);
    u.dedup_by(|a, b| (*a - *b).abs() <= 1e-12 * (1.0 + b.abs()));
    u
}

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

/// Points (Ω_b, value) of the stick-slip boundary for `params` with `name` varied over
/// [lo, hi] (200 values), in the Ω span [w0, w1].
pub fn boundary_points(
    params: &Params,
    name: &str,
    lo: f64,
    hi: f64,
    w0: f64,
    w1: f64,
) -> Vec<(f64, f64)> {
    let mut out = Vec::new();
    let Ok(range) = OmegaRange::new(w0, w1, (w1 - w0) / 1000.0) else {
        return out;
    };
    for k in 0..=200 {
        let v = lo + (hi - lo) * k as f64 / 200.0;
        let mut p = *params;
        if p.set_by_name(name, v).is_err() {
            continue;
        }
        for b in stick_boundary(&p, &range).boundaries {
            out.push((b, v));
        }
    }
    out
}

pub fn draw(
    area: &Area,
    a: &AtlasData,
    params: Option<&Params>,
    title: &str,
    log: bool,
) -> Result<PanelMap> {
    let ws = uniq(&a.omega);
    let vs = uniq(&a.value);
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
    let w = area.dim_in_pixel().0;
    let (main, bar) = area.split_horizontally(w - 190);
    let (x0, x1) = (we[0], we[we.len() - 1]);
    let (y0, y1) = (ve[0], ve[ve.len() - 1]);
    let mut chart = ChartBuilder::on(&main)
        .caption(title, (style::FONT, style::TITLE_SIZE))
        .margin(18)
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
    draw_map_guides(&mut chart, (x0, x1), (y0, y1), 0.75, true)?;
    if let Some(p) = params {
        let pts = boundary_points(
            p,
            &a.param,
            y0.max(vs[0]),
            y1.min(vs[vs.len() - 1]),
            ws[0],
            ws[ws.len() - 1],
        );
        if !pts.is_empty() {
            chart
                .draw_series(pts.iter().map(|&q| Circle::new(q, 3, BLACK.filled())))
                .map_err(perr)?;
            chart
                .draw_series(pts.iter().map(|&q| Circle::new(q, 2, BOUNDARY.filled())))
                .map_err(perr)?
                .label("stick-slip boundary (eq. 37)")
                .legend(|(x, y)| Circle::new((x + 11, y), 4, BLACK.stroke_width(2)));
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::LowerRight)
                .label_font((style::FONT, style::LEGEND_SIZE))
                .background_style(WHITE.mix(0.9))
                .border_style(RGBColor(120, 120, 120))
                .draw()
                .map_err(perr)?;
        }
    }
    let label = format!(
        "{}{}",
        style::column_label(&a.field),
        if log { ", log scale" } else { "" }
    );
    scale.draw_bar(&bar, &label)?;
    Ok(PanelMap::linear(chart.as_coord_spec(), (x0, x1), (y0, y1)))
}

pub fn render(
    path: &Path,
    a: &AtlasData,
    params: Option<&Params>,
    title: &str,
    log: bool,
) -> Result<RenderInfo> {
    render_png(path, style::PANEL, |ar| {
        Ok(vec![draw(ar, a, params, title, log)?])
    })
}
