//! "Beyond the paper: a real driveline": the passenger car of `cases/passenger-car.toml` swept
//! in engine speed (every clutch's slip with its stick shaded, every spring's twist), its
//! engine-order map (the damper's twist per harmonic of the firing frequency against rpm),
//! and the check that the paper's own system written as a network (`driveline-paper.toml`)
//! reproduces the built-in model of Fig. 12.

use super::{Claim, FigureEntry, Gallery};
use crate::error::Result;
use crate::render::harmonic_map::{render_heat, HarmonicMap};
use crate::results::driveline::{DrivelineTable, ElementSummary, NetworkPeriod};
use crate::results::write::write_atomic;
use crate::results::{Column, SweepTable};
use crate::sweep::resolve::sweep_cpu;
use crate::sweep::Direction;

/// The figures of the section.
pub(super) fn real_driveline(c: &Gallery) -> Result<Vec<FigureEntry>> {
    Ok(vec![passenger_car(c)?, paper_as_network(c)?])
}

fn passenger_car(c: &Gallery) -> Result<FigureEntry> {
    let pb = c.problem("passenger-car")?;
    let (params, settings, range) = (pb.params.clone(), pb.settings, pb.range()?);
    let engine = pb.engine.expect("the passenger car is swept in rpm");
    let net = params.network.clone().expect("a driveline");
    let result = sweep_cpu(&params, &settings, range, Direction::Auto)?;
    let rpm = |w: f64| engine.rpm(w);
    let table = DrivelineTable::from_grid(&params, &settings, &result, Some(&rpm), true);
    write_atomic(&c.path("car_sweep.csv"), table.to_csv().as_bytes())?;
    for info in
        crate::render::driveline::standard_maps(&c.out, "car_", &table, &net.describe(), &c.figure)?
    {
        c.keep(info);
    }

    // The engine-order map of the clutch damper's twist, rpm ascending (the first branch the
    // sweep took at each speed).
    let damper = net
        .springs
        .iter()
        .position(|s| s.name == "damper")
        .unwrap_or(0);
    let mut cells: Vec<(f64, bool, Vec<f64>)> = Vec::new();
    for p in &result.points {
        let x = rpm(p.omega);
        if cells.iter().any(|(r, _, _)| *r == x) {
            continue;
        }
        let period = NetworkPeriod::from_hbm(&net, &params, p.omega, &settings, &p.solution.coeffs);
        let mut amp = ElementSummary::from_period(&net, &period, settings.harmonics).springs
            [damper]
            .twist_amp
            .clone();
        // n = 0 is the mean twist under the mean torque, not a vibration: left out (grey), so
        // the colour scale spans the orders.
        amp[0] = f64::NAN;
        cells.push((x, p.solution.converged(), amp));
    }
    cells.sort_by(|a, b| a.0.total_cmp(&b.0));
    let half = engine.cylinders as f64 / 2.0;
    let map = HarmonicMap {
        omega: cells.iter().map(|c| c.0).collect(),
        converged: cells.iter().map(|c| c.1).collect(),
        amplitudes: cells.iter().map(|c| c.2.clone()).collect(),
        x_label: "engine speed (rpm)".into(),
        y_label: format!(
            "n: harmonic of the firing frequency (engine order {}·n)",
            crate::render::style::g(half)
        ),
    };
    c.keep(render_heat(
        &c.figure("car_orders"),
        &map,
        &format!(
            "Engine-order map: |twist_amp_n| of the clutch damper, n ≥ 1 ({} cylinders, log colour)",
            engine.cylinders
        ),
        true,
    )?);

    // What the sweep shows, in numbers: where each clutch slips.
    let mut claims = Vec::new();
    let mut by_rpm: Vec<&crate::results::driveline::DrivelineRow> =
        table.rows.iter().filter(|r| r.converged).collect();
    by_rpm.sort_by(|a, b| a.rpm.unwrap_or(0.0).total_cmp(&b.rpm.unwrap_or(0.0)));
    by_rpm.dedup_by(|a, b| a.rpm == b.rpm);
    for (j, cl) in net.clutches.iter().enumerate() {
        let slipping: Vec<f64> = by_rpm
            .iter()
            .filter(|r| r.elements.clutches[j].stick_fraction < 1.0)
            .filter_map(|r| r.rpm)
            .collect();
        // The runs of consecutive engine speeds where it slips.
        let mut runs: Vec<[f64; 2]> = Vec::new();
        let mut prev_slipping = false;
        for r in &by_rpm {
            let s = r.elements.clutches[j].stick_fraction < 1.0;
            let x = r.rpm.unwrap_or(f64::NAN);
            match (s, prev_slipping) {
                (true, true) => runs.last_mut().expect("a run")[1] = x,
                (true, false) => runs.push([x, x]),
                _ => {}
            }
            prev_slipping = s;
        }
        let runs: Vec<String> = runs
            .iter()
            .map(|[a, b]| {
                format!(
                    "{}–{}",
                    crate::render::style::g(*a),
                    crate::render::style::g(*b)
                )
            })
            .collect();
        let computed = if slipping.is_empty() {
            format!(
                "{} stays stuck over {}–{} rpm: its torque never reaches its capacity of {} N·m",
                cl.name,
                crate::render::style::g(rpm(range.start)),
                crate::render::style::g(rpm(range.stop)),
                crate::render::style::g(cl.capacity)
            )
        } else {
            format!(
                "{} slips (stick fraction < 1) at {} of {} engine speeds: {} rpm; it sticks elsewhere",
                cl.name,
                slipping.len(),
                by_rpm.len(),
                runs.join(" and ")
            )
        };
        claims.push(Claim {
            paper: "—".into(),
            computed,
            agrees: None,
        });
    }
    let failed = table.rows.iter().filter(|r| !r.converged).count();
    let verdicts: Vec<bool> = table.rows.iter().filter_map(|r| r.stable).collect();
    claims.push(Claim {
        paper: "—".into(),
        computed: format!(
            "Floquet stability (the condensed Hill determinant): {} of {} converged points stable, {} unstable, {} not settled",
            verdicts.iter().filter(|s| **s).count(),
            table.rows.iter().filter(|r| r.converged).count(),
            verdicts.iter().filter(|s| !**s).count(),
            table.rows.iter().filter(|r| r.converged && r.stable.is_none()).count()
        ),
        agrees: None,
    });
    claims.push(Claim {
        paper: "—".into(),
        computed: format!(
            "{} of {} points converged; {}",
            table.rows.len() - failed,
            table.rows.len(),
            table.notes.join("; ")
        ),
        agrees: None,
    });
    Ok(FigureEntry {
        id: "real_driveline".into(),
        title: "Beyond the paper: a real driveline (a passenger car, swept in engine speed)".into(),
        parameters: format!("{} | {}, nh = {}, N = {}", pb.title.clone().unwrap_or_default(), net.describe(), settings.harmonics, settings.samples),
        shows: "(top) every clutch's slip band against engine speed with its pure stick shaded; (middle) every spring's twist rms, with and without its mean (the vehicle's road-load damper drifts and is not drawn); (bottom) the engine-order map of the clutch damper's twist, the map NVH engineers read.".into(),
        images: vec![c.image("car_slip"), c.image("car_twist_rms"), c.image("car_orders")],
        data: vec!["car_sweep.csv".into()],
        claims,
        pending: Vec::new(),
        seconds: 0.0,
        renders: Vec::new(),
    })
}

