//! Figs. 11-14 and 17: the driveline, time histories and frequency responses for several
//! nh, T_m and μk, and a generic map of its peaks.

use super::*;

pub(super) fn fig_time(
    c: &Gallery,
    id: &str,
    pb: &Problem,
    omegas: &[f64],
    quantities: &[time_history::Quantity],
    title: &str,
    spectra: bool,
    exact_too: bool,
) -> Result<(FigureEntry, Vec<TimeHistoryData>)> {
    let p = pb.params.clone();
    let mut datas = Vec::new();
    let mut files = Vec::new();
    let mut pending = Vec::new();
    for &w in omegas {
        // On the branch the frequency response shows (its own sweep direction).
        let (wf, ok) = point(&p, &pb.settings, w, pb.range().ok(), pb.direction)?;
        let mut th = TimeHistoryData {
            omega: Some(w),
            series: vec![TimeSeries::from_waveforms(
                &format!("MHBM, nh = {}", pb.settings.harmonics),
                w,
                &wf,
                2,
            )],
        };
        if !ok {
            return Err(Error::FigureNotConverged {
                figure: id.to_string(),
                omega: w,
            });
        }
        if exact_too && p.system.has_friction() && !p.friction.is_exact() {
            // The exact-Coulomb MHBM beside the smoothed one (`hbm::dlft`).
            let exact = Params {
                friction: p.friction.exact(),
                ..p.clone()
            };
            let (wf, ok) = point(&exact, &pb.settings, w, pb.range().ok(), pb.direction)?;
            if ok {
                th.series.push(TimeSeries::from_waveforms(
                    &format!("MHBM exact Coulomb, nh = {}", pb.settings.harmonics),
                    w,
                    &wf,
                    2,
                ));
            } else {
                pending.push(format!(
                    "Ω = {w}: the exact-Coulomb MHBM did not converge: not drawn"
                ));
            }
        }
        files.push(c.add_integrations(id, &p, w, &mut th, &mut pending)?);
        datas.push(th);
    }
    let path = c.figure(id);
    if spectra {
        let n = datas.len() as u32;
        c.keep(render_figure(&path, (1100 * n, 1050), |area| {
            let cols = area.split_evenly((1, datas.len()));
            let mut maps = Vec::new();
            for (k, (a, th)) in cols.iter().zip(&datas).enumerate() {
                let label = (b'a' + k as u8) as char;
                maps.extend(spectrum::draw(
                    a,
                    th,
                    &format!(
                        "({label}) δ₂ at Ω = {}: last period and spectrum",
                        g(th.omega.unwrap_or(0.0))
                    ),
                    12,
                )?);
            }
            Ok(maps)
        })?);
    } else {
        let th = &datas[0];
        let h = 120 + 380 * quantities.len() as u32;
        c.keep(render_figure(&path, (1200, h), |a| {
            time_history::draw(
                a,
                th,
                quantities,
                &format!(
                    "{}, Ω = {}",
                    style::params_title(&p, pb.settings.harmonics),
                    g(omegas[0])
                ),
            )
        })?);
    }
    Ok((
        FigureEntry {
            id: id.into(),
            title: title.into(),
            parameters: style::params_title(&p, pb.settings.harmonics),
            shows: String::new(),
            images: vec![c.image(id)],
            data: files,
            claims: vec![],
            pending,
            seconds: 0.0,
            renders: Vec::new(),
        },
        datas,
    ))
}

/// Figs. 12, 14, 17: the driveline's (a) max–min of δ1' and (b) rms of δ2, several series.
/// The solved series of a figure: (label, parameters, data).
type Solved = Vec<(String, Params, SweepTable)>;

/// A parameter of a series, by its title prefix.
type Getter = fn(&Params, &HbmSettings) -> f64;

