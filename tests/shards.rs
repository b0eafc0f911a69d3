//! N-parameter atlases, `atlas --shard K/N` and `atlas merge`: merged shards are the unsharded
//! atlas byte for byte (atlas.json apart from its timings), for a 2-parameter atlas of the
//! paper's system and for a driveline; a killed shard resumes; every bad input is refused with
//! exit code 2 and nothing written; `--dry-run` writes nothing; `--stability` per cell equals
//! the sweep's.

use std::path::{Path, PathBuf};
use std::process::Output;

mod problems;
use problems::stickslip;
use stickslip::results::npy;
use stickslip::results::write::Table;

fn tmp(name: &str) -> PathBuf {
    problems::scratch_dir("shards", name)
}

/// The 2-parameter atlas of these tests: T_m × T_p (4 × 3 = 12 lanes, enough for 7 shards)
/// over 36 Ω points of the paper's system, at nh = 6 to keep it quick.
const PAPER: &[&str] = &[
    "atlas",
    "cases/table1.toml",
    "--omega",
    "0.3:1.0:0.02",
    "--harmonics",
    "6",
    "--samples",
    "64",
    "--vary",
    "tm=0:0.6:0.2",
    "--vary",
    "tp=1.2:1.6:0.2",
    "--backend",
    "cpu",
    "--quiet",
];

/// A driveline atlas: the two-clutch case with its second engine order's amplitude × the
/// damper's stiffness (3 × 3 = 9 lanes).
const DRIVELINE: &[&str] = &[
    "atlas",
    "cases/driveline-two-clutch.toml",
    "--omega",
    "0.3:0.9:0.1",
    "--harmonics",
    "8",
    "--samples",
    "64",
    "--vary",
    "engine_torque.amplitude.2=0:0.4:0.2",
    "--vary",
    "damper.stiffness=0.8:1.2:0.2",
    "--backend",
    "cpu",
    "--quiet",
];

fn run(args: &[&str], extra: &[&str], out: Option<&Path>) -> Output {
    let mut c = stickslip();
    c.args(args).args(extra);
    if let Some(o) = out {
        c.arg("--out").arg(o);
    }
    c.output().unwrap()
}

fn ok(o: &Output) {
    assert!(
        o.status.success(),
        "exit {:?}: {}",
        o.status.code(),
        String::from_utf8_lossy(&o.stderr)
    );
}

/// Exit code 2 with `needle` in the message, and `out` not created.
fn refused(o: &Output, needle: &str, out: &Path) {
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains(needle), "`{needle}` not in: {err}");
    assert!(!out.exists(), "{} was written: {err}", out.display());
}

fn merge(out: &Path, shards: &[PathBuf]) -> Output {
    stickslip()
        .args(["atlas", "merge"])
        .arg(out)
        .args(shards)
        .output()
        .unwrap()
}

/// atlas.json without its `timings` (seconds, batches and groups: how the run went).
fn json_without_timings(dir: &Path) -> serde_json::Value {
    let mut j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("atlas.json")).unwrap()).unwrap();
    j.as_object_mut().unwrap().remove("timings");
    j
}

/// Every file of `want`'s set is in `got` with the same bytes (atlas.json: apart from
/// timings), and `got` has no other.
fn same_atlas(want: &Path, got: &Path) {
    let set = |d: &Path| {
        let mut v = stickslip::results::outdir::read_set(d);
        v.sort();
        v
    };
    assert_eq!(set(want), set(got));
    for f in set(want) {
        if f == "atlas.json" {
            assert_eq!(json_without_timings(want), json_without_timings(got));
        } else {
            let (a, b) = (
                std::fs::read(want.join(&f)).unwrap(),
                std::fs::read(got.join(&f)).unwrap(),
            );
            assert!(a == b, "{f} differs ({} vs {} bytes)", a.len(), b.len());
        }
    }
}

