//! What the workers of a branch share: the queue of segments, the running ones (for thieves),
//! the finished pieces and the counters, under one lock; and the signals beside it.

use super::*;

/// The grid points `start..end` of a branch and what became of them.
pub(super) struct Piece<T> {
    pub(super) start: usize,
    pub(super) end: usize,
    pub(super) slot: Slot<T>,
}

/// A segment being run, as the idle workers see it.
pub(super) struct Live {
    pub(super) start: usize,
    /// The grid index it solves now (one past its last point).
    pub(super) next: usize,
    /// Where it stops: lowered where an idle worker takes its tail.
    pub(super) end: usize,
    /// Its last converged point, (grid index, solution): where a thief's scout walks from.
    pub(super) latest: Option<(usize, Solution)>,
    /// When it started, for its worker's pace.
    pub(super) since: Instant,
    pub(super) running: bool,
}

/// What the workers of a branch share, under its lock.
pub(super) struct SharedWork<T> {
    /// Segments whose first point the scout has solved, not yet taken by a worker.
    pub(super) queue: VecDeque<Segment>,
    pub(super) live: Vec<Live>,
    pub(super) pieces: Vec<Piece<T>>,
    /// The spawned workers' Newton counters, full size and reduced, and subdivisions.
    pub(super) stats: NewtonStats,
    pub(super) scout_stats: NewtonStats,
    pub(super) subdivided: usize,
    pub(super) stolen: usize,
}

/// What idle workers poll without taking the lock, which the running segments take at
/// every point (a contended lock would park them).
#[derive(Default)]
pub(super) struct Signals {
    /// The scout may still queue segments.
    pub(super) open: AtomicBool,
    /// Segments in the queue.
    pub(super) queued: AtomicUsize,
    /// Spawned workers inside their loop.
    pub(super) busy: AtomicUsize,
}

/// Closes the scout's queue when dropped, on every path out of the scout (errors included),
/// so that no worker waits for segments that will not come.
pub(super) struct CloseOnDrop<'a>(pub(super) &'a AtomicBool);

impl Drop for CloseOnDrop<'_> {
    fn drop(&mut self) {
        self.0.store(false, Ordering::Release);
    }
}

/// A worker's next job.
pub(super) enum Task {
    Run(Segment),
    /// The tail `start..end` of the running segment `victim` (its index in `live`), to be
    /// reached by a scout from the segment's last converged point, `solution` at grid index
    /// `from`.
    Steal {
        victim: usize,
        from: usize,
        solution: Solution,
        start: usize,
        end: usize,
    },
}

/// Where the pace of a worker is not known, or too short a run to tell: both alike.
pub(super) const PACE_MIN_POINTS: usize = 16;

/// How much slower one worker may be judged than another: the pace is measured on a few
/// hundred microseconds of a noisy machine.
pub(super) const PACE_RATIO_LIMIT: f64 = 2.0;

impl<T> SharedWork<T> {
    pub(super) fn new() -> SharedWork<T> {
        SharedWork {
            queue: VecDeque::new(),
            live: Vec::new(),
            pieces: Vec::new(),
            stats: NewtonStats::default(),
            scout_stats: NewtonStats::default(),
            subdivided: 0,
            stolen: 0,
        }
    }

    /// A queued segment, else the tail of the running segment whose cut gains the most, else
    /// nothing. `pace` is the asking worker's, seconds per unit of predicted work.
    pub(super) fn next_task(
        &mut self,
        costs: Option<&Costs>,
        pace: Option<f64>,
        now: Instant,
    ) -> Option<Task> {
        if let Some(seg) = self.queue.pop_front() {
            return Some(Task::Run(seg));
        }
        let costs = costs?;
        let (victim, t) = self
            .live
            .iter()
            .enumerate()
            .filter(|(_, l)| l.running)
            .filter_map(|(i, l)| {
                let (latest, _) = l.latest.as_ref()?;
                // The victim's time per unit against the thief's, where both are known.
                let victim_pace = (l.next - l.start >= PACE_MIN_POINTS).then(|| {
                    now.duration_since(l.since).as_secs_f64() / costs.fine(l.start, l.next)
                });
                let slowness = match (victim_pace, pace) {
                    (Some(v), Some(p)) if p > 0.0 => {
                        (v / p).clamp(1.0 / PACE_RATIO_LIMIT, PACE_RATIO_LIMIT)
                    }
                    _ => 1.0,
                };
                let (t, gain) = tail_split(costs, l.start, *latest, l.next, l.end, slowness)?;
                Some((i, t, gain))
            })
            .max_by(|a, b| a.2.total_cmp(&b.2))
            .map(|(i, t, _)| (i, t))?;
        let live = &mut self.live[victim];
        let (from, solution) = live.latest.clone().expect("a victim has a converged point");
        let end = std::mem::replace(&mut live.end, t);
        self.stolen += 1;
        Some(Task::Steal {
            victim,
            from,
            solution,
            start: t,
            end,
        })
    }
}

/// Yields where spinning waits have run less than [`SPIN_LIMIT`] rounds, then sleeps a little
/// per round: a wait of tens of µs (the usual one) is not paid a wake-up, and a pool with more
/// threads than cores does not spin away the time of the thread it waits for.
pub(super) fn backoff(spins: &mut u32) {
    if *spins < SPIN_LIMIT {
        *spins += 1;
        std::hint::spin_loop();
        std::thread::yield_now();
    } else {
        std::thread::sleep(std::time::Duration::from_micros(20));
    }
}

/// Rounds of yielding before a waiting thread sleeps: ~0.5 ms on the 2-core guest (a yield
/// takes 0.17 µs there), several times the usual wait.
pub(super) const SPIN_LIMIT: u32 = 3000;

pub(super) fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().expect("no panic while holding the lock")
}

/// Keeps `latest` the segment's last converged point, reusing its buffer.
pub(super) fn publish(latest: &mut Option<(usize, Solution)>, index: usize, solution: &Solution) {
    match latest {
        Some((i, s)) => {
            // Every field, so that a new one is not forgotten here.
            let Solution {
                coeffs,
                iterations,
                residual,
                step,
                reason,
                device_residual,
            } = solution;
            *i = index;
            s.coeffs.clone_from(coeffs);
            s.iterations = *iterations;
            s.residual = *residual;
            s.step = *step;
            s.reason = *reason;
            s.device_residual = *device_residual;
        }
        None => *latest = Some((index, solution.clone())),
    }
}
