//! Thousands of points at once: the atlas against 1-D sequential sweeps, coarse-fine against
//! the sequential sweep (and its multiplicities against sweeps in both directions), the NPY
//! files, `--resume`, and bad `--vary` input refused before any output.

use std::ops::ControlFlow;
use std::path::Path;
use std::process::Command;
use stickslip::eval::{Batch, Evaluation};
use stickslip::model::Operators;
use stickslip::results::atlas_files::write_atlas;
use stickslip::results::npy;
use stickslip::results::write::Table;
use stickslip::results::Summary;
use stickslip::solver::Solver;
use stickslip::sweep::atlas::{AtlasConfig, AtlasOutcome, Vary};
use stickslip::sweep::coarse_fine::{coarse_fine, CoarseFineConfig};
use stickslip::sweep::{sweep, Direction, SweepConfig, SweepResult};
use stickslip::*;

mod problems;
use problems::stickslip;

fn tmp(name: &str) -> std::path::PathBuf {
    problems::scratch_dir("atlas", name)
}

/// The paper's driveline case with a small Ω × T_m plane (41 × 5).
fn small_atlas(out: &Path, group_lanes: Option<usize>, resume: bool) -> AtlasConfig {
    let params = Params::default();
    AtlasConfig {
        params: params.clone(),
        settings: HbmSettings::default(),
        omega: OmegaRange::new(0.12, 1.0, 0.022).unwrap(),
        direction: Direction::Auto,
        vary: vec![Vary::parse("tm=0.1:0.9:0.2", &params).unwrap()],
        out_dir: out.to_path_buf(),
        resume,
        group_lanes,
        shard: None,
        stability: false,
    }
}

fn run(cfg: &AtlasConfig) -> AtlasOutcome {
    let mut ev = CpuEvaluator::new(cfg.settings.samples, cfg.settings.harmonics);
    let outcome = write_atlas(
        &mut Solver::borrowing(&mut ev, cfg.settings),
        cfg,
        &mut |_| ControlFlow::Continue(()),
    )
    .unwrap();
    outcome
}

/// The result columns of a sweep of the paper's case at each grid point (the first row where a
/// point lies on two legs, as the atlas keeps it).
fn by_grid(r: &SweepResult, grid: &[f64]) -> Vec<Summary> {
    grid.iter()
        .map(|&w| {
            let p = r
                .points
                .iter()
                .find(|p| p.omega == w)
                .expect("every Ω is swept");
            assert!(p.solution.converged(), "sequential sweep failed at {w}");
            Summary::from_coeffs(
                &Params::default(),
                w,
                &HbmSettings::default(),
                &p.solution.coeffs,
            )
        })
        .collect()
}

