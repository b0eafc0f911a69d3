//! The files of `stickslip atlas`, written as the atlas runs ([`AtlasFiles`], an
//! [`AtlasSink`]).
//!
//! Output streams to disk group by group, so memory stays bounded whatever the atlas size:
//! `atlas.csv` (long format) and one `.npy` grid per column grow as hidden partial files beside
//! their targets, a progress file records how many lanes are durable and the byte length of
//! every partial file, and at the end each partial file is renamed over its target (atomic),
//! then the axes and `atlas.json` are written. `resume` truncates the partial files to the
//! recorded lengths and goes on with the next group.

use crate::error::{Error, Result};
use crate::eval::BackendInfo;
use crate::params::{HbmSettings, Params};
use crate::results::driveline::{ElementSummary, NetworkPeriod};
use crate::results::npy::{self, Dtype};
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
use std::io::{BufWriter, Seek, SeekFrom, Write};
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};

/// Runs the atlas of `cfg` into its folder `cfg.out_dir` (resuming where `cfg.resume`).
pub fn write_atlas(
    solver: &mut Solver,
    cfg: &AtlasConfig,
    observer: &mut dyn FnMut(AtlasProgress) -> ControlFlow<()>,
) -> Result<AtlasOutcome> {
    cfg.validate()?;
    run_atlas(solver, cfg, &mut AtlasFiles::new(cfg), observer)
}

/// atlas.json.
#[derive(Debug, Serialize)]
struct AtlasJson<'a> {
    version: &'static str,
    axes: serde_json::Value,
    params: &'a Params,
    settings: &'a HbmSettings,
    direction: Direction,
    backend: BackendInfo,
    files: Vec<String>,
    counts: &'a AtlasCounts,
    timings: &'a AtlasTimings,
}

/// The progress file beside the partial outputs.
#[derive(Debug, Serialize, Deserialize)]
struct ProgressFile {
    fingerprint: serde_json::Value,
    /// Byte length of each partial file after `tally.lanes_written` lanes.
    lengths: BTreeMap<String, u64>,
    /// Counts so far (summed into the final ones).
    #[serde(flatten)]
    tally: AtlasTally,
}

const PROGRESS: &str = ".atlas.progress.json";

/// One output file that grows while the atlas runs.
struct Partial {
    name: String,
    target: PathBuf,
    partial: PathBuf,
    out: BufWriter<File>,
}

impl Partial {
    fn path(dir: &Path, name: &str) -> (PathBuf, PathBuf) {
        let target = dir.join(name);
        let partial = dir.join(format!(".{name}.partial"));
        (target, partial)
    }

    fn create(dir: &Path, name: &str, head: &[u8]) -> Result<Partial> {
        let (target, partial) = Partial::path(dir, name);
        let f = File::create(&partial).map_err(|e| Error::io(&partial, e))?;
        let mut out = BufWriter::with_capacity(1 << 16, f);
        out.write_all(head).map_err(|e| Error::io(&partial, e))?;
        Ok(Partial {
            name: name.to_string(),
            target,
            partial,
            out,
        })
    }

