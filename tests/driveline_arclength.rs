//! Pseudo-arclength continuation of torsional networks (`system = "driveline"`): the paper's
//! system written as a network traces the built-in model's curve point for point through its
//! folds, a two-clutch network's trace solves R = 0 and lies on the grid sweep's branch, and
//! `sweep --continuation arclength` writes the driveline columns.

mod problems;

use problems::{driveline, network, TWO_CLUTCHES};
use stickslip::eval::cpu::CpuEvaluator;
use stickslip::newton::Newton;
use stickslip::params::network::Network;
use stickslip::params::{FrictionKind, HbmSettings, OmegaRange, Params};
use stickslip::results::LabelKind;
use stickslip::solver::Solver;
use stickslip::sweep::arclength::{arclength_sweep, ArclengthResult, ArclengthSettings, Curve};
use stickslip::sweep::{sweep, Branch, Direction, SweepConfig};

/// The paper's torsional system as a network with the built-in's friction law (tanh or
/// decaying), as `problems::paper_network` writes it.
fn paper_network(p: &Params) -> Network {
    let law = match p.friction {
        FrictionKind::Tanh => String::new(),
        FrictionKind::Decaying => format!(
            ", friction = \"decaying\", mu_k = {}, alpha = {}",
            p.mu_k, p.alpha
        ),
        FrictionKind::Coulomb => ", friction = \"coulomb\"".to_string(),
        FrictionKind::CoulombDecaying => format!(
            ", friction = \"coulomb-decaying\", mu_k = {}, alpha = {}",
            p.mu_k, p.alpha
        ),
    };
    network(&format!(
        r#"
        inertia = [{{ name = "i1", inertia = {} }}, {{ name = "i2", inertia = 1.0 }}]
        spring = [{{ name = "shaft", between = ["i2", "ground"], stiffness = 1.0, damping = {} }}]
        clutch = [{{ name = "clutch", between = ["i1", "i2"], capacity = 1.0, sigma = {}{law} }}]
        torque = [{{ name = "engine", at = "i1", mean = {}, orders = [{{ order = 1, amplitude = {} }}] }}]
        "#,
        p.i1,
        2.0 * p.zeta,
        p.sigma,
        p.tm,
        p.tp
    ))
}

fn trace(
    params: &Params,
    settings: HbmSettings,
    range: OmegaRange,
    direction: Direction,
    al: &ArclengthSettings,
) -> ArclengthResult {
    let cfg = SweepConfig {
        params: params.clone(),
        settings,
        range,
        direction,
    };
    arclength_sweep(&mut Solver::cpu(settings), &cfg, al).unwrap()
}

fn folds(c: &Curve) -> Vec<f64> {
    c.labels
        .iter()
        .filter(|l| l.kind == LabelKind::Fold)
        .map(|l| l.omega)
        .collect()
}

