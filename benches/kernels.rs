//! Criterion benches of the hot kernels at the paper's sizes (nh = 12, N = 256): AFT, the
//! friction law at the samples, the Jacobian assembly (fast form), the LU factor + solve and
//! one full Newton step (residue + Jacobian + solve), the sweep.csv columns of one point and
//! the monodromy matrix of one point.
//! Short by design; `stickslip bench` runs
//! the end-to-end workloads.

use criterion::{criterion_group, criterion_main, BatchSize, Criterion};
use std::hint::black_box;
use std::time::Duration;
use stickslip::eval::cpu::{residue, ResidueScratch};
use stickslip::hbm::aft::Aft;
use stickslip::hbm::jacobian::{jacobian_direct, jacobian_fast_strided, jacobian_scratch_len};
use stickslip::linalg::{lu_factor_strided, lu_solve_strided, padded_stride};
use stickslip::model::Operators;
use stickslip::newton::AssemblyScratch;
use stickslip::results::summary::SummaryWorkspace;
use stickslip::{HbmSettings, Params};

struct Case {
    settings: HbmSettings,
    ops: Operators,
    aft: Aft,
    coeffs: Vec<f64>,
    v: Vec<f64>,
    slopes: Vec<f64>,
    residue: Vec<f64>,
}

fn case() -> Case {
    let settings = HbmSettings::default();
    let params = Params::default();
    let omega = 0.3;
    let ops = Operators::new(&params, omega, &settings);
    let aft = Aft::new(settings.samples);
    let dim = settings.n_coeffs();
    // A smooth, slipping waveform of the size of the paper's solutions.
    let coeffs: Vec<f64> = (0..dim)
        .map(|i| 0.3 * (1.0 + i as f64).sin() / (1 + i / 2) as f64)
        .collect();
    let mut ws = ResidueScratch::new(&aft, settings.harmonics);
    let mut r = vec![0.0; dim];
    let mut g = vec![0.0; settings.samples];
    residue(&ops, &aft, &coeffs, &mut ws, &mut r, &mut g);
    let mut v = vec![0.0; settings.samples];
    let mut aws = aft.scratch();
    aft.synthesize(&coeffs, &mut v, &mut aws);
    Case {
        settings,
        ops,
        aft,
        coeffs,
        v,
        slopes: g,
        residue: r,
    }
}

fn kernels(c: &mut Criterion) {
    let k = case();
    let (n, nh) = (k.settings.samples, k.settings.harmonics);
    let dim = k.settings.n_coeffs();
    let ld = padded_stride(dim);
    let mut aws = k.aft.scratch();
    let mut x = vec![0.0; n];
    let mut coeffs = vec![0.0; dim];

    c.bench_function("aft synthesize (N = 256, nh = 12)", |b| {
        b.iter(|| k.aft.synthesize(black_box(&k.coeffs), &mut x, &mut aws))
    });
    c.bench_function("aft analyze (N = 256, nh = 12)", |b| {
        b.iter(|| k.aft.analyze(black_box(&k.v), &mut coeffs, &mut aws))
    });
    let (mut f, mut g) = (vec![0.0; n], vec![0.0; n]);
    c.bench_function("friction tanh f and df/dv, 256 samples", |b| {
        b.iter(|| k.ops.laws[0].eval_slice(black_box(&k.v), &mut f, &mut g))
    });
    let mut gh = vec![0.0; 4 * nh + 1];
    k.aft.analyze(&k.slopes, &mut gh, &mut aws);
    let mut tab = vec![0.0; jacobian_scratch_len(nh)];
    let mut jac = vec![0.0; dim * ld];
    c.bench_function("jacobian fast form (FFT of slopes + assembly)", |b| {
        b.iter(|| {
            k.aft.analyze(black_box(&k.slopes), &mut gh, &mut aws);
            jacobian_fast_strided(&k.ops, &gh, &mut tab, &mut jac, ld)
        })
    });
    c.bench_function("jacobian eq. (27) as written (dense)", |b| {
        b.iter(|| jacobian_direct(&k.ops, black_box(&k.slopes)))
    });
    jacobian_fast_strided(&k.ops, &gh, &mut tab, &mut jac, ld);
    let mut piv = vec![0; dim];
    let mut dx = vec![0.0; dim];
    c.bench_function("lu factor + solve (25 x 25)", |b| {
        b.iter_batched_ref(
            || jac.clone(),
            |m| {
                assert!(lu_factor_strided(m, dim, ld, &mut piv));
                lu_solve_strided(m, dim, ld, &piv, black_box(&k.residue), &mut dx);
            },
            BatchSize::SmallInput,
        )
    });
    let mut sws = SummaryWorkspace::new(&k.settings);
    let params = Params::default();
    c.bench_function(
        "sweep.csv columns of one point (syntheses, law, projection)",
        |b| b.iter(|| sws.summary(&params, 0.3, black_box(&k.coeffs))),
    );
    // The monodromy matrix of a stick-slip point (the stability columns' costliest path),
    // 4096 RK4 steps over the period.
    c.bench_function("monodromy matrix, 3 states, 4096 RK4 steps", |b| {
        b.iter(|| {
            stickslip::stability::monodromy::monodromy_matrix(
                &params,
                0.3,
                &k.settings,
                black_box(&k.coeffs),
                4096,
            )
            .unwrap()
        })
    });
    let mut rws = ResidueScratch::new(&k.aft, nh);
    let mut asm = AssemblyScratch::new(&k.aft, nh);
    let (mut r, mut s) = (vec![0.0; dim], vec![0.0; n]);
    c.bench_function("newton step (residue + jacobian + LU solve)", |b| {
        b.iter(|| {
            residue(
                &k.ops,
                &k.aft,
                black_box(&k.coeffs),
                &mut rws,
                &mut r,
                &mut s,
            );
            assert!(asm.newton_step(&k.aft, &k.ops, &s, &r, &mut dx));
        })
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .sample_size(20)
        .warm_up_time(Duration::from_millis(300))
        .measurement_time(Duration::from_secs(1));
    targets = kernels
}
criterion_main!(benches);
