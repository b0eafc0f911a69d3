//! Arclength continuation and stability against independent references: the one-term Duffing
//! closed form, the monodromy matrix, long time integrations, and the grid sweep.

use stickslip::integrate::dopri5::{Dopri5, Tolerances};
use stickslip::integrate::models::Smooth;
use stickslip::integrate::state_from_coeffs;
use stickslip::model::StateSpace;
use stickslip::solver::Solver;
use stickslip::stability::monodromy::monodromy;
use stickslip::stability::{self, Complex};
use stickslip::sweep::arclength::*;
use stickslip::sweep::{sweep, Branch, Direction, SweepConfig};
use stickslip::*;

type C64 = rustfft::num_complex::Complex64;

fn duffing() -> Params {
    Params {
        system: System::Duffing,
        zeta: 0.05,
        gamma: 0.1,
        force: 0.5,
        ..Params::default()
    }
}

fn duffing_curve(nh: usize, samples: usize, cfg: &ArclengthSettings) -> Curve {
    let settings = HbmSettings::new(nh, samples).unwrap();
    let range = OmegaRange::new(0.5, 2.0, 0.01).unwrap();
    let mut ev = CpuEvaluator::new(samples, nh);
    let spec = CurveSpec {
        params: duffing(),
        omega: 0.5,
        direction: Branch::Up,
        start: None,
    };
    let curve = trace(
        &mut Solver::borrowing(&mut ev, settings),
        &range,
        cfg,
        &spec,
    )
    .unwrap();
    curve
}

/// Ω²(A) on the right-hand side of the one-term amplitude equation
/// [(1 − Ω²)A + ¾γA³]² + (2ζΩA)² = F²: with k = 1 + ¾γA² and u = Ω², it is the quadratic
/// u² − 2(k − 2ζ²)u + k² − F²/A² = 0, whose larger root is the branch that holds both folds.
fn omega_upper(a: f64, p: &Params) -> Option<f64> {
    let k = 1.0 + 0.75 * p.gamma * a * a;
    let b = k - 2.0 * p.zeta * p.zeta;
    let disc = b * b - k * k + (p.force / a).powi(2);
    (disc >= 0.0).then(|| (b + disc.sqrt()).sqrt())
}

/// The fold frequencies of the closed form: the interior extrema of Ω(A) on the upper root
/// (dΩ/dA = 0), bracketed on a fine A grid and refined by golden-section search to 1e-12.
fn closed_form_folds(p: &Params) -> Vec<f64> {
    let n = 20000;
    let grid: Vec<(f64, f64)> = (1..n)
        .filter_map(|i| {
            let a = 6.0 * i as f64 / n as f64;
            omega_upper(a, p).map(|w| (a, w))
        })
        .collect();
    let mut folds = Vec::new();
    for i in 1..grid.len() - 1 {
        let (w0, w1, w2) = (grid[i - 1].1, grid[i].1, grid[i + 1].1);
        let is_max = w1 > w0 && w1 > w2;
        let is_min = w1 < w0 && w1 < w2;
        if !(is_max || is_min) || grid[i + 1].0 - grid[i - 1].0 > 1e-3 {
            continue;
        }
        let sign = if is_max { -1.0 } else { 1.0 };
        let f = |a: f64| sign * omega_upper(a, p).unwrap();
        let (mut lo, mut hi) = (grid[i - 1].0, grid[i + 1].0);
        let g = 0.5 * (5f64.sqrt() - 1.0);
        while hi - lo > 1e-12 {
            let (x1, x2) = (hi - g * (hi - lo), lo + g * (hi - lo));
            if f(x1) < f(x2) {
                hi = x2;
            } else {
                lo = x1;
            }
        }
        folds.push(omega_upper(0.5 * (lo + hi), p).unwrap());
    }
    folds.sort_by(f64::total_cmp);
    folds
}

fn amplitude(p: &ContinuationPoint) -> f64 {
    p.coeffs[1].hypot(p.coeffs[2])
}

fn fold_indices(c: &Curve) -> Vec<usize> {
    c.labels
        .iter()
        .filter(|l| l.kind == LabelKind::Fold)
        .map(|l| l.index)
        .collect()
}

