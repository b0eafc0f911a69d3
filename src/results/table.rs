//! The results table of a frequency response: one row per (branch, Ω), the columns of
//! sweep.csv (and of harmonics.csv, which holds a subset). The `sweep` command writes it with
//! [`SweepTable::to_csv`]; `plot` reads any such file back with [`SweepTable::from_csv`]; the
//! plots draw it.

use super::write::{num, Table};
use super::{Summary, Waveforms};
use crate::error::{Error, InvalidInput, Result};
use crate::model::Law;
use crate::params::{HbmSettings, Params, System};
use crate::stability::Stability;
use crate::sweep::arclength::ArclengthResult;
use crate::sweep::SweepResult;
use rayon::prelude::*;
use std::collections::BTreeMap;
use std::path::Path;

/// A column of sweep.csv. The README documents their meaning; [`Column::name`] is the header.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Column {
    /// Ω, the dimensionless excitation frequency, eq. (2i).
    Omega,
    /// The branch: "up" or "down" (an arclength row: the local direction of Ω on its curve).
    Direction,
    /// Whether Newton converged at this point (a row that did not holds its last iterate).
    Converged,
    /// Newton iterations (eq. 29-30).
    Iterations,
    /// ‖R‖ at the solution.
    Residual,
    /// max δ1' over one period of N samples (δ' for the one-mass systems), eq. (4).
    D1pMax,
    /// min δ1' over one period.
    D1pMin,
    /// The mean of δ1' over one period.
    D1pMean,
    /// max δ2 over one period (δ, x for the one-mass systems), eq. (4).
    D2Max,
    /// min δ2 over one period.
    D2Min,
    /// The mean of δ2 over one period.
    D2Mean,
    /// sqrt(mean(δ2²)), the mean included.
    D2Rms,
    /// The rms of δ2 without its mean.
    D2RmsAc,
    /// max of the friction torque T_f = f(δ1') over one period (units of T_sf, eq. 2e-h).
    TfMax,
    /// min of T_f = f(δ1') over one period.
    TfMin,
    /// The share of samples in (regularised) stick: |δ1'| below [`Law::stick_threshold`].
    StickFraction,
    /// |b_n| of δ2, n = 0..=nh.
    D2Amp(usize),
    /// Den Hartog's magnification factor x0/(T_p/K).
    Magnification,
    /// Floquet stability: true, false, or `nan` where not computed.
    Stable,
    /// max |μ| of the Floquet multipliers.
    MaxMultiplier,
    /// The scaled arclength of an arclength sweep (`s`).
    Arclength,
}

/// The fixed columns and their headers.
const NAMES: [(Column, &str); 20] = [
    (Column::Omega, "omega"),
    (Column::Direction, "direction"),
    (Column::Converged, "converged"),
    (Column::Iterations, "iterations"),
    (Column::Residual, "residual"),
    (Column::D1pMax, "d1p_max"),
    (Column::D1pMin, "d1p_min"),
    (Column::D1pMean, "d1p_mean"),
    (Column::D2Max, "d2_max"),
    (Column::D2Min, "d2_min"),
    (Column::D2Mean, "d2_mean"),
    (Column::D2Rms, "d2_rms"),
    (Column::D2RmsAc, "d2_rms_ac"),
    (Column::TfMax, "tf_max"),
    (Column::TfMin, "tf_min"),
    (Column::StickFraction, "stick_fraction"),
    (Column::Magnification, "magnification"),
    (Column::Stable, "stable"),
    (Column::MaxMultiplier, "max_multiplier"),
    (Column::Arclength, "s"),
];

impl Column {
    /// The csv header of the column.
    pub fn name(self) -> String {
        match self {
            Column::D2Amp(n) => format!("d2_amp_{n}"),
            c => NAMES
                .iter()
                .find(|(k, _)| *k == c)
                .map(|(_, n)| n.to_string())
                .expect("every fixed column is named"),
        }
    }

    /// The column of a csv header; None for a header this crate does not write.
    pub fn parse(name: &str) -> Option<Column> {
        if let Some(n) = name.strip_prefix("d2_amp_") {
            return n.parse().ok().map(Column::D2Amp);
        }
        NAMES.iter().find(|(_, n)| *n == name).map(|(c, _)| *c)
    }

