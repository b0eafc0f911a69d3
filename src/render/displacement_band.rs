//! Kind 2: the max–min of δ2 against Ω (Figs. 3b, 7b), with the mean dashed.

use super::omega_plot::{self, OmegaPlot};
use super::FigureFile;
use super::{render_figure, style, Area, PanelMap, RenderInfo};
use crate::error::Result;
use crate::results::{Annotations, Signal, SweepTable};

/// The panel of kind 2 for one sweep.
pub fn plot(d: &SweepTable, ann: &Annotations, title: &str) -> Result<OmegaPlot> {
    super::velocity_band::band_plot(d, ann, title, Signal::D2, "δ₂", 2)
}

/// Draws [`plot`] into `area` and returns its pixel map; errs when a δ2 column is missing.
pub fn draw(area: &Area, d: &SweepTable, ann: &Annotations, title: &str) -> Result<PanelMap> {
    omega_plot::draw(area, &plot(d, ann, title)?)
}

/// Renders [`plot`] to a 1200 × 750 figure at `out` (PNG, SVG or PDF); errs when a δ2 column is missing or
/// drawing or writing fails.
pub fn render(
    out: &FigureFile,
    d: &SweepTable,
    ann: &Annotations,
    title: &str,
) -> Result<RenderInfo> {
    let p = plot(d, ann, title)?;
    render_figure(out, style::PANEL, |a| Ok(vec![omega_plot::draw(a, &p)?]))
}
