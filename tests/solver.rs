//! The solver's policy (where a point is solved, when a device solution is polished), the
//! observer of long computations, and an atlas into a caller's own sink: what a Rust caller
//! of the library relies on besides the numbers.

mod problems;

use std::ops::ControlFlow;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Mutex;
use stickslip::eval::{BackendInfo, Batch, Evaluation, Point};
use stickslip::integrate::{
    steady_state, steady_state_observed, Initial, IntegrationSettings, Method,
};
use stickslip::newton::{Newton, Solution};
use stickslip::observe::{Observer, Task};
use stickslip::results::atlas_files::write_atlas;
use stickslip::results::write::Table;
use stickslip::solver::{CorrectorPass, SinglePoints, Solver, DEVICE_TOL, POLISH_MAX_STEPS};
use stickslip::sweep::atlas::{
    run_atlas, AtlasConfig, AtlasCounts, AtlasOutcome, AtlasSink, AtlasTally, AtlasTimings,
    LaneGroup, StoreTimes, Vary,
};
use stickslip::sweep::Direction;
use stickslip::{CpuEvaluator, Evaluator, HbmSettings, OmegaRange, Params};

/// The CPU twin with its residues and slopes rounded to f32, as a device returns them.
struct SinglePrecision(CpuEvaluator);

impl Evaluator for SinglePrecision {
    fn info(&self) -> BackendInfo {
        self.0.info()
    }
    fn evaluate(&mut self, batch: &Batch, out: &mut Evaluation) -> stickslip::Result<()> {
        self.0.evaluate(batch, out)?;
        for x in out.residues.iter_mut().chain(out.slopes.iter_mut()) {
            *x = *x as f32 as f64;
        }
        Ok(())
    }
    fn needs_polish(&self) -> bool {
        true
    }
}

fn points(settings: &HbmSettings) -> (Vec<Point>, Vec<f64>) {
    let pts: Vec<Point> = (0..6)
        .map(|i| Point {
            omega: 0.6 + 0.05 * i as f64,
            params: Params::default(),
        })
        .collect();
    let zeros = vec![0.0; pts.len() * settings.n_coeffs()];
    (pts, zeros)
}

#[test]
fn an_f64_solver_is_plain_newton() {
    let settings = HbmSettings::default();
    let (pts, zeros) = points(&settings);
    let reference = Newton::new(settings)
        .solve(&mut CpuEvaluator::new(256, 12), &pts, &zeros)
        .unwrap();
    let mut solver = Solver::cpu(settings);
    assert!(!solver.polishes());
    // Bitwise: the same Newton on the same evaluator.
    assert_eq!(solver.solve_batch(&pts, &zeros).unwrap(), reference);
    let one = solver
        .solve_one(&pts[2].params, pts[2].omega, &zeros[..settings.n_coeffs()])
        .unwrap();
    assert_eq!(one, reference[2]);
    assert!(reference.iter().all(|s| s.device_residual.is_none()));
}

#[test]
fn a_single_precision_solver_polishes_every_point_in_f64() {
    let settings = HbmSettings::default();
    let (pts, zeros) = points(&settings);
    let mut solver = Solver::new(
        Box::new(SinglePrecision(CpuEvaluator::new(256, 12))),
        settings,
    );
    assert!(solver.polishes());
    let polished = solver.solve_batch_polished(&pts, &zeros).unwrap();
    for p in &polished {
        // Converged means both criteria of eq. (30) hold in f64 after the polish, although the
        // device stopped at DEVICE_TOL; the polish takes at most POLISH_MAX_STEPS.
        assert!(p.converged(), "{p:?}");
        assert!(p.polish_iterations >= 1 && p.polish_iterations <= POLISH_MAX_STEPS);
        assert_eq!(p.solution.device_residual, Some(p.device_residual));
    }
    // The same points solved in f64 throughout: one solution, to Newton's tolerance. Both stop
    // at ‖Δa‖ ≤ tol·(1 + ‖a‖) (tol = 1e-10), so 1e-8·(1 + ‖a‖) is far above that floor and far
    // below the distance between branches.
    let exact = Newton::new(settings)
        .solve(&mut CpuEvaluator::new(256, 12), &pts, &zeros)
        .unwrap();
    for (p, e) in polished.iter().zip(&exact) {
        let scale = 1.0 + e.coeffs.iter().map(|x| x * x).sum::<f64>().sqrt();
        let dist = p
            .solution
            .coeffs
            .iter()
            .zip(&e.coeffs)
            .map(|(a, b)| (a - b) * (a - b))
            .sum::<f64>()
            .sqrt();
        assert!(dist <= 1e-8 * scale, "{dist}");
    }
}

