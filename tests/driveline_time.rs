//! Torsional networks in the time domain: the direct integration of the whole network
//! (`integrate::network`) against the MHBM of the same smooth laws, over sweeps that cover
//! pure stick, stick-slip and continuous slip, and the integration's own behaviour (a linear
//! network's closed form, the start from rest, non-periodic runs, refusals).
//!
//! Run with `--nocapture` to see the worst differences each network reaches.

mod problems;

use std::sync::Arc;
use stickslip::error::Error;
use stickslip::eval::cpu::CpuEvaluator;
use stickslip::integrate::{
    network_state_from_hbm, network_steady_state, NetworkIntegration, NetworkStart,
};
use stickslip::model::network::TwistKind;
use stickslip::model::Law;
use stickslip::params::network::{Network, NetworkRef, NetworkSpec};
use stickslip::params::{HbmSettings, OmegaRange, Params, System};
use stickslip::results::driveline::{ElementSummary, NetworkPeriod};
use stickslip::sweep::{sweep, Direction, SweepConfig, SweepResult};

fn network(text: &str) -> Network {
    let spec: NetworkSpec = toml::from_str(text).expect("a network");
    Network::new(spec).expect("a valid network")
}

fn driveline(net: &Network) -> Params {
    Params {
        system: System::Driveline,
        network: Some(NetworkRef(Arc::new(net.clone()))),
        ..Params::default()
    }
}

fn settings(net: &Network) -> HbmSettings {
    let mut s = HbmSettings::new(24, 256).unwrap();
    s.interfaces = net.n_interfaces();
    s
}

/// (a) A chain of five elements and four inertias with one clutch: engine –clutch– hub
/// –damper spring– gearbox –shaft– wheel –tyre– ground. The engine order is 16 times the
/// clutch's capacity, so the clutch slips over most of the range; around the resonances of the
/// stuck chain (Ω ≈ 2.9 and 4.8-5.9) it holds. No mean torque: with one, the mean balance
/// ⟨T_sf·tanh(σu)⟩ = T_m needs a sample inside the tanh band (|F| < 0.99·T_sf) at nearly
/// every Ω, and continuous slip would never show a stick fraction of exactly 0 (network c).
const CHAIN: &str = r#"
inertia = [
  { name = "engine", inertia = 1.0 },
  { name = "hub", inertia = 0.2 },
  { name = "gearbox", inertia = 1.0 },
  { name = "wheel", inertia = 3.0 },
]
spring = [
  { name = "damper", between = ["hub", "gearbox"], stiffness = 4.0, damping = 0.04 },
  { name = "shaft", between = ["gearbox", "wheel"], stiffness = 8.0, damping = 0.08 },
  { name = "tyre", between = ["wheel", "ground"], stiffness = 2.0, damping = 0.3 },
]
clutch = [{ name = "clutch", between = ["engine", "hub"], capacity = 1.0, sigma = 50.0 }]
torque = [{ name = "engine_torque", at = "engine", orders = [{ order = 1, amplitude = 16.0 }] }]
"#;

/// (b) The network of tests/driveline.rs (`problems::TWO_CLUTCHES`): two clutches, one of them
/// in parallel with two springs, and a vehicle on road load (a mean rotation).
use problems::TWO_CLUTCHES;

/// (c) A vehicle on road load: the driven side (hub to vehicle) is tied to ground only by the
/// road's damper, so with the mean torque it turns at a mean speed (T_m/c_road = 0.2) and the
/// road's twist drifts; the engine, tied to the rest by the clutch alone, turns with it plus
/// the clutch's mean slip.
const ROAD_LOAD: &str = r#"
inertia = [
  { name = "engine", inertia = 1.0 },
  { name = "hub", inertia = 0.2 },
  { name = "gearbox", inertia = 1.0 },
  { name = "wheel", inertia = 2.0 },
  { name = "vehicle", inertia = 30.0 },
]
spring = [
  { name = "damper", between = ["hub", "gearbox"], stiffness = 4.0, damping = 0.04 },
  { name = "shaft", between = ["gearbox", "wheel"], stiffness = 8.0, damping = 0.08 },
  { name = "tyre", between = ["wheel", "vehicle"], stiffness = 3.0, damping = 0.2 },
  { name = "road", between = ["vehicle", "ground"], damping = 1.5 },
]
clutch = [{ name = "clutch", between = ["engine", "hub"], capacity = 1.0, sigma = 30.0 }]
torque = [{ name = "engine_torque", at = "engine", mean = 0.3, orders = [{ order = 1, amplitude = 12.0 }] }]
"#;

