//! The files of `stickslip atlas`, written as the atlas runs ([`AtlasFiles`], an
//! [`AtlasSink`]).
//!
//! Output streams to disk group by group, so memory stays bounded whatever the atlas size:
//! `atlas.csv` (long format) and one `.npy` grid per column grow as hidden partial files in the
//! (locked) output folder, and a progress file records how many lanes are durable and the byte
//! length and checksum of every partial file. At the end the axes and `atlas.json` go into the
//! run's staging folder and one commit ([`OutDir::commit_with`]) renames the partial files over
//! their targets and removes the progress file: after a kill the folder holds the old set or
//! the new one, and the partial files stay valid for `resume` until the commit.
//!
//! `resume` verifies every partial file against its recorded length and checksum (a file that
//! is shorter or differs is refused, never padded), cuts off what was written after the last
//! durable group and goes on with the next group.

use crate::error::{Error, InvalidInput, Result};
use crate::eval::BackendInfo;
use crate::params::{HbmSettings, Params};
use crate::results::driveline::{ElementSummary, NetworkPeriod};
use crate::results::npy::{self, Dtype};
use crate::results::outdir::OutDir;
use crate::results::summary::SummaryWorkspace;
use crate::results::write::{num, result_columns, result_numbers, temp_path, write_json};
use crate::solver::Solver;
use crate::sweep::atlas::{
    run_atlas, AtlasConfig, AtlasCounts, AtlasOutcome, AtlasProgress, AtlasSink, AtlasTally,
    AtlasTimings, LaneGroup, StoreTimes,
};
use crate::sweep::grid::Direction;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::fs::{File, OpenOptions};
use std::io::{BufWriter, Read, Seek, SeekFrom, Write};
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};

/// Runs the atlas of `cfg` into its folder `cfg.out_dir` (resuming where `cfg.resume`).
pub fn write_atlas(
    solver: &mut Solver,
    cfg: &AtlasConfig,
    observer: &mut dyn FnMut(AtlasProgress) -> ControlFlow<()>,
) -> Result<AtlasOutcome> {
    write_atlas_with(solver, cfg, &mut |_, _, _| Ok(()), observer)
}

/// [`write_atlas`], with `before_commit` adding files (a figure) to the set before it is
/// committed.
pub fn write_atlas_with(
    solver: &mut Solver,
    cfg: &AtlasConfig,
    before_commit: &mut BeforeCommit,
    observer: &mut dyn FnMut(AtlasProgress) -> ControlFlow<()>,
) -> Result<AtlasOutcome> {
    cfg.validate()?;
    let out = OutDir::open(&cfg.out_dir)?;
    let mut files = AtlasFiles::new(cfg, out);
    if cfg.resume {
        if let Some(outcome) = files.complete()? {
            return Ok(outcome);
        }
    }
    // The files grow to their whole size; one group at a time is in memory.
    let n_omega = cfg.omega.points().len() as u64;
    let cells = cfg.run_lanes() as u64 * n_omega;
    crate::results::budget::check(
        &format!("an atlas of {cells} cells"),
        cfg.lanes_per_group() as u64
            * n_omega
            * crate::results::budget::point_memory(&cfg.settings),
        disk_estimate(cfg).saturating_sub(files.partial_bytes()),
        &cfg.out_dir,
    )?;
    let outcome = run_atlas(solver, cfg, &mut files, observer)?;
    if matches!(outcome, AtlasOutcome::Finished { .. }) {
        files.commit(before_commit)?;
    }
    Ok(outcome)
}

/// atlas.json.
#[derive(Debug, Serialize)]
pub(crate) struct AtlasJson<'a> {
    pub(crate) version: &'static str,
    pub(crate) axes: serde_json::Value,
    pub(crate) params: &'a Params,
    pub(crate) settings: &'a HbmSettings,
    pub(crate) direction: Direction,
    pub(crate) files: Vec<String>,
    /// The atlas's own counts (the same however it was grouped, sharded or resumed).
    pub(crate) counts: CellCounts,
    /// What this run took: seconds, the backend that ran it, and the batched work (which
    /// depend on the machine, the grouping, the shards and a resume).
    pub(crate) timings: RunRecord<'a>,
    /// What `resume` and `atlas merge` compare to know an atlas (or shard) is this one.
    pub(crate) fingerprint: serde_json::Value,
    /// The shard this folder holds (`null`: the whole atlas).
    pub(crate) shard: Option<serde_json::Value>,
}

