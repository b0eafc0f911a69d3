//! A grid sweep's outputs written as its points are solved: sweep.csv grows row by row in the
//! staging folder, the lists of sweep.json that grow with the points (failed points, device
//! residuals, the stability of every point) go to scratch files, and what the figures and the
//! peaks need is kept as a few numbers per point. The files are byte for byte those of
//! [`super::grid_outputs`], which holds the whole sweep (every solution) until it writes.
//!
//! Memory: the points of one window ([`WINDOW`]) with their solutions, whose summaries and
//! Floquet multipliers are computed in parallel; beyond it, per point, the figure columns
//! ([`figure_columns`]) as f64 (omega, d2_rms and the branch only with `--no-plots`).

use super::annotations::{Annotations, SpecialPoint};
use super::report::{sweep_report, Continuation, DeviceResidual, Ledger, Provenance, SweepReport};
use super::spill::{Listed, Spill};
use super::stability::{PointStability, StabilityReport};
use super::table::{Column, ReversalCount, Row, SweepTable};
use super::write::temp_path;
use super::{Summary, Waveforms};
use crate::error::{Error, Result};
use crate::eval::BackendInfo;
use crate::hbm::aft::Aft;
use crate::model::Law;
use crate::params::System;
use crate::stability::labels::{labels, Label, LabelPoint};
use crate::stability::{self, Stability};
use crate::sweep::{Branch, PointSink, SweepConfig, SweepPoint, SweepResult};
use rayon::prelude::*;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Points whose summaries and multipliers are computed together (in parallel) before their
/// rows are written: enough to keep every core busy (a point's Floquet analysis takes about a
/// millisecond), few enough that the window's solutions stay a few hundred kB.
pub const WINDOW: usize = 256;

/// The columns the standard maps and the peak report read (velocity band: the d1p and d2
/// extremes and means; rms.png: d2_rms with the stability; the harmonic map: |b_n|): the rest of
/// sweep.csv is not kept once written. With `plots` false only d2_rms (for the peaks).
pub fn figure_columns(harmonics: usize, plots: bool) -> Vec<Column> {
    let mut h = vec![
        Column::Omega,
        Column::Direction,
        Column::Converged,
        Column::D2Rms,
    ];
    if plots {
        h.extend([
            Column::D1pMax,
            Column::D1pMin,
            Column::D1pMean,
            Column::D2Max,
            Column::D2Min,
            Column::D2Mean,
            Column::StickFraction,
        ]);
        h.extend((0..=harmonics).map(Column::D2Amp));
        h.push(Column::Stable);
    }
    h
}

/// The stability block under construction: the labels between consecutive points of a
/// branch, found pair by pair as [`super::stability::grid_stability`] finds them over each run.
struct StabilityStream {
    points: Spill<PointStability>,
    labels: Vec<Label>,
    failed: usize,
    unstable: usize,
    /// The branch of the last point seen.
    last_branch: Option<Branch>,
    /// The last point of the current run (Ω and its multipliers), and the run's length.
    previous: Option<(f64, Stability)>,
    run_len: usize,
}

impl StabilityStream {
    fn add(&mut self, p: &SweepPoint, st: Option<&Stability>) -> Result<()> {
        if self.last_branch != Some(p.branch) || st.is_none() {
            self.previous = None;
            self.run_len = 0;
        }
        self.last_branch = Some(p.branch);
        if p.solution.converged() && st.is_none() {
            self.failed += 1;
        }
        let Some(st) = st else { return Ok(()) };
        if let Some((w, prev)) = &self.previous {
            let pair = [
                LabelPoint {
                    omega: *w,
                    s: 0.0,
                    det_sign: 0.0,
                    stability: Some(prev),
                },
                LabelPoint {
                    omega: p.omega,
                    s: 0.0,
                    det_sign: 0.0,
                    stability: Some(st),
                },
            ];
            // A pair's label sits at index 1 of the pair: in the run, at the new point.
            for mut l in labels(&pair, &[]) {
                l.index += self.run_len - 1;
                self.labels.push(l);
            }
        }
        self.previous = Some((p.omega, st.clone()));
        self.run_len += 1;
        let ps = PointStability::new(p.omega, None, p.branch.as_str(), st);
        if !ps.stable {
            self.unstable += 1;
        }
        self.points.push(&ps)
    }
}

/// A grid sweep's outputs, written as its points arrive ([`PointSink`]).
pub struct GridStream {
    cfg: SweepConfig,
    dir: PathBuf,
    aft: Option<Aft>,
    law: Law,
    csv_path: PathBuf,
    csv: BufWriter<File>,
    full_header: Vec<Column>,
    window: Vec<SweepPoint>,
    figure: SweepTable,
    reversals: ReversalCount,
    ledger: Ledger,
    device: Spill<DeviceResidual>,
    stability: Option<StabilityStream>,
    /// Seconds of the Floquet analysis (reported with the solve, as `grid_outputs` does).
    stability_s: f64,
    /// Seconds of the summaries and the writing.
    output_s: f64,
}

