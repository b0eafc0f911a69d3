//! The dense harmonic map of Fig. 16 from a coarse-fine sweep: |b_n| of δ2 for n = 0..nh at
//! every Ω of the grid, as `stickslip harmonics` writes it (harmonics.csv, harmonics.npy,
//! harmonics.json).

use crate::error::Result;
use crate::eval::BackendInfo;
use crate::params::{HbmSettings, OmegaRange, Params};
use crate::results::npy;
use crate::results::spill::{Decoder, Encoder, Listed, Record, Spill};
use crate::results::write::{num, write_atomic, write_json};
use crate::results::Summary;
use crate::sweep::coarse_fine::{
    CoarseFineCounts, CoarseFineResult, CoarseFineTimings, Multiplicity,
};
use crate::sweep::{Branch, Direction};
use rayon::prelude::*;
use serde::Serialize;
use std::path::Path;
use std::time::Instant;

/// Alternates whose amplitudes are computed at once, in parallel, before they go to the
/// scratch file: a part's points and rows are what the end of a streamed map holds.
const ALTERNATES_PART: usize = 4096;

/// An alternate solution, as listed in harmonics.json.
#[derive(Debug, Clone, Serialize)]
pub struct Alternate {
    /// Ω, eq. (2i).
    pub omega: f64,
    /// The direction of the leg or probe that found it.
    pub direction: &'static str,
    /// |b_n| of δ2, n = 0..nh.
    pub d2_amp: Vec<f64>,
}

impl Record for Alternate {
    fn encode(&self, out: &mut Encoder) {
        out.f64(self.omega);
        out.bool(self.direction == Branch::Down.as_str());
        out.usize(self.d2_amp.len());
        self.d2_amp.iter().for_each(|&a| out.f64(a));
    }
    fn decode(input: &mut Decoder) -> Option<Self> {
        let omega = input.f64()?;
        let branch = if input.bool()? {
            Branch::Down
        } else {
            Branch::Up
        };
        let n = input.usize()?;
        Some(Alternate {
            omega,
            direction: branch.as_str(),
            d2_amp: (0..n).map(|_| input.f64()).collect::<Option<_>>()?,
        })
    }
}

/// harmonics.json.
#[derive(Debug, Clone, Serialize)]
pub struct HarmonicsReport {
    /// The crate's version.
    pub version: &'static str,
    /// The case's title, where it has one.
    pub title: Option<String>,
    /// The problem.
    pub params: Params,
    /// nh, N and Newton's settings.
    pub settings: HbmSettings,
    /// The Ω grid.
    pub omega: OmegaRange,
    /// The direction of the sequential sweep the primary points are.
    pub direction: Direction,
    /// What evaluated the batches.
    pub backend: BackendInfo,
    /// What harmonics.npy holds.
    pub layout: String,
    /// The harmonics.csv header.
    pub columns: Vec<String>,
    /// Grid points.
    pub points: usize,
    /// Converged points among them.
    pub converged: usize,
    /// Every k-th fine point is a coarse point.
    pub coarse_factor: usize,
    /// The coarse-fine sweep's counts.
    pub counts: CoarseFineCounts,
    /// The coarse-fine sweep's stage times.
    pub timings: CoarseFineTimings,
    /// Seconds spent on the amplitudes and the files.
    pub output_s: f64,
    /// Ω intervals with more than one solution; the rows and grid hold the primary one (the
    /// sequential sweep's), `alternates` the others.
    pub multiplicities: Vec<Multiplicity>,
    /// The other solutions found (spilled to a scratch file by a streamed map).
    pub alternates: Listed<Alternate>,
    /// What the map is of: δ2, or a driveline spring's twist.
    pub signal: MapSignal,
}

/// A harmonic map: the csv text, the grid for the .npy file and the report.
#[derive(Debug, Clone)]
pub struct HarmonicMap {
    /// harmonics.csv: omega, converged, d2_amp_0..nh, Ω ascending.
    pub csv: String,
    /// harmonics.npy's values, row-major [Ω, nh + 1], NaN where a point did not converge.
    pub grid: Vec<f64>,
    /// harmonics.json.
    pub report: HarmonicsReport,
    started: Instant,
}

