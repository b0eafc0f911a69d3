//! Parameter atlases: Ω × up to four parameters, every cell a converged MHBM solution (or
//! marked not).
//!
//! A lane is one combination of the varied parameters' values (the axes, in the order given,
//! the first varying slowest: lane `l` is the row-major index of its values). Each lane runs the sequential sweep's
//! continuation in Ω (the same legs, predictor and retries as [`crate::sweep::sweep`], through
//! [`Tracker`]); all active lanes of a lane group advance together, one Newton batch per Ω step.
//! A lane whose step fails repairs it alone (previous solution, a subdivided step, a restart).
//!
//! The lanes are solved group by group and every solved group goes to an [`AtlasSink`], so
//! memory stays bounded whatever the atlas size. The atlas writes nothing itself: the files of
//! `stickslip atlas` (streamed, resumable) are [`crate::results::atlas_files`].

use crate::error::{InvalidInput, Result};
use crate::eval::{BackendInfo, Point};
use crate::newton::{NewtonStats, Solution};
use crate::params::{HbmSettings, OmegaRange, Params, System};
use crate::solver::{SinglePoints, Solver};
use crate::sweep::grid::{plan, robust_start, Direction, Leg, Tracker};
use serde::{Deserialize, Serialize};
use std::ops::ControlFlow;
use std::path::PathBuf;
use std::time::Instant;

/// The parameters an atlas can vary: the numeric flags of `sweep`, without dashes.
pub const VARY_NAMES: [&str; 8] = ["tm", "tp", "i1", "zeta", "zeta1", "mu-k", "alpha", "sigma"];

/// At most this many lanes (values of one axis, and combinations of all): 10⁸ lanes of a
/// 441-point Ω grid are 4.4·10¹⁰ cells, beyond any disk an atlas is written to.
pub const MAX_LANES: usize = 100_000_000;

/// At most this many varied parameters besides Ω.
pub const MAX_AXES: usize = 4;

/// Default cells per lane group: a kill loses at most one group, so a group is kept to about
/// 1.5 s of work on two CPU cores (about 10,000 cells/s), which gives the 441 × 81 atlas three
/// groups, and its memory small (about 0.5 kB per cell, so ~8 MB).
pub const DEFAULT_GROUP_CELLS: usize = 16_384;

/// One varied parameter (an axis of the atlas besides Ω) and its values START:STOP:STEP (STOP
/// included when on the grid).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Vary {
    /// The flag name (`tm`, `tp`, `i1`, `zeta`, `zeta1`, `mu-k`, `alpha`, `sigma`).
    pub name: String,
    /// The first (lowest) value.
    pub start: f64,
    /// The last value, ≥ `start`.
    pub stop: f64,
    /// The spacing of the values, > 0.
    pub step: f64,
}

impl Vary {
    /// Parses `NAME=START:STOP:STEP` and checks every value against `base` (the problem the
    /// atlas varies): a name that does not act on `base`'s system is refused too. Errs with
    /// the field `vary` and what is allowed.
    pub fn parse(spec: &str, base: &Params) -> Result<Vary, InvalidInput> {
        let allowed_names = format!(
            "NAME=START:STOP:STEP with NAME one of {}",
            VARY_NAMES.join(", ")
        );
        let (name, range) = spec
            .split_once('=')
            .ok_or_else(|| InvalidInput::new("vary", spec, allowed_names.clone()))?;
        let name = name.trim();
        if base.system == System::Driveline {
            // Every scalar key of every element: NAME.KEY, checked by the network itself.
            base.network.as_ref().map(|n| n.value(name)).transpose()?;
        } else if !VARY_NAMES.contains(&name) {
            return Err(InvalidInput::new("vary", name, allowed_names));
        }
        let bad = || {
            InvalidInput::new(
                "vary",
                spec,
                "NAME=START:STOP:STEP with START <= STOP and STEP > 0 (finite numbers)",
            )
        };
        let parts: Vec<&str> = range.split(':').collect();
        if parts.len() != 3 {
            return Err(bad());
        }
        let mut v = [0.0; 3];
        for (x, p) in v.iter_mut().zip(&parts) {
            *x = p.trim().parse::<f64>().map_err(|_| bad())?;
        }
        let vary = Vary {
            name: name.to_string(),
            start: v[0],
            stop: v[1],
            step: v[2],
        };
        vary.validate(base)?;
        Ok(vary)
    }

