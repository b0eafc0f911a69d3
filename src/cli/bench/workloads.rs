//! The fixed workloads of `stickslip bench`, as a module so that the CLI
//! and scripts run the same code. (It is longer than the project's 800-line guide because it
//! holds all seven workloads, (a) to (g), side by side with their one timing harness and the
//! report they fill: splitting them would separate each workload from the figure it reports.)
//!
//! Every workload is timed over several repeats and reports the median; "µs per point" is
//! the wall time of a repeat over the points that converged in it (a point that did not
//! converge is work done for nothing, so it is not counted as a result). Timing belongs
//! here, never in asserting tests.
//!
//! - (a) the paper's sweep (Ω 1.0 → 0.12 step 0.002, nh = 12, N = 256, σ = 50) on one thread,
//!   continuation and the sweep.csv columns included;
//! - (b) the same on all cores with [`stickslip::sweep::parallel_segments`];
//! - (c) the 441 × 81 (Ω × T_m) atlas through the atlas engine (`stickslip atlas`): the lanes
//!   of a thread's share advance together, one Newton batch per Ω step, files written;
//! - (d) the evaluator's batch throughput through the [`Evaluator`] trait;
//! - (e) the friction Jacobian of eq. (27) as written against the fast form, same slopes;
//! - (f) arclength continuation against the grid sweep on the same span;
//! - (g) the sweep of (a) with the Floquet columns (Hill's method per point), as `sweep` runs.

use serde::Serialize;
use std::time::Instant;
use stickslip::error::{Error, Result};
use stickslip::eval::backend::BackendKind;
use stickslip::eval::cpu::CpuEvaluator;
use stickslip::eval::{BackendInfo, Batch, Evaluation, Evaluator, Point};
use stickslip::hbm::aft::Aft;
use stickslip::hbm::jacobian::{jacobian_direct, jacobian_fast, jacobian_scratch_len};
use stickslip::model::Operators;
use stickslip::newton::NewtonStats;
use stickslip::params::{HbmSettings, OmegaRange, Params};
use stickslip::results::atlas_files::write_atlas;
use stickslip::results::summary::{Summary, SummaryWorkspace};
use stickslip::sweep::atlas::{AtlasConfig, AtlasOutcome, Vary};
use stickslip::sweep::{self, parallel_segments_with_work, Direction, SegmentOptions, SweepConfig};

/// What to run.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct BenchOptions {
    /// Fewer repeats and a smaller atlas and batch (for CI smoke runs); the figures are then
    /// noisier but the same quantities.
    pub quick: bool,
    /// Threads for the multi-core workloads (b)-(d); `None`: all cores.
    pub threads: Option<usize>,
    /// Run only these workloads ("a" … "f"); empty: all.
    pub only: Vec<String>,
    /// Timed repeats per workload; `None`: 9 (the atlas 3), with `quick` 3 (the atlas 1).
    pub repeats: Option<usize>,
}

impl BenchOptions {
    fn wants(&self, id: &str) -> bool {
        self.only.is_empty() || self.only.iter().any(|w| w == id)
    }
}

/// The machine a report was measured on.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Machine {
    pub cpu_model: String,
    /// Logical cores available to this process.
    pub cores: usize,
    /// Threads used by the multi-core workloads.
    pub threads: usize,
    pub os: String,
    pub arch: String,
    /// Whether the AVX2 builds of the kernels ran.
    pub avx2: bool,
}

/// The figures of one workload (medians over `repeats`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Workload {
    /// "a" … "f".
    pub id: String,
    pub name: String,
    pub threads: usize,
    pub points: usize,
    pub converged: usize,
    pub repeats: usize,
    /// Median wall time of one repeat.
    pub median_ms: f64,
    /// Median over repeats of wall time / converged points.
    pub us_per_point: f64,
    pub points_per_second: f64,
    /// Accepted Newton steps per converged point (0 where no Newton runs).
    pub iterations_per_point: f64,
    /// Residue evaluations per point.
    pub evaluations_per_point: f64,
    /// Jacobian factorisations per point (the rest of the steps reuse one).
    pub factorizations_per_point: f64,
    /// Smallest and largest repeat, for the spread.
    pub min_ms: f64,
    pub max_ms: f64,
    /// The first and third quartiles of the repeats: on a noisy machine the spread of the
    /// middle half says how far the median can be trusted.
    pub q1_ms: f64,
    pub q3_ms: f64,
    /// Median CPU time of one repeat (all threads of the process). On a loaded machine this
    /// is steadier than the wall time; on one thread it is the work itself.
    pub cpu_median_ms: f64,
    /// Median over repeats of CPU time / converged points.
    pub cpu_us_per_point: f64,
}

/// Workload (e): the two forms of the friction Jacobian on the same slopes.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct JacobianComparison {
    pub harmonics: usize,
    pub samples: usize,
    /// Median µs to form J = A + M·G·P by eq. (27) as written (dense, O(N·nh²)).
    pub direct_us: f64,
    /// Median µs for the fast form (one FFT of ∂f/∂v + O(nh²)).
    pub fast_us: f64,
    /// direct_us / fast_us.
    pub speedup: f64,
    /// max |J_direct − J_fast| over the entries, relative to max |J|.
    pub max_relative_difference: f64,
}