/// Runs `args` whole and in 1, 2, 3 and 7 shards (given to the merge in reverse order), and
/// checks each merge against the whole.
fn shards_merge_to_the_whole(name: &str, args: &[&str]) -> PathBuf {
    let base = tmp(name);
    let whole = base.join("whole");
    ok(&run(args, &[], Some(&whole)));
    for n in [1usize, 2, 3, 7] {
        let dirs: Vec<PathBuf> = (1..=n)
            .map(|k| {
                let d = base.join(format!("n{n}-k{k}"));
                ok(&run(args, &["--shard", &format!("{k}/{n}")], Some(&d)));
                d
            })
            .rev()
            .collect();
        let merged = base.join(format!("merged{n}"));
        ok(&merge(&merged, &dirs));
        same_atlas(&whole, &merged);
    }
    whole
}

#[test]
fn merged_shards_equal_the_unsharded_atlas_byte_for_byte() {
    let whole = shards_merge_to_the_whole("paper", PAPER);
    // The grid's layout: [tm, tp, omega], C order, as atlas.json names it.
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(whole.join("atlas.json")).unwrap()).unwrap();
    assert_eq!(
        json["axes"]["dims"],
        serde_json::json!(["tm", "tp", "omega"])
    );
    assert_eq!(json["axes"]["shape"], serde_json::json!([4, 3, 36]));
    assert_eq!(json["counts"]["lanes"], 12);
    assert_eq!(json["counts"]["cells"], 12 * 36);
    let rms = npy::read(&whole.join("d2_rms.npy")).unwrap();
    assert_eq!(rms.shape, vec![4, 3, 36]);
    let tm = npy::read(&whole.join("axis_tm.npy")).unwrap().data;
    let tp = npy::read(&whole.join("axis_tp.npy")).unwrap().data;
    assert_eq!(tm, vec![0.0, 0.2, 0.4, 0.6]);
    assert_eq!(tp, vec![1.2, 1.4, 1.6]);
    // atlas.csv rows in the same order: cell (i, j, k) is row (i·3 + j)·36 + k.
    let t = Table::read(&whole.join("atlas.csv")).unwrap();
    assert_eq!(
        &t.header[..5],
        ["omega", "tm", "tp", "converged", "iterations"]
    );
    let (ctm, ctp, crms) = (
        t.f64_column("tm").unwrap(),
        t.f64_column("tp").unwrap(),
        t.f64_column("d2_rms").unwrap(),
    );
    for i in 0..4 {
        for j in 0..3 {
            for k in 0..36 {
                let row = (i * 3 + j) * 36 + k;
                assert_eq!((ctm[row], ctp[row]), (tm[i], tp[j]));
                let (a, b) = (crms[row], rms.data[row]);
                assert!(
                    a == b || (a.is_nan() && b.is_nan()),
                    "row {row}: {a} vs {b}"
                );
            }
        }
    }
    // Each T_p plane is the 1-parameter atlas at that T_p, number for number: the lanes are
    // independent continuations, whatever else is in the grid.
    let one = tmp("paper-one");
    let mut args: Vec<&str> = PAPER.to_vec();
    let at = args.iter().position(|a| *a == "tp=1.2:1.6:0.2").unwrap();
    args.drain(at - 1..=at);
    ok(&run(&args, &["--tp", "1.4"], Some(&one)));
    let t1 = Table::read(&one.join("atlas.csv")).unwrap();
    let mut expected = 0;
    for (row, r) in t.rows.iter().enumerate() {
        if ctp[row] != 1.4 {
            continue;
        }
        let r1 = &t1.rows[expected];
        // The 1-axis row lacks the tp column (index 2).
        let mut two = r.clone();
        two.remove(2);
        assert_eq!(&two, r1, "row {row}");
        expected += 1;
    }
    assert_eq!(expected, t1.rows.len());
    // A 1-parameter atlas draws its figure; its shards merge to the same set, figure included.
    assert!(one.join("atlas.png").is_file());
    let halves: Vec<PathBuf> = (1..=2)
        .map(|k| {
            let d = tmp(&format!("paper-one-k{k}"));
            ok(&run(
                &args,
                &["--tp", "1.4", "--shard", &format!("{k}/2")],
                Some(&d),
            ));
            d
        })
        .collect();
    let one_merged = tmp("paper-one-merged");
    ok(&merge(&one_merged, &halves));
    same_atlas(&one, &one_merged);

    // `plot --at tp=1.4` draws that plane: the very figure of the 1-parameter atlas (same
    // title given, same cells, the same stick-slip boundary from the parameters at the slice).
    let plot = |csv: PathBuf, out: PathBuf, at: &[&str]| {
        stickslip()
            .args(["plot", "--kind", "atlas", "--title", "plane"])
            .arg(csv)
            .arg("--out")
            .arg(out)
            .args(at)
            .output()
            .unwrap()
    };
    let (a, b) = (whole.join("plane.png"), one.join("plane.png"));
    ok(&plot(
        whole.join("atlas.csv"),
        a.clone(),
        &["--at", "tp=1.4"],
    ));
    ok(&plot(one.join("atlas.csv"), b.clone(), &[]));
    assert!(std::fs::read(&a).unwrap() == std::fs::read(&b).unwrap());
    let c = whole.join("bad.png");
    refused(
        &plot(whole.join("atlas.csv"), c.clone(), &[]),
        "--at NAME=VALUE for all but one",
        &c,
    );
    refused(
        &plot(whole.join("atlas.csv"), c.clone(), &["--at", "tp=1.45"]),
        "a value on the atlas's grid: 1.2, 1.4, 1.6",
        &c,
    );
    refused(
        &plot(whole.join("atlas.csv"), c.clone(), &["--at", "zeta=0.02"]),
        "one of this atlas's parameters: tm, tp",
        &c,
    );
}