fn paper_as_network(c: &Gallery) -> Result<FigureEntry> {
    let net_pb = c.problem("driveline-paper")?;
    let paper = c.problem("table1")?;
    let range = net_pb.range()?;
    let a = sweep_cpu(&net_pb.params, &net_pb.settings, range, Direction::Down)?;
    let builtin = paper.params.clone();
    let b = sweep_cpu(&builtin, &paper.settings, range, Direction::Down)?;
    let t = SweepTable::from_sweep(&b, &builtin, &paper.settings);
    let nt = DrivelineTable::from_grid(&net_pb.params, &net_pb.settings, &a, None, false);
    let d1p = t.column(Column::D1pMax)?;
    let d2 = t.column(Column::D2Rms)?;
    let mut worst: f64 = 0.0;
    for (i, r) in nt.rows.iter().enumerate() {
        worst = worst.max((r.elements.clutches[0].slip_max - d1p[i]).abs() / (1.0 + d1p[i].abs()));
        worst = worst.max((r.elements.springs[0].twist_rms - d2[i]).abs() / (1.0 + d2[i].abs()));
    }
    let same = paper.params.i1 == 10.0
        && paper.params.zeta == 0.02
        && paper.params.tm == 0.5
        && paper.params.tp == 1.5
        && paper.params.sigma == 50.0
        && paper.settings.harmonics == net_pb.settings.harmonics;
    Ok(FigureEntry {
        id: "real_driveline_paper".into(),
        title: "Beyond the paper: the paper's system written as a network".into(),
        parameters: format!("cases/driveline-paper.toml against cases/table1.toml, Ω = {range}, nh = {}", net_pb.settings.harmonics),
        shows: "no figure: the network form of the 2-DOF system {i1: I1, i2: 1; spring i2–ground; clutch i1–i2} is solved by the general condensation and compared column by column with the built-in model.".into(),
        images: vec![],
        data: vec![],
        claims: vec![Claim {
            paper: "Section 5.1: the characteristic-matrix method \"can be extended to a linear sub-system of very large dimension\"".into(),
            computed: format!(
                "the network's clutch.slip_max and shaft.twist_rms equal the built-in d1p_max and d2_rms at all {} points to {:.1e} (relative)",
                nt.rows.len(),
                worst
            ),
            agrees: Some(same && worst < 1e-9),
        }],
        pending: vec![],
        seconds: 0.0,
        renders: Vec::new(),
    })
}