/// Table 1 with the decaying law of Fig. 17 (μk = 0.9, α = 2): the curve folds twice near
/// Ω = 0.528. Written as a network it is the same curve (R = 0 of eq. 26 divided by its M,
/// in the same unknowns δ1' ↔ the clutch slip), so the two traces cut it with the same
/// hyperplanes: the same points, folds, labels and stability.
#[test]
fn the_paper_system_as_a_network_traces_the_built_in_curve_through_its_folds() {
    let builtin = Params {
        friction: FrictionKind::Decaying,
        mu_k: 0.9,
        alpha: 2.0,
        ..Params::default()
    };
    let params = driveline(paper_network(&builtin));
    // As in tests/driveline.rs: the residues differ by eq. (26)'s M, so each corrector stops
    // at a slightly different iterate; at 1e-12 both lie within ~1e-12 of the curve.
    let settings = HbmSettings {
        tol: 1e-12,
        ..Default::default()
    };
    let range = OmegaRange::new(0.45, 0.65, 0.002).unwrap();
    // One metric and one step for both. The default α is max(‖Q‖, ‖a‖), and the network's Q
    // is eq. (26)'s divided by its M; the step control reads the corrector's iterations, which
    // differ by one here and there for the same reason. With α and ds fixed, each step's
    // hyperplane depends on the curve alone.
    let al = ArclengthSettings {
        amplitude_scale: Some(2.0),
        ds: 0.002,
        ds_min: 0.002,
        ds_max: 0.002,
        ..Default::default()
    };
    let reference = trace(&builtin, settings, range, Direction::Up, &al);
    let result = trace(&params, settings, range, Direction::Up, &al);
    let (r, n) = (&reference.curves[0], &result.curves[0]);
    assert_eq!(folds(r).len(), 2, "the built-in curve folds twice");
    assert_eq!(r.points.len(), n.points.len());
    let mut worst: f64 = 0.0;
    let mut compared = [0, 0];
    for (a, b) in r.points.iter().zip(&n.points) {
        let scale = a.coeffs.iter().fold(1.0f64, |m, x| m.max(x.abs()));
        worst = worst.max((a.omega - b.omega).abs());
        worst = worst.max((a.s - b.s).abs());
        for (x, y) in a.coeffs.iter().zip(&b.coeffs) {
            worst = worst.max((x - y).abs() / scale);
        }
        assert_eq!(a.refined, b.refined, "Ω = {}", a.omega);
        // Hill's (or the monodromy matrix's) multipliers of the built-in model against the
        // network's count. At the refined fold a multiplier is +1 exactly and the built-in's
        // monodromy matrix gives 1.0034 there: within 5e-3 of the unit circle the verdict is
        // the methods' accuracy, not the solution's.
        let s = a.stability.as_ref().expect("stability computed");
        if (s.max_multiplier - 1.0).abs() > 5e-3 {
            assert_eq!(
                Some(s.stable),
                b.stable(),
                "Ω = {}, max |μ| = {}",
                a.omega,
                s.max_multiplier
            );
            compared[usize::from(s.stable)] += 1;
        }
    }
    eprintln!(
        "largest difference {worst:e}; verdicts compared: {} unstable, {} stable",
        compared[0], compared[1]
    );
    // Two traces of one curve: round-off of the two residues' forms, ~1e-14 here.
    assert!(worst < 1e-8, "largest difference {worst:e}");
    // The middle branch between the folds is unstable (a saddle): the counts saw it.
    assert!(compared[0] >= 5 && compared[1] > 100, "{compared:?}");
    for (x, y) in folds(r).iter().zip(&folds(n)) {
        assert!((x - y).abs() < 1e-8, "folds at {x} and {y}");
    }
    assert_eq!(
        r.labels.iter().map(|l| l.kind).collect::<Vec<_>>(),
        n.labels.iter().map(|l| l.kind).collect::<Vec<_>>()
    );
}

