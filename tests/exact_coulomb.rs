//! Exact Coulomb friction in the harmonic balance (`--friction coulomb`, `hbm::dlft`) against
//! independent references: the stuck linear system in closed form, the event-driven exact
//! Coulomb integration, the pure-stick boundary of eq. (37), and itself under another penalty.

mod problems;

use stickslip::analytic::stick::is_pure_stick;
use stickslip::eval::{Batch, Evaluation, Evaluator, Point};
use stickslip::hbm::dlft;
use stickslip::integrate::steady::{state_from_coeffs, steady_state, Initial};
use stickslip::integrate::{IntegrationSettings, Method};
use stickslip::model::Operators;
use stickslip::params::OmegaRange;
use stickslip::results::summary::Summary;
use stickslip::sweep::{sweep, Direction, SweepConfig};
use stickslip::{CpuEvaluator, FrictionKind, HbmSettings, Params, System};

fn paper_coulomb() -> Params {
    Params {
        friction: FrictionKind::Coulomb,
        ..Params::default()
    }
}

fn den_hartog_coulomb() -> Params {
    Params {
        system: System::DenHartog,
        friction: FrictionKind::Coulomb,
        zeta: 0.0,
        tm: 0.0,
        tp: 1.25,
        ..Params::default()
    }
}

fn run_sweep(
    params: &Params,
    settings: HbmSettings,
    range: OmegaRange,
) -> stickslip::sweep::SweepResult {
    let mut ev = CpuEvaluator::new(settings.samples, settings.harmonics);
    sweep(
        &mut ev,
        &SweepConfig {
            params: params.clone(),
            settings,
            range,
            direction: Direction::Auto,
        },
    )
    .unwrap()
}

/// In pure stick (Table 1 at Ω = 0.9, eq. 37 holds) the unknowns are exactly zero, the slip
/// is exactly zero at every sample, and δ2 is the stuck one-mass oscillator of eq. (33)-(34).
#[test]
fn pure_stick_is_the_stuck_linear_system_exactly() {
    let p = paper_coulomb();
    let settings = HbmSettings::new(24, 512).unwrap();
    for omega in [0.7, 0.9, 0.95] {
        assert!(
            is_pure_stick(&p, omega),
            "Omega = {omega} is pure stick by eq. (37)"
        );
        let mut solver = stickslip::solver::Solver::cpu_sequential(settings);
        let s = solver
            .solve_one(&p, omega, &vec![0.0; settings.n_coeffs()])
            .unwrap();
        assert!(s.converged());
        // The unknowns (the slip's harmonics) are zero up to the rounding of R(0) = M·q̂ − Q
        // that the first Newton step sees (~1e-17); the slip at the samples, (λ − f)/ε, is
        // zero exactly: no slip at all, not a small one.
        assert!(s.coeffs.iter().all(|&x| x.abs() <= 1e-15), "{:?}", s.coeffs);
        let sum = Summary::from_coeffs(&p, omega, &settings, &s.coeffs);
        assert_eq!(
            (sum.d1p_max, sum.d1p_min, sum.stick_fraction),
            (0.0, 0.0, 1.0)
        );
        // Stuck: (I1 + 1)·Ω²·δ2'' + 2ζΩ·δ2' + δ2 = T_m + T_p·sin τ, so δ2 rms =
        // sqrt(T_m² + (T_p/|1 − (I1 + 1)Ω² + 2iζΩ|)²/2). Only rounding separates the two
        // (1e-12: a few hundred f64 operations on O(1) numbers).
        let den =
            ((1.0 - (p.i1 + 1.0) * omega * omega).powi(2) + (2.0 * p.zeta * omega).powi(2)).sqrt();
        let rms = (p.tm * p.tm + 0.5 * (p.tp / den).powi(2)).sqrt();
        assert!(
            (sum.d2_rms - rms).abs() <= 1e-12 * rms,
            "Omega = {omega}: d2_rms {} against the stuck closed form {rms}",
            sum.d2_rms
        );
    }
}

