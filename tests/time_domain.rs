//! Time-domain validation (issue 5): DOPRI5's order, closed forms (eq. 6, 17-18, 36, Den Hartog),
//! and the MHBM against integrations of the same equations.
//!
//! Run with `--nocapture` to see the figures each test reports beside its assertion.

use stickslip::analytic::{den_hartog, linear_means, one_term::one_term, stick::max_stick_torque};
use stickslip::hbm::aft::Aft;
use stickslip::integrate::dopri5::{Dopri5, Tolerances};
use stickslip::integrate::validate::{Limits, Verdict};
use stickslip::integrate::*;
use stickslip::results::Summary;
use stickslip::*;

fn first_harmonic(x: &[f64], nh: usize) -> f64 {
    let aft = Aft::new(x.len());
    let mut ws = aft.scratch();
    let mut c = vec![0.0; 2 * nh + 1];
    aft.analyze(x, &mut c, &mut ws);
    c[1].hypot(c[2])
}

/// Least-squares slope of log(y) against log(x).
fn log_slope(x: &[f64], y: &[f64]) -> f64 {
    let lx: Vec<f64> = x.iter().map(|v| v.ln()).collect();
    let ly: Vec<f64> = y.iter().map(|v| v.ln()).collect();
    let n = lx.len() as f64;
    let mx = lx.iter().sum::<f64>() / n;
    let my = ly.iter().sum::<f64>() / n;
    let sxy: f64 = lx.iter().zip(&ly).map(|(a, b)| (a - mx) * (b - my)).sum();
    let sxx: f64 = lx.iter().map(|a| (a - mx).powi(2)).sum();
    sxy / sxx
}

#[test]
fn dopri5_error_falls_at_fifth_order() {
    // A forced, damped oscillator with a known solution:
    // x'' + 0.2x' + x = cos(1.3t) with x(0), x'(0) on the particular solution, so
    // x(t) = Re(e^{1.3it}/(1 − 1.69 + 0.26i)) exactly.
    let h = num_complex_div(1.0, 0.0, 1.0 - 1.69, 0.26);
    let exact = |t: f64| {
        (
            h.0 * (1.3 * t).cos() - h.1 * (1.3 * t).sin(),
            -1.3 * (h.0 * (1.3 * t).sin() + h.1 * (1.3 * t).cos()),
        )
    };
    let rhs = (2usize, |t: f64, y: &[f64], dy: &mut [f64]| {
        dy[0] = y[1];
        dy[1] = (1.3 * t).cos() - 0.2 * y[1] - y[0];
    });
    let t_end = 30.0;
    let (x0, v0) = exact(0.0);
    let mut steps = Vec::new();
    let mut errors = Vec::new();
    let mut tols = Vec::new();
    for k in 3..=10 {
        let tol = 10f64.powi(-k);
        let mut s = Dopri5::new(
            &rhs,
            0.0,
            &[x0, v0],
            Tolerances {
                rtol: tol,
                atol: tol,
            },
            1e9,
            0.0,
        );
        s.advance_to(&rhs, t_end).unwrap();
        let (xe, ve) = exact(t_end);
        let err = (s.y[0] - xe).abs().max((s.y[1] - ve).abs());
        println!(
            "tol {tol:.0e}: {} steps, {} rejected, global error {err:.3e}",
            s.stats.accepted, s.stats.rejected
        );
        steps.push(s.stats.accepted as f64);
        errors.push(err);
        tols.push(tol);
    }
    // The error falls with every tightening of the tolerance.
    for w in errors.windows(2) {
        assert!(w[1] < w[0], "{errors:?}");
    }
    // A 5th-order method: global error ∝ h^5 ∝ steps^-5. The fit over 8 tolerances spans
    // two decades of steps; ±0.6 allows for the controller's non-asymptotic first steps.
    let order = -log_slope(&steps, &errors);
    println!("observed order {order:.3}");
    assert!((order - 5.0).abs() < 0.6, "observed order {order}");
    // With local extrapolation the global error is proportional to the tolerance (slope ≈ 1).
    let slope = log_slope(&tols, &errors);
    println!("error against tolerance: slope {slope:.3}");
    assert!(slope > 0.8 && slope < 1.2, "{slope}");
}

fn num_complex_div(a: f64, b: f64, c: f64, d: f64) -> (f64, f64) {
    let den = c * c + d * d;
    ((a * c + b * d) / den, (b * c - a * d) / den)
}