/// A whole `bench` run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BenchReport {
    pub version: String,
    /// UTC, ISO 8601.
    pub date: String,
    pub machine: Machine,
    /// The adapter `--backend auto` picks, which ran (d) (the CPU backend runs it too where
    /// this is a GPU).
    pub adapter: BackendInfo,
    pub workloads: Vec<Workload>,
    /// Workload (e), where it ran.
    pub jacobian: Option<JacobianComparison>,
    /// (a) and (b) timed in alternation, where both ran.
    pub paired: Option<PairedRatio>,
}

/// (a) and (b) timed in alternation, a repeat of one then of the other: on a machine whose
/// speed drifts (a shared host) each pair sees the same minute, so the ratio of a pair is
/// steadier than the ratio of two medians taken seconds apart. Each pair is followed by
/// two independent (a) sweeps at once, one per thread: the throughput the cores give this
/// very work when all are busy (shared caches, clocks and host), which bounds what any
/// parallel cut of one sweep can reach.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PairedRatio {
    pub pairs: usize,
    /// Medians over the pairs of (a)'s and (b)'s wall times.
    pub a_median_ms: f64,
    pub b_median_ms: f64,
    /// The median of the pairs' (a)/(b) ratios.
    pub median_ratio: f64,
    /// Its first and third quartiles.
    pub q1_ratio: f64,
    pub q3_ratio: f64,
    /// Threads of the independent sweeps (those of (b), at most 2).
    pub ceiling_threads: usize,
    /// The median of `ceiling_threads` × (a) / (the wall time of `ceiling_threads`
    /// independent (a) sweeps at once): the cores' speed-up on independent copies of the work.
    pub ceiling_ratio: f64,
}

/// The paper's case of workload (a): I1 = 10, ζ = 0.02, T_m = 0.5, T_p = 1.5, σ = 50, tanh;
/// Ω from 1.0 down to 0.12 in steps of 0.002 (441 points), nh = 12, N = 256.
pub fn paper_sweep() -> SweepConfig {
    SweepConfig {
        params: Params::default(),
        settings: HbmSettings::default(),
        range: OmegaRange::new(0.12, 1.0, 0.002).expect("a valid range"),
        direction: Direction::Auto,
    }
}