/// The motion of the clutches at one Ω, from the samples of their slips.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Regime {
    /// Every clutch holds all period: stick fraction 1.
    PureStick,
    /// Some clutch dwells in stick (a run of at least 8 samples, 3 % of the period, with
    /// |F| < 0.99·T_sf) and slips in between.
    StickSlip,
    /// A clutch that never dwells in stick: its slip reverses straight through the tanh band,
    /// so the only samples inside it are those that fall on a reversal (runs of at most two;
    /// none at all where both reversals fall between samples: stick fraction 0).
    ContinuousSlip,
}

/// The longest run of consecutive (cyclically) samples with |slip| below the stick threshold.
fn longest_stick_run(slip: &[f64], threshold: f64) -> usize {
    let n = slip.len();
    let stuck: Vec<bool> = slip.iter().map(|u| u.abs() < threshold).collect();
    let Some(start) = stuck.iter().position(|&s| !s) else {
        return n;
    };
    let (mut longest, mut run) = (0, 0);
    for k in 1..=n {
        if stuck[(start + k) % n] {
            run += 1;
            longest = longest.max(run);
        } else {
            run = 0;
        }
    }
    longest
}

/// The regime of a period. A clutch's stuck run shorter than N/32 samples (8 of 256) is its
/// slip passing through the tanh band at a reversal, not a stick: with σ = 150 that passage
/// takes 3-7 samples, with σ = 30 up to 2. `None` is left for a period none of the three
/// describes.
fn regime(net: &Network, period: &NetworkPeriod) -> Option<Regime> {
    let runs: Vec<usize> = period
        .slips
        .iter()
        .zip(&net.clutches)
        .map(|(u, c)| longest_stick_run(u, Law::of_clutch(&c.law).stick_threshold()))
        .collect();
    let n = period.slips[0].len();
    if runs.iter().all(|&r| r == n) {
        Some(Regime::PureStick)
    } else if runs.iter().any(|&r| (n / 32..n).contains(&r)) {
        Some(Regime::StickSlip)
    } else if runs.iter().any(|&r| r < n / 32) {
        Some(Regime::ContinuousSlip)
    } else {
        None
    }
}

fn peak_to_peak(x: &[f64]) -> f64 {
    x.iter().copied().fold(f64::NEG_INFINITY, f64::max)
        - x.iter().copied().fold(f64::INFINITY, f64::min)
}

/// The worst relative difference of one kind, with where it occurred.
#[derive(Debug, Default)]
struct Worst {
    value: f64,
    at: String,
}

impl Worst {
    fn update(&mut self, value: f64, at: impl FnOnce() -> String) {
        if value > self.value {
            self.value = value;
            self.at = at();
        }
    }
}

/// What [`compare`] found.
struct Comparison {
    /// The worst relative difference of a spring's twist rms.
    twist: Worst,
    /// The worst relative difference of a clutch's slip_max.
    slip: Worst,
    /// The MHBM's stick fractions at each point, clutch by clutch.
    stick_fractions: Vec<(f64, Vec<f64>)>,
}

