//! Kind 2: the max–min of δ2 against Ω (Figs. 3b, 7b), with the mean dashed.

use super::data::SweepData;
use super::omega_plot::{self, Annotations, CurveStyle, OmegaPlot};
use super::velocity_band::{band, extreme_curves};
use super::{render_png, style, Area, PanelMap, RenderInfo};
use crate::error::Result;
use std::path::Path;

/// The panel of kind 2 for one sweep.
pub fn plot(d: &SweepData, ann: &Annotations, title: &str) -> Result<OmegaPlot> {
    Ok(OmegaPlot {
        title: title.to_string(),
        y_label: style::column_label("d2"),
        curves: extreme_curves(d, "d2", "δ₂", CurveStyle::line(2), true)?,
        bands: band(d, "d2", "δ₂ range over a period", style::color(2))?,
        annotations: ann.clone(),
        // Bifurcation symbols on the upper edge of the band.
        specials: omega_plot::special_marks(d, &ann.labels, "d2_max"),
        ..Default::default()
    })
}

pub fn draw(area: &Area, d: &SweepData, ann: &Annotations, title: &str) -> Result<PanelMap> {
    omega_plot::draw(area, &plot(d, ann, title)?)
}

pub fn render(path: &Path, d: &SweepData, ann: &Annotations, title: &str) -> Result<RenderInfo> {
    let p = plot(d, ann, title)?;
    render_png(path, style::PANEL, |a| Ok(vec![omega_plot::draw(a, &p)?]))
}
