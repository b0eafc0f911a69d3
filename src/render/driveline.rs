//! The standard maps of a driveline sweep: `slip.png`, one panel per clutch with its slip band
//! (max–min, the mean as a line) and its pure-stick intervals shaded (where that clutch's
//! stick fraction is 1), and `twist_rms.png`, every spring's twist rms overlaid (log scale).
//! Both against Ω, or against engine speed in rpm where the case gives one. Points that did
//! not converge cut the curves and are marked × on the axis, as on every Ω map. An arclength
//! trace is drawn as its curves in the order traced, through its folds, its unstable stretches
//! dashed and its labels (folds, bifurcations) marked as on the built-in systems' maps.

use super::omega_plot::{self, Band, Curve, CurveStyle, OmegaPlot, SpecialMark};
use super::FigureFile;
use super::{render_figure, style, RenderInfo};
use crate::error::Result;
use crate::results::driveline::DrivelineTable;
use crate::results::Annotations;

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

/// Whether the table is an arclength trace (its rows carry s).
fn is_arclength(table: &DrivelineTable) -> bool {
    !table.rows.is_empty() && table.rows.iter().all(|r| r.arclength.is_some())
}

/// The rows of one branch, in sweep order: a grid's branches by direction, an arclength
/// trace's curves (s starts again on each) through their turns of direction.
fn branches(table: &DrivelineTable) -> Vec<Vec<usize>> {
    let arclength = is_arclength(table);
    let mut out: Vec<Vec<usize>> = Vec::new();
    for (i, r) in table.rows.iter().enumerate() {
        let same = |b: &Vec<usize>| {
            let last = &table.rows[b[b.len() - 1]];
            if arclength {
                r.arclength > last.arclength
            } else {
                table.rows[b[0]].direction == r.direction
            }
        };
        match out.last_mut() {
            Some(b) if same(b) => b.push(i),
            _ => out.push(vec![i]),
        }
    }
    out
}

/// A curve of rows `rows`, with the rows' stability where the table is an arclength trace
/// (a grid's driveline maps draw every point alike).
fn curve(
    table: &DrivelineTable,
    label: String,
    x: &[f64],
    y: Vec<f64>,
    rows: &[usize],
    style: CurveStyle,
) -> Curve {
    let ok: Vec<bool> = rows.iter().map(|&i| table.rows[i].converged).collect();
    let c = Curve::new(label, rows.iter().map(|&i| x[i]).collect(), y, ok, style);
    if is_arclength(table) {
        c.with_stability(rows.iter().map(|&i| table.rows[i].stable).collect())
    } else {
        c
    }
}

/// The table's labels on the series `y` (one value per row): a fold at its row, the others
/// midway between their row and the one before.
fn special_marks(table: &DrivelineTable, x: &[f64], y: &dyn Fn(usize) -> f64) -> Vec<SpecialMark> {
    table
        .labels
        .iter()
        .filter(|l| l.index < table.rows.len())
        .map(|l| {
            let i = l.index;
            let (xi, yi) = if l.kind == crate::results::LabelKind::Fold || i == 0 {
                (x[i], y(i))
            } else {
                (0.5 * (x[i - 1] + x[i]), 0.5 * (y(i - 1) + y(i)))
            };
            SpecialMark {
                kind: l.kind,
                omega: xi,
                y: yi,
            }
        })
        .collect()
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
pub fn slip_plot(table: &DrivelineTable, j: usize) -> OmegaPlot {
    let name = &table.clutches[j];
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
        curves.push(curve(
            table,
            if b == 0 {
                format!("{name}: mean slip")
            } else {
                String::new()
            },
            &x,
            c(&|i| cl(i).slip_mean, rows),
            rows,
            CurveStyle::line(j),
        ));
    }
    let specials = special_marks(table, &x, &|i| table.rows[i].elements.clutches[j].slip_mean);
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
        specials,
        ..Default::default()
    }
}