/// Sweeps `text`'s network, then integrates it at the grid points `points` (Ω, the regime the
/// MHBM's samples must show there) from the MHBM solution, and checks every spring's twist
/// rms and every clutch's slip_max against the MHBM.
fn compare(
    label: &str,
    text: &str,
    range: OmegaRange,
    direction: Direction,
    points: &[(f64, Regime)],
) -> Comparison {
    let net = network(text);
    let params = driveline(&net);
    let s = settings(&net);
    let result: SweepResult = sweep(
        &mut CpuEvaluator::new(s.samples, s.harmonics),
        &SweepConfig {
            params: params.clone(),
            settings: s,
            range,
            direction,
        },
    )
    .unwrap();
    let cfg = NetworkIntegration::default();
    let (mut twist, mut slip) = (Worst::default(), Worst::default());
    let mut seen = Vec::new();
    for &(omega, want) in points {
        let p = result
            .points
            .iter()
            .find(|p| (p.omega - omega).abs() < 0.25 * range.step)
            .unwrap_or_else(|| panic!("{label}: Ω = {omega} is not on the grid"));
        assert!(p.solution.converged(), "{label}: MHBM at Ω = {omega}");
        let hbm = NetworkPeriod::from_hbm(&net, &params, p.omega, &s, &p.solution.coeffs);
        let got = regime(&net, &hbm);
        assert_eq!(got, Some(want), "{label}: the MHBM's regime at Ω = {omega}");
        let run = network_steady_state(
            &params,
            p.omega,
            &s,
            NetworkStart::Hbm(p.solution.coeffs.clone()),
            &cfg,
        )
        .unwrap()
        .require_periodic()
        .unwrap();
        // The integration sees the same regime (its reversals may take a sample more).
        assert_eq!(
            regime(&net, &run.period),
            Some(want),
            "{label}: the integration's regime at Ω = {omega}"
        );
        assert_eq!(
            hbm.kinds, run.period.kinds,
            "{label}: twist kinds at Ω = {omega}"
        );
        let a = ElementSummary::from_period(&net, &hbm, s.harmonics);
        let b = ElementSummary::from_period(&net, &run.period, s.harmonics);
        for (k, ((x, y), spring)) in a
            .springs
            .iter()
            .zip(&b.springs)
            .zip(&net.springs)
            .enumerate()
        {
            let (u, v) = match hbm.kinds[k] {
                TwistKind::Determined => (x.twist_rms, y.twist_rms),
                TwistKind::Offset => (x.twist_rms_ac, y.twist_rms_ac),
                TwistKind::Drifting => {
                    assert!(x.twist_rms_ac.is_nan() && y.twist_rms_ac.is_nan());
                    continue;
                }
            };
            let d = (u - v).abs() / u.abs();
            assert!(
                d < 0.01,
                "{label}: Ω = {omega}, {}: twist rms {u} (MHBM) vs {v} (integration)",
                spring.name
            );
            twist.update(d, || format!("Ω = {omega}, {}", spring.name));
        }
        for (j, ((x, y), clutch)) in a
            .clutches
            .iter()
            .zip(&b.clutches)
            .zip(&net.clutches)
            .enumerate()
        {
            // Relative to the slip's own size, the larger of |slip_max| and its peak-to-peak:
            // slip_max alone is near zero wherever the slip swings mostly to one side of zero
            // (the engine lagging the hub) or creeps in stick, and a tiny absolute difference
            // there says nothing about how well the slip's waveform agrees.
            let size = x.slip_max.abs().max(peak_to_peak(&hbm.slips[j]));
            let d = (x.slip_max - y.slip_max).abs() / size;
            assert!(
                d < 0.03,
                "{label}: Ω = {omega}, {}: slip_max {} (MHBM) vs {} (integration), size {size}",
                clutch.name,
                x.slip_max,
                y.slip_max
            );
            slip.update(d, || format!("Ω = {omega}, {}", clutch.name));
        }
        seen.push((
            omega,
            want,
            a.clutches
                .iter()
                .map(|c| c.stick_fraction)
                .collect::<Vec<_>>(),
            run.periods,
        ));
    }
    for (omega, want, fractions, periods) in &seen {
        eprintln!(
            "{label}: Ω = {omega}: {want:?}, stick fractions {fractions:?}, {periods} periods"
        );
    }
    eprintln!(
        "{label}: worst twist rms difference {:.2e} ({}), worst slip_max difference {:.2e} ({})",
        twist.value, twist.at, slip.value, slip.at
    );
    Comparison {
        twist,
        slip,
        stick_fractions: seen.into_iter().map(|(o, _, f, _)| (o, f)).collect(),
    }
}

/// (a) The chain: pure stick near the stuck chain's resonances, stick-slip at their edges and
/// continuous slip elsewhere (with stick fraction exactly 0 at Ω = 0.8, 1.2 and 2.4, where
/// both reversals fall between samples).
#[test]
fn a_chain_with_one_clutch_matches_its_integration_in_every_regime() {
    use Regime::*;
    let points = [
        (0.8, ContinuousSlip),
        (1.0, StickSlip),
        (1.2, ContinuousSlip),
        (1.7, StickSlip),
        (2.4, ContinuousSlip),
        (2.9, PureStick),
        (3.1, StickSlip),
        (3.6, ContinuousSlip),
        (4.7, StickSlip),
        (5.0, PureStick),
    ];
    let range = OmegaRange::new(0.6, 5.4, 0.02).unwrap();
    let found = compare("chain", CHAIN, range, Direction::Up, &points);
    assert!(found.twist.value < 0.01 && found.slip.value < 0.03);
    for (omega, fractions) in &found.stick_fractions {
        if [0.8, 1.2, 2.4].contains(omega) {
            assert_eq!(fractions[0], 0.0, "stick fraction at Ω = {omega}");
        }
    }
}