/// What a harmonic map shows: δ2 of the built-in systems, or the twist of one spring of a
/// driveline (its engine-order map).
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub enum MapSignal {
    /// δ2 (δ, x for the one-mass systems): columns `d2_amp_n`.
    D2,
    /// The twist of spring `index` of the network, named `name`: columns `NAME.twist_amp_n`.
    Twist {
        /// The spring's index in file order.
        index: usize,
        /// Its name.
        name: String,
    },
}

impl MapSignal {
    /// The signal of `params`: δ2, or for a driveline the spring called `element` (the first
    /// spring when `None`); errs naming the allowed springs.
    pub fn of(
        params: &Params,
        element: Option<&str>,
    ) -> std::result::Result<MapSignal, crate::error::InvalidInput> {
        let Some(net) = &params.network else {
            if let Some(e) = element {
                return Err(crate::error::InvalidInput::new(
                    "element",
                    e,
                    "no value for a built-in system (its map is of δ2)",
                ));
            }
            return Ok(MapSignal::D2);
        };
        let names: Vec<&str> = net.springs.iter().map(|s| s.name.as_str()).collect();
        let index = match element {
            None if !names.is_empty() => 0,
            None => {
                return Err(crate::error::InvalidInput::new(
                    "element",
                    "none",
                    "a network with a [[spring]] (the map is of a spring's twist)",
                ))
            }
            Some(e) => names.iter().position(|n| *n == e).ok_or_else(|| {
                crate::error::InvalidInput::new(
                    "element",
                    e,
                    format!("the name of a [[spring]]: {}", names.join(", ")),
                )
            })?,
        };
        Ok(MapSignal::Twist {
            index,
            name: names[index].to_string(),
        })
    }

    /// The csv column of harmonic n.
    pub fn column(&self, n: usize) -> String {
        match self {
            MapSignal::D2 => format!("d2_amp_{n}"),
            MapSignal::Twist { name, .. } => format!("{name}.twist_amp_{n}"),
        }
    }
}

fn amplitudes(
    params: &Params,
    omega: f64,
    settings: &HbmSettings,
    coeffs: &[f64],
    signal: &MapSignal,
) -> Vec<f64> {
    match (signal, &params.network) {
        (MapSignal::Twist { index, .. }, Some(net)) => {
            let period = crate::results::driveline::NetworkPeriod::from_hbm(
                net, params, omega, settings, coeffs,
            );
            crate::results::driveline::ElementSummary::from_period(net, &period, settings.harmonics)
                .springs[*index]
                .twist_amp
                .clone()
        }
        _ => Summary::from_coeffs(params, omega, settings, coeffs).d2_amp,
    }
}

/// What a harmonic map is of and how it was run, for its report.
#[derive(Debug, Clone)]
pub struct Provenance {
    /// The case's title, where it has one.
    pub title: Option<String>,
    /// The problem.
    pub params: Params,
    /// nh, N and Newton's settings.
    pub settings: HbmSettings,
    /// The Ω grid.
    pub range: OmegaRange,
    /// The direction of the sequential sweep.
    pub direction: Direction,
    /// What evaluated the batches.
    pub backend: BackendInfo,
    /// Every k-th fine point is a coarse point.
    pub coarse_factor: usize,
    /// What the map is of.
    pub signal: MapSignal,
}

impl HarmonicsReport {
    #[allow(clippy::too_many_arguments)]
    fn new(
        p: Provenance,
        columns: Vec<String>,
        converged: usize,
        counts: CoarseFineCounts,
        timings: CoarseFineTimings,
        multiplicities: Vec<Multiplicity>,
        alternates: Listed<Alternate>,
    ) -> HarmonicsReport {
        let nh = p.settings.harmonics;
        let points = p.range.points().len();
        HarmonicsReport {
            version: env!("CARGO_PKG_VERSION"),
            title: p.title,
            params: p.params,
            settings: p.settings,
            omega: p.range,
            direction: p.direction,
            backend: p.backend,
            layout: format!(
                "harmonics.npy is float64 [{}, {}]: row i is omega[i] (harmonics.csv order, ascending), column n is |b_n| of {} (n = 0..{nh}); NaN where not converged",
                points,
                nh + 1,
                match &p.signal {
                    MapSignal::D2 => "d2".to_string(),
                    MapSignal::Twist { name, .. } => format!("the twist of spring {name}"),
                }
            ),
            columns,
            points,
            converged,
            coarse_factor: p.coarse_factor,
            counts,
            timings,
            output_s: 0.0,
            multiplicities,
            alternates,
            signal: p.signal,
        }
    }
}

