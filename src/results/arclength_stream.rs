//! An arclength sweep's outputs written as its finished points arrive
//! ([`crate::sweep::arclength::arclength_sweep_into`]): sweep.csv grows row by row in the
//! staging folder, the per-point stability of sweep.json goes to a scratch file
//! ([`super::spill`]), and what the figures and the peaks need is kept as a few numbers per
//! point. The files are byte for byte those of [`super::arclength_outputs`] (a built-in
//! system) and [`DrivelineOutputs::from_arclength`] (a driveline), which hold every point.
//!
//! Memory: a window of points ([`WINDOW`]) whose summaries are computed in parallel; beyond
//! it, per point, the figure columns ([`figure_columns`] and `s`; a driveline's slim row).

use super::driveline::{
    arclength_row, csv_row, elements, per_rpm, stability_note, to_rpm, twist_notes,
    DrivelineOutputs, DrivelineReport, DrivelineRow, DrivelineTable,
};
use super::driveline_stream::figure_row;
use super::grid_stream::{figure_columns, finish_report, StreamedOutputs, WINDOW};
use super::report::sweep_report;
use super::report::{Continuation, Counts, Provenance};
use super::spill::{Listed, Spill};
use super::stability::{ArclengthReport, CurveReport, PointStability, StabilityReport};
use super::table::{Column, ReversalCount, Row, SweepTable};
use super::write::temp_path;
use super::{Summary, Waveforms};
use crate::error::{Error, Result};
use crate::eval::BackendInfo;
use crate::model::Law;
use crate::params::network::Network;
use crate::params::System;
use crate::stability::labels::Label;
use crate::sweep::arclength::{
    ArclengthSettings, ContinuationPoint, CurveSink, CurveSummary, StreamedArclength,
};
use crate::sweep::SweepConfig;
use rayon::prelude::*;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// sweep.csv being written in the staging folder: a temporary file, renamed whole at the end.
struct StagedCsv {
    path: PathBuf,
    file: BufWriter<File>,
}

impl StagedCsv {
    fn create(dir: &Path, header: &str) -> Result<StagedCsv> {
        let path = dir.join("sweep.csv");
        let tmp = temp_path(&path);
        let mut file = BufWriter::new(File::create(&tmp).map_err(|e| Error::io(&tmp, e))?);
        file.write_all(header.as_bytes())
            .map_err(|e| Error::io(&tmp, e))?;
        Ok(StagedCsv { path, file })
    }

    fn write(&mut self, text: &str) -> Result<()> {
        let tmp = temp_path(&self.path);
        self.file
            .write_all(text.as_bytes())
            .map_err(|e| Error::io(&tmp, e))
    }

    fn commit(self) -> Result<()> {
        super::write::commit_temp(self.file, &self.path)
    }
}

/// sweep.json's arclength block: each curve's points, end and work.
fn arclength_report(result: &StreamedArclength, settings: &ArclengthSettings) -> ArclengthReport {
    ArclengthReport {
        settings: *settings,
        curves: result
            .curves
            .iter()
            .map(|c| CurveReport {
                points: c.points,
                end: c.end,
                steps: c.steps,
                refused_steps: c.refused_steps,
                corrector_iterations: c.iterations,
                omega_min: c.omega_min,
                omega_max: c.omega_max,
            })
            .collect(),
    }
}

/// The counts of an arclength sweep: every stored point converged; the refused steps stand
/// for the subdivided ones.
fn arclength_counts(curves: &[CurveSummary]) -> Counts {
    let n = curves.iter().map(|c| c.points).sum();
    Counts {
        points: n,
        converged: n,
        failed: 0,
        subdivided_steps: curves.iter().map(|c| c.refused_steps).sum(),
        newton_iterations: curves.iter().map(|c| c.iterations).sum(),
    }
}

/// A built-in system's arclength sweep, written as its points arrive ([`CurveSink`]).
pub struct ArclengthStream {
    cfg: SweepConfig,
    dir: PathBuf,
    law: Law,
    csv: StagedCsv,
    full_header: Vec<Column>,
    window: Vec<ContinuationPoint>,
    figure: SweepTable,
    reversals: ReversalCount,
    stability_points: Spill<PointStability>,
    /// Points without multipliers, and unstable ones.
    no_stability: usize,
    unstable: usize,
    output_s: f64,
}