#[test]
fn single_points_go_where_the_strategy_says() {
    let settings = HbmSettings::default();
    let (pts, zeros) = points(&settings);
    let guess = &zeros[..settings.n_coeffs()];
    let (p, w) = (pts[1].params.clone(), pts[1].omega);
    let mut solver = Solver::new(
        Box::new(SinglePrecision(CpuEvaluator::new(256, 12))),
        settings,
    );
    // On the evaluator: a device solve, polished (the device's residual is kept).
    let on_device = solver.solve_one(&p, w, guess).unwrap();
    assert!(on_device.converged() && on_device.device_residual.is_some());
    // On the host: the f64 twin alone, exactly the CPU solver's solution.
    solver.set_single_points(SinglePoints::OnHost);
    let on_host = solver.solve_one(&p, w, guess).unwrap();
    let cpu = Solver::cpu(settings).solve_one(&p, w, guess).unwrap();
    assert_eq!(on_host, cpu);
}

#[test]
fn a_corrector_runs_once_in_f64_and_twice_on_a_device() {
    let settings = HbmSettings::default();
    let mut passes = Vec::new();
    Solver::cpu(settings)
        .correct(|_, pass| {
            passes.push(pass);
            Ok(1)
        })
        .unwrap();
    assert_eq!(passes, [CorrectorPass::Exact { tol: settings.tol }]);
    passes.clear();
    let mut device = Solver::new(
        Box::new(SinglePrecision(CpuEvaluator::new(256, 12))),
        settings,
    );
    let batches = device
        .correct(|ev, pass| {
            // The polish pass runs on the f64 twin, the device pass on the device.
            assert_eq!(
                ev.needs_polish(),
                matches!(pass, CorrectorPass::Device { .. })
            );
            passes.push(pass);
            Ok(2)
        })
        .unwrap();
    assert_eq!(batches, 4);
    assert_eq!(
        passes,
        [
            CorrectorPass::Device {
                tol: settings.tol.max(DEVICE_TOL)
            },
            CorrectorPass::Polish {
                tol: settings.tol,
                extra_iterations: POLISH_MAX_STEPS
            }
        ]
    );
}

/// Counts what an observer is told.
#[derive(Default)]
struct Counting {
    tasks: Mutex<Vec<Task>>,
    units: AtomicU64,
    finished: AtomicU64,
}

impl Observer for Counting {
    fn start(&self, task: &Task) {
        self.tasks.lock().unwrap().push(task.clone());
    }
    fn advance(&self, units: u64, _message: &str) {
        self.units.fetch_add(units, Ordering::Relaxed);
    }
    fn finish(&self) {
        self.finished.fetch_add(1, Ordering::Relaxed);
    }
}

