//! The WGSL kernel against its CPU twin, on the same batches, for every model and both
//! friction laws; full Newton solves on the device, polished in f64, against CPU solves.
//!
//! Without an adapter these tests print a notice and pass; with `STICKSLIP_REQUIRE_GPU=1` they
//! fail instead (CI installs Mesa's lavapipe, so that the WGSL really runs there).

#![cfg(feature = "gpu")]

use stickslip::eval::backend::{self, BackendKind, Fallback};
use stickslip::eval::gpu::{GpuEvaluator, MAX_SAMPLES};
use stickslip::eval::{Batch, Evaluation, Evaluator, Point};
use stickslip::model::Operators;
use stickslip::{CpuEvaluator, FrictionKind, HbmSettings, Newton, Params, System};

/// Printed past libtest's capture (which takes only the print macros), so a skip is visible in
/// a plain `cargo test`.
fn notice(msg: &str) {
    use std::io::Write;
    let _ = writeln!(std::io::stderr(), "notice: {msg}");
}

fn gpu() -> Option<GpuEvaluator> {
    let required = std::env::var("STICKSLIP_REQUIRE_GPU").is_ok_and(|v| v == "1");
    match GpuEvaluator::best(true) {
        Ok(Some(g)) => Some(g),
        Ok(None) if !required => {
            notice(
                "no wgpu adapter found, GPU test skipped \
                 (install libvulkan1 mesa-vulkan-drivers; STICKSLIP_REQUIRE_GPU=1 makes this fail)",
            );
            None
        }
        Ok(None) => panic!("STICKSLIP_REQUIRE_GPU=1 but no wgpu adapter was found"),
        Err(e) if !required => {
            notice(&format!("GPU unusable ({e}), GPU test skipped"));
            None
        }
        Err(e) => panic!("STICKSLIP_REQUIRE_GPU=1 but the GPU is unusable: {e}"),
    }
}

/// The model variants: every system, and both friction laws where there is friction.
fn variants() -> Vec<(&'static str, Params)> {
    let base = Params::default();
    let with = |system, friction| Params {
        system,
        friction,
        mu_k: if friction == FrictionKind::Decaying {
            0.7
        } else {
            1.0
        },
        ..base.clone()
    };
    vec![
        (
            "torsional/tanh",
            with(System::Torsional, FrictionKind::Tanh),
        ),
        (
            "torsional/decaying",
            with(System::Torsional, FrictionKind::Decaying),
        ),
        (
            "simplified/tanh",
            with(System::Simplified, FrictionKind::Tanh),
        ),
        (
            "simplified/decaying",
            with(System::Simplified, FrictionKind::Decaying),
        ),
        ("linear", with(System::Linear, FrictionKind::Tanh)),
        (
            "den-hartog/tanh",
            Params {
                tm: 0.0,
                tp: 2.0,
                zeta: 0.05,
                ..with(System::DenHartog, FrictionKind::Tanh)
            },
        ),
        (
            "den-hartog/decaying",
            Params {
                tm: 0.0,
                tp: 2.0,
                zeta: 0.05,
                ..with(System::DenHartog, FrictionKind::Decaying)
            },
        ),
        ("duffing", with(System::Duffing, FrictionKind::Tanh)),
    ]
}

/// Points of one variant: Ω over 0.15..1.6 with T_m, T_p (or F, γ) and σ varied.
fn points_of(params: &Params, count: usize) -> Vec<Point> {
    (0..count)
        .map(|i| {
            let t = i as f64 / (count - 1) as f64;
            let mut p = params.clone();
            p.sigma = [20.0, 50.0, 80.0][i % 3];
            p.tm = params.tm * (0.6 + 0.8 * t);
            p.tp = params.tp * (0.8 + 0.4 * ((i * 7) % 5) as f64 / 4.0);
            p.force = params.force * (0.5 + t);
            p.gamma = params.gamma * (1.0 + 2.0 * t);
            Point {
                omega: 0.15 + 1.45 * t,
                params: p,
            }
        })
        .collect()
}