/// Runs every workload.
pub fn run(options: &BenchOptions) -> Result<BenchReport> {
    let cores = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1);
    let threads = options.threads.unwrap_or(cores).max(1);
    let repeats = options.repeats.unwrap_or(if options.quick { 3 } else { 9 });
    let pool = |n: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .map_err(Error::from)
    };
    let one = pool(1)?;
    let all = pool(threads)?;
    let cfg = paper_sweep();
    let mut workloads = Vec::new();

    if options.wants("a") {
        workloads.push(one.install(|| {
            measure("a", "paper sweep, 1 thread", 1, repeats, || {
                sweep_with_columns(&cfg, false)
            })
        })?);
    }
    if options.wants("b") {
        workloads.push(all.install(|| {
            measure(
                "b",
                &format!("paper sweep, {threads} threads (parallel segments)"),
                threads,
                repeats,
                || sweep_with_columns(&cfg, true),
            )
        })?);
    }
    let paired = (options.wants("a") && options.wants("b"))
        .then(|| paired_ratio(&one, &all, &cfg, repeats))
        .transpose()?;
    let (lanes, atlas_repeats) = if options.quick { (21, 1) } else { (81, 3) };
    // As `stickslip atlas cases/atlas-tm.toml`: the paper's case, direction auto.
    let atlas_cfg = SweepConfig {
        direction: Direction::Auto,
        ..cfg.clone()
    };
    let atlas_repeats = options.repeats.unwrap_or(atlas_repeats);
    if options.wants("c") {
        workloads.push(all.install(|| {
            measure(
                "c",
                &format!("atlas 441 x {lanes} (Omega x T_m), atlas engine + files"),
                threads,
                atlas_repeats,
                || atlas_run(&atlas_cfg, atlas_tm(lanes)),
            )
        })?);
    }
    let batch = if options.quick { 2048 } else { 16384 };
    // (d) on the adapter that `--backend auto` would pick (a hardware GPU where there is one),
    // and on the CPU backend beside it when that adapter is not the CPU.
    let (s_n, s_h) = (cfg.settings.samples, cfg.settings.harmonics);
    let mut evaluators: Vec<Box<dyn Evaluator>> = vec![stickslip::eval::backend::select(
        BackendKind::Auto,
        s_n,
        s_h,
    )?];
    let adapter = evaluators[0].info();
    if adapter.kind != "cpu" {
        evaluators.push(Box::new(CpuEvaluator::new(s_n, s_h)));
    }
    if options.wants("d") {
        for evaluator in &mut evaluators {
            let info = evaluator.info();
            workloads.push(all.install(|| {
                measure(
                    "d",
                    &format!(
                        "evaluator batch of {batch} ({}: {}, {})",
                        info.kind, info.name, info.precision
                    ),
                    threads,
                    repeats,
                    || evaluator_throughput(evaluator.as_mut(), &cfg, batch),
                )
            })?);
        }
    }
    if options.wants("f") {
        // (f): the arclength speed check, the same Ω span by the grid sweep and by arclength
        // continuation, both without stability (which costs the same extra for either).
        workloads.push(one.install(|| {
            measure(
                "f",
                "paper case, grid continuation, 1 thread",
                1,
                repeats,
                || grid_sweep_only(&cfg),
            )
        })?);
        workloads.push(one.install(|| {
            measure(
                "f",
                "paper case, arclength continuation, 1 thread",
                1,
                repeats,
                || arclength_only(&cfg),
            )
        })?);
    }
    if options.wants("g") {
        // (g): the same sweep with the Floquet columns of sweep.csv (stable, max_multiplier:
        // Hill's method per point), as `stickslip sweep` computes them by default.
        workloads.push(all.install(|| {
            measure(
                "g",
                &format!("paper sweep + Floquet columns (Hill), {threads} threads"),
                threads,
                repeats.min(5),
                || sweep_with_stability(&cfg),
            )
        })?);
    }
    if options.wants("h") {
        // (h): the paper's sweep of (a) solved only (no columns), by the built-in model and by
        // the same system written as a network (cases/driveline-paper.toml), timed in
        // alternation on one thread: the cost of the general condensation per point.
        let net = network_sweep(PAPER_NETWORK, &cfg);
        workloads.extend(one.install(|| {
            alternate(
                &["h", "h"],
                &[
                    ("paper sweep, solve only, built-in model, 1 thread", &cfg),
                    ("paper sweep, solve only, as a network, 1 thread", &net),
                ],
                repeats,
            )
        })?);
    }
    if options.wants("i") {
        // (i): a chain of 20 inertias with two clutches (one in parallel with a spring), solve
        // only, one thread, over the paper's number of points.
        let chain = chain_sweep();
        workloads.push(one.install(|| {
            measure(
                "i",
                "chain of 20 inertias, 2 clutches, solve only, 1 thread",
                1,
                repeats,
                || solve_only(&chain),
            )
        })?);
    }
    if options.wants("j") {
        // (j): exact Coulomb (`hbm::dlft`) against tanh on the same sweeps, solve only, timed
        // in alternation on one thread: the paper's sweep of (a), and Den Hartog's (Fig. 18:
        // ζ = 0, T_p = 1.25, Ω 0.3..2 by 0.005, nh = 24, N = 256).
        let with = |c: &SweepConfig, friction| SweepConfig {
            params: Params {
                friction,
                ..c.params.clone()
            },
            ..c.clone()
        };
        let den_hartog = SweepConfig {
            params: Params {
                system: stickslip::params::System::DenHartog,
                zeta: 0.0,
                tm: 0.0,
                tp: 1.25,
                ..Params::default()
            },
            settings: HbmSettings::new(24, 256)?,
            range: OmegaRange::new(0.3, 2.0, 0.005)?,
            direction: Direction::Auto,
        };
        for (label, c) in [("paper sweep", &cfg), ("Den Hartog sweep", &den_hartog)] {
            let (tanh, exact) = (
                with(c, stickslip::FrictionKind::Tanh),
                with(c, stickslip::FrictionKind::Coulomb),
            );
            workloads.extend(one.install(|| {
                alternate(
                    &["j", "j"],
                    &[
                        (&format!("{label}, solve only, tanh, 1 thread"), &tanh),
                        (
                            &format!("{label}, solve only, exact Coulomb, 1 thread"),
                            &exact,
                        ),
                    ],
                    repeats,
                )
            })?);
        }
    }
    let jacobian = options
        .wants("e")
        .then(|| one.install(|| jacobian_comparison(&cfg, if options.quick { 50 } else { 400 })));

    Ok(BenchReport {
        version: env!("CARGO_PKG_VERSION").to_string(),
        date: utc_now(),
        machine: Machine {
            cpu_model: stickslip::eval::cpu_model(),
            cores,
            threads,
            os: std::env::consts::OS.to_string(),
            arch: std::env::consts::ARCH.to_string(),
            avx2: avx2(),
        },
        adapter,
        workloads,
        jacobian,
        paired,
    })
}

