//! The core issue's must-shows, each against an independent reference.

mod problems;

use problems::*;
use stickslip::analytic::{den_hartog, linear_means, one_term::one_term, stick};
use stickslip::hbm::jacobian::jacobian_direct;
use stickslip::model::Operators;
use stickslip::newton::AssemblyScratch;
use stickslip::results::{Summary, Waveforms};
use stickslip::sweep::{robust_start, sweep, Branch, Direction, SweepConfig};
use stickslip::*;

fn residue(
    ev: &mut CpuEvaluator,
    p: &Params,
    w: f64,
    s: &HbmSettings,
    a: &[f64],
) -> (Vec<f64>, Vec<f64>) {
    problems::evaluate_one(ev, p, w, s, a)
}

fn solve_at(p: &Params, w: f64, s: &HbmSettings) -> Solution {
    let mut solver = stickslip::solver::Solver::cpu(*s);
    let (sol, _) = robust_start(&mut solver, p, w).unwrap();
    assert!(sol.converged(), "no converged start at {w}: {sol:?}");
    sol
}

/// Must-show 1: the MHBM reproduces eq. (6)'s means exactly on the linear variant.
#[test]
fn linear_means_are_exact_at_every_omega() {
    let p = linear_case();
    let s = HbmSettings::default();
    let (m1, m2) = linear_means(&p);
    assert_eq!((m1, m2), (0.625, 0.5));
    let cfg = SweepConfig {
        params: p.clone(),
        settings: s,
        range: OmegaRange::new(0.1, 1.5, 0.01).unwrap(),
        direction: Direction::Auto,
    };
    let mut ev = CpuEvaluator::new(s.samples, s.harmonics);
    let r = sweep(&mut ev, &cfg).unwrap();
    assert_eq!(r.failed(), 0);
    for pt in &r.points {
        let sm = Summary::from_coeffs(&p, pt.omega, &s, &pt.solution.coeffs);
        // The system is linear, so the harmonic balance is exact for the mean; 1e-9 allows for
        // the Newton tolerance ε = 1e-10 divided by 2ζ1 = 0.8 and rounding.
        assert!(
            (sm.d1p_mean - 0.625).abs() < 1e-9,
            "Omega {}: {}",
            pt.omega,
            sm.d1p_mean
        );
        assert!(
            (sm.d2_mean - 0.5).abs() < 1e-9,
            "Omega {}: {}",
            pt.omega,
            sm.d2_mean
        );
    }
}

/// Must-show 2: the analytic Jacobian matches central finite differences for every model and
/// law, and the fast form equals the direct eq. (27).
#[test]
fn jacobian_matches_finite_differences_and_the_direct_form() {
    for (name, p, w) in all_models() {
        let s = HbmSettings::default();
        let dim = s.n_coeffs();
        let sol = solve_at(&p, w, &s);
        // A point near, not at, the solution: the Jacobian must hold everywhere.
        let a: Vec<f64> = sol
            .coeffs
            .iter()
            .enumerate()
            .map(|(i, x)| x + 1e-3 * ((i as f64 * 0.7).sin()))
            .collect();
        let mut ev = CpuEvaluator::new(s.samples, s.harmonics);
        let (_, slopes) = residue(&mut ev, &p, w, &s, &a);
        let ops = Operators::new(&p, w, &s);
        let aft = hbm::aft::Aft::new(s.samples);
        let mut ws = AssemblyScratch::new(&aft, s.harmonics);
        let fast = ws.jacobian(&aft, &ops, &slopes).to_vec();
        let direct = jacobian_direct(&ops, &slopes);
        let scale = fast.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        for (f, d) in fast.iter().zip(&direct) {
            // Same sums in another order: agreement to rounding (1e-12 of the largest entry).
            assert!(
                (f - d).abs() <= 1e-12 * scale,
                "{name}: fast {f} vs direct {d}"
            );
        }
        // Central differences, column by column. h balances truncation (h²·|R'''|, large for
        // σ = 50) against rounding (ε·|R|/h); the relative column error is then ~1e-8.
        for j in 0..dim {
            let h = 1e-6 * (1.0 + a[j].abs());
            let mut ap = a.clone();
            let mut am = a.clone();
            ap[j] += h;
            am[j] -= h;
            let (rp, _) = residue(&mut ev, &p, w, &s, &ap);
            let (rm, _) = residue(&mut ev, &p, w, &s, &am);
            let col_fd: Vec<f64> = rp
                .iter()
                .zip(&rm)
                .map(|(x, y)| (x - y) / (2.0 * h))
                .collect();
            let col: Vec<f64> = (0..dim).map(|i| fast[i * dim + j]).collect();
            let err = linalg::norm(
                &col_fd
                    .iter()
                    .zip(&col)
                    .map(|(x, y)| x - y)
                    .collect::<Vec<_>>(),
            );
            let nrm = linalg::norm(&col).max(1e-300);
            assert!(
                err / nrm < 1e-6,
                "{name}: column {j}: relative error {}",
                err / nrm
            );
        }
    }
}

