//! The results of a torsional network (`system = "driveline"`): one period of every element's
//! motion ([`NetworkPeriod`], from the harmonic balance or from a time integration, so the two
//! compare one to one), its per-element numbers ([`ElementSummary`]) and the sweep.csv of a
//! driveline ([`DrivelineTable`]) with the columns the README lists:
//!
//! `omega,direction,converged,iterations,residual`, then `rpm` when the case gives engine_rpm,
//! then per clutch `NAME.slip_max,NAME.slip_min,NAME.slip_mean,NAME.torque_max,NAME.torque_min,
//! NAME.stick_fraction`, per spring `NAME.twist_max,NAME.twist_min,NAME.twist_mean,
//! NAME.twist_rms,NAME.twist_rms_ac,NAME.twist_amp_0..NAME.twist_amp_<nh>`, per inertia
//! `NAME.accel_rms_ac`, then `stable,max_multiplier`; an arclength trace adds `s`, the scaled
//! arclength, last (its rows are the curves' points in order, as for the built-in systems).

use super::spill::Listed;
use super::write::{num, write_atomic};
use crate::error::Result;
use crate::hbm::aft::Aft;
use crate::model::network::TwistKind;
use crate::model::{Law, Operators};
use crate::params::network::{Network, Node};
use crate::params::{HbmSettings, Params};
use crate::stability::labels::Label;
use crate::sweep::arclength::ArclengthResult;
use crate::sweep::SweepResult;
use serde::Serialize;
use std::path::Path;

/// One period of a network's motion at N samples.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct NetworkPeriod {
    /// Each clutch's slip θa' − θb' at the samples.
    pub slips: Vec<Vec<f64>>,
    /// Each clutch's torque T_sf·f(slip) at the samples.
    pub torques: Vec<Vec<f64>>,
    /// Each spring's twist θa − θb at the samples (the mean twist included; see `kinds`).
    pub twists: Vec<Vec<f64>>,
    /// Each inertia's angular acceleration at the samples.
    pub accels: Vec<Vec<f64>>,
    /// Whether each spring's mean twist is determined, arbitrary or drifting.
    #[serde(skip)]
    pub kinds: Vec<TwistKind>,
}

impl NetworkPeriod {
    /// The period of a harmonic-balance solution `coeffs` (nf slip signals) at Ω: the slips
    /// and torques by the AFT, every inertia by [`Network::response`].
    pub fn from_hbm(
        net: &Network,
        params: &Params,
        omega: f64,
        settings: &HbmSettings,
        coeffs: &[f64],
    ) -> NetworkPeriod {
        let nh = settings.harmonics;
        let dim = settings.coeffs_per_interface();
        let n = settings.samples;
        let aft = Aft::new(n);
        let mut ws = aft.scratch();
        let ops = Operators::new(params, omega, settings);
        let nf = net.n_interfaces();
        let mut slips = Vec::with_capacity(nf);
        let mut torques = Vec::with_capacity(nf);
        let mut torque_coeffs = vec![0.0; nf * dim];
        let mut tmp = vec![0.0; dim];
        for j in 0..nf {
            // The slip and the friction (for an exact law from its projection, `hbm::dlft`).
            let mut v = vec![0.0; n];
            let mut f = vec![0.0; n];
            crate::hbm::dlft::slip_and_friction(
                &ops, j, coeffs, &aft, &mut ws, &mut tmp, &mut v, &mut f,
            );
            let cap = net.clutches[j].capacity;
            f.iter_mut().for_each(|x| *x *= cap);
            aft.analyze(&f, &mut torque_coeffs[j * dim..(j + 1) * dim], &mut ws);
            slips.push(v);
            torques.push(f);
        }
        let resp = net.response(omega, nh, coeffs, &torque_coeffs);
        let kinds: Vec<TwistKind> = net
            .springs
            .iter()
            .map(|s| net.twist_kind(&s.ends, &resp.mean_speeds))
            .collect();
        let angle = |nd: Node, k: usize| nd.index().map_or(0.0, |i| resp.angles[i][k]);
        let twists = net
            .springs
            .iter()
            .map(|s| {
                let c: Vec<f64> = (0..dim)
                    .map(|k| angle(s.ends[0], k) - angle(s.ends[1], k))
                    .collect();
                let mut x = vec![0.0; n];
                aft.synthesize(&c, &mut x, &mut ws);
                x
            })
            .collect();
        let accels = resp
            .angles
            .iter()
            .map(|a| {
                // θ'' of harmonic h is −(hΩ)²·θ_h; the mean speed is constant.
                let mut c = vec![0.0; dim];
                for h in 1..=nh {
                    let w2 = (h as f64 * omega).powi(2);
                    c[2 * h - 1] = -w2 * a[2 * h - 1];
                    c[2 * h] = -w2 * a[2 * h];
                }
                let mut x = vec![0.0; n];
                aft.synthesize(&c, &mut x, &mut ws);
                x
            })
            .collect();
        NetworkPeriod {
            slips,
            torques,
            twists,
            accels,
            kinds,
        }
    }
}

