//! Networks with exact Coulomb clutches beyond the single clutch of the paper:
//! * the Floquet multipliers of falling exact laws (`stability::network_coulomb`, the
//!   event-driven period map) against the built-in model's own period map through the folds of
//!   a negative-slope curve, and against the stuck linear network's closed form on a network
//!   whose parts turn at a mean speed;
//! * an exact clutch in parallel with a spring (a damper's friction washer, whose mean slip the
//!   spring holds at zero: `model::dlft::bridge_means`): every point of the sweeps converges and
//!   the balance agrees with the event-driven integration of the whole network.
//!
//! Run with `--nocapture` to see the numbers reached.

mod problems;

use problems::{driveline, network, TWO_CLUTCHES};
use stickslip::eval::cpu::CpuEvaluator;
use stickslip::integrate::network::NetworkIntegration;
use stickslip::integrate::network_report::{validate_network, NetworkLimits};
use stickslip::params::{FrictionKind, HbmSettings, OmegaRange, Params};
use stickslip::solver::Solver;
use stickslip::stability::network_coulomb::network_coulomb_floquet;
use stickslip::sweep::arclength::{arclength_sweep, ArclengthSettings};
use stickslip::sweep::{sweep, Direction, SweepConfig};

/// The paper's network (as `problems::paper_network`) with the exact falling law of `p`.
fn paper_network_exact(p: &Params) -> Params {
    driveline(network(&format!(
        r#"
        inertia = [{{ name = "i1", inertia = {} }}, {{ name = "i2", inertia = 1.0 }}]
        spring = [{{ name = "shaft", between = ["i2", "ground"], stiffness = 1.0, damping = {} }}]
        clutch = [{{ name = "clutch", between = ["i1", "i2"], capacity = 1.0, friction = "coulomb-decaying", mu_k = {}, alpha = {} }}]
        torque = [{{ name = "engine", at = "i1", mean = {}, orders = [{{ order = 1, amplitude = {} }}] }}]
        "#,
        p.i1,
        2.0 * p.zeta,
        p.mu_k,
        p.alpha,
        p.tm,
        p.tp
    )))
}

/// The two-clutch network (a converter clutch, a friction washer in parallel with the damper
/// springs, a vehicle on road load) with both clutches exact: `law` replaces their σ.
fn two_clutches_exact(law: &str) -> (Params, HbmSettings) {
    let net = network(&TWO_CLUTCHES.replace("sigma = 30.0", law));
    let mut settings = HbmSettings::new(24, 512).unwrap();
    settings.interfaces = net.n_interfaces();
    (driveline(net), settings)
}

/// Table 1 with the exact decaying law (μk = 0.9, α = 2) folds twice near Ω = 0.53, and the
/// middle branch is a saddle (|μ| up to 1.21). Written as a network, the curve is the built-in
/// one (tests/driveline_arclength.rs shows the same for the smoothed law), and the network's
/// multipliers (state θ2, θ1', θ2', the floating i1's angle dropped) must be the built-in
/// model's (δ2, δ2', δ1'): the same non-smooth flow in other coordinates, through two
/// independent event-driven integrators. Each is good to ~1e-5 (its central differences: the
/// integration's 1e-11 over the step 1e-6), so two of them differ by up to ~2e-5: 3e-5 below
/// (measured: ~1e-7 at most points, 1.2e-5 at the worst). Verdicts within 1e-3 of
/// the unit circle (the refined folds, where a multiplier is +1) are the methods' accuracy and
/// are not compared.
#[test]
fn falling_exact_multipliers_match_the_built_in_model_through_the_folds() {
    let builtin = Params {
        friction: FrictionKind::CoulombDecaying,
        mu_k: 0.9,
        alpha: 2.0,
        ..Params::default()
    };
    let params = paper_network_exact(&builtin);
    let settings = HbmSettings {
        tol: 1e-12,
        ..Default::default()
    };
    let mut net_settings = settings;
    net_settings.interfaces = 1;
    // One metric and one fixed step for both, as in tests/driveline_arclength.rs: each
    // step's hyperplane then depends on the curve alone, so the points pair up.
    let al = ArclengthSettings {
        amplitude_scale: Some(2.0),
        ds: 0.004,
        ds_min: 0.004,
        ds_max: 0.004,
        ..Default::default()
    };
    let range = OmegaRange::new(0.5, 0.56, 0.004).unwrap();
    let trace = |p: &Params, s: HbmSettings| {
        let cfg = SweepConfig {
            params: p.clone(),
            settings: s,
            range,
            direction: Direction::Up,
        };
        arclength_sweep(&mut Solver::cpu(s), &cfg, &al).unwrap()
    };
    let reference = trace(&builtin, settings);
    let result = trace(&params, net_settings);
    let (r, n) = (&reference.curves[0], &result.curves[0]);
    assert_eq!(r.points.len(), n.points.len());
    let (mut worst, mut compared, mut unstable) = (0.0f64, 0, 0);
    for (a, b) in r.points.iter().zip(&n.points) {
        let sa = a
            .stability
            .as_ref()
            .expect("the built-in model's multipliers");
        let sb = b.network_floquet.expect("the network's verdict");
        assert_eq!(
            sb.method,
            stickslip::stability::network::VerdictMethod::EventDrivenMonodromy
        );
        let d = (sa.max_multiplier - sb.max_multiplier).abs() / sa.max_multiplier.max(1e-3);
        worst = worst.max(d);
        assert!(
            d <= 3e-5,
            "Ω = {}: max |μ| {} (built-in) against {} (network)",
            a.omega,
            sa.max_multiplier,
            sb.max_multiplier
        );
        if (sa.max_multiplier - 1.0).abs() > 1e-3 {
            assert_eq!(Some(sa.stable), sb.stable(), "Ω = {}", a.omega);
            compared += 1;
            unstable += usize::from(!sa.stable);
        }
    }
    eprintln!(
        "{} points, max |μ| at most {worst:.2e} apart; {compared} verdicts compared, {unstable} unstable",
        r.points.len()
    );
    // The saddle branch between the folds was seen and judged unstable by both.
    assert!(
        unstable >= 5 && compared > unstable + 20,
        "{compared} {unstable}"
    );
}