/// The twist-rms panel: every spring's twist rms (its oscillation where the mean twist is not
/// determined), or with `ac` the rms of the twist without its mean.
pub fn twist_plot(table: &DrivelineTable, title: &str, ac_only: bool) -> OmegaPlot {
    let (x, x_label) = x_axis(table);
    let mut curves = Vec::new();
    let mut specials = Vec::new();
    for (s, spring) in table.springs.iter().enumerate() {
        // A drifting element (its ends turn apart) has no twist to draw.
        if table
            .rows
            .iter()
            .all(|r| !r.elements.springs[s].twist_rms_ac.is_finite())
        {
            continue;
        }
        let ac = ac_only
            || table
                .rows
                .iter()
                .all(|r| !r.elements.springs[s].twist_rms.is_finite());
        let value = |i: usize| {
            let sp = &table.rows[i].elements.springs[s];
            if ac {
                sp.twist_rms_ac
            } else {
                sp.twist_rms
            }
        };
        specials.extend(special_marks(table, &x, &value));
        for (b, rows) in branches(table).iter().enumerate() {
            let y = rows.iter().map(|&i| value(i)).collect();
            let label = match (b, ac) {
                (0, false) => format!("{spring}: twist_rms"),
                (0, true) => format!("{spring}: twist_rms_ac"),
                _ => String::new(),
            };
            curves.push(curve(table, label, &x, y, rows, CurveStyle::line(s)));
        }
    }
    OmegaPlot {
        title: title.to_string(),
        x_label,
        y_label: if ac_only {
            "twist rms without the mean (θa − θb)".into()
        } else {
            "twist rms (θa − θb)".into()
        },
        curves,
        log_y: true,
        specials,
        ..Default::default()
    }
}

/// Writes DIR/{prefix}slip.png and DIR/{prefix}twist_rms.png for a driveline sweep (the twist
/// with its mean above, without it below: the mean twist under the mean torque dwarfs the
/// vibration of a loaded driveline).
pub fn standard_maps(
    dir: &std::path::Path,
    prefix: &str,
    table: &DrivelineTable,
    title: &str,
    figure: &super::FigureOptions,
) -> Result<Vec<RenderInfo>> {
    let mut out = Vec::new();
    if !table.clutches.is_empty() {
        out.push(render_slip(
            &figure.file(dir, &format!("{prefix}slip")),
            table,
        )?);
    }
    if !table.springs.is_empty() {
        out.push(render_twist(
            &figure.file(dir, &format!("{prefix}twist_rms")),
            table,
            title,
        )?);
    }
    Ok(out)
}

/// Every clutch's slip panel, one above the other, to a figure at `out` (PNG, SVG or PDF).
pub fn render_slip(out: &FigureFile, table: &DrivelineTable) -> Result<RenderInfo> {
    let nf = table.clutches.len();
    {
        let plots: Vec<OmegaPlot> = (0..nf).map(|j| slip_plot(table, j)).collect();
        let size = (
            style::PANEL.0,
            style::PANEL.1 * 2 / 3 * nf as u32 + style::PANEL.1 / 3,
        );
        render_figure(out, size, |a| {
            a.split_evenly((nf, 1))
                .iter()
                .zip(&plots)
                .map(|(area, p)| omega_plot::draw(area, p))
                .collect()
        })
    }
}

/// Every spring's twist rms, with its mean (a) and without it (b), to a figure at `out` (PNG, SVG or PDF).
pub fn render_twist(out: &FigureFile, table: &DrivelineTable, title: &str) -> Result<RenderInfo> {
    let with_mean = twist_plot(table, &format!("(a) {title}"), false);
    let ac = twist_plot(table, "(b) the vibration: twist rms without its mean", true);
    let size = (style::PANEL.0, style::PANEL.1 * 3 / 2);
    render_figure(out, size, |a| {
        let parts = a.split_evenly((2, 1));
        Ok(vec![
            omega_plot::draw(&parts[0], &with_mean)?,
            omega_plot::draw(&parts[1], &ac)?,
        ])
    })
}
