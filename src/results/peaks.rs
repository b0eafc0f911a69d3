//! Peaks of a frequency response (d2_rms against Ω) and their classification (section 6, Fig. 11).
//!
//! The paper names two kinds of peak in δ2 under stick-slip: the *transitional* peak, where the
//! interface passes from pure stick to stick-slip (the boundary of eq. 37), and the *resonant*
//! (super-harmonic) peak near Ω ≈ 1/n, where the n-th harmonic of T_f drives the downstream
//! path at its natural frequency. The finder works on converged points only: a point that did
//! not converge splits the curve, so no peak is ever made from an unsolved value.

use serde::{Deserialize, Serialize};

/// What a peak is, by where it sits.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum PeakKind {
    /// At a stick-slip boundary Ω_b of eq. (37).
    Transitional {
        /// Ω_b, the boundary nearest the peak.
        boundary: f64,
    },
    /// Near Ω = 1/n, n ≥ 2.
    SuperHarmonic {
        /// n, the harmonic of T_f that drives the resonance.
        order: usize,
        /// n·Ω − 1 at the peak.
        detuning: f64,
    },
    /// Near Ω = 1: the primary resonance.
    Primary {
        /// Ω − 1 at the peak.
        detuning: f64,
    },
    /// Neither: reported, never forced into a class.
    Unclassified,
}

impl PeakKind {
    /// A short label for plots: "T", "1/3", "1/1", "?".
    pub fn label(&self) -> String {
        match self {
            PeakKind::Transitional { .. } => "T".into(),
            PeakKind::SuperHarmonic { order, .. } => format!("1/{order}"),
            PeakKind::Primary { .. } => "1/1".into(),
            PeakKind::Unclassified => "?".into(),
        }
    }
}

/// One peak.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Peak {
    /// Ω at the peak's grid point.
    pub omega: f64,
    /// The peak value (d2_rms).
    pub value: f64,
    /// Topographic prominence: the height above the higher of the two lowest points that
    /// separate it from a higher point (or the end of its converged segment).
    pub prominence: f64,
    /// The index of the peak in the input arrays.
    pub index: usize,
    /// Its class: transitional, super-harmonic, primary or unclassified.
    pub kind: PeakKind,
}

/// How peaks are found and classified.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PeakSettings {
    /// A peak must rise by this fraction of the largest value in the curve above its
    /// surroundings. 2% keeps the paper's small 1/5 and 1/7 peaks and drops grid noise, which
    /// is orders of magnitude smaller on converged MHBM curves.
    pub min_relative_prominence: f64,
    /// |n·Ω − 1| ≤ this makes a peak resonant of order n. 0.1: under stick-slip the effective
    /// stiffness and inertia move the resonance; the paper's own 1/3 and 1/4 peaks sit at
    /// Ω ≈ 0.32 and 0.23, i.e. n·Ω = 0.96 and 0.92.
    pub max_detuning: f64,
    /// A peak within this relative distance of a stick-slip boundary, |Ω − Ω_b| ≤ w·Ω_b (or
    /// two grid steps), is transitional — in [`find_peaks`] only when the curve falls
    /// monotonically from the peak to the boundary, i.e. the peak is the first maximum met on
    /// leaving pure stick. 10%: in the paper's case the stick-slip motion just outside the
    /// boundary (Ω_b ≈ 0.535) peaks at Ω ≈ 0.51, which the paper calls transitional (Fig. 12).
    pub boundary_window: f64,
    /// The largest order n tried for Ω ≈ 1/n.
    pub max_order: usize,
}

impl Default for PeakSettings {
    fn default() -> Self {
        PeakSettings {
            min_relative_prominence: 0.02,
            max_detuning: 0.1,
            boundary_window: 0.1,
            max_order: 24,
        }
    }
}

/// Local maxima with their prominence, on contiguous runs of usable points (`ok` and finite).
/// `omega` must be sorted (either way). Returns (index, prominence) pairs in input order.
/// The ends of a run are not peaks: a curve rising to the edge of the range has no peak there.
pub fn local_maxima(value: &[f64], ok: &[bool]) -> Vec<(usize, f64)> {
    let n = value.len();
    let usable = |i: usize| ok[i] && value[i].is_finite();
    let mut out = Vec::new();
    let mut i = 0;
    while i < n {
        if !usable(i) {
            i += 1;
            continue;
        }
        let start = i;
        while i < n && usable(i) {
            i += 1;
        }
        let run = &value[start..i];
        let mut k = 1;
        while k + 1 < run.len() {
            if run[k] > run[k - 1] {
                // Walk a plateau to its end; a plateau is one peak.
                let mut e = k;
                while e + 1 < run.len() && run[e + 1] == run[k] {
                    e += 1;
                }
                if e + 1 < run.len() && run[e + 1] < run[k] {
                    let peak = (k + e) / 2;
                    out.push((start + peak, prominence(run, k, e)));
                }
                k = e + 1;
            } else {
                k += 1;
            }
        }
    }
    out
}

