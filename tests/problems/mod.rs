//! The library of test problems, each with its reference, shared by the tests (and benches).
#![allow(dead_code)]

use std::path::PathBuf;
use std::process::Command;
use std::sync::Arc;
use stickslip::eval::{Batch, Evaluation, Evaluator, Point};
use stickslip::model::Operators;
use stickslip::params::network::{Network, NetworkRef, NetworkSpec};
use stickslip::params::{FrictionKind, HbmSettings, OmegaRange, Params, System};

/// R and ∂f/∂v at the samples for one point (p, Ω = w, coefficients a) through `ev`.
pub fn evaluate_one(
    ev: &mut dyn Evaluator,
    p: &Params,
    w: f64,
    s: &HbmSettings,
    a: &[f64],
) -> (Vec<f64>, Vec<f64>) {
    let ops = [Operators::new(p, w, s)];
    let pts = [Point {
        omega: w,
        params: p.clone(),
    }];
    let mut out = Evaluation::default();
    ev.evaluate(
        &Batch {
            settings: s,
            points: &pts,
            ops: &ops,
            coeffs: a,
        },
        &mut out,
    )
    .unwrap();
    (out.residues, out.slopes)
}

/// The `stickslip` binary of this build.
pub fn stickslip() -> Command {
    Command::new(env!("CARGO_BIN_EXE_stickslip"))
}