/// atlas.json's `counts`: sums over lanes, so a merged atlas has those of the unsharded one.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct CellCounts {
    /// Cells: lanes × Ω points.
    pub cells: usize,
    /// Cells whose Newton solve converged.
    pub converged: usize,
    /// Cells kept with converged = false.
    pub failed: usize,
    /// Lanes.
    pub lanes: usize,
    /// Steps that needed a subdivided Ω step.
    pub subdivided: usize,
    /// Cells where a lane had to start afresh.
    pub robust_starts: usize,
    /// Steps solved afresh after continuation failed (folds, jumps).
    pub restarts: usize,
}

impl CellCounts {
    fn of(c: &AtlasCounts) -> CellCounts {
        CellCounts {
            cells: c.cells,
            converged: c.converged,
            failed: c.failed,
            lanes: c.lanes,
            subdivided: c.subdivided,
            robust_starts: c.robust_starts,
            restarts: c.restarts,
        }
    }

    /// Adds another shard's counts.
    pub fn add(&mut self, o: &CellCounts) {
        self.cells += o.cells;
        self.converged += o.converged;
        self.failed += o.failed;
        self.lanes += o.lanes;
        self.subdivided += o.subdivided;
        self.robust_starts += o.robust_starts;
        self.restarts += o.restarts;
    }
}

/// atlas.json's `timings`.
#[derive(Debug, Serialize)]
pub(crate) struct RunRecord<'a> {
    #[serde(flatten)]
    pub(crate) seconds: &'a AtlasTimings,
    /// What ran it (a merged atlas: the first shard's; `backends` lists every one).
    pub(crate) backend: BackendInfo,
    /// Groups, batches and Newton work of this run.
    pub(crate) work: serde_json::Value,
}

/// The progress file beside the partial outputs.
#[derive(Debug, Serialize, Deserialize)]
pub(crate) struct ProgressFile {
    pub(crate) fingerprint: serde_json::Value,
    /// Byte length of each partial file after `tally.lanes_written` lanes.
    lengths: BTreeMap<String, u64>,
    /// The FNV-1a checksum of each partial file's first `lengths` bytes.
    checksums: BTreeMap<String, u64>,
    /// Counts so far (summed into the final ones).
    #[serde(flatten)]
    pub(crate) tally: AtlasTally,
}

/// The progress file of a partial atlas (or shard).
pub const PROGRESS: &str = ".atlas.progress.json";

/// One output file that grows while the atlas runs.
struct Partial {
    name: String,
    partial: PathBuf,
    out: BufWriter<File>,
    /// The checksum of everything written so far.
    hash: Fnv,
}

/// FNV-1a (64 bit), streamed: catches a partial file changed or cut behind the atlas's back
/// (it is no defence against tampering, only against accidents).
#[derive(Debug, Clone, Copy)]
struct Fnv(u64);

impl Fnv {
    fn new() -> Fnv {
        Fnv(0xcbf2_9ce4_8422_2325)
    }

    fn add(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 ^= b as u64;
            self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
}

impl Partial {
    /// The partial file's name: `.NAME.partial`.
    fn file_name(name: &str) -> String {
        format!(".{name}.partial")
    }

    fn create(dir: &Path, name: &str, head: &[u8]) -> Result<Partial> {
        let partial = dir.join(Partial::file_name(name));
        let f = File::create(&partial).map_err(|e| Error::io(&partial, e))?;
        let mut p = Partial {
            name: name.to_string(),
            partial,
            out: BufWriter::with_capacity(1 << 16, f),
            hash: Fnv::new(),
        };
        p.write(head)?;
        Ok(p)
    }

    fn write(&mut self, bytes: &[u8]) -> Result<()> {
        self.hash.add(bytes);
        self.out
            .write_all(bytes)
            .map_err(|e| Error::io(&self.partial, e))
    }

