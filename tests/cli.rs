//! The command line: the paper's case end to end, and bad input refused before any work.

use std::path::Path;
use std::process::Command;

fn stickslip() -> Command {
    Command::new(env!("CARGO_BIN_EXE_stickslip"))
}

fn tmp(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("stickslip-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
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
    let unknown = write("unknown.toml", "i1 = 10.0\ninertia = 3.0\n");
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
            "unknown field `inertia`",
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
