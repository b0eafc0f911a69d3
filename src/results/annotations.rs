//! What a frequency-response plot marks besides its curves, computed from the table and the
//! closed forms: the guide lines at Ω = 1/n, the pure-stick intervals and stick-slip
//! boundaries of eq. (37), the classified peaks of d2_rms per branch, the bifurcation labels,
//! Den Hartog's non-stop closed form (Fig. 18) and the boundary over an atlas (eq. 37 with one
//! parameter varied). sweep.json's `peaks` block is built here as the plots mark them.

use super::peaks::{branch_peaks, data_boundaries, Peak, PeakReport, PeakSettings};
use super::table::{Column, SweepTable};
use crate::analytic::den_hartog::{non_stop, valid_intervals};
use crate::analytic::stick::stick_boundary;
use crate::params::{OmegaRange, Params};
use crate::stability::labels::LabelKind;

/// A labelled point of a curve, as sweep.json's `stability.labels` lists it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpecialPoint {
    /// What the point is: a fold, a period doubling, a Neimark-Sacker or a branch point.
    pub kind: LabelKind,
    /// Ω of the point, eq. (2i).
    pub omega: f64,
    /// The arclength there (0 on a grid sweep).
    pub s: f64,
}

impl SpecialPoint {
    /// From the labels of a continuation or a grid.
    pub fn from_label(l: &crate::stability::labels::Label) -> SpecialPoint {
        SpecialPoint {
            kind: l.kind,
            omega: l.omega,
            s: l.s,
        }
    }
}

/// The annotations of an Ω panel.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Annotations {
    /// Orders n with a guide line at Ω = 1/n.
    pub guides: Vec<usize>,
    /// Intervals of pure stick.
    pub stick_intervals: Vec<[f64; 2]>,
    /// Where the stick intervals came from (for the legend).
    pub stick_source: String,
    /// Peaks of d2_rms.
    pub peaks: Vec<Peak>,
    /// Bifurcation labels of the sweep (each panel places them on its own curve).
    pub labels: Vec<SpecialPoint>,
    /// The stick-slip boundaries the peaks were classified against.
    pub boundaries: Vec<f64>,
}

impl Annotations {
    /// Guides at every 1/n inside [lo, hi], n ≤ 12.
    pub fn guides_in(lo: f64, hi: f64) -> Vec<usize> {
        (1..=12)
            .filter(|&n| (lo..=hi).contains(&(1.0 / n as f64)))
            .collect()
    }

    /// The annotations of a sweep: stick intervals from eq. (37) when the parameters are known
    /// (else from the data: runs with stick_fraction = 1), the classified peaks of d2_rms, and
    /// the sweep's bifurcation `labels`.
    pub fn for_sweep(
        d: &SweepTable,
        params: Option<&Params>,
        labels: Vec<SpecialPoint>,
    ) -> Annotations {
        let (lo, hi) = d.omega_span();
        let mut ann = Annotations {
            guides: Annotations::guides_in(lo, hi),
            ..Default::default()
        };
        let mut boundaries = Vec::new();
        if let (Some(p), Ok(range)) = (
            params,
            OmegaRange::new(
                lo,
                hi.max(lo * (1.0 + 1e-9)),
                ((hi - lo) / 2000.0).max(1e-9),
            ),
        ) {
            if p.system.has_friction() {
                let sb = stick_boundary(p, &range);
                boundaries = sb.boundaries;
                ann.stick_intervals = sb.stick_intervals;
                ann.stick_source = "pure stick (eq. 37)".into();
            }
        }
        if let Ok(sf) = d.column(Column::StickFraction) {
            for (_, idx) in d.branches() {
                let w: Vec<f64> = idx.iter().map(|&i| d.omega[i]).collect();
                let s: Vec<f64> = idx.iter().map(|&i| sf[i]).collect();
                let ok: Vec<bool> = idx.iter().map(|&i| d.converged[i]).collect();
                if params.is_none() {
                    ann.stick_intervals.extend(stick_runs(&w, &s, &ok));
                    ann.stick_source = "pure stick (stick fraction = 1)".into();
                    boundaries.extend(data_boundaries(&w, &s, &ok));
                }
            }
        }
        if let Ok(rms) = d.column(Column::D2Rms) {
            let per_branch = branch_peaks(
                &d.branches(),
                &d.omega,
                rms,
                &d.converged,
                &boundaries,
                &PeakSettings::default(),
            );
            for p in per_branch.into_iter().flat_map(|b| b.peaks) {
                // Both branches find the same peak where the response is unique: keep one.
                if !ann.peaks.iter().any(|q| (q.omega - p.omega).abs() < 1e-9) {
                    ann.peaks.push(p);
                }
            }
        }
        ann.labels = labels;
        ann.boundaries = boundaries;
        ann.peaks.sort_by(|a, b| a.omega.total_cmp(&b.omega));
        ann
    }