/// The numbers of one clutch over a period.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ClutchSummary {
    /// max slip.
    pub slip_max: f64,
    /// min slip.
    pub slip_min: f64,
    /// The mean slip.
    pub slip_mean: f64,
    /// max torque.
    pub torque_max: f64,
    /// min torque.
    pub torque_min: f64,
    /// The share of samples in (regularised) stick, |slip| < [`Law::stick_threshold`].
    pub stick_fraction: f64,
}

/// The numbers of one spring over a period.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SpringSummary {
    /// max twist (`nan` where the mean twist is not determined).
    pub twist_max: f64,
    /// min twist.
    pub twist_min: f64,
    /// The mean twist.
    pub twist_mean: f64,
    /// sqrt(mean(twist²)), the mean included.
    pub twist_rms: f64,
    /// The rms of the twist without its mean (`nan` only where the ends drift apart).
    pub twist_rms_ac: f64,
    /// |b_n| of the twist, n = 0..=nh (|b_0| = |mean|).
    pub twist_amp: Vec<f64>,
}

/// Every element's numbers over one period.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ElementSummary {
    /// Per clutch, in file order.
    pub clutches: Vec<ClutchSummary>,
    /// Per spring.
    pub springs: Vec<SpringSummary>,
    /// Per inertia: the rms of its angular acceleration without the mean.
    pub accel_rms_ac: Vec<f64>,
}

fn mean(x: &[f64]) -> f64 {
    x.iter().sum::<f64>() / x.len() as f64
}

fn rms(x: &[f64]) -> f64 {
    (x.iter().map(|v| v * v).sum::<f64>() / x.len() as f64).sqrt()
}

fn rms_ac(x: &[f64]) -> f64 {
    let m = mean(x);
    (x.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / x.len() as f64).sqrt()
}

fn max(x: &[f64]) -> f64 {
    x.iter().copied().fold(f64::NEG_INFINITY, f64::max)
}

fn min(x: &[f64]) -> f64 {
    x.iter().copied().fold(f64::INFINITY, f64::min)
}

impl ElementSummary {
    /// The numbers of `period` (N samples, a power of two > 4·nh for the amplitudes).
    pub fn from_period(net: &Network, period: &NetworkPeriod, harmonics: usize) -> ElementSummary {
        let clutches = period
            .slips
            .iter()
            .zip(&period.torques)
            .zip(&net.clutches)
            .map(|((s, t), c)| {
                let threshold = Law::of_clutch(&c.law).stick_threshold();
                ClutchSummary {
                    slip_max: max(s),
                    slip_min: min(s),
                    slip_mean: mean(s),
                    torque_max: max(t),
                    torque_min: min(t),
                    stick_fraction: s.iter().filter(|v| v.abs() < threshold).count() as f64
                        / s.len() as f64,
                }
            })
            .collect();
        let n = period.twists.first().map_or(0, |t| t.len());
        let aft = (n >= 2 && n % 2 == 0).then(|| Aft::new(n));
        let springs = period
            .twists
            .iter()
            .zip(&period.kinds)
            .map(|(x, kind)| {
                let mut b = vec![0.0; 2 * harmonics + 1];
                if let Some(aft) = &aft {
                    aft.analyze(x, &mut b, &mut aft.scratch());
                }
                let mut amp: Vec<f64> = (0..=harmonics)
                    .map(|h| {
                        if h == 0 {
                            b[0].abs()
                        } else {
                            b[2 * h - 1].hypot(b[2 * h])
                        }
                    })
                    .collect();
                let mut s = SpringSummary {
                    twist_max: max(x),
                    twist_min: min(x),
                    twist_mean: mean(x),
                    twist_rms: rms(x),
                    twist_rms_ac: rms_ac(x),
                    twist_amp: Vec::new(),
                };
                match kind {
                    TwistKind::Determined => {}
                    TwistKind::Offset => {
                        s.twist_max = f64::NAN;
                        s.twist_min = f64::NAN;
                        s.twist_mean = f64::NAN;
                        s.twist_rms = f64::NAN;
                        amp[0] = f64::NAN;
                    }
                    TwistKind::Drifting => {
                        s = SpringSummary {
                            twist_max: f64::NAN,
                            twist_min: f64::NAN,
                            twist_mean: f64::NAN,
                            twist_rms: f64::NAN,
                            twist_rms_ac: f64::NAN,
                            twist_amp: Vec::new(),
                        };
                        amp.iter_mut().for_each(|a| *a = f64::NAN);
                    }
                }
                s.twist_amp = amp;
                s
            })
            .collect();
        ElementSummary {
            clutches,
            springs,
            accel_rms_ac: period.accels.iter().map(|a| rms_ac(a)).collect(),
        }
    }

