//! Reliability (issue 16): one writer per output folder, result sets committed whole after a
//! kill -9 at any moment, resume that checks what it reads, limits before work, and every bad
//! input refused with exit code 2 and nothing written. Each `found_*` test is an item of the
//! issue's list; they spawn the release binary and stay small (the whole file runs in well
//! under a minute on two cores).

use proptest::prelude::*;
use std::collections::BTreeMap;
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};
use std::process::{Output, Stdio};
use std::time::{Duration, Instant};
use stickslip::results::atlas_files::write_atlas;
use stickslip::results::outdir::{self, OutDir};
use stickslip::solver::Solver;
use stickslip::sweep::arclength::ArclengthSettings;
use stickslip::sweep::atlas::{AtlasConfig, AtlasOutcome, Vary};
use stickslip::*;

mod problems;
use problems::stickslip;

fn tmp(name: &str) -> PathBuf {
    problems::scratch_dir("reliability", name)
}

fn run(args: &[&str]) -> Output {
    stickslip()
        .args(args)
        .env("XDG_RUNTIME_DIR", xdg())
        .output()
        .expect("the binary runs")
}

/// A private runtime folder for the spawned runs (Mesa's drivers want one).
fn xdg() -> PathBuf {
    let d = std::env::temp_dir().join(format!("stickslip-reliability-xdg-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Asserts a clean refusal: exit code 2, one error line naming `needle`, no panic, and `out`
/// not created.
fn refused(args: &[&str], needle: &str, out: &Path) {
    let o = run(args);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
    assert!(err.contains(needle), "{args:?}: `{needle}` not in: {err}");
    let messages = err
        .lines()
        .filter(|l| l.starts_with("stickslip: error"))
        .count();
    assert_eq!(messages, 1, "{args:?}: one message: {err}");
    assert!(!err.contains("panicked"), "{args:?}: {err}");
    assert!(!out.exists(), "{args:?}: {} was created", out.display());
}

/// A tiny seeded generator (xorshift64*) for the kill moments; the seed is printed so that a
/// failure can be replayed with RELIABILITY_SEED.
struct Rng(u64);

impl Rng {
    fn seeded() -> Rng {
        let seed = std::env::var("RELIABILITY_SEED")
            .ok()
            .and_then(|s| s.parse().ok())
            .unwrap_or_else(|| {
                std::time::SystemTime::now()
                    .duration_since(std::time::UNIX_EPOCH)
                    .unwrap()
                    .as_nanos() as u64
                    | 1
            });
        eprintln!("RELIABILITY_SEED={seed}");
        Rng(seed)
    }

    fn below(&mut self, n: u64) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) % n.max(1)
    }
}

/// The files of a folder's committed set (after recovery) with their bytes; the folder must
/// hold nothing else but its lock and set list.
fn committed(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    outdir::recover(dir).unwrap();
    let set = outdir::read_set(dir);
    let mut files = BTreeMap::new();
    for f in &set {
        let bytes = std::fs::read(dir.join(f)).unwrap_or_else(|e| panic!("{f} of the set: {e}"));
        files.insert(f.clone(), bytes);
    }
    for e in std::fs::read_dir(dir).unwrap() {
        let name = e.unwrap().file_name().to_string_lossy().into_owned();
        let known = set.contains(&name)
            || name == outdir::LOCK_FILE
            || name == outdir::SET_FILE
            || name.ends_with(".partial")
            || name == ".atlas.progress.json";
        assert!(known, "{name} left in {}", dir.display());
    }
    files
}

/// The files of a set that are the same bytes in every run of the same input (the JSON
/// reports hold timings).
fn deterministic(files: &BTreeMap<String, Vec<u8>>) -> BTreeMap<String, Vec<u8>> {
    files
        .iter()
        .filter(|(k, _)| !k.ends_with(".json"))
        .map(|(k, v)| (k.clone(), v.clone()))
        .collect()
}

/// Spawns `args`, kills it (SIGKILL) after `delay`; true where it was still running.
fn kill_after(args: &[&str], delay: Duration) -> bool {
    let mut child = stickslip()
        .args(args)
        .env("XDG_RUNTIME_DIR", xdg())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    std::thread::sleep(delay);
    let running = child.try_wait().unwrap().is_none();
    let _ = child.kill();
    child.wait().unwrap();
    running
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        std::fs::copy(e.path(), to.join(e.file_name())).unwrap();
    }
}