/// harmonics.csv's header: omega, rpm for an engine case, converged, the amplitudes.
fn map_columns(nh: usize, signal: &MapSignal, rpm: bool) -> Vec<String> {
    let mut columns = vec!["omega".to_string()];
    if rpm {
        columns.push("rpm".into());
    }
    columns.push("converged".into());
    columns.extend((0..=nh).map(|n| signal.column(n)));
    columns
}

/// Appends the harmonics.csv line of Ω = `w` (`row`: the amplitudes where the point
/// converged). An engine case: Ω = omega_per_rpm·rpm, and an `rpm` column after `omega`.
fn csv_line(csv: &mut String, w: f64, omega_per_rpm: Option<f64>, nh: usize, row: Option<&[f64]>) {
    csv.push_str(&num(w));
    if let Some(f) = omega_per_rpm {
        csv.push(',');
        csv.push_str(&num((w / f * 1e9).round() / 1e9));
    }
    csv.push_str(if row.is_some() { ",true" } else { ",false" });
    match row {
        Some(a) => {
            for &x in a {
                csv.push(',');
                csv.push_str(&num(x));
            }
        }
        None => {
            for _ in 0..=nh {
                csv.push_str(",nan");
            }
        }
    }
    csv.push('\n');
}

impl HarmonicMap {
    /// The map of a coarse-fine sweep `result` over `range` (one primary solution per Ω: the
    /// start of `auto` lies on two legs, the first is kept), with the provenance for the report.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        result: &CoarseFineResult,
        params: Params,
        settings: HbmSettings,
        range: OmegaRange,
        direction: Direction,
        coarse_factor: usize,
        title: Option<String>,
        backend: BackendInfo,
        signal: MapSignal,
        omega_per_rpm: Option<f64>,
    ) -> HarmonicMap {
        let started = Instant::now();
        let nh = settings.harmonics;
        let grid = range.points();
        let mut at: Vec<Option<&crate::newton::Solution>> = vec![None; grid.len()];
        for p in &result.sweep.points {
            let i = ((p.omega - range.start) / range.step).round() as usize;
            debug_assert_eq!(grid[i], p.omega);
            if at[i].is_none() {
                at[i] = Some(&p.solution);
            }
        }
        let rows: Vec<Option<Vec<f64>>> = grid
            .par_iter()
            .zip(at.par_iter())
            .map(|(&w, s)| {
                s.filter(|s| s.converged())
                    .map(|s| amplitudes(&params, w, &settings, &s.coeffs, &signal))
            })
            .collect();
        let columns = map_columns(nh, &signal, omega_per_rpm.is_some());
        let mut csv = columns.join(",");
        csv.push('\n');
        let mut grid_values = Vec::with_capacity(grid.len() * (nh + 1));
        for (&w, row) in grid.iter().zip(&rows) {
            csv_line(&mut csv, w, omega_per_rpm, nh, row.as_deref());
            match row {
                Some(a) => grid_values.extend_from_slice(a),
                None => grid_values.extend(std::iter::repeat_n(f64::NAN, nh + 1)),
            }
        }
        let converged = rows.iter().filter(|r| r.is_some()).count();
        let alternates: Vec<Alternate> = result
            .alternates
            .iter()
            .map(|p| Alternate {
                omega: p.omega,
                direction: p.branch.as_str(),
                d2_amp: amplitudes(&params, p.omega, &settings, &p.solution.coeffs, &signal),
            })
            .collect();
        let report = HarmonicsReport::new(
            Provenance {
                title,
                params,
                settings,
                range,
                direction,
                backend,
                coarse_factor,
                signal,
            },
            columns,
            converged,
            result.counts.clone(),
            result.timings.clone(),
            result.multiplicities.clone(),
            alternates.into(),
        );
        HarmonicMap {
            csv,
            grid: grid_values,
            report,
            started,
        }
    }

    /// Writes DIR/harmonics.csv, harmonics.npy and then harmonics.json (each whole or not at
    /// all); the report's `output_s` counts the map and the first two files.
    pub fn write(&mut self, dir: &Path) -> Result<()> {
        let nh = self.report.settings.harmonics;
        write_atomic(&dir.join("harmonics.csv"), self.csv.as_bytes())?;
        npy::write_f64(
            &dir.join("harmonics.npy"),
            &[self.report.points, nh + 1],
            &self.grid,
        )?;
        self.report.output_s = self.started.elapsed().as_secs_f64();
        write_json(&dir.join("harmonics.json"), &self.report)
    }
}