#[test]
fn small_atlas_matches_sequential_sweeps_cell_by_cell() {
    let out = tmp("small");
    let cfg = small_atlas(&out, None, false);
    let AtlasOutcome::Finished { counts, .. } = run(&cfg) else {
        panic!("not interrupted")
    };
    assert_eq!(counts.cells, 41 * 5);
    assert_eq!(counts.converged, 41 * 5);
    // One group of 5 lanes: one batch per Ω step (the auto start's cell is solved twice) in
    // each share; on the CPU backend the lanes are dealt to one share per thread.
    assert_eq!(counts.lane_groups, 1);
    let shares = rayon::current_num_threads().clamp(1, 5) as f64;
    assert!(counts.mean_batch * shares > 4.0, "{counts:?}");

    let table = Table::read(&out.join("atlas.csv")).unwrap();
    let mut expected_header = vec!["omega", "tm", "converged", "iterations"]
        .into_iter()
        .map(String::from)
        .collect::<Vec<_>>();
    expected_header.extend(stickslip::results::write::result_columns(12, false));
    assert_eq!(table.header, expected_header);
    assert_eq!(table.rows.len(), 41 * 5);
    let grid = cfg.omega.points();
    let tms = cfg.vary[0].values();
    assert_eq!(tms, vec![0.1, 0.3, 0.5, 0.7, 0.9]);
    let col = |name: &str| table.f64_column(name).unwrap();
    let (omega, tm, rms, d1p_max, stick, amp3) = (
        col("omega"),
        col("tm"),
        col("d2_rms"),
        col("d1p_max"),
        col("stick_fraction"),
        col("d2_amp_3"),
    );
    let rms_grid = npy::read(&out.join("d2_rms.npy")).unwrap();
    assert_eq!(rms_grid.shape, vec![5, 41]);
    for (j, &t) in tms.iter().enumerate() {
        let mut p = Params::default();
        p.set_tm(t).unwrap();
        let seq = sweep(
            &mut CpuEvaluator::new(256, 12),
            &SweepConfig {
                params: p.clone(),
                settings: HbmSettings::default(),
                range: cfg.omega,
                direction: Direction::Auto,
            },
        )
        .unwrap();
        for (i, &w) in grid.iter().enumerate() {
            let row = j * grid.len() + i;
            assert_eq!(omega[row], w);
            assert_eq!(tm[row], t);
            let s = seq.points.iter().find(|x| x.omega == w).unwrap();
            assert!(s.solution.converged());
            let e = Summary::from_coeffs(&p, w, &HbmSettings::default(), &s.solution.coeffs);
            // Each lane runs the sequential sweep's own steps (same legs, predictor, retries),
            // and a point's Newton iterates do not depend on the rest of its batch, so the two
            // agree to round-off; the CSV prints shortest round-trip decimals. 1e-12 leaves
            // room for nothing but round-off.
            for (got, want, what) in [
                (rms[row], e.d2_rms, "d2_rms"),
                (d1p_max[row], e.d1p_max, "d1p_max"),
                (stick[row], e.stick_fraction, "stick_fraction"),
                (amp3[row], e.d2_amp[3], "d2_amp_3"),
                (rms_grid.data[row], e.d2_rms, "d2_rms.npy"),
            ] {
                assert!(
                    (got - want).abs() <= 1e-12 * (1.0 + want.abs()),
                    "{what} at Ω = {w}, T_m = {t}: atlas {got}, sweep {want}"
                );
            }
        }
    }
    // The sidecar holds the axes, the parameters and the adapter.
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("atlas.json")).unwrap()).unwrap();
    assert_eq!(json["axes"]["vary"][0]["name"], "tm");
    assert_eq!(json["axes"]["dims"], serde_json::json!(["tm", "omega"]));
    assert_eq!(json["axes"]["omega"]["points"], 41);
    assert_eq!(json["timings"]["backend"]["kind"], "cpu");
    assert_eq!(json["params"]["i1"], 10.0);
    assert_eq!(json["counts"]["converged"], 205);
    // No partial, progress or staging file is left behind: only the folder's lock and the
    // list of its committed set.
    for e in std::fs::read_dir(&out).unwrap() {
        let name = e.unwrap().file_name().to_string_lossy().into_owned();
        let bookkeeping = name == ".stickslip.lock" || name == ".stickslip-set";
        assert!(!name.starts_with('.') || bookkeeping, "left behind: {name}");
    }
    std::fs::remove_dir_all(&out).unwrap();
}