    /// The columns a [`Summary`] fills, in the csv order: the extremes, means and rms, the
    /// stick fraction, |b_0|..|b_nh|, and `magnification` for Den Hartog.
    pub fn summary_columns(harmonics: usize, magnification: bool) -> Vec<Column> {
        let mut cols = vec![
            Column::D1pMax,
            Column::D1pMin,
            Column::D1pMean,
            Column::D2Max,
            Column::D2Min,
            Column::D2Mean,
            Column::D2Rms,
            Column::D2RmsAc,
            Column::TfMax,
            Column::TfMin,
            Column::StickFraction,
        ];
        cols.extend((0..=harmonics).map(Column::D2Amp));
        if magnification {
            cols.push(Column::Magnification);
        }
        cols
    }

    /// Whether the column holds numbers (the others: direction, converged, stable).
    pub fn is_numeric(self) -> bool {
        !matches!(self, Column::Direction | Column::Converged | Column::Stable)
    }
}

impl std::fmt::Display for Column {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.name())
    }
}

/// A waveform whose maximum, minimum and mean over a period are columns.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Signal {
    /// δ1' (δ' for the one-mass systems).
    D1p,
    /// δ2 (δ, x).
    D2,
}

impl Signal {
    /// The column prefix: `d1p` or `d2`.
    pub fn prefix(self) -> &'static str {
        match self {
            Signal::D1p => "d1p",
            Signal::D2 => "d2",
        }
    }

    /// The column of the signal's maximum over a period.
    pub fn max(self) -> Column {
        match self {
            Signal::D1p => Column::D1pMax,
            Signal::D2 => Column::D2Max,
        }
    }

    /// The column of the signal's minimum over a period.
    pub fn min(self) -> Column {
        match self {
            Signal::D1p => Column::D1pMin,
            Signal::D2 => Column::D2Min,
        }
    }

    /// The column of the signal's mean over a period.
    pub fn mean(self) -> Column {
        match self {
            Signal::D1p => Column::D1pMean,
            Signal::D2 => Column::D2Mean,
        }
    }
}

/// How finely N resolves the smoothed friction reversal over a sweep (sweep.json's
/// `regularisation`; see [`crate::results::summary::samples_per_reversal`]).
#[derive(Debug, Clone, serde::Serialize)]
pub struct Regularisation {
    /// The fewest samples across a friction reversal over all points (None: no reversal).
    pub min_samples_per_reversal: Option<f64>,
    /// Points where a reversal is narrower than one sample: lower σ or raise N there.
    pub under_resolved_points: usize,
    /// What to change (σ or N) when some point is under-resolved; None when none is.
    pub advice: Option<String>,
}

impl Regularisation {
    /// From the samples per reversal of every point that has a reversal.
    fn from_samples(
        per_point: impl IntoIterator<Item = f64>,
        params: &Params,
        samples: usize,
    ) -> Self {
        let mut acc = ReversalCount::default();
        for spr in per_point {
            acc.add(spr);
        }
        acc.finish(params, samples)
    }
}

/// The fewest samples per friction reversal and the under-resolved points, counted one point
/// at a time (a streamed sweep's [`Regularisation`]).
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct ReversalCount {
    min_spr: Option<f64>,
    under: usize,
}

impl ReversalCount {
    /// Counts one point's samples per reversal.
    pub(crate) fn add(&mut self, spr: f64) {
        self.min_spr = Some(self.min_spr.map_or(spr, |m: f64| m.min(spr)));
        if spr < 1.0 {
            self.under += 1;
        }
    }

    /// The regularisation block of the points counted.
    pub(crate) fn finish(self, params: &Params, samples: usize) -> Regularisation {
        let (min_spr, under) = (self.min_spr, self.under);
        let advice = (under > 0).then(|| {
            format!(
                "at {under} points the smoothed friction reversal is narrower than one of the N = {} \
                 samples (sigma = {}): lower sigma in proportion to the slip velocity, or raise --samples",
                samples, params.sigma
            )
        });
        Regularisation {
            min_samples_per_reversal: min_spr,
            under_resolved_points: under,
            advice,
        }
    }
}

