//! The optimisations of issue 6 keep the results: the fast Jacobian (padded, as the Newton
//! hot path forms it) equals eq. (27) as written for every model and law; the optimised sweep
//! gives the reference path's sweep.csv columns; parallel segments and the lane-batched
//! atlas agree with the sequential sweep. No timing is asserted here (see `stickslip bench`).

mod problems;

use problems::all_models;
use stickslip::hbm::aft::Aft;
use stickslip::hbm::jacobian::{
    jacobian_direct, jacobian_fast, jacobian_fast_strided, jacobian_scratch_len,
};
use stickslip::linalg::padded_stride;
use stickslip::model::Operators;
use stickslip::newton::{JacobianForm, Newton};
use stickslip::results::summary::{Summary, SummaryWorkspace, Waveforms};
use stickslip::sweep::{
    parallel_segments, parallel_segments_with_work, sweep, sweep_with_newton, Direction, NoWork,
    PointWork, SegmentOptions, SweepConfig, SweepPoint, SweepResult,
};
use stickslip::{CpuEvaluator, HbmSettings, OmegaRange, Params};

fn slopes_at(p: &Params, w: f64, s: &HbmSettings, a: &[f64]) -> Vec<f64> {
    let mut ev = CpuEvaluator::new(s.samples, s.harmonics).sequential();
    problems::evaluate_one(&mut ev, p, w, s, a).1
}

/// The fast form, compact and padded (as Newton factors it in place), against eq. (27).
#[test]
fn fast_jacobian_equals_direct_eq27_for_every_model_and_law() {
    for nh in [1, 5, 12] {
        let s = HbmSettings::new(nh, (4 * nh + 1).next_power_of_two().max(16)).unwrap();
        let dim = s.n_coeffs();
        for (name, p, w) in all_models() {
            // A point away from any solution, with every harmonic present, so every block of
            // G and every product with M and P is exercised.
            let a: Vec<f64> = (0..dim)
                .map(|i| 0.05 * (1.0 + i as f64).sin() / (1 + i / 2) as f64 + 0.01)
                .collect();
            let g = slopes_at(&p, w, &s, &a);
            let ops = Operators::new(&p, w, &s);
            let direct = jacobian_direct(&ops, &g);
            let aft = Aft::new(s.samples);
            let mut ws = aft.scratch();
            let mut gh = vec![0.0; 4 * nh + 1];
            aft.analyze(&g, &mut gh, &mut ws);
            let mut tab = vec![0.0; jacobian_scratch_len(nh)];
            let mut compact = vec![0.0; dim * dim];
            jacobian_fast(&ops, &gh, &mut tab, &mut compact);
            let ld = padded_stride(dim);
            let mut padded = vec![f64::NAN; dim * ld];
            jacobian_fast_strided(&ops, &gh, &mut tab, &mut padded, ld);
            let scale = direct.iter().fold(0.0f64, |m, x| m.max(x.abs()));
            for i in 0..dim {
                for j in 0..dim {
                    let d = direct[i * dim + j];
                    // The same sums in another order (FFT vs direct quadrature): rounding
                    // only, ~N·ε relative to the largest entry; 1e-12 leaves a margin of 20.
                    for (form, f) in [
                        ("compact", compact[i * dim + j]),
                        ("padded", padded[i * ld + j]),
                    ] {
                        assert!(
                            (f - d).abs() <= 1e-12 * scale,
                            "{name}, nh = {nh}, {form} ({i}, {j}): fast {f} vs direct {d}"
                        );
                    }
                }
            }
        }
    }
}

/// The sweep.csv numbers of a point (magnification where the summary has one).
fn columns(s: &Summary) -> Vec<f64> {
    stickslip::results::write::result_numbers(s, s.magnification.is_some())
}

