//! Kind 8: Den Hartog's magnification factor x0/(T_p/K) against Ω (Fig. 18): the MHBM with
//! nh = 12, 24 and 48 against the closed form of [`crate::analytic::den_hartog::non_stop`],
//! drawn only where that closed form holds (no stops).

use super::data::SweepData;
use super::omega_plot::{self, Annotations, Curve, CurveStyle, Marker, OmegaPlot};
use super::{render_png, style, Area, PanelMap, RenderInfo};
use crate::analytic::den_hartog::{non_stop, valid_intervals};
use crate::error::Result;
use std::path::Path;

/// One MHBM series (one per branch).
#[derive(Debug, Clone)]
pub struct MagnificationSeries {
    pub curves: Vec<Curve>,
}

impl MagnificationSeries {
    /// The `magnification` column of a den-hartog sweep.
    pub fn from_sweep(d: &SweepData, label: &str, st: CurveStyle) -> Result<MagnificationSeries> {
        Ok(MagnificationSeries {
            curves: Curve::from_sweep(d, "magnification", label, st)?,
        })
    }
}

/// The closed form on `points` Ω between lo and hi; NaN (a gap) where it does not hold.
pub fn closed_form_curve(tp: f64, lo: f64, hi: f64, points: usize) -> Curve {
    let w: Vec<f64> = (0..points)
        .map(|k| lo + (hi - lo) * k as f64 / (points - 1) as f64)
        .collect();
    let y: Vec<f64> = w
        .iter()
        .map(|&w| non_stop(tp, w).map(|s| s.magnification).unwrap_or(f64::NAN))
        .collect();
    let iv = valid_intervals(tp, &w);
    let where_ = iv
        .iter()
        .map(|i| format!("{}–{}", style::g(i[0]), style::g(i[1])))
        .collect::<Vec<_>>()
        .join(", ");
    Curve::solved(
        format!("Den Hartog closed form (non-stop; holds for Ω in {where_})"),
        w,
        y,
        CurveStyle::line(0).with_width(3),
    )
}

pub fn plot(series: &[MagnificationSeries], tp: f64, title: &str) -> OmegaPlot {
    let mut curves: Vec<Curve> = series.iter().flat_map(|s| s.curves.clone()).collect();
    let xs: Vec<f64> = curves.iter().flat_map(|c| c.x.clone()).collect();
    let (lo, hi) = super::data::span(&xs);
    let mut cf = closed_form_curve(tp, lo, hi, 800);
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

pub fn draw(area: &Area, series: &[MagnificationSeries], tp: f64, title: &str) -> Result<PanelMap> {
    omega_plot::draw(area, &plot(series, tp, title))
}

pub fn render(
    path: &Path,
    series: &[MagnificationSeries],
    tp: f64,
    title: &str,
) -> Result<RenderInfo> {
    let p = plot(series, tp, title);
    render_png(path, style::PANEL, |a| Ok(vec![omega_plot::draw(a, &p)?]))
}
