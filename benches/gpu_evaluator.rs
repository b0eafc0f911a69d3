//! Evaluator throughput: the CPU twin against the WGSL kernel (on whatever adapter exists,
//! lavapipe included), at batch sizes 1, 64, 1024 and 16384, with the split of a GPU batch
//! (pack, upload, kernel, readback, unpack) and the host's assembly + LU solves.
//!
//! A plain timing bench (medians over repeats), not criterion: the unit is a whole batch, and
//! the measurement is `common/throughput.rs` (benchmark code, not the library's API). Run: `cargo bench --bench gpu_evaluator` (env `STICKSLIP_BENCH_NH`,
//! `STICKSLIP_BENCH_N`, `STICKSLIP_BENCH_SIZES=1,64,1024,16384` to change the workload).

#[cfg(feature = "gpu")]
#[path = "common/throughput.rs"]
mod throughput;

fn main() {
    #[cfg(feature = "gpu")]
    {
        let env = |k: &str, d: usize| {
            std::env::var(k)
                .ok()
                .and_then(|v| v.parse().ok())
                .unwrap_or(d)
        };
        let settings = stickslip::HbmSettings::new(
            env("STICKSLIP_BENCH_NH", 12),
            env("STICKSLIP_BENCH_N", 256),
        )
        .expect("valid nh and N");
        let sizes: Vec<usize> = std::env::var("STICKSLIP_BENCH_SIZES")
            .ok()
            .map(|s| s.split(',').filter_map(|x| x.trim().parse().ok()).collect())
            .unwrap_or_else(|| vec![1, 64, 1024, 16384]);
        let rows = throughput::throughput(&sizes, &settings, 1.0).expect("throughput bench");
        println!(
            "machine: {} ({} threads)",
            stickslip::eval::cpu_model(),
            rayon::current_num_threads()
        );
        if let Some(a) = rows.first().and_then(|r| r.adapter.clone()) {
            println!("adapter: {a}");
        } else {
            println!("adapter: none (GPU columns empty)");
        }
        println!(
            "nh = {}, N = {}; times are medians in ms per batch",
            settings.harmonics, settings.samples
        );
        println!(
            "{:>7} {:>12} {:>12} {:>10} {:>10} | {:>8} {:>8} {:>9} {:>9} {:>8} | {:>10}",
            "batch",
            "cpu pts/s",
            "gpu pts/s",
            "cpu ms",
            "gpu ms",
            "pack",
            "upload",
            "kernel",
            "readback",
            "unpack",
            "host asm+LU"
        );
        let o = |x: Option<f64>| x.map(|v| format!("{v:.3}")).unwrap_or_else(|| "-".into());
        for r in &rows {
            println!(
                "{:>7} {:>12.0} {:>12} {:>10.3} {:>10} | {:>8} {:>8} {:>9} {:>9} {:>8} | {:>10.3}",
                r.batch,
                r.cpu_points_per_s,
                r.gpu_points_per_s
                    .map(|v| format!("{v:.0}"))
                    .unwrap_or_else(|| "-".into()),
                r.cpu_eval_ms,
                o(r.gpu_eval_ms),
                o(r.gpu_pack_ms),
                o(r.gpu_upload_ms),
                o(r.gpu_compute_ms),
                o(r.gpu_readback_ms),
                o(r.gpu_unpack_ms),
                r.host_assembly_solve_ms
            );
        }
        println!();
        println!("one Newton round (evaluation + host assembly and LU solves), ms per batch:");
        println!(
            "{:>7} {:>11} {:>11} {:>14} {:>14} {:>12}",
            "batch", "host only", "cpu round", "gpu sequential", "gpu overlapped", "vs host bound"
        );
        for r in &rows {
            println!(
                "{:>7} {:>11.3} {:>11.3} {:>14} {:>14} {:>12}",
                r.batch,
                r.host_assembly_solve_ms,
                r.cpu_round_ms,
                o(r.gpu_round_sequential_ms),
                o(r.gpu_round_overlapped_ms),
                r.gpu_round_overlapped_ms
                    .map(|v| format!("{:.0} %", 100.0 * r.host_assembly_solve_ms / v))
                    .unwrap_or_else(|| "-".into())
            );
        }
        if std::env::var("STICKSLIP_BENCH_JSON").is_ok() {
            println!("{}", serde_json::to_string_pretty(&rows).expect("json"));
        }
    }
    #[cfg(not(feature = "gpu"))]
    println!("built without the gpu feature: nothing to measure");
}