    /// Opens a partial file, checks that its first `len` bytes are there with the checksum
    /// `sum`, and cuts off what follows (written after the last durable group). Errs with
    /// [`Error::Invalid`] (field `resume`) where they are not: the file is never padded.
    fn reopen(dir: &Path, name: &str, len: u64, sum: u64) -> Result<Partial> {
        let partial = dir.join(Partial::file_name(name));
        let mut f = OpenOptions::new()
            .read(true)
            .write(true)
            .open(&partial)
            .map_err(|e| Error::io(&partial, e))?;
        let have = f.metadata().map_err(|e| Error::io(&partial, e))?.len();
        let refuse = |why: String| -> Error {
            InvalidInput::new(
                "resume",
                dir.display(),
                format!(
                    "a partial atlas whose files match the lengths and checksums its progress file records; {why} (run without --resume to start afresh)"
                ),
            )
            .into()
        };
        if have < len {
            return Err(refuse(format!(
                "{} is {have} bytes, {len} recorded",
                partial.display()
            )));
        }
        let mut hash = Fnv::new();
        let mut buf = vec![0u8; 1 << 20];
        let mut left = len;
        while left > 0 {
            let k = left.min(buf.len() as u64) as usize;
            f.read_exact(&mut buf[..k])
                .map_err(|e| Error::io(&partial, e))?;
            hash.add(&buf[..k]);
            left -= k as u64;
        }
        if hash.0 != sum {
            return Err(refuse(format!(
                "the first {len} bytes of {} do not have the recorded checksum",
                partial.display()
            )));
        }
        // Only ever shorter: what follows `len` was never recorded as durable.
        f.set_len(len).map_err(|e| Error::io(&partial, e))?;
        f.seek(SeekFrom::End(0))
            .map_err(|e| Error::io(&partial, e))?;
        Ok(Partial {
            name: name.to_string(),
            partial,
            out: BufWriter::with_capacity(1 << 16, f),
            hash,
        })
    }

    /// Flushes and syncs; returns the durable length.
    fn sync(&mut self) -> Result<u64> {
        self.out.flush().map_err(|e| Error::io(&self.partial, e))?;
        let f = self.out.get_ref();
        f.sync_data().map_err(|e| Error::io(&self.partial, e))?;
        let len = f.metadata().map_err(|e| Error::io(&self.partial, e))?.len();
        Ok(len)
    }

    /// Flushes and syncs for the commit; returns the (from, to) rename of the commit.
    fn finish(mut self) -> Result<(String, String)> {
        self.sync()?;
        Ok((Partial::file_name(&self.name), self.name))
    }

    /// Flushes what is buffered; returns the length written so far.
    fn flush(&mut self) -> Result<u64> {
        self.out.flush().map_err(|e| Error::io(&self.partial, e))?;
        let f = self.out.get_ref();
        Ok(f.metadata().map_err(|e| Error::io(&self.partial, e))?.len())
    }
}

/// The .npy grid of each column: `converged.npy`, `iterations.npy`, the result columns, then
/// the stability columns.
pub fn npy_fields(cfg: &AtlasConfig) -> Vec<(String, Dtype)> {
    let mut f = vec![
        ("converged".to_string(), Dtype::Bool),
        ("iterations".to_string(), Dtype::U32),
    ];
    f.extend(cell_columns(cfg).into_iter().map(|c| (c, Dtype::F64)));
    f.extend(stability_columns(cfg));
    f
}

/// The shape of the grid files of a run of `cfg`: the axes then Ω, or for a shard [its lanes,
/// Ω].
pub fn file_shape(cfg: &AtlasConfig) -> Vec<usize> {
    match cfg.shard {
        Some(_) => vec![cfg.run_lanes(), cfg.omega.points().len()],
        None => cfg.grid_shape(),
    }
}

/// The result columns of a cell: sweep.csv's (per element for a driveline).
fn cell_columns(cfg: &AtlasConfig) -> Vec<String> {
    match &cfg.params.network {
        Some(net) => ElementSummary::columns(net, cfg.settings.harmonics),
        None => result_columns(cfg.settings.harmonics, cfg.magnification()),
    }
}

/// The atlas.csv header: Ω, the varied parameters (in the order given), converged, iterations,
/// then the sweep.csv result columns (and `stable`, `max_multiplier` with stability).
pub fn csv_header(cfg: &AtlasConfig) -> Vec<String> {
    let mut h = vec!["omega".to_string()];
    h.extend(cfg.vary.iter().map(|v| v.name.clone()));
    h.push("converged".into());
    h.push("iterations".into());
    h.extend(cell_columns(cfg));
    h.extend(stability_columns(cfg).into_iter().map(|(c, _)| c));
    h
}

/// The Floquet columns of a cell where `cfg.stability`: `stable` (1 stable, 0 unstable, -1
/// undecided or not converged; `true`/`false`/`nan` in atlas.csv) and `max_multiplier`.
fn stability_columns(cfg: &AtlasConfig) -> Vec<(String, Dtype)> {
    if cfg.stability {
        vec![
            ("stable".to_string(), Dtype::I8),
            ("max_multiplier".to_string(), Dtype::F64),
        ]
    } else {
        Vec::new()
    }
}

/// What makes an atlas this atlas: the same in every shard of it and in the unsharded run
/// (what `atlas merge` checks the shards against, and writes).
pub fn atlas_fingerprint(cfg: &AtlasConfig) -> serde_json::Value {
    serde_json::json!({
        "version": env!("CARGO_PKG_VERSION"),
        "binary": crate::results::build_id(),
        "params": cfg.params,
        "settings": cfg.settings,
        "omega": cfg.omega,
        "direction": cfg.direction,
        "vary": cfg.vary,
        "stability": cfg.stability,
        "group_lanes": cfg.group_setting(),
        "columns": csv_header(cfg),
    })
}

/// What must match for `resume` to continue a partial atlas: the atlas and the shard.
fn fingerprint(cfg: &AtlasConfig) -> serde_json::Value {
    let mut f = atlas_fingerprint(cfg);
    if let Some(sh) = cfg.shard {
        f["shard"] = serde_json::json!(sh);
    }
    f
}

/// atlas.json's `shard` block: which lanes the folder holds, of which atlas.
fn shard_block(cfg: &AtlasConfig) -> Option<serde_json::Value> {
    cfg.shard.map(|sh| {
        let total = cfg.lane_count();
        serde_json::json!({
            "index": sh.index,
            "count": sh.count,
            "lanes": sh.lanes(total),
            "atlas_lanes": total,
            "layout": format!(
                "this folder's lane j is the atlas's lane {} + j*{} (lanes dealt round-robin); its grids are [lane, omega]", sh.index - 1, sh.count
            ),
        })
    })
}

/// The atlas files in an output folder: an [`AtlasSink`] that streams and can resume.
pub struct AtlasFiles {
    cfg: AtlasConfig,
    /// The locked output folder; taken by the commit at the end.
    out: Option<OutDir>,
    dir: PathBuf,
    staging: PathBuf,
    fields: Vec<(String, Dtype)>,
    files: Vec<Partial>,
    lengths: BTreeMap<String, u64>,
    checksums: BTreeMap<String, u64>,
    fingerprint: serde_json::Value,
    atlas_fingerprint: serde_json::Value,
    progress_path: PathBuf,
    written: Vec<String>,
    moves: Vec<(String, String)>,
}

impl AtlasFiles {
    /// The files of `cfg` in the folder `out` (nothing is touched before [`AtlasSink::open`]).
    pub fn new(cfg: &AtlasConfig, out: OutDir) -> AtlasFiles {
        let dir = out.dir().to_path_buf();
        AtlasFiles {
            cfg: cfg.clone(),
            staging: out.staging().to_path_buf(),
            progress_path: dir.join(PROGRESS),
            dir,
            out: Some(out),
            fields: npy_fields(cfg),
            files: Vec::new(),
            lengths: BTreeMap::new(),
            checksums: BTreeMap::new(),
            fingerprint: fingerprint(cfg),
            atlas_fingerprint: atlas_fingerprint(cfg),
            written: Vec::new(),
            moves: Vec::new(),
        }
    }