/// A batch of real converged CPU solutions (where Newton from zeros converges) and their
/// perturbations, so that the residues range from ~0 to O(1).
struct Case {
    names: Vec<&'static str>,
    points: Vec<Point>,
    ops: Vec<Operators>,
    coeffs: Vec<f64>,
}

fn case(settings: &HbmSettings, per_variant: usize) -> Case {
    let dim = settings.n_coeffs();
    let mut cpu = CpuEvaluator::new(settings.samples, settings.harmonics);
    let mut case = Case {
        names: vec![],
        points: vec![],
        ops: vec![],
        coeffs: vec![],
    };
    for (name, params) in variants() {
        let pts = points_of(&params, per_variant);
        let sols = Newton::new(*settings)
            .solve(&mut cpu, &pts, &vec![0.0; pts.len() * dim])
            .unwrap();
        let converged = sols.iter().filter(|s| s.converged()).count();
        // Den Hartog's damper converges from zeros at fewer Ω than the others; a quarter still
        // gives real solutions of every variant in the batch.
        assert!(
            converged * 4 >= pts.len(),
            "{name}: only {converged} converged"
        );
        for (i, (p, s)) in pts.iter().zip(&sols).enumerate() {
            // Unperturbed (R ≈ 0, the hard case for a relative measure), then perturbed by up
            // to ±20 % per coefficient plus an offset, so that R is O(1).
            for k in 0..2 {
                case.names.push(name);
                case.points.push(p.clone());
                case.ops.push(Operators::new(&p.params, p.omega, settings));
                for (j, c) in s.coeffs.iter().enumerate() {
                    let wiggle = (((i * 31 + j * 17 + k * 7) % 41) as f64 / 20.0 - 1.0) * 0.2;
                    case.coeffs.push(if k == 0 {
                        *c
                    } else {
                        c * (1.0 + wiggle) + 0.01 * wiggle
                    });
                }
            }
        }
    }
    case
}

fn inf_norm(x: &[f64]) -> f64 {
    x.iter().fold(0.0, |m, v| m.max(v.abs()))
}

/// The scale of the terms of R = A·a + M·c − Q at a point: max(‖A·a‖∞, ‖M·c‖∞, ‖Q‖∞).
/// f32 rounds each term relative to its own size, and R is their difference, which is ≈ 0 at
/// a solution; so the error is measured against the terms, not against ‖R‖.
fn term_scale(ops: &Operators, a: &[f64], settings: &HbmSettings) -> f64 {
    let dim = settings.n_coeffs();
    let aft = stickslip::hbm::aft::Aft::new(settings.samples);
    let mut ws = aft.scratch();
    let (mut v_coeffs, mut v, mut c, mut y) = (
        vec![0.0; dim],
        vec![0.0; settings.samples],
        vec![0.0; dim],
        vec![0.0; dim],
    );
    Operators::apply(&ops.p, a, &mut v_coeffs);
    aft.synthesize(&v_coeffs, &mut v, &mut ws);
    let f: Vec<f64> = v.iter().map(|&x| ops.laws[0].force(x)).collect();
    aft.analyze(&f, &mut c, &mut ws);
    Operators::apply(&ops.a, a, &mut y);
    let aa = inf_norm(&y);
    Operators::apply(&ops.m, &c, &mut y);
    aa.max(inf_norm(&y)).max(inf_norm(&ops.q))
}