    /// Checks the range, the name's relevance to `base` and every value.
    pub fn validate(&self, base: &Params) -> Result<(), InvalidInput> {
        let text = format!("{}={}:{}:{}", self.name, self.start, self.stop, self.step);
        if base.system == System::Driveline {
            if let Some(net) = &base.network {
                net.value(&self.name)?;
            }
        } else if !VARY_NAMES.contains(&self.name.as_str()) {
            return Err(InvalidInput::new(
                "vary",
                &self.name,
                format!("one of {}", VARY_NAMES.join(", ")),
            ));
        }
        if !(self.start.is_finite() && self.stop.is_finite() && self.step.is_finite()) {
            return Err(InvalidInput::new(
                "vary",
                text,
                "finite numbers START:STOP:STEP",
            ));
        }
        if self.stop < self.start {
            return Err(InvalidInput::new("vary", text, "START <= STOP"));
        }
        if self.step <= 0.0 {
            return Err(InvalidInput::new("vary", text, "STEP > 0"));
        }
        if (self.stop - self.start) / self.step >= MAX_LANES as f64 {
            return Err(InvalidInput::new(
                "vary",
                text,
                format!("at most {MAX_LANES} values"),
            ));
        }
        if let Some(why) = irrelevant(&self.name, base) {
            return Err(InvalidInput::new("vary", text, why));
        }
        for v in self.values() {
            let mut p = base.clone();
            p.set_by_name(&self.name, v)
                .map_err(|e| InvalidInput::new("vary", format!("{text} (value {v})"), e.allowed))?;
        }
        Ok(())
    }

    /// The lane values, ascending, rounded to 13 significant digits like the Ω grid.
    pub fn values(&self) -> Vec<f64> {
        let n = ((self.stop - self.start) / self.step + 1e-9).floor() as usize;
        (0..=n)
            .map(|i| crate::params::round_to_step(self.start + i as f64 * self.step, self.step))
            .collect()
    }
}

/// Why varying `name` would not change `base`'s problem (None where it does).
fn irrelevant(name: &str, base: &Params) -> Option<String> {
    let sys = base.system;
    let need = |ok: bool, what: &str| (!ok).then(|| what.to_string());
    if sys == System::Driveline {
        return None;
    }
    match name {
        "tm" | "tp" => need(
            sys != System::Duffing,
            "tm and tp act on the driveline and Den Hartog systems, not on duffing",
        ),
        "i1" => need(
            matches!(sys, System::Torsional | System::Simplified | System::Linear),
            "i1 acts on the torsional, simplified and linear systems only",
        ),
        "zeta1" => need(
            sys == System::Linear,
            "zeta1 acts on the linear system only",
        ),
        "sigma" => need(
            sys.has_friction() && !base.friction.is_exact(),
            "sigma acts on the smoothed friction laws (tanh, decaying) only",
        ),
        "mu-k" | "alpha" => need(
            sys.has_friction() && base.friction.is_decaying(),
            "mu-k and alpha act with --friction decaying or coulomb-decaying only",
        ),
        _ => None,
    }
}

/// Which lanes of an atlas one run computes: shard `index` of `count` (1-based, as
/// `cargo nextest --partition`) holds the lanes `l` with `l % count == index - 1`, dealt like
/// cards. Neighbouring lanes cost alike (they differ by one step of the last axis), so dealing
/// them round-robin gives every shard the same mix of easy and hard lanes, and every shard has
/// ⌈lanes/count⌉ or ⌊lanes/count⌋ lanes of equal length. A lane is never cut: every shard runs
/// whole continuations in Ω.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// K, from 1.
    pub index: usize,
    /// N, the number of shards.
    pub count: usize,
}

impl Shard {
    /// Parses `K/N` (1 ≤ K ≤ N); errs with the field `shard`.
    pub fn parse(spec: &str) -> Result<Shard, InvalidInput> {
        let allowed = "K/N with integers 1 <= K <= N (shard K of N, from 1)";
        let (k, n) = spec
            .split_once('/')
            .ok_or_else(|| InvalidInput::new("shard", spec, allowed))?;
        let parse = |t: &str| t.trim().parse::<usize>().ok();
        match (parse(k), parse(n)) {
            (Some(index), Some(count)) if count >= 1 && (1..=count).contains(&index) => {
                Ok(Shard { index, count })
            }
            _ => Err(InvalidInput::new("shard", spec, allowed)),
        }
    }

    /// The lanes this shard holds of an atlas of `total` lanes.
    pub fn lanes(&self, total: usize) -> usize {
        let first = self.index - 1;
        if total <= first {
            0
        } else {
            (total - first).div_ceil(self.count)
        }
    }

    /// The atlas lane of this shard's `j`-th lane.
    pub fn lane(&self, j: usize) -> usize {
        self.index - 1 + j * self.count
    }

    /// `K/N`.
    pub fn label(&self) -> String {
        format!("{}/{}", self.index, self.count)
    }
}

/// What an atlas needs.
#[derive(Debug, Clone)]
pub struct AtlasConfig {
    /// The base problem; every axis's parameter is overwritten per lane.
    pub params: Params,
    /// nh, N and Newton's tolerance and iteration limit, the same for every cell.
    pub settings: HbmSettings,
    /// The Ω grid of every lane.
    pub omega: OmegaRange,
    /// auto, up or down (one solution per cell).
    pub direction: Direction,
    /// The varied parameters (1 to [`MAX_AXES`]), in the order given: the lanes are every
    /// combination of their values, the first axis varying slowest.
    pub vary: Vec<Vary>,
    /// Where set, only this shard's lanes are computed (and written): see [`Shard`].
    pub shard: Option<Shard>,
    /// The Floquet stability of every converged cell (the columns `stable` and
    /// `max_multiplier`).
    pub stability: bool,
    /// The folder that [`crate::results::atlas_files`] writes (and resumes) the atlas in.
    pub out_dir: PathBuf,
    /// Continue a partial atlas in `out_dir` made with the same settings.
    pub resume: bool,
    /// Lanes per group (None: as many as fit [`DEFAULT_GROUP_CELLS`]).
    pub group_lanes: Option<usize>,
}

