//! Torsional networks (`system = "driveline"`): the paper's systems written as networks against
//! the built-in models, a linear network against its closed form, and the refusals.

mod problems;

use problems::{driveline, network, paper_network, TWO_CLUTCHES};
use stickslip::eval::cpu::CpuEvaluator;
use stickslip::model::Operators;
use stickslip::params::network::Network;
use stickslip::params::{HbmSettings, OmegaRange, Params, System};
use stickslip::sweep::{sweep, Direction, SweepConfig};

/// A sequential sweep of `params` on the CPU backend.
fn cpu_sweep(
    params: &Params,
    settings: HbmSettings,
    range: OmegaRange,
    direction: Direction,
) -> stickslip::sweep::SweepResult {
    sweep(
        &mut CpuEvaluator::new(settings.samples, settings.harmonics),
        &SweepConfig {
            params: params.clone(),
            settings,
            range,
            direction,
        },
    )
    .unwrap()
}

/// The spring twist's coefficients of a network solution (θa − θb from the recovery).
fn twist_coeffs(
    net: &Network,
    omega: f64,
    s: &HbmSettings,
    coeffs: &[f64],
    spring: usize,
) -> Vec<f64> {
    let params = driveline(net.clone());
    let ops = Operators::new(&params, omega, s);
    let aft = stickslip::hbm::aft::Aft::new(s.samples);
    let mut ws = aft.scratch();
    let dim = s.coeffs_per_interface();
    let nf = net.n_interfaces();
    let mut torque = vec![0.0; nf * dim];
    for j in 0..nf {
        let mut v = vec![0.0; s.samples];
        aft.synthesize(&coeffs[j * dim..(j + 1) * dim], &mut v, &mut ws);
        let f: Vec<f64> = v
            .iter()
            .map(|&x| net.clutches[j].capacity * ops.laws[j].force(x))
            .collect();
        aft.analyze(&f, &mut torque[j * dim..(j + 1) * dim], &mut ws);
    }
    let resp = net.response(omega, s.harmonics, coeffs, &torque);
    let ends = net.springs[spring].ends;
    let angle = |nd: stickslip::params::network::Node, k: usize| {
        nd.index().map_or(0.0, |i| resp.angles[i][k])
    };
    (0..dim)
        .map(|k| angle(ends[0], k) - angle(ends[1], k))
        .collect()
}

/// The paper's torsional system (Table 1, Fig. 12) as a network reproduces `--system
/// torsional` point by point: δ1' ↔ the clutch slip, δ2 ↔ the spring twist.
#[test]
fn the_paper_torsional_system_as_a_network_reproduces_the_built_in_model() {
    let (builtin, mut settings, _) = problems::paper_case();
    // A tighter ε than the default 1e-10: the two residues differ by the factor M of eq. (26)
    // (the network's is eq. 26 divided by it), so each solve stops at a slightly different
    // iterate; at 1e-12 both lie within ~1e-12 of the exact root, well inside the 1e-10 asked.
    settings.tol = 1e-12;
    let range = OmegaRange::new(0.2, 1.0, 0.01).unwrap();
    let net = paper_network(&builtin);
    let params = driveline(net.clone());
    let reference = cpu_sweep(&builtin, settings, range, Direction::Up);
    let result = cpu_sweep(&params, settings, range, Direction::Up);
    assert_eq!(reference.points.len(), result.points.len());
    let mut worst: f64 = 0.0;
    for (r, n) in reference.points.iter().zip(&result.points) {
        assert!(
            r.solution.converged() && n.solution.converged(),
            "Ω = {}",
            r.omega
        );
        let scale = r.solution.coeffs.iter().fold(1.0f64, |m, x| m.max(x.abs()));
        for (a, b) in r.solution.coeffs.iter().zip(&n.solution.coeffs) {
            worst = worst.max((a - b).abs() / scale);
        }
        // δ2 of the built-in model: H⁻¹·c (eq. 21b), from its own waveforms.
        let wf = stickslip::results::Waveforms::from_coeffs(
            &builtin,
            r.omega,
            &settings,
            &r.solution.coeffs,
        );
        let twist = twist_coeffs(&net, n.omega, &settings, &n.solution.coeffs, 0);
        let d2_scale = wf.d2_coeffs.iter().fold(1.0f64, |m, x| m.max(x.abs()));
        for (a, b) in wf.d2_coeffs.iter().zip(&twist) {
            worst = worst.max((a - b).abs() / d2_scale);
        }
    }
    eprintln!("largest relative difference {worst:e}");
    assert!(worst < 1e-10, "largest relative difference {worst:e}");
}