    fn progress(&self, tally: &AtlasTally) -> ProgressFile {
        ProgressFile {
            fingerprint: self.fingerprint.clone(),
            lengths: self.lengths.clone(),
            checksums: self.checksums.clone(),
            tally: tally.clone(),
        }
    }

    /// The bytes of the partial files already in the folder (what a resume need not write).
    fn partial_bytes(&self) -> u64 {
        let Ok(entries) = std::fs::read_dir(&self.dir) else {
            return 0;
        };
        entries
            .filter_map(|e| e.ok())
            .filter(|e| e.file_name().to_string_lossy().ends_with(".partial"))
            .filter_map(|e| e.metadata().ok())
            .map(|m| m.len())
            .sum()
    }

    /// Where the folder holds this atlas complete (no partial run, an atlas.json with the
    /// same fingerprint and every file of its set): the outcome that says so.
    fn complete(&self) -> Result<Option<AtlasOutcome>> {
        if self.progress_path.exists() {
            return Ok(None);
        }
        let Ok(text) = std::fs::read_to_string(self.dir.join("atlas.json")) else {
            return Ok(None);
        };
        let Ok(json) = serde_json::from_str::<serde_json::Value>(&text) else {
            return Ok(None);
        };
        let shard = shard_block(&self.cfg).unwrap_or(serde_json::Value::Null);
        if json.get("fingerprint") != Some(&self.atlas_fingerprint)
            || json.get("shard").unwrap_or(&serde_json::Value::Null) != &shard
        {
            return Ok(None);
        }
        let set = crate::results::outdir::read_set(&self.dir);
        if set.is_empty() || !set.iter().all(|f| self.dir.join(f).is_file()) {
            return Ok(None);
        }
        let count = |k: &str| json["counts"][k].as_u64().unwrap_or(0) as usize;
        Ok(Some(AtlasOutcome::Complete {
            cells: count("cells"),
            converged: count("converged"),
        }))
    }
}

/// The paths (`params.tp`, `omega`, ...) where two fingerprints differ.
pub(crate) fn differences(
    a: &serde_json::Value,
    b: &serde_json::Value,
    at: &str,
    out: &mut Vec<String>,
) {
    match (a, b) {
        (serde_json::Value::Object(x), serde_json::Value::Object(y)) => {
            let mut keys: Vec<&String> = x.keys().chain(y.keys()).collect();
            keys.sort();
            keys.dedup();
            for k in keys {
                let path = if at.is_empty() {
                    k.clone()
                } else {
                    format!("{at}.{k}")
                };
                match (x.get(k), y.get(k)) {
                    (Some(u), Some(v)) => differences(u, v, &path, out),
                    _ => out.push(path),
                }
            }
        }
        (u, v) if u != v => out.push(at.to_string()),
        _ => {}
    }
}

impl AtlasSink for AtlasFiles {
    fn open(&mut self, cfg: &AtlasConfig) -> Result<AtlasTally> {
        let dir = self.dir.clone();
        let dir = &dir;
        let shape = file_shape(cfg);
        // Resume where the fingerprint matches and every partial file is there (each is then
        // verified); else start afresh, saying why on stderr.
        let mut names: Vec<String> = vec!["atlas.csv".to_string()];
        names.extend(self.fields.iter().map(|(f, _)| format!("{f}.npy")));
        let previous: Option<ProgressFile> = if cfg.resume {
            let read = std::fs::read_to_string(&self.progress_path)
                .ok()
                .and_then(|s| serde_json::from_str::<ProgressFile>(&s).ok());
            let why_not = match &read {
                None => Some(format!("no partial atlas in {} to resume", dir.display())),
                Some(p) if p.fingerprint != self.fingerprint => {
                    let mut d = Vec::new();
                    differences(&p.fingerprint, &self.fingerprint, "", &mut d);
                    Some(format!(
                        "the partial atlas in {} was made with other settings (differing: {})",
                        dir.display(),
                        d.join(", ")
                    ))
                }
                Some(p) => names
                    .iter()
                    .find(|n| {
                        !(p.lengths.contains_key(*n)
                            && p.checksums.contains_key(*n)
                            && dir.join(Partial::file_name(n)).is_file())
                    })
                    .map(|n| {
                        format!(
                            "the partial atlas in {} lacks {}",
                            dir.display(),
                            Partial::file_name(n)
                        )
                    }),
            };
            match why_not {
                Some(why) => {
                    eprintln!("atlas: note: {why}: starting afresh");
                    None
                }
                None => read,
            }
        } else {
            None
        };
        match previous {
            Some(p) => {
                self.files = names
                    .iter()
                    .map(|n| Partial::reopen(dir, n, p.lengths[n], p.checksums[n]))
                    .collect::<Result<Vec<_>>>()?;
                self.lengths = p.lengths;
                self.checksums = p.checksums;
                Ok(p.tally)
            }
            None => {
                let mut files = Vec::with_capacity(names.len());
                let mut head = csv_header(cfg).join(",");
                head.push('\n');
                files.push(Partial::create(dir, "atlas.csv", head.as_bytes())?);
                for (f, dtype) in &self.fields {
                    files.push(Partial::create(
                        dir,
                        &format!("{f}.npy"),
                        &npy::header(*dtype, &shape),
                    )?);
                }
                // The headers need no sync: the first group's sync covers them.
                let mut lengths = BTreeMap::new();
                let mut checksums = BTreeMap::new();
                for f in &mut files {
                    lengths.insert(f.name.clone(), f.flush()?);
                    checksums.insert(f.name.clone(), f.hash.0);
                }
                self.files = files;
                self.lengths = lengths;
                self.checksums = checksums;
                let tally = AtlasTally::default();
                write_json(&self.progress_path, &self.progress(&tally))?;
                Ok(tally)
            }
        }
    }

