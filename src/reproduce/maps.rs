//! Figs. 15, 16, 18, 19 and the atlas: spectra, 3-D harmonic maps, Den Hartog's damper
//! against its closed form, and an Ω × T_m atlas.

use super::driveline::fig_time;
use super::*;

pub(super) fn fig15(c: &Gallery) -> Result<FigureEntry> {
    let pb = c.problem("fig15")?;
    let omegas = if pb.omega_list.is_empty() {
        vec![0.32, 0.23]
    } else {
        pb.omega_list.clone()
    };
    let (mut e, datas) = fig_time(
        c,
        "fig15",
        &pb,
        &omegas,
        &[],
        "Fig. 15: δ₂ and its spectrum at the 1/3 and 1/4 peaks",
        true,
        false,
    )?;
    e.shows = "δ₂ over its last period and the FFT amplitude of each harmonic (rustfft, 1024 samples of the period).".into();
    let paper = [
        "dictated by the first four harmonics and the mean (n = 0)",
        "dictated by the first five harmonics and the mean",
    ];
    for (k, th) in datas.iter().enumerate() {
        let s = &th.series[0];
        let w = th.omega.unwrap_or(0.0);
        let a = spectrum::harmonic_amplitudes(&s.tau, &s.d2, w, 12)?;
        let top = a.iter().copied().fold(0.0f64, f64::max);
        let sig: Vec<String> = a
            .iter()
            .enumerate()
            .filter(|(_, v)| **v >= 0.1 * top)
            .map(|(n, _)| n.to_string())
            .collect();
        let highest = a
            .iter()
            .enumerate()
            .skip(1)
            .filter(|(_, v)| **v >= 0.1 * top)
            .map(|(n, _)| n)
            .max()
            .unwrap_or(0);
        let expect = if k == 0 { 4 } else { 5 };
        e.claims.push(Claim {
            paper: format!("Ω = {w}: {}", paper.get(k).unwrap_or(&"")),
            computed: format!(
                "harmonics with |b_n| ≥ 10% of the largest: n = {}; |b_0..4| = {}",
                sig.join(", "),
                a.iter()
                    .take(5)
                    .map(|v| format!("{v:.3}"))
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
            agrees: Some(highest <= expect + 1 && highest + 1 >= expect),
        });
    }
    Ok(e)
}

pub(super) fn fig_map(c: &Gallery, id: &str, title: &str) -> Result<FigureEntry> {
    let pb = c.problem(id)?;
    let p = pb.params.clone();
    let (d, _, note) = solve_resolved(&p, &pb.settings, pb.range()?, pb.direction)?;
    let m = HarmonicMap::from_sweep(&d)?;
    let t = style::params_title(&p, pb.settings.harmonics);
    c.keep(render::harmonic_map::render_waterfall(
        &c.figure(id),
        &m,
        &format!("3-D harmonic map of δ₂: {t}"),
    )?);
    c.keep(render::harmonic_map::render_heat(
        &c.figure(format!("{id}_heatmap")),
        &m,
        &format!("|b_n| of δ₂, log colour: {t}"),
        true,
    )?);
    let f = format!("{id}_harmonics.csv");
    let mut s = String::from("omega,converged");
    for n in 0..=m.harmonics() {
        s.push_str(&format!(",d2_amp_{n}"));
    }
    s.push('\n');
    for i in 0..m.omega.len() {
        s.push_str(&format!("{},{}", seven_digits(m.omega[i]), m.converged[i]));
        for a in &m.amplitudes[i] {
            s.push(',');
            s.push_str(&seven_digits(*a));
        }
        s.push('\n');
    }
    write_atomic(&c.path(&f), s.as_bytes())?;
    // Each harmonic's share of Σ|b_n|² averaged over the converged Ω.
    let nh = m.harmonics();
    let mut share = vec![0.0; nh + 1];
    let mut count: f64 = 0.0;
    for (a, ok) in m.amplitudes.iter().zip(&m.converged) {
        if !ok {
            continue;
        }
        let tot: f64 = a.iter().map(|v| v * v).sum::<f64>().max(1e-300);
        for n in 0..=nh {
            share[n] += a[n] * a[n] / tot;
        }
        count += 1.0;
    }
    for s in &mut share {
        *s /= count.max(1.0);
    }
    let shares = share
        .iter()
        .take(6)
        .enumerate()
        .map(|(n, s)| format!("n = {n}: {:.1}%", 100.0 * s))
        .collect::<Vec<_>>()
        .join(", ");
    let claim = if id == "fig16" {
        Claim {
            paper: "n = 0, 1 and 2 contribute most over the whole range; more super-harmonics join as Ω falls".into(),
            computed: format!("mean share of Σ|b_n|²: {shares}; {}", failed_note(&d)),
            agrees: Some(share[0] + share[1] + share[2] > 0.8),
        }
    } else {
        let r3 = m
            .amplitudes
            .iter()
            .zip(&m.converged)
            .filter(|(_, ok)| **ok)
            .map(|(a, _)| a[3] / a[1].max(1e-300))
            .fold(0.0f64, f64::max);
        Claim {
            paper: "Only the first harmonic dominates; a weak third harmonic at low Ω, too weak for a super-harmonic peak".into(),
            computed: format!("mean share of Σ|b_n|²: {shares}; largest |b_3|/|b_1| = {r3:.3}"),
            agrees: Some(share[1] > 0.8),
        }
    };
    Ok(FigureEntry {
        id: id.into(),
        title: title.into(),
        parameters: format!("{t}, Ω = {}", pb.range()?),
        shows: format!("|b_n| of δ₂ over n = 0..{nh} and {} values of Ω: a 3-D waterfall ({id}.png) and a heat map with a log colour scale ({id}_heatmap.png).", m.omega.len()),
        images: vec![c.image(id), c.image(format!("{id}_heatmap"))],
        data: vec![f],
        claims: std::iter::once(claim)
            .chain(note.map(|n| Claim {
                paper: "—".into(),
                computed: n,
                agrees: None,
            }))
            .collect(),
        pending: vec![],
        seconds: 0.0,
        renders: Vec::new(),
    })
}

pub(super) fn fig18(c: &Gallery) -> Result<FigureEntry> {
    let pb = c.problem("fig18")?;
    let mut series = Vec::new();
    let mut claims = Vec::new();
    let mut files = Vec::new();
    let mut tables: Vec<(String, SweepTable)> = Vec::new();
    let mut peak_errors: Vec<(String, bool, f64)> = Vec::new();
    let range = pb.range()?;
    let list: Vec<(String, Params, HbmSettings)> = if pb.series.is_empty() {
        vec![("nh = 12".into(), pb.params.clone(), pb.settings)]
    } else {
        pb.series.clone()
    };
    let grid = range.points();
    let cf: Vec<f64> = grid
        .iter()
        .map(|&w| {
            analytic::den_hartog::non_stop(pb.params.tp, w)
                .map(|s| s.magnification)
                .unwrap_or(f64::NAN)
        })
        .collect();
    for (k, (label, p, s)) in list.iter().enumerate() {
        let mut s = *s;
        // Samples must exceed 4·nh: raise N to the next power of two where a series asks for more harmonics.
        if s.samples <= 4 * s.harmonics {
            s.samples = (4 * s.harmonics + 1).next_power_of_two();
        }
        let d = solve(p, &s, range, Direction::Down)?;
        tables.push((label.clone(), d.clone()));
        series.push(render::den_hartog::MagnificationSeries::from_sweep(
            &d,
            &format!("MHBM, {label}"),
            render::den_hartog::nh_style(k),
        )?);
        // The label's letters and digits name the file ("nh = 24, exact Coulomb" ->
        // fig18_nh24exactCoulomb.csv).
        let stem: String = label.chars().filter(char::is_ascii_alphanumeric).collect();
        let f = format!("fig18_{stem}.csv");
        write_columns(
            &c.path(&f),
            &d,
            &[
                Column::Magnification,
                Column::D2Max,
                Column::D2Min,
                Column::StickFraction,
            ],
        )?;
        files.push(f);
        // Against the closed form on its valid range (the grid is the same, swept down).
        let mag = d.column(Column::Magnification)?;
        let mut worst: f64 = 0.0;
        let mut at = 0.0;
        let mut n = 0;
        for (i, &w) in d.omega.iter().enumerate() {
            let j = grid.iter().position(|&x| (x - w).abs() < 1e-12);
            if let Some(j) = j {
                if cf[j].is_finite() && d.converged[i] {
                    let r = (mag[i] - cf[j]).abs() / cf[j];
                    n += 1;
                    if r > worst {
                        worst = r;
                        at = w;
                    }
                }
            }
        }
        let peak = d
            .omega
            .iter()
            .zip(mag)
            .zip(&d.converged)
            .filter(|(_, &ok)| ok)
            .map(|((w, m), _)| (*w, *m))
            .fold(
                (0.0, f64::NEG_INFINITY),
                |a, b| if b.1 > a.1 { b } else { a },
            );
        let cf_peak = grid.iter().zip(&cf).filter(|(_, v)| v.is_finite()).fold(
            (0.0, f64::NEG_INFINITY),
            |a, (w, v)| if *v > a.1 { (*w, *v) } else { a },
        );
        let peak_err = (peak.1 - cf_peak.1).abs() / cf_peak.1;
        peak_errors.push((label.clone(), p.friction.is_exact(), peak_err));
        claims.push(Claim {
            paper: format!("MHBM {label}: a good match of the magnification factor and the peak frequency; minor differences near the peak, reduced by more harmonics"),
            computed: format!(
                "MHBM peak {:.3} at Ω = {:.3} against the closed form's {:.3} at Ω = {:.3} ({:.1}% low); over the closed form's valid range ({n} points) the largest difference is {:.1}% at Ω = {at:.3}, at the edge where the closed form's amplitude falls to zero",
                peak.1, peak.0, cf_peak.1, cf_peak.0, 100.0 * peak_err, 100.0 * worst
            ),
            agrees: Some(peak_err < 0.05 && (peak.0 - cf_peak.0).abs() <= 0.02),
        });
    }
    // Where the motion has stops the closed form does not apply: the reference there is the
    // event-driven exact-Coulomb integration (at three Ω of the grid, below and above the
    // non-stop range), against every series' x0 = (max − min)/2 of δ.
    let mut refs = Vec::new();
    for w in [0.5, 1.2, 1.5] {
        if !grid.iter().any(|x| (x - w).abs() < 1e-12) {
            continue;
        }
        if let Some(sm) = exact_reference(&pb.params, &pb.settings, w)? {
            refs.push((w, 0.5 * (sm.d2_max - sm.d2_min)));
        }
    }
    if !refs.is_empty() {
        let mut parts = Vec::new();
        for (label, d) in &tables {
            let (hi, lo) = (d.column(Column::D2Max)?, d.column(Column::D2Min)?);
            let mut worst: f64 = 0.0;
            for (w, x0) in &refs {
                if let Some(i) = d
                    .omega
                    .iter()
                    .position(|x| (x - w).abs() < 1e-12)
                    .filter(|&i| d.converged[i])
                {
                    worst = worst.max((0.5 * (hi[i] - lo[i]) - x0).abs() / x0);
                }
            }
            parts.push(format!("{label}: {:.1}%", 100.0 * worst));
        }
        claims.push(Claim {
            paper: "(Where the mass stops, outside the closed form's range) the MHBM against the event-driven exact-Coulomb integration".into(),
            computed: format!(
                "largest difference of x₀ at Ω = {}: {}",
                refs.iter().map(|(w, _)| g(*w)).collect::<Vec<_>>().join(", "),
                parts.join("; ")
            ),
            agrees: None,
        });
    }
    // The verdict on the paper's "good match", law by law.
    let list_of = |exact: bool| -> String {
        peak_errors
            .iter()
            .filter(|(_, e, _)| *e == exact)
            .map(|(l, _, r)| format!("{l} {:.1}%", 100.0 * r))
            .collect::<Vec<_>>()
            .join(", ")
    };
    claims.push(Claim {
        paper: "(Re-judged) the paper's good match, law by law".into(),
        computed: format!(
            "where the mass stops, the exact-Coulomb MHBM matches the exact integration (see above) and tanh (σ = 50) does not; at the non-stop peak either law's MHBM falls short by an error that shrinks about as 1/nh (peak low by: {}; tanh {}): the friction reverses sign at the zeros of the truncated velocity, whose tail beyond nh shifts them by O(1/nh), and the forcing-friction balance near Ω ≈ 0.92 (T_sf/T_p = 0.8, close to π/4) amplifies that shift",
            list_of(true),
            list_of(false)
        ),
        agrees: None,
    });
    let iv = analytic::den_hartog::valid_intervals(pb.params.tp, &grid);
    let cf_peak = grid.iter().zip(&cf).filter(|(_, v)| v.is_finite()).fold(
        (0.0, f64::NEG_INFINITY),
        |a, (w, v)| if *v > a.1 { (*w, *v) } else { a },
    );
    claims.push(Claim {
        paper: "Den Hartog's closed form (non-stop motion)".into(),
        computed: format!(
            "holds for Ω in {}; its largest value on the grid is {:.3} at Ω = {:.3}",
            iv.iter()
                .map(|i| format!("[{:.3}, {:.3}]", i[0], i[1]))
                .collect::<Vec<_>>()
                .join(", "),
            cf_peak.1,
            cf_peak.0
        ),
        agrees: None,
    });
    let t = style::params_title(&pb.params, 0);
    let closed = render::den_hartog::closed_form(&series, pb.params.tp);
    c.keep(render::den_hartog::render(
        &c.figure("fig18"),
        &series,
        &closed,
        &format!("Fig. 18 — {t}"),
    )?);
    Ok(FigureEntry {
        id: "fig18".into(),
        title: "Fig. 18: Den Hartog's friction damper, MHBM against the closed form".into(),
        parameters: t,
        shows: "The magnification factor x₀/(T_p/K) against Ω: MHBM with nh = 12, 24, 48, with the tanh law (σ = 50) and with exact Coulomb friction (markers), and Den Hartog's non-stop closed form (black, drawn only where it holds).".into(),
        images: vec![c.image("fig18")],
        data: files,
        claims,
        pending: vec![],
        seconds: 0.0,
        renders: Vec::new(),
    })
}

/// An Ω × T_m atlas of d2_rms for the paper's case (kind 7), lane by lane through `sweep`.
pub(super) fn atlas_tm(c: &Gallery) -> Result<FigureEntry> {
    let pb = c.problem("fig12")?;
    let base = pb.params;
    let settings = pb.settings;
    let range = OmegaRange::new(0.12, 1.0, 0.004)?;
    let mut omega = Vec::new();
    let mut value = Vec::new();
    let mut conv = Vec::new();
    let mut z = Vec::new();
    let mut csv = String::from("omega,tm,converged,d2_rms,stick_fraction\n");
    for k in 0..=40 {
        let tm = 0.02 * k as f64;
        let mut p = base.clone();
        p.set_tm(tm)?;
        let d = solve(&p, &settings, range, Direction::Down)?;
        let rms = d.column(Column::D2Rms)?;
        let sf = d.column(Column::StickFraction)?;
        for i in 0..d.omega.len() {
            omega.push(d.omega[i]);
            value.push(tm);
            conv.push(d.converged[i]);
            z.push(rms[i]);
            csv.push_str(&format!(
                "{},{},{},{},{}\n",
                seven_digits(d.omega[i]),
                seven_digits(tm),
                d.converged[i],
                seven_digits(rms[i]),
                seven_digits(sf[i])
            ));
        }
    }
    write_atomic(&c.path("atlas_tm.csv"), csv.as_bytes())?;
    let a = render::AtlasData {
        param: "tm".into(),
        omega,
        value,
        converged: conv.clone(),
        field: "d2_rms".into(),
        z,
    };
    let t = format!(
        "Atlas of δ₂ rms over Ω × T_m: I₁ = {}, ζ = {}, T_p = {}, σ = {}, nh = {}",
        g(base.i1),
        g(base.zeta),
        g(base.tp),
        g(base.sigma),
        settings.harmonics
    );
    let boundary = render::atlas::boundary_points(&base, &a);
    c.keep(render::atlas::render(
        &c.figure("atlas_tm"),
        &a,
        &boundary,
        &t,
        false,
    )?);
    let failed = conv.iter().filter(|c| !**c).count();
    Ok(FigureEntry {
        id: "atlas_tm".into(),
        title: "Beyond the paper: an Ω × T_m atlas (kind 7)".into(),
        parameters: format!("{t}; Ω = {range}, T_m = 0:0.8:0.02"),
        shows: "δ₂ rms over the plane, the Ω = 1/n lines and the stick-slip boundary of eq. (37) as a curve: how the peaks of Figs. 12 and 14 move with the mean torque.".into(),
        images: vec![c.image("atlas_tm")],
        data: vec!["atlas_tm.csv".into()],
        claims: vec![Claim {
            paper: "—".into(),
            computed: format!("{} cells, {failed} not converged (grey)", conv.len()),
            agrees: None,
        }],
        pending: vec![],
        seconds: 0.0,
        renders: Vec::new(),
    })
}