    /// sweep.json's peak list: the peaks of d2_rms per branch, classified against these
    /// annotations' boundaries (None where the table has no d2_rms).
    pub fn peak_report(&self, d: &SweepTable) -> Option<PeakReport> {
        let rms = d.column(Column::D2Rms).ok()?;
        let settings = PeakSettings::default();
        Some(PeakReport {
            quantity: "d2_rms".into(),
            branches: branch_peaks(
                &d.branches(),
                &d.omega,
                rms,
                &d.converged,
                &self.boundaries,
                &settings,
            ),
            boundaries: self.boundaries.clone(),
            settings,
        })
    }
}

/// Runs of converged points with stick_fraction = 1, widened by half a grid step each side.
pub fn stick_runs(omega: &[f64], stick_fraction: &[f64], ok: &[bool]) -> Vec<[f64; 2]> {
    let mut out = Vec::new();
    let n = omega.len();
    let mut i = 0;
    while i < n {
        if ok[i] && stick_fraction[i] >= 1.0 - 1e-12 {
            let a = i;
            while i < n && ok[i] && stick_fraction[i] >= 1.0 - 1e-12 {
                i += 1;
            }
            let b = i - 1;
            let half_lo = if a > 0 {
                0.5 * (omega[a] - omega[a - 1])
            } else {
                0.0
            };
            let half_hi = if b + 1 < n {
                0.5 * (omega[b + 1] - omega[b])
            } else {
                0.0
            };
            out.push([omega[a] - half_lo, omega[b] + half_hi]);
        } else {
            i += 1;
        }
    }
    out
}

/// Den Hartog's non-stop closed form on an Ω grid (Fig. 18): the magnification factor, NaN (a
/// gap) where the closed form does not hold, and the intervals where it does.
#[derive(Debug, Clone, PartialEq)]
pub struct NonStopCurve {
    /// The Ω grid, eq. (2i).
    pub omega: Vec<f64>,
    /// x0/(T_p/K) at each Ω (eq. 44 with ζ = 0); NaN where the non-stop form does not hold.
    pub magnification: Vec<f64>,
    /// The [lo, hi] Ω intervals where the non-stop solution holds.
    pub valid_intervals: Vec<[f64; 2]>,
}

impl NonStopCurve {
    /// The closed form for T_p = `tp` on `points` Ω from lo to hi.
    pub fn new(tp: f64, lo: f64, hi: f64, points: usize) -> NonStopCurve {
        let omega: Vec<f64> = (0..points)
            .map(|k| lo + (hi - lo) * k as f64 / (points - 1) as f64)
            .collect();
        let magnification = omega
            .iter()
            .map(|&w| non_stop(tp, w).map(|s| s.magnification).unwrap_or(f64::NAN))
            .collect();
        let valid_intervals = valid_intervals(tp, &omega);
        NonStopCurve {
            omega,
            magnification,
            valid_intervals,
        }
    }
}

/// Points (Ω_b, value) of the stick-slip boundary of eq. (37) for `params` with the parameter
/// `name` varied over [lo, hi] (200 values), in the Ω span [w0, w1]: the curve over an atlas.
pub fn atlas_boundary(
    params: &Params,
    name: &str,
    (lo, hi): (f64, f64),
    (w0, w1): (f64, f64),
) -> Vec<(f64, f64)> {
    let mut out = Vec::new();
    let Ok(range) = OmegaRange::new(w0, w1, (w1 - w0) / 1000.0) else {
        return out;
    };
    for k in 0..=200 {
        let v = lo + (hi - lo) * k as f64 / 200.0;
        let mut p = params.clone();
        if p.set_by_name(name, v).is_err() {
            continue;
        }
        for b in stick_boundary(&p, &range).boundaries {
            out.push((b, v));
        }
    }
    out
}