#[test]
fn npy_grids_parse_and_round_trip() {
    let out = tmp("npy");
    let cfg = small_atlas(&out, Some(2), false);
    run(&cfg);
    let table = Table::read(&out.join("atlas.csv")).unwrap();
    for name in ["d2_rms", "tf_max", "d2_amp_0", "converged", "iterations"] {
        let bytes = std::fs::read(out.join(format!("{name}.npy"))).unwrap();
        // The header, byte by byte: magic, version 1.0, 64-byte alignment, the shape.
        assert_eq!(&bytes[..8], b"\x93NUMPY\x01\x00");
        let hlen = u16::from_le_bytes([bytes[8], bytes[9]]) as usize;
        assert_eq!((10 + hlen) % 64, 0);
        let header = std::str::from_utf8(&bytes[10..10 + hlen]).unwrap();
        assert!(header.contains("'fortran_order': False"), "{header}");
        assert!(header.contains("'shape': (5, 41)"), "{header}");
        let a = npy::read(&out.join(format!("{name}.npy"))).unwrap();
        assert_eq!(a.shape, vec![5, 41]);
        let expected: Vec<f64> = match name {
            "converged" => table
                .str_column("converged")
                .unwrap()
                .iter()
                .map(|s| (*s == "true") as u8 as f64)
                .collect(),
            _ => table.f64_column(name).unwrap(),
        };
        // The CSV holds shortest round-trip decimals: the values parse back exactly.
        assert_eq!(a.data, expected, "{name}");
    }
    let axis = npy::read(&out.join("axis_tm.npy")).unwrap();
    assert_eq!(axis.shape, vec![5]);
    assert_eq!(axis.data, cfg.vary[0].values());
    // numpy itself, where it is installed (not required).
    let script = format!(
        "import numpy as np, sys\n\
         a = np.load(r'{}')\n\
         assert a.shape == (5, 41) and a.dtype == np.float64, (a.shape, a.dtype)\n\
         c = np.load(r'{}')\n\
         assert c.dtype == np.bool_ and c.all()\n\
         print(repr(float(a[2, 7])))",
        out.join("d2_rms.npy").display(),
        out.join("converged.npy").display()
    );
    match Command::new("python3")
        .args(["-c", "import numpy"])
        .output()
    {
        Ok(o) if o.status.success() => {
            let o = Command::new("python3")
                .args(["-c", &script])
                .output()
                .unwrap();
            assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
            let v: f64 = String::from_utf8_lossy(&o.stdout).trim().parse().unwrap();
            assert_eq!(v, table.f64_column("d2_rms").unwrap()[2 * 41 + 7]);
        }
        _ => eprintln!("note: numpy not available, numpy.load check skipped"),
    }
    std::fs::remove_dir_all(&out).unwrap();
}

#[test]
fn resume_after_an_interruption_gives_the_same_files() {
    let whole = tmp("whole");
    run(&small_atlas(&whole, Some(2), false));

    // Interrupted after the first group (2 of 5 lanes) is written.
    let part = tmp("part");
    let cfg = small_atlas(&part, Some(2), false);
    let mut ev = CpuEvaluator::new(256, 12);
    let outcome = write_atlas(
        &mut Solver::borrowing(&mut ev, cfg.settings),
        &cfg,
        &mut |p| {
            if p.group_written {
                ControlFlow::Break(())
            } else {
                ControlFlow::Continue(())
            }
        },
    )
    .unwrap();
    assert_eq!(outcome, AtlasOutcome::Interrupted { lanes_written: 2 });
    // Nothing is complete yet: no target file exists, only partial ones.
    assert!(!part.join("atlas.csv").exists());
    assert!(!part.join("d2_rms.npy").exists());
    assert!(part.join(".atlas.csv.partial").exists());
    // A torn write after the last durable group: garbage past the recorded lengths.
    for name in [".atlas.csv.partial", ".d2_rms.npy.partial"] {
        let mut f = std::fs::OpenOptions::new()
            .append(true)
            .open(part.join(name))
            .unwrap();
        std::io::Write::write_all(&mut f, b"0.5,garbage,").unwrap();
    }
    let resumed = run(&small_atlas(&part, Some(2), true));
    let AtlasOutcome::Finished { counts, .. } = resumed else {
        panic!("resume must finish")
    };
    assert_eq!(counts.lanes_resumed, 2);
    assert_eq!(counts.converged, 205);
    let mut names: Vec<String> = std::fs::read_dir(&whole)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".csv") || n.ends_with(".npy"))
        .collect();
    names.sort();
    // atlas.csv, converged, iterations, 11 result columns, 13 harmonics, 2 axes.
    assert_eq!(names.len(), 1 + 2 + 11 + 13 + 2, "{names:?}");
    for n in &names {
        let a = std::fs::read(whole.join(n)).unwrap();
        let b = std::fs::read(part.join(n)).unwrap();
        assert!(a == b, "{n} differs after resume");
    }
    // A resume with other settings does not mix two atlases: it starts afresh.
    let other_dir = tmp("other");
    let first = small_atlas(&other_dir, Some(2), false);
    let outcome = write_atlas(
        &mut Solver::borrowing(&mut ev, first.settings),
        &first,
        &mut |p| {
            if p.group_written {
                ControlFlow::Break(())
            } else {
                ControlFlow::Continue(())
            }
        },
    )
    .unwrap();
    assert_eq!(outcome, AtlasOutcome::Interrupted { lanes_written: 2 });
    let mut other = small_atlas(&other_dir, Some(2), true);
    other.params.tp = 1.4;
    let AtlasOutcome::Finished { counts, .. } = run(&other) else {
        panic!("must finish")
    };
    assert_eq!(counts.lanes_resumed, 0);
    for d in [whole, part, other_dir] {
        std::fs::remove_dir_all(&d).unwrap();
    }
}