/// A frequency response: one row per (branch, Ω), the columns of sweep.csv.
///
/// Every number is finite or NaN (a value the csv writes as `nan`), so a table built from a
/// sweep and the same table read back from its csv are equal.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SweepTable {
    /// The columns in csv order.
    pub header: Vec<Column>,
    /// Ω of each row, eq. (2i).
    pub omega: Vec<f64>,
    /// The `direction` column ("up"/"down"); empty strings where the file has none.
    pub branch: Vec<String>,
    /// The `converged` column: whether Newton converged at the row's point.
    pub converged: Vec<bool>,
    /// The `stable` column: `None` where it is `nan` or absent.
    pub stable: Vec<Option<bool>>,
    /// Every other numeric column.
    numbers: BTreeMap<Column, Vec<f64>>,
    /// nh: the number of d2_amp_n columns minus one.
    pub harmonics: usize,
    /// The rows are an arclength curve (an `s` column): drawn in row order, never sorted by Ω,
    /// because the curve turns back at folds.
    pub arclength: bool,
}

fn missing(path: &Path, column: &str, what: &str) -> Error {
    Error::ResultFile {
        path: path.display().to_string(),
        message: format!("no column `{column}`: a {what} needs it"),
    }
}

fn parse_bool(s: &str) -> bool {
    matches!(s, "true" | "1" | "yes")
}

/// A number as the csv holds it: non-finite values are written, and read back, as NaN.
fn as_written(x: f64) -> f64 {
    if x.is_finite() {
        x
    } else {
        f64::NAN
    }
}

/// One row of a table under construction.
pub(crate) struct Row<'a> {
    pub(crate) omega: f64,
    pub(crate) branch: &'a str,
    pub(crate) converged: bool,
    pub(crate) iterations: usize,
    pub(crate) residual: f64,
    pub(crate) summary: Summary,
    pub(crate) stability: Option<&'a Stability>,
    pub(crate) arclength: Option<f64>,
}

impl<'a> Row<'a> {
    /// The row of a point of an arclength curve, its summary computed (the held table and
    /// the streamed one build their rows here).
    pub(crate) fn of_arclength(
        p: &'a crate::sweep::arclength::ContinuationPoint,
        summary: Summary,
    ) -> Row<'a> {
        Row {
            omega: p.omega,
            branch: p.branch().as_str(),
            converged: p.converged,
            iterations: p.iterations,
            residual: p.residual,
            summary,
            stability: p.stability.as_ref(),
            arclength: Some(p.s),
        }
    }
}

impl SweepTable {
    /// An empty table with these columns.
    pub(crate) fn with_header(header: Vec<Column>) -> SweepTable {
        let numbers = header
            .iter()
            .filter(|c| c.is_numeric() && **c != Column::Omega)
            .map(|&c| (c, Vec::new()))
            .collect();
        let harmonics = (0..)
            .take_while(|n| header.contains(&Column::D2Amp(*n)))
            .count()
            .saturating_sub(1);
        SweepTable {
            arclength: header.contains(&Column::Arclength),
            harmonics,
            header,
            numbers,
            ..Default::default()
        }
    }

    /// The header of sweep.csv: the contract's columns, `stable`, `max_multiplier`, and `s`
    /// after them for an arclength sweep.
    pub(crate) fn sweep_header(
        harmonics: usize,
        magnification: bool,
        arclength: bool,
    ) -> Vec<Column> {
        let mut h = vec![
            Column::Omega,
            Column::Direction,
            Column::Converged,
            Column::Iterations,
            Column::Residual,
        ];
        h.extend(Column::summary_columns(harmonics, magnification));
        h.extend([Column::Stable, Column::MaxMultiplier]);
        if arclength {
            h.push(Column::Arclength);
        }
        h
    }