    /// The per-element columns' headers, in the csv order.
    pub fn columns(net: &Network, harmonics: usize) -> Vec<String> {
        let mut cols = Vec::new();
        for c in &net.clutches {
            for q in [
                "slip_max",
                "slip_min",
                "slip_mean",
                "torque_max",
                "torque_min",
                "stick_fraction",
            ] {
                cols.push(format!("{}.{q}", c.name));
            }
        }
        for s in &net.springs {
            for q in [
                "twist_max",
                "twist_min",
                "twist_mean",
                "twist_rms",
                "twist_rms_ac",
            ] {
                cols.push(format!("{}.{q}", s.name));
            }
            for h in 0..=harmonics {
                cols.push(format!("{}.twist_amp_{h}", s.name));
            }
        }
        for name in &net.inertia_names {
            cols.push(format!("{name}.accel_rms_ac"));
        }
        cols
    }

    /// The values of [`ElementSummary::columns`], in that order.
    pub fn values(&self) -> Vec<f64> {
        let mut v = Vec::new();
        for c in &self.clutches {
            v.extend([
                c.slip_max,
                c.slip_min,
                c.slip_mean,
                c.torque_max,
                c.torque_min,
                c.stick_fraction,
            ]);
        }
        for s in &self.springs {
            v.extend([
                s.twist_max,
                s.twist_min,
                s.twist_mean,
                s.twist_rms,
                s.twist_rms_ac,
            ]);
            v.extend(&s.twist_amp);
        }
        v.extend(&self.accel_rms_ac);
        v
    }
}

/// One row of a driveline's sweep.csv.
#[derive(Debug, Clone, PartialEq)]
pub struct DrivelineRow {
    /// Ω.
    pub omega: f64,
    /// "up" or "down".
    pub direction: &'static str,
    /// Whether Newton converged (a row that did not holds its last iterate's numbers).
    pub converged: bool,
    /// Newton iterations.
    pub iterations: usize,
    /// ‖R‖.
    pub residual: f64,
    /// The engine speed, where the case gives engine_rpm.
    pub rpm: Option<f64>,
    /// The per-element numbers.
    pub elements: ElementSummary,
    /// Floquet stability (`None`: not computed, not converged, or undecided).
    pub stable: Option<bool>,
    /// max |μ| of the monodromy matrix (`nan` where not computed).
    pub max_multiplier: f64,
    /// The scaled arclength s of an arclength trace's point (the `s` column, last); `None` on
    /// a grid.
    pub arclength: Option<f64>,
}

/// A driveline's sweep table: the rows of sweep.csv and its header.
#[derive(Debug, Clone, PartialEq)]
pub struct DrivelineTable {
    /// The header, in order.
    pub header: Vec<String>,
    /// The clutches' names, in file order.
    pub clutches: Vec<String>,
    /// The springs' names.
    pub springs: Vec<String>,
    /// One row per (branch, Ω).
    pub rows: Vec<DrivelineRow>,
    /// Why some twist columns are `nan` (drifting or undetermined mean twists), for sweep.json.
    pub notes: Vec<String>,
    /// The folds and bifurcations of an arclength trace, `index` the row at the point (a
    /// fold) or just after it (the others); empty on a grid.
    pub labels: Vec<Label>,
}