#[test]
fn linear_variant_gives_the_means_of_eq_6() {
    let p = Params {
        system: System::Linear,
        i1: 0.01,
        zeta1: 0.4,
        zeta: 0.001,
        tm: 0.5,
        tp: 4.5,
        ..Default::default()
    };
    let (d1p_mean, d2_mean) = linear_means(&p);
    let s = HbmSettings::default();
    // From rest, so that the integration owes nothing to the MHBM.
    let cfg = IntegrationSettings {
        period_tol: 1e-8,
        ..Default::default()
    };
    for omega in [0.5, 1.0] {
        let r = steady_state(&p, omega, &s, Method::Smooth, &Initial::Rest, &cfg).unwrap();
        let sm = r.summary.as_ref().expect("the linear system is periodic");
        println!(
            "Omega {omega}: <d1p> = {:.10} (eq. 6a {d1p_mean}), <d2> = {:.10} (eq. 6b {d2_mean}); {} periods, {} steps/period",
            sm.d1p_mean, sm.d2_mean, r.periods, r.steps_per_period
        );
        // The N-sample mean of a signal with one harmonic is exact, so the only error is the
        // integration's (rtol 1e-9) and the remaining transient (below 1e-8 of the peak ~6):
        // both well inside 1e-6.
        assert!((sm.d1p_mean - d1p_mean).abs() < 1e-6, "{}", sm.d1p_mean);
        assert!((sm.d2_mean - d2_mean).abs() < 1e-6, "{}", sm.d2_mean);
    }
}

#[test]
fn simplified_system_mhbm_matches_integration_and_eq_17_is_reported() {
    let p = Params {
        system: System::Simplified,
        i1: 0.01,
        zeta: 0.001,
        tm: 0.5,
        tp: 4.5,
        ..Default::default()
    };
    // N = 2048: here δ1' reaches ~1500 and crosses the tanh transition (|v| < 1/σ = 0.02) in
    // far less than a sample, so ∂f/∂v vanishes at every sample and the MHBM residue is
    // piecewise constant in the coefficients; with the n = 0 row of A zero (A_0 = I1·Ω·D_0),
    // the mean slip is fixed only by the sign pattern of the samples. At N = 256 Newton finds no
    // consistent pattern (line search fails, see the report); at N = 2048 the switching
    // instants are resolved to P/2048 and it converges to 1e-16.
    let s = HbmSettings {
        samples: 2048,
        ..Default::default()
    };
    let cfg = IntegrationSettings::default();
    for omega in [0.5, 0.9] {
        let (sol, how) = solve_mhbm(&p, omega, &s).unwrap();
        assert!(sol.converged(), "MHBM at Omega {omega}: {:?}", sol.reason);
        let m = Summary::from_coeffs(&p, omega, &s, &sol.coeffs);
        let mhbm_b = sol.coeffs[1].hypot(sol.coeffs[2]);
        let r = steady_state(&p, omega, &s, Method::Smooth, &Initial::Mhbm, &cfg).unwrap();
        let i = r.summary.as_ref().expect("periodic");
        let int_b = first_harmonic(&r.waveforms.d1p, s.harmonics);
        let rel = |a: f64, b: f64| (a - b).abs() / b.abs();
        println!(
            "Omega {omega} (MHBM start: {how}; integration {} periods, {} steps/period)",
            r.periods, r.steps_per_period
        );
        println!(
            "  |d1p_1|: MHBM {mhbm_b:.4}, integration {int_b:.4} ({:.4} %)",
            100.0 * rel(mhbm_b, int_b)
        );
        println!(
            "  d2_max: MHBM {:.6}, integration {:.6} ({:.4} %); d2_min: MHBM {:.6}, integration {:.6} ({:.4} %)",
            m.d2_max, i.d2_max, 100.0 * rel(m.d2_max, i.d2_max), m.d2_min, i.d2_min, 100.0 * rel(m.d2_min, i.d2_min)
        );
        match one_term(&p, omega) {
            Ok(ot) => {
                let (mx, mn) = ot.d2_max_min(p.zeta, p.tm, 200, 4096);
                println!(
                    "  eq. (17): B = {:.4} ({:.3} % from the integration), eq. (18) with 200 terms: d2_max {mx:.6} ({:.3} %), d2_min {mn:.6} ({:.3} %)",
                    ot.amplitude,
                    100.0 * rel(ot.amplitude, int_b),
                    100.0 * rel(mx, i.d2_max),
                    100.0 * rel(mn, i.d2_min)
                );
            }
            Err(e) => println!("  eq. (17) does not apply: {e}"),
        }
        // The criterion: 0.5 %. Both sides solve the same equations (eq. 7, tanh σ = 50);
        // what remains is the MHBM's truncation at nh = 12 and the integration's tolerance.
        assert!(rel(mhbm_b, int_b) < 0.005, "first harmonic of d1p");
        assert!(rel(m.d2_max, i.d2_max) < 0.005, "d2_max");
        assert!(rel(m.d2_min, i.d2_min) < 0.005, "d2_min");
    }
}