/// The parameter line of a figure whose series vary some parameters: each varied one lists the
/// series' values ("μk = 1, 0.95, 0.9") instead of claiming the base case's value.
pub(super) fn series_title(
    base: &Params,
    harmonics: usize,
    series: &[(String, Params, HbmSettings)],
) -> String {
    let mut t = style::params_title(base, harmonics);
    let fields: [(&str, Getter); 8] = [
        ("μk = ", |p, _| p.mu_k),
        ("T_m = ", |p, _| p.tm),
        ("T_p = ", |p, _| p.tp),
        ("I₁ = ", |p, _| p.i1),
        ("ζ = ", |p, _| p.zeta),
        ("σ = ", |p, _| p.sigma),
        ("α = ", |p, _| p.alpha),
        ("nh = ", |_, s| s.harmonics as f64),
    ];
    let base_settings = HbmSettings {
        harmonics,
        ..HbmSettings::default()
    };
    for (prefix, get) in fields {
        let mut values: Vec<f64> = Vec::new();
        for (_, p, s) in series {
            let v = get(p, s);
            if !values.contains(&v) {
                values.push(v);
            }
        }
        if values.len() < 2 {
            continue;
        }
        let one = format!("{prefix}{}", style::g(get(base, &base_settings)));
        let all = format!(
            "{prefix}{}",
            values
                .iter()
                .map(|&v| style::g(v))
                .collect::<Vec<_>>()
                .join(", ")
        );
        t = t.replacen(&one, &all, 1);
    }
    t
}