impl AtlasConfig {
    /// An unsharded atlas of `vary` without stability, into `out_dir`, not resumed, with the
    /// default grouping.
    pub fn new(
        params: Params,
        settings: HbmSettings,
        omega: OmegaRange,
        direction: Direction,
        vary: Vec<Vary>,
        out_dir: PathBuf,
    ) -> AtlasConfig {
        AtlasConfig {
            params,
            settings,
            omega,
            direction,
            vary,
            shard: None,
            stability: false,
            out_dir,
            resume: false,
            group_lanes: None,
        }
    }

    /// Checks everything before any work or output: the parameters, settings, Ω grid and
    /// every axis (1 to [`MAX_AXES`], no name twice, at most [`MAX_LANES`] combinations), a
    /// direction other than `both`, at least one lane per group, and a shard that holds lanes.
    pub fn validate(&self) -> Result<(), InvalidInput> {
        self.params.validate()?;
        self.settings.validate()?;
        self.omega.validate("omega")?;
        if self.vary.is_empty() || self.vary.len() > MAX_AXES {
            return Err(InvalidInput::new(
                "vary",
                format!("{} axes", self.vary.len()),
                format!("1 to {MAX_AXES} --vary NAME=START:STOP:STEP"),
            ));
        }
        for (i, v) in self.vary.iter().enumerate() {
            v.validate(&self.params)?;
            if self.vary[..i].iter().any(|u| u.name == v.name) {
                return Err(InvalidInput::new(
                    "vary",
                    &v.name,
                    "each parameter varied once (a name given twice)",
                ));
            }
        }
        let mut lanes: usize = 1;
        for v in &self.vary {
            lanes = lanes.saturating_mul(v.values().len());
        }
        if lanes > MAX_LANES {
            return Err(InvalidInput::new(
                "vary",
                format!("{lanes} combinations"),
                format!("at most {MAX_LANES} lanes (the product of the axes' values)"),
            ));
        }
        // Every value was checked alone; the 2^axes corners check their combinations (the
        // parameters' limits are bounds, so the corners are the extreme cases).
        let axes = self.axis_values();
        for corner in 0..(1usize << axes.len()) {
            let values: Vec<f64> = axes
                .iter()
                .enumerate()
                .map(|(i, a)| {
                    if corner >> i & 1 == 1 {
                        a[a.len() - 1]
                    } else {
                        a[0]
                    }
                })
                .collect();
            self.lane_params(&values)?;
        }
        if self.direction == Direction::Both {
            return Err(InvalidInput::new(
                "direction",
                "both",
                "auto, up or down for an atlas (one solution per cell)",
            ));
        }
        if self.group_lanes == Some(0) {
            return Err(InvalidInput::new("group-lanes", 0, "an integer >= 1"));
        }
        if let Some(sh) = self.shard {
            if sh.index == 0 || sh.index > sh.count {
                return Err(InvalidInput::new(
                    "shard",
                    sh.label(),
                    "K/N with integers 1 <= K <= N",
                ));
            }
            if sh.count > lanes {
                return Err(InvalidInput::new(
                    "shard",
                    sh.label(),
                    format!("at most {lanes} shards: the atlas has {lanes} lanes and a shard holds whole lanes"),
                ));
            }
        }
        Ok(())
    }

    /// The values of every axis, in the order of `vary`.
    pub fn axis_values(&self) -> Vec<Vec<f64>> {
        self.vary.iter().map(|v| v.values()).collect()
    }

    /// The number of values of every axis: the grid's shape without Ω.
    pub fn lane_shape(&self) -> Vec<usize> {
        self.vary.iter().map(|v| v.values().len()).collect()
    }

    /// Lanes of the whole atlas: the product of [`AtlasConfig::lane_shape`].
    pub fn lane_count(&self) -> usize {
        self.lane_shape().iter().product()
    }

    /// The shape of every grid file: the axes, then Ω.
    pub fn grid_shape(&self) -> Vec<usize> {
        let mut s = self.lane_shape();
        s.push(self.omega.points().len());
        s
    }

    /// Lanes this run computes: the shard's, or all.
    pub fn run_lanes(&self) -> usize {
        let total = self.lane_count();
        self.shard.map_or(total, |s| s.lanes(total))
    }

    /// The atlas lane of this run's `j`-th lane.
    pub fn run_lane(&self, j: usize) -> usize {
        self.shard.map_or(j, |s| s.lane(j))
    }

