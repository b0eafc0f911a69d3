//! Special points along a solution curve or a grid branch: folds, period doublings,
//! Neimark–Sacker points and branch points, found from the Floquet multipliers of consecutive
//! points (a multiplier leaving the unit circle) and the sign of the bordered determinant.

use super::{Complex, Stability, STABILITY_TOLERANCE};
use serde::Serialize;

/// Special points along a curve.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum LabelKind {
    /// A turning point of Ω (saddle-node): a real multiplier through +1.
    Fold,
    /// A real multiplier through −1.
    PeriodDoubling,
    /// A complex pair of multipliers through the unit circle.
    NeimarkSacker,
    /// A branch point (the bordered determinant changes sign, or a multiplier crosses +1
    /// away from a fold).
    BranchPoint,
}

impl LabelKind {
    /// The kebab-case name, as written in the reports (the same spelling serde uses).
    pub fn as_str(self) -> &'static str {
        match self {
            LabelKind::Fold => "fold",
            LabelKind::PeriodDoubling => "period-doubling",
            LabelKind::NeimarkSacker => "neimark-sacker",
            LabelKind::BranchPoint => "branch-point",
        }
    }
}

/// A labelled special point.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Label {
    /// What kind of special point.
    pub kind: LabelKind,
    /// Ω of the point (for a refined fold: the located fold; otherwise interpolated linearly
    /// between the two points that bracket it).
    pub omega: f64,
    /// The arclength s there.
    pub s: f64,
    /// The index of the curve point at (fold) or just after (the others) the special point.
    pub index: usize,
    /// The multiplier that crosses the unit circle, where one does (at the point `index`).
    pub multiplier: Option<Complex>,
}

/// What the labeller reads of one point, in curve order: an arclength point gives all of it,
/// a grid point its Ω and multipliers (s = 0, no determinant sign: `det_sign` 0).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LabelPoint<'a> {
    /// Ω of the point, the dimensionless excitation frequency (eq. 2i).
    pub omega: f64,
    /// The arclength (0 on a grid).
    pub s: f64,
    /// The sign of the bordered determinant (0 where there is none).
    pub det_sign: f64,
    /// The Floquet multipliers, where computed.
    pub stability: Option<&'a Stability>,
}

/// The labels of a curve, from the folds found and the multipliers of its points.
pub fn labels(points: &[LabelPoint], folds: &[usize]) -> Vec<Label> {
    let mut out: Vec<Label> = folds
        .iter()
        .map(|&k| Label {
            kind: LabelKind::Fold,
            omega: points[k].omega,
            s: points[k].s,
            index: k,
            multiplier: points[k].stability.and_then(|s| {
                // The multiplier closest to +1.
                s.multipliers
                    .iter()
                    .min_by(|x, y| {
                        let dx = (rustfft::num_complex::Complex64::from(**x) - 1.0).norm();
                        let dy = (rustfft::num_complex::Complex64::from(**y) - 1.0).norm();
                        dx.total_cmp(&dy)
                    })
                    .copied()
            }),
        })
        .collect();
    let near_fold = |i: usize| folds.iter().any(|&k| k == i || k + 1 == i || k == i + 1);
    for i in 0..points.len().saturating_sub(1) {
        let (a, b) = (&points[i], &points[i + 1]);
        let lerp = |fa: f64, fb: f64| {
            let t = if fa != fb {
                (fa / (fa - fb)).clamp(0.0, 1.0)
            } else {
                0.5
            };
            (a.omega + t * (b.omega - a.omega), a.s + t * (b.s - a.s))
        };
        let mut bp_here = false;
        if a.det_sign * b.det_sign < 0.0 && !near_fold(i) {
            let (omega, s) = lerp(0.0, 1.0);
            out.push(Label {
                kind: LabelKind::BranchPoint,
                omega,
                s,
                index: i + 1,
                multiplier: None,
            });
            bp_here = true;
        }
        let (Some(sa), Some(sb)) = (a.stability, b.stability) else {
            continue;
        };
        let (na, nb) = (sa.unstable_count(), sb.unstable_count());
        if na == nb {
            continue;
        }
        // The multiplier that crossed: the one outside the circle (at the point with more of
        // them outside) that is closest to the circle.
        let outer = if nb > na { sb } else { sa };
        let crossing = outer
            .multipliers
            .iter()
            .map(|m| rustfft::num_complex::Complex64::from(*m))
            .filter(|m| m.norm() > 1.0 + STABILITY_TOLERANCE)
            .min_by(|x, y| x.norm().total_cmp(&y.norm()));
        let Some(mu) = crossing else { continue };
        let kind = if mu.im.abs() > 1e-6 * mu.norm() {
            LabelKind::NeimarkSacker
        } else if mu.re < 0.0 {
            LabelKind::PeriodDoubling
        } else if near_fold(i) || bp_here {
            continue; // a fold (labelled above) or a branch point already found
        } else {
            LabelKind::BranchPoint
        };
        // Interpolate where max|μ| − 1 crosses zero.
        let (fa, fb) = (sa.max_multiplier - 1.0, sb.max_multiplier - 1.0);
        let (omega, s) = lerp(fa, fb);
        out.push(Label {
            kind,
            omega,
            s,
            index: i + 1,
            multiplier: Some(mu.into()),
        });
    }
    out.sort_by(|x, y| x.s.total_cmp(&y.s));
    out
}