/// A network whose parts turn at a mean speed (the engine alone, and hub-gearbox-vehicle on
/// road load), in pure stick (Ω = 1.6 at the end of an upward sweep: both clutches stuck
/// throughout; a cold start there finds a stick-slip orbit of the washer that coexists) with
/// falling exact laws: the orbit is that of the stuck linear network, whose multipliers are exp(λT) of its
/// three states (the shaft's twist between the joined body {engine, hub, gearbox} and the
/// vehicle, and their two speeds); the two slips are held at zero by the stick (μ = 0), and
/// the washer's stuck spring keeps any pre-twist (μ = 1: a continuum of orbits). The closed
/// form's matrix exponential is summed to round-off; the differences are good to ~1e-5.
#[test]
fn a_stuck_network_with_mean_rotation_has_the_stuck_linear_multipliers() {
    let (params, settings) =
        two_clutches_exact("friction = \"coulomb-decaying\", mu_k = 0.7, alpha = 2.0");
    let result = sweep(
        &mut CpuEvaluator::new(settings.samples, settings.harmonics),
        &SweepConfig {
            params: params.clone(),
            settings,
            range: OmegaRange::new(0.1, 1.6, 0.005).unwrap(),
            direction: Direction::Up,
        },
    )
    .unwrap();
    let last = result.points.last().unwrap();
    let (omega, s) = (last.omega, &last.solution);
    assert!((omega - 1.6).abs() < 1e-12 && s.converged());
    // Pure stick: the exact law's slip is zero at every sample.
    let ops = stickslip::model::Operators::new(&params, omega, &settings);
    let aft = stickslip::hbm::aft::Aft::new(settings.samples);
    let mut ws = aft.scratch();
    let dim = 2 * settings.harmonics + 1;
    let (mut tmp, mut v, mut f) = (
        vec![0.0; dim],
        vec![0.0; settings.samples],
        vec![0.0; settings.samples],
    );
    for j in 0..2 {
        stickslip::hbm::dlft::slip_and_friction(
            &ops, j, &s.coeffs, &aft, &mut ws, &mut tmp, &mut v, &mut f,
        );
        assert!(v.iter().all(|&x| x == 0.0), "clutch {j} slips");
        assert!(f.iter().all(|x| x.abs() < 1.0), "clutch {j} on its bound");
    }
    let m = network_coulomb_floquet(&params, omega, &settings, &s.coeffs).unwrap();
    // The stuck network: body I = 4 + 0.6 + 1, vehicle 20, shaft k = 3, c = 0.05, road 0.8.
    let (ib, iv, k, c, road) = (5.6, 20.0, 3.0, 0.05, 0.8);
    // z = [φ = θv − θb, ωb, ωv]: φ' = ωv − ωb, Ib·ωb' = kφ + c(ωv − ωb), Iv·ωv' = −kφ − c(ωv − ωb) − road·ωv.
    let a = nalgebra::Matrix3::new(
        0.0,
        -1.0,
        1.0,
        k / ib,
        -c / ib,
        c / ib,
        -k / iv,
        c / iv,
        -(c + road) / iv,
    );
    let period = std::f64::consts::TAU / omega;
    let mut term = nalgebra::Matrix3::<f64>::identity();
    let mut exp = term;
    for n in 1..60 {
        term = term * a * (period / n as f64);
        exp += term;
    }
    let mut expected: Vec<f64> = exp
        .complex_eigenvalues()
        .iter()
        .map(|z| z.norm())
        .chain([0.0, 0.0, 1.0])
        .collect();
    expected.sort_by(|x, y| y.total_cmp(x));
    let got: Vec<f64> = m.multipliers.iter().map(|z| z.norm()).collect();
    eprintln!("multipliers {got:?}\n   expected {expected:?}");
    assert_eq!(got.len(), 6, "8 states less the two floating parts' angles");
    for (g, e) in got.iter().zip(&expected) {
        assert!((g - e).abs() <= 1e-5, "{got:?} against {expected:?}");
    }
    // |μ| = 1 (the held pre-twist) is not growth: stable.
    assert_eq!(m.unstable(), 0);
}

