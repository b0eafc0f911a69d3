//! The frequency-response panel shared by kinds 1, 2, 3 and 8: curves and bands against Ω with
//! their annotations: guide lines at Ω = 1/n, shading of pure stick (eq. 37),
//! peak markers classified by [`crate::results::peaks`], and points that did not converge
//! marked apart (as × on the Ω axis), never joined to their neighbours.

use super::{perr, style, Area, PanelLayout, PanelMap, PixelBox};
use crate::error::Result;
use crate::results::peaks::PeakKind;
use crate::results::{Annotations, Column, LabelKind, SpecialPoint, SweepTable};
use plotters::prelude::*;

mod draw;
pub use draw::draw;

/// A point marker.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Marker {
    /// An open circle (also Neimark–Sacker labels and unclassified peaks).
    Circle,
    /// A diagonal cross × (also points that did not converge).
    Cross,
    /// An open square (also transitional peaks).
    Square,
    /// A filled triangle pointing up (also resonance peaks).
    Triangle,
    /// A plus sign + (also branch points).
    Plus,
    /// Bifurcation symbols (folds, branch points): filled.
    Diamond,
    /// A filled triangle pointing down (period doublings).
    InvertedTriangle,
}

/// How a curve is drawn.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CurveStyle {
    /// Colour of the line and the markers.
    pub color: RGBColor,
    /// Line width in pixels.
    pub width: u32,
    /// Join the points by a line (false: markers only).
    pub line: bool,
    /// Dash the line (10 on, 6 off, in pixels); an unstable stretch of a dashed curve is dotted.
    pub dashed: bool,
    /// The marker drawn on the points, if any.
    pub marker: Option<Marker>,
    /// Half the marker's width in pixels.
    pub marker_size: u32,
    /// Draw a marker at every k-th point only (dense analytic curves stay readable).
    pub marker_every: usize,
}

impl CurveStyle {
    /// A solid line in palette colour `i`.
    pub fn line(i: usize) -> CurveStyle {
        CurveStyle {
            color: style::color(i),
            width: 2,
            line: true,
            dashed: false,
            marker: None,
            marker_size: 5,
            marker_every: 1,
        }
    }
    /// A dashed line.
    pub fn dashed(i: usize) -> CurveStyle {
        CurveStyle {
            dashed: true,
            ..CurveStyle::line(i)
        }
    }
    /// Markers only (e.g. time integration at a few Ω).
    pub fn markers(i: usize, m: Marker) -> CurveStyle {
        CurveStyle {
            line: false,
            marker: Some(m),
            ..CurveStyle::line(i)
        }
    }
    /// With marker `m` on the points.
    pub fn with_marker(mut self, m: Marker) -> CurveStyle {
        self.marker = Some(m);
        self
    }
    /// With a marker on every `k`-th point only (k = 0 counts as 1).
    pub fn every(mut self, k: usize) -> CurveStyle {
        self.marker_every = k.max(1);
        self
    }
    /// With a line `w` pixels wide.
    pub fn with_width(mut self, w: u32) -> CurveStyle {
        self.width = w;
        self
    }
}

/// One series against Ω. Points with `ok = false` (not converged) are never joined.
#[derive(Debug, Clone, PartialEq)]
pub struct Curve {
    /// The legend entry; empty: the curve is not in the legend.
    pub label: String,
    /// Abscissa of each point: Ω, or τ (τ/P) on a time panel.
    pub x: Vec<f64>,
    /// Ordinate of each point, in data units (the panel takes log10 where it is log-scaled).
    pub y: Vec<f64>,
    /// Whether each point converged; the others cut the line and are marked × on the Ω axis.
    pub ok: Vec<bool>,
    /// How the curve is drawn.
    pub style: CurveStyle,
    /// Floquet stability per point: `Some(false)` stretches are drawn dashed. Empty or
    /// `None`: unknown, drawn in the curve's own style.
    pub stable: Vec<Option<bool>>,
}

