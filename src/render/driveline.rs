//! The standard maps of a driveline sweep: `slip.png`, one panel per clutch with its slip band
//! (max–min, the mean as a line) and its pure-stick intervals shaded (where that clutch's
//! stick fraction is 1), and `twist_rms.png`, every spring's twist rms overlaid (log scale).
//! Both against Ω, or against engine speed in rpm where the case gives one. Points that did
//! not converge cut the curves and are marked × on the axis, as on every Ω map.

use super::omega_plot::{self, Band, Curve, CurveStyle, OmegaPlot};
use super::{render_png, style, RenderInfo};
use crate::error::Result;
use crate::params::Params;
use crate::results::driveline::DrivelineTable;
use crate::results::Annotations;
use std::path::Path;

/// The x axis of the maps: rpm where the table has it, else Ω; and its label.
fn x_axis(table: &DrivelineTable) -> (Vec<f64>, String) {
    if table.rows.iter().all(|r| r.rpm.is_some()) && !table.rows.is_empty() {
        (
            table
                .rows
                .iter()
                .map(|r| r.rpm.unwrap_or(f64::NAN))
                .collect(),
            "engine speed (rpm)".into(),
        )
    } else {
        (
            table.rows.iter().map(|r| r.omega).collect(),
            style::OMEGA_LABEL.into(),
        )
    }
}

/// The rows of one branch, in sweep order.
fn branches(table: &DrivelineTable) -> Vec<Vec<usize>> {
    let mut out: Vec<Vec<usize>> = Vec::new();
    for (i, r) in table.rows.iter().enumerate() {
        match out.last_mut() {
            Some(b) if table.rows[b[0]].direction == r.direction => b.push(i),
            _ => out.push(vec![i]),
        }
    }
    out
}

/// Intervals of x where `stuck` holds on consecutive converged rows (sorted by x).
fn stick_intervals(x: &[f64], stuck: &[bool]) -> Vec<[f64; 2]> {
    let mut idx: Vec<usize> = (0..x.len()).collect();
    idx.sort_by(|&a, &b| x[a].total_cmp(&x[b]));
    let mut out = Vec::new();
    let mut start: Option<f64> = None;
    let mut last = f64::NAN;
    for &i in &idx {
        if stuck[i] {
            start.get_or_insert(x[i]);
            last = x[i];
        } else if let Some(s) = start.take() {
            out.push([s, last]);
        }
    }
    if let Some(s) = start {
        out.push([s, last]);
    }
    out
}

/// The slip panel of clutch `j`.
pub fn slip_plot(table: &DrivelineTable, params: &Params, j: usize) -> OmegaPlot {
    let net = params.network.as_ref().expect("a driveline");
    let name = &net.clutches[j].name;
    let (x, x_label) = x_axis(table);
    let c = |f: &dyn Fn(usize) -> f64, rows: &[usize]| rows.iter().map(|&i| f(i)).collect();
    let mut bands = Vec::new();
    let mut curves = Vec::new();
    for (b, rows) in branches(table).iter().enumerate() {
        let ok: Vec<bool> = rows.iter().map(|&i| table.rows[i].converged).collect();
        let xs: Vec<f64> = rows.iter().map(|&i| x[i]).collect();
        let cl = |i: usize| table.rows[i].elements.clutches[j];
        bands.push(Band {
            label: if b == 0 {
                format!("{name}: slip max–min")
            } else {
                String::new()
            },
            x: xs.clone(),
            lo: c(&|i| cl(i).slip_min, rows),
            hi: c(&|i| cl(i).slip_max, rows),
            ok: ok.clone(),
            color: style::color(j),
        });
        curves.push(Curve::new(
            if b == 0 {
                format!("{name}: mean slip")
            } else {
                String::new()
            },
            xs,
            c(&|i| cl(i).slip_mean, rows),
            ok,
            CurveStyle::line(j),
        ));
    }
    let stuck: Vec<bool> = table
        .rows
        .iter()
        .map(|r| r.converged && r.elements.clutches[j].stick_fraction >= 1.0)
        .collect();
    OmegaPlot {
        title: format!("clutch {name}: slip (shaded: pure stick)"),
        x_label,
        y_label: format!("{name}.slip (θa′ − θb′)"),
        curves,
        bands,
        annotations: Annotations {
            stick_intervals: stick_intervals(&x, &stuck),
            stick_source: "stick fraction = 1".into(),
            ..Default::default()
        },
        ..Default::default()
    }
}

/// The twist-rms panel: every spring's twist rms (its oscillation where the mean twist is not
/// determined).
pub fn twist_plot(table: &DrivelineTable, params: &Params, title: &str) -> OmegaPlot {
    let net = params.network.as_ref().expect("a driveline");
    let (x, x_label) = x_axis(table);
    let mut curves = Vec::new();
    for (s, spring) in net.springs.iter().enumerate() {
        // A drifting element (its ends turn apart) has no twist to draw.
        if table
            .rows
            .iter()
            .all(|r| !r.elements.springs[s].twist_rms_ac.is_finite())
        {
            continue;
        }
        let ac = table
            .rows
            .iter()
            .all(|r| !r.elements.springs[s].twist_rms.is_finite());
        for (b, rows) in branches(table).iter().enumerate() {
            let ok: Vec<bool> = rows.iter().map(|&i| table.rows[i].converged).collect();
            let y = rows
                .iter()
                .map(|&i| {
                    let sp = &table.rows[i].elements.springs[s];
                    if ac {
                        sp.twist_rms_ac
                    } else {
                        sp.twist_rms
                    }
                })
                .collect();
            let label = match (b, ac) {
                (0, false) => format!("{}: twist rms", spring.name),
                (0, true) => format!("{}: twist rms (ac)", spring.name),
                _ => String::new(),
            };
            curves.push(Curve::new(
                label,
                rows.iter().map(|&i| x[i]).collect(),
                y,
                ok,
                CurveStyle::line(s),
            ));
        }
    }
    OmegaPlot {
        title: title.to_string(),
        x_label,
        y_label: "twist rms (θa − θb)".into(),
        curves,
        log_y: true,
        ..Default::default()
    }
}

/// Writes DIR/slip.png and DIR/twist_rms.png for a driveline sweep.
pub fn standard_maps(
    dir: &Path,
    table: &DrivelineTable,
    params: &Params,
) -> Result<Vec<RenderInfo>> {
    let net = params.network.as_ref().expect("a driveline");
    let mut out = Vec::new();
    let nf = net.n_interfaces();
    if nf > 0 {
        let plots: Vec<OmegaPlot> = (0..nf).map(|j| slip_plot(table, params, j)).collect();
        let size = (
            style::PANEL.0,
            style::PANEL.1 * 2 / 3 * nf as u32 + style::PANEL.1 / 3,
        );
        out.push(render_png(&dir.join("slip.png"), size, |a| {
            a.split_evenly((nf, 1))
                .iter()
                .zip(&plots)
                .map(|(area, p)| omega_plot::draw(area, p))
                .collect()
        })?);
    }
    if !net.springs.is_empty() {
        let p = twist_plot(table, params, &net.describe());
        out.push(render_png(&dir.join("twist_rms.png"), style::PANEL, |a| {
            Ok(vec![omega_plot::draw(a, &p)?])
        })?);
    }
    Ok(out)
}