/// Den Hartog's damper {m: 1; spring m–ground; clutch m–ground} reproduces `--system
/// den-hartog`: the built-in's unknown is δ, the network's the slip δ' = ΩD·δ.
#[test]
fn den_hartog_as_a_network_reproduces_the_built_in_model() {
    let builtin = Params {
        system: System::DenHartog,
        zeta: 0.0,
        tp: 1.25,
        tm: 0.0,
        ..Params::default()
    };
    let mut settings = HbmSettings::new(12, 256).unwrap();
    settings.tol = 1e-12;
    let net = network(
        r#"
        inertia = [{ name = "m", inertia = 1.0 }]
        spring = [{ name = "k", between = ["m", "ground"], stiffness = 1.0 }]
        clutch = [{ name = "c", between = ["m", "ground"], capacity = 1.0 }]
        torque = [{ name = "p", at = "m", orders = [{ order = 1, amplitude = 1.25 }] }]
        "#,
    );
    let range = OmegaRange::new(0.5, 1.4, 0.01).unwrap();
    let reference = cpu_sweep(&builtin, settings, range, Direction::Up);
    let result = cpu_sweep(&driveline(net.clone()), settings, range, Direction::Up);
    let mut worst: f64 = 0.0;
    for (r, n) in reference.points.iter().zip(&result.points) {
        assert!(
            r.solution.converged() && n.solution.converged(),
            "Ω = {}",
            r.omega
        );
        let twist = twist_coeffs(&net, n.omega, &settings, &n.solution.coeffs, 0);
        let scale = r.solution.coeffs.iter().fold(1.0f64, |m, x| m.max(x.abs()));
        for (a, b) in r.solution.coeffs.iter().zip(&twist) {
            worst = worst.max((a - b).abs() / scale);
        }
    }
    eprintln!("largest relative difference {worst:e}");
    assert!(worst < 1e-10, "largest relative difference {worst:e}");
}

/// The nf-interface residue and the fast Jacobian of J = A + M·G·P against central
/// differences of that residue, for two clutches.
#[test]
fn the_jacobian_of_two_interfaces_matches_finite_differences() {
    let net = network(TWO_CLUTCHES);
    let params = driveline(net);
    let mut s = HbmSettings::new(5, 64).unwrap();
    s.interfaces = 2;
    let omega = 0.83;
    let dim = s.n_coeffs();
    let a: Vec<f64> = (0..dim)
        .map(|i| 0.05 * ((i * 37 % 11) as f64 - 5.0))
        .collect();
    let mut ev = CpuEvaluator::new(s.samples, s.harmonics);
    let (_, slopes) = problems::evaluate_one(&mut ev, &params, omega, &s, &a);
    let ops = Operators::new(&params, omega, &s);
    let aft = stickslip::hbm::aft::Aft::new(s.samples);
    let mut ws = stickslip::newton::AssemblyScratch::new(&aft, s.harmonics);
    let jac = ws.jacobian(&aft, &ops, &slopes).to_vec();
    let h = 1e-6;
    let mut worst: f64 = 0.0;
    for j in 0..dim {
        let (mut ap, mut am) = (a.clone(), a.clone());
        ap[j] += h;
        am[j] -= h;
        let (rp, _) = problems::evaluate_one(&mut ev, &params, omega, &s, &ap);
        let (rm, _) = problems::evaluate_one(&mut ev, &params, omega, &s, &am);
        for i in 0..dim {
            let fd = (rp[i] - rm[i]) / (2.0 * h);
            worst = worst.max((fd - jac[i * dim + j]).abs() / (1.0 + jac[i * dim + j].abs()));
        }
    }
    // Central differences: O(h²·R''') ≈ 1e-12·σ² plus round-off 1e-16/h ≈ 1e-10: 1e-6 is ample
    // and far below any error of a wrong block (O(1)).
    assert!(worst < 1e-6, "worst {worst:e}");
}