    /// The axes' values of atlas lane `lane` (row-major: the last axis varies fastest).
    pub fn lane_values(axes: &[Vec<f64>], lane: usize) -> Vec<f64> {
        let mut v = vec![0.0; axes.len()];
        let mut rest = lane;
        for (slot, axis) in v.iter_mut().zip(axes).rev() {
            *slot = axis[rest % axis.len()];
            rest /= axis.len();
        }
        v
    }

    /// The base problem with lane `values` (one per axis) set; errs (field `vary`) where the
    /// combination is not a valid problem.
    pub fn lane_params(&self, values: &[f64]) -> Result<Params, InvalidInput> {
        let mut p = self.params.clone();
        for (axis, &v) in self.vary.iter().zip(values) {
            p.set_by_name(&axis.name, v)?;
        }
        p.validate().map_err(|e| {
            let at: Vec<String> = self
                .vary
                .iter()
                .zip(values)
                .map(|(a, v)| format!("{}={v}", a.name))
                .collect();
            InvalidInput::new(
                "vary",
                format!("the combination {}", at.join(", ")),
                format!("{} {} ({})", e.field, e.value, e.allowed),
            )
        })?;
        Ok(p)
    }

    /// The grouping asked for: `group_lanes`, or as many lanes as keep a group within
    /// [`DEFAULT_GROUP_CELLS`] cells (at least one). Lanes are independent, so this changes
    /// how the work is batched, never a cell.
    pub fn group_setting(&self) -> usize {
        let n_omega = self.omega.points().len();
        self.group_lanes
            .unwrap_or((DEFAULT_GROUP_CELLS / n_omega).max(1))
    }

    /// Lanes per group: [`AtlasConfig::group_setting`], at most this run's lanes (at least 1).
    pub fn lanes_per_group(&self) -> usize {
        self.group_setting().min(self.run_lanes()).max(1)
    }

    /// True where the columns include Den Hartog's magnification.
    pub fn magnification(&self) -> bool {
        self.params.system == System::DenHartog
    }
}

/// Progress reported to the caller after every Ω step and every written group.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AtlasProgress {
    /// Cells solved so far, resumed lanes included.
    pub cells_done: usize,
    /// Cells of the whole atlas: lanes × Ω points.
    pub cells_total: usize,
    /// Lanes durably written (all rows of their group flushed and synced).
    pub lanes_written: usize,
    /// Lanes of the whole atlas.
    pub lanes_total: usize,
    /// True right after a group was written: breaking here loses nothing.
    pub group_written: bool,
}

/// Counts of a finished atlas.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct AtlasCounts {
    /// Cells of the atlas: lanes × Ω points.
    pub cells: usize,
    /// Cells whose Newton solve converged, resumed lanes included.
    pub converged: usize,
    /// Cells kept with converged = false.
    pub failed: usize,
    /// Lanes this run holds (every combination of the axes' values; a shard's own).
    pub lanes: usize,
    /// Groups the lanes were solved in.
    pub lane_groups: usize,
    /// Lanes taken from a previous, interrupted run (`resume`).
    pub lanes_resumed: usize,
    /// Newton batches (one per Ω step per group; on the CPU backend per share of a group, one
    /// share per thread).
    pub batches: usize,
    /// Points per batch, on average.
    pub mean_batch: f64,
    /// Steps that needed a subdivided Ω step.
    pub subdivided: usize,
    /// Cells where a lane had to start afresh (its start, or no converged point yet, failed
    /// from zeros and took the robust start's other methods).
    pub robust_starts: usize,
    /// Steps where continuation failed even subdivided and the point was solved afresh: a
    /// fold or a jump between branches lies there (possible hysteresis).
    pub restarts: usize,
    /// Newton counters of this run (not of a resumed part): residue evaluations, fresh
    /// factorisations and reused ones (their sum is the Newton steps).
    pub newton: NewtonStats,
}

/// Wall times, in seconds (this run only, not a resumed part).
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct AtlasTimings {
    /// Newton batches and the lanes' own retries.
    pub solve_s: f64,
    /// The result columns of every cell.
    pub columns_s: f64,
    /// Formatting and writing.
    pub write_s: f64,
    /// The whole run.
    pub total_s: f64,
}

/// The outcome of [`run_atlas`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub enum AtlasOutcome {
    /// Every file is complete.
    Finished {
        /// Cells, lanes, batches and Newton work.
        counts: AtlasCounts,
        /// Wall time of each part.
        timings: AtlasTimings,
    },
    /// The caller stopped the run; `lanes_written` lanes are on disk for `resume`.
    Interrupted {
        /// Lanes whose groups the sink has durably written.
        lanes_written: usize,
    },
    /// `resume` found this atlas complete in its folder: nothing was computed.
    Complete {
        /// Cells of the atlas, as its atlas.json records them.
        cells: usize,
        /// Of which converged.
        converged: usize,
    },
}

/// One lane: a parameter value and its continuation in Ω.
struct Lane {
    params: Params,
    legs: Vec<Leg>,
    leg: usize,
    pos: usize,
    tracker: Tracker,
    cells: Vec<Option<Solution>>,
    /// Steps where continuation failed and the point was solved afresh (a fold).
    restarts: usize,
}