/// The optimised path (fast padded Jacobian, factorisation reuse, pooled buffers, summary
/// workspace) against the reference path (eq. (27) as written, a fresh Jacobian every step,
/// summaries through the full waveforms), on the paper's case.
#[test]
fn optimised_sweep_gives_the_reference_columns() {
    let (params, settings, range) = problems::paper_case();
    let cfg = SweepConfig {
        params: params.clone(),
        settings,
        range,
        direction: Direction::Auto,
    };
    let mut ev = CpuEvaluator::new(settings.samples, settings.harmonics).sequential();
    let fast = sweep(&mut ev, &cfg).unwrap();
    let mut reference_newton = Newton::new(settings);
    reference_newton.jacobian = JacobianForm::Direct;
    reference_newton.reuse_factorization = false;
    let reference = sweep_with_newton(&mut reference_newton, &mut ev, &cfg).unwrap();
    assert_eq!(fast.points.len(), reference.points.len());
    assert_eq!(
        fast.converged(),
        fast.points.len(),
        "the paper's sweep converges everywhere"
    );
    let mut ws = SummaryWorkspace::new(&settings);
    for (f, r) in fast.points.iter().zip(&reference.points) {
        assert_eq!((f.omega, f.branch), (r.omega, r.branch));
        assert_eq!(
            f.solution.converged(),
            r.solution.converged(),
            "Ω = {}",
            f.omega
        );
        let a = columns(&ws.summary(&params, f.omega, &f.solution.coeffs));
        let b = columns(&Summary::from_waveforms(
            &params,
            &Waveforms::from_coeffs(&params, r.omega, &settings, &r.solution.coeffs),
        ));
        for (k, (x, y)) in a.iter().zip(&b).enumerate() {
            // Both solutions satisfy eq. (30) with ε = 1e-10, so they differ by at most
            // ~cond(J)·ε in the coefficients; the columns are O(1)-Lipschitz in them. 1e-9 is
            // that bound with the paper's well-conditioned J (observed differences ~1e-12).
            assert!(
                (x - y).abs() <= 1e-9,
                "Ω = {}, column {k}: {x} vs {y}",
                f.omega
            );
        }
    }
}

fn assert_same_sweep(a: &SweepResult, b: &SweepResult, what: &str) {
    assert_eq!(a.points.len(), b.points.len(), "{what}");
    assert_eq!(a.starts, b.starts, "{what}");
    for (p, q) in a.points.iter().zip(&b.points) {
        assert_eq!((p.omega, p.branch), (q.omega, q.branch), "{what}");
        assert_eq!(
            p.solution.converged(),
            q.solution.converged(),
            "{what} at Ω = {}",
            p.omega
        );
        let d = p
            .solution
            .coeffs
            .iter()
            .zip(&q.solution.coeffs)
            .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
        // Two converged solves of the same point from different guesses: within the
        // eq. (30) ball of ε = 1e-10 each, times cond(J); 1e-8 bounds that comfortably.
        assert!(
            d <= 1e-8,
            "{what} at Ω = {}: coefficients differ by {d}",
            p.omega
        );
    }
}

/// Runs `cfg` sequentially, then cut as each of `cuts` (segments, coarse stride) on `pool`;
/// checks that every parallel result is the sequential sweep's and that the branch was cut.
/// Returns the segments that had to be redone.
fn parallel_matches_sequential(
    cfg: &SweepConfig,
    pool: &rayon::ThreadPool,
    cuts: &[(usize, usize)],
) -> usize {
    let s = cfg.settings;
    let mut ev = CpuEvaluator::new(s.samples, s.harmonics).sequential();
    let sequential = sweep(&mut ev, cfg).unwrap();
    let mut redone = 0;
    for &(segments, coarse_stride) in cuts {
        let options = SegmentOptions {
            segments,
            coarse_stride,
        };
        let make = || Ok(CpuEvaluator::new(s.samples, s.harmonics).sequential());
        let (parallel, _, report) =
            pool.install(|| parallel_segments_with_work(cfg, options, make, &NoWork).unwrap());
        let what = format!(
            "nh = {}, {:?}, {segments} segments, stride {coarse_stride}",
            s.harmonics, cfg.direction
        );
        assert_same_sweep(&parallel, &sequential, &what);
        // The branch was cut (the cuts may merge a short last piece).
        let per_branch = report.segments / parallel.starts.len();
        assert!((2..=segments).contains(&per_branch), "{what}: {report:?}");
        redone += report.redone;
    }
    redone
}

fn two_threads() -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap()
}

/// Parallel segments give the sequential sweep's points, for the paper's case (one branch
/// down from pure stick) and an up-and-down sweep, with coarse steps of several sizes.
#[test]
fn parallel_segments_agree_with_the_sequential_sweep() {
    let (params, settings, range) = problems::paper_case();
    let pool = two_threads();
    for direction in [Direction::Auto, Direction::Both] {
        let cfg = SweepConfig {
            params: params.clone(),
            settings,
            range,
            direction,
        };
        parallel_matches_sequential(&cfg, &pool, &[(2, 20), (5, 7), (3, 60)]);
    }
    // The plain entry point is the same sweep.
    let cfg = SweepConfig {
        params,
        settings,
        range,
        direction: Direction::Auto,
    };
    let options = SegmentOptions::for_current_pool();
    let make = || Ok(CpuEvaluator::new(settings.samples, settings.harmonics).sequential());
    let plain = pool.install(|| parallel_segments(&cfg, options, make).unwrap());
    let mut ev = CpuEvaluator::new(settings.samples, settings.harmonics).sequential();
    assert_same_sweep(&plain, &sweep(&mut ev, &cfg).unwrap(), "parallel_segments");
}

