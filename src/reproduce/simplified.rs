//! Figs. 6-10: the simplified system (eq. 15-18): time histories and frequency responses,
//! the one-term closed form against the MHBM and time integration.

use super::*;

/// Figs. 6 and 10: δ1' and T_f at two Ω, the one-term closed form (where it holds) against the
/// MHBM (and time integration when available).
pub(super) fn fig_simplified_time(c: &Gallery, id: &str, title: &str) -> Result<FigureEntry> {
    let pb = c.problem(id)?;
    let p = pb.params.clone();
    let omegas = if pb.omega_list.is_empty() {
        vec![0.5, 0.9]
    } else {
        pb.omega_list.clone()
    };
    let mut datas = Vec::new();
    let mut claims = Vec::new();
    let mut files = Vec::new();
    let mut pending = Vec::new();
    for &w in &omegas {
        // As in `solve_resolved`: raise N where the switch of tanh falls between samples.
        let (solution, used) = point_resolved(&p, &pb.settings, w, pb.range().ok(), Direction::Up)?;
        let wf = Waveforms::from_coeffs(&p, w, &used, &solution.coeffs);
        let ok = solution.converged();
        if used.samples != pb.settings.samples {
            claims.push(Claim {
                paper: "—".into(),
                computed: format!(
                    "Ω = {w}: N = {} samples used (the case's N = {} did not converge)",
                    used.samples, pb.settings.samples
                ),
                agrees: None,
            });
        }
        let mhbm =
            TimeSeries::from_waveforms(&format!("MHBM, nh = {}", pb.settings.harmonics), w, &wf, 1);
        let mut th = TimeHistoryData {
            omega: Some(w),
            series: vec![],
        };
        match one_term(&p, w) {
            Ok(s) => {
                let n = 1024;
                let period = std::f64::consts::TAU / w;
                let tau: Vec<f64> = (0..=n).map(|k| period * k as f64 / n as f64).collect();
                let model = StateSpace::new(&p, w);
                let an = TimeSeries {
                    method: "one-term closed form, eq. (17)".into(),
                    excitation: tau.iter().map(|&t| model.excitation(t)).collect(),
                    d1p: tau.iter().map(|&t| s.velocity(t)).collect(),
                    tf: tau.iter().map(|&t| s.friction(t)).collect(),
                    d2: tau.iter().map(|&t| s.d2(t, p.zeta, p.tm, 60)).collect(),
                    tau,
                };
                // Compare δ1' at the MHBM samples.
                let per = std::f64::consts::TAU / w;
                let n = wf.d1p.len();
                let scale = wf.d1p.iter().map(|v| v.abs()).fold(0.0f64, f64::max);
                let diff = (0..n)
                    .map(|k| (s.velocity(per * k as f64 / n as f64) - wf.d1p[k]).abs())
                    .fold(0.0f64, f64::max);
                claims.push(Claim {
                    paper: format!(
                        "Ω = {w}: the analytic δ₁′ matches the numerical solution closely"
                    ),
                    computed: format!(
                        "max |δ₁′(eq. 17) − δ₁′(MHBM)| = {:.3} = {:.1}% of max |δ₁′|",
                        diff,
                        100.0 * diff / scale
                    ),
                    agrees: Some(diff / scale < 0.1),
                });
                th.series.push(an);
            }
            Err(e) => claims.push(Claim {
                paper: format!("Ω = {w}: the analytic solution is drawn against the numerical one"),
                computed: format!("eq. (17) is refused here — {e} — so only the MHBM is drawn"),
                agrees: None,
            }),
        }
        th.series.insert(0, mhbm);
        if !ok {
            claims.push(Claim {
                paper: String::new(),
                computed: format!(
                    "the MHBM did not converge at Ω = {w}: its curve is not a solution"
                ),
                agrees: Some(false),
            });
        }
        files.push(c.add_integrations(id, &p, w, &mut th, &mut pending)?);
        datas.push(th);
    }
    let path = c.figure(id);
    let q = [time_history::Quantity::D1p, time_history::Quantity::Tf];
    c.keep(render_figure(
        &path,
        (1200 * datas.len() as u32 / 2 + 600, 1000),
        |area| {
            let cols = area.split_evenly((1, datas.len()));
            let mut maps = Vec::new();
            for (k, (a, th)) in cols.iter().zip(&datas).enumerate() {
                let label = (b'a' + k as u8) as char;
                let t = format!("({label}) Ω = {}", g(th.omega.unwrap_or(0.0)));
                maps.extend(time_history::draw(a, th, &q, &t)?);
            }
            Ok(maps)
        },
    )?);
    Ok(FigureEntry {
        id: id.into(),
        title: title.into(),
        parameters: style::params_title(&p, pb.settings.harmonics),
        shows: format!("δ₁′ and T_f over one period at Ω = {}: MHBM against the one-term closed form (eq. 17) where it holds.", omegas.iter().map(|w| g(*w)).collect::<Vec<_>>().join(" and ")),
        images: vec![c.image(id)],
        data: files,
        claims,
        pending,
        seconds: 0.0,
        renders: Vec::new(),
    })
}