/// [`PairedRatio`]: `pairs` repeats of (a) on `one` and (b) on `all`, alternating, each
/// timed inside its pool (the hand-off to the pool is not timed).
fn paired_ratio(
    one: &rayon::ThreadPool,
    all: &rayon::ThreadPool,
    cfg: &SweepConfig,
    pairs: usize,
) -> Result<PairedRatio> {
    let timed = |pool: &rayon::ThreadPool, parallel: bool| {
        pool.install(|| {
            let t = Instant::now();
            sweep_with_columns(cfg, parallel).map(|_| t.elapsed().as_secs_f64())
        })
    };
    // Two sweeps at once where the pool has two threads or more (a third would only queue
    // behind them on a two-core machine's pool of two).
    let copies = all.current_num_threads().min(2);
    let independent = || {
        all.install(|| {
            let t = Instant::now();
            if copies == 2 {
                let (x, y) = rayon::join(
                    || sweep_with_columns(cfg, false),
                    || sweep_with_columns(cfg, false),
                );
                x.and(y)?;
            } else {
                sweep_with_columns(cfg, false)?;
            }
            Ok::<_, Error>(t.elapsed().as_secs_f64())
        })
    };
    let (mut a, mut b, mut ratio, mut ceiling) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for _ in 0..pairs.max(1) {
        let ta = timed(one, false)?;
        let tb = timed(all, true)?;
        let tc = independent()?;
        a.push(ta);
        b.push(tb);
        ratio.push(ta / tb);
        ceiling.push(copies as f64 * ta / tc);
    }
    let (q1_ratio, q3_ratio) = quartiles(&ratio);
    Ok(PairedRatio {
        pairs: ratio.len(),
        a_median_ms: median(&mut a) * 1e3,
        b_median_ms: median(&mut b) * 1e3,
        median_ratio: median(&mut ratio),
        q1_ratio,
        q3_ratio,
        ceiling_threads: copies,
        ceiling_ratio: median(&mut ceiling),
    })
}

fn avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        stickslip::linalg::avx2()
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// What one repeat of a workload did.
#[derive(Debug, Clone, Copy, Default)]
pub struct RunCount {
    pub points: usize,
    pub converged: usize,
    pub stats: NewtonStats,
}

fn measure(
    id: &str,
    name: &str,
    threads: usize,
    repeats: usize,
    mut f: impl FnMut() -> Result<RunCount>,
) -> Result<Workload> {
    // One untimed run warms caches, pools and plans.
    f()?;
    let mut times = Vec::with_capacity(repeats);
    let mut cpu = Vec::with_capacity(repeats);
    let mut count = RunCount::default();
    for _ in 0..repeats.max(1) {
        let c = cpu_seconds();
        let t = Instant::now();
        count = f()?;
        times.push(t.elapsed().as_secs_f64());
        cpu.push(cpu_seconds() - c);
    }
    Ok(workload_of(id, name, threads, &times, &mut cpu, &count))
}

/// The figures of one workload from its repeats' wall and CPU times.
fn workload_of(
    id: &str,
    name: &str,
    threads: usize,
    times: &[f64],
    cpu: &mut [f64],
    count: &RunCount,
) -> Workload {
    let med = median(&mut times.to_vec());
    let (q1, q3) = quartiles(times);
    let cpu_med = median(cpu);
    let conv = count.converged.max(1) as f64;
    let s = count.stats;
    Workload {
        id: id.into(),
        name: name.into(),
        threads,
        points: count.points,
        converged: count.converged,
        repeats: times.len(),
        median_ms: med * 1e3,
        us_per_point: med * 1e6 / conv,
        points_per_second: conv / med,
        iterations_per_point: (s.factorizations + s.reused) as f64 / conv,
        evaluations_per_point: s.evaluations as f64 / conv,
        factorizations_per_point: s.factorizations as f64 / conv,
        cpu_median_ms: cpu_med * 1e3,
        cpu_us_per_point: cpu_med * 1e6 / count.converged.max(1) as f64,
        min_ms: times.iter().cloned().fold(f64::INFINITY, f64::min) * 1e3,
        max_ms: times.iter().cloned().fold(0.0, f64::max) * 1e3,
        q1_ms: q1 * 1e3,
        q3_ms: q3 * 1e3,
    }
}

/// CPU time of this process so far, in seconds (NaN where the clock is not available).
pub fn cpu_seconds() -> f64 {
    #[cfg(unix)]
    {
        let mut ts = libc::timespec {
            tv_sec: 0,
            tv_nsec: 0,
        };
        // SAFETY: a valid pointer to a timespec; the clock id is a constant of the platform.
        let rc = unsafe { libc::clock_gettime(libc::CLOCK_PROCESS_CPUTIME_ID, &mut ts) };
        if rc == 0 {
            return ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9;
        }
    }
    f64::NAN
}

/// The first and third quartiles (the medians of the lower and upper halves).
fn quartiles(x: &[f64]) -> (f64, f64) {
    let mut sorted = x.to_vec();
    sorted.sort_by(|a, b| a.total_cmp(b));
    let n = sorted.len();
    if n < 2 {
        let m = median(&mut sorted);
        return (m, m);
    }
    let half = n / 2;
    let q1 = median(&mut sorted[..half]);
    (q1, median(&mut sorted[n - half..]))
}

fn median(x: &mut [f64]) -> f64 {
    x.sort_by(|a, b| a.total_cmp(b));
    let n = x.len();
    if n == 0 {
        f64::NAN
    } else if n % 2 == 1 {
        x[n / 2]
    } else {
        0.5 * (x[n / 2 - 1] + x[n / 2])
    }
}