    fn store(&mut self, group: &LaneGroup, tally: &AtlasTally) -> Result<StoreTimes> {
        let n_omega = group.omega.len();
        // The result columns of every cell, in parallel (None where not converged).
        let t = std::time::Instant::now();
        let stability = self.cfg.stability;
        let summaries = cell_numbers(&self.cfg, group);
        let columns_s = t.elapsed().as_secs_f64();
        let t = std::time::Instant::now();
        let fields = &self.fields;
        // Rows lane by lane, Ω ascending; the same order in every file. Each lane's text and
        // bytes are formatted in parallel, then written in order.
        let formatted: Vec<(String, Vec<Vec<u8>>)> = group
            .solutions
            .par_iter()
            .enumerate()
            .map(|(lane_no, cells)| {
                let mut values = String::new();
                for &v in &group.values[lane_no] {
                    values.push(',');
                    values.push_str(&num(v));
                }
                let mut csv = String::with_capacity(n_omega * 24 * (fields.len() + 2));
                let mut bytes: Vec<Vec<u8>> = fields
                    .iter()
                    .map(|(_, d)| Vec::with_capacity(n_omega * d.size()))
                    .collect();
                for (i, (&w, cell)) in group.omega.iter().zip(cells.iter()).enumerate() {
                    let sol = cell.as_ref().expect("every cell of a lane is solved");
                    let summary = &summaries[lane_no * n_omega + i];
                    let conv = summary.is_some();
                    let numbers = match summary {
                        Some(s) => s.clone(),
                        None => {
                            let mut v = vec![f64::NAN; fields.len() - 2];
                            if stability {
                                // Not converged: no verdict.
                                let k = v.len() - 2;
                                v[k] = -1.0;
                            }
                            v
                        }
                    };
                    push_num(&mut csv, w);
                    csv.push_str(&values);
                    csv.push_str(if conv { ",true," } else { ",false," });
                    let _ = write!(csv, "{}", sol.iterations);
                    let n_numbers = numbers.len();
                    for (k, &x) in numbers.iter().enumerate() {
                        csv.push(',');
                        if stability && k == n_numbers - 2 {
                            csv.push_str(match x as i8 {
                                1 => "true",
                                0 => "false",
                                _ => "nan",
                            });
                        } else {
                            push_num(&mut csv, x);
                        }
                    }
                    csv.push('\n');
                    bytes[0].push(conv as u8);
                    bytes[1].extend_from_slice(&(sol.iterations as u32).to_le_bytes());
                    for ((b, x), (_, dtype)) in
                        bytes[2..].iter_mut().zip(&numbers).zip(&fields[2..])
                    {
                        match dtype {
                            Dtype::I8 => b.push(*x as i8 as u8),
                            _ => b.extend_from_slice(&x.to_le_bytes()),
                        }
                    }
                }
                (csv, bytes)
            })
            .collect();
        let files = &mut self.files;
        for (csv, bytes) in &formatted {
            files[0].write(csv.as_bytes())?;
            for (file, b) in files[1..].iter_mut().zip(bytes) {
                file.write(b)?;
            }
        }
        drop(formatted);
        // Durable before the progress file says so; the syncs run in parallel (they wait on
        // the disk, not the CPU).
        let lengths: Vec<Result<u64>> = files.par_iter_mut().map(|f| f.sync()).collect();
        for (f, len) in files.iter().zip(lengths) {
            self.lengths.insert(f.name.clone(), len?);
            self.checksums.insert(f.name.clone(), f.hash.0);
        }
        write_json(&self.progress_path, &self.progress(tally))?;
        Ok(StoreTimes {
            columns_s,
            write_s: t.elapsed().as_secs_f64(),
        })
    }