#[test]
fn duffing_nh1_traces_the_s_curve_through_both_folds() {
    let p = duffing();
    let c = duffing_curve(1, 16, &ArclengthSettings::default());
    assert_eq!(c.end, EndReason::LeftRange);
    assert_eq!(c.points.first().unwrap().omega, 0.5);
    assert_eq!(c.points.last().unwrap().omega, 2.0);
    // With nh = 1 and a0 = 0 the HB equations are the closed form itself: every point of the
    // curve must satisfy it, up to the corrector's tolerance (‖R‖ ≤ 1e-10, times O(A) factors).
    for q in &c.points {
        let (w, a) = (q.omega, amplitude(q));
        let lhs = ((1.0 - w * w) * a + 0.75 * p.gamma * a.powi(3)).powi(2)
            + (2.0 * p.zeta * w * a).powi(2);
        assert!(
            (lhs - p.force * p.force).abs() < 1e-8,
            "Omega = {w}, A = {a}: {lhs}"
        );
        assert!(q.coeffs[0].abs() < 1e-10);
    }
    // Both folds, at the closed form's frequencies.
    let exact = closed_form_folds(&p);
    assert_eq!(exact.len(), 2, "the closed form has two folds: {exact:?}");
    let folds = fold_indices(&c);
    assert_eq!(folds.len(), 2, "labels: {:?}", c.labels);
    let mut found: Vec<f64> = folds.iter().map(|&i| c.points[i].omega).collect();
    found.sort_by(f64::total_cmp);
    for (f, e) in found.iter().zip(&exact) {
        // The fold is located by regula falsi on dΩ/ds to 1e-12; 1e-4 is the bound.
        assert!((f - e).abs() < 1e-4, "fold at {f}, closed form {e}");
    }
    // The S: Ω increases up to the first fold, decreases on the middle branch, increases after.
    let (f1, f2) = (folds[0], folds[1]);
    assert!(c.points[..f1].iter().all(|q| q.d_omega_ds > 0.0));
    assert!(c.points[f1 + 1..f2].iter().all(|q| q.d_omega_ds < 0.0));
    assert!(c.points[f2 + 1..].iter().all(|q| q.d_omega_ds > 0.0));
    assert!(f2 - f1 > 10, "the middle branch has points: {f1}..{f2}");
    // Middle branch unstable, outer branches stable (Hill).
    let settings = HbmSettings::new(1, 16).unwrap();
    let mut skipped = Vec::new();
    for (i, q) in c.points.iter().enumerate() {
        let hill = q.stability.as_ref().unwrap();
        if i == f1 || i == f2 {
            // At a fold the multiplier is 1: the HB Jacobian is singular there.
            assert!(
                (hill.max_multiplier - 1.0).abs() < 1e-9,
                "fold {i}: {hill:?}"
            );
            continue;
        }
        let middle = i > f1 && i < f2;
        assert_eq!(
            hill.stable, !middle,
            "Hill at Omega = {} (point {i})",
            q.omega
        );
        // Monodromy along the same nh = 1 orbit. That orbit is not an exact solution of the
        // ODE (it lacks the 3rd harmonic, ~0.2 % of A at the peak), and near a fold the
        // multipliers are very sensitive to the orbit: its real pair merges into a complex one
        // (|μ| = e^{−ζT} < 1) up to 0.025 in Ω before the HB fold at 1.4004 (the fold of the
        // converged HB, nh = 7, is at 1.4036; the nh = 7 test below shows Hill and monodromy
        // agreeing to 1e-3 right through the folds). So the verdicts are compared outside a
        // window of 0.03 in Ω around the folds, and that window must hold few points.
        let d = found
            .iter()
            .map(|f| (q.omega - f).abs())
            .fold(f64::INFINITY, f64::min);
        if d < 0.03 {
            skipped.push(q.omega);
            continue;
        }
        let mono = monodromy(&p, q.omega, &settings, &q.coeffs, 4096).unwrap();
        assert_eq!(
            mono.stable, !middle,
            "monodromy at Omega = {} (point {i}): {mono:?}",
            q.omega
        );
    }
    // The comparison is not vacuous: it covers all three branches.
    let compared = |r: std::ops::Range<usize>| {
        r.filter(|&i| {
            let w = c.points[i].omega;
            found.iter().all(|f| (w - f).abs() >= 0.03)
        })
        .count()
    };
    let (lower, middle, upper) = (
        compared(0..f1),
        compared(f1 + 1..f2),
        compared(f2 + 1..c.points.len()),
    );
    assert!(
        lower >= 20 && middle >= 20 && upper >= 20,
        "monodromy compared on {lower} + {middle} + {upper} points ({} skipped)",
        skipped.len()
    );
}