    pub(crate) fn push(&mut self, r: Row) {
        self.omega.push(r.omega);
        self.branch.push(r.branch.to_string());
        self.converged.push(r.converged);
        self.stable.push(r.stability.map(|s| s.stable));
        let magnification = r.summary.magnification.unwrap_or(f64::NAN);
        let s = &r.summary;
        for (&c, v) in self.numbers.iter_mut() {
            let x = match c {
                Column::Iterations => r.iterations as f64,
                Column::Residual => r.residual,
                Column::D1pMax => s.d1p_max,
                Column::D1pMin => s.d1p_min,
                Column::D1pMean => s.d1p_mean,
                Column::D2Max => s.d2_max,
                Column::D2Min => s.d2_min,
                Column::D2Mean => s.d2_mean,
                Column::D2Rms => s.d2_rms,
                Column::D2RmsAc => s.d2_rms_ac,
                Column::TfMax => s.tf_max,
                Column::TfMin => s.tf_min,
                Column::StickFraction => s.stick_fraction,
                Column::D2Amp(n) => s.d2_amp.get(n).copied().unwrap_or(f64::NAN),
                Column::Magnification => magnification,
                Column::MaxMultiplier => r.stability.map_or(f64::NAN, |s| s.max_multiplier),
                Column::Arclength => r.arclength.unwrap_or(f64::NAN),
                Column::Omega | Column::Direction | Column::Converged | Column::Stable => {
                    unreachable!("not a number column")
                }
            };
            v.push(as_written(x));
        }
    }

    /// The table of a grid sweep as sweep.csv holds it, with the Floquet stability of each
    /// point where given (`stable`, `max_multiplier`; `nan` otherwise), and how finely N
    /// resolved the friction reversals on the way.
    pub fn from_grid(
        result: &SweepResult,
        params: &Params,
        settings: &HbmSettings,
        stability: Option<&[Option<Stability>]>,
    ) -> (SweepTable, Regularisation) {
        let law = Law::of(params);
        let magnification = params.system == System::DenHartog;
        let mut table =
            SweepTable::with_header(Self::sweep_header(settings.harmonics, magnification, false));
        let mut reversals = Vec::new();
        for (i, p) in result.points.iter().enumerate() {
            let wf = Waveforms::from_coeffs(params, p.omega, settings, &p.solution.coeffs);
            // The friction's argument is δ1' (torsional) or δ' (Den Hartog): the d1p samples.
            reversals.extend(super::summary::samples_per_reversal(&wf.d1p, &law));
            table.push(Row {
                omega: p.omega,
                branch: p.branch.as_str(),
                converged: p.solution.converged(),
                iterations: p.solution.iterations,
                residual: p.solution.residual,
                summary: Summary::from_waveforms(params, &wf),
                stability: stability.and_then(|st| st[i].as_ref()),
                arclength: None,
            });
        }
        let regularisation = Regularisation::from_samples(reversals, params, settings.samples);
        (table, regularisation)
    }

    /// The table of an arclength sweep: the curves' points in order, `s` last. Each curve's
    /// own parameters give its columns; `params` the friction law the reversals are judged by.
    pub fn from_arclength(
        result: &ArclengthResult,
        params: &Params,
        settings: &HbmSettings,
    ) -> (SweepTable, Regularisation) {
        let law = Law::of(params);
        let magnification = params.system == System::DenHartog;
        let mut table =
            SweepTable::with_header(Self::sweep_header(settings.harmonics, magnification, true));
        let mut reversals = Vec::new();
        for c in &result.curves {
            let rows: Vec<(Summary, Option<f64>)> = c
                .points
                .par_iter()
                .map(|p| {
                    let wf = Waveforms::from_coeffs(&c.params, p.omega, settings, &p.coeffs);
                    let spr = super::summary::samples_per_reversal(&wf.d1p, &law);
                    (Summary::from_waveforms(&c.params, &wf), spr)
                })
                .collect();
            for (p, (summary, spr)) in c.points.iter().zip(rows) {
                reversals.extend(spr);
                table.push(Row::of_arclength(p, summary));
            }
        }
        let regularisation = Regularisation::from_samples(reversals, params, settings.samples);
        (table, regularisation)
    }

    /// The summary columns of a sweep (no stability columns), each point's summary taken
    /// directly from its coefficients.
    pub fn from_sweep(result: &SweepResult, params: &Params, settings: &HbmSettings) -> SweepTable {
        let mut header = vec![Column::Omega, Column::Direction, Column::Converged];
        header.extend(Column::summary_columns(settings.harmonics, true));
        header.extend([Column::Iterations, Column::Residual]);
        let mut table = SweepTable::with_header(header);
        for p in &result.points {
            table.push(Row {
                omega: p.omega,
                branch: p.branch.as_str(),
                converged: p.solution.converged(),
                iterations: p.solution.iterations,
                residual: p.solution.residual,
                summary: Summary::from_coeffs(params, p.omega, settings, &p.solution.coeffs),
                stability: None,
                arclength: None,
            });
        }
        table
    }