/// Table 1 with nh = 24: d2_rms within 0.5 % of the event-driven exact-Coulomb integration
/// (the issue's criterion) at the paper's stick-slip frequencies and in pure stick.
#[test]
fn table1_matches_the_event_driven_coulomb_integration() {
    let p = paper_coulomb();
    let settings = HbmSettings::new(24, 512).unwrap();
    let result = run_sweep(&p, settings, OmegaRange::new(0.12, 1.0, 0.002).unwrap());
    assert_eq!(result.failed(), 0);
    let integration = IntegrationSettings::default();
    for omega in [0.15, 0.2, 0.25, 0.32, 0.4, 0.5, 0.9] {
        let point = result
            .points
            .iter()
            .find(|q| (q.omega - omega).abs() < 1e-9)
            .expect("the grid holds the frequency");
        let a = &point.solution.coeffs;
        let mhbm = Summary::from_coeffs(&p, omega, &settings, a);
        let initial = Initial::State(state_from_coeffs(&p, omega, &settings, a));
        let ss = steady_state(
            &p,
            omega,
            &settings,
            Method::Coulomb,
            &initial,
            &integration,
        )
        .unwrap();
        assert!(ss.is_periodic(), "Omega = {omega}: the integration settled");
        let reference = ss.summary.as_ref().expect("periodic").d2_rms;
        let rel = (mhbm.d2_rms - reference).abs() / reference;
        eprintln!(
            "Omega {omega}: d2_rms MHBM {} coulomb {reference} ({:.3} %)",
            mhbm.d2_rms,
            100.0 * rel
        );
        assert!(rel <= 5e-3, "Omega = {omega}: {:.3} % apart", 100.0 * rel);
    }
}

/// Every point of the paper's sweep (Table 1, Fig. 12) and of Den Hartog's (Fig. 18)
/// converges with the exact law, at nh = 12 and 24.
#[test]
fn every_point_of_the_paper_and_den_hartog_sweeps_converges() {
    for (name, p, range, samples) in [
        (
            "table 1",
            paper_coulomb(),
            OmegaRange::new(0.12, 1.0, 0.002).unwrap(),
            256,
        ),
        (
            "den hartog",
            den_hartog_coulomb(),
            OmegaRange::new(0.3, 2.0, 0.005).unwrap(),
            256,
        ),
    ] {
        for nh in [12, 24] {
            let r = run_sweep(
                &p,
                HbmSettings::new(nh, samples.max(4 * nh + 1).next_power_of_two()).unwrap(),
                range,
            );
            assert_eq!(
                r.failed(),
                0,
                "{name}, nh = {nh}: {} of {} failed",
                r.failed(),
                r.points.len()
            );
        }
    }
}

/// The exact law puts the sweep's pure-stick points exactly where eq. (37) does: a grid
/// point is stuck throughout (stick_fraction = 1, no slip) if and only if max|T_f| ≤ T_sf.
#[test]
fn the_sweeps_pure_stick_points_are_those_of_eq_37() {
    let settings = HbmSettings::new(24, 512).unwrap();
    for tp in [1.0, 1.5, 2.0] {
        let p = Params {
            tp,
            ..paper_coulomb()
        };
        let result = run_sweep(&p, settings, OmegaRange::new(0.12, 1.2, 0.002).unwrap());
        assert_eq!(result.failed(), 0);
        let mut stuck = 0;
        for q in &result.points {
            let s = Summary::from_coeffs(&p, q.omega, &settings, &q.solution.coeffs);
            let margin = stickslip::analytic::stick::max_stick_torque(&p, q.omega).unwrap() - 1.0;
            // Within 1e-9 of the bound the classification is rounding's to decide.
            if margin.abs() < 1e-9 {
                continue;
            }
            let pure = s.stick_fraction == 1.0 && s.d1p_max == 0.0 && s.d1p_min == 0.0;
            assert_eq!(
                pure,
                margin < 0.0,
                "Tp = {tp}, Omega = {}: pure stick {pure}, eq. (37) margin {margin:.3e}",
                q.omega
            );
            stuck += usize::from(pure);
        }
        assert!(stuck > 0, "Tp = {tp}: the range holds pure stick");
    }
}

/// Newton at one point with the operators `ops` as given (so that ε can be pinned): full
/// steps from `guess` until ‖R‖∞ ≤ 1e-13.
fn newton_with(
    ops: &Operators,
    p: &Params,
    omega: f64,
    settings: &HbmSettings,
    guess: &[f64],
) -> Vec<f64> {
    let dim = settings.n_coeffs();
    let mut cpu = CpuEvaluator::new(settings.samples, settings.harmonics);
    let pts = [Point {
        omega,
        params: p.clone(),
    }];
    let mut a = guess.to_vec();
    for _ in 0..100 {
        let mut out = Evaluation::default();
        cpu.evaluate(
            &Batch {
                settings,
                points: &pts,
                ops: std::slice::from_ref(ops),
                coeffs: &a,
            },
            &mut out,
        )
        .unwrap();
        let r = out.residues[..dim].to_vec();
        if r.iter().fold(0.0f64, |m, x| m.max(x.abs())) <= 1e-13 {
            return a;
        }
        let j = stickslip::hbm::jacobian::jacobian_direct(ops, &out.slopes[..settings.samples]);
        let jm = nalgebra::DMatrix::from_row_slice(dim, dim, &j);
        let dx = jm
            .lu()
            .solve(&nalgebra::DVector::from_vec(r))
            .expect("regular J");
        for (x, d) in a.iter_mut().zip(dx.iter()) {
            *x -= d;
        }
    }
    panic!("Newton did not converge at Omega = {omega}");
}