#[test]
fn merged_driveline_shards_equal_the_unsharded_atlas() {
    let whole = shards_merge_to_the_whole("driveline", DRIVELINE);
    let t = Table::read(&whole.join("atlas.csv")).unwrap();
    assert_eq!(
        &t.header[..3],
        ["omega", "engine_torque.amplitude.2", "damper.stiffness"]
    );
    assert_eq!(t.rows.len(), 9 * 7);
    let shape = npy::read(&whole.join("shaft.twist_rms.npy")).unwrap().shape;
    assert_eq!(shape, vec![3, 3, 7]);
}

/// The `lanes_written` of a partial atlas's progress file (0 where there is none yet).
fn lanes_written(dir: &Path) -> usize {
    std::fs::read_to_string(dir.join(".atlas.progress.json"))
        .ok()
        .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
        .and_then(|j| j["lanes_written"].as_u64())
        .unwrap_or(0) as usize
}

/// A shard killed after its first lane group is refused by the merge as incomplete, resumes
/// with `--resume`, and then merges into the unsharded atlas. Also the merge's refusals:
/// shards of another atlas, a shard missing, given twice, a folder that is not there, a
/// shard that lacks a file, an unsharded folder; and the flags' refusals.
#[test]
fn a_killed_shard_resumes_and_bad_input_is_refused() {
    let base = tmp("kill");
    // Long lanes (nh = 16 over 176 Ω points) in groups of one, so that the kill lands
    // between the first lane and the last.
    let args: Vec<&str> = vec![
        "atlas",
        "cases/table1.toml",
        "--omega",
        "0.12:1.0:0.005",
        "--harmonics",
        "16",
        "--vary",
        "tm=0:0.6:0.2",
        "--vary",
        "tp=1.2:1.6:0.2",
        "--backend",
        "cpu",
        "--quiet",
        "--group-lanes",
        "1",
    ];
    let whole = base.join("whole");
    ok(&run(&args, &[], Some(&whole)));
    let dirs: Vec<PathBuf> = (1..=3).map(|k| base.join(format!("k{k}"))).collect();
    for k in [1, 3] {
        ok(&run(
            &args,
            &["--shard", &format!("{k}/3")],
            Some(&dirs[k - 1]),
        ));
    }
    // Shard 2/3 (4 lanes) killed once a lane is durable and before all are.
    let mut child = stickslip()
        .args(&args)
        .args(["--shard", "2/3", "--out"])
        .arg(&dirs[1])
        .spawn()
        .unwrap();
    let t0 = std::time::Instant::now();
    while lanes_written(&dirs[1]) < 1 {
        assert!(t0.elapsed().as_secs() < 120, "shard 2/3 wrote no lane");
        assert!(
            child.try_wait().unwrap().is_none(),
            "shard 2/3 finished before a lane was seen"
        );
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let written = lanes_written(&dirs[1]);
    assert!(
        (1..4).contains(&written),
        "killed with {written} of 4 lanes written"
    );
    let merged = base.join("merged");
    refused(&merge(&merged, &dirs), "shard 2/3 is incomplete", &merged);
    ok(&run(&args, &["--shard", "2/3", "--resume"], Some(&dirs[1])));
    let resumed: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dirs[1].join("atlas.json")).unwrap())
            .unwrap();
    assert_eq!(resumed["timings"]["work"]["lanes_resumed"], written);

    // The merge's refusals, before any of them writes.
    refused(
        &merge(&merged, &dirs[..2]),
        "missing: shard 3/3 (lanes 2, 5, 8, 11 (4 lanes))",
        &merged,
    );
    refused(
        &merge(
            &merged,
            &[dirs[0].clone(), dirs[1].clone(), dirs[1].clone()],
        ),
        "shard 2/3 is in both",
        &merged,
    );
    refused(
        &merge(
            &merged,
            &[dirs[0].clone(), base.join("nowhere"), dirs[2].clone()],
        ),
        "does not exist",
        &merged,
    );
    refused(
        &merge(&merged, &[dirs[0].clone(), whole.clone()]),
        "holds a whole atlas",
        &merged,
    );
    // Shard 2/3 of an atlas at another T_p range.
    let other = base.join("other");
    let mut other_args = args.clone();
    let at = other_args
        .iter()
        .position(|a| *a == "tp=1.2:1.6:0.2")
        .unwrap();
    other_args[at] = "tp=1.3:1.7:0.2";
    ok(&run(&other_args, &["--shard", "2/3"], Some(&other)));
    refused(
        &merge(&merged, &[dirs[0].clone(), other, dirs[2].clone()]),
        "differ in vary",
        &merged,
    );
    // A shard whose d2_rms.npy is gone, or cut short.
    let broken = base.join("broken");
    std::fs::create_dir_all(&broken).unwrap();
    for e in std::fs::read_dir(&dirs[2]).unwrap() {
        let e = e.unwrap();
        if e.file_type().unwrap().is_file() {
            std::fs::copy(e.path(), broken.join(e.file_name())).unwrap();
        }
    }
    let rms = broken.join("d2_rms.npy");
    let bytes = std::fs::read(&rms).unwrap();
    std::fs::write(&rms, &bytes[..bytes.len() - 8]).unwrap();
    refused(
        &merge(&merged, &[dirs[0].clone(), dirs[1].clone(), broken.clone()]),
        "a complete shard file",
        &merged,
    );
    std::fs::remove_file(&rms).unwrap();
    refused(
        &merge(&merged, &[dirs[0].clone(), dirs[1].clone(), broken]),
        "lacks d2_rms.npy",
        &merged,
    );
    // OUT inside a shard it reads: refused, the shard untouched.
    let before = std::fs::read(dirs[0].join("atlas.csv")).unwrap();
    let o = merge(&dirs[0].join("merged"), &dirs);
    assert_eq!(
        o.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(String::from_utf8_lossy(&o.stderr).contains("outside the shard folders"));
    assert_eq!(std::fs::read(dirs[0].join("atlas.csv")).unwrap(), before);
    assert!(!dirs[0].join("merged").exists());
    // The flags.
    let out = base.join("flags");
    for (shard, needle) in [
        ("0/4", "1 <= K <= N"),
        ("5/4", "1 <= K <= N"),
        ("1/0", "1 <= K <= N"),
        ("2", "K/N"),
        ("13/13", "at most 12 shards"),
    ] {
        refused(&run(&args, &["--shard", shard], Some(&out)), needle, &out);
    }
    let five = [
        "--vary",
        "i1=5:10:5",
        "--vary",
        "zeta=0.01:0.02:0.01",
        "--vary",
        "sigma=40:50:10",
    ];
    refused(&run(&args, &five, Some(&out)), "at most 4 --vary", &out);
    refused(
        &run(&args, &["--vary", "tm=0:1:0.5"], Some(&out)),
        "each parameter varied once",
        &out,
    );

    // After all that, the three shards still merge into the whole.
    ok(&merge(&merged, &dirs));
    same_atlas(&whole, &merged);
}