#[test]
fn paper_case_mhbm_agrees_with_the_tanh_integration() {
    let cfg = ValidationConfig {
        params: Params::default(),
        settings: HbmSettings::default(),
        omegas: vec![0.25, 0.32, 0.5, 0.8],
        integration: IntegrationSettings::default(),
        coulomb: true,
        limits: Limits::default(),
    };
    let rep = validate(&cfg).unwrap();
    // The report carries exact Coulomb against tanh: information, not a criterion.
    println!("{}", rep.to_markdown());
    for q in &rep.points {
        let c = q.mhbm_vs_smooth.expect("both converged");
        assert_eq!(q.verdict, Verdict::Agree, "Omega {}: {c:?}", q.omega);
        // The limits, checked here directly as well as through the verdict.
        assert!(
            c.d2_rms.relative < 0.01,
            "Omega {}: {:?}",
            q.omega,
            c.d2_rms
        );
        assert!(
            c.d1p_max.relative < 0.02,
            "Omega {}: {:?}",
            q.omega,
            c.d1p_max
        );
        assert!(
            c.d1p_min.relative < 0.02,
            "Omega {}: {:?}",
            q.omega,
            c.d1p_min
        );
        assert!(
            q.coulomb_vs_smooth.is_some(),
            "Coulomb periodic at {}",
            q.omega
        );
    }
}

#[test]
fn den_hartog_exact_coulomb_matches_the_non_stop_closed_form() {
    // Eq. (44): ζ = 0, no mean load, T_p = 1.25; the non-stop range is Ω ∈ [0.77, 0.96].
    let p = Params {
        system: System::DenHartog,
        zeta: 0.0,
        tm: 0.0,
        tp: 1.25,
        ..Default::default()
    };
    let s = HbmSettings::default();
    let cfg = IntegrationSettings::default();
    for omega in [0.8, 0.85, 0.9, 0.95] {
        let closed = den_hartog::non_stop(p.tp, omega).expect("in the non-stop range");
        let r = steady_state(&p, omega, &s, Method::Coulomb, &Initial::Rest, &cfg).unwrap();
        let m = r.summary.as_ref().unwrap().magnification.unwrap();
        let rel = (m - closed.magnification).abs() / closed.magnification;
        println!(
            "Omega {omega}: x0/(Tp/K) {m:.7} vs Den Hartog {:.7} ({:.2e}); {} periods from rest, {} events/period",
            closed.magnification, rel, r.periods, r.events_per_period
        );
        // The closed form is exact; the sampled extremum (N = 256, the peak is a smooth maximum)
        // is within (2π/256)²/8 ≈ 8e-5 of the true one, and the integration within ~1e-7.
        assert!(rel < 1e-3, "{rel}");
        // Non-stop: two reversals per period, no sample in stick.
        assert_eq!(r.events_per_period, 2);
        assert_eq!(r.summary.as_ref().unwrap().stick_fraction, 0.0);
    }
}

