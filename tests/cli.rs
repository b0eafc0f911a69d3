//! The command line: the paper's case end to end, and bad input refused before any work.

use std::path::Path;

mod problems;
use problems::stickslip;

fn tmp(name: &str) -> std::path::PathBuf {
    problems::scratch_dir("cli", name)
}

#[test]
fn sweep_writes_the_contract_columns() {
    let out = tmp("sweep");
    let st = stickslip()
        .args([
            "sweep",
            "cases/table1.toml",
            "--omega",
            "0.3:0.6:0.01",
            "--continuation",
            "grid",
            "--no-plots",
            "--quiet",
            "--out",
        ])
        .arg(&out)
        .status()
        .unwrap();
    assert!(st.success());
    let csv = std::fs::read_to_string(out.join("sweep.csv")).unwrap();
    let header = csv.lines().next().unwrap();
    let mut expected = "omega,direction,converged,iterations,residual,d1p_max,d1p_min,d1p_mean,d2_max,d2_min,d2_mean,d2_rms,d2_rms_ac,tf_max,tf_min,stick_fraction".to_string();
    for n in 0..=12 {
        expected.push_str(&format!(",d2_amp_{n}"));
    }
    expected.push_str(",stable,max_multiplier");
    assert_eq!(header, expected);
    assert_eq!(csv.lines().count(), 1 + 31);
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("sweep.json")).unwrap()).unwrap();
    assert_eq!(json["counts"]["points"], 31);
    assert_eq!(json["counts"]["converged"], 31);
    assert_eq!(json["params"]["i1"], 10.0);
    assert!(json["version"].is_string() && json["timings"]["solve_s"].is_number());
    std::fs::remove_dir_all(&out).unwrap();
}

#[test]
fn boundary_json_form() {
    let o = stickslip().args(["boundary", "--json"]).output().unwrap();
    assert!(o.status.success());
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let b = v["boundaries"].as_array().unwrap();
    assert_eq!(b.len(), 1);
    let w = b[0].as_f64().unwrap();
    assert!(w > 0.5 && w < 0.55);
    assert_eq!(v["stick_intervals"][0][0].as_f64().unwrap(), w);
}

