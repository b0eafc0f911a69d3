//! The plan of a branch: the predicted work of its points, the cuts that balance it, and
//! where an idle worker should cut a running segment's tail.

use super::*;

/// Predicted Newton work of a fine point: pure-stick points (eq. 37) converge in fewer
/// evaluations and factorisations than stick-slip ones. Measured on the paper sweep from the
/// segment timelines of `bench` (b), 2026-12-14: 11.9 µs per stick-slip point against 5.3 µs
/// per pure-stick one.
pub(super) fn fine_weight(stuck: bool) -> f64 {
    if stuck {
        1.0
    } else {
        2.2
    }
}

/// Predicted work of the scout per fine point it spans, in the same unit: big reduced steps
/// in pure stick, short ones where the stick-slip pattern changes (measured on the paper
/// sweep: ~100 µs, 19 pure-stick points' worth, to reach 40 points into stick-slip).
pub(super) fn coarse_weight(stuck: bool) -> f64 {
    if stuck {
        0.02
    } else {
        0.4
    }
}

/// The predicted work over a branch's grid, as prefix sums in the unit of [`fine_weight`]:
/// what the cuts are placed by, and what an idle worker weighs a steal by.
pub(super) struct Costs {
    /// The grid's pure-stick points (eq. 37), where the scout takes long steps.
    pub(super) stuck: Vec<bool>,
    /// `fine[i]`: the fine continuation over points `0..i`, the per-point work included.
    pub(super) fine: Vec<f64>,
    /// `coarse[i]`: the scout's walk over points `0..i`.
    pub(super) coarse: Vec<f64>,
}

impl Costs {
    /// The costs of a grid whose pure-stick points are `stuck`, with `per_point` added to
    /// every fine point.
    pub(super) fn new(stuck: Vec<bool>, per_point: f64) -> Costs {
        let n = stuck.len();
        let mut fine = vec![0.0; n + 1];
        let mut coarse = vec![0.0; n + 1];
        for (i, &s) in stuck.iter().enumerate() {
            fine[i + 1] = fine[i] + fine_weight(s) + per_point;
            coarse[i + 1] = coarse[i] + coarse_weight(s);
        }
        Costs {
            stuck,
            fine,
            coarse,
        }
    }

    /// Points in the grid.
    pub(super) fn len(&self) -> usize {
        self.fine.len() - 1
    }

    /// The fine continuation over `b..e`.
    pub(super) fn fine(&self, b: usize, e: usize) -> f64 {
        self.fine[e] - self.fine[b]
    }

    /// The scout's walk over `b..e`.
    pub(super) fn coarse(&self, b: usize, e: usize) -> f64 {
        self.coarse[e] - self.coarse[b]
    }

    /// A segment over `b..e` with its check points past `e` (none at the grid's end).
    pub(super) fn segment(&self, b: usize, e: usize) -> f64 {
        self.fine(b, (e + CHECK_POINTS).min(self.len()))
    }
}

/// Cuts `0..n` into at most `segments` pieces so that the predicted finishing times are equal:
/// segment 0 starts at once; segment j starts when the scout has reached its first point, so
/// it finishes at coarse(0..b_j) + fine(b_j..b_{j+1}) + fine(b_{j+1}..b_{j+1} + CHECK_POINTS)
/// (the check points, but for the last segment).
/// Returns the bounds b_0 = 0 < … < b_k = n.
pub(super) fn balanced_bounds(costs: &Costs, segments: usize) -> Vec<usize> {
    let n = costs.len();
    let finish = |b: usize, e: usize| costs.coarse(0, b) + costs.segment(b, e);
    // The bounds a finishing time `tau` allows: each segment as long as it may be, the last
    // one taking the rest.
    let cut = |tau: f64| -> Vec<usize> {
        let mut bounds = vec![0];
        let mut b = 0;
        while b < n {
            let e = if bounds.len() == segments {
                n
            } else {
                // finish(b, e) grows with e: the last e past the minimum that fits, by
                // bisection.
                let (mut lo, mut hi) = ((b + MIN_SEGMENT_POINTS).min(n), n);
                while lo < hi {
                    let mid = (lo + hi).div_ceil(2);
                    if finish(b, mid) <= tau {
                        lo = mid;
                    } else {
                        hi = mid - 1;
                    }
                }
                lo
            };
            bounds.push(e);
            b = e;
        }
        bounds
    };
    let fits = |tau: f64| {
        let bounds = cut(tau);
        let (b, e) = (bounds[bounds.len() - 2], bounds[bounds.len() - 1]);
        finish(b, e) <= tau
    };
    let (mut lo, mut hi) = (0.0, costs.fine(0, n) + costs.coarse(0, n));
    // To a thousandth of the lightest point's work: the cuts move by whole points.
    while hi - lo > 1e-3 * fine_weight(true) {
        let mid = 0.5 * (lo + hi);
        if fits(mid) {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    let mut bounds = cut(hi);
    // A last piece shorter than a segment's minimum joins the one before.
    if bounds.len() > 2 && bounds[bounds.len() - 1] - bounds[bounds.len() - 2] < MIN_SEGMENT_POINTS
    {
        let last = bounds.pop().expect("more than two bounds");
        *bounds.last_mut().expect("at least two bounds") = last;
    }
    bounds
}

/// The fewest points a steal leaves to either piece: one more than the check points that
/// decide whether the piece after is kept (a shorter piece could not be checked whole).
/// Shorter than [`MIN_SEGMENT_POINTS`]: a tail is taken at the end, where a few points'
/// imbalance is all that is left, and the gain test weighs the restart's cost.
pub(super) const MIN_STEAL_POINTS: usize = CHECK_POINTS + 1;

/// A steal's fixed cost beyond the thief's walk, in the unit of [`fine_weight`]: the reduced
/// problem's start and the full-size solve from its padded solution, which takes a couple of
/// iterations more than a continuation step.
pub(super) const STEAL_OVERHEAD: f64 = 2.5;

/// The least predicted gain for which an idle worker takes a tail: a few points' worth, so
/// that a steal is not made on the prediction's noise (each one costs the victim its check
/// points and the thief its walk).
pub(super) const STEAL_MIN_GAIN: f64 = 5.0;

/// Where an idle worker cuts a running segment that began at `start`, solves grid index
/// `next` now, last converged at `latest` (where the thief's scout walks from) and ends at
/// `end`. The thief takes `t..end`, the segment stops at `t` and solves its check points
/// there; `t` is chosen so that the later of the two finishes first, the segment's worker
/// taking `slowness` times as long per unit of work as the thief. Returns `t` and the
/// predicted gain over the segment going on alone, in the thief's units, where that gain is
/// at least [`STEAL_MIN_GAIN`]. Both pieces keep [`MIN_STEAL_POINTS`].
pub(super) fn tail_split(
    costs: &Costs,
    start: usize,
    latest: usize,
    next: usize,
    end: usize,
    slowness: f64,
) -> Option<(usize, f64)> {
    let alone = slowness * costs.segment(next, end);
    let first = (next + 1).max(latest + 1).max(start + MIN_STEAL_POINTS);
    let last = end.checked_sub(MIN_STEAL_POINTS)?;
    (first..=last)
        .map(|t| {
            let victim = slowness * costs.segment(next, t);
            let thief = STEAL_OVERHEAD + costs.coarse(latest, t) + costs.segment(t, end);
            (t, alone - victim.max(thief))
        })
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .filter(|&(_, gain)| gain >= STEAL_MIN_GAIN)
}