/// A drawable run of a curve in one line style.
#[derive(Debug, Clone, PartialEq)]
pub struct Segment {
    /// The run is Floquet-unstable (drawn dashed).
    pub unstable: bool,
    /// The run's points (x, y), in curve order.
    pub points: Vec<(f64, f64)>,
}

impl Curve {
    /// A curve through (`x`, `y`) with convergence flags `ok` (all of one length); stability
    /// unknown.
    pub fn new(
        label: impl Into<String>,
        x: Vec<f64>,
        y: Vec<f64>,
        ok: Vec<bool>,
        style: CurveStyle,
    ) -> Curve {
        Curve {
            label: label.into(),
            x,
            y,
            ok,
            style,
            stable: Vec::new(),
        }
    }

    /// With stability flags per point.
    pub fn with_stability(mut self, stable: Vec<Option<bool>>) -> Curve {
        self.stable = stable;
        self
    }

    fn unstable_at(&self, i: usize) -> bool {
        self.stable.get(i).copied().flatten() == Some(false)
    }

    /// The drawable runs (see [`Curve::segments`]) cut where the stability changes. The cut sits
    /// midway between the last point of one kind and the first of the other, and both pieces
    /// reach it, so the line stays continuous where only its dash changes.
    pub fn styled_segments(&self) -> Vec<Segment> {
        let mut out = Vec::new();
        let drawable = |i: usize| self.ok[i] && self.x[i].is_finite() && self.y[i].is_finite();
        let mut i = 0;
        let n = self.x.len();
        while i < n {
            if !drawable(i) {
                i += 1;
                continue;
            }
            let mut cur = Segment {
                unstable: self.unstable_at(i),
                points: vec![(self.x[i], self.y[i])],
            };
            i += 1;
            while i < n && drawable(i) {
                let u = self.unstable_at(i);
                if u != cur.unstable {
                    let mid = (
                        0.5 * (self.x[i - 1] + self.x[i]),
                        0.5 * (self.y[i - 1] + self.y[i]),
                    );
                    cur.points.push(mid);
                    out.push(std::mem::replace(
                        &mut cur,
                        Segment {
                            unstable: u,
                            points: vec![mid],
                        },
                    ));
                }
                cur.points.push((self.x[i], self.y[i]));
                i += 1;
            }
            out.push(cur);
        }
        out
    }

    /// All points solved (analytic series).
    pub fn solved(label: impl Into<String>, x: Vec<f64>, y: Vec<f64>, style: CurveStyle) -> Curve {
        let ok = vec![true; x.len()];
        Curve::new(label, x, y, ok, style)
    }

    /// A column of a sweep, one curve per branch (sorted by Ω; an arclength curve in row
    /// order), with the rows' stability. A second grid branch is dashed.
    pub fn from_sweep(
        d: &SweepTable,
        column: Column,
        label: &str,
        style: CurveStyle,
    ) -> Result<Vec<Curve>> {
        let col = d.column(column)?;
        let branches = d.branches();
        let many = branches.len() > 1;
        Ok(branches
            .into_iter()
            .enumerate()
            .map(|(k, (name, idx))| {
                let mut s = style;
                // Arclength curves are one solution curve cut only by the range: same style.
                if k > 0 && !d.arclength {
                    s.dashed = true;
                }
                let label = if !many || label.is_empty() {
                    label.to_string()
                } else if d.arclength {
                    format!("{label} ({name})")
                } else {
                    format!("{label} ({name} sweep)")
                };
                Curve::new(
                    label,
                    idx.iter().map(|&i| d.omega[i]).collect(),
                    idx.iter().map(|&i| col[i]).collect(),
                    idx.iter().map(|&i| d.converged[i]).collect(),
                    s,
                )
                .with_stability(
                    idx.iter()
                        .map(|&i| d.stable.get(i).copied().flatten())
                        .collect(),
                )
            })
            .collect())
    }

    /// Runs of consecutive drawable points (ok and finite).
    pub fn segments(&self) -> Vec<Vec<(f64, f64)>> {
        let mut out = Vec::new();
        let mut cur = Vec::new();
        for i in 0..self.x.len() {
            if self.ok[i] && self.x[i].is_finite() && self.y[i].is_finite() {
                cur.push((self.x[i], self.y[i]));
            } else if !cur.is_empty() {
                out.push(std::mem::take(&mut cur));
            }
        }
        if !cur.is_empty() {
            out.push(cur);
        }
        out
    }
}