#[test]
fn residues_and_slopes_match_the_cpu_twin() {
    let Some(mut g) = gpu() else { return };
    let settings = HbmSettings::default();
    let c = case(&settings, 24);
    assert!(c.points.len() >= 300, "a few hundred points");
    let (dim, n) = (settings.n_coeffs(), settings.samples);
    let batch = Batch {
        settings: &settings,
        points: &c.points,
        ops: &c.ops,
        coeffs: &c.coeffs,
    };
    let (mut on_cpu, mut on_gpu) = (Evaluation::default(), Evaluation::default());
    CpuEvaluator::new(n, settings.harmonics)
        .evaluate(&batch, &mut on_cpu)
        .unwrap();
    g.evaluate(&batch, &mut on_gpu).unwrap();
    let mut worst: std::collections::BTreeMap<&str, (f64, f64)> = Default::default();
    for i in 0..c.points.len() {
        let a = &c.coeffs[i * dim..(i + 1) * dim];
        let r_cpu = &on_cpu.residues[i * dim..(i + 1) * dim];
        let r_gpu = &on_gpu.residues[i * dim..(i + 1) * dim];
        let g_cpu = &on_cpu.slopes[i * n..(i + 1) * n];
        let g_gpu = &on_gpu.slopes[i * n..(i + 1) * n];
        let scale = term_scale(&c.ops[i], a, &settings);
        let dr: Vec<f64> = r_cpu.iter().zip(r_gpu).map(|(x, y)| x - y).collect();
        let dg: Vec<f64> = g_cpu.iter().zip(g_gpu).map(|(x, y)| x - y).collect();
        let er = inf_norm(&dr) / scale;
        // Slopes against their own largest value at the point (σ for the friction laws): the
        // Jacobian's scale. Their error is ∂²f/∂v² · δv ≈ σ²·ε_f32·|v|, i.e. ~1e-5 of σ at σ = 80.
        let eg = inf_norm(&dg) / inf_norm(g_cpu).max(f64::MIN_POSITIVE);
        let w = worst.entry(c.names[i]).or_insert((0.0, 0.0));
        w.0 = w.0.max(er);
        w.1 = w.1.max(eg);
        // 1e-4: f32 rounds at 6e-8; the sums over N = 256 samples and 2nh + 1 = 25 terms and
        // σ·|v| ≤ 80·O(1) in the friction law amplify that by at most ~1e3 in the worst case.
        assert!(
            er <= 1e-4 && eg <= 1e-4,
            "{} point {i} (omega = {}): residue error {er:.2e} of the terms' scale {scale:.3e}, \
             slope error {eg:.2e}",
            c.names[i],
            c.points[i].omega
        );
    }
    for (name, (er, eg)) in &worst {
        eprintln!("{name:>20}: worst residue error {er:.2e}, worst slope error {eg:.2e}");
    }
    assert_eq!(
        worst.len(),
        variants().len(),
        "every variant was in the batch"
    );
}

#[test]
fn other_sizes_and_chunked_dispatches_agree() {
    let Some(mut g) = gpu() else { return };
    // nh = 24, N = 1024 (the larger case of the performance issue) and a small nh = 3, N = 16.
    for (nh, n) in [(24, 1024), (3, 16)] {
        let settings = HbmSettings::new(nh, n).unwrap();
        let c = case(&settings, 6);
        let dim = settings.n_coeffs();
        let batch = Batch {
            settings: &settings,
            points: &c.points,
            ops: &c.ops,
            coeffs: &c.coeffs,
        };
        let (mut on_cpu, mut whole, mut chunked) = (
            Evaluation::default(),
            Evaluation::default(),
            Evaluation::default(),
        );
        CpuEvaluator::new(n, nh)
            .evaluate(&batch, &mut on_cpu)
            .unwrap();
        g.set_max_points_per_pass(usize::MAX);
        g.evaluate(&batch, &mut whole).unwrap();
        // Chunks of 7 points: several dispatches into one output, bit for bit the same.
        g.set_max_points_per_pass(7);
        g.evaluate(&batch, &mut chunked).unwrap();
        g.set_max_points_per_pass(usize::MAX);
        assert_eq!(whole.residues, chunked.residues);
        assert_eq!(whole.slopes, chunked.slopes);
        // Double buffering: the host sees every part once, in order, already evaluated, while
        // the next part is on the device; the results are those of one plain evaluation.
        let mut overlapped = Evaluation::default();
        let mut seen = Vec::new();
        g.evaluate_overlapped(&batch, 3, &mut overlapped, |range, ev| {
            let r = &ev.residues[range.start * dim..range.end * dim];
            assert_eq!(r, &whole.residues[range.start * dim..range.end * dim]);
            seen.push(range);
        })
        .unwrap();
        assert_eq!(seen.len(), 3);
        assert_eq!(seen.first().unwrap().start, 0);
        assert_eq!(seen.last().unwrap().end, c.points.len());
        assert!(seen.windows(2).all(|w| w[0].end == w[1].start));
        assert_eq!(overlapped.residues, whole.residues);
        assert_eq!(overlapped.slopes, whole.slopes);
        for i in 0..c.points.len() {
            let a = &c.coeffs[i * dim..(i + 1) * dim];
            let scale = term_scale(&c.ops[i], a, &settings);
            let d: Vec<f64> = on_cpu.residues[i * dim..(i + 1) * dim]
                .iter()
                .zip(&whole.residues[i * dim..(i + 1) * dim])
                .map(|(x, y)| x - y)
                .collect();
            // Same bound as above; N = 1024 sums 4× more samples, still far inside 1e-4.
            assert!(
                inf_norm(&d) / scale <= 1e-4,
                "nh = {nh}, N = {n}, {}",
                c.names[i]
            );
        }
    }
}

