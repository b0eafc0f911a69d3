//! Kind 5: the spectrum of δ2 (Fig. 15): an FFT (rustfft) of the last period of the time
//! history, as the amplitude of each harmonic n of Ω, next to the time history itself.

use super::data::{TimeHistoryData, TimeSeries};
use super::time_history::{self, Quantity};
use super::FigureFile;
use super::{perr, render_figure, style, Area, PanelMap, RenderInfo};
use crate::error::{InvalidInput, Result};
use plotters::prelude::*;
use rustfft::num_complex::Complex64;
use rustfft::FftPlanner;

/// Samples per period of the resampled signal (a power of two, far above the harmonics drawn).
const SAMPLES: usize = 1024;

/// Amplitudes |b_n| of harmonics n = 0..=n_max of `x(τ)` over its last whole period P = 2π/Ω:
/// the signal is resampled linearly on 1024 uniform points of [τ_end − P, τ_end) (time
/// integration steps are not uniform), then transformed. |b_0| is the mean's magnitude and
/// |b_n| = 2|X_n|/N, so that b·sin(nΩτ) has amplitude b.
pub fn harmonic_amplitudes(tau: &[f64], x: &[f64], omega: f64, n_max: usize) -> Result<Vec<f64>> {
    if !(omega > 0.0 && omega.is_finite()) {
        return Err(InvalidInput::new(
            "omega",
            omega,
            "a number > 0 (the spectrum needs the period)",
        )
        .into());
    }
    let period = std::f64::consts::TAU / omega;
    let end = *tau
        .last()
        .ok_or_else(|| InvalidInput::new("time history", "empty", "at least two samples"))?;
    let start = end - period;
    if tau[0] > start + 1e-9 * period {
        return Err(InvalidInput::new(
            "time history",
            format!("spans {} of a period", (end - tau[0]) / period),
            "at least one whole period 2π/Ω",
        )
        .into());
    }
    let mut buf: Vec<Complex64> = (0..SAMPLES)
        .map(|k| {
            let t = start + period * k as f64 / SAMPLES as f64;
            Complex64::new(interp(tau, x, t), 0.0)
        })
        .collect();
    FftPlanner::new()
        .plan_fft_forward(SAMPLES)
        .process(&mut buf);
    Ok((0..=n_max.min(SAMPLES / 2 - 1))
        .map(|n| {
            let a = buf[n].norm() / SAMPLES as f64;
            if n == 0 {
                a
            } else {
                2.0 * a
            }
        })
        .collect())
}

fn interp(t: &[f64], x: &[f64], at: f64) -> f64 {
    let i = t.partition_point(|&v| v <= at);
    if i == 0 {
        return x[0];
    }
    if i >= t.len() {
        return x[t.len() - 1];
    }
    let (t0, t1) = (t[i - 1], t[i]);
    if t1 <= t0 {
        return x[i];
    }
    x[i - 1] + (x[i] - x[i - 1]) * (at - t0) / (t1 - t0)
}