/// (b) Two clutches: pure stick above Ω ≈ 1.4 (both hold), stick-slip of both clutches below
/// 0.85 and of the hysteresis clutch alone between (the torque converter clutch holds). The
/// tcc carries the whole mean torque 0.5 of its capacity 1 (the engine has no other path), so
/// its slip must spend part of every period either side of zero, and the hysteresis clutch,
/// in parallel with two springs, never slips fast enough to skip its band: this network has
/// no continuous slip for any Ω of the range.
#[test]
fn two_clutches_match_their_integration() {
    use Regime::*;
    let points = [
        (0.3, StickSlip),
        (0.5, StickSlip),
        (0.7, StickSlip),
        (0.9, StickSlip),
        (1.1, StickSlip),
        (1.3, StickSlip),
        (1.6, PureStick),
        (2.0, PureStick),
        (2.8, PureStick),
    ];
    let range = OmegaRange::new(0.3, 3.0, 0.01).unwrap();
    let found = compare("two clutches", TWO_CLUTCHES, range, Direction::Up, &points);
    assert!(found.twist.value < 0.01 && found.slip.value < 0.03);
}

/// (c) The vehicle on road load: pure stick at Ω = 3.2-3.3 and 4.8-5.8, stick-slip at the
/// edges of those bands and around Ω = 1-1.7, continuous slip (the stick samples only those of
/// the two reversals) at Ω ≈ 0.6-0.9 and 1.8-2.2. Swept down from pure stick: that start
/// converges from zeros, while at Ω = 0.5 the clutch's slip saturates the law within a Newton
/// step from zeros and the Jacobian loses the mean slip.
#[test]
fn a_vehicle_on_road_load_matches_its_integration() {
    use Regime::*;
    let points = [
        (0.9, ContinuousSlip),
        (1.0, StickSlip),
        (1.6, StickSlip),
        (1.8, ContinuousSlip),
        (2.0, ContinuousSlip),
        (2.6, StickSlip),
        (3.2, PureStick),
        (3.5, StickSlip),
        (4.6, StickSlip),
        (5.0, PureStick),
    ];
    let range = OmegaRange::new(0.5, 6.0, 0.02).unwrap();
    let found = compare("road load", ROAD_LOAD, range, Direction::Down, &points);
    assert!(found.twist.value < 0.01 && found.slip.value < 0.03);
}