impl DrivelineTable {
    /// The table of a grid sweep of `params`' network; `rpm` converts Ω to engine speed where
    /// the case gives one.
    pub fn from_grid(
        params: &Params,
        settings: &HbmSettings,
        result: &SweepResult,
        rpm: Option<&dyn Fn(f64) -> f64>,
        stability: bool,
    ) -> DrivelineTable {
        let net = params
            .network
            .as_ref()
            .expect("a driveline carries its network");
        let header = Self::header(net, settings, rpm.is_some());
        // The rows (with every converged point's Floquet verdict), in parallel.
        let mut rows: Vec<DrivelineRow> = {
            use rayon::prelude::*;
            result
                .points
                .par_iter()
                .map(|p| grid_row(net, params, settings, p, None, stability))
                .collect()
        };
        if let Some(f) = rpm {
            rows.iter_mut().for_each(|r| r.rpm = Some(f(r.omega)));
        }
        let notes = result
            .points
            .iter()
            .find(|p| p.solution.converged())
            .map(|p| twist_notes(net, params, settings, p.omega, &p.solution.coeffs))
            .unwrap_or_default();
        DrivelineTable {
            header,
            clutches: net.clutches.iter().map(|c| c.name.clone()).collect(),
            springs: net.springs.iter().map(|s| s.name.clone()).collect(),
            rows,
            notes,
            labels: Vec::new(),
        }
    }

    /// The table of an arclength trace of `params`' network: the curves' points as the rows,
    /// in the order traced (`direction` the local direction of Ω), the grid's columns with
    /// `s` last, each point's Floquet verdict (where computed), and the curves' labels.
    pub fn from_arclength(
        params: &Params,
        settings: &HbmSettings,
        result: &ArclengthResult,
        rpm: Option<&dyn Fn(f64) -> f64>,
    ) -> DrivelineTable {
        use rayon::prelude::*;
        let net = params
            .network
            .as_ref()
            .expect("a driveline carries its network");
        let mut header = Self::header(net, settings, rpm.is_some());
        header.push("s".into());
        let mut rows = Vec::with_capacity(result.points());
        let mut labels = Vec::new();
        for c in &result.curves {
            let summaries: Vec<ElementSummary> = c
                .points
                .par_iter()
                .map(|p| elements(net, params, settings, p.omega, &p.coeffs))
                .collect();
            let offset = rows.len();
            labels.extend(c.labels.iter().map(|l| Label {
                index: l.index + offset,
                ..l.clone()
            }));
            for (p, e) in c.points.iter().zip(summaries) {
                rows.push(arclength_row(p, rpm.map(|f| f(p.omega)), e));
            }
        }
        let notes = result
            .curves
            .iter()
            .find_map(|c| c.points.first())
            .map(|p| twist_notes(net, params, settings, p.omega, &p.coeffs))
            .unwrap_or_default();
        DrivelineTable {
            header,
            clutches: net.clutches.iter().map(|c| c.name.clone()).collect(),
            springs: net.springs.iter().map(|s| s.name.clone()).collect(),
            rows,
            notes,
            labels,
        }
    }

    /// The columns of a driveline's sweep.csv up to `max_multiplier` (`rpm` where the case
    /// gives engine speed).
    pub(super) fn header(net: &Network, settings: &HbmSettings, rpm: bool) -> Vec<String> {
        let mut header: Vec<String> = ["omega", "direction", "converged", "iterations", "residual"]
            .iter()
            .map(|s| s.to_string())
            .collect();
        if rpm {
            header.push("rpm".into());
        }
        header.extend(ElementSummary::columns(net, settings.harmonics));
        header.push("stable".into());
        header.push("max_multiplier".into());
        header
    }

    /// Whether a csv header is a driveline's (its per-element columns `NAME.slip_max` or
    /// `NAME.twist_rms`).
    pub fn is_driveline_header(header: &[String]) -> bool {
        header
            .iter()
            .any(|h| h.ends_with(".slip_max") || h.ends_with(".twist_rms"))
    }

