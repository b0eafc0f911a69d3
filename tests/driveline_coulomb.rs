//! The event-driven exact-Coulomb integration of a whole network
//! (`integrate::network_coulomb`) against independent references: the built-in paper
//! system's own exact-Coulomb integration, Den Hartog's closed form, the tanh integration as
//! σ grows, and the CLI's time.csv.
//!
//! Run with `--nocapture` to see the differences reached.

mod problems;

use problems::{driveline, network, paper_network, TWO_CLUTCHES};
use stickslip::analytic::den_hartog;
use stickslip::integrate::{
    network_coulomb_steady_state, network_steady_state, steady_state, Initial, IntegrationSettings,
    Method, NetworkIntegration, NetworkStart,
};
use stickslip::model::network::TwistKind;
use stickslip::params::{HbmSettings, Params};
use stickslip::results::driveline::ElementSummary;

fn settings(interfaces: usize, samples: usize) -> HbmSettings {
    let mut s = HbmSettings::new(24, samples).unwrap();
    s.interfaces = interfaces;
    s
}

fn rms(x: &[f64]) -> f64 {
    (x.iter().map(|v| v * v).sum::<f64>() / x.len() as f64).sqrt()
}

fn max(x: &[f64]) -> f64 {
    x.iter().copied().fold(f64::NEG_INFINITY, f64::max)
}

/// (1) The paper's system written as a network (clutch i1–i2, shaft i2–ground) with exact
/// Coulomb friction against the built-in system's exact-Coulomb integration, through stick,
/// stick-slip and slip.
#[test]
fn paper_network_matches_the_built_in_exact_coulomb_integration() {
    let s = settings(1, 256);
    let builtin_settings = HbmSettings::new(24, 256).unwrap();
    let cfg = NetworkIntegration::default();
    let builtin_cfg = IntegrationSettings {
        period_tol: 1e-7,
        ..IntegrationSettings::default()
    };
    let mut stick_fractions = Vec::new();
    // The paper's case (T_p = 1.5) sticks throughout above Ω ≈ 0.55 and sticks and slips
    // below; a stronger excitation (T_p = 5) slips for all but 9 % of the period at Ω = 0.12.
    // (No orbit slips throughout: the mean torque 0.5 is below the capacity and i2 is held by
    // its spring, so the slip reverses, and every reversal here rests for a while.)
    let paper = Params::default();
    let strong = Params {
        tp: 5.0,
        ..Params::default()
    };
    for (p, omega) in [
        (&paper, 0.2),
        (&paper, 0.45),
        (&paper, 0.8),
        (&strong, 0.12),
    ] {
        let params = driveline(paper_network(p));
        let b = steady_state(
            p,
            omega,
            &builtin_settings,
            Method::Coulomb,
            &Initial::Rest,
            &builtin_cfg,
        )
        .unwrap();
        assert!(b.is_periodic(), "built-in periodic at {omega}");
        let sb = b.summary.as_ref().unwrap();
        let r = network_coulomb_steady_state(&params, omega, &s, NetworkStart::Rest, &cfg).unwrap();
        assert!(r.steady.periodic, "network periodic at {omega}");
        let d2_rms = rms(&r.steady.period.twists[0]);
        let d1p_max = max(&r.steady.period.slips[0]);
        // A stuck clutch's slip is zero to the round-off of the speeds (~1e-16 of them).
        let stick = r.steady.period.slips[0]
            .iter()
            .filter(|v| v.abs() <= 1e-12)
            .count() as f64
            / s.samples as f64;
        stick_fractions.push(stick);
        let e_rms = (d2_rms - sb.d2_rms).abs() / sb.d2_rms;
        // Relative to the slip's size, floored at 1e-3 of the speeds' scale Ω·δ2 (in pure stick
        // both slips are round-off and the comparison is absolute).
        let size = sb
            .d1p_max
            .abs()
            .max(sb.d1p_max - sb.d1p_min)
            .max(1e-3 * omega * sb.d2_rms);
        let e_max = (d1p_max - sb.d1p_max).abs() / size;
        println!(
            "Tp {} Omega {omega}: d2 rms {d2_rms:.9} vs {:.9} ({e_rms:.2e}), d1' max {d1p_max:.9} vs {:.9} ({e_max:.2e}), stick {stick:.3}, {} events/period, {} periods",
            p.tp, sb.d2_rms, sb.d1p_max, r.events_per_period, r.steady.periods
        );
        // Both integrate the same piecewise-smooth equations (rtol 1e-9 and 1e-10, events to
        // 1e-14) and stop when successive periods agree to 1e-7 with the remaining transient
        // extrapolated, so each is within ~1e-7 of the orbit; 1e-5 leaves a factor of ~100 for
        // the transient's extrapolation on lightly damped orbits.
        assert!(e_rms < 1e-5, "d2 rms at {omega}: {e_rms:e}");
        assert!(e_max < 1e-5, "d1' max at {omega}: {e_max:e}");
    }
    // The points chosen cover pure stick, stick-slip and mostly slip.
    assert!(stick_fractions.contains(&1.0), "{stick_fractions:?}");
    assert!(
        stick_fractions.iter().any(|&f| f > 0.3 && f < 0.7),
        "{stick_fractions:?}"
    );
    assert!(
        stick_fractions.iter().any(|&f| f > 0.0 && f < 0.15),
        "{stick_fractions:?}"
    );
}