/// Parallel segments where the response is multi-valued: the hardening Duffing oscillator's
/// jump (γ = 0.1, F = 0.1, ζ = 0.02; the up sweep rides the resonant branch to its fold near
/// Ω = 1.16, the down sweep the other one). Cut anywhere, the segments' scout may find the
/// other branch at a cut; each segment's start is checked against the points the segment
/// before reaches there, so the result is still the sequential sweep's, point by point.
#[test]
fn parallel_segments_follow_the_sequential_branch_through_a_hysteresis() {
    let (params, range) = problems::duffing_jump_case();
    let pool = two_threads();
    // nh = 12: the scout walks a reduced problem (nh = 4); nh = 1: too small to reduce, the
    // scout takes full-size coarse steps.
    let cuts = [(2, 20), (3, 9), (6, 20), (12, 5), (4, 64), (8, 64), (5, 33)];
    let mut redone = 0;
    for settings in [HbmSettings::default(), HbmSettings::new(1, 16).unwrap()] {
        for direction in [Direction::Up, Direction::Down] {
            let cfg = SweepConfig {
                params: params.clone(),
                settings,
                range,
                direction,
            };
            redone += parallel_matches_sequential(&cfg, &pool, &cuts);
        }
    }
    // Some cuts fall where a segment's start is not the solution the sequential sweep reaches
    // (after its failed points at the fold): those segments were redone, and still agree.
    assert!(redone > 0, "the check never fired");
}

/// Per-point work that is much heavier at low Ω than its declared weight (none): the
/// planned cut is out of balance, as when one core is slowed by the host.
struct SlowAtLowOmega {
    below: f64,
}

impl PointWork for SlowAtLowOmega {
    type Workspace = ();
    type Output = f64;
    fn workspace(&self) {}
    fn run(&self, _: &mut (), p: &SweepPoint) -> f64 {
        if p.omega < self.below {
            // Long enough that the slow part outlasts everything else in the sweep even
            // where the tests around it load both cores.
            std::thread::sleep(std::time::Duration::from_micros(1500));
        }
        p.omega
    }
    fn weight(&self) -> f64 {
        0.0
    }
}

/// A worker that is done takes the tail of a segment still running (a scout walks from
/// that segment's last point to the cut, and the check points decide, as at planned cuts):
/// with the slow third of the grid inside one planned segment, tails are taken, and the
/// points and the per-point outputs are still the sequential sweep's, in order. Down from
/// pure stick (the slow points at the end), both ways (at the start of the up branch), and
/// through the Duffing jump.
#[test]
fn idle_workers_take_the_tails_of_slow_segments() {
    let pool = two_threads();
    let (params, settings, range) = problems::paper_case();
    let (duffing, duffing_range) = problems::duffing_jump_case();
    let paper = |direction| SweepConfig {
        params: params.clone(),
        settings,
        range,
        direction,
    };
    let cases = [
        paper(Direction::Auto),
        paper(Direction::Both),
        SweepConfig {
            params: duffing,
            settings,
            range: duffing_range,
            direction: Direction::Up,
        },
    ];
    for cfg in &cases {
        let mut ev = CpuEvaluator::new(settings.samples, settings.harmonics).sequential();
        let sequential = sweep(&mut ev, cfg).unwrap();
        let (lo, hi) = (cfg.range.start, cfg.range.stop);
        let work = SlowAtLowOmega {
            below: lo + (hi - lo) / 3.0,
        };
        let make = || Ok(CpuEvaluator::new(settings.samples, settings.harmonics).sequential());
        let options = SegmentOptions {
            segments: 2,
            coarse_stride: 20,
        };
        let (parallel, outputs, report) =
            pool.install(|| parallel_segments_with_work(cfg, options, make, &work).unwrap());
        let what = format!("{:?} over {lo}..{hi}", cfg.params.system);
        assert_same_sweep(&parallel, &sequential, &what);
        let omegas: Vec<f64> = sequential.points.iter().map(|p| p.omega).collect();
        assert_eq!(outputs, omegas, "{what}: the outputs in the points' order");
        assert!(report.stolen >= 1, "{what}: no tail was taken: {report:?}");
    }
}