pub(super) fn fig_driveline(c: &Gallery, id: &str, title: &str) -> Result<(FigureEntry, Solved)> {
    let pb = c.problem(id)?;
    let series: Vec<(String, Params, HbmSettings)> = if pb.series.is_empty() {
        vec![(
            format!("MHBM, nh = {}", pb.settings.harmonics),
            pb.params.clone(),
            pb.settings,
        )]
    } else {
        pb.series.clone()
    };
    let mut solved = Vec::new();
    let mut notes: Vec<String> = Vec::new();
    let mut checks: Vec<Claim> = Vec::new();
    let mut a_curves = Vec::new();
    let mut b_curves = Vec::new();
    let mut files = Vec::new();
    for (k, (label, p, s)) in series.iter().enumerate() {
        let (d, _, note) = solve_resolved(p, s, pb.range()?, pb.direction)?;
        if let Some(n) = note {
            notes.push(format!("{label}: {n}"));
        }
        let mut st = CurveStyle::line(k);
        if k > 0 {
            st = CurveStyle::dashed(k);
            st.width = 2;
        }
        let lab = if label.starts_with("MHBM") {
            label.clone()
        } else {
            format!("MHBM, {label}")
        };
        a_curves.extend(extremes(&d, Signal::D1p, &lab, st, false)?);
        b_curves.extend(Curve::from_sweep(&d, Column::D2Rms, &lab, st)?);
        let f = format!(
            "{id}_{}.csv",
            label
                .replace([' ', '='], "")
                .replace(',', "_")
                .replace('.', "p")
        );
        let mut cols = vec![
            Column::D1pMax,
            Column::D1pMin,
            Column::D2Rms,
            Column::StickFraction,
        ];
        cols.extend((0..=s.harmonics).map(Column::D2Amp));
        write_columns(&c.path(&f), &d, &cols)?;
        files.push(f);
        solved.push((label.clone(), p.clone(), d));
    }
    let mut pending = Vec::new();
    // Markers of every integration (the case's smoothed law and exact Coulomb, where both
    // run); the claim compares the first series with the first integration.
    for (k, integrator) in c.all.iter().enumerate().filter(|_| id == "fig12") {
        let markers_at = [0.15, 0.2, 0.23, 0.25, 0.3, 0.32, 0.4, 0.5, 0.6, 0.8, 1.0];
        let mut num = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for &x in &markers_at {
            if let Some(s) = integrator.steady_period(&pb.params, x) {
                let Ok(s) = s.map_err(|e| pending.push(format!("Ω = {x}: {e}"))) else {
                    continue;
                };
                num.0.push(x);
                num.1
                    .push(s.d1p.iter().copied().fold(f64::NEG_INFINITY, f64::max));
                num.2
                    .push(s.d1p.iter().copied().fold(f64::INFINITY, f64::min));
                num.3.push(rms_of_period(&s.d2));
            }
        }
        if num.0.is_empty() {
            if k == 0 {
                pending.push(c.markers_not_drawn());
            }
        } else {
            let st = if k == 0 {
                CurveStyle::markers(2, Marker::Cross)
            } else {
                CurveStyle::markers(4, Marker::Square)
            };
            let name = integrator.name();
            a_curves.extend(max_min_curves(&name, &num.0, num.1, num.2, st));
            // MHBM (first series) against the integration at the marker frequencies.
            let (_, _, d) = &solved[0];
            let rms = d.column(Column::D2Rms)?;
            let mut worst = (0.0f64, 0.0);
            for (k, &x) in num.0.iter().enumerate() {
                if let Some(i) = d.omega.iter().position(|w| (w - x).abs() < 1e-9) {
                    if d.converged[i] {
                        let r = (rms[i] - num.3[k]).abs() / num.3[k];
                        if r > worst.0 {
                            worst = (r, x);
                        }
                    }
                }
            }
            if k == 0 {
                checks.push(Claim {
                paper:
                    "The semi-analytical (MHBM, nh = 12) solution matches the numerical solution"
                        .into(),
                computed: format!(
                    "δ₂ rms, MHBM against {name} at {} Ω: largest difference {:.2}% (at Ω = {})",
                    num.0.len(),
                    100.0 * worst.0,
                    worst.1
                ),
                agrees: Some(worst.0 < 0.01),
            });
            }
            b_curves.push(Curve::solved(name, num.0, num.3, st));
        }
    }
    let (_, p0, d0) = &solved[0];
    let ann = ann_for(d0, p0);
    let mut a_ann = ann.clone();
    a_ann.peaks.clear();
    let parameters = series_title(&pb.params, pb.settings.harmonics, &series);
    let a = OmegaPlot {
        title: panel_title("a", &parameters),
        y_label: style::column_label("d1p"),
        curves: a_curves,
        annotations: a_ann,
        ..Default::default()
    };
    let b = OmegaPlot {
        title: panel_title("b", "rms of δ₂ (peaks of the first series marked)"),
        y_label: style::column_label("d2_rms"),
        curves: b_curves,
        annotations: ann,
        peaks_on_curve: true,
        ..Default::default()
    };
    c.keep(two_panels(&c.figure(id), &a, &b)?);
    Ok((
        FigureEntry {
            id: id.into(),
            title: title.into(),
            parameters,
            shows: "(a) max–min of δ₁′ and (b) rms of δ₂ against Ω, with pure stick shaded (eq. 37), Ω = 1/n guides and the classified peaks of d2_rms.".into(),
            images: vec![c.image(id)],
            data: files,
            claims: checks
                .into_iter()
                .chain(notes.into_iter().map(|n| Claim {
                    paper: "—".into(),
                    computed: n,
                    agrees: None,
                }))
                .collect(),
            pending,
            seconds: 0.0,
            renders: Vec::new(),
        },
        solved,
    ))
}