#[test]
fn found_1_a_second_writer_is_refused_naming_the_holder() {
    let out = tmp("busy");
    let held = OutDir::open(&out).unwrap();
    let pid = std::process::id().to_string();
    for args in [
        vec!["sweep", "cases/table1.toml", "--omega", "0.5:0.6:0.05"],
        vec![
            "atlas",
            "cases/table1.toml",
            "--omega",
            "0.5:0.6:0.05",
            "--vary",
            "tm=0:0.2:0.1",
        ],
    ] {
        let mut a = args.clone();
        a.extend(["--out", out.to_str().unwrap()]);
        let o = run(&a);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{err}");
        assert!(err.contains("in use by another stickslip run"), "{err}");
        assert!(err.contains(&format!("pid {pid}")), "{err}");
    }
    drop(held);
    // Free again: the same run goes through.
    let o = run(&[
        "sweep",
        "cases/table1.toml",
        "--omega",
        "0.5:0.6:0.05",
        "--no-plots",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    std::fs::remove_dir_all(&out).unwrap();
}

/// Runs `command(out, "1.0")` (the old set) and `command(out, "1.5")` (the new one) whole,
/// then `kills` times: the old set copied to a fresh folder, the new run into it killed at a
/// random moment of its uninterrupted duration; the folder must then hold the complete old
/// set or the complete new one (the files that are the same bytes in every run), and the
/// next run must write the new one whole. `differs` is a file the two sets do not share.
fn killed_runs_leave_the_old_set_or_the_new_one(
    name: &str,
    command: impl Fn(&Path, &str) -> Vec<String>,
    differs: &str,
    kills: usize,
) -> BTreeMap<String, Vec<u8>> {
    let run_v = |v: &[String]| {
        let a: Vec<&str> = v.iter().map(String::as_str).collect();
        run(&a)
    };
    let old_ref = tmp(&format!("{name}-old"));
    let new_ref = tmp(&format!("{name}-new"));
    assert!(run_v(&command(&old_ref, "1.0")).status.success());
    let t = Instant::now();
    assert!(run_v(&command(&new_ref, "1.5")).status.success());
    let took = t.elapsed();
    let old = deterministic(&committed(&old_ref));
    let new = deterministic(&committed(&new_ref));
    assert_ne!(old[differs], new[differs]);
    let mut rng = Rng::seeded();
    let mut killed_running = 0;
    for k in 0..kills {
        let out = tmp(&format!("{name}-kill-{k}"));
        copy_dir(&old_ref, &out);
        let delay = Duration::from_micros(rng.below(took.as_micros() as u64 + 1));
        let a = command(&out, "1.5");
        let a: Vec<&str> = a.iter().map(String::as_str).collect();
        killed_running += kill_after(&a, delay) as usize;
        let got = deterministic(&committed(&out));
        assert!(
            got == old || got == new,
            "kill {k} after {delay:?}: a mix of sets: {:?}",
            got.keys().collect::<Vec<_>>()
        );
        // The next run settles the folder and writes the new set whole.
        assert!(run_v(&command(&out, "1.5")).status.success());
        assert!(deterministic(&committed(&out)) == new, "kill {k}: rerun");
        std::fs::remove_dir_all(&out).unwrap();
    }
    eprintln!("{name}: {killed_running} of {kills} kills landed while the run ran");
    for d in [old_ref, new_ref] {
        std::fs::remove_dir_all(&d).unwrap();
    }
    new
}

#[test]
fn found_2_a_killed_sweep_leaves_the_old_set_or_the_new_one() {
    let sweep = |out: &Path, tp: &str| {
        vec![
            "sweep".to_string(),
            "cases/table1.toml".into(),
            "--omega".into(),
            "0.12:1.0:0.002".into(),
            "--tp".into(),
            tp.into(),
            "--out".into(),
            out.display().to_string(),
        ]
    };
    killed_runs_leave_the_old_set_or_the_new_one("sweep", sweep, "sweep.csv", 6);
}

/// A streamed driveline sweep (the paper's network as a driveline case, 1,321 points: six
/// windows of rows), killed at random moments: the folder holds the complete old set or the
/// complete new one, and the next run writes the new one whole. The two sets differ in the
/// grid's end.
#[test]
fn found_2_a_killed_driveline_sweep_leaves_the_old_set_or_the_new_one() {
    let sweep = |out: &Path, stop: &str| {
        vec![
            "sweep".to_string(),
            "cases/driveline-paper.toml".into(),
            "--omega".into(),
            format!("0.12:{stop}:0.001"),
            "--quiet".into(),
            "--out".into(),
            out.display().to_string(),
        ]
    };
    let new = killed_runs_leave_the_old_set_or_the_new_one("driveline", sweep, "sweep.csv", 4);
    assert!(new.contains_key("slip.png"));
}

/// A streamed arclength sweep (table 1's curve at ds-max 0.002, about 2,750 points: its points
/// in scratch files of the staging folder while they are traced and finished, its rows
/// written window by window, about 2 s a run), killed at random moments: the folder holds the
/// complete old set or the complete new one (no scratch file left in it), and the next run
/// writes the new one whole. The two sets differ in Tp.
#[test]
fn found_2_a_killed_arclength_sweep_leaves_the_old_set_or_the_new_one() {
    let sweep = |out: &Path, tp: &str| {
        vec![
            "sweep".to_string(),
            "cases/table1.toml".into(),
            "--continuation".into(),
            "arclength".into(),
            "--omega".into(),
            "0.12:1.0:0.002".into(),
            "--ds-max".into(),
            "0.002".into(),
            "--max-steps".into(),
            "100000".into(),
            "--tp".into(),
            tp.into(),
            "--quiet".into(),
            "--out".into(),
            out.display().to_string(),
        ]
    };
    let new = killed_runs_leave_the_old_set_or_the_new_one("arclength", sweep, "sweep.csv", 4);
    assert!(new.contains_key("rms.png"));
}

/// `harmonics` over three chunks of the fine grid (8,801 points, 4,096 a chunk), killed at
/// random moments: the folder holds the complete old map or the complete new one (its
/// streamed files and its figure), and the next run writes the new one whole.
#[test]
fn found_2_a_killed_multi_chunk_harmonic_map_leaves_the_old_set_or_the_new_one() {
    let harmonics = |out: &Path, tp: &str| {
        vec![
            "harmonics".to_string(),
            "cases/table1.toml".into(),
            "--omega".into(),
            "0.12:1.0:0.0001".into(),
            "--tp".into(),
            tp.into(),
            "--quiet".into(),
            "--out".into(),
            out.display().to_string(),
        ]
    };
    let new =
        killed_runs_leave_the_old_set_or_the_new_one("harmonics", harmonics, "harmonics.npy", 4);
    assert!(new.contains_key("harmonic_map.png"));
}

#[test]
fn found_2_and_7_a_killed_atlas_resumes_to_the_uninterrupted_files() {
    let atlas = |out: &Path, tp: &str, resume: bool| {
        let mut v: Vec<String> = [
            "atlas",
            "cases/table1.toml",
            "--omega",
            "0.12:1.0:0.004",
            "--vary",
            "tm=0:0.8:0.02",
            "--group-lanes",
            "4",
            "--quiet",
            "--tp",
            tp,
            "--out",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        v.push(out.display().to_string());
        if resume {
            v.push("--resume".into());
        }
        v
    };
    let go = |v: &[String]| {
        let a: Vec<&str> = v.iter().map(String::as_str).collect();
        run(&a)
    };
    let old_ref = tmp("atlas-old");
    let new_ref = tmp("atlas-new");
    assert!(go(&atlas(&old_ref, "1.0", false)).status.success());
    let t = Instant::now();
    assert!(go(&atlas(&new_ref, "1.5", false)).status.success());
    let took = t.elapsed();
    let old = deterministic(&committed(&old_ref));
    let new = deterministic(&committed(&new_ref));
    assert_eq!(old.len(), new.len());
    let mut rng = Rng::seeded();
    let out = tmp("atlas-kill");
    copy_dir(&old_ref, &out);
    let mut kills = 0;
    // Kill --resume runs at random moments until one finishes; after each kill the folder
    // holds the old atlas or the new one, whole.
    loop {
        // Within the first two thirds of a whole run: most kills land mid-run.
        let delay = Duration::from_micros(rng.below(took.as_micros() as u64 * 2 / 3 + 1));
        let a = atlas(&out, "1.5", true);
        let a: Vec<&str> = a.iter().map(String::as_str).collect();
        let running = kill_after(&a, delay);
        let got = deterministic(&committed(&out));
        assert!(
            got == old || got == new,
            "kill {kills} after {delay:?}: a mix of sets"
        );
        if !running || got == new {
            break;
        }
        kills += 1;
        assert!(kills < 40, "the resumed atlas never finished");
    }
    let o = go(&atlas(&out, "1.5", true));
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        deterministic(&committed(&out)) == new,
        "resumed files differ"
    );
    eprintln!("{kills} kills before the atlas finished");
    // --resume of the finished atlas: says so and computes nothing (atlas.json, with its
    // timings, is untouched).
    let before = std::fs::read(out.join("atlas.json")).unwrap();
    let o = go(&atlas(&out, "1.5", true));
    assert!(o.status.success());
    assert!(
        stderr(&o).contains("already holds this atlas complete"),
        "{}",
        stderr(&o)
    );
    assert_eq!(std::fs::read(out.join("atlas.json")).unwrap(), before);
    for d in [old_ref, new_ref, out] {
        std::fs::remove_dir_all(&d).unwrap();
    }
}

/// The paper's case on a small plane, stopped after its first group of 2 lanes.
fn interrupted_atlas(out: &Path) -> AtlasConfig {
    let params = Params::default();
    let cfg = AtlasConfig {
        params: params.clone(),
        settings: HbmSettings::default(),
        omega: OmegaRange::new(0.12, 1.0, 0.044).unwrap(),
        direction: stickslip::sweep::Direction::Auto,
        vary: vec![Vary::parse("tm=0.1:0.9:0.2", &params).unwrap()],
        out_dir: out.to_path_buf(),
        resume: false,
        group_lanes: Some(2),
        shard: None,
        stability: false,
    };
    let outcome = write_atlas(&mut Solver::cpu(cfg.settings), &cfg, &mut |p| {
        if p.group_written {
            ControlFlow::Break(())
        } else {
            ControlFlow::Continue(())
        }
    })
    .unwrap();
    assert_eq!(outcome, AtlasOutcome::Interrupted { lanes_written: 2 });
    AtlasConfig {
        resume: true,
        ..cfg
    }
}

#[test]
fn found_7_a_truncated_or_changed_partial_is_refused_never_padded() {
    for damage in ["truncate", "flip"] {
        let out = tmp(&format!("partial-{damage}"));
        let cfg = interrupted_atlas(&out);
        let partial = out.join(".d2_rms.npy.partial");
        let mut bytes = std::fs::read(&partial).unwrap();
        match damage {
            "truncate" => bytes.truncate(bytes.len() - 100),
            _ => {
                let i = bytes.len() - 3;
                bytes[i] ^= 0x40;
            }
        }
        std::fs::write(&partial, &bytes).unwrap();
        let e = write_atlas(&mut Solver::cpu(cfg.settings), &cfg, &mut |_| {
            ControlFlow::Continue(())
        })
        .unwrap_err();
        let text = e.to_string();
        assert!(
            matches!(&e, Error::Invalid(x) if x.field == "resume"),
            "{damage}: {text}"
        );
        assert!(text.contains(".d2_rms.npy.partial"), "{text}");
        // Untouched: neither padded nor cut, and no atlas was committed.
        assert_eq!(std::fs::read(&partial).unwrap(), bytes, "{damage}");
        assert!(!out.join("atlas.csv").exists());
        std::fs::remove_dir_all(&out).unwrap();
    }
}

#[test]
fn found_7_resume_with_other_parameters_says_so() {
    let out = tmp("resume-other");
    interrupted_atlas(&out);
    let o = run(&[
        "atlas",
        "cases/table1.toml",
        "--omega",
        "0.12:1.0:0.044",
        "--vary",
        "tm=0.1:0.9:0.2",
        "--tp",
        "1.0",
        "--quiet",
        "--resume",
        "--out",
        out.to_str().unwrap(),
    ]);
    let err = stderr(&o);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains("made with other settings (differing:"),
        "{err}"
    );
    assert!(err.contains("params.tp"), "{err}");
    assert!(err.contains("starting afresh"), "{err}");
    std::fs::remove_dir_all(&out).unwrap();
}

#[test]
fn found_7_the_default_grouping_gives_a_441_by_81_atlas_several_groups() {
    let params = Params::default();
    let cfg = AtlasConfig {
        params: params.clone(),
        settings: HbmSettings::default(),
        omega: OmegaRange::new(0.12, 1.0, 0.002).unwrap(),
        direction: stickslip::sweep::Direction::Auto,
        vary: vec![Vary::parse("tm=0:0.8:0.01", &params).unwrap()],
        out_dir: tmp("unused"),
        resume: false,
        group_lanes: None,
        shard: None,
        stability: false,
    };
    let groups = 81usize.div_ceil(cfg.lanes_per_group());
    assert!(groups >= 3, "{groups} groups");
}

#[test]
fn found_3_paper_validates_every_case_before_any_figure() {
    let cases = tmp("paper-cases");
    std::fs::create_dir_all(&cases).unwrap();
    for e in std::fs::read_dir("cases").unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|x| x == "toml") {
            std::fs::copy(&p, cases.join(p.file_name().unwrap())).unwrap();
        }
    }
    let junk: Vec<u8> = (0..4096u32)
        .map(|i| (i.wrapping_mul(2654435761) >> 13) as u8)
        .collect();
    std::fs::write(cases.join("fig12.toml"), junk).unwrap();
    let out = tmp("paper-out");
    let t = Instant::now();
    refused(
        &[
            "paper",
            "--cases",
            cases.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ],
        "fig12.toml",
        &out,
    );
    assert!(t.elapsed() < Duration::from_secs(5), "{:?}", t.elapsed());
    let empty = tmp("paper-empty");
    std::fs::create_dir_all(&empty).unwrap();
    refused(
        &[
            "paper",
            "--cases",
            empty.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ],
        "invalid cases",
        &out,
    );
    for d in [cases, empty] {
        std::fs::remove_dir_all(&d).unwrap();
    }
}

