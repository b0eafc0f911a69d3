//! `stickslip atlas merge OUT SHARD_DIR...`: the shards of one atlas (`atlas --shard K/N`) into
//! the folder the unsharded run would have written, byte for byte (atlas.json apart from its
//! `timings`).
//!
//! Before anything is written every shard is checked: it is a finished shard folder (an
//! atlas.json with a `shard` block and every file of its set, each `.npy` of the size its
//! header and lanes make); all have one fingerprint (the atlas's parameters, settings, grid
//! and the binary that made them) and one shard count; and together they hold every shard
//! exactly once. A failed check names the folders and the lanes that are missing, duplicated
//! or foreign, and nothing is written (exit code 2).
//!
//! Then it streams: shard K holds the atlas's lanes K-1, K-1+N, ... in order (see
//! [`crate::sweep::atlas::Shard`]), so lane `l` of the merged files is the next lane of shard
//! `l % N`: its Ω rows of atlas.csv and its Ω values of every `.npy`, copied in turn from one
//! open reader per shard. Memory is a buffer per shard, whatever the atlas's size. The files go
//! into the output folder's staging and are committed as one set ([`OutDir`]).

use crate::error::{Error, InvalidInput, Result};
use crate::eval::BackendInfo;
use crate::params::{HbmSettings, OmegaRange, Params};
use crate::results::atlas_files::{
    atlas_fingerprint, axes_json, csv_header, differences, npy_fields, write_axes, AtlasJson,
    CellCounts, ProgressFile, RunRecord, PROGRESS,
};
use crate::results::npy;
use crate::results::outdir::{read_set, OutDir};
use crate::results::write::write_json;
use crate::sweep::atlas::{AtlasConfig, AtlasTimings, Shard, Vary};
use crate::sweep::grid::Direction;
use serde::Deserialize;
use std::fs::File;
use std::io::{BufRead, BufReader, BufWriter, Read, Write};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// What `atlas merge` did.
#[derive(Debug, Clone, PartialEq)]
pub struct MergeSummary {
    /// Shards merged.
    pub shards: usize,
    /// Lanes and cells of the merged atlas.
    pub lanes: usize,
    /// Cells: lanes × Ω points.
    pub cells: usize,
    /// Of which converged.
    pub converged: usize,
    /// Bytes written.
    pub bytes: u64,
    /// Seconds, checks included.
    pub seconds: f64,
}

/// The parts of a shard's atlas.json the merge reads.
#[derive(Debug, Deserialize)]
struct ShardJson {
    files: Vec<String>,
    counts: CellCounts,
    timings: serde_json::Value,
    fingerprint: serde_json::Value,
    shard: Option<ShardBlock>,
}

#[derive(Debug, Deserialize)]
struct ShardBlock {
    index: usize,
    count: usize,
    lanes: usize,
}

/// One checked shard folder.
struct ShardDir {
    dir: PathBuf,
    json: ShardJson,
    shard: Shard,
    lanes: usize,
}

fn refuse(value: impl std::fmt::Display, allowed: impl Into<String>) -> Error {
    InvalidInput::new("shards", value, allowed).into()
}

/// The lanes of shard `sh` of an atlas of `total` lanes, for a message: "2, 6, 10, ... (25
/// lanes)".
fn lane_list(sh: Shard, total: usize) -> String {
    let n = sh.lanes(total);
    let shown: Vec<String> = (0..n.min(4)).map(|j| sh.lane(j).to_string()).collect();
    let more = if n > 4 { ", ..." } else { "" };
    format!("{}{more} ({n} lanes)", shown.join(", "))
}

