//! The look shared by every figure: the bundled font, sizes, a colour-blind-safe palette,
//! axis labels with symbol and quantity, and titles that carry the parameters.

use crate::params::{FrictionKind, Params, System};
use plotters::style::{register_font, FontStyle, RGBColor};
use std::sync::Once;

/// The family every text uses; registered from the bundled TTF.
pub const FONT: &str = "sans-serif";

static FONTS: Once = Once::new();

/// Registers DejaVu Sans (bundled, Bitstream Vera licence in assets/fonts/) as "sans-serif".
pub fn ensure_fonts() {
    FONTS.call_once(|| {
        let bytes: &'static [u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");
        // The bundled file is a valid TTF; a failure here is a build defect, not user input.
        if register_font(FONT, FontStyle::Normal, bytes).is_err() {
            panic!("bundled font assets/fonts/DejaVuSans.ttf is not a valid TTF");
        }
    });
}

/// Titles, in pixels (all text sizes here are for a 1200-pixel-wide figure).
pub const TITLE_SIZE: u32 = 26;
/// Axis descriptions, in pixels.
pub const LABEL_SIZE: u32 = 24;
/// Tick labels, in pixels.
pub const TICK_SIZE: u32 = 20;
/// Legend entries, in pixels.
pub const LEGEND_SIZE: u32 = 19;

/// The title font for `title` on `area`: [`TITLE_SIZE`], or smaller (down to 14 pixels) where
/// the title would not fit the width, so that it is never cut off.
pub fn title_font_fitting(
    area: &super::Area,
    title: &str,
) -> crate::error::Result<plotters::style::TextStyle<'static>> {
    let room = area.dim_in_pixel().0 as f64 - 40.0;
    let mut size = TITLE_SIZE;
    while size > 14 {
        let (w, _) = area
            .estimate_text_size(title, &(FONT, size).into())
            .map_err(super::perr)?;
        if (w as f64) <= room {
            break;
        }
        size -= 1;
    }
    Ok((FONT, size).into())
}

/// A single panel's default size.
pub const PANEL: (u32, u32) = (1200, 750);

/// Series colours: black first (the main result), then Okabe–Ito's colour-blind-safe set.
pub const PALETTE: [RGBColor; 7] = [
    RGBColor(0, 0, 0),
    RGBColor(0, 114, 178),   // blue
    RGBColor(213, 94, 0),    // vermillion
    RGBColor(0, 158, 115),   // bluish green
    RGBColor(204, 121, 167), // reddish purple
    RGBColor(230, 159, 0),   // orange
    RGBColor(86, 180, 233),  // sky blue
];

/// Palette colour `i` ([`PALETTE`]), cycling after the seventh.
pub fn color(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
}

/// Shading of pure stick (eq. 37).
pub const STICK_SHADE: RGBColor = RGBColor(222, 226, 232);
/// Guide lines at Ω = 1/n.
pub const GUIDE: RGBColor = RGBColor(150, 150, 150);
/// Marks of points that did not converge (never joined to the curve).
pub const NOT_CONVERGED: RGBColor = RGBColor(200, 0, 0);
/// Markers of transitional peaks, at a stick-slip boundary of eq. (37) (squares).
pub const PEAK_TRANSITIONAL: RGBColor = RGBColor(213, 94, 0);
/// Markers of primary and super-harmonic resonance peaks, near Ω = 1/n (triangles).
pub const PEAK_RESONANT: RGBColor = RGBColor(0, 114, 178);
/// Markers of peaks that are neither transitional nor resonant (circles).
pub const PEAK_OTHER: RGBColor = RGBColor(110, 110, 110);
/// Folds, a Floquet multiplier through +1 (diamonds). The bifurcation colours stay apart from
/// the palette and the peak markers, and each kind also has its own shape.
pub const FOLD: RGBColor = RGBColor(120, 40, 170);
/// Period doublings, a Floquet multiplier through −1 (inverted triangles).
pub const PERIOD_DOUBLING: RGBColor = RGBColor(200, 0, 160);
/// Neimark–Sacker bifurcations, a complex pair of multipliers leaving the unit circle (circles).
pub const NEIMARK_SACKER: RGBColor = RGBColor(0, 120, 120);
/// Branch points (plus signs).
pub const BRANCH_POINT: RGBColor = RGBColor(140, 70, 0);