impl ArclengthStream {
    /// Starts the outputs of `cfg`'s arclength sweep in the staging folder `dir`: sweep.csv's
    /// header is written at once. `plots`: keep what the standard maps draw.
    pub fn create(cfg: &SweepConfig, dir: &Path, plots: bool) -> Result<Self> {
        let settings = &cfg.settings;
        let magnification = cfg.params.system == System::DenHartog;
        let full_header = SweepTable::sweep_header(settings.harmonics, magnification, true);
        let header = SweepTable::with_header(full_header.clone()).csv_header();
        let mut figure = figure_columns(settings.harmonics, plots);
        // The curves are drawn in row order (they turn back at folds): s says so.
        figure.push(Column::Arclength);
        Ok(ArclengthStream {
            cfg: cfg.clone(),
            dir: dir.to_path_buf(),
            law: Law::of(&cfg.params),
            csv: StagedCsv::create(dir, &header)?,
            full_header,
            window: Vec::with_capacity(WINDOW),
            figure: SweepTable::with_header(figure),
            reversals: ReversalCount::default(),
            stability_points: Spill::create(&dir.join(".spill-stability"))?,
            no_stability: 0,
            unstable: 0,
            output_s: 0.0,
        })
    }

    /// Seconds spent so far on the summaries and the writing.
    pub fn work_s(&self) -> f64 {
        self.output_s
    }

    fn flush_window(&mut self) -> Result<()> {
        if self.window.is_empty() {
            return Ok(());
        }
        let t = Instant::now();
        let (params, settings, law) = (&self.cfg.params, &self.cfg.settings, &self.law);
        let rows: Vec<(Summary, Option<f64>)> = self
            .window
            .par_iter()
            .map(|p| {
                let wf = Waveforms::from_coeffs(params, p.omega, settings, &p.coeffs);
                let spr = super::summary::samples_per_reversal(&wf.d1p, law);
                (Summary::from_waveforms(params, &wf), spr)
            })
            .collect();
        let mut table = SweepTable::with_header(self.full_header.clone());
        let window = std::mem::take(&mut self.window);
        for (p, (summary, spr)) in window.iter().zip(rows) {
            if let Some(x) = spr {
                self.reversals.add(x);
            }
            self.figure.push(Row::of_arclength(p, summary.clone()));
            table.push(Row::of_arclength(p, summary));
            match &p.stability {
                Some(s) => {
                    let ps = PointStability::new(p.omega, Some(p.s), p.branch().as_str(), s);
                    if !ps.stable {
                        self.unstable += 1;
                    }
                    self.stability_points.push(&ps)?;
                }
                None => self.no_stability += 1,
            }
        }
        let mut text = String::new();
        for i in 0..table.len() {
            table.csv_row(i, &mut text);
        }
        self.csv.write(&text)?;
        self.window = window;
        self.window.clear();
        self.output_s += t.elapsed().as_secs_f64();
        Ok(())
    }

    /// Ends the stream: sweep.csv is renamed into the staging folder whole, sweep.json written
    /// (the points' stability read back from the scratch file, which is then removed).
    /// `result`: the curves' summaries; `solve_s` the wall time of the continuation.
    pub fn finish(
        mut self,
        result: &StreamedArclength,
        settings: &ArclengthSettings,
        backend: BackendInfo,
        provenance: &Provenance,
        solve_s: f64,
    ) -> Result<StreamedOutputs> {
        self.flush_window()?;
        let t = Instant::now();
        self.csv.commit()?;
        self.stability_points.finish()?;
        let cfg = &self.cfg;
        let counts = arclength_counts(&result.curves);
        let stability = settings.stability.then(|| StabilityReport {
            labels: result
                .curves
                .iter()
                .flat_map(|c| c.labels.iter().cloned())
                .collect(),
            points: Listed::Spilled(self.stability_points.clone()),
            failed: self.no_stability,
            unstable_points: self.unstable,
        });
        let mut report = sweep_report(
            cfg,
            backend,
            provenance,
            result.starts.clone(),
            counts,
            Listed::Held(Vec::new()),
            Listed::Held(Vec::new()),
            Vec::new(),
            self.reversals.finish(&cfg.params, cfg.settings.samples),
            solve_s,
            self.full_header.iter().map(|c| c.name()).collect(),
            Continuation::Arclength,
            stability,
        );
        report.arclength = Some(arclength_report(result, settings));
        let out = finish_report(&self.dir, cfg, self.figure, report, self.output_s, t);
        // Without a stability block the scratch file was never read: gone all the same.
        self.stability_points.remove()?;
        out
    }
}

impl CurveSink for ArclengthStream {
    fn accept(&mut self, _curve: usize, point: ContinuationPoint) -> Result<()> {
        self.window.push(point);
        if self.window.len() >= WINDOW {
            self.flush_window()?;
        }
        Ok(())
    }
}

/// A driveline's arclength sweep, written as its points arrive ([`CurveSink`]).
pub struct DrivelineArclengthStream {
    cfg: SweepConfig,
    dir: PathBuf,
    cylinders: Option<u32>,
    per_rpm: Option<f64>,
    plots: bool,
    csv: StagedCsv,
    header: Vec<String>,
    window: Vec<ContinuationPoint>,
    figure: Vec<DrivelineRow>,
    /// The twist notes of the first point, once it has arrived.
    notes: Option<Vec<String>>,
    /// Converged points without a verdict.
    undecided: usize,
    output_s: f64,
}