/// The bar chart of |b_n|, one bar colour per method.
pub fn draw_bars(area: &Area, d: &TimeHistoryData, n_max: usize, title: &str) -> Result<PanelMap> {
    let omega = d.omega.ok_or_else(|| {
        InvalidInput::new(
            "omega",
            "unknown",
            "the excitation frequency of the time history",
        )
    })?;
    let amps: Vec<(String, Vec<f64>)> = d
        .series
        .iter()
        .map(|s: &TimeSeries| {
            Ok((
                s.method.clone(),
                harmonic_amplitudes(&s.tau, &s.d2, omega, n_max)?,
            ))
        })
        .collect::<Result<_>>()?;
    let top = amps
        .iter()
        .flat_map(|a| a.1.iter().copied())
        .fold(0.0f64, f64::max)
        .max(1e-12)
        * 1.15;
    let (x0, x1) = (-0.6, n_max as f64 + 0.6);
    let mut chart = ChartBuilder::on(area)
        .caption(title, (style::FONT, style::TITLE_SIZE))
        .margin(18)
        .margin_right(30)
        .x_label_area_size(70)
        .y_label_area_size(100)
        .build_cartesian_2d(x0..x1, 0.0..top)
        .map_err(perr)?;
    let xfmt = |v: &f64| format!("{}", v.round() as i64);
    let yfmt = |v: &f64| style::g(*v);
    chart
        .configure_mesh()
        .x_desc("n (harmonic order of Ω)")
        .y_desc("|b_n| (amplitude of harmonic n of δ₂)")
        .axis_desc_style((style::FONT, style::LABEL_SIZE))
        .label_style((style::FONT, style::TICK_SIZE))
        .x_labels(n_max + 2)
        .x_label_formatter(&xfmt)
        .y_label_formatter(&yfmt)
        .disable_x_mesh()
        .bold_line_style(RGBColor(232, 232, 232))
        .light_line_style(TRANSPARENT)
        .draw()
        .map_err(perr)?;
    let m = amps.len().max(1) as f64;
    let width = 0.7 / m;
    for (k, (name, a)) in amps.iter().enumerate() {
        let c = style::color(k + 1);
        let off = -0.35 + width * k as f64;
        chart
            .draw_series(a.iter().enumerate().map(|(n, &v)| {
                let l = n as f64 + off;
                Rectangle::new([(l, 0.0), (l + width * 0.92, v)], c.filled())
            }))
            .map_err(perr)?
            .label(name.as_str())
            .legend(move |(x, y)| Rectangle::new([(x, y - 8), (x + 22, y + 8)], c.filled()));
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .margin(14)
        .label_font((style::FONT, style::LEGEND_SIZE))
        .background_style(WHITE.mix(0.9))
        .border_style(RGBColor(120, 120, 120))
        .draw()
        .map_err(perr)?;
    Ok(PanelMap::linear(
        chart.as_coord_spec(),
        (x0, x1),
        (0.0, top),
    ))
}

/// Draws δ2 over the last period (top) and its spectrum (bottom).
pub fn draw(area: &Area, d: &TimeHistoryData, title: &str, n_max: usize) -> Result<Vec<PanelMap>> {
    let (top, bottom) = area.split_vertically(area.dim_in_pixel().1 * 45 / 100);
    let last = last_period(d);
    let m1 = super::omega_plot::draw(&top, &time_history::plot(&last, Quantity::D2, title))?;
    let m2 = draw_bars(&bottom, d, n_max, "")?;
    Ok(vec![m1, m2])
}

/// Each series cut to its last whole period (what the FFT sees).
pub fn last_period(d: &TimeHistoryData) -> TimeHistoryData {
    let Some(w) = d.omega else { return d.clone() };
    let p = std::f64::consts::TAU / w;
    let mut out = d.clone();
    for s in &mut out.series {
        let end = s.tau.last().copied().unwrap_or(0.0);
        let keep: Vec<usize> = (0..s.tau.len())
            .filter(|&i| s.tau[i] >= end - p * (1.0 + 1e-9))
            .collect();
        let pick = |v: &Vec<f64>| keep.iter().map(|&i| v[i]).collect::<Vec<f64>>();
        let t0 = s.tau[keep[0]];
        // Time from the start of the drawn period, so methods line up.
        s.tau = keep.iter().map(|&i| s.tau[i] - t0).collect();
        s.excitation = pick(&s.excitation);
        s.d1p = pick(&s.d1p);
        s.tf = pick(&s.tf);
        s.d2 = pick(&s.d2);
    }
    out
}

/// Renders [`draw`] to a 1200 × 1100 figure at `out` (PNG, SVG or PDF); errs when `d` has no series, Ω is
/// unknown or not > 0, or drawing or writing fails.
pub fn render(
    out: &FigureFile,
    d: &TimeHistoryData,
    title: &str,
    n_max: usize,
) -> Result<RenderInfo> {
    if d.series.is_empty() {
        return Err(
            InvalidInput::new("time history", "no rows", "at least one method's series").into(),
        );
    }
    render_figure(out, (1200, 1100), |a| draw(a, d, title, n_max))
}