/// With no clutch the network is linear and the harmonic balance is exact: the integration
/// from rest settles on it (mean twists included, the drift of a part on a damper excluded).
#[test]
fn a_linear_network_settles_on_its_closed_form() {
    let net = network(
        r#"
        inertia = [{ name = "a", inertia = 2.0 }, { name = "b", inertia = 0.5 }, { name = "c", inertia = 1.0 }]
        spring = [{ name = "ground_spring", between = ["a", "ground"], stiffness = 3.0, damping = 0.6 },
                  { name = "coupling", between = ["a", "b"], stiffness = 1.0, damping = 0.2 },
                  { name = "fluid", between = ["b", "c"], damping = 0.5 },
                  { name = "drag", between = ["c", "ground"], damping = 0.4 }]
        torque = [{ name = "t", at = "a", mean = 0.3, orders = [{ order = 1, amplitude = 1.0 }, { order = 3, amplitude = 0.2, phase = 1.0 }] },
                  { name = "u", at = "c", mean = 0.2 }]
        "#,
    );
    let params = driveline(&net);
    let mut s = HbmSettings::new(4, 64).unwrap();
    s.interfaces = 0;
    let omega = 0.9;
    let hbm = NetworkPeriod::from_hbm(&net, &params, omega, &s, &[]);
    let run = network_steady_state(
        &params,
        omega,
        &s,
        NetworkStart::Rest,
        &NetworkIntegration::default(),
    )
    .unwrap();
    assert!(run.periodic, "difference {:e}", run.difference);
    // c turns at T_u/(c_fluid + c_drag) = 0.2/0.9 (b is held by the springs).
    assert!(
        (run.mean_speeds[2] - 0.2 / 0.9).abs() < 1e-6,
        "{:?}",
        run.mean_speeds
    );
    assert_eq!(run.mean_speeds[0], 0.0);
    assert_eq!(
        run.period.kinds,
        vec![
            TwistKind::Determined,
            TwistKind::Determined,
            TwistKind::Drifting,
            TwistKind::Drifting
        ]
    );
    assert_eq!(hbm.kinds, run.period.kinds);
    for s in 0..2 {
        let worst = hbm.twists[s]
            .iter()
            .zip(&run.period.twists[s])
            .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
        let size = hbm.twists[s].iter().fold(0.0f64, |m, a| m.max(a.abs()));
        assert!(worst < 1e-6 * size, "spring {s}: {worst:e} of {size}");
    }
    // The start from the (exact) harmonic balance is the orbit itself: two periods suffice.
    let z0 = network_state_from_hbm(&net, omega, &s, &[]).unwrap();
    let from_hbm = network_steady_state(
        &params,
        omega,
        &s,
        NetworkStart::State(z0),
        &NetworkIntegration::default(),
    )
    .unwrap();
    assert!(
        from_hbm.periodic && from_hbm.periods <= 3,
        "{}",
        from_hbm.periods
    );
}

/// From rest the integration reaches the same orbit as from the MHBM start, only later.
#[test]
fn the_start_from_rest_reaches_the_orbit_of_the_harmonic_balance_start() {
    let net = network(CHAIN);
    let params = driveline(&net);
    let s = settings(&net);
    let omega = 1.2;
    let mut solver = stickslip::solver::Solver::cpu(s);
    let (sol, _) = stickslip::sweep::robust_start(&mut solver, &params, omega).unwrap();
    assert!(sol.converged());
    let cfg = NetworkIntegration::default();
    let warm = network_steady_state(&params, omega, &s, NetworkStart::Hbm(sol.coeffs), &cfg)
        .unwrap()
        .require_periodic()
        .unwrap();
    let cold = network_steady_state(&params, omega, &s, NetworkStart::Rest, &cfg)
        .unwrap()
        .require_periodic()
        .unwrap();
    assert!(
        warm.periods < cold.periods,
        "{} vs {}",
        warm.periods,
        cold.periods
    );
    // The two last periods start at different multiples of P: the same phase of the orbit.
    let size = peak_to_peak(&warm.period.slips[0]);
    let worst = warm.period.slips[0]
        .iter()
        .zip(&cold.period.slips[0])
        .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
    assert!(worst < 1e-5 * size, "{worst:e} of {size}");
}

/// A run that has not settled within max_periods says so, and require_periodic refuses it.
#[test]
fn a_run_that_has_not_settled_is_reported_not_periodic() {
    let net = network(ROAD_LOAD);
    let params = driveline(&net);
    let s = settings(&net);
    let cfg = NetworkIntegration {
        max_periods: 3,
        ..Default::default()
    };
    let run = network_steady_state(&params, 2.0, &s, NetworkStart::Rest, &cfg).unwrap();
    assert!(!run.periodic && run.periods == 3 && run.difference > cfg.period_tol);
    match run.require_periodic() {
        Err(Error::NotPeriodic { periods: 3, .. }) => {}
        other => panic!("{other:?}"),
    }
}

#[test]
fn bad_input_is_refused_before_any_work() {
    let net = network(CHAIN);
    let params = driveline(&net);
    let s = settings(&net);
    let cfg = NetworkIntegration::default();
    let invalid = |r: stickslip::error::Result<_>| match r {
        Err(Error::Invalid(e)) => e.field,
        Err(e) => panic!("{e}"),
        Ok(_) => panic!("accepted"),
    };
    assert_eq!(
        invalid(network_steady_state(
            &params,
            0.0,
            &s,
            NetworkStart::Rest,
            &cfg
        )),
        "omega"
    );
    assert_eq!(
        invalid(network_steady_state(
            &Params::default(),
            1.0,
            &s,
            NetworkStart::Rest,
            &cfg
        )),
        "system"
    );
    let bad = NetworkIntegration {
        min_periods: 1,
        ..cfg
    };
    assert_eq!(
        invalid(network_steady_state(
            &params,
            1.0,
            &s,
            NetworkStart::Rest,
            &bad
        )),
        "min-periods"
    );
    assert_eq!(
        invalid(network_steady_state(
            &params,
            1.0,
            &s,
            NetworkStart::State(vec![f64::NAN; 8]),
            &cfg
        )),
        "initial-state"
    );
    for start in [
        NetworkStart::State(vec![0.0; 3]),
        NetworkStart::Hbm(vec![0.0; 5]),
    ] {
        assert!(matches!(
            network_steady_state(&params, 1.0, &s, start, &cfg),
            Err(Error::WrongLength { .. })
        ));
    }
}