#[test]
fn secant_predictor_finds_the_same_folds() {
    let tangent = duffing_curve(1, 16, &ArclengthSettings::default());
    let secant = duffing_curve(
        1,
        16,
        &ArclengthSettings {
            predictor: Predictor::Secant,
            ..Default::default()
        },
    );
    let w =
        |c: &Curve| -> Vec<f64> { fold_indices(c).iter().map(|&i| c.points[i].omega).collect() };
    let (a, b) = (w(&tangent), w(&secant));
    assert_eq!(a.len(), 2);
    assert_eq!(b.len(), 2);
    for (x, y) in a.iter().zip(&b) {
        // Both locate the same fold of the same equations to the regula falsi's tolerance.
        assert!((x - y).abs() < 1e-8, "{x} vs {y}");
    }
}

/// For each multiplier of `a`, the distance to the nearest of `b`.
fn multiplier_distance(a: &[Complex], b: &[Complex]) -> f64 {
    a.iter()
        .map(|x| {
            b.iter()
                .map(|y| (C64::from(*x) - C64::from(*y)).norm())
                .fold(f64::INFINITY, f64::min)
        })
        .fold(0.0, f64::max)
}

#[test]
fn duffing_nh7_hill_and_monodromy_multipliers_agree_along_the_curve() {
    let p = duffing();
    let settings = HbmSettings::new(7, 64).unwrap();
    let c = duffing_curve(7, 64, &ArclengthSettings::default());
    assert_eq!(c.end, EndReason::LeftRange);
    assert_eq!(fold_indices(&c).len(), 2);
    let mut worst: f64 = 0.0;
    for q in &c.points {
        let hill = q.stability.as_ref().unwrap();
        // With 7 harmonics Hill's copies are resolved everywhere: no fallback was needed.
        assert_eq!(hill.method, "hill", "Omega = {}", q.omega);
        let steps = stability::monodromy::auto_steps(&p, q.omega, &q.slopes).unwrap();
        let mono = monodromy(&p, q.omega, &settings, &q.coeffs, steps).unwrap();
        // Both are the multipliers of the same orbit; Hill truncated at 7 harmonics, RK4 at
        // ≥ 2048 steps per period: they agree to far better than the 1e-3.
        let d = multiplier_distance(&hill.multipliers, &mono.multipliers)
            .max(multiplier_distance(&mono.multipliers, &hill.multipliers));
        worst = worst.max(d);
        assert!(
            d < 1e-3,
            "Omega = {}: Hill {:?} vs monodromy {:?}",
            q.omega,
            hill.multipliers,
            mono.multipliers
        );
        if (mono.max_multiplier - 1.0).abs() > 1e-3 {
            assert_eq!(hill.stable, mono.stable, "Omega = {}", q.omega);
        }
    }
    println!(
        "nh = 7: Hill vs monodromy, worst multiplier distance {worst:.2e} over {} points",
        c.points.len()
    );
}