#[test]
fn a_steady_state_reports_each_period_and_the_same_result_as_silent() {
    let (params, settings, _) = problems::paper_case();
    let cfg = IntegrationSettings {
        progress: true,
        ..IntegrationSettings::default()
    };
    let observer = Counting::default();
    let observed = steady_state_observed(
        &params,
        0.5,
        &settings,
        Method::Smooth,
        &Initial::Rest,
        &cfg,
        &observer,
    )
    .unwrap();
    let silent = steady_state(
        &params,
        0.5,
        &settings,
        Method::Smooth,
        &Initial::Rest,
        &cfg,
    )
    .unwrap();
    let tasks = observer.tasks.lock().unwrap();
    assert_eq!(tasks.len(), 1);
    assert_eq!(tasks[0].unit, "period");
    assert_eq!(tasks[0].total, cfg.max_periods as u64);
    // One unit per period integrated, then the end.
    assert_eq!(
        observer.units.load(Ordering::Relaxed),
        observed.periods as u64
    );
    assert_eq!(observer.finished.load(Ordering::Relaxed), 1);
    // Observing changes nothing of the computation.
    assert_eq!(observed.periods, silent.periods);
    assert_eq!(observed.summary, silent.summary);
}

/// An atlas kept in memory: what a caller with its own storage would write.
#[derive(Default)]
struct Memory {
    rows: Vec<(f64, f64, Solution)>,
    groups: usize,
    finished: bool,
    counts: Option<AtlasCounts>,
}

impl AtlasSink for Memory {
    fn open(&mut self, _cfg: &AtlasConfig) -> stickslip::Result<AtlasTally> {
        Ok(AtlasTally::default())
    }
    fn store(&mut self, group: &LaneGroup, tally: &AtlasTally) -> stickslip::Result<StoreTimes> {
        self.groups += 1;
        for (values, cells) in group.values.iter().zip(&group.solutions) {
            for (w, cell) in group.omega.iter().zip(cells.iter()) {
                self.rows
                    .push((*w, values[0], cell.clone().expect("every cell is solved")));
            }
        }
        assert_eq!(tally.lanes_written, group.first_lane + group.values.len());
        Ok(StoreTimes::default())
    }
    fn finish(&mut self) -> stickslip::Result<()> {
        self.finished = true;
        Ok(())
    }
    fn report(
        &mut self,
        counts: &AtlasCounts,
        _timings: &AtlasTimings,
        _backend: BackendInfo,
    ) -> stickslip::Result<()> {
        self.counts = Some(counts.clone());
        Ok(())
    }
}

#[test]
fn an_atlas_into_a_callers_sink_holds_the_cells_the_files_hold() {
    let dir = problems::scratch_dir("solver", "atlas-sink");
    let cfg = AtlasConfig {
        params: Params::default(),
        settings: HbmSettings::default(),
        omega: OmegaRange::new(0.3, 1.0, 0.05).unwrap(),
        direction: Direction::Auto,
        vary: vec![Vary {
            name: "tm".into(),
            start: 0.2,
            stop: 0.6,
            step: 0.2,
        }],
        out_dir: dir.clone(),
        resume: false,
        group_lanes: Some(2),
        shard: None,
        stability: false,
    };
    let go = &mut |_| ControlFlow::Continue(());
    let mut memory = Memory::default();
    let outcome = run_atlas(&mut Solver::cpu(cfg.settings), &cfg, &mut memory, go).unwrap();
    let AtlasOutcome::Finished { counts, .. } = outcome else {
        panic!("not interrupted")
    };
    assert!(memory.finished);
    assert_eq!(memory.groups, 2); // 3 lanes in groups of 2
    assert_eq!(memory.counts.as_ref(), Some(&counts));
    assert_eq!(memory.rows.len(), counts.cells);
    write_atlas(&mut Solver::cpu(cfg.settings), &cfg, go).unwrap();
    let table = Table::read(&dir.join("atlas.csv")).unwrap();
    let omega = table.f64_column("omega").unwrap();
    let tm = table.f64_column("tm").unwrap();
    let iterations = table.f64_column("iterations").unwrap();
    assert_eq!(omega.len(), memory.rows.len());
    // The same cells in the same order: lane by lane, Ω ascending.
    for (k, (w, value, sol)) in memory.rows.iter().enumerate() {
        assert_eq!((omega[k], tm[k]), (*w, *value));
        assert_eq!(iterations[k], sol.iterations as f64);
    }
    let _ = std::fs::remove_dir_all(&dir);
}