#[test]
fn newton_on_the_device_then_polished_matches_cpu_solves() {
    let Some(g) = gpu() else { return };
    let settings = HbmSettings::default();
    let dim = settings.n_coeffs();
    let mut cpu = CpuEvaluator::new(settings.samples, settings.harmonics);
    let mut device: Box<dyn Evaluator> = Box::new(Fallback::new(
        Box::new(g),
        CpuEvaluator::new(settings.samples, settings.harmonics),
    ));
    assert!(device.needs_polish());
    let mut compared = 0;
    let (mut device_its, mut polish_its, mut cpu_its) = (0, 0, 0);
    for (name, params) in variants() {
        let pts = points_of(&params, 16);
        let zeros = vec![0.0; pts.len() * dim];
        let reference = Newton::new(settings).solve(&mut cpu, &pts, &zeros).unwrap();
        let polished =
            stickslip::solver::solve_polished(device.as_mut(), &mut cpu, &settings, &pts, &zeros)
                .unwrap();
        for (i, (r, p)) in reference.iter().zip(&polished).enumerate() {
            if !r.converged() {
                continue;
            }
            assert!(
                p.converged(),
                "{name} point {i} (omega = {}): CPU converged, device + polish did not: {p:?}",
                pts[i].omega
            );
            // The polished residual is an f64 one, below ε of eq. (30); the device's is f32's.
            assert!(p.polished_residual() <= settings.tol);
            assert!(p.device_residual.is_finite());
            assert!(p.polish_iterations <= stickslip::solver::POLISH_MAX_STEPS);
            let d: Vec<f64> = r
                .coeffs
                .iter()
                .zip(&p.solution.coeffs)
                .map(|(x, y)| x - y)
                .collect();
            // Both meet ε = 1e-10 of eq. (30) in f64 at the same isolated root; 1e-8 relative
            // leaves a margin of 100 for the conditioning of J (‖J⁻¹‖ ≤ ~1/(2ζ) = 25).
            let rel = inf_norm(&d) / (1.0 + inf_norm(&r.coeffs));
            assert!(
                rel <= 1e-8,
                "{name} point {i}: polished differs by {rel:.2e}"
            );
            compared += 1;
            device_its += p.device_iterations;
            polish_its += p.polish_iterations;
            cpu_its += r.iterations;
        }
    }
    eprintln!(
        "{compared} points: Newton iterations per point {:.2} on the CPU, {:.2} on the device \
         + {:.2} f64 polish steps",
        cpu_its as f64 / compared as f64,
        device_its as f64 / compared as f64,
        polish_its as f64 / compared as f64
    );
    assert!(compared >= 60, "only {compared} points compared");
    assert!(
        device.info().kind == "gpu",
        "no fallback happened: {:?}",
        device.info()
    );
}