/// A friction washer in parallel with the damper springs, exact Coulomb: its mean slip is
/// held at zero by the springs and its mean friction is set by its slips (the balance's row
/// for it is the consistency of the projected friction's mean, `model::dlft::bridge_means`).
/// Before that, M0 had no inverse there and no point converged. Now: (1) every point of the
/// case's sweep converges, in both clutches' laws (constant and falling), and so does every
/// point of the passenger car (SI; main clutch and washer exact) (downward, a falling law's
/// sweep reports one point at Ω = 0.45 unconverged, line search failed); (2) the balance (nh = 24)
/// agrees with the event-driven integration of the whole network within the driveline issue's
/// limits (every twist rms 1 %, every slip_max 3 %) at 8 Ω through stick-slip of both
/// clutches and the converter clutch in pure stick.
#[test]
fn an_exact_clutch_in_parallel_with_a_spring_converges_and_matches_the_integration() {
    for law in [
        "friction = \"coulomb\"",
        "friction = \"coulomb-decaying\", mu_k = 0.7, alpha = 2.0",
    ] {
        let (params, settings) = two_clutches_exact(law);
        let result = sweep(
            &mut CpuEvaluator::new(settings.samples, settings.harmonics),
            &SweepConfig {
                params,
                settings,
                range: OmegaRange::new(0.1, 1.6, 0.005).unwrap(),
                direction: Direction::Up,
            },
        )
        .unwrap();
        let failed = result
            .points
            .iter()
            .filter(|p| !p.solution.converged())
            .count();
        assert_eq!(
            failed,
            0,
            "{law}: {failed} of {} points",
            result.points.len()
        );
    }
    let text = std::fs::read_to_string("cases/passenger-car.toml")
        .unwrap()
        .replace("friction = \"tanh\"", "friction = \"coulomb\"");
    let dir = problems::scratch_dir("exact_networks", "car");
    std::fs::create_dir_all(&dir).unwrap();
    let case = dir.join("passenger-car-coulomb.toml");
    std::fs::write(&case, text).unwrap();
    let problem = stickslip::case::Problem::from_case(&case).unwrap();
    assert!(problem.params.has_exact_friction());
    let result = sweep(
        &mut CpuEvaluator::new(problem.settings.samples, problem.settings.harmonics),
        &SweepConfig {
            params: problem.params.clone(),
            settings: problem.settings,
            range: problem.range().unwrap(),
            direction: problem.direction,
        },
    )
    .unwrap();
    let failed = result
        .points
        .iter()
        .filter(|p| !p.solution.converged())
        .count();
    assert_eq!(
        failed,
        0,
        "passenger car: {failed} of {}",
        result.points.len()
    );
    let _ = std::fs::remove_dir_all(&dir);

    let (params, settings) = two_clutches_exact("friction = \"coulomb\"");
    let omegas = [0.3, 0.4, 0.5, 0.7, 0.9, 1.1, 1.3, 1.5];
    let v = validate_network(
        &params,
        &omegas,
        &settings,
        &NetworkIntegration::default(),
        &NetworkLimits::default(),
    )
    .unwrap();
    assert!(v.exact);
    let mut tcc_stuck = 0;
    for p in &v.points {
        eprintln!(
            "Ω = {}: twist rms {:?}, slip_max {:?}, stick {:?}",
            p.omega,
            p.twist_rms,
            p.slip_max,
            p.mhbm
                .clutches
                .iter()
                .map(|c| c.stick_fraction)
                .collect::<Vec<_>>()
        );
        assert!(p.agrees, "Ω = {}", p.omega);
        tcc_stuck += usize::from(p.mhbm.clutches[0].stick_fraction == 1.0);
    }
    // Stick-slip of both clutches below Ω ≈ 0.8, the converter clutch stuck above.
    assert!((3..=5).contains(&tcc_stuck), "{tcc_stuck}");
    assert!(v.points.iter().any(|p| p
        .mhbm
        .clutches
        .iter()
        .all(|c| c.stick_fraction > 0.0 && c.stick_fraction < 0.9)));
}