#[test]
fn exact_coulomb_in_pure_stick_carries_the_torque_of_eq_36() {
    // The paper's case at Ω = 0.8 is pure stick (eq. 37). There δ1' ≡ 0 and the friction torque
    // is eq. (36): T_f = T_m + T_p sin Ωτ + I1·Ω²·(δ − T_m), δ from eq. (34).
    let p = Params::default();
    let omega = 0.8;
    let s = HbmSettings::default();
    let cfg = IntegrationSettings {
        period_tol: 1e-9,
        ..Default::default()
    };
    let r = steady_state(&p, omega, &s, Method::Coulomb, &Initial::Rest, &cfg).unwrap();
    let sm = r.summary.as_ref().unwrap();
    assert_eq!(sm.stick_fraction, 1.0);
    assert_eq!(r.events_per_period, 0);
    let den = num_complex_div(
        p.tp,
        0.0,
        1.0 - (1.0 + p.i1) * omega * omega,
        2.0 * p.zeta * omega,
    );
    let mut worst: f64 = 0.0;
    for (k, &tf) in r.waveforms.tf.iter().enumerate() {
        let th = std::f64::consts::TAU * k as f64 / s.samples as f64;
        // Im(T_p e^{iθ} / den) = T_p·(den.re sin θ + den.im cos θ) with den = 1/(...)
        let dyn_part = den.0 * th.sin() + den.1 * th.cos();
        let expected = p.tm + p.tp * th.sin() + p.i1 * omega * omega * dyn_part;
        worst = worst.max((tf - expected).abs());
        assert!(r.waveforms.d1p[k] == 0.0);
    }
    println!(
        "pure stick: max |T_f − eq. (36)| = {worst:.2e}; max |T_f| {:.6} vs eq. (37) {:.6}; {} periods from rest",
        sm.tf_max.abs().max(sm.tf_min.abs()),
        max_stick_torque(&p, omega).unwrap(),
        r.periods
    );
    // The remaining transient is below period_tol = 1e-9 relative (with extrapolation) and the
    // integration error ~1e-9: 1e-6 leaves margin without hiding a formula error (~1e-1).
    assert!(worst < 1e-6, "{worst}");
}

#[test]
fn a_subharmonic_response_is_detected_and_not_summarised() {
    // A hardening Duffing oscillator that settles on a period-3 orbit from rest.
    let p = Params {
        system: System::Duffing,
        zeta: 0.025,
        gamma: 1.0,
        force: 7.5,
        ..Default::default()
    };
    let cfg = IntegrationSettings {
        max_periods: 400,
        ..Default::default()
    };
    let r = steady_state(
        &p,
        1.0,
        &HbmSettings::default(),
        Method::Smooth,
        &Initial::Rest,
        &cfg,
    )
    .unwrap();
    println!("{:?} after {} periods", r.periodicity, r.periods);
    assert!(r.summary.is_none());
    match r.periodicity {
        Periodicity::NotPeriodic {
            last_difference,
            subharmonic,
        } => {
            assert!(last_difference > 1e-2);
            assert_eq!(subharmonic, Some(3));
        }
        Periodicity::Periodic => panic!("a period-3 orbit reported as periodic"),
    }
}

#[test]
fn bad_input_is_refused_before_any_work() {
    let p = Params::default();
    let s = HbmSettings::default();
    let ok = IntegrationSettings::default();
    let field = |e: stickslip::Error| match e {
        stickslip::Error::Invalid(i) => i.field,
        other => panic!("not an InvalidInput: {other}"),
    };
    for w in [0.0, -0.3, f64::NAN, f64::INFINITY] {
        let e = steady_state(&p, w, &s, Method::Smooth, &Initial::Mhbm, &ok).unwrap_err();
        assert_eq!(field(e), "omega");
    }
    let cases: Vec<(IntegrationSettings, &str)> = vec![
        (IntegrationSettings { rtol: 0.0, ..ok }, "rtol"),
        (IntegrationSettings { rtol: -1e-6, ..ok }, "rtol"),
        (IntegrationSettings { atol: 0.0, ..ok }, "atol"),
        (
            IntegrationSettings {
                period_tol: 0.0,
                ..ok
            },
            "period-tol",
        ),
        (
            IntegrationSettings {
                period_tol: f64::NAN,
                ..ok
            },
            "period-tol",
        ),
        (
            IntegrationSettings {
                max_periods: 0,
                ..ok
            },
            "max-periods",
        ),
        (
            IntegrationSettings {
                record_periods: 0,
                ..ok
            },
            "periods",
        ),
        (
            IntegrationSettings {
                transient_periods: 50,
                max_periods: 50,
                ..ok
            },
            "transient-periods",
        ),
    ];
    for (cfg, name) in cases {
        let e = steady_state(&p, 0.5, &s, Method::Smooth, &Initial::Mhbm, &cfg).unwrap_err();
        let msg = e.to_string();
        assert_eq!(field(e), name, "{msg}");
    }
    let lin = Params {
        system: System::Linear,
        ..p.clone()
    };
    let e = steady_state(&lin, 0.5, &s, Method::Coulomb, &Initial::Rest, &ok).unwrap_err();
    assert!(e.to_string().contains("coulomb"), "{e}");
    let e = steady_state(
        &p,
        0.5,
        &s,
        Method::Smooth,
        &Initial::State(vec![0.0; 2]),
        &ok,
    )
    .unwrap_err();
    assert!(e.to_string().contains("initial state"), "{e}");
    let mut v = ValidationConfig {
        params: p,
        settings: s,
        omegas: vec![],
        integration: ok,
        coulomb: true,
        limits: Limits::default(),
    };
    assert_eq!(field(validate(&v).unwrap_err()), "omega");
    // A bad Ω anywhere in the list is refused before the first point is computed.
    v.omegas = vec![0.3, 0.5, -1.0];
    assert_eq!(field(validate(&v).unwrap_err()), "omega");
    v.omegas = vec![0.3];
    v.limits.d2_rms = 0.0;
    assert_eq!(field(validate(&v).unwrap_err()), "limits.d2_rms");
}

