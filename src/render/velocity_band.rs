//! Kind 1: the max–mean–min band of δ1' against Ω (Figs. 3a, 7a, 12a).

use super::omega_plot::{self, Band, Curve, CurveStyle, OmegaPlot};
use super::FigureFile;
use super::{render_figure, style, Area, PanelMap, RenderInfo};
use crate::error::Result;
use crate::results::{Annotations, Signal, SweepTable};

/// The max and min of `signal` (δ1' or δ2) as curves of one style, and the mean dashed when
/// `mean`. Labels: `"<label> max/min"`, `"<label> mean"`.
pub fn extreme_curves(
    d: &SweepTable,
    signal: Signal,
    label: &str,
    st: CurveStyle,
    mean: bool,
) -> Result<Vec<Curve>> {
    let mut out = Vec::new();
    let mx = Curve::from_sweep(d, signal.max(), &format!("{label} max / min"), st)?;
    let mut mn = Curve::from_sweep(d, signal.min(), "", st)?;
    for c in &mut mn {
        c.label.clear();
    }
    out.extend(mx);
    out.extend(mn);
    if mean {
        let mut ms = st;
        ms.dashed = true;
        ms.width = st.width.max(2);
        out.extend(Curve::from_sweep(
            d,
            signal.mean(),
            &format!("{label} mean"),
            ms,
        )?);
    }
    Ok(out)
}

/// The filled band between max and min of `signal`, one per branch.
pub fn band(
    d: &SweepTable,
    signal: Signal,
    label: &str,
    color: plotters::style::RGBColor,
) -> Result<Vec<Band>> {
    let hi = d.column(signal.max())?;
    let lo = d.column(signal.min())?;
    Ok(d.branches()
        .into_iter()
        .enumerate()
        .map(|(k, (_, idx))| Band {
            label: if k == 0 {
                label.to_string()
            } else {
                String::new()
            },
            x: idx.iter().map(|&i| d.omega[i]).collect(),
            lo: idx.iter().map(|&i| lo[i]).collect(),
            hi: idx.iter().map(|&i| hi[i]).collect(),
            ok: idx.iter().map(|&i| d.converged[i]).collect(),
            color,
        })
        .collect())
}

/// The max–min band panel of one signal (δ1' for kind 1, δ2 for kind 2).
pub fn band_plot(
    d: &SweepTable,
    ann: &Annotations,
    title: &str,
    signal: Signal,
    symbol: &str,
    color: usize,
) -> Result<OmegaPlot> {
    Ok(OmegaPlot {
        title: title.to_string(),
        y_label: style::column_label(signal.prefix()),
        curves: extreme_curves(d, signal, symbol, CurveStyle::line(color), true)?,
        bands: band(
            d,
            signal,
            &format!("{symbol} range over a period"),
            style::color(color),
        )?,
        annotations: ann.clone(),
        // Bifurcation symbols on the upper edge of the band.
        specials: omega_plot::special_marks(d, &ann.labels, signal.max()),
        ..Default::default()
    })
}

/// The panel of kind 1 for one sweep.
pub fn plot(d: &SweepTable, ann: &Annotations, title: &str) -> Result<OmegaPlot> {
    band_plot(d, ann, title, Signal::D1p, "δ₁′", 1)
}

/// Draws [`plot`] into `area` and returns its pixel map; errs when a δ1' column is missing.
pub fn draw(area: &Area, d: &SweepTable, ann: &Annotations, title: &str) -> Result<PanelMap> {
    omega_plot::draw(area, &plot(d, ann, title)?)
}

/// Renders [`plot`] to a 1200 × 750 figure at `out` (PNG, SVG or PDF); errs when a δ1' column is missing or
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
