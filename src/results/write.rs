//! Writers. Every output file is written whole or not at all: to a temporary file beside the
//! target, then renamed over it.

use super::Summary;
use crate::error::{Error, Result};
use std::io::Write;
use std::path::{Path, PathBuf};

/// Writes `bytes` to `path` atomically (temp file in the same folder, fsync, rename).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let tmp = temp_path(path);
    let res = (|| -> std::io::Result<()> {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if let Err(e) = res {
        let _ = std::fs::remove_file(&tmp);
        return Err(Error::io(path, e));
    }
    Ok(())
}

/// The temporary name used while `path` is written.
pub fn temp_path(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    path.with_file_name(format!(".{name}.{}.tmp", std::process::id()))
}

/// Commits a file written whole into [`temp_path`]`(path)`: flushes `file`, fsyncs it and
/// renames it to `path` (the row streams' last step; a failure names the file).
pub fn commit_temp(file: std::io::BufWriter<std::fs::File>, path: &Path) -> Result<()> {
    let tmp = temp_path(path);
    let f = file
        .into_inner()
        .map_err(|e| Error::io(&tmp, e.into_error()))?;
    f.sync_all()
        .and_then(|_| std::fs::rename(&tmp, path))
        .map_err(|e| Error::io(path, e))
}

/// Serialises `value` as pretty JSON, atomically. The text goes to the file as it is
/// formed, never whole in memory: a report may hold lists as long as the run (see
/// [`super::spill::Spill`]).
pub fn write_json<T: serde::Serialize>(path: &Path, value: &T) -> Result<()> {
    write_streamed(path, |w| {
        serde_json::to_writer_pretty(&mut *w, value).map_err(std::io::Error::other)?;
        w.write_all(b"\n")
    })
}

/// Writes `path` atomically from `fill`, which writes the bytes into a buffered temporary
/// file beside it (fsync, then rename; the temporary is removed on failure).
pub fn write_streamed(
    path: &Path,
    fill: impl FnOnce(&mut std::io::BufWriter<std::fs::File>) -> std::io::Result<()>,
) -> Result<()> {
    let tmp = temp_path(path);
    let res = (|| -> std::io::Result<()> {
        let mut w = std::io::BufWriter::new(std::fs::File::create(&tmp)?);
        fill(&mut w)?;
        let f = w.into_inner().map_err(|e| e.into_error())?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if let Err(e) = res {
        let _ = std::fs::remove_file(&tmp);
        return Err(Error::io(path, e));
    }
    Ok(())
}

/// The result columns after `omega,direction,converged,iterations,residual` (the contract of
/// sweep.csv), for nh harmonics; `magnification` is appended for Den Hartog.
pub fn result_columns(nh: usize, magnification: bool) -> Vec<String> {
    super::Column::summary_columns(nh, magnification)
        .into_iter()
        .map(|c| c.name())
        .collect()
}

/// A number as CSV text: shortest round-trip form (exponent notation for very small or large
/// magnitudes), `nan` for a missing value.
pub fn num(x: f64) -> String {
    if x.is_finite() {
        format!("{x:?}")
    } else {
        "nan".into()
    }
}

/// The result columns as numbers, in the order of [`result_columns`] (`magnification` last
/// where asked for; NaN where the summary has none).
pub fn result_numbers(s: &Summary, magnification: bool) -> Vec<f64> {
    let mut v = vec![
        s.d1p_max,
        s.d1p_min,
        s.d1p_mean,
        s.d2_max,
        s.d2_min,
        s.d2_mean,
        s.d2_rms,
        s.d2_rms_ac,
        s.tf_max,
        s.tf_min,
        s.stick_fraction,
    ];
    v.extend_from_slice(&s.d2_amp);
    if magnification {
        v.push(s.magnification.unwrap_or(f64::NAN));
    }
    v
}

/// The result values in the order of [`result_columns`], as CSV text.
pub fn result_values(s: &Summary, magnification: bool) -> Vec<String> {
    result_numbers(s, magnification)
        .into_iter()
        .map(num)
        .collect()
}

/// A minimal CSV reader for files this crate wrote (no quoting needed: no field has a comma).
#[derive(Debug, Clone)]
pub struct Table {
    /// The column names of the first non-empty line, trimmed.
    pub header: Vec<String>,
    /// The fields of each further non-empty line, trimmed, as many as the header has.
    pub rows: Vec<Vec<String>>,
}

impl Table {
    /// Reads and parses a CSV file; errs with [`Error::Io`] if it cannot be read and
    /// [`Error::ResultFile`] if it does not parse.
    pub fn read(path: &Path) -> Result<Table> {
        let text = std::fs::read_to_string(path).map_err(|e| match e.kind() {
            std::io::ErrorKind::InvalidData => Error::ResultFile {
                path: path.display().to_string(),
                message: "not a stickslip CSV (the file is binary, not text)".into(),
            },
            _ => Error::io(path, e),
        })?;
        Table::parse(&text).map_err(|m| Error::ResultFile {
            path: path.display().to_string(),
            message: format!("not a stickslip CSV ({m})"),
        })
    }

    /// Parses CSV text; errs (with the message) on an empty text or a row whose field count
    /// differs from the header's.
    pub fn parse(text: &str) -> std::result::Result<Table, String> {
        let mut lines = text.lines().filter(|l| !l.trim().is_empty());
        let header: Vec<String> = lines
            .next()
            .ok_or("empty CSV")?
            .split(',')
            .map(|s| s.trim().to_string())
            .collect();
        let mut rows = Vec::new();
        for (i, l) in lines.enumerate() {
            let r: Vec<String> = l.split(',').map(|s| s.trim().to_string()).collect();
            if r.len() != header.len() {
                return Err(format!(
                    "row {} has {} fields, the header {}",
                    i + 2,
                    r.len(),
                    header.len()
                ));
            }
            rows.push(r);
        }
        Ok(Table { header, rows })
    }

    /// The index of the column named `name`; None if the header has no such column.
    pub fn column(&self, name: &str) -> Option<usize> {
        self.header.iter().position(|h| h == name)
    }

    /// A numeric column (`nan` for unparsable cells).
    pub fn f64_column(&self, name: &str) -> Option<Vec<f64>> {
        let i = self.column(name)?;
        Some(
            self.rows
                .iter()
                .map(|r| r[i].parse::<f64>().unwrap_or(f64::NAN))
                .collect(),
        )
    }

    /// A text column.
    pub fn str_column(&self, name: &str) -> Option<Vec<&str>> {
        let i = self.column(name)?;
        Some(self.rows.iter().map(|r| r[i].as_str()).collect())
    }
}