mod problems;
use problems::stickslip;

fn tmp(name: &str) -> std::path::PathBuf {
    problems::scratch_dir("time", name)
}

#[test]
fn time_command_writes_histories_comparable_with_sweep_csv() {
    let out = tmp("time");
    let st = stickslip()
        .args([
            "time",
            "--omega",
            "0.5",
            "--periods",
            "2",
            "--quiet",
            "--out",
        ])
        .arg(&out)
        .status()
        .unwrap();
    assert!(st.success());
    let t = stickslip::results::write::Table::read(&out.join("time.csv")).unwrap();
    assert_eq!(t.header, ["tau", "method", "excitation", "d1p", "tf", "d2"]);
    let methods = t.str_column("method").unwrap();
    let tau = t.f64_column("tau").unwrap();
    let period = std::f64::consts::TAU / 0.5;
    for m in ["mhbm", "tanh", "coulomb"] {
        let idx: Vec<usize> = (0..methods.len()).filter(|&i| methods[i] == m).collect();
        // K = 2 periods of N = 256 samples, τ from 0 in steps of P/N.
        assert_eq!(idx.len(), 512, "{m}");
        for (j, &i) in idx.iter().enumerate() {
            assert!(
                (tau[i] - j as f64 * period / 256.0).abs() < 1e-9,
                "{m} row {j}: {}",
                tau[i]
            );
        }
    }
    // At Ω = 0.8 (pure stick) the tanh integration is steady after 3 periods from the MHBM
    // start: K = 10 periods must still all be written.
    let k10 = tmp("time-k10");
    let st = stickslip()
        .args([
            "time",
            "--omega",
            "0.8",
            "--periods",
            "10",
            "--methods",
            "tanh",
            "--quiet",
            "--out",
        ])
        .arg(&k10)
        .status()
        .unwrap();
    assert!(st.success());
    let t10 = stickslip::results::write::Table::read(&k10.join("time.csv")).unwrap();
    assert_eq!(t10.rows.len(), 10 * 256);
    assert!(t10
        .str_column("method")
        .unwrap()
        .iter()
        .all(|m| *m == "tanh"));
    // The same Ω by `sweep`: the tanh integration's columns in time.json are the sweep.csv
    // columns, and agree within the limits (1 % d2_rms, 2 % of the peak in d1p_max).
    let sw = tmp("time-sweep");
    let st = stickslip()
        .args([
            "sweep",
            "--omega",
            "0.5:0.52:0.02",
            "--direction",
            "up",
            "--no-plots",
            "--quiet",
            "--out",
        ])
        .arg(&sw)
        .status()
        .unwrap();
    assert!(st.success());
    let s = stickslip::results::write::Table::read(&sw.join("sweep.csv")).unwrap();
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("time.json")).unwrap()).unwrap();
    let tanh = j["methods"]
        .as_array()
        .unwrap()
        .iter()
        .find(|m| m["method"] == "tanh")
        .unwrap();
    assert_eq!(tanh["status"], "periodic");
    let sum = &tanh["summary"];
    let row = 0; // Ω = 0.5
    assert_eq!(s.f64_column("omega").unwrap()[row], 0.5);
    for col in [
        "d1p_max",
        "d1p_min",
        "d1p_mean",
        "d2_max",
        "d2_min",
        "d2_mean",
        "d2_rms",
        "d2_rms_ac",
        "tf_max",
        "tf_min",
        "stick_fraction",
    ] {
        assert!(sum[col].is_f64(), "time.json lacks {col}");
    }
    let rel_rms = (sum["d2_rms"].as_f64().unwrap() - s.f64_column("d2_rms").unwrap()[row]).abs()
        / s.f64_column("d2_rms").unwrap()[row];
    let peak = sum["d1p_max"]
        .as_f64()
        .unwrap()
        .abs()
        .max(sum["d1p_min"].as_f64().unwrap().abs());
    let rel_max =
        (sum["d1p_max"].as_f64().unwrap() - s.f64_column("d1p_max").unwrap()[row]).abs() / peak;
    println!(
        "time vs sweep at 0.5: d2_rms {:.3} %, d1p_max {:.3} %",
        100.0 * rel_rms,
        100.0 * rel_max
    );
    assert!(rel_rms < 0.01 && rel_max < 0.02);
}