#[test]
fn coarse_fine_agrees_with_the_sequential_sweep_where_unique() {
    // The paper's case on a reduced grid: 881 points, coarse every 10th.
    let cfg = SweepConfig {
        params: Params::default(),
        settings: HbmSettings::default(),
        range: OmegaRange::new(0.12, 1.0, 0.001).unwrap(),
        direction: Direction::Auto,
    };
    let mut ev = CpuEvaluator::new(256, 12);
    let seq = sweep(&mut ev, &cfg).unwrap();
    let cf = coarse_fine(
        &mut Solver::borrowing(&mut ev, cfg.settings),
        &CoarseFineConfig::new(cfg.clone()),
    )
    .unwrap();
    assert_eq!(cf.sweep.points.len(), seq.points.len());
    // Most of the work went through the two batches.
    assert!(
        cf.counts.replay_batched * 10 > cf.counts.fine_points * 9,
        "{:?}",
        cf.counts
    );
    let grid = cfg.range.points();
    let seq_s = by_grid(&seq, &grid);
    let cf_s = by_grid(&cf.sweep, &grid);
    for ((w, a), b) in grid.iter().zip(&seq_s).zip(&cf_s) {
        // The contract, d2_rms to 1e-6. The replay is the sequential algorithm, so the
        // two differ only by Newton's tolerance (1e-10) where the solution is unique.
        assert!(
            (a.d2_rms - b.d2_rms).abs() <= 1e-6,
            "Ω = {w}: sequential {}, coarse-fine {}",
            a.d2_rms,
            b.d2_rms
        );
    }
    check_alternates(&cfg, &cf);
}

/// Every alternate is a converged solution of the harmonic balance at its Ω (its residue,
/// evaluated afresh, vanishes) that differs from the primary one there.
fn check_alternates(cfg: &SweepConfig, cf: &stickslip::sweep::coarse_fine::CoarseFineResult) {
    let settings = cfg.settings;
    let mut ev = CpuEvaluator::new(settings.samples, settings.harmonics);
    for alt in &cf.alternates {
        let pt = [Point {
            omega: alt.omega,
            params: cfg.params.clone(),
        }];
        let ops = [Operators::new(&cfg.params, alt.omega, &settings)];
        let mut out = Evaluation::default();
        ev.evaluate(
            &Batch {
                settings: &settings,
                points: &pt,
                ops: &ops,
                coeffs: &alt.solution.coeffs,
            },
            &mut out,
        )
        .unwrap();
        let r: f64 = out.residues.iter().map(|x| x * x).sum::<f64>().sqrt();
        // Newton stops at ‖R‖ ≤ tol = 1e-10; a fresh evaluation reproduces it to round-off.
        assert!(r <= 1e-9, "alternate at Ω = {} has ‖R‖ = {r}", alt.omega);
        let primary = cf
            .sweep
            .points
            .iter()
            .find(|p| p.omega == alt.omega && p.solution.converged())
            .expect("an alternate has a primary");
        assert!(!stickslip::sweep::coarse_fine::same_solution(
            &primary.solution.coeffs,
            &alt.solution.coeffs
        ));
        assert!(cf
            .multiplicities
            .iter()
            .any(|m| m.omega_start <= alt.omega && alt.omega <= m.omega_stop));
    }
}