/// Two clutches (one in parallel with a spring) and a vehicle on road load: every point of the
/// trace solves R = 0 (the residue evaluated afresh below ε), and at every Ω of a grid sweep
/// where the curve passes once, the grid's solution is the curve's (Newton at that Ω from the
/// curve's two bracketing points lands on the grid's point).
#[test]
fn a_two_clutch_trace_solves_the_balance_and_follows_the_grid() {
    let net = network(TWO_CLUTCHES);
    let params = driveline(net.clone());
    let mut settings = HbmSettings::new(12, 256).unwrap();
    settings.interfaces = net.n_interfaces();
    let range = OmegaRange::new(0.3, 1.2, 0.01).unwrap();
    let al = ArclengthSettings {
        stability: false,
        ..Default::default()
    };
    let result = trace(&params, settings, range, Direction::Up, &al);
    assert_eq!(result.curves.len(), 1);
    let c = &result.curves[0];
    assert_eq!(c.end, stickslip::sweep::arclength::EndReason::LeftRange);
    let (lo, hi) = c
        .points
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), p| {
            (l.min(p.omega), h.max(p.omega))
        });
    assert_eq!((lo, hi), (0.3, 1.2), "the curve spans the range");
    let mut ev = CpuEvaluator::new(settings.samples, settings.harmonics);
    for p in &c.points {
        let (r, _) = problems::evaluate_one(&mut ev, &params, p.omega, &settings, &p.coeffs);
        let rn = r.iter().map(|x| x * x).sum::<f64>().sqrt();
        assert!(
            p.converged && rn <= settings.tol,
            "Ω = {}: ‖R‖ = {rn:e}",
            p.omega
        );
        assert!(p.stable().is_none(), "no verdict with stability off");
    }
    let grid = sweep(
        &mut CpuEvaluator::new(settings.samples, settings.harmonics),
        &SweepConfig {
            params: params.clone(),
            settings,
            range,
            direction: Direction::Up,
        },
    )
    .unwrap();
    let mut newton = Newton::new(settings);
    let mut compared = 0;
    for g in grid
        .points
        .iter()
        .filter(|g| g.branch == Branch::Up && g.solution.converged())
    {
        let w = g.omega;
        let crossings: Vec<usize> = (0..c.points.len() - 1)
            .filter(|&k| {
                let (a, b) = (c.points[k].omega, c.points[k + 1].omega);
                a.min(b) <= w && w <= a.max(b)
            })
            .collect();
        // One segment of the curve at this Ω (two where Ω is a point's own: take the first).
        let k = match crossings.as_slice() {
            [k] => *k,
            [k, l] if *l == k + 1 && c.points[*l].omega == w => *k,
            _ => continue,
        };
        let (a, b) = (&c.points[k], &c.points[k + 1]);
        let t = if b.omega != a.omega {
            (w - a.omega) / (b.omega - a.omega)
        } else {
            0.0
        };
        let guess: Vec<f64> = a
            .coeffs
            .iter()
            .zip(&b.coeffs)
            .map(|(x, y)| x + t * (y - x))
            .collect();
        let sol = newton
            .solve(
                &mut ev,
                &[stickslip::eval::Point {
                    omega: w,
                    params: params.clone(),
                }],
                &guess,
            )
            .unwrap()
            .remove(0);
        assert!(sol.converged(), "Newton from the curve at Ω = {w}");
        let scale = g.solution.coeffs.iter().fold(1.0f64, |m, x| m.max(x.abs()));
        let err = sol
            .coeffs
            .iter()
            .zip(&g.solution.coeffs)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max);
        // Two solutions of R = 0 to ‖R‖ ≤ ε = 1e-10 (eq. 30): equal to ~‖J⁻¹‖·1e-10, far
        // below 1e-6 relative; a point of another branch differs by O(1).
        assert!(err <= 1e-6 * scale, "Ω = {w}: |a_curve − a_grid| = {err:e}");
        compared += 1;
    }
    let n = grid.points.len();
    eprintln!(
        "{} curve points; {compared} of {n} grid points compared",
        c.points.len()
    );
    assert!(
        compared * 10 >= n * 9,
        "only {compared} of {n} grid points compared"
    );
}

