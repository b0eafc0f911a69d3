//! What the plots draw, read from the CSV files our commands write or built in memory.
//!
//! - sweep.csv / harmonics.csv: `omega, [direction,] converged, ...columns`
//!   ([`crate::results::SweepTable`]; the bifurcation labels from the sibling sweep.json);
//! - atlas.csv: long format `omega, <param>, converged, iterations, ...` ([`AtlasData`]);
//! - time histories: `tau, method, excitation, d1p, tf, d2` ([`TimeHistoryData`]).

use crate::error::{Error, Result};
use crate::params::Params;
use crate::results::write::Table;
use crate::results::{LabelKind, SpecialPoint};
use std::path::Path;

fn missing(path: &Path, column: &str, what: &str) -> Error {
    Error::ResultFile {
        path: path.display().to_string(),
        message: format!("no column `{column}`: a {what} needs it"),
    }
}

fn parse_bool(s: &str) -> bool {
    matches!(s, "true" | "1" | "yes")
}

fn label_kind(s: &str) -> Option<LabelKind> {
    [
        LabelKind::Fold,
        LabelKind::PeriodDoubling,
        LabelKind::NeimarkSacker,
        LabelKind::BranchPoint,
    ]
    .into_iter()
    .find(|k| k.as_str() == s)
}

/// The labels recorded in the sweep.json next to a sweep.csv (none when it has none).
pub fn sibling_labels(path: &Path) -> Vec<SpecialPoint> {
    let Some(dir) = path.parent() else {
        return Vec::new();
    };
    let Ok(text) = std::fs::read_to_string(dir.join("sweep.json")) else {
        return Vec::new();
    };
    let Ok(v) = serde_json::from_str::<serde_json::Value>(&text) else {
        return Vec::new();
    };
    v.pointer("/stability/labels")
        .and_then(|l| l.as_array())
        .map(|a| {
            a.iter()
                .filter_map(|l| {
                    Some(SpecialPoint {
                        kind: label_kind(l.get("kind")?.as_str()?)?,
                        omega: l.get("omega")?.as_f64()?,
                        s: l.get("s").and_then(|s| s.as_f64()).unwrap_or(0.0),
                    })
                })
                .collect()
        })
        .unwrap_or_default()
}

/// An Ω × parameter atlas, in long format.
#[derive(Debug, Clone)]
pub struct AtlasData {
    /// The parameter's name (atlas.csv's second column: tm, tp, i1, zeta, mu-k, sigma).
    pub param: String,
    /// Ω of each cell (eq. 2i), one per row.
    pub omega: Vec<f64>,
    /// The parameter's value of each cell, one per row.
    pub value: Vec<f64>,
    /// Whether each cell's solution converged (cells that did not are drawn grey).
    pub converged: Vec<bool>,
    /// The drawn field (d2_rms by default).
    pub field: String,
    /// The `field` column, one value per row.
    pub z: Vec<f64>,
}

impl AtlasData {
    /// Reads atlas.csv: `omega, <param>, converged, ...`; `field` picks the coloured column.
    pub fn from_table(t: &Table, path: &Path, field: &str) -> Result<AtlasData> {
        if t.header.len() < 3 || t.header[0] != "omega" {
            return Err(Error::ResultFile {
                path: path.display().to_string(),
                message: "an atlas.csv starts with the columns omega, <parameter>, converged"
                    .into(),
            });
        }
        let param = t.header[1].clone();
        Ok(AtlasData {
            omega: t.f64_column("omega").expect("checked"),
            value: t.f64_column(&param).expect("header"),
            converged: t
                .str_column("converged")
                .ok_or_else(|| missing(path, "converged", "atlas"))?
                .into_iter()
                .map(parse_bool)
                .collect(),
            z: t.f64_column(field)
                .ok_or_else(|| missing(path, field, "atlas heat map"))?,
            field: field.to_string(),
            param,
        })
    }

    /// The distinct Ω of the cells, ascending.
    pub fn omega_axis(&self) -> Vec<f64> {
        axis_values(&self.omega)
    }

    /// The distinct parameter values of the cells, ascending.
    pub fn value_axis(&self) -> Vec<f64> {
        axis_values(&self.value)
    }
}

/// The distinct finite values of `v`, ascending (values within 1e-12 relative are one).
pub fn axis_values(v: &[f64]) -> Vec<f64> {
    let mut u: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
    u.sort_by(f64::total_cmp);
    u.dedup_by(|a, b| (*a - *b).abs() <= 1e-12 * (1.0 + b.abs()));
    u
}

/// Time histories, one or more methods (mhbm, tanh, coulomb, analytic, ...).
#[derive(Debug, Clone, Default)]
pub struct TimeHistoryData {
    /// The excitation frequency, when known (for τ in periods and the spectrum's orders).
    pub omega: Option<f64>,
    /// One series per method, in the order the rows first name them.
    pub series: Vec<TimeSeries>,
}