pub(super) fn fig12(c: &Gallery) -> Result<(FigureEntry, Solved)> {
    let (mut e, solved) = fig_driveline(
        c,
        "fig12",
        "Fig. 12: the driveline under significant stick-slip, 12 against 3 harmonics",
    )?;
    let (_, p, d12) = &solved[0];
    let peaks = peaks_of(d12, Column::D2Rms, p);
    let o = orders(&peaks);
    let want = [3usize, 4, 5, 7];
    let found: Vec<usize> = want.iter().copied().filter(|n| o.contains(n)).collect();
    let near_half = peaks.iter().find(|q| (q.omega - 0.5).abs() < 0.04);
    e.claims.push(Claim {
        paper: "Super-harmonic peaks of δ₂ rms at Ω ≈ 1/3, 1/4, 1/5, 1/7".into(),
        computed: format!("found: {}", describe_peaks(&peaks)),
        agrees: Some(found.len() == want.len()),
    });
    if found.len() != want.len() {
        let missing: Vec<String> = want
            .iter()
            .filter(|n| !o.contains(n))
            .map(|n| format!("1/{n}"))
            .collect();
        e.claims.push(Claim {
            paper: "(the same list)".into(),
            computed: format!("not found as a separate peak: {}", missing.join(", ")),
            agrees: Some(false),
        });
    }
    e.claims.push(Claim {
        paper:
            "The peak at Ω ≈ 1/2 is transitional (a stick-to-slip transition), not super-harmonic"
                .into(),
        computed: match near_half {
            Some(q) => format!(
                "peak at Ω = {:.3}: {}",
                q.omega,
                describe_peaks(std::slice::from_ref(q))
            ),
            None => "no peak within 0.04 of Ω = 0.5".into(),
        },
        agrees: Some(near_half.is_some_and(|q| matches!(q.kind, PeakKind::Transitional { .. }))),
    });
    if solved.len() > 1 {
        let d3 = &solved[1].2;
        // Same grid and direction: compare point by point.
        let ok: Vec<bool> = d12
            .converged
            .iter()
            .zip(&d3.converged)
            .map(|(a, b)| *a && *b)
            .collect();
        let r = rel_diff(d3.column(Column::D2Rms)?, d12.column(Column::D2Rms)?, &ok);
        e.claims.push(Claim {
            paper: "Three harmonic terms are not sufficient under significant stick-slip".into(),
            computed: format!("nh = 3 against nh = 12: largest difference in δ₂ rms = {:.1}% of the largest δ₂ rms", 100.0 * r),
            agrees: Some(r > 0.02),
        });
    }
    // The integration with the exact law (event-driven) at the paper's stick-slip frequencies,
    // against every series' δ₂ rms: the smoothed law's σ against the truncation.
    let mut refs = Vec::new();
    for w in [0.15, 0.2, 0.25, 0.32, 0.4, 0.5] {
        if let Some(sm) = exact_reference(p, &HbmSettings::default(), w)? {
            refs.push((w, sm.d2_rms));
        }
    }
    let mut parts = Vec::new();
    for (label, _, d) in &solved {
        let rms = d.column(Column::D2Rms)?;
        let mut worst: f64 = 0.0;
        for (w, r) in &refs {
            if let Some(i) = d
                .omega
                .iter()
                .position(|x| (x - w).abs() < 1e-9)
                .filter(|&i| d.converged[i])
            {
                worst = worst.max((rms[i] - r).abs() / r);
            }
        }
        parts.push(format!("{label}: {:.2}%", 100.0 * worst));
    }
    e.claims.push(Claim {
        paper: "(Not in the paper) δ₂ rms against the event-driven exact-Coulomb integration"
            .into(),
        computed: format!(
            "largest difference at Ω = {}: {}",
            refs.iter()
                .map(|(w, _)| g(*w))
                .collect::<Vec<_>>()
                .join(", "),
            parts.join("; ")
        ),
        agrees: None,
    });
    e.claims.push(Claim {
        paper: "The primary resonance (Ω ≈ 1) is not excited: the interface sticks there".into(),
        computed: format!(
            "stick fraction at the top of the range: {:.2}; {}",
            d12.column(Column::StickFraction)?
                .iter()
                .zip(&d12.omega)
                .filter(|(_, w)| **w > 0.95)
                .map(|(v, _)| *v)
                .fold(1.0f64, f64::min),
            failed_note(d12)
        ),
        agrees: Some(!o.contains(&1)),
    });
    Ok((e, solved))
}