/// Reads and checks one shard folder's atlas.json (not yet against the others).
fn read_shard(dir: &Path) -> Result<ShardDir> {
    if !dir.is_dir() {
        return Err(refuse(
            dir.display(),
            "shard folders written by `stickslip atlas --shard K/N --out DIR` (this one does not exist)",
        ));
    }
    let json_path = dir.join("atlas.json");
    let progress = dir.join(PROGRESS);
    if progress.exists() || !json_path.exists() {
        let how = std::fs::read_to_string(&progress)
            .ok()
            .and_then(|t| serde_json::from_str::<ProgressFile>(&t).ok())
            .map(|p| {
                let shard = p
                    .fingerprint
                    .get("shard")
                    .and_then(|s| serde_json::from_value::<Shard>(s.clone()).ok());
                match shard {
                    Some(sh) => format!(
                        "shard {} is incomplete: {} of its lanes written (finish it: the same command with --resume)",
                        sh.label(),
                        p.tally.lanes_written
                    ),
                    None => format!(
                        "an unsharded atlas is incomplete there: {} lanes written",
                        p.tally.lanes_written
                    ),
                }
            })
            .unwrap_or_else(|| "it holds no atlas.json".to_string());
        return Err(refuse(
            dir.display(),
            format!("finished shard folders; {how}"),
        ));
    }
    let text = std::fs::read_to_string(&json_path).map_err(|e| Error::io(&json_path, e))?;
    let json: ShardJson = serde_json::from_str(&text).map_err(|e| Error::ResultFile {
        path: json_path.display().to_string(),
        message: format!("not an atlas.json of this version ({e})"),
    })?;
    let Some(block) = &json.shard else {
        return Err(refuse(
            dir.display(),
            "shard folders (this one holds a whole atlas, made without --shard)",
        ));
    };
    let shard = Shard {
        index: block.index,
        count: block.count,
    };
    let lanes = block.lanes;
    // Every file of the set, there.
    let set = read_set(dir);
    for f in &json.files {
        if !set.contains(f) || !dir.join(f).is_file() {
            return Err(refuse(
                dir.display(),
                format!("complete shard folders; shard {} lacks {f}", shard.label()),
            ));
        }
    }
    Ok(ShardDir {
        dir: dir.to_path_buf(),
        json,
        shard,
        lanes,
    })
}

/// The atlas a fingerprint describes (the whole atlas, unsharded, into `out`).
fn config_of(fingerprint: &serde_json::Value, out: &Path) -> Result<AtlasConfig> {
    fn field<T: for<'de> Deserialize<'de>>(fp: &serde_json::Value, key: &str) -> Result<T> {
        serde_json::from_value(fp.get(key).cloned().unwrap_or_default()).map_err(|e| {
            Error::ResultFile {
                path: "atlas.json".into(),
                message: format!("the fingerprint's `{key}` does not read ({e})"),
            }
        })
    }
    let params: Params = field(fingerprint, "params")?;
    let settings: HbmSettings = field(fingerprint, "settings")?;
    let omega: OmegaRange = field(fingerprint, "omega")?;
    let direction: Direction = field(fingerprint, "direction")?;
    let vary: Vec<Vary> = field(fingerprint, "vary")?;
    let stability: bool = field(fingerprint, "stability")?;
    let group_lanes: usize = field(fingerprint, "group_lanes")?;
    let mut cfg = AtlasConfig::new(params, settings, omega, direction, vary, out.to_path_buf());
    cfg.stability = stability;
    cfg.group_lanes = Some(group_lanes);
    Ok(cfg)
}