/// In pure stick the penalty ε does not move the converged point: two values a factor 10
/// apart give it to 1e-9 (both give a = 0). At stick-slip points the velocity-level DLFT's
/// solution moves with ε at the level of the truncation error (the stuck samples carry
/// ε·v of the band-limited slip, which rings through the stick interval); the test measures
/// that and holds it below a third of the 0.5 % agreement with the integration above.
#[test]
fn the_penalty_moves_the_converged_point_only_at_the_truncation_level() {
    let settings = HbmSettings::new(24, 512).unwrap();
    let dim = settings.n_coeffs();
    let cases = [
        // Pure stick (eq. 37).
        ("pure stick", paper_coulomb(), 0.9, 1e-9),
        // Stick-slip (Table 1).
        ("stick-slip", paper_coulomb(), 0.4, 1.7e-3),
    ];
    for (name, p, omega, limit) in cases {
        let ops = Operators::new(&p, omega, &settings);
        let eps = dlft::penalties(&ops);
        let mut robust = stickslip::solver::Solver::cpu_sequential(settings);
        let (start, _) = stickslip::sweep::robust_start(&mut robust, &p, omega).unwrap();
        assert!(start.converged(), "{name}");
        let a1 = newton_with(&ops, &p, omega, &settings, &start.coeffs);
        let mut ops10 = ops.clone();
        dlft::fill_arguments_pinned(&mut ops10, &[10.0 * eps[0]]);
        let a10 = newton_with(&ops10, &p, omega, &settings, &a1);
        let scale = a1.iter().fold(1.0f64, |m, x| m.max(x.abs()));
        let d = a1
            .iter()
            .zip(&a10)
            .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()))
            / scale;
        let s1 = Summary::from_coeffs(&p, omega, &settings, &a1);
        let s10 = Summary::from_coeffs(&p, omega, &settings, &a10);
        let drms = (s1.d2_rms - s10.d2_rms).abs() / s1.d2_rms;
        eprintln!(
            "{name}: epsilon {:.4e} and 10x: coefficients {d:.2e} apart, d2_rms {drms:.2e}",
            eps[0]
        );
        assert_eq!(a1.len(), dim);
        if limit <= 1e-9 {
            assert!(d <= limit, "{name}: {d:.2e}");
        } else {
            assert!(drms <= limit, "{name}: d2_rms moves {drms:.2e}");
        }
    }
}