/// What a lane asks of the next batch.
enum Request {
    /// The first point of a leg, or no converged point yet: zeros first (the robust start's
    /// first method), its other methods alone where zeros fail.
    Start,
    /// The predicted step.
    Step,
}

impl Lane {
    /// An empty lane, to hold a lane's place while it is moved to a worker thread.
    fn placeholder() -> Lane {
        Lane {
            params: Params::default(),
            legs: Vec::new(),
            leg: 0,
            pos: 0,
            tracker: Tracker::default(),
            cells: Vec::new(),
            restarts: 0,
        }
    }

    fn done(&self) -> bool {
        self.leg >= self.legs.len()
    }

    fn index(&self) -> usize {
        self.legs[self.leg].indices[self.pos]
    }

    fn request(&self, grid: &[f64], dim: usize) -> (Request, Vec<f64>) {
        let w = grid[self.index()];
        if self.pos == 0 {
            return (Request::Start, vec![0.0; dim]);
        }
        match self.tracker.predict(w) {
            Some(g) => (Request::Step, g),
            None => (Request::Start, vec![0.0; dim]),
        }
    }

    /// Completes the step with the batch's solution. Returns (subdivided, robust start used).
    fn complete(
        &mut self,
        kind: Request,
        sol: Solution,
        grid: &[f64],
        solver: &mut Solver,
    ) -> Result<(usize, bool)> {
        let i = self.index();
        let w = grid[i];
        let mut subdivided = 0;
        let mut robust = false;
        let sol = match kind {
            Request::Start => {
                let sol = if sol.converged() {
                    sol
                } else {
                    robust = true;
                    robust_start(solver, &self.params, w)?.0
                };
                if self.pos == 0 {
                    self.tracker = Tracker::start(w, &sol);
                } else {
                    self.tracker.record(w, &sol, true);
                }
                sol
            }
            Request::Step => {
                let step = self
                    .tracker
                    .repair(solver, &self.params, w, sol, &mut subdivided)?;
                self.restarts += step.restarted as usize;
                self.tracker.record(w, &step.solution, step.restarted);
                step.solution
            }
        };
        // A cell on two legs (the start of `auto`) keeps its first solution, as in sweep.csv
        // order the first row.
        if self.cells[i].is_none() {
            self.cells[i] = Some(sol);
        }
        self.pos += 1;
        if self.pos == self.legs[self.leg].indices.len() {
            self.leg += 1;
            self.pos = 0;
        }
        Ok((subdivided, robust))
    }
}

/// Solves the lanes of one group; every lane advances one Ω step per Newton batch.
#[derive(Default)]
struct GroupStats {
    batches: usize,
    batch_points: usize,
    subdivided: usize,
    robust_starts: usize,
    /// The Newton counters of this group's solves.
    newton: NewtonStats,
}

/// Batches run on the solver's evaluator; single points (starts, retries) on the host.
fn solve_group(
    solver: &mut Solver,
    lanes: &mut [Lane],
    grid: &[f64],
    on_step: impl FnMut(usize) -> ControlFlow<()>,
) -> Result<ControlFlow<(), GroupStats>> {
    solver.set_single_points(SinglePoints::OnHost);
    let result = solve_group_on(solver, lanes, grid, on_step);
    solver.set_single_points(SinglePoints::OnEvaluator);
    result
}

fn solve_group_on(
    solver: &mut Solver,
    lanes: &mut [Lane],
    grid: &[f64],
    mut on_step: impl FnMut(usize) -> ControlFlow<()>,
) -> Result<ControlFlow<(), GroupStats>> {
    let dim = solver.settings().n_coeffs();
    let mut stats = GroupStats::default();
    let before = solver.stats();
    loop {
        let mut who = Vec::new();
        let mut kinds = Vec::new();
        let mut points = Vec::new();
        let mut guesses = Vec::new();
        for (l, lane) in lanes.iter().enumerate() {
            if lane.done() {
                continue;
            }
            let (kind, g) = lane.request(grid, dim);
            who.push(l);
            kinds.push(kind);
            points.push(Point {
                omega: grid[lane.index()],
                params: lane.params.clone(),
            });
            guesses.extend(g);
        }
        if who.is_empty() {
            let now = solver.stats();
            stats.newton = NewtonStats {
                points: now.points - before.points,
                evaluations: now.evaluations - before.evaluations,
                factorizations: now.factorizations - before.factorizations,
                reused: now.reused - before.reused,
            };
            return Ok(ControlFlow::Continue(stats));
        }
        let sols = solver.solve_batch(&points, &guesses)?;
        stats.batches += 1;
        stats.batch_points += points.len();
        for ((l, kind), sol) in who.iter().zip(kinds).zip(sols) {
            let (sub, robust) = lanes[*l].complete(kind, sol, grid, solver)?;
            stats.subdivided += sub;
            stats.robust_starts += robust as usize;
        }
        if on_step(who.len()).is_break() {
            return Ok(ControlFlow::Break(()));
        }
    }
}

