//! The WGSL kernel against its CPU twin, on the same batches, for every model and both
//! friction laws; full Newton solves on the device, polished in f64, against CPU solves.
//!
//! Without an adapter these tests print a notice and pass; with `STICKSLIP_REQUIRE_GPU=1` they
//! fail instead (CI installs Mesa's lavapipe, so that the WGSL really runs there).

#![cfg(feature = "gpu")]

mod problems;

use problems::{driveline, network, paper_network, TWO_CLUTCHES};
use stickslip::eval::backend::{self, BackendKind, Fallback};
use stickslip::eval::gpu::{GpuEvaluator, MAX_SAMPLES, MAX_UNKNOWNS};
use stickslip::eval::{Batch, Evaluation, Evaluator, Point};
use stickslip::hbm::aft::Aft;
use stickslip::model::Operators;
use stickslip::params::OmegaRange;
use stickslip::solver::Solver;
use stickslip::sweep::{sweep, Direction, SweepConfig};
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
        mu_k: if friction.is_decaying() { 0.7 } else { 1.0 },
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
        // Exact Coulomb (`hbm::dlft`): the projection per sample, the same batch layout.
        (
            "torsional/coulomb",
            with(System::Torsional, FrictionKind::Coulomb),
        ),
        (
            "torsional/coulomb-decaying",
            with(System::Torsional, FrictionKind::CoulombDecaying),
        ),
        (
            "simplified/coulomb",
            with(System::Simplified, FrictionKind::Coulomb),
        ),
        (
            "den-hartog/coulomb",
            Params {
                tm: 0.0,
                tp: 2.0,
                zeta: 0.05,
                ..with(System::DenHartog, FrictionKind::Coulomb)
            },
        ),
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
    // The nonlinearity's argument: v = P·a, or the exact law's predictor X·a + q̂.
    ops.argument_of(0, a, &mut v_coeffs);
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

// ---- nf friction interfaces per point (driveline networks) ----

/// TWO_CLUTCHES with the washer's clutch on the decaying law (eq. 40) at another σ, so that the
/// two interfaces of a point have different laws (the kernel reads nf laws per point).
fn two_clutches_decaying() -> String {
    let washer =
        r#"{ name = "hysteresis", between = ["hub", "gearbox"], capacity = 0.15, sigma = 30.0 }"#;
    assert!(TWO_CLUTCHES.contains(washer));
    TWO_CLUTCHES.replace(
        washer,
        r#"{ name = "hysteresis", between = ["hub", "gearbox"], capacity = 0.15, friction = "decaying", sigma = 60.0, mu_k = 0.7, alpha = 2.0 }"#,
    )
}

/// TWO_CLUTCHES with a third clutch across the shaft (nf = 3: blocks with off-diagonal terms
/// in every row).
fn three_clutches() -> String {
    let last =
        r#"{ name = "hysteresis", between = ["hub", "gearbox"], capacity = 0.15, sigma = 30.0 },"#;
    assert!(TWO_CLUTCHES.contains(last));
    TWO_CLUTCHES.replace(
        last,
        &format!(
            "{last}\n  {}",
            r#"{ name = "lockup", between = ["gearbox", "vehicle"], capacity = 0.8, sigma = 40.0 },"#
        ),
    )
}

/// The settings of a network: nh = 12, N = 256 (the paper's), nf = its clutches.
fn network_settings(params: &Params) -> HbmSettings {
    HbmSettings {
        interfaces: params.network.as_ref().expect("a network").n_interfaces(),
        ..HbmSettings::default()
    }
}

/// A CPU sweep of `params` over `range` (upwards): the converged points (Ω, coefficients).
fn converged_sweep(
    params: &Params,
    settings: &HbmSettings,
    range: OmegaRange,
) -> Vec<(f64, Vec<f64>)> {
    let result = sweep(
        &mut CpuEvaluator::new(settings.samples, settings.harmonics),
        &SweepConfig {
            params: params.clone(),
            settings: *settings,
            range,
            direction: Direction::Up,
        },
    )
    .unwrap();
    result
        .points
        .into_iter()
        .filter(|p| p.solution.converged())
        .map(|p| (p.omega, p.solution.coeffs))
        .collect()
}