#[test]
fn found_4_unbounded_work_is_refused_with_its_estimate() {
    let out = tmp("unbounded");
    let o = out.to_str().unwrap();
    for samples in ["1073741824", "16777216", "131072"] {
        refused(
            &[
                "sweep",
                "cases/table1.toml",
                "--omega",
                "0.5:0.6:0.05",
                "--samples",
                samples,
                "--out",
                o,
            ],
            "invalid samples",
            &out,
        );
    }
    // 10⁶ lanes × 8801 Ω: terabytes of files.
    refused(
        &[
            "atlas",
            "cases/table1.toml",
            "--omega",
            "0.12:1.0:0.0001",
            "--vary",
            "tm=0:0.8:0.000001",
            "--out",
            o,
        ],
        "of disk space",
        &out,
    );
    // 9·10⁶ points of 1025 unknowns: the chunked map holds a chunk and ~2.5 kB a point of
    // coarse solutions (about 24 GB) and writes about 300 GB. Which of the two a machine lacks
    // first depends on it; either is refused before work with its estimate.
    refused(
        &[
            "harmonics",
            "cases/table1.toml",
            "--omega",
            "0.1:1.0:0.0000001",
            "--harmonics",
            "512",
            "--samples",
            "4096",
            "--out",
            o,
        ],
        "needs about",
        &out,
    );
}

