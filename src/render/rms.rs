//! Kind 3: the rms of δ2 against Ω with several series overlaid (Figs. 12b, 14b, 17b): nh = 3
//! against 12, T_m = 0 against 0.2, μk = 1, 0.95, 0.9, analytic against MHBM against time
//! integration (the last as markers). Peaks of the first series are marked and classified.

use super::omega_plot::{self, Curve, CurveStyle, OmegaPlot};
use super::FigureFile;
use super::{render_figure, style, Area, PanelMap, RenderInfo};
use crate::error::Result;
use crate::results::{Annotations, Column, SpecialPoint, SweepTable};

/// One overlaid series: curves of d2_rms (one per branch).
#[derive(Debug, Clone)]
pub struct RmsSeries {
    /// δ2 rms against Ω, one curve per branch (or one of given points).
    pub curves: Vec<Curve>,
    /// The sweep's bifurcation labels on its d2_rms curve.
    pub specials: Vec<omega_plot::SpecialMark>,
}

impl RmsSeries {
    /// The d2_rms column of a sweep, with its bifurcation `labels` marked on the curve.
    pub fn from_sweep(
        d: &SweepTable,
        labels: &[SpecialPoint],
        label: &str,
        st: CurveStyle,
    ) -> RmsSeries {
        RmsSeries {
            curves: Curve::from_sweep(d, Column::D2Rms, label, st).unwrap_or_default(),
            specials: omega_plot::special_marks(d, labels, Column::D2Rms),
        }
    }
    /// Points known to be solved (analytic values, time integration at a few Ω).
    pub fn points(label: &str, omega: Vec<f64>, rms: Vec<f64>, st: CurveStyle) -> RmsSeries {
        RmsSeries {
            curves: vec![Curve::solved(label, omega, rms, st)],
            specials: Vec::new(),
        }
    }
}

/// The panel of kind 3: the series overlaid on `ann`, with their bifurcation symbols and
/// the peaks at their (Ω, δ2 rms); `log` makes the y axis log10.
pub fn plot(series: &[RmsSeries], ann: &Annotations, title: &str, log: bool) -> OmegaPlot {
    OmegaPlot {
        title: title.to_string(),
        y_label: style::column_label("d2_rms"),
        curves: series.iter().flat_map(|s| s.curves.clone()).collect(),
        annotations: ann.clone(),
        peaks_on_curve: true,
        log_y: log,
        specials: series.iter().flat_map(|s| s.specials.clone()).collect(),
        ..Default::default()
    }
}

/// Draws [`plot`] into `area` and returns its pixel map.
pub fn draw(
    area: &Area,
    series: &[RmsSeries],
    ann: &Annotations,
    title: &str,
    log: bool,
) -> Result<PanelMap> {
    omega_plot::draw(area, &plot(series, ann, title, log))
}

/// Renders [`plot`] to a 1200 × 750 figure at `out` (PNG, SVG or PDF); errs when drawing or writing fails.
pub fn render(
    out: &FigureFile,
    series: &[RmsSeries],
    ann: &Annotations,
    title: &str,
    log: bool,
) -> Result<RenderInfo> {
    let p = plot(series, ann, title, log);
    render_figure(out, style::PANEL, |a| Ok(vec![omega_plot::draw(a, &p)?]))
}