/// Checks every shard against the first and the coverage of the grid; returns the shards in
/// shard order and the atlas they make.
fn check_shards(dirs: &[PathBuf], out: &Path) -> Result<(Vec<ShardDir>, AtlasConfig)> {
    if dirs.is_empty() {
        return Err(refuse("none", "at least one shard folder"));
    }
    let shards: Vec<ShardDir> = dirs.iter().map(|d| read_shard(d)).collect::<Result<_>>()?;
    let first = &shards[0];
    for s in &shards[1..] {
        if s.json.fingerprint != first.json.fingerprint {
            let mut d = Vec::new();
            differences(&first.json.fingerprint, &s.json.fingerprint, "", &mut d);
            return Err(refuse(
                s.dir.display(),
                format!(
                    "shards of one atlas: {} and {} differ in {}",
                    first.dir.display(),
                    s.dir.display(),
                    d.join(", ")
                ),
            ));
        }
        if s.shard.count != first.shard.count {
            return Err(refuse(
                s.dir.display(),
                format!(
                    "shards of one split: {} is shard {} but {} is shard {}",
                    first.dir.display(),
                    first.shard.label(),
                    s.dir.display(),
                    s.shard.label()
                ),
            ));
        }
    }
    let cfg = config_of(&first.json.fingerprint, out)?;
    // This binary must make the same atlas of these settings (the columns and their order);
    // which build made the shards does not matter to copying them.
    let mut mine = atlas_fingerprint(&cfg);
    let mut theirs = first.json.fingerprint.clone();
    mine["binary"] = serde_json::Value::Null;
    theirs["binary"] = serde_json::Value::Null;
    if mine != theirs {
        let mut d = Vec::new();
        differences(&theirs, &mine, "", &mut d);
        return Err(refuse(
            first.dir.display(),
            format!(
                "shards this version of stickslip ({}) writes; these differ in {}",
                env!("CARGO_PKG_VERSION"),
                d.join(", ")
            ),
        ));
    }
    let total = cfg.lane_count();
    let count = first.shard.count;
    let mut by_index: Vec<Option<usize>> = vec![None; count];
    for (i, s) in shards.iter().enumerate() {
        let k = s.shard.index;
        if k == 0 || k > count || s.lanes != s.shard.lanes(total) {
            return Err(refuse(
                s.dir.display(),
                format!("a shard K/{count} of {total} lanes (its atlas.json does not add up)"),
            ));
        }
        if let Some(j) = by_index[k - 1] {
            return Err(refuse(
                s.dir.display(),
                format!(
                    "each shard once: shard {} is in both {} and {}, so its lanes {} would be duplicated",
                    s.shard.label(),
                    shards[j].dir.display(),
                    s.dir.display(),
                    lane_list(s.shard, total)
                ),
            ));
        }
        by_index[k - 1] = Some(i);
    }
    let missing: Vec<String> = by_index
        .iter()
        .enumerate()
        .filter(|(_, s)| s.is_none())
        .map(|(k, _)| {
            let sh = Shard {
                index: k + 1,
                count,
            };
            format!("shard {} (lanes {})", sh.label(), lane_list(sh, total))
        })
        .collect();
    if !missing.is_empty() {
        return Err(refuse(
            format!("{} of {count} shards", shards.len()),
            format!(
                "every shard of the split, once; missing: {}",
                missing.join("; ")
            ),
        ));
    }
    let mut ordered: Vec<Option<ShardDir>> = shards.into_iter().map(Some).collect();
    let sorted = by_index
        .iter()
        .map(|i| {
            ordered[i.expect("every shard is there")]
                .take()
                .expect("once")
        })
        .collect();
    Ok((sorted, cfg))
}

/// The header length of an NPY file, and checks its dtype, shape and size.
fn npy_data_start(path: &Path, dtype: npy::Dtype, shape: &[usize]) -> Result<u64> {
    let mut f = File::open(path).map_err(|e| Error::io(path, e))?;
    let mut pre = [0u8; 10];
    f.read_exact(&mut pre).map_err(|e| Error::io(path, e))?;
    let header_len = 10 + u16::from_le_bytes([pre[8], pre[9]]) as u64;
    let expected = npy::header(dtype, shape);
    let mut head = vec![0u8; header_len as usize];
    let mut whole = File::open(path).map_err(|e| Error::io(path, e))?;
    whole
        .read_exact(&mut head)
        .map_err(|e| Error::io(path, e))?;
    let size = whole.metadata().map_err(|e| Error::io(path, e))?.len();
    let data = shape.iter().product::<usize>() as u64 * dtype.size() as u64;
    if head != expected || size != header_len + data {
        return Err(refuse(
            path.display(),
            format!(
                "a complete shard file: {} bytes of {dtype:?} {shape:?} after its header ({size} bytes found)",
                data
            ),
        ));
    }
    Ok(header_len)
}

/// Merges the shard folders `dirs` into `out` (see the module documentation).
pub fn merge_atlas(out: &Path, dirs: &[PathBuf]) -> Result<MergeSummary> {
    merge_atlas_with(out, dirs, &mut |_, _, _| Ok(()))
}

