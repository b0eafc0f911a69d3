//! A driveline's grid sweep written as its points are solved: sweep.csv grows row by row (the
//! per-element columns of [`super::driveline`]) in the staging folder, the failed points of
//! sweep.json go to a scratch file ([`super::spill`]), and what the maps draw (the clutches'
//! slip bands and stick fractions, the springs' twist rms) is kept as a few numbers per point.
//! The files are byte for byte those of [`DrivelineOutputs::from_grid`], which holds every
//! solution until it writes.
//!
//! Memory: the points of one window ([`super::grid_stream::WINDOW`]) with their solutions,
//! whose rows and Floquet verdicts are computed in parallel; beyond it, per point, the slim row
//! of [`figure_row`] (none with `--no-plots`).

use super::driveline::{
    csv_row, grid_row, per_rpm, stability_note, to_rpm, twist_notes, DrivelineOutputs,
    DrivelineReport, DrivelineRow, DrivelineTable, ElementSummary, SpringSummary,
};
use super::grid_stream::WINDOW;
use super::report::{Continuation, Ledger, Provenance};
use super::spill::Listed;
use super::write::temp_path;
use crate::error::{Error, Result};
use crate::eval::BackendInfo;
use crate::params::network::Network;
use crate::sweep::{PointSink, SweepConfig, SweepPoint, SweepResult};
use rayon::prelude::*;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The scratch file of the failed points, in the staging folder (removed before the commit).
const FAILED_SCRATCH: &str = ".spill-driveline-failed";

/// What the driveline maps read of a row ([`crate::render::driveline`]): Ω, rpm, the branch,
/// convergence and stability, every clutch's numbers and every spring's twist rms with and
/// without its mean; the twist extremes, means and amplitudes and the accelerations are
/// dropped once the row is written.
pub fn figure_row(row: &DrivelineRow) -> DrivelineRow {
    DrivelineRow {
        elements: ElementSummary {
            clutches: row.elements.clutches.clone(),
            springs: row
                .elements
                .springs
                .iter()
                .map(|s| SpringSummary {
                    twist_max: f64::NAN,
                    twist_min: f64::NAN,
                    twist_mean: f64::NAN,
                    twist_rms: s.twist_rms,
                    twist_rms_ac: s.twist_rms_ac,
                    twist_amp: Vec::new(),
                })
                .collect(),
            accel_rms_ac: Vec::new(),
        },
        ..row.clone()
    }
}

/// A driveline grid sweep's outputs, written as its points arrive ([`PointSink`]).
pub struct DrivelineStream {
    cfg: SweepConfig,
    dir: PathBuf,
    cylinders: Option<u32>,
    per_rpm: Option<f64>,
    stability: bool,
    plots: bool,
    csv_path: PathBuf,
    csv: BufWriter<File>,
    header: Vec<String>,
    window: Vec<SweepPoint>,
    /// The slim rows the maps draw (empty without plots).
    figure: Vec<DrivelineRow>,
    /// The twist notes of the first converged point, once one has arrived.
    notes: Option<Vec<String>>,
    ledger: Ledger,
    /// Converged points whose Floquet analysis failed.
    undecided: usize,
    /// Seconds of the rows (summaries, verdicts) and the writing.
    work_s: f64,
}

impl DrivelineStream {
    /// Starts the outputs of `cfg`'s sweep (a driveline) in the staging folder `dir`:
    /// sweep.csv's header is written at once. `cylinders`: the `rpm` column where the case's
    /// grid is in engine speed; `stability`: the Floquet verdict of every converged point;
    /// `plots`: keep what the maps draw.
    pub fn create(
        cfg: &SweepConfig,
        dir: &Path,
        cylinders: Option<u32>,
        stability: bool,
        plots: bool,
    ) -> Result<Self> {
        let net = network(cfg);
        let per_rpm = per_rpm(cylinders);
        let header = DrivelineTable::header(net, &cfg.settings, per_rpm.is_some());
        let csv_path = dir.join("sweep.csv");
        let tmp = temp_path(&csv_path);
        let mut csv = BufWriter::new(File::create(&tmp).map_err(|e| Error::io(&tmp, e))?);
        let mut line = header.join(",");
        line.push('\n');
        csv.write_all(line.as_bytes())
            .map_err(|e| Error::io(&tmp, e))?;
        Ok(DrivelineStream {
            cfg: cfg.clone(),
            dir: dir.to_path_buf(),
            cylinders,
            per_rpm,
            stability,
            plots,
            csv_path,
            csv,
            header,
            window: Vec::with_capacity(WINDOW),
            figure: Vec::new(),
            notes: None,
            ledger: Ledger::create(&dir.join(FAILED_SCRATCH))?,
            undecided: 0,
            work_s: 0.0,
        })
    }