    fn finish(&mut self) -> Result<()> {
        // Every partial file synced for the commit's renames; the axes into the staging folder.
        let dir = self.staging.clone();
        let dir = &dir;
        for f in self.files.drain(..) {
            self.written.push(f.name.clone());
            self.moves.push(f.finish()?);
        }
        let axes = write_axes(dir, &self.cfg)?;
        self.written.extend(axes);
        Ok(())
    }

    fn report(
        &mut self,
        counts: &AtlasCounts,
        timings: &AtlasTimings,
        backend: BackendInfo,
    ) -> Result<()> {
        let cfg = &self.cfg;
        write_json(
            &self.staging.join("atlas.json"),
            &AtlasJson {
                version: env!("CARGO_PKG_VERSION"),
                axes: axes_json(cfg),
                params: &cfg.params,
                settings: &cfg.settings,
                direction: cfg.direction,
                files: std::mem::take(&mut self.written),
                counts: CellCounts::of(counts),
                timings: RunRecord {
                    seconds: timings,
                    backend,
                    work: work_json(counts),
                },
                fingerprint: self.atlas_fingerprint.clone(),
                shard: shard_block(cfg),
            },
        )?;
        Ok(())
    }
}

impl AtlasFiles {
    /// The one commit of a finished atlas: the partial files renamed over their targets, the
    /// staged axes, atlas.json (and whatever `before` adds to the staging folder, given the
    /// staging folder and the synced atlas.csv) moved in, the progress file (and any
    /// temporary of it) removed.
    pub fn commit(&mut self, before: &mut BeforeCommit) -> Result<()> {
        before(
            &self.staging,
            &self.dir.join(Partial::file_name("atlas.csv")),
            &self.cfg,
        )?;
        let remove = vec![
            PROGRESS.to_string(),
            temp_path(Path::new(PROGRESS)).display().to_string(),
        ];
        let out = self.out.take().expect("the atlas is committed once");
        out.commit_with(&self.moves, &remove)?;
        Ok(())
    }
}

/// What a caller adds to a finished atlas's set before its commit (a figure): called with the
/// staging folder, the complete atlas.csv and the atlas.
pub type BeforeCommit<'a> = dyn FnMut(&Path, &Path, &AtlasConfig) -> Result<()> + 'a;

/// Writes `axis_NAME.npy` of every varied parameter and `axis_omega.npy` into `dir`; returns
/// their names, in that order.
pub fn write_axes(dir: &Path, cfg: &AtlasConfig) -> Result<Vec<String>> {
    let mut written = Vec::new();
    for (axis, values) in cfg.vary.iter().zip(cfg.axis_values()) {
        let name = axis_file(&axis.name);
        npy::write_f64(&dir.join(&name), &[values.len()], &values)?;
        written.push(name);
    }
    let grid = cfg.omega.points();
    npy::write_f64(&dir.join("axis_omega.npy"), &[grid.len()], &grid)?;
    written.push("axis_omega.npy".to_string());
    Ok(written)
}

/// The axis file of a varied parameter: `axis_NAME.npy`.
pub fn axis_file(name: &str) -> String {
    format!("axis_{name}.npy")
}

/// atlas.json's `axes`: the grid's dimensions in file order (xarray-style names), each axis's
/// range and values, and the layout of the files.
pub fn axes_json(cfg: &AtlasConfig) -> serde_json::Value {
    let n_omega = cfg.omega.points().len();
    let mut dims: Vec<String> = cfg.vary.iter().map(|v| v.name.clone()).collect();
    dims.push("omega".into());
    let vary: Vec<serde_json::Value> = cfg
        .vary
        .iter()
        .map(|v| {
            let values = v.values();
            serde_json::json!({
                "name": v.name, "start": v.start, "stop": v.stop, "step": v.step,
                "points": values.len(), "values": values, "values_file": axis_file(&v.name),
            })
        })
        .collect();
    serde_json::json!({
        "layout": format!(
            "grids are [{}] in C order (the last index fastest): element [i1, ..., omega_i] is the cell with each parameter at its axis's values[i] and omega = omega.values[omega_i]; atlas.csv rows follow the same order",
            dims.join(", ")
        ),
        "dims": dims,
        "shape": cfg.grid_shape(),
        "omega": { "range": cfg.omega, "points": n_omega, "values_file": "axis_omega.npy" },
        "vary": vary,
    })
}

/// atlas.json's `timings.work`: how this run batched its work.
fn work_json(c: &AtlasCounts) -> serde_json::Value {
    serde_json::json!({
        "lane_groups": c.lane_groups,
        "lanes_resumed": c.lanes_resumed,
        "batches": c.batches,
        "mean_batch": c.mean_batch,
        "newton": c.newton,
    })
}

/// The Floquet verdict of one converged cell, as the `stable` (1, 0, -1: undecided) and
/// `max_multiplier` columns: Hill's method or the monodromy matrix for a built-in system
/// ([`crate::stability::floquet`]), the network's verdict for a driveline.
fn cell_stability(
    params: &Params,
    omega: f64,
    settings: &HbmSettings,
    aft: &crate::hbm::aft::Aft,
    coeffs: &[f64],
) -> (f64, f64) {
    if params.network.is_some() {
        return match crate::stability::network::network_floquet(params, omega, settings, coeffs) {
            Ok(f) => match f.unstable {
                Some(0) => (1.0, f.max_multiplier),
                Some(_) => (0.0, f.max_multiplier),
                None => (-1.0, f.max_multiplier),
            },
            Err(_) => (-1.0, f64::NAN),
        };
    }
    let slopes = crate::stability::slopes_of(params, omega, settings, aft, coeffs);
    match crate::stability::floquet(params, omega, settings, aft, &slopes, coeffs) {
        Ok(st) => (if st.stable { 1.0 } else { 0.0 }, st.max_multiplier),
        Err(_) => (-1.0, f64::NAN),
    }
}

/// The numbers of every cell of `group`, lane by lane (None where not converged): the result
/// columns, then (with stability) the verdict and max |μ|; computed in parallel.
pub fn cell_numbers(cfg: &AtlasConfig, group: &LaneGroup) -> Vec<Option<Vec<f64>>> {
    let magnification = cfg.magnification();
    let stability = cfg.stability;
    let settings = cfg.settings;
    // Per cell: the result columns, then (with stability) the verdict and max |μ|; None
    // where not converged.
    group
        .solutions
        .par_iter()
        .zip(&group.params)
        .map_init(
            || {
                (
                    SummaryWorkspace::new(&settings),
                    crate::hbm::aft::Aft::new(settings.samples),
                )
            },
            |(ws, aft), (cells, params)| {
                group
                    .omega
                    .iter()
                    .zip(cells.iter())
                    .map(|(&w, c)| {
                        c.as_ref().filter(|s| s.converged()).map(|s| {
                            let mut v = match &params.network {
                                Some(net) => {
                                    let period = NetworkPeriod::from_hbm(
                                        net, params, w, &settings, &s.coeffs,
                                    );
                                    ElementSummary::from_period(net, &period, settings.harmonics)
                                        .values()
                                }
                                None => {
                                    result_numbers(&ws.summary(params, w, &s.coeffs), magnification)
                                }
                            };
                            if stability {
                                let (stable, max) =
                                    cell_stability(params, w, &settings, aft, &s.coeffs);
                                v.push(stable);
                                v.push(max);
                            }
                            v
                        })
                    })
                    .collect::<Vec<_>>()
            },
        )
        .flatten_iter()
        .collect()
}

/// Bytes the files of a run of `cfg` take: every cell's atlas.csv row (about 24 characters a
/// number) and its `.npy` values.
pub fn disk_estimate(cfg: &AtlasConfig) -> u64 {
    let cells = cfg.run_lanes() as u64 * cfg.omega.points().len() as u64;
    let row = 24 * csv_header(cfg).len() as u64
        + npy_fields(cfg)
            .iter()
            .map(|(_, d)| d.size() as u64)
            .sum::<u64>();
    cells * row
}

/// The dry run's calibration: `samples` lanes of `cfg` solved and their columns computed (as
/// the files would need them), timed; nothing is written.
pub fn calibrate(
    solver: &mut Solver,
    cfg: &AtlasConfig,
    samples: usize,
) -> Result<crate::sweep::atlas::Calibration> {
    crate::sweep::atlas::calibrate(solver, cfg, samples, &mut |group| {
        let _ = cell_numbers(cfg, group);
        Ok(())
    })
}

/// Appends [`num`]`(x)` without allocating: the same text as sweep.csv's numbers.
fn push_num(out: &mut String, x: f64) {
    if x.is_finite() {
        let _ = write!(out, "{x:?}");
    } else {
        out.push_str("nan");
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::FrictionKind;
    use crate::params::System;
    use crate::results::summary::SummaryWorkspace;
    use crate::results::Summary;

    #[test]
    fn columns_equal_the_waveform_reconstruction_for_every_system() {
        // The atlas's columns (SummaryWorkspace: reused buffers, vector law) against the
        // independent reconstruction of the waveforms (Waveforms::from_coeffs: fresh plans,
        // the scalar law). The same formulas in other roundings (FMA, summation order):
        // 1e-12 relative is round-off.
        let settings = HbmSettings::default();
        let mut ws = SummaryWorkspace::new(&settings);
        let coeffs: Vec<f64> = (0..settings.n_coeffs())
            .map(|i| ((i * 7919) % 13) as f64 * 0.05 - 0.3)
            .collect();
        for system in System::ALL {
            for friction in [FrictionKind::Tanh, FrictionKind::Decaying] {
                let p = Params {
                    system,
                    friction,
                    mu_k: 0.7,
                    ..Params::default()
                };
                let a = ws.summary(&p, 0.37, &coeffs);
                let w = crate::results::Waveforms::from_coeffs(&p, 0.37, &settings, &coeffs);
                let b = Summary::from_waveforms(&p, &w);
                let (x, y) = (result_numbers(&a, true), result_numbers(&b, true));
                for (k, (u, v)) in x.iter().zip(&y).enumerate() {
                    let same =
                        (u.is_nan() && v.is_nan()) || (u - v).abs() <= 1e-12 * (1.0 + v.abs());
                    assert!(same, "{system:?} {friction:?}, column {k}: {u} vs {v}");
                }
            }
        }
    }

    #[test]
    fn numbers_print_as_in_sweep_csv() {
        for x in [
            0.0,
            -0.0,
            1.0,
            0.1 + 0.2,
            1e-7,
            123456.789,
            f64::NAN,
            f64::INFINITY,
        ] {
            let mut s = String::new();
            push_num(&mut s, x);
            assert_eq!(s, num(x));
        }
    }
}