/// Every bad input exits non-zero before any work, names the field and the value and what is
/// allowed, and leaves no output folder behind.
#[test]
fn bad_input_is_refused_before_any_work() {
    let dir = tmp("bad");
    std::fs::create_dir_all(&dir).unwrap();
    let write = |name: &str, text: &str| {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p.display().to_string()
    };
    let malformed = write("malformed.toml", "i1 = = 3\n");
    let unknown = write("unknown.toml", "i1 = 10.0\ninertias = 3.0\n");
    let nan_case = write("nan.toml", "tp = nan\n");
    let cases: Vec<(Vec<String>, &str, &str)> = vec![
        (vec!["--i1".into(), "0".into()], "i1", "> 0"),
        (vec!["--i1".into(), "-2".into()], "i1", "> 0"),
        (vec!["--zeta".into(), "-0.1".into()], "zeta", ">= 0"),
        (vec!["--sigma".into(), "0".into()], "sigma", "> 0"),
        (vec!["--omega".into(), "0:1:0.1".into()], "omega", "> 0"),
        (vec!["--omega".into(), "-1:1:0.1".into()], "omega", "> 0"),
        (
            vec!["--omega".into(), "1:0.5:0.1".into()],
            "omega",
            "START < STOP",
        ),
        (
            vec!["--omega".into(), "0.5:0.5:0.1".into()],
            "omega",
            "START < STOP",
        ),
        (
            vec!["--omega".into(), "0.5:1:0".into()],
            "omega",
            "STEP > 0",
        ),
        (vec!["--harmonics".into(), "0".into()], "harmonics", ">= 1"),
        (
            vec!["--samples".into(), "100".into()],
            "samples",
            "power of two",
        ),
        (
            vec!["--samples".into(), "32".into()],
            "samples",
            "larger than 4*harmonics",
        ),
        (
            vec![
                "--friction".into(),
                "decaying".into(),
                "--mu-k".into(),
                "0".into(),
            ],
            "mu-k",
            "(0, 1]",
        ),
        (vec!["--mu-k".into(), "1.5".into()], "mu-k", "(0, 1]"),
        (vec!["--alpha".into(), "-1".into()], "alpha", ">= 0"),
        (vec!["--tm".into(), "nan".into()], "tm", "finite"),
        (vec!["--tp".into(), "inf".into()], "tp", "finite"),
        (
            vec!["--system".into(), "quarter-car".into()],
            "system",
            "torsional",
        ),
        (
            vec!["--direction".into(), "sideways".into()],
            "direction",
            "auto",
        ),
        (vec![malformed.clone()], "malformed.toml", "expected"),
        (
            vec![unknown.clone()],
            "unknown.toml",
            "unknown field `inertias`",
        ),
        (vec![nan_case.clone()], "tp", "finite"),
    ];
    for (args, field, allowed) in cases {
        let out = dir.join("out");
        let mut full: Vec<String> = vec!["sweep".into()];
        let has_omega = args.iter().any(|a| a == "--omega");
        full.extend(args.iter().cloned());
        if !has_omega {
            full.extend(["--omega".into(), "0.3:0.4:0.05".into()]);
        }
        full.push("--out".into());
        full.push(out.display().to_string());
        let o = stickslip().args(&full).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{full:?} was accepted");
        assert!(
            err.contains(field),
            "{full:?}: message does not name {field}: {err}"
        );
        assert!(
            err.contains(allowed),
            "{full:?}: message does not say {allowed}: {err}"
        );
        assert!(!Path::new(&out).exists(), "{full:?} left output behind");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `sweep --backend gpu`: the device solves in f32, the host polishes in f64, and sweep.json
/// carries both residuals and the adapter. Skips with a notice where no adapter exists, and
/// fails instead under STICKSLIP_REQUIRE_GPU=1 (as CI sets).
#[test]
fn sweep_on_the_gpu_backend_polishes_and_records_both_residuals() {
    let out = tmp("gpu");
    let o = stickslip()
        .args([
            "sweep",
            "cases/table1.toml",
            "--omega",
            "0.30:0.36:0.01",
            "--backend",
            "gpu",
            "--no-stability",
            "--no-plots",
            "--quiet",
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    if !o.status.success() {
        let err = String::from_utf8_lossy(&o.stderr);
        if std::env::var("STICKSLIP_REQUIRE_GPU").as_deref() != Ok("1") && err.contains("adapter") {
            eprintln!("NOTICE: no GPU adapter, skipping the GPU sweep test: {err}");
            return;
        }
        panic!("sweep --backend gpu failed: {err}");
    }
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("sweep.json")).unwrap()).unwrap();
    assert_eq!(json["backend"]["kind"], "gpu");
    assert_eq!(json["backend"]["precision"], "f32");
    assert_eq!(json["counts"]["converged"], 7);
    let d = json["device_residuals"].as_array().unwrap();
    assert_eq!(d.len(), 7);
    for x in d {
        // The device stops at its f32 tolerance (1e-4); the polish reaches ε = 1e-10 in f64.
        assert!(x["device_residual"].as_f64().unwrap() <= 1e-4);
        assert!(x["residual"].as_f64().unwrap() <= 1e-10);
    }
    std::fs::remove_dir_all(&out).unwrap();
}

#[test]
fn sweep_json_lists_the_classified_peaks_of_each_branch() {
    let out = tmp("peaks");
    let st = stickslip()
        .args([
            "sweep",
            "cases/table1.toml",
            "--omega",
            "0.25:0.6:0.005",
            "--continuation",
            "grid",
            "--direction",
            "up",
            "--no-plots",
            "--quiet",
            "--out",
        ])
        .arg(&out)
        .status()
        .unwrap();
    assert!(st.success());
    let table = stickslip::results::write::Table::read(&out.join("sweep.csv")).unwrap();
    let omega = table.f64_column("omega").unwrap();
    let rms = table.f64_column("d2_rms").unwrap();
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("sweep.json")).unwrap()).unwrap();
    let report = &json["peaks"];
    assert_eq!(report["quantity"], "d2_rms");
    // The boundary the peaks are classified against is eq. (37)'s, as sweep.json states it.
    let eq37 = json["stick_boundary"]["boundaries"][0].as_f64().unwrap();
    let b = report["boundaries"][0].as_f64().unwrap();
    assert!((b - eq37).abs() < 1e-6, "{b} against {eq37}");
    let branches = report["branches"].as_array().unwrap();
    assert_eq!(branches.len(), 1);
    assert_eq!(branches[0]["branch"], "up");
    let peaks = branches[0]["peaks"].as_array().unwrap();
    // Each peak is the csv row it names, and a strict local maximum of d2_rms there.
    for p in peaks {
        let i = p["index"].as_u64().unwrap() as usize;
        assert_eq!(p["omega"].as_f64().unwrap(), omega[i]);
        assert!((p["value"].as_f64().unwrap() - rms[i]).abs() <= 1e-12 * rms[i]);
        assert!(rms[i] > rms[i - 1] && rms[i] > rms[i + 1], "row {i}");
    }
    // The paper's case (section 6): the super-harmonic peak of order 3 at Ω ≈ 0.32 and the
    // transitional peak just below the stick-slip boundary (Ω ≈ 0.51).
    let kind_near = |lo: f64, hi: f64| {
        peaks
            .iter()
            .find(|p| (lo..hi).contains(&p["omega"].as_f64().unwrap()))
            .map(|p| p["kind"].clone())
            .unwrap_or_else(|| panic!("no peak in [{lo}, {hi}): {peaks:?}"))
    };
    let third = kind_near(0.29, 0.34);
    assert_eq!(third["kind"], "super-harmonic");
    assert_eq!(third["order"], 3);
    let transitional = kind_near(0.47, eq37);
    assert_eq!(transitional["kind"], "transitional");
    assert!((transitional["boundary"].as_f64().unwrap() - eq37).abs() < 1e-6);
    std::fs::remove_dir_all(&out).unwrap();
}