#[test]
fn found_5_tiny_and_huge_omega_are_refused() {
    let out = tmp("omega");
    let o = out.to_str().unwrap();
    refused(
        &[
            "sweep",
            "cases/table1.toml",
            "--omega",
            "1e-13:5e-13:1e-13",
            "--out",
            o,
        ],
        "Omega from 1e-6",
        &out,
    );
    for w in ["1e-300", "1e300", "1e-4"] {
        let t = Instant::now();
        refused(
            &["time", "cases/table1.toml", "--omega", w, "--out", o],
            "for a time integration",
            &out,
        );
        assert!(t.elapsed() < Duration::from_secs(5));
    }
    refused(
        &[
            "validate",
            "cases/table1.toml",
            "--omega",
            "0.5,1e-300",
            "--out",
            o,
        ],
        "for a time integration",
        &out,
    );
    refused(
        &[
            "time",
            "cases/table1.toml",
            "--omega",
            "0.5",
            "--periods",
            "5000",
            "--out",
            o,
        ],
        "invalid periods",
        &out,
    );
    // On the smallest grid accepted the values are exact to the step.
    let p = OmegaRange::new(1e-6, 5e-6, 1e-6).unwrap().points();
    assert_eq!(p, vec![1e-6, 2e-6, 3e-6, 4e-6, 5e-6]);
}

#[test]
fn found_6_a_tolerance_outside_its_range_is_refused() {
    let out = tmp("tol");
    for tol in ["1e10", "0.5", "1e-300", "0"] {
        refused(
            &[
                "sweep",
                "cases/table1.toml",
                "--omega",
                "0.5:0.6:0.05",
                "--tol",
                tol,
                "--out",
                out.to_str().unwrap(),
            ],
            "invalid tol",
            &out,
        );
    }
}

