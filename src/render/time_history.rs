//! Kind 4: time histories over one or more periods of the excitation torque, δ1', T_f and δ2
//! (Figs. 6, 10, 13), with several methods overlaid (MHBM, analytic, time integration).

use super::data::{TimeHistoryData, TimeSeries};
use super::omega_plot::{self, Curve, CurveStyle, OmegaPlot};
use super::FigureFile;
use super::{render_figure, style, Area, PanelMap, RenderInfo};
use crate::error::{InvalidInput, Result};

/// A quantity of a time history.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Quantity {
    /// Excitation torque T_e over T_sf (the right side of eq. 3a).
    Excitation,
    /// δ1', the slip velocity across the friction interface (eq. 4a).
    D1p,
    /// Friction torque T_f = f(δ1') over T_sf (eq. 4b).
    Tf,
    /// δ2, the downstream relative displacement (eq. 4b).
    D2,
}

impl Quantity {
    /// All four, in the order the panels stack (T_e on top).
    pub const ALL: [Quantity; 4] = [
        Quantity::Excitation,
        Quantity::D1p,
        Quantity::Tf,
        Quantity::D2,
    ];
    /// The column of the time-history CSV that holds this quantity.
    pub fn column(self) -> &'static str {
        match self {
            Quantity::Excitation => "excitation",
            Quantity::D1p => "d1p",
            Quantity::Tf => "tf",
            Quantity::D2 => "d2",
        }
    }
    fn short(self) -> &'static str {
        match self {
            Quantity::Excitation => "T_e",
            Quantity::D1p => "δ₁′",
            Quantity::Tf => "T_f",
            Quantity::D2 => "δ₂",
        }
    }
    /// This quantity's samples in series `s`.
    pub fn values(self, s: &TimeSeries) -> &[f64] {
        match self {
            Quantity::Excitation => &s.excitation,
            Quantity::D1p => &s.d1p,
            Quantity::Tf => &s.tf,
            Quantity::D2 => &s.d2,
        }
    }
}

/// The style of the k-th method: the first solid, the others dashed, in palette order.
pub fn method_style(k: usize) -> CurveStyle {
    let mut s = if k == 0 {
        CurveStyle::line(0)
    } else {
        CurveStyle::dashed(k)
    };
    s.width = if k == 0 { 2 } else { 3 };
    s
}

/// The time axis: τ/P when Ω is known (periods), τ otherwise.
fn time_axis(d: &TimeHistoryData, s: &TimeSeries) -> (Vec<f64>, String) {
    match d.omega {
        Some(w) if w > 0.0 => (
            s.tau
                .iter()
                .map(|t| t * w / std::f64::consts::TAU)
                .collect(),
            style::TAU_LABEL.into(),
        ),
        _ => (s.tau.clone(), "τ (dimensionless time)".into()),
    }
}

/// One panel of quantity `q`, every method overlaid.
pub fn plot(d: &TimeHistoryData, q: Quantity, title: &str) -> OmegaPlot {
    let mut curves = Vec::new();
    let mut x_label = String::new();
    for (k, s) in d.series.iter().enumerate() {
        let (t, l) = time_axis(d, s);
        x_label = l;
        let y = q.values(s).to_vec();
        if y.iter().all(|v| !v.is_finite()) {
            continue;
        }
        curves.push(Curve::solved(s.method.clone(), t, y, method_style(k)));
    }
    OmegaPlot {
        title: title.to_string(),
        x_label,
        y_label: format!("{} ", q.short())
            + style::column_label(q.column())
                .split_once(' ')
                .map(|x| x.1)
                .unwrap_or(""),
        curves,
        legend_pos: Some(omega_plot::LegendAt::UpperRight),
        ..Default::default()
    }
}

/// Stacked panels of the chosen quantities; the title goes on the first.
pub fn draw(
    area: &Area,
    d: &TimeHistoryData,
    quantities: &[Quantity],
    title: &str,
) -> Result<Vec<PanelMap>> {
    let parts = area.split_evenly((quantities.len(), 1));
    let mut maps = Vec::new();
    for (i, (a, &q)) in parts.iter().zip(quantities).enumerate() {
        let t = if i == 0 { title } else { "" };
        maps.push(omega_plot::draw(a, &plot(d, q, t))?);
    }
    Ok(maps)
}

/// Renders the chosen quantities (all four by default) stacked.
pub fn render_quantities(
    out: &FigureFile,
    d: &TimeHistoryData,
    quantities: &[Quantity],
    title: &str,
) -> Result<RenderInfo> {
    if d.series.is_empty() {
        return Err(
            InvalidInput::new("time history", "no rows", "at least one method's series").into(),
        );
    }
    let h = 120 + 430 * quantities.len() as u32;
    render_figure(out, (1200, h), |a| draw(a, d, quantities, title))
}

/// Renders all four quantities stacked ([`render_quantities`]); errs when `d` has no series
/// or drawing or writing fails.
pub fn render(out: &FigureFile, d: &TimeHistoryData, title: &str) -> Result<RenderInfo> {
    render_quantities(out, d, &Quantity::ALL, title)
}