/// Where g = ∂f/∂v is smooth (the paper sweep's pure-stick points), `floquet` builds Hill's
/// matrix with fewer harmonics than the solution's nh = 12; its multipliers are those of the
/// full 75 × 75 matrix. The tolerance: the reduced matrix drops harmonics of g holding at most
/// 1e-24 of its energy (1e-12 in amplitude), which moves the multipliers by about that much
/// (times |dμ/dg| = O(T)); 1e-9 leaves room for the eigensolver's round-off on two sizes.
#[test]
fn reduced_hill_matrix_gives_the_full_matrix_multipliers() {
    let params = Params::default();
    let settings = HbmSettings::default();
    let cfg = SweepConfig {
        params: params.clone(),
        settings,
        range: OmegaRange::new(0.5, 1.0, 0.01).unwrap(),
        direction: Direction::Auto,
    };
    let mut ev = CpuEvaluator::new(settings.samples, settings.harmonics);
    let result = sweep(&mut ev, &cfg).unwrap();
    let aft = stickslip::hbm::aft::Aft::new(settings.samples);
    let mut reduced = 0;
    for p in &result.points {
        let a = &p.solution.coeffs;
        let slopes = stability::slopes_of(&params, p.omega, &settings, &aft, a);
        let spectrum = stability::SlopeSpectrum::new(&aft, &slopes);
        if spectrum.tail(settings.harmonics) > stability::HILL_TAIL_LIMIT {
            continue;
        }
        let Ok(full) = stability::hill(&params, p.omega, &settings, &aft, &slopes) else {
            continue;
        };
        let k = spectrum.reduced_harmonics(settings.harmonics);
        reduced += usize::from(k < settings.harmonics);
        let st = stability::floquet(&params, p.omega, &settings, &aft, &slopes, a).unwrap();
        let d = multiplier_distance(&st.multipliers, &full.multipliers)
            .max(multiplier_distance(&full.multipliers, &st.multipliers));
        assert!(
            d <= 1e-9,
            "Omega = {} (k = {k}): {:?} vs {:?}",
            p.omega,
            st.multipliers,
            full.multipliers
        );
        assert_eq!(st.stable, full.stable);
    }
    // Most pure-stick points need far fewer than 12 harmonics of g.
    assert!(reduced >= 20, "only {reduced} points used a reduced matrix");
}