/// An empty scratch directory for one test, `stickslip-{suite}-{pid}-{name}` under the system's
/// temp dir (whatever an earlier run left there is removed).
pub fn scratch_dir(suite: &str, name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("stickslip-{suite}-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// The paper's driveline case (Table 1, Fig. 12): I1 = 10, ζ = 0.02, T_m = 0.5, T_p = 1.5, σ = 50.
pub fn paper_case() -> (Params, HbmSettings, OmegaRange) {
    (
        Params::default(),
        HbmSettings::default(),
        OmegaRange::new(0.12, 1.0, 0.002).unwrap(),
    )
}

/// Fig. 3's linear variant; reference: eq. (6), ⟨δ1'⟩ = T_m/(2ζ1) = 0.625, ⟨δ2⟩ = T_m = 0.5.
pub fn linear_case() -> Params {
    Params {
        system: System::Linear,
        i1: 0.01,
        zeta1: 0.4,
        zeta: 0.001,
        tm: 0.5,
        tp: 4.5,
        ..Default::default()
    }
}

/// The simplified system of Figs. 6-7; reference: eq. (17)-(18).
/// σ = 0.2 with N = 1024: the slip velocity is ~400/Ω here, so this keeps σ·|δ1'| as sharp as
/// the paper's σ = 50 on the driveline while N resolves each friction reversal.
pub fn simplified_case() -> (Params, HbmSettings) {
    (
        Params {
            system: System::Simplified,
            i1: 0.01,
            zeta: 0.001,
            tm: 0.5,
            tp: 4.5,
            sigma: 0.2,
            ..Default::default()
        },
        HbmSettings {
            samples: 1024,
            ..Default::default()
        },
    )
}

/// Den Hartog's damper of Fig. 18; reference: his non-stop closed form.
pub fn den_hartog_case() -> Params {
    Params {
        system: System::DenHartog,
        zeta: 0.0,
        tm: 0.0,
        tp: 1.25,
        ..Default::default()
    }
}

/// A hardening Duffing oscillator with the textbook jump (γ = 0.1, F = 0.1, ζ = 0.02): over
/// Ω 0.8-1.6 the up sweep rides the resonant branch to its fold near Ω = 1.16, the down sweep
/// the other one. Reference: two solutions at one Ω there (the sweeps disagree).
#[allow(dead_code)]
pub fn duffing_jump_case() -> (Params, OmegaRange) {
    (
        Params {
            system: System::Duffing,
            force: 0.1,
            ..Default::default()
        },
        OmegaRange::new(0.8, 1.6, 0.004).unwrap(),
    )
}

/// The decaying law of Fig. 17 at μk.
pub fn decaying_case(mu_k: f64) -> Params {
    Params {
        friction: FrictionKind::Decaying,
        mu_k,
        alpha: 2.0,
        ..Default::default()
    }
}

/// Every model with every law it takes, with a frequency where it is in stick-slip.
pub fn all_models() -> Vec<(&'static str, Params, f64)> {
    let mut v = vec![
        ("torsional tanh", Params::default(), 0.3),
        ("torsional decaying", decaying_case(0.9), 0.3),
        ("linear", linear_case(), 0.7),
        (
            "duffing",
            Params {
                system: System::Duffing,
                zeta: 0.05,
                gamma: 0.1,
                force: 0.5,
                ..Default::default()
            },
            0.6,
        ),
    ];
    let (s, _) = simplified_case();
    v.push((
        "simplified tanh",
        Params {
            sigma: 5.0,
            tp: 1.5,
            ..s.clone()
        },
        0.6,
    ));
    v.push((
        "simplified decaying",
        Params {
            sigma: 5.0,
            tp: 1.5,
            friction: FrictionKind::Decaying,
            mu_k: 0.9,
            ..s
        },
        0.6,
    ));
    v.push(("den-hartog tanh", den_hartog_case(), 0.9));
    v.push((
        "den-hartog decaying",
        Params {
            friction: FrictionKind::Decaying,
            mu_k: 0.9,
            ..den_hartog_case()
        },
        0.9,
    ));
    v
}

/// The T_m axis of the `bench` atlas (c): 0 to 0.8 in `lanes` values (at least 2), as in
/// cases/atlas-tm.toml (81 values there).
pub fn atlas_tm(lanes: usize) -> stickslip::sweep::atlas::Vary {
    let lanes = lanes.max(2);
    stickslip::sweep::atlas::Vary {
        name: "tm".into(),
        start: 0.0,
        stop: 0.8,
        step: 0.8 / (lanes - 1) as f64,
    }
}

/// The `bench` atlas (c) of `cfg` × `vary` through the atlas engine on the CPU backend (lanes
/// dealt to the current pool's threads), its files in a scratch directory removed after: what
/// it solved.
pub fn atlas_run(
    cfg: &stickslip::sweep::SweepConfig,
    vary: stickslip::sweep::atlas::Vary,
) -> stickslip::sweep::atlas::AtlasCounts {
    use stickslip::results::atlas_files::write_atlas;
    use stickslip::sweep::atlas::{AtlasConfig, AtlasOutcome};
    let out_dir = scratch_dir("atlas-run", &vary.name);
    let atlas = AtlasConfig {
        params: cfg.params.clone(),
        settings: cfg.settings,
        omega: cfg.range,
        direction: cfg.direction,
        vary: vec![vary],
        out_dir: out_dir.clone(),
        resume: false,
        group_lanes: None,
        shard: None,
        stability: false,
    };
    let mut solver = stickslip::solver::Solver::cpu(cfg.settings);
    let outcome = write_atlas(&mut solver, &atlas, &mut |_| {
        std::ops::ControlFlow::Continue(())
    });
    let _ = std::fs::remove_dir_all(&out_dir);
    match outcome.expect("the atlas runs") {
        AtlasOutcome::Finished { counts, .. } => counts,
        other => panic!("the atlas did not run to its end: {other:?}"),
    }
}

/// The network of a TOML text (the case file's [[inertia]], [[spring]], [[clutch]], [[torque]]).
pub fn network(text: &str) -> Network {
    let spec: NetworkSpec = toml::from_str(text).expect("a network");
    Network::new(spec).expect("a valid network")
}

/// `system = "driveline"` on `net`, the other parameters at their defaults.
pub fn driveline(net: Network) -> Params {
    Params {
        system: System::Driveline,
        network: Some(NetworkRef(Arc::new(net))),
        ..Params::default()
    }
}

/// {i1: I1, i2: 1; spring i2–ground k = 1, c = 2ζ; clutch i1–i2 capacity 1; torque at i1}.
pub fn paper_network(p: &Params) -> Network {
    network(&format!(
        r#"
        inertia = [{{ name = "i1", inertia = {} }}, {{ name = "i2", inertia = 1.0 }}]
        spring = [{{ name = "shaft", between = ["i2", "ground"], stiffness = 1.0, damping = {} }}]
        clutch = [{{ name = "clutch", between = ["i1", "i2"], capacity = 1.0, sigma = {} }}]
        torque = [{{ name = "engine", at = "i1", mean = {}, orders = [{{ order = 1, amplitude = {} }}] }}]
        "#,
        p.i1,
        2.0 * p.zeta,
        p.sigma,
        p.tm,
        p.tp
    ))
}

/// Two clutches, one of them in parallel with a spring, and a vehicle on road load (a part tied
/// to ground only by a damper, so it turns at a mean speed).
pub const TWO_CLUTCHES: &str = r#"
inertia = [
  { name = "engine", inertia = 4.0 },
  { name = "hub", inertia = 0.6 },
  { name = "gearbox", inertia = 1.0 },
  { name = "vehicle", inertia = 20.0 },
]
spring = [
  { name = "damper", between = ["hub", "gearbox"], stiffness = 1.5, damping = 0.03 },
  { name = "washer", between = ["hub", "gearbox"], stiffness = 0.5 },
  { name = "shaft", between = ["gearbox", "vehicle"], stiffness = 3.0, damping = 0.05 },
  { name = "road", between = ["vehicle", "ground"], damping = 0.8 },
]
clutch = [
  { name = "tcc", between = ["engine", "hub"], capacity = 1.0, sigma = 30.0 },
  { name = "hysteresis", between = ["hub", "gearbox"], capacity = 0.15, sigma = 30.0 },
]
torque = [{ name = "engine_torque", at = "engine", mean = 0.5, orders = [
  { order = 1, amplitude = 1.2 }, { order = 2, amplitude = 0.3, phase = 0.7 } ] }]
"#;