pub(super) fn fig11(c: &Gallery, solved: &[(String, Params, SweepTable)]) -> Result<FigureEntry> {
    let (_, p, d) = &solved[0];
    let ann = ann_for(d, p);
    let curves = Curve::from_sweep(
        d,
        Column::D2Rms,
        "δ₂ rms, MHBM nh = 12",
        CurveStyle::line(0).with_width(3),
    )?;
    let plot = OmegaPlot {
        title: format!(
            "A generic map like Fig. 11, from the Fig. 12 case ({})",
            style::params_title(p, 0)
        ),
        y_label: style::column_label("d2_rms"),
        curves,
        annotations: ann.clone(),
        peaks_on_curve: true,
        ..Default::default()
    };
    c.keep(render_figure(&c.figure("fig11"), style::PANEL, |a| {
        Ok(vec![omega_plot::draw(a, &plot)?])
    })?);
    write_json(&c.path("fig11_peaks.json"), &ann.peaks)?;
    let nt = ann
        .peaks
        .iter()
        .filter(|q| matches!(q.kind, PeakKind::Transitional { .. }))
        .count();
    let nr = ann
        .peaks
        .iter()
        .filter(|q| matches!(q.kind, PeakKind::SuperHarmonic { .. }))
        .count();
    Ok(FigureEntry {
        id: "fig11".into(),
        title: "Fig. 11: the generic map of δ₂ under stick-slip, drawn from a real case".into(),
        parameters: style::params_title(p, 12),
        shows: "δ₂ rms with the two kinds of peak the paper names: transitional (T, at a stick-slip boundary of eq. 37) and resonant (at Ω ≈ 1/n); pure stick shaded.".into(),
        images: vec![c.image("fig11")],
        data: vec!["fig11_peaks.json".into(), "fig12_nh12.csv".into()],
        claims: vec![Claim {
            paper: "Two types of peak: transitional at the stick-slip transition, resonant at Ω ≈ 1/n".into(),
            computed: format!("{nt} transitional and {nr} super-harmonic peaks classified: {}", describe_peaks(&ann.peaks)),
            agrees: Some(nt >= 1 && nr >= 1),
        }],
        pending: vec![],
        seconds: 0.0,
        renders: Vec::new(),
    })
}

pub(super) fn fig13(c: &Gallery) -> Result<FigureEntry> {
    let pb = c.problem("fig13")?;
    let w = pb.omega_list.first().copied().unwrap_or(0.23);
    let q = [
        time_history::Quantity::Excitation,
        time_history::Quantity::D1p,
        time_history::Quantity::Tf,
    ];
    let (mut e, datas) = fig_time(
        c,
        "fig13",
        &pb,
        &[w],
        &q,
        "Fig. 13: time histories of the driveline at Ω = 0.23",
        false,
        true,
    )?;
    let s = &datas[0].series[0];
    let stuck = s.d1p.iter().filter(|v| v.abs() < 1e-2).count() as f64 / s.d1p.len() as f64;
    e.shows =
        format!("(a) the excitation torque, (b) δ₁′ and (c) T_f over two periods at Ω = {w}.");
    e.claims.push(Claim {
        paper: "The semi-analytical (MHBM) solution matches the numerical one; T_f shows the Gibbs phenomenon".into(),
        computed: format!(
            "the MHBM T_f (the friction law applied to the 12-harmonic δ₁′) ripples where the integrations are smooth — the truncation the paper calls the Gibbs phenomenon; max |T_f| = {:.3}; |δ₁′| < 0.01 for {:.0}% of the period (stick phases); see the figure for the tanh and exact-Coulomb curves",
            s.tf.iter().map(|v| v.abs()).fold(0.0f64, f64::max),
            100.0 * stuck
        ),
        agrees: None,
    });
    // The ripple of each T_f: its total variation per period (a step from −1 to 1 and back
    // is 4; every Gibbs wiggle adds to it), against the integrations'.
    let variation = |t: &TimeSeries| -> f64 {
        let span = t.tau.last().copied().unwrap_or(0.0) - t.tau.first().copied().unwrap_or(0.0);
        let tv: f64 = t.tf.windows(2).map(|x| (x[1] - x[0]).abs()).sum();
        if span > 0.0 {
            tv * (std::f64::consts::TAU / w) / span
        } else {
            f64::NAN
        }
    };
    e.claims.push(Claim {
        paper: "(Not in the paper) the Gibbs ripple of T_f with the exact law".into(),
        computed: format!(
            "total variation of T_f per period: {}; the exact-Coulomb MHBM projects the friction onto the law sample by sample, so no ripple leaves the stick-slip bound and none rides on the slip plateaus",
            datas[0]
                .series
                .iter()
                .map(|t| format!("{} {:.2}", t.method, variation(t)))
                .collect::<Vec<_>>()
                .join(", ")
        ),
        agrees: None,
    });
    Ok(e)
}