/// `sweep --continuation arclength` on a driveline case writes the grid's driveline columns
/// with `s` last, the curve in order with its Floquet verdicts (nan with `--no-stability`), the
/// arclength block and labels in sweep.json, and the driveline maps, which `plot` redraws.
#[test]
fn the_cli_writes_a_driveline_trace_with_the_driveline_columns() {
    let dir = problems::scratch_dir("driveline-arclength", "cli");
    let run = |out: &std::path::Path, case: &std::path::Path, extra: &[&str]| {
        let o = problems::stickslip()
            .arg("sweep")
            .arg(case)
            .args(["--harmonics", "12", "--samples", "256", "--quiet", "--out"])
            .arg(out)
            .args(extra)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        stickslip::results::write::Table::read(&out.join("sweep.csv")).unwrap()
    };
    let case = std::path::Path::new("cases/driveline-two-clutch.toml");
    let omega = ["--omega", "0.3:0.9:0.05"];
    let grid = run(
        &dir.join("grid"),
        case,
        &[&omega[..], &["--no-plots"]].concat(),
    );
    let out = dir.join("arclength");
    let table = run(
        &out,
        case,
        &[&omega[..], &["--continuation", "arclength"]].concat(),
    );
    let mut want = grid.header.clone();
    want.push("s".into());
    assert_eq!(table.header, want);
    let s = table.f64_column("s").unwrap();
    assert_eq!(s[0], 0.0);
    assert!(
        s.windows(2).all(|w| w[1] > w[0]),
        "s increases along the curve"
    );
    let omega = table.f64_column("omega").unwrap();
    // One curve across the range, from one end to the other.
    let mut ends = [omega[0], *omega.last().unwrap()];
    ends.sort_by(f64::total_cmp);
    assert_eq!(ends, [0.3, 0.9]);
    let stable = table.str_column("stable").unwrap();
    assert!(stable.iter().all(|v| ["true", "false", "nan"].contains(v)));
    assert!(
        stable.iter().filter(|v| **v == "true").count() * 2 > stable.len(),
        "{stable:?}"
    );
    // max |μ| from the network's monodromy at every converged point: a number, and within the
    // unit circle where the point is stable (the verdict and the number are one computation).
    let multipliers = table.f64_column("max_multiplier").unwrap();
    for (m, st) in multipliers.iter().zip(&stable) {
        if *st == "true" {
            assert!(
                m.is_finite() && *m <= 1.0 + 1e-6,
                "|μ| {m} at a stable point"
            );
        }
    }
    assert!(table
        .str_column("road.twist_rms")
        .unwrap()
        .iter()
        .all(|c| *c == "nan"));
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("sweep.json")).unwrap()).unwrap();
    assert_eq!(json["system"], "driveline");
    assert_eq!(json["continuation"], "arclength");
    assert_eq!(json["arclength"]["curves"][0]["end"], "left-range");
    assert_eq!(json["counts"]["points"], table.rows.len());
    assert!(json["labels"].is_array());
    assert_eq!(json["columns"].as_array().unwrap().len(), want.len());
    for (name, kind) in [("slip.png", "1"), ("twist_rms.png", "3")] {
        image::open(out.join(name)).unwrap();
        let again = out.join(format!("again_{name}"));
        let o = problems::stickslip()
            .args(["plot", "--kind", kind, "--out"])
            .arg(&again)
            .arg(out.join("sweep.csv"))
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        image::open(&again).unwrap();
    }
    // In engine speed, with --no-stability: the rpm column after residual, stable nan.
    let text = std::fs::read_to_string("cases/driveline-paper.toml")
        .unwrap()
        .replace(
            "omega = \"0.12:1.0:0.002\"",
            "engine_rpm = \"600:900:100\"\ncylinders = 4",
        );
    let rpm_case = dir.join("rpm.toml");
    std::fs::write(&rpm_case, text).unwrap();
    let table = run(
        &dir.join("rpm"),
        &rpm_case,
        &[
            "--continuation",
            "arclength",
            "--no-stability",
            "--no-plots",
        ],
    );
    assert_eq!(table.header[5], "rpm");
    assert_eq!(table.header.last().unwrap(), "s");
    for (r, w) in table
        .f64_column("rpm")
        .unwrap()
        .iter()
        .zip(table.f64_column("omega").unwrap())
    {
        assert!(
            (w - r * 2.0 * std::f64::consts::TAU / 60.0).abs() < 1e-6 * w,
            "{r} rpm at Ω {w}"
        );
    }
    assert!(table
        .str_column("stable")
        .unwrap()
        .iter()
        .all(|v| *v == "nan"));
    let _ = std::fs::remove_dir_all(&dir);
}