#[test]
fn validate_command_writes_the_verdict_and_refuses_bad_input_early() {
    let out = tmp("validate");
    let st = stickslip()
        .args([
            "validate", "--omega", "0.25,0.8", "--quiet", "--strict", "--out",
        ])
        .arg(&out)
        .status()
        .unwrap();
    assert!(st.success());
    let md = std::fs::read_to_string(out.join("validate.md")).unwrap();
    assert!(md.contains("**2 agree, 0 disagree, 0 undecided**"), "{md}");
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("validate.json")).unwrap()).unwrap();
    assert_eq!(j["points"].as_array().unwrap().len(), 2);
    assert_eq!(j["points"][0]["verdict"], "agree");
    for (args, field) in [
        (vec!["validate", "--omega", "0.3,-1"], "omega"),
        (
            vec!["validate", "--omega", "0.3", "--period-tol", "0"],
            "period-tol",
        ),
        (vec!["time", "--omega", "0"], "omega"),
        (vec!["time", "--omega", "0.5", "--periods", "0"], "periods"),
        (vec!["time", "--omega", "0.5", "--rtol", "-1e-9"], "rtol"),
        (
            vec!["time", "--omega", "0.5", "--max-periods", "0"],
            "max-periods",
        ),
        (
            vec!["time", "--omega", "0.5", "--initial", "sideways"],
            "initial",
        ),
        (
            vec![
                "time",
                "--system",
                "linear",
                "--omega",
                "0.5",
                "--methods",
                "coulomb",
            ],
            "methods",
        ),
    ] {
        let bad = tmp("bad");
        let o = stickslip()
            .args(&args)
            .arg("--out")
            .arg(&bad)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(
            err.contains(&format!("invalid {field} =")),
            "{args:?}: {err}"
        );
        // Refused before any work: not even the output folder exists.
        assert!(!bad.exists(), "{args:?}");
    }
}