#[test]
fn coarse_fine_reports_the_duffing_hysteresis_as_two_branches() {
    // The textbook jump: the up sweep rides the resonant branch to its fold near Ω = 1.16,
    // the down sweep the other one.
    let (params, range) = problems::duffing_jump_case();
    let cfg = SweepConfig {
        params: params.clone(),
        settings: HbmSettings::default(),
        range,
        direction: Direction::Up,
    };
    let mut ev = CpuEvaluator::new(256, 12);
    let up = sweep(&mut ev, &cfg).unwrap();
    let down = sweep(
        &mut ev,
        &SweepConfig {
            direction: Direction::Down,
            ..cfg.clone()
        },
    )
    .unwrap();
    let cf = coarse_fine(
        &mut Solver::borrowing(&mut ev, cfg.settings),
        &CoarseFineConfig::new(cfg.clone()),
    )
    .unwrap();
    let rms = |c: &[f64], w: f64| Summary::from_coeffs(&params, w, &cfg.settings, c).d2_rms;
    // The primary rows are the up sweep's, point by point (converged or not).
    for (a, b) in up.points.iter().zip(&cf.sweep.points) {
        assert_eq!(a.omega, b.omega);
        assert_eq!(
            a.solution.converged(),
            b.solution.converged(),
            "Ω = {}",
            a.omega
        );
        if a.solution.converged() {
            let (x, y) = (
                rms(&a.solution.coeffs, a.omega),
                rms(&b.solution.coeffs, b.omega),
            );
            assert!((x - y).abs() <= 1e-6, "Ω = {}: {x} vs {y}", a.omega);
        }
    }
    // Wherever the two sequential sweeps disagree, coarse-fine has the down sweep's solution as
    // an alternate: the multiplicity is reported, not dropped.
    let mut two_branches = 0;
    for d in &down.points {
        let u = up.points.iter().find(|p| p.omega == d.omega).unwrap();
        if !(u.solution.converged() && d.solution.converged()) {
            continue;
        }
        let (ru, rd) = (
            rms(&u.solution.coeffs, u.omega),
            rms(&d.solution.coeffs, d.omega),
        );
        if (ru - rd).abs() > 1e-3 {
            two_branches += 1;
            let found = cf.alternates.iter().any(|a| {
                a.omega == d.omega && (rms(&a.solution.coeffs, a.omega) - rd).abs() <= 1e-6
            });
            assert!(
                found,
                "Ω = {}: the down branch ({rd}) is not reported",
                d.omega
            );
        }
    }
    assert!(
        two_branches >= 5,
        "the case must have a hysteresis: {two_branches}"
    );
    assert!(!cf.multiplicities.is_empty());
    check_alternates(&cfg, &cf);
}

#[test]
fn bad_vary_is_refused_before_any_output() {
    let cases: [(&[&str], &str); 8] = [
        (&["--vary", "xx=0:1:0.1"], "vary"),
        (&["--vary", "tm=1:0:0.1"], "vary"),
        (&["--vary", "tm=0:1:0"], "vary"),
        (&["--vary", "tm=0:1"], "vary"),
        (&["--vary", "i1=-1:1:0.5"], "vary"),
        (&["--vary", "mu-k=0.5:1:0.1"], "vary"),
        (&[], "vary"),
        (
            &["--vary", "tm=0:1:0.5", "--direction", "both"],
            "direction",
        ),
    ];
    for (i, (flags, field)) in cases.iter().enumerate() {
        let out = tmp(&format!("bad{i}"));
        let o = stickslip()
            .args(["atlas", "--omega", "0.12:1:0.1", "--quiet"])
            .args(*flags)
            .arg("--out")
            .arg(&out)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{flags:?}: {err}");
        assert!(
            err.contains(&format!("invalid {field}")),
            "{flags:?}: {err}"
        );
        assert!(!out.exists(), "{flags:?}: output created");
    }
    // The library refuses it too, before creating the folder.
    let out = tmp("bad-lib");
    let mut cfg = small_atlas(&out, None, false);
    cfg.vary[0].step = -0.1;
    let mut ev = CpuEvaluator::new(256, 12);
    let e = write_atlas(
        &mut Solver::borrowing(&mut ev, cfg.settings),
        &cfg,
        &mut |_| ControlFlow::Continue(()),
    )
    .unwrap_err();
    assert!(
        matches!(e, Error::Invalid(ref x) if x.field == "vary"),
        "{e}"
    );
    assert!(!out.exists());
}