/// [`solve_group`] on the CPU backend with several threads: the lanes are dealt round-robin
/// (neighbouring lanes cost alike, so every share gets the same mix) into one share per
/// thread, and each share runs its own batched continuation with its own `Newton` and
/// sequential CPU evaluator. Lanes are independent, so a lane's cells do not depend on its
/// share; what this saves is the pool hand-off of every Newton round of one shared batch
/// (about eight per Ω step). Progress is reported, and a stop requested, from the calling
/// thread while the shares run.
fn solve_group_in_shares(
    settings: &HbmSettings,
    lanes: &mut [Lane],
    grid: &[f64],
    threads: usize,
    mut on_step: impl FnMut(usize) -> ControlFlow<()>,
) -> Result<ControlFlow<(), GroupStats>> {
    use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
    let shares = threads.min(lanes.len());
    let mut dealt: Vec<Vec<(usize, &mut Lane)>> = (0..shares).map(|_| Vec::new()).collect();
    for (i, lane) in lanes.iter_mut().enumerate() {
        dealt[i % shares].push((i, lane));
    }
    let done = AtomicUsize::new(0);
    let stop = AtomicBool::new(false);
    let finished = AtomicUsize::new(0);
    let results: Vec<Result<ControlFlow<(), GroupStats>>> = std::thread::scope(|scope| {
        let handles: Vec<_> = dealt
            .into_iter()
            .map(|share| {
                let (done, stop, finished) = (&done, &stop, &finished);
                scope.spawn(move || {
                    let mut own: Vec<Lane> = Vec::new();
                    let mut slots: Vec<(usize, &mut Lane)> = share;
                    for (_, lane) in slots.iter_mut() {
                        own.push(std::mem::replace(*lane, Lane::placeholder()));
                    }
                    let mut solver = Solver::cpu_sequential(*settings);
                    let r = solve_group(&mut solver, &mut own, grid, |k| {
                        done.fetch_add(k, Ordering::Relaxed);
                        if stop.load(Ordering::Relaxed) {
                            ControlFlow::Break(())
                        } else {
                            ControlFlow::Continue(())
                        }
                    });
                    for ((_, lane), solved) in slots.iter_mut().zip(own) {
                        **lane = solved;
                    }
                    finished.fetch_add(1, Ordering::Release);
                    r
                })
            })
            .collect();
        // The caller's progress and stop requests, from this thread.
        let mut reported = 0;
        loop {
            let all = finished.load(Ordering::Acquire) == shares;
            let now = done.load(Ordering::Relaxed);
            if now > reported {
                if on_step(now - reported).is_break() {
                    stop.store(true, Ordering::Relaxed);
                }
                reported = now;
            }
            if all {
                break;
            }
            std::thread::sleep(std::time::Duration::from_millis(20));
        }
        handles
            .into_iter()
            .map(|h| h.join().expect("an atlas share panicked"))
            .collect()
    });
    let mut total = GroupStats::default();
    let mut stopped = stop.load(Ordering::Relaxed);
    for r in results {
        match r? {
            ControlFlow::Continue(st) => {
                total.batches += st.batches;
                total.batch_points += st.batch_points;
                total.subdivided += st.subdivided;
                total.robust_starts += st.robust_starts;
                total.newton.add(&st.newton);
            }
            ControlFlow::Break(()) => stopped = true,
        }
    }
    Ok(if stopped {
        ControlFlow::Break(())
    } else {
        ControlFlow::Continue(total)
    })
}

/// The solved lanes of [`solve_lanes`]: each lane's axis values, the lanes, the group's
/// counters.
type SolvedLanes = (Vec<Vec<f64>>, Vec<Lane>, GroupStats);

/// Solves the atlas lanes `atlas_lanes` of `cfg` as one group (in shares on a multi-threaded
/// CPU backend): what [`run_atlas`] does per group, and the dry run's calibration.
fn solve_lanes(
    solver: &mut Solver,
    cfg: &AtlasConfig,
    axes: &[Vec<f64>],
    grid: &[f64],
    atlas_lanes: &[usize],
    on_step: impl FnMut(usize) -> ControlFlow<()>,
) -> Result<ControlFlow<(), SolvedLanes>> {
    let n_omega = grid.len();
    let lane_values: Vec<Vec<f64>> = atlas_lanes
        .iter()
        .map(|&l| AtlasConfig::lane_values(axes, l))
        .collect();
    let mut lanes: Vec<Lane> = lane_values
        .iter()
        .map(|v| {
            let p = cfg.lane_params(v)?;
            Ok(Lane {
                legs: plan(cfg.direction, grid, &p),
                params: p,
                leg: 0,
                pos: 0,
                tracker: Tracker::default(),
                cells: vec![None; n_omega],
                restarts: 0,
            })
        })
        .collect::<Result<_>>()?;
    let threads = rayon::current_num_threads();
    let flow = if solver.info().kind == "cpu" && threads > 1 && lanes.len() > 1 {
        solve_group_in_shares(&cfg.settings, &mut lanes, grid, threads, on_step)?
    } else {
        solve_group(solver, &mut lanes, grid, on_step)?
    };
    Ok(match flow {
        ControlFlow::Continue(stats) => ControlFlow::Continue((lane_values, lanes, stats)),
        ControlFlow::Break(()) => ControlFlow::Break(()),
    })
}