/// Workload (f), grid half: the sequential grid sweep alone (no columns, no stability).
pub fn grid_sweep_only(cfg: &SweepConfig) -> Result<RunCount> {
    let mut ev = CpuEvaluator::new(cfg.settings.samples, cfg.settings.harmonics).sequential();
    let (r, stats) = sweep::sweep_with_stats(&mut ev, cfg)?;
    Ok(RunCount {
        points: r.points.len(),
        converged: r.converged(),
        stats,
    })
}

/// Workload (f), arclength half: pseudo-arclength continuation over the same Ω span, without
/// stability. Its "points" are the curve's points (not on the grid); the ratio of interest is
/// the wall time of the whole span against the grid's.
pub fn arclength_only(cfg: &SweepConfig) -> Result<RunCount> {
    let mut solver = stickslip::solver::Solver::new(
        Box::new(CpuEvaluator::new(cfg.settings.samples, cfg.settings.harmonics).sequential()),
        cfg.settings,
    );
    let settings = stickslip::sweep::arclength::ArclengthSettings {
        stability: false,
        ..Default::default()
    };
    let r = stickslip::sweep::arclength::arclength_sweep(&mut solver, cfg, &settings)?;
    let converged = r
        .curves
        .iter()
        .map(|c| c.points.iter().filter(|p| p.converged).count())
        .sum();
    Ok(RunCount {
        points: r.points(),
        converged,
        stats: NewtonStats::default(),
    })
}

/// The sweep.csv columns of a converged point, as [`stickslip::sweep::PointWork`] for the
/// parallel sweep (each segment computes its own points' columns).
struct Columns<'a> {
    cfg: &'a SweepConfig,
}

impl stickslip::sweep::PointWork for Columns<'_> {
    type Workspace = SummaryWorkspace;
    type Output = Option<Summary>;
    fn workspace(&self) -> SummaryWorkspace {
        SummaryWorkspace::new(&self.cfg.settings)
    }
    fn run(&self, ws: &mut SummaryWorkspace, p: &sweep::SweepPoint) -> Option<Summary> {
        p.solution
            .converged()
            .then(|| ws.summary(&self.cfg.params, p.omega, &p.solution.coeffs))
    }
    /// 1.6 µs per point against 5.3 µs per pure-stick solve (segment times of `bench` (b),
    /// 2026-12-14).
    fn weight(&self) -> f64 {
        0.3
    }
}

/// The sweep of (a)/(b) with the sweep.csv columns of every converged point.
pub fn sweep_with_columns(cfg: &SweepConfig, parallel: bool) -> Result<RunCount> {
    use stickslip::sweep::PointWork;
    let work = Columns { cfg };
    let (result, summaries, stats) = if parallel {
        let (result, summaries, report) = parallel_segments_with_work(
            cfg,
            SegmentOptions::for_current_pool(),
            || Ok(CpuEvaluator::new(cfg.settings.samples, cfg.settings.harmonics).sequential()),
            &work,
        )?;
        (result, summaries, report.stats)
    } else {
        let mut ev = CpuEvaluator::new(cfg.settings.samples, cfg.settings.harmonics).sequential();
        let (result, stats) = sweep::sweep_with_stats(&mut ev, cfg)?;
        let mut ws = work.workspace();
        let summaries: Vec<Option<Summary>> =
            result.points.iter().map(|p| work.run(&mut ws, p)).collect();
        (result, summaries, stats)
    };
    std::hint::black_box(&summaries);
    Ok(RunCount {
        points: result.points.len(),
        converged: result.converged(),
        stats,
    })
}

/// The paper's system as a network (cases/driveline-paper.toml's elements).
const PAPER_NETWORK: &str = r#"
inertia = [{ name = "i1", inertia = 10.0 }, { name = "i2", inertia = 1.0 }]
spring = [{ name = "shaft", between = ["i2", "ground"], stiffness = 1.0, damping = 0.04 }]
clutch = [{ name = "clutch", between = ["i1", "i2"], capacity = 1.0, sigma = 50.0 }]
torque = [{ name = "engine", at = "i1", mean = 0.5, orders = [{ order = 1, amplitude = 1.5 }] }]
"#;

/// `cfg` with its system replaced by the network of `text` (its range and settings kept).
fn network_sweep(text: &str, cfg: &SweepConfig) -> SweepConfig {
    let spec: stickslip::params::network::NetworkSpec =
        toml::from_str(text).expect("the bench's network parses");
    let net = stickslip::params::network::Network::new(spec).expect("the bench's network is valid");
    let mut settings = cfg.settings;
    settings.interfaces = net.n_interfaces();
    SweepConfig {
        params: Params {
            system: stickslip::params::System::Driveline,
            network: Some(stickslip::params::network::NetworkRef(std::sync::Arc::new(
                net,
            ))),
            ..Params::default()
        },
        settings,
        range: cfg.range,
        direction: cfg.direction,
    }
}