impl GridStream {
    /// Starts the outputs of `cfg`'s sweep in the staging folder `dir`: sweep.csv's header is
    /// written at once. `stability`: the Floquet multipliers of every converged point;
    /// `plots`: keep what the standard maps draw.
    pub fn create(cfg: &SweepConfig, dir: &Path, stability: bool, plots: bool) -> Result<Self> {
        let settings = &cfg.settings;
        let magnification = cfg.params.system == System::DenHartog;
        let full_header = SweepTable::sweep_header(settings.harmonics, magnification, false);
        let csv_path = dir.join("sweep.csv");
        let tmp = temp_path(&csv_path);
        let mut csv = BufWriter::new(File::create(&tmp).map_err(|e| Error::io(&tmp, e))?);
        let header = SweepTable::with_header(full_header.clone()).csv_header();
        csv.write_all(header.as_bytes())
            .map_err(|e| Error::io(&tmp, e))?;
        let scratch = |name: &str| dir.join(format!(".spill-{name}"));
        Ok(GridStream {
            cfg: cfg.clone(),
            dir: dir.to_path_buf(),
            aft: stability.then(|| Aft::new(settings.samples)),
            law: Law::of(&cfg.params),
            csv_path,
            csv,
            figure: SweepTable::with_header(figure_columns(settings.harmonics, plots)),
            full_header,
            window: Vec::with_capacity(WINDOW),
            reversals: ReversalCount::default(),
            ledger: Ledger::create(&scratch("failed"))?,
            device: Spill::create(&scratch("device"))?,
            stability: if stability {
                Some(StabilityStream {
                    points: Spill::create(&scratch("stability"))?,
                    labels: Vec::new(),
                    failed: 0,
                    unstable: 0,
                    last_branch: None,
                    previous: None,
                    run_len: 0,
                })
            } else {
                None
            },
            stability_s: 0.0,
            output_s: 0.0,
        })
    }

    /// Seconds the stream has spent so far on the multipliers, the summaries and the writing.
    pub fn work_s(&self) -> f64 {
        self.stability_s + self.output_s
    }

    /// Computes the window's summaries and multipliers (in parallel) and writes its rows.
    fn flush_window(&mut self) -> Result<()> {
        if self.window.is_empty() {
            return Ok(());
        }
        let (params, settings, law) = (&self.cfg.params, &self.cfg.settings, &self.law);
        let t = Instant::now();
        let st: Vec<Option<Stability>> = match &self.aft {
            Some(aft) => self
                .window
                .par_iter()
                .map(|p| {
                    if !p.solution.converged() {
                        return None;
                    }
                    let c = &p.solution.coeffs;
                    let slopes = stability::slopes_of(params, p.omega, settings, aft, c);
                    stability::floquet(params, p.omega, settings, aft, &slopes, c).ok()
                })
                .collect(),
            None => vec![None; self.window.len()],
        };
        self.stability_s += t.elapsed().as_secs_f64();
        let t = Instant::now();
        let rows: Vec<(Summary, Option<f64>)> = self
            .window
            .par_iter()
            .map(|p| {
                let wf = Waveforms::from_coeffs(params, p.omega, settings, &p.solution.coeffs);
                // The friction's argument is δ1' (torsional) or δ' (Den Hartog): the d1p samples.
                let spr = super::summary::samples_per_reversal(&wf.d1p, law);
                (Summary::from_waveforms(params, &wf), spr)
            })
            .collect();
        let mut table = SweepTable::with_header(self.full_header.clone());
        let window = std::mem::take(&mut self.window);
        for ((p, (summary, spr)), s) in window.iter().zip(rows).zip(&st) {
            if let Some(x) = spr {
                self.reversals.add(x);
            }
            let row = |summary| Row {
                omega: p.omega,
                branch: p.branch.as_str(),
                converged: p.solution.converged(),
                iterations: p.solution.iterations,
                residual: p.solution.residual,
                summary,
                stability: s.as_ref(),
                arclength: None,
            };
            self.figure.push(row(summary.clone()));
            table.push(row(summary));
            self.account(p, s.as_ref())?;
        }
        let mut text = String::new();
        for i in 0..table.len() {
            table.csv_row(i, &mut text);
        }
        let tmp = temp_path(&self.csv_path);
        self.csv
            .write_all(text.as_bytes())
            .map_err(|e| Error::io(&tmp, e))?;
        self.window = window;
        self.window.clear();
        self.output_s += t.elapsed().as_secs_f64();
        Ok(())
    }

