//! Fig. 3: the linear variant (friction replaced by a viscous coupling), eq. (6).

use super::*;

pub(super) fn fig03(c: &Gallery) -> Result<FigureEntry> {
    let pb = c.problem("fig03")?;
    let p = pb.params.clone();
    let d = solve(&p, &pb.settings, pb.range()?, Direction::Up)?;
    let (m1, m2) = analytic::linear_means(&p);
    let (lo, hi) = d.omega_span();
    let ann = Annotations {
        guides: Annotations::guides_in(lo, hi),
        ..Default::default()
    };
    let mut a = render::velocity_band::plot(
        &d,
        &ann,
        &panel_title("a", &style::params_title(&p, pb.settings.harmonics)),
    )?;
    a.curves.push(Curve::solved(
        "⟨δ₁′⟩ = T_m/(2ζ₁), eq. (6a)",
        vec![lo, hi],
        vec![m1, m1],
        CurveStyle::dashed(2).with_width(2),
    ));
    let mut b = render::displacement_band::plot(&d, &ann, &panel_title("b", "max–min of δ₂"))?;
    b.curves.push(Curve::solved(
        "⟨δ₂⟩ = T_m, eq. (6b)",
        vec![lo, hi],
        vec![m2, m2],
        CurveStyle::dashed(1).with_width(2),
    ));
    c.keep(two_panels(&c.figure("fig03"), &a, &b)?);
    write_columns(
        &c.path("fig03.csv"),
        &d,
        &[
            Column::D1pMax,
            Column::D1pMean,
            Column::D1pMin,
            Column::D2Max,
            Column::D2Mean,
            Column::D2Min,
        ],
    )?;
    let dev1 = d
        .column(Column::D1pMean)?
        .iter()
        .map(|v| (v - m1).abs())
        .fold(0.0f64, f64::max);
    let dev2 = d
        .column(Column::D2Mean)?
        .iter()
        .map(|v| (v - m2).abs())
        .fold(0.0f64, f64::max);
    let peaks = peaks_of(&d, Column::D2Max, &p);
    Ok(FigureEntry {
        id: "fig03".into(),
        title: "Fig. 3: the linear variant (friction replaced by a viscous coupling 2ζ₁δ₁′)".into(),
        parameters: style::params_title(&p, pb.settings.harmonics),
        shows: "(a) max–mean–min of δ₁′ and (b) max–min of δ₂ against Ω, MHBM (exact for a linear system), with the closed-form means of eq. (6).".into(),
        images: vec![c.image("fig03")],
        data: vec!["fig03.csv".into()],
        claims: vec![
            Claim {
                paper: format!("The means are constant in Ω: ⟨δ₁′⟩ = T_m/(2ζ₁) = {}, ⟨δ₂⟩ = T_m = {}", g(m1), g(m2)),
                computed: format!("largest deviation over the grid: {dev1:.2e} (δ₁′), {dev2:.2e} (δ₂)"),
                agrees: Some(dev1 < 1e-6 && dev2 < 1e-6),
            },
            Claim {
                paper: "Only the primary resonance (Ω ≈ 1) appears in δ₂".into(),
                computed: format!("peaks of δ₂ max: {}", describe_peaks(&peaks)),
                agrees: Some(orders(&peaks).iter().all(|&n| n == 1) && !peaks.is_empty()),
            },
        ],
        pending: vec![],
        seconds: 0.0,
        renders: Vec::new(),
    })
}