    /// Reads a driveline sweep.csv back (for `plot`); errs naming a missing column.
    pub fn from_table(t: &super::write::Table) -> Result<DrivelineTable> {
        let names = |suffix: &str| -> Vec<String> {
            t.header
                .iter()
                .filter_map(|h| h.strip_suffix(suffix).map(str::to_string))
                .collect()
        };
        let clutches = names(".slip_max");
        let springs = names(".twist_rms");
        let inertias = names(".accel_rms_ac");
        let harmonics = springs.first().map_or(0, |s| {
            (0..)
                .take_while(|n| t.column(&format!("{s}.twist_amp_{n}")).is_some())
                .count()
                .saturating_sub(1)
        });
        let col = |name: &str| -> Result<usize> {
            t.column(name).ok_or_else(|| {
                crate::error::InvalidInput::new(
                    "columns",
                    format!("no {name}"),
                    "a driveline sweep.csv as `sweep` writes it",
                )
                .into()
            })
        };
        let f = |row: &[String], i: usize| row[i].parse::<f64>().unwrap_or(f64::NAN);
        let (omega, direction, converged) = (col("omega")?, col("direction")?, col("converged")?);
        let (iterations, residual) = (col("iterations")?, col("residual")?);
        let rpm = t.column("rpm");
        let arclength = t.column("s");
        let mut rows = Vec::with_capacity(t.rows.len());
        for r in &t.rows {
            let mut e = ElementSummary {
                clutches: Vec::new(),
                springs: Vec::new(),
                accel_rms_ac: Vec::new(),
            };
            for c in &clutches {
                let g = |q: &str| -> Result<f64> { Ok(f(r, col(&format!("{c}.{q}"))?)) };
                e.clutches.push(ClutchSummary {
                    slip_max: g("slip_max")?,
                    slip_min: g("slip_min")?,
                    slip_mean: g("slip_mean")?,
                    torque_max: g("torque_max")?,
                    torque_min: g("torque_min")?,
                    stick_fraction: g("stick_fraction")?,
                });
            }
            for s in &springs {
                let g = |q: &str| -> Result<f64> { Ok(f(r, col(&format!("{s}.{q}"))?)) };
                e.springs.push(SpringSummary {
                    twist_max: g("twist_max")?,
                    twist_min: g("twist_min")?,
                    twist_mean: g("twist_mean")?,
                    twist_rms: g("twist_rms")?,
                    twist_rms_ac: g("twist_rms_ac")?,
                    twist_amp: (0..=harmonics)
                        .map(|n| g(&format!("twist_amp_{n}")))
                        .collect::<Result<_>>()?,
                });
            }
            for i in &inertias {
                e.accel_rms_ac
                    .push(f(r, col(&format!("{i}.accel_rms_ac"))?));
            }
            rows.push(DrivelineRow {
                omega: f(r, omega),
                direction: if r[direction] == "down" { "down" } else { "up" },
                converged: r[converged] == "true",
                iterations: r[iterations].parse().unwrap_or(0),
                residual: f(r, residual),
                rpm: rpm.map(|i| f(r, i)),
                elements: e,
                stable: t.column("stable").and_then(|i| r[i].parse().ok()),
                max_multiplier: t.column("max_multiplier").map_or(f64::NAN, |i| f(r, i)),
                arclength: arclength.map(|i| f(r, i)),
            });
        }
        Ok(DrivelineTable {
            header: t.header.clone(),
            clutches,
            springs,
            rows,
            notes: Vec::new(),
            labels: Vec::new(),
        })
    }

    /// The csv text.
    pub fn to_csv(&self) -> String {
        let mut out = self.header.join(",");
        out.push('\n');
        for r in &self.rows {
            csv_row(r, &mut out);
        }
        out
    }

    /// Writes DIR/sweep.csv whole or not at all.
    pub fn write_csv(&self, dir: &Path) -> Result<()> {
        write_atomic(&dir.join("sweep.csv"), self.to_csv().as_bytes())
    }
}

/// Appends one row of a driveline's sweep.csv (its line ending included) to `out`.
pub fn csv_row(r: &DrivelineRow, out: &mut String) {
    let mut fields = vec![
        num(r.omega),
        r.direction.to_string(),
        r.converged.to_string(),
        r.iterations.to_string(),
        num(r.residual),
    ];
    if let Some(rpm) = r.rpm {
        fields.push(num(rpm));
    }
    fields.extend(r.elements.values().into_iter().map(num));
    fields.push(r.stable.map_or("nan".into(), |s| s.to_string()));
    fields.push(num(r.max_multiplier));
    if let Some(s) = r.arclength {
        fields.push(num(s));
    }
    out.push_str(&fields.join(","));
    out.push('\n');
}