/// A filled band between two curves (e.g. the max–min of δ1').
#[derive(Debug, Clone, PartialEq)]
pub struct Band {
    /// The legend entry (on the first drawn piece; empty: none).
    pub label: String,
    /// Ω of each point.
    pub x: Vec<f64>,
    /// The lower edge (the minimum over a period) at each point.
    pub lo: Vec<f64>,
    /// The upper edge (the maximum over a period) at each point.
    pub hi: Vec<f64>,
    /// Whether each point converged; the band has a gap where not.
    pub ok: Vec<bool>,
    /// Fill colour, drawn at 22 % opacity.
    pub color: RGBColor,
}

/// A bifurcation symbol at a point (Ω, y) of a panel's curve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpecialMark {
    /// Which bifurcation; sets the symbol and colour ([`label_style`]).
    pub kind: LabelKind,
    /// Ω of the label.
    pub omega: f64,
    /// The curve's value at `omega`, interpolated between its rows ([`special_marks`]).
    pub y: f64,
}

/// The symbol and colour of a label kind.
pub fn label_style(k: LabelKind) -> (Marker, RGBColor, &'static str) {
    match k {
        LabelKind::Fold => (Marker::Diamond, style::FOLD, "fold"),
        LabelKind::PeriodDoubling => (
            Marker::InvertedTriangle,
            style::PERIOD_DOUBLING,
            "period doubling (μ through −1)",
        ),
        LabelKind::NeimarkSacker => (
            Marker::Circle,
            style::NEIMARK_SACKER,
            "Neimark–Sacker (complex pair)",
        ),
        LabelKind::BranchPoint => (Marker::Plus, style::BRANCH_POINT, "branch point"),
    }
}

/// Places each of `labels` on the curve of `column`: on an arclength curve between the two
/// rows whose s brackets the label's s (the pair whose Ω there is nearest the label's Ω, as
/// curves restart s at 0); on a grid between the two rows of a branch that bracket its Ω,
/// preferring the pair whose stability differs (the label sits where it changes). y is
/// interpolated linearly between the pair.
pub fn special_marks(d: &SweepTable, labels: &[SpecialPoint], column: Column) -> Vec<SpecialMark> {
    let Ok(col) = d.column(column) else {
        return Vec::new();
    };
    let s = d.column(Column::Arclength).ok();
    let branches = d.branches();
    let mut out = Vec::new();
    for l in labels {
        // (score, y): lower score wins.
        let mut best: Option<(f64, f64)> = None;
        for (_, idx) in &branches {
            for w in idx.windows(2) {
                let (a, b) = (w[0], w[1]);
                if !(d.converged[a] && d.converged[b]) {
                    continue;
                }
                let (ya, yb) = (col[a], col[b]);
                let (t, score) = match (d.arclength, s) {
                    (true, Some(s)) => {
                        let (sa, sb) = (s[a], s[b]);
                        if !(sa <= l.s && l.s <= sb) || sb <= sa {
                            continue;
                        }
                        let t = (l.s - sa) / (sb - sa);
                        let w = d.omega[a] + t * (d.omega[b] - d.omega[a]);
                        (t, (w - l.omega).abs())
                    }
                    _ => {
                        let (wa, wb) = (d.omega[a], d.omega[b]);
                        if !(wa.min(wb) <= l.omega && l.omega <= wa.max(wb)) {
                            continue;
                        }
                        let t = if wb != wa {
                            (l.omega - wa) / (wb - wa)
                        } else {
                            0.0
                        };
                        let changes = d.stable[a].is_some()
                            && d.stable[b].is_some()
                            && d.stable[a] != d.stable[b];
                        (t, if changes { 0.0 } else { 1.0 })
                    }
                };
                let y = ya + t * (yb - ya);
                if y.is_finite() && best.is_none_or(|(sc, _)| score < sc) {
                    best = Some((score, y));
                }
            }
        }
        if let Some((_, y)) = best {
            out.push(SpecialMark {
                kind: l.kind,
                omega: l.omega,
                y,
            });
        }
    }
    out
}