/// The terms' scale of R_i = Σ_j A_ij·a_j + Σ_j M_ij·c_j − Q_i at a point of nf interfaces:
/// the largest ‖·‖∞ of the A and M rows and of Q (as [`term_scale`] for one interface).
fn term_scale_interfaces(ops: &Operators, a: &[f64], settings: &HbmSettings) -> f64 {
    let (nf, dim, n) = (
        ops.interfaces,
        settings.coeffs_per_interface(),
        settings.samples,
    );
    let aft = Aft::new(n);
    let mut ws = aft.scratch();
    let (mut v_coeffs, mut v, mut y) = (vec![0.0; dim], vec![0.0; n], vec![0.0; dim]);
    let mut c = vec![0.0; nf * dim];
    for i in 0..nf {
        Operators::apply_block_row(&ops.p, nf, i, a, &mut v_coeffs);
        aft.synthesize(&v_coeffs, &mut v, &mut ws);
        let f: Vec<f64> = v.iter().map(|&x| ops.laws[i].force(x)).collect();
        aft.analyze(&f, &mut c[i * dim..(i + 1) * dim], &mut ws);
    }
    let mut scale = inf_norm(&ops.q);
    for i in 0..nf {
        Operators::apply_block_row(&ops.a, nf, i, a, &mut y);
        scale = scale.max(inf_norm(&y));
        Operators::apply_block_row(&ops.m, nf, i, &c, &mut y);
        scale = scale.max(inf_norm(&y));
    }
    scale
}

/// The share of samples in (regularised) stick, |v_i| < the law's stick threshold, of each
/// interface of an f64 solution.
fn stick_fractions(ops: &Operators, a: &[f64], settings: &HbmSettings) -> Vec<f64> {
    let (nf, dim, n) = (
        ops.interfaces,
        settings.coeffs_per_interface(),
        settings.samples,
    );
    let aft = Aft::new(n);
    let mut ws = aft.scratch();
    let (mut tmp, mut v, mut f) = (vec![0.0; dim], vec![0.0; n], vec![0.0; n]);
    (0..nf)
        .map(|i| {
            // The slip as the law reads it: P·a for a smoothed law, the projection's for an
            // exact one (exactly zero in stick; a bridged clutch's mean unknown is no slip).
            stickslip::hbm::dlft::slip_and_friction(
                ops, i, a, &aft, &mut ws, &mut tmp, &mut v, &mut f,
            );
            let t = ops.laws[i].stick_threshold();
            v.iter().filter(|x| x.abs() < t || **x == 0.0).count() as f64 / n as f64
        })
        .collect()
}