/// Floquet multipliers of exact-Coulomb orbits (`stability::coulomb`) against closed forms.
/// In pure stick (Table 1, Ω = 0.9) the orbit is the stuck oscillator's: its two multipliers
/// have |μ| = exp(−2πζ/((I1 + 1)Ω)) (eq. 33 in τ = Ωt: Ω²(I1 + 1)δ'' + 2ζΩδ' + δ = …), and
/// the slip direction is held at zero by the stick (μ = 0). On Den Hartog's non-stop orbit
/// (ζ = 0: no damping, det Φ is the saltations' alone) each reversal multiplies det Φ by
/// the ratio of the accelerations after and before it, (x0Ω² − 1)/(x0Ω² + 1) from his closed
/// form, twice a period. The differences of the period map are good to ~1e-5 (the
/// integration's 1e-11 over the step 1e-6): the bounds below.
#[test]
fn exact_coulomb_multipliers_match_the_closed_forms() {
    let settings = HbmSettings::new(24, 512).unwrap();
    let p = paper_coulomb();
    let omega = 0.9;
    let mut solver = stickslip::solver::Solver::cpu_sequential(settings);
    let s = solver
        .solve_one(&p, omega, &vec![0.0; settings.n_coeffs()])
        .unwrap();
    let st =
        stickslip::stability::coulomb::coulomb_floquet(&p, omega, &settings, &s.coeffs).unwrap();
    let stuck = (-std::f64::consts::TAU * p.zeta / ((p.i1 + 1.0) * omega)).exp();
    let mods: Vec<f64> = st.multipliers.iter().map(|m| m.re.hypot(m.im)).collect();
    assert_eq!(mods.len(), 3);
    assert!((mods[0] - stuck).abs() <= 1e-5, "{mods:?} against {stuck}");
    assert!((mods[1] - stuck).abs() <= 1e-5, "{mods:?} against {stuck}");
    assert!(mods[2] <= 1e-5, "the slip direction: {mods:?}");
    assert!(st.stable);

    let p = den_hartog_coulomb();
    let range = OmegaRange::new(0.3, 0.85, 0.005).unwrap();
    let result = run_sweep(&p, settings, range);
    for omega in [0.8, 0.85] {
        let point = result
            .points
            .iter()
            .find(|q| (q.omega - omega).abs() < 1e-9)
            .unwrap();
        assert!(point.solution.converged());
        let st = stickslip::stability::coulomb::coulomb_floquet(
            &p,
            omega,
            &settings,
            &point.solution.coeffs,
        )
        .unwrap();
        let x0 = stickslip::analytic::den_hartog::non_stop(p.tp, omega)
            .unwrap()
            .amplitude;
        let ratio = (x0 * omega * omega - 1.0) / (x0 * omega * omega + 1.0);
        let det: f64 = st
            .multipliers
            .iter()
            .fold(rustfft::num_complex::Complex64::new(1.0, 0.0), |d, m| {
                d * rustfft::num_complex::Complex64::new(m.re, m.im)
            })
            .re;
        // det Φ is small (~1e-2) but the differences' error enters it relative to the
        // entries (~1e-5 absolute): 1e-5 absolute, measured 1e-9 here.
        assert!(
            (det - ratio * ratio).abs() <= 1e-5,
            "Omega = {omega}: det Phi {det} against the saltations' {}",
            ratio * ratio
        );
    }
}

/// With the case's law exact, the "smooth" integration is the event-driven one (a smooth
/// integrator would take the projection of λ for a velocity law): for a built-in system and
/// for a network, asking for it gives the event-driven steady state itself, and on the paper
/// network that steady state's shaft twist rms is the built-in system's δ2 rms (the same
/// equations, eq. 3-4), to the integrations' tolerance (1e-6 relative, their period test).
#[test]
fn the_exact_laws_own_integration_is_the_event_driven_one() {
    let p = paper_coulomb();
    let settings = HbmSettings::new(24, 512).unwrap();
    let integration = IntegrationSettings::default();
    let omega = 0.32;
    let smooth = steady_state(
        &p,
        omega,
        &settings,
        Method::Smooth,
        &Initial::Rest,
        &integration,
    )
    .unwrap();
    assert_eq!(smooth.method, Method::Coulomb);
    assert!(smooth.events_per_period > 0, "stick-slip events");
    let built_in = smooth.summary.expect("periodic").d2_rms;

    let net = problems::network(&format!(
        r#"
        inertia = [{{ name = "i1", inertia = {} }}, {{ name = "i2", inertia = 1.0 }}]
        spring = [{{ name = "shaft", between = ["i2", "ground"], stiffness = 1.0, damping = {} }}]
        clutch = [{{ name = "clutch", between = ["i1", "i2"], capacity = 1.0, friction = "coulomb" }}]
        torque = [{{ name = "engine", at = "i1", mean = {}, orders = [{{ order = 1, amplitude = {} }}] }}]
        "#,
        p.i1,
        2.0 * p.zeta,
        p.tm,
        p.tp
    ));
    let q = problems::driveline(net);
    let mut s = settings;
    s.interfaces = 1;
    let cfg = stickslip::integrate::network::NetworkIntegration::default();
    let start = stickslip::integrate::network::NetworkStart::Rest;
    let own =
        stickslip::integrate::network::network_steady_state(&q, omega, &s, start.clone(), &cfg)
            .unwrap();
    let event_driven = stickslip::integrate::network_coulomb::network_coulomb_steady_state(
        &q, omega, &s, start, &cfg,
    )
    .unwrap();
    assert_eq!(own.period, event_driven.steady.period);
    let net = q.driveline().unwrap();
    let twist = stickslip::results::driveline::ElementSummary::from_period(net, &own.period, 24)
        .springs[0]
        .twist_rms;
    // Measured 5e-8 apart.
    assert!(
        (twist - built_in).abs() <= 1e-6 * built_in,
        "network {twist} against built-in {built_in}: {:.2e}",
        (twist - built_in).abs() / built_in
    );
}