/// The (dash, gap) in pixels of an unstable stretch of a solid curve.
pub const UNSTABLE_DASH: (u32, u32) = (5, 5);

/// Where a panel's legend sits.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LegendAt {
    /// Upper right corner of the plotting area (the default).
    UpperRight,
    /// Upper left corner of the plotting area.
    UpperLeft,
    /// Lower right corner of the plotting area.
    LowerRight,
    /// Lower left corner of the plotting area.
    LowerLeft,
}

/// An Ω panel.
#[derive(Debug, Clone, Default)]
pub struct OmegaPlot {
    /// Caption above the panel; empty: none.
    pub title: String,
    /// Label of the x axis; empty: [`style::OMEGA_LABEL`].
    pub x_label: String,
    /// Label of the y axis: symbol and quantity (see [`style::column_label`]).
    pub y_label: String,
    /// Curves, drawn in order over the bands.
    pub curves: Vec<Curve>,
    /// Filled bands, drawn under the curves and over the stick shading.
    pub bands: Vec<Band>,
    /// Stick shading, Ω = 1/n guides and peak markers; its `labels` are not drawn (see `specials`).
    pub annotations: Annotations,
    /// Peaks drawn at their (Ω, value) (d2_rms panels); elsewhere as ticks on the top edge.
    pub peaks_on_curve: bool,
    /// A log10 y axis (values ≤ 0 are not drawn).
    pub log_y: bool,
    /// Fixed x range; None: the span of the data.
    pub x_range: Option<(f64, f64)>,
    /// Fixed y range in data units (not log10); None: the span of the data, padded below
    /// and, for the legend, more above.
    pub y_range: Option<(f64, f64)>,
    /// Where the legend goes.
    pub legend_pos: Option<LegendAt>,
    /// Bifurcation symbols on the curves (folds, period doublings, ...).
    pub specials: Vec<SpecialMark>,
}

fn ty(log: bool, v: f64) -> f64 {
    if log {
        if v > 0.0 {
            v.log10()
        } else {
            f64::NAN
        }
    } else {
        v
    }
}

/// The strokes and fill of a marker of half-size `s` centred on (0, 0): two polylines and a
/// filled polygon (empty or transparent where unused), so every marker has one element type.
type MarkerShape = (Vec<(i32, i32)>, Vec<(i32, i32)>, Vec<(i32, i32)>);
/// Two polylines of a legend's line sample (the second empty unless dashed).
type LineSample = (Vec<(i32, i32)>, Vec<(i32, i32)>);

fn marker_shape(m: Marker, s: i32) -> MarkerShape {
    match m {
        Marker::Circle => (
            (0..=20)
                .map(|k| {
                    let a = std::f64::consts::TAU * k as f64 / 20.0;
                    (
                        (s as f64 * a.cos()).round() as i32,
                        (s as f64 * a.sin()).round() as i32,
                    )
                })
                .collect(),
            vec![],
            vec![],
        ),
        Marker::Square => (
            vec![(-s, -s), (s, -s), (s, s), (-s, s), (-s, -s)],
            vec![],
            vec![],
        ),
        Marker::Cross => (vec![(-s, -s), (s, s)], vec![(-s, s), (s, -s)], vec![]),
        Marker::Plus => (vec![(-s, 0), (s, 0)], vec![(0, -s), (0, s)], vec![]),
        Marker::Triangle => (
            vec![(0, -s), (-s, s), (s, s), (0, -s)],
            vec![],
            vec![(0, -s), (-s, s), (s, s)],
        ),
        Marker::InvertedTriangle => (
            vec![(0, s), (-s, -s), (s, -s), (0, s)],
            vec![],
            vec![(0, s), (-s, -s), (s, -s)],
        ),
        Marker::Diamond => (
            vec![(0, -s), (s, 0), (0, s), (-s, 0), (0, -s)],
            vec![],
            vec![(0, -s), (s, 0), (0, s), (-s, 0)],
        ),
    }
}