#[test]
fn the_commands_end_to_end() {
    // atlas from the shipped case, on a reduced plane.
    let out = tmp("cli-atlas");
    let o = stickslip()
        .args([
            "atlas",
            "cases/atlas-tm.toml",
            "--omega",
            "0.3:0.7:0.02",
            "--vary",
            "tm=0:0.8:0.4",
            "--quiet",
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let t = Table::read(&out.join("atlas.csv")).unwrap();
    assert_eq!(t.rows.len(), 21 * 3);
    assert_eq!(&t.header[..4], ["omega", "tm", "converged", "iterations"]);
    // The command's own figure is the one `plot` draws of its atlas.csv.
    let replot = |csv: &Path, kind: &str, png: &Path| {
        let o = stickslip()
            .arg("plot")
            .arg(csv)
            .args(["--kind", kind, "--out"])
            .arg(png)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    };
    let again = tmp("cli-atlas-replot.png");
    replot(&out.join("atlas.csv"), "atlas", &again);
    assert!(std::fs::read(out.join("atlas.png")).unwrap() == std::fs::read(&again).unwrap());

    // harmonics: the rows are the sequential sweep's d2 amplitudes.
    let hout = tmp("cli-harmonics");
    let o = stickslip()
        .args(["harmonics", "--omega", "0.4:0.6:0.002", "--quiet", "--out"])
        .arg(&hout)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let h = Table::read(&hout.join("harmonics.csv")).unwrap();
    assert_eq!(h.rows.len(), 101);
    assert_eq!(h.header.len(), 2 + 13);
    let grid = npy::read(&hout.join("harmonics.npy")).unwrap();
    assert_eq!(grid.shape, vec![101, 13]);
    let again = tmp("cli-harmonics-replot.png");
    replot(&hout.join("harmonics.csv"), "harmonic-map", &again);
    assert!(
        std::fs::read(hout.join("harmonic_map.png")).unwrap() == std::fs::read(&again).unwrap()
    );
    let cfg = SweepConfig {
        params: Params::default(),
        settings: HbmSettings::default(),
        range: OmegaRange::new(0.4, 0.6, 0.002).unwrap(),
        direction: Direction::Auto,
    };
    let seq = sweep(&mut CpuEvaluator::new(256, 12), &cfg).unwrap();
    let expected = by_grid(&seq, &cfg.range.points());
    let amp2 = h.f64_column("d2_amp_2").unwrap();
    for (i, e) in expected.iter().enumerate() {
        assert!((amp2[i] - e.d2_amp[2]).abs() <= 1e-6, "row {i}");
        assert_eq!(grid.data[i * 13 + 2], amp2[i]);
    }
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(hout.join("harmonics.json")).unwrap())
            .unwrap();
    assert_eq!(json["points"], 101);
    assert!(json["multiplicities"].is_array());

    // sweep --strategy coarse-fine writes the same sweep.csv rows as the sequential sweep here.
    let s1 = tmp("cli-seq");
    let s2 = tmp("cli-cf");
    for (dir, strategy) in [(&s1, "sequential"), (&s2, "coarse-fine")] {
        let o = stickslip()
            .args([
                "sweep",
                "--omega",
                "0.4:0.6:0.002",
                "--no-plots",
                "--quiet",
                "--strategy",
                strategy,
                "--out",
            ])
            .arg(dir)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    let a = Table::read(&s1.join("sweep.csv")).unwrap();
    let b = Table::read(&s2.join("sweep.csv")).unwrap();
    assert_eq!(a.header, b.header);
    assert_eq!(a.rows.len(), b.rows.len());
    let (ra, rb) = (
        a.f64_column("d2_rms").unwrap(),
        b.f64_column("d2_rms").unwrap(),
    );
    for (x, y) in ra.iter().zip(&rb) {
        assert!((x - y).abs() <= 1e-6);
    }
    assert!(s2.join("coarse_fine.json").exists());
    for d in [out, hout, s1, s2] {
        std::fs::remove_dir_all(&d).unwrap();
    }
}

/// The same atlas and coarse-fine sweep through the WGSL evaluator (f32, polished in f64 on
/// the host): where no adapter exists this prints a notice and passes, unless
/// STICKSLIP_REQUIRE_GPU=1 (CI, with Mesa's lavapipe).
#[cfg(feature = "gpu")]
#[test]
fn atlas_and_coarse_fine_through_the_gpu_evaluator() {
    use std::io::Write;
    let required = std::env::var("STICKSLIP_REQUIRE_GPU").is_ok_and(|v| v == "1");
    let mut gpu = match stickslip::eval::gpu::GpuEvaluator::best(true) {
        Ok(Some(g)) => g,
        Ok(None) => {
            assert!(
                !required,
                "STICKSLIP_REQUIRE_GPU=1 but no wgpu adapter was found"
            );
            let _ = writeln!(
                std::io::stderr(),
                "notice: no wgpu adapter, GPU atlas test skipped"
            );
            return;
        }
        Err(e) => {
            assert!(
                !required,
                "STICKSLIP_REQUIRE_GPU=1 but the GPU is unusable: {e}"
            );
            let _ = writeln!(
                std::io::stderr(),
                "notice: GPU unusable ({e}), test skipped"
            );
            return;
        }
    };
    assert!(gpu.needs_polish());
    let dir_cpu = tmp("gpu-ref");
    let dir_gpu = tmp("gpu");
    run(&small_atlas(&dir_cpu, None, false));
    let AtlasOutcome::Finished { counts, .. } = write_atlas(
        &mut Solver::borrowing(&mut gpu, small_atlas(&dir_gpu, None, false).settings),
        &small_atlas(&dir_gpu, None, false),
        &mut |_| ControlFlow::Continue(()),
    )
    .unwrap() else {
        panic!("not interrupted")
    };
    assert_eq!(counts.converged, 205);
    let a = Table::read(&dir_cpu.join("atlas.csv")).unwrap();
    let b = Table::read(&dir_gpu.join("atlas.csv")).unwrap();
    for name in ["d2_rms", "d1p_max", "d2_amp_1", "tf_min"] {
        let (x, y) = (a.f64_column(name).unwrap(), b.f64_column(name).unwrap());
        for (i, (p, q)) in x.iter().zip(&y).enumerate() {
            // Both are f64 Newton solutions to ε = 1e-10 (the device's polished in f64 on the
            // host) of the same branch: the 1e-8 for polished solutions.
            assert!(
                (p - q).abs() <= 1e-8 * (1.0 + p.abs()),
                "{name} row {i}: cpu {p}, gpu {q}"
            );
        }
    }
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir_gpu.join("atlas.json")).unwrap())
            .unwrap();
    assert_eq!(json["timings"]["backend"]["kind"], "gpu");

    let cfg = SweepConfig {
        params: Params::default(),
        settings: HbmSettings::default(),
        range: OmegaRange::new(0.12, 1.0, 0.002).unwrap(),
        direction: Direction::Auto,
    };
    let seq = sweep(&mut CpuEvaluator::new(256, 12), &cfg).unwrap();
    let cf = coarse_fine(
        &mut Solver::borrowing(&mut gpu, cfg.settings),
        &CoarseFineConfig::new(cfg.clone()),
    )
    .unwrap();
    let grid = cfg.range.points();
    for ((w, x), y) in grid
        .iter()
        .zip(by_grid(&seq, &grid))
        .zip(by_grid(&cf.sweep, &grid))
    {
        assert!(
            (x.d2_rms - y.d2_rms).abs() <= 1e-6,
            "Ω = {w}: {} vs {}",
            x.d2_rms,
            y.d2_rms
        );
    }
    for d in [dir_cpu, dir_gpu] {
        std::fs::remove_dir_all(&d).unwrap();
    }
}