#[test]
fn tanh_stiffness_in_stick_is_the_stability_bound_and_stays_practical() {
    // The simplified system with I1 = 0.01 sticks 42 % of the period: there ∂f/∂v = σ and the
    // δ1' equation has the eigenvalue λ = −σ/I1 = −5000, so DOPRI5 (stability boundary
    // |hλ| ≈ 3.3 on the real axis) needs h ≤ 6.6e-4 whatever the tolerance. The symptom of
    // stiffness: loosening rtol 1000-fold barely reduces the steps of the tanh integration,
    // while the exact-Coulomb integration (stick is δ1' = 0 exactly, no fast mode) scales with
    // the tolerance as a non-stiff problem does.
    let p = Params {
        system: System::Simplified,
        i1: 0.01,
        zeta: 0.02,
        tm: 0.5,
        tp: 1.2,
        ..Default::default()
    };
    let omega = 0.5;
    let s = HbmSettings::default();
    let mut steps = std::collections::HashMap::new();
    let mut stick = 0.0;
    for rtol in [1e-6, 1e-9] {
        let cfg = IntegrationSettings {
            rtol,
            atol: rtol * 1e-2,
            ..Default::default()
        };
        for m in [Method::Smooth, Method::Coulomb] {
            let r = steady_state(&p, omega, &s, m, &Initial::Rest, &cfg).unwrap();
            assert!(r.is_periodic());
            println!(
                "rtol {rtol:.0e} {:8} {:6} steps/period, {} rejected of {}",
                m.label(p.system),
                r.steps_per_period,
                r.stats.rejected,
                r.stats.accepted + r.stats.rejected
            );
            if m == Method::Coulomb {
                stick = r.summary.as_ref().unwrap().stick_fraction;
            }
            steps.insert(
                (m, (rtol.log10().round()) as i32),
                r.steps_per_period as f64,
            );
        }
    }
    let period = std::f64::consts::TAU / omega;
    let bound = stick * period / (3.3 * p.i1 / p.sigma);
    let tanh_ratio = steps[&(Method::Smooth, -9)] / steps[&(Method::Smooth, -6)];
    let coulomb_ratio = steps[&(Method::Coulomb, -9)] / steps[&(Method::Coulomb, -6)];
    println!(
        "stick fraction {stick:.3}: stability bound {bound:.0} steps/period; tanh steps x{tanh_ratio:.2}, coulomb x{coulomb_ratio:.2} for rtol 1e-6 -> 1e-9"
    );
    // The tanh step count at the loose tolerance is the stability bound's order (the slope
    // ∂f/∂v = σ·sech² is below σ near the stick edges, hence the factor 0.5) ...
    assert!(steps[&(Method::Smooth, -6)] > 0.5 * bound);
    // ... and tightening 1000-fold costs less than 2.5x (a non-stiff 5th-order problem: 1000^(1/5) ≈ 4).
    assert!(tanh_ratio < 2.5, "{tanh_ratio}");
    assert!(coulomb_ratio > 3.0, "{coulomb_ratio}");
}

#[test]
fn mhbm_converges_to_the_integration_as_harmonics_grow() {
    // Where nh = 12 is not enough (Den Hartog with stops, a light simplified system), the
    // MHBM's difference from the integration of the same equations must fall with nh: it is
    // truncation, not a modelling error. The integration's own error (rtol 1e-9, steady to 1e-8)
    // is ~1e-7 relative; 5e-4 at nh = 96 is well above it and far below the nh = 12 gap.
    let cases = [
        (
            "den-hartog tanh",
            Params {
                system: System::DenHartog,
                zeta: 0.05,
                tm: 0.0,
                tp: 1.25,
                ..Default::default()
            },
            0.9,
        ),
        (
            "simplified I1 = 0.5",
            Params {
                system: System::Simplified,
                i1: 0.5,
                zeta: 0.02,
                tm: 0.5,
                tp: 1.5,
                ..Default::default()
            },
            0.5,
        ),
    ];
    for (name, p, omega) in cases {
        let reference_settings = HbmSettings {
            samples: 4096,
            ..Default::default()
        };
        let cfg = IntegrationSettings {
            period_tol: 1e-8,
            ..Default::default()
        };
        let r = steady_state(
            &p,
            omega,
            &reference_settings,
            Method::Smooth,
            &Initial::Rest,
            &cfg,
        )
        .unwrap();
        let reference = r.summary.unwrap();
        let mut last = f64::INFINITY;
        for (nh, n) in [(12usize, 256usize), (24, 512), (48, 1024), (96, 2048)] {
            let s = HbmSettings::new(nh, n).unwrap();
            let (sol, _) = solve_mhbm(&p, omega, &s).unwrap();
            assert!(sol.converged(), "{name} nh {nh}");
            let m = Summary::from_coeffs(&p, omega, &s, &sol.coeffs);
            let err = (m.d2_rms - reference.d2_rms).abs() / reference.d2_rms;
            println!(
                "{name}, Omega {omega}: nh {nh:3}: d2_rms {:.7} vs integration {:.7} ({:.4} %)",
                m.d2_rms,
                reference.d2_rms,
                100.0 * err
            );
            assert!(err < last, "{name}: not decreasing at nh {nh}");
            last = err;
        }
        assert!(last < 5e-4, "{name}: {last}");
    }
}