/// Prominence of the plateau run[k..=e] within its run.
fn prominence(run: &[f64], k: usize, e: usize) -> f64 {
    let h = run[k];
    let mut left_min = h;
    for &v in run[..k].iter().rev() {
        if v > h {
            break;
        }
        left_min = left_min.min(v);
    }
    let mut right_min = h;
    for &v in &run[e + 1..] {
        if v > h {
            break;
        }
        right_min = right_min.min(v);
    }
    h - left_min.max(right_min)
}

/// Classifies a peak at Ω: transitional first (a peak at a boundary is transitional even when it
/// also sits near 1/n, as the paper's peak at Ω = 1/2 of Fig. 12), then resonant, then
/// unclassified. `grid_step` is the local spacing of the Ω grid.
pub fn classify(omega: f64, boundaries: &[f64], grid_step: f64, s: &PeakSettings) -> PeakKind {
    if let Some(b) = boundaries
        .iter()
        .copied()
        .filter(|&b| near_boundary(omega, b, grid_step, s))
        .min_by(|a, b| (a - omega).abs().total_cmp(&(b - omega).abs()))
    {
        return PeakKind::Transitional { boundary: b };
    }
    resonance(omega, s)
}

fn near_boundary(omega: f64, b: f64, grid_step: f64, s: &PeakSettings) -> bool {
    (omega - b).abs() <= (s.boundary_window * b).max(2.0 * grid_step.abs())
}

/// The resonant class of a peak at Ω: the order n with the smallest |nΩ − 1| within the limit.
pub fn resonance(omega: f64, s: &PeakSettings) -> PeakKind {
    let mut best: Option<(usize, f64)> = None;
    for n in 1..=s.max_order {
        let d = n as f64 * omega - 1.0;
        if d.abs() <= s.max_detuning && best.is_none_or(|(_, bd)| d.abs() < bd.abs()) {
            best = Some((n, d));
        }
    }
    match best {
        Some((1, d)) => PeakKind::Primary { detuning: d },
        Some((n, d)) => PeakKind::SuperHarmonic {
            order: n,
            detuning: d,
        },
        None => PeakKind::Unclassified,
    }
}

/// Boundaries seen in the data: between neighbouring converged points where one is pure stick
/// (stick_fraction ≥ 1 − 1e-12) and the other is not. Each is placed at the midpoint.
pub fn data_boundaries(omega: &[f64], stick_fraction: &[f64], ok: &[bool]) -> Vec<f64> {
    let stuck = |i: usize| stick_fraction[i] >= 1.0 - 1e-12;
    let mut out = Vec::new();
    for i in 1..omega.len() {
        if ok[i] && ok[i - 1] && stuck(i) != stuck(i - 1) {
            out.push(0.5 * (omega[i] + omega[i - 1]));
        }
    }
    out
}

/// Finds and classifies the peaks of `value` (d2_rms) over a sorted Ω grid.
/// `boundaries` are the stick-slip boundaries (eq. 37, from
/// [`crate::analytic::stick::stick_boundary`], and/or [`data_boundaries`]).
pub fn find_peaks(
    omega: &[f64],
    value: &[f64],
    converged: &[bool],
    boundaries: &[f64],
    settings: &PeakSettings,
) -> Vec<Peak> {
    assert_eq!(omega.len(), value.len(), "omega and value lengths");
    assert_eq!(omega.len(), converged.len(), "omega and converged lengths");
    let top = value
        .iter()
        .zip(converged)
        .filter(|(v, &ok)| ok && v.is_finite())
        .map(|(v, _)| v.abs())
        .fold(0.0f64, f64::max);
    let min_prom = settings.min_relative_prominence * top;
    local_maxima(value, converged)
        .into_iter()
        .filter(|&(_, p)| p >= min_prom && p > 0.0)
        .map(|(i, p)| {
            let step = if i + 1 < omega.len() {
                omega[i + 1] - omega[i]
            } else {
                omega[i] - omega[i - 1]
            };
            // Transitional: near a boundary and falling monotonically towards it.
            let flank = boundaries
                .iter()
                .copied()
                .filter(|&b| {
                    near_boundary(omega[i], b, step, settings)
                        && falls_to(omega, value, converged, i, b)
                })
                .min_by(|a, b| (a - omega[i]).abs().total_cmp(&(b - omega[i]).abs()));
            Peak {
                omega: omega[i],
                value: value[i],
                prominence: p,
                index: i,
                kind: match flank {
                    Some(b) => PeakKind::Transitional { boundary: b },
                    None => resonance(omega[i], settings),
                },
            }
        })
        .collect()
}

