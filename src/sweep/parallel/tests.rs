//! The parallel segments against the sequential sweep, and their planning.
use super::*;
use crate::error::StopReason;

/// A point at Ω = `omega` whose coefficients are all `a`.
fn point(omega: f64, a: f64, converged: bool) -> SweepPoint {
    SweepPoint {
        omega,
        branch: Branch::Down,
        solution: Solution {
            coeffs: vec![a; 3],
            iterations: 3,
            residual: 0.0,
            step: 0.0,
            reason: if converged {
                StopReason::Converged
            } else {
                StopReason::MaxIterations
            },
            device_residual: None,
        },
        restarted: false,
    }
}

/// A segment of `points` as `continuation` gives it back: the first [`CHECK_POINTS`] held, the
/// rest in a scratch file of `dir` (held where `None`).
fn split(points: Vec<SweepPoint>, dir: Option<&Path>) -> (Vec<SweepPoint>, PointFile) {
    let mut first = points;
    let mut rest = PointFile::new(dir).unwrap();
    for p in first.split_off(CHECK_POINTS.min(first.len())) {
        rest.push(p).unwrap();
    }
    (first, rest)
}

/// The segment over Ω = `from..to` with a = Ω + `shift`, its outputs the Ωs, and its check
/// points from Ω = `to` on with a = Ω + `check.0` (converged, but the last one only where
/// `check.1`); past its first points it is in a scratch file of `dir`.
fn finished(
    from: usize,
    to: usize,
    shift: f64,
    check: Option<(f64, bool)>,
    dir: Option<&Path>,
) -> Finished<f64> {
    let points: Vec<SweepPoint> = (from..to)
        .map(|i| point(i as f64, i as f64 + shift, true))
        .collect();
    let mut tracker = Tracker::default();
    for p in &points {
        tracker.record(p.omega, &p.solution, false);
    }
    let outputs = points.iter().map(|p| p.omega).collect();
    let (first, rest) = split(points, dir);
    Finished {
        outputs,
        first,
        rest,
        check: check.map_or(vec![], |(shift, ok)| {
            (to..to + CHECK_POINTS)
                .map(|i| {
                    let w = i as f64;
                    point(w, w + shift, ok || i + 1 < to + CHECK_POINTS)
                })
                .collect()
        }),
        tracker,
        subdivided: 1,
    }
}

/// The empty start of a branch's assembly, its subdivisions `subdivided`.
fn begin(subdivided: usize) -> Assembled<f64> {
    Assembled {
        handed: 0,
        outputs: Vec::new(),
        check: Vec::new(),
        tracker: Tracker::default(),
        subdivided,
    }
}

/// Segments are kept where their first points are the solutions the one before reached,
/// and redone from the state after the point before them where one of those differs, a
/// check point did not converge, or there is no start; a redone segment's own check then
/// decides the next one. Segments of four points, the sequential solution a = Ω; their
/// points past the first three in scratch files, which are gone afterwards, held as well.
#[test]
fn assemble_keeps_agreeing_segments_and_redoes_the_others() {
    let t = tempfile::tempdir().unwrap();
    for dir in [None, Some(t.path())] {
        assemble_keeps_agreeing_segments_in(dir);
    }
    assert_eq!(std::fs::read_dir(t.path()).unwrap().count(), 0);
}

fn assemble_keeps_agreeing_segments_in(dir: Option<&Path>) {
    let seg = |j: usize, shift: f64, check: Option<(f64, bool)>| {
        Some(Ok(finished(4 * j, 4 * j + 4, shift, check, dir)))
    };
    let piece = |j: usize, slot| Piece {
        start: 4 * j,
        end: 4 * j + 4,
        slot,
    };
    let slots = vec![
        piece(0, seg(0, 0.0, Some((0.0, true)))),
        // Starts on the solutions segment 0 reached: kept.
        piece(1, seg(1, 0.0, Some((0.0, true)))),
        // Starts on another solution: redone.
        piece(2, seg(2, 10.0, Some((0.0, true)))),
        // The scout found no start: redone.
        piece(3, None),
        // The same solutions as the redone segment 3 reaches, but its last check point
        // did not converge: redone.
        piece(4, seg(4, 0.0, Some((0.0, true)))),
        // Its first point agrees, its second not (the predictor's history differs): redone.
        piece(
            5,
            Some(Ok({
                let (first, rest) = split(
                    (20..24)
                        .map(|i| point(i as f64, i as f64 + if i == 21 { 1e-3 } else { 0.0 }, true))
                        .collect(),
                    dir,
                );
                Finished {
                    first,
                    rest,
                    ..finished(20, 24, 0.0, None, dir)
                }
            })),
        ),
    ];
    let mut redone = 0;
    let mut calls = vec![];
    let mut points: Vec<SweepPoint> = Vec::new();
    let done = assemble(slots, begin(5), &mut redone, &mut points, |b, e, state| {
        assert_eq!(e, b + 4);
        let j = b / 4;
        let (w, a) = state.last().expect("a converged point before");
        calls.push((j, w, a[0]));
        // The redo of segment 3 reaches segment 4 without converging its last check.
        let check = (j < 5).then_some((0.0, j != 3));
        Ok(finished(4 * j, 4 * j + 4, 0.0, check, dir))
    })
    .unwrap();
    // Each redo goes on from the state after the point before it.
    assert_eq!(
        calls,
        vec![
            (2, 7.0, 7.0),
            (3, 11.0, 11.0),
            (4, 15.0, 15.0),
            (5, 19.0, 19.0)
        ]
    );
    assert_eq!(redone, 4);
    let a: Vec<f64> = points.iter().map(|p| p.solution.coeffs[0]).collect();
    assert_eq!(a, (0..24).map(|i| i as f64).collect::<Vec<_>>());
    assert_eq!(done.handed, 24);
    // In Ω order, every point once.
    let w: Vec<f64> = points.iter().map(|p| p.omega).collect();
    assert_eq!(w, a);
    assert_eq!(done.outputs, a);
    assert_eq!(done.subdivided, 5 + 6);
    assert!(done.check.is_empty());
}