/// The atlas of `bench` (c) (the atlas engine on the CPU backend, lanes dealt to threads)
/// solves what per-lane sequential sweeps solve.
#[test]
fn bench_atlas_converges_where_sequential_lanes_do() {
    let (params, settings, _) = problems::paper_case();
    let cfg = SweepConfig {
        params: params.clone(),
        settings,
        range: OmegaRange::new(0.2, 1.0, 0.01).unwrap(),
        direction: Direction::Auto,
    };
    let vary = problems::atlas_tm(5);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    let atlas = pool.install(|| problems::atlas_run(&cfg, vary.clone()));
    let mut expected = 0;
    for &tm in &vary.values() {
        let lane = SweepConfig {
            params: Params {
                tm,
                ..params.clone()
            },
            ..cfg
        };
        let mut ev = CpuEvaluator::new(settings.samples, settings.harmonics).sequential();
        expected += sweep(&mut ev, &lane).unwrap().converged();
    }
    assert_eq!(atlas.cells, 5 * cfg.range.points().len());
    assert_eq!(atlas.converged, expected);
    // Every cell was a Newton solve (plus starts and retries), counted through the engine.
    assert!(atlas.newton.points >= atlas.cells, "{:?}", atlas.newton);
}

/// `sweep --strategy segments` writes the sequential sweep's sweep.csv (the same rows, the
/// same columns to the Newton tolerance), and refuses a GPU backend and arclength
/// continuation before it writes anything, naming the field.
#[test]
fn cli_segments_strategy_writes_the_sequential_sweep() {
    use stickslip::results::write::Table;
    let dirs: Vec<_> = ["sequential", "segments"]
        .iter()
        .map(|s| problems::scratch_dir("perf", &format!("cli-{s}")))
        .collect();
    for (dir, strategy) in dirs.iter().zip(["sequential", "segments"]) {
        let o = problems::stickslip()
            .args(["sweep", "--omega", "0.3:0.8:0.005", "--no-plots", "--quiet"])
            .args(["--no-stability", "--strategy", strategy, "--out"])
            .arg(dir)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    // How the cuts went, beside the sweep: the segments and their Newton work.
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dirs[1].join("segments.json")).unwrap())
            .unwrap();
    assert!(report["threads"].as_u64().unwrap() >= 1, "{report}");
    assert!(report["segments"].as_u64().unwrap() >= 1, "{report}");
    assert!(
        report["stats"]["points"].as_u64().unwrap() >= 101,
        "{report}"
    );
    for key in ["stolen", "redone"] {
        assert!(report[key].is_u64(), "{key}: {report}");
    }
    let a = Table::read(&dirs[0].join("sweep.csv")).unwrap();
    let b = Table::read(&dirs[1].join("sweep.csv")).unwrap();
    assert_eq!(a.header, b.header);
    assert_eq!(a.rows.len(), b.rows.len());
    for column in ["direction", "converged"] {
        let k = a.column(column).unwrap();
        let same = a.rows.iter().zip(&b.rows).all(|(p, q)| p[k] == q[k]);
        assert!(same, "{column} differs");
    }
    for column in ["omega", "d2_rms", "d1p_max", "d2_amp_1"] {
        let (x, y) = (a.f64_column(column).unwrap(), b.f64_column(column).unwrap());
        for (i, (p, q)) in x.iter().zip(&y).enumerate() {
            // Two converged solves of one point (eq. 30, ε = 1e-10), columns O(1)-Lipschitz
            // in the coefficients: 1e-8 bounds their difference (as in the library test).
            assert!((p - q).abs() <= 1e-8, "row {i}, {column}: {p} vs {q}");
        }
    }
    for (extra, field) in [
        (vec!["--backend", "gpu"], "backend"),
        (vec!["--continuation", "arclength"], "strategy"),
    ] {
        let dir = problems::scratch_dir("perf", &format!("cli-refused-{field}"));
        let o = problems::stickslip()
            .args([
                "sweep",
                "--omega",
                "0.3:0.8:0.005",
                "--quiet",
                "--strategy",
                "segments",
            ])
            .args(extra)
            .arg("--out")
            .arg(&dir)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{field}: accepted");
        assert!(err.contains(field) && err.contains("segments"), "{err}");
        assert!(!dir.exists(), "{field}: wrote {}", dir.display());
    }
    for d in dirs {
        std::fs::remove_dir_all(&d).unwrap();
    }
}
