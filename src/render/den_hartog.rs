//! Kind 8: Den Hartog's magnification factor x0/(T_p/K) against Ω (Fig. 18): the MHBM with
//! nh = 12, 24 and 48 against the non-stop closed form ([`NonStopCurve`]), drawn only where
//! that closed form holds (no stops).

use super::omega_plot::{self, Curve, CurveStyle, Marker, OmegaPlot};
use super::FigureFile;
use super::{render_figure, style, Area, PanelMap, RenderInfo};
use crate::error::Result;
use crate::results::annotations::NonStopCurve;
use crate::results::table::span;
use crate::results::{Annotations, Column, SweepTable};

/// One MHBM series (one per branch).
#[derive(Debug, Clone)]
pub struct MagnificationSeries {
    /// Magnification x0/(T_p/K) against Ω, one curve per branch.
    pub curves: Vec<Curve>,
}

impl MagnificationSeries {
    /// The `magnification` column of a den-hartog sweep.
    pub fn from_sweep(d: &SweepTable, label: &str, st: CurveStyle) -> Result<MagnificationSeries> {
        Ok(MagnificationSeries {
            curves: Curve::from_sweep(d, Column::Magnification, label, st)?,
        })
    }
}

/// The closed form as a curve; NaN (a gap) where it does not hold.
pub fn closed_form_curve(closed: &NonStopCurve) -> Curve {
    let where_ = closed
        .valid_intervals
        .iter()
        .map(|i| format!("{}–{}", style::g(i[0]), style::g(i[1])))
        .collect::<Vec<_>>()
        .join(", ");
    Curve::solved(
        format!("Den Hartog closed form (non-stop; holds for Ω in {where_})"),
        closed.omega.clone(),
        closed.magnification.clone(),
        CurveStyle::line(0).with_width(3),
    )
}

/// The Ω span of the series (the closed form is drawn over it).
pub fn omega_span(series: &[MagnificationSeries]) -> (f64, f64) {
    let xs: Vec<f64> = series
        .iter()
        .flat_map(|s| s.curves.iter().flat_map(|c| c.x.iter().copied()))
        .collect();
    span(&xs)
}

/// The closed form for T_p = `tp` over the series' Ω span, as the plot draws it.
pub fn closed_form(series: &[MagnificationSeries], tp: f64) -> NonStopCurve {
    let (lo, hi) = omega_span(series);
    NonStopCurve::new(tp, lo, hi, 800)
}

/// The panel of kind 8: the closed form (a thick line, no markers) under the MHBM series,
/// with the Ω = 1/n guides over the series' span.
pub fn plot(series: &[MagnificationSeries], closed: &NonStopCurve, title: &str) -> OmegaPlot {
    let mut curves: Vec<Curve> = series.iter().flat_map(|s| s.curves.clone()).collect();
    let (lo, hi) = omega_span(series);
    let mut cf = closed_form_curve(closed);
    cf.style.marker = None;
    curves.insert(0, cf);
    OmegaPlot {
        title: title.to_string(),
        x_label: "Ω = ω/ω_n (excitation over natural frequency)".into(),
        y_label: style::column_label("magnification"),
        curves,
        annotations: Annotations {
            guides: Annotations::guides_in(lo, hi),
            ..Default::default()
        },
        ..Default::default()
    }
}

/// The default styles of the nh = 12, 24, 48 series: markers like the paper's ooo and xxx.
pub fn nh_style(k: usize) -> CurveStyle {
    let m = [Marker::Circle, Marker::Cross, Marker::Square][k % 3];
    let mut s = CurveStyle::line(k + 1).with_marker(m);
    s.width = 1;
    s.marker_size = 4;
    s.marker_every = 3;
    s
}

/// Draws [`plot`] into `area` and returns its pixel map.
pub fn draw(
    area: &Area,
    series: &[MagnificationSeries],
    closed: &NonStopCurve,
    title: &str,
) -> Result<PanelMap> {
    omega_plot::draw(area, &plot(series, closed, title))
}

/// Renders [`plot`] to a 1200 × 750 figure at `out` (PNG, SVG or PDF); errs when drawing or writing fails.
pub fn render(
    out: &FigureFile,
    series: &[MagnificationSeries],
    closed: &NonStopCurve,
    title: &str,
) -> Result<RenderInfo> {
    let p = plot(series, closed, title);
    render_figure(out, style::PANEL, |a| Ok(vec![omega_plot::draw(a, &p)?]))
}