/// True where `value` does not rise between the peak at index `i` and Ω = b (every point on the
/// way converged).
fn falls_to(omega: &[f64], value: &[f64], ok: &[bool], i: usize, b: f64) -> bool {
    let ascending = omega.len() < 2 || omega[omega.len() - 1] >= omega[0];
    let towards_higher = (b > omega[i]) == ascending;
    let mut k = i;
    loop {
        let next = if towards_higher {
            k + 1
        } else {
            k.wrapping_sub(1)
        };
        if next >= omega.len() {
            return true;
        }
        if (omega[next] - b) * (omega[i] - b) <= 0.0 {
            return true; // crossed the boundary
        }
        // NaN counts as a rise (never monotone through it).
        use std::cmp::Ordering::{Equal, Less};
        let rises = !matches!(
            value[next].partial_cmp(&(value[k] * (1.0 + 1e-9))),
            Some(Less | Equal)
        );
        if !ok[next] || rises {
            return false;
        }
        k = next;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A sum of Lorentzians with known centres: the finder must return exactly those centres.
    #[test]
    fn finds_known_lorentzian_peaks_and_their_order() {
        let omega: Vec<f64> = (0..=880).map(|i| 0.12 + i as f64 * 0.001).collect();
        let centres = [(1.0 / 3.0, 1.0), (0.25, 0.6), (0.2, 0.3)];
        let width = 0.004;
        let value: Vec<f64> = omega
            .iter()
            .map(|&w| {
                centres
                    .iter()
                    .map(|&(c, a)| a / (1.0 + ((w - c) / width).powi(2)))
                    .sum::<f64>()
            })
            .collect();
        let ok = vec![true; omega.len()];
        let peaks = find_peaks(&omega, &value, &ok, &[], &PeakSettings::default());
        assert_eq!(peaks.len(), 3, "{peaks:?}");
        let mut found: Vec<(f64, PeakKind)> = peaks.iter().map(|p| (p.omega, p.kind)).collect();
        found.sort_by(|a, b| b.0.total_cmp(&a.0));
        for ((w, kind), (c, _)) in found.iter().zip(&centres) {
            // The grid step is 1e-3: the maximum sits within half a step of the true centre.
            assert!((w - c).abs() <= 0.0005 + 1e-12, "{w} vs {c}");
            let n = (1.0 / c).round() as usize;
            assert!(
                matches!(kind, PeakKind::SuperHarmonic { order, .. } if *order == n),
                "{kind:?}"
            );
        }
    }

    #[test]
    fn a_boundary_makes_a_peak_transitional_even_near_one_half() {
        let s = PeakSettings::default();
        assert!(matches!(
            classify(0.5, &[0.512], 0.002, &s),
            PeakKind::Transitional { boundary } if boundary == 0.512
        ));
        // Far from the boundary the same Ω is the 1/2 super-harmonic.
        assert!(matches!(
            classify(0.5, &[0.8], 0.002, &s),
            PeakKind::SuperHarmonic { order: 2, .. }
        ));
        assert!(matches!(
            classify(0.98, &[], 0.002, &s),
            PeakKind::Primary { .. }
        ));
        // 0.31 · 3 = 0.93 and 0.31 · 4 = 1.24: detuned by 7% and 24%: order 3.
        assert!(matches!(
            classify(0.31, &[], 0.002, &s),
            PeakKind::SuperHarmonic { order: 3, .. }
        ));
        // 0.7: 2·0.7 − 1 = 0.4, 0.7 − 1 = −0.3: nothing within 10%.
        assert_eq!(classify(0.7, &[], 0.002, &s), PeakKind::Unclassified);
    }

    #[test]
    fn transitional_needs_a_monotone_flank_to_the_boundary() {
        // A peak at 0.51 falling to a boundary at 0.535: transitional.
        let omega: Vec<f64> = (0..=50).map(|i| 0.40 + 0.004 * i as f64).collect();
        let value: Vec<f64> = omega
            .iter()
            .map(|&w| {
                if w < 0.51 {
                    1.0 - (0.51 - w)
                } else {
                    1.0 - 4.0 * (w - 0.51)
                }
            })
            .collect();
        let ok = vec![true; omega.len()];
        let p = find_peaks(&omega, &value, &ok, &[0.535], &PeakSettings::default());
        assert_eq!(p.len(), 1, "{p:?}");
        assert!(matches!(p[0].kind, PeakKind::Transitional { .. }), "{p:?}");
        // A dip between the peak and the boundary: the peak is resonant, not transitional.
        let mut v2 = value.clone();
        let j = omega.iter().position(|&w| w > 0.52).unwrap();
        v2[j] = 0.5;
        v2[j + 1] = 0.9;
        let p = find_peaks(&omega, &v2, &ok, &[0.535], &PeakSettings::default());
        let at = p.iter().find(|q| (q.omega - 0.508).abs() < 0.005).unwrap();
        assert!(
            matches!(at.kind, PeakKind::SuperHarmonic { order: 2, .. }),
            "{p:?}"
        );
    }

    #[test]
    fn unconverged_points_split_the_curve_and_never_make_a_peak() {
        let value = [0.0, 1.0, 2.0, 9.0, 2.0, 1.0, 0.0];
        let mut ok = [true; 7];
        assert_eq!(local_maxima(&value, &ok), vec![(3, 9.0)]);
        ok[3] = false;
        // Both halves are monotone towards the gap: no peak at all.
        assert!(local_maxima(&value, &ok).is_empty());
        // NaN behaves as a gap too.
        let v2 = [0.0, 1.0, f64::NAN, 1.0, 0.0];
        assert!(local_maxima(&v2, &[true; 5]).is_empty());
    }

    #[test]
    fn prominence_and_plateaus() {
        // Two peaks, the lower (3) separated from the higher (5) by a saddle at 1.
        let value = [0.0, 3.0, 1.0, 5.0, 5.0, 5.0, 0.0];
        let m = local_maxima(&value, &[true; 7]);
        assert_eq!(m, vec![(1, 2.0), (4, 5.0)]);
        // A small bump below the relative threshold is dropped.
        let omega: Vec<f64> = (0..7).map(|i| 0.2 + 0.1 * i as f64).collect();
        let value = [0.0, 0.05, 0.0, 5.0, 2.0, 1.0, 0.0];
        let p = find_peaks(&omega, &value, &[true; 7], &[], &PeakSettings::default());
        assert_eq!(p.len(), 1);
        assert_eq!(p[0].index, 3);
    }

    #[test]
    fn boundaries_from_stick_fraction() {
        let omega = [0.4, 0.5, 0.6, 0.7];
        let sf = [0.4, 0.9, 1.0, 1.0];
        let b = data_boundaries(&omega, &sf, &[true; 4]);
        assert_eq!(b, vec![0.55]);
        // A boundary across an unconverged point is not claimed.
        assert!(data_boundaries(&omega, &sf, &[true, true, false, true]).is_empty());
    }

    #[test]
    fn peaks_serialise_with_their_kind() {
        let p = Peak {
            omega: 0.32,
            value: 1.2,
            prominence: 0.4,
            index: 10,
            kind: PeakKind::SuperHarmonic {
                order: 3,
                detuning: -0.04,
            },
        };
        let j = serde_json::to_string(&p).unwrap();
        assert!(
            j.contains("\"kind\":\"super-harmonic\"") && j.contains("\"order\":3"),
            "{j}"
        );
        let back: Peak = serde_json::from_str(&j).unwrap();
        assert_eq!(back, p);
    }
}

/// The peaks of one branch (or arclength curve) of a sweep.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BranchPeaks {
    /// The `direction` of its rows ("up"/"down"), "curve k" on an arclength sweep, or "".
    pub branch: String,
    /// Peak `index` is the row of the csv (0 = the first data row).
    pub peaks: Vec<Peak>,
}