/// The default x label: Ω of eq. (2i). Axis labels give symbol and quantity.
pub const OMEGA_LABEL: &str = "Ω (dimensionless excitation frequency)";
/// The x label of time panels when Ω is known: τ of eq. (2j) in periods P = 2π/Ω.
pub const TAU_LABEL: &str = "τ/P (time in excitation periods)";

/// The y label of a result column of sweep.csv.
pub fn column_label(column: &str) -> String {
    match column {
        "d1p_max" | "d1p_min" | "d1p_mean" | "d1p" => {
            "δ₁′ (slip velocity at the friction interface)".into()
        }
        "d2_max" | "d2_min" | "d2_mean" | "d2" => "δ₂ (downstream relative displacement)".into(),
        "d2_rms" => "δ₂ rms (root mean square of δ₂)".into(),
        "d2_rms_ac" => "δ₂ rms, mean removed".into(),
        "tf_max" | "tf_min" | "tf" => "T_f (friction torque / T_sf)".into(),
        "stick_fraction" => "stick fraction (share of the period in stick)".into(),
        "magnification" => "x₀/(T_p/K) (magnification factor)".into(),
        "excitation" => "T_e (excitation torque / T_sf)".into(),
        c if c.starts_with("d2_amp_") => {
            format!("|b_{}| (amplitude of harmonic {} of δ₂)", &c[7..], &c[7..])
        }
        c => c.to_string(),
    }
}

/// A compact number: 0.02, 1.5, 10, 1e-3.
pub fn g(x: f64) -> String {
    if x == 0.0 {
        return "0".into();
    }
    if x.abs() >= 1e-3 && x.abs() < 1e5 {
        let s = format!("{x:.4}");
        let s = s.trim_end_matches('0').trim_end_matches('.');
        s.to_string()
    } else {
        format!("{x:.1e}")
    }
}

/// Two significant digits (log-scale ticks: 0.63, 0.04, 2.5e-5).
pub fn g2(x: f64) -> String {
    if x <= 0.0 || !x.is_finite() {
        return g(x);
    }
    let e = x.log10().floor() as i32;
    if (-3..5).contains(&e) {
        let d = (1 - e).max(0) as usize;
        let s = format!("{x:.d$}");
        if s.contains('.') {
            s.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            s
        }
    } else {
        format!("{x:.1e}")
    }
}

/// The parameters of a problem as a title: what a reader needs to reproduce the figure.
pub fn params_title(p: &Params, harmonics: usize) -> String {
    let law = match p.friction {
        FrictionKind::Tanh => format!("tanh, σ = {}", g(p.sigma)),
        FrictionKind::Decaying => format!(
            "decaying μk = {}, α = {}, σ = {}",
            g(p.mu_k),
            g(p.alpha),
            g(p.sigma)
        ),
        FrictionKind::Coulomb => "exact Coulomb".to_string(),
        FrictionKind::CoulombDecaying => {
            format!("exact decaying μk = {}, α = {}", g(p.mu_k), g(p.alpha))
        }
    };
    let nh = if harmonics > 0 {
        format!(", nh = {harmonics}")
    } else {
        String::new()
    };
    match p.system {
        System::Torsional | System::Simplified => format!(
            "{}: I₁ = {}, ζ = {}, T_m = {}, T_p = {}, {law}{nh}",
            p.system.as_str(),
            g(p.i1),
            g(p.zeta),
            g(p.tm),
            g(p.tp)
        ),
        System::Linear => format!(
            "linear: I₁ = {}, ζ₁ = {}, ζ = {}, T_m = {}, T_p = {}{nh}",
            g(p.i1),
            g(p.zeta1),
            g(p.zeta),
            g(p.tm),
            g(p.tp)
        ),
        System::DenHartog => format!(
            "Den Hartog damper: ζ = {}, T_p = {}, {law}{nh}",
            g(p.zeta),
            g(p.tp)
        ),
        System::Duffing => format!(
            "Duffing: ζ = {}, γ = {}, F = {}{nh}",
            g(p.zeta),
            g(p.gamma),
            g(p.force)
        ),
        System::Driveline => format!(
            "{}{nh}",
            p.network
                .as_ref()
                .map_or("driveline".into(), |n| n.describe())
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_and_titles() {
        assert_eq!(g(0.02), "0.02");
        assert_eq!(g(10.0), "10");
        assert_eq!(g(1.5), "1.5");
        let t = params_title(&Params::default(), 12);
        assert!(
            t.contains("I₁ = 10") && t.contains("T_p = 1.5") && t.contains("nh = 12"),
            "{t}"
        );
    }
}