    /// Seconds the stream has spent so far on the rows and the writing.
    pub fn work_s(&self) -> f64 {
        self.work_s
    }

    /// Computes the window's rows (in parallel) and writes them.
    fn flush_window(&mut self) -> Result<()> {
        if self.window.is_empty() {
            return Ok(());
        }
        let t = Instant::now();
        let (params, settings) = (&self.cfg.params, &self.cfg.settings);
        let net = network(&self.cfg);
        let (per_rpm, stability) = (self.per_rpm, self.stability);
        let rows: Vec<DrivelineRow> = self
            .window
            .par_iter()
            .map(|p| {
                let rpm = per_rpm.map(|k| to_rpm(p.omega, k));
                grid_row(net, params, settings, p, rpm, stability)
            })
            .collect();
        let window = std::mem::take(&mut self.window);
        if self.notes.is_none() {
            self.notes = window
                .iter()
                .find(|p| p.solution.converged())
                .map(|p| twist_notes(net, params, settings, p.omega, &p.solution.coeffs));
        }
        let mut text = String::new();
        for (p, row) in window.iter().zip(&rows) {
            csv_row(row, &mut text);
            if row.converged && row.stable.is_none() {
                self.undecided += 1;
            }
            self.ledger.account(p)?;
            if self.plots {
                self.figure.push(figure_row(row));
            }
        }
        let tmp = temp_path(&self.csv_path);
        self.csv
            .write_all(text.as_bytes())
            .map_err(|e| Error::io(&tmp, e))?;
        self.window = window;
        self.window.clear();
        self.work_s += t.elapsed().as_secs_f64();
        Ok(())
    }

    /// Ends the stream: sweep.csv is renamed into the staging folder whole and sweep.json
    /// written (its failed points read back from the scratch file, which is then removed).
    /// `result` carries the sweep's starts and subdivided steps (its points went through the
    /// stream); `solve_s` the wall time of the continuation. Returns the maps' slim table and
    /// the report, whose failed points are gone (only their count remains).
    pub fn finish(
        mut self,
        result: &SweepResult,
        backend: BackendInfo,
        provenance: &Provenance,
        solve_s: f64,
    ) -> Result<DrivelineOutputs> {
        self.flush_window()?;
        let t = Instant::now();
        super::write::commit_temp(self.csv, &self.csv_path)?;
        self.ledger.failed.finish()?;
        let cfg = &self.cfg;
        let net = network(cfg);
        let twist = self.notes.unwrap_or_default();
        let mut notes = twist.clone();
        notes.push(stability_note(net, self.undecided, self.stability));
        let mut counts = self.ledger.counts;
        counts.subdivided_steps = result.subdivided;
        let mut report = DrivelineReport::new(
            cfg,
            provenance,
            backend,
            self.cylinders,
            result.starts.clone(),
            counts,
            notes,
            self.header.clone(),
            Continuation::Grid,
            solve_s,
        );
        report.failed = Listed::Spilled(self.ledger.failed);
        report.restarts = self.ledger.restarts;
        report.timings.output_s = self.work_s;
        report.timings.output_s += t.elapsed().as_secs_f64();
        super::write::write_json(&self.dir.join("sweep.json"), &report)?;
        // The scratch file is not part of the set: gone before the commit.
        if let Listed::Spilled(s) = &report.failed {
            s.remove()?;
        }
        report.failed = Listed::Held(Vec::new());
        let table = DrivelineTable {
            header: self.header,
            clutches: net.clutches.iter().map(|c| c.name.clone()).collect(),
            springs: net.springs.iter().map(|s| s.name.clone()).collect(),
            rows: self.figure,
            notes: twist,
            labels: Vec::new(),
        };
        Ok(DrivelineOutputs { table, report })
    }
}

impl PointSink for DrivelineStream {
    fn accept(&mut self, point: SweepPoint) -> Result<()> {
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