    /// The point's share of sweep.json: counts, failures, device residuals, restarts and
    /// stability.
    fn account(&mut self, p: &SweepPoint, st: Option<&Stability>) -> Result<()> {
        self.ledger.account(p)?;
        if let Some(d) = p.solution.device_residual {
            self.device.push(&DeviceResidual {
                omega: p.omega,
                direction: p.branch.as_str().into(),
                device_residual: d,
                residual: p.solution.residual,
            })?;
        }
        if let Some(s) = &mut self.stability {
            s.add(p, st)?;
        }
        Ok(())
    }

    /// Ends the stream: sweep.csv is renamed into the staging folder whole, sweep.json written
    /// (its long lists read back from the scratch files, which are then removed). `result`
    /// carries the sweep's starts and subdivided steps (its points went through the stream);
    /// `solve_s` the wall time of the continuation. Returns the figure table, its annotations
    /// and the report (whose spilled lists are gone: only its counts and scalars remain).
    pub fn finish(
        mut self,
        result: &SweepResult,
        backend: BackendInfo,
        provenance: &Provenance,
        solve_s: f64,
    ) -> Result<StreamedOutputs> {
        self.flush_window()?;
        let t = Instant::now();
        super::write::commit_temp(self.csv, &self.csv_path)?;
        self.ledger.failed.finish()?;
        self.device.finish()?;
        let cfg = &self.cfg;
        let p = &cfg.params;
        let mut counts = self.ledger.counts;
        counts.subdivided_steps = result.subdivided;
        let solve_s = solve_s + self.stability_s;
        let stability = match self.stability {
            Some(mut s) => {
                s.points.finish()?;
                Some(StabilityReport {
                    labels: s.labels,
                    points: Listed::Spilled(s.points),
                    failed: s.failed,
                    unstable_points: s.unstable,
                })
            }
            None => None,
        };
        let report = sweep_report(
            cfg,
            backend,
            provenance,
            result.starts.clone(),
            counts,
            Listed::Spilled(self.ledger.failed),
            Listed::Spilled(self.device),
            self.ledger.restarts,
            self.reversals.finish(p, cfg.settings.samples),
            solve_s,
            self.full_header.iter().map(|c| c.name()).collect(),
            Continuation::Grid,
            stability,
        );
        finish_report(&self.dir, cfg, self.figure, report, self.output_s, t)
    }
}

/// The end of a streamed run's outputs: the annotations and peaks of the figure table,
/// sweep.json written (its spilled lists read back from the scratch files, which are then
/// removed), and what the figures need. `output_s`: the seconds of the writing so far, `t`
/// when the end began.
pub(super) fn finish_report(
    dir: &Path,
    cfg: &SweepConfig,
    figure: SweepTable,
    mut report: SweepReport,
    output_s: f64,
    t: Instant,
) -> Result<StreamedOutputs> {
    let labels = report
        .stability
        .as_ref()
        .map(|st| st.labels.iter().map(SpecialPoint::from_label).collect())
        .unwrap_or_default();
    let annotations = Annotations::for_sweep(&figure, Some(&cfg.params), labels);
    report.peaks = annotations.peak_report(&figure);
    report.timings.output_s = output_s + t.elapsed().as_secs_f64();
    super::write::write_json(&dir.join("sweep.json"), &report)?;
    // The scratch files are not part of the set: gone before the commit.
    let scratch = [".spill-failed", ".spill-device", ".spill-stability"];
    for name in scratch {
        let path = dir.join(name);
        if path.exists() {
            std::fs::remove_file(&path).map_err(|e| Error::io(&path, e))?;
        }
    }
    report.failed = Listed::Held(Vec::new());
    report.device_residuals = Listed::Held(Vec::new());
    if let Some(s) = &mut report.stability {
        s.points = Listed::Held(Vec::new());
    }
    Ok(StreamedOutputs {
        table: figure,
        annotations,
        report,
    })
}

impl PointSink for GridStream {
    fn accept(&mut self, point: SweepPoint) -> Result<()> {
        self.window.push(point);
        if self.window.len() >= WINDOW {
            self.flush_window()?;
        }
        Ok(())
    }
}

/// What a streamed sweep keeps once its files are written: the figure columns of the table
/// ([`figure_columns`]), the annotations of the maps, and the report without its long lists.
#[derive(Debug)]
pub struct StreamedOutputs {
    /// The figure columns of sweep.csv.
    pub table: SweepTable,
    /// What the standard maps mark.
    pub annotations: Annotations,
    /// sweep.json's fields; `failed`, `device_residuals` and `stability.points` are emptied
    /// (they were read back into the file from disk).
    pub report: SweepReport,
}