/// The row of one grid point: its per-element numbers and, where `stability` and the point
/// converged, its Floquet verdict (the condensed Hill determinant, `stability::network`);
/// `rpm` the engine speed column's value, where the case gives one.
pub(super) fn grid_row(
    net: &Network,
    params: &Params,
    settings: &HbmSettings,
    p: &crate::sweep::SweepPoint,
    rpm: Option<f64>,
    stability: bool,
) -> DrivelineRow {
    let (stable, max_multiplier) = (stability && p.solution.converged())
        .then(|| {
            crate::stability::network::network_floquet(
                params,
                p.omega,
                settings,
                &p.solution.coeffs,
            )
            .ok()
        })
        .flatten()
        .map_or((None, f64::NAN), |f| (f.stable(), f.max_multiplier));
    DrivelineRow {
        omega: p.omega,
        direction: p.branch.as_str(),
        converged: p.solution.converged(),
        iterations: p.solution.iterations,
        residual: p.solution.residual,
        rpm,
        elements: elements(net, params, settings, p.omega, &p.solution.coeffs),
        stable,
        max_multiplier,
        arclength: None,
    }
}

/// The row of a point of an arclength curve, its element summaries `elements` computed
/// (the held table and the streamed one build their rows here).
pub(super) fn arclength_row(
    p: &crate::sweep::arclength::ContinuationPoint,
    rpm: Option<f64>,
    elements: ElementSummary,
) -> DrivelineRow {
    DrivelineRow {
        omega: p.omega,
        direction: p.branch().as_str(),
        converged: p.converged,
        iterations: p.iterations,
        residual: p.residual,
        rpm,
        elements,
        stable: p.stable(),
        max_multiplier: p.network_floquet.map_or(f64::NAN, |f| f.max_multiplier),
        arclength: Some(p.s),
    }
}

/// Ω per engine rpm where the case's grid is in engine speed (Ω = (cylinders/2)·rpm·2π/60).
pub(super) fn per_rpm(cylinders: Option<u32>) -> Option<f64> {
    cylinders.map(|c| c as f64 / 2.0 * std::f64::consts::TAU / 60.0)
}

/// The `rpm` column's value at Ω (to 9 decimals, so that a grid given in rpm reads back as
/// given).
pub(super) fn to_rpm(omega: f64, per_rpm: f64) -> f64 {
    (omega / per_rpm * 1e9).round() / 1e9
}

/// The converged rows whose Floquet analysis failed (`stable` empty): counted in the note.
fn undecided(table: &DrivelineTable) -> usize {
    table
        .rows
        .iter()
        .filter(|r| r.converged && r.stable.is_none())
        .count()
}

/// sweep.json's note on the `stable` and `max_multiplier` columns; `unknown`: the converged
/// points where the Floquet analysis failed.
pub(super) fn stability_note(net: &Network, unknown: usize, stability: bool) -> String {
    if !stability {
        return "--no-stability: stable and max_multiplier are nan".into();
    }
    let how = if crate::stability::network::growth_bound(net) == 0.0 {
        "true at every point by the energy bound: no clutch law falls, so no \
         perturbation's energy can grow (stability::network)"
    } else {
        "max_multiplier <= 1 + 1e-6"
    };
    format!(
        "stable: {how}; max_multiplier: the largest |μ| of the monodromy matrix of the whole \
         network, by an exponential splitting exact in the friction \
         (stability::network_monodromy; rotations of parts tied to ground by dampers or \
         clutches only are neutral and not counted){}",
        if unknown > 0 {
            format!("; at {unknown} converged points it failed (stable = nan)")
        } else {
            String::new()
        }
    )
}

/// The per-element numbers of one harmonic-balance solution `coeffs` at Ω.
pub(super) fn elements(
    net: &Network,
    params: &Params,
    settings: &HbmSettings,
    omega: f64,
    coeffs: &[f64],
) -> ElementSummary {
    let period = NetworkPeriod::from_hbm(net, params, omega, settings, coeffs);
    ElementSummary::from_period(net, &period, settings.harmonics)
}

/// Why a spring's twist columns are `nan`, from one converged solution (which springs drift or
/// have an arbitrary mean twist is a property of the network's mean motion).
pub(super) fn twist_notes(
    net: &Network,
    params: &Params,
    settings: &HbmSettings,
    omega: f64,
    coeffs: &[f64],
) -> Vec<String> {
    let period = NetworkPeriod::from_hbm(net, params, omega, settings, coeffs);
    let mut notes = Vec::new();
    for (s, kind) in net.springs.iter().zip(&period.kinds) {
        match kind {
            TwistKind::Determined => {}
            TwistKind::Offset => notes.push(format!(
                "{}: its ends turn at one mean speed in parts that no spring ties together, \
                 so its mean twist is arbitrary: twist_max, twist_min, twist_mean, twist_rms \
                 and twist_amp_0 are nan (the oscillation is given)",
                s.name
            )),
            TwistKind::Drifting => notes.push(format!(
                "{}: its two ends turn at different mean speeds (a slipping clutch or a \
                 damper to a turning part), so its twist grows without bound: its twist \
                 columns are nan",
                s.name
            )),
        }
    }
    notes
}