#[test]
fn found_8_clear_errors() {
    let dir = tmp("errors");
    std::fs::create_dir_all(&dir).unwrap();
    // --out at a file, at an unwritable place.
    let file = dir.join("file");
    std::fs::write(&file, "x").unwrap();
    let o = run(&[
        "sweep",
        "cases/table1.toml",
        "--omega",
        "0.5:0.6:0.05",
        "--out",
        file.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    let err = stderr(&o);
    assert!(
        err.contains("is not a folder") && err.lines().count() == 1,
        "{err}"
    );
    assert_eq!(std::fs::read_to_string(&file).unwrap(), "x");
    let o = run(&[
        "sweep",
        "cases/table1.toml",
        "--omega",
        "0.5:0.6:0.05",
        "--out",
        "/proc/stickslip/out",
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("cannot be created"), "{}", stderr(&o));
    // plot: a binary file, a CSV without the column the kind draws.
    let bin = dir.join("junk.csv");
    let bytes: Vec<u8> = (0..4096u32)
        .map(|i| (i.wrapping_mul(2654435761) >> 11) as u8)
        .collect();
    std::fs::write(&bin, bytes).unwrap();
    let o = run(&["plot", bin.to_str().unwrap(), "--kind", "3"]);
    assert_eq!(o.status.code(), Some(2));
    let err = stderr(&o);
    assert!(
        err.contains("junk.csv") && err.contains("not a stickslip CSV"),
        "{err}"
    );
    let csv = dir.join("few.csv");
    std::fs::write(&csv, "omega,converged,d1p_max\n0.5,true,1.0\n").unwrap();
    let o = run(&["plot", csv.to_str().unwrap(), "--kind", "3"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("no column `d2_rms`"), "{}", stderr(&o));
    assert!(!dir.join("rms.png").exists());
    // --out a/../out: no stray a/.
    let case = std::fs::canonicalize("cases/table1.toml").unwrap();
    let o = stickslip()
        .current_dir(&dir)
        .env("XDG_RUNTIME_DIR", xdg())
        .args([
            "sweep",
            case.to_str().unwrap(),
            "--omega",
            "0.5:0.6:0.05",
            "--no-plots",
            "--out",
            "a/../out",
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(dir.join("out/sweep.csv").exists());
    assert!(!dir.join("a").exists());
    // --backend gpu with no adapter at all (no Metal on Linux): exit 2.
    if cfg!(target_os = "linux") {
        let out = dir.join("gpu");
        let o = stickslip()
            .env("XDG_RUNTIME_DIR", xdg())
            .env("WGPU_BACKEND", "metal")
            .args([
                "sweep",
                "cases/table1.toml",
                "--omega",
                "0.5:0.6:0.05",
                "--backend",
                "gpu",
                "--out",
                out.to_str().unwrap(),
            ])
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
        assert!(
            stderr(&o).contains("invalid backend = gpu"),
            "{}",
            stderr(&o)
        );
        assert!(!out.exists());
    }
    // No XDG_RUNTIME_DIR in the environment: nothing about it on stderr.
    let out = dir.join("xdg");
    let o = stickslip()
        .env_remove("XDG_RUNTIME_DIR")
        .args([
            "sweep",
            "cases/table1.toml",
            "--omega",
            "0.5:0.6:0.05",
            "--no-plots",
            "--out",
            out.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(o.status.success());
    assert!(!stderr(&o).contains("XDG_RUNTIME_DIR"), "{}", stderr(&o));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn found_9_a_sweep_where_every_point_fails_exits_3() {
    let out = tmp("all-fail");
    let o = run(&[
        "sweep",
        "cases/table1.toml",
        "--omega",
        "0.5:0.6:0.05",
        "--max-iterations",
        "1",
        "--tol",
        "1e-14",
        "--no-plots",
        "--out",
        out.to_str().unwrap(),
    ]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(3), "{err}");
    assert!(err.contains("none of the 3 points converged"), "{err}");
    // The results are written and say so.
    let csv = std::fs::read_to_string(out.join("sweep.csv")).unwrap();
    assert_eq!(csv.matches(",false,").count(), 3, "{csv}");
    std::fs::remove_dir_all(&out).unwrap();
}

/// A case file of random keys and values: known keys with good and bad values, unknown keys,
/// and text that is not TOML.
fn case_text() -> impl Strategy<Value = String> {
    let value = prop_oneof![
        Just("10.0".to_string()),
        Just("0.5".to_string()),
        Just("-1.0".to_string()),
        Just("0".to_string()),
        Just("nan".to_string()),
        Just("inf".to_string()),
        Just("1e300".to_string()),
        Just("\"torsional\"".to_string()),
        Just("\"tanh\"".to_string()),
        Just("\"junk\"".to_string()),
        Just("[1, 2]".to_string()),
        (-5.0f64..5.0).prop_map(|x| format!("{x}")),
    ];
    let key = prop_oneof![
        Just("system"),
        Just("friction"),
        Just("i1"),
        Just("zeta"),
        Just("tm"),
        Just("tp"),
        Just("sigma"),
        Just("harmonics"),
        Just("samples"),
        Just("mu_k"),
        Just("alpha"),
        Just("direction"),
        Just("no_such_key"),
    ];
    prop_oneof![
        4 => prop::collection::vec((key, value), 0..6).prop_map(|kv| {
            kv.into_iter().map(|(k, v)| format!("{k} = {v}\n")).collect::<String>()
        }),
        1 => "[ -~\n]{0,80}",
    ]
}

/// Flags with good and bad values; a valid grid has at most 11 points.
fn flags() -> impl Strategy<Value = Vec<String>> {
    let omega = prop_oneof![
        (0.0f64..2.0, 0.0f64..0.2, 0usize..10)
            .prop_map(|(a, s, k)| format!("{a}:{}:{s}", a + k as f64 * s)),
        Just("0.5:0.1:0.1".to_string()),
        Just("1e-13:5e-13:1e-13".to_string()),
        Just("nan:1:0.1".to_string()),
        Just("abc".to_string()),
        Just("0.5:0.6".to_string()),
    ];
    let harmonics = prop_oneof![
        Just("0"),
        Just("1"),
        Just("4"),
        Just("12"),
        Just("600"),
        Just("x")
    ];
    let samples = prop_oneof![
        Just("0"),
        Just("3"),
        Just("64"),
        Just("256"),
        Just("1024"),
        Just("1073741824")
    ];
    let tol = prop_oneof![
        Just("1e-10"),
        Just("1e10"),
        Just("-1"),
        Just("1e-20"),
        Just("1e-6")
    ];
    (
        omega,
        prop::option::of(harmonics),
        prop::option::of(samples),
        prop::option::of(tol),
    )
        .prop_map(|(w, h, n, t)| {
            let mut v = vec!["--omega".to_string(), w];
            for (flag, x) in [("--harmonics", h), ("--samples", n), ("--tol", t)] {
                if let Some(x) = x {
                    v.push(flag.into());
                    v.push(x.into());
                }
            }
            v
        })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, failure_persistence: None, ..ProptestConfig::default() })]

    /// Random case files and flags: a clean refusal (exit 2, no panic, nothing written) or a
    /// run that completes (exit 0, or 3 where no point converged) with its whole set.
    #[test]
    fn any_input_is_refused_cleanly_or_runs_to_completion(case in case_text(), flags in flags(), with_case in any::<bool>()) {
        let dir = tmp("prop");
        std::fs::create_dir_all(&dir).unwrap();
        let case_path = dir.join("case.toml");
        std::fs::write(&case_path, &case).unwrap();
        let out = dir.join("out");
        let mut args: Vec<String> = vec!["sweep".into()];
        if with_case {
            args.push(case_path.display().to_string());
        }
        args.extend(flags.iter().cloned());
        args.extend(["--no-plots".into(), "--quiet".into(), "--out".into(), out.display().to_string()]);
        let a: Vec<&str> = args.iter().map(String::as_str).collect();
        let o = run(&a);
        let err = stderr(&o);
        prop_assert!(!err.contains("panicked"), "{args:?}: {err}");
        match o.status.code() {
            Some(2) => prop_assert!(!out.exists(), "{args:?}: refused but {} exists", out.display()),
            Some(0) | Some(3) => {
                let files = committed(&out);
                prop_assert!(files.contains_key("sweep.csv") && files.contains_key("sweep.json"), "{args:?}");
            }
            c => prop_assert!(false, "{args:?}: exit {c:?}: {err}"),
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

/// The committed `got` holds the sweep.csv of `reference` byte for byte and its sweep.json but
/// for the timings (`what` names the case in the message).
fn assert_same_sweep_files(got: &BTreeMap<String, Vec<u8>>, reference: &Path, what: &str) {
    let want_csv = std::fs::read(reference.join("sweep.csv")).unwrap();
    assert!(got["sweep.csv"] == want_csv, "{what}: sweep.csv differs");
    let want_json = std::fs::read(reference.join("sweep.json")).unwrap();
    assert_eq!(
        json_without_timings(&got["sweep.json"]),
        json_without_timings(&want_json),
        "{what}"
    );
}

/// A Duffing oscillator's case file in `dir` (ζ 0.05, γ 0.1, F 0.5: a hysteresis region at
/// 1.2165-1.4021) with `rest` appended (harmonics, samples, omega, direction).
fn duffing_case(dir: &Path, rest: &str) -> PathBuf {
    std::fs::create_dir_all(dir).unwrap();
    let case = dir.join("duffing.toml");
    std::fs::write(
        &case,
        format!("system = \"duffing\"\nzeta = 0.05\ngamma = 0.1\nforce = 0.5\n{rest}"),
    )
    .unwrap();
    case
}

/// The JSON text of a report without the lines that differ from run to run (wall times) or by
/// how the evaluator was made (the backend block).
fn json_without_timings(bytes: &[u8]) -> String {
    let text = String::from_utf8(bytes.to_vec()).unwrap();
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    let obj = v.as_object_mut().unwrap();
    obj.remove("timings");
    obj.remove("backend");
    obj.remove("output_s");
    serde_json::to_string_pretty(&v).unwrap()
}

/// The streamed sweep (rows written as the points are solved, several windows of points,
/// both branches) writes the bytes the whole-sweep path writes: sweep::sequential::run then
/// results::grid_outputs, which hold every solution until the end (the path the sweep command
/// took before it streamed). Both run on the CPU twin, so the numbers are the same to the bit.
#[test]
fn a_streamed_sweep_writes_the_files_of_the_whole_sweep_path() {
    let case = Path::new("cases/table1.toml");
    let mut problem = case::Problem::from_case(case).unwrap();
    problem.direction = sweep::Direction::Both;
    let cfg = sweep::SweepConfig {
        params: problem.params.clone(),
        settings: problem.settings,
        range: problem.range().unwrap(),
        direction: problem.direction,
    };
    assert!(2 * cfg.range.points().len() > 3 * results::grid_stream::WINDOW);
    let reference = tmp("stream-reference");
    std::fs::create_dir_all(&reference).unwrap();
    let ev = eval::cpu::CpuEvaluator::new(cfg.settings.samples, cfg.settings.harmonics);
    let mut solver = Solver::new(Box::new(ev), cfg.settings);
    let result = sweep::sequential::run(&mut solver, &cfg).unwrap();
    let outputs = results::grid_outputs(
        &cfg,
        &result,
        true,
        solver.info(),
        &problem.provenance(),
        0.0,
    );
    outputs.write(&reference).unwrap();
    let out = tmp("stream-cli");
    let o = run(&[
        "sweep",
        "cases/table1.toml",
        "--direction",
        "both",
        "--backend",
        "cpu",
        "--no-plots",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let got = committed(&out);
    assert_same_sweep_files(&got, &reference, "");
    // The stability block is there, with one entry per converged point.
    let v: serde_json::Value = serde_json::from_slice(&got["sweep.json"]).unwrap();
    assert_eq!(
        v["stability"]["points"].as_array().unwrap().len(),
        outputs.report.counts.converged
    );
    for d in [reference, out] {
        std::fs::remove_dir_all(&d).unwrap();
    }
}

/// The streamed driveline sweep (the passenger car both ways, 1,062 points: five windows, the
/// rpm column, three clutches, the Floquet verdicts) writes the bytes of the whole-sweep path:
/// sweep::sequential::run then DrivelineOutputs::from_grid, which hold every solution until
/// the end (the path the sweep command took before it streamed). Both on the CPU twin.
#[test]
fn a_streamed_driveline_sweep_writes_the_files_of_the_whole_sweep_path() {
    let mut problem = case::Problem::from_case(Path::new("cases/passenger-car.toml")).unwrap();
    problem.direction = sweep::Direction::Both;
    let cfg = sweep::SweepConfig {
        params: problem.params.clone(),
        settings: problem.settings,
        range: problem.range().unwrap(),
        direction: problem.direction,
    };
    assert!(2 * cfg.range.points().len() > 3 * results::grid_stream::WINDOW);
    let reference = tmp("driveline-stream-reference");
    std::fs::create_dir_all(&reference).unwrap();
    let ev = eval::cpu::CpuEvaluator::new(cfg.settings.samples, cfg.settings.harmonics);
    let mut solver = Solver::new(Box::new(ev), cfg.settings);
    let result = sweep::sequential::run(&mut solver, &cfg).unwrap();
    let outputs = results::driveline::DrivelineOutputs::from_grid(
        &cfg,
        &result,
        solver.info(),
        &problem.provenance(),
        problem.engine.map(|e| e.cylinders),
        0.0,
        true,
    );
    outputs.write(&reference).unwrap();
    let out = tmp("driveline-stream-cli");
    let o = run(&[
        "sweep",
        "cases/passenger-car.toml",
        "--direction",
        "both",
        "--backend",
        "cpu",
        "--no-plots",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let got = committed(&out);
    assert_same_sweep_files(&got, &reference, "");
    assert_eq!(outputs.report.counts.points, result.points.len());
    for d in [reference, out] {
        std::fs::remove_dir_all(&d).unwrap();
    }
}

/// The streamed arclength sweep writes the bytes of the whole-curve path (arclength_sweep,
/// which holds every point, then arclength_outputs or DrivelineOutputs::from_arclength, as
/// the command ran before it streamed): table 1 with T_p = 6, whose pure-stick interval lies
/// inside the range, so that two halves are traced from it and joined (the down half read
/// back reversed from its scratch file), over several windows of points; and the two-clutch
/// driveline both ways. Both on the CPU twin.
#[test]
fn a_streamed_arclength_sweep_writes_the_files_of_the_whole_curve_path() {
    let cases: [(&str, &[&str], f64); 2] = [
        (
            "cases/table1.toml",
            &["--tp", "6", "--omega", "0.5:4.0:0.01"],
            0.002,
        ),
        (
            "cases/driveline-two-clutch.toml",
            &["--direction", "both"],
            ArclengthSettings::default().ds_max,
        ),
    ];
    for (k, (case, flags, ds_max)) in cases.into_iter().enumerate() {
        let mut problem = case::Problem::from_case(Path::new(case)).unwrap();
        let mut args = vec!["sweep", case];
        args.extend(flags);
        if k == 0 {
            problem.params.tp = 6.0;
            problem.range = Some(OmegaRange::new(0.5, 4.0, 0.01).unwrap());
        } else {
            problem.direction = sweep::Direction::Both;
        }
        let cfg = sweep::SweepConfig {
            params: problem.params.clone(),
            settings: problem.settings,
            range: problem.range().unwrap(),
            direction: problem.direction,
        };
        let al = ArclengthSettings {
            ds_max,
            ds: ArclengthSettings::default().ds.min(ds_max),
            ..ArclengthSettings::default()
        };
        let ev = eval::cpu::CpuEvaluator::new(cfg.settings.samples, cfg.settings.harmonics);
        let mut solver = Solver::new(Box::new(ev), cfg.settings);
        let result = sweep::arclength::arclength_sweep(&mut solver, &cfg, &al).unwrap();
        let reference = tmp(&format!("arclength-reference-{k}"));
        std::fs::create_dir_all(&reference).unwrap();
        if k == 0 {
            assert_eq!(result.starts.len(), 2, "two halves from inside the range");
            assert!(result.points() > 2 * results::grid_stream::WINDOW);
            results::arclength_outputs(
                &cfg,
                &result,
                &al,
                solver.info(),
                &problem.provenance(),
                0.0,
            )
            .write(&reference)
            .unwrap();
        } else {
            results::driveline::DrivelineOutputs::from_arclength(
                &cfg,
                &result,
                &al,
                solver.info(),
                &problem.provenance(),
                problem.engine.map(|e| e.cylinders),
                0.0,
            )
            .write(&reference)
            .unwrap();
        }
        let out = tmp(&format!("arclength-cli-{k}"));
        let ds_max = ds_max.to_string();
        args.extend([
            "--continuation",
            "arclength",
            "--ds-max",
            &ds_max,
            "--backend",
            "cpu",
            "--no-plots",
            "--quiet",
            "--out",
            out.to_str().unwrap(),
        ]);
        let o = run(&args);
        assert!(o.status.success(), "{}", stderr(&o));
        let got = committed(&out);
        assert_same_sweep_files(&got, &reference, case);
        for d in [reference, out] {
            std::fs::remove_dir_all(&d).unwrap();
        }
    }
}

/// `sweep --strategy coarse-fine` solves its fine grid in chunks (a Duffing grid of two
/// chunks with a hysteresis region, so alternate rows too) and writes the bytes of the
/// whole-grid path: the coarse-fine strategy over the whole grid, then results::grid_outputs
/// and the strategy's report, as the command ran before it chunked.
#[test]
fn a_chunked_coarse_fine_sweep_writes_the_files_of_the_whole_grid_path() {
    let dir = tmp("cf-case");
    let case = duffing_case(
        &dir,
        "harmonics = 5\nsamples = 64\nomega = \"0.5:2.0:0.0003\"\ndirection = \"auto\"\n",
    );
    let problem = case::Problem::from_case(&case).unwrap();
    let cfg = sweep::SweepConfig {
        params: problem.params.clone(),
        settings: problem.settings,
        range: problem.range().unwrap(),
        direction: problem.direction,
    };
    assert!(cfg.range.points().len() > stickslip::newton::REUSE_MAX_BATCH);
    let ev = eval::cpu::CpuEvaluator::new(cfg.settings.samples, cfg.settings.harmonics);
    let mut solver = Solver::new(Box::new(ev), cfg.settings);
    let outcome = sweep::run_strategy(sweep::Strategy::CoarseFine, &mut solver, &cfg).unwrap();
    let sweep::strategy::StrategyReport::CoarseFine(report) = &outcome.report else {
        panic!("a coarse-fine report");
    };
    assert!(
        report.alternate_rows > 0,
        "the case has a hysteresis region"
    );
    let outputs = results::grid_outputs(
        &cfg,
        &outcome.sweep,
        true,
        solver.info(),
        &problem.provenance(),
        0.0,
    );
    let reference = dir.join("reference");
    std::fs::create_dir_all(&reference).unwrap();
    outputs.write(&reference).unwrap();
    let out = dir.join("cli");
    let o = run(&[
        "sweep",
        case.to_str().unwrap(),
        "--strategy",
        "coarse-fine",
        "--backend",
        "cpu",
        "--no-plots",
        "--quiet",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let got = committed(&out);
    assert_same_sweep_files(&got, &reference, "");
    let want_report = serde_json::to_vec(report).unwrap();
    assert_eq!(
        json_without_timings(&got["coarse_fine.json"]),
        json_without_timings(&want_report)
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The chunked harmonic map (a grid of four chunks, with a hysteresis region whose alternates
/// span chunks) writes the bytes of the whole-grid path: coarse_fine over the whole grid, then
/// HarmonicMap, as the harmonics command ran before it chunked.
#[test]
fn a_chunked_harmonic_map_writes_the_files_of_the_whole_grid_path() {
    let dir = tmp("chunk-case");
    let case = duffing_case(
        &dir,
        "harmonics = 5\nsamples = 64\nomega = \"0.5:2.0:0.0001\"\ndirection = \"auto\"\n",
    );
    let problem = case::Problem::from_case(&case).unwrap();
    let range = problem.range().unwrap();
    assert!(range.points().len() > 3 * stickslip::newton::REUSE_MAX_BATCH);
    let cfg = sweep::coarse_fine::CoarseFineConfig {
        sweep: sweep::SweepConfig {
            params: problem.params.clone(),
            settings: problem.settings,
            range,
            direction: problem.direction,
        },
        coarse_factor: 10,
        probes: true,
    };
    let ev = eval::cpu::CpuEvaluator::new(cfg.sweep.settings.samples, cfg.sweep.settings.harmonics);
    let mut solver = Solver::new(Box::new(ev), cfg.sweep.settings);
    let result = sweep::coarse_fine::coarse_fine(&mut solver, &cfg).unwrap();
    assert!(
        !result.alternates.is_empty(),
        "the case has a hysteresis region"
    );
    let mut map = results::harmonic_map::HarmonicMap::new(
        &result,
        problem.params.clone(),
        problem.settings,
        range,
        problem.direction,
        10,
        problem.title.clone(),
        solver.info(),
        results::harmonic_map::MapSignal::D2,
        None,
    );
    let reference = dir.join("reference");
    std::fs::create_dir_all(&reference).unwrap();
    map.write(&reference).unwrap();
    let out = dir.join("cli");
    let o = run(&[
        "harmonics",
        case.to_str().unwrap(),
        "--backend",
        "cpu",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let got = committed(&out);
    for f in ["harmonics.csv", "harmonics.npy"] {
        assert!(
            got[f] == std::fs::read(reference.join(f)).unwrap(),
            "{f} differs"
        );
    }
    let want = std::fs::read(reference.join("harmonics.json")).unwrap();
    assert_eq!(
        json_without_timings(&got["harmonics.json"]),
        json_without_timings(&want)
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A multi-valued harmonic map's alternate solutions wait on disk: a Duffing oscillator over
/// both its folds (1.2165-1.4021: about 42 % of the grid has a second solution) at 31
/// harmonics, at two grid densities. Held whole, each added alternate cost about 1.2 kB of
/// peak RSS (its point with 63 coefficients, its amplitudes for harmonics.json, the primary
/// solution the probes compared against, and the 2.4 grid points each alternate comes with);
/// in scratch files about 400 B (the grid points' own ~90 B each, the probes' jobs and the
/// index, `IndexedPoints`). The 800 B bound lies between the two, with about 2 MB of the
/// allocator's noise to spare either way at 17,000 added alternates.
#[test]
fn a_multi_valued_harmonic_map_keeps_its_alternates_on_disk() {
    let out = tmp("rss-alternates");
    let case = duffing_case(&out, "harmonics = 31\nsamples = 128\n");
    let map_out = out.join("map");
    let harmonics = |omega: &str| {
        let rss = peak_rss_kb(&[
            "harmonics",
            case.to_str().unwrap(),
            "--omega",
            omega,
            "--coarse-factor",
            "50",
            "--no-plots",
            "--backend",
            "cpu",
            "--quiet",
            "--out",
            map_out.to_str().unwrap(),
        ]);
        let report: serde_json::Value =
            serde_json::from_slice(&std::fs::read(map_out.join("harmonics.json")).unwrap())
                .unwrap();
        let listed = report["alternates"].as_array().unwrap().len();
        assert_eq!(
            listed as u64,
            report["counts"]["alternates"].as_u64().unwrap()
        );
        (rss, listed)
    };
    let ((small, n_small), (large, n_large)) =
        (harmonics("1.0:1.45:0.0001"), harmonics("1.0:1.45:0.00001"));
    assert!(
        n_large > 5 * n_small && n_small > 1000,
        "{n_small} and {n_large} alternates"
    );
    let per_alternate = (large - small) as f64 * 1024.0 / (n_large - n_small) as f64;
    eprintln!(
        "alternates: {small} kB with {n_small}, {large} kB with {n_large}: {per_alternate:.0} B per alternate"
    );
    assert!(
        per_alternate < 800.0,
        "{per_alternate:.0} B per added alternate"
    );
    // No scratch file is left in the committed set.
    let names: Vec<String> = std::fs::read_dir(&map_out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert!(
        !names
            .iter()
            .any(|n| n.contains("spill") || n.contains("alternates")),
        "{names:?}"
    );
    std::fs::remove_dir_all(&out).unwrap();
}

/// Runs `args` and returns the child's peak resident set in kB: the high-water mark of its
/// own memory (VmHWM of /proc/PID/status), read every millisecond until it exits. Not
/// ru_maxrss of wait4: the spawn shares this test process's memory until its exec, and exec
/// keeps the larger high-water mark, so once this process (with the other tests running in
/// it) has grown past the child's peak every child would read the same figure and a growth
/// test would pass whatever the child holds. What grows in the last millisecond before the
/// exit is missed; the points a run holds are held for far longer than that.
fn peak_rss_kb(args: &[&str]) -> i64 {
    let mut child = stickslip()
        .args(args)
        .env("XDG_RUNTIME_DIR", xdg())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    // The spawn returns after the exec: every read is of the child's own memory.
    let status_file = format!("/proc/{}/status", child.id());
    let mut peak = 0;
    loop {
        // Read before the reap (a reaped pid could be reused); once exited (a zombie) it has
        // no memory lines left: the last read stands.
        if let Ok(text) = std::fs::read_to_string(&status_file) {
            let hwm = text
                .lines()
                .find_map(|l| l.strip_prefix("VmHWM:"))
                .and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<i64>().ok());
            peak = peak.max(hwm.unwrap_or(0));
        }
        match child.try_wait().unwrap() {
            Some(status) => {
                assert!(status.success(), "{args:?}: {status}");
                break;
            }
            None => std::thread::sleep(Duration::from_millis(1)),
        }
    }
    assert!(peak > 0, "{args:?}: no VmHWM read");
    peak
}

/// The growth of the peak RSS per added point of `command case --omega GRID ... extra
/// --no-plots --backend cpu --quiet --out out` from the first of `grids` (Ω, points) to the
/// second, in bytes; printed with both figures.
fn growth_per_point(
    command: &str,
    case: &str,
    grids: [(&str, usize); 2],
    extra: &[&str],
    out: &str,
) -> f64 {
    let rss = |omega: &str| {
        let mut args = vec![command, case, "--omega", omega];
        args.extend_from_slice(extra);
        args.extend_from_slice(&["--no-plots", "--backend", "cpu", "--quiet", "--out", out]);
        peak_rss_kb(&args)
    };
    let [(small_grid, n_small), (large_grid, n_large)] = grids;
    let (small, large) = (rss(small_grid), rss(large_grid));
    let per_point = (large - small) as f64 * 1024.0 / (n_large - n_small) as f64;
    eprintln!(
        "{command} {case} {extra:?}: {small} kB at {n_small} points, {large} kB at {n_large}: {per_point:.0} B per point"
    );
    per_point
}

/// Memory stays bounded: a grid ten times longer raises the peak RSS by far less than the
/// points would take held whole. The whole-grid paths kept about 7 kB (harmonics, table 1)
/// and 1.2 kB (sweep without plots or stability) per added point; the streamed ones keep a
/// chunk or a window plus tens of bytes per point (harmonics: the coarse solutions and a few
/// flags and indices, about 150 B; sweep: omega, d2_rms and the branch, about 100 B). The
/// bounds, 1 kB and 600 B per added point, lie between the two with margin either way for the
/// allocator's and the thread pools' noise. (A case with hysteresis also keeps its alternate
/// solutions, which grow with the multi-valued part of the grid: table 1 has none.) The
/// segments strategy, a driveline sweep and an arclength sweep follow, each with its own
/// figures below.
#[test]
fn streamed_runs_do_not_grow_with_the_grid() {
    let out = tmp("rss");
    let o = out.to_str().unwrap();
    // Without the heat map: the figure is drawn from the staged harmonics.csv read back whole
    // (up to `MAX_FIGURE_ROWS` rows, about 1.1 kB a row measured here), a bound of its own;
    // what streams is the map's rows.
    let fine = [("0.12:1.0:0.0002", 4_401), ("0.12:1.0:0.00002", 44_001)];
    let per_point = growth_per_point("harmonics", "cases/table1.toml", fine, &[], o);
    assert!(per_point < 1024.0, "{per_point:.0} B per added point");
    let grids = [("0.12:1.0:0.0004", 2_201), ("0.12:1.0:0.00004", 22_001)];
    let no_stability = ["--no-stability"];
    let per_point = growth_per_point("sweep", "cases/table1.toml", grids, &no_stability, o);
    assert!(per_point < 600.0, "{per_point:.0} B per added point");
    // `--strategy segments` at nh = 32 (so that a held point weighs more than a streamed
    // row): the whole-result path kept every point until the end, about 735 B per added point
    // measured; the streamed one keeps each segment's first points and, per point, the row's
    // omega, d2_rms and branch and the 8-byte offset of the point in its segment's scratch
    // file (measured: about 135 B). The bound, 400 B, lies between the two with a factor of
    // about two either way for the allocator's and the thread pool's noise.
    let segments = [
        "--harmonics",
        "32",
        "--strategy",
        "segments",
        "--no-stability",
    ];
    let per_point = growth_per_point("sweep", "cases/table1.toml", grids, &segments, o);
    assert!(per_point < 400.0, "{per_point:.0} B per added point");
    // A driveline (the paper's network as a driveline case): the whole-sweep path kept about
    // 1.3 kB per added point (every solution, row and element summary); the streamed one
    // keeps its counts only without plots (measured: about 10 B). The same 600 B bound lies
    // between the two.
    let per_point = growth_per_point(
        "sweep",
        "cases/driveline-paper.toml",
        grids,
        &no_stability,
        o,
    );
    assert!(per_point < 600.0, "{per_point:.0} B per added point");
    // An arclength sweep (a Duffing oscillator through its two folds, the curve's density set
    // by --ds-max): the held curve kept about 2.2 kB per added point (its coefficients,
    // tangent, slopes and multipliers, then its rows); the streamed one keeps the figure
    // columns without plots (omega, the branch, d2_rms, s: about 110 B measured), its
    // points on disk until they are written. The same 600 B bound lies between the two.
    let case = duffing_case(
        &out,
        "harmonics = 5\nsamples = 64\nomega = \"0.5:2.0:0.0003\"\n",
    );
    let curve_out = out.join("curve");
    let arclength = |ds_max: &str| {
        let o = peak_rss_kb(&[
            "sweep",
            case.to_str().unwrap(),
            "--continuation",
            "arclength",
            "--ds-max",
            ds_max,
            "--max-steps",
            "100000",
            "--no-plots",
            "--backend",
            "cpu",
            "--quiet",
            "--out",
            curve_out.to_str().unwrap(),
        ]);
        let rows = std::fs::read_to_string(curve_out.join("sweep.csv"))
            .unwrap()
            .lines()
            .count()
            - 1;
        (o, rows)
    };
    let ((small, n_small), (large, n_large)) = (arclength("0.002"), arclength("0.0002"));
    assert!(n_large > 5 * n_small, "{n_small} and {n_large} points");
    let per_point = (large - small) as f64 * 1024.0 / (n_large - n_small) as f64;
    eprintln!(
        "arclength: {small} kB at {n_small} points, {large} kB at {n_large}: {per_point:.0} B per point"
    );
    assert!(per_point < 600.0, "{per_point:.0} B per added point");
    std::fs::remove_dir_all(&out).unwrap();
}