/// (2) Den Hartog's friction damper as a network (cases/den-hartog-network.toml: one mass on
/// a spring to ground with a friction contact to ground, ζ = 0, T_p = 1.25) against his closed
/// form (eq. 41-44) in its non-stop range Ω ∈ [0.77, 0.96].
#[test]
fn den_hartog_network_matches_the_closed_form() {
    let problem =
        stickslip::case::Problem::from_case(std::path::Path::new("cases/den-hartog-network.toml"))
            .unwrap();
    let params = problem.params;
    let s = problem.settings;
    assert_eq!(s.samples, 512);
    let cfg = NetworkIntegration::default();
    for omega in [0.8, 0.85, 0.9, 0.95] {
        let closed = den_hartog::non_stop(1.25, omega).expect("in the non-stop range");
        let r = network_coulomb_steady_state(&params, omega, &s, NetworkStart::Rest, &cfg).unwrap();
        assert!(r.steady.periodic, "periodic at {omega}");
        let x = &r.steady.period.twists[0];
        let m = x.iter().fold(0.0f64, |m, v| m.max(v.abs())) / 1.25;
        let rel = (m - closed.magnification).abs() / closed.magnification;
        println!(
            "Omega {omega}: x0/(Tp/K) {m:.7} vs Den Hartog {:.7} ({rel:.2e}), {} events/period, {} periods",
            closed.magnification, r.events_per_period, r.steady.periods
        );
        // The closed form is exact; the sampled extremum (N = 512 at a smooth maximum) is within
        // (2π/512)²/8 ≈ 2e-5 of the true one and the integration within ~1e-7.
        assert!(rel < 1e-4, "{rel}");
        // Non-stop: two reversals per period and no sample in stick.
        assert_eq!(r.events_per_period, 2, "at {omega}");
        assert!(r.steady.period.slips[0].iter().all(|v| *v != 0.0));
    }
}

/// The worst relative difference of the springs' twist rms (rms without the mean where the
/// mean twist is not determined; drifting twists left out) of two periods of one network.
fn twist_gap(a: &ElementSummary, b: &ElementSummary, kinds: &[TwistKind]) -> f64 {
    a.springs
        .iter()
        .zip(&b.springs)
        .zip(kinds)
        .filter_map(|((x, y), k)| match k {
            TwistKind::Determined => Some((y.twist_rms - x.twist_rms).abs() / x.twist_rms.abs()),
            TwistKind::Offset => {
                Some((y.twist_rms_ac - x.twist_rms_ac).abs() / x.twist_rms_ac.abs())
            }
            TwistKind::Drifting => None,
        })
        .fold(0.0, f64::max)
}