/// Workload (i)'s network: engine –clutch– 19 inertias in a chain of springs to ground, a
/// second clutch in parallel with the spring in the middle; nh = 12, N = 256, 441 points.
fn chain_sweep() -> SweepConfig {
    let mut text = String::from("inertia = [{ name = \"m0\", inertia = 4.0 }");
    for k in 1..20 {
        text.push_str(&format!(", {{ name = \"m{k}\", inertia = 0.5 }}"));
    }
    text.push_str("]\nspring = [");
    let springs: Vec<String> = (1..19)
        .map(|k| {
            format!(
                "{{ name = \"s{k}\", between = [\"m{k}\", \"m{}\"], stiffness = 6.0, damping = 0.03 }}",
                k + 1
            )
        })
        .chain(std::iter::once(
            "{ name = \"g\", between = [\"m19\", \"ground\"], stiffness = 2.0, damping = 0.05 }".to_string(),
        ))
        .collect();
    text.push_str(&springs.join(", "));
    text.push_str("]\nclutch = [{ name = \"c1\", between = [\"m0\", \"m1\"], capacity = 1.0, sigma = 50.0 }, { name = \"c2\", between = [\"m10\", \"m11\"], capacity = 0.4, sigma = 50.0 }]\n");
    text.push_str("torque = [{ name = \"t\", at = \"m0\", mean = 0.5, orders = [{ order = 1, amplitude = 1.5 }] }]\n");
    let mut cfg = network_sweep(&text, &paper_sweep());
    cfg.range = OmegaRange::new(0.12, 1.0, 0.002).expect("a valid range");
    cfg
}

/// The sequential sweep of `cfg` on one thread, without the result columns.
fn solve_only(cfg: &SweepConfig) -> Result<RunCount> {
    let mut ev = CpuEvaluator::new(cfg.settings.samples, cfg.settings.harmonics).sequential();
    let (result, stats) = sweep::sweep_with_stats(&mut ev, cfg)?;
    Ok(RunCount {
        points: result.points.len(),
        converged: result.converged(),
        stats,
    })
}

/// Workloads timed in alternation (a repeat of each in turn), so that a drifting machine
/// slows them alike; one [`Workload`] per config, in order, with its own medians.
fn alternate(ids: &[&str], cfgs: &[(&str, &SweepConfig)], repeats: usize) -> Result<Vec<Workload>> {
    let mut times: Vec<Vec<f64>> = vec![Vec::new(); cfgs.len()];
    let mut cpu: Vec<Vec<f64>> = vec![Vec::new(); cfgs.len()];
    let mut counts: Vec<RunCount> = vec![RunCount::default(); cfgs.len()];
    for (_, c) in cfgs {
        solve_only(c)?;
    }
    for _ in 0..repeats.max(1) {
        for (k, (_, c)) in cfgs.iter().enumerate() {
            let c0 = cpu_seconds();
            let t = Instant::now();
            counts[k] = solve_only(c)?;
            times[k].push(t.elapsed().as_secs_f64());
            cpu[k].push(cpu_seconds() - c0);
        }
    }
    Ok(cfgs
        .iter()
        .enumerate()
        .map(|(k, (name, _))| workload_of(ids[k], name, 1, &times[k], &mut cpu[k], &counts[k]))
        .collect())
}

/// Workload (g): the sequential sweep of (a), then the stability columns of every point
/// (Hill's method, the points in parallel), as the `sweep` command does by default.
pub fn sweep_with_stability(cfg: &SweepConfig) -> Result<RunCount> {
    let mut ev = CpuEvaluator::new(cfg.settings.samples, cfg.settings.harmonics).sequential();
    let (result, stats) = sweep::sweep_with_stats(&mut ev, cfg)?;
    let (stability, _) =
        stickslip::results::stability::grid_stability(&cfg.params, &cfg.settings, &result);
    std::hint::black_box(&stability);
    Ok(RunCount {
        points: result.points.len(),
        converged: result.converged(),
        stats,
    })
}

/// The atlas (c) through the atlas engine itself ([`stickslip::results::atlas_files::write_atlas`], what
/// `stickslip atlas` runs), on the CPU backend: every lane (one T_m) runs the sequential
/// sweep's continuation in Ω, the lanes of a thread's share advancing together as one Newton
/// batch per Ω step; then the sweep.csv columns of every cell, and atlas.csv plus one .npy
/// grid per column written to a scratch directory under the system's temp dir (removed
/// afterwards). The time is the whole run, files included.
pub fn atlas_run(cfg: &SweepConfig, vary: Vary) -> Result<RunCount> {
    let out_dir =
        std::env::temp_dir().join(format!("stickslip-bench-atlas-{}", std::process::id()));
    let atlas = AtlasConfig {
        params: cfg.params.clone(),
        settings: cfg.settings,
        omega: cfg.range,
        direction: cfg.direction,
        vary: vec![vary],
        out_dir: out_dir.clone(),
        resume: false,
        group_lanes: None,
        shard: None,
        stability: false,
    };
    let mut solver = stickslip::solver::Solver::cpu(cfg.settings);
    let outcome = write_atlas(&mut solver, &atlas, &mut |_| {
        std::ops::ControlFlow::Continue(())
    });
    let _ = std::fs::remove_dir_all(&out_dir);
    match outcome? {
        AtlasOutcome::Finished { counts, .. } => Ok(RunCount {
            points: counts.cells,
            converged: counts.converged,
            stats: counts.newton,
        }),
        // The observer above never stops the run.
        AtlasOutcome::Interrupted { .. } | AtlasOutcome::Complete { .. } => {
            unreachable!("the bench atlas is never stopped nor resumed")
        }
    }
}