pub(super) fn fig14(c: &Gallery) -> Result<FigureEntry> {
    let (mut e, solved) = fig_driveline(
        c,
        "fig14",
        "Fig. 14: the driveline without mean torque (T_m = 0, T_p = 1)",
    )?;
    let (_, p, d) = &solved[0];
    let peaks = peaks_of(d, Column::D2Rms, p);
    let o = orders(&peaks);
    let sym = d
        .column(Column::D1pMax)?
        .iter()
        .zip(d.column(Column::D1pMin)?)
        .zip(&d.converged)
        .filter(|(_, &ok)| ok)
        .map(|((a, b), _)| (a + b).abs())
        .fold(0.0f64, f64::max);
    e.claims.push(Claim {
        paper: "T_m = 0: symmetric stick-slip (max δ₁′ = −min δ₁′)".into(),
        computed: format!("largest |max δ₁′ + min δ₁′| = {sym:.2e}"),
        agrees: Some(sym < 1e-3),
    });
    e.claims.push(Claim {
        paper: "Super-harmonic resonances only around Ω ≈ 1/4 and 1/6".into(),
        computed: format!("found: {}", describe_peaks(&peaks)),
        agrees: Some(o.iter().filter(|&&n| n > 1).all(|&n| n == 4 || n == 6) && o.contains(&4)),
    });
    Ok(e)
}

pub(super) fn fig17(c: &Gallery) -> Result<FigureEntry> {
    let (mut e, solved) = fig_driveline(
        c,
        "fig17",
        "Fig. 17: negative-slope friction (eq. 40), μk = 1, 0.95, 0.9",
    )?;
    let mut bounds = Vec::new();
    for (label, p, d) in &solved {
        let mut b = Vec::new();
        for (_, idx) in d.branches() {
            let w: Vec<f64> = idx.iter().map(|&i| d.omega[i]).collect();
            let s: Vec<f64> = idx
                .iter()
                .map(|&i| d.column(Column::StickFraction).unwrap()[i])
                .collect();
            let ok: Vec<bool> = idx.iter().map(|&i| d.converged[i]).collect();
            b.extend(data_boundaries(&w, &s, &ok));
        }
        let top = b.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let peaks = peaks_of(d, Column::D2Rms, p);
        let big = peaks.iter().map(|q| q.value).fold(0.0f64, f64::max);
        bounds.push((
            label.clone(),
            top,
            big,
            describe_peaks(&peaks),
            failed_note(d),
        ));
    }
    let tops: Vec<f64> = bounds.iter().map(|b| b.1).collect();
    let spread = tops.iter().copied().fold(f64::NEG_INFINITY, f64::max)
        - tops.iter().copied().fold(f64::INFINITY, f64::min);
    e.claims.push(Claim {
        paper: "The stick-to-slip transition frequencies are almost identical for all μk (set by μs = 1)".into(),
        computed: format!(
            "highest transition seen in the data (stick fraction leaving 1): {}; spread {:.4}",
            bounds.iter().map(|b| format!("{}: Ω = {:.3}", b.0, b.1)).collect::<Vec<_>>().join(", "),
            spread
        ),
        agrees: Some(spread <= 0.01),
    });
    e.claims.push(Claim {
        paper: "δ₂ rms is sensitive to μk, especially at the resonant peaks".into(),
        computed: bounds
            .iter()
            .map(|b| format!("{}: largest peak {:.3}; peaks {}; {}", b.0, b.2, b.3, b.4))
            .collect::<Vec<_>>()
            .join(" | "),
        agrees: None,
    });
    Ok(e)
}