#[test]
fn time_writes_the_overlay_png_of_its_csv_unless_no_plots() {
    let out = tmp("time-png");
    let run = |extra: &[&str]| {
        let st = stickslip()
            .args([
                "time",
                "--omega",
                "0.3",
                "--periods",
                "2",
                "--methods",
                "mhbm,tanh",
                "--quiet",
            ])
            .args(extra)
            .arg("--out")
            .arg(&out)
            .status()
            .unwrap();
        assert!(st.success());
    };
    run(&[]);
    let png = out.join("time.png");
    let img = image::open(&png).expect("time.png decodes").to_rgb8();
    // The picture is kind 4 of time.csv: rendering the csv again with the same title gives the
    // same pixels.
    let title = format!(
        "{}, Ω = 0.3",
        stickslip::render::style::params_title(
            &stickslip::params::Params::default(),
            stickslip::params::HbmSettings::default().harmonics
        )
    );
    let again = out.join("again.png");
    let info = stickslip::render::plot_file(
        &out.join("time.csv"),
        stickslip::render::Kind::Time,
        &again,
        &stickslip::render::PlotOptions {
            log: false,
            title: Some(title),
            figure: Default::default(),
            at: Vec::new(),
        },
    )
    .unwrap();
    assert_eq!((img.width(), img.height()), (info.width, info.height));
    let ink = img.pixels().filter(|p| p.0 != [255, 255, 255]).count();
    assert!(ink as f64 > 0.02 * (img.width() * img.height()) as f64);
    let other = image::open(&again).unwrap().to_rgb8();
    let differ = img
        .pixels()
        .zip(other.pixels())
        .filter(|(a, b)| a != b)
        .count();
    assert_eq!(differ, 0, "time.png is not the plot of time.csv");
    // Both methods are in the csv, so both are drawn.
    let csv = std::fs::read_to_string(out.join("time.csv")).unwrap();
    assert!(csv.contains(",mhbm,") && csv.contains(",tanh,"));
    std::fs::remove_dir_all(&out).unwrap();
    run(&["--no-plots"]);
    assert!(out.join("time.csv").exists() && !png.exists());
    std::fs::remove_dir_all(&out).unwrap();
}

/// `bench` runs the paper sweep on one thread and on two, writes its report whole (JSON,
/// `--out`) and prints the ratio of the two timed in alternation, with the cores' own
/// ceiling beside it. No figure is asserted but that each is a finite, positive time or
/// ratio for the 441 converged points of the paper's sweep.
#[test]
fn bench_reports_both_sweeps_and_their_ratio_in_alternation() {
    let dir = tmp("bench");
    let out = dir.join("bench.json");
    let o = stickslip()
        .args([
            "bench",
            "--quick",
            "--only",
            "a,b",
            "--repeats",
            "2",
            "--threads",
            "2",
        ])
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8(o.stdout).unwrap();
    assert!(text.contains("(a) / (b) in alternation, 2 pairs"), "{text}");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    let workloads = json["workloads"].as_array().unwrap();
    let ids: Vec<&str> = workloads
        .iter()
        .map(|w| w["id"].as_str().unwrap())
        .collect();
    assert_eq!(ids, ["a", "b"]);
    let positive = |v: &serde_json::Value| v.as_f64().is_some_and(|x| x.is_finite() && x > 0.0);
    for w in workloads {
        assert_eq!(w["points"], 441);
        assert_eq!(w["converged"], 441);
        assert!(positive(&w["median_ms"]) && positive(&w["iterations_per_point"]));
    }
    let paired = &json["paired"];
    assert_eq!(paired["pairs"], 2);
    assert_eq!(paired["ceiling_threads"], 2);
    for key in [
        "a_median_ms",
        "b_median_ms",
        "median_ratio",
        "ceiling_ratio",
    ] {
        assert!(positive(&paired[key]), "{key}: {paired}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