/// A robust start on a network: where Newton from zeros fails, the σ-homotopy scales every
/// clutch's σ together (a driveline's own σ, not the built-in `sigma` key) and converges.
#[test]
fn a_robust_start_converges_on_a_network_where_zeros_fail() {
    let net = Network::new(toml::from_str::<NetworkSpec>(ROAD_LOAD).unwrap()).unwrap();
    let params = Params {
        system: System::Driveline,
        network: Some(NetworkRef(Arc::new(net.clone()))),
        ..Params::default()
    };
    let mut s = HbmSettings::new(24, 256).unwrap();
    s.interfaces = net.n_interfaces();
    let mut fixed = 0;
    for omega in [0.4, 0.5, 0.6, 0.7] {
        let mut solver = stickslip::solver::Solver::cpu_sequential(s);
        let zeros = solver
            .solve_one(&params, omega, &vec![0.0; s.n_coeffs()])
            .unwrap();
        let (robust, how) = stickslip::sweep::robust_start(&mut solver, &params, omega).unwrap();
        assert!(robust.converged(), "Ω = {omega}: {how}");
        if !zeros.converged() {
            fixed += 1;
            assert_eq!(how, "sigma-homotopy");
        }
    }
    // The case is chosen so that zeros fail somewhere: otherwise this tests nothing.
    assert!(fixed >= 1, "zeros converged everywhere");
}

/// (b′) The two-clutch topology (a clutch in parallel with the damper springs) through all three
/// regimes: with a small mean torque (the vehicle still turns against the road) and a sharper
/// law (σ = 150), the friction washer slips continuously (it only passes through zero) above the stuck band of
/// Ω ≈ 1.7-1.9, both clutches stick-slip at low Ω, and both hold at 1.8.
const TWO_CLUTCHES_SLIPPING: &str = r#"
inertia = [
  { name = "engine", inertia = 4.0 },
  { name = "hub", inertia = 0.6 },
  { name = "gearbox", inertia = 1.0 },
  { name = "vehicle", inertia = 20.0 },
]
spring = [
  { name = "damper", between = ["hub", "gearbox"], stiffness = 1.5, damping = 0.03 },
  { name = "shaft", between = ["gearbox", "vehicle"], stiffness = 3.0, damping = 0.05 },
  { name = "road", between = ["vehicle", "ground"], damping = 0.8 },
]
clutch = [
  { name = "tcc", between = ["engine", "hub"], capacity = 1.0, sigma = 150.0 },
  { name = "hysteresis", between = ["hub", "gearbox"], capacity = 0.1, sigma = 150.0 },
]
torque = [{ name = "engine_torque", at = "engine", mean = 0.05, orders = [
  { order = 1, amplitude = 2.5 }, { order = 2, amplitude = 0.3, phase = 0.7 } ] }]
"#;

#[test]
fn two_clutches_through_all_three_regimes_match_their_integration() {
    use Regime::*;
    let points = [
        (0.3, StickSlip),
        (0.5, StickSlip),
        (0.7, StickSlip),
        (0.9, ContinuousSlip),
        (1.3, StickSlip),
        (1.8, PureStick),
        (2.2, ContinuousSlip),
        (2.6, ContinuousSlip),
        (3.0, ContinuousSlip),
    ];
    let range = OmegaRange::new(0.2, 3.0, 0.01).unwrap();
    let found = compare(
        "two clutches slipping",
        TWO_CLUTCHES_SLIPPING,
        range,
        Direction::Up,
        &points,
    );
    assert!(found.twist.value < 0.01 && found.slip.value < 0.03);
}