/// sweep.json's note on an arclength trace's labels.
pub(super) const ARCLENGTH_LABELS_NOTE: &str =
    "labels: folds from the turning points of Omega along the curve and branch points \
     from the bordered determinant, as for the built-in systems; a change of the count \
     of unstable multipliers elsewhere is labelled neimark-sacker where it is even (a \
     complex pair) and period-doubling where it is odd, midway between the two points \
     (the crossing is not refined)";

/// sweep.json of a driveline.
#[derive(Debug, Clone, Serialize)]
pub struct DrivelineReport {
    /// "stickslip".
    pub program: &'static str,
    /// The crate version that wrote the report.
    pub version: &'static str,
    /// "driveline".
    pub system: &'static str,
    /// The case's title.
    pub title: Option<String>,
    /// One line on the network.
    pub caption: String,
    /// The case file.
    pub case: Option<std::path::PathBuf>,
    /// The network as the case gave it (σ filled in).
    pub network: crate::params::network::NetworkSpec,
    /// nh, N, the Newton settings and nf.
    pub settings: HbmSettings,
    /// The Ω grid.
    pub omega: crate::params::OmegaRange,
    /// The engine's cylinders, where the grid was given in rpm (Ω = (cylinders/2)·rpm·2π/60).
    pub cylinders: Option<u32>,
    /// Which branches were swept.
    pub direction: crate::sweep::Direction,
    /// The backend that evaluated the residue.
    pub backend: crate::eval::BackendInfo,
    /// How each branch started.
    pub starts: Vec<crate::sweep::StartInfo>,
    /// Points, converged and failed.
    pub counts: super::report::Counts,
    /// Every point where Newton did not converge, with why (spilled to a scratch file by a
    /// streamed sweep, [`super::driveline_stream`]).
    pub failed: Listed<super::report::FailedPoint>,
    /// Where continuation broke off and the point was solved afresh.
    pub restarts: Vec<super::report::Restart>,
    /// Why some columns are `nan`, and what is not computed for networks.
    pub notes: Vec<String>,
    /// Wall times.
    pub timings: super::report::Timings,
    /// The csv columns, in order.
    pub columns: Vec<String>,
    /// grid or arclength.
    pub continuation: super::report::Continuation,
    /// The curves of an arclength trace: how each ended, steps taken and refused.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub arclength: Option<super::stability::ArclengthReport>,
    /// The folds and bifurcations of an arclength trace, in curve order (`index` the csv row
    /// at or just after the point); a crossing is not refined, so none carries a multiplier.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub labels: Option<Vec<Label>>,
}

impl DrivelineReport {
    /// sweep.json of a driveline's sweep, grid or arclength, held or streamed (one constructor,
    /// so that the four writers cannot drift apart): no failed points, restarts, arclength
    /// block or labels yet, and `output_s` 0; the caller sets those it has.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn new(
        cfg: &crate::sweep::SweepConfig,
        provenance: &super::Provenance,
        backend: crate::eval::BackendInfo,
        cylinders: Option<u32>,
        starts: Vec<crate::sweep::StartInfo>,
        counts: super::report::Counts,
        notes: Vec<String>,
        columns: Vec<String>,
        continuation: super::report::Continuation,
        solve_s: f64,
    ) -> DrivelineReport {
        let net = cfg.params.network.as_ref().expect("a driveline");
        let n = counts.points;
        DrivelineReport {
            program: "stickslip",
            version: env!("CARGO_PKG_VERSION"),
            system: "driveline",
            title: provenance.title.clone(),
            caption: net.describe(),
            case: provenance.case.clone(),
            network: net.spec.clone(),
            settings: cfg.settings,
            omega: cfg.range,
            cylinders,
            direction: cfg.direction,
            backend,
            starts,
            counts,
            failed: Vec::new().into(),
            restarts: Vec::new(),
            notes,
            timings: super::report::Timings {
                solve_s,
                output_s: 0.0,
                us_per_point: solve_s * 1e6 / n.max(1) as f64,
            },
            columns,
            continuation,
            arclength: None,
            labels: None,
        }
    }
}