/// Must-show 3: the mean friction torque carries the mean torque at every converged point.
#[test]
fn mean_friction_torque_equals_mean_torque() {
    let (p, s, range) = paper_case();
    let mut ev = CpuEvaluator::new(s.samples, s.harmonics);
    let r = sweep(
        &mut ev,
        &SweepConfig {
            params: p.clone(),
            settings: s,
            range,
            direction: Direction::Down,
        },
    )
    .unwrap();
    assert_eq!(r.failed(), 0);
    for pt in &r.points {
        let wf = Waveforms::from_coeffs(&p, pt.omega, &s, &pt.solution.coeffs);
        let mean = wf.tf.iter().sum::<f64>() / wf.tf.len() as f64;
        // R0 = c0 − T_m is part of ‖R‖ ≤ ε = 1e-10.
        assert!(
            (mean - p.tm).abs() < 1e-9,
            "Omega {}: mean T_f = {mean}",
            pt.omega
        );
    }
}

/// Must-show 4: the simplified system against the one-term closed form.
#[test]
fn simplified_system_matches_the_one_term_closed_form() {
    let (p, s12) = simplified_case();
    let s1 = HbmSettings {
        harmonics: 1,
        ..s12
    };
    for k in 0..=14 {
        let w = 0.3 + 0.05 * k as f64;
        let ot = one_term(&p, w).expect("continuous slip for Tp = 4.5");
        // nh = 1: δ1' = a0 + a1 sin + a2 cos = A + B sin(Ωτ + φ).
        let a = solve_at(&p, w, &s1).coeffs;
        let (aa, bb, phi) = (a[0], a[1].hypot(a[2]), a[2].atan2(a[1]));
        for (what, x, y) in [
            ("A", aa, ot.mean_velocity),
            ("B", bb, ot.amplitude),
            ("phi", phi, ot.phase),
        ] {
            // 0.5 % as the issue asks; the residual difference is the σ-smoothing of the law.
            assert!(
                (x / y - 1.0).abs() < 5e-3,
                "Omega {w}: {what} = {x} vs eq. (17) {y}"
            );
        }
        // nh = 12: δ2's max and min against eq. (18) at eq. (17)'s switching times, with the
        // same 12 harmonics of T_f. 1 %: the MHBM also keeps the sub-system coupling through
        // the harmonics of δ1' that eq. (17) drops.
        let sol = solve_at(&p, w, &s12);
        let sm = Summary::from_coeffs(&p, w, &s12, &sol.coeffs);
        let (mx, mn) = ot.d2_max_min(p.zeta, p.tm, 12, 4096);
        let range = mx - mn;
        assert!(
            (sm.d2_max - mx).abs() < 1e-2 * range.max(mx.abs()),
            "Omega {w}: d2_max {} vs eq. (18) {mx}",
            sm.d2_max
        );
        assert!(
            (sm.d2_min - mn).abs() < 1e-2 * range.max(mn.abs()),
            "Omega {w}: d2_min {} vs eq. (18) {mn}",
            sm.d2_min
        );
    }
    // Figs. 9-10: the motion sticks, and the closed form says so rather than giving a number.
    let sticky = Params {
        i1: 0.04,
        tp: 1.0,
        ..p
    };
    let e = one_term(&sticky, 0.5).unwrap_err();
    assert!(e.0.contains("sticks"), "{e}");
}