/// Classical RK4 with `steps` fixed steps per period on the model's state equations, from
/// z(0) = z0: the state at the end of every period (periods + 1 rows).
fn rk4_periods(model: &StateSpace, z0: &[f64], periods: usize, steps: usize) -> Vec<Vec<f64>> {
    let n = z0.len();
    let h = std::f64::consts::TAU / model.omega / steps as f64;
    let mut z = z0.to_vec();
    let mut out = vec![z.clone()];
    let (mut k1, mut k2, mut k3, mut k4, mut t) = (
        vec![0.0; n],
        vec![0.0; n],
        vec![0.0; n],
        vec![0.0; n],
        vec![0.0; n],
    );
    for p in 0..periods {
        for s in 0..steps {
            let tau = (p * steps + s) as f64 * h;
            model.rates(tau, &z, &mut k1);
            for i in 0..n {
                t[i] = z[i] + 0.5 * h * k1[i];
            }
            model.rates(tau + 0.5 * h, &t, &mut k2);
            for i in 0..n {
                t[i] = z[i] + 0.5 * h * k2[i];
            }
            model.rates(tau + 0.5 * h, &t, &mut k3);
            for i in 0..n {
                t[i] = z[i] + h * k3[i];
            }
            model.rates(tau + h, &t, &mut k4);
            for i in 0..n {
                z[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
            }
        }
        out.push(z.clone());
    }
    out
}

#[test]
fn time_integration_leaves_an_unstable_point_and_stays_on_a_stable_one() {
    let p = duffing();
    let settings = HbmSettings::new(7, 64).unwrap();
    let c = duffing_curve(7, 64, &ArclengthSettings::default());
    let folds = fold_indices(&c);
    let (f1, f2) = (folds[0].min(folds[1]), folds[0].max(folds[1]));
    // The most unstable middle-branch point, and the stable upper-branch point nearest in Ω.
    let unstable = c.points[f1 + 1..f2]
        .iter()
        .max_by(|a, b| {
            let m = |q: &ContinuationPoint| q.stability.as_ref().unwrap().max_multiplier;
            m(a).total_cmp(&m(b))
        })
        .unwrap();
    assert!(!unstable.stability.as_ref().unwrap().stable);
    let stable = c.points[..f1]
        .iter()
        .min_by(|a, b| {
            (a.omega - unstable.omega)
                .abs()
                .total_cmp(&(b.omega - unstable.omega).abs())
        })
        .unwrap();
    assert!(stable.stability.as_ref().unwrap().stable);
    let periods = 150;
    // Two integrators of the model's state equations (state [x, x']): the project's DOPRI5,
    // at rtol 1e-11; and a fixed-step RK4 (1024 steps per period, local error ~1e-12 per
    // period).
    let deviation = |states: &[Vec<f64>], z0: &[f64]| {
        states
            .iter()
            .map(|z| {
                z.iter()
                    .zip(z0)
                    .map(|(a, b)| (a - b).powi(2))
                    .sum::<f64>()
                    .sqrt()
            })
            .fold(0.0, f64::max)
    };
    let run = |q: &ContinuationPoint| -> (f64, f64) {
        let z0 = state_from_coeffs(&p, q.omega, &settings, &q.coeffs);
        let scale = z0.iter().map(|x| x * x).sum::<f64>().sqrt();
        let model = StateSpace::new(&p, q.omega);
        let rk4 = deviation(&rk4_periods(&model, &z0, periods, 1024), &z0);
        let rhs = Smooth::new(&p, q.omega);
        let y0 = z0.clone();
        let period = std::f64::consts::TAU / q.omega;
        let tol = Tolerances {
            rtol: 1e-11,
            atol: 1e-13,
        };
        let mut stepper = Dopri5::new(&rhs, 0.0, &y0, tol, period / 16.0, 0.0);
        let mut states = vec![y0.to_vec()];
        for k in 1..=periods {
            stepper.advance_to(&rhs, k as f64 * period).unwrap();
            states.push(stepper.y.clone());
        }
        let dopri = deviation(&states, &y0);
        // Both integrators give the same verdict (and, while on the orbit, the same numbers).
        assert_eq!(
            rk4 < 1e-5 * scale,
            dopri < 1e-5 * scale,
            "Omega = {}: RK4 {rk4:.3e}, DOPRI5 {dopri:.3e}",
            q.omega
        );
        (dopri, scale)
    };
    let (dev_s, scale_s) = run(stable);
    // Stable: the orbit returns to its start each period, to the HB truncation error of
    // nh = 7 (the neglected harmonics ≥ 9) plus the integrator's: measured ~3e-6 of the
    // orbit's size, under the 1e-5 bound.
    assert!(
        dev_s < 1e-5 * scale_s,
        "stable point Omega = {}: deviation {dev_s}",
        stable.omega
    );
    let (dev_u, scale_u) = run(unstable);
    // Unstable (|μ| ≈ 1.4 per period): the tiny initial error grows until the motion has left
    // the orbit by a fraction of its size.
    assert!(
        dev_u > 0.1 * scale_u,
        "unstable point Omega = {}: deviation {dev_u} only",
        unstable.omega
    );
    println!(
        "time integration over {periods} periods: stable Omega = {:.4} stays within {dev_s:.1e}, unstable Omega = {:.4} leaves by {dev_u:.2}",
        stable.omega, unstable.omega
    );
}

#[test]
fn lanes_advance_together_as_they_would_alone() {
    let settings = HbmSettings::new(3, 32).unwrap();
    let range = OmegaRange::new(0.5, 2.0, 0.01).unwrap();
    let cfg = ArclengthSettings::default();
    let mut weak = duffing();
    weak.force = 0.2;
    let specs = [
        CurveSpec {
            params: duffing(),
            omega: 0.5,
            direction: Branch::Up,
            start: None,
        },
        CurveSpec {
            params: weak.clone(),
            omega: 2.0,
            direction: Branch::Down,
            start: None,
        },
    ];
    let mut ev = CpuEvaluator::new(32, 3);
    let together = trace_batch(
        &mut Solver::borrowing(&mut ev, settings),
        &range,
        &cfg,
        &specs,
    )
    .unwrap();
    for (spec, t) in specs.iter().zip(&together) {
        let alone = trace(
            &mut Solver::borrowing(&mut ev, settings),
            &range,
            &cfg,
            spec,
        )
        .unwrap();
        assert_eq!(alone.points.len(), t.points.len());
        for (a, b) in alone.points.iter().zip(&t.points) {
            // Each lane's arithmetic does not depend on the others: identical results.
            assert_eq!(a.omega, b.omega);
            assert_eq!(a.coeffs, b.coeffs);
        }
        assert_eq!(alone.labels, t.labels);
    }
    // The weaker forcing (F = 0.2) has no fold at all for ζ = 0.05? The closed form decides.
    let expected = closed_form_folds(&weak).len();
    assert_eq!(fold_indices(&together[1]).len(), expected);
}

fn paper_case(params: Params, name: &str) {
    let settings = HbmSettings::default();
    let range = OmegaRange::new(0.12, 1.0, 0.002).unwrap();
    let mut ev = CpuEvaluator::new(settings.samples, settings.harmonics);
    let cfg = SweepConfig {
        params: params.clone(),
        settings,
        range,
        direction: Direction::Both,
    };
    let grid = sweep(&mut ev, &cfg).unwrap();
    let branch = |b: Branch| -> Vec<(f64, Vec<f64>)> {
        let mut v: Vec<(f64, Vec<f64>)> = grid
            .points
            .iter()
            .filter(|p| p.branch == b && p.solution.converged())
            .map(|p| (p.omega, p.solution.coeffs.clone()))
            .collect();
        v.sort_by(|a, b| a.0.total_cmp(&b.0));
        v
    };
    let (up, down) = (branch(Branch::Up), branch(Branch::Down));
    // The grid is unique at Ω where the up and down sweeps agree.
    let unique: Vec<(f64, Vec<f64>)> = up
        .iter()
        .filter(|(w, a)| {
            down.iter()
                .find(|(v, _)| v == w)
                .is_some_and(|(_, b)| a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-7))
        })
        .cloned()
        .collect();
    let unique_at = |w: f64| unique.iter().any(|(v, _)| (v - w).abs() < 1e-12);
    let al_cfg = SweepConfig {
        direction: Direction::Auto,
        ..cfg
    };
    let result = arclength_sweep(
        &mut Solver::borrowing(&mut ev, al_cfg.settings),
        &al_cfg,
        &ArclengthSettings::default(),
    )
    .unwrap();
    assert_eq!(result.curves.len(), 1);
    let c = &result.curves[0];
    assert_eq!(c.end, EndReason::LeftRange, "{name}");
    let (lo, hi) = c
        .points
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), p| {
            (l.min(p.omega), h.max(p.omega))
        });
    assert_eq!((lo, hi), (0.12, 1.0), "{name}: the curve spans the range");
    // Where the grid is unique (both neighbours), the curve must be on the grid's solution.
    // ... and where the curve itself is single-valued: no other segment crosses its Ω (a fold
    // pair can fit inside one grid cell, where the neighbours agree but the cell does not).
    let crossings = |w: f64| {
        c.points
            .windows(2)
            .filter(|s| (s[0].omega - w) * (s[1].omega - w) < 0.0)
            .count()
    };
    let mut newton = Newton::new(settings);
    let fold_omegas: Vec<f64> = fold_indices(c).iter().map(|&i| c.points[i].omega).collect();
    let mut compared = 0;
    for p in &c.points {
        if crossings(p.omega) > 0 {
            continue;
        }
        let j = up.iter().position(|g| g.0 >= p.omega).unwrap_or(0);
        if j < 1 || !unique_at(up[j].0) || !unique_at(up[j - 1].0) {
            continue;
        }
        // The bound uses the grid cells around Ω: none of them may hold a fold of the curve.
        let cells = (up[j.saturating_sub(2)].0, up[(j + 1).min(up.len() - 1)].0);
        if fold_omegas.iter().any(|&f| f >= cells.0 && f <= cells.1) {
            continue;
        }
        // The grid's own step to Ω from the grid solution below it (the linear interpolation
        // of its neighbours as the guess): Newton at fixed Ω, as the grid sweep does.
        let t = (p.omega - up[j - 1].0) / (up[j].0 - up[j - 1].0);
        let guess: Vec<f64> = up[j - 1]
            .1
            .iter()
            .zip(&up[j].1)
            .map(|(x, y)| x + t * (y - x))
            .collect();
        let sol = newton
            .solve(
                &mut ev,
                &[Point {
                    omega: p.omega,
                    params: params.clone(),
                }],
                &guess,
            )
            .unwrap()
            .remove(0);
        assert!(
            sol.converged(),
            "{name}: the grid step to Omega = {} failed",
            p.omega
        );
        let err = sol
            .coeffs
            .iter()
            .zip(&p.coeffs)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max);
        // Two solutions of R = 0 to ‖R‖ ≤ 1e-10 (eq. 30): equal to ~‖J⁻¹‖·1e-10, well below 1e-6.
        assert!(
            err <= 1e-6,
            "{name}: Omega = {}: |a_arclength - a_grid| = {err:.3e}",
            p.omega
        );
        compared += 1;
    }
    assert!(
        compared * 2 > c.points.len(),
        "{name}: only {compared} of {} points compared",
        c.points.len()
    );
    // Stability everywhere.
    for p in &c.points {
        let s = p
            .stability
            .as_ref()
            .unwrap_or_else(|| panic!("{name}: no stability at {}", p.omega));
        assert!(s.max_multiplier.is_finite() && s.multipliers.len() == 3);
    }
    // Folds and instabilities: the labels list exactly what the curve shows.
    // Turning points of Ω among the stepped points (the refined fold points left out).
    let stepped: Vec<&ContinuationPoint> = c.points.iter().filter(|p| !p.refined).collect();
    let turns = stepped
        .windows(2)
        .filter(|w| w[0].d_omega_ds * w[1].d_omega_ds < 0.0)
        .count();
    let folds = fold_indices(c);
    let unstable = c
        .points
        .iter()
        .filter(|p| !p.stability.as_ref().unwrap().stable)
        .count();
    let changes = c
        .points
        .windows(2)
        .filter(|w| {
            w[0].stability.as_ref().unwrap().stable != w[1].stability.as_ref().unwrap().stable
        })
        .count();
    assert_eq!(
        turns,
        folds.len(),
        "{name}: every turning point is labelled"
    );
    if folds.is_empty() && unstable == 0 {
        println!("{name}: no fold and no instability in Omega 0.12..1.0 (dΩ/ds keeps its sign, every max|μ| < 1)");
        assert!(c.labels.is_empty());
    } else {
        println!(
            "{name}: {} folds at {:?}, {unstable} unstable points, labels {:?}",
            folds.len(),
            folds.iter().map(|&i| c.points[i].omega).collect::<Vec<_>>(),
            c.labels
                .iter()
                .map(|l| (l.kind, l.omega))
                .collect::<Vec<_>>()
        );
        assert!(!c.labels.is_empty());
        // Every change of stability between points is explained by a label there.
        assert!(
            changes <= 2 * c.labels.len() + folds.len(),
            "{name}: {changes} changes, labels {:?}",
            c.labels
        );
    }
}