/// A short run that times the atlas's own work on this machine, for `atlas --dry-run`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Calibration {
    /// Lanes solved (spread evenly over this run's lanes).
    pub lanes: usize,
    /// Their wall time, solved together as [`run_atlas`] solves a group, in seconds.
    pub seconds: f64,
    /// Cells among them that converged.
    pub converged: usize,
    /// Cells solved.
    pub cells: usize,
}

impl Calibration {
    /// Estimated wall time of `lanes` lanes on this machine, in seconds.
    pub fn estimate(&self, lanes: usize) -> f64 {
        self.seconds / self.lanes.max(1) as f64 * lanes as f64
    }
}

/// Solves `samples` lanes spread evenly over this run's lanes (a shard's, or all) and times
/// them; `columns` times the result columns of their cells (what the files need beyond the
/// solve), so that the estimate covers both.
pub fn calibrate(
    solver: &mut Solver,
    cfg: &AtlasConfig,
    samples: usize,
    columns: &mut dyn FnMut(&LaneGroup) -> Result<()>,
) -> Result<Calibration> {
    cfg.validate()?;
    let grid = cfg.omega.points();
    let axes = cfg.axis_values();
    let run = cfg.run_lanes();
    let k = samples.clamp(1, run);
    let atlas_lanes: Vec<usize> = (0..k).map(|i| cfg.run_lane(i * run / k)).collect();
    let t = Instant::now();
    let (values, lanes, _) = match solve_lanes(solver, cfg, &axes, &grid, &atlas_lanes, |_| {
        ControlFlow::Continue(())
    })? {
        ControlFlow::Continue(s) => s,
        ControlFlow::Break(()) => unreachable!("the calibration is never stopped"),
    };
    columns(&LaneGroup {
        first_lane: 0,
        lanes: atlas_lanes,
        values,
        omega: &grid,
        params: lanes.iter().map(|l| l.params.clone()).collect(),
        solutions: lanes.iter().map(|l| l.cells.as_slice()).collect(),
    })?;
    let converged = lanes
        .iter()
        .flat_map(|l| &l.cells)
        .filter(|c| c.as_ref().is_some_and(|s| s.converged()))
        .count();
    Ok(Calibration {
        lanes: k,
        seconds: t.elapsed().as_secs_f64(),
        converged,
        cells: k * grid.len(),
    })
}

/// The running totals of an atlas, after its stored lanes: what a resumed run starts from.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct AtlasTally {
    /// Lanes stored whole (every cell of them).
    pub lanes_written: usize,
    /// Converged cells among them.
    pub converged: usize,
    /// Newton batches and the points they held.
    pub batches: usize,
    /// Points over all batches.
    pub batch_points: usize,
    /// Steps that needed a subdivided Ω step.
    pub subdivided: usize,
    /// Cells that took the robust start's other methods.
    pub robust_starts: usize,
    /// Steps solved afresh after continuation failed.
    pub restarts: usize,
}

/// One solved lane group, as handed to an [`AtlasSink`].
pub struct LaneGroup<'a> {
    /// The index of its first lane among this run's lanes (a shard's own count).
    pub first_lane: usize,
    /// The atlas lane of each of its lanes (row-major over the axes; see [`Shard`]).
    pub lanes: Vec<usize>,
    /// The axes' values of each of its lanes, one per axis.
    pub values: Vec<Vec<f64>>,
    /// The Ω grid (ascending): the cells of a lane, in order.
    pub omega: &'a [f64],
    /// The problem of each lane (the base problem with the axes' values set).
    pub params: Vec<Params>,
    /// Every cell's solution, lane by lane (`lanes.len()` rows of `omega.len()`).
    pub solutions: Vec<&'a [Option<Solution>]>,
}

/// Seconds an [`AtlasSink`] spent storing a group.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StoreTimes {
    /// Computing the result columns of the cells.
    pub columns_s: f64,
    /// Formatting and writing them.
    pub write_s: f64,
}

/// Where an atlas's lane groups go as they are solved: the atlas computes, the sink stores
/// (the files of `stickslip atlas` are [`crate::results::atlas_files::AtlasFiles`]).
pub trait AtlasSink {
    /// Before any work: the tally of the lanes already stored (a run to resume), or a fresh
    /// one. The next group starts at its `lanes_written`.
    fn open(&mut self, cfg: &AtlasConfig) -> Result<AtlasTally>;
    /// Stores a solved group and the tally after it; both durable when this returns.
    fn store(&mut self, group: &LaneGroup, tally: &AtlasTally) -> Result<StoreTimes>;
    /// Makes the stored result whole after the last group.
    fn finish(&mut self) -> Result<()>;
    /// Records the finished atlas's counts, timings and backend beside the result.
    fn report(
        &mut self,
        counts: &AtlasCounts,
        timings: &AtlasTimings,
        backend: BackendInfo,
    ) -> Result<()>;
}