impl DrivelineArclengthStream {
    /// Starts the outputs of `cfg`'s arclength sweep (a driveline) in the staging folder
    /// `dir`. `cylinders`: the `rpm` column where the case's grid is in engine speed; `plots`:
    /// keep what the maps draw.
    pub fn create(
        cfg: &SweepConfig,
        dir: &Path,
        cylinders: Option<u32>,
        plots: bool,
    ) -> Result<Self> {
        let per_rpm = per_rpm(cylinders);
        let mut header = DrivelineTable::header(network(cfg), &cfg.settings, per_rpm.is_some());
        header.push("s".into());
        let mut line = header.join(",");
        line.push('\n');
        Ok(DrivelineArclengthStream {
            cfg: cfg.clone(),
            dir: dir.to_path_buf(),
            cylinders,
            per_rpm,
            plots,
            csv: StagedCsv::create(dir, &line)?,
            header,
            window: Vec::with_capacity(WINDOW),
            figure: Vec::new(),
            notes: None,
            undecided: 0,
            output_s: 0.0,
        })
    }

    /// Seconds spent so far on the summaries and the writing.
    pub fn work_s(&self) -> f64 {
        self.output_s
    }

    fn flush_window(&mut self) -> Result<()> {
        if self.window.is_empty() {
            return Ok(());
        }
        let t = Instant::now();
        let (params, settings) = (&self.cfg.params, &self.cfg.settings);
        let net = network(&self.cfg);
        let summaries: Vec<_> = self
            .window
            .par_iter()
            .map(|p| elements(net, params, settings, p.omega, &p.coeffs))
            .collect();
        let window = std::mem::take(&mut self.window);
        if self.notes.is_none() {
            self.notes = window
                .first()
                .map(|p| twist_notes(net, params, settings, p.omega, &p.coeffs));
        }
        let mut text = String::new();
        for (p, e) in window.iter().zip(summaries) {
            let row = arclength_row(p, self.per_rpm.map(|k| to_rpm(p.omega, k)), e);
            csv_row(&row, &mut text);
            if row.converged && row.stable.is_none() {
                self.undecided += 1;
            }
            if self.plots {
                self.figure.push(figure_row(&row));
            }
        }
        self.csv.write(&text)?;
        self.window = window;
        self.window.clear();
        self.output_s += t.elapsed().as_secs_f64();
        Ok(())
    }

    /// Ends the stream: sweep.csv renamed into the staging folder whole and sweep.json
    /// written. Returns the maps' slim table (with the curves' labels) and the report.
    pub fn finish(
        mut self,
        result: &StreamedArclength,
        settings: &ArclengthSettings,
        backend: BackendInfo,
        provenance: &Provenance,
        solve_s: f64,
    ) -> Result<DrivelineOutputs> {
        self.flush_window()?;
        let t = Instant::now();
        self.csv.commit()?;
        let cfg = &self.cfg;
        let net = network(cfg);
        // The labels index the rows: each curve's after the rows of the curves before.
        let mut labels = Vec::new();
        let mut offset = 0;
        for c in &result.curves {
            labels.extend(c.labels.iter().map(|l| Label {
                index: l.index + offset,
                ..l.clone()
            }));
            offset += c.points;
        }
        let twist = self.notes.unwrap_or_default();
        let mut notes = twist.clone();
        notes.push(stability_note(net, self.undecided, settings.stability));
        notes.push(super::driveline::ARCLENGTH_LABELS_NOTE.into());
        let counts = arclength_counts(&result.curves);
        let mut report = DrivelineReport::new(
            cfg,
            provenance,
            backend,
            self.cylinders,
            result.starts.clone(),
            counts,
            notes,
            self.header.clone(),
            Continuation::Arclength,
            solve_s,
        );
        report.arclength = Some(arclength_report(result, settings));
        report.labels = Some(labels.clone());
        report.timings.output_s = self.output_s;
        report.timings.output_s += t.elapsed().as_secs_f64();
        super::write::write_json(&self.dir.join("sweep.json"), &report)?;
        let table = DrivelineTable {
            header: self.header,
            clutches: net.clutches.iter().map(|c| c.name.clone()).collect(),
            springs: net.springs.iter().map(|s| s.name.clone()).collect(),
            rows: self.figure,
            notes: twist,
            labels,
        };
        Ok(DrivelineOutputs { table, report })
    }
}

impl CurveSink for DrivelineArclengthStream {
    fn accept(&mut self, _curve: usize, point: ContinuationPoint) -> Result<()> {
        self.window.push(point);
        if self.window.len() >= WINDOW {
            self.flush_window()?;
        }
        Ok(())
    }
}

/// The network of a driveline's configuration.
fn network(cfg: &SweepConfig) -> &Network {
    cfg.params
        .network
        .as_ref()
        .expect("a driveline carries its network")
}