    /// Reads a sweep.csv-shaped table (also harmonics.csv). `omega` and `converged` are
    /// required; columns this crate does not write are skipped.
    pub fn from_table(t: &Table, path: &Path) -> Result<SweepTable> {
        let omega = t
            .f64_column("omega")
            .ok_or_else(|| missing(path, "omega", "frequency response"))?;
        let converged: Vec<bool> = t
            .str_column("converged")
            .ok_or_else(|| missing(path, "converged", "frequency response"))?
            .into_iter()
            .map(parse_bool)
            .collect();
        let header: Vec<Column> = t.header.iter().filter_map(|h| Column::parse(h)).collect();
        let mut table = SweepTable::with_header(header);
        table.branch = t
            .str_column("direction")
            .map(|v| v.into_iter().map(str::to_string).collect())
            .unwrap_or_else(|| vec![String::new(); omega.len()]);
        table.stable = match t.str_column("stable") {
            Some(v) => v
                .into_iter()
                .map(|x| match x {
                    "true" => Some(true),
                    "false" => Some(false),
                    _ => None,
                })
                .collect(),
            None => vec![None; omega.len()],
        };
        for (c, v) in table.numbers.iter_mut() {
            *v = t.f64_column(&c.name()).expect("in the header");
        }
        table.omega = omega;
        table.converged = converged;
        Ok(table)
    }

    /// Reads a sweep.csv or harmonics.csv text.
    pub fn from_csv(text: &str, path: &Path) -> Result<SweepTable> {
        let t = Table::parse(text).map_err(|m| Error::ResultFile {
            path: path.display().to_string(),
            message: m,
        })?;
        SweepTable::from_table(&t, path)
    }

    /// The csv text: the header, then one line per row.
    pub fn to_csv(&self) -> String {
        let mut out = self.csv_header();
        for i in 0..self.omega.len() {
            self.csv_row(i, &mut out);
        }
        out
    }

    /// The csv header line, with its newline.
    pub fn csv_header(&self) -> String {
        let names: Vec<String> = self.header.iter().map(|c| c.name()).collect();
        let mut out = names.join(",");
        out.push('\n');
        out
    }

    /// Appends row `i` as a csv line, with its newline, to `out`.
    pub fn csv_row(&self, i: usize, out: &mut String) {
        let cells: Vec<String> = self
            .header
            .iter()
            .map(|&c| match c {
                Column::Omega => num(self.omega[i]),
                Column::Direction => self.branch[i].clone(),
                Column::Converged => self.converged[i].to_string(),
                Column::Stable => match self.stable[i] {
                    Some(s) => s.to_string(),
                    None => "nan".into(),
                },
                Column::Iterations => {
                    let x = self.numbers[&c][i];
                    if x.is_finite() {
                        (x as usize).to_string()
                    } else {
                        "nan".into()
                    }
                }
                c => num(self.numbers[&c][i]),
            })
            .collect();
        out.push_str(&cells.join(","));
        out.push('\n');
    }

    /// The csv headers, in order.
    pub fn column_names(&self) -> Vec<String> {
        self.header.iter().map(|c| c.name()).collect()
    }

    /// The number of rows.
    pub fn len(&self) -> usize {
        self.omega.len()
    }

    /// Whether the table has no rows.
    pub fn is_empty(&self) -> bool {
        self.omega.is_empty()
    }

    /// Whether the table has a column.
    pub fn has(&self, column: Column) -> bool {
        column == Column::Omega || self.numbers.contains_key(&column)
    }

    /// A numeric column, or an error naming it and the table's columns.
    pub fn column(&self, column: Column) -> Result<&[f64]> {
        if column == Column::Omega {
            return Ok(&self.omega);
        }
        self.numbers
            .get(&column)
            .map(|v| v.as_slice())
            .ok_or_else(|| {
                let mut names: Vec<String> = self.numbers.keys().map(|c| c.name()).collect();
                names.sort();
                Error::from(InvalidInput::new(
                    "column",
                    column.name(),
                    format!("one of the file's columns: {}", names.join(", ")),
                ))
            })
    }