/// An error in a segment is the sweep's error, and the scratch files of the other segments
/// are gone after it.
#[test]
fn assemble_passes_a_segment_error_on() {
    let t = tempfile::tempdir().unwrap();
    let dir = Some(t.path());
    let slots = vec![
        Piece {
            start: 0,
            end: 8,
            slot: Some(Ok(finished(0, 8, 0.0, Some((0.0, true)), dir))),
        },
        Piece {
            start: 8,
            end: 12,
            slot: Some(Err(Error::Backend("segment failed".into()))),
        },
        Piece {
            start: 12,
            end: 20,
            slot: Some(Ok(finished(12, 20, 0.0, None, dir))),
        },
    ];
    assert_eq!(std::fs::read_dir(t.path()).unwrap().count(), 2);
    let mut points: Vec<SweepPoint> = Vec::new();
    let r = assemble(slots, begin(0), &mut 0, &mut points, |_, _, _| {
        unreachable!("no redo")
    });
    assert!(matches!(r, Err(Error::Backend(m)) if m == "segment failed"));
    assert_eq!(std::fs::read_dir(t.path()).unwrap().count(), 0);
}

/// A tail is cut where the later of the two pieces finishes first: with uniform
/// stick-slip work the thief, which first walks to the cut, takes a little less than
/// half; from a victim twice as slow it takes more; both pieces keep MIN_STEAL_POINTS;
/// too short a remainder is not worth a steal.
#[test]
fn tail_split_balances_the_two_pieces() {
    let costs = Costs::new(vec![false; 200], 0.0);
    let (t, gain) = tail_split(&costs, 0, 99, 100, 200, 1.0).expect("worth a steal");
    let victim = costs.segment(100, t);
    let thief = STEAL_OVERHEAD + costs.coarse(99, t) + costs.segment(t, 200);
    // Balanced to within one point's work (the cut moves by whole points).
    assert!(
        (victim - thief).abs() <= fine_weight(false),
        "{victim} vs {thief}"
    );
    assert!(t > 150 && t < 160, "{t}");
    assert!((gain - (costs.segment(100, 200) - victim.max(thief))).abs() < 1e-12);
    // A victim twice as slow keeps fewer points.
    let (slow, _) = tail_split(&costs, 0, 99, 100, 200, 2.0).unwrap();
    assert!(slow < t && slow > 100 + MIN_STEAL_POINTS, "{slow}");
    // Near the end: both pieces keep MIN_STEAL_POINTS, or there is no steal.
    for next in 180..200 {
        if let Some((t, _)) = tail_split(&costs, 0, next - 1, next, 200, 1.0) {
            assert!(t > next && 200 - t >= MIN_STEAL_POINTS, "{next}: {t}");
        }
    }
    assert_eq!(tail_split(&costs, 0, 194, 195, 200, 1.0), None);
    // A segment that has just started keeps its first MIN_STEAL_POINTS.
    let (t, _) = tail_split(&costs, 100, 100, 101, 110, 1.0).unwrap_or((110, 0.0));
    assert!(t >= 100 + MIN_STEAL_POINTS);
}

/// Uniform work: segment j starts later by the scout, so it gets fewer points; the
/// bounds cover the grid, increase, and respect the minimum length.
#[test]
fn balanced_bounds_cover_the_grid_and_balance_the_predicted_work() {
    for (stuck, segments) in [
        (vec![false; 441], 2),
        (vec![true; 441], 2),
        ((0..441).map(|i| i < 220).collect::<Vec<_>>(), 2),
        ((0..441).map(|i| i < 220).collect::<Vec<_>>(), 5),
        (vec![false; 20], 4),
    ] {
        let b = balanced_bounds(&Costs::new(stuck.clone(), 0.0), segments);
        assert_eq!(b[0], 0);
        assert_eq!(*b.last().unwrap(), stuck.len());
        assert!(b.len() - 1 <= segments);
        assert!(b.windows(2).all(|w| w[1] - w[0] >= MIN_SEGMENT_POINTS));
        // Predicted finishing times within the heaviest point's weight: a cut moves by
        // whole points.
        let fine: Vec<f64> = stuck.iter().map(|&s| fine_weight(s)).collect();
        let coarse: Vec<f64> = stuck.iter().map(|&s| coarse_weight(s)).collect();
        // Each segment but the last also solves the next one's first CHECK_POINTS points.
        let n = stuck.len();
        let finish: Vec<f64> = b
            .windows(2)
            .map(|w| {
                let end = if w[1] == n { n } else { w[1] + CHECK_POINTS };
                coarse[..w[0]].iter().sum::<f64>() + fine[w[0]..end].iter().sum::<f64>()
            })
            .collect();
        let (lo, hi) = finish
            .iter()
            .fold((f64::INFINITY, 0.0f64), |(l, h), &t| (l.min(t), h.max(t)));
        if b.len() > 2 && stuck.len() > 100 {
            let heaviest = fine_weight(false);
            assert!(
                hi - lo <= heaviest + 1e-9,
                "{b:?}: finishing times {finish:?}"
            );
        }
    }
    // Pure stick then stick-slip (the paper's sweep): the first segment reaches past the
    // pure-stick half, since its points are cheap.
    let stuck: Vec<bool> = (0..441).map(|i| i < 220).collect();
    assert!(balanced_bounds(&Costs::new(stuck, 0.0), 2)[1] > 220);
}