#[test]
fn a_dry_run_estimates_and_writes_nothing() {
    let out = tmp("dry");
    let o = run(PAPER, &["--dry-run", "--shard", "1/5"], Some(&out));
    ok(&o);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("= 12 lanes x 36 = 432 cells"), "{text}");
    assert!(text.contains("shards: 5"), "{text}");
    assert!(text.contains("2 to 3 lanes each"), "{text}");
    assert!(text.contains("per shard of 3 lanes"), "{text}");
    assert!(text.contains("disk:"), "{text}");
    assert!(!out.exists());
}

/// `--stability`: each cell's verdict and max |μ| are those of `sweep` (grid continuation) at
/// the same parameters, which computes them by the same Floquet analysis of its own solves.
#[test]
fn atlas_stability_equals_the_sweeps() {
    let base = tmp("stability");
    let atlas = base.join("atlas");
    let o = stickslip()
        .args([
            "atlas",
            "cases/table1.toml",
            "--omega",
            "0.2:1.0:0.02",
            "--vary",
            "tm=0.5:0.5:0.1",
            "--stability",
            "--backend",
            "cpu",
            "--quiet",
            "--out",
        ])
        .arg(&atlas)
        .output()
        .unwrap();
    ok(&o);
    let sweep = base.join("sweep");
    let o = stickslip()
        .args([
            "sweep",
            "cases/table1.toml",
            "--omega",
            "0.2:1.0:0.02",
            "--continuation",
            "grid",
            "--backend",
            "cpu",
            "--no-plots",
            "--quiet",
            "--out",
        ])
        .arg(&sweep)
        .output()
        .unwrap();
    ok(&o);
    let a = Table::read(&atlas.join("atlas.csv")).unwrap();
    let s = Table::read(&sweep.join("sweep.csv")).unwrap();
    let (aw, am) = (
        a.f64_column("omega").unwrap(),
        a.f64_column("max_multiplier").unwrap(),
    );
    let ast = a.str_column("stable").unwrap();
    let (sw, sm) = (
        s.f64_column("omega").unwrap(),
        s.f64_column("max_multiplier").unwrap(),
    );
    let sst = s.str_column("stable").unwrap();
    let stable = npy::read(&atlas.join("stable.npy")).unwrap();
    assert_eq!(stable.dtype, npy::Dtype::I8);
    for (i, w) in aw.iter().enumerate() {
        let j = sw.iter().position(|x| x == w).expect("the same grid");
        // Two converged solutions of one problem agree to Newton's tolerance (1e-10 on the
        // residue), and so do their multipliers to well within 1e-6.
        assert!(
            (am[i] - sm[j]).abs() <= 1e-6 * (1.0 + sm[j].abs()),
            "Ω = {w}: {} vs {}",
            am[i],
            sm[j]
        );
        assert_eq!(ast[i], sst[j], "Ω = {w}");
        let want = match ast[i] {
            "true" => 1.0,
            "false" => 0.0,
            _ => -1.0,
        };
        assert_eq!(stable.data[i], want);
    }
    assert_eq!(aw.len(), 41);
    // Every cell has a verdict (the paper's periodic solutions on this grid are stable).
    assert!(ast.iter().all(|v| *v == "true"), "{ast:?}");
}