/// The peaks of a sweep's d2_rms and their classification, as sweep.json lists them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PeakReport {
    /// The curve searched (d2_rms).
    pub quantity: String,
    /// The stick-slip boundaries Ω_b a transitional peak is tested against (eq. 37).
    pub boundaries: Vec<f64>,
    /// The prominence and detuning thresholds the peaks were found and classified with.
    pub settings: PeakSettings,
    /// The peaks of each branch (or arclength curve).
    pub branches: Vec<BranchPeaks>,
}

/// [`find_peaks`] on each branch: `branches` are (name, row indices in curve order); the peaks'
/// `index` is mapped back to the row. The rows of a branch must be monotone in Ω or in
/// arclength order (a curve through a fold: its peaks are maxima along the curve).
pub fn branch_peaks(
    branches: &[(String, Vec<usize>)],
    omega: &[f64],
    value: &[f64],
    converged: &[bool],
    boundaries: &[f64],
    settings: &PeakSettings,
) -> Vec<BranchPeaks> {
    branches
        .iter()
        .map(|(name, idx)| {
            let w: Vec<f64> = idx.iter().map(|&i| omega[i]).collect();
            let v: Vec<f64> = idx.iter().map(|&i| value[i]).collect();
            let ok: Vec<bool> = idx.iter().map(|&i| converged[i]).collect();
            let peaks = find_peaks(&w, &v, &ok, boundaries, settings)
                .into_iter()
                .map(|mut p| {
                    p.index = idx[p.index];
                    p
                })
                .collect();
            BranchPeaks {
                branch: name.clone(),
                peaks,
            }
        })
        .collect()
}