/// A marker as one element at `at` (in the coordinates of the area it is drawn on).
fn marker_element<'a, DB: DrawingBackend + 'a>(
    at: (i32, i32),
    m: Marker,
    s: i32,
    c: RGBColor,
) -> impl IntoDynElement<'a, DB, (i32, i32)> {
    legend_parts(at, (vec![], vec![]), c.stroke_width(2), Some(m), s, c)
}

/// A line sample (two polylines) and a marker, as one element at `at`.
fn legend_parts<'a, DB: DrawingBackend + 'a>(
    at: (i32, i32),
    lines: LineSample,
    ls: ShapeStyle,
    m: Option<Marker>,
    s: i32,
    c: RGBColor,
) -> impl IntoDynElement<'a, DB, (i32, i32)> {
    let (p1, p2, fill) = match m {
        Some(m) => marker_shape(m, s),
        None => (vec![], vec![], vec![]),
    };
    let dx = if lines.0.is_empty() { 0 } else { 11 };
    let sh = |v: Vec<(i32, i32)>| v.into_iter().map(|(x, y)| (x + dx, y)).collect::<Vec<_>>();
    let st = c.stroke_width(2);
    let fill_style = if fill.is_empty() {
        TRANSPARENT.filled()
    } else {
        c.filled()
    };
    let fill = if fill.is_empty() {
        vec![(0, 0), (0, 0), (0, 0)]
    } else {
        sh(fill)
    };
    EmptyElement::at(at)
        + PathElement::new(lines.0, ls)
        + PathElement::new(lines.1, ls)
        + PathElement::new(sh(p1), st)
        + PathElement::new(sh(p2), st)
        + Polygon::new(fill, fill_style)
}

/// Draws a marker at the absolute pixel `abs` on `area` (which may be shifted in a figure).
fn mark(area: &Area, abs: (i32, i32), m: Marker, size: i32, c: RGBColor) -> Result<()> {
    let (bx, by) = area.get_base_pixel();
    let (p1, p2, fill) = marker_shape(m, size);
    let st = c.stroke_width(2);
    let at = (abs.0 - bx, abs.1 - by);
    let sh = |v: Vec<(i32, i32)>| {
        v.into_iter()
            .map(|(x, y)| (x + at.0, y + at.1))
            .collect::<Vec<_>>()
    };
    area.draw(&PathElement::new(sh(p1), st)).map_err(perr)?;
    area.draw(&PathElement::new(sh(p2), st)).map_err(perr)?;
    if !fill.is_empty() {
        area.draw(&Polygon::new(sh(fill), c.filled()))
            .map_err(perr)?;
    }
    Ok(())
}

fn peak_style(k: &PeakKind) -> (RGBColor, Marker) {
    match k {
        PeakKind::Transitional { .. } => (style::PEAK_TRANSITIONAL, Marker::Square),
        PeakKind::SuperHarmonic { .. } | PeakKind::Primary { .. } => {
            (style::PEAK_RESONANT, Marker::Triangle)
        }
        PeakKind::Unclassified => (style::PEAK_OTHER, Marker::Circle),
    }
}

/// The legend's sample of a series: a short line (solid or dashed) and its marker.
fn legend_glyph<'a, DB: DrawingBackend + 'a>(
    x: i32,
    y: i32,
    st: CurveStyle,
    m: Option<Marker>,
) -> impl IntoDynElement<'a, DB, (i32, i32)> {
    let ls = st.color.stroke_width(st.width);
    let lines = match (st.line, st.dashed) {
        (true, false) => (vec![(0, 0), (22, 0)], vec![]),
        (true, true) => (vec![(0, 0), (8, 0)], vec![(14, 0), (22, 0)]),
        _ => (vec![], vec![]),
    };
    let (x, m) = if st.line { (x, m) } else { (x + 11, m) };
    legend_parts((x, y), lines, ls, m, 5, st.color)
}