fn local_maxima(w: &[f64], y: &[f64]) -> Vec<f64> {
    (1..y.len() - 1)
        .filter(|&i| y[i] > y[i - 1] && y[i] >= y[i + 1])
        .map(|i| w[i])
        .collect()
}

/// Must-show 5: the paper's case.
#[test]
fn paper_case_sweep() {
    let (p, s, range) = paper_case();
    let mut ev = CpuEvaluator::new(s.samples, s.harmonics);
    let cfg = SweepConfig {
        params: p.clone(),
        settings: s,
        range,
        direction: Direction::Both,
    };
    let both = sweep(&mut ev, &cfg).unwrap();
    assert_eq!(both.failed(), 0, "every point converges");
    // Down from 1.0 starts in pure stick (eq. 37) from zeros.
    let down_start = both
        .starts
        .iter()
        .find(|x| x.branch == Branch::Down)
        .unwrap();
    assert!(
        down_start.in_pure_stick && down_start.omega == 1.0,
        "{down_start:?}"
    );
    assert_eq!(down_start.method, "zeros");
    let auto = sweep(
        &mut ev,
        &SweepConfig {
            direction: Direction::Auto,
            ..cfg
        },
    )
    .unwrap();
    assert!(auto.starts[0].in_pure_stick, "auto starts in pure stick");

    // The stick-slip boundary lies just above 0.5.
    let b = stick::stick_boundary(&p, &range);
    assert_eq!(b.boundaries.len(), 1, "{b:?}");
    let wb = b.boundaries[0];
    assert!(wb > 0.5 && wb < 0.56, "boundary {wb}");

    let down: Vec<_> = both
        .points
        .iter()
        .filter(|x| x.branch == Branch::Down)
        .collect();
    let up: Vec<_> = both
        .points
        .iter()
        .filter(|x| x.branch == Branch::Up)
        .collect();
    let mut w: Vec<f64> = down.iter().map(|x| x.omega).collect();
    let mut rms: Vec<f64> = down
        .iter()
        .map(|x| Summary::from_coeffs(&p, x.omega, &s, &x.solution.coeffs).d2_rms)
        .collect();
    w.reverse();
    rms.reverse();
    let peaks = local_maxima(&w, &rms);
    // The transitional peak next to the boundary, below it, near Ω ≈ 1/2.
    assert!(
        peaks.iter().any(|&x| x < wb && wb - x < 0.05),
        "transitional peak below {wb}: {peaks:?}"
    );
    // Super-harmonic peaks: the paper reads 0.32 (1/3) and 0.23 (1/4) off its Fig. 12, and
    // names 1/5 and 1/7. "Near" is ±0.015 in Ω, a quarter of the spacing between 1/4 and 1/5.
    for target in [0.32, 0.23, 1.0 / 5.0, 1.0 / 7.0] {
        assert!(
            peaks.iter().any(|&x| (x - target).abs() <= 0.015),
            "no d2_rms peak near {target}: {peaks:?}"
        );
    }
    // Up and down agree where there is no hysteresis (here: everywhere; the comparison is per
    // point, and d2_rms to 1e-6 allows for the Newton tolerance on different iterates).
    let mut differ = 0;
    for u in &up {
        let d = down.iter().find(|x| x.omega == u.omega).unwrap();
        let su = Summary::from_coeffs(&p, u.omega, &s, &u.solution.coeffs).d2_rms;
        let sd = Summary::from_coeffs(&p, d.omega, &s, &d.solution.coeffs).d2_rms;
        if (su - sd).abs() > 1e-6 {
            differ += 1;
        }
    }
    assert_eq!(differ, 0, "up and down differ at {differ} points");

    // The decaying law (α = 2, μk = 0.95 and 0.9, Fig. 17) converges at every point.
    for mu_k in [0.95, 0.9] {
        let r = sweep(
            &mut ev,
            &SweepConfig {
                params: decaying_case(mu_k),
                direction: Direction::Down,
                ..cfg
            },
        )
        .unwrap();
        assert_eq!(r.failed(), 0, "mu_k = {mu_k}");
    }
}