#[test]
fn every_model_and_law_matches_its_integration() {
    use stickslip::integrate::validate::Verdict;
    // One point each for the models the paper-case test does not cover. Viscous and cubic laws
    // are smooth, so nh = 12 is far more than enough: the MHBM must agree to ~1e-8 (the
    // integration's tolerance), not merely within the percent limits.
    let sets = [
        (
            Params {
                friction: FrictionKind::Decaying,
                mu_k: 0.8,
                alpha: 2.0,
                ..Default::default()
            },
            0.5,
            None,
        ),
        (
            Params {
                system: System::DenHartog,
                zeta: 0.05,
                tm: 0.3,
                tp: 1.25,
                ..Default::default()
            },
            2.0,
            None,
        ),
        (
            Params {
                system: System::Duffing,
                zeta: 0.05,
                gamma: 0.1,
                force: 0.5,
                ..Default::default()
            },
            1.5,
            Some(1e-8),
        ),
        (
            Params {
                system: System::Linear,
                ..Default::default()
            },
            0.5,
            Some(1e-8),
        ),
    ];
    for (p, omega, tight) in sets {
        let cfg = ValidationConfig {
            params: p.clone(),
            settings: HbmSettings::default(),
            omegas: vec![omega],
            integration: IntegrationSettings::default(),
            coulomb: true,
            limits: Limits::default(),
        };
        let rep = validate(&cfg).unwrap();
        let q = &rep.points[0];
        let c = q.mhbm_vs_smooth.expect("both converged");
        println!(
            "{} {}: d1p_max {:.2e} d1p_min {:.2e} d2_rms {:.2e} d2_max {:.2e}; coulomb {:?}",
            p.system.as_str(),
            p.friction.as_str(),
            c.d1p_max.relative,
            c.d1p_min.relative,
            c.d2_rms.relative,
            c.d2_max.relative,
            q.coulomb.as_ref().map(|c| &c.status)
        );
        assert_eq!(q.verdict, Verdict::Agree, "{p:?}");
        if let Some(t) = tight {
            for d in [c.d1p_max, c.d1p_min, c.d2_rms, c.d2_max] {
                assert!(d.relative < t, "{p:?}: {d:?}");
            }
        }
        assert_eq!(q.coulomb.is_some(), p.system.has_friction());
    }
}

#[test]
fn tanh_integration_converges_to_exact_coulomb_as_sigma_grows() {
    // No closed form exists for stick-slip in the torsional system, but the regularised law
    // tends to the set-valued one: tanh(σv) differs from sgn(v) only for |v| ≲ 1/σ and the
    // creep in stick is O(1/σ), so the steady states must approach the event-driven exact
    // Coulomb solution at a rate ~1/σ. This checks the stick/slip logic of the event-driven
    // integrator (eq. 4a with δ1'' = 0, break-away at |T_f| = 1) where Den Hartog cannot.
    let s = HbmSettings::default();
    let cfg = IntegrationSettings {
        rtol: 1e-8,
        atol: 1e-10,
        ..Default::default()
    };
    let sigmas = [50.0, 200.0, 800.0, 3200.0];
    for omega in [0.32, 0.5] {
        let exact = steady_state(
            &Params::default(),
            omega,
            &s,
            Method::Coulomb,
            &Initial::Rest,
            &cfg,
        )
        .unwrap();
        let e = exact.summary.unwrap();
        let mut rms_diff = Vec::new();
        let mut max_diff = Vec::new();
        for sigma in sigmas {
            let p = Params {
                sigma,
                ..Default::default()
            };
            let r = steady_state(&p, omega, &s, Method::Smooth, &Initial::Rest, &cfg).unwrap();
            let m = r.summary.unwrap();
            rms_diff.push((m.d2_rms - e.d2_rms).abs() / e.d2_rms);
            max_diff.push((m.d1p_max - e.d1p_max).abs() / e.d1p_max);
            println!(
                "Omega {omega}, sigma {sigma:6}: d2_rms {:.6} vs Coulomb {:.6} ({:.2e}), d1p_max {:.5} vs {:.5} ({:.2e}), {} steps/period",
                m.d2_rms, e.d2_rms, rms_diff.last().unwrap(), m.d1p_max, e.d1p_max, max_diff.last().unwrap(), r.steps_per_period
            );
        }
        for d in [&rms_diff, &max_diff] {
            for w in d.windows(2) {
                assert!(w[1] < w[0], "Omega {omega}: not decreasing {d:?}");
            }
            // Observed rate over σ = 50..3200 (measured ≈ 0.9); [0.7, 1.2] brackets O(1/σ).
            let rate = -log_slope(&sigmas, d);
            println!("  rate {rate:.3}");
            assert!(rate > 0.7 && rate < 1.2, "Omega {omega}: rate {rate}");
        }
        assert!(rms_diff[3] < 1e-3, "{rms_diff:?}");
    }
}
