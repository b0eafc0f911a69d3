//! The dense harmonic map of Fig. 16 from a coarse-fine sweep: |b_n| of δ2 for n = 0..nh at
//! every Ω of the grid, as `stickslip harmonics` writes it (harmonics.csv, harmonics.npy,
//! harmonics.json).

use crate::error::Result;
use crate::eval::BackendInfo;
use crate::params::{HbmSettings, OmegaRange, Params};
use crate::results::npy;
use crate::results::write::{num, write_atomic, write_json};
use crate::results::Summary;
use crate::sweep::coarse_fine::{
    CoarseFineCounts, CoarseFineResult, CoarseFineTimings, Multiplicity,
};
use crate::sweep::Direction;
use rayon::prelude::*;
use serde::Serialize;
use std::path::Path;
use std::time::Instant;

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
    /// The other solutions found.
    pub alternates: Vec<Alternate>,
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
        // An engine case: Ω = omega_per_rpm·rpm, and an `rpm` column after `omega`.
        let rpm = |w: f64| omega_per_rpm.map(|f| (w / f * 1e9).round() / 1e9);
        let mut columns = vec!["omega".to_string()];
        if omega_per_rpm.is_some() {
            columns.push("rpm".into());
        }
        columns.push("converged".into());
        columns.extend((0..=nh).map(|n| signal.column(n)));
        let mut csv = columns.join(",");
        csv.push('\n');
        let mut grid_values = Vec::with_capacity(grid.len() * (nh + 1));
        for (&w, row) in grid.iter().zip(&rows) {
            csv.push_str(&num(w));
            if let Some(r) = rpm(w) {
                csv.push(',');
                csv.push_str(&num(r));
            }
            csv.push_str(if row.is_some() { ",true" } else { ",false" });
            match row {
                Some(a) => {
                    for &x in a {
                        csv.push(',');
                        csv.push_str(&num(x));
                    }
                    grid_values.extend_from_slice(a);
                }
                None => {
                    for _ in 0..=nh {
                        csv.push_str(",nan");
                    }
                    grid_values.extend(std::iter::repeat_n(f64::NAN, nh + 1));
                }
            }
            csv.push('\n');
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
        let report = HarmonicsReport {
            version: env!("CARGO_PKG_VERSION"),
            title,
            params,
            settings,
            omega: range,
            direction,
            backend,
            layout: format!(
                "harmonics.npy is float64 [{}, {}]: row i is omega[i] (harmonics.csv order, ascending), column n is |b_n| of {} (n = 0..{nh}); NaN where not converged",
                grid.len(),
                nh + 1,
                match &signal {
                    MapSignal::D2 => "d2".to_string(),
                    MapSignal::Twist { name, .. } => format!("the twist of spring {name}"),
                }
            ),
            columns,
            points: grid.len(),
            converged,
            coarse_factor,
            counts: result.counts.clone(),
            timings: result.timings.clone(),
            output_s: 0.0,
            multiplicities: result.multiplicities.clone(),
            alternates,
            signal,
        };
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