/// The T_m axis of the atlas (c): 0 to 0.8, as in cases/atlas-tm.toml (81 values; 21 with
/// `quick`).
pub fn atlas_tm(lanes: usize) -> Vary {
    let lanes = lanes.max(2);
    Vary {
        name: "tm".into(),
        start: 0.0,
        stop: 0.8,
        step: 0.8 / (lanes - 1) as f64,
    }
}

/// Workload (d): one batch of `batch` points near the paper's solutions through the trait.
pub fn evaluator_throughput(
    evaluator: &mut dyn Evaluator,
    cfg: &SweepConfig,
    batch: usize,
) -> Result<RunCount> {
    let settings = cfg.settings;
    let dim = settings.n_coeffs();
    let (points, ops, coeffs) = evaluator_batch(cfg, batch);
    let b = Batch {
        settings: &settings,
        points: &points,
        ops: &ops,
        coeffs: &coeffs,
    };
    let mut out = Evaluation::default();
    evaluator.evaluate(&b, &mut out)?;
    std::hint::black_box(&out);
    debug_assert_eq!(out.residues.len(), batch * dim);
    Ok(RunCount {
        points: batch,
        converged: batch,
        stats: NewtonStats::default(),
    })
}

/// A batch of `n` points spread over the paper's Ω range, each with a smooth coefficient
/// vector of the size of the paper's solutions (deterministic).
fn evaluator_batch(cfg: &SweepConfig, n: usize) -> (Vec<Point>, Vec<Operators>, Vec<f64>) {
    let dim = cfg.settings.n_coeffs();
    let points: Vec<Point> = (0..n)
        .map(|i| Point {
            omega: 0.12 + 0.88 * i as f64 / n.max(2) as f64,
            params: cfg.params.clone(),
        })
        .collect();
    let ops = points
        .iter()
        .map(|p| Operators::new(&p.params, p.omega, &cfg.settings))
        .collect();
    let coeffs = (0..n * dim)
        .map(|k| {
            let (i, j) = (k / dim, k % dim);
            0.1 * ((i * 31 + j * 17) % 23) as f64 / 23.0 / (1 + j / 2) as f64
        })
        .collect();
    (points, ops, coeffs)
}

/// Workload (e): J by eq. (27) as written and by the fast form, from the same slopes.
pub fn jacobian_comparison(cfg: &SweepConfig, reps: usize) -> JacobianComparison {
    let settings = cfg.settings;
    let (nh, n) = (settings.harmonics, settings.samples);
    let dim = settings.n_coeffs();
    let (points, ops, coeffs) = evaluator_batch(cfg, 1);
    let mut ev = CpuEvaluator::new(n, nh).sequential();
    let mut out = Evaluation::default();
    let b = Batch {
        settings: &settings,
        points: &points,
        ops: &ops,
        coeffs: &coeffs,
    };
    ev.evaluate(&b, &mut out)
        .expect("the CPU evaluator takes any batch of its size");
    let slopes = &out.slopes[..n];
    let aft = Aft::new(n);
    let mut ws = aft.scratch();
    let mut gh = vec![0.0; 4 * nh + 1];
    let mut tab = vec![0.0; jacobian_scratch_len(nh)];
    let mut fast = vec![0.0; dim * dim];
    let time = |f: &mut dyn FnMut()| {
        let mut t = Vec::with_capacity(7);
        for _ in 0..7 {
            let s = Instant::now();
            for _ in 0..reps {
                f();
            }
            t.push(s.elapsed().as_secs_f64() * 1e6 / reps as f64);
        }
        median(&mut t)
    };
    let mut direct = Vec::new();
    let direct_us = time(&mut || {
        direct = jacobian_direct(&ops[0], std::hint::black_box(slopes));
    });
    let fast_us = time(&mut || {
        aft.analyze(std::hint::black_box(slopes), &mut gh, &mut ws);
        jacobian_fast(&ops[0], &gh, &mut tab, &mut fast);
    });
    let scale = direct
        .iter()
        .fold(0.0f64, |m, x| m.max(x.abs()))
        .max(1e-300);
    let diff = direct
        .iter()
        .zip(&fast)
        .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()))
        / scale;
    JacobianComparison {
        harmonics: nh,
        samples: n,
        direct_us,
        fast_us,
        speedup: direct_us / fast_us,
        max_relative_difference: diff,
    }
}