/// One method's time history.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TimeSeries {
    /// The method's name, as in the `method` column (mhbm, tanh, coulomb, analytic, ...).
    pub method: String,
    /// Dimensionless time τ of each sample (eq. 2j).
    pub tau: Vec<f64>,
    /// Excitation torque T_e over T_sf (the right side of eq. 3a), per sample.
    pub excitation: Vec<f64>,
    /// δ1' = θ1' − θ2', the slip velocity across the friction interface (eq. 4a), per sample.
    pub d1p: Vec<f64>,
    /// Friction torque T_f = f(δ1') over T_sf (eq. 4b), per sample.
    pub tf: Vec<f64>,
    /// δ2 = θ2, the downstream relative displacement (eq. 4b), per sample.
    pub d2: Vec<f64>,
}

impl TimeSeries {
    /// The MHBM solution over `periods` periods, from its waveforms at N samples.
    pub fn from_waveforms(
        method: &str,
        omega: f64,
        w: &crate::results::Waveforms,
        periods: usize,
    ) -> TimeSeries {
        let n = w.d1p.len();
        let period = std::f64::consts::TAU / omega;
        let mut s = TimeSeries {
            method: method.to_string(),
            ..Default::default()
        };
        for p in 0..periods {
            for k in 0..n {
                s.tau.push((p as f64 + k as f64 / n as f64) * period);
                s.excitation.push(w.excitation[k]);
                s.d1p.push(w.d1p[k]);
                s.tf.push(w.tf[k]);
                s.d2.push(w.d2[k]);
            }
        }
        // Close the last period so the curve spans whole periods.
        s.tau.push(periods as f64 * period);
        s.excitation.push(w.excitation[0]);
        s.d1p.push(w.d1p[0]);
        s.tf.push(w.tf[0]);
        s.d2.push(w.d2[0]);
        s
    }
}

impl TimeHistoryData {
    /// Reads `tau, method, excitation, d1p, tf, d2` (the `time` command's CSV). Ω is taken
    /// from an `omega` column when present.
    pub fn from_table(t: &Table, path: &Path) -> Result<TimeHistoryData> {
        let get = |c: &str| {
            t.f64_column(c)
                .ok_or_else(|| missing(path, c, "time history"))
        };
        let tau = get("tau")?;
        let excitation = get("excitation")?;
        let d1p = get("d1p")?;
        let tf = get("tf")?;
        let d2 = get("d2")?;
        let method = t
            .str_column("method")
            .ok_or_else(|| missing(path, "method", "time history"))?;
        let omega = t.f64_column("omega").and_then(|v| v.first().copied());
        let mut out = TimeHistoryData {
            omega,
            series: Vec::new(),
        };
        for i in 0..tau.len() {
            let m = method[i];
            let pos = match out.series.iter().position(|s| s.method == m) {
                Some(p) => p,
                None => {
                    out.series.push(TimeSeries {
                        method: m.to_string(),
                        ..Default::default()
                    });
                    out.series.len() - 1
                }
            };
            let s = &mut out.series[pos];
            s.tau.push(tau[i]);
            s.excitation.push(excitation[i]);
            s.d1p.push(d1p[i]);
            s.tf.push(tf[i]);
            s.d2.push(d2[i]);
        }
        if out.omega.is_none() {
            out.omega = omega_from_json(path);
        }
        Ok(out)
    }

    /// The CSV text of these series (`tau,method,excitation,d1p,tf,d2`).
    pub fn to_csv(&self) -> String {
        use crate::results::write::num;
        let mut s = String::from("tau,method,excitation,d1p,tf,d2\n");
        for ser in &self.series {
            for i in 0..ser.tau.len() {
                s.push_str(&format!(
                    "{},{},{},{},{},{}\n",
                    num(ser.tau[i]),
                    ser.method,
                    num(ser.excitation[i]),
                    num(ser.d1p[i]),
                    num(ser.tf[i]),
                    num(ser.d2[i])
                ));
            }
        }
        s
    }
}

fn sibling_json(path: &Path) -> Option<serde_json::Value> {
    let dir = path.parent()?;
    for name in ["sweep.json", "atlas.json", "time.json", "harmonics.json"] {
        let p = dir.join(name);
        if let Ok(text) = std::fs::read_to_string(&p) {
            if let Ok(v) = serde_json::from_str::<serde_json::Value>(&text) {
                return Some(v);
            }
        }
    }
    None
}

/// The parameters recorded in the JSON next to a CSV (sweep.json, atlas.json, ...), if any.
pub fn sibling_params(path: &Path) -> Option<Params> {
    let v = sibling_json(path)?;
    serde_json::from_value(v.get("params")?.clone()).ok()
}

fn omega_from_json(path: &Path) -> Option<f64> {
    sibling_json(path)?.get("omega")?.as_f64()
}

/// A title for a re-rendered file: its parameters when the sibling JSON has them, else its name.
pub fn title_for(path: &Path) -> String {
    match sibling_params(path) {
        Some(p) => crate::render::style::params_title(&p, 0),
        None => path.display().to_string(),
    }
}