/// A network with no clutch is linear: every harmonic solves exactly, with no Newton step, and
/// matches the closed form of a two-mass chain, θ = Z⁻¹T by Cramer's rule.
#[test]
fn a_network_without_clutches_matches_its_closed_form() {
    let (i1, i2, k1, c1, k2, c2) = (2.0, 0.5, 3.0, 0.1, 1.0, 0.05);
    let net = network(&format!(
        r#"
        inertia = [{{ name = "a", inertia = {i1} }}, {{ name = "b", inertia = {i2} }}]
        spring = [{{ name = "ground_spring", between = ["a", "ground"], stiffness = {k1}, damping = {c1} }},
                  {{ name = "coupling", between = ["a", "b"], stiffness = {k2}, damping = {c2} }}]
        torque = [{{ name = "t", at = "a", mean = 0.3, orders = [{{ order = 1, amplitude = 1.0 }}, {{ order = 3, amplitude = 0.2, phase = 1.0 }}] }}]
        "#
    ));
    let mut s = HbmSettings::new(4, 32).unwrap();
    s.interfaces = 0;
    let params = driveline(net.clone());
    for omega in [0.3, 0.9, 1.7] {
        let mut solver = stickslip::solver::Solver::cpu(s);
        let sol = solver.solve_one(&params, omega, &[]).unwrap();
        assert!(sol.converged() && sol.residual == 0.0);
        let resp = net.response(omega, s.harmonics, &[], &[]);
        use rustfft::num_complex::Complex64 as C;
        for (n, t) in [(1usize, C::new(1.0, 0.0)), (3, C::from_polar(0.2, 1.0))] {
            let w = n as f64 * omega;
            let z11 = C::new(k1 + k2 - w * w * i1, w * (c1 + c2));
            let z12 = C::new(-k2, -w * c2);
            let z22 = C::new(k2 - w * w * i2, w * c2);
            let det = z11 * z22 - z12 * z12;
            let (ta, tb) = (t * z22 / det, -t * z12 / det);
            for (i, want) in [(0, ta), (1, tb)] {
                let got = C::new(resp.angles[i][2 * n - 1], resp.angles[i][2 * n]);
                // Round-off of a 2×2 solve: 1e-13 relative.
                assert!(
                    (got - want).norm() < 1e-13 * (1.0 + want.norm()),
                    "Ω {omega} n {n}: {got} vs {want}"
                );
            }
        }
        // The mean: K·θ0 = T0 with the chain grounded through a: θa = θb = 0.3/k1.
        assert!((resp.angles[0][0] - 0.3 / k1).abs() < 1e-14);
        assert!((resp.angles[1][0] - 0.3 / k1).abs() < 1e-14);
    }
}