/// [`merge_atlas`], with `before_commit` adding files (a figure) to the merged set, as
/// [`crate::results::atlas_files::write_atlas_with`] does to the unsharded one.
pub fn merge_atlas_with(
    out: &Path,
    dirs: &[PathBuf],
    before_commit: &mut crate::results::atlas_files::BeforeCommit,
) -> Result<MergeSummary> {
    let t0 = Instant::now();
    let (shards, cfg) = check_shards(dirs, out)?;
    // OUT must not be (or lie inside) a shard it reads: the commit would replace the shard.
    let out_abs = crate::results::outdir::normalise(
        &std::env::current_dir().map_or(out.to_path_buf(), |c| c.join(out)),
    );
    for s in &shards {
        let shard_abs = s.dir.canonicalize().map_err(|e| Error::io(&s.dir, e))?;
        let out_real = out_abs.canonicalize().unwrap_or_else(|_| out_abs.clone());
        if out_real.starts_with(&shard_abs) {
            return Err(InvalidInput::new(
                "out",
                out.display(),
                format!(
                    "a folder outside the shard folders ({} is shard {})",
                    s.dir.display(),
                    s.shard.label()
                ),
            )
            .into());
        }
    }
    let n_omega = cfg.omega.points().len();
    let total = cfg.lane_count();
    let count = shards.len();
    let fields = npy_fields(&cfg);
    let header = {
        let mut h = csv_header(&cfg).join(",");
        h.push('\n');
        h
    };
    // Every .npy of every shard is whole before any output (the CSV is counted as it streams).
    let mut starts: Vec<Vec<u64>> = Vec::with_capacity(count);
    let mut bytes: u64 = 0;
    for s in &shards {
        let mut st = Vec::with_capacity(fields.len());
        for (name, dtype) in &fields {
            let path = s.dir.join(format!("{name}.npy"));
            st.push(npy_data_start(&path, *dtype, &[s.lanes, n_omega])?);
            bytes += path.metadata().map_err(|e| Error::io(&path, e))?.len();
        }
        let csv = s.dir.join("atlas.csv");
        bytes += csv.metadata().map_err(|e| Error::io(&csv, e))?.len();
        starts.push(st);
    }
    crate::results::budget::check(
        &format!("merging an atlas of {} cells", total * n_omega),
        (count as u64) * (1 << 17),
        bytes,
        out,
    )?;
    let dir = OutDir::open(out)?;
    let staging = dir.staging().to_path_buf();
    let mut written = 0u64;

    // atlas.csv: each shard's header, then its lanes' rows in turn.
    {
        let target = staging.join("atlas.csv");
        let mut w = BufWriter::with_capacity(
            1 << 20,
            File::create(&target).map_err(|e| Error::io(&target, e))?,
        );
        let mut readers: Vec<(PathBuf, BufReader<File>)> = Vec::with_capacity(count);
        let mut line = Vec::with_capacity(4096);
        for s in &shards {
            let p = s.dir.join("atlas.csv");
            let mut r =
                BufReader::with_capacity(1 << 16, File::open(&p).map_err(|e| Error::io(&p, e))?);
            line.clear();
            r.read_until(b'\n', &mut line)
                .map_err(|e| Error::io(&p, e))?;
            if line != header.as_bytes() {
                return Err(refuse(
                    p.display(),
                    "the atlas.csv header of these settings",
                ));
            }
            readers.push((p, r));
        }
        w.write_all(header.as_bytes())
            .map_err(|e| Error::io(&target, e))?;
        written += header.len() as u64;
        for lane in 0..total {
            let (p, r) = &mut readers[lane % count];
            let p = &*p;
            for _ in 0..n_omega {
                line.clear();
                let n = r
                    .read_until(b'\n', &mut line)
                    .map_err(|e| Error::io(p, e))?;
                if n == 0 || line.last() != Some(&b'\n') {
                    return Err(refuse(p.display(), format!("a complete shard atlas.csv ({} rows per lane); it ends before atlas lane {lane}", n_omega)));
                }
                w.write_all(&line).map_err(|e| Error::io(&target, e))?;
                written += n as u64;
            }
        }
        for (p, r) in &mut readers {
            let p = &*p;
            line.clear();
            if r.read_until(b'\n', &mut line)
                .map_err(|e| Error::io(p, e))?
                != 0
            {
                return Err(refuse(
                    p.display(),
                    "a shard atlas.csv of exactly its lanes' rows (it has more)",
                ));
            }
        }
        w.flush().map_err(|e| Error::io(&target, e))?;
    }

    // Every .npy: the whole grid's header, then each lane's Ω values from its shard in turn.
    let shape = cfg.grid_shape();
    for (k, (name, dtype)) in fields.iter().enumerate() {
        let target = staging.join(format!("{name}.npy"));
        let mut w = BufWriter::with_capacity(
            1 << 20,
            File::create(&target).map_err(|e| Error::io(&target, e))?,
        );
        let head = npy::header(*dtype, &shape);
        w.write_all(&head).map_err(|e| Error::io(&target, e))?;
        written += head.len() as u64;
        let mut readers: Vec<(PathBuf, BufReader<File>)> = Vec::with_capacity(count);
        for (s, st) in shards.iter().zip(&starts) {
            let p = s.dir.join(format!("{name}.npy"));
            let mut f = File::open(&p).map_err(|e| Error::io(&p, e))?;
            std::io::Seek::seek(&mut f, std::io::SeekFrom::Start(st[k]))
                .map_err(|e| Error::io(&p, e))?;
            readers.push((p, BufReader::with_capacity(1 << 16, f)));
        }
        let mut buf = vec![0u8; n_omega * dtype.size()];
        for lane in 0..total {
            let (p, r) = &mut readers[lane % count];
            let p = &*p;
            r.read_exact(&mut buf).map_err(|e| Error::io(p, e))?;
            w.write_all(&buf).map_err(|e| Error::io(&target, e))?;
            written += buf.len() as u64;
        }
        w.flush().map_err(|e| Error::io(&target, e))?;
    }

    write_axes(&staging, &cfg)?;
    // atlas.json: the unsharded run's, with the counts summed and the shards' timings.
    let mut counts = CellCounts::default();
    let mut seconds = AtlasTimings::default();
    let mut work = serde_json::json!({ "shards": count, "lane_groups": 0, "lanes_resumed": 0, "batches": 0, "newton": { "points": 0, "evaluations": 0, "factorizations": 0, "reused": 0 } });
    let mut batch_points = 0.0;
    for s in &shards {
        counts.add(&s.json.counts);
        let t = &s.json.timings;
        let sec = |k: &str| t.get(k).and_then(|v| v.as_f64()).unwrap_or(0.0);
        seconds.solve_s += sec("solve_s");
        seconds.columns_s += sec("columns_s");
        seconds.write_s += sec("write_s");
        seconds.total_s += sec("total_s");
        let wk = &t["work"];
        let n = |v: &serde_json::Value| v.as_u64().unwrap_or(0);
        work["lane_groups"] = (n(&work["lane_groups"]) + n(&wk["lane_groups"])).into();
        work["batches"] = (n(&work["batches"]) + n(&wk["batches"])).into();
        work["lanes_resumed"] = (n(&work["lanes_resumed"]) + n(&wk["lanes_resumed"])).into();
        batch_points += wk["mean_batch"].as_f64().unwrap_or(0.0) * n(&wk["batches"]) as f64;
        for key in ["points", "evaluations", "factorizations", "reused"] {
            work["newton"][key] = (n(&work["newton"][key]) + n(&wk["newton"][key])).into();
        }
    }
    // Every distinct backend that ran a shard (CPU models, thread counts, GPUs).
    let mut backends: Vec<BackendInfo> = Vec::new();
    for s in &shards {
        let b: BackendInfo =
            serde_json::from_value(s.json.timings["backend"].clone()).map_err(|e| {
                Error::ResultFile {
                    path: s.dir.join("atlas.json").display().to_string(),
                    message: format!("timings.backend does not read ({e})"),
                }
            })?;
        if !backends.contains(&b) {
            backends.push(b);
        }
    }
    work["backends"] = serde_json::to_value(&backends).expect("plain data");
    let batches = work["batches"].as_u64().unwrap_or(0);
    work["mean_batch"] = if batches > 0 {
        batch_points / batches as f64
    } else {
        0.0
    }
    .into();
    work["merge_s"] = t0.elapsed().as_secs_f64().into();
    let first = &shards[0];
    write_json(
        &staging.join("atlas.json"),
        &AtlasJson {
            version: env!("CARGO_PKG_VERSION"),
            axes: axes_json(&cfg),
            params: &cfg.params,
            settings: &cfg.settings,
            direction: cfg.direction,
            files: first.json.files.clone(),
            counts: counts.clone(),
            timings: RunRecord {
                seconds: &seconds,
                backend: backends[0].clone(),
                work,
            },
            fingerprint: first.json.fingerprint.clone(),
            shard: None,
        },
    )?;
    before_commit(&staging, &staging.join("atlas.csv"), &cfg)?;
    dir.commit(&[])?;
    Ok(MergeSummary {
        shards: count,
        lanes: total,
        cells: counts.cells,
        converged: counts.converged,
        bytes: written,
        seconds: t0.elapsed().as_secs_f64(),
    })
}