/// (3) The two-clutch network: exact Coulomb against the tanh integration at large σ
/// (tanh(σv) → sign(v) as σ → ∞), at two σ, the gap shrinking as σ grows.
#[test]
fn two_clutches_exact_coulomb_is_the_limit_of_tanh() {
    let s = settings(2, 256);
    let cfg = NetworkIntegration::default();
    let omega = 0.8;
    let exact_params = driveline(network(TWO_CLUTCHES));
    let exact =
        network_coulomb_steady_state(&exact_params, omega, &s, NetworkStart::Rest, &cfg).unwrap();
    assert!(exact.steady.periodic);
    let net = exact_params.driveline().unwrap();
    let a = ElementSummary::from_period(net, &exact.steady.period, s.harmonics);
    let kinds = &exact.steady.period.kinds;
    let mut gaps = Vec::new();
    for sigma in [500.0, 2000.0] {
        let text = TWO_CLUTCHES.replace("sigma = 30.0", &format!("sigma = {sigma:.1}"));
        let params = driveline(network(&text));
        // From the exact orbit, so the smooth run only removes the difference.
        let start = NetworkStart::State(exact.steady.final_state.clone());
        let smooth = network_steady_state(&params, omega, &s, start, &cfg).unwrap();
        assert!(smooth.periodic, "tanh periodic at sigma {sigma}");
        let b =
            ElementSummary::from_period(params.driveline().unwrap(), &smooth.period, s.harmonics);
        let gap = twist_gap(&a, &b, kinds);
        let stick: Vec<f64> = a.clutches.iter().map(|c| c.stick_fraction).collect();
        println!(
            "sigma {sigma}: twist rms gap {gap:.3e} (exact stick fractions {stick:?}, {} events/period)",
            exact.events_per_period
        );
        gaps.push(gap);
    }
    // The regularisation's error is O(1/σ) (the creep in stick is T/(σ·T_sf)), so a fourfold σ
    // should cut the gap about fourfold: at least halve it.
    assert!(gaps[1] < 0.5 * gaps[0], "{gaps:?}");
    // At σ = 2000 the creep speed ~1/σ = 5e-4 of the slip speeds; 1 % is the acceptance limit
    // the MHBM is held to, and the trend above shows the remainder is the regularisation's.
    assert!(gaps[1] < 1e-2, "{gaps:?}");
}

/// (4) The CLI: `time` on a driveline writes `coulomb` rows beside `mhbm` and `dopri5`, whose
/// stuck clutches carry at most their capacity; `validate` carries the extra reference.
#[test]
fn time_and_validate_carry_the_exact_coulomb_integration() {
    let dir = problems::scratch_dir("driveline_coulomb", "cli");
    let out = dir.join("time");
    let o = problems::stickslip()
        .args([
            "time",
            "cases/driveline-two-clutch.toml",
            "--omega",
            "0.5",
            "--harmonics",
            "24",
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let t = stickslip::results::write::Table::read(&out.join("time.csv")).unwrap();
    let methods = t.str_column("method").unwrap();
    let rows: Vec<usize> = (0..methods.len())
        .filter(|&k| methods[k] == "coulomb")
        .collect();
    assert_eq!(
        rows.len(),
        methods.iter().filter(|m| **m == "dopri5").count()
    );
    assert!(!rows.is_empty());
    for (clutch, capacity) in [("tcc", 1.0), ("hysteresis", 0.15)] {
        let slip = t.f64_column(&format!("{clutch}.slip")).unwrap();
        let torque = t.f64_column(&format!("{clutch}.torque")).unwrap();
        for &k in &rows {
            // Exact Coulomb: |T| ≤ capacity in stick, T = capacity·sign(slip) in slip (the
            // CSV's shortest round-trip numbers keep both to round-off).
            assert!(
                torque[k].abs() <= capacity * (1.0 + 1e-9),
                "{clutch} row {k}"
            );
            if slip[k].abs() > 1e-9 {
                assert!(
                    (torque[k] - capacity * slip[k].signum()).abs() <= 1e-9,
                    "{clutch} row {k}"
                );
            }
        }
    }
    let out = dir.join("validate");
    let o = problems::stickslip()
        .args([
            "validate",
            "cases/driveline-two-clutch.toml",
            "--omega",
            "0.8",
            "--harmonics",
            "24",
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("validate.json")).unwrap()).unwrap();
    let c = &v["points"][0]["coulomb"];
    assert_eq!(c["periodic"], true, "{c}");
    assert!(c["summary"]["springs"][0]["twist_rms"].is_number(), "{c}");
    let md = std::fs::read_to_string(out.join("validate.md")).unwrap();
    assert!(md.contains("exact Coulomb"), "{md}");
}