fn case_dir(name: &str) -> std::path::PathBuf {
    let d = problems::scratch_dir("driveline", name);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// `sweep` on a driveline case writes the columns of the README in their order, marks the
/// drifting road-load damper `nan` with its reason in sweep.json, and draws its maps.
#[test]
fn a_driveline_sweep_writes_its_columns() {
    let dir = case_dir("columns");
    let out = dir.join("out");
    let o = problems::stickslip()
        .args([
            "sweep",
            "cases/driveline-two-clutch.toml",
            "--omega",
            "0.3:0.9:0.05",
            "--harmonics",
            "12",
            "--samples",
            "256",
            "--quiet",
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let table = stickslip::results::write::Table::read(&out.join("sweep.csv")).unwrap();
    let mut want: Vec<String> = ["omega", "direction", "converged", "iterations", "residual"]
        .map(String::from)
        .to_vec();
    for c in ["tcc", "hysteresis"] {
        for q in [
            "slip_max",
            "slip_min",
            "slip_mean",
            "torque_max",
            "torque_min",
            "stick_fraction",
        ] {
            want.push(format!("{c}.{q}"));
        }
    }
    for s in ["damper", "shaft", "road"] {
        for q in [
            "twist_max",
            "twist_min",
            "twist_mean",
            "twist_rms",
            "twist_rms_ac",
        ] {
            want.push(format!("{s}.{q}"));
        }
        for n in 0..=12 {
            want.push(format!("{s}.twist_amp_{n}"));
        }
    }
    for i in ["engine", "hub", "gearbox", "vehicle"] {
        want.push(format!("{i}.accel_rms_ac"));
    }
    want.extend(["stable".into(), "max_multiplier".into()]);
    assert_eq!(table.header, want);
    assert_eq!(table.rows.len(), 13);
    assert!(table
        .str_column("converged")
        .unwrap()
        .iter()
        .all(|c| *c == "true"));
    // The vehicle turns at a mean speed against the road damper: its twist drifts.
    assert!(table
        .str_column("road.twist_rms")
        .unwrap()
        .iter()
        .all(|c| *c == "nan"));
    // The washer sits in parallel with the damper springs: its mean slip is zero exactly
    // (kinematically), to round-off of the condensation.
    for m in table.f64_column("hysteresis.slip_mean").unwrap() {
        assert!(m.abs() < 1e-9, "{m}");
    }
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("sweep.json")).unwrap()).unwrap();
    assert_eq!(json["system"], "driveline");
    assert_eq!(json["counts"]["converged"], 13);
    assert!(json["notes"]
        .as_array()
        .unwrap()
        .iter()
        .any(|n| n.as_str().unwrap().starts_with("road:")));
    // The maps decode, one slip panel per clutch; `plot` redraws them from the csv alone and
    // refuses a kind that has no driveline form.
    for (name, kind, height) in [("slip.png", "1", 1250), ("twist_rms.png", "3", 1125)] {
        let drawn = image::open(out.join(name)).unwrap();
        assert_eq!((drawn.width(), drawn.height()), (1200, height), "{name}");
        let again = out.join(format!("again_{name}"));
        let o = problems::stickslip()
            .args(["plot", "--kind", kind, "--out"])
            .arg(&again)
            .arg(out.join("sweep.csv"))
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let redrawn = image::open(&again).unwrap();
        assert_eq!((redrawn.width(), redrawn.height()), (1200, height));
    }
    let o = problems::stickslip()
        .args(["plot", "--kind", "6", "--out"])
        .arg(out.join("map.png"))
        .arg(out.join("sweep.csv"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("for a driveline sweep.csv"));
}

/// A case in engine speed: Ω = (cylinders/2)·rpm·2π/60 and an `rpm` column after `residual`.
#[test]
fn an_engine_speed_grid_adds_the_rpm_column() {
    let dir = case_dir("rpm");
    let text = std::fs::read_to_string("cases/driveline-paper.toml")
        .unwrap()
        .replace(
            "omega = \"0.12:1.0:0.002\"",
            "engine_rpm = \"600:900:100\"\ncylinders = 4",
        );
    // Dimensionless time: these rpm give Ω = 125.7 to 188.5; the point is the mapping.
    std::fs::write(dir.join("rpm.toml"), text).unwrap();
    let out = dir.join("out");
    let o = problems::stickslip()
        .arg("sweep")
        .arg(dir.join("rpm.toml"))
        .args(["--quiet", "--no-plots", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let table = stickslip::results::write::Table::read(&out.join("sweep.csv")).unwrap();
    assert_eq!(table.header[5], "rpm");
    let rpm = table.f64_column("rpm").unwrap();
    let omega = table.f64_column("omega").unwrap();
    let mut sorted = rpm.clone();
    sorted.sort_by(f64::total_cmp);
    assert_eq!(sorted, vec![600.0, 700.0, 800.0, 900.0]);
    for (r, w) in rpm.iter().zip(&omega) {
        assert!(
            (w - r * 2.0 * std::f64::consts::TAU / 60.0).abs() < 1e-9 * w,
            "{r} rpm at Ω {w}"
        );
    }
}

/// Bad networks are refused before any work, with exit code 2, naming the element, the key
/// and the value; no output folder is made.
#[test]
fn bad_networks_are_refused_before_any_work() {
    let dir = case_dir("refused");
    let base = std::fs::read_to_string("cases/driveline-two-clutch.toml").unwrap();
    let cases: Vec<(&str, String, &str, &str)> = vec![
        ("unknown node", base.replace("between = [\"gearbox\", \"vehicle\"]", "between = [\"gearbox\", \"wheel\"]"), "spring.shaft.between", "wheel"),
        ("self", base.replace("between = [\"gearbox\", \"vehicle\"]", "between = [\"gearbox\", \"gearbox\"]"), "spring.shaft.between", "two different nodes"),
        ("duplicate", base.replace("name = \"shaft\"", "name = \"damper\""), "spring.damper.name", "used once"),
        ("inertia with no element", format!("{base}\n[[inertia]]\nname = \"spare\"\ninertia = 1.0\n"), "inertia.spare", "connects"),
        ("inertia <= 0", base.replace("inertia = 0.6", "inertia = 0.0"), "inertia.hub.inertia", "> 0"),
        ("stiffness < 0", base.replace("stiffness = 3.0", "stiffness = -3.0"), "spring.shaft.stiffness", ">= 0"),
        ("damping < 0", base.replace("damping = 0.8", "damping = -0.8"), "spring.road.damping", ">= 0"),
        ("capacity <= 0", base.replace("capacity = 0.15", "capacity = 0.0"), "clutch.hysteresis.capacity", "> 0"),
        ("order <= 0", base.replace("order = 2,", "order = 0,"), "torque.engine_torque.orders.order", ">= 1"),
        ("order > harmonics", base.replace("order = 2,", "order = 30,"), "torque.engine_torque.orders.order", "harmonics = 24"),
        ("no path to ground", base.replace("stiffness = 0.0\ndamping = 0.8", "stiffness = 0.0\ndamping = 0.8\n").replace("[[spring]]\nname = \"road\"               # road load: a pure damper to ground\nbetween = [\"vehicle\", \"ground\"]\nstiffness = 0.0\ndamping = 0.8\n", ""), "torque.engine_torque.mean", "no path to ground"),
        ("built-in key", format!("tm = 0.3\n{base}"), "tm", "driveline"),
    ];
    for (what, text, field, allowed) in cases {
        assert_ne!(text, base, "{what}: the edit did not apply");
        let path = dir.join("case.toml");
        std::fs::write(&path, &text).unwrap();
        let out = dir.join("out");
        let o = problems::stickslip()
            .arg("sweep")
            .arg(&path)
            .arg("--out")
            .arg(&out)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{what}: {err}");
        assert!(err.contains(field), "{what}: no {field} in: {err}");
        assert!(err.contains(allowed), "{what}: no {allowed} in: {err}");
        assert!(!out.exists(), "{what}: an output folder was made");
    }
    // Elements under a built-in system.
    std::fs::write(
        dir.join("case.toml"),
        base.replace("system = \"driveline\"", "system = \"torsional\""),
    )
    .unwrap();
    let o = problems::stickslip()
        .arg("sweep")
        .arg(dir.join("case.toml"))
        .arg("--out")
        .arg(dir.join("out"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("system = \"driveline\""));
}

/// `atlas --vary NAME.KEY` varies any scalar key of any element; a path that does not exist
/// or a key that is not the element's is refused before any work (exit 2, named).
#[test]
fn the_atlas_varies_any_element_key() {
    let dir = case_dir("atlas");
    let out = dir.join("out");
    let o = problems::stickslip()
        .args([
            "atlas",
            "cases/driveline-two-clutch.toml",
            "--omega",
            "0.3:0.9:0.1",
            "--vary",
            "engine_torque.amplitude.2=0:0.4:0.2",
            "--harmonics",
            "8",
            "--samples",
            "64",
            "--quiet",
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let table = stickslip::results::write::Table::read(&out.join("atlas.csv")).unwrap();
    assert_eq!(
        &table.header[..4],
        [
            "omega",
            "engine_torque.amplitude.2",
            "converged",
            "iterations"
        ]
    );
    assert_eq!(table.rows.len(), 7 * 3);
    assert!(out.join("shaft.twist_rms.npy").exists());
    // The lane with amplitude.2 = 0 is the network with its second order switched off: it
    // equals an independent sweep of a case file written that way.
    let zero: Vec<f64> = table
        .rows
        .iter()
        .filter(|r| r[1] == "0.0")
        .map(|r| {
            r[table.column("damper.twist_rms").unwrap()]
                .parse()
                .unwrap()
        })
        .collect();
    let base = std::fs::read_to_string("cases/driveline-two-clutch.toml").unwrap();
    std::fs::write(
        dir.join("zero.toml"),
        base.replace(
            "amplitude = 0.3, phase = 0.7",
            "amplitude = 0.0, phase = 0.7",
        ),
    )
    .unwrap();
    let sweep_out = dir.join("sweep");
    let o = problems::stickslip()
        .arg("sweep")
        .arg(dir.join("zero.toml"))
        .args([
            "--omega",
            "0.3:0.9:0.1",
            "--direction",
            "up",
            "--harmonics",
            "8",
            "--samples",
            "64",
            "--quiet",
            "--no-plots",
            "--out",
        ])
        .arg(&sweep_out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let sweep = stickslip::results::write::Table::read(&sweep_out.join("sweep.csv")).unwrap();
    let want = sweep.f64_column("damper.twist_rms").unwrap();
    assert_eq!(zero.len(), want.len());
    for (a, b) in zero.iter().zip(&want) {
        // Both are converged solutions of one problem from the same kind of continuation:
        // they agree to the Newton tolerance.
        assert!((a - b).abs() < 1e-8 * (1.0 + b.abs()), "{a} vs {b}");
    }
    for (path, allowed) in [
        (
            "gearbox.stiffness=1:2:0.5",
            "a key of inertia \"gearbox\": inertia",
        ),
        (
            "clutch9.capacity=1:2:0.5",
            "NAME.KEY with NAME one of the elements",
        ),
        (
            "engine_torque.amplitude.3=0:1:0.5",
            "an order N it has (1, 2)",
        ),
        ("tcc.capacity=0:1:0.5", "> 0"),
        ("tm=0:1:0.5", "NAME.KEY"),
    ] {
        let o = problems::stickslip()
            .args([
                "atlas",
                "cases/driveline-two-clutch.toml",
                "--omega",
                "0.3:0.9:0.1",
                "--vary",
                path,
                "--out",
            ])
            .arg(dir.join("refused"))
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{path}: {err}");
        assert!(err.contains(allowed), "{path}: no {allowed:?} in {err}");
        assert!(!dir.join("refused").exists());
    }
}

/// `time` and `validate` on a driveline: the MHBM against the DOPRI5 integration of the whole
/// network, from the command line, with the contract columns and a verdict per Ω.
#[test]
fn time_and_validate_take_a_driveline() {
    let dir = case_dir("time");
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
    assert_eq!(
        t.header,
        [
            "tau",
            "method",
            "tcc.slip",
            "tcc.torque",
            "hysteresis.slip",
            "hysteresis.torque",
            "damper.twist",
            "shaft.twist",
            "road.twist"
        ]
    );
    let methods = t.str_column("method").unwrap();
    assert_eq!(methods.iter().filter(|m| **m == "mhbm").count(), 512);
    assert_eq!(methods.iter().filter(|m| **m == "dopri5").count(), 512);
    let out = dir.join("validate");
    let o = problems::stickslip()
        .args([
            "validate",
            "cases/driveline-two-clutch.toml",
            "--omega",
            "0.4,0.8,1.2",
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
    let points = v["points"].as_array().unwrap();
    assert_eq!(points.len(), 3);
    for p in points {
        // 1 % (twist rms) and 3 % (slip_max) at nh = 24: tests/driveline_time.rs measures
        // 0.1-0.5 % on this network.
        assert_eq!(p["agrees"], true, "{p}");
    }
    assert!(std::fs::read_to_string(out.join("validate.md"))
        .unwrap()
        .contains("3 of 3 points agree"));
}

/// `harmonics --element SPRING` on an engine case: the engine-order map of that spring's
/// twist, with an `rpm` column, equal to the twist amplitudes a sweep writes.
#[test]
fn harmonics_writes_the_engine_order_map_of_a_spring() {
    let dir = case_dir("harmonics");
    let out = dir.join("out");
    let args = [
        "--harmonics",
        "8",
        "--samples",
        "64",
        "--direction",
        "up",
        "--quiet",
    ];
    let text = std::fs::read_to_string("cases/passenger-car.toml")
        .unwrap()
        .replace(
            "engine_rpm = \"700:6000:10\"",
            "engine_rpm = \"800:1200:50\"",
        );
    std::fs::write(dir.join("car.toml"), text).unwrap();
    let o = problems::stickslip()
        .arg("harmonics")
        .arg(dir.join("car.toml"))
        .args(["--element", "damper", "--coarse-factor", "2"])
        .args(args)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let map = stickslip::results::write::Table::read(&out.join("harmonics.csv")).unwrap();
    assert_eq!(
        &map.header[..4],
        ["omega", "rpm", "converged", "damper.twist_amp_0"]
    );
    assert_eq!(
        map.f64_column("rpm").unwrap(),
        (0..9).map(|k| 800.0 + 50.0 * k as f64).collect::<Vec<_>>()
    );
    let sweep_out = dir.join("sweep");
    let o = problems::stickslip()
        .arg("sweep")
        .arg(dir.join("car.toml"))
        .args(args)
        .args(["--no-plots", "--out"])
        .arg(&sweep_out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let sweep = stickslip::results::write::Table::read(&sweep_out.join("sweep.csv")).unwrap();
    for n in [1, 2, 4] {
        let col = format!("damper.twist_amp_{n}");
        for (a, b) in map
            .f64_column(&col)
            .unwrap()
            .iter()
            .zip(sweep.f64_column(&col).unwrap())
        {
            // Converged solutions of one problem: equal to the Newton tolerance.
            assert!((a - b).abs() <= 1e-8 * (1.0 + b.abs()), "{col}: {a} vs {b}");
        }
    }
    let o = problems::stickslip()
        .args([
            "harmonics",
            "cases/passenger-car.toml",
            "--element",
            "clutch",
            "--out",
        ])
        .arg(dir.join("refused"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("the name of a [[spring]]"));
}

/// Floquet stability of a network (its monodromy matrix, and the argument principle on its
/// condensed Hill determinant as a cross-check) against the built-in model's monodromy, on the
/// paper's system with a steep negative-slope law (μk = 0.3,
/// α = 10, ζ = 0.005), whose down branch is unstable over Ω ≈ 0.464-0.518.
#[test]
fn network_floquet_stability_matches_the_built_in_hill_method() {
    let builtin = Params {
        friction: stickslip::params::FrictionKind::Decaying,
        mu_k: 0.3,
        alpha: 10.0,
        zeta: 0.005,
        ..Params::default()
    };
    let settings = HbmSettings::default();
    let net = network(
        r#"
        inertia = [{ name = "i1", inertia = 10.0 }, { name = "i2", inertia = 1.0 }]
        spring = [{ name = "shaft", between = ["i2", "ground"], stiffness = 1.0, damping = 0.01 }]
        clutch = [{ name = "clutch", between = ["i1", "i2"], capacity = 1.0, friction = "decaying", sigma = 50.0, mu_k = 0.3, alpha = 10.0 }]
        torque = [{ name = "engine", at = "i1", mean = 0.5, orders = [{ order = 1, amplitude = 1.5 }] }]
        "#,
    );
    let params = driveline(net);
    let rho = stickslip::stability::network::growth_bound(params.driveline().unwrap());
    // ρ = α(1 − μk)·(1/I1 + 1/I2) = 7·1.1 for this one clutch between two inertias.
    assert!((rho - 7.7).abs() < 1e-12, "ρ = {rho}");
    let range = OmegaRange::new(0.44, 0.56, 0.004).unwrap();
    let run = |p: &Params| cpu_sweep(p, settings, range, Direction::Down);
    // The built-in sweep's solutions are the network's too (its unknowns are the clutch slip,
    // δ1'): checked by the network's own residue, so the verdicts below are on one orbit.
    let reference = run(&builtin);
    // The network's own continuation keeps the same branch through the fold at Ω ≈ 0.518 (its
    // restarts there take the μk-homotopy over the clutches): the same points converge, to
    // the same coefficients within a few Newton tolerances (two solves of one system, 1e-10
    // each, through different but equivalent residues).
    let own = run(&params);
    for (a, b) in reference.points.iter().zip(&own.points) {
        assert_eq!(a.omega, b.omega);
        assert_eq!(
            a.solution.converged(),
            b.solution.converged(),
            "Ω {}: built-in {:?}, network {:?}",
            a.omega,
            a.solution.reason,
            b.solution.reason
        );
        if a.solution.converged() {
            let diff = a
                .solution
                .coeffs
                .iter()
                .zip(&b.solution.coeffs)
                .map(|(x, y)| (x - y).abs())
                .fold(0.0, f64::max);
            assert!(
                diff < 1e-8,
                "Ω {}: coefficients differ by {diff:e}",
                a.omega
            );
        }
    }
    let (hill, _) = stickslip::results::stability::grid_stability(&builtin, &settings, &reference);
    let (mut unstable, mut agree, mut compared) = (0, 0, 0);
    let mut ev = CpuEvaluator::new(settings.samples, settings.harmonics);
    for (r, h) in reference.points.iter().zip(&hill) {
        let Some(h) = h.as_ref() else {
            continue;
        };
        let (res, _) =
            problems::evaluate_one(&mut ev, &params, r.omega, &settings, &r.solution.coeffs);
        let norm = res.iter().map(|x| x * x).sum::<f64>().sqrt();
        // The built-in residue is below 1e-10; the network's is that divided by |M| ≤ ~1e2.
        assert!(norm < 1e-8, "Ω {}: the network's residue {norm:e}", r.omega);
        let p = r;
        let f = stickslip::stability::network::network_floquet(
            &params,
            p.omega,
            &settings,
            &p.solution.coeffs,
        )
        .unwrap();
        let count = stickslip::stability::network::count_unstable_exponents(
            &params,
            p.omega,
            &settings,
            &p.solution.coeffs,
        )
        .unwrap();
        eprintln!(
            "Ω {:.3}: built-in stable {} |μ| {:.6} ({}) | network {:?} |μ| {:.6} | Hill count {:?} ({} evaluations)",
            r.omega,
            h.stable,
            h.max_multiplier,
            h.method,
            f.stable(),
            f.max_multiplier,
            count.unstable,
            count.evaluations
        );
        // The network's monodromy (an exponential splitting, Richardson-combined) against the
        // built-in model's RK4 monodromy (converged to ~1e-9): two integrations of the same
        // variational equation in different coordinates; 1e-4 relative is 5x the splitting's
        // error measured at this case's step count (2e-5).
        assert!(
            (f.max_multiplier - h.max_multiplier).abs() < 1e-4 * h.max_multiplier,
            "Ω {}: |μ| {} against {}",
            r.omega,
            f.max_multiplier,
            h.max_multiplier
        );
        // The frequency-domain count agrees with the time-domain verdict.
        assert_eq!(count.stable(), Some(h.stable), "Ω {}", r.omega);
        // The energy bound of `stability::network`: no exponent right of ρ. The monodromy's
        // largest multiplier gives the rightmost exponent, Re λ = ln|μ|·Ω/2π, independently.
        let rightmost = h.max_multiplier.ln() * r.omega / std::f64::consts::TAU;
        assert!(
            rightmost <= rho,
            "Ω {}: Re λ {rightmost} > ρ {rho}",
            r.omega
        );
        compared += 1;
        if f.stable() == Some(h.stable) {
            agree += 1;
        }
        if !h.stable {
            unstable += 1;
        }
    }
    // 14 unstable and 6 stable points of the built-in sweep's converged ones (it does not
    // converge above the fold from its start at 0.56): every verdict agrees.
    assert!(
        unstable >= 10 && compared - unstable >= 5,
        "{unstable} unstable of {compared}"
    );
    assert_eq!(agree, compared);
}

/// The energy bound of `stability::network`: with a law that never falls (tanh) no periodic
/// solution of a network can be unstable, so the verdict takes no evaluation. Checked against
/// the built-in model's Floquet multipliers (monodromy or Hill) on the paper's Table 1 sweep,
/// an independent computation that knows nothing of the bound: every |μ| ≤ 1 + 1e-6 (the
/// tolerance of its own verdict).
#[test]
fn a_network_of_tanh_laws_is_stable_by_the_energy_bound() {
    let builtin = Params::default();
    let settings = HbmSettings::default();
    let params = driveline(paper_network(&builtin));
    assert_eq!(
        stickslip::stability::network::growth_bound(params.driveline().unwrap()),
        0.0
    );
    let range = OmegaRange::new(0.12, 1.0, 0.01).unwrap();
    let reference = cpu_sweep(&builtin, settings, range, Direction::Up);
    let (verdicts, _) =
        stickslip::results::stability::grid_stability(&builtin, &settings, &reference);
    let (mut checked, mut worst) = (0, 0.0f64);
    for (p, v) in reference.points.iter().zip(&verdicts) {
        let Some(v) = v else { continue };
        assert!(
            v.stable && v.max_multiplier <= 1.0 + 1e-6,
            "Ω {}: |μ| {}",
            p.omega,
            v.max_multiplier
        );
        let f = stickslip::stability::network::network_floquet(
            &params,
            p.omega,
            &settings,
            &p.solution.coeffs,
        )
        .unwrap();
        assert_eq!(f.stable(), Some(true));
        assert_eq!(
            f.method,
            stickslip::stability::network::VerdictMethod::EnergyBound
        );
        // The network's monodromy against the built-in one (see the test above for 1e-4).
        assert!(
            (f.max_multiplier - v.max_multiplier).abs() < 1e-4 * v.max_multiplier,
            "Ω {}: |μ| {} against {}",
            p.omega,
            f.max_multiplier,
            v.max_multiplier
        );
        worst = worst.max((f.max_multiplier / v.max_multiplier - 1.0).abs());
        checked += 1;
    }
    eprintln!("{checked} points, |μ| within {worst:e} relative of the built-in monodromy");
    assert!(checked >= 80, "{checked} points");
}

/// The built-in systems' integrations and Hill's method refuse a driveline with an error
/// (never a panic): networks have `integrate::network` and `stability::network`.
#[test]
fn the_built_in_paths_refuse_a_driveline() {
    let params = driveline(paper_network(&Params::default()));
    let s = HbmSettings::default();
    let e = stickslip::integrate::steady_state(
        &params,
        0.5,
        &s,
        stickslip::integrate::Method::Smooth,
        &stickslip::integrate::Initial::Rest,
        &Default::default(),
    )
    .unwrap_err();
    assert!(e.to_string().contains("integrate::network"), "{e}");
    let e = stickslip::stability::one_element_matrices(&params, 0.5, "Hill's method").unwrap_err();
    assert!(e.to_string().contains("stability::network"), "{e}");
}