/// A harmonic map written chunk by chunk as a [`coarse_fine_chunked`] sweep solves it:
/// harmonics.npy is created whole-size with its header first and each row written at its
/// place; harmonics.csv's lines (Ω ascending, while a leg may run down) go to one scratch
/// fragment per run of consecutive rows and are joined in Ω order at the end. The files are
/// byte for byte [`HarmonicMap`]'s; memory is a chunk's rows and a byte per grid point.
///
/// [`coarse_fine_chunked`]: crate::sweep::coarse_fine::coarse_fine_chunked
pub struct HarmonicStream {
    dir: std::path::PathBuf,
    provenance: Provenance,
    omega_per_rpm: Option<f64>,
    grid: Vec<f64>,
    columns: Vec<String>,
    npy_path: std::path::PathBuf,
    npy: std::fs::File,
    header_len: u64,
    /// The grid indices already written (the first primary solution at an Ω is the map's).
    seen: Vec<bool>,
    /// (first grid index, scratch file) of each run of csv lines.
    fragments: Vec<(usize, std::path::PathBuf)>,
    converged: usize,
    /// Seconds spent on the amplitudes and the files.
    output_s: f64,
}

impl HarmonicStream {
    /// Starts the map's files in the staging folder `dir`.
    pub fn create(
        dir: &Path,
        provenance: Provenance,
        omega_per_rpm: Option<f64>,
    ) -> Result<HarmonicStream> {
        let nh = provenance.settings.harmonics;
        let grid = provenance.range.points();
        let npy_path = dir.join("harmonics.npy");
        let tmp = crate::results::write::temp_path(&npy_path);
        let header = npy::header(npy::Dtype::F64, &[grid.len(), nh + 1]);
        let io = |e| crate::error::Error::io(&tmp, e);
        let mut npy = std::fs::File::create(&tmp).map_err(io)?;
        std::io::Write::write_all(&mut npy, &header).map_err(io)?;
        // Every row is written once; sized now so that rows can land in any order.
        npy.set_len(header.len() as u64 + (grid.len() * (nh + 1) * 8) as u64)
            .map_err(io)?;
        let columns = map_columns(nh, &provenance.signal, omega_per_rpm.is_some());
        Ok(HarmonicStream {
            dir: dir.to_path_buf(),
            omega_per_rpm,
            seen: vec![false; grid.len()],
            grid,
            columns,
            npy_path,
            npy,
            header_len: header.len() as u64,
            fragments: Vec::new(),
            converged: 0,
            output_s: 0.0,
            provenance,
        })
    }

    /// Writes the rows of one chunk of primary points (fine index, branch, solution).
    pub fn chunk(&mut self, points: crate::sweep::coarse_fine::FineChunk) -> Result<()> {
        use std::os::unix::fs::FileExt;
        let started = Instant::now();
        let p = &self.provenance;
        let nh = p.settings.harmonics;
        let mut fresh = Vec::with_capacity(points.len());
        for (i, _, sol, _) in points {
            if !self.seen[i] {
                self.seen[i] = true;
                fresh.push((i, sol));
            }
        }
        let rows: Vec<Option<Vec<f64>>> = fresh
            .par_iter()
            .map(|(i, s)| {
                s.converged().then(|| {
                    amplitudes(&p.params, self.grid[*i], &p.settings, &s.coeffs, &p.signal)
                })
            })
            .collect();
        let tmp = crate::results::write::temp_path(&self.npy_path);
        let mut bytes = Vec::with_capacity((nh + 1) * 8);
        // Runs of consecutive indices (a leg runs up or down): one csv fragment each.
        let mut start = 0;
        while start < fresh.len() {
            let mut end = start + 1;
            let step = |a: usize, b: usize| b as isize - a as isize;
            if end < fresh.len() {
                let d = step(fresh[start].0, fresh[end].0);
                while end < fresh.len() && d.abs() == 1 && step(fresh[end - 1].0, fresh[end].0) == d
                {
                    end += 1;
                }
            }
            let mut run: Vec<usize> = (start..end).collect();
            run.sort_by_key(|&k| fresh[k].0);
            let mut text = String::new();
            for &k in &run {
                let (i, row) = (fresh[k].0, rows[k].as_deref());
                csv_line(&mut text, self.grid[i], self.omega_per_rpm, nh, row);
                bytes.clear();
                match row {
                    Some(a) => {
                        self.converged += 1;
                        npy::push_f64(&mut bytes, a.iter().copied());
                    }
                    None => npy::push_f64(&mut bytes, std::iter::repeat_n(f64::NAN, nh + 1)),
                }
                let at = self.header_len + (i * (nh + 1) * 8) as u64;
                self.npy
                    .write_all_at(&bytes, at)
                    .map_err(|e| crate::error::Error::io(&tmp, e))?;
            }
            let lo = fresh[run[0]].0;
            let path = self.dir.join(format!(".harmonics-rows-{lo}"));
            std::fs::write(&path, text).map_err(|e| crate::error::Error::io(&path, e))?;
            self.fragments.push((lo, path));
            start = end;
        }
        self.output_s += started.elapsed().as_secs_f64();
        Ok(())
    }