#[test]
fn backend_selection_records_the_adapter() {
    let Some(g) = gpu() else { return };
    let hardware = stickslip::eval::gpu::is_hardware(g.adapter_info());
    drop(g);
    let ev = backend::select(BackendKind::Gpu, 256, 12).unwrap();
    let info = ev.info();
    assert_eq!(info.kind, "gpu");
    assert_eq!(info.precision, "f32");
    assert!(!info.name.is_empty() && !info.api.is_empty(), "{info:?}");
    eprintln!("adapter: {info:?}");
    let auto = backend::select(BackendKind::Auto, 256, 12).unwrap().info();
    // Auto takes a hardware adapter only: on lavapipe it is the CPU backend.
    assert_eq!(auto.kind, if hardware { "gpu" } else { "cpu" }, "{auto:?}");
    // N above the kernel's workgroup memory: a clear error naming the field.
    let err = match backend::select(BackendKind::Gpu, 2 * MAX_SAMPLES, 12) {
        Err(e) => e.to_string(),
        Ok(_) => panic!("N = {} accepted on the GPU", 2 * MAX_SAMPLES),
    };
    assert!(err.contains("samples") && err.contains("2048"), "{err}");
}

/// Fails on its `lose_at`-th evaluation by destroying the real device first, as a lost GPU.
struct LosesDevice {
    gpu: GpuEvaluator,
    calls: usize,
    lose_at: usize,
}

impl Evaluator for LosesDevice {
    fn info(&self) -> stickslip::eval::BackendInfo {
        self.gpu.info()
    }
    fn evaluate(&mut self, batch: &Batch, out: &mut Evaluation) -> stickslip::Result<()> {
        self.calls += 1;
        if self.calls == self.lose_at {
            self.gpu.destroy_device();
        }
        self.gpu.evaluate(batch, out)
    }
    fn needs_polish(&self) -> bool {
        true
    }
}

#[test]
fn a_lost_device_falls_back_to_the_cpu_and_no_point_is_lost() {
    let Some(g) = gpu() else { return };
    let settings = HbmSettings::default();
    let dim = settings.n_coeffs();
    let pts = points_of(&Params::default(), 40);
    let zeros = vec![0.0; pts.len() * dim];
    let mut cpu = CpuEvaluator::new(settings.samples, settings.harmonics);
    let reference = Newton::new(settings).solve(&mut cpu, &pts, &zeros).unwrap();
    let lossy = LosesDevice {
        gpu: g,
        calls: 0,
        lose_at: 3,
    };
    let mut ev = Fallback::new(Box::new(lossy), CpuEvaluator::new(256, 12));
    let polished =
        stickslip::solver::solve_polished(&mut ev, &mut cpu, &settings, &pts, &zeros).unwrap();
    let why = ev.failure().expect("the destroyed device was noticed");
    assert!(ev.info().kind.contains("fallback"), "{:?}", ev.info());
    eprintln!("fallback after: {why}");
    assert_eq!(polished.len(), pts.len());
    let mut compared = 0;
    for (i, (r, p)) in reference.iter().zip(&polished).enumerate() {
        // No point is lost: every point the CPU solves is solved (Newton from zeros may also
        // reach a root along the device's slightly different path where the CPU's did not;
        // such a point is still an f64 root, its polished ‖R‖ ≤ ε).
        if p.converged() {
            assert!(p.polished_residual() <= settings.tol, "point {i}");
        }
        if r.converged() {
            assert!(p.converged(), "point {i} was lost: {p:?}");
            let d: Vec<f64> = r
                .coeffs
                .iter()
                .zip(&p.solution.coeffs)
                .map(|(x, y)| x - y)
                .collect();
            // As in the device test above: both meet ε = 1e-10 at the same root.
            assert!(
                inf_norm(&d) / (1.0 + inf_norm(&r.coeffs)) <= 1e-8,
                "point {i}"
            );
            compared += 1;
        }
    }
    assert!(compared >= 20, "only {compared} points compared");
}