/// Figs. 7 and 9: frequency responses of the simplified system, analytic against MHBM.
pub(super) fn fig_simplified_freq(c: &Gallery, id: &str, title: &str) -> Result<FigureEntry> {
    let pb = c.problem(id)?;
    let p = pb.params.clone();
    // Down from the top of the range: continuous slip converges there and the continuation
    // carries it to low Ω, where |δ1'| grows as 1/Ω.
    let (d, used, note) = solve_resolved(&p, &pb.settings, pb.range()?, Direction::Down)?;
    let ann = ann_for(&d, &p);
    let w = d.omega.clone();
    let an1 = analytic_extremes(&p, &w, "d1p", 60);
    let an2 = analytic_extremes(&p, &w, "d2", 60);
    let applies = an1.0.iter().filter(|v| v.is_finite()).count();
    let mut mhbm1 = extremes(&d, Signal::D1p, "MHBM", CurveStyle::line(1), true)?;
    let mut mhbm2 = extremes(&d, Signal::D2, "MHBM", CurveStyle::line(1), false)?;
    let mut a_curves = analytic_curves(
        "one-term eq. (17)",
        &w,
        an1.clone(),
        CurveStyle::line(2).with_marker(Marker::Circle),
        true,
    );
    let mut b_curves = analytic_curves(
        "one-term eq. (17–18)",
        &w,
        an2.clone(),
        CurveStyle::line(2).with_marker(Marker::Circle),
        false,
    );
    for c in a_curves.iter_mut().chain(b_curves.iter_mut()) {
        c.style.marker_size = 4;
        c.style.width = 1;
        c.style.marker_every = 12;
    }
    if applies == 0 {
        // Eq. (17) holds nowhere here: no empty analytic series in the legend.
        a_curves.clear();
        b_curves.clear();
    }
    a_curves.append(&mut mhbm1);
    b_curves.append(&mut mhbm2);
    let mut pending = Vec::new();
    let markers_at = [0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.1];
    let mut num = (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for &x in &markers_at {
        if let Some(s) = c.integrator.steady_period(&p, x) {
            let Ok(s) = s.map_err(|e| pending.push(format!("Ω = {x}: {e}"))) else {
                continue;
            };
            num.0.push(x);
            num.1
                .push(s.d1p.iter().copied().fold(f64::NEG_INFINITY, f64::max));
            num.2
                .push(s.d1p.iter().copied().fold(f64::INFINITY, f64::min));
            num.3
                .push(s.d2.iter().copied().fold(f64::NEG_INFINITY, f64::max));
            num.4
                .push(s.d2.iter().copied().fold(f64::INFINITY, f64::min));
        }
    }
    if num.0.is_empty() {
        pending.insert(0, c.markers_not_drawn());
    } else {
        let st = CurveStyle::markers(0, Marker::Cross);
        let name = c.integrator.name();
        a_curves.extend(max_min_curves(&name, &num.0, num.1, num.2, st));
        b_curves.extend(max_min_curves(&name, &num.0, num.3, num.4, st));
    }
    let a = OmegaPlot {
        title: panel_title("a", &style::params_title(&p, pb.settings.harmonics)),
        y_label: style::column_label("d1p"),
        curves: a_curves,
        // The peaks are δ₂'s: they are marked in panel (b), whose curve they are on.
        annotations: Annotations {
            peaks: Vec::new(),
            ..ann.clone()
        },
        legend_pos: Some(LegendAt::UpperRight),
        ..Default::default()
    };
    let b = OmegaPlot {
        title: panel_title("b", "max–min of δ₂"),
        y_label: style::column_label("d2"),
        curves: b_curves,
        annotations: ann.clone(),
        ..Default::default()
    };
    c.keep(two_panels(&c.figure(id), &a, &b)?);
    write_columns(
        &c.path(&format!("{id}.csv")),
        &d,
        &[
            Column::D1pMax,
            Column::D1pMean,
            Column::D1pMin,
            Column::D2Max,
            Column::D2Min,
            Column::StickFraction,
        ],
    )?;
    // The analytic series as their own CSV.
    let mut s = String::from("omega,d1p_max,d1p_mean,d1p_min,d2_max,d2_min\n");
    for (i, wi) in w.iter().enumerate() {
        s.push_str(&format!(
            "{},{},{},{},{},{}\n",
            seven_digits(*wi),
            seven_digits(an1.0[i]),
            seven_digits(an1.2[i]),
            seven_digits(an1.1[i]),
            seven_digits(an2.0[i]),
            seven_digits(an2.1[i])
        ));
    }
    write_atomic(&c.path(&format!("{id}_one_term.csv")), s.as_bytes())?;
    let mut claims = Vec::new();
    let peaks = peaks_of(&d, Column::D2Max, &p);
    if id == "fig07" {
        let ok: Vec<bool> = an2
            .0
            .iter()
            .map(|v| v.is_finite())
            .zip(&d.converged)
            .map(|(a, b)| a && *b)
            .collect();
        let rd2 = rel_diff(&an2.0, d.column(Column::D2Max)?, &ok);
        let rd1 = rel_diff(&an1.0, d.column(Column::D1pMax)?, &ok);
        let o = orders(&peaks);
        claims.push(Claim {
            paper: "Super-harmonic resonances of δ₂ at Ω = 1/3 and 1/2 (and the primary at 1), absent from the linear system".into(),
            computed: format!("peaks of δ₂ max (MHBM): {}", describe_peaks(&peaks)),
            agrees: Some(o.contains(&2) && o.contains(&3)),
        });
        claims.push(Claim {
            paper: "Excellent match of the analytic and numerical solutions; minor differences of δ₁′ at Ω = 1.0 and 0.5".into(),
            computed: format!("largest difference, relative to the largest value: δ₁′ max {:.1}%, δ₂ max {:.1}% (MHBM as the numerical solution)", 100.0 * rd1, 100.0 * rd2),
            agrees: Some(rd2 < 0.1),
        });
    } else {
        let sf = d.column(Column::StickFraction)?;
        let max_sf = sf
            .iter()
            .zip(&d.converged)
            .filter(|(_, &o)| o)
            .map(|(v, _)| *v)
            .fold(0.0f64, f64::max);
        claims.push(Claim {
            paper: "The one-term analytic solution is not accurate here: significant stick-slip occurs".into(),
            computed: format!(
                "eq. (17) holds at {applies} of {} grid points (T_p = {} < 1 + |T_m| = {}: the motion sticks); the MHBM sticks for up to {:.0}% of a period",
                w.len(),
                g(p.tp),
                g(1.0 + p.tm.abs()),
                100.0 * max_sf
            ),
            agrees: Some(applies < w.len()),
        });
        claims.push(Claim {
            paper: "(the paper draws eq. 17 anyway, to show its error)".into(),
            computed: "stickslip refuses eq. (17) where its continuous-slip assumption fails, so no analytic curve is drawn there: the disagreement is shown as absence, not as a wrong curve".into(),
            agrees: None,
        });
        claims.push(Claim {
            paper: "—".into(),
            computed: format!("peaks of δ₂ max (MHBM): {}", describe_peaks(&peaks)),
            agrees: None,
        });
    }
    claims.push(Claim {
        paper: "—".into(),
        computed: match &note {
            Some(n) => format!("{}; {n}", failed_note(&d)),
            None => failed_note(&d),
        },
        agrees: None,
    });
    Ok(FigureEntry {
        id: id.into(),
        title: title.into(),
        parameters: format!("{}, N = {}", style::params_title(&p, used.harmonics), used.samples),
        shows: "(a) max–mean–min of δ₁′ and (b) max–min of δ₂ against Ω: MHBM (lines) against the one-term closed form (circles) where it holds.".into(),
        images: vec![c.image(id)],
        data: vec![format!("{id}.csv"), format!("{id}_one_term.csv")],
        claims,
        pending,
        seconds: 0.0,
        renders: Vec::new(),
    })
}

pub(super) fn fig08(c: &Gallery) -> Result<FigureEntry> {
    let pb = c.problem("fig08")?;
    let mut a_curves = Vec::new();
    let mut b_curves = Vec::new();
    let mut claims = Vec::new();
    let mut files = Vec::new();
    let mut first_ann = None;
    for (k, (label, p, s)) in pb.series.iter().enumerate() {
        let (d, used, note) = solve_resolved(p, s, pb.range()?, Direction::Down)?;
        if let Some(n) = note {
            claims.push(Claim {
                paper: format!("({label})"),
                computed: n,
                agrees: None,
            });
        }
        let _ = used;
        let w = d.omega.clone();
        let an1 = analytic_extremes(p, &w, "d1p", 60);
        let an2 = analytic_extremes(p, &w, "d2", 60);
        let st_an = CurveStyle::line(2 * k + 1).with_marker(if k == 0 {
            Marker::Circle
        } else {
            Marker::Plus
        });
        let mut st_an = st_an.every(12);
        st_an.width = 1;
        st_an.marker_size = 4;
        a_curves.extend(analytic_curves(
            &format!("{label}, eq. (17)"),
            &w,
            an1,
            st_an,
            false,
        ));
        b_curves.extend(analytic_curves(
            &format!("{label}, eq. (18)"),
            &w,
            an2.clone(),
            st_an,
            false,
        ));
        let st = CurveStyle::line(2 * k + 2);
        a_curves.extend(extremes(
            &d,
            Signal::D1p,
            &format!("{label}, MHBM"),
            st,
            false,
        )?);
        b_curves.extend(extremes(
            &d,
            Signal::D2,
            &format!("{label}, MHBM"),
            st,
            false,
        )?);
        let peaks = peaks_of(&d, Column::D2Max, p);
        let o = orders(&peaks);
        let even = o.iter().any(|n| n % 2 == 0 && *n > 1);
        claims.push(Claim {
            paper: if p.tm == 0.0 {
                "T_m = 0: symmetric slip, only odd super-harmonic orders (1/3, 1/5, …)".into()
            } else {
                format!(
                    "T_m = {}: even orders appear, e.g. the 1/2 resonance at Ω = 0.5",
                    g(p.tm)
                )
            },
            computed: format!("peaks of δ₂ max (MHBM): {}", describe_peaks(&peaks)),
            agrees: Some(if p.tm == 0.0 { !even } else { o.contains(&2) }),
        });
        let f = format!(
            "fig08_{}.csv",
            label.replace([' ', '='], "").replace('.', "p")
        );
        write_columns(
            &c.path(&f),
            &d,
            &[Column::D1pMax, Column::D1pMin, Column::D2Max, Column::D2Min],
        )?;
        files.push(f);
        if first_ann.is_none() {
            first_ann = Some(ann_for(&d, p));
        }
    }
    let ann = first_ann.unwrap_or_default();
    let p0 = pb.params;
    let a = OmegaPlot {
        title: panel_title(
            "a",
            &format!(
                "simplified: I₁ = {}, ζ = {}, T_p = {}, T_m = 0 and 0.2",
                g(p0.i1),
                g(p0.zeta),
                g(p0.tp)
            ),
        ),
        y_label: style::column_label("d1p"),
        curves: a_curves,
        annotations: ann.clone(),
        ..Default::default()
    };
    let b = OmegaPlot {
        title: panel_title("b", "max–min of δ₂"),
        y_label: style::column_label("d2"),
        curves: b_curves,
        annotations: ann,
        ..Default::default()
    };
    c.keep(two_panels(&c.figure("fig08"), &a, &b)?);
    Ok(FigureEntry {
        id: "fig08".into(),
        title: "Fig. 8: the effect of the mean torque on the simplified system".into(),
        parameters: format!("simplified: I₁ = {}, ζ = {}, T_p = {}; T_m = 0 and 0.2", g(p0.i1), g(p0.zeta), g(p0.tp)),
        shows: "(a) max–min of δ₁′ and (b) max–min of δ₂ against Ω for T_m = 0 and 0.2: closed form (markers) and MHBM (lines).".into(),
        images: vec![c.image("fig08")],
        data: files,
        claims,
        pending: vec![],
        seconds: 0.0,
        renders: Vec::new(),
    })
}