/// Must-show 5, symmetric case: T_m = 0, T_p = 1.0 gives a symmetric δ1' and no even harmonics.
#[test]
fn zero_mean_torque_is_symmetric() {
    let p = Params {
        tm: 0.0,
        tp: 1.0,
        ..Default::default()
    };
    let s = HbmSettings::default();
    let mut ev = CpuEvaluator::new(s.samples, s.harmonics);
    let r = sweep(
        &mut ev,
        &SweepConfig {
            params: p.clone(),
            settings: s,
            range: OmegaRange::new(0.12, 1.0, 0.01).unwrap(),
            direction: Direction::Auto,
        },
    )
    .unwrap();
    assert_eq!(r.failed(), 0);
    for pt in &r.points {
        let wf = Waveforms::from_coeffs(&p, pt.omega, &s, &pt.solution.coeffs);
        let sm = Summary::from_waveforms(&p, &wf);
        assert!(
            (sm.d1p_max + sm.d1p_min).abs() < 1e-6,
            "Omega {}: {} {}",
            pt.omega,
            sm.d1p_max,
            sm.d1p_min
        );
        // Even harmonics of T_f (and its mean) vanish for a half-wave symmetric response.
        let c = &wf.tf_coeffs;
        assert!(c[0].abs() < 1e-9);
        for n in (2..=s.harmonics).step_by(2) {
            assert!(
                c[2 * n - 1].hypot(c[2 * n]) < 1e-7,
                "Omega {}: |c_{n}| = {}",
                pt.omega,
                c[2 * n - 1].hypot(c[2 * n])
            );
        }
    }
}

/// Must-show 6: Den Hartog, MHBM nh = 12, 24, 48 against the non-stop closed form.
#[test]
fn den_hartog_converges_to_the_closed_form_as_harmonics_grow() {
    let p = den_hartog_case();
    // Den Hartog's non-stop motion holds only on a band below resonance for F/P = 0.8 > π/4.
    let omegas: Vec<f64> = (0..=40).map(|i| 0.6 + 0.01 * i as f64).collect();
    let valid: Vec<f64> = omegas
        .iter()
        .copied()
        .filter(|&w| den_hartog::non_stop(p.tp, w).is_ok())
        .collect();
    assert!(
        valid.len() >= 15,
        "the non-stop band [0.78, 1) on this grid: {valid:?}"
    );
    println!(
        "{:>6} {:>10} {:>12} {:>12} {:>12}",
        "Omega", "closed", "nh=12", "nh=24", "nh=48"
    );
    let mut mean_err = [0.0f64; 3];
    for &w in &valid {
        let exact = den_hartog::non_stop(p.tp, w).unwrap().magnification;
        let mut row = Vec::new();
        for (k, nh) in [12usize, 24, 48].into_iter().enumerate() {
            // σ grows with nh so that the smoothing stays below the truncation error.
            let s = HbmSettings {
                harmonics: nh,
                samples: 1024,
                ..Default::default()
            };
            let pp = Params {
                sigma: 50.0 * nh as f64 / 12.0,
                ..p.clone()
            };
            let sol = solve_at(&pp, w, &s);
            let m = Summary::from_coeffs(&pp, w, &s, &sol.coeffs)
                .magnification
                .unwrap();
            mean_err[k] += (m / exact - 1.0).abs() / valid.len() as f64;
            row.push(m);
        }
        println!(
            "{w:>6.2} {exact:>10.5} {:>12.5} {:>12.5} {:>12.5}",
            row[0], row[1], row[2]
        );
    }
    println!("mean relative error (nh = 12, 24, 48): {mean_err:?}");
    assert!(
        mean_err[1] < mean_err[0] && mean_err[2] < mean_err[1],
        "error shrinks: {mean_err:?}"
    );
    // The harmonic balance of a Coulomb contact converges only at first order in 1/nh (the
    // truncated velocity ripples through zero near each reversal, Gibbs-like), so a fourfold nh
    // should cut the error about fourfold; require at least threefold.
    assert!(
        mean_err[0] / mean_err[2] > 3.0,
        "first-order convergence: {mean_err:?}"
    );
}