    /// Opens a partial file and cuts it to `len` (what was durable at the last group).
    fn reopen(dir: &Path, name: &str, len: u64) -> Result<Partial> {
        let (target, partial) = Partial::path(dir, name);
        let mut f = OpenOptions::new()
            .read(true)
            .write(true)
            .open(&partial)
            .map_err(|e| Error::io(&partial, e))?;
        f.set_len(len).map_err(|e| Error::io(&partial, e))?;
        f.seek(SeekFrom::End(0))
            .map_err(|e| Error::io(&partial, e))?;
        Ok(Partial {
            name: name.to_string(),
            target,
            partial,
            out: BufWriter::with_capacity(1 << 16, f),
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

    /// Renames the partial file over its target (its data were synced with the last group).
    fn finish(mut self) -> Result<()> {
        self.out.flush().map_err(|e| Error::io(&self.partial, e))?;
        std::fs::rename(&self.partial, &self.target).map_err(|e| Error::io(&self.target, e))
    }

    /// Flushes what is buffered; returns the length written so far.
    fn flush(&mut self) -> Result<u64> {
        self.out.flush().map_err(|e| Error::io(&self.partial, e))?;
        let f = self.out.get_ref();
        Ok(f.metadata().map_err(|e| Error::io(&self.partial, e))?.len())
    }
}

/// The .npy grid of each column: `converged.npy`, `iterations.npy`, then the result columns.
fn npy_fields(cfg: &AtlasConfig) -> Vec<(String, Dtype)> {
    let mut f = vec![
        ("converged".to_string(), Dtype::Bool),
        ("iterations".to_string(), Dtype::U32),
    ];
    f.extend(cell_columns(cfg).into_iter().map(|c| (c, Dtype::F64)));
    f
}

/// The result columns of a cell: sweep.csv's (per element for a driveline).
fn cell_columns(cfg: &AtlasConfig) -> Vec<String> {
    match &cfg.params.network {
        Some(net) => ElementSummary::columns(net, cfg.settings.harmonics),
        None => result_columns(cfg.settings.harmonics, cfg.magnification()),
    }
}

/// The atlas.csv header: Ω, the varied parameter, converged, iterations, then the sweep.csv
/// result columns.
pub fn csv_header(cfg: &AtlasConfig) -> Vec<String> {
    let mut h = vec![
        "omega".to_string(),
        cfg.vary.name.clone(),
        "converged".into(),
        "iterations".into(),
    ];
    h.extend(cell_columns(cfg));
    h
}

/// What must match for `resume` to continue a partial atlas.
fn fingerprint(cfg: &AtlasConfig) -> serde_json::Value {
    serde_json::json!({
        "version": env!("CARGO_PKG_VERSION"),
        "params": cfg.params,
        "settings": cfg.settings,
        "omega": cfg.omega,
        "direction": cfg.direction,
        "vary": cfg.vary,
        "group_lanes": cfg.lanes_per_group(),
        "columns": csv_header(cfg),
    })
}

/// The atlas files in `cfg.out_dir`: an [`AtlasSink`] that streams and can resume.
pub struct AtlasFiles {
    cfg: AtlasConfig,
    fields: Vec<(String, Dtype)>,
    files: Vec<Partial>,
    lengths: BTreeMap<String, u64>,
    fingerprint: serde_json::Value,
    progress_path: PathBuf,
    written: Vec<String>,
}

impl AtlasFiles {
    /// The files of `cfg` (nothing is touched before [`AtlasSink::open`]).
    pub fn new(cfg: &AtlasConfig) -> AtlasFiles {
        AtlasFiles {
            cfg: cfg.clone(),
            fields: npy_fields(cfg),
            files: Vec::new(),
            lengths: BTreeMap::new(),
            fingerprint: fingerprint(cfg),
            progress_path: cfg.out_dir.join(PROGRESS),
            written: Vec::new(),
        }
    }

    fn progress(&self, tally: &AtlasTally) -> ProgressFile {
        ProgressFile {
            fingerprint: self.fingerprint.clone(),
            lengths: self.lengths.clone(),
            tally: tally.clone(),
        }
    }
}

impl AtlasSink for AtlasFiles {
    fn open(&mut self, cfg: &AtlasConfig) -> Result<AtlasTally> {
        let dir = &cfg.out_dir;
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
        let shape = [cfg.vary.values().len(), cfg.omega.points().len()];
        // Resume where the fingerprint matches and every partial file is there; else start
        // afresh.
        let mut names: Vec<String> = vec!["atlas.csv".to_string()];
        names.extend(self.fields.iter().map(|(f, _)| format!("{f}.npy")));
        let previous: Option<ProgressFile> = if cfg.resume {
            std::fs::read_to_string(&self.progress_path)
                .ok()
                .and_then(|s| serde_json::from_str::<ProgressFile>(&s).ok())
                .filter(|p| p.fingerprint == self.fingerprint)
                .filter(|p| {
                    names
                        .iter()
                        .all(|n| p.lengths.contains_key(n) && Partial::path(dir, n).1.is_file())
                })
        } else {
            None
        };
        match previous {
            Some(p) => {
                self.files = names
                    .iter()
                    .map(|n| Partial::reopen(dir, n, p.lengths[n]))
                    .collect::<Result<Vec<_>>>()?;
                self.lengths = p.lengths;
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
                for f in &mut files {
                    lengths.insert(f.name.clone(), f.flush()?);
                }
                self.files = files;
                self.lengths = lengths;
                let tally = AtlasTally::default();
                write_json(&self.progress_path, &self.progress(&tally))?;
                Ok(tally)
            }
        }
    }

    fn store(&mut self, group: &LaneGroup, tally: &AtlasTally) -> Result<StoreTimes> {
        let n_omega = group.omega.len();
        let settings = self.cfg.settings;
        // The result columns of every cell, in parallel (None where not converged).
        let t = std::time::Instant::now();
        let magnification = self.cfg.magnification();
        let summaries: Vec<Option<Vec<f64>>> = group
            .solutions
            .par_iter()
            .zip(&group.params)
            .map_init(
                || SummaryWorkspace::new(&settings),
                |ws, (cells, params)| {
                    group
                        .omega
                        .iter()
                        .zip(cells.iter())
                        .map(|(&w, c)| {
                            c.as_ref()
                                .filter(|s| s.converged())
                                .map(|s| match &params.network {
                                    Some(net) => {
                                        let period = NetworkPeriod::from_hbm(
                                            net, params, w, &settings, &s.coeffs,
                                        );
                                        ElementSummary::from_period(
                                            net,
                                            &period,
                                            settings.harmonics,
                                        )
                                        .values()
                                    }
                                    None => result_numbers(
                                        &ws.summary(params, w, &s.coeffs),
                                        magnification,
                                    ),
                                })
                        })
                        .collect::<Vec<_>>()
                },
            )
            .flatten_iter()
            .collect();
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
                let value = num(group.values[lane_no]);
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
                        None => vec![f64::NAN; fields.len() - 2],
                    };
                    push_num(&mut csv, w);
                    csv.push(',');
                    csv.push_str(&value);
                    csv.push_str(if conv { ",true," } else { ",false," });
                    let _ = write!(csv, "{}", sol.iterations);
                    for &x in &numbers {
                        csv.push(',');
                        push_num(&mut csv, x);
                    }
                    csv.push('\n');
                    bytes[0].push(conv as u8);
                    bytes[1].extend_from_slice(&(sol.iterations as u32).to_le_bytes());
                    for (b, x) in bytes[2..].iter_mut().zip(&numbers) {
                        b.extend_from_slice(&x.to_le_bytes());
                    }
                }
                (csv, bytes)
            })
            .collect();
        let files = &mut self.files;
        for (csv, bytes) in &formatted {
            files[0]
                .out
                .write_all(csv.as_bytes())
                .map_err(|e| Error::io(&files[0].partial, e))?;
            for (file, b) in files[1..].iter_mut().zip(bytes) {
                file.out
                    .write_all(b)
                    .map_err(|e| Error::io(&file.partial, e))?;
            }
        }
        drop(formatted);
        // Durable before the progress file says so; the syncs run in parallel (they wait on
        // the disk, not the CPU).
        let lengths: Vec<Result<u64>> = files.par_iter_mut().map(|f| f.sync()).collect();
        for (f, len) in files.iter().zip(lengths) {
            self.lengths.insert(f.name.clone(), len?);
        }
        write_json(&self.progress_path, &self.progress(tally))?;
        Ok(StoreTimes {
            columns_s,
            write_s: t.elapsed().as_secs_f64(),
        })
    }

    fn finish(&mut self) -> Result<()> {
        // Complete every file: rename the partials, then the axes.
        let dir = &self.cfg.out_dir;
        for f in self.files.drain(..) {
            self.written.push(f.name.clone());
            f.finish()?;
        }
        let grid = self.cfg.omega.points();
        let values = self.cfg.vary.values();
        let axis_omega = "axis_omega.npy".to_string();
        let axis_vary = format!("axis_{}.npy", self.cfg.vary.name);
        npy::write_f64(&dir.join(&axis_omega), &[grid.len()], &grid)?;
        npy::write_f64(&dir.join(&axis_vary), &[values.len()], &values)?;
        self.written.push(axis_omega);
        self.written.push(axis_vary);
        Ok(())
    }

    fn report(
        &mut self,
        counts: &AtlasCounts,
        timings: &AtlasTimings,
        backend: BackendInfo,
    ) -> Result<()> {
        let cfg = &self.cfg;
        let n_omega = cfg.omega.points().len();
        let values = cfg.vary.values();
        let axes = serde_json::json!({
            "layout": format!("grids are [{}, omega]: row j is {} = values[j], column i is omega[i]; atlas.csv rows follow the same order", cfg.vary.name, cfg.vary.name),
            "omega": { "range": cfg.omega, "points": n_omega, "values_file": "axis_omega.npy" },
            "vary": { "name": cfg.vary.name, "start": cfg.vary.start, "stop": cfg.vary.stop, "step": cfg.vary.step, "points": values.len(), "values": values },
        });
        write_json(
            &cfg.out_dir.join("atlas.json"),
            &AtlasJson {
                version: env!("CARGO_PKG_VERSION"),
                axes,
                params: &cfg.params,
                settings: &cfg.settings,
                direction: cfg.direction,
                backend,
                files: std::mem::take(&mut self.written),
                counts,
                timings,
            },
        )?;
        let _ = std::fs::remove_file(&self.progress_path);
        // No temporary of write_json may stay behind if it was interrupted before.
        let _ = std::fs::remove_file(temp_path(&self.progress_path));
        Ok(())
    }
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
