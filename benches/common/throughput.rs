//! Evaluator throughput, CPU twin against the WGSL kernel, and the split of a GPU batch.
//! The `bench` command and `benches/gpu_evaluator.rs` call [`throughput`].

use rayon::prelude::*;
use serde::Serialize;
use std::time::Instant;
use stickslip::error::Result;
use stickslip::eval::cpu::CpuEvaluator;
use stickslip::eval::gpu::GpuEvaluator;
use stickslip::eval::{Batch, Evaluation, Evaluator, Point};
use stickslip::hbm::aft::Aft;
use stickslip::model::Operators;
use stickslip::newton::{AssemblyScratch, Newton};
use stickslip::params::{HbmSettings, Params};

/// One batch size. Times are medians over repeats, in milliseconds per batch.
#[derive(Debug, Clone, Serialize)]
pub struct Row {
    /// Points per batch.
    pub batch: usize,
    /// nh of the workload.
    pub harmonics: usize,
    /// N of the workload.
    pub samples: usize,
    /// How many timed runs the CPU evaluation's median is over.
    pub repeats: usize,
    /// The CPU twin (f64, rayon over all host threads), one evaluation of the batch.
    pub cpu_eval_ms: f64,
    /// Points per second of the CPU twin, from `cpu_eval_ms`.
    pub cpu_points_per_s: f64,
    /// The WGSL kernel, one evaluation end to end (pack, upload, kernel, readback, unpack).
    pub gpu_eval_ms: Option<f64>,
    /// Points per second of the WGSL kernel, from `gpu_eval_ms`.
    pub gpu_points_per_s: Option<f64>,
    /// The same batch with waits between phases (profiling on): host packing f64 → f32,
    /// upload, kernel, readback (copy + map), unpacking f32 → f64. This is the packing.
    pub gpu_pack_ms: Option<f64>,
    /// The upload of the packed buffers.
    pub gpu_upload_ms: Option<f64>,
    /// The kernel.
    pub gpu_compute_ms: Option<f64>,
    /// The readback (copy + map).
    pub gpu_readback_ms: Option<f64>,
    /// The unpacking f32 → f64.
    pub gpu_unpack_ms: Option<f64>,
    /// The host's part of a Newton iteration on the batch: friction Jacobian from the slopes
    /// (FFT + fast form), assembly of J and its LU solve, on all host threads.
    pub host_assembly_solve_ms: f64,
    /// One Newton round on the CPU backend: evaluation, then assembly + solves.
    pub cpu_round_ms: f64,
    /// One Newton round with the GPU evaluator, evaluation then host work, one after the other.
    pub gpu_round_sequential_ms: Option<f64>,
    /// The same, double-buffered in two halves: the device evaluates half 2 while the host
    /// assembles and solves half 1 ([`GpuEvaluator::evaluate_overlapped`]).
    pub gpu_round_overlapped_ms: Option<f64>,
    /// The adapter that ran the GPU fields: name, graphics API and driver.
    pub adapter: Option<String>,
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

/// Times `f` until about `budget_s` has passed (at least 3, at most 50 runs); the median in ms.
fn time_ms(budget_s: f64, mut f: impl FnMut() -> Result<()>) -> Result<(f64, usize)> {
    f()?; // warm-up: pipelines, buffers, thread pools
    let mut times = Vec::new();
    let start = Instant::now();
    while times.len() < 3 || (times.len() < 50 && start.elapsed().as_secs_f64() < budget_s) {
        let t = Instant::now();
        f()?;
        times.push(t.elapsed().as_secs_f64() * 1e3);
    }
    let n = times.len();
    Ok((median(times), n))
}

/// A realistic batch: converged solutions of the paper's case at 64 frequencies across
/// 0.12..1.0 (with σ and T_m varied), perturbed, tiled to `n` points: the points, their
/// operators and the `n` rows of coefficients. Errs when the CPU solve of the base fails.
pub fn workload(
    n: usize,
    settings: &HbmSettings,
) -> Result<(Vec<Point>, Vec<Operators>, Vec<f64>)> {
    let dim = settings.n_coeffs();
    let base: Vec<Point> = (0..64)
        .map(|i| {
            let params = Params {
                tm: 0.3 + 0.004 * i as f64,
                sigma: 40.0 + (i % 5) as f64 * 5.0,
                ..Params::default()
            };
            Point {
                omega: 0.12 + 0.88 * i as f64 / 63.0,
                params,
            }
        })
        .collect();
    let mut cpu = CpuEvaluator::new(settings.samples, settings.harmonics);
    let sols = Newton::new(*settings).solve(&mut cpu, &base, &vec![0.0; base.len() * dim])?;
    let mut points = Vec::with_capacity(n);
    let mut coeffs = Vec::with_capacity(n * dim);
    for i in 0..n {
        let j = i % base.len();
        points.push(base[j].clone());
        let pert = 1.0 + 1e-3 * ((i / base.len()) % 7) as f64;
        coeffs.extend(sols[j].coeffs.iter().map(|x| x * pert));
    }
    let ops = points
        .iter()
        .map(|p| Operators::new(&p.params, p.omega, settings))
        .collect();
    Ok((points, ops, coeffs))
}

/// Points per second of the CPU twin and of the WGSL kernel on the best adapter (software
/// ones included), at each batch size, with the split of a GPU batch and the host's
/// assembly + solve time. GPU fields are `None` where no adapter exists.
/// `budget_s` bounds the time spent per measurement (median over the runs that fit).
pub fn throughput(
    batch_sizes: &[usize],
    settings: &HbmSettings,
    budget_s: f64,
) -> Result<Vec<Row>> {
    let mut gpu = GpuEvaluator::best(true)?;
    let mut cpu = CpuEvaluator::new(settings.samples, settings.harmonics);
    let aft = Aft::new(settings.samples);
    let (dim, ns) = (settings.n_coeffs(), settings.samples);
    let mut rows = Vec::new();
    for &n in batch_sizes {
        let (points, ops, coeffs) = workload(n, settings)?;
        let batch = Batch {
            settings,
            points: &points,
            ops: &ops,
            coeffs: &coeffs,
        };
        let mut out = Evaluation::default();
        let (cpu_ms, repeats) = time_ms(budget_s, || cpu.evaluate(&batch, &mut out))?;
        // Host part of one Newton iteration, from the slopes and residues in `ev`.
        let host = |range: std::ops::Range<usize>, ev: &Evaluation| {
            let work = |ws: &mut (AssemblyScratch, Vec<f64>), i: usize| {
                let (scratch, dir) = ws;
                scratch.newton_step(
                    &aft,
                    &ops[i],
                    &ev.slopes[i * ns..(i + 1) * ns],
                    &ev.residues[i * dim..(i + 1) * dim],
                    dir,
                );
            };
            if range.len() < 8 {
                let mut ws = (
                    AssemblyScratch::new(&aft, settings.harmonics),
                    vec![0.0; dim],
                );
                range.for_each(|i| work(&mut ws, i));
            } else {
                range.into_par_iter().for_each_init(
                    || {
                        (
                            AssemblyScratch::new(&aft, settings.harmonics),
                            vec![0.0; dim],
                        )
                    },
                    work,
                );
            }
        };
        let (host_ms, _) = time_ms(budget_s, || {
            host(0..n, &out);
            Ok(())
        })?;
        let (cpu_round_ms, _) = time_ms(budget_s, || {
            cpu.evaluate(&batch, &mut out)?;
            host(0..n, &out);
            Ok(())
        })?;
        let mut row = Row {
            batch: n,
            harmonics: settings.harmonics,
            samples: settings.samples,
            repeats,
            cpu_eval_ms: cpu_ms,
            cpu_points_per_s: n as f64 / (cpu_ms * 1e-3),
            gpu_eval_ms: None,
            gpu_points_per_s: None,
            gpu_pack_ms: None,
            gpu_upload_ms: None,
            gpu_compute_ms: None,
            gpu_readback_ms: None,
            gpu_unpack_ms: None,
            host_assembly_solve_ms: host_ms,
            cpu_round_ms,
            gpu_round_sequential_ms: None,
            gpu_round_overlapped_ms: None,
            adapter: None,
        };
        if let Some(g) = gpu.as_mut() {
            let mut gout = Evaluation::default();
            g.set_profiling(false);
            let (gms, _) = time_ms(budget_s, || g.evaluate(&batch, &mut gout))?;
            g.set_profiling(true);
            let mut splits: Vec<stickslip::eval::gpu::GpuTimings> = Vec::new();
            g.take_timings();
            time_ms(budget_s, || {
                g.evaluate(&batch, &mut gout)?;
                splits.push(g.take_timings());
                Ok(())
            })?;
            g.set_profiling(false);
            let (seq, _) = time_ms(budget_s, || {
                g.evaluate(&batch, &mut gout)?;
                host(0..n, &gout);
                Ok(())
            })?;
            let (ovl, _) = time_ms(budget_s, || {
                g.evaluate_overlapped(&batch, 2, &mut gout, host)
            })?;
            row.gpu_round_sequential_ms = Some(seq);
            row.gpu_round_overlapped_ms = Some(ovl);
            let med = |f: fn(&stickslip::eval::gpu::GpuTimings) -> f64| {
                Some(median(splits.iter().map(|t| f(t) * 1e3).collect()))
            };
            row.gpu_eval_ms = Some(gms);
            row.gpu_points_per_s = Some(n as f64 / (gms * 1e-3));
            row.gpu_pack_ms = med(|t| t.pack);
            row.gpu_upload_ms = med(|t| t.upload);
            row.gpu_compute_ms = med(|t| t.compute);
            row.gpu_readback_ms = med(|t| t.readback);
            row.gpu_unpack_ms = med(|t| t.unpack);
            let info = g.adapter_info();
            row.adapter = Some(format!(
                "{} ({:?}, {})",
                info.name, info.backend, info.driver
            ));
        }
        rows.push(row);
    }
    Ok(rows)
}