#[test]
fn residues_and_slopes_of_several_interfaces_match_the_cpu_twin() {
    let Some(mut g) = gpu() else { return };
    let range = OmegaRange::new(0.1, 1.6, 0.025).unwrap();
    for (name, text) in [
        ("two clutches", TWO_CLUTCHES.to_string()),
        ("two clutches, decaying washer", two_clutches_decaying()),
        ("three clutches", three_clutches()),
    ] {
        let params = driveline(network(&text));
        let settings = network_settings(&params);
        let (nf, dim, n) = (settings.interfaces, settings.n_coeffs(), settings.samples);
        let sols = converged_sweep(&params, &settings, range);
        assert!(sols.len() >= 40, "{name}: {} converged", sols.len());
        let (mut points, mut ops, mut coeffs) = (vec![], vec![], vec![]);
        for (i, (omega, s)) in sols.iter().enumerate() {
            // The solution (R ≈ 0) and a perturbation of it (R = O(1)), as `case` does.
            for k in 0..2 {
                points.push(Point {
                    omega: *omega,
                    params: params.clone(),
                });
                ops.push(Operators::new(&params, *omega, &settings));
                for (j, c) in s.iter().enumerate() {
                    let wiggle = (((i * 31 + j * 17 + k * 7) % 41) as f64 / 20.0 - 1.0) * 0.2;
                    coeffs.push(if k == 0 {
                        *c
                    } else {
                        c * (1.0 + wiggle) + 0.01 * wiggle
                    });
                }
            }
        }
        assert_eq!(ops[0].interfaces, nf);
        let batch = Batch {
            settings: &settings,
            points: &points,
            ops: &ops,
            coeffs: &coeffs,
        };
        let (mut on_cpu, mut on_gpu, mut chunked) = (
            Evaluation::default(),
            Evaluation::default(),
            Evaluation::default(),
        );
        CpuEvaluator::new(n, settings.harmonics)
            .evaluate(&batch, &mut on_cpu)
            .unwrap();
        g.evaluate(&batch, &mut on_gpu).unwrap();
        assert_eq!(on_gpu.residues.len(), points.len() * dim);
        assert_eq!(on_gpu.slopes.len(), points.len() * nf * n);
        // Dispatches of 7 points into one output: bit for bit the same.
        g.set_max_points_per_pass(7);
        g.evaluate(&batch, &mut chunked).unwrap();
        g.set_max_points_per_pass(usize::MAX);
        assert_eq!(chunked.residues, on_gpu.residues, "{name}");
        assert_eq!(chunked.slopes, on_gpu.slopes, "{name}");
        let (mut worst_r, mut worst_g): (f64, f64) = (0.0, 0.0);
        for i in 0..points.len() {
            let a = &coeffs[i * dim..(i + 1) * dim];
            let scale = term_scale_interfaces(&ops[i], a, &settings);
            let dr: Vec<f64> = on_cpu.residues[i * dim..(i + 1) * dim]
                .iter()
                .zip(&on_gpu.residues[i * dim..(i + 1) * dim])
                .map(|(x, y)| x - y)
                .collect();
            let er = inf_norm(&dr) / scale;
            // Each interface's slopes against their own largest value (σ_i sets their scale).
            let mut eg: f64 = 0.0;
            for f in 0..nf {
                let row = (i * nf + f) * n..(i * nf + f + 1) * n;
                let g_cpu = &on_cpu.slopes[row.clone()];
                let dg: Vec<f64> = g_cpu
                    .iter()
                    .zip(&on_gpu.slopes[row])
                    .map(|(x, y)| x - y)
                    .collect();
                eg = eg.max(inf_norm(&dg) / inf_norm(g_cpu).max(f64::MIN_POSITIVE));
            }
            worst_r = worst_r.max(er);
            worst_g = worst_g.max(eg);
            // The bound of the single-interface test: f32 rounds at 6e-8, the sums over
            // N = 256 samples and 2nh + 1 = 25 terms, the nf ≤ 3 blocks of a row and σ·|v| ≤
            // 60·O(1) in the laws amplify that by at most ~1e3.
            assert!(
                er <= 1e-4 && eg <= 1e-4,
                "{name} point {i} (omega = {}): residue error {er:.2e} of the terms' scale \
                 {scale:.3e}, slope error {eg:.2e}",
                points[i].omega
            );
        }
        eprintln!(
            "{name:>30} (nf = {nf}, {} points): worst residue error {worst_r:.2e}, worst slope \
             error {worst_g:.2e}",
            points.len()
        );
    }
}