/// Computes an atlas into `sink`; see the module documentation. `observer` sees the progress
/// and may stop the run (after a stored group nothing is lost; `resume` goes on from there).
pub fn run_atlas(
    solver: &mut Solver,
    cfg: &AtlasConfig,
    sink: &mut dyn AtlasSink,
    observer: &mut dyn FnMut(AtlasProgress) -> ControlFlow<()>,
) -> Result<AtlasOutcome> {
    cfg.validate()?;
    let t_all = Instant::now();
    let grid = cfg.omega.points();
    let axes = cfg.axis_values();
    let n_omega = grid.len();
    let n_lanes = cfg.run_lanes();
    let per_group = cfg.lanes_per_group();
    let mut state = sink.open(cfg)?;
    let lanes_resumed = state.lanes_written;

    let mut timings = AtlasTimings::default();
    let mut run_newton = NewtonStats::default();
    let cells_total = n_lanes * n_omega;
    let mut cells_done = state.lanes_written * n_omega;
    while state.lanes_written < n_lanes {
        let l0 = state.lanes_written;
        let l1 = (l0 + per_group).min(n_lanes);
        let t = Instant::now();
        let atlas_lanes: Vec<usize> = (l0..l1).map(|j| cfg.run_lane(j)).collect();
        let lanes_written = state.lanes_written;
        let on_step = |k: usize| {
            cells_done += k;
            observer(AtlasProgress {
                cells_done: cells_done.min(cells_total),
                cells_total,
                lanes_written,
                lanes_total: n_lanes,
                group_written: false,
            })
        };
        let (lane_values, lanes, stats) =
            match solve_lanes(solver, cfg, &axes, &grid, &atlas_lanes, on_step)? {
                ControlFlow::Continue(solved) => solved,
                ControlFlow::Break(()) => {
                    return Ok(AtlasOutcome::Interrupted {
                        lanes_written: state.lanes_written,
                    })
                }
            };
        timings.solve_s += t.elapsed().as_secs_f64();

        state.lanes_written = l1;
        state.converged += lanes
            .iter()
            .flat_map(|l| &l.cells)
            .filter(|c| c.as_ref().is_some_and(|s| s.converged()))
            .count();
        state.batches += stats.batches;
        state.batch_points += stats.batch_points;
        state.subdivided += stats.subdivided;
        state.robust_starts += stats.robust_starts;
        run_newton.add(&stats.newton);
        state.restarts += lanes.iter().map(|l| l.restarts).sum::<usize>();
        let stored = sink.store(
            &LaneGroup {
                first_lane: l0,
                lanes: atlas_lanes,
                values: lane_values,
                omega: &grid,
                params: lanes.iter().map(|l| l.params.clone()).collect(),
                solutions: lanes.iter().map(|l| l.cells.as_slice()).collect(),
            },
            &state,
        )?;
        timings.columns_s += stored.columns_s;
        timings.write_s += stored.write_s;
        let flow = observer(AtlasProgress {
            cells_done: l1 * n_omega,
            cells_total,
            lanes_written: l1,
            lanes_total: n_lanes,
            group_written: true,
        });
        if flow.is_break() && l1 < n_lanes {
            return Ok(AtlasOutcome::Interrupted { lanes_written: l1 });
        }
    }

    let t = Instant::now();
    sink.finish()?;
    let counts = AtlasCounts {
        cells: cells_total,
        converged: state.converged,
        failed: cells_total - state.converged,
        lanes: n_lanes,
        lane_groups: n_lanes.div_ceil(per_group),
        lanes_resumed,
        batches: state.batches,
        mean_batch: if state.batches > 0 {
            state.batch_points as f64 / state.batches as f64
        } else {
            0.0
        },
        subdivided: state.subdivided,
        robust_starts: state.robust_starts,
        restarts: state.restarts,
        newton: run_newton,
    };
    timings.write_s += t.elapsed().as_secs_f64();
    timings.total_s = t_all.elapsed().as_secs_f64();
    sink.report(&counts, &timings, solver.info())?;
    Ok(AtlasOutcome::Finished { counts, timings })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn vary_parses_and_refuses() {
        let p = Params::default();
        let v = Vary::parse("tm=0:0.8:0.01", &p).unwrap();
        assert_eq!(v.values().len(), 81);
        assert_eq!(*v.values().last().unwrap(), 0.8);
        for bad in [
            "tm",
            "xx=0:1:0.1",
            "tm=1:0:0.1",
            "tm=0:1:0",
            "tm=0:1",
            "i1=-1:1:0.5",
            "mu-k=0.5:1:0.1",
            "tm=0:nan:0.1",
        ] {
            let e = Vary::parse(bad, &p).unwrap_err();
            assert_eq!(e.field, "vary", "{bad}");
        }
    }
}