impl BenchReport {
    /// The human-readable table printed by `stickslip bench`.
    pub fn to_text(&self) -> String {
        use std::fmt::Write;
        let m = &self.machine;
        let mut s = String::new();
        let _ = writeln!(
            s,
            "stickslip {} bench, {} UTC\nmachine: {} ({} cores, {} threads used, {} {}, AVX2 {})\nadapter: {} {} [{}] {}",
            self.version,
            self.date,
            m.cpu_model,
            m.cores,
            m.threads,
            m.os,
            m.arch,
            if m.avx2 { "yes" } else { "no" },
            self.adapter.kind,
            self.adapter.name,
            self.adapter.api,
            self.adapter.precision,
        );
        let _ = writeln!(
            s,
            "{:<3} {:<52} {:>7} {:>10} {:>9} {:>10} {:>9} {:>6} {:>6} {:>9} {:>15}",
            "",
            "workload",
            "threads",
            "points",
            "us/point",
            "points/s",
            "cpu us/pt",
            "its/pt",
            "LU/pt",
            "median ms",
            "q1-q3 ms"
        );
        for w in &self.workloads {
            let _ = writeln!(
                s,
                "({}) {:<52} {:>7} {:>10} {:>9.2} {:>10.0} {:>9.2} {:>6.2} {:>6.2} {:>9.2} {:>15}",
                w.id,
                w.name,
                w.threads,
                format!("{}/{}", w.converged, w.points),
                w.us_per_point,
                w.points_per_second,
                w.cpu_us_per_point,
                w.iterations_per_point,
                w.factorizations_per_point,
                w.median_ms,
                format!("{:.2}-{:.2}", w.q1_ms, w.q3_ms),
            );
        }
        let by_id = |id: &str| self.workloads.iter().find(|w| w.id == id);
        if let (Some(a), Some(b)) = (by_id("a"), by_id("b")) {
            let _ = writeln!(
                s,
                "(a) / (b): {:.2}x on {} threads, medians (target >= 1.8x on 2 cores); fastest repeats {:.2}x",
                a.median_ms / b.median_ms,
                b.threads,
                a.min_ms / b.min_ms
            );
        }
        if let Some(p) = &self.paired {
            let _ = writeln!(
                s,
                "(a) / (b) in alternation, {} pairs: {:.2}x, the median of the pairs' ratios (q1-q3 {:.2}-{:.2}x; (a) {:.2} ms, (b) {:.2} ms); {} independent (a) sweeps at once: {:.2}x, the cores' own ceiling",
                p.pairs,
                p.median_ratio,
                p.q1_ratio,
                p.q3_ratio,
                p.a_median_ms,
                p.b_median_ms,
                p.ceiling_threads,
                p.ceiling_ratio
            );
        }
        let h: Vec<&Workload> = self.workloads.iter().filter(|w| w.id == "h").collect();
        if h.len() == 2 {
            let _ = writeln!(
                s,
                "(h) the paper's system as a network / built in, per converged point: {:.2}x (target <= 1.5x)",
                h[1].us_per_point / h[0].us_per_point
            );
            if let Some(i) = by_id("i") {
                let _ = writeln!(
                    s,
                    "(i) 20 inertias, 2 clutches / the paper's system (built in), per converged point: {:.2}x (target <= 5x)",
                    i.us_per_point / h[0].us_per_point
                );
            }
        }
        let j: Vec<&Workload> = self.workloads.iter().filter(|w| w.id == "j").collect();
        for pair in j.chunks(2).filter(|p| p.len() == 2) {
            let _ = writeln!(
                s,
                "(j) exact Coulomb / tanh, {}: {:.2}x per converged point, {:.2} / {:.2} iterations per point (aim <= 1x)",
                pair[0].name.split(',').next().unwrap_or(""),
                pair[1].us_per_point / pair[0].us_per_point,
                pair[1].iterations_per_point,
                pair[0].iterations_per_point
            );
        }
        let f: Vec<&Workload> = self.workloads.iter().filter(|w| w.id == "f").collect();
        if f.len() == 2 {
            let _ = writeln!(
                s,
                "(f) arclength / grid wall time for the same Omega span: {:.2}x (target <= 3x)",
                f[1].median_ms / f[0].median_ms
            );
        }
        if let Some(j) = &self.jacobian {
            let _ = writeln!(
            s,
            "(e) friction Jacobian, nh = {}, N = {}: eq. (27) dense {:.2} us, fast form {:.2} us, {:.1}x; max relative difference {:.1e}",
            j.harmonics, j.samples, j.direct_us, j.fast_us, j.speedup, j.max_relative_difference
            );
        }
        s
    }
}

/// The current UTC time as ISO 8601 (no time-zone crate needed for a timestamp).
fn utc_now() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0);
    let (days, rem) = (secs / 86_400, secs % 86_400);
    // Days since 1970-01-01 to a civil date (H. Hinnant's algorithm).
    let z = days as i64 + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + if m <= 2 { 1 } else { 0 };
    format!(
        "{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}Z",
        rem / 3600,
        rem / 60 % 60,
        rem % 60
    )
}