    /// Ends the map: harmonics.csv joined from its fragments (which are removed),
    /// harmonics.npy synced, both renamed into place, then harmonics.json (its alternates'
    /// amplitudes, computed a chunk at a time, kept in a scratch file until it is written).
    /// Returns the report, without the alternates (they are in harmonics.json).
    pub fn finish(
        mut self,
        result: crate::sweep::coarse_fine::ChunkedResult,
    ) -> Result<HarmonicsReport> {
        let started = Instant::now();
        let p = self.provenance.clone();
        if let Some(i) = self.seen.iter().position(|s| !s) {
            return Err(crate::error::Error::ResultFile {
                path: self.npy_path.display().to_string(),
                message: format!("no row was solved at Omega = {}", self.grid[i]),
            });
        }
        let tmp = crate::results::write::temp_path(&self.npy_path);
        self.npy
            .sync_all()
            .and_then(|_| std::fs::rename(&tmp, &self.npy_path))
            .map_err(|e| crate::error::Error::io(&self.npy_path, e))?;
        self.fragments.sort_by_key(|f| f.0);
        let header = format!("{}\n", self.columns.join(","));
        crate::results::write::write_streamed(&self.dir.join("harmonics.csv"), |w| {
            std::io::Write::write_all(w, header.as_bytes())?;
            for (_, path) in &self.fragments {
                std::io::copy(&mut std::fs::File::open(path)?, w)?;
            }
            Ok(())
        })?;
        for (_, path) in &self.fragments {
            std::fs::remove_file(path).map_err(|e| crate::error::Error::io(path, e))?;
        }
        let mut alternates = Spill::create(&self.dir.join(".harmonics-alternates"))?;
        let mut points = result.alternates.into_sorted()?.peekable();
        while points.peek().is_some() {
            let part = points
                .by_ref()
                .take(ALTERNATES_PART)
                .collect::<Result<Vec<_>>>()?;
            let amplitudes: Vec<Alternate> = part
                .par_iter()
                .map(|a| Alternate {
                    omega: a.omega,
                    direction: a.branch.as_str(),
                    d2_amp: amplitudes(
                        &p.params,
                        a.omega,
                        &p.settings,
                        &a.solution.coeffs,
                        &p.signal,
                    ),
                })
                .collect();
            for a in &amplitudes {
                alternates.push(a)?;
            }
        }
        alternates.finish()?;
        let mut report = HarmonicsReport::new(
            p,
            self.columns,
            self.converged,
            result.counts.clone(),
            result.timings.clone(),
            result.multiplicities.clone(),
            Listed::Spilled(alternates.clone()),
        );
        report.output_s = self.output_s + started.elapsed().as_secs_f64();
        write_json(&self.dir.join("harmonics.json"), &report)?;
        alternates.remove()?;
        // The scratch file is gone: the report returned lists no alternates (harmonics.json
        // has them), as the streamed sweeps' reports do with their spilled lists.
        report.alternates = Listed::Held(Vec::new());
        Ok(report)
    }
}