    /// A numeric column by its csv header (`d2_rms`, `d2_amp_3`, ...).
    pub fn column_named(&self, name: &str) -> Result<&[f64]> {
        match Column::parse(name) {
            Some(c) => self.column(c),
            None => Err(InvalidInput::new("column", name, "a column of sweep.csv").into()),
        }
    }

    /// Row indices per branch, each sorted by Ω ascending. One unnamed branch when the file has
    /// no direction column. An arclength file's branches are its curves, in row order (a new
    /// curve starts where `s` falls back), named "curve k" when there are several.
    pub fn branches(&self) -> Vec<(String, Vec<usize>)> {
        if self.arclength {
            let s = &self.numbers[&Column::Arclength];
            let mut curves: Vec<Vec<usize>> = Vec::new();
            for i in 0..self.omega.len() {
                if i == 0 || s[i] < s[i - 1] {
                    curves.push(Vec::new());
                }
                curves.last_mut().expect("pushed").push(i);
            }
            let many = curves.len() > 1;
            return curves
                .into_iter()
                .enumerate()
                .map(|(k, idx)| {
                    let name = if many {
                        format!("curve {}", k + 1)
                    } else {
                        String::new()
                    };
                    (name, idx)
                })
                .collect();
        }
        let mut names: Vec<String> = Vec::new();
        for b in &self.branch {
            if !names.contains(b) {
                names.push(b.clone());
            }
        }
        names
            .into_iter()
            .map(|name| {
                let mut idx: Vec<usize> = (0..self.omega.len())
                    .filter(|&i| self.branch[i] == name)
                    .collect();
                idx.sort_by(|&a, &b| self.omega[a].total_cmp(&self.omega[b]));
                (name, idx)
            })
            .collect()
    }

    /// The Ω span of the data.
    pub fn omega_span(&self) -> (f64, f64) {
        span(&self.omega)
    }
}

/// The span of the finite values of `x`; (0, 1) when there are none.
pub fn span(x: &[f64]) -> (f64, f64) {
    let lo = x
        .iter()
        .copied()
        .filter(|v| v.is_finite())
        .fold(f64::INFINITY, f64::min);
    let hi = x
        .iter()
        .copied()
        .filter(|v| v.is_finite())
        .fold(f64::NEG_INFINITY, f64::max);
    if lo.is_finite() {
        (lo, hi)
    } else {
        (0.0, 1.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::eval::cpu::CpuEvaluator;
    use crate::params::{OmegaRange, System};
    use crate::sweep::{sweep, Direction, SweepConfig};

    /// The table a sweep builds and the one read back from its csv are the same, bit for bit:
    /// the plots drawn from either agree.
    #[test]
    fn a_grid_table_reads_back_from_its_csv_unchanged() {
        let params = Params {
            system: System::Duffing,
            ..Params::default()
        };
        let settings = HbmSettings::default();
        let cfg = SweepConfig {
            params: params.clone(),
            settings,
            range: OmegaRange::new(0.8, 1.2, 0.05).unwrap(),
            direction: Direction::Both,
        };
        let mut ev = CpuEvaluator::new(settings.samples, settings.harmonics);
        let result = sweep(&mut ev, &cfg).unwrap();
        let (built, _) = SweepTable::from_grid(&result, &params, &settings, None);
        let csv = built.to_csv();
        let read = SweepTable::from_csv(&csv, Path::new("sweep.csv")).unwrap();
        assert_eq!(read.to_csv(), csv);
        assert_eq!(read.header, built.header);
        assert_eq!(read.branch, built.branch);
        assert_eq!(read.converged, built.converged);
        assert_eq!(read.stable, built.stable);
        for &c in built.header.iter().filter(|c| c.is_numeric()) {
            let (a, b) = (built.column(c).unwrap(), read.column(c).unwrap());
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(a), bits(b), "{c}");
        }
        assert_eq!(read.harmonics, settings.harmonics);
    }

    #[test]
    fn every_column_parses_back_from_its_name() {
        let mut all = SweepTable::sweep_header(3, true, true);
        all.dedup();
        for c in all {
            assert_eq!(Column::parse(&c.name()), Some(c));
        }
        assert_eq!(Column::parse("d2_amp_x"), None);
        assert_eq!(Column::parse("unknown"), None);
    }
}