/// What `stickslip sweep` writes for a driveline: the table and sweep.json.
#[derive(Debug, Clone)]
pub struct DrivelineOutputs {
    /// sweep.csv.
    pub table: DrivelineTable,
    /// sweep.json.
    pub report: DrivelineReport,
}

impl DrivelineOutputs {
    /// The outputs of a grid sweep of a driveline (any strategy). `cylinders` gives the `rpm`
    /// column where the case's grid is in engine speed.
    pub fn from_grid(
        cfg: &crate::sweep::SweepConfig,
        result: &SweepResult,
        backend: crate::eval::BackendInfo,
        provenance: &super::Provenance,
        cylinders: Option<u32>,
        solve_s: f64,
        stability: bool,
    ) -> DrivelineOutputs {
        let t0 = std::time::Instant::now();
        let per_rpm = per_rpm(cylinders);
        let rpm_of = move |w: f64| to_rpm(w, per_rpm.unwrap_or(1.0));
        let table = DrivelineTable::from_grid(
            &cfg.params,
            &cfg.settings,
            result,
            per_rpm.is_some().then_some(&rpm_of as &dyn Fn(f64) -> f64),
            stability,
        );
        let net = cfg.params.network.as_ref().expect("a driveline");
        let mut notes = table.notes.clone();
        notes.push(stability_note(net, undecided(&table), stability));
        let (counts, failed, restarts) = super::report::whole_ledger(result);
        let mut report = DrivelineReport::new(
            cfg,
            provenance,
            backend,
            cylinders,
            result.starts.clone(),
            counts,
            notes,
            table.header.clone(),
            super::report::Continuation::Grid,
            solve_s,
        );
        report.failed = failed.into();
        report.restarts = restarts;
        report.timings.output_s = t0.elapsed().as_secs_f64();
        DrivelineOutputs { table, report }
    }

    /// The outputs of an arclength trace of a driveline (`sweep --continuation arclength`):
    /// the curves' points as the rows with `s` last, their Floquet verdicts where
    /// `settings.stability`, the curves' labels and the arclength block of sweep.json.
    pub fn from_arclength(
        cfg: &crate::sweep::SweepConfig,
        result: &ArclengthResult,
        settings: &crate::sweep::arclength::ArclengthSettings,
        backend: crate::eval::BackendInfo,
        provenance: &super::Provenance,
        cylinders: Option<u32>,
        solve_s: f64,
    ) -> DrivelineOutputs {
        let t0 = std::time::Instant::now();
        let per_rpm = per_rpm(cylinders);
        let rpm_of = move |w: f64| to_rpm(w, per_rpm.unwrap_or(1.0));
        let table = DrivelineTable::from_arclength(
            &cfg.params,
            &cfg.settings,
            result,
            per_rpm.is_some().then_some(&rpm_of as &dyn Fn(f64) -> f64),
        );
        let net = cfg.params.network.as_ref().expect("a driveline");
        let mut notes = table.notes.clone();
        notes.push(stability_note(net, undecided(&table), settings.stability));
        notes.push(ARCLENGTH_LABELS_NOTE.into());
        let n = result.points();
        let (_, arclength) = super::stability::arclength_reports(result, settings);
        let counts = super::report::Counts {
            points: n,
            converged: n,
            failed: 0,
            subdivided_steps: result.curves.iter().map(|c| c.refused_steps).sum(),
            newton_iterations: result.curves.iter().map(|c| c.iterations).sum(),
        };
        let mut report = DrivelineReport::new(
            cfg,
            provenance,
            backend,
            cylinders,
            result.starts.clone(),
            counts,
            notes,
            table.header.clone(),
            super::report::Continuation::Arclength,
            solve_s,
        );
        report.arclength = Some(arclength);
        report.labels = Some(table.labels.clone());
        report.timings.output_s = t0.elapsed().as_secs_f64();
        DrivelineOutputs { table, report }
    }

    /// Writes DIR/sweep.csv and DIR/sweep.json (each whole or not at all).
    pub fn write(&self, dir: &Path) -> Result<()> {
        self.table.write_csv(dir)?;
        super::write::write_json(&dir.join("sweep.json"), &self.report)
    }
}