#[test]
fn paper_case_tanh_arclength_agrees_with_the_grid() {
    paper_case(Params::default(), "paper case (tanh)");
}

#[test]
fn paper_case_decaying_law_arclength_agrees_with_the_grid() {
    paper_case(
        Params {
            friction: FrictionKind::Decaying,
            mu_k: 0.9,
            ..Params::default()
        },
        "decaying law, mu_k = 0.9",
    );
}

#[test]
fn cli_writes_the_curve_with_s_stability_and_labels() {
    let out = std::env::temp_dir().join(format!("stickslip-arclength-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let st = std::process::Command::new(env!("CARGO_BIN_EXE_stickslip"))
        .args([
            "sweep",
            "--system",
            "duffing",
            "--zeta",
            "0.05",
            "--gamma",
            "0.1",
            "--force",
            "0.5",
            "--harmonics",
            "3",
            "--samples",
            "32",
            "--omega",
            "0.5:2:0.01",
            "--direction",
            "up",
            "--continuation",
            "arclength",
            "--no-plots",
            "--quiet",
            "--out",
        ])
        .arg(&out)
        .status()
        .unwrap();
    assert!(st.success());
    let t = stickslip::results::write::Table::read(&out.join("sweep.csv")).unwrap();
    let n = t.header.len();
    assert_eq!(&t.header[n - 3..], ["stable", "max_multiplier", "s"]);
    let s = t.f64_column("s").unwrap();
    assert!(
        s.windows(2).all(|w| w[1] > w[0]),
        "s increases along the curve"
    );
    let stable = t.str_column("stable").unwrap();
    assert!(stable.contains(&"false") && stable.contains(&"true"));
    let w = t.f64_column("omega").unwrap();
    assert!(
        w.windows(2).any(|x| x[1] < x[0]),
        "the curve turns back in Omega"
    );
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("sweep.json")).unwrap()).unwrap();
    assert_eq!(json["continuation"], "arclength");
    let labels = json["stability"]["labels"].as_array().unwrap();
    assert_eq!(labels.iter().filter(|l| l["kind"] == "fold").count(), 2);
    assert_eq!(
        json["stability"]["points"].as_array().unwrap().len(),
        t.rows.len()
    );
    assert!(json["stability"]["points"][0]["leading_multiplier"]["re"].is_number());
    assert_eq!(json["arclength"]["curves"][0]["end"], "left-range");
    // Bad continuation input is refused before any work, naming the flag.
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_stickslip"))
        .args([
            "sweep",
            "--omega",
            "0.5:1:0.1",
            "--continuation",
            "spline",
            "--out",
        ])
        .arg(out.join("never"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("continuation"));
    assert!(!out.join("never").exists());
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_stickslip"))
        .args([
            "sweep",
            "--omega",
            "0.5:1:0.1",
            "--continuation",
            "arclength",
            "--ds",
            "-0.1",
            "--out",
        ])
        .arg(out.join("never"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("ds"));
    std::fs::remove_dir_all(&out).unwrap();
}

/// An evaluator that returns the CPU's numbers rounded to f32, as a device backend does.
struct SinglePrecision(CpuEvaluator);

impl stickslip::Evaluator for SinglePrecision {
    fn info(&self) -> stickslip::eval::BackendInfo {
        self.0.info()
    }
    fn evaluate(
        &mut self,
        batch: &stickslip::eval::Batch,
        out: &mut stickslip::eval::Evaluation,
    ) -> stickslip::Result<()> {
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

#[test]
fn a_single_precision_evaluator_is_polished_to_the_same_curve() {
    let settings = HbmSettings::new(3, 32).unwrap();
    let range = OmegaRange::new(0.5, 2.0, 0.01).unwrap();
    let cfg = ArclengthSettings::default();
    let spec = CurveSpec {
        params: duffing(),
        omega: 0.5,
        direction: Branch::Up,
        start: None,
    };
    let f64_curve = trace(
        &mut Solver::new(Box::new(CpuEvaluator::new(32, 3)), settings),
        &range,
        &cfg,
        &spec,
    )
    .unwrap();
    let mut device = SinglePrecision(CpuEvaluator::new(32, 3));
    let f32_curve = trace(
        &mut Solver::borrowing(&mut device, settings),
        &range,
        &cfg,
        &spec,
    )
    .unwrap();
    assert_eq!(f32_curve.end, EndReason::LeftRange);
    // Every point polished in f64 to eq. (30)'s ε.
    assert!(f32_curve.points.iter().all(|p| p.residual <= settings.tol));
    let folds =
        |c: &Curve| -> Vec<f64> { fold_indices(c).iter().map(|&i| c.points[i].omega).collect() };
    let (a, b) = (folds(&f64_curve), folds(&f32_curve));
    assert_eq!(a.len(), 2);
    assert_eq!(b.len(), 2);
    for (x, y) in a.iter().zip(&b) {
        // The fold of the same f64 equations, located from slightly different points.
        assert!((x - y).abs() < 1e-8, "{x} vs {y}");
    }
}