#[test]
fn newton_on_the_device_for_networks_matches_cpu_solves() {
    let Some(mut g) = gpu() else { return };
    for (name, params, range) in [
        (
            "paper's system as a network",
            driveline(paper_network(&Params::default())),
            OmegaRange::new(0.12, 1.0, 0.01).unwrap(),
        ),
        (
            "two clutches",
            driveline(network(TWO_CLUTCHES)),
            OmegaRange::new(0.1, 1.6, 0.01).unwrap(),
        ),
        (
            // The exact law's projection on the device, and the washer's mean row carrying
            // its mean friction (its spring holds its mean slip: `model::dlft::bridge_means`).
            "two clutches, exact Coulomb",
            driveline(network(
                &TWO_CLUTCHES.replace("sigma = 30.0", "friction = \"coulomb\""),
            )),
            OmegaRange::new(0.1, 1.6, 0.01).unwrap(),
        ),
    ] {
        let settings = network_settings(&params);
        // Every fifth grid point, each from the solution 5 steps (ΔΩ = 0.05) before it: a
        // continuation predictor a few Newton steps away from the root.
        let branch = converged_sweep(&params, &settings, range);
        let (mut pts, mut guesses) = (vec![], vec![]);
        for k in (5..branch.len()).step_by(5) {
            pts.push(Point {
                omega: branch[k].0,
                params: params.clone(),
            });
            guesses.extend_from_slice(&branch[k - 5].1);
        }
        let mut cpu = CpuEvaluator::new(settings.samples, settings.harmonics);
        let reference = Newton::new(settings)
            .solve(&mut cpu, &pts, &guesses)
            .unwrap();
        // One device evaluator for both networks: its pipeline is rebuilt for each nf.
        let mut solver = Solver::borrowing(&mut g, settings);
        assert!(solver.polishes());
        let polished = solver.solve_batch_polished(&pts, &guesses).unwrap();
        assert_eq!(solver.info().kind, "gpu");
        let (mut compared, mut stick_slip, mut worst) = (0, 0, 0.0f64);
        let (mut device_its, mut polish_its, mut cpu_its) = (0, 0, 0);
        for (i, (r, p)) in reference.iter().zip(&polished).enumerate() {
            let omega = pts[i].omega;
            if !r.converged() {
                continue;
            }
            assert!(
                p.converged(),
                "{name} Ω = {omega}: CPU converged, device + polish did not: {p:?}"
            );
            assert!(p.polished_residual() <= settings.tol);
            assert!(p.device_residual.is_finite());
            assert!(p.polish_iterations <= stickslip::solver::POLISH_MAX_STEPS);
            let ops = Operators::new(&params, omega, &settings);
            let stick = stick_fractions(&ops, &r.coeffs, &settings);
            // A bridged exact clutch (`model::dlft::bridge_means`) in pure stick: its mean
            // unknown, the mean friction it shares with its spring, is not determined (every
            // value that keeps it stuck solves the balance: the spring's pre-twist), so each
            // solve keeps the one its path left and that entry is not compared; both must keep
            // the clutch stuck.
            let free: Vec<usize> = ops
                .bridged
                .iter()
                .filter(|&&j| stick[j] == 1.0)
                .map(|&j| j * (2 * settings.harmonics + 1))
                .collect();
            if !free.is_empty() {
                let s2 = stick_fractions(&ops, &p.solution.coeffs, &settings);
                assert!(free
                    .iter()
                    .all(|&k| s2[k / (2 * settings.harmonics + 1)] == 1.0));
            }
            let d: Vec<f64> = r
                .coeffs
                .iter()
                .zip(&p.solution.coeffs)
                .enumerate()
                .map(|(k, (x, y))| if free.contains(&k) { 0.0 } else { x - y })
                .collect();
            // As for the built-in systems: both meet ε = 1e-10 of eq. (30) in f64 at the same
            // isolated root; 1e-8 relative leaves a margin of 100 for the conditioning of J.
            let rel = inf_norm(&d) / (1.0 + inf_norm(&r.coeffs));
            assert!(
                rel <= 1e-8,
                "{name} Ω = {omega}: polished differs by {rel:.2e}"
            );
            worst = worst.max(rel);
            if stick.iter().any(|&s| s > 0.0 && s < 1.0) {
                stick_slip += 1;
            }
            compared += 1;
            device_its += p.device_iterations;
            polish_its += p.polish_iterations;
            cpu_its += r.iterations;
        }
        eprintln!(
            "{name} (nf = {}): {compared} of {} points compared, {stick_slip} with stick-slip, \
             worst difference {worst:.2e}; Newton iterations per point {:.2} on the CPU, {:.2} \
             on the device + {:.2} f64 polish steps",
            settings.interfaces,
            pts.len(),
            cpu_its as f64 / compared as f64,
            device_its as f64 / compared as f64,
            polish_its as f64 / compared as f64
        );
        assert!(
            compared * 10 >= pts.len() * 9,
            "{name}: only {compared} of {} compared",
            pts.len()
        );
        assert!(
            stick_slip >= 3,
            "{name}: only {stick_slip} stick-slip points compared"
        );
        assert!(
            stick_slip < compared,
            "{name}: no point in pure slip compared"
        );
    }
}

