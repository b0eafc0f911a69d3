//! Colour scales of the heat maps: viridis (perceptually uniform, readable in grey and by
//! colour-blind readers), linear or logarithmic, and a colour bar.

use super::{perr, style, Area};
use crate::error::Result;
use plotters::prelude::*;

/// Viridis at 11 anchors (matplotlib's table at 0, 0.1, ..., 1), linearly interpolated.
const VIRIDIS: [(u8, u8, u8); 11] = [
    (68, 1, 84),
    (72, 36, 117),
    (65, 68, 135),
    (53, 95, 141),
    (42, 120, 142),
    (33, 145, 140),
    (34, 168, 132),
    (68, 191, 112),
    (122, 209, 81),
    (189, 223, 38),
    (253, 231, 37),
];

/// Cells that did not converge: a grey that viridis never produces.
pub const MISSING: RGBColor = RGBColor(190, 190, 190);

/// Viridis at t in [0, 1] (clamped).
pub fn viridis(t: f64) -> RGBColor {
    let t = if t.is_finite() {
        t.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let x = t * 10.0;
    let i = (x.floor() as usize).min(9);
    let f = x - i as f64;
    let (a, b) = (VIRIDIS[i], VIRIDIS[i + 1]);
    let mix = |p: u8, q: u8| (p as f64 + f * (q as f64 - p as f64)).round() as u8;
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

/// A value → colour map over [lo, hi], linear or log10.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ColorScale {
    /// The value at viridis 0; values below take that colour.
    pub lo: f64,
    /// The value at viridis 1; values above take that colour.
    pub hi: f64,
    /// Interpolate in log10 of the value (then `lo` > 0).
    pub log: bool,
}

impl ColorScale {
    /// The scale of the finite values in `values`. With `log`, the lower end is the smallest
    /// positive value, floored at hi·1e-6 so that one tiny cell does not wash out the map.
    pub fn of(values: impl IntoIterator<Item = f64>, log: bool) -> ColorScale {
        let mut lo = f64::INFINITY;
        let mut hi = f64::NEG_INFINITY;
        for v in values {
            if !v.is_finite() || (log && v <= 0.0) {
                continue;
            }
            lo = lo.min(v);
            hi = hi.max(v);
        }
        if !lo.is_finite() {
            (lo, hi) = (if log { 1e-6 } else { 0.0 }, 1.0);
        }
        if log {
            lo = lo.max(hi * 1e-6);
        }
        if hi <= lo {
            hi = if log { lo * 10.0 } else { lo + 1.0 };
        }
        ColorScale { lo, hi, log }
    }

    /// Position in [0, 1] of a value.
    pub fn t(&self, v: f64) -> f64 {
        if self.log {
            let v = v.max(self.lo);
            (v.log10() - self.lo.log10()) / (self.hi.log10() - self.lo.log10())
        } else {
            (v - self.lo) / (self.hi - self.lo)
        }
    }

    /// The colour of value `v`: viridis at [`ColorScale::t`].
    pub fn color(&self, v: f64) -> RGBColor {
        viridis(self.t(v))
    }

    /// Draws a vertical colour bar beside the map whose plotting area is `map` (image pixels,
    /// (left, top, right, bottom)) on `area`: a small gap, the bar as tall as the map, then
    /// its ticks and its label on the bar's outer side.
    pub fn draw_bar(&self, area: &Area, map: (i32, i32, i32, i32), label: &str) -> Result<()> {
        let (bx, by) = area.get_base_pixel();
        let (w, _) = area.dim_in_pixel();
        let left = map.2 + BAR_GAP - bx;
        let strip = area.clone().shrink(
            (left, map.1 - by),
            (
                (w as i32 - left).max(1) as u32,
                (map.3 - map.1 + 1).max(1) as u32,
            ),
        );
        let (lo, hi) = if self.log {
            (self.lo.log10(), self.hi.log10())
        } else {
            (self.lo, self.hi)
        };
        let (sw, _) = strip.dim_in_pixel();
        let mut chart = ChartBuilder::on(&strip)
            .margin_right((sw as i32 - BAR_WIDTH - BAR_LABELS).max(0) as u32)
            .set_label_area_size(LabelAreaPosition::Right, BAR_LABELS as u32)
            .build_cartesian_2d(0.0..1.0, lo..hi)
            .map_err(perr)?;
        let log = self.log;
        let fmt = move |v: &f64| {
            if log {
                style::g2(10f64.powf(*v))
            } else {
                style::g(*v)
            }
        };
        chart
            .configure_mesh()
            .disable_x_mesh()
            .disable_x_axis()
            .disable_y_mesh()
            .y_labels(7)
            .y_label_formatter(&fmt)
            .y_desc(label)
            .axis_desc_style((style::FONT, style::LABEL_SIZE))
            .label_style((style::FONT, style::TICK_SIZE))
            .draw()
            .map_err(perr)?;
        let steps = 200;
        chart
            .draw_series((0..steps).map(|k| {
                let a = lo + (hi - lo) * k as f64 / steps as f64;
                let b = lo + (hi - lo) * (k + 1) as f64 / steps as f64;
                let c = viridis((k as f64 + 0.5) / steps as f64);
                Rectangle::new([(0.0, a), (1.0, b)], c.filled())
            }))
            .map_err(perr)?;
        Ok(())
    }
}

/// The gap between a map and its colour bar, in pixels.
pub const BAR_GAP: i32 = 14;
/// The colour bar's width, in pixels.
pub const BAR_WIDTH: i32 = 28;
/// Room for the bar's ticks and label on its outer side, in pixels.
pub const BAR_LABELS: i32 = 110;
/// What a map leaves on its right for the bar: gap, bar, ticks and label.
pub const BAR_ROOM: u32 = (BAR_GAP + BAR_WIDTH + BAR_LABELS) as u32;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ends_and_log_scale() {
        assert_eq!(viridis(0.0), RGBColor(68, 1, 84));
        assert_eq!(viridis(1.0), RGBColor(253, 231, 37));
        assert_eq!(viridis(0.5), RGBColor(33, 145, 140));
        let s = ColorScale::of([1e-3, 1e-1, 10.0], true);
        assert!((s.t(0.1) - 0.5).abs() < 1e-12);
        let l = ColorScale::of([0.0, 2.0, f64::NAN], false);
        assert_eq!((l.lo, l.hi), (0.0, 2.0));
    }
}