/// A point with more unknowns than the kernel's private arrays take is refused before any
/// work, naming the limit; a network without clutches (no unknowns) evaluates to nothing.
#[test]
fn networks_beyond_the_kernel_are_refused_and_empty_ones_pass() {
    let Some(mut g) = gpu() else { return };
    let params = driveline(network(TWO_CLUTCHES));
    // nf = 2 at nh = 256 (N = 2048): 2·513 = 1026 > 1025 unknowns per point.
    let mut settings = HbmSettings::new(256, 2048).unwrap();
    settings.interfaces = 2;
    assert!(settings.n_coeffs() > MAX_UNKNOWNS);
    let pts = [Point {
        omega: 0.5,
        params: params.clone(),
    }];
    let ops = [Operators::new(&params, 0.5, &settings)];
    let coeffs = vec![0.0; settings.n_coeffs()];
    let batch = Batch {
        settings: &settings,
        points: &pts,
        ops: &ops,
        coeffs: &coeffs,
    };
    let mut out = Evaluation::default();
    match g.evaluate(&batch, &mut out) {
        Err(e @ stickslip::Error::Invalid(_)) => {
            let msg = e.to_string();
            assert!(msg.contains("1025") && msg.contains("clutch"), "{msg}");
            eprintln!("refused: {msg}");
        }
        other => panic!("nf·(2nh + 1) = 1026 accepted: {other:?}"),
    }
    // One fewer harmonic fits: 2·511 = 1022.
    let mut settings = HbmSettings::new(255, 2048).unwrap();
    settings.interfaces = 2;
    let ops = [Operators::new(&params, 0.5, &settings)];
    let coeffs = vec![0.0; settings.n_coeffs()];
    let batch = Batch {
        settings: &settings,
        points: &pts,
        ops: &ops,
        coeffs: &coeffs,
    };
    g.evaluate(&batch, &mut out).unwrap();
    assert!(out
        .residues
        .iter()
        .chain(&out.slopes)
        .all(|x| x.is_finite()));
    // No clutch: nothing to evaluate, and no kernel is built.
    let linear = driveline(network(
        r#"
        inertia = [{ name = "a", inertia = 2.0 }]
        spring = [{ name = "k", between = ["a", "ground"], stiffness = 1.0, damping = 0.1 }]
        torque = [{ name = "t", at = "a", orders = [{ order = 1, amplitude = 1.0 }] }]
        "#,
    ));
    let settings = HbmSettings {
        interfaces: 0,
        ..HbmSettings::default()
    };
    let pts = [Point {
        omega: 0.5,
        params: linear.clone(),
    }];
    let ops = [Operators::new(&linear, 0.5, &settings)];
    let batch = Batch {
        settings: &settings,
        points: &pts,
        ops: &ops,
        coeffs: &[],
    };
    g.evaluate(&batch, &mut out).unwrap();
    assert!(out.residues.is_empty() && out.slopes.is_empty());
}
